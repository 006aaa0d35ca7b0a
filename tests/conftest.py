"""Test-wide settings.

Hypothesis draws its examples from a fixed seed (``derandomize``), so that a CI run is
reproducible and cannot fail on an example no earlier run drew; set
``HYPOTHESIS_PROFILE=explore`` to draw fresh random examples when hunting for bugs (the
examples it finds belong in the tests as regressions).
"""

import os

# One BLAS thread per process, as the benchmarks run (set before numpy is first imported, which
# is after this file: the test modules import it): the tests' matrices are small, and on this
# suite's machines (two cores, two xdist workers, process pools one per CPU) OpenBLAS's own
# threads only oversubscribe the cores. Measured on 2 cores: a 300 x 300 matmul 22 ms with
# the default threads, 1.7 ms with one; the tuning tests' CPU time halves. An explicit
# setting in the environment wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from hypothesis import settings  # noqa: E402

settings.register_profile("ci", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
