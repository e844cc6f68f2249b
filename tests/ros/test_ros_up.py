"""`vinerow ros up` against a real roscore: signals stop everything with a zero command last, deaths are caught."""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rospy", reason="the ROS 1 node tests need rospy (Debian python3-rospy; scripts/install.sh --ros)")

from ros_helpers import Collector, Driver, UpProcess, descendants, node_names, pid_alive, wait_until, zero

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

STOP_BOUND_S = 2.0  # issue 15: every child gone within 2 s of the signal


def _driving_up(rospy: Any, roscore: str, tmp_path: Path, *args: str) -> tuple[UpProcess, Driver, Collector]:
    """`ros up joy odom` with the test as gamepad and motion node, driving (PWM 60) when this returns."""
    from geometry_msgs.msg import Twist

    up = UpProcess(tmp_path / "up.log", *args, "joy", "odom")
    out = Collector(rospy, "/robo_explorer/cmd_vel", Twist)
    wait_until(lambda: {"/control_joy", "/odom_publisher", "/robot_state_publisher"} <= node_names(roscore), 40,
               "the nodes to come up")
    drv = Driver(rospy)
    drv.arm_and_drive()
    wait_until(lambda: bool(out.take()) and out.take()[-1].linear.x == pytest.approx(60.0), 10,
               "control_joy to drive (PWM 60)")
    return up, drv, out


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP], ids=lambda s: s.name)
def test_signal_stops_every_child_within_2_s_with_zero_last(ros_node: Any, roscore: str, tmp_path: Path,
                                                            sig: signal.Signals) -> None:
    up, drv, out = _driving_up(ros_node, roscore, tmp_path)
    try:
        started = up.started()
        assert set(started) == {"robot_state_publisher", "control_joy", "odom_publisher"}, up.text()
        tree = descendants(up.proc.pid)
        assert set(started.values()) <= tree
        t0 = time.monotonic()
        os.kill(up.proc.pid, sig)  # only `up` gets it, as from systemd, docker or kill
        rc = up.proc.wait(10)
        took = time.monotonic() - t0
        left = {p for p in tree if pid_alive(p)}
        time.sleep(0.5)  # late messages
        msgs = out.take()
        print(f"{sig.name}: ros up exited {rc} after {took:.2f} s; {len(msgs)} commands, last {msgs[-1].linear.x}")
        assert rc == 0, up.text()
        assert not left, f"still running after {sig.name}: {left}"
        assert took < STOP_BOUND_S, up.text()
        assert zero(msgs[-1]), f"last command {msgs[-1]}"
        assert any(m.linear.x == pytest.approx(60.0) for m in msgs)
        text = up.text()
        for name in started:
            assert f"vinerow ros up: stopped {name} (pid {started[name]}" in text, text
        assert f"{sig.name} received, stopping" in text
    finally:
        drv.stop()
        out.close()
        up.close()


def test_motion_commands_stop_watchdog_commands_zero_within_half_a_second(ros_node: Any, roscore: str,
                                                                          tmp_path: Path) -> None:
    """The motion node's stream stops (it died): control_joy commands zero within 0.5 s, not after its ramp."""
    up, drv, out = _driving_up(ros_node, roscore, tmp_path)
    try:
        drv.send_cmd = False
        t_last = time.monotonic()
        wait_until(lambda: zero(out.take()[-1]), 3, "a zero command")
        stamps = [t for t, m in out.timed() if zero(m) and t > t_last]
        took = stamps[0] - t_last
        print(f"watchdog: zero {took:.3f} s after the last motion command")
        assert took <= 0.5 + 0.05  # 0.05 s: the test's own publishing period
        time.sleep(0.5)
        assert all(zero(m) for t, m in out.timed() if t > stamps[0])
        drv.send_cmd = True  # commands come back: driving resumes
        wait_until(lambda: out.take()[-1].linear.x > 0.0, 5, "driving again")
    finally:
        drv.stop()
        out.close()
        up.close()
    assert re.search(r"^\[control_joy\] .*watchdog: no motion command", up.text(), re.MULTILINE), up.text()


def test_a_killed_node_is_named_the_others_stop_and_up_fails(ros_node: Any, roscore: str, tmp_path: Path) -> None:
    up, drv, out = _driving_up(ros_node, roscore, tmp_path)
    try:
        started = up.started()
        tree = descendants(up.proc.pid)
        os.kill(started["odom_publisher"], signal.SIGKILL)
        rc = up.proc.wait(10)
        time.sleep(0.5)
        assert rc == 1
        assert not {p for p in tree if pid_alive(p)}
        text = up.text()
        assert f"odom_publisher (pid {started['odom_publisher']}) died: killed by SIGKILL" in text, text
        assert zero(out.take()[-1])  # control_joy was stopped cleanly by up
    finally:
        drv.stop()
        out.close()
        up.close()


def test_respawn_restarts_a_dead_node(ros_node: Any, roscore: str, tmp_path: Path) -> None:
    import xmlrpc.client

    def registered_pid() -> int | None:  # a killed node stays registered: ask the node itself
        code, _, uri = xmlrpc.client.ServerProxy(roscore).lookupNode("/pytest", "/odom_publisher")
        if code != 1:
            return None
        try:
            return int(xmlrpc.client.ServerProxy(uri).getPid("/pytest")[2])
        except OSError:
            return None

    up = UpProcess(tmp_path / "up.log", "--respawn", "odom")
    try:
        wait_until(lambda: "odom_publisher" in up.started(), 30, "odom to start")
        first = up.started()["odom_publisher"]
        wait_until(lambda: registered_pid() == first, 40, "odom_publisher to register")
        os.kill(first, signal.SIGKILL)
        wait_until(lambda: up.started()["odom_publisher"] != first, 10, "the restart")
        second = up.started()["odom_publisher"]
        wait_until(lambda: registered_pid() == second, 40, "the new odom_publisher to register")
        assert up.proc.poll() is None
        text = up.text()
        assert f"odom_publisher (pid {first}) died: killed by SIGKILL" in text, text
        assert "restarting odom_publisher (restart 1)" in text, text
        up.proc.send_signal(signal.SIGTERM)
        assert up.proc.wait(10) == 0
        assert not pid_alive(second)
    finally:
        up.close()


def test_up_rejects_unknown_nodes_and_options(roscore: str, tmp_path: Path) -> None:
    import subprocess
    import sys

    for args in (["nosuchnode"], ["--bogus"], ["--record-max-mb", "lots"]):
        p = subprocess.run([sys.executable, "-m", "vinerow", "ros", "up", *args], capture_output=True, text=True,
                           timeout=60)
        assert p.returncode == 2, (args, p.stderr)
        assert p.stderr.count("\n") == 1, p.stderr


def test_killed_motion_node_robot_commands_zero_within_half_a_second(ros_node: Any, roscore: str,
                                                                     tmp_path: Path) -> None:
    """The real chain (clouds -> plane -> motion -> control_joy) driving; SIGKILL the motion node: zero <= 0.5 s."""
    import threading

    import numpy as np
    from geometry_msgs.msg import Twist
    from ros_helpers import cloud_msg
    from sensor_msgs.msg import PointCloud2

    rospy = ros_node
    up = UpProcess(tmp_path / "up.log", "--respawn", "--camera-chain", "plane", "motion", "joy")
    out = Collector(rospy, "/robo_explorer/cmd_vel", Twist)
    stop = threading.Event()

    def feed() -> None:  # a wall 0.31 m in front of the camera: 0.6 m from base_link, goStraight (B.4)
        pub = rospy.Publisher("/LatCam/depth/color/points", PointCloud2, queue_size=2)
        rng = np.random.default_rng(9)
        x, y = np.meshgrid(np.linspace(-0.2, 0.2, 160), np.linspace(-0.3, 0.2, 120))
        while not stop.is_set():
            pub.publish(cloud_msg(rospy, np.stack([x, y, 0.31 + rng.normal(0, 0.001, x.shape)], -1)
                                  .astype(np.float32)))
            time.sleep(1 / 15)
        pub.unregister()

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    drv = Driver(rospy)
    try:
        wait_until(lambda: {"/plane_detection", "/motion_control", "/control_joy"} <= node_names(roscore), 60,
                   "the nodes")
        drv.send_cmd = False  # the real motion node commands
        drv.arm_and_drive()
        wait_until(lambda: bool(out.take()) and out.take()[-1].linear.x == pytest.approx(60.0), 20,
                   "the motion node's goStraight to drive the robot")
        motion = up.started()["motion_control"]
        t_kill = time.monotonic()
        os.kill(motion, signal.SIGKILL)
        wait_until(lambda: zero(out.take()[-1]), 3, "a zero command")
        took = next(t for t, m in out.timed() if t > t_kill and zero(m)) - t_kill
        print(f"motion node killed: zero on /robo_explorer/cmd_vel after {took:.3f} s")
        assert took <= 0.5
        wait_until(lambda: up.started()["motion_control"] != motion, 10, "the respawn")
        assert f"motion_control (pid {motion}) died: killed by SIGKILL" in up.text()
    finally:
        stop.set()
        feeder.join(5)
        drv.stop()
        out.close()
        up.close()
