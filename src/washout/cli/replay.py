"""``washout replay``: send a recorded log (or a built-in scenario) as a sim's packets, in time.

::

    washout replay LOG.csv --to udp://127.0.0.1:5300 --format forza [--speed 1.0]
    washout replay --scenario braking --to udp://127.0.0.1:5300 --format f1 \\
                   --stall 5:2 --garbage 0.02

The log is read as ``washout simulate`` reads it (the same column, unit and gravity options)
and resampled at ``--rate`` (the packet rate, default 100 Hz); each sample is sent as one packet
of ``--format`` (:mod:`washout.packets`, ``encode``) on deadlines of the log's own time divided
by ``--speed``. A rig can thus be tested without the game. ``--stall AT:SECONDS`` stops sending
for a while (the loop must wash out and come back), ``--garbage FRACTION`` adds that share of
random-byte packets (the loop must drop them), ``--loop N`` repeats the log. ``--json`` prints a
summary at the end.
"""

from __future__ import annotations

import time

import numpy as np

from washout.cli import UsageError, _common


def register(sub) -> None:
    p = sub.add_parser(
        "replay",
        help="send a recorded log as a sim's telemetry packets, in real time",
        description="Send a telemetry log (or --scenario) as UDP packets of a sim's format at "
                    "the pace of its time stamps, to test a rig (washout run) without the game.",
    )
    p.add_argument("log", nargs="?", metavar="LOG.csv", help="the log to send")
    _common.add_input_options(p)
    p.add_argument("--to", required=True, metavar="udp://HOST:PORT",
                   help="where to send the packets")
    p.add_argument("--format", default="csv", metavar="NAME",
                   help="csv, flightgear, xplane, outsim, f1, forza (default csv)")
    p.add_argument("--fields", default=None, metavar="LIST",
                   help="csv: fields per datagram (default fx,fy,fz,wx,wy,wz, as run reads "
                        "them; t,seq,fx,fy,fz,wx,wy,wz on both sides lets run check order "
                        "and time)")
    p.add_argument("--speed", type=float, default=1.0, help="time scale (default 1: real time)")
    p.add_argument("--stall", action="append", default=[], metavar="AT:SECONDS",
                   help="stop sending at log time AT for SECONDS (repeatable)")
    p.add_argument("--garbage", type=float, default=0.0, metavar="FRACTION",
                   help="add this share of random-byte packets (default 0)")
    p.add_argument("--loop", type=int, default=1, metavar="N", help="send the log N times")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=run)


def _stalls(specs) -> list[tuple[float, float]]:
    out = []
    for s in specs:
        try:
            at, dur = (float(x) for x in s.split(":"))
        except ValueError:
            raise UsageError(f"--stall: expected AT:SECONDS, got {s!r}") from None
        if not (at >= 0 and dur > 0):
            raise UsageError(f"--stall: expected AT >= 0 and SECONDS > 0, got {s!r}")
        out.append((at, dur))
    return out


def run(args) -> int:
    from washout import links
    from washout.packets import get_format
    from washout.packets.csvline import DEFAULT_FIELDS

    if args.log is not None:
        if args.input or args.scenario:
            raise UsageError("replay: give LOG.csv, --input or --scenario, not several")
        args.input = args.log
    if not (args.speed > 0):
        raise UsageError(f"--speed: expected a number > 0, got {args.speed}")
    if not (0 <= args.garbage < 1):
        raise UsageError(f"--garbage: expected a fraction in [0, 1), got {args.garbage}")
    if args.loop < 1:
        raise UsageError(f"--loop: expected an integer >= 1, got {args.loop}")
    stalls = _stalls(args.stall)
    host, port = links.parse_udp(args.to)
    opts = {}
    if args.format == "csv":
        opts["fields"] = args.fields or ",".join(DEFAULT_FIELDS)  # run's default too
    elif args.fields is not None:
        raise UsageError("--fields applies to --format csv only")
    fmt = get_format(args.format, **opts)
    tr = _common.load_trajectories(args)[0]
    f, w = tr.specific_force, tr.angular_velocity
    t = tr.t - tr.t[0]
    period = (t[-1] + (t[1] - t[0])) if t.size > 1 else 1.0
    rng = np.random.default_rng(args.seed if getattr(args, "seed", None) is not None else 0)
    sink = links.UdpOutput(host, port)
    sent = garbage = skipped = 0
    start = time.monotonic()
    try:
        for rep in range(args.loop):
            for k in range(t.size):
                tk = t[k] + rep * period
                if any(at <= tk < at + dur for at, dur in stalls):
                    skipped += 1
                    continue
                due = start + tk / args.speed
                wait = due - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                seq = rep * t.size + k + 1
                sink.write(fmt.encode(f[k], w[k], t=float(tk), seq=seq))
                sent += 1
                if args.garbage and rng.random() < args.garbage:
                    sink.write(rng.bytes(int(rng.integers(1, 200))))
                    garbage += 1
    except KeyboardInterrupt:
        pass
    finally:
        sink.close()
    if args.json:
        _common.print_json({"sent": sent, "garbage": garbage, "stalled": skipped,
                            "seconds": time.monotonic() - start, "format": args.format,
                            "to": args.to})
    return 0
