"""Plane-detection node (thesis Appendix B.3, ``distance_node``): the perception and screening of ``RowPipeline``.

Subscribes ``/LatCam/depth/color/points`` (sensor_msgs/PointCloud2, queue
size 1 and a 64 MB socket buffer) and always works on the newest frame: the
subscriber callback only keeps the newest cloud, and a worker thread takes it
(the socket is drained while a frame is being fitted, so no frames wait in
the kernel's buffers; the fit's numba kernels release the GIL).  Each cloud the worker takes goes
through :meth:`vinerow.pipeline.RowPipeline.fit`: the crop,
the RANSAC plane and the pipeline's screening (too few inliers, a plane tilted
more than ``~max_wall_tilt_deg`` from vertical, inliers covering less than
``~min_coverage`` of the view, and any check the pipeline adds), with the
camera-to-base transform looked up in tf2 once per camera frame.  Publishes

* ``/wallinfo/LatCam_frame`` (vinerow/Wall), one message per cloud: the wall
  (header with the cloud's stamp and frame, ``distance`` and
  ``normal_vector`` as B.3 lines 97-103, the normal towards the camera,
  msg/Wall.msg) or, for a frame that gave no usable wall, a no-wall message
  (``normal_vector`` empty, ``distance`` NaN; :func:`~vinerow.ros.messages.no_wall_msg`)
  so that the motion node steps its filter and controller on every frame as
  ``RowPipeline.process_cloud`` does (``~publish_rejected`` false: walls only, as the thesis);
* ``/wallinfo/pc`` (the cropped cloud, B.3 line 78; only while someone
  subscribes, since a 640x480 cloud is 3.7 MB a frame);
* ``~stats`` (std_msgs/String, JSON of :class:`vinerow.ros.stats.FrameStats`)
  and ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, status ``plane_detection``),
  every ``~diagnostics_period`` s: frames, frames without a wall by reason
  (``pipeline.error_kind``), frames the queue dropped, processing time and latency.

Parameters: :data:`PLANE_PARAMS` (private, checked at start; docs/ros.md).
"""

from __future__ import annotations

import contextlib
import json
import socket
import threading
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from vinerow.checks import check_in_range, check_integer
from vinerow.config import BASE_FRAME, CAMERA_FRAME
from vinerow.errors import VinerowError
from vinerow.perception.crop import CropBox, crop_points
from vinerow.perception.plane import PlaneConfig, warm_up
from vinerow.perception.quality import QualityConfig, plane_quality
from vinerow.pipeline import PipelineConfig, RowPipeline, error_kind
from vinerow.records import Plane
from vinerow.ros._node import (
    MountLookup,
    Param,
    RosNode,
    as_bool,
    as_interval,
    as_positive,
    as_seed,
    as_str,
    diagnostics_publisher,
    json_string,
    read_params,
    spin,
    stats_level,
    summary_values,
)
from vinerow.ros.messages import (
    DIAG_OK,
    cloud_from_points,
    diagnostic_array,
    no_wall_msg,
    points_from_cloud,
    stamp_to_s,
    wall_class,
    wall_msg_from_plane,
)
from vinerow.ros.stats import FrameStats
from vinerow.ros.topics import CLOUD as TOPIC_CLOUD
from vinerow.ros.topics import CROPPED as TOPIC_CROPPED
from vinerow.ros.topics import WALL as TOPIC_WALL

_PIPE = PipelineConfig()
_CROP = CropBox()

PLANE_PARAMS = (
    Param("threshold", _PIPE.plane.threshold_m, as_positive, "RANSAC inlier distance, m (B.3 line 35)"),
    Param("crop_z", list(_CROP.z_m), as_interval, "crop box along the optical axis, m (B.3 lines 59-60)"),
    Param("crop_y", list(_CROP.y_m), as_interval, "crop box along optical y (down), m (B.3 lines 61-62)"),
    Param("no_crop", False, as_bool, "fit the whole cloud"),
    Param("seed", 0, as_seed, "RANSAC random seed"),
    Param("min_inliers", _PIPE.min_inliers, lambda v, n: check_integer(v, n, minimum=3),
          "PipelineConfig.min_inliers"),
    Param("max_wall_tilt_deg", _PIPE.max_wall_tilt_deg,
          lambda v, n: check_in_range(v, n, 0.0, 90.0, low_open=True), "PipelineConfig.max_wall_tilt_deg"),
    Param("min_coverage", _PIPE.min_coverage, lambda v, n: check_in_range(v, n, 0.0, 1.0),
          "PipelineConfig.min_coverage (0: off)"),
    Param("publish_cropped", True, as_bool, "publish /wallinfo/pc while subscribed"),
    Param("publish_rejected", True, as_bool, "publish a no-wall message for frames without a wall"),
    Param("frame_id", CAMERA_FRAME, as_str, "camera frame of clouds whose header has none"),
    Param("base_frame", BASE_FRAME, as_str, "the robot frame the screening works in (tf)"),
    Param("diagnostics_period", 1.0, as_positive, "s between ~stats and /diagnostics messages"),
)


def warm_up_quality() -> None:
    """Load the view-coverage kernel before the first frame (the pipeline's screening runs it on every wall)."""
    cloud = np.zeros((2, 2, 3), dtype=np.float32)
    plane_quality(cloud, Plane(normal=np.array([0.0, 0.0, -1.0]), offset_m=1.0, inliers=4, points=4, rms_m=0.0),
                  None, QualityConfig(up_camera=(0.0, -1.0, 0.0)))


def pipeline_config_from_params(p: dict[str, Any]) -> PipelineConfig:
    """The perception and screening settings of the plane node's parameters (ConfigError if they clash)."""
    crop = None if p["no_crop"] else CropBox(z_m=p["crop_z"], y_m=p["crop_y"])
    return replace(_PIPE, plane=PlaneConfig(threshold_m=p["threshold"], crop=crop), min_inliers=p["min_inliers"],
                   max_wall_tilt_deg=p["max_wall_tilt_deg"], min_coverage=p["min_coverage"] or None)


def limit_receive_buffers(sub: Any, frame_bytes: int, done: set[int]) -> None:
    """Cap the kernel receive buffer of each connection of ``sub`` near one frame.

    Linux grows a TCP receive buffer up to ``net.ipv4.tcp_rmem`` (32 MB here: 8 clouds of 640x480); a
    node slower than its camera would then read frames that waited there, however short rospy's queue.
    With the buffer near one frame the sender's queue of one drops the old frames instead.
    """
    for conn in list(getattr(sub.impl, "connections", ())):
        sock = getattr(conn, "socket", None)
        if sock is None or id(conn) in done:
            continue
        with contextlib.suppress(OSError):  # not a TCP socket (another transport): leave it
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, max(frame_bytes, 1 << 16))
        done.add(id(conn))


class PlaneNode(RosNode):
    def __init__(self, rospy: Any) -> None:
        from sensor_msgs.msg import PointCloud2
        from std_msgs.msg import String

        super().__init__(rospy)
        p = read_params(rospy, PLANE_PARAMS)
        self.config = pipeline_config_from_params(p)
        RowPipeline(self.config)  # every setting checked before the node subscribes
        self.rng = np.random.default_rng(p["seed"])
        self.frame_id, self.publish_cropped = p["frame_id"], p["publish_cropped"]
        self.publish_rejected = p["publish_rejected"]
        self.mounts = MountLookup(rospy, p["base_frame"])
        self.pipelines: dict[str, RowPipeline] = {}  # one per camera frame: its mount from tf
        self.stats = FrameStats()
        self.stats_lock = threading.Lock()  # the worker adds, the timer summarises
        self._reported = 0  # frames + errors at the last diagnostics message
        warm_up(np.float32)
        warm_up_quality()
        self.wall_pub = rospy.Publisher(TOPIC_WALL, wall_class(), queue_size=10)
        self.pc_pub = rospy.Publisher(TOPIC_CROPPED, PointCloud2, queue_size=1)
        self.stats_pub = rospy.Publisher("~stats", String, queue_size=1, latch=True)
        self.diag_pub = diagnostics_publisher(rospy)
        self._newest: Any = None  # the newest cloud not yet taken by the worker
        self._ready = threading.Condition()
        self._limited: set[int] = set()  # connections whose kernel receive buffer is capped
        self.worker = threading.Thread(target=self.work, name="plane_fit", daemon=True)
        self.worker.start()
        rospy.on_shutdown(self.wake)
        self.sub = rospy.Subscriber(TOPIC_CLOUD, PointCloud2, self.on_message, queue_size=1, buff_size=1 << 26,
                                    tcp_nodelay=True)
        self.timer = rospy.Timer(rospy.Duration(p["diagnostics_period"]), self.on_timer)

    def pipeline_for(self, frame_id: str) -> RowPipeline:
        """The pipeline of clouds in ``frame_id`` (all share the node's random generator)."""
        if frame_id not in self.pipelines:
            mount = self.mounts(frame_id)
            self.pipelines[frame_id] = RowPipeline(replace(self.config, mount=mount), self.rng)
        return self.pipelines[frame_id]

    def on_message(self, msg: Any) -> None:
        """Keep the newest cloud (an older one not yet taken is dropped: it shows as a seq gap)."""
        limit_receive_buffers(self.sub, len(msg.data), self._limited)
        with self._ready:
            self._newest = msg
            self._ready.notify()

    def wake(self) -> None:
        with self._ready:
            self._ready.notify_all()

    def work(self) -> None:
        while not self.rospy.is_shutdown():
            with self._ready:
                self._ready.wait_for(lambda: self._newest is not None or self.rospy.is_shutdown(), timeout=1.0)
                msg, self._newest = self._newest, None
            if msg is not None and not self.rospy.is_shutdown():
                try:
                    self.on_cloud(msg)
                except Exception as exc:  # as rospy does for a callback: log it, keep the node (and the worker) up
                    self.warn("bug", f"cloud {msg.header.seq}: {type(exc).__name__}: {exc}")

    def on_cloud(self, msg: Any) -> None:
        """One cloud through the pipeline's perception and screening; its wall or no-wall message published."""
        t0 = time.perf_counter()
        seq = int(msg.header.seq)
        frame_id = (msg.header.frame_id or self.frame_id).lstrip("/")
        try:
            points = points_from_cloud(msg)
        except VinerowError as exc:
            self.reject(msg, frame_id, t0, f"{type(exc).__name__}: {exc}")
            return
        try:
            pipeline = self.pipeline_for(frame_id)
        except VinerowError as exc:  # no screening without the mount: the frame gives no wall
            self.reject(msg, frame_id, t0, str(exc), kind="no_transform")
            return
        plane, wall, error = pipeline.fit(points, stamp_to_s(msg.header.stamp))
        if self.publish_cropped and self.pc_pub.get_num_connections() > 0:  # lazy: 3.7 MB a frame at 640x480
            self.pc_pub.publish(cloud_from_points(crop_points(points, self.config.plane.crop), msg.header.stamp,
                                                  frame_id))
        if plane is None or wall is None:
            self.reject(msg, frame_id, t0, error)
            return
        self.wall_pub.publish(wall_msg_from_plane(plane, msg.header.stamp, frame_id))
        latency_s = self.rospy.get_time() - stamp_to_s(msg.header.stamp)
        with self.stats_lock:
            self.stats.add(time.perf_counter() - t0, latency_s, seq)

    def reject(self, msg: Any, frame_id: str, t0: float, error: str, kind: str = "") -> None:
        """A cloud without a usable wall: counted by kind, logged (throttled), a no-wall message published."""
        kind = kind or error_kind(error)
        self.warn(kind, f"cloud {msg.header.seq}: no wall ({error})")
        if self.publish_rejected:
            self.wall_pub.publish(no_wall_msg(msg.header.stamp, frame_id))
        latency_s = self.rospy.get_time() - stamp_to_s(msg.header.stamp)
        with self.stats_lock:
            self.stats.add(time.perf_counter() - t0, latency_s, int(msg.header.seq), reject=kind, text=error)

    def on_timer(self, _event: Any) -> None:
        with self.stats_lock:
            summary = self.stats.summary()
        self.stats_pub.publish(json_string(self.rospy, summary))
        self.rospy.logdebug(json.dumps(summary))
        level, text = stats_level(summary, self._reported, "clouds") or (
            DIAG_OK, f"{summary['frames']} walls, {summary['errors']} frames without")
        self._reported = summary["frames"] + summary["errors"]
        self.diag_pub.publish(diagnostic_array(self.rospy.Time.now(), self.rospy.get_name().lstrip("/"), level,
                                               text, summary_values(summary)))


def main(argv: Sequence[str] | None = None) -> int:
    return spin("plane_detection", PlaneNode, argv)
