"""``washout run``: the clocked real-time loop, from a sim's telemetry to the actuators.

::

    washout run --input udp://0.0.0.0:20777 --format f1 \\
                --output serial:///dev/ttyUSB0?baud=115200 \\
                --output-format binary --binary-type u16 --params tuned.toml --platform rig.toml

One command per tick at ``--rate`` on the loop's own monotonic clock, from the freshest valid
input sample; states ``parked engaging running washout parking`` (:mod:`washout.loop`); every
command inside the motion envelope (:mod:`washout.envelope`). SIGINT, SIGTERM or the end of the
input park the platform, then the command exits 0. ``--stats`` prints a JSON summary (ticks,
missed deadlines, packets, invalid packets by reason, jitter, CPU) on stderr at the end.
"""

from __future__ import annotations

import json
import sys

from washout.cli import UsageError, _common

OUTPUT_FORMATS = ("csv", "binary")


def add_loop_options(p, *, rate_default: float) -> None:
    _common.add_params_options(p)
    _common.add_platform_option(p)
    p.add_argument("--rate", type=float, default=rate_default, metavar="HZ",
                   help=f"loop rate (default {rate_default:g})")
    p.add_argument("--format", default="csv", metavar="NAME",
                   help="telemetry format: csv, flightgear, xplane, outsim, f1, forza "
                        "(default csv)")
    p.add_argument("--fields", default=None, metavar="LIST",
                   help="csv: the fields of each line/datagram in order (default "
                        "fx,fy,fz,wx,wy,wz; t and seq may be added)")


def register(sub) -> None:
    p = sub.add_parser(
        "run",
        help="the clocked real-time loop: sim telemetry in, one actuator command per tick out",
        description="Run the washout on its own clock at --rate: read telemetry packets "
                    "(--input, --format), write one command per tick (--output) with the "
                    "state, the pose and the leg lengths, inside the motion envelope.",
    )
    add_loop_options(p, rate_default=500.0)
    p.add_argument("--input", required=True, metavar="SRC",
                   help="udp://HOST:PORT (listen), - (stdin) or a file")
    p.add_argument("--output", default="-", metavar="DST",
                   help="udp://HOST:PORT, serial:///dev/ttyX?baud=115200 or - (default -)")
    p.add_argument("--output-format", choices=OUTPUT_FORMATS, default="csv",
                   help="csv (a header, then t,state,in_seq,pose,legs,limited,input_ok) or "
                        "binary (see --binary-*)")
    p.add_argument("--binary-fields", default="leg1,leg2,leg3,leg4,leg5,leg6", metavar="LIST",
                   help="binary: output columns in frame order (default the six legs)")
    p.add_argument("--binary-type", default="u16",
                   help="binary: u8 u16 u32 i16 i32 (scaled to the range) or f32 f64 (SI)")
    p.add_argument("--byte-order", choices=("little", "big"), default="little")
    p.add_argument("--binary-prefix", default="", metavar="HEX",
                   help="binary: bytes before each frame, in hex (e.g. ffff)")
    p.add_argument("--binary-suffix", default="", metavar="HEX",
                   help="binary: bytes after each frame, in hex (e.g. 0d0a)")
    p.add_argument("--timeout", type=float, default=0.1, metavar="S",
                   help="input older than this is stale: washout state (default 0.1)")
    p.add_argument("--hold", type=float, default=0.5, metavar="S",
                   help="a stale input holds the pose this long before the return to "
                        "neutral (default 0.5)")
    p.add_argument("--resume", type=float, default=1.0, metavar="S",
                   help="ramp of the limits when input comes back (default 1)")
    p.add_argument("--gentle", type=float, default=0.8, metavar="FRACTION",
                   help="engage, return and park at this fraction of the perception "
                        "thresholds (default 0.8)")
    p.add_argument("--park", type=float, default=None, metavar="Z",
                   help="park height, m below neutral (default: as low as the platform goes)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="file input: play its time stamps this much faster (default 1)")
    p.add_argument("--seconds", type=float, default=None, metavar="S",
                   help="park and stop after this long (default: run until stopped)")
    p.add_argument("--spin", type=float, default=None, metavar="S",
                   help="sleep until S before each deadline, then busy-wait to it "
                        "(default washout.loop.DEFAULT_SPIN, 0.0002; 0 only sleeps)")
    p.add_argument("--priority", type=int, default=None, metavar="N",
                   help="run under SCHED_FIFO at priority N (1-99; needs the right, e.g. "
                        "root or CAP_SYS_NICE): far less jitter on a busy machine")
    p.add_argument("--cpus", default=None, metavar="LIST",
                   help="pin the loop to these CPUs (e.g. 1 or 2,3; an isolated core is best)")
    p.add_argument("--lock-memory", action="store_true",
                   help="mlockall: keep the process in RAM (root, CAP_IPC_LOCK or ulimit -l)")
    p.add_argument("--stats", action="store_true", help="print a JSON summary on stderr")
    p.set_defaults(func=run)


def tune(args) -> None:
    """--priority, --cpus, --lock-memory (and the timer slack): a warning for what the system
    does not permit; the loop then runs without it."""
    import warnings

    from washout.loop import tune_process

    if args.priority is not None and not 1 <= args.priority <= 99:
        raise UsageError(f"--priority: expected 1 to 99, got {args.priority}")
    cpus = None
    if args.cpus is not None:
        try:
            cpus = [int(c) for c in args.cpus.split(",")]
        except ValueError:
            raise UsageError(f"--cpus: expected CPU numbers like 1 or 2,3, got "
                             f"{args.cpus!r}") from None
        if min(cpus) < 0:
            raise UsageError(f"--cpus: expected CPU numbers >= 0, got {args.cpus!r}")
    for problem in tune_process(priority=args.priority, cpus=cpus,
                                lock_memory=args.lock_memory):
        warnings.warn(f"{problem}; running without it", stacklevel=2)


def check_rate(args) -> None:
    _common.check_loop_rate(args.rate)


def make_format(args):
    from washout.packets import get_format

    opts = {}
    if args.fields is not None:
        if args.format != "csv":
            raise UsageError("--fields applies to --format csv only")
        opts["fields"] = args.fields
    return get_format(args.format, **opts)


def need_platform(args):
    platform = _common.platform_from_args(args)
    if platform is None:
        raise UsageError(f"{args.command}: a platform is needed (its limits guard the "
                         f"actuators)")
    return platform


def _hex(text: str, option: str) -> bytes:
    try:
        return bytes.fromhex(text)
    except ValueError:
        raise UsageError(f"{option}: expected hex bytes (e.g. ffff), got {text!r}") from None


def run(args) -> int:
    from washout import links
    from washout.loop import DEFAULT_SPIN, BinaryEncoder, Controller, CsvEncoder, run_clocked

    check_rate(args)
    for name in ("timeout", "speed"):
        v = getattr(args, name)
        if not (v > 0):
            raise UsageError(f"--{name}: expected a number > 0, got {v}")
    if args.spin is None:
        args.spin = DEFAULT_SPIN
    for name in ("hold", "resume", "spin"):
        v = getattr(args, name)
        if not (v >= 0):
            raise UsageError(f"--{name}: expected a time >= 0 s, got {v}")
    if not (0 < args.gentle <= 1):
        raise UsageError(f"--gentle: expected a fraction in (0, 1], got {args.gentle}")
    if args.seconds is not None and not (args.seconds > 0):
        raise UsageError(f"--seconds: expected a time > 0 s, got {args.seconds}")
    platform = need_platform(args)
    params = _common.params_from_args(args)
    fmt = make_format(args)
    if args.output_format == "csv":
        encoder = CsvEncoder()
    else:
        encoder = BinaryEncoder(platform, tuple(args.binary_fields.split(",")),
                                args.binary_type, args.byte_order,
                                _hex(args.binary_prefix, "--binary-prefix"),
                                _hex(args.binary_suffix, "--binary-suffix"))
    controller = Controller(params, platform, 1.0 / args.rate, timeout=args.timeout,
                            hold=args.hold, resume=args.resume, gentle=args.gentle,
                            park=args.park)
    holder = _FormatHolder(fmt)
    header_hook = None
    if fmt.name == "csv" and args.fields is None and not args.input.startswith("udp:"):
        header_hook = holder.header

    def time_of(line):
        try:
            return holder.fmt.parse(line).t
        except ValueError:
            return None

    tune(args)
    source = links.open_input(args.input, time_of=time_of, speed=args.speed)
    try:
        sink = links.open_output(args.output)
    except BaseException:
        source.close()
        raise
    try:
        stats = run_clocked(controller, source, sink, holder, encoder, rate=args.rate,
                            max_seconds=args.seconds, spin=args.spin, header_hook=header_hook,
                            record_jitter=args.stats)
    except BrokenPipeError:
        return 0
    finally:
        source.close()
        sink.close()
    if args.stats:
        sys.stderr.write(json.dumps(stats.to_dict()) + "\n")
    if stats.invalid:
        import warnings

        n = sum(stats.invalid.values())
        why = ", ".join(f"{k} {v}" for k, v in sorted(stats.invalid.items()))
        warnings.warn(f"{n} of {stats.packets} packets were dropped ({why})"
                      + ("; check --format and --fields" if 2 * n > stats.packets else ""),
                      stacklevel=1)
    return 0


class _FormatHolder:
    """The format in use: a first text line naming columns replaces the csv default."""

    def __init__(self, fmt):
        self.fmt = fmt
        self.name = fmt.name
        self.warned = False

    def parse(self, data):
        try:
            return self.fmt.parse(data)
        except ValueError as exc:
            if not self.warned:  # once: a wrong --format or --fields drops every packet
                self.warned = True
                import warnings

                from washout._validate import printable

                warnings.warn(f"a packet could not be read as {self.fmt.name} "
                              f"({printable(exc, 160)}); such packets are dropped (the pose "
                              "holds, then returns to neutral) and counted: --stats",
                              stacklevel=2)
            raise

    def header(self, payload) -> bool:
        """True (and the columns set) when ``payload`` is a header line, not data."""
        from washout.packets.csvline import CsvFormat

        try:
            self.fmt.parse(payload)
            return False
        except ValueError:
            pass
        try:
            self.fmt = CsvFormat.from_header(payload)
        except ValueError:
            return False  # not a header either: a bad first line, dropped as such
        return True
