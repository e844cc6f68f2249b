"""The closed loop: simulated camera -> pipeline -> arbiter -> robot -> world, in simulated time.

Nothing sleeps and nothing reads the clock (except ``wall_time_s``, measured
by the caller's ``clock``); the same world, config and seed give the same
run.  Time advances in physics ticks (``physics_hz``); camera frames come at
``camera.rate_hz`` and the arbiter ticks at its ``rate_hz``, each on the
first physics tick at or after its due time
(:class:`~vinerow.sim.schedule.MultiRateSchedule`: integer arithmetic, no drift).
The pipeline, arbiter and robot are anything with the methods of the
:class:`FramePipeline`, :class:`DriveArbiter` and :class:`SimulatedRobot`
protocols (:class:`~vinerow.pipeline.RowPipeline`,
:class:`~vinerow.vehicle.arbiter.Arbiter`, :class:`~vinerow.sim.robot.SimRobot`).

Per camera frame the loop records ground truth (pose, lateral and heading
error against the followed face) beside what the pipeline measured and
filtered, its decision and reason.  A run ends when the robot has passed the
end of the followed face (``row_end``), when it collides with a post, trunk
or the canopy (``collision``: reported, the robot is never moved through),
when it has been stopped by its controller for ``stopped_timeout_s``
(``stopped``), when the mission's phase is ``done`` (``mission_done``), or at
``max_time_s`` (``timeout``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from vinerow.config import CameraMount, RobotGeometry
from vinerow.errors import SimulationError
from vinerow.estimation.odometry import EncoderReading, OdometryConfig, WheelOdometry
from vinerow.records import DriveCommand, FloatArray, Pose2D, SteeringMode, StopCause, VelocityCommand
from vinerow.sim.camera import CameraConfig, CropHint, DepthCamera
from vinerow.sim.metrics import (
    count_changes,
    face_errors,
    filter_errors,
    path_length_m,
    summarize_errors,
    time_per_label,
)
from vinerow.sim.schedule import MultiRateSchedule
from vinerow.sim.world import World

if TYPE_CHECKING:
    from vinerow.pipeline import FrameResult
    from vinerow.sim.contact import SoilAt
    from vinerow.sim.robot import RobotState
    from vinerow.terramechanics.soils import Soil
    from vinerow.vehicle.arbiter import ArbiterOutput

# progress(done, total): metres along the followed face for a single row side (or the simulated
# time over max_time_s if that is further), simulated seconds over max_time_s for a mission
ProgressCallback = Callable[[float, float], None]


ODOMETRY_SOURCES = ("encoders", "truth")


@dataclass(frozen=True)
class LoopConfig:
    """Closed-loop settings (simulator choices; the rates are the thesis's)."""

    physics_hz: float = 100.0
    max_time_s: float = 400.0
    stopped_timeout_s: float = 4.0  # end the run after the robot has stood still this long under a stop command
    full_frames: bool = False  # render every pixel to full range (recording, ROS) instead of the crop's band
    parallel_render: bool = False  # split the rendering over numba threads (pays only on idle cores)
    chassis_length_m: float | None = None  # footprint; None: wheelbase + 2 wheel radii of geometry (1.01 m)
    chassis_width_m: float | None = None  # footprint; None: track + wheel width of geometry (0.66 m)
    camera: CameraConfig = field(default_factory=CameraConfig)
    mount: CameraMount = field(default_factory=CameraMount)
    geometry: RobotGeometry = field(default_factory=RobotGeometry)
    # what the pipeline gets as its pose: "encoders" (wheel odometry from the simulated encoder counters, started
    # at the true start pose: it drifts with slip as on the robot) or "truth" (the simulator's pose, perfect)
    odometry: str = "encoders"

    def __post_init__(self) -> None:
        if self.odometry not in ODOMETRY_SOURCES:
            raise SimulationError(f"LoopConfig.odometry must be one of {ODOMETRY_SOURCES}, got {self.odometry!r}")
        for name in ("physics_hz", "max_time_s", "stopped_timeout_s", "chassis_length_m", "chassis_width_m"):
            v = getattr(self, name)
            if v is None and name.startswith("chassis"):
                continue
            if not (math.isfinite(v) and v > 0):
                raise SimulationError(f"LoopConfig.{name} must be positive, got {v!r}")

    @property
    def footprint_m(self) -> tuple[float, float]:
        """(length, width) of the robot's footprint for the collision check."""
        g = self.geometry
        length = self.chassis_length_m if self.chassis_length_m is not None else g.wheelbase_m + 2 * g.wheel_radius_m
        width = self.chassis_width_m if self.chassis_width_m is not None else g.track_m + g.wheel_width_m
        return float(length), float(width)


@dataclass
class SimResult:
    """Time series (one entry per camera frame) and the run's metrics."""

    world: World
    t: FloatArray
    x: FloatArray
    y: FloatArray
    yaw: FloatArray
    mode: list[str]
    decision: list[str]
    reason: list[str]
    measured_distance_m: FloatArray  # NaN when the frame gave no plane
    measured_heading_deg: FloatArray
    filtered_distance_m: FloatArray
    filtered_heading_deg: FloatArray
    lateral_error_m: FloatArray  # ground truth, vs the followed face and set distance
    heading_error_deg: FloatArray
    along_m: FloatArray
    in_row: np.ndarray
    collisions: list[dict[str, Any]]
    end_reason: str
    metrics: dict[str, Any]
    extra: dict[str, Any] = field(default_factory=dict)

    def trajectory_rows(self) -> list[dict[str, Any]]:
        return [
            {"t": float(self.t[i]), "x": float(self.x[i]), "y": float(self.y[i]), "yaw": float(self.yaw[i]),
             "mode": self.mode[i], "decision": self.decision[i],
             "lateral_error_m": float(self.lateral_error_m[i]), "heading_error_deg": float(self.heading_error_deg[i]),
             "measured_distance_m": float(self.measured_distance_m[i]),
             "filtered_distance_m": float(self.filtered_distance_m[i]),
             "measured_heading_deg": float(self.measured_heading_deg[i]),
             "filtered_heading_deg": float(self.filtered_heading_deg[i])}
            for i in range(len(self.t))
        ]


def footprint_points(pose: Pose2D, length_m: float, width_m: float, per_side: int = 5) -> FloatArray:
    """Points along the robot's rectangular footprint outline, world frame, (N, 2)."""
    hl, hw = length_m / 2, width_m / 2
    s = np.linspace(-1.0, 1.0, per_side)
    local = np.concatenate([
        np.column_stack([s * hl, np.full_like(s, hw)]),
        np.column_stack([s * hl, np.full_like(s, -hw)]),
        np.column_stack([np.full_like(s, hl), s * hw]),
        np.column_stack([np.full_like(s, -hl), s * hw]),
    ])
    c, sn = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    return np.column_stack([pose.x_m + c * local[:, 0] - sn * local[:, 1],
                            pose.y_m + sn * local[:, 0] + c * local[:, 1]])


def collision_at(world: World, points: FloatArray) -> str | None:
    """What the footprint points touch: ``"post"``, ``"trunk"``, ``"canopy row<i>"`` or None."""
    from vinerow.sim._raycast import first_contact

    quads, rows = world.canopy_quads
    kind, j = first_contact(np.ascontiguousarray(points, dtype=np.float64), world.posts, quads)
    if kind == 1:
        return "post" if world.posts[j, 2] >= world.spec.posts.radius_m - 1e-9 else "trunk"
    if kind == 2:
        return f"canopy row{int(rows[j])}"
    return None


class FramePipeline(Protocol):
    """What the loop needs of :class:`vinerow.pipeline.RowPipeline`."""

    def process_cloud(self, points: NDArray[np.floating], stamp_s: float, pose: Pose2D | None = None) -> FrameResult:
        ...


class _RateConfig(Protocol):
    @property
    def rate_hz(self) -> float: ...


class DriveArbiter(Protocol):
    """What the loop needs of :class:`vinerow.vehicle.arbiter.Arbiter`: its tick rate and one tick."""

    @property
    def config(self) -> _RateConfig: ...

    def step(self, now_s: float, *, planner: VelocityCommand | None = None,
             wheels_mode: SteeringMode | None = None) -> ArbiterOutput:
        ...


class SimulatedRobot(Protocol):
    """What the loop needs of :class:`vinerow.sim.robot.SimRobot`."""

    @property
    def state(self) -> RobotState: ...

    def step(self, drive: DriveCommand, dt_s: float, soil_at: SoilAt | None = None) -> RobotState: ...

    def encoder_reading(self, measured_steer: bool = True) -> EncoderReading: ...


FrameHook = Callable[[float, NDArray[np.float32], "FrameResult"], None]  # (t, cloud, frame) of every frame


@dataclass
class _Recorder:
    t: list[float] = field(default_factory=list)
    x: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    yaw: list[float] = field(default_factory=list)
    mode: list[str] = field(default_factory=list)
    decision: list[str] = field(default_factory=list)
    reason: list[str] = field(default_factory=list)
    md: list[float] = field(default_factory=list)
    mh: list[float] = field(default_factory=list)
    fd: list[float] = field(default_factory=list)
    fh: list[float] = field(default_factory=list)
    row_side: list[int | None] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    cause: list[StopCause | None] = field(default_factory=list)  # FrameResult.cause

    def add(self, t: float, pose: Pose2D, mode: SteeringMode, frame: FrameResult) -> None:
        """One camera frame: the true pose and mode before it, what the pipeline measured, filtered and decided."""
        wall, est = frame.wall, frame.estimate
        self.row_side.append(frame.row_side)
        self.phase.append(frame.phase)
        self.cause.append(frame.cause)
        self.t.append(t)
        self.x.append(pose.x_m)
        self.y.append(pose.y_m)
        self.yaw.append(pose.yaw_rad)
        self.mode.append(mode.value)
        self.decision.append(frame.decision.value)
        self.reason.append(frame.reason)
        self.md.append(float(wall.distance_m) if wall is not None else math.nan)
        self.mh.append(float(wall.heading_deg) if wall is not None else math.nan)
        self.fd.append(float(est.distance_m) if est is not None else math.nan)
        self.fh.append(float(est.heading_deg) if est is not None else math.nan)


@dataclass
class _RunState:
    """What changes over a run besides the recorded frames."""

    state: RobotState
    planner_cmd: VelocityCommand | None = None  # the last frame's command, until the arbiter takes it
    drive: DriveCommand = field(default_factory=DriveCommand)
    frames: int = 0
    last_decision: str = ""
    mission_done: bool = False
    still_since_s: float | None = None
    odometry_error_m: float = 0.0  # largest position drift of the odometry seen at a frame
    collisions: list[dict[str, Any]] = field(default_factory=list)
    render_s: float = 0.0
    pipeline_s: float = 0.0
    vehicle_s: float = 0.0


class _ClosedLoop:
    """The parts of one run: the camera frame, the vehicle tick, the end checks and the result."""

    def __init__(self, world: World, pipeline: FramePipeline, arbiter: DriveArbiter, robot: SimulatedRobot,
                 rng: np.random.Generator, config: LoopConfig, progress: ProgressCallback | None,
                 clock: Callable[[], float], frame_hook: FrameHook | None, mission: bool) -> None:
        self.faults = None
        if world.spec.faults:  # docs/reliability.md: the faults wrap the parts, the robot's side detects them
            from vinerow.sim.faults import FaultHarness

            self.faults = FaultHarness(world, pipeline, arbiter, robot, config)  # type: ignore[arg-type]
            pipeline, arbiter, robot = self.faults.pipeline, self.faults.arbiter, self.faults.robot
        self.world, self.pipeline, self.arbiter, self.robot, self.rng = world, pipeline, arbiter, robot, rng
        self.config, self.progress, self.clock, self.frame_hook, self.mission = config, progress, clock, frame_hook, \
            mission
        self.face = world.followed_face
        self.forward = world.spec.follow.face == "left"
        self.end_s = float(self.face.s_m[-1])
        crop = None if config.full_frames else CropHint()
        self.camera = DepthCamera(config.camera, config.mount, crop=crop, parallel=config.parallel_render)
        self.cloud = np.empty((config.camera.height_px, config.camera.width_px, 3), dtype=np.float32)
        self.dt_s = 1.0 / config.physics_hz
        self.schedule = MultiRateSchedule(config.physics_hz,
                                          {"camera": config.camera.rate_hz, "arbiter": arbiter.config.rate_hz})
        self.soil_at = soil_lookup(world)
        self.footprint_m = config.footprint_m
        self.run = _RunState(robot.state)
        self.rec = _Recorder()
        self.odometry = (WheelOdometry(OdometryConfig(geometry=config.geometry), start=self.run.state.pose)
                         if config.odometry == "encoders" else None)

    def camera_frame(self, t: float) -> None:
        """Render at the true pose, run the pipeline on the odometry pose, record; report progress."""
        run, clock = self.run, self.clock
        pose = run.state.pose
        run.frames += 1
        t0 = clock()
        self.camera.render(self.world, pose, self.rng, full=self.config.full_frames, out=self.cloud)
        t1 = clock()
        if self.odometry is not None:
            self.odometry.update(self.robot.encoder_reading())
            odo_pose = self.odometry.pose
            run.odometry_error_m = max(run.odometry_error_m,
                                       math.hypot(odo_pose.x_m - pose.x_m, odo_pose.y_m - pose.y_m))
        else:
            odo_pose = pose  # ground truth as perfect odometry
        frame = self.pipeline.process_cloud(self.cloud, t, odo_pose)
        t2 = clock()
        run.render_s += t1 - t0
        run.pipeline_s += t2 - t1
        if self.frame_hook is not None:
            self.frame_hook(t, self.cloud, frame)
        run.planner_cmd = frame.command
        self.rec.add(t, pose, run.state.mode, frame)
        run.last_decision = self.rec.decision[-1]
        if self.mission and frame.phase == "done":
            run.mission_done = True
        if self.progress is not None and run.frames % 30 == 0:
            self._report_progress(t)

    def _report_progress(self, t: float) -> None:
        assert self.progress is not None
        max_time_s = self.config.max_time_s
        if self.mission:
            self.progress(t, max_time_s)
            return
        rec, follow = self.rec, self.world.spec.follow
        e = face_errors(self.face, np.array(rec.x[-1:]), np.array(rec.y[-1:]), np.array(rec.yaw[-1:]),
                        follow.distance_m, self.forward)
        done_m = float(e.along_m[0]) if self.forward else self.end_s - float(e.along_m[0])
        self.progress(max(t / max_time_s * self.end_s, done_m), self.end_s)

    def vehicle_step(self, tick: int, t: float) -> Pose2D:
        """The arbiter when it is due (with the wheels' settled mode as feedback), then one physics step."""
        run = self.run
        t0 = self.clock()
        if self.schedule.runs("arbiter", tick):
            out = self.arbiter.step(t, planner=run.planner_cmd, wheels_mode=run.state.settled_mode)
            run.planner_cmd = None
            run.drive = out.drive
        run.state = self.robot.step(run.drive, self.dt_s, soil_at=self.soil_at)
        run.vehicle_s += self.clock() - t0
        pose = run.state.pose
        if not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.yaw_rad)):
            raise SimulationError(f"robot state diverged at t = {t:.2f} s")
        return pose

    def end_reason(self, tick: int, t: float, pose: Pose2D) -> str | None:
        """Why the run ends after this tick (collision, row end, mission done, stopped), or None."""
        run = self.run
        if tick % 2 == 0:
            what = collision_at(self.world, footprint_points(pose, *self.footprint_m))
            if what is not None:
                run.collisions.append({"t_s": round(t + self.dt_s, 3), "x_m": pose.x_m, "y_m": pose.y_m,
                                       "with": what})
                return "collision"
        if tick % 10 == 0 and not self.mission:
            err = face_errors(self.face, np.array([pose.x_m]), np.array([pose.y_m]), np.array([pose.yaw_rad]),
                              self.world.spec.follow.distance_m, self.forward)
            along = float(err.along_m[0])
            past = along >= self.end_s - 1e-6 if self.forward else along <= 1e-6
            if past and not bool(err.inside[0]):
                return "row_end"
        if run.mission_done:
            return "mission_done"
        s = run.state
        moving = abs(s.vx_mps) + abs(s.vy_mps) + abs(s.wz_radps) > 1e-4
        if run.last_decision == "stop" and not moving:
            run.still_since_s = t if run.still_since_s is None else run.still_since_s
            if t - run.still_since_s >= self.config.stopped_timeout_s:
                return "stopped"
        else:
            run.still_since_s = None
        return None

    def result(self, end_reason: str, sim_time_s: float, wall_time_s: float) -> SimResult:
        """The recorded frames and the metrics, with the odometry drift, mission series and stage timings."""
        run = self.run
        result = _result(self.world, self.rec, run.collisions, end_reason, sim_time_s, wall_time_s, self.forward)
        result.metrics["odometry"] = self.config.odometry
        result.metrics["odometry_max_error_m"] = round(run.odometry_error_m, 4)
        if self.faults is not None:
            result.metrics["faults"] = self.faults.summary(len(run.collisions), sim_time_s, run.state.pose)
        result.extra["row_side"] = self.rec.row_side
        result.extra["phase"] = self.rec.phase
        result.extra["cause"] = self.rec.cause
        frames = max(run.frames, 1)
        result.extra["timing_ms_per_frame"] = {
            "render": 1e3 * run.render_s / frames,
            "pipeline": 1e3 * run.pipeline_s / frames,
            "vehicle": 1e3 * run.vehicle_s / frames,
        }
        return result


def run_closed_loop(
    world: World,
    pipeline: FramePipeline,
    arbiter: DriveArbiter,
    robot: SimulatedRobot,
    rng: np.random.Generator,
    config: LoopConfig = LoopConfig(),
    progress: ProgressCallback | None = None,
    clock: Callable[[], float] = time.perf_counter,
    frame_hook: FrameHook | None = None,
    mission: bool = False,
) -> SimResult:
    """Run the loop until the row end, a collision, a standstill or ``max_time_s``.

    Per physics tick: a camera frame when one is due (``config.camera.rate_hz``),
    the arbiter when it is due (``arbiter.config.rate_hz``), then one robot step
    and the end checks.  ``frame_hook(t, cloud, frame)`` sees every rendered
    cloud (recording).  ``mission``: the pipeline runs the whole-block mission
    (the run ends when its phase is ``done``, not at the end of the first face).
    """
    started = clock()
    loop = _ClosedLoop(world, pipeline, arbiter, robot, rng, config, progress, clock, frame_hook, mission)
    end_reason = "timeout"
    n = 0
    for n in range(math.ceil(config.max_time_s * config.physics_hz) + 1):
        t = n * loop.dt_s
        if loop.schedule.runs("camera", n):
            loop.camera_frame(t)
        pose = loop.vehicle_step(n, t)
        why = loop.end_reason(n, t, pose)
        if why is not None:
            end_reason = why
            break
    sim_time = (n + 1) * loop.dt_s
    wall_time = clock() - started
    if progress is not None:
        progress(config.max_time_s, config.max_time_s)
    return loop.result(end_reason, sim_time, wall_time)


def soil_lookup(world: World) -> SoilAt | None:
    """``soil_at(x, y)`` for SimRobot: a terramechanics Soil, or None on firm (rigid) ground."""
    spec = world.spec
    names = {spec.soil, *(r.soil for r in spec.soil_regions)}
    if names == {"firm"}:
        return None
    from vinerow.terramechanics.soils import get_soil

    soils = {name: (None if name == "firm" else get_soil(name)) for name in names}

    def soil_at(x_m: float, y_m: float) -> Soil | None:
        return soils[world.soil_at(x_m, y_m)]

    return soil_at


def _result(world: World, rec: _Recorder, collisions: list[dict[str, Any]], end_reason: str, sim_time: float,
            wall_time: float, forward: bool) -> SimResult:
    follow = world.spec.follow
    face = world.followed_face
    x, y, yaw = np.array(rec.x), np.array(rec.y), np.array(rec.yaw)
    if len(x):
        err = face_errors(face, x, y, yaw, follow.distance_m, forward)
        lat, head, along, inside = err.lateral_m, err.heading_rad, err.along_m, err.inside
    else:
        lat = head = along = np.zeros(0)
        inside = np.zeros(0, dtype=bool)
    t = np.array(rec.t)
    summary = summarize_errors(lat[inside], head[inside])
    filt = filter_errors(t, np.array(rec.md), np.array(rec.fd), np.array(rec.fh), follow.distance_m + lat,
                         np.degrees(head), inside)
    metrics: dict[str, Any] = {
        "sim_time_s": round(sim_time, 3),
        "wall_time_s": round(wall_time, 3),
        "realtime_factor": round(sim_time / wall_time, 2) if wall_time > 0 else math.inf,
        **summary,
        "mode_changes": count_changes(rec.mode),
        "collisions": len(collisions),
        "distance_m": round(path_length_m(x, y), 3),
        **filt,
        "frames": len(t),
        "frames_without_plane": int(np.sum(~np.isfinite(np.array(rec.md)))) if len(t) else 0,
        "end_reason": end_reason,
        "time_per_action_s": time_per_label(t, rec.decision),
        "time_per_mode_s": time_per_label(t, rec.mode),
        "followed_face": face.name,
    }
    return SimResult(
        world=world, t=t, x=x, y=y, yaw=yaw, mode=rec.mode, decision=rec.decision, reason=rec.reason,
        measured_distance_m=np.array(rec.md), measured_heading_deg=np.array(rec.mh),
        filtered_distance_m=np.array(rec.fd), filtered_heading_deg=np.array(rec.fh),
        lateral_error_m=lat, heading_error_deg=np.degrees(head), along_m=along, in_row=inside,
        collisions=collisions, end_reason=end_reason, metrics=metrics,
    )
