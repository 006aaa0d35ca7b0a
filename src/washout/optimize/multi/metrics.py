"""Quality metrics of an approximation front (minimisation).

All metrics take objective vectors already normalised so that the ideal point maps to 0 and the
nadir point to 1 (:func:`normalise`); :func:`evaluate_front` does that from a problem's ideal and
nadir.

* :func:`hypervolume`: the S-metric (Zitzler & Thiele 1998) with reference point 1.1 per objective,
  computed by ``moocore.hypervolume``; larger is better.
* :func:`igd_plus`: IGD+ (Ishibuchi, Masuda, Tanigaki & Nojima, EMO 2015, LNCS 9019, 110-125),
  ``moocore.igd_plus``; smaller is better.
* :func:`spacing`: Schott's spacing (Schott, MSc thesis, MIT 1995; as in Deb, *Multi-Objective
  Optimization using Evolutionary Algorithms*, 2001, eq. 8.27):
  ``d_i = min_{j != i} sum_k |f_k^i - f_k^j|`` (L1), ``S = sqrt(sum_i (d_i - mean d)^2 / (n - 1))``;
  0 is perfectly even.
* :func:`spread`: for two objectives Deb's Delta (Deb, Pratap, Agarwal & Meyarivan, IEEE TEC 6(2)
  2002, eq. 1): ``(d_f + d_l + sum |d_i - mean d|) / (d_f + d_l + (n - 1) mean d)`` with ``d_i``
  the Euclidean gaps between neighbours sorted by f1 and ``d_f``, ``d_l`` the distances from the
  extreme points of the reference front to the end points of the set. For three or more objectives
  the generalised spread (Zhou, Jin, Zhang, Sendhoff & Tsang, IEEE CEC 2006, 892-899):
  ``(sum_k d(e_k, S) + sum_X |d(X, S) - mean d|) / (sum_k d(e_k, S) + |S| mean d)`` with ``e_k``
  the reference-front point that is largest in objective ``k`` (jMetal's choice) and ``d(X, S)``
  the Euclidean distance to the nearest other point of ``S``. 0 is ideal.
"""

from __future__ import annotations

import moocore
import numpy as np

#: Reference point of the normalised hypervolume, per objective.
HV_REF = 1.1


def normalise(F, ideal, nadir) -> np.ndarray:
    """``(F - ideal) / (nadir - ideal)``."""
    ideal = np.asarray(ideal, dtype=float)
    span = np.asarray(nadir, dtype=float) - ideal
    return (np.asarray(F, dtype=float) - ideal) / np.where(span > 0, span, 1.0)


def hypervolume(Fn, ref: float | np.ndarray = HV_REF) -> float:
    """Hypervolume dominated by ``Fn`` (normalised) up to ``ref`` (scalar: the same per objective).

    Points not strictly better than ``ref`` in every objective contribute nothing.
    """
    Fn = np.atleast_2d(np.asarray(Fn, dtype=float))
    if Fn.size == 0:
        return 0.0
    r = np.broadcast_to(np.asarray(ref, dtype=float), (Fn.shape[1],))
    inside = np.all(Fn < r, axis=1)
    if not inside.any():
        return 0.0
    return float(moocore.hypervolume(Fn[inside], ref=r))


def igd_plus(Fn, reference) -> float:
    """IGD+ of ``Fn`` against the (normalised) reference front."""
    Fn = np.atleast_2d(np.asarray(Fn, dtype=float))
    if Fn.size == 0:
        return float("inf")
    return float(moocore.igd_plus(Fn, ref=np.asarray(reference, dtype=float)))


def spacing(Fn) -> float:
    """Schott's spacing (L1 nearest-neighbour distances); ``nan`` for fewer than two points."""
    Fn = np.atleast_2d(np.asarray(Fn, dtype=float))
    n = len(Fn)
    if n < 2:
        return float("nan")
    D = np.abs(Fn[:, None, :] - Fn[None, :, :]).sum(axis=2)
    np.fill_diagonal(D, np.inf)
    d = D.min(axis=1)
    return float(np.sqrt(np.sum((d - d.mean()) ** 2) / (n - 1)))


def _extremes(reference: np.ndarray) -> np.ndarray:
    return reference[np.argmax(reference, axis=0)]


def spread(Fn, reference) -> float:
    """Deb's Delta (two objectives) or the generalised spread (three or more); see module doc."""
    Fn = np.atleast_2d(np.asarray(Fn, dtype=float))
    R = np.atleast_2d(np.asarray(reference, dtype=float))
    n, m = Fn.shape
    if n < 2:
        return float("nan")
    if m == 2:
        S = Fn[np.argsort(Fn[:, 0], kind="stable")]
        gaps = np.linalg.norm(np.diff(S, axis=0), axis=1)
        # extremes of the reference front: best f1 (largest f2) and best f2 (largest f1)
        e_first = R[np.argmin(R[:, 0])]
        e_last = R[np.argmin(R[:, 1])]
        d_f = float(np.linalg.norm(S[0] - e_first))
        d_l = float(np.linalg.norm(S[-1] - e_last))
        mean = gaps.mean()
        den = d_f + d_l + (n - 1) * mean
        return float((d_f + d_l + np.abs(gaps - mean).sum()) / den) if den > 0 else 0.0
    E = _extremes(R)
    d_e = np.array([np.min(np.linalg.norm(Fn - e, axis=1)) for e in E])
    D = np.linalg.norm(Fn[:, None, :] - Fn[None, :, :], axis=2)
    np.fill_diagonal(D, np.inf)
    d = D.min(axis=1)
    mean = d.mean()
    den = d_e.sum() + n * mean
    return float((d_e.sum() + np.abs(d - mean).sum()) / den) if den > 0 else 0.0


def evaluate_front(F, problem, reference: np.ndarray | None = None) -> dict[str, float]:
    """``{"hv", "igd_plus", "spacing", "spread"}`` of ``F`` on ``problem``'s normalised objectives.

    ``F`` is first reduced to its non-dominated points, each duplicate counted once (a repeated
    point says nothing about a front's spread and would add a zero gap to the spacing).
    ``reference`` defaults to ``problem.reference_front()``.
    """
    F = np.atleast_2d(np.asarray(F, dtype=float))
    R = problem.reference_front() if reference is None else np.asarray(reference, dtype=float)
    if F.size:
        F = F[moocore.is_nondominated(F, keep_weakly=False)]
    Fn = normalise(F, problem.ideal, problem.nadir)
    Rn = normalise(R, problem.ideal, problem.nadir)
    return {
        "hv": hypervolume(Fn),
        "igd_plus": igd_plus(Fn, Rn),
        "spacing": spacing(Fn),
        "spread": spread(Fn, Rn),
    }
