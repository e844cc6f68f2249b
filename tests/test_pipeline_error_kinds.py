"""pipeline.error_kind: the reason a frame gave no usable wall, as a short key to count (ROS diagnostics)."""

from __future__ import annotations

import numpy as np
import pytest

from support import wall
from vinerow.pipeline import ERROR_KINDS, PipelineConfig, RowPipeline, error_kind


def wall_cloud(depth_m: float, visible: float = 1.0, h: int = 48, w: int = 64) -> np.ndarray:
    """A frontal wall ``depth_m`` in front of the camera; only the left ``visible`` fraction of the columns."""
    x, y = np.meshgrid(np.linspace(-0.3, 0.3, w), np.linspace(-0.4, 0.2, h))
    pts = np.stack([x, y, np.full_like(x, depth_m)], axis=-1).astype(np.float32)
    pts[:, int(visible * w):] = np.nan
    return pts


def ground_cloud() -> np.ndarray:
    x, z = np.meshgrid(np.linspace(-0.5, 0.5, 60), np.linspace(0.2, 0.9, 40))
    return np.stack([x, np.full_like(x, 0.2), z], axis=-1).astype(np.float32)


@pytest.mark.parametrize(("cloud", "config", "kind"), [
    (wall_cloud(0.4), PipelineConfig(), ""),
    (np.full((8, 8, 3), np.nan, np.float32), PipelineConfig(), None),  # no finite point: invalid or no plane
    (ground_cloud(), PipelineConfig(), "tilted"),
    (wall_cloud(0.4, visible=0.3), PipelineConfig(), "partial"),
    (wall_cloud(0.4), PipelineConfig(min_inliers=10_000), "few_inliers"),
])
def test_error_kind_of_each_rejection(cloud: np.ndarray, config: PipelineConfig, kind: str | None) -> None:
    res = RowPipeline(config).process_cloud(cloud, 0.0)
    got = error_kind(res.error)
    if kind is None:
        assert got in ("invalid_cloud", "no_plane"), res.error
    else:
        assert got == kind, res.error
    assert (got == "") == (res.wall is not None)


def test_error_kind_no_wall_other_and_every_key_distinct() -> None:
    pipe = RowPipeline()
    assert error_kind(pipe.process_wall(None, 0.0).error) == "no_wall"
    assert error_kind(pipe.process_wall(wall(0.6, 0.0), 0.1).error) == ""
    assert error_kind("something new: x") == "other"
    assert error_kind("") == ""
    kinds = [k for _, k in ERROR_KINDS]
    assert len(set(kinds)) == len(kinds)
    assert "" not in kinds
    assert "other" not in kinds
