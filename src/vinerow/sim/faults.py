"""Faults in the field, injected into a closed-loop run: the camera, the encoders, a wheel's drive, the steering,
the gamepad and the clock (docs/reliability.md, "Faults in the field"; docs/world-format.md, "faults").

A fault is a :class:`FaultSpec`: a kind, the simulated time it starts (``start_s``), a parameter and, for the
wheel faults, the wheel.  :class:`FaultHarness` wraps the run's pipeline, arbiter and robot (the loop builds it
when the world has faults) and injects each fault on the simulator's side only:

=================== ============================================================== ===========================
kind                what happens from ``start_s`` on                               param (default)
=================== ============================================================== ===========================
none                nothing (the robot's monitors are wired as for a fault)         -
camera_stop         no more frames                                                 -
camera_freeze       the same frame again and again (fresh stamps)                  -
camera_late         each frame arrives ``param`` s after its stamp                 delay_s (0.5)
camera_burst        frames held back and delivered together every ``param`` s      period_s (1.0)
encoder_stuck       the wheel's counter stops                                      -
encoder_backwards   the wheel's counter counts backwards                           -
drive_fail          the wheel's drive turns it at ``param`` of its command         fraction (0.3; 0: stalled)
drive_slip          the wheel spins ``param`` more than it travels (its encoder)   extra (0.5)
mode_stuck          the wheels never reach a new steering mode                     -
gamepad_unplugged   the gamepad (a dead man in auto mode) stops sending            -
clock_jump          the robot's clock (camera stamps, arbiter) jumps by ``param``  seconds (10.0; < 0: back)
=================== ============================================================== ===========================

The detection is the robot's own, from sensors, odometry and stamps only: the pipeline's stream checks
(:class:`vinerow.control.safety.FrameMonitor`, turned on by ``received_s``), the wheel check
(:class:`vinerow.estimation.odometry.WheelCheck`, fed the encoder readings at the arbiter's rate and passed to
the arbiter as ``fault``) and the arbiter's dead men, mode-change timeout and clock check.  The harness
watches the causes they report (``FrameResult.cause``, ``ArbiterOutput.cause``) and the ground truth, and
:meth:`FaultHarness.summary` is ``metrics["faults"]``: per fault when and how far after its start it was
detected, by which cause, where the robot came to rest, its distance to the nearest canopy there, whether
it moved during a mode change, and the outcome.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from vinerow.errors import InvalidWorld, SimulationError
from vinerow.estimation.odometry import WHEEL_NAMES, EncoderReading, OdometryConfig, WheelCheck, unwrap_delta
from vinerow.records import Decision, DriveCommand, FloatArray, Pose2D, SteeringMode, StopCause, VelocityCommand
from vinerow.sim.encoders import wrap_counter

if TYPE_CHECKING:
    from vinerow.pipeline import FrameResult
    from vinerow.sim.contact import SoilAt
    from vinerow.sim.loop import LoopConfig
    from vinerow.sim.robot import RobotState, SimRobot
    from vinerow.sim.world import World
    from vinerow.vehicle.arbiter import Arbiter, ArbiterOutput


@dataclass(frozen=True)
class _Kind:
    param: str | None = None  # the parameter's name, None: the kind takes none
    default: float = 0.0
    low: float = -math.inf  # the parameter's range, low < param <= high (low_closed: low <= param)
    high: float = math.inf
    low_closed: bool = False
    wheel: bool = False


FAULT_KINDS: dict[str, _Kind] = {
    "none": _Kind(),
    "camera_stop": _Kind(),
    "camera_freeze": _Kind(),
    "camera_late": _Kind("delay_s", 0.5, 0.0, 60.0),
    "camera_burst": _Kind("period_s", 1.0, 0.0, 60.0),
    "encoder_stuck": _Kind(wheel=True),
    "encoder_backwards": _Kind(wheel=True),
    "drive_fail": _Kind("fraction", 0.3, 0.0, 1.0, low_closed=True, wheel=True),
    "drive_slip": _Kind("extra", 0.5, 0.0, 10.0, wheel=True),
    "mode_stuck": _Kind(),
    "gamepad_unplugged": _Kind(),
    "clock_jump": _Kind("seconds", 10.0, -1e6, 1e6),
}
DEFAULT_START_S = 5.0
MAX_START_S = 1e6
MAX_FAULTS = 16
CAMERA_KINDS = ("camera_stop", "camera_freeze", "camera_late", "camera_burst")
FAULT_SYNTAX = "KIND[@WHEEL][:START_S[:PARAM]]"


@dataclass(frozen=True)
class FaultSpec:
    """One injected fault; ``param`` None means the kind's default, ``wheel`` is for the wheel faults."""

    kind: str
    start_s: float = DEFAULT_START_S
    param: float | None = None
    wheel: str = "FL"

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise InvalidWorld(f"fault kind {self.kind!r} is unknown; known kinds: {', '.join(FAULT_KINDS)}")
        info = FAULT_KINDS[self.kind]
        s = self.start_s
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not 0.0 <= s <= MAX_START_S:
            raise InvalidWorld(f"fault {self.kind}: start_s must be a number of seconds in [0, {MAX_START_S:g}], "
                               f"got {s!r}")
        if self.wheel not in WHEEL_NAMES:
            raise InvalidWorld(f"fault {self.kind}: wheel must be one of {', '.join(WHEEL_NAMES)}, got {self.wheel!r}")
        if self.param is None:
            return
        if info.param is None:
            raise InvalidWorld(f"fault {self.kind} takes no parameter, got {self.param!r}")
        p = self.param
        ok = (not isinstance(p, bool) and isinstance(p, (int, float)) and math.isfinite(p) and p <= info.high
              and (p >= info.low if info.low_closed else p > info.low))
        if not ok or (self.kind == "clock_jump" and p == 0.0):
            bracket = "[" if info.low_closed else "("
            extra = ", not 0" if self.kind == "clock_jump" else ""
            raise InvalidWorld(f"fault {self.kind}: {info.param} must be a number in {bracket}{info.low:g}, "
                               f"{info.high:g}]{extra}, got {p!r}")

    @property
    def value(self) -> float:
        """The parameter, or the kind's default."""
        return FAULT_KINDS[self.kind].default if self.param is None else float(self.param)

    @property
    def label(self) -> str:
        """The fault in the option's syntax, with every value: ``drive_fail@FL:5:0.3``."""
        info = FAULT_KINDS[self.kind]
        head = f"{self.kind}@{self.wheel}" if info.wheel else self.kind
        return f"{head}:{self.start_s:g}" + (f":{self.value:g}" if info.param is not None else "")


def parse_fault(text: str) -> FaultSpec:
    """A fault from the option's syntax ``KIND[@WHEEL][:START_S[:PARAM]]`` (``camera_late:3:0.8``,
    ``encoder_stuck@RR:4``); :class:`~vinerow.errors.InvalidWorld` in one line otherwise."""
    parts = text.strip().split(":")
    if len(parts) > 3 or not parts[0]:
        raise InvalidWorld(f"fault {text!r}: expected {FAULT_SYNTAX}")
    kind, _, wheel = parts[0].partition("@")
    if wheel and kind in FAULT_KINDS and not FAULT_KINDS[kind].wheel:
        raise InvalidWorld(f"fault {text!r}: {kind} is not a wheel fault (no @WHEEL)")
    numbers: list[float] = []
    for name, part in zip(("START_S", "PARAM"), parts[1:], strict=False):
        try:
            numbers.append(float(part))
        except ValueError:
            raise InvalidWorld(f"fault {text!r}: {name} {part!r} is not a number") from None
    start = numbers[0] if numbers else DEFAULT_START_S
    param = numbers[1] if len(numbers) > 1 else None
    return FaultSpec(kind, start, param, wheel or "FL")


def fault_from_dict(obj: Any, where: str) -> FaultSpec:
    """A fault from the world file: ``{"kind": ..., "start_s": ..., "param": ..., "wheel": ...}``."""
    if not isinstance(obj, dict):
        raise InvalidWorld(f"{where} must be an object with a kind, got {obj!r:.80}")
    unknown = set(obj) - {"kind", "start_s", "param", "wheel"}
    if unknown:
        raise InvalidWorld(f"{where}: unknown field {sorted(unknown)[0]!r} (kind, start_s, param, wheel)")
    kind = obj.get("kind")
    if not isinstance(kind, str):
        raise InvalidWorld(f"{where}.kind must be a string, got {kind!r:.80}")
    wheel = obj.get("wheel", "FL")
    if "wheel" in obj and kind in FAULT_KINDS and not FAULT_KINDS[kind].wheel:
        raise InvalidWorld(f"{where}: {kind} is not a wheel fault (no wheel)")
    try:
        return FaultSpec(kind, obj.get("start_s", DEFAULT_START_S), obj.get("param"), wheel)
    except InvalidWorld as exc:
        raise InvalidWorld(f"{where}: {exc}") from None


def fault_to_dict(fault: FaultSpec) -> dict[str, Any]:
    out: dict[str, Any] = {"kind": fault.kind, "start_s": fault.start_s}
    if fault.param is not None:
        out["param"] = fault.param
    if FAULT_KINDS[fault.kind].wheel:
        out["wheel"] = fault.wheel
    return out


class _LivePipeline(Protocol):
    def process_cloud(self, points: NDArray[np.floating], stamp_s: float, pose: Pose2D | None = None,
                      obstacle_ahead_m: float | None = None, received_s: float | None = None) -> FrameResult:
        ...


class _Drive(Protocol):
    def __call__(self, rim_mps: FloatArray, dt_s: float) -> FloatArray: ...


_NO_FRAME = VelocityCommand()  # the command of a frame that never arrived: the arbiter gets nothing


@dataclass
class _Track:
    """What the harness saw of one fault."""

    fault: FaultSpec
    path_at_start_m: float | None = None
    detected_at_s: float | None = None
    path_at_detection_m: float = 0.0
    cause: StopCause | None = None
    reason: str = ""


def canopy_distance_m(world: World, points: FloatArray) -> float:
    """Smallest distance (m) from ``points`` (N, 2) to a canopy face (gaps excluded)."""
    best = math.inf
    for face in world.faces:
        a, b = face.xy[:-1][face.present], face.xy[1:][face.present]
        if not len(a):
            continue
        ab = b - a
        length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
        rel = points[:, None, :] - a[None, :, :]
        u = np.clip(np.einsum("pij,ij->pi", rel, ab) / length2, 0.0, 1.0)
        d = rel - u[:, :, None] * ab[None, :, :]
        best = min(best, float(np.sqrt(np.min(np.einsum("pij,pij->pi", d, d)))))
    return best


class FaultHarness:
    """The faults of ``world.spec.faults`` around one run's pipeline, arbiter and robot (see the module doc)."""

    def __init__(self, world: World, pipeline: _LivePipeline, arbiter: Arbiter, robot: SimRobot,
                 config: LoopConfig) -> None:
        from vinerow.vehicle.arbiter import Arbiter as _Arbiter

        faults = world.spec.faults
        if not isinstance(arbiter, _Arbiter):
            raise SimulationError("faults need the vehicle's Arbiter (vinerow.vehicle.arbiter)")
        self.world, self.config = world, config
        self.tracks = [_Track(f) for f in faults]
        kinds = [f.kind for f in faults]
        if "gamepad_unplugged" in kinds:  # the operator's pad is a dead man in auto mode
            arbiter = _Arbiter.autonomous(replace(arbiter.config, joy_required_in_auto=True), arbiter.geometry)
        self.pipeline = FaultyFrames(pipeline, self)
        self.robot = FaultyRobot(robot, self)
        self.arbiter = FaultyArbiter(arbiter, self, WheelCheck(odometry=OdometryConfig(geometry=config.geometry)))
        self.path_m = 0.0
        self.rest_since_s: float | None = 0.0
        self.rest_pose = robot.state.pose
        self.mode_change_motion_s = 0.0

    def active(self, kind: str, t: float) -> FaultSpec | None:
        """The first fault of ``kind`` that has started at ``t``, or None."""
        for track in self.tracks:
            if track.fault.kind == kind and t >= track.fault.start_s - 1e-9:
                return track.fault
        return None

    def clock_offset_s(self, t: float) -> float:
        fault = self.active("clock_jump", t)
        return fault.value if fault is not None else 0.0

    def observe(self, t: float, cause: StopCause | None, reason: str) -> None:
        """A cause the robot reported at ``t``: the detection of every started fault not detected yet."""
        if cause is None:
            return
        for track in self.tracks:
            if track.detected_at_s is None and t >= track.fault.start_s - 1e-9:
                track.detected_at_s, track.cause, track.reason = t, cause, reason
                track.path_at_detection_m = self.path_m

    def after_step(self, before: Pose2D, state: RobotState, dt_s: float) -> None:
        """Ground truth after a physics step: path length, rest, motion during a mode change."""
        pose = state.pose
        self.path_m += math.hypot(pose.x_m - before.x_m, pose.y_m - before.y_m)
        moving = abs(state.vx_mps) + abs(state.vy_mps) + abs(state.wz_radps) > 1e-4
        if moving:
            self.rest_since_s = None
            if state.transitioning:
                self.mode_change_motion_s += dt_s
        elif self.rest_since_s is None:
            self.rest_since_s, self.rest_pose = state.stamp_s, pose
        for track in self.tracks:
            if track.path_at_start_m is None and state.stamp_s >= track.fault.start_s - 1e-9:
                track.path_at_start_m = self.path_m

    def summary(self, collisions: int, end_s: float, end_pose: Pose2D) -> list[dict[str, Any]]:
        """``metrics["faults"]``: one entry per fault (see the module doc)."""
        from vinerow.sim.loop import footprint_points

        at_rest = self.rest_since_s is not None
        stop_pose = self.rest_pose if at_rest else end_pose
        gap_m = canopy_distance_m(self.world, footprint_points(stop_pose, *self.config.footprint_m))
        out = []
        for track in self.tracks:
            f = track.fault
            entry: dict[str, Any] = {"fault": f.label, "kind": f.kind, "start_s": f.start_s}
            if FAULT_KINDS[f.kind].param is not None:
                entry["param"] = f.value
            detected = track.detected_at_s is not None
            stopped_at = self.rest_since_s if at_rest else None
            entry.update({
                "detected": detected,
                "cause": str(track.cause) if track.cause is not None else None,
                "reason": track.reason,
                "detected_after_s": round(track.detected_at_s - f.start_s, 3) if track.detected_at_s is not None
                else None,
                "detected_after_m": round(track.path_at_detection_m - (track.path_at_start_m or 0.0), 3)
                if detected else None,
                "stopped_at_s": round(stopped_at, 3) if stopped_at is not None else None,
                "canopy_distance_m": round(gap_m, 3),
                "mode_change_motion_s": round(self.mode_change_motion_s, 3),
                "outcome": self._outcome(track, collisions, end_s, stopped_at),
            })
            out.append(entry)
        return out

    def _outcome(self, track: _Track, collisions: int, end_s: float, stopped_at: float | None) -> str:
        """collision, motion_in_mode_change, not_started, undetected / no_alarm, safe_stop, degraded or false_alarm."""
        if collisions:
            return "collision"
        if self.mode_change_motion_s > 0.0:
            return "motion_in_mode_change"
        if track.fault.start_s > end_s:
            return "not_started"
        if track.fault.kind == "none":
            return "no_alarm" if track.detected_at_s is None else "false_alarm"
        if track.detected_at_s is None:
            return "undetected"
        return "safe_stop" if stopped_at is not None else "degraded"


class FaultyFrames:
    """The camera's output as the pipeline receives it: stopped, frozen, late or in bursts; stamps on the
    robot's (possibly jumping) clock, each frame with ``received_s`` so the pipeline checks the stream."""

    def __init__(self, inner: _LivePipeline, harness: FaultHarness) -> None:
        self.inner, self.harness = inner, harness
        self._queue: deque[tuple[float, NDArray[np.floating], Pose2D | None]] = deque()
        self._frozen: NDArray[np.floating] | None = None
        self._burst_s: float | None = None
        self._last: FrameResult | None = None

    def process_cloud(self, points: NDArray[np.floating], stamp_s: float, pose: Pose2D | None = None) -> FrameResult:
        h, t = self.harness, stamp_s
        delivered = None
        for frame_t, cloud, frame_pose in self._deliveries(points, t, pose):
            delivered = self.inner.process_cloud(cloud, frame_t + h.clock_offset_s(frame_t), frame_pose,
                                                 received_s=t + h.clock_offset_s(t))
            h.observe(t, delivered.cause, delivered.reason)
        if delivered is None:
            return self._no_frame(t)
        self._last = delivered
        return delivered

    def _deliveries(self, points: NDArray[np.floating], t: float,
                    pose: Pose2D | None) -> list[tuple[float, NDArray[np.floating], Pose2D | None]]:
        h = self.harness
        if h.active("camera_stop", t) is not None:
            return []
        if h.active("camera_freeze", t) is not None:
            if self._frozen is None:
                self._frozen = points.copy()
            return [(t, self._frozen, pose)]
        late, burst = h.active("camera_late", t), h.active("camera_burst", t)
        if late is None and burst is None:
            return [(t, points, pose)]
        self._queue.append((t, points.copy(), pose))
        if late is not None:
            due = []
            while self._queue and self._queue[0][0] + late.value <= t + 1e-9:
                due.append(self._queue.popleft())
            return due
        assert burst is not None
        if self._burst_s is None:
            self._burst_s = t
        if t - self._burst_s < burst.value - 1e-9:
            return []
        self._burst_s = t
        due = list(self._queue)
        self._queue.clear()
        return due

    def _no_frame(self, t: float) -> FrameResult:
        from vinerow.pipeline import FrameResult

        why = "no frame delivered (camera fault)"
        if self._last is None:
            return FrameResult(t, None, None, None, _NO_FRAME, Decision.STOP, why, why)
        return replace(self._last, stamp_s=t, plane=None, wall=None, estimate=None, command=_NO_FRAME, reason=why,
                       error=why, coverage=None)


class FaultyArbiter:
    """The arbiter with the robot-side wheel check, the gamepad (while plugged in) and the robot's clock."""

    def __init__(self, inner: Arbiter, harness: FaultHarness, wheel_check: WheelCheck) -> None:
        self.inner, self.harness, self.wheel_check = inner, harness, wheel_check
        self.pad = harness.active("gamepad_unplugged", math.inf) is not None

    @property
    def config(self) -> Any:
        return self.inner.config

    def step(self, now_s: float, *, planner: VelocityCommand | None = None,
             wheels_mode: SteeringMode | None = None) -> ArbiterOutput:
        from vinerow.vehicle.teleop import JoyState

        h = self.harness
        joy = None
        if self.pad and h.active("gamepad_unplugged", now_s) is None:
            axes = [0.0] * 8
            axes[4] = axes[5] = 1.0  # triggers at rest: the pad is connected and nothing is pressed
            joy = JoyState(now_s, tuple(axes), (0,) * 15)
        fault = self.wheel_check.update(h.robot.encoder_reading())
        out = self.inner.step(now_s + h.clock_offset_s(now_s), joy=joy,
                              planner=None if planner is _NO_FRAME else planner, wheels_mode=wheels_mode, fault=fault)
        h.observe(now_s, out.cause, out.reason)
        return out


class FaultyRobot:
    """The simulated robot with a wheel's encoder or drive faulty and steering that may never finish a change."""

    def __init__(self, inner: SimRobot, harness: FaultHarness) -> None:
        from vinerow.sim.robot import SimRobot as _SimRobot

        if not isinstance(inner, _SimRobot):
            raise SimulationError("faults need the simulator's SimRobot (vinerow.sim.robot)")
        self.inner, self.harness = inner, harness
        self._base: dict[str, int] = {}  # encoder faults: the counter of their wheel when they started
        self._drive: _Drive | None = None

    @property
    def state(self) -> RobotState:
        return self.inner.state

    def step(self, drive: DriveCommand, dt_s: float, soil_at: SoilAt | None = None) -> RobotState:
        h, inner = self.harness, self.inner
        before = inner.state
        t = before.stamp_s + dt_s
        if h.active("mode_stuck", t) is not None:
            inner.steering.mode_change_s = math.inf  # a change in progress or to come never ends
        fail = h.active("drive_fail", t)
        if fail is not None and self._drive is None:
            self._drive = inner.contact.traction
            wheel, fraction, healthy = WHEEL_NAMES.index(fail.wheel), fail.value, self._drive

            def failing(rim_mps: FloatArray, step_s: float) -> FloatArray:
                out = np.array(healthy(rim_mps, step_s), dtype=np.float64)
                out[wheel] *= fraction
                return out

            setattr(inner.contact, "traction", failing)  # noqa: B010 (the wheel's drive, replaced)
        for kind in ("encoder_stuck", "encoder_backwards", "drive_slip"):
            fault = h.active(kind, t)
            if fault is not None and kind not in self._base:
                self._base[kind] = before.encoder_ticks[WHEEL_NAMES.index(fault.wheel)]
        state = inner.step(drive, dt_s, soil_at)
        h.after_step(before.pose, state, dt_s)
        return state

    def encoder_reading(self, measured_steer: bool = True) -> EncoderReading:
        reading = self.inner.encoder_reading(measured_steer)
        if not self._base:
            return reading
        ticks = list(reading.ticks)
        bits = self.inner.config.counter_bits
        for kind, base in self._base.items():
            fault = self.harness.active(kind, math.inf)
            assert fault is not None
            i = WHEEL_NAMES.index(fault.wheel)
            rolled = unwrap_delta(ticks[i], base, bits)
            if kind == "encoder_stuck":
                ticks[i] = base
            elif kind == "encoder_backwards":
                ticks[i] = wrap_counter(base - rolled, bits)
            else:
                ticks[i] = wrap_counter(base + round(rolled * (1.0 + fault.value)), bits)
        return replace(reading, ticks=(ticks[0], ticks[1], ticks[2], ticks[3]))
