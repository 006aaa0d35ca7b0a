"""Regression tests of issue 11: every bad input it lists gets one line, exit 2, naming the file
(and the line and column where there is one); special files are written in place; checkpoints
are data; workers die with their parent. Expected messages are the documented limits."""

import io
import json
import math
import os
import re
import signal
import stat
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from clihelp import one_error, run

from washout import _io
from washout.cli import main
from washout.errors import ParameterError, PlatformError, TrajectoryError
from washout.params import MAX_GAIN, WashoutParams
from washout.platform import StewartPlatform, platform_preset
from washout.platform.geometry import MAX_CONDITION
from washout.telemetry import MAX_GAP, MAX_RESAMPLED, parse_header, read_csv
from washout.trajectory import MAX_TIME

HEADER = "t,fx,fy,fz,wx,wy,wz"
ROOT = Path(__file__).resolve().parents[1]
RESEARCH = (ROOT / "src/washout/data/platforms/research.toml").read_text()


def csv_file(tmp_path, rows, name="log.csv", header=HEADER):
    path = tmp_path / name
    path.write_text(header + "\n" + "\n".join(",".join(repr(float(v)) if not isinstance(v, str)
                                                       else v for v in r) for r in rows) + "\n")
    return path


def rest(t):
    return [t, 0.0, 0.0, -9.80665, 0.0, 0.0, 0.0]


def platform_file(tmp_path, name="plat.toml", **values):
    text = RESEARCH
    for k, v in values.items():
        text, n = re.subn(rf"^{k}\s*=.*$", f"{k} = {v}", text, flags=re.M)
        assert n == 1, k
    path = tmp_path / name
    path.write_text(text)
    return path


# ------------------------------------------------------------------------ time and resampling


def test_time_of_1e308_names_file_line_and_column(tmp_path, capsys):
    path = csv_file(tmp_path, [rest(0.0), rest(0.01), rest(1e308)])
    one_error(capsys, "simulate", "--input", path,
              needles=(str(path), "line 4", "column 't'", f"{MAX_TIME:g}"))


def test_times_starting_at_1e300(tmp_path, capsys):
    path = csv_file(tmp_path, [rest(1e300 + k * 1e290) for k in range(5)])
    one_error(capsys, "simulate", "--input", path, needles=(str(path), "line 2", "column 't'"))


@pytest.mark.parametrize("gap", [1e4, 1e5, 1e6])
def test_long_gap_is_not_resampled(tmp_path, capsys, gap):
    rows = [rest(0.0), rest(0.01), rest(0.02), rest(0.03 + gap), rest(0.04 + gap)]
    path = csv_file(tmp_path, rows)
    err = one_error(capsys, "simulate", "--input", path,
                    needles=(str(path), "line 5", f"{MAX_GAP:g} s", "split"))
    assert "from line 4" in err


def test_500_rows_ending_at_1e6(tmp_path, capsys):
    t = np.linspace(0.0, 1e6, 500)
    t[1:-1] += np.random.default_rng(0).uniform(-1, 1, 498)  # not uniform: would be resampled
    path = csv_file(tmp_path, [rest(v) for v in t])
    t0 = time.perf_counter()  # (a median step of 2000 s: refused as a unit error, up front)
    one_error(capsys, "simulate", "--input", path, needles=(str(path), "samples every 2"))
    assert time.perf_counter() - t0 < 30  # refused up front, not after a long resampling


def test_too_many_resampled_samples(tmp_path, capsys):
    # a jittery 100 Hz log of 410 s resampled at 10 kHz would make 4.1e6 samples
    t = np.arange(0.0, 410.0, 0.01)
    t[1:] += np.random.default_rng(1).uniform(0, 0.004, t.size - 1)
    path = csv_file(tmp_path, [rest(v) for v in t])
    one_error(capsys, "simulate", "--input", path, "--rate", "10000",
              needles=(str(path), f"{MAX_RESAMPLED:,}", "--rate"))


def test_resample_function_refuses_the_same(tmp_path):
    from washout.telemetry import resample

    with pytest.raises(TrajectoryError, match="gap"):
        resample([0.0, 1.0, 1e4], np.zeros(3), rate=100.0)
    with pytest.raises(TrajectoryError, match="samples"):
        resample(np.arange(0.0, 1e4, 5.0), np.zeros(2000), rate=1e3)


def test_two_row_csv(tmp_path, capsys):
    path = csv_file(tmp_path, [rest(0.0), rest(0.01)])
    one_error(capsys, "simulate", "--input", path, needles=(str(path), "fewer than 3 samples"))


def test_all_channels_1e308(tmp_path, capsys):
    path = csv_file(tmp_path, [[k * 0.01] + [1e308] * 6 for k in range(50)])
    one_error(capsys, "simulate", "--input", path,
              needles=(str(path), "line 2", "column 'fx'", "--accel-unit"))


def test_fx_alternating_0_and_1e200(tmp_path, capsys):
    rows = [[k * 0.01, 1e200 * (k % 2), 0, -9.8, 0, 0, 0] for k in range(100)]
    path = csv_file(tmp_path, rows)
    one_error(capsys, "simulate", "--input", path, "--json",
              needles=(str(path), "line 3", "column 'fx'"))


def test_huge_angles_name_their_column(tmp_path, capsys):
    rows = [[k * 0.01, 0, 0, -9.8, 1e300 * (k == 5)] for k in range(20)]
    path = csv_file(tmp_path, rows, header="t,fx,fy,fz,oriRoll")
    one_error(capsys, "simulate", "--input", path, "--angles", "roll=oriRoll",
              needles=(str(path), "line 7", "column 'oriRoll'"))


# ---------------------------------------------------------------------------- TOML files


@pytest.mark.parametrize("command", ["check", "simulate"])
def test_params_nested_5000_deep(tmp_path, capsys, command):
    path = tmp_path / "deep.toml"
    path.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    argv = [command, "--params", path] + (["--scenario", "step"] if command == "simulate" else [])
    one_error(capsys, *argv, needles=(str(path), "nested too deeply"))


def test_platform_nested_deep(tmp_path, capsys):
    path = tmp_path / "deep.toml"
    path.write_text("base_radius = " + "[" * 5000 + "]" * 5000 + "\n")
    one_error(capsys, "simulate", "--scenario", "step", "--platform", path,
              needles=(str(path), "nested too deeply"))


@pytest.mark.parametrize("content", [bytes(range(256)), 'name = "caf\xe9"\n'.encode("latin-1")])
@pytest.mark.parametrize("option", ["--params", "--platform"])
def test_binary_and_latin1_toml(tmp_path, capsys, content, option):
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    err = one_error(capsys, "simulate", "--scenario", "step", option, path,
                    needles=(str(path), "line ", "column ", "UTF-8"))
    assert "codec" not in err


def test_params_value_nested_deep_does_not_recurse(tmp_path, capsys):
    path = tmp_path / "p.toml"
    path.write_text("[scaling]\nforce_gain = " + "[" * 200 + "1" + "]" * 200 + "\n")
    one_error(capsys, "check", "--params", path, needles=(str(path), "scaling.force_gain"))


# ----------------------------------------------------------------- physically absurd input


def test_force_gain_1e300_is_refused_with_the_reason(tmp_path, capsys):
    path = tmp_path / "g.toml"
    path.write_text("[scaling]\nforce_gain = [1e300, 1, 1]\n")
    one_error(capsys, "simulate", "--scenario", "paper", "--params", path,
              needles=(str(path), "scaling.force_gain", f"at most {MAX_GAIN:g}", "gain above"))


def test_filter_frequency_bounded():
    with pytest.raises(ParameterError, match="rad/s"):
        WashoutParams.from_dict({"translational": {"omega_n": [1e300, 4, 4]}})
    with pytest.raises(ParameterError, match="damping"):
        WashoutParams.from_dict({"rotational": {"zeta": [1e9, 1, 1]}})


def test_a_non_finite_result_is_never_printed(monkeypatch, capsys):
    from washout import pipeline

    real = pipeline.Run.feed

    def poisoned(self, *a, **k):  # simulate runs in chunks: poison the pose of one
        frame = real(self, *a, **k)
        frame.cues.pose.setflags(write=True)
        frame.cues.pose[3, 0] = math.nan
        return frame

    monkeypatch.setattr(pipeline.Run, "feed", poisoned)
    err = one_error(capsys, "simulate", "--scenario", "step", "--json", needles=("not finite",))
    assert "pose" in err


def test_radii_1e200(tmp_path, capsys, monkeypatch):
    path = platform_file(tmp_path, base_radius="1e200", platform_radius="1e200")
    one_error(capsys, "simulate", "--scenario", "step", "--platform", path,
              needles=(str(path), "base_radius", "at most 100"))
    monkeypatch.setattr("sys.stdin", io.StringIO("fx,fy,fz,wx,wy,wz\n0,0,-9.8,0,0,0\n"))
    one_error(capsys, "stream", "--platform", path, needles=(str(path), "base_radius"))


def _neutral_leg(rb, rp, gb, gp, h):
    ang = math.pi / 3 - math.radians(gb) - math.radians(gp)
    return math.hypot(math.sqrt(max(rb * rb + rp * rp - 2 * rb * rp * math.cos(ang), 0)), h)


@pytest.mark.parametrize("geometry", [
    dict(base_radius=0.55, base_half_spacing_deg=30.0, platform_half_spacing_deg=30.0,
         neutral_height=0.85),                                   # all legs vertical
    dict(base_radius=0.55, base_half_spacing_deg=29.9, platform_half_spacing_deg=30.0,
         neutral_height=0.85),                                   # nearly so
    dict(neutral_height=2e-3, base_radius=3.0, platform_radius=0.3),  # legs nearly flat
])
def test_singular_platforms_are_refused(tmp_path, capsys, geometry):
    g = {"base_radius": 0.9, "platform_radius": 0.55, "base_half_spacing_deg": 10.0,
         "platform_half_spacing_deg": 10.0, **geometry}
    L0 = _neutral_leg(g["base_radius"], g["platform_radius"], g["base_half_spacing_deg"],
                      g["platform_half_spacing_deg"], g["neutral_height"])
    path = platform_file(tmp_path, **{k: repr(v) for k, v in g.items()},
                         leg_min=repr(0.8 * L0), leg_max=repr(1.2 * L0))
    one_error(capsys, "simulate", "--scenario", "step", "--platform", path,
              needles=(str(path), "singular", f"{MAX_CONDITION:g}"))


def test_neutral_height_1e_9_is_refused(tmp_path, capsys):
    path = platform_file(tmp_path, neutral_height="1e-9", leg_min="0.5", leg_max="0.7")
    one_error(capsys, "simulate", "--scenario", "step", "--platform", path,
              needles=(str(path), "neutral_height", "at least 0.001"))


def test_condition_number_against_closed_form():
    # all legs vertical: the Jacobian has no x, y or yaw component, so it is singular;
    # the presets are well-conditioned (checked independently with numpy.linalg.svd)
    p = platform_preset("research")
    a, b = p.base_joints(), p.platform_joints()
    v = b - a + [0, 0, -p.neutral_height]
    n = v / np.linalg.norm(v, axis=1)[:, None]
    s = np.linalg.svd(np.hstack([n, np.cross(b / p.platform_radius, n)]), compute_uv=False)
    assert p.neutral_condition() == pytest.approx(s[0] / s[-1], rel=1e-12)


# ---------------------------------------------------------------------------- checkpoints


def _checkpoint(tmp_path, capsys):
    out = tmp_path / "tuned.toml"
    code, _, err = run(capsys, "optimize", "--scenario", "step", "--rate", "20", "--budget", "40",
                       "--out", out, "--quiet", "--platform", "none")
    assert code == 0, err
    return out, tmp_path / "tuned.checkpoint.json"


def test_checkpoint_is_data(tmp_path, capsys, monkeypatch):
    out, ck = _checkpoint(tmp_path, capsys)
    good = json.loads(ck.read_text())
    argv = ("optimize", "--scenario", "step", "--rate", "20", "--budget", "40", "--out", out,
            "--quiet", "--platform", "none", "--resume")
    called = []
    monkeypatch.setattr(np.random, "test", lambda *a, **k: called.append(1), raising=False)
    for bg in ("test", "seed", "default_rng", "__import__"):
        bad = json.loads(json.dumps(good))
        bad["optimizer"]["rng"]["bit_generator"] = bg
        ck.write_text(json.dumps(bad))
        one_error(capsys, *argv, needles=(str(ck), "bit_generator", "PCG64"))
    assert not called
    ck.write_text("[1,2]")
    one_error(capsys, *argv, needles=(str(ck), "not a washout optimize checkpoint"))
    for mutate, needle in [
        (lambda s: s["optimizer"].__setitem__("U", "x"), "state.U"),
        (lambda s: s["optimizer"].__setitem__("U", [[0.5]]), "state.U"),
        (lambda s: s["optimizer"].__setitem__("nfev", -1), "nfev"),
        (lambda s: s["optimizer"].__setitem__("rng", [1]), "rng"),
        (lambda s: s["optimizer"]["rng"].__setitem__("state", {"state": "x"}), "PCG64 state"),
        (lambda s: s["optimizer"].__setitem__("options", {"n_sparks": 1e18}), "n_sparks"),
        (lambda s: s.__setitem__("elapsed_s", "yesterday"), "elapsed_s"),
        (lambda s: s["optimizer"].pop("history"), "history"),
    ]:
        bad = json.loads(json.dumps(good))
        mutate(bad)
        ck.write_text(json.dumps(bad))
        one_error(capsys, *argv, needles=(str(ck), needle))
    ck.write_text(json.dumps(good))  # the untouched checkpoint still resumes
    code, _, err = run(capsys, *argv)
    assert code == 0, err


def test_bit_generator_allow_list_round_trips():
    from washout._validate import BIT_GENERATORS, bit_generator

    for name in BIT_GENERATORS:
        bg = getattr(np.random, name)(7)
        again = bit_generator(bg.state)
        assert type(again) is type(bg)
        assert np.random.Generator(again).random() == np.random.Generator(bg).random()


def test_mofwa_state_is_data():
    from washout.optimize.multi.mofwa import MOFireworks

    opt = MOFireworks([(0, 1), (0, 1)], 2, budget=100)
    X = opt.ask()
    opt.tell(X, np.column_stack([X[:, 0], 1 - X[:, 0]]), np.zeros(len(X)))
    state = json.loads(json.dumps(opt.state_dict()))
    MOFireworks.from_state(state)
    bad = json.loads(json.dumps(state))
    bad["rng"]["bit_generator"] = "test"
    with pytest.raises(ParameterError, match="bit_generator"):
        MOFireworks.from_state(bad)
    with pytest.raises(ParameterError):
        MOFireworks.from_state([1, 2])
    bad = json.loads(json.dumps(state))
    bad["archive"]["F"] = [[1.0]]
    with pytest.raises(ParameterError, match="archive.F"):
        MOFireworks.from_state(bad)


# ------------------------------------------------------------------------------- outputs


def test_dev_null_stays_a_device(capsys):
    code, _, err = run(capsys, "simulate", "--scenario", "step", "--rate", "20",
                       "--output", "/dev/null")
    assert code == 0, err
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_fifo_is_written_in_place(tmp_path, capsys):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()))
    reader.start()
    code, _, err = run(capsys, "simulate", "--scenario", "step", "--rate", "20",
                       "--output", fifo)
    reader.join(10)
    assert code == 0, err
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert got and got[0].startswith("t,fx,")


def test_dash_is_stdout(capsys):
    code, out, err = run(capsys, "simulate", "--scenario", "step", "--rate", "20",
                         "--output", "-")
    assert code == 0, err
    assert out.startswith("t,fx,")


def test_dev_stdout_on_a_pipe_and_on_a_redirected_file(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    argv = [sys.executable, "-m", "washout", "simulate", "--scenario", "step", "--rate", "20",
            "--output", "/dev/stdout"]
    r = subprocess.run(argv, capture_output=True, text=True, env=env, check=False)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("t,fx,") and "samples at" not in r.stdout  # no summary mixed in
    log = tmp_path / "log.txt"
    log.write_text("kept\n")
    with open(log, "a") as fh:  # `>> log.txt`: appended to, never replaced
        r = subprocess.run(argv, stdout=fh, stderr=subprocess.PIPE, text=True, env=env,
                           check=False)
    assert r.returncode == 0, r.stderr
    assert log.read_text().startswith("kept\nt,fx,")


def test_symlink_is_followed_and_its_target_replaced(tmp_path, capsys):
    target = tmp_path / "real.csv"
    target.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    code, _, err = run(capsys, "simulate", "--scenario", "step", "--rate", "20",
                       "--output", link)
    assert code == 0, err
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text().startswith("t,fx,")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.csv", "real.csv"]


def test_unwritable_output_is_caught_before_any_work(tmp_path, capsys, monkeypatch):
    from washout import simulation

    monkeypatch.setattr(simulation, "simulate", lambda *a, **k: pytest.fail("computed"))
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    asked = blocker / "out.csv"
    err = one_error(capsys, "simulate", "--scenario", "step", "--output", asked,
                    needles=(str(asked), "--output"))
    assert ".washout-" not in err and ".tmp" not in err
    one_error(capsys, "simulate", "--scenario", "step", "--output", tmp_path,
              needles=(str(tmp_path), "folder"))


def test_read_only_folder_is_caught_before_any_work(tmp_path, capsys, monkeypatch):
    from washout import simulation

    monkeypatch.setattr(simulation, "simulate", lambda *a, **k: pytest.fail("computed"))
    ro = tmp_path / "ro"
    ro.mkdir()
    real_access = os.access
    # as root every folder is writable: stand in for an ordinary user's view of a 0555 folder
    monkeypatch.setattr(os, "access", lambda p, mode, **k: False if Path(p) == ro
                        else real_access(p, mode, **k))
    err = one_error(capsys, "simulate", "--scenario", "step", "--output", ro / "out.csv",
                    needles=(str(ro / "out.csv"), "Permission denied"))
    assert ".washout-" not in err


def test_rename_failure_names_the_path_asked_for(tmp_path, monkeypatch):
    def boom(src, dst):
        raise PermissionError(13, "Permission denied", src)

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(PermissionError) as exc:
        _io.atomic_write_text(tmp_path / "out.txt", "x")
    assert exc.value.filename == str(tmp_path / "out.txt")
    assert list(tmp_path.iterdir()) == []


def test_disk_full_names_the_path_asked_for(tmp_path, monkeypatch):
    target = tmp_path / "out.txt"
    target.write_text("precious")

    def full(self, *a, **k):
        raise OSError(28, "No space left on device", str(self))

    monkeypatch.setattr(Path, "write_text", full)
    with pytest.raises(OSError) as exc:
        _io.atomic_write_text(target, "x" * 100)
    assert exc.value.filename == str(target) and exc.value.errno == 28
    monkeypatch.undo()
    assert target.read_text() == "precious" and len(list(tmp_path.iterdir())) == 1


def test_bad_plot_format_fails_before_the_csv_is_replaced(tmp_path, capsys):
    csv = tmp_path / "series.csv"
    csv.write_text("precious\n")
    one_error(capsys, "simulate", "--scenario", "step", "--output", csv,
              "--plot", tmp_path / "fig.xyz", needles=("--plot", "fig.xyz", ".png"))
    assert csv.read_text() == "precious\n"


def test_optimize_checks_every_output_before_work(tmp_path, capsys, monkeypatch):
    from washout import tuning

    monkeypatch.setattr(tuning, "tune", lambda *a, **k: pytest.fail("computed"))
    (tmp_path / "tuned.json").mkdir()  # the report beside the TOML cannot be written
    one_error(capsys, "optimize", "--scenario", "step", "--out", tmp_path / "tuned.toml",
              needles=("tuned.json", "folder"))


def test_report_folder_checked_before_work(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    one_error(capsys, "report", "--out", blocker, needles=(str(blocker), "not a folder"))


def _dead_pid():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_temporaries_are_removed_at_the_next_write(tmp_path, capsys):
    stale = tmp_path / f".series.csv.washout-{_dead_pid()}-abcd1234.tmp"
    stale.write_text("half a file")
    mine = tmp_path / f".other.png.washout-{os.getpid()}-zz.tmp.png"  # a live writer's: kept
    mine.write_text("in progress")
    foreign = tmp_path / ".series.csv.unrelated.tmp"  # not our naming: kept
    foreign.write_text("x")
    from washout._io import _host

    dead_here = tmp_path / f".a.csv.washout-{_host()}-{_dead_pid()}-k2_x9a1b.tmp"
    elsewhere = tmp_path / f".b.csv.washout-otherhost-{_dead_pid()}-k2_x9a1b.tmp"  # not judged
    for p in (dead_here, elsewhere):
        p.write_text("x")
    code, _, err = run(capsys, "simulate", "--scenario", "step", "--rate", "20",
                       "--output", tmp_path / "series.csv")
    assert code == 0, err
    assert not stale.exists() and mine.exists() and foreign.exists()
    assert not dead_here.exists() and elsewhere.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".series")] == [foreign.name]


def test_temporaries_of_the_earlier_naming_are_removed_when_old(tmp_path):
    old = tmp_path / ".out.csv.k3j_9x2a.tmp"  # what the 227 MB leftover of issue 11 was called
    new = tmp_path / ".out.csv.ab12cd34.tmp"
    for p in (old, new):
        p.write_text("x")
    os.utime(old, (time.time() - 7200,) * 2)
    _io.atomic_write_text(tmp_path / "out.csv", "whole\n")
    assert not old.exists() and new.exists()


def test_kill_9_during_a_write_leaves_nothing_forever(tmp_path):
    script = textwrap.dedent(f"""
        import os, signal, sys
        sys.path.insert(0, {str(ROOT / 'src')!r})
        from washout import _io
        with _io.atomic_path({str(tmp_path / 'out.csv')!r}) as tmp:
            tmp.write_text("half")
            os.kill(os.getpid(), signal.SIGKILL)
    """)
    subprocess.run([sys.executable, "-c", script], check=False)
    left = [p.name for p in tmp_path.iterdir()]
    assert len(left) == 1 and ".washout-" in left[0]  # what kill -9 leaves ...
    _io.atomic_write_text(tmp_path / "out.csv", "whole\n")  # ... the next write removes
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]


# ------------------------------------------------------------------------------- workers


def _state(pid: int) -> str | None:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc needed")
def test_workers_die_with_their_parent(tmp_path):
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(ROOT / 'src')!r})
        import numpy as np
        from washout.optimize._evaluate import PopulationEvaluator
        def f(X):
            return np.sum(X ** 2, axis=1)
        if __name__ == "__main__":
            ev = PopulationEvaluator(f, vectorized=True, workers=2)
            ev(np.ones((4, 2)))
            print(" ".join(str(p) for p in ev._pool._processes), flush=True)
            time.sleep(120)
    """)
    path = tmp_path / "parent.py"
    path.write_text(script)
    parent = subprocess.Popen([sys.executable, str(path)], stdout=subprocess.PIPE, text=True)
    pids = [int(p) for p in parent.stdout.readline().split()]
    assert len(pids) == 2 and all(_state(p) not in (None, "Z") for p in pids)
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_state(p) not in (None, "Z") for p in pids):
        time.sleep(0.1)
    assert all(_state(p) in (None, "Z") for p in pids)


# ------------------------------------------------------------------------- text and headers


def test_terminal_escapes_in_a_name_comment_are_not_printed(tmp_path, capsys):
    path = tmp_path / "log.csv"
    path.write_text("# name: \x1b[31mRED\x1b[0m\x07\u202e\n" + HEADER + "\n"
                    + "\n".join(f"{k * 0.01},0,0,-9.8,0,0,0" for k in range(50)) + "\n")
    code, out, err = run(capsys, "simulate", "--input", path, "--rate", "100")
    assert code == 0, err
    assert "\x1b" not in out and "\x07" not in out and "\u202e" not in out
    assert "\\x1b[31mRED" in out


def test_terminal_escapes_in_params_and_errors(tmp_path, capsys):
    path = tmp_path / "p.toml"
    path.write_text('name = "\\u001b[2J"\n[tilt]\nenabled = true\n')
    code, out, err = run(capsys, "check", "--params", path)
    assert code == 0 and "\x1b" not in out
    path.write_text('"\\u001b]0;pwn\\u0007" = 1\n')
    err = one_error(capsys, "check", "--params", path, needles=(str(path), "unknown key"))
    assert "\x1b" not in err and "\x07" not in err


def test_header_parser_shared_by_readers(tmp_path):
    assert parse_header("\ufefffx, fy ,fz,wx,wy,wz\n", source="stdin, line 1") == \
        ["fx", "fy", "fz", "wx", "wy", "wz"]
    assert parse_header("t;fx;fy", source="x") == ["t", "fx", "fy"]
    assert parse_header("a,,b,,", source="x") == ["a", "", "b", "", ""]  # empty names may repeat
    for line, needle in [("fx,fy,fz,wx,wy,wz,fx", "appears twice"),
                         ("fx,FX,fy,fz,wx,wy,wz", "appears twice"), ("1,2,3", "got numbers"),
                         ("   \n", "empty header"), ('fx,"fy', "cannot read the header")]:
        with pytest.raises(TrajectoryError, match=needle) as exc:
            parse_header(line, source="stdin, line 1")
        assert str(exc.value).startswith("stdin, line 1: ")
    # read_csv uses it: the BOM header is accepted, the duplicate refused, by the same rules
    path = tmp_path / "bom.csv"
    path.write_text("\ufeff" + HEADER + "\n" + "\n".join(f"{k / 100},0,0,-9.8,0,0,0"
                                                         for k in range(5)) + "\n")
    assert read_csv(path).n == 5
    path.write_text(HEADER + ",fx\n" + "\n".join(f"{k / 100},0,0,-9.8,0,0,0,1"
                                                 for k in range(5)) + "\n")
    with pytest.raises(TrajectoryError, match="line 1: column 'fx' appears twice"):
        read_csv(path)


def test_channel_columns_for_stream_readers():
    from washout.telemetry import channel_columns

    names = parse_header("\ufeffWZ,wy,wx,fz,fy,fx,t", source="stdin, line 1")
    assert channel_columns(names, source="stdin") == [5, 4, 3, 2, 1, 0]
    with pytest.raises(TrajectoryError, match="stdin: missing column.s. wz"):
        channel_columns(["fx", "fy", "fz", "wx", "wy"], source="stdin")


def test_rate_below_one_hertz_is_refused_up_front(capsys):
    one_error(capsys, "simulate", "--scenario", "step", "--rate", "0.5", needles=("--rate",))


def test_platform_toml_errors_name_the_file(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("base_radius = \n")
    with pytest.raises(PlatformError, match=re.escape(str(path))):
        StewartPlatform.from_toml(path)
    with pytest.raises(PlatformError, match="not found"):
        StewartPlatform.from_toml(tmp_path / "missing.toml")


def test_readme_documents_the_limits():
    from washout.params import MAX_FREQUENCY
    from washout.platform.geometry import MAX_LENGTH
    from washout.trajectory import MAX_ANGULAR_VELOCITY, MAX_SPECIFIC_FORCE, MAX_STEP, MIN_STEP

    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Limits"):]
    for value in (MAX_GAP, MAX_TIME, MAX_RESAMPLED, MAX_GAIN, MAX_CONDITION, MAX_FREQUENCY,
                  MAX_LENGTH, MAX_SPECIFIC_FORCE, MAX_ANGULAR_VELOCITY, MAX_STEP, MIN_STEP):
        shown = (f"{value:,}" if isinstance(value, int)
                 else f"{value:g}".replace("e+", "e").replace("e-0", "e-"))
        assert shown in section, shown


def test_an_unexpected_exception_is_one_line_and_says_it_is_ours(capsys, monkeypatch):
    from washout import simulation

    def bug(*a, **k):
        raise KeyError("oops")

    monkeypatch.setattr(simulation, "simulate", bug)
    code, _, err = run(capsys, "simulate", "--scenario", "step")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "internal error" in err and "KeyError" in err and "--debug" in err
    with pytest.raises(KeyError):
        main(["--debug", "simulate", "--scenario", "step"])


@pytest.mark.parametrize("argv", [["simulate", "--rate", "x"], ["bogus"],
                                  ["optimize", "--budget", "1e3"],
                                  ["simulate", "--scenario", "step", "--input", "a.csv"]])
def test_option_errors_are_one_line_too(capsys, argv):
    one_error(capsys, *argv, needles=("--help",))


# `stream` reads its header with telemetry.parse_header, as `simulate` does.
def test_stream_accepts_a_bom_header_as_simulate_does(monkeypatch, capsys):
    monkeypatch.setattr("sys.stdin", io.StringIO("\ufefffx,fy,fz,wx,wy,wz\n0,0,-9.8,0,0,0\n"))
    code, out, err = run(capsys, "stream")
    assert code == 0, err
    assert out.splitlines()[1].endswith(",1")  # the sample was read (input_ok = 1)


def test_stream_refuses_duplicate_columns_as_simulate_does(monkeypatch, capsys):
    monkeypatch.setattr("sys.stdin", io.StringIO("fx,fy,fz,wx,wy,wz,fx\n0,0,-9.8,0,0,0,5\n"))
    one_error(capsys, "stream", needles=("appears twice",))


def test_millisecond_clock_is_named_and_time_unit_fixes_it(tmp_path, capsys):
    path = csv_file(tmp_path, [rest(10.0 * k) for k in range(50)])
    one_error(capsys, "simulate", "--input", path, needles=(str(path), "--time-unit ms"))
    code, out, err = run(capsys, "simulate", "--input", path, "--time-unit", "ms", "--json")
    assert code == 0, err
    assert json.loads(out)["trajectory"]["rate_hz"] == 100.0


@pytest.mark.skipif(not __import__("os").path.exists("/dev/full"), reason="no /dev/full")
def test_json_to_a_full_standard_output_names_it(tmp_path):
    """`washout simulate --json > /dev/full` said only '[Errno 28] No space left on device'."""
    import subprocess
    import sys

    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "washout", "simulate", "--scenario", "step",
                               "--json"], stdout=full, stderr=subprocess.PIPE, text=True,
                              cwd=tmp_path, check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("washout: error: No space left on device: standard output")


def test_the_cli_starts_without_the_heavy_modules():
    """``washout --help`` (what every command's start costs) loads neither scipy.signal,
    matplotlib, numba nor scipy.optimize: each costs the start 0.3-1 s (scipy.signal at the top
    of washout.telemetry took it from 0.25 to 1.2 s)."""
    probe = textwrap.dedent("""
        import sys
        from washout import cli
        sys.argv = ["washout", "--help"]
        try:
            cli.console_main()
        except SystemExit:
            pass
        print([m for m in ("scipy.signal", "matplotlib", "numba", "scipy.optimize")
               if m in sys.modules], file=sys.stderr)
    """)
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                       check=True)
    assert r.stderr.strip().splitlines()[-1] == "[]", r.stderr
