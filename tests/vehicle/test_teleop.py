"""Gamepad mapping (thesis index table) and the handshake."""

from __future__ import annotations

import math

import pytest

from support import joy
from vinerow.errors import ConfigError, InputError
from vinerow.vehicle.teleop import Gamepad, Handshake, JoyMapping, JoyState, decode


def test_default_table_is_the_thesis() -> None:
    m = JoyMapping()
    assert (m.forward_trigger_axis, m.backward_trigger_axis) == (5, 4)
    assert (m.steer_2wd_axis, m.steer_4wd_axis, m.dpad_x_axis, m.dpad_y_axis) == (2, 0, 6, 7)
    assert (m.circ_button, m.handshake_button, m.auto_button, m.record_button, m.light_button) == (14, 0, 7, 1, 4)
    assert m.axes_needed == 8
    assert m.buttons_needed == 15


def test_triggers() -> None:
    assert decode(joy()).speed_target is None
    assert decode(joy(axes={5: -1.0})).speed_target == pytest.approx(1.0)  # left trigger forward
    assert decode(joy(axes={4: -1.0})).speed_target == pytest.approx(-1.0)  # right trigger backward
    assert decode(joy(axes={5: 0.0})).speed_target == pytest.approx(0.5)
    both = decode(joy(axes={4: -1.0, 5: -1.0}))
    assert both.speed_target is None
    assert both.triggers_fully_pressed
    assert not decode(joy(axes={4: -0.5, 5: -1.0})).triggers_fully_pressed


def test_sticks_and_buttons() -> None:
    d = decode(joy(axes={2: -1.0}))  # right stick pushed right (ROS joy: left is +)
    assert d.steer_2wd == -1  # W = -1: right turn
    assert decode(joy(axes={2: 0.8})).steer_2wd == 1
    assert decode(joy(axes={2: 0.05})).steer_2wd == 0  # dead zone
    assert decode(joy(axes={0: 1.0})).steer_4wd == 1
    assert decode(joy(axes={6: 1.0})).dpad_x != 0
    assert decode(joy(axes={7: -1.0})).dpad_y != 0
    assert decode(joy(buttons=(14,))).circ


def test_trigger_rest_minus_one_pads() -> None:
    m = JoyMapping(trigger_rest=-1.0)
    a = [0.0] * 8
    a[4], a[5] = -1.0, 1.0
    assert decode(JoyState(0.0, tuple(a), (0,) * 15), m).speed_target == pytest.approx(1.0)


def test_bad_messages() -> None:
    with pytest.raises(InputError, match="axes"):
        decode(JoyState(0.0, (0.0,) * 5, (0,) * 15))
    with pytest.raises(InputError):
        decode(JoyState(0.0, (0.0,) * 8, (0,) * 3))
    with pytest.raises(InputError):
        decode(JoyState(0.0, (math.nan,) * 8, (0,) * 15))
    with pytest.raises(InputError):
        decode(JoyState(math.inf, (0.0,) * 8, (0,) * 15))


def test_bad_mapping() -> None:
    with pytest.raises(ConfigError):
        JoyMapping(circ_button=-1)
    with pytest.raises(ConfigError):
        JoyMapping(stick_deadzone=1.5)
    with pytest.raises(ConfigError):
        JoyMapping(trigger_rest=0.5)
    with pytest.raises(ConfigError):
        JoyMapping(estop_button=-2)


def test_handshake_triggers_then_a() -> None:
    hs = Handshake()
    assert not hs.feed(decode(joy(buttons=(0,))))  # A alone does nothing
    hs.feed(decode(joy()))
    assert hs.prompt == Handshake.IDLE
    hs.feed(decode(joy(axes={4: -1.0, 5: -1.0})))
    assert hs.prompt == Handshake.TRIGGERS
    assert not hs.armed
    hs.feed(decode(joy()))  # triggers released: the listing remembers ready = 1
    assert hs.feed(decode(joy(buttons=(0,))))
    assert hs.armed
    hs.reset()
    assert not hs.armed


def test_handshake_needs_a_fresh_a_press() -> None:
    hs = Handshake()
    hs.feed(decode(joy(axes={4: -1.0, 5: -1.0}, buttons=(0,))))  # A already held with the triggers
    assert not hs.feed(decode(joy(axes={4: -1.0, 5: -1.0}, buttons=(0,))))
    assert not hs.armed
    hs.feed(decode(joy()))
    assert hs.feed(decode(joy(buttons=(0,))))


def test_gamepad_protocol_is_runtime_checkable() -> None:
    class Fake:
        def read(self, now_s: float) -> JoyState | None:
            return None

        def close(self) -> None:
            pass

    assert isinstance(Fake(), Gamepad)
