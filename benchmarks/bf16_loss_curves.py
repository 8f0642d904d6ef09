"""fp32 and bf16 SAC updates on the same fixed stream of batches: how far apart do the
loss curves drift?

Two agents with identical initial parameters (``precision="fp32"`` and
``precision="bf16"``) are updated on the same stream of mini-batches drawn from a fixed
synthetic transition set, with the same noise draws (the global RNG is re-seeded before
every update), so the only difference is the arithmetic. The transition set is a small
learnable task at the requested sizes: observations ``s ~ N(0, 1)``, actions uniform in
the box, reward ``r = 40 sigmoid(w_s . s + w_a . a_norm)`` (the UUV reward's range, [0,
40]), next observation ``tanh(A s + B a_norm)``, 2 % terminal transitions.

For each loss the script reports the mean over consecutive windows of updates for both precisions
and the relative gap ``|mean_bf16 - mean_fp32| / mean(|fp32 loss|)`` over the window (the
actor loss changes sign, so it is scaled by the mean absolute fp32 loss of the window).

Run: ``OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.bf16_loss_curves [--updates 1000
--window 100]`` (``--case v1`` is the paper's UUV agent with full-batch critics,
``--case v2-hopper`` the MuJoCo v2 agent at Hopper's sizes; ``--markdown PATH`` also
writes the table).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time
import warnings

import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from torchrl_bier.agents.sac import SACAgentConfig, make_sac_agent

CASES = {
    # name: (config, obs dim, action dim, low, high)
    "v1": (
        SACAgentConfig.paper_v1(full_batch_critics=True, shuffle_batch=False),
        126,
        18,
        0.025,
        3.338,
    ),
    "v2-hopper": (SACAgentConfig.original_sac_v2(), 11, 3, -1.0, 1.0),
}
LOSSES = ("loss_qvalue", "loss_value", "loss_actor", "loss_alpha")


def transition_set(
    obs_dim: int,
    act_dim: int,
    low: float,
    high: float,
    *,
    size: int = 4096,
    seed: int = 0,
) -> TensorDict:
    """The fixed synthetic transition set (see the module docstring)."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(size, obs_dim, generator=g)
    unit = torch.rand(size, act_dim, generator=g)
    action = low + (high - low) * unit
    a_norm = 2 * unit - 1
    w_s = torch.randn(obs_dim, generator=g) / obs_dim**0.5
    w_a = torch.randn(act_dim, generator=g) / act_dim**0.5
    reward = 40 * torch.sigmoid(obs @ w_s + a_norm @ w_a).unsqueeze(-1)
    a_mat = torch.randn(obs_dim, obs_dim, generator=g) / obs_dim**0.5
    b_mat = torch.randn(act_dim, obs_dim, generator=g) / act_dim**0.5
    next_obs = torch.tanh(obs @ a_mat + a_norm @ b_mat)
    terminated = torch.rand(size, 1, generator=g) < 0.02
    return TensorDict(
        {
            "observation": obs,
            "action": action,
            "next": {
                "observation": next_obs,
                "reward": reward,
                "done": terminated.clone(),
                "terminated": terminated,
            },
        },
        [size],
    )


def loss_curves(
    case: str, updates: int, *, batch_size: int = 256, seed: int = 0
) -> dict[str, dict[str, list[float]]]:
    """``{precision: {loss name: [value per update]}}`` for fp32 and bf16 on the same
    batch stream."""
    config, obs_dim, act_dim, low, high = CASES[case]
    data = transition_set(obs_dim, act_dim, low, high, seed=seed)
    spec = Bounded(low=low, high=high, shape=(act_dim,))
    agents = {}
    for precision in ("fp32", "bf16"):
        torch.manual_seed(seed)
        agents[precision] = make_sac_agent(
            observation_spec_or_dim=obs_dim,
            action_spec=spec,
            config=config.replace(precision=precision),
            seed=seed,
        )
    g = torch.Generator().manual_seed(seed + 1)
    curves: dict[str, dict[str, list[float]]] = {
        p: {k: [] for k in LOSSES} for p in agents
    }
    for i in range(updates):
        batch = data[torch.randint(0, data.shape[0], (batch_size,), generator=g)]
        for precision, agent in agents.items():
            # the same noise draws for both precisions
            torch.manual_seed(seed * 1_000_003 + i)
            info = agent.update(batch.clone())
            for key in LOSSES:
                curves[precision][key].append(info.get(key, 0.0))
    return curves


def window_gaps(curves, window: int) -> list[dict[str, tuple[float, float, float]]]:
    """Per window and loss: ``(mean fp32, mean bf16, |mean bf16 - mean fp32| / mean |fp32|)``."""
    n = len(curves["fp32"]["loss_qvalue"])
    rows = []
    for start in range(0, n - window + 1, window):
        row = {}
        for key in LOSSES:
            a = torch.tensor(
                curves["fp32"][key][start : start + window], dtype=torch.float64
            )
            b = torch.tensor(
                curves["bf16"][key][start : start + window], dtype=torch.float64
            )
            scale = float(a.abs().mean())
            gap = abs(float(b.mean() - a.mean())) / scale if scale > 0 else 0.0
            row[key] = (float(a.mean()), float(b.mean()), gap)
        rows.append(row)
    return rows


def update_gaps(curves) -> dict[str, tuple[float, float]]:
    """Per loss: median and max over updates of ``|bf16 - fp32| / |fp32|`` (same update,
    same batch)."""
    out = {}
    for key in LOSSES:
        a = torch.tensor(curves["fp32"][key], dtype=torch.float64)
        b = torch.tensor(curves["bf16"][key], dtype=torch.float64)
        rel = (b - a).abs() / a.abs().clamp_min(1e-12)
        out[key] = (float(rel.median()), float(rel.max()))
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=1000)
    parser.add_argument("--window", type=int, default=100)
    parser.add_argument("--cases", default="v1,v2-hopper")
    parser.add_argument("--markdown", default=None)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    warnings.filterwarnings("ignore")
    lines = [
        f"date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M UTC}; machine: "
        f"{platform.processor() or platform.machine()}, torch {torch.__version__}, "
        f"threads {torch.get_num_threads()}",
        "command: OMP_NUM_THREADS=1 python -m benchmarks.bf16_loss_curves --updates "
        f"{args.updates} "
        f"--window {args.window} --cases {args.cases}",
        "",
    ]
    for case in args.cases.split(","):
        t = time.perf_counter()
        curves = loss_curves(case, args.updates)
        rows = window_gaps(curves, args.window)
        keys = [k for k in LOSSES if any(r[k][0] != 0.0 for r in rows)]
        lines.append(
            f"{case} ({time.perf_counter() - t:.0f} s): window means fp32 / bf16 (relative gap)"
        )
        lines.append("")
        lines.append("| updates | " + " | ".join(keys) + " |")
        lines.append("|---|" + "---|" * len(keys))
        for i, row in enumerate(rows):
            cells = [
                f"{row[k][0]:.4g} / {row[k][1]:.4g} ({row[k][2]:.2%})" for k in keys
            ]
            lines.append(
                f"| {i * args.window + 1}-{(i + 1) * args.window} | "
                + " | ".join(cells)
                + " |"
            )
        worst = {k: max(r[k][2] for r in rows) for k in keys}
        per_update = update_gaps(curves)
        lines.append("")
        lines.append(
            f"{case}: largest window gap: "
            + ", ".join(f"{k} {v:.2%}" for k, v in worst.items())
        )
        lines.append(
            f"{case}: per update, |bf16 - fp32| / |fp32| median / max: "
            + ", ".join(
                f"{k} {per_update[k][0]:.2%} / {per_update[k][1]:.2%}"
                for k in keys
                if k != "loss_alpha"
            )
        )
        lines.append("")
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    main()
