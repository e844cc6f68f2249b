"""io.atomic: a file or a folder of outputs is complete or absent, whatever fails in between."""

from __future__ import annotations

import errno
from pathlib import Path

import pytest

from vinerow.io.atomic import STAGING_PREFIX, OutputFolder, atomic_file, write_bytes_atomic


def _write_then_fail(target: Path, failure: BaseException) -> None:
    with atomic_file(target) as tmp:
        tmp.write_text("half")
        raise failure


def _write_dev_full(target: Path) -> None:
    with atomic_file(target) as tmp, open("/dev/full", "wb") as full:
        tmp.write_bytes(b"start")
        full.write(b"0" * 65536)
        full.flush()


def _stage_then_fail(out: Path, name: str, failure: BaseException) -> None:
    with OutputFolder(out) as staging:
        (staging / name).write_text("new")
        raise failure


def test_atomic_file_replaces_only_on_success(tmp_path: Path) -> None:
    target = tmp_path / "a.json"
    target.write_text("old")
    with pytest.raises(OSError, match="No space"):
        _write_then_fail(target, OSError(errno.ENOSPC, "No space left on device"))
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]
    write_bytes_atomic(target, b"new")
    assert target.read_bytes() == b"new"


def test_dev_full_fails_without_leaving_anything(tmp_path: Path) -> None:
    # /dev/full refuses every write with ENOSPC: the real failure a full disk gives
    with pytest.raises(OSError, match="No space left") as info:
        _write_dev_full(tmp_path / "x.bin")
    assert info.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == []


def test_folder_commit_puts_metrics_last_and_replaces_an_old_run(tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text("old run")
    (out / "keep.txt").write_text("someone else's")
    moved: list[str] = []
    import os

    real = os.replace

    def spy(src: str | Path, dst: str | Path) -> None:
        moved.append(Path(dst).name)
        real(src, dst)

    monkeypatch.setattr(os, "replace", spy)
    folder = OutputFolder(out)
    with folder as staging:
        for name in ("metrics.json", "world.json", "trajectory.csv"):
            (staging / name).write_text(name)
        assert folder.final(staging / "world.json") == out / "world.json"
    assert moved[-1] == "metrics.json"
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt", "metrics.json", "trajectory.csv", "world.json"]
    assert (out / "metrics.json").read_text() == "metrics.json"


@pytest.mark.parametrize("failure", [OSError(errno.ENOSPC, "No space left on device"), KeyboardInterrupt()])
def test_folder_failure_removes_what_it_wrote(tmp_path: Path, failure: BaseException) -> None:
    out = tmp_path / "new" / "run"
    with pytest.raises(type(failure)):
        _stage_then_fail(out, "trajectory.csv", failure)
    assert not out.exists()
    existing = tmp_path / "existing"
    existing.mkdir()
    (existing / "metrics.json").write_text("old")
    with pytest.raises(type(failure)):
        _stage_then_fail(existing, "metrics.json", failure)
    assert [p.name for p in existing.iterdir()] == ["metrics.json"]
    assert (existing / "metrics.json").read_text() == "old"
    assert not any(p.name.startswith(STAGING_PREFIX) for p in existing.iterdir())


def test_an_atomic_file_gets_the_mode_a_plain_write_gets(tmp_path: Path) -> None:
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    with atomic_file(tmp_path / "atomic.txt") as tmp:
        tmp.write_text("x")
    assert (tmp_path / "atomic.txt").stat().st_mode == plain.stat().st_mode
