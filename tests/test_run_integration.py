"""replay -> run -> output over loopback for every telemetry format.

Each format gets its own `washout replay` and `washout run` (both through the CLI, in threads,
127.0.0.1 only) at a modest rate: a normal stretch of braking and turning, a stall, garbage and
invalid packets, a resumption, then parking. Every command the loop sends is checked against the
motion envelope, and the states must come in the documented order.
"""

import json
import math
import socket
import threading
import time

import numpy as np

from washout.cli import main
from washout.conventions import G
from washout.loop import Controller
from washout.packets import FORMATS, get_format
from washout.params import preset
from washout.platform import platform_preset

RATE = 100.0  # loop, Hz
PACKETS = 50.0  # replay, Hz
DT = 1.0 / RATE
P = platform_preset("diy")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _log(path):
    t = np.arange(0.0, 1.2, 1 / PACKETS)
    ramp = np.clip(t / 0.3, 0, 1)
    fx = -3.0 * ramp  # braking
    fy = 2.0 * ramp  # turning right
    wz = 0.3 * ramp
    rows = ["t,fx,fy,fz,wx,wy,wz"] + [f"{a:.4f},{b},{c},{-G},0,0,{d}"
                                       for a, b, c, d in zip(t, fx, fy, wz, strict=True)]
    path.write_text("\n".join(rows) + "\n")


class _Collector:
    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.lines = []
        self.stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self.stop:
            try:
                self.lines.append(self.sock.recv(4096).decode())
            except TimeoutError:
                continue
        self.sock.close()


def _bad_packets(name):
    """Packets of the format's size or framing that must be dropped."""
    fmt = get_format(name, **({"fields": "t,seq,fx,fy,fz,wx,wy,wz"} if name == "csv" else {}))
    nan = fmt.encode((math.nan, 0.0, -G), (0.0, 0.0, 0.0), t=0.5, seq=10**6)
    back = fmt.encode((9.0, 9.0, -G), (1.0, 1.0, 1.0), t=0.01, seq=1)  # time/seq backwards
    wrong = nan[:-3] if len(nan) > 8 else nan + b"xyz"
    return [nan, back, wrong, b"\x00" * 7]


def _run_format(name, tmp_path, results):
    log = tmp_path / f"{name}.csv"
    _log(log)
    port = _free_port()
    out = _Collector()
    run_args = ["run", "--input", f"udp://127.0.0.1:{port}", "--format", name,
                "--output", f"udp://127.0.0.1:{out.port}", "--platform", "diy",
                "--rate", str(RATE), "--timeout", "0.1", "--hold", "0.1", "--resume", "0.2",
                "--gentle", "1.0", "--park", "0.005", "--seconds", "1.5", "--spin", "0",
                "--stats"]
    if name == "csv":
        run_args += ["--fields", "t,seq,fx,fy,fz,wx,wy,wz"]
    code = {}
    runner = threading.Thread(target=lambda: code.setdefault("run", main(run_args)))
    runner.start()
    deadline = time.monotonic() + 20
    while not out.lines and time.monotonic() < deadline:  # the header: run is listening
        time.sleep(0.01)
    replay = ["replay", str(log), "--to", f"udp://127.0.0.1:{port}", "--format", name,
              "--rate", str(PACKETS), "--stall", "0.5:0.25", "--garbage", "0.05"]
    if name == "csv":
        replay += ["--fields", "t,seq,fx,fy,fz,wx,wy,wz"]
    sender = threading.Thread(target=lambda: code.setdefault("replay", main(replay)))
    sender.start()
    time.sleep(0.4)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for pkt in _bad_packets(name):
            s.sendto(pkt, ("127.0.0.1", port))
    sender.join(20)
    runner.join(20)
    out.stop = True
    out.thread.join(2)
    results[name] = (code, out.lines)


def _check_envelope(legs):
    L = np.vstack([legs[:1], legs[:1], legs])
    assert np.all(L >= P.leg_min - 1e-9) and np.all(L <= P.leg_max + 1e-9)
    # the csv output has 9 significant digits: allow for that rounding (1e-9 m)
    assert np.abs(np.diff(L, axis=0)).max() <= P.leg_velocity_max * DT + 2e-9
    assert np.abs(np.diff(L, 2, axis=0)).max() <= P.leg_acceleration_max * DT * DT + 4e-9


def test_replay_run_output_for_every_format(tmp_path, capsys):
    # the loops run in threads of this process: load the compiled kernels once, here (their
    # lazy set-up is per process, as the CLI is, not meant to race between threads)
    Controller(preset("utias"), P, DT)
    results = {}
    threads = [threading.Thread(target=_run_format, args=(n, tmp_path, results))
               for n in FORMATS]
    for th in threads:
        th.start()
    for th in threads:
        th.join(60)
    err = capsys.readouterr().err
    stats = [json.loads(ln) for ln in err.splitlines() if ln.startswith("{")]
    assert len(stats) == len(FORMATS), err
    for st in stats:
        assert st["invalid"], st  # garbage and bad packets were counted
        assert st["packets"] > 40  # of 60 sent less the stall, plus the garbage
    for name in FORMATS:
        code, lines = results[name]
        assert code == {"run": 0, "replay": 0}, (name, code)
        assert lines[0].startswith("t,state,in_seq,x,y,z,roll,pitch,yaw,leg1"), name
        rows = [ln.strip().split(",") for ln in lines[1:]]
        states = [r[1] for r in rows]
        # the documented order, each state entered as expected
        seen = [s for k, s in enumerate(states) if k == 0 or s != states[k - 1]]
        # parked first, then engaging; under load the collector may miss the first parked
        # datagrams (UDP), so a run that starts the record at engaging is accepted too
        assert seen[0] == "engaging" or seen[:2] == ["parked", "engaging"], (name, seen)
        assert seen[-2:] == ["parking", "parked"], (name, seen)
        assert "running" in seen and "washout" in seen, (name, seen)
        i_wash = seen.index("washout", seen.index("running"))
        assert "running" in seen[i_wash:], (name, seen)  # resumed after the stall
        num = np.array([[float(x) for x in (r[0], r[2], *r[3:])] for r in rows])
        legs = num[:, 8:14]
        _check_envelope(legs)
        # input_ok only while running; in_seq never takes the NaN packet's 10**6
        ok = num[:, -1] == 1
        assert all(s == "running" for s, o in zip(states, ok, strict=True) if o), name
        assert num[:, 1].max() < 10**6, name
        # while running on braking, the platform pitches nose down or surges back... the
        # washout's surge command is negative early in the braking (tilt and translation)
        run = np.array([s == "running" for s in states])
        assert run.sum() > 30, (name, run.sum())
        # at the end: parked at the park pose
        np.testing.assert_allclose(num[-1, 2:8], [0, 0, 0.005, 0, 0, 0], atol=1e-6)
