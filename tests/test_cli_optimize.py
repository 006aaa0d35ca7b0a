"""`washout optimize`: out-of-sample validation on logs, and what it says when tuning stays
infeasible."""

import json
from pathlib import Path

import numpy as np
import pytest

from washout import cueing
from washout.cli import main
from washout.params import WashoutParams
from washout.platform import joint_pose, leg_lengths, load_platform
from washout.scenarios import scenario
from washout.simulation import simulate
from washout.telemetry import write_csv

DIY = Path(__file__).parents[1] / "src" / "washout" / "data" / "platforms" / "diy.toml"


def test_validate_scores_the_tuned_set_on_logs_it_was_not_tuned_on(tmp_path, capsys):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    write_csv(a, scenario("lane-change", rate=25.0))
    write_csv(b, scenario("braking", rate=25.0))
    out = tmp_path / "t.toml"
    code = main(["optimize", "--scenario", "step", "--rate", "25", "--budget", "40",
                 "--validate", str(a), "--validate", str(b), "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    rep = json.loads(captured.out)
    assert set(rep["validation"]) == {"lane-change", "braking"}
    tuned = WashoutParams.from_toml(out)
    from washout.platform import platform_preset

    # the scores are those of the written set on the log, as simulate computes them
    ref = simulate(tuned, scenario("braking", rate=25.0), platform=platform_preset("research"))
    after = rep["validation"]["braking"]["after"]
    assert after["fitness"]["total"] == pytest.approx(ref.fitness.total, rel=1e-6)
    assert after["feasible"] == ref.fitness.feasible
    assert rep["validation"]["braking"]["before"]["fitness"]["total"] > 0


def test_validate_with_a_bad_file_fails_before_tuning(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,fx\n0,1\n")
    out = tmp_path / "t.toml"
    code = main(["optimize", "--scenario", "step", "--rate", "25", "--budget", "40",
                 "--validate", str(bad), "--out", str(out)])
    assert code == 2 and not out.exists()
    assert capsys.readouterr().err.startswith("washout: error:")


def test_infeasible_tuning_names_the_binding_constraints_and_the_options(tmp_path, capsys):
    # a rig whose actuators move at 1 cm/s: no washout of a 2 m/s^2 step fits in it
    slow = tmp_path / "slow.toml"
    slow.write_text(DIY.read_text().replace('name = "diy"', 'name = "slow"')
                    .replace("leg_velocity_max = 0.25", "leg_velocity_max = 0.01"))
    out = tmp_path / "t.toml"
    code = main(["optimize", "--scenario", "step", "--rate", "25", "--budget", "40",
                 "--platform", str(slow), "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    rep = json.loads(captured.out)
    assert rep["after"]["feasible"] is False
    inf = rep["infeasible"]
    worst = inf["binding"][0]
    assert worst["constraint"] == "st5_capacity" and worst["quantity"] == "velocity"
    assert worst["where"].startswith("leg ")
    # by how much: the leg's peak speed over 0.01 m/s, from the written set's leg lengths
    plat = load_platform(str(slow))
    tr = scenario("step", rate=25.0)
    legs = leg_lengths(plat, joint_pose(plat, cueing.run(WashoutParams.from_toml(out),
                                                          tr).pose))
    i = int(worst["where"].split()[1]) - 1
    # backward differences, the one definition of velocities (platform.time_derivatives)
    speed = np.abs(np.diff(legs[:, i])).max() / tr.dt
    assert worst["used"] == pytest.approx(speed / 0.01, rel=1e-6)
    text = " ".join(inf["options"])
    for word in ("lower gains", "softer input scaling", "larger platform", "cueing family"):
        assert word in text
    # the text output says it too
    main(["optimize", "--scenario", "step", "--rate", "25", "--budget", "10",
          "--platform", str(slow), "--out", str(out), "--quiet"])
    printed = capsys.readouterr().out
    assert "binding constraints" in printed and "st5_capacity: leg" in printed


def test_validate_on_a_log_tuned_on_is_refused(tmp_path, capsys):
    # `optimize --input lap.csv --validate lap.csv` (or a copy of it) printed "validation lap
    # (not tuned on)" for the very samples it was tuned on
    a = tmp_path / "lap.csv"
    write_csv(a, scenario("step", rate=25.0))
    (tmp_path / "copy.csv").write_text(a.read_text())
    out = tmp_path / "t.toml"
    for held in (a, tmp_path / "copy.csv"):
        code = main(["optimize", "--input", str(a), "--budget", "40", "--validate", str(held),
                     "--out", str(out)])
        err = capsys.readouterr().err
        assert code == 2 and not out.exists()
        assert err.startswith("washout: error: --validate ") and "which is tuned on" in err
        assert len(err.strip().splitlines()) == 1


def test_validate_is_refused_with_multi(tmp_path, capsys):
    a = tmp_path / "a.csv"
    write_csv(a, scenario("step", rate=25.0))
    assert main(["optimize", "--scenario", "step", "--multi", "--validate", str(a),
                 "--out", str(tmp_path / "f.toml")]) == 2
    assert "--multi" in capsys.readouterr().err


def test_binding_constraints_are_the_simulated_commanded_utilisation():
    """Every platform entry of binding_constraints is a field of simulate's commanded
    utilisation over 1, and S.t.4-5 of the fitness are positive exactly when some entry
    names them (one definition: no fitness-only fallback is needed)."""
    from washout.fitness import FitnessProblem
    from washout.params import preset
    from washout.platform import platform_preset
    from washout.tuning import binding_constraints

    P = platform_preset("diy")
    for name, sc in (("utias", "braking"), ("improved", "step"), ("utias", "lane-change")):
        tr = scenario(sc, rate=50.0)
        p = preset(name)
        got = binding_constraints(p, [tr], P)
        u = simulate(p, tr, platform=P, keep=False).utilisation
        over = sorted(float(v) - 1 for f in ("excursion", "stroke", "leg_velocity",
                                             "leg_acceleration", "dof_velocity",
                                             "dof_acceleration")
                      if hasattr(u, f) for v in np.atleast_1d(getattr(u, f)) if v > 1)
        assert sorted(b["over"] for b in got) == pytest.approx(over)
        fit = FitnessProblem([tr], P).evaluate(p).constraints
        named = {b["constraint"] for b in got}
        for c in ("st4_excursion", "st5_capacity"):
            assert (fit[c] > 0) == (c in named)
            if c in named:  # the fitness' amount is the worst entry's
                assert max(b["over"] for b in got if b["constraint"] == c) == \
                    pytest.approx(fit[c], rel=1e-9)


def test_default_workers_one_per_cpu_give_the_result_of_one_process(tmp_path, capsys,
                                                                    monkeypatch):
    import washout.tuning as tuning

    seen = []
    real = tuning.tune

    def spy(*a, **k):
        seen.append(k["workers"])
        return real(*a, **k)

    monkeypatch.setattr(tuning, "tune", spy)
    outs = []
    for extra in ([], ["--workers", "1"]):
        out = tmp_path / f"t{len(extra)}.toml"
        assert main(["optimize", "--scenario", "step", "--rate", "10", "--budget", "30",
                     "--quiet", "--out", str(out), *extra]) == 0, capsys.readouterr().err
        outs.append(WashoutParams.from_toml(out).to_dict())
    assert seen == [-1, 1]            # default: one process per CPU
    assert outs[0] == outs[1]         # ... with exactly the one-process result


def test_tuning_on_a_log_shorter_than_a_washout_is_warned(tmp_path, capsys):
    # A 10-row log (0.09 s) tuned to J = 1e-6 without a word: too short to show a washout.
    log = tmp_path / "short.csv"
    log.write_text("t,fx,fy,fz,wx,wy,wz\n" + "".join(
        f"{k / 100},{0.1 * k},0,-9.80665,0,0,0\n" for k in range(10)))
    out = tmp_path / "t.toml"
    assert main(["optimize", "--input", str(log), "--budget", "10", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "washout: warning: short lasts 0.09 s, shorter than the 5 s a washout needs" in err
    assert main(["optimize", "--scenario", "braking", "--rate", "25", "--budget", "10",
                 "--out", str(out)]) == 0
    assert "shorter than" not in capsys.readouterr().err
