"""`washout stream`: the real-time loop on a pipe, safe against bad lines."""

import io
import math

import numpy as np
import pytest

from washout import envelope
from washout.cli import main
from washout.params import preset
from washout.platform import platform_preset
from washout.realtime import MotionPipeline
from washout.scenarios import scenario


def _run(monkeypatch, capsys, text, *argv):
    monkeypatch.setattr("sys.stdin", io.StringIO(text))
    code = main(["stream", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_stream_equals_the_pipeline_and_survives_bad_lines(monkeypatch, capsys):
    tr = scenario("lane-change", rate=100.0)  # the envelope acts on 16 samples (40 at 200 Hz)
    rows = [",".join(repr(float(v)) for v in (*f, *w))
            for f, w in zip(tr.specific_force, tr.angular_velocity, strict=True)]
    bad = {50: "garbage,line", 51: "nan,0,-9.8,0,0,0", 52: ""}
    lines = ["# a comment", "wz,wy,wx,fz,fy,fx"]  # columns in another order
    for k, r in enumerate(rows):
        v = r.split(",")
        lines.append(bad.get(k, ",".join(v[::-1])))
    code, out, err = _run(monkeypatch, capsys, "\n".join(lines) + "\n",
                          "--rate", "100", "--params", "utias")
    assert code == 0, err
    out_lines = out.strip().splitlines()
    assert out_lines[0] == "leg1,leg2,leg3,leg4,leg5,leg6,limited,input_ok"
    data = np.array([[float(x) for x in ln.split(",")] for ln in out_lines[1:]])
    assert len(data) == tr.n - 1  # the empty line is skipped, the two bad ones answered
    assert data[50, 7] == 0 and data[51, 7] == 0 and data[0, 7] == 1
    # the same samples through the library loop, then the batch motion envelope, give the
    # same legs (the envelope acts where the limiter's pull-back would jump the legs)
    loop = MotionPipeline(preset("utias"), platform_preset("research"), 1 / 100,
                          envelope=False)  # the envelope reference applied below
    nan = (math.nan,) * 3
    legs = []
    for k in range(tr.n):
        if k == 52:
            continue
        f, w = (nan, nan) if k in (50, 51) else (tr.specific_force[k], tr.angular_velocity[k])
        legs.append(loop.step(f, w).pose)
    env = envelope.run(platform_preset("research"), 1 / 100, np.array(legs))
    np.testing.assert_allclose(data[:, :6], env.legs, atol=1e-8)
    assert env.limited.any() and np.all(data[env.limited, 6] == 1)


@pytest.mark.parametrize("text, needle", [
    ("", "empty input"),
    ("fx,fy,fz\n0,0,-9.8\n", "missing column(s) wx, wy, wz"),
])
def test_stream_refuses_a_bad_header(monkeypatch, capsys, text, needle):
    code, _, err = _run(monkeypatch, capsys, text)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_stream_needs_a_platform(monkeypatch, capsys):
    code, _, err = _run(monkeypatch, capsys, "fx,fy,fz,wx,wy,wz\n", "--platform", "none")
    assert code == 2 and "platform" in err


def test_stream_survives_bad_bytes_and_checks_hold(tmp_path, capsys):
    f = tmp_path / "in.csv"
    f.write_bytes(b"fx,fy,fz,wx,wy,wz\n0,0,-9.80665,0,0,0\n\xff\xfe,0,0\n0,0,-9.80665,0,0,0\n")
    assert main(["stream", "--input", str(f)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 4 and lines[2].endswith(",0")  # the bad line answered, input_ok 0
    assert main(["stream", "--input", str(f), "--hold", "nan"]) == 2
    assert "--hold" in capsys.readouterr().err
    assert main(["stream", "--input", str(f), "--hold", "inf"]) == 0


def test_stream_reads_its_header_as_simulate_does(tmp_path, capsys):
    f = tmp_path / "in.csv"
    f.write_bytes("\ufeffFX;fy;fz;wx;wy;wz\n0;0;-9.80665;0;0;0\n".encode())
    assert main(["stream", "--input", str(f)]) == 0  # BOM, ';' and case as simulate
    assert len(capsys.readouterr().out.strip().splitlines()) == 2
    f.write_bytes(b"fx,fy,fz,wx,wy,wz,fx\n0,0,-9.80665,0,0,0,0\n")
    assert main(["stream", "--input", str(f)]) == 2
    assert "appears twice" in capsys.readouterr().err


def test_stream_blocks_read_in_bulk_equal_a_step_per_line(tmp_path, capsys):
    """A block of good lines goes through numpy's parser and one compiled call; the text out
    is what a step per line of the library pipeline gives, line for line."""
    tr = scenario("braking", rate=500.0)
    X = np.hstack([tr.specific_force, tr.angular_velocity])[:400]
    f = tmp_path / "in.csv"
    f.write_text("t;fx;fy;fz;wx;wy;wz\n"
                 + "".join(f"{k / 500};" + ";".join(repr(float(v)) for v in x) + "\n"
                           for k, x in enumerate(X)))
    assert main(["stream", "--input", str(f), "--rate", "500", "--output", "pose"]) == 0
    out = capsys.readouterr().out.splitlines()
    loop = MotionPipeline(preset("utias"), platform_preset("research"), 1 / 500, hold_time=0.1)
    want = []
    for x in X:
        r = loop.step(x[:3], x[3:])
        want.append(",".join(["%.9g"] * 6) % r.pose + f",{int(r.limited)},{int(r.input_ok)}")
    assert out[0] == "x,y,z,roll,pitch,yaw,limited,input_ok" and out[1:] == want
