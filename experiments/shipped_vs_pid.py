"""The shipped policy against the fixed PIDs, their per-scenario best and the simulator's PID.

The goal a shipped controller is held to is stated per scenario as a paired difference to the
tuned fixed PID (and to the UUV Simulator's PID, the paper's baseline): this scores the shipped
policy and both PIDs on the same ``--episodes`` episodes per Table-1 scenario, with a seed used
nowhere else in the project (``--seed``, default 4242: not Table 1's 2023, not the selection's,
the periodic evaluations' or the tunings'), and gives the mean of the per-episode differences with
a 95 % BCa bootstrap CI (``scipy.stats.bootstrap``, 10,000 resamples). The smooth fixed PID
(``fixed_pid_poles(objective=SMOOTH_PID_OBJECTIVE)``, the bound held on the worst 20 % of
its tuning episodes) gets its columns too once its record is tuned
(``experiments.tune_fixed_pid --smooth``). Beside each return: the largest steady-state mean
``|dW|`` per step of a force DoF (N) and of a moment DoF (N m), steps 200..500
(docs/design-notes.md#metrics-control-quality). Writes
``docs/results/shipped-policy/<name>.md`` and ``.csv``::

    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.shipped_vs_pid --policy uuv-bier
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.shipped_vs_pid"
    )

import argparse
import csv
import datetime
from pathlib import Path

import torch

from experiments.oracle_pid import paired_ci
from experiments.runner.provenance import machine_info
from torchrl_bier.envs import fixed_pid_poles
from torchrl_bier.envs.baseline import SMOOTH_PID_OBJECTIVE, has_fixed_pid
from torchrl_bier.envs.metrics import evaluate_controller
from torchrl_bier.envs.scenarios import TABLE_SCENARIOS
from torchrl_bier.envs.simulator_pid import simulator_pid_controller
from torchrl_bier.training.evaluation import policy_controller
from torchrl_bier.training.policies import load_shipped_policy

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "shipped-policy"


def _scores(controller, scenario: str, episodes: int, seed: int) -> dict:
    """The per-episode normalised returns and the largest steady-state mean |dW|."""
    ctrl, kwargs = controller if isinstance(controller, tuple) else (controller, {})
    res = evaluate_controller(
        ctrl, scenario=scenario, num_episodes=episodes, seed=seed, **kwargs
    )
    return {
        "returns": res["norm_return"].double(),
        "dw_force": res["wrench_rate_force_max"],
        "dw_moment": res["wrench_rate_moment_max"],
    }


def references() -> dict:
    """``{key: controller}`` of the references: the tuned PID, the PID tuned on
    ``train-current``, the smooth PID (once tuned), the simulator's PID."""
    refs = {"pid": fixed_pid_poles()}
    refs["train_current_pid"] = fixed_pid_poles(objective="train_current")
    if has_fixed_pid(SMOOTH_PID_OBJECTIVE):
        refs["smooth_pid"] = fixed_pid_poles(objective=SMOOTH_PID_OBJECTIVE)
    refs["simulator_pid"] = simulator_pid_controller()
    return refs


#: The fixed PIDs whose better one, per scenario and on the same episodes, is the envelope
#: ("the best fixed PID of each scenario", issue 33's goal).
ENVELOPE_OF = {"pid": "tuned", "train_current_pid": "train-current"}


def _paired(row: dict, key: str, ours: dict, theirs: dict) -> None:
    diff = (ours["returns"] - theirs["returns"]).numpy()
    low, high = paired_ci(diff)
    row |= {key: float(theirs["returns"].mean()), f"minus_{key}": float(diff.mean())}
    row |= {f"minus_{key}_low": low, f"minus_{key}_high": high}
    row |= {f"{key}_dw_force": theirs["dw_force"]}
    row |= {f"{key}_dw_moment": theirs["dw_moment"]}


def compare(
    name: str, *, episodes: int, seed: int, policy=None, scenarios=TABLE_SCENARIOS
) -> list[dict]:
    """Per scenario: the scores and the policy's paired differences to every reference and
    to the envelope (the better of :data:`ENVELOPE_OF` on these episodes; ``envelope_of``
    names it). ``policy``: a controller to score instead of the shipped ``name``."""
    if policy is None:
        actor, cfg, _ = load_shipped_policy(name)
        policy = policy_controller(actor, cfg)
    rows = []
    for scenario in scenarios:
        ours = _scores(policy, scenario, episodes, seed)
        row = {
            "scenario": scenario,
            "policy": float(ours["returns"].mean()),
            "policy_dw_force": ours["dw_force"],
            "policy_dw_moment": ours["dw_moment"],
        }
        scored = {}
        for key, ref in references().items():
            scored[key] = theirs = _scores(ref, scenario, episodes, seed)
            _paired(row, key, ours, theirs)
        best = max(ENVELOPE_OF, key=lambda k: float(scored[k]["returns"].mean()))
        _paired(row, "envelope", ours, scored[best])
        row["envelope_of"] = ENVELOPE_OF[best]
        rows.append(row)
    return rows


#: Issue 33's goal against the envelope: every scenario's CI lower bound at least this ...
GOAL_LOWER = -0.001
#: ... and these scenarios' CI lower bound above 0.
GOAL_ABOVE_ZERO = ("baseline", "s6")


def goal_verdict(rows: list[dict]) -> str:
    """One line: whether the policy meets the goal against the envelope, and the gaps.

    Examples:
        >>> row = lambda s, lo: {"scenario": s, "minus_envelope_low": lo}
        >>> goal_verdict([row("baseline", 0.001), row("s1", -0.0005), row("s6", 0.002)])
        'goal met: CI lower bound >= -0.001 on all 3 scenarios, > 0 on baseline, s6'
        >>> goal_verdict([row("baseline", 0.001), row("s6", -0.004)])
        'goal not met: s6 CI lower bound -0.0040 (needs > 0)'
    """
    gaps = []
    for r in rows:
        low = r["minus_envelope_low"]
        if r["scenario"] in GOAL_ABOVE_ZERO and low <= 0:
            gaps.append(f"{r['scenario']} CI lower bound {low:+.4f} (needs > 0)")
        elif low < GOAL_LOWER:
            gaps.append(
                f"{r['scenario']} CI lower bound {low:+.4f} (needs >= {GOAL_LOWER})"
            )
    if gaps:
        return "goal not met: " + "; ".join(gaps)
    above = ", ".join(s for s in GOAL_ABOVE_ZERO if s in {r["scenario"] for r in rows})
    return (
        f"goal met: CI lower bound >= {GOAL_LOWER} on all {len(rows)} scenarios, "
        f"> 0 on {above}"
    )


#: The references' column labels in the markdown table.
LABELS = {
    "pid": "tuned PID",
    "train_current_pid": "train-current PID",
    "envelope": "best fixed PID",
    "smooth_pid": "smooth PID",
    "simulator_pid": "simulator PID",
}


def _dw(row: dict, key: str) -> str:
    return f"{row[f'{key}_dw_force']:.0f} / {row[f'{key}_dw_moment']:.0f}"


def table_lines(name: str, rows: list[dict]) -> list[str]:
    """The markdown table: per scenario the policy, then each reference and the paired
    difference, each with its largest steady-state |dW| (force / moment); the envelope
    (best fixed PID, named) last."""
    keys = [k for k in LABELS if k in rows[0] and k != "envelope"]
    keys += ["envelope"] if "envelope" in rows[0] else []
    head = f"| scenario | {name} | {name} max \\|dW\\| F / M |"
    for k in keys:
        head += (
            f" {LABELS[k]} | {LABELS[k]} max \\|dW\\| F / M | {name} - {LABELS[k]} "
            "[95 % CI] |"
        )
    lines = [head, "|---|" + "---:|" * (2 + 3 * len(keys))]
    for r in rows:
        line = f"| {r['scenario']} | {r['policy']:.4f} | {_dw(r, 'policy')} |"
        for k in keys:
            which = f" ({r['envelope_of']})" if k == "envelope" else ""
            line += (
                f" {r[k]:.4f}{which} | {_dw(r, k)} | {r[f'minus_{k}']:+.4f} "
                f"[{r[f'minus_{k}_low']:+.4f}, {r[f'minus_{k}_high']:+.4f}] |"
            )
        lines.append(line)
    return lines


def write(name: str, rows: list[dict], *, episodes: int, seed: int) -> str:
    OUT.mkdir(parents=True, exist_ok=True)
    with open(OUT / f"{name}.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = table_lines(name, rows)
    table = "\n".join(lines)
    cpu = machine_info()["cpu_model"]
    (OUT / f"{name}.md").write_text(
        f"# The shipped policy `{name}` against the fixed PIDs and the simulator's PID\n\n"
        f"Normalised return over the full 500 steps, {episodes} episodes per scenario (seed "
        f"{seed}, used nowhere else), the same episodes for every controller; CI: 95 % BCa "
        "bootstrap of the paired per-episode difference; max |dW| F / M: the largest "
        "steady-state mean |dW| per step (steps 200..500) of a force DoF (N) and of a "
        "moment DoF (N m). "
        f"`python -m experiments.shipped_vs_pid --policy {name}`, "
        f"{datetime.date.today().isoformat()}, {cpu}, torch {torch.__version__}.\n\n"
        f"{table}\n\nAgainst the best fixed PID of each scenario (the better of the "
        "training-tuned PID and the PID tuned on `train-current` on these episodes; issue "
        f"33's goal): {goal_verdict(rows)}.\n"
    )
    return table


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", default="uuv-bier", help="a shipped policy's name")
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--seed", type=int, default=4242)
    args = parser.parse_args(argv)
    if args.episodes < 2:
        parser.error(f"--episodes must be an integer >= 2, got {args.episodes}")
    torch.set_num_threads(1)
    rows = compare(args.policy, episodes=args.episodes, seed=args.seed)
    print(write(args.policy, rows, episodes=args.episodes, seed=args.seed))
    print(goal_verdict(rows))


if __name__ == "__main__":
    main()
