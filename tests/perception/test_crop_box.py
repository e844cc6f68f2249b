"""CropBox, crop_mask, crop_points: thesis defaults, open intervals, NaN handling, bad values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vinerow.errors import ConfigError, InvalidCloud
from vinerow.perception.crop import CropBox, crop_mask, crop_points


def test_thesis_defaults() -> None:
    box = CropBox()
    assert box.z_m == (0.1, 1.0)  # B.3 lines 59-60
    assert box.y_m == (-0.6, 0.3)  # B.3 lines 61-62
    assert box.x_m == (-math.inf, math.inf)
    assert box.bounds() == (-math.inf, math.inf, -0.6, 0.3, 0.1, 1.0)


def test_open_intervals_and_nan() -> None:
    pts = np.array(
        [
            [0.0, 0.0, 0.5],  # inside
            [0.0, 0.0, 0.1],  # on the z boundary: out (strict GT)
            [0.0, 0.0, 1.0],  # on the z boundary: out (strict LT)
            [0.0, 0.3, 0.5],  # on the y boundary: out
            [0.0, -0.6, 0.5],  # on the y boundary: out
            [5.0, -0.59, 0.99],  # x free
            [np.nan, 0.0, 0.5],
            [0.0, np.nan, 0.5],
            [0.0, 0.0, np.nan],
            [np.inf, 0.0, 0.5],
            [0.0, 0.0, 0.05],
        ],
        dtype=np.float32,
    )
    mask = crop_mask(pts, CropBox())
    assert mask.tolist() == [True, False, False, False, False, True, False, False, False, False, False]
    np.testing.assert_array_equal(crop_points(pts, CropBox()), pts[[0, 5]])
    # no box: every finite point
    assert crop_mask(pts, None).tolist() == [True] * 6 + [False] * 4 + [True]


def test_organized_shape_kept() -> None:
    pts = np.zeros((4, 5, 3), dtype=np.float32)
    pts[..., 2] = 0.5
    pts[0, 0] = np.nan
    mask = crop_mask(pts, CropBox())
    assert mask.shape == (4, 5)
    assert mask.sum() == 19
    out = crop_points(pts, CropBox())
    assert out.shape == (19, 3)
    assert out.dtype == np.float32


def test_custom_box() -> None:
    box = CropBox(z_m=(0.2, 0.4), y_m=(-1.0, 1.0), x_m=(0.0, 1.0))
    pts = np.array([[0.5, 0.0, 0.3], [-0.5, 0.0, 0.3], [0.5, 0.0, 0.5]], dtype=np.float64)
    assert crop_mask(pts, box).tolist() == [True, False, False]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"z_m": (1.0, 0.1)},
        {"z_m": (0.5, 0.5)},
        {"y_m": (math.nan, 0.3)},
        {"x_m": (0.0,)},
        {"z_m": ("a", 1.0)},
    ],
)
def test_bad_box(kwargs: dict) -> None:
    with pytest.raises(ConfigError):
        CropBox(**kwargs)


def test_bad_cloud() -> None:
    with pytest.raises(InvalidCloud):
        crop_mask(np.zeros((3, 2), np.float32), CropBox())
    with pytest.raises(InvalidCloud):
        crop_points(np.zeros((3, 3), np.int64), CropBox())
