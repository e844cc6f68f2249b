"""docs/api.md runs as written: its ```python blocks, executed in order in one namespace in an empty folder."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "api.md"


def python_blocks(text: str) -> list[str]:
    """The bodies of the ```python fenced blocks of a markdown text, in order."""
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.DOTALL | re.MULTILINE)


def test_the_doc_has_the_three_parts() -> None:
    blocks = python_blocks(DOC.read_text())
    joined = "\n".join(blocks)
    assert len(blocks) >= 3
    for name in ("fit_plane", "ThesisKalman", "load_world", "run_scenario", "plot_map"):
        assert name in joined


def test_api_doc_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "api_doc"}
    for i, block in enumerate(python_blocks(DOC.read_text())):
        code = compile(block, f"docs/api.md block {i + 1}", "exec")
        exec(code, namespace)
    assert (tmp_path / "run" / "report.html").is_file()
    assert (tmp_path / "run.png").stat().st_size > 0


def test_import_vinerow_stays_cheap() -> None:
    """``import vinerow`` loads no numpy, numba or matplotlib; the top-level names resolve on use."""
    code = ("import sys, vinerow\n"
            "heavy = [m for m in ('numpy', 'numba', 'matplotlib') if m in sys.modules]\n"
            "assert not heavy, heavy\n"
            "from vinerow import fit_plane, RowPipeline, load_world, run_scenario\n"
            "assert callable(fit_plane) and callable(load_world) and callable(run_scenario)\n"
            "assert RowPipeline.__name__ == 'RowPipeline'\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    subprocess.run([sys.executable, "-c", code], check=True, env=env)


@pytest.mark.parametrize("package", ["vinerow", "vinerow.perception", "vinerow.estimation", "vinerow.control",
                                     "vinerow.vehicle", "vinerow.terramechanics", "vinerow.sim", "vinerow.io",
                                     "vinerow.ros", "vinerow.cli", "vinerow.sim.scenarios"])
def test_every_package_exports_what_it_lists(package: str) -> None:
    import importlib

    module = importlib.import_module(package)
    assert module.__doc__ is not None
    assert len(module.__doc__.strip()) > 40, f"{package} needs a docstring saying what it is for"
    assert module.__all__
    for name in module.__all__:
        assert getattr(module, name) is not None, name
        assert name in dir(module)
    with pytest.raises(AttributeError, match="no attribute"):
        module.no_such_name  # noqa: B018 - the lookup is the test
