"""The closed loop: simulated camera -> RowPipeline -> Arbiter -> SimRobot -> world, in simulated time.

Nothing sleeps and nothing reads the clock (except ``wall_time_s``, measured
by the caller's ``clock``); the same world, config and seed give the same
run.  Time advances in physics ticks (``physics_hz``); camera frames come at
``camera.rate_hz`` and the arbiter ticks at its ``rate_hz``, each on the
first physics tick at or after its due time (integer arithmetic, no drift).

Per camera frame the loop records ground truth (pose, lateral and heading
error against the followed face) beside what the pipeline measured and
filtered, its decision and reason.  A run ends when the robot has passed the
end of the followed face (``row_end``), when it collides with a post, trunk
or the canopy (``collision``: reported, the robot is never moved through),
when it has been stopped by its controller for ``stopped_timeout_s``
(``stopped``), or at ``max_time_s`` (``timeout``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vinerow.config import CameraMount, RobotGeometry
from vinerow.errors import SimulationError
from vinerow.estimation.odometry import OdometryConfig, WheelOdometry
from vinerow.records import DriveCommand, FloatArray, Pose2D, VelocityCommand
from vinerow.sim.camera import CameraConfig, CropHint, DepthCamera
from vinerow.sim.metrics import (
    count_changes,
    face_errors,
    filter_errors,
    path_length_m,
    summarize_errors,
    time_per_label,
)
from vinerow.sim.world import World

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


def _canopy_quads(world: World) -> tuple[FloatArray, np.ndarray]:
    """Canopy between the two faces of each row, one convex quad per present segment, with bboxes; cached."""
    cached = getattr(world, "_canopy_quads", None)
    if cached is not None:
        return cached  # type: ignore[no-any-return]
    quads = []
    rows = []
    for r in range(len(world.spec.rows)):
        left, right = world.face(r, "left"), world.face(r, "right")
        i = np.nonzero(left.present)[0]
        q = np.column_stack([left.xy[i], left.xy[i + 1], right.xy[i + 1], right.xy[i]])
        xs, ys = q[:, 0::2], q[:, 1::2]
        quads.append(np.column_stack([q, xs.min(axis=1), xs.max(axis=1), ys.min(axis=1), ys.max(axis=1)]))
        rows.append(np.full(len(i), r))
    table = (np.ascontiguousarray(np.concatenate(quads)), np.concatenate(rows))
    world._canopy_quads = table  # type: ignore[attr-defined]
    return table


def collision_at(world: World, points: FloatArray) -> str | None:
    """What the footprint points touch: ``"post"``, ``"trunk"``, ``"canopy row<i>"`` or None."""
    from vinerow.sim._raycast import first_contact

    quads, rows = _canopy_quads(world)
    kind, j = first_contact(np.ascontiguousarray(points, dtype=np.float64), world.posts, quads)
    if kind == 1:
        return "post" if world.posts[j, 2] >= world.spec.posts.radius_m - 1e-9 else "trunk"
    if kind == 2:
        return f"canopy row{int(rows[j])}"
    return None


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
    cause: list[Any] = field(default_factory=list)  # FrameResult.cause: a StopCause, or None


def _frame_values(frame: Any) -> tuple[float, float, float, float, str, str]:
    wall = getattr(frame, "wall", None)
    est = getattr(frame, "estimate", None)
    md = float(wall.distance_m) if wall is not None else math.nan
    mh = float(wall.heading_deg) if wall is not None else math.nan
    fd = float(est.distance_m) if est is not None else math.nan
    fh = float(est.heading_deg) if est is not None else math.nan
    decision = getattr(frame, "decision", None)
    reason = getattr(frame, "reason", "") or ""
    label = str(getattr(decision, "value", decision))
    return md, mh, fd, fh, label, str(reason)


def run_closed_loop(
    world: World,
    pipeline: Any,
    arbiter: Any,
    robot: Any,
    rng: np.random.Generator,
    config: LoopConfig = LoopConfig(),
    progress: ProgressCallback | None = None,
    clock: Callable[[], float] = time.perf_counter,
    frame_hook: Callable[[float, np.ndarray, Any], None] | None = None,
    mission: bool = False,
) -> SimResult:
    """Run the loop until the row end, a collision, a standstill or ``max_time_s``.

    ``pipeline`` has ``process_cloud(points, stamp_s) -> FrameResult``;
    ``arbiter`` has ``step(now_s, planner=VelocityCommand | None) -> ArbiterOutput``;
    ``robot`` has ``state`` and ``step(drive, dt_s, soil_at=None) -> RobotState``.
    ``frame_hook(t, cloud, frame)`` sees every rendered cloud (recording).
    ``mission``: the pipeline runs the whole-block mission (it gets the pose
    with every frame; the run ends when its phase is ``done``, not at the end
    of the first face).
    """
    started = clock()
    follow = world.spec.follow
    face = world.followed_face
    forward = follow.face == "left"
    crop = None if config.full_frames else CropHint()
    camera = DepthCamera(config.camera, config.mount, crop=crop, parallel=config.parallel_render)
    dt = 1.0 / config.physics_hz
    cam_hz = config.camera.rate_hz
    ctrl_hz = float(getattr(getattr(arbiter, "config", None), "rate_hz", 10.0))
    n_max = math.ceil(config.max_time_s * config.physics_hz)
    rec = _Recorder()
    cam_k = 0
    ctrl_k = 0
    planner_cmd: VelocityCommand | None = None
    drive = DriveCommand()
    state = robot.state
    collisions: list[dict[str, Any]] = []
    end_reason = "timeout"
    still_since: float | None = None
    mission_done = False
    last_decision = ""
    soil_at = soil_lookup(world)
    end_s = float(face.s_m[-1])
    cloud = np.empty((config.camera.height_px, config.camera.width_px, 3), dtype=np.float32)
    timings = {"render_s": 0.0, "pipeline_s": 0.0, "vehicle_s": 0.0, "frames": 0}
    foot_l, foot_w = config.footprint_m
    n = 0
    odometry = (WheelOdometry(OdometryConfig(geometry=config.geometry), start=state.pose)
                if config.odometry == "encoders" and hasattr(robot, "encoder_reading") else None)
    odo_error_m = 0.0
    for n in range(n_max + 1):
        t = n * dt
        pose = state.pose
        if n * cam_hz >= cam_k * config.physics_hz - 1e-9:
            cam_k += 1
            t0 = clock()
            camera.render(world, pose, rng, full=config.full_frames, out=cloud)
            t1 = clock()
            if odometry is not None:
                odometry.update(robot.encoder_reading())
                odo_pose = odometry.pose
                odo_error_m = max(odo_error_m, math.hypot(odo_pose.x_m - pose.x_m, odo_pose.y_m - pose.y_m))
            else:
                odo_pose = pose  # ground truth as perfect odometry
            frame = pipeline.process_cloud(cloud, t, odo_pose)
            t2 = clock()
            timings["render_s"] += t1 - t0
            timings["pipeline_s"] += t2 - t1
            timings["frames"] += 1
            if frame_hook is not None:
                frame_hook(t, cloud, frame)
            planner_cmd = getattr(frame, "command", None)
            md, mh, fd, fh, decision, reason = _frame_values(frame)
            last_decision = decision
            rec.row_side.append(getattr(frame, "row_side", None))
            rec.phase.append(str(getattr(frame, "phase", "")))
            rec.cause.append(getattr(frame, "cause", None))
            if mission and rec.phase[-1] == "done":
                mission_done = True
            rec.t.append(t)
            rec.x.append(pose.x_m)
            rec.y.append(pose.y_m)
            rec.yaw.append(pose.yaw_rad)
            rec.mode.append(str(getattr(state.mode, "value", state.mode)))
            rec.decision.append(decision)
            rec.reason.append(reason)
            rec.md.append(md)
            rec.mh.append(mh)
            rec.fd.append(fd)
            rec.fh.append(fh)
            if progress is not None and cam_k % 30 == 0:
                if mission or not len(rec.x):
                    progress(t, config.max_time_s)
                else:
                    e = face_errors(face, np.array(rec.x[-1:]), np.array(rec.y[-1:]), np.array(rec.yaw[-1:]),
                                    follow.distance_m, forward)
                    done_m = float(e.along_m[0]) if forward else end_s - float(e.along_m[0])
                    progress(max(t / config.max_time_s * end_s, done_m), end_s)
        t0 = clock()
        if n * ctrl_hz >= ctrl_k * config.physics_hz - 1e-9:
            ctrl_k += 1
            # wheel feedback: the mode the wheels have settled in (None while they turn)
            out = arbiter.step(t, planner=planner_cmd, wheels_mode=getattr(state, "settled_mode", None))
            planner_cmd = None
            drive = out.drive
        state = robot.step(drive, dt, soil_at=soil_at)
        timings["vehicle_s"] += clock() - t0
        pose = state.pose
        if not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.yaw_rad)):
            raise SimulationError(f"robot state diverged at t = {t:.2f} s")
        if n % 2 == 0:
            what = collision_at(world, footprint_points(pose, foot_l, foot_w))
            if what is not None:
                collisions.append({"t_s": round(t + dt, 3), "x_m": pose.x_m, "y_m": pose.y_m, "with": what})
                end_reason = "collision"
                break
        err = face_errors(face, np.array([pose.x_m]), np.array([pose.y_m]), np.array([pose.yaw_rad]),
                          follow.distance_m, forward) if n % 10 == 0 else None
        if err is not None and not mission:
            along = float(err.along_m[0])
            past = along >= end_s - 1e-6 if forward else along <= 1e-6
            if past and not bool(err.inside[0]):
                end_reason = "row_end"
                break
        if mission_done:
            end_reason = "mission_done"
            break
        moving = abs(float(getattr(state, "vx_mps", 0.0))) + abs(float(getattr(state, "vy_mps", 0.0))) + abs(
            float(getattr(state, "wz_radps", 0.0))) > 1e-4
        if last_decision == "stop" and not moving:
            still_since = t if still_since is None else still_since
            if t - still_since >= config.stopped_timeout_s:
                end_reason = "stopped"
                break
        else:
            still_since = None
    sim_time = (n + 1) * dt
    wall_time = clock() - started
    if progress is not None:
        progress(config.max_time_s, config.max_time_s)
    result = _result(world, rec, collisions, end_reason, sim_time, wall_time, forward)
    result.metrics["odometry"] = config.odometry if odometry is not None else "truth"
    result.metrics["odometry_max_error_m"] = round(odo_error_m, 4)  # largest position drift seen at a frame
    result.extra["row_side"] = rec.row_side
    result.extra["phase"] = rec.phase
    result.extra["cause"] = rec.cause
    frames = max(int(timings["frames"]), 1)
    result.extra["timing_ms_per_frame"] = {
        "render": 1e3 * timings["render_s"] / frames,
        "pipeline": 1e3 * timings["pipeline_s"] / frames,
        "vehicle": 1e3 * timings["vehicle_s"] / frames,
    }
    return result


def soil_lookup(world: World) -> Callable[[float, float], Any] | None:
    """``soil_at(x, y)`` for SimRobot: a terramechanics Soil, or None on firm (rigid) ground."""
    spec = world.spec
    names = {spec.soil, *(r.soil for r in spec.soil_regions)}
    if names == {"firm"}:
        return None
    from vinerow.terramechanics.soils import get_soil

    soils = {name: (None if name == "firm" else get_soil(name)) for name in names}

    def soil_at(x_m: float, y_m: float) -> Any:
        return soils[world.soil_at(x_m, y_m)]

    return soil_at


_soil_lookup = soil_lookup  # the name vinerow.ros.sim_node imports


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
