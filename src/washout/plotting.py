"""Figures, in the spirit of the paper's Figs. 7 to 9 (matplotlib, Agg: no screen needed)."""

from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from washout._io import atomic_path  # noqa: E402
from washout.conventions import DOF_NAMES, POSE_NAMES  # noqa: E402

DOF_LABELS = {
    "fx": "surge specific force fx (m/s²)",
    "fy": "sway specific force fy (m/s²)",
    "fz": "heave specific force fz (m/s²)",
    "wx": "roll rate ωx (rad/s)",
    "wy": "pitch rate ωy (rad/s)",
    "wz": "yaw rate ωz (rad/s)",
}


def save_figure(fig, path: str | Path) -> None:
    """Save to ``path`` via a temporary file, so a failure never leaves half a file behind."""
    try:
        with atomic_path(path, suffix=Path(path).suffix) as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)


def _as_list(results, labels):
    if not isinstance(results, list | tuple):
        results = [results]
    return list(results), list(labels or [r.params.name for r in results])


_STYLES = ["--", "-.", ":"]


def _perception_panels(axes, results, labels):
    t = results[0].trajectory.t
    ref, _ = results[0].perceived()
    for j, dof in enumerate(DOF_NAMES):
        ax = axes[j]
        ax.plot(t, ref[:, j], "k-", lw=1.4, label="reference (vehicle)")
        for k, (res, lab) in enumerate(zip(results, labels, strict=True)):
            _, sim = res.perceived()
            r = res.metrics.correlation[dof]
            ax.plot(t, sim[:, j], _STYLES[k % 3], lw=1.2, label=f"{lab} (r = {r:.2f})")
        ax.set_title(f"perceived {DOF_LABELS[dof]}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")


def _pose_panels(axes, results, labels):
    t = results[0].trajectory.t
    for j, name in enumerate(POSE_NAMES):
        ax = axes[j]
        for k, (res, lab) in enumerate(zip(results, labels, strict=True)):
            y = res.pose[:, j] if j < 3 else np.degrees(res.pose[:, j])
            ax.plot(t, y, _STYLES[k % 3] if len(results) > 1 else "-", lw=1.2, label=lab)
            if res.platform is not None:
                lim = res.platform.excursion[j] * (1 if j < 3 else 180 / np.pi)
                for sgn in (1, -1):
                    ax.axhline(sgn * lim, color="0.6", lw=0.8, ls=":")
        ax.set_title(f"commanded pose {name} ({'m' if j < 3 else 'deg'})"
                     + (" · dotted: limit" if results[0].platform is not None else ""),
                     fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")


def plot_simulation(results, path: str | Path, *, labels=None, title: str | None = None):
    """Perceived reference vs simulated per DOF and the platform's pose (Figs. 7 and 9).

    ``results`` is one :class:`~washout.simulation.SimulationResult` or a list of them (compared
    on the same trajectory, e.g. classical vs improved); the reference is drawn once, solid black.
    """
    results, labels = _as_list(results, labels)
    fig, axes = plt.subplots(4, 3, figsize=(15, 12), sharex=True)
    _perception_panels(axes[:2].ravel(), results, labels)
    _pose_panels(axes[2:].ravel(), results, labels)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(title or f"washout: {results[0].trajectory.name}", fontsize=12)
    fig.tight_layout()
    save_figure(fig, path)


def _grid(results, labels, path, title, panels):
    """A 2 x 3 figure (one panel per DOF) drawn by ``panels(axes, results, labels)``."""
    results, labels = _as_list(results, labels)
    fig, axes = plt.subplots(2, 3, figsize=(15, 6.5), sharex=True)
    panels(axes.ravel(), results, labels)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(title, fontsize=12)
    fig.tight_layout()
    save_figure(fig, path)


def plot_perception(results, path, *, labels=None, title=None):
    """Perceived reference vs simulated per DOF (the paper's Figs. 7 and 10)."""
    name = _as_list(results, labels)[0][0].trajectory.name
    _grid(results, labels, path, title or f"perception: {name}", _perception_panels)


def plot_pose(results, path, *, labels=None, title=None):
    """Platform displacement and attitude (the paper's Fig. 9)."""
    name = _as_list(results, labels)[0][0].trajectory.name
    _grid(results, labels, path, title or f"platform motion: {name}", _pose_panels)


def _error_panels(axes, results, labels):
    t = results[0].trajectory.t
    for j, dof in enumerate(DOF_NAMES):
        ax = axes[j]
        for k, (res, lab) in enumerate(zip(results, labels, strict=True)):
            ref, sim = res.perceived()
            m = res.metrics.max_error[dof]
            ax.plot(t, sim[:, j] - ref[:, j], ["-", "--", "-."][k % 3], lw=1.1,
                    label=f"{lab} (max {m:.3g})")
        ax.set_title(f"perception error, {DOF_LABELS[dof]}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)


def plot_errors(results, path, *, labels=None, title=None):
    """Perception error (simulated - reference) per DOF, as the paper's Fig. 8."""
    _grid(results, labels, path, title or "perception error", _error_panels)


def plot_convergence(traces, *, ax=None, title: str | None = None,
                     ylabel: str = "best objective", logy: bool = False):
    """Best-so-far objective against evaluations: median over runs, shaded interquartile range.

    Parameters
    ----------
    traces : dict
        ``{label: [run, ...]}``, each run a mapping with ``"nfev"`` (increasing evaluation counts)
        and ``"best"`` (best-so-far value after that many evaluations).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; a new figure is made when ``None``.
    title, ylabel : str, optional
    logy : bool
        Logarithmic objective axis.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if ax is None:
        fig, ax = plt.subplots(figsize=(7.5, 4.5))
    else:
        fig = ax.figure
    nmax = max(int(np.max(r["nfev"])) for runs in traces.values() for r in runs)
    grid = np.unique(np.geomspace(1, max(nmax, 1), 200).astype(int))
    shown = positive = False
    for label, runs in traces.items():
        rows = []
        for r in runs:
            nf = np.asarray(r["nfev"], dtype=float)
            best = np.asarray(r["best"], dtype=float)
            k = np.searchsorted(nf, grid, side="right") - 1
            rows.append(np.where(k >= 0, best[np.maximum(k, 0)], np.nan))
        Y = np.array(rows)
        Y[~np.isfinite(Y)] = np.nan
        with warnings.catch_warnings():  # all-NaN columns before a run's first value
            warnings.simplefilter("ignore", RuntimeWarning)
            med = np.nanmedian(Y, axis=0)
            q1, q3 = np.nanpercentile(Y, 25, axis=0), np.nanpercentile(Y, 75, axis=0)
        (line,) = ax.plot(grid, med, label=label)
        ax.fill_between(grid, q1, q3, color=line.get_color(), alpha=0.15, linewidth=0)
        drawn = np.isfinite(med)
        shown = shown or bool(drawn.any())
        positive = positive or bool((med[drawn] > 0).any())
    # The limits are set, not autoscaled: runs with no finite value (a tuning that never found a
    # feasible point, blanked by the caller) leave no data, and a log axis without data fails.
    ax.set_xscale("log")
    ax.set_xlim(1, max(nmax, 2))
    if logy and positive:
        ax.set_yscale("log")
    if not shown:
        ax.text(0.5, 0.5, "no finite value to draw (no run reached a feasible point?)",
                transform=ax.transAxes, ha="center", va="center")
    ax.set_xlabel("evaluations")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    return fig


def plot_row_metric(rows, scenarios, key, path, *, ylabel=None, ax=None):
    """Grouped bars of one metric of the report's rows (``table.json`` ``rows``) per trajectory.

    A row's bar is its value (the median over seeds for a tuned row, whose whisker spans the
    interquartile range); bars of a row infeasible on that trajectory are hatched.
    """
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(min(16, max(8, 1.4 * len(scenarios) * len(rows) / 3)),
                                        4.5))
    else:
        fig = ax.figure
    n = len(rows)
    # one colour per row: tab10 repeats after ten rows (the report has thirteen)
    colors = plt.get_cmap("tab10" if n <= 10 else "tab20").colors
    width = 0.8 / max(n, 1)
    x = np.arange(len(scenarios))
    for k, row in enumerate(rows):
        vals, lo, hi, hatch = [], [], [], []
        for sc in scenarios:
            s = row["scenarios"][sc]
            v = s.get(key)
            v = np.nan if v is None else v
            q = (s.get("iqr") or {}).get(key) if row.get("tuned") else None
            vals.append(v)
            lo.append(0.0 if q is None else max(v - q[0], 0.0))
            hi.append(0.0 if q is None else max(q[1] - v, 0.0))
            hatch.append(not s.get("feasible", True))
        pos = x - 0.4 + width * (k + 0.5)
        bars = ax.bar(pos, vals, width, label=row["name"], color=colors[k % len(colors)],
                      yerr=[lo, hi] if row.get("tuned") else None, capsize=2)
        for b, h in zip(bars, hatch, strict=True):
            if h:
                b.set_hatch("//")
                b.set_edgecolor("k")
    ax.set_xticks(x, scenarios, rotation=15)
    ax.set_ylabel(ylabel or key)
    ax.axhline(0, color="0.5", lw=0.8)
    ax.grid(axis="y", alpha=0.3)
    from matplotlib.patches import Patch

    handles = [Patch(color=colors[k % len(colors)], label=r["name"])
               for k, r in enumerate(rows)]
    handles.append(Patch(facecolor="white", edgecolor="k", hatch="//", label="infeasible"))
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + 0.35 * (hi - lo))  # room above the bars for the legend
    ax.legend(handles=handles, fontsize=8, ncol=min(n + 1, 6), loc="upper center")
    if own:
        fig.tight_layout()
        save_figure(fig, path)
    return fig


def plot_tuning_front(points, chosen, *, ax=None):
    """The feasible Pareto front of ``washout optimize --pareto``: fidelity cost against motion
    cost, with the chosen points marked.

    Parameters
    ----------
    points : sequence
        The front's points, each with ``motion`` (J_dis) and ``fidelity`` (J_err + J_err_der +
        J_cor) attributes, in the order of the front.
    chosen : dict
        ``{label: index into points}`` of the points to mark.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; a new figure is made when ``None``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 5))
    else:
        fig = ax.figure
    F = [(p.motion, p.fidelity) for p in points]
    ax.plot([m for m, _ in F], [f for _, f in F], "o-", ms=4, color="C0",
            label="feasible Pareto front")
    for k, i in chosen.items():
        m, f = F[i]
        ax.plot(m, f, "s", ms=10, mfc="none", label=f"{k}")
        ax.annotate(k, (m, f), textcoords="offset points", xytext=(6, 6), fontsize=8)
    ax.set_xlabel("motion cost J_dis (platform displacement and angles)")
    ax.set_ylabel("fidelity cost J_err + J_err_der + J_cor")
    ax.set_title("washout tuning: perception fidelity against platform motion")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_fronts(problem, result: dict):
    """The fronts of ``washout pareto``: one panel per algorithm (its seed-0 front over the
    problem's reference front; 3-D axes for three objectives).

    Parameters
    ----------
    problem : washout.optimize.multi.Problem
        The test problem (``n_obj``, ``reference_front()``, ``name``).
    result : dict
        :func:`washout.optimize.multi.compare`'s result: ``budget`` and, per algorithm,
        ``front`` and the ``hv`` median.

    Returns
    -------
    matplotlib.figure.Figure
        A figure of its own (one axes per algorithm, so no ``ax`` argument).
    """
    ref = problem.reference_front()
    names = list(result["algorithms"])
    k = len(names)
    three = problem.n_obj == 3
    fig = plt.figure(figsize=(4.2 * k, 4.0))
    for i, name in enumerate(names):
        F = np.asarray(result["algorithms"][name]["front"], dtype=float).reshape(-1, problem.n_obj)
        hv = result["algorithms"][name]["hv"]["median"]
        if three:
            ax = fig.add_subplot(1, k, i + 1, projection="3d")
            ax.scatter(*ref.T, s=2, c="0.75", label="reference")
            ax.scatter(*F.T, s=8, c="C0", label=name)
            ax.set_zlabel("$f_3$")
            ax.view_init(elev=25, azim=45)
        else:
            ax = fig.add_subplot(1, k, i + 1)
            ax.plot(*ref[np.argsort(ref[:, 0])].T, ".", ms=2, c="0.7", label="reference")
            ax.plot(*F.T, "o", ms=3, c="C0", label=name)
        ax.set_xlabel("$f_1$")
        ax.set_ylabel("$f_2$")
        ax.set_title(f"({chr(97 + i)}) {name}, median hv {hv:.3f}", fontsize=9)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(f"{problem.name}: {result['budget']} evaluations, front of seed 0", fontsize=10)
    fig.tight_layout()
    return fig
