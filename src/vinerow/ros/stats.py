"""Per-frame timing statistics a node publishes about itself (no ROS imports, no clock: times are passed in)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class FrameStats:
    """Rolling processing-time and latency statistics of the last ``window`` frames.

    ``process_s`` is the time a callback spent on a frame (decode, library
    call, publish); ``latency_s`` is receive time minus the message's header
    stamp, which grows without bound when a node falls behind its input (a
    backlog); ``seq`` gaps count the frames the queue dropped in favour of
    newer ones (the thesis node's queue size 1: always the newest frame).
    ``frames`` counts the frames that gave a result, ``errors`` those that did
    not, and ``rejected`` the latter by kind (``pipeline.error_kind``).
    """

    window: int = 600
    frames: int = 0
    errors: int = 0
    dropped: int = 0
    last_error: str = ""
    rejected: dict[str, int] = field(default_factory=dict)
    _process: deque[float] = field(default_factory=deque)
    _latency: deque[float] = field(default_factory=deque)
    _last_seq: int | None = None

    def add(self, process_s: float, latency_s: float, seq: int | None = None, reject: str = "",
            text: str = "") -> None:
        """A frame handled in ``process_s`` and published ``latency_s`` after its stamp.

        ``reject``: the kind of error the frame gave (a key of ``rejected``; "" if it gave a result),
        ``text`` its message.
        """
        if reject:
            self.errors += 1
            self.last_error = text or reject
            self.rejected[reject] = self.rejected.get(reject, 0) + 1
        else:
            self.frames += 1
        for q, v in ((self._process, process_s), (self._latency, latency_s)):
            q.append(float(v))
            if len(q) > self.window:
                q.popleft()
        self._count_seq(seq)

    def error(self, text: str, seq: int | None = None, kind: str = "") -> None:
        """A frame that gave nothing to publish (no timing), counted under ``kind`` if given."""
        self.errors += 1
        self.last_error = text
        if kind:
            self.rejected[kind] = self.rejected.get(kind, 0) + 1
        self._count_seq(seq)

    def _count_seq(self, seq: int | None) -> None:
        if seq is None:
            return
        if self._last_seq is not None and seq > self._last_seq + 1:
            self.dropped += seq - self._last_seq - 1
        self._last_seq = seq

    def summary(self) -> dict[str, Any]:
        p = np.array(self._process) * 1e3 if self._process else np.zeros(1)
        lat = np.array(self._latency) * 1e3 if self._latency else np.zeros(1)
        half = len(lat) // 2
        return {
            "frames": self.frames,
            "errors": self.errors,
            "dropped": self.dropped,
            "process_ms_p50": float(np.percentile(p, 50)),
            "process_ms_p99": float(np.percentile(p, 99)),
            "process_ms_max": float(p.max()),
            "latency_ms_p50": float(np.percentile(lat, 50)),
            "latency_ms_p99": float(np.percentile(lat, 99)),
            # mean latency of the newer half minus the older half of the window: ~0 unless a backlog builds up
            "latency_ms_trend": float(lat[half:].mean() - lat[:half].mean()) if half else 0.0,
            "last_error": self.last_error,
            "rejected": dict(sorted(self.rejected.items())),
        }
