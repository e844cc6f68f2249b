"""A real ``rosbag record`` started and stopped by the gamepad's record toggle (thesis B.5 lines 90-118).

The thesis ran ``sh .../AutoBags/record.sh`` on the toggle and, on the next
press, killed every node whose name contained "record" with ``rosnode kill``.
vinerow starts ``rosbag record -o <dir>/<prefix> <topics>`` as a child
process (in its own process group: the ``rosbag`` script runs the C++
recorder as its own child) under a known node name, and stops exactly that
group with SIGINT, on which the recorder closes the bag properly (the
``.bag.active`` file becomes a ``.bag`` with its index); :meth:`BagRecorder.stop`
waits for that.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from vinerow.errors import RosUnavailable

# What the thesis recorded is not listed (record.sh is not in the thesis); these are its topics.
DEFAULT_TOPICS = (
    "/LatCam/depth/color/points",
    "/wallinfo/LatCam_frame",
    "/cmd_vel",
    "/joy",
    "/robo_explorer/cmd_vel",
    "/robo_explorer/io_status",
    "/robo_explorer/state",
    "/robo_explorer/enc",
    "/robo_explorer/odom",
    "/tf",
    "/tf_static",
)


class BagRecorder:
    """One ``rosbag record`` child process at a time."""

    def __init__(self, out_dir: Path | str, topics: Sequence[str] = DEFAULT_TOPICS, prefix: str = "vinerow",
                 node_name: str = "vinerow_record", log: Path | None = None) -> None:
        self.out_dir = Path(out_dir)
        self.topics = tuple(topics)
        self.prefix = prefix
        self.node_name = node_name
        self.log = log
        self.proc: subprocess.Popen[Any] | None = None
        self.bags_started = 0

    @property
    def recording(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def command(self) -> list[str]:
        exe = shutil.which("rosbag")
        if exe is None:
            raise RosUnavailable("rosbag is not installed (apt-get install python3-rosbag)")
        return [exe, "record", "-o", str(self.out_dir / self.prefix), *self.topics, f"__name:={self.node_name}"]

    def start(self) -> None:
        if self.recording:
            return
        self.out_dir.mkdir(parents=True, exist_ok=True)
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

    def set(self, on: bool) -> None:
        """Follow the arbiter's record level."""
        if on and not self.recording:
            self.start()
        elif not on and self.recording:
            self.stop()
