"""Multi-objective optimisation: S-MOFWA, test problems, metrics and comparisons.

This package only knows vectors, objective values and constraint values, nothing about washout.

* :func:`minimize_multi` and the ask/tell :class:`MOFireworks` (S-MOFWA, see
  :mod:`washout.optimize.multi.mofwa`), returning a :class:`MultiResult`.
* :mod:`~washout.optimize.multi.problems`: the paper's eq. (16) and MOP7 (eq. 17), ZDT1-3, DTLZ2,
  with reference fronts.
* :mod:`~washout.optimize.multi.metrics`: normalised hypervolume, IGD+, spacing, spread.
* :func:`compare`: several algorithms over several seeds (NSGA-II and MOPSO-CD from pymoo,
  SMPSO and OMOPSO from jMetalPy: the optional ``compare`` extra).
"""

from washout.optimize.constraints import total_violation
from washout.optimize.multi._pareto import constrained_dominates, constrained_rank, dominates
from washout.optimize.multi.compare import ALGORITHMS, compare, run_algorithm
from washout.optimize.multi.metrics import (
    evaluate_front,
    hypervolume,
    igd_plus,
    normalise,
    spacing,
    spread,
)
from washout.optimize.multi.mofwa import (
    DEFAULT_OPTIONS,
    MOFireworks,
    MultiResult,
    minimize_multi,
)
from washout.optimize.multi.problems import PROBLEMS, Problem, get_problem

__all__ = [
    "ALGORITHMS",
    "DEFAULT_OPTIONS",
    "MOFireworks",
    "MultiResult",
    "PROBLEMS",
    "Problem",
    "compare",
    "constrained_dominates",
    "constrained_rank",
    "dominates",
    "evaluate_front",
    "get_problem",
    "hypervolume",
    "igd_plus",
    "minimize_multi",
    "normalise",
    "run_algorithm",
    "spacing",
    "spread",
    "total_violation",
]
