"""Compiled kernels: equal to the pure implementations (1e-12) and to independent references
(closed forms, scipy's rotations, numpy's interpolation, forward kinematics, scipy.signal.lsim)."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal
from scipy.spatial.transform import Rotation

from washout import cueing, fuzzy, kernels, pipeline
from washout.conventions import F_REST, G
from washout.errors import ParameterError, TrajectoryError
from washout.filters import highpass, integrator, lowpass2
from washout.params import preset
from washout.platform import (
    PoseLimiter,
    forward_kinematics,
    head_pose,
    joint_pose,
    leg_lengths,
    limit_pose,
    platform_preset,
)
from washout.realtime import MotionPipeline
from washout.trajectory import Trajectory

TOL = 1e-12
SETTINGS = settings(max_examples=10, deadline=None)


# -- vehicle attitude --------------------------------------------------------------------------

@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 400),
       dt=st.floats(1e-4, 0.05), e0=st.tuples(*[st.floats(-0.6, 0.6)] * 3))
def test_euler_rates_equal_pure(seed, n, dt, e0):
    w = np.random.default_rng(seed).normal(0.0, 0.8, (n, 3))
    np.testing.assert_allclose(kernels.vehicle_euler_rates(w, dt, e0),
                               cueing.vehicle_euler_rates(w, dt, e0), rtol=0, atol=TOL)


def _closed_form_attitude(w, euler0, t):
    """Z-Y-X Euler angles after rotating at constant body rate w for t: R(t) = R0 exp(t [w]x)."""
    r0 = Rotation.from_euler("ZYX", [euler0[2], euler0[1], euler0[0]])
    yaw, pitch, roll = (r0 * Rotation.from_rotvec(np.multiply.outer(t, w))).as_euler("ZYX").T
    return np.stack([roll, pitch, yaw], axis=-1)


def test_attitude_converges_to_closed_form_at_first_order():
    """Forward Euler of the Euler rates tends to the exact attitude of a constant body rate,
    with error proportional to dt."""
    w = np.array([0.3, -0.2, 0.5])
    e0 = (0.1, -0.15, 0.2)
    errs = []
    for dt in (2e-3, 1e-3):
        n = int(round(2.0 / dt))
        d = kernels.vehicle_euler_rates(np.tile(w, (n, 1)), dt, e0)
        att = np.asarray(e0) + dt * np.cumsum(d, axis=0)  # attitude after each sample
        exact = _closed_form_attitude(w, e0, dt * np.arange(1, n + 1))
        errs.append(np.abs(att - exact).max())
    assert errs[1] < 2e-3
    assert 1.8 < errs[0] / errs[1] < 2.2  # first order


def test_pure_roll_rate_is_exact():
    d = kernels.vehicle_euler_rates(np.tile([0.7, 0.0, 0.0], (50, 1)), 0.01)
    np.testing.assert_array_equal(d, np.tile([0.7, 0.0, 0.0], (50, 1)))


def test_euler_rates_bad_shape():
    with pytest.raises(TrajectoryError, match=r"expected shape \(N, 3\)"):
        kernels.vehicle_euler_rates(np.zeros((4, 2)), 0.01)


# -- rate limiter ------------------------------------------------------------------------------

@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 300), k=st.integers(1, 30),
       with_initial=st.booleans())
def test_rate_limit_equals_pure(seed, n, k, with_initial):
    rng = np.random.default_rng(seed)
    cmd = rng.normal(0.0, 1.0, (n, k)).cumsum(axis=0)
    step = rng.uniform(0.01, 1.0, k)
    init = rng.normal(0.0, 1.0, k) if with_initial else None
    np.testing.assert_allclose(kernels.rate_limit(cmd, step, init),
                               cueing.rate_limit(cmd, step, init), rtol=0, atol=TOL)
    np.testing.assert_allclose(kernels.rate_limit(cmd[:, 0], 0.2),
                               cueing.rate_limit(cmd[:, 0], 0.2), rtol=0, atol=TOL)


def test_rate_limit_closed_form_on_a_step():
    """A step of height A at sample k0 is followed by a ramp m * (k - k0 + 1), capped at A;
    the first output is the first command."""
    n, k0, A, m = 200, 20, 1.3, 0.025
    cmd = np.where(np.arange(n) >= k0, A, 0.0)
    k = np.arange(n)
    expected = np.where(k >= k0, np.minimum(A, m * (k - k0 + 1)), 0.0)
    np.testing.assert_allclose(kernels.rate_limit(cmd, m), expected, rtol=0, atol=1e-12)
    down = kernels.rate_limit(-cmd, m, initial=[0.5])
    np.testing.assert_allclose(down[:5], 0.5 - m * np.arange(1, 6), atol=1e-12)


# -- fuzzy gain --------------------------------------------------------------------------------

FUZZY = [fuzzy.FuzzyParams(),
         fuzzy.FuzzyParams(threshold=0.8, k_max=1.6, input_centres=(0.0, 0.3, 1.0),
                           output_levels=(0.0, 0.2, 1.0))]


@pytest.mark.parametrize("fp", FUZZY)
@SETTINGS
@given(seed=st.integers(0, 2**32 - 1))
def test_fuzzy_equals_pure(fp, seed):
    a = np.random.default_rng(seed).normal(0.0, 1.5, (200, 3))
    a[0, 0], a[1, 1], a[2, 2] = 0.0, fp.threshold, np.inf
    arr = kernels.fuzzy_arrays(fp)
    step = fuzzy.FuzzyGainStepper(fp)
    got = kernels.fuzzy_apply(a, *arr)
    np.testing.assert_allclose(got, fuzzy.apply(a, fp), rtol=0, atol=TOL)
    np.testing.assert_allclose(kernels.fuzzy_gain(a, *arr), fuzzy.gain(a, fp), rtol=0, atol=TOL)
    np.testing.assert_allclose(got.ravel(), [step.step(v) for v in a.ravel()], rtol=0, atol=TOL)


@pytest.mark.parametrize("fp", FUZZY)
def test_fuzzy_is_interpolation_of_singletons(fp):
    """With the triangular partition, the defuzzified gain is the piecewise-linear
    interpolation of (centres, gains) at u = clip(1 - |a|/T, 0, 1) (module docstring)."""
    a = np.linspace(-2.5 * fp.threshold, 2.5 * fp.threshold, 1001)
    u = np.clip(1.0 - np.abs(a) / fp.threshold, 0.0, 1.0)
    expected = np.interp(u, fp.input_centres, fp.gains)
    np.testing.assert_allclose(kernels.fuzzy_gain(a, *kernels.fuzzy_arrays(fp)), expected,
                               rtol=0, atol=1e-12)


def test_fuzzy_published_defaults_and_nan():
    """The values the fuzzy module states for its defaults (fuzzy.py docstring)."""
    arr = kernels.fuzzy_arrays(fuzzy.FuzzyParams())
    got = kernels.fuzzy_gain([0.0, 0.15, 0.3, 0.75, 1.125, 1.5, 4.0, np.nan], *arr)
    np.testing.assert_allclose(got[:7], [2.0, 1.88, 1.76, 1.4, 1.15, 1.0, 1.0], atol=1e-12)
    assert math.isnan(got[7])


# -- platform ----------------------------------------------------------------------------------

def _offset(P, off=(0.05, -0.03, -0.9)):
    return dataclasses.replace(P, head_offset=off)


@pytest.fixture(scope="module", params=["research", "diy"])
def platform(request):
    return platform_preset(request.param)


def _poses(P, seed, n, spread):
    return np.random.default_rng(seed).normal(0.0, spread, (n, 6)) * np.asarray(P.excursion)


def _ik(P, q):
    a = kernels.platform_arrays(P)
    return kernels.leg_lengths(a.base_joints, a.platform_joints, a.neutral_height, q)


def _limit(P, q):
    a = kernels.platform_arrays(P)
    return kernels.limit_pose(a.base_joints, a.platform_joints, a.neutral_height, a.excursion,
                              a.lo, a.hi, q)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), spread=st.floats(0.05, 2.0))
def test_ik_and_limiter_equal_pure(platform, seed, spread):
    P = platform
    q = _poses(P, seed, 300, spread)
    np.testing.assert_allclose(_ik(P, q), leg_lengths(P, q), rtol=0, atol=TOL)
    out, acted, scale = _limit(P, q)
    ref = limit_pose(P, q)
    np.testing.assert_allclose(out, ref.pose, rtol=0, atol=TOL)
    np.testing.assert_array_equal(acted, ref.acted)
    np.testing.assert_allclose(scale, ref.scale, rtol=0, atol=TOL)
    lim = PoseLimiter(P)
    stream = np.array([lim.step(v)[0] for v in q[:60]])
    np.testing.assert_allclose(out[:60], stream, rtol=0, atol=TOL)


def test_ik_closed_form_neutral_and_heave(platform):
    """All legs are sqrt(d^2 + (h - z)^2) at heave z (geometry module docstring)."""
    P = platform
    z = np.linspace(-0.1, 0.1, 21)
    q = np.zeros((z.size, 6))
    q[:, 2] = z
    expected = np.hypot(P.horizontal_offset(), P.neutral_height - z)
    np.testing.assert_allclose(_ik(P, q), np.repeat(expected[:, None], 6, axis=1), atol=1e-12)
    np.testing.assert_allclose(_ik(P, np.zeros((1, 6))), P.neutral_leg_length(), atol=1e-12)


def test_ik_inverts_forward_kinematics(platform):
    q = _poses(platform, 3, 50, 0.2)
    np.testing.assert_allclose(forward_kinematics(platform, _ik(platform, q)), q, atol=1e-9)


def test_limiter_closed_form_heave(platform):
    """With the excursions out of the way, an unreachable heave up is pulled back to the z at
    which every leg is at leg_max - margin: h - sqrt(hi^2 - d^2); a reachable pose passes."""
    P = dataclasses.replace(platform, excursion=(5.0, 5.0, 5.0, 3.0, 3.0, 3.0))  # <= pi rad
    a = kernels.platform_arrays(P)
    q = np.array([[0.0, 0.0, -1.0, 0.0, 0.0, 0.0], [0.01, 0.0, 0.0, 0.0, 0.02, 0.0]])
    out, acted, _ = _limit(P, q)
    z = P.neutral_height - math.sqrt(a.hi ** 2 - P.horizontal_offset() ** 2)
    np.testing.assert_allclose(out[0], [0, 0, z, 0, 0, 0], atol=1e-9)
    np.testing.assert_array_equal(out[1], q[1])
    assert acted.tolist() == [True, False]


def test_limiter_output_is_on_the_boundary(platform):
    """Limited poses lie on the ray toward neutral, inside every limit, with the worst leg (or
    an excursion) at its limit; checked with the pure IK."""
    P = platform
    q = _poses(P, 5, 400, 1.0)
    out, acted, scale = _limit(P, q)
    a = kernels.platform_arrays(P)
    L = leg_lengths(P, out)
    gap = np.minimum(L - a.lo, a.hi - L).min(axis=1)
    assert np.all(gap >= -1e-12)
    exc = np.abs(out) / np.asarray(P.excursion)
    on_limit = (gap < 1e-8) | (exc.max(axis=1) > 1 - 1e-12)
    assert np.all(on_limit[acted])
    np.testing.assert_allclose(out[acted], scale[acted, None] * q[acted], atol=1e-12)


def test_offset_poses_equal_pure_and_invert(platform):
    P = _offset(platform)
    q = _poses(P, 7, 100, 0.5)
    j = kernels.joint_pose(q, P.head_offset)
    np.testing.assert_allclose(j, joint_pose(P, q), rtol=0, atol=TOL)
    np.testing.assert_allclose(kernels.head_pose(j, P.head_offset), head_pose(P, j),
                               rtol=0, atol=TOL)
    np.testing.assert_allclose(kernels.head_pose(j, P.head_offset), q, atol=1e-12)


def test_platform_kernels_bad_input(platform):
    a = kernels.platform_arrays(platform)
    with pytest.raises(TrajectoryError, match="finite"):
        kernels.limit_pose(a.base_joints, a.platform_joints, a.neutral_height, a.excursion,
                           a.lo, a.hi, np.full((2, 6), np.nan))
    with pytest.raises(TrajectoryError, match=r"expected shape \(N, 6\)"):
        kernels.leg_lengths(a.base_joints, a.platform_joints, a.neutral_height, np.zeros(6))


# -- the fused streaming step ------------------------------------------------------------------

def _variant(name, fuzzy_on=None, tilt=True, orders=None):
    p = preset(name)
    if fuzzy_on is not None:
        p = p.with_fuzzy(fuzzy_on)
    if not tilt:
        p = dataclasses.replace(p, tilt=dataclasses.replace(p.tilt, enabled=False))
    if orders is not None:
        p = p.with_orders(*orders)
    return p


def _inputs(seed, n, scale, start_at_rest=False, bad=True):
    """Random vehicle motion (a random walk plus noise) with dropped and clipped samples."""
    rng = np.random.default_rng(seed)
    f = rng.normal(0.0, 1.0, (n, 3)).cumsum(axis=0) * (0.05 * scale) + rng.normal(
        0.0, 0.5 * scale, (n, 3))
    w = rng.normal(0.0, 0.2 * scale, (n, 3)).cumsum(axis=0) * 0.1
    if start_at_rest:
        f[0], w[0] = 0.0, 0.0
    f[:, 2] -= G
    if bad and n > 40:
        f[rng.integers(1, n, 3), rng.integers(0, 3, 3)] = np.nan
        w[n // 2:n // 2 + 30, 1] = np.inf          # longer than hold_time at 100 Hz
        f[rng.integers(1, n), 0] = 80.0             # clipped at 5 g
    return f, w


def _compare(pipe, step, f, w):
    limited = 0
    for fk, wk in zip(f, w, strict=True):
        a, b = pipe.step(fk, wk), step.step(fk, wk)
        for name in ("pose", "legs", "commanded", "felt_specific_force",
                     "felt_angular_velocity"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=TOL,
                                       err_msg=name)
        assert (b.limited, b.input_ok) == (a.limited, a.input_ok)
        limited += a.limited
    assert (step.n_limited, step.n_bad_input) == (pipe.n_limited, pipe.n_bad_input)
    return limited


VARIANTS = [
    ("utias", None, True, None),
    ("improved", None, True, None),
    ("improved", False, True, (2, 1)),
    ("utias", True, False, (3, 2)),
    ("simona", None, True, (2, 2)),
    ("improved", True, True, (3, 1)),
]


@pytest.mark.parametrize(("variant", "offset"), [  # the random test below covers every variant
    (v, (0.05, -0.03, -0.9) if i % 2 else (0.0, 0.0, 0.0)) for i, v in enumerate(VARIANTS[:4])])
def test_compiled_step_equals_motion_pipeline(variant, offset):
    p = _variant(*variant)
    P = _offset(platform_preset("research"), offset)
    gentle, strong = _inputs(11, 150, 0.1, bad=False), _inputs(12, 200, 4.0)
    f, w = (np.concatenate([a, b]) for a, b in zip(gentle, strong, strict=True))
    n_lim = _compare(MotionPipeline(p, P, 0.01, compiled=False, envelope=False),
                     kernels.CompiledStep(p, P, 0.01), f, w)
    assert 0 < n_lim < 350  # the limiter acted on part of the run


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), variant=st.sampled_from(VARIANTS),
       offset=st.booleans(), scale=st.floats(0.05, 3.0), rest=st.booleans(),
       dt=st.sampled_from([0.001, 0.004, 0.01]), platform_name=st.sampled_from(["research",
                                                                               "diy"]))
def test_compiled_step_equals_motion_pipeline_random(seed, variant, offset, scale, rest, dt,
                                                     platform_name):
    p = _variant(*variant)
    P = platform_preset(platform_name)
    if offset:
        P = _offset(P, (0.02, 0.01, -0.6))
    f, w = _inputs(seed, 120, scale, start_at_rest=rest)
    _compare(MotionPipeline(p, P, dt, compiled=False, envelope=False),
             kernels.CompiledStep(p, P, dt), f, w)


@pytest.mark.parametrize("e0", [(0.0, 0.0, 0.0), (0.2, -0.1, 0.5)])
def test_compiled_step_initial_attitude(e0):
    """From a tilted vehicle attitude: WashoutStream started there, then limiter and IK."""
    p, P = preset("improved"), platform_preset("research")
    f, w = _inputs(5, 300, 1.0, bad=False)
    stream = cueing.WashoutStream(p, 0.01, e0)
    lim = PoseLimiter(P)
    step = kernels.CompiledStep(p, P, 0.01, e0)
    for fk, wk in zip(f, w, strict=True):
        cue = stream.step(fk, wk)
        pose, acted = lim.step(cue.pose)
        out = step.step_array(fk, wk)
        np.testing.assert_allclose(out[kernels.OUT_COMMANDED], cue.pose, rtol=0, atol=TOL)
        np.testing.assert_allclose(out[kernels.OUT_POSE], pose, rtol=0, atol=TOL)
        np.testing.assert_allclose(out[kernels.OUT_LEGS], lim.leg_lengths(pose), rtol=0,
                                   atol=TOL)
        np.testing.assert_allclose(out[kernels.OUT_ACC], cue.acceleration, rtol=0, atol=TOL)
        np.testing.assert_allclose(out[kernels.OUT_RATES], cue.euler_rates, rtol=0, atol=TOL)
        assert bool(out[kernels.OUT_LIMITED]) == acted


def test_compiled_step_linear_channels_equal_lsim():
    """Small surge force and roll rate, tilt off, fuzzy off: the surge position is the
    continuous HP(s)/s^2 of the scaled force and the roll angle HP(s)/s of the scaled roll rate
    (scipy.signal.lsim), with the limiter inactive."""
    p = _variant("utias", tilt=False)
    dt, n = 0.001, 8000
    t = dt * np.arange(n)
    fx = 0.3 * np.sin(1.3 * t) * np.sin(0.4 * t)
    wx = 0.02 * np.sin(0.9 * t) ** 2
    step = kernels.CompiledStep(p, platform_preset("research"), dt)
    out = np.array([step.step_array((fx[k], 0.0, -G), (wx[k], 0.0, 0.0)) for k in range(n)])
    assert not out[:, kernels.OUT_LIMITED].any()
    tp, rp = p.translational, p.rotational
    pos = (highpass(tp.order, tp.omega_n[0], tp.zeta[0], tp.omega_b[0]) * integrator(2))
    ang = (highpass(rp.order, rp.omega_n[0], rp.zeta[0]) * integrator(1))
    for zpk, u, col in ((pos.cancel_origin(), p.force_gain[0] * fx, 0),
                        (ang.cancel_origin(), p.rate_gain[0] * wx, 3)):
        _, y, _ = signal.lsim((zpk.z, zpk.p, zpk.k), u, t)
        got = out[:, kernels.OUT_POSE][:, col]
        assert np.abs(got - y).max() < 1e-4 * np.abs(y).max()
        assert np.abs(y).max() > 1e-3


def test_compiled_step_refuses_other_families():
    from washout.params import CueingFamily

    class Other(CueingFamily):
        section = "other"

    p = dataclasses.replace(preset("utias"), family=Other())
    assert not kernels.supports(p) and kernels.supports(preset("utias"))
    with pytest.raises(ParameterError, match="family"):
        kernels.CompiledStep(p, platform_preset("research"), 0.01)


def test_compiled_step_odd_input_is_a_dropped_sample():
    p, P = preset("utias"), platform_preset("research")
    pipe = MotionPipeline(p, P, 0.01, compiled=False, envelope=False)
    step = kernels.CompiledStep(p, P, 0.01)
    samples = [((0.5, 0.0, -G), (0.0, 0.0, 0.0)), (("x", 0.0, -G), (0.0, 0.0, 0.0)),
               ((0.1, 0.2), (0.0, 0.0, 0.0)), (None, (0.0, 0.0, 0.0)),
               (("0.3", 0.0, -G), (0.0, 0.0, 0.01)), ((0.1, 0.2, -G, 0.0), (0.0, 0.0))]
    for f, w in samples:
        a, b = pipe.step(f, w), step.step(f, w)
        assert a.input_ok == b.input_ok
        np.testing.assert_allclose(b.legs, a.legs, rtol=0, atol=TOL)


# -- the fused batch cueing stage ----------------------------------------------------------

def _trajectory(seed, n, rate, scale=1.5, rest=True):
    """Smooth random vehicle motion (as test_cueing), optionally not starting at rest."""
    rng = np.random.default_rng(seed)
    sos = signal.butter(2, 1.0, fs=rate, output="sos")
    x = signal.sosfilt(sos, rng.standard_normal((n, 6)), axis=0)
    x *= np.array([scale] * 3 + [0.1 * scale] * 3) / x.std(axis=0)
    if rest:
        x *= np.minimum(1.0, np.arange(n) / (2 * rate))[:, None]
    else:
        x += rng.normal(0.0, 0.5, 6) * np.array([1, 1, 1, 0.1, 0.1, 0.1])
    return Trajectory(np.arange(n) / rate, x[:, :3] + F_REST, x[:, 3:],
                      initial_attitude=(0.05, -0.02, 0.3))


CUEING_FIELDS = ("pose", "acceleration", "euler_rates", "tilt", "felt_specific_force",
                 "felt_angular_velocity")


@pytest.mark.parametrize("variant", VARIANTS)
def test_cueing_kernel_equals_pure(variant):
    p = _variant(*variant)
    for rest in (True, False):
        tr = _trajectory(1, 1500, 100.0, rest=rest)
        ref, got = cueing.run(p, tr), kernels.run_cueing(p, tr)
        for name in CUEING_FIELDS:
            np.testing.assert_allclose(getattr(got, name), getattr(ref, name), rtol=0,
                                       atol=TOL, err_msg=name)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), variant=st.sampled_from(VARIANTS),
       cuts=st.lists(st.integers(0, 400), max_size=4))
def test_cueing_kernel_chunked_equals_one_run(seed, variant, cuts):
    """Filter and tilt state carried across chunks (and the attitude across vehicle-rate
    chunks): any split gives the one-run result exactly."""
    p = _variant(*variant)
    tr = _trajectory(seed, 400, 200.0, rest=False)
    k = kernels.CueingKernel(p, tr.dt)
    vr = kernels.vehicle_euler_rates(tr.angular_velocity, tr.dt, tr.initial_attitude)
    whole, _ = k.run(tr.specific_force, vr)
    edges = [0, *sorted(cuts), tr.n]
    state, att, parts, rates = None, tr.initial_attitude, [], []
    for a, b in zip(edges, edges[1:], strict=False):
        r, att = kernels.vehicle_euler_rates(tr.angular_velocity[a:b], tr.dt, att,
                                             return_attitude=True)
        rates.append(r)
        out, state = k.run(tr.specific_force[a:b], r, state)
        parts.append(out)
    np.testing.assert_array_equal(np.concatenate(rates), vr)
    for name in CUEING_FIELDS:
        np.testing.assert_array_equal(np.concatenate([getattr(o, name) for o in parts]),
                                      getattr(whole, name), err_msg=name)


def test_cueing_kernel_linear_channels_equal_lsim():
    """Small slow surge force, tilt on (scipy.signal.lsim of the continuous models): the tilt
    pitch is asin(LP(s) f / G), the rate limit inactive; the surge position is HP(s)/s^2 of the
    inertial surge acceleration cos(pitch) f - G sin(pitch), what tilting leaves to translate."""
    p = preset("utias")
    rate, n = 1000.0, 10000
    t = np.arange(n) / rate
    fx = 0.3 * np.sin(0.5 * t) ** 2
    tr = Trajectory(t, np.stack([fx, 0 * t, 0 * t], axis=1) + F_REST, np.zeros((n, 3)))
    out = kernels.run_cueing(p, tr)
    u = p.force_gain[0] * fx
    tp, lp = p.translational, p.tilt
    low = lowpass2(lp.omega_n[0], lp.zeta[0])
    _, y, _ = signal.lsim((low.z, low.p, low.k), u, t)
    pitch = np.arcsin(y / G)
    assert np.abs(np.diff(pitch)).max() * rate < 0.5 * lp.rate_limit  # limiter inactive
    np.testing.assert_allclose(out.tilt[:, 1], pitch, rtol=0, atol=1e-5 * np.abs(pitch).max())
    pos = (highpass(tp.order, tp.omega_n[0], tp.zeta[0], tp.omega_b[0])
           * integrator(2)).cancel_origin()
    _, x, _ = signal.lsim((pos.z, pos.p, pos.k), np.cos(pitch) * u - G * np.sin(pitch), t)
    assert np.abs(x).max() > 1e-3
    assert np.abs(out.pose[:, 0] - x).max() < 1e-4 * np.abs(x).max()


def test_cueing_kernel_bad_input():
    k = kernels.CueingKernel(preset("utias"), 0.01)
    f = np.tile(F_REST, (5, 1))
    with pytest.raises(TrajectoryError, match="finite"):
        k.run(np.where(np.arange(5)[:, None] == 2, np.nan, f), np.zeros((5, 3)))
    with pytest.raises(TrajectoryError, match="cueing state"):
        k.run(f, np.zeros((5, 3)), state=np.zeros(3))
    with pytest.raises(TrajectoryError, match="Euler rates"):
        k.run(f, np.zeros((4, 3)))


@pytest.mark.parametrize("off", [(0.0, 0.0, 0.0), (0.05, -0.03, -0.9)])
@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.floats(0.05, 1.5))
def test_platform_stage_equals_pure_chain(platform, off, seed, spread):
    P = _offset(platform, off)
    q = _poses(P, seed, 200, spread)
    a = kernels.platform_arrays(P)
    got = kernels.platform_stage(a.base_joints, a.platform_joints, a.neutral_height,
                                 a.excursion, a.lo, a.hi, a.head_offset, q)
    joint = joint_pose(P, q)
    lim = limit_pose(P, joint)
    for name, ref in (("joint", lim.pose), ("pose", head_pose(P, lim.pose)),
                      ("legs", leg_lengths(P, lim.pose)), ("scale", lim.scale),
                      ("legs_commanded", leg_lengths(P, joint))):
        np.testing.assert_allclose(getattr(got, name), ref, rtol=0, atol=TOL, err_msg=name)
    np.testing.assert_array_equal(got.acted, lim.acted)


@pytest.mark.parametrize("variant", VARIANTS[:4])
def test_cueing_kernel_is_the_twin_of_the_streaming_washout(variant):
    """Batch and streaming compiled washout agree exactly at 1 kHz, with WashoutStream too
    (cueing.run's einsum may round the inertial rotation differently: see CueingKernel)."""
    p = _variant(*variant)
    tr = _trajectory(4, 1200, 1000.0, scale=2.0, rest=False)
    batch = kernels.run_cueing(p, tr)
    stream = cueing.WashoutStream(p, tr.dt, tr.initial_attitude)
    step = kernels.CompiledStep(p, platform_preset("research"), tr.dt, tr.initial_attitude)
    for k in range(0, tr.n):
        f, w = tr.specific_force[k], tr.angular_velocity[k]
        cue, out = stream.step(f, w), step.step_array(f, w)
        if k % 7 == 0:  # every sample steps; compare a subset to keep the test fast
            np.testing.assert_array_equal(batch.pose[k], cue.pose)
            # the felt motion is the pipeline's stage (washout.cueing is platform motion only)
            felt_f, felt_w = pipeline._felt_step(cue.acceleration, cue.pose[3:], cue.euler_rates)
            np.testing.assert_array_equal(batch.felt_specific_force[k], felt_f)
            np.testing.assert_array_equal(batch.felt_angular_velocity[k], felt_w)
            np.testing.assert_array_equal(out[kernels.OUT_COMMANDED], batch.pose[k])
            np.testing.assert_array_equal(out[kernels.OUT_ACC], batch.acceleration[k])


def test_compiled_and_pure_steps_return_the_same_type():
    from washout.params import preset
    from washout.platform import platform_preset
    from washout.realtime import MotionPipeline, PipelineOutput

    outs = [MotionPipeline(preset("utias"), platform_preset("research"), dt=0.01,
                           compiled=c).step((0.5, 0.0, -G), (0.0, 0.0, 0.0))
            for c in (True, False)]
    assert all(type(o) is PipelineOutput for o in outs)
    np.testing.assert_allclose(outs[0].legs, outs[1].legs, rtol=0, atol=1e-12)


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (0.05, -0.03, -0.9)])
def test_compiled_motion_pipeline_with_envelope_equals_pure(offset):
    """The compiled step composed with the envelope's compiled step (MotionPipeline's default)
    against the pure stages of pipeline.Stream, limiter and envelope acting."""
    p = _variant("improved", None, True, None)
    P = _offset(platform_preset("research"), offset)
    gentle, strong = _inputs(11, 150, 0.1, bad=False), _inputs(12, 200, 4.0)
    f, w = (np.concatenate([a, b]) for a, b in zip(gentle, strong, strict=True))
    pure, fast = MotionPipeline(p, P, 0.01, compiled=False), MotionPipeline(p, P, 0.01)
    assert fast._compiled is not None and fast.envelope is not None
    n_lim = _compare(pure, fast, f, w)
    assert 0 < n_lim < 350
    assert pure.envelope.n_limited == fast.envelope.n_limited > 0


def test_njit_cached_recompiles_when_a_callee_module_changes(tmp_path):
    """numba keys a cache on the function's own file: a caller whose callee lives in another
    module kept the callee's old machine code after an edit there. njit_cached drops it."""
    import os
    import subprocess
    import sys
    import textwrap

    (tmp_path / "callee.py").write_text("import numba\n@numba.njit(cache=True)\n"
                                        "def g(x):\n    return x + 1.0\n")
    (tmp_path / "caller.py").write_text(textwrap.dedent("""
        import callee
        from washout.kernels import njit_cached
        def f(x):
            return callee.g(x)
        f = njit_cached(f, (callee,))
        print(f(1.0))
    """))
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
           "NUMBA_CACHE_DIR": str(tmp_path)}

    def run():
        r = subprocess.run([sys.executable, "-c", "import caller"], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        return float(r.stdout.split()[-1])

    assert run() == 2.0
    assert run() == 2.0  # from the cache
    (tmp_path / "callee.py").write_text("import numba\n@numba.njit(cache=True)\n"
                                        "def g(x):\n    return x + 10.0\n")
    assert run() == 11.0  # plain njit(cache=True) on f still answers 2.0 here
