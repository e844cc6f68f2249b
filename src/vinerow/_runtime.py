"""Process set-up that must happen before the heavy libraries load: numba's disk cache and the first-run notice.

Imports only the standard library (and little of it): ``import vinerow`` runs
:func:`configure_numba_cache` first, so it must stay cheap (``vinerow --help``
loads nothing else).

numba compiles a kernel on its first call and keeps the machine code on disk
(``cache=True``).  By default it writes next to the source, in
``__pycache__``, which fails in a read-only install and mixes machine code into
the checkout; vinerow points it at a per-user cache folder instead
(``$XDG_CACHE_HOME/vinerow/numba``, else ``~/.cache/vinerow/numba``, else a
folder in the temp dir when there is no writable home).  A ``NUMBA_CACHE_DIR``
set by the user wins.

On a machine whose cache has no entry yet for the kernels a command uses, the
first run compiles for about 20 s on 2 cores before any progress shows;
:func:`compile_notice` says so on stderr instead of sitting silently at 0 %.
"""

from __future__ import annotations

import functools
import os
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # typing's and hashlib's imports cost start-up time: only what the checker needs here
    from collections.abc import Iterable, Mapping, MutableMapping
    from typing import TextIO

CACHE_ENV = "NUMBA_CACHE_DIR"
_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))

# Kernel modules (relative to the package) and about how long numba takes to compile all of their kernels on a
# 2-core machine (the issue-17 machine: 20 s for the three that `vinerow sim` uses).
KERNEL_COMPILE_S: dict[str, float] = {
    "perception/_kernels.py": 13.0,
    "perception/quality.py": 2.0,
    "sim/_raycast.py": 5.0,
    "terramechanics/wheel.py": 3.0,
    "io/pointcloud.py": 1.0,
}
SIM_KERNELS = ("perception/_kernels.py", "perception/quality.py", "sim/_raycast.py")


def _writable_dir(path: str) -> bool:
    """Create ``path`` if needed and check that a file can be made in it (``os.access`` says yes to root)."""
    try:
        os.makedirs(path, exist_ok=True)
        probe = os.path.join(path, f".probe-{os.getpid()}")
        fd = os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
        os.close(fd)
        os.unlink(probe)
    except OSError:
        return False
    return True


def numba_cache_dir(environ: Mapping[str, str] = os.environ) -> str:
    """The first writable of ``$XDG_CACHE_HOME/vinerow/numba``, ``~/.cache/vinerow/numba`` and a temp folder.

    The XDG base-directory rules: ``XDG_CACHE_HOME`` counts only when it is an
    absolute path.  The temp folder is per user (``vinerow-numba-UID``), so two
    users of one machine never share compiled code.
    """
    candidates = []
    xdg = environ.get("XDG_CACHE_HOME", "")
    if os.path.isabs(xdg):
        candidates.append(os.path.join(xdg, "vinerow", "numba"))
    home = environ.get("HOME") or os.path.expanduser("~")
    if os.path.isabs(home):
        candidates.append(os.path.join(home, ".cache", "vinerow", "numba"))
    for path in candidates:
        if _writable_dir(path):
            return path
    import tempfile

    uid = os.getuid() if hasattr(os, "getuid") else 0
    return os.path.join(tempfile.gettempdir(), f"vinerow-numba-{uid}")


def configure_numba_cache(environ: MutableMapping[str, str] = os.environ) -> str | None:
    """Set ``NUMBA_CACHE_DIR`` to :func:`numba_cache_dir` unless the user set it; returns the folder in force.

    Must run before numba is imported (numba reads its configuration once, at
    import); once numba is loaded this changes nothing and returns the
    variable as it is (None if unset).
    """
    current = environ.get(CACHE_ENV) or None
    if current is not None or "numba" in sys.modules:
        return current
    path = numba_cache_dir(environ)
    environ[CACHE_ENV] = path
    return path


def _cache_subdir(cache_dir: str, source: str) -> str:
    """numba's folder for a source file's kernels under ``NUMBA_CACHE_DIR`` (numba.core.caching, the
    user-provided locator): ``<parent folder name>_<sha1 of the source's folder>``."""
    import hashlib

    folder = os.path.dirname(os.path.abspath(source))
    digest = hashlib.sha1(folder.encode()).hexdigest()  # numba's own path scheme (not for security)
    return os.path.join(cache_dir, f"{os.path.basename(folder)}_{digest}")


def uncached_kernels(modules: Iterable[str], environ: Mapping[str, str] = os.environ) -> list[str]:
    """The kernel modules (package-relative paths) numba has no fresh disk-cache entry for.

    A module counts as cached when its cache folder holds an index file
    (``<module>.<kernel>-<line>.pyXY.nbi``) for this Python that is not older
    than the source: one ``scandir`` per module, no numba import.  Empty when
    the JIT is disabled (``NUMBA_DISABLE_JIT=1``: nothing compiles) or no cache
    folder is configured.
    """
    cache_dir = environ.get(CACHE_ENV)
    if not cache_dir or environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        return []
    tag = f".py{sys.version_info[0]}{sys.version_info[1]}"
    missing = []
    for rel in modules:
        source = os.path.join(_PACKAGE_DIR, *rel.split("/"))
        stem = os.path.splitext(os.path.basename(source))[0] + "."
        try:
            source_mtime = os.stat(source).st_mtime
            entries = list(os.scandir(_cache_subdir(cache_dir, source)))
        except OSError:
            missing.append(rel)
            continue
        fresh = any(e.name.startswith(stem) and e.name.endswith(".nbi") and tag in e.name
                    and e.stat().st_mtime >= source_mtime for e in entries)
        if not fresh:
            missing.append(rel)
    return missing


def compile_notice(command: str, modules: Iterable[str] = SIM_KERNELS, stream: TextIO | None = None,
                   environ: Mapping[str, str] = os.environ) -> bool:
    """Say on stderr that the kernels will compile first, when numba's cache lacks them; True if it said so.

    One line, ``vinerow CMD: compiling kernels (first run only, about N s)``,
    with N from :data:`KERNEL_COMPILE_S` for the modules not cached yet.
    """
    missing = uncached_kernels(modules, environ)
    if not missing:
        return False
    seconds = sum(KERNEL_COMPILE_S.get(rel, 2.0) for rel in missing)
    out = sys.stderr if stream is None else stream
    print(f"vinerow {command}: compiling kernels (first run only, about {seconds:.0f} s)", file=out, flush=True)
    return True


@functools.cache
def package_version() -> str:
    """The installed distribution's version (importlib.metadata is slow to import: only when asked)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("vinerow")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
        return "0.0.0+unknown"
