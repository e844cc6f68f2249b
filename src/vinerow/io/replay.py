"""Run the row-following pipeline over a recorded bag, without ROS.

:func:`replay_bag` reads the PointCloud2 frames of a ROS 1 or ROS 2 bag
(:mod:`vinerow.io.bags`), feeds each to a
:class:`vinerow.pipeline.RowPipeline` (crop, plane fit, wall in base_link,
filter, controller) and collects one :class:`ReplayFrame` per frame.
:func:`write_outputs` then writes

* ``frames.csv``: per frame the stamp, raw and filtered distance and angle,
  the decision and the command;
* ``fig_4_7.png``: the thesis Fig. 4.7, measured and filtered angle and
  distance over time (plus the decisions);
* ``replay.mcap``: a ROS 2 MCAP file (cdr, with embedded message
  definitions, so Foxglove opens it) with the plane, the raw and filtered
  values and the decisions on their own topics.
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

from vinerow.config import BASE_FRAME, CAMERA_FRAME
from vinerow.errors import BagError
from vinerow.io.atomic import prepare_out_dir
from vinerow.io.bags import BagReport, CloudFrame, open_clouds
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


class FramePipeline(Protocol):
    """What replay needs of :class:`vinerow.pipeline.RowPipeline`."""

    def process_cloud(self, points: NDArray[np.floating], stamp_s: float) -> FrameResult: ...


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


@dataclass
class ReplayResult:
    """All frames of a replay with the bag report and the throughput."""

    report: BagReport
    frames: list[ReplayFrame] = field(default_factory=list)
    elapsed_s: float = 0.0  # wall time of the whole loop: reading, decoding, pipeline

    @property
    def frames_with_plane(self) -> int:
        return sum(1 for f in self.frames if f.plane is not None)

    @property
    def fps(self) -> float:
        return len(self.frames) / self.elapsed_s if self.elapsed_s > 0 else 0.0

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
        return {
            "bag": str(self.report.path),
            "storage": self.report.storage,
            "topic": self.report.topic,
            "frames": len(self.frames),
            "frames_with_plane": self.frames_with_plane,
            "skipped": self.report.skipped,
            "salvaged": self.report.salvaged,
            "fps": self.fps,
            "pipeline_ms_p50": float(np.percentile(times, 50) * 1e3),
            "pipeline_ms_p99": float(np.percentile(times, 99) * 1e3),
            "decisions": _count(f.decision for f in self.frames),
            "warnings": list(self.report.warnings),
            "per_frame": per_frame,
        }


def _count(items: Iterator[str] | Any) -> dict[str, int]:
    out: dict[str, int] = {}
    for it in items:
        out[it] = out.get(it, 0) + 1
    return out


def frame_from_result(index: int, stamp_s: float, result: FrameResult, process_s: float) -> ReplayFrame:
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
) -> ReplayResult:
    """Replay the PointCloud2 frames of a bag through the pipeline, in bag order.

    ``pipeline`` defaults to :func:`make_pipeline` (``plane_config``,
    ``seed``).  ``progress`` is called after every frame (processed or
    skipped), ``on_start`` once with the bag report before the first frame.
    Skipped frames (unreadable, wrong size) are counted in
    ``result.report.skipped``, not in ``result.frames``.  Raises
    :class:`BagError` when the bag cannot be read at all or has no usable
    topic.
    """
    report, frames = open_clouds(path, topic)
    if pipeline is None:
        from vinerow.perception.plane import warm_up

        pipeline = make_pipeline(plane_config, seed)
        warm_up(np.float32)  # load the compiled kernels before the clock starts
    result = ReplayResult(report)
    if on_start is not None:
        on_start(report)
    t0 = clock()
    for frame in prefetch(frames):
        if frame.points is not None:
            t1 = clock()
            out = pipeline.process_cloud(frame.points, frame.stamp_s)
            result.frames.append(frame_from_result(frame.index, frame.stamp_s, out, clock() - t1))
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


def write_mcap(result: ReplayResult, path: Path) -> Path:
    """A ROS 2 MCAP file (rosbags writer, mcap storage) with the replay's topics; Foxglove opens it."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = _ros2_typestore()
    T = ts.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Wall, RowState, String = T["vinerow/msg/Wall"], T["vinerow/msg/RowState"], T["std_msgs/msg/String"]
    TwistStamped, Twist, Vector3 = T["geometry_msgs/msg/TwistStamped"], T["geometry_msgs/msg/Twist"], \
        T["geometry_msgs/msg/Vector3"]
    PointStamped, Point = T["geometry_msgs/msg/PointStamped"], T["geometry_msgs/msg/Point"]
    if path.exists():
        path.unlink()
    with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
        bag_dir = Path(tmp) / "bag"
        with Writer(bag_dir, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            c_plane = w.add_connection(TOPIC_PLANE, "vinerow/msg/Wall", typestore=ts)
            c_row = w.add_connection(TOPIC_ROW, "vinerow/msg/RowState", typestore=ts)
            c_dec = w.add_connection(TOPIC_DECISION, "std_msgs/msg/String", typestore=ts)
            c_cmd = w.add_connection(TOPIC_CMD_VEL, "geometry_msgs/msg/TwistStamped", typestore=ts)
            c_pt = w.add_connection(TOPIC_POINT, "geometry_msgs/msg/PointStamped", typestore=ts)

            def nan0(v: float) -> float:
                return v if math.isfinite(v) else math.nan

            for f in result.frames:
                sec = math.floor(f.stamp_s)
                nsec = min(round((f.stamp_s - sec) * 1e9), 999_999_999)
                t_ns = sec * 1_000_000_000 + nsec
                stamp = Time(sec=sec, nanosec=nsec)
                if f.plane is not None:
                    msg = Wall(header=Header(stamp=stamp, frame_id=CAMERA_FRAME), distance=float(f.plane.offset_m),
                               normal_vector=np.asarray(f.plane.normal, dtype=np.float64))  # towards the camera
                    w.write(c_plane, t_ns, ts.serialize_cdr(msg, "vinerow/msg/Wall"))
                row = RowState(
                    header=Header(stamp=stamp, frame_id=BASE_FRAME),
                    distance_raw_m=nan0(f.distance_raw_m), heading_raw_deg=nan0(f.heading_raw_deg),
                    distance_filtered_m=nan0(f.distance_filtered_m), heading_filtered_deg=nan0(f.heading_filtered_deg),
                    distance_rate_mps=nan0(f.distance_rate_mps), heading_rate_degps=nan0(f.heading_rate_degps),
                    measured=f.measured, inliers=0 if f.plane is None else int(f.plane.inliers),
                    heading_raw_rad=math.radians(nan0(f.heading_raw_deg)),
                    heading_filtered_rad=math.radians(nan0(f.heading_filtered_deg)),
                    heading_rate_radps=math.radians(nan0(f.heading_rate_degps)),
                )
                w.write(c_row, t_ns, ts.serialize_cdr(row, "vinerow/msg/RowState"))
                w.write(c_dec, t_ns, ts.serialize_cdr(String(data=f.decision), "std_msgs/msg/String"))
                tw = TwistStamped(header=Header(stamp=stamp, frame_id=BASE_FRAME), twist=Twist(
                    linear=Vector3(x=f.vx_mps, y=f.vy_mps, z=0.0), angular=Vector3(x=0.0, y=0.0, z=f.wz_radps)))
                w.write(c_cmd, t_ns, ts.serialize_cdr(tw, "geometry_msgs/msg/TwistStamped"))
                if f.point_base is not None:
                    x, y, z = f.point_base
                    pt = PointStamped(header=Header(stamp=stamp, frame_id=BASE_FRAME), point=Point(x=x, y=y, z=z))
                    w.write(c_pt, t_ns, ts.serialize_cdr(pt, "geometry_msgs/msg/PointStamped"))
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
