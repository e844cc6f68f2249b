"""Motion-control node (thesis Appendix B.4, node ``cmd_vel``): the filter and controller of ``RowPipeline``.

Subscribes the wall message ``/wallinfo/LatCam_frame`` (one per camera frame
from the plane node: a wall, or a no-wall message for a frame whose plane the
pipeline rejected), looks the camera frame up in tf2 (``base_link`` <-
camera, once per frame id), turns the wall into base_link
(:func:`vinerow.geometry.wall_from_plane`) and calls
:meth:`vinerow.pipeline.RowPipeline.process_wall` with it (or None), with the
filter and the controller built by name from ``pipeline.FILTERS`` and
``pipeline.CONTROLLERS`` (``~filter``, ``~controller``; a controller that
follows a map gets its :class:`~vinerow.control.rows.MissionConfig` from the
``~plan`` file, :func:`mission_from_plan`).  Every wall newer than the last
one used is accepted; older ones are counted and dropped.  Publishes

* ``cmd_vel`` (geometry_msgs/Twist, B.4 line 175);
* ``wallinfo/base_frame/point`` (PointStamped) and ``wallinfo/base_frame/polygon``
  (PolygonStamped) for RViz (B.4 lines 72-97);
* ``wallinfo/base_frame/markers`` (visualization_msgs/MarkerArray): the wall
  plane and the line the controller wants base_link on (``d_des`` from the wall);
* ``~decision`` (std_msgs/String, JSON: decision, reason, distances, command, stamp);
* ``/diagnostics`` (status ``motion_control``) every ``~diagnostics_period`` s:
  decision latency (publish time minus the camera frame's stamp), walls dropped,
  filter state, decision, stop cause (the safety state), mission phase, steering mode.

When no wall arrives for ``~timeout`` s (default 0.3), a 10 Hz timer tells
the pipeline "no measurement" so the controller slows and stops (the thesis
kept the last command forever).  These ticks stand in for missing frames only:
the pipeline is saved before the first one, and the next real frame is
processed by that saved pipeline, so a late wall is never refused because of a
tick and the decisions are those ``RowPipeline`` makes on the same frames.

Parameters: :data:`MOTION_PARAMS` (private, checked at start; docs/ros.md).
"""

from __future__ import annotations

import copy
import json
import math
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from vinerow.config import BASE_FRAME, CAMERA_FRAME
from vinerow.control.rows import MissionConfig
from vinerow.errors import ConfigError, VinerowError
from vinerow.geometry import Transform, wall_from_plane
from vinerow.pipeline import CONTROLLERS, FILTERS, FrameResult, PipelineConfig, RowPipeline, error_kind
from vinerow.records import ControllerName, Decision, Pose2D, WallMeasurement
from vinerow.ros._node import (
    MountLookup,
    Param,
    RosNode,
    as_bool,
    as_positive,
    as_seed,
    as_str,
    diagnostics_publisher,
    read_params,
    spin,
    stats_level,
    summary_values,
)
from vinerow.ros.messages import (
    DIAG_OK,
    DIAG_WARN,
    diagnostic_array,
    is_no_wall,
    plane_from_wall_msg,
    polygon_points,
    stamp_to_s,
    twist_from_command,
    wall_class,
    wall_markers,
)
from vinerow.ros.stats import FrameStats
from vinerow.ros.topics import MARKERS as TOPIC_MARKERS
from vinerow.ros.topics import ODOM as TOPIC_ODOM
from vinerow.ros.topics import PLANNER_CMD_VEL as TOPIC_CMD_VEL
from vinerow.ros.topics import STATE as TOPIC_STATE
from vinerow.ros.topics import WALL as TOPIC_WALL
from vinerow.ros.topics import WALL_POINT as TOPIC_POINT
from vinerow.ros.topics import WALL_POLYGON as TOPIC_POLYGON

_PIPE = PipelineConfig()

MOTION_PARAMS = (
    Param("filter", str(_PIPE.filter), lambda v, n: FILTERS.check(as_str(v, n), n), "a name in pipeline.FILTERS"),
    Param("controller", str(_PIPE.controller), lambda v, n: CONTROLLERS.check(as_str(v, n), n),
          "a name in pipeline.CONTROLLERS"),
    Param("plan", "", as_str, "block plan file, for a controller that follows a map (mission)"),
    Param("timeout", 0.3, as_positive, "s without a wall before the no-measurement ticks start"),
    Param("base_frame", BASE_FRAME, as_str, "the robot frame (tf)"),
    Param("camera_frame", CAMERA_FRAME, as_str, "camera frame of walls whose header has none"),
    Param("seed", 0, as_seed, "the pipeline's random seed"),
    Param("use_odom", True, as_bool, "hand the newest /robo_explorer/odom pose to the filter and controller"),
    Param("diagnostics_period", 1.0, as_positive, "s between /diagnostics messages"),
)


def mission_from_plan(path: str) -> MissionConfig:
    """The mission of a block plan file (``~plan``): where block plans plug into the ROS path."""
    raise ConfigError(f"~plan {path!r}: block plan files cannot be read here yet (the mission needs a map)")


def pipeline_config_from_params(p: dict[str, Any]) -> PipelineConfig:
    """The filter and controller of the motion node's parameters; ConfigError if they do not fit together."""
    mission = mission_from_plan(p["plan"]) if p["plan"] else None
    if CONTROLLERS.needs_map(p["controller"]) and mission is None:
        raise ConfigError(f"~controller {p['controller']!r} follows a map: give it with ~plan (a block plan file)")
    return PipelineConfig(filter=p["filter"], controller=p["controller"], mission=mission)


def desired_distance_m(config: PipelineConfig) -> float:
    """The wall distance the configured controller steers base_link to (``d_des``)."""
    if config.controller == ControllerName.THESIS:
        return config.thesis_controller.d_des_m
    if config.mission is not None and CONTROLLERS.needs_map(config.controller):
        return config.mission.tracking.d_des_m
    return config.tracking.d_des_m


def pose_from_odometry(msg: Any) -> Pose2D:
    """The planar pose (x, y, yaw) of a nav_msgs/Odometry."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    return Pose2D(float(p.x), float(p.y), yaw)


class MotionNode(RosNode):
    def __init__(self, rospy: Any) -> None:
        from geometry_msgs.msg import PointStamped, PolygonStamped, Twist
        from nav_msgs.msg import Odometry
        from std_msgs.msg import String
        from visualization_msgs.msg import MarkerArray  # type: ignore[import-untyped]

        super().__init__(rospy)
        p = read_params(rospy, MOTION_PARAMS)
        config = pipeline_config_from_params(p)
        self.pipeline = RowPipeline(config, np.random.default_rng(p["seed"]))
        self.desired_m = desired_distance_m(config)
        self.base_frame, self.camera_frame, self.timeout_s = p["base_frame"], p["camera_frame"], p["timeout"]
        self.mounts = MountLookup(rospy, self.base_frame)
        self.transforms: dict[str, Transform] = {}
        self.lock = threading.Lock()  # wall callbacks and timers run in different threads
        self.before_ticks: RowPipeline | None = None  # the pipeline as the last real frame left it
        self.last_frame_s = -math.inf  # stamp of the last camera frame used
        self.last_tick_s = -math.inf
        self.last_receive_s = -math.inf
        self.stamp_offset_s = 0.0  # frame stamps minus receive time (camera clock vs ROS clock)
        self.pose: Pose2D | None = None
        self.steering_mode = ""
        self.stats = FrameStats()  # latency: decision published minus the frame's stamp
        self.counts = {"walls_too_old": 0, "walls_bad": 0, "ticks": 0}
        self.last: FrameResult | None = None
        self._reported = 0
        self.cmd_pub = rospy.Publisher(TOPIC_CMD_VEL, Twist, queue_size=1)
        self.point_pub = rospy.Publisher(TOPIC_POINT, PointStamped, queue_size=1)
        self.poly_pub = rospy.Publisher(TOPIC_POLYGON, PolygonStamped, queue_size=1)
        self.marker_pub = rospy.Publisher(TOPIC_MARKERS, MarkerArray, queue_size=1)
        self.decision_pub = rospy.Publisher("~decision", String, queue_size=10)
        self.diag_pub = diagnostics_publisher(rospy)
        self.PointStamped, self.PolygonStamped, self.String = PointStamped, PolygonStamped, String
        self.sub = rospy.Subscriber(TOPIC_WALL, wall_class(), self.on_wall, queue_size=30, tcp_nodelay=True)
        rospy.Subscriber(TOPIC_STATE, String, self.on_state, queue_size=1)
        if p["use_odom"]:
            rospy.Subscriber(TOPIC_ODOM, Odometry, self.on_odom, queue_size=1)
        self.timer = rospy.Timer(rospy.Duration(0.1), self.on_timer)
        self.diag_timer = rospy.Timer(rospy.Duration(p["diagnostics_period"]), self.on_diagnostics)

    def on_state(self, msg: Any) -> None:
        self.steering_mode = str(msg.data)

    def on_odom(self, msg: Any) -> None:
        self.pose = pose_from_odometry(msg)

    def wall_of(self, msg: Any, stamp_s: float) -> WallMeasurement | None:
        """The wall in base_link of a wall message, None for a no-wall message; InputError if malformed."""
        if is_no_wall(msg):
            return None
        plane = plane_from_wall_msg(msg)
        frame_id = msg.header.frame_id.lstrip("/") or self.camera_frame
        if frame_id not in self.transforms:
            self.transforms[frame_id] = Transform.from_mount(self.mounts(frame_id))
        return wall_from_plane(plane, self.transforms[frame_id], stamp_s)

    def on_wall(self, msg: Any) -> None:
        t0 = time.perf_counter()
        stamp_s = stamp_to_s(msg.header.stamp)
        with self.lock:
            if stamp_s <= self.last_frame_s:
                self.counts["walls_too_old"] += 1
                self.warn("old", f"wall message dropped: stamp {stamp_s:.3f} not after the last wall used "
                                 f"{self.last_frame_s:.3f}")
                return
            try:
                wall = self.wall_of(msg, stamp_s)
            except VinerowError as exc:
                self.counts["walls_bad"] += 1
                self.warn(type(exc).__name__, f"wall message dropped: {exc}")
                return
            if self.before_ticks is not None:  # ticks stood in for missing frames: this frame replaces them
                self.pipeline, self.before_ticks = self.before_ticks, None
            result = self.pipeline.process_wall(wall, stamp_s, pose=self.pose)
            now_s = self.rospy.get_time()
            self.last_frame_s, self.last_receive_s, self.stamp_offset_s = stamp_s, now_s, stamp_s - now_s
            latency_s = self.publish(result, msg.header.stamp, stamp_s)
            self.stats.add(time.perf_counter() - t0, latency_s, int(msg.header.seq),
                           reject=error_kind(result.error), text=result.error)

    def on_timer(self, _event: Any) -> None:
        if self.rospy.is_shutdown():  # the publishers are closed
            return
        with self.lock:
            now_s = self.rospy.get_time()
            if now_s - self.last_receive_s <= self.timeout_s:
                return
            stamp_s = now_s + self.stamp_offset_s
            if stamp_s <= max(self.last_frame_s, self.last_tick_s):
                return
            if self.before_ticks is None:
                self.before_ticks = copy.deepcopy(self.pipeline)
            try:
                result = self.pipeline.process_wall(None, stamp_s, pose=self.pose)
            except VinerowError as exc:
                self.warn(type(exc).__name__, f"no-wall tick failed: {exc}")
                return
            self.last_tick_s = stamp_s
            self.counts["ticks"] += 1
            self.publish(result, self.rospy.Time.now())  # a tick: no camera frame, no latency

    def publish(self, result: FrameResult, stamp: Any, frame_s: float | None = None) -> float:
        """Command, wall, markers and decision of ``result``; the latency (s) of the command after ``frame_s``
        (NaN for a tick, which has no camera frame)."""
        from geometry_msgs.msg import Point, Point32

        self.last = result
        self.cmd_pub.publish(twist_from_command(result.command))
        latency_s = math.nan if frame_s is None else self.rospy.get_time() - frame_s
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
        if self.marker_pub.get_num_connections() > 0:
            self.marker_pub.publish(wall_markers(wall, self.desired_m, stamp, self.base_frame))
        self.decision_pub.publish(self.String(data=json.dumps(decision_record(result, latency_s))))
        return latency_s

    def on_diagnostics(self, _event: Any) -> None:
        with self.lock:
            summary = self.stats.summary()
            values = summary_values({**summary, **self.counts, **state_values(self.last)})
        values["steering_mode"] = self.steering_mode or "unknown"
        values["filter"], values["controller"] = str(self.pipeline.config.filter), str(self.pipeline.config.controller)
        stopped = self.last is not None and self.last.decision is Decision.STOP
        level, text = stats_level(summary, self._reported, "walls") or (
            (DIAG_WARN, f"stopped: {values['safety']}") if stopped else (DIAG_OK, values["decision"]))
        self._reported = summary["frames"] + summary["errors"]
        self.diag_pub.publish(diagnostic_array(self.rospy.Time.now(), self.rospy.get_name().lstrip("/"), level,
                                               text, values))


def decision_record(result: FrameResult, latency_s: float = math.nan) -> dict[str, Any]:
    """The ``~decision`` JSON of one frame's result (``latency_ms``: command published after the frame's stamp)."""
    wall, est = result.wall, result.estimate
    return {
        "stamp": result.stamp_s,
        "latency_ms": 1e3 * latency_s if math.isfinite(latency_s) else None,
        "decision": str(result.decision.value),
        "reason": result.reason,
        "error": result.error,
        "cause": None if result.cause is None else str(result.cause),
        "phase": str(result.phase),
        "distance_m": None if wall is None else wall.distance_m,
        "thesis_distance_m": None if wall is None else wall.thesis_distance_m,
        "nx": None if wall is None else wall.nx,
        "heading_deg": None if wall is None else wall.heading_deg,
        "filtered_distance_m": None if est is None else est.distance_m,
        # the rest of the filter state, so that `vinerow replay --initial-state bag` starts where the robot was
        "filtered_heading_deg": None if est is None else est.heading_deg,
        "filtered_distance_rate_mps": None if est is None else est.distance_rate_mps,
        "filtered_heading_rate_degps": None if est is None else est.heading_rate_degps,
        "vx": result.command.vx_mps, "vy": result.command.vy_mps, "wz": result.command.wz_radps,
    }


def state_values(result: FrameResult | None) -> dict[str, Any]:
    """Filter state, decision, safety state (stop cause) and mission phase of the last result, for diagnostics."""
    if result is None:
        return {"decision": "none yet", "safety": "no frame yet", "mission_phase": "", "filter_distance_m": "",
                "filter_heading_deg": "", "filter_measured": ""}
    est = result.estimate
    return {
        "decision": str(result.decision.value),
        "reason": result.reason,
        "safety": str(result.cause) if result.cause is not None else "ok",
        "mission_phase": str(result.phase) or "none",
        "row_side": "" if result.row_side is None else result.row_side,
        "filter_distance_m": "" if est is None else est.distance_m,
        "filter_heading_deg": "" if est is None else est.heading_deg,
        "filter_measured": "" if est is None else est.measured,
    }


def main(argv: Sequence[str] | None = None) -> int:
    return spin("motion_control", MotionNode, argv)
