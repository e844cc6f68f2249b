"""Kalman filters for the distance and heading to the followed vine wall.

Two filters share one interface, ``update(measurement, stamp_s) -> RowEstimate``:

* :class:`ThesisKalman`: the thesis filter (chapter 4.3, Appendix B.7),
  faithful: state ``[theta_dot, theta, d_dot, d]`` (degrees and metres),
  ``A = [[0,0,0,0],[dt,1,0,0],[0,0,0,0],[0,0,dt,1]]`` with a fixed
  ``dt = 0.15 s``, ``C`` picks ``theta`` and ``d``, ``R = 0.5 I``,
  ``Q = 0.1 I``, ``x0 = [0, 0, 0, 1.5]``, ``P0 = 0.1 I``.
* :class:`ConstantVelocityKalman`: vinerow's correct constant-velocity
  filter: the real time step from the stamps, white-noise-acceleration
  process noise, prediction only when a frame gives no plane, a chi-square
  gate on the innovation and a reset after a long gap.

What is odd about the thesis filter (docs/control.md has the derivation):
the rate rows of ``A`` are zero, so ``x_{k+1} = A x_k`` sets both rates to
0 and moves ``theta`` and ``d`` by ``dt`` times the *previous* rate.  The
cross covariance between a rate and its position after the prediction is
``(A P A')[0, 1] = 0`` (row 0 of ``A`` is zero) and ``Q`` is diagonal, so
the Kalman gain of the rates is always 0: the rates stay exactly 0 for
ever, and the filter reduces to two independent exponential smoothers
whose gain converges to 0.3614 on both axes (the same for degrees and
metres, because ``Q`` and ``R`` are the same numbers for both).  ``dt``
only enters through ``dt**2 * 0.1`` added to the position variance; the
stamps the listing reads (B.7 lines 7-12) are never used.

Both filters report the covariance in the thesis state order
``[heading_rate_degps, heading_deg, distance_rate_mps, distance_m]``.

The Kalman equations are written as plain functions (:func:`kf_predict`,
:func:`kf_update`) in the filterpy style, with the equations in comments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from vinerow.checks import check_choice, check_instance, check_positive, check_stamp
from vinerow.errors import ConfigError, EstimationError
from vinerow.geometry import lateral_step, pose_delta
from vinerow.records import DistanceSource, FloatArray, Pose2D, RowEstimate, WallMeasurement, WallSide, wall_side_sign

# Thesis state order, used by both filters: [theta_dot, theta, d_dot, d].
I_HEADING_RATE, I_HEADING, I_DISTANCE_RATE, I_DISTANCE = 0, 1, 2, 3
# Measurement order of B.7 line 30: y = [angle distance]'.
H_SELECT = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


# --- plain Kalman filter functions --------------------------------------------------------------


def kf_predict(x: FloatArray, p: FloatArray, f: FloatArray, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Prediction step.

    x⁻ = F x            (thesis 4.3a, B.7 line 33)
    P⁻ = F P Fᵀ + Q     (thesis 4.3b, B.7 line 34)
    """
    x_pred = f @ x
    p_pred = f @ p @ f.T + q
    return x_pred, 0.5 * (p_pred + p_pred.T)


def kf_innovation(
    x: FloatArray, p: FloatArray, z: FloatArray, h: FloatArray, r: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Innovation and its covariance.

    ν = z - H x⁻
    S = H P⁻ Hᵀ + R
    """
    return z - h @ x, h @ p @ h.T + r


def kf_update(
    x: FloatArray, p: FloatArray, z: FloatArray, h: FloatArray, r: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Update step; returns ``(x⁺, P⁺, ν, S)``.

    K  = P⁻ Hᵀ S⁻¹            (thesis 4.3c, B.7 line 36)
    x⁺ = x⁻ + K ν             (thesis 4.3d, B.7 line 37)
    P⁺ = (I - K H) P⁻         (thesis 4.3e, B.7 line 39)
    """
    nu, s = kf_innovation(x, p, z, h, r)
    k = np.linalg.solve(s.T, (p @ h.T).T).T  # P Hᵀ S⁻¹ without forming the inverse
    x_new = x + k @ nu
    p_new = (np.eye(x.shape[0]) - k @ h) @ p
    return x_new, 0.5 * (p_new + p_new.T), nu, s


def mahalanobis_sq(nu: FloatArray, s: FloatArray) -> float:
    """Normalised innovation squared ``νᵀ S⁻¹ ν`` (chi-square distributed with dim(ν) dof)."""
    return float(nu @ np.linalg.solve(s, nu))


def chi2_threshold_2dof(probability: float) -> float:
    """Quantile of the chi-square distribution with 2 degrees of freedom: ``-2 ln(1 - p)`` (exact)."""
    if not 0.0 < probability < 1.0:
        raise ConfigError(f"gate probability must be in (0, 1), got {probability!r}")
    return -2.0 * math.log1p(-probability)


def thesis_transition(dt_s: float) -> FloatArray:
    """B.7 line 15: ``A = [0 0 0 0; dt 1 0 0; 0 0 0 0; 0 0 dt 1]``."""
    return np.array([[0.0, 0, 0, 0], [dt_s, 1, 0, 0], [0, 0, 0, 0], [0, 0, dt_s, 1]])


def cv_transition(dt_s: float) -> FloatArray:
    """Constant velocity in the thesis state order: the thesis ``A`` with ones on the rate diagonal.

    rate⁺ = rate,  position⁺ = position + dt · rate  (per axis)
    """
    return np.array([[1.0, 0, 0, 0], [dt_s, 1, 0, 0], [0, 0, 1, 0], [0, 0, dt_s, 1]])


def cv_process_noise(dt_s: float, q_heading: float, q_distance: float) -> FloatArray:
    """White-noise acceleration model, per axis (Bar-Shalom, *Estimation with Applications*, 6.2.2).

    With acceleration a continuous white noise of spectral density ``q``
    (``q = sigma_a**2``; deg²/s³ for the heading, m²/s³ for the distance), in
    (position, rate) order::

        Q = q [[dt³/3, dt²/2],
               [dt²/2, dt   ]]

    here laid out in the thesis order (rate, position).
    """
    a = np.array([[dt_s, dt_s**2 / 2.0], [dt_s**2 / 2.0, dt_s**3 / 3.0]])  # (rate, position)
    q = np.zeros((4, 4))
    q[0:2, 0:2] = q_heading * a
    q[2:4, 2:4] = q_distance * a
    return q


def motion_input(
    x: FloatArray, p: FloatArray, forward_m: float, left_m: float, dyaw_deg: float, side_sign: float,
    q_yaw_deg2: float, q_lateral_m2: float
) -> tuple[FloatArray, FloatArray]:
    """The robot's own motion between two frames (odometry) as a known input to the prediction.

    With ``(forward, left)`` the move in the robot's frame (:func:`vinerow.geometry.pose_delta`) and
    ``Δyaw`` its rotation, the yaw relative to the wall and the distance move by (a straight wall
    locally; its bending is the rate states' business)::

        θ⁺ = θ + Δyaw
        d⁺ = d + s · (forward · sin θ_m + left · cos θ_m),   θ_m = θ + Δyaw / 2
             s = +1 wall on the right, -1 on the left
        P⁺ = G P Gᵀ + diag(0, q_yaw ds, 0, q_lat ds),   ds = |(forward, left)|
        G = ∂f/∂x = I + s · (forward · cos θ_m − left · sin θ_m) · (π/180) e_d e_θᵀ

    (an extended-Kalman prediction; ``θ`` in degrees, ``d`` in metres, thesis
    state order).  The ``left`` term is the chassis sliding sideways: the
    4WS robot's centre does in 2wd mode on every turn (about 3-8 % of the
    forward motion in the simulator's tracking runs), and leaving it out made
    the odometry prediction of the distance worse than no prediction.
    ``q_yaw`` and ``q_lat`` are the odometry's random-walk noise per metre driven.
    """
    x = x.copy()
    psi_mid = math.radians(float(x[I_HEADING]) + 0.5 * dyaw_deg)
    g = np.eye(4)
    dd_dpsi = side_sign * (forward_m * math.cos(psi_mid) - left_m * math.sin(psi_mid))  # per radian
    g[I_DISTANCE, I_HEADING] = dd_dpsi * math.pi / 180.0
    x[I_HEADING] += dyaw_deg
    x[I_DISTANCE] += side_sign * lateral_step(forward_m, left_m, psi_mid)
    p = g @ p @ g.T
    ds_m = math.hypot(forward_m, left_m)
    p[I_HEADING, I_HEADING] += q_yaw_deg2 * ds_m
    p[I_DISTANCE, I_DISTANCE] += q_lateral_m2 * ds_m
    return x, p


def measurement_vector(wall: WallMeasurement, distance_source: str = DistanceSource.PERPENDICULAR) -> FloatArray:
    """``y = [heading_deg, distance_m]`` (B.7 line 30), refusing non-finite values.

    ``distance_source`` picks vinerow's perpendicular distance or the thesis
    ``|p_base|`` (B.4 line 79).
    """
    check_choice(distance_source, "distance_source", DistanceSource)
    dist = wall.distance_m if distance_source == DistanceSource.PERPENDICULAR else wall.thesis_distance_m
    y = np.array([wall.heading_deg, dist], dtype=np.float64)
    if not np.all(np.isfinite(y)):
        raise EstimationError(f"wall measurement is not finite: heading {wall.heading_deg!r}, distance {dist!r}")
    return y


def _check_stamp(stamp_s: float, last_s: float | None) -> float:
    return check_stamp(stamp_s, last_s, error=EstimationError)


def _estimate(stamp_s: float, x: FloatArray, p: FloatArray, measured: bool) -> RowEstimate:
    return RowEstimate(
        stamp_s=stamp_s,
        distance_m=float(x[I_DISTANCE]),
        heading_deg=float(x[I_HEADING]),
        distance_rate_mps=float(x[I_DISTANCE_RATE]),
        heading_rate_degps=float(x[I_HEADING_RATE]),
        covariance=p.copy(),
        measured=measured,
    )


# --- the thesis filter --------------------------------------------------------------------------


@dataclass(frozen=True)
class ThesisKalmanConfig:
    """The thesis filter's numbers (Appendix B.7; chapter 4.3)."""

    dt_s: float = 0.15  # B.7 line 14: dt = 0.15 (fixed; the stamps are never used)
    r_diag: tuple[float, float] = (0.5, 0.5)  # B.7 line 18: R = 0.5*diag([1 1]) (deg², m²)
    q_diag: tuple[float, float, float, float] = (0.1, 0.1, 0.1, 0.1)  # B.7 line 19: Q = 0.1*diag([1 1 1 1])
    x0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.5)  # B.7 line 21: x0 = [0 0 0 1.5]'
    p0_diag: tuple[float, float, float, float] = (0.1, 0.1, 0.1, 0.1)  # B.7 line 22: P0 = 0.1*eye(4)
    distance_source: DistanceSource = DistanceSource.PERPENDICULAR  # vinerow; THESIS feeds |p_base| as B.4 does
    use_stamps: bool = False  # vinerow option: dt from the stamps instead of the fixed 0.15 s

    def __post_init__(self) -> None:
        check_positive(self.dt_s, "ThesisKalmanConfig.dt_s")
        if len(self.r_diag) != 2 or len(self.q_diag) != 4 or len(self.x0) != 4 or len(self.p0_diag) != 4:
            raise ConfigError("ThesisKalmanConfig: r_diag needs 2 values, q_diag, x0 and p0_diag need 4")
        for name in ("r_diag", "q_diag", "p0_diag"):
            for v in getattr(self, name):
                check_positive(v, f"ThesisKalmanConfig.{name}")
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in self.x0):
            raise ConfigError(f"ThesisKalmanConfig.x0 must be finite numbers, got {self.x0!r}")
        check_choice(self.distance_source, "ThesisKalmanConfig.distance_source", DistanceSource)


class ThesisKalman:
    """The Appendix B.7 filter, run one camera frame at a time.

    Each call predicts once with the fixed ``dt`` (B.7 runs one step per
    message) and, when a wall was measured, updates with
    ``y = [heading_deg, distance_m]``.  A frame without a plane is a
    prediction only (the listing has no such case: it ran offline on a bag).
    """

    def __init__(self, config: ThesisKalmanConfig = ThesisKalmanConfig()) -> None:
        self.config = check_instance(config, "config", ThesisKalmanConfig)
        self._r = np.diag(np.asarray(config.r_diag, dtype=np.float64))
        self._q = np.diag(np.asarray(config.q_diag, dtype=np.float64))
        self._h = H_SELECT
        self.reset()

    def reset(self) -> None:
        """Back to ``x0`` and ``P0``."""
        self.x: FloatArray = np.asarray(self.config.x0, dtype=np.float64).copy()
        self.p: FloatArray = np.diag(np.asarray(self.config.p0_diag, dtype=np.float64))
        self._last_s: float | None = None

    def update(self, measurement: WallMeasurement | None, stamp_s: float,
               odom: Pose2D | None = None) -> RowEstimate:
        """One frame; ``odom`` is accepted for the common filter interface and ignored (B.7 has no odometry)."""
        last = self._last_s
        stamp = _check_stamp(stamp_s, last)
        y = None if measurement is None else measurement_vector(measurement, self.config.distance_source)
        dt = self.config.dt_s
        if self.config.use_stamps:
            dt = 0.0 if last is None else stamp - last
        x, p = kf_predict(self.x, self.p, thesis_transition(dt), self._q)
        if y is not None:
            x, p, _, _ = kf_update(x, p, y, self._h, self._r)
        self.x, self.p, self._last_s = x, p, stamp
        return _estimate(stamp, x, p, measured=y is not None)


# --- the constant-velocity filter ---------------------------------------------------------------


@dataclass(frozen=True)
class CVKalmanConfig:
    """vinerow's constant-velocity filter (not in the thesis; defaults from the simulated D435 runs).

    Process noise: acceleration as white noise of spectral density
    ``q = sigma_a**2`` with ``sigma_a = *_accel_noise``.  While tracking a
    row the heading's acceleration is that of the small steering corrections
    (a few deg/s²) and the distance's is ``v * heading_rate`` (a few cm/s²
    at 0.5 m/s).  Larger values track turns faster but pass more noise
    (docs/control.md has the trade-off on the noisy ramp).
    """

    heading_accel_noise_degps2: float = 2.0  # sigma_a of the heading (deg/s² per √Hz)
    distance_accel_noise_mps2: float = 0.05  # sigma_a of the distance (m/s² per √Hz)
    # with odometry (update(..., odom=pose)) the robot's own motion is a known input and the process noise is
    # only the wall's: its bending as the robot drives along it (the face's offset varies on >= 4 m wavelengths)
    wall_heading_accel_noise_degps2: float = 0.4  # sigma_a of the wall's direction, seen at the driving speed
    wall_distance_accel_noise_mps2: float = 0.001  # sigma_a of the wall's lateral position
    odometry_yaw_noise_deg: float = 0.05  # odometry yaw error per step of one metre, random walk (per √m)
    odometry_distance_noise_m: float = 0.002  # lateral error from odometry per √m driven
    wall_side: WallSide = WallSide.RIGHT  # which side the followed wall is on (side_sign: its sign on the distance)
    use_odometry: bool = True  # False: ignore the odom argument of update (the robot's motion is process noise)
    heading_noise_deg: float = 1.3  # measurement sigma of the plane's heading (simulated D435 at 0.3 m: 1.28 deg)
    # measurement sigma of the plane's distance, as white noise: the simulated canopy's error at the camera's
    # height (geometry.wall_from_plane) is 0.36-0.41 cm frame to frame, but about half of it is correlated over
    # 0.3-0.5 m of travel (successive plane windows overlap), which averages down like white noise of about
    # twice that sigma (docs/control.md, "Correlated distance noise")
    distance_noise_m: float = 0.006
    initial_heading_rate_sigma_degps: float = 10.0  # prior on the rates at (re)initialisation
    initial_distance_rate_sigma_mps: float = 0.3
    gate_probability: float = 0.9999  # chi-square gate, 2 dof: reject innovations beyond this quantile
    reset_after_s: float = 1.5  # no accepted measurement for this long: restart from the next one
    adaptive_noise: bool = True  # scale R by the innovations' mean NIS (covariance matching, Mehra 1972)
    noise_adapt_rate: float = 0.02  # per measurement (about 50 frames, 1.7 s at 30 Hz)
    max_noise_scale: float = 100.0  # R may grow up to this factor (10 x the sigmas)
    max_predict_s: float = 0.5  # a single prediction step longer than this is split (numerics only)
    distance_source: DistanceSource = DistanceSource.PERPENDICULAR  # or THESIS (|p_base| of B.4)
    prior_distance_m: float = 1.5  # reported before the first measurement (B.7's x0), with measured=False

    def __post_init__(self) -> None:
        for name in (
            "heading_accel_noise_degps2",
            "distance_accel_noise_mps2",
            "wall_heading_accel_noise_degps2",
            "wall_distance_accel_noise_mps2",
            "odometry_yaw_noise_deg",
            "odometry_distance_noise_m",
            "heading_noise_deg",
            "distance_noise_m",
            "initial_heading_rate_sigma_degps",
            "initial_distance_rate_sigma_mps",
            "reset_after_s",
            "max_predict_s",
            "max_noise_scale",
            "prior_distance_m",
        ):
            check_positive(getattr(self, name), f"CVKalmanConfig.{name}")
        chi2_threshold_2dof(self.gate_probability)
        check_choice(self.distance_source, "CVKalmanConfig.distance_source", DistanceSource)
        check_choice(self.wall_side, "CVKalmanConfig.wall_side", WallSide)
        if not 0.0 < self.noise_adapt_rate < 1.0:
            raise ConfigError(f"CVKalmanConfig.noise_adapt_rate must be in (0, 1), got {self.noise_adapt_rate!r}")
        if self.max_noise_scale < 1.0:
            raise ConfigError("CVKalmanConfig.max_noise_scale must be at least 1")

    @property
    def side_sign(self) -> float:
        """+1 for a wall on the right, -1 on the left: the sign of the robot's lateral motion on the distance."""
        return wall_side_sign(self.wall_side)


class ConstantVelocityKalman:
    """Constant-velocity Kalman filter on heading and distance with a chi-square gate.

    * The first measurement (and the first after ``reset_after_s`` without
      an accepted one) initialises the state at the measurement, rates 0.
    * ``update(None, t)`` predicts to ``t`` (``measured=False``).
    * ``update(wall, t, odom=pose)``: with the odometry pose of base_link the
      robot's own rotation and motion since the last call are a known input
      (:func:`motion_input`); the rates are then the wall's own (its bending
      as the robot drives along), with the much smaller ``wall_*`` process
      noise.  Without odometry the rates include the robot's steering.
    * A measurement whose normalised innovation ``νᵀ S⁻¹ ν`` exceeds the
      2-dof chi-square quantile of ``gate_probability`` is rejected: the
      estimate is the prediction (``measured=False``) and
      :attr:`last_rejected` is True.  The prediction's covariance grows
      with time, so the gate widens by itself while the wall is lost.
    * With ``adaptive_noise`` the measurement covariance is ``noise_scale * R``:
      after each gated measurement ``noise_scale *= 1 - a + a * min(NIS, gate) / 2``
      (the NIS of 2 dof has mean 2 when the model is right), clamped to
      ``[1, max_noise_scale]``.  A canopy noisier than configured (rough,
      porous, sunlit) then widens the filter's idea of the noise instead of
      failing the gate frame after frame; clean data never shrinks R below
      the configured value.
    """

    def __init__(self, config: CVKalmanConfig = CVKalmanConfig()) -> None:
        self.config = check_instance(config, "config", CVKalmanConfig)
        self._r = np.diag([config.heading_noise_deg**2, config.distance_noise_m**2])
        self._gate = chi2_threshold_2dof(config.gate_probability)
        self._h = H_SELECT
        self.reset()

    @property
    def gate_threshold(self) -> float:
        return self._gate

    @property
    def initialized(self) -> bool:
        return self._initialized

    def reset(self) -> None:
        """Forget everything: the next measurement initialises the filter."""
        c = self.config
        self.x: FloatArray = np.array([0.0, 0.0, 0.0, c.prior_distance_m])
        self.p: FloatArray = np.diag([1e4, 1e4, 1e4, 1e4])
        self._initialized = False
        self._last_s: float | None = None
        self._last_accepted_s: float | None = None
        self.last_rejected = False
        self.last_nis = 0.0
        self.noise_scale = 1.0
        self._odom: Pose2D | None = None

    def _initialise(self, y: FloatArray) -> None:
        c = self.config
        k = self.noise_scale
        self.x = np.array([0.0, y[0], 0.0, y[1]])
        self.p = np.diag(
            [
                c.initial_heading_rate_sigma_degps**2,
                k * c.heading_noise_deg**2,
                c.initial_distance_rate_sigma_mps**2,
                k * c.distance_noise_m**2,
            ]
        )
        self._initialized = True

    def _predict(self, dt: float, motion: tuple[float, float, float] | None) -> tuple[FloatArray, FloatArray]:
        c = self.config
        x, p = self.x, self.p
        if motion is None:
            q_h, q_d = c.heading_accel_noise_degps2**2, c.distance_accel_noise_mps2**2
        else:
            q_h, q_d = c.wall_heading_accel_noise_degps2**2, c.wall_distance_accel_noise_mps2**2
        if dt > 0:
            steps = max(1, math.ceil(dt / c.max_predict_s))
            h = dt / steps
            for _ in range(steps):
                x, p = kf_predict(x, p, cv_transition(h), cv_process_noise(h, q_h, q_d))
        if motion is not None:
            x, p = motion_input(x, p, motion[0], motion[1], motion[2], c.side_sign, c.odometry_yaw_noise_deg**2,
                                c.odometry_distance_noise_m**2)
        return x, p

    def _motion(self, odom: Pose2D | None) -> tuple[float, float, float] | None:
        """(forward_m, left_m, dyaw_deg) since the last pose, or None (no odometry now or before)."""
        if odom is None or not self.config.use_odometry:
            self._odom = None
            return None
        if not isinstance(odom, Pose2D):
            raise EstimationError(f"odom must be a Pose2D or None, got {type(odom).__name__}")
        values = (odom.x_m, odom.y_m, odom.yaw_rad)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise EstimationError(f"odometry pose is not finite: {odom!r}")
        prev, self._odom = self._odom, odom
        if prev is None:
            return None
        forward, left, dyaw = pose_delta(prev, odom)
        return forward, left, math.degrees(dyaw)

    def update(self, measurement: WallMeasurement | None, stamp_s: float,
               odom: Pose2D | None = None) -> RowEstimate:
        """One frame: ``measurement`` (None: no plane), its stamp, and optionally the odometry pose then."""
        stamp = _check_stamp(stamp_s, self._last_s)
        y = None if measurement is None else measurement_vector(measurement, self.config.distance_source)
        motion = self._motion(odom)
        self.last_rejected = False
        self.last_nis = 0.0
        if not self._initialized:
            self._last_s = stamp
            if y is None:
                return _estimate(stamp, self.x, self.p, measured=False)
            self._initialise(y)
            self._last_accepted_s = stamp
            return _estimate(stamp, self.x, self.p, measured=True)
        dt = stamp - (self._last_s if self._last_s is not None else stamp)
        x, p = self._predict(dt, motion) if dt > 0 or motion is not None else (self.x, self.p)
        self._last_s = stamp
        stale = self._last_accepted_s is None or stamp - self._last_accepted_s > self.config.reset_after_s
        if y is not None and stale:
            self._initialise(y)  # the prediction is too old to gate against: start again
            self._last_accepted_s = stamp
            return _estimate(stamp, self.x, self.p, measured=True)
        measured = False
        if y is not None:
            r = self.noise_scale * self._r
            nu, s = kf_innovation(x, p, y, self._h, r)
            self.last_nis = mahalanobis_sq(nu, s)
            if self.config.adaptive_noise:
                a = self.config.noise_adapt_rate
                ratio = min(self.last_nis, self._gate) / 2.0
                self.noise_scale = min(self.config.max_noise_scale, max(1.0, self.noise_scale * (1.0 - a + a * ratio)))
            if self.last_nis <= self._gate:
                x, p, _, _ = kf_update(x, p, y, self._h, r)
                self._last_accepted_s = stamp
                measured = True
            else:
                self.last_rejected = True
        self.x, self.p = x, p
        return _estimate(stamp, x, p, measured=measured)


class RowFilter(Protocol):
    """What the pipeline needs of a filter (``pipeline.FILTERS`` builds them by name): both filters above are one."""

    def update(self, measurement: WallMeasurement | None, stamp_s: float,
               odom: Pose2D | None = None) -> RowEstimate:
        """One frame: the measurement (None: no plane), its stamp and optionally the odometry pose."""
        ...

    def reset(self) -> None:
        """Forget everything."""
        ...
