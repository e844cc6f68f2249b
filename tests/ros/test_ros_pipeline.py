"""One pipeline: the same clouds through the ROS plane and motion nodes (real roscore) and through RowPipeline.

The plane node runs ``RowPipeline.fit`` (crop, plane, screening) and publishes a wall or a no-wall message
for every cloud; the motion node runs ``RowPipeline.process_wall`` (filter, controller).  Frame by frame,
their decisions and commands are those of ``RowPipeline.process_cloud`` on the same clouds.
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rospy", reason="the ROS 1 node tests need rospy (Debian python3-rospy; scripts/install.sh --ros)")

from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String
from test_ros_nodes import Collector, cloud_msg, start_robot_state_publisher, subscribers, wait_until

from vinerow.pipeline import PipelineConfig, RowPipeline, error_kind
from vinerow.ros.messages import points_from_cloud

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]

H, W = 120, 160


def wall(rng: np.random.Generator, d_m: float, slope: float, visible: float = 1.0) -> np.ndarray:
    """A wall z = d + slope * x in the optical frame; only the left ``visible`` fraction of the columns seen."""
    x, y = np.meshgrid(np.linspace(-0.35, 0.35, W), np.linspace(-0.5, 0.25, H))
    pts = np.stack([x, y, d_m + slope * x + rng.normal(0.0, 0.002, x.shape)], axis=-1).astype(np.float32)
    pts[:, int(visible * W):] = np.nan
    pts[::11, ::7] = np.nan
    return pts


def ground(rng: np.random.Generator) -> np.ndarray:
    """The ground seen from above (optical y = 0.25 m, down): a plane, but horizontal in base_link."""
    x, z = np.meshgrid(np.linspace(-0.35, 0.35, W), np.linspace(0.2, 0.95, H))
    y = 0.25 + rng.normal(0.0, 0.002, x.shape)
    return np.stack([x, y, z], axis=-1).astype(np.float32)


def frames(rng: np.random.Generator) -> list[np.ndarray]:
    """Walls near and far, straight and turned, with tilted (ground), partial and empty frames between."""
    out: list[np.ndarray] = []
    for i in range(36):
        if i in (7, 8, 21):
            out.append(ground(rng))
        elif i in (12, 27):
            out.append(wall(rng, 0.35, 0.0, visible=0.3))
        elif i == 16:
            out.append(np.full((H, W, 3), np.nan, np.float32))
        else:
            d = (0.31, 0.6, 0.45, 0.2)[(i // 6) % 4]
            out.append(wall(rng, d, (0.0, 0.25, -0.2)[(i // 4) % 3]))
    return out


@pytest.mark.parametrize(("filt", "controller"), [("thesis", "thesis"), ("cv", "tracking")])
def test_ros_nodes_decide_as_row_pipeline_frame_by_frame(ros_node: Any, roscore: str, start_node: Any,
                                                         filt: str, controller: str) -> None:
    rospy = ros_node
    tag = f"{filt}_{controller}"
    start_robot_state_publisher(start_node)
    start_node("plane", f"__name:=plane_{tag}", "_seed:=3")
    # a long ~timeout: a slow machine must not add no-measurement ticks between the frames of this test
    start_node("motion", f"__name:=motion_{tag}", f"_filter:={filt}", f"_controller:={controller}",
               "_timeout:=30.0")
    decisions = Collector(rospy, f"/motion_{tag}/decision", String)
    stats = Collector(rospy, f"/plane_{tag}/stats", String)
    pub = rospy.Publisher("/LatCam/depth/color/points", PointCloud2, queue_size=10)
    wait_until(lambda: f"/plane_{tag}" in subscribers(roscore, "/LatCam/depth/color/points"), 30, "plane node")
    wait_until(lambda: f"/motion_{tag}" in subscribers(roscore, "/wallinfo/LatCam_frame"), 30, "motion node")
    wait_until(lambda: pub.get_num_connections() > 0, 10, "connection to the plane node")
    time.sleep(1.0)  # tf_static reaches both nodes

    direct = RowPipeline(PipelineConfig(filter=filt, controller=controller), np.random.default_rng(3))
    rng = np.random.default_rng(15)
    expected, got = [], []
    for i, points in enumerate(frames(rng)):
        stamp_s = 1000.0 + i / 30.0
        msg = cloud_msg(rospy, points)
        msg.header.stamp = rospy.Time.from_sec(stamp_s)
        pub.publish(msg)  # one frame at a time: the plane node's queue of one never drops one here
        expected.append(direct.process_cloud(points_from_cloud(msg), stamp_s))

        def answered(s: float = stamp_s) -> bool:
            return any(abs(json.loads(m.data)["stamp"] - s) < 1e-6 for m in decisions.take())

        wait_until(answered, 20, f"the decision on frame {i}")
        got.append(next(d for d in (json.loads(m.data) for m in decisions.take())
                        if abs(d["stamp"] - stamp_s) < 1e-6))
    kinds = {error_kind(r.error) for r in expected}
    assert {"", "tilted", "partial"} <= kinds, kinds  # the screening rejected frames of both kinds
    assert len({r.decision for r in expected}) >= (3 if controller == "thesis" else 2)  # tracking: track, slow
    assert len({(r.command.vx_mps, r.command.vy_mps, round(r.command.wz_radps, 4)) for r in expected}) >= 3
    for i, (ros, ref) in enumerate(zip(got, expected, strict=True)):
        where = f"frame {i}: ROS {ros} vs RowPipeline {ref}"
        assert ros["decision"] == str(ref.decision.value), where
        assert (ros["vx"], ros["vy"], ros["wz"]) == pytest.approx(
            (ref.command.vx_mps, ref.command.vy_mps, ref.command.wz_radps), abs=1e-9), where
        assert (ros["distance_m"] is None) == (ref.wall is None), where
        if ref.wall is not None:
            assert ros["distance_m"] == pytest.approx(ref.wall.distance_m, abs=1e-9), where
        if ref.estimate is not None:
            assert ros["filtered_distance_m"] == pytest.approx(ref.estimate.distance_m, abs=1e-9), where
    wait_until(lambda: bool(stats.take()) and sum(json.loads(stats.take()[-1].data)["rejected"].values()) > 0,
               10, "the plane node's counts")
    wait_until(lambda: json.loads(stats.take()[-1].data)["frames"] + json.loads(stats.take()[-1].data)["errors"]
               == len(expected), 10, "the plane node's stats of every frame")
    rejected = json.loads(stats.take()[-1].data)["rejected"]
    want: dict[str, int] = {}
    for r in expected:
        if r.wall is None:
            want[error_kind(r.error)] = want.get(error_kind(r.error), 0) + 1
    assert rejected == want
    for c in (decisions, stats):
        c.close()
    pub.unregister()
