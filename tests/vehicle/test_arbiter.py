"""The control-joy arbiter: handshake, manual and auto mode, transitions, dead man, e-stop, properties."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from support import joy
from vinerow.config import RobotGeometry
from vinerow.errors import ConfigError, VehicleError
from vinerow.records import SteeringMode, StopCause, VelocityCommand
from vinerow.vehicle.arbiter import Arbiter, ArbiterConfig, ArbiterOutput
from vinerow.vehicle.kinematics import circ_radius_m, unit_twist
from vinerow.vehicle.teleop import JoyMapping, JoyState

M = SteeringMode
G = RobotGeometry()
DT = 0.1


class Clock:
    def __init__(self, arbiter: Arbiter) -> None:
        self.a = arbiter
        self.t = 0.0

    def tick(self, **kw: object) -> ArbiterOutput:
        out = self.a.step(self.t, **kw)  # type: ignore[arg-type]
        self.t = round(self.t + DT, 9)
        return out

    def joy(self, axes: dict[int, float] | None = None, buttons: tuple[int, ...] = (), **kw: object) -> ArbiterOutput:
        return self.tick(joy=joy(self.t, axes, buttons), **kw)


def armed_clock(config: ArbiterConfig | None = None) -> Clock:
    c = Clock(Arbiter(config or ArbiterConfig()))
    c.joy()
    c.joy({4: -1.0, 5: -1.0})
    c.joy()
    out = c.joy(buttons=(0,))
    assert out.armed
    assert "handshake complete" in out.reason
    c.joy()
    return c


def test_nothing_before_the_handshake() -> None:
    c = Clock(Arbiter())
    for _ in range(20):
        out = c.joy({5: -1.0})  # forward trigger
        assert out.drive.speed_mps == 0.0
        assert not out.armed
        assert "handshake" in out.reason


def test_manual_forward_ramp_and_release() -> None:
    c = armed_clock()
    speeds = [c.joy({5: -1.0}).drive.speed_mps for _ in range(25)]
    assert speeds[:3] == pytest.approx([0.05, 0.10, 0.15])
    assert speeds[-1] == pytest.approx(1.0)
    out = c.joy({5: -1.0})
    assert out.cmd_vel.vx_mps == pytest.approx(300.0)  # Vmax PWM
    down = [c.joy().drive.speed_mps for _ in range(25)]
    assert down[0] == pytest.approx(0.95)
    assert down[-1] == 0.0


def test_manual_steering_is_bang_bang() -> None:
    c = armed_clock()
    out = c.joy({5: -1.0, 2: -1.0})  # stick right
    assert out.drive.steer_rad == pytest.approx(-math.radians(30))
    assert out.cmd_vel.wz_radps == pytest.approx(-1.0)  # B.5 W
    assert out.state == "2wd"
    out = c.joy({5: -1.0})
    assert out.drive.steer_rad == 0.0


def test_manual_circ_is_held_and_released_to_2wd() -> None:
    c = armed_clock()
    out = c.joy(buttons=(14,))
    assert out.drive.mode is M.CIRC
    assert out.drive.transitioning
    assert out.io.pulses == ("out_3",)
    t0 = c.t - DT
    while out.drive.transitioning:
        out = c.joy(buttons=(14,))
        assert out.drive.speed_mps == 0.0
    assert c.t - DT - t0 == pytest.approx(7.0)  # two pulses 1 s apart + securetime 5 s
    assert out.state == "circ"
    assert out.io.out_2
    assert out.io.out_3
    out = c.joy({5: -1.0}, buttons=(14,))
    assert out.drive.speed_mps < 0  # left trigger: clockwise (ch. 3.3.2)
    out = c.joy()  # released: ramp down, then back to 2wd
    while out.drive.mode is M.CIRC and not out.drive.transitioning:
        out = c.joy()
    assert out.drive.mode is M.TWO_WD
    assert out.io.pulses == ("out_2",)


def test_auto_toggle_on_rising_edge_and_stale_planner() -> None:
    c = armed_clock()
    c.tick(planner=VelocityCommand(0.2))  # before auto: ignored
    out = c.joy(buttons=(7,))
    assert out.auto
    out = c.joy(buttons=(7,))  # still held: no second toggle (the listing toggles on every message)
    assert out.auto
    assert out.drive.speed_mps == 0.0
    assert "planner" in out.reason
    out = c.joy(planner=VelocityCommand(0.2))
    assert out.drive.speed_mps == pytest.approx(0.05)
    out = c.joy({5: -1.0}, planner=VelocityCommand(0.2))  # triggers ignored in auto
    assert out.drive.speed_mps == pytest.approx(0.1)
    c.joy()
    out = c.joy(buttons=(7,), planner=VelocityCommand(0.2))
    assert not out.auto


def test_record_and_light_toggle_back_and_forth() -> None:
    c = armed_clock()
    seen = []
    for _ in range(3):
        seen.append(c.joy(buttons=(1,)).io.record)
        c.joy()
    assert seen == [True, False, True]  # the listing's ~recflg never turns off
    assert c.joy(buttons=(4,)).io.light
    c.joy()
    assert not c.joy(buttons=(4,)).io.light


def test_autonomous_pure_commands_and_modes() -> None:
    c = Clock(Arbiter.autonomous())
    for _ in range(10):
        out = c.tick(planner=VelocityCommand(0.2))
    assert out.drive.mode is M.TWO_WD
    assert out.drive.speed_mps == pytest.approx(0.2)
    out = c.tick(planner=VelocityCommand(0.0, -0.2))
    assert out.drive.mode is M.TWO_WD
    assert out.drive.speed_mps < 0.2
    while not out.drive.transitioning:
        out = c.tick(planner=VelocityCommand(0.0, -0.2))
    n = 0
    while out.drive.transitioning:
        assert out.drive.speed_mps == 0.0
        out = c.tick(planner=VelocityCommand(0.0, -0.2))
        n += 1
    assert n == pytest.approx(70, abs=1)
    for _ in range(10):
        out = c.tick(planner=VelocityCommand(0.0, -0.2))
    assert out.state == "side"
    assert out.drive.speed_mps == pytest.approx(-0.2)
    assert out.io.out_1
    assert out.io.out_3
    assert not out.io.out_2


def test_rotation_command_uses_the_rim_speed() -> None:
    c = Clock(Arbiter.autonomous())
    for _ in range(120):
        out = c.tick(planner=VelocityCommand(0.0, 0.0, -0.2))
    assert out.state == "circ"
    assert out.drive.speed_mps == pytest.approx(-0.2 * circ_radius_m(G))


def test_tracking_command_steers_continuously() -> None:
    c = Clock(Arbiter.autonomous())
    for _ in range(10):
        out = c.tick(planner=VelocityCommand(0.3, 0.0, 0.1))
    assert out.drive.mode is M.TWO_WD
    assert unit_twist(M.TWO_WD, out.drive.steer_rad, G)[2] * 0.3 == pytest.approx(0.1)
    out = c.tick(planner=VelocityCommand(0.1, 0.0, 2.0))
    assert out.drive.steer_rad == pytest.approx(math.radians(30))
    assert "clipped" in out.reason
    four = Clock(Arbiter.autonomous(ArbiterConfig(auto_drive_mode=M.FOUR_WD)))
    for _ in range(120):
        out = four.tick(planner=VelocityCommand(0.3, 0.0, -0.1))
    assert out.state == "4wd"
    assert unit_twist(M.FOUR_WD, out.drive.steer_rad, G)[2] * 0.3 == pytest.approx(-0.1)


def test_undrivable_combination_stops() -> None:
    c = Clock(Arbiter.autonomous())
    for _ in range(10):
        c.tick(planner=VelocityCommand(0.2))
    for _ in range(10):
        out = c.tick(planner=VelocityCommand(0.2, 0.1))
    assert out.drive.speed_mps == 0.0
    assert "not drivable" in out.reason


def test_wheel_feedback_ends_the_transition_early() -> None:
    c = Clock(Arbiter.autonomous())
    out = c.tick(planner=VelocityCommand(0.0, 0.2))
    assert out.drive.transitioning
    assert out.io.pulses == ("out_3",)
    out = c.tick(planner=VelocityCommand(0.0, 0.2), wheels_mode=M.SIDE)
    assert out.drive.transitioning  # the second pulse is still due at 1 s
    for _ in range(9):
        out = c.tick(planner=VelocityCommand(0.0, 0.2))
    assert out.io.pulses == ("out_1",)
    out = c.tick(planner=VelocityCommand(0.0, 0.2), wheels_mode=M.SIDE)
    assert not out.drive.transitioning
    assert out.state == "side"


def test_planner_dead_man() -> None:
    c = Clock(Arbiter.autonomous())
    for _ in range(20):
        out = c.tick(planner=VelocityCommand(0.5))
    assert out.drive.speed_mps == pytest.approx(0.5)
    for _ in range(5):
        out = c.tick()
    assert out.drive.speed_mps == pytest.approx(0.5)  # within the 0.5 s timeout
    out = c.tick()
    assert "dead man" in out.reason
    assert out.drive.speed_mps < 0.5


def test_joy_dead_man_in_manual() -> None:
    c = armed_clock()
    for _ in range(25):
        c.joy({5: -1.0})
    speeds = [c.tick().drive.speed_mps for _ in range(30)]
    assert speeds[4] == pytest.approx(1.0)
    assert speeds[-1] == 0.0


def test_estop_is_immediate_and_needs_the_handshake() -> None:
    c = armed_clock()
    for _ in range(25):
        c.joy({5: -1.0})
    out = c.joy({5: -1.0}, estop=True)
    assert out.drive.speed_mps == 0.0
    assert not out.armed
    assert "e-stop" in out.reason
    for _ in range(5):
        assert c.joy({5: -1.0}).drive.speed_mps == 0.0
    auto = Clock(Arbiter.autonomous())
    for _ in range(10):
        auto.tick(planner=VelocityCommand(0.3))
    out = auto.tick(planner=VelocityCommand(0.3), estop=True)
    assert out.drive.speed_mps == 0.0
    assert not out.auto
    assert auto.tick(planner=VelocityCommand(0.3)).drive.speed_mps == 0.0


def test_estop_button() -> None:
    c = armed_clock(ArbiterConfig(mapping=JoyMapping(estop_button=3)))
    for _ in range(10):
        c.joy({5: -1.0})
    out = c.joy({5: -1.0}, buttons=(3,))
    assert out.drive.speed_mps == 0.0
    assert not out.armed


def test_bad_inputs() -> None:
    a = Arbiter()
    a.step(1.0)
    assert a.step(0.5).cause is StopCause.CLOCK_JUMP  # time going backwards is a fault (latched), not an error
    a.clear_fault()
    with pytest.raises(VehicleError):
        a.step(math.nan)
    out = a.step(2.0, joy=JoyState(2.0, (0.0,), (0,)))
    assert a.malformed_joy == 1
    assert "ignored" in out.reason
    b = Arbiter.autonomous()
    b.step(0.0, planner=VelocityCommand(math.nan))
    assert b.malformed_planner == 1
    with pytest.raises(ConfigError):
        ArbiterConfig(rate_hz=0.0)
    with pytest.raises(ConfigError):
        ArbiterConfig(auto_drive_mode=M.SIDE)
    with pytest.raises(ConfigError):
        ArbiterConfig(decel_per_tick=-1.0)


# ------------------------------------------------------------------ properties
AXIS = st.sampled_from([-1.0, -0.5, 0.0, 0.5, 1.0])
JOY = st.tuples(st.tuples(*[AXIS] * 8), st.lists(st.sampled_from([1, 4, 7, 14, 0]), max_size=2))
PLAN = st.one_of(
    st.none(),
    st.sampled_from(
        [
            VelocityCommand(0.2), VelocityCommand(0.0, -0.2), VelocityCommand(0.0, 0.2),
            VelocityCommand(0.0, 0.0, 0.2), VelocityCommand(0.0, 0.0, -0.2), VelocityCommand(),
            VelocityCommand(0.3, 0.0, 0.1), VelocityCommand(-0.5, 0.0, -0.3), VelocityCommand(1.5),
        ]
    ),
)


def _expand(segments: list) -> list:  # type: ignore[type-arg]
    """Segments (joy, planner, repeats) -> one input per tick: held inputs, like a driver or a planner."""
    out = []
    for *inputs, n in segments:
        out += [tuple(inputs)] * n
    return out


SEGMENTS = st.lists(st.tuples(st.one_of(st.none(), JOY), PLAN, st.integers(1, 80)), min_size=1, max_size=8)
SEGMENTS3 = st.lists(
    st.tuples(st.one_of(st.none(), JOY), PLAN, st.booleans(), st.integers(1, 80)), min_size=1, max_size=8
)


def _joy_from(t: float, spec: tuple[tuple[float, ...], list[int]]) -> JoyState:
    axes, pressed = spec
    b = [0] * 15
    for k in pressed:
        b[k] = 1
    return JoyState(t, axes, tuple(b))


@settings(max_examples=60, derandomize=True, deadline=None)
@given(segments=SEGMENTS)
def test_property_no_motion_while_a_transition_is_incomplete(segments: list) -> None:  # type: ignore[type-arg]
    steps = _expand(segments)
    a = Arbiter.autonomous()
    manual = armed_clock().a
    for arb in (a, manual):
        t = 100.0
        for j, p in steps:
            out = arb.step(t, joy=None if j is None else _joy_from(t, j), planner=p)
            if out.drive.transitioning:
                assert out.drive.speed_mps == 0.0
                assert out.cmd_vel.vx_mps == 0.0
                assert out.drive.mode.value != out.state
            t += DT


@settings(max_examples=60, derandomize=True, deadline=None)
@given(
    segments=SEGMENTS,
    block=st.sampled_from(["no_a", "no_triggers"]),
)
def test_property_nothing_obeyed_before_the_handshake(segments: list, block: str) -> None:  # type: ignore[type-arg]
    steps = _expand(segments)
    a = Arbiter()
    t = 0.0
    for j, p in steps:
        msg = None
        if j is not None:
            axes, pressed = j
            if block == "no_a":
                pressed = [k for k in pressed if k != 0]
            else:
                axes = (*axes[:4], 1.0, axes[5], *axes[6:])  # right trigger never fully pressed
            msg = _joy_from(t, (axes, pressed))
        out = a.step(t, joy=msg, planner=p)
        assert not out.armed
        assert not out.auto
        assert out.drive.speed_mps == 0.0
        assert out.drive.mode is M.TWO_WD
        assert out.io.pulses == ()
        t += DT


@settings(max_examples=60, derandomize=True, deadline=None)
@given(segments=SEGMENTS3)
def test_property_speed_change_per_tick_never_exceeds_the_ramp(segments: list) -> None:  # type: ignore[type-arg]
    steps = _expand(segments)
    cfg = ArbiterConfig()
    for arb in (Arbiter.autonomous(), armed_clock().a):
        t = 100.0
        prev = arb.step(t).drive.speed_mps
        for j, p, keep in steps:
            t += DT
            out = arb.step(t, joy=None if (j is None or not keep) else _joy_from(t, j), planner=p)
            assert abs(out.drive.speed_mps - prev) <= cfg.max_step_mps + 1e-9
            assert abs(out.speed_norm) <= 1.0
            prev = out.drive.speed_mps


@settings(max_examples=60, derandomize=True, deadline=None)
@given(segments=SEGMENTS)
def test_property_losing_input_ends_at_zero_in_the_stated_time(segments: list) -> None:  # type: ignore[type-arg]
    steps = _expand(segments)
    cfg = ArbiterConfig()
    bound = cfg.stop_time_bound_s()
    assert bound == pytest.approx(0.5 + 2.1)  # timeout + 20 ramp ticks + 1
    for arb in (Arbiter.autonomous(), armed_clock().a):
        t = 100.0
        last_input = t
        for j, p in steps:
            arb.step(t, joy=None if j is None else _joy_from(t, j), planner=p)
            if j is not None or p is not None:
                last_input = t
            t += DT
        while t < last_input + bound - 1e-9:
            arb.step(t)
            t += DT
        assert arb.step(t).drive.speed_mps == 0.0  # the first tick at last input + bound
        assert arb.step(t + DT).drive.speed_mps == 0.0
