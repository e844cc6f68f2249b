"""Run the row-following pipeline over a recorded bag, without ROS.

:func:`replay_bag` reads the PointCloud2 frames of a ROS 1 or ROS 2 bag
(:mod:`vinerow.io.bags`), feeds each to a
:class:`vinerow.pipeline.RowPipeline` (crop, plane fit, wall in base_link,
filter, controller) and collects one :class:`ReplayFrame` per frame.  The
result explains itself: planes found but rejected are counted by reason
(:data:`REJECTIONS`), and when the bag holds the robot's own decisions and
commands (:mod:`vinerow.io.recorded`) the replayed ones are compared with
them; the filter can start from the robot's first recorded estimate.
:func:`write_outputs` then writes

* ``frames.csv``: per frame the stamp, raw and filtered distance and angle,
  the decision and the command;
* ``fig_4_7.png``: the thesis Fig. 4.7, measured and filtered angle and
  distance over time (plus the decisions);
* ``replay.mcap``: a ROS 2 MCAP file (cdr, with embedded message
  definitions, so Foxglove opens it): tf, the decimated clouds and the plane
  marker for the 3D panel, and the plane, the raw and filtered values, the
  decisions and the commands on their own topics (:data:`MCAP_TOPICS`).
"""

from __future__ import annotations

import csv
import math
import queue
import shutil
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from vinerow.checks import check_choice, check_integer
from vinerow.config import BASE_FRAME, CAMERA_FRAME, CameraMount
from vinerow.errors import BagError, InputError
from vinerow.io.atomic import prepare_out_dir
from vinerow.io.bags import BagReport, CloudFrame, open_clouds
from vinerow.io.recorded import (
    INITIAL_STATES,
    RECORDED_CMD_VEL_TOPIC,
    RECORDED_DECISION_TOPIC,
    Agreement,
    InitialState,
    RecordedEstimate,
    Recording,
    compare_commands,
    compare_decisions,
    read_recording,
    require_estimate,
)
from vinerow.records import Plane

if TYPE_CHECKING:
    from vinerow.pipeline import FrameResult

# ROS 2 (.msg) definitions of the replay topics, embedded in the MCAP file.
# vinerow/msg/Wall is src/vinerow/ros/msg/Wall.msg (the thesis's motion_controller/wall, B.3 lines 97-103, with
# vinerow's plane convention: normal_vector towards the camera, normal_vector . p + distance = 0).
WALL_MSG = """std_msgs/Header header
float64 distance
float64[] normal_vector
"""
# Angles in radians (REP 103) and, as the thesis plots them (Fig. 4.7), in degrees: the same values twice.
ROW_STATE_MSG = """std_msgs/Header header
float64 distance_raw_m
float64 heading_raw_deg
float64 distance_filtered_m
float64 heading_filtered_deg
float64 distance_rate_mps
float64 heading_rate_degps
bool measured
uint32 inliers
float64 heading_raw_rad
float64 heading_filtered_rad
float64 heading_rate_radps
"""
TOPIC_PLANE = "/vinerow/plane"  # vinerow/msg/Wall, camera frame: as the thesis node's /wallinfo/LatCam_frame
TOPIC_ROW = "/vinerow/row"  # vinerow/msg/RowState: raw and filtered distance and angle
TOPIC_DECISION = "/vinerow/decision"  # std_msgs/msg/String: thesis action name
TOPIC_CMD_VEL = "/vinerow/cmd_vel"  # geometry_msgs/msg/TwistStamped: the controller's command
TOPIC_POINT = "/vinerow/wall_point"  # geometry_msgs/msg/PointStamped: plane point closest to the camera, base_link
TOPIC_TF_STATIC = "/tf_static"  # tf2_msgs/msg/TFMessage: base_link -> camera optical frame (the mount replay used)
TOPIC_CLOUD = "/vinerow/cloud"  # sensor_msgs/msg/PointCloud2: the camera's cloud, decimated, camera frame
TOPIC_MARKER = "/vinerow/plane_marker"  # visualization_msgs/msg/Marker: the fitted plane, camera frame


class FramePipeline(Protocol):
    """What replay needs of :class:`vinerow.pipeline.RowPipeline`."""

    def process_cloud(self, points: NDArray[np.floating], stamp_s: float) -> FrameResult: ...


# Why a plane that was found is not used as a measurement: (text of the pipeline's reason, key), first match wins.
# The texts are RowPipeline's (pipeline.py: fit, _wall), perception.degenerate's and control.safety.wall_danger's.
REJECTIONS: tuple[tuple[str, str], ...] = (
    ("from horizontal", "tilt"),  # RowPipeline._wall: normal further than max_wall_tilt_deg from horizontal
    ("partial plane", "view_coverage"),  # RowPipeline.fit: inliers cover less than min_coverage of the view
    ("inliers <", "min_inliers"),  # RowPipeline._wall: fewer than min_inliers inliers
    ("lie along a line", "degenerate_support"),  # perception.degenerate: the plane may turn about a line
    ("degenerate", "degenerate_support"),
    ("bad plane", "bad_plane"),  # RowPipeline._wall: wall_from_plane refused the plane
    ("across the row", "across_row"),  # safety: the end face of a row or gap, or a post
    ("deg to the robot", "across_row"),
    ("too close", "too_close"),  # safety: closer than min_distance_m (the controller stops)
    ("absurd distance", "too_far"),  # safety: beyond max_distance_m
    ("non-finite", "non_finite"),
)
# the warning line's words for each key
REJECTION_WORDS = {
    "tilt": "tilted (normal too far from horizontal: not a wall)",
    "view_coverage": "covering too little of the view",
    "min_inliers": "too few inliers",
    "degenerate_support": "degenerate support (inliers along a line)",
    "bad_plane": "not a valid plane",
    "across_row": "across the row",
    "too_close": "too close (stop)",
    "too_far": "absurdly far",
    "non_finite": "non-finite",
    "other": "other reasons",
}


def rejection(plane: Plane | None, wall: Any, error: str) -> str:
    """The :data:`REJECTIONS` key of a frame whose plane was found but not used, "" if it was used or none was found.

    A frame with a plane (or a wall) and an error was rejected; so was one whose fit failed on a degenerate
    support (the plane was found, then refused).  Unknown reasons are ``"other"``.
    """
    if not error:
        return ""
    for text, key in REJECTIONS:
        if text in error:
            if plane is not None or wall is not None or key == "degenerate_support":
                return key
            return ""
    return "other" if plane is not None or wall is not None else ""


def _no_plane_key(error: str) -> str:
    """``PlaneNotFound`` / ``InvalidCloud``: the exception name the pipeline puts before its message."""
    head = error.split(":", 1)[0].strip()
    return head if head.isidentifier() else "other"


@dataclass(frozen=True)
class ReplayFrame:
    """One frame of a replay: the plane and what the pipeline made of it."""

    index: int
    stamp_s: float
    plane: Plane | None
    distance_raw_m: float  # NaN without a measurement
    thesis_distance_raw_m: float
    heading_raw_deg: float
    nx: float
    distance_filtered_m: float
    heading_filtered_deg: float
    distance_rate_mps: float
    heading_rate_degps: float
    measured: bool
    decision: str
    vx_mps: float
    vy_mps: float
    wz_radps: float
    point_base: tuple[float, float, float] | None
    reason: str
    process_s: float  # pipeline time for this frame (decode excluded)
    bag_time_s: float = math.nan  # when the recorder received the cloud
    rejected: str = ""  # a REJECTIONS key: the plane was found but not used ("" otherwise)
    error: str = ""  # why the frame gave no measurement ("" if it did)
    cloud: NDArray[np.float32] | None = None  # decimated finite points (camera frame) for the MCAP, or None


@dataclass
class ReplayResult:
    """All frames of a replay with the bag report, the throughput and what the robot recorded."""

    report: BagReport
    frames: list[ReplayFrame] = field(default_factory=list)
    elapsed_s: float = 0.0  # wall time of the whole loop: reading, decoding, pipeline
    recording: Recording = field(default_factory=Recording)
    initial_state: InitialState = "fresh"
    initial_estimate: RecordedEstimate | None = None  # the recorded estimate the filter started from
    mount: CameraMount = field(default_factory=CameraMount)  # camera -> base_link the pipeline used

    @property
    def frames_with_plane(self) -> int:
        return sum(1 for f in self.frames if f.plane is not None)

    @property
    def frames_measured(self) -> int:
        return sum(1 for f in self.frames if f.measured)

    @property
    def fps(self) -> float:
        return len(self.frames) / self.elapsed_s if self.elapsed_s > 0 else 0.0

    @property
    def rejected(self) -> dict[str, int]:
        """Planes found but not used, by :data:`REJECTIONS` key."""
        return _count(f.rejected for f in self.frames if f.rejected)

    @property
    def no_plane(self) -> dict[str, int]:
        """Frames without any plane, by the pipeline's exception name (``PlaneNotFound``, ``InvalidCloud``)."""
        return _count(_no_plane_key(f.error) for f in self.frames if f.plane is None and not f.rejected and f.error)

    @property
    def decision_agreement(self) -> Agreement | None:
        return compare_decisions(self.frames, self.recording)

    @property
    def command_agreement(self) -> Agreement | None:
        return compare_commands(self.frames, self.recording)

    def replay_warnings(self) -> list[str]:
        """What the replay itself found worth a warning (rejected planes, no measurement, an unused recording)."""
        out: list[str] = []
        rejected = self.rejected
        if rejected:
            examples = {f.rejected: f.error for f in reversed(self.frames) if f.rejected}
            parts = [f"{n} {REJECTION_WORDS.get(k, k)} ({examples[k]})"
                     for k, n in sorted(rejected.items(), key=lambda kv: -kv[1])]
            out.append(f"{sum(rejected.values())} of {self.frames_with_plane} planes found were rejected and not "
                       f"used as measurements: {'; '.join(parts)}")
        if self.frames and self.frames_measured == 0:
            out.append("no frame gave a wall measurement: the filter only predicted from its initial state and "
                       "no decision is based on a measured wall")
        note = self.initial_state_note()
        if self.initial_state == "fresh" and self.recording.first_estimate() is not None:
            out.append(note)
        if self.recording.unreadable:
            out.append(f"{self.recording.unreadable} recorded decision/cmd_vel messages could not be read")
        return out

    def initial_state_note(self) -> str:
        """One sentence: where the filter started, and whether the bag had a recorded estimate."""
        if self.initial_estimate is not None:
            e = self.initial_estimate
            return (f"initial state: the robot's first recorded estimate (stamp {e.stamp_s:.3f} s: distance "
                    f"{e.distance_m:.3f} m, {e.heading_source} heading {e.heading_deg:+.2f} deg)")
        rec = self.recording.first_estimate()
        if rec is None:
            return "initial state: fresh filter (the bag has no recorded estimate)"
        return (f"initial state: fresh filter, although the bag holds the robot's recorded estimate (stamp "
                f"{rec.stamp_s:.3f} s: distance {rec.distance_m:.3f} m); --initial-state bag starts from it")

    def summary(self) -> dict[str, Any]:
        """The ``vinerow replay --json`` object."""
        per_frame = [
            {
                "stamp": f.stamp_s,
                "normal": None if f.plane is None else [float(v) for v in f.plane.normal],
                "offset": None if f.plane is None else float(f.plane.offset_m),
                "inliers": None if f.plane is None else int(f.plane.inliers),
            }
            for f in self.frames
        ]
        times = np.array([f.process_s for f in self.frames]) if self.frames else np.zeros(1)
        decisions, commands = self.decision_agreement, self.command_agreement
        first = self.recording.first_estimate()
        return {
            "bag": str(self.report.path),
            "storage": self.report.storage,
            "topic": self.report.topic,
            "frames": len(self.frames),
            "frames_with_plane": self.frames_with_plane,
            "frames_measured": self.frames_measured,
            "rejected": self.rejected,
            "no_plane": self.no_plane,
            "skipped": self.report.skipped,
            "salvaged": self.report.salvaged,
            "fps": self.fps,
            "pipeline_ms_p50": float(np.percentile(times, 50) * 1e3),
            "pipeline_ms_p99": float(np.percentile(times, 99) * 1e3),
            "decisions": _count(f.decision for f in self.frames),
            "recorded": {
                "decisions": None if decisions is None else decisions.as_dict(),
                "commands": None if commands is None else commands.as_dict(),
            },
            "initial_state": {
                "used": self.initial_state,
                "estimate": None if self.initial_estimate is None else self.initial_estimate.as_dict(),
                "recorded_estimate": None if first is None else first.as_dict(),
            },
            "warnings": [*self.report.warnings, *self.replay_warnings()],
            "per_frame": per_frame,
        }


def _count(items: Iterator[str] | Any) -> dict[str, int]:
    out: dict[str, int] = {}
    for it in items:
        out[it] = out.get(it, 0) + 1
    return out


def frame_from_result(index: int, stamp_s: float, result: FrameResult, process_s: float,
                      bag_time_s: float = math.nan, cloud: NDArray[np.float32] | None = None) -> ReplayFrame:
    """A :class:`ReplayFrame` from a pipeline :class:`~vinerow.pipeline.FrameResult`.

    Without a wall the raw values are NaN, without an estimate the filtered ones; the reason is the
    frame's, else its error (why it gave no measurement).
    """
    wall, est, cmd = result.wall, result.estimate, result.command
    nan = math.nan
    point = None if wall is None else (float(wall.point_base[0]), float(wall.point_base[1]),
                                       float(wall.point_base[2]))
    return ReplayFrame(
        index=index,
        stamp_s=float(stamp_s),
        plane=result.plane,
        distance_raw_m=float(wall.distance_m) if wall is not None else nan,
        thesis_distance_raw_m=float(wall.thesis_distance_m) if wall is not None else nan,
        heading_raw_deg=float(wall.heading_deg) if wall is not None else nan,
        nx=float(wall.nx) if wall is not None else nan,
        distance_filtered_m=float(est.distance_m) if est is not None else nan,
        heading_filtered_deg=float(est.heading_deg) if est is not None else nan,
        distance_rate_mps=float(est.distance_rate_mps) if est is not None else nan,
        heading_rate_degps=float(est.heading_rate_degps) if est is not None else nan,
        measured=est is not None and bool(est.measured) and wall is not None,
        decision=result.decision.value,
        vx_mps=float(cmd.vx_mps),
        vy_mps=float(cmd.vy_mps),
        wz_radps=float(cmd.wz_radps),
        point_base=point,
        reason=result.reason or result.error,
        process_s=float(process_s),
        bag_time_s=float(bag_time_s),
        rejected=rejection(result.plane, wall, result.error),
        error=result.error,
        cloud=cloud,
    )


_DONE = object()


def prefetch(items: Iterable[Any], depth: int = 4) -> Iterator[Any]:
    """Iterate ``items`` in a background thread, ``depth`` ahead of the consumer.

    Reading a bag (sqlite3 and file reads release the GIL) and decoding (a
    nogil numba kernel) then overlap with the pipeline.  Exceptions of the
    producer are re-raised in the consumer; leaving the loop early stops the
    thread.
    """
    q: queue.Queue[Any] = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(item: Any) -> bool:
        while not stop.is_set():
            try:
                q.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def produce() -> None:
        try:
            for item in items:
                if not put((item, None)):
                    return
        except BaseException as exc:  # handed to the consumer
            put((_DONE, exc))
            return
        put((_DONE, None))

    thread = threading.Thread(target=produce, name="vinerow-bag-prefetch", daemon=True)
    thread.start()
    try:
        while True:
            item, exc = q.get()
            if item is _DONE:
                if exc is not None:
                    raise exc
                return
            yield item
    finally:
        stop.set()
        thread.join(timeout=5.0)


def make_pipeline(plane_config: Any = None, seed: int = 0, **pipeline_kw: Any) -> FramePipeline:
    """The default :class:`vinerow.pipeline.RowPipeline` with the given plane settings and seed."""
    from vinerow.pipeline import PipelineConfig, RowPipeline

    kw = dict(pipeline_kw)
    if plane_config is not None:
        kw["plane"] = plane_config
    return RowPipeline(PipelineConfig(**kw), np.random.default_rng(seed))


def seeded_filter(estimate: RecordedEstimate) -> Any:
    """The thesis filter's settings with ``x0`` at a recorded estimate (heading and distance, and their rates)."""
    from vinerow.estimation.filters import (
        I_DISTANCE,
        I_DISTANCE_RATE,
        I_HEADING,
        I_HEADING_RATE,
        ThesisKalmanConfig,
    )

    x0 = [0.0] * 4
    x0[I_HEADING_RATE], x0[I_HEADING] = estimate.heading_rate_degps, estimate.heading_deg
    x0[I_DISTANCE_RATE], x0[I_DISTANCE] = estimate.distance_rate_mps, estimate.distance_m
    return ThesisKalmanConfig(x0=(x0[0], x0[1], x0[2], x0[3]))


def seed_controller(controller: Any, decision: str) -> None:
    """Set the thesis controller's hysteresis flags to what they are after it decided ``decision``.

    B.4 (``ThesisController.decide``): every distance decision (goStraight, goCloser, goFurther) is taken
    with ``nx_flg`` set, every rotation clears it; goStraight is taken with ``d_flg`` set, goCloser and
    goFurther clear it.  Other controllers and decisions (slow, stop) are left fresh.
    """
    from vinerow.control.thesis import ThesisController
    from vinerow.records import Decision

    if not isinstance(controller, ThesisController):
        return
    distance = (Decision.GO_STRAIGHT, Decision.GO_CLOSER, Decision.GO_FURTHER)
    if decision in distance or decision in (Decision.RIGHT_ROT, Decision.LEFT_ROT):
        controller.nx_flg = decision in distance
        controller.d_flg = decision == Decision.GO_STRAIGHT


CLOUD_RATE_HZ = 5.0  # at most this many decimated clouds per second of bag time go into the MCAP (memory, file size)


def decimate(points: NDArray[np.floating], stride: int) -> NDArray[np.float32]:
    """Every ``stride``-th pixel of an organised cloud in both directions (``stride**2``-th point of a flat one),
    finite points only, as ``(N, 3)`` float32."""
    sub = points[::stride, ::stride] if points.ndim == 3 else points[:: stride * stride]
    flat = np.asarray(sub, dtype=np.float32).reshape(-1, 3)
    return np.ascontiguousarray(flat[np.isfinite(flat).all(axis=1)])


class _CloudKeeper:
    """Decides which frames keep a decimated cloud for the MCAP: at most :data:`CLOUD_RATE_HZ` of bag time."""

    def __init__(self, stride: int) -> None:
        check_integer(stride, "cloud_stride", minimum=0, error=InputError)
        self.stride = stride
        self._last_s = -math.inf

    def take(self, points: NDArray[np.floating], stamp_s: float) -> NDArray[np.float32] | None:
        if self.stride == 0 or stamp_s - self._last_s < 1.0 / CLOUD_RATE_HZ - 1e-9:
            return None
        self._last_s = stamp_s
        return decimate(points, self.stride)


def replay_bag(
    path: Path | str,
    *,
    topic: str | None = None,
    pipeline: FramePipeline | None = None,
    plane_config: Any = None,
    seed: int = 0,
    progress: Callable[[CloudFrame], None] | None = None,
    on_start: Callable[[BagReport], None] | None = None,
    clock: Callable[[], float] = time.perf_counter,
    initial_state: InitialState = "fresh",
    decision_topic: str = RECORDED_DECISION_TOPIC,
    cmd_vel_topic: str = RECORDED_CMD_VEL_TOPIC,
    cloud_stride: int = 8,
) -> ReplayResult:
    """Replay the PointCloud2 frames of a bag through the pipeline, in bag order.

    ``pipeline`` defaults to :func:`make_pipeline` (``plane_config``,
    ``seed``).  ``progress`` is called after every frame (processed or
    skipped), ``on_start`` once with the bag report before the first frame.
    Skipped frames (unreadable, wrong size) are counted in
    ``result.report.skipped``, not in ``result.frames``.  The robot's own
    decisions and commands (``decision_topic``, ``cmd_vel_topic``) are read
    into ``result.recording`` when the bag has them; ``initial_state="bag"``
    starts the thesis filter at the first recorded estimate and the thesis
    controller's flags where that estimate's decision leaves them (every
    frame is still replayed, the first one included).  ``cloud_stride`` decimates the
    clouds kept for the MCAP (0: none).  Raises :class:`BagError` when the
    bag cannot be read at all, has no usable topic, or ``initial_state="bag"``
    finds no recorded estimate; :class:`InputError` for a bad option.
    """
    check_choice(initial_state, "initial_state", INITIAL_STATES, error=InputError)
    keeper = _CloudKeeper(cloud_stride)
    report, frames = open_clouds(path, topic)
    recording = read_recording(report.path, decision_topic, cmd_vel_topic)
    estimate = require_estimate(recording, report.path, decision_topic) if initial_state == "bag" else None
    if pipeline is None:
        from vinerow.perception.plane import warm_up

        kw = {} if estimate is None else {"thesis_filter": seeded_filter(estimate)}
        pipeline = make_pipeline(plane_config, seed, **kw)
        if estimate is not None:
            seed_controller(getattr(pipeline, "controller", None), estimate.decision)
        warm_up(np.float32)  # load the compiled kernels before the clock starts
    elif estimate is not None:
        raise InputError("initial_state='bag' seeds the default pipeline's filter; it cannot seed a given pipeline")
    config = getattr(pipeline, "config", None)
    result = ReplayResult(report, recording=recording, initial_state=initial_state, initial_estimate=estimate,
                          mount=getattr(config, "mount", None) or CameraMount())
    if on_start is not None:
        on_start(report)
    t0 = clock()
    for frame in prefetch(frames):
        if frame.points is not None:
            t1 = clock()
            out = pipeline.process_cloud(frame.points, frame.stamp_s)
            dt = clock() - t1
            result.frames.append(frame_from_result(frame.index, frame.stamp_s, out, dt, frame.bag_time_s,
                                                   keeper.take(frame.points, frame.stamp_s)))
        if progress is not None:
            progress(frame)
    result.elapsed_s = clock() - t0
    if not result.frames:
        why = "; ".join(report.warnings[:3]) or "the topic has no messages"
        raise BagError(f"{report.path}: no frame of {report.topic} could be read ({why})")
    return result


# --- outputs ------------------------------------------------------------------------

CSV_COLUMNS = (
    "index", "stamp_s", "distance_raw_m", "thesis_distance_raw_m", "heading_raw_deg", "nx",
    "distance_filtered_m", "heading_filtered_deg", "decision", "vx_mps", "vy_mps", "wz_radps",
    "inliers", "points", "reason",
)


def write_csv(result: ReplayResult, path: Path) -> Path:
    """Per-frame CSV (columns :data:`CSV_COLUMNS`; empty cells where there is no value)."""

    def cell(v: float) -> str:
        return "" if not math.isfinite(v) else f"{v:.6f}"

    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for f in result.frames:
            w.writerow([
                f.index, f"{f.stamp_s:.9f}", cell(f.distance_raw_m), cell(f.thesis_distance_raw_m),
                cell(f.heading_raw_deg), cell(f.nx), cell(f.distance_filtered_m), cell(f.heading_filtered_deg),
                f.decision, cell(f.vx_mps), cell(f.vy_mps), cell(f.wz_radps),
                "" if f.plane is None else f.plane.inliers, "" if f.plane is None else f.plane.points, f.reason,
            ])
    return path


def write_plot(result: ReplayResult, path: Path) -> Path:
    """The thesis Fig. 4.7: measured and filtered angle and distance over time, and the decisions."""
    from vinerow.io.plots import figure_replay

    return figure_replay(result.frames, result.report.path.name, path)


def _ros2_typestore() -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    types.update(get_types_from_msg(WALL_MSG, "vinerow/msg/Wall"))
    types.update(get_types_from_msg(ROW_STATE_MSG, "vinerow/msg/RowState"))
    ts.register(types)
    return ts


# (topic, ROS 2 type) of every MCAP topic
MCAP_TOPICS: tuple[tuple[str, str], ...] = (
    (TOPIC_TF_STATIC, "tf2_msgs/msg/TFMessage"),
    (TOPIC_CLOUD, "sensor_msgs/msg/PointCloud2"),
    (TOPIC_MARKER, "visualization_msgs/msg/Marker"),
    (TOPIC_PLANE, "vinerow/msg/Wall"),
    (TOPIC_ROW, "vinerow/msg/RowState"),
    (TOPIC_DECISION, "std_msgs/msg/String"),
    (TOPIC_CMD_VEL, "geometry_msgs/msg/TwistStamped"),
    (TOPIC_POINT, "geometry_msgs/msg/PointStamped"),
)
PLANE_MARKER_SIZE_M = (1.0, 0.9, 0.005)  # the marker's extent along the plane (about the crop box) and thickness
PLANE_MARKER_RGBA = {"used": (0.2, 0.75, 0.3, 0.5), "rejected": (0.85, 0.2, 0.2, 0.5)}  # green: a measurement


def _stamp_parts(stamp_s: float) -> tuple[int, int]:
    sec = math.floor(stamp_s)
    return sec, min(round((stamp_s - sec) * 1e9), 999_999_999)


def _quaternion_z_to(normal: NDArray[np.floating]) -> tuple[float, float, float, float]:
    """The (x, y, z, w) rotation taking the z axis onto the unit vector ``normal`` (a marker's thickness axis)."""
    n = np.asarray(normal, dtype=np.float64)
    axis = np.cross([0.0, 0.0, 1.0], n)
    s, c = float(np.linalg.norm(axis)), float(n[2])
    if s < 1e-12:
        return (0.0, 0.0, 0.0, 1.0) if c > 0 else (1.0, 0.0, 0.0, 0.0)
    half = 0.5 * math.atan2(s, c)
    ax = axis / s * math.sin(half)
    return float(ax[0]), float(ax[1]), float(ax[2]), math.cos(half)


class _McapMessages:
    """Builds the replay's ROS 2 messages (rosbags types of the Humble store plus vinerow's two)."""

    def __init__(self) -> None:
        self.ts = _ros2_typestore()
        self.T = self.ts.types

    def header(self, stamp_s: float, frame_id: str) -> Any:
        sec, nsec = _stamp_parts(stamp_s)
        return self.T["std_msgs/msg/Header"](stamp=self.T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
                                             frame_id=frame_id)

    def tf_static(self, stamp_s: float, mount: CameraMount) -> Any:
        """base_link -> camera optical frame: the mount the replay assumed (what a URDF would publish)."""
        T = self.T
        x, y, z = mount.translation_m
        qx, qy, qz, qw = mount.quaternion_xyzw
        tf = T["geometry_msgs/msg/TransformStamped"](
            header=self.header(stamp_s, mount.base_frame), child_frame_id=mount.camera_frame,
            transform=T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
                                                       rotation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz,
                                                                                                  w=qw)))
        return T["tf2_msgs/msg/TFMessage"](transforms=[tf])

    def cloud(self, stamp_s: float, points: NDArray[np.float32], frame_id: str) -> Any:
        from vinerow.io.pointcloud import encode_xyz

        T = self.T
        enc = encode_xyz(points)
        fields = [T["sensor_msgs/msg/PointField"](name=f.name, offset=f.offset, datatype=f.datatype, count=f.count)
                  for f in enc.fields]
        return T["sensor_msgs/msg/PointCloud2"](
            header=self.header(stamp_s, frame_id), height=enc.height, width=enc.width, fields=fields,
            is_bigendian=enc.is_bigendian, point_step=enc.point_step, row_step=enc.row_step,
            data=np.frombuffer(enc.data, dtype=np.uint8), is_dense=enc.is_dense)

    def marker(self, f: ReplayFrame, frame_id: str) -> Any:
        """The fitted plane as a thin box in the camera frame (green: used, red: rejected), or a DELETE."""
        T = self.T
        Marker = T["visualization_msgs/msg/Marker"]
        pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                                           orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
        action, rgba = Marker.DELETE, PLANE_MARKER_RGBA["used"]
        if f.plane is not None:
            n = np.asarray(f.plane.normal, dtype=np.float64)
            c = -float(f.plane.offset_m) * n  # the plane's point nearest the camera
            qx, qy, qz, qw = _quaternion_z_to(n)
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=float(c[0]), y=float(c[1]), z=float(c[2])),
                orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))
            action, rgba = Marker.ADD, PLANE_MARKER_RGBA["rejected" if f.rejected else "used"]
        sx, sy, sz = PLANE_MARKER_SIZE_M
        return Marker(
            header=self.header(f.stamp_s, frame_id), ns="vinerow_plane", id=0, type=Marker.CUBE, action=action,
            pose=pose, scale=T["geometry_msgs/msg/Vector3"](x=sx, y=sy, z=sz),
            color=T["std_msgs/msg/ColorRGBA"](r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
            lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=True, points=[],
            colors=[], texture_resource="", texture=T["sensor_msgs/msg/CompressedImage"](
                header=self.header(0.0, ""), format="", data=np.zeros(0, dtype=np.uint8)),
            uv_coordinates=[], text="", mesh_resource="", mesh_file=T["visualization_msgs/msg/MeshFile"](
                filename="", data=np.zeros(0, dtype=np.uint8)), mesh_use_embedded_materials=False)

    def wall(self, f: ReplayFrame, plane: Plane) -> Any:
        return self.T["vinerow/msg/Wall"](header=self.header(f.stamp_s, CAMERA_FRAME), distance=float(plane.offset_m),
                                          normal_vector=np.asarray(plane.normal, dtype=np.float64))  # to the camera

    def row(self, f: ReplayFrame) -> Any:
        def nan0(v: float) -> float:
            return v if math.isfinite(v) else math.nan

        return self.T["vinerow/msg/RowState"](
            header=self.header(f.stamp_s, BASE_FRAME),
            distance_raw_m=nan0(f.distance_raw_m), heading_raw_deg=nan0(f.heading_raw_deg),
            distance_filtered_m=nan0(f.distance_filtered_m), heading_filtered_deg=nan0(f.heading_filtered_deg),
            distance_rate_mps=nan0(f.distance_rate_mps), heading_rate_degps=nan0(f.heading_rate_degps),
            measured=f.measured, inliers=0 if f.plane is None else int(f.plane.inliers),
            heading_raw_rad=math.radians(nan0(f.heading_raw_deg)),
            heading_filtered_rad=math.radians(nan0(f.heading_filtered_deg)),
            heading_rate_radps=math.radians(nan0(f.heading_rate_degps)),
        )

    def twist(self, f: ReplayFrame) -> Any:
        T = self.T
        V = T["geometry_msgs/msg/Vector3"]
        return T["geometry_msgs/msg/TwistStamped"](header=self.header(f.stamp_s, BASE_FRAME), twist=T[
            "geometry_msgs/msg/Twist"](linear=V(x=f.vx_mps, y=f.vy_mps, z=0.0), angular=V(x=0.0, y=0.0, z=f.wz_radps)))

    def point(self, f: ReplayFrame, p: tuple[float, float, float]) -> Any:
        T = self.T
        return T["geometry_msgs/msg/PointStamped"](header=self.header(f.stamp_s, BASE_FRAME),
                                                   point=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]))


def _frame_messages(m: _McapMessages, f: ReplayFrame, camera_frame: str) -> Iterator[tuple[str, Any]]:
    """``(topic, message)`` of one replayed frame."""
    if f.cloud is not None:
        yield TOPIC_CLOUD, m.cloud(f.stamp_s, f.cloud, camera_frame)
    yield TOPIC_MARKER, m.marker(f, camera_frame)
    if f.plane is not None:
        yield TOPIC_PLANE, m.wall(f, f.plane)
    yield TOPIC_ROW, m.row(f)
    yield TOPIC_DECISION, m.T["std_msgs/msg/String"](data=f.decision)
    yield TOPIC_CMD_VEL, m.twist(f)
    if f.point_base is not None:
        yield TOPIC_POINT, m.point(f, f.point_base)


def write_mcap(result: ReplayResult, path: Path) -> Path:
    """A ROS 2 MCAP file (rosbags writer, mcap storage) with the replay's topics; Foxglove opens it.

    :data:`MCAP_TOPICS`: tf (base_link -> camera, once), the decimated clouds, the plane marker, and the
    plane, row state, decision, command and wall point of every frame.  Log time = the frame's stamp.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    m = _McapMessages()
    types = dict(MCAP_TOPICS)
    if path.exists():
        path.unlink()
    with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
        bag_dir = Path(tmp) / "bag"
        with Writer(bag_dir, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            conns: dict[str, Any] = {}  # made on a topic's first message: no empty channels

            def write(topic: str, t_ns: int, msg: Any) -> None:
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, types[topic], typestore=m.ts)
                w.write(conns[topic], t_ns, m.ts.serialize_cdr(msg, types[topic]))

            for f in result.frames:
                sec, nsec = _stamp_parts(f.stamp_s)
                t_ns = sec * 1_000_000_000 + nsec
                if f is result.frames[0]:
                    write(TOPIC_TF_STATIC, t_ns, m.tf_static(f.stamp_s, result.mount))
                for topic, msg in _frame_messages(m, f, result.mount.camera_frame):
                    write(topic, t_ns, msg)
        (inner,) = list(bag_dir.glob("*.mcap"))
        shutil.move(str(inner), str(path))
    return path


@dataclass(frozen=True)
class ReplayOutputs:
    csv: Path
    plot: Path
    mcap: Path


def write_outputs(result: ReplayResult, out_dir: Path) -> ReplayOutputs:
    """Write ``frames.csv``, ``fig_4_7.png`` and ``replay.mcap`` into ``out_dir`` (created if needed)."""
    prepare_out_dir(out_dir)
    return ReplayOutputs(
        csv=write_csv(result, out_dir / "frames.csv"),
        plot=write_plot(result, out_dir / "fig_4_7.png"),
        mcap=write_mcap(result, out_dir / "replay.mcap"),
    )
