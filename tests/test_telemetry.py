"""Tests of washout.telemetry: CSV logs in and out, units, gravity, angles, bad files."""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from washout.conventions import G, matrix_from_euler
from washout.errors import TrajectoryError
from washout.telemetry import (
    CsvOptions,
    parse_mapping,
    read_csv,
    resample,
    write_csv,
)
from washout.trajectory import Trajectory

HEADER = "t,fx,fy,fz,wx,wy,wz"


def _write(tmp_path, text, name="log.csv", encoding="utf-8"):
    path = tmp_path / name
    path.write_text(text, encoding=encoding)
    return path


def _rest_rows(n, dt=0.01, t0=0.0):
    return "".join(f"{t0 + k * dt!r},0,0,-9.81,0,0,0\n" for k in range(n))


def _random_trajectory(n=50, seed=0, name="random"):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 100.0
    f = rng.normal(size=(n, 3)) + [0.0, 0.0, -G]
    w = rng.normal(scale=0.3, size=(n, 3))
    return Trajectory(t, f, w, name=name)


def _read_quiet(path, options=None, **kw):
    """read_csv with every warning turned into an error (a clean file must not warn)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return read_csv(path, options, **kw)


# --------------------------------------------------------------------------------- round trip


def test_round_trip_is_exact(tmp_path):
    tr = _random_trajectory(name="demo run")
    path = tmp_path / "out.csv"
    write_csv(path, tr)
    back = _read_quiet(path)
    assert back.name == "demo run"
    np.testing.assert_array_equal(back.t, tr.t)
    np.testing.assert_array_equal(back.specific_force, tr.specific_force)
    np.testing.assert_array_equal(back.angular_velocity, tr.angular_velocity)
    assert path.read_text().splitlines()[2] == HEADER
    assert _read_quiet(path, name="other").name == "other"


def test_write_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "out.csv"
    write_csv(path, _random_trajectory(seed=1))
    original = path.read_bytes()

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        write_csv(path, _random_trajectory(seed=2))
    assert path.read_bytes() == original
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]  # no temp file left


def test_write_rejects_non_trajectory(tmp_path):
    with pytest.raises(TrajectoryError, match="expected a Trajectory"):
        write_csv(tmp_path / "x.csv", np.zeros((3, 7)))


# ------------------------------------------------------------------------------ column mapping


def test_game_style_log_with_mapping(tmp_path):
    text = (
        "\ufeff# exported by SomeGame telemetry\n"
        "\n"
        " Timestamp ; velYaw ; accSurge ; accSway ; accHeave ; velRoll ; velPitch ; speed \n"
        "0.00 ; 0.3 ; 1.0 ; 2.0 ; -9.8 ; 0.1 ; 0.2 ; 33\n"
        "# a comment in the middle\n"
        "0.01 ; 0.6 ; 1.5 ; 2.5 ; -9.7 ; 0.4 ; 0.5 ; 34\n"
        "0.02 ; 0.6 ; 1.5 ; 2.5 ; -9.7 ; 0.4 ; 0.5 ; 34\n"
    )
    path = _write(tmp_path, text, "game.csv")
    opts = CsvOptions(columns=parse_mapping(
        "t=Timestamp, fx=accSurge, fy=accSway, fz=accHeave, wx=velRoll, wy=velPitch, wz=velYaw"
    ))
    tr = _read_quiet(path, opts)
    assert tr.name == "game"
    np.testing.assert_allclose(tr.t, [0.0, 0.01, 0.02])
    np.testing.assert_allclose(tr.specific_force,
                               [[1.0, 2.0, -9.8], [1.5, 2.5, -9.7], [1.5, 2.5, -9.7]])
    np.testing.assert_allclose(tr.angular_velocity, [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6],
                                                     [0.4, 0.5, 0.6]])


def test_default_names_are_case_insensitive_and_time_alias(tmp_path):
    path = _write(tmp_path, "Time,FX,Fy,fz,WX,wy,wZ\n" + _rest_rows(3))
    tr = _read_quiet(path)
    assert tr.n == 3


def test_negated_column(tmp_path):
    path = _write(tmp_path, "t,fx,fy,up,wx,wy,wz\n0,0,0,9.81,0,0,0\n0.01,0,0,9.81,0,0,0\n"
                           "0.02,0,0,9.81,0,0,0\n")
    tr = _read_quiet(path, CsvOptions(columns={"fz": "-up"}))
    np.testing.assert_allclose(tr.specific_force[:, 2], -9.81)


_names = st.text(alphabet="abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ_0123456789",
                 min_size=1, max_size=8).filter(lambda s: not s[0].isdigit())


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    names=st.lists(_names, min_size=9, max_size=9, unique_by=str.lower),
    order=st.permutations(range(9)),
    seed=st.integers(0, 2**16),
)
def test_random_column_names_and_orders_round_trip(tmp_path, names, order, seed):
    tr = _random_trajectory(n=20, seed=seed)
    data = np.column_stack([tr.t, tr.specific_force, tr.angular_velocity,
                            np.full((tr.n, 2), 7.0)])  # two extra columns the reader ignores
    header = [names[i] for i in order]
    lines = [",".join(header)]
    for row in data:
        lines.append(",".join(repr(float(row[i])) for i in order))
    path = _write(tmp_path, "\n".join(lines) + "\n", "random.csv")
    mapping = ",".join(f"{k}={names[i]}" for i, k in enumerate(("t", "fx", "fy", "fz", "wx",
                                                                  "wy", "wz")))
    back = _read_quiet(path, CsvOptions(columns=parse_mapping(mapping)))
    np.testing.assert_array_equal(back.t, tr.t)
    np.testing.assert_array_equal(back.specific_force, tr.specific_force)
    np.testing.assert_array_equal(back.angular_velocity, tr.angular_velocity)


# ------------------------------------------------------------------------------------- units


def test_units_g_ft_deg_ms(tmp_path):
    text = HEADER + "\n0,0.5,-0.25,-1,90,-45,180\n10,0.5,-0.25,-1,90,-45,180\n" \
        "20,0.5,-0.25,-1,90,-45,180\n"
    path = _write(tmp_path, text)
    tr = _read_quiet(path, CsvOptions(accel_unit="g", rate_unit="deg/s", time_unit="ms"))
    np.testing.assert_allclose(tr.t, [0.0, 0.01, 0.02])
    np.testing.assert_allclose(tr.specific_force[0], [4.903325, -2.4516625, -9.80665], rtol=1e-15)
    np.testing.assert_allclose(tr.angular_velocity[0], [math.pi / 2, -math.pi / 4, math.pi])
    text = HEADER + "\n0,10,-3.28084,-32.17404855643,0,0,0\n1,10,0,-32.17404855643,0,0,0\n" \
        "2,10,0,-32.17404855643,0,0,0\n"
    tr = _read_quiet(_write(tmp_path, text, "ft.csv"), CsvOptions(accel_unit="ft/s2"))
    np.testing.assert_allclose(tr.specific_force[0], [3.048, -1.0000000320, -9.80665], rtol=1e-9)


def test_unit_spellings_are_normalised():
    opts = CsvOptions(accel_unit="m/s^2", rate_unit="Deg/Sec", angle_unit="degrees")
    assert (opts.accel_unit, opts.rate_unit, opts.angle_unit) == ("m/s2", "deg/s", "deg")


@pytest.mark.parametrize(
    ("field", "flag"),
    [("accel_unit", "--accel-unit"), ("rate_unit", "--rate-unit"),
     ("angle_unit", "--angle-unit"), ("time_unit", "--time-unit")],
)
def test_unknown_units_are_errors(field, flag):
    with pytest.raises(TrajectoryError) as exc:
        CsvOptions(**{field: "furlongs"})
    msg = str(exc.value)
    assert "'furlongs'" in msg and flag in msg and "expected one of" in msg
    assert "\n" not in msg


# ----------------------------------------------------------------------------------- gravity


def test_no_gravity_level_cab_subtracts_g(tmp_path):
    text = HEADER + "\n0,1.5,-0.5,0,0,0,0\n0.01,1.5,-0.5,0.2,0,0,0\n0.02,1.5,-0.5,0,0,0,0\n"
    tr = _read_quiet(_write(tmp_path, text), CsvOptions(gravity_included=False))
    np.testing.assert_allclose(tr.specific_force[:, 0], 1.5)
    np.testing.assert_allclose(tr.specific_force[:, 1], -0.5)
    np.testing.assert_allclose(tr.specific_force[:, 2], [-G, 0.2 - G, -G])


def test_no_gravity_with_attitude_rotates_gravity(tmp_path):
    roll, pitch = 0.2, -0.1
    rows = "".join(f"{k * 0.01},0,0,0,{roll},{pitch},0.5\n" for k in range(5))
    path = _write(tmp_path, "t,fx,fy,fz,phi,theta,psi\n" + rows)
    opts = CsvOptions(gravity_included=False,
                      angles={"roll": "phi", "pitch": "theta", "yaw": "psi"})
    tr = _read_quiet(path, opts)
    # closed form: f = -R^T (0, 0, G)
    #            = (G sin(theta), -G cos(theta) sin(phi), -G cos(theta) cos(phi))
    expected = [G * math.sin(pitch), -G * math.cos(pitch) * math.sin(roll),
                -G * math.cos(pitch) * math.cos(roll)]
    np.testing.assert_allclose(tr.specific_force, np.tile(expected, (5, 1)), atol=1e-12)
    np.testing.assert_allclose(tr.angular_velocity, 0.0, atol=1e-12)  # constant attitude


# ------------------------------------------------------------------------ rates from angles


def _angle_log(tmp_path, t, euler, unit="rad", name="angles.csv"):
    lines = ["time,ax,ay,az,oriRoll,oriPitch,oriYaw"]
    for ti, (r, p, y) in zip(t, euler, strict=True):
        lines.append(f"{float(ti)!r},0,0,-9.80665,{float(r)!r},{float(p)!r},{float(y)!r}")
    return _write(tmp_path, "\n".join(lines) + "\n", name)


ANGLES = {"roll": "oriRoll", "pitch": "oriPitch", "yaw": "oriYaw"}
ACC = {"fx": "ax", "fy": "ay", "fz": "az"}


def test_constant_yaw_rate_through_the_wrap(tmp_path):
    t = np.arange(400) / 100.0
    rate = math.radians(120.0)  # 120 deg/s: wraps past +-180 deg twice in 4 s
    yaw_deg = (170.0 + 120.0 * t + 180.0) % 360.0 - 180.0  # logged in [-180, 180)
    assert np.any(np.abs(np.diff(yaw_deg)) > 300)  # the log really wraps
    euler = np.column_stack([np.zeros_like(t), np.zeros_like(t), yaw_deg])
    path = _angle_log(tmp_path, t, euler)
    tr = _read_quiet(path, CsvOptions(columns=ACC, angles=ANGLES, angle_unit="deg"))
    np.testing.assert_allclose(tr.angular_velocity[:, 2], rate, rtol=1e-9)
    np.testing.assert_allclose(tr.angular_velocity[:, :2], 0.0, atol=1e-12)


def test_constant_pitch_rate_with_a_roll_offset(tmp_path):
    t = np.arange(200) / 100.0
    rate, roll = 0.1, 0.3
    euler = np.column_stack([np.full_like(t, roll), -0.1 + rate * t, np.zeros_like(t)])
    tr = _read_quiet(_angle_log(tmp_path, t, euler), CsvOptions(columns=ACC, angles=ANGLES))
    # closed form for a constant roll: q = theta' cos(phi), r = -theta' sin(phi), p = 0
    np.testing.assert_allclose(tr.angular_velocity[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(tr.angular_velocity[:, 1], rate * math.cos(roll), rtol=1e-9)
    np.testing.assert_allclose(tr.angular_velocity[:, 2], -rate * math.sin(roll), rtol=1e-9)


def test_rates_from_general_attitude_match_rotation_matrix_derivative(tmp_path):
    t = np.arange(501) / 100.0
    euler = np.column_stack([0.3 * np.sin(0.7 * t), 0.2 * np.sin(1.1 * t + 0.5), 0.5 * t])
    tr = _read_quiet(_angle_log(tmp_path, t, euler), CsvOptions(columns=ACC, angles=ANGLES))
    # independent: skew(w) = R^T dR/dt with the analytic attitude, central difference
    h = 1e-6

    def attitude(tt):
        return np.column_stack([0.3 * np.sin(0.7 * tt), 0.2 * np.sin(1.1 * tt + 0.5), 0.5 * tt])

    R = matrix_from_euler(attitude(t))
    dR = (matrix_from_euler(attitude(t + h)) - matrix_from_euler(attitude(t - h))) / (2 * h)
    S = np.einsum("nji,njk->nik", R, dR)
    w = np.column_stack([S[:, 2, 1], S[:, 0, 2], S[:, 1, 0]])
    np.testing.assert_allclose(tr.angular_velocity, w, atol=2e-4)  # np.gradient: O(dt^2)


def test_missing_rates_without_angles_is_an_error(tmp_path):
    path = _write(tmp_path, "t,fx,fy,fz\n" + "0,0,0,-9.8\n0.01,0,0,-9.8\n")
    with pytest.raises(TrajectoryError) as exc:
        read_csv(path)
    msg = str(exc.value)
    assert "missing column(s) wx, wy, wz" in msg and "--angles" in msg and "'fz'" in msg


# ------------------------------------------------------------------------------------- time


def test_duplicated_timestamps_are_dropped_keeping_the_first(tmp_path):
    text = (HEADER + "\n0,1,0,-9.8,0,0,0\n0.01,2,0,-9.8,0,0,0\n0.01,99,0,-9.8,0,0,0\n"
            "0.02,3,0,-9.8,0,0,0\n0.02,98,0,-9.8,0,0,0\n0.03,4,0,-9.8,0,0,0\n")
    with pytest.warns(UserWarning, match=r"dropped 2 row\(s\) with a duplicated timestamp"):
        tr = read_csv(_write(tmp_path, text))
    np.testing.assert_allclose(tr.specific_force[:, 0], [1, 2, 3, 4])
    np.testing.assert_allclose(tr.t, [0, 0.01, 0.02, 0.03])


def test_non_uniform_time_is_resampled_by_linear_interpolation(tmp_path):
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.005, 0.02, size=80))
    t -= t[0]
    fx = np.sin(3 * t)
    wz = np.cos(2 * t)
    lines = [HEADER] + [f"{a!r},{b!r},0,-9.8,0,0,{c!r}"
                        for a, b, c in zip(t.tolist(), fx.tolist(), wz.tolist(), strict=True)]
    path = _write(tmp_path, "\n".join(lines) + "\n")
    # onto a grid faster than the log (about 80 Hz): linear interpolation, exactly
    with pytest.warns(UserWarning, match="resampled to 200 Hz") as rec:
        tr = read_csv(path, CsvOptions(rate=200.0))
    assert sum("resampled" in str(w.message) for w in rec) == 1  # warned once
    grid = np.arange(int(np.floor(t[-1] * 200 + 1e-9)) + 1) / 200.0
    np.testing.assert_allclose(tr.t, grid, atol=1e-12)
    np.testing.assert_allclose(tr.specific_force[:, 0], np.interp(grid, t, fx), atol=1e-12)
    np.testing.assert_allclose(tr.angular_velocity[:, 2], np.interp(grid, t, wz), atol=1e-12)
    assert tr.rate == 200.0
    # onto a slower grid: the same slow signals (filtered below the new Nyquist frequency)
    with pytest.warns(UserWarning, match="resampled to 50 Hz"):
        slow = read_csv(path, CsvOptions(rate=50.0))
    grid = np.arange(int(np.floor(t[-1] * 50 + 1e-9)) + 1) / 50.0
    np.testing.assert_allclose(slow.t, grid, atol=1e-12)
    inner = slice(3, -3)  # the FIR filter's edges
    np.testing.assert_allclose(slow.specific_force[inner, 0], np.sin(3 * grid[inner]), atol=2e-3)
    np.testing.assert_allclose(slow.angular_velocity[inner, 2], np.cos(2 * grid[inner]),
                               atol=2e-3)


def test_resampling_a_fast_log_onto_a_slower_grid_does_not_alias(tmp_path):
    # A jittery 1 kHz log (timestamps of a UDP capture) onto the default 100 Hz grid: an 80 Hz
    # vibration of 2 m/s^2 came out as a 20 Hz one of 1.97 m/s^2 (values picked off the
    # interpolant), a cue the vehicle never had. The 0.5 Hz manoeuvre must stay as it is.
    rng = np.random.default_rng(0)
    t = np.arange(20_000) / 1000.0 + rng.uniform(-2e-4, 2e-4, 20_000)
    fx = np.sin(2 * np.pi * 0.5 * t) + 2.0 * np.sin(2 * np.pi * 80.0 * t)
    lines = [HEADER] + [f"{a:.6f},{b:.6f},0,-9.80665,0,0,0" for a, b in zip(t, fx, strict=True)]
    with pytest.warns(UserWarning, match="resampled to 100 Hz"):
        tr = read_csv(_write(tmp_path, "\n".join(lines) + "\n"))
    assert tr.rate == pytest.approx(100.0)
    f = tr.specific_force[:, 0]
    spectrum = np.abs(np.fft.rfft(f - f.mean())) * 2 / f.size
    freqs = np.fft.rfftfreq(f.size, tr.dt)
    assert spectrum[np.abs(freqs - 20.0) < 0.2].max() < 0.01  # was 1.97
    assert spectrum[np.abs(freqs - 0.5) < 0.1].max() == pytest.approx(1.0, abs=0.01)
    inner = slice(20, -20)
    np.testing.assert_allclose(f[inner], np.sin(2 * np.pi * 0.5 * tr.t[inner]), atol=0.03)


def test_rounded_timestamps_keep_their_own_rate(tmp_path):
    t = np.arange(120) / 60.0  # 60 Hz written with 3 decimals: up to 0.5 ms rounding
    lines = [HEADER] + [f"{x:.3f},0,0,-9.8,0,0,0" for x in t]
    tr = _read_quiet(_write(tmp_path, "\n".join(lines) + "\n"))
    assert tr.rate == pytest.approx(60.0, rel=1e-5)
    assert tr.n == 120
    np.testing.assert_allclose(tr.t, t, atol=5e-4)


def test_absolute_clock_is_rebased(tmp_path):
    lines = [HEADER] + [f"{1.7e9 + k * 0.01:.2f},0,0,-9.8,0,0,0" for k in range(50)]
    with pytest.warns(UserWarning, match="re-based to start at 0") as rec:
        tr = read_csv(_write(tmp_path, "\n".join(lines) + "\n"))
    assert len(rec) == 1  # uniform to float precision: not resampled
    np.testing.assert_allclose(tr.t, np.arange(50) * 0.01, atol=1e-9)


def test_resample_function():
    t = np.array([0.0, 0.1, 0.25, 0.3])
    a = np.array([0.0, 1.0, 2.5, 3.0])
    b = np.column_stack([a, -2 * a])
    tu, ar, br = resample(t, a, b, rate=20.0)
    np.testing.assert_allclose(tu, [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3])
    np.testing.assert_allclose(ar, tu * 10)
    np.testing.assert_allclose(br, np.column_stack([tu * 10, -20 * tu]))
    with pytest.raises(TrajectoryError, match="strictly increasing at sample 2"):
        resample([0.0, 1.0, 1.0], rate=10.0)
    with pytest.raises(TrajectoryError, match="positive number"):
        resample(t, a, rate=0)
    with pytest.raises(TrajectoryError, match="shape"):
        resample(t, a[:3], rate=10.0)


# --------------------------------------------------------------------------------- bad files


def _error(tmp_path, text, options=None, name="bad.csv"):
    path = _write(tmp_path, text, name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(TrajectoryError) as exc:
            read_csv(path, options)
    msg = str(exc.value)
    assert "\n" not in msg, msg
    return msg


def test_empty_file(tmp_path):
    assert "empty" in _error(tmp_path, "")
    assert "empty" in _error(tmp_path, "# only a comment\n\n   \n")


def test_fewer_than_three_samples(tmp_path):
    assert "fewer than 3 samples (got 0 data rows" in _error(tmp_path, HEADER + "\n")
    msg = _error(tmp_path, HEADER + "\n0,0,0,-9,0,0,0\n")
    assert "fewer than 3 samples (got 1 data row" in msg
    msg = _error(tmp_path, HEADER + "\n0,0,0,-9,0,0,0\n0.01,0,0,-9,0,0,0\n")
    assert "fewer than 3 samples (got 2 data rows" in msg
    msg = _error(tmp_path, HEADER + "\n0,0,0,-9,0,0,0\n0,0,0,-9,0,0,0\n0.01,0,0,-9,0,0,0\n")
    assert "after dropping duplicated timestamps" in msg


def test_missing_columns_name_them_and_list_the_file(tmp_path):
    msg = _error(tmp_path, "t,accX,accY,fz,wx,wy,wz\n" + _rest_rows(2))
    assert "missing column(s) fx, fy" in msg
    assert "'accX'" in msg and "'accY'" in msg and "--columns fx=COLUMN,fy=COLUMN" in msg


def test_mapping_to_a_column_the_file_lacks(tmp_path):
    msg = _error(tmp_path, HEADER + "\n" + _rest_rows(2), CsvOptions(columns={"fx": "accSurge"}))
    assert "--columns maps fx to 'accSurge'" in msg and "the file has: 't', 'fx'" in msg
    msg = _error(tmp_path, HEADER + "\n" + _rest_rows(2), CsvOptions(angles={"yaw": "heading"}))
    assert "--angles maps yaw to 'heading'" in msg


def test_unknown_canonical_names_in_mapping():
    with pytest.raises(TrajectoryError, match="unknown channel 'ax' in columns.*some of t, fx"):
        CsvOptions(columns={"ax": "accSurge"})
    with pytest.raises(TrajectoryError, match="unknown channel 'heading' in angles"):
        CsvOptions(angles={"heading": "h"})


@pytest.mark.parametrize(
    ("cell", "expect"),
    [("abc", "expected a number, got 'abc'"), ("1,2", None), ("nan", "not finite ('nan')"),
     ("-inf", "not finite ('-inf')"), ("", "empty cell")],
)
def test_bad_cells_name_line_and_column(tmp_path, cell, expect):
    if cell == "1,2":  # a quoted comma: one field, still not a number
        cell, expect = '"1,2"', "expected a number, got '1,2'"
    text = "# header follows\n" + HEADER + "\n0,0,0,-9.8,0,0,0\n0.01,0,0,-9.8,0," + cell + ",0\n"
    msg = _error(tmp_path, text)
    assert "line 4, column 'wy'" in msg and expect in msg


def test_time_going_backwards(tmp_path):
    # more than a few steps back: a clock reset or a second recording, named, not sorted
    text = HEADER + "\n" + _rest_rows(10) + "# gap\n0.1,0,0,-9.8,0,0,0\n0.0,0,0,-9.8,0,0,0\n"
    msg = _error(tmp_path, text)
    assert "line 14: time goes backwards" in msg and "0 after 0.1 on line 13" in msg
    assert "split the file at line 14" in msg


def test_rows_a_few_steps_out_of_order_are_sorted(tmp_path):
    # A 60 Hz lap export with jittered logger timestamps: one row stamped before the row
    # above it refused the whole lap ("time goes backwards"), and the user had to edit it.
    t = np.arange(40) / 60.0
    fx = np.sin(4 * t)
    order = list(range(40))
    order[10], order[11] = 11, 10   # one pair swapped (a packet received late)
    order[20:23] = [22, 20, 21]     # one row two steps early
    rows = [f"{t[k]:.5f},{float(fx[k])!r},0,-9.81,0,0,0" for k in order]
    path = _write(tmp_path, HEADER + "\n" + "\n".join(rows) + "\n")
    with pytest.warns(UserWarning, match=r"2 row\(s\) out of time order \(at most 33.3 ms back; "
                                          r"first on line 13\)"):
        tr = read_csv(path)
    assert tr.n == 40
    np.testing.assert_allclose(tr.t, t, atol=1e-5)
    np.testing.assert_array_equal(tr.specific_force[:, 0], fx)


def test_short_row(tmp_path):
    msg = _error(tmp_path, HEADER + "\n0,0,0,-9.8,0,0,0\n0.01,0,0\n")
    assert "line 3: the row has 3 fields but column 'fz' is field 4 of the header" in msg


def test_headerless_file(tmp_path):
    msg = _error(tmp_path, "0,0,0,-9.8,0,0,0\n0.01,0,0,-9.8,0,0,0\n")
    assert "line 1: expected a header row" in msg


def test_duplicated_header_column(tmp_path):
    msg = _error(tmp_path, "t,fx,fx,fy,fz,wx,wy,wz\n0,0,0,0,-9.8,0,0,0\n0.1,0,0,0,-9.8,0,0,0\n")
    assert "line 1: column 'fx' appears twice" in msg and "columns 2 and 3" in msg
    msg = _error(tmp_path, "t,fx,FX,fy,fz,wx,wy,wz\n0,0,0,0,-9.8,0,0,0\n0.1,0,0,0,-9.8,0,0,0\n")
    assert "column 'fx' appears twice" in msg  # compared as columns are looked up


def test_not_utf8(tmp_path):
    path = tmp_path / "bin.csv"
    path.write_bytes(b"t,fx\n\xff\xfe\x00garbage\n")
    with pytest.raises(TrajectoryError, match="a binary file"):
        read_csv(path)
    path.write_bytes(b"t,fx\n0,1\n0.01,\x81\n")  # not UTF-8, nor Windows-1252 (0x81 undefined)
    with pytest.raises(TrajectoryError, match="line 3, column 6: not a UTF-8 text file"):
        read_csv(path)
    path.write_bytes("t,fx\n0,1\n".encode("utf-16"))
    with pytest.raises(TrajectoryError, match="UTF-16"):
        read_csv(path)


def test_bad_options():
    with pytest.raises(TrajectoryError, match="rate must be a positive number"):
        CsvOptions(rate=-5)
    with pytest.raises(TrajectoryError, match="gravity_included must be True or False"):
        CsvOptions(gravity_included="yes")
    with pytest.raises(TrajectoryError, match="options must be a CsvOptions"):
        read_csv("whatever.csv", {"columns": {}})


def test_missing_file_is_oserror(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_csv(tmp_path / "nope.csv")


# ----------------------------------------------------------------------------- parse_mapping


def test_parse_mapping():
    assert parse_mapping("t=Timestamp,fx=accSurge") == {"t": "Timestamp", "fx": "accSurge"}
    assert parse_mapping(" t = A B , fz=-up ") == {"t": "A B", "fz": "-up"}
    assert parse_mapping("") == {}
    for bad, expect in [("t=Time,fx", "item 2 'fx'"), ("t=", "non-empty"), ("=x", "non-empty"),
                        ("t=a,t=b", "appears twice")]:
        with pytest.raises(TrajectoryError, match=expect):
            parse_mapping(bad)


@settings(max_examples=40, deadline=None)
@given(st.dictionaries(_names, st.text(alphabet="abcXYZ_- .0123", min_size=1, max_size=6)
                       .filter(lambda s: s.strip() and "," not in s), max_size=6))
def test_parse_mapping_round_trip(mapping):
    text = ",".join(f"{k}={v}" for k, v in mapping.items())
    assert parse_mapping(text) == {k: v.strip() for k, v in mapping.items()}


# ---------------------------------------------------------------------------------- warnings


def _warnings_of(path, options=None):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        read_csv(path, options)
    return [str(w.message) for w in rec]


def test_implausible_force_suggests_accel_unit(tmp_path):
    path = _write(tmp_path, HEADER
                  + "\n0,150,0,-9.8,0,0,0\n0.01,0,0,-9.8,0,0,0\n0.02,0,0,-9.8,0,0,0\n")
    msgs = _warnings_of(path)
    assert any("150" in m and "--accel-unit" in m for m in msgs), msgs


def test_implausible_rate_suggests_deg_per_s(tmp_path):
    path = _write(tmp_path, HEADER
                  + "\n0,0,0,-9.8,0,0,45\n0.01,0,0,-9.8,0,0,0\n0.02,0,0,-9.8,0,0,0\n")
    msgs = _warnings_of(path)
    assert any("45" in m and "--rate-unit deg/s" in m for m in msgs), msgs
    assert not _warnings_of(path, CsvOptions(rate_unit="deg/s"))


def test_gravity_looks_missing_suggests_no_gravity(tmp_path):
    path = _write(tmp_path, HEADER + "\n0,1,0,0.1,0,0,0\n0.01,1,0,-0.1,0,0,0\n0.02,1,0,0,0,0,0\n")
    assert any("--no-gravity" in m for m in _warnings_of(path))
    assert not _warnings_of(path, CsvOptions(gravity_included=False))


def test_gravity_looks_included_suggests_dropping_no_gravity(tmp_path):
    path = _write(tmp_path, HEADER + "\n" + _rest_rows(3))
    msgs = _warnings_of(path, CsvOptions(gravity_included=False))
    assert any("drop --no-gravity" in m for m in msgs), msgs


def test_accel_in_g_read_as_m_s2(tmp_path):
    path = _write(tmp_path, HEADER
                  + "\n0,0.1,0,-1.0,0,0,0\n0.01,0.1,0,-1.0,0,0,0\n0.02,0.1,0,-1.0,0,0,0\n")
    assert any("--accel-unit g" in m for m in _warnings_of(path))
    assert not _warnings_of(path, CsvOptions(accel_unit="g"))


def test_z_up_log_suggests_negating(tmp_path):
    path = _write(tmp_path, HEADER
                  + "\n0,0,0,9.81,0,0,0\n0.01,0,0,9.81,0,0,0\n0.02,0,0,9.81,0,0,0\n")
    assert any("fz=-COLUMN" in m for m in _warnings_of(path))


def test_degrees_read_as_radians(tmp_path):
    t = np.arange(10) / 100.0
    euler = np.column_stack([np.zeros(10), np.full(10, 30.0), np.zeros(10)])
    path = _angle_log(tmp_path, t, euler)
    msgs = _warnings_of(path, CsvOptions(columns=ACC, angles=ANGLES))
    assert any("--angle-unit deg" in m for m in msgs), msgs


def test_rounded_millisecond_timestamps_keep_their_rate(tmp_path):
    t_ms = np.arange(90) * 1000.0 / 60.0
    lines = [HEADER] + [f"{x:.0f},0,0,-9.8,0,0,0" for x in t_ms]
    tr = _read_quiet(_write(tmp_path, "\n".join(lines) + "\n"), CsvOptions(time_unit="ms"))
    assert tr.rate == pytest.approx(60.0, rel=1e-4) and tr.n == 90


def test_partial_angles_and_logged_rates_win(tmp_path):
    t = np.arange(100) / 100.0
    rows = [f"{float(x)!r},0,0,-9.80665,{float(0.2 * x)!r}" for x in t]
    path = _write(tmp_path, "t,fx,fy,fz,heading\n" + "\n".join(rows) + "\n")
    tr = _read_quiet(path, CsvOptions(angles={"yaw": "heading"}))  # roll, pitch taken as 0
    np.testing.assert_allclose(tr.angular_velocity, np.tile([0, 0, 0.2], (100, 1)), atol=1e-12)
    rows = [f"{float(x)!r},0,0,-9.80665,0,0,0.5,{float(0.2 * x)!r}" for x in t]
    path = _write(tmp_path, HEADER + ",heading\n" + "\n".join(rows) + "\n", "both.csv")
    tr = _read_quiet(path, CsvOptions(angles={"yaw": "heading"}))
    np.testing.assert_allclose(tr.angular_velocity[:, 2], 0.5)  # the log's own rates


def test_logged_attitude_sets_the_initial_attitude(tmp_path):
    import math as _m

    p = tmp_path / "bank.csv"
    rows = ["t,fx,fy,fz,roll,pitch,yaw"]
    for k in range(50):
        rows.append(f"{k / 50:.3f},0,0,-9.80665,10.0,-2.0,{30 + k * 0.1:.2f}")
    p.write_text("\n".join(rows) + "\n")
    tr = read_csv(p, CsvOptions(angles={"roll": "roll", "pitch": "pitch", "yaw": "yaw"},
                                angle_unit="deg"))
    assert tr.initial_attitude == pytest.approx((_m.radians(10), _m.radians(-2),
                                                 _m.radians(30)))


# ------------------------------------------------------------------ spreadsheet and logger exports


def _lap_rows(n=40, seed=3):
    """Rows of a small lap log: time at 60 Hz, accelerations in g, rates in deg/s."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 60.0
    a = rng.normal(scale=0.5, size=(n, 3)) + [0.0, 0.0, -1.0]
    w = rng.normal(scale=20.0, size=(n, 3))
    return np.column_stack([t, a, w])


def _lap_text(data, sep=",", comma=False, units=None):
    def cell(v):
        text = f"{v:.6f}"
        return text.replace(".", ",") if comma else text
    lines = [sep.join(["Time", "LongAccel", "LatAccel", "VertAccel", "RollRate", "PitchRate",
                       "YawRate"])]
    if units is not None:
        lines.append(sep.join(units))
    lines += [sep.join(cell(v) for v in row) for row in data]
    return "\r\n".join(lines) + "\r\n"


_LAP = CsvOptions(columns={"t": "Time", "fx": "LongAccel", "fy": "LatAccel", "fz": "VertAccel",
                           "wx": "RollRate", "wy": "PitchRate", "wz": "YawRate"},
                  accel_unit="g", rate_unit="deg/s")


@pytest.mark.parametrize("sep", [";", "\t"])
def test_decimal_commas_are_read_where_the_fields_are_not_comma_separated(tmp_path, sep):
    # A European spreadsheet's CSV export: ';' between fields, ',' in the numbers. Refused
    # before with "a decimal comma? write numbers with a decimal point", though unambiguous.
    data = _lap_rows()
    ref = _read_quiet(_write(tmp_path, _lap_text(data), "dot.csv"), _LAP)
    got = _read_quiet(_write(tmp_path, _lap_text(data, sep, comma=True), "comma.csv"), _LAP)
    assert got.n == ref.n == len(data)
    np.testing.assert_array_equal(got.t, ref.t)
    np.testing.assert_array_equal(got.specific_force, ref.specific_force)
    np.testing.assert_array_equal(got.angular_velocity, ref.angular_velocity)
    # the values themselves, from the rows written (g and deg/s to SI)
    np.testing.assert_allclose(got.specific_force, np.round(data[:, 1:4], 6) * G, rtol=1e-12)
    np.testing.assert_allclose(got.angular_velocity, np.radians(np.round(data[:, 4:], 6)),
                               rtol=1e-12)


def test_a_decimal_comma_in_a_comma_separated_file_is_still_refused(tmp_path):
    text = HEADER + "\n" + '0,"0,5",0,-9.81,0,0,0\n' + _rest_rows(4, t0=0.01)
    assert "decimal comma" in _error(tmp_path, text)


@pytest.mark.parametrize("units", [
    ["s", "G", "G", "G", "deg/s", "deg/s", "deg/s"],
    ["[s]", "[g]", "[g]", "[g]", "[deg/s]", "[deg/s]", "[deg/s]"],
    ["sec", "g", "g", "g", "\u00b0/s", "\u00b0/s", "\u00b0/s"],
    ["", "G", "", "G", "deg/sec", "", ""],
])
def test_a_units_row_under_the_header_is_checked_and_skipped(tmp_path, units):
    # Logger and game exports (MoTeC, Race Studio, sim dashboards) write the units under the
    # header; this was refused as "a second header row (of units?): remove it".
    data = _lap_rows()
    ref = _read_quiet(_write(tmp_path, _lap_text(data), "plain.csv"), _LAP)
    got = _read_quiet(_write(tmp_path, "\ufeff" + _lap_text(data, ";", True, units), "u.csv"),
                      _LAP)
    np.testing.assert_array_equal(got.specific_force, ref.specific_force)
    np.testing.assert_array_equal(got.angular_velocity, ref.angular_velocity)
    assert got.n == len(data)


@pytest.mark.parametrize("col, unit, flag", [(1, "m/s^2", "--accel-unit m/s2"),
                                             (3, "ft/s2", "--accel-unit ft/s2"),
                                             (6, "rad/s", "--rate-unit rad/s"),
                                             (0, "ms", "--time-unit ms")])
def test_a_units_row_that_contradicts_the_options_names_the_flag(tmp_path, col, unit, flag):
    # Read as the options say, a column in m/s^2 taken for g would be ten times too large.
    units = ["s", "g", "g", "g", "deg/s", "deg/s", "deg/s"]
    units[col] = unit
    msg = _error(tmp_path, _lap_text(_lap_rows(), units=units), _LAP)
    assert "line 2: the units row gives" in msg and msg.endswith(f"give {flag}"), msg


def test_a_second_row_of_words_is_not_taken_for_units(tmp_path):
    text = _lap_text(_lap_rows(), units=["time", "surge", "sway", "heave", "p", "q", "r"])
    msg = _error(tmp_path, text, _LAP)
    assert "line 2, column 'Time': expected a number, got 'time'" in msg
    assert "second header row" in msg


def test_parse_mapping_reads_column_names_with_commas_in_double_quotes():
    assert parse_mapping('t="_totl,time",fz=-"Nz,load", fx = " Nx,load "') == {
        "t": "_totl,time", "fz": "-Nz,load", "fx": "Nx,load"}
    assert parse_mapping('fy="-Ny,load"') == {"fy": "-Ny,load"}
    for bad, expect in [('t="_totl,time', "not closed"), ('t=a"b"c', "double quotes around"),
                        ('t=""', "double quotes around"), ("t=_totl,time", 'goes in double')]:
        with pytest.raises(TrajectoryError, match=expect):
            parse_mapping(bad)


def test_an_xplane_data_txt_is_read(tmp_path):
    # X-Plane's Data.txt: '|' between padded fields, a comma inside every name, a '|' closing
    # each row; load factors in g (Nz +1 at rest, z up). No ',' / ';' / tab sniffing read it,
    # and --columns could not name a column with a comma.
    rng = np.random.default_rng(5)
    n = 60
    t = np.arange(n) * 0.04
    nx, ny, nz = rng.normal(0, 0.1, n), rng.normal(0, 0.1, n), 1 + rng.normal(0, 0.1, n)
    p, q, r = rng.normal(0, 0.2, (3, n))
    head = "   _real,_time|   _totl,_time|   Nx,load|   Ny,load|   Nz,load|   P,rad/s|" \
           "   Q,rad/s|   R,rad/s|"
    rows = [head] + ["|".join(f"{v:10.5f}" for v in (a + 100, a, *row)) + "|"
                     for a, *row in zip(t, nx, ny, nz, p, q, r, strict=True)]
    path = _write(tmp_path, "\n".join(rows) + "\n", "Data.txt")
    cols = parse_mapping('t="_totl,_time",fx="Nx,load",fy="Ny,load",fz=-"Nz,load",'
                         'wx="P,rad/s",wy="Q,rad/s",wz="R,rad/s"')
    tr = _read_quiet(path, CsvOptions(columns=cols, accel_unit="g"))
    np.testing.assert_allclose(tr.t, t, atol=1e-12)
    np.testing.assert_allclose(tr.specific_force, np.round(np.column_stack([nx, ny, -nz]), 5)
                               * G, rtol=1e-12)
    np.testing.assert_allclose(tr.angular_velocity, np.round(np.column_stack([p, q, r]), 5),
                               rtol=1e-12)
    # the unquoted name: the message says how to write it
    msg = _error(tmp_path, "\n".join(rows) + "\n", CsvOptions(columns={"t": "_totl"}))
    assert "does not have" in msg and "double quotes" in msg, msg


def test_a_windows_1252_export_is_read_with_a_warning(tmp_path):
    # Excel's plain "CSV" on Windows is Windows-1252: a units row's degree sign (0xb0) or
    # superscript two (0xb2) refused the whole log as "not a UTF-8 text file".
    data = _lap_rows()
    text = _lap_text(data, ";", True, ["s", "g", "g", "g", "\u00b0/s", "\u00b0/s", "\u00b0/s"])
    ref = _read_quiet(_write(tmp_path, text, "utf8.csv"), _LAP)
    path = _write(tmp_path, text.replace("Time", "Zeit (\u00b5s\u00b2)").replace(
        "t=Time", "t=Zeit"), "ansi.csv", encoding="cp1252")
    cols = {**_LAP.columns, "t": "Zeit (\u00b5s\u00b2)"}
    with pytest.warns(UserWarning, match="line 1, column 7: not UTF-8 .* read as Windows-1252"):
        got = read_csv(path, CsvOptions(columns=cols, accel_unit="g", rate_unit="deg/s"))
    np.testing.assert_array_equal(got.specific_force, ref.specific_force)
    np.testing.assert_array_equal(got.angular_velocity, ref.angular_velocity)


_MOTEC_PREAMBLE = '''"Format","MoTeC CSV File","","","Workbook","Untitled"
"Venue","Spa","","","Worksheet","Lap"
"Log Date","23/12/2026","","","Origin Time","0.000","s"
"Sample Rate","60.000","Hz","","End Time","0.650","s"
"Beacon Markers",""
""
'''


def test_a_logger_preamble_above_the_header_is_skipped(tmp_path):
    # MoTeC's and AiM's CSV exports: key/value lines above the header, a units row and '""'
    # lines under it. The first line was taken for the header ("the file has: 'Format',
    # 'MoTeC CSV File', ..."), and --columns naming the real header could not help.
    data = _lap_rows()
    plain = _read_quiet(_write(tmp_path, _lap_text(data), "plain.csv"), _LAP)
    body = _lap_text(data, units=["s", "G", "G", "G", "deg/s", "deg/s", "deg/s"]).split("\r\n")
    body = [",".join(f'"{c}"' for c in line.split(",")) if line else line for line in body]
    text = _MOTEC_PREAMBLE + "\n".join(body[:2] + ['""', '""'] + body[2:])
    path = _write(tmp_path, text, "motec.csv")
    with pytest.warns(UserWarning, match="the header is line 7; the 6 line.* were skipped"):
        got = read_csv(path, _LAP)
    np.testing.assert_array_equal(got.specific_force, plain.specific_force)
    np.testing.assert_array_equal(got.angular_velocity, plain.angular_velocity)
    # without the mapping: the message says the header may be further down
    msg = _error(tmp_path, text, CsvOptions(accel_unit="g", rate_unit="deg/s"), "m2.csv")
    assert "the file has: 'Format', 'MoTeC CSV File'" in msg
    assert "10 lines precede the first row of numbers" in msg


def test_quoted_fields_after_a_space_are_unquoted(tmp_path):
    # '"t", "fx", ...' (a space after each comma, every field quoted): the names were read as
    # '"fx"' with their quotes and the values as text ("expected a number, got '"0.1"'").
    data = _lap_rows()
    plain = _read_quiet(_write(tmp_path, _lap_text(data), "plain.csv"), _LAP)
    lines = _lap_text(data).split("\r\n")
    text = "\n".join(", ".join(f'"{c}"' for c in line.split(",")) for line in lines if line)
    got = _read_quiet(_write(tmp_path, text + "\n", "spaced.csv"), _LAP)
    np.testing.assert_array_equal(got.specific_force, plain.specific_force)
    np.testing.assert_array_equal(got.angular_velocity, plain.angular_velocity)


def test_a_jittered_log_at_about_the_grid_rate_is_interpolated_not_filtered(tmp_path):
    # the anti-alias filter is for logs much faster than the grid: a 100 Hz log with jitter
    # onto 100 Hz keeps its band up to 50 Hz, exactly as linear interpolation gives it
    rng = np.random.default_rng(8)
    t = np.arange(300) / 101.0 + rng.uniform(-1e-3, 1e-3, 300)  # median step just below 10 ms
    fx = rng.normal(size=300)
    lines = [HEADER] + [f"{a!r},{b!r},0,-9.81,0,0,0" for a, b in zip(t.tolist(), fx.tolist(),
                                                                     strict=True)]
    with pytest.warns(UserWarning, match=r"by linear interpolation$"):
        tr = read_csv(_write(tmp_path, "\n".join(lines) + "\n"))
    np.testing.assert_allclose(tr.specific_force[:, 0], np.interp(tr.t, t, fx), atol=1e-12)


def _mixed_rate_log(n=101, every=5, blank=""):
    """fx at 100 Hz, wz = 0.3 t written on every ``every``-th row only (a mixed-rate export:
    the rows between are empty), the other channels at rest."""
    lines = [HEADER]
    for k in range(n):
        t = k / 100.0
        wz = repr(0.3 * t) if k % every == 0 else blank
        lines.append(f"{t!r},{float(np.sin(t))!r},0,-9.81,0,0,{wz}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("blank", ["", "NaN"])
def test_fill_missing_interpolates_a_channel_logged_slower_than_the_others(tmp_path, blank):
    """--fill-missing: the empty (or NaN) cells of the slow channel are the straight line
    through its own samples (exact here: wz = 0.3 t is a line), the fast channel untouched, a
    warning counts them; without the option the first empty cell is an error that names it."""
    path = _write(tmp_path, _mixed_rate_log(blank=blank))
    msg = _error(tmp_path, _mixed_rate_log(blank=blank))
    assert "line 3, column 'wz'" in msg and "--fill-missing" in msg, msg
    with pytest.warns(UserWarning, match=r"filled by linear interpolation.*wz 80 \(first on "
                                         r"line 3\)"):
        tr = read_csv(path, CsvOptions(fill_missing=True))
    t = np.arange(101) / 100.0
    np.testing.assert_allclose(tr.angular_velocity[:, 2], 0.3 * t, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(tr.specific_force[:, 0], np.sin(t))


def test_fill_missing_holds_the_ends_unwraps_angles_and_refuses_long_gaps(tmp_path):
    """Before a channel's first value it is held; a yaw logged slowly through +-180 deg is
    interpolated the short way (its rate stays 20 deg/s, not a jump through 0); a channel
    without a value for more than MAX_GAP, or with none at all, is refused by name; the time
    column is never filled."""
    from washout.telemetry import MAX_GAP

    lines = ["t,fx,fy,fz,wx,wy,wz"] + [
        f"{k / 100!r},0,0,-9.81,0,0,{'' if k < 10 else repr(0.01 * k)}" for k in range(60)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tr = read_csv(_write(tmp_path, "\n".join(lines) + "\n"), CsvOptions(fill_missing=True))
    np.testing.assert_array_equal(tr.angular_velocity[:10, 2], 0.1)  # held: the first value

    def wrapped(deg):
        return (deg + 180.0) % 360.0 - 180.0

    lines = ["t,fx,fy,fz,yaw"] + [
        f"{k / 100!r},0,0,-9.81,{repr(wrapped(170.0 + 20.0 * k / 100)) if k % 10 == 0 else ''}"
        for k in range(201)]  # 170 deg at t 0, through 180 at t 0.5, -170 at t 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tr = read_csv(_write(tmp_path, "\n".join(lines) + "\n"),
                      CsvOptions(fill_missing=True, angles={"yaw": "yaw"}, angle_unit="deg"))
    np.testing.assert_allclose(np.degrees(tr.angular_velocity[:, 2]), 20.0, atol=1e-6)

    lines = [HEADER] + [f"{k / 10!r},0,0,-9.81,0,0,{'1.0' if k in (0, 200) else ''}"
                        for k in range(201)]
    msg = _error(tmp_path, "\n".join(lines) + "\n", CsvOptions(fill_missing=True))
    assert "line 2: channel wz has no value for 20 s" in msg and f"{MAX_GAP:g} s" in msg
    lines = [HEADER] + [f"{k / 100!r},0,0,-9.81,0,0," for k in range(20)]
    assert "channel wz has no value (every cell" in _error(
        tmp_path, "\n".join(lines) + "\n", CsvOptions(fill_missing=True))
    assert "empty cell" in _error(tmp_path, HEADER + "\n0,0,0,-9.81,0,0,0\n,0,0,-9.81,0,0,0\n"
                                  "0.02,0,0,-9.81,0,0,0\n", CsvOptions(fill_missing=True))
