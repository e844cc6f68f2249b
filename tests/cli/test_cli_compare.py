"""``vinerow compare`` on the sweep: the rows are run_scenario's metrics, in the order of the scenarios and pairs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from vinerow.cli import main
from vinerow.cli.compare import ROW_KEYS, _row, suite_params
from vinerow.sim.scenarios import run_scenario


def test_suite_params_in_table_order_without_unset_fields() -> None:
    params = suite_params(["straight", "gaps"], [("thesis", "thesis"), ("tracking", "cv")], 3, None, 2.0)
    assert [(p["scenario"], p["controller"], p["filter"]) for p in params] == [
        ("straight", "thesis", "thesis"), ("straight", "tracking", "cv"), ("gaps", "thesis", "thesis"),
        ("gaps", "tracking", "cv")]
    assert all(p["seed"] == 3 and p["max_time_s"] == 2.0 and "speed_mps" not in p for p in params)


def test_row_turns_recorded_nulls_of_float_metrics_back_into_nan() -> None:
    row = _row({"scenario": "straight", "controller": "tracking", "filter": "none", "filter_lag_s": None,
                "end_reason": None, "collisions": 0})
    assert math.isnan(row["filter_lag_s"])
    assert row["end_reason"] is None
    assert row["collisions"] == 0
    assert list(row) == list(ROW_KEYS)


def test_compare_rows_are_run_scenarios_metrics(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "--scenarios", "straight", "--runs", "tracking/cv", "--max-time", "2", "--workers", "1",
                 "--json", "--out", str(tmp_path)]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    reference = run_scenario("straight", 0, controller="tracking", filter_name="cv", max_time_s=2.0).metrics
    assert len(rows) == 1
    for key in ROW_KEYS:
        if key == "wall_time_s":
            continue
        want = reference[key]
        if isinstance(want, float) and not math.isfinite(want):
            assert rows[0][key] is None, key
        else:
            assert rows[0][key] == want, key
    assert (tmp_path / "compare.csv").is_file()
    assert not (tmp_path / "runs.jsonl").exists()  # the sweep's records stay in a temporary folder


def test_compare_workers_must_be_positive(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["compare", "--workers", "0"])
    assert exc.value.code == 2
    assert "--workers" in capsys.readouterr().err
