"""ROS's own tools on vinerow's topics after one line of set-up: eval "$(vinerow ros env)" (real roscore, no catkin)."""

from __future__ import annotations

import shlex
import subprocess
import sys
import threading
import time
import xmlrpc.client
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rospy", reason="the ROS 1 node tests need rospy (Debian python3-rospy; scripts/install.sh --ros)")

from ros_helpers import UpProcess, cloud_msg, wait_until

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]


def shell(script: str, cache: Path, timeout_s: float = 120) -> subprocess.CompletedProcess[str]:
    """``script`` in bash after the documented set-up line (vinerow = this interpreter's vinerow)."""
    vinerow = f"{shlex.quote(sys.executable)} -m vinerow"
    setup = f'eval "$({vinerow} ros env --cache {shlex.quote(str(cache))})"'
    return subprocess.run(["bash", "-c", f"set -e\n{setup}\n{script}"], capture_output=True, text=True,
                          timeout=timeout_s)


def test_env_builds_a_package_rosmsg_reads_without_a_master(tmp_path: Path) -> None:
    p = shell("test -x \"$(command -v rostopic)\"; command -v rostopic | grep -q /bin/rostopic;"
              " rosmsg show vinerow/Wall; echo ---; rosmsg show robo_explorer/robo_io; echo ---;"
              f" rosmsg md5 vinerow/Wall; echo ---; {shlex.quote(sys.executable)} -m vinerow ros urdf | head -1",
              tmp_path / "cache")
    assert p.returncode == 0, p.stderr
    wall, robo_io, md5, urdf = p.stdout.split("---\n")
    for line in ("std_msgs/Header header", "float64 distance", "float64[] normal_vector"):
        assert line in wall
    assert "  time stamp" in wall  # the header expanded: rosmsg found std_msgs/Header
    assert robo_io.split() == ["bool", "out_0", "bool", "out_1", "bool", "out_2", "bool", "out_3"]
    from vinerow.ros.messages import wall_class

    assert md5.strip() == wall_class()._md5sum
    assert urdf.startswith("<?xml")  # PYTHONPATH is not exported: the real vinerow still runs in that shell


def _publish_clouds(rospy: Any, stop: threading.Event) -> None:
    from sensor_msgs.msg import PointCloud2

    pub = rospy.Publisher("/LatCam/depth/color/points", PointCloud2, queue_size=2)
    rng = np.random.default_rng(3)
    x, y = np.meshgrid(np.linspace(-0.35, 0.35, 160), np.linspace(-0.5, 0.25, 120))
    while not stop.is_set():
        pts = np.stack([x, y, 0.6 + 0.1 * x + rng.normal(0, 0.002, x.shape)], axis=-1).astype(np.float32)
        pub.publish(cloud_msg(rospy, pts))
        time.sleep(0.1)
    pub.unregister()


def test_rostopic_rosmsg_rosbag_on_every_vinerow_topic(ros_node: Any, roscore: str, tmp_path: Path) -> None:
    rospy = ros_node
    up = UpProcess(tmp_path / "up.log", "--camera-chain", "plane", "motion", "joy")
    stop = threading.Event()
    feeder = threading.Thread(target=_publish_clouds, args=(rospy, stop), daemon=True)
    feeder.start()
    try:
        master = xmlrpc.client.ServerProxy(roscore)

        def ours() -> dict[str, list[str]]:
            _, _, (pubs, _subs, _srv) = master.getSystemState("/pytest")
            mine = {"/plane_detection", "/motion_control", "/control_joy"}
            return {t: sorted(set(n) & mine) for t, n in pubs if set(n) & mine and t != "/rosout"}

        wait_until(lambda: "/wallinfo/LatCam_frame" in ours() and "/robo_explorer/io_status" in ours(), 60,
                   "the nodes to advertise")
        time.sleep(1.5)  # let the 1 Hz stats and the first walls come out
        from vinerow.ros.topics import RECORD_CLOUD

        topics = sorted(set(ours()) - {RECORD_CLOUD})  # the record cloud flows only while the toggle records
        script = "\n".join(
            [f"echo '=== echo {t}'; timeout 30 rostopic echo -n 1 --noarr {t}" for t in topics]
            + ["echo '=== hz'; timeout -s INT 6 rostopic hz -w 10 /wallinfo/LatCam_frame || true",
               "echo '=== type'; rostopic type /wallinfo/LatCam_frame; rostopic type /robo_explorer/io_status;"
               f" rostopic type {RECORD_CLOUD}",
               f"echo '=== bag'; cd {shlex.quote(str(tmp_path))}; timeout 60 rosbag record -q -O inspect.bag"
               " --duration=3 /wallinfo/LatCam_frame /robo_explorer/io_status /robo_explorer/cmd_vel",
               "rosbag info inspect.bag",
               "echo '=== bag echo'; timeout 30 rostopic echo -b inspect.bag -n 1 /wallinfo/LatCam_frame"])
        p = shell(script, tmp_path / "cache", timeout_s=200)
        print(p.stdout[-3000:])
        assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
        assert "Cannot load message class" not in p.stdout + p.stderr
        sections = {s.split("\n", 1)[0]: s.split("\n", 1)[1] for s in p.stdout.split("=== ")[1:]}
        for t in topics:  # every topic gave one message (rostopic echo ends it with ---)
            assert sections[f"echo {t}"].rstrip().endswith("---"), (t, sections[f"echo {t}"])
        wall = sections["echo /wallinfo/LatCam_frame"]
        assert "frame_id: \"LatCam_depth_optical_frame\"" in wall
        distance = float(wall.split("distance:")[1].split()[0])
        assert distance == pytest.approx(0.6 / np.hypot(1.0, 0.1), abs=5e-3)
        assert "out_0: False" in sections["echo /robo_explorer/io_status"]
        rate = float(sections["hz"].split("average rate:")[-1].split()[0])
        assert 5.0 < rate < 15.0  # the 10 Hz cloud stream
        assert sections["type"].split() == ["vinerow/Wall", "robo_explorer/robo_io", "sensor_msgs/PointCloud2"]
        info = sections["bag"]
        for line in ("/wallinfo/LatCam_frame", "vinerow/Wall", "robo_explorer/robo_io", "geometry_msgs/Twist"):
            assert line in info, info
        assert "distance:" in sections["bag echo"]
    finally:
        stop.set()
        feeder.join(5)
        up.close()
