"""Compiled kernels of the encoder-log odometry (:func:`vinerow.estimation.odometry.odometry_from_bytes`).

Three linear passes over a whole log held as bytes:

1. :func:`parse_log` splits the lines and parses the plain-number grammar
   ``[+-]digits[.digits][(e|E)[+-]digits]`` (nothing Python's ``float()``
   accepts beyond it: no ``1_000``, ``inf``, ``nan``, hex or non-ASCII
   digits).  A decimal whose digits fit in 2**53 and whose power of ten
   is within 1e+-22 is converted exactly (Clinger's fast path: one correctly
   rounded multiplication or division); every other line is handed back to
   the Python parser, which gives the reason of a malformed line.
2. :func:`increasing_subsequence` keeps the longest strictly increasing run of
   stamps, so that one absurd stamp (far ahead or behind) loses one line
   instead of every line after it.
3. :func:`integrate` is :meth:`WheelOdometry.update` over the kept readings,
   with the same formulas in the same order.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# status of a line after parse_log
OK, BLANK, SLOW = 0, 1, 2
# reason a reading was not integrated (integrate)
USED, FIRST, OUT_OF_ORDER, GLITCH, RESEAT = 0, 1, 2, 3, 4
# mode codes, in the order of vinerow.records.SteeringMode
TWO_WD, FOUR_WD, SIDE, CIRC = 0, 1, 2, 3

_POW10 = np.array([10.0**k for k in range(23)], dtype=np.float64)  # exact in binary64 up to 1e22


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _strip(buf, a, b):  # type: ignore[no-untyped-def]  # pragma: no cover
    while a < b and (buf[a] == 32 or buf[a] == 9):
        a += 1
    while b > a and (buf[b - 1] == 32 or buf[b - 1] == 9 or buf[b - 1] == 13):
        b -= 1
    return a, b


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _sign(buf, i, b):  # type: ignore[no-untyped-def]  # pragma: no cover
    """(index after an optional + or -, negative?)."""
    if i < b and (buf[i] == 43 or buf[i] == 45):
        return i + 1, buf[i] == 45
    return i, False


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _digits(buf, i, b, mant, sig, exp10, fraction):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Read decimal digits into the mantissa (18 significant digits kept); returns (i, mant, sig, exp10, count)."""
    count = 0
    while i < b and 48 <= buf[i] <= 57:
        if mant != 0 or buf[i] != 48:
            sig += 1
        if sig <= 18:
            mant = mant * 10 + (buf[i] - 48)
            if fraction:
                exp10 -= 1
        elif not fraction:
            exp10 += 1
        count += 1
        i += 1
    return i, mant, sig, exp10, count


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _number(buf, a, b, pow10):  # type: ignore[no-untyped-def]  # pragma: no cover
    """(status, value, integral) of buf[a:b]: 0 not a plain number, 1 converted, 2 plain but not fast-convertible."""
    i, neg = _sign(buf, a, b)
    i, mant, sig, exp10, digits = _digits(buf, i, b, 0, 0, 0, False)
    integral = True
    if i < b and buf[i] == 46:
        integral = False
        i, mant, sig, exp10, more = _digits(buf, i + 1, b, mant, sig, exp10, True)
        digits += more
    if digits == 0:
        return 0, 0.0, False
    if i < b and (buf[i] == 101 or buf[i] == 69):
        integral = False
        i, eneg = _sign(buf, i + 1, b)
        e = 0
        edigits = 0
        while i < b and 48 <= buf[i] <= 57:
            if e < 100000:
                e = e * 10 + (buf[i] - 48)
            edigits += 1
            i += 1
        if edigits == 0:
            return 0, 0.0, False
        exp10 += -e if eneg else e
    if i != b:
        return 0, 0.0, False
    if sig > 18 or mant > 9007199254740992 or exp10 > 22 or exp10 < -22:
        return 2, 0.0, integral
    value = float(mant) * pow10[exp10] if exp10 >= 0 else float(mant) / pow10[-exp10]
    return 1, -value if neg else value, integral


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _mode(buf, a, b):  # type: ignore[no-untyped-def]  # pragma: no cover
    n = b - a
    if n < 3 or n > 4:
        return -1
    c0, c1, c2 = buf[a] | 32, buf[a + 1] | 32, buf[a + 2] | 32  # ASCII letters to lower case
    if n == 3 and c1 == 119 and c2 == 100:  # ?wd
        if buf[a] == 50:
            return TWO_WD
        if buf[a] == 52:
            return FOUR_WD
        return -1
    if n == 3:
        return -1
    c3 = buf[a + 3] | 32
    if c0 == 115 and c1 == 105 and c2 == 100 and c3 == 101:
        return SIDE
    if c0 == 99 and c1 == 105 and c2 == 114 and c3 == 99:
        return CIRC
    return -1


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def parse_log(buf, start, n_lines, max_stamp, pow10):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Parse the lines of ``buf[start:]``; returns (line_start, line_end, status, stamp, ticks, mode, steer)."""
    line_a = np.empty(n_lines, dtype=np.int64)
    line_b = np.empty(n_lines, dtype=np.int64)
    status = np.empty(n_lines, dtype=np.int8)
    stamp = np.zeros(n_lines, dtype=np.float64)
    ticks = np.zeros((n_lines, 4), dtype=np.int64)
    mode = np.zeros(n_lines, dtype=np.int8)
    steer = np.zeros(n_lines, dtype=np.float64)
    fa = np.empty(7, dtype=np.int64)
    fb = np.empty(7, dtype=np.int64)
    pos = start
    n = buf.shape[0]
    k = 0
    while k < n_lines:
        nf = 0  # one pass finds the line's end and its commas
        p = pos
        end = pos
        while end < n and buf[end] != 10:
            if buf[end] == 44:
                if nf < 7:
                    fa[nf], fb[nf] = p, end
                nf += 1
                p = end + 1
            end += 1
        if nf < 7:
            fa[nf], fb[nf] = p, end
        nf += 1
        line_a[k] = pos
        line_b[k] = end
        a, b = _strip(buf, pos, end)
        st = OK
        if a == b:
            st = BLANK
        else:
            if nf != 7:
                st = SLOW
            else:
                for j in range(7):
                    fa[j], fb[j] = _strip(buf, fa[j], fb[j])
                s0, v0, _ = _number(buf, fa[0], fb[0], pow10)
                s6, v6, _ = _number(buf, fa[6], fb[6], pow10)
                m = _mode(buf, fa[5], fb[5])
                if s0 != 1 or s6 != 1 or m < 0 or not (-1.0 <= v6 <= 1.0) or not (abs(v0) <= max_stamp):
                    st = SLOW
                else:
                    stamp[k] = v0
                    steer[k] = v6
                    mode[k] = m
                    for j in range(4):
                        aa, bb = fa[1 + j], fb[1 + j]
                        neg = aa < bb and buf[aa] == 45
                        if aa < bb and (buf[aa] == 45 or buf[aa] == 43):
                            aa += 1
                        if bb == aa or bb - aa > 18:
                            st = SLOW
                            break
                        val = 0
                        for q in range(aa, bb):
                            ch = buf[q]
                            if ch < 48 or ch > 57:
                                st = SLOW
                                break
                            val = val * 10 + (ch - 48)
                        if st != OK:
                            break
                        ticks[k, j] = -val if neg else val
        status[k] = st
        k += 1
        pos = end + 1
    return line_a, line_b, status, stamp, ticks, mode, steer


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def count_lines(buf, start):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Number of lines of ``buf[start:]`` (newlines + 1)."""
    count = 1
    for i in range(start, buf.shape[0]):
        if buf[i] == 10:
            count += 1
    return count


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def increasing_subsequence(values):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Mask of a longest strictly increasing subsequence of ``values`` (patience sorting, O(n log n)).

    Of several longest ones, the one ending at the earliest possible values is kept.
    """
    n = values.shape[0]
    tail_idx = np.empty(n, dtype=np.int64)  # index of the smallest tail of an increasing run of length L+1
    prev = np.full(n, -1, dtype=np.int64)
    length = 0
    for i in range(n):
        v = values[i]
        lo, hi = 0, length
        while lo < hi:
            mid = (lo + hi) // 2
            if values[tail_idx[mid]] < v:
                lo = mid + 1
            else:
                hi = mid
        if lo > 0:
            prev[i] = tail_idx[lo - 1]
        tail_idx[lo] = i
        if lo == length:
            length += 1
    keep = np.zeros(n, dtype=np.bool_)
    if length == 0:
        return keep
    j = tail_idx[length - 1]
    while j >= 0:
        keep[j] = True
        j = prev[j]
    return keep


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _basis(mode, steer, geo, a, k):  # type: ignore[no-untyped-def]  # pragma: no cover
    """mode_basis into a (3,) and k (4,); geo = (track, wheelbase, lock_rad)."""
    track, base_l, lock = geo[0], geo[1], geo[2]
    if mode == CIRC:
        radius = math.hypot(track, base_l) / 2.0
        a[0], a[1], a[2] = 0.0, 0.0, 1.0 / radius
        k[0], k[1], k[2], k[3] = -1.0, 1.0, 1.0, -1.0
        return
    k[0], k[1], k[2], k[3] = 1.0, 1.0, 1.0, 1.0
    if mode == SIDE:
        if steer != 0.0:
            a[0], a[1], a[2] = 0.0, 1.0, 0.0
        else:
            a[0], a[1], a[2] = 1.0, 0.0, 0.0
        return
    if steer == 0.0:
        a[0], a[1], a[2] = 1.0, 0.0, 0.0
        return
    delta = abs(steer) * lock
    base = base_l if mode == TWO_WD else base_l / 2.0
    radius = math.copysign(track / 2.0 + base / math.tan(delta), steer)
    cx = -base_l / 2.0 if mode == TWO_WD else 0.0
    wz = 1.0 / radius
    a[0], a[1], a[2] = 1.0, -wz * cx, wz
    hx, hy = base_l / 2.0, track / 2.0
    px = (-hx, -hx, hx, hx)
    py = (hy, -hy, -hy, hy)
    for i in range(4):
        vx = 1.0 - wz * py[i]
        vy = a[1] + wz * px[i]
        k[i] = math.hypot(vx, vy)


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _step(x, y, th, c, sn, a, s):  # type: ignore[no-untyped-def]  # pragma: no cover
    """WheelOdometry._step with ``c, sn = cos(th), sin(th)`` computed once for the three calls of a reading."""
    dth = a[2] * s
    tx, ty = a[0] * s, a[1] * s
    if abs(dth) < 1e-9:
        c1, c2 = 1.0 - dth * dth / 6.0, dth / 2.0
    else:
        c1, c2 = math.sin(dth) / dth, (1.0 - math.cos(dth)) / dth
    dx, dy = c1 * tx - c2 * ty, c2 * tx + c1 * ty
    return x + c * dx - sn * dy, y + sn * dx + c * dy, th + dth


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _unwrap(new, old, bits):  # type: ignore[no-untyped-def]  # pragma: no cover
    delta = new - old  # int64 arithmetic wraps modulo 2**64, a multiple of every counter span
    if bits >= 64:
        return delta
    span = np.int64(1) << bits
    half = span // 2
    return ((delta + half) % span) - half


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def integrate(stamp, ticks, mode, steer, geo, params, state, path, cov):  # type: ignore[no-untyped-def]  # pragma: no cover
    """WheelOdometry.update over the readings; returns (reason per reading, number of path rows).

    params = (m_per_tick, max_wheel_speed, reseat_after, slip_std_per_m, yaw_std_per_m, counter_bits);
    state (out) = (x, y, yaw, distance, vx, vy, wz, residual, last stamp); path (n+1, 3); cov (3, 3).
    """
    n = stamp.shape[0]
    m_per_tick, vmax, reseat_after = params[0], params[1], int(params[2])
    slip, yaw_std, bits = params[3], params[4], int(params[5])
    track, base_l = geo[0], geo[1]
    reason = np.zeros(n, dtype=np.int8)
    x, y, th = state[0], state[1], state[2]
    dist = 0.0
    p = np.zeros((3, 3))
    a = np.empty(3)
    k = np.empty(4)
    d = np.empty(4)
    f = np.eye(3)
    fp = np.empty((3, 3))
    g = np.empty(3)
    rows = 1
    path[0, 0], path[0, 1], path[0, 2] = x, y, th
    ref = -1
    glitches = 0
    r_circ = math.hypot(track, base_l) / 2
    quant = m_per_tick**2 / 6.0
    for i in range(n):
        if ref < 0:
            ref = i
            reason[i] = FIRST
            state[8] = stamp[i]
            continue
        dt = stamp[i] - stamp[ref]
        if dt <= 0.0:
            reason[i] = OUT_OF_ORDER
            continue
        dmax = 0.0
        for j in range(4):
            d[j] = float(_unwrap(ticks[i, j], ticks[ref, j], bits)) * m_per_tick
            dmax = max(dmax, abs(d[j]))
        if dmax > vmax * dt + 2 * m_per_tick:
            glitches += 1
            if glitches >= reseat_after:
                glitches = 0
                ref = i
                reason[i] = RESEAT
            else:
                reason[i] = GLITCH
            continue
        glitches = 0
        steered = (mode[i] == TWO_WD or mode[i] == FOUR_WD) and mode[ref] == mode[i]
        w = 0.5 * (steer[ref] + steer[i]) if steered else steer[i]
        _basis(mode[i], w, geo, a, k)
        kk = k[0] * k[0] + k[1] * k[1] + k[2] * k[2] + k[3] * k[3]
        s = (k[0] * d[0] + k[1] * d[1] + k[2] * d[2] + k[3] * d[3]) / kk
        rr = 0.0
        for j in range(4):
            rj = d[j] - k[j] * s
            rr += rj * rj
        c, sn = math.cos(th), math.sin(th)
        x1, y1, th1 = _step(x, y, th, c, sn, a, s)
        f[0, 2] = -(y1 - y)
        f[1, 2] = x1 - x
        h = 1e-6 * max(1.0, abs(s))
        xp0, xp1, xp2 = _step(x, y, th, c, sn, a, s + h)
        xm0, xm1, xm2 = _step(x, y, th, c, sn, a, s - h)
        g[0], g[1], g[2] = (xp0 - xm0) / (2 * h), (xp1 - xm1) / (2 * h), (xp2 - xm2) / (2 * h)
        norm_a = math.sqrt(a[0] * a[0] + a[1] * a[1])
        travel = abs(s) * norm_a + abs(s * a[2]) * r_circ
        var_s = quant / kk + (slip * abs(s)) ** 2
        # F P F^T with F = I + (column 2 = f02, f12): explicit, no temporaries
        for col in range(3):
            fp[0, col] = p[0, col] + f[0, 2] * p[2, col]
            fp[1, col] = p[1, col] + f[1, 2] * p[2, col]
            fp[2, col] = p[2, col]
        for r in range(3):
            q0 = fp[r, 0] + fp[r, 2] * f[0, 2]
            q1 = fp[r, 1] + fp[r, 2] * f[1, 2]
            p[r, 0] = q0 + g[r] * g[0] * var_s
            p[r, 1] = q1 + g[r] * g[1] * var_s
            p[r, 2] = fp[r, 2] + g[r] * g[2] * var_s
        p[2, 2] += (yaw_std**2) * travel
        x, y, th = x1, y1, math.atan2(math.sin(th1), math.cos(th1))
        dist += abs(s) * norm_a
        speed = 1.0 / dt
        state[4], state[5], state[6] = a[0] * s * speed, a[1] * s * speed, a[2] * s * speed
        state[7] = math.sqrt(rr / 4.0)
        state[8] = stamp[i]
        path[rows, 0], path[rows, 1], path[rows, 2] = x, y, th
        rows += 1
        ref = i
        reason[i] = USED
    state[0], state[1], state[2], state[3] = x, y, th, dist
    cov[:, :] = p
    return reason, rows
