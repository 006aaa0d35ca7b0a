"""Benchmark of the optimizers on the washout tuning problem itself.

Problem: :class:`washout.fitness.FitnessProblem` on the ``research`` platform with the default
weights and ``ParameterSpace.default`` of the starting preset:

- ``classical-*``: the ``utias`` preset (classical washout, 20 parameters);
- ``improved-*``: the ``improved`` preset (third-order translational, second-order rotational
  high-pass, fuzzy gain; 27 parameters);
- ``*-paper``: the ``paper`` scenario; ``*-train``: the training set ``TRAIN`` of several built-in
  scenarios (fitness summed, constraints worst-case, as ``washout optimize --input a --input b``).

Score of a run: ``J + 1000 * sum(max(g, 0))`` of its best point (J the fitness, g the
constraint values; a feasible point scores J). Every method starts from the preset clipped
into the box, where its interface allows one (CMA-ES: the initial mean; DE: ``x0``, one member
of its initial population; random search: the first point); NiaPy's algorithms take no start
point. Ours go through ``washout.tuning.tune``, which starts from the better (Deb's rules) of
that point and its classical equivalent (``washout.tuning.classical_equivalent``; two
evaluations not counted in the budget; the same point for the classical space).

Methods (``--methods``):

- ``ours:<m>`` for every ``m`` in ``washout.optimize.METHODS``, through ``washout.tuning.tune``
  (Deb's rules, ``TUNING_OPTIONS``), i.e. exactly what ``washout optimize`` does;
- ``cma``: pycma ``CMAEvolutionStrategy`` on the box normalised to [0, 1], sigma0 = 0.3, its
  default population (4 + 3 ln d) and bound handling, minimising the score, no restarts;
- ``de``: ``scipy.optimize.differential_evolution`` defaults (best1bin, popsize 15, Latin
  hypercube), ``polish=False``, minimising the score;
- ``niapy-dynfwa``, ``niapy-efwa``: NiaPy 2.7.1 on the normalised box with
  amplitude_init = 0.02 and amplitude_final = 0.001 (as in ``bench_fireworks.py``);
- ``random``: uniform random search.

Budgets: the methods that use the budget only to stop (CMA-ES, DE, random, our GFWA and FWA)
are run once with the largest budget and read off at every budget from their trace (the best
score among their first ``b`` evaluations is exactly what a run with budget ``b`` would give).
Every other method (ours, NiaPy: their amplitudes, spark counts or CM-FWA's end phase follow
the budget) is run separately at every budget.
Evaluations are counted by the problem wrapper, never by the libraries.

Jobs run in ``--workers`` processes (one job per process at a time, one thread each): scores
depend only on evaluations, not on time, so running jobs side by side does not change them.

Usage::

    python benchmarks/bench_tuning.py --problems improved-paper classical-paper \\
        --budgets 1500 5000 --seeds 5 --workers 2 --json --out docs/benchmarks-tuning.md
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from concurrent.futures import ProcessPoolExecutor

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

PENALTY = 1000.0
TRAIN = ("braking", "lane-change", "step")
PRESETS = {"classical": "utias", "improved": "improved"}
# Methods whose budget only stops them: run once at the largest budget, read off at the others.
# Ours among them: GFWA and FWA never read the budget (CM-FWA does: its end phase).
CHEAP = ("cma", "de", "random", "ours:gfwa", "ours:fwa")


def problem_names():
    return [f"{s}-{t}" for s in PRESETS for t in ("paper", "train")]


def build(problem, rate=100.0, duration=None):
    """(FitnessProblem with its space, start params) of a problem name."""
    from washout.fitness import FitnessProblem
    from washout.params import ParameterSpace, preset
    from washout.platform import platform_preset
    from washout.scenarios import scenario

    space_name, traj = problem.split("-", 1)
    start = preset(PRESETS[space_name])
    names = ["paper"] if traj == "paper" else list(TRAIN)
    trs = [scenario(n, rate=rate, duration=duration) for n in names]
    space = ParameterSpace.default(start)
    return FitnessProblem(trs, platform_preset("research"), space=space), start


class Scored:
    """Picklable objective: X (n, d) in the original box -> score, recording every evaluation."""

    def __init__(self, fp, budget):
        self.fp, self.budget = fp, budget
        self.scores = []

    def __call__(self, X):
        X = np.atleast_2d(np.asarray(X, dtype=float))
        J, G = self.fp.evaluate_batch(X)
        s = J + PENALTY * np.maximum(G, 0.0).sum(axis=1)
        s = np.where(np.isfinite(s), s, 1e12)
        self.scores.extend(s.tolist())
        return s

    def trace(self, budget):
        return np.minimum.accumulate(np.array(self.scores[:budget]))


def _unit(fp):
    b = fp.space.bounds
    return b[:, 0], b[:, 1] - b[:, 0]


class _DebTrace:
    """Picklable combined objective for our optimizer recording every evaluation's (J, cv)."""

    def __init__(self, fp):
        self.fp, self.J, self.cv = fp, [], []

    def __call__(self, X):
        J, G = self.fp.evaluate_batch(X)
        self.J.extend(J.tolist())
        self.cv.extend(np.maximum(G, 0.0).sum(axis=1).tolist())
        return J, G

    def trace(self, budget):
        """Score of the best point by Deb's rules among the first 1..budget evaluations."""
        best_J, best_cv, out = np.inf, np.inf, []
        for J, cv in zip(self.J[:budget], self.cv[:budget], strict=True):
            if (cv <= 0 < best_cv) or (cv <= 0 and best_cv <= 0 and J < best_J) or (
                    best_cv > 0 and 0 < cv < best_cv):
                best_J, best_cv = J, cv
            out.append(best_J + PENALTY * best_cv if np.isfinite(best_J) else 1e12)
        return np.array(out)


def run_ours_anytime(method, fp, start, budget, seed):
    """What ``washout.tuning.tune`` does (same optimizer, options, x0 and batches), with every
    evaluation recorded."""
    from washout.optimize import FireworksOptimizer
    from washout.optimize._evaluate import PopulationEvaluator
    from washout.tuning import TUNING_OPTIONS

    obj = _DebTrace(fp)
    x0 = fp.space.clip(fp.space.from_params(start))
    opt = FireworksOptimizer(fp.space.bounds, method=method, seed=seed, budget=budget,
                             options=TUNING_OPTIONS.get(method), x0=x0)
    with PopulationEvaluator(obj, constraints="combined", vectorized=True) as evaluate:
        while not opt.done:
            X = opt.ask()
            F, G = evaluate(X)
            opt.tell(X, F, G)
    return obj


def run_ours(method, fp, start, budget, seed):
    from washout.tuning import tune

    res = tune(fp, start, space=fp.space, method=method, budget=budget, seed=seed)
    J, G = fp.evaluate_batch(fp.space.from_params(res.params)[None, :])
    score = float(J[0] + PENALTY * np.maximum(G[0], 0).sum())
    h = res.history
    # best-so-far trace by Deb's rules, as a score
    best = np.array(h["best"]) + PENALTY * np.array(h["violation"])
    return score, {"nfev": h["nfev"], "best": best.tolist()}


def run_cma(fp, start, budget, seed):
    import cma

    lo, w = _unit(fp)
    obj = Scored(fp, budget)
    x0 = (fp.space.clip(fp.space.from_params(start)) - lo) / w
    es = cma.CMAEvolutionStrategy(x0, 0.3, {"bounds": [0, 1], "seed": seed + 1,
                                            "maxfevals": budget, "verbose": -9})
    while not es.stop() and len(obj.scores) < budget:
        U = np.array(es.ask())
        es.tell(list(U), obj(lo + U * w).tolist())
    return obj


def run_de(fp, start, budget, seed):
    from scipy.optimize import differential_evolution

    obj = Scored(fp, budget)
    d = len(fp.space.dims)
    npop = 15 * d
    x0 = fp.space.clip(fp.space.from_params(start))
    differential_evolution(lambda XT: obj(XT.T), fp.space.bounds, maxiter=-(-budget // npop),
                           popsize=15, tol=0.0, atol=0.0, polish=False, seed=seed,
                           vectorized=True, updating="deferred", x0=x0)
    return obj


def run_random(fp, start, budget, seed):
    lo, w = _unit(fp)
    obj = Scored(fp, budget)
    rng = np.random.default_rng(seed)
    obj(fp.space.clip(fp.space.from_params(start))[None, :])
    for i in range(1, budget, 100):
        obj(lo + rng.random((min(100, budget - i), len(lo))) * w)
    return obj


def run_niapy(cls_name, fp, start, budget, seed):
    import niapy.algorithms.basic as nb
    from niapy.problems import Problem as NProblem
    from niapy.task import Task

    lo, w = _unit(fp)
    obj = Scored(fp, budget)
    d = len(lo)

    class P(NProblem):
        def __init__(self):
            super().__init__(d, 0.0, 1.0)

        def _evaluate(self, u):
            return float(obj(lo + np.asarray(u)[None, :] * w)[0])

    algo = getattr(nb, cls_name)(seed=seed, amplitude_init=0.02, amplitude_final=0.001)
    algo.run(Task(problem=P(), max_evals=budget))
    return obj


NIAPY = {"niapy-dynfwa": "DynamicFireworksAlgorithm", "niapy-efwa": "EnhancedFireworksAlgorithm"}


def all_methods():
    from washout.optimize import METHODS
    return [f"ours:{m}" for m in METHODS] + ["cma", "de", *NIAPY, "random"]


def _job(args):
    method, problem, budget, seed, rate, duration = args
    fp, start = build(problem, rate, duration)
    t0 = time.perf_counter()
    if method.startswith("ours:") and method not in CHEAP:
        score, tr = run_ours(method[5:], fp, start, budget, seed)
    else:
        if method in NIAPY:
            obj = run_niapy(NIAPY[method], fp, start, budget, seed)
        else:
            if method.startswith("ours:"):
                obj = run_ours_anytime(method[5:], fp, start, budget, seed)
            else:
                obj = {"cma": run_cma, "de": run_de, "random": run_random}[method](
                    fp, start, budget, seed)
        t = obj.trace(budget)
        score = float(t[-1])
        tr = {"nfev": np.arange(1, len(t) + 1).tolist(), "best": t.tolist()}
    return method, problem, budget, seed, score, tr, time.perf_counter() - t0


def time_workers(problem, rate, budget, workers=(1, 2), repeats=3):
    """Wall time of ``washout.tuning.tune`` (the default method, seed 0) with each number of
    evaluation processes, alternated ``repeats`` times so load changes hit both alike.
    Returns ``{workers: [seconds, ...]}``."""
    from washout.tuning import tune

    fp, start = build(problem, rate)
    out = {w: [] for w in workers}
    for _ in range(repeats):
        for w in workers:
            t0 = time.perf_counter()
            tune(fp, start, space=fp.space, budget=budget, seed=0, workers=w)
            out[w].append(time.perf_counter() - t0)
    return out


def _read_off(tr, b):
    nf, best = np.asarray(tr["nfev"]), np.asarray(tr["best"])
    k = np.searchsorted(nf, b, side="right") - 1
    return float(best[k]) if k >= 0 else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", nargs="+", default=problem_names(), choices=problem_names())
    ap.add_argument("--budgets", nargs="+", type=int, default=[1500, 5000, 20000])
    ap.add_argument("--seeds", type=int, default=5, help="seeds FIRST .. FIRST+N-1")
    ap.add_argument("--first-seed", type=int, default=0, help="FIRST (default 0); runs with "
                    "other seeds saved by --save are tabulated together with --load")
    ap.add_argument("--methods", nargs="+", default=None, help="default: all; see --list")
    ap.add_argument("--list", action="store_true", help="print the method names and exit")
    ap.add_argument("--workers", type=int, default=2, help="processes running jobs side by side")
    ap.add_argument("--rate", type=float, default=100.0, help="scenario sample rate, Hz")
    ap.add_argument("--duration", type=float, default=None, help="truncate scenarios (s)")
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    ap.add_argument("--out", help="append the Markdown tables to this file")
    ap.add_argument("--plot", help="convergence figure (PNG) of the first problem")
    ap.add_argument("--save", help="append every finished run to this JSON-lines file")
    ap.add_argument("--load", nargs="+", default=None,
                    help="run nothing: tabulate the runs saved in these files (--save)")
    ap.add_argument("--time-workers", nargs="*", type=int, default=None, metavar="W",
                    help="run nothing else: time tune() on the first problem at the first "
                         "budget with these numbers of workers (default 1 2), 3 repeats")
    args = ap.parse_args(argv)
    if args.time_workers is not None:
        ws = tuple(args.time_workers or (1, 2))
        t = time_workers(args.problems[0], args.rate, args.budgets[0], ws)
        load = os.getloadavg()
        res = {str(w): {"seconds": v, "median_s": float(np.median(v)),
                        "evals_per_s": args.budgets[0] / float(np.median(v))}
               for w, v in t.items()}
        print(json.dumps({"problem": args.problems[0], "rate": args.rate,
                          "budget": args.budgets[0], "loadavg_after": load, "workers": res},
                         indent=1))
        return 0
    methods = args.methods or all_methods()
    if args.list:
        print("\n".join(all_methods()))
        return 0
    unknown = sorted(set(methods) - set(all_methods()))
    if unknown:
        ap.error(f"--methods: unknown {unknown}; expected some of {all_methods()}")
    bmax = max(args.budgets)
    jobs = []
    for p in args.problems:
        for m in methods:
            for s in range(args.first_seed, args.first_seed + args.seeds):
                for b in ([bmax] if m in CHEAP else sorted(args.budgets)):
                    jobs.append((m, p, b, s, args.rate, args.duration))
    jobs.sort(key=lambda j: -j[2])  # longest first: better packing over the workers
    t0 = time.perf_counter()
    results = []
    if args.load:
        want = set(jobs)
        for path in args.load:
            with open(path) as fh:
                for line in fh:
                    r = json.loads(line)
                    key = (r[0], r[1], r[2], r[3], args.rate, args.duration)
                    if key in want:
                        want.discard(key)
                        results.append(tuple(r))
        if want:
            print(f"# {len(want)} runs not in the files, e.g. {sorted(want)[0]}",
                  file=sys.stderr)
        wall = sum(r[6] for r in results) / args.workers
    else:
        with ProcessPoolExecutor(max_workers=args.workers) as ex:
            for r in ex.map(_job, jobs):
                results.append(r)
                print(f"# {r[0]:14s} {r[1]:16s} b={r[2]:6d} seed={r[3]} score={r[4]:.3f} "
                      f"({r[6]:.0f} s)", file=sys.stderr, flush=True)
                if args.save:
                    with open(args.save, "a") as fh:
                        fh.write(json.dumps(list(r)) + "\n")
        wall = time.perf_counter() - t0
    # scores[problem][method][budget] = list over seeds
    scores: dict = {}
    traces: dict = {}
    for m, p, b, _seed, score, tr, _ in results:
        for bb in args.budgets:
            if m in CHEAP:
                v = _read_off(tr, bb)
            elif b == bb:
                v = score
            else:
                continue
            scores.setdefault(p, {}).setdefault(m, {}).setdefault(bb, []).append(v)
        if b == bmax:
            traces.setdefault(p, {}).setdefault(m, []).append(tr)
    cmd = "python benchmarks/bench_tuning.py " + " ".join(
        shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:])
        if a != "--json")
    summary = {p: {m: {str(b): {"median": float(np.median(v)),
                                 "q25": float(np.percentile(v, 25)),
                                 "q75": float(np.percentile(v, 75)), "seeds": v}
                       for b, v in sorted(bm.items())}
                   for m, bm in pm.items()}
               for p, pm in scores.items()}
    md = _markdown(summary, args, methods, cmd, wall)
    if args.json:
        print(json.dumps({"command": cmd, "wall_s": wall, "budgets": args.budgets,
                          "seeds": args.seeds, "rate": args.rate, "duration": args.duration,
                          "results": summary}, indent=1))
    else:
        print(md)
    if args.out:
        with open(args.out, "a") as fh:
            fh.write(md)
    if args.plot:
        from washout.plotting import plot_convergence, save_figure
        p = args.problems[0]
        fig = plot_convergence(traces[p], logy=True, title=f"{p}, budget {bmax}, median of "
                               f"{args.seeds} seeds", ylabel="J + 1000 sum max(g, 0)")
        save_figure(fig, args.plot)
    return 0


def _markdown(summary, args, methods, cmd, wall):
    what = "sum of run times / workers" if args.load else "total wall time"
    lines = [f"\nCommand ({what} {wall:.0f} s, {args.workers} worker processes):\n",
             f"    {cmd}\n"]
    for p, pm in summary.items():
        lines.append(f"\n### {p}: median [IQR] score over seeds {args.first_seed}.."
                     f"{args.first_seed + args.seeds - 1}\n")
        lines.append("| method | " + " | ".join(f"budget {b}" for b in args.budgets) + " |")
        lines.append("|---|" + "---|" * len(args.budgets))
        best = {b: min(pm[m][str(b)]["median"] for m in pm if str(b) in pm[m])
                for b in args.budgets}
        for m in methods:
            if m not in pm:
                continue
            cells = []
            for b in args.budgets:
                c = pm[m].get(str(b))
                if c is None:
                    cells.append("-")
                    continue
                txt = f"{c['median']:.3f} [{c['q25']:.3f}, {c['q75']:.3f}]"
                cells.append(f"**{txt}**" if c["median"] <= best[b] else txt)
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
