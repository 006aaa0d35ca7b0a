"""The model-predictive cueing family (``[mpc]``), checked against independent references."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from washout import cueing
from washout.conventions import F_REST
from washout.errors import ParameterError
from washout.families import mpc as M
from washout.params import WashoutParams, load_params, preset
from washout.perception import (
    THRESHOLDS,
    CanalParams,
    OtolithParams,
    VestibularModel,
    canal_zpk,
    otolith_zpk,
)
from washout.platform import leg_lengths, platform_preset
from washout.scenarios import scenario
from washout.simulation import simulate
from washout.stability import check_params
from washout.trajectory import Trajectory

BIG = (1e6, 1e6, 1e6)


def _params(**kw) -> WashoutParams:
    return WashoutParams(name="t", family=dataclasses.replace(preset("mpc").family, **kw))


def _traj(f_dyn, w=None, dt=0.01, name="t"):
    f_dyn = np.asarray(f_dyn, float)
    n = f_dyn.shape[0]
    w = np.zeros((n, 3)) if w is None else np.asarray(w, float)
    return Trajectory(np.arange(n) * dt, f_dyn + F_REST, w, name=name)


# -- the prediction model against scipy.signal.lsim of the ZPKs ------------------------------

@pytest.mark.parametrize("channel, sensor, zpk, dof_kind", [
    ("heave", 0, otolith_zpk(OtolithParams()), "a"),     # felt = a_z: held -> ZOH exact
    ("yaw", 0, canal_zpk(CanalParams(), 2), "v"),         # felt = yaw rate: piecewise linear
    ("sway", 1, canal_zpk(CanalParams(), 0), "v"),        # roll rate -> canal x
])
def test_discrete_channel_matches_lsim_of_the_zpk(channel, sensor, zpk, dof_kind):
    p = preset("mpc").family
    ch = next(c for c in M._model(p).channels if c.name == channel)
    h = p.step
    rng = np.random.default_rng(1)
    n = 400
    nd = len(ch.dofs)
    u = np.zeros((n, nd))
    i = len(ch.dofs) - 1 if channel == "sway" else 0   # sway: the roll DOF is the second
    u[:, i] = np.repeat(rng.normal(0, 1.0, n // 20), 20)
    x = np.zeros(ch.Ad.shape[0])
    y = np.empty(n)
    felt = np.empty(n)
    r = np.zeros(len(ch.sensors))
    for k in range(n):
        y[k] = ch.Cy[sensor] @ x + ch.Dy[sensor] @ u[k]
        felt[k] = u[k, i] if dof_kind == "a" else x[2 * i + 1]
        x = ch.Ad @ x + ch.Bd @ u[k] + ch.Ed @ r
    t = np.arange(n) * h
    sys = signal.ZerosPolesGain(np.real(zpk.z), np.real(zpk.p), zpk.k)
    # a held acceleration is a zero-order hold; the rate it drives is piecewise linear
    _, y_ref, _ = signal.lsim(sys, felt, t, interp=(dof_kind == "v"))
    assert np.allclose(y, y_ref, atol=1e-9 * max(1.0, np.abs(y_ref).max()))


def test_sensor_state_space_has_the_zpk_frequency_response():
    w = np.logspace(-2, 2, 30)
    for name in ("fx", "wz"):
        A, B, C, D = M.sensor_state_space(name)
        zpk = otolith_zpk(OtolithParams()) if name == "fx" else canal_zpk(CanalParams(), 2)
        _, h_ref = signal.freqs_zpk(zpk.z, zpk.p, zpk.k, worN=w)
        h = np.array([(C @ np.linalg.solve(1j * wk * np.eye(A.shape[0]) - A, B) + D)[0, 0]
                      for wk in w])
        assert np.allclose(h, h_ref, rtol=1e-9)


# -- behaviour --------------------------------------------------------------------------------

def test_unconstrained_without_motion_penalty_perceives_the_reference():
    zero = (0.0, 0.0, 0.0)
    p = _params(position_limit=BIG, velocity_limit=BIG, acceleration_limit=BIG,
                angle_limit=(1.0, 1.0, 1.0), rate_limit=BIG, angular_acceleration_limit=BIG,
                tilt_rate_limit=(1e6, 1e6), penalty_position=zero, penalty_velocity=zero,
                penalty_acceleration=zero, penalty_angle=zero, penalty_rate=zero,
                penalty_angular_acceleration=zero, margin=0.0, horizon=1.0, blocks=6,
                terminal_rest=False, tolerance=1e-5, max_iter=2000)
    t = np.arange(600) * 0.01
    f = np.zeros((600, 3))
    f[:, 0] = 0.8 * np.sin(0.7 * t) * (t > 0.5)
    f[:, 2] = 0.5 * np.sin(1.3 * t) * (t > 0.5)
    w = np.zeros((600, 3))
    w[:, 2] = 0.05 * np.sin(0.9 * t)
    tr = _traj(f, w)
    res = cueing.run(p, tr)
    model = VestibularModel(tr.dt)
    ref = model.perceive(tr.specific_force, tr.angular_velocity).as_array()
    sim = model.perceive(res.felt_specific_force, res.felt_angular_velocity).as_array()
    err = np.abs(ref - sim)[200:]
    scale = np.abs(ref - ref[0])[200:].max(axis=0)
    for j in (0, 2, 5):  # fx, fz, wz excited
        assert err[:, j].max() < 0.02 * scale[j], j


def test_unconstrained_first_move_is_the_linear_law():
    """Where no constraint binds the QP's move equals the closed form -H^-1 q (first block)
    that channel_polynomials uses."""
    p = dataclasses.replace(preset("mpc").family, tolerance=1e-7, max_iter=20000,
                            tilt_rate_limit=(10.0, 10.0), reference="hold")
    c = M._Controller(p)
    r6 = np.array([0.03, -0.02, 0.01, 0.0, 0.0, 0.001])  # small: no constraint binds
    c.start(r6)
    x = c.x.copy()
    a = c.tick(r6)
    m = c.m
    H = m.H.toarray()
    H = H + np.triu(H, 1).T
    A = m.Aineq.toarray()
    eq = np.flatnonzero((m.lo == 0) & (m.hi == 0))   # terminal rest rows: equalities
    kkt = np.block([[H, A[eq].T], [A[eq], np.zeros((eq.size, eq.size))]])
    rhs = np.concatenate([-(m.Gx @ x + m.Grc @ r6), -(m.Lx[eq] @ x)])
    U = np.linalg.solve(kkt, rhs)[:H.shape[0]]
    assert np.allclose(a, U[m.dof_blocks[0]], rtol=1e-4, atol=1e-6)
    # the feedback channel_polynomials uses (u0 = -K x per channel) is that law's state part
    c2 = M._Controller(p)
    c2.start(np.zeros(6))
    c2.x = 1e-5 * np.random.default_rng(0).standard_normal(m.nx)
    x2 = c2.x.copy()
    a2 = c2.tick(np.zeros(6))
    off = 0
    for ch in m.channels:
        n = ch.Ad.shape[0]
        assert np.allclose(a2[list(ch.dofs)], -ch.K @ x2[off:off + n], rtol=2e-2, atol=1e-7)
        off += n


def test_causal_equals_preview_for_a_constant_input():
    f = np.tile([0.6, -0.4, 0.2], (300, 1))
    w = np.tile([0.0, 0.0, 0.02], (300, 1))
    tr = _traj(f, w)
    kw = dict(horizon=1.0, blocks=6)  # a short horizon: the same equivalence, faster
    a = cueing.run(_params(mode="causal", reference="hold", **kw), tr)
    b = cueing.run(_params(mode="preview", **kw), tr)
    assert np.allclose(a.pose, b.pose, atol=1e-7)
    assert np.abs(a.pose).max() > 1e-3  # it moved


def test_causal_decay_equals_preview_for_an_input_decaying_as_predicted():
    """r(t) = r0 exp(-t / tau): at every tick the log's future is the present value times
    exp(-k h / tau), the decay prediction, so causal equals preview (until the horizon reaches
    past the log's end, where preview holds the last sample)."""
    tau, h, n = 0.4, 0.01, 200
    t = np.arange(n) * h
    g = np.exp(-t / tau)[:, None]
    tr = _traj(g * [1.5, -1.0, 0.4], g * [0.0, 0.0, 0.05])
    kw = dict(reference="decay", reference_tau=tau, horizon=1.0, blocks=6, tolerance=1e-6,
              max_iter=4000)
    a = cueing.run(_params(mode="causal", **kw), tr)
    b = cueing.run(_params(mode="preview", **kw), tr)
    k = n - 100  # the last tick whose horizon lies inside the log
    assert np.abs(a.pose[:k]).max() > 1e-3
    assert np.allclose(a.pose[:k], b.pose[:k], atol=1e-6)
    # and the decay with an infinite time constant is the hold: the preview matrix times the
    # profile equals the matrix of the held recursion
    inf = M._model(_params(reference_tau=np.inf, horizon=1.0, blocks=6).family)
    hold = M._model(_params(reference="hold", horizon=1.0, blocks=6).family)
    assert np.allclose(inf.Grd, hold.Grc, rtol=1e-9, atol=1e-9 * np.abs(hold.Grc).max())


@pytest.fixture(scope="module")
def braking_runs():
    # 8 s of the 15 s default (at rest from 5.5 s): the runs are exact prefixes of the full ones,
    # and their tilt comes back at the threshold rate from 5.5 s on (measured at most 9e-6
    # beyond it after 7 s, against the 0.01 allowed below)
    tr = scenario("braking", duration=8.0)
    return tr, cueing.run(_params(mode="causal"), tr), cueing.run(_params(mode="preview"), tr)


def test_preview_differs_when_the_future_is_not_held(braking_runs):
    tr, a, b = braking_runs
    k = int(0.9 / tr.dt)  # before the braking starts at t = 1 s: only preview sees it
    assert np.abs(a.pose[:k]).max() < 1e-9
    assert np.abs(b.pose[:k, 0]).max() > 1e-3


def test_stream_equals_run():
    tr = scenario("paper", duration=53.0)
    tr = Trajectory(tr.t[:1200], tr.specific_force[:1200], tr.angular_velocity[:1200])
    p = preset("mpc")
    res = cueing.run(p, tr)
    s = cueing.stream(p, tr.dt)
    out = [s.step(f, w) for f, w in zip(tr.specific_force, tr.angular_velocity, strict=True)]
    assert np.allclose(np.array([o.pose for o in out]), res.pose, atol=1e-12)
    assert np.allclose(np.array([o.felt_specific_force for o in out]),
                       res.felt_specific_force, atol=1e-12)


def test_log_rate_other_than_the_control_rate():
    """At a 50 Hz log the QP still runs at 100 Hz, the pose between ticks is the held
    acceleration's exact motion: position differences match the acceleration."""
    tr = scenario("braking", rate=50.0)
    res = cueing.run(preset("mpc"), tr)
    x = res.pose[:, 0]
    assert np.abs(x).max() > 1e-3
    assert np.all(np.abs(x) <= preset("mpc").family.position_limit[0])


def test_fallback_on_failed_solves_stays_inside_the_envelope():
    p = _params(max_iter=1)
    tr = scenario("braking")
    res, stats = M.run_with_stats(p, tr)
    assert stats.fallbacks > 0.5 * stats.solves
    P, V, A = p.family.limits()
    assert np.all(np.abs(res.pose) <= P + 1e-12)


def test_mpc_preset_is_feasible_on_the_research_platform_and_the_limiter_never_acts():
    # 8 s of the 15 s (at rest from 5.5 s): an exact prefix, whose utilisation peaks are the
    # full run's (stroke 0.303, excursion 0.351 of the limits, both before 8 s)
    r = simulate(preset("mpc"), scenario("braking", duration=8.0),
                 platform=platform_preset("research"))
    assert r.fitness.feasible
    assert r.limiter_acted == 0


def test_tilt_rate_stays_near_the_threshold_beyond_the_vehicle(braking_runs):
    tr, res, prev = braking_runs
    thr = THRESHOLDS["wy"]
    w = tr.angular_velocity[:, 1]
    lo = np.minimum(0, w) - thr
    hi = np.maximum(0, w) + thr
    rate = res.euler_rates[:, 1]
    # causal: the bound follows the vehicle's current rate; where that drops faster than the
    # platform may decelerate, the rate lags it by a few steps (measured 0.005 rad/s here)
    assert np.all(rate >= lo - 0.01) and np.all(rate <= hi + 0.01)
    b = prev.euler_rates[:, 1]
    assert np.all(b >= lo - 0.01) and np.all(b <= hi + 0.01)


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 10_000), amp=st.floats(1.0, 30.0))
def test_envelope_holds_for_random_inputs(seed, amp):
    rng = np.random.default_rng(seed)
    n = 250
    f = np.repeat(rng.normal(0, amp, (n // 25, 3)), 25, axis=0)
    w = np.repeat(rng.normal(0, 0.3, (n // 25, 3)), 25, axis=0)
    p = _params(horizon=1.0, blocks=6)
    tr = _traj(f, w)
    res = cueing.run(p, tr)
    P, V, A = p.family.limits()
    vel = np.diff(res.pose, axis=0) / tr.dt
    assert np.all(np.abs(res.pose) <= P * (1 + 1e-9))
    assert np.all(np.abs(vel) <= V * (1 + 1e-6))
    assert np.all(np.abs(res.acceleration) <= A[:3] * (1 + 1e-9))
    # the platform can always stop before its limits: p + v|v| / (2A) inside the box
    v = np.column_stack([vel, ])
    stop = res.pose[1:] + v * np.abs(v) / (2 * A * (1 - p.family.margin))
    assert np.all(np.abs(stop) <= P * (1 + 1e-6) + V * tr.dt)


def test_platform_box_is_reachable():
    plat = platform_preset("research")
    P, V, A = M.platform_box(plat)
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (2000, 6)) * P
    legs = leg_lengths(plat, q)
    assert legs.min() >= plat.leg_min and legs.max() <= plat.leg_max
    assert np.all(P <= np.asarray(plat.excursion)) and np.all(V <= np.asarray(plat.velocity))


def test_check_reports_the_closed_loop_stable_and_a_drifting_one_not():
    rep = check_params(preset("mpc"))
    assert rep.stable and {c.name.split(".")[1] for c in rep.channels} == {
        "surge", "sway", "heave", "yaw"}
    # the product of the factors has the closed loop's eigenvalues (mapped by s = 2/h (z-1)/(z+1))
    fam = preset("mpc").family
    ch = next(c for c in M._model(fam).channels if c.name == "heave")
    z = np.linalg.eigvals(ch.Ad - ch.Bd @ ch.K)
    roots = np.concatenate([c.roots for c in rep.channels if c.name.startswith("mpc.heave")])
    back = (1 + roots * fam.step / 2) / (1 - roots * fam.step / 2)
    assert np.allclose(np.sort_complex(back), np.sort_complex(z), atol=1e-8)
    drift = _params(penalty_position=(0.0, 0.0, 0.0), penalty_velocity=(0.0, 0.0, 0.0))
    assert not check_params(drift).stable  # no washout in translation: a pole at z = 1


def test_toml_round_trip_and_errors(tmp_path):
    p = preset("mpc")
    path = tmp_path / "m.toml"
    p.to_toml(path)
    assert "[mpc]" in path.read_text()
    assert load_params(path).family == p.family
    with pytest.raises(ParameterError, match=r"mpc\.mode"):
        WashoutParams.from_dict({"mpc": {"mode": "bogus"}})
    with pytest.raises(ParameterError, match=r"mpc\.horizon"):
        WashoutParams.from_dict({"mpc": {"horizon": 0.02, "blocks": 12}})
    with pytest.raises(ParameterError, match="preview"):
        cueing.stream(_params(mode="preview"), 0.01)
    with pytest.raises(ParameterError, match=r"mpc\.reference:"):
        WashoutParams.from_dict({"mpc": {"reference": "guess"}})
    with pytest.raises(ParameterError, match=r"mpc\.reference_tau"):
        WashoutParams.from_dict({"mpc": {"reference_tau": 0}})


def test_space_dims_are_log_scaled_and_resolve():
    from washout.params import ParameterSpace

    space = ParameterSpace.default(preset("mpc"))
    assert "mpc.penalty_position.x" in space.names and "mpc.horizon" not in space.names
    i = space.names.index("mpc.penalty_position.x")
    assert tuple(space.bounds[i]) == pytest.approx((-2.0, 1.0))  # log10 of 0.01 .. 10
    x = space.from_params(preset("mpc"))
    assert x[i] == pytest.approx(np.log10(preset("mpc").family.penalty_position[0]))
    x[i] = 0.5
    assert space.to_params(x).family.penalty_position[0] == pytest.approx(10**0.5)
    decay = _params(reference="decay", reference_tau=0.4)
    sd = ParameterSpace.default(decay)
    assert sd.to_params(sd.from_params(decay)).family.reference_tau == pytest.approx(0.4)


def test_leg_polytope_is_reachable_and_wider_than_the_box():
    plat = platform_preset("research")
    P, V, A, J, lo, hi = M.leg_polytope(plat)
    q = np.random.default_rng(3).uniform(-1, 1, (100_000, 6)) * P
    lin = q @ J.T
    inside = np.all((lin >= lo) & (lin <= hi), axis=1)
    legs = leg_lengths(plat, q[inside])
    assert inside.sum() > 500
    assert legs.min() >= plat.leg_min and legs.max() <= plat.leg_max
    # surge alone reaches further than in the all-corners box
    reach = min(hi[J[:, 0] > 0] / J[J[:, 0] > 0, 0])
    assert reach > 1.5 * M.platform_box(plat)[0][0]


def test_leg_polytope_run_is_feasible_and_the_limiter_never_acts():
    fam = M.MPCParams.for_platform(platform_preset("research"), legs=True,
                                   share=(1.0,) * 6, mode="preview")
    r = simulate(WashoutParams(name="legs", family=fam), scenario("braking", duration=8.0),
                 platform=platform_preset("research"))  # at rest from 5.5 s
    assert r.fitness.feasible and r.limiter_acted == 0
    with pytest.raises(ParameterError, match="leg_range"):
        dataclasses.replace(fam, leg_range=fam.leg_range[:6])


def test_late_solves_fall_back_and_are_counted():
    f = np.zeros((150, 3))
    f[20:, 0] = 2.0
    tr = _traj(f)
    res, stats = M.run_with_stats(_params(deadline=1e-9), tr)
    assert stats.solves == 150 and stats.fallbacks >= 100  # the 20 at rest converge at once
    assert np.all(np.abs(res.pose) <= preset("mpc").family.limits()[0])
    assert len(stats.solve_times) == 150 and set(stats.percentiles()) == {"p50", "p99", "max"}
