"""Coordinated adaptive washout: the classical structure with gains adapted online by steepest
descent on a cost of specific-force error plus platform position and velocity penalties.

Sources
-------
- Parrish, Dieudonne, Bowles & Martin, "Coordinated adaptive washout for motion simulators",
  J. Aircraft 12(1), 1975: translational washout and tilt coordination whose gains are
  adjusted in real time by steepest descent on an instantaneous cost of the specific-force
  error between vehicle and simulator and of the simulator's displacement and velocity.
- Nahon & Reid, "Simulator motion-drive algorithms: a designer's perspective", J. Guidance
  13(2), 1990: the same ("adaptive") algorithm compared with the classical and optimal ones,
  its cost per channel ``J = 1/2 (f_A - f_S)^2 + 1/2 W x_dot_S^2 + 1/2 b x_S^2`` and the
  gradient law ``p_dot = -G dJ/dp``.
- The paper's reference [3], Yang, Huang & Han, "Adaptive washout algorithm based on the
  parallel mechanism motion range", Systems Engineering and Electronics 32(12), 2010: we could
  read only its citation (title and venue); what we take from its title is that the penalties
  are expressed in units of the mechanism's motion range, so the cost weights are Bryson scales
  ``1 / range^2`` (``position_range``, ``velocity_range``, ``angle_range`` below, defaulting to
  the ``research`` platform's limits) rather than free numbers.

We could not read the full texts of Parrish et al. or Nahon & Reid (no public copy was found;
``docs/families.md`` lists what was searched and read). The one first-hand description we read
is the opening page of Telban, Cardullo & Houck, AIAA 2002-4692: the NASA adaptive algorithm
"is a modification of the coordinated washout algorithm developed at NASA by Parrish et al."
that "uses both first- and second-order linear washout filters in conjunction with an
optimization method that adjusts the filter gains in real time by minimizing the error
between" vehicle and simulator cues (the sentence is cut there in the copy we could read),
and its false cues (abstract of NASA CR-2005-213747). That matches the structure below (the
preset: second-order translational, first-order rotational filters) but gives no equation or
number; the cost and gradient law above are as secondary accounts and the brief describe them,
and the equations below are ours where they differ. No published response could be compared.

What is implemented
-------------------
The classical washout of :mod:`washout.cueing` (scaling, tilt low-pass with asin and rate
limit, rotational high-pass, rotation to the inertial frame, translational high-pass), with
three sets of adaptive gains in front of its filters, per sample ``k``:

- ``p`` (x, y, z) scales the translational high-pass input, cost
  ``1/2 (e_f / force_error)^2 + 1/2 (v / velocity_range)^2 + 1/2 (x / position_range)^2``;
- ``c`` (x -> pitch, y -> roll) scales the low-passed force before the tilt asin, cost the
  specific-force error and ``1/2 (beta / angle_range)^2``;
- ``r`` (roll, pitch, yaw) scales the rotational high-pass input, cost
  ``1/2 (e_w / rate_error)^2 + 1/2 (beta / angle_range)^2``.

``e_f`` is the scaled vehicle specific force minus the one felt in the simulator, ``e_w`` the
scaled vehicle Euler rate minus the simulator's. Sensitivities are the frozen-gain ones (each
output is linear in its gain, so ``d(out)/d(gain) = out / gain``), and each gain follows::

    d = -(dt rate) dJ/dg / (1 + (dt rate) H) - dt leak (g - 1),   H = d2J/dg2 (Gauss-Newton)
    g[k+1] = proj(g[k] + clip(d, -dt gain_rate, dt gain_rate))

with ``proj`` the clip to ``[gain_min, gain_max]``. For small steps this is the plain
steepest descent ``g' = -rate dJ/dg``.

Departures (said plainly)
-------------------------
- The gains act on the classical filters' *inputs* (the filter dynamics stay those of the base
  filters). Parrish adapts the gains inside the washout equations; in front of the filter the
  platform position stays the double integral of its acceleration for any gain trajectory.
- ``leak`` (sigma-modification, Ioannou & Kokotovic 1983) pulls the gains back to 1 when the
  input is quiet; without it a gain lowered by a large manoeuvre stays low. ``leak = 0`` is the
  plain steepest descent.
- The tilt sensitivity ignores the rate limit (it is the unlimited command's).
- The step is damped by the cost's curvature and its size capped (``gain_rate``). The
  instantaneous cost is stiff in the gains (a time constant of a few ms for a 2 m/s^2 cue
  with the threshold-sized ``force_error``): plain steepest descent made the gains jump
  between their bounds at 1 kHz, and the platform with them (a 4.6 m/s^2 sway jerk on
  ``lane-change`` that the classical base does not have). Telban & Cardullo report false cues
  of the NASA adaptive algorithm; this keeps the adaptation from adding one.

Stability of an adaptive law
----------------------------
Here "stable" means: (1) the adaptive gains are bounded, by projection onto
``[gain_min, gain_max]`` (validated ``0 < gain_min <= 1 <= gain_max``); and (2) for every frozen
gain in that interval the channels are the base filters, whose characteristic polynomials do
not depend on the gain (it multiplies the input), so they are Hurwitz iff the base's are. (1)
and (2) give bounded-input bounded-output behaviour for *any* gain trajectory: each filter is a
fixed exponentially stable system driven by ``g(t) u(t)`` with ``|g| <= gain_max``.
``uses_classical = True`` puts the base's Routh-Hurwitz channels into ``washout check`` and the
fitness; :meth:`AdaptiveParams.channel_polynomials` adds none, because the frozen-gain
polynomials of the whole interval are those channels.

With every ``rate`` and ``leak`` zero the gains stay at 1 and the output equals
:func:`washout.cueing.run` of the base parameters (tested to 1e-12).

The batch loop runs compiled by numba from
:data:`~washout.families._shared.COMPILE_MIN_SAMPLES` samples on (when numba is installed):
the same statements as the streaming core, bit-identical on the built-in scenarios (tested to
1e-12); shorter logs, and the streaming twin, run the pure-Python core.

Examples
--------
>>> from washout import cueing
>>> from washout.params import preset
>>> from washout.scenarios import scenario
>>> res = cueing.run(preset("adaptive"), scenario("braking"))
>>> res.pose.shape
(1501, 6)
>>> s = cueing.stream(preset("adaptive"), dt=0.01)
>>> _ = s.step((0.0, 0.0, -9.80665), (0.0, 0.0, 0.0))      # at rest: nothing to adapt
>>> s.gains["translational"]
(1.0, 1.0, 1.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from washout import kernels as _kernels
from washout._validate import number, numbers
from washout.conventions import G
from washout.cueing import CueStep, FilterBank, _inertial_step, _tilt_step, tilt_steps
from washout.errors import ParameterError
from washout.families import _shared
from washout.filters import DiscreteFilter, highpass, integrator
from washout.params import (
    CueingFamily,
    RotationalParams,
    TiltParams,
    TranslationalParams,
    WashoutParams,
)


def _nonneg(v, n, name):
    return numbers(v, name, n=n, nonneg=True)


#: Largest ratio of an error scale or motion range to 1 (either way): its weight 1/x^2 within
#: 1e-8..1e8 (1e-300 divided by zero in the gradient, 1e300 overflowed).
MAX_SCALE = 1e4
_WHY_SCALE = (" (a scale beyond 1e4, or below 1e-4, weighs its term by more than 1e8 "
              "against the others)")


def _pos(v, n, name):
    out = numbers(v, name, n=n, positive=True, maximum=MAX_SCALE, why=_WHY_SCALE)
    low = [x for x in out if x < 1.0 / MAX_SCALE]
    if low:
        raise ParameterError(f"{name}: expected values of at least {1.0 / MAX_SCALE:g}, got "
                             f"{low[0]!r}{_WHY_SCALE}")
    return out


@dataclass(frozen=True)
class AdaptiveParams(CueingFamily):
    """``[adaptive]``: adaptation rates, cost scales and gain bounds.

    Per-axis tuples: translational and ranges x, y, z; tilt x (-> pitch), y (-> roll);
    rotational rates and angle ranges by body axis x (roll), y (pitch), z (yaw).

    Attributes
    ----------
    rate_translational, rate_tilt, rate_rotational : steepest-descent rates, 1/s (0: fixed).
    force_error : specific-force error that costs 1, m/s^2.
    rate_error : angular-rate error that costs 1, rad/s.
    position_range, velocity_range, angle_range : the mechanism's motion range, m, m/s, rad.
    gain_min, gain_max : projection interval of every adaptive gain.
    leak : pull of the gains back to 1, 1/s.
    gain_rate : largest change of a gain per second, 1/s.
    """

    section = "adaptive"
    uses_classical = True
    rate_translational: tuple[float, float, float] = (1.0, 1.0, 1.0)
    rate_tilt: tuple[float, float] = (1.0, 1.0)
    rate_rotational: tuple[float, float, float] = (0.3, 0.3, 0.3)
    force_error: tuple[float, float, float] = (0.17, 0.17, 0.28)
    rate_error: tuple[float, float, float] = (math.radians(3.0), math.radians(3.6),
                                              math.radians(2.6))
    position_range: tuple[float, float, float] = (0.25, 0.25, 0.18)
    velocity_range: tuple[float, float, float] = (0.5, 0.5, 0.3)
    angle_range: tuple[float, float, float] = (math.radians(22.0),) * 3
    gain_min: float = 0.2
    gain_max: float = 1.5
    leak: float = 0.05
    gain_rate: float = 0.5

    def __post_init__(self):
        s = self.section
        for name, n in (("rate_translational", 3), ("rate_tilt", 2), ("rate_rotational", 3)):
            object.__setattr__(self, name, _nonneg(getattr(self, name), n, f"{s}.{name}"))
        for name in ("force_error", "rate_error", "position_range", "velocity_range",
                     "angle_range"):
            object.__setattr__(self, name, _pos(getattr(self, name), 3, f"{s}.{name}"))
        lo = number(self.gain_min, f"{s}.gain_min", positive=True)
        if lo < 1.0 / MAX_SCALE:  # (1e-300 divided by zero)
            raise ParameterError(f"{s}.gain_min: expected at least {1.0 / MAX_SCALE:g}, got "
                                 f"{lo!r}")
        hi = number(self.gain_max, f"{s}.gain_max", positive=True)
        if not lo <= 1.0 <= hi:
            raise ParameterError(f"{s}: expected gain_min <= 1 <= gain_max, got "
                                 f"[{lo!r}, {hi!r}]")
        object.__setattr__(self, "gain_min", lo)
        object.__setattr__(self, "gain_max", hi)
        object.__setattr__(self, "leak", number(self.leak, f"{s}.leak", nonneg=True))
        object.__setattr__(self, "gain_rate", number(self.gain_rate, f"{s}.gain_rate",
                                                     positive=True))

    # -- the hook ---------------------------------------------------------------------------
    def run(self, params, trajectory, *, vehicle_rates=None, compiled=None):
        """Batch run; ``compiled`` as :func:`washout.families._shared.use_kernel` (None: the
        numba kernel from :data:`~washout.families._shared.COMPILE_MIN_SAMPLES` samples on,
        or after a few shorter runs in this process, when numba is installed; False: the
        streaming code, the kernel's bit-identical reference)."""
        dt = trajectory.dt
        fs, ws = _shared.scaled_inputs(params, trajectory, vehicle_rates)
        bank = FilterBank.design(params, dt)
        lx = _shared.filt(bank.tilt_lp[0], fs[:, 0])
        ly = _shared.filt(bank.tilt_lp[1], fs[:, 1])
        fn = (_shared.jitted(_kernel) if _shared.use_kernel(len(fs), compiled, "adaptive")
              else None)
        if fn is not None:
            coef, idx, pa = _kernel_arrays(params, dt)
            Y = fn(coef, idx, pa, np.ascontiguousarray(fs, float),
                   np.ascontiguousarray(ws, float), np.ascontiguousarray(lx, float),
                   np.ascontiguousarray(ly, float))
            pos, euler, acc, erates, tilt = (Y[:, 0:3], Y[:, 3:6], Y[:, 6:9], Y[:, 9:12],
                                             Y[:, 12:14])
        else:
            core = _Core(params, dt)
            rows = [core.step(f, w, a, b) for f, w, a, b in zip(fs.tolist(), ws.tolist(),
                                                                lx.tolist(), ly.tolist(),
                                                                strict=True)]
            pos, euler, acc, erates, tilt = (np.array([r[i] for r in rows], dtype=float)
                                             for i in range(5))
        return _shared.result(trajectory.t, pos, euler, acc, erates, tilt)

    def stream(self, params, dt, initial_attitude=(0.0, 0.0, 0.0)):
        return AdaptiveStream(params, dt, initial_attitude)

    def channel_polynomials(self, params):
        """No channels beyond the base's: for every frozen gain in ``[gain_min, gain_max]`` the
        characteristic polynomials are the base filters' (the gain scales their input), and
        ``uses_classical`` already puts those into ``washout check`` and the fitness."""
        return {}

    def space_dims(self, params):
        s = self.section
        dims = [(f"{s}.rate_translational.{ax}", 0.0, 5.0) for ax in "xyz"]
        if params.tilt.enabled:
            dims += [(f"{s}.rate_tilt.{ax}", 0.0, 5.0) for ax in "xy"]
        dims += [(f"{s}.rate_rotational.{ax}", 0.0, 5.0) for ax in "xyz"]
        dims += [(f"{s}.gain_max", 1.0, 2.0), (f"{s}.gain_min", 0.1, 1.0),
                 (f"{s}.leak", 0.0, 2.0), (f"{s}.gain_rate", 0.05, 5.0)]
        return dims


def _velocity_filters(params: WashoutParams, dt: float):
    """Translational high-pass / s (platform velocity), for the velocity penalty."""
    tp = params.translational
    return tuple(DiscreteFilter.from_zpk(
        (highpass(tp.order, tp.omega_n[i], tp.zeta[i], tp.omega_b[i]) * integrator(1))
        .cancel_origin(), dt) for i in range(3))


class _Core:
    """The sample-by-sample part of the adaptive washout (after scaling and tilt low-pass).

    The classical stages are those of :class:`washout.cueing.WashoutStream.step`, in its order
    of operations, so that fixed unit gains reproduce it exactly.
    """

    def __init__(self, params: WashoutParams, dt: float):
        fam = params.family
        self.p = params
        self.dt = float(dt)
        self.bank = FilterBank.design(params, self.dt)
        self.vel = _velocity_filters(params, self.dt)
        self.tilt_on = params.tilt.enabled
        self.max_step, self.max_dstep = tilt_steps(params.tilt, self.dt)
        self.g_t = [1.0, 1.0, 1.0]     # translational gains x y z
        self.g_c = [1.0, 1.0]          # tilt gains x (pitch) y (roll)
        self.g_r = [1.0, 1.0, 1.0]     # rotational gains roll pitch yaw
        self.k_t = [self.dt * v for v in fam.rate_translational]
        self.k_c = [self.dt * v for v in fam.rate_tilt]
        self.k_r = [self.dt * v for v in fam.rate_rotational]
        self.i_f = [1.0 / v**2 for v in fam.force_error]
        self.i_w = [1.0 / v**2 for v in fam.rate_error]
        self.i_x = [1.0 / v**2 for v in fam.position_range]
        self.i_v = [1.0 / v**2 for v in fam.velocity_range]
        self.i_b = [1.0 / v**2 for v in fam.angle_range]
        self.lo, self.hi = fam.gain_min, fam.gain_max
        self.leak = self.dt * fam.leak
        self.max_dg = self.dt * fam.gain_rate
        self.adapt = any(self.k_t + self.k_c + self.k_r) or self.leak > 0
        self.rot = None
        self.trans = None
        self.tilt = None

    def _proj(self, g, grad, curv, k):
        """One damped steepest-descent step of a gain, its change capped, then projected."""
        d = -k * grad / (1.0 + k * curv) - self.leak * (g - 1.0)
        m = self.max_dg
        g = g + (m if d > m else (-m if d < -m else d))
        return self.hi if g > self.hi else (self.lo if g < self.lo else g)

    def step(self, fs, ws, lx, ly):
        b = self.bank
        gt, gc, gr = self.g_t, self.g_c, self.g_r
        wi = [gr[i] * ws[i] for i in range(3)]
        if self.rot is None:
            self.rot = ([b.rot_rate[i].stepper(b.rot_rate[i].initial_state(wi[i])).step
                         for i in range(3)],
                        [b.rot_ang[i].stepper(b.rot_ang[i].initial_state(wi[i])).step
                         for i in range(3)])
        rr, ra = self.rot

        # tilt (as WashoutStream.step, with the gain on the low-passed force)
        if self.tilt_on:
            self.tilt, t_rate = _tilt_step(self.tilt, gc[0] * lx, gc[1] * ly, self.max_step,
                                           self.dt, self.max_dstep)
            tilt = self.tilt
        else:
            tilt, t_rate = (0.0, 0.0), (0.0, 0.0)

        rate = [rr[i](wi[i]) for i in range(3)]
        ang = [ra[i](wi[i]) for i in range(3)]
        euler = (ang[0] + tilt[0], ang[1] + tilt[1], ang[2])
        erates = (rate[0] + t_rate[0], rate[1] + t_rate[1], rate[2])

        R, a_in = _inertial_step(euler, fs)
        ai = [gt[i] * a_in[i] for i in range(3)]
        if self.trans is None:
            self.trans = tuple(
                [f[i].stepper(f[i].initial_state(ai[i])).step for i in range(3)]
                for f in (b.trans_acc, b.trans_pos, self.vel))
        ta, tp, tv = self.trans
        acc = tuple(ta[i](ai[i]) for i in range(3))
        pos = tuple(tp[i](ai[i]) for i in range(3))
        vel = [tv[i](ai[i]) for i in range(3)]
        if self.adapt:
            self._adapt(fs, ws, acc, pos, vel, euler, erates, tilt, rate, ang, R)
        return pos, euler, acc, erates, (tilt[0], tilt[1])

    def _adapt(self, fs, ws, acc, pos, vel, euler, erates, tilt, rate, ang, R):
        u = (acc[0], acc[1], acc[2] - G)
        felt = [R[0][j] * u[0] + R[1][j] * u[1] + R[2][j] * u[2] for j in range(3)]
        e_f = (fs[0] - felt[0], fs[1] - felt[1], fs[2] - (felt[2] + G))
        gt, gc, gr = self.g_t, self.g_c, self.g_r
        # gradient dJ/dg and Gauss-Newton curvature d2J/dg2 of each frozen-gain cost
        for i in range(3):
            g = gt[i]
            grad = (-e_f[i] * acc[i] * self.i_f[i] + vel[i] * vel[i] * self.i_v[i]
                    + pos[i] * pos[i] * self.i_x[i]) / g
            curv = (acc[i] * acc[i] * self.i_f[i] + vel[i] * vel[i] * self.i_v[i]
                    + pos[i] * pos[i] * self.i_x[i]) / (g * g)
            gt[i] = self._proj(g, grad, curv, self.k_t[i])
        if self.tilt_on:
            # x -> pitch: felt f_x from tilt G sin(theta); y -> roll: -G sin(phi)
            ft = (G * math.sin(tilt[1]), -G * math.sin(tilt[0]))
            for j, (ia, ib) in enumerate(((0, 1), (1, 0))):   # (force axis, angle axis)
                g = gc[j]
                grad = (-e_f[ia] * ft[j] * self.i_f[ia]
                        + euler[ib] * tilt[ib] * self.i_b[ib]) / g
                curv = (ft[j] * ft[j] * self.i_f[ia]
                        + tilt[ib] * tilt[ib] * self.i_b[ib]) / (g * g)
                gc[j] = self._proj(g, grad, curv, self.k_c[j])
        for i in range(3):
            g = gr[i]
            e_w = ws[i] - erates[i]
            grad = (-e_w * rate[i] * self.i_w[i] + euler[i] * ang[i] * self.i_b[i]) / g
            curv = (rate[i] * rate[i] * self.i_w[i] + ang[i] * ang[i] * self.i_b[i]) / (g * g)
            gr[i] = self._proj(g, grad, curv, self.k_r[i])


# -- the compiled batch loop (numba): _Core.step and _adapt over arrays, same arithmetic -------

# filters of the kernel's table, in order: rot_rate x3, rot_ang x3, trans_acc x3, trans_pos x3,
# velocity x3
_K_RATE, _K_ANG, _K_ACC, _K_POS, _K_VEL = 0, 3, 6, 9, 12
# float parameters
(_A_KT, _A_KC, _A_KR, _A_IF, _A_IW, _A_IX, _A_IV, _A_IB) = (0, 3, 5, 8, 11, 14, 17, 20)
(_A_LO, _A_HI, _A_LEAK, _A_MAXDG, _A_ADAPT, _A_TILT_ON, _A_TILT_STEP, _A_DT, _A_G,
 _A_TILT_DSTEP, _A_SIZE) = range(23, 34)


def _kernel_arrays(params: WashoutParams, dt: float):
    """``(coef, idx, pa)``: the filter table and float parameters of :func:`_kernel`, from
    the same quantities :class:`_Core` holds."""
    c = _Core(params, dt)
    b = c.bank
    coef, idx = _shared.sos_table([*b.rot_rate, *b.rot_ang, *b.trans_acc, *b.trans_pos,
                                   *c.vel])
    pa = np.zeros(_A_SIZE)
    for off, vals in ((_A_KT, c.k_t), (_A_KC, c.k_c), (_A_KR, c.k_r), (_A_IF, c.i_f),
                      (_A_IW, c.i_w), (_A_IX, c.i_x), (_A_IV, c.i_v), (_A_IB, c.i_b)):
        pa[off:off + len(vals)] = vals
    pa[_A_LO], pa[_A_HI], pa[_A_LEAK], pa[_A_MAXDG] = c.lo, c.hi, c.leak, c.max_dg
    pa[_A_ADAPT], pa[_A_TILT_ON] = float(c.adapt), float(c.tilt_on)
    pa[_A_TILT_STEP], pa[_A_DT], pa[_A_G] = c.max_step, c.dt, G
    pa[_A_TILT_DSTEP] = c.max_dstep
    return coef, idx, pa


def _kernel(coef, idx, pa, fs, ws, lx, ly):
    """:class:`_Core` over ``N`` samples: ``(N, 14)`` columns pos (3), euler (3), acceleration
    (3), Euler rates (3), tilt (2). Compiled by numba (:func:`washout.families._shared.jitted`);
    the statements follow :meth:`_Core.step` and :meth:`_Core._adapt` in their order, so that
    the result equals the streaming code to round-off (tested)."""
    leak, max_dg, lo, hi = pa[_A_LEAK], pa[_A_MAXDG], pa[_A_LO], pa[_A_HI]

    def proj(g, grad, curv, kk):   # _Core._proj
        d = -kk * grad / (1.0 + kk * curv) - leak * (g - 1.0)
        g = g + (max_dg if d > max_dg else (-max_dg if d < -max_dg else d))
        return hi if g > hi else (lo if g < lo else g)

    n = fs.shape[0]
    Y = np.empty((n, 14))
    z = np.zeros((coef.shape[0], 2))
    Gc = pa[_A_G]
    dt = pa[_A_DT]
    m, q = pa[_A_TILT_STEP], pa[_A_TILT_DSTEP]
    tilt_on = pa[_A_TILT_ON] != 0.0
    adapt = pa[_A_ADAPT] != 0.0
    gt, gc, gr = np.ones(3), np.ones(2), np.ones(3)      # the gains of _Core
    work = np.empty((9, 3))
    wi, rate, ang, ai, acc, pos, vel, felt, e_f = (work[0], work[1], work[2], work[3], work[4],
                                                   work[5], work[6], work[7], work[8])
    R = np.empty((3, 3))
    t0, t1, q0, q1 = 0.0, 0.0, 0.0, 0.0   # tilt angles and the limiter's last steps
    for k in range(n):
        f0, f1, f2 = fs[k, 0], fs[k, 1], fs[k, 2]
        for i in range(3):
            wi[i] = gr[i] * ws[k, i]
        if k == 0:
            for i in range(3):
                _kernels._sos_start(coef, z, idx[_K_RATE + i], idx[_K_RATE + i + 1], wi[i])
                _kernels._sos_start(coef, z, idx[_K_ANG + i], idx[_K_ANG + i + 1], wi[i])
        # tilt (cueing._tilt_step with the gains on the low-passed force)
        if tilt_on:
            pitch_c = math.asin(min(max(gc[0] * lx[k] / Gc, -1.0), 1.0))
            roll_c = -math.asin(min(max(gc[1] * ly[k] / Gc, -1.0), 1.0))
            if k == 0:
                t0, t1, tr0, tr1 = roll_c, pitch_c, 0.0, 0.0
            else:
                nt, q0 = _kernels._limit_step(t0, q0, roll_c, m, q)
                tr0 = (nt - t0) / dt
                t0 = nt
                nt, q1 = _kernels._limit_step(t1, q1, pitch_c, m, q)
                tr1 = (nt - t1) / dt
                t1 = nt
        else:
            tr0, tr1 = 0.0, 0.0
        for i in range(3):
            rate[i] = _kernels._sos_step(coef, z, idx[_K_RATE + i], idx[_K_RATE + i + 1], wi[i])
        for i in range(3):
            ang[i] = _kernels._sos_step(coef, z, idx[_K_ANG + i], idx[_K_ANG + i + 1], wi[i])
        e0, e1, e2 = ang[0] + t0, ang[1] + t1, ang[2]
        r0, r1, r2 = rate[0] + tr0, rate[1] + tr1, rate[2]
        # cueing._inertial_step
        cr, sr = math.cos(e0), math.sin(e0)
        cp, sp = math.cos(e1), math.sin(e1)
        cy, sy = math.cos(e2), math.sin(e2)
        R[0, 0], R[0, 1], R[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
        R[1, 0], R[1, 1], R[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
        R[2, 0], R[2, 1], R[2, 2] = -sp, cp * sr, cp * cr
        v0, v1, v2 = f0, f1, f2 - Gc
        for i in range(3):
            a = R[i, 0] * v0 + R[i, 1] * v1 + R[i, 2] * v2
            ai[i] = gt[i] * (a + Gc if i == 2 else a)
        if k == 0:
            for i in range(3):
                for base in (_K_ACC, _K_POS, _K_VEL):
                    _kernels._sos_start(coef, z, idx[base + i], idx[base + i + 1], ai[i])
        for i in range(3):
            acc[i] = _kernels._sos_step(coef, z, idx[_K_ACC + i], idx[_K_ACC + i + 1], ai[i])
        for i in range(3):
            pos[i] = _kernels._sos_step(coef, z, idx[_K_POS + i], idx[_K_POS + i + 1], ai[i])
        for i in range(3):
            vel[i] = _kernels._sos_step(coef, z, idx[_K_VEL + i], idx[_K_VEL + i + 1], ai[i])
        Y[k, 0], Y[k, 1], Y[k, 2] = pos[0], pos[1], pos[2]
        Y[k, 3], Y[k, 4], Y[k, 5] = e0, e1, e2
        Y[k, 6], Y[k, 7], Y[k, 8] = acc[0], acc[1], acc[2]
        Y[k, 9], Y[k, 10], Y[k, 11] = r0, r1, r2
        if tilt_on:
            Y[k, 12], Y[k, 13] = t0, t1
        else:
            Y[k, 12], Y[k, 13] = 0.0, 0.0
        if not adapt:
            continue
        # _Core._adapt
        u0, u1, u2 = acc[0], acc[1], acc[2] - Gc
        for j in range(3):
            felt[j] = R[0, j] * u0 + R[1, j] * u1 + R[2, j] * u2
        e_f[0], e_f[1], e_f[2] = f0 - felt[0], f1 - felt[1], f2 - (felt[2] + Gc)
        for i in range(3):
            g = gt[i]
            ix, iv, iff = pa[_A_IX + i], pa[_A_IV + i], pa[_A_IF + i]
            grad = (-e_f[i] * acc[i] * iff + vel[i] * vel[i] * iv + pos[i] * pos[i] * ix) / g
            curv = (acc[i] * acc[i] * iff + vel[i] * vel[i] * iv
                    + pos[i] * pos[i] * ix) / (g * g)
            gt[i] = proj(g, grad, curv, pa[_A_KT + i])
        if tilt_on:
            ft0, ft1 = Gc * math.sin(t1), -Gc * math.sin(t0)
            tl = (t0, t1)
            eu = (e0, e1)
            for j in range(2):
                ia, ib = (0, 1) if j == 0 else (1, 0)
                ft = ft0 if j == 0 else ft1
                g = gc[j]
                grad = (-e_f[ia] * ft * pa[_A_IF + ia]
                        + eu[ib] * tl[ib] * pa[_A_IB + ib]) / g
                curv = (ft * ft * pa[_A_IF + ia] + tl[ib] * tl[ib] * pa[_A_IB + ib]) / (g * g)
                gc[j] = proj(g, grad, curv, pa[_A_KC + j])
        ws0, ws1, ws2 = ws[k, 0], ws[k, 1], ws[k, 2]
        ew = (ws0 - r0, ws1 - r1, ws2 - r2)
        eu3 = (e0, e1, e2)
        for i in range(3):
            g = gr[i]
            grad = (-ew[i] * rate[i] * pa[_A_IW + i] + eu3[i] * ang[i] * pa[_A_IB + i]) / g
            curv = (rate[i] * rate[i] * pa[_A_IW + i]
                    + ang[i] * ang[i] * pa[_A_IB + i]) / (g * g)
            gr[i] = proj(g, grad, curv, pa[_A_KR + i])
    return Y


class AdaptiveStream:
    """Streaming twin of :meth:`AdaptiveParams.run`: ``step(f, w) -> CueStep``."""

    def __init__(self, params: WashoutParams, dt: float, initial_attitude=(0.0, 0.0, 0.0)):
        if not isinstance(params.family, AdaptiveParams):
            raise ParameterError("AdaptiveStream: expected parameters with an [adaptive] "
                                 "section")
        self.dt = float(dt)
        self._scale = _shared.InputScaler(params, self.dt, initial_attitude)
        self._core = _Core(params, self.dt)
        self._lp = None

    @property
    def gains(self) -> dict:
        """The current adaptive gains ``{"translational", "tilt", "rotational"}``."""
        c = self._core
        return {"translational": tuple(c.g_t), "tilt": tuple(c.g_c),
                "rotational": tuple(c.g_r)}

    def step(self, f, w) -> CueStep:
        fs, ws = self._scale.step(f, w)
        if self._lp is None:
            lp = self._core.bank.tilt_lp
            self._lp = [lp[j].stepper(lp[j].initial_state(fs[j])).step for j in (0, 1)]
        lx, ly = self._lp[0](fs[0]), self._lp[1](fs[1])
        pos, euler, acc, erates, _ = self._core.step(fs, ws, lx, ly)
        ff, wf = _shared.felt_step(acc, euler, erates)
        return CueStep(pose=(*pos, *euler), acceleration=acc, euler_rates=erates,
                       felt_specific_force=ff, felt_angular_velocity=wf)


def _preset() -> WashoutParams:
    """The adaptive washout on the classical base of Table 1 (``utias``: second-order
    translational high-pass 2.5 / 4 / 4 rad/s, tilt 5 / 8 rad/s at 3 deg/s, first-order
    rotational 1 rad/s) with the default :class:`AdaptiveParams` (ranges: the ``research``
    platform's limits; the other numbers ours). Rates and leak: of translational/tilt rates
    0.05, 0.3, 1, rotational 0.05, 0.3 and leak 0.05, 0.2, the set with the lowest summed
    fitness over the built-in scenarios at 25 Hz (``research`` platform) under the plain
    steepest descent. ``gain_rate`` 0.5 1/s: of 0.5, 2, 5, 20 the one whose peak sway jerk on
    ``lane-change`` at 500 Hz stays nearest the base's (1.3, 2.0, 2.0, 4.4 times); with it
    the rates above change the summed fitness by under 1 %, and faster gain changes would
    cut braking's excursion overrun (1.95 at 0.5, 1.43 at 20) at the price of that jerk."""
    return WashoutParams(
        name="adaptive",
        translational=TranslationalParams(order=2, omega_n=(2.5, 4.0, 4.0), zeta=(1.0,) * 3),
        tilt=TiltParams(omega_n=(5.0, 8.0), zeta=(1.0, 1.0), rate_limit=math.radians(3.0)),
        rotational=RotationalParams(order=1, omega_n=(1.0, 1.0, 1.0)),
        family=AdaptiveParams(),
    )


PRESETS = {"adaptive": _preset}
