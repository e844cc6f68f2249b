"""Start-up stays light: ``vinerow --help`` imports no subcommand, a command's --help no numba, scipy or matplotlib.

What is imported is checked, not how long it takes (no timed tests): docs/cli.md has the measured times.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import vinerow
from vinerow.cli import COMMANDS, _command_in, build_parser

SRC = Path(vinerow.__file__).resolve().parents[1]
HEAVY = ("numba", "scipy", "matplotlib", "tqdm", "pypcd4", "rosbags")
PROBE = """\
import json, sys
from vinerow.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(json.dumps(sorted(m for m in sys.modules if m.startswith("vinerow.") or m.split(".")[0] in {heavy})))
"""


def _modules_after(argv: list[str]) -> list[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", PROBE.format(heavy=set(HEAVY)), *argv], env=env,
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    loaded: list[str] = json.loads(proc.stdout.strip().splitlines()[-1])
    return loaded


def test_top_level_help_imports_no_subcommand() -> None:
    loaded = _modules_after(["--help"])
    assert not [m for m in loaded if m.startswith("vinerow.cli.") and m != "vinerow.cli._common"], loaded
    assert not [m for m in loaded if m.split(".")[0] in HEAVY], loaded


@pytest.mark.parametrize("command", ["sim", "terra"])
def test_command_help_imports_no_heavy_library(command: str) -> None:
    loaded = _modules_after([command, "--help"])
    assert not [m for m in loaded if m.split(".")[0] in HEAVY], loaded
    others = {f"vinerow.cli.{c}" for c in COMMANDS} - {f"vinerow.cli.{command}"}
    assert not others & set(loaded)
    assert "vinerow.sim.scenarios" not in loaded


def test_only_the_named_command_is_built() -> None:
    assert _command_in(["sim", "--seed", "3"]) == ["sim"]
    assert _command_in(["--version"]) == []
    assert _command_in(["moon"]) == []
    parser = build_parser(["terra"])
    assert parser.parse_args(["terra", "--soil", "dry sand", "--radius", "0.1", "--width", "0.1", "--load", "10",
                              "--slip", "0.1"]).command == "terra"
    assert "sim" in parser.format_help()  # every command listed, built or not


def test_version_is_looked_up_when_asked(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        build_parser([]).parse_args(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out == f"vinerow {vinerow.__version__}\n"


def test_compare_help_names_the_suite_it_runs(capsys: pytest.CaptureFixture[str]) -> None:
    from vinerow.cli import main
    from vinerow.sim.scenarios import COMPARE_SUITE

    with pytest.raises(SystemExit):
        main(["compare", "--help"])
    assert " ".join(COMPARE_SUITE) in " ".join(capsys.readouterr().out.split())
