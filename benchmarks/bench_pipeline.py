"""Issue 8's target table, every figure taken in one run (prints a table; ``--json``: one object).

- ``batch_vs_sosfilt``: the batch pipeline (``washout.pipeline.simulate``: washout, limiter,
  envelope, IK, perception, metrics, fitness) on white noise at 1 kHz against plain
  ``scipy.signal.sosfilt`` over the same sections (one call per filter); also without the
  envelope stage (``ratio_no_envelope``);
- ``python_control_vs_batch``: python-control's ``forced_response`` over the same linear
  channels against that batch (skipped without python-control);
- ``fitness``: evaluations per second on the paper scenario (one candidate at a time, as
  ``optimize`` runs them) and the ratio to its own floor, ``sosfilt`` over the sections one
  evaluation filters; ``kernel_ms``: the fused kernel alone (``kernels.FitnessKernel.sums``,
  the candidate's filter design and its one compiled call) against the same floor;
- ``streaming_step``: :class:`washout.kernels.CompiledStep` per sample (washout, limiter, IK);
- ``memory``: peak resident memory of ``washout simulate`` over white noise at 1 kHz, with and
  without ``--output``, each in its own subprocess (``resource.getrusage``);
- ``cost_per_sample``: ``simulate`` at 1 min, 10 min and 1 h at 1 kHz (the same 60 s of white
  noise repeated, so only the length changes), and max / min;
- ``import_s``, ``compile``, ``cli_start_s`` (wall time of subprocesses): import time of
  ``washout``, first-call compile time of the kernels in a fresh numba cache against a second
  process that loads it, and ``washout --version`` once the cache is warm.

Run: ``python benchmarks/bench_pipeline.py [--json] [--quick]``. In-process figures are CPU
time of the benchmark process and ratios come from alternated runs; the machine's load still
moves absolute figures, so compare the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy import signal

from washout import cueing, pipeline

try:
    from washout import kernels
except ImportError:  # numba missing: the pure path only
    kernels = None
from washout.fitness import FitnessProblem, FitnessWeights
from washout.params import ParameterSpace, preset
from washout.perception import VestibularModel
from washout.platform import platform_preset
from washout.scenarios import scenario
from washout.trajectory import Trajectory

PY = sys.executable


#: In-process figures are CPU time of this process (``time.process_time``): on a machine shared
#: by other jobs, wall time mostly measures their load.
clock = time.process_time


def best(fn, repeat: int) -> float:
    t = np.inf
    for _ in range(repeat):
        t0 = clock()
        fn()
        t = min(t, clock() - t0)
    return t


def paired(fn_a, fn_b, repeat: int) -> tuple[float, float]:
    """Best times of ``fn_a`` and ``fn_b`` run alternately, so that a ratio of the two sees
    the same load (a shared machine's load moves by several times within seconds)."""
    ta = tb = np.inf
    for _ in range(repeat):
        t0 = clock()
        fn_a()
        t1 = clock()
        fn_b()
        t2 = clock()
        ta, tb = min(ta, t1 - t0), min(tb, t2 - t1)
    return ta, tb


def cueing_filters(params, dt):
    b = cueing.FilterBank.design(params, dt)
    return [*b.trans_acc, *b.trans_pos, *b.tilt_lp, *b.rot_rate, *b.rot_ang]


def floor_fn(filters, n: int):
    """Plain ``sosfilt``, one call per filter, over n samples: the floor."""
    x = np.random.default_rng(0).standard_normal(n)
    sos = [np.array(f.sos) for f in filters]
    return lambda: [signal.sosfilt(s, x) for s in sos]


def bench_batch(name, tr, plat, repeat):
    p = preset(name)
    w = FitnessWeights()
    out = {}

    def run():
        out["o"] = pipeline.simulate(p, tr, platform=plat, weights=w, keep=False,
                                     compiled=True)[0]

    def run_off():
        pipeline.simulate(p, tr, platform=plat, weights=w, keep=False, compiled=True,
                          envelope=False)

    run()
    run_off()
    model = VestibularModel(tr.dt)
    # what the batch filters: the cueing, the vehicle's and the commanded motion's perception,
    # and the limited motion's where the limiter acted
    n_perc = 3 if out["o"].limiter_acted or out["o"].envelope_acted else 2
    filters = cueing_filters(p, tr.dt) + list(model.filters) * n_perc
    t_batch, t_floor = paired(run, floor_fn(filters, tr.n), repeat)
    t_off, t_floor_off = paired(run_off, floor_fn(filters, tr.n), repeat)
    row = {"params": name, "samples": tr.n, "sections": sum(f.n_sections for f in filters),
           "limiter_acted": out["o"].limiter_acted, "envelope_acted": out["o"].envelope_acted,
           "batch_s": t_batch, "floor_s": t_floor,
           "ratio": t_batch / t_floor,
           "batch_no_envelope_s": t_off, "ratio_no_envelope": t_off / t_floor_off}
    try:
        import control
    except ImportError:
        row["python_control_s"] = None
        return row
    x = np.random.default_rng(0).standard_normal(tr.n)
    tfs = [control.tf(*signal.sos2tf(f.sos), f.dt) for f in filters]
    t_pc = best(lambda: [control.forced_response(s, T=tr.t, U=x) for s in tfs], 1)
    row["python_control_s"] = t_pc
    row["python_control_ratio"] = t_pc / t_batch
    return row


def bench_fitness(repeat, k=60):
    tr = scenario("paper")
    base = preset("improved")
    space = ParameterSpace.default(base)
    plat = platform_preset("research")
    prob = FitnessProblem([tr], plat, space=space)
    rng = np.random.default_rng(0)
    X = rng.uniform(space.bounds[:, 0], space.bounds[:, 1], (k, len(space.dims)))
    prob.evaluate_batch(X[:2])  # compile
    filters = cueing_filters(base, tr.dt) + list(VestibularModel(tr.dt).filters)
    floor = floor_fn(filters, tr.n)
    t, t_floor = paired(lambda: [prob.evaluate_batch(x[None]) for x in X],
                        lambda: [floor() for _ in range(k)], repeat)
    t, t_floor = t / k, t_floor / k
    out = {"samples": tr.n, "evals_per_s": 1.0 / t, "ms_per_eval": 1e3 * t,
           "floor_ms": 1e3 * t_floor, "ratio_to_floor": t / t_floor,
           "sections": sum(f.n_sections for f in filters)}
    # the fused kernel's own time (kernels.FitnessKernel.sums: the candidate's filter design
    # and the one compiled call), parameter sets made beforehand, against the same floor
    fk = (pipeline._fused(prob._prepared[0], plat, kernels)
          if kernels is not None and hasattr(pipeline, "_fused") else None)
    if fk is not None:
        P = [space.to_params(x) for x in X]
        t_k, t_floor = paired(lambda: [fk.sums(p) for p in P],
                              lambda: [floor() for _ in range(k)], repeat)
        out.update(kernel_ms=1e3 * t_k / k, kernel_ratio_to_floor=t_k / t_floor)
        out["breakdown_ms"] = fitness_breakdown(fk, P, repeat)
    return out


def fitness_breakdown(fk, P, repeat) -> dict:
    """Where one evaluation's kernel time goes: each chunk kernel of the fused pass
    (``kernels._fitness_pass``) run alone on the work arrays a full pass left (ms per
    candidate, best of ``repeat``); ``ik_and_copies`` is the rest of the fused kernel (the
    joint pose, the leg lengths and the gathering of the felt motion)."""
    from washout import _judgekernel

    def best(fn):
        t = np.inf
        for _ in range(repeat):
            t0 = clock()
            fn()
            t = min(t, clock() - t0)
        return 1e3 * t / len(P)

    w = fk._work
    pose, ff, fw, X, q, L, rot = w[0], w[4], w[5], w[6], w[7], w[8], w[9]
    arrays = [kernels._washout_arrays(p, fk.dt) for p in P]

    def cueing():
        for coef, idx, pf, fz in arrays:
            kernels._cueing_into(pf, idx, coef, fz, fk.f, fk.vr, np.zeros((coef.shape[0], 2)),
                                 np.zeros(kernels._C_EXTRA), *w[:4], ff, fw, rot)

    def util():
        for _ in P:
            kernels._util_update(q, L, np.zeros((2, 6)), np.zeros((2, 6)), 0, fk.dt, fk.lim,
                                 fk.exc, fk.vel, fk.acc, np.zeros((6, 6)), np.array([np.inf]),
                                 np.zeros(2, dtype=np.int64), False)

    def perception():
        for _ in P:
            kernels._bank_columns(X, fk.pc, fk.pidx, np.zeros((fk.pc.shape[0], 2)), fk._Y)

    def judge():
        for _ in P:
            j = _judgekernel.new_state()
            kernels._fitness_chunk(fk.ref, fk.ref_felt, fk._Y, pose, fk.rest, fk.width, fk.dt,
                                   j["f_a0"], j["f_b0"], j["f_s"], j["f_first"], j["f_last"],
                                   j["f_prev"], 0)

    fk.sums(P[0])
    out = {"design": best(lambda: [kernels._washout_arrays(p, fk.dt) for p in P]),
           "cueing": best(cueing), "utilisation": best(util), "perception": best(perception),
           "fitness_sums": best(judge)}
    total = best(lambda: [fk.sums(p) for p in P])
    out["ik_and_copies"] = max(total - sum(out.values()), 0.0)
    out["kernel_total"] = total
    return out


def bench_step(steps=20_000):
    try:
        from washout import kernels
    except ImportError:
        return None
    if not hasattr(kernels, "CompiledStep"):
        return None
    tr = scenario("white-noise", rate=1000.0, duration=max(30.0, steps / 1000.0))
    F, W = tr.specific_force.tolist(), tr.angular_velocity.tolist()
    out = {}
    for name in ("utias", "improved"):
        s = kernels.CompiledStep(preset(name), platform_preset("research"), 0.001)
        s.step(F[0], W[0])
        step = s.step
        t0 = clock()
        for i in range(steps):
            step(F[i], W[i])
        out[name] = 1e6 * (clock() - t0) / steps
    return {"us_per_sample": out}


_RSS = ("import resource, subprocess, sys, time; t0 = time.perf_counter(); "
        "r = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL); "
        "print(time.perf_counter() - t0, r.returncode, "
        "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")


def peak_memory(duration: float) -> dict:
    out = {}
    with tempfile.TemporaryDirectory() as d:
        base = [PY, "-m", "washout", "simulate", "--scenario", "white-noise", "--rate", "1000",
                "--duration", str(duration), "--json"]
        for label, extra in (("json", []), ("output", ["--output", os.path.join(d, "s.csv")])):
            r = subprocess.run([PY, "-c", _RSS, *base, *extra], capture_output=True, text=True,
                               check=True)
            wall, code, kb = r.stdout.split()
            out[label] = {"peak_mb": int(kb) / 1024, "wall_s": float(wall), "exit": int(code)}
    out["duration_s"] = duration
    return out


def cost_per_sample(lengths, repeat) -> dict:
    plat = platform_preset("research")
    p = preset("improved")
    w = FitnessWeights()
    rows = {}
    # the same motion at every length: the 60 s white-noise record (at rest at both ends)
    # repeated, so the limiter's share of the work is the same and only the length changes
    base = scenario("white-noise", rate=1000.0, duration=60.0)
    n0 = base.n - 1
    for dur in lengths:
        reps = int(round(dur / 60.0))
        n = reps * n0 + 1
        idx = np.arange(n) % n0
        tr = Trajectory(np.arange(n) / 1000.0, base.specific_force[idx],
                        base.angular_velocity[idx], name=f"white-noise x{reps}")
        del idx
        pipeline.simulate(p, tr.segment(0, 200), platform=plat, weights=w, keep=False,
                          compiled=True)
        t = best(lambda tr=tr: pipeline.simulate(p, tr, platform=plat, weights=w, keep=False,
                                                 compiled=True),
                 repeat if dur <= 600 else 2)
        rows[f"{dur:g}"] = 1e6 * t / tr.n
        del tr
    vals = list(rows.values())
    return {"us_per_sample": rows, "max_over_min": max(vals) / min(vals)}


def _wall(cmd, env=None, repeat=3) -> float:
    """Best wall time of a subprocess (what a user waits for)."""
    t = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, env=env)
        t = min(t, time.perf_counter() - t0)
    return t


def startup() -> dict:
    t_py = _wall([PY, "-c", "pass"])
    t_imp = _wall([PY, "-c", "import washout"])
    t_sim = _wall([PY, "-c", "import washout.simulation"])
    t_cli = _wall([PY, "-m", "washout", "--version"])
    t_cli_sim = _wall([PY, "-m", "washout", "simulate", "--scenario", "step", "--json"])
    probe = ("import time; t0 = time.perf_counter(); from washout import pipeline; "
             "from washout.fitness import FitnessWeights; from washout.params import preset; "
             "from washout.platform import platform_preset; "
             "from washout.scenarios import scenario; tr = scenario('step'); "
             "t1 = time.perf_counter(); pipeline.simulate(preset('improved'), tr, "
             "platform=platform_preset('research'), weights=FitnessWeights(), keep=False, "
             "compiled=True); "
             "print(time.perf_counter() - t1)")
    with tempfile.TemporaryDirectory() as d:
        env = {**os.environ, "NUMBA_CACHE_DIR": d}
        first = float(subprocess.run([PY, "-c", probe], env=env, capture_output=True, text=True,
                                     check=True).stdout)
        cached = float(subprocess.run([PY, "-c", probe], env=env, capture_output=True,
                                      text=True, check=True).stdout)
    return {"python_s": t_py, "import_s": t_imp - t_py, "import_simulation_s": t_sim - t_py,
            "cli_start_s": t_cli, "cli_simulate_step_s": t_cli_sim,
            "compile": {"first_call_fresh_cache_s": first, "first_call_cached_s": cached}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--samples", type=int, default=60_000, help="batch length at 1 kHz")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true",
                    help="memory at 10 min, cost per sample at 1 and 10 min only")
    args = ap.parse_args(argv)
    tr = scenario("white-noise", rate=1000.0, duration=max(60.0, args.samples / 1000.0))
    tr = tr.segment(0, args.samples)
    plat = platform_preset("research")
    res = {"load_average": os.getloadavg()}
    res["batch"] = [bench_batch(name, tr, plat, args.repeat) for name in ("utias", "improved")]
    res["fitness"] = bench_fitness(args.repeat)
    res["streaming_step"] = bench_step()
    lengths = (60.0, 600.0) if args.quick else (60.0, 600.0, 3600.0)
    res["cost_per_sample"] = cost_per_sample(lengths, args.repeat)
    res["memory"] = peak_memory(600.0 if args.quick else 3600.0)
    res.update(startup())
    res["load_average_end"] = os.getloadavg()
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(f"load average {res['load_average'][0]:.1f} at start, "
          f"{res['load_average_end'][0]:.1f} at the end\n")
    print(f"{'figure':58} {'value':>14} target")
    for b in res["batch"]:
        label = f"batch pipeline / sosfilt, {b['params']} ({b['sections']} sections)"
        print(f"{label:58} {b['ratio']:13.2f}x <= 3x")
        print(f"{'  the same without the envelope stage':58} {b['ratio_no_envelope']:13.2f}x")
        if b.get("python_control_s") is not None:
            print(f"{'python-control forced_response / batch, ' + b['params']:58} "
                  f"{b['python_control_ratio']:13.0f}x >= 200x")
    f = res["fitness"]
    print(f"{'fitness evaluations/s, paper scenario, one core':58} {f['evals_per_s']:14.0f} "
          ">= 1000")
    print(f"{'fitness evaluation / its sosfilt floor':58} {f['ratio_to_floor']:13.2f}x <= 5x")
    if "kernel_ms" in f:
        print(f"{'  fused kernel alone (FitnessKernel.sums), ms':58} {f['kernel_ms']:14.3f}")
        print(f"{'  fused kernel / the sosfilt floor':58} {f['kernel_ratio_to_floor']:13.2f}x")
        parts = (f"{k} {v:.3f}" for k, v in f["breakdown_ms"].items() if k != "kernel_total")
        print(f"  of which, ms: {', '.join(parts)}")
        print(f"{'  Python around the kernel, ms':58} {f['ms_per_eval'] - f['kernel_ms']:14.3f}")
    if res["streaming_step"]:
        for k, v in res["streaming_step"]["us_per_sample"].items():
            print(f"{'streaming step with limiter and IK, ' + k:58} {v:11.2f} us <= 10 us")
    m = res["memory"]
    for key in ("json", "output"):
        label = f"peak memory, simulate {m['duration_s']:g} s at 1 kHz, --{key}"
        print(f"{label:58} {m[key]['peak_mb']:11.0f} MB <= 1 GB")
    c = res["cost_per_sample"]
    for k, v in c["us_per_sample"].items():
        label = f"cost per sample, {k} s at 1 kHz"
        print(f"{label:58} {v:11.2f} us")
    print(f"{'  max / min':58} {c['max_over_min']:13.2f}x <= 1.2x")
    print(f"{'import washout':58} {res['import_s']:12.3f} s")
    print(f"{'import washout.simulation':58} {res['import_simulation_s']:12.3f} s")
    print(f"{'first call, fresh numba cache (compile)':58} "
          f"{res['compile']['first_call_fresh_cache_s']:12.2f} s")
    print(f"{'first call, cached':58} {res['compile']['first_call_cached_s']:12.2f} s")
    print(f"{'CLI start (washout --version), warm':58} {res['cli_start_s']:12.3f} s < 1 s")
    print(f"{'washout simulate --scenario step --json, warm':58} "
          f"{res['cli_simulate_step_s']:12.3f} s")


if __name__ == "__main__":
    main()
