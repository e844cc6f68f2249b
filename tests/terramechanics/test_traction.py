"""Slip-aware torque distribution: lower slip and power than equal torques on a soft patch."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.errors import ConfigError
from vinerow.terramechanics.soils import get_soil
from vinerow.terramechanics.traction import distribute_torque, redistribute_by_slip, slip_at_torque, wheel_curves
from vinerow.terramechanics.wheel import wheel_forces

R, B = 0.13, 0.08
LOADS = np.full(4, 147.0)
SOFT_PATCH = [get_soil("clayey soil"), get_soil("sandy loam"), get_soil("sandy loam"), get_soil("sandy loam")]


@pytest.mark.parametrize("strategy", ["equal_torque", "equal_slip", "min_power"])
def test_every_strategy_delivers_the_required_pull(strategy: str) -> None:
    d = distribute_torque(get_soil("sandy loam"), R, B, LOADS, 10.0, strategy=strategy)
    assert d.total_pull_n == pytest.approx(10.0, abs=0.05)
    assert d.feasible
    # the reported state is the model's steady state at the chosen slips
    f = wheel_forces(get_soil("sandy loam"), R, B, LOADS, d.slip)
    np.testing.assert_allclose(d.torque_nm, f.torque_nm, rtol=1e-9)


def test_identical_wheels_share_torque_equally_under_every_strategy() -> None:
    results = [distribute_torque(get_soil("LETE sand"), R, B, LOADS, 20.0, strategy=s) for s in
               ("equal_torque", "equal_slip", "min_power")]
    for d in results:
        np.testing.assert_allclose(d.torque_nm, d.torque_nm[0], rtol=1e-3)
        assert d.power_per_speed_n == pytest.approx(results[0].power_per_speed_n, rel=2e-3)


@pytest.mark.parametrize("pull", [0.0, 20.0])
def test_slip_aware_beats_equal_torque_on_a_soft_patch(pull: float) -> None:
    equal = distribute_torque(SOFT_PATCH, R, B, LOADS, pull, strategy="equal_torque")
    for strategy in ("equal_slip", "min_power"):
        aware = distribute_torque(SOFT_PATCH, R, B, LOADS, pull, strategy=strategy)
        assert aware.total_pull_n == pytest.approx(pull, abs=0.1)
        assert aware.mean_slip < equal.mean_slip
        assert aware.power_per_speed_n < equal.power_per_speed_n
        assert aware.slip.max() < equal.slip.max()
        # the wheel on the soft patch gets less torque than its firm neighbours
        assert aware.torque_nm[0] < aware.torque_nm[1]
    assert equal.slip[0] > 0.9  # equal torques dig the soft wheel in


def test_min_power_is_no_worse_than_equal_slip() -> None:
    loads = np.array([180.0, 180.0, 115.0, 115.0])  # weight on the front axle
    a = distribute_torque(SOFT_PATCH, R, B, loads, 15.0, strategy="equal_slip")
    b = distribute_torque(SOFT_PATCH, R, B, loads, 15.0, strategy="min_power")
    assert b.power_per_speed_n <= a.power_per_speed_n * (1 + 1e-3)


def test_infeasible_pull_is_flagged_not_nan() -> None:
    d = distribute_torque(get_soil("sandy loam"), R, B, LOADS, 1e4)
    assert not d.feasible
    assert np.all(np.isfinite(d.torque_nm))
    assert 0.0 <= d.efficiency <= 1.0


def test_wheel_curves_shape() -> None:
    c = wheel_curves(get_soil("dry sand"), R, B, LOADS, np.linspace(0, 0.6, 7))
    assert c.drawbar_pull_n.shape == (4, 7)
    assert np.all(np.diff(c.drawbar_pull_n, axis=1) > 0)


def test_redistribute_by_slip_keeps_total_and_unloads_the_slipping_wheel() -> None:
    t = redistribute_by_slip(16.0, [0.1, 0.1, 0.1, 0.6])
    assert t.sum() == pytest.approx(16.0)
    assert t[3] < 0.1 * t[0]
    np.testing.assert_allclose(redistribute_by_slip(16.0, [0.3] * 4), 4.0)
    np.testing.assert_allclose(redistribute_by_slip(16.0, [0.99] * 4), 4.0)


def test_bad_traction_input() -> None:
    with pytest.raises(ConfigError, match="unknown torque strategy"):
        distribute_torque(get_soil("dry sand"), R, B, LOADS, 1.0, strategy="magic")
    with pytest.raises(ConfigError, match="one soil per wheel"):
        distribute_torque(SOFT_PATCH[:3], R, B, LOADS, 1.0)
    with pytest.raises(ConfigError):
        distribute_torque(get_soil("dry sand"), R, B, LOADS, float("nan"))
    with pytest.raises(ConfigError):
        distribute_torque(get_soil("dry sand"), R, B, LOADS, 1.0, max_slip=1.0)
    with pytest.raises(ConfigError):
        redistribute_by_slip(1.0, [])
    with pytest.raises(ConfigError):
        redistribute_by_slip(1.0, [0.1, float("nan")])
    with pytest.raises(ConfigError):
        redistribute_by_slip(1.0, [0.1], target_slip=1.5)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(
    loads=st.lists(st.floats(90.0, 220.0), min_size=4, max_size=4),
    pull=st.floats(-10.0, 20.0),
    soft=st.integers(0, 3),
)
def test_property_min_power_never_costs_more_than_equal_torque(loads: list[float], pull: float, soft: int) -> None:
    soils = [get_soil("sandy loam")] * 4
    soils[soft] = get_soil("clayey soil")
    a = distribute_torque(soils, R, B, np.array(loads), pull, strategy="min_power")
    b = distribute_torque(soils, R, B, np.array(loads), pull, strategy="equal_torque")
    assert np.all(np.isfinite(a.torque_nm))
    if a.feasible:
        assert a.total_pull_n == pytest.approx(pull, abs=0.2)
        assert a.power_per_speed_n <= b.power_per_speed_n * (1 + 1e-3)


@pytest.mark.parametrize("slip", [-0.6, -0.1, 0.0, 0.05, 0.3, 0.8])
def test_slip_at_torque_inverts_the_torque_curve(slip: float) -> None:
    soil = get_soil("sandy loam")
    f = wheel_forces(soil, R, B, 147.0, slip)
    s, z, dp = slip_at_torque(soil, R, B, 147.0, float(f.torque_nm))
    assert s == pytest.approx(slip, abs=1e-5)
    assert z == pytest.approx(float(f.sinkage_m), rel=1e-4)
    assert dp == pytest.approx(float(f.drawbar_pull_n), abs=1e-3)


def test_slip_at_torque_spins_and_locks() -> None:
    soil = get_soil("clayey soil")
    assert slip_at_torque(soil, R, B, 147.0, 50.0)[0] == 1.0
    assert slip_at_torque(soil, R, B, 147.0, -50.0)[0] == -1.0
    with pytest.raises(ConfigError):
        slip_at_torque(soil, R, B, 147.0, float("inf"))


def test_equal_torque_strategy_is_the_quasi_static_wheel() -> None:
    d = distribute_torque(SOFT_PATCH, R, B, LOADS, 5.0, strategy="equal_torque")
    for i, soil in enumerate(SOFT_PATCH):
        s, _z, _dp = slip_at_torque(soil, R, B, 147.0, float(d.torque_nm[i]))
        assert s == pytest.approx(float(d.slip[i]), abs=2e-3)
