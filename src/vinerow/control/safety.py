"""Safety checks every vinerow row controller shares: no driving blind, no absurd or dangerous walls.

Vine rows have gaps of missing vines (up to about 3 m), in which the camera
sees no canopy.  A controller must cross them, so "no measurement" is
limited by the *distance* driven since the last measurement (integrated
from the commanded forward speed, which overestimates the distance while
the vehicle ramps: conservative), with a time cap on top.  The thesis
controller had no such limit: without messages it published nothing and a
ROS base keeps executing the last ``cmd_vel``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vinerow.checks import check_stamp as _check_stamp
from vinerow.errors import ConfigError, InputError
from vinerow.records import StopCause, WallMeasurement


@dataclass(frozen=True)
class SafetyConfig:
    """Limits on what a controller accepts before it slows or stops (not in the thesis)."""

    # drive at most this far without a measurement: gaps are up to 3 m, plus about 0.4 m of partial planes
    # (PipelineConfig.min_coverage) at their edges
    max_blind_distance_m: float = 4.0
    measurement_timeout_s: float = 30.0  # and at most this long (covers a stalled or very slow robot)
    blind_speed_factor: float = 0.5  # forward speed factor while no measurement
    min_distance_m: float = 0.35  # a wall closer than this to base_link: stop (the chassis is 0.29 m wide each side)
    max_distance_m: float = 2.0  # a plane farther than this is absurd for a row face: ignore the frame
    max_wall_heading_deg: float = 45.0  # |heading| beyond this the plane is across the row, not its face
    too_close_frames: int = 3  # consecutive too-close frames before the stop (one noisy frame is not a wall)
    front_stop_distance_m: float = 1.0  # an obstacle ahead (forward sensor) closer than this: a wall in front, stop

    def __post_init__(self) -> None:
        for name in ("max_blind_distance_m", "measurement_timeout_s", "min_distance_m", "max_distance_m",
                     "front_stop_distance_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"SafetyConfig.{name} must be a positive finite number, got {v!r}")
        if not 0.0 <= self.blind_speed_factor <= 1.0:
            raise ConfigError(f"SafetyConfig.blind_speed_factor must be in [0, 1], got {self.blind_speed_factor!r}")
        if isinstance(self.too_close_frames, bool) or not isinstance(self.too_close_frames, int) \
                or self.too_close_frames < 1:
            raise ConfigError(f"SafetyConfig.too_close_frames must be an integer >= 1, got {self.too_close_frames!r}")
        if not self.min_distance_m < self.max_distance_m:
            raise ConfigError("SafetyConfig.min_distance_m must be below max_distance_m")
        if not 0.0 < self.max_wall_heading_deg < 90.0:
            raise ConfigError(
                f"SafetyConfig.max_wall_heading_deg must be in (0, 90), got {self.max_wall_heading_deg!r}"
            )


def check_stamp(stamp_s: float, last_s: float | None) -> float:
    """A finite, non-decreasing stamp, else :class:`InputError`."""
    return _check_stamp(stamp_s, last_s, error=InputError)


def wall_danger(wall: WallMeasurement, config: SafetyConfig) -> tuple[str, bool]:
    """Classify a raw measurement: ``(reason, stop)``.

    ``("", False)``: usable.  ``(reason, True)``: stop now (too close).
    ``(reason, False)``: absurd, ignore this frame.

    A plane at more than ``max_wall_heading_deg`` to the robot is across the
    row: the end face of the canopy at a row end or at the far edge of a gap,
    or a post.  It is ignored, never a reason to stop: a side-looking camera
    cannot see the robot's path (at 1 m depth and 87 deg its view starts
    0.3 m to the side of the chassis), so a wall in front must come from a
    forward sensor, passed as ``obstacle_ahead_m`` (:func:`obstacle_danger`).
    """
    d, h = wall.distance_m, wall.heading_deg
    if not (math.isfinite(d) and math.isfinite(h)):
        return f"non-finite wall measurement (distance {d!r}, heading {h!r}): ignored", False
    if abs(h) > config.max_wall_heading_deg:
        return f"plane across the row ({h:+.1f} deg to the robot, not its face): frame ignored", False
    return distance_heading_danger(d, h, config)


def obstacle_danger(obstacle_ahead_m: float | None, config: SafetyConfig) -> tuple[str, StopCause | None]:
    """Why to stop for an obstacle ahead (from a forward sensor) and the cause, or ``("", None)``."""
    if obstacle_ahead_m is None:
        return "", None
    if math.isnan(obstacle_ahead_m):
        return "forward sensor reports no valid range (NaN): stop", StopCause.OBSTACLE_SENSOR_INVALID
    if obstacle_ahead_m < config.front_stop_distance_m:  # +inf: nothing ahead
        limit = config.front_stop_distance_m
        return f"wall in front: obstacle {obstacle_ahead_m:.2f} m ahead (limit {limit:g} m): stop", StopCause.OBSTACLE
    return "", None


def distance_heading_danger(distance_m: float, heading_deg: float, config: SafetyConfig) -> tuple[str, bool]:
    """As :func:`wall_danger` for a distance and heading (raw or filtered; no position: an oblique plane is ignored)."""
    if abs(heading_deg) > config.max_wall_heading_deg:
        return f"plane at {heading_deg:+.1f} deg to the robot (limit {config.max_wall_heading_deg:g}): ignored", False
    if distance_m < config.min_distance_m:
        return f"wall too close: {distance_m:.3f} m < {config.min_distance_m:g} m: stop", True
    if distance_m > config.max_distance_m:
        return f"absurd distance {distance_m:.3f} m > {config.max_distance_m:g} m: frame ignored", False
    return "", False


class Watchdog:
    """Tracks time and commanded distance since the last usable measurement."""

    def __init__(self, config: SafetyConfig) -> None:
        self.config = config
        self.last_measured_s: float | None = None
        self.blind_distance_m = 0.0
        self._last_s: float | None = None
        self._last_vx = 0.0
        self.close_frames = 0

    def screen(self, wall: WallMeasurement) -> tuple[str, bool]:
        """:func:`wall_danger` with the too-close stop debounced over ``too_close_frames`` frames."""
        reason, stop = wall_danger(wall, self.config)
        if not stop:
            self.close_frames = 0
            return reason, False
        self.close_frames += 1
        if self.close_frames >= self.config.too_close_frames:
            return reason, True
        n, of = self.close_frames, self.config.too_close_frames
        return f"{reason.removesuffix(': stop')} ({n} of {of} frames): ignored", False

    def tick(self, stamp_s: float) -> float:
        """Advance to ``stamp_s``; integrates the previous command's forward speed. Returns dt."""
        stamp = check_stamp(stamp_s, self._last_s)
        dt = 0.0 if self._last_s is None else stamp - self._last_s
        self.blind_distance_m += abs(self._last_vx) * dt
        self._last_s = stamp
        return dt

    def measured(self, stamp_s: float) -> None:
        self.last_measured_s = stamp_s
        self.blind_distance_m = 0.0

    def commanded(self, vx_mps: float) -> None:
        self._last_vx = vx_mps

    def blind_reason(self, stamp_s: float) -> tuple[str, StopCause | None]:
        """Why we are blind and, if that means stop, the cause: ``(reason, cause or None)``."""
        c = self.config
        if self.last_measured_s is None:
            return "no measurement yet: waiting for the wall", StopCause.NO_MEASUREMENT_YET
        age = stamp_s - self.last_measured_s
        if self.blind_distance_m > c.max_blind_distance_m:
            return (
                f"lost row: {self.blind_distance_m:.2f} m without a measurement "
                f"(limit {c.max_blind_distance_m:g} m): stop",
                StopCause.BLIND_DISTANCE,
            )
        if age > c.measurement_timeout_s:
            return (f"lost row: no measurement for {age:.2f} s (limit {c.measurement_timeout_s:g} s): stop",
                    StopCause.BLIND_TIMEOUT)
        return f"no measurement for {age:.2f} s, {self.blind_distance_m:.2f} m: slowing", None


@dataclass(frozen=True)
class FrameCheckConfig:
    """Limits on a live camera stream (:class:`FrameMonitor`; vinerow, not in the thesis).

    The D435 sends 30 frames a second about 40 ms after their exposure; a stream outside these limits is a faulty
    camera, driver or clock, and the robot stops rather than steer on it.
    """

    max_latency_s: float = 0.3  # a frame received later than this after its stamp is late (or held back in a burst)
    max_interval_s: float = 1.0  # stamps this far apart (33 ms at 30 Hz) or going backwards: the clock jumped
    frozen_frames: int = 2  # this many identical frames in a row: the camera is frozen (a real image has noise)
    hold_s: float = 1.0  # after a late or frozen frame, stop until the frames have been good for this long
    sample_stride: int = 97  # the frozen check compares every 97th value of the cloud (about 9,500 of a D435 frame)

    def __post_init__(self) -> None:
        for name in ("max_latency_s", "max_interval_s", "hold_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"FrameCheckConfig.{name} must be a positive finite number, got {v!r}")
        for name in ("frozen_frames", "sample_stride"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(f"FrameCheckConfig.{name} must be an integer >= 1, got {v!r}")


class FrameMonitor:
    """Checks a live stream of frames: late, frozen, and stamps that jump; the robot's side sees only stamps.

    :meth:`check` takes each frame's points, its stamp (the camera's clock) and when it was received (the robot's
    clock) and returns ``(reason, cause)`` for a faulty frame, else None.  A stamp that goes backwards or jumps
    ahead by more than ``max_interval_s`` is a clock jump: it latches (the time base cannot be trusted; restart
    the pipeline).  Late and frozen frames stop the robot until the frames have been good for ``hold_s``.
    """

    def __init__(self, config: FrameCheckConfig = FrameCheckConfig()) -> None:
        self.config = config
        self._last_stamp_s: float | None = None
        self._sample: NDArray[np.floating] | None = None
        self._same = 1  # identical frames in a row, this one included
        self._fault: tuple[str, StopCause] | None = None
        self._fault_until_s = -math.inf
        self.latched: tuple[str, StopCause] | None = None

    def check(self, points: NDArray[np.floating], stamp_s: float, received_s: float) -> tuple[str, StopCause] | None:
        """``(reason, cause)`` if this frame must not be used (and the robot must stop), else None."""
        c = self.config
        if self.latched is not None:
            return self.latched
        last, self._last_stamp_s = self._last_stamp_s, stamp_s
        if last is not None and not last <= stamp_s <= last + c.max_interval_s:
            self.latched = (f"clock jump: frame stamp {stamp_s:.3f} s after {last:.3f} s "
                            f"(limit {c.max_interval_s:g} s ahead): stopped until restarted", StopCause.CLOCK_JUMP)
            return self.latched
        fault = self._frozen(points)
        latency = received_s - stamp_s
        if fault is None and latency > c.max_latency_s:
            fault = (f"camera late: frame received {latency:.3f} s after its stamp (limit {c.max_latency_s:g} s): "
                     "stop", StopCause.CAMERA_LATE)
        if fault is not None:
            self._fault, self._fault_until_s = fault, received_s + c.hold_s
            return fault
        if self._fault is not None and received_s < self._fault_until_s:
            reason, cause = self._fault
            return f"{reason.removesuffix(': stop')}: stop held {self._fault_until_s - received_s:.2f} s more", cause
        self._fault = None
        return None

    def _frozen(self, points: NDArray[np.floating]) -> tuple[str, StopCause] | None:
        sample = np.asarray(points).reshape(-1)[:: self.config.sample_stride].copy()
        prev, self._sample = self._sample, sample
        same = (prev is not None and prev.shape == sample.shape and bool(np.isfinite(sample).any())
                and np.array_equal(prev, sample, equal_nan=True))
        self._same = self._same + 1 if same else 1
        if self._same >= self.config.frozen_frames:
            return f"camera frozen: {self._same} identical frames in a row: stop", StopCause.CAMERA_FROZEN
        return None
