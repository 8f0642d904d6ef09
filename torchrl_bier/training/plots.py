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


def plot_runs(
    runs: Mapping[str, Iterable[str]],
    out_path: str,
    *,
    metric: str = "episode/norm_return",
    window: int = 100,
    reference: Mapping[str, float] | None = None,
    title: str | None = None,
    eval_metric: str | None = None,
) -> str:
    """Plots one curve per label to ``out_path`` (PNG); returns the path.

    Args:
        runs: ``{label: run folders}`` (e.g. the seeds of one buffer), pooled per label.
        metric: per-episode scalar the trainer logged (``"episode/norm_return"``).
        window: moving window in episodes (the paper's 100).
        reference: ``{label: value}`` drawn as dashed horizontal lines (e.g. the fixed
            PID's score).
        title: figure title.
        eval_metric: e.g. ``"eval/norm_return_mean"`` (the trainer's periodic Table-1
            evaluation): a second panel against environment steps, mean over the
            label's runs with min-max shaded; runs that did not log it are left out.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with_eval = eval_metric is not None and any(
        os.path.isfile(os.path.join(d, "logs", "scalars", eval_metric + ".csv"))
        for ds in runs.values()
        for d in ds
    )
    if with_eval:
        fig, (ax, ax_eval) = plt.subplots(1, 2, figsize=(12, 4))
    else:
        fig, ax = plt.subplots(figsize=(7, 4))
    for label, dirs in runs.items():
        series = [read_scalar(d, metric)[1] for d in dirs]
        length = min(len(s) for s in series)
        if length == 0:
            continue
        stacked = np.stack([s[:length] for s in series])  # [seeds, episodes]
        pooled_mean, pooled_sq = [], []
        for s in stacked:
            m, sd = moving_mean_std(s, window)
            pooled_mean.append(m)
            pooled_sq.append(sd**2 + m**2)
        mean = np.mean(pooled_mean, axis=0)
        std = np.sqrt(np.maximum(np.mean(pooled_sq, axis=0) - mean**2, 0.0))
        x = np.arange(1, length + 1)
        ax.plot(x, mean, label=label)
        ax.fill_between(x, mean - std, mean + std, alpha=0.25)
    for label, value in (reference or {}).items():
        ax.axhline(value, linestyle="--", color="goldenrod", label=label)
    ax.set_xlabel("episode")
    ax.set_ylabel(metric.split("/")[-1].replace("_", " "))
    ax.set_title(title or f"training episodes: {metric} (moving window {window})")
    ax.grid(alpha=0.3)
    ax.legend()
    if with_eval:
        for label, dirs in runs.items():
            series = [
                read_scalar(d, eval_metric)
                for d in dirs
                if os.path.isfile(
                    os.path.join(d, "logs", "scalars", eval_metric + ".csv")
                )
            ]
            if not series:
                continue
            length = min(len(v) for _, v in series)
            if length == 0:
                continue
            steps = series[0][0][:length]
            values = np.stack([v[:length] for _, v in series])
            ax_eval.plot(steps, values.mean(0), marker="o", label=label)
            ax_eval.fill_between(steps, values.min(0), values.max(0), alpha=0.25)
        for label, value in (reference or {}).items():
            ax_eval.axhline(value, linestyle="--", color="goldenrod", label=label)
        ax_eval.set_xlabel("environment steps")
        ax_eval.set_ylabel(eval_metric.split("/")[-1].replace("_", " "))
        ax_eval.set_title(f"deterministic evaluation: {eval_metric}")
        ax_eval.grid(alpha=0.3)
        ax_eval.legend()
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    fig.savefig(out_path, dpi=120)
    plt.close(fig)
    return out_path
