"""Optimal washout: an LQ problem with the vestibular system in the loop, solved offline.

Sources
-------
- Sivan, Ish-Shalom & Huang, "An optimal control approach to the design of moving flight
  simulators", IEEE Trans. SMC 12(6), 1982: the formulation (vestibular models in the loop,
  error between perceived simulator and vehicle motion, platform states penalised, the vehicle
  input modelled as filtered white noise, stationary Riccati solution giving a linear filter).
- Reid & Nahon, UTIAS reports 296 (1985) and 307 (1986): the same problem per channel, surge
  with pitch, sway with roll, heave and yaw, with the filter's transfer functions from vehicle
  to simulator motion.
- Telban & Cardullo, "Motion cueing algorithm development: human-centered linear and nonlinear
  approaches", NASA CR-2005-213747 (2005): the state layout (error states of otolith and canal
  models, platform position, velocity and angle) and the noise model ``1 / (s + gamma)``.

What is implemented (:mod:`washout.families._lq`)
-------------------------------------------------
Per channel the controls are the simulator's inertial acceleration and / or Euler-angle rate,
the exogenous inputs the vehicle's scaled specific force (dynamic part) and Euler-angle rate
(the same scaling section as the classical washout). The cost weighs the perceived specific
force and rate errors, platform position, velocity and angle, and the controls, each as
``1 / scale^2`` (Bryson's rule) with the scales of :class:`OptimalParams`. The algebraic Riccati
equation (:func:`scipy.linalg.solve_continuous_are`, with the cross term of the canal's direct
feed-through if it has a lead) gives ``u = -K_x x - K_w w``; the closed loop from ``w`` to
position, acceleration, angle and rate is a linear filter per channel. Each path (one output,
one input) is converted to zeros, poles and gain without polynomials
(:func:`~washout.families._lq.siso_zpk`) and discretised by :mod:`washout.filters` (bilinear,
second-order sections), so batch and streaming share the filters of the classical washout.
From :data:`~washout.families._shared.COMPILE_MIN_SAMPLES` samples on (numba installed) the
batch runs each channel's closed loop, discretised by the same bilinear map, as one compiled
state space instead (another realisation of the same filters: equal to round-off, tested);
that is what a tuning candidate pays, not the conversion of 20 paths to sections.

Departures from the sources (said plainly)
-------------------------------------------
- The vestibular models are this package's (:mod:`washout.perception`, Young & Meiry otolith,
  Reid & Nahon canal), the ones the fitness judges with; Telban & Cardullo's own otolith and
  canal differ (:data:`washout.perception.TELBAN_CARDULLO_OTOLITH`). Sivan's and Telban's
  visual-vestibular interaction is not modelled.
- Specific force is linearised (``f_x = a_x + G theta``, ``f_y = a_y - G phi``) in the design,
  as in the sources; the felt motion reported is exact (:func:`~washout.perception.
  felt_in_simulator` of the filter's output).
- The weights are Bryson scales; the sources give weight matrices whose numbers we could not
  read (we had no access to the full texts of the reports: only abstracts, the opening pages
  of Ish-Shalom's 1982 MIT thesis, the basis of Sivan et al., and of Telban et al. 2002, and
  secondary descriptions; ``docs/families.md``), so the preset's values are ours:
  perception thresholds for the error scales (:data:`washout.perception.THRESHOLDS`), motion
  scales picked by hand so that the built-in scenarios stay within the ``research`` platform
  (see :func:`_preset`).
- The sources' extra integral-of-position state is not included: position is penalised directly
  and the closed loop is stable, so the platform returns to a finite offset under a sustained
  input and to neutral when it ends.
- Where the vehicle's pitch (roll) rate and specific force act together, the pitch path driven
  by specific force is reported as the tilt part of :attr:`CueingResult.tilt`.

Stability: the closed loop is Hurwitz whenever the Riccati equation has its stabilising
solution; :meth:`OptimalParams.channel_polynomials` gives ``det(sI - (A - B K_x))`` of each
channel (``optimal.surge``, ``optimal.sway`` in group ``tilt``, ``optimal.heave`` in
``translational``, ``optimal.yaw`` in ``rotational``) for ``washout check``, as factors
``optimal.surge.1``, ``.2``, ... of poles of similar size
(:func:`~washout.families._lq.factor_polynomials`: the product spans four decades and its
Routh table is ill-conditioned; the product is Hurwitz iff every factor is). A weight set whose
Riccati equation fails raises ParameterError naming the channel.

Examples
--------
>>> from washout.params import preset
>>> from washout.scenarios import scenario
>>> from washout import cueing
>>> res = cueing.run(preset("optimal"), scenario("braking"))
>>> res.pose.shape[1]
6
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from washout._validate import number, numbers
from washout.cueing import CueStep
from washout.errors import ParameterError
from washout.families import _lq, _shared
from washout.filters import DiscreteFilter
from washout.params import CueingFamily, WashoutParams

_RAD = math.radians


#: Largest ratio of a Bryson scale to 1 (either way): weights 1/scale^2 within 1e-8..1e8.
#: Scales of 1e-12 or 1e8 made the Riccati solution singular or non-finite (LinAlgError,
#: NaN poles, OverflowError); the tuning bounds (_BOUNDS) are well inside.
MAX_SCALE = 1e4
_WHY_SCALE = (" (a Bryson scale beyond 1e4, or below 1e-4, weighs its term by more than "
              "1e8 against the others: the Riccati equation cannot be solved)")


def _pos3(value, name):
    v = numbers(value, name, n=3, positive=True, maximum=MAX_SCALE, why=_WHY_SCALE)
    _at_least(v, name)
    return v


def _at_least(values, name):
    low = [float(x) for x in np.atleast_1d(values) if x < 1.0 / MAX_SCALE]
    if low:
        raise ParameterError(f"{name}: expected values of at least {1.0 / MAX_SCALE:g}, got "
                             f"{low[0]!r}{_WHY_SCALE}")


@dataclass(frozen=True)
class OptimalParams(CueingFamily):
    """``[optimal]``: Bryson scales of the LQ cost (each weight is ``1 / scale^2``).

    Translational scales are per axis x, y, z; rotational ones per body axis x (roll), y (pitch),
    z (yaw), so tuning paths read ``optimal.angle.y`` for pitch.

    Attributes
    ----------
    force_error : perceived specific-force error that costs 1, m/s^2 (default: the perception
        thresholds 0.17, 0.17, 0.28 of Reid & Nahon 1985, *check: secondary source*).
    rate_error : perceived angular-rate error that costs 1, rad/s (thresholds 3.0, 3.6, 2.6
        deg/s, same source).
    position, velocity : platform translation and its rate, m and m/s.
    angle : platform roll, pitch, yaw, rad.
    acceleration, rate : control effort, m/s^2 and rad/s.
    bandwidth : pole of the first-order noise model of the vehicle input, rad/s.
    """

    section = "optimal"
    force_error: tuple[float, float, float] = (0.17, 0.17, 0.28)
    rate_error: tuple[float, float, float] = (_RAD(3.0), _RAD(3.6), _RAD(2.6))
    position: tuple[float, float, float] = (0.07, 0.07, 0.05)
    velocity: tuple[float, float, float] = (0.2, 0.2, 0.12)
    angle: tuple[float, float, float] = (_RAD(12.0), _RAD(12.0), _RAD(12.0))
    acceleration: tuple[float, float, float] = (5.0, 5.0, 5.0)
    rate: tuple[float, float, float] = (0.5, 0.5, 0.5)
    bandwidth: float = 1.0

    def __post_init__(self):
        for name in ("force_error", "rate_error", "position", "velocity", "angle",
                     "acceleration", "rate"):
            object.__setattr__(self, name, _pos3(getattr(self, name),
                                                 f"{self.section}.{name}"))
        object.__setattr__(self, "bandwidth", number(self.bandwidth,
                                                     f"{self.section}.bandwidth",
                                                     positive=True, maximum=MAX_SCALE,
                                                     why=_WHY_SCALE))
        _at_least(self.bandwidth, f"{self.section}.bandwidth")

    # -- the hook ---------------------------------------------------------------------------
    def run(self, params, trajectory, *, vehicle_rates=None, compiled=None):
        """Batch run. ``compiled`` as :func:`washout.families._shared.use_kernel`: the
        compiled loop runs each channel's discretised closed loop as one state space (the
        same bilinear map as the filter bank's paths, another realisation: equal to
        round-off, tested); otherwise each path is a second-order-section filter, as the
        streaming twin runs them."""
        fs, ws = _shared.scaled_inputs(params, trajectory, vehicle_rates)
        inputs = _channel_inputs(fs, ws)
        fn = _shared.jitted(_lq._lti_kernel) if _shared.use_kernel(len(fs), compiled) else None
        out = {}
        if fn is not None:
            for ch, (M, names) in state_space(self, trajectory.dt).items():
                W = np.ascontiguousarray(np.column_stack(inputs[ch]), float)
                Y = fn(M, _lq.steady_state(M, len(names), W[0]), W, len(names))
                for j, o in enumerate(names):
                    out[ch, o] = Y[:, j]
                if ch in ("surge", "sway"):   # the angle driven by the specific force alone
                    W0 = W.copy()
                    W0[:, 1] = 0.0
                    Y0 = fn(M, _lq.steady_state(M, len(names), W0[0]), W0, len(names))
                    out[ch, "tilt"] = Y0[:, names.index("ang")]
        else:
            for ch, paths in filter_bank(self, trajectory.dt).items():
                u = inputs[ch]
                for o, row in paths.items():
                    parts = [_shared.filt(f, u[j]) for j, f in enumerate(row)]
                    out[ch, o] = sum(parts)
                    if ch in ("surge", "sway") and o == "ang":
                        out[ch, "tilt"] = parts[0]
        pos = np.column_stack([out["surge", "pos"], out["sway", "pos"], out["heave", "pos"]])
        acc = np.column_stack([out["surge", "acc"], out["sway", "acc"], out["heave", "acc"]])
        euler = np.column_stack([out["sway", "ang"], out["surge", "ang"], out["yaw", "ang"]])
        rates = np.column_stack([out["sway", "rate"], out["surge", "rate"],
                                 out["yaw", "rate"]])
        tilt = np.column_stack([out["sway", "tilt"], out["surge", "tilt"]])
        return _shared.result(trajectory.t, pos, euler, acc, rates, tilt)

    def stream(self, params, dt, initial_attitude=(0.0, 0.0, 0.0)):
        return OptimalStream(params, dt, initial_attitude)

    def channel_polynomials(self, params):
        out = {}
        for ch, group in _GROUPS.items():
            out.update(_lq.factor_polynomials(f"{self.section}.{ch}", group,
                                              _design(self, ch).poles()))
        return out

    def space_dims(self, params):
        return [(f"{self.section}.{key}.{ax}", lo, hi)
                for key, lo, hi in _BOUNDS for ax in "xyz"] + [
            (f"{self.section}.bandwidth", 0.1, 5.0)]


#: channel -> stability group (surge and sway carry the tilt coordination)
_GROUPS = {"surge": "tilt", "sway": "tilt", "heave": "translational", "yaw": "rotational"}

#: Default tuning bounds of the Bryson scales (the preset's values inside each range).
_BOUNDS = (
    ("force_error", 0.05, 1.0),
    ("rate_error", _RAD(0.5), _RAD(10.0)),
    ("position", 0.05, 1.0),
    ("velocity", 0.05, 2.0),
    ("angle", _RAD(2.0), _RAD(45.0)),
    ("acceleration", 0.5, 20.0),
    ("rate", 0.05, 2.0),
)


@lru_cache(maxsize=64)
def _model(fam, name) -> _lq.ChannelModel:
    return _lq.channel_model(name, fam)


@lru_cache(maxsize=256)
def _design(fam, name, pos_weight=1.0) -> _lq.ClosedLoop:
    return _lq.design(name, fam, pos_weight=pos_weight, model=_model(fam, name))


@lru_cache(maxsize=64)
def filter_bank(fam: OptimalParams, dt: float) -> dict:
    """``{channel: {output: [DiscreteFilter per input]}}`` of the LQ filters at ``dt``."""
    bank = {}
    for ch in _lq.CHANNELS:
        cl = _design(fam, ch)
        paths = {}
        for o, name in enumerate(cl.outputs):
            paths[name] = [
                DiscreteFilter.from_zpk(_lq.siso_zpk(cl.A, cl.B[:, j], cl.C[o], cl.D[o, j]), dt)
                for j in range(cl.B.shape[1])]
        bank[ch] = paths
    return bank


@lru_cache(maxsize=64)
def state_space(fam: OptimalParams, dt: float) -> dict:
    """``{channel: (M, output names)}``: each channel's closed loop discretised at ``dt``
    (:func:`washout.families._lq.discrete`)."""
    return {ch: (_lq.discrete(_design(fam, ch), dt), _design(fam, ch).outputs)
            for ch in _lq.CHANNELS}


def _channel_inputs(fs, ws):
    """Exogenous inputs of each channel: (N, ...) columns of the scaled force and rates."""
    return {"surge": [fs[..., 0], ws[..., 1]], "sway": [fs[..., 1], ws[..., 0]],
            "heave": [fs[..., 2]], "yaw": [ws[..., 2]]}


class OptimalStream:
    """Streaming twin of :meth:`OptimalParams.run`: ``step(f, w) -> CueStep``."""

    def __init__(self, params: WashoutParams, dt: float, initial_attitude=(0.0, 0.0, 0.0)):
        if not isinstance(params.family, OptimalParams):
            raise ParameterError("OptimalStream: expected parameters with an [optimal] section")
        self.dt = float(dt)
        self._bank = filter_bank(params.family, self.dt)
        self._scale = _shared.InputScaler(params, self.dt, initial_attitude)
        self._steps = None

    def step(self, f, w) -> CueStep:
        fs, ws = self._scale.step(f, w)
        inputs = _channel_inputs(np.asarray(fs), np.asarray(ws))
        inputs = {k: [float(v) for v in u] for k, u in inputs.items()}
        if self._steps is None:
            self._steps = {
                (ch, o): [(f.stepper(f.initial_state(inputs[ch][j])).step, j)
                          for j, f in enumerate(row)]
                for ch, paths in self._bank.items() for o, row in paths.items()}
        y = {}
        for key, row in self._steps.items():
            u = inputs[key[0]]
            acc = 0.0
            for j, (step, jj) in enumerate(row):
                acc = acc + step(u[jj]) if j else step(u[jj])
            y[key] = acc
        pos = (y["surge", "pos"], y["sway", "pos"], y["heave", "pos"])
        acc = (y["surge", "acc"], y["sway", "acc"], y["heave", "acc"])
        euler = (y["sway", "ang"], y["surge", "ang"], y["yaw", "ang"])
        rates = (y["sway", "rate"], y["surge", "rate"], y["yaw", "rate"])
        ff, wf = _shared.felt_step(acc, euler, rates)
        return CueStep(pose=(*pos, *euler), acceleration=acc, euler_rates=rates,
                       felt_specific_force=ff, felt_angular_velocity=wf)


def _preset() -> WashoutParams:
    """The optimal washout with the default :class:`OptimalParams` and unity scaling.

    Error scales are the perception thresholds; the motion scales are ours, chosen by hand so
    that the built-in scenarios stay within the ``research`` platform (peak actuator use
    0.5-0.8 on paper, sine, lane-change and white-noise; braking at 0.97 is the hardest):
    position 0.07 / 0.07 / 0.05 m, velocity 0.2 / 0.2 / 0.12 m/s, angles 12 deg, control
    scales 5 m/s^2 and 0.5 rad/s, noise bandwidth 1 rad/s."""
    return WashoutParams(name="optimal", family=OptimalParams())


PRESETS = {"optimal": _preset}
