"""Numba ray casting against the vineyard (the simulator's hot path; see docs/simulator.md).

The world's obstacles are vertical: canopy slabs between two face polylines
(with a bottom and a top height), posts and trunks (vertical cylinders), over
a flat ground ``z = 0``.  A ray is therefore cast in two steps: its horizontal
direction is intersected in 2D with the face segments and the circles, giving
a short sorted list of candidate hits along the horizontal distance ``t``;
then the ray's height at each candidate, ``z = z0 + k t``, decides which one it
really hits (within the canopy's height, under the post's top) or whether the
ground comes first.  For a level camera every pixel of an image column shares
its horizontal direction, so the 2D step runs once per column and the
per-pixel work is a few comparisons and one texture lookup: no
transcendental function per pixel.

Hit buffers are ``(MAX_HITS, HIT_FIELDS, columns)``.
Segment rows (``segs``): ax, ay, bx, by, s_a, s_b, bottom_a, bottom_b, top_a,
top_b, thick_a, thick_b, out_nx, out_ny, face_index.  Circle rows: x, y,
radius, height, kind (0 post, 1 trunk).
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np

_JIT: dict[str, Any] = {"cache": True, "nogil": True, "fastmath": {"contract", "nsz", "arcp"}, "error_model": "numpy"}

_G = np.uint64(0x9E3779B97F4A7C15)  # splitmix64 (golden ratio increment and finaliser)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S29 = np.uint64(29)
_S32 = np.uint64(32)
_S16 = np.uint64(16)
_S28 = np.uint64(28)
_S30 = np.uint64(30)
_S31 = np.uint64(31)
_S40 = np.uint64(40)
_LOW12 = np.uint64(0xFFF)
_U24 = 1.0 / 16777216.0
_U12 = 1.0 / 4096.0
GAUSS_TABLE_SIZE = 4096  # fits in L1 with the rest of the hot loop's data

MAX_HITS = 24
HIT_FIELDS = 8  # t, kind (0 face, 1 post, 2 trunk), along_m, bottom, top, thick, 1 / cos_inc, face
KIND_FACE = 0.0
KIND_POST = 1.0
KIND_TRUNK = 2.0
# per-pixel hit class written by the renderer
CLASS_NONE = 0
CLASS_CANOPY = 1
CLASS_POST = 2
CLASS_TRUNK = 3
CLASS_GROUND = 4


@nb.njit(**_JIT)  # type: ignore[misc,untyped-decorator]
def _insert(hits: np.ndarray, row: int, n: int, t: float, kind: float, along: float, bottom: float, top: float,
            thick: float, cos_inc: float, face: float) -> int:  # pragma: no cover - compiled
    if n >= MAX_HITS:
        if t >= hits[n - 1, 0, row]:
            return n
        n -= 1
    i = n
    while i > 0 and hits[i - 1, 0, row] > t:
        for f in range(HIT_FIELDS):
            hits[i, f, row] = hits[i - 1, f, row]
        i -= 1
    hits[i, 0, row] = t
    hits[i, 1, row] = kind
    hits[i, 2, row] = along
    hits[i, 3, row] = bottom
    hits[i, 4, row] = top
    hits[i, 5, row] = thick
    hits[i, 6, row] = cos_inc
    hits[i, 7, row] = face
    return n + 1


@nb.njit(**_JIT)  # type: ignore[misc,untyped-decorator]
def cast_2d(px: float, py: float, hx: float, hy: float, t_max: float, segs: np.ndarray, circles: np.ndarray,
            hits: np.ndarray, row: int) -> int:  # pragma: no cover - compiled
    """Sorted entry hits of the horizontal ray ``p + t h`` (``|h| = 1``), ``0 < t < t_max``, into ``hits[:, :, row]``.

    Returns the count.
    """
    n = 0
    for j in range(segs.shape[0]):
        nx = segs[j, 12]
        ny = segs[j, 13]
        cos_inc = -(hx * nx + hy * ny)
        if cos_inc <= 1e-6:
            continue  # leaving the canopy or grazing: not an entry
        ax = segs[j, 0]
        ay = segs[j, 1]
        ex = segs[j, 2] - ax
        ey = segs[j, 3] - ay
        den = hx * ey - hy * ex
        if den == 0.0:
            continue
        wx = ax - px
        wy = ay - py
        t = (wx * ey - wy * ex) / den
        if t <= 0.0 or t >= t_max:
            continue
        u = (wx * hy - wy * hx) / den
        if u < 0.0 or u > 1.0:
            continue
        along = segs[j, 4] + u * (segs[j, 5] - segs[j, 4])
        bottom = segs[j, 6] + u * (segs[j, 7] - segs[j, 6])
        top = segs[j, 8] + u * (segs[j, 9] - segs[j, 8])
        thick = segs[j, 10] + u * (segs[j, 11] - segs[j, 10])
        n = _insert(hits, row, n, t, KIND_FACE, along, bottom, top, thick, 1.0 / max(cos_inc, 0.25), segs[j, 14])
    for j in range(circles.shape[0]):
        cx = circles[j, 0] - px
        cy = circles[j, 1] - py
        r = circles[j, 2]
        b = cx * hx + cy * hy
        c = cx * cx + cy * cy - r * r
        disc = b * b - c
        if disc < 0.0 or c < 0.0:
            continue
        t = b - math.sqrt(disc)
        if t <= 0.0 or t >= t_max:
            continue
        kind = KIND_POST if circles[j, 4] == 0.0 else KIND_TRUNK
        n = _insert(hits, row, n, t, kind, 0.0, 0.0, circles[j, 3], 0.0, 1.0, -1.0)
    return n


@nb.njit(**_JIT)  # type: ignore[misc,untyped-decorator]
def texture_bases(hits: np.ndarray, row: int, n: int, th: int, tw: int, cell_inv: float) -> None:  # pragma: no cover
    """Replace the along-row coordinate of each face hit by its flat texture index at height 0 (as a float).

    The camera kernel then reads ``texture.ravel()[base + iv * tw]``: one
    conversion per pixel instead of three.
    """
    for i in range(n):
        if hits[i, 1, row] == KIND_FACE:
            iu = int(hits[i, 2, row] * cell_inv) & (tw - 1)  # texture width is a power of two
            hits[i, 2, row] = float(int(hits[i, 7, row]) * th * tw + iu)


@nb.njit(inline="always", **_JIT)  # type: ignore[misc,untyped-decorator]
def resolve(hits: np.ndarray, row: int, n: int, z0: float, k: float, texture: np.ndarray, cell_inv: float,
            t_ground: float) -> tuple[float, int]:  # pragma: no cover - compiled
    """First real hit along a ray of slope ``k`` among ``hits[:n, :, row]``: ``(t, class)``, t = inf if none.

    The laser uses it; the camera kernel has the same logic inlined.
    """
    th = texture.shape[1]
    tw = texture.shape[2]
    for i in range(n):
        t = hits[i, 0, row]
        if t >= t_ground:
            break
        z = z0 + k * t
        kind = hits[i, 1, row]
        if kind == KIND_FACE:
            if z < hits[i, 3, row] or z > hits[i, 4, row]:
                continue
            iu = int(hits[i, 2, row] * cell_inv) & (tw - 1)  # texture width is a power of two
            iv = int(z * cell_inv)
            if iv >= th:
                iv = th - 1
            depth = texture[int(hits[i, 7, row]), iv, iu]
            if depth >= hits[i, 5, row]:
                continue  # a hole through the whole canopy
            return t + depth * hits[i, 6, row], CLASS_CANOPY  # field 6 holds 1 / cos(incidence)
        if z < 0.0 or z > hits[i, 4, row]:
            continue
        return t, (CLASS_POST if kind == KIND_POST else CLASS_TRUNK)
    if t_ground < math.inf:
        return t_ground, CLASS_GROUND
    return math.inf, CLASS_NONE


def _render_cloud(out: np.ndarray, klass: np.ndarray, v0: int, v1: int, px: float, py: float, z0: float,
                  cos_yaw: float, sin_yaw: float, hbx: np.ndarray, hby: np.ndarray, slope: np.ndarray,
                  inv_hlen: np.ndarray, ground_t: np.ndarray, xn: np.ndarray, yn: np.ndarray, level: bool,
                  t_max: float, z_clip: float,
                  segs: np.ndarray, circles: np.ndarray, texture: np.ndarray, cell_inv: float,
                  hitbuf: np.ndarray, counts: np.ndarray, min_z: float, max_z: float, noisy: bool,
                  seed: np.ndarray, gauss_tab: np.ndarray, sigma_coef: float, p_drop: float, far_drop: float,
                  p_speckle: float, p_float: float, fb: float) -> None:  # pragma: no cover - compiled
    """Ray-cast image rows v0..v1-1 and write the organized cloud ``out`` (H, W, 3) float32 (NaN: no depth).

    ``hbx, hby`` (H, W): horizontal unit direction of each pixel ray in
    base_link; ``slope`` (H, W): vertical rise per horizontal metre;
    ``inv_hlen`` (H, W): 1 / horizontal length of the ray direction with
    camera z = 1; ``ground_t`` (H, W): horizontal distance at which the ray
    meets the ground ``z0 / -slope`` (inf if it looks up), precomputed;
    ``xn, yn``: the pinhole ray ``(xn[u], yn[v], 1)``.  ``hitbuf``
    (MAX_HITS, HIT_FIELDS, W), column index last so that a sweep along an
    image row reads it in order, and ``counts`` (W,) are scratch.  For a level
    camera the 2D casts run once per column, then the pixels are resolved
    row by row (contiguous memory, no transcendental function per pixel).

    With ``noisy``, :func:`noise_row` then applies the sensor model to each
    row while it is in the cache (cheaper than inline in the per-pixel loop:
    about 1.4 ms a frame inline, 1.1 ms as a separate pass over the frame).
    """
    h = out.shape[0]
    w = out.shape[1]
    th = texture.shape[1]
    tw = texture.shape[2]
    nan = np.float32(np.nan)
    tex_flat = texture.reshape(texture.size)
    z_hi = min(z_clip, max_z)
    if level:
        for u in nb.prange(w):
            bx = hbx[v0, u]
            by = hby[v0, u]
            counts[u] = cast_2d(px, py, cos_yaw * bx - sin_yaw * by, sin_yaw * bx + cos_yaw * by, t_max, segs,
                                circles, hitbuf, u)
            texture_bases(hitbuf, u, counts[u], th, tw, cell_inv)
    for v in nb.prange(h):
        if v < v0 or v >= v1:
            for u in range(w):
                out[v, u, 0] = nan
                out[v, u, 1] = nan
                out[v, u, 2] = nan
                klass[v, u] = CLASS_NONE
            continue
        if not level:  # serial only (the caller never runs a tilted camera in parallel)
            for u in range(w):
                bx = hbx[v, u]
                by = hby[v, u]
                counts[u] = cast_2d(px, py, cos_yaw * bx - sin_yaw * by, sin_yaw * bx + cos_yaw * by, t_max, segs,
                                    circles, hitbuf, u)
                texture_bases(hitbuf, u, counts[u], th, tw, cell_inv)
        for u in range(w):
            n = counts[u]
            k = slope[v, u]
            t_ground = ground_t[v, u]
            # first real hit among the sorted 2D hits (inlined: this is the per-pixel hot loop)
            t_hit = math.inf
            cls = CLASS_NONE
            for i in range(n):
                t = hitbuf[i, 0, u]
                if t >= t_ground:
                    break
                z = z0 + k * t
                if hitbuf[i, 1, u] == KIND_FACE:
                    if z < hitbuf[i, 3, u] or z > hitbuf[i, 4, u]:
                        continue
                    iv = min(int(z * cell_inv), th - 1)
                    d = tex_flat[int(hitbuf[i, 2, u]) + iv * tw]  # field 2: flat texture index at height 0
                    if d >= hitbuf[i, 5, u]:
                        continue  # a hole through the whole canopy
                    t_hit = t + d * hitbuf[i, 6, u]  # 1 / cos(incidence), clamped at cos 0.25
                    cls = CLASS_CANOPY
                    break
                if z < 0.0 or z > hitbuf[i, 4, u]:
                    continue
                t_hit = t
                cls = CLASS_POST if hitbuf[i, 1, u] == KIND_POST else CLASS_TRUNK
                break
            if cls == CLASS_NONE and t_ground < math.inf:
                t_hit = t_ground
                cls = CLASS_GROUND
            zc = t_hit * inv_hlen[v, u]
            ok = min_z <= zc <= z_hi
            if not ok:
                cls = CLASS_NONE
            klass[v, u] = cls
            if ok:
                out[v, u, 0] = np.float32(zc * xn[u])
                out[v, u, 1] = np.float32(zc * yn[v])
                out[v, u, 2] = np.float32(zc)
            else:
                out[v, u, 0] = nan
                out[v, u, 1] = nan
                out[v, u, 2] = nan
        if noisy:
            noise_row(out, klass, v, xn, yn, seed, gauss_tab, sigma_coef, p_drop, far_drop, min_z, max_z, p_speckle,
                      p_float, fb)


@nb.njit(**_JIT)  # type: ignore[misc,untyped-decorator]
def noise_row(out: np.ndarray, klass: np.ndarray, v: int, xn: np.ndarray, yn: np.ndarray, seed: np.ndarray,
              gauss_tab: np.ndarray, sigma_coef: float, p_drop: float, far_drop: float, min_z: float, max_z: float,
              p_speckle: float, p_float: float, fb: float) -> None:  # pragma: no cover - compiled
    """The D435 sensor model on image row ``v`` of a noise-free organized cloud, in place.

    Random numbers: per pixel, a two-multiply 64-bit mix of the row's base (a
    splitmix64 hash of the frame's ``seed[0]`` and the row) plus the column
    (integer arithmetic only; bits 40-63 for the dropout draw, 28-39 index the
    shuffled inverse-CDF normal table ``gauss_tab`` of 4096 entries, 16-27 for
    the artefact draw).  A pixel with depth ``z``
    drops with probability ``p_drop + far_drop (z / max_z)^2``; otherwise
    ``z += sigma_coef z^2 N(0, 1)`` along its ray; ``p_speckle`` of the pixels
    get a uniform random depth in [min_z, max_z]; ``p_float`` of the post
    pixels get a stereo mismatch of 8 to 24 px of disparity (``fb = f_x *
    baseline``), ``z' = fb / (fb / z + shift)``, so their depth floats in
    front.  A depth below ``min_z`` after all this is dropped.  Called on each
    row right after it is ray-cast, while it is in the cache.
    """
    w = out.shape[1]
    nan = np.float32(np.nan)
    gmask = np.uint64(gauss_tab.shape[0] - 1)
    inv_max_z = 1.0 / max_z
    rare = p_speckle + p_float > 0.0
    y_n = yn[v]
    # counter-based: a splitmix64 hash of (seed, row) as the row's base, then a two-multiply mix of base + u per
    # pixel (independent per pixel, so the multiplies pipeline; a sequential generator would chain them)
    x = (seed[0] + np.uint64(v) * _G) * _M1
    x = (x ^ (x >> _S30)) * _M2
    base = x ^ (x >> _S31)
    for u in range(w):
        z = out[v, u, 2]
        if z != z:
            continue  # NaN: no depth already
        state = (base + np.uint64(u)) * _M1
        state ^= state >> _S32
        state *= _M2
        state ^= state >> _S29
        r1 = float(state >> _S40) * _U24
        zf = z * inv_max_z
        zn = z + sigma_coef * z * z * gauss_tab[(state >> _S28) & gmask]
        if rare:
            r2 = float((state >> _S16) & _LOW12) * _U12
            r3 = float((state * _M1) >> _S40) * _U24
            if r2 < p_speckle:
                zn = min_z + (max_z - min_z) * r3
            elif klass[v, u] == CLASS_POST and r2 < p_speckle + p_float:
                zn = fb / (fb / z + 8.0 + 16.0 * r3)
        if r1 < p_drop + far_drop * zf * zf or zn < min_z:
            out[v, u, 0] = nan
            out[v, u, 1] = nan
            out[v, u, 2] = nan
        else:
            out[v, u, 0] = np.float32(zn * xn[u])
            out[v, u, 1] = np.float32(zn * y_n)
            out[v, u, 2] = np.float32(zn)


@nb.njit(cache=True, nogil=True, error_model="numpy")  # type: ignore[misc,untyped-decorator]
def cull_tables(segs: np.ndarray, circles: np.ndarray, px: float, py: float, reach_m: float, axis_x: float,
                axis_y: float, half_width: float) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """The rows of ``segs`` and ``circles`` a camera at (px, py) can see (``camera.cull`` documents the tests).

    One loop per table instead of some thirty numpy temporaries (0.2 ms a frame on 2,400 segments): the same
    IEEE operations in the same order (no fast-math), so the same rows are kept, in the same order.
    """
    keep = np.empty(segs.shape[0], np.int64)
    ns = 0
    reach = reach_m + 0.05
    far2 = reach * reach * (1.0 + 1e-9)
    near2 = reach * reach * (1.0 - 1e-9)
    for j in range(segs.shape[0]):
        ax = segs[j, 0] - px
        ay = segs[j, 1] - py
        bx = segs[j, 2] - px
        by = segs[j, 3] - py
        ex = bx - ax
        ey = by - ay
        u = min(max(-(ax * ex + ay * ey) / max(ex * ex + ey * ey, 1e-18), 0.0), 1.0)
        qx = ax + u * ex
        qy = ay + u * ey
        q2 = qx * qx + qy * qy
        if q2 > far2:
            continue  # far beyond the reach: hypot would say so too (the margin covers its rounding)
        near = q2 < near2 or math.hypot(qx, qy) < reach
        da = ax * axis_x + ay * axis_y
        db = bx * axis_x + by * axis_y
        la = -ax * axis_y + ay * axis_x
        lb = -bx * axis_y + by * axis_x
        front = (da > 0) or (db > 0)
        wa = half_width * max(da, 0.0)
        wb = half_width * max(db, 0.0)
        outside = ((la > wa + 0.3) and (lb > wb + 0.3)) or ((la < -wa - 0.3) and (lb < -wb - 0.3))
        if near and front and not outside:
            keep[ns] = j
            ns += 1
    seg_out = np.empty((ns, segs.shape[1]))
    for i in range(ns):
        seg_out[i, :] = segs[keep[i], :]
    keep_c = np.empty(circles.shape[0], np.int64)
    nc = 0
    for j in range(circles.shape[0]):
        cx = circles[j, 0] - px
        cy = circles[j, 1] - py
        d = cx * axis_x + cy * axis_y
        if math.hypot(cx, cy) < reach_m + circles[j, 2] and d > -circles[j, 2]:
            keep_c[nc] = j
            nc += 1
    circ_out = np.empty((nc, circles.shape[1]))
    for i in range(nc):
        circ_out[i, :] = circles[keep_c[i], :]
    return seg_out, circ_out


render_cloud = nb.njit(**_JIT)(_render_cloud)
render_cloud_parallel = nb.njit(parallel=True, **_JIT)(_render_cloud)


@nb.njit(**_JIT)  # type: ignore[misc,untyped-decorator]
def cast_beams(px: float, py: float, height: float, angles_world: np.ndarray, t_max: float, segs: np.ndarray,
               circles: np.ndarray, texture: np.ndarray, cell_inv: float, out: np.ndarray) -> None:  # pragma: no cover
    """Horizontal laser beams at ``height``: range of the first hit per beam (inf for none)."""
    hits = np.empty((MAX_HITS, HIT_FIELDS, 1))
    for b in range(angles_world.shape[0]):
        a = angles_world[b]
        n = cast_2d(px, py, math.cos(a), math.sin(a), t_max, segs, circles, hits, 0)
        t, _ = resolve(hits, 0, n, height, 0.0, texture, cell_inv, math.inf)
        out[b] = t


@nb.njit(**_JIT)  # type: ignore[misc,untyped-decorator]
def first_contact(points: np.ndarray, circles: np.ndarray, quads: np.ndarray) -> tuple[int, int]:  # pragma: no cover
    """First obstacle touched by any of the points: ``(kind, index)``; kind 0 none, 1 circle, 2 canopy quad.

    ``quads`` rows: x0, y0, x1, y1, x2, y2, x3, y3 (a convex quadrilateral of
    canopy between two face stations), then its bbox x_min, x_max, y_min, y_max.
    """
    for p in range(points.shape[0]):
        x = points[p, 0]
        y = points[p, 1]
        for j in range(circles.shape[0]):
            dx = x - circles[j, 0]
            dy = y - circles[j, 1]
            if dx * dx + dy * dy < circles[j, 2] * circles[j, 2]:
                return 1, j
        for q in range(quads.shape[0]):
            if x < quads[q, 8] or x > quads[q, 9] or y < quads[q, 10] or y > quads[q, 11]:
                continue
            sign = 0.0
            inside = True
            for i in range(4):
                ax = quads[q, 2 * i]
                ay = quads[q, 2 * i + 1]
                bx = quads[q, (2 * i + 2) % 8]
                by = quads[q, (2 * i + 3) % 8]
                cross = (bx - ax) * (y - ay) - (by - ay) * (x - ax)
                if cross != 0.0:
                    if sign == 0.0:
                        sign = 1.0 if cross > 0 else -1.0
                    elif (cross > 0) != (sign > 0):
                        inside = False
                        break
            if inside:
                return 2, q
    return 0, -1
