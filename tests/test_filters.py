"""Tests of washout.filters: closed forms, numpy roots, scipy.signal.lsim, python-control."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lsimref import lsim_columns
from scipy import signal

from washout.errors import ParameterError, TrajectoryError
from washout.filters import ZPK, DiscreteFilter, FilterStepper, highpass, integrator, lowpass2

DESIGNS = {
    "hp1": highpass(1, 1.0),
    "hp2": highpass(2, 2.5, 1.0),
    "hp2_under": highpass(2, 4.0, 0.7),
    "hp2_over": highpass(2, 1.0, 1.8),
    "hp3": highpass(3, 2.5, 1.0, 0.5),
    "lp2": lowpass2(5.0, 1.0),
    "lp2_under": lowpass2(8.0, 0.5),
    "pos3": (highpass(3, 2.5, 1.0, 0.5) * integrator(2)).cancel_origin(),
    "vel3": (highpass(3, 0.8, 1.0, 0.2) * integrator(1)).cancel_origin(),
}


def _smooth_random(t: np.ndarray, seed: int) -> np.ndarray:
    """A band-limited random input (12 sinusoids, 0.05-2 Hz), starting at 0."""
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.05, 2.0, 12) * 2 * np.pi
    ph = rng.uniform(0, 2 * np.pi, 12)
    amp = rng.normal(size=12)
    u = (amp[:, None] * np.sin(w[:, None] * t + ph[:, None])).sum(axis=0)
    return u - u[0]


# --------------------------------------------------------------------------- ZPK and designs
@pytest.mark.parametrize("omega_n, zeta", [(2.5, 1.0), (4.0, 0.7), (1.0, 1.8), (3.0, 0.05)])
def test_quadratic_poles_match_numpy_roots(omega_n, zeta):
    got = np.sort_complex(lowpass2(omega_n, zeta).p)
    want = np.sort_complex(np.roots([1.0, 2 * zeta * omega_n, omega_n**2]).astype(complex))
    np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-7)  # np.roots of a double root
    b, a = lowpass2(omega_n, zeta).tf()
    np.testing.assert_allclose(a, [1.0, 2 * zeta * omega_n, omega_n**2], rtol=1e-14)
    np.testing.assert_allclose(b, [omega_n**2], rtol=1e-14)


def test_highpass_polynomials_closed_form():
    wn, z, wb = 2.5, 0.8, 0.5
    quad = [1.0, 2 * z * wn, wn**2]
    b1, a1 = highpass(1, wn).tf()
    np.testing.assert_allclose(b1, [1, 0], atol=0)
    np.testing.assert_allclose(a1, [1, wn], rtol=1e-15)
    b2, a2 = highpass(2, wn, z).tf()
    np.testing.assert_allclose(b2, [1, 0, 0], atol=0)
    np.testing.assert_allclose(a2, quad, rtol=1e-14)
    b3, a3 = highpass(3, wn, z, wb).tf()
    np.testing.assert_allclose(b3, [1, 0, 0, 0], atol=0)
    np.testing.assert_allclose(a3, np.polymul(quad, [1, wb]), rtol=1e-14)


def test_highpass_order3_with_zero_omega_b_is_order2():
    h3, h2 = highpass(3, 1.0, 1.0, 0.0), highpass(2, 1.0, 1.0)
    np.testing.assert_array_equal(h3.z, h2.z)
    np.testing.assert_array_equal(h3.p, h2.p)
    assert h3.k == h2.k


def test_mul_and_cancel_origin():
    h = highpass(3, 2.5, 1.0, 0.5) * integrator(2)
    assert h.z.size == 3 and h.p.size == 5
    c = h.cancel_origin()
    assert c.z.size == 1 and c.p.size == 3
    assert np.all(c.z == 0) and not np.any(c.p == 0)
    w = np.array([0.1, 1.0, 7.0])
    np.testing.assert_allclose(c.freqresp(w), h.freqresp(w), rtol=1e-13)
    # only EXACT origin roots cancel
    near = ZPK([1e-300], [0.0, -1.0], 1.0).cancel_origin()
    assert near.z.size == 1 and near.p.size == 2
    # nothing to cancel -> unchanged
    assert highpass(1, 1.0).cancel_origin().p.size == 1


def test_freqresp_matches_polynomials():
    for h in DESIGNS.values():
        b, a = h.tf()
        w = np.logspace(-2, 2, 15)
        s = 1j * w
        np.testing.assert_allclose(h.freqresp(w), np.polyval(b, s) / np.polyval(a, s), rtol=1e-10)


# --------------------------------------------------------------------------- DC gain, drift
@pytest.mark.parametrize("dt", [0.01, 0.001, 1 / 60])
@pytest.mark.parametrize("order", [1, 2, 3])
def test_highpass_dc_gain_exactly_zero(order, dt):
    for prewarp in (None, 3.0):
        f = DiscreteFilter.from_zpk(highpass(order, 2.5, 0.9, 0.4), dt, prewarp=prewarp)
        num_sums = f.sos[:, :3].sum(axis=1)
        assert np.any(num_sums == 0.0), num_sums  # a zero EXACTLY at z = 1
        assert f.dc_gain() == 0.0


def test_third_order_position_washes_out_exactly():
    """Held unit step of acceleration through HP3 * 1/s^2 at 1 kHz for 120 s.

    The position must return to 0 (final value theorem: G(0) = 0). Measured residual with
    omega_n = 2.5 rad/s, zeta = 1, omega_b = 0.5 rad/s: |x(120 s)| = 1.2e-16 m (rounding only;
    peak excursion 0.096 m). For contrast (measured, not asserted): the (b, a) high-pass from
    scipy.signal.bilinear followed by a separate double integration ends at 0.64 um (1.4 um with
    omega_b = 0.2); design.md reports 0.58 mm for its polynomial variant.
    """
    h = (highpass(3, 2.5, 1.0, 0.5) * integrator(2)).cancel_origin()
    f = DiscreteFilter.from_zpk(h, 0.001)
    y, _ = f.run(np.ones(120_001))
    assert y.max() > 0.05  # it did move
    assert abs(y[-1]) < 1e-9
    assert np.abs(y[-10_000:]).max() < 1e-9  # and stays there (no drift over the last 10 s)


def test_second_order_position_settles_at_closed_form_offset():
    """HP2 * 1/s^2, unit step: x -> 1/omega_n^2 with zero final velocity (measured 8.5e-12 m)."""
    wn = 2.5
    f = DiscreteFilter.from_zpk((highpass(2, wn) * integrator(2)).cancel_origin(), 0.001)
    y, _ = f.run(np.ones(120_001))
    assert abs(y[-1] - 1 / wn**2) < 1e-9
    v_final = (y[-1] - y[-2]) / 0.001
    assert abs(v_final) < 1e-9
    assert abs(y[-1] - y[-60_000]) < 1e-9  # no drift over the last minute


# --------------------------------------------------------------------------- vs continuous models
# Measured max error relative to peak |y| (designs above, 20 s, step and band-limited random):
#   100 Hz: 8.3e-6 (hp1) ... 1.9e-4 (hp2, hp3, lp2) ... 6.8e-4 (lp2_under, 8 rad/s, zeta 0.5);
#   1 kHz:  8.3e-8 ... 2.1e-6 ... 6.8e-6.   O(dt^2): 10x smaller dt gives ~100x smaller error.
LSIM_TOL = {0.01: 1e-3, 0.001: 1e-5}


def _lsim_errors(h: ZPK, dt: float) -> dict[str, float]:
    n = int(round(20.0 / dt)) + 1
    t = np.arange(n) * dt
    step = np.ones(n)
    step[0] = 0.0  # a ramp over the first interval: the input both methods see (linear hold)
    out = {}
    f = DiscreteFilter.from_zpk(h, dt)
    inputs = {"step": step, "random": _smooth_random(t, 7)}
    # both inputs in one lsim call (two copies of the ZPK side by side)
    ycs = lsim_columns([(h.z, h.p, h.k)] * 2, np.stack(list(inputs.values()), axis=1), t)
    for (name, u), yc in zip(inputs.items(), ycs.T, strict=True):
        yd, _ = f.run(u)
        out[name] = float(np.abs(yd - yc).max() / np.abs(yc).max())
    return out


@pytest.mark.parametrize("name", list(DESIGNS))
def test_matches_lsim_of_continuous_model(name):
    e100 = _lsim_errors(DESIGNS[name], 0.01)
    e1k = _lsim_errors(DESIGNS[name], 0.001)
    for kind in e100:
        assert e100[kind] < LSIM_TOL[0.01], (kind, e100)
        assert e1k[kind] < LSIM_TOL[0.001], (kind, e1k)
        assert e100[kind] / e1k[kind] > 50  # second-order convergence (10x dt -> ~100x error)


def test_matches_python_control():
    control = pytest.importorskip("control")
    h = DESIGNS["hp3"]
    dt = 0.005
    t = np.arange(0, 10.0 + dt / 2, dt)
    u = _smooth_random(t, 3)
    b, a = h.tf()
    res = control.forced_response(control.tf(b, a), T=t, U=u)
    yd, _ = DiscreteFilter.from_zpk(h, dt).run(u)
    yc = np.asarray(res.outputs).reshape(-1)
    assert np.abs(yd - yc).max() / np.abs(yc).max() < 1e-4  # measured 4e-5 at 200 Hz


def test_prewarp_exact_at_prewarp_frequency():
    h = highpass(2, 4.0, 0.7)
    dt = 0.02
    for wp in (4.0, 20.0, 100.0):
        fw = DiscreteFilter.from_zpk(h, dt, prewarp=wp)
        want = h.freqresp(wp)
        np.testing.assert_allclose(fw.freqresp(wp)[0], want, rtol=1e-12)
        plain = DiscreteFilter.from_zpk(h, dt).freqresp(wp)[0]
        assert abs(plain - want) > 1e-4 * abs(want)  # the unwarped map is not exact there
    # and an independent check: steady-state sinusoid through the prewarped filter
    wp = 20.0
    fw = DiscreteFilter.from_zpk(h, dt, prewarp=wp)
    t = np.arange(4000) * dt
    y, _ = fw.run(np.sin(wp * t))
    H = h.freqresp(wp)
    want = abs(H) * np.sin(wp * t + np.angle(H))
    np.testing.assert_allclose(y[-500:], want[-500:], atol=1e-10)


# --------------------------------------------------------------------------- batch vs streaming
@pytest.mark.parametrize("name", ["hp1", "hp3", "lp2_under", "pos3"])
def test_step_equals_batch_equals_chunked(name):
    f = DiscreteFilter.from_zpk(DESIGNS[name], 0.01)
    rng = np.random.default_rng(11)
    x = rng.standard_normal(3000)
    zi0 = f.initial_state(x[0])
    y_batch, zf_batch = f.run(x, zi0)
    stepper = f.stepper(zi0)
    y_step = np.array([stepper.step(v) for v in x])
    np.testing.assert_allclose(y_step, y_batch, rtol=0, atol=1e-12)
    np.testing.assert_allclose(stepper.state, zf_batch, rtol=0, atol=1e-12)
    # chunked with random chunk sizes, state carried
    cuts = np.sort(rng.choice(np.arange(1, x.size), size=25, replace=False))
    zi, parts = zi0, []
    for chunk in np.split(x, cuts):
        y, zi = f.run(chunk, zi)
        parts.append(y)
    np.testing.assert_allclose(np.concatenate(parts), y_batch, rtol=0, atol=1e-12)
    np.testing.assert_allclose(zi, zf_batch, rtol=0, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(
    order=st.integers(1, 3),
    wn=st.floats(0.1, 20.0),
    zeta=st.floats(0.1, 2.0),
    seed=st.integers(0, 2**31),
)
def test_stepper_agrees_with_sosfilt_property(order, wn, zeta, seed):
    f = DiscreteFilter.from_zpk(highpass(order, wn, zeta, 0.3) * integrator(0), 0.01)
    x = np.random.default_rng(seed).standard_normal(400)
    y, _ = signal.sosfilt(f.sos.copy(), x, zi=np.zeros((f.n_sections, 2)))
    s = FilterStepper(f.sos)
    # measured bit-identical to sosfilt here (same operation order, no FMA); asserted to 1e-12
    np.testing.assert_allclose([s.step(v) for v in x], y, rtol=0, atol=1e-12)


def test_multichannel_batch_equals_single_channels():
    f = DiscreteFilter.from_zpk(DESIGNS["hp3"], 0.01)
    rng = np.random.default_rng(5)
    x = rng.standard_normal((500, 3))
    zi = f.initial_state(x[0])
    assert zi.shape == (f.n_sections, 2, 3)
    y, zf = f.run(x, zi)
    for j in range(3):
        yj, zfj = f.run(x[:, j], f.initial_state(x[0, j]))
        np.testing.assert_allclose(y[:, j], yj, rtol=0, atol=1e-15)
        np.testing.assert_allclose(zf[:, :, j], zfj, rtol=0, atol=1e-15)


def test_initial_state_is_steady_state():
    for name in ("hp2", "lp2", "pos3", "lp2_under"):
        f = DiscreteFilter.from_zpk(DESIGNS[name], 0.01)
        x0 = -9.80665
        y, zf = f.run(np.full(200, x0), f.initial_state(x0))
        np.testing.assert_allclose(y, f.dc_gain() * x0, rtol=0, atol=1e-9)
        np.testing.assert_allclose(zf, f.initial_state(x0), rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        DiscreteFilter.from_zpk(lowpass2(5.0), 0.01).dc_gain(), 1.0, rtol=1e-12
    )


def test_integrator_has_no_steady_state_returns_zeros():
    f = DiscreteFilter.from_zpk(integrator(1), 0.01)
    assert f.has_integrator
    np.testing.assert_array_equal(f.initial_state(2.0), np.zeros((1, 2)))
    np.testing.assert_array_equal(f.initial_state(np.ones(3)), np.zeros((1, 2, 3)))
    assert math.isinf(f.dc_gain())
    # trapezoidal integration of a constant
    y, _ = f.run(np.ones(101))
    np.testing.assert_allclose(y[-1], 0.01 * 100 + 0.005, rtol=1e-12)
    assert not DiscreteFilter.from_zpk(DESIGNS["pos3"], 0.01).has_integrator


def test_pure_gain():
    f = DiscreteFilter.from_zpk(ZPK([], [], 3.0), 0.01)
    np.testing.assert_array_equal(f.sos, [[3.0, 0, 0, 1, 0, 0]])
    y, _ = f.run(np.arange(5.0))
    np.testing.assert_array_equal(y, 3.0 * np.arange(5.0))
    assert f.stepper().step(2.0) == 6.0
    assert DiscreteFilter.from_zpk(integrator(0), 0.01).dc_gain() == 1.0


def test_sos_read_only():
    f = DiscreteFilter.from_zpk(DESIGNS["hp2"], 0.01)
    with pytest.raises(ValueError):
        f.sos[0, 0] = 1.0


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "call",
    [
        lambda: highpass(4, 1.0),
        lambda: highpass(0, 1.0),
        lambda: highpass(2.0, 1.0),
        lambda: highpass(True, 1.0),
        lambda: highpass(2, float("nan")),
        lambda: highpass(2, 0.0),
        lambda: highpass(2, 1.0, float("inf")),
        lambda: highpass(3, 1.0, 1.0, float("nan")),
        lambda: lowpass2(float("nan")),
        lambda: lowpass2(0.0, 1.0),
        lambda: integrator(-1),
        lambda: ZPK([float("nan")], [-1.0], 1.0),
        lambda: ZPK([], [-1.0], float("nan")),
        lambda: DiscreteFilter.from_zpk(highpass(2, 1.0), 0.0),
        lambda: DiscreteFilter.from_zpk(highpass(2, 1.0), -0.01),
        lambda: DiscreteFilter.from_zpk(highpass(2, 1.0), float("nan")),
        lambda: DiscreteFilter.from_zpk(highpass(2, 1.0), float("inf")),
        lambda: DiscreteFilter.from_zpk(highpass(2, 1.0), 0.01, prewarp=400.0),
        lambda: DiscreteFilter.from_zpk(highpass(2, 1.0), 0.01, prewarp=float("nan")),
        lambda: DiscreteFilter.from_zpk(ZPK([0.0, 0.0], [-1.0], 1.0), 0.01),
        lambda: DiscreteFilter(np.zeros((1, 5)), 0.01),
        lambda: DiscreteFilter([[1.0, 0, 0, 2.0, 0, 0]], 0.01),
        lambda: DiscreteFilter.from_zpk(highpass(2, 1.0), 0.01).run(np.zeros(3), np.zeros(2)),
        lambda: DiscreteFilter.from_zpk(highpass(2, 1.0), 0.01).stepper(np.zeros(3)),
    ],
)
def test_bad_parameters_raise_parameter_error(call):
    with pytest.raises(ParameterError) as info:
        call()
    assert "\n" not in str(info.value) and str(info.value)


def test_unstable_designs_are_built_with_their_right_half_plane_poles():
    """Stability is washout.stability's verdict; the designs themselves are exact."""
    for zpk, den in (
        (highpass(2, 1.0, -0.3), [1.0, -0.6, 1.0]),
        (lowpass2(2.0, -0.5), [1.0, -2.0, 4.0]),
        (highpass(3, 1.0, 1.0, -0.1), np.polymul([1.0, 2.0, 1.0], [1.0, -0.1])),
    ):
        np.testing.assert_allclose(np.sort_complex(zpk.p), np.sort_complex(np.roots(den)),
                                   atol=1e-12)
        assert np.max(zpk.p.real) > 0


def test_bad_signal_raises_trajectory_error():
    f = DiscreteFilter.from_zpk(highpass(2, 1.0), 0.01)
    with pytest.raises(TrajectoryError):
        f.run(np.array([0.0, float("nan")]))
    with pytest.raises(TrajectoryError):
        f.run(np.zeros((2, 2, 2)))
    with pytest.raises(TrajectoryError):
        f.initial_state(float("nan"))
