"""Plan files: JSON and YAML, bounded reads, one-line errors naming the file and the field."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vinerow.control.plan import BlockPlan
from vinerow.errors import InputError
from vinerow.io.plan import MAX_PLAN_FILE_BYTES, load_plan

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "plan.yaml"
MINIMAL = {"version": 1, "rows": 4, "spacing_m": 2.5, "headland_m": 6.0}


def test_the_example_plan_loads() -> None:
    plan = load_plan(EXAMPLE)
    assert plan.rows == 4
    assert plan.spacing_m == 2.5
    assert plan.row_length_m == 30.0
    assert len(plan.sides(0.6)) == 8


def test_json_and_yaml_give_the_same_plan(tmp_path: Path) -> None:
    j = tmp_path / "p.json"
    j.write_text(json.dumps(MINIMAL))
    y = tmp_path / "p.yml"
    y.write_text("version: 1\nrows: 4\nspacing_m: 2.5\nheadland_m: 6\n")
    assert load_plan(j) == load_plan(y) == BlockPlan(rows=4, spacing_m=2.5, headland_m=6.0)


def test_a_written_plan_reads_back(tmp_path: Path) -> None:
    plan = BlockPlan(rows=3, spacing_m=2.2, headland_m=4.0, row_end_points=(((0, 0), (20, 0)),) * 3)
    p = tmp_path / "p.json"
    p.write_text(json.dumps(plan.to_dict()))
    assert load_plan(p) == plan


@pytest.mark.parametrize(("name", "text", "needle"), [
    ("bad.json", "{rows: 4", "not valid JSON"),
    ("bad.yaml", "rows: [4\n", "not valid YAML"),
    ("field.json", json.dumps({**MINIMAL, "spacing_m": -1}), "plan.spacing_m"),
    ("missing.yaml", "version: 1\nrows: 4\n", "plan.spacing_m is required"),
    ("list.json", "[1, 2]", "mapping"),
    ("deep.json", "[" * 100000 + "]" * 100000, "plan"),
])
def test_bad_plan_files_are_one_line(tmp_path: Path, name: str, text: str, needle: str) -> None:
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(InputError) as err:
        load_plan(p)
    assert needle in str(err.value)
    assert str(p) in str(err.value)
    assert "\n" not in str(err.value)


def test_not_a_regular_file_nor_text(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot read plan file"):
        load_plan(tmp_path)  # a folder
    with pytest.raises(InputError, match="cannot read"):
        load_plan(tmp_path / "none.json")
    b = tmp_path / "bin.json"
    b.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InputError, match="not a text"):
        load_plan(b)
    assert MAX_PLAN_FILE_BYTES >= 1 << 20


def test_vinerow_sim_refuses_a_bad_plan_before_running(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from vinerow.cli import main

    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**MINIMAL, "headland_m": "wide"}))
    assert main(["sim", "--scenario", "block", "--plan", str(bad), "--json"]) == 2
    err = capsys.readouterr().err
    assert "plan.headland_m" in err
    assert len(err.strip().splitlines()) == 1
    good = tmp_path / "good.json"
    good.write_text(json.dumps(MINIMAL))
    assert main(["sim", "--plan", str(good), "--json"]) == 2  # the default scenario follows one row side
    assert "--plan" in capsys.readouterr().err
