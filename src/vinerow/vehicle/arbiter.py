"""The control-joy arbiter: gamepad, planner and safety in, one DriveCommand out (Appendix B.5).

One :meth:`Arbiter.step` is one tick of the listing's 10 Hz loop
(``rospy.Rate(10)``, B.5 line 172), without its sleeps: mode transitions,
the handshake and the ramps are timers and counters driven by ``now_s``.

Manual mode follows the listing's stick/button logic (:mod:`vinerow.vehicle.teleop`).
Auto mode (RB, or :meth:`Arbiter.autonomous`) obeys only the planner's
:class:`~vinerow.records.VelocityCommand`:

- ``vx`` only (goStraight) -> ``auto_drive_mode`` (2wd) straight;
- ``vy`` only (goCloser / goFurther) -> side mode, speed ``vy``;
- ``wz`` only (rightRot / leftRot) -> circ, rim speed ``wz * r_circ``;
- ``vx`` and ``wz`` (vinerow's tracking controller) -> 2wd (or 4wd) with a
  continuous steering angle from :func:`~vinerow.vehicle.kinematics.steer_for_twist`,
  clipped at the 30 deg limit (vinerow extension; the thesis steers bang-bang);
- ``vy`` with anything else -> ramp to a stop (B.5 line 413: ``else: SecureVelShutdown()``).

A mode change first ramps the speed to zero in the old mode, then sends the
``robo_io`` pulses and holds zero speed for ``securetime`` (or until the
wheel feedback reports the new mode).  Dead man: a silent gamepad (manual) or
planner (auto) for longer than its timeout ramps the robot to a stop.  An
e-stop zeroes the speed in the same tick, leaves auto mode and needs the
handshake again.

Faults (docs/reliability.md, "Faults in the field"): every stop the arbiter
decides itself carries a :class:`~vinerow.records.StopCause` in
``ArbiterOutput.cause``: the dead men (``planner_timeout``,
``gamepad_timeout``); a mode change whose wheels never report the new mode
by the end of ``securetime`` (``mode_change_timeout``: only once the wheels
have given feedback at all); time going backwards (``clock_jump``: the speed
is zeroed in the same tick); and a fault found by another part of the robot,
passed to :meth:`Arbiter.step` as ``fault`` (a wheel check, for instance).
These latch: the robot ramps to a stop and stays stopped until
:meth:`Arbiter.clear_fault`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vinerow.checks import check_finite, check_positive
from vinerow.config import RobotGeometry
from vinerow.errors import ConfigError, InputError, VehicleError
from vinerow.records import DriveCommand, SteeringMode, StopCause, VelocityCommand
from vinerow.vehicle.kinematics import circ_radius_m, steer_for_twist, steer_limit_rad
from vinerow.vehicle.modes import IoStatus, ModeConfig, ModeMachine
from vinerow.vehicle.ramps import RampConfig, ramp_toward, shutdown_step
from vinerow.vehicle.teleop import Handshake, JoyMapping, JoyState, TeleopInput, decode

_ZERO = 1e-9


@dataclass(frozen=True)
class ArbiterConfig:
    """Settings of the arbiter; thesis values from Appendix B.5 unless marked vinerow."""

    rate_hz: float = 10.0  # B.5 line 172: rospy.Rate(10); one step() per tick
    securetime_s: float = 5.0  # B.5 line 28: securetime
    pulse_gap_s: float = 1.0  # B.5: sleep(1) after each robo_io pulse
    accel_per_tick: float = 0.05  # B.5 line 26: AccelRate (normalised V per tick)
    decel_per_tick: float = 0.05  # B.5 line 25: DecelRate
    secure_bound: float = 0.07  # B.5 line 27: secure_bound
    max_pwm: float = 300.0  # B.5 line 24: Vmax = 300 #pwm
    max_speed_mps: float = 1.0  # vinerow: V = 1 (300 PWM) taken as 1 m/s; B.5 feeds m/s into V directly
    joy_timeout_s: float = 0.5  # vinerow dead man (the thesis keeps the last joy values forever)
    planner_timeout_s: float = 0.5  # vinerow dead man (the thesis keeps the last /cmd_vel forever)
    auto_drive_mode: SteeringMode = SteeringMode.TWO_WD  # mode for vx (+wz) planner commands
    joy_required_in_auto: bool = False  # vinerow: also stop in auto mode when the pad goes silent
    mapping: JoyMapping = field(default_factory=JoyMapping)

    def __post_init__(self) -> None:
        for name in ("rate_hz", "max_pwm", "max_speed_mps", "joy_timeout_s", "planner_timeout_s"):
            check_positive(getattr(self, name), f"ArbiterConfig.{name}")
        if self.auto_drive_mode not in (SteeringMode.TWO_WD, SteeringMode.FOUR_WD):
            raise ConfigError(f"ArbiterConfig.auto_drive_mode must be 2wd or 4wd, got {self.auto_drive_mode!r}")
        _ = (self.ramp, self.modes)  # validate the ramp values and transition times

    @property
    def ramp(self) -> RampConfig:
        return RampConfig(self.accel_per_tick, self.decel_per_tick, self.secure_bound)

    @property
    def modes(self) -> ModeConfig:
        return ModeConfig(self.securetime_s, self.pulse_gap_s)

    @property
    def max_step_mps(self) -> float:
        """Largest speed change in one tick (the ramp: ``max(secure_bound, rates) * max_speed``)."""
        return self.ramp.max_step * self.max_speed_mps

    def stop_time_bound_s(self) -> float:
        """After the last input, the speed is exactly zero within this time (timeout + full ramp + 1 tick)."""
        ticks = self.ramp.ticks_to_stop(1.0) + 1
        return max(self.joy_timeout_s, self.planner_timeout_s) + ticks / self.rate_hz


_DEFAULT_CONFIG = ArbiterConfig()
_DEFAULT_GEOMETRY = RobotGeometry()


@dataclass(frozen=True)
class ArbiterOutput:
    """One tick of the arbiter.

    ``cmd_vel`` is what B.5 publishes on ``/robo_explorer/cmd_vel``: ``vx_mps``
    holds the PWM (``V * Vmax``, forward / left / counter-clockwise positive),
    ``vy_mps`` is 0 and ``wz_radps`` is the listing's steering word ``W``
    (2wd/4wd: steering angle over the limit, so +-1 at full lock; side and
    circ: -1).  The field names are the record's; the units are the listing's.
    """

    stamp_s: float
    drive: DriveCommand
    state: str  # "2wd" / "4wd" / "side" / "circ": the mode the robot is in (B.5 statpub)
    auto: bool
    armed: bool
    io: IoStatus
    cmd_vel: VelocityCommand
    reason: str
    speed_norm: float = 0.0  # the listing's V in [-1, 1]
    cause: StopCause | None = None  # why the arbiter itself is stopping the robot (dead man, latched fault), or None


@dataclass(frozen=True)
class _Desire:
    mode: SteeringMode
    target: float  # normalised V along the mode's positive direction
    steer_rad: float | None  # None: keep the current steering
    reason: str
    cause: StopCause | None = None


class Arbiter:
    """The B.5 ``control_joy`` node as a pure object. Call :meth:`step` at ``config.rate_hz``."""

    def __init__(self, config: ArbiterConfig = _DEFAULT_CONFIG, geometry: RobotGeometry = _DEFAULT_GEOMETRY) -> None:
        self.config = config
        self.geometry = geometry
        self._ramp = config.ramp
        self._limit = steer_limit_rad(geometry)
        self._modes = ModeMachine(config.modes)
        self._handshake = Handshake(config.mapping)
        self._v = 0.0
        self._steer = 0.0
        self._auto = False
        self._auto_since_s = -math.inf
        self._light = False
        self._record = False
        self._joy: TeleopInput | None = None
        self._joy_s = -math.inf
        self._prev_buttons: tuple[int, ...] = ()
        self._planner: VelocityCommand | None = None
        self._planner_s = -math.inf
        self._last_now: float | None = None
        self._feedback = False  # the wheels have reported a mode at least once
        self.fault: tuple[str, StopCause] | None = None  # latched until clear_fault()
        self.malformed_joy = 0
        self.malformed_planner = 0

    @classmethod
    def autonomous(
        cls, config: ArbiterConfig = _DEFAULT_CONFIG, geometry: RobotGeometry = _DEFAULT_GEOMETRY
    ) -> Arbiter:
        """An arbiter already armed (handshake done) and in auto mode: how the simulator and a mission start."""
        arbiter = cls(config, geometry)
        arbiter._handshake.arm()
        arbiter._auto = True
        return arbiter

    @property
    def mode(self) -> SteeringMode:
        return self._modes.mode

    @property
    def armed(self) -> bool:
        return self._handshake.armed

    @property
    def auto(self) -> bool:
        return self._auto

    def clear_fault(self) -> None:
        """Forget a latched fault (an operator's decision, after the cause is fixed)."""
        self.fault = None

    # ------------------------------------------------------------------ step
    def step(
        self,
        now_s: float,
        joy: JoyState | None = None,
        planner: VelocityCommand | None = None,
        estop: bool = False,
        *,
        wheels_mode: SteeringMode | None = None,
        fault: tuple[str, StopCause] | None = None,
    ) -> ArbiterOutput:
        """One tick. ``joy``/``planner``: a new message or None; ``wheels_mode``: feedback, the mode the
        wheels report having reached (``None``: no feedback, wait ``securetime``); ``fault``: ``(reason,
        cause)`` of a fault another part of the robot found (latched: stop until :meth:`clear_fault`)."""
        self._check_time(now_s)
        if fault is not None and self.fault is None:
            self.fault = fault
        self._feedback = self._feedback or wheels_mode is not None
        notes: list[str] = []
        pressed = self._take_joy(now_s, joy, notes)
        self._take_planner(now_s, planner, notes)

        pad_estop = self._pad_estop(now_s)
        if estop or pad_estop:
            self._v = 0.0
            self._auto = False
            self._planner = None
            self._handshake.reset()
            pulses = self._modes.update(now_s, wheels_mode)
            return self._output(now_s, pulses, "e-stop: stopped; handshake needed again")

        if not self._handshake.armed:
            self._v = 0.0
            prompt = f"waiting for handshake: {self._handshake.prompt}"
            pulses = self._modes.update(now_s, wheels_mode)
            return self._output(now_s, pulses, "; ".join([*notes, prompt]), self._fault_cause())

        self._toggle(now_s, pressed, notes)
        if self.fault is not None:
            desire = self._stop(self.fault[0], self.fault[1])
        else:
            desire = self._auto_desire(now_s) if self._auto else self._manual_desire(now_s)
        notes.append(desire.reason)
        pulses = self._drive(now_s, desire, wheels_mode, notes)
        cause = self.fault[1] if self.fault is not None else desire.cause
        return self._output(now_s, pulses, "; ".join(n for n in notes if n), cause)

    def _fault_cause(self) -> StopCause | None:
        return self.fault[1] if self.fault is not None else None

    def _check_time(self, now_s: float) -> None:
        """A finite time; time going backwards is a clock jump: zero speed now, latched (a fault, not an error)."""
        check_finite(now_s, "now_s", error=VehicleError)
        if self._last_now is not None and now_s < self._last_now:
            self._v = 0.0
            if self.fault is None:
                self.fault = (f"clock jump: time went backwards to {now_s:.3f} s after {self._last_now:.3f} s: "
                              "stopped", StopCause.CLOCK_JUMP)
        self._last_now = now_s

    def _take_joy(self, now_s: float, joy: JoyState | None, notes: list[str]) -> set[int]:
        """Decode a new joy message (feeding the handshake until armed); the buttons newly pressed once armed."""
        pressed: set[int] = set()
        if joy is None:
            return pressed
        try:
            decoded = decode(joy, self.config.mapping)
        except InputError as exc:
            self.malformed_joy += 1
            notes.append(f"joy message ignored ({exc})")
            return pressed
        prev = self._prev_buttons
        pressed = {i for i, b in enumerate(decoded.buttons) if b and not (i < len(prev) and prev[i])}
        self._prev_buttons = decoded.buttons
        self._joy = decoded
        self._joy_s = now_s
        if not self._handshake.armed:
            if self._handshake.feed(decoded):
                notes.append("handshake complete")
            pressed = set()  # nothing else counts until armed
        return pressed

    def _take_planner(self, now_s: float, planner: VelocityCommand | None, notes: list[str]) -> None:
        if planner is None:
            return
        if all(math.isfinite(v) for v in (planner.vx_mps, planner.vy_mps, planner.wz_radps)):
            self._planner = planner
            self._planner_s = now_s
        else:
            self.malformed_planner += 1
            notes.append("non-finite planner command ignored")

    def _pad_estop(self, now_s: float) -> bool:
        """The gamepad's e-stop button is held in a message that is still fresh."""
        mapping = self.config.mapping
        return (
            mapping.estop_button is not None
            and self._joy is not None
            and now_s - self._joy_s <= self.config.joy_timeout_s
            and bool(self._joy.buttons[mapping.estop_button])
        )

    def _toggle(self, now_s: float, pressed: set[int], notes: list[str]) -> None:
        """Toggles on the rising edge of their button (the listing toggles on every message)."""
        mapping = self.config.mapping
        if mapping.auto_button in pressed:
            self._auto = not self._auto
            self._auto_since_s = now_s
            notes.append("auto mode on" if self._auto else "auto mode off")
        if mapping.record_button in pressed:
            self._record = not self._record
            notes.append("recording on" if self._record else "recording off")
        if mapping.light_button in pressed:
            self._light = not self._light
            notes.append("light on" if self._light else "light off")

    def _drive(
        self, now_s: float, desire: _Desire, wheels_mode: SteeringMode | None, notes: list[str]
    ) -> tuple[str, ...]:
        """Follow ``desire``: wait for a mode change, ramp down to start one, else steer and ramp the speed."""
        pulses: tuple[str, ...] = ()
        if self._modes.transitioning:
            self._v = 0.0
            target = self._modes.commanded
            pulses = self._modes.update(now_s, wheels_mode)
            if self._modes.transitioning:
                notes.append(f"changing mode to {target.value}: wheels turning")
            elif self._feedback and wheels_mode is not target and self.fault is None:
                # securetime is over and the wheels (which do report) have not reached the mode: do not drive
                self.fault = (f"mode change to {target.value} not completed: the wheels report "
                              f"{wheels_mode.value if wheels_mode else 'no mode'} after securetime: stopped",
                              StopCause.MODE_CHANGE_TIMEOUT)
                notes.append(self.fault[0])
        elif desire.mode is not self._modes.mode:
            if self._v != 0.0:
                self._v = shutdown_step(self._v, self._ramp)
                notes.append(f"ramping down to change mode to {desire.mode.value}")
            if self._v == 0.0:
                self._modes.request(desire.mode, now_s)
                self._steer = 0.0
                pulses = self._modes.update(now_s, wheels_mode)
                notes.append(f"changing mode to {desire.mode.value}")
        else:
            if desire.steer_rad is not None:
                self._steer = desire.steer_rad if desire.mode in (SteeringMode.TWO_WD, SteeringMode.FOUR_WD) else 0.0
            self._v = ramp_toward(self._v, desire.target, self._ramp)
        return pulses

    # --------------------------------------------------------------- desires
    def _stop(self, reason: str, cause: StopCause | None = None) -> _Desire:
        return _Desire(self._modes.mode, 0.0, None, reason, cause)

    def _manual_desire(self, now_s: float) -> _Desire:
        d = self._joy
        if d is None or now_s - self._joy_s > self.config.joy_timeout_s:
            return self._stop("dead man: gamepad silent, stopping", StopCause.GAMEPAD_TIMEOUT)
        mode = self._modes.mode
        target = d.speed_target if d.speed_target is not None else 0.0
        dpad = d.dpad_x != 0 or d.dpad_y != 0
        lim = self._limit
        if d.steer_2wd != 0 and not d.circ and d.steer_4wd == 0 and not dpad:  # B.5 line 427
            return _Desire(SteeringMode.TWO_WD, target, d.steer_2wd * lim, "manual 2wd steering")
        if d.circ and d.steer_4wd == 0 and not dpad:  # B.5 line 489
            return _Desire(SteeringMode.CIRC, -target, None, "manual circ (left trigger clockwise)")
        if d.steer_2wd == 0 and not d.circ and d.steer_4wd != 0 and not dpad:  # B.5 line 560
            return _Desire(SteeringMode.FOUR_WD, target, d.steer_4wd * lim, "manual 4wd steering")
        if d.steer_2wd == 0 and not d.circ and d.steer_4wd == 0 and dpad:  # B.5 line 614
            if d.dpad_x != 0:
                return _Desire(SteeringMode.SIDE, target, None, "manual side")
            # D-pad up/down: the listing's side mode with straight wheels (W = 0); vinerow drives that in 2wd
            return _Desire(SteeringMode.TWO_WD, target, 0.0, "manual straight (D-pad y)")
        if d.steer_2wd == 0 and not d.circ and d.steer_4wd == 0 and not dpad:  # B.5 line 682
            if mode is SteeringMode.CIRC:
                return _Desire(SteeringMode.TWO_WD, target, 0.0, "circ released: back to 2wd")
            if mode is SteeringMode.SIDE:
                return _Desire(mode, target, None, "manual side")
            return _Desire(mode, target, 0.0, f"manual {mode.value} straight")
        # a combination no branch of the listing matches: keep mode and steering
        keep = -target if mode is SteeringMode.CIRC else target
        return _Desire(mode, keep, None, "ambiguous stick combination: mode kept")

    def _auto_desire(self, now_s: float) -> _Desire:
        cfg = self.config
        if cfg.joy_required_in_auto and now_s - self._joy_s > cfg.joy_timeout_s:
            return self._stop("dead man: gamepad silent in auto mode, stopping", StopCause.GAMEPAD_TIMEOUT)
        cmd = self._planner
        if cmd is None or self._planner_s < self._auto_since_s or now_s - self._planner_s > cfg.planner_timeout_s:
            return self._stop("dead man: no fresh planner command, stopping", StopCause.PLANNER_TIMEOUT)
        vx = cmd.vx_mps if abs(cmd.vx_mps) > _ZERO else 0.0
        vy = cmd.vy_mps if abs(cmd.vy_mps) > _ZERO else 0.0
        wz = cmd.wz_radps if abs(cmd.wz_radps) > _ZERO else 0.0
        scale = 1.0 / cfg.max_speed_mps

        def norm(speed_mps: float) -> float:
            return min(1.0, max(-1.0, speed_mps * scale))

        if vx == 0.0 and vy == 0.0 and wz == 0.0:
            return self._stop("planner: stop")
        if vy == 0.0 and wz == 0.0:
            return _Desire(cfg.auto_drive_mode, norm(vx), 0.0, "planner: straight")
        if vx == 0.0 and wz == 0.0:
            return _Desire(SteeringMode.SIDE, norm(vy), None, "planner: sideways")
        if vx == 0.0 and vy == 0.0:
            return _Desire(SteeringMode.CIRC, norm(wz * circ_radius_m(self.geometry)), None, "planner: rotate")
        if vy == 0.0:
            steer, clipped = steer_for_twist(cfg.auto_drive_mode, vx, wz, self.geometry)
            why = "planner: tracking (steering clipped at the limit)" if clipped else "planner: tracking"
            return _Desire(cfg.auto_drive_mode, norm(vx), steer, why)
        return self._stop("planner: vy combined with vx or wz is not drivable, stopping")

    # ---------------------------------------------------------------- output
    def _output(self, now_s: float, pulses: tuple[str, ...], reason: str,
                cause: StopCause | None = None) -> ArbiterOutput:
        modes = self._modes
        mode = modes.commanded
        moving_mode = not modes.transitioning
        speed_norm = self._v if moving_mode else 0.0
        steer = self._steer if mode in (SteeringMode.TWO_WD, SteeringMode.FOUR_WD) else 0.0
        drive = DriveCommand(
            mode=mode,
            speed_mps=speed_norm * self.config.max_speed_mps,
            steer_rad=steer,
            transitioning=modes.transitioning,
        )
        w = steer / self._limit if mode in (SteeringMode.TWO_WD, SteeringMode.FOUR_WD) else -1.0
        out_1, out_2, out_3 = modes.levels()
        io = IoStatus(out_1=out_1, out_2=out_2, out_3=out_3, light=self._light, record=self._record, pulses=pulses)
        return ArbiterOutput(
            stamp_s=now_s,
            drive=drive,
            state=modes.mode.value,
            auto=self._auto,
            armed=self._handshake.armed,
            io=io,
            cmd_vel=VelocityCommand(speed_norm * self.config.max_pwm, 0.0, w),
            reason=reason,
            speed_norm=speed_norm,
            cause=cause,
        )
