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


def filter_errors(t_s: FloatArray, measured_m: FloatArray, filtered_m: FloatArray, filtered_deg: FloatArray,
                  true_m: FloatArray, true_deg: FloatArray, mask: np.ndarray,
                  max_lag_s: float = 2.0) -> dict[str, float]:
    """How well the measurement and the filter track the true distance and angle to the followed face.

    ``filter_lag_s`` is the delay ``tau`` in [0, max_lag_s] that minimises
    the RMS of ``filtered(t) - true(t - tau)`` (0 for a filter without lag).
    """
    out = {"measured_distance_error_rms_m": math.nan, "filtered_distance_error_rms_m": math.nan,
           "filtered_heading_error_rms_deg": math.nan, "filter_lag_s": math.nan}
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return out
    good_m = m & np.isfinite(measured_m)
    good_f = m & np.isfinite(filtered_m)
    if good_m.any():
        out["measured_distance_error_rms_m"] = _rms(measured_m[good_m] - true_m[good_m])
    if good_f.any():
        out["filtered_distance_error_rms_m"] = _rms(filtered_m[good_f] - true_m[good_f])
        gh = good_f & np.isfinite(filtered_deg)
        out["filtered_heading_error_rms_deg"] = _rms(filtered_deg[gh] - true_deg[gh])
        if len(t_s) > 2:
            dt = float(np.median(np.diff(t_s)))
            best, best_lag = math.inf, 0.0
            for k in range(int(max_lag_s / dt) + 1):
                a = filtered_m[k:]
                b = true_m[: len(true_m) - k]
                g = good_f[k:] & m[: len(m) - k]
                if g.sum() < 10:
                    break
                e = _rms(a[g] - b[g])
                if e < best:
                    best, best_lag = e, k * dt
            out["filter_lag_s"] = round(best_lag, 3)
    return out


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


def row_side_metrics(faces: Sequence[Face], forward: Sequence[bool], distance_m: float, t: FloatArray,
                     x: FloatArray, y: FloatArray, yaw: FloatArray, side_index: Sequence[int | None],
                     phase: Sequence[str], tolerance_m: float = 0.1,
                     bin_m: float = 0.1) -> tuple[list[dict[str, Any]], FloatArray, FloatArray]:
    """Per row side of a mission: coverage, lateral RMS and time; and all in-row (lateral, heading) errors.

    Coverage is the fraction of the face's length (in ``bin_m`` bins along
    the row) next to which the robot drove, while on that side (phases
    ``enter`` / ``follow``), within ``tolerance_m`` of the set distance.
    """
    t = np.asarray(t, dtype=np.float64)
    idx = np.array([-1 if s is None else int(s) for s in side_index])
    on_side = np.array([p in ("enter", "follow") for p in phase], dtype=bool)
    dt = np.diff(t, append=t[-1] if len(t) else 0.0)
    out = []
    lat_all: list[FloatArray] = []
    head_all: list[FloatArray] = []
    for i, (face, fwd) in enumerate(zip(faces, forward, strict=True)):
        sel = (idx == i) & on_side
        length = float(face.s_m[-1])
        nbins = max(1, math.ceil(length / bin_m))
        if not sel.any():
            out.append({"name": face.name, "coverage": 0.0, "lateral_error_rms_m": math.nan, "time_s": 0.0})
            continue
        err = face_errors(face, x[sel], y[sel], yaw[sel], distance_m, fwd)
        ok = err.inside & (np.abs(err.lateral_m) <= tolerance_m)
        bins = np.clip((err.along_m[ok] / bin_m).astype(int), 0, nbins - 1)
        covered = len(np.unique(bins))
        inside = err.inside
        lat_all.append(err.lateral_m[inside])
        head_all.append(err.heading_rad[inside])
        out.append({
            "name": face.name,
            "coverage": round(covered / nbins, 4),
            "lateral_error_rms_m": _rms(err.lateral_m[inside]),
            "lateral_error_max_m": float(np.max(np.abs(err.lateral_m[inside]))) if inside.any() else math.nan,
            "time_s": round(float(np.sum(dt[sel])), 3),
        })
    lat = np.concatenate(lat_all) if lat_all else np.zeros(0)
    head = np.concatenate(head_all) if head_all else np.zeros(0)
    return out, lat, head
