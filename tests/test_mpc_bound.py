"""The offline lower bound of benchmarks/mpc_bound.py: feasible, below the MPC, certified."""

import dataclasses
import importlib.util
import pathlib
import sys

import numpy as np
import pytest

from washout.errors import ParameterError
from washout.params import preset

_PATH = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "mpc_bound.py"
_spec = importlib.util.spec_from_file_location("mpc_bound", _PATH)
B = importlib.util.module_from_spec(_spec)
sys.modules["mpc_bound"] = B  # dataclasses look their module up
_spec.loader.exec_module(B)

BOX = preset("mpc").family          # the research platform's box
LEGS = preset("mpc-preview").family  # its leg polytope
BIG = (1e6, 1e6, 1e6)


def _ref(n=300, col=0, amp=2.0, start=50, length=150, dt=0.01):
    """A smoothed pulse of ``amp`` on reference column ``col`` (0 fx, 1 fy)."""
    r = np.zeros((n, 6))
    t = np.arange(n) * dt
    r[start:start + length, col] = amp
    k = np.hanning(21)
    r[:, col] = np.convolve(r[:, col], k / k.sum(), mode="same")
    return r, t


def _exact(pr):
    """Solved to convergence and polished (settings that converge on these small logs)."""
    b = B.solve(pr, eps=1e-5, max_iter=400_000, scaling=0, rho=1.0, delta=1e-8,
                polish_refine_iter=10)
    assert b.status == "solved"
    return b


def _zero_motion_error(pr):
    x, e = B.simulate_channel(pr, np.zeros((pr.T, len(pr.dofs))))
    return np.sqrt(np.mean(e**2))


# ADMM iterations, with rho = 1 (OSQP's default 0.1 converges slower here): with the MPC's
# model 3000 certify as tightly as 10000 at the default rho did (box surge 0.9066 vs 0.9072,
# sway 0.9503 vs 0.9504, legs 0.9298 vs 0.9234; 20000: 0.908, 0.952, 0.932), 1-2 % below the
# preview MPC (0.922, 0.962, 0.939); the metric model converges slower (0 after 12000, 0.48
# after 20000; 0.20 at the default rho), the preview MPC 0.595
@pytest.mark.parametrize("fam, channel, col, perception, max_iter", [
    (BOX, "surge", 0, "mpc", 3_000), (BOX, "sway", 1, "mpc", 3_000),
    (LEGS, "surge", 0, "mpc", 3_000), (BOX, "sway", 1, "metric", 20_000)])
def test_bound_is_below_the_mpc_in_both_modes(fam, channel, col, perception, max_iter):
    """(a) Each mode's motion is a feasible point of the QP: its error in the same model is at
    least the bound (and the bound is below doing nothing, also feasible)."""
    ref, _ = _ref(n=200, col=col, amp=3.0, start=30, length=100)
    pr = B.problem(fam, ref, channel, perception=perception)
    b = B.solve(pr, max_iter=max_iter, rho=1.0)
    assert b.rms > 0
    for mode in ("preview", "causal"):
        acc, _ = B.mpc_motion(dataclasses.replace(fam, mode=mode), ref, 0.01)
        e, viol = B.mpc_error(pr, acc)
        assert max(viol.values()) < 2e-3  # the MPC keeps the bound's constraints (tolerance)
        assert b.rms <= e, (mode, b.rms, e)
    assert b.rms <= _zero_motion_error(pr)


def test_bound_vanishes_when_tilt_is_free_and_the_input_slow():
    """(b) No tilt-rate bound and a huge tilt envelope: a slow input is rendered by tilt alone
    (translation keeps the research box), so the bound tends to 0 as the input slows; with the
    family's constraints the same input cannot be followed."""
    free = dataclasses.replace(BOX, angle_limit=(1.5, 1.5, 1.5), rate_limit=BIG,
                               angular_acceleration_limit=BIG)
    n = 1000
    t = np.arange(n) * 0.01
    out = []
    for f_hz in (0.4, 0.1, 0.05):
        ref = np.zeros((n, 6))
        ref[:, 0] = 2.0 * np.sin(2 * np.pi * f_hz * t) ** 2  # starts at 0, mean 1 m/s^2
        b = B.bound(free, ref, "surge", tilt_rate=False)
        assert b.rms <= b.rms_primal * (1 + 1e-3)
        out.append(b.rms_primal / np.sqrt(np.mean(ref[:, 0] ** 2)))
    assert out[0] > out[1] > out[2]
    assert out[2] < 0.01
    # certified by weak duality whatever the iterations: 1000 give 0.2009 (20000: 0.2016)
    strict = B.solve(B.problem(BOX, ref, "surge"), max_iter=1000)
    assert strict.rms > 0.1 * np.sqrt(np.mean(ref[:, 0] ** 2))  # 0.16 here
    # every limit huge and no tilt-rate bound: the translation follows exactly
    huge = dataclasses.replace(BOX, position_limit=BIG, velocity_limit=BIG,
                               acceleration_limit=BIG, angle_limit=BIG, rate_limit=BIG,
                               angular_acceleration_limit=BIG)
    # (rho = 1: solved and polished after 5525 iterations, 8675 at the default rho)
    pr = B.problem(huge, _ref()[0], "surge", tilt_rate=False)
    assert B.solve(pr, rho=1.0).rms_primal < 1e-4


@pytest.mark.parametrize("fam, channel, col", [(BOX, "surge", 0), (LEGS, "sway", 1)])
def test_solution_satisfies_the_constraints(fam, channel, col):
    """(c) The converged motion, re-simulated from its accelerations, keeps every constraint
    (box, tilt rate, legs, at rest at the end) to the solver's tolerance, and its error equals
    the certified bound."""
    # short (ADMM needs ~1e5 iterations to converge here whatever the length): the
    # acceleration and tilt-rate bounds bind on most steps all the same
    ref, _ = _ref(n=30, col=col, amp=3.0, start=6, length=15)
    ref[:, 3 if col else 4] = 0.03 * np.sin(np.linspace(0, 6, ref.shape[0]))  # a vehicle rate
    pr = B.problem(fam, ref, channel, tail=10)
    b = _exact(pr)
    # within the solver's tolerance (eps 1e-5; limits 0.06 rad/s .. 0.25 m)
    assert max(b.violation.values()) < 1e-4, b.violation
    assert np.allclose(b.x[-1][pr.vel], 0.0, atol=1e-4)
    # the tilt-rate bound acts (else (c) checks nothing there)
    assert np.any(np.isclose(b.x[1:pr.n, pr.vel[1]], pr.v_hi[1:pr.n, 1], atol=1e-5)
                  | np.isclose(b.x[1:pr.n, pr.vel[1]], pr.v_lo[1:pr.n, 1], atol=1e-5))
    assert b.rms == pytest.approx(b.rms_primal, rel=1e-3)


def test_certificate_matches_an_independent_least_squares_and_holds_unconverged():
    """Where no inequality binds the QP is least squares with the terminal rest as equality:
    solved densely (numpy, the model condensed by simulating unit inputs), independent of the
    sparse QP. The bound equals it; and after 30 ADMM iterations the certificate is still below
    it (weak duality does not need a converged solver)."""
    ref, _ = _ref(n=150, amp=0.05, start=20, length=60)
    pr = B.problem(BOX, ref, "surge", tail=50)
    T, nd = pr.T, len(pr.dofs)
    _, e0 = B.simulate_channel(pr, np.zeros((T, nd)))
    x0, _ = B.simulate_channel(pr, np.zeros((T, nd)))
    Phi = np.empty((pr.n, T * nd))
    Psi = np.empty((nd, T * nd))
    for j in range(T * nd):
        u = np.zeros(T * nd)
        u[j] = 1.0
        x, e = B.simulate_channel(pr, u.reshape(T, nd))
        Phi[:, j] = e - e0
        Psi[:, j] = x[-1][pr.vel] - x0[-1][pr.vel]
    kkt = np.block([[2 * Phi.T @ Phi, Psi.T], [Psi, np.zeros((nd, nd))]])
    sol = np.linalg.lstsq(kkt, np.r_[-2 * Phi.T @ e0, -x0[-1][pr.vel]], rcond=None)[0]
    u = sol[:T * nd].reshape(T, nd)
    x, e = B.simulate_channel(pr, u)
    assert max(B.violations(pr, x, u).values()) < 1e-12  # feasible: the QP optimum too
    exact = np.sqrt(np.mean(e**2))
    b = _exact(pr)
    assert b.rms == pytest.approx(exact, rel=1e-4)
    rough = B.solve(pr, max_iter=30)
    assert rough.rms <= exact * (1 + 1e-9)


@pytest.mark.parametrize("channel, col", [("surge", 0), ("sway", 1)])
def test_metric_model_is_the_perception_pipeline_on_the_linear_felt_force(channel, col):
    """The 'metric' model's error of any motion equals VestibularModel.perceive of the sampled
    linear felt force (a + G theta, a - G phi) minus the vehicle's, filters started as the
    pipeline starts them (each at its first sample's steady state)."""
    from washout.conventions import F_REST, G
    from washout.perception import VestibularModel

    ref, _ = _ref(n=400, col=col, amp=3.0)
    pr = B.problem(BOX, ref, channel, perception="metric")
    rng = np.random.default_rng(0)
    a = rng.normal(0.0, 0.5, (pr.T, 2)) * [1.0, 0.1]
    x, e = B.simulate_channel(pr, a)
    felt = np.zeros((pr.n, 3)) + F_REST
    felt[:, col] += a[:pr.n, 0] + (G if col == 0 else -G) * x[:pr.n, 2]
    vm = VestibularModel(0.01)
    pv = vm.perceive(ref[:, :3] + F_REST, ref[:, 3:]).as_array()[:, col]
    ps = vm.perceive(felt, np.zeros((pr.n, 3))).as_array()[:, col]
    assert np.allclose(e, ps - pv, atol=1e-9)
    # the MPC's own model (exact ZOH of the continuous otolith) differs, but little
    _, e_zoh = B.simulate_channel(B.problem(BOX, ref, channel), a)
    assert 0 < np.abs(e_zoh - e).max() < 0.1 * np.abs(e).max()


def test_bad_input_is_refused():
    with pytest.raises(ParameterError, match="channel"):
        B.problem(BOX, np.zeros((10, 6)), "heave")
    with pytest.raises(ParameterError, match="shape"):
        B.problem(BOX, np.zeros((10, 5)))
    with pytest.raises(ParameterError, match="perception"):
        B.problem(BOX, np.zeros((10, 6)), perception="tustin")
    with pytest.raises(ParameterError, match="control step"):
        B.mpc_motion(BOX, np.zeros((10, 6)), 0.02)
