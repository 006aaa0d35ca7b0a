"""Parameters of the cueing algorithm: frozen, validated dataclasses, presets and TOML files.

The structure is the classical washout of Reid & Nahon (UTIAS report 296, 1985) with the paper's
extensions (Kong et al., Section 3): a third-order translational high-pass, a second-order
rotational high-pass and a fuzzy gain on low-amplitude accelerations.

:class:`ParameterSpace` (of :class:`Dimension` entries) maps a flat vector to a parameter set
and back, with bounds: the optimizer's view of these dataclasses (:mod:`washout.tuning`).

Validation here checks form (shapes, finite numbers, orders, positive limits), not stability:
an unstable set is a valid object so that ``washout check`` can report on it; see
:mod:`washout.stability`.

TOML layout (every section optional, unknown keys rejected by name)::

    name = "mine"
    [scaling]
    force_gain = [0.6, 0.6, 0.5]        # fx fy fz (dynamic part, gravity removed)
    force_limit = [inf, inf, inf]       # m/s^2, clip after scaling
    soft_limit = [inf, inf, inf]        # m/s^2, cubic soft limit (washout.scaling); inf: off
    rate_gain = [0.6, 0.6, 0.6]         # wx wy wz
    rate_limit = [inf, inf, inf]        # rad/s
    [translational]
    order = 3                           # 2 or 3
    omega_n = [2.5, 4.0, 4.0]           # rad/s
    zeta = [1.0, 1.0, 1.0]
    omega_b = [0.5, 0.5, 0.5]           # rad/s, third-order pole (0 cancels it: second order)
    [tilt]
    enabled = true
    omega_n = [5.0, 8.0]                # x (-> pitch), y (-> roll), rad/s
    zeta = [1.0, 1.0]
    rate_limit = 0.05236                # rad/s (or rate_limit_deg = 3.0)
    accel_limit = 1.7453                # rad/s^2 (or accel_limit_deg = 100.0); inf or absent: off
    [rotational]
    order = 1                           # 1 or 2
    omega_n = [1.0, 1.0, 1.0]           # rad/s (omega_b of the first-order filter)
    zeta = [1.0, 1.0, 1.0]              # used by the second-order filter
    [fuzzy]                             # absent: no fuzzy gain
    threshold = 1.5
    k_max = 2.0
    ...
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import tomli_w

from washout._io import atomic_write_text, read_toml
from washout._validate import number, numbers, printable, show
from washout.errors import ParameterError
from washout.fuzzy import FuzzyParams

INF = math.inf

# Upper bounds (README, "Limits"): beyond them the motion is not finite in double precision, or
# not a washout any more. They leave room far above the tuning space (gains 0.3-1.2).
#: Largest scaling gain: ten times the vehicle's specific force or rate. A gain of 1e300 gives
#: platform excursions of 1e305 m and a fitness of NaN.
MAX_GAIN = 10.0
#: Largest |omega_n| or |omega_b| of a filter, rad/s (1.6 kHz): over a hundred times the
#: fastest cue (cues live at 0.1-10 Hz).
MAX_FREQUENCY = 1e4
#: Largest |zeta|: a damping ratio of 100 already puts one pole 4e4 times slower than omega_n.
MAX_DAMPING = 100.0

_WHY_GAIN = " (a gain above 10 asks the platform for ten times the vehicle's motion)"
_WHY_FREQ = " rad/s (cues live at 0.1-10 Hz; 1e4 rad/s is 1.6 kHz)"
_WHY_ZETA = " (a damping ratio beyond 100 is not a washout filter)"


def _filter_vec(value, n: int, name: str) -> tuple:
    why, top = ((_WHY_ZETA, MAX_DAMPING) if name.endswith("zeta")
                else (_WHY_FREQ, MAX_FREQUENCY))
    return numbers(value, name, n=n, maximum=top, why=why)


#: omega_b (rad/s) given to axes without one when the translational order is raised to 3:
#: the improved preset's value, a factor 5-8 below Table 1's omega_n.
DEFAULT_OMEGA_B = 0.5


def _vec(value, n: int, name: str, **kwargs) -> tuple:
    """``n`` finite numbers (``allow_inf=True``: +inf too, meaning "no limit")."""
    return numbers(value, name, n=n, **kwargs)


@dataclass(frozen=True)
class TranslationalParams:
    """Translational high-pass per axis x, y, z.

    order 2: ``s^2 / (s^2 + 2 zeta omega_n s + omega_n^2)`` (paper eq. 1, Reid & Nahon);
    order 3: the same times ``s / (s + omega_b)`` (paper Section 3). An axis with
    ``omega_b == 0`` exactly has the extra zero and pole cancel: it is second order.
    """

    order: int = 2
    omega_n: tuple[float, float, float] = (2.5, 4.0, 4.0)
    zeta: tuple[float, float, float] = (1.0, 1.0, 1.0)
    omega_b: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        _order(self.order, (2, 3), "translational.order")
        for name in ("omega_n", "zeta", "omega_b"):
            object.__setattr__(self, name,
                               _filter_vec(getattr(self, name), 3, f"translational.{name}"))


@dataclass(frozen=True)
class TiltParams:
    """Tilt coordination: second-order low-pass of fx, fy, then asin, then a rate limit and,
    optionally, an acceleration limit.

    ``omega_n`` and ``zeta`` are for (x -> pitch, y -> roll). The rate limit defaults to
    3 deg/s, below the rotation-perception threshold (parameters.md, "Tilt-rate limit").
    ``accel_limit`` (rad/s^2) bounds the tilt's angular acceleration as well (the second-order
    limiter of :func:`washout.cueing.rate_limit`); ``None`` or ``inf`` (the default, and a
    TOML file without the key) is off: the rate limit alone, as Table 1's presets publish it.
    """

    enabled: bool = True
    omega_n: tuple[float, float] = (5.0, 8.0)
    zeta: tuple[float, float] = (1.0, 1.0)
    rate_limit: float = math.radians(3.0)
    accel_limit: float | None = INF

    def __post_init__(self):
        if not isinstance(self.enabled, bool | np.bool_):
            raise ParameterError(f"tilt.enabled: expected true or false, got {show(self.enabled)}")
        object.__setattr__(self, "enabled", bool(self.enabled))
        for name in ("omega_n", "zeta"):
            object.__setattr__(self, name, _filter_vec(getattr(self, name), 2, f"tilt.{name}"))
        r = _number(self.rate_limit, "tilt.rate_limit")
        if not r > 0:
            raise ParameterError(
                f"tilt.rate_limit: expected a rate > 0, got {show(self.rate_limit)}")
        object.__setattr__(self, "rate_limit", r)
        a = INF if self.accel_limit is None else number(self.accel_limit, "tilt.accel_limit",
                                                         allow_inf=True)
        if not a > 0:
            raise ParameterError(f"tilt.accel_limit: expected an acceleration > 0 rad/s^2 "
                                 f"(inf or absent: off), got {show(self.accel_limit)}")
        object.__setattr__(self, "accel_limit", a)


@dataclass(frozen=True)
class RotationalParams:
    """Rotational high-pass per axis roll, pitch, yaw, acting on Euler-angle rates.

    order 1: ``s / (s + omega_n)`` (paper eq. 2, omega_n is the paper's omega_b);
    order 2: ``s^2 / (s^2 + 2 zeta omega_n s + omega_n^2)`` (paper Section 3).
    """

    order: int = 1
    omega_n: tuple[float, float, float] = (1.0, 1.0, 1.0)
    zeta: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self):
        _order(self.order, (1, 2), "rotational.order")
        for name in ("omega_n", "zeta"):
            object.__setattr__(self, name,
                               _filter_vec(getattr(self, name), 3, f"rotational.{name}"))


class CueingFamily:
    """Base of the parameter section of a cueing family other than the classical washout.

    Subclasses (in :mod:`washout.families`) are frozen dataclasses validated in
    ``__post_init__`` and set ``section`` to their TOML section name. They are stored in
    :attr:`WashoutParams.family` and give the pipeline the family's algorithm:

    - ``run(params, trajectory, *, vehicle_rates=None) -> washout.cueing.CueingResult``, batch;
    - ``stream(params, dt, initial_attitude=(0, 0, 0))`` -> an object whose ``step(f, w)``
      returns a :class:`washout.cueing.CueStep` (the streaming twin, equal to ``run``);
    - ``channel_polynomials(params) -> {name: (group, coeffs)}``: characteristic polynomials
      that ``washout check`` and the Hurwitz constraints test (group one of ``translational``,
      ``tilt``, ``rotational``); the default adds none;
    - ``space_dims(params) -> list of (path, low, high)``: the default tuning space (paths
      ``SECTION.key`` or ``SECTION.key.axis`` as :class:`~washout.params.ParameterSpace` reads
      them, ``scaling.*`` etc. allowed too).
    """

    section: ClassVar[str] = ""
    #: Whether the classical channels (scaling, filters, tilt) are part of this family, so
    #: that their Hurwitz channels and tuning dimensions apply.
    uses_classical: ClassVar[bool] = False

    def to_dict(self) -> dict[str, Any]:
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "parameters"):
        data = {k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items()}
        _reject_unknown(data, {f.name for f in dataclasses.fields(cls)}, source,
                        f"[{cls.section}]")
        try:
            return cls(**data)
        except TypeError as exc:
            raise ParameterError(f"{source}: [{cls.section}]: {exc}") from None

    def channel_polynomials(self, params) -> dict[str, tuple[str, np.ndarray]]:
        return {}

    def space_dims(self, params) -> list[tuple[str, float, float]]:
        return []


@dataclass(frozen=True)
class WashoutParams:
    """All parameters of one cueing algorithm (classical or improved washout).

    Change one with :func:`dataclasses.replace`, e.g.
    ``replace(p, tilt=replace(p.tilt, rate_limit=math.radians(5)))``.
    """

    name: str = "custom"
    force_gain: tuple[float, float, float] = (1.0, 1.0, 1.0)
    force_limit: tuple[float, float, float] = (INF, INF, INF)
    #: Cubic soft limit per axis after the gain (:mod:`washout.scaling`); inf: off.
    soft_limit: tuple[float, float, float] = (INF, INF, INF)
    rate_gain: tuple[float, float, float] = (1.0, 1.0, 1.0)
    rate_limit: tuple[float, float, float] = (INF, INF, INF)
    translational: TranslationalParams = field(default_factory=TranslationalParams)
    tilt: TiltParams = field(default_factory=TiltParams)
    rotational: RotationalParams = field(default_factory=RotationalParams)
    fuzzy: FuzzyParams | None = None
    #: Another cueing family's section (:mod:`washout.families`); None: classical washout.
    family: CueingFamily | None = None

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise ParameterError(f"name: expected a text, got {show(self.name)}")
        object.__setattr__(self, "name", printable(self.name, 100))
        for key in ("force_gain", "rate_gain"):
            object.__setattr__(self, key, _vec(getattr(self, key), 3, f"scaling.{key}",
                                               nonneg=True, maximum=MAX_GAIN, why=_WHY_GAIN))
        for key in ("force_limit", "rate_limit", "soft_limit"):  # inf: no limit
            object.__setattr__(self, key, _vec(getattr(self, key), 3, f"scaling.{key}",
                                               positive=True, allow_inf=True))
        for name, cls in (("translational", TranslationalParams), ("tilt", TiltParams),
                          ("rotational", RotationalParams)):
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(f"{name}: expected {cls.__name__}")
        if self.fuzzy is not None and not isinstance(self.fuzzy, FuzzyParams):
            raise ParameterError("fuzzy: expected FuzzyParams or None")
        if self.family is not None and not isinstance(self.family, CueingFamily):
            raise ParameterError("family: expected a CueingFamily section or None")

    # -- conversions -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A plain nested dict in the TOML layout of the module docstring."""
        d: dict[str, Any] = {
            "name": self.name,
            "scaling": {
                "force_gain": list(self.force_gain),
                "force_limit": list(self.force_limit),
                "rate_gain": list(self.rate_gain),
                "rate_limit": list(self.rate_limit),
            },
            "translational": {
                "order": self.translational.order,
                "omega_n": list(self.translational.omega_n),
                "zeta": list(self.translational.zeta),
                "omega_b": list(self.translational.omega_b),
            },
            "tilt": {
                "enabled": self.tilt.enabled,
                "omega_n": list(self.tilt.omega_n),
                "zeta": list(self.tilt.zeta),
                "rate_limit": self.tilt.rate_limit,
                "accel_limit": self.tilt.accel_limit,  # inf: off (TOML reads inf)
            },
            "rotational": {
                "order": self.rotational.order,
                "omega_n": list(self.rotational.omega_n),
                "zeta": list(self.rotational.zeta),
            },
        }
        if any(math.isfinite(v) for v in self.soft_limit):  # soft limit: written only when set
            d["scaling"]["soft_limit"] = list(self.soft_limit)
        if self.fuzzy is not None:
            d["fuzzy"] = {
                k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self.fuzzy).items()
            }
        if self.family is not None:
            d[self.family.section] = self.family.to_dict()
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "parameters") -> WashoutParams:
        """Build from the TOML layout; unknown sections or keys raise ParameterError by name."""
        from washout.families import sections  # the families import this module

        data = dict(data)
        families = sections()
        top = {"name", "scaling", "translational", "tilt", "rotational", "fuzzy", *families}
        _reject_unknown(data, top, source, "top level")
        kwargs: dict[str, Any] = {}
        given = [k for k in families if k in data]
        if len(given) > 1:
            raise ParameterError(f"{source}: expected at most one cueing family section, "
                                 f"got {', '.join(given)}")
        if given:
            kwargs["family"] = families[given[0]].from_dict(
                _section(data, given[0], source), source=source)
        if "name" in data:
            kwargs["name"] = data["name"]
        scaling = _section(data, "scaling", source)
        _reject_unknown(scaling, {"force_gain", "force_limit", "rate_gain", "rate_limit",
                                  "soft_limit"},
                        source, "[scaling]")
        kwargs.update(scaling)
        for key, sub in (("translational", TranslationalParams),
                         ("rotational", RotationalParams)):
            sec = _section(data, key, source)
            _reject_unknown(sec, {f.name for f in dataclasses.fields(sub)}, source, f"[{key}]")
            kwargs[key] = sub(**sec)
        tilt = _section(data, "tilt", source)
        _reject_unknown(tilt, {"enabled", "omega_n", "zeta", "rate_limit", "rate_limit_deg",
                               "accel_limit", "accel_limit_deg"},
                        source, "[tilt]")
        for key in ("rate_limit", "accel_limit"):  # the _deg spelling: degrees, converted
            if f"{key}_deg" in tilt:
                if key in tilt:
                    raise ParameterError(f"{source}: [tilt] has both {key} and {key}_deg")
                tilt[key] = math.radians(_number(tilt.pop(f"{key}_deg"), f"tilt.{key}_deg"))
        kwargs["tilt"] = TiltParams(**tilt)
        if "fuzzy" in data:
            fz = _section(data, "fuzzy", source)
            _reject_unknown(fz, {f.name for f in dataclasses.fields(FuzzyParams)}, source,
                            "[fuzzy]")
            fz = {k: (tuple(v) if isinstance(v, list) else v) for k, v in fz.items()}
            try:
                kwargs["fuzzy"] = FuzzyParams(**fz)
            except (TypeError, ValueError) as exc:
                raise ParameterError(f"{source}: [fuzzy]: {exc}") from None
        try:
            return cls(**kwargs)
        except TypeError as exc:
            raise ParameterError(f"{source}: {exc}") from None

    def to_toml(self, path: str | Path) -> None:
        """Write as TOML. The file is written whole to a temporary name, then renamed."""
        atomic_write_text(path, self.to_toml_string())

    def to_toml_string(self) -> str:
        return tomli_w.dumps(self.to_dict())

    @classmethod
    def from_toml(cls, path: str | Path) -> WashoutParams:
        path = Path(path)
        data = read_toml(path, error=ParameterError, what="parameter file")
        if not set(data) - {"name"}:  # an empty (or truncated) file is not the defaults
            raise ParameterError(
                f"{path}: no parameters in the file (expected sections such as [scaling], "
                "[translational], [tilt], [rotational], or a family's, e.g. [optimal])")
        data.setdefault("name", path.stem)
        try:
            return cls.from_dict(data, source=str(path))
        except ParameterError as exc:
            msg = str(exc)
            raise ParameterError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None

    def with_fuzzy(self, on: bool) -> WashoutParams:
        """A copy with the fuzzy gain switched on (default FuzzyParams if none) or off."""
        if not on:
            return dataclasses.replace(self, fuzzy=None)
        return dataclasses.replace(self, fuzzy=self.fuzzy or FuzzyParams())

    def with_orders(self, translational: int | None = None,
                    rotational: int | None = None) -> WashoutParams:
        """A copy with other filter orders, keeping the other filter values."""
        p = self
        if translational is not None:
            tp = p.translational
            omega_b = tp.omega_b
            if translational == 3 and tp.order == 2:
                # omega_b = 0 would cancel the extra pole (still second order): give the axes
                # without one the improved preset's 0.5 rad/s
                omega_b = tuple(b if b != 0 else DEFAULT_OMEGA_B for b in omega_b)
            p = dataclasses.replace(p, translational=dataclasses.replace(
                tp, order=translational, omega_b=omega_b))
        if rotational is not None:
            p = dataclasses.replace(p, rotational=dataclasses.replace(
                p.rotational, order=rotational))
        return p


def _order(value, allowed, name):
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value not in allowed:
        raise ParameterError(
            f"{name}: expected {' or '.join(map(str, allowed))}, got {show(value)}")


def _number(v, name):
    if isinstance(v, bool | str | bytes):
        raise ParameterError(f"{name}: expected a number, got {show(v)}")
    try:
        v = float(v)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name}: expected a number, got {show(v)}") from None
    if math.isnan(v):
        raise ParameterError(f"{name}: expected a number, got nan")
    return v


def _section(data: dict, key: str, source: str) -> dict:
    sec = data.get(key, {})
    if not isinstance(sec, dict):
        raise ParameterError(f"{source}: [{key}] must be a table, got {show(sec)}")
    return dict(sec)


def _reject_unknown(d: dict, allowed: set[str], source: str, where: str) -> None:
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise ParameterError(
            f"{source}: unknown key {printable(unknown[0], 60)!r} in {where} (expected one of: "
            f"{', '.join(sorted(allowed))})"
        )


# -- presets --------------------------------------------------------------------------------

def _table1() -> WashoutParams:
    """Classical washout with the paper's Table 1 exactly ("commonly used", from the UTIAS
    simulator, Nahon & Reid 1990, J. Guidance 13:356-362; Kong et al. Table 1, parameters.md):
    translational high-pass order 2, omega_n 2.5 (x) / 4.0 (y, z) rad/s, zeta 1; tilt low-pass
    omega_n 5.0 (x) / 8.0 (y) rad/s, zeta 1; first-order rotational high-pass 1.0 rad/s.

    Table 1 gives filters only: scaling is unity and there is **no tilt-rate limit**
    (``rate_limit = inf``), unlike :func:`_utias`."""
    return WashoutParams(
        name="table1",
        translational=TranslationalParams(order=2, omega_n=(2.5, 4.0, 4.0), zeta=(1.0, 1.0, 1.0)),
        tilt=TiltParams(omega_n=(5.0, 8.0), zeta=(1.0, 1.0), rate_limit=INF),
        rotational=RotationalParams(order=1, omega_n=(1.0, 1.0, 1.0)),
    )


def _utias() -> WashoutParams:
    """The paper's Table 1 (:func:`_table1`) **plus a 3 deg/s tilt-rate limit**, which the table
    does not have: our addition, the usual choice below the rotation-perception threshold
    (parameters.md, "Tilt-rate limit"; Reid & Nahon 1985). It changes the result a lot: on the
    ``paper`` scenario it lowers the surge correlation from 0.96 to 0.40 (``washout report``
    compares both). Scaling is unity."""
    return dataclasses.replace(_table1(), name="utias",
                               tilt=TiltParams(omega_n=(5.0, 8.0), zeta=(1.0, 1.0),
                                               rate_limit=math.radians(3.0)))


def _simona() -> WashoutParams:
    """TU Delft SIMONA-style classical washout (a published parameter file, Gouverneur 2003 /
    Stroosma 2006; values from parameters.md): gains 0.6/0.6/0.5 and 0.6, translational HP
    omega_n 0.8/1.0/1.0 with an extra first-order 0/0/0.2 rad/s (so x and y are second order),
    tilt LP 2.0 rad/s, rate 3 deg/s, second-order rotational HP 1.0/0.8/1.0 rad/s, zeta 1."""
    return WashoutParams(
        name="simona",
        force_gain=(0.6, 0.6, 0.5),
        rate_gain=(0.6, 0.6, 0.6),
        translational=TranslationalParams(order=3, omega_n=(0.8, 1.0, 1.0), zeta=(1.0, 1.0, 1.0),
                                          omega_b=(0.0, 0.0, 0.2)),
        tilt=TiltParams(omega_n=(2.0, 2.0), zeta=(1.0, 1.0), rate_limit=math.radians(3.0)),
        rotational=RotationalParams(order=2, omega_n=(1.0, 0.8, 1.0), zeta=(1.0, 1.0, 1.0)),
    )


#: Tilt acceleration limit of the ``improved`` preset, rad/s^2 (100 deg/s^2); ours, the paper
#: has none. With the 3 deg/s rate limit alone, every start or reversal of the tilt is a rate
#: step of r or 2 r in one sample: 300 or 600 deg/s^2 at 100 Hz, 1 or 2 times the ``research``
#: platform's 300 deg/s^2 (parameters.md, "Platforms": the vestibular-lab Moog rig, *check*),
#: growing with the sample rate (docs/benchmarks-pipeline.md). 100 deg/s^2 is a third of that
#: capacity (an eighth of ``diy``'s 800), leaving two thirds to the rotational channel, and it
#: reaches the full 3 deg/s in 0.03 s, under a third of the semicircular canals' short time
#: constant Ts = 0.1 s (Young-Oman canal model as used by Reid & Nahon 1985, parameters.md,
#: "Vestibular models"): the canals see the ramp almost as the step it replaces. Its cost in
#: fitness, and that of lower values: docs/benchmarks-pipeline.md, the st5 section.
IMPROVED_TILT_ACCEL = math.radians(100.0)


def _improved() -> WashoutParams:
    """The paper's improved structure (Section 3): third-order translational HP, second-order
    rotational HP, second-order tilt LP and the fuzzy gain. The paper publishes no values for it;
    these starting values are ours: Table 1's omega_n and zeta, omega_b = 0.5 rad/s (a pole a
    factor 5-8 below omega_n, so it shapes only the return to neutral), rotational omega_n 1.0
    rad/s with zeta 1, the default :class:`~washout.fuzzy.FuzzyParams`, and a tilt
    acceleration limit of :data:`IMPROVED_TILT_ACCEL` (100 deg/s^2, see there). ``washout
    optimize`` tunes them."""
    return WashoutParams(
        name="improved",
        translational=TranslationalParams(order=3, omega_n=(2.5, 4.0, 4.0), zeta=(1.0, 1.0, 1.0),
                                          omega_b=(DEFAULT_OMEGA_B,) * 3),
        tilt=TiltParams(omega_n=(5.0, 8.0), zeta=(1.0, 1.0), rate_limit=math.radians(3.0),
                        accel_limit=IMPROVED_TILT_ACCEL),
        rotational=RotationalParams(order=2, omega_n=(1.0, 1.0, 1.0), zeta=(1.0, 1.0, 1.0)),
        fuzzy=FuzzyParams(),
    )


PRESETS = {"table1": _table1, "utias": _utias, "simona": _simona, "improved": _improved}


def all_presets() -> dict:
    """``{name: factory}`` of the classical presets and those of :mod:`washout.families`."""
    from washout.families import presets  # the families import this module

    return {**PRESETS, **presets()}


def preset(name: str) -> WashoutParams:
    """A built-in parameter set by name: ``table1``, ``utias``, ``simona``, ``improved`` or a
    family's."""
    known = all_presets()
    try:
        return known[name]()
    except KeyError:
        raise ParameterError(
            f"unknown parameter preset {name!r} (expected one of: {', '.join(known)})"
        ) from None


def load_params(spec: str | Path) -> WashoutParams:
    """A preset name or the path of a TOML file."""
    s = str(spec)
    if not s.strip():  # (Path("") is the current folder)
        raise ParameterError("parameters: expected a preset name or a .toml file, got an empty "
                             "string")
    if s in all_presets():
        return preset(s)
    path = Path(s)
    if path.suffix.lower() == ".toml" or path.exists():
        if not path.exists():
            raise ParameterError(f"parameter file not found: {path}")
        return WashoutParams.from_toml(path)
    raise ParameterError(
        f"unknown parameter preset or file {s!r} (presets: {', '.join(all_presets())}; "
        "or a .toml file)"
    )


# -- parameter space -------------------------------------------------------------------------

_ROT_AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class Dimension:
    """One tuned parameter: a dotted path into the TOML layout of WashoutParams, and bounds.

    ``log``: the optimizer searches ``log10`` of the value (bounds ``0 < low < high``), for
    weights spanning decades.
    """

    path: str
    low: float
    high: float
    log: bool = False

    def __post_init__(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ParameterError(f"{self.path}: expected finite bounds low < high, "
                                 f"got [{self.low}, {self.high}]")
        if self.log and not self.low > 0:
            raise ParameterError(f"{self.path}: expected low > 0 on a log scale, "
                                 f"got {self.low}")


def _index(section: str, key: str, axis: str | None) -> int | None:
    if axis is None:
        return None
    names = _ROT_AXES if (section == "rotational" or key == "rate_gain") else ("x", "y", "z")
    if axis not in names:
        raise ParameterError(f"unknown axis {axis!r} for {section}.{key} (expected {names})")
    return names.index(axis)


@dataclass(frozen=True)
class ParameterSpace:
    """Maps a flat vector to :class:`WashoutParams` and back, with bounds, for the optimizer.

    Paths are ``section.key[.axis]`` into the TOML layout: e.g. ``translational.omega_n.x``,
    ``rotational.zeta.yaw``, ``scaling.force_gain.z``, ``tilt.rate_limit``, ``fuzzy.k_max``.
    Everything not named stays as in ``base``.
    """

    base: WashoutParams
    dims: tuple[Dimension, ...]

    def __post_init__(self):
        object.__setattr__(self, "dims", tuple(self.dims))
        names = [d.path for d in self.dims]
        if len(set(names)) != len(names):
            raise ParameterError("parameter space: a path is listed twice")
        self.to_params(self.clip(self.from_params(self.base)))  # every path must resolve

    @property
    def names(self) -> list[str]:
        return [d.path for d in self.dims]

    @property
    def bounds(self) -> np.ndarray:
        """(d, 2) array of (low, high) of the vector (``log10`` of them for log dimensions)."""
        b = np.array([(d.low, d.high) for d in self.dims], dtype=float)
        lg = self._log
        b[lg] = np.log10(b[lg])
        return b

    @property
    def _log(self) -> np.ndarray:
        return np.array([d.log for d in self.dims], dtype=bool)

    def clip(self, x) -> np.ndarray:
        b = self.bounds
        return np.clip(np.asarray(x, dtype=float), b[:, 0], b[:, 1])

    @functools.cached_property
    def _plan(self) -> tuple:
        """What :meth:`to_params` writes where, resolved once: the base's TOML dict, the
        ``(section, key, index)`` of each dimension, the keys whose lists it writes into, and
        the log mask (or None)."""
        base = self.base.to_dict()
        slots = []
        for dim in self.dims:
            section, key, axis = _split(dim.path)
            if key not in base.get(section, {}):
                raise ParameterError(f"parameter space: {dim.path} is not a parameter of "
                                     f"{self.base.name}")
            slots.append((section, key, _index(section, key, axis)))
        lists = sorted({(s, k) for s, k, i in slots if i is not None})
        lg = self._log
        return base, slots, lists, (lg if lg.any() else None)

    def to_params(self, x) -> WashoutParams:
        x = np.asarray(x, dtype=float)
        if x.shape != (len(self.dims),):
            raise ParameterError(f"parameter vector: expected shape ({len(self.dims)},), "
                                 f"got {x.shape}")
        base, slots, lists, lg = self._plan
        if lg is not None:
            x = np.where(lg, 10.0 ** x, x)
        # the base's dict, copied as deep as the vector writes (sections and their lists)
        d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
        for section, key in lists:
            d[section][key] = list(d[section][key])
        for (section, key, i), v in zip(slots, x.tolist(), strict=True):
            if i is None:
                d[section][key] = v
            else:
                d[section][key][i] = v
        return WashoutParams.from_dict(d, source="parameter vector")

    def from_params(self, p: WashoutParams) -> np.ndarray:
        d = p.to_dict()
        out = []
        for dim in self.dims:
            section, key, axis = _split(dim.path)
            try:
                v = d[section][key]
            except KeyError:
                raise ParameterError(f"parameter space: {dim.path} is not a parameter of "
                                     f"{p.name}") from None
            i = _index(section, key, axis)
            v = float(v if i is None else v[i])
            out.append(math.log10(max(v, 1e-300)) if dim.log else v)
        return np.array(out)

    @classmethod
    def default(cls, base: WashoutParams) -> ParameterSpace:
        """The documented default bounds for tuning ``base`` (its orders decide what is tuned).

        ============================  ===============  ======================================
        parameter                     bounds           why
        ============================  ===============  ======================================
        scaling.force_gain x y z      0.3 - 1.2        below 0.3 cues fade; above 1 overdrive
        scaling.rate_gain r p y       0.3 - 1.2
        translational.omega_n x y z   0.5 - 8 rad/s    Table 1's 2.5 / 4 inside
        translational.zeta x y z      0.5 - 2
        translational.omega_b x y z   0 - 3 rad/s      order 3 only; 0 is second order
        tilt.omega_n x y              0.5 - 10 rad/s   Table 1's 5 / 8 inside
        tilt.zeta x y                 0.5 - 2
        tilt.rate_limit               1 - 5 deg/s      3 deg/s default; up to 5 in driving
        tilt.accel_limit              10 - 300         deg/s^2: 3 deg/s in 0.3 s to the
                                                       research platform's 300 deg/s^2 (a
                                                       base without one starts at 300)
        rotational.omega_n r p y      0.2 - 5 rad/s    order 1; 0.01 - 5 for order 2
        rotational.zeta r p y         0.5 - 12         order 2 only: the first-order s/(s+a)
                                                       is reached as s^2/((s+a)(s+b)) with a
                                                       slow pole b = 0.0017 a at zeta 12
        fuzzy.k_max                   1 - 2            fuzzy on only (monotone gain bound)
        scaling.soft_limit x y z      0.5 - 20 m/s^2   axes whose soft limit is set only
        ============================  ===============  ======================================

        All of these give Hurwitz-stable channels (omega and zeta > 0), so S.t.1-3 hold by
        construction here; they bind in spaces that allow zeta or omega to reach zero or below.
        """
        fam = base.family
        if fam is not None and not fam.uses_classical:
            return cls(base, tuple(Dimension(*d) for d in fam.space_dims(base)))
        dims = []
        for ax in "xyz":
            dims.append(Dimension(f"scaling.force_gain.{ax}", 0.3, 1.2))
        for ax in _ROT_AXES:
            dims.append(Dimension(f"scaling.rate_gain.{ax}", 0.3, 1.2))
        for ax in "xyz":
            dims.append(Dimension(f"translational.omega_n.{ax}", 0.5, 8.0))
            dims.append(Dimension(f"translational.zeta.{ax}", 0.5, 2.0))
            if base.translational.order == 3:
                dims.append(Dimension(f"translational.omega_b.{ax}", 0.0, 3.0))
        if base.tilt.enabled:
            for ax in "xy":
                dims.append(Dimension(f"tilt.omega_n.{ax}", 0.5, 10.0))
                dims.append(Dimension(f"tilt.zeta.{ax}", 0.5, 2.0))
            dims.append(Dimension("tilt.rate_limit", math.radians(1.0), math.radians(5.0)))
            dims.append(Dimension("tilt.accel_limit", math.radians(10.0), math.radians(300.0)))
        for ax in _ROT_AXES:
            if base.rotational.order == 2:
                dims.append(Dimension(f"rotational.omega_n.{ax}", 0.01, 5.0))
                dims.append(Dimension(f"rotational.zeta.{ax}", 0.5, 12.0))
            else:
                dims.append(Dimension(f"rotational.omega_n.{ax}", 0.2, 5.0))
        if base.fuzzy is not None:
            dims.append(Dimension("fuzzy.k_max", 1.0, 2.0))
        for i, ax in enumerate("xyz"):  # washout.scaling soft limit, where set
            if math.isfinite(base.soft_limit[i]):
                dims.append(Dimension(f"scaling.soft_limit.{ax}", 0.5, 20.0))
        if fam is not None:
            dims += [Dimension(*d) for d in fam.space_dims(base)]
        return cls(base, tuple(dims))


def _split(path: str) -> tuple[str, str, str | None]:
    parts = path.split(".")
    if len(parts) == 2:
        return parts[0], parts[1], None
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise ParameterError(f"parameter path {path!r}: expected section.key or section.key.axis")
