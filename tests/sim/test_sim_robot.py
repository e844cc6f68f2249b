"""The simulated robot: kinematics per mode, mode changes, speed limit, encoders, soil slip."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.config import RobotGeometry
from vinerow.errors import ConfigError, SimulationError
from vinerow.records import DriveCommand, Pose2D, SteeringMode, VelocityCommand
from vinerow.sim.robot import RobotState, SimRobot, SimRobotConfig
from vinerow.vehicle.arbiter import Arbiter
from vinerow.vehicle.kinematics import circ_radius_m, turn_radius_m, wheel_angles

M = SteeringMode
G = RobotGeometry()
LOCK = math.radians(30)


def drive_for(robot: SimRobot, cmd: DriveCommand, seconds: float, dt: float = 0.02) -> RobotState:
    state = robot.state
    for _ in range(round(seconds / dt)):
        state = robot.step(cmd, dt)
    return state


def settle(robot: SimRobot, mode: SteeringMode, steer: float = 0.0) -> None:
    drive_for(robot, DriveCommand(mode, 0.0, steer), 6.0)
    assert robot.state.mode is mode
    assert not robot.state.transitioning


def test_initial_state() -> None:
    s = SimRobot(start=Pose2D(1.0, 2.0, 0.5)).state
    assert (s.pose.x_m, s.pose.y_m, s.pose.yaw_rad) == (1.0, 2.0, 0.5)
    assert s.mode is M.TWO_WD
    assert not s.transitioning
    assert s.encoder_ticks == (0, 0, 0, 0)
    assert s.wheel_angles_rad.shape == (4,)


def test_straight_with_acceleration_limit() -> None:
    r = SimRobot()
    s = r.step(DriveCommand(M.TWO_WD, 1.0), 0.1)
    assert s.speed_mps == pytest.approx(0.05)  # 0.5 m/s^2
    s = drive_for(r, DriveCommand(M.TWO_WD, 1.0), 10.0)
    # 10.1 s in all: 2 s to reach 1 m/s (1 m, the ramp integrated exactly), then 8.1 s at 1 m/s
    assert s.pose.x_m == pytest.approx(1.0 + 8.1, abs=1e-9)
    assert s.pose.y_m == 0.0
    assert s.vx_mps == pytest.approx(1.0)


def test_two_wd_full_lock_circle_radius() -> None:
    r = SimRobot()
    settle(r, M.TWO_WD, LOCK)
    radius = turn_radius_m(M.TWO_WD, LOCK, G)
    centre_dist = math.hypot(radius, G.wheelbase_m / 2)  # base_link is ahead of the rear axle
    xs, ys = [], []
    for _ in range(3000):
        s = r.step(DriveCommand(M.TWO_WD, 0.5, LOCK), 0.02)
        xs.append(s.pose.x_m)
        ys.append(s.pose.y_m)
    pts = np.array([xs, ys]).T[200:]
    # algebraic circle fit: x^2 + y^2 + D x + E y + F = 0
    a = np.column_stack([pts, np.ones(len(pts))])
    sol = np.linalg.lstsq(a, -(pts**2).sum(axis=1), rcond=None)[0]
    c = -sol[:2] / 2
    d = np.hypot(*(pts - c).T)
    assert d.mean() == pytest.approx(centre_dist, rel=1e-6)
    assert d.std() < 1e-6
    assert s.wz_radps == pytest.approx(0.5 / radius)


def test_mode_change_turns_the_wheels_without_moving() -> None:
    r = SimRobot()
    drive_for(r, DriveCommand(M.TWO_WD, 0.4), 2.0)
    x0 = r.state.pose.x_m
    moved = []
    state = r.state
    t = 0.0
    while state.mode is not M.SIDE or state.transitioning or t < 0.1:
        state = r.step(DriveCommand(M.SIDE, 0.3), 0.02)
        t += 0.02
        if state.transitioning:
            moved.append(state.pose.x_m)
            assert state.speed_mps == 0.0
            assert np.all(state.wheel_speeds_radps == 0.0)
    assert min(moved) == max(moved)  # no motion while turning
    assert moved[0] > x0  # it braked (moving) before turning
    # braking 0.4 m/s at 0.5 m/s^2 = 0.8 s, then 5 s of turning
    assert t == pytest.approx(0.8 + 5.0, abs=0.05)
    assert state.wheel_angles_rad == pytest.approx(wheel_angles(M.SIDE, 0.0, G))
    s = drive_for(r, DriveCommand(M.SIDE, 0.3), 4.0)
    assert s.vy_mps == pytest.approx(0.3)
    assert s.vx_mps == pytest.approx(0.0, abs=1e-12)


def test_steering_moves_at_the_steer_rate_with_ackermann_wheels() -> None:
    r = SimRobot()
    s = r.step(DriveCommand(M.TWO_WD, 0.0, LOCK), 0.1)
    assert s.steer_rad == pytest.approx(math.radians(6.0))  # 60 deg/s
    assert s.wheel_angles_rad == pytest.approx(wheel_angles(M.TWO_WD, math.radians(6.0), G))
    assert r.encoder_reading().steer == pytest.approx(0.2)  # measured: 6 of 30 deg
    assert r.encoder_reading(measured_steer=False).steer == pytest.approx(1.0)  # the command, as B.6 logs it
    s = drive_for(r, DriveCommand(M.TWO_WD, 0.0, LOCK), 1.0)
    assert s.steer_rad == pytest.approx(LOCK)
    drive_for(r, DriveCommand(M.SIDE, 0.0), 6.0)
    assert r.encoder_reading().steer == -1.0  # B.5 side: W = -1


def test_mode_change_angles_move_linearly() -> None:
    r = SimRobot()
    s = r.step(DriveCommand(M.CIRC, 0.0), 2.5)
    assert s.transitioning
    assert s.mode is M.CIRC
    assert s.settled_mode is None
    assert s.wheel_angles_rad == pytest.approx(0.5 * wheel_angles(M.CIRC, 0.0, G))
    s = r.step(DriveCommand(M.CIRC, 0.0), 2.5)
    assert s.settled_mode is M.CIRC


def test_circ_spins_in_place() -> None:
    r = SimRobot()
    settle(r, M.CIRC)
    s = drive_for(r, DriveCommand(M.CIRC, 0.3), 5.0)
    assert math.hypot(s.pose.x_m, s.pose.y_m) < 1e-12
    assert s.wz_radps == pytest.approx(0.3 / circ_radius_m(G))


def test_encoders_count_forward_rolling_and_wrap() -> None:
    start = 2**31 - 500
    r = SimRobot(SimRobotConfig(encoder_start_ticks=(start, start, start, start)))
    s = drive_for(r, DriveCommand(M.TWO_WD, 0.5), 4.0)
    expect = s.pose.x_m * G.ticks_per_turn / (2 * math.pi * G.wheel_radius_m)
    for t in s.encoder_ticks:
        assert t < 0  # wrapped past int32 max
        assert ((t - start) % 2**32) == pytest.approx(expect, abs=1.0)
        assert -(2**31) <= t < 2**31


def test_encoder_noise_is_seeded() -> None:
    def run(seed: int) -> tuple[int, ...]:
        r = SimRobot(SimRobotConfig(encoder_noise_ticks=2.0), rng=np.random.default_rng(seed))
        return drive_for(r, DriveCommand(M.TWO_WD, 0.5), 1.0).encoder_ticks

    assert run(1) == run(1)
    assert run(1) != run(2)


def test_with_the_arbiter_no_wheel_spins_while_transitioning() -> None:
    arb = Arbiter.autonomous()
    robot = SimRobot()
    plan = [VelocityCommand(0.3)] * 40 + [VelocityCommand(0.0, -0.2)] * 150 + [VelocityCommand(0.0, 0.0, 0.2)] * 150
    t = 0.0
    for cmd in plan:
        out = arb.step(t, planner=cmd, wheels_mode=robot.state.settled_mode)
        for _ in range(5):
            s = robot.step(out.drive, 0.02)
            if s.transitioning:  # (the robot may still be braking when the arbiter starts the change)
                assert np.all(s.wheel_speeds_radps == 0.0)
        t += 0.1
    assert robot.state.mode is M.CIRC
    assert robot.state.wz_radps == pytest.approx(0.2, rel=1e-6)


@settings(max_examples=40, derandomize=True, deadline=None)
@given(
    cmds=st.lists(
        st.tuples(st.sampled_from(list(M)), st.floats(-1, 1), st.floats(-LOCK, LOCK), st.integers(1, 60)),
        min_size=1,
        max_size=6,
    )
)
def test_property_sim_never_moves_while_transitioning_and_respects_accel(cmds: list) -> None:  # type: ignore[type-arg]
    r = SimRobot()
    prev = r.state
    for mode, speed, steer, n in cmds:
        for _ in range(n):
            s = r.step(DriveCommand(mode, speed, steer), 0.1)
            assert abs(s.speed_mps - prev.speed_mps) <= 0.05 + 1e-12
            if s.transitioning:
                assert s.pose == prev.pose
                assert s.encoder_ticks == prev.encoder_ticks
            prev = s


def _fake_slip(table: dict[str, float], calls: list[str]):  # type: ignore[no-untyped-def]
    def model(soil, radius_m, width_m, load_n):  # type: ignore[no-untyped-def]
        calls.append(soil)
        assert radius_m == G.wheel_radius_m
        assert width_m == G.wheel_width_m
        assert load_n == pytest.approx(G.mass_kg * 9.80665 / 4)
        return table[soil], 0.01 * table[soil]

    return model


def test_uniform_slip_shortens_the_path_and_cache_is_used() -> None:
    calls: list[str] = []
    r = SimRobot(slip_model=_fake_slip({"loam": 0.2}, calls))
    s = drive_for(r, DriveCommand(M.TWO_WD, 0.5), 6.0)
    r2 = SimRobot()
    s2 = drive_for(r2, DriveCommand(M.TWO_WD, 0.5), 6.0)
    r3 = SimRobot(slip_model=_fake_slip({"loam": 0.2}, calls))
    soil_at = lambda x, y: "loam"  # noqa: E731
    s3 = r3.state
    for _ in range(300):
        s3 = r3.step(DriveCommand(M.TWO_WD, 0.5), 0.02, soil_at)  # type: ignore[arg-type]
    assert s.pose.x_m == pytest.approx(s2.pose.x_m)  # no soil function: firm ground
    assert s3.pose.x_m == pytest.approx(0.8 * s2.pose.x_m)
    assert s3.encoder_ticks == s2.encoder_ticks  # the wheels turn the same; the ground lags
    assert s3.wheel_slip == pytest.approx([0.2] * 4)
    assert s3.sinkage_m == pytest.approx([0.002] * 4)
    assert len(calls) == 1  # one (soil, load) pair: cached
    assert abs(s3.pose.yaw_rad) < 1e-12


def test_unequal_slip_makes_the_robot_yaw() -> None:
    calls: list[str] = []
    r = SimRobot(slip_model=_fake_slip({"mud": 0.4, "firm": 0.0}, calls))
    soil_at = lambda x, y: "mud" if y > 0 else None  # noqa: E731  left wheels in mud
    s = r.state
    for _ in range(200):
        s = r.step(DriveCommand(M.TWO_WD, 0.5), 0.02, soil_at)  # type: ignore[arg-type]
    assert s.pose.yaw_rad > 0.05  # the left side lags: the robot drifts left
    assert s.wheel_slip[0] == pytest.approx(0.4)
    assert s.wheel_slip[1] == 0.0


def test_missing_terramechanics_or_bad_model() -> None:
    def broken(soil, r, w, n):  # type: ignore[no-untyped-def]
        return math.nan, 0.0

    r = SimRobot(slip_model=broken)
    with pytest.raises(SimulationError):
        r.step(DriveCommand(M.TWO_WD, 0.5), 0.1, lambda x, y: "x")  # type: ignore[arg-type,return-value]


def test_real_wheel_soil_model_and_impassable_soil() -> None:
    from vinerow.terramechanics.soils import get_soil

    loam = get_soil("sandy loam")
    r = SimRobot(SimRobotConfig(soil_model="kinematic"))  # r omega (1 - s): the exact relation below
    s = r.state
    for _ in range(50):
        s = r.step(DriveCommand(M.TWO_WD, 0.5), 0.02, lambda x, y: loam)
    assert 0.0 < s.wheel_slip[0] < 1.0
    assert s.sinkage_m[0] > 0.0
    firm = drive_for(SimRobot(), DriveCommand(M.TWO_WD, 0.5), 1.0)
    assert s.pose.x_m == pytest.approx(firm.pose.x_m * (1 - s.wheel_slip[0]))
    snow = get_soil("snow")  # cannot carry a 147 N wheel of 8 cm width: stuck
    r = SimRobot()
    for _ in range(20):
        s = r.step(DriveCommand(M.TWO_WD, 0.5), 0.02, lambda x, y: snow)
    assert s.wheel_slip == pytest.approx([1.0] * 4)
    assert s.pose.x_m == 0.0


def test_bad_inputs() -> None:
    r = SimRobot()
    with pytest.raises(SimulationError):
        r.step(DriveCommand(M.TWO_WD, 0.5), 0.0)
    with pytest.raises(SimulationError):
        r.step(DriveCommand(M.TWO_WD, 0.5), math.nan)
    with pytest.raises(SimulationError):
        r.step(DriveCommand(M.TWO_WD, math.inf), 0.1)
    with pytest.raises(SimulationError):
        r.step(DriveCommand("2wd", 0.1), 0.1)  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        SimRobotConfig(max_accel_mps2=0.0)
    with pytest.raises(ConfigError):
        SimRobotConfig(mode_change_s=-1.0)
    with pytest.raises(ConfigError):
        SimRobotConfig(encoder_start_ticks=(0, 0, 0))  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        SimRobotConfig(counter_bits=12)


PLANS = st.sampled_from(
    [
        None,
        VelocityCommand(0.3), VelocityCommand(0.0, -0.2), VelocityCommand(0.0, 0.2), VelocityCommand(0.0, 0.0, 0.3),
        VelocityCommand(0.3, 0.0, 0.2), VelocityCommand(-0.4, 0.0, -0.1), VelocityCommand(),
    ]
)


@settings(max_examples=30, derandomize=True, deadline=None)
@given(segments=st.lists(st.tuples(PLANS, st.integers(1, 90)), min_size=1, max_size=6), feedback=st.booleans())
def test_property_arbiter_and_sim_no_wheel_motion_during_a_mode_change(
    segments: list, feedback: bool  # type: ignore[type-arg]
) -> None:
    arb = Arbiter.autonomous()
    robot = SimRobot()
    t = 0.0
    for cmd, n in segments:
        for _ in range(n):
            out = arb.step(t, planner=cmd, wheels_mode=robot.state.settled_mode if feedback else None)
            before = robot.state
            s = robot.step(out.drive, 0.1)
            if out.drive.transitioning:
                assert out.drive.speed_mps == 0.0
            if s.transitioning:
                assert np.all(s.wheel_speeds_radps == 0.0)
                assert s.pose == before.pose
                assert s.encoder_ticks == before.encoder_ticks
            t += 0.1
