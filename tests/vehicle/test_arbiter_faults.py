"""The arbiter's own fault handling: causes of its stops, latched faults, mode-change timeout, clock jumps."""

from __future__ import annotations

from support import joy
from vinerow.records import SteeringMode, StopCause, VelocityCommand
from vinerow.vehicle.arbiter import Arbiter, ArbiterConfig, ArbiterOutput

GO = VelocityCommand(0.5)
SIDE = VelocityCommand(0.0, 0.2)


def drive(a: Arbiter, t0: float, seconds: float, cmd: VelocityCommand | None = GO,
          wheels: SteeringMode | None = None, **kw: object) -> list[ArbiterOutput]:
    return [a.step(t0 + i / 10, planner=cmd, wheels_mode=wheels, **kw)  # type: ignore[arg-type]
            for i in range(round(seconds * 10))]


def test_a_silent_planner_stops_with_its_cause() -> None:
    a = Arbiter.autonomous()
    assert drive(a, 0.0, 3.0)[-1].cause is None
    outs = drive(a, 3.0, 3.0, cmd=None)
    assert outs[-1].drive.speed_mps == 0.0
    assert outs[-1].cause is StopCause.PLANNER_TIMEOUT


def test_a_silent_gamepad_stops_in_auto_when_it_is_the_dead_man() -> None:
    a = Arbiter.autonomous(ArbiterConfig(joy_required_in_auto=True))
    for i in range(30):
        out = a.step(i / 10, joy=joy(i / 10), planner=GO)
    assert out.drive.speed_mps > 0.0
    assert out.cause is None
    outs = drive(a, 3.0, 3.0)
    assert outs[-1].drive.speed_mps == 0.0
    assert outs[-1].cause is StopCause.GAMEPAD_TIMEOUT


def test_a_reported_fault_latches_a_ramped_stop_until_cleared() -> None:
    a = Arbiter.autonomous()
    v = drive(a, 0.0, 3.0)[-1].drive.speed_mps
    fault = ("encoder FL stuck: stop", StopCause.ENCODER_FAULT)
    first = a.step(3.0, planner=GO, fault=fault)
    assert 0.0 < first.drive.speed_mps < v  # ramps down, no jolt
    outs = drive(a, 3.1, 3.0)  # the fault is not repeated: it stays latched
    assert outs[-1].drive.speed_mps == 0.0
    assert all(o.cause is StopCause.ENCODER_FAULT for o in outs)
    assert "encoder FL" in outs[-1].reason
    a.clear_fault()
    assert drive(a, 6.1, 2.0)[-1].drive.speed_mps > 0.0


def test_time_going_backwards_zeroes_the_speed_in_the_same_tick() -> None:
    a = Arbiter.autonomous()
    assert drive(a, 0.0, 3.0)[-1].drive.speed_mps > 0.0
    out = a.step(1.0, planner=GO)
    assert out.drive.speed_mps == 0.0
    assert out.cause is StopCause.CLOCK_JUMP
    assert drive(a, 1.1, 2.0)[-1].drive.speed_mps == 0.0


def test_wheels_that_never_reach_the_mode_latch_a_timeout_without_motion() -> None:
    a = Arbiter.autonomous()
    drive(a, 0.0, 1.0, cmd=VelocityCommand(), wheels=SteeringMode.TWO_WD)
    outs = drive(a, 1.0, 12.0, cmd=SIDE, wheels=None)  # turning forever: no mode reported
    assert all(o.drive.speed_mps == 0.0 for o in outs)
    assert outs[-1].cause is StopCause.MODE_CHANGE_TIMEOUT
    assert "not completed" in outs[-1].reason
    assert drive(a, 13.0, 2.0, cmd=SIDE, wheels=SteeringMode.SIDE)[-1].drive.speed_mps == 0.0


def test_wheels_that_report_the_mode_complete_it() -> None:
    a = Arbiter.autonomous()
    drive(a, 0.0, 1.0, cmd=VelocityCommand(), wheels=SteeringMode.TWO_WD)
    drive(a, 1.0, 4.0, cmd=SIDE, wheels=None)
    outs = drive(a, 5.0, 6.0, cmd=SIDE, wheels=SteeringMode.SIDE)
    assert outs[-1].state == "side"
    assert outs[-1].drive.speed_mps > 0.0
    assert outs[-1].cause is None


def test_without_any_feedback_the_thesis_wait_is_kept() -> None:
    a = Arbiter.autonomous()
    outs = drive(a, 0.0, 12.0, cmd=SIDE, wheels=None)
    assert outs[-1].state == "side"
    assert outs[-1].drive.speed_mps > 0.0
    assert outs[-1].cause is None
