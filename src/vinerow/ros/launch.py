"""``vinerow ros up``: the whole pipeline without roslaunch (no catkin package needed).

Sets ``/robot_description`` to the generated URDF, starts Debian's
``robot_state_publisher`` (``/usr/lib/robot_state_publisher/robot_state_publisher``)
so that tf has base_link -> camera (and the wheels), and starts each vinerow
node as ``python -m vinerow ros <node>`` with this interpreter.  When one
process exits, or on Ctrl-C, every process it started is stopped by PID
(SIGINT, then SIGKILL after 10 s).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from vinerow.errors import ConfigError, RosUnavailable
from vinerow.ros.urdf import robot_urdf

DEFAULT_NODES = ("plane", "motion", "joy", "odom")
KNOWN_NODES = ("plane", "motion", "joy", "gamepad", "odom", "sim")
ROBOT_STATE_PUBLISHER = "/usr/lib/robot_state_publisher/robot_state_publisher"


def robot_state_publisher_path() -> str | None:
    """Debian's robot_state_publisher binary (not on PATH), or one on PATH."""
    if Path(ROBOT_STATE_PUBLISHER).is_file():
        return ROBOT_STATE_PUBLISHER
    return shutil.which("robot_state_publisher")


def set_robot_description(urdf: str) -> None:
    import rosgraph  # type: ignore[import-untyped]

    try:
        rosgraph.Master("/vinerow_up").setParam("/robot_description", urdf)
    except OSError as exc:
        raise RosUnavailable(f"no ROS master at {os.environ.get('ROS_MASTER_URI', '(unset)')}: {exc}") from None


def _stop(procs: list[subprocess.Popen[Any]]) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + 10.0
    for p in procs:
        try:
            p.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)


def bring_up(names: Sequence[str] | None = None) -> int:
    """Start robot_state_publisher and the named nodes (default :data:`DEFAULT_NODES`); block until one exits."""
    nodes = tuple(names) if names else DEFAULT_NODES
    unknown = [n for n in nodes if n not in KNOWN_NODES]
    if unknown:
        raise ConfigError(f"unknown node(s) {', '.join(unknown)}; choose from {', '.join(KNOWN_NODES)}")
    set_robot_description(robot_urdf())
    procs: list[subprocess.Popen[Any]] = []
    try:
        rsp = robot_state_publisher_path()
        if rsp is None:
            print("vinerow ros up: robot_state_publisher not installed (apt-get install ros-robot-state-publisher);"
                  " the camera transform must come from elsewhere", file=sys.stderr)
        else:
            procs.append(subprocess.Popen([rsp]))
        for n in nodes:
            procs.append(subprocess.Popen([sys.executable, "-m", "vinerow", "ros", n]))
        while all(p.poll() is None for p in procs):
            time.sleep(0.2)
        failed = [p for p in procs if p.poll() not in (None, 0)]
        return 1 if failed else 0
    except KeyboardInterrupt:
        return 0
    finally:
        _stop(procs)
