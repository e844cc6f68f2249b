"""The simulated wheel-soil contact: firm ground exact, the kinematic slip model and its cache, rest, traction."""

from __future__ import annotations

import numpy as np
import pytest

from vinerow.config import RobotGeometry
from vinerow.errors import SimulationError
from vinerow.records import DriveCommand, SteeringMode
from vinerow.sim.contact import WheelSoilContact, equilibrium_slip_model
from vinerow.sim.robot import SimRobotConfig
from vinerow.terramechanics.soils import get_soil
from vinerow.terramechanics.wheel import equilibrium_slip
from vinerow.vehicle.kinematics import fit_twist, wheel_commands

G = RobotGeometry()
STRAIGHT = np.zeros(4)


def rim(speed_mps: float = 0.5) -> np.ndarray:
    return wheel_commands(DriveCommand(SteeringMode.TWO_WD, speed_mps, 0.0), G)[1]


def fixed_slip(slip: float, calls: list[object]):  # type: ignore[no-untyped-def]
    def model(soil, r, b, load):  # type: ignore[no-untyped-def]
        calls.append(soil)
        return slip, 0.01

    return model


def test_firm_ground_moves_with_the_command_exactly() -> None:
    c = WheelSoilContact(SimRobotConfig())
    twist = c.drive(0.0, 0.0, 0.0, STRAIGHT, rim(), (0.0, 0.0, 0.0), 0.01, None)
    assert twist == fit_twist(STRAIGHT, rim(), G)
    assert twist[0] == pytest.approx(0.5)
    assert not np.any(c.slip)
    assert not np.any(c.sinkage_m)
    assert c.power_w == 0.0
    assert c.stuck == (False, False, False, False)
    assert c.drive(0.0, 0.0, 0.0, STRAIGHT, rim(), twist, 0.01, lambda x, y: None) == twist  # None: firm


def test_kinematic_model_slows_the_body_by_the_slip_and_caches_per_soil_and_load() -> None:
    calls: list[object] = []
    c = WheelSoilContact(SimRobotConfig(), slip_model=fixed_slip(0.2, calls))
    soil = get_soil("sandy loam")
    for _ in range(3):
        twist = c.drive(0.0, 0.0, 0.0, STRAIGHT, rim(), (0.0, 0.0, 0.0), 0.01, lambda x, y: soil)
    assert twist[0] == pytest.approx(0.5 * 0.8)
    np.testing.assert_allclose(c.slip, 0.2)
    np.testing.assert_allclose(c.sinkage_m, 0.01)
    np.testing.assert_allclose(c.realised_slip, 0.2, atol=1e-12)
    assert len(calls) == 1  # four wheels of equal load, three steps: one model call


def test_at_rest_no_slip_but_the_soils_sinkage() -> None:
    c = WheelSoilContact(SimRobotConfig(), slip_model=fixed_slip(0.3, []))
    c.rest(0.0, 0.0, 0.0, lambda x, y: get_soil("sandy loam") if x > 0 else None)  # front wheels on soil
    assert not np.any(c.slip)
    np.testing.assert_allclose(c.sinkage_m, [0.0, 0.0, 0.01, 0.01])
    assert c.power_w == 0.0


def test_the_default_kinematic_model_is_the_equilibrium_slip() -> None:
    soil = get_soil("sandy loam")
    load = SimRobotConfig().loads_n()[0]
    assert equilibrium_slip_model(soil, 0.13, 0.08, load) == equilibrium_slip(soil, 0.13, 0.08, load)
    c = WheelSoilContact(SimRobotConfig(soil_model="kinematic"))
    c.drive(0.0, 0.0, 0.0, STRAIGHT, rim(), (0.0, 0.0, 0.0), 0.01, lambda x, y: soil)
    np.testing.assert_allclose(c.slip, equilibrium_slip(soil, G.wheel_radius_m, G.wheel_width_m, load)[0])


def test_force_model_on_soil_reports_torque_power_and_slip() -> None:
    c = WheelSoilContact(SimRobotConfig())
    soil = get_soil("sandy loam")
    twist = (0.0, 0.0, 0.0)
    for _ in range(50):
        twist = c.drive(0.0, 0.0, 0.0, STRAIGHT, rim(0.3), twist, 0.02, lambda x, y: soil)
    assert 0.0 < twist[0] < 0.3
    assert np.all(c.slip > 0.0)
    assert np.all(c.torque_nm > 0.0)
    assert c.power_w > 0.0
    assert np.all(c.sinkage_m > 0.0)


def test_traction_control_keeps_the_sum_and_slows_the_slipping_wheel() -> None:
    off = WheelSoilContact(SimRobotConfig())
    off.slip = np.array([0.1, 0.1, 0.1, 0.6])
    assert np.array_equal(off.traction(rim(), 0.1), rim())  # traction="none"
    on = WheelSoilContact(SimRobotConfig(traction="redistribute"))
    assert np.array_equal(on.traction(rim(), 0.1), rim())  # no slip yet: unchanged
    on.slip = np.array([0.1, 0.1, 0.1, 0.6])
    out = on.traction(rim(), 0.5)
    assert float(np.sum(out)) == pytest.approx(float(np.sum(rim())))
    assert out[3] < rim()[3]
    assert np.all(out[:3] > rim()[:3])


def test_a_bad_model_is_a_simulation_error() -> None:
    c = WheelSoilContact(SimRobotConfig(), slip_model=lambda soil, r, b, n: (float("nan"), 0.0))
    with pytest.raises(SimulationError, match="non-finite"):
        c.drive(0.0, 0.0, 0.0, STRAIGHT, rim(), (0.0, 0.0, 0.0), 0.01, lambda x, y: get_soil("sandy loam"))


def test_the_wheel_models_memo_is_a_declared_field_outside_the_soils_value() -> None:
    from dataclasses import replace

    from vinerow.terramechanics.soils import Soil
    from vinerow.terramechanics.wheel import wheel_forces

    soil = Soil.from_params(0.7, 5.27, 1515.04, 1.72, 29.0, 0.025, name="loam")
    twin = Soil.from_params(0.7, 5.27, 1515.04, 1.72, 29.0, 0.025, name="loam")
    wheel_forces(soil, 0.13, 0.08, 147.0, 0.2)
    assert set(soil.derived) == {"wheel_constants", "wheel_params"}
    assert not twin.derived
    assert soil == twin
    assert hash(soil) == hash(twin)
    assert "derived" not in repr(soil)
    assert not replace(soil, name="copy").derived
