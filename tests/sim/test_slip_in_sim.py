"""Wheel-soil truth of the simulated robot: realised slip, sinkage, torque; slip and soil-parameter estimation."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from soil_study import SpeedProfile, patchy_soil, slip_estimation_run, soil_param_run
from vinerow.config import RobotGeometry
from vinerow.errors import ConfigError
from vinerow.estimation.slip import slip_ratio, wheel_positions_m
from vinerow.records import DriveCommand, SteeringMode
from vinerow.sim.robot import RobotState, SimRobot, SimRobotConfig
from vinerow.terramechanics.soils import get_soil
from vinerow.terramechanics.wheel import equilibrium_slip

M = SteeringMode
CLAY = get_soil("clayey soil")
LOAM = get_soil("sandy loam")


def drive(robot: SimRobot, cmd: DriveCommand, steps: int, soil_at, dt: float = 0.01) -> RobotState:  # type: ignore[no-untyped-def]
    s = robot.state
    for _ in range(steps):
        s = robot.step(cmd, dt, soil_at)
    return s


def independent_realised_slip(s: RobotState, geometry: RobotGeometry) -> np.ndarray:
    """1 - v_i / (r omega_i) from the body twist, by the estimator's own formula (vinerow.estimation.slip)."""
    pos = wheel_positions_m(geometry)
    out = []
    for i in range(4):
        d = s.wheel_angles_rad[i]
        v = (s.vx_mps - s.wz_radps * pos[i, 1]) * math.cos(d) + (s.vy_mps + s.wz_radps * pos[i, 0]) * math.sin(d)
        out.append(slip_ratio(s.wheel_speeds_radps[i] * geometry.wheel_radius_m, v, 1e-6))
    return np.array(out)


def split(x_m: float, y_m: float):  # type: ignore[no-untyped-def]
    return CLAY if y_m > 0 else None  # left wheels on clayey soil, right wheels on firm ground


def test_force_model_reports_the_slip_of_each_wheels_own_ground_velocity() -> None:
    g = RobotGeometry()
    s = drive(SimRobot(), DriveCommand(M.TWO_WD, 0.3), 800, split)
    assert s.wheel_slip == pytest.approx(independent_realised_slip(s, g), abs=1e-9)
    assert s.realised_slip == pytest.approx(s.wheel_slip)
    assert s.wheel_slip[0] > s.wheel_slip[1] >= 0.0  # the wheel on clay slips more than the one on firm ground
    assert s.pose.yaw_rad > 0.0  # the clay side lags: the robot turns towards it (left)
    assert s.sinkage_m[0] > 0.0
    assert s.sinkage_m[1] == 0.0
    # the older kinematic model reports a slip the rigid body cannot realise
    k = drive(SimRobot(SimRobotConfig(soil_model="kinematic")), DriveCommand(M.TWO_WD, 0.3), 300, split)
    assert np.max(np.abs(k.wheel_slip - k.realised_slip)) > 0.1
    assert k.realised_slip == pytest.approx(independent_realised_slip(k, g), abs=1e-9)


@pytest.mark.parametrize("soil_name", ["sandy loam", "clayey soil", "dry sand"])
def test_uniform_soil_steady_state_is_the_equilibrium_slip(soil_name: str) -> None:
    soil = get_soil(soil_name)
    s = drive(SimRobot(), DriveCommand(M.TWO_WD, 0.3), 600, lambda x, y: soil)
    slip, sink = equilibrium_slip(soil, 0.13, 0.08, RobotGeometry().mass_kg * 9.80665 / 4)
    assert s.wheel_slip == pytest.approx([slip] * 4, abs=2e-3)
    assert s.sinkage_m == pytest.approx([sink] * 4, rel=1e-3)
    assert s.vx_mps == pytest.approx(0.3 * (1 - slip), abs=2e-3)
    assert np.all(s.wheel_torque_nm > 0.0)
    assert s.drive_power_w > 0.0
    assert s.energy_j > 0.0


def test_wider_and_larger_wheels_slip_and_sink_less() -> None:
    def steady(r_m: float, b_m: float) -> RobotState:
        cfg = SimRobotConfig(geometry=RobotGeometry(wheel_radius_m=r_m, wheel_width_m=b_m))
        return drive(SimRobot(cfg), DriveCommand(M.TWO_WD, 0.3), 500, lambda x, y: CLAY)

    thin, wide, large = steady(0.13, 0.08), steady(0.13, 0.2), steady(0.2, 0.2)
    assert thin.wheel_slip[0] > wide.wheel_slip[0] > large.wheel_slip[0]
    assert thin.sinkage_m[0] > wide.sinkage_m[0] > large.sinkage_m[0]
    assert thin.energy_j > wide.energy_j > large.energy_j


def test_side_and_circ_modes_slip_on_soil_without_drifting() -> None:
    r = SimRobot()
    drive(r, DriveCommand(M.SIDE, 0.0), 600, None)
    s = drive(r, DriveCommand(M.SIDE, 0.2), 400, lambda x, y: LOAM)
    assert 0.0 < s.wheel_slip[0] < 1.0
    assert s.vy_mps == pytest.approx(0.2 * (1 - s.wheel_slip[0]), rel=1e-3)
    assert abs(s.vx_mps) < 1e-3 * s.vy_mps
    assert abs(s.wz_radps) < 1e-3 * s.vy_mps
    r = SimRobot()
    drive(r, DriveCommand(M.CIRC, 0.0), 600, None)
    s = drive(r, DriveCommand(M.CIRC, 0.2), 400, lambda x, y: LOAM)
    assert math.hypot(s.pose.x_m, s.pose.y_m) < 1e-4
    assert 0.0 < s.wz_radps < 0.2 / math.hypot(0.58, 0.75) * 2


def test_wheels_dragged_sideways_meet_lateral_resistance() -> None:
    # steered on split soil: the body cannot follow every wheel's rolling direction; the soil takes the side slip
    s = drive(SimRobot(), DriveCommand(M.TWO_WD, 0.3, math.radians(20)), 300, split)
    assert np.any(np.abs(s.slip_angle_rad) > 1e-4)
    firm = drive(SimRobot(), DriveCommand(M.TWO_WD, 0.3, math.radians(20)), 300, None)
    assert s.wz_radps > firm.wz_radps > 0.0  # the clay (inner, left) side lags: the left turn tightens
    assert float(np.max(np.abs(s.slip_angle_rad))) < math.radians(15)  # lateral shear + bulldozing hold it


def test_soil_that_cannot_carry_the_wheel_holds_it() -> None:
    snow = get_soil("snow")
    s = drive(SimRobot(), DriveCommand(M.TWO_WD, 0.3), 100, lambda x, y: snow if y > 0 else None)
    assert s.stuck[0]
    assert s.stuck[3]
    assert not s.stuck[1]
    assert s.sinkage_m[0] == pytest.approx(0.13)
    assert s.wheel_slip[0] == 1.0
    everywhere = drive(SimRobot(), DriveCommand(M.TWO_WD, 0.3), 300, lambda x, y: snow)
    assert abs(everywhere.pose.x_m) < 1e-3  # stuck: the robot does not move


def test_braking_gives_negative_slip_and_tow_load_more_slip() -> None:
    r = SimRobot()
    drive(r, DriveCommand(M.TWO_WD, 0.4), 400, lambda x, y: LOAM)
    cruise = r.state.wheel_slip[0]
    s = r.step(DriveCommand(M.TWO_WD, 0.0), 0.01, lambda x, y: LOAM)
    s = drive(r, DriveCommand(M.TWO_WD, 0.0), 20, lambda x, y: LOAM)
    assert s.wheel_slip[0] < cruise
    r.tow_resistance_n = 30.0
    s = drive(r, DriveCommand(M.TWO_WD, 0.4), 800, lambda x, y: LOAM)
    assert s.wheel_slip[0] > cruise


def test_traction_control_slows_the_slipping_wheels_and_keeps_the_mean() -> None:
    cfg = SimRobotConfig(traction="redistribute")
    r = SimRobot(cfg)
    s = drive(r, DriveCommand(M.TWO_WD, 0.3), 500, patchy_soil(LOAM, get_soil("wet clayey soil"), period_m=100.0))
    plain = drive(SimRobot(), DriveCommand(M.TWO_WD, 0.3), 500, patchy_soil(LOAM, get_soil("wet clayey soil"),
                                                                                period_m=100.0))
    rim = s.wheel_speeds_radps
    assert rim.sum() == pytest.approx(plain.wheel_speeds_radps.sum(), rel=1e-3)
    assert rim[0] < rim[1]  # left wheels (in the wet stripe) slowed
    assert s.wheel_slip[0] < plain.wheel_slip[0]


def test_slip_estimator_tracks_the_simulator_truth() -> None:
    profile = SpeedProfile(((8.0, M.TWO_WD, 0.4, 0.0), (5.0, M.TWO_WD, 0.25, 0.3), (5.0, M.TWO_WD, 0.5, 0.0)))
    soil_at = patchy_soil(LOAM, get_soil("wet clayey soil"))
    vo = slip_estimation_run(soil_at, reference="vo", profile=profile, dt_s=0.02).metrics
    gps = slip_estimation_run(soil_at, reference="gps", profile=profile, dt_s=0.02).metrics
    assert vo["samples"] > 300
    assert vo["true_slip_mean"] > 0.3  # a soft test field
    assert vo["wheel_slip_mae"] < 0.05
    assert vo["overall_slip_mae"] < 0.05
    assert gps["wheel_slip_mae"] < 0.12  # 10 Hz at 5 cm/s: noisier
    assert vo["wheel_slip_mae"] < gps["wheel_slip_mae"]


@pytest.mark.parametrize("soil_name", ["sandy loam", "clayey soil"])
def test_dominant_soil_parameters_recovered_within_ten_percent(soil_name: str) -> None:
    res = soil_param_run(get_soil(soil_name))
    assert res.n_rel_error < 0.10
    assert res.phi_rel_error < 0.10
    assert res.slip_range[1] - res.slip_range[0] > 0.1  # slip varied along the run
    assert res.load_range_n[1] > res.load_range_n[0]


def test_dominant_parameters_from_a_different_start() -> None:
    soil = replace(LOAM, n=0.9, phi_deg=33.0)
    res = soil_param_run(soil, initial=(0.5, 20.0), seed=3)
    assert res.n_rel_error < 0.10
    assert res.phi_rel_error < 0.10


def test_bad_configs() -> None:
    with pytest.raises(ConfigError):
        SimRobotConfig(soil_model="magic")
    with pytest.raises(ConfigError):
        SimRobotConfig(traction="abs")
    with pytest.raises(ConfigError):
        SimRobotConfig(wheel_loads_n=(100.0, 100.0, 100.0))  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        SimRobotConfig(wheel_loads_n=(100.0, -1.0, 100.0, 100.0))
    with pytest.raises(ConfigError):
        SimRobotConfig(tow_resistance_n=-1.0)
    with pytest.raises(ConfigError):
        SimRobotConfig(traction_target_slip=1.5)
    with pytest.raises(ConfigError):
        slip_estimation_run(lambda x, y: LOAM, reference="radar")
