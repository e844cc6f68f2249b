"""vinerow._runtime: numba's cache folder (per user, a temp folder without a writable home) and the compile notice."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import tempfile
import types
from pathlib import Path

import pytest

from vinerow import _runtime
from vinerow._runtime import (
    CACHE_ENV,
    KERNEL_COMPILE_S,
    SIM_KERNELS,
    compile_notice,
    configure_numba_cache,
    numba_cache_dir,
    uncached_kernels,
)

SRC = Path(_runtime.__file__).resolve().parent


def _clean_env(**over: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in (CACHE_ENV, "XDG_CACHE_HOME", "NUMBA_DISABLE_JIT")}
    env["PYTHONPATH"] = os.pathsep.join([str(SRC.parent), env.get("PYTHONPATH", "")])
    env.update(over)
    return env


def test_cache_dir_follows_xdg_then_home(tmp_path: Path) -> None:
    xdg = tmp_path / "xdg"
    assert numba_cache_dir({"XDG_CACHE_HOME": str(xdg), "HOME": str(tmp_path)}) == str(xdg / "vinerow" / "numba")
    assert (xdg / "vinerow" / "numba").is_dir()
    # a relative XDG_CACHE_HOME is ignored (XDG base-directory rules)
    assert numba_cache_dir({"XDG_CACHE_HOME": "rel", "HOME": str(tmp_path)}) == str(
        tmp_path / ".cache" / "vinerow" / "numba")
    assert not list(tmp_path.rglob(".probe-*"))  # the write probe is removed


def test_cache_dir_without_a_writable_home_is_a_temp_folder(tmp_path: Path) -> None:
    home_file = tmp_path / "home-is-a-file"
    home_file.write_text("")
    got = numba_cache_dir({"HOME": str(home_file)})
    assert got == os.path.join(tempfile.gettempdir(), f"vinerow-numba-{os.getuid()}")


def test_a_users_numba_cache_dir_wins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delitem(sys.modules, "numba", raising=False)
    env = {CACHE_ENV: str(tmp_path / "mine"), "HOME": str(tmp_path)}
    assert configure_numba_cache(env) == str(tmp_path / "mine")
    assert env[CACHE_ENV] == str(tmp_path / "mine")
    fresh = {"HOME": str(tmp_path)}
    assert configure_numba_cache(fresh) == str(tmp_path / ".cache" / "vinerow" / "numba") == fresh[CACHE_ENV]
    # once numba is loaded it has read its configuration: setting the variable would change nothing
    monkeypatch.setitem(sys.modules, "numba", types.ModuleType("numba"))
    late = {"HOME": str(tmp_path)}
    assert configure_numba_cache(late) is None
    assert CACHE_ENV not in late


@pytest.mark.parametrize("home", ["/proc", "file"])
def test_import_sets_numba_cache_before_numba_loads(home: str, tmp_path: Path) -> None:
    """A subprocess whose HOME cannot hold a cache (/proc, or a file): numba's cache goes to the temp folder."""
    if home == "file":
        home = str(tmp_path / "f")
        Path(home).write_text("")
    elif not os.path.isdir(home):
        pytest.skip("no /proc here")
    code = "import vinerow, numba; print(numba.config.CACHE_DIR)"
    proc = subprocess.run([sys.executable, "-c", code], env=_clean_env(HOME=home), capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == os.path.join(tempfile.gettempdir(), f"vinerow-numba-{os.getuid()}")
    proc = subprocess.run([sys.executable, "-c", code], env=_clean_env(HOME=str(tmp_path)), capture_output=True,
                          text=True, timeout=120, check=False)
    assert proc.stdout.strip() == str(tmp_path / ".cache" / "vinerow" / "numba")


def _index_path(cache: Path, rel: str, name: str) -> Path:
    source = SRC / rel
    folder = Path(_runtime._cache_subdir(str(cache), str(source)))
    folder.mkdir(parents=True, exist_ok=True)
    tag = f"py{sys.version_info[0]}{sys.version_info[1]}"
    return folder / f"{source.stem}.{name}-10.{tag}.nbi"


def test_uncached_kernels_reads_the_index_files(tmp_path: Path) -> None:
    env = {CACHE_ENV: str(tmp_path)}
    assert uncached_kernels(SIM_KERNELS, env) == list(SIM_KERNELS)
    index = _index_path(tmp_path, "sim/_raycast.py", "cast_2d")
    index.write_bytes(b"")
    assert uncached_kernels(SIM_KERNELS, env) == ["perception/_kernels.py", "perception/quality.py"]
    old = (SRC / "sim" / "_raycast.py").stat().st_mtime - 10.0
    os.utime(index, (old, old))  # older than the source: numba will compile again
    assert "sim/_raycast.py" in uncached_kernels(SIM_KERNELS, env)
    assert uncached_kernels(SIM_KERNELS, {**env, "NUMBA_DISABLE_JIT": "1"}) == []
    assert uncached_kernels(SIM_KERNELS, {}) == []
    assert set(SIM_KERNELS) <= set(KERNEL_COMPILE_S)
    for rel in KERNEL_COMPILE_S:
        assert (SRC / rel).is_file(), rel


def test_compile_notice_says_how_long(tmp_path: Path) -> None:
    out = io.StringIO()
    assert compile_notice("sim", SIM_KERNELS, out, {CACHE_ENV: str(tmp_path)})
    assert out.getvalue() == "vinerow sim: compiling kernels (first run only, about 20 s)\n"
    for rel in SIM_KERNELS:
        _index_path(tmp_path, rel, "k").write_bytes(b"")
    out = io.StringIO()
    assert not compile_notice("sim", SIM_KERNELS, out, {CACHE_ENV: str(tmp_path)})
    assert out.getvalue() == ""


def test_a_real_compile_is_seen_as_cached(tmp_path: Path) -> None:
    """numba itself writes the index where uncached_kernels looks (its cache layout, checked for real)."""
    code = (
        "import numpy as np\n"
        "from vinerow.perception.quality import _column_counts\n"
        "p = np.zeros((2, 2, 3)); v = np.array([1.0, 0.0, 0.0]); b = np.array([-1.0, 1, -1, 1, -1, 1])\n"
        "_column_counts(p, v, 0.0, 0.01, b, v)\n"
    )
    env = {CACHE_ENV: str(tmp_path)}
    assert uncached_kernels(["perception/quality.py"], env) == ["perception/quality.py"]
    proc = subprocess.run([sys.executable, "-c", code], env=_clean_env(**env), capture_output=True, text=True,
                          timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    assert uncached_kernels(["perception/quality.py"], env) == []
