"""The optimal washout against closed forms, scipy/python-control and the continuous model."""

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy import linalg, signal

from washout import cueing
from washout.cli import main
from washout.conventions import F_REST
from washout.errors import ParameterError
from washout.families import _lq
from washout.families.optimal import OptimalParams
from washout.params import ParameterSpace, WashoutParams, load_params, preset
from washout.stability import check_params
from washout.trajectory import Trajectory


def _smooth(n, rate, seed, scale):
    rng = np.random.default_rng(seed)
    sos = signal.butter(2, 1.0, fs=rate, output="sos")
    x = signal.sosfilt(sos, rng.standard_normal((n, 3)), axis=0)
    return x * scale / x.std(axis=0) * np.minimum(1.0, np.arange(n) / (2 * rate))[:, None]


def _traj(n=1200, rate=100.0):
    return Trajectory(np.arange(n) / rate, _smooth(n, rate, 1, 1.0) + F_REST,
                      _smooth(n, rate, 2, 0.1))


@pytest.mark.parametrize("a, b, q, r", [(0.0, 1.0, 4.0, 1.0), (-0.5, 2.0, 1.0, 0.25),
                                        (1.0, 1.0, 3.0, 2.0)])
def test_scalar_riccati_has_the_closed_form_gain(a, b, q, r):
    """x' = a x + b u, cost q x^2 + r u^2: P = r (a + sqrt(a^2 + b^2 q / r)) / b^2, K = b P / r."""
    m = _lq.ChannelModel("scalar", np.array([[a]]), np.array([[b]]), np.zeros((1, 1)),
                         np.array([[math.sqrt(q)]]), np.zeros((1, 1)), np.zeros((1, 1)),
                         np.array([[r]]), 1.0, None, None)
    kx, kw = _lq.lq_gain(m)
    p = r * (a + math.sqrt(a * a + b * b * q / r)) / (b * b)
    assert kx[0, 0] == pytest.approx(b * p / r, rel=1e-10)
    assert kw[0, 0] == pytest.approx(0.0, abs=1e-12)  # no exogenous coupling: no feed-forward


@pytest.mark.parametrize("channel", list(_lq.CHANNELS))
def test_channel_gain_equals_python_control_lqr(channel):
    control = pytest.importorskip("control")
    m = _lq.channel_model(channel, OptimalParams())
    n, nu = m.B.shape
    Aa = np.block([[m.A, m.E], [np.zeros((nu, n)), -m.bandwidth * np.eye(nu)]])
    Ba = np.vstack([m.B, np.zeros((nu, nu))])
    Ca = np.hstack([m.Cz, m.Fz])
    K, _, _ = control.lqr(Aa, Ba, Ca.T @ Ca, m.R + m.Dz.T @ m.Dz, Ca.T @ m.Dz)
    kx, kw = _lq.lq_gain(m)
    np.testing.assert_allclose(np.hstack([kx, kw]), K, rtol=1e-6, atol=1e-9)
    # the closed loop is Hurwitz (the stabilising solution)
    assert np.all(np.linalg.eigvals(Aa - Ba @ K).real < 0)


def test_filters_equal_lsim_of_the_continuous_closed_loop():
    tr = _traj(2000)
    p = preset("optimal")
    res = cueing.run(p, tr)
    fs = cueing.scale_forces(tr.specific_force, p)
    ws = cueing.scale_rates(cueing.vehicle_euler_rates(tr.angular_velocity, tr.dt), p)
    cols = {"surge": ([fs[:, 0], ws[:, 1]], [0, 4]), "sway": ([fs[:, 1], ws[:, 0]], [1, 3]),
            "heave": ([fs[:, 2]], [2]), "yaw": ([ws[:, 2]], [5])}
    for ch, (u, pose_cols) in cols.items():
        cl = _lq.design(ch, p.family)
        _, y, _ = signal.lsim(signal.StateSpace(cl.A, cl.B, cl.C, cl.D),
                              np.column_stack(u), tr.t)
        y = y.reshape(tr.n, -1)
        for col, name in zip(pose_cols, [o for o in cl.outputs if o in ("pos", "ang")],
                             strict=True):
            ref = y[:, cl.outputs.index(name)]
            err = np.abs(res.pose[:, col] - ref).max() / np.abs(ref).max()
            assert err < 2e-3, (ch, name, err)


def test_streaming_equals_batch():
    tr = _traj(800)
    tr = Trajectory(tr.t, tr.specific_force + (0.4, -0.3, 0.2), tr.angular_velocity + 0.02)
    p = preset("optimal")
    batch = cueing.run(p, tr)
    s = cueing.stream(p, tr.dt)
    out = [s.step(f, w) for f, w in zip(tr.specific_force, tr.angular_velocity, strict=True)]
    np.testing.assert_allclose([o.pose for o in out], batch.pose, rtol=0, atol=1e-12)
    np.testing.assert_allclose([o.felt_specific_force for o in out],
                               batch.felt_specific_force, rtol=0, atol=1e-12)
    np.testing.assert_allclose([o.felt_angular_velocity for o in out],
                               batch.felt_angular_velocity, rtol=0, atol=1e-12)


def test_held_force_is_washed_out_to_the_closed_loop_dc_offset():
    """A held surge force: position settles at the DC gain of the continuous filter (not drift)."""
    n, rate = 12_000, 100.0
    t = np.arange(n) / rate
    f = np.zeros((n, 3))
    f[:, 0] = np.where(t >= 1.0, 1.0, 0.0)
    tr = Trajectory(t, f + F_REST, np.zeros((n, 3)))
    p = preset("optimal")
    res = cueing.run(p, tr)
    cl = _lq.design("surge", p.family)
    dc = -cl.C @ np.linalg.solve(cl.A, cl.B) + cl.D   # outputs x inputs at s = 0
    # the slowest pole is the canal's 1/30 rad/s: after 119 s within 1e-4 of the end value
    assert res.pose[-1, 0] == pytest.approx(dc[cl.outputs.index("pos"), 0], rel=1e-4)
    assert res.pose[-1, 4] == pytest.approx(dc[cl.outputs.index("ang"), 0], rel=1e-4)
    assert res.acceleration[-1, 0] == pytest.approx(0.0, abs=1e-6)


def test_check_lists_stable_factored_channels_with_the_closed_loop_poles():
    p = preset("optimal")
    rep = check_params(p)
    assert rep.stable
    for ch in _lq.CHANNELS:
        roots = np.concatenate([c.roots for c in rep.channels
                                if c.name.startswith(f"optimal.{ch}.")])
        poles = _lq.design(ch, p.family).poles()
        np.testing.assert_allclose(np.sort_complex(roots), np.sort_complex(poles), rtol=1e-6)


def test_validation_names_the_field():
    with pytest.raises(ParameterError, match=r"optimal\.position"):
        OptimalParams(position=(0.1, -0.1, 0.1))
    with pytest.raises(ParameterError, match=r"optimal\.bandwidth"):
        OptimalParams(bandwidth=0.0)
    with pytest.raises(ParameterError, match=r"bogus.*\[optimal\]"):
        WashoutParams.from_dict({"optimal": {"bogus": 1}})


def test_toml_round_trip_and_tuning_space(tmp_path):
    p = preset("optimal")
    path = tmp_path / "o.toml"
    p.to_toml(path)
    assert load_params(path).family == p.family
    space = ParameterSpace.default(p)
    assert "optimal.position.x" in space.names and "optimal.angle.y" in space.names
    x = space.from_params(p)
    x[space.names.index("optimal.position.z")] = 0.3
    assert space.to_params(x).family.position[2] == 0.3


def test_cli_simulate_and_check(capsys):
    assert main(["simulate", "--scenario", "step", "--params", "optimal", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["metrics"]["correlation"]["fx"] > 0.5
    assert main(["check", "--params", "optimal"]) == 0
    assert "optimal.surge.1" in capsys.readouterr().out


def test_a_weight_change_moves_the_filter_the_right_way():
    """Smaller position scale (heavier position weight): less excursion, same input."""
    tr = _traj(1500)
    p = preset("optimal")
    tight = dataclasses.replace(p, family=dataclasses.replace(p.family,
                                                             position=(0.02, 0.02, 0.02)))
    a = np.abs(cueing.run(p, tr).pose[:, :3]).max(axis=0)
    b = np.abs(cueing.run(tight, tr).pose[:, :3]).max(axis=0)
    assert np.all(b < a)


def test_scipy_are_residual_is_zero_for_the_surge_channel():
    m = _lq.channel_model("surge", OptimalParams())
    n, nu = m.B.shape
    Aa = np.block([[m.A, m.E], [np.zeros((nu, n)), -m.bandwidth * np.eye(nu)]])
    Ba = np.vstack([m.B, np.zeros((nu, nu))])
    Ca = np.hstack([m.Cz, m.Fz])
    Q, R = Ca.T @ Ca, m.R + m.Dz.T @ m.Dz
    P = linalg.solve_continuous_are(Aa, Ba, Q, R)
    res = Aa.T @ P + P @ Aa - P @ Ba @ np.linalg.solve(R, Ba.T @ P) + Q
    assert np.abs(res).max() < 1e-8 * max(1.0, np.abs(Q).max())
    kx, kw = _lq.lq_gain(m)
    np.testing.assert_allclose(np.hstack([kx, kw]), np.linalg.solve(R, Ba.T @ P), rtol=1e-8,
                               atol=1e-10)



@pytest.mark.parametrize("name", ["adaptive", "optimal", "nonlinear"])
def test_every_family_runs_in_the_real_time_loop(name):
    from washout.platform import platform_preset
    from washout.realtime import MotionPipeline

    loop = MotionPipeline(preset(name), platform_preset("research"), dt=0.01)
    outs = [loop.step((1.0, 0.5, -9.80665), (0.0, 0.0, 0.1)) for _ in range(50)]
    assert all(len(o.legs) == 6 and o.input_ok for o in outs)
    assert abs(outs[-1].commanded[0]) > 1e-4         # the surge cue moved the platform
    assert not loop.step((float("nan"), 0.0, -9.80665), (0.0, 0.0, 0.0)).input_ok


def test_compiled_state_space_equals_the_filter_bank():
    """The batch loop (each channel's discrete closed loop as one state space, from 3000
    samples on) against the second-order sections the streaming twin runs."""
    p = preset("optimal")
    tr = _traj(n=600)
    ref = p.family.run(p, tr, compiled=False)
    got = p.family.run(p, tr, compiled=True)
    for name in ("pose", "acceleration", "euler_rates", "tilt", "felt_specific_force"):
        a, b = getattr(got, name), getattr(ref, name)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, np.abs(b).max()),
                                   err_msg=name)


def test_newton_riccati_equals_scipys_schur_solver_across_the_tuning_bounds():
    """lq_gain (Hamiltonian guess refined by Newton) against solve_continuous_are on weight
    sets drawn across the default tuning bounds."""
    p = preset("optimal")
    space = ParameterSpace.default(p)
    b = space.bounds
    rng = np.random.default_rng(3)
    for _ in range(6):
        fam = space.to_params(b[:, 0] + rng.random(len(b)) * (b[:, 1] - b[:, 0])).family
        for ch in _lq.CHANNELS:
            m = _lq.channel_model(ch, fam)
            Aa, Ba, Q, R, N = _lq._augmented(m)
            P = linalg.solve_continuous_are(Aa, Ba, Q, R, s=N)
            ref = np.linalg.solve(R, Ba.T @ P + N.T)
            got = np.hstack(_lq.lq_gain(m))
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-8 * np.abs(ref).max())
