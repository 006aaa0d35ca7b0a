"""Platform limits: stroke margins, utilisation of the actuators, and a safety limiter.

Definitions used throughout (per actuator ``i``, over time ``t``):

- **stroke margin** ``m_i = min(L_i - leg_min, leg_max - L_i)`` (m): positive inside the stroke,
  negative = violation by that much. Cheap (one IK) and smooth almost everywhere, which is what an
  optimizer's constraints want.
- **stroke fraction** ``max_t |L_i - L_mid| / (stroke / 2)`` with ``L_mid = (leg_min + leg_max)/2``:
  0 at mid-stroke, 1 at either end, > 1 beyond it. (The presets put neutral at mid-stroke.)
- **velocity / acceleration fractions** ``max_t |dL_i/dt| / leg_velocity_max`` and likewise with
  ``leg_acceleration_max``; derivatives by backward differences,
  :func:`~washout.platform.kinematics.time_derivatives` (the one definition, also used by the
  fitness constraints).
- **per-DOF fractions** ``max_t |q_k| / excursion_k`` and the same for the DOF rates
  (time derivatives of the pose coordinates, i.e. Euler-angle rates, not body rates) against
  ``velocity_k`` and ``acceleration_k``.

The limiter pulls an out-of-reach pose back toward neutral along the straight line ``s q``
(``s`` in [0, 1]); see :func:`limit_pose` for the continuity it guarantees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from washout.conventions import POSE_NAMES
from washout.errors import PlatformError, TrajectoryError, UnreachablePoseError
from washout.platform.geometry import NEUTRAL_CLEARANCE, StewartPlatform
from washout.platform.kinematics import (
    CHUNK,
    _blocked,
    _check_dt,
    _lengths_flat,
    _pose_trajectory,
    as_pose,
    leg_lengths,
    time_derivatives,
)

__all__ = [
    "stroke_margin",
    "Utilisation",
    "utilisation",
    "UtilisationAccumulator",
    "LimitResult",
    "limit_pose",
    "PoseLimiter",
    "check_pose",
    "DEFAULT_MARGIN",
]

#: Default safety margin (m) the limiter keeps from each stroke end (every platform's neutral
#: leg length is at least this far inside its stroke: geometry.NEUTRAL_CLEARANCE).
DEFAULT_MARGIN = NEUTRAL_CLEARANCE


def stroke_margin(platform: StewartPlatform, pose) -> np.ndarray:
    """Margin (m) to the nearest stroke end per leg, ``(..., 6)``: > 0 inside, < 0 violation.

    One IK and two subtractions: fine for ``(P, N, 6)`` candidate batches. NaN propagates.
    """
    lo, hi = platform.leg_min, platform.leg_max

    def fn(f):
        L = _lengths_flat(platform, f)
        return np.minimum(L - lo, hi - L)

    return _blocked(fn, as_pose(pose))


# -- utilisation ----------------------------------------------------------------------------

@dataclass
class Utilisation:
    """How much of the platform a pose history uses; arrays have the batch shape ``(...)``.

    Attributes
    ----------
    stroke, leg_velocity, leg_acceleration : ndarray (..., 6)
        Per actuator, fraction of half-stroke, of ``leg_velocity_max`` and of
        ``leg_acceleration_max`` used (max over time; > 1 = limit exceeded).
    excursion, dof_velocity, dof_acceleration : ndarray (..., 6)
        Per DOF (x, y, z, roll, pitch, yaw), fraction of ``excursion``, ``velocity`` and
        ``acceleration`` used (max over time).
    min_stroke_margin : ndarray (...)
        Smallest stroke margin over time and legs (m; negative = violation).
    n_samples : int
        Samples along the time axis.
    n_violations : ndarray (...) of int
        Samples where any *hard* limit is exceeded: a leg outside its stroke, over its velocity
        or acceleration limit, or a DOF beyond its excursion. (The per-DOF velocity and
        acceleration capacities are one-DOF-at-a-time datasheet figures and are reported as
        fractions and in ``n_dof_rate_violations`` only.)
    n_dof_rate_violations : ndarray (...) of int
        Samples where a DOF rate exceeds ``velocity`` or ``acceleration``.
    worst_stroke, worst_velocity, worst_acceleration : ndarray (...)
        Worst amount beyond the limit over legs and time: m past a stroke end, m/s and m/s^2
        over the leg limits; 0 when within.
    worst_excursion : ndarray (..., 6)
        Per DOF, the worst amount beyond the excursion limit (m or rad); 0 when within.
    """

    platform: str
    stroke: np.ndarray
    leg_velocity: np.ndarray
    leg_acceleration: np.ndarray
    excursion: np.ndarray
    dof_velocity: np.ndarray
    dof_acceleration: np.ndarray
    min_stroke_margin: np.ndarray
    n_samples: int
    n_violations: np.ndarray
    n_dof_rate_violations: np.ndarray
    worst_stroke: np.ndarray
    worst_velocity: np.ndarray
    worst_acceleration: np.ndarray
    worst_excursion: np.ndarray

    @property
    def peak(self) -> np.ndarray:
        """Largest actuator fraction (stroke, velocity or acceleration) per batch member."""
        return np.maximum.reduce([self.stroke.max(-1), self.leg_velocity.max(-1),
                                  self.leg_acceleration.max(-1)])

    @property
    def ok(self) -> np.ndarray:
        """True where no hard limit is exceeded (``n_violations == 0``)."""
        return self.n_violations == 0

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (arrays -> nested lists; leg and DOF keys named)."""
        def conv(v):
            if isinstance(v, np.ndarray):
                return v.tolist()
            if isinstance(v, np.generic):
                return v.item()
            return v
        d = {k: conv(getattr(self, k)) for k in self.__dataclass_fields__}
        d["peak"] = conv(self.peak)
        d["dof_names"] = list(POSE_NAMES)
        d["legs"] = list(range(6))
        return d


def utilisation(platform: StewartPlatform, pose, dt: float) -> Utilisation:
    """Actuator and per-DOF utilisation of a pose history ``(..., N, 6)`` sampled every ``dt``.

    See the module docstring for the definitions; velocities and accelerations are
    :func:`~washout.platform.kinematics.time_derivatives` (backward differences). Axis -2 is
    time (N >= 3). :class:`UtilisationAccumulator` computes the same over consecutive chunks.

    Examples
    --------
    A heave sine of amplitude A (neutral at mid-stroke) uses
    ``(L(-A) - L0) / (stroke / 2)`` of the stroke, ``L(z) = sqrt(d^2 + (h - z)^2)``: L is convex
    in z, so the upward half-wave (z < 0) lengthens the legs more than the downward one
    shortens them.
    """
    q, d = _pose_trajectory(pose, dt)
    lead, N = q.shape[:-2], q.shape[-2]
    flat = q.reshape((-1, N, 6))
    step = max(1, CHUNK // N)
    parts = []
    for i in range(0, flat.shape[0], step):
        acc = UtilisationAccumulator(platform, d, batch=flat[i:i + step].shape[0])
        acc.update(flat[i:i + step])
        parts.append(acc.fields())
    fields = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    fields = {k: v.reshape(lead + v.shape[1:]) for k, v in fields.items()}
    return Utilisation(platform=platform.name, n_samples=int(N), **fields)


def _last_two(prev, x):
    """The last two samples (axis -2) of the history ``prev`` followed by ``x``."""
    if prev is None or x.shape[-2] >= 2:
        return x[..., -2:, :]
    return np.concatenate([prev, x], axis=-2)[..., -2:, :]


class UtilisationAccumulator:
    """:func:`utilisation` over consecutive chunks of a pose history, in bounded memory.

    ``update(pose (B, n, 6) or (n, 6), legs=None)`` adds a chunk (the leg lengths are computed
    when not given); the last two samples are carried so the derivatives equal those of one
    run. ``result()`` gives the :class:`Utilisation`; ``counts=False`` skips the per-sample
    violation counts (the fitness needs only the maxima: :meth:`constraint_values`).
    """

    def __init__(self, platform: StewartPlatform, dt: float, *, batch: int | None = None,
                 counts: bool = True, compiled: bool | None = None):
        self.platform = platform
        self.dt = _check_dt(dt)
        self.counts = counts
        self._kernel = None
        if batch is None and compiled is not False:
            from washout import _sosbank, _utilkernel

            if _sosbank.available():  # one compiled pass per chunk, the same arithmetic
                self._kernel = _utilkernel
                P = platform
                self._k_args = (
                    np.array([P.leg_min, P.leg_max, P.leg_mid, P.leg_velocity_max,
                              P.leg_acceleration_max]),
                    np.array(P.excursion, dtype=float), np.array(P.velocity, dtype=float),
                    np.array(P.acceleration, dtype=float))
                self._k_hist = (np.zeros((2, 6)), np.zeros((2, 6)))
                self._k_nh = 0
                self._k_mx = np.zeros((6, 6))
                self._k_margin = np.array([np.inf])
                self._k_bad = np.zeros(2, dtype=np.int64)
        self._lead = () if batch is None else (int(batch),)
        z = np.zeros(self._lead + (6,))
        self._max = {k: z.copy() for k in ("dev", "Lv", "La", "q", "qv", "qa")}
        self._min_margin = np.full(self._lead, np.inf)
        self._bad = np.zeros(self._lead, dtype=np.int64)
        self._bad_rate = np.zeros(self._lead, dtype=np.int64)
        self._prev_q = self._prev_L = None
        self.n_samples = 0

    def update(self, pose, legs=None) -> None:
        P = self.platform
        q = np.asarray(pose, dtype=float)
        L = leg_lengths(P, q) if legs is None else legs
        if self._kernel is not None:
            hq, hL = self._k_hist
            self._k_nh = self._kernel.update(q, L, hq, hL, self._k_nh, self.dt, *self._k_args,
                                             self._k_mx, self._k_margin, self._k_bad,
                                             self.counts)
            self.n_samples += q.shape[-2]
            return
        if not self.counts:
            self._update_maxima(q, L)
            return
        Lv, La = time_derivatives(L, self.dt, self._prev_L)
        qv, qa = time_derivatives(q, self.dt, self._prev_q)
        self._prev_q, self._prev_L = _last_two(self._prev_q, q), _last_two(self._prev_L, L)
        self.n_samples += q.shape[-2]
        aLv, aLa, aq, aqv, aqa = np.abs(Lv), np.abs(La), np.abs(q), np.abs(qv), np.abs(qa)
        mx = self._max
        for key, arr in (("dev", np.abs(L - P.leg_mid)), ("Lv", aLv), ("La", aLa), ("q", aq),
                         ("qv", aqv), ("qa", aqa)):
            np.maximum(mx[key], arr.max(-2), out=mx[key])
        margin = np.minimum(L - P.leg_min, P.leg_max - L)
        self._min_margin = np.minimum(self._min_margin, margin.min(axis=(-2, -1)))
        if self.counts:
            bad = ((margin < 0).any(-1) | (aLv > P.leg_velocity_max).any(-1)
                   | (aLa > P.leg_acceleration_max).any(-1)
                   | (aq > np.asarray(P.excursion)).any(-1))
            bad_rate = ((aqv > np.asarray(P.velocity)).any(-1)
                        | (aqa > np.asarray(P.acceleration)).any(-1))
            self._bad += bad.sum(-1)
            self._bad_rate += bad_rate.sum(-1)

    def _update_maxima(self, q: np.ndarray, L: np.ndarray) -> None:
        """The maxima only (``counts=False``, the fitness's hot path), with fewer passes: the
        largest magnitudes of the raw differences, which are exactly those of
        :func:`time_derivatives` (it divides them by dt and pads with zeros)."""
        P, mx, dt = self.platform, self._max, self.dt
        for key, x, prev in (("L", L, self._prev_L), ("q", q, self._prev_q)):
            xx = x if prev is None else np.concatenate([prev, x], axis=-2)
            d1 = np.diff(xx, axis=-2)
            d2 = np.diff(d1, axis=-2)
            v, a = ("Lv", "La") if key == "L" else ("qv", "qa")
            if d1.shape[-2]:
                np.maximum(mx[v], np.abs(d1, out=d1).max(-2) / dt, out=mx[v])
            if d2.shape[-2]:
                np.maximum(mx[a], np.abs(d2, out=d2).max(-2) / (dt * dt), out=mx[a])
        self._prev_q, self._prev_L = _last_two(self._prev_q, q), _last_two(self._prev_L, L)
        self.n_samples += q.shape[-2]
        hi, lo = L.max(-2), L.min(-2)
        np.maximum(mx["dev"], np.maximum(hi - P.leg_mid, P.leg_mid - lo), out=mx["dev"])
        np.maximum(mx["q"], np.abs(q).max(-2), out=mx["q"])
        self._min_margin = np.minimum(self._min_margin,
                                      np.minimum(lo - P.leg_min, P.leg_max - hi).min(-1))

    def fields(self) -> dict[str, np.ndarray]:
        if self._kernel is not None:  # the kernel's arrays, as the numpy path keeps them
            k = self._kernel
            self._max = {key: self._k_mx[row].copy() for key, row in
                         (("dev", k.DEV), ("Lv", k.LV), ("La", k.LA), ("q", k.Q), ("qv", k.QV),
                          ("qa", k.QA))}
            self._min_margin = np.asarray(self._k_margin[0])
            self._bad = np.asarray(self._k_bad[0])
            self._bad_rate = np.asarray(self._k_bad[1])
        P, mx = self.platform, self._max
        half = 0.5 * (P.leg_max - P.leg_min)
        exc = np.asarray(P.excursion)
        mm = self._min_margin
        return dict(
            stroke=mx["dev"] / half,
            leg_velocity=mx["Lv"] / P.leg_velocity_max,
            leg_acceleration=mx["La"] / P.leg_acceleration_max,
            excursion=mx["q"] / exc,
            dof_velocity=mx["qv"] / np.asarray(P.velocity),
            dof_acceleration=mx["qa"] / np.asarray(P.acceleration),
            min_stroke_margin=mm.copy(),
            n_violations=self._bad.copy(),
            n_dof_rate_violations=self._bad_rate.copy(),
            worst_stroke=np.maximum(0.0, -mm),
            worst_velocity=np.maximum(0.0, mx["Lv"].max(-1) - P.leg_velocity_max),
            worst_acceleration=np.maximum(0.0, mx["La"].max(-1) - P.leg_acceleration_max),
            worst_excursion=np.maximum(0.0, mx["q"] - exc),
        )

    def result(self) -> Utilisation:
        return Utilisation(platform=self.platform.name, n_samples=self.n_samples,
                           **self.fields())

    def constraint_values(self) -> tuple[np.ndarray, np.ndarray]:
        """The fitness constraints S.t.4 and S.t.5 (violation amounts, <= 0 satisfied) from
        these maxima: ``st4 = max(max_k excursion_k - 1, -min_stroke_margin / half-stroke)``,
        ``st5 = max over DOF and legs of the velocity and acceleration fractions - 1``."""
        f = self.fields()
        return constraint_values(self.platform, f["excursion"], f["min_stroke_margin"],
                                 [f[k] for k in ("dof_velocity", "dof_acceleration",
                                                 "leg_velocity", "leg_acceleration")])


def constraint_values(platform: StewartPlatform, excursion, min_stroke_margin, rates):
    """S.t.4 and S.t.5 of :meth:`UtilisationAccumulator.constraint_values` from the fractions
    of capacity ``excursion`` (..., 6), ``min_stroke_margin`` (...) and ``rates`` (the DOF
    velocity and acceleration and leg velocity and acceleration fractions, each (..., 6))."""
    half = 0.5 * (platform.leg_max - platform.leg_min)
    st4 = np.maximum(excursion.max(-1) - 1.0, -min_stroke_margin / half)
    st5 = np.maximum.reduce([r.max(-1) for r in rates])
    return st4, st5 - 1.0


def kernel_constraint_values(platform: StewartPlatform, mx, margin):
    """:func:`constraint_values` from the compiled accumulator's maxima ``mx`` (6, 6) and
    margin (1,) (:mod:`washout._utilkernel`), without building an accumulator: the fractions
    :meth:`UtilisationAccumulator.fields` forms, the same operations."""
    from washout import _utilkernel as k

    P = platform
    rates = [mx[k.QV] / np.asarray(P.velocity), mx[k.QA] / np.asarray(P.acceleration),
             mx[k.LV] / P.leg_velocity_max, mx[k.LA] / P.leg_acceleration_max]
    return constraint_values(P, mx[k.Q] / np.asarray(P.excursion), np.asarray(margin[0]),
                             rates)


# -- limiter --------------------------------------------------------------------------------

@dataclass
class LimitResult:
    """Output of :func:`limit_pose`.

    Attributes
    ----------
    pose : ndarray (..., 6)
        The limited poses.
    acted : ndarray (...) of bool
        True where the pose was pulled back (``scale < 1``).
    scale : ndarray (...)
        The factor ``s`` applied: limited pose = ``s * pose``.
    """

    pose: np.ndarray
    acted: np.ndarray
    scale: np.ndarray


def _gap(P: StewartPlatform, q: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Smallest margin (m) to the limited stroke [lo, hi] over the legs; >= 0 means inside."""
    L = _lengths_flat(P, q)
    return np.minimum(L - lo, hi - L).min(axis=-1)


def _check_limiter_args(P: StewartPlatform, margin: float, grid: int, tol: float):
    m = float(margin)
    if not (math.isfinite(m) and m >= 0 and 2 * m < P.leg_max - P.leg_min):
        raise PlatformError(f"margin: expected 0 <= margin < stroke/2 (m), got {margin!r}")
    L0 = P.neutral_leg_length()
    if not (P.leg_min + m <= L0 <= P.leg_max - m):
        raise PlatformError(
            f"margin: {m} m leaves the neutral leg length {L0:.6g} m outside the limited stroke")
    if int(grid) < 1:
        raise PlatformError(f"grid: expected an integer >= 1, got {grid!r}")
    if not (0 < float(tol) < 1):
        raise PlatformError(f"tol: expected 0 < tol < 1, got {tol!r}")
    return m, int(grid), float(tol)


#: Iteration cap of the bracketed root search (it needs about 5-10).
_MAX_ITER = 100
#: A feasible point this close (m) to the limited stroke end is accepted as the boundary.
_FTOL = 1e-12


def _scale(P: StewartPlatform, q: np.ndarray, margin: float, grid: int, tol: float):
    """Scale factors s (M,) for flat poses q (M, 6); see limit_pose.

    Root search on g(s) = gap(s q): bracket from the grid, then regula falsi with the Illinois
    modification (Dowell & Jarratt 1971), which keeps a bracket and converges superlinearly.
    The streaming twin PoseLimiter.scale runs the same steps over floats.
    """
    lo, hi = P.leg_min + margin, P.leg_max - margin
    exc = np.asarray(P.excursion)
    aq = np.abs(q)
    s_exc = np.min(np.where(aq > exc, exc / np.where(aq > 0, aq, 1.0), 1.0), axis=-1)
    s = s_exc.copy()
    g_exc = _gap(P, s_exc[:, None] * q, lo, hi)
    idx = np.flatnonzero(~(g_exc >= 0))
    if idx.size == 0:
        return s
    qs, se = q[idx], s_exc[idx]
    # first infeasible point on a grid of `grid` points along (0, s_exc]
    g = np.empty((idx.size, grid + 1))
    g[:, 0] = _gap(P, np.zeros((1, 6)), lo, hi)[0]
    fr = np.arange(1, grid) / grid
    g[:, 1:grid] = _gap(P, ((se[:, None] * fr)[..., None] * qs[:, None, :]).reshape(-1, 6),
                        lo, hi).reshape(idx.size, grid - 1)
    g[:, grid] = g_exc[idx]
    j = np.argmax(~(g >= 0), axis=1)  # first infeasible, in 1..grid
    rows = np.arange(idx.size)
    a, b = se * ((j - 1) / grid), se * (j / grid)
    ga, gb = g[rows, j - 1], g[rows, j]
    side = np.zeros(idx.size)
    out = np.empty(idx.size)
    act = np.arange(idx.size)
    for _ in range(_MAX_ITER):
        c = b - gb * (b - a) / (gb - ga)
        c = np.where((c > a) & (c < b), c, 0.5 * (a + b))
        gc = _gap(P, c[:, None] * qs[act], lo, hi)
        pos = gc >= 0
        a, ga = np.where(pos, c, a), np.where(pos, gc, ga)
        b, gb = np.where(pos, b, c), np.where(pos, gb, gc)
        gb = np.where(pos & (side > 0), 0.5 * gb, gb)
        ga = np.where(~pos & (side < 0), 0.5 * ga, ga)
        side = np.where(pos, 1.0, -1.0)
        done = (b - a <= tol) | (pos & (gc <= _FTOL))
        if done.any():
            out[act[done]] = a[done]
            keep = ~done
            act, a, b, ga, gb, side = act[keep], a[keep], b[keep], ga[keep], gb[keep], side[keep]
            if act.size == 0:
                break
    out[act] = a  # not reached in practice; a is feasible anyway
    s[idx] = out
    return s


def limit_pose(platform: StewartPlatform, pose, *, margin: float = DEFAULT_MARGIN,
               grid: int = 8, tol: float = 1e-10) -> LimitResult:
    """Pull every pose back inside the strokes and excursions, toward neutral along a line.

    Parameters
    ----------
    platform : StewartPlatform
    pose : array_like (..., 6)
        Commanded poses (finite). Any batch shape; samples are independent.
    margin : float
        Safety margin (m): the limiter keeps every leg within
        ``[leg_min + margin, leg_max - margin]``. Poses inside that pass untouched.
    grid : int
        Points along the line checked to bracket the first exit before the root search.
    tol : float
        Tolerance on the scale ``s`` of the root search (it also stops when a feasible point
        is within 1e-12 m of the limited stroke end).

    Returns
    -------
    LimitResult
        ``pose = s * q``. A pose inside the limited set (every leg within the margin-shrunk
        stroke, every ``|q_k| <= excursion_k``) is returned as is, ``s = 1``. Otherwise
        ``s_exc = min_k excursion_k / |q_k|`` (closed form) caps the excursions, and if
        ``s_exc q`` is still outside the stroke, ``s`` is the first exit of the segment
        ``t q, 0 <= t <= s_exc``: the segment is sampled on ``grid`` points, then the first
        crossing is located by regula falsi with the Illinois modification on the smallest
        leg margin ``g(t) = min_i min(L_i - leg_min - margin, leg_max - margin - L_i)``,
        keeping the feasible end of the bracket (as safe as bisection, with about 3x fewer IK
        evaluations: typically 3-8 after the grid). The result is always inside
        and finite (the neutral pose is inside by validation of the margin).

    Notes
    -----
    Continuity. ``s(q) = 1`` on the limited set, so the limiter is the identity there and
    switches on continuously at its boundary. Outside, ``s`` is the first exit of the ray from
    neutral (up to ``tol``), a continuous function of ``q`` wherever the ray crosses the
    boundary transversally and the set is star-shaped about neutral along the searched segment.
    The search never leaves the excursion box, and inside that box the limited set of both
    presets is star-shaped about neutral (checked on random rays in the tests), so there ``s``
    and the limited pose are continuous functions of the command: a continuous command gives a
    continuous output. What is *not* guaranteed: the output can move faster than the command
    where a ray meets the boundary at a grazing angle (the limiter limits positions, not
    rates), and a user platform whose workspace is not star-shaped within its excursion box
    can jump where a ray becomes tangent to the boundary. ``excursion`` is enforced exactly,
    the stroke with ``margin``.
    """
    P = platform
    q = as_pose(pose)
    if not np.all(np.isfinite(q)):
        raise TrajectoryError("pose: expected finite numbers, got NaN or inf")
    m, g, t = _check_limiter_args(P, margin, grid, tol)
    flat = q.reshape(-1, 6)
    s = _blocked(lambda f: _scale(P, f, m, g, t), flat, None)
    out = s[:, None] * flat
    exc = np.asarray(P.excursion)
    out = np.clip(out, -exc, exc)  # only rounding at the excursion limit
    shape = q.shape[:-1]
    return LimitResult(out.reshape(q.shape), (s < 1.0).reshape(shape), s.reshape(shape))


class PoseLimiter:
    """Streaming twin of :func:`limit_pose`: one pose per call, same result as the batch.

    The same algorithm (excursion scale, grid, bracketed root search) over Python floats with
    :mod:`math`, so a step costs microseconds rather than the overhead of numpy on a (1, 6)
    array; it agrees with :func:`limit_pose` to rounding (tested to 1e-9).

    Examples
    --------
    >>> from washout.platform import platform_preset, PoseLimiter
    >>> lim = PoseLimiter(platform_preset("research"))
    >>> pose, acted = lim.step([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    >>> bool(acted), bool(pose[2] <= 0.18)
    (True, True)
    """

    def __init__(self, platform: StewartPlatform, *, margin: float = DEFAULT_MARGIN,
                 grid: int = 8, tol: float = 1e-10):
        self.platform = platform
        self.margin, self.grid, self.tol = _check_limiter_args(platform, margin, grid, tol)
        self._exc = tuple(platform.excursion)
        self._lo = platform.leg_min + self.margin
        self._hi = platform.leg_max - self.margin
        a, b = platform._base_joints, platform._platform_joints
        self._joints = tuple((float(b[i, 0]), float(b[i, 1]), float(a[i, 0]), float(a[i, 1]))
                             for i in range(6))
        self._h = platform.neutral_height
        self._g0 = self._gap((0.0,) * 6, 0.0)
        self.n_steps = 0
        self.n_acted = 0

    def _lengths(self, q, s: float = 1.0) -> list[float]:
        """Leg lengths of the pose ``s * q`` over Python floats (the hot path of the limiter)."""
        x, y, z = s * q[0], s * q[1], s * q[2] - self._h
        r, p, w = s * q[3], s * q[4], s * q[5]
        cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
        cy, sy = math.cos(w), math.sin(w)
        r00, r10, r20 = cy * cp, sy * cp, -sp
        r01, r11, r21 = cy * sp * sr - sy * cr, sy * sp * sr + cy * cr, cp * sr
        out = []
        for bx, by, ax, ay in self._joints:
            lx = x + r00 * bx + r01 * by - ax
            ly = y + r10 * bx + r11 * by - ay
            lz = z + r20 * bx + r21 * by
            out.append(math.sqrt(lx * lx + ly * ly + lz * lz))
        return out

    def _gap(self, q, s: float) -> float:
        L = self._lengths(q, s)
        return min(min(L) - self._lo, self._hi - max(L))

    def leg_lengths(self, pose6) -> np.ndarray:
        """Leg lengths (6,) of one pose, over Python floats (the streaming twin of
        :func:`~washout.platform.kinematics.leg_lengths`, equal to it to rounding)."""
        q = [float(v) for v in pose6]
        if len(q) != 6:
            raise TrajectoryError(f"pose: expected 6 numbers, got {len(q)}")
        return np.array(self._lengths(q))

    def scale(self, q) -> float:
        """The scale factor ``s`` of :func:`limit_pose` for one pose (a sequence of 6 floats)."""
        s_exc = 1.0
        for qk, ek in zip(q, self._exc, strict=True):
            aq = abs(qk)
            if aq > ek:
                s_exc = min(s_exc, ek / aq)
        g_exc = self._gap(q, s_exc)
        if g_exc >= 0:
            return s_exc
        n = self.grid
        a, ga = 0.0, self._g0
        b, gb = s_exc, g_exc
        for jj in range(1, n):
            t = s_exc * (jj / n)
            gt = self._gap(q, t)
            if not gt >= 0:
                b, gb = t, gt
                break
            a, ga = t, gt
        side = 0.0
        for _ in range(_MAX_ITER):
            c = b - gb * (b - a) / (gb - ga)
            if not a < c < b:
                c = 0.5 * (a + b)
            gc = self._gap(q, c)
            pos = gc >= 0
            if pos:
                a, ga = c, gc
                if side > 0:
                    gb *= 0.5
                side = 1.0
            else:
                b, gb = c, gc
                if side < 0:
                    ga *= 0.5
                side = -1.0
            if b - a <= self.tol or (pos and gc <= _FTOL):
                break
        return a

    def step(self, pose6) -> tuple[np.ndarray, bool]:
        """Limit one pose ``(6,)``; returns ``(limited pose (6,), acted)``."""
        q = np.asarray(pose6, dtype=float)
        if q.shape != (6,):
            raise TrajectoryError(f"pose: expected shape (6,), got shape {q.shape}")
        ql = q.tolist()
        if not all(math.isfinite(v) for v in ql):
            raise TrajectoryError("pose: expected finite numbers, got NaN or inf")
        s = self.scale(ql)
        self.n_steps += 1
        if s >= 1.0:
            return q.copy(), False
        self.n_acted += 1
        out = [min(max(s * v, -e), e) for v, e in zip(ql, self._exc, strict=True)]
        return np.array(out), True

    def reset(self) -> None:
        """Zero the counters (the limiter itself has no state)."""
        self.n_steps = 0
        self.n_acted = 0


def check_pose(platform: StewartPlatform, pose6) -> np.ndarray:
    """Strict single-pose check: return the leg lengths (6,) or raise UnreachablePoseError.

    The message names the first offending DOF (beyond its excursion) or the worst leg and by
    how much it is past its stroke end.
    """
    P = platform
    q = np.asarray(pose6, dtype=float)
    if q.shape != (6,):
        raise TrajectoryError(f"pose: expected shape (6,), got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise UnreachablePoseError(f"pose {q.tolist()}: expected finite numbers")
    exc = np.asarray(P.excursion)
    over = np.abs(q) - exc
    if np.any(over > 0):
        k = int(np.argmax(over))
        unit = "m" if k < 3 else "rad"
        raise UnreachablePoseError(
            f"pose unreachable: {POSE_NAMES[k]} = {q[k]:.6g} {unit} is {over[k]:.3g} {unit} "
            f"beyond the excursion limit +-{exc[k]:.6g} {unit} of platform {P.name!r}")
    L = leg_lengths(P, q)
    short = P.leg_min - L
    long = L - P.leg_max
    worst = np.maximum(short, long)
    i = int(np.argmax(worst))
    if worst[i] > 0:
        if long[i] > 0:
            what = f"{long[i]:.3g} m beyond leg_max ({L[i]:.6g} > {P.leg_max:.6g} m)"
        else:
            what = f"{short[i]:.3g} m short of leg_min ({L[i]:.6g} < {P.leg_min:.6g} m)"
        raise UnreachablePoseError(
            f"pose unreachable on platform {P.name!r}: leg {i} is {what}")
    return L
