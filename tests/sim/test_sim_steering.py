"""The simulated steering: mode changes turn the wheels linearly, the Ackermann angle moves at its rate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vinerow.config import RobotGeometry
from vinerow.records import SteeringMode
from vinerow.sim.steering import SteeringMechanism, toward
from vinerow.vehicle.kinematics import steer_limit_rad, wheel_angles

M = SteeringMode
G = RobotGeometry()


def mechanism() -> SteeringMechanism:
    return SteeringMechanism(G, mode_change_s=5.0, steer_rate_radps=math.radians(60.0))


def test_starts_straight_in_2wd() -> None:
    s = mechanism()
    assert (s.mode, s.reported_mode, s.changing) == (M.TWO_WD, M.TWO_WD, False)
    assert np.array_equal(s.angles_rad, np.zeros(4))
    assert s.steering_word() == 0.0


def test_a_mode_change_turns_the_wheels_linearly_then_reaches_the_mode() -> None:
    s = mechanism()
    target = wheel_angles(M.SIDE, 0.0, G)
    s.start_change(M.SIDE, 1.0)
    assert s.changing
    assert (s.mode, s.reported_mode) == (M.TWO_WD, M.SIDE)  # the old mode until the wheels are there
    np.testing.assert_allclose(s.angles_rad, 0.2 * target)
    s.advance_change(1.5)
    np.testing.assert_allclose(s.angles_rad, 0.5 * target)
    s.advance_change(2.5)
    assert not s.changing
    assert s.mode is M.SIDE
    assert np.array_equal(s.angles_rad, target)
    assert s.steering_word() == -1.0  # B.5: side sends W = -1


def test_a_change_centres_the_steering() -> None:
    s = mechanism()
    s.steer(0.3, 10.0)
    assert s.steer_rad > 0.0
    s.start_change(M.FOUR_WD, 0.1)
    assert s.steer_rad == s.steer_cmd_rad == 0.0


def test_steering_moves_at_its_rate_and_is_clipped_to_the_lock() -> None:
    s = mechanism()
    lock = steer_limit_rad(G)
    s.steer(10.0, 0.1)
    assert s.steer_cmd_rad == pytest.approx(lock)
    assert s.steer_rad == pytest.approx(math.radians(6.0))
    np.testing.assert_allclose(s.angles_rad, wheel_angles(M.TWO_WD, s.steer_rad, G))
    assert s.steering_word() == pytest.approx(math.radians(6.0) / lock)
    assert s.steering_word(measured_steer=False) == pytest.approx(1.0)  # the command runs ahead
    s.steer(10.0, 1.0)
    assert s.steer_rad == pytest.approx(lock)


def test_no_steering_angle_in_circ() -> None:
    s = mechanism()
    s.start_change(M.CIRC, 5.0)
    s.steer(0.3, 1.0)
    assert s.steer_rad == s.steer_cmd_rad == 0.0
    assert np.array_equal(s.angles_rad, wheel_angles(M.CIRC, 0.0, G))


@given(value=st.floats(-5, 5), target=st.floats(-5, 5), step=st.floats(0, 2))
def test_toward_never_overshoots(value: float, target: float, step: float) -> None:
    out = toward(value, target, step)
    assert abs(out - value) <= step + 1e-12
    assert abs(target - out) <= abs(target - value) + 1e-12
