"""Model-predictive cueing (``[mpc]``): the platform's limits as constraints, perception inside.

Linear MPC in the spirit of Dagdelen et al. (Control Eng. Practice 17(9), 2009) and Baseggio et
al. (IEEE ITSC 2011), on four decoupled channels::

    surge  x with pitch   felt f_x ~ a_x + G theta     otolith x, canal y (pitch)
    sway   y with roll    felt f_y ~ a_y - G phi       otolith y, canal x (roll)
    heave  z              felt f_z ~ a_z (dynamic)     otolith z
    yaw    psi            felt w_z ~ psi'              canal z

Every DOF is a double integrator driven by its acceleration (the decision variable). The otolith
and canal models of :mod:`washout.perception` (:func:`~washout.perception.otolith_zpk`,
:func:`~washout.perception.canal_zpk`, state space by :func:`scipy.signal.zpk2ss`) are driven by
the *difference* between the felt signal above (small-angle linearisation of
:func:`~washout.perception.felt_in_simulator`) and the vehicle's (dynamic specific force
``f - (0, 0, -G)``, body rates); by linearity their output is the perceived error, which the cost
penalises directly. The augmented continuous model is discretised exactly with a zero-order hold
at the control step (the accelerations are held over a step; the platform states are then exact).

Cost (per step, times the step)::

    sum_s w_s (y_s / threshold_s)^2 + sum_d [wp (p/P)^2 + wv (v/V)^2 + wa (a/A)^2]

with perceived errors ``y_s`` scaled by the perception thresholds of
:data:`washout.perception.THRESHOLDS` and motion scaled by the envelope, so weights are
dimensionless.

Constraints, with ``margin`` taken off every limit:

- per DOF ``|p| <= P``, ``|v| <= V`` at the end of each move block, ``|a| <= A``;
- tilt rate: the roll and pitch rates stay within ``tilt_rate_limit`` (the rotation-perception
  thresholds, Reid & Nahon 1985 via THRESHOLDS) of the interval between 0 and the vehicle's own
  rate, i.e. any rotation the vehicle does not make stays below threshold;
- stoppability, twice: the plan ends at rest (``v_N = 0``) inside the box, so every accepted
  state has a way to stop before the limits; and every applied move passes an exact
  braking-distance guard ``|p' + v'|v'| / (2A)| <= P`` (the stoppability condition
  ``v^2 + 2 (q_max - q) a_min <= 0`` of Katliar et al. 2017), which braking at ``A`` keeps
  invariant, so the platform stays inside its box whatever the solver returns.

The envelope is a conservative per-DOF box inside the reachable set: ``run`` receives no
platform, so the limits are parameters of ``[mpc]``; :meth:`MPCParams.for_platform` fills them
from a :class:`~washout.platform.StewartPlatform` (the largest box whose every corner, edge and
face centre keeps all legs inside their strokes, velocities and accelerations).

Moves are blocked (piecewise constant over ``blocks`` blocks of growing length, the first one
control step long) and the QP is condensed onto them; OSQP solves it warm-started, its matrices
built once per parameter set and only the vectors updated per step. Modes: ``causal`` predicts the
input from its present value (real time): held over the horizon (``reference = "hold"``), or
held for ``reference_hold`` and then decaying with ``reference_tau`` (``"decay"``, the default:
an onset is not assumed to last 3 s); ``preview`` uses the log's future (offline).
On a failed or late solve the previous plan's next move is applied (then braking to rest), and a
counter says how often.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import osqp
import scipy.sparse as sp
from scipy import linalg, signal

from washout._validate import number, numbers
from washout.conventions import F_REST, G
from washout.cueing import CueingResult, CueStep
from washout.errors import ParameterError, TrajectoryError
from washout.params import CueingFamily, WashoutParams
from washout.perception import (
    THRESHOLDS,
    CanalParams,
    OtolithParams,
    canal_zpk,
    felt_in_simulator,
    otolith_zpk,
)

INF = math.inf
MODES = ("causal", "preview")
REFERENCES = ("hold", "decay")
#: Share of each DOF's excursion (x y z roll pitch yaw) asked of the box by default: surge,
#: sway and tilt get the workspace, heave and yaw less (all six at their corners at once is what
#: the box must allow, so every share costs the others).
DEFAULT_SHARE = (1.0, 1.0, 0.3, 1.0, 1.0, 0.3)
_SENSORS = ("fx", "fy", "fz", "wx", "wy", "wz")

#: Channels: name, DOFs (0-5: x y z roll pitch yaw), sensors (index into _SENSORS, kind, model
#: axis, felt signal as {(state 'p'|'v'|'a', dof): coefficient}), stability group.
_CHANNELS = (
    ("surge", (0, 4), ((0, "otolith", 0, {("a", 0): 1.0, ("p", 4): G}),
                       (4, "canal", 1, {("v", 4): 1.0})), "translational"),
    ("sway", (1, 3), ((1, "otolith", 1, {("a", 1): 1.0, ("p", 3): -G}),
                      (3, "canal", 0, {("v", 3): 1.0})), "translational"),
    ("heave", (2,), ((2, "otolith", 2, {("a", 2): 1.0}),), "translational"),
    ("yaw", (5,), ((5, "canal", 2, {("v", 5): 1.0}),), "rotational"),
)


def _three(v, name, **kw):
    return numbers(v, name, n=3, **kw)


#: Bounds of an ``[mpc]`` section, beyond which the QP is not a motion-cueing problem any
#: more and its arithmetic breaks (a step of 1e-300 s overflowed, a horizon of 1e8 s asked
#: for 75 GiB, limits of 1e-300 made the KKT matrix singular): horizon steps, move blocks,
#: weights and penalties (dimensionless), limits (m, m/s, m/s^2, rad, rad/s, rad/s^2; 1e6
#: is "no limit" in effect).
MAX_STEPS = 6000
MAX_BLOCKS = 200
MAX_WEIGHT = 1e6
MIN_LIMIT, MAX_LIMIT = 1e-6, 1e6


@dataclass(frozen=True)
class MPCParams(CueingFamily):
    """The ``[mpc]`` section: horizon, weights, envelope and solver settings.

    Triples are per axis x, y, z; for rotations, about x, y, z (roll, pitch, yaw).

    Parameters
    ----------
    mode : ``"causal"`` (the present input predicted over the horizon, real time) or
        ``"preview"`` (the log's future, offline).
    reference : causal prediction of the input over the horizon: ``"hold"`` (the present
        input held) or ``"decay"`` (held for ``reference_hold`` s, then decaying to zero with
        time constant ``reference_tau`` s; an onset is not assumed to last the horizon).
    reference_tau, reference_hold : s, for ``reference = "decay"``.
    step : control step, s (the QP is solved every step; output held/interpolated to the log).
    horizon : prediction horizon, s.
    blocks : number of move blocks over the horizon (lengths grow geometrically from 1 step).
    weight_force, weight_rate : weights on the perceived specific-force (fx fy fz) and
        angular-velocity (wx wy wz) error, each scaled by its perception threshold.
    penalty_position, penalty_velocity, penalty_acceleration : translational motion penalties,
        each relative to its limit.
    penalty_angle, penalty_rate, penalty_angular_acceleration : the same for rotations.
    position_limit, velocity_limit, acceleration_limit : m, m/s, m/s^2 (the box).
    angle_limit, rate_limit, angular_acceleration_limit : rad, rad/s, rad/s^2 (Euler angles).
    tilt_rate_limit : (roll, pitch) rad/s, the rotation beyond the vehicle's own that is allowed
        (default: the perception thresholds of :data:`washout.perception.THRESHOLDS`).
    leg_jacobian, leg_range : optional leg-stroke polytope: 36 numbers (6 legs x 6 DOFs,
        row-major, dL/dq at neutral) and 12 (lower then upper bounds of ``J q``, m); the pose
        must satisfy them at every block end, and the guard brakes every DOF before leaving
        them. Empty: the box alone. :meth:`for_platform` fills them with a margin for the
        legs' nonlinearity over the box.
    terminal_rest : the plan must end at rest (the QP's stoppability constraint; the
        braking-distance guard on the applied move acts either way).
    tolerance : OSQP's absolute and relative tolerance.
    max_iter : OSQP iteration cap; a solve that does not converge falls back (deterministic).
    deadline : s, OSQP time limit per solve; a late solve falls back (inf: none, so offline runs
        are reproducible; a real-time loop sets it below the step).
    """

    section = "mpc"

    mode: str = "causal"
    reference: str = "decay"
    reference_tau: float = 0.5
    reference_hold: float = 0.0
    step: float = 0.01
    horizon: float = 3.0
    blocks: int = 12
    weight_force: tuple[float, float, float] = (1.0, 1.0, 0.5)
    weight_rate: tuple[float, float, float] = (1.0, 1.0, 1.0)
    penalty_position: tuple[float, float, float] = (0.5, 0.5, 0.5)
    penalty_velocity: tuple[float, float, float] = (0.1, 0.1, 0.1)
    penalty_acceleration: tuple[float, float, float] = (0.01, 0.01, 0.01)
    penalty_angle: tuple[float, float, float] = (0.2, 0.2, 0.5)
    penalty_rate: tuple[float, float, float] = (0.1, 0.1, 0.1)
    penalty_angular_acceleration: tuple[float, float, float] = (0.01, 0.01, 0.01)
    # the research platform's box (MPCParams.for_platform(platform_preset("research")))
    position_limit: tuple[float, float, float] = (0.092, 0.092, 0.0199)
    velocity_limit: tuple[float, float, float] = (0.196, 0.196, 0.0353)
    acceleration_limit: tuple[float, float, float] = (2.41, 2.41, 0.604)
    angle_limit: tuple[float, float, float] = (0.1417, 0.1417, 0.0425)
    rate_limit: tuple[float, float, float] = (0.205, 0.205, 0.0617)
    angular_acceleration_limit: tuple[float, float, float] = (2.15, 2.15, 0.645)
    tilt_rate_limit: tuple[float, float] = (THRESHOLDS["wx"], THRESHOLDS["wy"])
    leg_jacobian: tuple[float, ...] = ()
    leg_range: tuple[float, ...] = ()
    margin: float = 0.05
    terminal_rest: bool = True
    tolerance: float = 1e-3
    max_iter: int = 400
    deadline: float = INF

    def __post_init__(self):
        s = "mpc"
        if self.mode not in MODES:
            raise ParameterError(f"{s}.mode: expected one of {', '.join(MODES)}, "
                                 f"got {self.mode!r}")
        if self.reference not in REFERENCES:
            raise ParameterError(f"{s}.reference: expected one of {', '.join(REFERENCES)}, "
                                 f"got {self.reference!r}")
        object.__setattr__(self, "reference_tau", number(
            self.reference_tau, f"{s}.reference_tau", positive=True, allow_inf=True))
        object.__setattr__(self, "reference_hold", number(
            self.reference_hold, f"{s}.reference_hold", nonneg=True))
        step = number(self.step, f"{s}.step", positive=True, maximum=1.0,
                      why=" s (a control step beyond 1 s cannot render a cue)")
        if step < 1e-4:
            raise ParameterError(f"{s}.step: expected at least 1e-4 s (10 kHz), got {step!r}")
        hor = number(self.horizon, f"{s}.horizon", positive=True, maximum=60.0,
                     why=" s (the QP's matrices grow with the horizon's steps)")
        if hor / step > MAX_STEPS:
            raise ParameterError(f"{s}.horizon: expected at most {MAX_STEPS} steps of "
                                 f"{step:g} s, got {hor:g} s ({hor / step:.3g} steps)")
        object.__setattr__(self, "step", step)
        object.__setattr__(self, "horizon", hor)
        for key in ("blocks", "max_iter"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise ParameterError(f"{s}.{key}: expected an integer >= 1, got {v!r}")
            object.__setattr__(self, key, int(v))
        if self.blocks > MAX_BLOCKS:
            raise ParameterError(f"{s}.blocks: expected at most {MAX_BLOCKS} (the QP has 6 "
                                 f"variables a block), got {self.blocks}")
        n = round(hor / step)
        if n < self.blocks:
            raise ParameterError(f"{s}.horizon: expected at least blocks = {self.blocks} steps "
                                 f"of {step} s, got {hor} s")
        for f in dataclasses.fields(self):
            if f.name.startswith(("weight_", "penalty_")):
                object.__setattr__(self, f.name, _three(getattr(self, f.name), f"{s}.{f.name}",
                                                        nonneg=True, maximum=MAX_WEIGHT))
            elif f.name.endswith("_limit"):
                v = numbers(getattr(self, f.name), f"{s}.{f.name}",
                            n=2 if f.name == "tilt_rate_limit" else 3, positive=True,
                            maximum=MAX_LIMIT)
                if min(v) < MIN_LIMIT:
                    raise ParameterError(f"{s}.{f.name}: expected limits of at least "
                                         f"{MIN_LIMIT:g} (SI units), got {list(v)}")
                object.__setattr__(self, f.name, v)
        jac = numbers(self.leg_jacobian, f"{s}.leg_jacobian")
        rng = numbers(self.leg_range, f"{s}.leg_range")
        if (len(jac), len(rng)) not in ((0, 0), (36, 12)):
            raise ParameterError(f"{s}.leg_jacobian, leg_range: expected 36 and 12 numbers (or "
                                 f"both empty), got {len(jac)} and {len(rng)}")
        if rng and not all(lo < 0 < hi for lo, hi in zip(rng[:6], rng[6:], strict=True)):
            raise ParameterError(f"{s}.leg_range: expected lower < 0 < upper per leg, got {rng}")
        object.__setattr__(self, "leg_jacobian", jac)
        object.__setattr__(self, "leg_range", rng)
        m = number(self.margin, f"{s}.margin", nonneg=True)
        if not m < 0.5:
            raise ParameterError(f"{s}.margin: expected a fraction in [0, 0.5), got {m!r}")
        object.__setattr__(self, "margin", m)
        if not isinstance(self.terminal_rest, bool | np.bool_):
            raise ParameterError(f"{s}.terminal_rest: expected true or false, "
                                 f"got {self.terminal_rest!r}")
        object.__setattr__(self, "terminal_rest", bool(self.terminal_rest))
        tol = number(self.tolerance, f"{s}.tolerance", positive=True, maximum=1.0)
        if tol < 1e-10:
            raise ParameterError(f"{s}.tolerance: expected at least 1e-10, got {tol!r}")
        object.__setattr__(self, "tolerance", tol)
        if self.max_iter > 1_000_000:
            raise ParameterError(f"{s}.max_iter: expected at most 1000000, got {self.max_iter}")
        object.__setattr__(self, "deadline", number(self.deadline, f"{s}.deadline",
                                                    positive=True, allow_inf=True))

    # -- limits ----------------------------------------------------------------------------
    def limits(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration) limits per DOF x y z roll pitch yaw, (6,) each."""
        return (np.array(self.position_limit + self.angle_limit),
                np.array(self.velocity_limit + self.rate_limit),
                np.array(self.acceleration_limit + self.angular_acceleration_limit))

    @classmethod
    def for_platform(cls, platform, *, share=DEFAULT_SHARE, leg_margin=0.01, legs=False,
                     **fields) -> MPCParams:
        """An ``[mpc]`` section whose envelope is a conservative box inside ``platform``'s reach.

        The box is ``s * share * excursion`` (and likewise for velocity and acceleration with
        the per-DOF capacities), with the largest ``s <= 1`` such that at every point of the
        3^6 grid of corners, edge and face centres of the position box every leg keeps
        ``leg_margin`` (fraction of the stroke) to its ends, and, over all sign combinations of
        the velocity box, the leg velocity and acceleration (the latter with the velocity-square
        term) stay within the actuators' limits. ``share`` (6, >0, <=1) gives some DOF a larger
        part of the workspace than others. ``fields`` set the other parameters.

        ``legs=True``: the box is the per-DOF excursion (times ``share``) and the legs' strokes
        bound the pose through the linearised polytope of :func:`leg_polytope` instead, so one
        DOF alone may use far more than its share of a box whose every corner is reachable.
        """
        if legs:
            p, v, a, J, lo, hi = leg_polytope(platform, share=share, leg_margin=leg_margin)
            fields = {"leg_jacobian": tuple(J.ravel()), "leg_range": (*lo, *hi), **fields}
        else:
            p, v, a = platform_box(platform, share=share, leg_margin=leg_margin)
        return cls(position_limit=tuple(p[:3]), angle_limit=tuple(p[3:]),
                   velocity_limit=tuple(v[:3]), rate_limit=tuple(v[3:]),
                   acceleration_limit=tuple(a[:3]), angular_acceleration_limit=tuple(a[3:]),
                   **fields)

    # -- the family hook --------------------------------------------------------------------
    def run(self, params, trajectory, *, vehicle_rates=None) -> CueingResult:
        """Run over a whole trajectory (``vehicle_rates`` unused: the canal reference is the
        vehicle's body rate)."""
        eng = _Engine(self, trajectory.dt)
        if self.mode == "preview":
            return eng.run(trajectory, preview=True)
        return eng.run(trajectory, preview=False)

    def stream(self, params, dt, initial_attitude=(0.0, 0.0, 0.0)) -> MPCStream:
        if self.mode == "preview":
            raise ParameterError("mpc.mode = 'preview' needs the log's future: it runs in batch "
                                 "only (use mode = 'causal' for streaming)")
        return MPCStream(self, dt)

    def channel_polynomials(self, params) -> dict[str, tuple[str, np.ndarray]]:
        """Closed loop of the unconstrained MPC law per channel: the characteristic polynomial
        of ``A - B K`` (discrete), mapped to the s-plane by the bilinear map
        ``s = (2/h)(z - 1)/(z + 1)`` (|z| < 1 iff Re s < 0), so Routh-Hurwitz applies.

        The closed loop's modes span four decades (the canal's 30 s adaptation to the
        step's 2/h), beyond what a Routh table of one polynomial resolves in floating point; so
        each channel's polynomial is given as factors ``mpc.CHANNEL.1`` (slowest modes),
        ``.2`` ..., each a product of conjugate-closed root groups spanning at most a factor
        100 in magnitude. Their product is the channel's characteristic polynomial.
        """
        model = _model(self)
        out = {}
        h = self.step
        for ch in model.channels:
            z = np.linalg.eigvals(ch.Ad - ch.Bd @ ch.K)
            s = (2.0 / h) * (z - 1.0) / (z + 1.0)
            for k, group in enumerate(_root_groups(s), start=1):
                out[f"mpc.{ch.name}.{k}"] = (ch.group, np.real(np.poly(group)))
        return out

    def space_dims(self, params) -> list[tuple]:
        """What ``optimize`` tunes, every weight on a log scale (decades, not units, matter).

        The cost is invariant to scaling all of a channel's weights together, so the
        perceived-force weights ``weight_force`` stay fixed and everything is tuned relative to
        them: the tilt-perception weights ``weight_rate.x, .y`` (roll, pitch; 0.1-10), the position,
        velocity and angle penalties per axis (0.01-10) and, with ``reference = "decay"``, the
        prediction's time constant ``reference_tau`` (0.1-5 s). Horizon, step, blocks,
        envelope and constraints are not tuned (they are the platform's and the real-time
        budget's).
        """
        dims = [(f"mpc.weight_rate.{ax}", 0.1, 10.0, True) for ax in "xy"]
        for key in ("penalty_position", "penalty_velocity", "penalty_angle"):
            dims += [(f"mpc.{key}.{ax}", 0.01, 10.0, True) for ax in "xyz"]
        if self.reference == "decay":
            dims.append(("mpc.reference_tau", 0.1, 5.0, True))
        return dims


def _root_groups(roots, ratio: float = 100.0) -> list[np.ndarray]:
    """Split roots into groups of magnitude within ``ratio`` of the group's smallest, keeping a
    conjugate pair together (sorted by magnitude, a pair is adjacent)."""
    r = np.asarray(roots, dtype=complex)
    r = r[np.lexsort((r.imag, np.abs(r)))]
    groups, cur = [], []
    i = 0
    while i < r.size:
        item = [r[i]]
        if abs(r[i].imag) > 1e-12 * max(1.0, abs(r[i])) and i + 1 < r.size:
            item.append(r[i + 1])
            i += 1
        i += 1
        if cur and abs(item[0]) > ratio * max(abs(cur[0]), 1e-300):
            groups.append(np.array(cur))
            cur = []
        cur += item
    if cur:
        groups.append(np.array(cur))
    return groups


# -- the envelope of a platform ------------------------------------------------------------

def platform_box(platform, *, share=DEFAULT_SHARE, leg_margin=0.01):
    """(position, velocity, acceleration) per-DOF box inside ``platform``'s reach, (6,) each.

    See :meth:`MPCParams.for_platform`.
    """
    from washout.platform import joint_pose, leg_lengths

    sh = np.array(numbers(share, "share", n=6, positive=True))
    if np.any(sh > 1):
        raise ParameterError(f"share: expected fractions in (0, 1], got {tuple(sh)}")
    lm = number(leg_margin, "leg_margin", nonneg=True)
    exc = np.asarray(platform.excursion) * sh
    vel = np.asarray(platform.velocity) * sh
    acc = np.asarray(platform.acceleration) * sh
    grid = np.array(np.meshgrid(*[[-1.0, 0.0, 1.0]] * 6, indexing="ij")).reshape(6, -1).T
    lo = platform.leg_min + lm * platform.stroke
    hi = platform.leg_max - lm * platform.stroke

    def legs(q):
        return leg_lengths(platform, joint_pose(platform, q))

    def inside(s):
        L = legs(grid * exc * s)
        return bool(np.all((L >= lo) & (L <= hi)))

    a_, b_ = 0.0, 1.0
    if not inside(1.0):
        for _ in range(40):
            m = 0.5 * (a_ + b_)
            a_, b_ = (m, b_) if inside(m) else (a_, m)
        s_p = a_
    else:
        s_p = 1.0
    if s_p <= 0:
        raise ParameterError(f"platform {platform.name!r}: no box of poses is reachable")
    pbox = exc * s_p
    q = grid * pbox
    eps = 1e-5
    # Jacobian columns by central differences: dL/dq_j at every grid point (M, 6 legs, 6 dofs)
    J = np.stack([(legs(q + eps * e) - legs(q - eps * e)) / (2 * eps) for e in np.eye(6)],
                 axis=-1)
    absJ = np.abs(J)
    lv_max = platform.leg_velocity_max * (1 - lm)
    s_v = min(1.0, lv_max / float((absJ @ vel).max()))
    vbox = vel * s_v
    # velocity-square term v' H v of every leg, over the sign corners of the velocity box
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * 6, indexing="ij")).reshape(6, -1).T
    quad = 0.0
    L0 = legs(q)
    for sv in signs:
        d = sv * vbox * 1e-3
        second = (legs(q + d) + legs(q - d) - 2 * L0) / 1e-6
        quad = max(quad, float(np.abs(second).max()))
    la_max = platform.leg_acceleration_max * (1 - lm)
    room = la_max - quad
    if room <= 0:
        raise ParameterError(f"platform {platform.name!r}: the velocity box leaves no "
                             "acceleration to the legs")
    s_a = min(1.0, room / float((absJ @ acc).max()))
    return pbox, vbox, acc * s_a


def leg_polytope(platform, *, share=(1.0,) * 6, leg_margin=0.01):
    """Box and linearised leg-stroke polytope of ``platform``:
    ``(position, velocity, acceleration, J, lower, upper)``.

    Position: the per-DOF excursion times ``share``, intersected with
    ``lower <= J q <= upper``, ``J`` the legs' Jacobian at neutral (central differences). The
    legs' lengths are convex-ish in the pose, so the bounds are the strokes (less
    ``leg_margin`` of the stroke) minus the largest (plus the smallest) departure
    ``L(q) - L0 - J q`` over the 3^6 grid of the box. Velocity and acceleration: boxes as in
    :func:`platform_box`, over the grid points whose legs are within their strokes.
    """
    from washout.platform import joint_pose, leg_lengths

    sh = np.array(numbers(share, "share", n=6, positive=True))
    lm = number(leg_margin, "leg_margin", nonneg=True)
    exc = np.asarray(platform.excursion) * sh
    vel = np.asarray(platform.velocity) * sh
    acc = np.asarray(platform.acceleration) * sh

    def legs(q):
        return leg_lengths(platform, joint_pose(platform, q))

    grid = np.array(np.meshgrid(*[[-1.0, -0.5, 0.0, 0.5, 1.0]] * 6, indexing="ij"))
    q = grid.reshape(6, -1).T * exc
    eps = 1e-6
    L0 = legs(np.zeros(6))
    J0 = np.stack([(legs(eps * e) - legs(-eps * e)) / (2 * eps) for e in np.eye(6)], axis=-1)
    rng = np.random.default_rng(0)  # and random points of the box, for the polytope's faces
    q = np.vstack([q, rng.uniform(-1, 1, (5_000, 6)) * exc])
    L = legs(q)
    lin = q @ J0.T
    err = L - L0 - lin
    lo_s = platform.leg_min + lm * platform.stroke
    hi_s = platform.leg_max - lm * platform.stroke
    # the departure from linear grows away from neutral: take it over the points inside the
    # polytope it defines (a fixed point, from the points inside the strokes)
    inside = np.all((L >= lo_s) & (L <= hi_s), axis=1)
    for _ in range(20):
        upper = hi_s - L0 - err[inside].max(axis=0)
        lower = lo_s - L0 - err[inside].min(axis=0)
        new = np.all((lin >= lower) & (lin <= upper), axis=1)
        if np.array_equal(new, inside) or not new.any():
            break
        inside = inside | new
    if np.any(upper <= 0) or np.any(lower >= 0):
        raise ParameterError(f"platform {platform.name!r}: the legs' curvature over the box "
                             "leaves no linear range; lower the share")
    # velocity and acceleration over the reachable points of the corner/edge/face grid
    g3 = np.array(np.meshgrid(*[[-1.0, 0.0, 1.0]] * 6, indexing="ij")).reshape(6, -1).T * exc
    L3 = legs(g3)
    qr = g3[np.all((L3 >= lo_s) & (L3 <= hi_s), axis=1)]
    J = np.stack([(legs(qr + 1e-5 * e) - legs(qr - 1e-5 * e)) / 2e-5 for e in np.eye(6)],
                 axis=-1)
    absJ = np.abs(J)
    s_v = min(1.0, platform.leg_velocity_max * (1 - lm) / float((absJ @ vel).max()))
    vbox = vel * s_v
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * 6, indexing="ij")).reshape(6, -1).T
    Lr = legs(qr)
    quad = 0.0
    for sv in signs:
        d = sv * vbox * 1e-3
        quad = max(quad, float(np.abs((legs(qr + d) + legs(qr - d) - 2 * Lr) / 1e-6).max()))
    room = platform.leg_acceleration_max * (1 - lm) - quad
    if room <= 0:
        raise ParameterError(f"platform {platform.name!r}: the velocity box leaves no "
                             "acceleration to the legs")
    s_a = min(1.0, room / float((absJ @ acc).max()))
    return exc, vbox, acc * s_a, J0, lower, upper


# -- the prediction model ---------------------------------------------------------------------

def _block_lengths(n: int, nb: int) -> list[int]:
    """``nb`` integer block lengths >= 1 summing to ``n``, the first 1, growing geometrically."""
    if nb == 1:
        return [n]
    lo, hi = 1.0, float(n)
    for _ in range(100):  # ratio r with sum r^k (k < nb) = n
        r = 0.5 * (lo + hi)
        total = nb if r == 1 else (r**nb - 1) / (r - 1)
        lo, hi = (r, hi) if total < n else (lo, r)
    r = 0.5 * (lo + hi)
    edges = np.round(np.concatenate([[0.0], np.cumsum(r ** np.arange(nb))]) * n
                     / ((r**nb - 1) / (r - 1) if r != 1 else nb)).astype(int)
    edges[-1] = n
    for k in range(1, nb + 1):  # every block at least one step
        edges[k] = max(edges[k], edges[k - 1] + 1)
    for k in range(nb - 1, 0, -1):
        edges[k] = min(edges[k], edges[k + 1] - 1)
    return [int(b - a) for a, b in zip(edges[:-1], edges[1:], strict=True)]


@dataclass(eq=False)
class _Channel:
    name: str
    group: str
    dofs: tuple
    sensors: tuple          # indices into _SENSORS
    Ad: np.ndarray
    Bd: np.ndarray
    Ed: np.ndarray
    Cy: np.ndarray
    Dy: np.ndarray
    Fy: np.ndarray
    sensor_ss: list         # (slice, A, B) per sensor, for the initial steady state
    H: np.ndarray = None
    Gx: np.ndarray = None
    Grc: np.ndarray = None  # causal: reference held (nU, ns)
    Grf: np.ndarray = None  # preview: (nU, N * ns)
    K: np.ndarray = None    # unconstrained first move u0 = -K x - Kr r
    Aineq: np.ndarray = None
    Lx: np.ndarray = None
    lo: np.ndarray = None
    hi: np.ndarray = None
    tilt_rows: list = None  # (row, dof, k) velocity rows of roll/pitch: reference-dependent
    pos_rows: dict = None   # (k, dof) -> position row


def _sensor_ss(kind: str, axis: int):
    z = otolith_zpk(OtolithParams()) if kind == "otolith" else canal_zpk(CanalParams(), axis)
    A, B, C, D = signal.zpk2ss(np.real_if_close(z.z), np.real_if_close(z.p), z.k)
    return (np.real(A), np.real(B), np.real(C), np.real(D))


def sensor_state_space(name: str):
    """Continuous state space ``(A, B, C, D)`` of the vestibular model of sensor ``name``
    (``fx`` .. ``wz``), from the ZPKs of :mod:`washout.perception` by ``zpk2ss``."""
    i = _SENSORS.index(name)
    return _sensor_ss("otolith" if i < 3 else "canal", i % 3)


def _build_channel(p: MPCParams, spec) -> _Channel:
    name, dofs, sensors, group = spec
    h = p.step
    nd = len(dofs)
    ss = [_sensor_ss(kind, axis) for _, kind, axis, _ in sensors]
    nx = 2 * nd + sum(s[0].shape[0] for s in ss)
    ns = len(sensors)
    Ac = np.zeros((nx, nx))
    Bc = np.zeros((nx, nd))
    Ec = np.zeros((nx, ns))
    Cy = np.zeros((ns, nx))
    Dy = np.zeros((ns, nd))
    Fy = np.zeros((ns, ns))
    for i in range(nd):
        Ac[2 * i, 2 * i + 1] = 1.0
        Bc[2 * i + 1, i] = 1.0
    off = 2 * nd
    sensor_ss = []
    for j, ((_, _, _, felt), (A, B, C, D)) in enumerate(zip(sensors, ss, strict=True)):
        m = A.shape[0]
        sl = slice(off, off + m)
        b = B[:, 0]
        Ac[sl, sl] = A
        sig_x = np.zeros(nx)   # felt signal = sig_x . x + sig_u . u
        sig_u = np.zeros(nd)
        for (kind, dof), c in felt.items():
            i = dofs.index(dof)
            if kind == "a":
                sig_u[i] += c
            else:
                sig_x[2 * i + (kind == "v")] += c
        Ac[sl, :] += np.outer(b, sig_x)
        Bc[sl, :] += np.outer(b, sig_u)
        Ec[sl, j] = -b
        Cy[j, sl] = C[0]
        Cy[j, :] += D[0, 0] * sig_x
        Dy[j, :] = D[0, 0] * sig_u
        Fy[j, j] = -D[0, 0]
        sensor_ss.append((sl, A, b))
        off += m
    # exact zero-order-hold discretisation of the augmented model
    nu = nd + ns
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx] = Ac
    M[:nx, nx:nx + nd] = Bc
    M[:nx, nx + nd:] = Ec
    Md = linalg.expm(M * h)
    Ad, Bd, Ed = Md[:nx, :nx], Md[:nx, nx:nx + nd], Md[:nx, nx + nd:]
    return _Channel(name, group, dofs, tuple(s[0] for s in sensors), Ad, Bd, Ed, Cy, Dy, Fy,
                    sensor_ss)


def _condense(p: MPCParams, ch: _Channel, lens: list[int]):
    """Cost and constraint matrices of the blocked, condensed QP of one channel."""
    h = p.step
    N = sum(lens)
    nb = len(lens)
    nd, ns, nx = len(ch.dofs), len(ch.sensors), ch.Ad.shape[0]
    nU = nd * nb
    block_of = np.repeat(np.arange(nb), lens)
    Plim, Vlim, Alim = (np.where(np.isfinite(x), x, 1.0) for x in p.limits())
    thr = np.array([THRESHOLDS[s] for s in _SENSORS])
    w_s = np.array(p.weight_force + p.weight_rate)
    wp = np.array(p.penalty_position + p.penalty_angle)
    wv = np.array(p.penalty_velocity + p.penalty_rate)
    wa = np.array(p.penalty_acceleration + p.penalty_angular_acceleration)

    def sel(j):
        S = np.zeros((nd, nU))
        b = block_of[j]
        S[:, b * nd:(b + 1) * nd] = np.eye(nd)
        return S

    # predicted states X_k = Px_k x0 + Pu_k U + Pr_k R (+ Prc_k r held), k = 0..N
    Px = [np.eye(nx)]
    Pu = [np.zeros((nx, nU))]
    Prc = [np.zeros((nx, ns))]
    Pr = [np.zeros((nx, N * ns))]
    for j in range(N):
        Px.append(ch.Ad @ Px[-1])
        Pu.append(ch.Ad @ Pu[-1] + ch.Bd @ sel(j))
        Prc.append(ch.Ad @ Prc[-1] + ch.Ed)
        Tj = np.zeros((ns, N * ns))
        Tj[:, j * ns:(j + 1) * ns] = np.eye(ns)
        Pr.append(ch.Ad @ Pr[-1] + ch.Ed @ Tj)
    # cost rows: (weight, x-part, U-part, held-r part, future-R part)
    rows = []
    for k in range(N):
        S = sel(k)
        Tk = np.zeros((ns, N * ns))
        Tk[:, k * ns:(k + 1) * ns] = np.eye(ns)
        for j, s in enumerate(ch.sensors):
            wt = h * w_s[s] / thr[s] ** 2
            rows.append((wt, ch.Cy[j] @ Px[k], ch.Cy[j] @ Pu[k] + ch.Dy[j] @ S,
                         ch.Cy[j] @ Prc[k] + ch.Fy[j], ch.Cy[j] @ Pr[k] + ch.Fy[j] @ Tk))
        for i, d in enumerate(ch.dofs):
            rows.append((h * wa[d] / Alim[d] ** 2, np.zeros(nx), S[i], np.zeros(ns),
                         np.zeros(N * ns)))
            for c, wgt, lim in ((2 * i, wp[d], Plim[d]), (2 * i + 1, wv[d], Vlim[d])):
                rows.append((h * wgt / lim**2, Px[k + 1][c], Pu[k + 1][c], Prc[k + 1][c],
                             Pr[k + 1][c]))
    w = np.array([r[0] for r in rows])
    Mx = np.array([r[1] for r in rows])
    Mu = np.array([r[2] for r in rows])
    Mrc = np.array([r[3] for r in rows])
    Mr = np.array([r[4] for r in rows])
    WMu = Mu * w[:, None]
    ch.H = 2 * (Mu.T @ WMu) + 1e-9 * np.eye(nU)
    ch.Gx = 2 * (WMu.T @ Mx)
    ch.Grc = 2 * (WMu.T @ Mrc)
    ch.Grf = 2 * (WMu.T @ Mr)
    # constraints: states at every block end (velocity is piecewise linear: exact there)
    keep = 1.0 - p.margin
    ends = np.cumsum(lens)
    A_rows, L_rows, lo, hi, tilt = [], [], [], [], []
    pos_rows = {}
    for k in ends:
        for i, d in enumerate(ch.dofs):
            for c, lim in ((2 * i, Plim[d]), (2 * i + 1, Vlim[d])):
                r = len(A_rows)
                if c % 2 == 0:
                    pos_rows[(int(k), d)] = r
                A_rows.append(Pu[k][c])
                L_rows.append(Px[k][c])
                bound = lim * keep if math.isfinite(p.limits()[c % 2][d]) else 1e9
                if c % 2 == 1 and k == N and p.terminal_rest:  # terminal: at rest
                    lo.append(0.0)
                    hi.append(0.0)
                else:
                    lo.append(-bound)
                    hi.append(bound)
                if c % 2 == 1 and d in (3, 4) and not (k == N and p.terminal_rest):
                    tilt.append((r, d, int(k), bound))
    for b in range(nb):
        for i, d in enumerate(ch.dofs):
            row = np.zeros(nU)
            row[b * nd + i] = 1.0
            A_rows.append(row)
            L_rows.append(np.zeros(nx))
            bound = Alim[d] * keep if math.isfinite(p.limits()[2][d]) else 1e9
            lo.append(-bound)
            hi.append(bound)
    ch.Aineq = np.array(A_rows)
    ch.Lx = np.array(L_rows)
    ch.lo = np.array(lo)
    ch.hi = np.array(hi)
    ch.tilt_rows = tilt
    ch.pos_rows = pos_rows
    # the law where no inequality binds (the terminal rest rows are equalities and stay):
    # KKT [H E'; E 0] [U; lam] = [-Gx x; -Ex x]  ->  first move u0 = -K x (+ reference terms)
    eq = np.flatnonzero((ch.lo == 0) & (ch.hi == 0))
    E, Ex = ch.Aineq[eq], ch.Lx[eq]
    kkt = np.block([[ch.H, E.T], [E, np.zeros((eq.size, eq.size))]])
    sol = np.linalg.solve(kkt, np.vstack([ch.Gx, Ex]))
    ch.K = sol[:nd]


@dataclass(eq=False)
class _Model:
    params: MPCParams
    channels: list
    lens: list
    N: int
    nx: int
    nU: int
    # stacked (block-diagonal) matrices of all channels
    Ad: np.ndarray
    Bd: np.ndarray
    Ed: np.ndarray
    Gx: np.ndarray
    Grc: np.ndarray
    Grf: np.ndarray
    Lx: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    H: sp.csc_matrix
    Aineq: sp.csc_matrix
    pos_idx: np.ndarray     # state index of p per DOF (6,)
    vel_idx: np.ndarray
    in_idx: np.ndarray      # column of Bd per DOF (6,)
    dof_blocks: np.ndarray  # (nb, 6) U index of each block's move per DOF
    tilt_rows: list         # (row, dof, k, bound) in the stacked constraints
    sensor_init: list       # (state slice, A, b, sensor index)
    sens_of_ref: np.ndarray  # reference columns (6: fx..wz) -> stacked E columns
    decay: np.ndarray = None  # causal "decay": the predicted input r_k = decay[k] r_0 (N,)
    Grd: np.ndarray = None    # causal "decay": Grf with that prediction, (nU, 6)


@lru_cache(maxsize=32)
def _model(p: MPCParams) -> _Model:
    n = round(p.horizon / p.step)
    lens = _block_lengths(n, p.blocks)
    chans = []
    for spec in _CHANNELS:
        ch = _build_channel(p, spec)
        _condense(p, ch, lens)
        chans.append(ch)
    nb = len(lens)
    nx = sum(c.Ad.shape[0] for c in chans)
    nU = sum(c.H.shape[0] for c in chans)
    pos_idx = np.zeros(6, int)
    vel_idx = np.zeros(6, int)
    in_idx = np.zeros(6, int)
    dof_blocks = np.zeros((nb, 6), int)
    tilt_rows, sensor_init, ref_cols = [], [], []
    ox = ou = orow = oi = 0
    for c in chans:
        nd = len(c.dofs)
        for i, d in enumerate(c.dofs):
            pos_idx[d], vel_idx[d] = ox + 2 * i, ox + 2 * i + 1
            in_idx[d] = oi + i
            dof_blocks[:, d] = ou + np.arange(nb) * nd + i
        for sl, A, b in c.sensor_ss:
            sensor_init.append((slice(ox + sl.start, ox + sl.stop), A, b))
        tilt_rows += [(orow + r, d, k, bd) for r, d, k, bd in c.tilt_rows]
        ref_cols += list(c.sensors)
        ox += c.Ad.shape[0]
        ou += c.H.shape[0]
        oi += nd
        orow += c.Aineq.shape[0]
    bd = linalg.block_diag
    Grf = np.zeros((nU, n * 6))  # preview: future reference (N, 6) flattened row-major
    ou = 0
    for c in chans:
        ns = len(c.sensors)
        nUc = c.H.shape[0]
        for j, s in enumerate(c.sensors):
            Grf[ou:ou + nUc, s::6] = c.Grf[:, j::ns]
        ou += nUc
    Aall = bd(*[c.Aineq for c in chans])
    Lall = bd(*[c.Lx for c in chans])
    lo_all = np.concatenate([c.lo for c in chans])
    hi_all = np.concatenate([c.hi for c in chans])
    if p.leg_jacobian:  # lower <= J q_k <= upper at every block end (couples the channels)
        J = np.array(p.leg_jacobian).reshape(6, 6)
        lo_leg, hi_leg = np.array(p.leg_range[:6]), np.array(p.leg_range[6:])
        keep = 1.0 - p.margin
        offs = np.cumsum([0] + [c.Aineq.shape[0] for c in chans])
        rows = {}
        for c, o in zip(chans, offs, strict=False):
            for key, r in c.pos_rows.items():
                rows[key] = o + r
        extra_A, extra_L = [], []
        for k in np.cumsum(lens):
            idx = [rows[(int(k), d)] for d in range(6)]
            extra_A.append(J @ Aall[idx])
            extra_L.append(J @ Lall[idx])
        Aall = np.vstack([Aall, *extra_A])
        Lall = np.vstack([Lall, *extra_L])
        lo_all = np.concatenate([lo_all, np.tile(lo_leg * keep, len(lens))])
        hi_all = np.concatenate([hi_all, np.tile(hi_leg * keep, len(lens))])
    E = bd(*[c.Ed for c in chans])
    Grc = bd(*[c.Grc for c in chans])
    # map the 6-vector reference (fx fy fz wx wy wz) onto the stacked reference columns
    R6 = np.zeros((len(ref_cols), 6))
    for j, s in enumerate(ref_cols):
        R6[j, s] = 1.0
    sensor_init = [(sl, A, b, s) for (sl, A, b), s in zip(sensor_init, ref_cols, strict=True)]
    decay = Grd = None
    if p.reference == "decay":
        decay = reference_profile(p)
        Grd = Grf @ np.kron(decay[:, None], np.eye(6))  # future (N*6) = decay (x) r0
    return _Model(
        params=p, channels=chans, lens=lens, N=n, nx=nx, nU=nU,
        Ad=bd(*[c.Ad for c in chans]), Bd=bd(*[c.Bd for c in chans]), Ed=E @ R6,
        Gx=bd(*[c.Gx for c in chans]), Grc=Grc @ R6, Grf=Grf,
        Lx=Lall, lo=lo_all, hi=hi_all,
        H=sp.csc_matrix(np.triu(bd(*[c.H for c in chans]))),
        Aineq=sp.csc_matrix(Aall),
        pos_idx=pos_idx, vel_idx=vel_idx, in_idx=in_idx, dof_blocks=dof_blocks,
        tilt_rows=tilt_rows, sensor_init=sensor_init, sens_of_ref=R6, decay=decay, Grd=Grd,
    )


def reference_profile(p: MPCParams) -> np.ndarray:
    """Causal prediction of the input over the horizon as a factor of the present one, (N,):
    1 (``hold``), or 1 for ``reference_hold`` s then ``exp(-(t - hold) / reference_tau)``
    (``decay``), at the control steps ``t = k step``."""
    n = round(p.horizon / p.step)
    if p.reference == "hold":
        return np.ones(n)
    t = np.arange(n) * p.step
    return np.exp(-np.maximum(t - p.reference_hold, 0.0) / p.reference_tau)


# -- the controller ---------------------------------------------------------------------------

@dataclass
class MPCStats:
    """Counters and solve times of one run or stream.

    ``solves``: QPs solved; ``fallbacks``: ticks whose QP failed or was late (the previous
    plan's next move, then braking, was applied instead); ``guarded``: ticks where the
    braking-distance guard replaced the move; ``solve_times``: wall time per QP, s.
    """

    solves: int = 0
    fallbacks: int = 0
    guarded: int = 0
    solve_times: list = dataclasses.field(default_factory=list)

    def percentiles(self) -> dict[str, float]:
        t = np.asarray(self.solve_times) if self.solve_times else np.zeros(1)
        return {"p50": float(np.percentile(t, 50)), "p99": float(np.percentile(t, 99)),
                "max": float(t.max())}


#: Solver outcomes whose move is used (an inaccurate one still passes the guard).
_ACCEPT = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)


class _Controller:
    """One MPC instance: state, QP, fallback and guard, at the control step."""

    def __init__(self, p: MPCParams):
        self.p = p
        self.m = m = _model(p)
        self.h = p.step
        self.x = np.zeros(m.nx)
        P, V, A = p.limits()
        self.P = np.where(np.isfinite(P), P * (1 - 0.5 * p.margin), np.inf)
        self.V = np.where(np.isfinite(V), V, np.inf)
        self.A = np.where(np.isfinite(A), A * (1 - p.margin), 1e3)
        self.thr = np.array(p.tilt_rate_limit)
        self.J = np.array(p.leg_jacobian).reshape(6, 6) if p.leg_jacobian else None
        if self.J is not None:
            keep = 1 - 0.5 * p.margin
            self.leg_lo = np.array(p.leg_range[:6]) * keep
            self.leg_hi = np.array(p.leg_range[6:]) * keep
        self.qp = osqp.OSQP()
        # a fixed adaptive-rho interval (OSQP's default adapts on measured time) keeps runs
        # reproducible, so the stream equals the batch run
        settings = dict(verbose=False, warm_starting=True, polishing=False, eps_abs=p.tolerance,
                        eps_rel=p.tolerance, max_iter=p.max_iter, check_termination=10,
                        adaptive_rho_interval=25)
        if math.isfinite(p.deadline):
            settings["time_limit"] = p.deadline
        self.qp.setup(m.H, np.zeros(m.nU), m.Aineq, m.lo.copy(), m.hi.copy(), **settings)
        self.plan = None  # (N, 6) accelerations of the last accepted plan
        self.plan_k = 0
        self.stats = MPCStats()
        self.started = False
        self._t_rows = np.array([r for r, *_ in m.tilt_rows], int)
        self._t_dof = np.array([d for _, d, _, _ in m.tilt_rows], int)
        self._t_k = np.array([k for *_, k, _ in m.tilt_rows], int)
        self._t_bound = np.array([b for *_, b in m.tilt_rows])
        self._t_reach = self.A[self._t_dof] * (1 - p.margin) * self._t_k * self.h

    def start(self, r6):
        """Platform at neutral and at rest; perception-error states at the steady state of
        the initial error (the vehicle's first sample held forever, as the filters do)."""
        for sl, A, b, s in self.m.sensor_init:
            self.x[sl] = -np.linalg.solve(A, b) * (-r6[s])
        self.started = True

    def tick(self, r6: np.ndarray, future: np.ndarray | None = None) -> np.ndarray:
        """One control step with the current reference (6,), or the future one (N, 6)."""
        m = self.m
        if not self.started:
            self.start(r6)
        x = self.x
        if future is None and m.Grd is not None:  # causal, the input decaying
            q = m.Gx @ x + m.Grd @ r6
            w_tilt = r6[self._t_dof] * m.decay[np.minimum(self._t_k, m.N - 1)]
        elif future is None:  # causal, the input held
            q = m.Gx @ x + m.Grc @ r6
            w_tilt = np.broadcast_to(r6[self._t_dof], self._t_dof.shape)
        else:
            q = m.Gx @ x + m.Grf @ future.reshape(-1)
            w_tilt = future[np.minimum(self._t_k, m.N - 1), self._t_dof]
        off = m.Lx @ x
        lo = m.lo - off
        hi = m.hi - off
        if len(self._t_rows):
            thr = self.thr[self._t_dof - 3]
            b = self._t_bound
            t_lo = np.maximum(-b, np.minimum(0.0, w_tilt) - thr)
            t_hi = np.minimum(b, np.maximum(0.0, w_tilt) + thr)
            # where the vehicle's rate fell faster than the platform may follow, widen the
            # bound to what the angular acceleration reaches by then (else: infeasible)
            w0 = x[m.vel_idx[self._t_dof]]
            reach = self._t_reach
            t_hi = np.maximum(t_hi, w0 - reach)
            t_lo = np.minimum(t_lo, w0 + reach)
            lo[self._t_rows] = t_lo - off[self._t_rows]
            hi[self._t_rows] = t_hi - off[self._t_rows]
        self.qp.update(q=q, l=lo, u=hi)
        t0 = time.perf_counter()
        res = self.qp.solve(raise_error=False)
        self.stats.solve_times.append(time.perf_counter() - t0)
        self.stats.solves += 1
        if res.info.status_val in _ACCEPT:
            U = res.x
            self.plan = U[m.dof_blocks][np.repeat(np.arange(len(m.lens)), m.lens)]  # (N, 6)
            self.plan_k = 0
            a = self.plan[0].copy()
        else:
            self.stats.fallbacks += 1
            if self.plan is not None and self.plan_k + 1 < m.N:
                self.plan_k += 1
                a = self.plan[self.plan_k].copy()
            else:  # brake to rest, then hold
                self.plan = None
                a = -x[m.vel_idx] / self.h
        a = self._guard(a)
        u = np.zeros(m.Bd.shape[1])
        u[m.in_idx] = a
        self.x = m.Ad @ x + m.Bd @ u + m.Ed @ r6
        return a

    def _guard(self, a):
        """Clip to the acceleration box; brake where the next state could not stop in time."""
        m, h = self.m, self.h
        a = np.clip(a, -self.A, self.A)
        p = self.x[m.pos_idx]
        v = self.x[m.vel_idx]
        p1 = p + v * h + 0.5 * a * h * h
        v1 = v + a * h
        stop = p1 + v1 * np.abs(v1) / (2 * self.A)
        bad = (np.abs(stop) > self.P) | (np.abs(v1) > self.V)
        if self.J is not None:
            # every DOF braking from (p1, v1) stays between p1 and its stop point: the legs'
            # linear range must hold over that whole box, else brake them all (the stop
            # points do not move under braking, so the box only shrinks)
            jp, js = self.J * p1, self.J * stop
            hi = np.maximum(jp, js).sum(axis=1)
            lo = np.minimum(jp, js).sum(axis=1)
            if np.any(hi > self.leg_hi) or np.any(lo < self.leg_lo):
                bad[:] = True
        if bad.any():
            self.stats.guarded += 1
            brake = -np.clip(v / h, -self.A, self.A)
            a = np.where(bad, brake, a)
        return a

    def state(self):
        m = self.m
        return self.x[m.pos_idx].copy(), self.x[m.vel_idx].copy()


class MPCStream:
    """Streaming MPC: ``step(f, w) -> CueStep`` at the log's ``dt``; the QP runs every
    ``params.step`` (ticks in [t_i, t_{i+1}) use sample i; the pose between ticks is the exact
    double-integrator motion under the held acceleration). Equal to ``mode = "causal"`` runs."""

    def __init__(self, p: MPCParams, dt: float):
        self.dt = number(dt, "dt", positive=True)
        self.ctl = _Controller(p)
        self.h = p.step
        self._i = 0
        self._next_tick = 0  # index of the next tick
        self._r_prev = None
        self._seg = None     # (p, v, a, t_tick) of the current segment

    @property
    def stats(self) -> MPCStats:
        return self.ctl.stats

    def _reference(self, f, w) -> np.ndarray:
        return np.array([f[0] - F_REST[0], f[1] - F_REST[1], f[2] - F_REST[2],
                         w[0], w[1], w[2]], dtype=float)

    def advance(self, r6, future_of=None):
        """Run the ticks up to this sample's time; ``future_of(tick time)`` gives (N, 6)."""
        t = self._i * self.dt
        eps = 1e-9 * self.h
        while self._next_tick * self.h <= t + eps:
            tt = self._next_tick * self.h
            r = r6 if (tt >= t - eps or self._r_prev is None) else self._r_prev
            p, v = self.ctl.state()
            fut = None if future_of is None else future_of(tt)
            a = self.ctl.tick(r, fut)
            self._seg = (p, v, a, tt)
            self._next_tick += 1
        p, v, a, tt = self._seg
        tau = t - tt
        pos = p + v * tau + 0.5 * a * tau * tau
        vel = v + a * tau
        self._r_prev = r6
        self._i += 1
        return pos, vel, a

    def step(self, f, w) -> CueStep:
        """Advance one sample with vehicle specific force ``f`` and body rates ``w``."""
        pos, vel, a = self.advance(self._reference(f, w))
        ff, wf = felt_in_simulator(a[:3], pos[3:], vel[3:])
        return CueStep(pose=tuple(pos.tolist()), acceleration=tuple(a[:3].tolist()),
                       euler_rates=tuple(vel[3:].tolist()),
                       felt_specific_force=tuple(ff.tolist()),
                       felt_angular_velocity=tuple(wf.tolist()))


class _Engine:
    def __init__(self, p: MPCParams, dt: float):
        self.p = p
        self.dt = dt
        self.stats = None

    def run(self, trajectory, *, preview: bool) -> CueingResult:
        n = trajectory.n
        if n < 1:
            raise TrajectoryError("mpc: expected a trajectory with at least one sample")
        s = MPCStream(self.p, trajectory.dt)
        ref = np.column_stack([trajectory.specific_force - F_REST, trajectory.angular_velocity])
        future_of = None
        if preview:
            N, h, dt = s.ctl.m.N, self.p.step, trajectory.dt
            offsets = np.arange(N) * h

            def future_of(tt):
                idx = np.floor((tt + offsets) / dt + 1e-9).astype(int)
                return ref[np.clip(idx, 0, n - 1)]

        pose = np.empty((n, 6))
        vel = np.empty((n, 6))
        acc = np.empty((n, 6))
        for i in range(n):
            pose[i], vel[i], acc[i] = s.advance(ref[i], future_of)
        self.stats = s.stats
        f, w = felt_in_simulator(acc[:, :3], pose[:, 3:], vel[:, 3:])
        res = CueingResult(t=trajectory.t, pose=pose, acceleration=acc[:, :3].copy(),
                           euler_rates=vel[:, 3:].copy(), tilt=pose[:, 3:5].copy(),
                           felt_specific_force=f, felt_angular_velocity=w)
        _LAST_STATS[0] = s.stats
        return res


#: Statistics of the most recent batch run (solve times, fallbacks, guard), for benchmarks.
_LAST_STATS: list = [None]


def last_stats() -> MPCStats | None:
    """:class:`MPCStats` of the most recent :meth:`MPCParams.run` in this process."""
    return _LAST_STATS[0]


def run_with_stats(params: WashoutParams, trajectory) -> tuple[CueingResult, MPCStats]:
    """:meth:`MPCParams.run` and its :class:`MPCStats`."""
    fam = params.family
    if not isinstance(fam, MPCParams):
        raise ParameterError("run_with_stats: expected parameters with an [mpc] section")
    eng = _Engine(fam, trajectory.dt)
    res = eng.run(trajectory, preview=fam.mode == "preview")
    return res, eng.stats


@lru_cache(maxsize=4)
def _research(legs: bool) -> MPCParams:
    from washout.platform import platform_preset

    if legs:
        return MPCParams.for_platform(platform_preset("research"), legs=True, share=(1.0,) * 6,
                                      mode="preview")
    return MPCParams.for_platform(platform_preset("research"))


def _mpc_preset() -> WashoutParams:
    """The ``mpc`` preset: causal MPC with the envelope of the ``research`` platform
    (:meth:`MPCParams.for_platform`), the default weights and the decay prediction
    (``reference = "decay"``, 0.5 s)."""
    return WashoutParams(name="mpc", family=_research(False))


def _mpc_preview_preset() -> WashoutParams:
    """The ``mpc-preview`` preset, for offline replay of a log: ``mode = "preview"`` with the
    ``research`` platform's leg polytope (``for_platform(..., legs=True, share=1)``)."""
    return WashoutParams(name="mpc-preview", family=_research(True))


PRESETS = {"mpc": _mpc_preset, "mpc-preview": _mpc_preview_preset}
