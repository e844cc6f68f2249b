"""A real ``rosbag record`` started and stopped by the gamepad's record toggle (thesis B.5 lines 90-118),
sized to fit a disk.

The thesis ran ``sh .../AutoBags/record.sh`` on the toggle and, on the next
press, killed every node whose name contained "record" with ``rosnode kill``.
vinerow starts ``rosbag record -o <dir>/<prefix> <topics>`` as a child
process (in its own process group: the ``rosbag`` script runs the C++
recorder as its own child) under a known node name, and stops exactly that
group with SIGINT, on which the recorder closes the bag properly (the
``.bag.active`` file becomes a ``.bag`` with its index); :meth:`BagRecorder.stop`
waits for that.

Size: full D435 clouds are about 100 MB/s at 30 Hz (the thesis robot filled
605 MB in 6 s), so the default topics hold, instead of the camera's cloud, a
decimated copy (:class:`CloudDecimator`: every ``every``-th frame, every
``stride``-th row and column of the organized image, on ``RECORD_CLOUD``; the
bag then has one PointCloud2 topic and ``vinerow replay`` picks it), chunks are
lz4-compressed (``rosbag record --lz4``), files split at ``split_mb`` and the
recording stops by itself when this recording's files reach ``max_mb``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vinerow.checks import check_choice, check_integer, check_positive
from vinerow.errors import ConfigError, InvalidCloud, RosUnavailable, VinerowError
from vinerow.ros.topics import RECORD_CLOUD

# What the thesis recorded is not listed (record.sh is not in the thesis); these are its topics, with the
# camera's cloud replaced by the decimated copy (RECORD_CLOUD).
DEFAULT_TOPICS = (
    RECORD_CLOUD,
    "/wallinfo/LatCam_frame",
    "/cmd_vel",
    "/motion_control/decision",  # the motion node's ~decision: `vinerow replay` compares its decisions with these
    "/joy",
    "/robo_explorer/cmd_vel",
    "/robo_explorer/io_status",
    "/robo_explorer/state",
    "/robo_explorer/enc",
    "/robo_explorer/odom",
    "/tf",
    "/tf_static",
)


COMPRESSIONS = ("lz4", "bz2", "none")


class BagRecorder:
    """One ``rosbag record`` child process at a time, within a size budget.

    ``max_mb``: the recording stops (until the toggle goes off and on again)
    when the files of this recording reach it; ``split_mb``: size of one file
    (``--split --size``; at most ``max_mb``); ``compression``: chunk compression.
    """

    def __init__(self, out_dir: Path | str, topics: Sequence[str] = DEFAULT_TOPICS, prefix: str = "vinerow",
                 node_name: str = "vinerow_record", log: Path | None = None, *, max_mb: float = 1024.0,
                 split_mb: float = 256.0, compression: str = "lz4") -> None:
        self.out_dir = Path(out_dir)
        self.topics = tuple(topics)
        if not self.topics:
            raise ConfigError("BagRecorder needs at least one topic")
        self.prefix = prefix
        self.node_name = node_name
        self.log = log
        self.max_mb = check_positive(max_mb, "record max_mb")
        self.split_mb = min(check_positive(split_mb, "record split_mb"), self.max_mb)
        self.compression = check_choice(compression, "record compression", COMPRESSIONS)
        self.proc: subprocess.Popen[Any] | None = None
        self.bags_started = 0
        self.exhausted = False  # the budget stopped this recording; the toggle must go off first
        self._before: set[Path] = set()

    @property
    def recording(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def command(self) -> list[str]:
        exe = shutil.which("rosbag")
        if exe is None:
            raise RosUnavailable("rosbag is not installed (apt-get install python3-rosbag)")
        size = max(1, int(self.split_mb))  # rosbag's --size is whole MB
        extra = [] if self.compression == "none" else [f"--{self.compression}"]
        return [exe, "record", "-o", str(self.out_dir / self.prefix), *extra, "--split", f"--size={size}",
                *self.topics, f"__name:={self.node_name}"]

    def files(self) -> list[Path]:
        """This recorder's bag files (closed and active) in the output folder."""
        return sorted(self.out_dir.glob(f"{self.prefix}_*.bag*"))

    def used_mb(self) -> float:
        """Size of the files the current recording wrote (files that were there before it started do not count)."""
        total = 0
        for f in self.files():
            if f.with_suffix(".bag") in self._before or f in self._before:
                continue
            with contextlib.suppress(FileNotFoundError):  # renamed .active -> .bag meanwhile
                total += f.stat().st_size
        return total / 1e6

    def start(self) -> None:
        if self.recording:
            return
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self._before = set(self.files())
        out = self.log.open("a") if self.log is not None else subprocess.DEVNULL
        try:
            # own process group: `rosbag record` is a Python wrapper around the C++ recorder (a grandchild)
            self.proc = subprocess.Popen(self.command(), stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        finally:
            if self.log is not None and hasattr(out, "close"):
                out.close()
        self.bags_started += 1

    def active_files(self) -> list[Path]:
        """Bags of this recorder still being written (``.bag.active``)."""
        return sorted(self.out_dir.glob(f"{self.prefix}_*.bag.active"))

    def stop(self, timeout_s: float = 10.0) -> None:
        """SIGINT to the recorder's process group (wrapper and C++ recorder), then wait for the bag to close.

        The wrapper exits at once; the C++ recorder closes and indexes the bag
        (``.bag.active`` -> ``.bag``) after it.  After ``timeout_s`` the group gets SIGKILL.
        """
        proc, self.proc = self.proc, None
        if proc is None:
            return
        pgid = proc.pid  # start_new_session: the group id is the wrapper's pid
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pgid, signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(max(0.1, deadline - time.monotonic()))
        while self.active_files() and time.monotonic() < deadline:
            time.sleep(0.05)
        if proc.poll() is None or self.active_files():
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pgid, signal.SIGKILL)
            proc.wait(5)

    def set(self, on: bool) -> str | None:
        """Follow the arbiter's record level and the size budget; returns a message when the budget stops it."""
        if not on:
            self.exhausted = False
            if self.recording:
                self.stop()
            return None
        if self.exhausted:
            return None
        if not self.recording:
            self.start()
            return None
        used = self.used_mb()
        if used >= self.max_mb:
            self.stop()
            self.exhausted = True
            return f"recording stopped: its bags reached {used:.0f} MB of the {self.max_mb:g} MB budget"
        return None


def decimate_cloud(msg: Any, stride: int) -> Any:
    """A copy of a PointCloud2 with every ``stride``-th row and column (every ``stride``-th point if unorganized)."""
    if stride == 1:
        return msg
    h, w, step = int(msg.height), int(msg.width), int(msg.point_step)
    data = np.frombuffer(msg.data, np.uint8)
    if h * int(msg.row_step) > data.size or w * step > int(msg.row_step):
        raise InvalidCloud(f"cloud data of {data.size} bytes does not hold {h} x {w} points of {step} bytes")
    rows = data[: h * int(msg.row_step)].reshape(h, int(msg.row_step))[:, : w * step].reshape(h, w, step)
    rows = rows[::stride, ::stride] if h > 1 else rows[:, ::stride]
    out = type(msg)()
    out.header, out.fields, out.is_bigendian, out.is_dense = msg.header, msg.fields, msg.is_bigendian, msg.is_dense
    out.height, out.width, out.point_step = rows.shape[0], rows.shape[1], step
    out.row_step = rows.shape[1] * step
    out.data = np.ascontiguousarray(rows).tobytes()
    return out


class CloudDecimator:
    """Republish every ``every``-th cloud of ``in_topic``, ``stride``-decimated, on ``out_topic`` while active."""

    def __init__(self, rospy: Any, in_topic: str, out_topic: str = RECORD_CLOUD, every: int = 3,
                 stride: int = 2, warn: Callable[[str, str], None] | None = None) -> None:
        from sensor_msgs.msg import PointCloud2

        self.rospy, self.in_topic, self.PointCloud2 = rospy, in_topic, PointCloud2
        self.warn = warn
        self.every = check_integer(every, "~record_cloud_every", minimum=1)
        self.stride = check_integer(stride, "~record_cloud_stride", minimum=1)
        self.pub = rospy.Publisher(out_topic, PointCloud2, queue_size=2)
        self.sub: Any = None
        self.seen = 0

    def set(self, on: bool) -> None:
        """Subscribe to the camera only while recording (a 640x480 cloud is 3.7 MB)."""
        if on and self.sub is None:
            self.seen = 0
            self.sub = self.rospy.Subscriber(self.in_topic, self.PointCloud2, self.on_cloud, queue_size=1,
                                             buff_size=1 << 26)
        elif not on and self.sub is not None:
            self.sub.unregister()
            self.sub = None

    def on_cloud(self, msg: Any) -> None:
        self.seen += 1
        if (self.seen - 1) % self.every != 0:
            return
        try:
            self.pub.publish(decimate_cloud(msg, self.stride))
        except VinerowError as exc:
            if self.warn is not None:
                self.warn("record_cloud", f"cloud not recorded: {exc}")
