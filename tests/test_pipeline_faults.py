"""RowPipeline's screening of faulty inputs: degenerate supports, and the live stream checks (received_s)."""

from __future__ import annotations

import numpy as np

from test_pipeline import wall_cloud
from vinerow.pipeline import PipelineConfig, RowPipeline
from vinerow.records import Decision, StopCause


def line_cloud(n: int = 400, noise_m: float = 1e-4, seed: int = 0) -> np.ndarray:
    """A nearly collinear cloud in the camera frame: a vertical line (a post, a wire) 0.8 m in front, 0.1 mm noise."""
    rng = np.random.default_rng(seed)
    y = np.linspace(-0.2, 0.3, n)
    pts = np.column_stack([np.full(n, 0.05), y, np.full(n, 0.8)]) + rng.normal(0.0, noise_m, (n, 3))
    return pts.astype(np.float32)


def test_a_nearly_collinear_cloud_is_no_plane_with_the_reason() -> None:
    pipe = RowPipeline(PipelineConfig(filter="none", min_inliers=50))
    res = pipe.process_cloud(line_cloud(), 0.0)
    assert res.plane is None
    assert res.wall is None
    assert "lie along a line" in res.error
    assert "degenerate" in res.error


def test_a_large_collinear_cloud_is_refused_through_the_sample() -> None:
    pipe = RowPipeline(PipelineConfig(filter="none"))
    res = pipe.process_cloud(line_cloud(n=20_000), 0.0)  # every 4th point is checked, then the whole cloud
    assert res.plane is None
    assert "inliers lie along a line (spread across it 0.10 mm" in res.error


def test_a_wall_still_fits() -> None:
    res = RowPipeline(PipelineConfig(filter="none")).process_cloud(wall_cloud(0.6, 0.0), 0.0)
    assert res.wall is not None
    assert res.error == ""


def test_without_received_s_repeated_identical_frames_are_used() -> None:
    pipe = RowPipeline(PipelineConfig(filter="none"))
    cloud = wall_cloud(0.6, 0.0)
    for k in range(5):
        res = pipe.process_cloud(cloud, k / 30)
        assert res.wall is not None
        assert res.cause is None


def test_a_frozen_live_stream_stops() -> None:
    pipe = RowPipeline(PipelineConfig(filter="none"))
    rng = np.random.default_rng(1)
    first = pipe.process_cloud(wall_cloud(0.6, 0.0, noise_m=0.002, rng=rng), 0.0, received_s=0.04)
    assert first.cause is None
    frozen = wall_cloud(0.6, 0.0, noise_m=0.002, rng=rng)
    assert pipe.process_cloud(frozen, 1 / 30, received_s=1 / 30 + 0.04).cause is None
    res = pipe.process_cloud(frozen, 2 / 30, received_s=2 / 30 + 0.04)
    assert res.decision is Decision.STOP
    assert res.cause is StopCause.CAMERA_FROZEN
    assert res.command.is_zero
    assert "frozen" in res.reason


def test_a_late_frame_stops_and_the_stop_is_held() -> None:
    pipe = RowPipeline(PipelineConfig(filter="none"))
    rng = np.random.default_rng(2)
    assert pipe.process_cloud(wall_cloud(0.6, 0.0, noise_m=0.002, rng=rng), 0.0, received_s=0.04).cause is None
    late = pipe.process_cloud(wall_cloud(0.6, 0.0, noise_m=0.002, rng=rng), 1 / 30, received_s=1 / 30 + 0.5)
    assert late.cause is StopCause.CAMERA_LATE
    assert "late" in late.reason
    held = pipe.process_cloud(wall_cloud(0.6, 0.0, noise_m=0.002, rng=rng), 0.6, received_s=0.64)
    assert held.cause is StopCause.CAMERA_LATE
    assert "held" in held.reason
    again = pipe.process_cloud(wall_cloud(0.6, 0.0, noise_m=0.002, rng=rng), 1.5, received_s=1.54)
    assert again.cause is None
    assert again.wall is not None


def test_a_clock_jump_latches_without_an_exception() -> None:
    pipe = RowPipeline(PipelineConfig(filter="none"))
    rng = np.random.default_rng(3)
    pipe.process_cloud(wall_cloud(0.6, 0.0, noise_m=0.002, rng=rng), 10.0, received_s=10.04)
    back = pipe.process_cloud(wall_cloud(0.6, 0.0, noise_m=0.002, rng=rng), 1.0, received_s=1.04)
    assert back.cause is StopCause.CLOCK_JUMP
    later = pipe.process_cloud(wall_cloud(0.6, 0.0, noise_m=0.002, rng=rng), 1.1, received_s=1.14)
    assert later.cause is StopCause.CLOCK_JUMP
    assert later.decision is Decision.STOP
    pipe.reset()
    fresh = pipe.process_cloud(wall_cloud(0.6, 0.0, noise_m=0.002, rng=rng), 1.2, received_s=1.24)
    assert fresh.cause is None
