"""The nonlinear (gain-scheduled) washout against the optimal filter, the exact Riccati solution
between grid nodes and Telban & Cardullo's reported behaviour."""

import dataclasses
import json

import numpy as np
import pytest
from scipy import signal

from washout import cueing
from washout.cli import main
from washout.conventions import F_REST
from washout.errors import ParameterError
from washout.families import _lq, nonlinear
from washout.families.nonlinear import NonlinearParams
from washout.params import ParameterSpace, WashoutParams, preset
from washout.stability import check_params
from washout.trajectory import Trajectory


def _smooth(n, rate, seed, scale):
    rng = np.random.default_rng(seed)
    sos = signal.butter(2, 1.0, fs=rate, output="sos")
    x = signal.sosfilt(sos, rng.standard_normal((n, 3)), axis=0)
    return x * scale / x.std(axis=0) * np.minimum(1.0, np.arange(n) / (2 * rate))[:, None]


def _traj(n=1000, rate=100.0, scale=1.5):
    return Trajectory(np.arange(n) / rate, _smooth(n, rate, 3, scale) + F_REST,
                      _smooth(n, rate, 4, 0.1))


def _held(a, n=1000, rate=100.0):
    t = np.arange(n) / rate
    f = np.zeros((n, 3))
    f[:, 0] = np.where(t >= 1.0, a, 0.0)
    f[:, 2] = np.where(t >= 1.0, a / 2, 0.0)
    return Trajectory(t, f + F_REST, np.zeros((n, 3)))


def _linear(p):
    return dataclasses.replace(p, family=dataclasses.replace(p.family, growth=(0.0, 0.0, 0.0),
                                                            growth_yaw=0.0))


def test_without_growth_it_is_the_optimal_filter():
    """Same LQ problem and bilinear map, another realisation (state space vs sections)."""
    tr = _traj()
    p = _linear(preset("nonlinear"))
    opt = dataclasses.replace(p, family=None)
    from washout.families.optimal import OptimalParams

    fields = {f.name: getattr(p.family, f.name) for f in dataclasses.fields(OptimalParams)}
    opt = dataclasses.replace(p, family=OptimalParams(**fields))
    a, b = cueing.run(p, tr), cueing.run(opt, tr)
    scale = np.abs(b.pose).max(axis=0)
    assert np.all(np.abs(a.pose - b.pose).max(axis=0) <= 1e-9 * scale)


def test_streaming_equals_batch_and_the_batch_kernel():
    tr = _traj(600)
    p = preset("nonlinear")
    batch = cueing.run(p, tr)  # short: the pure-Python path
    s = cueing.stream(p, tr.dt)
    out = [s.step(f, w) for f, w in zip(tr.specific_force, tr.angular_velocity, strict=True)]
    np.testing.assert_allclose([o.pose for o in out], batch.pose, rtol=0, atol=1e-12)
    np.testing.assert_allclose([o.felt_specific_force for o in out],
                               batch.felt_specific_force, rtol=0, atol=1e-12)
    # the batch kernel (numba compiles it for long logs) against the stepper, run as plain
    # Python here so the suite does not pay numba's compile
    fs = cueing.scale_forces(tr.specific_force, p)
    sch = nonlinear.schedule(p.family, "surge", tr.dt)
    w = np.column_stack([fs[:200, 0], np.zeros(200)])
    y = nonlinear._kernel(sch.M, sch.dM, np.asarray(sch.grid), sch.initial_state(w[0]), w,
                          sch.q, sch.inv_scale2, sch.max_weight, sch.n_out)
    b = nonlinear._run_channel(sch, w, compiled=False)
    for j, k in enumerate(sch.outputs):
        np.testing.assert_allclose(y[:, j], b[k], rtol=0, atol=1e-12)


def test_grid_nodes_are_exact_riccati_solutions_and_between_nodes_close():
    """At a node the discrete loop is the bilinear map of the Riccati closed loop; halfway
    (in m) between two nodes the interpolated loop stays within 2 % of the exact one's
    response to a unit step (DC gain)."""
    p = preset("nonlinear").family
    dt = 0.01
    s = nonlinear.schedule(p, "heave", dt)
    for i in (0, 3, len(s.grid) - 1):
        cl = _lq.design("heave", p, pos_weight=s.grid[i])
        Ad, Bd, Cd, Dd, _ = signal.cont2discrete((cl.A, cl.B, cl.C, cl.D), dt, method="bilinear")
        np.testing.assert_allclose(s.M[i], np.block([[Cd, Dd], [Ad, Bd]]), rtol=1e-9,
                                   atol=1e-12)
    m = 0.5 * (s.grid[2] + s.grid[3])
    i, a = s.node(m)
    M = s.M[i] + a * s.dM[i]
    no, n = s.n_out, s.M.shape[1] - s.n_out
    dc_interp = M[:no, :n] @ np.linalg.solve(np.eye(n) - M[no:, :n], M[no:, n:]) + M[:no, n:]
    cl = _lq.design("heave", p, pos_weight=m)
    dc_exact = -cl.C @ np.linalg.solve(cl.A, cl.B) + cl.D
    assert abs(dc_interp[0, 0] - dc_exact[0, 0]) <= 0.02 * abs(dc_exact[0, 0])


def test_large_cues_wash_out_faster_small_ones_as_the_optimal_filter():
    """Telban & Cardullo (abstract): 'sustaining small cues for longer durations and washing
    out large cues more quickly compared to the optimal algorithm'."""
    p = preset("nonlinear")
    lin = _linear(p)
    ratios = []
    for a in (0.1, 3.0):
        tr = _held(a)
        x_nl = np.abs(cueing.run(p, tr).pose[:, 0]).max()
        x_lin = np.abs(cueing.run(lin, tr).pose[:, 0]).max()
        ratios.append(x_nl / x_lin)
    assert ratios[0] > 0.99      # small cue: the optimal filter's excursion
    assert ratios[1] < 0.9       # large cue: pulled back harder


def test_check_covers_both_ends_of_the_weight_interval():
    rep = check_params(preset("nonlinear"))
    assert rep.stable
    names = [c.name for c in rep.channels]
    assert any(n.startswith("nonlinear.surge.lo.") for n in names)
    assert any(n.startswith("nonlinear.yaw.hi.") for n in names)


def test_validation_and_tuning_space():
    with pytest.raises(ParameterError, match=r"nonlinear\.max_weight"):
        NonlinearParams(max_weight=1.0)
    with pytest.raises(ParameterError, match=r"nonlinear\.growth"):
        NonlinearParams(growth=(1.0, -1.0, 0.0))
    with pytest.raises(ParameterError, match="at most one cueing family"):
        WashoutParams.from_dict({"optimal": {}, "nonlinear": {}})
    space = ParameterSpace.default(preset("nonlinear"))
    assert {"nonlinear.growth.x", "nonlinear.max_weight", "nonlinear.position.z"} <= set(
        space.names)


def test_cli_simulate(capsys):
    # 50 Hz: under COMPILE_MIN_SAMPLES, so the suite does not pay numba's compile
    assert main(["simulate", "--scenario", "step", "--rate", "50", "--params", "nonlinear",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["feasible"] in (True, False)
    assert out["metrics"]["correlation"]["fx"] > 0.5
    assert main(["check", "--params", "nonlinear", "--json"]) == 0


@pytest.mark.parametrize("channel", ["surge", "heave", "yaw"])
def test_newton_grid_equals_the_schur_riccati_solver(channel):
    """Every grid node's gain (Kleinman's iteration from the previous node) equals scipy's
    Schur-based solve_continuous_are of that node's problem."""
    fam = NonlinearParams(position=(0.1, 0.1, 0.08), max_weight=40.0)
    for m, cl in zip(nonlinear.weight_grid(fam), nonlinear.grid_designs(fam, channel),
                     strict=True):
        ref = _lq.design(channel, fam, pos_weight=m)   # no start: the Schur solver
        for k, k_ref in zip(cl.gain, ref.gain, strict=True):
            np.testing.assert_allclose(k, k_ref, rtol=1e-8, atol=1e-9 * np.abs(k_ref).max())


def test_newton_from_a_destabilising_start_falls_back_to_schur():
    fam = NonlinearParams()
    m = _lq.channel_model("heave", fam)
    bad = np.zeros((1, m.A.shape[0] + 1))   # K = 0: the open loop has poles at the origin
    got = _lq.lq_gain(m, bad)
    ref = _lq.lq_gain(m)
    np.testing.assert_allclose(np.hstack(got), np.hstack(ref), rtol=1e-12)


def test_compiled_kernel_is_bit_identical_to_the_pure_stepper():
    """The batch may switch from the stepper to the numba kernel after a few runs
    (_shared.use_kernel): only a bit-identical kernel makes that invisible."""
    p = preset("nonlinear")
    tr = _traj(n=600)
    fs, ws = nonlinear._shared.scaled_inputs(p, tr)
    inputs = nonlinear._channel_inputs(fs, ws)
    for ch in ("surge", "yaw"):
        s = nonlinear.schedule(p.family, ch, tr.dt)
        w = np.column_stack(inputs[ch]) * 8.0      # large cues: the weight moves on the grid
        a = nonlinear._run_channel(s, w, compiled=False)
        b = nonlinear._run_channel(s, w, compiled=True)
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{ch} {k}")
