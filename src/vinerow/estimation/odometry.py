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
import re
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from vinerow.config import RobotGeometry
from vinerow.errors import ConfigError, LogFormatError, VehicleError
from vinerow.records import Pose2D, SteeringMode, StopCause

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


# ---------------------------------------------------------------- plausibility
WHEEL_NAMES = ("RL", "RR", "FR", "FL")


@dataclass(frozen=True)
class WheelCheckConfig:
    """Limits of :class:`WheelCheck` (vinerow, not in the thesis)."""

    window_m: float = 0.2  # compare the wheels over at least this much motion (a tick is 0.2 mm: no quantisation)
    tolerance: float = 0.3  # a wheel more than 30 % off the others' motion disagrees (uneven slip stays under it)
    windows: int = 2  # this many windows in a row with the same wheel off: a fault

    def __post_init__(self) -> None:
        for name in ("window_m", "tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"WheelCheckConfig.{name} must be > 0, got {value!r}")
        if isinstance(self.windows, bool) or not isinstance(self.windows, int) or self.windows < 1:
            raise ConfigError(f"WheelCheckConfig.windows must be an integer >= 1, got {self.windows!r}")


class WheelCheck:
    """Is each encoder plausible?  One wheel against the other three under the steering mode's kinematics.

    Each wheel's distance over an interval, divided by its lever ``k_i`` of :func:`mode_basis`, is the motion
    of the robot that wheel implies; on a rigid robot the four agree up to slip.  Over windows of
    ``window_m`` of motion (the median of the four), the wheel furthest from the median is judged by its ratio
    ``r`` to it: ``r < -0.2`` counts backwards and ``|r| <= 0.2`` is stuck (an encoder fault: a wheel cannot roll
    backwards or stand while the robot moves on, and a stalled drive reads the same as a stuck encoder);
    ``r`` below ``1 - tolerance`` is a failing drive, above ``1 + tolerance`` a slipping wheel.  The same wheel
    off in ``windows`` windows in a row is a fault; :meth:`update` then returns it from then on (latched).
    """

    def __init__(self, config: WheelCheckConfig = WheelCheckConfig(),
                 odometry: OdometryConfig = OdometryConfig()) -> None:
        self.config = config
        self._odo = odometry
        self._ref: EncoderReading | None = None
        self._motion = np.zeros(4)  # motion implied by each wheel since the window started
        self._odd: int | None = None
        self._count = 0
        self.fault: tuple[str, StopCause] | None = None

    def update(self, reading: EncoderReading) -> tuple[str, StopCause] | None:
        """Take one reading; ``(reason, cause)`` once a wheel has been found faulty, else None."""
        if self.fault is not None:
            return self.fault
        ref, self._ref = self._ref, reading
        if ref is None or reading.mode is not ref.mode or not reading.stamp_s > ref.stamp_s:
            self._motion[:] = 0.0  # a new mode (or no usable interval): start a new window
            return None
        deltas = np.array([unwrap_delta(int(n), int(o), self._odo.counter_bits)
                           for n, o in zip(reading.ticks, ref.ticks, strict=True)], dtype=np.float64)
        steered = reading.mode in (SteeringMode.TWO_WD, SteeringMode.FOUR_WD)
        steer = 0.5 * (ref.steer + reading.steer) if steered else reading.steer
        try:
            _, k = mode_basis(reading.mode, steer, self._odo.geometry)
        except VehicleError:
            return None
        self._motion += deltas * self._odo.geometry.metres_per_tick / k
        median = float(np.median(self._motion))
        if abs(median) < self.config.window_m:
            return None
        ratio = self._motion / median
        self._motion[:] = 0.0
        odd = int(np.argmax(np.abs(ratio - 1.0)))
        if abs(float(ratio[odd]) - 1.0) <= self.config.tolerance:
            self._odd, self._count = None, 0
            return None
        self._count = self._count + 1 if odd == self._odd else 1
        self._odd = odd
        if self._count >= self.config.windows:
            self.fault = _wheel_fault(WHEEL_NAMES[odd], float(ratio[odd]), self.config.tolerance)
        return self.fault


def _wheel_fault(wheel: str, ratio: float, tolerance: float) -> tuple[str, StopCause]:
    of = f"{ratio:.2f} of the other wheels' motion"
    if ratio < -0.2:
        return f"encoder {wheel} counts backwards ({of}): stop", StopCause.ENCODER_FAULT
    if abs(ratio) <= 0.2:
        return f"encoder {wheel} stuck ({of}; or its wheel stalled): stop", StopCause.ENCODER_FAULT
    if ratio < 1.0 - tolerance:
        return f"wheel {wheel} rolls at {of}: its drive is failing: stop", StopCause.DRIVE_FAULT
    return f"wheel {wheel} spins at {of}: slipping: stop", StopCause.DRIVE_FAULT


# ---------------------------------------------------------------- CSV log
# A plain decimal number, as a C or a spreadsheet writes it: Python's float() also takes "1_000", "inf",
# "nan", " 1e3 " and non-ASCII digits, none of which an encoder logger writes.
_PLAIN_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
MAX_STAMP_S = 1e12  # |stamp| limit (s): about 31,700 years; a larger stamp is a corrupt line, not a time
MAX_LOG_LINES = 50_000_000  # about 5.8 days at 100 Hz; memory about 100 bytes a line
MIN_USED_FRACTION = 0.5  # a log with fewer usable lines than this is refused (LogFormatError), not trusted
MAX_WARNINGS = 100  # reasons kept in OdometryResult.warnings (the count of skipped lines is always exact)
_COUNT_LIMIT = 2**63  # counters are stored as int64


def _plain_float(text: str, what: str) -> float:
    if not _PLAIN_NUMBER.fullmatch(text):
        raise LogFormatError(f"{what} {text!r} is not a plain decimal number")
    return float(text)


def _count(text: str) -> int:
    """An encoder count: an integer, or a float with an integral value (B.6 parses the counts with float())."""
    value = _plain_float(text, "counter")
    if not (math.isfinite(value) and value.is_integer()):
        raise LogFormatError(f"counter {text!r} is not a whole number")
    count = int(text) if text.lstrip("+-").isdigit() else int(value)
    if not -_COUNT_LIMIT <= count < _COUNT_LIMIT:
        raise LogFormatError(f"counter {text!r} is out of the 64-bit range")
    return count


def parse_encoder_line(line: str) -> EncoderReading:
    """One CSV line ``stamp,RL,RR,FR,FL,mode,steer``; raises ``LogFormatError`` when malformed.

    Numbers must be plain decimals (``12.5``, ``-3``, ``1e-3``); ``|stamp|`` must not exceed
    :data:`MAX_STAMP_S`.
    """
    parts = [p.strip() for p in line.strip().split(",")]
    if len(parts) != 7:
        raise LogFormatError(f"expected 7 comma-separated fields, got {len(parts)}")
    stamp = _plain_float(parts[0], "stamp")
    ticks = tuple(_count(p) for p in parts[1:5])
    steer = _plain_float(parts[6], "steer")
    if not (math.isfinite(stamp) and math.isfinite(steer)):
        raise LogFormatError("stamp and steer must be finite")
    if abs(stamp) > MAX_STAMP_S:
        raise LogFormatError(f"stamp {parts[0]} is out of range (|stamp| <= {MAX_STAMP_S:g} s)")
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
    skipped: int  # lines not used: malformed, out-of-order stamps, glitches
    warnings: tuple[str, ...]  # the reasons of the first MAX_WARNINGS skipped lines, in line order

    @property
    def used(self) -> int:
        """Data lines that went into the pose."""
        return self.lines - self.skipped


def odometry_from_lines(lines: Iterable[str], config: OdometryConfig = OdometryConfig(),
                        min_used_fraction: float = MIN_USED_FRACTION) -> OdometryResult:
    """:func:`odometry_from_bytes` over the lines of a CSV log (header ``stamp,RL,RR,FR,FL,mode,steer``)."""
    return odometry_from_bytes("\n".join(lines).encode("utf-8"), config, min_used_fraction)


def _header(data: bytes) -> tuple[int, int]:
    """(line number of the header, offset just after it); LogFormatError for an empty log or a wrong header."""
    pos, number = 0, 1
    while pos < len(data):
        end = data.find(b"\n", pos)
        end = len(data) if end < 0 else end
        raw = data[pos:end].strip()
        if raw:
            header = tuple(h.strip() for h in raw.decode("utf-8", "replace").split(","))
            if header != CSV_HEADER:
                shown = ",".join(header)[:200]
                raise LogFormatError(f"bad header {shown!r}; expected {','.join(CSV_HEADER)!r}")
            return number, end + 1
        pos, number = end + 1, number + 1
    raise LogFormatError("the encoder log is empty")


@dataclass
class _Parsed:
    line_a: NDArray[np.int64]
    line_b: NDArray[np.int64]
    status: NDArray[np.int8]
    stamp: FloatArray
    ticks: NDArray[np.int64]
    mode: NDArray[np.int8]
    steer: FloatArray


def _parse_all(data: bytes, start: int, first_line: int,
               min_used_fraction: float) -> tuple[_Parsed, int, list[tuple[int, str]]]:
    """The kernel's parse, the lines it hands back re-parsed in Python; (parsed, data lines, errors (index, why))."""
    from vinerow.estimation import _odometry_log as k

    buf = np.frombuffer(data, dtype=np.uint8)
    n_lines = int(k.count_lines(buf, start)) if start <= len(data) else 0
    if n_lines > MAX_LOG_LINES:
        raise LogFormatError(f"the log has {n_lines} lines, over the limit of {MAX_LOG_LINES} (MAX_LOG_LINES)")
    parsed = _Parsed(*k.parse_log(buf, start, n_lines, MAX_STAMP_S, k._POW10))
    data_lines = int(np.count_nonzero(parsed.status != k.BLANK))
    allowed_bad = data_lines - math.ceil(min_used_fraction * data_lines)
    modes = tuple(SteeringMode)
    errors: list[tuple[int, str]] = []
    bad = 0
    for i in np.flatnonzero(parsed.status == k.SLOW).tolist():
        text = data[int(parsed.line_a[i]):int(parsed.line_b[i])].decode("utf-8", "replace")
        try:
            r = parse_encoder_line(text)
        except LogFormatError as exc:
            bad += 1
            if len(errors) < MAX_WARNINGS:
                errors.append((i, str(exc)))
            if bad > allowed_bad:  # refused whatever the rest holds: stop reading a log of garbage
                raise LogFormatError(
                    f"no usable log: {bad} of {data_lines} data lines are malformed, more than the "
                    f"{100 * (1 - min_used_fraction):g} % the odometry tolerates; first: line "
                    f"{first_line + errors[0][0]}: {errors[0][1]}") from None
            continue
        parsed.status[i] = k.OK
        parsed.stamp[i], parsed.steer[i] = r.stamp_s, r.steer
        parsed.ticks[i] = r.ticks
        parsed.mode[i] = modes.index(r.mode)
    return parsed, data_lines, errors


def _skip_reason(why: int, stamp: float, prev_used: float | None, next_used: float | None, ticks: list[int],
                 reseat: int) -> str:
    from vinerow.estimation import _odometry_log as k

    if why == k.OUT_OF_ORDER:
        if next_used is not None and stamp == next_used:
            return f"stamp {stamp}: repeated timestamp (the next used line has it too); line skipped"
        if prev_used is not None and stamp <= prev_used:
            word = "repeated" if stamp == prev_used else "backwards"
            return f"stamp {stamp}: {word} timestamp (last used {prev_used}); line skipped"
        return f"stamp {stamp}: out of order with the stamps that follow it; line skipped"
    if why == k.RESEAT:
        return f"stamp {stamp}: counters jumped {reseat} times; restarted from here"
    return f"stamp {stamp}: implausible counter jump {ticks}; skipped"


def odometry_from_bytes(data: bytes, config: OdometryConfig = OdometryConfig(),
                        min_used_fraction: float = MIN_USED_FRACTION) -> OdometryResult:
    """Dead-reckon the pose from the bytes of a CSV encoder log (header ``stamp,RL,RR,FR,FL,mode,steer``).

    Linear in the log (compiled parsing and integration, millions of lines a second).  Malformed lines
    are skipped and counted; of the well-formed ones the longest run of strictly increasing stamps is
    used, so one absurd stamp costs one line, not every line after it; counter glitches are skipped as
    :meth:`WheelOdometry.update` skips them.  Raises ``LogFormatError`` for a missing or wrong header, a
    log of more than :data:`MAX_LOG_LINES` lines, no usable reading, or fewer used lines than
    ``min_used_fraction`` of the data lines (such a pose would be a confident wrong answer).
    """
    from vinerow.estimation import _odometry_log as k

    if not 0.0 <= min_used_fraction <= 1.0:
        raise ConfigError(f"min_used_fraction must be in [0, 1], got {min_used_fraction!r}")
    data = data.removeprefix(b"\xef\xbb\xbf")  # a spreadsheet's byte-order mark is not part of the header
    header_line, start = _header(data)
    parsed, data_lines, errors = _parse_all(data, start, header_line + 1, min_used_fraction)
    valid = np.flatnonzero(parsed.status == k.OK)
    if valid.size == 0:
        raise LogFormatError(f"no usable reading in {data_lines} data lines")
    kept = valid[k.increasing_subsequence(parsed.stamp[valid])]
    g = config.geometry
    geo = np.array([g.track_m, g.wheelbase_m, math.radians(g.steering_angle_deg)])
    params = np.array([g.metres_per_tick, config.max_wheel_speed_mps, config.reseat_after,
                       config.slip_std_per_m, config.yaw_std_per_m, config.counter_bits], dtype=np.float64)
    state = np.zeros(9)
    path = np.empty((kept.size + 1, 3))
    cov = np.zeros((3, 3))
    reason, rows = k.integrate(parsed.stamp[kept], parsed.ticks[kept], parsed.mode[kept], parsed.steer[kept],
                               geo, params, state, path, cov)
    why = np.zeros(parsed.status.size, dtype=np.int8)
    why[valid] = k.OUT_OF_ORDER
    why[kept] = reason
    skipped_idx = np.flatnonzero(why[valid] >= k.OUT_OF_ORDER)
    skipped = (data_lines - valid.size) + skipped_idx.size
    used_idx = kept[(reason == k.USED) | (reason == k.FIRST)]
    warnings = list(errors)
    for i in valid[skipped_idx[:MAX_WARNINGS]].tolist():
        before, after = used_idx[used_idx < i], used_idx[used_idx > i]
        prev = float(parsed.stamp[before[-1]]) if before.size else None
        nxt = float(parsed.stamp[after[0]]) if after.size else None
        prev_ticks = parsed.ticks[before[-1]] if before.size else parsed.ticks[i]
        delta = [unwrap_delta(int(n), int(o), config.counter_bits) for n, o in zip(parsed.ticks[i], prev_ticks,
                                                                                      strict=True)]
        warnings.append((i, _skip_reason(int(why[i]), float(parsed.stamp[i]), prev, nxt, delta, config.reseat_after)))
    warnings.sort()
    messages = tuple(f"line {header_line + 1 + i}: {msg}" + ("" if msg.endswith("skipped") or "restarted" in msg
                                                               else "; skipped") for i, msg in warnings[:MAX_WARNINGS])
    used = data_lines - skipped
    if used < min_used_fraction * data_lines:
        raise LogFormatError(
            f"no usable log: only {used} of {data_lines} data lines are usable "
            f"({100 * used / data_lines:.1f} %, below the {100 * min_used_fraction:g} % needed to trust the pose); "
            f"first: {messages[0] if messages else '-'}")
    stamps = np.concatenate([parsed.stamp[kept[:1]], parsed.stamp[kept[reason == k.USED]]])
    final = OdometryEstimate(
        stamp_s=float(state[8]), pose=Pose2D(float(state[0]), float(state[1]), float(state[2])),
        vx_mps=float(state[4]), vy_mps=float(state[5]), wz_radps=float(state[6]), covariance=cov,
        distance_m=float(state[3]), skipped=skipped, residual_m=float(state[7]))
    return OdometryResult(final=final, path=path[:rows].copy(), stamps=stamps, lines=data_lines, skipped=skipped,
                          warnings=messages)
