"""RowPipeline: clouds and walls through plane fit, filter and controller; bad frames never raise."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest

from support import wall
from vinerow.config import CameraMount
from vinerow.control.interface import ControlInputs, ControlOutput
from vinerow.control.plan import BlockPlan
from vinerow.control.rows import Mission, MissionConfig
from vinerow.control.safety import SafetyConfig
from vinerow.control.tracking import TrackingConfig, TrackingController
from vinerow.errors import ConfigError, InputError
from vinerow.estimation.filters import ConstantVelocityKalman, CVKalmanConfig
from vinerow.geometry import Transform
from vinerow.pipeline import CONTROLLERS, FILTERS, FrameResult, PipelineConfig, RowPipeline
from vinerow.records import ControllerName, Decision, FilterName, Pose2D, StopCause, VelocityCommand

CAM_TO_BASE = Transform.from_mount(CameraMount())


def wall_cloud(distance_m: float, yaw_deg: float, h: int = 48, w: int = 64, noise_m: float = 0.0,
               rng: np.random.Generator | None = None) -> np.ndarray:
    """An organized (H, W, 3) cloud of a vertical wall on the robot's right, in the camera optical frame.

    The robot is yawed ``yaw_deg`` from the wall and base_link is ``distance_m`` from it.
    """
    psi = math.radians(yaw_deg)
    n_base = np.array([-math.sin(psi), -math.cos(psi), 0.0])  # away from the robot, towards the wall
    n_cam = CAM_TO_BASE.rotation.inv().apply(n_base)
    offset = distance_m - float(n_base @ CAM_TO_BASE.translation)  # n_cam . p_cam = offset on the wall
    fx = w / (2 * math.tan(math.radians(87 / 2)))  # D435 depth field of view 87 x 58 deg
    fy = h / (2 * math.tan(math.radians(58 / 2)))
    u, v = np.meshgrid(np.arange(w) - w / 2 + 0.5, np.arange(h) - h / 2 + 0.5)
    rays = np.stack([u / fx, v / fy, np.ones_like(u)], axis=-1)
    t = offset / (rays @ n_cam)
    pts = rays * t[..., None]
    if noise_m and rng is not None:
        pts = pts + rng.normal(0, noise_m, pts.shape)
    return pts.astype(np.float32)




def test_a_cloud_of_a_known_wall_gives_its_distance_and_heading() -> None:
    pipe = RowPipeline(PipelineConfig(filter="none"))
    res = pipe.process_cloud(wall_cloud(0.6, 4.0), 0.0)
    assert isinstance(res, FrameResult)
    assert res.error == ""
    assert res.wall is not None
    assert res.wall.distance_m == pytest.approx(0.6, abs=1e-3)
    assert res.wall.heading_deg == pytest.approx(4.0, abs=0.05)
    assert res.decision is Decision.RIGHT_ROT  # nose 4 deg away from the wall: nx = -0.07 < -nx_in


def test_thesis_chain_converges_to_go_straight_from_x0(rng: np.random.Generator) -> None:
    pipe = RowPipeline(rng=rng)
    decisions = []
    for k in range(60):
        res = pipe.process_cloud(wall_cloud(0.6, 0.0, noise_m=0.002, rng=rng), k / 30)
        decisions.append(res.decision)
    assert decisions[0] is Decision.GO_CLOSER  # x0 has d = 1.5 m (B.7 line 21)
    assert decisions[-1] is Decision.GO_STRAIGHT
    assert res.estimate is not None
    assert res.estimate.distance_m == pytest.approx(0.6, abs=0.01)


def test_tracking_with_cv_filter_on_clouds(rng: np.random.Generator) -> None:
    pipe = RowPipeline(PipelineConfig(filter="cv", controller="tracking"), rng=rng)
    for k in range(10):
        res = pipe.process_cloud(wall_cloud(0.7, 0.0, noise_m=0.002, rng=rng), k / 30)
    assert res.decision in (Decision.TRACK, Decision.SLOW)
    assert res.command.vx_mps > 0
    assert res.command.wz_radps < 0  # 10 cm too far from the wall on the right: steer right


@pytest.mark.parametrize(
    ("cloud", "text"),
    [
        (np.full((48, 64, 3), np.nan, dtype=np.float32), "InvalidCloud"),
        (np.zeros((10, 2)), "InvalidCloud"),
        (np.zeros((0, 3)), "InvalidCloud"),
    ],
)
def test_bad_frames_are_no_measurement_not_exceptions(cloud: np.ndarray, text: str) -> None:
    pipe = RowPipeline()
    res = pipe.process_cloud(cloud, 0.0)
    assert res.plane is None
    assert res.wall is None
    assert text in res.error
    assert res.decision is Decision.STOP  # nothing seen yet: never start blind
    assert res.command.is_zero


def test_ground_plane_is_not_a_wall() -> None:
    # a horizontal plane 0.2 m below the camera (y down in the optical frame), inside the crop
    x, z = np.meshgrid(np.linspace(-0.5, 0.5, 60), np.linspace(0.2, 0.9, 40))
    cloud = np.stack([x, np.full_like(x, 0.2), z], axis=-1).astype(np.float32)
    res = RowPipeline().process_cloud(cloud, 0.0)
    assert res.wall is None
    assert "not a wall" in res.error


def test_lost_camera_slows_then_stops_after_the_blind_limit(rng: np.random.Generator) -> None:
    cfg = PipelineConfig(filter="cv", controller="tracking",
                         tracking=TrackingConfig(safety=SafetyConfig(max_blind_distance_m=0.5)))
    pipe = RowPipeline(cfg, rng=rng)
    t = 0.0
    for _ in range(5):
        res = pipe.process_cloud(wall_cloud(0.6, 0.0), t)
        t += 1 / 30
    assert res.decision is Decision.TRACK
    blocked = np.full((48, 64, 3), np.nan, dtype=np.float32)  # camera blocked: no depth at all
    res = pipe.process_cloud(blocked, t)
    assert res.decision is Decision.SLOW
    assert 0 < res.command.vx_mps < 0.5
    for _ in range(300):
        t += 1 / 30
        res = pipe.process_wall(None, t)
        if res.decision is Decision.STOP:
            break
    assert res.decision is Decision.STOP
    assert "lost row" in res.reason
    assert res.command.is_zero
    # and it stays stopped while nothing is seen
    assert pipe.process_cloud(blocked, t + 1).decision is Decision.STOP


def test_absurd_wall_is_kept_from_the_filter_and_reported() -> None:
    pipe = RowPipeline(PipelineConfig(filter="cv", controller="tracking"))
    for k in range(30):
        pipe.process_wall(wall(0.6, 0.0, k / 30), k / 30)
    res = pipe.process_wall(wall(5.0, 0.0, 1.0), 1.0)
    assert "absurd" in res.error
    assert res.estimate is not None
    assert not res.estimate.measured
    assert res.estimate.distance_m == pytest.approx(0.6, abs=0.01)
    assert res.decision is Decision.SLOW
    end_cap = wall(0.6, 95.0, 1.1)  # the canopy's end face seen sideways after the row end: behind, ignored
    res = pipe.process_wall(end_cap, 1.1)
    assert res.decision is Decision.SLOW
    assert "across the row" in res.error
    res = pipe.process_wall(wall(0.6, 0.0, 1.2), 1.2, obstacle_ahead_m=0.4)  # a forward sensor sees a wall
    assert res.decision is Decision.STOP
    assert "in front" in res.reason


def test_mission_controller_needs_a_pose() -> None:
    plan = BlockPlan(rows=1, spacing_m=2.5, headland_m=6.0)
    pipe = RowPipeline(PipelineConfig(filter="cv", controller="mission", mission=MissionConfig(plan=plan)))
    res = pipe.process_wall(wall(0.6, 0.0), 0.0, pose=Pose2D(0.0, 0.6, 0.0))
    assert res.row_side == 0
    assert res.phase == "follow"
    with pytest.raises(InputError):
        pipe.process_wall(wall(0.6, 0.0), 0.1)


def test_config_and_input_errors() -> None:
    with pytest.raises(ConfigError):
        PipelineConfig(filter="ekf")
    with pytest.raises(ConfigError):
        PipelineConfig(controller="mpc")
    with pytest.raises(ConfigError):
        PipelineConfig(controller="mission")
    with pytest.raises(ConfigError):
        PipelineConfig(min_inliers=0)
    with pytest.raises(ConfigError, match="wall_side"):  # the filter's wall side must be the controller's
        PipelineConfig(filter="cv", controller="tracking", cv_filter=CVKalmanConfig(wall_side="left"))
    pipe = RowPipeline()
    with pytest.raises(InputError):
        pipe.process_wall(wall(0.6, 0.0), math.nan)
    with pytest.raises(InputError):
        pipe.process_wall("wall", 0.0)  # type: ignore[arg-type]
    pipe.process_wall(wall(0.6, 0.0), 1.0)
    with pytest.raises(InputError):
        pipe.process_wall(wall(0.6, 0.0), 0.5)


# --- partial planes and gaps (plane coverage, perception.quality) -------------------------------

CANOPY_Y_M = (-1.0, -0.6)  # world y of the canopy (a 0.4 m thick row); the robot drives along y = 0


def canopy_cloud(pose: Pose2D, boxes: list[tuple[float, float]], h: int = 48, w: int = 64,
                 noise_m: float = 0.003, rng: np.random.Generator | None = None) -> np.ndarray:
    """Organized cloud of canopy blocks ``[x0, x1] x CANOPY_Y_M x [0, 2] m`` (world) seen by the default camera.

    The gaps between the blocks show the blocks' end faces and, beyond, nothing (NaN).
    """
    fx = w / (2 * math.tan(math.radians(87 / 2)))
    fy = h / (2 * math.tan(math.radians(58 / 2)))
    u, v = np.meshgrid(np.arange(w) - w / 2 + 0.5, np.arange(h) - h / 2 + 0.5)
    rays = np.stack([u / fx, v / fy, np.ones_like(u)], axis=-1).reshape(-1, 3)
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    r_wb = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    d = CAM_TO_BASE.rotation.apply(rays) @ r_wb.T
    o = r_wb @ CAM_TO_BASE.translation + np.array([pose.x_m, pose.y_m, 0.0])
    best = np.full(rays.shape[0], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for x0, x1 in boxes:
            lo = np.array([x0, CANOPY_Y_M[0], 0.0])
            hi = np.array([x1, CANOPY_Y_M[1], 2.0])
            t1, t2 = (lo - o) / d, (hi - o) / d
            near = np.nanmax(np.minimum(t1, t2), axis=1)
            far = np.nanmin(np.maximum(t1, t2), axis=1)
            hit = (near <= far) & (near > 0)
            best = np.where(hit & (near < best), near, best)
    pts = rays * best[:, None]
    pts[~np.isfinite(best)] = np.nan
    if rng is not None and noise_m:
        pts = pts + rng.normal(0.0, noise_m, pts.shape)
    return pts.reshape(h, w, 3).astype(np.float32)


def test_a_partial_plane_at_a_gap_edge_is_no_measurement() -> None:
    pipe = RowPipeline(PipelineConfig(filter="cv", controller="tracking"))
    full = pipe.process_cloud(canopy_cloud(Pose2D(0.0, 0.0, 0.0), [(-5.0, 5.0)]), 0.0)
    assert full.wall is not None
    assert full.error == ""
    assert full.coverage is not None
    assert full.coverage > 0.95
    # the face ends 0.1 m ahead of the camera: only part of the view holds the face, the rest its end face
    edge = pipe.process_cloud(canopy_cloud(Pose2D(4.9, 0.0, 0.0), [(-5.0, 5.0)]), 0.1)
    assert edge.plane is not None
    assert edge.wall is None
    assert edge.coverage is not None
    assert edge.coverage < 0.75  # PipelineConfig.min_coverage
    assert "partial plane" in edge.error
    assert edge.decision is not Decision.STOP
    # switched off, the same frame is a measurement
    off = RowPipeline(PipelineConfig(filter="cv", controller="tracking", min_coverage=None))
    res = off.process_cloud(canopy_cloud(Pose2D(4.9, 0.0, 0.0), [(-5.0, 5.0)]), 0.0)
    assert res.wall is not None
    assert res.coverage is None
    with pytest.raises(ConfigError):
        PipelineConfig(min_coverage=1.5)
    with pytest.raises(ConfigError):
        PipelineConfig(quality="q")  # type: ignore[arg-type]


def test_entering_a_side_the_mission_takes_the_face_start_in_a_partial_plane() -> None:
    """0.1 m before the face starts, the face fills ~40 % of the view: a measurement while entering, not later."""
    pose = Pose2D(-0.1, 0.0, 0.0)
    cloud = canopy_cloud(pose, [(0.0, 10.0)])
    mission = MissionConfig(plan=BlockPlan(rows=1, spacing_m=2.5, headland_m=6.0))  # the face 0.6 m to the right
    pipe = RowPipeline(PipelineConfig(filter="cv", controller="mission", mission=mission))
    assert isinstance(pipe.controller, Mission)
    assert pipe.controller.entering  # a mission starts by entering its first side
    res = pipe.process_cloud(cloud, 0.0, pose=pose)
    assert res.coverage is not None
    assert 0.25 < res.coverage < 0.75
    assert res.wall is not None
    assert res.wall.distance_m == pytest.approx(0.6, abs=0.01)
    assert res.phase == "follow"  # the face seen: following from here on
    # the same frame for the tracking controller (no mission, nothing to enter) is a partial plane
    track = RowPipeline(PipelineConfig(filter="cv", controller="tracking")).process_cloud(cloud, 0.0, pose=pose)
    assert track.wall is None
    assert "partial plane" in track.error
    # and so it is for the mission with the entry threshold switched off
    off = RowPipeline(PipelineConfig(filter="cv", controller="mission", mission=mission, entry_min_coverage=None))
    res = off.process_cloud(cloud, 0.0, pose=pose)
    assert res.wall is None
    assert "partial plane" in res.error
    for bad in (-0.1, 1.5, math.nan, True):
        with pytest.raises(ConfigError):
            PipelineConfig(entry_min_coverage=bad)  # type: ignore[arg-type]


def test_the_pipeline_crosses_a_3_m_gap_without_stopping(rng: np.random.Generator) -> None:
    """Closed loop on rendered clouds: canopy, a 3 m gap (x 5..8 m) with its end faces, canopy again."""
    pipe = RowPipeline(PipelineConfig(filter="cv", controller="tracking"), rng=rng)
    boxes = [(-5.0, 5.0), (8.0, 30.0)]
    pose = Pose2D(0.0, 0.02, 0.0)  # 2 cm off the set distance
    dt = 1.0 / 30.0
    cmd_vx = cmd_wz = 0.0
    partial = 0
    errors: list[float] = []
    for k in range(int(60.0 / dt)):
        # the robot executes the previous frame's command (one frame of delay)
        yaw = pose.yaw_rad + cmd_wz * dt
        mid = pose.yaw_rad + 0.5 * cmd_wz * dt
        pose = Pose2D(pose.x_m + cmd_vx * math.cos(mid) * dt, pose.y_m + cmd_vx * math.sin(mid) * dt, yaw)
        res = pipe.process_cloud(canopy_cloud(pose, boxes, rng=rng), k * dt)
        assert res.decision is not Decision.STOP, f"stopped at x = {pose.x_m:.2f} m: {res.reason}"
        partial += "partial plane" in res.error
        cmd_vx, cmd_wz = res.command.vx_mps, res.command.wz_radps
        errors.append(pose.y_m)
        if pose.x_m > 12.0:
            break
    assert pose.x_m > 12.0
    assert partial >= 5  # the gap's edges were seen and rejected
    assert max(abs(e) for e in errors) < 0.08
    assert abs(errors[-1]) < 0.03
    assert res.decision in (Decision.TRACK, Decision.SLOW)
    assert res.error == ""


# --- the registries (docs/architecture.md, "Seams") ----------------------------------------------------


class StraightDriver:
    """The smallest RowController: straight on at a constant speed (the example of docs/architecture.md)."""

    safety = None  # no raw walls to screen before the filter
    entering = False  # no row sides to enter

    def __init__(self, speed_mps: float) -> None:
        self.speed_mps = speed_mps

    def reset(self) -> None:
        pass

    def step(self, inputs: ControlInputs) -> ControlOutput:
        return ControlOutput(VelocityCommand(vx_mps=self.speed_mps), Decision.GO_STRAIGHT, "straight on")


@pytest.fixture
def straight() -> Iterator[str]:
    CONTROLLERS.register("straight", lambda config: StraightDriver(config.tracking.speed_mps))
    yield "straight"
    CONTROLLERS.unregister("straight")


def test_a_registered_controller_runs_in_the_closed_loop(straight: str) -> None:
    from vinerow.sim.scenarios import run_scenario

    assert straight in CONTROLLERS.names(needs_map=False)  # vinerow sim / compare accept it from here on
    result = run_scenario("default", 0, controller=straight, filter_name=FilterName.NONE, speed_mps=0.3,
                          max_time_s=1.5)
    assert result.metrics["controller"] == straight
    assert set(result.decision) == {Decision.GO_STRAIGHT}
    forward = math.hypot(result.x[-1] - result.x[0], result.y[-1] - result.y[0])
    assert 0.05 < forward < 0.3 * 1.5  # ramping up to 0.3 m/s
    pipe = RowPipeline(PipelineConfig(controller=straight, filter=FilterName.NONE))
    out = pipe.process_wall(wall(0.6, 0.0), 0.0)
    assert out.command == VelocityCommand(vx_mps=0.5)
    assert out.cause is None
    assert out.phase == ""


def test_registries_refuse_unknown_and_duplicate_names(straight: str) -> None:
    with pytest.raises(ConfigError, match="unknown controller 'magic'; known controllers: thesis, tracking"):
        PipelineConfig(controller="magic")
    with pytest.raises(ConfigError, match="unknown filter"):
        PipelineConfig(filter="ukf")
    with pytest.raises(ConfigError, match="already registered"):
        CONTROLLERS.register(straight, lambda config: StraightDriver(0.1))
    with pytest.raises(ConfigError, match="non-empty string"):
        FILTERS.register("", lambda config: None)
    with pytest.raises(ConfigError, match="unknown filter"):
        FILTERS.unregister("ukf")
    assert CONTROLLERS.names() == ("thesis", "tracking", "mission", straight)
    assert CONTROLLERS.names(needs_map=True) == ("mission",)
    assert FILTERS.names() == tuple(FilterName)
    with pytest.raises(ConfigError, match=r"needs PipelineConfig\.mission"):
        PipelineConfig(controller=ControllerName.MISSION)


def test_the_factories_apply_the_filters_tweak() -> None:
    """With the thesis filter (covariance not in physical units) the tracking controllers do not slow on sigma."""
    plan = BlockPlan(rows=1, spacing_m=2.5, headland_m=6.0)
    for filt, sigma in ((FilterName.THESIS, None), (FilterName.CV, TrackingConfig().slow_sigma_m)):
        tracking = RowPipeline(PipelineConfig(controller=ControllerName.TRACKING, filter=filt)).controller
        assert isinstance(tracking, TrackingController)
        assert tracking.config.slow_sigma_m == sigma
        mission = RowPipeline(PipelineConfig(controller=ControllerName.MISSION, filter=filt,
                                             mission=MissionConfig(plan=plan))).controller
        assert isinstance(mission, Mission)
        assert mission.tracker.config.slow_sigma_m == sigma
    assert RowPipeline(PipelineConfig(filter=FilterName.NONE)).filter is None
    assert isinstance(RowPipeline(PipelineConfig(filter=FilterName.CV, controller="tracking")).filter,
                      ConstantVelocityKalman)


def test_a_stop_carries_its_cause_through_the_frame_result() -> None:
    pipe = RowPipeline(PipelineConfig(controller=ControllerName.TRACKING, filter=FilterName.NONE))
    assert pipe.process_wall(None, 0.0).cause is StopCause.NO_MEASUREMENT_YET
    assert pipe.process_wall(wall(0.6, 0.0), 0.1, obstacle_ahead_m=0.2).cause is StopCause.OBSTACLE
    tracked = pipe.process_wall(wall(0.6, 0.0), 0.2)
    assert tracked.decision is Decision.TRACK
    assert tracked.cause is None
