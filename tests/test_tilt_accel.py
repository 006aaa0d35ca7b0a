"""The tilt acceleration limit (``tilt.accel_limit``, the second-order tilt limiter) against
closed forms: the trapezoidal and triangular rate profiles of a held step, the bound on the
second difference, the first-order rate limiter it reduces to, and the S.t.5 of a noisy log that
no longer grows with the sample rate (issue 8)."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from washout import cueing
from washout.conventions import F_REST, G
from washout.errors import ParameterError
from washout.params import IMPROVED_TILT_ACCEL, ParameterSpace, TiltParams, WashoutParams, preset
from washout.platform import platform_preset
from washout.simulation import simulate
from washout.trajectory import Trajectory

try:
    from washout import kernels
    kernels.rate_limit(np.zeros((2, 1)), 0.1)  # numba available: compiled once
    LIMITERS = [cueing.rate_limit, kernels.rate_limit]
except ImportError:  # pragma: no cover - numba is a dependency
    kernels = None
    LIMITERS = [cueing.rate_limit]

IDS = [f.__module__.split(".")[-1] for f in LIMITERS]


def _with_accel(p: WashoutParams, accel) -> WashoutParams:
    return dataclasses.replace(p, tilt=dataclasses.replace(p.tilt, accel_limit=accel))


# -- closed forms on a held step -----------------------------------------------------------------

@pytest.mark.parametrize("limit", LIMITERS, ids=IDS)
def test_held_step_gives_the_trapezoidal_rate_profile(limit):
    """Rate limit r, acceleration limit a, sample dt with r = N a dt: a step of height
    X = a dt^2 N (N + C) is reached by N samples of rising rate (k a dt), C more at r, then
    N - 1 falling, and held from there; the continuous profile takes X / r + r / a (the sampled
    one, whose angle moves with the rate of the sample, one dt less)."""
    dt, a, N, C = 0.01, math.radians(30.0), 10, 15
    r = N * a * dt                                   # 3 deg/s
    X = a * dt * dt * N * (N + C)
    cmd = np.r_[0.0, np.full(80, X)]
    out = limit(cmd, r * dt, max_dstep=a * dt * dt)
    rate = np.diff(out) / dt
    expected = np.zeros(80)
    expected[:N] = a * dt * np.arange(1, N + 1)
    expected[N:N + C] = r
    expected[N + C:2 * N + C - 1] = a * dt * np.arange(N - 1, 0, -1)
    np.testing.assert_allclose(rate, expected, rtol=0, atol=1e-12)
    arrival = int(np.argmax(np.abs(out - X) < 1e-12))  # first sample on the target
    assert arrival == 2 * N + C - 1
    assert arrival * dt == pytest.approx(X / r + r / a - dt, abs=1e-9)
    assert np.all(np.abs(out[arrival:] - X) < 1e-12)


@pytest.mark.parametrize("limit", LIMITERS, ids=IDS)
def test_held_step_without_a_rate_limit_gives_the_triangular_profile(limit):
    """No rate limit: X = a dt^2 N^2 rises for N samples to the peak N a dt = sqrt(a X) and
    falls for N - 1; the continuous bang-bang profile takes 2 sqrt(X / a)."""
    dt, a, N = 0.005, 2.0, 12
    X = a * dt * dt * N * N
    out = limit(np.r_[0.0, np.full(60, -X)], math.inf, max_dstep=a * dt * dt)  # downward
    rate = -np.diff(out) / dt
    assert rate.max() == pytest.approx(math.sqrt(a * X), rel=1e-12)
    assert int(np.argmax(rate)) == N - 1
    arrival = int(np.argmax(np.abs(out + X) < 1e-12))
    assert arrival * dt == pytest.approx(2 * math.sqrt(X / a) - dt, abs=1e-9)


@pytest.mark.parametrize("limit", LIMITERS, ids=IDS)
@pytest.mark.parametrize("X", [0.0173, 0.25, 1.3])
def test_any_held_step_is_reached_monotonically_in_the_continuous_time(limit, X):
    """A step off the sampling grid: the angle rises monotonically, never past the target, and
    lands on it within two samples of the continuous time-optimal profile's time."""
    dt, r, a = 0.01, math.radians(5.0), math.radians(40.0)
    out = limit(np.r_[0.0, np.full(4000, X)], r * dt, max_dstep=a * dt * dt)
    assert np.all(np.diff(out) >= -1e-15) and out.max() <= X + 1e-12
    arrival = int(np.argmax(np.abs(out - X) < 1e-12)) * dt
    t_cont = X / r + r / a if X > r * r / a else 2 * math.sqrt(X / a)
    assert abs(arrival - t_cont) <= 2 * dt


# -- bounds for any input --------------------------------------------------------------------

@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 300), k=st.integers(1, 3),
       m=st.floats(1e-4, 0.5), q=st.floats(1e-7, 0.2), jumps=st.booleans())
def test_second_difference_never_exceeds_the_limit(seed, n, k, m, q, jumps):
    """Random commands (a random walk, with jumps or not): the first difference is within
    +-m, the second within +-q, compiled equals pure to 1e-12, and two chunks with the state
    carried equal one run."""
    rng = np.random.default_rng(seed)
    cmd = rng.normal(0.0, 0.05, (n, k)).cumsum(axis=0)
    if jumps:
        cmd += rng.choice([0.0, 1.0], (n, k), p=[0.95, 0.05]) * rng.normal(0.0, 1.0, (n, k))
    out = cueing.rate_limit(cmd, m, max_dstep=q)
    assert np.all(np.abs(np.diff(out, axis=0)) <= m * (1 + 1e-12) + 1e-15)
    assert np.all(np.abs(np.diff(out, 2, axis=0)) <= q * (1 + 1e-9) + 1e-14)
    if kernels is not None:
        np.testing.assert_allclose(kernels.rate_limit(cmd, m, max_dstep=q), out,
                                   rtol=0, atol=1e-12)
    cut = n // 2
    a, u = cueing.rate_limit(cmd[:cut], m, max_dstep=q, return_step=True)
    b = cueing.rate_limit(cmd[cut:], m, a[-1] if cut else None, max_dstep=q,
                          initial_step=u if cut else None)
    np.testing.assert_allclose(np.concatenate([a, b]), out, rtol=0, atol=1e-12)


@pytest.mark.parametrize("limit", LIMITERS, ids=IDS)
def test_a_command_within_one_braking_step_is_reached_exactly(limit):
    """From rest on the command, a new command at a distance e < 3 q / 8 (q = a_max dt^2) is
    reached in one step exactly: braking from a step e to 0 takes one sample (n = 0 of the law),
    so the step is e itself (the square root's branch is not needed for it)."""
    rng = np.random.default_rng(4)
    m, q = 0.01, 1e-4
    for e in np.concatenate([rng.uniform(0.0, 3 * q / 8, 200) * rng.choice([-1, 1], 200),
                             [0.0, 3 * q / 8 * (1 - 1e-12), -3 * q / 8 * (1 - 1e-12)]]):
        p0 = rng.uniform(-0.2, 0.2)
        cmd = np.array([[p0], [p0], [p0 + e], [p0 + e]])
        out = limit(cmd, m, max_dstep=q)
        assert out[2, 0] == p0 + e and out[3, 0] == p0 + e, e


def _first_order(cmd, m):
    """The rate limiter before the acceleration limit existed (written out here)."""
    out = np.empty_like(cmd)
    p = cmd[0].copy()
    for i in range(cmd.shape[0]):
        p = p + np.clip(cmd[i] - p, -m, m)
        out[i] = p
    return out


@pytest.mark.parametrize("limit", LIMITERS, ids=IDS)
@pytest.mark.parametrize("k", [2, 30])  # the float loop and the vectorised branch
def test_without_an_acceleration_limit_it_is_the_rate_limiter_exactly(limit, k):
    cmd = np.random.default_rng(4).normal(0.0, 0.3, (400, k)).cumsum(axis=0)
    ref = _first_order(cmd, 0.05)
    np.testing.assert_array_equal(limit(cmd, 0.05, max_dstep=math.inf), ref)
    np.testing.assert_array_equal(limit(cmd, 0.05), ref)


# -- the whole cueing: batch, chunks, streaming, compiled --------------------------------------

def _noisy(n, rate, seed):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    f = np.column_stack([2 * np.sin(0.4 * t), 3 * np.sin(0.5 * t), np.zeros(n)])
    f += 0.5 * rng.standard_normal((n, 3))
    w = 0.02 * rng.standard_normal((n, 3))
    return Trajectory(t, f + F_REST, w)


def test_batch_chunks_stream_and_compiled_agree_with_the_limit_acting():
    p = _with_accel(preset("utias"), math.radians(20.0))
    tr = _noisy(1500, 200.0, 5)
    pure = cueing.WashoutBatch(p, tr.dt, compiled=False)
    rates = cueing.vehicle_euler_rates(tr.angular_velocity, tr.dt)
    parts = [pure.run(tr.t[s], tr.specific_force[s], rates[s])
             for s in (slice(0, 1), slice(1, 700), slice(700, None))]
    tilt = np.concatenate([x.tilt for x in parts])
    pose = np.concatenate([x.pose for x in parts])
    # the limit acts: the second difference sits on the bound
    acc = np.abs(np.diff(tilt, 2, axis=0)).max() / tr.dt**2
    assert acc == pytest.approx(math.radians(20.0), rel=1e-6)
    s = cueing.WashoutStream(p, tr.dt)
    spose = np.array([s.step(f, w).pose for f, w in zip(tr.specific_force, tr.angular_velocity,
                                                         strict=True)])
    np.testing.assert_allclose(spose, pose, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cueing.run(p, tr).pose, pose, rtol=0, atol=1e-12)  # compiled
    if kernels is not None:
        step = kernels.CompiledStep(p, platform_preset("research"), tr.dt)
        cmd = np.array([step.step(f, w).commanded for f, w in zip(tr.specific_force,
                                                                  tr.angular_velocity,
                                                                  strict=True)])
        np.testing.assert_allclose(cmd[:, 3:], spose[:, 3:], rtol=0, atol=1e-12)


def test_tilt_rates_are_the_differences_of_the_limited_tilt():
    """The tilt part of the Euler rates is the tilt's first difference / dt, so the second
    difference of the attitude the platform gets is the limited one."""
    p = _with_accel(WashoutParams(), math.radians(50.0))
    tr = _noisy(600, 100.0, 6)
    tr = Trajectory(tr.t, tr.specific_force, np.zeros_like(tr.angular_velocity))
    res = cueing.run(p, tr)
    np.testing.assert_allclose(res.euler_rates[1:, :2], np.diff(res.tilt, axis=0) / tr.dt,
                               rtol=0, atol=1e-12)


def test_the_adaptive_family_applies_the_limit_too():
    """The adaptive washout runs the same tilt stage (cueing._tilt_step)."""
    a = math.radians(40.0)
    p = _with_accel(preset("adaptive"), a)
    tr = _noisy(400, 100.0, 7)
    tilt = cueing.run(p, tr).tilt
    assert np.abs(np.diff(tilt, 2, axis=0)).max() / tr.dt**2 <= a * (1 + 1e-9)
    # its compiled loop too, whichever of the two the process would pick by itself
    for compiled in (False, True):
        t = p.family.run(p, tr, compiled=compiled).tilt
        assert np.abs(np.diff(t, 2, axis=0)).max() / tr.dt**2 <= a * (1 + 1e-9)
    free = np.abs(np.diff(cueing.run(preset("adaptive"), tr).tilt, 2, axis=0)).max()
    assert free / tr.dt**2 > 3 * a  # without it the reversals are 2 r / dt


# -- S.t.5 of the reversal scenario of tests/test_pipeline.py ----------------------------------

def _reversals(rate):
    rng = np.random.default_rng(1)
    n = int(20 * rate)
    t = np.arange(n) / rate
    f = np.column_stack([np.zeros(n), 3 * np.sin(0.5 * t) + 0.5 * rng.standard_normal(n),
                         np.full(n, -G)])
    return Trajectory(t, f, np.zeros((n, 3)))


def test_st5_of_tilt_reversals_no_longer_depends_on_the_sample_rate():
    """test_pipeline's scenario: without the limit the roll acceleration is 2 r / dt (st5 =
    rate / 50 - 1: +1 at 100 Hz, +7 at 400 Hz); with a = 30 deg/s^2 it is a, a tenth of the
    research platform's 300 deg/s^2, at every rate, and S.t.5 is set by the other DOFs (the
    sway noise, white per sample, so it differs a little between the rates)."""
    P = platform_preset("research")
    a = math.radians(30.0)
    p = _with_accel(preset("utias"), a)
    got = {}
    for rate in (100.0, 400.0):
        res = simulate(p, _reversals(rate), platform=P, keep=False)
        assert res.utilisation.dof_acceleration[3] == pytest.approx(a / P.acceleration[3],
                                                                    rel=1e-6)
        got[rate] = res.fitness.constraints["st5_capacity"]
    assert max(got.values()) < -0.5


# -- parameters ------------------------------------------------------------------------------

def test_presets_table1_utias_simona_unchanged_improved_limited():
    for name in ("table1", "utias", "simona"):
        assert preset(name).tilt.accel_limit == math.inf
        assert preset(name).to_dict()["tilt"]["accel_limit"] == math.inf
    assert preset("improved").tilt.accel_limit == IMPROVED_TILT_ACCEL == math.radians(100.0)


def test_toml_round_trip_and_degrees(tmp_path):
    p = preset("improved")
    path = tmp_path / "p.toml"
    p.to_toml(path)
    assert WashoutParams.from_toml(path).tilt.accel_limit == p.tilt.accel_limit
    q = WashoutParams.from_dict({"tilt": {"accel_limit_deg": 45.0}})
    assert q.tilt.accel_limit == pytest.approx(math.pi / 4)
    assert WashoutParams.from_dict({"tilt": {}}).tilt.accel_limit == math.inf
    assert TiltParams(accel_limit=None).accel_limit == math.inf


@pytest.mark.parametrize("tilt", [{"accel_limit": -1.0}, {"accel_limit": 0.0},
                                  {"accel_limit": "fast"}, {"accel_limit": math.nan},
                                  {"accel_limit": True}, {"accel_limit_deg": -3.0},
                                  {"accel_limit": 1.0, "accel_limit_deg": 60.0}])
def test_bad_accel_limit_is_refused_by_name(tilt):
    with pytest.raises(ParameterError, match="accel_limit"):
        WashoutParams.from_dict({"tilt": tilt})


def test_tuning_space_has_the_limit_and_a_base_without_one_starts_at_the_top(tmp_path):
    for name in ("utias", "improved"):
        assert "tilt.accel_limit" in ParameterSpace.default(preset(name)).names
    space = ParameterSpace.default(preset("utias"))
    i = space.names.index("tilt.accel_limit")
    assert space.clip(space.from_params(preset("utias")))[i] == pytest.approx(math.radians(300))
    path = tmp_path / "utias.toml"  # inf (off) is written and read back
    preset("utias").to_toml(path)
    assert WashoutParams.from_toml(path).tilt.accel_limit == math.inf
    space = ParameterSpace.default(preset("improved"))
    x = space.from_params(preset("improved"))
    i = space.names.index("tilt.accel_limit")
    x[i] = math.radians(20.0)
    assert space.to_params(x).tilt.accel_limit == pytest.approx(math.radians(20.0))
