"""Parameter dataclasses: presets against the published values, TOML round trips, validation."""

import dataclasses
import math

import pytest

from washout.errors import ParameterError
from washout.params import PRESETS, WashoutParams, load_params, preset


def test_utias_is_the_papers_table_1():
    p = preset("utias")
    assert p.translational.order == 2
    assert p.translational.omega_n == (2.5, 4.0, 4.0) and p.translational.zeta == (1, 1, 1)
    assert p.tilt.omega_n == (5.0, 8.0) and p.tilt.zeta == (1.0, 1.0)
    assert p.rotational.order == 1 and p.rotational.omega_n == (1.0, 1.0, 1.0)
    assert p.tilt.rate_limit == pytest.approx(math.radians(3.0))
    assert p.fuzzy is None


def test_simona_is_the_published_file():
    p = preset("simona")
    assert p.force_gain == (0.6, 0.6, 0.5) and p.rate_gain == (0.6, 0.6, 0.6)
    assert p.translational.omega_n == (0.8, 1.0, 1.0)
    assert p.translational.omega_b == (0.0, 0.0, 0.2)
    assert p.tilt.omega_n == (2.0, 2.0)
    assert p.rotational.order == 2 and p.rotational.omega_n == (1.0, 0.8, 1.0)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_toml_round_trip(tmp_path, name):
    p = preset(name)
    f = tmp_path / f"{name}.toml"
    p.to_toml(f)
    assert WashoutParams.from_toml(f) == p
    assert load_params(str(f)) == p


@pytest.mark.parametrize("text, needle", [
    ("[translational]\nomega = [1, 2, 3]\n", "'omega'"),
    ("[bogus]\nx = 1\n", "'bogus'"),
    ("[translational]\norder = 3.0\n", "translational.order"),
    ("[translational]\norder = true\n", "translational.order"),
    ("[rotational]\norder = 3\n", "rotational.order"),
    ("[tilt]\nenabled = \"false\"\n", "tilt.enabled"),
    ("[tilt]\nrate_limit = \"x\"\n", "tilt.rate_limit"),
    ("[tilt]\nrate_limit = -1.0\n", "tilt.rate_limit"),
    ("[translational]\nomega_n = [1, 2]\n", "translational.omega_n"),
    ("[scaling]\nforce_gain = [1, nan, 1]\n", "force_gain"),
    ("[fuzzy]\nk_max = 0.5\n", "k_max"),
    ("this is not toml", "not valid TOML"),
])
def test_bad_files_name_the_problem(tmp_path, text, needle):
    f = tmp_path / "p.toml"
    f.write_text(text)
    with pytest.raises(ParameterError) as info:
        WashoutParams.from_toml(f)
    msg = str(info.value)
    assert needle in msg and "\n" not in msg


def test_unknown_preset_lists_the_presets():
    with pytest.raises(ParameterError, match="utias"):
        load_params("nonsense")


def test_raising_the_translational_order_gives_a_real_third_pole():
    p = preset("utias").with_orders(translational=3)
    assert p.translational.order == 3 and p.translational.omega_b == (0.5, 0.5, 0.5)
    s = preset("simona").with_orders(translational=3)  # already order 3: unchanged
    assert s.translational.omega_b == (0.0, 0.0, 0.2)
    assert preset("improved").with_orders(translational=2).translational.order == 2


def test_fuzzy_switch_and_replace_revalidates():
    assert preset("utias").with_fuzzy(True).fuzzy is not None
    assert preset("improved").with_fuzzy(False).fuzzy is None
    with pytest.raises(ParameterError):
        dataclasses.replace(preset("utias"), force_gain=(1.0, -1.0, 1.0))


def test_written_files_honour_the_umask(tmp_path):
    import os
    import stat

    old = os.umask(0o022)
    try:
        f = tmp_path / "p.toml"
        preset("utias").to_toml(f)
        assert stat.S_IMODE(f.stat().st_mode) == 0o644
    finally:
        os.umask(old)


def test_booleans_are_not_numbers(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[translational]\nomega_n = [true, 2.0, 3.0]\n")
    with pytest.raises(ParameterError, match="omega_n"):
        WashoutParams.from_toml(f)

