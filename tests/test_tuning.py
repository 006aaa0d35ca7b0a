"""`washout optimize`: tuning improves the fitness, stays feasible, and resumes exactly."""

import json

import numpy as np
import pytest

from washout.cli import main
from washout.fitness import FitnessProblem
from washout.params import WashoutParams, preset
from washout.platform import platform_preset
from washout.scenarios import scenario
from washout.stability import check_params
from washout.tuning import tune

RATE = "25"  # a coarse rate keeps these runs short


def _problem():
    # the step at its minimum length: these runs check how tuning runs, not what it finds
    return FitnessProblem([scenario("step", rate=25.0, duration=13.0)],
                          platform_preset("research"))


def test_optimize_through_main_writes_a_usable_stable_feasible_toml(tmp_path, capsys):
    out = tmp_path / "tuned.toml"
    code = main(["optimize", "--scenario", "step", "--rate", RATE, "--budget", "120",
                 "--seed", "3", "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    report = json.loads(captured.out)
    p = WashoutParams.from_toml(out)
    assert check_params(p).stable
    assert report["after"]["feasible"] is True
    assert report["after"]["fitness"]["total"] <= report["before"]["fitness"]["total"]
    assert report["evaluations"] == 120 and report["seed"] == 3
    for key in ("err", "err_der", "cor", "dis", "total"):
        assert key in report["after"]["fitness"]
    assert set(report["metrics"]["step"]["after"]["correlation"]) >= {"fx", "wz"}
    # the written file is accepted by simulate, and gives the reported fitness
    assert main(["simulate", "--scenario", "step", "--rate", RATE, "--params", str(out),
                 "--json"]) == 0
    sim = json.loads(capsys.readouterr().out)
    assert sim["fitness"]["total"] == pytest.approx(report["after"]["fitness"]["total"],
                                                    rel=1e-9)
    assert json.loads((tmp_path / "tuned.json").read_text())["evaluations"] == 120


def test_tuning_improves_an_infeasible_start_to_a_feasible_result():
    prob = FitnessProblem([scenario("paper", rate=25.0)], platform_preset("research"))
    res = tune(prob, preset("improved"), budget=150, seed=0)
    assert not res.before.feasible
    assert res.after.feasible
    assert check_params(res.params).stable


class _Interrupt:
    """A progress callback that raises KeyboardInterrupt at the given generation."""

    def __init__(self, at):
        self.at, self.n = at, 0

    def __call__(self, *a):
        self.n += 1
        if self.n == self.at:
            raise KeyboardInterrupt


def test_resume_reaches_exactly_the_uninterrupted_result(tmp_path):
    start = preset("improved")
    full = tune(_problem(), start, budget=200, seed=7)
    ck = tmp_path / "ck.json"
    part = tune(_problem(), start, budget=200, seed=7, checkpoint=ck, progress=_Interrupt(1))
    assert part.interrupted and part.nfev < 200
    state = json.loads(ck.read_text())
    assert state["optimizer"]["nfev"] == part.nfev
    rest = tune(_problem(), start, budget=200, seed=7, checkpoint=ck, resume=True)
    assert not rest.interrupted
    assert rest.nfev == full.nfev
    assert rest.params == full.params
    assert rest.after.total == full.after.total
    assert rest.history == full.history


def test_resume_refuses_a_checkpoint_of_another_run(tmp_path):
    ck = tmp_path / "ck.json"
    tune(_problem(), preset("improved"), budget=60, seed=1, checkpoint=ck)
    from washout.errors import ParameterError

    with pytest.raises(ParameterError, match="another run"):
        tune(_problem(), preset("improved"), budget=60, seed=2, checkpoint=ck, resume=True)


def test_ctrl_c_in_the_cli_leaves_valid_files_and_resume_completes(tmp_path, capsys,
                                                                   monkeypatch):
    # one process: the simulated Ctrl-C below is raised inside the evaluation (a real one
    # reaches the parent, whose workers ignore it: _evaluate._worker_init); the step at its
    # minimum length, as a log (326 samples, not the default scenario's 751)
    from washout.telemetry import write_csv

    log = tmp_path / "step.csv"
    write_csv(log, scenario("step", rate=25.0, duration=13.0))
    argv = ["optimize", "--input", str(log), "--budget", "150", "--seed", "5", "--workers", "1"]
    ref = tmp_path / "ref.toml"
    assert main(argv + ["--out", str(ref)]) == 0
    out = tmp_path / "tuned.toml"
    calls = {"n": 0}
    original = FitnessProblem.evaluate_batch

    def flaky(self, X):
        calls["n"] += 1
        if calls["n"] == 3:  # 1: the choice of start, 2: the first generation
            raise KeyboardInterrupt
        return original(self, X)

    monkeypatch.setattr(FitnessProblem, "evaluate_batch", flaky)
    assert main(argv + ["--out", str(out)]) == 130
    monkeypatch.setattr(FitnessProblem, "evaluate_batch", original)
    WashoutParams.from_toml(out)  # a valid best-so-far parameter file
    ck = json.loads((tmp_path / "tuned.checkpoint.json").read_text())
    assert 0 < ck["optimizer"]["nfev"] < 150
    capsys.readouterr()
    assert main(argv + ["--out", str(out), "--resume"]) == 0
    assert WashoutParams.from_toml(out) == WashoutParams.from_toml(ref)


def test_several_inputs_are_summed(tmp_path, capsys):
    from washout.telemetry import write_csv

    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    write_csv(a, scenario("step", rate=25.0))
    write_csv(b, scenario("lane-change", rate=25.0))
    out = tmp_path / "t.toml"
    code = main(["optimize", "--input", str(a), "--input", str(b), "--budget", "40",
                 "--out", str(out), "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0
    assert report["trajectories"] == ["a", "b"] or len(report["trajectories"]) == 2
    one = FitnessProblem([scenario("step", rate=25.0)]).evaluate(preset("improved")).total
    assert report["before"]["fitness"]["total"] > one  # the second trajectory adds its cost
    assert np.isfinite(report["after"]["fitness"]["total"])


def test_knee_of_a_hand_made_front():
    from washout.tuning import knee_index

    # extremes (0, 1) and (1, 0); (0.2, 0.2) is farthest from the line x + y = 1
    F = np.array([[0.0, 1.0], [0.2, 0.2], [0.5, 0.45], [1.0, 0.0]])
    assert knee_index(F) == 1


def test_optimize_multi_writes_a_feasible_non_dominated_front(tmp_path, capsys):
    from washout import cueing
    from washout.fitness import evaluate
    from washout.platform import utilisation

    out = tmp_path / "f.toml"
    code = main(["optimize", "--scenario", "step", "--rate", RATE, "--multi", "--budget", "300",
                 "--max-stroke", "0.3", "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    rep = json.loads(captured.out)
    F = np.array([[p["fidelity"], p["motion"]] for p in rep["front"]])
    assert len(F) >= 3
    for i in range(len(F)):  # no point dominates another
        dominated = np.all(F <= F[i], axis=1) & np.any(F < F[i], axis=1)
        assert not dominated.any()
    plat = platform_preset("research")
    tr = scenario("step", rate=25.0)
    for label in ("knee", "fidelity", "motion", "pick"):
        p = WashoutParams.from_toml(tmp_path / f"f-{label}.toml")
        r = evaluate(p, tr, plat)
        assert r.feasible and check_params(p).stable
        i = rep["chosen"][label]["index"]
        assert r.terms["dis"] == pytest.approx(F[i, 1], rel=1e-9)
    pick = WashoutParams.from_toml(tmp_path / "f-pick.toml")
    stroke = utilisation(plat, cueing.run(pick, tr).pose, tr.dt).stroke.max()
    assert stroke <= 0.3
    assert (tmp_path / "f-front.png").stat().st_size > 5000
    lines = (tmp_path / "f-front.csv").read_text().splitlines()
    assert lines[0] == "index,fidelity,motion,stroke_used,chosen" and len(lines) == len(F) + 1


def test_nesting_tuned_improved_is_no_worse_than_tuned_classical_at_equal_budget():
    # a classical set with a second-order rotational high-pass lies exactly in the improved
    # space (omega_b = 0 cancels the third translational pole, k_max = 1 makes every fuzzy gain
    # 1): placed there it has the same fitness, computed by the classical code path
    import dataclasses

    from washout.params import ParameterSpace
    from washout.tuning import embed

    prob = FitnessProblem([scenario("step", rate=10.0)], platform_preset("research"))
    inner = dataclasses.replace(preset("utias").with_orders(rotational=2), name="c2")
    classical = tune(prob, inner, budget=150, seed=0)
    space = ParameterSpace.default(preset("improved"))
    placed = space.to_params(embed(space, classical.params))
    assert placed.fuzzy is not None and placed.translational.order == 3
    assert prob.evaluate_params([placed])[0].total == pytest.approx(classical.after.total,
                                                                     rel=1e-12)
    # so tuning the improved set from it (same seed, a tenth of the budget) ends no worse
    improved = tune(prob, preset("improved"), budget=15, seed=0, starts=[classical.params])
    assert classical.after.feasible and improved.after.feasible
    assert improved.after.total <= classical.after.total
    assert improved.params.fuzzy is not None and improved.params.translational.order == 3


def test_classical_equivalent_of_the_improved_preset_is_table1_with_a_slow_rotational_pole():
    import math

    from washout.params import ParameterSpace
    from washout.tuning import classical_equivalent

    space = ParameterSpace.default(preset("improved"))
    p = space.to_params(classical_equivalent(space, space.from_params(preset("improved"))))
    assert p.translational.omega_b == (0.0,) * 3 and p.fuzzy.k_max == 1.0
    # rotational s^2 / (s^2 + 2 zeta w s + w^2) with zeta = 12 (the space's largest): poles at
    # w (12 +- sqrt 143); the fast one at 1 rad/s (Table 1's first-order omega), the slow one
    # at (12 - sqrt 143) / (12 + sqrt 143) = 0.0017 rad/s (a 570 s time constant)
    assert p.rotational.zeta[0] == 12.0
    roots = np.sort(np.abs(np.roots([1, 2 * p.rotational.zeta[0] * p.rotational.omega_n[0],
                                     p.rotational.omega_n[0] ** 2])))
    assert roots[1] == pytest.approx(1.0) and roots[0] == pytest.approx(
        (12 - math.sqrt(143)) / (12 + math.sqrt(143)))
    assert p.translational.omega_n == (2.5, 4.0, 4.0) and p.tilt.omega_n == (5.0, 8.0)


def test_tuning_runs_cmfwa_with_the_tuning_options():
    # TUNING_OPTIONS["cmfwa"]: sigma0 0.2 (the optimizer's own default, 0.3, is for random
    # starts), coordinate sweeps, the sooner flat-value restart and exploration runs (their
    # effect is tested in test_optimize); tune() without options must run exactly as with
    # those options given
    from washout.tuning import TUNING_OPTIONS

    opts = {"sigma0": 0.2, "sweep": 10, "sweep_at": 0.8, "tol_fun": 1e-7, "explore": 1500}
    assert TUNING_OPTIONS["cmfwa"] == opts
    kw = dict(budget=40, seed=3)
    default = tune(_problem(), preset("improved"), **kw)
    given = tune(_problem(), preset("improved"), options=opts, **kw)
    other = tune(_problem(), preset("improved"), options={**opts, "sigma0": 0.3}, **kw)
    assert default.history == given.history
    assert default.history != other.history


def test_plot_tuning_front_draws_the_front_and_marks_the_chosen_points():
    """plotting.plot_tuning_front: the front as a line in (motion, fidelity), one marker per
    chosen point at its coordinates, on the axes given."""
    import types

    import matplotlib.pyplot as plt

    from washout.plotting import plot_tuning_front

    pts = [types.SimpleNamespace(motion=m, fidelity=f) for m, f in ((0.1, 9.0), (0.5, 4.0),
                                                                   (2.0, 1.0))]
    fig, ax = plt.subplots()
    assert plot_tuning_front(pts, {"knee": 1, "fidelity": 2}, ax=ax) is fig
    front, knee, best = ax.get_lines()
    assert list(front.get_xdata()) == [0.1, 0.5, 2.0] and list(front.get_ydata()) == [9, 4, 1]
    assert (knee.get_xdata()[0], knee.get_ydata()[0]) == (0.5, 4.0)
    assert (best.get_xdata()[0], best.get_ydata()[0]) == (2.0, 1.0)
    assert [t.get_text() for t in ax.texts] == ["knee", "fidelity"]
    plt.close(fig)
