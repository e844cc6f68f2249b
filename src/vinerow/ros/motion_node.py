"""Motion-control node (thesis Appendix B.4, node ``cmd_vel``).

Subscribes the wall message ``/wallinfo/LatCam_frame``, looks the camera
frame up in tf2 (``base_link`` <- ``LatCam_depth_optical_frame``, published
from the URDF by robot_state_publisher, B.4 line 184), turns the wall into
base_link (:func:`vinerow.geometry.wall_from_plane`) and runs the filter and
controller of :class:`vinerow.pipeline.RowPipeline`.  Publishes

* ``cmd_vel`` (geometry_msgs/Twist, B.4 line 175);
* ``wallinfo/base_frame/point`` (PointStamped) and ``wallinfo/base_frame/polygon``
  (PolygonStamped) for RViz (B.4 lines 72-97);
* ``~decision`` (std_msgs/String, JSON: decision, reason, distances, stamp).

When no wall arrives for ``~timeout`` s (default 0.3), a 10 Hz timer tells
the pipeline "no measurement" so the controller slows and stops (the thesis
kept the last command forever).  Parameters: ``~filter`` ("thesis", "cv",
"none"; default thesis), ``~controller`` ("thesis", "tracking"; default
thesis), ``~base_frame``, ``~camera_frame`` (used when a wall has no frame).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from vinerow.config import BASE_FRAME, CAMERA_FRAME
from vinerow.errors import VinerowError
from vinerow.geometry import Transform, wall_from_plane
from vinerow.pipeline import PipelineConfig, RowPipeline
from vinerow.ros._node import RosNode, param, spin
from vinerow.ros.messages import (
    plane_from_wall_msg,
    polygon_points,
    stamp_to_s,
    transform_from_msg,
    twist_from_command,
    wall_class,
)
from vinerow.ros.topics import PLANNER_CMD_VEL as TOPIC_CMD_VEL
from vinerow.ros.topics import WALL as TOPIC_WALL
from vinerow.ros.topics import WALL_POINT as TOPIC_POINT
from vinerow.ros.topics import WALL_POLYGON as TOPIC_POLYGON


class MotionNode(RosNode):
    def __init__(self, rospy: Any) -> None:
        import tf2_ros
        from geometry_msgs.msg import PointStamped, PolygonStamped, Twist
        from std_msgs.msg import String

        super().__init__(rospy)
        self.base_frame = param(rospy, "base_frame", BASE_FRAME)
        self.camera_frame = param(rospy, "camera_frame", CAMERA_FRAME)
        self.timeout_s = param(rospy, "timeout", 0.3)
        config = PipelineConfig(filter=param(rospy, "filter", "thesis"),
                                controller=param(rospy, "controller", "thesis"))
        self.pipeline = RowPipeline(config, np.random.default_rng(param(rospy, "seed", 0)))
        self.tf_buffer = tf2_ros.Buffer()
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.camera_to_base: dict[str, Transform] = {}
        self.last_wall_receive_s = -math.inf
        self.last_stamp_s = -math.inf
        self.stamp_offset_s = 0.0  # wall header stamps minus receive time (camera clock vs ROS clock)
        self.cmd_pub = rospy.Publisher(TOPIC_CMD_VEL, Twist, queue_size=1)
        self.point_pub = rospy.Publisher(TOPIC_POINT, PointStamped, queue_size=1)
        self.poly_pub = rospy.Publisher(TOPIC_POLYGON, PolygonStamped, queue_size=1)
        self.decision_pub = rospy.Publisher("~decision", String, queue_size=10)
        self.PointStamped, self.PolygonStamped, self.String = PointStamped, PolygonStamped, String
        self.sub = rospy.Subscriber(TOPIC_WALL, wall_class(), self.on_wall, queue_size=10)
        self.timer = rospy.Timer(rospy.Duration(0.1), self.on_timer)

    def lookup(self, frame_id: str) -> Transform:
        """camera -> base_link from tf2 (cached: the mount is static)."""
        import tf2_ros

        if frame_id not in self.camera_to_base:
            try:
                msg = self.tf_buffer.lookup_transform(self.base_frame, frame_id, self.rospy.Time(0),
                                                      self.rospy.Duration(0.05))
            except (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException) as exc:
                raise VinerowError(f"no transform {frame_id} -> {self.base_frame} in tf yet ({exc})") from None
            self.camera_to_base[frame_id] = Transform.from_translation_quaternion(*transform_from_msg(msg))
        return self.camera_to_base[frame_id]

    def on_wall(self, msg: Any) -> None:
        now_s = self.rospy.get_time()
        try:
            stamp_s = stamp_to_s(msg.header.stamp)
            plane = plane_from_wall_msg(msg)
            wall = wall_from_plane(plane, self.lookup(msg.header.frame_id.lstrip("/") or self.camera_frame), stamp_s)
            if stamp_s <= self.last_stamp_s:
                raise VinerowError(f"wall stamp {stamp_s} not after the last one {self.last_stamp_s}")
            result = self.pipeline.process_wall(wall, stamp_s)
        except VinerowError as exc:
            self.warn(type(exc).__name__, f"wall message dropped: {exc}")
            return
        self.last_wall_receive_s, self.last_stamp_s, self.stamp_offset_s = now_s, stamp_s, stamp_s - now_s
        self.publish(result, msg.header.stamp)

    def on_timer(self, _event: Any) -> None:
        now_s = self.rospy.get_time()
        if now_s - self.last_wall_receive_s <= self.timeout_s:
            return
        stamp_s = now_s + self.stamp_offset_s
        if stamp_s <= self.last_stamp_s:
            return
        try:
            result = self.pipeline.process_wall(None, stamp_s)
        except VinerowError as exc:
            self.warn(type(exc).__name__, f"no-wall tick failed: {exc}")
            return
        self.last_stamp_s = stamp_s
        self.publish(result, self.rospy.Time.now())

    def publish(self, result: Any, stamp: Any) -> None:
        from geometry_msgs.msg import Point, Point32

        self.cmd_pub.publish(twist_from_command(result.command))
        wall = result.wall
        if wall is not None:
            pt = self.PointStamped()
            pt.header.stamp, pt.header.frame_id = stamp, self.base_frame
            pt.point = Point(*(float(v) for v in wall.point_base))
            self.point_pub.publish(pt)
            poly = self.PolygonStamped()
            poly.header.stamp, poly.header.frame_id = stamp, self.base_frame
            poly.polygon.points = [Point32(*q) for q in polygon_points(wall)]
            self.poly_pub.publish(poly)
        est = result.estimate
        self.decision_pub.publish(self.String(data=json.dumps({
            "stamp": result.stamp_s,
            "decision": str(result.decision.value),
            "reason": result.reason,
            "error": result.error,
            "distance_m": None if wall is None else wall.distance_m,
            "thesis_distance_m": None if wall is None else wall.thesis_distance_m,
            "nx": None if wall is None else wall.nx,
            "heading_deg": None if wall is None else wall.heading_deg,
            "filtered_distance_m": None if est is None else est.distance_m,
            "vx": result.command.vx_mps, "vy": result.command.vy_mps, "wz": result.command.wz_radps,
        })))


def main(argv: Sequence[str] | None = None) -> int:
    return spin("motion_control", MotionNode, argv)
