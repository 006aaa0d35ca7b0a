"""Tests of washout.perception: numpy roots, scipy.signal.lsim, python-control, closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from lsimref import lsim_columns

from washout.conventions import G
from washout.errors import ParameterError, TrajectoryError
from washout.perception import (
    TELBAN_CARDULLO_CANAL,
    TELBAN_CARDULLO_OTOLITH,
    THRESHOLDS,
    CanalParams,
    OtolithParams,
    VestibularModel,
    canal_polynomials,
    canal_zpk,
    felt_in_simulator,
    otolith_polynomials,
    otolith_zpk,
)


def _smooth_random(t: np.ndarray, seed: int, fmax: float = 2.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.02, fmax, 10) * 2 * np.pi
    ph = rng.uniform(0, 2 * np.pi, 10)
    amp = rng.normal(size=10)
    u = (amp[:, None] * np.sin(w[:, None] * t + ph[:, None])).sum(axis=0)
    return u - u[0]


# --------------------------------------------------------------------------- published values
def test_default_parameters_are_the_published_ones():
    o = OtolithParams()
    assert (o.K, o.tau_a, o.tau_L, o.tau_s) == (0.4, 13.2, 5.33, 0.66)  # Young & Meiry 1968
    c = CanalParams()
    assert (c.TL, c.Ts, c.Ta, c.tau_lead) == ((6.1, 5.3, 10.2), 0.1, 30.0, 0.0)
    assert set(THRESHOLDS) == {"fx", "fy", "fz", "wx", "wy", "wz"}
    assert THRESHOLDS["fx"] == THRESHOLDS["fy"] == 0.17 and THRESHOLDS["fz"] == 0.28
    np.testing.assert_allclose(
        [THRESHOLDS["wx"], THRESHOLDS["wy"], THRESHOLDS["wz"]],
        np.array([3.0, 3.6, 2.6]) * math.pi / 180,
        rtol=1e-15,
    )


# --------------------------------------------------------------------------- polynomials
PARAM_SETS = [
    (OtolithParams(), CanalParams()),
    (TELBAN_CARDULLO_OTOLITH, TELBAN_CARDULLO_CANAL),
    (OtolithParams(K=1.3, tau_a=2.0, tau_L=7.0, tau_s=0.2), CanalParams((3.0, 4.0, 5.0), 0.3, 9.0)),
]


@pytest.mark.parametrize("oto, canal", PARAM_SETS)
def test_expanded_polynomials_equal_factored_form(oto, canal):
    # independent factored form: np.poly of the stated roots, times the leading gains
    b, a = otolith_polynomials(oto)
    b_ref = oto.K * oto.tau_a * np.poly([-1 / oto.tau_a])
    a_ref = oto.tau_L * oto.tau_s * np.poly([-1 / oto.tau_L, -1 / oto.tau_s])
    np.testing.assert_allclose(b, b_ref, rtol=1e-14)
    np.testing.assert_allclose(a, a_ref, rtol=1e-14)
    bz, az = otolith_zpk(oto).tf()  # the ZPK, normalised differently: compare the ratio
    np.testing.assert_allclose(bz / az[0], b / a[0], rtol=1e-13)
    np.testing.assert_allclose(az / az[0], a / a[0], rtol=1e-13)
    for ax in range(3):
        tl = canal.TL[ax]
        b, a = canal_polynomials(canal, ax)
        a_ref = tl * canal.Ts * canal.Ta * np.poly([-1 / tl, -1 / canal.Ts, -1 / canal.Ta])
        zeros = [0.0, 0.0] + ([-1 / canal.tau_lead] if canal.tau_lead else [])
        lead = canal.tau_lead if canal.tau_lead else 1.0
        b_ref = tl * canal.Ta * lead * np.poly(zeros)
        np.testing.assert_allclose(a, a_ref, rtol=1e-14)
        np.testing.assert_allclose(b, b_ref, rtol=1e-14, atol=0)
        bz, az = canal_zpk(canal, ax).tf()
        np.testing.assert_allclose(bz / az[0], b / a[0], rtol=1e-13, atol=1e-300)
        np.testing.assert_allclose(az / az[0], a / a[0], rtol=1e-13)


def test_canal_denominator_coefficients_spelled_out():
    # the one an open implementation got wrong (1/Tl*Ts is Ts/Tl in Python)
    _, a = canal_polynomials(CanalParams(), 0)
    tl, ts, ta = 6.1, 0.1, 30.0
    np.testing.assert_allclose(
        a, [tl * ts * ta, tl * ts + tl * ta + ts * ta, tl + ts + ta, 1.0], rtol=1e-15
    )
    np.testing.assert_allclose(a, [18.3, 183.61 + 3.0, 36.2, 1.0], rtol=1e-14)


def test_dc_gains():
    for oto, canal in PARAM_SETS:
        m = VestibularModel(0.01, oto, canal)
        for f in m.filters[:3]:
            np.testing.assert_allclose(f.dc_gain(), oto.K, rtol=1e-10)
        for f in m.filters[3:]:
            assert f.dc_gain() == 0.0  # zeros exactly at z = 1
        assert abs(otolith_zpk(oto).dc_gain() - oto.K) < 1e-12
        assert canal_zpk(canal, 1).dc_gain() == 0.0


# --------------------------------------------------------------------------- vs continuous models
# Measured max error relative to peak |y| (60 s at 100 Hz, 20 s at 1 kHz; band-limited random
# input up to 2 Hz, and a step that ramps over the first interval), O(dt^2):
#   otolith  100 Hz: 3.0e-5   1 kHz: 3.0e-7
#   canal    100 Hz: 8.4e-4   1 kHz: 9.2e-6   (the step through the fast Ts = 0.1 s pole)
LSIM_TOL = {"otolith": {0.01: 1e-4, 0.001: 1e-6}, "canal": {0.01: 2e-3, 0.001: 2e-5}}


@pytest.mark.parametrize("dt", [0.01, 0.001])
def test_matches_lsim_of_continuous_models(dt):
    duration = 60.0 if dt >= 0.01 else 20.0  # lsim loops in Python: keep 1 kHz short
    t = np.arange(int(round(duration / dt)) + 1) * dt
    step = np.ones_like(t)
    step[0] = 0.0
    model = VestibularModel(dt)
    p_o, p_c = OtolithParams(), CanalParams()
    systems = [otolith_polynomials(p_o)] * 3 + [canal_polynomials(p_c, ax) for ax in range(3)]
    for seed, kind in ((1, "random"), (None, "step")):
        u = np.stack([_smooth_random(t, seed + j) if seed else step for j in range(6)], axis=1)
        s = model.perceive(u[:, :3], u[:, 3:]).as_array()
        yc_all = lsim_columns(systems, u, t)
        for j in range(len(systems)):
            yc = yc_all[:, j]
            err = np.abs(s[:, j] - yc).max() / np.abs(yc).max()
            organ = "otolith" if j < 3 else "canal"
            assert err < LSIM_TOL[organ][dt], (kind, j, err)


def test_canal_matches_python_control():
    control = pytest.importorskip("control")
    dt = 0.005
    t = np.arange(0, 30.0 + dt / 2, dt)
    u = _smooth_random(t, 9)
    b, a = canal_polynomials(CanalParams(), 2)
    yc = np.asarray(control.forced_response(control.tf(b, a), T=t, U=u).outputs).reshape(-1)
    s = VestibularModel(dt).perceive(np.zeros((t.size, 3)), np.stack([0 * u, 0 * u, u], axis=1))
    # measured 1.06e-4 at 200 Hz
    assert np.abs(s.angular_velocity[:, 2] - yc).max() / np.abs(yc).max() < 2e-4


def test_canal_step_closed_form():
    """Step of angular velocity through TL Ta s^2/((TL s+1)(Ts s+1)(Ta s+1)), by partial fractions.

    Step response y(t) = sum_i r_i exp(-t/T_i), r_i the residues of TL Ta s / prod(T_j s + 1).
    The sampled input ramps from 0 to 1 over the first interval, whose exact response is
    (R(t) - R(t - dt)) / dt with R the ramp response sum_i r_i T_i (1 - exp(-t/T_i)).
    Measured max error 8.4e-6 rad/s at 1 kHz (peak response 0.92-0.94, all three axes).
    """
    p = CanalParams()
    dt = 0.001
    t = np.arange(int(20 / dt) + 1) * dt
    u = np.ones_like(t)
    u[0] = 0.0
    s = VestibularModel(dt).perceive(np.zeros((t.size, 3)), np.stack([u, u, u], axis=1))
    for ax in range(3):
        T = [p.TL[ax], p.Ts, p.Ta]
        R = np.zeros_like(t)
        Rd = np.zeros_like(t)
        for i, Ti in enumerate(T):
            si = -1 / Ti
            others = [Tj for j, Tj in enumerate(T) if j != i]
            r = p.TL[ax] * p.Ta * si / (Ti * np.prod([Tj * si + 1 for Tj in others]))
            R += r * Ti * (1 - np.exp(-t / Ti))
            Rd += r * Ti * (1 - np.exp(-np.maximum(t - dt, 0.0) / Ti))
        y = (R - Rd) / dt
        err = np.abs(s.angular_velocity[:, ax] - y).max()
        assert np.abs(y).max() > 0.5
        assert err < 2e-5, err


# --------------------------------------------------------------------------- start-up, streaming
def test_rest_perceived_constant_from_start():
    n = 500
    f = np.tile([0.0, 0.0, -G], (n, 1))
    w = np.tile([0.02, -0.01, 0.03], (n, 1))  # a constant rotation is not felt (canal DC gain 0)
    s = VestibularModel(0.01).perceive(f, w)
    np.testing.assert_allclose(s.specific_force, np.tile([0, 0, -0.4 * G], (n, 1)), atol=1e-12)
    # the canal steady state (sosfilt_zi) is solved to rounding: measured 7e-12 rad/s here
    np.testing.assert_allclose(s.angular_velocity, 0.0, atol=1e-10)
    assert np.ptp(s.angular_velocity, axis=0).max() < 1e-12  # and constant (measured 1e-13)


def test_batch_equals_streaming():
    dt = 0.01
    t = np.arange(3000) * dt
    rng = np.random.default_rng(4)
    f = np.stack([_smooth_random(t, j) for j in range(3)], axis=1) + [0.5, -0.2, -G]
    w = np.stack([_smooth_random(t, 10 + j) for j in range(3)], axis=1) * 0.2
    f += 0.05 * rng.standard_normal(f.shape)
    model = VestibularModel(dt, TELBAN_CARDULLO_OTOLITH, TELBAN_CARDULLO_CANAL)
    for m in (model, VestibularModel(dt)):
        s = m.perceive(f, w)
        st = m.stepper(f[0], w[0])
        out = np.array([sum(st.step(fi, wi), ()) for fi, wi in zip(f, w, strict=True)])
        np.testing.assert_allclose(out, s.as_array(), rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- felt in simulator
def test_pitched_cab_at_rest_feels_gravity_component():
    theta = np.radians([-20.0, 5.0, 10.0, 30.0])
    e = np.stack([0 * theta, theta, 0 * theta], axis=-1)
    f, w = felt_in_simulator(np.zeros_like(e), e, np.zeros_like(e))
    want = np.stack([G * np.sin(theta), 0 * theta, -G * np.cos(theta)], axis=-1)
    np.testing.assert_allclose(f, want, atol=1e-12)
    np.testing.assert_allclose(w, 0.0, atol=0)


def test_rolled_cab_at_rest_feels_minus_g_sin_phi():
    phi = 0.2
    f, _ = felt_in_simulator([0, 0, 0], [phi, 0, 0], [0, 0, 0])
    np.testing.assert_allclose(f, [0.0, -G * math.sin(phi), -G * math.cos(phi)], atol=1e-12)
    # yaw does not change what a level cab feels
    f2, _ = felt_in_simulator([0, 0, 0], [phi, 0, 1.3], [0, 0, 0])
    np.testing.assert_allclose(f2, f, atol=1e-12)


def test_level_cab_accelerating_forward_and_yaw_rate():
    f, w = felt_in_simulator([[1.5, 0, 0]], [[0, 0, 0]], [[0, 0, 0.4]])
    np.testing.assert_allclose(f, [[1.5, 0, -G]], atol=1e-15)
    np.testing.assert_allclose(w, [[0, 0, 0.4]], atol=1e-15)  # body r = yaw rate at level
    # yawed by 90 deg, a north acceleration is felt on the body's -y axis
    f, _ = felt_in_simulator([1.0, 0, 0], [0, 0, math.pi / 2], [0, 0, 0])
    np.testing.assert_allclose(f, [0, -1.0, -G], atol=1e-12)


def test_felt_in_simulator_batch_shapes():
    rng = np.random.default_rng(2)
    a, e, de = (rng.normal(size=(4, 5, 3)) * 0.3 for _ in range(3))
    f, w = felt_in_simulator(a, e, de)
    assert f.shape == w.shape == (4, 5, 3)
    f1, w1 = felt_in_simulator(a[2, 3], e[2, 3], de[2, 3])
    np.testing.assert_allclose(f[2, 3], f1, rtol=1e-15)
    np.testing.assert_allclose(w[2, 3], w1, rtol=1e-15)
    # |f| is rotation invariant
    np.testing.assert_allclose(
        np.linalg.norm(f, axis=-1), np.linalg.norm(a - [0, 0, G], axis=-1), rtol=1e-14
    )


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "call",
    [
        lambda: OtolithParams(K=float("nan")),
        lambda: OtolithParams(tau_s=0.0),
        lambda: CanalParams(TL=(1.0, 2.0)),
        lambda: CanalParams(TL=(1.0, -2.0, 3.0)),
        lambda: CanalParams(Ta=float("inf")),
        lambda: CanalParams(tau_lead=-0.1),
        lambda: canal_zpk(CanalParams(), 3),
        lambda: canal_polynomials(CanalParams(), -1),
        lambda: VestibularModel(0.0),
        lambda: VestibularModel(float("nan")),
        lambda: VestibularModel(0.01, canal=OtolithParams()),
    ],
)
def test_bad_parameters_raise(call):
    with pytest.raises(ParameterError) as info:
        call()
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "call",
    [
        lambda m: m.perceive(np.zeros((5, 2)), np.zeros((5, 3))),
        lambda m: m.perceive(np.zeros((5, 3)), np.zeros((4, 3))),
        lambda m: m.perceive(np.full((5, 3), np.nan), np.zeros((5, 3))),
        lambda m: m.perceive(np.zeros((0, 3)), np.zeros((0, 3))),
        lambda m: m.stepper([0, 0], [0, 0, 0]),
        lambda m: m.stepper([0, 0, float("nan")], [0, 0, 0]),
        lambda m: felt_in_simulator(np.zeros(2), np.zeros(3), np.zeros(3)),
        lambda m: felt_in_simulator(np.zeros((2, 3)), np.zeros((3, 3)), np.zeros(3)),
        lambda m: felt_in_simulator([np.nan, 0, 0], np.zeros(3), np.zeros(3)),
    ],
)
def test_bad_motion_raises_trajectory_error(call):
    with pytest.raises(TrajectoryError) as info:
        call(VestibularModel(0.01))
    assert "\n" not in str(info.value)
