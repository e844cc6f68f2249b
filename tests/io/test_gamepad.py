"""The evdev gamepad driver on synthetic events (no hardware)."""

from __future__ import annotations

import errno
import sys
from collections import namedtuple
from collections.abc import Iterator

import pytest

from vinerow.errors import DeviceError
from vinerow.io.gamepad import (
    ABS_BRAKE,
    ABS_GAS,
    ABS_HAT0X,
    ABS_X,
    ABS_Z,
    BTN_SOUTH,
    BTN_THUMBR,
    EV_ABS,
    EV_KEY,
    EV_SYN,
    XPAD_USB_LAYOUT,
    EvdevGamepad,
    EvdevLayout,
    open_gamepad,
)
from vinerow.vehicle.arbiter import Arbiter
from vinerow.vehicle.teleop import Gamepad, decode

AbsInfo = namedtuple("AbsInfo", "value min max fuzz flat resolution")
Event = namedtuple("Event", "type code value")

STICK = AbsInfo(0, -32768, 32767, 16, 128, 0)
TRIGGER = AbsInfo(0, 0, 1023, 0, 0, 0)
HAT = AbsInfo(0, -1, 1, 0, 0, 0)


class FakeDevice:
    """Enough of evdev.InputDevice: absinfo, a non-blocking read of queued events, close."""

    path = "/dev/input/fake0"

    def __init__(self, info: dict[int, AbsInfo] | None = None) -> None:
        self.info = info or {}
        self.queue: list[Event] = []
        self.closed = False
        self.fail: OSError | None = None

    def absinfo(self, code: int) -> AbsInfo:
        if code in self.info:
            return self.info[code]
        if code in (ABS_GAS, ABS_BRAKE):
            return TRIGGER
        if code in (16, 17):
            return HAT
        return STICK

    def read(self) -> Iterator[Event]:
        if self.fail is not None:
            raise self.fail
        if not self.queue:
            raise BlockingIOError(errno.EAGAIN, "no events")
        events, self.queue = self.queue, []
        return iter(events)

    def close(self) -> None:
        self.closed = True


def test_rest_state_is_the_joy_node_convention() -> None:
    pad = EvdevGamepad(FakeDevice())
    joy = pad.read(1.5)
    assert joy is not None
    assert joy.stamp_s == 1.5
    assert len(joy.axes) == 8
    assert len(joy.buttons) == 15
    assert joy.axes[4] == 1.0  # triggers rest at +1
    assert joy.axes[5] == 1.0
    assert joy.axes[0] == pytest.approx(0.0, abs=1e-4)
    assert isinstance(pad, Gamepad)


def test_events_map_to_the_thesis_indices() -> None:
    dev = FakeDevice()
    pad = EvdevGamepad(dev)
    dev.queue = [
        Event(EV_ABS, ABS_BRAKE, 1023),  # left trigger fully: axes[5] = -1 (forward)
        Event(EV_ABS, ABS_X, -32768),  # left stick full left: +1
        Event(EV_ABS, ABS_Z, 32767),  # right stick full right: -1
        Event(EV_ABS, ABS_HAT0X, -1),  # D-pad left: +1
        Event(EV_KEY, BTN_SOUTH, 1),  # A
        Event(EV_KEY, BTN_THUMBR, 2),  # right-stick press (autorepeat value 2)
        Event(EV_KEY, BTN_SOUTH + 7, 1),  # BTN_TR: RB
        Event(EV_SYN, 0, 0),
    ]
    joy = pad.read(0.0)
    assert joy is not None
    assert joy.axes[5] == -1.0
    assert joy.axes[0] == 1.0
    assert joy.axes[2] == pytest.approx(-1.0, abs=1e-4)
    assert joy.axes[6] == 1.0
    assert joy.buttons[0] == 1
    assert joy.buttons[14] == 1
    assert joy.buttons[7] == 1
    d = decode(joy)
    assert d.speed_target == pytest.approx(1.0)
    assert d.steer_2wd == -1
    assert d.circ
    dev.queue = [Event(EV_KEY, BTN_SOUTH, 0), Event(EV_ABS, ABS_BRAKE, 0)]
    joy = pad.read(0.1)
    assert joy is not None
    assert joy.buttons[0] == 0
    assert joy.axes[5] == 1.0


def test_flat_zone_centres_sticks_only() -> None:
    dev = FakeDevice()
    pad = EvdevGamepad(dev)
    dev.queue = [Event(EV_ABS, ABS_X, 100), Event(EV_ABS, ABS_BRAKE, 5)]
    joy = pad.read(0.0)
    assert joy is not None
    assert joy.axes[0] == 0.0  # inside the flat of 128
    assert joy.axes[5] < 1.0  # a trigger has no flat zone at rest


def test_handshake_through_the_driver() -> None:
    dev = FakeDevice()
    pad = EvdevGamepad(dev)
    arb = Arbiter()
    t = 0.0

    def tick(*events: Event) -> float:
        nonlocal t
        dev.queue = list(events)
        out = arb.step(t, joy=pad.read(t))
        t += 0.1
        return out.drive.speed_mps

    tick()
    tick(Event(EV_ABS, ABS_BRAKE, 1023), Event(EV_ABS, ABS_GAS, 1023))
    tick(Event(EV_ABS, ABS_BRAKE, 0), Event(EV_ABS, ABS_GAS, 0))
    tick(Event(EV_KEY, BTN_SOUTH, 1))
    assert arb.armed
    tick(Event(EV_KEY, BTN_SOUTH, 0), Event(EV_ABS, ABS_BRAKE, 1023))
    assert tick() == pytest.approx(0.1)


def test_lost_device_and_bad_axes() -> None:
    dev = FakeDevice()
    pad = EvdevGamepad(dev)
    dev.fail = OSError(errno.ENODEV, "No such device")
    with pytest.raises(DeviceError, match="lost"):
        pad.read(0.0)
    pad.close()
    assert dev.closed
    with pytest.raises(DeviceError, match="empty range"):
        EvdevGamepad(FakeDevice({ABS_X: AbsInfo(0, 5, 5, 0, 0, 0)}))

    class NoAxes(FakeDevice):
        def absinfo(self, code: int) -> AbsInfo:
            raise OSError(errno.EINVAL, "no such axis")

    with pytest.raises(DeviceError, match="no axis"):
        EvdevGamepad(NoAxes())
    with pytest.raises(DeviceError):
        pad.state(float("nan"))
    with pytest.raises(DeviceError):
        EvdevLayout(axes=(0, 0))


def test_usb_layout_reads_the_xpad_codes() -> None:
    dev = FakeDevice({ABS_Z: TRIGGER, 5: TRIGGER})
    pad = EvdevGamepad(dev, XPAD_USB_LAYOUT)
    dev.queue = [Event(EV_ABS, ABS_Z, 1023)]  # xpad: ABS_Z is the left trigger
    joy = pad.read(0.0)
    assert joy is not None
    assert joy.axes[5] == -1.0
    assert joy.axes[4] == 1.0


def test_open_without_device_or_without_evdev(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(DeviceError, match="cannot open"):
        open_gamepad("/dev/input/does-not-exist")
    monkeypatch.setitem(sys.modules, "evdev", None)
    with pytest.raises(DeviceError, match="evdev"):
        open_gamepad(None)
