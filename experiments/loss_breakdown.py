"""Where a controller loses to the fixed PIDs: normalised return and errors per DoF and phase.

For each controller (a shipped policy by name, or a run's last or best policy) and each Table-1
scenario, this runs the controller, the training-tuned PID and the PID tuned on ``train-current``
on the same ``--episodes`` full-horizon episodes (``--seed``, default 6161: used nowhere else) and
splits the episode into phases:

- ``transient``: steps 1-100 (the approach to the set point);
- ``steady``: steps 201-500;
- ``after-change``: the 100 steps from the current's jump on (S5/S6 and ``train-current``'s
  jumps; the jump step is read from the env's ``current_ned``, episode by episode);
- ``all``: the whole episode (Table 1's normalised return).

Per phase it reports the normalised-return contribution (the mean over the phase's steps of
``exp(-(C2 e_L2)^2)``) minus the training-tuned PID's and minus the best fixed PID's (the better
of the two PIDs on the scenario's episodes), with 95 % BCa bootstrap CIs of the paired
per-episode differences, and the mean ``|error|`` per DoF minus the training-tuned PID's (m for
u, v, w; rad for phi, theta, psi; positive: the controller is worse). Writes
``docs/results/loss-breakdown/<name>.md`` and ``.csv``::

    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.loss_breakdown --policy uuv-bier
    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.loss_breakdown \\
        --run midpoint-s0=runs/studies/uuv-adaptive-pilot/uuv-prior-midpoint-seed0 --which last

(about 1 CPU-minute per controller with the defaults.)
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.loss_breakdown"
    )

import argparse
import csv
import datetime
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from experiments.box_oracle import current_pid_poles
from experiments.oracle_pid import paired_ci
from experiments.runner.provenance import machine_info
from torchrl_bier.envs import fixed_pid_poles, make_uuv_env
from torchrl_bier.envs.metrics import _pole_policy, scenario_seed
from torchrl_bier.envs.scenarios import TABLE_SCENARIOS, get_scenario
from torchrl_bier.envs.task import UUVTaskConfig
from torchrl_bier.training.checkpoint import POLICY_CHOICES, load_policy, policy_path
from torchrl_bier.training.evaluation import policy_controller
from torchrl_bier.training.policies import load_shipped_policy

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "loss-breakdown"
DOFS = ("u", "v", "w", "phi", "theta", "psi")
PHASES = ("all", "transient", "steady", "after-change")
TRANSIENT_STEPS, STEADY_FROM, AFTER_CHANGE_STEPS = 100, 200, 100


def rollout(controller, scenario: str, *, episodes: int, seed: int) -> dict:
    """``[N, T]`` per-step reward share ``exp(-(C2 e_L2)^2)``, ``[N, T, 6]`` |errors| and the
    ``[N]`` jump step (-1: no jump) of ``controller`` on ``scenario``'s episodes."""
    ctrl, kwargs = controller if isinstance(controller, tuple) else (controller, {})
    env = make_uuv_env(
        scenario,
        num_envs=episodes,
        seed=scenario_seed(seed, get_scenario(scenario).name),
        terminate_on_success=False,
        **kwargs,
    )
    policy = _pole_policy(ctrl, env) if isinstance(ctrl, torch.Tensor) else ctrl
    c2 = UUVTaskConfig.error_scale
    shares, errors, currents = [], [], []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for _ in range(int(env.base_env.max_episode_steps)):
            td = env.step(policy(td))
            nxt = td.get("next")
            shares.append(
                torch.exp(-((c2 * nxt.get("e_l2").reshape(-1).double()) ** 2))
            )
            errors.append(nxt.get("errors").double().abs())
            currents.append(nxt.get("current_ned").double())
            td = env.step_mdp(td)
    env.close()
    cur = torch.stack(currents, 1)
    changed = (cur[:, 1:] - cur[:, :-1]).abs().amax(-1) > 1e-9
    first = torch.where(changed.any(1), changed.float().argmax(1) + 1, -1)
    return {
        "share": torch.stack(shares, 1),
        "errors": torch.stack(errors, 1),
        "jump": first,
    }


def phase_masks(jump: torch.Tensor, steps: int) -> dict[str, torch.Tensor]:
    """``[N, T]`` boolean masks of :data:`PHASES` (``after-change`` empty without a jump)."""
    t = torch.arange(steps).expand(len(jump), steps)
    after = (jump[:, None] >= 0) & (t >= jump[:, None])
    return {
        "all": torch.ones_like(t, dtype=torch.bool),
        "transient": t < TRANSIENT_STEPS,
        "steady": t >= STEADY_FROM,
        "after-change": after & (t < jump[:, None] + AFTER_CHANGE_STEPS),
    }


def _phase_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Per-episode mean of ``x`` ``[N, T(, D)]`` over the masked steps (NaN where none)."""
    m = mask.double() if x.ndim == 2 else mask.double()[..., None]
    return (x * m).sum(1) / m.sum(1)


def breakdown(name: str, controller, *, episodes: int, seed: int) -> list[dict]:
    """The rows of one controller: scenario x phase."""
    rows = []
    for scenario in TABLE_SCENARIOS:
        kw = dict(episodes=episodes, seed=seed)
        tuned = rollout(fixed_pid_poles(), scenario, **kw)
        current = rollout(current_pid_poles(), scenario, **kw)
        mine = rollout(controller, scenario, **kw)
        masks = phase_masks(tuned["jump"], tuned["share"].shape[1])
        whole = masks["all"]
        better = (
            _phase_mean(current["share"], whole).mean()
            > _phase_mean(tuned["share"], whole).mean()
        )
        best = current if better else tuned
        for phase in PHASES:
            mask = masks[phase]
            keep = mask.any(1)
            if not bool(keep.any()):
                continue
            ours = _phase_mean(mine["share"], mask)[keep]
            row = {"controller": name, "scenario": scenario, "phase": phase}
            row["episodes"] = int(keep.sum())
            for key, ref in (("tuned", tuned), ("best_fixed", best)):
                diff = (ours - _phase_mean(ref["share"], mask)[keep]).numpy()
                low, high = paired_ci(diff) if len(diff) > 1 else (float("nan"),) * 2
                row |= {f"minus_{key}": float(diff.mean())}
                row |= {f"minus_{key}_low": low, f"minus_{key}_high": high}
            row["best_fixed_is"] = "train-current" if better else "tuned"
            err = (
                _phase_mean(mine["errors"], mask)[keep]
                - _phase_mean(tuned["errors"], mask)[keep]
            )
            row |= {
                f"d_abs_error_{d}": float(v)
                for d, v in zip(DOFS, err.mean(0), strict=True)
            }
            rows.append(row)
    return rows


def write(name: str, rows: list[dict], *, episodes: int, seed: int) -> str:
    """``<name>.csv`` and ``<name>.md`` under :data:`OUT`; the markdown table."""
    OUT.mkdir(parents=True, exist_ok=True)
    with open(OUT / f"{name}.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    head = (
        "| scenario | phase | - tuned PID [95 % CI] | - best fixed PID [95 % CI] | "
        + " | ".join(f"d abs err {d}" for d in DOFS)
        + " |"
    )
    lines = [head, "|---|---|---:|---:|" + "---:|" * len(DOFS)]
    for r in rows:
        lines.append(
            f"| {r['scenario']} | {r['phase']} | {r['minus_tuned']:+.4f} "
            f"[{r['minus_tuned_low']:+.4f}, {r['minus_tuned_high']:+.4f}] | "
            f"{r['minus_best_fixed']:+.4f} [{r['minus_best_fixed_low']:+.4f}, "
            f"{r['minus_best_fixed_high']:+.4f}] ({r['best_fixed_is']}) | "
            + " | ".join(f"{r[f'd_abs_error_{d}']:+.4f}" for d in DOFS)
            + " |"
        )
    table = "\n".join(lines)
    (OUT / f"{name}.md").write_text(
        f"# Where `{name}` loses: per phase and DoF\n\n"
        f"`python -m experiments.loss_breakdown` on {episodes} full-horizon episodes per "
        f"scenario (seed {seed}), the same for the controller and both fixed PIDs. Phases: "
        f"transient = steps 1-{TRANSIENT_STEPS}, steady = steps {STEADY_FROM + 1}-500, "
        f"after-change = the {AFTER_CHANGE_STEPS} steps from the current's jump. Columns 3-4: "
        "the normalised-return share (mean of exp(-(C2 e_L2)^2) over the phase's steps) "
        "minus the PID's, 95 % BCa bootstrap CI of the paired per-episode difference; "
        "the best fixed PID is the better of the training-tuned and train-current PIDs on "
        "the scenario's episodes (named). `d abs err`: mean |error| minus the training-"
        "tuned PID's (m; rad), positive = worse.\n\n"
        f"{table}\n\nWritten {datetime.date.today().isoformat()} on "
        f"{machine_info()['cpu_model']}, torch {torch.__version__}.\n"
    )
    return table


def _controllers(args) -> dict:
    out = {}
    for name in args.policy:
        actor, cfg, _ = load_shipped_policy(name)
        out[name] = policy_controller(actor, cfg)
    for spec in args.run:
        label, sep, folder = spec.partition("=")
        if not sep or not label or not folder:
            raise SystemExit(f"--run must be LABEL=RUN_FOLDER, got {spec!r}")
        if label in out:
            raise SystemExit(f"--run: the label {label!r} is used twice")
        actor, cfg = load_policy(policy_path(folder, which=args.which))
        out[label] = policy_controller(actor, cfg)
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", action="append", default=[], help="shipped policy")
    parser.add_argument(
        "--run", action="append", default=[], help="LABEL=RUN_FOLDER (a run's policy)"
    )
    parser.add_argument("--which", choices=POLICY_CHOICES, default="last")
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--seed", type=int, default=6161)
    args = parser.parse_args(argv)
    if args.episodes < 2:
        parser.error(f"--episodes must be >= 2, got {args.episodes}")
    if not (args.policy or args.run):
        args.policy = ["uuv-bier"]
    torch.set_num_threads(1)
    for name, controller in _controllers(args).items():
        rows = breakdown(name, controller, episodes=args.episodes, seed=args.seed)
        print(write(name, rows, episodes=args.episodes, seed=args.seed))


if __name__ == "__main__":
    main()
