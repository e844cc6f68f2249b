"""tests/shared_data.py: the real frames from ../shared/data, a checked download, or a skip (a failure in CI)."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

import shared_data as sd

TESTS = Path(__file__).resolve().parent


def _mirror(tmp_path: Path, content: dict[str, bytes]) -> tuple[Path, dict[str, str]]:
    mirror = tmp_path / "mirror"
    mirror.mkdir()
    for name, data in content.items():
        (mirror / name).write_bytes(data)
    return mirror, {name: hashlib.sha256(data).hexdigest() for name, data in content.items()}


def _env(tmp_path: Path, url: str) -> dict[str, str]:
    empty = tmp_path / "empty"
    empty.mkdir(exist_ok=True)
    return {sd.DATA_ENV: str(empty), "XDG_CACHE_HOME": str(tmp_path / "cache"), sd.URL_ENV: url}


def test_the_pins_are_the_files_in_use(shared_data: Path) -> None:
    for name, digest in sd.FILES.items():
        assert sd.sha256(shared_data / name) == digest
    assert (shared_data / "README.md").is_file()
    assert sd.PCL_URL.endswith(f"/PointCloudLibrary/pcl/{sd.PCL_COMMIT}/test")


def test_fetched_into_the_cache_and_checked(tmp_path: Path) -> None:
    mirror, files = _mirror(tmp_path, {"a.pcd": b"first", "b.pcd": b"second"})
    env = _env(tmp_path, mirror.as_uri())
    got = sd.locate(env, files)
    assert got == sd.cache_folder(env)
    assert str(got).startswith(str(tmp_path / "cache" / "vinerow" / "test-data"))
    assert (got / "a.pcd").read_bytes() == b"first"
    assert sd.PCL_COMMIT in (got / "README.md").read_text()
    assert not list(got.glob(".*.part"))
    # the cache answers next time, with no source at all
    assert sd.locate({**env, sd.URL_ENV: (tmp_path / "nowhere").as_uri()}, files) == got


def test_a_folder_with_the_files_is_used_as_it_is(tmp_path: Path) -> None:
    mirror, files = _mirror(tmp_path, {"a.pcd": b"first"})
    assert sd.locate({sd.DATA_ENV: str(mirror), "XDG_CACHE_HOME": str(tmp_path / "c")}, files) == mirror
    assert not (tmp_path / "c").exists()


def test_a_wrong_file_is_refused(tmp_path: Path) -> None:
    mirror, files = _mirror(tmp_path, {"a.pcd": b"first"})
    (mirror / "a.pcd").write_bytes(b"tampered")
    env = _env(tmp_path, mirror.as_uri())
    with pytest.raises(sd.DataUnavailable, match="sha256"):
        sd.locate(env, files)
    assert not list(sd.cache_folder(env).glob("*a.pcd*"))  # nothing unchecked is left behind


def test_unreachable_skips_and_fails_in_ci(tmp_path: Path) -> None:
    _, files = _mirror(tmp_path, {"a.pcd": b"first"})
    env = _env(tmp_path, (tmp_path / "nowhere").as_uri())
    with pytest.raises(pytest.skip.Exception, match=r"shared data missing: .*could not download"):
        sd.require(env, files)
    with pytest.raises(pytest.fail.Exception, match="shared data missing in CI"):
        sd.require({**env, "CI": "true"}, files)


@pytest.mark.parametrize("ci", [False, True])
def test_a_fresh_clone_without_data(tmp_path: Path, ci: bool) -> None:
    """The real test files, run with the data folder empty and no way to fetch: exactly the data tests skip
    (fail in CI); the file's other tests pass."""
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env.update(_env(tmp_path, (tmp_path / "nowhere").as_uri()))
    if ci:
        env["CI"] = "true"
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rs",
                           str(TESTS / "io" / "test_pcd_io.py")], env=env, capture_output=True, text=True,
                          timeout=300, check=False, cwd=TESTS.parent)
    tail = proc.stdout.strip().splitlines()[-1]
    if ci:
        assert proc.returncode == 1, proc.stdout
        assert "2 errors" in tail or "2 failed" in tail, tail
        assert "shared data missing in CI" in proc.stdout
    else:
        assert proc.returncode == 0, proc.stdout
        assert "2 skipped" in tail, tail
        assert "failed" not in tail, tail
        assert "error" not in tail, tail
        assert "shared data missing" in proc.stdout
