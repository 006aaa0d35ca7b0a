"""`washout report`: the rows, their metrics and the generated summary.

Expected values come from outside the report: the paper's Table 1 typed in here, closed-form
filter gains, numpy's correlation and percentiles, and tables built by hand.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

from washout import report as rp
from washout.cli import main
from washout.params import (
    CueingFamily,
    RotationalParams,
    TiltParams,
    TranslationalParams,
    WashoutParams,
    preset,
)
from washout.platform import platform_preset
from washout.scenarios import scenario
from washout.simulation import simulate
from washout.stability import check_params
from washout.trajectory import Trajectory

ROW_NAMES = ["table1", "utias", "classical-tuned", "improved", "improved-tuned"]
#: The other families' rows of ROWS (tests/test_families.py runs their tuned rows).
FAMILY_ROW_NAMES = ["adaptive", "adaptive-tuned", "optimal", "optimal-tuned", "nonlinear",
                    "nonlinear-tuned"]


def _paper_table1():
    """Kong et al. Table 1, typed from the paper: orders 2/2/1, omega_n 2.5, 4, 4 (HP), 5, 8
    (tilt LP), 1 (rotational HP), zeta 1; unity gains, no tilt-rate limit."""
    return WashoutParams(
        name="typed",
        translational=TranslationalParams(order=2, omega_n=(2.5, 4.0, 4.0), zeta=(1, 1, 1)),
        tilt=TiltParams(omega_n=(5.0, 8.0), zeta=(1.0, 1.0), rate_limit=math.inf),
        rotational=RotationalParams(order=1, omega_n=(1.0, 1.0, 1.0)),
    )


def test_table1_is_the_papers_table_and_utias_adds_only_the_tilt_rate_limit():
    typed = _paper_table1()
    assert dataclasses.replace(preset("table1"), name="typed") == typed
    u = preset("utias")
    assert u.tilt.rate_limit == pytest.approx(math.radians(3.0))
    assert dataclasses.replace(u, name="typed", tilt=typed.tilt) == typed


def test_excited_axes_follow_the_threshold_on_a_sine_of_known_perceived_rms():
    # yaw-rate sine at 1 Hz: canal gain |TL Ta s^2 / ((TL s+1)(Ts s+1)(Ta s+1))| at s = 2 pi j
    # is 1/sqrt(1 + (Ts w)^2) to within 0.3 % (TL, Ta >> 1/w); perceived RMS = gain * A / sqrt 2
    w = 2 * math.pi
    gain = 1 / math.sqrt(1 + (0.1 * w) ** 2)
    thr = math.radians(2.6)                            # Reid & Nahon yaw threshold
    t = np.arange(0, 40, 0.01)
    for amp, expect in ((0.5 * thr * math.sqrt(2) / gain, False),
                        (2.0 * thr * math.sqrt(2) / gain, True)):
        f = np.tile([0.0, 0.0, -9.80665], (t.size, 1))
        om = np.zeros((t.size, 3))
        om[:, 2] = amp * np.sin(w * t)
        tr = Trajectory(t, f, om, name="yaw")
        ex = rp.excited_axes(simulate(preset("table1"), tr))
        assert ex["wz"] is expect
        assert not any(ex[d] for d in ("fx", "fy", "fz", "wx", "wy"))


def test_mean_correlation_is_over_excited_axes_only():
    tr = scenario("lane-change", rate=25.0)
    res = simulate(preset("utias"), tr)
    ref, sim = res.perceived()
    ex = {"fx": True, "fy": False, "fz": False, "wx": False, "wy": False, "wz": True}
    m = rp.row_metrics(res, ex)
    expect = np.mean([np.corrcoef(ref[:, j], sim[:, j])[0, 1] for j in (0, 5)])
    assert m["correlation_mean"] == pytest.approx(expect, abs=1e-9)
    assert m["max_error_f"] == pytest.approx(np.abs(sim[:, 0] - ref[:, 0]).max())


def _metric_dict(v, feasible=True):
    d = {k: float(v) for k in rp._SCALARS}
    d.update({k: {"a": float(v)} for k in rp._DICTS})
    d["feasible"] = feasible
    return d


def test_aggregate_gives_median_and_quartiles_of_the_seeds():
    agg = rp.aggregate([_metric_dict(v, v != 5) for v in (5, 1, 4, 2, 3)])
    assert agg["fitness"] == 3.0 and agg["iqr"]["fitness"] == [2.0, 4.0]
    assert agg["excursion"] == {"a": 3.0}
    assert agg["feasible_sets"] == 4 and agg["sets"] == 5 and agg["feasible"] is False


def _row(name, corr, err, feasible=True, axes=None, tuned=False):
    s = {"correlation_mean": corr, "correlation_fx": corr, "max_error_fx": err,
         "max_error_f": err, "fitness": 10 * err, "feasible": feasible,
         "feasible_sets": int(feasible), "sets": 1,
         "correlation": axes or {d: corr for d in ("fx", "fy", "fz", "wx", "wy", "wz")}}
    if not feasible:
        s["binding"] = [{"constraint": "st4_excursion", "where": "x", "quantity": "excursion",
                         "used": 1.5, "over": 0.5, "trajectory": "a"}]
    r = {"name": name, "tuned": tuned, "scenarios": {"a": s}}
    if tuned:
        r["training_fitness"] = {"per_seed": [10 * err], "median": 10 * err}
    return r


def test_summary_states_wins_infeasibility_and_worse_axes_whichever_way_they_go():
    axes = {"fx": 0.9, "fy": 0.2, "fz": 0, "wx": 0, "wy": 0, "wz": 0.5}
    t = {"training": ["a"], "out_of_sample": [], "platform": "p",
         "excited": {"a": {"fx": True, "fy": True, "fz": False, "wx": False, "wy": False,
                           "wz": True}},
         "rows": [_row("table1", 0.7, 0.5), _row("utias", 0.8, 0.4),
                  _row("classical-tuned", 0.6, 0.6, tuned=True),
                  _row("improved-tuned", 0.5, 0.3, feasible=False, axes=axes, tuned=True)]}
    text = "\n".join(rp.summary(t))
    assert "highest: utias" in text
    assert "improved-tuned is infeasible" in text and "x excursion 150%" in text
    # fy (0.2 < 0.8) and wz (0.5 < 0.8) correlate worse than utias; fx (0.9) does not
    line = next(s for s in rp.summary(t) if "improved-tuned vs utias" in s)
    assert "fy (0.200 vs 0.800)" in line and "wz (0.500 vs 0.800)" in line
    assert "fx (" not in line.split("correlate worse")[1]
    assert "holds for improved-tuned against utias on 0 of 1" in text
    assert "the nesting holds" in text      # training J 3.0 (improved) vs 6.0 (classical)
    t["rows"][2]["training_fitness"] = {"per_seed": [2.0], "median": 2.0}
    assert "the nesting fails" in "\n".join(rp.summary(t))
    tuned = t["rows"][3]
    tuned.update(seeds=[0], infeasible={"seed": 0, "options": ["lower gains"], "binding": [
        {"constraint": "st5_capacity", "where": "leg 2", "quantity": "velocity", "used": 2.0,
         "over": 1.0, "trajectory": "a"}]})
    tuned["training_fitness"]["feasible_per_seed"] = [False]
    line = next(s for s in rp.summary(t) if "stays infeasible" in s)
    assert "in 1 of 1 seeds" in line and "leg 2 velocity 200%" in line and "lower gains" in line


def test_row_specs_add_every_non_classical_preset(monkeypatch):
    class Fake(CueingFamily):
        section = "fake"

    def fake():
        return dataclasses.replace(preset("utias"), name="fake", family=Fake())

    monkeypatch.setattr(rp, "all_presets", lambda: {"utias": None, "simona": None, "fake": fake})
    monkeypatch.setattr(rp, "preset",
                        lambda n: fake() if n == "fake" else preset(n))
    names = [r.name for r in rp.row_specs()]
    assert names == ROW_NAMES + FAMILY_ROW_NAMES + ["fake"]


def test_report_end_to_end_rows_in_and_out_of_sample(tmp_path, capsys, monkeypatch):
    # every row but the MPC ones (2.5 s and 8 s of QP solves here; the next test has mpc's
    # row) and the families' tuned rows (tests/test_families.py tunes them)
    rows = [r for r in rp.row_specs() if not r.name.startswith("mpc")
            and not (r.tuned_from is not None and r.name not in ROW_NAMES)]
    monkeypatch.setattr(rp, "row_specs", lambda: rows)
    out = tmp_path / "rep"
    code = main(["report", "--out", str(out), "--budget", "30", "--seeds", "2", "--rate", "20",
                 "--workers", "1", "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    table = json.loads(captured.out)
    assert [r["name"] for r in table["rows"]][:5] == ROW_NAMES
    scens = ["paper", "white-noise", "braking", "lane-change", "low-amplitude"]
    assert table["training"] + table["out_of_sample"] == scens
    plat = platform_preset("research")
    typed = simulate(_paper_table1(), scenario("paper", rate=20.0), platform=plat)
    t1 = table["rows"][0]["scenarios"]["paper"]
    assert t1["fitness"] == pytest.approx(typed.fitness.total, rel=1e-9)
    assert t1["correlation_fx"] == pytest.approx(
        np.corrcoef(*(a[:, 0] for a in typed.perceived()))[0, 1], abs=1e-9)
    for row in table["rows"]:
        assert set(row["scenarios"]) == set(scens)
        for s in row["scenarios"].values():
            assert -1 <= s["correlation_fx"] <= 1 and s["ise_f"] >= 0
            assert s["feasible"] or s["binding"]
    tuned = table["rows"][4]
    assert tuned["tuned"] and tuned["seeds"] == [0, 1] and len(tuned["training_fitness"]
                                                               ["per_seed"]) == 2
    q1, q3 = tuned["scenarios"]["paper"]["iqr"]["fitness"]
    assert q1 <= tuned["scenarios"]["paper"]["fitness"] <= q3
    assert table["paper"]["correlation"] == {"classical": 0.85, "optimised": 0.97}
    html = (out / "report.html").read_text()
    n_fig = len(table["figures"])
    assert html.count("data:image/png;base64,") == n_fig == html.count("<figcaption>") == 6
    for word in ("Excited axis", "ISE", "J: the paper", "Thresholds", "3 °/s"):
        assert word in html
    md = (out / "report.md").read_text()
    for fig in table["figures"].values():
        assert "![" in md and f"*{fig['caption']}*" in md and (out / fig["file"]).exists()
    tuned_p = WashoutParams.from_toml(out / "optimised.toml")
    assert check_params(tuned_p).stable and tuned_p.translational.order == 3
    assert (out / "classical-tuned.toml").exists()


def test_report_row_mpc(tmp_path):
    # the mpc preset's row, as the report builds it, equals simulate of the preset
    rows = [r for r in rp.row_specs() if r.name == "mpc"]
    # each as short as the scenario allows (the MPC solves a QP per 10 ms step)
    train = [scenario("step", rate=20.0, duration=13.0)]
    oos = [scenario("braking", rate=20.0, duration=7.0)]
    rep = rp.build_report(tmp_path, rows=rows, budget=1, seeds=1, workers=1, figures=False,
                          training=train, out_of_sample=oos)
    (row,) = rep.table["rows"]
    plat = platform_preset("research")
    for tr in train + oos:
        res = simulate(preset("mpc"), tr, platform=plat)
        got = row["scenarios"][tr.name]
        assert got["fitness"] == pytest.approx(res.fitness.total, rel=1e-9)
        assert got["feasible"] == res.fitness.feasible


def test_report_on_logs_trains_on_them_and_holds_the_last_out(tmp_path, capsys, monkeypatch):
    from washout.telemetry import write_csv

    # the classical rows only: which trajectories are trained on and held out is the point here
    # (the end-to-end test above runs every family's row through the same command)
    monkeypatch.setattr(rp, "row_specs", lambda: [r for r in rp.ROWS if r.name in ROW_NAMES])

    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    write_csv(a, scenario("braking", rate=20.0))
    write_csv(b, scenario("step", rate=20.0))
    code = main(["report", "--input", str(a), "--input", str(b), "--rate", "20",
                 "--budget", "20", "--seeds", "1", "--workers", "1", "--no-figures", "--out",
                 str(tmp_path / "r"), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    table = json.loads(captured.out)
    assert table["training"] == ["braking"]
    # the built-in braking at 20 Hz is the log tuned on, sample for sample: not out of sample
    assert table["out_of_sample"] == ["step", "white-noise", "lane-change", "low-amplitude",
                                      "paper"]


def test_report_refuses_a_held_out_log_that_is_tuned_on(tmp_path, capsys):
    # `report --input lap.csv --input lap.csv` (or a copy) tuned on the lap and reported it
    # as out of sample
    from washout.telemetry import write_csv

    a = tmp_path / "a.csv"
    write_csv(a, scenario("step", rate=20.0))
    (tmp_path / "copy.csv").write_text(a.read_text())
    for second in (a, tmp_path / "copy.csv"):
        code = main(["report", "--input", str(a), "--input", str(second), "--rate", "20",
                     "--budget", "20", "--seeds", "1", "--no-figures", "--out",
                     str(tmp_path / "r")])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1, err
        assert "--input (held out)" in err and "which is tuned on" in err
    assert not (tmp_path / "r" / "table.json").exists()


@pytest.mark.parametrize("argv, needle", [
    (["report", "--budget", "0"], "--budget"),
    (["report", "--seeds", "0"], "--seeds"),
    (["report", "--platform", "none"], "platform"),
    (["report", "--holdout", "1"], "--holdout"),
    (["optimize", "--scenario", "step", "--budget", "0"], "--budget"),
])
def test_bad_budgets_and_options_are_refused(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("washout: error:") and len(err.strip().splitlines()) == 1
    assert needle in err


def test_a_row_that_cannot_be_simulated_is_named_and_left_out(tmp_path, monkeypatch):
    bad = dataclasses.replace(preset("utias"), name="bad", translational=TranslationalParams(
        order=2, omega_n=(2.5, 4.0, 4.0), zeta=(-1.0, 1.0, 1.0)))       # unstable in x
    monkeypatch.setattr(rp, "preset", lambda n: bad if n == "bad" else preset(n))
    rows = [rp.preset_row("table1"), rp.RowSpec("bad", "bad", note="unstable")]
    rep = rp.build_report(tmp_path, rows=rows, training=[scenario("step", rate=10.0)],
                          out_of_sample=[scenario("white-noise", rate=10.0, seed=0)],
                          figures=False)
    assert [r["name"] for r in rep.table["rows"]] == ["table1"]
    assert rep.table["skipped"][0]["name"] == "bad"
    assert any("bad could not be evaluated" in s and "unstable" in s
               for s in rep.table["summary"])


@pytest.mark.parametrize("logy", [False, True])
def test_convergence_figure_of_runs_that_never_were_feasible_is_drawn(tmp_path, logy):
    # `washout report --input LAP --budget 30` on a log no run could make feasible: every
    # best-so-far point is blanked to NaN, and the log x axis without data raised
    # "Data cannot be log-scaled because all values are <= 0" after the figures before it.
    from washout import plotting

    runs = [{"nfev": [10, 20, 30], "best": [np.nan] * 3}]
    fig = plotting.plot_convergence({"a (1 seeds)": runs}, logy=logy)
    plotting.save_figure(fig, tmp_path / "c.png")
    assert (tmp_path / "c.png").stat().st_size > 0
    assert fig.axes[0].get_xlim() == (1.0, 30.0)
    assert any("no finite value" in t.get_text() for t in fig.axes[0].texts)


def test_a_report_that_fails_leaves_the_earlier_report_whole(tmp_path, capsys, monkeypatch):
    # The figures were written into the folder first and the tables last, so a failure in
    # between (the convergence figure of runs that never were feasible) left new figures
    # beside the earlier run's table.json, report.md and report.html.
    monkeypatch.setattr(rp, "row_specs", lambda: [r for r in rp.ROWS if r.name in ROW_NAMES])
    out = tmp_path / "r"
    argv = ["report", "--scenario", "step", "--rate", "20", "--budget", "20", "--seeds", "1",
            "--workers", "1", "--out", str(out)]
    assert main([*argv, "--no-figures"]) == 0, capsys.readouterr().err
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert "table.json" in before and not any(n.endswith(".png") for n in before)

    def fail(*a, **k):
        raise OSError(28, "No space left on device", str(out / "report.html"))

    monkeypatch.setattr(rp, "_html", fail)
    assert main(argv) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # nothing new, no temp
    monkeypatch.undo()
    monkeypatch.setattr(rp, "row_specs", lambda: [r for r in rp.ROWS if r.name in ROW_NAMES])
    assert main(argv) == 0, capsys.readouterr().err
    names = {p.name for p in out.iterdir()}
    assert {"report.html", "table.json", "fig9_platform.png"} <= names
    assert not any(n.startswith(".") for n in names)
