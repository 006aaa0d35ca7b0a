"""Bad input a new user brings (a hostile-user pass over every input path): each gets one
line naming the problem, exit 2, and nothing written is lost; the real-time paths (``stream``,
``run``) survive it with bounded memory and say what they drop."""

import io

import numpy as np
import pytest
from clihelp import one_error, run

from washout.cli import main

REST = "0,0,-9.80665,0,0,0"


# ------------------------------------------------------------------------------------ stream

def test_stream_an_endless_line_is_one_bad_line_in_bounded_memory():
    """``cat /dev/zero | washout stream`` grew one line without end (and copied it at every
    read: quadratic); now a line over MAX_LINE is one bad line, its bytes dropped as they come."""
    from washout.cli import stream

    chunks = [b"fx,fy,fz,wx,wy,wz\n" + REST.encode() + b"\n"]
    chunks += [b"\0" * stream.BLOCK] * 160  # 10 MB without a newline
    chunks += [b"\n" + REST.encode() + b"\n"]
    it = iter(chunks)
    blocks = list(stream._lines(lambda n: next(it, b"")))
    lines = [ln for b in blocks for ln in b]
    assert lines[:2] == ["fx,fy,fz,wx,wy,wz", REST]
    assert lines[2:] == [stream._TOO_LONG, REST]
    assert max(len(ln) for ln in lines) <= stream.MAX_LINE


def test_stream_over_long_line_is_answered_as_bad_input(monkeypatch, capsys):
    text = "fx,fy,fz,wx,wy,wz\n" + REST + "\n" + "9" * 200_000 + "\n" + REST + "\n"
    monkeypatch.setattr("sys.stdin", io.StringIO(text))
    code, out, err = run(capsys, "stream")
    assert code == 0, err
    flags = [ln.rsplit(",", 1)[1] for ln in out.splitlines()[1:]]
    assert flags == ["1", "0", "1"]


def test_stream_over_long_first_line_is_not_a_header(monkeypatch, capsys):
    monkeypatch.setattr("sys.stdin", io.StringIO("\0" * 300_000))
    one_error(capsys, "stream", needles=("first line is longer than 64 kB",))


# ------------------------------------------------------------------------- run: the inputs

def test_run_file_input_lines_are_bounded():
    """``washout run --input /dev/zero`` read one line without end in the loop's own thread (no
    command was ever written); now a line over MAX_LINE is one bad payload."""
    from washout import links

    fh = io.BytesIO(b"a\n" + b"\0" * (3 * links.MAX_LINE) + b"\nb\n\n  \nc")
    assert list(links._bounded_lines(fh)) == [b"a\n", links.TOO_LONG, b"b\n", b"c"]


def test_run_fifo_input_never_blocks_the_loop(tmp_path):
    """A FIFO (or a device) is read by a thread, as standard input: a read waiting for its
    writer used to hold up the clocked loop."""
    import os
    import threading
    import time

    from washout import links

    fifo = tmp_path / "in.fifo"
    os.mkfifo(fifo)
    writer = {}
    t = threading.Thread(target=lambda: writer.setdefault("fh", open(fifo, "wb")))  # noqa: SIM115
    t.start()
    src = links.open_input(str(fifo))
    t.join()
    try:
        polled = []
        p = threading.Thread(target=lambda: polled.append(src.poll(time.monotonic())),
                             daemon=True)
        p.start()
        p.join(10)
        assert not p.is_alive() and polled == [[]]  # nothing written yet: nothing, at once
        writer["fh"].write(b"1,2,3,4,5,6\n")
        writer["fh"].close()
        got = []
        for _ in range(1000):
            got += [d for d, _ in src.poll(time.monotonic())]
            if src.eof:
                break
            src.wait(0.01)
        assert got == [b"1,2,3,4,5,6\n"] and src.eof
    finally:
        writer["fh"].close()  # (first: a reader blocked on it holds the stream's lock)
        src.close()


def test_csv_header_with_text_columns_reads_the_motion_columns():
    """A log's other columns may hold text (a gear, a track name); every line of such a log was
    refused (``run`` stayed parked and said nothing)."""
    from washout.packets.csvline import CsvFormat

    fmt = CsvFormat.from_header(b"t,fx,fy,fz,wx,wy,wz,gear,track\n")
    s = fmt.parse("0.5,1,2,-9.8,0.1,0.2,0.3,N,N\u00fcrburgring\n".encode())
    assert s.f == (1.0, 2.0, -9.8) and s.w == (0.1, 0.2, 0.3) and s.t == 0.5


def test_run_says_when_packets_are_dropped(tmp_path, capsysbinary):
    """The wrong --format dropped every packet silently (the platform stayed parked): now the
    first is named at once and the count is given at the end."""
    f = tmp_path / "log.csv"
    f.write_text("t,fx,fy,fz,wx,wy,wz\n" + "".join(f"{0.02 * k:.2f},0,0,-9.80665,0,0,0\n"
                                                   for k in range(20)))
    assert main(["run", "--input", str(f), "--format", "f1", "--rate", "100", "--speed", "4",
                 "--platform", "diy", "--spin", "0", "--seconds", "0.3"]) == 0
    err = capsysbinary.readouterr().err.decode().strip().splitlines()
    assert err[0].startswith("washout: warning: a packet could not be read as f1 (f1: ")
    assert err[-1] == ("washout: warning: 21 of 21 packets were dropped (parse 21); check "
                       "--format and --fields")
    assert len(err) == 2


# ------------------------------------------------------------------ scenarios and --seed

@pytest.mark.parametrize("argv, needle", [
    (["scenarios", "paper", "--duration", "1e9"], "1e+11 samples, more than 4,000,000"),
    (["simulate", "--scenario", "paper", "--duration", "1e9"], "more than 4,000,000"),
    (["scenarios", "white-noise", "--seed", "-1"], "seed: expected an integer >= 0, got -1"),
])
def test_scenario_size_and_seed_are_checked(capsys, argv, needle):
    """``--duration 1e9`` asked numpy for 745 GiB (an internal error; ``--rate 10000
    --duration 1e5``, not run here, had the kernel's OOM killer end the process); a negative
    seed gave numpy's message naming nothing."""
    one_error(capsys, *argv, needles=(needle,))


def test_scenario_library_refuses_the_same():
    from washout.errors import TrajectoryError
    from washout.scenarios import MAX_SAMPLES, scenario

    with pytest.raises(TrajectoryError, match="more than"):
        scenario("step", rate=100.0, duration=MAX_SAMPLES / 100.0)
    for bad in (-1, 1.5, True, "3"):
        with pytest.raises(TrajectoryError, match="seed"):
            scenario("white-noise", seed=bad)


def test_optimize_negative_seed_names_the_option(tmp_path, capsys):
    one_error(capsys, "optimize", "--scenario", "step", "--seed", "-1",
              "--out", tmp_path / "t.toml", needles=("--seed: expected an integer >= 0",))
    assert not list(tmp_path.iterdir())


# ----------------------------------------------------------------------------- CSV logs

HEADER = "t,fx,fy,fz,wx,wy,wz"


def log(tmp_path, rows, header=HEADER, name="log.csv"):
    path = tmp_path / name
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


def rows(n=20, extra=""):
    return [f"{0.01 * k:.2f},0.{k},0,-9.80665,0,0,0{extra}" for k in range(n)]


def test_a_row_wider_than_the_header_is_refused(tmp_path, capsys):
    """A decimal comma in one value of a comma-separated log (``0,5``) shifted every later
    column of that row by one, silently."""
    r = rows()
    r[7] = "0.07,0,5,0,-9.80665,0,0,0"
    one_error(capsys, "simulate", "--input", log(tmp_path, r), "--platform", "none",
              needles=("log.csv, line 9: the row has 8 fields, more than the header and the "
                       "first row (7)", "decimal comma"))


def test_rows_as_wide_as_the_first_are_read(tmp_path):
    """Trailing empty fields, and a log whose every row has a field the header does not name,
    are consistent: read as before."""
    from washout.telemetry import read_csv

    a = read_csv(log(tmp_path, rows(), name="a.csv"))
    b = read_csv(log(tmp_path, rows(extra=",,"), name="b.csv"))
    c = read_csv(log(tmp_path, rows(extra=",9"), name="c.csv"))
    for tr in (b, c):
        np.testing.assert_array_equal(tr.specific_force, a.specific_force)


def test_an_unclosed_quote_names_its_own_line(tmp_path, capsys):
    """The reader ran on to the end of the file and named the last line."""
    r = rows()
    r[4] = '0.04,"0.4,0,-9.80665,0,0,0'
    one_error(capsys, "simulate", "--input", log(tmp_path, r), "--platform", "none",
              needles=("log.csv, line 6: a quoted field is not closed on its line",))


def test_two_channels_may_not_read_one_column(tmp_path, capsys):
    """``--columns fx=fy`` read the sway column as surge and as sway, silently."""
    one_error(capsys, "simulate", "--input", log(tmp_path, rows()), "--columns", "fx=fy",
              "--platform", "none", needles=("fx and fy both read column 'fy'",))


def test_an_empty_angle_mapping_is_refused(tmp_path):
    """``--angles ' '`` gave {}: missing rate columns were excused and derived from zero
    angles, so the log's rotation read as none."""
    from washout.errors import TrajectoryError
    from washout.telemetry import CsvOptions

    with pytest.raises(TrajectoryError, match="at least one of roll"):
        CsvOptions(angles={})


# ------------------------------------------------------------- parameter and platform files

@pytest.mark.parametrize("option", ["--params", "--platform"])
def test_an_empty_name_is_not_the_current_folder(capsys, option):
    """``--params ''`` said ``.: is a folder``."""
    one_error(capsys, "simulate", "--scenario", "step", option, "",
              needles=("expected a preset name or a .toml file, got an empty string",))


@pytest.mark.parametrize("text", ["", "# all commented out\n", 'name = "mine"\n'])
def test_an_empty_parameter_file_is_not_the_defaults(tmp_path, capsys, text):
    """An empty (or truncated) parameter file ran as the default classical set, silently."""
    path = tmp_path / "p.toml"
    path.write_text(text)
    one_error(capsys, "check", "--params", path, needles=(f"{path}: no parameters in the file",))


def test_neutral_must_clear_the_limiter_margin(tmp_path, capsys):
    """A stroke ending 0.1 mm past neutral loaded, then failed in the limiter with ``margin:
    0.002 m leaves the neutral leg length ... outside the limited stroke`` (no file named, and
    no margin given by the user)."""
    from pathlib import Path

    from washout.platform.limits import DEFAULT_MARGIN

    root = Path(__file__).resolve().parents[1]
    text = (root / "src/washout/data/platforms/research.toml").read_text()
    path = tmp_path / "rig.toml"
    path.write_text(text.replace("leg_max = 1.2376", "leg_max = 1.0377"))
    one_error(capsys, "simulate", "--scenario", "step", "--platform", path,
              needles=(f"{path}: neutral leg length 1.0376 m", "at least 2 mm from each end"))
    assert DEFAULT_MARGIN == 0.002


@pytest.mark.parametrize("scale, unit, word", [(1e3, "ms", "milliseconds"),
                                               (1e6, "us", "microseconds"),
                                               (1e9, "ns", "nanoseconds")])
def test_a_clock_in_ms_us_or_ns_is_named_and_read(tmp_path, capsys, scale, unit, word):
    """A 100 Hz log with its time in microseconds was told to give --time-unit ms (which
    left 10 s steps); us and ns are units now, and the hint names the one that fits."""
    r = [f"{round(0.01 * k * scale)},0.{k % 10},0,-9.80665,0,0,0" for k in range(50)]
    path = log(tmp_path, r)
    one_error(capsys, "simulate", "--input", path, "--platform", "none",
              needles=(f"if the time column is in {word}, give --time-unit {unit}",))
    code, out, err = run(capsys, "simulate", "--input", path, "--platform", "none",
                         "--time-unit", unit, "--json")
    assert code == 0, err
    import json

    tr = json.loads(out)["trajectory"]
    assert tr["samples"] == 50 and tr["rate_hz"] == pytest.approx(100.0)


def test_a_seconds_log_read_in_ms_is_warned(tmp_path, capsys):
    """``--time-unit ms`` on a 100 Hz log in s made a 100 kHz log of 0.5 ms, silently."""
    path = log(tmp_path, rows(50))
    code, out, err = run(capsys, "simulate", "--input", path, "--platform", "none",
                         "--time-unit", "ms")
    assert code == 0
    assert "faster than 10000 Hz; if the time column is in seconds, give --time-unit s" in err


# --------------------------------------------------------------------- network endpoints

def test_udp_output_resolves_once_and_names_a_bad_host():
    """A host that does not resolve raised socket.gaierror ("[Errno -2] Name or service not
    known", no host named) at the first send, inside the loop; an IPv6 address failed with
    "Address family for hostname not supported"; a name was looked up at every tick."""
    import socket

    from washout import links

    with pytest.raises(links.LinkError, match=r"udp://nohost\.invalid:5: cannot resolve "
                                              r"'nohost\.invalid'"):
        links.UdpOutput("nohost.invalid", 5)
    rx = links.UdpInput("127.0.0.1", 0)
    try:
        out = links.UdpOutput("localhost", rx.address[1])
        assert out.target[0] in ("127.0.0.1", "::1")  # an address: no lookup per send
        out.close()
        out = links.UdpOutput("127.0.0.1", rx.address[1])
        out.write(b"hello")
        rx.wait(5)
        assert [d for d, _ in rx.poll(0.0)] == [b"hello"]
        out.close()
    finally:
        rx.close()
    if socket.has_ipv6:
        try:
            links.UdpOutput("::1", 9).close()
        except OSError:  # no IPv6 on this machine
            pass


def test_run_gentle_names_the_option(capsys):
    one_error(capsys, "run", "--input", "-", "--gentle", "0",
              needles=("--gentle: expected a fraction in (0, 1], got 0.0",))


# ------------------------------------------------------------------------------- outputs

@pytest.mark.skipif(not __import__("os").path.exists("/dev/full"), reason="no /dev/full")
def test_a_full_device_is_named(capsys):
    """``--output /dev/full`` said ``[Errno 28] No space left on device`` naming nothing."""
    one_error(capsys, "simulate", "--scenario", "step", "--platform", "none", "--output",
              "/dev/full", needles=("No space left on device: /dev/full",))


# ------------------------------------------------------------------------------- options

def test_simulate_takes_one_input(tmp_path, capsys):
    """``simulate --input a.csv --input b.csv`` read b alone, silently."""
    a = log(tmp_path, rows(), name="a.csv")
    one_error(capsys, "simulate", "--input", a, "--input", a,
              needles=("--input: given twice",))


@pytest.mark.parametrize("command", ["stream", "run"])
def test_loop_rate_below_one_hertz_is_refused(capsys, command):
    """``stream --rate 1e-9`` ran a loop whose step was 30 years."""
    argv = [command, "--rate", "1e-9"] + (["--input", "-"] if command == "run" else [])
    one_error(capsys, *argv, needles=("--rate: expected a rate in [1, 10000] Hz",))


def test_stream_input_folder_is_named(tmp_path, capsys):
    """``stream --input DIR`` said ``[Errno 21] Is a directory`` naming nothing."""
    one_error(capsys, "stream", "--input", tmp_path,
              needles=(f"--input {tmp_path}: cannot read (Is a directory)",))


def test_pareto_algorithm_named_twice(capsys):
    """``--algorithms mofwa,mofwa`` ran it twice and reported two rows of one name."""
    one_error(capsys, "pareto", "--problem", "zdt1", "--algorithms", "mofwa,random,mofwa",
              "--budget", "10", "--seeds", "1", needles=("'mofwa' is named twice",))


def test_simulate_reads_a_log_from_stdin(monkeypatch, capsys):
    """``--input -`` said ``No such file or directory: -``; errors name stdin."""
    import json

    text = HEADER + "\n" + "\n".join(rows(30)) + "\n"
    monkeypatch.setattr("sys.stdin", io.StringIO(text))
    code, out, err = run(capsys, "simulate", "--input", "-", "--platform", "none", "--json")
    assert code == 0, err
    assert json.loads(out)["trajectory"]["samples"] == 30
    monkeypatch.setattr("sys.stdin", io.StringIO(text.replace("0.7,", "nan,")))
    one_error(capsys, "simulate", "--input", "-", "--platform", "none",
              needles=("stdin, line 9, column 'fx': value is not finite",))


def test_stream_says_when_lines_cannot_be_used(monkeypatch, capsys):
    """Data in another delimiter than the header's made every line bad input, said nowhere
    but in the input_ok column."""
    text = "fx,fy,fz,wx,wy,wz\n" + REST + "\n" + "0;0;-9.8;0;0;0\n" * 3 + REST + "\n"
    monkeypatch.setattr("sys.stdin", io.StringIO(text))
    code, out, err = run(capsys, "stream")
    assert code == 0
    assert err.splitlines() == [
        "washout: warning: sample 2 ('0;0;-9.8;0;0;0') could not be used (not 6 numbers, NaN, "
        "or beyond the limits): held, then rest; later ones are flagged input_ok = 0",
        "washout: warning: 3 of 5 samples could not be used (input_ok = 0)"]
    assert [ln[-1] for ln in out.splitlines()[1:]] == ["1", "0", "0", "0", "1"]


def test_logs_of_one_name_keep_apart(tmp_path):
    """``lap1/log.csv`` and ``lap2/log.csv`` were both 'log': results keyed by name (optimize's
    validation scores, the report's tables) kept one of them, silently."""
    import argparse

    from washout.cli import _common

    paths = []
    for k, lap in enumerate(("lap1", "lap2")):
        (tmp_path / lap).mkdir()
        paths.append(str(log(tmp_path / lap, rows(10 + k))))
    args = argparse.Namespace(scenario=None, input=paths, columns=None, accel_unit="m/s2",
                              rate_unit="rad/s", gravity_included=True, angles=None,
                              angle_unit="rad", rate=100.0, time_unit="s", seed=None,
                              fill_missing=False)
    a, b = _common.load_trajectories(args)
    assert (a.name, b.name) == tuple(paths) and (a.n, b.n) == (10, 11)
    args.input = [paths[0]]
    assert _common.load_trajectories(args)[0].name == "log"  # a name alone is kept


@pytest.mark.parametrize("second, needle", [
    # a row of units is read (and checked against the flags); a second row of names is not
    ("time,surge,sway,heave,p,q,r", "got 'time': a second header row (of units?)"),
    ("2024-01-01T12:00:00.00,0,0,-9.8,0,0,0", "a date or clock time? give the time in seconds"),
    ("12:00:00.01,0,0,-9.8,0,0,0", "a date or clock time?"),
])
def test_what_a_non_number_probably_is(tmp_path, capsys, second, needle):
    """A row of units under the header and a time column of dates are common in exported
    logs; the message said only 'expected a number'."""
    path = log(tmp_path, [second] + rows(5))
    one_error(capsys, "simulate", "--input", path, needles=("log.csv, line 2, column 't'",
                                                            needle))


@pytest.mark.parametrize("family", ["optimal", "nonlinear"])
@pytest.mark.parametrize("key, value", [("position", 1e-308), ("acceleration", 1e308),
                                        ("rate_error", 1e-12), ("bandwidth", 1e300)])
def test_lq_scales_are_bounded(tmp_path, capsys, family, key, value):
    """Bryson scales of 1e-308 or 1e308 (a fuzzed file) ended in numpy's 'array must not
    contain infs or NaNs', a LinAlgError or an internal OverflowError."""
    from washout.params import preset

    p = preset(family)
    text = p.to_toml_string()
    data = p.to_dict()
    old = data[family][key]
    new = value if key == "bandwidth" else [value] * 3
    path = tmp_path / "p.toml"
    import tomli_w

    data[family][key] = new
    path.write_text(tomli_w.dumps(data))
    assert text != path.read_text() and old != new
    one_error(capsys, "check", "--params", path, needles=(f"{family}.{key}: expected",
                                                          "Bryson scale"))


@pytest.mark.parametrize("key, value", [("force_error", 1e-300), ("position_range", 1e300),
                                        ("gain_min", 1e-300)])
def test_adaptive_scales_are_bounded(tmp_path, capsys, key, value):
    """An error scale or range of 1e-300 divided by zero in the adaptive law, 1e300
    overflowed: internal errors."""
    import tomli_w

    from washout.params import preset

    data = preset("adaptive").to_dict()
    data["adaptive"][key] = value if key == "gain_min" else [value] * 3
    path = tmp_path / "p.toml"
    path.write_text(tomli_w.dumps(data))
    one_error(capsys, "simulate", "--scenario", "braking", "--params", path,
              needles=(f"adaptive.{key}: expected",))


@pytest.mark.parametrize("family", ["optimal", "nonlinear", "mpc"])
@pytest.mark.parametrize("flag", [["--fuzzy"], ["--translational-order", "3"],
                                  ["--rotational-order", "2"]])
def test_classical_flags_on_other_families_are_refused(capsys, family, flag):
    """``--params optimal --fuzzy`` (or a filter order) changed nothing, silently: the LQ and
    MPC families do not use the classical channels."""
    one_error(capsys, "check", "--params", family, *flag,
              needles=(f"the {family} family does not use the classical channels",))


def test_classical_flags_still_act_on_the_adaptive_family(capsys):
    code, out, err = run(capsys, "check", "--params", "adaptive", "--rotational-order", "2",
                         "--json")
    assert code == 0, err


def test_replay_default_datagrams_are_what_run_reads_by_default():
    # replay's csv datagrams used to carry t,seq first while run reads fx..wz by default, so
    # the two with their defaults dropped every packet (or read t as fx)
    import socket

    from washout.packets import get_format

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        s.settimeout(5.0)
        port = s.getsockname()[1]
        code = main(["replay", "--scenario", "step", "--rate", "20", "--speed", "100",
                     "--to", f"udp://127.0.0.1:{port}"])
        assert code == 0
        datagram = s.recv(65535)
    sample = get_format("csv").parse(datagram)
    assert len(sample.f) == 3 and abs(sample.f[2] + 9.80665) < 0.5  # fz at rest, not a time


@pytest.mark.parametrize("entry, needle", [
    ("step = 1e-300", "mpc.step"), ("horizon = 1e8", "mpc.horizon"),
    ("position_limit = [1e-300, 1, 1]", "mpc.position_limit"),
    ("tilt_rate_limit = [1e-300, 0.1]", "mpc.tilt_rate_limit"),
    ("blocks = 100000", "mpc.blocks"), ("penalty_position = [1e300, 1, 1]", "mpc.penalty"),
    ("tolerance = 1e-300", "mpc.tolerance")])
def test_mpc_section_out_of_range_is_one_line(tmp_path, capsys, entry, needle):
    # each of these overflowed, asked for tens of GiB or made OSQP's KKT matrix singular
    path = tmp_path / "m.toml"
    path.write_text(f"[mpc]\n{entry}\n")
    code = main(["simulate", "--scenario", "step", "--params", str(path), "--json"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert needle in err and "Traceback" not in err


@pytest.mark.skipif(not hasattr(__import__("os"), "mkfifo"), reason="no named pipes")
def test_a_log_from_a_named_pipe_is_read_once(tmp_path):
    """`simulate --input FIFO` hung for ever: after reading the log, the reader opened the path
    a second time to look for a `# name:` comment, and a FIFO whose writer has gone blocks."""
    import os
    import threading

    from washout.telemetry import read_csv

    fifo = tmp_path / "lap.fifo"
    os.mkfifo(fifo)
    text = "# name: lap 7\nt,fx,fy,fz,wx,wy,wz\n" + "\n".join(rows(20)) + "\n"
    writer = threading.Thread(target=lambda: fifo.write_text(text), daemon=True)
    writer.start()
    got = []
    reader = threading.Thread(target=lambda: got.append(read_csv(fifo)), daemon=True)
    reader.start()
    reader.join(60)  # a guard against the hang, not a timing assertion
    if reader.is_alive():  # unblock the second open, so that the test run can end
        with open(fifo, "w"):
            pass
        reader.join(10)
        pytest.fail("read_csv of a named pipe did not return")
    assert got[0].n == 20 and got[0].name == "lap 7"


@pytest.mark.skipif(not hasattr(__import__("os"), "mkfifo"), reason="no named pipes")
@pytest.mark.parametrize("second", ["--input", "--validate"])
def test_a_named_pipe_given_twice_is_refused_before_reading(tmp_path, capsys, second):
    """Its second read would wait for ever for a writer that has gone."""
    import os

    fifo = tmp_path / "lap.fifo"
    os.mkfifo(fifo)  # nobody writes: reading it at all would hang the test
    out = tmp_path / "t.toml"
    one_error(capsys, "optimize", "--input", str(fifo), second, str(fifo), "--budget", "5",
              "--out", str(out), needles=("a named pipe or device can be read once",))
