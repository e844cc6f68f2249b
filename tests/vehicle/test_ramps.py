"""SecureVelShutdown and the accel ramp of B.5 as pure functions, with the direction bug fixed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.errors import ConfigError, VehicleError
from vinerow.vehicle.ramps import RampConfig, ramp_toward, secure_vel_shutdown, shutdown_step

CFG = RampConfig()


def _thesis_accel(v: float, target: float) -> float:
    """B.5 lines 417-420, transcribed: note sign(target), not sign(target - V)."""
    if abs(v - target) <= 0.07:
        return target
    return v + float(np.sign(target)) * 0.05


def test_thesis_values() -> None:
    assert (CFG.accel_per_tick, CFG.decel_per_tick, CFG.secure_bound) == (0.05, 0.05, 0.07)
    assert CFG.max_step == 0.07


def test_accelerates_at_the_thesis_rate_and_snaps() -> None:
    v, seen = 0.0, []
    for _ in range(30):
        v = ramp_toward(v, 1.0)
        seen.append(v)
    assert seen[:3] == pytest.approx([0.05, 0.10, 0.15])
    assert seen[-1] == 1.0
    assert 19 <= seen.index(1.0) <= 20


def test_lower_target_of_same_sign_is_reached_unlike_the_listing() -> None:
    v = w = 0.8
    for _ in range(40):
        v = ramp_toward(v, 0.3)
        w = _thesis_accel(w, 0.3)
    assert v == 0.3
    assert w > 2.0  # the listing's ramp runs away (bug fixed in vinerow)


def test_secure_vel_shutdown_profile() -> None:
    prof = secure_vel_shutdown(1.0)
    assert prof[-1] == 0.0
    assert prof[0] == pytest.approx(0.95)
    assert len(prof) <= CFG.ticks_to_stop(1.0)
    assert secure_vel_shutdown(-0.06) == [0.0]
    assert secure_vel_shutdown(0.0) == []
    assert shutdown_step(-0.5) == pytest.approx(-0.45)


@settings(max_examples=100, derandomize=True, deadline=None)
@given(v=st.floats(-1.0, 1.0), target=st.floats(-1.0, 1.0))
def test_one_tick_never_jumps_and_always_converges(v: float, target: float) -> None:
    n = 0
    while v != target:
        nxt = ramp_toward(v, target)
        assert abs(nxt - v) <= CFG.max_step + 1e-9
        v = nxt
        n += 1
        assert n <= 45
    s, k = 0.9 * v, 0
    while s != 0.0:
        nxt = shutdown_step(s)
        assert abs(nxt - s) <= CFG.max_step + 1e-9
        s, k = nxt, k + 1
    assert k <= CFG.ticks_to_stop(0.9 * v)


def test_bad_values() -> None:
    with pytest.raises(ConfigError):
        RampConfig(accel_per_tick=0.0)
    with pytest.raises(ConfigError):
        RampConfig(secure_bound=math.nan)
    with pytest.raises(VehicleError):
        ramp_toward(math.nan, 0.0)
    with pytest.raises(VehicleError):
        shutdown_step(math.inf)
