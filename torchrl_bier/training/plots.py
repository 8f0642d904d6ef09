"""Learning curves from run folders, in the style of the paper's figures (PNG, matplotlib).

Each curve is the moving mean of a per-episode metric over a window of episodes (the
paper uses 100), with the moving standard deviation shaded. Runs sharing a label (e.g.
several seeds of one buffer) are pooled: at each episode index the window holds that
window of every run.

Examples:
    >>> import tempfile
    >>> moving_mean_std([1.0, 2.0, 3.0], window=2)[0].tolist()
    [1.0, 1.5, 2.5]
"""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Mapping, Sequence

import numpy as np


def read_scalar(run_dir: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Reads ``name`` (e.g. ``"episode/norm_return"``) logged by the trainer's CSV logger."""
    path = os.path.join(run_dir, "logs", "scalars", name + ".csv")
    if not os.path.isfile(path):
        raise FileNotFoundError(
            f"run {run_dir!r} has no scalar {name!r} (looked for {path})."
        )
    steps, values = [], []
    with open(path) as f:
        for row in csv.reader(f):
            if row:
                steps.append(float(row[0]))
                values.append(float(row[1]))
    return np.asarray(steps), np.asarray(values)


def moving_mean_std(
    values: Sequence[float], window: int
) -> tuple[np.ndarray, np.ndarray]:
    """Trailing moving mean and std (the first points use the episodes available so far)."""
    if window <= 0:
        raise ValueError(f"window must be a positive integer, got {window}.")
    v = np.asarray(values, dtype=np.float64)
    c1 = np.concatenate([[0.0], np.cumsum(v)])
    c2 = np.concatenate([[0.0], np.cumsum(v * v)])
    idx = np.arange(1, len(v) + 1)
    lo = np.maximum(0, idx - window)
    n = idx - lo
    mean = (c1[idx] - c1[lo]) / n
    var = np.maximum((c2[idx] - c2[lo]) / n - mean**2, 0.0)
    return mean, np.sqrt(var)


def _pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _scalar_path(run_dir: str, name: str) -> str:
    return os.path.join(run_dir, "logs", "scalars", name + ".csv")


def _save(fig, out_path: str, dpi: int, *, tight: bool = True) -> str:
    if tight:
        fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    fig.savefig(out_path, dpi=dpi)
    _pyplot().close(fig)
    return out_path


def _finish_panel(ax, reference, *, xlabel: str, metric: str, title: str) -> None:
    """Dashed reference lines, labels, grid and legend of one panel."""
    for label, value in (reference or {}).items():
        ax.axhline(value, linestyle="--", color="goldenrod", label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(metric.split("/")[-1].replace("_", " "))
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()


def _pooled_moving(series: list[np.ndarray], window: int):
    """Moving mean and std of runs pooled per episode index (the windows of every run)."""
    length = min(len(s) for s in series)
    # [seeds, episodes]
    stacked = np.stack([s[:length] for s in series])
    pooled_mean, pooled_sq = [], []
    for s in stacked:
        m, sd = moving_mean_std(s, window)
        pooled_mean.append(m)
        pooled_sq.append(sd**2 + m**2)
    mean = np.mean(pooled_mean, axis=0)
    return mean, np.sqrt(np.maximum(np.mean(pooled_sq, axis=0) - mean**2, 0.0))


def _training_panel(ax, runs, metric: str, window: int) -> None:
    for label, dirs in runs.items():
        series = [read_scalar(d, metric)[1] for d in dirs]
        if min(len(s) for s in series) == 0:
            continue
        mean, std = _pooled_moving(series, window)
        x = np.arange(1, len(mean) + 1)
        ax.plot(x, mean, label=label)
        ax.fill_between(x, mean - std, mean + std, alpha=0.25)


def _eval_panel(ax, runs, eval_metric: str) -> None:
    for dirs_label, dirs in runs.items():
        series = [
            read_scalar(d, eval_metric)
            for d in dirs
            if os.path.isfile(_scalar_path(d, eval_metric))
        ]
        if not series:
            continue
        length = min(len(v) for _, v in series)
        if length == 0:
            continue
        steps = series[0][0][:length]
        values = np.stack([v[:length] for _, v in series])
        ax.plot(steps, values.mean(0), marker="o", label=dirs_label)
        ax.fill_between(steps, values.min(0), values.max(0), alpha=0.25)


def plot_runs(
    runs: Mapping[str, Iterable[str]],
    out_path: str,
    *,
    metric: str = "episode/norm_return",
    window: int = 100,
    reference: Mapping[str, float] | None = None,
    title: str | None = None,
    eval_metric: str | None = None,
    eval_reference: Mapping[str, float] | None = None,
) -> str:
    """Plots one curve per label to ``out_path`` (PNG); returns the path.

    Args:
        runs: ``{label: run folders}`` (e.g. the seeds of one buffer), pooled per label.
        metric: per-episode scalar the trainer logged (``"episode/norm_return"``).
        window: moving window in episodes (the paper's 100).
        reference: ``{label: value}`` drawn as dashed horizontal lines.
        title: figure title.
        eval_metric: e.g. ``"eval/norm_return_mean"``: a second panel against
            environment steps, mean over the label's runs with min-max shaded (runs
            that did not log it are left out).
        eval_reference: the dashed lines of the second panel (default: ``reference``).
    """
    plt = _pyplot()
    with_eval = eval_metric is not None and any(
        os.path.isfile(_scalar_path(d, eval_metric)) for ds in runs.values() for d in ds
    )
    if with_eval:
        fig, (ax, ax_eval) = plt.subplots(1, 2, figsize=(12, 4))
    else:
        fig, ax = plt.subplots(figsize=(7, 4))
    _training_panel(ax, runs, metric, window)
    _finish_panel(
        ax,
        reference,
        xlabel="episode",
        metric=metric,
        title=title or f"training episodes: {metric} (moving window {window})",
    )
    if with_eval:
        _eval_panel(ax_eval, runs, eval_metric)
        _finish_panel(
            ax_eval,
            reference if eval_reference is None else eval_reference,
            xlabel="environment steps",
            metric=eval_metric,
            title=f"deterministic evaluation: {eval_metric}",
        )
    return _save(fig, out_path, dpi=120)


#: Row labels of :func:`plot_episode`: the six tracked quantities and their error units.
EPISODE_DOFS = (
    ("surge u - v_x", "m/s", "N"),
    ("sway v", "m/s", "N"),
    ("heave w", "m/s", "N"),
    ("roll phi", "rad", "N m"),
    ("pitch theta", "rad", "N m"),
    ("yaw psi", "rad", "N m"),
)


#: Line styles of a DoF's three poles in :func:`plot_episode`.
POLE_STYLES = ("-", "--", ":")


def _draw_controller(axes, label: str, tr: Mapping, colour) -> tuple[str, object]:
    """One controller's lines on every row; returns its score line and legend handle."""
    from matplotlib.lines import Line2D

    dt = tr["dt"]
    t = dt * np.arange(1, len(tr["e_l2"]) + 1)
    tts = tr["time_to_success"]
    score = f"{label}: normalised return {tr['norm_return']:.3f}, " + (
        f"success at step {tts} ({tts * dt:.2f} s)" if tts > 0 else "no success"
    )
    no_poles = " (gains PID: no poles)" if tr["poles"] is None else ""
    handle = Line2D([], [], color=colour, lw=2, label=label + no_poles)
    for d in range(len(EPISODE_DOFS)):
        ax_e, ax_p, ax_w = axes[d]
        ax_e.plot(t, tr["errors"][:, d], color=colour, lw=1.2)
        for j in range(3 if tr["poles"] is not None else 0):
            ax_p.plot(
                t, tr["poles"][:, 3 * d + j], color=colour, ls=POLE_STYLES[j], lw=1
            )
        ax_w.plot(t, tr["wrench"][:, d], color=colour, lw=1.0)
        if tts > 0:
            for ax in (ax_e, ax_p, ax_w):
                ax.axvline(tts * dt, color=colour, ls=":", lw=1.5)
    return score, handle


def _style_episode_axes(axes, chi: float) -> None:
    """Success band, log pole axis, labels and titles of :func:`plot_episode`'s grid."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    for d, (name, unit, wrench_unit) in enumerate(EPISODE_DOFS):
        ax_e, ax_p, ax_w = axes[d]
        ax_e.axhspan(-chi, chi, color="green", alpha=0.15, lw=0)
        ax_e.axhline(0.0, color="black", lw=0.6)
        ax_e.set_ylabel(f"{name}\nerror ({unit})")
        ax_p.set_yscale("log")
        ax_p.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax_p.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax_p.yaxis.set_minor_formatter(NullFormatter())
        ax_p.set_ylabel("time constant (s)")
        ax_w.axhline(0.0, color="black", lw=0.6)
        ax_w.set_ylabel(f"wrench ({wrench_unit})")
        for ax in axes[d]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_title(f"tracking error (green band: success, |e| <= {chi:g})")
    axes[0, 1].set_title("the DoF's three PID poles (log scale)")
    axes[0, 2].set_title("wrench delivered by the thrusters")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")


def _episode_legend(fig, handles: list, scores: list[str], title: str | None) -> float:
    """Title with the scores and the legend below it; returns the legend's top."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = handles + [
        Line2D([], [], color="grey", ls=ls, label=f"pole {j + 1}")
        for j, ls in enumerate(POLE_STYLES)
    ]
    handles += [
        Patch(color="green", alpha=0.15, label="success band"),
        Line2D([], [], color="grey", ls=":", lw=1.5, label="success step"),
    ]
    head = title or "one evaluation episode"
    fig.suptitle(head + "\n" + "\n".join(scores), fontsize="large", y=0.995)
    # below the title's lines
    legend_top = 0.99 - 0.017 * (1 + len(scores))
    fig.legend(
        handles=handles,
        loc="upper center",
        ncol=len(handles),
        frameon=False,
        bbox_to_anchor=(0.5, legend_top),
    )
    return legend_top


def plot_episode(
    traces: Mapping[str, Mapping],
    out_path: str,
    *,
    title: str | None = None,
) -> str:
    """Draws one episode for several controllers to ``out_path`` (PNG); returns the path.

    One row per degree of freedom; columns: the error with the success band ``+-chi``,
    the three pole time constants of that DoF's PID (log scale) and the delivered
    wrench; a dotted line marks each controller's success step, in its colour.

    Args:
        traces: ``{label: trace}`` from
            :func:`~torchrl_bier.training.evaluation.episode_traces`.
        out_path: the PNG to write (folders are created).
        title: the figure's title (default: the controllers' scores).

    Raises:
        ValueError: ``traces`` is empty.

    Examples:
        >>> import os, tempfile
        >>> from torchrl_bier.envs.baseline import fixed_pid_poles
        >>> from torchrl_bier.training.evaluation import episode_traces
        >>> traces = episode_traces({"PID": fixed_pid_poles()}, scenario="s1", max_steps=20)
        >>> out = plot_episode(traces, os.path.join(tempfile.mkdtemp(), "ep.png"))
        >>> os.path.getsize(out) > 0
        True
    """
    plt = _pyplot()
    if not traces:
        raise ValueError("traces must hold at least one controller, got none.")
    fig, axes = plt.subplots(
        len(EPISODE_DOFS), 3, figsize=(16, 15), sharex=True, squeeze=False
    )
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    scores, handles = [], []
    for c, (label, tr) in enumerate(traces.items()):
        score, handle = _draw_controller(axes, label, tr, colours[c % len(colours)])
        scores.append(score)
        handles.append(handle)
    _style_episode_axes(axes, next(iter(traces.values()))["success_threshold"])
    legend_top = _episode_legend(fig, handles, scores, title)
    fig.tight_layout()
    # the axes' titles below the legend
    fig.subplots_adjust(top=legend_top - 0.05)
    return _save(fig, out_path, dpi=100, tight=False)
