"""Tests of washout.optimize.multi: S-MOFWA, constraints, problems, fronts, metrics and CLI."""

from __future__ import annotations

import dataclasses
import importlib.util
import io
import json
import math
import random
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import moocore
import numpy as np
import pytest
from scipy.optimize import minimize as sp_minimize

from washout.cli import main
from washout.errors import ParameterError
from washout.optimize.multi import (
    MOFireworks,
    constrained_dominates,
    constrained_rank,
    evaluate_front,
    get_problem,
    hypervolume,
    igd_plus,
    minimize_multi,
    spacing,
    spread,
)
from washout.optimize.multi.mofwa import EVEN_OPTIONS, HV_OPTIONS
from washout.optimize.multi.problems import FRONTS_DIR, load_front_csv

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location(
        "make_reference_fronts", ROOT / "scripts" / "make_reference_fronts.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _zdt1_run(seed, budget=600, **kw):
    p = get_problem("zdt1")
    return minimize_multi(
        p.evaluate, p.bounds, n_obj=2, budget=budget, seed=seed, vectorized=True, **kw
    )


# ---------------------------------------------------------------- reproducibility and API
def test_same_seed_same_front_and_different_seed_differs():
    a, b, c = _zdt1_run(3), _zdt1_run(3), _zdt1_run(4)
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.F, b.F)
    assert a.nfev == b.nfev == 600
    assert not (a.F.shape == c.F.shape and np.array_equal(a.F, c.F))


def test_vectorized_and_pointwise_evaluation_agree():
    p = get_problem("zdt2")
    kw = dict(n_obj=2, budget=400, seed=11)
    a = minimize_multi(p.evaluate, p.bounds, vectorized=True, **kw)
    calls = []

    def one(x):
        calls.append(1)
        return p.evaluate(x)

    b = minimize_multi(one, p.bounds, vectorized=False, **kw)
    np.testing.assert_array_equal(a.F, b.F)
    assert len(calls) == 400


def test_result_is_the_nondominated_archive_and_budget_is_exact():
    r = _zdt1_run(0, budget=777)
    assert r.nfev == 777 and r.success
    assert moocore.is_nondominated(r.F).all()
    np.testing.assert_allclose(get_problem("zdt1").evaluate(r.X), r.F)
    assert len(r.F) <= 100  # archive size
    assert r.history[-1]["nfev"] == 777 and r.nit == len(r.history)


def test_ask_tell_matches_minimize_and_state_round_trip():
    p = get_problem("zdt1")
    ref = _zdt1_run(5, budget=500)
    opt = MOFireworks(p.bounds, 2, seed=5, budget=500)
    for _ in range(3):
        X = opt.ask()
        opt.tell(X, p.evaluate(X))
    state = json.loads(json.dumps(opt.state_dict()))  # must survive JSON
    resumed = MOFireworks.from_state(state)
    while not resumed.done:
        X = resumed.ask()
        resumed.tell(X, p.evaluate(X))
    _, F, _ = resumed.front
    np.testing.assert_array_equal(F, ref.F)


def test_callback_can_stop_and_bad_input_raises():
    seen = []
    r = _zdt1_run(0, budget=5000, callback=lambda res: seen.append(res.nfev) or len(seen) == 3)
    assert r.nit == 3 and r.nfev < 5000 and "callback" in r.message
    with pytest.raises(ParameterError):
        _zdt1_run(0, options={"n_sparks_typo": 3})
    with pytest.raises(ParameterError, match="mapping"):
        _zdt1_run(0, options={"mapping": "wrap"})
    with pytest.raises(ParameterError):
        minimize_multi(lambda X: X, [(0, 1)], n_obj=2, budget=10, method="nsga9")
    with pytest.raises(ParameterError):
        minimize_multi(lambda X: X, [(1, 0)], n_obj=2, budget=10)
    with pytest.raises(ParameterError, match="returned shape"):
        minimize_multi(lambda X: X[:, :1], [(0, 1)] * 2, n_obj=2, budget=10, vectorized=True)


@pytest.mark.parametrize("options", [{"mapping": "reflect"}, {"mapping": "random"}, HV_OPTIONS,
                                     {"guided": True}, {"n_redraw": 0, "n_gaussian": 0},
                                     EVEN_OPTIONS, {"pool_size": 150, "front_truncation":
                                                    "distance", "n_de": 5}])
def test_option_variants_run_inside_the_box_and_budget(options):
    r = _zdt1_run(1, budget=450, options=options)
    assert r.nfev == 450 and np.all((r.X >= 0) & (r.X <= 1))
    assert moocore.is_nondominated(r.F).all()


def test_even_options_reproducible_resumable_and_hv_on_eq16():
    p = get_problem("eq16")

    def run(seed):
        return minimize_multi(p.evaluate, p.bounds, n_obj=2, budget=1500, seed=seed,
                              vectorized=True, options=EVEN_OPTIONS)

    a, b = run(2), run(2)
    np.testing.assert_array_equal(a.F, b.F)
    assert not np.array_equal(run(3).F, a.F)
    opt = MOFireworks(p.bounds, 2, seed=2, budget=1500, options=EVEN_OPTIONS)
    for _ in range(4):
        X = opt.ask()
        opt.tell(X, p.evaluate(X))
    resumed = MOFireworks.from_state(json.loads(json.dumps(opt.state_dict())))
    while not resumed.done:
        X = resumed.ask()
        resumed.tell(X, p.evaluate(X))
    np.testing.assert_array_equal(resumed.front[1], a.F)
    # measured at 1500 evaluations: hv 1.035-1.037 for seeds 2-3 (reference front 1.0419;
    # random search at 1000 evaluations: median 0.994, max 1.0077)
    assert evaluate_front(a.F, p)["hv"] > 1.03


def test_distance_truncation_keeps_even_points_and_the_ends():
    from washout.optimize.multi._pareto import distance_truncate

    t = np.linspace(0.0, 1.0, 11)
    F = np.column_stack([t, 1.0 - t])
    crowded = np.vstack([F, [[0.52, 0.48], [0.01, 0.99]]])  # two extra points in crowded spots
    assert distance_truncate(crowded, 11).tolist() == list(range(11))
    # the ends (best point of each objective) survive any cut
    keep = distance_truncate(F, 3)
    assert {0, 10} <= set(keep.tolist()) and len(keep) == 3


def test_even_subset_on_closed_form_fronts():
    from washout.optimize.multi._pareto import even_subset

    # a straight front sampled at 1001 equal steps: 11 targets land exactly on every 100th point
    t = np.linspace(0.0, 1.0, 1001)
    line = np.column_stack([t, 1.0 - t])
    assert even_subset(line, 11).tolist() == list(range(0, 1001, 100))
    # ZDT1's curve f2 = 1 - sqrt(f1) (already in [0, 1]), sampled unevenly: with step length
    # 0.5 L1 + 0.5 Euclidean, every point kept is within half a sample step of its target at
    # equal arc length, so each kept gap is within one (largest) sample step of the mean gap
    f1 = np.sort(np.r_[0.0, np.random.default_rng(0).random(4000) ** 3, 1.0])
    F = np.column_stack([f1, 1.0 - np.sqrt(f1)])

    def steps(P):
        d = np.diff(P, axis=0)
        return 0.5 * np.abs(d).sum(axis=1) + 0.5 * np.linalg.norm(d, axis=1)

    keep = even_subset(F, 50)
    assert len(keep) == 50 and keep[0] == 0 and keep[-1] == len(F) - 1
    gaps = steps(F[keep])
    assert np.all(np.abs(gaps - steps(F).sum() / 49) <= steps(F).max() + 1e-12)
    # two segments with a hole between them (like ZDT3): still exactly k points
    two = np.vstack([line[:300], line[700:]])
    assert len(np.unique(even_subset(two, 40))) == 40
    # three objectives: the points of the simplex x + y + z = 1; the three corners are kept
    g = np.array([(i, j, 20 - i - j) for i in range(21) for j in range(21 - i)]) / 20.0
    keep = even_subset(g, 10)
    assert len(keep) == 10 and {0, 20, len(g) - 1} <= set(keep.tolist())


def test_even_front_does_not_change_the_search():
    # the record behind the even front draws no random numbers: without gap sparks (which
    # draw from the record), the hypervolume archive after the same seed is the same with and
    # without it; the returned fronts differ
    p = get_problem("eq16")
    a = MOFireworks(p.bounds, 2, seed=4, budget=900, options={"n_gap": 0})
    b = MOFireworks(p.bounds, 2, seed=4, budget=900, options={"n_gap": 0, "even_front": False})
    for opt in (a, b):
        while not opt.done:
            X = opt.ask()
            opt.tell(X, p.evaluate(X))
    np.testing.assert_array_equal(a._aF, b._aF)
    assert not np.array_equal(a.front[1], b.front[1])
    assert moocore.is_nondominated(a.front[1]).all() and len(a.front[1]) == 100
    # a state written before the record existed still loads (with an empty record)
    state = json.loads(json.dumps(a.state_dict()))
    del state["record"]
    assert len(MOFireworks.from_state(state)._rF) == 0
    for bad in ({"dims_final": 0}, {"record_size": 50}, {"gap_from": 1.5}):
        with pytest.raises(ParameterError, match=next(iter(bad))):
            MOFireworks(p.bounds, 2, seed=0, budget=10, options=bad)


def test_late_dimension_rate_and_gap_sparks_geometry():
    # the rate falls linearly from EFWA's 1/2 to dims_final / d over the budget
    opt = MOFireworks([(0, 1)] * 20, 2, seed=0, budget=1000, options={"dims_final": 2})
    rates = []
    for nfev in (0, 500, 1000):
        opt.nfev = nfev
        rates.append(opt._dim_rate())
    np.testing.assert_allclose(rates, [0.5, 0.5 + (0.1 - 0.5) / 2, 0.1])
    # a gap spark lies on a segment between two neighbours along f1 of the record, the pair
    # drawn with probability proportional to its squared gap: normalised L1 gaps 0.2, 0.2, 0.2
    # and 1.4, so the last segment gets 1.96 / 2.08 = 0.942 of the sparks
    f1 = np.array([0.0, 0.1, 0.2, 0.3, 1.0])
    opt._rX = np.column_stack([f1, f1**2, np.zeros((5, 18))])
    opt._rF = np.column_stack([f1, 1.0 - f1])
    S = opt._gap_sparks(2000)
    i = np.clip(np.searchsorted(f1, S[:, 0]) - 1, 0, 3)
    r = (S[:, 0] - f1[i]) / (f1[i + 1] - f1[i])
    np.testing.assert_allclose(S[:, 1], f1[i] ** 2 + r * (f1[i + 1] ** 2 - f1[i] ** 2))
    assert np.all(S[:, 2:] == 0.0)
    assert abs(np.mean(i == 3) - 1.96 / 2.08) < 0.03


def test_zdt1_reaches_stated_hypervolume():
    # Measured with the default options (normalised HV, reference point 1.1, optimum
    # 1.21 - 1/3 = 0.8767): 3000 evaluations, seeds 0-10: min 0.683, median 0.759, max 0.848
    # (seeds 0 and 1: 0.712, 0.759); at 10 000 the median is 0.871 (docs/benchmarks-pareto.md).
    # Random search: 0.
    p = get_problem("zdt1")
    hv = [evaluate_front(_zdt1_run(s, budget=3000).F, p)["hv"] for s in range(2)]
    assert min(hv) > 0.65, hv
    assert max(hv) < 1.21 - 1.0 / 3.0


# ---------------------------------------------------------------- constraints
def test_constrained_domination_hand_cases():
    # feasible beats infeasible whatever the objectives
    assert constrained_dominates([5, 5], 0.0, [0, 0], 0.1)
    assert not constrained_dominates([0, 0], 0.1, [5, 5], 0.0)
    # both infeasible: smaller violation wins, objectives ignored
    assert constrained_dominates([9, 9], 0.2, [0, 0], 0.3)
    assert not constrained_dominates([0, 0], 0.3, [9, 9], 0.2)
    assert not constrained_dominates([0, 0], 0.3, [0, 0], 0.3)
    # both feasible: Pareto dominance
    assert constrained_dominates([1, 2], 0.0, [1, 3], 0.0)
    assert not constrained_dominates([1, 3], 0.0, [2, 1], 0.0)
    assert not constrained_dominates([1, 2], 0.0, [1, 2], 0.0)
    F = np.array([[0, 1], [1, 0], [1, 1], [0, 0], [5, 5], [9, 9]], dtype=float)
    cv = np.array([0, 0, 0, 0.5, 0.2, 0.2])
    np.testing.assert_array_equal(constrained_rank(F, cv), [1, 1, 2, 4, 3, 3])


def test_constrained_run_stays_feasible_and_combined_form_agrees():
    # min (x0, x1) s.t. x0 + x1 >= 1: the front is the segment x0 + x1 = 1
    def fun(X):
        return X.copy()

    def g(X):
        return 1.0 - X[:, 0] - X[:, 1]

    kw = dict(n_obj=2, budget=1500, seed=2, vectorized=True)
    r = minimize_multi(fun, [(0, 1)] * 2, constraints=g, **kw)
    assert r.success and np.all(r.cv == 0)
    assert r.G is not None and np.all(r.G <= 0)
    s = r.X.sum(axis=1)
    assert np.all(s >= 1.0) and np.median(s) < 1.01
    r2 = minimize_multi(lambda X: (fun(X), g(X)), [(0, 1)] * 2, constraints="combined", **kw)
    np.testing.assert_array_equal(r.F, r2.F)


def test_infeasible_everywhere_reports_least_violation():
    r = minimize_multi(
        lambda X: X.copy(), [(0, 1)] * 2, n_obj=2, budget=300, seed=1, vectorized=True,
        constraints=lambda X: 3.0 - X.sum(axis=1),
    )
    assert not r.success and "no feasible" in r.message
    assert len(r.X) == 1 and r.cv[0] == pytest.approx(3.0 - r.X[0].sum())
    assert r.cv[0] < 1.2  # close to the corner (1, 1), violation 1


# ---------------------------------------------------------------- metrics by hand
def test_hypervolume_by_hand():
    # two rectangles to (1.1, 1.1): 0.9*0.5 + 0.5*0.9 - 0.5*0.5 = 0.65; a point beyond the
    # reference point adds nothing
    P = np.array([[0.2, 0.6], [0.6, 0.2]])
    assert hypervolume(P) == pytest.approx(0.65)
    assert hypervolume(np.vstack([P, [1.2, 0.0]])) == pytest.approx(0.65)
    assert hypervolume(np.array([[0.0, 0.0, 0.0]])) == pytest.approx(1.1**3)


def test_igd_plus_by_hand():
    R = np.array([[0.0, 1.0], [1.0, 0.0]])
    # d+ from each reference point to (0.5, 0.5) is |(0.5, 0)| = 0.5
    assert igd_plus(np.array([[0.5, 0.5]]), R) == pytest.approx(0.5)
    # to (0, 1.2): (0, 0.2) -> 0.2 and (0, 1.2) -> 1.2 (the negative part does not count)
    assert igd_plus(np.array([[0.0, 1.2]]), R) == pytest.approx(0.7)


def test_spacing_by_hand():
    # L1 nearest distances 0.5, 0.5, 1.5: mean 5/6, S = sqrt((2/9 + 4/9) / 2) = 1/sqrt(3)
    P = np.array([[0.0, 1.0], [0.25, 0.75], [1.0, 0.0]])
    assert spacing(P) == pytest.approx(1 / math.sqrt(3))
    assert spacing(np.array([[0.0, 1.0], [0.5, 0.5], [1.0, 0.0]])) == pytest.approx(0.0)
    assert math.isnan(spacing(P[:1]))


def test_deb_spread_by_hand():
    R = np.array([[0.0, 1.0], [0.5, 0.5], [1.0, 0.0]])
    # gaps sqrt(1/8) and sqrt(9/8), mean sqrt(1/2); d_f = d_l = 0 -> (2 * sqrt(1/8)) / sqrt(2)
    P = np.array([[0.0, 1.0], [0.25, 0.75], [1.0, 0.0]])
    assert spread(P, R) == pytest.approx(0.5)
    # even gaps, ends short of the extremes by sqrt(0.02) each: 2 sqrt(.02)/(2 sqrt(.02)+sqrt(1.28))
    Q = np.array([[0.1, 0.9], [0.9, 0.1]])
    assert spread(Q, R) == pytest.approx(0.2)
    assert spread(R, R) == pytest.approx(0.0)


def test_generalised_spread_by_hand():
    R = np.eye(3)
    # extremes e1, e2 are in S, e3 is sqrt(1.5) from (0.5, 0.5, 0); every nearest distance is
    # sqrt(0.5): sqrt(1.5) / (sqrt(1.5) + 3 sqrt(0.5))
    S = np.array([[1.0, 0, 0], [0, 1.0, 0], [0.5, 0.5, 0]])
    want = math.sqrt(1.5) / (math.sqrt(1.5) + 3 * math.sqrt(0.5))
    assert spread(S, R) == pytest.approx(want)
    assert spread(R, R) == pytest.approx(0.0)


def test_evaluate_front_of_the_reference_front():
    p = get_problem("zdt1")
    m = evaluate_front(p.reference_front(1001), p)  # hv 1.21 - 1/3 - 5e-4 at 1001 points
    assert m["hv"] == pytest.approx(1.21 - 1 / 3, abs=1e-3)
    assert m["igd_plus"] < 1e-3


# ---------------------------------------------------------------- problems and fronts
def test_problems_agree_with_pymoo():
    pymoo_problems = pytest.importorskip("pymoo.problems")
    rng = np.random.default_rng(0)
    for name, kw in [("zdt1", {}), ("zdt2", {}), ("zdt3", {}), ("dtlz2", {"n_var": 12,
                                                                          "n_obj": 3})]:
        ours = get_problem(name)
        theirs = pymoo_problems.get_problem(name, **kw)
        X = rng.random((50, ours.n_var))
        np.testing.assert_allclose(ours.evaluate(X), theirs.evaluate(X), rtol=1e-12, atol=1e-12)


def test_analytic_fronts_are_attained():
    rng = np.random.default_rng(1)
    for name in ("zdt1", "zdt2", "zdt3"):
        p = get_problem(name)
        X = np.zeros((200, 30))
        X[:, 0] = rng.random(200)
        F = p.evaluate(X)
        F = F[moocore.is_nondominated(F)]
        # every Pareto-optimal point lies on the shipped curve
        assert igd_plus(p.reference_front(5000), F) < 2e-3
    p = get_problem("dtlz2")
    X = np.full((100, 12), 0.5)
    X[:, :2] = rng.random((100, 2))
    np.testing.assert_allclose(np.linalg.norm(p.evaluate(X), axis=1), 1.0)
    np.testing.assert_allclose(np.linalg.norm(p.reference_front(91), axis=1), 1.0)


def test_shipped_fronts_are_reproduced_by_the_script():
    mod = _script()
    for name, fn in (("eq16", mod.eq16_front), ("mop7", mod.mop7_front)):
        F, X = fn()
        np.testing.assert_allclose(load_front_csv(name), F, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(get_problem(name).evaluate(X), F, rtol=1e-12)
        header = (FRONTS_DIR / f"{name}.csv").read_text().splitlines()[1]
        assert header.startswith("# Made by scripts/make_reference_fronts.py")


def test_eq16_front_facts():
    p = get_problem("eq16")
    np.testing.assert_allclose(p.ideal, [-38.3334, -0.25], atol=2e-4)
    np.testing.assert_allclose(p.nadir, [-5.25, 33.05], atol=5e-3)
    # f1 minimum at +-(-2.672, 1.977), found independently by scipy
    for start, sign in (((-2.5, 2.0), 1), ((2.5, -2.0), -1)):
        res = sp_minimize(lambda x: p.evaluate(x)[0], start, method="Nelder-Mead",
                          options={"xatol": 1e-9, "fatol": 1e-12})
        np.testing.assert_allclose(res.x, sign * np.array([-2.672, 1.977]), atol=1e-3)
        assert res.fun == pytest.approx(p.ideal[0], abs=1e-6)
        assert p.evaluate(res.x)[1] == pytest.approx(p.nadir[1], abs=1e-3)
    # f2 minimum -0.25 at +-(-1/sqrt2, 1/sqrt2), where f1 = -5.25
    for s in (1, -1):
        f = p.evaluate(s * np.array([-1, 1]) / math.sqrt(2))
        np.testing.assert_allclose(f, [-5.25, -0.25], atol=1e-12)
    # mirror symmetry: f(-x) = f(x), and a symmetric grid's non-dominated set is symmetric
    g = np.arange(-200, 201) / 40.0
    X = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    F = p.evaluate(X)
    np.testing.assert_allclose(F, p.evaluate(-X), rtol=1e-12, atol=1e-12)
    nd = moocore.is_nondominated(F, keep_weakly=True)  # keep both mirror images (equal F)
    assert nd.sum() > 20
    assert (X[nd][:, 0] > 0).any() and (X[nd][:, 0] < 0).any()  # both branches present
    # the mirror image of every non-dominated grid point is not beaten by any grid point
    mirrored = p.evaluate(-X[nd])
    assert moocore.is_nondominated(np.vstack([mirrored - 1e-9, F[nd]]),
                                  keep_weakly=True)[: nd.sum()].all()
    # the grid's non-dominated points are on the shipped front, and none of them beats it
    Fg, R = p.normalise(F[moocore.is_nondominated(F)]), p.normalise(p.reference_front())
    assert igd_plus(Fg, R) < 5e-3
    assert moocore.is_nondominated(np.vstack([R - 1e-6, Fg]), keep_weakly=True)[: len(R)].all()


def test_mop7_front_against_weighted_sums_and_ranges():
    # MOP7's objectives are convex quadratics, so every Pareto point minimises a weighted sum;
    # each minimiser solves a 2x2 linear system. This is independent of the grid filtering.
    p = get_problem("mop7")
    H = [np.diag([1.0, 2 / 13])]
    centres = [np.array([2.0, -1.0])]
    for (a, b), (da, db), (ra, rb) in (
        (((1, 1), (-1, 1)), (36, 8), (3, -2)),
        (((1, 2), (-1, 2)), (175, 17), (1, 0)),
    ):
        A = np.array([a, b], dtype=float)
        H.append(2 * np.outer(A[0], A[0]) / da + 2 * np.outer(A[1], A[1]) / db)
        centres.append(np.linalg.solve(A, [ra, rb]))
    W = np.array([(i, j, 60 - i - j) for i in range(61) for j in range(61 - i)]) / 60.0
    X = np.array([
        np.linalg.solve(sum(w[k] * H[k] for k in range(3)),
                        sum(w[k] * H[k] @ centres[k] for k in range(3)))
        for w in W
    ])
    exact = p.evaluate(X)
    shipped = p.reference_front()
    E, S = p.normalise(exact), p.normalise(shipped)
    assert igd_plus(S, E) < 0.02 and igd_plus(E, S) < 0.02
    np.testing.assert_allclose(shipped.min(axis=0), exact.min(axis=0), atol=1e-3)
    np.testing.assert_allclose(shipped.max(axis=0), exact.max(axis=0), atol=1e-3)
    # fireworks.md: f1 in [3, 4.251], f2 in [-17, -16.475], f3 in [-13, -12.053] (rounded)
    np.testing.assert_allclose(p.ideal, [3, -17, -13], atol=1e-3)
    np.testing.assert_allclose(p.nadir, [4.251, -16.475, -12.053], atol=1e-2)


# ---------------------------------------------------------------- CLI
def _cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def test_cli_json_and_plot(tmp_path):
    algos = "mofwa,random"
    if importlib.util.find_spec("pymoo") is not None:
        algos += ",nsga2"  # mopso_cd and omopso have their own tests below
    if importlib.util.find_spec("jmetal") is not None:
        algos += ",smpso"
    fig = tmp_path / "fronts.png"
    rc, out, err = _cli(["pareto", "--problem", "eq16", "--algorithms", algos, "--budget", "300",
                         "--seeds", "2", "--json", "--plot", str(fig)])
    assert rc == 0, err
    data = json.loads(out)
    assert data["problem"] == "eq16" and data["budget"] == 300 and data["seeds"] == 2
    assert set(data["algorithms"]) == set(algos.split(","))
    for entry in data["algorithms"].values():
        for m in ("hv", "igd_plus", "spacing", "spread"):
            assert set(entry[m]) == {"median", "iqr"}
        assert 0.5 < entry["hv"]["median"] <= data["reference_hv"] + 1e-9
    assert fig.stat().st_size > 10_000


def test_cli_table_and_errors():
    rc, out, _ = _cli(["pareto", "--problem", "dtlz2", "--algorithms", "mofwa", "--budget", "200",
                       "--seeds", "1"])
    assert rc == 0 and "mofwa" in out and "hv" in out
    for argv in (["--problem", "nope"], ["--problem", "zdt1", "--algorithms", "ga"],
                 ["--problem", "zdt1", "--budget", "0"]):
        rc, out, err = _cli(["pareto", *argv, "--seeds", "1"])
        assert rc == 2 and out == ""
        assert err.startswith("washout: error:") and err.count("\n") == 1


def test_missing_pymoo_gives_a_clear_error(monkeypatch):
    import sys

    from washout.optimize.multi import run_algorithm

    monkeypatch.setitem(sys.modules, "pymoo", None)  # makes `import pymoo` fail
    with pytest.raises(ParameterError, match="pip install"):
        run_algorithm("nsga2", "zdt1", 100, 0)
    assert len(run_algorithm("random", "zdt1", 100, 0)) >= 1  # the rest still works


# ---------------------------------------------------------------- jMetalPy peers (SMPSO, OMOPSO)
def _counting(name):
    """The problem ``name`` with an evaluate that records every row it computes."""
    p = get_problem(name)
    seen = []

    def ev(X):
        F = p._evaluate(X)
        seen.append(F)
        return F

    return dataclasses.replace(p, _evaluate=ev), seen


@pytest.mark.parametrize("algo, budget, want", [("smpso", 700, 700), ("omopso", 700, 700),
                                                ("smpso", 750, 800)])
def test_jmetal_budget_and_front_are_real_evaluations(algo, budget, want):
    pytest.importorskip("jmetal")
    from washout.optimize.multi import run_algorithm

    p, seen = _counting("eq16")
    F = run_algorithm(algo, p, budget, 0)
    evaluated = np.vstack(seen)
    # jMetalPy checks the budget after each swarm of 100, so 750 becomes 800
    assert len(evaluated) == want
    assert len(F) >= 10 and moocore.is_nondominated(F).all()
    # every front point is one of the evaluated points, unchanged (the archives are bounded or
    # epsilon-based, so a dropped point may still dominate one of them: that is not asserted)
    assert all(np.any(np.all(evaluated == f, axis=1)) for f in F)


@pytest.mark.parametrize("algo", ["smpso", "omopso"])
def test_jmetal_same_seed_same_front_and_global_rng_untouched(algo):
    pytest.importorskip("jmetal")
    from washout.optimize.multi import run_algorithm

    random.seed(123)
    np.random.seed(123)  # noqa: NPY002
    py_state, np_state = random.getstate(), np.random.get_state()  # noqa: NPY002
    a = run_algorithm(algo, "zdt1", 600, 3)
    b = run_algorithm(algo, "zdt1", 600, 3)
    c = run_algorithm(algo, "zdt1", 600, 4)
    np.testing.assert_array_equal(a, b)
    assert not (a.shape == c.shape and np.array_equal(a, c))
    # the caller's global generators are put back as they were
    assert random.getstate() == py_state
    after = np.random.get_state()  # noqa: NPY002
    np.testing.assert_array_equal(after[1], np_state[1])
    assert after[2:] == np_state[2:]


@pytest.mark.parametrize("algo, floor", [("smpso", 1.025), ("omopso", 1.015)])
def test_jmetal_eq16_reaches_stated_hypervolume(algo, floor):
    # Measured with jMetalPy 1.10.0 at 1000 evaluations on eq16, seeds 0-10 (normalised HV,
    # reference front 1.0419): SMPSO min 1.0292, median 1.0330 (seeds 0-2: 1.0315, 1.0347,
    # 1.0312); OMOPSO min 1.0181, median 1.0222 (1.0243, 1.0204, 1.0243). Random search at
    # the same budget: median 0.994, max 1.0077.
    pytest.importorskip("jmetal")
    from washout.optimize.multi import run_algorithm

    p = get_problem("eq16")
    hv = [evaluate_front(run_algorithm(algo, p, 1000, s), p)["hv"] for s in range(3)]
    rnd = [evaluate_front(run_algorithm("random", p, 1000, s), p)["hv"] for s in range(3)]
    assert min(hv) > floor, hv
    assert min(hv) > max(rnd), (hv, rnd)
    assert max(hv) < evaluate_front(p.reference_front(), p)["hv"]


def test_smpso_zdt1_reaches_stated_hypervolume():
    # Measured with jMetalPy 1.10.0 at 6000 evaluations on ZDT1, seeds 0-10: min 0.478,
    # median 0.813, max 0.842 (seeds 0, 1: 0.838, 0.824; seed 2 is the 0.478 one, a swarm
    # that stalled away from the front). Random search scores 0 here.
    pytest.importorskip("jmetal")
    from washout.optimize.multi import run_algorithm

    p = get_problem("zdt1")
    hv = evaluate_front(run_algorithm("smpso", p, 6000, 0), p)["hv"]  # one seed: 3 s
    assert 0.80 < hv < 1.21 - 1.0 / 3.0, hv


def test_mopso_is_an_alias_of_mopso_cd():
    pytest.importorskip("pymoo")
    from washout.optimize.multi import compare, run_algorithm

    np.testing.assert_array_equal(run_algorithm("mopso", "eq16", 300, 1),
                                  run_algorithm("mopso_cd", "eq16", 300, 1))
    out = compare("eq16", ["mopso", "random", "mopso_cd"], budget=300, seeds=1)
    assert list(out["algorithms"]) == ["mopso_cd", "random"]


def test_missing_jmetal_gives_a_clear_error(monkeypatch):
    import sys

    from washout.optimize.multi import run_algorithm

    monkeypatch.setitem(sys.modules, "jmetal", None)  # makes `import jmetal` fail
    for algo in ("smpso", "omopso"):
        with pytest.raises(ParameterError, match="pip install jmetalpy") as info:
            run_algorithm(algo, "zdt1", 200, 0)
        assert "\n" not in str(info.value)
    assert len(run_algorithm("random", "zdt1", 100, 0)) >= 1


def test_plot_fronts_draws_each_algorithm_over_the_reference():
    """plotting.plot_fronts: one panel per algorithm, its front's points and the reference front,
    as the figure it returns (the CLI only saves it)."""
    from washout.optimize.multi import get_problem
    from washout.plotting import plot_fronts

    problem = get_problem("zdt1")
    fronts = {"a": [[0.0, 1.0], [0.5, 0.4], [1.0, 0.0]], "b": [[0.2, 0.6]]}
    result = {"budget": 10, "algorithms": {k: {"front": v, "hv": {"median": 0.5}}
                                           for k, v in fronts.items()}}
    fig = plot_fronts(problem, result)
    assert len(fig.axes) == 2
    for ax, (name, F) in zip(fig.axes, fronts.items(), strict=True):
        ref_line, front_line = ax.get_lines()
        np.testing.assert_array_equal(np.column_stack(front_line.get_data()), F)
        assert len(ref_line.get_xdata()) == len(problem.reference_front())
        assert ax.get_title().endswith(f"{name}, median hv 0.500")


def test_minimize_multi_reads_bounds_as_minimize_does():
    """One bounds dialect for both optimizers: scipy.optimize.Bounds gives the same run as the
    pairs, and a bad box is refused with the single-objective optimizer's message."""
    from scipy.optimize import Bounds

    from washout.errors import ParameterError
    from washout.optimize.multi import minimize_multi

    def f(x):
        return [x[0], 1 - x[0] + x[1] ** 2]

    a = minimize_multi(f, [(0, 1), (0, 1)], n_obj=2, budget=200, seed=0)
    b = minimize_multi(f, Bounds([0, 0], [1, 1]), n_obj=2, budget=200, seed=0)
    np.testing.assert_array_equal(a.F, b.F)
    with pytest.raises(ParameterError, match=r"low < high .* at index 1"):
        minimize_multi(f, [(0, 1), (1, 0)], n_obj=2, budget=50, seed=0)


def test_minimize_multi_front_does_not_depend_on_workers():
    """workers: the population evaluated through a map (chunks in order) gives the same run as
    in this process, constraints and shape checks included."""
    from washout.errors import ParameterError
    from washout.optimize.multi import minimize_multi

    def fg(X):
        return np.column_stack([X[:, 0], 1 - X[:, 0] + X[:, 1] ** 2]), 0.3 - X[:, :1]

    kw = dict(n_obj=2, budget=300, seed=1, constraints="combined", vectorized=True)
    a = minimize_multi(fg, [(0, 1), (0, 1)], **kw)
    b = minimize_multi(fg, [(0, 1), (0, 1)], workers=map, **kw)
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.G, b.G)
    assert a.nfev == b.nfev and np.all(a.X[:, 0] >= 0.3)
    with pytest.raises(ParameterError, match="returned shape"):
        minimize_multi(lambda X: X[:, :1], [(0, 1)] * 2, n_obj=2, budget=10, vectorized=True,
                       workers=map)
