"""Safety stops shared by both row controllers (control.safety), tested once for each controller."""

from __future__ import annotations

import math

import pytest

from support import wall
from vinerow.control.interface import ControlInputs
from vinerow.control.thesis import ThesisController
from vinerow.control.tracking import TrackingController
from vinerow.records import Decision

CONTROLLERS = [ThesisController, TrackingController]


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize(("ahead", "stops"), [(0.5, True), (math.nan, True), (3.0, False), (math.inf, False)])
def test_obstacle_ahead_from_a_forward_sensor(controller: type, ahead: float, stops: bool) -> None:
    ctl = controller()
    ctl.step(ControlInputs(None, wall(0.6, 0.0), 0.0))
    out = ctl.step(ControlInputs(None, wall(0.6, 0.0), 0.1, obstacle_ahead_m=ahead))
    assert (out.decision is Decision.STOP) is stops
    if stops:
        assert out.command.is_zero
        assert "front" in out.reason or "forward" in out.reason


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_a_single_too_close_frame_does_not_stop(controller: type) -> None:
    ctl = controller()
    ctl.step(ControlInputs(None, wall(0.6, 0.0), 0.0))
    out = ctl.step(ControlInputs(None, wall(0.2, 0.0), 1 / 30))
    assert out.decision is not Decision.STOP
    assert "1 of 3" in out.reason
    out = ctl.step(ControlInputs(None, wall(0.6, 0.0), 2 / 30))
    assert out.decision is not Decision.STOP
