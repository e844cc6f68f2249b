"""Numba kernels of the plane fit (the hot path; see docs/perception.md).

Every kernel works on the caller's ``(N, 3)`` float32 (or float64) array as
given: no copy, no float64 conversion of the cloud.  The crop box is folded
into each pass as six open bounds ``(x0, x1, y0, y1, z0, z1)``; a point is
used when ``x0 < x < x1 and y0 < y < y1 and z0 < z < z1``.  Comparisons with
NaN are false, and ``inf < inf`` is false, so with infinite bounds ("no crop")
the same test also drops NaN and infinite points: no separate finiteness test.

The kernels are compiled with explicit fast-math flags *without* ``nnan`` and
``ninf``: those two would let LLVM assume the input has no NaN and fold away
the very comparisons that reject NaN points.  ``reassoc`` is what lets LLVM
vectorise the float64 reductions.

Random numbers come from a small xorshift64* generator seeded by the caller's
``numpy.random.Generator``, so a fit is reproducible for a given seed.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np

_FASTMATH = {"reassoc", "contract", "nsz", "arcp"}
# every kernel: cached on disk, releases the GIL, single-threaded (no parallel=True: the robot runs other nodes)
_jit: Any = nb.njit(cache=True, nogil=True, fastmath=_FASTMATH, error_model="numpy")

_MULT = np.uint64(0x2545F4914F6CDD1D)


@_jit
def _next(state):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """xorshift64*: advance ``state[0]`` and return a 64-bit random number."""
    x = state[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    state[0] = x
    return x * _MULT


@_jit
def _below(state, n):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """A random integer in ``[0, n)`` (n > 0), from the top 32 bits (bias < 2**-32 * n)."""
    r = _next(state) >> np.uint64(32)
    return int((r * np.uint64(n)) >> np.uint64(32))


@_jit
def sample_strided(pts, bounds, stride, seed, out):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Stratified random sample: one random raw index in each block of ``stride``; keep it if inside the box.

    Every usable point has the same probability ``1/stride`` of being drawn,
    so the sample is uniform over the usable points.  Touches only about
    ``N / stride`` points.  Writes ``out[k] = (x, y, z)`` as float32 and
    returns the number written.  ``out`` must hold ``ceil(N / stride)`` rows.
    """
    n = pts.shape[0]
    state = np.empty(1, np.uint64)
    state[0] = np.uint64(seed) | np.uint64(1)
    x0, x1, y0, y1, z0, z1 = bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5]
    k = 0
    start = 0
    while start < n:
        span = min(stride, n - start)
        i = start + _below(state, span)
        x = pts[i, 0]
        y = pts[i, 1]
        z = pts[i, 2]
        if x > x0 and x < x1 and y > y0 and y < y1 and z > z0 and z < z1:
            out[k, 0] = x
            out[k, 1] = y
            out[k, 2] = z
            k += 1
        start += stride
    return k


@_jit
def count_inside(flat, bounds):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Number of points inside the box (finite by construction); ``flat`` is the cloud as ``3N`` values."""
    x0, x1, y0, y1, z0, z1 = bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5]
    c = np.int32(0)
    for i in range(flat.shape[0] // 3):
        x = flat[3 * i]
        y = flat[3 * i + 1]
        z = flat[3 * i + 2]
        c += np.int32((x > x0) & (x < x1) & (y > y0) & (y < y1) & (z > z0) & (z < z1))
    return c


@_jit
def sample_every(pts, bounds, stride, offset, out):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Sample for sparse boxes: keep every ``stride``-th point inside the box, starting at ``offset``."""
    x0, x1, y0, y1, z0, z1 = bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5]
    k = 0
    j = 0
    cap = out.shape[0]
    for i in range(pts.shape[0]):
        x = pts[i, 0]
        y = pts[i, 1]
        z = pts[i, 2]
        if x > x0 and x < x1 and y > y0 and y < y1 and z > z0 and z < z1:
            if j % stride == offset and k < cap:
                out[k, 0] = x
                out[k, 1] = y
                out[k, 2] = z
                k += 1
            j += 1
    return k


@_jit
def shuffle_to_columns(sample, n, seed, xs, ys, zs, center):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Fisher-Yates shuffle of the first ``n`` sample rows into three float32 columns (SIMD-friendly).

    Also writes the sample mean (float64) into ``center``: the point the moments are taken about.
    """
    state = np.empty(1, np.uint64)
    state[0] = np.uint64(seed) | np.uint64(1)
    mx = my = mz = 0.0
    for i in range(n):
        xs[i] = sample[i, 0]
        ys[i] = sample[i, 1]
        zs[i] = sample[i, 2]
        mx += xs[i]
        my += ys[i]
        mz += zs[i]
    if n > 0:
        center[0] = mx / n
        center[1] = my / n
        center[2] = mz / n
    for i in range(n - 1, 0, -1):
        j = _below(state, i + 1)
        xs[i], xs[j] = xs[j], xs[i]
        ys[i], ys[j] = ys[j], ys[i]
        zs[i], zs[j] = zs[j], zs[i]


@_jit
def _count_block(xs, ys, zs, lo, hi, a, b, c, d, t):  # type: ignore[no-untyped-def]  # pragma: no cover
    cnt = 0
    for i in range(lo, hi):
        r = a * xs[i] + b * ys[i] + c * zs[i] + d
        cnt += abs(r) < t
    return cnt


@_jit
def ransac(xs, ys, zs, n, threshold, confidence, max_iterations, seed, ref, cos_min, out, block=0, margin=3.0):  # type: ignore[no-untyped-def]  # pragma: no cover
    """RANSAC over the (shuffled) sample columns ``xs, ys, zs[:n]``.

    Hypotheses are planes through three random sample points.  Each is
    scored block by block (``block`` points at a time; the sample is
    shuffled, so every prefix is a random subset) and dropped as soon as its
    running count is more than ``margin`` binomial sigmas below what the best
    plane so far had at the same point (preemption).  The
    iteration count adapts to the best inlier ratio ``w``:
    ``k = log(1 - confidence) / log(1 - w**3)``, capped at ``max_iterations``.
    With ``cos_min > -1`` the (unsigned) normal must lie within
    ``acos(cos_min)`` of ``ref`` (the MATLAB pcfitplane constraint).

    Writes the best plane ``(a, b, c, d)`` with unit normal into ``out[0:4]``
    and returns ``(best_count, iterations)``; best_count is 0 when no
    non-degenerate hypothesis was found.
    """
    state = np.empty(1, np.uint64)
    state[0] = np.uint64(seed) | np.uint64(1)
    t = np.float32(threshold)
    best = 0
    needed = max_iterations
    it = 0
    if block <= 0:
        block = n // 8 if n >= 256 else n
    log_fail = math.log(1.0 - confidence)
    use_ref = cos_min > -1.0
    n_blocks = (n + block - 1) // block
    floor = np.zeros(n_blocks + 1)
    while it < needed:
        it += 1
        i = _below(state, n)
        j = _below(state, n)
        k = _below(state, n)
        if i == j or j == k or i == k:  # noqa: SIM109 - plain compares compile best in numba
            continue
        ux = np.float64(xs[j]) - xs[i]
        uy = np.float64(ys[j]) - ys[i]
        uz = np.float64(zs[j]) - zs[i]
        vx = np.float64(xs[k]) - xs[i]
        vy = np.float64(ys[k]) - ys[i]
        vz = np.float64(zs[k]) - zs[i]
        nx = uy * vz - uz * vy
        ny = uz * vx - ux * vz
        nz = ux * vy - uy * vx
        nn2 = nx * nx + ny * ny + nz * nz
        uu2 = ux * ux + uy * uy + uz * uz
        vv2 = vx * vx + vy * vy + vz * vz
        if not nn2 > 1e-18 * uu2 * vv2 or nn2 == 0.0:  # collinear or coincident: no plane
            continue
        inv = 1.0 / math.sqrt(nn2)
        nx *= inv
        ny *= inv
        nz *= inv
        if use_ref and abs(nx * ref[0] + ny * ref[1] + nz * ref[2]) < cos_min:
            continue
        dd = -(nx * xs[i] + ny * ys[i] + nz * zs[i])
        a = np.float32(nx)
        b = np.float32(ny)
        c = np.float32(nz)
        d = np.float32(dd)
        if best > 0 and block < n:
            # preemption: score block by block, drop the hypothesis as soon as its running count is far
            # (margin sigmas, binomial) below what the best plane so far had at that point
            cnt = 0
            lo = 0
            q = 0
            dropped = False
            while lo < n:
                hi = min(n, lo + block)
                cnt += _count_block(xs, ys, zs, lo, hi, a, b, c, d, t)
                lo = hi
                if cnt < floor[q]:
                    dropped = True
                    break
                q += 1
            if dropped:
                continue
        else:
            cnt = _count_block(xs, ys, zs, 0, n, a, b, c, d, t)
        if cnt > best:
            best = cnt
            for q in range(n_blocks):  # the preemption floors for the new best
                hi = min(n, (q + 1) * block)
                expect = best * (hi / n)
                floor[q] = expect - margin * math.sqrt(expect) - 1.0
            out[0] = nx
            out[1] = ny
            out[2] = nz
            out[3] = dd
            w = cnt / n
            w3 = w * w * w
            if w3 >= 1.0 - 1e-12:
                needed = min(needed, it)
            elif w3 > 0.0:
                k_needed = log_fail / math.log(1.0 - w3)
                if k_needed < needed:
                    needed = max(1, int(math.ceil(k_needed)))  # noqa: RUF046 - numba's ceil
    return best, it


@_jit
def moments_columns(xs, ys, zs, n, plane, threshold, center, acc):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Moments of the sample points within ``threshold`` of ``plane`` (same layout as :func:`moments_pass`)."""
    a = np.float32(plane[0])
    b = np.float32(plane[1])
    c = np.float32(plane[2])
    d = np.float32(plane[3])
    t = np.float32(threshold)
    cx = np.float32(center[0])
    cy = np.float32(center[1])
    cz = np.float32(center[2])
    cnt = 0
    sx = sy = sz = sxx = sxy = sxz = syy = syz = szz = sr2 = 0.0
    for i in range(n):
        x = xs[i]
        y = ys[i]
        z = zs[i]
        r = a * x + b * y + c * z + d
        if abs(r) < t:
            px = np.float64(x - cx)
            py = np.float64(y - cy)
            pz = np.float64(z - cz)
            cnt += 1
            sx += px
            sy += py
            sz += pz
            sxx += px * px
            sxy += px * py
            sxz += px * pz
            syy += py * py
            syz += py * pz
            szz += pz * pz
            sr2 += np.float64(r) * r
    acc[0] = cnt
    acc[1] = sx
    acc[2] = sy
    acc[3] = sz
    acc[4] = sxx
    acc[5] = sxy
    acc[6] = sxz
    acc[7] = syy
    acc[8] = syz
    acc[9] = szz
    acc[10] = sr2
    return cnt


@_jit
def moments_pass(flat, bounds, coef, acc):  # type: ignore[no-untyped-def]  # pragma: no cover
    """One pass over the whole cloud: crop, select the inliers of a plane, accumulate their moments.

    ``flat`` is the cloud as ``3N`` values (x0 y0 z0 x1 ...), ``coef`` (same
    dtype) holds the plane ``a, b, c, d``, the threshold, and a point
    ``cx, cy, cz`` the moments are taken about (numerical conditioning).
    Fills ``acc[0:10]`` (float64) with ``count, Σx, Σy, Σz, Σxx, Σxy, Σxz,
    Σyy, Σyz, Σzz`` of the inliers (coordinates relative to the centre) and
    returns the count.  Distances are computed in the cloud's own precision,
    sums in float64.  The loop is branch-free (selects, int32 counters) so
    that LLVM vectorises it (measured: 0.39 ms instead of 0.98 ms with an
    ``if``); counting the points inside the box and ``Σr²`` here as well cost
    another 0.04 ms, so :func:`count_pass` does that and ``Σr²`` of this
    plane comes from the moments (:func:`sum_r2`).
    """
    a = coef[0]
    b = coef[1]
    c = coef[2]
    d = coef[3]
    t = coef[4]
    cx = coef[5]
    cy = coef[6]
    cz = coef[7]
    x0, x1, y0, y1, z0, z1 = bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5]
    cnt = np.int32(0)
    sx = sy = sz = sxx = sxy = sxz = syy = syz = szz = 0.0
    for i in range(flat.shape[0] // 3):
        x = flat[3 * i]
        y = flat[3 * i + 1]
        z = flat[3 * i + 2]
        ok = (x > x0) & (x < x1) & (y > y0) & (y < y1) & (z > z0) & (z < z1)
        r = a * x + b * y + c * z + d
        m = ok & (abs(r) < t)
        cnt += np.int32(m)
        px = np.float64(x - cx) if m else 0.0
        py = np.float64(y - cy) if m else 0.0
        pz = np.float64(z - cz) if m else 0.0
        sx += px
        sy += py
        sz += pz
        sxx += px * px
        sxy += px * py
        sxz += px * pz
        syy += py * py
        syz += py * pz
        szz += pz * pz
    acc[0] = cnt
    acc[1] = sx
    acc[2] = sy
    acc[3] = sz
    acc[4] = sxx
    acc[5] = sxy
    acc[6] = sxz
    acc[7] = syy
    acc[8] = syz
    acc[9] = szz
    return cnt


@_jit
def count_pass(flat, bounds, coef, bx, by, bz):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Inlier count, points inside the box, and ``Σr²`` of the inliers of a plane (``coef`` as in moments_pass).

    ``bx, by, bz`` say which axes the box limits; an unlimited axis is only
    tested for being finite (``|v| < inf``), one comparison instead of two,
    which is what makes the default box (x free) and "no crop" cheaper
    (0.22 and 0.21 ms instead of 0.24 ms).  The flags are loop-invariant:
    LLVM unswitches the loop.
    """
    a = coef[0]
    b = coef[1]
    c = coef[2]
    d = coef[3]
    t = coef[4]
    inf = coef[4] * np.inf
    x0, x1, y0, y1, z0, z1 = bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5]
    cnt = np.int32(0)
    inside = np.int32(0)
    sr2 = 0.0
    for i in range(flat.shape[0] // 3):
        x = flat[3 * i]
        y = flat[3 * i + 1]
        z = flat[3 * i + 2]
        okx = ((x > x0) & (x < x1)) if bx else (abs(x) < inf)
        oky = ((y > y0) & (y < y1)) if by else (abs(y) < inf)
        okz = ((z > z0) & (z < z1)) if bz else (abs(z) < inf)
        ok = okx & oky & okz
        r = a * x + b * y + c * z + d
        m = ok & (abs(r) < t)
        cnt += np.int32(m)
        inside += np.int32(ok)
        rr = np.float64(r) if m else 0.0
        sr2 += rr * rr
    return cnt, inside, sr2


@_jit
def census_blocks(flat, bounds, block, blocks):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Indices of the blocks of ``block`` consecutive points that hold a point inside the box.

    Writes them in increasing order into ``blocks`` (int32, at least
    ``ceil(N / block)``) and returns how many.  One light pass over the cloud
    (0.21 ms on a 640x480 frame, about count_inside's cost); it pays for
    itself when the box keeps little of the frame: :func:`moments_blocks`
    and :func:`count_blocks` then read only the listed blocks (increasing
    addresses, whole cache lines), which is exact because a block without a
    point inside the box contributes nothing to any sum.  Branch-free: the
    index is always stored and the length advances by the block's flag.
    """
    x0, x1, y0, y1, z0, z1 = bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5]
    n = flat.shape[0] // 3
    nb = np.int64(0)
    for q in range((n + block - 1) // block):
        lo = q * block
        hi = min(n, lo + block)
        seg = flat[3 * lo : 3 * hi]  # a slice: non-negative indices, so the inner loop vectorises
        c = np.int32(0)
        for i in range(hi - lo):
            x = seg[3 * i]
            y = seg[3 * i + 1]
            z = seg[3 * i + 2]
            c |= np.int32((x > x0) & (x < x1) & (y > y0) & (y < y1) & (z > z0) & (z < z1))
        blocks[nb] = q
        nb += np.int64(c)
    return nb


@_jit
def moments_blocks(flat, bounds, coef, acc, blocks, nb, block):  # type: ignore[no-untyped-def]  # pragma: no cover
    """:func:`moments_pass` over the listed blocks only (``blocks[:nb]`` from :func:`census_blocks`)."""
    a = coef[0]
    b = coef[1]
    c = coef[2]
    d = coef[3]
    t = coef[4]
    cx = coef[5]
    cy = coef[6]
    cz = coef[7]
    x0, x1, y0, y1, z0, z1 = bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5]
    n = flat.shape[0] // 3
    cnt = np.int32(0)
    sx = sy = sz = sxx = sxy = sxz = syy = syz = szz = 0.0
    for j in range(nb):
        lo = blocks[j] * block
        hi = min(n, lo + block)
        seg = flat[3 * lo : 3 * hi]
        for i in range(hi - lo):
            x = seg[3 * i]
            y = seg[3 * i + 1]
            z = seg[3 * i + 2]
            ok = (x > x0) & (x < x1) & (y > y0) & (y < y1) & (z > z0) & (z < z1)
            r = a * x + b * y + c * z + d
            m = ok & (abs(r) < t)
            cnt += np.int32(m)
            px = np.float64(x - cx) if m else 0.0
            py = np.float64(y - cy) if m else 0.0
            pz = np.float64(z - cz) if m else 0.0
            sx += px
            sy += py
            sz += pz
            sxx += px * px
            sxy += px * py
            sxz += px * pz
            syy += py * py
            syz += py * pz
            szz += pz * pz
    acc[0] = cnt
    acc[1] = sx
    acc[2] = sy
    acc[3] = sz
    acc[4] = sxx
    acc[5] = sxy
    acc[6] = sxz
    acc[7] = syy
    acc[8] = syz
    acc[9] = szz
    return cnt


@_jit
def count_blocks(flat, bounds, coef, bx, by, bz, blocks, nb, block):  # type: ignore[no-untyped-def]  # pragma: no cover
    """:func:`count_pass` over the listed blocks only (``blocks[:nb]`` from :func:`census_blocks`)."""
    a = coef[0]
    b = coef[1]
    c = coef[2]
    d = coef[3]
    t = coef[4]
    inf = coef[4] * np.inf
    x0, x1, y0, y1, z0, z1 = bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5]
    n = flat.shape[0] // 3
    cnt = np.int32(0)
    inside = np.int32(0)
    sr2 = 0.0
    for j in range(nb):
        lo = blocks[j] * block
        hi = min(n, lo + block)
        seg = flat[3 * lo : 3 * hi]
        for i in range(hi - lo):
            x = seg[3 * i]
            y = seg[3 * i + 1]
            z = seg[3 * i + 2]
            okx = ((x > x0) & (x < x1)) if bx else (abs(x) < inf)
            oky = ((y > y0) & (y < y1)) if by else (abs(y) < inf)
            okz = ((z > z0) & (z < z1)) if bz else (abs(z) < inf)
            ok = okx & oky & okz
            r = a * x + b * y + c * z + d
            m = ok & (abs(r) < t)
            cnt += np.int32(m)
            inside += np.int32(ok)
            rr = np.float64(r) if m else 0.0
            sr2 += rr * rr
    return cnt, inside, sr2


@_jit
def _moments_any(flat, bounds, coef, acc, blocks, nb, block):  # type: ignore[no-untyped-def]  # pragma: no cover
    if nb < 0:
        return moments_pass(flat, bounds, coef, acc)
    return moments_blocks(flat, bounds, coef, acc, blocks, nb, block)


@_jit
def _count_any(flat, bounds, coef, bx, by, bz, blocks, nb, block):  # type: ignore[no-untyped-def]  # pragma: no cover
    if nb < 0:
        return count_pass(flat, bounds, coef, bx, by, bz)
    return count_blocks(flat, bounds, coef, bx, by, bz, blocks, nb, block)


@_jit
def sum_r2(acc, center, p):  # type: ignore[no-untyped-def]  # pragma: no cover
    """``Σ (n . x + d)²`` over the points summarised by ``acc``, for the plane ``p = (n, d)``.

    With ``q = x - c`` and ``e = n . c + d``: ``Σ (n . q + e)² = nᵀ S₂ n + 2 e n . S₁ + e² N``.
    """
    nx = p[0]
    ny = p[1]
    nz = p[2]
    e = nx * center[0] + ny * center[1] + nz * center[2] + p[3]
    quad = (
        nx * nx * acc[4] + ny * ny * acc[7] + nz * nz * acc[9]
        + 2.0 * (nx * ny * acc[5] + nx * nz * acc[6] + ny * nz * acc[8])
    )  # fmt: skip
    lin = nx * acc[1] + ny * acc[2] + nz * acc[3]
    return max(quad + 2.0 * e * lin + e * e * acc[0], 0.0)


@_jit
def plane_from_moments(acc, center, n0, out):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Least-squares plane of the points summarised by ``acc`` (layout of :func:`moments_pass`).

    The normal is the eigenvector of the smallest eigenvalue of the 3x3
    covariance, found by inverse iteration from ``n0`` (the current normal)
    with the adjugate matrix (``adj(C) = det(C) C^-1``, defined even when C
    is singular, as it is for points exactly on a plane).  Writes
    ``(a, b, c, d)`` into ``out`` and returns ``q = trace(adj C) / trace(C)**2``,
    about ``lambda_mid / lambda_max`` of the covariance: near 0 when the
    points are collinear or coincident (then ``out`` is left unchanged and
    -1 is returned if no direction could be found).
    """
    n = acc[0]
    if n < 3.0:
        return -1.0
    mx = acc[1] / n
    my = acc[2] / n
    mz = acc[3] / n
    ca = acc[4] / n - mx * mx
    cb = acc[5] / n - mx * my
    cc = acc[6] / n - mx * mz
    cd = acc[7] / n - my * my
    ce = acc[8] / n - my * mz
    cf = acc[9] / n - mz * mz
    a00 = cd * cf - ce * ce
    a01 = cc * ce - cb * cf
    a02 = cb * ce - cc * cd
    a11 = ca * cf - cc * cc
    a12 = cb * cc - ca * ce
    a22 = ca * cd - cb * cb
    tr = ca + cd + cf
    if not tr > 0.0:
        return -1.0
    q = (a00 + a11 + a22) / (tr * tr)
    x = n0[0]
    y = n0[1]
    z = n0[2]
    for _ in range(4):
        nx = a00 * x + a01 * y + a02 * z
        ny = a01 * x + a11 * y + a12 * z
        nz = a02 * x + a12 * y + a22 * z
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        if not nn > 0.0 or not math.isfinite(nn):
            return -1.0
        x = nx / nn
        y = ny / nn
        z = nz / nn
    out[0] = x
    out[1] = y
    out[2] = z
    out[3] = -(x * (center[0] + mx) + y * (center[1] + my) + z * (center[2] + mz))
    return q


@_jit
def _angle_ok(p, ref, cos_min):  # type: ignore[no-untyped-def]  # pragma: no cover
    return cos_min <= -1.0 or abs(p[0] * ref[0] + p[1] * ref[1] + p[2] * ref[2]) >= cos_min


@_jit
def refine_and_count(flat, bounds, xs, ys, zs, m, hyp, threshold, center, ref, cos_min, refine, result, blocks, nb, block):  # type: ignore[no-untyped-def]  # noqa: E501  # pragma: no cover
    """Everything after RANSAC, in one compiled call (no Python overhead between the steps).

    With ``refine``: least-squares refits on the sample inliers while their
    count does not drop (local optimisation, cheap), then one full pass
    (:func:`moments_pass`) selects the inliers of that plane and refits on
    all of them, and a second full pass (:func:`count_pass`) counts the
    refit's inliers; the candidate with more full-cloud inliers wins.
    Without ``refine``: one full pass counts the RANSAC plane's inliers.
    A refit that leaves the angular constraint is not taken.

    ``result`` (float64, 8) gets ``a, b, c, d, inliers, Σr² of the inliers,
    points inside the box, q`` (``q`` of :func:`plane_from_moments` for the
    full-cloud inliers of the first full pass, or for the sample inliers
    without ``refine``; near 0 or negative means collinear or coincident).

    ``nb >= 0``: the full passes visit only ``blocks[:nb]`` (blocks of
    ``block`` points holding a point inside the box, :func:`census_blocks`);
    ``nb < 0``: the whole cloud.  Same results either way.
    """
    cur = hyp.copy()
    cand = np.empty(4)
    acc = np.zeros(11)
    acc_c = np.zeros(11)
    if refine:
        cur_count = moments_columns(xs, ys, zs, m, cur, threshold, center, acc)
        for _ in range(3):
            q = plane_from_moments(acc, center, cur, cand)
            if q < 0.0 or not _angle_ok(cand, ref, cos_min):
                break
            c = moments_columns(xs, ys, zs, m, cand, threshold, center, acc_c)
            if c < cur_count:
                break
            improved = c > cur_count
            cur[:] = cand
            cur_count = c
            acc[:] = acc_c
            if not improved:
                break
    coef = np.empty(8, flat.dtype)
    for i in range(4):
        coef[i] = cur[i]
    coef[4] = threshold
    for i in range(3):
        coef[5 + i] = center[i]
    bx = bounds[0] > -np.inf or bounds[1] < np.inf
    by = bounds[2] > -np.inf or bounds[3] < np.inf
    bz = bounds[4] > -np.inf or bounds[5] < np.inf
    best = cur.copy()
    q = 1.0
    if refine:
        acc_a = np.zeros(11)
        count = _moments_any(flat, bounds, coef, acc_a, blocks, nb, block)
        sr2 = sum_r2(acc_a, center, cur)
        q = plane_from_moments(acc_a, center, cur, cand)
        inside = -1
        if q >= 0.0 and _angle_ok(cand, ref, cos_min):
            for i in range(4):
                coef[i] = cand[i]
            count_b, inside, sr2_b = _count_any(flat, bounds, coef, bx, by, bz, blocks, nb, block)
            if count_b >= count:
                best[:] = cand
                count = count_b
                sr2 = sr2_b
        if inside < 0:  # the refit was not usable: count the box with the RANSAC plane
            count, inside, sr2 = _count_any(flat, bounds, coef, bx, by, bz, blocks, nb, block)
    else:  # one pass; the degeneracy test uses the sample inliers of the RANSAC plane
        moments_columns(xs, ys, zs, m, cur, threshold, center, acc)
        q = plane_from_moments(acc, center, cur, cand)
        count, inside, sr2 = _count_any(flat, bounds, coef, bx, by, bz, blocks, nb, block)
    for i in range(4):
        result[i] = best[i]
    result[4] = count
    result[5] = sr2
    result[6] = inside
    result[7] = q
    return count
