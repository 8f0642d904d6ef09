"""Reproduce the paper's UUV comparison: train SAC+BIER and SAC+CER, then Table 1 and Figure 3.

Trains one run per (buffer, seed) with the chosen preset (``uuv-paper`` is the paper's
3000 episodes: days on a laptop CPU; ``uuv-quick`` minutes), evaluates every final checkpoint
and the fixed-pole PID on the baseline and the six scenarios (500 episodes each by default,
the same episodes for every controller), and writes to ``--out``:

- ``table1.csv`` / ``table1.md``: mean RMSE per step and normalised return +- std (Table 1 layout);
- ``norm_return.png`` / ``rmse.png``: learning curves (moving window, std shaded, PID dashed).

Runs resume where they stopped (``--resume`` semantics of the trainer), so the script can be
killed and restarted.

    .venv/bin/python experiments/uuv_table1.py --preset uuv-quick --seeds 0 1 --out docs/results/uuv-quick
"""
from __future__ import annotations

import argparse
import os

import torch

from torchrl_bier.envs.baseline import fixed_pid_poles
from torchrl_bier.training import Trainer, apply_overrides, get_preset
from torchrl_bier.training.evaluation import (
    TABLE_SCENARIOS, evaluate_table, load_policy, policy_controller, write_table,
)
from torchrl_bier.training.plots import plot_runs


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--preset", default="uuv-quick")
    p.add_argument("--buffers", nargs="+", default=["bier", "cer"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--log-dir", default="runs/table1")
    p.add_argument("--out", default="docs/results/table1")
    p.add_argument("overrides", nargs="*")
    args = p.parse_args()
    torch.set_num_threads(1)
    runs: dict[str, list[str]] = {}
    for kind in args.buffers:
        for seed in args.seeds:
            cfg = apply_overrides(get_preset(args.preset), [
                f"log_dir={args.log_dir}", f"buffer.kind={kind}", f"seed={seed}", *args.overrides])
            trainer = Trainer(cfg, resume=True)
            trainer.train()
            runs.setdefault(f"SAC+{kind.upper()}", []).append(trainer.run_dir)
    controllers = {}
    for label, dirs in runs.items():
        for d in dirs:  # one column per seed; label the first seed plainly
            actor, cfg = load_policy(os.path.join(d, "checkpoint.pt"))
            name = label if len(dirs) == 1 else f"{label} ({os.path.basename(d)})"
            controllers[name] = policy_controller(actor, cfg)
    controllers["PID"] = fixed_pid_poles()
    rows = evaluate_table(controllers, scenarios=TABLE_SCENARIOS, num_episodes=args.episodes,
                          seed=2023, progress=True)
    csv_path, md_path = write_table(rows, args.out)
    pid = next(r for r in rows if r["controller"] == "PID" and r["scenario"] == "baseline")
    for metric, ref in (("norm_return", pid["norm_return_mean"]), ("rmse", pid["rmse_mean"])):
        plot_runs(runs, os.path.join(args.out, f"{metric}.png"), metric=f"episode/{metric}",
                  window=100, reference={"fixed PID": ref})
    print(open(md_path).read())
    print(f"written: {csv_path}, {md_path}, curves in {args.out}")


if __name__ == "__main__":
    main()
