"""Fitness evaluations per second, the optimizer's hot path (prints a table; not a test).

On a 60 s trajectory at 100 Hz (the ``paper`` scenario) with the ``research`` platform:

- one candidate at a time (``evaluate_batch`` on a (1, d) array, repeated);
- a population of 100 at once (``evaluate_batch`` on (100, d)), for several chunk sizes (the
  candidates run one after the other through ``washout.pipeline.evaluate`` whatever the
  chunk: it only groups the calls);
- and with ``workers=2`` processes through ``washout.optimize.evaluate_population``.

Run: ``python benchmarks/bench_fitness.py [--population 100] [--repeat 3] [--rate HZ]``.
Compare the ratios printed in one run: the machine's load moves absolute figures. To compare
two versions, run it alternately from two work trees (``git worktree add /tmp/old REV``, then
``PYTHONPATH=/tmp/old/src python benchmarks/bench_fitness.py`` and the same from this tree).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time

import numpy as np

from washout.fitness import FitnessProblem
from washout.optimize import evaluate_population
from washout.params import ParameterSpace, preset
from washout.platform import platform_preset
from washout.scenarios import scenario


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--population", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profile", action="store_true", help="print where the time goes")
    ap.add_argument("--rate", type=float, default=100.0, help="the scenario's sample rate, Hz "
                    "(bench_tuning.py runs at 25)")
    args = ap.parse_args(argv)
    tr = scenario("paper", rate=args.rate)
    base = preset("improved")
    space = ParameterSpace.default(base)
    prob = FitnessProblem([tr], platform_preset("research"), space=space)
    rng = np.random.default_rng(0)
    X = rng.uniform(space.bounds[:, 0], space.bounds[:, 1], (args.population, len(space.dims)))
    print(f"paper scenario: {tr.n} samples at {tr.rate:g} Hz; {len(space.dims)} parameters; "
          f"population {len(X)}\n")
    print(f"{'mode':44} {'evals/s':>9} {'ms/eval':>9}")

    def timed(label, fn, n):
        best = np.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - t0)
        print(f"{label:44} {n / best:9.1f} {1e3 * best / n:9.2f}")
        return best / n

    k = min(20, len(X))
    single = timed("one candidate at a time", lambda: [prob.evaluate_batch(x[None])
                                                       for x in X[:k]], k)
    for chunk in (1, 4, 8, 16):
        prob.chunk = chunk
        t = timed(f"population at once, chunk {chunk}", lambda: prob.evaluate_batch(X), len(X))
        print(f"{'':44} {'speed-up vs one at a time':>19} {single / t:5.2f}x")
    prob.chunk = 4
    timed("population, 2 worker processes, chunk 4",
          lambda: evaluate_population(prob.evaluate_batch, X, constraints="combined",
                                      vectorized=True, workers=2), len(X))
    if args.profile:
        pr = cProfile.Profile()
        pr.enable()
        prob.evaluate_batch(X)
        pr.disable()
        s = io.StringIO()
        pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(12)
        print(s.getvalue())


if __name__ == "__main__":
    main()
