"""The closed loop: row end, determinism, simulated time, blind stop, collisions."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from vinerow.errors import ConfigError, SimulationError
from vinerow.records import Pose2D, SteeringMode
from vinerow.sim.camera import CameraConfig
from vinerow.sim.loop import LoopConfig, collision_at, footprint_points, run_closed_loop
from vinerow.sim.robot import SimRobot
from vinerow.sim.scenarios import build_pipeline, get_scenario, run_scenario
from vinerow.sim.world import World, block_spec
from vinerow.vehicle.arbiter import Arbiter

SMALL = CameraConfig(width_px=320, height_px=240)  # same field of view, a quarter of the pixels: fast tests


@pytest.fixture(scope="module")
def short_world() -> World:
    return World.from_spec(block_spec(seed=4, rows=2, length_m=7.0))


def _run(world: World, seed: int = 0, camera: CameraConfig | None = None, start: Pose2D | None = None,
         max_time_s: float = 40.0, clock=None):  # type: ignore[no-untyped-def]
    pipeline = build_pipeline("tracking", "cv", None, world, np.random.default_rng(seed))
    robot = SimRobot(start=start or world.start_pose(along_m=0.5), rng=np.random.default_rng(seed))
    cfg = LoopConfig(max_time_s=max_time_s, camera=camera or SMALL)
    kwargs = {} if clock is None else {"clock": clock}
    return run_closed_loop(world, pipeline, Arbiter.autonomous(), robot, np.random.default_rng(seed), cfg, **kwargs)


def test_follows_the_face_to_the_row_end(short_world: World) -> None:
    res = _run(short_world)
    m = res.metrics
    assert res.end_reason == "row_end"
    assert m["collisions"] == 0
    assert m["mode_changes"] == 0
    assert m["lateral_error_rms_m"] < 0.05
    assert m["lateral_error_max_m"] < 0.10
    assert m["distance_m"] == pytest.approx(7.0 - 0.5, abs=0.2)
    # one record per camera frame at 30 Hz, simulated time
    assert np.allclose(np.diff(res.t), 1 / 30, atol=0.011)
    assert m["sim_time_s"] == pytest.approx(res.t[-1], abs=0.05)
    for key in ("sim_time_s", "wall_time_s", "lateral_error_rms_m", "lateral_error_max_m", "heading_error_rms_deg",
                "mode_changes", "collisions", "distance_m"):
        assert key in m
    assert set(res.extra["timing_ms_per_frame"]) == {"render", "pipeline", "vehicle"}
    # the pipeline drove on the wheel odometry of the simulated encoders, which drifts a little on firm soil
    assert m["odometry"] == "encoders"
    assert 0.0 < m["odometry_max_error_m"] < 0.02


def test_same_seed_same_run_and_the_wall_clock_does_not_matter(short_world: World) -> None:
    ticks = iter(range(10**9))
    a = _run(short_world, seed=3, max_time_s=4.0)
    b = _run(short_world, seed=3, max_time_s=4.0, clock=lambda: float(next(ticks)))  # a "slow" wall clock
    assert np.array_equal(a.x, b.x)
    assert np.array_equal(a.yaw, b.yaw)
    assert a.decision == b.decision
    c = _run(short_world, seed=4, max_time_s=4.0)
    assert not np.array_equal(a.measured_distance_m, c.measured_distance_m)


def test_blind_camera_slows_and_stops_instead_of_driving_blind(short_world: World) -> None:
    blocked = CameraConfig(width_px=320, height_px=240, dropout=1.0)  # every pixel dropped: no plane in any frame
    res = _run(short_world, camera=blocked, max_time_s=30.0)
    assert res.end_reason == "stopped"
    assert res.metrics["frames_without_plane"] == res.metrics["frames"]
    assert "stop" in res.decision
    assert res.metrics["collisions"] == 0
    assert res.metrics["distance_m"] < 1.0  # it never drove on for long without seeing the row
    first_stop = res.t[res.decision.index("stop")]
    assert first_stop < 5.0


def test_losing_the_row_mid_run_stops_safely(short_world: World) -> None:
    # the canopy is gone after 2 m: the controller slows, then stops (no mission, so no row-end logic)
    w = World.from_spec(replace(short_world.spec, rows=tuple(
        replace(r, gaps=((2.0, 7.0),)) for r in short_world.spec.rows)))
    res = _run(w, max_time_s=40.0)
    assert res.end_reason in ("stopped", "row_end")
    assert res.metrics["collisions"] == 0
    if res.end_reason == "stopped":
        assert "stop" in res.decision


def test_driving_into_the_canopy_is_a_reported_collision(short_world: World) -> None:
    start = short_world.start_pose(along_m=3.0)
    facing = Pose2D(start.x_m, start.y_m, -math.radians(60))  # nose towards the row on the right
    res = _run(short_world, start=facing, max_time_s=20.0)
    assert res.end_reason == "collision"
    assert res.metrics["collisions"] == 1
    hit = res.collisions[0]
    assert hit["with"].startswith(("canopy", "trunk", "post"))
    # the run stopped at the contact: the footprint is not beyond the canopy's far face
    assert hit["y_m"] > 0.0


def test_collision_geometry(short_world: World) -> None:
    assert collision_at(short_world, footprint_points(Pose2D(3.0, 1.25, 0.0), 1.01, 0.66)) is None
    assert collision_at(short_world, footprint_points(Pose2D(3.0, 0.2, 0.0), 1.01, 0.66)) == "canopy row0"
    post = short_world.posts[0]
    pts = np.array([[post[0], post[1] + 0.5 * post[2]]])
    assert collision_at(short_world, pts) == "post"


def test_scenarios_and_bad_names() -> None:
    assert (get_scenario("default").controller, get_scenario("default").filter) == ("tracking", "cv")
    with pytest.raises(ConfigError, match="unknown scenario"):
        get_scenario("moon")
    w = World.from_spec(block_spec(seed=0, rows=1, length_m=4.0))
    with pytest.raises(ConfigError, match="unknown controller"):
        run_scenario("default", world=w, controller="magic", max_time_s=1.0)
    with pytest.raises(ConfigError, match="unknown filter"):
        run_scenario("default", world=w, filter_name="magic", max_time_s=1.0)
    with pytest.raises(SimulationError):
        LoopConfig(physics_hz=0.0)


def test_thesis_chain_runs(short_world: World) -> None:
    res = run_scenario("default", world=short_world, controller="thesis", filter_name="thesis", max_time_s=12.0,
                       camera=SMALL)
    assert (res.metrics["controller"], res.metrics["filter"]) == ("thesis", "thesis")
    assert res.metrics["collisions"] == 0
    assert set(res.decision) <= {"goStraight", "goCloser", "goFurther", "rightRot", "leftRot", "slow", "stop"}
    # the thesis filter starts at d = 1.5 m (B.7 x0): it first moves closer, in side mode
    assert res.decision[0] == "goCloser"
    assert "side" in res.mode


def test_block_mission_reports_row_sides() -> None:
    from vinerow.sim.scenarios import block_faces

    w = World.from_spec(block_spec(seed=5, rows=2, length_m=6.0))
    assert [f.name for f in block_faces(w)] == ["row0.left", "row1.right", "row1.left", "row0.right"]
    res = run_scenario("block", world=w, max_time_s=45.0, camera=SMALL)
    m = res.metrics
    assert m["controller"] == "mission"
    assert len(m["row_sides"]) == 4
    first = m["row_sides"][0]
    assert first["coverage"] >= 0.9
    assert first["lateral_error_rms_m"] < 0.05
    assert "row_end_error_m" in first
    assert abs(first["row_end_error_m"]) < 1.0
    assert m["collisions"] == 0
    assert set(res.extra["phase"]) >= {"follow", "turn"}


def test_bad_odometry_source_is_refused() -> None:
    from vinerow.errors import SimulationError
    from vinerow.sim.loop import LoopConfig

    with pytest.raises(SimulationError, match="odometry"):
        LoopConfig(odometry="gps")


def test_frames_and_arbiter_ticks_follow_the_schedule(short_world: World) -> None:
    from vinerow.pipeline import FrameResult
    from vinerow.records import VelocityCommand
    from vinerow.sim.schedule import MultiRateSchedule
    from vinerow.vehicle.arbiter import ArbiterConfig, ArbiterOutput

    class CountingPipeline:
        def __init__(self) -> None:
            self.inner = build_pipeline("tracking", "cv", None, short_world, np.random.default_rng(0))
            self.stamps: list[float] = []

        def process_cloud(self, points: np.ndarray, stamp_s: float, pose: Pose2D | None = None) -> FrameResult:
            self.stamps.append(stamp_s)
            return self.inner.process_cloud(points, stamp_s, pose)

    class SlowArbiter:
        """A 5 Hz arbiter: the loop reads the rate from its config."""

        def __init__(self) -> None:
            self.inner = Arbiter.autonomous(ArbiterConfig(rate_hz=5.0))
            self.stamps: list[float] = []

        @property
        def config(self) -> ArbiterConfig:
            return self.inner.config

        def step(self, now_s: float, *, planner: VelocityCommand | None = None,
                 wheels_mode: SteeringMode | None = None) -> ArbiterOutput:
            self.stamps.append(now_s)
            return self.inner.step(now_s, planner=planner, wheels_mode=wheels_mode)

    pipeline, arbiter = CountingPipeline(), SlowArbiter()
    robot = SimRobot(start=short_world.start_pose(along_m=0.5))
    cfg = LoopConfig(max_time_s=2.0, camera=SMALL)
    res = run_closed_loop(short_world, pipeline, arbiter, robot, np.random.default_rng(0), cfg)
    assert res.end_reason == "timeout"
    schedule = MultiRateSchedule(100.0, {"camera": 30.0, "arbiter": 5.0})
    ticks = 201  # 0 .. 2 s
    assert pipeline.stamps == pytest.approx([n / 100 for n in range(ticks) if schedule.runs("camera", n)])
    assert len(pipeline.stamps) == schedule.count("camera", ticks) == 61 == res.metrics["frames"]
    assert arbiter.stamps == pytest.approx([0.2 * k for k in range(11)])
