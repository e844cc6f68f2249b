"""A Linux gamepad read through ``evdev``, giving :class:`~vinerow.vehicle.teleop.JoyState` like ROS ``joy_node``.

``evdev`` is imported only when a real device is opened (``pip install
vinerow[gamepad]``); everything else works on any object with the small
device interface used here, which is how the tests feed synthetic events.

Normalisation follows ROS 1 ``joy_node`` (which reads the joystick API,
``/dev/input/jsX``): each axis is scaled to [-1, 1] over its ``absinfo``
range and negated, so sticks read +1 to the left/up, triggers +1 at rest and
-1 fully pressed, the D-pad +1 left/up.  Axis and button *order* comes from
:class:`EvdevLayout`; the default reproduces the joystick-API order of an
Xbox One pad over Bluetooth, i.e. the thesis table (axes 4 right trigger,
5 left trigger; buttons 0 A, 1 B, 4 Y, 7 RB, 14 right-stick press).
"""

from __future__ import annotations

import contextlib
import errno
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

from vinerow.errors import DeviceError
from vinerow.vehicle.teleop import JoyState

EV_SYN, EV_KEY, EV_ABS = 0, 1, 3
# linux/input-event-codes.h
ABS_X, ABS_Y, ABS_Z, ABS_RX, ABS_RY, ABS_RZ = 0, 1, 2, 3, 4, 5
ABS_GAS, ABS_BRAKE, ABS_HAT0X, ABS_HAT0Y = 9, 10, 16, 17
BTN_SOUTH = 304  # BTN_A; BTN_B 305, BTN_C 306, BTN_X 307, BTN_Y 308, BTN_Z 309, BTN_TL 310, BTN_TR 311, ...
BTN_THUMBR = 318


@dataclass(frozen=True)
class EvdevLayout:
    """Which evdev code becomes which JoyState index (position in the tuple)."""

    # Xbox One (Bluetooth HID): left x, left y, right x, right y, RT (gas), LT (brake), D-pad x, D-pad y
    axes: tuple[int, ...] = (ABS_X, ABS_Y, ABS_Z, ABS_RZ, ABS_GAS, ABS_BRAKE, ABS_HAT0X, ABS_HAT0Y)
    # BTN_A ... BTN_THUMBR in code order, as the joystick API numbers them: 0 A, 1 B, 4 Y, 7 RB, 14 RS
    buttons: tuple[int, ...] = tuple(range(BTN_SOUTH, BTN_THUMBR + 1))
    invert: bool = True  # joy_node convention: axes = -value (left/up positive, triggers +1 at rest)

    def __post_init__(self) -> None:
        if len(set(self.axes)) != len(self.axes) or len(set(self.buttons)) != len(self.buttons):
            raise DeviceError("EvdevLayout codes must be unique")


# the xpad (USB) driver names the right stick ABS_RX/ABS_RY and the triggers ABS_Z (LT) / ABS_RZ (RT)
XPAD_USB_LAYOUT = EvdevLayout(axes=(ABS_X, ABS_Y, ABS_RX, ABS_RY, ABS_RZ, ABS_Z, ABS_HAT0X, ABS_HAT0Y))


class _Event(Protocol):
    type: int
    code: int
    value: int


class InputDeviceLike(Protocol):
    """The part of ``evdev.InputDevice`` this module uses."""

    path: str

    def read(self) -> Iterable[Any]: ...

    def absinfo(self, code: int) -> Any: ...

    def close(self) -> None: ...


@dataclass
class _Axis:
    lo: float
    hi: float
    flat: float
    value: float = 0.0


@dataclass
class _State:
    axes: dict[int, _Axis] = field(default_factory=dict)
    buttons: dict[int, int] = field(default_factory=dict)


class EvdevGamepad:
    """:class:`~vinerow.vehicle.teleop.Gamepad` over an evdev device (or any object like one)."""

    def __init__(self, device: InputDeviceLike, layout: EvdevLayout = EvdevLayout()) -> None:
        self._device = device
        self.layout = layout
        self._state = _State()
        self.events = 0
        for code in layout.axes:
            try:
                info = device.absinfo(code)
            except (OSError, KeyError, TypeError) as exc:
                raise DeviceError(f"{getattr(device, 'path', 'device')}: no axis with code {code} ({exc})") from None
            lo, hi = float(info.min), float(info.max)
            if not hi > lo:
                raise DeviceError(f"{getattr(device, 'path', 'device')}: axis {code} has an empty range [{lo}, {hi}]")
            self._state.axes[code] = _Axis(lo, hi, float(getattr(info, "flat", 0) or 0), float(info.value))
        for code in layout.buttons:
            self._state.buttons[code] = 0

    @property
    def path(self) -> str:
        return str(getattr(self._device, "path", "?"))

    def feed(self, event: _Event) -> None:
        """Apply one input event (EV_ABS or EV_KEY; anything else is ignored)."""
        if event.type == EV_ABS and event.code in self._state.axes:
            self._state.axes[event.code].value = float(event.value)
        elif event.type == EV_KEY and event.code in self._state.buttons:
            self._state.buttons[event.code] = 1 if event.value else 0  # 2 = autorepeat: still pressed
        self.events += 1

    def _normalise(self, axis: _Axis) -> float:
        mid = 0.5 * (axis.lo + axis.hi)
        half = 0.5 * (axis.hi - axis.lo)
        value = axis.value
        if axis.flat > 0 and abs(value - mid) <= axis.flat and axis.lo < 0 < axis.hi:
            value = mid  # the driver's flat zone, for centred sticks only (not triggers)
        scaled = max(-1.0, min(1.0, (value - mid) / half))
        out = -scaled if self.layout.invert else scaled
        return 0.0 if out == 0.0 else out  # no -0.0

    def state(self, now_s: float) -> JoyState:
        """The current pad state as a JoyState stamped ``now_s``."""
        if not math.isfinite(now_s):
            raise DeviceError(f"now_s must be finite, got {now_s!r}")
        axes = tuple(self._normalise(self._state.axes[c]) for c in self.layout.axes)
        buttons = tuple(self._state.buttons[c] for c in self.layout.buttons)
        return JoyState(now_s, axes, buttons)

    def read(self, now_s: float) -> JoyState | None:
        """Drain the pending events without blocking and return the current state."""
        try:
            for event in self._device.read():
                self.feed(event)
        except BlockingIOError:
            pass  # nothing pending
        except OSError as exc:
            if exc.errno == errno.EAGAIN:
                pass
            else:
                raise DeviceError(f"gamepad {self.path} lost: {exc}") from None
        return self.state(now_s)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._device.close()


def _evdev() -> Any:
    try:
        import evdev
    except ImportError:
        raise DeviceError("the gamepad needs the evdev package: pip install 'vinerow[gamepad]'") from None
    return evdev


def find_gamepads() -> list[str]:
    """Paths of the input devices that look like gamepads (a south button and absolute axes)."""
    evdev = _evdev()
    found = []
    for path in evdev.list_devices():
        try:
            dev = evdev.InputDevice(path)
        except OSError:
            continue
        try:
            caps = dev.capabilities()
            keys = caps.get(EV_KEY, [])
            if BTN_SOUTH in keys and EV_ABS in caps:
                found.append(path)
        finally:
            dev.close()
    return found


def open_gamepad(path: str | None = None, layout: EvdevLayout = EvdevLayout()) -> EvdevGamepad:
    """Open ``path`` (e.g. ``/dev/input/event5``) or the first gamepad found; raises ``DeviceError``."""
    evdev = _evdev()
    if path is None:
        pads = find_gamepads()
        if not pads:
            raise DeviceError("no gamepad found under /dev/input (is it paired, and may you read it?)")
        path = pads[0]
    try:
        device = evdev.InputDevice(path)
    except (OSError, TypeError) as exc:
        raise DeviceError(f"cannot open gamepad {path}: {exc}") from None
    try:
        return EvdevGamepad(device, layout)
    except DeviceError:
        device.close()
        raise
