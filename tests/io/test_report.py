"""Run reports and the compare outputs."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from vinerow.errors import InputError
from vinerow.io.report import compare_table, read_trajectory_csv, write_compare, write_run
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
