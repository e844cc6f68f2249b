"""perception.quality: how much of the view along the row a plane's inliers cover."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.errors import ConfigError, InvalidCloud
from vinerow.perception.crop import CropBox
from vinerow.perception.quality import PlaneQuality, QualityConfig, plane_quality
from vinerow.records import Plane

W, H = 64, 48


def frontal_wall(depth_m: float, visible_from: float = 0.0, behind_m: float | None = None) -> np.ndarray:
    """Organized cloud of a wall at ``z = depth_m`` (camera frame) in the columns from ``visible_from`` (0..1).

    The other columns see ``behind_m`` (a farther plane) or nothing (NaN).
    """
    fx = W / (2 * math.tan(math.radians(87 / 2)))
    fy = H / (2 * math.tan(math.radians(58 / 2)))
    u, v = np.meshgrid(np.arange(W) - W / 2 + 0.5, np.arange(H) - H / 2 + 0.5)
    rays = np.stack([u / fx, v / fy, np.ones_like(u)], axis=-1)
    pts = rays * depth_m
    cut = round(visible_from * W)
    if behind_m is None:
        pts[:, :cut] = np.nan
    else:
        pts[:, :cut] = rays[:, :cut] * behind_m
    return pts.astype(np.float32)


def wall_plane(depth_m: float) -> Plane:
    return Plane(normal=np.array([0.0, 0.0, -1.0]), offset_m=depth_m, inliers=0, points=0, rms_m=0.0)


def test_a_full_wall_covers_the_whole_view() -> None:
    q = plane_quality(frontal_wall(0.4), wall_plane(0.4), CropBox())
    assert isinstance(q, PlaneQuality)
    assert q.coverage == pytest.approx(1.0)
    assert q.inliers == W * H
    assert q.extent_m == pytest.approx(2 * 0.4 * math.tan(math.radians(43.5)), rel=0.05)


@settings(max_examples=30, derandomize=True, deadline=None)
@given(st.floats(0.1, 0.9))
def test_a_wall_ending_in_the_view_covers_the_visible_fraction(visible_from: float) -> None:
    cloud = frontal_wall(0.4, visible_from, behind_m=0.8)
    q = plane_quality(cloud, wall_plane(0.4), CropBox())
    assert q.coverage == pytest.approx(1.0 - round(visible_from * W) / W, abs=1e-9)
    # unorganized: extent over the view's width at the plane's depth, about the same
    qu = plane_quality(cloud.reshape(-1, 3), wall_plane(0.4), CropBox())
    assert qu.coverage == pytest.approx(q.coverage, abs=0.08)


def test_points_outside_the_crop_do_not_count() -> None:
    cloud = frontal_wall(0.4)
    assert plane_quality(cloud, wall_plane(0.4), CropBox(z_m=(0.5, 1.0))).coverage == 0.0
    assert plane_quality(cloud, wall_plane(0.4), None).coverage == pytest.approx(1.0)


def test_a_horizontal_plane_has_no_coverage() -> None:
    ground = Plane(normal=np.array([0.0, -1.0, 0.0]), offset_m=0.7, inliers=0, points=0, rms_m=0.0)
    assert plane_quality(frontal_wall(0.4), ground, None).coverage == 0.0


def test_an_empty_cloud_has_no_coverage() -> None:
    empty = np.full((H, W, 3), np.nan, dtype=np.float32)
    assert plane_quality(empty, wall_plane(0.4), None).coverage == 0.0
    assert plane_quality(empty.reshape(-1, 3), wall_plane(0.4), None).coverage == 0.0


def test_bad_inputs_raise_typed_errors() -> None:
    with pytest.raises(InvalidCloud):
        plane_quality(np.zeros((4, 2)), wall_plane(0.4))
    with pytest.raises(InvalidCloud):
        plane_quality(np.zeros((4, 3), dtype=np.int32), wall_plane(0.4))
    with pytest.raises(InvalidCloud):
        plane_quality(frontal_wall(0.4), "plane")  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        plane_quality(frontal_wall(0.4), wall_plane(0.4), None, "cfg")  # type: ignore[arg-type]


@pytest.mark.parametrize("kwargs", [
    {"threshold_m": 0.0}, {"threshold_m": math.nan}, {"min_column_inliers": 0}, {"min_column_inliers": True},
    {"min_column_inliers": 1.5}, {"hfov_deg": 0.0}, {"hfov_deg": 180.0}, {"up_camera": (0.0, 0.0, 0.0)},
    {"up_camera": (0.0, 1.0)}, {"up_camera": (math.nan, 1.0, 0.0)},
])
def test_bad_config_raises(kwargs: dict[str, object]) -> None:
    with pytest.raises(ConfigError):
        QualityConfig(**kwargs)  # type: ignore[arg-type]
