"""``washout optimize``: tune washout parameters with a fireworks algorithm (paper Section 4.3)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from washout.cli import UsageError, _common
from washout.optimize import METHODS

#: Largest --budget accepted (a week of evaluations at the measured ~100 per second).
MAX_BUDGET = 10**8


def register(sub) -> None:
    p = sub.add_parser(
        "optimize",
        help="tune washout parameters for trajectories and a platform (fireworks algorithm)",
        description="Tune the washout parameters (omega_n, zeta, omega_b per channel, gains, "
                    "tilt-rate limit, fuzzy gain) to minimise the paper's fitness under the "
                    "Hurwitz and platform constraints. --input may be repeated: the fitness is "
                    "summed over the trajectories.",
    )
    _common.add_input_options(p, multiple=True)
    p.add_argument("--scenario-seed", type=int, default=None,
                   help="seed of random scenarios (white-noise)")
    _common.add_params_options(p, default="improved")
    _common.add_platform_option(p)
    g = p.add_argument_group("optimizer")
    g.add_argument("--method", default=None, choices=METHODS,
                   help="optimizer (default: washout.optimize's default method; --multi "
                        "uses S-MOFWA)")
    g.add_argument("--budget", type=int, default=None,
                   help="fitness evaluations (default 10000: about 2 min for a 60 s trajectory "
                        "at 100 Hz on one core)")
    g.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    g.add_argument("--workers", type=int, default=None,
                   help="processes evaluating the population (default -1: one per CPU, "
                        "measured faster than 1 on two cores, docs/benchmarks-tuning.md, also "
                        "with --multi); same result")
    g.add_argument("--multi", action="store_true",
                   help="Pareto front of fidelity against motion instead of one optimum "
                        "(S-MOFWA; writes a CSV, a plot and TOML files for chosen points)")
    g.add_argument("--max-stroke", type=float, default=None, metavar="FRACTION",
                   help="with --multi: also pick the most faithful point using at most this "
                        "fraction of the actuator stroke, e.g. 0.8")
    o = p.add_argument_group("output")
    o.add_argument("--out", default="tuned.toml", metavar="PARAMS.toml",
                   help="tuned parameters (default tuned.toml); the report goes beside it as "
                        ".json and the checkpoint as .checkpoint.json. With --multi it names "
                        "the stem: STEM-knee.toml, STEM-fidelity.toml, STEM-motion.toml "
                        "(STEM-pick.toml), STEM-front.csv/.json/.png")
    o.add_argument("--validate", action="append", metavar="LOG.csv",
                   help="a log not tuned on (repeatable, same column and unit options as "
                        "--input): the tuned set is scored on it, under 'validation' in the "
                        "JSON")
    o.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    o.add_argument("--resume", action="store_true",
                   help="continue an interrupted run from its checkpoint (same options)")
    o.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from washout.fitness import FitnessProblem

    out = _common.check_output_path(args.out, "--out")
    if out.suffix.lower() != ".toml":
        raise UsageError(f"--out: expected a .toml file name, got {out.name}")
    stem = out.with_suffix("")
    beside = ([f"{stem}-{k}.toml" for k in ("knee", "fidelity", "motion", "pick")]
              + [f"{stem}-front.{e}" for e in ("csv", "json", "png")] if args.multi
              else [out.with_suffix(".json"), out.with_name(out.stem + ".checkpoint.json")])
    for path in beside:  # every file this run writes, before any work
        _common.check_output_path(path, "--out")
    budget = args.budget
    if budget is not None and not 1 <= budget <= MAX_BUDGET:
        raise UsageError(f"--budget: expected 1 to {MAX_BUDGET} evaluations, got {budget}")
    if args.seed < 0:  # (numpy's own message names no option)
        raise UsageError(f"--seed: expected an integer >= 0, got {args.seed}")
    if args.workers is not None:
        _common.check_workers(args.workers)
    if args.max_stroke is not None and not args.multi:
        raise UsageError("--max-stroke picks a point of a Pareto front: use it with --multi")
    start = _common.params_from_args(args)
    platform = _common.platform_from_args(args)
    if args.validate and args.input:
        _common.check_read_once([*args.input, *args.validate], "--input/--validate")
    trajectories = _common.load_trajectories(args)
    _common.warn_short_training(trajectories)
    validation = []
    if args.validate:
        if args.multi:
            raise UsageError("--validate scores one tuned set: use it without --multi")
        validation = _common.load_trajectories(
            argparse.Namespace(**{**vars(args), "scenario": None, "input": args.validate}))
        _common.check_held_out(trajectories, validation, "--validate")
    problem = FitnessProblem(trajectories, platform)
    if args.multi:
        return _run_multi(args, problem, start, out, budget)
    return _run_single(args, problem, start, out, budget, validation)


def _scores(params, trajectories, platform, ok=True) -> dict:
    """Fitness, constraints and metrics of ``params`` on each trajectory (None if unstable)."""
    from washout.simulation import simulate

    out = {}
    for t in trajectories:
        if not ok:
            out[t.name] = None
            continue
        r = simulate(params, t, platform=platform)
        out[t.name] = {**r.fitness.to_dict(), "metrics": r.metrics.to_dict()}
    return out


def _run_single(args, problem, start, out: Path, budget, validation=()) -> int:
    from washout.simulation import simulate
    from washout.stability import check_params
    from washout.tuning import DEFAULT_BUDGET, describe_binding, infeasibility_hints, tune

    budget = DEFAULT_BUDGET if budget is None else budget
    checkpoint = out.with_name(out.stem + ".checkpoint.json")
    bar, update = _common.progress_bar(args, budget)
    try:
        workers = -1 if args.workers is None else args.workers
        res = tune(problem, start, method=args.method, budget=budget, seed=args.seed,
                   workers=workers, checkpoint=checkpoint, resume=args.resume,
                   progress=update)
    finally:
        if bar is not None:
            bar.close()
    res.params.to_toml(out)
    report = res.to_dict()
    report["params_file"] = str(out)
    report["checkpoint"] = str(checkpoint)
    report["trajectories"] = [t.name for t in problem.trajectories]
    start_ok = check_params(start).stable  # an unstable start cannot be simulated
    report["metrics"] = {
        t.name: {"before": simulate(start, t).metrics.to_dict() if start_ok else None,
                 "after": simulate(res.params, t).metrics.to_dict()}
        for t in problem.trajectories
    }
    if validation:
        before = _scores(start, validation, problem.platform, start_ok)
        after = _scores(res.params, validation, problem.platform)
        report["validation"] = {t.name: {"before": before[t.name], "after": after[t.name]}
                                for t in validation}
    hints = None
    if not res.after.feasible:
        hints = infeasibility_hints(res.params, problem.trajectories, problem.platform)
        report["infeasible"] = hints
    text = _common.dumps(report)
    _common.atomic_write_text(out.with_suffix(".json"), text + "\n")
    if args.json:
        sys.stdout.write(text + "\n")
    else:
        b, a = res.before, res.after
        print(f"{res.method}: {res.nfev} evaluations, {res.nit} generations, seed {res.seed}, "
              f"{res.elapsed:.1f} s" + (" (interrupted)" if res.interrupted else ""))
        print(f"fitness {b.total:.4g} -> {a.total:.4g}; feasible {b.feasible} -> {a.feasible}")
        for k in b.terms:
            print(f"  {k:8} {b.terms[k]:10.4g} -> {a.terms[k]:10.4g}")
        for name, v in report.get("validation", {}).items():
            a, b = v["after"], v["before"]
            was = "" if b is None else (f"{b['fitness']['total']:.4g} "
                                        f"({'feasible' if b['feasible'] else 'infeasible'}) -> ")
            print(f"validation {name} (not tuned on): fitness {was}"
                  f"{a['fitness']['total']:.4g} ({'feasible' if a['feasible'] else 'infeasible'})")
        if hints is not None:
            print("still infeasible; binding constraints:")
            for b in hints["binding"]:
                print(f"  {describe_binding(b)}")
            print("what to try:")
            for o in hints["options"]:
                print(f"  - {o}")
        print(f"parameters: {out}   report: {out.with_suffix('.json')}")
        if res.interrupted:
            print(f"resume with the same options and --resume (checkpoint {checkpoint})")
    return 130 if res.interrupted else 0


def _run_multi(args, problem, start, out: Path, budget) -> int:
    from washout.tuning import DEFAULT_BUDGET, tune_pareto

    if args.resume:
        raise UsageError("--resume works with single-objective runs only (not with --multi)")
    if args.method is not None:
        raise UsageError("--method chooses a single-objective variant; --multi uses S-MOFWA")
    if args.max_stroke is not None and not 0 < args.max_stroke:
        raise UsageError(f"--max-stroke: expected a fraction > 0, got {args.max_stroke}")
    if args.max_stroke is not None and problem.platform is None:
        raise UsageError("--max-stroke needs a platform")
    res = tune_pareto(problem, start, budget=DEFAULT_BUDGET if budget is None else budget,
                      seed=args.seed, workers=-1 if args.workers is None else args.workers)
    stem = out.with_suffix("")
    chosen = {"knee": res.knee, "fidelity": res.most_faithful, "motion": res.least_motion}
    no_pick = False
    if args.max_stroke is not None:
        i = res.pick(args.max_stroke)
        if i is None:
            no_pick = True  # reported after the front is written, so the run is not lost
        else:
            chosen["pick"] = i
    files = {}
    for label, i in chosen.items():
        path = Path(f"{stem}-{label}.toml")
        res.points[i].params.to_toml(path)
        files[label] = str(path)
    lines = ["index,fidelity,motion,stroke_used,chosen"]
    for i, p in enumerate(res.points):
        tags = "+".join(k for k, j in chosen.items() if j == i)
        stroke = "" if p.stroke_used is None else f"{p.stroke_used:.6g}"
        lines.append(f"{i},{p.fidelity:.9g},{p.motion:.9g},{stroke},{tags}")
    front_csv = Path(f"{stem}-front.csv")
    _common.atomic_write_text(front_csv, "\n".join(lines) + "\n")
    plot = Path(f"{stem}-front.png")
    from washout.plotting import plot_tuning_front, save_figure

    save_figure(plot_tuning_front(res.points, chosen), plot)
    report = {
        "evaluations": res.nfev, "seed": res.seed, "elapsed_s": res.elapsed,
        "front": [{"fidelity": p.fidelity, "motion": p.motion, "stroke_used": p.stroke_used}
                  for p in res.points],
        "chosen": {k: {"index": i, "file": files[k]} for k, i in chosen.items()},
        "front_csv": str(front_csv), "plot": str(plot),
    }
    text = _common.dumps(report)
    _common.atomic_write_text(Path(f"{stem}-front.json"), text + "\n")
    if args.json:
        sys.stdout.write(text + "\n")
    else:
        print(f"S-MOFWA: {res.nfev} evaluations, {len(res.points)} feasible points on the front, "
              f"{res.elapsed:.1f} s")
        for k, i in chosen.items():
            p = res.points[i]
            st = "" if p.stroke_used is None else f", stroke {p.stroke_used:.0%}"
            print(f"  {k:8} fidelity {p.fidelity:.4g}, motion {p.motion:.4g}{st}: {files[k]}")
        print(f"front: {front_csv}  plot: {plot}")
    if no_pick:
        raise UsageError(f"--max-stroke {args.max_stroke}: no point of the front uses that "
                         f"little stroke (the front is written: {front_csv})")
    return 0
