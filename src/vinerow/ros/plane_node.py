"""Plane-detection node (thesis Appendix B.3, ``distance_node``).

Subscribes ``/LatCam/depth/color/points`` (sensor_msgs/PointCloud2, queue
size 1 and a large socket buffer, so it always works on the newest frame),
crops the cloud to the thesis box, fits the wall plane and publishes

* ``/wallinfo/LatCam_frame`` (vinerow/Wall: header with the cloud's stamp and
  frame, ``distance`` and ``normal_vector`` as B.3 lines 97-103, in vinerow's
  plane convention: the normal towards the camera, msg/Wall.msg);
* ``/wallinfo/pc`` (the cropped cloud, B.3 line 78; only while someone
  subscribes, since a 640x480 cloud is 3.7 MB a frame);
* ``~stats`` (std_msgs/String, JSON of :class:`vinerow.ros.stats.FrameStats`,
  once a second): per-frame processing time and latency.

Parameters (private, thesis defaults): ``~threshold`` 0.01 m, ``~crop_z``
[0.1, 1.0], ``~crop_y`` [-0.6, 0.3], ``~no_crop`` false, ``~seed`` 0,
``~publish_cropped`` true, ``~frame_id`` (used when the cloud has none),
``~min_inliers`` (``PipelineConfig.min_inliers``, 200: the wall message
carries no inlier count, so the pipeline's check is made here).  A cloud
without x/y/z fields, an empty cloud or one without a plane is logged
(throttled) and dropped.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from vinerow.config import CAMERA_FRAME
from vinerow.errors import PlaneNotFound, VinerowError
from vinerow.perception.crop import CropBox, crop_points
from vinerow.perception.plane import PlaneConfig, fit_plane, warm_up
from vinerow.pipeline import PipelineConfig
from vinerow.ros._node import RosNode, json_string, param, spin
from vinerow.ros.messages import cloud_from_points, points_from_cloud, stamp_to_s, wall_class, wall_msg_from_plane
from vinerow.ros.stats import FrameStats
from vinerow.ros.topics import CLOUD as TOPIC_CLOUD
from vinerow.ros.topics import CROPPED as TOPIC_CROPPED
from vinerow.ros.topics import WALL as TOPIC_WALL


def plane_config_from_params(rospy: Any) -> PlaneConfig:
    default = CropBox()
    crop: CropBox | None = None
    if not param(rospy, "no_crop", False):
        z = param(rospy, "crop_z", list(default.z_m))
        y = param(rospy, "crop_y", list(default.y_m))
        crop = CropBox(z_m=(float(z[0]), float(z[1])), y_m=(float(y[0]), float(y[1])))
    return PlaneConfig(threshold_m=param(rospy, "threshold", 0.01), crop=crop)


class PlaneNode(RosNode):
    def __init__(self, rospy: Any) -> None:
        from sensor_msgs.msg import PointCloud2
        from std_msgs.msg import String

        super().__init__(rospy)
        self.config = plane_config_from_params(rospy)
        self.rng = np.random.default_rng(param(rospy, "seed", 0))
        self.frame_id = param(rospy, "frame_id", CAMERA_FRAME)
        self.publish_cropped = param(rospy, "publish_cropped", True)
        self.min_inliers = param(rospy, "min_inliers", PipelineConfig().min_inliers)
        self.stats = FrameStats()
        warm_up(np.float32)
        self.wall_pub = rospy.Publisher(TOPIC_WALL, wall_class(), queue_size=10)
        self.pc_pub = rospy.Publisher(TOPIC_CROPPED, PointCloud2, queue_size=1)
        self.stats_pub = rospy.Publisher("~stats", String, queue_size=1, latch=True)
        self.sub = rospy.Subscriber(TOPIC_CLOUD, PointCloud2, self.on_cloud, queue_size=1, buff_size=1 << 26,
                                    tcp_nodelay=True)
        self.timer = rospy.Timer(rospy.Duration(1.0), self.on_timer)

    def on_cloud(self, msg: Any) -> None:
        t0 = time.perf_counter()
        seq = int(msg.header.seq)
        try:
            points = points_from_cloud(msg)
            plane = fit_plane(points, self.config, self.rng)
            if plane.inliers < self.min_inliers:
                raise PlaneNotFound(f"plane has {plane.inliers} inliers < ~min_inliers {self.min_inliers}")
        except VinerowError as exc:
            self.stats.error(f"{type(exc).__name__}: {exc}", seq)
            self.warn(type(exc).__name__, f"cloud {seq} dropped: {exc}")
            return
        frame_id = msg.header.frame_id or self.frame_id
        self.wall_pub.publish(wall_msg_from_plane(plane, msg.header.stamp, frame_id))
        if self.publish_cropped and self.pc_pub.get_num_connections() > 0:  # lazy: 3.7 MB a frame at 640x480
            self.pc_pub.publish(cloud_from_points(crop_points(points, self.config.crop), msg.header.stamp, frame_id))
        latency_s = self.rospy.get_time() - stamp_to_s(msg.header.stamp)
        self.stats.add(time.perf_counter() - t0, latency_s, seq)

    def on_timer(self, _event: Any) -> None:
        summary = self.stats.summary()
        self.stats_pub.publish(json_string(self.rospy, summary))
        self.rospy.logdebug(json.dumps(summary))


def main(argv: Sequence[str] | None = None) -> int:
    return spin("plane_detection", PlaneNode, argv)
