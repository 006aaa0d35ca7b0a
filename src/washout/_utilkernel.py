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


def _update(q, L, hq, hL, nh, dt, lim, exc, vel, acc, mx, margin, bad, counts):
    """q, L (n, 6); hq, hL (2, 6) the last two samples of the history (nh of them valid);
    lim = [leg_min, leg_max, leg_mid, leg_vmax, leg_amax]; mx (6, 6) maxima, margin (1,),
    bad (2,) counts, all updated in place."""
    n = q.shape[0]
    dt2 = dt * dt
    # the largest raw differences of this chunk, divided by dt (dt^2) once at its end: the
    # same maxima as dividing every sample (rounding is monotonic), without 24 divisions a
    # sample; the counts, which compare every sample with its limit, still divide
    raw = np.zeros((4, 6))  # |dL| |d2L| |dq| |d2q|
    for k in range(n):
        over = False
        over_rate = False
        for j in range(6):
            x = L[k, j]
            y = q[k, j]
            d = abs(x - lim[2])
            if d > mx[DEV, j]:
                mx[DEV, j] = d
            m = min(x - lim[0], lim[1] - x)
            if m < margin[0]:
                margin[0] = m
            ay = abs(y)
            if ay > mx[Q, j]:
                mx[Q, j] = ay
            dl = 0.0
            ddl = 0.0
            dy = 0.0
            ddy = 0.0
            if nh >= 1:
                dL = x - hL[1, j]
                dq = y - hq[1, j]
                dl = abs(dL)
                dy = abs(dq)
                if nh >= 2:
                    ddl = abs(dL - (hL[1, j] - hL[0, j]))
                    ddy = abs(dq - (hq[1, j] - hq[0, j]))
            if dl > raw[0, j]:
                raw[0, j] = dl
            if ddl > raw[1, j]:
                raw[1, j] = ddl
            if dy > raw[2, j]:
                raw[2, j] = dy
            if ddy > raw[3, j]:
                raw[3, j] = ddy
            if counts:
                if m < 0 or dl / dt > lim[3] or ddl / dt2 > lim[4] or ay > exc[j]:
                    over = True
                if dy / dt > vel[j] or ddy / dt2 > acc[j]:
                    over_rate = True
        if counts:
            if over:
                bad[0] += 1
            if over_rate:
                bad[1] += 1
        for j in range(6):
            hL[0, j] = hL[1, j]
            hL[1, j] = L[k, j]
            hq[0, j] = hq[1, j]
            hq[1, j] = q[k, j]
        if nh < 2:
            nh += 1
    for j in range(6):
        for row, r, scale in ((LV, 0, dt), (LA, 1, dt2), (QV, 2, dt), (QA, 3, dt2)):
            v = raw[r, j] / scale
            if v > mx[row, j]:
                mx[row, j] = v
    return nh


def jitted():
    """The compiled chunk kernel (compiled, or loaded from numba's cache, on first use)."""
    global _KERNEL
    if _KERNEL is None:
        from numba import njit

        _KERNEL = njit(cache=True)(_update)
    return _KERNEL


def update(q, L, hq, hL, nh, dt, lim, exc, vel, acc, mx, margin, bad, counts) -> int:
    """Run the kernel on one chunk; returns the new number of valid history samples."""
    return jitted()(np.ascontiguousarray(q, dtype=np.float64),
                   np.ascontiguousarray(L, dtype=np.float64), hq, hL, nh, dt, lim, exc, vel,
                   acc, mx, margin, bad, counts)
