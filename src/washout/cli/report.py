"""``washout report``: the paper's Section 5 comparison, measured on the training data and out of
sample, as an HTML page, a Markdown summary and ``table.json``."""

from __future__ import annotations

from washout.cli import UsageError, _common
from washout.optimize import METHODS


def register(sub) -> None:
    p = sub.add_parser(
        "report",
        help="the paper's comparison measured: Table 1, utias, tuned classical and improved, "
             "other families, in and out of sample",
        description="Tune the classical and the improved washout (several seeds), compare them "
                    "with Table 1, utias (Table 1 + 3 deg/s tilt-rate limit), the improved "
                    "preset and every other family's preset on the training trajectories "
                    "(the paper scenario, or --input logs) and out of sample (held-out logs, "
                    "filtered white noise, built-in manoeuvres), and write figures, table.json, "
                    "report.html and report.md.",
    )
    _common.add_input_options(p, multiple=True)
    p.add_argument("--holdout", type=int, default=None, metavar="K",
                   help="with --input: hold out the last K logs (out of sample; default 1 "
                        "with several logs, 0 with one)")
    p.add_argument("--out", default="washout-report", metavar="DIR",
                   help="output folder (default washout-report)")
    p.add_argument("--budget", type=int, default=None,
                   help="evaluations of each tuning run (default 1500)")
    p.add_argument("--seeds", type=int, default=None,
                   help="tuning runs per tuned row, seeds SEED .. SEED+N-1 (default 5)")
    p.add_argument("--seed", type=int, default=0, help="first tuning seed (default 0)")
    p.add_argument("--method", default=None, choices=METHODS,
                   help="optimizer of the tuning runs (default: washout optimize's)")
    p.add_argument("--workers", type=int, default=-1,
                   help="processes running tuning runs side by side (default -1: every CPU)")
    _common.add_platform_option(p)
    p.add_argument("--no-figures", dest="figures", action="store_false",
                   help="tables and summary only (no figures; much faster)")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from washout import report as rp

    budget = rp.REPORT_BUDGET if args.budget is None else args.budget
    seeds = rp.REPORT_SEEDS if args.seeds is None else args.seeds
    from washout.cli.optimize import MAX_BUDGET

    if not 1 <= budget <= MAX_BUDGET:
        raise UsageError(f"--budget: expected 1 to {MAX_BUDGET} evaluations, got {budget}")
    if not 1 <= seeds <= 1000:
        raise UsageError(f"--seeds: expected 1 to 1000, got {seeds}")
    _common.check_workers(args.workers)
    if args.platform is None or str(args.platform).lower() == "none":
        raise UsageError("report: a platform is needed (its limits are part of the comparison)")
    if args.holdout is not None and not args.input:
        raise UsageError("--holdout chooses held-out logs: use it with --input")
    _common.check_output_dir(args.out, "--out")
    if args.input or args.scenario:
        logs = _common.load_trajectories(args)
    else:
        logs = None
    if args.scenario:  # a built-in training scenario: not also out of sample
        training, oos = rp.default_trajectories(args.rate)
        oos = [t for t in oos if t.name != logs[0].name]
        training = logs
    else:
        training, oos = rp.default_trajectories(args.rate, logs, args.holdout)
        # out of sample means not tuned on: a held-out log that is a training one (the same
        # file twice, a copy) is refused; a built-in equal to a training log (a log written
        # from it) is left out, as the training scenario is above
        held = [t for t in oos if any(t is log for log in logs or ())]
        _common.check_held_out(training, held, "--input (held out)")
        oos = [t for t in oos
               if any(t is h for h in held) or not any(_common.same_samples(t, r)
                                                       for r in training)]
    _common.warn_short_training(training)
    platform = _common.platform_from_args(args)
    evals = sum(r.budget(budget) for r in rp.row_specs() if r.tuned_from is not None)
    bar, update = _common.progress_bar(args, evals * seeds, desc="tuning")
    try:
        rep = rp.build_report(args.out, budget=budget, seed=args.seed, seeds=seeds,
                              platform=platform, method=args.method, workers=args.workers,
                              training=training, out_of_sample=oos, figures=args.figures,
                              progress=update)
    finally:
        if bar is not None:
            bar.close()
    if args.json:
        _common.print_json(rep.table)
    else:
        for line in rep.table["summary"]:
            print(f"- {line}")
        print(f"report: {rep.files['html']}  summary: {rep.files['markdown']}")
    return 0
