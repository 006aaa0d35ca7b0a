"""Tests of washout.stability and `washout check`, against numpy's roots and python-control."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from washout.cli import main
from washout.errors import ParameterError, UnstableParametersError
from washout.params import PRESETS, TiltParams, WashoutParams, preset
from washout.stability import (
    check_params,
    constraint_values,
    format_polynomial,
    hurwitz_margins,
    require_stable,
    rotational_polynomial,
    routh_hurwitz,
    tilt_polynomial,
    translational_polynomial,
)

SETTINGS = settings(max_examples=150, deadline=None)

# Coefficients below 1e-6 in size are snapped to 0: time scaling multiplies them by up to
# 100**7, and a tiny one (5e-324 was found) underflows and changes the polynomial.
coef = st.floats(-10, 10, allow_nan=False, allow_infinity=False).map(
    lambda x: 0.0 if abs(x) < 1e-6 else x)


@st.composite
def polynomials(draw):
    """Either random coefficients (mostly unstable) or a product of random roots."""
    if draw(st.booleans()):
        n = draw(st.integers(1, 7))
        lead = draw(st.floats(0.1, 10) | st.floats(-10, -0.1))
        return np.array([lead] + draw(st.lists(coef, min_size=n, max_size=n)))
    n_real = draw(st.integers(0, 4))
    n_pair = draw(st.integers(0 if n_real else 1, 2))
    re = st.floats(-5, 5, allow_nan=False).map(lambda x: 0.0 if abs(x) < 1e-6 else x)
    roots = [draw(re) for _ in range(n_real)]
    for _ in range(n_pair):
        x, y = draw(re), draw(st.floats(0.05, 5))
        roots += [complex(x, y), complex(x, -y)]
    # skew towards stability so that both outcomes are common
    if draw(st.booleans()):
        roots = [complex(-abs(r.real) if isinstance(r, complex) else -abs(r),
                         r.imag if isinstance(r, complex) else 0.0) for r in roots]
    return np.real(np.poly(roots)) * draw(st.floats(0.2, 5))


def _numpy_says(p):
    r = np.roots(p)
    scale = max(1.0, float(np.max(np.abs(r)))) if r.size else 1.0
    assume(r.size == 0 or np.min(np.abs(r.real)) > 1e-6 * scale)  # not near-marginal
    # nor in the band the checker documents as exact zeros (routh_table): a coefficient of
    # the monic polynomial rescaled by rho = max |a_k|^(1/k) of size <= RTOL (1e-12) counts
    # as 0. Two roots at 1.5e-5 rho give one of 2e-10 (found: [1, 4.0157, 0.063, 7.6e-6,
    # 2.3e-10]), stable by numpy's roots and taken as marginal by the checker.
    a = np.asarray(p, dtype=float) / p[0]
    k = np.arange(1, a.size)
    rho = float(np.max(np.abs(a[1:]) ** (1.0 / k))) if a.size > 1 else 1.0
    if rho > 0:
        b = a[1:] / rho ** k
        assume(np.all((b == 0) | (np.abs(b) > 1e-11)))
    return bool(np.all(r.real < 0)), int(np.count_nonzero(r.real > 0))


@SETTINGS
@given(polynomials())
def test_routh_hurwitz_agrees_with_numpy_roots(p):
    stable, n_rhp = _numpy_says(p)
    res = routh_hurwitz(p)
    assert res.stable == stable
    assert (res.failing == []) == stable
    if not res.degenerate:
        assert res.sign_changes == n_rhp
    assert res.table.shape == (p.size, (p.size - 1) // 2 + 1)


@SETTINGS
@given(polynomials())
def test_margins_negative_iff_stable(p):
    stable, _ = _numpy_says(p)
    g = hurwitz_margins(p)
    assert np.all(np.isfinite(g))
    assert bool(np.all(g < 0)) == stable


@SETTINGS
@given(polynomials(), st.floats(0.01, 100))
def test_margins_invariant_under_time_scaling(p, c):
    # q(s) = c^n p(s / c) has roots c * roots(p): same stability, same scaled margins
    n = p.size - 1
    q = p * c ** np.arange(n + 1)
    np.testing.assert_allclose(hurwitz_margins(q), hurwitz_margins(p), rtol=1e-8, atol=1e-10)


def test_cubic_conditions_and_margins_by_hand():
    # (s^2 + 5 s + 6.25)(s + 0.5): a2 = 5.5, a1 = 8.75, a0 = 3.125
    res = routh_hurwitz([2, 11, 17.5, 6.25])  # times 2: made monic
    assert res.stable
    vals = {c.name: c.value for c in res.conditions}
    assert vals == pytest.approx({"a2 > 0": 5.5, "a1 > 0": 8.75, "a0 > 0": 3.125,
                                  "a2*a1 - a0 > 0": 5.5 * 8.75 - 3.125})
    np.testing.assert_allclose(res.first_column, [1, 5.5, (5.5 * 8.75 - 3.125) / 5.5, 3.125])
    rho = 5.5  # max(5.5, 8.75^(1/2), 3.125^(1/3))
    np.testing.assert_allclose(
        hurwitz_margins([1, 5.5, 8.75, 3.125]),
        [-1.0, -8.75 / rho**2, -3.125 / rho**3, -(5.5 * 8.75 - 3.125) / rho**3],
    )


def test_cubic_failing_condition_named():
    # s^3 + s^2 + s + 2: a2*a1 - a0 = -1, two roots in the right half-plane
    res = routh_hurwitz([1, 1, 1, 2])
    assert res.failing == ["a2*a1 - a0 > 0"]
    assert res.sign_changes == 2 == np.count_nonzero(np.roots([1, 1, 1, 2]).real > 0)
    assert hurwitz_margins([1, 1, 1, 2])[3] > 0


def test_quartic_margins_are_hurwitz_minors():
    # Delta_k / Delta_{k-1} is the Routh first column (Routh's theorem), scaled
    p = np.real(np.poly([-1, -2, -0.5 + 1j, -0.5 - 1j]))
    res = routh_hurwitz(p)
    g = -hurwitz_margins(p)
    rho = max(abs(p[k]) ** (1 / k) for k in range(1, 5))
    d = g[:-1]  # Delta_1 .. Delta_3 of the scaled polynomial
    ratio = [d[0], d[1] / d[0], d[2] / d[1]]
    np.testing.assert_allclose(ratio, res.first_column[1:4] / rho ** np.arange(1, 4))
    assert g[-1] == pytest.approx(p[-1] / rho**4)


def test_zero_row_auxiliary_polynomial():
    # (s + 1)^2 (s^2 + 1): roots on the imaginary axis, all first-column entries > 0 after the
    # auxiliary-polynomial step; the zero row itself makes it not asymptotically stable
    p = np.real(np.poly([-1, -1, 1j, -1j]))
    res = routh_hurwitz(p)
    assert not res.stable
    assert res.failing == ["routh s^1 > 0"]
    assert any("zero row s^1" in note for note in res.degenerate)
    assert np.all(res.table[:, 0] > 0)
    # by hand: rows [1 2 1], [2 2], [1 1], then d/ds (s^2 + 1) = 2 s, then 1
    np.testing.assert_allclose(res.table, [[1, 2, 1], [2, 2, 0], [1, 1, 0], [2, 0, 0],
                                           [1, 0, 0]], atol=1e-12)
    assert res.sign_changes == 0  # no root in the open right half-plane


def test_table_after_a_zero_row_by_hand():
    # (s^2 + 4)(s + 1)(s + 3) = s^4 + 4 s^3 + 7 s^2 + 16 s + 12: rows [1 7 12], [4 16],
    # [3 12], zero row -> d/ds (3 s^2 + 12) = [6], then [12]
    res = routh_hurwitz(np.real(np.poly([2j, -2j, -1, -3])))
    np.testing.assert_allclose(res.table, [[1, 7, 12], [4, 16, 0], [3, 12, 0], [6, 0, 0],
                                           [12, 0, 0]], atol=1e-9)
    # rows computed below an auxiliary row: (s^4 + 3 s^2 + 2)(s + 1)
    # = s^5 + s^4 + 3 s^3 + 3 s^2 + 2 s + 2: rows [1 3 2], [1 3 2], zero -> d/ds = [4 6],
    # [1.5 2], [2/3], [2]
    res = routh_hurwitz(np.polymul([1, 0, 3, 0, 2], [1, 1]))
    np.testing.assert_allclose(res.table, [[1, 3, 2], [1, 3, 2], [4, 6, 0], [1.5, 2, 0],
                                           [2 / 3, 0, 0], [2, 0, 0]], atol=1e-9)
    np.testing.assert_allclose(res.first_column, [1, 1, 0, 1.5, 2 / 3, 2], atol=1e-9)
    assert not res.stable and res.failing == ["routh s^3 > 0"]


def test_zero_first_entry_epsilon_method():
    # s^5 + 2 s^4 + 2 s^3 + 4 s^2 + 11 s + 10: row s^3 starts with 0; two RHP roots
    p = [1, 2, 2, 4, 11, 10]
    res = routh_hurwitz(p)
    assert not res.stable
    assert any("epsilon" in note for note in res.degenerate)
    assert res.first_column[2] == 0
    assert res.sign_changes == 2 == np.count_nonzero(np.roots(p).real > 0)


def test_negligible_pivot_counts_as_zero():
    # found by hypothesis: a 1e-207 coefficient as a pivot wrecked the table's sign count
    p = [-1.0, 9.61128061e-207, 0.0, 2.0, 0.0, 0.0, -1.0, -1.0]
    res = routh_hurwitz(p)
    assert not res.stable
    assert any("negligible" in note for note in res.degenerate)
    assert np.all(np.isfinite(res.table))


@pytest.mark.parametrize("p", [[1, 0], [1, 3, 0], [1, 2, 3, 0], [1, 0, 4], [1, 0, 0, 0, 0],
                               [1, 1, 2, 2, 1, 1]])
def test_roots_on_the_imaginary_axis_are_not_stable(p):
    assert np.any(np.isclose(np.roots(p).real, 0, atol=1e-6))
    assert not routh_hurwitz(p).stable
    assert np.max(hurwitz_margins(p)) >= -1e-12


def test_normalisation_leading_zeros_and_sign():
    ref = routh_hurwitz([1, 3, 2])
    for p in ([0, 0, 1, 3, 2], [-1, -3, -2], [0, -2, -6, -4]):
        res = routh_hurwitz(p)
        assert res.stable and res.conditions == ref.conditions
        np.testing.assert_allclose(hurwitz_margins(p), hurwitz_margins([1, 3, 2]))
    assert not routh_hurwitz([-1, 3, 2]).stable  # -s^2 + 3 s + 2: one root at +3.56


def test_extreme_scales_stay_finite():
    for c in (1e-55, 1e55):  # c^5 still a normal float
        p = np.real(np.poly([-c, -2 * c, -c + 1j * c, -c - 1j * c, -3 * c]))
        assert routh_hurwitz(p).stable
        g = hurwitz_margins(p)
        assert np.all(np.isfinite(g)) and np.all(g < 0)
        np.testing.assert_allclose(g, hurwitz_margins(np.real(np.poly([-1, -2, -1 + 1j, -1 - 1j,
                                                                     -3]))), rtol=1e-9)


def test_constant_polynomial():
    res = routh_hurwitz([0, 5])
    assert res.stable and res.conditions == [] and res.degree == 0
    assert hurwitz_margins([5]).shape == (0,)


@pytest.mark.parametrize("bad", [[0, 0, 0], [], [1, np.nan], [1, np.inf, 2], [[1, 2], [3, 4]],
                                 [1 + 1j, 2], ["a", 1]])
def test_bad_polynomials_raise(bad):
    with pytest.raises(ParameterError):
        routh_hurwitz(bad)
    with pytest.raises(ParameterError):
        hurwitz_margins(bad)


def test_format_polynomial():
    assert format_polynomial([1, 5.5, 8.75, 3.125]) == "s^3 + 5.5 s^2 + 8.75 s + 3.125"
    assert format_polynomial([1, -2, 0, 1]) == "s^3 - 2 s^2 + 1"
    assert format_polynomial([-1, 0]) == "-s"
    assert format_polynomial([0.0]) == "0"


# -- channel polynomials ----------------------------------------------------------------------

@settings(max_examples=50, deadline=None)
@given(st.floats(0.1, 20), st.floats(0.05, 3), st.floats(0.01, 5))
def test_translational_polynomial_is_the_filter_denominator(w, z, wb):
    import control  # here, not at every worker's collection (its own import, ~0.05 s)

    # python-control builds the third-order high-pass as a product of transfer functions
    hp = control.tf([1, 0, 0], [1, 2 * z * w, w * w]) * control.tf([1, 0], [1, wb])
    den = np.asarray(hp.den[0][0], dtype=float)
    got = translational_polynomial(w, z, wb, 3)
    np.testing.assert_allclose(got, den / den[0], rtol=1e-12)
    np.testing.assert_allclose(np.sort_complex(np.roots(got)), np.sort_complex(hp.poles()),
                               rtol=1e-4, atol=1e-9)  # a triple root is found to ~eps^(1/3)
    # the paper's eq. 12
    np.testing.assert_allclose(got, [1, 2 * z * w + wb, w * w + 2 * z * w * wb, w * w * wb])


@settings(max_examples=100, deadline=None)
@given(st.floats(-10, 10), st.floats(-3, 3), st.floats(-5, 5))
def test_paper_eq13_third_condition_is_a_factor(w1, z, w2):
    _, a2, a1, a0 = translational_polynomial(w1, z, w2 if w2 else 1.0, 3)
    w2 = w2 if w2 else 1.0
    lhs = a2 * a1 - a0
    rhs = 2 * z * w1 * (w1 * w1 + 2 * z * w1 * w2 + w2 * w2)
    assert lhs == pytest.approx(rhs, rel=1e-9, abs=1e-9)


def test_paper_eq13_accepts_a_right_half_plane_pole():
    w1, z, w2 = 2.5, 1.0, -0.5
    paper = [2 * z * w1 + w2 > 0, w1 + 2 * z * w2 > 0, w1**2 + 2 * z * w1 * w2 + w2**2 > 0]
    assert all(paper)
    p = translational_polynomial(w1, z, w2, 3)
    assert np.max(np.roots(p).real) == pytest.approx(0.5)
    res = routh_hurwitz(p)
    assert not res.stable and res.failing == ["a0 > 0"]


def test_order_and_cancelled_pole():
    quad = [1.0, 5.0, 6.25]
    np.testing.assert_array_equal(translational_polynomial(2.5, 1.0, 0.0, 3), quad)
    np.testing.assert_array_equal(translational_polynomial(2.5, 1.0, 0.7, 2), quad)
    np.testing.assert_array_equal(tilt_polynomial(5.0, 1.0), [1, 10, 25])
    np.testing.assert_array_equal(rotational_polynomial(1.5, 0.7, 1), [1, 1.5])
    np.testing.assert_allclose(rotational_polynomial(1.5, 0.7, 2), [1, 2.1, 2.25])
    with pytest.raises(ParameterError):
        translational_polynomial(1, 1, 1, 4)
    with pytest.raises(ParameterError):
        rotational_polynomial(1, 1, 3)
    with pytest.raises(ParameterError):
        tilt_polynomial(float("nan"), 1)


def test_quadratic_sign_cases_against_roots():
    for w, z in [(2, 1), (2, -1), (-2, -1), (-2, 1), (2, 0), (0, 1)]:
        p = tilt_polynomial(w, z)
        assert routh_hurwitz(p).stable == bool(np.all(np.roots(p).real < 0)), (w, z)


# -- parameter sets ----------------------------------------------------------------------------

def _unstable(p: WashoutParams) -> WashoutParams:
    tr = dataclasses.replace(p.translational, zeta=(1.0, -0.3, 1.0))
    return dataclasses.replace(p, name="bad", translational=tr)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_are_stable(name):
    p = preset(name)
    rep = check_params(p)
    assert rep.stable and rep.unstable == []
    assert [c.name for c in rep.channels] == [
        "translational.x", "translational.y", "translational.z", "tilt.x", "tilt.y",
        "rotational.roll", "rotational.pitch", "rotational.yaw"]
    for c in rep.channels:
        assert np.all(np.roots(c.coeffs).real < 0)
        np.testing.assert_allclose(np.sort_complex(c.roots), np.sort_complex(np.roots(c.coeffs)))
    cv = constraint_values(p)
    assert set(cv) == {"S.t.1", "S.t.2", "S.t.3"} and all(v < 0 for v in cv.values())
    assert require_stable(p).stable
    json.dumps(rep.to_dict(), allow_nan=False)


def test_simona_degrees():
    rep = check_params(preset("simona"))
    assert [len(rep.channel(f"translational.{a}").coeffs) - 1 for a in "xyz"] == [2, 2, 3]


def test_unstable_set_is_reported():
    p = _unstable(preset("improved"))
    rep = check_params(p)
    assert not rep.stable
    assert [c.name for c in rep.unstable] == ["translational.y"]
    bad = rep.channel("translational.y")
    assert "a2 > 0" in bad.failing or "a2*a1 - a0 > 0" in bad.failing
    assert np.max(np.roots(bad.coeffs).real) > 0
    cv = constraint_values(p)
    assert cv["S.t.1"] > 0 and cv["S.t.2"] < 0 and cv["S.t.3"] < 0
    per = constraint_values(p, per_channel=True)
    assert per["translational.y"] == cv["S.t.1"] and per["translational.x"] < 0
    with pytest.raises(UnstableParametersError) as exc:
        require_stable(p)
    msg = str(exc.value)
    assert "\n" not in msg and "translational.y" in msg and bad.failing[0] in msg


def test_rotational_negative_omega_is_s_t_3():
    p = preset("utias")
    p = dataclasses.replace(p, rotational=dataclasses.replace(p.rotational,
                                                              omega_n=(1.0, -0.2, 1.0)))
    cv = constraint_values(p)
    assert cv["S.t.3"] == pytest.approx(1.0) and cv["S.t.1"] < 0
    assert check_params(p).channel("rotational.pitch").failing == ("a0 > 0",)


def test_tilt_disabled_has_no_tilt_channels():
    p = preset("utias")
    p = dataclasses.replace(p, tilt=TiltParams(enabled=False, zeta=(-1.0, -1.0)))
    rep = check_params(p)
    assert rep.stable and not any(c.group == "tilt" for c in rep.channels)
    assert constraint_values(p)["S.t.2"] == -1.0


# -- CLI ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(PRESETS))
def test_cli_presets(name, capsys):
    assert main(["check", "--params", name]) == 0
    out = capsys.readouterr().out
    assert "all channels stable" in out and "translational.x" in out


def test_cli_json(capsys):
    assert main(["check", "--params", "improved", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["stable"] is True and len(d["channels"]) == 8
    assert d["channels"][0]["polynomial"] == "s^3 + 5.5 s^2 + 8.75 s + 3.125"
    assert set(d["constraints"]) == {"S.t.1", "S.t.2", "S.t.3"}


def test_cli_unstable_file(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    _unstable(preset("improved")).to_toml(path)
    assert main(["check", "--params", str(path)]) == 1
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("translational.y"))
    assert "UNSTABLE" in line and "fails" in line
    assert main(["check", "--params", str(path), "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["unstable"] == ["translational.y"] and d["constraints"]["S.t.1"] > 0


def test_cli_order_override(capsys):
    assert main(["check", "--params", "improved", "--translational-order", "2", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["channels"][0]["coeffs"]) == 3


def test_cli_bad_input(tmp_path, capsys):
    assert main(["check", "--params", str(tmp_path / "missing.toml")]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["check", "--params", "nosuchpreset"]) == 2


@SETTINGS
@given(polynomials())
def test_small_degree_margins_are_the_scaled_conditions_by_hand(p):
    # degree 1-3: -[b1], -[b1, b2], -[b1, b2, b3, b1 b2 - b3] with b_k = a_k / rho^k of the
    # monic polynomial, rho = max |a_k|^(1/k), computed here by plain division (the code uses
    # logarithms so that no factor overflows)
    a = np.asarray(p, dtype=float)
    a = a[np.flatnonzero(a)[0]:] / a[np.flatnonzero(a)[0]]
    n = a.size - 1
    assume(1 <= n <= 3)
    rho = max(abs(a[k]) ** (1.0 / k) for k in range(1, n + 1)) or 1.0
    b = [a[k] / rho ** k for k in range(n + 1)]
    want = [b[1]] if n == 1 else [b[1], b[2]] if n == 2 else [b[1], b[2], b[3],
                                                               b[1] * b[2] - b[3]]
    np.testing.assert_allclose(hurwitz_margins(p), -np.array(want), rtol=0, atol=1e-13)
    np.testing.assert_allclose(hurwitz_margins(list(p)), -np.array(want), rtol=0, atol=1e-13)


@pytest.mark.parametrize("p, want", [([0.0, 1.0, 2.0], [-1.0]),          # leading zero: s + 2
                                     ([1.0, 0.0, 4.0], [0.0, -1.0]),      # s^2 + 4: marginal
                                     ([-1.0, -3.0, -2.0], [-1.0, -2 / 3 ** 2 * 1.0]),
                                     ([2.0, 1e300, 1e-300, 0.0], [-1.0, -0.0, -0.0, -0.0])])
def test_small_degree_edge_cases_by_hand(p, want):
    # [-1, -3, -2] is s^2 + 3 s + 2 (rho = 3); 2 s^3 + 1e300 s^2 + ... has rho = 5e299 and its
    # lower coefficients underflow to 0 on the balanced scale
    g = hurwitz_margins(np.array(p))
    np.testing.assert_allclose(g, want, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(hurwitz_margins(list(p)), g, rtol=0, atol=0)


def test_largest_margin_fast_path_equals_the_array_one():
    """constraint_values' per-channel maximum over Python floats is numpy's, bit for bit
    (degrees 1-3, random signs and scales, zeros, and the fallbacks)."""
    from washout.stability import _max_margin

    rng = np.random.default_rng(7)
    polys = [np.array([1.0, 0.0]), np.array([2.0, 0.0, 0.0]), np.array([1.0, -0.0, 3.0]),
             np.array([0.0, 1.0, 2.0]), np.array([1.0, 2.0, 3.0, 4.0, 5.0])]
    for _ in range(2000):
        n = int(rng.integers(2, 5))
        c = rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-8, 8, n)
        c[rng.random(n) < 0.15] = 0.0
        if c[0] == 0.0:
            c[0] = 1.0
        polys.append(c)
    for c in polys:
        want = float(np.max(hurwitz_margins(c)))
        got = _max_margin(c)
        assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want), c
