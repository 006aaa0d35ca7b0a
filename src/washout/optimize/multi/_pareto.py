"""Pareto dominance, Deb's constrained domination and hypervolume-based truncation.

Everything here works on plain arrays: objective values ``F`` of shape ``(n, n_obj)`` (to be
minimised) and total constraint violations ``cv`` of shape ``(n,)`` (``cv == 0`` means feasible).

Constrained domination (Deb, "An efficient constraint handling method for genetic algorithms",
Comput. Methods Appl. Mech. Eng. 186 (2000) 311-338; as used in NSGA-II, Deb et al., IEEE TEC 6(2),
2002, section V): ``a`` constrained-dominates ``b`` when ``a`` is feasible and ``b`` is not; or both
are infeasible and ``cv_a < cv_b``; or both are feasible and ``a`` Pareto-dominates ``b``.
"""

from __future__ import annotations

import numpy as np
from moocore import hv_contributions, pareto_rank


def dominates(fa, fb) -> bool:
    """``True`` when ``fa`` Pareto-dominates ``fb`` (minimisation): nowhere worse, once better."""
    fa = np.asarray(fa, dtype=float)
    fb = np.asarray(fb, dtype=float)
    return bool(np.all(fa <= fb) and np.any(fa < fb))


def constrained_dominates(fa, cva: float, fb, cvb: float) -> bool:
    """Deb's (2000) constrained domination of ``(fa, cva)`` over ``(fb, cvb)``."""
    if cva <= 0.0 and cvb > 0.0:
        return True
    if cva > 0.0 and cvb > 0.0:
        return bool(cva < cvb)
    if cva > 0.0:
        return False
    return dominates(fa, fb)


def constrained_rank(F, cv=None) -> np.ndarray:
    """Non-domination rank (1 = first front) under Deb's constrained domination.

    Feasible points are ranked by Pareto sorting; infeasible points come after every feasible
    front, one front per distinct violation value in increasing order (which is exactly the front
    structure constrained domination induces on infeasible points).
    """
    F = np.asarray(F, dtype=float)
    n = F.shape[0]
    cv = np.zeros(n) if cv is None else np.asarray(cv, dtype=float)
    rank = np.empty(n, dtype=int)
    feas = cv <= 0.0
    top = 0
    if feas.any():
        r = np.asarray(pareto_rank(F[feas]), dtype=int)
        r = r - r.min() + 1
        rank[feas] = r
        top = int(r.max())
    if (~feas).any():
        _, inv = np.unique(cv[~feas], return_inverse=True)
        rank[~feas] = top + 1 + inv
    return rank


def normalise_by(F, lower, upper) -> np.ndarray:
    """``(F - lower) / (upper - lower)``, with a zero range treated as one."""
    F = np.asarray(F, dtype=float)
    lower = np.asarray(lower, dtype=float)
    span = np.asarray(upper, dtype=float) - lower
    span = np.where(span > 0, span, 1.0)
    return (F - lower) / span


def hv_truncate(F, k: int, ref_offset: float = 1.1) -> np.ndarray:
    """Indices of ``k`` mutually non-dominated points kept by greedy hypervolume reduction.

    Repeatedly removes the point of least exclusive hypervolume contribution (the S-metric
    selection of SMS-EMOA, Beume, Naujoks & Emmerich, EJOR 181 (2007) 1653-1669), on objectives
    normalised by the set's own minimum and maximum with reference point ``ref_offset`` per
    objective. ``F`` should be non-dominated; duplicates are removed first.
    """
    F = np.asarray(F, dtype=float)
    n = F.shape[0]
    if n <= k:
        return np.arange(n)
    Fn = normalise_by(F, F.min(axis=0), F.max(axis=0))
    idx = np.arange(n)
    # exact duplicates contribute nothing: drop the later copies first
    _, first = np.unique(Fn, axis=0, return_index=True)
    if len(first) < n:
        keep_first = np.sort(first)
        if len(keep_first) >= k:
            idx = idx[keep_first]
        else:  # keep some duplicates to reach k
            dup = np.setdiff1d(idx, keep_first)
            return np.sort(np.concatenate([keep_first, dup[: k - len(keep_first)]]))
    ref = np.full(F.shape[1], ref_offset)
    while len(idx) > k:
        c = np.asarray(hv_contributions(Fn[idx], ref=ref), dtype=float)
        idx = np.delete(idx, int(np.argmin(c)))
    return idx


def distance_truncate(F, k: int) -> np.ndarray:
    """Indices of ``k`` points kept by removing, one at a time, the most crowded point.

    The truncation of SPEA2 (Zitzler, Laumanns & Thiele, TIK report 103, ETH Zurich 2001,
    section 3.2): the point whose nearest neighbour is closest goes first, ties broken by the
    second-nearest and so on; distances are L1 (as in Schott's spacing) on objectives normalised by
    the set's own minimum and maximum. The best point of each objective is never removed, so the
    extent of the set is kept. Exact duplicates go first.
    """
    F = np.asarray(F, dtype=float)
    n = F.shape[0]
    if n <= k:
        return np.arange(n)
    Fn = normalise_by(F, F.min(axis=0), F.max(axis=0))
    D = np.abs(Fn[:, None, :] - Fn[None, :, :]).sum(axis=2)
    np.fill_diagonal(D, np.inf)
    alive = np.ones(n, dtype=bool)
    protected = np.zeros(n, dtype=bool)
    protected[np.argmin(Fn, axis=0)] = True
    if protected.sum() >= k:  # fewer slots than objectives: keep the first extremes
        return np.sort(np.flatnonzero(protected))[:k]
    Dp = D.copy()
    Dp[protected, :] = np.inf  # protected points are never candidates for removal
    for _ in range(n - k):
        d1 = Dp.min(axis=1)
        tied = np.flatnonzero(d1 == d1.min())
        if len(tied) > 1:  # the closest pair (or more): compare the next-nearest distances
            sub = np.sort(D[tied], axis=1)
            tied = tied[np.lexsort(sub.T[::-1])[:1]]
        worst = int(tied[0])
        alive[worst] = False
        D[worst, :] = D[:, worst] = np.inf
        Dp[worst, :] = Dp[:, worst] = np.inf
    return np.flatnonzero(alive)


def even_subset(F, k: int, weight: float = 0.5) -> np.ndarray:
    """Indices of ``k`` points of a non-dominated set ``F`` spread as evenly as it allows.

    Objectives are normalised by the set's own minimum and maximum. For two objectives the points
    are sorted by f1 and ``k`` targets are placed at equal steps of arc length, the length of a
    step between neighbours being ``weight`` times its L1 plus ``1 - weight`` times its Euclidean
    length (Schott's spacing measures L1 gaps, Deb's spread Euclidean ones; 0.5 serves both); each
    target takes the nearest point, both ends included. For three or more objectives it is a
    farthest-point sample (L1) started from the best point of each objective. Slots left over
    because two targets took the same point (a gap in a disconnected front) are filled by
    farthest-point sampling. Our choice of truncation, not S-MOFWA's; its effect on the metrics is
    measured in ``docs/benchmarks-pareto.md``.
    """
    F = np.asarray(F, dtype=float)
    n = F.shape[0]
    if n <= k:
        return np.arange(n)
    Fn = normalise_by(F, F.min(axis=0), F.max(axis=0))
    chosen = np.zeros(n, dtype=bool)
    if F.shape[1] == 2:
        order = np.argsort(Fn[:, 0], kind="stable")
        d = np.diff(Fn[order], axis=0)
        step = weight * np.abs(d).sum(axis=1) + (1.0 - weight) * np.linalg.norm(d, axis=1)
        s = np.concatenate([[0.0], np.cumsum(step)])
        t = np.linspace(0.0, s[-1], k)
        pos = np.clip(np.searchsorted(s, t), 1, n - 1)
        chosen[order[np.where(t - s[pos - 1] <= s[pos] - t, pos - 1, pos)]] = True
    else:
        ends = np.unique(np.argmin(Fn, axis=0))
        chosen[ends[:k]] = True
    dist = np.full(n, np.inf)
    for j in np.flatnonzero(chosen):
        dist = np.minimum(dist, np.abs(Fn - Fn[j]).sum(axis=1))
    while chosen.sum() < k:  # farthest-point fill
        j = int(np.argmax(np.where(chosen, -1.0, dist)))
        chosen[j] = True
        dist = np.minimum(dist, np.abs(Fn - Fn[j]).sum(axis=1))
    return np.flatnonzero(chosen)


def select(F, cv, k: int) -> np.ndarray:
    """Indices of ``k`` points: whole constrained fronts in order, the last one cut by hypervolume.

    The last feasible front that does not fit is reduced with :func:`hv_truncate`; an infeasible
    front that does not fit is cut in index order (all its points have the same violation).
    """
    F = np.asarray(F, dtype=float)
    cv = np.asarray(cv, dtype=float)
    rank = constrained_rank(F, cv)
    chosen: list[np.ndarray] = []
    left = k
    for r in np.unique(rank):
        front = np.flatnonzero(rank == r)
        if len(front) <= left:
            chosen.append(front)
            left -= len(front)
        else:
            if cv[front[0]] <= 0.0:
                chosen.append(front[hv_truncate(F[front], left)])
            else:
                chosen.append(front[:left])
            left = 0
        if left == 0:
            break
    return np.concatenate(chosen) if chosen else np.empty(0, dtype=int)
