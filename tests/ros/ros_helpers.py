"""Helpers of the `vinerow ros up` / launch / inspection / recording tests (rospy imported by the caller)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
import xmlrpc.client
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from support import joy_arrays


def wait_until(pred: Callable[[], bool], timeout_s: float, what: str) -> None:
    t0 = time.monotonic()
    while not pred():
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.05)


def node_names(uri: str) -> set[str]:
    _, _, (pubs, subs, _srv) = xmlrpc.client.ServerProxy(uri).getSystemState("/pytest")
    return {n for _, nodes in pubs + subs for n in nodes}


def node_alive(uri: str, name: str) -> bool:
    """``name`` is registered and its XML-RPC server answers (a killed node stays registered)."""
    code, _, node_uri = xmlrpc.client.ServerProxy(uri).lookupNode("/pytest", name)
    if code != 1:
        return False
    try:
        xmlrpc.client.ServerProxy(node_uri).getPid("/pytest")
    except OSError:
        return False
    return True


def subscribers(uri: str, topic: str) -> list[str]:
    _, _, (_pubs, subs, _srv) = xmlrpc.client.ServerProxy(uri).getSystemState("/pytest")
    return next((nodes for t, nodes in subs if t == topic), [])


def pid_alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited


def descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (children, grandchildren...) found through /proc's parent links."""
    parents: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                parents[int(d.name)] = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
                continue
    out: set[int] = set()
    frontier = {pid}
    while frontier:
        frontier = {c for c, p in parents.items() if p in frontier} - out
        out |= frontier
    return {p for p in out if pid_alive(p)}


class Collector:
    def __init__(self, rospy: Any, topic: str, msg_type: Any) -> None:
        self.msgs: list[tuple[float, Any]] = []
        self.lock = threading.Lock()
        self.sub = rospy.Subscriber(topic, msg_type, self._cb, queue_size=100)

    def _cb(self, m: Any) -> None:
        with self.lock:
            self.msgs.append((time.monotonic(), m))

    def take(self) -> list[Any]:
        with self.lock:
            return [m for _, m in self.msgs]

    def timed(self) -> list[tuple[float, Any]]:
        with self.lock:
            return list(self.msgs)

    def close(self) -> None:
        self.sub.unregister()


class UpProcess:
    """``vinerow ros up ...`` in its own session, its output in a file; started/stopped lines parsed."""

    def __init__(self, log: Path, *args: str, cmd: list[str] | None = None) -> None:
        self.log_path = log
        self.log = log.open("w")
        argv = cmd if cmd is not None else [sys.executable, "-m", "vinerow", "ros", "up", *args]
        self.proc = subprocess.Popen(argv, stdout=self.log, stderr=subprocess.STDOUT,
                                     env=dict(os.environ, PYTHONUNBUFFERED="1"), start_new_session=True)

    def text(self) -> str:
        return self.log_path.read_text()

    def started(self) -> dict[str, int]:
        """ROS name -> pid of the newest start of each child."""
        return {m[1]: int(m[2]) for m in re.finditer(r"^vinerow ros up: started (\S+) \(pid (\d+)\)", self.text(),
                                                     re.MULTILINE)}

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(2)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self.log.close()


class Driver:
    """The gamepad and the motion node played by the test: arms control_joy, auto mode, goStraight at 20 Hz."""

    def __init__(self, rospy: Any) -> None:
        from geometry_msgs.msg import Twist
        from sensor_msgs.msg import Joy

        self.rospy, self.Twist = rospy, Twist
        self.jpub = rospy.Publisher("/joy", Joy, queue_size=10)
        self.cpub = rospy.Publisher("/cmd_vel", Twist, queue_size=1)
        self.send_cmd = True
        self.axes: dict[int, float] = {}
        self.buttons: tuple[int, ...] = ()
        self.running = True
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        from vinerow.ros.messages import joy_msg

        while self.running:
            self.jpub.publish(joy_msg(self.rospy.Time.now(), *joy_arrays(self.axes, self.buttons)))
            if self.send_cmd:
                plan = self.Twist()
                plan.linear.x = 0.2  # the motion node's goStraight
                self.cpub.publish(plan)
            time.sleep(0.05)

    def press(self, seconds: float, axes: dict[int, float] | None = None, buttons: tuple[int, ...] = ()) -> None:
        self.axes, self.buttons = axes or {}, buttons
        time.sleep(seconds)
        self.axes, self.buttons = {}, ()

    def arm_and_drive(self, status_topic: str = "/control_joy/status", timeout_s: float = 40.0) -> None:
        """Both triggers, A (the handshake, B.5), then RB (auto mode); repeated until the node's status says so
        (a loaded machine can miss a short press)."""
        import json

        from std_msgs.msg import String

        status = Collector(self.rospy, status_topic, String)
        try:
            wait_until(lambda: self.jpub.get_num_connections() > 0 and self.cpub.get_num_connections() > 0, 30,
                       "control_joy to subscribe")
            wait_until(lambda: bool(status.take()), 10, "control_joy's status")
            t0 = time.monotonic()

            def last() -> dict[str, Any]:
                return dict(json.loads(status.take()[-1].data))

            while not (last()["armed"] and last()["auto"]):
                assert time.monotonic() - t0 < timeout_s, f"could not arm control_joy: {last()}"
                if not last()["armed"]:
                    self.press(0.6, axes={4: -1.0, 5: -1.0})
                    self.press(0.6, buttons=(0,))
                else:
                    self.press(0.4, buttons=(7,))
                time.sleep(0.6)
        finally:
            status.close()

    def stop(self) -> None:
        self.running = False
        self.thread.join(2)
        self.jpub.unregister()
        self.cpub.unregister()


def cloud_msg(rospy: Any, points: np.ndarray, frame_id: str = "LatCam_depth_optical_frame") -> Any:
    """A PointCloud2 of an (h, w, 3) float32 array, stamped now."""
    from sensor_msgs.msg import PointCloud2, PointField

    from vinerow.io.pointcloud import encode_xyz

    enc = encode_xyz(points)
    m = PointCloud2()
    m.header.stamp, m.header.frame_id = rospy.Time.now(), frame_id
    m.height, m.width = enc.height, enc.width
    m.fields = [PointField(name=f.name, offset=f.offset, datatype=f.datatype, count=1) for f in enc.fields]
    m.is_bigendian, m.point_step, m.row_step, m.data, m.is_dense = False, 12, enc.row_step, enc.data, False
    return m


def zero(t: Any) -> bool:
    return bool(t.linear.x == 0.0 and t.linear.y == 0.0 and t.angular.z == 0.0)


def moving(t: Any) -> bool:
    return not zero(t)


def as_array(ts: list[Any]) -> np.ndarray:
    return np.array([[t.linear.x, t.linear.y, t.angular.z] for t in ts])
