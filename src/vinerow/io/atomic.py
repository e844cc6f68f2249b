"""Output that is complete or absent: atomic files and output-folder transactions.

A command that writes results must never leave a file that looks finished but
is not (a full disk truncating ``world.json``, a 0-byte PNG, Ctrl-C in the
middle of ``frames.csv``).  Two tools:

- :func:`atomic_file`: write one file under a temporary name in the target's
  folder and rename it into place (``os.replace``, atomic on POSIX) only
  when the writing succeeded; on any failure the temporary file is removed
  and the target is untouched.
- :class:`OutputFolder`: a transaction over a whole output folder.  The
  command writes into a hidden staging folder inside the output folder; on
  success the files are renamed into place, the ``last`` ones (``metrics.json``)
  at the very end, so a folder holding ``metrics.json`` holds a complete run.
  On an exception or Ctrl-C the staging folder is removed and the output
  folder is left as it was (removed if this run created it and it is empty).
"""

from __future__ import annotations

import contextlib
import functools
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import TracebackType

STAGING_PREFIX = ".vinerow-partial-"


@functools.cache
def _umask() -> int:
    """The process's umask (read once: os.umask can only be read by setting it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask

PROBE_PREFIX = ".vinerow-probe-"


def prepare_out_dir(path: str | Path, flag: str = "output folder") -> Path:
    """Create an output folder and prove a file can be created in it (``os.access`` says yes to root and on
    read-only mounts, so a file is tried for real); :class:`~vinerow.errors.InputError` in one line naming
    ``flag`` if the path is a file, cannot be created or refuses a file."""
    from vinerow.errors import InputError

    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(f"{flag} {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe_write(out)
    except OSError as exc:
        raise InputError(f"{flag} {out}: cannot write there ({exc.strerror or exc})") from None
    return out


def probe_write(folder: Path) -> None:
    """Create and delete a file in ``folder``; OSError if that fails."""
    fd, probe = tempfile.mkstemp(prefix=PROBE_PREFIX, dir=folder)
    os.close(fd)
    os.unlink(probe)


@contextlib.contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block ends without an exception."""
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if tmp.exists() and target.exists() and not target.is_file():
            raise IsADirectoryError(21, "is not a regular file", str(target))
        if tmp.exists():  # mkstemp makes the file 0600; the result gets the mode a plain open() would give
            os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """``Path.write_bytes`` that leaves either the old file or the whole new one."""
    with atomic_file(path) as tmp:
        tmp.write_bytes(data)


class OutputFolder:
    """``with OutputFolder(out) as staging:`` write every output into ``staging``; see the module docstring."""

    def __init__(self, path: str | Path, last: Sequence[str] = ("metrics.json",)) -> None:
        self.path = Path(path)
        self.last = tuple(last)
        self._created = False
        self._staging: Path | None = None

    def __enter__(self) -> Path:
        self._created = not self.path.exists()
        self.path.mkdir(parents=True, exist_ok=True)
        self._staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=self.path))
        return self._staging

    def final(self, staged: Path) -> Path:
        """Where a path inside the staging folder ends up."""
        assert self._staging is not None
        return self.path / Path(staged).relative_to(self._staging)

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        staging = self._staging
        assert staging is not None
        if exc_type is None:
            try:
                self._commit(staging)
            except BaseException:
                self._abort(staging)
                raise
        else:
            self._abort(staging)

    def _commit(self, staging: Path) -> None:
        names = sorted(p.name for p in staging.iterdir())
        order = [n for n in names if n not in self.last] + [n for n in self.last if n in names]
        for name in self.last:  # an older run's metrics.json must not vouch for the files being replaced
            old = self.path / name
            if old.is_file() or old.is_symlink():
                old.unlink()
        for name in order:
            target = self.path / name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            os.replace(staging / name, target)
        staging.rmdir()

    def _abort(self, staging: Path) -> None:
        shutil.rmtree(staging, ignore_errors=True)
        if self._created:
            with contextlib.suppress(OSError):
                self.path.rmdir()  # only if empty: never remove what someone else put there
