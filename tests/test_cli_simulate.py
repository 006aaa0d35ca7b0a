"""`washout simulate` end to end through main([...]), including each bad-input case."""

import io
import json

import numpy as np
import pytest

from washout.cli import main
from washout.params import preset


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_json_has_the_documented_keys(capsys):
    code, out, err = run(capsys, "simulate", "--scenario", "step", "--json")
    assert code == 0, err
    d = json.loads(out)
    for key in ("correlation", "max_error", "ise", "rms_error"):
        assert set(d["metrics"][key]) == {"fx", "fy", "fz", "wx", "wy", "wz"}
    assert set(d["metrics"]["excursion"]) == {"x", "y", "z", "roll", "pitch", "yaw"}
    assert set(d["fitness"]) == {"err", "err_der", "cor", "dis", "total"}
    assert d["fitness"]["total"] == pytest.approx(sum(d["fitness"][k] for k in
                                                      ("err", "err_der", "cor", "dis")))
    assert set(d["constraints"]) >= {"st1_translational", "st4_excursion", "st5_capacity"}
    assert isinstance(d["feasible"], bool)
    assert "stroke" in d["utilisation"]["commanded"] and "stroke" in d["utilisation"]["limited"]
    # the surge step is felt: positive correlation of the perceived surge force
    assert d["metrics"]["correlation"]["fx"] > 0.5


def test_simulate_writes_timeseries_and_plot(tmp_path, capsys):
    csv, png = tmp_path / "ts.csv", tmp_path / "fig.png"
    code, out, err = run(capsys, "simulate", "--scenario", "lane-change", "--params", "improved",
                         "--output", str(csv), "--plot", str(png))
    assert code == 0, err
    header = csv.read_text().splitlines()[0].split(",")
    assert header[:7] == ["t", "fx", "fy", "fz", "wx", "wy", "wz"]
    assert "perceived_ref_fx" in header and "perceived_sim_wz" in header
    assert header[-8:] == ["leg1", "leg2", "leg3", "leg4", "leg5", "leg6", "limiter_acted",
                           "envelope_acted"]
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape[1] == len(header)
    assert png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_reads_a_renamed_game_log(tmp_path, capsys):
    n = 400
    t = np.arange(n) / 60.0
    surge = np.where((t > 1) & (t < 4), 2.0, 0.0)
    lines = ["Timestamp,accSurge,accSway,accHeave,oriRoll,oriPitch,oriYaw"]
    for k in range(n):
        lines.append(f"{t[k]:.6f},{surge[k]:.3f},0,0,0,0,{(10 * t[k]) % 360 - 180:.4f}")
    f = tmp_path / "game.csv"
    f.write_text("\n".join(lines) + "\n")
    code, out, err = run(
        capsys, "simulate", "--input", str(f), "--columns",
        "t=Timestamp,fx=accSurge,fy=accSway,fz=accHeave", "--no-gravity",
        "--angles", "roll=oriRoll,pitch=oriPitch,yaw=oriYaw", "--angle-unit", "deg", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["trajectory"]["samples"] == n


@pytest.mark.parametrize("content, needle", [
    ("", "empty"),
    ("t,fx,fy,fz,wx,wy,wz\n0,0,0,-9.8,0,0,0\n", "two samples"),
    ("t,fx,fy,fz,wx,wy\n0,0,0,-9.8,0,0\n0.01,0,0,-9.8,0,0\n", "wz"),
    ("t,fx,fy,fz,wx,wy,wz\n0,0,0,-9.8,0,0,0\n0.01,abc,0,-9.8,0,0,0\n", "abc"),
    ("t,fx,fy,fz,wx,wy,wz\n0,0,0,-9.8,0,0,0\n0.01,nan,0,-9.8,0,0,0\n", "line 3"),
    ("t,fx,fy,fz,wx,wy,wz\n0.02,0,0,-9.8,0,0,0\n0.01,0,0,-9.8,0,0,0\n", "backwards"),
])
def test_bad_files_give_one_line_errors(tmp_path, capsys, content, needle):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    code, out, err = run(capsys, "simulate", "--input", str(f))
    assert code == 2
    assert err.startswith("washout: error:")
    assert len(err.strip().splitlines()) == 1, err
    assert needle.lower() in err.lower(), err
    assert "Traceback" not in err


def test_bad_options_and_files(tmp_path, capsys):
    code, _, err = run(capsys, "simulate", "--scenario", "nope")
    assert code == 2 and "nope" in err
    code, _, err = run(capsys, "simulate", "--input", str(tmp_path / "missing.csv"))
    assert code == 2 and "missing.csv" in err
    code, _, err = run(capsys, "simulate", "--scenario", "step", "--params", "nonsense")
    assert code == 2 and "nonsense" in err
    code, _, err = run(capsys, "simulate", "--scenario", "step", "--plot",
                       str(tmp_path / "no" / "such" / "dir.png"))
    assert code == 2 and "folder does not exist" in err
    bad = tmp_path / "plat.toml"
    bad.write_text("name = 'x'\nbase_radius = -1\n")
    code, _, err = run(capsys, "simulate", "--scenario", "step", "--platform", str(bad))
    assert code == 2 and len(err.strip().splitlines()) == 1
    toml = tmp_path / "p.toml"
    toml.write_text("[translational]\nomega = [1, 2, 3]\n")
    code, _, err = run(capsys, "simulate", "--scenario", "step", "--params", str(toml))
    assert code == 2 and "'omega'" in err


def test_unstable_parameters_are_refused_with_a_message(tmp_path, capsys):
    import dataclasses

    p = preset("utias")
    p = dataclasses.replace(p, tilt=dataclasses.replace(p.tilt, zeta=(-0.5, 1.0)))
    f = tmp_path / "unstable.toml"
    p.to_toml(f)
    code, _, err = run(capsys, "simulate", "--scenario", "step", "--params", str(f))
    assert code == 2
    assert "unstable" in err and "tilt" in err


def test_existing_output_is_not_corrupted_by_a_failing_run(tmp_path, capsys):
    out = tmp_path / "ts.csv"
    out.write_text("precious\n")
    bad = tmp_path / "bad.csv"
    bad.write_text("t,fx\n")
    code, _, _ = run(capsys, "simulate", "--input", str(bad), "--output", str(out))
    assert code == 2
    assert out.read_text() == "precious\n"


def test_version_and_scenarios(capsys):
    assert main(["--version"]) == 0
    assert "washout" in capsys.readouterr().out
    code, out, _ = run(capsys, "scenarios")
    assert code == 0 and "paper" in out and "white-noise" in out


def test_strict_names_the_first_unreachable_pose(capsys):
    code, _, err = run(capsys, "simulate", "--scenario", "braking", "--platform", "diy",
                       "--strict")
    assert code == 2
    assert "out of reach" in err and "t = " in err and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "simulate", "--scenario", "braking", "--platform", "diy")
    assert code == 0 and "limiter" in err


def test_limited_motion_is_what_is_judged_and_its_derivatives_are_accurate():
    from washout.pipeline import _LimitedMotion
    from washout.platform import platform_preset
    from washout.scenarios import scenario
    from washout.simulation import simulate

    tr = scenario("lane-change", rate=200.0)
    p = preset("improved")
    free = simulate(p, tr)
    _, sim = free.perceived()
    c = free.cues
    # the felt-motion stage differences a pose where the limiter acted: on the commanded pose
    # (as if it acted everywhere) its backward differences reproduce the cueing's own
    # acceleration one sample earlier and its Euler rates half a sample earlier (O(dt^2))
    acc, euler, rates = _LimitedMotion(tr.dt).run(c.pose, np.ones(tr.n, bool), c.acceleration,
                                                  c.pose[:, 3:], c.euler_rates)
    assert np.max(np.abs(acc[2:] - c.acceleration[1:-1])) < 5e-3  # of up to 1.3 m/s^2
    # rates: the cueing's tilt rate is itself a backward difference (exact here); its
    # high-passed rotation is sampled at k, half a sample from the difference
    assert np.max(np.abs(rates[1:] - c.euler_rates[1:])) < 5e-3
    np.testing.assert_array_equal(euler, c.pose[:, 3:])
    # a platform the motion fits: nothing changes; one it does not fit: limited motion judged
    fits = simulate(p, tr, platform=platform_preset("research"), envelope=False)
    assert fits.limiter_acted == 0
    np.testing.assert_array_equal(fits.perceived()[1], sim)
    brake = scenario("braking")
    small = simulate(preset("utias"), brake, platform=platform_preset("diy"))
    assert small.limiter_acted > 0
    commanded = simulate(preset("utias"), brake)
    assert not np.allclose(small.perceived()[1], commanded.perceived()[1])


def test_python_dash_m_washout_runs():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "washout", "--version"], capture_output=True,
                         text=True, check=True)
    assert out.stdout.startswith("washout ")


def _check_feasible_agrees(d, platform):
    """`feasible` is every printed constraint <= 0, and S.t.4-5 are the commanded motion's
    printed utilisation (st4: excursion or stroke overrun; st5: velocity or acceleration)."""
    cons = d["constraints"]
    assert d["feasible"] == all(v <= 0 for v in cons.values() if v is not None)
    if platform == "none":
        assert d["utilisation"] is None and cons["st4_excursion"] is None
        return
    u = d["utilisation"]["commanded"]
    from washout.platform import platform_preset

    P = platform_preset(platform)
    half = 0.5 * (P.leg_max - P.leg_min)
    st4 = max(max(u["excursion"]) - 1.0, -u["min_stroke_margin"] / half)
    st5 = max(max(u[k]) for k in ("dof_velocity", "dof_acceleration", "leg_velocity",
                                  "leg_acceleration")) - 1.0
    assert cons["st4_excursion"] == pytest.approx(st4, rel=1e-12, abs=1e-12)
    assert cons["st5_capacity"] == pytest.approx(st5, rel=1e-12, abs=1e-12)
    # a commanded motion with no sample over a hard limit and within the DOF capacities
    # satisfies the platform constraints, and the other way round
    within = (u["n_violations"] == 0 and u["n_dof_rate_violations"] == 0
              and max(u["stroke"]) <= 1.0)
    assert within == (cons["st4_excursion"] <= 0 and cons["st5_capacity"] <= 0)


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=8, deadline=None)
@given(x=st.lists(st.floats(0.0, 1.0), min_size=28, max_size=28),
       name=st.sampled_from(["step", "braking", "lane-change", "sine", "white-noise"]),
       platform=st.sampled_from(["research", "diy", "none"]))
def test_feasible_agrees_with_the_printed_utilisation(x, name, platform):
    """Random parameter sets and scenarios: the JSON that `simulate --json` prints."""
    from washout.cli import _common
    from washout.cli.simulate import summary_dict
    from washout.params import ParameterSpace
    from washout.platform import platform_preset
    from washout.scenarios import scenario
    from washout.simulation import simulate

    space = ParameterSpace.default(preset("improved"))
    b = space.bounds
    p = space.to_params(b[:, 0] + np.asarray(x[:len(b)]) * (b[:, 1] - b[:, 0]))
    plat = None if platform == "none" else platform_preset(platform)
    res = simulate(p, scenario(name, rate=25.0), platform=plat, keep=False)
    _check_feasible_agrees(json.loads(_common.dumps(summary_dict(res))), platform)


def _scenario_names():
    from washout.scenarios import SCENARIOS
    return sorted(SCENARIOS)


@pytest.mark.parametrize("name", _scenario_names())  # every built-in one (race was missed once)
def test_every_scenario_runs_for_a_duration(capsys, name):
    from washout.scenarios import scenario

    minimum = {"step": 13, "braking": 7, "lane-change": 12.5, "low-amplitude": 61,
               "paper": 53, "race": 30}.get(name, 5)
    code, out, err = run(capsys, "simulate", "--scenario", name, "--duration",
                         str(minimum + 1), "--rate", "20", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["trajectory"]["samples"] == scenario(name, rate=20.0, duration=minimum + 1).n
    assert d["trajectory"]["duration_s"] == pytest.approx(minimum + 1)
    _check_feasible_agrees(d, "research")
    code, _, err = run(capsys, "simulate", "--input", "x.csv", "--duration", "3")
    assert code == 2 and "--duration" in err


def test_output_streams_the_same_rows_in_chunks(tmp_path, capsys, monkeypatch):
    from washout import pipeline
    from washout.cli.simulate import timeseries_csv
    from washout.platform import platform_preset
    from washout.scenarios import scenario
    from washout.simulation import simulate

    out = tmp_path / "ts.csv"
    monkeypatch.setattr(pipeline, "CHUNK", 97)  # many chunks, state carried across them
    code, _, err = run(capsys, "simulate", "--scenario", "braking", "--platform", "diy",
                       "--output", str(out))
    assert code == 0, err
    one = simulate(preset("utias"), scenario("braking"), platform=platform_preset("diy"),
                   chunk=10**9)
    assert one.limiter_acted > 0
    a = np.loadtxt(out, delimiter=",", skiprows=1)
    b = np.loadtxt(io.StringIO(timeseries_csv(one)), delimiter=",", skiprows=1)
    np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-12)  # %.9g rows
    assert out.read_text().splitlines()[0] == timeseries_csv(one).splitlines()[0]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp left


def test_no_envelope_option_and_the_envelope_column(tmp_path, capsys):
    import json

    on, off = tmp_path / "on.csv", tmp_path / "off.csv"
    args = ["simulate", "--scenario", "braking", "--params", "utias", "--platform", "diy",
            "--rate", "50", "--json"]
    code, out, err = run(capsys, *args, "--output", str(on))
    assert code == 0, err
    d = json.loads(out)
    flags = np.loadtxt(on, delimiter=",", skiprows=1)[:, -1]
    assert d["envelope"]["acted_samples"] == int(flags.sum()) > 0
    code, out, err = run(capsys, *args, "--output", str(off), "--no-envelope")
    assert code == 0, err
    d_off = json.loads(out)
    assert d_off["envelope"] is None
    assert not np.loadtxt(off, delimiter=",", skiprows=1)[:, -1].any()
    # the commanded motion's utilisation is the same; the limited one is the enveloped one
    assert d_off["utilisation"]["commanded"] == d["utilisation"]["commanded"]
    assert d["utilisation"]["limited"] != d_off["utilisation"]["limited"]


def test_a_log_that_starts_mid_manoeuvre_is_named_as_why_the_limiter_acts(tmp_path, capsys):
    # A lap cut mid-corner: every filter starts in the first sample's steady state (a yaw
    # offset of rate / omega_b, a tilt of asin(f / g)), held beyond the platform's limits, so
    # the limiter acted on 2000 of 2000 samples and the warning blamed the parameters alone.
    t = np.arange(2000) / 100.0
    rows = ["t,fx,fy,fz,wx,wy,wz"] + [f"{x:.2f},4.9,3.0,-9.80665,0,0,0.5" for x in t]
    log = tmp_path / "mid.csv"
    log.write_text("\n".join(rows) + "\n")
    assert main(["simulate", "--input", str(log), "--json"]) == 0
    err = capsys.readouterr().err
    assert "limiter pulled the pose back on 2000 of 2000 samples" in err
    assert "acts from the first sample, where the log is not at rest" in err
    assert "angular velocity 0.5 rad/s" in err and len(err.strip().splitlines()) == 1
    # a manoeuvre that starts at rest: the parameters are to blame, nothing about the start
    assert main(["simulate", "--scenario", "braking", "--json"]) == 0
    err = capsys.readouterr().err
    assert "limiter pulled the pose back" in err and "first sample" not in err
