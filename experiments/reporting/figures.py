"""The learning curves as the paper draws them (PNG)."""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

from .formatting import display, fmt
from .results import RunResult
from .statistics import curve_band, moving_average


def _thin(n: int, most: int = 500) -> np.ndarray:
    return (
        np.unique(np.linspace(0, n - 1, min(n, most)).round().astype(int))
        if n
        else np.zeros(0, dtype=int)
    )


def fitted_window(window: int, episodes: int) -> int:
    """The moving-mean window a panel uses: ``window``, cut to a quarter of the shortest run's
    ``episodes`` (at least 1), so that runs of few long episodes (HalfCheetah: 100 episodes
    of 1,000 steps in 100,000 steps) still draw a curve rather than one point. Under 4
    episodes there is nothing to average: ``window`` is kept and the panel notes the runs.

    Examples:
        >>> fitted_window(100, 5_000), fitted_window(100, 100), fitted_window(100, 2)
        (100, 25, 100)
    """
    return window if episodes < 4 else max(1, min(window, episodes // 4))


def _write_claim(ax, claim: str) -> None:
    """The paper's claim, boxed in the panel's top left corner."""
    ax.text(
        0.02,
        0.98,
        claim,
        transform=ax.transAxes,
        fontsize=8,
        va="top",
        wrap=True,
        bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.8},
    )


def plot_curves(
    cells: Mapping[tuple[str, str], list[RunResult]],
    out_path: str,
    *,
    preset: str,
    window: int,
    refs: Mapping[str, float | None] | None = None,
    reps: int = 2_000,
    seed: int = 0,
    claim: str | None = None,
) -> str:
    """Two panels: training episodes (moving mean over ``window``, mean over seeds, 95%
    CI band; the window is cut to a quarter of the shortest run's episodes, see
    :func:`fitted_window`, and the title gives the one used) and the periodic deterministic
    evaluation against steps (mean over seeds, 95% CI band); the fixed PID dashed where given;
    ``claim`` (the paper's claim on the task and the runs' length) written in the evaluation
    panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.2))
    notes = []
    train = {
        variant: [r.scalar(r.train_metric)[1] for r in runs]
        for (p, variant), runs in cells.items()
        if p == preset
    }
    window = fitted_window(
        window, min((len(t) for ts in train.values() for t in ts), default=0)
    )
    for (p, variant), runs in cells.items():
        if p != preset:
            continue
        label = f"{display(variant)} ({len(runs)} seed{'' if len(runs) == 1 else 's'})"
        curves = [moving_average(t, window) for t in train[variant]]
        length = min(len(c) for c in curves)
        if length:
            idx = _thin(length)
            mean, lo, hi = curve_band(
                np.stack([c[:length][idx] for c in curves]), reps=reps, seed=seed
            )
            (line,) = ax1.plot(idx + window, mean, label=label)
            ax1.fill_between(idx + window, lo, hi, alpha=0.25, color=line.get_color())
        else:
            notes.append(f"{display(variant)}: fewer than {window} episodes")
        evals = [r.scalar(r.eval_metric) for r in runs]
        n_ev = min(len(e[1]) for e in evals)
        if n_ev:
            mean, lo, hi = curve_band(
                np.stack([e[1][:n_ev] for e in evals]), reps=reps, seed=seed
            )
            x = evals[0][0][:n_ev]
            (line,) = ax2.plot(x, mean, marker="o", ms=3, label=label)
            ax2.fill_between(x, lo, hi, alpha=0.25, color=line.get_color())
    refs = refs or {}
    if refs.get("train") is not None:
        ax1.axhline(
            refs["train"],
            ls="--",
            color="goldenrod",
            label=f"fixed PID ({fmt(refs['train'])})",
        )
    if refs.get("eval") is not None:
        ax2.axhline(
            refs["eval"],
            ls="--",
            color="goldenrod",
            label=f"fixed PID, baseline ({fmt(refs['eval'])})",
        )
    is_uuv = any(r.is_uuv for runs in cells.values() for r in runs)
    ax1.set_xlabel("episode")
    ax1.set_ylabel("normalised return" if is_uuv else "episode return")
    ax1.set_title(
        f"{preset}: training episodes (moving mean of {window}, 95% CI over seeds)",
        fontsize=9,
    )
    ax2.set_xlabel("environment steps")
    ax2.set_ylabel("deterministic evaluation")
    ax2.set_title(
        f"{preset}: periodic evaluation (mean, 95% CI over seeds)", fontsize=9
    )
    if claim:
        _write_claim(ax2, claim)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    if notes:
        fig.text(0.01, 0.01, "; ".join(notes), fontsize=7)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return out_path
