"""perception.degenerate: a plane through a line of points is not a plane."""

from __future__ import annotations

import numpy as np
import pytest

from vinerow.errors import PlaneNotFound
from vinerow.perception.degenerate import check_plane_support, plane_support_width_m
from vinerow.perception.plane import PlaneConfig, fit_plane


def _line(noise_m: float, rng: np.random.Generator) -> np.ndarray:
    t = np.linspace(0.0, 0.5, 200)
    return np.column_stack([t - 0.2, 0.05 + 0 * t, 0.5 + 0.2 * t]) + rng.normal(0.0, noise_m, (200, 3))


def test_a_line_with_tenth_of_a_millimetre_noise_is_refused(rng: np.random.Generator) -> None:
    points = _line(1e-4, rng)
    config = PlaneConfig(crop=None)
    plane = fit_plane(points, config, rng)
    assert plane.inliers == 200  # RANSAC alone is fooled
    assert plane_support_width_m(points, plane, config.threshold_m) < 1e-3
    with pytest.raises(PlaneNotFound, match="along a line"):
        check_plane_support(points, plane, config.threshold_m)


def test_a_wall_passes(rng: np.random.Generator) -> None:
    x, y = np.meshgrid(np.linspace(-0.3, 0.3, 30), np.linspace(-0.4, 0.2, 20))
    points = np.stack([x, y, 0.6 + 0.1 * x + rng.normal(0, 0.002, x.shape)], axis=-1).reshape(-1, 3)
    config = PlaneConfig(crop=None)
    plane = fit_plane(points, config, rng)
    assert plane_support_width_m(points, plane, config.threshold_m) > 0.1
    check_plane_support(points, plane, config.threshold_m)
