"""The family hook: a section of WashoutParams that brings its own algorithm."""

import sys
import types
from dataclasses import dataclass

import numpy as np
import pytest

from washout import cueing, families
from washout.errors import ParameterError
from washout.params import CueingFamily, ParameterSpace, WashoutParams, load_params, preset
from washout.scenarios import scenario
from washout.stability import check_params


@dataclass(frozen=True)
class _Frozen(CueingFamily):
    """A family that holds the platform at neutral (pose 0), with one tuned number."""

    section = "frozen"
    k: float = 1.0

    def run(self, params, trajectory, *, vehicle_rates=None):
        n = trajectory.n
        z = np.zeros((n, 3))
        f = np.tile([0.0, 0.0, -9.80665], (n, 1))
        return cueing.CueingResult(trajectory.t, np.zeros((n, 6)), z, z, np.zeros((n, 2)), f, z)

    def stream(self, params, dt, initial_attitude=(0.0, 0.0, 0.0)):
        return None

    def channel_polynomials(self, params):
        return {"frozen.k": ("translational", np.array([1.0, self.k]))}

    def space_dims(self, params):
        return [("frozen.k", 0.5, 2.0)]


@pytest.fixture
def registered(monkeypatch):
    mod = types.ModuleType("washout.families._frozen_test")
    _Frozen.__module__ = mod.__name__
    mod._Frozen = _Frozen
    mod.PRESETS = {"frozen": lambda: WashoutParams(name="frozen", family=_Frozen(2.0))}
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    monkeypatch.setattr(families, "MODULES", ("_frozen_test",))
    families._modules.cache_clear()
    yield
    families._modules.cache_clear()


def test_family_section_round_trips_through_toml(registered, tmp_path):
    p = preset("frozen")
    path = tmp_path / "f.toml"
    p.to_toml(path)
    assert "[frozen]" in path.read_text()
    q = load_params(path)
    assert q.family == _Frozen(2.0)


def test_unknown_family_key_is_named(registered):
    with pytest.raises(ParameterError, match=r"bogus.*\[frozen\]"):
        WashoutParams.from_dict({"frozen": {"bogus": 1}})


def test_dispatch_to_the_family(registered):
    tr = scenario("step")
    res = cueing.run(preset("frozen"), tr)
    assert np.all(res.pose == 0)
    # the classical washout moves on the same input, so the dispatch is what made it zero
    assert np.abs(cueing.run(preset("utias"), tr).pose).max() > 1e-3
    names = [c.name for c in check_params(preset("frozen")).channels]
    assert names == ["frozen.k"]
    unstable = WashoutParams(family=_Frozen(-1.0))  # s - 1: root at +1
    assert not check_params(unstable).stable
    space = ParameterSpace.default(preset("frozen"))
    assert space.names == ["frozen.k"]
    assert space.to_params([1.5]).family.k == 1.5


@pytest.mark.parametrize("name", ["adaptive", "optimal", "nonlinear"])
def test_family_streams_apply_the_soft_limit_as_their_batch(name):
    """The families' streaming input (cueing._ScaledInput) has the soft limit its batch
    (cueing.scale_forces) has: a strong surge with soft_limit set, stream against batch."""
    import dataclasses

    import numpy as np

    from washout import cueing
    from washout.params import preset
    from washout.scenarios import scenario

    p = dataclasses.replace(preset(name), soft_limit=(1.0, 1.0, 1.0))
    tr = scenario("braking", rate=50.0)
    batch = cueing.run(p, tr)
    s = cueing.stream(p, tr.dt, tr.initial_attitude)
    pose = np.array([s.step(f, w).pose for f, w in zip(tr.specific_force,
                                                        tr.angular_velocity, strict=True)])
    np.testing.assert_allclose(pose, batch.pose, atol=1e-9)
    plain = cueing.run(dataclasses.replace(p, soft_limit=(np.inf,) * 3), tr)
    assert np.abs(plain.pose - batch.pose).max() > 1e-3  # the soft limit matters here


def test_report_tunes_every_family_row(tmp_path, monkeypatch):
    """The report's adaptive-, optimal- and nonlinear-tuned rows: tuned from their preset by
    the same tuning, evaluated beside the preset (a tiny budget: the wiring, not the result)."""
    from washout import report as rp
    from washout.families import _shared

    monkeypatch.setattr(_shared, "WARM_RUNS", 10**9)   # 100-sample runs: no numba compile

    rows = [r for r in rp.ROWS if r.preset in ("adaptive", "optimal", "nonlinear")]
    assert [r.name for r in rows] == ["adaptive", "adaptive-tuned", "optimal", "optimal-tuned",
                                      "nonlinear", "nonlinear-tuned"]
    rep = rp.build_report(tmp_path, rows=rows, budget=6, seeds=1, workers=1, figures=False,
                          training=[scenario("step", rate=10.0)],
                          out_of_sample=[scenario("braking", rate=10.0)])
    got = {r["name"]: r for r in rep.table["rows"]}
    assert list(got) == [r.name for r in rows]
    for name in ("adaptive", "optimal", "nonlinear"):
        tuned = got[f"{name}-tuned"]
        assert tuned["tuned"] and tuned["preset"] == name
        assert tuned["training_fitness"]["start"] == pytest.approx(
            got[name]["scenarios"]["step"]["fitness"], rel=1e-9)
        assert (tmp_path / f"{name}-tuned.toml").exists()
        assert set(tuned["scenarios"]) == {"step", "braking"}
        assert tuned["budget"] == 2  # a third of the report's budget of 6
