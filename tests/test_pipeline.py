"""The pipeline: batch and streaming twins, chunked runs, compiled and pure paths, metrics."""

import dataclasses

import numpy as np
import pytest

from washout import pipeline
from washout.fitness import FitnessWeights
from washout.metrics import compute_metrics
from washout.params import preset
from washout.perception import VestibularModel, felt_in_simulator
from washout.platform import StewartPlatform, platform_preset
from washout.scenarios import scenario
from washout.simulation import simulate


def _head_platform():
    d = platform_preset("research").to_dict()
    d["name"] = "head"
    d["head_offset"] = [0.1, 0.0, -0.9]
    return StewartPlatform.from_dict(d)


def test_stage_order_is_the_documented_one():
    assert pipeline.STAGES == ("cueing", "head_pose", "joint_pose", "limiter", "envelope",
                               "kinematics",
                               "felt", "perception", "metrics", "fitness")


def test_felt_stage_equals_the_perception_module_definition():
    rng = np.random.default_rng(0)
    a, e, de = rng.normal(size=(3, 50, 3))
    f, w = pipeline.felt(a, e, de)
    f_ref, w_ref = felt_in_simulator(a, e, de)
    np.testing.assert_allclose(f, f_ref, atol=1e-13)
    np.testing.assert_allclose(w, w_ref, atol=1e-13)
    for k in (0, 17, 49):
        fs, ws = pipeline._felt_step(a[k], e[k], de[k])
        np.testing.assert_allclose(fs, f[k], atol=1e-14)
        np.testing.assert_allclose(ws, w[k], atol=1e-14)


@pytest.mark.parametrize("name, plat", [("utias", "diy"), ("improved", "head")])
def test_streaming_twin_equals_batch(name, plat):
    """Every stage one sample at a time (pure floats) against the batch run, to 1e-12,
    including the judged outcome; the limiter acts on the diy platform."""
    tr = scenario("braking", rate=50.0)
    P = _head_platform() if plat == "head" else platform_preset(plat)
    p = preset(name)
    res = simulate(p, tr, platform=P, chunk=111)
    s = pipeline.Stream(p, P, tr.dt, judge=True, weights=FitnessWeights())
    outs = [s.step(f, w) for f, w in zip(tr.specific_force, tr.angular_velocity, strict=True)]
    assert res.limiter_acted > 0 or plat == "head"
    np.testing.assert_allclose([o.commanded for o in outs], res.pose, atol=1e-12, rtol=0)
    np.testing.assert_allclose([o.limited for o in outs], res.limited.pose, atol=1e-9, rtol=0)
    np.testing.assert_allclose([o.legs for o in outs], res.legs, atol=1e-9, rtol=0)
    np.testing.assert_allclose([o.perceived for o in outs], res.perceived()[1], atol=1e-9,
                               rtol=0)
    out = s.finish()
    assert out.limiter_acted == res.limiter_acted
    np.testing.assert_allclose(out.terms, [res.fitness.terms[k] for k in
                                           ("err", "err_der", "cor", "dis")], rtol=1e-10)
    np.testing.assert_allclose(out.constraints, [res.fitness.constraints["st4_excursion"],
                                                 res.fitness.constraints["st5_capacity"]],
                               rtol=1e-10, atol=1e-12)
    for k, v in res.metrics.correlation.items():
        assert out.metrics.correlation[k] == pytest.approx(v, rel=1e-9, abs=1e-12)


def test_streaming_twin_equals_batch_without_limiting():
    """Where the limiter never acts the twins agree to 1e-12 throughout."""
    tr = scenario("lane-change", rate=50.0)
    P = platform_preset("research")
    p = preset("improved")
    res = simulate(p, tr, platform=P)
    assert res.limiter_acted == 0
    s = pipeline.Stream(p, P, tr.dt, judge=True, weights=FitnessWeights())
    outs = [s.step(f, w) for f, w in zip(tr.specific_force, tr.angular_velocity, strict=True)]
    for key, ref in (("commanded", res.pose), ("limited", res.limited.pose), ("legs", res.legs),
                     ("perceived", res.perceived()[1])):
        np.testing.assert_allclose([getattr(o, key) for o in outs], ref, atol=1e-12, rtol=0)


@pytest.mark.parametrize("plat", ["diy", "head"])
def test_chunked_simulation_equals_one_chunk(plat):
    """State carried across chunks (filters, limiter window, differences, running sums)."""
    tr = scenario("paper", rate=20.0)
    P = _head_platform() if plat == "head" else platform_preset(plat)
    p = preset("utias")
    one = simulate(p, tr, platform=P, chunk=10**9)
    many = simulate(p, tr, platform=P, chunk=37)
    for a, b in ((one.pose, many.pose), (one.legs, many.legs),
                 (one.perceived()[1], many.perceived()[1]), (one.limited.pose,
                                                              many.limited.pose)):
        np.testing.assert_allclose(a, b, atol=1e-12, rtol=0)
    assert one.limiter_acted == many.limiter_acted
    for k in ("correlation", "max_error", "ise", "rms_error", "excursion"):
        for dof, v in getattr(one.metrics, k).items():
            assert getattr(many.metrics, k)[dof] == pytest.approx(v, rel=1e-10, abs=1e-13)
    assert many.fitness.total == pytest.approx(one.fitness.total, rel=1e-11)
    for k, v in one.fitness.constraints.items():
        assert many.fitness.constraints[k] == pytest.approx(v, rel=1e-12)
    for field in dataclasses.fields(one.utilisation)[1:]:  # after the platform name
        np.testing.assert_allclose(getattr(many.utilisation, field.name),
                                   getattr(one.utilisation, field.name), rtol=1e-12)


def test_chunked_metrics_equal_one_shot_formulas():
    """The running sums of the metrics stage against numpy's own one-shot figures."""
    rng = np.random.default_rng(3)
    n, dt = 1000, 0.01
    ref = np.cumsum(rng.normal(size=(n, 6)), axis=0)
    sim = 0.7 * ref + rng.normal(size=(n, 6)) + 50.0  # an offset the shifted sums must handle
    ref[:, 4] = 3.0                                    # a DOF the reference does not excite
    pose = rng.normal(size=(n, 6))
    from washout.metrics import MetricsAccumulator

    acc = MetricsAccumulator(dt)
    for s in np.array_split(np.arange(n), [1, 2, 300, 301, 777]):
        acc.update(ref[s], sim[s], pose[s])
    m = acc.result()
    err = sim - ref
    for j, d in enumerate(("fx", "fy", "fz", "wx", "wy", "wz")):
        r = 0.0 if j == 4 else np.corrcoef(ref[:, j], sim[:, j])[0, 1]
        assert m.correlation[d] == pytest.approx(r, rel=1e-12, abs=1e-15)
        assert m.ise[d] == pytest.approx(np.trapezoid(err[:, j] ** 2, dx=dt), rel=1e-12)
        assert m.rms_error[d] == pytest.approx(np.sqrt(np.mean(err[:, j] ** 2)), rel=1e-12)
        assert m.max_error[d] == np.abs(err[:, j]).max()
        assert m.excited[d] == (j != 4)
    assert list(m.excursion.values()) == list(np.abs(pose).max(axis=0))
    one = compute_metrics(ref, sim, pose, dt)
    assert one.correlation == pytest.approx(m.correlation, rel=1e-12)


def test_compiled_and_pure_paths_agree():
    pytest.importorskip("numba")
    tr = scenario("braking", rate=50.0)
    P = _head_platform()
    p = dataclasses.replace(preset("improved"), force_gain=(1.2, 1.2, 1.0))
    a = pipeline.simulate(p, tr, platform=P, weights=FitnessWeights(), compiled=False)[0]
    b = pipeline.simulate(p, tr, platform=P, weights=FitnessWeights(), compiled=True)[0]
    assert a.limiter_acted == b.limiter_acted > 0
    np.testing.assert_allclose(a.terms, b.terms, rtol=1e-10)
    np.testing.assert_allclose(a.constraints, b.constraints, rtol=1e-10)
    for k, v in a.metrics.correlation.items():
        assert b.metrics.correlation[k] == pytest.approx(v, rel=1e-9, abs=1e-12)


def test_reference_side_in_chunks_equals_whole():
    tr = scenario("paper", rate=20.0)
    whole = pipeline.reference(tr, compiled=False)
    side = pipeline.VehicleSide(VestibularModel(tr.dt), tr.dt, tr.initial_attitude)
    parts = [side.run(tr.specific_force[s], tr.angular_velocity[s])
             for s in (slice(0, 5), slice(5, 600), slice(600, None))]
    np.testing.assert_allclose(np.concatenate([r for r, _ in parts]), whole.vehicle_rates,
                               atol=1e-12, rtol=0)
    np.testing.assert_allclose(np.concatenate([p for _, p in parts]), whole.reference,
                               atol=1e-12, rtol=0)


@pytest.mark.parametrize("rate", [100.0, 200.0])
def test_tilt_rate_limiter_reversals_set_st5_by_the_sample_rate(rate):
    """The `st5_capacity = +1.0 exactly` of a noisy log (issue 8): the tilt rate limiter
    limits the rate only, so where the tilt command reverses faster than it, the tilt rate
    jumps from +r to -r in one sample and the second difference is 2 r / dt, whatever the
    motion: 2 (3 deg/s) / 0.01 s = 600 deg/s^2, twice the research platform's 300 deg/s^2, so
    st5 = 1 at 100 Hz, 3 at 200 Hz. A measurement of the sample rate, not of the motion."""
    import math

    rng = np.random.default_rng(1)
    n = int(20 * rate)
    t = np.arange(n) / rate
    f = np.column_stack([np.zeros(n), 3 * np.sin(0.5 * t) + 0.5 * rng.standard_normal(n),
                         np.full(n, -9.80665)])
    from washout.trajectory import Trajectory

    tr = Trajectory(t, f, np.zeros((n, 3)))
    P = platform_preset("research")
    res = simulate(preset("utias"), tr, platform=P, keep=False)
    r = preset("utias").tilt.rate_limit
    expected = 2 * r * rate / P.acceleration[3]
    assert res.utilisation.dof_acceleration[3] == pytest.approx(expected, rel=1e-9)
    assert res.fitness.constraints["st5_capacity"] == pytest.approx(expected - 1, rel=1e-9)
    assert math.isclose(expected, rate / 50.0)


def test_compiled_sos_bank_equals_sosfilt_per_channel():
    pytest.importorskip("numba")
    from scipy import signal

    from washout import _sosbank

    rng = np.random.default_rng(5)
    sos = [signal.butter(k, 0.1 * (k + 1), output="sos") for k in (1, 2, 4)]
    X = rng.standard_normal((3, 500))
    coef, idx = _sosbank.coefficients(sos)
    z = np.zeros((idx[-1], 2))
    Y = np.hstack([_sosbank.run(X[:, s], coef, idx, z) for s in (slice(0, 7), slice(7, None))])
    for j, s in enumerate(sos):
        np.testing.assert_allclose(Y[j], signal.sosfilt(s, X[j]), rtol=0, atol=1e-14)


def test_fitness_hot_path_equals_simulate():
    """FitnessProblem (one chunk, maxima only, no limiter) and simulate (chunks, counts)
    judge the same commanded motion: the same terms and constraints."""
    from washout.fitness import FitnessProblem
    from washout.params import ParameterSpace

    tr = scenario("paper", rate=25.0)
    P = platform_preset("diy")
    space = ParameterSpace.default(preset("improved"))
    rng = np.random.default_rng(2)
    prob = FitnessProblem([tr], P, space=space)
    for x in rng.uniform(space.bounds[:, 0], space.bounds[:, 1], (3, len(space.dims))):
        p = space.to_params(x)
        a = prob.evaluate(p)
        b = simulate(p, tr, platform=P, chunk=301, keep=False).fitness
        assert a.feasible == b.feasible
        for k, v in a.constraints.items():
            assert b.constraints[k] == pytest.approx(v, rel=1e-12, abs=1e-15)
        for k, v in a.terms.items():
            assert b.terms[k] == pytest.approx(v, rel=1e-10)


@pytest.mark.parametrize("plat", ["head", "research"])
def test_fused_fitness_kernel_equals_the_stages_and_the_pure_path(plat):
    """The fitness hot path in one compiled call (kernels.FitnessKernel) against the same
    stages run one by one (compiled: the same per-sample bodies, so exactly equal) and the
    pure path (numpy, scipy's sosfilt: tested against lsim elsewhere), with and without a head
    offset."""
    pytest.importorskip("numba")
    tr = scenario("paper", rate=25.0)
    P = _head_platform() if plat == "head" else platform_preset(plat)
    ref = pipeline.reference(tr)
    w = FitnessWeights()
    for name in ("utias", "improved"):
        p = preset(name)
        fused = pipeline.evaluate(p, ref, P, w)
        staged = pipeline.evaluate(p, ref, P, w, keep=True)
        pure = pipeline.evaluate(p, ref, P, w, compiled=False)
        assert not fused.frames and staged.frames  # the two paths ran
        np.testing.assert_array_equal(fused.terms, staged.terms)
        np.testing.assert_array_equal(fused.constraints, staged.constraints)
        np.testing.assert_allclose(fused.terms, pure.terms, rtol=1e-10)
        np.testing.assert_allclose(fused.constraints, pure.constraints, rtol=1e-12)


@pytest.mark.parametrize("counts", [True, False])
def test_compiled_utilisation_pass_equals_numpy(counts):
    pytest.importorskip("numba")
    from washout.platform import UtilisationAccumulator

    P = platform_preset("diy")
    rng = np.random.default_rng(4)
    q = np.cumsum(rng.normal(scale=0.004, size=(700, 6)), axis=0)
    accs = [UtilisationAccumulator(P, 0.01, counts=counts, compiled=c) for c in (False, True)]
    one = UtilisationAccumulator(P, 0.01, counts=counts, compiled=False)
    one.update(q)
    for s in (slice(0, 1), slice(1, 2), slice(2, 3), slice(3, 400), slice(400, 700)):
        for a in accs:
            a.update(q[s])
    ref, got = accs[0].fields(), accs[1].fields()
    for k, v in one.fields().items():  # single samples chunks carry the history too
        np.testing.assert_allclose(ref[k], v, rtol=1e-12, err_msg=k)
    assert accs[1]._kernel is not None and accs[0]._kernel is None
    keys = ref if counts else ("stroke", "leg_velocity", "leg_acceleration", "excursion",
                               "dof_velocity", "dof_acceleration", "min_stroke_margin")
    for k in keys:
        np.testing.assert_array_equal(got[k], ref[k], err_msg=k)
    assert ref["n_violations"] > 0 or not counts


def test_envelope_stage_bounds_the_legs_and_carries_across_chunks():
    """Stage ``envelope``: the legs simulate outputs stay within the stroke, their per-sample
    change within v_max dt and their second difference within a_max dt^2 (issue 10's bounds,
    from the platform's datasheet values, not from the envelope), where the limiter's legs
    alone break them; chunked equals one chunk; ``envelope=False`` gives the limited pose's
    legs (inverse kinematics, independent of the envelope)."""
    from washout.platform import leg_lengths

    tr = scenario("braking", rate=50.0)
    P = platform_preset("diy")
    p = preset("utias")
    one = simulate(p, tr, platform=P, chunk=10**9)
    many = simulate(p, tr, platform=P, chunk=37)
    off = simulate(p, tr, platform=P, envelope=False)
    assert off.envelope_acted is None and off.enveloped is None
    np.testing.assert_allclose(off.legs, leg_lengths(P, off.limited.pose), atol=1e-12)
    dt, eps = tr.dt, 1e-9
    assert np.abs(np.diff(off.legs, axis=0)).max() > P.leg_velocity_max * dt  # it is needed
    L = np.vstack([leg_lengths(P, np.zeros(6)), one.legs])  # from rest at neutral
    assert L.min() >= P.leg_min - eps and L.max() <= P.leg_max + eps
    assert np.abs(np.diff(L, axis=0)).max() <= P.leg_velocity_max * dt + eps
    L2 = np.vstack([L[:1], L])
    assert np.abs(np.diff(L2, 2, axis=0)).max() <= P.leg_acceleration_max * dt**2 + eps
    assert one.envelope_acted == many.envelope_acted == int(one.enveloped.sum()) > 0
    np.testing.assert_array_equal(one.enveloped, many.enveloped)
    for a, b in ((one.legs, many.legs), (one.limited.pose, many.limited.pose),
                 (one.perceived()[1], many.perceived()[1])):
        np.testing.assert_allclose(a, b, atol=1e-12, rtol=0)
    for field in dataclasses.fields(one.utilisation_limited)[1:]:
        np.testing.assert_allclose(getattr(many.utilisation_limited, field.name),
                                   getattr(one.utilisation_limited, field.name), rtol=1e-12)
    # the limited motion's utilisation is the enveloped one's; the commanded one is unchanged
    assert float(one.utilisation_limited.peak) < float(off.utilisation_limited.peak)
    for field in dataclasses.fields(one.utilisation)[1:]:
        np.testing.assert_array_equal(getattr(off.utilisation, field.name),
                                      getattr(one.utilisation, field.name))


def test_streaming_twin_counts_the_envelope_like_batch():
    tr = scenario("braking", rate=50.0)
    P = platform_preset("diy")
    p = preset("utias")
    res = simulate(p, tr, platform=P, chunk=111)
    s = pipeline.Stream(p, P, tr.dt, judge=True, weights=FitnessWeights())
    outs = [s.step(f, w) for f, w in zip(tr.specific_force, tr.angular_velocity, strict=True)]
    assert [o.enveloped for o in outs] == res.enveloped.tolist()
    assert s.finish().envelope_acted == res.envelope_acted > 0


def test_short_run_without_numba_loaded_runs_the_interpreted_envelope_equal(monkeypatch):
    """A short simulate in a process that has not loaded numba runs the envelope's
    interpreted kernel (AUTO_COMPILED_ENVELOPE_MIN); it equals the compiled one."""
    import sys

    tr = scenario("braking", rate=50.0)
    assert tr.n < pipeline.AUTO_COMPILED_ENVELOPE_MIN
    P, p = platform_preset("diy"), preset("utias")
    fast = simulate(p, tr, platform=P)
    monkeypatch.delitem(sys.modules, "numba", raising=False)
    seen = []
    real = pipeline._envelope
    monkeypatch.setattr(pipeline, "_envelope",
                        lambda *a: seen.append(a[2]) or real(*a))
    slow = simulate(p, tr, platform=P)
    assert seen == [False]
    assert slow.envelope_acted == fast.envelope_acted > 0
    np.testing.assert_allclose(slow.legs, fast.legs, atol=1e-12, rtol=0)


def _frame_arrays(frame):
    out = {k: v for k, v in vars(frame).items() if isinstance(v, np.ndarray)}
    out.update({f"cues.{k}": v for k, v in vars(frame.cues).items()
                if isinstance(v, np.ndarray)})
    return out


@pytest.mark.parametrize("compiled", [True, False])
def test_chunks_results_are_not_overwritten_by_later_chunks(compiled):
    """The run reuses work buffers across chunks of one length (the cueing kernel's rotation
    entries) and drops each chunk's arrays before the next: every chunk's kept results are
    still what they were when that chunk was fed, and equal the one-chunk run's."""
    if compiled:
        pytest.importorskip("numba")
    tr = scenario("paper", rate=50.0)
    P = _head_platform()
    p = preset("improved")
    w = FitnessWeights()
    seen = []
    res, refs = pipeline.simulate(p, tr, platform=P, weights=w, chunk=64, compiled=compiled,
                                  on_chunk=lambda s, fr, r: seen.append(
                                      ({k: v.copy() for k, v in _frame_arrays(fr).items()},
                                       r.copy())))
    assert len(res.frames) == len(seen) == -(-tr.n // 64) > 3
    for fr, r, (arrays, r0) in zip(res.frames, refs, seen, strict=True):
        now = _frame_arrays(fr)
        assert now.keys() == arrays.keys()
        for k, v in arrays.items():
            np.testing.assert_array_equal(now[k], v, err_msg=k)
        np.testing.assert_array_equal(r, r0)
    one, _ = pipeline.simulate(p, tr, platform=P, weights=w, chunk=10**9, compiled=compiled)
    whole = _frame_arrays(one.frames[0])
    for k in whole:
        if whole[k].ndim and whole[k].shape[0] == tr.n:
            got = np.concatenate([_frame_arrays(fr)[k] for fr in res.frames])
            np.testing.assert_allclose(got, whole[k], rtol=0, atol=1e-12, err_msg=k)
