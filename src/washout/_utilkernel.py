"""One compiled pass of :class:`washout.platform.UtilisationAccumulator.update` (numba).

The numpy accumulator makes some forty passes over each chunk (differences, magnitudes,
maxima, margins, violation flags) for the commanded and again for the limited motion, which
on a long run costs more than every filter of the pipeline together. This kernel does the
same arithmetic in one pass per chunk: backward differences ``(x[k] - x[k-1]) / dt`` and
``(d[k] - d[k-1]) / dt^2`` exactly as :func:`washout.platform.kinematics.time_derivatives`
forms them (0 before the history has two samples), so its maxima and counts equal the numpy
accumulator's (tested; the maxima are of the raw differences, divided once per chunk, which
rounds to the same numbers). numba is imported at the first call; the code is cached on disk.
"""

from __future__ import annotations

import numpy as np

_KERNEL = None

# rows of the maxima array
DEV, LV, LA, Q, QV, QA = range(6)


def _above(limit, d):
    """The smallest float ``c`` with ``c / d > limit`` (d > 0): division by ``d`` rounds
    monotonically, so ``x / d > limit`` holds exactly when ``x >= c`` (NaN: for no x, also
    when ``limit`` is inf or NaN). The counts compare with it instead of dividing."""
    if not limit < np.inf:
        return np.nan
    c = limit * d
    while c / d > limit:
        c = np.nextafter(c, -np.inf)
    while not c / d > limit:
        c = np.nextafter(c, np.inf)
    return c


def _raw_diffs(x, p0, p1, seen):
    """``(|x - p1|, |(x - p1) - (p1 - p0)|)``: the raw first and second backward differences of
    ``x`` after ``p0, p1``, each 0 until ``seen`` (the samples before ``x``) reaches 1 and 2."""
    d1 = 0.0
    d2 = 0.0
    if seen >= 1:
        d = x - p1
        d1 = abs(d)
        if seen >= 2:
            d2 = abs(d - (p1 - p0))
    return d1, d2


def _update(q, L, hq, hL, nh, dt, lim, exc, vel, acc, mx, margin, bad, counts):
    """q, L (n, 6); hq, hL (2, 6) the last two samples of the history (nh of them valid);
    lim = [leg_min, leg_max, leg_mid, leg_vmax, leg_amax]; mx (6, 6) maxima, margin (1,),
    bad (2,) counts, all updated in place.

    One column at a time (a leg, then a pose coordinate), its maxima in local variables: the
    same differences as a sample-by-sample pass, and maxima and minima do not depend on the
    order in which they are taken (NaN never wins a comparison in either order), so the same
    numbers, without the loop-carried loads and stores of a (6, 6) array each sample."""
    n = q.shape[0]
    if n == 0:
        return nh
    dt2 = dt * dt
    # per-sample violation flags, or-ed over the columns: 1 stroke or leg speed, 2 DOF rate
    flag = np.zeros(n if counts else 0, dtype=np.uint8)
    lo, hi, mid = lim[0], lim[1], lim[2]
    # the counts' tests dl / dt > leg_vmax and so on, as comparisons (the same outcomes)
    lv, la = _above(lim[3], dt), _above(lim[4], dt2)
    mg = margin[0]
    for j in range(6):
        # the leg: stroke deviation and margin, raw first and second differences
        dev = mx[DEV, j]
        r0 = 0.0
        r1 = 0.0
        p0, p1 = hL[0, j], hL[1, j]
        for k in range(n):
            x = L[k, j]
            d = abs(x - mid)
            if d > dev:
                dev = d
            m = min(x - lo, hi - x)
            if m < mg:
                mg = m
            dl, ddl = _raw_diffs(x, p0, p1, nh + k)
            if dl > r0:
                r0 = dl
            if ddl > r1:
                r1 = ddl
            if counts:
                if m < 0 or dl >= lv or ddl >= la:
                    flag[k] |= 1
            p0 = p1
            p1 = x
        mx[DEV, j] = dev
        # the pose coordinate: excursion, raw first and second differences
        aq = mx[Q, j]
        r2 = 0.0
        r3 = 0.0
        p0, p1 = hq[0, j], hq[1, j]
        e = exc[j]
        v, a = (_above(vel[j], dt), _above(acc[j], dt2)) if counts else (0.0, 0.0)
        for k in range(n):
            y = q[k, j]
            ay = abs(y)
            if ay > aq:
                aq = ay
            dy, ddy = _raw_diffs(y, p0, p1, nh + k)
            if dy > r2:
                r2 = dy
            if ddy > r3:
                r3 = ddy
            if counts:
                if ay > e:
                    flag[k] |= 1
                if dy >= v or ddy >= a:
                    flag[k] |= 2
            p0 = p1
            p1 = y
        mx[Q, j] = aq
        # the largest raw differences of this chunk, divided by dt (dt^2) once: the same
        # maxima as dividing every sample (rounding is monotonic), without 24 divisions a
        # sample
        for row, r, scale in ((LV, r0, dt), (LA, r1, dt2), (QV, r2, dt), (QA, r3, dt2)):
            w = r / scale
            if w > mx[row, j]:
                mx[row, j] = w
    margin[0] = mg
    if counts:
        b0 = 0
        b1 = 0
        for k in range(n):
            b0 += flag[k] & 1
            b1 += flag[k] >> 1
        bad[0] += b0
        bad[1] += b1
    # the history: the last two samples
    for j in range(6):
        if n >= 2:
            hL[0, j], hq[0, j] = L[n - 2, j], q[n - 2, j]
        else:
            hL[0, j], hq[0, j] = hL[1, j], hq[1, j]
        hL[1, j], hq[1, j] = L[n - 1, j], q[n - 1, j]
    return min(nh + n, 2)


def jitted():
    """The compiled chunk kernel (compiled, or loaded from numba's cache, on first use)."""
    global _KERNEL
    if _KERNEL is None:
        from numba import njit

        global _above, _raw_diffs
        _above = njit(cache=True, inline="always")(_above)
        _raw_diffs = njit(cache=True, inline="always")(_raw_diffs)
        _KERNEL = njit(cache=True)(_update)
    return _KERNEL


def update(q, L, hq, hL, nh, dt, lim, exc, vel, acc, mx, margin, bad, counts) -> int:
    """Run the kernel on one chunk; returns the new number of valid history samples."""
    return jitted()(np.ascontiguousarray(q, dtype=np.float64),
                   np.ascontiguousarray(L, dtype=np.float64), hq, hL, nh, dt, lim, exc, vel,
                   acc, mx, margin, bad, counts)
