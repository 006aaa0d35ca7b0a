"""The paper's fitness (Kong et al., eqs. 6-11) under its constraints (S.t.1-5), for the optimizer.

``J = J_err + J_err_der + J_cor + J_dis`` where, with e = reference - simulated perception
(specific force e_f, angular velocity e_w; paper eq. 7) and T the trajectory's duration:

- ``J_err = (1/T) * integral(k_err_f |e_f|^2 + k_err_w |e_w|^2) dt``                    (eq. 6)
- ``J_err_der = (1/T) * integral(k_der_f |de_f/dt|^2 + k_der_w |de_w/dt|^2) dt``        (eq. 8)
- ``J_cor = k_cor_f (1 - cor_f)^2 + k_cor_w (1 - cor_w)^2``                             (eq. 9)
  where cor_f (cor_w) is the mean Pearson correlation of the excited specific-force (angular
  velocity) axes. The paper's principle 3 says the correlation coefficient should be "small";
  it means large (eq. 9 rewards correlation near 1), and that is what we implement.
- ``J_dis = (1/T) * integral(k_S |S|^2 + k_beta |beta|^2) dt``: platform displacement S and
  Euler angles beta                                                                      (eq. 10)

Dividing the integrals by T (our choice; the paper leaves the weights free) makes the value
comparable across trajectories of different lengths, so several can be summed.

Perception thresholds (our addition, ``FitnessProblem(thresholds=True)``, the default): before
the errors are formed, each perceived signal's deviation from rest passes a dead zone at the
perception threshold of its DOF (:data:`washout.perception.THRESHOLDS`), since motion below
threshold is not felt. Without it the fitness counts the sub-threshold rotation of tilt
coordination as an error and the optimizer learns to switch tilt off, the opposite of why the
tilt-rate limit exists. ``thresholds=False`` gives the paper's plain form. Correlations are
always computed on the raw perceived signals.

Constraints are values g <= 0 (positive = violation amount, relative units):

- ``st1_translational``, ``st2_tilt``, ``st3_rotational``: the Hurwitz conditions of each
  channel's characteristic polynomial (eqs. 12-15, corrected; :mod:`washout.stability`);
- ``st4_excursion``: max over DOF of ``max|pose| / limit - 1`` and over legs of the stroke
  overrun as a fraction of the half-stroke (with a platform);
- ``st5_capacity``: max over DOF of ``max|velocity| / capacity - 1`` and
  ``max|acceleration| / capacity - 1`` (differences of the pose, so Euler rates for the angles),
  and the same for the legs against the actuators' velocity and acceleration limits. Without a
  platform st4 and st5 are -inf (no limit; ``null`` in JSON).

S.t.4 and S.t.5 are read off the utilisation of the commanded motion
(:meth:`washout.platform.UtilisationAccumulator.constraint_values`, velocities and
accelerations by :func:`washout.platform.kinematics.time_derivatives`), so ``feasible`` agrees
with the utilisation ``washout simulate`` prints for the commanded motion. The stages that
produce them are :mod:`washout.pipeline`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from washout import pipeline, stability
from washout.errors import ParameterError
from washout.params import ParameterSpace, WashoutParams
from washout.perception import VestibularModel
from washout.platform import StewartPlatform
from washout.trajectory import Trajectory

CONSTRAINT_NAMES = ("st1_translational", "st2_tilt", "st3_rotational", "st4_excursion",
                    "st5_capacity")
TERM_NAMES = ("err", "err_der", "cor", "dis")


@dataclass(frozen=True)
class FitnessWeights:
    """Weights of the fitness terms (the paper's penalty factors k).

    The defaults make each term dimensionless and of order 1 for a poor cueing: errors are
    measured in units of the perception thresholds of Reid & Nahon 1985 *(check: secondary
    source, parameters.md)*, 0.17 m/s^2 for specific force and 3 deg/s for angular velocity;
    error derivatives in those units per 1/(2 pi) s (a 1 Hz bandwidth); displacement in units
    of 0.25 m and angles of 22 deg (a Moog 6DOF2000E-class excursion, parameters.md (check));
    correlation deficits weighted 10, so a drop from 0.97 to 0.85 costs about 0.2 per group.
    """

    k_err_f: float = 1.0 / 0.17**2
    k_err_w: float = 1.0 / math.radians(3.0) ** 2
    k_der_f: float = 1.0 / (0.17 * 2 * math.pi) ** 2
    k_der_w: float = 1.0 / (math.radians(3.0) * 2 * math.pi) ** 2
    k_cor_f: float = 10.0
    k_cor_w: float = 10.0
    k_S: float = 1.0 / 0.25**2
    k_beta: float = 1.0 / math.radians(22.0) ** 2

    def __post_init__(self):
        for f in fields(self):
            v = float(getattr(self, f.name))
            if not (math.isfinite(v) and v >= 0):
                raise ParameterError(f"fitness weight {f.name}: expected a number >= 0, got {v}")
            object.__setattr__(self, f.name, v)


@dataclass(frozen=True)
class FitnessResult:
    """One evaluation: each term, each constraint, and whether every constraint holds."""

    terms: dict
    total: float
    constraints: dict
    feasible: bool

    def to_dict(self) -> dict:
        return {"fitness": {**self.terms, "total": self.total},
                "constraints": self.constraints, "feasible": self.feasible}


# -- evaluation --------------------------------------------------------------------------------

def _prepare(tr: Trajectory, thresholds: bool) -> pipeline.Reference:
    return pipeline.reference(tr, thresholds)


@dataclass(eq=False)
class FitnessProblem:
    """The washout tuning problem: trajectories, a platform, weights and a parameter space.

    ``evaluate_batch(X)`` is the optimizer's hot path: ``X`` (P, d) -> ``(J (P,), G (P, 5))``
    with the summed fitness over the trajectories and the worst constraint value over them.
    """

    trajectories: list
    platform: StewartPlatform | None = None
    weights: FitnessWeights = field(default_factory=FitnessWeights)
    space: ParameterSpace | None = None
    thresholds: bool = True
    #: Candidates per call of the evaluation loop (they run one after the other through
    #: :func:`washout.pipeline.evaluate`; kept for callers that set it).
    chunk: int = 1

    def __post_init__(self):
        if isinstance(self.trajectories, Trajectory):
            self.trajectories = [self.trajectories]
        self.trajectories = list(self.trajectories)
        if not self.trajectories:
            raise ParameterError("fitness problem: expected at least one trajectory")
        self._prepared = [_prepare(t, self.thresholds) for t in self.trajectories]

    # single parameter sets
    def evaluate(self, params: WashoutParams) -> FitnessResult:
        return self.evaluate_params([params])[0]

    def evaluate_params(self, params_seq) -> list[FitnessResult]:
        terms, cons = self._evaluate_arrays(list(params_seq))
        return [_result(terms[k], cons[k]) for k in range(terms.shape[0])]

    def _evaluate_arrays(self, params_seq: list) -> tuple[np.ndarray, np.ndarray]:
        """Terms (P, 4) and constraint values (P, 5) of a list of parameter sets."""
        if len(params_seq) > self.chunk:
            parts = [self._evaluate_arrays(params_seq[i:i + self.chunk])
                     for i in range(0, len(params_seq), self.chunk)]
            return (np.concatenate([t for t, _ in parts]),
                    np.concatenate([c for _, c in parts]))
        P = len(params_seq)
        terms = np.zeros((P, 4))
        cons = np.full((P, 5), -np.inf)
        cons[:, :3] = [_hurwitz(p) for p in params_seq]
        # An unstable candidate is not simulated (its filters would diverge): its terms are inf
        # and only its Hurwitz violation counts, which is what Deb's rules then compare.
        stable = np.all(cons[:, :3] < 0, axis=1)
        terms[~stable] = np.inf
        cons[~stable, 3:] = 0.0
        idx = np.flatnonzero(stable)
        if idx.size:
            run = [params_seq[i] for i in idx]
            for prep in self._prepared:
                t, c = _evaluate_prepared(run, prep, self.platform, self.weights)
                terms[idx] += t
                cons[idx, 3:] = np.maximum(cons[idx, 3:], c)
        return terms, cons

    @property
    def model(self) -> VestibularModel:
        """The vestibular model of the (first) trajectory."""
        return self._prepared[0].model

    def evaluate_detailed(self, params: WashoutParams):
        """:meth:`evaluate` on a one-trajectory problem, also returning what it computed on the
        way: ``(FitnessResult, CueingResult, reference (N, 6), simulated (N, 6))`` perceived
        signals. Raises UnstableParametersError for an unstable set (nothing to simulate)."""
        if len(self._prepared) != 1:
            raise ParameterError("evaluate_detailed: expected a problem with one trajectory")
        stability.require_stable(params)
        prep = self._prepared[0]
        keep: list = []
        terms, cons = _evaluate_prepared([params], prep, self.platform, self.weights, keep=keep)
        cues, sim = keep
        result = _result(terms[0], np.concatenate([_hurwitz(params), cons[0]]))
        return result, cues[0], prep.reference, sim[0]

    # vectors (the optimizer's view)
    def terms_batch(self, X) -> tuple[np.ndarray, np.ndarray]:
        """Terms (P, 4) ``err err_der cor dis`` and constraint values (P, 5) of ``X`` (P, d)."""
        if self.space is None:
            raise ParameterError("fitness problem: no parameter space to map vectors")
        X = np.atleast_2d(np.asarray(X, dtype=float))
        # the arrays FitnessResult's dicts are made of (the same floats), without the dicts
        return self._evaluate_arrays([self.space.to_params(x) for x in X])

    def evaluate_batch(self, X) -> tuple[np.ndarray, np.ndarray]:
        """Fitness J (P,) and constraint values (P, 5) of the parameter vectors ``X`` (P, d)."""
        T, G = self.terms_batch(X)
        return T.sum(axis=1), G

    def objectives_batch(self, X) -> tuple[np.ndarray, np.ndarray]:
        """Two objectives (P, 2), fidelity ``J_err + J_err_der + J_cor`` and motion cost
        ``J_dis``, and constraint values (P, 5): the Pareto form of the tuning problem."""
        T, G = self.terms_batch(X)
        return np.column_stack([T[:, :3].sum(axis=1), T[:, 3]]), G


def evaluate(params: WashoutParams, trajectory: Trajectory, platform: StewartPlatform | None = None,
             weights: FitnessWeights | None = None, *, thresholds: bool = True) -> FitnessResult:
    """The fitness of one parameter set on one trajectory (paper eqs. 6-11, S.t.1-5).

    Examples
    --------
    >>> from washout.params import preset
    >>> from washout.scenarios import scenario
    >>> from washout.platform import platform_preset
    >>> r = evaluate(preset("utias"), scenario("step"), platform_preset("research"))
    >>> sorted(r.terms)
    ['cor', 'dis', 'err', 'err_der']
    """
    return FitnessProblem([trajectory], platform, weights or FitnessWeights(),
                          thresholds=thresholds).evaluate(params)


def _result(terms: np.ndarray, cons: np.ndarray) -> FitnessResult:
    return FitnessResult({n: float(v) for n, v in zip(TERM_NAMES, terms, strict=True)},
                         float(terms.sum()),
                         {n: float(v) for n, v in zip(CONSTRAINT_NAMES, cons, strict=True)},
                         bool(np.all(cons <= 0)))


def _hurwitz(p: WashoutParams) -> list[float]:
    vals = stability.constraint_values(p)
    return [vals["S.t.1"], vals["S.t.2"], vals["S.t.3"]]


def _evaluate_prepared(params_seq, prep: pipeline.Reference, platform, w: FitnessWeights, *,
                       keep: list | None = None):
    """Terms (P, 4) and platform constraints (P, 2) through :func:`washout.pipeline.evaluate`;
    with ``keep`` (a list) the cueing results and simulated perception (P, N, 6) are appended
    to it for callers that want them."""
    outs = [pipeline.evaluate(p, prep, platform, w, keep=keep is not None) for p in params_seq]
    if keep is not None:
        keep += [[o.frames[0].cues for o in outs],
                 np.stack([o.frames[0].perceived_commanded for o in outs])]
    return (np.array([o.terms for o in outs]).reshape(-1, 4),
            np.array([o.constraints for o in outs]).reshape(-1, 2))
