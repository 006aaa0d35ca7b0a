"""``washout simulate``: run the cueing algorithm and the perception models over a trajectory."""

from __future__ import annotations

import contextlib
import io
import sys
import warnings

import numpy as np

from washout import _io
from washout.cli import UsageError, _common
from washout.conventions import DOF_NAMES, F_REST, POSE_NAMES


def register(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="run the washout algorithm over a trajectory and judge the occupant's perception",
        description="Run the washout algorithm over a built-in scenario or a telemetry CSV, "
                    "then compare what the occupant perceives in the simulator with the vehicle.",
    )
    _common.add_input_options(p)
    _common.add_params_options(p)
    _common.add_platform_option(p)
    out = p.add_argument_group("output")
    out.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    out.add_argument("--output", metavar="TIMESERIES.csv", help="write the time series as CSV")
    out.add_argument("--plot", metavar="FIGURE.png", help="draw perception and platform pose")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="length of a --scenario in s (default: the scenario's own)")
    p.add_argument("--strict", action="store_true",
                   help="fail on the first unreachable pose instead of limiting it")
    p.add_argument("--no-envelope", dest="envelope", action="store_false",
                   help="skip the motion envelope (actuator speed and acceleration limits) "
                        "after the safety limiter: legs of the limited pose as they are")
    p.set_defaults(func=run)


def _trajectory(args):
    if args.duration is not None and not args.scenario:
        raise UsageError("--duration: only with --scenario (a log has its own length)")
    if args.scenario and args.duration is not None:
        from washout.scenarios import scenario

        rate = float(args.rate)
        if not (0 < rate <= _common.MAX_RATE):
            raise UsageError(f"--rate: expected a rate in (0, {_common.MAX_RATE:g}] Hz, "
                             f"got {args.rate}")
        if args.seed is not None and args.seed < 0:
            raise UsageError(f"seed: expected an integer >= 0, got {args.seed}")
        return scenario(args.scenario, rate=rate, duration=args.duration, seed=args.seed)
    (traj,) = _common.load_trajectories(args)
    return traj


def run(args) -> int:
    from washout.simulation import simulate

    out_csv = _common.check_output_path(args.output, "--output")
    out_png = _common.check_plot_path(args.plot, "--plot")
    _common.check_distinct({"--output": args.output, "--plot": args.plot},
                           {"--input": args.input, "--params": args.params,
                            "--platform": args.platform})
    stdout = [o for o, v in (("--output", args.output), ("--plot", args.plot))
              if v is not None and _io.is_stdout(v)]
    stdout += ["--json"] if args.json else []
    if len(stdout) > 1:
        raise UsageError(f"{' and '.join(stdout)} both write to standard output: give one a file")
    params = _common.params_from_args(args)
    platform = _common.platform_from_args(args)
    traj = _trajectory(args)
    first_acted = []  # (t, commanded joint-plane pose) of the first limited sample

    what = f"parameters {params.name!r} on {traj.name!r}"

    def watch(s, frame, ref):
        # nothing non-finite is written or shown as if it were a result (checked per chunk,
        # before its rows are written)
        _common.refuse_non_finite({"pose": frame.cues.pose, "legs": frame.legs}, what)
        if frame.acted is not None and not first_acted and frame.acted.any():
            k = int(np.argmax(frame.acted))
            first_acted.append((float(frame.cues.t[k]), frame.joint[k].copy()))

    with contextlib.ExitStack() as stack:
        on_chunk = watch
        if out_csv:  # rows go to a temporary file beside the target, renamed at the end
            writer = _RowWriter(stack.enter_context(_rows_target(out_csv)), platform is not None)

            def on_chunk(s, frame, ref):
                watch(s, frame, ref)
                writer.write(traj, s, frame, ref)

        res = simulate(params, traj, platform=platform, keep=bool(out_png), on_chunk=on_chunk,
                       envelope=args.envelope)
        if first_acted and args.strict:
            from washout.errors import UnreachablePoseError
            from washout.platform import check_pose

            t_k, q = first_acted[0]
            try:
                check_pose(platform, q)
            except UnreachablePoseError as exc:
                raise UnreachablePoseError(
                    f"commanded pose at t = {t_k:.3f} s is out of reach: {exc} "
                    f"(drop --strict to have the safety limiter pull it back)") from None
    if res.limiter_acted:
        warnings.warn(
            f"the safety limiter pulled the pose back on {res.limiter_acted} of {traj.n} samples "
            f"(platform {platform.name}): these parameters ask for more than it can do; "
            f"the perception figures are of the limited motion{_mid_manoeuvre(traj, first_acted)}",
            stacklevel=1)
    summary = summary_dict(res)
    _common.refuse_non_finite(summary, what)
    if out_png:
        from washout.plotting import plot_simulation

        plot_simulation(res, out_png)
    if args.json:
        _common.print_json(summary)
    elif not stdout:  # (with the time series or the figure on stdout, no summary there)
        print(text_summary(res))
        for label, path in (("time series", out_csv), ("plot", out_png)):
            if path:
                print(f"{label}: {path}")
    return 0


def _mid_manoeuvre(traj, first_acted) -> str:
    """Why the limiter acts from the very first sample, when the input there is not at rest:
    every filter starts in the steady state of the first sample (:mod:`washout.cueing`), which
    for a log cut mid-corner or mid-braking is a pose held beyond the platform's limits."""
    if not first_acted or first_acted[0][0] > traj.t[0]:
        return ""
    f, w = traj.specific_force[0], traj.angular_velocity[0]
    df = float(np.linalg.norm(f - F_REST))
    dw = float(np.linalg.norm(w))
    if df < 0.5 and dw < 0.05:  # near rest: the parameters alone are to blame
        return ""
    return (f"; it acts from the first sample, where the log is not at rest (specific force "
            f"{df:.3g} m/s^2 from rest, angular velocity {dw:.3g} rad/s): the filters start in "
            "that input's steady state, as if it had been held forever; a log that starts "
            "mid-manoeuvre is best cut to start at rest")


def summary_dict(res) -> dict:
    tr = res.trajectory

    def util(u):
        return None if u is None else u.to_dict()

    return {
        "trajectory": {"name": tr.name, "samples": tr.n, "rate_hz": tr.rate,
                       "duration_s": tr.duration},
        "params": res.params.to_dict(),
        "metrics": res.metrics.to_dict(),
        **res.fitness.to_dict(),
        "platform": None if res.platform is None else res.platform.name,
        # the commanded motion is what the constraints (and `feasible`) judge; the limited
        # motion is what the actuators are asked to do
        "utilisation": None if res.platform is None else {
            "commanded": util(res.utilisation), "limited": util(res.utilisation_limited)},
        "limiter": {"acted_samples": res.limiter_acted},
        # the motion envelope after the limiter (None: it did not run)
        "envelope": None if res.envelope_acted is None else {
            "acted_samples": res.envelope_acted},
    }


def timeseries_columns(with_platform: bool) -> list[str]:
    cols = (["t", *DOF_NAMES] + [f"perceived_ref_{d}" for d in DOF_NAMES]
            + [f"perceived_sim_{d}" for d in DOF_NAMES] + list(POSE_NAMES))
    if with_platform:
        cols += [f"leg{i}" for i in range(1, 7)] + ["limiter_acted", "envelope_acted"]
    return cols


@contextlib.contextmanager
def _rows_target(path):
    """Where ``--output`` streams its rows: standard output for ``-``, a device or FIFO in
    place, otherwise the temporary file of :func:`washout._io.atomic_path`, renamed over the
    target when everything is written (as :func:`washout._io.atomic_write_text` decides)."""
    if _io.is_stdout(path):
        yield sys.stdout
        sys.stdout.flush()
        return
    real = _io.resolve_target(path)
    if _io._special(real):
        try:
            with open(real, "w", encoding="utf-8", newline="") as fh:
                yield fh
        except OSError as exc:  # e.g. /dev/full: the error names the path asked for
            if exc.filename is not None:
                raise
            raise _io._naming(exc, str(path)) from None
        return
    with _io.atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline="") as fh:
        yield fh


class _RowWriter:
    """Writes the time-series rows of each chunk as it is made (bounded memory)."""

    def __init__(self, fh, with_platform: bool):
        self.fh = fh
        self.with_platform = with_platform
        fh.write(",".join(timeseries_columns(with_platform)) + "\n")

    def write(self, traj, s, frame, ref) -> None:
        blocks = [traj.t[s], traj.specific_force[s], traj.angular_velocity[s], ref,
                  frame.perceived, frame.cues.pose]
        if self.with_platform:
            blocks += [frame.legs, frame.acted.astype(float), _flags(frame.enveloped,
                                                                     frame.acted)]
        np.savetxt(self.fh, np.column_stack(blocks), delimiter=",", fmt="%.9g")


def _flags(enveloped, like) -> np.ndarray:
    """The ``envelope_acted`` column (zeros when the envelope did not run)."""
    return np.zeros(like.shape) if enveloped is None else enveloped.astype(float)


def timeseries_csv(res) -> str:
    """The whole time series of a kept result as CSV text (what ``--output`` writes)."""
    ref, sim = res.perceived()
    tr = res.trajectory
    blocks = [tr.t, tr.channels(), ref, sim, res.pose]
    if res.legs is not None:
        blocks += [res.legs, res.limited.acted.astype(float),
                   _flags(res.enveloped, res.limited.acted)]
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack(blocks), delimiter=",",
               header=",".join(timeseries_columns(res.legs is not None)), comments="",
               fmt="%.9g")
    return buf.getvalue()


def text_summary(res) -> str:
    m = res.metrics
    lines = [f"{res.trajectory.name}: {res.trajectory.n} samples at {res.trajectory.rate:g} Hz, "
             f"parameters {res.params.name}",
             f"{'dof':>4} {'corr':>7} {'max err':>9} {'ISE':>10} {'RMS':>9}"]
    for d in DOF_NAMES:
        corr = f"{m.correlation[d]:7.3f}" if m.excited[d] else f"{'-':>7}"
        lines.append(f"{d:>4} {corr} {m.max_error[d]:9.4f} {m.ise[d]:10.4g} "
                     f"{m.rms_error[d]:9.4f}")
    exc = ", ".join(f"{k} {v:.3f}" for k, v in m.excursion.items())
    lines.append(f"excursion (m, rad): {exc}")
    f = res.fitness
    lines.append("fitness: " + ", ".join(f"{k} {v:.4g}" for k, v in f.terms.items())
                 + f", total {f.total:.4g}")
    bad = [k for k, v in f.constraints.items() if v > 0]
    lines.append("constraints: " + ("all satisfied" if not bad else
                                    "violated " + ", ".join(f"{k} (+{f.constraints[k]:.3g})"
                                                            for k in bad)))
    if res.utilisation is not None:
        u, ul = res.utilisation, res.utilisation_limited
        lines.append(f"platform {res.platform.name}: commanded motion: peak actuator use "
                     f"{float(u.peak):.0%} (stroke {float(u.stroke.max()):.0%}), "
                     f"{int(u.n_violations)} samples over a hard limit; limited motion: peak "
                     f"{float(ul.peak):.0%}, {int(ul.n_violations)} over; limiter acted on "
                     f"{res.limiter_acted}"
                     + ("" if res.envelope_acted is None else
                        f", envelope acted on {res.envelope_acted}"))
    return "\n".join(lines)
