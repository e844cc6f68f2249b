"""Steering-mode machine: the robo_io pulse sequences of B.5 and the securetime wait."""

from __future__ import annotations

import math

import pytest

from vinerow.errors import ConfigError, VehicleError
from vinerow.records import SteeringMode
from vinerow.vehicle.modes import ModeConfig, ModeMachine, mode_levels, transition_pulses

M = SteeringMode

# (from, to) -> pulses, read off B.5 (line numbers of the manual branch)
LISTING = {
    (M.TWO_WD, M.CIRC): ("out_3", "out_2"),  # 493-500: 4WD ON, CIRC ON
    (M.FOUR_WD, M.CIRC): ("out_2",),  # 514-516
    (M.SIDE, M.CIRC): ("out_1", "out_2"),  # 538-545: SIDESTEER OFF, CIRC ON
    (M.CIRC, M.TWO_WD): ("out_2", "out_3"),  # 438-445: CIRC OFF, 4WD OFF
    (M.FOUR_WD, M.TWO_WD): ("out_3",),  # 459-461
    (M.SIDE, M.TWO_WD): ("out_1", "out_3"),  # 475-482
    (M.TWO_WD, M.FOUR_WD): ("out_3",),  # 570-572
    (M.CIRC, M.FOUR_WD): ("out_2",),  # 585-587
    (M.SIDE, M.FOUR_WD): ("out_1",),  # 602-604
    (M.TWO_WD, M.SIDE): ("out_3", "out_1"),  # 623-630
    (M.CIRC, M.SIDE): ("out_2", "out_1"),  # 643-650
    (M.FOUR_WD, M.SIDE): ("out_1",),  # 665-667
}


@pytest.mark.parametrize(("pair", "pulses"), list(LISTING.items()))
def test_pulses_match_the_listing(pair: tuple[SteeringMode, SteeringMode], pulses: tuple[str, ...]) -> None:
    assert transition_pulses(*pair) == pulses


def test_levels() -> None:
    assert mode_levels(M.TWO_WD) == (False, False, False)
    assert mode_levels(M.FOUR_WD) == (False, False, True)
    assert mode_levels(M.SIDE) == (True, False, True)
    assert mode_levels(M.CIRC) == (False, True, True)
    assert transition_pulses(M.SIDE, M.SIDE) == ()


def test_transition_timing_without_feedback() -> None:
    mm = ModeMachine()
    assert mm.request(M.CIRC, 10.0)
    out = {}
    t = 10.0
    while mm.transitioning:
        out[round(t, 1)] = mm.update(t)
        assert mm.commanded is M.CIRC
        t += 0.1
    assert out[10.0] == ("out_3",)
    assert out[11.0] == ("out_2",)
    assert sum(len(p) for p in out.values()) == 2
    assert mm.mode is M.CIRC
    assert t - 0.1 == pytest.approx(10.0 + 2 * 1.0 + 5.0)  # two pulses + securetime


def test_levels_follow_the_pulses() -> None:
    mm = ModeMachine()
    mm.request(M.SIDE, 0.0)
    mm.update(0.0)
    assert mm.levels() == (False, False, True)  # 4WD on first
    mm.update(1.0)
    assert mm.levels() == (True, False, True)


def test_feedback_ends_the_wait_early_but_not_before_the_last_pulse() -> None:
    mm = ModeMachine()
    mm.request(M.FOUR_WD, 0.0)
    assert mm.update(0.0, wheels_mode=M.FOUR_WD) == ("out_3",)
    assert mm.transitioning  # same tick as the pulse: not trusted
    mm.update(0.1, wheels_mode=M.TWO_WD)
    assert mm.transitioning
    mm.update(0.2, wheels_mode=M.FOUR_WD)
    assert not mm.transitioning
    assert mm.mode is M.FOUR_WD


def test_request_during_a_transition_is_refused() -> None:
    mm = ModeMachine()
    assert mm.request(M.SIDE, 0.0)
    assert not mm.request(M.CIRC, 0.5)
    assert mm.target is M.SIDE
    assert mm.request(M.TWO_WD, 0.0) is False
    fresh = ModeMachine()
    assert fresh.request(M.TWO_WD, 0.0)
    assert not fresh.transitioning


def test_bad_values() -> None:
    with pytest.raises(ConfigError):
        ModeConfig(securetime_s=-1.0)
    with pytest.raises(ConfigError):
        ModeConfig(pulse_gap_s=math.nan)
    mm = ModeMachine()
    mm.request(M.SIDE, 0.0)
    with pytest.raises(VehicleError):
        mm.update(math.nan)
