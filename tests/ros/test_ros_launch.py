"""The shipped roslaunch file under Debian's roslaunch: the same nodes as `vinerow ros up`, args, include, stop."""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rospy", reason="the ROS 1 node tests need rospy (Debian python3-rospy; scripts/install.sh --ros)")

from ros_helpers import descendants, node_alive, node_names, pid_alive, wait_until

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]


def roslaunch(tmp_path: Path, launch_args: str) -> subprocess.Popen[str]:
    """``roslaunch <launch_args>`` in bash after the documented set-up line, in its own session."""
    vinerow = f"{shlex.quote(sys.executable)} -m vinerow"
    script = (f'eval "$({vinerow} ros env --cache {shlex.quote(str(tmp_path / "cache"))})"\n'
              f"exec roslaunch {launch_args}")
    return subprocess.Popen(["bash", "-c", script], stdout=(tmp_path / "launch.log").open("w"),
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)


def _stop(proc: subprocess.Popen[str], tmp_path: Path) -> None:
    tree = descendants(proc.pid)
    os.kill(proc.pid, signal.SIGINT)
    assert proc.wait(30) == 0, (tmp_path / "launch.log").read_text()[-3000:]
    wait_until(lambda: not any(pid_alive(p) for p in tree), 10, "every launched process to end")


def test_launch_file_path_is_printed() -> None:
    p = subprocess.run([sys.executable, "-m", "vinerow", "ros", "launch-file"], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 0
    path = Path(p.stdout.strip())
    assert path.name == "vinerow.launch"
    assert path.is_file()
    assert "<launch>" in path.read_text()


def test_roslaunch_starts_the_nodes_of_ros_up_and_stops_them(ros_node: Any, roscore: str, tmp_path: Path) -> None:
    from vinerow.ros.env import launch_file
    from vinerow.ros.launch import DEFAULT_NODES, NODE_NAMES

    wanted = {f"/{NODE_NAMES[n]}" for n in DEFAULT_NODES} | {"/robot_state_publisher"}
    proc = roslaunch(tmp_path, f"{launch_file()} record_max_mb:=300")
    try:
        wait_until(lambda: wanted <= node_names(roscore), 60, f"{wanted} to come up")
        assert ros_node.get_param("/control_joy/record_max_mb") == 300
        urdf = ros_node.get_param("/robot_description")
        assert "LatCam_link" in urdf
        assert "LatCam_depth_optical_frame" not in urdf  # the RealSense driver's chain is left to the driver
    finally:
        _stop(proc, tmp_path)


def test_a_user_launch_file_includes_it_with_args(ros_node: Any, roscore: str, tmp_path: Path) -> None:
    user = tmp_path / "robot.launch"
    user.write_text("""<launch>
  <include file="$(find vinerow)/launch/vinerow.launch">
    <arg name="joy" value="false"/>
    <arg name="odom" value="false"/>
    <arg name="camera_chain" value="true"/>
    <arg name="cloud" value="/camera/depth/color/points"/>
  </include>
</launch>
""")
    proc = roslaunch(tmp_path, str(user))
    try:
        wait_until(lambda: {"/plane_detection", "/motion_control", "/robot_state_publisher"} <= node_names(roscore),
                   60, "the included nodes")
        assert "LatCam_depth_optical_frame" in ros_node.get_param("/robot_description")

        def plane_subscribes() -> bool:
            import xmlrpc.client

            _, _, (_p, subs, _s) = xmlrpc.client.ServerProxy(roscore).getSystemState("/pytest")
            return any(t == "/camera/depth/color/points" and "/plane_detection" in n for t, n in subs)

        wait_until(plane_subscribes, 30, "the cloud remapping")
        assert not node_alive(roscore, "/control_joy")
        assert not node_alive(roscore, "/odom_publisher")
    finally:
        _stop(proc, tmp_path)
