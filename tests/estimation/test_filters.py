"""The thesis Kalman filter (B.7) and vinerow's constant-velocity filter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from support import wall
from vinerow.errors import ConfigError, EstimationError
from vinerow.estimation.filters import (
    ConstantVelocityKalman,
    CVKalmanConfig,
    ThesisKalman,
    ThesisKalmanConfig,
    chi2_threshold_2dof,
    cv_process_noise,
    kf_predict,
    kf_update,
    motion_input,
    thesis_transition,
)
from vinerow.records import Pose2D

# --- thesis filter -------------------------------------------------------------------------------


def test_thesis_first_step_matches_hand_computed_matrices() -> None:
    kf = ThesisKalman()
    est = kf.update(wall(0.8, 4.0), 0.0)
    dt = 0.15
    # P⁻ = A (0.1 I) Aᵀ + 0.1 I = diag(0.1, 0.1 (2 + dt²), 0.1, 0.1 (2 + dt²)); cross terms vanish
    p_pos = 0.1 * (2 + dt**2)
    k = p_pos / (p_pos + 0.5)
    assert est.heading_deg == pytest.approx(k * 4.0, abs=1e-12)
    assert est.distance_m == pytest.approx(1.5 + k * (0.8 - 1.5), abs=1e-12)
    assert est.heading_rate_degps == 0.0
    assert est.distance_rate_mps == 0.0
    expected_p = np.diag([0.1, p_pos * 0.5 / (p_pos + 0.5), 0.1, p_pos * 0.5 / (p_pos + 0.5)])
    np.testing.assert_allclose(est.covariance, expected_p, atol=1e-12)
    assert est.measured


def test_thesis_matrices_are_the_listing() -> None:
    a = thesis_transition(0.15)
    np.testing.assert_array_equal(a, [[0, 0, 0, 0], [0.15, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0.15, 1]])
    c = ThesisKalmanConfig()
    assert (c.dt_s, c.r_diag, c.q_diag, c.x0, c.p0_diag) == (0.15, (0.5, 0.5), (0.1,) * 4, (0, 0, 0, 1.5), (0.1,) * 4)


def test_thesis_converges_to_a_constant_input_and_rates_stay_zero() -> None:
    kf = ThesisKalman()
    for i in range(200):
        est = kf.update(wall(0.6, -3.0), i / 30)
        assert est.heading_rate_degps == 0.0
        assert est.distance_rate_mps == 0.0
    assert est.distance_m == pytest.approx(0.6, abs=1e-9)
    assert est.heading_deg == pytest.approx(-3.0, abs=1e-9)


def test_thesis_steady_gain_is_the_documented_0_3614() -> None:
    kf = ThesisKalman()
    for i in range(200):
        kf.update(wall(0.6, 0.0), float(i))
    before = kf.x[3]
    est = kf.update(wall(0.7, 0.0), 200.0)
    assert (est.distance_m - before) / 0.1 == pytest.approx(0.3614, abs=2e-4)


def test_thesis_prediction_only_keeps_the_state() -> None:
    kf = ThesisKalman()
    kf.update(wall(0.8, 2.0), 0.0)
    x = kf.x.copy()
    est = kf.update(None, 0.1)
    assert not est.measured
    assert est.distance_m == pytest.approx(x[3])
    assert est.covariance[3, 3] > kf.config.p0_diag[3] * 0


def test_thesis_distance_source() -> None:
    kf = ThesisKalman(ThesisKalmanConfig(distance_source="thesis"))
    for i in range(300):
        est = kf.update(wall(0.6, 0.0), float(i))
    assert est.distance_m == pytest.approx(math.hypot(0.6, 0.7), abs=1e-6)


def test_thesis_use_stamps_option() -> None:
    kf = ThesisKalman(ThesisKalmanConfig(use_stamps=True))
    kf.update(wall(0.8, 0.0), 0.0)
    kf.update(wall(0.8, 0.0), 0.5)
    assert kf.x[3] < 1.5


# --- plain functions -----------------------------------------------------------------------------


def test_chi2_threshold_matches_scipy() -> None:
    from scipy.stats import chi2

    for p in (0.5, 0.95, 0.99, 0.9999):
        assert chi2_threshold_2dof(p) == pytest.approx(chi2.ppf(p, 2), rel=1e-10)
    with pytest.raises(ConfigError):
        chi2_threshold_2dof(1.0)


def test_cv_process_noise_layout() -> None:
    q = cv_process_noise(0.1, 4.0, 2.0)
    np.testing.assert_allclose(q[0:2, 0:2], 4.0 * np.array([[0.1, 0.005], [0.005, 0.001 / 3]]))
    np.testing.assert_allclose(q[2:4, 2:4], 2.0 * np.array([[0.1, 0.005], [0.005, 0.001 / 3]]))
    assert np.all(q[0:2, 2:4] == 0)


def test_kf_functions_scalar_known_answer() -> None:
    x, p = kf_predict(np.array([1.0]), np.array([[2.0]]), np.array([[1.0]]), np.array([[1.0]]))
    assert p[0, 0] == 3.0
    x, p, nu, s = kf_update(x, p, np.array([3.0]), np.array([[1.0]]), np.array([[1.0]]))
    assert x[0] == pytest.approx(1.0 + 0.75 * 2.0)
    assert p[0, 0] == pytest.approx(0.75)
    assert nu[0] == 2.0
    assert s[0, 0] == 4.0


# --- constant-velocity filter --------------------------------------------------------------------


def _ramp(rng: np.random.Generator, n: int = 450, rate_hz: float = 30.0):
    t = np.arange(n) / rate_hz
    d_true = 0.6 + 0.05 * t
    h_true = -2.0 + 1.0 * t
    d_meas = d_true + rng.normal(0, 0.01, n)
    h_meas = h_true + rng.normal(0, 0.5, n)
    return t, d_true, h_true, d_meas, h_meas


def _run(kf, t, d_meas, h_meas):
    out = [kf.update(wall(d, h, s), s) for s, d, h in zip(t, d_meas, h_meas, strict=True)]
    return np.array([e.distance_m for e in out]), np.array([e.heading_deg for e in out])


def test_cv_has_less_lag_and_error_than_thesis_on_a_noisy_ramp(rng: np.random.Generator) -> None:
    t, d_true, h_true, d_meas, h_meas = _ramp(rng)
    thesis_kf = ThesisKalman(ThesisKalmanConfig(x0=(0.0, -2.0, 0.0, 0.6)))
    d_th, h_th = _run(thesis_kf, t, d_meas, h_meas)
    d_cv, h_cv = _run(ConstantVelocityKalman(), t, d_meas, h_meas)
    burn = t > 2.0
    for est_th, est_cv, truth in ((d_th, d_cv, d_true), (h_th, h_cv, h_true)):
        err_th, err_cv = (est_th - truth)[burn], (est_cv - truth)[burn]
        lag_th, lag_cv = -err_th.mean(), -err_cv.mean()  # a lagging filter sits below a rising ramp
        assert abs(lag_cv) < 0.5 * abs(lag_th)
        assert np.sqrt(np.mean(err_cv**2)) < 0.9 * np.sqrt(np.mean(err_th**2))


def test_cv_gate_rejects_an_outlier() -> None:
    kf = ConstantVelocityKalman()
    for i in range(60):
        kf.update(wall(0.6, 0.0), i / 30)
    est = kf.update(wall(1.6, 0.0), 60 / 30)
    assert kf.last_rejected
    assert not est.measured
    assert kf.last_nis > kf.gate_threshold
    assert est.distance_m == pytest.approx(0.6, abs=0.005)
    est = kf.update(wall(0.605, 0.1), 61 / 30)
    assert est.measured
    assert not kf.last_rejected


def test_cv_prediction_only_follows_the_rate() -> None:
    kf = ConstantVelocityKalman()
    for i in range(90):
        s = i / 30
        kf.update(wall(0.6 + 0.1 * s, 0.0), s)
    est = kf.update(None, 3.5)
    assert not est.measured
    assert est.distance_m == pytest.approx(0.6 + 0.35, abs=0.01)
    assert est.distance_rate_mps == pytest.approx(0.1, abs=0.02)
    p_before = est.covariance[3, 3]
    est2 = kf.update(None, 3.8)
    assert est2.covariance[3, 3] > p_before


def test_cv_resets_after_a_long_gap() -> None:
    kf = ConstantVelocityKalman()
    for i in range(30):
        kf.update(wall(0.6, 0.0), i / 30)
    est = kf.update(wall(1.2, 5.0), 10.0)  # far beyond the gate, but the prediction is stale
    assert est.measured
    assert est.distance_m == 1.2
    assert est.heading_deg == 5.0


def test_cv_before_first_measurement_reports_prior_unmeasured() -> None:
    kf = ConstantVelocityKalman()
    est = kf.update(None, 0.0)
    assert not est.measured
    assert not kf.initialized
    assert est.distance_m == 1.5


def test_cv_uses_real_time_steps() -> None:
    a, b = ConstantVelocityKalman(), ConstantVelocityKalman()
    for kf, rate in ((a, 30.0), (b, 10.0)):
        for i in range(int(3 * rate)):
            s = i / rate
            kf.update(wall(0.6 + 0.1 * s, 0.0), s)
    ea, eb = a.update(None, 3.0), b.update(None, 3.0)
    assert ea.distance_m == pytest.approx(eb.distance_m, abs=0.005)


@pytest.mark.parametrize("factory", [ThesisKalman, ConstantVelocityKalman])
def test_time_going_backwards_is_refused(factory) -> None:
    kf = factory()
    kf.update(wall(0.6, 0.0), 1.0)
    with pytest.raises(EstimationError, match="backwards"):
        kf.update(wall(0.6, 0.0), 0.5)


@pytest.mark.parametrize("factory", [ThesisKalman, ConstantVelocityKalman])
@pytest.mark.parametrize(("d", "h", "s"), [(math.nan, 0.0, 0.0), (0.6, math.inf, 0.0), (0.6, 0.0, math.nan)])
def test_non_finite_input_is_refused(factory, d: float, h: float, s: float) -> None:
    with pytest.raises(EstimationError):
        factory().update(wall(d, h), s)


@pytest.mark.parametrize(
    "make",
    [
        lambda: ThesisKalmanConfig(dt_s=0.0),
        lambda: ThesisKalmanConfig(r_diag=(0.5, -1.0)),
        lambda: ThesisKalmanConfig(x0=(0.0, 0.0, 1.5)),
        lambda: ThesisKalmanConfig(distance_source="camera"),
        lambda: CVKalmanConfig(gate_probability=1.5),
        lambda: CVKalmanConfig(distance_noise_m=0.0),
        lambda: CVKalmanConfig(reset_after_s=math.nan),
        lambda: CVKalmanConfig(wall_side="up"),
        lambda: CVKalmanConfig(wall_heading_accel_noise_degps2=0.0),
        lambda: CVKalmanConfig(odometry_yaw_noise_deg=-1.0),
    ],
)
def test_bad_configs_are_refused(make) -> None:
    with pytest.raises(ConfigError):
        make()


@settings(max_examples=60, derandomize=True, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(0.001, 0.5),
            st.one_of(st.none(), st.tuples(st.floats(0.0, 5.0), st.floats(-80.0, 80.0))),
        ),
        min_size=1,
        max_size=40,
    )
)
def test_cv_never_outputs_nan_and_covariance_stays_symmetric_psd(steps) -> None:
    kf = ConstantVelocityKalman()
    s = 0.0
    for dt, meas in steps:
        s += dt
        est = kf.update(None if meas is None else wall(meas[0], meas[1]), s)
        assert math.isfinite(est.distance_m)
        assert math.isfinite(est.heading_deg)
        np.testing.assert_allclose(est.covariance, est.covariance.T)
        assert np.all(np.linalg.eigvalsh(est.covariance) > -1e-9)


def test_cv_adapts_to_noise_larger_than_configured(rng: np.random.Generator) -> None:
    kf = ConstantVelocityKalman()  # configured for 0.4 cm and 1.3 deg; the data are 5 x noisier
    sd, sh = 5 * kf.config.distance_noise_m, 5 * kf.config.heading_noise_deg
    rejected = 0
    for i in range(600):
        est = kf.update(wall(0.6 + rng.normal(0, sd), rng.normal(0, sh)), i / 30)
        rejected += kf.last_rejected
    assert kf.noise_scale > 10.0  # true variance is 25 x the configured one
    assert rejected < 30
    assert abs(est.distance_m - 0.6) < 0.1
    fixed = ConstantVelocityKalman(CVKalmanConfig(adaptive_noise=False))
    rejected_fixed = 0
    for i in range(600):
        fixed.update(wall(0.6 + rng.normal(0, sd), rng.normal(0, sh)), i / 30)
        rejected_fixed += fixed.last_rejected
    assert rejected_fixed > 3 * rejected
    assert fixed.noise_scale == 1.0


def test_cv_noise_scale_never_shrinks_below_one() -> None:
    kf = ConstantVelocityKalman()
    for i in range(300):
        kf.update(wall(0.6, 0.0), i / 30)  # noise-free: NIS near 0
    assert kf.noise_scale == 1.0


# --- odometry as a known input ------------------------------------------------------------------


@pytest.mark.parametrize(("side", "sign"), [("right", 1.0), ("left", -1.0)])
def test_motion_input_known_answers(side: str, sign: float) -> None:
    """Drive 0.2 m at 30 deg to the wall line while turning 4 deg: theta + 4, d + s 0.2 sin 32 deg."""
    x = np.array([0.0, 30.0, 0.0, 0.6])
    p = np.diag([1.0, 0.25, 0.01, 1e-4])
    x2, p2 = motion_input(x, p, 0.2, 0.0, 4.0, sign, q_yaw_deg2=0.01, q_lateral_m2=1e-6)
    assert x2[1] == pytest.approx(34.0)
    assert x2[3] == pytest.approx(0.6 + sign * 0.2 * math.sin(math.radians(32.0)))
    g = sign * 0.2 * math.cos(math.radians(32.0)) * math.pi / 180.0
    assert p2[3, 3] == pytest.approx(1e-4 + g * g * 0.25 + 1e-6 * 0.2)
    assert p2[1, 3] == pytest.approx(g * 0.25)
    assert p2[1, 1] == pytest.approx(0.25 + 0.01 * 0.2)
    np.testing.assert_allclose(p2, p2.T)
    assert x[1] == 30.0  # the input is not modified


@pytest.mark.parametrize(("side", "sign"), [("right", 1.0), ("left", -1.0)])
def test_motion_input_counts_the_sideways_slide(side: str, sign: float) -> None:
    """A crab step of 0.1 m to the left, square to a wall on the right, moves it 0.1 m away (nearer on the left)."""
    x = np.array([0.0, 0.0, 0.0, 0.6])
    p = np.diag([1.0, 0.25, 0.01, 1e-4])
    x2, _ = motion_input(x, p, 0.0, 0.1, 0.0, sign, q_yaw_deg2=0.0, q_lateral_m2=0.0)
    assert x2[3] == pytest.approx(0.6 + sign * 0.1)
    # at 30 deg to the wall, forward 0.2 and left 0.05: the move's component along the wall normal
    x = np.array([0.0, 30.0, 0.0, 0.6])
    x3, p3 = motion_input(x, p, 0.2, 0.05, 0.0, sign, q_yaw_deg2=0.0, q_lateral_m2=0.0)
    psi = math.radians(30.0)
    assert x3[3] == pytest.approx(0.6 + sign * (0.2 * math.sin(psi) + 0.05 * math.cos(psi)))
    g = sign * (0.2 * math.cos(psi) - 0.05 * math.sin(psi)) * math.pi / 180.0  # d(d)/d(theta), theta in degrees
    assert p3[1, 3] == pytest.approx(g * 0.25)
    eps = 1e-4  # the Jacobian against a finite difference of the state update
    xe = x.copy()
    xe[1] += eps
    xe3, _ = motion_input(xe, p, 0.2, 0.05, 0.0, sign, q_yaw_deg2=0.0, q_lateral_m2=0.0)
    assert (xe3[3] - x3[3]) / eps == pytest.approx(g, rel=1e-5)


def test_cv_with_odometry_follows_a_crabbing_robot() -> None:
    """The robot slides sideways away from the wall at 5 cm/s with no rotation; odometry says so."""
    kf = ConstantVelocityKalman(CVKalmanConfig())
    for k in range(91):
        t = k / 30.0
        d = 0.6 + 0.05 * t
        e = kf.update(wall(d, 0.0), t, odom=Pose2D(0.0, 0.05 * t, 0.0))
    assert e.distance_m == pytest.approx(0.6 + 0.05 * 3.0, abs=5e-4)
    # then 1 s without a plane: the prediction moves with the robot
    for k in range(91, 121):
        t = k / 30.0
        e = kf.update(None, t, odom=Pose2D(0.0, 0.05 * t, 0.0))
    assert e.distance_m == pytest.approx(0.6 + 0.05 * 4.0, abs=2e-3)


def _turning_robot(rng: np.random.Generator, n: int = 900, rate_hz: float = 30.0):
    """A robot at 0.5 m/s weaving (yaw +-3 deg, 6 s period) along a straight wall on its right, noisy planes."""
    t = np.arange(n) / rate_hz
    yaw = np.radians(3.0) * np.sin(2 * math.pi * t / 6.0)
    x = np.zeros(n)
    lateral = np.zeros(n)  # distance to the wall (on the right, at y = -0.6) minus 0.6, driven by the yaw: y = lateral
    for k in range(1, n):
        dt = t[k] - t[k - 1]
        x[k] = x[k - 1] + 0.5 * math.cos(yaw[k - 1]) * dt
        lateral[k] = lateral[k - 1] + 0.5 * math.sin(yaw[k - 1]) * dt
    d_true = 0.6 + lateral
    h_true = np.degrees(yaw)
    d_meas = d_true + rng.normal(0.0, 0.005, n)
    h_meas = h_true + rng.normal(0.0, 1.0, n)
    poses = [Pose2D(float(x[k]), float(lateral[k]), float(yaw[k])) for k in range(n)]
    return t, d_true, h_true, d_meas, h_meas, poses


def test_odometry_input_removes_the_lag_of_the_robots_own_turns(rng: np.random.Generator) -> None:
    """The heading the filter reports follows the robot's own weaving without lag when it gets the odometry."""
    t, d_true, h_true, d_meas, h_meas, poses = _turning_robot(rng)
    errors = {}
    for use in (False, True):
        kf = ConstantVelocityKalman(CVKalmanConfig(heading_noise_deg=1.0, distance_noise_m=0.005,
                                                   use_odometry=use, adaptive_noise=False))
        est = [kf.update(wall(float(d), float(h), float(s)), float(s), odom=pose)
               for s, d, h, pose in zip(t, d_meas, h_meas, poses, strict=True)]
        h = np.array([e.heading_deg for e in est])
        d = np.array([e.distance_m for e in est])
        settled = t > 2.0
        errors[use] = (float(np.sqrt(np.mean((h - h_true)[settled] ** 2))),
                       float(np.sqrt(np.mean((d - d_true)[settled] ** 2))))
    (h_plain, d_plain), (h_odo, d_odo) = errors[False], errors[True]
    assert h_odo < 0.7 * h_plain  # measured (seed 20261213): 0.24 deg against 0.39 deg
    assert h_odo < 0.35  # the raw planes are 1.0 deg
    assert d_odo < d_plain


def test_odometry_is_ignored_when_switched_off_or_absent() -> None:
    plain = ConstantVelocityKalman()
    off = ConstantVelocityKalman(CVKalmanConfig(use_odometry=False))
    for k in range(5):
        s = k / 30.0
        a = plain.update(wall(0.6, 1.0, s), s)
        b = off.update(wall(0.6, 1.0, s), s, odom=Pose2D(0.1 * k, 0.0, 0.05 * k))
        assert (a.distance_m, a.heading_deg) == pytest.approx((b.distance_m, b.heading_deg))


def test_odometry_prediction_through_a_gap_follows_the_robot() -> None:
    """No planes while the robot turns 10 deg on the spot: the predicted heading turns with it."""
    kf = ConstantVelocityKalman()
    for k in range(30):
        kf.update(wall(0.6, 0.0, k / 30.0), k / 30.0, odom=Pose2D(0.0, 0.0, 0.0))
    est = kf.update(None, 1.1, odom=Pose2D(0.0, 0.0, math.radians(10.0)))
    assert not est.measured
    assert est.heading_deg == pytest.approx(10.0, abs=0.05)
    assert est.distance_m == pytest.approx(0.6, abs=1e-3)


@pytest.mark.parametrize("odom", [Pose2D(math.nan, 0.0, 0.0), Pose2D(0.0, 0.0, math.inf), (0.0, 0.0, 0.0)])
def test_bad_odometry_is_refused(odom) -> None:
    kf = ConstantVelocityKalman()
    with pytest.raises(EstimationError):
        kf.update(wall(0.6, 0.0, 0.0), 0.0, odom=odom)
