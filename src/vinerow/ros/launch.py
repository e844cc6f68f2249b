"""``vinerow ros up``: the whole pipeline from one command, supervised (no catkin package needed).

Sets ``/robot_description`` to the generated URDF, starts Debian's
``robot_state_publisher`` (``/usr/lib/robot_state_publisher/robot_state_publisher``)
so that tf has base_link -> LatCam_link (and, with ``camera_chain``, the optical
chain the RealSense driver would publish), and starts each vinerow node as
``python -m vinerow ros <node>`` with this interpreter, each in its own process
group, its output prefixed with ``[node name]``.

Supervision (:class:`Supervisor`): one line per started and stopped process;
SIGINT, SIGTERM and SIGHUP stop every child (SIGINT to its group, SIGKILL to the
group after ``stop_timeout_s``); when a child dies on its own, ``up`` says which
one and how, stops the others and exits 1, or restarts it (``respawn``).  The
control-joy node publishes a zero command last when it stops, and commands zero
by itself when the motion commands stop (docs/ros.md, "Shutdown and faults").
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import IO

from vinerow.errors import ConfigError, RosUnavailable
from vinerow.ros.urdf import robot_urdf

DEFAULT_NODES = ("plane", "motion", "joy", "odom")
KNOWN_NODES = ("plane", "motion", "joy", "gamepad", "odom", "sim")
NODE_NAMES = {"plane": "plane_detection", "motion": "motion_control", "joy": "control_joy", "gamepad": "gamepad",
              "odom": "odom_publisher", "sim": "vinerow_sim"}  # the names each node gives rospy.init_node
ROBOT_STATE_PUBLISHER = "/usr/lib/robot_state_publisher/robot_state_publisher"
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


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


@dataclass
class Child:
    """One supervised process: its ROS name, its command line and the running process (None before start)."""

    name: str
    argv: list[str]
    proc: subprocess.Popen[bytes] | None = None
    pump: threading.Thread | None = None
    started_s: float = 0.0
    restarts: int = 0
    env: dict[str, str] = field(default_factory=dict)


class Supervisor:
    """Start, watch and stop a set of processes; see the module docstring for the rules."""

    def __init__(self, children: Sequence[Child], respawn: bool = False, stop_timeout_s: float = 1.5,
                 out: IO[str] | None = None) -> None:
        self.children = list(children)
        self.respawn = respawn
        self.stop_timeout_s = stop_timeout_s
        self.out = out if out is not None else sys.stdout
        self.stop_signal: int | None = None
        self.write_lock = threading.Lock()

    def say(self, text: str) -> None:
        with self.write_lock:
            self.out.write(f"vinerow ros up: {text}\n")
            self.out.flush()

    def _pump(self, name: str, stream: IO[bytes]) -> None:
        for raw in iter(stream.readline, b""):
            line = raw.decode("utf-8", "replace").rstrip("\n")
            with self.write_lock:
                self.out.write(f"[{name}] {line}\n")
                self.out.flush()
        stream.close()

    def start(self, child: Child) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1", **child.env)
        # own process group: a terminal's Ctrl-C reaches only `up`, which stops every child the same way
        p = subprocess.Popen(child.argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                             env=env, start_new_session=True)
        assert p.stdout is not None
        child.proc, child.started_s = p, time.monotonic()
        child.pump = threading.Thread(target=self._pump, args=(child.name, p.stdout), daemon=True)
        child.pump.start()
        self.say(f"started {child.name} (pid {p.pid})")

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        self.stop_signal = signum

    def run(self) -> int:
        """Start every child, supervise until a stop signal (0) or an unrecovered death (1), stop every child."""
        saved = {s: signal.signal(s, self._on_signal) for s in STOP_SIGNALS}
        try:
            for c in self.children:
                if self.stop_signal is None:
                    self.start(c)
            while self.stop_signal is None:
                dead = next((c for c in self.children if c.proc is not None and c.proc.poll() is not None), None)
                if dead is None:
                    time.sleep(0.05)
                    continue
                assert dead.proc is not None
                self.say(f"{dead.name} (pid {dead.proc.pid}) died: {describe_exit(dead.proc.returncode)}")
                if not self.respawn:
                    self.stop()
                    return 1
                time.sleep(max(0.0, 1.0 - (time.monotonic() - dead.started_s)))  # at most one restart a second
                dead.restarts += 1
                self.say(f"restarting {dead.name} (restart {dead.restarts})")
                self.start(dead)
            self.say(f"{signal.Signals(self.stop_signal).name} received, stopping")
            self.stop()
            return 0
        finally:
            for s, h in saved.items():
                signal.signal(s, h)

    def stop(self) -> None:
        """SIGINT to every child's process group; SIGKILL to the groups still alive after ``stop_timeout_s``."""
        running = [c for c in self.children if c.proc is not None and c.proc.poll() is None]
        for c in running:
            assert c.proc is not None
            with contextlib.suppress(ProcessLookupError):
                os.killpg(c.proc.pid, signal.SIGINT)
        t0 = time.monotonic()
        deadline = t0 + self.stop_timeout_s
        for c in running:
            assert c.proc is not None
            try:
                c.proc.wait(max(0.01, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(c.proc.pid, signal.SIGKILL)
                c.proc.wait(5)
            if c.pump is not None:
                c.pump.join(1.0)
            self.say(f"stopped {c.name} (pid {c.proc.pid}, {describe_exit(c.proc.returncode)}, "
                     f"{time.monotonic() - t0:.2f} s)")
        for c in self.children:  # grandchildren left in a group whose leader is gone (e.g. rosbag record)
            if c.proc is not None:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(c.proc.pid, signal.SIGKILL)


def describe_exit(code: int | None) -> str:
    if code is None:
        return "running"
    if code < 0:
        return f"killed by {signal.Signals(-code).name}"
    return f"exit code {code}"


def node_children(names: Sequence[str], ros_args: Sequence[str] = ()) -> list[Child]:
    """The vinerow nodes as :class:`Child` records; ``ros_args`` (remappings) go to every node."""
    unknown = [n for n in names if n not in KNOWN_NODES]
    if unknown:
        raise ConfigError(f"unknown node(s) {', '.join(unknown)}; choose from {', '.join(KNOWN_NODES)}")
    return [Child(NODE_NAMES[n], [sys.executable, "-m", "vinerow", "ros", n, *ros_args]) for n in names]


def bring_up(names: Sequence[str] | None = None, *, respawn: bool = False, camera_chain: bool | None = None,
             ros_args: Sequence[str] = (), node_args: Mapping[str, Sequence[str]] | None = None,
             stop_timeout_s: float = 1.5, out: IO[str] | None = None) -> int:
    """Start robot_state_publisher and the named nodes (default :data:`DEFAULT_NODES`) and supervise them.

    ``camera_chain``: the URDF also holds LatCam_link -> LatCam_depth_frame ->
    LatCam_depth_optical_frame (no RealSense driver running); None: only when
    the simulator is among the nodes.  ``node_args``: extra arguments per node
    key (``{"joy": ["_record_max_mb:=500"]}``).  Returns 0 after a stop signal,
    1 when a child died (without ``respawn``).
    """
    nodes = tuple(names) if names else DEFAULT_NODES
    children = node_children(nodes, ros_args)
    for key, child in zip(nodes, children, strict=True):
        child.argv += list((node_args or {}).get(key, ()))
    chain = ("sim" in nodes) if camera_chain is None else camera_chain
    set_robot_description(robot_urdf(camera_chain=chain))
    sup = Supervisor(children, respawn=respawn, stop_timeout_s=stop_timeout_s, out=out)
    rsp = robot_state_publisher_path()
    if rsp is None:
        sup.say("robot_state_publisher not installed (apt-get install ros-robot-state-publisher); "
                "the camera transform must come from elsewhere")
    else:
        sup.children.insert(0, Child("robot_state_publisher", [rsp]))
    return sup.run()

