"""The paper's MuJoCo ablation (section VI): BIER vs CER (and B1, B2 alone) on gymnasium -v5 tasks.

For each task and buffer, trains ``--seeds`` runs with the task's preset (original SAC v2
hyper-parameters), then plots the mean episode return over a moving window of 100 episodes
with the std shaded, as the paper's Figures 4-9. Runs resume where they stopped.

    .venv/bin/python experiments/mujoco_ablation.py --presets hopper --buffers bier cer b1 b2 \
        --seeds 0 1 2 total_frames=300000
"""
from __future__ import annotations

import argparse
import json
import os

import torch

from torchrl_bier.training import Trainer, apply_overrides, get_preset
from torchrl_bier.training.plots import plot_runs


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--presets", nargs="+", default=["hopper"])
    p.add_argument("--buffers", nargs="+", default=["bier", "cer"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--log-dir", default="runs/mujoco")
    p.add_argument("--out", default="docs/results/mujoco")
    p.add_argument("overrides", nargs="*")
    args = p.parse_args()
    torch.set_num_threads(1)
    os.makedirs(args.out, exist_ok=True)
    for preset in args.presets:
        runs: dict[str, list[str]] = {}
        finals = {}
        for kind in args.buffers:
            for seed in args.seeds:
                cfg = apply_overrides(get_preset(preset), [
                    f"log_dir={args.log_dir}", f"buffer.kind={kind}", f"seed={seed}", *args.overrides])
                trainer = Trainer(cfg, resume=True)
                summary = trainer.train()
                runs.setdefault(kind.upper(), []).append(trainer.run_dir)
                finals[os.path.basename(trainer.run_dir)] = summary
        png = plot_runs(runs, os.path.join(args.out, f"{preset}.png"), metric="episode/return",
                        window=100, title=f"{preset}: episode return (moving window 100)")
        with open(os.path.join(args.out, f"{preset}.json"), "w") as f:
            json.dump(finals, f, indent=2)
        print(f"{preset}: {png}")


if __name__ == "__main__":
    main()
