"""Compiled geometry checks of world validation: do polylines cross?  Sweep-ordered, near-linear for rows.

The segments of each polyline are sorted by their lower bound along the sweep axis; a pair is tested
(with the same orientation predicate as :func:`vinerow.sim.world._seg_intersect`) only when their
bounding boxes overlap, so a row (a polyline without folds) costs O(n log n), not O(n^2).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _orient(ax, ay, bx, by, cx, cy):  # type: ignore[no-untyped-def]  # pragma: no cover
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _intersect(p, i, q, j):  # type: ignore[no-untyped-def]  # pragma: no cover
    d1 = _orient(q[j, 0], q[j, 1], q[j + 1, 0], q[j + 1, 1], p[i, 0], p[i, 1])
    d2 = _orient(q[j, 0], q[j, 1], q[j + 1, 0], q[j + 1, 1], p[i + 1, 0], p[i + 1, 1])
    d3 = _orient(p[i, 0], p[i, 1], p[i + 1, 0], p[i + 1, 1], q[j, 0], q[j, 1])
    d4 = _orient(p[i, 0], p[i, 1], p[i + 1, 0], p[i + 1, 1], q[j + 1, 0], q[j + 1, 1])
    return (d1 * d2 <= 0.0) and (d3 * d4 <= 0.0) and not (d1 == 0.0 and d2 == 0.0)


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _crossing(p, q, same, axis):  # type: ignore[no-untyped-def]  # pragma: no cover
    n, m = p.shape[0] - 1, q.shape[0] - 1
    total = n + m
    lo = np.empty(total)
    owner = np.empty(total, dtype=np.int64)  # segment index, + n for q's segments
    for i in range(n):
        lo[i] = min(p[i, axis], p[i + 1, axis])
        owner[i] = i
    for j in range(m):
        lo[n + j] = min(q[j, axis], q[j + 1, axis])
        owner[n + j] = n + j
    order = np.argsort(lo, kind="mergesort")
    other = 1 - axis
    for a in range(total):
        s = owner[order[a]]
        sp = p if s < n else q
        si = s if s < n else s - n
        hi_s = max(sp[si, axis], sp[si + 1, axis])
        olo_s, ohi_s = min(sp[si, other], sp[si + 1, other]), max(sp[si, other], sp[si + 1, other])
        for b in range(a + 1, total):
            t = owner[order[b]]
            tp = p if t < n else q
            ti = t if t < n else t - n
            if lo[t] > hi_s:
                break
            if same:
                if abs(si - ti) < 2:  # adjacent segments share a vertex
                    continue
            elif (s < n) == (t < n):
                continue
            if max(tp[ti, other], tp[ti + 1, other]) < olo_s or min(tp[ti, other], tp[ti + 1, other]) > ohi_s:
                continue
            if _intersect(sp, si, tp, ti):
                return True
    return False


def _axis(points: NDArray[np.float64]) -> int:
    extent = points.max(axis=0) - points.min(axis=0)
    return 0 if extent[0] >= extent[1] else 1


def self_crosses(points: NDArray[np.float64]) -> bool:
    """True if two non-adjacent segments of the polyline intersect."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    return bool(_crossing(pts, pts[:1].copy(), True, _axis(pts)))


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
    """True if a segment of polyline ``a`` intersects a segment of polyline ``b``."""
    pa, pb = np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64)
    return bool(_crossing(pa, pb, False, _axis(np.vstack([pa, pb]))))
