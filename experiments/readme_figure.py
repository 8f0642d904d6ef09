"""The README's episode figure, regenerated from the shipped policy, its title naming the file hash.

One evaluation episode of ``--scenario`` (default S6), every controller on the same initial state
and current: the shipped policy (``--policy``, default ``uuv-bier``), the training-tuned PID, the
PID tuned on ``train-current`` and the UUV Simulator's PID. The figure's title names the policy
and the first 12 hex digits of the SHA-256 of its ``.pt`` file; the sidecar
``docs/figures/episode_<scenario>.json`` records the whole hash, the command and the date, and
``tests/experiments/test_readme_figure.py`` checks that it matches the shipped file, so a
re-shipped policy without a regenerated figure fails the tests::

    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.readme_figure
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.readme_figure"
    )

import argparse
import datetime
import hashlib
import json
import os
from pathlib import Path

import torch

from experiments.box_oracle import current_pid_poles
from torchrl_bier.envs import fixed_pid_poles
from torchrl_bier.envs.simulator_pid import simulator_pid_controller
from torchrl_bier.training.evaluation import episode_traces, policy_controller
from torchrl_bier.training.plots import plot_episode
from torchrl_bier.training.policies import load_shipped_policy, policy_dir

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "figures"
EPISODES, INDEX, SEED = 4, 0, 0


def policy_sha256(name: str) -> str:
    """SHA-256 (hex) of the shipped policy's ``.pt`` file."""
    with open(os.path.join(policy_dir(), name + ".pt"), "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def sidecar_path(scenario: str) -> Path:
    return FIGURES / f"episode_{scenario}.json"


def make_figure(policy: str, scenario: str) -> dict:
    """Writes ``docs/figures/episode_<scenario>.png`` and its sidecar; returns the sidecar."""
    actor, cfg, _ = load_shipped_policy(policy)
    digest = policy_sha256(policy)
    controllers = {
        f"SAC+BIER ({policy})": policy_controller(actor, cfg),
        "tuned PID": fixed_pid_poles(),
        "train-current PID": current_pid_poles(),
        "simulator PID": simulator_pid_controller(),
    }
    traces = episode_traces(
        controllers,
        scenario=scenario,
        seed=SEED,
        num_episodes=EPISODES,
        index=INDEX,
    )
    out = FIGURES / f"episode_{scenario}.png"
    plot_episode(
        traces,
        str(out),
        title=f"{policy} (sha256 {digest[:12]}), scenario {scenario}: episode {INDEX} "
        f"of {EPISODES}, seed {SEED}",
    )
    record = {
        "figure": str(out.relative_to(ROOT)),
        "policy": policy,
        "policy_sha256": digest,
        "scenario": scenario,
        "norm_return": {k: round(v["norm_return"], 4) for k, v in traces.items()},
        "command": f"python -m experiments.readme_figure --policy {policy} "
        f"--scenario {scenario}",
        "date": datetime.date.today().isoformat(),
    }
    sidecar_path(scenario).write_text(json.dumps(record, indent=1) + "\n")
    return record


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", default="uuv-bier")
    parser.add_argument("--scenario", default="s6")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    print(json.dumps(make_figure(args.policy, args.scenario), indent=1))


if __name__ == "__main__":
    main()
