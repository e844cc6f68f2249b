"""Run reports and the compare outputs."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from vinerow.errors import InputError
from vinerow.io.report import (
    BLOCK_TARGETS,
    SINGLE_SIDE_TARGETS,
    compare_table,
    metric_name,
    metrics_html,
    read_trajectory_csv,
    summary_html,
    targets_for,
    write_compare,
    write_run,
)
from vinerow.sim.camera import CameraConfig
from vinerow.sim.scenarios import run_scenario
from vinerow.sim.world import World, block_spec


@pytest.fixture(scope="module")
def result():  # type: ignore[no-untyped-def]
    w = World.from_spec(block_spec(seed=2, rows=2, length_m=5.0))
    return run_scenario("default", world=w, controller="tracking", filter_name="cv", max_time_s=6.0,
                        camera=CameraConfig(width_px=320, height_px=240))


def test_write_run_outputs(result, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    paths = write_run(result, tmp_path / "out")
    for p in paths.values():
        assert p.is_file()
        assert p.stat().st_size > 0
    cols = read_trajectory_csv(paths["trajectory"])
    assert list(cols)[:5] == ["t", "x", "y", "yaw", "mode"]
    assert len(cols["t"]) == len(result.t)
    assert float(cols["x"][-1]) == pytest.approx(result.x[-1], rel=1e-5)
    assert set(cols["mode"]) <= {"2wd", "4wd", "side", "circ"}
    world = json.loads(paths["world"].read_text())
    assert len(world["faces"]) == 4
    assert world["followed"]["face"] == "row0.left"
    assert world["followed"]["distance_m"] == 0.6
    poly = np.array(world["faces"][0]["polyline"])
    assert poly.shape[1] == 2
    metrics = json.loads(paths["metrics"].read_text())
    assert metrics["lateral_error_rms_m"] == pytest.approx(result.metrics["lateral_error_rms_m"])
    html = paths["report"].read_text()
    for name in ("trajectory.png", "distance_angle.png", "timeline.png", "lateral_error_rms_m"):
        assert name in html
    assert paths["map"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_out_is_a_file(result, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        write_run(result, f)


def test_compare_outputs(tmp_path: Path) -> None:
    rows = [
        {"scenario": "straight", "controller": "thesis", "filter": "thesis", "lateral_error_rms_m": 0.03,
         "lateral_error_p95_m": 0.05, "lateral_error_max_m": 0.07, "heading_error_rms_deg": 1.5, "mode_changes": 4,
         "collisions": 0, "end_reason": "row_end", "sim_time_s": 100.0},
        {"scenario": "straight", "controller": "tracking", "filter": "cv", "lateral_error_rms_m": 0.01,
         "lateral_error_p95_m": 0.02, "lateral_error_max_m": None, "heading_error_rms_deg": 0.5, "mode_changes": 0,
         "collisions": 0, "end_reason": "row_end", "sim_time_s": 60.0},
    ]
    paths = write_compare(rows, tmp_path)
    assert paths["plot"].read_bytes()[:4] == b"\x89PNG"
    with paths["csv"].open() as fh:
        got = list(csv.DictReader(fh))
    assert [r["controller"] for r in got] == ["thesis", "tracking"]
    table = compare_table(rows)
    assert "3.00" in table  # RMS in cm
    assert "n/a" in table


def test_report_html_has_title_summary_units_and_no_raw_dicts(result, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    paths = write_run(result, tmp_path / "out")
    page = paths["report"].read_text()
    assert "<title>vinerow sim: scenario default, controller tracking, filter cv, seed 0</title>" in page
    assert "name='viewport'" in page
    assert "Summary against the targets" in page
    assert "lateral error RMS (ground truth)" in page  # a human name, with its unit column
    assert "<td>cm</td>" in page
    assert "issue 5" in page  # where the targets come from
    assert "{" not in page.split("<body>", 1)[1]  # no raw dict or JSON in the page body
    assert "http://" not in page
    assert "https://" not in page
    world = json.loads(paths["world"].read_text())
    assert world["frame_id"] == "map"


def test_summary_pass_fail_against_single_side_targets() -> None:
    good = {"lateral_error_rms_m": 0.005, "lateral_error_max_m": 0.02, "heading_error_rms_deg": 0.6, "collisions": 0}
    assert targets_for(good) is SINGLE_SIDE_TARGETS
    page = summary_html(good)
    assert page.count("PASS") == 4
    assert "all targets met" in page
    bad = {**good, "lateral_error_max_m": 0.07, "heading_error_rms_deg": float("nan")}
    page = summary_html(bad)
    assert page.count(">FAIL<") == 1
    assert "no value" in page  # NaN is neither a pass nor a fail
    assert "2 of 4 targets met" in page


def test_summary_block_targets_and_baseline() -> None:
    block = {"min_coverage": 0.97, "max_row_end_error_m": 0.3, "max_entry_lateral_error_m": 0.05, "false_row_ends": 0,
             "collisions": 0, "lateral_error_rms_m": 0.006}
    assert targets_for(block) is BLOCK_TARGETS
    base = {"scenario": "default", "controller": "thesis", "filter": "none", "seed": 0, "min_coverage": 0.5,
            "max_entry_lateral_error_m": 0.1}
    page = summary_html(block, base)
    assert "thesis baseline" in page
    assert "controller thesis" in page
    assert "97" in page
    assert "&gt;= 95" in page
    assert ">FAIL<" in page  # the row end error 0.3 m > 0.25 m
    assert "0.50x, better" in page  # entry error 5 cm against the baseline's 10 cm


def test_metrics_html_nested_values_are_readable() -> None:
    metrics = {"time_per_action_s": {"goStraight": 19.8, "goCloser": 0.2}, "unknown_speed_mps": 0.5,
               "row_sides": [{"name": "row0.left", "coverage": 1.0, "row_end_error_m": 0.03}],
               "collision_events": [], "mission_complete": True}
    page = metrics_html(metrics)
    assert "goStraight 19.8 s, goCloser 0.2 s" in page
    assert "unknown speed" in page
    assert "m/s" in page
    assert "<table class='inner'>" in page
    assert "row0.left" in page
    assert "coverage (%)" in page
    assert "none" in page
    assert "yes" in page
    assert metric_name("lateral_error_rms_m") == ("lateral error RMS (ground truth)", "cm", 100.0)
