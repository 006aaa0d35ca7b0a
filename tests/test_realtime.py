"""The real-time loop: equal to the batch pipeline on good input, safe on bad input."""

import math

import numpy as np
import pytest

from washout import cueing, envelope
from washout.conventions import G
from washout.errors import ParameterError, UnstableParametersError
from washout.params import preset
from washout.platform import leg_lengths, limit_pose, platform_preset
from washout.realtime import MotionPipeline
from washout.scenarios import scenario


@pytest.mark.parametrize("compiled", [False, None], ids=["pure", "compiled"])
def test_good_input_matches_batch_cueing_limiter_and_ik(compiled):
    # 100 Hz: the envelope limits 16 samples between 3.9 s and 11.7 s (40 at 200 Hz), every
    # sample compared all the same
    tr = scenario("lane-change", rate=100.0)
    plat = platform_preset("research")
    p = preset("utias")
    loop = MotionPipeline(p, plat, tr.dt, compiled=compiled, envelope=False)
    env = MotionPipeline(p, plat, tr.dt, compiled=compiled)
    outs, eouts = [], []
    for f, w in zip(tr.specific_force, tr.angular_velocity, strict=True):
        outs.append(loop.step(f, w))
        eouts.append(env.step(f, w))
    batch = cueing.run(p, tr)
    commanded = np.array([o.commanded for o in outs])
    np.testing.assert_allclose(commanded, batch.pose, atol=1e-12, rtol=0)
    lim = limit_pose(plat, batch.pose)
    np.testing.assert_allclose(np.array([o.pose for o in outs]), lim.pose, atol=1e-9, rtol=0)
    np.testing.assert_allclose(np.array([o.legs for o in outs]),
                               leg_lengths(plat, lim.pose), atol=1e-9, rtol=0)
    assert all(o.input_ok for o in outs)
    # with the envelope stage (the default): the envelope's numpy batch twin of the limited pose
    ref = envelope.run(plat, tr.dt, lim.pose)
    assert ref.limited.any()
    np.testing.assert_allclose(np.array([o.legs for o in eouts]), ref.legs, atol=1e-9, rtol=0)
    np.testing.assert_allclose(np.array([o.pose for o in eouts]), ref.pose, atol=1e-9, rtol=0)
    assert [o.limited for o in eouts] == (ref.limited | lim.acted).tolist()


@pytest.mark.parametrize("compiled", [False, None], ids=["pure", "compiled"])
def test_non_finite_input_is_held_then_treated_as_rest(compiled):
    plat = platform_preset("research")
    dt = 0.01
    loop = MotionPipeline(preset("utias"), plat, dt, hold_time=0.05, compiled=compiled)
    surge = (2.0, 0.0, -G)
    for _ in range(200):
        loop.step(surge, (0, 0, 0))
    held = MotionPipeline(preset("utias"), plat, dt, hold_time=0.05)
    for _ in range(200):
        held.step(surge, (0, 0, 0))
    # 5 bad samples are within the hold time: identical to receiving the last good one
    for _ in range(5):
        a = loop.step((math.nan, 0, -G), (0, 0, 0))
        b = held.step(surge, (0, 0, 0))
        assert not a.input_ok
        assert a.pose == b.pose
    # after that, the vehicle is taken to be at rest: the platform washes back to neutral
    for _ in range(3000):
        out = loop.step((math.nan,) * 3, (math.inf, 0, 0))
        assert all(math.isfinite(v) for v in out.legs)
    assert np.allclose(out.pose, 0.0, atol=1e-4)
    assert loop.n_bad_input == 3005


def test_wild_input_never_leaves_the_stroke():
    plat = platform_preset("diy")
    loop = MotionPipeline(preset("utias"), plat, 0.005)
    rng = np.random.default_rng(1)
    legs = []
    for _ in range(2000):
        out = loop.step(rng.uniform(-200, 200, 3), rng.uniform(-50, 50, 3))
        legs.append(out.legs)
        assert not out.input_ok  # clipped
    legs = np.array(legs)
    assert np.all(np.isfinite(legs))
    assert legs.min() >= plat.leg_min and legs.max() <= plat.leg_max
    assert loop.n_limited > 0


def test_refuses_unstable_parameters_and_bad_period():
    import dataclasses

    p = preset("utias")
    bad = dataclasses.replace(p, rotational=dataclasses.replace(p.rotational,
                                                                omega_n=(1.0, -1.0, 1.0)))
    with pytest.raises(UnstableParametersError, match="rotational"):
        MotionPipeline(bad, platform_preset("research"), 0.001)
    with pytest.raises(ParameterError, match="dt"):
        MotionPipeline(p, platform_preset("research"), 0.0)


@pytest.mark.parametrize("compiled", [False, None], ids=["pure", "compiled"])
def test_step_rows_equals_one_step_per_row(compiled):
    """A stream's blocks (washout stream) give exactly what one step per sample gives: the
    limiter and the envelope acting, bad and clipped rows included."""
    tr = scenario("lane-change", rate=200.0)
    plat = platform_preset("research")
    X = np.hstack([tr.specific_force, tr.angular_velocity])
    X[40] = np.nan  # a dropped sample: held
    X[41, 0] = 1e6  # clipped
    one = MotionPipeline(preset("utias"), plat, tr.dt, compiled=compiled)
    rows = MotionPipeline(preset("utias"), plat, tr.dt, compiled=compiled)
    outs = [one.step(x[:3], x[3:]) for x in X]
    got = [rows.step_rows(X[a:b]) for a, b in ((0, 1), (1, 40), (40, 300), (300, tr.n))]
    pose, legs, lim, ok = (np.concatenate(c) for c in zip(*got, strict=True))
    np.testing.assert_array_equal(pose, [o.pose for o in outs])
    np.testing.assert_array_equal(legs, [o.legs for o in outs])
    np.testing.assert_array_equal(lim, [o.limited for o in outs])
    np.testing.assert_array_equal(ok, [o.input_ok for o in outs])
    assert lim.any() and not ok[40] and not ok[41] and ok[0]
    assert rows.n_limited == one.n_limited and rows.n_bad_input == one.n_bad_input
