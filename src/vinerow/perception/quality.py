"""How much of the view a fitted plane covers: reject partial planes at the edges of gaps.

Not in the thesis.  A side-looking camera driving into a gap of missing vines
sees, for a few frames, only part of the canopy face plus what lies behind the
gap (the canopy's end face, trunks, posts).  RANSAC still returns a plane, and
when the face covers only a small part of the view that plane is often the end
face or a mixture, at the wrong distance or heading (docs/control.md, "Gaps").

:func:`plane_coverage` measures how much of the view *along the row* holds
inliers of the plane:

* organized clouds ``(H, W, 3)``: the fraction of the image columns (one
  column is one direction along the row for a side-looking camera) that hold at
  least ``min_column_inliers`` inliers;
* unorganized clouds ``(N, 3)``: the inliers' extent along the row direction
  (the horizontal direction in the plane, 2nd to 98th percentile; organized clouds report the full extent) over the
  width the camera's horizontal field of view spans at the plane's depth.

A full face covers the whole view (about 1.0 with 30 % of the pixels
dropped); a face that ends in the middle of the view about the visible
fraction.  :func:`plane_quality` bundles it with the inlier count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from vinerow.checks import check_in_range, check_integer, check_positive
from vinerow.errors import ConfigError, InvalidCloud
from vinerow.perception.crop import CropBox, as_point_rows
from vinerow.records import Plane


@dataclass(frozen=True)
class QualityConfig:
    """Settings of :func:`plane_coverage` (vinerow design, not in the thesis)."""

    threshold_m: float = 0.01  # inlier distance; B.3 line 75, the RANSAC threshold
    min_column_inliers: int = 3  # an image column counts as covered with at least this many inliers
    hfov_deg: float = 87.0  # D435 depth field of view (datasheet), for unorganized clouds
    up_camera: tuple[float, float, float] = (0.0, -1.0, 0.0)  # vertical in the camera optical frame (y down)

    def __post_init__(self) -> None:
        check_positive(self.threshold_m, "QualityConfig.threshold_m")
        check_integer(self.min_column_inliers, "QualityConfig.min_column_inliers", minimum=1)
        check_in_range(self.hfov_deg, "QualityConfig.hfov_deg", 0.0, 180.0, low_open=True, high_open=True)
        up = np.asarray(self.up_camera, dtype=float)
        if up.shape != (3,) or not np.all(np.isfinite(up)) or float(np.linalg.norm(up)) < 1e-9:
            raise ConfigError(f"QualityConfig.up_camera must be a non-zero 3-vector, got {self.up_camera!r}")


@dataclass(frozen=True)
class PlaneQuality:
    """``coverage`` in [0, 1]: fraction of the view along the row that holds the plane's inliers."""

    coverage: float
    inliers: int  # inliers counted here (finite, inside the crop, within threshold_m)
    extent_m: float  # inliers' extent along the row direction (organized: min-max; unorganized: 2nd-98th pct)


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _column_counts(points, normal, offset, threshold, bounds, along):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Inliers per image column of an organized cloud, their total, and their min/max along the row.

    Branch-free over a flat view of each image row (selects, per-column minima and maxima reduced at the
    end), so that LLVM vectorises it; the same float64 arithmetic per point, in the same order, as a plain
    loop with ``continue`` (no fast-math: the counts and extremes are exact and order-independent).
    """
    h, w = points.shape[0], points.shape[1]
    counts = np.zeros(w, dtype=np.int64)
    lo_col = np.full(w, np.inf)
    hi_col = np.full(w, -np.inf)
    n0, n1, n2 = normal[0], normal[1], normal[2]
    a0, a1, a2 = along[0], along[1], along[2]
    b0, b1, b2, b3, b4, b5 = bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5]
    flat = points.reshape(points.size)
    for v in range(h):
        row = flat[3 * w * v : 3 * w * (v + 1)]
        for u in range(w):
            x = float(row[3 * u])
            y = float(row[3 * u + 1])
            z = float(row[3 * u + 2])
            ok = (x > b0) & (x < b1) & (y > b2) & (y < b3) & (z > b4) & (z < b5)  # NaN fails every comparison
            r = n0 * x + n1 * y + n2 * z + offset
            m = ok & (abs(r) < threshold)
            counts[u] += np.int64(m)
            s = a0 * x + a1 * y + a2 * z
            lo = lo_col[u]
            hi = hi_col[u]
            lo_col[u] = s if (m & (s < lo)) else lo
            hi_col[u] = s if (m & (s > hi)) else hi
    total = 0
    lo = np.inf
    hi = -np.inf
    for u in range(w):
        total += counts[u]
        lo = min(lo, lo_col[u])
        hi = max(hi, hi_col[u])
    return counts, total, lo, hi


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _covered_columns(points, normal, offset, threshold, bounds, need):  # type: ignore[no-untyped-def]  # pragma: no cover
    """How many image columns hold at least ``need`` inliers: the coverage count of :func:`_column_counts`.

    The same per-point test, but each band of 16 columns is read row by row only until every column in it has
    its ``need`` inliers: on a wall that fills the view that is a few rows, not the frame; a column that never
    gets there is read to the bottom (the worst case reads the frame once, as :func:`_column_counts` does).
    """
    h, w = points.shape[0], points.shape[1]
    counts = np.zeros(16, dtype=np.int64)
    covered = 0
    for u0 in range(0, w, 16):
        u1 = min(w, u0 + 16)
        for j in range(u1 - u0):
            counts[j] = 0
        left = u1 - u0
        for v in range(h):
            for u in range(u0, u1):
                if counts[u - u0] >= need:
                    continue
                x = float(points[v, u, 0])
                y = float(points[v, u, 1])
                z = float(points[v, u, 2])
                if not (x > bounds[0] and x < bounds[1] and y > bounds[2] and y < bounds[3]
                        and z > bounds[4] and z < bounds[5]):
                    continue  # NaN fails every comparison
                r = normal[0] * x + normal[1] * y + normal[2] * z + offset
                if abs(r) < threshold:
                    counts[u - u0] += 1
                    if counts[u - u0] >= need:
                        left -= 1
            if left == 0:
                break
        covered += (u1 - u0) - left
    return covered


def _inlier_mask(
    points: NDArray[np.floating], plane: Plane, crop: CropBox | None, threshold_m: float
) -> NDArray[np.bool_]:
    p = points.astype(np.float64, copy=False)
    n = np.asarray(plane.normal, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        resid = np.abs(p @ n + float(plane.offset_m))
        mask = resid < threshold_m
        if crop is not None:
            x0, x1, y0, y1, z0, z1 = crop.bounds()
            x, y, z = p[..., 0], p[..., 1], p[..., 2]
            mask &= (x > x0) & (x < x1) & (y > y0) & (y < y1) & (z > z0) & (z < z1)
    return np.asarray(mask, dtype=bool)


def _checked(points: NDArray[np.floating], plane: Plane, config: QualityConfig) -> NDArray[np.floating]:
    """The cloud as ``(N, 3)`` rows after the argument checks both entry points share."""
    if not isinstance(config, QualityConfig):
        raise ConfigError(f"config must be a QualityConfig, got {type(config).__name__}")
    if not isinstance(plane, Plane):
        raise InvalidCloud(f"plane must be a Plane, got {type(plane).__name__}")
    return as_point_rows(points)  # validates shape and dtype


def plane_quality(
    points: NDArray[np.floating],
    plane: Plane,
    crop: CropBox | None = None,
    config: QualityConfig = QualityConfig(),
) -> PlaneQuality:
    """Coverage of ``plane`` in the cloud it was fitted to (camera optical frame; ``crop`` as in the fit).

    Raises :class:`~vinerow.errors.InvalidCloud` for a bad cloud.
    """
    rows = _checked(points, plane, config)
    n = np.asarray(plane.normal, dtype=np.float64)
    up = np.asarray(config.up_camera, dtype=np.float64)
    along = np.cross(n, up)
    norm = float(np.linalg.norm(along))
    if norm < 1e-6:  # a horizontal plane (ground): no row direction, no coverage
        return PlaneQuality(coverage=0.0, inliers=0, extent_m=0.0)
    along /= norm
    if points.ndim == 3:
        bounds = np.array(crop.bounds() if crop is not None else (-np.inf, np.inf) * 3, dtype=np.float64)
        counts, total, lo, hi = _column_counts(np.ascontiguousarray(points), n, float(plane.offset_m),
                                               float(config.threshold_m), bounds, along)
        covered = int(np.count_nonzero(counts >= config.min_column_inliers))
        count = int(total)
        extent = float(hi - lo) if count >= 2 else 0.0
        return PlaneQuality(coverage=covered / float(points.shape[1]), inliers=count, extent_m=extent)
    mask = _inlier_mask(rows, plane, crop, config.threshold_m)
    count = int(mask.sum())
    if count < 2:
        return PlaneQuality(coverage=0.0, inliers=count, extent_m=0.0)
    inl = rows[mask].astype(np.float64)
    lo_s, hi_s = np.percentile(inl @ along, [2.0, 98.0])
    extent = float(hi_s - lo_s)
    depth = float(np.median(inl[:, 2]))
    view = 2.0 * depth * math.tan(math.radians(config.hfov_deg) / 2.0)
    coverage = min(1.0, extent / view) if view > 0 else 0.0
    return PlaneQuality(coverage=coverage, inliers=count, extent_m=extent)


def plane_coverage(
    points: NDArray[np.floating],
    plane: Plane,
    crop: CropBox | None = None,
    config: QualityConfig = QualityConfig(),
) -> float:
    """``plane_quality(points, plane, crop, config).coverage``, without counting what the coverage does not need.

    For organized clouds each band of image columns is read only until every column in it is covered (a few
    rows of a wall that fills the view; the whole frame at worst); the same value, exactly.  Unorganized
    clouds go through :func:`plane_quality`.  Raises :class:`~vinerow.errors.InvalidCloud` for a bad cloud.
    """
    _checked(points, plane, config)
    if points.ndim != 3:
        return plane_quality(points, plane, crop, config).coverage
    n = np.asarray(plane.normal, dtype=np.float64)
    (nx, ny, nz), (ux, uy, uz) = (float(c) for c in n), (float(c) for c in config.up_camera)
    if math.sqrt((ny * uz - nz * uy) ** 2 + (nz * ux - nx * uz) ** 2 + (nx * uy - ny * ux) ** 2) < 1e-6:
        return 0.0  # a horizontal plane (ground): no row direction, no coverage (as plane_quality)
    bounds = np.array(crop.bounds() if crop is not None else (-np.inf, np.inf) * 3, dtype=np.float64)
    covered = _covered_columns(np.ascontiguousarray(points), n, float(plane.offset_m), float(config.threshold_m),
                               bounds, int(config.min_column_inliers))
    return int(covered) / float(points.shape[1])
