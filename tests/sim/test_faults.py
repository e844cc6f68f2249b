"""sim.faults: the fault syntax, the world file's faults, and closed-loop runs that end in a safe stop."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from vinerow.errors import InvalidWorld
from vinerow.sim.camera import CameraConfig
from vinerow.sim.faults import FAULT_KINDS, FaultSpec, canopy_distance_m, fault_from_dict, parse_fault
from vinerow.sim.loop import LoopConfig, run_closed_loop
from vinerow.sim.robot import SimRobot
from vinerow.sim.scenarios import build_pipeline
from vinerow.sim.world import World, block_spec, spec_from_dict, spec_to_dict
from vinerow.vehicle.arbiter import Arbiter

SMALL = CameraConfig(width_px=320, height_px=240)
CLOCK_KEYS = ("wall_time_s", "realtime_factor")


@pytest.mark.parametrize(("text", "expected"), [
    ("camera_stop", FaultSpec("camera_stop")),
    ("camera_late:3", FaultSpec("camera_late", 3.0)),
    ("camera_late:3:0.8", FaultSpec("camera_late", 3.0, 0.8)),
    ("encoder_stuck@RR:4", FaultSpec("encoder_stuck", 4.0, wheel="RR")),
    ("drive_fail@FL:0:0", FaultSpec("drive_fail", 0.0, 0.0)),
    ("clock_jump:2:-5", FaultSpec("clock_jump", 2.0, -5.0)),
])
def test_parse_fault(text: str, expected: FaultSpec) -> None:
    assert parse_fault(text) == expected
    assert parse_fault(parse_fault(text).label) == replace(expected, param=parse_fault(text).value) \
        if FAULT_KINDS[expected.kind].param else expected


@pytest.mark.parametrize(("text", "message"), [
    ("", "expected KIND"),
    ("camera_lat", "unknown; known kinds: none, camera_stop"),
    ("camera_late:x", "START_S 'x' is not a number"),
    ("camera_late:1:y", "PARAM 'y' is not a number"),
    ("camera_late:1:2:3", "expected KIND"),
    ("camera_late:-1", "start_s must be"),
    ("camera_late:nan", "start_s must be"),
    ("camera_late:1:0", "delay_s must be a number in (0, 60]"),
    ("camera_stop:1:2", "takes no parameter"),
    ("camera_stop@FL", "not a wheel fault"),
    ("encoder_stuck@XX", "wheel must be one of RL, RR, FR, FL"),
    ("drive_fail:1:1.5", "fraction must be a number in [0, 1]"),
    ("clock_jump:1:0", "not 0"),
])
def test_bad_faults_are_one_line(text: str, message: str) -> None:
    with pytest.raises(InvalidWorld) as err:
        parse_fault(text)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_world_file_faults_round_trip_and_are_validated() -> None:
    faults = (FaultSpec("camera_burst", 2.0, 0.5), FaultSpec("encoder_backwards", 1.0, wheel="RL"))
    spec = replace(block_spec(seed=1, rows=2, length_m=4.0), faults=faults)
    assert spec_from_dict(spec_to_dict(spec)) == spec
    assert "faults" not in spec_to_dict(replace(spec, faults=()))  # fault-free world files are unchanged
    raw = spec_to_dict(spec)
    for bad, message in [({"kind": "camera_stop", "when": 1}, "unknown field 'when'"), ("camera_stop", "an object"),
                         ({"kind": 3}, "kind must be a string"), ({"kind": "mode_stuck", "wheel": "FL"}, "wheel"),
                         ({"kind": "camera_late", "param": "1"}, "delay_s")]:
        with pytest.raises(InvalidWorld, match="faults\\[0\\]") as err:
            spec_from_dict({**raw, "faults": [bad]})
        assert message in str(err.value)
    with pytest.raises(InvalidWorld, match="faults: the number of faults 17 is over the limit of 16"):
        spec_from_dict({**raw, "faults": [{"kind": "none"}] * 17})
    with pytest.raises(InvalidWorld, match="faults must be a list"):
        spec_from_dict({**raw, "faults": {"kind": "none"}})
    assert fault_from_dict({"kind": "drive_slip"}, "f") == FaultSpec("drive_slip")


@pytest.fixture(scope="module")
def short_world() -> World:
    return World.from_spec(block_spec(seed=4, rows=2, length_m=7.0))


def test_canopy_distance_of_the_start_pose(short_world: World) -> None:
    pose = short_world.start_pose(along_m=0.5)
    d = canopy_distance_m(short_world, np.array([[pose.x_m, pose.y_m]]))
    assert d == pytest.approx(short_world.spec.follow.distance_m, abs=0.03)


def _run(world: World, *faults: FaultSpec, max_time_s: float = 5.0, chain: str = "tracking/cv") -> dict[str, Any]:
    w = World.from_spec(replace(world.spec, faults=faults)) if faults else world
    controller, filter_name = chain.split("/")
    pipeline = build_pipeline(controller, filter_name, None, w, np.random.default_rng(0))
    robot = SimRobot(start=w.start_pose(along_m=0.5), rng=np.random.default_rng(0))
    cfg = LoopConfig(max_time_s=max_time_s, camera=SMALL)
    return run_closed_loop(w, pipeline, Arbiter.autonomous(), robot, np.random.default_rng(0), cfg).metrics


def test_monitors_without_a_fault_change_nothing(short_world: World) -> None:
    plain = _run(short_world, max_time_s=3.0)
    wired = _run(short_world, FaultSpec("none", 0.0), max_time_s=3.0)
    (entry,) = wired.pop("faults")
    assert entry["outcome"] == "no_alarm"
    assert not entry["detected"]
    assert {k: v for k, v in wired.items() if k not in CLOCK_KEYS} == \
        {k: v for k, v in plain.items() if k not in CLOCK_KEYS}


@pytest.mark.parametrize(("fault", "cause"), [
    (FaultSpec("camera_stop", 1.0), "planner_timeout"),
    (FaultSpec("camera_freeze", 1.0), "camera_frozen"),
    (FaultSpec("encoder_backwards", 1.0, wheel="RR"), "encoder_fault"),
    (FaultSpec("drive_fail", 1.0, 0.3), "drive_fault"),
    (FaultSpec("gamepad_unplugged", 1.0), "gamepad_timeout"),
    (FaultSpec("clock_jump", 1.0, -10.0), "clock_jump"),
])
def test_a_fault_ends_in_a_safe_stop_with_its_cause(short_world: World, fault: FaultSpec, cause: str) -> None:
    metrics = _run(short_world, fault, max_time_s=5.0)
    (entry,) = metrics["faults"]
    assert entry["cause"] == cause
    assert entry["outcome"] == "safe_stop"
    assert metrics["collisions"] == 0
    assert 0.0 <= entry["detected_after_s"] < 2.0
    assert 0.0 <= entry["detected_after_m"] < 1.0
    assert entry["stopped_at_s"] >= fault.start_s
    assert entry["canopy_distance_m"] > 0.1
    assert entry["mode_change_motion_s"] == 0.0


def test_a_fault_after_the_run_is_not_started(short_world: World) -> None:
    (entry,) = _run(short_world, FaultSpec("camera_stop", 100.0), max_time_s=1.0)["faults"]
    assert entry["outcome"] == "not_started"
    assert entry["detected_after_s"] is None
