"""The thesis crop box in the camera optical frame (Appendix B.3 lines 57-70).

The thesis keeps points with ``0.1 < z < 1.0`` and ``-0.6 < y < 0.3`` (PCL
``ConditionAnd`` with strict GT/LT comparisons, so open intervals) and
leaves x free.  NaN or infinite points are never inside the box.

:func:`crop_mask` and :func:`crop_points` are for users and tests (and for
republishing the cropped cloud on ``/wallinfo/pc``); the plane fit does not
call them: it folds the same test into its own passes without a copy.  The
bounds are compared in the cloud's own precision (float32 for camera
clouds), exactly as the fit's kernels compare them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vinerow.errors import ConfigError, InvalidCloud


def _check_interval(value: tuple[float, float], name: str) -> None:
    if len(value) != 2:
        raise ConfigError(f"CropBox.{name} must be a (min, max) pair, got {value!r}")
    lo, hi = value
    if not all(isinstance(v, (int, float)) and not math.isnan(v) for v in (lo, hi)):
        raise ConfigError(f"CropBox.{name} bounds must be numbers, got {value!r}")
    if not lo < hi:
        raise ConfigError(f"CropBox.{name} must have min < max, got {value!r}")


@dataclass(frozen=True)
class CropBox:
    """Open intervals (metres, camera optical frame: x right, y down, z forward) a point must lie in."""

    z_m: tuple[float, float] = (0.1, 1.0)  # B.3 lines 59-60: z GT 0.1, z LT 1.0
    y_m: tuple[float, float] = (-0.6, 0.3)  # B.3 lines 61-62: y LT 0.3, y GT -0.6
    x_m: tuple[float, float] = (-math.inf, math.inf)  # the thesis does not limit x

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "z_m"):
            _check_interval(getattr(self, name), name)

    def bounds(self) -> tuple[float, float, float, float, float, float]:
        """``(x_min, x_max, y_min, y_max, z_min, z_max)``."""
        return (
            float(self.x_m[0]),
            float(self.x_m[1]),
            float(self.y_m[0]),
            float(self.y_m[1]),
            float(self.z_m[0]),
            float(self.z_m[1]),
        )


NO_CROP_BOUNDS = (-math.inf, math.inf, -math.inf, math.inf, -math.inf, math.inf)


def as_point_rows(points: object) -> NDArray[np.floating]:
    """Check a cloud and view it as ``(N, 3)`` rows (no copy for C-contiguous float32/float64 input).

    Accepts ``(H, W, 3)`` organized or ``(N, 3)`` clouds of float32 or
    float64.  Raises :class:`InvalidCloud` for anything else.
    """
    if not isinstance(points, np.ndarray):
        raise InvalidCloud(f"point cloud must be a numpy array, got {type(points).__name__}")
    if points.dtype not in (np.float32, np.float64):
        raise InvalidCloud(f"point cloud must be float32 or float64, got dtype {points.dtype}")
    if points.ndim not in (2, 3) or points.shape[-1] != 3:
        raise InvalidCloud(f"point cloud must have shape (H, W, 3) or (N, 3), got {points.shape}")
    rows = points.reshape(-1, 3)
    if not rows.flags.c_contiguous:
        rows = np.ascontiguousarray(rows)
    return rows


def crop_mask(points: NDArray[np.floating], box: CropBox | None = None) -> NDArray[np.bool_]:
    """Boolean mask (shape ``points.shape[:-1]``) of the finite points inside ``box`` (None: all finite points)."""
    rows = as_point_rows(points)
    b = np.asarray(box.bounds() if box is not None else NO_CROP_BOUNDS, dtype=rows.dtype)
    x, y, z = rows[:, 0], rows[:, 1], rows[:, 2]
    with np.errstate(invalid="ignore"):
        mask = (x > b[0]) & (x < b[1]) & (y > b[2]) & (y < b[3]) & (z > b[4]) & (z < b[5])
    out: NDArray[np.bool_] = mask.reshape(points.shape[:-1])
    return out


def crop_points(points: NDArray[np.floating], box: CropBox | None = None) -> NDArray[np.float32]:
    """``(N, 3)`` float32 copy of the finite points inside ``box`` (None: all finite points)."""
    rows = as_point_rows(points)
    mask = crop_mask(rows, box)
    return np.ascontiguousarray(rows[mask], dtype=np.float32)
