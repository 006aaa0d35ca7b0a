"""A lower bound on the perceived error of ANY controller with the `mpc` family's constraints.

For one channel (``surge``: surge + pitch, felt ``f_x ~ a_x + G theta``; ``sway``: sway + roll,
``f_y ~ a_y - G phi``) and a whole log, the offline optimal motion is one sparse QP (OSQP):
the accelerations of every control step are the decision variables, the prediction model is the
family's own (:func:`washout.families.mpc._build_channel`: double integrators, tilt, the otolith
and canal models of :mod:`washout.perception` driven by the difference to the vehicle, exact ZOH
at the control step), and the cost is the sum over the log's samples of the squared perceived
error of that channel's otolith (``rate_weight > 0`` adds the canal term as the MPC's cost
weighs it). No horizon, no move blocking: the whole log is known.

Constraints, as the family formulates them (the margin taken off every limit):

- per DOF ``|p| <= P``, ``|v| <= V`` after every step, ``|a| <= A`` on every step;
- tilt rate: the roll / pitch rate after step k lies within ``tilt_rate_limit`` of the interval
  between 0 and the vehicle's rate at k (and within the rate box);
- stoppability: after the log, a tail of one MPC horizon (no cost, same box) ending at rest;
- ``legs``: the leg polytope ``lower <= J q <= upper`` after every step. The polytope couples
  all six DOFs, so the other four are then free variables too (double integrators in their own
  boxes, roll/pitch with their tilt-rate bound), i.e. the bound is over the polytope's
  projection, not its slice.

Every causal or preview controller that keeps those constraints on its own motion gives a
feasible point, so the optimum bounds its perceived error (in this linear model) from below.
The number reported is certified by weak duality: from OSQP's multipliers ``y``,
``LB = -h(y) + min_z [1/2 z'Pz + (q + A'y)'z]`` over a box containing the feasible set (the
constraints' own bounds, and for the sensor states their reachable range, by the l1 norm of
their impulse response), which holds whatever the solver's accuracy; the primal value is
printed beside it (their gap is the solver's).

Run: ``python benchmarks/mpc_bound.py [--scenarios paper,braking,white-noise,race]
[--channels surge,sway] [--envelopes box,legs] [--perception mpc|metric] [--no-mpc]`` (prints
a markdown table; with the MPC runs, also their error in this model, their simulate metric and
their worst violation of the bound's constraints).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from washout.conventions import F_REST
from washout.errors import ParameterError
from washout.families import mpc as M

#: sensor (column of the 6-reference fx fy fz wx wy wz) of each channel's force
CHANNELS = {"surge": 0, "sway": 1}
#: 0.8 x the best tuned classical set per axis (docs/mpc.md, fidelity table)
CLASSICAL = {"paper": (0.477, 0.417), "braking": (1.436, 0.0), "white-noise": (0.484, 0.460),
             "race": (4.568, 5.343)}


def reference(trajectory) -> np.ndarray:
    """The MPC's reference: dynamic specific force and body rates, (n, 6)."""
    return np.column_stack([trajectory.specific_force - F_REST, trajectory.angular_velocity])


@dataclass
class Problem:
    """The channel's model, augmented with the free DOFs of the leg polytope, on a log."""

    p: M.MPCParams
    channel: str
    n: int                 # samples of the log (cost on 0..n-1)
    T: int                 # steps including the stopping tail
    dofs: tuple            # DOF of each augmented double integrator
    Ad: np.ndarray
    Bd: np.ndarray
    Ed: np.ndarray
    Cy: np.ndarray         # error rows (force, [rate]) on the state
    Dy: np.ndarray
    Fy: np.ndarray
    sens: tuple            # reference columns of Ed / Fy
    weights: np.ndarray    # cost weight per error row
    x0: np.ndarray
    x0_u: np.ndarray       # x_0 = x0 + x0_u a_0 (the metric's filters start at the first felt)
    r: np.ndarray          # (T, ns) reference per step
    pos: np.ndarray        # state index of p per augmented DOF
    vel: np.ndarray
    sensor_states: np.ndarray  # indices of the vestibular states
    P: np.ndarray          # bounds per augmented DOF (margin taken off)
    V: np.ndarray
    A: np.ndarray
    v_lo: np.ndarray       # (T + 1, nd) velocity bounds per step (tilt rate included)
    v_hi: np.ndarray
    J: np.ndarray | None   # leg rows on the augmented positions (6, nd) and their range
    leg_lo: np.ndarray | None
    leg_hi: np.ndarray | None


def _metric_channel(p: M.MPCParams, spec) -> M._Channel:
    """The channel as ``simulate``'s metric sees it, linearised: the felt force sampled at the
    log's samples (``a_k + G theta_k``) through the otolith discretised by the bilinear transform
    (:meth:`washout.filters.DiscreteFilter.from_zpk`, as :class:`~washout.perception.
    VestibularModel`), instead of the MPC's exact ZOH of the continuous model."""
    from scipy import signal

    from washout.filters import DiscreteFilter
    from washout.perception import OtolithParams, otolith_zpk

    name, dofs, sensors, group = spec
    h = p.step
    nd = len(dofs)
    sos = DiscreteFilter.from_zpk(otolith_zpk(OtolithParams()), h).sos
    As, Bs, Cs, Ds = signal.tf2ss(*signal.sos2tf(sos))
    m = As.shape[0]
    nx = 2 * nd + m
    sl = slice(2 * nd, nx)
    Ad = np.zeros((nx, nx))
    Bd = np.zeros((nx, nd))
    for i in range(nd):
        Ad[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[1.0, h], [0.0, 1.0]]
        Bd[2 * i:2 * i + 2, i] = [0.5 * h * h, h]
    sig_x, sig_u = np.zeros(nx), np.zeros(nd)
    for (kind, dof), c in sensors[0][3].items():
        i = dofs.index(dof)
        if kind == "a":
            sig_u[i] += c
        else:
            sig_x[2 * i + (kind == "v")] += c
    b = Bs[:, 0]
    Ad[sl, sl] = As
    Ad[sl] += np.outer(b, sig_x)
    Bd[sl] += np.outer(b, sig_u)
    Ed = np.zeros((nx, 1))
    Ed[sl, 0] = -b
    Cy = np.zeros((1, nx))
    Cy[0, sl] = Cs[0]
    Cy[0] += Ds[0, 0] * sig_x
    return M._Channel(name, group, dofs, (sensors[0][0],), Ad, Bd, Ed, Cy,
                      Ds[0, 0] * sig_u[None, :], -Ds[:1, :1], [(sl, As, b)])


def problem(p: M.MPCParams, ref: np.ndarray, channel: str = "surge", *, tilt_rate: bool = True,
            rate_weight: float = 0.0, tail: int | None = None,
            perception: str = "mpc") -> Problem:
    """The offline QP's data for ``channel`` on the reference ``ref`` (n, 6) at the control step.

    ``tilt_rate=False`` drops the tilt-rate bound (the rate box stays); ``tail`` (steps, default
    one MPC horizon) is the stopping tail after the log; ``perception``: ``"mpc"`` (the family's
    prediction model, exact ZOH) or ``"metric"`` (:func:`_metric_channel`).
    """
    if perception not in ("mpc", "metric"):
        raise ParameterError(f"perception: expected 'mpc' or 'metric', got {perception!r}")
    if perception == "metric" and rate_weight > 0:
        raise ParameterError("rate_weight: the 'metric' perception has the force term only")
    if channel not in CHANNELS:
        raise ParameterError(f"channel: expected one of {', '.join(CHANNELS)}, got {channel!r}")
    ref = np.asarray(ref, float)
    if ref.ndim != 2 or ref.shape[1] != 6 or ref.shape[0] < 2:
        raise ParameterError(f"ref: expected shape (n >= 2, 6), got {ref.shape}")
    spec = next(s for s in M._CHANNELS if s[0] == channel)
    ch = _metric_channel(p, spec) if perception == "metric" else M._build_channel(p, spec)
    if rate_weight <= 0 and len(ch.sensor_ss) > 1:  # the canal states feed nothing else: drop them
        sl = ch.sensor_ss[1][0]
        kx = np.r_[0:sl.start, sl.stop:ch.Ad.shape[0]]
        ch = dataclasses.replace(ch, Ad=ch.Ad[np.ix_(kx, kx)], Bd=ch.Bd[kx], Ed=ch.Ed[kx],
                                 Cy=ch.Cy[:, kx], sensor_ss=ch.sensor_ss[:1])
    h = p.step
    n = ref.shape[0]
    tail = round(p.horizon / h) if tail is None else int(tail)
    T = n - 1 + max(tail, 1)
    keep = 1.0 - p.margin
    Plim, Vlim, Alim = p.limits()
    legs = bool(p.leg_jacobian)
    extra = [d for d in range(6) if d not in ch.dofs] if legs else []
    dofs = tuple(ch.dofs) + tuple(extra)
    nxc, ndc = ch.Ad.shape[0], len(ch.dofs)
    nx, nd = nxc + 2 * len(extra), len(dofs)
    Ad = np.zeros((nx, nx))
    Bd = np.zeros((nx, nd))
    Ed = np.zeros((nx, ch.Ed.shape[1]))
    Ad[:nxc, :nxc], Bd[:nxc, :ndc], Ed[:nxc] = ch.Ad, ch.Bd, ch.Ed
    for j in range(len(extra)):  # exact ZOH of a double integrator
        o = nxc + 2 * j
        Ad[o:o + 2, o:o + 2] = [[1.0, h], [0.0, 1.0]]
        Bd[o:o + 2, ndc + j] = [0.5 * h * h, h]
    pos = np.array([2 * i for i in range(ndc)] + [nxc + 2 * j for j in range(len(extra))])
    vel = pos + 1
    thr = np.array([M.THRESHOLDS[M._SENSORS[s]] for s in ch.sensors])
    wf = np.array(p.weight_force + p.weight_rate)[list(ch.sensors)]
    rows = [0] + ([1] if rate_weight > 0 else [])
    weights = np.array([1.0] + ([rate_weight * (wf[1] / thr[1] ** 2) / (wf[0] / thr[0] ** 2)]
                                if rate_weight > 0 else []))
    Cy = np.zeros((len(rows), nx))
    Cy[:, :nxc] = ch.Cy[rows]
    Dy = np.zeros((len(rows), nd))
    Dy[:, :ndc] = ch.Dy[rows]
    Fy = ch.Fy[rows]
    r = ref[np.minimum(np.arange(T), n - 1)][:, list(ch.sensors)]
    x0 = np.zeros(nx)
    for sl, _, _ in ch.sensor_ss:  # the steady state of the initial error, platform at rest
        x0[sl] = np.linalg.solve(np.eye(sl.stop - sl.start) - Ad[sl, sl], Ed[sl] @ r[0])
    x0_u = np.zeros((nx, nd))
    if perception == "metric":  # VestibularModel starts every filter at its first sample's
        sl = ch.sensor_ss[0][0]  # steady state, the simulator's at the first felt a_0
        x0_u[sl] = np.linalg.solve(np.eye(sl.stop - sl.start) - Ad[sl, sl], Bd[sl])
    Pb, Vb, Ab = (np.where(np.isfinite(x[list(dofs)]), x[list(dofs)] * keep, 1e9)
                  for x in (Plim, Vlim, Alim))
    v_lo = np.tile(-Vb, (T + 1, 1))
    v_hi = np.tile(Vb, (T + 1, 1))
    if tilt_rate:
        for i, d in enumerate(dofs):
            if d in (3, 4):
                w = ref[np.minimum(np.arange(1, n + 1), n - 1), d]  # rate after step k-1 -> k
                t = p.tilt_rate_limit[d - 3]
                v_lo[1:n + 1, i] = np.maximum(-Vb[i], np.minimum(0.0, w) - t)
                v_hi[1:n + 1, i] = np.minimum(Vb[i], np.maximum(0.0, w) + t)
    v_lo[T] = v_hi[T] = 0.0  # at rest at the end of the tail
    J = lo = hi = None
    if legs:
        J = np.array(p.leg_jacobian).reshape(6, 6)[:, list(dofs)]
        lo = np.array(p.leg_range[:6]) * keep
        hi = np.array(p.leg_range[6:]) * keep
    return Problem(p, channel, n, T, dofs, Ad, Bd, Ed, Cy, Dy, Fy, tuple(ch.sensors), weights,
                   x0, x0_u, r, pos, vel, np.arange(2 * ndc, nxc), Pb, Vb, Ab, v_lo, v_hi,
                   J, lo, hi)


def _qp(pr: Problem):
    """OSQP data (P, q, A, l, u) and the variable layout: z = [x_0..x_T, u_0..u_{T-1}, e]."""
    nx, nd, T, n = pr.Ad.shape[0], pr.Bd.shape[1], pr.T, pr.n
    ne = pr.Cy.shape[0]
    NX, NU, NE = (T + 1) * nx, T * nd, n * ne
    nz = NX + NU + NE
    I_T = sp.eye(T, format="csr")
    shift = sp.eye(T, T + 1, k=1, format="csr")
    first = sp.eye(T, T + 1, format="csr")
    # dynamics x_{k+1} - Ad x_k - Bd u_k = Ed r_k
    dyn = sp.hstack([sp.kron(shift, sp.eye(nx)) - sp.kron(first, sp.csr_matrix(pr.Ad)),
                     -sp.kron(I_T, sp.csr_matrix(pr.Bd)), sp.csr_matrix((T * nx, NE))])
    b_dyn = (pr.r @ pr.Ed.T).ravel()
    init = sp.hstack([sp.eye(nx), sp.csr_matrix((nx, NX - nx)), -sp.csr_matrix(pr.x0_u),
                      sp.csr_matrix((nx, nz - NX - nd))])
    # errors e_k - Cy x_k - Dy u_k = Fy r_k, k < n
    sel_x = sp.eye(n, T + 1, format="csr")
    sel_u = sp.eye(n, T, format="csr")
    err = sp.hstack([-sp.kron(sel_x, sp.csr_matrix(pr.Cy)), -sp.kron(sel_u, sp.csr_matrix(pr.Dy)),
                     sp.eye(NE)])
    b_err = (pr.r[:n] @ pr.Fy.T).ravel()
    # boxes: positions and velocities after every step, accelerations on every step
    Sx = sp.csr_matrix((np.ones(2 * nd), (np.arange(2 * nd), np.r_[pr.pos, pr.vel])),
                       shape=(2 * nd, nx))
    box_x = sp.hstack([sp.kron(sp.eye(T, T + 1, k=1), Sx), sp.csr_matrix((2 * nd * T, NU + NE))])
    lo_x = np.column_stack([np.tile(-pr.P, (T, 1)), pr.v_lo[1:]]).ravel()
    hi_x = np.column_stack([np.tile(pr.P, (T, 1)), pr.v_hi[1:]]).ravel()
    box_u = sp.hstack([sp.csr_matrix((NU, NX)), sp.eye(NU), sp.csr_matrix((NU, NE))])
    blocks = [dyn, init, err, box_x, box_u]
    lo = [b_dyn, pr.x0, b_err, lo_x, np.tile(-pr.A, T)]
    hi = [b_dyn, pr.x0, b_err, hi_x, np.tile(pr.A, T)]
    if pr.J is not None:
        Jx = sp.csr_matrix(pr.J) @ sp.csr_matrix(Sx[:nd])
        blocks.append(sp.hstack([sp.kron(sp.eye(T, T + 1, k=1), Jx),
                                 sp.csr_matrix((6 * T, NU + NE))]))
        lo.append(np.tile(pr.leg_lo, T))
        hi.append(np.tile(pr.leg_hi, T))
    A = sp.vstack(blocks, format="csc")
    Pm = sp.diags(np.r_[np.zeros(NX + NU), np.tile(2.0 * pr.weights, n)], format="csc")
    return Pm, np.zeros(nz), A, np.concatenate(lo), np.concatenate(hi), (NX, NU, NE, nx, nd, ne)


def _sensor_box(pr: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds, (T + 1, nx), on every state over the feasible set: platform states
    by their boxes; vestibular states by their response to the known reference and initial
    state plus the l1 norm of their impulse response to the bounded platform states and
    accelerations (the vestibular block is driven by the platform block, never the reverse)."""
    nx, T = pr.Ad.shape[0], pr.T
    s = pr.sensor_states
    plat = np.r_[pr.pos, pr.vel]
    known = np.empty((T + 1, nx))
    x = pr.x0.copy()
    known[0] = x
    Ap = pr.Ad.copy()
    Ap[np.ix_(s, plat)] = 0.0  # the response to the reference alone, platform at rest
    for k in range(T):
        x = Ap @ x + pr.Ed @ pr.r[k]
        known[k + 1] = x
    drive = np.hstack([pr.Ad[np.ix_(s, plat)], pr.Bd[s]])
    bound_in = np.r_[pr.P, np.maximum(np.abs(pr.v_lo).max(0), np.abs(pr.v_hi).max(0)), pr.A]
    As = pr.Ad[np.ix_(s, s)]
    rad = np.zeros((T + 1, len(s)))
    G = drive.copy()
    G0 = pr.x0_u[s]  # the initial state's share of the first acceleration
    acc = np.zeros(len(s))
    rad[0] = np.abs(G0) @ pr.A
    for k in range(1, T + 1):  # sum_{j<k} |As^j drive| @ bound_in + |As^k x0_u| @ A
        acc = acc + np.abs(G) @ bound_in
        G0 = As @ G0
        rad[k] = acc + np.abs(G0) @ pr.A
        G = As @ G
    lo = np.empty((T + 1, nx))
    hi = np.empty((T + 1, nx))
    lo[:, plat] = np.r_[-pr.P, pr.v_lo.min(0)]
    hi[:, plat] = np.r_[pr.P, pr.v_hi.max(0)]
    lo[1:, pr.vel], hi[1:, pr.vel] = pr.v_lo[1:], pr.v_hi[1:]
    lo[0], hi[0] = pr.x0, pr.x0
    lo[:, s], hi[:, s] = known[:, s] - rad, known[:, s] + rad
    lo[0, s], hi[0, s] = pr.x0[s] - rad[0], pr.x0[s] + rad[0]
    return lo, hi


@dataclass
class Bound:
    """The offline optimum of one channel on one log.

    ``rms``: the certified lower bound on the perceived RMS error (m/s^2, over the log's
    samples; with ``rate_weight`` the weighted cost, in the same units); ``rms_primal``: the
    error of the solver's motion re-simulated from its accelerations (achievable if feasible);
    ``violation``: that motion's worst constraint violation (see :func:`violations`);
    ``a``: (T, nd) accelerations; ``x``: (T + 1, nx) states; ``error``: (n,) perceived error.
    """

    rms: float
    rms_primal: float
    status: str
    iterations: int
    seconds: float
    a: np.ndarray
    x: np.ndarray
    error: np.ndarray
    violation: dict


def simulate_channel(pr: Problem, a: np.ndarray):
    """States (T' + 1, nx) and perceived force error (n',) of the model under accelerations
    ``a`` (T', nd) from the problem's initial state (n' = min(n, T'))."""
    a = np.asarray(a, float)
    x = np.empty((a.shape[0] + 1, pr.Ad.shape[0]))
    x[0] = pr.x0 + pr.x0_u @ a[0]
    for k in range(a.shape[0]):
        x[k + 1] = pr.Ad @ x[k] + pr.Bd @ a[k] + pr.Ed @ pr.r[k]
    m = min(pr.n, a.shape[0])
    e = x[:m] @ pr.Cy[0] + a[:m] @ pr.Dy[0] + pr.r[:m] @ pr.Fy[0]
    return x, e


def violations(pr: Problem, x: np.ndarray, a: np.ndarray, upto: int | None = None) -> dict:
    """Worst excess over each constraint of the bound's QP (0: satisfied), of the motion with
    states ``x`` and accelerations ``a``, over steps 1..upto (default: all of ``x``; the
    terminal rest only when ``x`` reaches T)."""
    k_end = x.shape[0] - 1 if upto is None else upto
    p, v = x[1:k_end + 1][:, pr.pos], x[1:k_end + 1][:, pr.vel]
    lo, hi = pr.v_lo[1:k_end + 1], pr.v_hi[1:k_end + 1]
    out = {"position": float(np.max(np.abs(p) - pr.P, initial=0.0)),
           "velocity/tilt rate": float(np.max(np.maximum(v - hi, lo - v), initial=0.0)),
           "acceleration": float(np.max(np.abs(a[:k_end]) - pr.A, initial=0.0))}
    if pr.J is not None:
        q = p @ pr.J.T
        out["legs"] = float(np.max(np.maximum(q - pr.leg_hi, pr.leg_lo - q), initial=0.0))
    return out


def solve(pr: Problem, *, eps: float = 1e-5, max_iter: int = 20_000, **settings) -> Bound:
    """Solve the offline QP and certify its optimum from below by weak duality."""
    Pm, q, A, lo, hi, (NX, NU, NE, nx, nd, ne) = _qp(pr)
    t0 = time.process_time()
    qp = osqp.OSQP()
    opts = dict(verbose=False, eps_abs=eps, eps_rel=eps, max_iter=max_iter, polishing=True,
                scaling=10, adaptive_rho_interval=25,  # fixed interval: reproducible
                eps_prim_inf=1e-15, eps_dual_inf=1e-15)  # zero motion is feasible, f >= 0
    opts.update(settings)
    qp.setup(Pm, q, A, lo, hi, **opts)
    res = qp.solve(raise_error=False)
    sec = time.process_time() - t0
    z, y = res.x, res.y
    if (res.info.status_val not in (osqp.SolverStatus.OSQP_SOLVED,
                                    osqp.SolverStatus.OSQP_SOLVED_INACCURATE,
                                    osqp.SolverStatus.OSQP_MAX_ITER_REACHED)
            or z is None or not np.all(np.isfinite(z)) or not np.all(np.isfinite(y))):
        raise RuntimeError(f"mpc_bound: OSQP returned no solution ({res.info.status})")
    # weak duality: for every feasible z, f(z) >= f(z) + y'Az - h(y) >= LB
    h = np.sum(np.where(y > 0, hi * y, lo * y))
    c = q + A.T @ y
    w = Pm.diagonal()
    quad = w > 0
    lb = -h - np.sum(c[quad] ** 2 / (2 * w[quad]))
    xlo, xhi = _sensor_box(pr)
    ulo, uhi = np.tile(-pr.A, pr.T), np.tile(pr.A, pr.T)
    blo, bhi = np.r_[xlo.ravel(), ulo], np.r_[xhi.ravel(), uhi]
    cw = c[:NX + NU]
    lb += np.sum(np.minimum(cw * blo, cw * bhi))
    a = z[NX:NX + NU].reshape(pr.T, nd)
    x, e = simulate_channel(pr, a)
    n = pr.n
    cost = float(np.sum(e**2))
    if ne > 1:
        e2 = x[:n] @ pr.Cy[1] + a[:n] @ pr.Dy[1] + pr.r[:n] @ pr.Fy[1]
        cost += float(pr.weights[1] * np.sum(e2**2))
    return Bound(rms=math.sqrt(max(lb, 0.0) / n), rms_primal=math.sqrt(cost / n),
                 status=res.info.status, iterations=res.info.iter, seconds=sec, a=a, x=x,
                 error=e, violation=violations(pr, x, a))


def bound(p: M.MPCParams, ref, channel="surge", **kw) -> Bound:
    """:func:`solve` of :func:`problem` (keywords: ``tilt_rate``, ``rate_weight``, ``tail``)."""
    return solve(problem(p, ref, channel, **kw))


# -- the MPC's own runs, in the same model --------------------------------------------------

def mpc_motion(p: M.MPCParams, ref: np.ndarray, dt: float):
    """Run the family (its mode) on ``ref`` as ``MPCParams.run`` does and return the applied
    accelerations per sample (n, 6) and its stats (the stream's own loop: the run's
    ``CueingResult`` keeps only the translational accelerations)."""
    if abs(dt - p.step) > 1e-12:
        raise ParameterError(f"mpc_bound: expected the log at the control step {p.step} s, "
                             f"got dt = {dt}")
    n = ref.shape[0]
    s = M.MPCStream(p, dt)
    future_of = None
    if p.mode == "preview":
        N = s.ctl.m.N
        offsets = np.arange(N) * p.step

        def future_of(tt):
            idx = np.floor((tt + offsets) / dt + 1e-9).astype(int)
            return ref[np.clip(idx, 0, n - 1)]

    acc = np.empty((n, 6))
    for i in range(n):
        acc[i] = s.advance(ref[i], future_of)[2]
    return acc, s.stats


def mpc_error(pr: Problem, acc6: np.ndarray):
    """RMS perceived force error in the bound's model of the MPC's motion (n, 6), and its worst
    violation of the bound's constraints over the log (not the tail)."""
    a = acc6[:, list(pr.dofs)]
    x, e = simulate_channel(pr, a)
    return math.sqrt(float(np.mean(e**2))), violations(pr, x, a, upto=pr.n - 1)


def _fmt_viol(v: dict) -> str:
    worst = max(v, key=v.get)
    return "0" if v[worst] <= 0 else f"{v[worst]:.1e} ({worst})"


def main():
    from washout.params import WashoutParams, preset
    from washout.platform import platform_preset
    from washout.scenarios import scenario
    from washout.simulation import simulate

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="paper,braking,white-noise,race")
    ap.add_argument("--channels", default="surge,sway")
    ap.add_argument("--no-mpc", action="store_true", help="the bounds only")
    ap.add_argument("--perception", default="mpc", help="mpc (the family's model, exact ZOH) "
                    "or metric (simulate's filters on the sampled linear felt force)")
    ap.add_argument("--envelopes", default="box,legs", help="box (the mpc preset's), legs "
                    "(mpc-preview's polytope)")
    args = ap.parse_args()
    plat = platform_preset("research")
    box = M.MPCParams.for_platform(plat)  # = preset("mpc")
    legs = preset("mpc-preview").family   # legs=True, share 1
    variants = [(v, {"box": box, "legs": legs}[v]) for v in args.envelopes.split(",")]
    print(f"perception model: {args.perception}\n")
    print("| scenario | axis | envelope | bound (certified) | primal | target 0.8 x classical "
          "| preview: model / simulate | causal: model / simulate | QP s |")
    print("|---|---|---|---|---|---|---|---|---|")
    notes = []
    for name in args.scenarios.split(","):
        tr = scenario(name)
        ref = reference(tr)
        for vname, fam in variants:
            runs = {}
            if not args.no_mpc:
                for mode in ("preview", "causal"):
                    q = dataclasses.replace(fam, mode=mode)
                    acc, st = mpc_motion(q, ref, tr.dt)
                    r = simulate(WashoutParams(name=mode, family=q), tr, platform=plat)
                    runs[mode] = (acc, r.metrics.rms_error, st)
            for chan in args.channels.split(","):
                if name == "braking" and chan == "sway":
                    continue
                pr = problem(fam, ref, chan, perception=args.perception)
                b = solve(pr)
                target = 0.8 * CLASSICAL[name][CHANNELS[chan]]
                cells = []
                for mode in ("preview", "causal"):
                    if mode not in runs:
                        cells.append("-")
                        continue
                    acc, rms_sim, st = runs[mode]
                    e_lin, viol = mpc_error(pr, acc)
                    cells.append(f"{e_lin:.3f} / {rms_sim['fx' if chan == 'surge' else 'fy']:.3f}")
                    notes.append(f"{name} {chan} {vname} {mode}: violation of the bound's "
                                 f"constraints {_fmt_viol(viol)}; fallbacks {st.fallbacks}, "
                                 f"guard {st.guarded}")
                print(f"| {name} | {chan} | {vname} | {b.rms:.3f} | {b.rms_primal:.3f} | "
                      f"{target:.3f} | {cells[0]} | {cells[1]} | {b.seconds:.0f} |", flush=True)
                notes.append(f"{name} {chan} {vname} bound: {b.status}, {b.iterations} it, "
                             f"solution's violation {_fmt_viol(b.violation)}")
    print()
    for s in notes:
        print("-", s)


if __name__ == "__main__":
    main()
