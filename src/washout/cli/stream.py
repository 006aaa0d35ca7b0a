"""``washout stream``: the real-time loop on a pipe, from telemetry lines to actuator lengths.

``stream`` is ``washout run --input - --output -`` driven by its input instead of a clock: one
output line per input line, computed as soon as the line arrives (a pipe delivers at its own
pace), through the same pipeline as ``run`` (:class:`~washout.realtime.MotionPipeline`: the
washout, the safety limiter and the envelope stage, :mod:`washout.envelope`)::

    my-telemetry-reader | washout stream --params tuned.toml --platform rig.toml --rate 1000

The first line is a header naming the columns ``fx fy fz wx wy wz`` (any order, read exactly as
``washout simulate`` reads a CSV header: a UTF-8 byte-order mark is accepted, a column named
twice is an error; other columns, ``t`` among them, are ignored; SI units, specific force with
gravity). After that a line that cannot be read, or holds NaN, is *not* an error: like a
dropped packet it is handed to the loop as bad input (held for ``--hold`` s, then treated as
rest: :mod:`washout.realtime`), and its output line says ``input_ok = 0``. Output columns:
``leg1 .. leg6`` (m), or ``x y z roll pitch yaw``, then ``limited`` (the limiter or the envelope
acted) and ``input_ok`` (0/1). Lines are read in blocks of whatever has arrived; a block is
parsed in bulk (numpy), stepped in one compiled call
(:meth:`~washout.realtime.MotionPipeline.step_rows`, equal to a step per line) and answered in
one write, so a fast producer is not slowed by a call and a write per line, and a line that
arrives alone is still answered at once.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import sys

from washout.cli import UsageError, _common
from washout.conventions import DOF_NAMES, POSE_NAMES

#: Bytes read at a time (whatever has arrived, up to this).
BLOCK = 1 << 16
#: Longest line kept (bytes): a telemetry line is about a hundred. A longer one (``/dev/zero``,
#: a binary stream) is one bad line, its bytes dropped as they arrive until its newline, so
#: memory stays bounded and the work per byte constant.
MAX_LINE = 1 << 16
#: What an over-long line is handed on as: a line no reader accepts (a bad sample; as the
#: header, refused by name).
_TOO_LONG = "\0line longer than 64 kB"
#: Blocks of at least this many lines are parsed in bulk (numpy).
BATCH = 8
_NAN6 = (math.nan,) * 6


def register(sub) -> None:
    p = sub.add_parser(
        "stream",
        help="run the real-time loop on a pipe: telemetry lines in, leg lengths out",
        description="Read fx,fy,fz,wx,wy,wz lines (with a header) and write one line of leg "
                    "lengths (or pose) per sample, through the washout, the safety limiter, "
                    "the motion envelope and inverse kinematics. Bad lines are held, then "
                    "treated as rest.",
    )
    _common.add_params_options(p)
    _common.add_platform_option(p)
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ",
                   help="loop rate of the input samples (default 1000)")
    p.add_argument("--input", default="-", metavar="FILE", help="input file (default stdin)")
    p.add_argument("--output", choices=("legs", "pose"), default="legs",
                   help="what to write per sample (default legs)")
    p.add_argument("--hold", type=float, default=0.1, metavar="S",
                   help="how long bad input holds the last good sample before rest (default 0.1)")
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from washout.realtime import MotionPipeline

    _common.check_loop_rate(args.rate)
    if not (args.hold >= 0):
        raise UsageError(f"--hold: expected a time >= 0 s (inf: hold forever), got {args.hold}")
    platform = _common.platform_from_args(args)
    if platform is None:
        raise UsageError("stream: a platform is needed (its limits guard the actuators)")
    dt = 1.0 / args.rate
    loop = MotionPipeline(_common.params_from_args(args), platform, dt, hold_time=args.hold)
    if args.input == "-":
        fd, close = None, False
        read = _reader(sys.stdin)
    else:
        try:
            fd, close = os.open(args.input, os.O_RDONLY), True
            if os.path.isdir(args.input):
                os.close(fd)
                raise IsADirectoryError(21, "Is a directory")
        except OSError as exc:
            raise UsageError(f"--input {args.input}: cannot read ({exc.strerror})") from None
        read = _reader(fd)
    out = sys.stdout
    try:
        lines = _lines(read)
        idx, delim, first = _header(lines)
        names = [f"leg{i}" for i in range(1, 7)] if args.output == "legs" else list(POSE_NAMES)
        out.write(",".join([*names, "limited", "input_ok"]) + "\n")
        out.flush()
        row = ",".join(["%.9g"] * 6) + ",%d,%d\n"
        legs = args.output == "legs"
        n_lines = n_bad = 0
        for block in itertools.chain([first], lines):
            if len(block) < BATCH:  # a line that arrives alone is answered at once, as is
                X = [_parse(line, delim, idx) for line in block]
            else:
                X = _parse_block(block, delim, idx)
            pose, L, lim, ok = loop.step_rows(X)  # the pipeline's stages, envelope included
            V = np.column_stack([L if legs else pose, lim, ok])
            out.write((row * len(V)) % tuple(V.ravel().tolist()))  # one string, one write
            out.flush()
            if not n_bad and not np.all(ok):  # once: a wrong delimiter makes every line bad
                k = int(np.argmin(ok))
                _warn(f"sample {n_lines + k + 1} ({_shown(block[k])}) could not be used (not "
                      f"{len(DOF_NAMES)} numbers, NaN, or beyond the limits): held, then rest; "
                      "later ones are flagged input_ok = 0")
            n_lines += len(block)
            n_bad += len(block) - int(np.count_nonzero(ok))
    except BrokenPipeError:  # the reader went away: stop quietly
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        return 0
    finally:
        if close:
            os.close(fd)
    if n_bad:
        _warn(f"{n_bad} of {n_lines} samples could not be used (input_ok = 0)")
    return 0


def _warn(text: str) -> None:
    import warnings

    warnings.warn(text, stacklevel=3)


def _shown(line: str) -> str:
    from washout._validate import printable

    return repr(printable(line, 40))


def _parse(line: str, delim: str, idx) -> tuple:
    """The six DOF values of one line, or NaN (a bad line is bad input, not an error)."""
    try:
        c = line.split(delim)
        return tuple(float(c[i]) for i in idx)
    except (ValueError, IndexError):
        return _NAN6


def _parse_block(block: list[str], delim: str, idx):
    """:func:`_parse` of every line, in bulk when every line has the same number of fields
    and all of them read as numbers (numpy's parser; not for a tab, which numpy's separator
    matching would equate with any white space); line by line otherwise."""
    import warnings

    import numpy as np

    n = block[0].count(delim)
    if delim != "\t" and n >= max(idx) and all(line.count(delim) == n for line in block):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # numpy warns when it stops at a bad field
                A = np.fromstring(delim.join(block), sep=delim)
        except (ValueError, DeprecationWarning):
            A = None
        if A is not None and A.size == len(block) * (n + 1):
            return A.reshape(len(block), n + 1)[:, idx]
    return np.array([_parse(line, delim, idx) for line in block], dtype=float)


def _reader(src):
    """``read(n) -> bytes`` returning what has arrived (at most n, b"" at the end) for a file
    descriptor or a stream (a real pipe is read with os.read, no line-by-line buffering)."""
    if isinstance(src, int):
        return lambda n: os.read(src, n)
    try:
        fd = src.fileno()
    except (AttributeError, OSError, ValueError):
        fd = None
    if fd is not None:
        return lambda n: os.read(fd, n)
    return lambda n: src.read(n).encode("utf-8", errors="replace")  # e.g. a StringIO


def _lines(read):
    """Blocks of complete, non-blank, non-comment lines (str) as they arrive from ``read``; a
    bad byte is a bad line, not the end, and a line longer than :data:`MAX_LINE` is one bad
    line (:data:`_TOO_LONG`). Yields non-empty lists."""
    rest = b""
    skipping = False  # inside an over-long line: drop bytes up to its newline
    while True:
        data = read(BLOCK)
        if not data:
            if rest.strip():
                yield _keep(rest)
            return
        if skipping:
            cut = data.find(b"\n")
            if cut < 0:
                continue
            data, skipping = data[cut + 1:], False
        data = rest + data
        cut = data.rfind(b"\n")
        block = _keep(data[:cut]) if cut >= 0 else []
        rest = data[cut + 1:]
        if len(rest) > MAX_LINE:
            rest, skipping = b"", True
            block.append(_TOO_LONG)
        if block:
            yield block


def _keep(raw: bytes) -> list[str]:
    """The lines of ``raw`` (decoded at once; a bad byte is replaced) but blanks and comments."""
    return [s for s in raw.decode("utf-8", errors="replace").split("\n")
            if (t := s.strip()) and t[0] != "#"]


def _header(lines) -> tuple[list[int], str, list[str]]:
    """The DOF columns and delimiter named by the first line, and the lines after it."""
    from washout.packets import PacketError
    from washout.packets.csvline import read_header

    for block in lines:
        if block[0] == _TOO_LONG:
            raise UsageError(f"stream: the first line is longer than {MAX_LINE // 1024} kB: not "
                             "a header (expected fx,fy,fz,wx,wy,wz)")
        try:
            delim, cols = read_header(block[0])
        except PacketError as exc:
            raise UsageError(f"stream: {exc}") from None
        return [cols[d] for d in DOF_NAMES], delim, block[1:]
    raise UsageError("stream: empty input (expected a header line fx,fy,fz,wx,wy,wz)")
