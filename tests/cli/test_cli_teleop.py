"""`vinerow teleop --sim`: the real-time loop on a scripted pad and a fake clock; argument errors."""

from __future__ import annotations

import io

import pytest

from vinerow.cli import main
from vinerow.cli.teleop import teleop_loop
from vinerow.sim.robot import SimRobot
from vinerow.vehicle.arbiter import Arbiter
from vinerow.vehicle.teleop import JoyState


class ScriptedPad:
    """Handshake, then the left trigger (forward) held."""

    def __init__(self) -> None:
        self.closed = False

    def read(self, now_s: float) -> JoyState | None:
        axes = [0.0] * 8
        axes[4] = axes[5] = 1.0
        buttons = [0] * 15
        if 0.2 <= now_s < 0.4:
            axes[4] = axes[5] = -1.0
        elif 0.6 <= now_s < 0.8:
            buttons[0] = 1
        elif now_s >= 1.0:
            axes[5] = -1.0
        return JoyState(now_s, tuple(axes), tuple(buttons))

    def close(self) -> None:
        self.closed = True


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        assert dt > 0
        self.t += dt


def test_loop_drives_the_sim_forward_after_the_handshake() -> None:
    clock = FakeClock()
    robot = SimRobot()
    buf = io.StringIO()
    ticks = teleop_loop(ScriptedPad(), Arbiter(), robot, clock=clock, sleep=clock.sleep, duration_s=4.0, out=buf)
    assert ticks == pytest.approx(40, abs=1)
    assert robot.state.pose.x_m > 1.0  # ~3 s of forward trigger
    assert abs(robot.state.pose.y_m) < 1e-9
    text = buf.getvalue()
    assert "NOT ARMED" in text
    assert " armed:" in text
    assert "x=" in text


def test_teleop_drives_the_sim_unless_a_device_is_named_without_it(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["teleop", "--device", "/dev/input/does-not-exist"]) == 2
    assert "--sim" in capsys.readouterr().err
    assert main(["teleop", "--sim", "--device", "/dev/input/does-not-exist"]) == 2
    assert "gamepad" in capsys.readouterr().err


def test_teleop_without_sim_or_device_drives_the_sim(monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    import vinerow.io.gamepad as gamepad

    opened: list[str | None] = []

    def fake_open(path: str | None, layout: object) -> ScriptedPad:
        opened.append(path)
        pad = ScriptedPad()
        pad.path = "scripted"  # type: ignore[attr-defined]
        return pad

    monkeypatch.setattr(gamepad, "open_gamepad", fake_open)
    assert main(["teleop", "--duration", "0.05", "--print-hz", "100"]) == 0
    assert opened == [None]  # the first gamepad found, driving the simulator
    assert "gamepad scripted" in capsys.readouterr().err
