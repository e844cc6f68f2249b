"""`vinerow ros up`'s Supervisor with plain processes (no ROS): lines, prefixes, signals, SIGKILL escalation, deaths."""

from __future__ import annotations

import io
import os
import signal
import sys
import threading
import time

import pytest

from vinerow.errors import ConfigError
from vinerow.ros.launch import Child, Supervisor, describe_exit, node_children

pytestmark = pytest.mark.timeout(60)


def _py(code: str) -> list[str]:
    return [sys.executable, "-c", code]


SLEEPER = "import time\nprint('hello from the child', flush=True)\ntime.sleep(60)"
STUBBORN = ("import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\nprint('ignoring SIGINT', flush=True)\n"
            "time.sleep(60)")


def _signal_later(sig: signal.Signals, after_s: float) -> threading.Timer:
    t = threading.Timer(after_s, os.kill, (os.getpid(), sig))
    t.start()
    return t


def test_a_signal_stops_every_child_and_prints_a_line_each() -> None:
    out = io.StringIO()
    before = signal.getsignal(signal.SIGTERM)
    sup = Supervisor([Child("a", _py(SLEEPER)), Child("b", _py(SLEEPER))], out=out)
    _signal_later(signal.SIGTERM, 2.0)
    t0 = time.monotonic()
    assert sup.run() == 0
    assert time.monotonic() - t0 < 4.0
    text = out.getvalue()
    for name in ("a", "b"):
        proc = next(c.proc for c in sup.children if c.name == name)
        assert proc is not None
        assert proc.poll() is not None
        assert f"vinerow ros up: started {name} (pid {proc.pid})" in text
        assert f"vinerow ros up: stopped {name} (pid {proc.pid}, killed by SIGINT" in text  # Python's default
        assert f"[{name}] hello from the child" in text
    assert "SIGTERM received, stopping" in text
    assert signal.getsignal(signal.SIGTERM) == before  # the handlers are restored


def test_a_child_ignoring_sigint_is_killed_after_the_timeout() -> None:
    out = io.StringIO()
    sup = Supervisor([Child("stubborn", _py(STUBBORN))], stop_timeout_s=0.5, out=out)
    _signal_later(signal.SIGHUP, 2.0)
    t0 = time.monotonic()
    assert sup.run() == 0
    took = time.monotonic() - t0
    assert "stopped stubborn" in out.getvalue()
    assert "killed by SIGKILL" in out.getvalue()
    assert took < 2.0 + 0.5 + 1.5


def test_a_dead_child_is_named_and_stops_the_rest() -> None:
    out = io.StringIO()
    crash = _py("import time; time.sleep(1); raise SystemExit(3)")
    sup = Supervisor([Child("steady", _py(SLEEPER)), Child("crash", crash)], out=out)
    assert sup.run() == 1
    text = out.getvalue()
    assert "crash (pid" in text
    assert "died: exit code 3" in text
    steady = sup.children[0].proc
    assert steady is not None
    assert steady.poll() is not None
    assert "stopped steady" in text


def test_respawn_restarts_a_dead_child_until_a_signal() -> None:
    out = io.StringIO()
    sup = Supervisor([Child("flaky", _py("import time; time.sleep(0.3); raise SystemExit(4)"))], respawn=True, out=out)
    _signal_later(signal.SIGINT, 3.5)
    assert sup.run() == 0
    text = out.getvalue()
    assert text.count("died: exit code 4") >= 2
    assert "restarting flaky (restart 2)" in text  # at most one restart a second


def test_node_children_names_and_errors() -> None:
    kids = node_children(["plane", "joy"], ["/a:=/b"])
    assert [c.name for c in kids] == ["plane_detection", "control_joy"]
    assert kids[0].argv[-3:] == ["ros", "plane", "/a:=/b"]
    with pytest.raises(ConfigError, match="unknown node"):
        node_children(["plane", "nosuch"])
    assert describe_exit(None) == "running"
    assert describe_exit(-9) == "killed by SIGKILL"
    assert describe_exit(2) == "exit code 2"
