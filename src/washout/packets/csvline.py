"""``csv``: one line (or one datagram) of numbers in ``--fields`` order, in our axes and SI.

The fields are ``fx fy fz`` (specific force, m/s^2, body axes x forward, y right, z down,
gravity included) and ``wx wy wz`` (body rates, rad/s), in any order, optionally with ``t``
(the sample's time, s) and ``seq`` (an integer that increases by packet). Default
``fx,fy,fz,wx,wy,wz``. No conversion: this is the format of our own logs.
"""

from __future__ import annotations

import math

from washout.conventions import DOF_NAMES
from washout.errors import TrajectoryError
from washout.packets import Format, PacketError, Sample
from washout.telemetry import _sniff_delimiter, channel_columns, parse_header

DEFAULT_FIELDS = DOF_NAMES
_ALLOWED = (*DOF_NAMES, "t", "seq")


def parse_fields(spec) -> tuple[str, ...]:
    """``"t,fx,..."`` or a sequence -> the field names, checked (all six DOF, no repeats)."""
    names = [n.strip().lower() for n in (spec.split(",") if isinstance(spec, str) else spec)]
    bad = [n for n in names if n not in _ALLOWED]
    if bad:
        raise PacketError(f"fields: unknown field {bad[0]!r} (expected {', '.join(_ALLOWED)})")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise PacketError(f"fields: duplicate field {dup[0]!r}")
    missing = [d for d in DOF_NAMES if d not in names]
    if missing:
        raise PacketError(f"fields: missing {', '.join(missing)} (all of "
                          f"{','.join(DOF_NAMES)} are needed)")
    return tuple(names)


def read_header(line) -> tuple[str, dict[str, int]]:
    """A header line -> ``(delimiter, {name: column})`` for the DOF and ``t``/``seq``.

    Read exactly as ``washout simulate`` reads a CSV header: :func:`washout.telemetry.parse_header`
    (UTF-8 byte-order mark dropped, delimiter ``,`` ``;`` tab or ``|`` sniffed, a header of
    numbers or a column named twice refused) and :func:`washout.telemetry.channel_columns`
    (exact name, then any case). ``t`` (or ``time``) and ``seq`` are optional; other columns
    are ignored.
    """
    if isinstance(line, bytes):
        line = line.decode("utf-8", errors="replace")
    try:
        names = parse_header(line, source="header")
        found = dict(zip(DOF_NAMES, channel_columns(names, DOF_NAMES, source="header"),
                         strict=True))
    except TrajectoryError as exc:
        raise PacketError(str(exc)) from None
    for key, aliases in (("t", ("t", "time")), ("seq", ("seq",))):
        for alias in aliases:
            hits = [i for i, n in enumerate(names) if n.lower() == alias]
            if hits:
                found[key] = hits[0]
                break
    return _sniff_delimiter(line.lstrip("\ufeff")), found


class CsvFormat(Format):
    name = "csv"
    text = True

    def __init__(self, fields=DEFAULT_FIELDS):
        self.fields = parse_fields(fields)
        self.delimiter = ","
        self._ncols = len(self.fields)
        self._exact = True
        self._set({n: i for i, n in enumerate(self.fields)})

    def _set(self, cols: dict[str, int]) -> None:
        self._idx = [cols[d] for d in DOF_NAMES]
        self._t = cols.get("t")
        self._seq = cols.get("seq")
        self._used = tuple(cols.values())

    @classmethod
    def from_header(cls, line) -> CsvFormat:
        """The format a header line describes (:func:`read_header`); lines may carry more
        columns than it uses."""
        delim, cols = read_header(line)
        self = cls()
        self.delimiter = delim
        self._set(cols)
        self._ncols = max(cols.values()) + 1
        self._exact = False
        self.fields = tuple(sorted(cols, key=cols.get))
        return self

    def parse(self, data: bytes) -> Sample:
        try:  # only the columns used are read: a log's other columns may hold text (a gear)
            cells = data.decode("utf-8").strip().split(self.delimiter)
            if len(cells) != self._ncols and (self._exact or len(cells) < self._ncols):
                raise ValueError
            v = {k: float(cells[k]) if cells[k].strip() else math.nan for k in self._used}
        except (UnicodeDecodeError, ValueError):
            raise PacketError(f"csv: expected {self._ncols} numbers "
                              f"({','.join(self.fields)}), got {data[:40]!r}") from None
        i = self._idx
        seq = None
        if self._seq is not None:
            s = v[self._seq]
            if not (math.isfinite(s) and s == int(s)):
                raise PacketError(f"csv: seq must be an integer, got {s!r}")
            seq = int(s)
        return Sample((v[i[0]], v[i[1]], v[i[2]]), (v[i[3]], v[i[4]], v[i[5]]),
                      None if self._t is None else v[self._t], seq)

    def encode(self, f, w, *, t=0.0, seq=0) -> bytes:
        d = dict(zip(DOF_NAMES, (*f, *w), strict=True), t=t, seq=seq)
        return (",".join(repr(float(d[n])) if n != "seq" else str(int(seq))
                         for n in self.fields) + "\n").encode()


FORMAT = CsvFormat
