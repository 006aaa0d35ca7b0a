"""Tests of washout.platform: geometry, presets and TOML, IK/FK, utilisation, limiter.

Independent references: closed-form leg lengths (neutral, pure heave), an analytic time
derivative of a closed-form heave leg length, finite differences of the IK for the Jacobian,
Newton FK vs IK round trips, hand-computed stroke fractions, search-free checks of the limiter
(feasibility and maximality of the returned scale).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from washout.conventions import matrix_from_euler
from washout.errors import PlatformError, TrajectoryError, UnreachablePoseError
from washout.platform import (
    DEFAULT_MARGIN,
    PLATFORM_PRESETS,
    PoseLimiter,
    StewartPlatform,
    check_pose,
    forward_kinematics,
    leg_jacobian,
    leg_kinematics,
    leg_lengths,
    leg_vectors,
    limit_pose,
    load_platform,
    platform_pose_from_reference,
    platform_preset,
    stroke_margin,
    utilisation,
)

PRESETS = [platform_preset(n) for n in PLATFORM_PRESETS]
IDS = [p.name for p in PRESETS]


def _random_reachable(P, n, rng, frac=1.0):
    q = rng.uniform(-1, 1, (40 * n, 6)) * np.asarray(P.excursion) * frac
    q = q[np.all(stroke_margin(P, q) > 0, axis=-1)]
    assert q.shape[0] >= n
    return q[:n]


def _ik_reference(P, q):
    """IK written out with matrix_from_euler: a second, loop-based implementation."""
    a, b = P.base_joints(), P.platform_joints()
    out = np.empty(q.shape[:-1] + (6,))
    for idx in np.ndindex(q.shape[:-1]):
        R = matrix_from_euler(q[idx][3:])
        p = q[idx][:3] + np.array([0.0, 0.0, -P.neutral_height])
        for i in range(6):
            out[idx + (i,)] = np.linalg.norm(p + R @ b[i] - a[i])
    return out


# -- geometry and presets ---------------------------------------------------------------------

def test_presets_exist():
    assert set(PLATFORM_PRESETS) == {"research", "diy"}
    for name in PLATFORM_PRESETS:
        assert load_platform(name) == platform_preset(name)


@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_joint_layout(P):
    a, b = P.base_joints(), P.platform_joints()
    assert a.shape == b.shape == (6, 3)
    np.testing.assert_allclose(np.hypot(a[:, 0], a[:, 1]), P.base_radius, rtol=1e-14)
    np.testing.assert_allclose(np.hypot(b[:, 0], b[:, 1]), P.platform_radius, rtol=1e-14)
    assert np.all(a[:, 2] == 0) and np.all(b[:, 2] == 0)
    # the two joints of base pair 0 are 2*half_spacing apart, symmetric about +x
    ang = np.arctan2(a[:2, 1], a[:2, 0])
    np.testing.assert_allclose(ang, [-P.base_half_spacing, P.base_half_spacing], atol=1e-14)
    # mirror symmetry y -> -y maps the joint sets onto themselves
    for J in (a, b):
        mirrored = J * [1, -1, 1]
        d = np.linalg.norm(mirrored[:, None, :] - J[None, :, :], axis=-1)
        assert np.allclose(d.min(axis=1), 0, atol=1e-12)
    # returned arrays are copies: mutating them does not change the platform
    a[:] = 0
    assert np.any(P.base_joints() != 0)


@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_neutral_legs_equal_closed_form(P):
    L = leg_lengths(P, np.zeros(6))
    # closed form from the raw geometry: chord between joints 60 deg - gb - gp apart
    ang = math.radians(60) - P.base_half_spacing - P.platform_half_spacing
    rb, rp = P.base_radius, P.platform_radius
    d2 = rb**2 + rp**2 - 2 * rb * rp * math.cos(ang)
    expected = math.sqrt(d2 + P.neutral_height**2)
    np.testing.assert_allclose(L, expected, rtol=0, atol=1e-13)
    assert P.neutral_leg_length() == pytest.approx(expected, abs=1e-14)
    # presets put neutral at mid-stroke
    assert P.leg_mid == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_pure_heave_closed_form(P):
    z = np.linspace(-0.15, 0.15, 31) * P.excursion[2] / 0.15
    q = np.zeros((z.size, 6))
    q[:, 2] = z
    L = leg_lengths(P, q)
    # z down: heave z > 0 lowers the platform, so the vertical leg extent is h - z
    expected = np.sqrt(P.horizontal_offset() ** 2 + (P.neutral_height - z) ** 2)
    np.testing.assert_allclose(L, np.repeat(expected[:, None], 6, axis=1), atol=1e-13)
    assert L[0, 0] > L[-1, 0]  # up (z < 0) lengthens the legs


@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_ik_matches_reference_and_batches(P):
    rng = np.random.default_rng(1)
    q = rng.uniform(-1, 1, (3, 4, 6)) * np.asarray(P.excursion)
    L = leg_lengths(P, q)
    assert L.shape == (3, 4, 6)
    np.testing.assert_allclose(L, _ik_reference(P, q), atol=1e-13)
    np.testing.assert_allclose(leg_lengths(P, q[1, 2]), L[1, 2], atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(leg_vectors(P, q), axis=-1), L, atol=1e-14)


@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_single_dof_excursions_reachable_and_combined_binding(P):
    """Each datasheet excursion is reachable alone; some combinations are not (stroke binds)."""
    exc = np.asarray(P.excursion)
    q = np.concatenate([np.diag(exc), -np.diag(exc)])
    assert np.all(stroke_margin(P, q) > 0)
    combo = np.zeros(6)
    combo[[2, 3]] = [-exc[2], exc[3]]  # full heave up with full roll
    assert stroke_margin(P, combo).min() < 0
    combo = np.zeros(6)
    combo[[0, 1]] = exc[:2]  # full surge with full sway
    assert stroke_margin(P, combo).min() < 0


@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_leg_limits_consistent_with_dof_capacities(P):
    """Every per-DOF velocity (acceleration) is deliverable one DOF at a time over its excursion
    within the leg limits; the leg limits are not more than ~30 % above what that needs."""
    need_v, need_a = [], []
    for k in range(6):
        s = np.linspace(-P.excursion[k], P.excursion[k], 401)
        q = np.zeros((s.size, 6))
        q[:, k] = s
        J = np.abs(leg_jacobian(P, q)[:, :, k])
        ds = s[1] - s[0]
        H = np.abs(np.gradient(np.gradient(leg_lengths(P, q), ds, axis=0), ds, axis=0))
        need_v.append((J * P.velocity[k]).max())
        need_a.append((J * P.acceleration[k] + H * P.velocity[k] ** 2).max())
    assert max(need_v) <= P.leg_velocity_max
    assert max(need_a) <= P.leg_acceleration_max
    assert max(need_v) > 0.7 * P.leg_velocity_max
    assert max(need_a) > 0.7 * P.leg_acceleration_max


# -- TOML and validation ----------------------------------------------------------------------

@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_toml_round_trip(P, tmp_path):
    path = tmp_path / "plat.toml"
    P.to_toml(path)
    Q = StewartPlatform.from_toml(path)
    assert Q == P
    assert load_platform(path) == P
    assert load_platform(str(path)) == P


def test_toml_deg_aliases_and_default_name(tmp_path):
    P = platform_preset("diy")
    d = P.to_dict()
    del d["name"]
    d["base_half_spacing_deg"] = math.degrees(d.pop("base_half_spacing"))
    path = tmp_path / "myrig.toml"
    import tomli_w

    path.write_text(tomli_w.dumps(d))
    Q = StewartPlatform.from_toml(path)
    assert Q.name == "myrig"
    assert Q.base_half_spacing == pytest.approx(P.base_half_spacing, abs=1e-15)


def _one_line(exc):
    msg = str(exc.value)
    assert msg and "\n" not in msg
    return msg


def test_malformed_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("base_radius = [1.0,\n")
    with pytest.raises(PlatformError) as e:
        StewartPlatform.from_toml(bad)
    assert "not valid TOML" in _one_line(e)

    d = platform_preset("research").to_dict()
    import tomli_w

    unk = tmp_path / "unk.toml"
    unk.write_text(tomli_w.dumps({**d, "base_radus": 1.0}))
    with pytest.raises(PlatformError) as e:
        StewartPlatform.from_toml(unk)
    assert "'base_radus'" in _one_line(e)

    miss = tmp_path / "miss.toml"
    miss.write_text(tomli_w.dumps({k: v for k, v in d.items() if k != "leg_max"}))
    with pytest.raises(PlatformError) as e:
        StewartPlatform.from_toml(miss)
    assert "leg_max" in _one_line(e)

    swapped = tmp_path / "swap.toml"
    swapped.write_text(tomli_w.dumps({**d, "leg_min": d["leg_max"], "leg_max": d["leg_min"]}))
    with pytest.raises(PlatformError) as e:
        StewartPlatform.from_toml(swapped)
    assert "leg_min < leg_max" in _one_line(e)

    wrong_type = tmp_path / "type.toml"
    wrong_type.write_text(tomli_w.dumps({**d, "excursion": "big"}))
    with pytest.raises(PlatformError) as e:
        StewartPlatform.from_toml(wrong_type)
    assert "excursion" in _one_line(e)

    with pytest.raises(PlatformError) as e:
        StewartPlatform.from_toml(tmp_path / "nope.toml")
    assert "not found" in _one_line(e)
    with pytest.raises(PlatformError) as e:
        load_platform("no-such-preset")
    _one_line(e)
    with pytest.raises(PlatformError) as e:
        platform_preset("moog")
    assert "research" in _one_line(e)


@pytest.mark.parametrize(
    "change, word",
    [
        ({"leg_min": 1.3, "leg_max": 1.2}, "leg_min < leg_max"),
        ({"leg_min": 1.1}, "neutral leg length"),  # neutral 1.0376 below leg_min
        ({"leg_max": 1.0}, "neutral leg length"),
        ({"base_radius": -1.0}, "base_radius"),
        ({"neutral_height": float("nan")}, "neutral_height"),
        ({"base_half_spacing": math.radians(61)}, "base_half_spacing"),
        ({"velocity": (1.0, 1.0, 1.0)}, "velocity"),
        ({"acceleration": (1, 1, 1, 1, 1, 0)}, "acceleration"),
        ({"leg_velocity_max": 0.0}, "leg_velocity_max"),
    ],
)
def test_validation(change, word):
    P = platform_preset("research")
    with pytest.raises(PlatformError) as e:
        dataclasses.replace(P, **change)
    assert word in _one_line(e)


# -- leg kinematics ---------------------------------------------------------------------------

@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_jacobian_matches_finite_differences(P):
    rng = np.random.default_rng(2)
    q = _random_reachable(P, 20, rng)
    J = leg_jacobian(P, q)
    h = 1e-6
    Jn = np.stack([(leg_lengths(P, q + h * e) - leg_lengths(P, q - h * e)) / (2 * h)
                   for e in np.eye(6)], axis=-1)
    np.testing.assert_allclose(J, Jn, atol=1e-8)


@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_leg_velocity_heave_sine_analytic(P):
    """Heave z = A sin(w t): L = sqrt(d^2 + (h - z)^2), dL/dt = -(h - z) z' / L exactly."""
    dt, A, w = 0.002, 0.8 * P.excursion[2], 2 * math.pi * 0.7
    t = np.arange(0, 3, dt)
    q = np.zeros((t.size, 6))
    q[:, 2] = z = A * np.sin(w * t)
    zd, zdd = A * w * np.cos(w * t), -A * w * w * np.sin(w * t)
    h, d = P.neutral_height, P.horizontal_offset()
    L = np.sqrt(d * d + (h - z) ** 2)
    Ld = -(h - z) * zd / L
    Ldd = (zd * zd - (h - z) * zdd) / L - Ld * Ld / L
    m = leg_kinematics(P, q, dt)
    assert m.length.shape == m.velocity.shape == m.acceleration.shape == (t.size, 6)
    np.testing.assert_allclose(m.length, L[:, None].repeat(6, 1), atol=1e-13)
    # backward differences: v[k] is the central difference at t[k] - dt/2 and a[k] the one
    # at t[k-1], both O(dt^2) there
    zm = A * np.sin(w * (t - dt / 2))
    Ld_mid = -(h - zm) * A * w * np.cos(w * (t - dt / 2)) / np.sqrt(d * d + (h - zm) ** 2)
    np.testing.assert_allclose(m.velocity[1:], Ld_mid[1:, None].repeat(6, 1), atol=2e-5)
    np.testing.assert_allclose(m.acceleration[2:], Ldd[1:-1, None].repeat(6, 1), atol=2e-3)
    assert np.all(m.velocity[0] == 0) and np.all(m.acceleration[:2] == 0)  # at rest before


@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_leg_velocity_general_sine_chain_rule(P):
    """All six DOFs sinusoidal: dL/dt from differencing equals J(q) q' with q' analytic."""
    dt = 0.001
    t = np.arange(0, 2, dt)
    amp = 0.4 * np.asarray(P.excursion)
    w = 2 * math.pi * np.array([0.5, 0.7, 0.9, 0.6, 0.8, 0.4])
    ph = np.arange(6.0)
    q = amp * np.sin(w * t[:, None] + ph)
    tm = t[:, None] - dt / 2  # backward differences are central at the half sample before
    expected = np.einsum("nij,nj->ni", leg_jacobian(P, amp * np.sin(w * tm + ph)),
                         amp * w * np.cos(w * tm + ph))
    m = leg_kinematics(P, np.stack([q, q]), dt)  # (P=2, N, 6) batch
    assert m.velocity.shape == (2, t.size, 6)
    np.testing.assert_allclose(m.velocity[0, 1:], expected[1:], atol=1e-5)
    np.testing.assert_array_equal(m.velocity[0], m.velocity[1])


def test_leg_kinematics_input_errors():
    P = platform_preset("research")
    with pytest.raises(TrajectoryError):
        leg_kinematics(P, np.zeros((10, 5)), 0.01)
    with pytest.raises(TrajectoryError):
        leg_kinematics(P, np.zeros((2, 6)), 0.01)
    with pytest.raises(TrajectoryError):
        leg_kinematics(P, np.zeros((10, 6)), 0.0)
    with pytest.raises(TrajectoryError):
        leg_lengths(P, np.zeros(5))


def test_platform_pose_from_reference():
    """The reference point ends where commanded: c + r + p_ref == c + p_o + R r."""
    rng = np.random.default_rng(10)
    q_ref = rng.uniform(-0.2, 0.2, (50, 6))
    r = np.array([0.1, 0.0, -1.0])  # 1 m above the joint plane, a little forward
    q_o = platform_pose_from_reference(q_ref, r)
    R = matrix_from_euler(q_ref[:, 3:])
    np.testing.assert_allclose(q_o[:, :3] + R @ r, r + q_ref[:, :3], atol=1e-15)
    np.testing.assert_array_equal(q_o[:, 3:], q_ref[:, 3:])
    # pure nose-up pitch about a point 1 m above: the joint plane (1 m below it) swings
    # forward and up, to (sin t, 0, cos t - 1) from neutral
    q = np.zeros(6)
    q[4] = 0.1
    moved = platform_pose_from_reference(q, [0, 0, -1.0])
    np.testing.assert_allclose(moved[:3], [math.sin(0.1), 0, math.cos(0.1) - 1], atol=1e-15)


# -- forward kinematics -----------------------------------------------------------------------

@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_fk_inverts_ik_random(P):
    rng = np.random.default_rng(3)
    q = _random_reachable(P, 300, rng)
    back = forward_kinematics(P, leg_lengths(P, q))
    np.testing.assert_allclose(back, q, atol=1e-9)
    # batch shape is kept, and a warm start works
    q3 = q[:12].reshape(3, 4, 6)
    back3 = forward_kinematics(P, leg_lengths(P, q3), guess=q3 + 1e-3)
    np.testing.assert_allclose(back3, q3, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_fk_inverts_ik_hypothesis(u):
    P = platform_preset("research")
    q = np.asarray(u) * np.asarray(P.excursion) * 0.7
    if stroke_margin(P, q).min() <= 0:
        return
    np.testing.assert_allclose(forward_kinematics(P, leg_lengths(P, q)), q, atol=1e-9)


def test_fk_unreachable_raises():
    P = platform_preset("research")
    with pytest.raises(UnreachablePoseError) as e:
        forward_kinematics(P, [0.1, 0.1, 0.1, 5.0, 5.0, 5.0])
    _one_line(e)
    with pytest.raises(UnreachablePoseError):
        forward_kinematics(P, [1.0, 1.0, 1.0, 1.0, 1.0, -1.0])


# -- utilisation ------------------------------------------------------------------------------

def test_utilisation_heave_sine_by_hand():
    P = platform_preset("research")
    dt, A, f = 0.005, 0.1, 0.5
    t = np.arange(0, 4, dt)  # whole periods, peaks sampled exactly
    q = np.zeros((t.size, 6))
    q[:, 2] = A * np.sin(2 * math.pi * f * t)
    u = utilisation(P, q, dt)
    h, d = P.neutral_height, P.horizontal_offset()
    L_down = math.sqrt(d * d + (h - A) ** 2)  # shortest legs at z = +A
    L_up = math.sqrt(d * d + (h + A) ** 2)
    half = (P.leg_max - P.leg_min) / 2
    expected = max(P.leg_mid - L_down, L_up - P.leg_mid) / half
    np.testing.assert_allclose(u.stroke, expected, rtol=1e-9)
    np.testing.assert_allclose(u.excursion, [0, 0, A / P.excursion[2], 0, 0, 0], atol=1e-12)
    # heave velocity amplitude A w; leg velocity at z = 0 is (h / L0) A w (the maximum is near)
    w = 2 * math.pi * f
    assert u.dof_velocity[2] == pytest.approx(A * w / P.velocity[2], rel=1e-3)
    assert u.leg_velocity.max() == pytest.approx(
        h / P.neutral_leg_length() * A * w / P.leg_velocity_max, rel=2e-2)
    assert u.n_samples == t.size
    assert u.n_violations == 0 and u.worst_stroke == 0 and u.ok
    assert u.min_stroke_margin == pytest.approx(half * (1 - expected), rel=1e-9)
    json.dumps(u.to_dict())


def test_utilisation_violations_counted():
    P = platform_preset("research")
    dt = 0.01
    t = np.arange(0, 2, dt)
    q = np.zeros((t.size, 6))
    q[:, 2] = 0.3 * np.sin(2 * math.pi * 0.5 * t)  # heave beyond excursion and stroke
    u = utilisation(P, q, dt)
    z_bad = np.abs(q[:, 2]) > P.excursion[2]
    L = leg_lengths(P, q)
    assert u.n_violations >= z_bad.sum() > 0
    # worst stroke violation: legs shortest at z = +0.3, longest at z = -0.3
    L_min = math.hypot(P.horizontal_offset(), P.neutral_height - 0.3)
    L_max = math.hypot(P.horizontal_offset(), P.neutral_height + 0.3)
    assert L_max - P.leg_max > P.leg_min - L_min > 0  # L is convex in z: up is worse
    assert u.worst_stroke == pytest.approx(L_max - P.leg_max, rel=1e-9)
    assert u.worst_excursion[2] == pytest.approx(0.3 - P.excursion[2], rel=1e-9)
    assert u.stroke.max() > 1 and not u.ok
    assert L.min() == pytest.approx(L_min, rel=1e-12)
    assert L.max() == pytest.approx(L_max, rel=1e-12)


def test_utilisation_batch_shapes():
    P = platform_preset("diy")
    rng = np.random.default_rng(4)
    q = 0.02 * rng.standard_normal((3, 50, 6)).cumsum(axis=1) * 0.1
    u = utilisation(P, q, 0.01)
    assert u.stroke.shape == (3, 6) and u.n_violations.shape == (3,) and u.peak.shape == (3,)
    single = utilisation(P, q[1], 0.01)
    np.testing.assert_allclose(u.stroke[1], single.stroke)
    assert u.n_violations[1] == single.n_violations
    d = u.to_dict()
    assert len(d["stroke"]) == 3 and d["platform"] == "diy"


# -- stroke margin, limiter, check_pose -------------------------------------------------------

@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_stroke_margin(P):
    rng = np.random.default_rng(5)
    q = rng.uniform(-2, 2, (4, 30, 6)) * np.asarray(P.excursion)
    m = stroke_margin(P, q)
    L = _ik_reference(P, q)
    np.testing.assert_allclose(m, np.minimum(L - P.leg_min, P.leg_max - L), atol=1e-13)
    assert m.shape == (4, 30, 6)
    assert np.isclose(stroke_margin(P, np.zeros(6)), P.stroke / 2, atol=1e-4).all()


@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_limiter_in_reach_untouched(P):
    rng = np.random.default_rng(6)
    q = rng.uniform(-1, 1, (2000, 6)) * np.asarray(P.excursion)
    inside = np.all(stroke_margin(P, q) >= DEFAULT_MARGIN, axis=-1)
    assert 20 < inside.sum() < 2000
    r = limit_pose(P, q)
    assert not r.acted[inside].any()
    np.testing.assert_array_equal(r.pose[inside], q[inside])
    assert r.acted[~inside].all()


@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_limiter_out_of_reach_back_inside_and_maximal(P):
    rng = np.random.default_rng(7)
    exc = np.asarray(P.excursion)
    q = rng.uniform(-3, 3, (3000, 6)) * exc
    r = limit_pose(P, q)
    assert np.all(np.isfinite(r.pose))
    assert np.all(stroke_margin(P, r.pose) >= DEFAULT_MARGIN - 1e-12)
    assert np.all(np.abs(r.pose) <= exc)
    np.testing.assert_allclose(r.pose, r.scale[:, None] * q, atol=1e-15)
    assert np.all((r.scale >= 0) & (r.scale <= 1))
    # maximal: a slightly larger scale leaves the limited set (stroke or excursion)
    a = r.acted
    bigger = (r.scale[a] * (1 + 1e-6))[:, None] * q[a]
    out = (stroke_margin(P, bigger).min(-1) < DEFAULT_MARGIN) | np.any(np.abs(bigger) > exc, -1)
    assert out.all()
    # first exit: every point on the segment [0, s q] is inside (checked on a fine grid)
    fr = np.linspace(0, 1, 101)
    seg = (fr[:, None, None] * r.pose[None, a])
    assert np.all(stroke_margin(P, seg) >= DEFAULT_MARGIN - 1e-12)


@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_limiter_batch_equals_streaming(P):
    rng = np.random.default_rng(8)
    q = rng.uniform(-2, 2, (300, 6)) * np.asarray(P.excursion)
    r = limit_pose(P, q)
    lim = PoseLimiter(P)
    out = np.empty_like(q)
    acted = np.empty(q.shape[0], dtype=bool)
    for k in range(q.shape[0]):
        out[k], acted[k] = lim.step(q[k])
    np.testing.assert_allclose(out, r.pose, atol=1e-9)
    np.testing.assert_array_equal(acted, r.acted)
    np.testing.assert_array_equal(out[~acted], q[~acted])
    assert lim.n_steps == 300 and lim.n_acted == r.acted.sum()
    np.testing.assert_allclose([lim.leg_lengths(p) for p in q[:20]], leg_lengths(P, q[:20]),
                               atol=1e-14)
    # batch shape (P, N, 6)
    r3 = limit_pose(P, q.reshape(3, 100, 6))
    np.testing.assert_allclose(r3.pose.reshape(300, 6), r.pose, atol=1e-12)
    assert r3.acted.shape == (3, 100)


@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_limiter_smooth_overshoot_no_jumps(P):
    """A smooth command growing to twice every excursion gives a continuous output."""
    dt = 0.01
    t = np.arange(0, 20, dt)
    exc = np.asarray(P.excursion)
    w = np.array([1.0, 1.3, 0.7, 1.1, 0.9, 0.5])
    q = (t[:, None] / 10) * exc * np.sin(w * t[:, None] + np.arange(6.0))
    r = limit_pose(P, q)
    assert r.acted.mean() > 0.5 and not r.acted.all()
    assert np.all(np.isfinite(r.pose))
    step_in = np.abs(np.diff(q, axis=0) / exc).max()
    step_out = np.abs(np.diff(r.pose, axis=0) / exc).max()
    assert step_out < 3 * step_in  # no jumps: output steps of the size of the input steps
    assert np.abs(np.diff(r.scale)).max() < 0.05
    L = leg_lengths(P, r.pose)
    assert np.abs(np.diff(L, axis=0)).max() < 3 * np.abs(np.diff(leg_lengths(P, q), axis=0)).max()


def test_blocked_batches_equal_one_pass(monkeypatch):
    """Big batches go through in blocks (kinematics.CHUNK); results must not depend on it."""
    import washout.platform.kinematics as kin
    import washout.platform.limits as lim

    P = platform_preset("research")
    rng = np.random.default_rng(9)
    q = rng.uniform(-1.5, 1.5, (3, 40, 6)) * np.asarray(P.excursion)
    ref = (leg_lengths(P, q), stroke_margin(P, q), limit_pose(P, q), utilisation(P, q, 0.01))
    monkeypatch.setattr(kin, "CHUNK", 7)
    monkeypatch.setattr(lim, "CHUNK", 7)
    np.testing.assert_array_equal(leg_lengths(P, q), ref[0])
    np.testing.assert_array_equal(stroke_margin(P, q), ref[1])
    r = limit_pose(P, q)
    np.testing.assert_array_equal(r.pose, ref[2].pose)
    np.testing.assert_array_equal(r.acted, ref[2].acted)
    u = utilisation(P, q, 0.01)
    for key in ("stroke", "leg_velocity", "excursion", "n_violations", "worst_stroke"):
        np.testing.assert_array_equal(getattr(u, key), getattr(ref[3], key))


def test_platform_pickles():
    import pickle

    P = platform_preset("research")
    leg_lengths(P, np.zeros(6))  # fills the cached joint arrays
    Q = pickle.loads(pickle.dumps(P))
    assert Q == P
    np.testing.assert_array_equal(Q.base_joints(), P.base_joints())


@pytest.mark.parametrize("P", PRESETS, ids=IDS)
def test_limited_set_star_shaped_in_excursion_box(P):
    """Along every sampled ray from neutral inside the excursion box, once a pose is outside
    the (margin-shrunk) stroke it stays outside: the premise of the limiter's continuity."""
    rng = np.random.default_rng(11)
    d = rng.uniform(-1, 1, (1500, 6)) * np.asarray(P.excursion)
    s = np.linspace(0, 1, 401)
    inside = stroke_margin(P, s[None, :, None] * d[:, None, :]).min(-1) >= DEFAULT_MARGIN
    assert inside[:, 0].all() and not inside[:, -1].all()
    re_enter = inside[:, 1:] & ~inside[:, :-1]
    assert not re_enter.any()


def test_limiter_errors():
    P = platform_preset("research")
    with pytest.raises(TrajectoryError):
        limit_pose(P, [np.nan, 0, 0, 0, 0, 0])
    with pytest.raises(PlatformError):
        limit_pose(P, np.zeros(6), margin=1.0)
    with pytest.raises(TrajectoryError):
        PoseLimiter(P).step(np.zeros(5))


def test_check_pose():
    P = platform_preset("research")
    L = check_pose(P, [0.05, 0, 0, 0, 0.1, 0])
    np.testing.assert_allclose(L, leg_lengths(P, [0.05, 0, 0, 0, 0.1, 0]))
    with pytest.raises(UnreachablePoseError) as e:
        check_pose(P, [0, 0, 0.17, 0.3, 0, 0])  # within excursions, legs too short
    msg = _one_line(e)
    L = leg_lengths(P, [0, 0, 0.17, 0.3, 0, 0])
    i = int(np.argmin(L))
    assert f"leg {i}" in msg and "leg_min" in msg and f"{P.leg_min - L[i]:.3g}" in msg
    with pytest.raises(UnreachablePoseError) as e:
        check_pose(P, [0, 0, -0.3, 0, 0, 0])
    assert "excursion" in _one_line(e) and "z" in str(e.value)
    with pytest.raises(UnreachablePoseError) as e:
        check_pose(P, [0.25, 0.25, 0, 0, 0, 0])
    assert "leg_max" in _one_line(e) or "leg_min" in str(e.value)


def test_utilisation_kernel_thresholds_give_the_divisions_outcomes():
    """The compiled utilisation counts compare x >= _above(limit, d) instead of x / d > limit:
    the same outcome for every x next to the boundary (and for 0, inf, NaN, inf limits)."""
    from washout import _utilkernel as U

    rng = np.random.default_rng(0)
    for _ in range(2000):
        lim = float(rng.choice([rng.uniform(0, 10), 10 ** rng.uniform(-5, 5), 0.0, np.inf]))
        d = float(rng.choice([0.001, 0.01, 1 / 300, 1e-6, 1 / 3600]))
        c = U._above(lim, d)
        x = lim * d if np.isfinite(lim) else 1.0
        xs = [x, 0.0, -0.0, np.inf, np.nan]
        up = down = x
        for _ in range(4):
            up, down = np.nextafter(up, np.inf), np.nextafter(down, -np.inf)
            xs += [up, down]
        for v in xs:
            assert (v / d > lim) == (v >= c), (lim, d, v, c)
