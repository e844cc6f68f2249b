"""Mission metrics of issue 5: entry error, false row ends, located ends, stops and interventions."""

from __future__ import annotations

import argparse
import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.control.interface import ControlInputs, ControlOutput
from vinerow.control.plan import BlockPlan
from vinerow.control.rows import Mission, MissionConfig
from vinerow.control.safety import SafetyConfig, Watchdog
from vinerow.control.tracking import TrackingController
from vinerow.errors import InputError
from vinerow.estimation.localisation import RowAnchoring
from vinerow.records import Pose2D, StopCause
from vinerow.sim.loop import SimResult
from vinerow.sim.metrics import (
    STOP_KINDS,
    mark_row_ends,
    mission_summary,
    row_side_metrics,
    stop_events,
    stop_kind,
)
from vinerow.sim.world import CanopySpec, World, block_spec

FLAT = CanopySpec(thickness_m=(0.4, 0.4))
D = 0.6


@pytest.fixture(scope="module")
def world() -> World:
    # row 0 on y = 0 (left face y = +0.2, outward +y, driven forwards x 0 -> 10),
    # row 1 on y = 2.5 (right face y = 2.3, outward -y, driven backwards x 10 -> 0)
    return World.from_spec(block_spec(seed=0, rows=2, length_m=10.0, canopy=FLAT))


def _side(world: World, face: str, x: np.ndarray, off: np.ndarray, phase: str = "follow",
          index: int = 0) -> dict[str, Any]:
    """Metrics of a single side for a robot at lateral offset ``off`` (m, + away from the face) at each ``x``."""
    if face == "left":
        f, fwd, y, yaw = world.face(0, "left"), True, 0.2 + D + off, np.zeros_like(x)
    else:
        f, fwd, y, yaw = world.face(1, "right"), False, 2.3 - D - off, np.full_like(x, math.pi)
    faces = [world.face(0, "left")] * index + [f]
    n = len(x)
    out, _, _ = row_side_metrics(faces, [True] * index + [fwd], D, np.arange(n) * 0.1, x, y, yaw,
                                 [index] * n, [phase] * n)
    return out[index]


# --- entry lateral error ---------------------------------------------------------------------------


def test_robot_on_the_line_has_no_entry_error(world: World) -> None:
    x = np.linspace(0.0, 10.0, 401)
    s = _side(world, "left", x, np.zeros_like(x))
    assert s["entry_lateral_error_m"] == pytest.approx(0.0, abs=1e-9)
    assert s["coverage"] == pytest.approx(1.0)


def test_five_cm_off_over_the_first_metre(world: World) -> None:
    x = np.linspace(0.0, 10.0, 401)
    off = np.where(x <= 1.0, 0.05, 0.0)
    off[(x > 5.0) & (x < 6.0)] = -0.09  # later errors do not count for the entry
    s = _side(world, "left", x, off)
    assert s["entry_lateral_error_m"] == pytest.approx(0.05, abs=1e-9)
    assert s["lateral_error_max_m"] == pytest.approx(0.09, abs=1e-9)


def test_entry_is_in_driving_order_on_a_backward_side(world: World) -> None:
    x = np.linspace(10.0, 0.0, 401)  # row 1's right face is driven from x = 10 back to 0
    off = np.zeros_like(x)
    off[x >= 9.0] = -0.05  # its first metre: 5 cm too close
    off[x <= 1.0] = 0.08  # its last metre: not the entry
    s = _side(world, "right", x, off)
    assert s["entry_lateral_error_m"] == pytest.approx(0.05, abs=1e-9)


def test_side_reached_late_is_judged_over_its_first_metre_driven(world: World) -> None:
    x = np.linspace(2.0, 10.0, 321)
    off = np.where(x <= 3.0, 0.04, 0.0)
    s = _side(world, "left", x, off)
    assert s["entry_lateral_error_m"] == pytest.approx(0.04, abs=1e-9)


def test_only_the_phases_on_the_side_count(world: World) -> None:
    f = world.face(0, "left")
    x = np.linspace(0.0, 10.0, 401)
    y = np.full_like(x, 0.2 + D)
    phase = ["follow"] * len(x)
    for i in np.nonzero(x < 0.5)[0]:
        y[i] += 0.3  # still turning in: not on the side yet
        phase[i] = "turn"
    out, _, _ = row_side_metrics([f], [True], D, np.arange(len(x)) * 0.1, x, y, np.zeros_like(x), [0] * len(x),
                                 phase)
    assert out[0]["entry_lateral_error_m"] == pytest.approx(0.0, abs=1e-9)


def test_side_never_reached_is_nan(world: World) -> None:
    faces = [world.face(0, "left"), world.face(1, "right")]
    x = np.linspace(0.0, 10.0, 101)
    out, _, _ = row_side_metrics(faces, [True, False], D, np.arange(len(x)) * 0.1, x, np.full_like(x, 0.8),
                                 np.zeros_like(x), [0] * len(x), ["follow"] * len(x))
    assert math.isnan(out[1]["entry_lateral_error_m"])
    assert out[1]["coverage"] == 0.0
    assert math.isnan(out[1]["row_end_error_m"])
    assert out[1]["false_row_end"] is False
    assert out[1]["row_end_located"] is False


@settings(max_examples=50, deadline=None, derandomize=True)
@given(off=st.floats(-0.09, 0.3), start=st.floats(0.0, 5.0), backward=st.booleans())
def test_constant_offset_entry_error_is_the_offset(world: World, off: float, start: float, backward: bool) -> None:
    x = np.linspace(start, 10.0, 200) if not backward else np.linspace(10.0 - start, 0.0, 200)
    s = _side(world, "right" if backward else "left", x, np.full_like(x, off))
    assert s["entry_lateral_error_m"] == pytest.approx(abs(off), abs=1e-9)
    assert s["entry_lateral_error_m"] <= s["lateral_error_max_m"] + 1e-12


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"entry_m": 0.0}, "entry_m"),
    ({"entry_m": math.nan}, "entry_m"),
    ({"tolerance_m": -0.1}, "tolerance_m"),
    ({"bin_m": 0.0}, "bin_m"),
])
def test_row_side_metrics_bad_settings(world: World, kwargs: dict[str, float], match: str) -> None:
    x = np.linspace(0.0, 10.0, 11)
    with pytest.raises(InputError, match=match):
        row_side_metrics([world.face(0, "left")], [True], D, x, x, x, x, [0] * 11, ["follow"] * 11, **kwargs)


def test_row_side_metrics_bad_arrays(world: World) -> None:
    f = world.face(0, "left")
    x = np.linspace(0.0, 10.0, 11)
    with pytest.raises(InputError, match="same length"):
        row_side_metrics([f], [True], D, x, x, x[:5], x, [0] * 11, ["follow"] * 11)
    with pytest.raises(InputError, match="same length"):
        row_side_metrics([f], [True], D, x, x, x, x, [0] * 10, ["follow"] * 11)
    with pytest.raises(InputError, match="faces"):
        row_side_metrics([f], [True, False], D, x, x, x, x, [0] * 11, ["follow"] * 11)
    bad = x.copy()
    bad[3] = math.nan
    with pytest.raises(InputError, match="finite"):
        row_side_metrics([f], [True], D, x, bad, x, x, [0] * 11, ["follow"] * 11)


# --- row ends -------------------------------------------------------------------------------------------


def _sides(n: int) -> list[dict[str, Any]]:
    return [{"name": f"s{i}", "coverage": 1.0, "entry_lateral_error_m": 0.01 * i} for i in range(n)]


def test_row_end_two_metres_early_is_a_false_end() -> None:
    out = mark_row_ends(_sides(5), {0: -2.0, 1: -0.2, 2: 0.3, 3: 0.25})
    assert [s["false_row_end"] for s in out] == [True, False, False, False, False]
    assert [s["row_end_located"] for s in out] == [False, True, False, True, False]
    assert out[0]["row_end_error_m"] == pytest.approx(-2.0)
    assert math.isnan(out[4]["row_end_error_m"])  # no end declared for it


def test_row_end_thresholds_are_strict_for_false_ends() -> None:
    out = mark_row_ends(_sides(2), {0: -1.0, 1: -1.001})
    assert [s["false_row_end"] for s in out] == [False, True]  # "more than 1.0 m before"


def test_mark_row_ends_does_not_change_its_input() -> None:
    sides = _sides(1)
    mark_row_ends(sides, {0: -3.0})
    assert "false_row_end" not in sides[0]


@settings(max_examples=60, deadline=None, derandomize=True)
@given(err=st.floats(-30.0, 30.0))
def test_row_end_flags_property(err: float) -> None:
    s = mark_row_ends(_sides(1), {0: err})[0]
    r = round(err, 3)
    assert s["false_row_end"] == (r < -1.0)
    assert s["row_end_located"] == (abs(r) <= 0.25)
    assert not (s["false_row_end"] and s["row_end_located"])


def test_mark_row_ends_bad_input() -> None:
    with pytest.raises(InputError, match="row side 3"):
        mark_row_ends(_sides(2), {3: 0.0})
    with pytest.raises(InputError, match="row side -1"):
        mark_row_ends(_sides(2), {-1: 0.0})
    with pytest.raises(InputError, match="finite"):
        mark_row_ends(_sides(2), {0: math.inf})
    with pytest.raises(InputError, match="false_end_m"):
        mark_row_ends(_sides(2), {}, false_end_m=-1.0)
    with pytest.raises(InputError, match="located_m"):
        mark_row_ends(_sides(2), {}, located_m=0.0)


# --- stops and interventions --------------------------------------------------------------------------


def _lost_row() -> tuple[str, StopCause | None]:
    w = Watchdog(SafetyConfig())
    w.measured(0.0)
    w.commanded(1.0)
    w.tick(0.0)
    w.tick(10.0)  # 10 m blind
    reason, cause = w.blind_reason(10.0)
    assert cause is StopCause.BLIND_DISTANCE
    return f"row side 2: {reason}", cause


def _not_found() -> ControlOutput:
    m = Mission(MissionConfig(plan=BlockPlan(rows=1, spacing_m=2.5, headland_m=6.0)), RowAnchoring())
    out = None
    for k in range(200):  # drive along the line, never seeing the face
        out = m.step(ControlInputs(None, None, 0.1 * k, pose=Pose2D(0.1 * k, 0.6, 0.0)))
        if out.phase == "stopped":
            break
    assert out is not None
    assert out.phase == "stopped"
    return out


def test_stop_kinds_from_the_controllers_own_causes() -> None:
    assert stop_kind(_lost_row()[1]) == "lost_row"
    assert stop_kind(_not_found().cause) == "side_not_found"
    too_close = TrackingController().step(ControlInputs(None, None, 0.0, obstacle_ahead_m=0.3))
    assert too_close.cause is StopCause.OBSTACLE
    assert stop_kind(too_close.cause) == "obstacle"
    assert stop_kind(StopCause.OBSTACLE_SENSOR_INVALID) == "obstacle"
    assert stop_kind(StopCause.TOO_CLOSE) == "too_close"
    assert stop_kind(StopCause.NO_MEASUREMENT_YET) == stop_kind(StopCause.BLIND_TIMEOUT) == "lost_row"
    assert stop_kind("too_close") == "too_close"  # the value, as read back from JSON
    assert stop_kind(StopCause.SCAN_TIMEOUT) == "other_stop"
    assert stop_kind(None) == "other_stop"
    # the kind comes from the cause, never from the text
    assert stop_kind(StopCause.OBSTACLE) == "obstacle" != stop_kind(None)


def test_every_stop_cause_has_a_kind_the_summary_accepts() -> None:
    assert {stop_kind(c) for c in StopCause} <= set(STOP_KINDS)


def test_stop_events_runs_resumed_and_mission_complete() -> None:
    dec = ["track", "stop", "stop", "track", "slow", "stop", "track", "stop", "stop"]
    phase = ["follow"] * 7 + ["done", "done"]
    lost_text, lost_cause = _lost_row()
    reason = ["", "row side 0: wall too close", "x", "", "", lost_text, "", "mission complete", "m"]
    cause = [None, StopCause.TOO_CLOSE, StopCause.TOO_CLOSE, None, None, lost_cause, None,
             StopCause.MISSION_COMPLETE, StopCause.MISSION_COMPLETE]
    t = np.arange(len(dec)) * 0.5
    ev = stop_events(t, dec, reason, cause, phase, [0] * len(dec))
    assert [(e["t_s"], e["duration_s"], e["kind"], e["resumed"]) for e in ev] == [
        (0.5, 1.0, "too_close", True), (2.5, 0.5, "lost_row", True)]
    # a stop the run ends in
    ev2 = stop_events(t[:3], dec[:3], reason[:3], cause[:3], ["follow"] * 3)
    assert len(ev2) == 1
    assert ev2[0]["resumed"] is False
    assert ev2[0]["duration_s"] == pytest.approx(0.5)
    assert ev2[0]["row_side"] is None
    assert stop_events(np.zeros(0), [], [], [], []) == []
    with pytest.raises(InputError, match="same length"):
        stop_events(t, dec[:-1], reason, cause, phase)
    with pytest.raises(InputError, match="same length"):
        stop_events(t, dec, reason, cause[:-1], phase)
    with pytest.raises(InputError, match="same length"):
        stop_events(t, dec, reason, cause, phase, [0])


def test_mission_summary_counts_interventions() -> None:
    sides = mark_row_ends(_sides(4), {0: -2.0, 1: 0.1, 2: -0.3})
    sides[3]["coverage"] = 0.5
    stops = [{"kind": "lost_row"}, {"kind": "side_not_found"}]
    m = mission_summary(sides, 1, stops, "stopped")
    assert m["false_row_ends"] == 1
    assert m["interventions"] == 1 + 1 + 2
    assert m["interventions_by_kind"] == {"collision": 1, "false_row_end": 1, "lost_row": 1, "side_not_found": 1,
                                          "too_close": 0, "obstacle": 0, "other_stop": 0}
    assert m["min_coverage"] == 0.5
    assert m["max_row_end_error_m"] == pytest.approx(2.0)  # abs
    assert m["row_ends_found"] == 3
    assert m["row_ends_located"] == 1
    assert m["max_entry_lateral_error_m"] == pytest.approx(0.03)
    assert m["mission_complete"] is False
    clean = mission_summary(mark_row_ends(_sides(2), {0: 0.1, 1: -0.1}), 0, [], "mission_done")
    assert clean["interventions"] == 0
    assert clean["mission_complete"] is True
    none = mission_summary(mark_row_ends(_sides(1), {}), 0, [], "timeout")
    assert math.isnan(none["max_row_end_error_m"])


def test_mission_summary_bad_input() -> None:
    sides = mark_row_ends(_sides(2), {})
    with pytest.raises(InputError, match="collisions"):
        mission_summary(sides, -1, [], "timeout")
    with pytest.raises(InputError, match="collisions"):
        mission_summary(sides, True, [], "timeout")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="mark_row_ends"):
        mission_summary(_sides(2), 0, [], "timeout")
    with pytest.raises(InputError, match="stop kind"):
        mission_summary(sides, 0, [{"kind": "nap"}], "timeout")


# --- wiring into the scenario's metrics ---------------------------------------------------------------


def test_mission_metrics_on_a_synthetic_run(world: World) -> None:
    """_mission_metrics on a made-up block run: row 0 left forwards, then row 1 right backwards, ended early."""
    from vinerow.sim.scenarios import _mission_metrics, block_faces

    faces = block_faces(world)
    assert [f.name for f in faces] == ["row0.left", "row1.right", "row1.left", "row0.right"]
    x0 = np.linspace(0.0, 10.0, 101)
    x1 = np.linspace(10.0, 0.0, 101)
    x = np.concatenate([x0, x1])
    y = np.concatenate([np.full(101, 0.8 + np.where(x0 <= 1.0, 0.03, 0.0)), np.full(101, 1.7 - 0.07)])
    yaw = np.concatenate([np.zeros(101), np.full(101, math.pi)])
    n = len(x)
    t = np.arange(n) * 0.2
    decision = ["track"] * (n - 3) + ["stop"] * 3
    lost_text, lost_cause = _lost_row()
    reason = [""] * (n - 3) + [lost_text] * 3
    cause = [None] * (n - 3) + [lost_cause] * 3
    phase = ["follow"] * n
    row_side: list[int | None] = [0] * 101 + [1] * 101
    res = SimResult(world=world, t=t, x=x, y=y, yaw=yaw, mode=["2wd"] * n, decision=decision, reason=reason,
                    measured_distance_m=np.full(n, D), measured_heading_deg=np.zeros(n),
                    filtered_distance_m=np.full(n, D), filtered_heading_deg=np.zeros(n),
                    lateral_error_m=np.zeros(n), heading_error_deg=np.zeros(n), along_m=np.zeros(n),
                    in_row=np.ones(n, dtype=bool), collisions=[], end_reason="stopped", metrics={},
                    extra={"row_side": row_side, "phase": phase, "cause": cause})
    # each end judged at the true pose of its last sighting: side 0 at x = 10 (its end) and 0.1 m beyond;
    # side 1 at x = 2.5, 7.5 m into it (a gap taken for the end)
    ends = [SimpleNamespace(row_side=0, seen_stamp_s=float(t[100]), beyond_m=0.1),
            SimpleNamespace(row_side=1, seen_stamp_s=float(t[101 + 75]), beyond_m=0.0)]
    _mission_metrics(res, world, SimpleNamespace(controller=SimpleNamespace(row_ends=ends)))
    m = res.metrics
    rs = m["row_sides"]
    assert [s["name"] for s in rs] == ["row0.left", "row1.right", "row1.left", "row0.right"]
    assert rs[0]["entry_lateral_error_m"] == pytest.approx(0.03, abs=1e-9)
    assert rs[1]["entry_lateral_error_m"] == pytest.approx(0.07, abs=1e-9)
    assert math.isnan(rs[2]["entry_lateral_error_m"])
    assert rs[0]["row_end_error_m"] == pytest.approx(0.1)
    assert rs[0]["row_end_located"] is True
    assert rs[1]["false_row_end"] is True
    assert m["false_row_ends"] == 1
    assert m["min_coverage"] == 0.0
    assert m["max_entry_lateral_error_m"] == pytest.approx(0.07, abs=1e-9)
    assert m["max_row_end_error_m"] == pytest.approx(2.5)
    assert [e["kind"] for e in m["stops"]] == ["lost_row"]
    assert m["interventions"] == 2  # the false end and the lost-row stop
    assert m["row_sides_done"] == 2


# --- the endurance reference scenario -----------------------------------------------------------------


def test_endurance_clean_is_endurance_without_gaps_and_dropouts() -> None:
    from vinerow.cli import sim as cli_sim
    from vinerow.sim.scenarios import SCENARIOS, get_scenario

    names = list(SCENARIOS)
    assert names.index("endurance_clean") == names.index("endurance") + 1
    dirty, clean = get_scenario("endurance"), get_scenario("endurance_clean")
    a, b = dirty.world(7), clean.world(7)
    assert any(r.gaps for r in a.rows)
    assert all(not r.gaps for r in b.rows)
    assert [r.centerline for r in a.rows] == [r.centerline for r in b.rows]
    assert (a.seed, a.canopy, a.follow, a.soil) == (b.seed, b.canopy, b.follow, b.soil)
    assert dirty.camera.dropout == pytest.approx(0.3)
    assert clean.camera.dropout < 0.05  # the simulated D435's own baseline
    assert clean.camera == type(clean.camera)()
    for attr in ("controller", "filter", "start_along_m", "max_time_s", "mission"):
        assert getattr(clean, attr) == getattr(dirty, attr)
    parser = argparse.ArgumentParser()
    cli_sim.register(parser.add_subparsers())
    sub = parser._subparsers._group_actions[0].choices["sim"]  # type: ignore[union-attr]
    assert "endurance_clean" in sub.format_help()


# --- bench/missions.py: argument parsing, resuming, table and targets (no simulation) ---------------


@pytest.fixture(scope="module")
def bench() -> Any:
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "bench" / "missions.py"
    spec = importlib.util.spec_from_file_location("bench_missions", path)
    assert spec is not None
    assert spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bench_seed_lists(bench: Any) -> None:
    assert bench.parse_seeds("0-3") == [0, 1, 2, 3]
    assert bench.parse_seeds("0,3,5") == [0, 3, 5]
    assert bench.parse_seeds("5, 0-2,1") == [0, 1, 2, 5]
    for bad in ("", "a", "3-1", "-1", "1,,2", "0-x"):
        with pytest.raises(argparse.ArgumentTypeError):
            bench.parse_seeds(bad)
    args = bench.build_parser().parse_args(["--scenario", "block", "--seeds", "0-1", "--baseline"])
    jobs = bench.make_jobs(args)
    assert [(j["role"], j["scenario"], j["seed"]) for j in jobs] == [
        ("main", "block", 0), ("main", "block", 1), ("baseline", "default", 0), ("baseline", "default", 1)]
    assert jobs[2]["controller"] == "thesis"
    assert jobs[2]["filter"] == "none"


def _record(seed: int, **over: Any) -> dict[str, Any]:
    sides = [{"name": f"s{i}", "coverage": 1.0, "row_end_error_m": 0.05, "entry_lateral_error_m": 0.02,
              "false_row_end": False, "row_end_located": True} for i in range(8)]
    m = {"end_reason": "mission_done", "mission_complete": True, "collisions": 0, "row_sides": sides,
         "row_sides_done": 8, "min_coverage": 0.99, "row_ends_found": 8, "max_row_end_error_m": 0.1,
         "max_entry_lateral_error_m": 0.03, "false_row_ends": 0, "interventions": 0,
         "lateral_error_rms_m": 0.012, "lateral_error_max_m": 0.05}
    m.update(over)
    return {"job": {"role": "main", "scenario": "block", "seed": seed}, "metrics": m, "wall_s": 100.0}


def test_bench_targets_pass_and_name_the_worst_seed(bench: Any) -> None:
    good = {s: _record(s) for s in range(3)}
    assert all(t["pass"] for t in bench.targets("block", good))
    bad = dict(good)
    bad[1] = _record(1, false_row_ends=1, interventions=1, max_row_end_error_m=2.0)
    bad[2] = _record(2, min_coverage=0.9, max_entry_lateral_error_m=0.12)
    res = {t["target"]: t for t in bench.targets("block", bad)}
    assert res["no gap taken for a row end (false row ends)"]["pass"] is False
    assert res["no gap taken for a row end (false row ends)"]["worst_seed"] == 1
    assert res["every side covered >= 95 %"]["worst_seed"] == 2
    assert res["every side covered >= 95 %"]["worst"] == pytest.approx(0.9)
    assert res["entry lateral error <= 0.1 m"]["worst_seed"] == 2
    assert res["no collisions"]["pass"] is True
    missing = {0: _record(0, row_ends_found=7)}  # a side without an end fails the row-end target
    res = {t["target"]: t for t in bench.targets("block", missing)}
    assert res["every row end found and within 0.25 m"]["pass"] is False
    raised = {0: _record(0), 1: {"job": {"seed": 1}, "error": "SimulationError: boom", "wall_s": 1.0}}
    assert not any(t["pass"] for t in bench.targets("block", raised))


def test_bench_endurance_targets_against_the_reference(bench: Any) -> None:
    main = {0: _record(0, lateral_error_rms_m=0.020), 1: _record(1, lateral_error_rms_m=0.031, interventions=2)}
    ref = {0: _record(0, lateral_error_rms_m=0.015), 1: _record(1, lateral_error_rms_m=0.019)}
    res = bench.targets("endurance", main, ref)
    assert [t["pass"] for t in res] == [False, False]
    assert res[0]["worst_seed"] == 1
    assert res[1]["worst_seed"] == 1
    assert res[1]["worst"] == pytest.approx(0.012)
    assert bench.targets("endurance", main)[1]["pass"] is None  # not measured without a reference


def test_bench_table_and_resume(bench: Any, tmp_path: Any) -> None:
    main = {0: _record(0), 3: _record(3)}
    base = {0: _record(0, lateral_error_rms_m=0.08), 3: _record(3, lateral_error_rms_m=0.09)}
    text = bench.table(main, base)
    lines = text.splitlines()
    assert len(lines) == 4
    assert all(line.count("|") == lines[0].count("|") for line in lines)
    assert "thesis RMS m" in lines[0]
    assert "0.0800" in lines[2]
    summ = bench.summary("block", [0, 3, 4], main, base)
    assert "no result yet for seeds [4]" in summ
    assert "PASS" in summ
    assert "thesis / mission = 7.08" in summ
    # resume: the sweep's records are found by their run id; a torn last line is skipped
    args = bench.build_parser().parse_args(["--seeds", "0-2"])
    jobs = bench.make_jobs(args)
    f = tmp_path / "runs.jsonl"
    import json

    f.write_text(json.dumps({"id": bench.job_key(jobs[1]), "status": "ok", "metrics": {}, "wall_s": 1.0}) + "\n"
                 + '{"id": "ab')
    records = bench.load_records(tmp_path)
    todo = [j for j in jobs if bench.job_key(j) not in records]
    assert [j["seed"] for j in todo] == [0, 2]
