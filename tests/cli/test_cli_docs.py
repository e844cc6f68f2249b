"""docs/cli.md and the README's Commands section match the real parsers: every command, every option, examples."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from vinerow.cli import COMMANDS, SUMMARIES, build_parser

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "cli.md").read_text()
README = (ROOT / "README.md").read_text()


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


@pytest.mark.parametrize("name", COMMANDS)
def test_every_option_is_documented(name: str) -> None:
    sub = _subparsers()[name]
    assert f"## `vinerow {name}`" in DOC
    section = DOC.split(f"## `vinerow {name}`", 1)[1].split("\n## ", 1)[0]
    for action in sub._actions:
        for opt in action.option_strings:
            if opt.startswith("--"):
                assert opt in section, f"{opt} of vinerow {name} is not in its docs/cli.md section"


@pytest.mark.parametrize("name", COMMANDS)
def test_every_help_has_a_description_and_examples(name: str) -> None:
    sub = _subparsers()[name]
    assert sub.description
    assert "example" in (sub.epilog or "")
    assert f"`vinerow {name}" in README  # one example each in the README's Commands table


def test_top_level_summaries_are_the_commands_own() -> None:
    """`vinerow --help` lists SUMMARIES without importing the modules: each must be the line its module registers."""
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    registered = {a.dest: a.help for a in action._choices_actions}
    assert registered == {name: SUMMARIES[name] for name in COMMANDS}
