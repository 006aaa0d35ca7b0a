"""The cueing algorithm: classical washout (Reid & Nahon) and the paper's improved washout.

Structure (Reid & Nahon, UTIAS report 296, 1985; Kong et al., Fig. 1 and Section 3), per sample::

    vehicle f (body), w (body)
      f_dyn = f - (0, 0, -G)                          the part a platform must reproduce
      f_s   = limit(fuzzy(gain * f_dyn))              per-axis scale, fuzzy gain, clip
      tilt:  LP2(f_s x, y) -> pitch = asin(.../G), roll = -asin(.../G) -> rate (and
             acceleration) limit
      rot:   Euler rates of w -> gain, clip -> HP -> angle (HP/s)
      beta_s = rot angles + tilt angles                 platform attitude
      a_I   = R(beta_s) (f_s + (0, 0, -G)) + (0, 0, G)  to the inertial frame, gravity added back
      trans: a_p = HP(a_I); position = HP(a_I)/s^2      per inertial axis

Two design choices worth knowing:

- Double integration is done in the continuous domain before discretisation: the position filter
  is ``HP(s) / s^2`` with the integrator poles cancelled against the high-pass zeros at s = 0
  (``ZPK.cancel_origin``), then discretised through zeros/poles/gain. No pole sits at z = 1, so
  the washed-out position cannot drift; the third-order high-pass returns it exactly to neutral
  after a sustained acceleration, the second-order one to the offset ``a / omega_n^2``.
- Euler-angle rates are taken from the vehicle's attitude (integrated from its body rates, once
  per trajectory), not the simulator's as in Reid & Nahon. This removes a nonlinear feedback loop,
  so every channel is a linear filter that runs in batch (and across optimizer candidates); the
  two differ only with large vehicle roll or pitch, where T(beta) departs from identity.

Every filter starts from the steady state of its first input sample, as if the input had been
held forever (for a trajectory that starts at rest: the neutral pose).

The same algorithm runs in batch (:func:`run`, and :class:`WashoutBatch` chunk by chunk with
its state carried) and streaming (:class:`WashoutStream`), with identical results to round-off.
This module computes platform motion only; what the occupant feels from it is a stage of
:mod:`washout.pipeline`, which owns the order of everything downstream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from washout import _sosbank, fuzzy
from washout.conventions import F_REST, G
from washout.errors import ParameterError
from washout.filters import DiscreteFilter, highpass, integrator, lowpass2
from washout.kernels import _PURE as _kernels_pure
from washout.params import WashoutParams
from washout.scaling import soft_limit, soft_limit_scalar
from washout.trajectory import Trajectory

# -- filter bank ------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class FilterBank:
    """The discrete filters of one parameter set at one sample interval."""

    trans_acc: tuple[DiscreteFilter, ...]   # x, y, z: a_I -> platform acceleration
    trans_pos: tuple[DiscreteFilter, ...]   # x, y, z: a_I -> platform position
    tilt_lp: tuple[DiscreteFilter, ...]     # x (-> pitch), y (-> roll)
    rot_rate: tuple[DiscreteFilter, ...]    # roll, pitch, yaw: Euler rate -> washed-out rate
    rot_ang: tuple[DiscreteFilter, ...]     # roll, pitch, yaw: Euler rate -> angle

    @classmethod
    def design(cls, params: WashoutParams, dt: float) -> FilterBank:
        """The filters of :func:`design_sections` (closed-form bilinear sections)."""
        _check_design(params)
        s = design_sections(params, dt)
        return cls(*(tuple(DiscreteFilter(x, dt) for x in s[k])
                     for k in ("trans_acc", "trans_pos", "tilt_lp", "rot_rate", "rot_ang")))

    @classmethod
    def design_zpk(cls, params: WashoutParams, dt: float) -> FilterBank:
        """The same filters by the zeros/poles/gain route of :mod:`washout.filters`
        (``highpass``, ``integrator``, ``cancel_origin``, ``DiscreteFilter.from_zpk``): the
        reference :func:`design_sections` is tested against."""
        tp, rp, lp = params.translational, params.rotational, params.tilt
        acc, pos, ang, rate = [], [], [], []
        for i in range(3):
            hp = highpass(tp.order, tp.omega_n[i], tp.zeta[i], tp.omega_b[i])
            acc.append(DiscreteFilter.from_zpk(hp, dt))
            pos.append(DiscreteFilter.from_zpk((hp * integrator(2)).cancel_origin(), dt))
            hr = highpass(rp.order, rp.omega_n[i], rp.zeta[i])
            rate.append(DiscreteFilter.from_zpk(hr, dt))
            ang.append(DiscreteFilter.from_zpk((hr * integrator(1)).cancel_origin(), dt))
        tilt = [DiscreteFilter.from_zpk(lowpass2(lp.omega_n[j], lp.zeta[j]), dt) for j in (0, 1)]
        return cls(tuple(acc), tuple(pos), tuple(tilt), tuple(rate), tuple(ang))


def _check_design(params: WashoutParams) -> None:
    """Refuse what the designs refuse (a zero break frequency), naming the parameter."""
    tp, rp, lp = params.translational, params.rotational, params.tilt
    for name, vals in (("high-pass omega_n", (*tp.omega_n, *rp.omega_n)),
                       ("low-pass omega_n", lp.omega_n)):
        if any(v == 0.0 for v in vals):
            raise ParameterError(f"{name}: expected a nonzero number, got 0")


def _bil2(num, den, c2, c):
    """Bilinear transform (s = c (1 - 1/z) / (1 + 1/z)) of one second-order continuous
    section ``(n2 s^2 + n1 s + n0) / (d2 s^2 + d1 s + d0)``: its sos row."""
    n2, n1, n0 = num
    d2, d1, d0 = den
    a0 = d2 * c2 + d1 * c + d0
    return (
        (n2 * c2 + n1 * c + n0) / a0, 2.0 * (n0 - n2 * c2) / a0, (n2 * c2 - n1 * c + n0) / a0,
        1.0, 2.0 * (d0 - d2 * c2) / a0, (d2 * c2 - d1 * c + d0) / a0,
    )


def _bil1(num, den, c):
    """The same for a first-order section ``(n1 s + n0) / (d1 s + d0)``."""
    n1, n0 = num
    d1, d0 = den
    a0 = d1 * c + d0
    return ((n1 * c + n0) / a0, (n0 - n1 * c) / a0, 0.0, 1.0, (d0 - d1 * c) / a0, 0.0)


def design_sections(params: WashoutParams, dt: float) -> dict[str, list]:
    """The sos arrays of :meth:`FilterBank.design` in closed form, for the batch hot path.

    The same continuous sections (high-pass ``s^2 / (s^2 + 2 zeta wn s + wn^2)`` times
    ``s / (s + wb)`` at order 3; position ``HP / s^2`` and angle ``HP / s`` with the origin
    cancelled; the tilt low-pass), each discretised by the bilinear transform directly, in
    microseconds instead of the zeros/poles/gain route's milliseconds. A numerator ``s^k``
    gives coefficients that sum to exactly 0 (zeros exactly at z = 1), so nothing drifts.
    Equal to :meth:`FilterBank.design` to rounding (tested by frequency and time response).
    Keys ``trans_acc trans_pos tilt_lp rot_rate rot_ang``, each a list of (n_sections, 6).
    """
    return {k: [np.array(x) for x in v] for k, v in _section_rows(params, dt).items()}


def _section_rows(params: WashoutParams, dt: float) -> dict[str, list]:
    """:func:`design_sections` with each filter's sections a list of 6-tuples of floats (the
    same numbers; what the kernels' arrays are gathered from without a round trip through
    small arrays)."""
    c = 2.0 / dt
    c2 = c * c
    tp, rp, lp = params.translational, params.rotational, params.tilt
    out = {k: [] for k in ("trans_acc", "trans_pos", "tilt_lp", "rot_rate", "rot_ang")}
    for i in range(3):
        wn, z = tp.omega_n[i], tp.zeta[i]
        quad = (1.0, 2.0 * z * wn, wn * wn)
        acc = [_bil2((1.0, 0.0, 0.0), quad, c2, c)]
        pos = [_bil2((0.0, 0.0, 1.0), quad, c2, c)]
        if tp.order == 3 and tp.omega_b[i] != 0.0:
            extra = _bil1((1.0, 0.0), (1.0, tp.omega_b[i]), c)
            acc.append(extra)
            pos.append(extra)
        out["trans_acc"].append(acc)
        out["trans_pos"].append(pos)
        wn, z = rp.omega_n[i], rp.zeta[i]
        if rp.order == 1:
            out["rot_rate"].append([_bil1((1.0, 0.0), (1.0, wn), c)])
            out["rot_ang"].append([_bil1((0.0, 1.0), (1.0, wn), c)])
        else:
            quad = (1.0, 2.0 * z * wn, wn * wn)
            out["rot_rate"].append([_bil2((1.0, 0.0, 0.0), quad, c2, c)])
            out["rot_ang"].append([_bil2((0.0, 1.0, 0.0), quad, c2, c)])
    for j in (0, 1):
        wn, z = lp.omega_n[j], lp.zeta[j]
        out["tilt_lp"].append([_bil2((0.0, 0.0, wn * wn), (1.0, 2.0 * z * wn, wn * wn), c2,
                                     c)])
    return out


# -- pieces shared by batch and streaming -----------------------------------------------------

def vehicle_euler_rates(angular_velocity, dt: float, euler0=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Euler-angle rates of the vehicle, integrating its attitude from its body rates.

    Forward Euler: ``beta[k+1] = beta[k] + dt * T(beta[k]) w[k]``, starting level (or ``euler0``).
    Independent of the cueing parameters: computed once per trajectory
    (:attr:`Trajectory.initial_attitude` is where a log's attitude columns start it).
    """
    w = np.asarray(angular_velocity, dtype=float)
    step = _AttitudeIntegrator(dt, euler0).step
    return np.array([step(p, q, r) for p, q, r in w.tolist()], dtype=float).reshape(w.shape)


class _AttitudeIntegrator:
    """Streaming form of :func:`vehicle_euler_rates` (pure-Python floats)."""

    __slots__ = ("dt", "r", "p", "y")

    def __init__(self, dt, euler0=(0.0, 0.0, 0.0)):
        self.dt = float(dt)
        self.r, self.p, self.y = (float(v) for v in euler0)

    def step(self, p, q, r):
        sr, cr = math.sin(self.r), math.cos(self.r)
        tp, cp = math.tan(self.p), math.cos(self.p)
        qr = q * sr + r * cr
        d = (p + qr * tp, q * cr - r * sr, qr / cp)
        self.r += self.dt * d[0]
        self.p += self.dt * d[1]
        self.y += self.dt * d[2]
        return d


def scale_forces(f, params: WashoutParams) -> np.ndarray:
    """Dynamic specific force ``f - f_rest``, scaled, fuzzy-lifted, then clipped (..., 3)."""
    f_dyn = np.asarray(f, dtype=float) - F_REST
    fs = f_dyn * np.asarray(params.force_gain)
    if params.fuzzy is not None:
        fs = fuzzy.apply(fs, params.fuzzy)
    fs = soft_limit(fs, params.soft_limit)  # washout.scaling; inf: unchanged
    lim = np.asarray(params.force_limit)
    return np.clip(fs, -lim, lim)


def scale_rates(euler_rates, params: WashoutParams) -> np.ndarray:
    lim = np.asarray(params.rate_limit)
    return np.clip(np.asarray(euler_rates, dtype=float) * np.asarray(params.rate_gain), -lim, lim)


def tilt_commands(lp_x, lp_y):
    """Tilt angles (roll, pitch) that make gravity render the low-passed specific force.

    pitch = asin(f_x / G), roll = -asin(f_y / G) (parameters.md, "Tilt coordination"); the asin
    argument is clamped to [-1, 1].
    """
    pitch = np.arcsin(np.clip(np.asarray(lp_x) / G, -1.0, 1.0))
    roll = -np.arcsin(np.clip(np.asarray(lp_y) / G, -1.0, 1.0))
    return roll, pitch


def tilt_steps(tilt, dt: float) -> tuple[float, float]:
    """``(max_step, max_dstep)`` of the tilt limiter at sample interval ``dt``: the largest
    change of the tilt in one sample, ``rate_limit * dt`` (rad), and the largest change of that
    change from one sample to the next, ``accel_limit * dt * dt`` (rad; inf: no acceleration
    limit). One definition for the pure, streaming and compiled paths."""
    return tilt.rate_limit * dt, tilt.accel_limit * dt * dt


#: One sample of the tilt limiter, ``limit_step(p, u, c, m, q) -> (angle, step)``: the law
#: and its derivation are in the docstring of :func:`washout.kernels._limit_step`, whose
#: interpreted form this is (one source for the pure, streaming and compiled paths).
limit_step = _kernels_pure["_limit_step"]


def rate_limit(cmd, max_step: float, initial=None, *, max_dstep: float = math.inf,
               initial_step=None, return_step: bool = False):
    """Limit the per-sample change of ``cmd`` (N, ...) to ``max_step`` and, with ``max_dstep``
    finite, the change of that change to ``max_dstep`` (:func:`limit_step`), starting at
    ``initial`` (default: the first command) with the last step ``initial_step`` (default 0:
    at rest). Trailing axes are independent signals (e.g. candidates).

    Returns the limited signal, like ``cmd``; with ``return_step`` also the last step of each
    signal (the ``initial_step`` of the next chunk, so that chunked runs equal one run)."""
    cmd = np.asarray(cmd, dtype=float)
    n = cmd.shape[0]
    flat = cmd.reshape(n, -1)
    k = flat.shape[1]
    prev = flat[0].copy() if initial is None else np.array(initial, dtype=float).reshape(-1)
    step = np.asarray(max_step, dtype=float)
    step = np.broadcast_to(step if step.ndim == 0 else step.reshape(-1), prev.shape).copy()
    q = float(max_dstep)
    last = (np.zeros(k) if initial_step is None
            else np.array(initial_step, dtype=float).reshape(-1).copy())
    out = np.empty_like(flat)
    if k <= 24 or q != math.inf:  # up to ~12 candidates: plain floats beat numpy per sample
        for j in range(k):
            p, u, m = float(prev[j]), float(last[j]), float(step[j])
            col = out[:, j]
            for i, c in enumerate(flat[:, j].tolist()):
                p, u = limit_step(p, u, c, m, q)
                col[i] = p
            last[j] = u
    else:
        lo = -step
        for i in range(n):
            d = np.clip(flat[i] - prev, lo, step)
            prev = prev + d
            out[i] = prev
            last = d
    out = out.reshape(cmd.shape)
    return (out, last) if return_step else out


# -- batch -------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class CueingResult:
    """Platform motion commanded by the cueing algorithm.

    Attributes
    ----------
    t : (N,) time, s.
    pose : (N, 6) platform pose x, y, z (m, inertial, from neutral), roll, pitch, yaw (rad).
    acceleration : (N, 3) platform linear acceleration, inertial frame, m/s^2.
    euler_rates : (N, 3) platform Euler-angle rates, rad/s.
    tilt : (N, 2) the tilt-coordination part of (roll, pitch), rad.
    felt_specific_force, felt_angular_velocity : None
        Kept for the callers that pass them positionally (families); the classical washout
        leaves them None and :func:`washout.pipeline.felt` computes what the occupant feels.
    """

    t: np.ndarray
    pose: np.ndarray
    acceleration: np.ndarray
    euler_rates: np.ndarray
    tilt: np.ndarray
    felt_specific_force: np.ndarray | None = None
    felt_angular_velocity: np.ndarray | None = None


def run(params: WashoutParams, trajectory: Trajectory, *,
        vehicle_rates: np.ndarray | None = None) -> CueingResult:
    """Run the cueing algorithm over a whole trajectory.

    Parameters
    ----------
    params : WashoutParams
    trajectory : Trajectory
    vehicle_rates : (N, 3) array, optional
        Pre-computed :func:`vehicle_euler_rates` of the trajectory (parameter independent).

    Examples
    --------
    >>> from washout.params import preset
    >>> from washout.scenarios import scenario
    >>> res = run(preset("utias"), scenario("step"))
    >>> res.pose.shape[1]
    6
    """
    return run_batch([params], trajectory, vehicle_rates=vehicle_rates)[0]


def run_batch(params_seq, trajectory: Trajectory, *,
              vehicle_rates: np.ndarray | None = None) -> list[CueingResult]:
    """:func:`run` for many parameter sets (the optimizer's population), one after the other.

    Each set runs through :class:`WashoutBatch` (or its family's ``run``); measured in
    benchmarks/bench_fitness.py, running candidates together gains nothing.
    """
    params_seq = list(params_seq)
    dt = trajectory.dt
    if vehicle_rates is None:
        vehicle_rates = vehicle_euler_rates(trajectory.angular_velocity, dt,
                                            trajectory.initial_attitude)
    out = []
    for p in params_seq:
        if p.family is not None:  # another family: its own algorithm
            out.append(p.family.run(p, trajectory, vehicle_rates=vehicle_rates))
        else:
            out.append(WashoutBatch(p, dt).run(trajectory.t, trajectory.specific_force,
                                               vehicle_rates))
    return out


def _unit_state(sos: np.ndarray) -> np.ndarray:
    """:func:`washout.filters._steady_state` (the state for a unit input held forever) over
    Python floats: the batch builds a bank per candidate and numpy's per-call cost dominates
    on arrays of a few numbers. Zeros for a filter with a pole at z = 1."""
    return np.array(_unit_rows(sos.tolist())).reshape(-1, 2)


def _unit_rows(rows: list) -> list:
    """:func:`_unit_state` of one filter's sections given as lists: a list of ``(z0, z1)``."""
    out = []
    x = 1.0
    for b0, b1, b2, _, a1, a2 in rows:
        den = 1.0 + a1 + a2
        if abs(den) <= 8.0 * 2.220446049250313e-16 * (1.0 + abs(a1) + abs(a2)):
            return [(0.0, 0.0)] * len(rows)
        y = x * (b0 + b1 + b2) / den
        out.append((y - b0 * x, b2 * x - a2 * y))
        x = y
    return out


class _Channels:
    """Discrete filters each on its own input row, with their state carried between calls.

    Rows are signals (channel-major, contiguous). The first call starts every filter at the
    steady state of its first input sample. With numba the whole bank is one compiled call
    (:mod:`washout._sosbank`, the arithmetic of ``sosfilt``); otherwise one ``sosfilt`` call
    per row.
    """

    __slots__ = ("sos", "unit_zi", "zi", "_coef", "_idx")

    def __init__(self, filters, *, compiled: bool | None = None):
        """``filters``: DiscreteFilters, or sos arrays (n_sections, 6)."""
        self.sos = [np.array(getattr(f, "sos", f), dtype=float) for f in filters]
        self.unit_zi = [_unit_state(s) for s in self.sos]
        self.zi = None
        self._coef = None
        if compiled is not False and _sosbank.available():
            self._coef, self._idx = _sosbank.coefficients(self.sos)

    @classmethod
    def like(cls, other: _Channels) -> _Channels:
        """A bank of the same filters as ``other`` (shared coefficients), with fresh state."""
        new = cls.__new__(cls)
        new.sos, new.unit_zi, new.zi = other.sos, other.unit_zi, None
        new._coef = other._coef
        if other._coef is not None:
            new._idx = other._idx
        return new

    def run(self, X: np.ndarray) -> np.ndarray:
        """Filter rows ``X`` (C, n) -> (C, n)."""
        if self.zi is None:
            self.zi = [z * float(X[j, 0]) for j, z in enumerate(self.unit_zi)]
            if self._coef is not None:
                self.zi = np.concatenate(self.zi)
        if self._coef is not None:
            return _sosbank.run(X, self._coef, self._idx, self.zi)
        out = np.empty_like(X)
        for j, sos in enumerate(self.sos):
            out[j], self.zi[j] = signal.sosfilt(sos, X[j], zi=self.zi[j])
        return out

    def run_columns(self, X: np.ndarray) -> np.ndarray:
        """Filter the columns of ``X`` (n, C) -> (n, C)."""
        if self._coef is None:
            return self.run(np.ascontiguousarray(X.T)).T
        if self.zi is None:
            self.zi = np.concatenate([z * float(X[0, j]) for j, z in enumerate(self.unit_zi)])
        return _sosbank.run_columns(X, self._coef, self._idx, self.zi)

    def copy_state(self, other: _Channels) -> None:
        """Take the state of ``other``, a bank of the same filters."""
        z = other.zi
        self.zi = None if z is None else (z.copy() if isinstance(z, np.ndarray)
                                          else [v.copy() for v in z])


class WashoutBatch:
    """The classical washout over consecutive chunks of a trajectory, its state carried.

    ``run`` on the chunks of a trajectory, in order, gives what :func:`run` gives on the whole
    (the filter states, the tilt limiter's angle and step and the previous tilt are carried, as
    :class:`WashoutStream` carries them from one sample to the next). The sequential stages
    (tilt rate limiter, fuzzy gain) run compiled when :mod:`washout.kernels` is available and
    ``compiled`` is not False; the pure functions of this module are the reference.

    Examples
    --------
    >>> from washout.params import preset
    >>> from washout.scenarios import scenario
    >>> tr = scenario("step")
    >>> rates = vehicle_euler_rates(tr.angular_velocity, tr.dt)
    >>> b = WashoutBatch(preset("utias"), tr.dt)
    >>> a = b.run(tr.t[:100], tr.specific_force[:100], rates[:100])
    >>> c = b.run(tr.t[100:], tr.specific_force[100:], rates[100:])
    >>> bool(np.allclose(np.vstack([a.pose, c.pose]), run(preset("utias"), tr).pose,
    ...                  rtol=0, atol=1e-12))
    True
    """

    def __init__(self, params: WashoutParams, dt: float, *, compiled: bool | None = None):
        if params.family is not None:
            raise ParameterError(f"WashoutBatch: {params.name} is a {params.family.section} "
                                 "family parameter set; use cueing.run")
        self.params = params
        self.dt = float(dt)
        _check_design(params)
        b = design_sections(params, self.dt)
        self._tilt_lp = _Channels(b["tilt_lp"], compiled=compiled)
        self._rot = _Channels([*b["rot_rate"], *b["rot_ang"]], compiled=compiled)
        self._trans = _Channels([*b["trans_acc"], *b["trans_pos"]], compiled=compiled)
        self._tilt_prev = None  # last tilt (roll, pitch) output
        self._tilt_step = None  # its last change (roll, pitch), for the acceleration limit
        self._k = _kernels(compiled)
        self._fuzzy = None
        self._fused = None
        if self._k is not None and hasattr(self._k, "CueingKernel") and fused_supports(params):
            # every stage of the cueing in one compiled pass (and the felt motion with it)
            self._fused = self._k.CueingKernel(params, self.dt)
            self._fused_state = None
        if self._fused is None and params.fuzzy is not None and self._k is not None:
            self._fuzzy = self._k.fuzzy_arrays(params.fuzzy)

    def _scale(self, f) -> np.ndarray:
        """:func:`scale_forces` with the compiled fuzzy gain when available; rows (3, n)."""
        p = self.params
        fs = (np.asarray(f, dtype=float) - F_REST) * np.asarray(p.force_gain)
        if p.fuzzy is not None:
            fs = (fuzzy.apply(fs, p.fuzzy) if self._fuzzy is None
                  else self._k.fuzzy_apply(fs, *self._fuzzy))
        fs = soft_limit(fs, p.soft_limit)  # washout.scaling; inf: unchanged
        lim = np.asarray(p.force_limit)
        return np.ascontiguousarray(np.clip(fs, -lim, lim).T)

    def rotation(self, n: int):
        """The entries ``R00 R10 R20 R01 R11 R21`` of the rotation of each pose of the last
        chunk of ``n`` samples (n, 6), as the compiled pass formed them; None on the other
        paths."""
        r = None if self._fused is None else getattr(self._fused, "rotation", None)
        return r if r is not None and r.shape[0] == n else None

    def run(self, t, specific_force, vehicle_rates) -> CueingResult:
        """The platform motion for one chunk: time (n,), vehicle specific force (n, 3) and the
        vehicle's Euler-angle rates (n, 3) (:func:`vehicle_euler_rates`).

        On the compiled path the result also carries the felt motion (the kernel computes it in
        the same pass, as :func:`washout.pipeline.felt` defines it)."""
        if self._fused is not None:
            out, self._fused_state = self._fused.run(specific_force, vehicle_rates,
                                                     self._fused_state)
            return CueingResult(np.asarray(t), *out)
        p, dt = self.params, self.dt
        fs = self._scale(specific_force)                                   # (3, n)
        ws = np.ascontiguousarray(scale_rates(vehicle_rates, p).T)         # (3, n)
        n = fs.shape[1]
        tilt = np.zeros((2, n))
        tilt_rate = np.zeros((2, n))
        if p.tilt.enabled:
            lp = self._tilt_lp.run(fs[:2])
            roll, pitch = tilt_commands(lp[0], lp[1])
            cmd = np.column_stack([roll, pitch])
            step, dstep = tilt_steps(p.tilt, dt)
            first = self._tilt_prev is None
            init = cmd[0] if first else self._tilt_prev
            lim, self._tilt_step = (rate_limit if self._k is None else self._k.rate_limit)(
                cmd, step, init, max_dstep=dstep, initial_step=self._tilt_step,
                return_step=True)
            tilt = np.ascontiguousarray(lim.T)
            prev = tilt[:, :1] if first else np.asarray(self._tilt_prev)[:, None]
            tilt_rate[:, 0] = (tilt[:, 0] - prev[:, 0]) / dt
            tilt_rate[:, 1:] = np.diff(tilt, axis=1) / dt
            self._tilt_prev = tilt[:, -1].copy()
        rot = self._rot.run(np.concatenate([ws, ws]))                     # rates, angles
        euler = rot[3:]
        euler[:2] += tilt
        rates = rot[:3]
        rates[:2] += tilt_rate
        a_in = _inertial(euler, fs[0], fs[1], fs[2] - G)
        a_in[2] += G
        tr = self._trans.run(np.concatenate([a_in, a_in]))                 # acc, pos
        pose = np.concatenate([tr[3:], euler]).T
        return CueingResult(t=np.asarray(t), pose=pose, acceleration=tr[:3].T,
                            euler_rates=rates.T, tilt=tilt.T)


def _inertial(euler: np.ndarray, vx, vy, vz) -> np.ndarray:
    """``R(euler) v`` for rows ``euler`` (3, n) and components ``v``: the formula of
    :func:`washout.conventions.matrix_from_euler`, written over rows (no (n, 3, 3) array)."""
    cr, sr = np.cos(euler[0]), np.sin(euler[0])
    cp, sp = np.cos(euler[1]), np.sin(euler[1])
    cy, sy = np.cos(euler[2]), np.sin(euler[2])
    # R v = Rz (Ry (Rx v))
    y1 = cr * vy - sr * vz
    z1 = sr * vy + cr * vz
    x2 = cp * vx + sp * z1
    z2 = cp * z1 - sp * vx
    return np.stack([cy * x2 - sy * y1, sy * x2 + cy * y1, z2])


def fused_supports(params: WashoutParams) -> bool:
    """Whether the kernels' fused cueing pass and real-time step run ``params``: the classical
    washout without a soft input limit (which they do not implement; the pure stages do)."""
    return params.family is None and all(math.isinf(v) for v in
                                         getattr(params, "soft_limit", ()))


def _kernels(compiled: bool | None):
    """:mod:`washout.kernels` when it is available and wanted (``compiled`` None or True)."""
    if compiled is False:
        return None
    try:
        from washout import kernels
    except ImportError:
        if compiled:
            raise ParameterError("compiled=True: washout.kernels (numba) is not "
                                 "available") from None
        return None
    return kernels


# -- streaming ---------------------------------------------------------------------------------

def stream(params: WashoutParams, dt: float, initial_attitude=(0.0, 0.0, 0.0)):
    """The streaming twin of :func:`run` for any family: an object with ``step(f, w) -> CueStep``
    (:class:`WashoutStream` for the classical washout, ``params.family.stream`` otherwise)."""
    if params.family is not None:
        return params.family.stream(params, dt, initial_attitude)
    return WashoutStream(params, dt, initial_attitude)


@dataclass(frozen=True)
class CueStep:
    """One streaming output sample: the platform's pose, acceleration and Euler rates.

    ``felt_*`` are kept for callers that pass them (families); the classical washout leaves
    them None and :mod:`washout.pipeline` computes what the occupant feels.
    """

    pose: tuple[float, float, float, float, float, float]
    acceleration: tuple[float, float, float]
    euler_rates: tuple[float, float, float]
    felt_specific_force: tuple[float, float, float] | None = None
    felt_angular_velocity: tuple[float, float, float] | None = None


class _ScaledInput:
    """Streaming twin of :func:`scale_forces` and :func:`scale_rates` over the vehicle's Euler
    rates (its attitude integrated from the body rates): one sample of pure floats in, the
    scaled dynamic specific force and Euler-angle rates out (gain, fuzzy gain, soft limit,
    clip), as :class:`WashoutStream` and the cueing families' streams take their input."""

    __slots__ = ("_att", "_gain", "_flim", "_soft", "_rgain", "_rlim", "_fuzzy")

    def __init__(self, params: WashoutParams, dt: float, initial_attitude=(0.0, 0.0, 0.0)):
        self._att = _AttitudeIntegrator(float(dt), initial_attitude)
        self._gain = tuple(params.force_gain)
        self._flim = tuple(params.force_limit)
        self._soft = tuple(params.soft_limit)  # washout.scaling; inf: unchanged
        self._rgain = tuple(params.rate_gain)
        self._rlim = tuple(params.rate_limit)
        self._fuzzy = None if params.fuzzy is None else fuzzy.FuzzyGainStepper(params.fuzzy)

    def step(self, f, w) -> tuple[list, list]:
        """``(fs, ws)``, 3 floats each, of vehicle specific force ``f`` and body rates ``w``."""
        fx, fy, fz = (float(v) for v in f)
        d = self._att.step(float(w[0]), float(w[1]), float(w[2]))
        f_dyn = (fx, fy, fz + G)
        fs = [f_dyn[i] * self._gain[i] for i in range(3)]
        if self._fuzzy is not None:
            fs = [self._fuzzy.step(v) for v in fs]
        fs = [soft_limit_scalar(fs[i], self._soft[i]) for i in range(3)]
        fs = [min(max(fs[i], -self._flim[i]), self._flim[i]) for i in range(3)]
        ws = [min(max(d[i] * self._rgain[i], -self._rlim[i]), self._rlim[i]) for i in range(3)]
        return fs, ws


def _tilt_step(tilt, lx, ly, max_step, dt, max_dstep=math.inf):
    """One sample of the tilt stage: the angles of the low-passed force ``lx, ly``
    (:func:`tilt_commands`) through the tilt limiter (:func:`limit_step`: at most ``max_step``
    rad a sample, the step changing by at most ``max_dstep``; inf: the rate limit alone).

    ``tilt`` is the limiter's state, ``[roll, pitch, roll step, pitch step]`` (updated in
    place), or None on the first sample, which starts it at the commanded angles, at rest.
    Returns ``(tilt, tilt_rates)``."""
    pitch_c = math.asin(min(max(lx / G, -1.0), 1.0))
    roll_c = -math.asin(min(max(ly / G, -1.0), 1.0))
    if tilt is None:
        return [roll_c, pitch_c, 0.0, 0.0], [0.0, 0.0]
    t_rate = []
    for j, c in enumerate((roll_c, pitch_c)):
        prev = tilt[j]
        new, tilt[j + 2] = limit_step(prev, tilt[j + 2], c, max_step, max_dstep)
        t_rate.append((new - prev) / dt)
        tilt[j] = new
    return tilt, t_rate


class WashoutStream:
    """Streaming twin of :func:`run`: one sample at a time, for a real-time loop.

    The first call to :meth:`step` sets the filters' steady state from that sample, exactly as
    :func:`run` does from the first sample of a trajectory, so both give the same output.

    Examples
    --------
    >>> from washout.params import preset
    >>> s = WashoutStream(preset("utias"), dt=0.001)
    >>> out = s.step((0.5, 0.0, -9.80665), (0.0, 0.0, 0.0))
    >>> len(out.pose)
    6
    """

    def __init__(self, params: WashoutParams, dt: float,
                 initial_attitude=(0.0, 0.0, 0.0)):
        self.params = params
        self.dt = float(dt)
        self.bank = FilterBank.design(params, self.dt)
        self._input = _ScaledInput(params, self.dt, initial_attitude)
        self._steppers = None
        self._tilt = None
        self._max_tilt_step, self._max_tilt_dstep = tilt_steps(params.tilt, self.dt)

    def _start(self, fs, ws):
        b = self.bank

        def st(f, x0):
            return f.stepper(f.initial_state(x0))

        lp = [st(b.tilt_lp[j], fs[j]) for j in (0, 1)]
        self._steppers = (
            lp,
            [st(b.rot_rate[i], ws[i]) for i in range(3)],
            [st(b.rot_ang[i], ws[i]) for i in range(3)],
        )
        self._trans_started = False

    def step(self, f, w) -> CueStep:
        """Advance one sample with vehicle specific force ``f`` and body rates ``w`` (3 each)."""
        p = self.params
        fs, ws = self._input.step(f, w)
        first = self._steppers is None
        if first:
            self._start(fs, ws)
        lp, rr, ra = self._steppers

        # tilt
        if p.tilt.enabled:
            lx = lp[0].step(fs[0])
            ly = lp[1].step(fs[1])
            self._tilt, t_rate = _tilt_step(self._tilt, lx, ly, self._max_tilt_step, self.dt,
                                            self._max_tilt_dstep)
            tilt = self._tilt
        else:
            tilt, t_rate = (0.0, 0.0), (0.0, 0.0)

        rate = [rr[i].step(ws[i]) for i in range(3)]
        ang = [ra[i].step(ws[i]) for i in range(3)]
        euler = (ang[0] + tilt[0], ang[1] + tilt[1], ang[2])
        erates = (rate[0] + t_rate[0], rate[1] + t_rate[1], rate[2])

        a_in = _inertial_step(euler, fs)[1]
        if not self._trans_started:
            b = self.bank
            self._tacc = [b.trans_acc[i].stepper(b.trans_acc[i].initial_state(a_in[i]))
                          for i in range(3)]
            self._tpos = [b.trans_pos[i].stepper(b.trans_pos[i].initial_state(a_in[i]))
                          for i in range(3)]
            self._trans_started = True
        acc = tuple(self._tacc[i].step(a_in[i]) for i in range(3))
        pos = tuple(self._tpos[i].step(a_in[i]) for i in range(3))
        return CueStep(pose=(*pos, *euler), acceleration=acc, euler_rates=erates)


def _inertial_step(euler, fs):
    """``(R, a)``: the body -> inertial matrix of the platform's attitude ``euler`` and the
    inertial acceleration ``R (fs - g) + g`` of the scaled specific force ``fs`` (one sample,
    floats; what the translational channel filters)."""
    R = _matrix(euler)
    v = (fs[0], fs[1], fs[2] - G)
    a = tuple(R[i][0] * v[0] + R[i][1] * v[1] + R[i][2] * v[2] for i in range(3))
    return R, (a[0], a[1], a[2] + G)


def _matrix(euler):
    """Body -> inertial rotation matrix of one Z-Y-X attitude, as nested tuples of floats
    (the same formula as :func:`washout.conventions.matrix_from_euler`)."""
    cr, sr = math.cos(euler[0]), math.sin(euler[0])
    cp, sp = math.cos(euler[1]), math.sin(euler[1])
    cy, sy = math.cos(euler[2]), math.sin(euler[2])
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )
