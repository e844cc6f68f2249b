"""Exact 4WS kinematics: ICRs as Appendix B.6 places them, rolling constraints, the twist fit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.config import RobotGeometry
from vinerow.errors import VehicleError
from vinerow.records import DriveCommand, SteeringMode
from vinerow.vehicle.kinematics import (
    body_twist,
    circ_radius_m,
    fit_twist,
    icr,
    rolling_speeds,
    steer_for_twist,
    turn_radius_m,
    unit_twist,
    wheel_angles,
    wheel_commands,
    wheel_positions,
)

G = RobotGeometry()
LOCK = math.radians(30)
M = SteeringMode


def test_icr_at_full_lock_is_where_b6_puts_it() -> None:
    # B.6 line 20: cir2wd = [depth/2, width/2 + depth*tan(pi/2 - steerang), 0] (x sign is B.6's ICR->centre vector)
    assert turn_radius_m(M.TWO_WD, LOCK, G) == pytest.approx(0.29 + 0.75 * math.tan(math.pi / 3))
    assert icr(M.TWO_WD, LOCK, G) == pytest.approx((-0.375, 0.29 + 0.75 * math.tan(math.pi / 3)))
    # B.6 line 21: cir4wd = [0, width/2 + depth/2*tan(pi/2 - steerang), 0]
    assert icr(M.FOUR_WD, -LOCK, G) == pytest.approx((0.0, -(0.29 + 0.375 * math.tan(math.pi / 3))))
    assert icr(M.CIRC, 0.0, G) == (0.0, 0.0)
    assert icr(M.SIDE, 0.0, G) is None
    assert icr(M.TWO_WD, 0.0, G) is None
    assert circ_radius_m(G) == pytest.approx(math.sqrt(0.58**2 + 0.75**2) / 2)  # B.6 diag


def test_wheel_angles_two_wd_left_turn() -> None:
    a = wheel_angles(M.TWO_WD, LOCK, G)
    r = turn_radius_m(M.TWO_WD, LOCK, G)
    # RL, RR straight; FL inner at the lock; FR outer, smaller (Ackermann)
    assert a[0] == pytest.approx(0.0)
    assert a[1] == pytest.approx(0.0)
    assert a[3] == pytest.approx(LOCK)
    assert a[2] == pytest.approx(math.atan(0.75 / (r + 0.29)))
    assert 0 < a[2] < a[3]


def test_wheel_angles_four_wd_counter_phase_and_side_circ() -> None:
    a = wheel_angles(M.FOUR_WD, -LOCK, G)
    assert a[2] == pytest.approx(-LOCK)  # FR inner on a right turn
    assert a[1] == pytest.approx(LOCK)  # RR inner, opposite angle
    assert a[0] == pytest.approx(-a[3])
    assert wheel_angles(M.SIDE, 0.0, G) == pytest.approx(np.full(4, math.pi / 2))
    c = wheel_angles(M.CIRC, 0.0, G)
    beta = math.atan(0.75 / 0.58)
    assert c == pytest.approx([beta, -beta, beta, -beta])


def test_circ_rolling_speeds_right_forward_left_backward() -> None:
    angles, rim = wheel_commands(DriveCommand(M.CIRC, 0.3), G)
    assert rim == pytest.approx([-0.3, 0.3, 0.3, -0.3])
    assert body_twist(DriveCommand(M.CIRC, 0.3), G) == pytest.approx((0.0, 0.0, 0.3 / circ_radius_m(G)))
    assert fit_twist(angles, rim, G) == pytest.approx((0.0, 0.0, 0.3 / circ_radius_m(G)))


def test_two_wd_centre_has_lateral_velocity() -> None:
    vx, vy, wz = body_twist(DriveCommand(M.TWO_WD, 0.5, LOCK), G)
    assert vx == pytest.approx(0.5)
    assert wz == pytest.approx(0.5 / turn_radius_m(M.TWO_WD, LOCK, G))
    assert vy == pytest.approx(wz * 0.375)
    # the rear axle centre moves purely forward
    assert vy - wz * 0.375 == pytest.approx(0.0)


def test_transitioning_command_does_not_move() -> None:
    assert body_twist(DriveCommand(M.SIDE, 0.5, transitioning=True), G) == (0.0, 0.0, 0.0)


@settings(max_examples=80, derandomize=True, deadline=None)
@given(
    mode=st.sampled_from(list(M)),
    steer=st.floats(-LOCK, LOCK),
    speed=st.floats(-1.0, 1.0),
)
def test_wheel_commands_roll_without_side_slip_and_fit_back(mode: SteeringMode, steer: float, speed: float) -> None:
    drive = DriveCommand(mode, speed, steer)
    twist = body_twist(drive, G)
    angles, rim = wheel_commands(drive, G)
    pos = wheel_positions(G)
    vx, vy, wz = twist
    for i in range(4):
        cv = np.array([vx - wz * pos[i, 1], vy + wz * pos[i, 0]])
        normal = np.array([-math.sin(angles[i]), math.cos(angles[i])])
        assert abs(cv @ normal) < 1e-9  # no lateral slip: contact velocity along the wheel
        assert abs(np.hypot(*cv) - abs(rim[i])) < 1e-9
    assert fit_twist(angles, rim, G) == pytest.approx(twist, abs=1e-12)
    assert np.all(np.abs(angles) <= math.pi / 2 + 1e-12)


def test_unequal_slip_gives_yaw_drift() -> None:
    angles, rim = wheel_commands(DriveCommand(M.TWO_WD, 0.5), G)
    slip = np.array([0.3, 0.0, 0.0, 0.3])  # left wheels slip
    vx, _vy, wz = fit_twist(angles, rim * (1 - slip), G)
    assert wz > 0  # the slower left side lags: the robot yaws to the left
    assert vx == pytest.approx(0.5 * (1 - 0.15))
    # side mode: front wheels slipping rotate the robot
    angles, rim = wheel_commands(DriveCommand(M.SIDE, 0.5), G)
    _, _, wz = fit_twist(angles, rim * (1 - np.array([0.0, 0.0, 0.4, 0.4])), G)
    assert wz < 0


@settings(max_examples=60, derandomize=True, deadline=None)
@given(
    mode=st.sampled_from([M.TWO_WD, M.FOUR_WD]),
    vx=st.floats(0.05, 1.0) | st.floats(-1.0, -0.05),
    wz=st.floats(-0.3, 0.3),
)
def test_steer_for_twist_gives_the_wanted_yaw_rate(mode: SteeringMode, vx: float, wz: float) -> None:
    steer, clipped = steer_for_twist(mode, vx, wz, G)
    assert abs(steer) <= LOCK + 1e-12
    got = unit_twist(mode, steer, G)[2] * vx
    if clipped:
        assert abs(steer) == pytest.approx(LOCK)
        assert abs(got) <= abs(wz) + 1e-12
        assert math.copysign(1, got) == math.copysign(1, wz)
    else:
        assert got == pytest.approx(wz, abs=1e-9)


def test_steer_for_twist_is_the_bicycle_model_for_a_narrow_track() -> None:
    narrow = RobotGeometry(track_m=1e-6)
    steer, _ = steer_for_twist(M.TWO_WD, 0.5, 0.1, narrow)
    assert steer == pytest.approx(math.atan(0.1 * 0.75 / 0.5))
    steer, _ = steer_for_twist(M.FOUR_WD, 0.5, 0.1, narrow)
    assert steer == pytest.approx(math.atan(0.1 * 0.75 / (2 * 0.5)))


def test_bad_inputs_raise_vehicle_error() -> None:
    with pytest.raises(VehicleError):
        turn_radius_m(M.TWO_WD, math.nan, G)
    with pytest.raises(VehicleError):
        turn_radius_m(M.SIDE, 0.1, G)
    with pytest.raises(VehicleError):
        body_twist(DriveCommand(M.TWO_WD, math.inf), G)
    with pytest.raises(VehicleError):
        fit_twist(np.zeros(3), np.zeros(4), G)
    with pytest.raises(VehicleError):
        steer_for_twist(M.CIRC, 0.5, 0.1, G)
    with pytest.raises(VehicleError):
        steer_for_twist(M.TWO_WD, math.nan, 0.1, G)
    assert rolling_speeds((0.0, 0.0, 0.0), np.zeros(4), G) == pytest.approx(np.zeros(4))
