"""Gamepad mapping and the safety handshake of Appendix B.5 (``callback``), as pure code.

The thesis pad is an Xbox One controller as Linux's Bluetooth HID driver
exposes it through ``joy_node`` (``sensor_msgs/Joy``): axes 0/1 left stick,
2/3 right stick, 4 right trigger, 5 left trigger, 6/7 D-pad; buttons 0 A,
1 B, 4 Y, 7 RB, 14 right-stick press (B.5 lines 14-16, 81-89).  Sticks are
+1 to the left/up; triggers rest at +1 and read -1 fully pressed.

What each control does (chapter 3.3.2 "Control joy", B.5):

- handshake: both triggers fully pressed (B.5 line 69), then A (line 75);
- left trigger forward, right trigger backward (one at a time; both or none
  ramps down), target ``(1 - LT)/2 - (1 - RT)/2`` in [-1, 1];
- right stick x steers the front wheels (2wd), bang-bang at the steering
  angle: W = -sign(rao) with rao = -axes[2] (line 487);
- left stick x: 4wd, W = -sign(lao) (line 611);
- D-pad: side mode (x: sideways, line 681; y: wheels straight, line 679);
- right-stick press held: circ (line 489); releasing everything leaves circ
  for 2wd (line 683);
- RB toggles auto mode (line 130), B recording (line 90), Y the light (119).

The index table is :class:`JoyMapping`; other pads only need another table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from vinerow.errors import ConfigError, InputError


@dataclass(frozen=True)
class JoyState:
    """One gamepad reading, like ``sensor_msgs/Joy``: axes in [-1, 1], buttons 0/1."""

    stamp_s: float
    axes: tuple[float, ...]
    buttons: tuple[int, ...]


@runtime_checkable
class Gamepad(Protocol):
    """A source of :class:`JoyState` readings (a Linux evdev pad, a ROS ``/joy`` subscriber, a test script)."""

    def read(self, now_s: float) -> JoyState | None:
        """The current state of the pad, or None when nothing is known yet. Never blocks."""
        ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class JoyMapping:
    """Axis and button indices of each control; the defaults are the thesis's (B.5 lines 14-16, 68-130)."""

    forward_trigger_axis: int = 5  # B.5 l2 = axes[5]: left trigger, forward (ch. 3.3.2)
    backward_trigger_axis: int = 4  # B.5 r2 = axes[4]: right trigger, backward
    steer_2wd_axis: int = 2  # B.5 rao = -axes[2]: right stick x
    steer_4wd_axis: int = 0  # B.5 lao = -axes[0]: left stick x
    dpad_x_axis: int = 6  # B.5 fo = -axes[6]
    dpad_y_axis: int = 7  # B.5 fv = axes[7]
    circ_button: int = 14  # B.5 r3 = buttons[14]: right-stick press
    handshake_button: int = 0  # B.5 line 75: A
    auto_button: int = 7  # B.5 line 130: RB toggles motcontflg
    record_button: int = 1  # B.5 line 90: B
    light_button: int = 4  # B.5 line 119: Y
    estop_button: int | None = None  # vinerow addition; the thesis has no e-stop button (X = 3 is free)
    trigger_rest: float = 1.0  # B.5 lines 36-37: l2 = r2 = 1 at rest
    trigger_tolerance: float = 0.05  # vinerow: "fully pressed" is within this of -1, "released" of +1
    stick_deadzone: float = 0.1  # vinerow: the listing tests `!= 0` and relies on joy_node's deadzone

    def __post_init__(self) -> None:
        for name in (
            "forward_trigger_axis", "backward_trigger_axis", "steer_2wd_axis", "steer_4wd_axis",
            "dpad_x_axis", "dpad_y_axis", "circ_button", "handshake_button", "auto_button",
            "record_button", "light_button",
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 0:
                raise ConfigError(f"JoyMapping.{name} must be an index >= 0, got {value!r}")
        if self.estop_button is not None and (not isinstance(self.estop_button, int) or self.estop_button < 0):
            raise ConfigError(f"JoyMapping.estop_button must be None or an index >= 0, got {self.estop_button!r}")
        if not 0 <= self.trigger_tolerance < 1:
            raise ConfigError(f"JoyMapping.trigger_tolerance must be in [0, 1), got {self.trigger_tolerance!r}")
        if not 0 <= self.stick_deadzone < 1:
            raise ConfigError(f"JoyMapping.stick_deadzone must be in [0, 1), got {self.stick_deadzone!r}")
        if abs(self.trigger_rest) != 1.0:
            raise ConfigError(f"JoyMapping.trigger_rest must be +1 or -1, got {self.trigger_rest!r}")

    @property
    def axes_needed(self) -> int:
        return 1 + max(self.forward_trigger_axis, self.backward_trigger_axis, self.steer_2wd_axis,
                       self.steer_4wd_axis, self.dpad_x_axis, self.dpad_y_axis)

    @property
    def buttons_needed(self) -> int:
        idx = [self.circ_button, self.handshake_button, self.auto_button, self.record_button, self.light_button]
        if self.estop_button is not None:
            idx.append(self.estop_button)
        return 1 + max(idx)


@dataclass(frozen=True)
class TeleopInput:
    """A :class:`JoyState` decoded into the thesis variables (vinerow signs: +1 forward, +1 left)."""

    stamp_s: float
    speed_target: float | None  # [-1, 1] from the triggers; None: none or both pressed (ramp down)
    triggers_fully_pressed: bool  # handshake first step
    steer_2wd: int  # W from the right stick: +1 left, -1 right, 0
    steer_4wd: int  # W from the left stick
    dpad_x: int  # fo != 0: side mode, sideways
    dpad_y: int  # fv != 0: side mode, wheels straight
    circ: bool  # r3 held
    buttons: tuple[int, ...] = field(default=())


def decode(joy: JoyState, mapping: JoyMapping = JoyMapping()) -> TeleopInput:
    """Thesis variables from one reading; raises ``InputError`` for a short or non-finite message."""
    if not math.isfinite(joy.stamp_s):
        raise InputError(f"joy stamp must be finite, got {joy.stamp_s!r}")
    if len(joy.axes) < mapping.axes_needed or len(joy.buttons) < mapping.buttons_needed:
        raise InputError(
            f"joy message has {len(joy.axes)} axes and {len(joy.buttons)} buttons; the mapping needs "
            f"{mapping.axes_needed} and {mapping.buttons_needed}"
        )
    axes = [float(a) for a in joy.axes]
    if not all(math.isfinite(a) for a in axes):
        raise InputError("joy axes must be finite")
    axes = [min(1.0, max(-1.0, a)) for a in axes]
    buttons = tuple(1 if b else 0 for b in joy.buttons)
    rest = mapping.trigger_rest
    tol = mapping.trigger_tolerance
    fwd_raw, back_raw = axes[mapping.forward_trigger_axis], axes[mapping.backward_trigger_axis]
    fwd = min(1.0, max(0.0, (rest - fwd_raw) * rest / 2.0))  # 0 at rest, 1 fully pressed
    back = min(1.0, max(0.0, (rest - back_raw) * rest / 2.0))
    fwd_on, back_on = fwd > tol / 2.0, back > tol / 2.0
    # B.5 line 416: exactly one trigger away from rest drives; none or both ramps down
    target = (fwd - back) if fwd_on != back_on else None
    fully = fwd >= 1.0 - tol / 2.0 and back >= 1.0 - tol / 2.0

    def stick(index: int) -> int:
        value = -axes[index]  # B.5: rao = -axes[2], lao = -axes[0], fo = -axes[6] (positive to the right)
        if abs(value) <= mapping.stick_deadzone:
            return 0
        return -1 if value > 0 else 1  # W = -sign(stick): pushing right steers right (W = -1)

    return TeleopInput(
        stamp_s=joy.stamp_s,
        speed_target=target,
        triggers_fully_pressed=fully,
        steer_2wd=stick(mapping.steer_2wd_axis),
        steer_4wd=stick(mapping.steer_4wd_axis),
        dpad_x=stick(mapping.dpad_x_axis),
        dpad_y=stick(mapping.dpad_y_axis),  # only != 0 matters (B.5 fv = axes[7])
        circ=bool(buttons[mapping.circ_button]),
        buttons=buttons,
    )


class Handshake:
    """B.5 lines 67-79: both triggers fully pressed, then A; until then nothing is obeyed.

    Like the listing, the first step is remembered once seen (the triggers
    may be released before A).  :meth:`reset` (e-stop) starts over.
    """

    IDLE = "press both triggers fully"
    TRIGGERS = "press A to start transmission"
    ARMED = "ready to transmit"

    def __init__(self, mapping: JoyMapping = JoyMapping()) -> None:
        self.mapping = mapping
        self._stage = 0
        self._a_was_down = True  # an A held while arming must be released and pressed again

    @property
    def armed(self) -> bool:
        return self._stage == 2

    @property
    def prompt(self) -> str:
        return (self.IDLE, self.TRIGGERS, self.ARMED)[self._stage]

    def arm(self) -> None:
        self._stage = 2

    def reset(self) -> None:
        self._stage = 0
        self._a_was_down = True

    def feed(self, decoded: TeleopInput) -> bool:
        """Feed one decoded message; returns True when this message completed the handshake."""
        a_down = bool(decoded.buttons[self.mapping.handshake_button])
        a_pressed = a_down and not self._a_was_down
        self._a_was_down = a_down
        if self._stage == 0:
            if decoded.triggers_fully_pressed:
                self._stage = 1
            return False
        if self._stage == 1 and a_pressed:
            self._stage = 2
            return True
        return False
