"""Cost per sample of every cueing family: streaming step, with the platform stages, and batch.

For each preset (classical ``utias`` and ``improved`` as the reference, then ``adaptive``,
``optimal``, ``nonlinear`` and any other registered family) on the same white-noise trajectory
at 1 kHz:

- the streaming step alone (``washout.cueing.stream(params, dt).step``), µs per sample;
- the real-time loop with the platform's safety limiter and inverse kinematics
  (``washout.realtime.MotionPipeline``), µs per sample and as a share of a 1 kHz period;
- batch ``washout.cueing.run`` in samples per second (the design of the filters, Riccati
  solutions and gain schedules included once, as tuning pays them per candidate), and the
  design alone in ms;
- one tuning candidate: ``FitnessProblem.evaluate_params`` of ``--candidates`` parameter sets,
  each dimension of the default tuning space moved by 10 % (seeded), on the ``paper`` scenario
  at 100 Hz (the report's training trajectory: design, batch run, perception, platform
  stages, constraints), ms per set and as a multiple of ``utias``'s: what a tuned row of
  ``washout report`` costs per evaluation. ``--candidates-only`` prints just this column (it
  uses public APIs only, so it also runs against another checkout's ``src``).

Run: ``python benchmarks/bench_families.py [--steps 3000] [--samples 30000] [--repeat 3]
[--families utias,improved,...] [--candidates 20] [--candidates-only]``.
Figures depend on the machine and its load: compare the ratios printed in one run. BLAS
threads are set to 1 (the Riccati solves are 10 x 10: threads only add contention).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import itertools  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from washout import cueing  # noqa: E402
from washout.fitness import FitnessProblem  # noqa: E402
from washout.params import ParameterSpace, all_presets, preset  # noqa: E402
from washout.platform import platform_preset  # noqa: E402
from washout.realtime import MotionPipeline  # noqa: E402
from washout.scenarios import scenario  # noqa: E402


def best(fn, repeat):
    t = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        t = min(t, time.perf_counter() - t0)
    return t


_BUMP = itertools.count(1)


def _fresh(p):
    """The same parameters nudged by 1e-12 relative, so cached designs are not reused."""
    k = 1.0 + 1e-12 * next(_BUMP)
    if p.family is None:
        tp = p.translational
        return dataclasses.replace(p, translational=dataclasses.replace(
            tp, omega_n=tuple(x * k for x in tp.omega_n)))
    first = dataclasses.fields(p.family)[0].name
    v = getattr(p.family, first)
    bump = tuple(x * k for x in v) if isinstance(v, tuple) else v * k
    return dataclasses.replace(p, family=dataclasses.replace(p.family, **{first: bump}))


def candidate_ms(problem, p, n):
    """ms per evaluation of ``n`` fresh parameter sets near ``p`` (every dimension of the
    default space times 1 + 0.1 N(0, 1), seed 0, clipped to its bounds)."""
    for _ in range(3):
        problem.evaluate(p)   # compile / load the kernels, warm the caches
    space = ParameterSpace.default(p)
    rng = np.random.default_rng(0)
    x0 = space.from_params(p)
    sets = [space.to_params(space.clip(x0 * (1 + 0.1 * rng.standard_normal(len(x0)))))
            for _ in range(n)]
    t0 = time.perf_counter()
    problem.evaluate_params(sets)
    return (time.perf_counter() - t0) / n * 1e3


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=3000, help="streaming steps timed")
    ap.add_argument("--samples", type=int, default=30_000, help="batch length")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--families", default="", help="comma list of presets (default: all)")
    ap.add_argument("--candidates", type=int, default=20, help="tuning candidates timed")
    ap.add_argument("--candidates-only", action="store_true",
                    help="time the tuning candidates only")
    args = ap.parse_args(argv)

    rate = 1000.0
    tr = scenario("white-noise", rate=rate, duration=max(args.samples / rate, 10.0))
    tr_b = tr if tr.n == args.samples else type(tr)(tr.t[:args.samples],
                                                    tr.specific_force[:args.samples],
                                                    tr.angular_velocity[:args.samples])
    plat = platform_preset("research")
    f, w = tr.specific_force[:args.steps].tolist(), tr.angular_velocity[:args.steps].tolist()
    names = ["utias", "improved"] + [n for n in all_presets() if preset(n).family is not None]
    if args.families:
        names = args.families.split(",")
    print(f"white noise at {rate:g} Hz; streaming {args.steps} steps, batch {tr_b.n} samples; "
          f"best of {args.repeat}")
    head = ("preset", "stream µs/step", "+ limiter + IK µs/step", "% of 1 kHz",
            "batch samples/s", "design ms", "tuning candidate ms", "× utias")
    problem = FitnessProblem([scenario("paper", rate=100.0)], plat)
    ref = None
    if args.candidates_only:
        cells = []
        for name in names:
            t_c = candidate_ms(problem, preset(name), args.candidates)
            ref = t_c if ref is None else ref
            cells.append(f"{name} {t_c:.1f} ms ({t_c / ref:.1f}x)")
        print("tuning candidate, paper at 100 Hz: " + " | ".join(cells))
        return
    print(" | ".join(head))
    for name in names:
        p = preset(name)
        cueing.run(p, tr_b)  # warm caches and any compiled kernel

        def stream_only(p=p):
            s = cueing.stream(p, tr.dt)
            for a, b in zip(f, w, strict=True):
                s.step(a, b)

        def pipeline(p=p):
            loop = MotionPipeline(p, plat, dt=tr.dt)
            for a, b in zip(f, w, strict=True):
                loop.step(a, b)

        t_s = best(stream_only, args.repeat) / args.steps * 1e6
        t_p = best(pipeline, args.repeat) / args.steps * 1e6
        t_b = best(lambda p=p: cueing.run(_fresh(p), tr_b), args.repeat)
        t_d = best(lambda p=p: cueing.stream(_fresh(p), tr.dt), args.repeat) * 1e3
        t_c = candidate_ms(problem, p, args.candidates)
        ref = t_c if ref is None else ref
        print(f"{name} | {t_s:.1f} | {t_p:.1f} | {t_p / 10:.1f} % | {tr_b.n / t_b:.3g} | "
              f"{t_d:.1f} | {t_c:.1f} | {t_c / ref:.1f}")


if __name__ == "__main__":
    main()
