"""docs/sweep.md's spec examples are valid specs with the run counts the page gives."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from vinerow.sweep import expand, parse_spec

DOC = (Path(__file__).resolve().parents[2] / "docs" / "sweep.md").read_text()


def test_the_documented_specs_parse_with_their_run_counts() -> None:
    blocks = re.findall(r"```yaml\n(.*?)```", DOC, flags=re.DOTALL)
    assert len(blocks) == 2
    counts = [len(expand(parse_spec(yaml.safe_load(b)))) for b in blocks]
    assert counts == [60, 120]
