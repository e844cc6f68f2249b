"""vinerow.perception: the vine wall from a camera frame (crop box, RANSAC plane fit, plane quality) and
from a laser scan (the thesis's five regions).

Pure functions of arrays; nothing here knows about ROS, files or time.  Names
are imported lazily: ``import vinerow.perception`` stays cheap and numba
compiles the plane-fit kernels only when :func:`fit_plane` is first used.

    >>> from vinerow.perception import fit_plane, PlaneConfig   # doctest: +SKIP
    >>> plane = fit_plane(points, PlaneConfig())                  # doctest: +SKIP
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinerow import lazy_exports

if TYPE_CHECKING:
    from vinerow.perception.crop import CropBox, crop_mask, crop_points
    from vinerow.perception.laser import LaserRegions, region_minima
    from vinerow.perception.plane import PlaneConfig, fit_plane, warm_up
    from vinerow.perception.quality import PlaneQuality, QualityConfig, plane_quality

_EXPORTS = {
    "CropBox": "vinerow.perception.crop",
    "crop_mask": "vinerow.perception.crop",
    "crop_points": "vinerow.perception.crop",
    "PlaneConfig": "vinerow.perception.plane",
    "fit_plane": "vinerow.perception.plane",
    "warm_up": "vinerow.perception.plane",
    "QualityConfig": "vinerow.perception.quality",
    "PlaneQuality": "vinerow.perception.quality",
    "plane_quality": "vinerow.perception.quality",
    "LaserRegions": "vinerow.perception.laser",
    "region_minima": "vinerow.perception.laser",
}
__all__ = [
    "CropBox",
    "LaserRegions",
    "PlaneConfig",
    "PlaneQuality",
    "QualityConfig",
    "crop_mask",
    "crop_points",
    "fit_plane",
    "plane_quality",
    "region_minima",
    "warm_up",
]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
