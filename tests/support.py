"""Factories shared by several test modules (on the path through pytest's ``pythonpath = ["tests"]``)."""

from __future__ import annotations

import math

import numpy as np

from vinerow.records import WallMeasurement


def wall(distance_m: float, heading_deg: float, stamp_s: float = 0.0) -> WallMeasurement:
    """A vertical wall on the robot's right as the default mount sees it (camera 0.7 m up); NaN heading allowed."""
    h = math.radians(heading_deg) if math.isfinite(heading_deg) else 0.0
    n = np.array([-math.sin(h), -math.cos(h), 0.0])
    return WallMeasurement(
        stamp_s=stamp_s,
        distance_m=distance_m,
        thesis_distance_m=math.hypot(distance_m, 0.7),
        nx=float(n[0]),
        heading_deg=heading_deg,
        normal_base=n,
        point_base=np.array([0.0, -distance_m, 0.7]),
    )
