"""The paper's Section 5, measured honestly: every parameter family on the training data and
out of sample.

:func:`build_report` compares the sets of :data:`ROWS` (one line each; every non-classical
preset of :func:`washout.params.all_presets` is added automatically):

- ``table1``: the classical washout with the paper's Table 1 exactly (no tilt-rate limit);
- ``utias``: Table 1 plus the 3 deg/s tilt-rate limit that the table does not have;
- ``classical-tuned``: the classical washout tuned from ``utias``;
- ``improved``: the paper's improved structure with our starting values (no values published);
- ``improved-tuned``: the improved washout tuned from ``improved``;
- the other families' presets (``adaptive``, ``optimal``, ``nonlinear``, ``mpc``, ...), as given.

Tuned rows are tuned once per seed (``seeds``, at least 5 by default) on the training
trajectories (the ``paper`` scenario, or the user's logs) and give the median and the
interquartile range over the seeds. Every row is evaluated on the training trajectories and,
out of sample, on held-out logs, filtered white noise and built-in manoeuvres it was not tuned
on. The page defines its terms (J, ISE, thresholds, excited axes) and its summary is generated
from the numbers: every comparison is stated, whichever way it goes.

Written into ``out_dir``: ``report.html`` (self-contained, figures embedded), ``report.md``,
the figures, ``table.json`` (with the ``rows`` list) and the tuned sets ``optimised.toml``
(improved, best seed on the training data) and ``classical-tuned.toml``.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import math
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from washout._io import atomic_write_text
from washout.conventions import DOF_NAMES, F_REST
from washout.errors import ParameterError, TrajectoryError, WashoutError
from washout.fitness import FitnessProblem, FitnessWeights
from washout.params import all_presets, preset
from washout.perception import THRESHOLDS, THRESHOLDS_SOURCE, VestibularModel
from washout.platform import load_platform
from washout.scenarios import scenario
from washout.simulation import SimulationResult, simulate
from washout.tuning import (
    TuningResult,
    binding_constraints,
    default_method,
    describe_binding,
    infeasibility_hints,
    nests,
    tune,
)

#: Evaluations of each tuning run by default (a row's ``budget_share`` of it). With the default
#: 5 seeds, two classical and three family tuned rows, the whole report takes 2-4 min on two
#: idle cores (README, "What the main job finds"); ``--budget`` and ``--seeds`` for a longer
#: study.
REPORT_BUDGET = 1500
#: Seeds per tuned row by default (median and IQR need several).
REPORT_SEEDS = 5

#: Built-in scenarios every row is evaluated on out of sample (never tuned on), besides
#: filtered white noise (the paper's Fig. 10) and any held-out logs.
OUT_OF_SAMPLE = ("braking", "lane-change", "low-amplitude")

#: The paper's own figures (Kong et al., Section 5): correlation of simulated vs reference
#: perception and maximum perception error, commonly used vs optimised parameters.
PAPER = {"correlation": (0.85, 0.97), "max_error": (0.65, 0.35)}


@dataclass(frozen=True)
class RowSpec:
    """One row of the comparison: a name and how to obtain its parameters.

    ``tuned_from`` is None for a preset used as it is (``preset``), or the preset a tuning run
    starts from (once per seed).
    """

    name: str
    preset: str
    tuned_from: str | None = None
    note: str | None = None
    #: Fraction of the report's budget a tuned row gets (the family rows: their candidates
    #: cost 3-10 times a classical one's, so a full budget would make the report ~5x longer).
    budget_share: float = 1.0

    def budget(self, budget: int) -> int:
        """Evaluations of each of this row's tuning runs when the report's budget is
        ``budget``."""
        return max(1, round(budget * self.budget_share))

    @property
    def how(self) -> str:
        if self.note:
            return self.note
        if self.tuned_from is not None:
            return f"tuned from preset `{self.tuned_from}`, once per seed"
        doc = (all_presets()[self.preset].__doc__ or "").strip().split("\n\n")[0]
        return f"preset `{self.preset}`" + (f": {' '.join(doc.split())}" if doc else "")


def preset_row(name: str, note: str | None = None) -> RowSpec:
    return RowSpec(name, name, note=note)


def tuned_row(name: str, start: str, note: str | None = None, *,
              budget_share: float = 1.0) -> RowSpec:
    return RowSpec(name, start, tuned_from=start, note=note, budget_share=budget_share)


#: Budget share of the families' tuned rows (see RowSpec.budget_share).
FAMILY_SHARE = 1 / 3


#: The rows, in order. Add a family as one line (``preset_row("mpc")``,
#: ``tuned_row("mpc-tuned", "mpc")``); non-classical presets of
#: :func:`washout.params.all_presets` are appended automatically by :func:`row_specs`.
ROWS: tuple[RowSpec, ...] = (
    preset_row("table1", "the paper's Table 1 exactly: classical washout, unity gains, no "
                         "tilt-rate limit (the table has none)"),
    preset_row("utias", "Table 1 plus a 3 °/s tilt-rate limit (our addition, the usual "
                        "choice below the rotation threshold)"),
    tuned_row("classical-tuned", "utias", "the classical washout tuned from utias (21 "
                                          "parameters, tilt-rate limit 1-5 °/s, tilt "
                                          "acceleration limit 10-300 °/s²), once per seed"),
    preset_row("improved", "the paper's improved structure (fuzzy gain, third-order "
                           "translational and second-order rotational high-pass) with our "
                           "starting values (the paper publishes none; a 100 °/s² tilt "
                           "acceleration limit)"),
    tuned_row("improved-tuned", "improved", "the improved washout tuned from improved (28 "
                                            "parameters, tilt acceleration limit 10-300 °/s²),"
                                            " once per seed"),
    preset_row("adaptive"),
    tuned_row("adaptive-tuned", "adaptive", "the coordinated adaptive washout tuned from "
                                            "adaptive (its classical base, adaptation rates, "
                                            "gain bounds and leak), once per seed, with a "
                                            "third of the budget", budget_share=FAMILY_SHARE),
    preset_row("optimal"),
    tuned_row("optimal-tuned", "optimal", "the optimal (LQ) washout tuned from optimal (its "
                                          "Bryson scales and noise bandwidth), once per seed, "
                                          "with a third of the budget",
              budget_share=FAMILY_SHARE),
    preset_row("nonlinear"),
    tuned_row("nonlinear-tuned", "nonlinear", "the nonlinear washout tuned from nonlinear (the "
                                              "optimal scales, growth and weight cap), once "
                                              "per seed, with a third of the budget",
              budget_share=FAMILY_SHARE),
)

#: Rows compared as the paper compares them: (optimised, commonly used).
CLAIMS = (("improved-tuned", "table1"), ("improved-tuned", "utias"))


def row_specs() -> list[RowSpec]:
    """:data:`ROWS` plus one preset row per registered non-classical preset (a family's)."""
    rows = list(ROWS)
    have = {r.name for r in rows}
    for name in all_presets():
        if name not in have and preset(name).family is not None:
            rows.append(preset_row(name))
    return rows


@dataclass
class Report:
    table: dict
    files: dict
    tuning: dict


# -- metrics ---------------------------------------------------------------------------------

def excited_axes(res: SimulationResult) -> dict[str, bool]:
    """Whether each axis is excited: the RMS of its reference perception's deviation from rest
    (a level cab at rest, through the same vestibular model) exceeds its perception threshold
    (:data:`washout.perception.THRESHOLDS`)."""
    ref, _ = res.perceived()
    model = VestibularModel(res.trajectory.dt)
    rest_s = model.perceive(np.tile(F_REST, (2, 1)), np.zeros((2, 3)))
    rest = np.hstack([rest_s.specific_force[0], rest_s.angular_velocity[0]])
    rms = np.sqrt(np.mean((ref - rest) ** 2, axis=0))
    return {d: bool(rms[j] > THRESHOLDS[d]) for j, d in enumerate(DOF_NAMES)}


def row_metrics(res: SimulationResult, excited: dict[str, bool]) -> dict:
    """The metrics of one simulation (see the page's definitions)."""
    m = res.metrics
    ex = [d for d in DOF_NAMES if excited[d]]
    f_ex = [d for d in ("fx", "fy", "fz") if excited[d]] or ["fx", "fy", "fz"]
    u = res.utilisation
    return {
        "correlation_fx": m.correlation["fx"],
        "correlation_mean": float(np.mean([m.correlation[d] for d in ex])) if ex else None,
        "max_error_fx": m.max_error["fx"],
        "max_error_f": max(m.max_error[d] for d in f_ex),
        "ise_f": sum(m.ise[d] for d in ("fx", "fy", "fz")),
        "ise_w": sum(m.ise[d] for d in ("wx", "wy", "wz")),
        "fitness": res.fitness.total,
        "feasible": res.fitness.feasible,
        "stroke_used": None if u is None else float(np.max(u.stroke)),
        "actuator_peak": None if u is None else float(u.peak),
        "samples_over_limit": None if u is None else int(u.n_violations),
        "limiter_acted": res.limiter_acted,
        "excursion": dict(m.excursion),
        "constraints": dict(res.fitness.constraints),
        "correlation": dict(m.correlation),
        "max_error": dict(m.max_error),
        "ise": dict(m.ise),
    }


_SCALARS = ("correlation_fx", "correlation_mean", "max_error_fx", "max_error_f", "ise_f",
            "ise_w", "fitness", "stroke_used", "actuator_peak", "samples_over_limit",
            "limiter_acted")
_DICTS = ("excursion", "constraints", "correlation", "max_error", "ise")


def _median(vals):
    v = [x for x in vals if x is not None and math.isfinite(x)]
    return float(np.median(v)) if v else None


def _quartiles(vals):
    v = [x for x in vals if x is not None and math.isfinite(x)]
    return [float(np.percentile(v, 25)), float(np.percentile(v, 75))] if v else None


def aggregate(per_set: list[dict]) -> dict:
    """Metrics over several parameter sets (one per seed): the median of every number, the
    quartiles of the scalar ones under ``iqr`` ([25th, 75th] percentile), ``feasible`` only
    if every set is, and ``feasible_sets`` / ``sets`` counts."""
    out = {k: _median([s[k] for s in per_set]) for k in _SCALARS}
    for k in ("samples_over_limit", "limiter_acted"):
        if out[k] is not None:
            out[k] = float(out[k])
    for k in _DICTS:
        out[k] = {a: _median([s[k][a] for s in per_set]) for a in per_set[0][k]}
    out["feasible_sets"] = sum(bool(s["feasible"]) for s in per_set)
    out["sets"] = len(per_set)
    out["feasible"] = out["feasible_sets"] == out["sets"]
    out["iqr"] = {k: _quartiles([s[k] for s in per_set]) for k in _SCALARS}
    return out


# -- tuning jobs -----------------------------------------------------------------------------

def _tune_job(args) -> TuningResult:
    trajectories, plat, start, budget, seed, method, starts = args
    return tune(FitnessProblem(trajectories, plat), preset(start), budget=budget, seed=seed,
                method=method, starts=starts)


def _deb_key(r: TuningResult):
    cv = sum(max(v, 0.0) for v in r.after.constraints.values())
    return (0, r.after.total) if r.after.feasible else (1, cv)


def _run_tuning(jobs, workers, progress, total, done=0):
    """Tuning results in job order; each job is one seed, run in ``workers`` processes
    (``done``: evaluations already reported to ``progress``)."""
    results = [None] * len(jobs)
    best = (math.inf, False)

    def report(i, r):
        nonlocal done, best
        results[i] = r
        done += r.nfev
        if r.after.feasible and (not best[1] or r.after.total < best[0]):
            best = (r.after.total, True)
        elif not best[1]:
            best = (min(best[0], r.after.total), False)
        if progress is not None:
            progress(done, total, best[0], best[1])

    if workers <= 1 or len(jobs) <= 1:
        for i, job in enumerate(jobs):
            report(i, _tune_job(job))
    else:
        import multiprocessing

        ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx) as pool:
            futures = {pool.submit(_tune_job, job): i for i, job in enumerate(jobs)}
            from concurrent.futures import as_completed

            for fut in as_completed(futures):
                report(futures[fut], fut.result())
    return results


# -- the comparison --------------------------------------------------------------------------

def default_trajectories(rate: float = 100.0, logs=None, holdout: int | None = None):
    """``(training, out_of_sample)`` trajectories.

    Without ``logs``: training on the ``paper`` scenario. With logs: training on all but the
    last ``holdout`` of them (default: 1 when there are several, 0 for one log), which are
    held out. Out of sample always: the held-out logs, filtered white noise (seed 0) and the
    :data:`OUT_OF_SAMPLE` scenarios, and ``paper`` when training on logs (a built-in is named
    ``NAME (built-in)`` where a log has its name).
    """
    if logs:
        logs = list(logs)
        k = (1 if len(logs) > 1 else 0) if holdout is None else int(holdout)
        if not 0 <= k < len(logs):
            raise TrajectoryError(f"holdout: expected 0 to {len(logs) - 1} held-out logs of "
                             f"{len(logs)}, got {k}")
        training, held = logs[:len(logs) - k], logs[len(logs) - k:]
    else:
        training, held = [scenario("paper", rate=rate)], []
    builtin = [scenario("white-noise", rate=rate, seed=0)]
    builtin += [scenario(n, rate=rate) for n in OUT_OF_SAMPLE + (("paper",) if logs else ())]
    taken = {t.name for t in training + held}
    builtin = [dataclasses.replace(t, name=f"{t.name} (built-in)") if t.name in taken else t
               for t in builtin]
    return training, held + builtin


def build_report(out_dir: str | Path, *, budget: int = REPORT_BUDGET, seed: int = 0,
                 seeds: int = REPORT_SEEDS, platform="research", method: str | None = None,
                 workers: int | None = None, training=None, out_of_sample=None,
                 rows: list[RowSpec] | None = None, figures: bool = True,
                 progress: Callable | None = None) -> Report:
    """Run the comparison and write the report into ``out_dir`` (created if missing).

    Parameters
    ----------
    budget : int
        Evaluations of each tuning run.
    seed, seeds : int
        Tuned rows are tuned with seeds ``seed, seed + 1, ..., seed + seeds - 1``.
    platform : str, path or StewartPlatform
    method : str, optional
        Optimizer of the tuning runs (default: :func:`washout.tuning.default_method`).
    workers : int, optional
        Processes running tuning runs side by side (default: every CPU); results do not
        depend on it.
    training, out_of_sample : list of Trajectory, optional
        Default :func:`default_trajectories`.
    rows : list of RowSpec, optional
        Default :func:`row_specs`.
    figures : bool
        Draw the figures (False: tables and summary only, much faster).
    progress : callable, optional
        ``progress(evaluations done, total, best J, feasible)`` after every tuning run.
    """
    if seeds < 1:
        raise ParameterError(f"seeds: expected at least 1, got {seeds}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plat = load_platform(platform) if isinstance(platform, str | Path) else platform
    if training is None or out_of_sample is None:
        d_train, d_oos = default_trajectories()
        training = d_train if training is None else list(training)
        out_of_sample = d_oos if out_of_sample is None else list(out_of_sample)
    trajs = list(training) + list(out_of_sample)
    names = [t.name for t in trajs]
    if len(set(names)) != len(names):
        raise TrajectoryError(f"trajectory names must differ, got {', '.join(names)}")
    specs = rows or row_specs()
    method = method or default_method()
    seed_list = list(range(seed, seed + seeds))
    if workers is None or workers < 1:
        workers = os.cpu_count() or 1

    # 1. tuning: one run per tuned row and seed. A row whose space nests another tuned row's
    # structure (improved nests classical) runs after it and is also started from its result
    # of the same seed (washout.tuning.nests / embed), so it cannot end behind it.
    tuned_specs = [sp for sp in specs if sp.tuned_from is not None]
    inner = {sp.name: [o.name for o in tuned_specs
                       if nests(preset(sp.tuned_from), preset(o.tuned_from))]
             for sp in tuned_specs}
    runs: dict[str, list[TuningResult]] = {}
    total = sum(sp.budget(budget) for sp in tuned_specs) * len(seed_list)
    for stage in ([sp for sp in tuned_specs if not inner[sp.name]],
                  [sp for sp in tuned_specs if inner[sp.name]]):
        jobs, owners = [], []
        for spec in stage:
            for k, s in enumerate(seed_list):
                starts = tuple(runs[o][k].params for o in inner[spec.name] if o in runs)
                jobs.append((training, plat, spec.tuned_from, spec.budget(budget), s, method,
                             starts))
                owners.append(spec.name)
        done = sum(r.nfev for rs in runs.values() for r in rs)
        for name, r in zip(owners, _run_tuning(jobs, workers, progress, total, done),
                           strict=True):
            runs.setdefault(name, []).append(r)

    # 2. evaluation of every set on every trajectory
    excited: dict[str, dict] = {}
    table_rows, skipped = [], []
    sims: dict[tuple, SimulationResult] = {}   # (row, trajectory) -> representative sim
    for spec in specs:
        if spec.tuned_from is None:
            sets = [preset(spec.preset)]
            rep_i = 0
        else:
            rs = runs[spec.name]
            sets = [r.params for r in rs]
            order = sorted(range(len(rs)), key=lambda i: _deb_key(rs[i]))
            rep_i = order[len(order) // 2]      # the median seed on the training data
        scen = {}
        for tr in trajs:
            per = []
            for i, p in enumerate(sets):
                try:
                    res = simulate(p, tr, platform=plat)
                except WashoutError as exc:  # e.g. an unstable family preset: say so, go on
                    skipped.append({"name": spec.name, "trajectory": tr.name,
                                    "error": str(exc)})
                    break
                if tr.name not in excited:
                    excited[tr.name] = excited_axes(res)
                per.append(row_metrics(res, excited[tr.name]))
                if i == rep_i:
                    sims[(spec.name, tr.name)] = res
            if len(per) < len(sets):
                break
            agg = per[0] if len(per) == 1 else aggregate(per)
            if len(per) == 1:
                agg = dict(agg, feasible_sets=int(agg["feasible"]), sets=1, iqr=None)
            if not agg["feasible"]:
                first = next((i for i, m in enumerate(per) if not m["feasible"]), 0)
                agg["binding"] = [dict(b, set=first) for b in
                                  binding_constraints(sets[first], [tr], plat)[:3]]
            scen[tr.name] = agg
        if len(scen) < len(trajs):
            continue
        row = {"name": spec.name, "how": spec.how, "preset": spec.preset,
               "tuned": spec.tuned_from is not None, "scenarios": scen}
        if spec.tuned_from is not None:
            rs = runs[spec.name]
            row.update({
                "seeds": seed_list, "budget": spec.budget(budget), "method": rs[0].method,
                "representative_seed": rs[rep_i].seed,
                "training_fitness": {
                    "per_seed": [r.after.total for r in rs],
                    "feasible_per_seed": [r.after.feasible for r in rs],
                    "median": _median([r.after.total for r in rs]),
                    "iqr": _quartiles([r.after.total for r in rs]),
                    "start": rs[0].before.total},
                "elapsed_s": [r.elapsed for r in rs],
                "also_started_from": inner[spec.name],
                "params": rs[rep_i].params.to_dict(),
            })
            if not all(r.after.feasible for r in rs):
                worst = next(r for r in rs if not r.after.feasible)
                row["infeasible"] = dict(infeasibility_hints(worst.params, training, plat),
                                         seed=worst.seed)
        table_rows.append(row)

    # 3. files: written into a private folder inside ``out`` first, then each put in place
    # (atomically, links followed), so that a failure on the way (a figure, a full disk)
    # leaves the folder's earlier report whole instead of new figures beside old tables
    import shutil
    import tempfile

    final = out
    out = Path(tempfile.mkdtemp(prefix=".washout-report-", dir=final))
    try:
        report = _write_files(out, final, runs, table_rows, sims, training, trajs, plat,
                              figures, out_of_sample, excited, method, budget, seed_list,
                              skipped)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return report


def _write_files(out, final, runs, table_rows, sims, training, trajs, plat, figures,
                 out_of_sample, excited, method, budget, seed_list, skipped) -> Report:
    """The files of :func:`build_report`, written into ``out``, then copied into ``final``."""
    import shutil

    from washout._io import atomic_path

    best_params = {}
    for name, rs in runs.items():
        best = min(rs, key=_deb_key)
        best_params[name] = best
        fname = "optimised.toml" if name == "improved-tuned" else f"{name}.toml"
        best.params.to_toml(out / fname)
    files = _figures(out, table_rows, sims, runs, training, trajs, plat) if figures else {}
    table = {
        "platform": plat.name,
        "platform_surge_limit": plat.excursion[0],
        "training": [t.name for t in training],
        "out_of_sample": [t.name for t in out_of_sample],
        "excited": excited,
        "thresholds": dict(THRESHOLDS),
        "thresholds_source": THRESHOLDS_SOURCE,
        "weights": FitnessWeights().__dict__,
        "tuning": {"method": method, "budget": budget, "seeds": seed_list,
                   "trained_on": [t.name for t in training],
                   "best_files": {n: ("optimised.toml" if n == "improved-tuned"
                                      else f"{n}.toml") for n in runs}},
        "rows": table_rows,
        "skipped": skipped,
        "paper": {"correlation": {"classical": PAPER["correlation"][0],
                                  "optimised": PAPER["correlation"][1]},
                  "max_error": {"classical": PAPER["max_error"][0],
                                "optimised": PAPER["max_error"][1]}},
        "figures": {k: {"file": Path(v).name, "caption": c} for k, (v, c) in files.items()},
    }
    files = {k: v for k, (v, _) in files.items()}
    table = _clean(table)
    table["summary"] = summary(table)
    files["table"] = out / "table.json"
    atomic_write_text(files["table"], json.dumps(table, indent=2) + "\n")
    files["markdown"] = out / "report.md"
    atomic_write_text(files["markdown"], _markdown(table))
    files["html"] = out / "report.html"
    atomic_write_text(files["html"], _html(table, files))
    if "improved-tuned" in runs:
        files["params"] = out / "optimised.toml"
    for f in sorted(out.iterdir()):
        with atomic_path(final / f.name, suffix=f.suffix) as tmp:
            shutil.copyfile(f, tmp)
    files = {k: final / Path(v).name for k, v in files.items()}
    return Report(table=table, files={k: str(v) for k, v in files.items()},
                  tuning={n: [r.to_dict() for r in rs] for n, rs in runs.items()})


def _figures(out, table_rows, sims, runs, training, trajs, plat) -> dict:
    """Draw the figures: ``{key: (path, caption)}``."""
    from washout import plotting

    train0 = training[0].name
    noise = next((t.name for t in trajs if t.name.startswith("white-noise")), None)
    names = {r["name"] for r in table_rows}
    shown = [n for n in ("table1", "utias", "improved-tuned") if n in names]
    caps = _captions(shown, train0, plat.name)
    files = {}
    if shown:
        labels = [_label(n, table_rows) for n in shown]
        p_sims = [sims[(n, train0)] for n in shown]
        files["fig7_perception"] = (out / "fig7_perception.png", caps[0])
        plotting.plot_perception(p_sims, files["fig7_perception"][0], labels=labels,
                                 title=f"Fig. 7: perception, {train0} (trained on)")
        files["fig8_error"] = (out / "fig8_perception_error.png", caps[1])
        plotting.plot_errors(p_sims, files["fig8_error"][0], labels=labels,
                             title=f"Fig. 8: perception error (simulated - reference), "
                                   f"{train0}")
        files["fig9_platform"] = (out / "fig9_platform.png", caps[2])
        plotting.plot_pose(p_sims, files["fig9_platform"][0], labels=labels,
                           title=f"Fig. 9: platform displacement, {train0} ({plat.name})")
        if noise is not None:
            files["fig10_white_noise"] = (out / "fig10_white_noise.png", caps[3])
            plotting.plot_perception([sims[(n, noise)] for n in shown],
                                     files["fig10_white_noise"][0], labels=labels,
                                     title="Fig. 10: perception, filtered white noise (not "
                                           "tuned on)")
    files["rows_correlation"] = (out / "rows_correlation.png", caps[4])
    plotting.plot_row_metric(table_rows, [t.name for t in trajs], "correlation_mean",
                             files["rows_correlation"][0],
                             ylabel="mean correlation over excited axes")
    if runs:
        files["convergence"] = (out / "convergence.png", caps[5])
        traces = {f"{n} ({len(rs)} seeds)": [_feasible_trace(r.history) for r in rs]
                  for n, rs in runs.items()}
        plotting.save_figure(plotting.plot_convergence(
            traces, ylabel="best feasible fitness J",
            title="tuning convergence (median and IQR over seeds)"), files["convergence"][0])
    return files


def _feasible_trace(h):
    """A tuning history with the points where the best was still infeasible blanked."""
    ok = np.asarray(h["violation"], dtype=float) <= 0
    return {"nfev": h["nfev"], "best": np.where(ok, np.asarray(h["best"], dtype=float), np.nan)}


def _label(name, rows):
    row = next(r for r in rows if r["name"] == name)
    if row.get("tuned"):
        return f"{name} (seed {row['representative_seed']}, median of {len(row['seeds'])})"
    return name


def _captions(shown, train0, plat) -> list[str]:
    sets = ", ".join(shown)
    med = ("; tuned rows are shown by their median seed (the middle one when the seeds are "
           "ranked by training fitness)")
    return [
        f"Fig. 7. Perceived specific force and angular velocity on the training trajectory "
        f"'{train0}': the reference (what the occupant of the vehicle perceives, solid black) "
        f"and the simulator's occupant with {sets}; r is the correlation on each axis{med}.",
        f"Fig. 8. Perception error (simulated minus reference perception) on '{train0}' for "
        f"{sets}; the legend gives each set's maximum absolute error{med}.",
        f"Fig. 9. Commanded platform pose (occupant's head) on '{train0}' for {sets}, with the "
        f"{plat} platform's excursion limits dotted. A set whose curves cross the dotted "
        "lines is infeasible there (the safety limiter would act).",
        f"Fig. 10. As Fig. 7 on filtered white noise (1 Hz low-pass, seed 0), which no set "
        f"was tuned on{med}.",
        "Mean correlation over excited axes for every row and trajectory (training "
        "trajectories first, then out of sample). Bars are the value of a preset or the "
        "median over seeds of a tuned row; whiskers span the interquartile range over seeds. "
        "Hatched bars are infeasible on that trajectory (some seed, for tuned rows).",
        "Convergence of the tuning runs: best fitness J found against evaluations, median "
        "over seeds (line) and interquartile range (band), for each tuned row; points where "
        "the best set is still infeasible are left out.",
    ]


def _clean(o):
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_clean(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, np.generic):
        return _clean(o.item())
    return o


# -- the summary, generated from the numbers -----------------------------------------------

def _pct(v):
    return "n/a" if v is None else f"{v:.0%}"


def _num(v):
    return "n/a" if v is None else f"{v:.3g}"


def _val(row, scen, key, fmt):
    s = row["scenarios"][scen]
    v = s[key]
    if row.get("tuned") and (s.get("iqr") or {}).get(key):
        q1, q3 = s["iqr"][key]
        return f"{fmt(v)} (IQR {fmt(q1)}-{fmt(q3)})"
    return fmt(v)


def _feas(row, scen):
    s = row["scenarios"][scen]
    if s["feasible"]:
        return "feasible"
    if s.get("sets", 1) > 1:
        return f"infeasible in {s['sets'] - s['feasible_sets']} of {s['sets']} seeds"
    return "infeasible"


def _better(a, b, lower):
    if a is None or b is None:
        return None
    return a < b if lower else a > b


def summary(t: dict) -> list[str]:
    """Plain statements of every comparison the table supports, whichever way it goes."""
    rows = {r["name"]: r for r in t["rows"]}
    scens = list(t["training"]) + list(t["out_of_sample"])
    lines = []
    for sc in scens:
        kind = "trained on" if sc in t["training"] else "out of sample"
        ex = [d for d in DOF_NAMES if t["excited"][sc][d]]
        ranked = sorted(rows.values(), key=lambda r: -(r["scenarios"][sc]["correlation_mean"]
                                                      if r["scenarios"][sc]["correlation_mean"]
                                                      is not None else -9))
        lines.append(
            f"{sc} ({kind}; excited axes {', '.join(ex) or 'none'}): mean correlation "
            + ", ".join(f"{r['name']} {_val(r, sc, 'correlation_mean', _pct)}" for r in ranked)
            + f"; highest: {ranked[0]['name']}.")
        feasible = [r for r in rows.values() if r["scenarios"][sc]["feasible"]]
        if feasible:
            best = min(feasible, key=lambda r: r["scenarios"][sc]["fitness"])
            lines.append(f"{sc}: lowest fitness J among feasible sets: {best['name']} "
                         f"({_num(best['scenarios'][sc]['fitness'])}).")
        bad = [r for r in rows.values() if not r["scenarios"][sc]["feasible"]]
        if bad:
            lines.append(f"{sc}: on the {t['platform']} platform, " + "; ".join(
                f"{r['name']} is {_feas(r, sc)}" + _binding_text(r["scenarios"][sc])
                for r in bad) + ".")
        else:
            lines.append(f"{sc}: every set is feasible on the {t['platform']} platform.")
        for opt, com in CLAIMS:
            if opt not in rows or com not in rows:
                continue
            a, b = rows[opt]["scenarios"][sc], rows[com]["scenarios"][sc]
            corr = _better(a["correlation_mean"], b["correlation_mean"], lower=False)
            err = _better(a["max_error_f"], b["max_error_f"], lower=True)
            worse = [f"{d} ({a['correlation'][d]:.3f} vs {b['correlation'][d]:.3f})"
                     for d in ex if a["correlation"][d] < b["correlation"][d]]
            lines.append(
                f"{sc}: {opt} vs {com}: mean correlation {_pct(a['correlation_mean'])} vs "
                f"{_pct(b['correlation_mean'])} ({_word(corr)}), maximum specific-force error "
                f"(excited axes) {_num(a['max_error_f'])} vs {_num(b['max_error_f'])} m/s^2 "
                f"({_word(err)}), "
                f"J {_num(a['fitness'])} vs {_num(b['fitness'])}; {opt} {_feas(rows[opt], sc)}, "
                f"{com} {_feas(rows[com], sc)}; excited axes that correlate worse: "
                + (", ".join(worse) if worse else "none") + ".")
    for sk in t.get("skipped", []):
        lines.append(f"{sk['name']} could not be evaluated on {sk['trajectory']} and is left "
                     f"out of the tables: {sk['error']}")
    for r in rows.values():
        if r.get("infeasible"):
            h = r["infeasible"]
            n_bad = r["training_fitness"]["feasible_per_seed"].count(False)
            lines.append(
                f"{r['name']} stays infeasible on the training data in {n_bad} of "
                f"{len(r['seeds'])} seeds (seed {h['seed']}: "
                + ", ".join(describe_binding(b) for b in h["binding"])
                + "); what to try: " + "; ".join(h["options"]) + ".")
    for opt, com in CLAIMS:
        if opt not in rows or com not in rows:
            continue
        held = [sc for sc in scens if _claim_holds(rows[opt], rows[com], sc)]
        lines.append(
            f"The paper's claim (the optimised improved washout perceives better than the "
            f"commonly used parameters: higher mean correlation over excited axes and lower "
            f"maximum specific-force error) holds for "
            f"{opt} against {com} on {len(held)} of {len(scens)} trajectories"
            + (f" ({', '.join(held)})" if held else "") + ".")
    if "improved-tuned" in rows and "classical-tuned" in rows:
        a, b = rows["improved-tuned"], rows["classical-tuned"]
        fa, fb = a["training_fitness"], b["training_fitness"]
        wins = sum(x <= y for x, y in zip(fa["per_seed"], fb["per_seed"], strict=True))
        ok = fa["median"] <= fb["median"]
        lines.append(
            f"Nesting (the improved space contains the classical one, exactly but for the "
            f"slow pole of the second-order rotational high-pass; each improved-tuned run also "
            f"starts from the classical-tuned set of its seed, so at an equal budget of its own "
            f"it should be no worse): training fitness median {_num(fa['median'])} "
            f"vs {_num(fb['median'])} for classical-tuned; improved-tuned is no worse on "
            f"{wins} of {len(fa['per_seed'])} seeds; the nesting "
            f"{'holds' if ok else 'fails'} in the median here.")
    if "table1" in rows and "utias" in rows:
        diffs = [f"{sc} {_pct(rows['table1']['scenarios'][sc]['correlation_mean'])} -> "
                 f"{_pct(rows['utias']['scenarios'][sc]['correlation_mean'])}" for sc in scens]
        lines.append("The 3 deg/s tilt-rate limit (utias = Table 1 + limit; Table 1 has none) "
                     "changes the mean correlation: " + ", ".join(diffs) + ".")
    if "improved-tuned" in rows and "utias" in rows:
        sc = t["training"][0]
        a, b = rows["improved-tuned"]["scenarios"][sc], rows["utias"]["scenarios"][sc]
        lines.append(
            f"Magnitudes: the paper reports surge-perception correlation "
            f"{PAPER['correlation'][0]:.0%} (commonly used) vs {PAPER['correlation'][1]:.0%} "
            f"(optimised) and maximum error "
            f"{PAPER['max_error'][0]} vs {PAPER['max_error'][1]} m/s^2; here on {sc}: surge "
            f"correlation {_pct(b['correlation_fx'])} (utias) / "
            f"{_pct(rows.get('table1', rows['utias'])['scenarios'][sc]['correlation_fx'])} "
            f"(table1) vs {_pct(a['correlation_fx'])} (improved-tuned), maximum surge error "
            f"{_num(b['max_error_fx'])} / "
            f"{_num(rows.get('table1', rows['utias'])['scenarios'][sc]['max_error_fx'])} vs "
            f"{_num(a['max_error_fx'])} m/s^2. They are not expected to match: the paper "
            "publishes neither its manoeuvre, its weights, its platform nor its optimised "
            "values; ours are documented choices.")
    return lines


def _binding_text(s):
    bs = s.get("binding") or []
    return f" ({', '.join(describe_binding(b, False) for b in bs)})" if bs else ""


def _word(b):
    return "n/a" if b is None else ("better" if b else "not better")


def _claim_holds(a, b, sc):
    x, y = a["scenarios"][sc], b["scenarios"][sc]
    return bool(_better(x["correlation_mean"], y["correlation_mean"], lower=False)
                and _better(x["max_error_f"], y["max_error_f"], lower=True))


# -- page ------------------------------------------------------------------------------------

_METRICS = [
    ("correlation, surge fx", "correlation_fx", _pct),
    ("mean correlation, excited axes", "correlation_mean", _pct),
    ("max error, surge fx (m/s²)", "max_error_fx", _num),
    ("max error, excited f axes (m/s²)", "max_error_f", _num),
    ("ISE, specific force (m²/s³)", "ise_f", _num),
    ("ISE, angular velocity (rad²/s)", "ise_w", _num),
    ("actuator stroke used", "stroke_used", _pct),
    ("peak actuator use (stroke/vel/acc)", "actuator_peak", _pct),
    ("samples over a hard limit", "samples_over_limit", _num),
    ("fitness J", "fitness", _num),
]


def _cells(t, sc):
    """(metric label, [cell per row]) for one trajectory."""
    out = []
    for label, key, fmt in _METRICS:
        out.append((label, [_val(r, sc, key, fmt) for r in t["rows"]]))
    out.append(("feasible (S.t.1-5)", [_feas(r, sc) for r in t["rows"]]))
    return out


def _definitions(t) -> list[str]:
    th = t["thresholds"]
    return [
        "Perception: the vehicle's and the simulator's motion pass through the same "
        "vestibular models (Young & Meiry otoliths, semicircular canals); the reference is "
        "what the vehicle's occupant perceives, the simulated what the simulator's occupant "
        "perceives. Errors are simulated minus reference.",
        "Thresholds (" + t["thresholds_source"] + "): specific force "
        f"{th['fx']} / {th['fy']} / {th['fz']} m/s² (surge / sway / heave); angular velocity "
        f"{math.degrees(th['wx']):.1f} / {math.degrees(th['wy']):.1f} / "
        f"{math.degrees(th['wz']):.1f} °/s (roll / pitch / yaw). Motion below them is not felt.",
        "Excited axis: one whose reference perception deviates from rest (a level cab at "
        "rest) by an RMS above its threshold. The mean correlation is the mean Pearson "
        "correlation of simulated with reference perception over the excited axes only "
        "(negative values included).",
        "ISE: integral of squared error, ∫ e(t)² dt over the run, summed over the three "
        "specific-force axes (m²/s³) or the three angular-velocity axes (rad²/s).",
        "J: the paper's fitness (eqs. 6-10), J = J_err + J_err_der + J_cor + J_dis: the "
        "time-averaged squared perception error (after the threshold dead zone), the same "
        "for its time derivative, (1 - mean correlation)² per group, and the time-averaged "
        "squared platform displacement and angles; weights "
        + ", ".join(f"{k} {v:g}" for k, v in t["weights"].items())
        + ". Lower is better; it is what the tuning minimises.",
        "Feasible: the Routh-Hurwitz conditions of every channel (S.t.1-3) and the "
        f"platform's limits (S.t.4 excursion and actuator stroke, S.t.5 velocity and "
        f"acceleration) hold on the {t['platform']} platform for the commanded motion.",
        "Tuned rows: tuned once per seed (" + ", ".join(map(str, t["tuning"]["seeds"]))
        + f") with {t['tuning']['method']}, {t['tuning']['budget']} evaluations each unless "
        "the row's description says otherwise (its own budget is in table.json), on "
        + ", ".join(t["training"]) + "; a tuned row's value is the median over seeds and "
        "IQR the interquartile range (25th to 75th percentile).",
        "table1 is Table 1 of the paper exactly (no tilt-rate limit: the table has none); "
        "utias is Table 1 plus the 3 °/s tilt-rate limit that Reid & Nahon-style "
        "implementations add (parameters.md). The paper's 'commonly used' set is Table 1.",
    ]


def _markdown(t) -> str:
    tu = t["tuning"]
    names = [r["name"] for r in t["rows"]]
    lines = ["# washout report: the paper's Section 5, measured", "",
             f"Platform `{t['platform']}`. Trained on {', '.join(t['training'])}; out of "
             f"sample: {', '.join(t['out_of_sample'])}. Tuned rows: {tu['method']}, "
             f"{tu['budget']} evaluations, seeds {', '.join(map(str, tu['seeds']))}.", "",
             "## Rows", ""]
    lines += [f"- `{r['name']}`: {r['how']}" for r in t["rows"]]
    lines += ["", "## Definitions", ""] + [f"- {s}" for s in _definitions(t)]
    for sc in list(t["training"]) + list(t["out_of_sample"]):
        kind = "trained on" if sc in t["training"] else "out of sample"
        lines += ["", f"## {sc} ({kind})", "", "| metric | " + " | ".join(names) + " |",
                  "|---" * (len(names) + 1) + "|"]
        lines += [f"| {lab} | " + " | ".join(c) + " |" for lab, c in _cells(t, sc)]
    lines += ["", "## What holds and what does not", ""] + [f"- {s}" for s in t["summary"]]
    lines += ["", "## Figures", ""]
    for key, f in t["figures"].items():
        lines += [f"![{key}]({f['file']})", "", f"*{f['caption']}*", ""]
    lines += ["Tuned parameters (best seed on the training data): "
              + ", ".join(f"`{v}`" for v in tu["best_files"].values())
              + " (use with `washout simulate --params`).", ""]
    return "\n".join(lines)


def _html(t, files) -> str:
    def img(key):
        data = base64.b64encode(Path(files[key]).read_bytes()).decode()
        cap = html.escape(t["figures"][key]["caption"])
        return (f'<figure><img src="data:image/png;base64,{data}" alt="{key}">'
                f"<figcaption>{cap}</figcaption></figure>")

    e = html.escape
    tu = t["tuning"]
    names = [r["name"] for r in t["rows"]]
    rows_html = "".join(f"<li><code>{e(r['name'])}</code>: {e(r['how'])}</li>"
                        for r in t["rows"])
    defs = "".join(f"<li>{e(s)}</li>" for s in _definitions(t))
    tables = ""
    for sc in list(t["training"]) + list(t["out_of_sample"]):
        kind = "trained on" if sc in t["training"] else "out of sample"
        head = "".join(f"<th>{e(n)}</th>" for n in names)
        body = "".join("<tr><td>" + e(lab) + "</td>" + "".join(f"<td>{e(c)}</td>" for c in cs)
                       + "</tr>" for lab, cs in _cells(t, sc))
        tables += (f"<h3>{e(sc)} ({kind})</h3><table><tr><th>metric</th>{head}</tr>"
                   f"{body}</table>")
    summ = "".join(f"<li>{e(s)}</li>" for s in t["summary"])
    figs = "".join(img(k) for k in t["figures"])
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>washout report</title>
<style>
body {{ font-family: system-ui, sans-serif; max-width: 1200px; margin: 2em auto; color: #222; }}
table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #ccc; padding: 3px 8px; }}
th {{ background: #f0f0f0; }} img {{ max-width: 100%; }} figure {{ margin: 1em 0; }}
figcaption {{ font-size: 0.9em; color: #444; }}
</style></head><body>
<h1>washout report: the paper's Section 5, measured</h1>
<p>Platform <code>{e(t['platform'])}</code>. Trained on {e(', '.join(t['training']))};
out of sample: {e(', '.join(t['out_of_sample']))}. Tuned rows: {e(tu['method'])},
{tu['budget']} evaluations, seeds {e(', '.join(map(str, tu['seeds'])))}.</p>
<h2>Rows</h2><ul>{rows_html}</ul>
<h2>Definitions</h2><ul>{defs}</ul>
<h2>Tables</h2>{tables}
<h2>What holds and what does not</h2><ul>{summ}</ul>
<h2>Figures</h2>{figs}
</body></html>
"""


__all__ = ["build_report", "Report", "RowSpec", "ROWS", "row_specs", "preset_row", "tuned_row",
           "default_trajectories", "excited_axes", "row_metrics", "aggregate", "summary",
           "REPORT_BUDGET", "REPORT_SEEDS", "OUT_OF_SAMPLE", "PAPER", "CLAIMS"]
