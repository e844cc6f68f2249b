"""Factories shared by several test modules (on the path through pytest's ``pythonpath = ["tests"]``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from vinerow.records import WallMeasurement
from vinerow.vehicle.teleop import JoyState

REPO_ROOT = Path(__file__).resolve().parents[1]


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


def joy_arrays(axes: dict[int, float] | None = None, buttons: tuple[int, ...] = ()) -> tuple[tuple[float, ...],
                                                                                               tuple[int, ...]]:
    """The 8 axes and 15 buttons of a thesis gamepad message: triggers at rest (1.0), ``axes`` and ``buttons`` set."""
    a = [0.0] * 8
    a[4] = a[5] = 1.0  # triggers at rest
    for i, v in (axes or {}).items():
        a[i] = v
    b = [0] * 15
    for i in buttons:
        b[i] = 1
    return tuple(a), tuple(b)


def joy(t: float = 0.0, axes: dict[int, float] | None = None, buttons: tuple[int, ...] = ()) -> JoyState:
    """A :class:`JoyState` at ``t`` (see :func:`joy_arrays`)."""
    return JoyState(t, *joy_arrays(axes, buttons))
