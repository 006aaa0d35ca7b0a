"""Compiled (numba) kernels for the stages that are sequential per sample.

One compiled source of truth per kernel; the pure implementations they replace stay the test
reference (:mod:`washout.cueing`, :mod:`washout.fuzzy`, :mod:`washout.platform`). Every kernel is
``numba.njit(cache=True)`` in nopython mode. numba is imported, and each kernel compiled, at the
first call (:func:`_compiled`); later processes load it from numba's on-disk cache. Kernels work
on float64 C-contiguous arrays behind thin Python wrappers that validate and convert their
arguments, so each kernel is compiled for one signature only.

API (array shapes; every array float64 unless said otherwise)::

    vehicle_euler_rates(w (N, 3), dt, euler0=(0, 0, 0), *, return_attitude=False)
        -> (N, 3) rates, or (rates, attitude after the last sample (3,))
    rate_limit(cmd (N, k) or (N,), max_step scalar or (k,), initial=None or (k,), *,
               max_dstep=inf, initial_step=None or (k,), return_step=False)
        -> like cmd, or (like cmd, last step (k,))
    fuzzy_arrays(fuzzy_params) -> (threshold float, centres (n,), gains (n,))
    fuzzy_gain(a (any shape), threshold, centres, gains) -> like a
    fuzzy_apply(a (any shape), threshold, centres, gains) -> like a
    platform_arrays(platform, margin=None) -> PlatformArrays(base_joints (6, 3),
        platform_joints (6, 3), neutral_height, excursion (6,), lo, hi, head_offset (3,))
    leg_lengths(base_joints (6, 3), platform_joints (6, 3), neutral_height, pose (N, 6)) -> (N, 6)
    limit_pose(base_joints, platform_joints, neutral_height, excursion (6,), lo, hi,
               pose (N, 6), grid=8, tol=1e-10) -> (pose (N, 6), acted (N,) bool, scale (N,))
    joint_pose(pose (N, 6), head_offset (3,)) -> (N, 6)
    head_pose(pose (N, 6), head_offset (3,)) -> (N, 6)
    platform_stage(base_joints, platform_joints, neutral_height, excursion, lo, hi,
                   head_offset (3,), pose (N, 6) of the head, grid=8, tol=1e-10)
        -> PlatformStage(pose, legs, acted, scale, joint, legs_commanded)
    supports(params) -> bool                      (params.family is None)
    CompiledStep(params, platform, dt, initial_attitude=(0, 0, 0), *, hold_time=0.1,
                 max_specific_force=None (5 G), max_rate=5.0, margin=None, grid=8, tol=1e-10)
        .step(f, w) -> StepOutput(pose, legs, commanded, limited, input_ok,
                                  felt_specific_force, felt_angular_velocity)
        .step_array(f, w) -> (OUT_SIZE,) array laid out by OUT_POSE, OUT_LEGS, OUT_COMMANDED,
                             OUT_FELT_F, OUT_FELT_W, OUT_LIMITED, OUT_OK, OUT_ACC, OUT_RATES
        .n_bad_input, .n_limited
    CueingKernel(params, dt)
        .initial_state() -> (2 * n_sections + 5,) zeros
        .run(specific_force (N, 3), vehicle_rates (N, 3), state=None)
            -> (CueingArrays(pose, acceleration, euler_rates, tilt, felt_specific_force,
                             felt_angular_velocity), state after the last sample)
    run_cueing(params, trajectory, *, vehicle_rates=None) -> cueing.CueingResult
    FitnessKernel(specific_force, vehicle_rates, reference, felt_reference, rest, width,
                  perception_sos, platform, dt)
        .sums(params) -> (utilisation state dict, fitness sums dict) of one candidate

``lo``/``hi`` are the limited stroke ends ``leg_min + margin`` and ``leg_max - margin``
(``margin=None``: the limiter's ``DEFAULT_MARGIN``). Like the pure code, the kernels use only the
x and y coordinates of the joints (the joints lie in their planes, z = 0 by construction of
:class:`~washout.platform.StewartPlatform`). ``CompiledStep`` and ``CueingKernel`` raise
ParameterError for another cueing family's parameters (check :func:`supports` first).
Chunked batch runs: chain ``vehicle_euler_rates(..., return_attitude=True)``'s attitude and
``CueingKernel.run``'s state from chunk to chunk; the result equals one run exactly.
"""

from __future__ import annotations

import math
import threading
from typing import NamedTuple

import numpy as np

from washout.errors import TrajectoryError

__all__ = [
    "vehicle_euler_rates",
    "rate_limit",
    "fuzzy_arrays",
    "fuzzy_gain",
    "fuzzy_apply",
    "PlatformArrays",
    "platform_arrays",
    "leg_lengths",
    "limit_pose",
    "joint_pose",
    "head_pose",
    "PlatformStage",
    "platform_stage",
    "supports",
    "StepOutput",
    "CompiledStep",
    "CueingArrays",
    "CueingKernel",
    "run_cueing",
    "FitnessKernel",
]

#: The chunk kernels of :mod:`washout._utilkernel`, :mod:`washout._sosbank` and
#: :mod:`washout._judgekernel` that :func:`_fitness_pass` calls; :func:`_compiled` sets them
#: to their compiled functions.
_util_update = _bank_columns = _fitness_chunk = None

#: Names of the functions below that numba compiles; see :func:`_compiled`.
_JITTED: list[str] = []
_READY = False
#: Held while kernels are being wrapped (here, in washout.envelope and the families): two
#: threads starting at once would otherwise wrap a function twice ("jit decorator was called
#: on an already jitted function"). Reentrant: envelope's set-up calls :func:`_compiled`.
LOCK = threading.RLock()


#: The kernels as Python functions (the interpreted twins of :mod:`washout.envelope` call
#: the IK formula's).
_PURE: dict = {}


#: Kernels that numba inlines into their callers (``inline="always"``, at numba's IR level).
_INLINE: set = set()


def _jit(fn):
    """Mark ``fn`` as a kernel: :func:`_compiled` replaces it by ``numba.njit(cache=True)(fn)``."""
    _JITTED.append(fn.__name__)
    _PURE[fn.__name__] = fn
    return fn


def _jit_inline(fn):
    """:func:`_jit`, and inlined into every compiled caller: numba compiles each function into
    a module of its own and links them after optimising, so a small helper with array
    arguments and a loop (a filter section's step) stays a call, arrays passed field by field,
    on every sample; inlined, its loads and stores join the caller's. The same operations
    (no fast-math, no contraction), so the same numbers."""
    _INLINE.add(fn.__name__)
    return _jit(fn)


def _compiled() -> None:
    """Wrap every kernel with ``numba.njit(cache=True)`` on first use.

    numba is imported here, not at module import, so ``import washout.kernels`` costs nothing
    for a command that never calls a kernel. Each kernel then compiles at its first call with
    a new signature, or loads from numba's on-disk cache (``__pycache__`` beside this file, or
    ``NUMBA_CACHE_DIR``). The wrappers pass float64 C-contiguous arrays, Python floats and
    ints only, so each kernel has one signature.
    """
    global _READY
    if _READY:
        return
    with LOCK:
        if not _READY:
            _wrap_all()


def njit_cached(fn, depends=(), **options):
    """``numba.njit(cache=True, **options)(fn)``, whose on-disk cache is dropped when the
    source of a module in ``depends`` changes.

    numba keys a function's cache on its own file only: a kernel that calls compiled functions
    of another module (and so has their machine code inlined into its own) would go on loading
    the old code after an edit there. The hash of those modules' sources is kept beside the
    cache (``NAME.deps``); when it differs, the function's cache index is flushed and the
    function recompiles once. If numba's cache internals are not where this expects, or the
    cache folder is read-only, it behaves as plain ``njit(cache=True)``.
    """
    import hashlib
    import os

    from numba import njit

    disp = njit(cache=True, **options)(fn)
    if not depends:
        return disp
    h = hashlib.sha256()
    for m in depends:
        with open(m.__file__, "rb") as fh:
            h.update(fh.read())
    digest = h.hexdigest()
    try:
        stamp = os.path.join(disp._cache._cache_path, f"{fn.__module__}.{fn.__name__}.deps")
        try:
            with open(stamp, encoding="ascii") as fh:
                old = fh.read()
        except FileNotFoundError:
            old = None
        if old != digest:
            disp._cache.flush()
            tmp = f"{stamp}.{os.getpid()}.tmp"
            with open(tmp, "w", encoding="ascii") as fh:
                fh.write(digest)
            os.replace(tmp, stamp)
    except (AttributeError, OSError):
        pass
    return disp


def _wrap_all() -> None:
    global _READY
    from numba import njit

    from washout import _judgekernel, _sosbank, _utilkernel

    g = globals()
    # the chunk kernels of the utilisation, the perception and the fitness sums, which the
    # fused fitness kernel calls (they must be compiled before it is)
    g["_util_update"] = _utilkernel.jitted()
    g["_bank_columns"] = _sosbank.jitted_columns()
    _judgekernel.jitted()
    g["_fitness_chunk"] = _judgekernel._fitness_chunk
    for name in _JITTED:
        if name == "_fitness_pass":
            g[name] = njit_cached(g[name], (_judgekernel, _sosbank, _utilkernel))
        elif name in _INLINE:
            g[name] = njit(cache=True, inline="always")(g[name])
        else:
            g[name] = njit(cache=True)(g[name])
    _READY = True



def _writable(a: np.ndarray) -> np.ndarray:
    """A writable array (a copy of a read-only one, e.g. a Trajectory's): numba types read-only
    arrays apart, and one type per argument means one compilation per kernel."""
    return a if a.flags.writeable else a.copy()


def _array(x, name: str, ncols: int | None = None) -> np.ndarray:
    """``x`` as a writable float64 C-contiguous array, (N, ncols) when ``ncols`` is given."""
    a = _writable(np.ascontiguousarray(x, dtype=np.float64))
    if ncols is not None and (a.ndim != 2 or a.shape[1] != ncols):
        raise TrajectoryError(f"{name}: expected shape (N, {ncols}), got shape {a.shape}")
    return a


def _vector(x, name: str, n: int) -> np.ndarray:
    a = _writable(np.ascontiguousarray(x, dtype=np.float64).reshape(-1))
    if a.shape != (n,):
        raise TrajectoryError(f"{name}: expected {n} numbers, got shape {np.shape(x)}")
    return a


# -- vehicle attitude --------------------------------------------------------------------------

@_jit
def _attitude_step(att, dt, p, q, r):
    """One forward-Euler step of the Z-Y-X attitude ``att`` (3,) in place; the Euler rates."""
    sr, cr = math.sin(att[0]), math.cos(att[0])
    tp, cp = math.tan(att[1]), math.cos(att[1])
    qr = q * sr + r * cr
    d0 = p + qr * tp
    d1 = q * cr - r * sr
    d2 = qr / cp
    att[0] += dt * d0
    att[1] += dt * d1
    att[2] += dt * d2
    return d0, d1, d2


@_jit
def _vehicle_euler_rates(w, dt, euler0):
    n = w.shape[0]
    out = np.empty((n, 3))
    att = euler0.copy()
    for k in range(n):
        d0, d1, d2 = _attitude_step(att, dt, w[k, 0], w[k, 1], w[k, 2])
        out[k, 0] = d0
        out[k, 1] = d1
        out[k, 2] = d2
    return out, att


def vehicle_euler_rates(w, dt: float, euler0=(0.0, 0.0, 0.0), *, return_attitude: bool = False):
    """Compiled :func:`washout.cueing.vehicle_euler_rates`: Euler-angle rates (N, 3) of the
    vehicle, integrating its attitude forward-Euler from body rates ``w`` (N, 3) from ``euler0``.

    With ``return_attitude``, also the attitude after the last sample (3,): the ``euler0`` of
    the next chunk, so that chunked runs equal one run.
    """
    _compiled()
    rates, att = _vehicle_euler_rates(_array(w, "angular velocity", 3), float(dt),
                                      _vector(euler0, "initial attitude", 3))
    return (rates, att) if return_attitude else rates


# -- rate limiter ------------------------------------------------------------------------------

@_jit_inline
def _limit_step(p, u, c, m, q):
    """One sample of the tilt limiter: from angle ``p`` and last step ``u`` (the change of the
    angle over the last sample) toward the command ``c``; returns ``(angle, step)``.

    The step is bounded by ``m`` (rad a sample: the rate limit times dt) and changes by at most
    ``q`` from the last one (rad a sample per sample: the acceleration limit times dt^2), so
    the second difference of the output over dt^2 never exceeds the acceleration limit.

    The law (the sampled counterpart of the time-optimal, bang-bang control of a double
    integrator, whose switching curve is v = sqrt(2 a e): brake in time). Within the bounds,
    the step is the largest one from which the limiter can still stop on a held command
    without overshoot, braking by ``q`` each sample after it. From a step ``s`` the angle
    moves s + (s - q) + (s - 2q) + ... (positive terms) before it stops; for ``s = (n + f) q``,
    0 <= f < 1, that sum is ``(n + 1) s - q n (n + 1) / 2``. Setting it to the distance ``e``
    to the command gives ``n = floor((sqrt(1 + 8 e / q) - 1) / 2)`` (the largest n with
    q n (n + 1) / 2 <= e) and ``s = e / (n + 1) + q n / 2``. Applying ``s`` leaves exactly the
    stopping distance of ``s - q``, so on a held command the limiter brakes along the curve and
    lands on the command in finite time: a trapezoidal (or triangular) rate profile, rate
    steps of ``q / dt`` per sample (the derivation is ours; the discrete-time nonlinear
    filters of Zanasi, Guarino Lo Bianco and Tonielli, "Nonlinear filters for the generation of
    smooth trajectories", Automatica 36, 2000, count their braking samples by a square root of
    the same kind; this limiter does not take the command's own rate into account, so it
    follows a ramp of rate w with a lag of about w^2 / (2 a)). The bounds are
    ``max(-m, u - q) <= step <= min(m, u + q)``, a non-empty interval while |u| <= m; they are
    tried first, by comparing their stopping distances with ``e`` (``S(x) = x^2 / (2 q) + x / 2
    + q f (1 - f) / 2`` for ``x = (n + f) q``, so without the square root), which gives the
    same step in fewer operations: the limiter mostly runs at one of its bounds.

    With ``q`` infinite this is the first-order rate limiter exactly (the step is the distance
    clipped to +-m), as Table 1's presets and the ``tilt.accel_limit``-less files run it.
    """
    e = c - p
    if q == math.inf:
        d = m if e > m else (-m if e < -m else e)
        return p + d, d
    neg = e < 0.0  # the law below for e >= 0; the other sign mirrored (exact in floats)
    a = -e if neg else e
    v = -u if neg else u
    lo = v - q if v - q > -m else -m
    hi = v + q if v + q < m else m
    # the bounds first, without the square root: S(x) = x^2 / (2 q) + x / 2 + q f (1 - f) / 2
    # (x = (n + f) q) is the distance covered from a step x, S(x) <= a <=> x <= the step s
    h = 0.5 / q
    if hi <= 0.0 or hi * hi * h + 0.5 * hi + 0.125 * q <= a:
        d = hi  # s >= hi: accelerate toward the command (or brake a step away from it)
    elif lo > 0.0 and lo * lo * h + 0.5 * lo >= a:
        d = lo  # s <= lo: brake as hard as allowed
    else:
        z = 16.0 * a * h
        if z < 3.0:
            # sqrt(1 + z) < 2 and a < q: n = 0, and s = a / 1 + q 0 / 2 = a + 0 exactly, without
            # the square root and the division (the common case, a small step to the command)
            s = a + 0.0
        else:
            z = z if z < 1e30 else 1e30  # n < 2e15 (an int64); binds only if a_max dt^2 < 1e-29
            n = math.floor((math.sqrt(1.0 + z) - 1.0) * 0.5)
            if q * n * (n + 1) * 0.5 > a:  # rounding of the square root: one step either way
                n -= 1
            elif q * (n + 1) * (n + 2) * 0.5 <= a:
                n += 1
            s = a / (n + 1) + q * n * 0.5
        d = lo if s < lo else (hi if s > hi else s)
    d = -d if neg else d
    return p + d, d


@_jit
def _rate_limit(cmd, max_step, initial, max_dstep, last):
    n, k = cmd.shape
    out = np.empty((n, k))
    for j in range(k):
        p = initial[j]
        u = last[j]
        m = max_step[j]
        for i in range(n):
            p, u = _limit_step(p, u, cmd[i, j], m, max_dstep)
            out[i, j] = p
        last[j] = u
    return out


def rate_limit(cmd, max_step, initial=None, *, max_dstep=math.inf, initial_step=None,
               return_step=False):
    """Compiled :func:`washout.cueing.rate_limit`: the per-sample change of ``cmd`` (N,) or
    (N, k) limited to ``max_step`` (scalar or (k,)) and, with ``max_dstep`` finite, the change
    of that change to ``max_dstep``; starting at ``initial`` ((k,); default the first command,
    so the first output is the first command) with last step ``initial_step`` ((k,); default
    0). With ``return_step``, ``(out, last step (k,))``."""
    c = np.asarray(cmd, dtype=np.float64)
    shape = c.shape
    flat = _writable(np.ascontiguousarray(c.reshape(shape[0], -1)))
    k = flat.shape[1]
    m = np.asarray(max_step, dtype=np.float64)
    step = np.array(np.broadcast_to(m if m.ndim == 0 else m.reshape(-1), (k,)))
    if initial is None:
        prev = flat[0].copy() if shape[0] else np.zeros(k)
    else:
        prev = _vector(initial, "rate_limit initial", k)
    last = np.zeros(k) if initial_step is None else _vector(initial_step, "rate_limit "
                                                             "initial_step", k).copy()
    _compiled()
    out = _rate_limit(flat, step, prev, float(max_dstep), last).reshape(shape)
    return (out, last) if return_step else out


# -- fuzzy gain --------------------------------------------------------------------------------

@_jit
def _fuzzy_gain1(a, threshold, fz):
    """k(|a|) for one float, the operations of :class:`washout.fuzzy.FuzzyGainStepper`;
    ``fz`` (2, n) holds the input centres (row 0) and the output gains (row 1).

    At most two sets fire, those of the centres ``c_j <= u <= c_(j+1)`` around ``u``: the
    stepper's loop over every set, done for those two only. Their memberships are the lower
    set's right slope and the upper set's left slope: the other slopes are >= 1 in floating
    point too (rounding is monotonic), so the stepper's ``min(left, right)`` and clip give
    exactly these, and the sums ``0 + mu_j k_j + mu_(j+1) k_(j+1)`` are its own.
    """
    if a != a:
        return math.nan
    u = 1.0 - abs(a) / threshold
    u = min(max(u, 0.0), 1.0)
    n = fz.shape[1]
    j = 0
    while j < n - 2 and u >= fz[0, j + 1]:
        j += 1
    c0, c1 = fz[0, j], fz[0, j + 1]
    w = c1 - c0
    lo = min(max((c1 - u) / w, 0.0), 1.0)
    hi = min(max((u - c0) / w, 0.0), 1.0)
    return (lo * fz[1, j] + hi * fz[1, j + 1]) / (lo + hi)


@_jit
def _fuzzy(a, threshold, fz, apply):
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        g = _fuzzy_gain1(a[i], threshold, fz)
        out[i] = g * a[i] if apply else g
    return out


def fuzzy_arrays(params) -> tuple[float, np.ndarray, np.ndarray]:
    """``(threshold, centres, gains)`` of a :class:`~washout.fuzzy.FuzzyParams` for the
    compiled fuzzy kernels (gains are the output singletons ``FuzzyParams.gains``)."""
    return (float(params.threshold), np.array(params.input_centres, dtype=np.float64),
            np.array(params.gains, dtype=np.float64))


def _fuzzy_call(a, threshold, centres, gains, apply):
    x = np.asarray(a, dtype=np.float64)
    c = np.asarray(centres, dtype=np.float64)
    k = np.asarray(gains, dtype=np.float64)
    if c.ndim != 1 or c.shape != k.shape or c.size < 2:
        raise TrajectoryError(f"fuzzy: expected centres and gains of the same length >= 2, got "
                              f"shapes {c.shape} and {k.shape}")
    _compiled()
    out = _fuzzy(_writable(np.ascontiguousarray(x.reshape(-1))), float(threshold),
                 np.ascontiguousarray(np.stack([c, k])), apply)
    return out.reshape(x.shape)


def fuzzy_gain(a, threshold: float, centres, gains) -> np.ndarray:
    """Compiled :func:`washout.fuzzy.gain`: the gain k(|a|) elementwise, any shape."""
    return _fuzzy_call(a, threshold, centres, gains, False)


def fuzzy_apply(a, threshold: float, centres, gains) -> np.ndarray:
    """Compiled :func:`washout.fuzzy.apply`: ``k(|a|) a`` elementwise, any shape."""
    return _fuzzy_call(a, threshold, centres, gains, True)


# -- platform: inverse kinematics and the safety limiter ----------------------------------------

class PlatformArrays(NamedTuple):
    """The arrays of a :class:`~washout.platform.StewartPlatform` the platform kernels take."""

    base_joints: np.ndarray      # (6, 3), base frame
    platform_joints: np.ndarray  # (6, 3), platform frame
    neutral_height: float
    excursion: np.ndarray        # (6,)
    lo: float                    # leg_min + margin
    hi: float                    # leg_max - margin
    head_offset: np.ndarray      # (3,)


def platform_arrays(platform, margin: float | None = None) -> PlatformArrays:
    """Extract the kernels' arrays from a platform; ``margin`` is the limiter's (validated as
    :class:`~washout.platform.PoseLimiter` does; default its ``DEFAULT_MARGIN``)."""
    from washout.platform.limits import DEFAULT_MARGIN, _check_limiter_args

    m, _, _ = _check_limiter_args(platform, DEFAULT_MARGIN if margin is None else margin, 8,
                                  1e-10)
    return PlatformArrays(
        np.array(platform._base_joints, dtype=np.float64),
        np.array(platform._platform_joints, dtype=np.float64),
        float(platform.neutral_height),
        np.array(platform.excursion, dtype=np.float64),
        platform.leg_min + m,
        platform.leg_max - m,
        np.array(platform.head_offset, dtype=np.float64),
    )


@_jit
def _rotation(r, p, w):
    """The entries ``R00 R10 R20 R01 R11 R21`` of ``R(r, p, w)`` (Z-Y-X, body -> inertial)
    that the leg lengths need (the cueing's own rotation has the same formulas)."""
    cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
    cy, sy = math.cos(w), math.sin(w)
    return cy * cp, sy * cp, -sp, cy * sp * sr - sy * cr, sy * sp * sr + cy * cr, cp * sr


@_jit
def _leg(a, b, i, x, y, z, r00, r10, r20, r01, r11, r21):
    """Length of leg ``i`` of the platform at ``(x, y, z)`` (``z`` already less the neutral
    height) rotated by ``R`` (entries from :func:`_rotation`): the one IK formula of the
    kernels (and of :mod:`washout.envelope`'s)."""
    bx, by, ax, ay = b[i, 0], b[i, 1], a[i, 0], a[i, 1]
    lx = x + r00 * bx + r01 * by - ax
    ly = y + r10 * bx + r11 * by - ay
    lz = z + r20 * bx + r21 * by
    return math.sqrt(lx * lx + ly * ly + lz * lz)


@_jit_inline
def _lengths(a, b, h, q0, q1, q2, q3, q4, q5, s, out):
    """Leg lengths of the pose ``s * q`` into ``out`` (6,): the operations of
    :meth:`washout.platform.PoseLimiter._lengths`."""
    r00, r10, r20, r01, r11, r21 = _rotation(s * q3, s * q4, s * q5)
    x, y, z = s * q0, s * q1, s * q2 - h
    for i in range(6):
        out[i] = _leg(a, b, i, x, y, z, r00, r10, r20, r01, r11, r21)


@_jit_inline
def _gap(a, b, h, lo, hi, q, s, buf):
    _lengths(a, b, h, q[0], q[1], q[2], q[3], q[4], q[5], s, buf)
    mn = buf[0]
    mx = buf[0]
    for i in range(1, 6):
        if buf[i] < mn:
            mn = buf[i]
        if buf[i] > mx:
            mx = buf[i]
    return min(mn - lo, hi - mx)


@_jit
def _scale(a, b, h, exc, lo, hi, q, grid, tol, ftol, max_iter, buf):
    """The limiter's scale factor of one pose: :meth:`washout.platform.PoseLimiter.scale`."""
    s_exc = 1.0
    for k in range(6):
        aq = abs(q[k])
        if aq > exc[k]:
            s_exc = min(s_exc, exc[k] / aq)
    g_exc = _gap(a, b, h, lo, hi, q, s_exc, buf)
    if g_exc >= 0:
        return s_exc
    n = grid
    lo_s, ga = 0.0, _gap(a, b, h, lo, hi, q, 0.0, buf)
    hi_s, gb = s_exc, g_exc
    for jj in range(1, n):
        t = s_exc * (jj / n)
        gt = _gap(a, b, h, lo, hi, q, t, buf)
        if not gt >= 0:
            hi_s, gb = t, gt
            break
        lo_s, ga = t, gt
    side = 0.0
    for _ in range(max_iter):
        c = hi_s - gb * (hi_s - lo_s) / (gb - ga)
        if not (lo_s < c and c < hi_s):
            c = 0.5 * (lo_s + hi_s)
        gc = _gap(a, b, h, lo, hi, q, c, buf)
        pos = gc >= 0
        if pos:
            lo_s, ga = c, gc
            if side > 0:
                gb *= 0.5
            side = 1.0
        else:
            hi_s, gb = c, gc
            if side < 0:
                ga *= 0.5
            side = -1.0
        if hi_s - lo_s <= tol or (pos and gc <= ftol):
            break
    return lo_s


@_jit
def _leg_lengths(a, b, h, pose):
    n = pose.shape[0]
    out = np.empty((n, 6))
    for k in range(n):
        r00, r10, r20, r01, r11, r21 = _rotation(pose[k, 3], pose[k, 4], pose[k, 5])
        x, y, z = pose[k, 0], pose[k, 1], pose[k, 2] - h
        for i in range(6):  # _lengths' operations, into the row (no view per sample)
            out[k, i] = _leg(a, b, i, x, y, z, r00, r10, r20, r01, r11, r21)
    return out


@_jit
def _limit_pose(a, b, h, exc, lo, hi, pose, grid, tol, ftol, max_iter):
    n = pose.shape[0]
    out = np.empty((n, 6))
    acted = np.zeros(n, dtype=np.bool_)
    scale = np.empty(n)
    buf = np.empty(6)
    for k in range(n):
        q = pose[k]
        s = _scale(a, b, h, exc, lo, hi, q, grid, tol, ftol, max_iter, buf)
        scale[k] = s
        if s >= 1.0:
            for j in range(6):
                out[k, j] = q[j]
        else:
            acted[k] = True
            for j in range(6):
                out[k, j] = min(max(s * q[j], -exc[j]), exc[j])
    return out, acted, scale


def _joints(x, name):
    j = _writable(np.ascontiguousarray(x, dtype=np.float64))
    if j.shape != (6, 3):
        raise TrajectoryError(f"{name}: expected shape (6, 3), got shape {j.shape}")
    return j


def leg_lengths(base_joints, platform_joints, neutral_height: float, pose) -> np.ndarray:
    """Compiled :func:`washout.platform.leg_lengths` over joint-plane poses (N, 6) -> (N, 6)."""
    _compiled()
    return _leg_lengths(_joints(base_joints, "base joints"),
                        _joints(platform_joints, "platform joints"), float(neutral_height),
                        _array(pose, "pose", 6))


def limit_pose(base_joints, platform_joints, neutral_height: float, excursion, lo: float,
               hi: float, pose, grid: int = 8, tol: float = 1e-10):
    """Compiled :func:`washout.platform.limit_pose` (and :class:`~washout.platform.PoseLimiter`,
    whose float operations it follows) over joint-plane poses (N, 6).

    ``lo, hi`` are the limited stroke ends ``leg_min + margin``, ``leg_max - margin``
    (:func:`platform_arrays` gives them). Returns ``(pose (N, 6), acted (N,) bool,
    scale (N,))``. Poses must be finite (checked).
    """
    from washout.platform.limits import _FTOL, _MAX_ITER

    q = _array(pose, "pose", 6)
    if not np.all(np.isfinite(q)):
        raise TrajectoryError("pose: expected finite numbers, got NaN or inf")
    _compiled()
    return _limit_pose(_joints(base_joints, "base joints"),
                       _joints(platform_joints, "platform joints"), float(neutral_height),
                       _vector(excursion, "excursion", 6), float(lo), float(hi), q, int(grid),
                       float(tol), float(_FTOL), int(_MAX_ITER))


@_jit
def _rotate_offset(r, p, w, o0, o1, o2):
    """``R(r, p, w) o`` (body -> inertial, :func:`washout.conventions.matrix_from_euler`).

    Summed as ``(R_i0 o0 + R_i2 o2) + R_i1 o1``: the order in which numpy's ``einsum``
    (the pure :func:`~washout.platform.joint_pose`) adds three products, so both round alike.
    """
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(w), math.sin(w)
    x = (cy * cp) * o0 + (cy * sp * cr + sy * sr) * o2 + (cy * sp * sr - sy * cr) * o1
    y = (sy * cp) * o0 + (sy * sp * cr - cy * sr) * o2 + (sy * sp * sr + cy * cr) * o1
    z = (-sp) * o0 + (cp * cr) * o2 + (cp * sr) * o1
    return x, y, z


@_jit
def _offset_pose(pose, off, sign):
    """sign = +1: joint pose ``q + o - R o`` of head poses; -1: head pose ``q - o + R o``."""
    n = pose.shape[0]
    out = pose.copy()
    for k in range(n):
        x, y, z = _rotate_offset(pose[k, 3], pose[k, 4], pose[k, 5], off[0], off[1], off[2])
        if sign > 0:
            out[k, 0] = pose[k, 0] + off[0] - x
            out[k, 1] = pose[k, 1] + off[1] - y
            out[k, 2] = pose[k, 2] + off[2] - z
        else:
            out[k, 0] = pose[k, 0] - off[0] + x
            out[k, 1] = pose[k, 1] - off[1] + y
            out[k, 2] = pose[k, 2] - off[2] + z
    return out


def joint_pose(pose, head_offset) -> np.ndarray:
    """Compiled :func:`washout.platform.joint_pose`: joint-plane poses (N, 6) of head poses."""
    _compiled()
    return _offset_pose(_array(pose, "pose", 6), _vector(head_offset, "head_offset", 3), 1)


def head_pose(pose, head_offset) -> np.ndarray:
    """Compiled :func:`washout.platform.head_pose`: head poses (N, 6) of joint-plane poses."""
    _compiled()
    return _offset_pose(_array(pose, "pose", 6), _vector(head_offset, "head_offset", 3), -1)


class PlatformStage(NamedTuple):
    """Output of :func:`platform_stage`, each over the N samples."""

    pose: np.ndarray           # (N, 6) limited pose of the head
    legs: np.ndarray           # (N, 6) actuator lengths of the limited pose
    acted: np.ndarray          # (N,) bool, the limiter pulled the pose back
    scale: np.ndarray          # (N,) the limiter's factor s
    joint: np.ndarray          # (N, 6) limited joint-plane pose
    legs_commanded: np.ndarray  # (N, 6) actuator lengths of the commanded pose


@_jit
def _platform_stage(a, b, h, exc, lo, hi, off, pose, grid, tol, ftol, max_iter, rot):
    n = pose.shape[0]
    known_rot = rot.shape[0] == n
    head = np.empty((n, 6))
    joint = np.empty((n, 6))
    legs = np.empty((n, 6))
    legs_cmd = np.empty((n, 6))
    acted = np.zeros(n, dtype=np.bool_)
    scale = np.ones(n)
    off_on = off[0] != 0.0 or off[1] != 0.0 or off[2] != 0.0
    q = np.empty(6)
    buf = np.empty(6)
    for k in range(n):
        for j in range(6):
            q[j] = pose[k, j]
        if off_on:
            x, y, z = _rotate_offset(q[3], q[4], q[5], off[0], off[1], off[2])
            q[0], q[1], q[2] = q[0] + off[0] - x, q[1] + off[1] - y, q[2] + off[2] - z
        # _lengths' operations into the row (a row view per sample costs more than the IK)
        if known_rot:  # _rotation(q[3], q[4], q[5]), as the washout formed it
            r00, r10, r20 = rot[k, 0], rot[k, 1], rot[k, 2]
            r01, r11, r21 = rot[k, 3], rot[k, 4], rot[k, 5]
        else:
            r00, r10, r20, r01, r11, r21 = _rotation(q[3], q[4], q[5])
        for i in range(6):
            legs_cmd[k, i] = _leg(a, b, i, q[0], q[1], q[2] - h, r00, r10, r20, r01, r11, r21)
        inside = True  # within every excursion and the limited stroke: _scale would give 1
        for j in range(6):
            if abs(q[j]) > exc[j] or legs_cmd[k, j] < lo or legs_cmd[k, j] > hi:
                inside = False
        s = 1.0 if inside else _scale(a, b, h, exc, lo, hi, q, grid, tol, ftol, max_iter, buf)
        if s >= 1.0:
            for j in range(6):
                joint[k, j] = q[j]
                legs[k, j] = legs_cmd[k, j]
        else:
            acted[k] = True
            scale[k] = s
            for j in range(6):
                joint[k, j] = min(max(s * q[j], -exc[j]), exc[j])
            _lengths(a, b, h, joint[k, 0], joint[k, 1], joint[k, 2], joint[k, 3], joint[k, 4],
                     joint[k, 5], 1.0, buf)
            for j in range(6):
                legs[k, j] = buf[j]
        for j in range(6):
            head[k, j] = joint[k, j]
        if off_on:
            x, y, z = _rotate_offset(joint[k, 3], joint[k, 4], joint[k, 5], off[0], off[1],
                                     off[2])
            head[k, 0] = joint[k, 0] - off[0] + x
            head[k, 1] = joint[k, 1] - off[1] + y
            head[k, 2] = joint[k, 2] - off[2] + z
    return head, legs, acted, scale, joint, legs_cmd


def platform_stage(base_joints, platform_joints, neutral_height: float, excursion, lo: float,
                   hi: float, head_offset, pose, grid: int = 8, tol: float = 1e-10,
                   rotation=None) -> PlatformStage:
    """Head poses (N, 6) through the platform in one pass: joint-plane pose, safety limiter,
    inverse kinematics, back to the head.

    Equal to the pure chain ``joint_pose`` -> ``limit_pose`` -> ``leg_lengths`` ->
    ``head_pose`` of :mod:`washout.platform` (and to what
    :class:`~washout.realtime.MotionPipeline` does per sample), plus the leg lengths of the
    commanded pose, which the chain gets from ``leg_lengths(joint_pose(pose))``. A pose inside
    every limit costs one IK. Arguments as :func:`limit_pose`, with ``head_offset`` (3,);
    ``rotation`` (N, 6), optional: the entries of :func:`_rotation` of each pose's angles
    (:attr:`CueingKernel.rotation`), which the IK then takes instead of forming them.
    """
    from washout.platform.limits import _FTOL, _MAX_ITER

    q = _array(pose, "pose", 6)
    if not np.all(np.isfinite(q)):
        raise TrajectoryError("pose: expected finite numbers, got NaN or inf")
    if rotation is None:
        rot = np.empty((0, 6))
    else:
        rot = _array(rotation, "rotation", 6)
        if rot.shape[0] != q.shape[0]:
            raise TrajectoryError(f"rotation: expected {q.shape[0]} rows, got {rot.shape[0]}")
    _compiled()
    return PlatformStage(*_platform_stage(
        _joints(base_joints, "base joints"), _joints(platform_joints, "platform joints"),
        float(neutral_height), _vector(excursion, "excursion", 6), float(lo), float(hi),
        _vector(head_offset, "head_offset", 3), q, int(grid), float(tol), float(_FTOL),
        int(_MAX_ITER), rot))


# -- the fused streaming step: guard, washout, limiter, IK ---------------------------------------

def supports(params) -> bool:
    """Whether :class:`CompiledStep` (and the other washout kernels) run this parameter set:
    the classical and improved washout, i.e. ``params.family is None``."""
    return getattr(params, "family", None) is None


#: Layout of :meth:`CompiledStep.step_array`'s output.
OUT_POSE = slice(0, 6)          # limited pose of the head
OUT_LEGS = slice(6, 12)         # actuator lengths, m
OUT_COMMANDED = slice(12, 18)   # the washout's pose before the limiter
OUT_FELT_F = slice(18, 21)      # felt specific force (commanded motion)
OUT_FELT_W = slice(21, 24)      # felt angular velocity (commanded motion)
OUT_LIMITED = 24                # 1.0 when the limiter acted
OUT_OK = 25                     # 1.0 when the input was used as given
OUT_ACC = slice(26, 29)         # platform acceleration, inertial (CueStep.acceleration)
OUT_RATES = slice(29, 32)       # platform Euler-angle rates (CueStep.euler_rates)
OUT_SIZE = 32

# filters, in FilterBank order: trans_acc x3, trans_pos x3, tilt_lp x2, rot_rate x3, rot_ang x3
_F_ACC, _F_POS, _F_LP, _F_RATE, _F_ANG = 0, 3, 6, 8, 11
# float parameters (pf)
(_P_FGAIN, _P_FLIM, _P_RGAIN, _P_RLIM) = (0, 3, 6, 9)
(_P_TILT_STEP, _P_DT, _P_TILT_ON, _P_FUZZY_ON, _P_FUZZY_T, _P_HOLD, _P_FMAX, _P_WMAX, _P_H,
 _P_LO, _P_HI, _P_GRID, _P_TOL, _P_FTOL, _P_MAXIT, _P_OFFSET_ON) = range(12, 28)
_P_OFFSET, _P_EXC, _P_G, _P_TILT_DSTEP, _P_SIZE = 28, 31, 37, 38, 39
# state (st): vehicle attitude, then st[_S_TILT:_S_TILT + _C_EXTRA] the washout body's tilt
# state (its _C_TILT, _C_STARTED, _C_TSTEP), then the last good input and the counters
_S_ATT, _S_TILT, _S_LAST, _S_BAD, _S_NBAD, _S_NLIM, _S_SIZE = 0, 3, 8, 14, 15, 16, 17


@_jit_inline
def _sos_step(coef, z, i0, i1, x):
    """One sample through sections ``i0:i1``: scipy's sosfilt arithmetic (FilterStepper)."""
    for i in range(int(i0), int(i1)):
        y = coef[i, 0] * x + z[i, 0]
        z[i, 0] = coef[i, 1] * x - coef[i, 3] * y + z[i, 1]
        z[i, 1] = coef[i, 2] * x - coef[i, 4] * y
        x = y
    return x


@_jit_inline
def _sos_start(coef, z, i0, i1, x0):
    """Sections ``i0:i1`` at the steady state of input ``x0`` (DiscreteFilter.initial_state)."""
    for i in range(int(i0), int(i1)):
        z[i, 0] = coef[i, 5] * x0
        z[i, 1] = coef[i, 6] * x0


@_jit
def _clip(x, lim):
    return min(max(x, -lim), lim)


@_jit
def _pipeline_step(pf, idx, coef, z, fz, a, b, st, out, scr, f0, f1, f2, w0, w1, w2):
    """One sample of realtime.MotionPipeline.step (guard, WashoutStream, PoseLimiter, IK)."""
    G = pf[_P_G]
    # -- input guard (MotionPipeline._guard)
    if (math.isfinite(f0) and math.isfinite(f1) and math.isfinite(f2) and math.isfinite(w0)
            and math.isfinite(w1) and math.isfinite(w2)):
        st[_S_BAD] = 0.0
        fm, wm = pf[_P_FMAX], pf[_P_WMAX]
        c0, c1, c2 = _clip(f0, fm), _clip(f1, fm), _clip(f2, fm)
        c3, c4, c5 = _clip(w0, wm), _clip(w1, wm), _clip(w2, wm)
        ok = (c0 == f0 and c1 == f1 and c2 == f2 and c3 == w0 and c4 == w1 and c5 == w2)
        if not ok:
            st[_S_NBAD] += 1.0
        f0, f1, f2, w0, w1, w2 = c0, c1, c2, c3, c4, c5
        st[_S_LAST], st[_S_LAST + 1], st[_S_LAST + 2] = f0, f1, f2
        st[_S_LAST + 3], st[_S_LAST + 4], st[_S_LAST + 5] = w0, w1, w2
    else:
        ok = False
        st[_S_BAD] += 1.0
        st[_S_NBAD] += 1.0
        if st[_S_BAD] <= pf[_P_HOLD]:
            L = _S_LAST
            f0, f1, f2 = st[L], st[L + 1], st[L + 2]
            w0, w1, w2 = st[L + 3], st[L + 4], st[L + 5]
        else:
            f0, f1, f2, w0, w1, w2 = 0.0, 0.0, -G, 0.0, 0.0, 0.0

    # -- washout (WashoutStream.step): the batch kernel's body over this one sample
    dt = pf[_P_DT]
    d0, d1, d2 = _attitude_step(st[_S_ATT:_S_ATT + 3], dt, w0, w1, w2)
    scr[0], scr[1], scr[2], scr[3], scr[4], scr[5] = f0, f1, f2, d0, d1, d2
    _cueing_into(pf, idx, coef, fz, scr[0:3].reshape((1, 3)), scr[3:6].reshape((1, 3)), z,
                 st[_S_TILT:_S_TILT + _C_EXTRA], out[12:18].reshape((1, 6)),
                 out[26:29].reshape((1, 3)), out[29:32].reshape((1, 3)),
                 scr[6:8].reshape((1, 2)), out[18:21].reshape((1, 3)),
                 out[21:24].reshape((1, 3)), out[0:0].reshape((0, 6)))
    p0, p1, p2, e0, e1, e2 = out[12], out[13], out[14], out[15], out[16], out[17]

    # -- head pose -> joint-plane pose, limiter (PoseLimiter.step), IK, back to the head
    q = out[0:6]
    q[3], q[4], q[5] = e0, e1, e2
    off_on = pf[_P_OFFSET_ON] != 0.0
    o0, o1, o2 = pf[_P_OFFSET], pf[_P_OFFSET + 1], pf[_P_OFFSET + 2]
    if off_on:
        x, y, zz = _rotate_offset(e0, e1, e2, o0, o1, o2)
        q[0], q[1], q[2] = p0 + o0 - x, p1 + o1 - y, p2 + o2 - zz
    else:
        q[0], q[1], q[2] = p0, p1, p2
    exc = pf[_P_EXC:_P_EXC + 6]
    h = pf[_P_H]
    legs = out[6:12]
    s = _scale(a, b, h, exc, pf[_P_LO], pf[_P_HI], q, int(pf[_P_GRID]), pf[_P_TOL],
               pf[_P_FTOL], int(pf[_P_MAXIT]), legs)
    acted = s < 1.0
    if acted:
        st[_S_NLIM] += 1.0
        for j in range(6):
            q[j] = min(max(s * q[j], -exc[j]), exc[j])
    _lengths(a, b, h, q[0], q[1], q[2], q[3], q[4], q[5], 1.0, legs)
    if off_on:
        x, y, zz = _rotate_offset(q[3], q[4], q[5], o0, o1, o2)
        q[0], q[1], q[2] = q[0] - o0 + x, q[1] - o1 + y, q[2] - o2 + zz
    out[OUT_LIMITED] = 1.0 if acted else 0.0
    out[OUT_OK] = 1.0 if ok else 0.0


#: Header of the one float buffer a CompiledStep keeps its arrays in: where each starts.
(_H_PF, _H_IDX, _H_COEF, _H_Z, _H_FZ, _H_NFZ, _H_A, _H_B, _H_ST, _H_OUT, _H_NSEC, _H_SCR,
 _H_SIZE) = range(13)


@_jit
def _pipeline_views(buf):
    """The arrays of a CompiledStep, as views of its one buffer: one array crosses from Python
    to the compiled code per call, which is what makes a call cost about a microsecond."""
    S = int(buf[_H_NSEC])
    nfz = int(buf[_H_NFZ])
    o = int(buf[_H_PF])
    pf = buf[o:o + _P_SIZE]
    o = int(buf[_H_IDX])
    idx = buf[o:o + 15]
    o = int(buf[_H_COEF])
    coef = buf[o:o + 7 * S].reshape((S, 7))
    o = int(buf[_H_Z])
    z = buf[o:o + 2 * S].reshape((S, 2))
    o = int(buf[_H_FZ])
    fz = buf[o:o + 2 * nfz].reshape((2, nfz))
    o = int(buf[_H_A])
    a = buf[o:o + 18].reshape((6, 3))
    o = int(buf[_H_B])
    b = buf[o:o + 18].reshape((6, 3))
    o = int(buf[_H_ST])
    st = buf[o:o + _S_SIZE]
    o = int(buf[_H_OUT])
    out = buf[o:o + OUT_SIZE]
    o = int(buf[_H_SCR])
    scr = buf[o:o + 8]
    return pf, idx, coef, z, fz, a, b, st, out, scr


@_jit
def _pipeline_tuple(buf, f0, f1, f2, w0, w1, w2):
    pf, idx, coef, z, fz, a, b, st, o, scr = _pipeline_views(buf)
    _pipeline_step(pf, idx, coef, z, fz, a, b, st, o, scr, f0, f1, f2, w0, w1, w2)
    return ((o[0], o[1], o[2], o[3], o[4], o[5]), (o[6], o[7], o[8], o[9], o[10], o[11]),
            (o[12], o[13], o[14], o[15], o[16], o[17]), o[24] != 0.0, o[25] != 0.0,
            (o[18], o[19], o[20]), (o[21], o[22], o[23]))


@_jit
def _pipeline_rows(buf, X, out):
    """The step over the rows of ``X`` (n, 6: fx fy fz wx wy wz) in one compiled call, each
    output vector into ``out[i]`` (:meth:`CompiledStep.step_rows`)."""
    pf, idx, coef, z, fz, a, b, st, o, scr = _pipeline_views(buf)
    for i in range(X.shape[0]):
        _pipeline_step(pf, idx, coef, z, fz, a, b, st, o, scr, X[i, 0], X[i, 1], X[i, 2],
                       X[i, 3], X[i, 4], X[i, 5])
        for j in range(o.shape[0]):
            out[i, j] = o[j]


def _washout_arrays(params, dt: float):
    """The washout part of the kernels' arrays: ``coef`` (S, 7) rows ``b0 b1 b2 a1 a2`` and the
    unit steady state of every section of :class:`~washout.cueing.FilterBank` (filter ``i``
    spans rows ``idx[i]:idx[i + 1]``, offsets held as floats like everything else), the float
    parameters ``pf`` and the fuzzy table ``fz``."""
    from washout.conventions import G
    from washout.cueing import _check_design, _section_rows, _unit_rows, tilt_steps

    # FilterBank.design's sections and DiscreteFilter.initial_state(1.0), without building
    # the filter objects (the same numbers: design_sections is what FilterBank.design wraps,
    # and _unit_rows is the steady state's arithmetic over floats; tested equal), gathered
    # as Python floats into one array (a tenth of the small numpy operations)
    _check_design(params)
    s = _section_rows(params, dt)
    rows, ends, end = [], [0.0], 0
    for key in ("trans_acc", "trans_pos", "tilt_lp", "rot_rate", "rot_ang"):
        for x in s[key]:
            xl = [[float(v) for v in r] for r in x]
            for r, (z0, z1) in zip(xl, _unit_rows(xl), strict=True):
                rows.append([r[0], r[1], r[2], r[4], r[5], z0, z1])
            end += len(xl)
            ends.append(float(end))
    coef = np.array(rows, dtype=np.float64).reshape(-1, 7)
    idx = np.array(ends)
    pf = [0.0] * _P_SIZE
    pf[_P_FGAIN:_P_FGAIN + 3] = params.force_gain
    pf[_P_FLIM:_P_FLIM + 3] = params.force_limit
    pf[_P_RGAIN:_P_RGAIN + 3] = params.rate_gain
    pf[_P_RLIM:_P_RLIM + 3] = params.rate_limit
    pf[_P_TILT_STEP], pf[_P_TILT_DSTEP] = tilt_steps(params.tilt, dt)
    pf[_P_DT] = dt
    pf[_P_TILT_ON] = float(params.tilt.enabled)
    pf[_P_G] = G
    if params.fuzzy is not None:
        t, c, k = fuzzy_arrays(params.fuzzy)
        pf[_P_FUZZY_ON], pf[_P_FUZZY_T] = 1.0, t
        fz = np.ascontiguousarray(np.stack([c, k]))
    else:
        fz = np.zeros((2, 2))
    return coef, idx, np.array(pf, dtype=np.float64), fz


class StepOutput(NamedTuple):
    """One real-time sample, of :class:`CompiledStep` and of
    :class:`washout.realtime.MotionPipeline` (``PipelineOutput``) alike.

    Attributes
    ----------
    pose : the limited (and enveloped) pose of the occupant's head (x, y, z m; roll, pitch,
        yaw rad).
    legs : the six actuator commands, m: the envelope's (the lengths of ``pose`` unless its
        actuator stage is limiting), or without the envelope those of the limited pose.
    commanded : the washout's pose before the limiter.
    limited : True when the limiter pulled the pose back or the envelope acted.
    input_ok : False when this sample's input was replaced (non-finite) or clipped.
    felt_specific_force, felt_angular_velocity : what the occupant feels (commanded motion).
    """

    pose: tuple
    legs: tuple
    commanded: tuple
    limited: bool
    input_ok: bool
    felt_specific_force: tuple
    felt_angular_velocity: tuple


class CompiledStep:
    """:meth:`washout.realtime.MotionPipeline.step` as one compiled call per sample.

    Input guard (non-finite samples held, then rest; clipping), streaming washout
    (:class:`~washout.cueing.WashoutStream`: attitude, scaling, fuzzy gain, tilt with its rate
    limit, rotational and translational filters, felt motion), head -> joint-plane pose, the
    safety limiter (:class:`~washout.platform.PoseLimiter`), inverse kinematics and back to the
    head pose, with the same float operations in the same order, so the outputs agree to
    rounding (tested to 1e-12). The state lives in float arrays owned by this object.

    Parameters
    ----------
    params : WashoutParams
        Classical or improved washout (:func:`supports`); must be Hurwitz-stable.
    platform : StewartPlatform
    dt : float
        Loop period, s.
    initial_attitude : 3 floats
        Vehicle attitude the Euler-rate integration starts from (MotionPipeline: level).
    hold_time, max_specific_force, max_rate
        The input guard, as :class:`~washout.realtime.MotionPipeline`.
    margin, grid, tol
        The limiter, as :class:`~washout.platform.PoseLimiter`.

    Methods
    -------
    step(f, w) -> StepOutput
        Advance one sample with vehicle specific force ``f`` and body rates ``w`` (3 each).
    step_array(f, w) -> ndarray (OUT_SIZE,)
        The same, as one new float array laid out by the ``OUT_*`` slices (also gives the
        platform acceleration and Euler rates, ``OUT_ACC`` and ``OUT_RATES``).

    Raises
    ------
    ParameterError
        For a parameter set of another cueing family (``params.family`` set), a bad ``dt`` or
        guard setting; UnstableParametersError for unstable filters.

    Examples
    --------
    >>> from washout.params import preset
    >>> from washout.platform import platform_preset
    >>> step = CompiledStep(preset("utias"), platform_preset("research"), dt=0.001)
    >>> out = step.step((0.5, 0.0, -9.80665), (0.0, 0.0, 0.0))
    >>> len(out.legs), out.input_ok, out.limited
    (6, True, False)
    """

    def __init__(self, params, platform, dt: float, initial_attitude=(0.0, 0.0, 0.0), *,
                 hold_time: float = 0.1, max_specific_force: float | None = None,
                 max_rate: float = 5.0, margin: float | None = None, grid: int = 8,
                 tol: float = 1e-10):
        from washout._validate import number
        from washout.conventions import G
        from washout.errors import ParameterError
        from washout.platform.limits import _FTOL, _MAX_ITER, DEFAULT_MARGIN, _check_limiter_args
        from washout.stability import require_stable

        if not supports(params):
            raise ParameterError(
                f"CompiledStep: expected the classical or improved washout (params.family None),"
                f" got the {type(params.family).__name__} family; use MotionPipeline")
        if not (math.isfinite(dt) and dt > 0):
            raise ParameterError(f"dt: expected a period > 0 s, got {dt!r}")
        require_stable(params)
        dt = float(dt)
        hold = number(hold_time, "hold_time", nonneg=True, allow_inf=True)
        fmax = number(5 * G if max_specific_force is None else max_specific_force,
                      "max_specific_force", positive=True)
        wmax = number(max_rate, "max_rate", positive=True)
        m, grid, tol = _check_limiter_args(platform, DEFAULT_MARGIN if margin is None
                                           else margin, grid, tol)
        self.params, self.platform, self.dt = params, platform, dt

        coef, idx, pf, fz = _washout_arrays(params, dt)
        pf[_P_HOLD] = math.inf if math.isinf(hold) else float(int(round(hold / dt)))
        pf[_P_FMAX], pf[_P_WMAX] = fmax, wmax
        pa = platform_arrays(platform, m)
        pf[_P_H], pf[_P_LO], pf[_P_HI] = pa.neutral_height, pa.lo, pa.hi
        pf[_P_GRID], pf[_P_TOL], pf[_P_FTOL], pf[_P_MAXIT] = grid, tol, _FTOL, _MAX_ITER
        pf[_P_OFFSET_ON] = float(any(platform.head_offset))
        pf[_P_OFFSET:_P_OFFSET + 3] = pa.head_offset
        pf[_P_EXC:_P_EXC + 6] = pa.excursion

        st = np.zeros(_S_SIZE)
        st[_S_ATT:_S_ATT + 3] = _vector(initial_attitude, "initial attitude", 3)
        st[_S_LAST + 2] = -G  # the last good sample starts as rest
        parts = [(_H_PF, pf), (_H_IDX, idx), (_H_COEF, coef),
                 (_H_Z, np.zeros((coef.shape[0], 2))), (_H_FZ, fz), (_H_A, pa.base_joints),
                 (_H_B, pa.platform_joints), (_H_ST, st), (_H_OUT, np.zeros(OUT_SIZE)),
                 (_H_SCR, np.zeros(8))]
        buf = np.zeros(_H_SIZE + sum(arr.size for _, arr in parts))
        o = _H_SIZE
        for h, arr in parts:
            buf[h] = o
            buf[o:o + arr.size] = arr.ravel()
            o += arr.size
        buf[_H_NFZ], buf[_H_NSEC] = fz.shape[1], coef.shape[0]
        self._buf = buf
        self._st = buf[int(buf[_H_ST]):int(buf[_H_ST]) + _S_SIZE]
        out = buf[int(buf[_H_OUT]):int(buf[_H_OUT]) + OUT_SIZE]
        _compiled()
        kern = _pipeline_tuple
        make = StepOutput._make

        def step_array(f, w) -> np.ndarray:
            """Advance one sample; the output vector (OUT_SIZE,), a copy (layout: OUT_*)."""
            try:
                f0, f1, f2 = f
                w0, w1, w2 = w
                f0, f1, f2, w0, w1, w2 = (float(f0), float(f1), float(f2), float(w0),
                                          float(w1), float(w2))
            except (TypeError, ValueError):
                f0, f1, f2, w0, w1, w2 = _as_six(f, w)
            kern(buf, f0, f1, f2, w0, w1, w2)
            return out.copy()

        def step(f, w) -> StepOutput:
            """Advance one sample with vehicle specific force ``f`` and body rates ``w``."""
            try:
                f0, f1, f2 = f
                w0, w1, w2 = w
                f0, f1, f2, w0, w1, w2 = (float(f0), float(f1), float(f2), float(w0),
                                          float(w1), float(w2))
            except (TypeError, ValueError):
                f0, f1, f2, w0, w1, w2 = _as_six(f, w)
            return make(kern(buf, f0, f1, f2, w0, w1, w2))

        self.step_array = step_array
        self.step = step

    def step_rows(self, X) -> np.ndarray:
        """:meth:`step` over the rows of ``X`` (n, 6: ``fx fy fz wx wy wz``), in order, in
        one compiled call: the output vectors (n, OUT_SIZE) (layout: OUT_*; equal to n calls
        of :meth:`step_array`, tested)."""
        X = np.ascontiguousarray(np.asarray(X, dtype=np.float64).reshape(-1, 6))
        out = np.empty((X.shape[0], OUT_SIZE))
        _pipeline_rows(self._buf, _writable(X), out)
        return out

    @property
    def n_bad_input(self) -> int:
        """Samples whose input was replaced or clipped (MotionPipeline.n_bad_input)."""
        return int(self._st[_S_NBAD])

    @property
    def n_limited(self) -> int:
        """Samples where the limiter acted (MotionPipeline.n_limited)."""
        return int(self._st[_S_NLIM])


def _as_six(f, w):
    """MotionPipeline._guard's reading of odd input: six floats, or NaN (a dropped sample)."""
    try:
        vals = [float(v) for v in f] + [float(v) for v in w]
    except (TypeError, ValueError):
        vals = []
    return tuple(vals) if len(vals) == 6 else (math.nan,) * 6


# -- the fused batch cueing stage ------------------------------------------------------------------

#: Extra entries of a :class:`CueingKernel` state after the filter states: the tilt angles
#: (roll, pitch) of the last sample, 1.0 once the first sample has set the steady state, and
#: the tilt limiter's last steps (roll, pitch).
_C_TILT, _C_STARTED, _C_TSTEP, _C_EXTRA = 0, 2, 3, 5
assert _S_TILT + _C_EXTRA == _S_LAST  # the step's state holds the body's tilt state


@_jit
def _cueing_run(pf, idx, coef, fz, f, vr, z, ts, rot):
    """:func:`washout.cueing.run` over samples ``f``, ``vr`` (vehicle Euler rates), from
    filter states ``z`` (S, 2) and tilt state ``ts`` (3,), both updated in place; ``rot`` as
    :func:`_cueing_into`'s."""
    n = f.shape[0]
    pose = np.empty((n, 6))
    accel = np.empty((n, 3))
    rates = np.empty((n, 3))
    tilt = np.empty((n, 2))
    felt_f = np.empty((n, 3))
    felt_w = np.empty((n, 3))
    _cueing_into(pf, idx, coef, fz, f, vr, z, ts, pose, accel, rates, tilt, felt_f, felt_w,
                 rot)
    return pose, accel, rates, tilt, felt_f, felt_w


@_jit
def _cueing_into(pf, idx, coef, fz, f, vr, z, ts, pose, accel, rates, tilt, felt_f, felt_w,
                 rot):
    """The washout's one per-sample body (the batch kernels and the streaming step run it):
    samples ``f``, ``vr`` into the output arrays, states ``z``, ``ts`` updated in place.
    ``rot`` (n, 6), unless it has no rows: the entries ``R00 R10 R20 R01 R11 R21`` of the
    pose's rotation, the ones :func:`_rotation` gives and the leg lengths need (the same
    formulas, so the IK of the fused fitness pass need not evaluate them again)."""
    keep_rot = rot.shape[0] != 0
    n = f.shape[0]
    G = pf[_P_G]
    dt = pf[_P_DT]
    m, q = pf[_P_TILT_STEP], pf[_P_TILT_DSTEP]
    tilt_on = pf[_P_TILT_ON] != 0.0
    fuzzy_on = pf[_P_FUZZY_ON] != 0.0
    T = pf[_P_FUZZY_T]
    for k in range(n):
        # scale_forces, scale_rates
        s0, s1, s2 = (f[k, 0] - 0.0) * pf[_P_FGAIN], (f[k, 1] - 0.0) * pf[_P_FGAIN + 1], \
            (f[k, 2] - (-G)) * pf[_P_FGAIN + 2]
        if fuzzy_on:
            s0 = _fuzzy_gain1(s0, T, fz) * s0
            s1 = _fuzzy_gain1(s1, T, fz) * s1
            s2 = _fuzzy_gain1(s2, T, fz) * s2
        s0, s1 = _clip(s0, pf[_P_FLIM]), _clip(s1, pf[_P_FLIM + 1])
        s2 = _clip(s2, pf[_P_FLIM + 2])
        v0 = _clip(vr[k, 0] * pf[_P_RGAIN], pf[_P_RLIM])
        v1 = _clip(vr[k, 1] * pf[_P_RGAIN + 1], pf[_P_RLIM + 1])
        v2 = _clip(vr[k, 2] * pf[_P_RGAIN + 2], pf[_P_RLIM + 2])
        first = ts[_C_STARTED] == 0.0
        if first:
            _sos_start(coef, z, idx[_F_LP], idx[_F_LP + 1], s0)
            _sos_start(coef, z, idx[_F_LP + 1], idx[_F_LP + 2], s1)
            ws = (v0, v1, v2)
            for i in range(3):
                _sos_start(coef, z, idx[_F_RATE + i], idx[_F_RATE + i + 1], ws[i])
                _sos_start(coef, z, idx[_F_ANG + i], idx[_F_ANG + i + 1], ws[i])
        # tilt coordination, then its rate limit (rate_limit from the first command)
        if tilt_on:
            lx = _sos_step(coef, z, idx[_F_LP], idx[_F_LP + 1], s0)
            ly = _sos_step(coef, z, idx[_F_LP + 1], idx[_F_LP + 2], s1)
            roll_c = -math.asin(min(max(ly / G, -1.0), 1.0))
            pitch_c = math.asin(min(max(lx / G, -1.0), 1.0))
        else:
            roll_c, pitch_c = 0.0, 0.0
        if first:
            t0, t1, tr0, tr1 = roll_c, pitch_c, 0.0, 0.0
            ts[_C_TSTEP], ts[_C_TSTEP + 1] = 0.0, 0.0
        else:
            p0, p1 = ts[_C_TILT], ts[_C_TILT + 1]
            t0, ts[_C_TSTEP] = _limit_step(p0, ts[_C_TSTEP], roll_c, m, q)
            t1, ts[_C_TSTEP + 1] = _limit_step(p1, ts[_C_TSTEP + 1], pitch_c, m, q)
            tr0, tr1 = (t0 - p0) / dt, (t1 - p1) / dt
        ts[_C_TILT], ts[_C_TILT + 1] = t0, t1
        # rotational channel
        r0 = _sos_step(coef, z, idx[_F_RATE], idx[_F_RATE + 1], v0)
        r1 = _sos_step(coef, z, idx[_F_RATE + 1], idx[_F_RATE + 2], v1)
        r2 = _sos_step(coef, z, idx[_F_RATE + 2], idx[_F_RATE + 3], v2)
        e0 = _sos_step(coef, z, idx[_F_ANG], idx[_F_ANG + 1], v0) + t0
        e1 = _sos_step(coef, z, idx[_F_ANG + 1], idx[_F_ANG + 2], v1) + t1
        e2 = _sos_step(coef, z, idx[_F_ANG + 2], idx[_F_ANG + 3], v2)
        dr, dp, dy = r0 + tr0, r1 + tr1, r2
        # to the inertial frame, gravity added back (summed in WashoutStream's order, so the
        # batch and streaming kernels are bit-identical twins)
        cr, sr = math.cos(e0), math.sin(e0)
        cp, sp = math.cos(e1), math.sin(e1)
        cy, sy = math.cos(e2), math.sin(e2)
        R00, R01, R02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
        R10, R11, R12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
        R20, R21, R22 = -sp, cp * sr, cp * cr
        if keep_rot:
            rot[k, 0], rot[k, 1], rot[k, 2] = R00, R10, R20
            rot[k, 3], rot[k, 4], rot[k, 5] = R01, R11, R21
        u0, u1, u2 = s0, s1, s2 - G
        ai0 = R00 * u0 + R01 * u1 + R02 * u2
        ai1 = R10 * u0 + R11 * u1 + R12 * u2
        ai2 = R20 * u0 + R21 * u1 + R22 * u2 + G
        if first:
            ai = (ai0, ai1, ai2)
            for i in range(3):
                _sos_start(coef, z, idx[_F_ACC + i], idx[_F_ACC + i + 1], ai[i])
                _sos_start(coef, z, idx[_F_POS + i], idx[_F_POS + i + 1], ai[i])
            ts[_C_STARTED] = 1.0
        acc0 = _sos_step(coef, z, idx[_F_ACC], idx[_F_ACC + 1], ai0)
        acc1 = _sos_step(coef, z, idx[_F_ACC + 1], idx[_F_ACC + 2], ai1)
        acc2 = _sos_step(coef, z, idx[_F_ACC + 2], idx[_F_ACC + 3], ai2)
        pose[k, 0] = _sos_step(coef, z, idx[_F_POS], idx[_F_POS + 1], ai0)
        pose[k, 1] = _sos_step(coef, z, idx[_F_POS + 1], idx[_F_POS + 2], ai1)
        pose[k, 2] = _sos_step(coef, z, idx[_F_POS + 2], idx[_F_POS + 3], ai2)
        pose[k, 3], pose[k, 4], pose[k, 5] = e0, e1, e2
        accel[k, 0], accel[k, 1], accel[k, 2] = acc0, acc1, acc2
        rates[k, 0], rates[k, 1], rates[k, 2] = dr, dp, dy
        tilt[k, 0], tilt[k, 1] = t0, t1
        # felt in the simulator: R^T (a - g), body rates from the Euler rates
        g0, g1, g2 = acc0 - 0.0, acc1 - 0.0, acc2 - G
        felt_f[k, 0] = R00 * g0 + R10 * g1 + R20 * g2
        felt_f[k, 1] = R01 * g0 + R11 * g1 + R21 * g2
        felt_f[k, 2] = R02 * g0 + R12 * g1 + R22 * g2
        felt_w[k, 0] = dr - dy * sp
        felt_w[k, 1] = dp * cr + dy * sr * cp
        felt_w[k, 2] = -dp * sr + dy * cr * cp


class CueingArrays(NamedTuple):
    """Output of :meth:`CueingKernel.run`: the arrays of :class:`washout.cueing.CueingResult`
    (without ``t``), each (N, k)."""

    pose: np.ndarray
    acceleration: np.ndarray
    euler_rates: np.ndarray
    tilt: np.ndarray
    felt_specific_force: np.ndarray
    felt_angular_velocity: np.ndarray


class CueingKernel:
    """The classical / improved washout of :func:`washout.cueing.run` in one compiled pass
    over the samples, with explicit state so that chunked runs equal one run.

    Per sample: scaling, fuzzy gain and clip of the specific force, scaling and clip of the
    vehicle's Euler rates, tilt low-pass, asin and rate (and acceleration) limit, the rotational and
    translational filters (every second-order section of :class:`~washout.cueing.FilterBank`),
    the rotation to the inertial frame and the felt specific force and angular velocity (the
    commanded motion, as in :class:`~washout.cueing.CueingResult`). The first sample ever run
    sets every filter's steady state and the rate limiter's start, as :func:`~washout.cueing.run`
    does; the state returned by :meth:`run` continues from the last sample.

    The arithmetic is :class:`~washout.cueing.WashoutStream`'s, operation for operation, so the
    output equals the streaming washout (and :class:`CompiledStep`'s commanded pose) exactly.
    It equals :func:`~washout.cueing.run` to rounding: there the rotation to the inertial frame
    is numpy's ``einsum``, whose order of addition depends on memory layout, and a last-bit
    difference in a filter input grows through the translational sections, whose poles sit
    near z = 1 (about 1e-12 m/s^2 at 1 kHz, far less at 100 Hz).

    Parameters
    ----------
    params : WashoutParams
        Classical or improved washout (:func:`supports`).
    dt : float
        Sample interval, s.

    Examples
    --------
    >>> import numpy as np
    >>> from washout.params import preset
    >>> k = CueingKernel(preset("improved"), 0.01)
    >>> f = np.tile([0.5, 0.0, -9.80665], (300, 1))
    >>> out, state = k.run(f, np.zeros((300, 3)))
    >>> out.pose.shape, state.shape == k.initial_state().shape
    ((300, 6), True)
    """

    def __init__(self, params, dt: float):
        from washout._validate import number
        from washout.errors import ParameterError

        if not supports(params):
            raise ParameterError(
                f"CueingKernel: expected the classical or improved washout (params.family None),"
                f" got the {type(params.family).__name__} family; use washout.cueing.run")
        self.params = params
        self.dt = number(dt, "dt", positive=True)
        self._coef, self._idx, self._pf, self._fz = _washout_arrays(params, self.dt)
        self.n_sections = int(self._coef.shape[0])

    def initial_state(self) -> np.ndarray:
        """The state before the first sample: ``2 * n_sections + 5`` floats, all zero."""
        return np.zeros(2 * self.n_sections + _C_EXTRA)

    def run(self, specific_force, vehicle_rates, state=None) -> tuple[CueingArrays, np.ndarray]:
        """Run samples ``specific_force`` (N, 3) with the vehicle's Euler rates (N, 3)
        (:func:`vehicle_euler_rates`) from ``state`` (None: :meth:`initial_state`).

        Returns the arrays and the state after the last sample (a new array).
        """
        f = _array(specific_force, "specific force", 3)
        vr = _array(vehicle_rates, "vehicle Euler rates", 3)
        if f.shape != vr.shape:
            raise TrajectoryError(f"vehicle Euler rates: expected shape {f.shape} (as the "
                                  f"specific force), got {vr.shape}")
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(vr))):
            raise TrajectoryError("cueing input: expected finite samples, got NaN or inf")
        st = self.initial_state() if state is None else np.array(state, dtype=np.float64)
        if st.shape != (2 * self.n_sections + _C_EXTRA,):
            raise TrajectoryError(f"cueing state: expected shape "
                                  f"{(2 * self.n_sections + _C_EXTRA,)}, got {st.shape}")
        z = st[:2 * self.n_sections].reshape(self.n_sections, 2)
        ts = st[2 * self.n_sections:]
        _compiled()
        #: the rotation entries of the last run's poses (N, 6): ``_rotation``'s of each pose's
        #: angles, which the platform stage's IK takes instead of forming them again; one
        #: buffer reused while the chunks keep their length (each run overwrites the last
        #: run's: a consumer takes them before the next run)
        if getattr(self, "rotation", None) is None or self.rotation.shape[0] != f.shape[0]:
            self.rotation = np.empty((f.shape[0], 6))
        out = _cueing_run(self._pf, self._idx, self._coef, self._fz, f, vr, z, ts,
                          self.rotation)
        return CueingArrays(*out), st


def run_cueing(params, trajectory, *, vehicle_rates=None):
    """Compiled :func:`washout.cueing.run`: a :class:`~washout.cueing.CueingResult` (one pass,
    vehicle rates from :func:`vehicle_euler_rates` unless given)."""
    from washout.cueing import CueingResult

    if vehicle_rates is None:
        vehicle_rates = vehicle_euler_rates(trajectory.angular_velocity, trajectory.dt,
                                            trajectory.initial_attitude)
    out, _ = CueingKernel(params, trajectory.dt).run(trajectory.specific_force, vehicle_rates)
    return CueingResult(trajectory.t, *out)


# -- the fused fitness pass: cueing, joint pose, IK, utilisation, perception, fitness sums --

@_jit
def _fitness_pass(pf, idx, coef, fz, f, vr, z, ts, pose, accel, rates, tilt, ff, fw, X, q, L,
                  rot, a, b, h, off, dt, lim, exc, vel, acc, hq, hL, mx, margin, bad,
                  pc, pidx, punit, zp, Y, ref, ref_felt, rest, width,
                  f_a0, f_b0, f_s, f_first, f_last, f_prev):
    """One candidate's fitness stages over a whole trajectory in one compiled call, each stage
    the chunk kernel the stage-by-stage run calls, over preallocated work arrays.

    :func:`_cueing_into` (pose, acceleration, rates, tilt, the felt specific force ``ff`` and
    angular velocity ``fw``, gathered into the columns of ``X`` (n, 6): C-contiguous
    arguments, so the cached washout kernel serves here too); the joint-plane pose ``q``
    (``off`` the head offset) and its leg lengths ``L``; the utilisation maxima
    (:func:`washout._utilkernel._update`); the vestibular filters of ``X`` into ``Y``
    (:func:`washout._sosbank._bank_columns`, coefficients ``pc`` (S, 5), channel ``c`` rows
    ``pidx[c]:pidx[c + 1]``, started at ``punit`` (S, 2) times the first sample, as
    :class:`washout.pipeline._Perceiver` starts them); the fitness sums
    (:func:`washout._judgekernel._fitness_chunk`). Every state and sum starts fresh (zeros)
    and is updated in place. Returns ``(nh, has_prev)``.

    Its on-disk cache is dropped when one of the modules of the chunk kernels it calls
    (``_utilkernel.py``, ``_sosbank.py``, ``_judgekernel.py``) changes (:func:`njit_cached`).
    """
    _cueing_into(pf, idx, coef, fz, f, vr, z, ts, pose, accel, rates, tilt, ff, fw, rot)
    n = f.shape[0]
    off_on = off[0] != 0.0 or off[1] != 0.0 or off[2] != 0.0
    for k in range(n):
        e0, e1, e2 = pose[k, 3], pose[k, 4], pose[k, 5]
        x, y, zz = pose[k, 0], pose[k, 1], pose[k, 2]
        if off_on:
            ox, oy, oz = _rotate_offset(e0, e1, e2, off[0], off[1], off[2])
            x, y, zz = x + off[0] - ox, y + off[1] - oy, zz + off[2] - oz
        q[k, 0], q[k, 1], q[k, 2], q[k, 3], q[k, 4], q[k, 5] = x, y, zz, e0, e1, e2
        X[k, 0], X[k, 1], X[k, 2], X[k, 3], X[k, 4], X[k, 5] = (ff[k, 0], ff[k, 1], ff[k, 2],
                                                                fw[k, 0], fw[k, 1], fw[k, 2])
        # _rotation(e0, e1, e2), as the washout formed it
        r00, r10, r20, r01, r11, r21 = rot[k, 0], rot[k, 1], rot[k, 2], rot[k, 3], rot[k, 4], \
            rot[k, 5]
        for i in range(6):  # _lengths' operations, into the row (no view per sample)
            L[k, i] = _leg(a, b, i, x, y, zz - h, r00, r10, r20, r01, r11, r21)
    nh = _util_update(q, L, hq, hL, 0, dt, lim, exc, vel, acc, mx, margin, bad, False)
    for c in range(6):
        for s in range(pidx[c], pidx[c + 1]):
            zp[s, 0] = punit[s, 0] * X[0, c]
            zp[s, 1] = punit[s, 1] * X[0, c]
    _bank_columns(X, pc, pidx, zp, Y)
    has_prev = _fitness_chunk(ref, ref_felt, Y, pose, rest, width, dt,
                              f_a0, f_b0, f_s, f_first, f_last, f_prev, 0)
    return nh, has_prev


class FitnessKernel:
    """:func:`washout.pipeline.evaluate`'s stages (cueing, joint pose, IK, utilisation of the
    commanded motion, felt motion, perception, fitness sums) in one compiled call per
    candidate, on one prepared trajectory and platform.

    The constant arrays (platform, vestibular filters, reference) and the work arrays of the
    cueing are made once; :meth:`sums` then fills a candidate's accumulator states, from which
    :mod:`washout.pipeline` forms the terms and constraints as for any run. The per-sample
    bodies are those of the separate kernels (:func:`_cueing_into`,
    :func:`washout._utilkernel._util_sample`, :func:`washout._judgekernel._fitness_sample`),
    so the sums equal theirs exactly (tested).

    Parameters
    ----------
    specific_force, vehicle_rates : (N, 3)
        The trajectory's specific force and the vehicle's Euler rates.
    reference, felt_reference : (N, 6)
        Perceived in the vehicle, and its dead-zoned deviation from rest.
    rest, width : (6,)
        The perceived signals at rest and the dead-zone widths.
    perception_sos : list of (n_sections, 6) arrays
        The six vestibular channels' sections (``fx fy fz wx wy wz``).
    platform : StewartPlatform
    dt : float
    """

    def __init__(self, specific_force, vehicle_rates, reference, felt_reference, rest, width,
                 perception_sos, platform, dt: float):
        from washout.cueing import _unit_state

        self.f = _array(specific_force, "specific force", 3)
        self.vr = _array(vehicle_rates, "vehicle Euler rates", 3)
        self.ref = _array(reference, "reference", 6)
        self.ref_felt = _array(felt_reference, "felt reference", 6)
        n = self.f.shape[0]
        if not (self.vr.shape[0] == self.ref.shape[0] == self.ref_felt.shape[0] == n) or n < 2:
            raise TrajectoryError(f"fitness kernel: expected arrays of the same length >= 2, "
                                  f"got {n}, {self.vr.shape[0]}, {self.ref.shape[0]}")
        if not (np.all(np.isfinite(self.f)) and np.all(np.isfinite(self.vr))):
            raise TrajectoryError("cueing input: expected finite samples, got NaN or inf")
        self.rest = _vector(rest, "rest", 6)
        self.width = _vector(width, "width", 6)
        sos = [np.asarray(s, dtype=np.float64) for s in perception_sos]
        if len(sos) != 6:
            raise TrajectoryError(f"perception: expected 6 channels, got {len(sos)}")
        from washout import _sosbank

        self.pc, self.pidx = _sosbank.coefficients(sos)
        self.punit = np.ascontiguousarray(np.concatenate([_unit_state(s) for s in sos]))
        pa = platform_arrays(platform)
        self.a, self.b, self.h = pa.base_joints, pa.platform_joints, pa.neutral_height
        self.off = pa.head_offset
        self.dt = float(dt)
        P = platform
        self.lim = np.array([P.leg_min, P.leg_max, P.leg_mid, P.leg_velocity_max,
                             P.leg_acceleration_max])
        self.exc = np.array(P.excursion, dtype=np.float64)
        self.vel = np.array(P.velocity, dtype=np.float64)
        self.acc = np.array(P.acceleration, dtype=np.float64)
        # pose, acceleration, rates, tilt, felt f and w, both (X), joint pose, legs, rotation
        self._work = tuple(np.empty((n, k)) for k in (6, 3, 3, 2, 3, 3, 6, 6, 6, 6))
        self._Y = np.empty((n, 6))
        _compiled()

    def sums(self, params) -> tuple[dict, dict]:
        """One candidate (classical or improved washout, stable): ``(util, judge)``, the
        utilisation accumulator's arrays ``hq hL nh mx margin bad`` and the fitness sums
        (:func:`washout._judgekernel.new_state`'s keys), after the whole trajectory."""
        from washout import _judgekernel

        coef, idx, pf, fz = _washout_arrays(params, self.dt)
        S = coef.shape[0]
        z = np.zeros((S, 2))
        ts = np.zeros(_C_EXTRA)
        u = {"hq": np.zeros((2, 6)), "hL": np.zeros((2, 6)), "mx": np.zeros((6, 6)),
             "margin": np.array([np.inf]), "bad": np.zeros(2, dtype=np.int64)}
        j = _judgekernel.new_state()
        zp = np.zeros((self.pc.shape[0], 2))
        u["nh"], j["has_prev"] = _fitness_pass(
            pf, idx, coef, fz, self.f, self.vr, z, ts, *self._work,
            self.a, self.b, self.h, self.off, self.dt, self.lim, self.exc, self.vel, self.acc,
            u["hq"], u["hL"], u["mx"], u["margin"], u["bad"],
            self.pc, self.pidx, self.punit, zp, self._Y, self.ref, self.ref_felt, self.rest,
            self.width, j["f_a0"], j["f_b0"], j["f_s"], j["f_first"], j["f_last"], j["f_prev"])
        j["n"] = self.f.shape[0]
        return u, j
