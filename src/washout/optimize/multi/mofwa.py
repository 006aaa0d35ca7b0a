"""S-MOFWA: an S-metric (hypervolume) based multi-objective fireworks algorithm.

After Liu, Zheng & Tan, "S-metric based multi-objective fireworks algorithm", IEEE CEC 2015,
1257-1264, and Tan, *Fireworks Algorithm*, Springer 2015, ch. 12: explosions explore, the next
fireworks are chosen from fireworks and sparks by their S-metric (hypervolume) contribution in a
(mu + lambda) way, and an external archive keeps the best non-dominated set found, updated with a
whole generation at once.

What this implementation does, generation by generation (all in the box normalised to [0, 1]^d):

1. *Quality.* The fireworks are ordered by Deb's constrained non-domination rank and, inside a
   rank, by decreasing exclusive hypervolume contribution; a firework's scalar "fitness" ``y_i`` is
   its position in that order (0 = best).
2. *Spark counts and amplitudes* follow FWA (Tan & Zhu, ICSI 2010): ``s_i = m (y_max - y_i + eps)
   / (sum_j (y_max - y_j) + eps)`` bounded to ``[round(a m), round(b m)]``, and
   ``A_i = A_hat (y_i - y_min + eps) / (sum_j (y_j - y_min) + eps)``, floored by EFWA's minimal
   amplitude ``A_min(t) = A_init - (A_init - A_final) / T * sqrt((2 T - t) t)`` (Zheng, Janecek &
   Tan, CEC 2013) with ``t`` evaluations used of the budget ``T``.
3. *Explosion* (EFWA): every dimension moves with probability 1/2 by its own offset
   ``A_i U(-1, 1)`` (by default the probability falls linearly with the evaluations used, to
   ``dims_final / d`` at the end: late in the budget a spark changes about two coordinates, as
   polynomial mutation's ``1 / d`` does; our addition, not EFWA's); a coordinate that leaves the
   box is clipped to the bound (default, ``mapping="clip"``, what pymoo's operators do; it puts
   points exactly on the bounds, which pays off greatly where optima lie there, as on ZDT, and
   made no difference on our problems with interior optima, see ``docs/benchmarks-pareto.md``),
   mirrored back into it (``mapping="reflect"``) or resampled uniformly (EFWA's rule,
   ``mapping="random"``).
4. *Gaussian sparks* (EFWA form, guided by the archive): ``x_k + (a_k - x_k) e`` with
   ``e ~ N(0, 1)`` on the dimensions drawn as in step 3, ``x`` a random firework and ``a`` a random
   archive member (EFWA uses the single best point, which a multi-objective problem lacks).
   Optionally (``guided=True``) one GFWA guiding spark per firework, ``x + mean(best sigma of its
   sparks) - mean(worst sigma)`` (Li, Zheng & Tan, IEEE TEC 21(1) 2017, 153-166), evaluated with
   the next batch; NSFWA (Li & Tan, ICSI 2022) adds a multi-objective guided mutation of this kind.
   *Redraw sparks* (our addition, not in S-MOFWA): ``n_redraw`` archive members with one random
   coordinate redrawn uniformly in its range (uniform mutation). Without them S-MOFWA collapsed
   onto the f1 = 0 end of ZDT2's concave front in 5 of 11 seeds (a point that only moves sideways
   along a concave front is dominated unless the rest of its coordinates are already as good);
   three per generation fixed that in 11 of 11 seeds, at a small cost elsewhere (median hv over 11
   seeds at 10 000 evaluations, with against without: ZDT1 0.835 / 0.839, ZDT3 0.684 / 0.687).
   *Gap sparks* (our addition): from ``gap_from`` of the budget on, ``n_gap`` points drawn
   between two neighbours of the record (step 7), the pair picked with probability proportional
   to the square of its distance in normalised objective space, so the widest holes of the front
   are filled first.
5. *Selection* of the next ``n`` fireworks from fireworks + sparks: whole constrained fronts in
   order, the last one cut by greedy least-hypervolume-contribution removal.
6. *Archive*: archive + new feasible points, non-dominated filtering, then greedy hypervolume
   truncation to the archive size (one removal at a time, contributions recomputed).
7. *Even front* (``even_front``, our addition): a record of every feasible non-dominated point
   found (up to ``record_size``), and the returned front is an even subset of it
   (:func:`~washout.optimize.multi._pareto.even_subset`: equal arc-length steps along a
   two-objective front, a farthest-point sample for more objectives). The hypervolume archive
   of step 6 steers the search but is denser near the knee of a convex front, which the
   uniformity metrics penalise. :data:`HV_OPTIONS` returns that archive instead.

Departures from the paper, on purpose or for want of its full text: the scalar quality of step 1
(the chapter's exact assignment was not available to us); EFWA explosion, minimal amplitude and
archive-guided Gaussian sparks instead of the original FWA operators (the original ones bias the
search toward the origin, see ``fireworks.md``); clipping at the bounds by default (EFWA's
uniform resampling throws away every step that crosses a bound); 10 explosion and 30 Gaussian
sparks per generation with ``A_hat`` = 1, the falling number of moved dimensions, the redraw and
gap sparks and the even front (tuned on ZDT1, eq. (16) and MOP7 with seeds 0-2, measured in
``docs/benchmarks-pareto.md``; :data:`HV_OPTIONS` restores the earlier, closer-to-published
setting of 40 explosion sparks and the hypervolume archive as front); constrained domination
(Deb 2000) for constraints; hypervolume always on objectives normalised by the current set's range
with reference point 1.1. The guiding spark did not help on our problems and is off by default.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
from moocore import hv_contributions, is_nondominated

from washout.errors import ParameterError
from washout.optimize._evaluate import PopulationEvaluator
from washout.optimize.constraints import total_violation
from washout.optimize.fireworks import _parse_bounds
from washout.optimize.multi._pareto import (
    constrained_rank,
    distance_truncate,
    even_subset,
    hv_truncate,
    normalise_by,
    select,
)

_EPS = np.finfo(float).eps

#: Default options of :class:`MOFireworks` (amplitudes are fractions of each variable's range).
DEFAULT_OPTIONS: dict[str, Any] = {
    "n_fireworks": 10,  # n
    "n_sparks": 10,  # m, explosion sparks per generation in total (FWA's default is 50)
    "a": 0.04,  # lower bound of sparks per firework, as a fraction of m (FWA)
    "b": 0.8,  # upper bound, fraction of m (FWA)
    "amplitude_max": 1.0,  # A_hat, shared out by the formula (FWA's 40 on [-100, 100] is 0.2)
    "amplitude_init": 0.02,  # EFWA A_init, fraction of the range
    "amplitude_final": 0.001,  # EFWA A_final
    "n_gaussian": 30,  # m_hat, Gaussian sparks per generation (FWA's default is 5)
    "archive_size": 100,
    "n_init": None,  # first population; None -> n_sparks + n_gaussian
    "n_redraw": 3,  # archive members with one coordinate redrawn uniformly, per generation
    "mapping": "clip",  # out-of-box coordinate: "clip", "reflect" or "random" (EFWA)
    "guided": False,  # one GFWA guiding spark per firework (Li, Zheng & Tan, IEEE TEC 2017)
    "sigma": 0.2,  # GFWA: fraction of a firework's sparks averaged at each end of the ranking
    "truncation": "hv",  # archive truncation: "hv" (S-metric) or "distance" (SPEA2's)
    "n_gap": 20,  # gap sparks per generation: between archive neighbours, widest gaps first
    "gap_from": 0.7,  # fraction of the budget used before the gap sparks start
    "n_extreme": 0,  # sparks per objective around the archive's best point on it, per generation
    "n_de": 0,  # DE sparks per generation from the archive, a + 0.5 (b - c), binomial CR 0.9
    "front_truncation": None,  # cut of the pool to the returned front (None: truncation)
    "pool_size": None,  # archive kept during the search (None: archive_size); front: archive_size
    "dims_final": 2,  # dimensions a spark moves on average at the end (None: d / 2 throughout)
    "even_front": True,  # front: an even subset of a record of every non-dominated point found
    "record_size": 1000,  # points kept in that record (pruned evenly at 1.5 times this)
}


#: The defaults before the even front (the first round of issue 9, ``compare``'s ``mofwa_hv``):
#: the returned front is the hypervolume-truncated archive, 40 explosion sparks, EFWA's 1/2 of the
#: dimensions moved throughout, no gap sparks. The closest to the published S-MOFWA.
HV_OPTIONS: dict[str, Any] = {"even_front": False, "n_sparks": 40, "dims_final": None,
                              "n_gap": 0, "gap_from": 0.0}

#: Options for evenly spread fronts (``compare``'s ``mofwa_even``), on top of :data:`HV_OPTIONS`:
#: the archive is cut by SPEA2's distance truncation instead of hypervolume, and each generation
#: adds 10 gap sparks, 3 sparks at each end of the front and 50 DE sparks, with 10 explosion and
#: no Gaussian sparks. Measured in ``docs/benchmarks-pareto.md``; superseded by the default's
#: even front, kept so that its figures can be reproduced.
EVEN_OPTIONS: dict[str, Any] = {**HV_OPTIONS, "truncation": "distance", "n_gap": 10,
                                "n_extreme": 3, "n_de": 50, "n_gaussian": 0, "n_sparks": 10}


def _check_options(options: dict | None) -> dict[str, Any]:
    opts = dict(DEFAULT_OPTIONS)
    if options:
        unknown = sorted(set(options) - set(opts))
        if unknown:
            raise ParameterError(
                f"unknown MOFWA option(s) {unknown}; expected some of {sorted(DEFAULT_OPTIONS)}"
            )
        opts.update(options)
    for key in ("n_fireworks", "n_sparks", "archive_size"):
        if int(opts[key]) < 1:
            raise ParameterError(f"MOFWA option {key} must be >= 1, got {opts[key]!r}")
    for key in ("n_gaussian", "n_redraw", "n_gap", "n_extreme", "n_de"):
        if int(opts[key]) < 0:
            raise ParameterError(f"MOFWA option {key} must be >= 0, got {opts[key]!r}")
    if not 0.0 <= float(opts["a"]) < float(opts["b"]) <= 1.0:
        raise ParameterError(
            f"MOFWA options need 0 <= a < b <= 1, got a={opts['a']!r}, b={opts['b']!r}"
        )
    for key in ("amplitude_max", "amplitude_init", "amplitude_final"):
        if not float(opts[key]) > 0.0:
            raise ParameterError(f"MOFWA option {key} must be > 0, got {opts[key]!r}")
    if opts["mapping"] not in ("random", "reflect", "clip"):
        raise ParameterError(
            f"MOFWA option mapping must be 'reflect', 'random' or 'clip', got {opts['mapping']!r}"
        )
    if opts["front_truncation"] not in (None, "hv", "distance"):
        raise ParameterError("MOFWA option front_truncation must be None, 'hv' or 'distance', "
                             f"got {opts['front_truncation']!r}")
    if opts["truncation"] not in ("hv", "distance"):
        raise ParameterError(
            f"MOFWA option truncation must be 'hv' or 'distance', got {opts['truncation']!r}"
        )
    if not 0.0 <= float(opts["gap_from"]) <= 1.0:
        raise ParameterError(f"MOFWA option gap_from must be in [0, 1], got {opts['gap_from']!r}")
    if opts["dims_final"] is not None and not float(opts["dims_final"]) > 0.0:
        raise ParameterError(f"MOFWA option dims_final must be None or > 0, "
                             f"got {opts['dims_final']!r}")
    if int(opts["record_size"]) < int(opts["archive_size"]):
        raise ParameterError(f"MOFWA option record_size must be >= archive_size, "
                             f"got {opts['record_size']!r}")
    if opts["pool_size"] is not None and int(opts["pool_size"]) < int(opts["archive_size"]):
        raise ParameterError(
            f"MOFWA option pool_size must be None or >= archive_size, got {opts['pool_size']!r}"
        )
    if opts["n_init"] is not None and int(opts["n_init"]) < 1:
        raise ParameterError(f"MOFWA option n_init must be >= 1 or None, got {opts['n_init']!r}")
    return opts


def _check_bounds(bounds) -> np.ndarray:
    """(d, 2) array of the box: :func:`washout.optimize.fireworks._parse_bounds`' dialect
    (pairs or ``scipy.optimize.Bounds``), its message, as a ParameterError."""
    try:
        lo, hi = _parse_bounds(bounds)
    except ValueError as e:
        raise ParameterError(str(e)) from None
    return np.column_stack([lo, hi])


@dataclasses.dataclass
class MultiResult:
    """Result of :func:`minimize_multi`.

    Attributes
    ----------
    X, F : ndarray
        The final non-dominated feasible set: decision vectors ``(k, d)`` and objectives
        ``(k, n_obj)``. When nothing feasible was found, the least-violating point(s).
    G : ndarray or None
        Constraint values of ``X`` (``g <= 0`` feasible), ``None`` without constraints.
    cv : ndarray
        Total violation of each point of ``X`` (zeros when feasible).
    nfev, nit : int
        Evaluations used and generations run.
    history : list of dict
        Per generation: ``nit``, ``nfev``, ``n_front`` (archive size), ``ideal`` and ``nadir`` of
        the archive.
    success : bool
        ``True`` when at least one feasible point was found.
    message : str
    method : str
    """

    X: np.ndarray
    F: np.ndarray
    G: np.ndarray | None
    cv: np.ndarray
    nfev: int
    nit: int
    history: list[dict]
    success: bool
    message: str
    method: str = "mofwa"


class MOFireworks:
    """Ask/tell S-MOFWA (see the module docstring for the algorithm and its sources).

    Parameters
    ----------
    bounds : sequence of (low, high)
        Box of the decision vector.
    n_obj : int
        Number of objectives (minimised).
    seed : int, numpy Generator or None
        Passed to :func:`numpy.random.default_rng`.
    budget : int
        Evaluation budget; drives EFWA's minimal amplitude schedule and caps :meth:`ask`.
    options : dict, optional
        Overrides of :data:`DEFAULT_OPTIONS`.

    Examples
    --------
    >>> opt = MOFireworks([(0, 1)] * 3, 2, seed=1, budget=200)
    >>> while not opt.done:
    ...     X = opt.ask()
    ...     opt.tell(X, np.c_[X[:, 0], 1 - X[:, 0] + X[:, 1:].sum(axis=1)])
    >>> opt.nfev
    200
    """

    def __init__(self, bounds, n_obj: int, *, seed=None, budget: int, options: dict | None = None):
        self.bounds = _check_bounds(bounds)
        if int(n_obj) < 2:
            raise ParameterError(f"n_obj must be >= 2 for multi-objective search, got {n_obj!r}")
        if int(budget) < 1:
            raise ParameterError(f"budget must be a positive number of evaluations, got {budget!r}")
        self.n_obj = int(n_obj)
        self.budget = int(budget)
        self.options = _check_options(options)
        self.rng = np.random.default_rng(seed)
        d = self.bounds.shape[0]
        self.nfev = 0
        self.nit = 0
        self.history: list[dict] = []
        # fireworks (normalised decision vectors), their objectives and violations
        self._U = np.empty((0, d))
        self._F = np.empty((0, self.n_obj))
        self._cv = np.empty(0)
        # archive (decision vectors as evaluated), objectives, violations
        self._aX = np.empty((0, d))
        self._aF = np.empty((0, self.n_obj))
        self._acv = np.empty(0)
        # record of the feasible non-dominated points found (even_front): decision vectors, F
        self._rX = np.empty((0, d))
        self._rF = np.empty((0, self.n_obj))
        # sparks waiting for tell(): their normalised positions and parent fireworks
        self._pending_U = np.empty((0, d))
        self._pending_parent = np.empty(0, dtype=int)
        self._guiding_U = np.empty((0, d))  # guiding sparks to evaluate with the next batch

    # ------------------------------------------------------------------ helpers
    @property
    def n_var(self) -> int:
        return self.bounds.shape[0]

    @property
    def done(self) -> bool:
        """``True`` once the evaluation budget is used up."""
        return self.nfev >= self.budget

    def _to_x(self, U: np.ndarray) -> np.ndarray:
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        return lo + U * (hi - lo)

    def _to_u(self, X: np.ndarray) -> np.ndarray:
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        return np.clip((X - lo) / (hi - lo), 0.0, 1.0)

    def _resample_outside(self, U: np.ndarray) -> np.ndarray:
        if self.options["mapping"] == "clip":
            return np.clip(U, 0.0, 1.0)
        if self.options["mapping"] == "reflect":
            U = np.abs(U)  # mirror at 0, then at 1 (period 2)
            U = np.where(U > 1.0, 2.0 - U, U)
        bad = (U < 0.0) | (U > 1.0)
        if bad.any():
            U[bad] = self.rng.random(int(bad.sum()))
        return U

    def _quality_order(self) -> np.ndarray:
        """Position of each firework in (constrained rank, -HV contribution) order; 0 is best."""
        F, cv = self._F, self._cv
        n = len(F)
        rank = constrained_rank(F, cv)
        contrib = np.zeros(n)
        for r in np.unique(rank):
            front = np.flatnonzero(rank == r)
            if cv[front[0]] > 0.0 or len(front) == 1:
                continue
            Fn = normalise_by(F[front], F[front].min(axis=0), F[front].max(axis=0))
            contrib[front] = hv_contributions(Fn, ref=np.full(self.n_obj, 1.1))
        order = np.lexsort((-contrib, rank))
        pos = np.empty(n)
        pos[order] = np.arange(n)
        return pos

    def _amplitude_min(self) -> float:
        a0 = float(self.options["amplitude_init"])
        a1 = float(self.options["amplitude_final"])
        t = min(self.nfev, self.budget)
        T = self.budget
        return a0 - (a0 - a1) / T * np.sqrt((2 * T - t) * t)

    def _dim_rate(self) -> float:
        """Probability that a spark moves a dimension: EFWA's 1/2, or with ``dims_final`` falling
        linearly with the evaluations used to ``dims_final / d`` (our addition: late in the budget
        a spark changes few coordinates, as polynomial mutation's 1/d does)."""
        k = self.options["dims_final"]
        if k is None:
            return 0.5
        end = min(0.5, float(k) / self.n_var)
        return 0.5 + (end - 0.5) * min(self.nfev, self.budget) / self.budget

    # ------------------------------------------------------------------ ask / tell
    def ask(self) -> np.ndarray:
        """Next batch of decision vectors to evaluate, shape ``(k, d)``; empty once done."""
        left = self.budget - self.nfev
        if left <= 0:
            return np.empty((0, self.n_var))
        o = self.options
        d = self.n_var
        if len(self._U) == 0:  # first generation: uniform sample of the box
            n0 = o["n_init"] or (int(o["n_sparks"]) + int(o["n_gaussian"]))
            U = self.rng.random((min(int(n0), left), d))
            return self._to_x(U)
        y = self._quality_order()
        m = int(o["n_sparks"])
        lo_s, hi_s = max(1, round(o["a"] * m)), max(1, round(o["b"] * m))
        s = m * (y.max() - y + _EPS) / (np.sum(y.max() - y) + _EPS)
        s = np.clip(np.round(s), lo_s, hi_s).astype(int)
        A = o["amplitude_max"] * (y - y.min() + _EPS) / (np.sum(y - y.min()) + _EPS)
        A = np.maximum(A, self._amplitude_min())
        rate = self._dim_rate()
        parts = [self._guiding_U]
        parents = [np.full(len(self._guiding_U), -1)]
        for i in range(len(self._U)):
            k = int(s[i])
            mask = self.rng.random((k, d)) < rate
            none = ~mask.any(axis=1)
            mask[none, self.rng.integers(0, d, int(none.sum()))] = True
            off = A[i] * self.rng.uniform(-1.0, 1.0, (k, d))
            parts.append(self._U[i] + np.where(mask, off, 0.0))
            parents.append(np.full(k, i))
        ng = int(o["n_gaussian"])
        if ng > 0:
            guide_U = self._to_u(self._aX) if len(self._aX) else self._U
            xi = self._U[self.rng.integers(0, len(self._U), ng)]
            ai = guide_U[self.rng.integers(0, len(guide_U), ng)]
            e = self.rng.standard_normal((ng, 1))
            mask = self.rng.random((ng, d)) < rate
            none = ~mask.any(axis=1)
            mask[none, self.rng.integers(0, d, int(none.sum()))] = True
            parts.append(np.where(mask, xi + (ai - xi) * e, xi))
            parents.append(np.full(ng, -1))
        nu = int(o["n_redraw"])
        if nu > 0 and len(self._aX):  # one coordinate of an archive member redrawn uniformly
            base = self._to_u(self._aX)[self.rng.integers(0, len(self._aX), nu)].copy()
            j = self.rng.integers(0, d, nu)
            base[np.arange(nu), j] = self.rng.random(nu)
            parts.append(base)
            parents.append(np.full(nu, -1))
        ngap = int(o["n_gap"])
        if ngap > 0 and len(self._aX) >= 2 and self.nfev >= float(o["gap_from"]) * self.budget:
            parts.append(self._gap_sparks(ngap))
            parents.append(np.full(ngap, -1))
        nde = int(o["n_de"])
        if nde > 0 and len(self._aX) >= 3:
            # DE/rand/1/bin on archive members (Storn & Price, J. Global Optim. 11, 1997), F = 0.5
            aU = self._to_u(self._aX)
            r = np.array([self.rng.choice(len(aU), 3, replace=False) for _ in range(nde)])
            a, b, c = aU[r[:, 0]], aU[r[:, 1]], aU[r[:, 2]]
            cross = self.rng.random((nde, d)) < 0.9
            cross[np.arange(nde), self.rng.integers(0, d, nde)] = True
            parts.append(np.where(cross, a + 0.5 * (b - c), a))
            parents.append(np.full(nde, -1))
        ne = int(o["n_extreme"])
        if ne > 0 and len(self._aX):
            # the ends of the front: Gaussian steps of EFWA's minimal amplitude around the
            # archive's best point on each objective (our addition, for the front's extent)
            ends = self._to_u(self._aX)[np.argmin(self._aF, axis=0)]
            base = np.repeat(ends, ne, axis=0)
            parts.append(base + self._amplitude_min() * self.rng.standard_normal(base.shape))
            parents.append(np.full(len(base), -1))
        U = self._resample_outside(np.concatenate(parts))
        parent = np.concatenate(parents)
        if len(U) > left:
            pick = np.sort(self.rng.permutation(len(U))[:left])
            U, parent = U[pick], parent[pick]
        self._guiding_U = np.empty((0, d))
        self._pending_U, self._pending_parent = U, parent
        self._pending_fireworks = self._U.copy()
        return self._to_x(U)

    def _gap_sparks(self, k: int) -> np.ndarray:
        """Sparks between two neighbouring archive members, the pair drawn with probability
        proportional to its distance in normalised objective space (our addition, for evenly
        spread fronts): ``u_a + r (u_b - u_a)``, ``r ~ U(0, 1)``. Neighbours are consecutive
        points along f1 for two objectives, nearest neighbours (L1) for more."""
        X, F = (self._rX, self._rF) if len(self._rF) >= 2 else (self._aX, self._aF)
        aU = self._to_u(X)
        Fn = normalise_by(F, F.min(axis=0), F.max(axis=0))
        if self.n_obj == 2:
            order = np.argsort(Fn[:, 0], kind="stable")
            a, b = order[:-1], order[1:]
        else:
            from scipy.spatial import cKDTree

            _, nn = cKDTree(Fn).query(Fn, k=2, p=1)
            a, b = nn[:, 0], nn[:, 1]
        w = np.abs(Fn[a] - Fn[b]).sum(axis=1) ** 2  # widest gaps first
        p = w / w.sum() if w.sum() > 0 else None
        pick = self.rng.choice(len(a), size=k, p=p)
        r = self.rng.random((k, 1))
        return aU[a[pick]] + r * (aU[b[pick]] - aU[a[pick]])

    def _make_guiding(self, U, F, cv) -> np.ndarray:
        """GFWA guiding sparks: firework + mean of its best sparks - mean of its worst sparks.

        Sparks of one firework are ordered by constrained non-domination rank, ties by the sum of
        objectives normalised over those sparks (a multi-objective stand-in for GFWA's fitness
        order; NSFWA's guided mutation, Li & Tan 2022, is built on the same idea).
        """
        out = []
        sigma = float(self.options["sigma"])
        for i in np.unique(self._pending_parent):
            if i < 0:
                continue
            idx = np.flatnonzero(self._pending_parent == i)
            k = len(idx)
            if k < 2:
                continue
            Fi, cvi = F[idx], cv[idx]
            rank = constrained_rank(Fi, cvi)
            tie = normalise_by(Fi, Fi.min(axis=0), Fi.max(axis=0)).sum(axis=1)
            order = idx[np.lexsort((tie, rank))]
            t = max(1, int(np.ceil(sigma * k)))
            if 2 * t > k:
                t = k // 2
            delta = U[order[:t]].mean(axis=0) - U[order[-t:]].mean(axis=0)
            out.append(self._pending_fireworks[i] + delta)
        if not out:
            return np.empty((0, self.n_var))
        return self._resample_outside(np.asarray(out))

    def tell(self, X, F, cv=None) -> None:
        """Report objectives ``F`` ``(k, n_obj)`` and violations ``cv`` ``(k,)`` of points ``X``."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        F = np.asarray(F, dtype=float).reshape(len(X), -1) if len(X) else np.empty((0, self.n_obj))
        if X.shape[1] != self.n_var or F.shape[1] != self.n_obj:
            raise ParameterError(
                f"tell expects X of shape (k, {self.n_var}) and F of shape (k, {self.n_obj}), "
                f"got {X.shape} and {F.shape}"
            )
        cv = np.zeros(len(X)) if cv is None else np.asarray(cv, dtype=float).reshape(len(X))
        # a NaN/inf objective counts as infinitely bad but feasible points stay comparable
        bad = ~np.all(np.isfinite(F), axis=1)
        if bad.any():
            F = F.copy()
            F[bad] = np.finfo(float).max / 10
            cv = cv.copy()
            cv[bad] = np.maximum(cv[bad], np.inf)
        U = self._to_u(X)
        if (
            self.options["guided"]
            and len(self._pending_U) == len(U)
            and np.allclose(self._pending_U, U, rtol=0.0, atol=1e-12)
        ):
            self._guiding_U = self._make_guiding(U, F, cv)
        self._pending_U = np.empty((0, self.n_var))
        self._pending_parent = np.empty(0, dtype=int)
        self.nfev += len(X)
        self.nit += 1
        # fireworks: (mu + lambda) S-metric selection
        PU = np.concatenate([self._U, U])
        PF = np.concatenate([self._F, F])
        Pcv = np.concatenate([self._cv, cv])
        keep = select(PF, Pcv, int(self.options["n_fireworks"]))
        self._U, self._F, self._cv = PU[keep], PF[keep], Pcv[keep]
        self._update_archive(X, F, cv)
        if self.options["even_front"]:
            self._update_record(X[cv <= 0.0], F[cv <= 0.0])
        self.history.append(
            {
                "nit": self.nit,
                "nfev": self.nfev,
                "n_front": len(self._aF),
                "ideal": self._aF.min(axis=0).tolist() if len(self._aF) else None,
                "nadir": self._aF.max(axis=0).tolist() if len(self._aF) else None,
            }
        )

    def _update_archive(self, X, F, cv) -> None:
        AU = np.concatenate([self._aX, X])
        AF = np.concatenate([self._aF, F])
        Acv = np.concatenate([self._acv, cv])
        feas = Acv <= 0.0
        if feas.any():
            AU, AF, Acv = AU[feas], AF[feas], Acv[feas]
            nd = is_nondominated(AF)
            AU, AF, Acv = AU[nd], AF[nd], Acv[nd]
            # drop exact duplicates in objective space
            _, first = np.unique(AF, axis=0, return_index=True)
            first = np.sort(first)
            AU, AF, Acv = AU[first], AF[first], Acv[first]
            keep = self._truncate(AF, int(self.options["pool_size"] or
                                          self.options["archive_size"]))
        else:  # nothing feasible yet: keep the least-violating point
            keep = np.array([int(np.argmin(Acv))])
        self._aX, self._aF, self._acv = AU[keep], AF[keep], Acv[keep]

    def _update_record(self, X, F) -> None:
        """Add feasible points to the record; keep it non-dominated, without duplicates, and
        pruned evenly to ``record_size`` once it exceeds 1.5 times that. No random numbers are
        drawn; the record steers the search only through the gap sparks."""
        if not len(F):
            return
        RX = np.concatenate([self._rX, X])
        RF = np.concatenate([self._rF, F])
        nd = is_nondominated(RF)
        RX, RF = RX[nd], RF[nd]
        _, first = np.unique(RF, axis=0, return_index=True)
        first = np.sort(first)
        RX, RF = RX[first], RF[first]
        size = int(self.options["record_size"])
        if len(RF) > 1.5 * size:
            keep = even_subset(RF, size)
            RX, RF = RX[keep], RF[keep]
        self._rX, self._rF = RX, RF

    # ------------------------------------------------------------------ results and state
    def _truncate(self, F, size, how=None):
        if (how or self.options["truncation"]) == "distance":
            return distance_truncate(F, size)
        return hv_truncate(F, size)

    @property
    def front(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The archive, cut to ``archive_size`` points when a larger pool is kept:
        ``(X, F, cv)``."""
        keep = np.arange(len(self._aF))
        size = int(self.options["archive_size"])
        if self.options["even_front"] and len(self._rF):
            keep = even_subset(self._rF, size)
            return self._rX[keep].copy(), self._rF[keep].copy(), np.zeros(len(keep))
        if len(keep) > size and np.all(self._acv <= 0.0):
            keep = self._truncate(self._aF, size, self.options["front_truncation"])
        return self._aX[keep].copy(), self._aF[keep].copy(), self._acv[keep].copy()

    def state_dict(self) -> dict:
        """Everything needed to resume, as plain Python values (JSON-serialisable)."""
        d = self.n_var
        return {
            "version": 1,
            "bounds": self.bounds.tolist(),
            "n_obj": self.n_obj,
            "budget": self.budget,
            "options": dict(self.options),
            "rng": self.rng.bit_generator.state,
            "nfev": self.nfev,
            "nit": self.nit,
            "history": list(self.history),
            "fireworks": {"U": self._U.tolist(), "F": self._F.tolist(), "cv": self._cv.tolist()},
            "archive": {"X": self._aX.tolist(), "F": self._aF.tolist(), "cv": self._acv.tolist()},
            "record": {"X": self._rX.tolist(), "F": self._rF.tolist()},
            "pending": {
                "U": self._pending_U.tolist(),
                "parent": self._pending_parent.tolist(),
                "fireworks": getattr(self, "_pending_fireworks", np.empty((0, d))).tolist(),
                "guiding": self._guiding_U.tolist(),
            },
        }

    @classmethod
    def from_state(cls, state: dict) -> MOFireworks:
        """Rebuild an optimizer from :meth:`state_dict` output; it continues identically.

        The state is data: every field is checked for its type and shape (ParameterError naming
        the field otherwise), and the random generator must be one of
        :data:`washout._validate.BIT_GENERATORS`.
        """
        from washout._validate import array, bit_generator, field

        if not isinstance(state, dict):
            raise ParameterError(f"state: expected a table, got {type(state).__name__}")
        if state.get("version") != 1:
            raise ParameterError(f"unsupported MOFireworks state version {state.get('version')!r}")
        bounds = array(field(state, "bounds", list), "state.bounds", shape=(None, 2))
        try:
            opt = cls(bounds.tolist(), field(state, "n_obj", int),
                      budget=field(state, "budget", int), options=field(state, "options", dict))
        except (TypeError, ValueError, OverflowError) as exc:
            raise ParameterError(f"state: {exc}") from None
        opt.rng = np.random.Generator(bit_generator(field(state, "rng", dict), "state.rng"))
        opt.nfev, opt.nit = field(state, "nfev", int), field(state, "nit", int)
        if opt.nfev < 0 or opt.nit < 0:
            raise ParameterError("state: nfev and nit must be >= 0")
        opt.history = list(field(state, "history", list))
        if not all(isinstance(h, dict) for h in opt.history):
            raise ParameterError("state.history: expected a list of tables (one per generation)")
        d, m = opt.n_var, opt.n_obj
        fw, ar = field(state, "fireworks", dict), field(state, "archive", dict)
        opt._U = array(field(fw, "U", list, "state.fireworks"), "state.fireworks.U",
                       shape=(None, d))
        n = opt._U.shape[0]
        opt._F = array(field(fw, "F", list, "state.fireworks"), "state.fireworks.F",
                       shape=(n, m))
        opt._cv = array(field(fw, "cv", list, "state.fireworks"), "state.fireworks.cv",
                        shape=(n,))
        opt._aX = array(field(ar, "X", list, "state.archive"), "state.archive.X",
                        shape=(None, d))
        k = opt._aX.shape[0]
        opt._aF = array(field(ar, "F", list, "state.archive"), "state.archive.F", shape=(k, m))
        opt._acv = array(field(ar, "cv", list, "state.archive"), "state.archive.cv", shape=(k,))
        rec = state.get("record", {"X": [], "F": []})  # states written before the record
        if not isinstance(rec, dict):
            raise ParameterError("state.record: expected a table with X and F")
        opt._rX = array(field(rec, "X", list, "state.record"), "state.record.X", shape=(None, d))
        opt._rF = array(field(rec, "F", list, "state.record"), "state.record.F",
                        shape=(opt._rX.shape[0], m))
        pe = field(state, "pending", dict)
        opt._pending_U = array(field(pe, "U", list, "state.pending"), "state.pending.U",
                               shape=(None, d))
        opt._pending_parent = array(field(pe, "parent", list, "state.pending"),
                                    "state.pending.parent", shape=(opt._pending_U.shape[0],),
                                    dtype=int)
        opt._pending_fireworks = array(field(pe, "fireworks", list, "state.pending"),
                                       "state.pending.fireworks", shape=(None, d))
        top = max(len(opt._pending_fireworks), n)
        if np.any((opt._pending_parent < -1) | (opt._pending_parent >= top)):
            raise ParameterError("state.pending.parent: expected indices of the fireworks")
        opt._guiding_U = array(field(pe, "guiding", list, "state.pending"),
                               "state.pending.guiding", shape=(None, d))
        return opt


def _batch(fun: Callable, X: np.ndarray, vectorized: bool, what: str, width: int | None):
    if len(X) == 0:
        return np.empty((0, width or 0))
    if vectorized:
        out = np.asarray(fun(X), dtype=float)
        if out.ndim == 1:
            out = out[:, None] if width in (None, 1) or out.shape[0] == len(X) else out[None, :]
    else:
        out = np.array([np.atleast_1d(np.asarray(fun(x), dtype=float)) for x in X])
    if out.ndim != 2 or out.shape[0] != len(X) or (width is not None and out.shape[1] != width):
        want = f"({len(X)}, {width if width is not None else 'n_con'})"
        raise ParameterError(f"{what} returned shape {out.shape} for {len(X)} points, want {want}")
    return out


def _combined(fun: Callable, X: np.ndarray, vectorized: bool, n_obj: int):
    """``fun`` returning ``(F, G)``: split it, checking shapes like :func:`_batch`."""
    if vectorized:
        F, G = fun(X)
    else:
        pairs = [fun(x) for x in X]
        F = np.array([np.atleast_1d(np.asarray(f, dtype=float)) for f, _ in pairs])
        G = np.array([np.atleast_1d(np.asarray(g, dtype=float)) for _, g in pairs])
    F = _batch(lambda _: F, X, True, "fun (objectives)", n_obj)
    G = _batch(lambda _: G, X, True, "fun (constraints)", None)
    return F, G


def minimize_multi(
    fun: Callable,
    bounds,
    *,
    n_obj: int,
    method: str = "mofwa",
    budget: int,
    seed=None,
    constraints: Callable | None = None,
    vectorized: bool = False,
    workers=1,
    callback: Callable | None = None,
    options: dict | None = None,
) -> MultiResult:
    """Minimise ``n_obj`` objectives over a box; return the non-dominated feasible set.

    Parameters
    ----------
    fun : callable
        ``fun(x) -> (n_obj,)``, or with ``vectorized=True`` ``fun(X (k, d)) -> (k, n_obj)``:
        one call per generation.
    bounds : sequence of (low, high)
    n_obj : int
    method : {"mofwa"}
        S-MOFWA (:class:`MOFireworks`).
    budget : int
        Number of evaluations of ``fun``.
    seed : int, Generator or None
    constraints : callable, "combined" or None
        ``constraints(x) -> (n_con,)`` values with ``g <= 0`` feasible (batched like ``fun``), or
        ``"combined"`` when ``fun`` returns ``(f, g)`` (the convention of
        :mod:`washout.optimize`). Handled by Deb's (2000) constrained domination.
    vectorized : bool
        Whether ``fun`` and ``constraints`` take a batch.
    workers : int or map-like callable
        As :func:`washout.optimize.minimize`: ``1`` evaluates here; ``k > 1`` (``-1``: one per
        CPU) in a pool of processes (``fun`` must be picklable), or through a callable
        ``workers(func, iterable)``. The result does not depend on it (no random number is
        drawn in an evaluation).
    callback : callable, optional
        ``callback(result)`` after each generation with the current :class:`MultiResult`;
        returning ``True`` stops the search.
    options : dict, optional
        See :data:`DEFAULT_OPTIONS`.
    """
    if method != "mofwa":
        raise ParameterError(f"unknown multi-objective method {method!r}; expected 'mofwa'")
    opt = MOFireworks(bounds, n_obj, seed=seed, budget=budget, options=options)
    G_of: dict[bytes, np.ndarray] = {}
    message = "evaluation budget used"
    combined = isinstance(constraints, str)
    if combined and constraints != "combined":
        raise ParameterError(
            f"constraints must be None, a callable or 'combined', got {constraints!r}"
        )
    pool = None
    if workers != 1:  # the population in processes (or a map), then the same shape checks
        pool = PopulationEvaluator(fun, constraints=constraints, vectorized=vectorized,
                                   workers=workers)
    try:
        while not opt.done:
            X = opt.ask()
            if pool is not None:
                F, G = pool(X)
                F = _batch(lambda _, F=F: F, X, True, "fun", opt.n_obj)
                if G is not None:
                    G = _batch(lambda _, G=G: G, X, True, "constraints", None)
            elif combined:
                F, G = _combined(fun, X, vectorized, opt.n_obj)
            else:
                F = _batch(fun, X, vectorized, "fun", opt.n_obj)
                G = None
                if constraints is not None:
                    G = _batch(constraints, X, vectorized, "constraints", None)
            if G is not None:
                cv = total_violation(G)
                for x, g in zip(X, G, strict=True):
                    G_of[x.tobytes()] = g
            else:
                cv = None
            opt.tell(X, F, cv)
            if G_of:  # keep the constraint values of archive and record members only
                kept = (x.tobytes() for x in np.concatenate([opt._aX, opt._rX]))
                G_of = {k: G_of[k] for k in kept if k in G_of}
            if callback is not None and callback(_result(opt, G_of, constraints, "running")):
                message = "stopped by callback"
                break
    finally:
        if pool is not None:
            pool.close()
    return _result(opt, G_of, constraints, message)


def _result(opt: MOFireworks, G_of: dict, constraints, message: str) -> MultiResult:
    X, F, cv = opt.front
    G = None
    if constraints is not None and len(X):
        keys = [x.tobytes() for x in X]
        if all(k in G_of for k in keys):
            G = np.array([G_of[k] for k in keys])
    success = bool(len(cv) and np.all(cv <= 0.0))
    if not success:
        message = f"{message}; no feasible point found"
    return MultiResult(
        X=X, F=F, G=G, cv=cv, nfev=opt.nfev, nit=opt.nit, history=list(opt.history),
        success=success, message=message,
    )
