"""The fast Wong-Reece wheel: physics limits, agreement with the scipy reference, bad input."""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from vinerow.errors import ConfigError, SoilError
from vinerow.terramechanics.reference import reference_integrals, reference_wheel
from vinerow.terramechanics.soils import SOILS, Soil, get_soil
from vinerow.terramechanics.wheel import WheelModel, equilibrium_slip, wheel_forces

R = 0.13  # thesis wheel radius (B.6)
B = 0.08  # thesis wheel width (assumed, RobotGeometry)
W = 147.0  # 60 kg / 4 wheels

CARRYING = [name for name in SOILS if "snow" not in name]


def f1(soil: Soil, load: float, slip: float, **kw: object) -> tuple[float, float, float]:
    f = wheel_forces(soil, R, B, load, slip, **kw)  # type: ignore[arg-type]
    return float(f.sinkage_m), float(f.drawbar_pull_n), float(f.torque_nm)


# --- limits that must hold ------------------------------------------------------


@pytest.mark.parametrize("name", CARRYING)
def test_drawbar_pull_rises_with_slip_from_negative_at_zero(name: str) -> None:
    soil = get_soil(name)
    slips = np.linspace(0.0, 1.0, 41)
    f = wheel_forces(soil, R, B, np.full(41, W), slips)
    assert f.drawbar_pull_n[0] < 0.0  # compaction resistance: a free-rolling wheel needs a push
    assert np.all(np.diff(f.drawbar_pull_n) > 0.0)
    assert np.all(np.diff(f.torque_nm) > 0.0)
    assert np.all(np.isfinite(f.values))


@pytest.mark.parametrize("name", CARRYING)
def test_sinkage_grows_with_load_and_falls_with_width(name: str) -> None:
    soil = get_soil(name)
    loads = np.array([50.0, 100.0, 150.0, 250.0])
    z = wheel_forces(soil, R, B, loads, 0.1).sinkage_m
    assert np.all(np.diff(z) > 0.0)
    widths = [0.06, 0.1, 0.15, 0.25]
    zw = [float(wheel_forces(soil, R, b, W, 0.1).sinkage_m) for b in widths]
    assert all(a > b for a, b in itertools.pairwise(zw))


def test_stiffer_soil_sinks_less() -> None:
    base = get_soil("sandy loam")
    stiffer = Soil.from_params(base.n, base.kc_kN_per_m_n1 * 2, base.kphi_kN_per_m_n2 * 2, base.c_kPa, base.phi_deg,
                               base.K_m)
    assert f1(stiffer, W, 0.2)[0] < f1(base, W, 0.2)[0]
    assert f1(get_soil("LETE sand"), W, 0.2)[0] < f1(get_soil("dry sand"), W, 0.2)[0]


def test_braking_gives_negative_torque_and_pull() -> None:
    _z, dp, t = f1(get_soil("sandy loam"), W, -0.3)
    assert dp < 0
    assert t < 0
    # a locked wheel (skid s = -1) saturates the shear stress: finite, no NaN
    _z, dp, t = f1(get_soil("sandy loam"), W, -1.0)
    assert math.isfinite(dp)
    assert t < 0


def test_slip_angle_gives_a_lateral_force_opposing_it_and_bulldozing_adds() -> None:
    soil = get_soil("sandy loam")
    plus = wheel_forces(soil, R, B, W, 0.1, slip_angle_rad=0.2)
    minus = wheel_forces(soil, R, B, W, 0.1, slip_angle_rad=-0.2)
    none = wheel_forces(soil, R, B, W, 0.1, model=WheelModel(bulldozing=False), slip_angle_rad=0.2)
    assert float(plus.lateral_force_n) < 0 < float(minus.lateral_force_n)
    assert float(plus.lateral_force_n) == pytest.approx(-float(minus.lateral_force_n))
    assert float(plus.lateral_force_n) < float(none.lateral_force_n) < 0
    assert float(wheel_forces(soil, R, B, W, 0.1).lateral_force_n) == 0.0
    assert float(plus.steering_torque_nm) < 0 < float(minus.steering_torque_nm)
    assert float(wheel_forces(soil, R, B, W, 0.1).steering_torque_nm) == 0.0


def test_vectorised_over_wheels_matches_one_at_a_time() -> None:
    soil = get_soil("dry sand")
    loads = np.array([120.0, 150.0, 160.0, 140.0])
    slips = np.array([0.05, 0.1, 0.3, 0.6])
    betas = np.array([0.0, 0.1, -0.1, 0.2])
    f = wheel_forces(soil, R, B, loads, slips, slip_angle_rad=betas)
    assert f.sinkage_m.shape == (4,)
    for i in range(4):
        g = wheel_forces(soil, R, B, loads[i], slips[i], slip_angle_rad=float(betas[i]))
        np.testing.assert_allclose(f.values[:, i], g.values, rtol=1e-9, atol=1e-12)
    # scalar load broadcasts against array slips, 2-D shapes survive
    f2 = wheel_forces(soil, R, B, W, slips.reshape(2, 2))
    assert f2.drawbar_pull_n.shape == (2, 2)


def test_warm_start_gives_the_same_answer_as_cold() -> None:
    soil = get_soil("sandy loam")
    loads = np.full(4, W)
    cold = wheel_forces(soil, R, B, loads, 0.25)
    for guess in (cold.sinkage_m, cold.sinkage_m * 1.3, np.full(4, 1e-5), np.zeros(4), np.full(4, 0.12)):
        warm = wheel_forces(soil, R, B, loads, 0.25, sinkage_guess_m=guess)
        np.testing.assert_allclose(warm.values, cold.values, rtol=2e-6, atol=1e-9)


# --- agreement with the independent scipy quad + brentq implementation --------------


def _compare(soil: Soil, radius: float, width: float, load: float, slip: float, beta: float, tol: float) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = reference_wheel(soil, radius, width, load, slip, slip_angle_rad=beta)
    fast = wheel_forces(soil, radius, width, load, slip, slip_angle_rad=beta)
    force_scale = load
    assert float(fast.sinkage_m) == pytest.approx(ref.sinkage_m, rel=tol)
    # relative where the value is large, else relative to the force scale (the drawbar pull crosses zero)
    for got, want, scale in (
        (float(fast.drawbar_pull_n), ref.drawbar_pull_n, force_scale),
        (float(fast.torque_nm), ref.torque_nm, force_scale * radius),
        (float(fast.lateral_force_n), ref.lateral_force_n, force_scale),
        (float(fast.steering_torque_nm), ref.steering_torque_nm, force_scale * radius),
    ):
        assert abs(got - want) <= tol * max(abs(want), scale), (got, want)


@pytest.mark.parametrize("name", ["dry sand", "sandy loam", "clayey soil", "LETE sand", "heavy clay", "grenville loam"])
@pytest.mark.parametrize("load", [60.0, 147.0, 300.0])
def test_agrees_with_scipy_reference_to_half_a_percent(name: str, load: float) -> None:
    soil = get_soil(name)
    for slip in (-0.4, 0.0, 0.1, 0.3, 0.6, 0.9):
        _compare(soil, R, B, load, slip, 0.0, 5e-3)
    _compare(soil, 0.25, 0.2, load, 0.2, 0.15, 5e-3)


def test_within_a_tenth_of_a_percent_near_the_drawbar_zero_crossing() -> None:
    """The fixed Gauss order keeps the absolute drawbar error below 0.1 % of the load where DP = 0."""
    for name in ("dry sand", "sandy loam", "LETE sand", "clayey soil"):
        soil = get_soil(name)
        s0, _z = equilibrium_slip(soil, R, B, W)
        for slip in (max(s0 - 0.02, 0.0), s0, min(s0 + 0.02, 1.0)):
            _compare(soil, R, B, W, slip, 0.0, 1e-3)


def test_snow_cannot_carry_the_thesis_wheel_in_both_implementations() -> None:
    soil = get_soil("snow")
    with pytest.raises(SoilError, match="cannot carry"):
        wheel_forces(soil, R, B, W, 0.1)
    with pytest.raises(SoilError, match="cannot carry"):
        reference_wheel(soil, R, B, W, 0.1)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    load=st.floats(20.0, 400.0),
    slip=st.floats(-1.0, 1.0),
    width=st.floats(0.04, 0.4),
    beta=st.floats(-1.2, 1.2),
    name=st.sampled_from(CARRYING),
)
def test_property_outputs_are_finite_and_sinkage_below_radius(
    load: float, slip: float, width: float, beta: float, name: str
) -> None:
    soil = get_soil(name)
    # the most the soil carries: the vertical force at sinkage = radius (theta_1 = pi/2), by the quadrature reference
    capacity_n = reference_integrals(soil, R, width, math.pi / 2, slip, epsrel=1e-8)[0]
    assume(abs(load - capacity_n) > 0.01 * capacity_n)  # not at the edge, where the two solvers may round apart
    if load > capacity_n:  # too soft for this load: a clear error, not a NaN
        with pytest.raises(SoilError, match="cannot carry"):
            wheel_forces(soil, R, width, load, slip, slip_angle_rad=beta)
        return
    f = wheel_forces(soil, R, width, load, slip, slip_angle_rad=beta)
    assert np.all(np.isfinite(f.values))
    assert 0.0 < float(f.sinkage_m) < R
    assert 0.0 < float(f.entry_angle_rad) <= math.pi / 2


@settings(max_examples=40, deadline=None, derandomize=True)
@given(load=st.floats(30.0, 300.0), s1=st.floats(0.0, 1.0), s2=st.floats(0.0, 1.0))
def test_property_more_slip_more_pull(load: float, s1: float, s2: float) -> None:
    soil = get_soil("sandy loam")
    lo, hi = sorted((s1, s2))
    assume(hi - lo >= 1e-3)
    f = wheel_forces(soil, R, B, np.array([load, load]), np.array([lo, hi]))
    assert f.drawbar_pull_n[1] > f.drawbar_pull_n[0]


# --- equilibrium slip ------------------------------------------------------------


def test_equilibrium_slip_zeroes_the_net_pull() -> None:
    soil = get_soil("sandy loam")
    for resistance in (0.0, 5.0):
        s, z = equilibrium_slip(soil, R, B, W, resistance_n=resistance)
        assert 0.0 < s < 1.0
        dp = float(wheel_forces(soil, R, B, W, s).drawbar_pull_n)
        assert dp == pytest.approx(resistance, abs=1e-3)
        assert z == pytest.approx(float(wheel_forces(soil, R, B, W, s).sinkage_m), rel=1e-6)
    assert equilibrium_slip(soil, R, B, W, resistance_n=5.0)[0] > equilibrium_slip(soil, R, B, W)[0]


def test_equilibrium_slip_is_one_when_the_wheel_digs_in() -> None:
    s, z = equilibrium_slip(get_soil("wet clayey soil"), R, B, W)
    assert s == 1.0
    assert 0 < z < R
    assert equilibrium_slip(get_soil("sandy loam"), R, B, W, resistance_n=1e4)[0] == 1.0


def test_equilibrium_slip_is_zero_when_pull_is_positive_already() -> None:
    assert equilibrium_slip(get_soil("sandy loam"), R, B, W, resistance_n=-100.0)[0] == 0.0


def test_wider_wheels_need_less_slip_on_soft_soil() -> None:
    soil = get_soil("clayey soil")
    assert equilibrium_slip(soil, R, 0.25, W)[0] < equilibrium_slip(soil, R, B, W)[0]


# --- bad input ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("radius", "width", "load", "slip"),
    [
        (0.0, B, W, 0.1),
        (-0.1, B, W, 0.1),
        (math.nan, B, W, 0.1),
        (R, 0.0, W, 0.1),
        (R, -0.05, W, 0.1),
        (R, math.inf, W, 0.1),
        (R, B, 0.0, 0.1),
        (R, B, -10.0, 0.1),
        (R, B, math.nan, 0.1),
        (R, B, W, 1.01),
        (R, B, W, -1.5),
        (R, B, W, math.nan),
    ],
)
def test_bad_input_raises_config_error(radius: float, width: float, load: float, slip: float) -> None:
    with pytest.raises(ConfigError):
        wheel_forces(get_soil("sandy loam"), radius, width, load, slip)


def test_bad_array_inputs_raise() -> None:
    soil = get_soil("sandy loam")
    with pytest.raises(ConfigError, match="load_n"):
        wheel_forces(soil, R, B, np.array([W, -1.0, W, W]), 0.1)
    with pytest.raises(ConfigError, match="slip"):
        wheel_forces(soil, R, B, np.full(4, W), np.array([0.1, 0.2, 2.0, 0.1]))
    with pytest.raises(ConfigError, match="differ"):
        wheel_forces(soil, R, B, np.full(4, W), np.zeros(3))
    with pytest.raises(ConfigError, match="at least one"):
        wheel_forces(soil, R, B, np.zeros(0), 0.1)
    with pytest.raises(ConfigError, match="slip_angle"):
        wheel_forces(soil, R, B, W, 0.1, slip_angle_rad=2.0)
    with pytest.raises(ConfigError, match="slip_angle"):
        wheel_forces(soil, R, B, np.full(2, W), 0.1, slip_angle_rad=np.array([0.1, math.nan]))
    with pytest.raises(ConfigError, match="sinkage_guess"):
        wheel_forces(soil, R, B, W, 0.1, sinkage_guess_m=-0.01)
    with pytest.raises(ConfigError, match="numbers"):
        wheel_forces(soil, R, B, "heavy", 0.1)  # type: ignore[arg-type]


def test_load_the_soil_cannot_carry_raises_soil_error() -> None:
    with pytest.raises(SoilError, match="sinkage would exceed the wheel radius"):
        wheel_forces(get_soil("dry sand"), R, B, 5000.0, 0.1)
    with pytest.raises(SoilError):
        equilibrium_slip(get_soil("snow"), R, B, W)


@pytest.mark.parametrize(("c1", "c2", "rear"), [(0.0, 0.1, 0.0), (0.9, 0.2, 0.0), (0.4, 0.15, 0.1), (0.4, 0.15, -2.0)])
def test_bad_wheel_model_raises(c1: float, c2: float, rear: float) -> None:
    with pytest.raises(ConfigError):
        WheelModel(c1=c1, c2=c2, rear_angle_rad=rear)


def test_rear_contact_changes_the_answer_and_matches_reference() -> None:
    model = WheelModel(rear_angle_rad=-0.1)
    soil = get_soil("sandy loam")
    fast = wheel_forces(soil, R, B, W, 0.2, model=model)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = reference_wheel(soil, R, B, W, 0.2, model=model)
    assert float(fast.sinkage_m) == pytest.approx(ref.sinkage_m, rel=1e-3)
    assert float(fast.drawbar_pull_n) == pytest.approx(ref.drawbar_pull_n, rel=1e-3, abs=1e-3 * W)
    assert float(fast.sinkage_m) != pytest.approx(f1(soil, W, 0.2)[0], rel=1e-3)


def test_braking_deep_in_soft_soil_stays_within_a_tenth_of_a_percent() -> None:
    """The worst case of the order study: j changes sign inside the contact, sinkage ~0.8 r."""
    _compare(get_soil("swedish snow"), R, 0.2, 60.0, -0.5, 0.1, 1e-3)
    _compare(get_soil("snow"), R, 0.2, 60.0, -0.5, 0.1, 1e-3)


def test_substituted_gauss_rule_is_exact_for_polynomials() -> None:
    """int_0^1 x^k dx through x = u^3: the integrand 3 u^(3k+2) has degree <= 2N - 1 for k <= (2N - 3)/3."""
    from vinerow.terramechanics.wheel import GAUSS_ORDER, gauss_nodes

    for panels in (1, 3):
        g, w = gauss_nodes(GAUSS_ORDER, panels=panels)
        for k in range((2 * GAUSS_ORDER - 3) // 3 + 1):
            assert float(np.sum(w * g**k)) == pytest.approx(1.0 / (k + 1), rel=1e-12)
    with pytest.raises(ConfigError):
        gauss_nodes(0)
