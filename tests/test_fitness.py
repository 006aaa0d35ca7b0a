"""The paper's fitness (eqs. 6-11) and constraints (S.t.1-5), against independent computations."""

import dataclasses
import math

import numpy as np
import pytest
from scipy import signal

from washout.conventions import F_REST
from washout.errors import ParameterError
from washout.fitness import CONSTRAINT_NAMES, FitnessProblem, FitnessWeights, evaluate
from washout.params import (
    Dimension,
    ParameterSpace,
    TiltParams,
    TranslationalParams,
    WashoutParams,
    preset,
)
from washout.perception import OtolithParams
from washout.platform import platform_preset
from washout.trajectory import Trajectory

RATE = 100.0


def _traj(f_dyn, w=None):
    f_dyn = np.asarray(f_dyn, float)
    n = f_dyn.shape[0]
    w = np.zeros((n, 3)) if w is None else w
    return Trajectory(np.arange(n) / RATE, f_dyn + F_REST, w)


def _pulse(n=3000, amp=1.0, axis=0):
    t = np.arange(n) / RATE
    f = np.zeros((n, 3))
    f[:, axis] = amp * np.exp(-(((t - 8.0) / 1.5) ** 2))
    return _traj(f)


def _trapz(y2):
    return (y2.sum(axis=0) - 0.5 * (y2[0] + y2[-1])) / RATE


FROZEN = WashoutParams(force_gain=(0.0, 0.0, 0.0), rate_gain=(0.0, 0.0, 0.0),
                       tilt=TiltParams(enabled=False))


def test_rest_costs_nothing():
    tr = _traj(np.zeros((500, 3)))
    r = evaluate(preset("utias"), tr, platform_preset("research"))
    assert r.total == pytest.approx(0.0, abs=1e-12)
    assert r.feasible


def test_error_term_of_a_frozen_platform_equals_the_perceived_input_energy():
    """Platform frozen: the simulator feels rest, so e_f = otolith(f_dyn); compare with lsim."""
    tr = _pulse()
    w = FitnessWeights(k_err_f=1.0, k_err_w=0.0, k_der_f=0.0, k_der_w=0.0, k_cor_f=0.0,
                       k_cor_w=0.0, k_S=1.0, k_beta=1.0)
    r = evaluate(FROZEN, tr, None, w, thresholds=False)
    o = OtolithParams()
    sys = ([o.K * o.tau_a, o.K], np.polymul([o.tau_L, 1], [o.tau_s, 1]))
    _, y, _ = signal.lsim(sys, tr.specific_force[:, 0], tr.t)
    expected = _trapz(y**2) / tr.duration
    assert r.terms["err"] == pytest.approx(expected, rel=2e-3)
    assert r.terms["dis"] == pytest.approx(0.0, abs=1e-20)


def test_displacement_term_against_lsim_of_the_position_filter():
    tr = _pulse(axis=2, amp=2.0)  # heave: no tilt involved
    p = dataclasses.replace(FROZEN, force_gain=(0.0, 0.0, 1.0))
    w = FitnessWeights(k_err_f=0, k_err_w=0, k_der_f=0, k_der_w=0, k_cor_f=0, k_cor_w=0,
                       k_S=3.0, k_beta=0.0)
    r = evaluate(p, tr, None, w)
    wn = p.translational.omega_n[2]
    _, z, _ = signal.lsim(([1.0], [1, 2 * wn, wn**2]), 2.0 * np.exp(
        -(((tr.t - 8.0) / 1.5) ** 2)), tr.t)
    assert r.terms["dis"] == pytest.approx(3.0 * _trapz(z**2) / tr.duration, rel=1e-3)


def test_derivative_and_correlation_terms():
    tr = _pulse()
    w0 = dict(k_err_f=0, k_err_w=0, k_der_f=0, k_der_w=0, k_cor_f=0, k_cor_w=0, k_S=0, k_beta=0)
    r = evaluate(FROZEN, tr, None, FitnessWeights(**{**w0, "k_cor_f": 2.0}))
    # frozen platform: the simulated fx sensation is constant, so its correlation is 0
    assert r.terms["cor"] == pytest.approx(2.0)
    r = evaluate(FROZEN, tr, None, FitnessWeights(**{**w0, "k_der_f": 1.0}), thresholds=False)
    o = OtolithParams()
    sys = ([o.K * o.tau_a, o.K], np.polymul([o.tau_L, 1], [o.tau_s, 1]))
    _, y, _ = signal.lsim(sys, tr.specific_force[:, 0], tr.t)
    dy = np.diff(y) * RATE
    assert r.terms["err_der"] == pytest.approx(_trapz(dy**2) / tr.duration, rel=1e-2)


def test_perception_thresholds_forgive_what_is_not_felt():
    """A frozen platform against a pulse: with the dead zone, only the part of the perceived
    surge force above 0.17 m/s^2 (Reid & Nahon) counts; a pulse below it costs nothing."""
    w = FitnessWeights(k_err_f=1.0, k_err_w=0, k_der_f=0, k_der_w=0, k_cor_f=0, k_cor_w=0,
                       k_S=0, k_beta=0)
    faint = _pulse(amp=0.1)
    assert evaluate(FROZEN, faint, None, w).terms["err"] == 0.0
    assert evaluate(FROZEN, faint, None, w, thresholds=False).terms["err"] > 0
    tr = _pulse(amp=1.0)
    o = OtolithParams()
    sys = ([o.K * o.tau_a, o.K], np.polymul([o.tau_L, 1], [o.tau_s, 1]))
    _, y, _ = signal.lsim(sys, tr.specific_force[:, 0], tr.t)
    above = np.maximum(np.abs(y) - 0.17, 0.0)
    expected = _trapz(above**2) / tr.duration
    assert evaluate(FROZEN, tr, None, w).terms["err"] == pytest.approx(expected, rel=5e-3)


def test_unstable_parameters_violate_the_hurwitz_constraint():
    p = dataclasses.replace(preset("improved"), translational=TranslationalParams(
        order=3, omega_n=(2.5, 4, 4), zeta=(-0.2, 1, 1), omega_b=(0.5, 0.5, 0.5)))
    r = evaluate(p, _pulse(n=600), None)
    assert r.constraints["st1_translational"] > 0
    assert not r.feasible


def test_platform_limits_bind_for_a_large_manoeuvre_and_not_for_a_small_one():
    plat = platform_preset("research")
    small = evaluate(preset("utias"), _pulse(amp=0.3), plat)
    big = evaluate(preset("utias"), _pulse(amp=6.0), plat)
    assert small.feasible, small.constraints
    assert big.constraints["st4_excursion"] > 0
    assert not big.feasible


def test_batch_equals_one_at_a_time():
    tr = _pulse(n=1500)
    base = preset("improved")
    space = ParameterSpace.default(base)
    prob = FitnessProblem([tr], platform_preset("research"), space=space)
    rng = np.random.default_rng(0)
    X = rng.uniform(space.bounds[:, 0], space.bounds[:, 1], (6, len(space.dims)))
    J, G = prob.evaluate_batch(X)
    assert G.shape == (6, len(CONSTRAINT_NAMES))
    for k in range(6):
        r = prob.evaluate(space.to_params(X[k]))
        assert J[k] == pytest.approx(r.total, rel=1e-12)


def test_several_trajectories_sum():
    a, b = _pulse(n=1200), _pulse(n=1200, amp=0.5, axis=1)
    p = preset("utias")
    both = FitnessProblem([a, b]).evaluate(p)
    assert both.total == pytest.approx(evaluate(p, a).total + evaluate(p, b).total, rel=1e-12)


def test_parameter_space_round_trip_and_errors():
    base = preset("improved")
    space = ParameterSpace.default(base)
    x = space.from_params(base)
    assert np.all(space.bounds[:, 0] <= x) and np.all(x <= space.bounds[:, 1])
    p = space.to_params(x)
    assert p == base
    x2 = space.clip(x * 1.1)
    np.testing.assert_allclose(space.from_params(space.to_params(x2)), x2, rtol=0, atol=0)
    assert "translational.omega_b.x" in space.names
    assert "fuzzy.k_max" in space.names
    classical = ParameterSpace.default(preset("utias"))
    assert "translational.omega_b.x" not in classical.names
    with pytest.raises(ParameterError, match="not a parameter"):
        ParameterSpace(preset("utias"), (Dimension("fuzzy.k_max", 1, 2),))
    with pytest.raises(ParameterError, match="low < high"):
        Dimension("tilt.rate_limit", 1.0, 1.0)
    with pytest.raises(ParameterError, match="expected shape"):
        space.to_params(np.zeros(3))


def test_weights_reject_negative():
    with pytest.raises(ParameterError, match="k_S"):
        FitnessWeights(k_S=-1.0)
    assert FitnessWeights().k_beta == pytest.approx(1 / math.radians(22) ** 2)
