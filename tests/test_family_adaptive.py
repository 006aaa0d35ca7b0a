"""The coordinated adaptive washout: equal to its classical base with adaptation off, bounded
gains, and the steepest-descent direction of its cost."""

import dataclasses
import json

import numpy as np
import pytest
from scipy import signal

from washout import cueing
from washout.cli import main
from washout.conventions import F_REST
from washout.errors import ParameterError
from washout.families.adaptive import AdaptiveParams
from washout.params import ParameterSpace, TranslationalParams, WashoutParams, preset
from washout.stability import check_params
from washout.trajectory import Trajectory

OFF = AdaptiveParams(rate_translational=(0, 0, 0), rate_tilt=(0, 0), rate_rotational=(0, 0, 0),
                     leak=0.0)


def _smooth(n, rate, seed, scale):
    rng = np.random.default_rng(seed)
    sos = signal.butter(2, 1.0, fs=rate, output="sos")
    x = signal.sosfilt(sos, rng.standard_normal((n, 3)), axis=0)
    return x * scale / x.std(axis=0) * np.minimum(1.0, np.arange(n) / (2 * rate))[:, None]


def _traj(n=1000, rate=100.0, scale=1.5, offset=(0.0, 0.0, 0.0)):
    return Trajectory(np.arange(n) / rate, _smooth(n, rate, 5, scale) + F_REST + offset,
                      _smooth(n, rate, 6, 0.15))


@pytest.mark.parametrize("base", ["utias", "improved", "simona"])
def test_adaptation_off_equals_the_classical_base(base):
    p = preset(base)
    tr = _traj(offset=(0.3, -0.2, 0.1))  # a moving start as well
    ref = cueing.run(p, tr)
    res = cueing.run(dataclasses.replace(p, family=OFF), tr)
    for name in ("pose", "acceleration", "euler_rates", "tilt", "felt_specific_force",
                 "felt_angular_velocity"):
        np.testing.assert_allclose(getattr(res, name), getattr(ref, name), rtol=0, atol=1e-12,
                                   err_msg=name)


def test_streaming_equals_batch_with_adaptation():
    tr = _traj(800, scale=2.5)
    p = preset("adaptive")
    batch = cueing.run(p, tr)
    s = cueing.stream(p, tr.dt)
    out = [s.step(f, w) for f, w in zip(tr.specific_force, tr.angular_velocity, strict=True)]
    np.testing.assert_allclose([o.pose for o in out], batch.pose, rtol=0, atol=1e-12)
    np.testing.assert_allclose([o.felt_specific_force for o in out],
                               batch.felt_specific_force, rtol=0, atol=1e-12)
    # and the adaptation did something
    assert np.abs(batch.pose - cueing.run(dataclasses.replace(p, family=OFF), tr).pose).max() \
        > 1e-4


def test_gains_stay_in_the_projection_interval_and_fall_under_a_large_held_force():
    fam = dataclasses.replace(AdaptiveParams(), rate_translational=(5.0, 5.0, 5.0),
                              gain_min=0.3, gain_max=1.2, leak=0.0)
    p = dataclasses.replace(preset("adaptive"), family=fam)
    n, rate = 1500, 100.0
    t = np.arange(n) / rate
    f = np.zeros((n, 3))
    f[:, 0] = np.where(t >= 1.0, 6.0, 0.0)
    s = cueing.stream(p, 1 / rate)
    seen = []
    for k in range(n):
        s.step(f[k] + F_REST, (0.0, 0.0, 0.0))
        seen.append(s.gains["translational"][0])
    seen = np.array(seen)
    assert seen.min() >= 0.3 and seen.max() <= 1.2
    assert seen[-1] < 0.99  # the position and velocity penalties pulled the surge gain down
    # and less excursion than the classical base for the same input
    tr = Trajectory(t, f + F_REST, np.zeros((n, 3)))
    x_ad = np.abs(cueing.run(p, tr).pose[:, 0]).max()
    x_cl = np.abs(cueing.run(dataclasses.replace(p, family=None), tr).pose[:, 0]).max()
    assert x_ad < x_cl


def test_first_step_of_the_gain_is_the_closed_form_steepest_descent():
    """A log that starts with a held surge force f0: the second-order high-pass starts at its
    steady state, acceleration 0, velocity 0, position f0 / omega_n^2 (closed form), so
    dJ/dp = d2J/dp2 = (x / position_range)^2 =: g and one damped step moves the gain to
    1 - k g / (1 + k g), k = dt * rate."""
    rate_x, f0, dt = 0.7, 0.3, 0.01
    fam = dataclasses.replace(OFF, rate_translational=(rate_x, 0.0, 0.0))
    base = preset("utias")
    p = dataclasses.replace(base, tilt=dataclasses.replace(base.tilt, enabled=False),
                            family=fam)
    s = cueing.stream(p, dt)
    out = s.step((f0, 0.0, -9.80665), (0.0, 0.0, 0.0))
    wn = base.translational.omega_n[0]
    assert out.pose[0] == pytest.approx(f0 / wn**2, rel=1e-12)
    g = (f0 / wn**2 / fam.position_range[0]) ** 2   # dJ/dp, and the curvature H equals it
    expected = 1.0 - dt * rate_x * g / (1.0 + dt * rate_x * g)
    assert s.gains["translational"][0] == pytest.approx(expected, rel=1e-12)
    assert s.gains["translational"][1:] == (1.0, 1.0)


def test_first_step_of_the_rotational_gain_is_the_closed_form_steepest_descent():
    """A held yaw rate r0 from the start: the first-order high-pass starts at its steady state,
    washed-out rate 0 and angle r0 / omega (closed form), so the rate error is r0 with zero
    sensitivity and dJ/dr = d2J/dr2 = (angle / angle_range)^2."""
    rate_r, r0, dt = 0.4, 0.05, 0.01
    fam = dataclasses.replace(OFF, rate_rotational=(0.0, 0.0, rate_r))
    p = dataclasses.replace(preset("utias"), family=fam)
    s = cueing.stream(p, dt)
    out = s.step((0.0, 0.0, -9.80665), (0.0, 0.0, r0))
    wb = p.rotational.omega_n[2]
    assert out.pose[5] == pytest.approx(r0 / wb, rel=1e-12)
    g = (r0 / wb / fam.angle_range[2]) ** 2
    expected = 1.0 - dt * rate_r * g / (1.0 + dt * rate_r * g)
    assert s.gains["rotational"] == pytest.approx((1.0, 1.0, expected), rel=1e-12)


def test_check_reports_the_base_channels_and_an_unstable_base():
    names = [c.name for c in check_params(preset("adaptive")).channels]
    assert names[:3] == ["translational.x", "translational.y", "translational.z"]
    bad = dataclasses.replace(preset("adaptive"), translational=TranslationalParams(
        order=2, omega_n=(2.5, 4.0, 4.0), zeta=(-0.1, 1.0, 1.0)))
    rep = check_params(bad)
    assert not rep.stable and [c.name for c in rep.unstable] == ["translational.x"]


def test_validation_and_tuning_space():
    with pytest.raises(ParameterError, match=r"adaptive: expected gain_min <= 1 <= gain_max"):
        AdaptiveParams(gain_min=1.1, gain_max=2.0)
    with pytest.raises(ParameterError, match=r"adaptive\.rate_tilt"):
        AdaptiveParams(rate_tilt=(0.1, -1.0))
    with pytest.raises(ParameterError, match=r"bogus.*\[adaptive\]"):
        WashoutParams.from_dict({"adaptive": {"bogus": 1}})
    space = ParameterSpace.default(preset("adaptive"))
    assert "translational.omega_n.x" in space.names      # the classical base is tuned too
    assert "adaptive.rate_translational.x" in space.names
    assert space.to_params(space.from_params(preset("adaptive"))).family == AdaptiveParams()


def test_cli_simulate_and_check(capsys):
    assert main(["simulate", "--scenario", "step", "--params", "adaptive", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "fx" in out["metrics"]["correlation"]
    assert main(["check", "--params", "adaptive"]) == 0
    assert "translational.x" in capsys.readouterr().out


def test_the_adaptation_adds_no_jerk_at_a_high_rate():
    """At 500 Hz the gains must not chatter between their bounds: the platform's peak sway
    acceleration (second differences) stays near the classical base's (plain steepest descent
    on this stiff instantaneous cost gave 5 times the base's at 1 kHz)."""
    from washout.scenarios import scenario

    tr = scenario("lane-change", rate=500.0)
    p = preset("adaptive")
    a = cueing.run(p, tr).pose[:, 1]
    b = cueing.run(dataclasses.replace(p, family=None), tr).pose[:, 1]
    jerk_a = np.abs(np.diff(a, 2)).max() / tr.dt**2
    jerk_b = np.abs(np.diff(b, 2)).max() / tr.dt**2
    assert jerk_a < 2.0 * jerk_b


@pytest.mark.parametrize("tilt", [True, False])
def test_compiled_batch_equals_the_streaming_code(tilt):
    """The numba loop (from 3000 samples on, or after a few runs in a process) against the
    pure-Python core it mirrors."""
    p = preset("adaptive")
    if not tilt:
        p = dataclasses.replace(p, tilt=dataclasses.replace(p.tilt, enabled=False))
    tr = _traj(n=800, scale=3.0, offset=(0.3, -0.2, 0.1))
    ref = p.family.run(p, tr, compiled=False)
    got = p.family.run(p, tr, compiled=True)
    for name in ("pose", "acceleration", "euler_rates", "tilt", "felt_specific_force",
                 "felt_angular_velocity"):
        # bit-identical: the batch may switch paths after a few runs (_shared.use_kernel)
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)
