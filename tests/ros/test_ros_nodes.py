"""The vinerow ROS 1 nodes against a real roscore: topics, values, decisions, timing, bad input."""

from __future__ import annotations

import json
import math
import subprocess
import threading
import time
import xmlrpc.client
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rospy")

from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import String

from vinerow.io.pointcloud import encode_xyz

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

H, W = 480, 640  # D435 depth stream as the thesis recorded it
SLOPE, D0 = 0.1, 0.6  # wall z = D0 + SLOPE * x in the camera optical frame


def wall_cloud(rng: np.random.Generator, h: int = H, w: int = W, noise_m: float = 0.002) -> np.ndarray:
    x, y = np.meshgrid(np.linspace(-0.35, 0.35, w), np.linspace(-0.5, 0.25, h))
    z = D0 + SLOPE * x + rng.normal(0.0, noise_m, x.shape)
    pts = np.stack([x, y, z], axis=-1).astype(np.float32)
    pts[::17, ::13] = np.nan  # holes, as the RealSense driver writes them
    return pts


def cloud_msg(rospy: Any, points: np.ndarray, frame_id: str = "LatCam_depth_optical_frame") -> Any:
    enc = encode_xyz(points)
    m = PointCloud2()
    m.header.stamp = rospy.Time.now()
    m.header.frame_id = frame_id
    m.height, m.width = enc.height, enc.width
    m.fields = [PointField(name=f.name, offset=f.offset, datatype=f.datatype, count=1) for f in enc.fields]
    m.is_bigendian, m.point_step, m.row_step, m.data, m.is_dense = False, 12, enc.row_step, enc.data, False
    return m


def wait_until(pred: Callable[[], bool], timeout_s: float, what: str) -> None:
    t0 = time.monotonic()
    while not pred():
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.05)


def subscribers(uri: str, topic: str) -> list[str]:
    _, _, (_pubs, subs, _srv) = xmlrpc.client.ServerProxy(uri).getSystemState("/pytest")
    return next((nodes for t, nodes in subs if t == topic), [])


class Collector:
    def __init__(self, rospy: Any, topic: str, msg_type: Any) -> None:
        self.msgs: list[Any] = []
        self.lock = threading.Lock()
        self.sub = rospy.Subscriber(topic, msg_type, self._cb, queue_size=100)

    def _cb(self, m: Any) -> None:
        with self.lock:
            self.msgs.append(m)

    def take(self) -> list[Any]:
        with self.lock:
            return list(self.msgs)

    def close(self) -> None:
        self.sub.unregister()


def alive(proc: subprocess.Popen[Any]) -> bool:
    return proc.poll() is None


def test_plane_node_wall_values_timing_and_bad_clouds(ros_node: Any, roscore: str, start_node: Any,
                                                      tmp_path: Path) -> None:
    rospy = ros_node
    from vinerow.ros.messages import wall_class

    rng = np.random.default_rng(7)
    proc = start_node("plane", "__name:=plane_test")
    walls = Collector(rospy, "/wallinfo/LatCam_frame", wall_class())
    stats = Collector(rospy, "/plane_test/stats", String)
    pub = rospy.Publisher("/LatCam/depth/color/points", PointCloud2, queue_size=1)
    wait_until(lambda: "/plane_test" in subscribers(roscore, "/LatCam/depth/color/points"), 30, "plane node")
    wait_until(lambda: pub.get_num_connections() > 0, 10, "connection to the plane node")
    clouds = [cloud_msg(rospy, wall_cloud(rng)) for _ in range(4)]
    # bad input first: no z field, empty cloud, truncated data -> logged and dropped, node alive
    bad_fields = cloud_msg(rospy, wall_cloud(rng, 4, 4))
    bad_fields.fields = bad_fields.fields[:2]
    empty = cloud_msg(rospy, np.zeros((0, 3), np.float32))
    short = cloud_msg(rospy, wall_cloud(rng, 8, 8))
    short.data = short.data[:50]
    for m in (bad_fields, empty, short):
        pub.publish(m)
        time.sleep(0.15)
    # 30 Hz for 4 s
    n_sent, period = 0, 1.0 / 30.0
    t0 = time.monotonic()
    while time.monotonic() - t0 < 4.0:
        m = clouds[n_sent % len(clouds)]
        m.header.stamp = rospy.Time.now()
        pub.publish(m)
        n_sent += 1
        time.sleep(max(0.0, t0 + n_sent * period - time.monotonic()))
    time.sleep(1.5)  # let the 1 Hz stats catch up
    assert alive(proc), "plane node died"
    got = walls.take()
    assert len(got) >= 0.7 * n_sent, f"{len(got)} walls for {n_sent} clouds"
    s = math.hypot(SLOPE, 1.0)
    for w in got[-20:]:
        assert w.header.frame_id == "LatCam_depth_optical_frame"
        np.testing.assert_allclose(list(w.normal_vector), [-SLOPE / s, 0.0, 1.0 / s], atol=2e-3)
        assert w.distance == pytest.approx(D0 / s, abs=2e-3)
    summary = json.loads(stats.take()[-1].data)
    print("plane node stats:", summary)
    assert summary["errors"] == 3
    assert "InvalidCloud" in summary["last_error"]
    assert summary["frames"] == len(got)
    assert summary["process_ms_p99"] < 33.0, summary
    assert summary["latency_ms_p99"] < 100.0, summary  # no growing backlog: the newest frame is processed
    assert abs(summary["latency_ms_trend"]) < 20.0, summary
    # the cropped cloud is published while someone listens: finite points inside the thesis box only
    cropped = Collector(rospy, "/wallinfo/pc", PointCloud2)
    wait_until(lambda: "/pytest_probe" in "".join(subscribers(roscore, "/wallinfo/pc")), 10, "pc subscription")
    time.sleep(0.5)
    for _ in range(5):
        m = cloud_msg(rospy, wall_cloud(rng))
        pub.publish(m)
        time.sleep(0.1)
    wait_until(lambda: len(cropped.take()) > 0, 10, "a cropped cloud")
    from vinerow.io.pointcloud import decode_pointcloud2

    pc = decode_pointcloud2(cropped.take()[-1])
    assert pc.ndim == 2
    assert len(pc) > 0.8 * H * W
    assert np.all(np.isfinite(pc))
    assert np.all((pc[:, 2] > 0.1) & (pc[:, 2] < 1.0) & (pc[:, 1] > -0.6) & (pc[:, 1] < 0.3))
    for c in (walls, stats, cropped):
        c.close()
