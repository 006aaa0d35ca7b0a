"""Soft limit (Telban & Cardullo third-order scaling) of the classical washout's input."""

import dataclasses
import math

import numpy as np
import pytest

from washout import cueing
from washout.errors import ParameterError
from washout.params import ParameterSpace, WashoutParams, load_params, preset
from washout.platform import platform_preset, utilisation
from washout.scaling import polynomial_coefficients, soft_limit, soft_limit_scalar, telban_cardullo
from washout.scenarios import scenario


@pytest.mark.parametrize("xm, ym, s0, s1", [(3.0, 2.0, 1.0, 0.0), (10.0, 4.0, 0.8, 0.1),
                                            (5.0, 5.0, 1.0, 1.0)])
def test_polynomial_meets_its_end_conditions(xm, ym, s0, s1):
    h = 1e-6
    def f(x):
        return float(telban_cardullo(x, xm, ym, s0, s1))
    assert f(0.0) == 0.0
    assert f(xm) == pytest.approx(ym, rel=1e-12)
    assert (f(h) - f(-h)) / (2 * h) == pytest.approx(s0, rel=1e-6)
    assert (f(xm) - f(xm - h)) / h == pytest.approx(s1, abs=1e-5)
    assert f(-0.7 * xm) == -f(0.7 * xm)
    assert (f(xm + 2.0) - f(xm)) == pytest.approx(2.0 * s1, abs=1e-12)  # linear beyond


def test_unit_gain_linear_case_is_the_identity():
    # y_max = x_max with both slopes 1: c2 = c3 = 0
    assert polynomial_coefficients(2.0, 2.0, 1.0, 1.0) == pytest.approx((1.0, 0.0, 0.0))


def test_non_monotone_polynomial_is_refused():
    with pytest.raises(ParameterError, match="monotone"):
        telban_cardullo(1.0, 1.0, 0.2, 2.0, 0.0)  # steep start, low top: slope < 0 inside


def test_soft_limit_shape():
    x = np.linspace(-20, 20, 4001)
    y = soft_limit(x[:, None], [3.0])[:, 0]
    assert np.all(np.diff(y) >= 0)                      # monotone
    assert np.abs(y).max() == pytest.approx(3.0)        # saturates at the limit
    small = np.abs(x) < 0.5
    assert np.all(np.abs(y[small] - x[small]) <= np.abs(x[small]) ** 3 / (3 * 4.5**2) + 1e-15)
    assert np.array_equal(soft_limit(x[:, None], [math.inf]), x[:, None])
    assert [soft_limit_scalar(v, 3.0) for v in x[::50]] == pytest.approx(y[::50], abs=1e-12)


def _soft(p, lim):
    return dataclasses.replace(p, soft_limit=lim)


def test_batch_and_stream_agree_with_a_soft_limit():
    p = _soft(preset("improved"), (2.0, 2.0, math.inf))
    tr = scenario("braking")
    res = cueing.run(p, tr)
    s = cueing.WashoutStream(p, tr.dt)
    out = np.array([s.step(f, w).pose for f, w in
                    zip(tr.specific_force, tr.angular_velocity, strict=True)])
    assert np.allclose(out, res.pose, atol=1e-9)
    assert not np.allclose(res.pose, cueing.run(preset("improved"), tr).pose)


def test_soft_limit_lets_a_classical_set_use_less_platform_on_the_race():
    tr = scenario("race")
    plat = platform_preset("research")
    base = preset("utias")
    u0 = utilisation(plat, cueing.run(base, tr).pose, tr.dt)
    u1 = utilisation(plat, cueing.run(_soft(base, (2.0, 2.0, 2.0)), tr).pose, tr.dt)
    assert u1.stroke.max() < 0.5 * u0.stroke.max()


def test_toml_and_tuning_space(tmp_path):
    p = preset("improved")
    assert "soft_limit" not in p.to_toml_string()        # written only when set
    assert not any("soft_limit" in n for n in ParameterSpace.default(p).names)
    q = _soft(p, (3.0, math.inf, 2.0))
    path = tmp_path / "s.toml"
    q.to_toml(path)
    assert load_params(path).soft_limit == (3.0, math.inf, 2.0)
    names = ParameterSpace.default(q).names
    assert "scaling.soft_limit.x" in names and "scaling.soft_limit.z" in names
    assert "scaling.soft_limit.y" not in names
    with pytest.raises(ParameterError, match="soft_limit"):
        WashoutParams.from_dict({"scaling": {"soft_limit": [1.0, -1.0, 2.0]}})
