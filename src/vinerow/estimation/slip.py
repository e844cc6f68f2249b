"""Online wheel slip estimation: encoder wheel speeds against a noisy ground-speed reference.

The thesis (ch. 3.3.2, 2.2.3 "Velocity estimation using GPS") measures slip as
the difference between the speed a wheel's encoder reports and the speed of
the ground under it, the latter from GPS or visual odometry.  Both are
noisy: the reference at a few Hz with centimetres per second of noise, the
encoders fast and quantised.  :class:`SlipEstimator` keeps one scalar
Kalman filter per wheel on the *slip velocity* ``u_i = r omega_i - v_i``
(a random walk; the encoders are fast so ``r omega_i`` is taken as known),
where ``v_i`` is the ground velocity of the wheel centre along its heading:

    v_i = (v_x - w_z y_i) cos(delta_i) + (v_y + w_z x_i) sin(delta_i)

from the body velocity ``(v_x, v_y)``, the yaw rate ``w_z`` (a gyro) and the
steering angle ``delta_i`` of the wheel at ``(x_i, y_i)`` in base_link.
Between reference samples (a GPS dropout, or a 10 Hz GPS against 50 Hz
encoders) the filter only predicts.  The slip ratio follows from the
filtered ``u_i`` and the wheel surface speed ``W = r omega``:
``s = u / W`` when driving (``W >= V``, the issue's ``1 - v/(r omega)``) and
``s = u / V`` when braking (the skid form ``r omega / v - 1``), clipped to
[-1, 1]; below ``min_speed_mps`` it is 0.  The overall slip is the same
formula on the wheel-averaged speeds.

Wheel order RL, RR, FR, FL, as the thesis encoders and
:mod:`vinerow.estimation.odometry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vinerow.config import RobotGeometry
from vinerow.errors import ConfigError, EstimationError

FloatArray = NDArray[np.float64]

WHEEL_ORDER = ("RL", "RR", "FR", "FL")


def wheel_positions_m(geometry: RobotGeometry) -> FloatArray:
    """(4, 2) wheel centres in base_link, order RL, RR, FR, FL (x forward, y left)."""
    hx, hy = 0.5 * geometry.wheelbase_m, 0.5 * geometry.track_m
    return np.array([[-hx, hy], [-hx, -hy], [hx, -hy], [hx, hy]], dtype=np.float64)


@dataclass(frozen=True)
class SlipEstimatorConfig:
    geometry: RobotGeometry = field(default_factory=RobotGeometry)  # wheel radius 0.13 m, track, wheelbase (B.6)
    ground_speed_std_mps: float = 0.05  # 1-sigma noise of the reference speed (GPS Doppler / VO), vinerow assumption
    slip_velocity_walk: float = 0.02  # random-walk density of each u_i, m/s per sqrt(s) (how fast slip may change)
    min_speed_mps: float = 0.02  # below this wheel and ground speed the slip ratio is undefined: report 0
    max_gap_s: float = 5.0  # a longer gap between steps resets the filter

    def __post_init__(self) -> None:
        for name in ("ground_speed_std_mps", "slip_velocity_walk", "min_speed_mps", "max_gap_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"SlipEstimatorConfig.{name} must be a positive number, got {value!r}")


@dataclass(frozen=True)
class SlipEstimate:
    stamp_s: float
    slip: FloatArray  # (4,) per-wheel slip ratio in [-1, 1], order RL, RR, FR, FL
    overall_slip: float
    slip_velocity_mps: FloatArray  # (4,) filtered r omega_i - v_i
    slip_velocity_std_mps: FloatArray  # (4,) its 1-sigma
    ground_speed_mps: FloatArray  # (4,) estimated ground speed of each wheel along its heading


def slip_ratio(wheel_speed_mps: float, ground_speed_mps: float, min_speed_mps: float = 0.02) -> float:
    """Slip of one wheel: ``1 - v/(r omega)`` driving, ``r omega/v - 1`` braking, 0 at standstill, in [-1, 1]."""
    w, v = wheel_speed_mps, ground_speed_mps
    if max(abs(w), abs(v)) < min_speed_mps:
        return 0.0
    d = 1.0 if (w if abs(w) >= min_speed_mps else v) >= 0.0 else -1.0
    w, v = d * w, d * v  # along the direction the wheel drives
    s = (w - v) / w if w >= v else (w - v) / v
    return min(1.0, max(-1.0, s))


def simulated_ground_velocity(
    true_velocity_mps: tuple[float, float], std_mps: float, rng: np.random.Generator
) -> tuple[float, float]:
    """A noisy GPS / visual-odometry body velocity: the truth plus Gaussian noise of ``std_mps`` per axis."""
    if not (math.isfinite(std_mps) and std_mps >= 0):
        raise ConfigError(f"std_mps must be >= 0, got {std_mps!r}")
    noise = rng.normal(0.0, std_mps, 2)
    return float(true_velocity_mps[0] + noise[0]), float(true_velocity_mps[1] + noise[1])


def _vector4(name: str, value: ArrayLike) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.size == 1:
        arr = np.full(4, float(arr[0]))
    if arr.shape != (4,):
        raise EstimationError(f"{name} needs 4 values (RL, RR, FR, FL), got shape {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise EstimationError(f"{name} must be finite, got {arr.tolist()}")
    return arr


class SlipEstimator:
    """Per-wheel and overall slip from encoder speeds and an intermittent, noisy ground-velocity reference."""

    def __init__(self, config: SlipEstimatorConfig | None = None) -> None:
        self.config = config if config is not None else SlipEstimatorConfig()
        self._pos = wheel_positions_m(self.config.geometry)
        self.reset()

    def reset(self) -> None:
        self._u = np.zeros(4)
        self._p = np.full(4, math.inf)  # no information yet
        self._stamp: float | None = None

    def step(
        self,
        stamp_s: float,
        wheel_speed_radps: ArrayLike,
        ground_velocity_mps: tuple[float, float] | None,
        *,
        yaw_rate_radps: float = 0.0,
        wheel_angle_rad: ArrayLike = 0.0,
    ) -> SlipEstimate:
        """Advance to ``stamp_s`` with the four encoder speeds; fuse the reference if one arrived.

        ``ground_velocity_mps`` is the body velocity (v_x, v_y) in base_link
        from GPS or visual odometry, or None when no new sample arrived.
        """
        if not math.isfinite(stamp_s):
            raise EstimationError(f"stamp_s must be finite, got {stamp_s!r}")
        omega = _vector4("wheel_speed_radps", wheel_speed_radps)
        delta = _vector4("wheel_angle_rad", wheel_angle_rad)
        if not math.isfinite(yaw_rate_radps):
            raise EstimationError(f"yaw_rate_radps must be finite, got {yaw_rate_radps!r}")
        cfg = self.config
        if self._stamp is not None:
            dt = stamp_s - self._stamp
            if dt < 0:
                raise EstimationError(f"time went backwards: {stamp_s} after {self._stamp}")
            if dt > cfg.max_gap_s:
                self.reset()
            else:
                self._p = self._p + cfg.slip_velocity_walk**2 * dt
        self._stamp = stamp_s
        surface = omega * cfg.geometry.wheel_radius_m  # r omega_i
        cos_d, sin_d = np.cos(delta), np.sin(delta)
        if ground_velocity_mps is not None:
            vx, vy = (float(v) for v in ground_velocity_mps)
            if not (math.isfinite(vx) and math.isfinite(vy)):
                raise EstimationError(f"ground_velocity_mps must be finite, got {ground_velocity_mps!r}")
            v_wheel = (vx - yaw_rate_radps * self._pos[:, 1]) * cos_d + (vy + yaw_rate_radps * self._pos[:, 0]) * sin_d
            z = surface - v_wheel
            r_var = cfg.ground_speed_std_mps**2
            fresh = ~np.isfinite(self._p)
            p_prior = np.where(fresh, 0.0, self._p)
            gain = np.where(fresh, 1.0, p_prior / (p_prior + r_var))
            self._u = self._u + gain * (z - self._u)
            self._p = np.where(fresh, r_var, (1.0 - gain) * p_prior)
        known = np.isfinite(self._p)
        u = np.where(known, self._u, 0.0)
        ground = surface - u
        slips = np.array([slip_ratio(float(surface[i]), float(ground[i]), cfg.min_speed_mps) for i in range(4)])
        overall = slip_ratio(float(surface.mean()), float(ground.mean()), cfg.min_speed_mps)
        std = np.where(known, np.sqrt(np.where(known, self._p, 0.0)), math.inf)
        return SlipEstimate(stamp_s, slips, overall, u, std, ground)
