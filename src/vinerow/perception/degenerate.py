"""Is a fitted plane determined by its points?  A check after :func:`~vinerow.perception.plane.fit_plane`.

RANSAC reports any plane through a line of points (a post, a wire, a single
scan line) with every point an inlier: the plane may turn freely about the
line.  The fit is only meaningful when the inliers also spread across the
line, beyond the inlier band.  :func:`plane_support_width_m` measures that
spread (the second principal standard deviation of the inliers, in metres)
and :func:`check_plane_support` raises :class:`~vinerow.errors.PlaneNotFound`
when it is below the inlier threshold.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vinerow.errors import PlaneNotFound
from vinerow.perception.crop import CropBox, crop_points
from vinerow.records import Plane


def plane_support_width_m(points: NDArray[np.floating], plane: Plane, threshold_m: float,
                          crop: CropBox | None = None) -> float:
    """Second principal standard deviation (m) of the finite points in ``crop`` within ``threshold_m`` of ``plane``.

    0.0 when fewer than three such points exist.
    """
    rows = crop_points(points, crop).astype(np.float64)
    normal = np.asarray(plane.normal, dtype=np.float64)
    inliers = rows[np.abs(rows @ normal + plane.offset_m) <= threshold_m]
    if inliers.shape[0] < 3:
        return 0.0
    centred = inliers - inliers.mean(axis=0)
    spread = np.linalg.svd(centred, compute_uv=False) / np.sqrt(inliers.shape[0])
    return float(spread[1])


def check_plane_support(points: NDArray[np.floating], plane: Plane, threshold_m: float,
                        crop: CropBox | None = None) -> None:
    """Raise :class:`PlaneNotFound` if the inliers lie along a line (their width is under ``threshold_m``)."""
    width = plane_support_width_m(points, plane, threshold_m, crop)
    if width < threshold_m:
        raise PlaneNotFound(
            f"the {plane.inliers} inliers lie along a line (spread across it {width * 1e3:.2f} mm, under the "
            f"{threshold_m * 1e3:g} mm inlier threshold): the plane is not determined (degenerate cloud)"
        )
