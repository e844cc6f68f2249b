"""Steering-mode state machine with the thesis ``robo_io`` outputs (Appendix B.5).

The robot's I/O board changes the steering hardware on *toggle pulses* of
three outputs (the listing sets the output True for both "ON" and "OFF"):

- ``out_3`` 4WD on/off: the base for side and circ too (2wd -> circ is
  "4WD ON" then "CIRC ON", B.5 lines 184-191; circ -> 2wd is "CIRC OFF" then
  "4WD OFF", lines 438-445);
- ``out_1`` side steering on/off;
- ``out_2`` circle steering on/off.

:class:`IoStatus` reports both the *levels* (which outputs are engaged in the
current mode: 2wd none, 4wd out_3, side out_3+out_1, circ out_3+out_2) and
the pulses sent this tick, in the listing's order: switch side/circ off,
then change 4WD, then switch side/circ on.  The listing waits 1 s after each
pulse and ``securetime`` = 5 s for the wheels (B.5 line 28); a transition
here lasts ``len(pulses) * pulse_gap_s + securetime_s`` or ends earlier when
the wheels report (feedback) that they reached the new mode after the last
pulse.  Nothing may move meanwhile: the arbiter holds the speed at zero.
"""

from __future__ import annotations

from dataclasses import dataclass

from vinerow.checks import check_finite, check_positive
from vinerow.errors import VehicleError
from vinerow.records import SteeringMode


@dataclass(frozen=True)
class IoStatus:
    """The ``robo_io`` outputs: levels of the mode outputs plus the light/record flags.

    ``out_0`` of the listing is the light (it also blinks it on record
    start/stop); vinerow reports ``light`` and ``record`` as levels and the
    mode-output pulses sent this tick in ``pulses`` (e.g. ``("out_3", "out_2")``).
    """

    out_1: bool = False  # side steering engaged
    out_2: bool = False  # circle steering engaged
    out_3: bool = False  # 4WD engaged (also under side and circ)
    light: bool = False  # out_0
    record: bool = False
    pulses: tuple[str, ...] = ()


def mode_levels(mode: SteeringMode) -> tuple[bool, bool, bool]:
    """(out_1, out_2, out_3) engaged in ``mode``."""
    return (mode is SteeringMode.SIDE, mode is SteeringMode.CIRC, mode is not SteeringMode.TWO_WD)


def transition_pulses(source: SteeringMode, target: SteeringMode) -> tuple[str, ...]:
    """The toggle pulses that take the I/O board from ``source`` to ``target``, in the listing's order."""
    a, b = mode_levels(source), mode_levels(target)
    off = [name for name, was, now in (("out_1", a[0], b[0]), ("out_2", a[1], b[1])) if was and not now]
    base = ["out_3"] if a[2] != b[2] else []
    on = [name for name, was, now in (("out_1", a[0], b[0]), ("out_2", a[1], b[1])) if now and not was]
    return tuple(off + base + on)


@dataclass(frozen=True)
class ModeConfig:
    securetime_s: float = 5.0  # B.5 line 28: securetime
    pulse_gap_s: float = 1.0  # B.5: sleep(1) after each robo_io pulse

    def __post_init__(self) -> None:
        check_positive(self.securetime_s, "ModeConfig.securetime_s", allow_zero=True)
        check_positive(self.pulse_gap_s, "ModeConfig.pulse_gap_s", allow_zero=True)


class ModeMachine:
    """Current steering mode and the transition in progress; time comes in as ``now_s``.

    Usage per tick: if the caller wants another mode and the robot stands
    still, call :meth:`request`; then always call :meth:`update`, which
    returns the pulses to send this tick and finishes the transition.
    """

    def __init__(self, config: ModeConfig = ModeConfig(), mode: SteeringMode = SteeringMode.TWO_WD) -> None:
        self.config = config
        self._mode = mode
        self._target: SteeringMode | None = None
        self._pending: list[str] = []
        self._next_pulse_s = 0.0
        self._last_pulse_s = 0.0
        self._deadline_s = 0.0

    @property
    def mode(self) -> SteeringMode:
        """The mode the robot is in (the old one until a transition completes)."""
        return self._mode

    @property
    def target(self) -> SteeringMode | None:
        """The mode being entered, or None when no transition is in progress."""
        return self._target

    @property
    def transitioning(self) -> bool:
        return self._target is not None

    @property
    def commanded(self) -> SteeringMode:
        """The mode the wheels are told to be in: the target while transitioning."""
        return self._target if self._target is not None else self._mode

    def levels(self) -> tuple[bool, bool, bool]:
        """Output levels as far as the pulses sent so far have taken them."""
        levels = dict(zip(("out_1", "out_2", "out_3"), mode_levels(self._mode), strict=True))
        if self._target is not None:
            sent = transition_pulses(self._mode, self._target)[: self._sent_count()]
            for name in sent:
                levels[name] = not levels[name]
        return (levels["out_1"], levels["out_2"], levels["out_3"])

    def _sent_count(self) -> int:
        if self._target is None:
            return 0
        return len(transition_pulses(self._mode, self._target)) - len(self._pending)

    def request(self, target: SteeringMode, now_s: float) -> bool:
        """Start a transition to ``target`` (caller guarantees zero speed). False if one is running."""
        if self._target is not None:
            return False
        if target is self._mode:
            return True
        self._target = target
        self._pending = list(transition_pulses(self._mode, target))
        self._next_pulse_s = now_s
        self._last_pulse_s = now_s
        self._deadline_s = now_s + len(self._pending) * self.config.pulse_gap_s + self.config.securetime_s
        return True

    def update(self, now_s: float, wheels_mode: SteeringMode | None = None) -> tuple[str, ...]:
        """Advance to ``now_s``; returns the pulses to send now. ``wheels_mode``: wheel feedback, if any."""
        check_finite(now_s, "now_s", error=VehicleError)
        if self._target is None:
            return ()
        sent: list[str] = []
        while self._pending and now_s >= self._next_pulse_s - 1e-9:
            sent.append(self._pending.pop(0))
            self._last_pulse_s = self._next_pulse_s
            self._next_pulse_s += self.config.pulse_gap_s
        if not self._pending:
            done = now_s >= self._deadline_s - 1e-9
            # feedback may end the wait early, but only after the last pulse has been sent (not in the same tick)
            if wheels_mode is self._target and not sent:
                done = True
            if done:
                self._mode = self._target
                self._target = None
        return tuple(sent)
