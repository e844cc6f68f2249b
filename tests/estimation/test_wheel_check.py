"""estimation.odometry.WheelCheck: one encoder against the other three under the mode's kinematics."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.config import RobotGeometry
from vinerow.errors import ConfigError
from vinerow.estimation.odometry import EncoderReading, WheelCheck, WheelCheckConfig, mode_basis
from vinerow.records import SteeringMode, StopCause

G = RobotGeometry()


def readings(mode: SteeringMode, steer: float, speed_mps: float, seconds: float,
             scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0), rate_hz: float = 10.0,
             ) -> list[EncoderReading]:
    """Readings of a rigid robot moving along the mode's unit twist, each wheel's counts times ``scale``."""
    _, k = mode_basis(mode, steer, G)
    out = []
    for i in range(int(seconds * rate_hz) + 1):
        s = speed_mps * i / rate_hz
        ticks = [math.floor(s * float(k[w]) * scale[w] / G.metres_per_tick) for w in range(4)]
        out.append(EncoderReading(i / rate_hz, (ticks[0], ticks[1], ticks[2], ticks[3]), mode, steer))
    return out


def first_fault(check: WheelCheck, rs: list[EncoderReading]) -> tuple[float, tuple[str, StopCause]] | None:
    for r in rs:
        fault = check.update(r)
        if fault is not None:
            return r.stamp_s, fault
    return None


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(list(SteeringMode)), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_a_rigid_robot_never_faults(mode: SteeringMode, steer: float, speed_mps: float) -> None:
    assert first_fault(WheelCheck(), readings(mode, steer, speed_mps, 5.0)) is None


@pytest.mark.parametrize(("scale", "cause", "words"), [
    (0.0, StopCause.ENCODER_FAULT, "stuck"),
    (-1.0, StopCause.ENCODER_FAULT, "backwards"),
    (0.4, StopCause.DRIVE_FAULT, "failing"),
    (1.6, StopCause.DRIVE_FAULT, "slipping"),
])
def test_one_odd_wheel_is_named_with_its_cause(scale: float, cause: StopCause, words: str) -> None:
    check = WheelCheck()
    found = first_fault(check, readings(SteeringMode.TWO_WD, 0.4, 0.5, 5.0, scale=(1.0, 1.0, 1.0, scale)))
    assert found is not None
    t, (reason, got) = found
    assert got is cause
    assert words in reason
    assert "FL" in reason
    assert t <= 1.0  # two windows of 0.2 m at 0.5 m/s
    assert check.update(EncoderReading(9.0, (0, 0, 0, 0))) == (reason, got)  # latched


def test_uneven_slip_under_the_tolerance_is_no_fault() -> None:
    rs = readings(SteeringMode.FOUR_WD, -0.5, 0.4, 5.0, scale=(1.0, 0.9, 1.15, 0.85))
    assert first_fault(WheelCheck(), rs) is None


def test_standing_still_is_no_fault_and_a_mode_change_starts_a_new_window() -> None:
    check = WheelCheck()
    assert first_fault(check, readings(SteeringMode.TWO_WD, 0.0, 0.0, 3.0)) is None
    stuck = readings(SteeringMode.SIDE, 1.0, 0.5, 0.2, scale=(1.0, 1.0, 1.0, 0.0))
    assert first_fault(check, stuck) is None  # 0.1 m: not one window yet


@pytest.mark.parametrize(("field", "value"), [("window_m", 0.0), ("tolerance", math.nan), ("windows", 0),
                                         ("windows", True)])
def test_bad_config(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        WheelCheckConfig(**{field: value})  # type: ignore[arg-type]
