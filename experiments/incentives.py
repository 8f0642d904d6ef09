"""What each success reading pays each controller: the training return's incentives, measured.

For each fixed controller (the PID tuned on the Table-1 metric, the PID tuned on the literal
training return, constant poles) one batch of ``train`` episodes is simulated over the full
horizon (the same episodes for every controller: :func:`~torchrl_bier.envs.metrics.scenario_seed`
of ``--seed``), its tracking errors are recorded, and the rewards of each success reading
(:data:`~torchrl_bier.envs.task.SUCCESS_MODES`) are computed from them with the naive reference
:func:`~torchrl_bier.envs.task.episode_rewards` (a fixed controller's trajectory does not depend on
the reward, and a terminating reading ends the episode at its success step). Reported per
controller and reading: the undiscounted and discounted (``--gamma``) training return, the mean
episode length, the success rate, and what B2 (the optimistic memory: admit a transition when its
reward is >= the running mean of the rewards before it) sees: the mean reward per transition as paid
and the share of transitions at or above it.

The reading satisfies the paper's sentence ("the maximum sum of returns is obtained only by
stabilising the vehicle") on these controllers when the PID tuned on the metric, which stabilises
(succeeds) the earliest, gets the highest return.

Run::

    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.incentives   # ~1 min;
    docs/results/incentives/
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.incentives"
    )

import argparse
import dataclasses
import datetime
import json
import os
import tempfile
import time

import torch

from experiments.runner.provenance import (
    machine_info,  # the runner's record of the machine
)
from torchrl_bier.envs import fixed_pid_poles, make_uuv_env
from torchrl_bier.envs.metrics import scenario_seed
from torchrl_bier.envs.task import (
    SUCCESS_MODES,
    UUVTaskConfig,
    episode_rewards,
    update_in_threshold_steps,
)

OUT_DIR = os.path.join("docs", "results", "incentives")


def controllers() -> dict[str, torch.Tensor]:
    """The fixed controllers compared (18 poles each)."""
    return {
        "PID tuned on the metric": fixed_pid_poles(torch.float64),
        "PID tuned on the literal training return": fixed_pid_poles(
            torch.float64, objective="training_return"
        ),
        "constant poles 0.5": torch.full((18,), 0.5, dtype=torch.float64),
    }


def rollout_errors(
    poles: torch.Tensor, *, episodes: int, seed: int, scenario: str = "train"
) -> torch.Tensor:
    """Tracking errors ``[episodes, horizon, 6]`` of full-horizon episodes under fixed ``poles``."""
    env = make_uuv_env(
        scenario,
        num_envs=episodes,
        seed=scenario_seed(seed, scenario),
        dtype=torch.float64,
        terminate_on_success=False,
    )
    td = env.reset()
    action = poles.expand(episodes, 18)
    errors = []
    with torch.no_grad():
        for _ in range(env.base_env.max_episode_steps):
            td = env.step(td.set("action", action))
            errors.append(td["next", "errors"].clone())
            td = env.step_mdp(td)
    return torch.stack(errors, 1)


def incentives(
    errors: torch.Tensor, task: UUVTaskConfig, gamma: float
) -> dict[str, float]:
    """The reading's return, length, success and B2's view for a batch of error sequences."""
    rewards, length = episode_rewards(errors, task)
    steps = torch.arange(rewards.shape[-1], dtype=rewards.dtype)
    alive = steps < length.unsqueeze(-1)
    paid = rewards[alive]
    mean_paid = float(paid.mean())
    run = torch.zeros(errors.shape[0], 1, dtype=torch.long)
    succeeded = torch.zeros(errors.shape[0], dtype=torch.bool)
    for t in range(errors.shape[1]):
        run = update_in_threshold_steps(errors[:, t], run, task.success_threshold)
        succeeded |= (run[:, 0] >= task.success_steps) & alive[:, t]
    return {
        "return": float(rewards.sum(-1).mean()),
        "discounted_return": float((rewards * gamma**steps).sum(-1).mean()),
        "length": float(length.double().mean()),
        "success_rate": float(succeeded.double().mean()),
        "mean_reward_per_transition": mean_paid,
        "share_at_or_above_mean": float((paid >= mean_paid).double().mean()),
        "max_reward": float(paid.max()),
    }


def markdown(rows: list[dict], gamma: float) -> str:
    head = (
        "| reading | controller | return | discounted return (gamma "
        + f"{gamma:g}"
        + ") | mean length | success "
        "| mean reward per transition (B2's running mean) | transitions >= that mean |"
    )
    lines = [head, "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(
            f"| `{r['success_mode']}` | {r['controller']} | {r['return']:,.0f} | "
            f"{r['discounted_return']:,.0f} "
            f"| {r['length']:.0f} | {r['success_rate']:.2f} | "
            f"{r['mean_reward_per_transition']:.1f} "
            f"| {r['share_at_or_above_mean']:.2f} |"
        )
    lines.append("")
    for mode in dict.fromkeys(r["success_mode"] for r in rows):
        mine = [r for r in rows if r["success_mode"] == mode]
        for key in ("return", "discounted_return"):
            best = max(mine, key=lambda r: r[key])["controller"]
            lines.append(f"- `{mode}`, {key.replace('_', ' ')}: highest for **{best}**")
    return "\n".join(lines) + "\n"


def _write(path: str, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix=".tmp-")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--episodes", type=int, default=64)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--out-dir", default=OUT_DIR)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    start = time.time()
    rows = []
    for name, poles in controllers().items():
        errors = rollout_errors(poles, episodes=args.episodes, seed=args.seed)
        for mode in SUCCESS_MODES:
            row = {
                "controller": name,
                "success_mode": mode,
                **incentives(errors, UUVTaskConfig(success_mode=mode), args.gamma),
            }
            rows.append(row)
    rows.sort(key=lambda r: SUCCESS_MODES.index(r["success_mode"]))
    os.makedirs(args.out_dir, exist_ok=True)
    meta = {
        "episodes": args.episodes,
        "seed": args.seed,
        "scenario": "train",
        "gamma": args.gamma,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec="seconds"
        ),
        "command": "python -m experiments.incentives "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "machine": machine_info(),
        "wall_time_s": round(time.time() - start, 1),
        "task": dataclasses.asdict(UUVTaskConfig()),
    }
    _write(
        os.path.join(args.out_dir, "incentives.json"),
        json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n",
    )
    _write(os.path.join(args.out_dir, "incentives.md"), markdown(rows, args.gamma))
    print(markdown(rows, args.gamma))
    print(f"done: {len(rows)} rows in {time.time() - start:.0f} s -> {args.out_dir}")
    return rows


if __name__ == "__main__":
    main()
