"""Tests of washout.optimize (fireworks FWA/EFWA/dynFWA, Deb's rules, population evaluation).

References used as independent truth: closed-form optima (shifted sphere, Rastrigin's global
minimum, the Euclidean projection onto a half-plane), hand-computed Deb orderings and the
spark-count/amplitude formulas of Tan & Zhu (2010) worked by hand.
"""

from __future__ import annotations

import json
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import Bounds

from washout.optimize import (
    FireworksOptimizer,
    PopulationEvaluator,
    deb_argsort,
    deb_better,
    deb_fitness,
    deb_key,
    minimize,
    total_violation,
)

O5 = np.array([1.3, -2.1, 0.7, 3.2, -0.4])  # optimum away from the centre and the origin
O2 = np.array([1.5, -0.5])


def sphere5(x):
    return float(np.sum((np.asarray(x) - O5) ** 2))


def sphere5_vec(X):
    return np.sum((X - O5) ** 2, axis=1)


def rastrigin2_vec(X):
    Z = X - O2
    return 20.0 + np.sum(Z ** 2 - 10.0 * np.cos(2 * np.pi * Z), axis=1)


# Constrained problem: min (x-2)^2 + (y-1)^2 s.t. x + y <= 1 and y >= -3 (inactive).
# The unconstrained optimum (2, 1) is infeasible; the constrained one is the projection of
# (2, 1) onto the line x + y = 1: (1, 0), f* = 2.
X_STAR = np.array([1.0, 0.0])


def con_f(x):
    return float((x[0] - 2.0) ** 2 + (x[1] - 1.0) ** 2)


def con_g(x):
    return np.array([x[0] + x[1] - 1.0, -3.0 - x[1]])


def con_combined_vec(X):
    f = (X[:, 0] - 2.0) ** 2 + (X[:, 1] - 1.0) ** 2
    G = np.column_stack([X[:, 0] + X[:, 1] - 1.0, -3.0 - X[:, 1]])
    return f, G


def _same(r1, r2):
    assert np.array_equal(r1.x, r2.x)
    assert r1.fun == r2.fun
    assert r1.nfev == r2.nfev and r1.nit == r2.nit
    assert np.array_equal(r1.history.fun, r2.history.fun)
    assert np.array_equal(r1.history.nfev, r2.history.nfev)


# ----------------------------------------------------------------------------- Deb's rules
def test_total_violation_hand_cases():
    G = [[-1.0, 0.5], [0.0, -2.0], [2.0, 3.0], [np.nan, -1.0]]
    assert total_violation(G).tolist() == [0.5, 0.0, 5.0, math.inf]
    assert total_violation([0.3, -0.2]).tolist() == [0.3, 0.0]  # one constraint per point
    assert total_violation(np.zeros((3, 0))).tolist() == [0.0, 0.0, 0.0]


def test_deb_rules_hand_cases():
    f = np.array([5.0, 1.0, 0.0, 2.0, -9.0, 3.0])
    cv = np.array([0.0, 0.0, 1.0, 0.5, 0.5, 0.0])
    # feasible by f: 1 (1.0), 5 (3.0), 0 (5.0); then infeasible by cv: 4 and 3 (0.5, tie broken
    # by f: -9 < 2), then 2 (1.0) -- even though 2 and 4 have the lowest objectives.
    assert deb_argsort(f, cv).tolist() == [1, 5, 0, 4, 3, 2]
    assert bool(deb_better(5.0, 0.0, -100.0, 1e-9))       # feasible beats infeasible
    assert not bool(deb_better(-100.0, 1e-9, 5.0, 0.0))
    assert bool(deb_better(10.0, 0.1, -10.0, 0.2))        # lower violation wins
    assert bool(deb_better(1.0, 0.0, 2.0, 0.0))           # feasible: lower f wins
    assert not bool(deb_better(1.0, 0.0, 1.0, 0.0))       # strict
    assert bool(deb_better(1.0, 0.05, 2.0, 0.0, tol=0.1))  # within tolerance counts feasible
    key = deb_key(f, cv)
    assert sorted(range(6), key=lambda i: tuple(key[i])) == [1, 5, 0, 4, 3, 2]
    # Deb (2000) eq. (4): infeasible F = worst feasible f (5.0) + cv
    assert deb_fitness(f, cv).tolist() == [5.0, 1.0, 6.0, 5.5, 5.5, 3.0]
    assert np.array_equal(np.argsort(deb_fitness(f, cv), kind="stable")[:3], [1, 5, 0])
    # NaN objective counts as +inf: last among feasible
    assert deb_argsort([np.nan, 1.0], [0.0, 0.0]).tolist() == [1, 0]


# ----------------------------------------------------------------------------- formulas
def test_spark_counts_and_amplitudes_match_hand_computation():
    opt = FireworksOptimizer([(0, 1)] * 3, method="efwa", seed=0, budget=1000)
    F = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    # Tan & Zhu eq. 2-3, m = 50: s = 50 (4 - F) / 10 = 20, 15, 10, 5, 0 -> bounded to
    # [round(0.04 * 50), round(0.8 * 50)] = [2, 40]
    assert opt._spark_counts(F).tolist() == [20, 15, 10, 5, 2]
    # eq. 4, A_hat = 0.2: A = 0.2 F / 10, then EFWA's A_min(t = 0) = A_init = 0.02
    assert np.allclose(opt._amplitudes(F), [0.02, 0.02, 0.04, 0.06, 0.08])
    opt.nfev = 1000  # t = E: A_min = A_final = 0.001
    assert np.isclose(opt._amplitudes(F)[0], 0.001)
    fwa = FireworksOptimizer([(0, 1)] * 3, method="fwa", seed=0, budget=1000)
    assert np.allclose(fwa._amplitudes(F), [0.0, 0.02, 0.04, 0.06, 0.08], atol=1e-12)


# ----------------------------------------------------------------------------- convergence
@pytest.mark.parametrize("method,budget,tol", [("dynfwa", 40_000, 1e-3), ("efwa", 20_000, 1e-2),
                                               ("cmfwa", 3000, 1e-5), ("gfwa", 40_000, 2e-3),
                                               ("lotfwa", 40_000, 2e-2)])
def test_shifted_sphere_converges(method, budget, tol):
    r = minimize(sphere5_vec, [(-5, 5)] * 5, method=method, budget=budget, seed=7,
                 vectorized=True)
    assert np.max(np.abs(r.x - O5)) < tol
    assert r.nfev == budget and r.success and r.feasible


@pytest.mark.parametrize("method,budget", [("cmfwa", 10_000), ("gfwa", 20_000),
                                           ("lotfwa", 20_000)])
def test_rastrigin_2d_finds_global_minimum(method, budget):
    for seed in range(3):
        r = minimize(rastrigin2_vec, [(-5.12, 5.12)] * 2, budget=budget, seed=seed,
                     vectorized=True, method=method)
        assert np.max(np.abs(r.x - O2)) < 0.02, seed   # global basin, not a local one
        assert r.fun < 0.05


def test_default_method_is_cmfwa_and_restarts_ipop_style():
    from washout.optimize import DEFAULT_METHOD, METHODS

    assert DEFAULT_METHOD == "cmfwa" and set(METHODS) >= {"fwa", "efwa", "dynfwa", "cmfwa"}
    opt = FireworksOptimizer([(-5.12, 5.12)] * 2, seed=0, budget=10_000)
    lams = []                                 # the first batch: the one core firework
    while not opt.done:
        X = opt.ask()
        lams.append(X.shape[0])
        opt.tell(X, rastrigin2_vec(X))
    # Hansen (2016) Table 1: lambda = 4 + floor(3 ln 2) = 6; IPOP doubles it at each restart
    assert lams[0] == 1 and lams[1] == 6
    ipop = opt._engine.restarts - opt._engine.local_restarts
    assert ipop >= 2 and 6 * 2 ** ipop in lams


def _restarts(opt, fun):
    """(nfev, restarts, local restarts, lambda, sigma, mean) at every core restart."""
    out = []
    while not opt.done:
        X = opt.ask()
        opt.tell(X, fun(X))
        e = opt._engine
        if not out or e.restarts != out[-1][1]:
            out.append((opt.nfev, e.restarts, e.local_restarts, e.cma.lam, e.cma.sigma,
                        e.cma.mean.copy(), None if e.inc is None else e.inc[0].copy()))
    return out


def test_cmfwa_end_phase_refines_around_the_incumbent_when_a_restart_cannot_pay():
    from washout.optimize.guided import linquad

    sphere = lambda X: ((X - 0.3) ** 2).sum(axis=1)  # noqa: E731
    log = _restarts(FireworksOptimizer([(-5, 5)] * 2, seed=0, budget=3000), sphere)
    # IPOP (Auger & Hansen 2005): lambda 6 -> 12 -> 24 from random means while the budget left
    # exceeds twice the previous run's evaluations; then a local run: lambda 6, sigma 0.05,
    # its mean mapped into the box is the incumbent
    ipop = [r for r in log[1:] if r[2] == 0]
    local = [r for r in log[1:] if r[2] > 0]
    assert [r[3] for r in ipop] == [12, 24] and local
    first_local = local[0]
    # the run of lambda 24 took first_local[0] - ipop[-1][0] evaluations
    assert 3000 - first_local[0] < 2 * (first_local[0] - ipop[-1][0])
    assert first_local[3] == 6 and first_local[4] == 0.05
    assert np.allclose(linquad(first_local[5]), first_local[6], atol=1e-15)
    # without the end phase every restart is IPOP's: the population doubles each time
    log = _restarts(FireworksOptimizer([(-5, 5)] * 2, seed=0, budget=3000,
                                       options={"end_phase": False}), sphere)
    assert [r[3] for r in log] == [6 * 2 ** k for k in range(len(log))]
    assert all(r[2] == 0 for r in log)


def test_cmfwa_restart_mean_incumbent_restarts_ipop_at_the_best_point_with_a_large_step():
    from washout.optimize.guided import linquad

    sphere = lambda X: ((X - 0.3) ** 2).sum(axis=1)  # noqa: E731
    kw = dict(seed=0, budget=3000)
    log = _restarts(FireworksOptimizer([(-5, 5)] * 2, options={"restart_mean": "incumbent",
                                                               "restart_sigma": 0.2}, **kw),
                    sphere)
    ipop = [r for r in log[1:] if r[2] == 0]
    # IPOP's doubled population, but from the incumbent (its preimage under the boundary map)
    # with the step restart_sigma, not from a uniform random mean with sigma0
    assert [r[3] for r in ipop] == [12, 24]
    for r in ipop:
        assert r[4] == 0.2 and np.allclose(linquad(r[5]), r[6], atol=1e-15)
    # the default (IPOP as published): random means, away from the incumbent
    ipop = [r for r in _restarts(FireworksOptimizer([(-5, 5)] * 2, **kw), sphere)[1:]
            if r[2] == 0]
    assert ipop and all(r[4] == 0.3 and not np.allclose(linquad(r[5]), r[6], atol=1e-3)
                        for r in ipop)
    with pytest.raises(ValueError, match="restart_mean"):
        FireworksOptimizer([(-5, 5)] * 2, options={"restart_mean": "best"})


def _trap(X):
    """[0, 1]^4: the objective falls towards the corner u_0 = 1, where a search from
    u_0 = 0.95 with small steps stays, and has a deeper well at u_0 = 0.05, far along the first
    coordinate only (the shape found on the washout tuning problem, docs/benchmarks-tuning.md)."""
    X = np.atleast_2d(X)
    u0 = X[:, 0]
    return (0.5 * (1.0 - u0) - 2.0 * np.exp(-(((u0 - 0.05) / 0.05) ** 2))
            + ((X[:, 1:] - 0.7) ** 2).sum(axis=1))


def test_cmfwa_coordinate_sweep_finds_a_well_along_one_coordinate():
    from scipy.optimize import minimize_scalar

    ref = minimize_scalar(lambda u: float(_trap(np.array([[u, 0.7, 0.7, 0.7]]))[0]),
                          bounds=(0.0, 0.2), method="bounded", options={"xatol": 1e-10})
    kw = dict(seed=2, budget=3000, x0=[0.95] * 4)
    base = {"sigma0": 0.1, "restarts": False}
    plain = minimize(_trap, [(0, 1)] * 4, vectorized=True, options=base, **kw)
    assert plain.x[0] > 0.99 and plain.fun > -0.01  # the corner: the well is never seen
    opt = FireworksOptimizer([(0, 1)] * 4, options={**base, "sweep": 10, "sweep_at": 0.5}, **kw)
    sweeps = []
    while not opt.done:
        X = opt.ask()
        if opt._engine.sweep is not None:
            sweeps.append((X.copy(), np.array(opt._engine.sweep["base"][0])))
        opt.tell(X, _trap(X))
    r = opt.result()
    assert r.x[0] == pytest.approx(ref.x, abs=1e-4) and r.fun == pytest.approx(ref.fun, abs=1e-7)
    # the first sweep: at half the budget, from the core's best; 4 x 10 points, each the base
    # with one coordinate moved, one value in each tenth of that coordinate's range
    X, b = sweeps[0]
    assert X.shape == (40, 4)
    moved = X != b
    assert (moved.sum(axis=1) <= 1).all()
    for i in range(4):
        vals = X[10 * i: 10 * i + 10, i]
        assert (np.floor(vals * 10) == np.arange(10)).all()
    assert len(sweeps) >= 2  # it found the well, so it swept again from there
    for bad in ({"sweep": -1}, {"sweep": 2.5}, {"sweep_rounds": 0}, {"sweep_at": 1.0},
                {"sweep_sigma": 0.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            FireworksOptimizer([(0, 1)] * 4, options=bad)


def test_cmfwa_checkpoint_inside_a_sweep_resumes_exactly():
    kw = dict(method="cmfwa", seed=5, budget=2500, x0=[0.5, 0.5],
              options={"sweep": 6, "sweep_at": 0.3, "tol_fun": 1e-6})
    full = _run(FireworksOptimizer([(-4, 4)] * 2, **kw)).result()
    opt = FireworksOptimizer([(-4, 4)] * 2, **kw)
    while opt._engine is None or opt._engine.sweep is None:
        assert not opt.done, "no sweep was started"
        X = opt.ask()
        f, G = con_combined_vec(X)
        opt.tell(X, f, G)
    resumed = FireworksOptimizer.from_state(json.loads(json.dumps(opt.state_dict())))
    assert resumed._engine.sweep == opt._engine.sweep
    _same(full, _run(resumed).result())


def _two_basins(X):
    """[0, 1]^2: a broad bowl with its minimum 0 at (0.8, 0.8) and a narrow, deeper well
    centred at (0.2, 0.2); along either coordinate from (0.8, 0.8) the well is invisible (its
    term is below 1e-7 there), so neither a converged run nor a coordinate sweep sees it."""
    X = np.atleast_2d(X)
    r2 = ((X - 0.2) ** 2).sum(axis=1)
    return ((X - 0.8) ** 2).sum(axis=1) - 2.0 * np.exp(-r2 / (2 * 0.1 ** 2))


def test_cmfwa_exploration_runs_find_a_second_basin_a_single_run_misses():
    from scipy.optimize import minimize as sp_minimize

    # the well's minimum, by an independent local method started inside it
    ref = sp_minimize(lambda x: float(_two_basins(x)[0]), [0.2, 0.2], method="Nelder-Mead",
                      options={"xatol": 1e-10, "fatol": 1e-14})
    assert ref.fun < -0.5
    kw = dict(seed=0, budget=3000, x0=[0.75, 0.75])
    base = {"sigma0": 0.1}
    single = minimize(_two_basins, [(0, 1)] * 2, vectorized=True,
                      options={**base, "restarts": False}, **kw)
    assert single.x == pytest.approx([0.8, 0.8], abs=1e-3) and single.fun > -1e-6
    opt = FireworksOptimizer([(0, 1)] * 2, options={**base, "explore": 200}, **kw)
    runs = []  # (nfev, restarts, lambda, sigma, mean) at every core restart
    while not opt.done:
        X = opt.ask()
        opt.tell(X, _two_basins(X))
        e = opt._engine
        if e.restarts and (not runs or runs[-1][1] != e.restarts):
            runs.append((opt.nfev, e.restarts, e.cma.lam, e.cma.sigma, e.cma.mean.copy(),
                         e.run_cap, e.local))
    r = opt.result()
    assert r.x == pytest.approx(ref.x, abs=1e-5) and r.fun == pytest.approx(ref.fun, abs=1e-9)
    e = opt._engine
    assert e.explore_runs >= 3
    explore = [x for x in runs if not x[6]]
    assert len(explore) == e.explore_runs
    lam = 4 + int(3 * math.log(2))
    for nfev, _, lam_x, sigma, _mean, cap, _ in explore:
        # the default spark count (not IPOP's doubled one), the step sigma0, a random mean,
        # and a cap of options["explore"] evaluations from the run's start
        assert lam_x == lam and sigma == 0.1 and cap == nfev + 200
    means = np.array([x[4] for x in explore])
    assert len(np.unique(means.round(6), axis=0)) == len(means)
    # each exploration run ends at its cap (or sooner), and the runs leave budget for the end
    # phase, which refines the incumbent (the well) with the default step local_sigma
    starts = [x[0] for x in runs]
    assert all(b - a <= 200 + lam
               for a, b, x in zip(starts[:-1], starts[1:], runs[:-1], strict=True) if not x[6])
    assert runs[-1][6] and runs[-1][2] == lam
    # off by default: the same seed without the option makes IPOP's doubled populations
    ipop = FireworksOptimizer([(0, 1)] * 2, options=base, **kw)
    lams = set()
    while not ipop.done:
        X = ipop.ask()
        ipop.tell(X, _two_basins(X))
        lams.add(ipop._engine.cma.lam)
        assert ipop._engine.run_cap is None and ipop._engine.explore_runs == 0
    assert 2 * lam in lams
    for bad in ({"explore": -1}, {"explore": 2.5}, {"explore": True},
                {"explore_sigma": 0.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            FireworksOptimizer([(0, 1)] * 2, options=bad)


def test_cmfwa_checkpoint_inside_an_exploration_run_resumes_exactly():
    kw = dict(method="cmfwa", seed=5, budget=4000, x0=[0.5, 0.5],
              options={"sweep": 6, "tol_fun": 1e-6, "explore": 150})
    full = _run(FireworksOptimizer([(-4, 4)] * 2, **kw)).result()
    opt = FireworksOptimizer([(-4, 4)] * 2, **kw)
    checked = {"run": False, "sweep": False}
    while not opt.done:
        X = opt.ask()
        f, G = con_combined_vec(X)
        opt.tell(X, f, G)
        e = opt._engine
        kind = ("sweep" if e.sweep is not None and e.sweep.get("explore") else
                "run" if e.run_cap is not None and e.explore_runs >= 2 else None)
        if kind and not checked[kind]:
            # an exploration run (its cap) or a sweep before one (its flags) in progress:
            # the state through JSON resumes to the uninterrupted run's result
            resumed = FireworksOptimizer.from_state(json.loads(json.dumps(opt.state_dict())))
            assert resumed._engine.run_cap == e.run_cap
            assert resumed._engine.explore_runs == e.explore_runs
            assert resumed._engine.sweep == e.sweep
            _same(full, _run(resumed).result())
            checked[kind] = True
    assert all(checked.values())
    _same(full, opt.result())


@pytest.mark.parametrize("method", ["cmfwa", "gfwa", "lotfwa"])
def test_new_methods_reproducible_by_seed(method):
    kw = dict(bounds=[(-5, 5)] * 5, budget=2000, vectorized=True, method=method)
    r1 = minimize(sphere5_vec, seed=3, **kw)
    _same(r1, minimize(sphere5_vec, seed=3, **kw))
    _same(r1, minimize(sphere5, seed=3, **{**kw, "vectorized": False}))
    assert minimize(sphere5_vec, seed=4, **kw).fun != r1.fun


def test_cmfwa_with_auxiliary_fireworks_and_loser_out():
    # 3 fireworks: the CMA core and two GFWA fireworks; one generation is two batches
    # (explosion sparks, then one guiding spark per auxiliary firework)
    opt = FireworksOptimizer([(-5, 5)] * 5, seed=0, budget=6000, options={"n_fireworks": 3})
    sizes = []
    while not opt.done:
        X = opt.ask()
        sizes.append(len(X))
        opt.tell(X, sphere5_vec(X))
    lam = 4 + int(3 * math.log(5))
    assert sizes[0] == 3 and sizes[1] == 3 * lam and sizes[2] == 2
    assert opt.best[1] < 1e-6


@pytest.mark.parametrize("method,budget,tol", [("dynfwa", 20_000, 0.02), ("efwa", 4000, 0.02),
                                               ("fwa", 20_000, 0.3), ("cmfwa", 4000, 1e-4),
                                               ("gfwa", 20_000, 0.005), ("lotfwa", 20_000, 0.02)])
def test_constrained_optimum_is_feasible_and_correct(method, budget, tol):
    # the optimum lies on a ridge (the line x + y = 1) that axis-wise sparks follow slowly;
    # plain FWA is given a loose tolerance (its known weakness on non-separable moves)
    r = minimize(con_combined_vec, [(-4, 4)] * 2, method=method, budget=budget, seed=1,
                 constraints="combined", vectorized=True)
    assert r.feasible and r.constraint_violation == 0.0
    assert np.max(np.abs(r.x - X_STAR)) < tol
    assert 2.0 <= r.fun < 2.0 + 3 * tol ** 2


def test_combined_vectorized_constraints_equal_separate_callables():
    r1 = minimize(con_f, [(-4, 4)] * 2, budget=3000, seed=2, constraints=con_g)
    r2 = minimize(con_combined_vec, [(-4, 4)] * 2, budget=3000, seed=2,
                  constraints="combined", vectorized=True)
    _same(r1, r2)
    assert np.array_equal(r1.history.constraint_violation, r2.history.constraint_violation)


def test_infeasible_start_reaches_small_feasible_region():
    # feasible set: a disc of radius 0.05 around (3, -3); minimise x + y inside it:
    # optimum (3, -3) - 0.05 (1, 1)/sqrt(2)
    c, rad = np.array([3.0, -3.0]), 0.05
    x_star = c - rad / np.sqrt(2.0)
    r = minimize(lambda X: X.sum(axis=1), [(-5, 5)] * 2, budget=6000, seed=4, vectorized=True,
                 constraints=lambda X: np.sum((X - c) ** 2, axis=1) - rad ** 2)
    assert r.feasible
    assert np.max(np.abs(r.x - x_star)) < 5e-3
    assert r.history.constraint_violation[0] > 0  # the initial population was infeasible


# ----------------------------------------------------------------------------- determinism
def test_same_seed_same_result_across_workers():
    kw = dict(bounds=[(-5, 5)] * 5, budget=1200, seed=11)
    r1 = minimize(sphere5, **kw)
    r1b = minimize(sphere5, **kw)
    r2 = minimize(sphere5, workers=2, **kw)
    r3 = minimize(sphere5, workers=map, **kw)
    with ThreadPoolExecutor(3) as ex:
        r4 = minimize(sphere5, workers=ex.map, **kw)
    for r in (r1b, r2, r3, r4):
        _same(r1, r)
    r5 = minimize(sphere5, bounds=[(-5, 5)] * 5, budget=1200, seed=12)
    assert r5.fun != r1.fun


def test_vectorized_equals_pointwise():
    for method in ("fwa", "efwa", "dynfwa"):
        kw = dict(bounds=[(-5, 5)] * 5, budget=1500, seed=3, method=method)
        _same(minimize(sphere5, **kw), minimize(sphere5_vec, vectorized=True, **kw))


def test_vectorized_with_process_workers_equals_serial():
    kw = dict(bounds=[(-5, 5)] * 5, budget=1000, seed=5, vectorized=True)
    _same(minimize(sphere5_vec, **kw), minimize(sphere5_vec, workers=2, **kw))


def test_dask_client_map_gives_identical_result():
    distributed = pytest.importorskip("distributed")
    with distributed.Client(processes=False, n_workers=2, threads_per_worker=1,
                            dashboard_address=None) as client:
        def dask_map(func, iterable):
            return client.gather(client.map(func, list(iterable), pure=False))

        # 38 generations (one scheduler round trip each: 4 ms an evaluation)
        kw = dict(bounds=[(-5, 5)] * 5, budget=300, seed=9)
        _same(minimize(sphere5, **kw), minimize(sphere5, workers=dask_map, **kw))


def test_seed_none_is_recorded_and_reproducible():
    r = minimize(sphere5_vec, [(-5, 5)] * 5, budget=500, vectorized=True)
    assert isinstance(r.seed, int)
    _same(r, minimize(sphere5_vec, [(-5, 5)] * 5, budget=500, vectorized=True, seed=r.seed))


# ----------------------------------------------------------------------------- ask / tell
def _run(opt, stop_at=None):
    while not opt.done:
        if stop_at is not None and opt.nit == stop_at:
            return opt
        X = opt.ask()
        f, G = con_combined_vec(X)
        opt.tell(X, f, G)
    return opt


@pytest.mark.parametrize("method,options", [("dynfwa", None), ("efwa", None), ("fwa", None),
                                            ("cmfwa", None), ("cmfwa", {"n_fireworks": 3}),
                                            ("gfwa", {"n_sparks": 50}),
                                            ("lotfwa", {"n_sparks": 60})])
def test_checkpoint_resume_equals_uninterrupted(method, options):
    kw = dict(method=method, seed=21, budget=2500, x0=[0.5, 0.5], options=options)
    full = _run(FireworksOptimizer([(-4, 4)] * 2, **kw)).result()
    part = _run(FireworksOptimizer([(-4, 4)] * 2, **kw), stop_at=6)
    state = json.loads(json.dumps(part.state_dict()))      # JSON-able
    resumed = _run(FireworksOptimizer.from_state(state)).result()
    _same(full, resumed)
    # also with a batch asked but not yet told at checkpoint time
    part = _run(FireworksOptimizer([(-4, 4)] * 2, **kw), stop_at=4)
    X = part.ask()
    other = FireworksOptimizer.from_state(json.loads(json.dumps(part.state_dict())))
    assert np.array_equal(other.ask(), X)
    _same(full, _run(other).result())


def test_ask_tell_equals_minimize_and_x0_is_first():
    opt = FireworksOptimizer([(-4, 4)] * 2, seed=8, budget=1500, x0=[0.25, -1.0])
    X = opt.ask()
    assert np.array_equal(X[0], [0.25, -1.0])
    assert np.array_equal(opt.ask(), X)  # asking twice draws nothing
    f, G = con_combined_vec(X)
    opt.tell(X, f, total_violation(G))   # (k,) total violations are accepted as well
    _run(opt)
    r = minimize(con_f, [(-4, 4)] * 2, seed=8, budget=1500, x0=[0.25, -1.0],
                 constraints=con_g)
    _same(opt.result(), r)


@settings(max_examples=25, deadline=None)
@given(
    d=st.integers(1, 6),
    seed=st.integers(0, 2 ** 32 - 1),
    method=st.sampled_from(["fwa", "efwa", "dynfwa", "gfwa", "lotfwa", "cmfwa"]),
    data=st.data(),
)
def test_every_asked_point_respects_bounds(d, seed, method, data):
    lo = np.array(data.draw(st.lists(st.floats(-1e6, 1e6), min_size=d, max_size=d)))
    width = np.array(data.draw(st.lists(st.floats(1e-6, 1e6), min_size=d, max_size=d)))
    hi = lo + width
    hi = np.where(hi > lo, hi, np.nextafter(lo, np.inf))
    opt = FireworksOptimizer(list(zip(lo, hi, strict=True)), method=method, seed=seed,
                             budget=1500)
    rng = np.random.default_rng(seed)
    while not opt.done:
        X = opt.ask()
        assert X.shape[1] == d
        assert np.all(X >= lo) and np.all(X <= hi)
        # adversarial objective: rewards points at or beyond the boundary (pushes sparks out)
        opt.tell(X, -np.abs(X - (lo + hi) / 2).sum(axis=1) + rng.random(len(X)) * 1e-3)
    assert opt.nfev == 1500


def test_scipy_bounds_accepted():
    r1 = minimize(sphere5_vec, Bounds([-5] * 5, [5] * 5), budget=500, seed=0, vectorized=True)
    r2 = minimize(sphere5_vec, [(-5, 5)] * 5, budget=500, seed=0, vectorized=True)
    _same(r1, r2)


# ----------------------------------------------------------------------------- callback, history
def test_callback_stops_early():
    seen = []

    def cb(res):
        seen.append(res.nfev)
        return res.nit >= 3

    r = minimize(sphere5_vec, [(-5, 5)] * 5, budget=10_000, seed=0, vectorized=True,
                 callback=cb)
    assert r.nit == 3 and not r.success and "callback" in r.message
    assert r.nfev == seen[-1] < 10_000
    assert np.all(np.diff(r.history.nfev) > 0) and np.all(np.diff(r.history.fun) <= 0)

    def cb_raise(res):
        if res.nit == 2:
            raise StopIteration

    r = minimize(sphere5_vec, [(-5, 5)] * 5, budget=10_000, seed=0, vectorized=True,
                 callback=cb_raise)
    assert r.nit == 2 and not r.success


def test_budget_exact_and_history_monotone():
    r = minimize(sphere5_vec, [(-5, 5)] * 5, budget=1234, seed=0, vectorized=True,
                 method="efwa")
    assert r.nfev == 1234 and r.history.nfev[-1] == 1234 and r.history.nfev[0] == 5
    assert np.all(np.diff(r.history.fun) <= 0)
    assert r.fun == r.history.fun[-1] == sphere5(r.x)


# ----------------------------------------------------------------------------- errors
def test_bad_input_raises_one_line_errors():
    with pytest.raises(ValueError, match="low < high"):
        minimize(sphere5, [(1, 1)])
    with pytest.raises(ValueError, match="method"):
        minimize(sphere5, [(0, 1)], method="pso")
    with pytest.raises(ValueError, match="unknown key"):
        minimize(sphere5, [(0, 1)], options={"n_sparkz": 3})
    with pytest.raises(ValueError, match="constraints"):
        minimize(sphere5, [(0, 1)], constraints="returned")
    with pytest.raises(ValueError, match="x0"):
        minimize(sphere5, [(0, 1)], x0=[2.0])
    with pytest.raises(ValueError, match="one objective value per point"):
        minimize(lambda X: np.zeros((len(X), 2)), [(0, 1)], vectorized=True, budget=10)
    opt = FireworksOptimizer([(0, 1)] * 2, seed=0)
    with pytest.raises(ValueError, match="ask"):
        opt.tell(np.zeros((5, 2)), np.zeros(5))
    X = opt.ask()
    with pytest.raises(ValueError, match="points returned by ask"):
        opt.tell(X + 0.1, np.zeros(len(X)))
    with pytest.raises(ValueError, match="objective values"):
        PopulationEvaluator(lambda X: np.zeros(3), vectorized=True)(np.zeros((4, 2)))


def test_dynfwa_core_amplitude_rule():
    # Zheng et al. 2014: x1.2 after a generation whose best spark beats the core firework,
    # x0.9 otherwise; with elitist selection "beats the core" == "best-so-far improved".
    opt = FireworksOptimizer([(-5, 5)] * 3, method="dynfwa", seed=2, budget=3000)
    X = opt.ask()
    opt.tell(X, sphere5_vec(np.column_stack([X, X[:, :2]])))
    assert opt._core_amp == 1.0
    ratios = []
    while not opt.done:
        before, amp = opt.best[1], opt._core_amp
        X = opt.ask()
        opt.tell(X, sphere5_vec(np.column_stack([X, X[:, :2]])))
        ratios.append((opt.best[1] < before, opt._core_amp / amp))
    assert all(math.isclose(r, 1.2 if up else 0.9) for up, r in ratios)
    assert any(up for up, _ in ratios) and not all(up for up, _ in ratios)
    capped = FireworksOptimizer([(-5, 5)] * 3, method="dynfwa", seed=2, budget=3000,
                                options={"core_amplitude_max": 0.3})
    while not capped.done:
        X = capped.ask()
        capped.tell(X, sphere5_vec(np.column_stack([X, X[:, :2]])))
        assert capped._core_amp <= 0.3


def test_deb_fitness_keeps_infinite_objectives_in_order():
    from washout.optimize.constraints import deb_fitness

    F = deb_fitness([-np.inf, 1.0, 3.0, np.inf], [0.0, 0.0, 0.0, 0.0])
    assert F.tolist() == [1.0, 1.0, 3.0, 3.0]


# ----------------------------------------------------------------------------- convergence plot
def test_plot_convergence_draws_the_median_of_step_traces():
    import matplotlib.figure
    import matplotlib.pyplot as plt

    from washout.plotting import plot_convergence

    runs = [{"nfev": [10, 100], "best": [5.0, 1.0]}, {"nfev": [10, 50], "best": [3.0, 2.0]},
            {"nfev": [20, 100], "best": [4.0, 0.5]}]
    fig = plot_convergence({"a": runs}, title="t", logy=True)
    assert isinstance(fig, matplotlib.figure.Figure)
    line = fig.axes[0].lines[0]
    x, y = line.get_xdata(), line.get_ydata()
    # at 60 evaluations the three best-so-far values are 5, 2, 4 (step functions): median 4
    i = int(np.flatnonzero(x >= 60)[0])
    assert x[i] < 100 and y[i] == 4.0
    assert y[-1] == 1.0        # at 100: 1, 2, 0.5
    fig2, ax = plt.subplots()
    assert plot_convergence({"a": runs}, ax=ax) is fig2


def test_cmfwa_boundary_map_equals_pycma_transformation():
    cma = pytest.importorskip("cma")
    from washout.optimize.guided import linquad, mirror

    x = np.random.default_rng(0).uniform(-3.0, 4.0, 20_000)
    ref = cma.transformations.BoxConstraintsLinQuadTransformation([[0.0, 1.0]]).transform(x)
    assert np.max(np.abs(linquad(x) - ref)) < 1e-12
    assert np.allclose(mirror(np.array([-0.25, 1.25, 2.5])), [0.25, 0.75, 0.5])
    with pytest.raises(ValueError, match="boundary"):
        FireworksOptimizer([(0, 1)], options={"boundary": "wrap"})
