"""Tuning washout parameters: the paper's Section 4.3, with checkpoints, resume and several
trajectories.

:func:`tune` minimises the fitness of :mod:`washout.fitness` (summed over the trajectories)
under the Hurwitz and platform constraints with a fireworks algorithm
(:mod:`washout.optimize`), starting from a parameter set (by default the ``improved`` preset)
whose value, clipped into the search bounds, is placed in the initial population, so by Deb's
rules the result is never worse than that clipped start: feasible if it was, and then of no
larger fitness (an infeasible start may give way to a feasible set of larger fitness).

Fault tolerance: with ``checkpoint=PATH`` the optimizer's whole state (including its random
generator) is written atomically after every generation; ``resume=True`` continues from it and
reaches exactly the result of an uninterrupted run with the same seed. A KeyboardInterrupt stops
the run cleanly: the checkpoint is current and the best-so-far is returned with
``interrupted=True``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from washout._io import atomic_write_text
from washout.errors import ParameterError
from washout.fitness import FitnessProblem, FitnessResult
from washout.optimize import DEFAULT_METHOD, FireworksOptimizer
from washout.optimize._evaluate import PopulationEvaluator
from washout.params import ParameterSpace, WashoutParams

CHECKPOINT_KIND = "washout-optimize-checkpoint"

#: Default evaluation budget of ``washout optimize``: about two minutes on one core, 75 s with
#: ``--workers 2``, for a 60 s trajectory at 100 Hz (88 evaluations/s on one core, 138 on two:
#: benchmarks/bench_fitness.py).
DEFAULT_BUDGET = 10_000


@dataclass(frozen=True)
class TuningResult:
    """What :func:`tune` found, with the evidence before and after."""

    params: WashoutParams
    start: WashoutParams
    before: FitnessResult
    after: FitnessResult
    nfev: int
    nit: int
    seed: int | None
    method: str
    elapsed: float
    interrupted: bool
    history: dict

    def to_dict(self) -> dict:
        return {
            "method": self.method, "seed": self.seed, "evaluations": self.nfev,
            "iterations": self.nit, "elapsed_s": self.elapsed, "interrupted": self.interrupted,
            "before": self.before.to_dict(), "after": self.after.to_dict(),
            "params": self.params.to_dict(), "start_params": self.start.to_dict(),
            "history": self.history,
        }


def _fingerprint(problem: FitnessProblem, space: ParameterSpace, method, budget, seed) -> str:
    h = hashlib.sha256()
    for tr in problem.trajectories:
        for a in (tr.t, tr.specific_force, tr.angular_velocity):
            h.update(np.ascontiguousarray(a).tobytes())
    plat = problem.platform
    h.update(repr(None if plat is None else plat.to_dict()).encode())
    h.update(repr(problem.weights).encode())
    h.update(repr([(d.path, d.low, d.high) for d in space.dims]).encode())
    h.update(json.dumps(space.base.to_dict(), sort_keys=True, default=str).encode())
    h.update(repr((method, int(budget), seed)).encode())
    return h.hexdigest()


def _write_checkpoint(path: Path, opt: FireworksOptimizer, fingerprint: str, elapsed: float):
    state = {"kind": CHECKPOINT_KIND, "version": 1, "fingerprint": fingerprint,
             "elapsed_s": elapsed, "optimizer": opt.state_dict()}
    atomic_write_text(path, json.dumps(state))


def _read_checkpoint(path: Path, fingerprint: str) -> tuple[FireworksOptimizer, float]:
    """The optimizer and elapsed time saved in ``path``; the file is data, checked field by
    field (:meth:`FireworksOptimizer.from_state`), and every problem is one ParameterError
    naming the file."""
    from washout._validate import field, printable

    try:
        with open(path, "rb") as fh:
            raw = fh.read(_MAX_CHECKPOINT_BYTES + 1)
    except FileNotFoundError:
        raise ParameterError(f"--resume: no checkpoint at {path}") from None
    except OSError as exc:
        raise ParameterError(f"checkpoint {path}: cannot read it ({exc.strerror})") from None
    if len(raw) > _MAX_CHECKPOINT_BYTES:
        raise ParameterError(f"checkpoint {path}: larger than {_MAX_CHECKPOINT_BYTES // 10**6} "
                             "MB, not a washout optimize checkpoint")
    try:
        state = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ParameterError(f"checkpoint {path} is not UTF-8 JSON text") from None
    except json.JSONDecodeError as exc:
        raise ParameterError(f"checkpoint {path} is not valid JSON ({exc})") from None
    except RecursionError:
        raise ParameterError(f"checkpoint {path}: JSON nested too deeply") from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise ParameterError(f"checkpoint {path} is not valid JSON ({printable(exc, 120)})") \
            from None
    if not isinstance(state, dict) or state.get("kind") != CHECKPOINT_KIND \
            or state.get("version") != 1:
        raise ParameterError(f"{path} is not a washout optimize checkpoint")
    if state.get("fingerprint") != fingerprint:
        raise ParameterError(
            f"checkpoint {path} belongs to another run (trajectories, platform, parameters, "
            "bounds, method, budget or seed differ): resume with the same options")
    try:
        elapsed = field(state, "elapsed_s", (int, float), "checkpoint")
        if not (math.isfinite(elapsed) and elapsed >= 0):
            raise ParameterError(f"checkpoint.elapsed_s: expected a time >= 0, got {elapsed}")
        opt = FireworksOptimizer.from_state(field(state, "optimizer", dict, "checkpoint"))
    except ParameterError as exc:
        raise ParameterError(f"checkpoint {path}: {printable(exc)}") from None
    return opt, float(elapsed)


#: Largest checkpoint read (bytes): a run's state is a few kB per dimension.
_MAX_CHECKPOINT_BYTES = 100_000_000


#: Fireworks options for washout tuning: dynFWA's core amplitude capped at 0.2 of each range.
#: Budgets here are ~100 evaluations per parameter, where an uncapped core amplitude (it starts
#: at the whole range) spends the first generations on near-random search; measured on the
#: paper scenario at 25 Hz, 1500 evaluations, seeds 0-2: J = 14.33 / 14.00 / 14.76 capped
#: against 14.76 / 14.08 / 14.89 uncapped and 24.3 / 18.3 / 21.0 for EFWA.
#: CM-FWA (the default) starts with the step sigma0 = 0.2 of each range instead of 0.3: tuning
#: starts from a preset, not a random point. Measured with ``benchmarks/bench_tuning.py``
#: (rate 25, 1500 evaluations, seeds 0-4, median score): improved-paper 11.054 against 11.216,
#: improved-train 92.227 against 92.667, classical-train 94.307 against 94.697, classical-paper
#: 11.071 against 11.017 (pycma's CMA-ES, sigma0 0.3: 11.154, 92.481, 94.524, 11.049); 5000 and
#: 20000 in ``docs/benchmarks-tuning.md``.
#: CM-FWA also sweeps single coordinates over their whole range (``sweep`` 10 values each)
#: before every restart and once at ``sweep_at`` 0.8 of the budget, and restarts on a flat
#: best value sooner (``tol_fun`` 1e-7 instead of 1e-12): the converged run sits in a corner of
#: the box with a better valley at the far end of single coordinates (``guided.py``'s docstring;
#: figures in ``docs/benchmarks-tuning.md``, "Coordinate sweeps").
#: With budget to spare after its first run (it takes 4 000-11 000 evaluations here, so only
#: at budgets of about 15 000 and more), CM-FWA replaces IPOP's restarts by exploration runs of
#: ``explore`` 1 500 evaluations from random points (``guided.py``'s docstring): on
#: classical-paper at 20 000 evaluations, median 9.833 against 10.199 without them
#: (``docs/benchmarks-tuning.md``, "Exploration runs").
TUNING_OPTIONS = {"dynfwa": {"core_amplitude_max": 0.2},
                  "cmfwa": {"sigma0": 0.2, "sweep": 10, "sweep_at": 0.8, "tol_fun": 1e-7,
                            "explore": 1500}}


def default_method() -> str:
    """The optimizer's default method, :data:`washout.optimize.DEFAULT_METHOD`."""
    return DEFAULT_METHOD


def tune(problem: FitnessProblem, start: WashoutParams, *, space: ParameterSpace | None = None,
         method: str | None = None, budget: int = DEFAULT_BUDGET, seed: int | None = 0,
         workers=1, checkpoint: str | Path | None = None, resume: bool = False,
         progress=None, options: dict | None = None,
         starts=()) -> TuningResult:
    """Tune ``start``'s parameters on ``problem`` (see the module docstring).

    Parameters
    ----------
    problem : FitnessProblem
        Trajectories, platform and weights; its ``space`` is replaced by ``space``.
    start : WashoutParams
        Starting parameters (in the initial population) and the base of the default space.
    space : ParameterSpace, optional
        Default :meth:`ParameterSpace.default` of ``start``; ``start`` is clipped into it.
    method, budget, seed, workers, options
        As :func:`washout.optimize.minimize`; method None: :func:`default_method`.
    checkpoint : path, optional
        Where to write the optimizer state after every generation.
    resume : bool
        Continue from ``checkpoint`` (which must come from the same options).
    progress : callable, optional
        ``progress(nfev, budget, best_fun, feasible)`` after every generation.
    starts : sequence of WashoutParams
        Further starting sets, e.g. a tuned classical set when tuning the improved washout:
        each is placed into ``space`` by :func:`embed` and the best by Deb's rules of
        ``start``, these and their classical equivalents (:func:`classical_equivalent`) is the
        optimizer's start point, so the result is no worse than any of them as placed. These
        evaluations are not counted in ``budget``.
    """
    space = space or ParameterSpace.default(start)
    problem = dataclasses.replace(problem, space=space) if problem.space is not space else problem
    method = method or default_method()
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (2**63))
    x0 = space.clip(space.from_params(start))
    fp = _fingerprint(problem, space, method, budget, seed)
    ck = Path(checkpoint) if checkpoint is not None else None
    elapsed0 = 0.0
    if resume:
        if ck is None:
            raise ParameterError("--resume needs a checkpoint file")
        opt, elapsed0 = _read_checkpoint(ck, fp)
    elif options is None:
        options = TUNING_OPTIONS.get(method)
    t0 = time.perf_counter()
    interrupted = False
    if not resume:
        try:
            x0 = _better_start(problem, space, x0, [embed(space, p) for p in starts])
        except KeyboardInterrupt:
            interrupted = True
        opt = FireworksOptimizer(space.bounds, method=method, seed=seed, budget=budget,
                                 options=options, x0=x0)
    try:
        if interrupted:
            raise KeyboardInterrupt
        with PopulationEvaluator(problem.evaluate_batch, constraints="combined", vectorized=True,
                                 workers=workers) as evaluate:
            while not opt.done:
                X = opt.ask()
                F, G = evaluate(X)
                opt.tell(X, F, G)
                if ck is not None:
                    _write_checkpoint(ck, opt, fp, elapsed0 + time.perf_counter() - t0)
                if progress is not None:
                    _, f, cv = opt.best
                    progress(opt.nfev, opt.budget, f, cv <= 0)
    except KeyboardInterrupt:
        interrupted = True
    elapsed = elapsed0 + time.perf_counter() - t0
    res = opt.result()
    if res.x is None:  # interrupted before the first generation was told
        best = start
    else:
        best = space.to_params(res.x)
    best = _named(best, start)
    before, after = problem.evaluate_params([start, best])
    return TuningResult(
        params=best, start=start, before=before, after=after, nfev=res.nfev,
        nit=res.nit,
        seed=seed, method=opt.method, elapsed=elapsed, interrupted=interrupted,
        history={"nfev": res.history.nfev.tolist(),
                 "best": res.history.fun.tolist(),
                 "violation": res.history.constraint_violation.tolist()},
    )


def classical_equivalent(space: ParameterSpace, x) -> np.ndarray:
    """The point of ``space`` nearest to the classical washout with ``x``'s values.

    The improved washout embeds the classical one: ``translational.omega_b -> 0`` cancels the
    third-order pole, ``fuzzy.k_max -> 1`` switches the lift off, and a second-order
    rotational high-pass ``s^2 / ((s + a)(s + b))`` with its slow pole ``b`` far below the
    band is the first-order ``s / (s + a)``. Here ``omega_b`` goes to its lower bound,
    ``k_max`` to 1 (clipped into the bounds) and each second-order rotational axis to the
    largest damping ``zeta`` allowed with ``omega_n = a / (zeta + sqrt(zeta^2 - 1))``, so its
    fast pole sits at ``a``, the axis' current ``omega_n``. For ``zeta = 12`` (the default
    space's largest) the slow pole is at ``0.0017 a``; where ``a / (zeta + sqrt(zeta^2 - 1))``
    would fall below the lower bound of ``omega_n``, ``zeta`` is lowered until it does not
    (down to 1, both poles at ``a``).
    Axes not in ``space`` are left as they are. The translational and fuzzy parts are exact
    (``omega_b = 0`` cancels the third pole, ``k_max = 1`` makes every fuzzy gain 1); the
    rotational part is not (at ``zeta = 12`` the slow pole changes J by 0.3 % on the
    ``paper`` scenario for ``utias``, and by 2e-5 for a tuned classical set).
    """
    x = np.array(x, dtype=float)
    idx = {d.path: i for i, d in enumerate(space.dims)}
    for i, d in enumerate(space.dims):
        if d.path.startswith("translational.omega_b."):
            x[i] = d.low
        elif d.path == "fuzzy.k_max":
            x[i] = 1.0
    if space.base.rotational.order == 2:
        for ax in ("roll", "pitch", "yaw"):
            iw, iz = idx.get(f"rotational.omega_n.{ax}"), idx.get(f"rotational.zeta.{ax}")
            if iw is None or iz is None:
                continue
            zeta = max(space.dims[iz].high, 1.0)
            k = zeta + math.sqrt(zeta * zeta - 1.0)   # fast pole / omega_n
            low = space.dims[iw].low
            if low > 0 and x[iw] / k < low:           # omega_n would leave the box: less zeta
                k = max(x[iw] / low, 1.0)
                zeta = max((k + 1.0 / k) / 2.0, space.dims[iz].low)
            x[iz] = zeta
            x[iw] = x[iw] / k
    return space.clip(x)


def embed(space: ParameterSpace, params: WashoutParams) -> np.ndarray:
    """``params`` as a point of ``space``: the values of every path ``params`` has, the base's
    for the others, then :func:`classical_equivalent` where ``params`` is of a lower order than
    the space's base (a classical set placed into the improved space: ``omega_b`` 0, which is
    exactly second order; ``k_max`` 1, which is exactly no fuzzy gain; each first-order
    rotational axis as a second-order one with its fast pole at the first-order ``omega_n``).
    """
    from washout.params import _index, _split

    d = params.to_dict()
    x = space.from_params(space.base)
    for i, dim in enumerate(space.dims):
        section, key, axis = _split(dim.path)
        v = d.get(section, {}).get(key)
        if v is not None:
            j = _index(section, key, axis)
            x[i] = float(v if j is None else v[j])
    lower = (params.family is None and space.base.family is None and (
        params.translational.order < space.base.translational.order
        or params.rotational.order < space.base.rotational.order
        or (params.fuzzy is None and space.base.fuzzy is not None)))
    return classical_equivalent(space, x) if lower else space.clip(x)


def nests(outer: WashoutParams, inner: WashoutParams) -> bool:
    """True if the default space of ``outer`` contains the structure of ``inner`` (both the
    classical washout, and ``outer`` of no lower translational or rotational order, with the
    fuzzy gain where ``inner`` has it) and is not the same structure: e.g. ``improved`` nests
    ``utias``. :func:`embed` places ``inner`` into it."""
    if outer.family is not None or inner.family is not None:
        return False
    a = (outer.translational.order, outer.rotational.order, outer.fuzzy is not None,
         outer.tilt.enabled)
    b = (inner.translational.order, inner.rotational.order, inner.fuzzy is not None,
         inner.tilt.enabled)
    return a != b and a[0] >= b[0] and a[1] >= b[1] and a[2] >= b[2] and a[3] == b[3]


def _better_start(problem: FitnessProblem, space: ParameterSpace, x0: np.ndarray,
                  extra=()):
    """The best by Deb's rules of ``x0``, its :func:`classical_equivalent` and the points
    ``extra``, so that tuning an improved set never starts behind the classical sets it
    contains. The evaluations this takes are not counted in the optimizer's budget."""
    cands = [x0, classical_equivalent(space, x0), *(np.asarray(e, dtype=float) for e in extra)]
    uniq = []
    for c in cands:
        if not any(np.array_equal(c, u) for u in uniq):
            uniq.append(c)
    if len(uniq) == 1:
        return x0
    F, G = problem.evaluate_batch(np.stack(uniq))
    cv = np.maximum(np.asarray(G, dtype=float), 0.0).sum(axis=1)
    key = [(c, f if np.isfinite(f) else np.inf) for c, f in zip(cv, F, strict=True)]
    return uniq[min(range(len(uniq)), key=key.__getitem__)]


def _named(p: WashoutParams, start: WashoutParams) -> WashoutParams:
    name = start.name if start.name.endswith("-tuned") else f"{start.name}-tuned"
    return dataclasses.replace(p, name=name)




# -- why a set is infeasible, and what to try -----------------------------------------------------

#: What ``utilisation`` measures for each platform constraint (fitness.py's S.t.4 and S.t.5).
_LIMIT_FIELDS = (
    ("st4_excursion", "excursion", "dof", "excursion"),
    ("st4_excursion", "stroke", "leg", "stroke"),
    ("st5_capacity", "dof_velocity", "dof", "velocity"),
    ("st5_capacity", "dof_acceleration", "dof", "acceleration"),
    ("st5_capacity", "leg_velocity", "leg", "velocity"),
    ("st5_capacity", "leg_acceleration", "leg", "acceleration"),
)


def binding_constraints(params: WashoutParams, trajectories, platform) -> list[dict]:
    """Every limit ``params`` exceeds on ``trajectories``, worst first.

    Each entry names the ``constraint`` (``st1_translational`` ... ``st5_capacity``, as in
    :mod:`washout.fitness`), ``where`` (a DOF ``x y z roll pitch yaw``, ``leg 1`` to ``leg 6``,
    or a filter channel), the ``quantity`` (excursion, stroke, velocity, acceleration or
    stability), the ``used`` fraction of the limit (max over time; > 1 exceeds it), ``over``
    = used - 1, and the ``trajectory``. Platform figures are the utilisation of the commanded
    motion that :func:`washout.simulation.simulate` reports (the pipeline's one definition,
    :mod:`washout.pipeline`: fractions of the half-stroke, of the actuator limits and of the
    per-DOF capacities, rates by backward differences,
    :func:`washout.platform.kinematics.time_derivatives`), the numbers the fitness
    constraints S.t.4-5 are read off.
    """
    from washout.conventions import POSE_NAMES
    from washout.simulation import simulate
    from washout.stability import check_params

    out = []
    stab = check_params(params)
    for c in stab.unstable:
        out.append({"constraint": f"st{_STAB_INDEX.get(c.group, 0)}_{c.group}", "where": c.name,
                    "quantity": "stability", "used": None, "over": None, "trajectory": None})
    if out or platform is None:
        return out
    for tr in trajectories:
        if tr.n < 3:
            continue
        # the commanded motion only: the envelope stage does not change it
        u = simulate(params, tr, platform=platform, keep=False, envelope=False).utilisation
        for cons, fieldname, kind, quantity in _LIMIT_FIELDS:
            for i, used in enumerate(np.asarray(getattr(u, fieldname), dtype=float)):
                if used > 1.0:
                    out.append({"constraint": cons,
                                "where": POSE_NAMES[i] if kind == "dof" else f"leg {i + 1}",
                                "quantity": quantity, "used": float(used),
                                "over": float(used - 1.0), "trajectory": tr.name})
    out.sort(key=lambda b: -b["over"])
    return out


_STAB_INDEX = {"translational": 1, "tilt": 2, "rotational": 3}


def infeasibility_hints(params: WashoutParams, trajectories, platform, *,
                        limit: int = 5) -> dict:
    """``{"binding": [...], "options": [...]}``: the ``limit`` worst limits ``params``
    exceeds (see :func:`binding_constraints`) and what to try, in plain sentences."""
    from washout.params import all_presets, preset

    binding = binding_constraints(params, trajectories, platform)
    kinds = {b["constraint"] for b in binding}
    qty = {b["quantity"] for b in binding}
    opts = []
    if any(k.startswith(("st1", "st2", "st3")) for k in kinds):
        opts.append("the set is unstable: `washout check --params FILE` names the channel; "
                    "start from a stable preset")
    if kinds & {"st4_excursion", "st5_capacity"}:
        opts.append("lower gains: scaling.force_gain and rate_gain (the default tuning bounds "
                    "stop at 0.3; a start with lower gains, or a narrower space, reaches less "
                    "motion)")
        if qty & {"velocity", "acceleration"}:
            opts.append("softer input scaling: clip the scaled input with scaling.force_limit "
                        "(m/s^2) and rate_limit (rad/s), or lower the tilt rate limit, so "
                        "the peaks that exceed the actuators' velocity and acceleration are cut")
        if qty & {"excursion", "stroke"}:
            opts.append("faster washout: higher translational omega_n returns the platform to "
                        "neutral sooner and uses less travel")
        opts.append("a larger platform: --platform FILE.toml with more travel and faster "
                    "actuators (src/washout/data/platforms/*.toml are templates)")
    families = sorted(n for n in all_presets() if preset(n).family is not None)
    if families:
        opts.append("another cueing family: " + ", ".join(f"--params {n}" for n in families))
    else:
        opts.append("another cueing family (e.g. --params mpc once that family is installed; "
                    "model-predictive cueing keeps the platform inside its limits by "
                    "construction)")
    opts.append("a larger --budget (the search may not have found the feasible region yet)")
    return {"binding": binding[:limit], "options": opts}


def describe_binding(b: dict, trajectory: bool = True) -> str:
    """One entry of :func:`binding_constraints` as a short phrase (naming its trajectory
    unless ``trajectory`` is False)."""
    if b["quantity"] == "stability":
        return f"{b['constraint']}: channel {b['where']} unstable"
    return (f"{b['constraint']}: {b['where']} {b['quantity']} {b['used']:.0%} of its limit "
            f"(+{b['over']:.2f})" + (f" on {b['trajectory']}" if trajectory else ""))


# -- Pareto tuning -------------------------------------------------------------------------------

@dataclass(frozen=True)
class ParetoPoint:
    """One feasible point of the fidelity / motion front."""

    params: WashoutParams
    fidelity: float          # J_err + J_err_der + J_cor
    motion: float            # J_dis
    stroke_used: float | None  # max fraction of half-stroke over legs and trajectories


@dataclass(frozen=True)
class ParetoTuningResult:
    """The front (feasible points only, sorted by motion) and the chosen points."""

    points: list
    knee: int
    most_faithful: int
    least_motion: int
    nfev: int
    seed: int
    elapsed: float

    def pick(self, max_stroke: float) -> int | None:
        """Index of the most faithful point using at most ``max_stroke`` of the actuator
        stroke (a fraction, e.g. 0.8), or None if no point is that frugal."""
        ok = [i for i, p in enumerate(self.points)
              if p.stroke_used is not None and p.stroke_used <= max_stroke]
        return min(ok, key=lambda i: self.points[i].fidelity) if ok else None


def knee_index(F: np.ndarray) -> int:
    """The knee of a two-objective front: the point farthest from the line through its two
    extremes, in objectives normalised to [0, 1] (the usual "maximum distance" knee)."""
    F = np.asarray(F, dtype=float)
    if len(F) <= 2:
        return 0
    lo, hi = F.min(axis=0), F.max(axis=0)
    N = (F - lo) / np.where(hi > lo, hi - lo, 1.0)
    a, b = N[np.argmin(N[:, 0])], N[np.argmin(N[:, 1])]
    d = b - a
    norm = np.hypot(*d)
    if norm == 0:
        return 0
    dist = np.abs(d[0] * (N[:, 1] - a[1]) - d[1] * (N[:, 0] - a[0])) / norm
    return int(np.argmax(dist))


def tune_pareto(problem: FitnessProblem, start: WashoutParams, *,
                space: ParameterSpace | None = None, budget: int = DEFAULT_BUDGET,
                seed: int = 0, options: dict | None = None,
                workers=1) -> ParetoTuningResult:
    """The front of perception fidelity against motion cost, by S-MOFWA
    (:mod:`washout.optimize.multi`), under the same constraints as :func:`tune`; ``workers``
    as :func:`washout.optimize.multi.minimize_multi` (the front does not depend on it)."""
    from washout.optimize.multi import minimize_multi
    from washout.simulation import simulate

    space = space or ParameterSpace.default(start)
    problem = dataclasses.replace(problem, space=space) if problem.space is not space else problem
    t0 = time.perf_counter()
    res = minimize_multi(problem.objectives_batch, space.bounds, n_obj=2, budget=budget,
                         seed=seed, constraints="combined", vectorized=True, options=options,
                         workers=workers)
    feasible = np.asarray(res.cv) <= 0
    if not res.success or not feasible.any():
        raise ParameterError(
            f"no feasible parameter set found in {res.nfev} evaluations: raise --budget, or "
            "use a platform with more travel or milder trajectories")
    X, F = res.X[feasible], res.F[feasible]
    order = np.argsort(F[:, 1])
    X, F = X[order], F[order]
    points = []
    for x, f in zip(X, F, strict=True):
        p = _named(space.to_params(x), start)
        stroke = None
        if problem.platform is not None:
            plat = problem.platform
            # the commanded motion's utilisation, as the constraints judge it (the pipeline)
            stroke = max(float(np.max(simulate(p, tr, platform=plat, weights=problem.weights,
                                               keep=False).utilisation.stroke))
                         for tr in problem.trajectories)
        points.append(ParetoPoint(p, float(f[0]), float(f[1]), stroke))
    return ParetoTuningResult(points=points, knee=knee_index(F),
                              most_faithful=int(np.argmin(F[:, 0])),
                              least_motion=int(np.argmin(F[:, 1])), nfev=res.nfev, seed=seed,
                              elapsed=time.perf_counter() - t0)


__all__ = ["tune", "TuningResult", "DEFAULT_BUDGET", "tune_pareto", "ParetoTuningResult",
           "knee_index", "default_method", "classical_equivalent", "embed", "nests",
           "binding_constraints",
           "infeasibility_hints", "describe_binding"]
