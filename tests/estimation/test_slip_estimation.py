"""Online slip estimation on data generated from known slips (the simulator test comes with the simulator)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.config import RobotGeometry
from vinerow.errors import ConfigError, EstimationError
from vinerow.estimation.slip import (
    SlipEstimator,
    SlipEstimatorConfig,
    simulated_ground_velocity,
    slip_ratio,
    wheel_positions_m,
)
from vinerow.terramechanics.soils import get_soil
from vinerow.terramechanics.wheel import equilibrium_slip

GEOM = RobotGeometry()
R = GEOM.wheel_radius_m


def wheel_speeds_for(slips: np.ndarray, v_wheel: np.ndarray) -> np.ndarray:
    """Encoder speeds (rad/s) that produce the given slips at the given wheel ground speeds (driving/skid)."""
    surface = np.where(slips >= 0, v_wheel / (1.0 - np.minimum(slips, 0.999)), v_wheel * (1.0 + slips))
    return surface / R


def run(
    rng: np.random.Generator,
    slip_of_t: object,
    *,
    vx: float = 0.5,
    vy: float = 0.0,
    wz: float = 0.0,
    delta: np.ndarray | None = None,
    seconds: float = 20.0,
    gps_every: int = 5,
    gps_std: float = 0.05,
    encoder_std_radps: float = 0.02,
) -> tuple[SlipEstimator, list[tuple[float, np.ndarray, float]]]:
    est = SlipEstimator(SlipEstimatorConfig(ground_speed_std_mps=gps_std))
    pos = wheel_positions_m(GEOM)
    d = np.zeros(4) if delta is None else delta
    v_wheel = (vx - wz * pos[:, 1]) * np.cos(d) + (vy + wz * pos[:, 0]) * np.sin(d)
    out = []
    dt = 0.02  # 50 Hz encoders, GPS at 10 Hz
    for k in range(int(seconds / dt)):
        t = k * dt
        true = np.asarray(slip_of_t(t))  # type: ignore[operator]
        omega = wheel_speeds_for(true, v_wheel) + rng.normal(0.0, encoder_std_radps, 4)
        gps = simulated_ground_velocity((vx, vy), gps_std, rng) if k % gps_every == 0 else None
        e = est.step(t, omega, gps, yaw_rate_radps=wz, wheel_angle_rad=d)
        out.append((t, e.slip, e.overall_slip))
        assert np.all(np.isfinite(e.slip))
    return est, out


def test_constant_slips_per_wheel_are_recovered(rng: np.random.Generator) -> None:
    truth = np.array([0.1, 0.15, 0.3, 0.05])
    _, out = run(rng, lambda t: truth)
    slips = np.array([s for t, s, _ in out if t > 10.0])
    np.testing.assert_allclose(slips.mean(axis=0), truth, atol=0.02)
    assert np.all(np.abs(slips - truth).max(axis=0) < 0.1)
    overall = np.array([o for t, _, o in out if t > 10.0]).mean()
    # overall slip: 1 - mean ground speed / mean surface speed
    surface = 0.5 / (1 - truth)
    assert overall == pytest.approx(1 - 0.5 / surface.mean(), abs=0.02)


def test_slip_from_the_soil_model_is_recovered(rng: np.random.Generator) -> None:
    """Slips the Wong-Reece model predicts for the thesis wheel on four soils, one per wheel."""
    soils = ("sandy loam", "LETE sand", "rubicon sandy loam", "dry sand")
    truth = np.array([equilibrium_slip(get_soil(n), R, GEOM.wheel_width_m, 147.0)[0] for n in soils])
    _, out = run(rng, lambda t: truth)
    slips = np.array([s for t, s, _ in out if t > 10.0])
    np.testing.assert_allclose(slips.mean(axis=0), truth, atol=0.02)


def test_a_step_in_slip_is_tracked_within_two_seconds(rng: np.random.Generator) -> None:
    def truth(t: float) -> np.ndarray:
        return np.full(4, 0.1 if t < 10.0 else 0.4)

    _, out = run(rng, truth)
    late = np.array([s for t, s, _ in out if t > 12.0])
    np.testing.assert_allclose(late.mean(axis=0), 0.4, atol=0.03)


def test_braking_gives_the_skid_form(rng: np.random.Generator) -> None:
    truth = np.array([-0.2, -0.2, -0.1, -0.1])
    _, out = run(rng, lambda t: truth)
    slips = np.array([s for t, s, _ in out if t > 10.0])
    np.testing.assert_allclose(slips.mean(axis=0), truth, atol=0.02)


def test_turning_with_four_wheel_steer_uses_each_wheel_speed(rng: np.random.Generator) -> None:
    # 4wd turn: front wheels +15 deg, rear -15 deg, yaw rate from a gyro
    delta = np.radians([-15.0, -15.0, 15.0, 15.0])
    truth = np.array([0.2, 0.1, 0.1, 0.2])
    _, out = run(rng, lambda t: truth, vx=0.4, wz=0.3, delta=delta)
    slips = np.array([s for t, s, _ in out if t > 10.0])
    np.testing.assert_allclose(slips.mean(axis=0), truth, atol=0.03)


def test_standstill_reports_zero_slip_not_nan() -> None:
    est = SlipEstimator()
    for k in range(20):
        e = est.step(0.1 * k, np.zeros(4), (0.0, 0.0) if k % 2 == 0 else None)
        assert np.all(e.slip == 0.0)
        assert e.overall_slip == 0.0


def test_before_any_reference_the_slip_is_zero_with_infinite_std() -> None:
    e = SlipEstimator().step(0.0, np.full(4, 4.0), None)
    assert np.all(e.slip == 0.0)
    assert np.all(np.isinf(e.slip_velocity_std_mps))


def test_gps_dropout_keeps_the_last_estimate_and_grows_uncertainty(rng: np.random.Generator) -> None:
    est, _ = run(rng, lambda t: np.full(4, 0.2), seconds=5.0)
    before = est.step(5.0, np.full(4, 0.5 / 0.8 / R), (0.5, 0.0))
    after = est.step(7.0, np.full(4, 0.5 / 0.8 / R), None)
    np.testing.assert_allclose(after.slip, before.slip, atol=1e-9)
    assert np.all(after.slip_velocity_std_mps > before.slip_velocity_std_mps)


def test_slip_ratio_forms() -> None:
    assert slip_ratio(1.0, 0.8) == pytest.approx(0.2)  # 1 - v/(r omega)
    assert slip_ratio(0.8, 1.0) == pytest.approx(-0.2)  # r omega / v - 1
    assert slip_ratio(-1.0, -0.8) == pytest.approx(0.2)  # reversing
    assert slip_ratio(1.0, -0.5) == 1.0  # spinning while sliding back: clipped
    assert slip_ratio(0.0, 0.5) == -1.0  # locked wheel
    assert slip_ratio(0.5, 0.0) == 1.0  # spinning in place
    assert slip_ratio(0.001, 0.0) == 0.0


@settings(max_examples=80, deadline=None, derandomize=True)
@given(w=st.floats(-5, 5), v=st.floats(-5, 5))
def test_property_slip_ratio_is_bounded(w: float, v: float) -> None:
    s = slip_ratio(w, v)
    assert -1.0 <= s <= 1.0
    assert math.isfinite(s)


def test_bad_input_raises() -> None:
    est = SlipEstimator()
    est.step(1.0, np.ones(4), (0.1, 0.0))
    with pytest.raises(EstimationError, match="backwards"):
        est.step(0.5, np.ones(4), None)
    with pytest.raises(EstimationError, match="4 values"):
        est.step(2.0, np.ones(3), None)
    with pytest.raises(EstimationError, match="finite"):
        est.step(2.0, np.array([1, 1, np.nan, 1]), None)
    with pytest.raises(EstimationError, match="finite"):
        est.step(2.0, np.ones(4), (math.nan, 0.0))
    with pytest.raises(EstimationError, match="finite"):
        est.step(math.inf, np.ones(4), None)
    with pytest.raises(ConfigError):
        SlipEstimatorConfig(ground_speed_std_mps=0.0)
    with pytest.raises(ConfigError):
        simulated_ground_velocity((0.0, 0.0), -1.0, np.random.default_rng(0))


# --- against the simulator's truth --------------------------------------------------


@pytest.mark.parametrize(
    ("soil_name", "mode", "steer_rad"),
    [("sandy loam", "2wd", 0.0), ("dry sand", "4wd", 0.25), ("clayey soil", "2wd", 0.2)],
)
def test_slip_estimate_matches_the_simulator_truth(soil_name: str, mode: str, steer_rad: float) -> None:
    """SimRobot on one soil (slip from equilibrium_slip per wheel), encoders + 10 Hz noisy GPS + gyro."""
    from vinerow.records import DriveCommand, SteeringMode
    from vinerow.sim.robot import SimRobot

    soil = get_soil(soil_name)
    robot = SimRobot(rng=np.random.default_rng(1))
    est = SlipEstimator()
    gps_rng = np.random.default_rng(7)
    errors = []
    drive = DriveCommand(SteeringMode(mode), 0.5, steer_rad)
    for k in range(1000):  # 20 s at 50 Hz
        st = robot.step(drive, 0.02, soil_at=lambda x, y: soil)
        gps = simulated_ground_velocity((st.vx_mps, st.vy_mps), 0.05, gps_rng) if k % 5 == 0 else None
        e = est.step(st.stamp_s, st.wheel_speeds_radps, gps, yaw_rate_radps=st.wz_radps,
                     wheel_angle_rad=st.wheel_angles_rad)
        if st.stamp_s > 8.0:
            errors.append(e.slip - st.wheel_slip)
            assert e.overall_slip == pytest.approx(float(np.mean(st.wheel_slip)), abs=0.1)
    err = np.array(errors)
    assert np.all(np.abs(err.mean(axis=0)) < 0.02)
    assert np.all(np.sqrt(np.mean(err**2, axis=0)) < 0.04)
