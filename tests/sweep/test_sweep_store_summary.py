"""runs.jsonl (append once, survive a cut line) and the summary (known statistics, failures, files)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from scipy import stats

from vinerow.errors import InputError
from vinerow.sweep import Run, run_id
from vinerow.sweep.store import RunStore, prepare_out_dir, read_records
from vinerow.sweep.summary import metric_stats, summarize, write_summary

OK = {"status": "ok", "metrics": {"e_m": 1.0}, "wall_s": 0.5, "error": None}


def test_records_round_trip_and_an_id_is_written_once(tmp_path: Path) -> None:
    with RunStore(tmp_path) as store:
        assert store.append("a", {"seed": 0}, OK) is not None
        assert store.append("a", {"seed": 0}, OK) is None
        store.append("b", {"seed": 1}, {"status": "failed", "metrics": None, "wall_s": None, "error": "X: y"})
    lines = (tmp_path / "runs.jsonl").read_text().splitlines()
    assert len(lines) == 2
    records = {r["id"]: r for r in read_records(tmp_path / "runs.jsonl")}
    assert records["a"]["metrics"] == {"e_m": 1.0}
    assert records["a"]["params"] == {"seed": 0}
    assert records["b"]["status"] == "failed"
    assert records["b"]["error"] == "X: y"
    assert RunStore(tmp_path).known == {"a", "b"}


def test_a_line_cut_by_a_kill_is_dropped_and_the_next_record_starts_clean(tmp_path: Path) -> None:
    path = tmp_path / "runs.jsonl"
    with RunStore(tmp_path) as store:
        store.append("a", {"seed": 0}, OK)
    with path.open("a") as fh:
        fh.write('{"id": "b", "params": {"se')
    assert [r["id"] for r in read_records(path)] == ["a"]
    with RunStore(tmp_path) as store:
        store.append("b", {"seed": 1}, OK)
    assert [r["id"] for r in read_records(path)] == ["a", "b"]
    assert all(json.loads(line) for line in path.read_text().splitlines())


def test_a_garbled_line_is_an_input_error(tmp_path: Path) -> None:
    (tmp_path / "runs.jsonl").write_text('{"id": "a"}\nnot json\n')
    with pytest.raises(InputError, match=r"runs\.jsonl:2"):
        read_records(tmp_path / "runs.jsonl")


def test_output_folder_that_cannot_be_written(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        prepare_out_dir(tmp_path / "file")
    with pytest.raises(InputError, match="cannot write there"):
        prepare_out_dir(tmp_path / "file" / "sub")
    assert prepare_out_dir(tmp_path / "new" / "dir").is_dir()


def test_metric_stats_known_answer() -> None:
    values = [(0, 1.0), (1, 2.0), (2, 3.0), (3, 10.0)]
    s = metric_stats(values, higher_is_better=False)
    sd = math.sqrt(((1 - 4) ** 2 + (2 - 4) ** 2 + (3 - 4) ** 2 + (10 - 4) ** 2) / 3)
    half = stats.t.ppf(0.975, 3) * sd / 2
    assert s["n"] == 4
    assert s["median"] == 2.5
    assert s["mean"] == 4.0
    assert s["ci95"] == pytest.approx([4.0 - half, 4.0 + half])
    assert (s["worst"], s["worst_seed"]) == (10.0, 3)
    assert (s["min"], s["max"]) == (1.0, 10.0)
    assert metric_stats(values, higher_is_better=True)["worst_seed"] == 0
    one = metric_stats([(5, 2.0)], higher_is_better=False)
    assert one["ci95"] is None
    assert one["median"] == 2.0


def _runs() -> list[Run]:
    out = []
    for speed in (0.5, 0.6):
        for seed in range(3):
            params = {"scenario": "straight", "speed_mps": speed, "seed": seed}
            out.append(Run(run_id(params), params))
    return out


def test_summary_groups_seeds_counts_failures_and_pending(tmp_path: Path) -> None:
    runs = _runs()
    records = {}
    for r in runs[:5]:
        if r.params["speed_mps"] == 0.6 and r.params["seed"] == 1:
            records[r.id] = {"id": r.id, "status": "failed", "metrics": None, "error": "SimulationError: boom"}
        else:
            records[r.id] = {"id": r.id, "status": "ok",
                             "metrics": {"e_m": r.params["seed"] + r.params["speed_mps"], "coverage": 0.9,
                                         "end_reason": "timeout", "flag": True, "seed": r.params["seed"]}}
    summary = summarize(runs, records, wall_s=1.5)
    assert (summary["runs"], summary["done"], summary["ok"], summary["failed"], summary["pending"]) == (6, 5, 4, 1, 1)
    assert summary["failures"] == [{"error": "SimulationError: boom", "count": 1, "runs": [runs[4].id]}]
    assert summary["varying"] == ["speed_mps"]
    assert summary["metrics"] == ["e_m", "coverage"]  # strings, booleans and the seed are not metrics
    slow, fast = summary["configurations"]
    assert slow["label"] == "speed_mps=0.5"
    assert slow["metrics"]["e_m"]["n"] == 3
    assert slow["metrics"]["e_m"]["median"] == pytest.approx(1.5)
    assert (fast["done"], fast["failed"], fast["metrics"]["e_m"]["n"]) == (2, 1, 1)
    json_path, html_path = write_summary(summary, tmp_path)
    data = json.loads(json_path.read_text())
    assert data["plots"]["e_m"] == "plot_e_m.png"
    assert (tmp_path / "plot_e_m.png").stat().st_size > 0
    page = html_path.read_text()
    assert "SimulationError: boom" in page
    assert "speed_mps=0.6" in page
    assert "plot_e_m.png" in page
