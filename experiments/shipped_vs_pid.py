"""The shipped policy against the tuned PID and the simulator's PID, paired, on every scenario.

The goal a shipped controller is held to is stated per scenario as a paired difference to the
tuned fixed PID (and to the UUV Simulator's PID, the paper's baseline): this scores the shipped
policy and both PIDs on the same ``--episodes`` episodes per Table-1 scenario, with a seed used
nowhere else in the project (``--seed``, default 4242: not Table 1's 2023, not the selection's,
the periodic evaluations' or the tunings'), and gives the mean of the per-episode differences with
a 95 % BCa bootstrap CI (``scipy.stats.bootstrap``, 10,000 resamples). Writes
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
from torchrl_bier.envs.metrics import evaluate_controller
from torchrl_bier.envs.scenarios import TABLE_SCENARIOS
from torchrl_bier.envs.simulator_pid import simulator_pid_controller
from torchrl_bier.training.evaluation import policy_controller
from torchrl_bier.training.policies import load_shipped_policy

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "shipped-policy"


def _returns(controller, scenario: str, episodes: int, seed: int) -> torch.Tensor:
    ctrl, kwargs = controller if isinstance(controller, tuple) else (controller, {})
    res = evaluate_controller(
        ctrl, scenario=scenario, num_episodes=episodes, seed=seed, **kwargs
    )
    return res["norm_return"].double()


def compare(name: str, *, episodes: int, seed: int) -> list[dict]:
    """Per scenario: the three scores and the policy's paired differences to both PIDs."""
    actor, cfg, _ = load_shipped_policy(name)
    policy = policy_controller(actor, cfg)
    rows = []
    for scenario in TABLE_SCENARIOS:
        ours = _returns(policy, scenario, episodes, seed)
        row = {"scenario": scenario, "policy": float(ours.mean())}
        for key, ref in (
            ("pid", fixed_pid_poles()),
            ("simulator_pid", simulator_pid_controller()),
        ):
            theirs = _returns(ref, scenario, episodes, seed)
            diff = (ours - theirs).numpy()
            low, high = paired_ci(diff)
            row |= {key: float(theirs.mean()), f"minus_{key}": float(diff.mean())}
            row |= {f"minus_{key}_low": low, f"minus_{key}_high": high}
        rows.append(row)
    return rows


def write(name: str, rows: list[dict], *, episodes: int, seed: int) -> str:
    OUT.mkdir(parents=True, exist_ok=True)
    with open(OUT / f"{name}.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        f"| scenario | {name} | tuned PID | {name} - tuned PID [95 % CI] | simulator PID "
        f"| {name} - simulator PID [95 % CI] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scenario']} | {r['policy']:.4f} | {r['pid']:.4f} | {r['minus_pid']:+.4f} "
            f"[{r['minus_pid_low']:+.4f}, {r['minus_pid_high']:+.4f}] | "
            f"{r['simulator_pid']:.4f} | {r['minus_simulator_pid']:+.4f} "
            f"[{r['minus_simulator_pid_low']:+.4f}, {r['minus_simulator_pid_high']:+.4f}] |"
        )
    table = "\n".join(lines)
    cpu = machine_info()["cpu_model"]
    (OUT / f"{name}.md").write_text(
        f"# The shipped policy `{name}` against the tuned PID and the simulator's PID\n\n"
        f"Normalised return over the full 500 steps, {episodes} episodes per scenario (seed "
        f"{seed}, used nowhere else), the same episodes for the three controllers; CI: 95 % BCa "
        "bootstrap of the paired per-episode difference. "
        f"`python -m experiments.shipped_vs_pid --policy {name}`, "
        f"{datetime.date.today().isoformat()}, {cpu}, torch {torch.__version__}.\n\n"
        f"{table}\n"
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


if __name__ == "__main__":
    main()
