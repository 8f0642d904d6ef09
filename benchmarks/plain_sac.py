"""A plain-PyTorch SAC update (CleanRL style), the baseline of ``bench_sac_update.py``.

No TorchRL, no TensorDict: ``nn.Sequential`` networks, tensors in, tensors out, one Adam per
network, Polyak averaging with ``torch._foreach_lerp_``. It computes the *same* losses as
TorchRL's ``SACLoss`` as this project configures it, so that the benchmark compares the cost of
the same mathematics:

* **v1** (the paper): target ``y = r + gamma (1 - terminated) V_target(s')``; Q_i regresses ``y``
  on the i-th half of the batch (TorchRL's v1 split); ``V(s)`` regresses
  ``min_i Q_i(s, a') - alpha log pi(a'|s)`` with ``a' ~ pi(.|s)`` (no gradient into pi or Q);
  the actor minimises ``alpha log pi(a|s) - min_i Q_i(s, a)`` with a second, independent
  reparameterised sample ``a`` and Q parameters held fixed. ``q_full_batch=True`` trains both
  Q networks on the whole batch instead (Haarnoja et al.'s formulation and the paper's Eq. (13),
  more work): ``loss_q = (mse(Q1, y) + mse(Q2, y)) / 2``, the mean over networks and rows, which
  is what ``SACAgentConfig(full_batch_critics=True)`` computes.
* **v2**: clipped double-Q target with Q targets and the entropy term, both Q on the whole batch,
  automatic temperature.

The policy is a tanh-squashed Gaussian mapped to ``[low, high]``; its log-density uses the same
formula as TorchRL's ``TanhNormal`` (``log N(x) - sum log|d tanh/dx| - sum log((high-low)/2)``).

``autocast=True`` evaluates the losses under ``torch.autocast("cpu", dtype=torch.bfloat16)``
(what wrapping a plain update in autocast gives; every output, Q values included, then comes out
of bf16 layers), a reference point for the project's ``precision="bf16"``.

``tests/agents/test_plain_sac_reference.py`` checks that the losses equal TorchRL's ``SACLoss``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn


def mlp(
    in_features: int,
    out_features: int,
    num_cells: Sequence[int] = (256, 256),
    layer_norm: bool = True,
    activation=nn.LeakyReLU,
) -> nn.Sequential:
    """``[Linear -> LayerNorm -> activation] * 2 -> Linear`` with N(0, sqrt(2/fan_in))
    weights and biases."""
    layers: list[nn.Module] = []
    widths = [in_features, *num_cells, out_features]
    for i, (fan_in, width) in enumerate(zip(widths[:-1], widths[1:], strict=True)):
        lin = nn.Linear(fan_in, width)
        with torch.no_grad():
            std = math.sqrt(2.0 / fan_in)
            lin.weight.normal_(0.0, std)
            lin.bias.normal_(0.0, std)
        layers.append(lin)
        if i < len(num_cells):
            if layer_norm:
                layers.append(nn.LayerNorm(width))
            layers.append(activation())
    return nn.Sequential(*layers)


def biased_softplus(
    x: torch.Tensor, bias: float = 1.0, min_val: float = 0.01, lb: float = 1e-4
) -> torch.Tensor:
    """TorchRL's ``biased_softplus_1.0`` scale: ``max(softplus(x + log(expm1(1 - 0.01)))
    + 0.01, 1e-4)``."""
    return (F.softplus(x + math.log(math.expm1(bias - min_val))) + min_val).clamp_min(
        lb
    )


class PlainSAC:
    """Networks, optimisers and one ``update`` of SAC written directly in PyTorch.

    Examples:
        >>> sac = PlainSAC(obs_dim=3, action_dim=2, low=torch.full((2,), -1.0),
        ...                high=torch.ones(2), num_cells=(8, 8))
        >>> obs, act = torch.randn(4, 3), torch.rand(4, 2) * 2 - 1
        >>> done = torch.zeros(4, 1, dtype=torch.bool)
        >>> out = sac.update(obs, act, torch.randn(4, 1), torch.randn(4, 3), done)
        >>> sorted(out)
        ['loss_actor', 'loss_qvalue', 'loss_value']
    """

    def __init__(
        self,
        *,
        obs_dim: int,
        action_dim: int,
        low: torch.Tensor,
        high: torch.Tensor,
        num_cells: Sequence[int] = (256, 256),
        version: str = "v1",
        lr: float = 3e-4,
        critic_weight_decay: float = 1e-3,
        gamma: float = 0.99,
        tau: float = 0.005,
        alpha: float = 1.0,
        q_full_batch: bool = False,
        fused: bool = True,
        layer_norm: bool = True,
        activation=nn.LeakyReLU,
        autocast: bool = False,
    ) -> None:
        if version not in ("v1", "v2"):
            raise ValueError(f"version must be 'v1' or 'v2', got {version!r}")
        self.version, self.gamma, self.tau, self.q_full_batch = (
            version,
            gamma,
            tau,
            q_full_batch,
        )
        self.autocast = autocast
        self.action_dim = action_dim
        self.low, self.high = low.float(), high.float()
        self.center = (self.high + self.low) / 2
        self.half_range = (self.high - self.low) / 2
        self.log_half_range_sum = torch.log(self.half_range.abs()).sum()
        kw = dict(num_cells=num_cells, layer_norm=layer_norm, activation=activation)
        self.actor = mlp(obs_dim, 2 * action_dim, **kw)
        self.q1 = mlp(obs_dim + action_dim, 1, **kw)
        self.q2 = mlp(obs_dim + action_dim, 1, **kw)

        def adam(params, wd):
            return torch.optim.Adam(params, lr=lr, weight_decay=wd, fused=fused)

        self.actor_opt = adam(self.actor.parameters(), 0.0)
        self.q_opt = adam(
            list(self.q1.parameters()) + list(self.q2.parameters()), critic_weight_decay
        )
        self.log_alpha = torch.tensor(math.log(alpha), requires_grad=version == "v2")
        self.target_entropy = -float(action_dim)
        if version == "v1":
            self.v = mlp(obs_dim, 1, **kw)
            self.v_target = mlp(obs_dim, 1, **kw)
            self.v_target.load_state_dict(self.v.state_dict())
            self.v_opt = adam(self.v.parameters(), critic_weight_decay)
            self.online = list(self.v.parameters())
            self.target = list(self.v_target.parameters())
        else:
            self.q1_target = mlp(obs_dim + action_dim, 1, **kw)
            self.q2_target = mlp(obs_dim + action_dim, 1, **kw)
            self.q1_target.load_state_dict(self.q1.state_dict())
            self.q2_target.load_state_dict(self.q2.state_dict())
            self.alpha_opt = adam([self.log_alpha], 0.0)
            self.online = list(self.q1.parameters()) + list(self.q2.parameters())
            self.target = list(self.q1_target.parameters()) + list(
                self.q2_target.parameters()
            )
        for p in self.target:
            p.requires_grad_(False)

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Reparameterised action in ``[low, high]`` and its log-density."""
        loc, raw_scale = self.actor(obs).chunk(2, -1)
        return self.sample_from(loc, biased_softplus(raw_scale))

    def sample_from(self, loc, scale):
        x = loc + scale * torch.randn_like(loc)
        log_n = (
            -((x - loc) ** 2) / (2 * scale**2)
            - scale.log()
            - 0.5 * math.log(2 * math.pi)
        ).sum(-1)
        log_det = (2.0 * (math.log(2.0) - x - F.softplus(-2.0 * x))).sum(-1)
        action = self.center + self.half_range * torch.tanh(x)
        return action, log_n - log_det - self.log_half_range_sum

    def losses(self, obs, act, rew, next_obs, terminated) -> dict[str, torch.Tensor]:
        """All loss terms of one update (the sum is what ``update`` differentiates)."""
        alpha = self.log_alpha.detach().exp()
        rew, not_term = rew.squeeze(-1), (~terminated).squeeze(-1).float()
        n = obs.shape[0]
        q_params_frozen = lambda: _Frozen(self.q1, self.q2)  # noqa: E731
        if self.version == "v1":
            with torch.no_grad():
                y = rew + self.gamma * not_term * self.v_target(next_obs).squeeze(-1)
            sa = torch.cat([obs, act], -1)
            if self.q_full_batch:
                loss_q = 0.5 * (
                    F.mse_loss(self.q1(sa).squeeze(-1), y)
                    + F.mse_loss(self.q2(sa).squeeze(-1), y)
                )
            else:
                h = n // 2
                loss_q = torch.cat(
                    [
                        F.mse_loss(
                            self.q1(sa[:h]).squeeze(-1), y[:h], reduction="none"
                        ),
                        F.mse_loss(
                            self.q2(sa[h:]).squeeze(-1), y[h:], reduction="none"
                        ),
                    ]
                ).mean()
            loc, raw_scale = self.actor(obs).chunk(2, -1)
            scale = biased_softplus(raw_scale)
            with torch.no_grad():
                a_v, logp_v = self.sample_from(loc, scale)
                sa_v = torch.cat([obs, a_v], -1)
                v_target = (
                    torch.min(self.q1(sa_v), self.q2(sa_v)).squeeze(-1) - alpha * logp_v
                )
            loss_v = F.mse_loss(self.v(obs).squeeze(-1), v_target)
            a_pi, logp_pi = self.sample_from(loc, scale)
            with q_params_frozen():
                sa_pi = torch.cat([obs, a_pi], -1)
                min_q = torch.min(self.q1(sa_pi), self.q2(sa_pi)).squeeze(-1)
            loss_actor = (alpha * logp_pi - min_q).mean()
            return {
                "loss_qvalue": loss_q,
                "loss_value": loss_v,
                "loss_actor": loss_actor,
            }
        with torch.no_grad():
            a_next, logp_next = self.sample(next_obs)
            sa_next = torch.cat([next_obs, a_next], -1)
            q_next = torch.min(
                self.q1_target(sa_next), self.q2_target(sa_next)
            ).squeeze(-1)
            y = rew + self.gamma * not_term * (q_next - alpha * logp_next)
        sa = torch.cat([obs, act], -1)
        loss_q = F.mse_loss(self.q1(sa).squeeze(-1), y) + F.mse_loss(
            self.q2(sa).squeeze(-1), y
        )
        a_pi, logp_pi = self.sample(obs)
        with q_params_frozen():
            sa_pi = torch.cat([obs, a_pi], -1)
            min_q = torch.min(self.q1(sa_pi), self.q2(sa_pi)).squeeze(-1)
        loss_actor = (alpha * logp_pi - min_q).mean()
        loss_alpha = (-self.log_alpha * (logp_pi.detach() + self.target_entropy)).mean()
        return {
            "loss_qvalue": loss_q,
            "loss_actor": loss_actor,
            "loss_alpha": loss_alpha,
        }

    def update(self, obs, act, rew, next_obs, terminated) -> dict[str, float]:
        """One gradient step on every loss, then one Polyak step of the targets."""
        if self.autocast:
            with torch.autocast("cpu", dtype=torch.bfloat16):
                losses = self.losses(obs, act, rew, next_obs, terminated)
            losses = {k: v.float() for k, v in losses.items()}
        else:
            losses = self.losses(obs, act, rew, next_obs, terminated)
        opts = [self.actor_opt, self.q_opt] + (
            [self.v_opt] if self.version == "v1" else [self.alpha_opt]
        )
        for opt in opts:
            opt.zero_grad(set_to_none=True)
        sum(losses.values()).backward()
        for opt in opts:
            opt.step()
        with torch.no_grad():
            torch._foreach_lerp_(self.target, self.online, self.tau)
        return {k: float(v) for k, v in losses.items()}


class _Frozen:
    """Context manager: no gradient into the given modules' parameters (gradients still
    flow to inputs)."""

    def __init__(self, *modules: nn.Module) -> None:
        self.params = [p for m in modules for p in m.parameters()]

    def __enter__(self):
        for p in self.params:
            p.requires_grad_(False)

    def __exit__(self, *exc):
        for p in self.params:
            p.requires_grad_(True)
