"""The README's commands run as written on examples/: its ```bash blocks (and those of docs/ and examples/) and the
example column of its Commands table, in order, in one temporary folder holding a copy of examples/.

``vinerow`` and ``.venv/bin/vinerow`` run as ``python -m vinerow`` of this checkout, ``.venv/bin/python`` as this
interpreter.  Skipped, each with its reason: install and whole-suite commands, ROS commands (tests/ros start their
own roscore), the gamepad command.  Simulations without ``--max-time`` get a short one.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "examples" / "README.md"]
SKIPS = (
    ("scripts/install.sh", "installs Debian and Python packages"),
    ("scripts/test.sh", "installs the test tools and runs the whole suite"),
    ("pip install", "installs Python packages"),
    ("apt-get", "installs Debian packages"),
    ("vinerow ros", "needs ROS 1 and a roscore (tests/ros run the nodes)"),
    ("--ros", "needs ROS 1 and a roscore (tests/ros run the nodes)"),
    ("vinerow teleop", "needs a gamepad device"),
)
SHORT = {"sim": "--max-time 5", "compare": "--max-time 2"}


def bash_lines(text: str) -> list[str]:
    """The command lines of the ```bash blocks of a markdown text (backslash continuations joined)."""
    out = []
    for block in re.findall(r"^```bash\n(.*?)^```", text, flags=re.DOTALL | re.MULTILINE):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.strip()
            if line and not line.startswith("#"):
                out.append(line)
    return out


def table_examples(readme: str) -> list[str]:
    """The first backticked command of the example column of the README's Commands table."""
    section = readme.split("## Commands", 1)[1].split("\n## ", 1)[0]
    out = []
    for row in section.splitlines():
        cells = [c.strip() for c in row.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].startswith("`vinerow"):
            m = re.search(r"`(vinerow [^`]*)`", cells[2])
            if m:
                out.append(m.group(1))
    return out


def commands() -> list[str]:
    lines = [line for doc in DOCS for line in bash_lines(doc.read_text())]
    return lines + table_examples((ROOT / "README.md").read_text())


def skip_reason(command: str) -> str | None:
    return next((reason for needle, reason in SKIPS if needle in command), None)


def runnable(command: str) -> str:
    """The command with this checkout's interpreter and a short --max-time for simulations."""
    py = shlex.quote(sys.executable)
    parts = []
    for part in command.split("&&"):
        part = part.strip()
        part = re.sub(r"^(\.venv/bin/)?vinerow\b", f"{py} -m vinerow", part)
        part = re.sub(r"^\.venv/bin/python\b", py, part)
        for sub, extra in SHORT.items():
            if re.match(rf"{re.escape(py)} -m vinerow {sub}\b", part) and "--max-time" not in part:
                part += f" {extra}"
        parts.append(part)
    return " && ".join(parts)


def test_the_readme_has_commands_to_run() -> None:
    cmds = commands()
    assert len(cmds) >= 8
    assert any("examples/enc.csv" in c for c in cmds)
    assert any("examples/world.json" in c for c in cmds)
    assert any("make_bag.py" in c for c in cmds)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    work = tmp_path_factory.mktemp("readme")
    shutil.copytree(ROOT / "examples", work / "examples")
    return work


@pytest.mark.slow
@pytest.mark.parametrize("command", commands())
def test_command_runs_as_written(command: str, workdir: Path) -> None:
    reason = skip_reason(command)
    if reason is not None:
        pytest.skip(f"{command!r}: {reason}")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "MPLBACKEND": "Agg"}
    done = subprocess.run(runnable(command), shell=True, cwd=workdir, env=env, capture_output=True, text=True,
                          timeout=280, check=False)
    assert done.returncode == 0, f"{command}\n{done.stdout[-1500:]}\n{done.stderr[-1500:]}"
