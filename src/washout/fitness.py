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

import functools
import math
from dataclasses import dataclass, field, fields

import numpy as np

from washout import pipeline, stability
from washout.errors import ParameterError
from washout.params import WashoutParams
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


# -- parameter space -------------------------------------------------------------------------

_AXES = {3: ("x", "y", "z"), 2: ("x", "y")}
_ROT_AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class Dimension:
    """One tuned parameter: a dotted path into the TOML layout of WashoutParams, and bounds.

    ``log``: the optimizer searches ``log10`` of the value (bounds ``0 < low < high``), for
    weights spanning decades.
    """

    path: str
    low: float
    high: float
    log: bool = False

    def __post_init__(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ParameterError(f"{self.path}: expected finite bounds low < high, "
                                 f"got [{self.low}, {self.high}]")
        if self.log and not self.low > 0:
            raise ParameterError(f"{self.path}: expected low > 0 on a log scale, "
                                 f"got {self.low}")


def _index(section: str, key: str, axis: str | None) -> int | None:
    if axis is None:
        return None
    names = _ROT_AXES if (section == "rotational" or key == "rate_gain") else ("x", "y", "z")
    if axis not in names:
        raise ParameterError(f"unknown axis {axis!r} for {section}.{key} (expected {names})")
    return names.index(axis)


@dataclass(frozen=True)
class ParameterSpace:
    """Maps a flat vector to :class:`WashoutParams` and back, with bounds, for the optimizer.

    Paths are ``section.key[.axis]`` into the TOML layout: e.g. ``translational.omega_n.x``,
    ``rotational.zeta.yaw``, ``scaling.force_gain.z``, ``tilt.rate_limit``, ``fuzzy.k_max``.
    Everything not named stays as in ``base``.
    """

    base: WashoutParams
    dims: tuple[Dimension, ...]

    def __post_init__(self):
        object.__setattr__(self, "dims", tuple(self.dims))
        names = [d.path for d in self.dims]
        if len(set(names)) != len(names):
            raise ParameterError("parameter space: a path is listed twice")
        self.to_params(self.clip(self.from_params(self.base)))  # every path must resolve

    @property
    def names(self) -> list[str]:
        return [d.path for d in self.dims]

    @property
    def bounds(self) -> np.ndarray:
        """(d, 2) array of (low, high) of the vector (``log10`` of them for log dimensions)."""
        b = np.array([(d.low, d.high) for d in self.dims], dtype=float)
        lg = self._log
        b[lg] = np.log10(b[lg])
        return b

    @property
    def _log(self) -> np.ndarray:
        return np.array([d.log for d in self.dims], dtype=bool)

    def clip(self, x) -> np.ndarray:
        b = self.bounds
        return np.clip(np.asarray(x, dtype=float), b[:, 0], b[:, 1])

    @functools.cached_property
    def _plan(self) -> tuple:
        """What :meth:`to_params` writes where, resolved once: the base's TOML dict, the
        ``(section, key, index)`` of each dimension, the keys whose lists it writes into, and
        the log mask (or None)."""
        base = self.base.to_dict()
        slots = []
        for dim in self.dims:
            section, key, axis = _split(dim.path)
            if key not in base.get(section, {}):
                raise ParameterError(f"parameter space: {dim.path} is not a parameter of "
                                     f"{self.base.name}")
            slots.append((section, key, _index(section, key, axis)))
        lists = sorted({(s, k) for s, k, i in slots if i is not None})
        lg = self._log
        return base, slots, lists, (lg if lg.any() else None)

    def to_params(self, x) -> WashoutParams:
        x = np.asarray(x, dtype=float)
        if x.shape != (len(self.dims),):
            raise ParameterError(f"parameter vector: expected shape ({len(self.dims)},), "
                                 f"got {x.shape}")
        base, slots, lists, lg = self._plan
        if lg is not None:
            x = np.where(lg, 10.0 ** x, x)
        # the base's dict, copied as deep as the vector writes (sections and their lists)
        d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
        for section, key in lists:
            d[section][key] = list(d[section][key])
        for (section, key, i), v in zip(slots, x.tolist(), strict=True):
            if i is None:
                d[section][key] = v
            else:
                d[section][key][i] = v
        return WashoutParams.from_dict(d, source="parameter vector")

    def from_params(self, p: WashoutParams) -> np.ndarray:
        d = p.to_dict()
        out = []
        for dim in self.dims:
            section, key, axis = _split(dim.path)
            try:
                v = d[section][key]
            except KeyError:
                raise ParameterError(f"parameter space: {dim.path} is not a parameter of "
                                     f"{p.name}") from None
            i = _index(section, key, axis)
            v = float(v if i is None else v[i])
            out.append(math.log10(max(v, 1e-300)) if dim.log else v)
        return np.array(out)

    @classmethod
    def default(cls, base: WashoutParams) -> ParameterSpace:
        """The documented default bounds for tuning ``base`` (its orders decide what is tuned).

        ============================  ===============  ======================================
        parameter                     bounds           why
        ============================  ===============  ======================================
        scaling.force_gain x y z      0.3 - 1.2        below 0.3 cues fade; above 1 overdrive
        scaling.rate_gain r p y       0.3 - 1.2
        translational.omega_n x y z   0.5 - 8 rad/s    Table 1's 2.5 / 4 inside
        translational.zeta x y z      0.5 - 2
        translational.omega_b x y z   0 - 3 rad/s      order 3 only; 0 is second order
        tilt.omega_n x y              0.5 - 10 rad/s   Table 1's 5 / 8 inside
        tilt.zeta x y                 0.5 - 2
        tilt.rate_limit               1 - 5 deg/s      3 deg/s default; up to 5 in driving
        tilt.accel_limit              10 - 300         deg/s^2: 3 deg/s in 0.3 s to the
                                                       research platform's 300 deg/s^2 (a
                                                       base without one starts at 300)
        rotational.omega_n r p y      0.2 - 5 rad/s    order 1; 0.01 - 5 for order 2
        rotational.zeta r p y         0.5 - 12         order 2 only: the first-order s/(s+a)
                                                       is reached as s^2/((s+a)(s+b)) with a
                                                       slow pole b = 0.0017 a at zeta 12
        fuzzy.k_max                   1 - 2            fuzzy on only (monotone gain bound)
        scaling.soft_limit x y z      0.5 - 20 m/s^2   axes whose soft limit is set only
        ============================  ===============  ======================================

        All of these give Hurwitz-stable channels (omega and zeta > 0), so S.t.1-3 hold by
        construction here; they bind in spaces that allow zeta or omega to reach zero or below.
        """
        fam = base.family
        if fam is not None and not fam.uses_classical:
            return cls(base, tuple(Dimension(*d) for d in fam.space_dims(base)))
        dims = []
        for ax in "xyz":
            dims.append(Dimension(f"scaling.force_gain.{ax}", 0.3, 1.2))
        for ax in _ROT_AXES:
            dims.append(Dimension(f"scaling.rate_gain.{ax}", 0.3, 1.2))
        for ax in "xyz":
            dims.append(Dimension(f"translational.omega_n.{ax}", 0.5, 8.0))
            dims.append(Dimension(f"translational.zeta.{ax}", 0.5, 2.0))
            if base.translational.order == 3:
                dims.append(Dimension(f"translational.omega_b.{ax}", 0.0, 3.0))
        if base.tilt.enabled:
            for ax in "xy":
                dims.append(Dimension(f"tilt.omega_n.{ax}", 0.5, 10.0))
                dims.append(Dimension(f"tilt.zeta.{ax}", 0.5, 2.0))
            dims.append(Dimension("tilt.rate_limit", math.radians(1.0), math.radians(5.0)))
            dims.append(Dimension("tilt.accel_limit", math.radians(10.0), math.radians(300.0)))
        for ax in _ROT_AXES:
            if base.rotational.order == 2:
                dims.append(Dimension(f"rotational.omega_n.{ax}", 0.01, 5.0))
                dims.append(Dimension(f"rotational.zeta.{ax}", 0.5, 12.0))
            else:
                dims.append(Dimension(f"rotational.omega_n.{ax}", 0.2, 5.0))
        if base.fuzzy is not None:
            dims.append(Dimension("fuzzy.k_max", 1.0, 2.0))
        for i, ax in enumerate("xyz"):  # washout.scaling soft limit, where set
            if math.isfinite(base.soft_limit[i]):
                dims.append(Dimension(f"scaling.soft_limit.{ax}", 0.5, 20.0))
        if fam is not None:
            dims += [Dimension(*d) for d in fam.space_dims(base)]
        return cls(base, tuple(dims))


def _split(path: str) -> tuple[str, str, str | None]:
    parts = path.split(".")
    if len(parts) == 2:
        return parts[0], parts[1], None
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise ParameterError(f"parameter path {path!r}: expected section.key or section.key.axis")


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
