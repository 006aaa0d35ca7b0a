"""``washout pareto``: compare multi-objective optimisers on a test problem.

Example::

    washout pareto --problem eq16 --algorithms mofwa,nsga2,smpso,random --budget 10000 --seeds 11 \
        --plot eq16.png

prints the median and interquartile range of the normalised hypervolume, IGD+, spacing and
spread over the seeds (``--json``: one JSON object), and with ``--plot`` draws the first seed's
front of each algorithm side by side over the reference front in grey, like the paper's Figs. 5
and 6.
"""

from __future__ import annotations

import json
import math

from washout.errors import ParameterError

_ARROWS = {"hv": "hv (up)", "igd_plus": "igd+ (down)", "spacing": "spacing (down)",
           "spread": "spread (down)"}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "pareto",
        help="compare multi-objective optimisers (S-MOFWA, NSGA-II, SMPSO, ...) on a problem",
        description=(
            "Run multi-objective optimisers on a test problem over several seeds at the same "
            "evaluation budget and report normalised hypervolume, IGD+, spacing and spread "
            "(median and IQR)."
        ),
    )
    p.add_argument("--problem", required=True,
                   help="eq16, mop7, zdt1, zdt2, zdt3 or dtlz2")
    p.add_argument("--algorithms", default="mofwa,nsga2,smpso,random",
                   help="comma-separated from mofwa, mofwa_hv, mofwa_even, mofwa_reflect, "
                   "nsga2 (pymoo), mopso_cd "
                   "(MOPSO-CD, pymoo; old name mopso), smpso, omopso (jMetalPy), random "
                   "(default: mofwa,nsga2,smpso,random)")
    p.add_argument("--budget", type=int, default=10_000, help="evaluations per run")
    p.add_argument("--seeds", type=int, default=11, help="number of seeds (0 .. K-1)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FIG.png", help="save the fronts (first seed) to this file")
    p.set_defaults(func=run)


def run(args) -> int:
    from washout.cli._common import check_plot_path
    from washout.optimize.multi.compare import ALGORITHMS, compare
    from washout.optimize.multi.problems import get_problem

    check_plot_path(args.plot, "--plot")
    problem = get_problem(args.problem)
    names = [a.strip().lower() for a in str(args.algorithms).split(",") if a.strip()]
    if not names:
        raise ParameterError("--algorithms is empty; expected e.g. mofwa,nsga2,smpso,random")
    for name in names:
        if name not in ALGORITHMS:
            raise ParameterError(
                f"unknown algorithm {name!r}; expected some of {', '.join(ALGORITHMS)}"
            )
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:  # (it ran twice and was reported as two rows of one name)
        raise ParameterError(f"--algorithms: {twice[0]!r} is named twice")
    if not 1 <= args.budget <= 10**8:
        raise ParameterError(f"--budget must be 1 to 100000000 evaluations, got {args.budget}")
    if not 1 <= args.seeds <= 1000:
        raise ParameterError(f"--seeds must be 1 to 1000, got {args.seeds}")
    result = compare(problem, names, args.budget, args.seeds, keep_fronts=bool(args.plot))
    if args.plot:
        from washout.plotting import plot_fronts, save_figure

        save_figure(plot_fronts(problem, result), args.plot)
    if args.json:
        payload = {
            "problem": result["problem"],
            "budget": result["budget"],
            "seeds": result["seeds"],
            "reference_hv": result["reference_hv"],
            "algorithms": {
                name: {m: {"median": _num(e[m]["median"]), "iqr": _num(e[m]["iqr"])}
                       for m in ("hv", "igd_plus", "spacing", "spread")}
                for name, e in result["algorithms"].items()
            },
        }
        if args.plot:
            payload["plot"] = args.plot
        print(json.dumps(payload))
    else:
        print(_table(result))
        if args.plot:
            print(f"fronts written to {args.plot}")
    return 0


def _num(v: float):
    return None if not math.isfinite(v) else v


def _table(result: dict) -> str:
    head = (f"{result['problem']}: {result['budget']} evaluations, {result['seeds']} seeds, "
            f"median [IQR] on normalised objectives; reference front hv = "
            f"{result['reference_hv']:.4f}")
    cols = ["algorithm", *(_ARROWS[m] for m in ("hv", "igd_plus", "spacing", "spread"))]
    rows = []
    for name, e in result["algorithms"].items():
        rows.append([name, *(f"{e[m]['median']:.4f} [{e[m]['iqr']:.4f}]"
                             for m in ("hv", "igd_plus", "spacing", "spread"))])
    widths = [max(len(r[i]) for r in [cols, *rows]) for i in range(len(cols))]
    lines = [head, "  ".join(c.ljust(w) for c, w in zip(cols, widths, strict=True))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)
