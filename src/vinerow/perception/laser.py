"""Region minima of a 2D laser scan, for the thesis wall follower (Appendix B.1 lines 26-36).

B.1 splits the 720 beams of the Gazebo hokuyo (180 degrees, beam 0 on the
robot's right) into five regions and keeps each region's minimum, clipped
at 10 m::

    right  = min(min(ranges[0:143]), 10)      B.1 line 29
    fright = min(min(ranges[144:287]), 10)    B.1 line 30
    front  = min(min(ranges[288:431]), 10)    B.1 line 31 (illegible in the thesis text; the pattern)
    fleft  = min(min(ranges[432:575]), 10)    B.1 line 32
    left   = min(min(ranges[576:719]), 10)    B.1 line 33 (illegible in the thesis text; the pattern)

Python slices exclude their end, so the listing never looks at beams 143,
287, 431, 575 and 719 (one beam per region, a 0.25-degree blind ray at each
border).  vinerow's default splits the scan into five equal parts that
cover every beam, for any beam count; ``faithful=True`` uses the listing's
slices (and needs at least 576 beams).  A NaN range (no return on some
drivers) counts as "nothing within range"; Python's ``min`` would return
NaN or ignore it depending on where it sits in the list.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from vinerow.errors import ConfigError, InputError

REGION_NAMES = ("right", "fright", "front", "fleft", "left")
THESIS_SLICES = ((0, 143), (144, 287), (288, 431), (432, 575), (576, 719))  # B.1 lines 29-33
MAX_RANGE_M = 10.0  # B.1 lines 29-33: min(..., 10)


@dataclass(frozen=True)
class LaserRegions:
    """Minimum range (m) in each of the five B.1 regions, right to left."""

    right: float
    fright: float
    front: float
    fleft: float
    left: float

    def as_dict(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in REGION_NAMES}


def region_minima(ranges: ArrayLike, max_range_m: float = MAX_RANGE_M, faithful: bool = False) -> LaserRegions:
    """The five region minima of a scan ordered right to left (``angle_min = -90 deg``), clipped at ``max_range_m``.

    Raises :class:`InputError` for a scan that is not a 1-D array of at least
    5 numbers (576 with ``faithful``), or that holds negative ranges.
    """
    if not (isinstance(max_range_m, (int, float)) and math.isfinite(max_range_m) and max_range_m > 0):
        raise ConfigError(f"max_range_m must be a positive finite number, got {max_range_m!r}")
    try:
        r = np.asarray(ranges, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"laser ranges must be numbers: {exc}") from None
    if r.ndim != 1:
        raise InputError(f"laser ranges must be a 1-D array, got shape {r.shape}")
    need = THESIS_SLICES[-1][0] + 1 if faithful else len(REGION_NAMES)
    if r.size < need:
        raise InputError(f"laser scan has {r.size} beams; need at least {need}")
    if np.any(r < 0):
        raise InputError("laser ranges must not be negative")
    r = np.where(np.isnan(r), np.inf, r)
    parts = [r[a:b] for a, b in THESIS_SLICES] if faithful else list(np.array_split(r, len(REGION_NAMES)))
    mins = [min(float(p.min()) if p.size else math.inf, float(max_range_m)) for p in parts]
    return LaserRegions(*mins)
