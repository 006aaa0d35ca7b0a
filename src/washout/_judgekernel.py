"""The pipeline's metrics and fitness stages in one compiled pass per chunk (numba).

:class:`washout.metrics.MetricsAccumulator` and the fitness terms of :mod:`washout.pipeline`
keep running sums (shifted moments, trapezoid sums, maxima); in numpy each chunk costs some
thirty passes over (n, 6) arrays. This kernel updates the same sums in one pass, in place, with
the same formulas (sums taken sequentially rather than pairwise, so they agree to rounding:
tested against the numpy accumulators). numba is imported at the first call; cached on disk.
"""

from __future__ import annotations

import numpy as np

_KERNEL = None


def _moments(r, s, a0, b0, s0, s1, s2, s3, s4):
    """One sample into the shifted moments of (r, s): the sums of ``r - a0``, ``s - b0``, their
    squares and their product, in that order (both chunk bodies' running sums)."""
    da = r - a0
    db = s - b0
    return s0 + da, s1 + db, s2 + da * da, s3 + db * db, s4 + da * db


def _metrics_chunk(ref, sim, pose, m_a0, m_b0, m_s, m_first, m_last, m_max, started):
    """The metrics' sums of (ref, sim) over one chunk (m_s rows sa sb saa sbb sab ise_sum sq;
    m_first, m_last the first and last squared error; m_max rows max|err| max|pose|);
    ``started`` False: the chunk's first sample is the first ever (it sets the shifts and
    m_first).

    One column at a time, its sums in local variables: each sum still adds its samples in
    order, so the same numbers as a sample-by-sample pass, without a load and a store of the
    sums' arrays per addition."""
    n = ref.shape[0]
    for j in range(6):
        a0, b0 = m_a0[j], m_b0[j]
        s0, s1, s2, s3, s4 = m_s[0, j], m_s[1, j], m_s[2, j], m_s[3, j], m_s[4, j]
        s5, s6 = m_s[5, j], m_s[6, j]
        e_first, e_last = m_first[j], m_last[j]
        mx_e, mx_p = m_max[0, j], m_max[1, j]
        for k in range(n):
            r = ref[k, j]
            s = sim[k, j]
            p = pose[k, j]
            first = k == 0 and not started
            if first:
                a0 = r
                b0 = s
            s0, s1, s2, s3, s4 = _moments(r, s, a0, b0, s0, s1, s2, s3, s4)
            e = s - r
            e2 = e * e
            if first:
                e_first = e2
            s5 += e2
            s6 += e2
            e_last = e2
            if abs(e) > mx_e:
                mx_e = abs(e)
            if abs(p) > mx_p:
                mx_p = abs(p)
        m_a0[j], m_b0[j] = a0, b0
        m_s[0, j], m_s[1, j], m_s[2, j], m_s[3, j], m_s[4, j] = s0, s1, s2, s3, s4
        m_s[5, j], m_s[6, j] = s5, s6
        m_first[j], m_last[j] = e_first, e_last
        m_max[0, j], m_max[1, j] = mx_e, mx_p


def _fitness_chunk(ref, ref_felt, simc, pose, rest, width, dt,
                   f_a0, f_b0, f_s, f_first, f_last, f_prev, has_prev):
    """The fitness sums of (ref, simc) and the pose over one chunk (f_s rows sa sb saa sbb sab
    ise der dis; f_first / f_last rows err^2 der^2 pose^2, the first and last samples of each
    trapezoid; f_prev the previous error): the one body of :func:`_judge` and of the fused
    fitness kernel (:mod:`washout.kernels`). ``has_prev`` 0: the chunk's first sample is the
    first ever (it sets the shifts and the first trapezoid samples). Returns the new
    ``has_prev``.

    One column at a time, as :func:`_metrics_chunk` (each sum adds its samples in order)."""
    n = ref.shape[0]
    for j in range(6):
        a0, b0 = f_a0[j], f_b0[j]
        s0, s1, s2, s3, s4 = f_s[0, j], f_s[1, j], f_s[2, j], f_s[3, j], f_s[4, j]
        s5, s6, s7 = f_s[5, j], f_s[6, j], f_s[7, j]
        first0, first1, first2 = f_first[0, j], f_first[1, j], f_first[2, j]
        last0, last1, last2 = f_last[0, j], f_last[1, j], f_last[2, j]
        prev = f_prev[j]
        rj = rest[j]
        w = width[j]
        hp = has_prev
        for k in range(n):
            r = ref[k, j]
            sc = simc[k, j]
            p = pose[k, j]
            if hp == 0:
                a0 = r
                b0 = sc
            s0, s1, s2, s3, s4 = _moments(r, sc, a0, b0, s0, s1, s2, s3, s4)
            x = sc - rj
            err = ref_felt[k, j] - (x - min(max(x, -w), w))
            s5 += err * err
            last0 = err * err
            if hp == 0:
                first0 = err * err
                first2 = p * p
            else:
                d = (err - prev) / dt
                s6 += d * d
                if hp == 1:
                    first1 = d * d
                last1 = d * d
            prev = err
            s7 += p * p
            last2 = p * p
            hp = 2 if hp >= 1 else 1
        f_a0[j], f_b0[j] = a0, b0
        f_s[0, j], f_s[1, j], f_s[2, j], f_s[3, j], f_s[4, j] = s0, s1, s2, s3, s4
        f_s[5, j], f_s[6, j], f_s[7, j] = s5, s6, s7
        f_first[0, j], f_first[1, j], f_first[2, j] = first0, first1, first2
        f_last[0, j], f_last[1, j], f_last[2, j] = last0, last1, last2
        f_prev[j] = prev
    if n == 0:
        return has_prev
    return 2 if has_prev >= 1 or n >= 2 else 1


def _judge(ref, ref_felt, simc, sim, pose, rest, width, dt,
           m_a0, m_b0, m_s, m_first, m_last, m_max,
           f_a0, f_b0, f_s, f_first, f_last, f_prev, has_prev):
    """One chunk: the metrics of (ref, sim) and the fitness sums of (ref, simc)."""
    _metrics_chunk(ref, sim, pose, m_a0, m_b0, m_s, m_first, m_last, m_max, has_prev != 0)
    return _fitness_chunk(ref, ref_felt, simc, pose, rest, width, dt,
                          f_a0, f_b0, f_s, f_first, f_last, f_prev, has_prev)


def jitted():
    """Compile (or load from numba's cache) the chunk bodies, then the kernel that calls
    them; returns the kernel."""
    global _KERNEL, _metrics_chunk, _fitness_chunk, _moments
    if _KERNEL is not None:
        return _KERNEL
    from washout.kernels import LOCK  # two threads must not wrap the chunk bodies twice

    with LOCK:
        if _KERNEL is None:
            from numba import njit

            _moments = njit(cache=True, inline="always")(_moments)
            _metrics_chunk = njit(cache=True)(_metrics_chunk)
            _fitness_chunk = njit(cache=True)(_fitness_chunk)
            _KERNEL = njit(cache=True)(_judge)
    return _KERNEL


def new_state() -> dict:
    """The sums before the first sample (the kernel sets the shifts and first samples)."""
    z = np.zeros(6)
    return {"m_a0": z.copy(), "m_b0": z.copy(), "m_s": np.zeros((7, 6)), "m_first": z.copy(),
            "m_last": z.copy(), "m_max": np.zeros((2, 6)), "f_a0": z.copy(), "f_b0": z.copy(),
            "f_s": np.zeros((8, 6)), "f_first": np.zeros((3, 6)), "f_last": np.zeros((3, 6)),
            "f_prev": z.copy(), "has_prev": 0, "n": 0}


def update(run, ref, ref_felt, simc, sim, pose) -> None:
    """Add one chunk to ``run``'s metrics and fitness accumulators (a :class:`Run` whose
    accumulators were made with ``compiled``); see :mod:`washout.pipeline`."""
    kernel = jitted()
    st = run._judge_state
    c = np.ascontiguousarray
    ref, ref_felt, simc, sim, pose = (c(a, dtype=np.float64) for a in
                                      (ref, ref_felt, simc, sim, pose))
    if st is None:
        st = run._judge_state = new_state()
    st["has_prev"] = kernel(ref, ref_felt, simc, sim, pose, run._terms.rest, run._terms.width,
                             run.dt, st["m_a0"], st["m_b0"], st["m_s"], st["m_first"],
                             st["m_last"], st["m_max"], st["f_a0"], st["f_b0"], st["f_s"],
                             st["f_first"], st["f_last"], st["f_prev"], st["has_prev"])
    st["n"] += ref.shape[0]
