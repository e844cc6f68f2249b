"""Fixtures for the ROS 1 node tests: a private roscore on a free localhost port, nodes as subprocesses.

rospy is NOT imported here (test modules call ``pytest.importorskip("rospy")`` themselves); every
process a fixture starts is stopped by its PID (SIGINT, then SIGKILL) when the test ends.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import xmlrpc.client
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop(proc: subprocess.Popen[Any], timeout: float = 10.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


@pytest.fixture(scope="session")
def roscore(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    if shutil.which("roscore") is None:
        pytest.skip("roscore not installed (apt-get install ros-core, or scripts/install.sh --ros)")
    port = _free_port()
    home = tmp_path_factory.mktemp("ros_home")
    uri = f"http://127.0.0.1:{port}"
    saved = {k: os.environ.get(k) for k in ("ROS_MASTER_URI", "ROS_HOSTNAME", "ROS_HOME", "ROS_LOG_DIR", "ROS_IP")}
    os.environ.update({"ROS_MASTER_URI": uri, "ROS_HOSTNAME": "127.0.0.1", "ROS_HOME": str(home),
                       "ROS_LOG_DIR": str(home / "log")})
    os.environ.pop("ROS_IP", None)
    log = (home / "roscore.log").open("w")
    proc = subprocess.Popen(["roscore", "-p", str(port)], stdout=log, stderr=subprocess.STDOUT)
    master = xmlrpc.client.ServerProxy(uri)
    t0 = time.monotonic()
    while True:  # ready = the master answers and /rosout is registered
        try:
            code, _, state = master.getSystemState("/pytest")
            if code == 1 and any(n == "/rosout" for _, nodes in state[0] for n in nodes):
                break
        except OSError:
            pass
        if proc.poll() is not None or time.monotonic() > t0 + 30:
            _stop(proc)
            log.close()
            pytest.fail(f"roscore did not come up: {(home / 'roscore.log').read_text()[-2000:]}")
        time.sleep(0.05)
    yield uri
    _stop(proc)
    log.close()
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope="session")
def ros_node(roscore: str) -> Iterator[Any]:
    """One rospy node in the test process (rospy allows init_node once per process)."""
    rospy = pytest.importorskip("rospy", reason="a ROS node needs rospy (Debian python3-rospy)")
    rospy.init_node("pytest_probe", anonymous=True, disable_signals=True)
    yield rospy
    rospy.signal_shutdown("pytest session finished")


@pytest.fixture
def start_node(roscore: str, tmp_path: Path) -> Iterator[Callable[..., subprocess.Popen[Any]]]:
    """start_node("plane", "a:=b", ...): ``python -m vinerow ros plane ...`` with this interpreter."""
    procs: list[tuple[subprocess.Popen[Any], Any]] = []

    def _start(*args: str, cmd: list[str] | None = None) -> subprocess.Popen[Any]:
        name = "_".join(a for a in args[:1]) or "proc"
        log = (tmp_path / f"{name}_{len(procs)}.log").open("w")
        argv = cmd if cmd is not None else [sys.executable, "-m", "vinerow", "ros", *args]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        p = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env)
        procs.append((p, log))
        return p

    yield _start
    for p, log in procs:
        _stop(p)
        log.close()

