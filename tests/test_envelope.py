"""The motion envelope: strokes, speeds and accelerations hold for any input."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from washout.conventions import G
from washout.envelope import MotionEnvelope, gentle_limits, run
from washout.perception import THRESHOLDS
from washout.platform import leg_lengths, platform_preset

DT = 0.001
RESEARCH = platform_preset("research")
DIY = platform_preset("diy")

values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1.0, 1.0),
    st.sampled_from([0.0, 1e300, -1e300, 13.0, math.pi / 2, -math.pi / 2]),
)
poses = st.lists(st.lists(values, min_size=6, max_size=6), min_size=1, max_size=60)


def _check(platform, legs0, legs, dt, rel=1e-9):
    """Every command inside the stroke; per-tick change <= v dt; second difference <= a dt^2."""
    L = np.vstack([legs0, legs0, legs])  # at rest before the first command
    P = platform
    assert np.all(L >= P.leg_min - 1e-12) and np.all(L <= P.leg_max + 1e-12)
    dv = np.abs(np.diff(L, axis=0))
    da = np.abs(np.diff(L, 2, axis=0))
    assert dv.max() <= P.leg_velocity_max * dt * (1 + rel) + 1e-15
    assert da.max() <= P.leg_acceleration_max * dt * dt * (1 + rel) + 1e-15


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(poses, st.sampled_from(["research", "diy"]), st.sampled_from([0.001, 0.01]))
def test_no_command_leaves_the_envelope_for_any_input(seq, name, dt):
    P = platform_preset(name)
    env = MotionEnvelope(P, dt)
    outs = [env.step(t) for t in seq]
    legs = np.array([o.legs for o in outs])
    _check(P, np.array(env.legs0), legs, dt)
    pose = np.array([o.pose for o in outs])
    assert np.all(np.isfinite(pose)) and np.all(np.abs(pose) <= np.array(P.excursion) + 1e-12)
    # the legs are those of the pose the actuator stage tracks, or within a step of them
    far = np.abs(leg_lengths(P, pose) - legs).max(axis=1) > 1e-9
    assert all(o.limited for o, f in zip(outs, far, strict=True) if f)


@pytest.mark.parametrize("jit", [False, True])
def test_streaming_and_batch_are_twins(jit):
    rng = np.random.default_rng(1)
    T = rng.normal(scale=0.2, size=(2, 400, 6))
    T[0, 50] = np.nan
    T[1, 100:110] = 1e9
    T[1, 200:260, 4] = np.linspace(0, 20, 60)  # pitch straight through the singularity
    r = run(RESEARCH, DT, T)
    for b in range(2):
        env = MotionEnvelope(RESEARCH, DT, jit=jit)
        outs = [env.step(t) for t in T[b]]
        np.testing.assert_allclose(r.legs[b], [o.legs for o in outs], atol=1e-12)
        np.testing.assert_allclose(r.pose[b], [o.pose for o in outs], atol=1e-9)
        np.testing.assert_array_equal(r.limited[b], [o.limited for o in outs])
    _check(RESEARCH, leg_lengths(RESEARCH, np.zeros(6)), r.legs[1], DT)


def test_a_feasible_target_is_followed_exactly():
    t = np.arange(2000) * DT
    T = np.zeros((t.size, 6))
    # starts at rest (sin^2 ramps), well inside every limit of the research platform
    T[:, 0] = 0.05 * np.sin(np.pi * t) ** 2
    T[:, 4] = 0.05 * np.sin(0.5 * np.pi * t) ** 2
    r = run(RESEARCH, DT, T)
    np.testing.assert_allclose(r.pose, T, atol=1e-12)
    assert not r.limited.any()
    np.testing.assert_allclose(r.legs, leg_lengths(RESEARCH, T), atol=1e-12)


def test_a_step_is_reached_in_the_minimum_time_without_overshoot():
    # x, one DOF: trapezoid of speed v and acceleration a, t = d / v + v / a when d > v^2 / a
    d, v, a = 0.1, RESEARCH.velocity[0], RESEARCH.acceleration[0]
    T = np.zeros((600, 6))
    T[:, 0] = d
    r = run(RESEARCH, DT, T)
    x = r.pose[:, 0]
    assert x.max() <= d + 1e-12
    arrive = (np.flatnonzero(np.abs(x - d) > 1e-9)[-1] + 1) * DT
    assert arrive == pytest.approx(d / v + v / a, abs=5 * DT)  # discrete braking: a few samples


def test_gentle_limits_are_below_the_perception_thresholds():
    vel, acc = gentle_limits(RESEARCH)
    assert acc[0] < THRESHOLDS["fx"] and acc[1] < THRESHOLDS["fy"] and acc[2] < THRESHOLDS["fz"]
    assert vel[3] < THRESHOLDS["wx"] and vel[4] < THRESHOLDS["wy"] and vel[5] < THRESHOLDS["wz"]
    # a return to neutral under them: finite differences of the commanded pose stay below
    start = (0.05, -0.05, 0.03, 0.1, -0.1, 0.05)
    env = MotionEnvelope(DIY, 0.01, start=start)
    lim = gentle_limits(DIY)
    q = np.array([env.step(np.zeros(6), limits=lim).pose for _ in range(2000)])
    q = np.vstack([start, start, q])
    qd = np.diff(q, axis=0) / 0.01
    qa = np.diff(q, 2, axis=0) / 0.01 ** 2
    assert np.all(np.abs(qa[:, :3]).max(axis=0) <= np.array(lim[1][:3]) + 1e-9)
    assert np.all(np.abs(qd[:, 3:]).max(axis=0) <= np.array(lim[0][3:]) + 1e-9)
    np.testing.assert_allclose(q[-1], 0.0, atol=1e-9)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="dt"):
        MotionEnvelope(RESEARCH, 0.0)
    with pytest.raises(ValueError, match="start"):
        MotionEnvelope(RESEARCH, DT, start=(1.0, 0, 0, 0, 0, 0))
    with pytest.raises(ValueError, match="fraction"):
        gentle_limits(RESEARCH, 2.0)


def test_the_euler_singularity_cannot_reach_the_actuators():
    # the case: clipped input drives the washout's attitude through pitch = pi/2
    # (roll then runs away); whatever the washout commands, the envelope keeps every leg in its
    # limits and roll and pitch inside their excursions
    from washout.params import preset
    from washout.realtime import MotionPipeline

    pipe = MotionPipeline(preset("utias"), RESEARCH, DT)
    env = MotionEnvelope(RESEARCH, DT)
    cmd, legs = [], []
    for k in range(3000):
        f = (50.0, -50.0, -G) if k < 1500 else (-50.0, 50.0, -G)  # clipped at 5 g
        r = pipe.step(f, (5.0, 5.0, 5.0))
        o = env.step(r.commanded)  # the washout's pose before the safety limiter
        cmd.append(r.commanded)
        legs.append(o.legs)
        assert abs(o.pose[3]) <= RESEARCH.excursion[3] + 1e-12
        assert abs(o.pose[4]) <= RESEARCH.excursion[4] + 1e-12
    assert np.abs(np.array(cmd)[:, 3:]).max() > 1.0  # the washout's own attitude did run away
    _check(RESEARCH, leg_lengths(RESEARCH, np.zeros(6)), np.array(legs), DT)


def test_kernels_set_up_from_several_threads_at_once():
    # a fresh process, so that the kernels are wrapped by the threads themselves: the lazy
    # set-up once failed with "jit decorator was called on an already jitted function"
    import subprocess
    import sys

    code = ("import threading\n"
            "from washout import envelope\n"
            "errs = []\n"
            "def go():\n"
            "    try:\n"
            "        envelope._jit()\n"
            "    except Exception as e:\n"
            "        errs.append(repr(e))\n"
            "ts = [threading.Thread(target=go) for _ in range(4)]\n"
            "[t.start() for t in ts]\n"
            "[t.join() for t in ts]\n"
            "print(len(errs), errs)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[0] == "0", r.stdout


@pytest.mark.parametrize("jit", [False, True])
def test_chunk_kernel_equals_the_steps_bit_for_bit(jit):
    """track_chunk runs the DOF stage, the IK and limiter and the actuator stage as three
    passes over blocks of rows: the same operations as track() sample by sample, so the same
    outputs and state, wherever the chunks and blocks begin (the limiter and every stage
    acting on part of the rows)."""
    n = 1300
    Q = 0.02 * np.sin(2 * np.pi * 0.5 * DT * np.arange(n)[:, None] + np.arange(6))
    Q[600:900] += 0.6  # toward a corner beyond the excursions: the limiter acts there
    ref = MotionEnvelope(RESEARCH, DT, jit=jit)
    outs = [ref.track(q) for q in Q]
    env = MotionEnvelope(RESEARCH, DT, jit=jit)
    got = [env.track_chunk(Q[a:b]) for a, b in ((0, 1), (1, 300), (300, 301), (301, 1300))]
    pose, legs, flag = (np.concatenate([g[i] for g in got]) for i in range(3))
    np.testing.assert_array_equal(legs, [o.legs for o in outs])
    np.testing.assert_array_equal(pose, [o.pose for o in outs])
    np.testing.assert_array_equal(flag, [o.limited for o in outs])
    np.testing.assert_array_equal(env._st, ref._st)
    assert env.n_limited == ref.n_limited
    assert 0 < flag.sum() < n and flag[600:900].all()
