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

from vinerow.checks import check_positive
from vinerow.errors import InputError
from vinerow.records import FloatArray, StopCause
from vinerow.sim.world import Face

ENTRY_M = 1.0  # issue 5: "lateral error on entering the next row": over its first metre
FALSE_END_M = 1.0  # a row end declared more than this before the true end is a false one (a gap taken for the end)
LOCATED_M = 0.25  # issue 5: "each row end located within 0.25 m"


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


def best_lag_s(t_s: FloatArray, estimate: FloatArray, truth: FloatArray, estimate_ok: np.ndarray,
               truth_ok: np.ndarray, max_lag_s: float, min_samples: int = 10) -> float:
    """The delay ``tau`` in [0, max_lag_s] (whole frames) that minimises the RMS of ``estimate(t) - truth(t - tau)``.

    Only samples where ``estimate_ok`` holds at ``t`` and ``truth_ok`` at ``t - tau`` count; the search stops
    at the first delay with fewer than ``min_samples`` of them.  The frame time is the median step of ``t_s``.
    """
    dt = float(np.median(np.diff(t_s)))
    n = len(truth)
    best, best_lag = math.inf, 0.0
    for k in range(int(max_lag_s / dt) + 1):
        g = estimate_ok[k:] & truth_ok[: n - k]
        if g.sum() < min_samples:
            break
        e = _rms(estimate[k:][g] - truth[: n - k][g])
        if e < best:
            best, best_lag = e, k * dt
    return best_lag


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
            out["filter_lag_s"] = round(best_lag_s(t_s, filtered_m, true_m, good_f, m, max_lag_s), 3)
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
                     phase: Sequence[str], tolerance_m: float = 0.1, bin_m: float = 0.1,
                     entry_m: float = ENTRY_M) -> tuple[list[dict[str, Any]], FloatArray, FloatArray]:
    """Per row side of a mission: coverage, lateral RMS and time; and the (lateral, heading) error of every frame.

    The two arrays have one value per frame: the error against the face of
    the side the frame is on (phases ``enter`` / ``follow``), NaN for frames
    on no side or beside the face's ends.

    Coverage is the fraction of the face's length (in ``bin_m`` bins along
    the row) next to which the robot drove, while on that side (phases
    ``enter`` / ``follow``), within ``tolerance_m`` of the set distance.

    ``entry_lateral_error_m`` is the largest |lateral error| over the first
    ``entry_m`` (1.0 m) of the side the robot drove on it: the samples on
    that side (phases ``enter`` / ``follow``) whose closest face point is
    inside the face and whose progress along the face *in driving order*
    (``along_m`` forwards, ``length - along_m`` backwards) is at most
    ``p0 + entry_m``, where ``p0`` is the smallest such progress (0 when the
    robot reached the side at its start; a side entered 2 m late is judged
    over its metre 2-3, not skipped).  NaN if the robot was never next to
    the side.  ``entry_error_m`` is the signed lateral error (positive: too
    far from the face) at the side's entry: the first frame on that side
    (phases ``enter`` / ``follow``) whose closest face point is inside the
    face, i.e. where base_link first comes beside the face after the turn;
    NaN if never.  ``row_end_error_m`` is NaN here; :func:`mark_row_ends` fills it.
    """
    check_positive(entry_m, "entry_m", error=InputError)
    check_positive(tolerance_m, "tolerance_m", error=InputError)
    check_positive(bin_m, "bin_m", error=InputError)
    if len(faces) != len(forward):
        raise InputError(f"row_side_metrics: {len(faces)} faces but {len(forward)} directions")
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    yaw = np.asarray(yaw, dtype=np.float64)
    n = len(t)
    if not (len(x) == len(y) == len(yaw) == len(side_index) == len(phase) == n):
        raise InputError("row_side_metrics: t, x, y, yaw, side_index and phase must have the same length, got "
                         f"{n}, {len(x)}, {len(y)}, {len(yaw)}, {len(side_index)}, {len(phase)}")
    if n and not (np.all(np.isfinite(t)) and np.all(np.isfinite(x)) and np.all(np.isfinite(y))
                  and np.all(np.isfinite(yaw))):
        raise InputError("row_side_metrics: the trajectory (t, x, y, yaw) must be finite")
    idx = np.array([-1 if s is None else int(s) for s in side_index], dtype=np.int64)
    on_side = np.array([p in ("enter", "follow") for p in phase], dtype=bool)
    dt = np.diff(t, append=t[-1] if len(t) else 0.0)
    out = []
    lat = np.full(n, np.nan)
    head = np.full(n, np.nan)
    for i, (face, fwd) in enumerate(zip(faces, forward, strict=True)):
        sel = (idx == i) & on_side
        length = float(face.s_m[-1])
        nbins = max(1, math.ceil(length / bin_m))
        if not sel.any():
            out.append({"name": face.name, "coverage": 0.0, "lateral_error_rms_m": math.nan,
                        "lateral_error_max_m": math.nan, "time_s": 0.0, "row_end_error_m": math.nan,
                        "entry_lateral_error_m": math.nan, "false_row_end": False, "row_end_located": False,
                        "entry_error_m": math.nan})
            continue
        err = face_errors(face, x[sel], y[sel], yaw[sel], distance_m, fwd)
        ok = err.inside & (np.abs(err.lateral_m) <= tolerance_m)
        bins = np.clip((err.along_m[ok] / bin_m).astype(int), 0, nbins - 1)
        covered = len(np.unique(bins))
        inside = err.inside
        frames = np.nonzero(sel)[0][inside]
        lat[frames] = err.lateral_m[inside]
        head[frames] = err.heading_rad[inside]
        entry = math.nan
        if inside.any():
            progress = err.along_m[inside] if fwd else length - err.along_m[inside]
            first = progress <= float(np.min(progress)) + entry_m
            entry = float(np.max(np.abs(err.lateral_m[inside][first])))
        out.append({
            "name": face.name,
            "coverage": round(covered / nbins, 4),
            "lateral_error_rms_m": _rms(err.lateral_m[inside]),
            "lateral_error_max_m": float(np.max(np.abs(err.lateral_m[inside]))) if inside.any() else math.nan,
            "time_s": round(float(np.sum(dt[sel])), 3),
            "row_end_error_m": math.nan,
            "entry_lateral_error_m": entry,
            "false_row_end": False,
            "row_end_located": False,
            "entry_error_m": float(err.lateral_m[inside][0]) if inside.any() else math.nan,
        })
    return out, lat, head


def _block_ends(centerlines: Sequence[FloatArray]) -> list[tuple[FloatArray, FloatArray]]:
    """Per end of the block, the row end points and the unit direction pointing out of the rows there.

    Each row is oriented like row 0 (a row drawn the other way round has its ends swapped), so the "start" ends of
    all rows form one end of the block and their "end" ends the other.
    """
    lines = [np.asarray(c, dtype=np.float64) for c in centerlines]
    if not lines or any(ln.ndim != 2 or ln.shape[1] != 2 or len(ln) < 2 for ln in lines):
        raise InputError("headland_excursion_m: every centreline must be at least two [x, y] points")
    along = lines[0][-1] - lines[0][0]
    starts, ends, out_start, out_end = [], [], np.zeros(2), np.zeros(2)
    for ln in lines:
        if float(np.dot(ln[-1] - ln[0], along)) < 0:
            ln = ln[::-1]
        starts.append(ln[0])
        ends.append(ln[-1])
        for acc, p, q in ((out_start, ln[0], ln[1]), (out_end, ln[-1], ln[-2])):
            d = p - q
            acc += d / max(float(np.hypot(d[0], d[1])), 1e-12)
    return [(np.asarray(pts), out / max(float(np.hypot(out[0], out[1])), 1e-12))
            for pts, out in ((starts, out_start), (ends, out_end))]


def headland_excursion_m(centerlines: Sequence[FloatArray], headland_m: float, x: FloatArray, y: FloatArray,
                         yaw: FloatArray, footprint_m: tuple[float, float]) -> float:
    """How far the robot's footprint went beyond the headland at the row ends, at most over the run; 0 if never.

    At each end of the block the headland is the half-plane up to a line across the rows ``headland_m`` beyond
    the row end that reaches farthest out (the field's edge), perpendicular to the rows' mean direction out of
    the block there (each row's last segment).  The excursion of a frame is the largest distance of a corner of
    the footprint rectangle (``footprint_m`` = (length, width), centred on base_link, along its yaw) past that
    line; the result is the largest over the frames and both ends.  Only the row ends are checked, not the
    ground beside the outer rows.
    """
    check_positive(headland_m, "headland_m", error=InputError, allow_zero=True)
    length, width = (check_positive(v, "footprint_m", error=InputError) for v in footprint_m)
    x, y, yaw = (np.asarray(v, dtype=np.float64) for v in (x, y, yaw))
    if not len(x) == len(y) == len(yaw):
        raise InputError(f"headland_excursion_m: x, y and yaw must have the same length, got {len(x)}, {len(y)}, "
                         f"{len(yaw)}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(yaw))):
        raise InputError("headland_excursion_m: the trajectory (x, y, yaw) must be finite")
    if not len(x):
        return 0.0
    c, s = np.cos(yaw), np.sin(yaw)
    worst = 0.0
    for pts, out in _block_ends(centerlines):
        edge = float(np.max(pts @ out)) + headland_m
        centre = x * out[0] + y * out[1]
        # the corner farthest along ``out``: |half length * (heading . out)| + |half width * (left . out)|
        reach = 0.5 * length * np.abs(c * out[0] + s * out[1]) + 0.5 * width * np.abs(-s * out[0] + c * out[1])
        worst = max(worst, float(np.max(centre + reach)) - edge)
    return worst


def mark_row_ends(per_side: Sequence[dict[str, Any]], end_errors_m: dict[int, float],
                  false_end_m: float = FALSE_END_M, located_m: float = LOCATED_M) -> list[dict[str, Any]]:
    """Copies of the per-side dicts with where the mission found each row end against the true end.

    ``end_errors_m``: row side index -> (arc length along the side, in
    driving order, where the mission declared its end) minus (the side's
    length); negative when declared early.  Each side gains
    ``row_end_error_m`` (NaN when no end was declared for it),
    ``false_row_end`` (declared more than ``false_end_m`` before the true
    end: a gap, or something else, taken for the end) and
    ``row_end_located`` (``|row_end_error_m| <= located_m``; False without an
    end).
    """
    check_positive(false_end_m, "false_end_m", error=InputError)
    check_positive(located_m, "located_m", error=InputError)
    out = [dict(s) for s in per_side]
    for i, err in end_errors_m.items():
        if not (0 <= int(i) < len(out)):
            raise InputError(f"row end for row side {i}, but there are {len(out)} row sides")
        if not math.isfinite(err):
            raise InputError(f"row end error of row side {i} must be finite, got {err!r}")
        out[int(i)]["row_end_error_m"] = round(float(err), 3)
    for s in out:
        err = float(s.get("row_end_error_m", math.nan))
        s["row_end_error_m"] = err
        s["false_row_end"] = bool(math.isfinite(err) and err < -false_end_m)
        s["row_end_located"] = bool(math.isfinite(err) and abs(err) <= located_m)
    return out


STOP_KINDS = ("lost_row", "side_not_found", "too_close", "obstacle", "other_stop")
# the kind of each controller stop cause (ControlOutput.cause); a cause not listed, or none, is "other_stop"
STOP_KIND_OF_CAUSE: dict[str, str] = {
    StopCause.NO_MEASUREMENT_YET: "lost_row",
    StopCause.BLIND_DISTANCE: "lost_row",
    StopCause.BLIND_TIMEOUT: "lost_row",
    StopCause.SIDE_NOT_FOUND: "side_not_found",
    StopCause.TOO_CLOSE: "too_close",
    StopCause.OBSTACLE: "obstacle",
    StopCause.OBSTACLE_SENSOR_INVALID: "obstacle",
}


def stop_kind(cause: StopCause | str | None) -> str:
    """The metrics' kind of a controller's stop cause (``ControlOutput.cause``, ``FrameResult.cause``).

    ``lost_row``: the blind limits of ``control.safety.Watchdog`` and its
    "no measurement yet"; ``side_not_found``: the mission never saw a row
    side's face (and the ``stopped`` phase after it); ``too_close``: a wall
    (raw or filtered) closer than the safety limit; ``obstacle``: the forward
    sensor's obstacle or its NaN range; ``other_stop``: anything else (no
    cause, the laser follower's scan timeout).  A cause's string value counts
    as the cause (``"too_close"``).
    """
    return "other_stop" if cause is None else STOP_KIND_OF_CAUSE.get(cause, "other_stop")


def stop_events(t: FloatArray, decision: Sequence[str], reason: Sequence[str], cause: Sequence[StopCause | None],
                phase: Sequence[str], row_side: Sequence[int | None] | None = None) -> list[dict[str, Any]]:
    """Every stop of a run that is not the mission's end: one entry per run of consecutive ``stop`` frames.

    A frame counts when its decision is ``"stop"`` and its mission phase is
    not ``"done"`` (the mission's "mission complete" stop).  Each event has
    ``t_s`` (first stop frame), ``duration_s`` (to the next non-stop frame,
    or to the last frame), ``kind`` (:func:`stop_kind` of the first frame's
    ``cause``), ``reason``, ``row_side``, ``phase`` and ``resumed`` (a
    non-stop frame followed: the robot went on by itself).  The time limit
    is no stop (the loop ends without one).
    """
    t = np.asarray(t, dtype=np.float64)
    n = len(t)
    if not (len(decision) == len(reason) == len(cause) == len(phase) == n) or (
            row_side is not None and len(row_side) != n):
        raise InputError("stop_events: t, decision, reason, cause, phase (and row_side) must have the same length")
    events: list[dict[str, Any]] = []
    i = 0
    while i < n:
        if decision[i] != "stop" or phase[i] == "done":
            i += 1
            continue
        j = i
        while j + 1 < n and decision[j + 1] == "stop" and phase[j + 1] != "done":
            j += 1
        resumed = j + 1 < n and decision[j + 1] != "stop"
        end_t = float(t[j + 1]) if j + 1 < n else float(t[j])
        events.append({
            "t_s": round(float(t[i]), 3),
            "duration_s": round(end_t - float(t[i]), 3),
            "kind": stop_kind(cause[i]),
            "reason": reason[i],
            "row_side": None if row_side is None else row_side[i],
            "phase": phase[i],
            "resumed": bool(resumed),
        })
        i = j + 1
    return events


def _nanmax_abs(values: Sequence[float]) -> float:
    a = np.abs(np.asarray([v for v in values if math.isfinite(v)], dtype=np.float64))
    return float(a.max()) if len(a) else math.nan


def mission_summary(per_side: Sequence[dict[str, Any]], collisions: int, stops: Sequence[dict[str, Any]],
                    end_reason: str) -> dict[str, Any]:
    """Top-level mission metrics from :func:`mark_row_ends`'s per-side dicts and :func:`stop_events`.

    ``interventions`` = collisions + false row ends + stops (every stop of
    :func:`stop_events`: lost row, row side not found, wall too close,
    obstacle, any other; whether or not the robot went on by itself); the
    mission's "mission complete" stop and the time limit are not counted.
    ``interventions_by_kind`` splits the count.  ``max_row_end_error_m`` is
    the largest |row end error| over the ends found (NaN if none);
    ``row_ends_found`` says how many sides had one.  ``max_entry_lateral_error_m``
    is over the sides reached (NaN if none).  ``mission_complete``: the loop
    ended because the mission was done.
    """
    if isinstance(collisions, bool) or not isinstance(collisions, (int, np.integer)) or collisions < 0:
        raise InputError(f"collisions must be a count >= 0, got {collisions!r}")
    for s in per_side:
        missing = {"coverage", "row_end_error_m", "entry_lateral_error_m", "false_row_end"} - set(s)
        if missing:
            raise InputError(f"row side {s.get('name', '?')!r} lacks {sorted(missing)} (run mark_row_ends first)")
    false_ends = sum(1 for s in per_side if s["false_row_end"])
    by_kind = {"collision": int(collisions), "false_row_end": false_ends, **dict.fromkeys(STOP_KINDS, 0)}
    for e in stops:
        kind = e.get("kind")
        if kind not in STOP_KINDS:
            raise InputError(f"unknown stop kind {kind!r}")
        by_kind[kind] += 1
    ends = [float(s["row_end_error_m"]) for s in per_side]
    return {
        "mission_complete": end_reason == "mission_done",
        "false_row_ends": false_ends,
        "min_coverage": min((float(s["coverage"]) for s in per_side), default=math.nan),
        "row_ends_found": sum(1 for e in ends if math.isfinite(e)),
        "row_ends_located": sum(1 for s in per_side if s.get("row_end_located")),
        "max_row_end_error_m": _nanmax_abs(ends),
        "max_entry_lateral_error_m": _nanmax_abs([float(s["entry_lateral_error_m"]) for s in per_side]),
        "stops": [dict(e) for e in stops],
        "interventions": int(sum(by_kind.values())),
        "interventions_by_kind": by_kind,
    }
