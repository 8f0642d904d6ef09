"""Why a UUV run learns or does not: its entropy, temperature, critic error and learned poles.

For each finished run of a UUV study (``docs/results/<study>/<label>/`` for the logs, and its
checkpoint under ``runs/studies/<study>/<label>/`` when it is still on this machine) this prints
and writes (``docs/results/<study>/report/diagnostics.md``):

- the periodic deterministic evaluation (first, best, last) against the fixed PID on the same kind
  of episodes (32 ``baseline`` episodes; the PID's value is measured here on the trainer's
  evaluation episodes, seed ``run seed + 10,000``);
- the policy's entropy and temperature at the end (the v2 target is ``-18`` for 18 action
  dimensions), and the critic's root-mean-square TD error ``sqrt(2 loss_qvalue)`` (TorchRL's SAC
  loss is half the mean squared error) next to the per-step reward gap that separates good
  controllers (the PID's mean normalised return minus 0.99 of it, in reward units: about 1 % of C1);
- from the checkpoint: the deterministic policy's poles over one ``baseline`` episode relative to
  the fixed PID's (geometric mean of learned / PID per DoF, over the first 50 steps and the rest),
  and the mean |a| of a residual policy.

Run::

    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.pilot_diagnostics --study uuv-objective-pilot
"""

from __future__ import annotations

import argparse
import csv
import math
import os

import torch

from torchrl_bier.envs import evaluate_controller, fixed_pid_poles, make_uuv_env
from torchrl_bier.envs.pid import RESIDUAL_ACTION_DIMS, residual_poles
from torchrl_bier.training.checkpoint import load_policy
from torchrl_bier.training.evaluation import deterministic
from torchrl_bier.training.tasks import uuv_env_kwargs

DOFS = ("u", "v", "w", "phi", "theta", "psi")


def _csv(path: str) -> list[tuple[float, float]]:
    if not os.path.isfile(path):
        return []
    with open(path) as f:
        return [(float(a), float(b)) for a, b in csv.reader(f)]


def learned_poles(
    checkpoint: str, *, seed: int = 0, steps: int = 500
) -> tuple[torch.Tensor, torch.Tensor]:
    """The deterministic policy's poles ``[steps, 18]`` over one ``baseline`` episode,
    and its actions."""
    actor, cfg = load_policy(checkpoint)
    env = make_uuv_env(
        "baseline",
        num_envs=1,
        seed=seed,
        terminate_on_success=False,
        **uuv_env_kwargs(cfg),
    )
    policy = deterministic(actor)
    td = env.reset()
    actions = []
    with torch.no_grad():
        for _ in range(steps):
            td = policy(td)
            actions.append(td["action"][0].clone())
            td = env.step_mdp(env.step(td))
    a = torch.stack(actions)
    pid = env.transform[0]
    lo, hi = pid.config.tau_min, pid.config.tau_max
    if cfg.action_mode in RESIDUAL_ACTION_DIMS:
        poles = residual_poles(
            a,
            pid.base_poles.to(a.dtype),
            scale=pid.residual_scale,
            tau_min=lo,
            tau_max=hi,
        )
    else:
        poles = a.clamp(lo, hi)
    return poles, a


def diagnose(results: str, runs: str, study: str) -> list[dict]:
    rows = []
    for label in sorted(os.listdir(os.path.join(results, study))):
        logs = os.path.join(results, study, label, "logs", "scalars")
        if not os.path.isdir(logs):
            continue
        ev = _csv(os.path.join(logs, "eval", "norm_return_mean.csv"))
        ent = _csv(os.path.join(logs, "train", "entropy.csv"))
        alpha = _csv(os.path.join(logs, "train", "alpha.csv"))
        lq = _csv(os.path.join(logs, "train", "loss_qvalue.csv"))
        seed = int(label.rsplit("seed", 1)[1])
        row = {
            "run": label,
            "eval_first": ev[0][1] if ev else math.nan,
            "eval_best": max(v for _, v in ev) if ev else math.nan,
            "eval_last": ev[-1][1] if ev else math.nan,
            "entropy_last": ent[-1][1] if ent else math.nan,
            "alpha_last": alpha[-1][1] if alpha else math.nan,
            "td_rms_last": math.sqrt(2 * sum(v for _, v in lq[-10:]) / len(lq[-10:]))
            if lq
            else math.nan,
        }
        row["pid_same_episodes"] = evaluate_controller(
            fixed_pid_poles(), scenario="baseline", num_episodes=32, seed=seed + 10_000
        )["norm_return_mean"]
        ckpt = os.path.join(runs, study, label, "checkpoint.pt")
        if os.path.isfile(ckpt):
            poles, a = learned_poles(ckpt)
            ratio = (poles / fixed_pid_poles(poles.dtype)).log()
            row["early_ratio"] = {
                d: math.exp(float(ratio[:50, 3 * i : 3 * i + 3].mean()))
                for i, d in enumerate(DOFS)
            }
            row["late_ratio"] = {
                d: math.exp(float(ratio[50:, 3 * i : 3 * i + 3].mean()))
                for i, d in enumerate(DOFS)
            }
            row["mean_abs_action"] = float(a.abs().mean())
        rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    gap = 0.01 * 40.0 * 0.934  # 1 % of the PID's mean reward per step
    lines = [
        f"Per-step reward gap of 1 % between good controllers: {gap:.2f} (C1 x 0.934 x 0.01).",
        "",
        "| run | eval first / best / last | PID, same episodes | entropy (target -18) "
        "| temperature | critic RMS TD error "
        "| learned / PID poles, first 50 steps (u v w phi theta psi) | the rest | mean abs(a) |",
        "|---|---|---:|---:|---:|---:|---|---|---:|",
    ]
    for r in rows:
        early = " ".join(f"{v:.2f}" for v in r.get("early_ratio", {}).values()) or "—"
        late = " ".join(f"{v:.2f}" for v in r.get("late_ratio", {}).values()) or "—"
        act = f"{r['mean_abs_action']:.2f}" if "mean_abs_action" in r else "—"
        lines.append(
            f"| {r['run']} | {r['eval_first']:.3f} / {r['eval_best']:.3f} / {r['eval_last']:.3f} "
            f"| {r['pid_same_episodes']:.3f} | {r['entropy_last']:.1f} | {r['alpha_last']:.3g} "
            f"| {r['td_rms_last']:.2f} | {early} | {late} | {act} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--study", default="uuv-objective-pilot")
    p.add_argument("--results", default=os.path.join("docs", "results"))
    p.add_argument("--runs", default=os.path.join("runs", "studies"))
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    rows = diagnose(args.results, args.runs, args.study)
    text = markdown(rows)
    out = os.path.join(args.results, args.study, "report")
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "diagnostics.md"), "w") as f:
        f.write(text)
    print(text)
    print(f"done: {len(rows)} runs -> {out}/diagnostics.md")


if __name__ == "__main__":
    main()
