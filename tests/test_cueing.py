"""The cueing algorithm against closed forms and scipy.signal.lsim of the continuous model."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lsimref import lsim_columns
from scipy import signal

from washout import cueing, pipeline
from washout.conventions import F_REST, G
from washout.params import RotationalParams, TiltParams, TranslationalParams, WashoutParams, preset
from washout.trajectory import Trajectory


def _traj(f_dyn, w=None, rate=100.0):
    f_dyn = np.asarray(f_dyn, float)
    n = f_dyn.shape[0]
    t = np.arange(n) / rate
    w = np.zeros((n, 3)) if w is None else np.asarray(w, float)
    return Trajectory(t, f_dyn + F_REST, w)


def _smooth_random(n, rate, seed, scale):
    rng = np.random.default_rng(seed)
    sos = signal.butter(2, 1.0, fs=rate, output="sos")
    x = signal.sosfilt(sos, rng.standard_normal((n, 3)), axis=0)
    x *= scale / x.std(axis=0)
    ramp = np.minimum(1.0, np.arange(n) / (2 * rate))[:, None]  # start at rest
    return x * ramp


def _held_step(a, axis, rate=100.0, hold=40.0, pre=1.0):
    n = int((pre + hold) * rate)
    t = np.arange(n) / rate
    f = np.zeros((n, 3))
    f[:, axis] = np.where(t >= pre, a, 0.0)
    return _traj(f, rate=rate)


NO_TILT = WashoutParams(tilt=TiltParams(enabled=False))


@pytest.mark.parametrize("name", ["utias", "simona", "improved"])
def test_streaming_equals_batch(name):
    rate = 200.0
    n = 1500
    f = _smooth_random(n, rate, 1, 1.5)
    w = _smooth_random(n, rate, 2, 0.15)
    tr = _traj(f, w, rate)
    p = preset(name)
    batch = cueing.run(p, tr)
    stream = cueing.WashoutStream(p, tr.dt)
    outs = [stream.step(tr.specific_force[k], tr.angular_velocity[k]) for k in range(n)]
    pose = np.array([o.pose for o in outs])
    acc = np.array([o.acceleration for o in outs])
    rates = np.array([o.euler_rates for o in outs])
    np.testing.assert_allclose(pose, batch.pose, rtol=0, atol=1e-12)
    np.testing.assert_allclose(acc, batch.acceleration, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rates, batch.euler_rates, rtol=0, atol=1e-12)


def test_cueing_is_platform_motion_only():
    """Perception is downstream (washout.pipeline): cueing does not import it."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(cueing))
    names = {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom | ast.Import)
             for a in n.names} | {n.module for n in ast.walk(tree)
                                  if isinstance(n, ast.ImportFrom) and n.module}
    assert not any("perception" in str(m) for m in names)


@pytest.mark.parametrize("name", ["utias", "improved"])
def test_chunked_batch_equals_one_run(name):
    """WashoutBatch over uneven chunks, state carried, against one run."""
    rate = 100.0
    tr = _traj(_smooth_random(1200, rate, 11, 2.0), _smooth_random(1200, rate, 12, 0.15), rate)
    p = preset(name)
    one = cueing.run(p, tr)
    rates = cueing.vehicle_euler_rates(tr.angular_velocity, tr.dt)
    b = cueing.WashoutBatch(p, tr.dt)
    parts = [b.run(tr.t[s], tr.specific_force[s], rates[s])
             for s in (slice(0, 1), slice(1, 333), slice(333, 1000), slice(1000, 1200))]
    for k in ("pose", "acceleration", "euler_rates", "tilt"):
        np.testing.assert_allclose(np.concatenate([getattr(x, k) for x in parts]),
                                   getattr(one, k), rtol=0, atol=1e-12)


def test_run_batch_equals_streaming_for_each_candidate():
    """run_batch's vectorised stages against the independent pure-float streaming code."""
    tr = _traj(_smooth_random(800, 100.0, 3, 2.0), _smooth_random(800, 100.0, 4, 0.1))
    ps = [preset("utias"), preset("improved"), preset("simona")]
    for p, r in zip(ps, cueing.run_batch(ps, tr), strict=True):
        s = cueing.WashoutStream(p, tr.dt)
        pose = np.array([s.step(f, w).pose for f, w in zip(tr.specific_force,
                                                          tr.angular_velocity, strict=True)])
        np.testing.assert_allclose(pose, r.pose, rtol=0, atol=1e-12)


def test_streaming_equals_batch_from_a_moving_start_and_without_tilt():
    """A log that starts mid-manoeuvre (steady state of the first sample) and tilt off."""
    rate = 100.0
    f = _smooth_random(900, rate, 8, 1.0) + np.array([0.8, -0.4, 0.3])  # not at rest at t = 0
    w = _smooth_random(900, rate, 9, 0.1) + np.array([0.02, 0.0, -0.05])
    tr = _traj(f, w, rate)
    for p in (preset("improved"), dataclasses.replace(preset("utias"),
                                                      tilt=TiltParams(enabled=False))):
        batch = cueing.run(p, tr)
        s = cueing.WashoutStream(p, tr.dt)
        pose = np.array([s.step(a, b).pose for a, b in zip(tr.specific_force,
                                                          tr.angular_velocity, strict=True)])
        np.testing.assert_allclose(pose, batch.pose, rtol=0, atol=1e-12)
        if not p.tilt.enabled:
            assert np.all(batch.tilt == 0.0)


def test_translational_channel_matches_lsim_of_continuous_model():
    """Tilt off, no rotation: x(s) = HP(s)/s^2 * gain * f_x(s), against lsim."""
    rate = 1000.0
    f = _smooth_random(20_000, rate, 5, 1.0)
    p = dataclasses.replace(NO_TILT, force_gain=(0.7, 1.0, 1.0),
                            translational=TranslationalParams(order=3, omega_n=(2.5, 4, 4),
                                                              zeta=(0.8, 1, 1),
                                                              omega_b=(0.6, 0, 0)))
    tr = _traj(f, rate=rate)
    res = cueing.run(p, tr)
    wn, z, wb = 2.5, 0.8, 0.6
    # position = s / ((s^2 + 2 z wn s + wn^2)(s + wb)) * a
    num = [1.0, 0.0]
    den = np.polymul([1, 2 * z * wn, wn**2], [1, wb])
    # acceleration = s^3 / (...) * a; both in one lsim call
    x_ref, a_ref = lsim_columns([(num, den), ([1, 0, 0, 0], den)],
                                np.repeat(0.7 * f[:, :1], 2, axis=1), tr.t).T
    assert np.max(np.abs(res.pose[:, 0] - x_ref)) < 1e-4 * np.max(np.abs(x_ref))
    assert np.max(np.abs(res.acceleration[:, 0] - a_ref)) < 1e-3 * np.max(np.abs(a_ref))


def test_rotational_channel_matches_lsim():
    rate = 500.0
    w = np.zeros((10_000, 3))
    w[:, 2] = _smooth_random(10_000, rate, 6, 0.2)[:, 0]  # yaw only: Euler rate = body rate
    p = dataclasses.replace(preset("utias"), rate_gain=(1, 1, 0.5),
                            rotational=RotationalParams(order=2, omega_n=(1, 1, 0.8),
                                                        zeta=(1, 1, 0.7)))
    tr = _traj(np.zeros((10_000, 3)), w, rate)
    res = cueing.run(p, tr)
    _, yaw_ref, _ = signal.lsim(([1, 0], [1, 2 * 0.7 * 0.8, 0.64]), 0.5 * w[:, 2], tr.t)
    assert np.max(np.abs(res.pose[:, 5] - yaw_ref)) < 1e-4 * np.max(np.abs(yaw_ref))
    # a pure yaw of a level cab is felt as the same body yaw rate
    _, w_felt = pipeline.felt(res.acceleration, res.pose[:, 3:], res.euler_rates)
    np.testing.assert_allclose(w_felt[:, 2], res.euler_rates[:, 2], atol=1e-15)


def test_held_surge_step_washes_out_and_tilts():
    """A held 2 m/s^2 surge step: the platform returns near x = 0 and pitches to asin(f/g)."""
    p = dataclasses.replace(preset("utias"), force_gain=(0.5, 1, 1))
    tr = _held_step(2.0, 0, hold=60.0)
    res = cueing.run(p, tr)
    assert abs(res.pose[-1, 0]) < 2e-3
    assert res.pose[-1, 4] == pytest.approx(math.asin(0.5 * 2.0 / G), abs=1e-6)
    # and the occupant then feels the scaled surge force as sustained specific force
    f_felt, _ = pipeline.felt(res.acceleration, res.pose[:, 3:], res.euler_rates)
    assert f_felt[-1, 0] == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("axis", [0, 2])
def test_third_order_returns_to_neutral_second_order_keeps_offset(axis):
    a = 1.5
    tr = _held_step(a, axis, rate=200.0, hold=80.0)
    wn = 2.5 if axis == 0 else 4.0
    second = dataclasses.replace(NO_TILT, translational=TranslationalParams(order=2))
    third = dataclasses.replace(
        NO_TILT, translational=TranslationalParams(order=3, omega_b=(0.5, 0.5, 0.5)))
    x2 = cueing.run(second, tr).pose[:, axis]
    x3 = cueing.run(third, tr).pose[:, axis]
    # closed form: the second-order position settles at a / wn^2 (z down: +a in z is down)
    assert x2[-1] == pytest.approx(a / wn**2, rel=1e-6)
    assert abs(x3[-1]) < 1e-8
    assert abs(x3).max() > 0.05  # it did move


def test_rate_limit_helper_matches_loop():
    rng = np.random.default_rng(0)
    cmd = np.cumsum(rng.normal(size=(300, 7)), axis=0)
    out = cueing.rate_limit(cmd, 0.3)
    assert np.all(np.abs(np.diff(out, axis=0)) <= 0.3 + 1e-12)
    few = cueing.rate_limit(cmd[:, :2], 0.3)
    np.testing.assert_array_equal(few, out[:, :2])


@settings(max_examples=25, deadline=None)
@given(
    amp=st.floats(0.0, 30.0), wamp=st.floats(0.0, 3.0), seed=st.integers(0, 2**16),
    rate_deg=st.floats(0.5, 10.0), name=st.sampled_from(["utias", "simona", "improved"]),
)
def test_bounded_input_gives_finite_output_and_tilt_rate_limit_holds(amp, wamp, seed, rate_deg,
                                                                     name):
    rng = np.random.default_rng(seed)
    n = 400
    f = rng.uniform(-amp, amp, (n, 3))
    w = rng.uniform(-wamp, wamp, (n, 3))
    p = preset(name)
    p = dataclasses.replace(p, tilt=dataclasses.replace(p.tilt,
                                                        rate_limit=math.radians(rate_deg)))
    tr = _traj(f, w)
    res = cueing.run(p, tr)
    for arr in (res.pose, res.acceleration, res.euler_rates):
        assert np.all(np.isfinite(arr))
    step = np.abs(np.diff(res.tilt, axis=0)).max()
    assert step <= math.radians(rate_deg) * tr.dt * (1 + 1e-9)
    if math.isfinite(p.tilt.accel_limit):  # improved: its tilt acceleration limit holds too
        dstep = np.abs(np.diff(res.tilt, 2, axis=0)).max()
        assert dstep <= p.tilt.accel_limit * tr.dt**2 * (1 + 1e-9) + 1e-15


def test_initial_attitude_starts_the_vehicle_attitude_integration():
    """A banked vehicle yawing at r: Euler rates (closed form, constant bank phi and pitch 0):
    yaw' = r cos(phi), pitch' = -r sin(phi); starting level would give yaw' = r, pitch' = 0."""
    n, rate, phi, r = 200, 100.0, 0.3, 0.2
    w = np.tile([0.0, r * math.sin(phi), r * math.cos(phi)], (n, 1))  # steady banked turn
    tr = Trajectory(np.arange(n) / rate, np.tile(F_REST, (n, 1)), w,
                    initial_attitude=(phi, 0.0, 0.0))
    d = cueing.vehicle_euler_rates(tr.angular_velocity, tr.dt, tr.initial_attitude)
    np.testing.assert_allclose(d[:, 0], 0.0, atol=1e-12)   # the bank holds
    np.testing.assert_allclose(d[:, 1], 0.0, atol=1e-12)   # no pitching
    np.testing.assert_allclose(d[:, 2], r, atol=1e-12)      # the heading turns at r
    level = cueing.vehicle_euler_rates(tr.angular_velocity, tr.dt)
    assert abs(level[0, 1] - r * math.sin(phi)) < 1e-12    # taken as level: spurious pitch
    s = cueing.WashoutStream(preset("utias"), tr.dt, initial_attitude=tr.initial_attitude)
    b = cueing.run(preset("utias"), tr)
    pose = np.array([s.step(f, ww).pose for f, ww in zip(tr.specific_force, w, strict=True)])
    np.testing.assert_allclose(pose, b.pose, atol=1e-12)


@pytest.mark.parametrize("name", ["utias", "simona", "improved"])
def test_closed_form_sections_equal_the_zpk_route(name):
    """design_sections (bilinear per section) against washout.filters' zeros/poles/gain
    route: the same frequency response, the same output, zeros exactly at z = 1."""
    p = preset(name)
    dt = 0.005
    a, b = cueing.FilterBank.design(p, dt), cueing.FilterBank.design_zpk(p, dt)
    w = np.logspace(-3, math.log10(0.9 * math.pi / dt), 200)
    x = np.random.default_rng(0).standard_normal(4000)
    for key in ("trans_acc", "trans_pos", "tilt_lp", "rot_rate", "rot_ang"):
        for fa, fb in zip(getattr(a, key), getattr(b, key), strict=True):
            np.testing.assert_allclose(fa.freqresp(w), fb.freqresp(w), rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(fa.run(x)[0], fb.run(x)[0], rtol=0,
                                       atol=1e-9 * np.abs(fb.run(x)[0]).max())
            if key in ("trans_acc", "rot_rate"):
                assert fa.dc_gain() == 0.0


def test_a_soft_input_limit_runs_the_pure_batch_and_matches_the_stream():
    """The compiled cueing pass has no soft limit: WashoutBatch falls back to its pure stages,
    which apply it as WashoutStream does."""
    p = dataclasses.replace(preset("improved"), soft_limit=(1.0, 1.5, 2.0))
    assert not cueing.fused_supports(p) and cueing.fused_supports(preset("improved"))
    tr = _traj(_smooth_random(600, 100.0, 21, 3.0), _smooth_random(600, 100.0, 22, 0.1))
    batch = cueing.run(p, tr)
    s = cueing.WashoutStream(p, tr.dt)
    pose = np.array([s.step(f, w).pose for f, w in zip(tr.specific_force,
                                                      tr.angular_velocity, strict=True)])
    np.testing.assert_allclose(pose, batch.pose, rtol=0, atol=1e-12)
    assert not np.allclose(batch.pose, cueing.run(preset("improved"), tr).pose)
