"""The real point clouds the tests read, wherever the checkout is: one fixture, ``shared_data``.

The frames are three files of the Point Cloud Library's test data (repository
PointCloudLibrary/pcl, folder ``test/``, at :data:`PCL_COMMIT`, BSD license),
pinned by their sha256.  They are looked for, in order:

1. in ``$VINEROW_TEST_DATA`` if set, else in ``../shared/data`` beside the checkout (how CI and the
   developers' machines lay them out);
2. in the download cache (``$XDG_CACHE_HOME`` or ``~/.cache``, then ``vinerow/test-data/pcl-COMMIT``);
3. fetched from PCL's repository at the pinned commit into that cache, each file checked against its sha256
   (``$VINEROW_TEST_DATA_URL`` replaces the base URL, e.g. a ``file://`` mirror).

When all three fail (no network), the tests that need the frames are skipped with the reason, and only
those; with ``CI=true`` they fail instead, with the same reason: CI must never pass without its real data.
"""

from __future__ import annotations

import hashlib
import os
import urllib.request
from collections.abc import Mapping
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FOLDER = REPO_ROOT.parent / "shared" / "data"
DATA_ENV = "VINEROW_TEST_DATA"
URL_ENV = "VINEROW_TEST_DATA_URL"
PCL_COMMIT = "1fdb03883eab28f642e938d9bf4d317903212cb4"
PCL_URL = f"https://raw.githubusercontent.com/PointCloudLibrary/pcl/{PCL_COMMIT}/test"
FILES: dict[str, str] = {  # name -> sha256 of the file in PCL's test/ folder at PCL_COMMIT
    "table_scene_mug_stereo_textured.pcd": "18bfaf82308e3c1a662486138d8309c957c2b73e61f58f71371e478eb8711464",
    "milk_cartoon_all_small_clorox.pcd": "16ad30dde1d667c55b091c7548f779bdadf02636285d36770d16e64e41639cf8",
    "sac_plane_test.pcd": "8595cd9086d16862300ed82ae1c7499a125943637ebca231e17844dab25c6e50",
}
# Written beside downloaded frames: says where they came from, and is the tests' "not a PCD file" (as the
# README.md in ../shared/data is).
README = f"""# Test data

Real point clouds from the Point Cloud Library's test data (repository PointCloudLibrary/pcl, folder `test/`,
commit {PCL_COMMIT}), under PCL's BSD license, downloaded by tests/shared_data.py and checked against their sha256.
"""
TIMEOUT_S = 30.0


class DataUnavailable(Exception):
    """The frames are not on disk and could not be fetched; the message says why."""


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def complete(folder: Path, files: Mapping[str, str] = FILES) -> bool:
    """Every file present in ``folder`` with its pinned checksum."""
    return all((folder / name).is_file() and sha256(folder / name) == digest for name, digest in files.items())


def cache_folder(environ: Mapping[str, str] = os.environ) -> Path:
    xdg = environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "vinerow" / "test-data" / f"pcl-{PCL_COMMIT[:12]}"


def fetch(dest: Path, base_url: str, files: Mapping[str, str] = FILES, timeout_s: float = TIMEOUT_S) -> Path:
    """Download every file into ``dest`` (atomically, each checked against its sha256); DataUnavailable if not."""
    try:
        dest.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DataUnavailable(f"cannot create the download folder {dest}: {exc}") from None
    for name, digest in files.items():
        target = dest / name
        if target.is_file() and sha256(target) == digest:
            continue
        url = f"{base_url.rstrip('/')}/{name}"
        try:
            with urllib.request.urlopen(url, timeout=timeout_s) as response:
                data = response.read()
        except (OSError, ValueError) as exc:  # URLError and timeouts are OSErrors; a malformed URL a ValueError
            raise DataUnavailable(f"could not download {url}: {exc}") from None
        got = hashlib.sha256(data).hexdigest()
        if got != digest:
            raise DataUnavailable(f"{url}: sha256 {got}, expected {digest} (not the pinned file)")
        partial = target.with_name(f".{name}.part")
        partial.write_bytes(data)
        os.replace(partial, target)
    (dest / "README.md").write_text(README)
    return dest


def locate(environ: Mapping[str, str] = os.environ, files: Mapping[str, str] = FILES) -> Path:
    """The folder holding the frames (on disk, in the cache, or fetched now); DataUnavailable if none."""
    folder = Path(environ[DATA_ENV]) if environ.get(DATA_ENV) else DEFAULT_FOLDER
    if complete(folder, files):
        return folder
    cache = cache_folder(environ)
    if complete(cache, files):
        return cache
    try:
        return fetch(cache, environ.get(URL_ENV) or PCL_URL, files)
    except DataUnavailable as exc:
        raise DataUnavailable(f"the real test frames are not in {folder} (set {DATA_ENV} to their folder) and "
                              f"could not be fetched: {exc}") from None


def in_ci(environ: Mapping[str, str] = os.environ) -> bool:
    return environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def require(environ: Mapping[str, str] = os.environ, files: Mapping[str, str] = FILES) -> Path:
    """:func:`locate`, or skip the test (fail it in CI) with the reason."""
    try:
        return locate(environ, files)
    except DataUnavailable as exc:
        if in_ci(environ):
            pytest.fail(f"shared data missing in CI: {exc}", pytrace=False)
        pytest.skip(f"shared data missing: {exc}")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The folder with PCL's three real frames (and a README.md, the tests' non-PCD file)."""
    return require()
