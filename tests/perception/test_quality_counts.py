"""The compiled coverage counts of perception.quality: against a numpy reference and against each other (exact)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.errors import ConfigError, InvalidCloud
from vinerow.perception.crop import CropBox
from vinerow.perception.quality import QualityConfig, _column_counts, plane_coverage, plane_quality
from vinerow.records import Plane


def _reference(points: np.ndarray, normal: np.ndarray, offset: float, threshold: float, bounds: np.ndarray,
               along: np.ndarray) -> tuple[np.ndarray, int, float, float]:
    p = points.astype(np.float64)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    with np.errstate(invalid="ignore"):
        ok = (x > bounds[0]) & (x < bounds[1]) & (y > bounds[2]) & (y < bounds[3]) & (z > bounds[4]) & (z < bounds[5])
        r = normal[0] * x + normal[1] * y + normal[2] * z + offset
        m = ok & (np.abs(r) < threshold)
    s = (along[0] * x + along[1] * y + along[2] * z)[m]
    lo = float(s.min()) if s.size else np.inf
    hi = float(s.max()) if s.size else -np.inf
    return m.sum(axis=0).astype(np.int64), int(m.sum()), lo, hi


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([np.float32, np.float64]), st.floats(0.0, 0.5),
       st.booleans())
def test_column_counts_equal_the_numpy_reference(seed: int, dtype: type, nan_share: float, crop: bool) -> None:
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(1, 40)), int(rng.integers(1, 50))
    pts = np.column_stack([rng.uniform(-0.5, 0.5, h * w), rng.uniform(-0.7, 0.5, h * w),
                           0.4 + 0.01 * rng.standard_normal(h * w)]).reshape(h, w, 3)
    pts[rng.random((h, w)) < nan_share] = np.nan
    pts = pts.astype(dtype)
    normal = np.array([0.02, -0.01, -1.0])
    normal /= np.linalg.norm(normal)
    along = np.cross(normal, [0.0, -1.0, 0.0])
    along /= np.linalg.norm(along)
    bounds = np.array((-np.inf, np.inf, -0.6, 0.3, 0.1, 1.0) if crop else (-np.inf, np.inf) * 3)
    got = _column_counts(pts, normal, 0.4, 0.01, bounds, along)
    want = _reference(pts, normal, 0.4, 0.01, bounds, along)
    assert np.array_equal(got[0], want[0])
    assert (int(got[1]), float(got[2]), float(got[3])) == want[1:]


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([np.float32, np.float64]), st.floats(0.0, 0.9),
       st.booleans(), st.integers(1, 12), st.floats(0.0, 1.0))
def test_plane_coverage_equals_plane_quality(seed: int, dtype: type, nan_share: float, crop: bool, need: int,
                                             wall_share: float) -> None:
    """The early-exit coverage count gives plane_quality's coverage exactly, partial walls and holes included."""
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(1, 60)), int(rng.integers(1, 70))
    depth = np.where(rng.random((h, w)) < wall_share, 0.4, rng.uniform(0.2, 2.0, (h, w)))
    pts = np.stack([rng.uniform(-0.3, 0.3, (h, w)), rng.uniform(-0.5, 0.2, (h, w)),
                    depth + 0.008 * rng.standard_normal((h, w))], axis=-1)
    pts[rng.random((h, w)) < nan_share] = np.nan
    pts = pts.astype(dtype)
    plane = Plane(np.array([0.0, 0.0, -1.0]), 0.4, 1, 1, 0.0)
    box = CropBox() if crop else None
    config = QualityConfig(min_column_inliers=need)
    assert plane_coverage(pts, plane, box, config) == plane_quality(pts, plane, box, config).coverage


def test_plane_coverage_of_unorganized_clouds_and_horizontal_planes() -> None:
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-0.3, 0.3, (500, 2)), np.full(500, 0.4)]).astype(np.float32)
    wall = Plane(np.array([0.0, 0.0, -1.0]), 0.4, 1, 1, 0.0)
    assert plane_coverage(pts, wall) == plane_quality(pts, wall).coverage
    ground = Plane(np.array([0.0, -1.0, 0.0]), 0.4, 1, 1, 0.0)
    assert plane_coverage(pts.reshape(20, 25, 3), ground) == 0.0


def test_plane_coverage_bad_inputs_raise() -> None:
    wall = Plane(np.array([0.0, 0.0, -1.0]), 0.4, 1, 1, 0.0)
    with pytest.raises(InvalidCloud):
        plane_coverage(np.zeros((4, 4)), wall)
    with pytest.raises(InvalidCloud):
        plane_coverage(np.zeros((4, 4, 3), np.float32), "plane")  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        plane_coverage(np.zeros((4, 4, 3), np.float32), wall, None, "config")  # type: ignore[arg-type]
