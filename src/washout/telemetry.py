"""Reading real motion logs (CSV) into a :class:`~washout.trajectory.Trajectory`, and writing them.

A log is a text file with one header row naming the columns and one row per sample. The reader
maps the file's columns onto the canonical channels ``t, fx, fy, fz, wx, wy, wz`` (time, specific
force in body axes, body angular velocity; see :mod:`washout.conventions`), converts units to SI,
optionally adds gravity (game telemetry often logs accelerations without it), derives body rates
from logged Euler angles when the log has no rates, drops duplicated timestamps and resamples
jittery time onto a uniform grid.

Every problem with a file is one line: a :class:`~washout.errors.TrajectoryError` naming the line
number or the column. Suspicious but readable input (units that look wrong, gravity that looks
missing or doubled) gives a :func:`warnings.warn` suggesting the command-line flag that fixes it.

Examples
--------
>>> from washout.telemetry import CsvOptions, parse_mapping
>>> opts = CsvOptions(columns=parse_mapping("t=Timestamp,fx=accSurge"), accel_unit="g")
>>> opts.columns["fx"]
'accSurge'
"""

from __future__ import annotations

import csv
import math
import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from washout._io import atomic_write_text
from washout._validate import printable
from washout.conventions import GRAVITY_INERTIAL, G, body_from_inertial, body_rates_from_euler_rates
from washout.errors import TrajectoryError
from washout.trajectory import (
    MAX_ANGULAR_VELOCITY,
    MAX_SPECIFIC_FORCE,
    MAX_STEP,
    MAX_TIME,
    MIN_SAMPLES,
    MIN_STEP,
    UNIFORM_RTOL,
    Trajectory,
)

#: Canonical channel names, in the order of the columns :func:`write_csv` writes.
CANONICAL = ("t", "fx", "fy", "fz", "wx", "wy", "wz")
#: Names accepted as keys of :attr:`CsvOptions.angles`.
ANGLE_NAMES = ("roll", "pitch", "yaw")

#: Unit strings -> factor to SI. ``ft`` is 0.3048 m exactly (international foot, 1959).
ACCEL_UNITS = {"m/s2": 1.0, "g": G, "ft/s2": 0.3048}
RATE_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_TIME_WORDS = {"s": "seconds", "ms": "milliseconds", "us": "microseconds", "ns": "nanoseconds"}

#: Plausibility limits that trigger a warning (not an error): beyond these the units are
#: probably wrong (a car or aircraft cab sees a few g and a few rad/s at most).
MAX_PLAUSIBLE_FORCE = 100.0  # m/s^2
MAX_PLAUSIBLE_RATE = 20.0  # rad/s

# Limits of resampling (README, "Limits"): interpolation across a gap invents the motion there.
#: Longest gap, s, that may be bridged by linear interpolation: 5 time constants of the slowest
#: default washout pole (omega_b = 0.5 rad/s, 2 s), after which the cueing has washed out to rest
#: anyway; a longer pause (a loading screen, a paused logger) is two recordings.
MAX_GAP = 10.0
#: Most samples resampling (or a scenario) may create: 4e6 is 11 h at 100 Hz or 1.1 h at 1 kHz;
#: ``simulate`` runs in chunks, and of 1 h at 1 kHz (3.6e6) it peaks at 0.58 GB of memory
#: (``benchmarks/bench_pipeline.py``, issue 8's bound of 1 GB).
MAX_RESAMPLED = 4_000_000
#: Largest log read, bytes: ~7 million rows of seven channels, three times what resampling may
#: make (MAX_RESAMPLED); more is not one recording (or not a file: ``/dev/zero``).
MAX_CSV_BYTES = 500_000_000
#: Fastest plausible sample rate of a log, Hz (a warning beyond it: the time unit is probably
#: too small, e.g. a log in s read with --time-unit ms); the fastest loop ``washout`` runs.
MAX_PLAUSIBLE_SAMPLE_RATE = 10_000.0
#: Rows out of time order by at most this many median steps are sorted (the jitter of a
#: logger's or a UDP capture's timestamps, a packet received late); a longer way back is a
#: clock reset or two recordings in one file, an error that names the line to split at.
MAX_REORDER_STEPS = 5
#: Largest Euler angle, rad (1.6e5 turns of an unwrapped yaw; trigonometry stays exact to 1e-10).
MAX_ANGLE = 1e6

_FLAG = {"accel_unit": "--accel-unit", "rate_unit": "--rate-unit", "angle_unit": "--angle-unit",
         "time_unit": "--time-unit"}


def _normalise_unit(text: str) -> str:
    return (
        str(text).strip().lower().replace(" ", "").replace("^", "").replace("\u00b2", "2")
        .replace("sec", "s").replace("degrees", "deg")
        .replace("radians", "rad")
    )


def _check_unit(kind: str, value: str, table: Mapping[str, float]) -> str:
    if not isinstance(value, str):
        raise TrajectoryError(
            f"{kind} must be a string, one of {', '.join(table)}; got {value!r}"
        )
    norm = _normalise_unit(value)
    if norm not in table:
        raise TrajectoryError(
            f"unknown {kind} {value!r} ({_FLAG[kind]}): expected one of {', '.join(table)}"
        )
    return norm


@dataclass(frozen=True)
class CsvOptions:
    """How to read a CSV log; validated on construction.

    Parameters
    ----------
    columns : mapping of str to str
        Canonical channel name (``t fx fy fz wx wy wz``) -> column name in the file, e.g.
        ``{"t": "Timestamp", "fx": "accSurge"}``. Channels not mapped are looked up under their
        canonical name (case-insensitive; ``time`` is also accepted for ``t``). A column name
        starting with ``-`` that is not itself in the file means "that column, negated" (for logs
        whose axes point the other way, e.g. ``fz=-accHeave`` for a z-up log).
    accel_unit : {"m/s2", "g", "ft/s2"}
        Unit of the acceleration columns (``g`` = 9.80665 m/s^2, ``ft`` = 0.3048 m exactly).
    rate_unit : {"rad/s", "deg/s"}
        Unit of the angular-velocity columns.
    gravity_included : bool
        True: the columns are specific force (``fz`` about -9.81 at rest, as an accelerometer
        reads). False: they are kinematic accelerations without gravity (game telemetry); the
        reader forms ``f = a - R^T (0, 0, G)``, gravity rotated into body axes by the logged
        attitude when ``angles`` are given, else a level cab (``f = a - (0, 0, G)``).
    angles : mapping of str to str, optional
        ``{"roll": COL, "pitch": COL, "yaw": COL}`` (Z-Y-X Euler angles). Used to derive the body
        rates that the log does not have (yaw and roll unwrapped first, time derivatives by
        :func:`numpy.gradient`, then :func:`~washout.conventions.body_rates_from_euler_rates`) and
        to rotate gravity when ``gravity_included`` is False. A missing key means that angle is 0.
    angle_unit : {"rad", "deg"}
        Unit of the angle columns.
    rate : float
        Sample rate (Hz) of the uniform grid used when the log's time steps are not uniform.
    time_unit : {"s", "ms", "us", "ns"}
        Unit of the time column.
    fill_missing : bool
        False (the default): an empty or NaN cell is an error naming its line and column.
        True: such cells of a channel (not of the time column) are filled by linear
        interpolation in time between the channel's own values, and held before its first and
        after its last value, as for the channels a logger writes slower than the others (a
        mixed-rate export leaves the rows between their samples empty); a warning counts them.
        A channel with no value, or none for more than :data:`MAX_GAP` s, is still an error.
    """

    columns: Mapping[str, str] = field(default_factory=dict)
    accel_unit: str = "m/s2"
    rate_unit: str = "rad/s"
    gravity_included: bool = True
    angles: Mapping[str, str] | None = None
    angle_unit: str = "rad"
    rate: float = 100.0
    time_unit: str = "s"
    fill_missing: bool = False

    def __post_init__(self):
        for kind, table in (("accel_unit", ACCEL_UNITS), ("rate_unit", RATE_UNITS),
                            ("angle_unit", ANGLE_UNITS), ("time_unit", TIME_UNITS)):
            object.__setattr__(self, kind, _check_unit(kind, getattr(self, kind), table))
        object.__setattr__(
            self, "columns", _check_mapping("columns (--columns)", self.columns, CANONICAL)
        )
        if self.angles is not None:
            object.__setattr__(
                self, "angles", _check_mapping("angles (--angles)", self.angles, ANGLE_NAMES)
            )
            if not self.angles:  # {} would excuse missing rate columns and derive zeros
                raise TrajectoryError("angles (--angles): expected at least one of "
                                      "roll=COLUMN, pitch=COLUMN, yaw=COLUMN, got none")
        if not isinstance(self.fill_missing, bool | np.bool_):
            raise TrajectoryError(f"fill_missing must be True or False, got {self.fill_missing!r}")
        if not isinstance(self.gravity_included, bool | np.bool_):
            raise TrajectoryError(
                f"gravity_included must be True or False, got {self.gravity_included!r}"
            )
        try:
            rate = float(self.rate)
        except (TypeError, ValueError):
            rate = float("nan")
        if not (math.isfinite(rate) and rate > 0):
            raise TrajectoryError(f"rate must be a positive number of Hz, got {self.rate!r}")
        object.__setattr__(self, "rate", rate)


def _check_mapping(label: str, mapping, allowed) -> Mapping[str, str]:
    if not isinstance(mapping, Mapping):
        raise TrajectoryError(f"{label} must be a mapping name -> column, got {mapping!r}")
    clean = {}
    for key, value in mapping.items():
        k = str(key).strip()
        if k not in allowed:
            raise TrajectoryError(
                f"unknown channel {k!r} in {label}: expected some of {', '.join(allowed)}"
            )
        if not isinstance(value, str) or not value.strip():
            raise TrajectoryError(f"{label}: {k} must map to a column name, got {value!r}")
        clean[k] = value.strip()
    return clean


def parse_mapping(text: str) -> dict[str, str]:
    """Parse ``"t=Timestamp,fx=accSurge"`` into ``{"t": "Timestamp", "fx": "accSurge"}``.

    Only the syntax is checked here (the names are checked by :class:`CsvOptions`): items are
    separated by commas, each is ``NAME=COLUMN`` with both sides non-empty after stripping
    whitespace, and no name appears twice. An empty string gives an empty mapping. A column
    whose name holds a comma (X-Plane's ``Data.txt``: ``_totl,time``) is given in double
    quotes: ``t="_totl,time",fz=-"Nz,load"``.
    """
    if not isinstance(text, str):
        raise TrajectoryError(f"expected a mapping string like 't=Time,fx=ax', got {text!r}")
    result: dict[str, str] = {}
    if not text.strip():
        return result
    items, quoted, start = [], False, 0
    for j, ch in enumerate(text):
        if ch == '"':
            quoted = not quoted
        elif ch == "," and not quoted:
            items.append(text[start:j])
            start = j + 1
    items.append(text[start:])
    if quoted:
        raise TrajectoryError(f"mapping {text!r}: a double quote is not closed (a column name "
                              'with a comma is written NAME="COL,UMN")')
    for i, item in enumerate(items, start=1):
        if "=" not in item:
            raise TrajectoryError(
                f"bad mapping item {i} {item.strip()!r} in {text!r}: expected NAME=COLUMN "
                "(e.g. t=Timestamp,fx=accSurge; a column name with a comma goes in double "
                'quotes: t="_totl,time")'
            )
        key, value = (s.strip() for s in item.split("=", 1))
        if not key or not value:
            raise TrajectoryError(
                f"bad mapping item {i} {item.strip()!r} in {text!r}: both NAME and COLUMN of "
                "NAME=COLUMN must be non-empty"
            )
        sign = "-" if value.startswith('-"') else ""
        if len(value) - len(sign) >= 2 and value[len(sign)] == '"' and value.endswith('"'):
            value = sign + value[len(sign) + 1:-1].strip()
        if '"' in value or not value.strip():
            raise TrajectoryError(
                f"bad mapping item {i} {item.strip()!r} in {text!r}: expected NAME=COLUMN or "
                'NAME="COLUMN" (double quotes around the whole column name)')
        if key in result:
            raise TrajectoryError(f"name {key!r} appears twice in mapping {text!r}")
        result[key] = value
    return result


def _decimation(step: float, rate: float) -> int:
    """How many times finer than ``rate`` the grid is that :func:`resample` filters and
    decimates, for a record of median step ``step``: 1 (plain interpolation) unless the record
    is at least 1.5 times as fast as the grid (a jittered log near the grid's rate keeps its
    band up to the new Nyquist frequency), else the ratio rounded up."""
    ratio = 1.0 / (step * rate)
    return 1 if ratio < 1.5 else int(math.ceil(ratio - 1e-9))


def resample(t, *arrays, rate: float):
    """Linearly interpolate samples at times ``t`` onto a uniform grid at ``rate`` Hz.

    Parameters
    ----------
    t : array_like, shape (N,)
        Strictly increasing sample times, s.
    *arrays : array_like, shape (N,) or (N, k)
        Signals sampled at ``t``.
    rate : float
        Sample rate of the grid, Hz.

    Returns
    -------
    tuple
        ``(t_uniform, *resampled)``: ``t_uniform = t[0] + k / rate`` for every ``k`` with
        ``t_uniform <= t[-1]`` (to 1e-9 of a step), and each array interpolated there. Where
        the grid is 1.5 times slower than the record (its median step) or more, the arrays
        are interpolated onto a grid ``m`` times as fast and decimated by
        :func:`scipy.signal.resample_poly` (its zero-phase Kaiser FIR low-pass at the new
        Nyquist frequency), so that what lies above it does not alias into the cues.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise TrajectoryError(f"expected time of shape (N,) with N >= 2, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise TrajectoryError("time is not finite (NaN or inf)")
    if np.any(np.diff(t) <= 0):
        row = int(np.argmax(np.diff(t) <= 0)) + 1
        raise TrajectoryError(f"time is not strictly increasing at sample {row}")
    rate = float(rate)
    if not (math.isfinite(rate) and rate > 0):
        raise TrajectoryError(f"rate must be a positive number of Hz, got {rate!r}")
    _check_resampling(t, None, rate, "time")
    span = float(t[-1] - t[0]) * rate
    n = int(math.floor(span + 1e-9)) + 1
    if n < 2:
        raise TrajectoryError(
            f"a {t[-1] - t[0]:g} s record gives fewer than 2 samples at {rate:g} Hz"
        )
    tu = t[0] + np.arange(n) / rate
    tu[-1] = min(tu[-1], t[-1])  # guard the last point against rounding past the end
    # Fewer samples than the record has (a jittery 1 kHz log onto 100 Hz): picking values off
    # the interpolant aliases whatever lies above the new Nyquist frequency (a 80 Hz vibration
    # came out as a 20 Hz one of the same amplitude). Interpolate onto a grid ``m`` times finer,
    # at least as fast as the record, and decimate it through a low-pass FIR filter instead.
    m = min(_decimation(float(np.median(np.diff(t))), rate), max(1, MAX_RESAMPLED // n))
    fine = tu
    if m > 1:
        fine = t[0] + np.arange(m * (n - 1) + 1) / (m * rate)
        fine[-1] = min(fine[-1], t[-1])
    out = [tu]
    for i, a in enumerate(arrays):
        a = np.asarray(a, dtype=float)
        if a.ndim not in (1, 2) or a.shape[0] != t.size:
            raise TrajectoryError(
                f"expected array {i} of shape ({t.size},) or ({t.size}, k), got shape {a.shape}"
            )
        cols = a.reshape(t.size, -1)
        res = np.column_stack([np.interp(fine, t, cols[:, j]) for j in range(cols.shape[1])])
        if m > 1:
            from scipy import signal  # here: importing scipy.signal costs the CLI ~1 s

            res = signal.resample_poly(res, 1, m, axis=0, padtype="line")[:n]
        out.append(res[:, 0] if a.ndim == 1 else res)
    return tuple(out)


# ----------------------------------------------------------------------------------- reading


def _lines(text: str, numbers: list[int]):
    """Yield the non-blank, non-comment lines of ``text``, recording their 1-based numbers."""
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        numbers.append(lineno)
        yield line


def _sniff_delimiter(header_line: str) -> str:
    """The most frequent of ``; tab | ,`` in the header (``,`` if none); a tie goes to the
    first of them, since commas appear inside names (X-Plane's ``_totl,time|  Nz,load|``)."""
    counts = {d: header_line.count(d) for d in (";", "\t", "|", ",")}
    best = max(counts, key=counts.get)
    return best if counts[best] > 0 else ","


_DECIMAL_COMMA = re.compile(r"[-+]?\d*,\d+(?:[eE][-+]?\d+)?")

#: Which unit table and flag each channel of a units row is checked against.
_UNIT_KINDS = {"t": ("time_unit", TIME_UNITS), "fx": ("accel_unit", ACCEL_UNITS),
               "fy": ("accel_unit", ACCEL_UNITS), "fz": ("accel_unit", ACCEL_UNITS),
               "wx": ("rate_unit", RATE_UNITS), "wy": ("rate_unit", RATE_UNITS),
               "wz": ("rate_unit", RATE_UNITS)}
#: Spellings of units seen in exported logs' units rows, beyond :func:`_normalise_unit`'s.
_UNIT_ALIASES = {"m/s/s": "m/s2", "ms-2": "m/s2", "ms2": "m/s2", "mps2": "m/s2",
                 "ft/s/s": "ft/s2", "fps2": "ft/s2", "fts-2": "ft/s2", "gs": "g",
                 "deg/s": "deg/s", "d/s": "deg/s", "dps": "deg/s", "rads-1": "rad/s",
                 "rps": "rad/s", "\u00b5s": "us", "\u03bcs": "us", "\u00b0": "deg",
                 "\u00b0/s": "deg/s"}


def _unit_of(cell: str) -> str:
    """A units-row cell as a unit key of the tables above ("[m/s^2]" -> "m/s2")."""
    norm = _normalise_unit(cell.strip().strip("[]()"))
    return _UNIT_ALIASES.get(norm, norm)


def _check_units_row(cells, wanted, options: CsvOptions, where: str, lineno: int) -> bool:
    """Whether ``cells`` (the first row after the header, with no number in it) is a row of
    units: every channel read has an empty cell or a unit of its kind. Each unit given must
    be the one the options read the column in, else the error names the flag to give."""
    units = []
    for key, (idx, _sign, label) in wanted.items():
        cell = cells[idx].strip() if idx < len(cells) else ""
        if not cell:
            continue
        kind, table = ("angle_unit", ANGLE_UNITS) if key.startswith("angle:") else \
            _UNIT_KINDS[key]
        unit = _unit_of(cell)
        if unit not in table:
            return False
        units.append((kind, unit, label, cell))
    if not units:
        return False
    for kind, unit, label, cell in units:
        if unit != getattr(options, kind):
            raise TrajectoryError(
                f"{where}, line {lineno}: the units row gives {printable(cell, 20)!r} for column "
                f"{printable(label, 60)!r}, which is read in {getattr(options, kind)} "
                f"({_FLAG[kind]}): give {_FLAG[kind]} {unit}")
    return True
_DATE_TIME = re.compile(r"\d{4}-\d\d-\d\d|\d{1,2}:\d\d(:\d\d)?")


def _cell_hint(cell: str, cells: list[str], key: str, *, first: bool) -> str:
    """What a cell that is not a number probably is, for the message ("" if nothing fits)."""
    if _DECIMAL_COMMA.fullmatch(cell):
        return ": a decimal comma? write numbers with a decimal point"
    if key == "t" and _DATE_TIME.search(cell):
        return ": a date or clock time? give the time in seconds (a number), or ms/us/ns"
    if first and not any(_is_number(c) for c in cells if c.strip()):
        return ": a second header row (of units?): remove it, or make it a comment with #"
    return ""


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def parse_header(line: str, *, source: str, delimiter: str | None = None) -> list[str]:
    """The column names of a header line, as every reader of washout reads them.

    Shared by :func:`read_csv` and the real-time ``washout stream``, so that both accept and
    refuse the same headers.

    Parameters
    ----------
    line : str
        The header line (a trailing newline and a leading UTF-8 byte-order mark are dropped).
    source : str
        Where the line comes from, for messages, e.g. ``"log.csv, line 3"`` or ``"stdin, line 1"``.
    delimiter : str, optional
        ``,``, ``;``, tab or ``|``; default: the one of these the line holds most of (``,`` if
        none; a tie is not given to ``,``, which appears inside names).

    Returns
    -------
    list of str
        The names, whitespace stripped, in column order (empty names kept, so indices match).

    Raises
    ------
    TrajectoryError
        The line is empty, is all numbers (a data row, no header), has a quote the CSV syntax
        cannot close, or names a column twice (compared case-insensitively, as columns are looked
        up; empty names may repeat).
    """
    if not isinstance(line, str):
        raise TrajectoryError(f"{source}: expected a header line of text, got "
                              f"{type(line).__name__}")
    text = line.lstrip("\ufeff").rstrip("\r\n")
    if not text.strip():
        raise TrajectoryError(f"{source}: empty header line, expected column names (e.g. "
                              f"{','.join(CANONICAL)})")
    if "\0" in text:
        raise TrajectoryError(f"{source}: the header holds a NUL byte: not a text CSV file")
    delimiter = _sniff_delimiter(text) if delimiter is None else delimiter
    try:
        cells = next(csv.reader([text], delimiter=delimiter, strict=True,
                                    skipinitialspace=True))
    except csv.Error as exc:
        raise TrajectoryError(f"{source}: cannot read the header ({exc})") from None
    names = [c.strip() for c in cells]
    if all(_is_number(h) for h in names if h):
        raise TrajectoryError(
            f"{source}: expected a header row naming the columns (e.g. {','.join(CANONICAL)}), "
            "got numbers")
    seen: dict[str, int] = {}
    for i, h in enumerate(names):
        if not h:
            continue
        j = seen.setdefault(h.lower(), i)
        if j != i:
            raise TrajectoryError(
                f"{source}: column {printable(names[j])!r} appears twice in the header (columns "
                f"{j + 1} and {i + 1}); rename one, or the file is ambiguous")
    return names


def _decimals(text: str) -> int | None:
    """Number of decimal places written in ``text`` (None for exponent notation)."""
    s = text.strip().lower()
    if "e" in s or "n" in s:  # exponent, nan, inf
        return None
    return len(s.split(".", 1)[1]) if "." in s else 0


def channel_columns(names: list[str], channels=CANONICAL[1:], *, source: str) -> list[int]:
    """Indices of ``channels`` in header ``names`` (from :func:`parse_header`), looked up as
    :func:`read_csv` looks up unmapped channels: the exact name, else the name in any case.

    For readers without column mapping, e.g. ``washout stream`` (``fx fy fz wx wy wz`` in any
    order). Raises :class:`~washout.errors.TrajectoryError` naming ``source``, the missing
    channels and the header's columns.
    """
    out, missing = [], []
    for key in channels:
        hits = [i for i, h in enumerate(names) if h == key] or [
            i for i, h in enumerate(names) if h.lower() == key.lower()]
        if hits:
            out.append(hits[0])
        else:
            missing.append(key)
    if missing:
        shown = printable(", ".join(repr(printable(h, 40)) for h in names), 300)
        raise TrajectoryError(f"{source}: missing column(s) {', '.join(missing)} (the header "
                              f"has: {shown}); expected {','.join(channels)} in any order")
    return out


def _resolve_columns(header, options: CsvOptions, where: str):
    """Map canonical and angle names to (column index, sign, column label)."""
    names = [h.strip() for h in header]
    shown = printable(", ".join(repr(printable(h, 40)) for h in names), 300)

    def index_of(column: str) -> list[int]:
        return [i for i, h in enumerate(names) if h == column]

    def lookup(key: str, column: str, explicit: bool):
        hits, sign = index_of(column), 1.0
        if not hits and column.startswith("-") and len(column) > 1:
            hits, sign = index_of(column[1:].strip()), -1.0
        if not hits and not explicit:
            hits = [i for i, h in enumerate(names) if h.lower() == column.lower()]
        if len(hits) > 1:
            cols = ", ".join(str(i + 1) for i in hits)
            raise TrajectoryError(
                f"{where}: column {column!r} (for {key}) appears more than once in the header "
                f"(columns {cols}); rename one or map another with --columns"
            )
        return (hits[0], sign, names[hits[0]]) if hits else None

    quote_hint = ('; a column name with a comma is given in double quotes, e.g. '
                  f'--columns \'t="{printable(next(h for h in names if "," in h), 40)}"\''
                  if any("," in h for h in names) else "")
    found: dict[str, tuple[int, float, str]] = {}
    for key in CANONICAL:
        if key in options.columns:
            hit = lookup(key, options.columns[key], True)
            if hit is None:
                raise TrajectoryError(
                    f"{where}: --columns maps {key} to {options.columns[key]!r}, which the file "
                    f"does not have (the file has: {shown}){quote_hint}"
                )
        else:
            hit = lookup(key, key, False)
            if hit is None and key == "t":
                hit = lookup(key, "time", False)
        if hit is not None:
            found[key] = hit
    angles: dict[str, tuple[int, float, str]] = {}
    for key, column in (options.angles or {}).items():
        hit = lookup(key, column, True)
        if hit is None:
            raise TrajectoryError(
                f"{where}: --angles maps {key} to {column!r}, which the file does not have "
                f"(the file has: {shown}){quote_hint}"
            )
        angles[key] = hit

    owner: dict[int, str] = {}
    for key, (idx, _sign, label) in [*found.items(), *angles.items()]:
        if idx in owner:
            raise TrajectoryError(
                f"{where}: {owner[idx]} and {key} both read column {printable(label, 60)!r}; "
                "map each to a column of its own with --columns / --angles")
        owner[idx] = key

    missing_t_f = [k for k in CANONICAL[:4] if k not in found]
    missing_w = [k for k in CANONICAL[4:] if k not in found]
    missing = missing_t_f + ([] if options.angles is not None else missing_w)
    if missing:
        hint = ",".join(f"{k}=COLUMN" for k in missing)
        extra = (
            " or give Euler angles with --angles roll=COL,pitch=COL,yaw=COL to derive the rates"
            if missing_w and not missing_t_f else ""
        )
        raise TrajectoryError(
            f"{where}: missing column(s) {', '.join(missing)} (the file has: {shown}); "
            f"map them with --columns {hint}{extra}"
        )
    return found, angles


def _read_table(path: Path, options: CsvOptions):
    """Parse the file into float columns; returns (found, angles, data, line numbers, decimals,
    the file's text)."""
    where = "stdin" if str(path) == "-" else str(path)
    raw = _read_bytes(path)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        col = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        utf16 = raw[:2] in (b"\xff\xfe", b"\xfe\xff") or b"\x00" in raw[:64]
        hint = "; it looks like UTF-16 (Excel's \"Unicode text\"): save it as UTF-8 CSV" \
            if utf16 else ""
        try:  # Excel's plain "CSV" on Windows is Windows-1252 (a units row's degree sign)
            text = None if utf16 else raw.decode("cp1252")
        except UnicodeDecodeError:
            text = None
        if text is None:
            raise TrajectoryError(
                f"{where}, line {line}, column {col}: not a UTF-8 text file (undecodable byte "
                f"0x{raw[exc.start]:02x}){hint}") from None
        warnings.warn(
            f"{where}, line {line}, column {col}: not UTF-8 (byte 0x{raw[exc.start]:02x}); read "
            "as Windows-1252, the encoding of Excel's plain CSV (save it as UTF-8 CSV to be sure)",
            stacklevel=3)
    numbers: list[int] = []
    lines = _lines(text, numbers)
    first = next(lines, None)
    if first is None:
        raise TrajectoryError(f"{where}: the file is empty (no header row, no data)")
    try:
        delimiter = _sniff_delimiter(first)
        header = parse_header(first, source=f"{where}, line {numbers[0]}", delimiter=delimiter)
        found, angles = _resolve_columns(header, options, where)
    except TrajectoryError as exc:
        # Logger exports (MoTeC, AiM) put a preamble of key/value lines above the header: the
        # header is the first line, before any data, that has the columns asked for.
        hit, above = _find_header(text, options, where)
        if hit is None:
            if above > 1:
                raise TrajectoryError(
                    f"{exc}; {'more than ' if above > MAX_PREAMBLE_LINES else ''}"
                    f"{min(above, MAX_PREAMBLE_LINES)} lines precede the first row of numbers: "
                    "if the header is one of them, name its columns with --columns") from None
            raise
        skipped, delimiter, header, found, angles = hit
        numbers = []
        lines = _lines(text, numbers)
        for _ in range(skipped + 1):
            next(lines)
        warnings.warn(f"{where}: the header is line {numbers[-1]}; the {skipped} line(s) above "
                      "it (a logger's preamble?) were skipped", stacklevel=3)
    wanted = {**found, **{f"angle:{k}": v for k, v in angles.items()}}
    rows: dict[str, list[float]] = {k: [] for k in wanted}
    time_cells: list[str] = []
    row_lines: list[int] = []
    reader = csv.reader(lines, delimiter=delimiter, skipinitialspace=True)
    t_index = found["t"][0]
    width = _width(header)  # fields a row may have: the header's, or the first row's
    # With ';' or tab between the fields a comma inside a number can only be a decimal comma
    # (European spreadsheets write "0,5"); in a comma-separated file it is refused.
    comma_decimal = delimiter != ","
    data_rows = 0
    while True:
        start = len(numbers)  # the row's first line is the next one the reader takes
        try:
            cells = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            raise TrajectoryError(f"{where}, line {numbers[start]}: not a CSV row "
                                  f"({exc})") from None
        lineno = numbers[start]
        if not any(c.strip() for c in cells):  # '""' or ',,,': a blank line of a spreadsheet
            continue
        if len(numbers) - start > 1:  # a quote opened on this line runs on
            raise TrajectoryError(
                f"{where}, line {lineno}: a quoted field is not closed on its line (it runs on "
                f"to line {numbers[-1]}): fix or remove the stray quote character")
        if not row_lines and not any(_is_number(c) for c in cells if c.strip()) and \
                _check_units_row(cells, wanted, options, where, lineno):
            continue  # a units row under the header (exported logs), consistent with options
        if not row_lines:
            width = max(width, _width(cells))
        elif _width(cells) > width:
            raise TrajectoryError(
                f"{where}, line {lineno}: the row has {_width(cells)} fields, more than the "
                f"header and the first row ({width}), so its columns cannot be matched to the "
                "header: a decimal comma, or a delimiter inside a value?")
        row_lines.append(lineno)
        for key, (idx, sign, label) in wanted.items():
            if idx >= len(cells):
                raise TrajectoryError(
                    f"{where}, line {lineno}: the row has {len(cells)} fields but column "
                    f"{label!r} is field {idx + 1} of the header"
                )
            cell = cells[idx].strip()
            fill = options.fill_missing and key != "t"
            if not cell:
                if fill:
                    rows[key].append(math.nan)
                    continue
                raise TrajectoryError(
                    f"{where}, line {lineno}, column {printable(label, 60)!r}: empty cell, "
                    "expected a number (--fill-missing interpolates the empty cells of a "
                    "channel logged slower than the others)"
                )
            try:
                value = float(cell)
            except ValueError:
                if comma_decimal and _DECIMAL_COMMA.fullmatch(cell):
                    cell = cell.replace(",", ".")
                    value = float(cell)
                else:
                    hint = _cell_hint(cell, cells, key, first=not data_rows)
                    raise TrajectoryError(
                        f"{where}, line {lineno}, column {printable(label, 60)!r}: expected a "
                        f"number, got '{printable(cell, 40)}'{hint}") from None
            if math.isnan(value) and fill:
                rows[key].append(math.nan)
                continue
            if not math.isfinite(value):
                raise TrajectoryError(
                    f"{where}, line {lineno}, column {label!r}: value is not finite ({cell!r})"
                    + (" (--fill-missing interpolates a channel's NaN cells)"
                       if math.isnan(value) and key != "t" else ""))
            rows[key].append(sign * value)
        time_cells.append(cells[t_index].strip().replace(",", "."))
        data_rows += 1
    data = {k: np.asarray(v, dtype=float) for k, v in rows.items()}
    decimals = [_decimals(c) for c in time_cells]
    return found, angles, data, np.asarray(row_lines, dtype=int), decimals, text


#: How many lines above the first data row may be a logger's preamble (MoTeC writes 14).
MAX_PREAMBLE_LINES = 100


def _find_header(text: str, options: CsvOptions, where: str):
    """``((lines skipped, delimiter, names, found, angles), k)`` of the first of the first
    :data:`MAX_PREAMBLE_LINES` lines, before any row of numbers, that holds the columns
    ``options`` asks for; ``(None, k)`` if none does, ``k`` the lines looked at."""
    numbers: list[int] = []
    k = 0
    for k, line in enumerate(_lines(text, numbers)):
        if k > MAX_PREAMBLE_LINES:
            return None, k
        delimiter = _sniff_delimiter(line.lstrip("\ufeff"))
        try:
            cells = next(csv.reader([line], delimiter=delimiter, skipinitialspace=True))
        except csv.Error:
            continue
        if cells and all(_is_number(c) for c in cells if c.strip()) and any(
                c.strip() for c in cells):
            return None, k  # the data begins: no header above it
        if k == 0:
            continue  # the first line was tried by the caller
        try:
            names = parse_header(line, source=f"{where}, line {numbers[-1]}",
                                 delimiter=delimiter)
            found, angles = _resolve_columns(names, options, where)
        except TrajectoryError:
            continue
        return (k, delimiter, names, found, angles), k
    return None, k + 1


def _fill_missing(t, data: dict, lines, options: CsvOptions, where: str) -> dict:
    """:attr:`CsvOptions.fill_missing`: each channel's NaN (empty or NaN cells) linearly
    interpolated in time between its own values (angles unwrapped first, so a yaw through
    +-180 deg is not interpolated the long way round), held at both ends; a warning counts
    them. Refused: a channel with no value, or without one for more than :data:`MAX_GAP` s."""
    out, filled = {}, []
    period = 360.0 if options.angle_unit == "deg" else 2 * math.pi
    for key, v in data.items():
        bad = np.isnan(v)
        if key == "t" or not bad.any():
            out[key] = v
            continue
        good = np.flatnonzero(~bad)
        if good.size == 0:
            raise TrajectoryError(f"{where}: channel {key} has no value (every cell is empty "
                                  "or NaN)")
        tg = t[good]
        spans = np.concatenate([[tg[0] - t[0]], np.diff(tg), [t[-1] - tg[-1]]])
        j = int(np.argmax(spans))
        if spans[j] > MAX_GAP:
            line = lines[0] if j == 0 else lines[good[j - 1]]
            raise TrajectoryError(
                f"{where}, line {line}: channel {key} has no value for {spans[j]:.3g} s, more "
                f"than the {MAX_GAP:g} s that --fill-missing may bridge (see the README's "
                "limits): split the log there")
        values = v[good]
        if key.startswith("angle:"):
            values = np.unwrap(values, period=period)
        out[key] = np.interp(t, tg, values)
        filled.append(f"{key} {int(bad.sum())} (first on line {lines[np.flatnonzero(bad)[0]]})")
    if filled:
        warnings.warn(f"{where}: empty or NaN cells filled by linear interpolation in time "
                      f"(--fill-missing): {', '.join(filled)}", stacklevel=3)
    return out


def _width(cells) -> int:
    """Number of fields of a row or header, trailing empty ones (``a,b,,``) not counted."""
    n = len(cells)
    while n and not cells[n - 1].strip():
        n -= 1
    return n


def _open_log(path: Path):
    """The log's binary stream: the file, or standard input for ``-`` (not closed)."""
    import contextlib
    import io
    import sys

    if str(path) != "-":
        return open(path, "rb")  # noqa: SIM115 - the caller's with closes it
    stream = getattr(sys.stdin, "buffer", None)
    if stream is None:  # a text stream (a test's StringIO)
        stream = io.BytesIO(sys.stdin.read().encode("utf-8"))
    return contextlib.nullcontext(stream)


def _read_bytes(path: Path) -> bytes:
    """The file's bytes, refusing early what cannot be a CSV log: more than MAX_CSV_BYTES, or a
    binary file (NUL bytes in the first 64 kB, as in ``/dev/zero``). ``-`` is standard input."""
    with _open_log(path) as fh:
        head = fh.read(65536)
        if b"\x00" in head and not head.startswith((b"\xff\xfe", b"\xfe\xff")):
            raise TrajectoryError(f"{path}: a binary file (NUL bytes), not a CSV text log (if it "
                                  "is UTF-16 text, save it as UTF-8)")
        rest = fh.read(MAX_CSV_BYTES + 1 - len(head)) if len(head) == 65536 else b""
    if len(head) + len(rest) > MAX_CSV_BYTES:
        raise TrajectoryError(
            f"{path}: larger than {MAX_CSV_BYTES // 10**6} MB (see the README's limits): split "
            "the log into shorter files")
    return head + rest


def _uniform_grid(t: np.ndarray, decimals, unit: float = 1.0) -> np.ndarray | None:
    """A uniform time vector equal to ``t`` up to the precision the file was written with.

    ``t`` itself when it is uniform to the tolerance of :class:`~washout.trajectory.Trajectory`;
    the least-squares straight line when every sample lies within half a written quantum
    (``10**-decimals``, the finest precision of any cell) plus the float spacing of ``t`` of it
    and that allowance is below 5 % of the step; else None (the time needs resampling).
    """
    n = t.size
    dt = (t[-1] - t[0]) / (n - 1)
    tol = UNIFORM_RTOL * dt + 1e-12
    if np.max(np.abs(np.diff(t) - dt)) <= tol:  # uniform as Trajectory sees it: keep as is
        return t
    quantum = unit * 10.0 ** -max(decimals) if all(d is not None for d in decimals) else 0.0
    spacing = 4 * float(np.spacing(np.max(np.abs(t))))  # float resolution of absolute clocks
    k = np.arange(n)
    slope, intercept = np.polyfit(k, t - t[0], 1)  # least squares: the rate is not biased by
    line = t[0] + intercept + k * slope  # the rounding of the two end points
    deviation = np.max(np.abs(t - line))
    for allow in (spacing, spacing + 0.5 * quantum):  # float error only, then + printed rounding
        if allow <= 0.05 * dt and deviation <= allow * (1 + 1e-9) + tol:
            return line
    return None


def read_csv(path, options: CsvOptions | None = None, *, name: str | None = None) -> Trajectory:
    """Read a CSV motion log into a :class:`~washout.trajectory.Trajectory`.

    Parameters
    ----------
    path : str or os.PathLike
        The file (``-``: standard input). One header row; comment lines starting with ``#``
        and blank lines are skipped; an optional UTF-8 byte-order mark, whitespace around cells
        and ``;``, tab or ``|`` delimiters (detected from the header) are accepted; with those,
        decimal commas (``0,5``) too. A row of units directly under the header (every read
        column's cell empty or a unit of its kind: ``s``, ``G``, ``m/s^2``, ``deg/s`` ...) is
        skipped; a unit there that is not the one ``options`` reads the column in is an error
        naming the flag to give. When the first line lacks the columns asked for, the header
        is the first line above the data that has them (a logger's preamble of up to
        :data:`MAX_PREAMBLE_LINES` lines is skipped, with a warning); rows with no value at
        all (``""``, ``,,,``) are skipped as blank lines are.
    options : CsvOptions, optional
        Column mapping, units, gravity and angle handling; default :class:`CsvOptions()`.
    name : str, optional
        Label of the trajectory; default the ``# name:`` comment :func:`write_csv` writes, else
        the file's stem.

    Returns
    -------
    Trajectory

    Raises
    ------
    TrajectoryError
        One line naming the problem and its line number or column: empty file, missing or
        unknown columns, non-numeric or non-finite cells, time going backwards, fewer than two
        samples.
    OSError
        The file cannot be read.

    Warns
    -----
    UserWarning
        Duplicated timestamps dropped (first kept), non-uniform time resampled onto a uniform grid
        at ``options.rate``, absolute timestamps re-based to 0, implausible magnitudes (probably
        wrong units), gravity apparently missing or already included.

    Notes
    -----
    Time is uniform when every sample lies within half the last decimal the file wrote (plus
    :data:`~washout.trajectory.UNIFORM_RTOL`) of a straight line; such a file keeps its own rate
    and is snapped onto the line (so a 60 Hz log written with 3 decimals stays 60 Hz). Otherwise
    every channel is linearly interpolated onto ``t[0] + k / options.rate`` (low-pass filtered
    below the new Nyquist frequency where that grid is slower than the log: :func:`resample`).
    Rates derived from angles are computed on the uniform grid, after unwrapping roll and yaw.
    """
    options = CsvOptions() if options is None else options
    if not isinstance(options, CsvOptions):
        raise TrajectoryError(f"options must be a CsvOptions, got {type(options).__name__}")
    path = Path(path)
    where = "stdin" if str(path) == "-" else str(path)
    found, angles, data, lines, decimals, text = _read_table(path, options)
    t = data["t"] * TIME_UNITS[options.time_unit]
    _check_limits(data, options, lines, found, angles, where)

    # time: rows a few steps out of order sorted, a longer way back is an error, duplicates
    # dropped
    steps = np.diff(t)
    back = np.flatnonzero(steps < 0)
    if back.size:
        forward = steps[steps > 0]
        typical = float(np.median(forward)) if forward.size else 0.0
        worst = int(back[np.argmin(steps[back])])
        if -steps[worst] > MAX_REORDER_STEPS * typical:
            i = worst + 1
            raise TrajectoryError(
                f"{where}, line {lines[i]}: time goes backwards ({printable(found['t'][2])} = "
                f"{data['t'][i]:g} after {data['t'][i - 1]:g} on line {lines[i - 1]}), more "
                f"than {MAX_REORDER_STEPS} steps of the log: a clock reset or a second "
                f"recording? split the file at line {lines[i]}")
        order = np.argsort(t, kind="stable")
        warnings.warn(
            f"{where}: {back.size} row(s) out of time order (at most "
            f"{-steps[worst] * 1e3:.3g} ms back; first on line {lines[int(back[0]) + 1]}): "
            "sorted by time", stacklevel=2)
        t, lines = t[order], lines[order]
        data = {k: v[order] for k, v in data.items()}
        decimals = [decimals[j] for j in order]
        steps = np.diff(t)
    if t.size < MIN_SAMPLES:
        raise TrajectoryError(
            f"{where}: fewer than {MIN_SAMPLES} samples (got {t.size} data "
            f"row{'s' * (t.size != 1)}): one or two samples hold no motion to cue")
    keep = np.concatenate([[True], steps > 0])
    dropped = int(t.size - keep.sum())
    if dropped:
        first_dup = int(lines[np.flatnonzero(~keep)[0]])
        warnings.warn(
            f"{where}: dropped {dropped} row(s) with a duplicated timestamp (kept the first of "
            f"each; first on line {first_dup})",
            stacklevel=2,
        )
        t = t[keep]
        data = {k: v[keep] for k, v in data.items()}
        decimals = [d for d, k in zip(decimals, keep, strict=True) if k]
        if t.size < MIN_SAMPLES:
            raise TrajectoryError(
                f"{where}: fewer than {MIN_SAMPLES} samples after dropping duplicated "
                f"timestamps (got {t.size})")
    step = float(np.median(np.diff(t)))  # before resampling: a clock in ms gives steps of 10
    if step > MAX_STEP:  # "s", which a gap check would name first
        raise TrajectoryError(
            f"{where}: samples every {step:.4g} s (the median step), slower than one per "
            f"{MAX_STEP:g} s: motion cues (0.1-10 Hz) need a faster log"
            f"{_time_unit_hint(step, options.time_unit)} (see the README's limits)")
    if step < 1.0 / MAX_PLAUSIBLE_SAMPLE_RATE:
        warnings.warn(
            f"{where}: samples every {step:.4g} s (the median step), faster than "
            f"{MAX_PLAUSIBLE_SAMPLE_RATE:g} Hz{_time_unit_hint(step, options.time_unit)}",
            stacklevel=2)
    small = np.flatnonzero(np.diff(t) < MIN_STEP * (1 - 1e-6))  # rounding of printed times
    if small.size:
        i = int(small[0]) + 1
        raise TrajectoryError(
            f"{where}, line {lines[keep][i]}: time step of {t[i] - t[i - 1]:.3g} s after line "
            f"{lines[keep][i - 1]} is below {MIN_STEP:g} s (1 MHz; see the README's limits): is "
            "the time column in seconds, and does its clock keep enough digits?")

    if options.fill_missing:
        data = _fill_missing(t, data, lines[keep] if dropped else lines, options, where)

    # channels in SI
    acc = np.column_stack([data[k] for k in ("fx", "fy", "fz")]) * ACCEL_UNITS[options.accel_unit]
    has_rates = all(k in data for k in ("wx", "wy", "wz"))
    rates = (
        np.column_stack([data[k] if k in data else np.zeros_like(t) for k in ("wx", "wy", "wz")])
        * RATE_UNITS[options.rate_unit]
    )
    euler = None
    if options.angles is not None:
        scale = ANGLE_UNITS[options.angle_unit]
        euler = np.column_stack(
            [data.get(f"angle:{k}", np.zeros_like(t)) * scale for k in ANGLE_NAMES]
        )
        _check_angles(euler, options, where)
        euler[:, 0] = np.unwrap(euler[:, 0])
        euler[:, 2] = np.unwrap(euler[:, 2])

    # uniform time
    grid = _uniform_grid(t, decimals, TIME_UNITS[options.time_unit])
    if grid is None:
        d = np.diff(t)
        _check_resampling(t, lines[keep], options.rate, where)
        arrays = [acc, rates] + ([euler] if euler is not None else [])
        t_new, *arrays = resample(t, *arrays, rate=options.rate)
        filtered = _decimation(float(np.median(d)), options.rate) > 1
        warnings.warn(
            f"{where}: time steps are not uniform ({d.min() * 1e3:.4g} to {d.max() * 1e3:.4g} "
            f"ms); resampled to {options.rate:g} Hz by linear interpolation"
            f"{' and an anti-alias filter' if filtered else ''}",
            stacklevel=2,
        )
        t, acc, rates = t_new, arrays[0], arrays[1]
        if euler is not None:
            euler = arrays[2]
    else:
        t = grid
    dt = (t[-1] - t[0]) / (t.size - 1)
    if dt > MAX_STEP:
        raise TrajectoryError(
            f"{where}: samples every {dt:.4g} s, slower than one per {MAX_STEP:g} s: motion cues "
            f"(0.1-10 Hz) need a faster log{_time_unit_hint(dt, options.time_unit)} (see the "
            "README's limits)")
    if abs(t[0]) > 1e7 * dt:
        warnings.warn(
            f"{where}: timestamps start at {t[0]:.6g} s (an absolute clock?); time re-based to "
            "start at 0",
            stacklevel=2,
        )
        t = np.arange(t.size) * dt

    # body rates from Euler angles where the log has none
    if euler is not None and not has_rates:
        edge = 2 if t.size >= 3 else 1
        euler_rates = np.gradient(euler, t, axis=0, edge_order=edge)
        derived = body_rates_from_euler_rates(euler, euler_rates)
        for j, k in enumerate(("wx", "wy", "wz")):
            if k not in data:
                rates[:, j] = derived[:, j]

    # gravity
    if options.gravity_included:
        f = acc
        _check_gravity_included(f, where)
    else:
        _check_gravity_excluded(acc, where)
        if euler is not None:
            f = acc - body_from_inertial(euler, GRAVITY_INERTIAL)
        else:
            f = acc - GRAVITY_INERTIAL
    _check_magnitudes(f, rates, where)

    if name is None:
        name = "stdin" if str(path) == "-" else (_name_from_comments(text) or path.stem)
    att0 = (0.0, 0.0, 0.0) if euler is None else tuple(float(v) for v in euler[0])
    try:
        return Trajectory(t, f, rates, name=name, initial_attitude=att0)
    except TrajectoryError as exc:  # e.g. rates derived from angles beyond the limits
        src = " (derived from the --angles columns)" if euler is not None else ""
        raise TrajectoryError(f"{where}: {exc}{src}") from None


def _time_unit_hint(step: float, unit: str) -> str:
    """``"; if the time column is in microseconds, give --time-unit us"``: the unit that makes a
    median step of ``step`` s (read in ``unit``) closest to 10 ms (100 Hz, in log scale), or ""
    when that is ``unit`` itself."""
    raw = step / TIME_UNITS[unit]
    best = min(TIME_UNITS, key=lambda u: abs(math.log10(raw * TIME_UNITS[u] / 0.01)))
    if best == unit:
        return ""
    return f"; if the time column is in {_TIME_WORDS[best]}, give --time-unit {best}"


def _check_limits(data, options, lines, found, angles, where):
    """Refuse values beyond the plausible limits (README, "Limits"), naming line and column."""
    acc, rate = ACCEL_UNITS[options.accel_unit], RATE_UNITS[options.rate_unit]
    checks = [("t", TIME_UNITS[options.time_unit], MAX_TIME, "s",
               "an absolute clock in ms, us or ns? give --time-unit ms, us or ns")]
    checks += [(k, acc, MAX_SPECIFIC_FORCE, "m/s^2", "check --accel-unit")
               for k in ("fx", "fy", "fz")]
    checks += [(k, rate, MAX_ANGULAR_VELOCITY, "rad/s", "check --rate-unit")
               for k in ("wx", "wy", "wz")]
    checks += [(f"angle:{k}", ANGLE_UNITS[options.angle_unit], MAX_ANGLE, "rad",
                "check --angle-unit") for k in angles]
    labels = {**{k: v[2] for k, v in found.items()}, **{f"angle:{k}": v[2]
                                                         for k, v in angles.items()}}
    for key, scale, limit, unit, hint in checks:
        if key not in data:
            continue
        big = np.flatnonzero(np.abs(data[key] * scale) > limit)
        if big.size:
            i = int(big[0])
            raise TrajectoryError(
                f"{where}, line {lines[i]}, column {printable(labels[key])!r}: "
                f"{data[key][i]:.4g} is beyond the largest plausible value ({limit:g} {unit}; see "
                f"the README's limits): {hint}")


def _check_resampling(t, lines, rate, where):
    """Refuse to bridge long gaps or to make more than MAX_RESAMPLED samples, before any work
    (:func:`resample` and :func:`read_csv` alike). ``lines``: the file's line of each sample,
    or None for arrays (samples are then named by index)."""
    steps = np.diff(t)
    k = int(np.argmax(steps))
    if steps[k] > MAX_GAP:
        if lines is None:
            at, split = f"{where}, sample {k + 1}", "split the record at the gap"
            since = f"sample {k}"
        else:
            at, since = f"{where}, line {lines[k + 1]}", f"line {lines[k]}"
            split = (f"split the log into two files at line {lines[k + 1]}, or fix its time "
                     "column")
        raise TrajectoryError(
            f"{at}: a gap of {steps[k]:.4g} s in time (from {since}) is longer than the "
            f"{MAX_GAP:g} s that may be bridged by interpolation (see the README's limits): "
            f"{split}")
    span = float(t[-1] - t[0]) * rate
    if not span < MAX_RESAMPLED:
        raise TrajectoryError(
            f"{where}: resampling {t[-1] - t[0]:.4g} s at {rate:g} Hz would make {span:.3g} "
            f"samples, more than {MAX_RESAMPLED:,} (see the README's limits): lower the rate "
            "(--rate), or split the record into shorter ones")


def _check_angles(euler, options, where):
    if options.angle_unit == "rad":
        if np.max(np.abs(euler[:, 1])) > math.pi / 2 + 1e-6 or np.max(
            np.abs(euler[:, [0, 2]])
        ) > 2 * math.pi + 1e-6:
            warnings.warn(
                f"{where}: Euler angles reach {np.max(np.abs(euler)):.4g} rad, beyond the range "
                "of radians (pitch within +-pi/2); are they in degrees? try --angle-unit deg",
                stacklevel=3,
            )


def _check_gravity_included(f, where):
    med = float(np.median(f[:, 2]))
    if 0.8 <= abs(med) <= 1.2:
        warnings.warn(
            f"{where}: median fz is {med:.3g} m/s^2, about 1: is the acceleration in g? "
            "try --accel-unit g",
            stacklevel=3,
        )
    elif abs(med) < 2.0:
        warnings.warn(
            f"{where}: median fz is {med:.3g} m/s^2, near 0, though gravity is taken as included "
            "(at rest fz is -9.81): is it acceleration without gravity? try --no-gravity",
            stacklevel=3,
        )
    elif abs(med - G) < 2.0:
        warnings.warn(
            f"{where}: median fz is {med:.3g} m/s^2, about +g, where z-down axes read -9.81 at "
            "rest: does the log's z axis point up? negate it, e.g. --columns fz=-COLUMN",
            stacklevel=3,
        )


def _check_gravity_excluded(acc, where):
    med = float(np.median(acc[:, 2]))
    if abs(med + G) < 2.0 or abs(med - G) < 2.0:
        warnings.warn(
            f"{where}: median vertical acceleration is {med:.3g} m/s^2, about "
            f"{'-' if med < 0 else '+'}g, though gravity is taken as excluded: the log looks "
            "like specific force already; drop --no-gravity",
            stacklevel=3,
        )


def _check_magnitudes(f, w, where):
    fmax = float(np.max(np.linalg.norm(f, axis=1)))
    if fmax > MAX_PLAUSIBLE_FORCE:
        warnings.warn(
            f"{where}: specific force reaches {fmax:.4g} m/s^2 (more than "
            f"{MAX_PLAUSIBLE_FORCE:g}), usually wrong units: check --accel-unit (m/s2, g, ft/s2)",
            stacklevel=3,
        )
    wmax = float(np.max(np.abs(w)))
    if wmax > MAX_PLAUSIBLE_RATE:
        warnings.warn(
            f"{where}: angular velocity reaches {wmax:.4g} rad/s (more than "
            f"{MAX_PLAUSIBLE_RATE:g}): deg/s read as rad/s? try --rate-unit deg/s",
            stacklevel=3,
        )


def _name_from_comments(text: str) -> str | None:
    """The ``# name: ...`` comment among the lines above the header (from the text already
    read: a FIFO or a device cannot be opened a second time)."""
    for line in text.splitlines():
        s = line.strip()
        if not s:
            continue
        if not s.startswith("#"):
            return None
        body = s.lstrip("#").strip()
        if body.lower().startswith("name:"):
            return printable(body[5:].strip(), 100) or None
    return None


# ----------------------------------------------------------------------------------- writing


def write_csv(path, trajectory: Trajectory) -> None:
    """Write ``trajectory`` as CSV with the canonical columns ``t,fx,fy,fz,wx,wy,wz`` (SI units).

    Two comment lines (``# name: ...`` and the units) precede the header; values are written
    with ``repr`` so :func:`read_csv` gets the same floats back. The text goes to a temporary file
    in the same directory, which then replaces ``path`` atomically: a failure never leaves a
    half-written file.
    """
    if not isinstance(trajectory, Trajectory):
        raise TrajectoryError(f"expected a Trajectory, got {type(trajectory).__name__}")
    path = Path(path)
    data = np.column_stack([trajectory.t, trajectory.specific_force, trajectory.angular_velocity])
    name = " ".join(str(trajectory.name).split())
    lines = [f"# name: {name}",
             "# units: t s; fx fy fz m/s^2 (specific force, body axes x fwd y right z down); "
             "wx wy wz rad/s", ",".join(CANONICAL)]
    lines += [",".join(repr(v) for v in row) for row in data.tolist()]
    atomic_write_text(path, "\n".join(lines) + "\n")
