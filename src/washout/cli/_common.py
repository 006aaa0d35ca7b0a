"""Options and helpers shared by several subcommands (input, parameters, platform, output)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from washout import _io
from washout.cli import UsageError, write_stdout
from washout.params import WashoutParams, load_params
from washout.trajectory import Trajectory

#: Highest sample rate accepted (Hz): a 10 kHz loop is beyond any motion platform's servo rate.
MAX_RATE = 10_000.0


def check_loop_rate(rate: float, option: str = "--rate") -> float:
    """A loop rate of ``run`` or ``stream`` in [1, MAX_RATE] Hz, checked before any work (as
    ``--rate`` of scenarios and resampled logs: below 1 Hz no cue is sampled)."""
    from washout.trajectory import MAX_STEP

    if not (1.0 / MAX_STEP <= rate <= MAX_RATE):
        raise UsageError(f"{option}: expected a rate in [{1.0 / MAX_STEP:g}, {MAX_RATE:g}] Hz, "
                         f"got {rate}")
    return rate


def add_input_options(parser: argparse.ArgumentParser, *, multiple: bool = False) -> None:
    """``--scenario NAME | --input FILE.csv`` and the CSV column, unit and gravity options."""
    from washout import telemetry
    g = parser.add_argument_group("input (one of --scenario or --input)")
    src = g.add_mutually_exclusive_group(required=False)
    src.add_argument("--scenario", metavar="NAME",
                     help="a built-in scenario (see `washout scenarios`)")
    src.add_argument("--input", metavar="FILE.csv", action="append" if multiple else _Once,
                     help="a telemetry CSV" + (" (repeat for several)" if multiple else ""))
    g.add_argument("--columns", metavar="MAP",
                   help="column mapping, e.g. t=Timestamp,fx=accSurge,fy=accSway,fz=accHeave "
                        "(fz=-COL: negated; a name with a comma in double quotes: "
                        "t=\"_totl,time\")")
    g.add_argument("--accel-unit", choices=("m/s2", "g", "ft/s2"), default="m/s2",
                   help="unit of the acceleration columns (default m/s2)")
    g.add_argument("--rate-unit", choices=("rad/s", "deg/s"), default="rad/s",
                   help="unit of the angular-rate columns (default rad/s)")
    g.add_argument("--no-gravity", dest="gravity_included", action="store_false",
                   help="the vertical channel excludes gravity (most game telemetry); "
                        "default: it includes it, fz ~ -9.81 at rest")
    g.add_argument("--angles", metavar="MAP",
                   help="derive rates from logged attitude, e.g. roll=oriRoll,pitch=oriPitch,"
                        "yaw=oriYaw")
    g.add_argument("--angle-unit", choices=("rad", "deg"), default="rad",
                   help="unit of the --angles columns (default rad)")
    g.add_argument("--time-unit", choices=tuple(telemetry.TIME_UNITS), default="s",
                   help="unit of the time column (default s)")
    g.add_argument("--rate", type=float, default=100.0, metavar="HZ",
                   help="sample rate of scenarios and of resampled logs (default 100)")
    g.add_argument("--fill-missing", action="store_true",
                   help="interpolate the empty or NaN cells of a channel in time (channels "
                        "logged slower than the others); default: such a cell is an error")
    if not multiple:  # commands that tune take --seed for the optimizer, --scenario-seed here
        g.add_argument("--seed", type=int, default=None,
                       help="seed of random scenarios (white-noise)")


class _Once(argparse.Action):
    """``store`` that refuses a second value: ``simulate --input a.csv --input b.csv`` read b
    alone, silently."""

    def __call__(self, parser, namespace, values, option_string=None):
        if getattr(namespace, self.dest, None) is not None:
            parser.error(f"{option_string}: given twice; this command reads one (optimize and "
                         "report take several)")
        setattr(namespace, self.dest, values)


def load_trajectories(args) -> list[Trajectory]:
    """The trajectories the input options name (a list, for the ``multiple`` form)."""
    from washout import scenarios, telemetry
    from washout.trajectory import MAX_STEP

    rate = float(args.rate)
    if not (1.0 / MAX_STEP <= rate <= MAX_RATE):
        raise UsageError(f"--rate: expected a rate in [{1.0 / MAX_STEP:g}, {MAX_RATE:g}] Hz, "
                         f"got {args.rate}")
    seed = getattr(args, "scenario_seed", getattr(args, "seed", None))
    if seed is not None and seed < 0:
        raise UsageError(f"seed: expected an integer >= 0, got {seed}")
    if args.scenario:
        return [scenarios.scenario(args.scenario, rate=rate, seed=seed)]
    inputs = args.input
    if not inputs:
        raise UsageError("give --scenario NAME or --input FILE.csv")
    if isinstance(inputs, str):
        inputs = [inputs]
    if list(inputs).count("-") > 1:
        raise UsageError("--input -: standard input can be read once; give the other logs as "
                         "files")
    check_read_once(inputs)
    opts = telemetry.CsvOptions(
        columns=telemetry.parse_mapping(args.columns) if args.columns else {},
        accel_unit=args.accel_unit, rate_unit=args.rate_unit,
        gravity_included=args.gravity_included,
        angles=telemetry.parse_mapping(args.angles) if args.angles else None,
        angle_unit=args.angle_unit, rate=rate, time_unit=args.time_unit,
        fill_missing=args.fill_missing,
    )
    trajectories = [telemetry.read_csv(p, opts) for p in inputs]
    return _distinct_names(trajectories, inputs)


def check_read_once(paths, option: str = "--input") -> None:
    """Refuse a named pipe or device given twice: its second read waits for a writer that has
    already gone, for ever."""
    import os

    from washout._validate import printable

    streams = [os.path.realpath(p) for p in paths if str(p) != "-" and _io._special(Path(p))]
    for p in streams:
        if streams.count(p) > 1:
            raise UsageError(f"{option} {printable(p, 200)}: a named pipe or device can be read "
                             "once; give the other logs as files")


def _distinct_names(trajectories: list[Trajectory], inputs) -> list[Trajectory]:
    """Logs of the same name (``lap1/log.csv`` and ``lap2/log.csv``) renamed by their paths:
    results are keyed by name, and one log's figures replaced the other's silently."""
    import dataclasses

    from washout._validate import printable

    names = [tr.name for tr in trajectories]
    return [dataclasses.replace(tr, name=printable(str(p), 100)) if names.count(tr.name) > 1
            else tr for tr, p in zip(trajectories, inputs, strict=True)]


def add_params_options(parser: argparse.ArgumentParser, default: str = "utias") -> None:
    g = parser.add_argument_group("cueing parameters")
    g.add_argument("--params", default=default, metavar="PRESET|FILE.toml",
                   help=f"utias, simona, improved, or a TOML file (default {default})")
    g.add_argument("--fuzzy", action=argparse.BooleanOptionalAction, default=None,
                   help="switch the fuzzy low-amplitude gain on or off (default: as the "
                        "parameters say)")
    g.add_argument("--translational-order", type=int, choices=(2, 3), default=None,
                   help="override the translational high-pass order")
    g.add_argument("--rotational-order", type=int, choices=(1, 2), default=None,
                   help="override the rotational high-pass order")


def params_from_args(args) -> WashoutParams:
    p = load_params(args.params)
    given = [o for o, v in (("--fuzzy/--no-fuzzy", args.fuzzy),
                            ("--translational-order", args.translational_order),
                            ("--rotational-order", args.rotational_order)) if v is not None]
    if given and p.family is not None and not p.family.uses_classical:  # (they did nothing)
        raise UsageError(f"{given[0]}: the {p.family.section} family does not use the classical "
                         "channels this option changes; drop it, or use a classical set")
    if args.fuzzy is not None:
        p = p.with_fuzzy(args.fuzzy)
    return p.with_orders(args.translational_order, args.rotational_order)


def json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _finite_json(o):
    """Replace non-finite floats (JSON has none) by None, recursively."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _finite_json(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_finite_json(v) for v in o]
    return o


def first_non_finite(obj, *, allow_inf: bool = False, path: str = "") -> str | None:
    """The key path (``metrics.ise.fx``) of the first NaN (or infinity, unless ``allow_inf``)
    in nested dicts, lists and arrays, or None when all are finite."""
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, list | tuple):
        items = enumerate(obj)
    elif isinstance(obj, np.ndarray) and obj.dtype.kind in "fc":
        bad = np.isnan(obj) if allow_inf else ~np.isfinite(obj)
        return f"{path}[{np.argwhere(bad)[0].tolist()}]" if bad.any() else None
    elif isinstance(obj, float | np.floating):
        return path if (math.isnan(obj) or (not allow_inf and math.isinf(obj))) else None
    else:
        return None
    for k, v in items:
        hit = first_non_finite(v, allow_inf=allow_inf, path=f"{path}.{k}" if path else str(k))
        if hit is not None:
            return hit
    return None


def refuse_non_finite(summary: dict, what: str) -> None:
    """Raise :class:`~washout.errors.ParameterError` when a result to be printed or written
    holds NaN, or infinity outside ``params`` and ``constraints`` (where inf means "no limit"):
    such a result would be shown as if it were one."""
    from washout.errors import ParameterError

    for key, allow_inf in (("metrics", False), ("fitness", False), ("utilisation", False),
                           ("pose", False), ("legs", False), ("constraints", True)):
        hit = first_non_finite(summary.get(key), allow_inf=allow_inf, path=key)
        if hit is not None:
            raise ParameterError(
                f"{what}: the result is not finite ({hit} is NaN or infinite): the motion these "
                "parameters command overflows; lower the gains or check the filter values")


def dumps(obj) -> str:
    return json.dumps(_finite_json(json.loads(json.dumps(obj, default=json_default))),
                      indent=2, allow_nan=False)


def print_json(obj) -> None:
    write_stdout(dumps(obj) + "\n")


atomic_write_text = _io.atomic_write_text


def check_output_path(path: str | Path | None, option: str) -> Path | None:
    """Fail early (before any work) unless an output file can be written: its folder exists and
    is writable, it is not a folder, an existing file is writable (``-``, a device or a FIFO:
    written in place). The message names the path as given."""
    if path is None:
        return None
    p = Path(path)
    if str(path) == "":
        raise UsageError(f"{option}: expected a file name, got an empty string")
    try:
        _io.check_writable(path)
    except OSError as exc:
        raise UsageError(f"{option}: cannot write {path}: {exc.strerror}") from None
    return p


#: Most worker processes accepted by --workers (-1: one per CPU).
MAX_WORKERS = 256


def check_workers(workers: int) -> int:
    """``--workers``: -1 or 1 to MAX_WORKERS, checked before any work."""
    if not (workers == -1 or 1 <= workers <= MAX_WORKERS):
        raise UsageError(f"--workers: expected 1 to {MAX_WORKERS} processes, or -1 for one per "
                         f"CPU, got {workers}")
    return workers


#: Shortest trajectory worth tuning on, s: the slowest default washout pole (omega_b = 0.5
#: rad/s) has a time constant of 2 s, and a shorter record cannot show a washout back to rest.
MIN_TUNING_DURATION = 5.0


def warn_short_training(trajectories) -> None:
    """Warn of a trajectory too short to tune on (a 3-row log tuned to J = 1e-11)."""
    import warnings

    from washout._validate import printable

    for t in trajectories:
        if t.duration < MIN_TUNING_DURATION:
            warnings.warn(
                f"{printable(t.name, 100)} lasts {t.duration:.3g} s, shorter than the "
                f"{MIN_TUNING_DURATION:g} s a washout needs to show (its slowest default "
                "time constant is 2 s): tuned on it, the parameters are not judged on what "
                "they do after the onset", stacklevel=2)


def same_samples(a: Trajectory, b: Trajectory) -> bool:
    """Whether two trajectories hold the same samples (time from their start, channels)."""
    import numpy as np

    return a.n == b.n and np.array_equal(a.channels(), b.channels()) and \
        np.array_equal(a.t - a.t[0], b.t - b.t[0])


def check_held_out(trained: list, held_out: list, option: str) -> None:
    """Refuse a held-out trajectory that is one tuned on (the same samples: the same file given
    twice, or a copy), which would be reported as out of sample."""
    from washout._validate import printable

    for h in held_out:
        for t in trained:
            if same_samples(h, t):
                raise UsageError(
                    f"{option} {printable(h.name, 100)}: the same samples as "
                    f"{printable(t.name, 100)}, which is tuned on, so it would be scored as out "
                    "of sample without being so; hold out another log")


def check_distinct(outputs: dict, inputs: dict) -> None:
    """Refuse two outputs naming the same file, or an output that would replace an input
    (``{option: path or None}`` each; links followed)."""
    import os

    seen: dict[str, str] = {}
    for option, path in inputs.items():
        if path is not None and str(path) != "-" and Path(path).is_file():
            seen.setdefault(os.path.realpath(path), option)
    for option, path in outputs.items():
        if path is None or _io.is_stdout(path):
            continue
        real = os.path.realpath(path)
        if real in seen and Path(real).exists() and not Path(real).is_file():
            continue  # a device or FIFO may take several streams
        if real in seen:
            raise UsageError(f"{option} {path}: the same file as {seen[real]}; give another "
                             "name (nothing would be left of the first)")
        seen[real] = option


def check_output_dir(path: str | Path, option: str) -> Path:
    """Fail early unless ``path`` is a writable folder, or one that can be created (with its
    parents) in a writable folder."""
    import os

    p = Path(path)
    if str(path) == "":
        raise UsageError(f"{option}: expected a folder name, got an empty string")
    if p.exists() and not p.is_dir():
        raise UsageError(f"{option}: {path} exists and is not a folder")
    target = p.absolute()
    while not target.exists() and target != target.parent:  # created with its parents
        target = target.parent
    if not target.is_dir():
        raise UsageError(f"{option}: cannot create {path}: {target} is not a folder")
    if not os.access(target, os.W_OK | os.X_OK):
        raise UsageError(f"{option}: cannot write in {target}: permission denied")
    return p


def check_plot_path(path: str | Path | None, option: str = "--plot") -> Path | None:
    """:func:`check_output_path` and a file extension matplotlib can write (png, pdf, svg...),
    checked before any work so that no other output is replaced first (``-``, a device or a
    FIFO without one gets PNG)."""
    p = check_output_path(path, option)
    if p is None:
        return None
    from matplotlib.figure import Figure

    kinds = Figure().canvas.get_supported_filetypes()
    ext = p.suffix.lower().lstrip(".")
    stream = _io.is_stdout(path) or (p.exists() and not p.is_file())
    if ext not in kinds and not stream:  # a stream without an extension gets PNG
        raise UsageError(f"{option}: cannot tell the figure format of {path!s} from its "
                         f"extension: expected one of {', '.join('.' + k for k in sorted(kinds))}")
    return p


def add_platform_option(parser: argparse.ArgumentParser, default: str | None = "research") -> None:
    parser.add_argument(
        "--platform", default=default, metavar="PRESET|FILE.toml",
        help=f"research, diy, or a TOML file (default {default}); 'none' for no platform")


def platform_from_args(args):
    from washout.platform import load_platform

    spec = args.platform
    if spec is None or str(spec).lower() == "none":
        return None
    return load_platform(spec)


def progress_bar(args, total: int, desc: str | None = None):
    """A tqdm bar on stderr and its ``update(nfev, total, best, feasible)`` callback, or
    ``(None, None)`` when stderr is not a terminal, or with ``--json`` or ``--quiet``."""
    if args.json or getattr(args, "quiet", False) or not sys.stderr.isatty():
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=total, unit="eval", file=sys.stderr, dynamic_ncols=True, desc=desc)

    def update(nfev, _total, best, feasible):
        bar.update(nfev - bar.n)
        bar.set_postfix_str(f"best {best:.4g} {'feasible' if feasible else 'infeasible'}")

    return bar, update
