"""control.safety.FrameMonitor and FrameCheckConfig: the live stream checks on stamps and frames."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.control.safety import FrameCheckConfig, FrameMonitor
from vinerow.errors import ConfigError
from vinerow.records import StopCause


def frame(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(30, 40, 3)).astype(np.float32)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.0, 1e6), st.lists(st.floats(0.01, 0.9), min_size=1, max_size=20),
       st.floats(0.0, 0.29))
def test_a_regular_stream_never_faults(start_s: float, gaps: list[float], latency_s: float) -> None:
    monitor = FrameMonitor()
    t = start_s
    for k, gap in enumerate(gaps):
        t += gap
        assert monitor.check(frame(k), t, t + latency_s) is None


def test_an_all_nan_frame_repeated_is_not_frozen() -> None:
    monitor = FrameMonitor()
    blank = np.full((30, 40, 3), np.nan, dtype=np.float32)
    for k in range(4):
        assert monitor.check(blank, k / 30, k / 30) is None


def test_frozen_needs_frozen_frames_in_a_row() -> None:
    monitor = FrameMonitor(FrameCheckConfig(frozen_frames=3, hold_s=0.1))
    same = frame(0)
    assert monitor.check(same, 0.0, 0.0) is None
    assert monitor.check(same, 0.1, 0.1) is None
    fault = monitor.check(same, 0.2, 0.2)
    assert fault is not None
    assert fault[1] is StopCause.CAMERA_FROZEN
    assert "3 identical" in fault[0]
    assert monitor.check(frame(1), 0.35, 0.35) is None  # a new image after the hold


@pytest.mark.parametrize("stamps", [(5.0, 4.9), (5.0, 6.5)])
def test_stamps_backwards_or_far_ahead_latch_a_clock_jump(stamps: tuple[float, float]) -> None:
    monitor = FrameMonitor()
    assert monitor.check(frame(0), stamps[0], stamps[0]) is None
    fault = monitor.check(frame(1), stamps[1], stamps[1])
    assert fault is not None
    assert fault[1] is StopCause.CLOCK_JUMP
    assert monitor.check(frame(2), stamps[1] + 0.03, stamps[1] + 0.03) == fault


@pytest.mark.parametrize(("field", "value"), [("max_latency_s", 0.0), ("max_interval_s", math.inf), ("hold_s", -1.0),
                                         ("frozen_frames", 0), ("sample_stride", True), ("frozen_frames", 1.5)])
def test_bad_config(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        FrameCheckConfig(**{field: value})  # type: ignore[arg-type]
