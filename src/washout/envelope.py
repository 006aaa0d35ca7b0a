"""The motion envelope: what the actuators are allowed to do, enforced on every sample.

The safety limiter (:class:`~washout.platform.PoseLimiter`) keeps each pose inside the strokes
but says nothing about speed: a pose that jumps (clipped input, a limiter that starts acting, a
garbage packet) makes a leg jump. The envelope is a chain of three stages between the cueing
algorithm's pose and the actuators:

1. **per-DOF tracking**: each pose coordinate follows its target through a second-order
   (double-integrator) tracker whose velocity and acceleration are bounded by the platform's
   per-DOF capacities (``velocity``, ``acceleration``) and whose position stays within
   ``excursion``;
2. **the safety limiter** on the tracked pose (every leg inside the stroke less ``margin``);
3. **per-actuator tracking**: each leg length follows the limiter's leg lengths through the same
   tracker with ``leg_velocity_max``, ``leg_acceleration_max`` and the stroke
   ``[leg_min, leg_max]``.

The legs of stage 3 are the command. Stage 3 is the guarantee: whatever arrives, every command
``L_k`` satisfies ``leg_min <= L_k <= leg_max``, ``|L_k - L_{k-1}| <= v_max dt`` and
``|L_k - 2 L_{k-1} + L_{k-2}| <= a_max dt^2`` (to rounding). Non-finite targets are replaced by
the last finite one. Roll and pitch never leave ``excursion`` (far from the Euler singularity at
pitch = pi/2), whatever the cueing algorithm's attitude does.

The tracker (one per axis) is a discrete time-optimal approach with feed-forward: the desired
velocity is the target's own velocity plus the fastest approach from which the axis can still
stop on the target, ``v_b(d) = a (-dt + sqrt(dt^2 + 2 d / a))`` for a distance ``d`` (braking at
``a`` over steps of ``dt`` covers at most ``v^2 / (2 a)``), capped at ``d / dt``. The new velocity
is that, clipped to ``v +- a dt``, to ``+-v_max`` and to the *stoppability* bounds
``v_b(hi - x)`` and ``-v_b(x - lo)`` (so the axis can always brake before its position bounds;
cf. the stoppability constraint ``v^2 + 2 (q_max - q) a_min <= 0`` of Katliar et al. 2017), the
acceleration bound taking priority if rounding makes them disagree. A target that moves within
the limits is followed exactly (zero lag); one that does not is followed as fast as the limits
allow, without overshoot from rest.

:class:`MotionEnvelope` is the streaming form: one kernel over a small state array, compiled
with numba when it is installed (a few microseconds a step) and interpreted otherwise (the same
functions; tested equal); :func:`run` is its batch twin over numpy arrays with any leading batch
shape (tested equal to both).

Examples
--------
>>> from washout.platform import platform_preset
>>> env = MotionEnvelope(platform_preset("research"), dt=0.001)
>>> out = env.step([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])     # a heave step far beyond the stroke
>>> out.limited, abs(out.legs[0] - env.legs0[0]) <= 4.5 * 0.001 ** 2 + 1e-12
(True, True)
"""

from __future__ import annotations

import importlib.util
import math
import types
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from washout import kernels as _kernels
from washout._validate import number, numbers
from washout.errors import ParameterError
from washout.perception import THRESHOLDS
from washout.platform import (
    DEFAULT_MARGIN,
    PoseLimiter,
    StewartPlatform,
    head_pose,
    joint_pose,
    leg_lengths,
    limit_pose,
)
from washout.platform.kinematics import as_pose
from washout.platform.limits import _FTOL, _MAX_ITER

__all__ = ["MotionEnvelope", "EnvelopeOutput", "EnvelopeRun", "run", "gentle_limits"]

#: A stage "deviates" from its target when they differ by more than this (m or rad).
_TOL = 1e-9


def gentle_limits(platform: StewartPlatform, fraction: float = 0.8):
    """Per-DOF velocity and acceleration limits below the perception thresholds.

    Used to bring the platform back to neutral (after a stall) or to its park pose without the
    occupant feeling it: translational accelerations at most ``fraction`` of the specific-force
    thresholds, angular rates at most ``fraction`` of the rate thresholds
    (:data:`washout.perception.THRESHOLDS`, Reid & Nahon 1985). Translational velocity is not
    perceived and keeps the platform's capacity; angular acceleration (no threshold in that
    table) is bounded so the rate limit is reached in 1 s. Each value is also capped by the
    platform's own capacity.

    Returns
    -------
    (velocity, acceleration) : two tuples of 6 floats, (x, y, z, roll, pitch, yaw).
    """
    k = number(fraction, "fraction", positive=True)
    if k > 1:
        raise ParameterError(f"fraction: expected a fraction in (0, 1], got {fraction!r}")
    T = THRESHOLDS
    w = (k * T["wx"], k * T["wy"], k * T["wz"])
    vel = tuple(platform.velocity[:3]) + w
    acc = (k * T["fx"], k * T["fy"], k * T["fz"]) + w  # rad/s^2: the rate limit in 1 s
    vel = tuple(min(a, b) for a, b in zip(vel, platform.velocity, strict=True))
    acc = tuple(min(a, b) for a, b in zip(acc, platform.acceleration, strict=True))
    return vel, acc


class EnvelopeOutput(NamedTuple):
    """One commanded sample (a named tuple: cheap to make at 1 kHz).

    Attributes
    ----------
    pose : tuple of 6 float
        The pose the actuator stage tracks (head pose, like the input): the pose of ``legs``
        except while that stage is limiting (then ``limited`` is True and the legs lag it by
        at most what their speed and acceleration limits impose; forward kinematics each tick
        would cost more than the whole step).
    legs : tuple of 6 float
        The commanded actuator lengths, m.
    limited : bool
        True when any stage changed its target (the command is not the requested pose).
    """

    pose: tuple
    legs: tuple
    limited: bool


@dataclass
class EnvelopeRun:
    """Output of :func:`run`: ``pose`` and ``legs`` ``(..., N, 6)``, ``limited`` ``(..., N)``."""

    pose: np.ndarray
    legs: np.ndarray
    limited: np.ndarray


def _dsafe(vmax: float, amax: float, dt: float) -> float:
    return vmax * dt + vmax * vmax / (2.0 * amax)


def _vb(d: float, a: float, dt: float) -> float:
    """Fastest speed from which braking at ``a`` stops within ``d`` (discrete, steps dt)."""
    if d <= 0.0:
        return 0.0
    return a * (math.sqrt(dt * dt + 2.0 * d / a) - dt)


def _track(x, v, xt, vt, vmax, amax, lo, hi, dt, dsafe):
    """One tracker step over floats: returns (x_new, v_new). See the module docstring.

    ``dsafe = vmax dt + vmax^2 / (2 amax)``: from that far off a bound, ``v_b >= vmax`` and the
    bound does not bind (skipped: the common case costs a few comparisons)."""
    e = xt - vt * dt - x  # the error left once the target's own motion is fed forward
    if e == 0.0:
        vd = vt
    else:
        d = abs(e)
        app = min(d / dt, _vb(d, amax, dt))
        vd = vt + (app if e > 0 else -app)
    adt = amax * dt
    # position and speed bounds first, then the acceleration bound, which has priority (the
    # two intervals intersect whenever the state is stoppable, as it stays by construction)
    up = vmax if hi - x >= dsafe else min(vmax, _vb(hi - x, amax, dt))
    down = vmax if x - lo >= dsafe else min(vmax, _vb(x - lo, amax, dt))
    vn = vd if -down <= vd <= up else (up if vd > up else -down)
    if vn > v + adt:
        vn = v + adt
    elif vn < v - adt:
        vn = v - adt
    xn = x + vn * dt
    if xn > hi:
        xn = hi
    elif xn < lo:
        xn = lo
    return xn, (xn - x) / dt


def _vb_np(d, a, dt):
    d = np.maximum(d, 0.0)
    return a * (np.sqrt(dt * dt + 2.0 * d / a) - dt)


def _track_np(x, v, xt, vt, vmax, amax, lo, hi, dt):
    """Batch twin of :func:`_track` (arrays broadcast over the axis)."""
    e = xt - vt * dt - x
    d = np.abs(e)
    app = np.minimum(d / dt, _vb_np(d, amax, dt))
    vd = vt + np.where(e >= 0, app, -app)
    adt = amax * dt
    vn = np.minimum(np.minimum(np.maximum(np.maximum(vd, -vmax), -_vb_np(x - lo, amax, dt)),
                               vmax), _vb_np(hi - x, amax, dt))
    vn = np.minimum(np.maximum(vn, v - adt), v + adt)
    xn = np.clip(x + vn * dt, lo, hi)
    return xn, (xn - x) / dt


def _lengths_into(q, r, s, a, b, h, out, ro):
    """Leg lengths of the pose ``s * q[r]`` into ``out[ro]`` (rows of state arrays, indexed,
    not sliced: a row view per step costs more than the IK): :mod:`washout.kernels`' one IK
    formula (:func:`~washout.kernels._rotation`, :func:`~washout.kernels._leg`), ``a``/``b``
    the base and platform joints."""
    r00, r10, r20, r01, r11, r21 = _rotation(s * q[r, 3], s * q[r, 4], s * q[r, 5])
    x, y, z = s * q[r, 0], s * q[r, 1], s * q[r, 2] - h
    for i in range(6):
        out[ro, i] = _leg(a, b, i, x, y, z, r00, r10, r20, r01, r11, r21)


# rows of the state array: q, qd, target, scratch, pose, L, Ld, Lt, Lt_prev
_Q, _QD, _PREV, _SCR, _POSE, _L, _LD, _LT, _LP = range(9)


def _leg_stage(s, exc, st, a, b, h, vL, aL, lo, hi, dt, dsL, tol, known=False):
    """Actuator stage for the limited pose ``s q`` (``q`` the state's row 0; into its row 4);
    True if it limited. ``known``: ``s`` is 1 and row 3 holds the legs of ``q`` already (not
    recomputed)."""
    for k in range(6):
        v = s * st[_Q, k] if s < 1.0 else st[_Q, k]
        st[_POSE, k] = min(max(v, -exc[k]), exc[k]) if s < 1.0 else v
    for i in range(6):
        st[_LP, i] = st[_LT, i]
    if known:
        for i in range(6):
            st[_LT, i] = st[_SCR, i]
    else:
        _lengths_into(st, _POSE, 1.0, a, b, h, st, _LT)
    legdev = False
    for i in range(6):
        Lt = st[_LT, i]
        vt = min(max((Lt - st[_LP, i]) / dt, -vL), vL)
        st[_L, i], st[_LD, i] = _track(st[_L, i], st[_LD, i], Lt, vt, vL, aL, lo, hi, dt, dsL)
        if abs(st[_L, i] - Lt) > tol:
            legdev = True
    return legdev


def _step_kernel(st, T, n, vel, acc, ds, exc, a, b, h, glo, ghi, vL, aL, lo, hi, dt, dsL, tol):
    """One envelope step toward the target row ``T[n]`` over the state array ``st`` (rows q,
    qd, target, scratch, pose, L, Ld, Lt, Lt_prev). Returns 1 (a DOF stage or the limiter
    changed the target) + 2 (the actuator stage limited), or -1 when the limiter must act (the
    caller computes its scale and calls :func:`_leg_stage`). The DOF loop is the one of
    MotionEnvelope.step."""
    dev = False
    for k in range(6):
        e = exc[k]
        t = T[n, k]
        tk = min(max(t, -e), e)
        vt = min(max((tk - min(max(st[_PREV, k], -e), e)) / dt, -vel[k]), vel[k])
        st[_Q, k], st[_QD, k] = _track(st[_Q, k], st[_QD, k], tk, vt, vel[k], acc[k], -e, e,
                                       dt, ds[k])
        if abs(st[_Q, k] - t) > tol:
            dev = True
        st[_PREV, k] = t
    # the limiter's first test (PoseLimiter.scale): within the excursions and the limited
    # stroke, it leaves the pose alone
    _lengths_into(st, _Q, 1.0, a, b, h, st, _SCR)
    gap = min(st[_SCR, 0] - glo, ghi - st[_SCR, 0])
    for i in range(1, 6):
        gap = min(gap, st[_SCR, i] - glo, ghi - st[_SCR, i])
    if not gap >= 0:
        return -1
    legdev = _leg_stage(1.0, exc, st, a, b, h, vL, aL, lo, hi, dt, dsL, tol, True)
    return (1 if dev else 0) + (2 if legdev else 0)


#: Samples per block of :func:`_chunk_kernel`'s three passes (its scratch stays in cache).
_BLOCK = 256


def _chunk_kernel(st, T, n0, vel, acc, ds, exc, a, b, h, glo, ghi, vL, aL, lo, hi, dt, dsL,
                  tol, out_pose, out_legs, out_flag, grid, ltol, ftol, max_iter, buf, qb, Lb,
                  db):
    """:func:`_step_kernel` over the rows ``n0, n0 + 1, ...`` of the joint-plane targets ``T``
    (n, 6), outputs into ``out_*``; where the limiter must act, its scale
    (:func:`washout.kernels._scale`, :meth:`PoseLimiter.scale`'s operations, with ``grid``,
    ``ltol``, ``ftol``, ``max_iter``, scratch ``buf`` (6,)) and :func:`_leg_stage`'s
    operations. Returns ``n``.

    The same operations as the steps, reordered: the DOF stage does not depend on the limiter
    or the actuator stage, and the leg lengths of one row not on the other rows, so each block
    of ``_BLOCK`` rows runs three passes (DOF trackers into ``qb``; the IK, the limiter's test
    and scale into ``out_pose`` and ``Lb``; the actuator trackers), each a short loop whose
    samples the processor can overlap (one step's loop body is too long for that). Scratch
    ``qb``, ``Lb`` (``_BLOCK``, 6), ``db`` (``_BLOCK``,) int."""
    n = T.shape[0]
    for s0 in range(n0, n, _BLOCK):
        m = min(_BLOCK, n - s0)
        # pass 1: the DOF stage (the loop of _step_kernel)
        for j in range(m):
            dev = 0
            for k in range(6):
                e = exc[k]
                t = T[s0 + j, k]
                tk = min(max(t, -e), e)
                vt = min(max((tk - min(max(st[_PREV, k], -e), e)) / dt, -vel[k]), vel[k])
                st[_Q, k], st[_QD, k] = _track(st[_Q, k], st[_QD, k], tk, vt, vel[k], acc[k],
                                               -e, e, dt, ds[k])
                qb[j, k] = st[_Q, k]
                if abs(st[_Q, k] - t) > tol:
                    dev = 1
                st[_PREV, k] = t
            db[j] = dev
        # pass 2: the limiter's first test on the legs of q (PoseLimiter.scale: within the
        # excursions and the limited stroke it leaves the pose alone), else its scale
        for j in range(m):
            _lengths_into(qb, j, 1.0, a, b, h, Lb, j)
            gap = min(Lb[j, 0] - glo, ghi - Lb[j, 0])
            for i in range(1, 6):
                gap = min(gap, Lb[j, i] - glo, ghi - Lb[j, i])
            if gap >= 0:
                for k in range(6):
                    out_pose[s0 + j, k] = qb[j, k]
            else:
                s = _scale(a, b, h, exc, glo, ghi, qb[j], grid, ltol, ftol, max_iter, buf)
                for k in range(6):
                    v = s * qb[j, k] if s < 1.0 else qb[j, k]
                    out_pose[s0 + j, k] = min(max(v, -exc[k]), exc[k]) if s < 1.0 else v
                _lengths_into(out_pose, s0 + j, 1.0, a, b, h, Lb, j)
                db[j] = 1
        # pass 3: the actuator stage (_leg_stage)
        for j in range(m):
            legdev = False
            for i in range(6):
                Lp = st[_LT, i]
                Lt = Lb[j, i]
                st[_LP, i] = Lp
                st[_LT, i] = Lt
                vt = min(max((Lt - Lp) / dt, -vL), vL)
                st[_L, i], st[_LD, i] = _track(st[_L, i], st[_LD, i], Lt, vt, vL, aL, lo, hi,
                                               dt, dsL)
                out_legs[s0 + j, i] = st[_L, i]
                if abs(st[_L, i] - Lt) > tol:
                    legdev = True
            out_flag[s0 + j] = db[j] != 0 or legdev
    if n > n0:  # the rows a step leaves: the last pose, and the legs of the last q
        for k in range(6):
            st[_POSE, k] = out_pose[n - 1, k]
        _lengths_into(qb, (n - 1 - n0) % _BLOCK, 1.0, a, b, h, st, _SCR)
    return n


def _pure(fn, **env):
    """``fn`` with some of its globals replaced (the interpreted twins of the kernels)."""
    return types.FunctionType(fn.__code__, dict(globals(), **env), fn.__name__,
                              fn.__defaults__)


_rotation, _leg, _scale = (_kernels._PURE[k] for k in ("_rotation", "_leg", "_scale"))
_vb_py = _vb
_track_py = _pure(_track, _vb=_vb_py)
_lengths_into_py = _pure(_lengths_into)
_leg_stage_py = _pure(_leg_stage, _track=_track_py, _lengths_into=_lengths_into_py)
_step_kernel_py = _pure(_step_kernel, _track=_track_py, _lengths_into=_lengths_into_py,
                        _leg_stage=_leg_stage_py)
_chunk_kernel_py = _pure(_chunk_kernel, _track=_track_py,
                         _lengths_into=_lengths_into_py)
_JIT = None


def _jit():
    """The same functions compiled with numba (about 10x faster per step): numba is imported
    and the kernels loaded from its on-disk cache on first use, not when this module is
    imported (a short ``simulate`` runs the interpreted twins without loading numba)."""
    if _JIT is not None:
        return _JIT
    with _kernels.LOCK:
        if _JIT is None:
            _wrap()
    return _JIT


def _wrap() -> None:
    global _JIT, _vb, _track, _lengths_into, _leg_stage, _step_kernel, _chunk_kernel
    global _rotation, _leg, _scale
    import numba

    _kernels._compiled()  # the IK formula's and the limiter's compiled functions
    _rotation, _leg, _scale = _kernels._rotation, _kernels._leg, _kernels._scale

    _vb = numba.njit(cache=True)(_vb)
    # the tracker and the IK of a row are inlined into the kernels (numba would leave them
    # calls, a dozen a sample, arrays passed field by field: kernels._jit_inline)
    _track = numba.njit(cache=True, inline="always")(_track)
    # these call kernels' IK formula and limiter scale: their caches follow kernels.py too
    dep = (_kernels,)
    _lengths_into = _kernels.njit_cached(_lengths_into, dep, inline="always")
    _leg_stage = _kernels.njit_cached(_leg_stage, dep)
    _step_kernel = _kernels.njit_cached(_step_kernel, dep)
    _chunk_kernel = _kernels.njit_cached(_chunk_kernel, dep)
    _JIT = (_step_kernel, _leg_stage, _chunk_kernel)


#: True when MotionEnvelope steps through the compiled kernel by default (numba installed).
COMPILED = importlib.util.find_spec("numba") is not None


class MotionEnvelope:
    """Streaming motion envelope (see the module docstring): one pose in, one command out.

    Parameters
    ----------
    platform : StewartPlatform
    dt : float
        Sample period, s.
    margin : float
        Stroke margin of the safety limiter (m); the actuator stage allows the full stroke.
    start : sequence of 6 float, optional
        Initial pose (head pose; at rest). Neutral by default.

    Attributes
    ----------
    legs0 : tuple of 6 float
        The legs at the start pose.
    n_limited : int
        Steps on which a stage changed its target.
    """

    def __init__(self, platform: StewartPlatform, dt: float, *, margin: float = DEFAULT_MARGIN,
                 start=None, jit: bool | None = None):
        self.platform = platform
        self.jit = COMPILED if jit is None else (bool(jit) and COMPILED)
        self._step_kernel, self._leg_stage, self._chunk_kernel = (
            _jit() if self.jit else (_step_kernel_py, _leg_stage_py, _chunk_kernel_py))
        self.dt = number(dt, "dt", positive=True)
        self.limiter = PoseLimiter(platform, margin=margin)
        self._offset = any(platform.head_offset)
        self.exc = tuple(platform.excursion)
        self.dof_velocity = tuple(platform.velocity)
        self.dof_acceleration = tuple(platform.acceleration)
        self.vL, self.aL = platform.leg_velocity_max, platform.leg_acceleration_max
        self.Llo, self.Lhi = platform.leg_min, platform.leg_max
        self._dsafe_L = _dsafe(self.vL, self.aL, self.dt)
        self._limits_cache = (None, None)
        self._exc_a = np.array(self.exc)
        self._a = np.ascontiguousarray(np.array(platform._base_joints, dtype=float)[:, :2])
        self._b = np.ascontiguousarray(np.array(platform._platform_joints, dtype=float)[:, :2])
        self._vel_a, self._acc_a = np.array(self.dof_velocity), np.array(self.dof_acceleration)
        self._ds_a = np.array([_dsafe(v, a, self.dt) for v, a in
                               zip(self.dof_velocity, self.dof_acceleration, strict=True)])
        self._t_a = np.zeros((1, 6))
        self.reset(start)

    def reset(self, start=None) -> None:
        """Put the envelope at rest at ``start`` (head pose; neutral by default)."""
        q = (0.0,) * 6 if start is None else numbers(start, "start", n=6)
        q = tuple(float(v) for v in self._joint(q))
        for k in range(6):
            if abs(q[k]) > self.exc[k]:
                raise ParameterError(f"start: {q} is beyond the excursion limits {self.exc}")
        self.target = list(q)
        L = self.limiter.leg_lengths(q).tolist()
        self.legs0 = tuple(L)
        self.pose = tuple(float(v) for v in self._head(q))
        self.joint = list(q)
        self.n_limited = 0
        # the compiled kernel's state: q, qd, target, scratch, pose, L, Ld, Lt, Lt_prev
        self._st = np.array([q, [0.0] * 6, q, [0.0] * 6, q, L, [0.0] * 6, L, L], dtype=float)

    def dof_speed(self) -> float:
        """Largest DOF speed of the tracking stage now (m/s or rad/s)."""
        return float(np.abs(self._st[1]).max())

    def _kernel_step(self, t, bad, arrays) -> EnvelopeOutput:
        st, lim = self._st, self.limiter
        ta = self._t_a
        ta[0] = t
        code = self._step_kernel(st, ta, 0, *arrays, self._exc_a, self._a, self._b,
                                 lim._h, lim._lo, lim._hi, self.vL, self.aL, self.Llo,
                                 self.Lhi, self.dt, self._dsafe_L, _TOL)
        if code < 0:  # the limiter acts: its own scale, then the actuator stage
            s = lim.scale(st[0].tolist())
            legdev = self._leg_stage(s, self._exc_a, st, self._a, self._b, lim._h, self.vL,
                                     self.aL, self.Llo, self.Lhi, self.dt, self._dsafe_L, _TOL)
            limited = True
        else:
            legdev = code & 2
            limited = bool(bad or code)
        self.target = t
        pose = st[4].tolist()
        self.joint = pose
        pose = tuple(self._head(pose)) if self._offset else tuple(pose)
        self.pose = pose
        if limited or legdev:
            limited = True
            self.n_limited += 1
        return EnvelopeOutput(pose, tuple(st[5].tolist()), limited)

    def _joint(self, q):
        return joint_pose(self.platform, q).tolist() if self._offset else q

    def track(self, q) -> EnvelopeOutput:
        """:meth:`step` toward a finite *joint-plane* pose ``q`` (the pipeline's limited pose,
        already in the joint plane: no conversion there and back); ``self.joint`` is then the
        joint-plane pose of the output."""
        return self._kernel_step(list(q), False, (self._vel_a, self._acc_a, self._ds_a))

    def track_chunk(self, Q):
        """:meth:`track` over the rows of finite joint-plane poses ``Q`` (n, 6), in one
        compiled pass (the same kernel and operations as the steps, so equal to them).

        Returns
        -------
        (pose, legs, limited) : joint-plane poses (n, 6), leg lengths (n, 6), flags (n,).
        """
        Q = np.ascontiguousarray(Q, dtype=float)
        n = Q.shape[0]
        pose, legs, flag = np.empty((n, 6)), np.empty((n, 6)), np.zeros(n, dtype=bool)
        st, lim = self._st, self.limiter
        args = (self._vel_a, self._acc_a, self._ds_a, self._exc_a, self._a, self._b, lim._h,
                lim._lo, lim._hi, self.vL, self.aL, self.Llo, self.Lhi, self.dt,
                self._dsafe_L, _TOL)
        lim_args = (int(lim.grid), float(lim.tol), float(_FTOL), int(_MAX_ITER), np.empty(6),
                    np.empty((_BLOCK, 6)), np.empty((_BLOCK, 6)), np.empty(_BLOCK, dtype=np.int64))
        self._chunk_kernel(st, Q, 0, *args, pose, legs, flag, *lim_args)
        if n:
            self.target = Q[-1].tolist()
            self.joint = pose[-1].tolist()
            hp = self._head(self.joint) if self._offset else self.joint
            self.pose = tuple(float(v) for v in hp)
            self.n_limited += int(np.count_nonzero(flag))
        return pose, legs, flag

    def _head(self, q):
        return head_pose(self.platform, q).tolist() if self._offset else q

    def step(self, target, limits=None) -> EnvelopeOutput:
        """Advance one sample toward ``target`` (a head pose, 6 numbers; non-finite entries keep
        the previous target). ``limits``: optional ``(velocity, acceleration)`` per-DOF limits
        that replace the platform's for this step (e.g. :func:`gentle_limits`); the actuator
        limits always apply."""
        try:
            t = [float(v) for v in target]
        except (TypeError, ValueError):
            t = [math.nan] * 6
        bad = len(t) != 6 or not all(math.isfinite(v) for v in t)
        t = list(self.target) if bad else self._joint(t)
        if limits is None:
            arrays = self._vel_a, self._acc_a, self._ds_a
        else:
            key, arrays = self._limits_cache
            if key != limits:
                vel, acc = (np.array([float(v) for v in x]) for x in limits)
                arrays = vel, acc, np.array([_dsafe(v, a, self.dt) for v, a in
                                             zip(vel.tolist(), acc.tolist(), strict=True)])
                self._limits_cache = (limits, arrays)
        return self._kernel_step(t, bad, arrays)


def run(platform: StewartPlatform, dt: float, targets, *, margin: float = DEFAULT_MARGIN,
        start=None, limits=None) -> EnvelopeRun:
    """Batch twin of :class:`MotionEnvelope`: targets ``(..., N, 6)`` (head poses) in, commands out.

    Every batch member starts at rest at ``start`` (neutral by default) and runs the same steps
    as :meth:`MotionEnvelope.step` (equal to rounding, tested). ``limits`` as in ``step``,
    constant over the run.
    """
    P = platform
    d = number(dt, "dt", positive=True)
    T = as_pose(targets, "targets")
    if T.ndim < 2:
        raise ParameterError(f"targets: expected shape (..., N, 6) with a time axis, "
                             f"got {T.shape}")
    lead, N = T.shape[:-2], T.shape[-2]
    lim = PoseLimiter(P, margin=margin)  # checks the margin
    exc = np.asarray(P.excursion)
    vel, acc = ((np.asarray(P.velocity), np.asarray(P.acceleration)) if limits is None
                else (np.asarray(limits[0], float), np.asarray(limits[1], float)))
    q0 = np.zeros(6) if start is None else np.asarray(joint_pose(P, numbers(start, "start",
                                                                            n=6)))
    q = np.broadcast_to(q0, lead + (6,)).copy()
    qd = np.zeros_like(q)
    prev = q.copy()
    L = np.broadcast_to(leg_lengths(P, q0), lead + (6,)).copy()
    Ld = np.zeros_like(L)
    Lp = L.copy()
    out_pose = np.empty(T.shape)
    out_legs = np.empty(T.shape)
    out_lim = np.empty(T.shape[:-1], dtype=bool)
    offset = any(P.head_offset)
    for n in range(N):
        t = T[..., n, :]
        bad = ~np.all(np.isfinite(t), axis=-1)
        tj = joint_pose(P, np.where(bad[..., None], 0.0, t)) if offset else t
        t = np.where(bad[..., None], prev, tj)
        tk = np.clip(t, -exc, exc)
        vt = np.clip((tk - np.clip(prev, -exc, exc)) / d, -vel, vel)
        q, qd = _track_np(q, qd, tk, vt, vel, acc, -exc, exc, d)
        dev = bad | np.any(np.abs(q - t) > _TOL, axis=-1)
        prev = t
        lr = limit_pose(P, q, margin=lim.margin, grid=lim.grid, tol=lim.tol)
        ql = lr.pose
        dev = dev | lr.acted
        Lt = leg_lengths(P, ql)
        vtL = np.clip((Lt - Lp) / d, -P.leg_velocity_max, P.leg_velocity_max)
        L, Ld = _track_np(L, Ld, Lt, vtL, P.leg_velocity_max, P.leg_acceleration_max,
                          P.leg_min, P.leg_max, d)
        Lp = Lt
        legdev = np.any(np.abs(L - Lt) > _TOL, axis=-1)
        out_pose[..., n, :] = head_pose(P, ql) if offset else ql
        out_legs[..., n, :] = L
        out_lim[..., n] = dev | legdev
    return EnvelopeRun(out_pose, out_legs, out_lim)
