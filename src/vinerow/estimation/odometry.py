"""Wheel-encoder odometry of the 4WS robot in each steering mode (Appendix B.6, corrected).

Input per reading: a stamp, the four encoder counters (order RL, RR, FR, FL,
counting up when that wheel rolls forward), the steering mode in force over
the interval that ends at this reading and the steering word ``W`` at this
reading (in 2wd/4wd the mean of the interval's two ends is used when the
mode did not change) (the
thesis ``/robo_explorer/cmd_vel`` ``angular.z``: -1 right, 0 straight, +1
left at the 30 deg lock; vinerow's continuous steering sends fractions).

Each mode is a one-degree-of-freedom motion about its instantaneous centre of
rotation (ICR), as B.6 models it:

- 2wd, ``W != 0``: ICR ``(-L/2, R)``, ``R = sign(W)(T/2 + L / tan|delta|)``
  (B.6 ``cir2wd``, inner front wheel at ``delta``); 4wd: ICR ``(0, R)`` with
  ``L/2`` in place of ``L`` (B.6 ``cir4wd``);
- 2wd/4wd straight: pure forward motion; side with ``W != 0``: pure +y motion,
  side with ``W = 0``: wheels straight, forward motion (B.6 line 126);
- circ: rotation about the centre, wheels tangent at radius
  ``r = sqrt(T^2 + L^2)/2`` (B.6 ``diag``); a positive count is CCW for the
  right wheels and CW for the left ones.

With the unit twist ``a`` of the mode and each wheel's lever
``k_i = e_i . (a_v + a_w z x p_i)`` (the rolling speed of wheel ``i`` per unit
of motion), the motion parameter over an interval is the least-squares fit to
the four wheel distances ``d_i``: ``s = sum(k_i d_i) / sum(k_i^2)``.  Then
``dtheta = a_w s`` and the body displacement is the exact arc
``[sin(dth)/dth, -(1-cos dth)/dth; (1-cos dth)/dth, sin(dth)/dth] (a_x, a_y) s``.

This module keeps its own copy of the wheel geometry: it may not import
:mod:`vinerow.vehicle` (same layer), and an independent implementation makes
the simulator test (which uses the vehicle kinematics) a real cross-check.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from vinerow.config import RobotGeometry
from vinerow.errors import ConfigError, LogFormatError, VehicleError
from vinerow.records import Pose2D, SteeringMode

FloatArray = NDArray[np.float64]

_ORIGIN = Pose2D()

CSV_HEADER = ("stamp", "RL", "RR", "FR", "FL", "mode", "steer")


@dataclass(frozen=True)
class OdometryConfig:
    geometry: RobotGeometry = field(default_factory=RobotGeometry)  # B.6: R 0.13, 4096 ticks, 0.58, 0.75, 30 deg
    counter_bits: int = 32  # the encoder counters wrap at 2**32 (signed int32)
    max_wheel_speed_mps: float = 5.0  # a delta faster than this is a glitch: skipped (vinerow)
    reseat_after: int = 3  # this many glitches in a row: the counters were reset; restart from the new values
    slip_std_per_m: float = 0.01  # covariance model: 1 % of the distance, 1-sigma, per wheel path (vinerow)
    yaw_std_per_m: float = 0.005  # covariance model: rad of heading per metre travelled (vinerow)

    def __post_init__(self) -> None:
        if self.counter_bits not in (16, 24, 32, 64):
            raise ConfigError(f"OdometryConfig.counter_bits must be 16, 24, 32 or 64, got {self.counter_bits!r}")
        for name in ("max_wheel_speed_mps", "slip_std_per_m", "yaw_std_per_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"OdometryConfig.{name} must be >= 0, got {value!r}")
        if self.max_wheel_speed_mps <= 0:
            raise ConfigError("OdometryConfig.max_wheel_speed_mps must be > 0")
        if self.reseat_after < 1:
            raise ConfigError(f"OdometryConfig.reseat_after must be >= 1, got {self.reseat_after!r}")


@dataclass(frozen=True)
class EncoderReading:
    stamp_s: float
    ticks: tuple[int, int, int, int]  # RL, RR, FR, FL
    mode: SteeringMode = SteeringMode.TWO_WD
    steer: float = 0.0  # thesis W in [-1, 1] (fraction of the steering lock)


@dataclass(frozen=True)
class OdometryEstimate:
    stamp_s: float
    pose: Pose2D
    vx_mps: float  # body frame, over the last interval
    vy_mps: float
    wz_radps: float
    covariance: FloatArray  # (3, 3) over x, y, yaw
    distance_m: float  # path length of base_link so far
    skipped: int
    residual_m: float = 0.0  # RMS misfit of the four wheel distances in the last interval


# ---------------------------------------------------------------- geometry
def _wheel_positions(g: RobotGeometry) -> FloatArray:
    hx, hy = g.wheelbase_m / 2.0, g.track_m / 2.0
    return np.array([[-hx, hy], [-hx, -hy], [hx, -hy], [hx, hy]], dtype=np.float64)  # RL, RR, FR, FL


def mode_basis(mode: SteeringMode, steer: float, g: RobotGeometry) -> tuple[FloatArray, FloatArray]:
    """Unit twist ``(a_x, a_y, a_w)`` of the mode and the four wheel levers ``k_i`` (RL, RR, FR, FL)."""
    if not (math.isfinite(steer) and abs(steer) <= 1.0 + 1e-9):
        raise VehicleError(f"steering word W must be in [-1, 1], got {steer!r}")
    pos = _wheel_positions(g)
    if mode is SteeringMode.CIRC:
        radius = math.hypot(g.track_m, g.wheelbase_m) / 2.0
        a = np.array([0.0, 0.0, 1.0 / radius])
        # right wheels (RR, FR) roll forward for CCW, left wheels (RL, FL) backward
        return a, np.array([-1.0, 1.0, 1.0, -1.0])
    if mode is SteeringMode.SIDE:
        if steer != 0.0:
            return np.array([0.0, 1.0, 0.0]), np.ones(4)
        return np.array([1.0, 0.0, 0.0]), np.ones(4)
    if steer == 0.0:
        return np.array([1.0, 0.0, 0.0]), np.ones(4)
    delta = abs(steer) * math.radians(g.steering_angle_deg)
    base = g.wheelbase_m if mode is SteeringMode.TWO_WD else g.wheelbase_m / 2.0
    radius = math.copysign(g.track_m / 2.0 + base / math.tan(delta), steer)
    cx = -g.wheelbase_m / 2.0 if mode is SteeringMode.TWO_WD else 0.0
    wz = 1.0 / radius
    a = np.array([1.0, -wz * cx, wz])  # v = wz z x (0 - c) = wz (c_y, -c_x) = (1, -wz c_x)
    # contact velocity of each wheel per unit s; every wheel rolls forward (|R| > T/2), so k_i = |v_i|
    vx = 1.0 - wz * pos[:, 1]
    vy = a[1] + wz * pos[:, 0]
    return a, np.hypot(vx, vy)


def arc_displacement(a: FloatArray, s: float) -> tuple[float, float, float]:
    """Exact body-frame displacement (dx, dy, dtheta) for motion ``s`` along the unit twist ``a``."""
    dth = float(a[2]) * s
    tx, ty = float(a[0]) * s, float(a[1]) * s
    if abs(dth) < 1e-9:
        c1, c2 = 1.0 - dth * dth / 6.0, dth / 2.0
    else:
        c1, c2 = math.sin(dth) / dth, (1.0 - math.cos(dth)) / dth
    return (c1 * tx - c2 * ty, c2 * tx + c1 * ty, dth)


def wrap_angle(angle_rad: float) -> float:
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


def unwrap_delta(new: int, old: int, bits: int = 32) -> int:
    """Counter difference ``new - old`` across a wrap-around of a ``bits``-bit counter."""
    span = 1 << bits
    return ((new - old + span // 2) % span) - span // 2


# ---------------------------------------------------------------- estimator
class WheelOdometry:
    """Dead reckoning from the encoder counters; feed :meth:`update` one reading at a time."""

    def __init__(self, config: OdometryConfig = OdometryConfig(), start: Pose2D = _ORIGIN) -> None:
        self.config = config
        self._g = config.geometry
        self._m_per_tick = config.geometry.metres_per_tick
        self._x, self._y, self._th = start.x_m, start.y_m, start.yaw_rad
        self._p = np.zeros((3, 3))
        self._ref: EncoderReading | None = None
        self._glitches = 0
        self.skipped = 0
        self.warnings: list[str] = []
        self.distance_m = 0.0
        self._last = OdometryEstimate(0.0, start, 0.0, 0.0, 0.0, self._p.copy(), 0.0, 0)

    @property
    def pose(self) -> Pose2D:
        return Pose2D(self._x, self._y, self._th)

    @property
    def started(self) -> bool:
        """True once a first reading has fixed the reference counters."""
        return self._ref is not None

    @property
    def covariance(self) -> FloatArray:
        return self._p.copy()

    @property
    def estimate(self) -> OdometryEstimate:
        return self._last

    def skip(self, reason: str) -> None:
        """Count a reading that is not used (with the reason kept in ``warnings``)."""
        self.skipped += 1
        self.warnings.append(reason)

    def update(self, reading: EncoderReading) -> OdometryEstimate | None:
        """Integrate one reading; returns the new estimate, or None if the reading was skipped / the first."""
        if not math.isfinite(reading.stamp_s):
            self.skip(f"non-finite stamp {reading.stamp_s!r}")
            return None
        if len(reading.ticks) != 4:
            self.skip(f"need four counters, got {len(reading.ticks)}")
            return None
        try:
            mode_basis(reading.mode, reading.steer, self._g)
        except VehicleError as exc:
            self.skip(f"stamp {reading.stamp_s}: {exc}")
            return None
        ref = self._ref
        if ref is None:
            self._ref = reading
            self._last = OdometryEstimate(reading.stamp_s, self.pose, 0.0, 0.0, 0.0, self._p.copy(), 0.0, self.skipped)
            return None
        dt = reading.stamp_s - ref.stamp_s
        if dt <= 0.0:
            word = "repeated" if dt == 0.0 else "backwards"
            self.skip(f"stamp {reading.stamp_s}: {word} timestamp (last used {ref.stamp_s}); line skipped")
            return None
        deltas = np.array(
            [
                unwrap_delta(int(n), int(o), self.config.counter_bits)
                for n, o in zip(reading.ticks, ref.ticks, strict=True)
            ],
            dtype=np.float64,
        )
        d = deltas * self._m_per_tick
        if np.max(np.abs(d)) > self.config.max_wheel_speed_mps * dt + 2 * self._m_per_tick:
            self._glitches += 1
            if self._glitches >= self.config.reseat_after:
                self._glitches = 0
                self._ref = reading
                self.skip(
                    f"stamp {reading.stamp_s}: counters jumped {self.config.reseat_after} times; restarted from here"
                )
            else:
                self.skip(f"stamp {reading.stamp_s}: implausible counter jump {deltas.astype(int).tolist()}; skipped")
            return None
        self._glitches = 0
        # the steering in force over the interval: the mean of its ends when the mode did not change
        # (second order for a steering that moves between readings; B.6 takes the latest W)
        steered = reading.mode in (SteeringMode.TWO_WD, SteeringMode.FOUR_WD) and ref.mode is reading.mode
        steer = 0.5 * (ref.steer + reading.steer) if steered else reading.steer
        a, k = mode_basis(reading.mode, steer, self._g)
        kk = float(k @ k)
        s = float(k @ d) / kk
        resid = d - k * s
        residual = float(math.sqrt(float(resid @ resid) / 4.0))
        self._integrate(a, s, kk)
        self._ref = reading
        speed = 1.0 / dt
        est = OdometryEstimate(
            stamp_s=reading.stamp_s,
            pose=self.pose,
            vx_mps=float(a[0]) * s * speed,
            vy_mps=float(a[1]) * s * speed,
            wz_radps=float(a[2]) * s * speed,
            covariance=self._p.copy(),
            distance_m=self.distance_m,
            skipped=self.skipped,
            residual_m=residual,
        )
        self._last = est
        return est

    def _step(self, x: float, y: float, th: float, a: FloatArray, s: float) -> tuple[float, float, float]:
        dx, dy, dth = arc_displacement(a, s)
        c, sn = math.cos(th), math.sin(th)
        return x + c * dx - sn * dy, y + sn * dx + c * dy, th + dth

    def _integrate(self, a: FloatArray, s: float, kk: float) -> None:
        x0, y0, th0 = self._x, self._y, self._th
        x1, y1, th1 = self._step(x0, y0, th0, a, s)
        # covariance: F P F^T + G var(s) G^T + Q, with F, G the Jacobians of the arc step
        f = np.array([[1.0, 0.0, -(y1 - y0)], [0.0, 1.0, x1 - x0], [0.0, 0.0, 1.0]])
        h = 1e-6 * max(1.0, abs(s))
        xp = self._step(x0, y0, th0, a, s + h)
        xm = self._step(x0, y0, th0, a, s - h)
        gvec = (np.array(xp) - np.array(xm)) / (2 * h)
        quant = self._m_per_tick**2 / 6.0  # difference of two rounded counts: 2 x 1/12 tick^2
        r_circ = math.hypot(self._g.track_m, self._g.wheelbase_m) / 2
        path = abs(s) * float(np.linalg.norm(a[:2])) + abs(s * a[2]) * r_circ
        var_s = quant / kk + (self.config.slip_std_per_m * abs(s)) ** 2
        q = np.diag([0.0, 0.0, (self.config.yaw_std_per_m**2) * path])
        self._p = f @ self._p @ f.T + np.outer(gvec, gvec) * var_s + q
        self._x, self._y, self._th = x1, y1, wrap_angle(th1)
        self.distance_m += abs(s) * float(np.linalg.norm(a[:2]))


# ---------------------------------------------------------------- CSV log
def _count(text: str) -> int:
    """An encoder count: an integer, or a float with an integral value (B.6 parses the counts with float())."""
    try:
        return int(text)
    except ValueError:
        value = float(text)
        if not (math.isfinite(value) and value.is_integer()):
            raise ValueError(f"counter {text!r} is not a whole number") from None
        return int(value)


def parse_encoder_line(line: str) -> EncoderReading:
    """One CSV line ``stamp,RL,RR,FR,FL,mode,steer``; raises ``LogFormatError`` when malformed."""
    parts = [p.strip() for p in line.strip().split(",")]
    if len(parts) != 7:
        raise LogFormatError(f"expected 7 comma-separated fields, got {len(parts)}")
    try:
        stamp = float(parts[0])
        ticks = tuple(_count(p) for p in parts[1:5])
        steer = float(parts[6])
    except ValueError as exc:
        raise LogFormatError(f"bad number ({exc})") from None
    if not (math.isfinite(stamp) and math.isfinite(steer)):
        raise LogFormatError("stamp and steer must be finite")
    if not -1.0 <= steer <= 1.0:
        raise LogFormatError(f"steer must be in [-1, 1], got {steer}")
    try:
        mode = SteeringMode.parse(parts[5])
    except VehicleError as exc:
        raise LogFormatError(str(exc)) from None
    return EncoderReading(stamp, (ticks[0], ticks[1], ticks[2], ticks[3]), mode, steer)


def format_encoder_line(reading: EncoderReading) -> str:
    t = reading.ticks
    return f"{reading.stamp_s:.6f},{t[0]},{t[1]},{t[2]},{t[3]},{reading.mode.value},{reading.steer:g}"


@dataclass(frozen=True)
class OdometryResult:
    final: OdometryEstimate
    path: FloatArray  # (n, 3) x, y, yaw of every used reading, starting with the start pose
    stamps: FloatArray  # (n,)
    lines: int  # data lines read (header excluded)
    skipped: int  # lines not used: malformed, repeated/backwards stamps, glitches
    warnings: tuple[str, ...]


def odometry_from_lines(lines: Iterable[str], config: OdometryConfig = OdometryConfig()) -> OdometryResult:
    """Run :class:`WheelOdometry` over the lines of a CSV log (header ``stamp,RL,RR,FR,FL,mode,steer``).

    Malformed lines are skipped and counted; a missing or wrong header, or a
    log with no usable reading, raises ``LogFormatError``.
    """
    odo = WheelOdometry(config)
    it = iter(lines)
    header = None
    for raw in it:
        if raw.strip():
            header = tuple(h.strip() for h in raw.strip().split(","))
            break
    if header is None:
        raise LogFormatError("the encoder log is empty")
    if header != CSV_HEADER:
        raise LogFormatError(f"bad header {','.join(header)!r}; expected {','.join(CSV_HEADER)!r}")
    path = [(odo.pose.x_m, odo.pose.y_m, odo.pose.yaw_rad)]
    stamps: list[float] = []
    count = 0
    for number, raw in enumerate(it, start=2):
        if not raw.strip():
            continue
        count += 1
        try:
            reading = parse_encoder_line(raw)
        except LogFormatError as exc:
            odo.skip(f"line {number}: {exc}; skipped")
            continue
        was_started = odo.started
        est = odo.update(reading)
        if not was_started and odo.started:
            stamps.append(reading.stamp_s)  # the first reading fixes the start pose
        if est is not None:
            stamps.append(est.stamp_s)
            path.append((est.pose.x_m, est.pose.y_m, est.pose.yaw_rad))
    if not stamps:
        raise LogFormatError(f"no usable reading in {count} data lines")
    return OdometryResult(
        final=odo.estimate,
        path=np.array(path, dtype=np.float64),
        stamps=np.array(stamps, dtype=np.float64),
        lines=count,
        skipped=odo.skipped,
        warnings=tuple(odo.warnings),
    )

