"""Geometry of a 6-6 Stewart platform (hexapod): a frozen, validated dataclass, presets, TOML.

Frames and joint layout
-----------------------
The **base frame** has its origin at the centre of the base-joint circle and the axes of the
inertial frame (x forward, y right, z down, :mod:`washout.conventions`). The base joints lie in the
plane z = 0. The **platform frame** has its origin at the centre of the platform-joint circle and
coincides in orientation with the base frame at the neutral pose; at neutral its origin is at
``(0, 0, -neutral_height)`` (z down, so the platform sits *above* the base). A pose ``(x, y, z,
roll, pitch, yaw)`` is the displacement of the platform-frame origin from that neutral point and
the Z-Y-X Euler angles of the platform frame (body -> inertial), so the platform origin is at
``(x, y, z - neutral_height)`` in the base frame; ``z > 0`` moves the platform *down*.

The joints form three pairs 120 deg apart on each circle. Base pairs are centred at 0, 120 and
240 deg (measured from +x towards +y), platform pairs at 60, 180 and 300 deg; each pair's joints
sit ``half_spacing`` either side of the pair's centre. Leg ``i`` joins base joint ``i`` to the
nearest platform joint of the neighbouring pair, which gives the usual triangulated hexapod:

=====  =================  ===================
leg    base angle         platform angle
=====  =================  ===================
0      0 - gb             300 + gp
1      0 + gb             60 - gp
2      120 - gb           60 + gp
3      120 + gb           180 - gp
4      240 - gb           180 + gp
5      240 + gb           300 - gp
=====  =================  ===================

(gb, gp: base and platform half spacings.) The layout is symmetric under y -> -y (mirror in the
x-z plane) and under 120 deg yaw. Every leg has the same horizontal offset at neutral,
``d^2 = Rb^2 + Rp^2 - 2 Rb Rp cos(60 deg - gb - gp)``, so the neutral leg length is
``sqrt(d^2 + h^2)`` (:meth:`StewartPlatform.neutral_leg_length`).

Presets
-------
Stored as commented TOML files in ``washout/data/platforms`` (shipped in the wheel); the comments
carry the derivation. In short:

``research``
    Per-DOF limits of a Moog 6DOF2000E-class base from ``parameters.md`` *(check against the
    datasheet)*: +-0.25 / 0.25 / 0.18 m, +-22 deg; 0.5 / 0.5 / 0.3 m/s, 30 deg/s; 0.6 / 0.6 /
    0.5 g, 300 deg/s^2 (the last from the vestibular-lab Moog rig, same file, *(check)*). The
    geometry is ours (Rb 0.9 m, Rp 0.55 m, half spacings 10 deg, h 0.85 m, stroke 0.40 m, neutral
    at mid-stroke), picked so each excursion is reachable one DOF at a time with 8-30 % to spare
    while combined motion is bound by the strokes. The leg limits (0.36 m/s, 4.5 m/s^2) are the
    smallest round values that deliver every per-DOF capacity one DOF at a time anywhere within
    its excursion.
``diy``
    A small sim-racing hexapod inside the DIY ranges of ``parameters.md`` (Rb 0.6 m, Rp 0.4 m,
    h 0.6 m, stroke 0.20 m), with assumed hobby actuators (0.25 m/s, 5 m/s^2). Excursions are
    about 80 % of the single-DOF reach; the per-DOF velocity and acceleration are derived from
    the actuator limits (the converse of ``research``).

TOML layout (all keys required except ``name``; unknown keys rejected by name)::

    name = "research"
    base_radius = 0.9                  # m
    platform_radius = 0.55             # m
    base_half_spacing_deg = 10.0       # deg (or base_half_spacing = 0.174533 rad)
    platform_half_spacing_deg = 10.0   # deg (or platform_half_spacing in rad)
    neutral_height = 0.85              # m
    leg_min = 0.8376                   # m, joint to joint
    leg_max = 1.2376                   # m
    leg_velocity_max = 0.36            # m/s
    leg_acceleration_max = 4.5         # m/s^2
    excursion = [0.25, 0.25, 0.18, 0.384, 0.384, 0.384]     # m, m, m, rad, rad, rad
    velocity = [0.5, 0.5, 0.3, 0.524, 0.524, 0.524]         # m/s, rad/s
    acceleration = [5.88, 5.88, 4.90, 5.24, 5.24, 5.24]     # m/s^2, rad/s^2
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from washout._io import atomic_write_text, read_toml
from washout._validate import number, numbers, printable, show
from washout.errors import PlatformError

__all__ = [
    "StewartPlatform",
    "PLATFORM_PRESETS",
    "platform_preset",
    "load_platform",
    "BASE_PAIR_CENTRES_DEG",
    "PLATFORM_PAIR_CENTRES_DEG",
]

#: Angles (deg, from +x towards +y) of the centres of the three base-joint pairs.
BASE_PAIR_CENTRES_DEG = (0.0, 120.0, 240.0)
#: Angles (deg) of the centres of the three platform-joint pairs.
PLATFORM_PAIR_CENTRES_DEG = (60.0, 180.0, 300.0)

_SCALARS = (
    "base_radius", "platform_radius", "base_half_spacing", "platform_half_spacing",
    "neutral_height", "leg_min", "leg_max", "leg_velocity_max", "leg_acceleration_max",
)
_VECTORS = ("excursion", "velocity", "acceleration")
_DEG_ALIASES = {"base_half_spacing_deg": "base_half_spacing",
                "platform_half_spacing_deg": "platform_half_spacing"}


# Plausibility limits (README, "Limits"): beyond them the geometry is not a motion platform, and
# squares of the lengths overflow (radii of 1e200 m did).
#: Largest length, m (radii, heights, leg lengths, translational excursion, head offset): ten
#: times the largest hexapods built (a few metres across).
MAX_LENGTH = 100.0
#: Largest velocity (m/s, rad/s) and acceleration (m/s^2, rad/s^2) capacity of a leg or a DOF.
MAX_RATE = 1e3
MAX_ACCELERATION = 1e5
#: Largest condition number of the kinematic Jacobian at neutral (leg rates against the pose's
#: velocity, rotations scaled by the platform radius). The presets have 2.1 and 2.2; a tall,
#: narrow platform (h = 100 Rb) about 250; all legs vertical is singular (1e17) and legs lying
#: flat (neutral_height 1e-9 m) about 1e8. Beyond 1000 a leg-length error is magnified a
#: thousandfold in the pose: the platform cannot hold some direction.
MAX_CONDITION = 1e3
#: Least distance (m) of the neutral leg length from either stroke end: the safety limiter's
#: margin (:data:`washout.platform.limits.DEFAULT_MARGIN`), which needs neutral inside it.
NEUTRAL_CLEARANCE = 0.002
#: Smallest length (m), rate and acceleration capacity: 1 mm, 1 mm/s, 1 mm/s^2 (or mrad). A
#: capacity of 1e-300 made every utilisation overflow to 1e299 percent.
MIN_VALUE = 1e-3

_WHY_LENGTH = " m (a motion platform is a few metres across)"


def _positive(value, name: str, top: float = MAX_LENGTH, why: str = _WHY_LENGTH) -> float:
    v = number(value, name, positive=True, maximum=top, why=why, error=PlatformError)
    if v < MIN_VALUE:
        raise PlatformError(f"{name}: expected at least {MIN_VALUE:g} (1 mm, 1 mm/s, 1 mm/s^2: "
                            f"smaller is no motion platform), got {show(value)}")
    return v


def _six(value, name: str) -> tuple[float, ...]:
    """Six finite numbers > 0, one per DOF (x, y, z, roll, pitch, yaw), bounded."""
    label = f"{name} (x, y, z, roll, pitch, yaw)"
    v = numbers(value, label, n=6, positive=True, error=PlatformError)
    tops = {"excursion": ((MAX_LENGTH, " m"), (math.pi, " rad (half a turn)")),
            "velocity": ((MAX_RATE, ""), (MAX_RATE, "")),
            "acceleration": ((MAX_ACCELERATION, ""), (MAX_ACCELERATION, ""))}[name]
    for i, x in enumerate(v):
        top, unit = tops[i >= 3]
        if x < MIN_VALUE:
            raise PlatformError(f"{label}: expected values of at least {MIN_VALUE:g}, got {x:g} "
                                f"for {('x', 'y', 'z', 'roll', 'pitch', 'yaw')[i]}")
        if x > top:
            raise PlatformError(f"{label}: expected values of at most {top:g}{unit}, got "
                                f"{x:g} for {('x', 'y', 'z', 'roll', 'pitch', 'yaw')[i]}")
    return v


@dataclass(frozen=True)
class StewartPlatform:
    """A 6-6 Stewart platform: joint geometry, actuator limits and per-DOF capacities.

    Parameters
    ----------
    name : str
        Label used in reports and file names.
    base_radius, platform_radius : float
        Radii (m) of the base- and platform-joint circles.
    base_half_spacing, platform_half_spacing : float
        Half the angle (rad) between the two joints of a pair, in ``[0, pi/3)``.
    neutral_height : float
        Vertical distance (m) from the base-joint plane to the platform-joint plane at neutral.
    leg_min, leg_max : float
        Actuator length limits (m), joint centre to joint centre. The neutral leg length must lie
        strictly between them.
    leg_velocity_max, leg_acceleration_max : float
        Actuator speed (m/s) and acceleration (m/s^2) limits.
    excursion : tuple of 6 float
        Per-DOF limits ``|x|, |y|, |z|`` (m) and ``|roll|, |pitch|, |yaw|`` (rad), one DOF at a
        time from neutral (the datasheet figures; combined motion is limited by the strokes).
    velocity, acceleration : tuple of 6 float
        Per-DOF capacities (m/s, rad/s; m/s^2, rad/s^2), one DOF at a time.
    head_offset : tuple of 3 float, optional
        Where the occupant's head (the point the cueing algorithm moves: its poses are of the
        head) sits in the platform frame, relative to the joint-plane centre, m (z down: a head
        1.1 m above the joint plane is ``(0, 0, -1.1)``). Default ``(0, 0, 0)``: the head at the
        joint-plane centre. Optional in TOML files. :func:`~washout.platform.joint_pose`
        converts a head pose to the joint-plane pose the kinematics and limits work in.

    Notes
    -----
    The frames and the joint layout are described in :mod:`washout.platform.geometry`.
    Change one field with :func:`dataclasses.replace`; validation runs again.
    """

    name: str
    base_radius: float
    platform_radius: float
    base_half_spacing: float
    platform_half_spacing: float
    neutral_height: float
    leg_min: float
    leg_max: float
    leg_velocity_max: float
    leg_acceleration_max: float
    excursion: tuple[float, float, float, float, float, float]
    velocity: tuple[float, float, float, float, float, float]
    acceleration: tuple[float, float, float, float, float, float]
    head_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "name", printable(self.name, 100))
        tops = {"leg_velocity_max": (MAX_RATE, " m/s"),
                "leg_acceleration_max": (MAX_ACCELERATION, " m/s^2")}
        for key in _SCALARS:
            if key in ("base_half_spacing", "platform_half_spacing"):
                continue
            object.__setattr__(self, key, _positive(getattr(self, key), key,
                                                    *tops.get(key, (MAX_LENGTH, _WHY_LENGTH))))
        for key in ("base_half_spacing", "platform_half_spacing"):
            raw = getattr(self, key)
            try:
                v = float(raw)
            except (TypeError, ValueError, OverflowError):
                raise PlatformError(f"{key}: expected a number (rad), got {show(raw)}") from None
            if not (math.isfinite(v) and 0.0 <= v < math.pi / 3):
                raise PlatformError(
                    f"{key}: expected an angle in [0, pi/3) rad (pairs must not overlap), "
                    f"got {show(raw)}")
            object.__setattr__(self, key, v)
        for key in _VECTORS:
            object.__setattr__(self, key, _six(getattr(self, key), key))
        object.__setattr__(self, "head_offset", numbers(
            self.head_offset, "head_offset", n=3, maximum=MAX_LENGTH, why=_WHY_LENGTH,
            error=PlatformError))
        if not self.leg_min < self.leg_max:
            raise PlatformError(
                f"leg limits: expected leg_min < leg_max, got leg_min={self.leg_min} m, "
                f"leg_max={self.leg_max} m")
        L0 = self.neutral_leg_length()
        if not self.leg_min + NEUTRAL_CLEARANCE <= L0 <= self.leg_max - NEUTRAL_CLEARANCE:
            raise PlatformError(
                f"neutral leg length {L0:.6g} m (from radii, spacings and neutral_height) must lie "
                f"inside [leg_min, leg_max] = [{self.leg_min}, {self.leg_max}] m, at least "
                f"{NEUTRAL_CLEARANCE * 1e3:g} mm from each end (the safety limiter's margin)")
        c = self.neutral_condition()
        if not c <= MAX_CONDITION:
            raise PlatformError(
                f"the geometry is (near) singular at neutral: the kinematic Jacobian's condition "
                f"number is {c:.3g}, above {MAX_CONDITION:g} (legs all vertical or lying flat, or "
                "joints in a degenerate layout), so some motion cannot be held or commanded; "
                "change the radii, the half spacings or neutral_height")

    # -- geometry --------------------------------------------------------------------------
    def base_joint_angles(self) -> np.ndarray:
        """Angles (rad) of the six base joints, leg order (see the module docstring)."""
        g = self.base_half_spacing
        c = np.radians(BASE_PAIR_CENTRES_DEG)
        return np.array([c[0] - g, c[0] + g, c[1] - g, c[1] + g, c[2] - g, c[2] + g])

    def platform_joint_angles(self) -> np.ndarray:
        """Angles (rad) of the six platform joints in the platform frame, leg order."""
        g = self.platform_half_spacing
        c = np.radians(PLATFORM_PAIR_CENTRES_DEG)
        return np.array([c[2] + g, c[0] - g, c[0] + g, c[1] - g, c[1] + g, c[2] - g])

    def base_joints(self) -> np.ndarray:
        """Base-joint centres ``a_i`` in the base frame, shape (6, 3), z = 0."""
        return self._base_joints.copy()

    def platform_joints(self) -> np.ndarray:
        """Platform-joint centres ``b_i`` in the platform frame, shape (6, 3), z = 0."""
        return self._platform_joints.copy()

    @cached_property
    def _base_joints(self) -> np.ndarray:
        t = self.base_joint_angles()
        a = np.stack([self.base_radius * np.cos(t), self.base_radius * np.sin(t),
                      np.zeros(6)], axis=-1)
        a.setflags(write=False)
        return a

    @cached_property
    def _platform_joints(self) -> np.ndarray:
        t = self.platform_joint_angles()
        b = np.stack([self.platform_radius * np.cos(t), self.platform_radius * np.sin(t),
                      np.zeros(6)], axis=-1)
        b.setflags(write=False)
        return b

    def neutral_condition(self) -> float:
        """Condition number of the kinematic Jacobian at the neutral pose.

        Rows are the unit leg vectors ``n_i`` and ``(b_i / Rp) x n_i`` (the leg rates for a
        unit translational velocity and for a unit angular velocity scaled by the platform
        radius ``Rp``, so the number is dimensionless); its 2-norm condition number is infinite
        for a singular geometry.
        """
        a, b = self._base_joints, self._platform_joints
        v = b - a + np.array([0.0, 0.0, -self.neutral_height])
        n = v / np.linalg.norm(v, axis=1)[:, None]
        J = np.hstack([n, np.cross(b / self.platform_radius, n)])
        with np.errstate(all="ignore"):
            c = float(np.linalg.cond(J))
        return c if math.isfinite(c) else math.inf

    def horizontal_offset(self) -> float:
        """Horizontal distance (m) between the two joints of any leg at neutral (closed form)."""
        ang = math.pi / 3 - self.base_half_spacing - self.platform_half_spacing
        d2 = (self.base_radius ** 2 + self.platform_radius ** 2
              - 2 * self.base_radius * self.platform_radius * math.cos(ang))
        return math.sqrt(max(d2, 0.0))

    def neutral_leg_length(self) -> float:
        """Leg length (m) at the neutral pose: ``sqrt(d^2 + h^2)``, the same for all six legs."""
        return math.hypot(self.horizontal_offset(), self.neutral_height)

    @property
    def stroke(self) -> float:
        """Actuator stroke ``leg_max - leg_min`` (m)."""
        return self.leg_max - self.leg_min

    @property
    def leg_mid(self) -> float:
        """Mid-stroke length ``(leg_min + leg_max) / 2`` (m)."""
        return 0.5 * (self.leg_min + self.leg_max)

    # -- conversions -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A plain dict in the TOML layout of the module docstring (angles in rad)."""
        d: dict[str, Any] = {"name": self.name}
        for key in _SCALARS:
            d[key] = getattr(self, key)
        for key in _VECTORS:
            d[key] = list(getattr(self, key))
        d["head_offset"] = list(self.head_offset)
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "platform") -> StewartPlatform:
        """Build from the TOML layout; unknown or missing keys raise PlatformError by name."""
        if not isinstance(data, dict):
            raise PlatformError(f"{source}: expected a table of platform keys, "
                                f"got {type(data).__name__}")
        data = dict(data)
        allowed = {"name", "head_offset", *_SCALARS, *_VECTORS, *_DEG_ALIASES}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise PlatformError(
                f"{source}: unknown key {printable(unknown[0], 60)!r} (expected one of: "
                f"{', '.join(sorted(allowed))})")
        for alias, key in _DEG_ALIASES.items():
            if alias in data:
                if key in data:
                    raise PlatformError(f"{source}: has both {key} and {alias}")
                raw = data.pop(alias)
                data[key] = math.radians(number(raw, f"{alias} (deg)", error=PlatformError))
        missing = [f.name for f in fields(cls)
                   if f.name not in ("name", "head_offset") and f.name not in data]
        if missing:
            raise PlatformError(f"{source}: missing key {missing[0]!r}")
        data.setdefault("name", "custom")
        try:
            return cls(**data)
        except PlatformError as exc:
            msg = str(exc)
            raise PlatformError(msg if msg.startswith(source) else f"{source}: {msg}") from None

    def to_toml_string(self) -> str:
        return tomli_w.dumps(self.to_dict())

    def to_toml(self, path: str | Path) -> None:
        """Write as TOML (written whole to a temporary name, then renamed)."""
        path = Path(path)
        atomic_write_text(path, self.to_toml_string())

    @classmethod
    def from_toml_string(cls, text: str, *, source: str = "platform",
                         default_name: str = "custom") -> StewartPlatform:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise PlatformError(f"{source}: not valid TOML ({printable(msg)})") from None
        except RecursionError:
            raise PlatformError(f"{source}: arrays or tables nested too deeply") from None
        data.setdefault("name", default_name)
        return cls.from_dict(data, source=source)

    @classmethod
    def from_toml(cls, path: str | Path) -> StewartPlatform:
        """Read a TOML file; the name defaults to the file stem."""
        path = Path(path)
        data = read_toml(path, error=PlatformError, what="platform file")
        data.setdefault("name", path.stem)
        return cls.from_dict(data, source=str(path))


# -- presets --------------------------------------------------------------------------------

def _preset_names() -> tuple[str, ...]:
    root = resources.files("washout").joinpath("data", "platforms")
    return tuple(sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml")))


#: Names of the built-in platforms (TOML files in ``washout/data/platforms``).
PLATFORM_PRESETS: tuple[str, ...] = _preset_names()


def platform_preset(name: str) -> StewartPlatform:
    """A built-in platform by name (see :data:`PLATFORM_PRESETS`): ``research`` or ``diy``."""
    if name not in PLATFORM_PRESETS:
        raise PlatformError(
            f"unknown platform preset {name!r} (expected one of: {', '.join(PLATFORM_PRESETS)})")
    res = resources.files("washout").joinpath("data", "platforms", f"{name}.toml")
    return StewartPlatform.from_toml_string(res.read_text(), source=f"preset {name!r}",
                                            default_name=name)


def load_platform(spec: str | Path | StewartPlatform) -> StewartPlatform:
    """A preset name, the path of a TOML file, or a StewartPlatform (returned as is)."""
    if isinstance(spec, StewartPlatform):
        return spec
    s = str(spec)
    if not s.strip():  # (Path("") is the current folder)
        raise PlatformError("platform: expected a preset name or a .toml file, got an empty "
                            "string")
    if s in PLATFORM_PRESETS:
        return platform_preset(s)
    path = Path(s)
    if path.suffix.lower() == ".toml" or path.exists():
        return StewartPlatform.from_toml(path)
    raise PlatformError(
        f"unknown platform preset or file {s!r} (presets: {', '.join(PLATFORM_PRESETS)}; "
        f"or a .toml file)")
