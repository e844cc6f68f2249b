"""Ground-truth errors and the metrics table of a simulated run.

Lateral error: the signed horizontal distance from base_link's origin to the
followed canopy face polyline (positive on the outward side, where the robot
drives) minus the set distance (0.6 m, B.4 ``d_des``): positive when the
robot is too far from the canopy.  This is the same quantity as vinerow's
``WallMeasurement.distance_m`` minus ``d_des``.  Heading error: the robot's
yaw minus the face's direction of travel at the closest point (wrapped to
[-180, 180) degrees), positive when the nose turns left, away from a face on
the right.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vinerow.records import FloatArray
from vinerow.sim.world import Face


@dataclass(frozen=True)
class FaceErrors:
    lateral_m: FloatArray  # signed distance to the face minus the set distance
    heading_rad: FloatArray
    along_m: FloatArray  # arc length of the closest face point along the row (0 at the row start)
    inside: np.ndarray  # bool: the closest point is strictly inside the row (not its end caps)


def face_errors(face: Face, x: FloatArray, y: FloatArray, yaw: FloatArray, distance_m: float,
                forward: bool = True) -> FaceErrors:
    """Errors of robot poses against one face polyline (vectorised over the poses).

    ``forward``: the robot drives from the row's start to its end (the left
    face with a right-looking camera); False for the opposite direction.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    yaw = np.asarray(yaw, dtype=np.float64)
    a = face.xy[:-1]
    b = face.xy[1:]
    ab = b - a
    len2 = np.maximum(np.sum(ab * ab, axis=1), 1e-18)
    lat = np.empty(len(x))
    head = np.empty(len(x))
    along = np.empty(len(x))
    inside = np.zeros(len(x), dtype=bool)
    chunk = 512
    for i0 in range(0, len(x), chunk):
        px = x[i0:i0 + chunk, None]
        py = y[i0:i0 + chunk, None]
        u = ((px - a[:, 0]) * ab[:, 0] + (py - a[:, 1]) * ab[:, 1]) / len2
        uc = np.clip(u, 0.0, 1.0)
        qx = a[:, 0] + uc * ab[:, 0]
        qy = a[:, 1] + uc * ab[:, 1]
        d2 = (px - qx) ** 2 + (py - qy) ** 2
        j = np.argmin(d2, axis=1)
        rows = np.arange(len(j))
        dist = np.sqrt(d2[rows, j])
        tx, ty = ab[j, 0], ab[j, 1]
        tn = np.hypot(tx, ty)
        tx, ty = tx / tn, ty / tn
        # outward normal of the segment, oriented like the face's
        nx, ny = ty, -tx
        o = face.outward[j] + face.outward[j + 1]
        flip = np.where(nx * o[:, 0] + ny * o[:, 1] < 0, -1.0, 1.0)
        nx, ny = nx * flip, ny * flip
        side = np.sign((px[:, 0] - qx[rows, j]) * nx + (py[:, 0] - qy[rows, j]) * ny)
        side[side == 0] = 1.0
        lat[i0:i0 + chunk] = side * dist - distance_m
        direction = np.arctan2(ty, tx) if forward else np.arctan2(-ty, -tx)
        head[i0:i0 + chunk] = (yaw[i0:i0 + chunk] - direction + math.pi) % (2 * math.pi) - math.pi
        uj = uc[rows, j]
        along[i0:i0 + chunk] = face.s_m[j] + uj * (face.s_m[j + 1] - face.s_m[j])
        inside[i0:i0 + chunk] = ~(((j == 0) & (u[rows, j] < 0)) | ((j == len(a) - 1) & (u[rows, j] > 1)))
    return FaceErrors(lat, head, along, inside)


def _rms(values: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else math.nan


def summarize_errors(lateral_m: FloatArray, heading_rad: FloatArray) -> dict[str, float]:
    lat = np.abs(np.asarray(lateral_m, dtype=np.float64))
    return {
        "lateral_error_rms_m": _rms(lat),
        "lateral_error_p95_m": float(np.percentile(lat, 95)) if len(lat) else math.nan,
        "lateral_error_max_m": float(lat.max()) if len(lat) else math.nan,
        "heading_error_rms_deg": math.degrees(_rms(np.asarray(heading_rad))) if len(heading_rad) else math.nan,
    }


def count_changes(labels: Sequence[str]) -> int:
    return sum(1 for a, b in itertools.pairwise(labels) if a != b)


def time_per_label(t_s: FloatArray, labels: Sequence[str]) -> dict[str, float]:
    """Seconds spent under each label, each sample holding until the next one."""
    out: dict[str, float] = {}
    if len(t_s) < 2:
        return out
    dt = np.diff(np.asarray(t_s, dtype=np.float64))
    for label, d in zip(labels[:-1], dt, strict=True):
        out[label] = out.get(label, 0.0) + float(d)
    return {k: round(v, 3) for k, v in sorted(out.items())}


def path_length_m(x: FloatArray, y: FloatArray) -> float:
    return float(np.sum(np.hypot(np.diff(x), np.diff(y)))) if len(x) > 1 else 0.0


def metrics_table(metrics: dict[str, Any]) -> str:
    """A plain-text two-column table of the scalar metrics, for the terminal."""
    lines = []
    width = max((len(k) for k in metrics), default=10)
    for key, value in metrics.items():
        if isinstance(value, float):
            text = "nan" if not math.isfinite(value) else f"{value:.4g}"
        elif isinstance(value, dict):
            text = ", ".join(f"{k} {v:.1f}s" if isinstance(v, float) else f"{k} {v}" for k, v in value.items())
        elif isinstance(value, list):
            text = f"{len(value)} entries"
        else:
            text = str(value)
        lines.append(f"{key:<{width}}  {text}")
    return "\n".join(lines)
