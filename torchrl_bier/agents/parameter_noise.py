"""Adaptive parameter-space noise (Plappert et al. 2018), as the paper uses it for exploration.

Chaffre et al. (2023, section V-B, Eq. 19): per episode, Gaussian noise of std sigma on
the policy's parameters, with ``sigma <- alpha sigma`` if ``d(pi, pi~) < delta`` else
``sigma / alpha``, ``d = sqrt((1/N) sum_i E_s[(pi~(s)_i - pi(s)_i)^2])``.
The readings (what is perturbed, where and how d is measured, when to resample) are in
:guide:`docs/design-notes.md#agents-parameter-noise`.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_bier.checks import check_number

DISTANCE_SPACES = ("tanh", "action")


@dataclass
class ParameterNoiseConfig:
    """The paper's adaptive parameter-noise constants (section V-B)."""

    sigma_init: float = 0.6
    delta: float = 0.1
    alpha: float = 1.01


_DEFAULTS = ParameterNoiseConfig()


class AdaptiveParameterNoise(nn.Module):
    """Wraps a policy; :attr:`policy` is its parameter-perturbed copy, to hand to a collector.

    Args:
        actor: a TorchRL actor with a bounded ``spec`` (e.g. the ``ProbabilisticActor``
            of :func:`~torchrl_bier.agents.sac.make_sac_agent`); not modified, the
            perturbed copy is refreshed from it at each :meth:`resample`.

    Keyword Args:
        sigma_init, delta, alpha (float): initial noise std sigma_0 (0.6), target
            distance (0.1), adaptation factor > 1 (1.01).
        seed (int, optional): seed of the noise generator (``torch.Generator``).
        distance_space (str): ``"tanh"`` (default, ``[-1, 1]`` pre-scaling) or
            ``"action"``.
        perturb_layer_norm (bool): also perturb LayerNorm parameters (``False``).
        observation_key: the key the actor reads (default: its first in_key).

    Examples:
        >>> from torchrl.data import Bounded
        >>> from torchrl_bier.agents.sac import SACAgentConfig, make_actor
        >>> actor = make_actor(observation_dim=3, action_spec=Bounded(low=0.0, high=2.0,
        ...     shape=(2,)), config=SACAgentConfig(num_cells=(16, 16)))
        >>> noise = AdaptiveParameterNoise(actor, seed=0)
        >>> td = noise.policy(TensorDict({"observation": torch.randn(5, 3)}, [5]))
        >>> td["action"].shape
        torch.Size([5, 2])
        >>> d = noise.adapt(torch.randn(64, 3))   # sigma grows if d < delta, else shrinks
        >>> noise.resample()                      # new perturbation for the next episode
        >>> noise.sigma in (0.6 * 1.01, 0.6 / 1.01)
        True
    """

    def __init__(
        self,
        actor: nn.Module,
        *,
        sigma_init: float = _DEFAULTS.sigma_init,
        delta: float = _DEFAULTS.delta,
        alpha: float = _DEFAULTS.alpha,
        seed: int | None = None,
        distance_space: str = "tanh",
        perturb_layer_norm: bool = False,
        observation_key=None,
    ) -> None:
        super().__init__()
        _check_hyper(sigma_init, delta, alpha, distance_space)
        self._register_bounds(actor)
        self.observation_key = _observation_key(actor, observation_key)
        self.delta = float(delta)
        self.alpha = float(alpha)
        self.sigma_init = float(sigma_init)
        self.distance_space = distance_space
        self.perturb_layer_norm = bool(perturb_layer_norm)
        self._make_copies(actor)
        self.generator = torch.Generator(device="cpu")
        self.generator.manual_seed(
            int(torch.randint(0, 2**62, (1,)).item()) if seed is None else int(seed)
        )
        self.sigma = float(sigma_init)
        self.num_resamples = 0
        self.num_adapts = 0
        self.last_distance = float("nan")
        self.resample()

    # ------------------------------------------------------------------ helpers
    def _register_bounds(self, actor: nn.Module) -> None:
        """The ``low`` / ``high`` buffers from the actor's bounded action spec."""
        spec = getattr(actor, "spec", None)
        if spec is not None and hasattr(spec, "keys") and "action" in spec.keys():
            spec = spec["action"]
        space = getattr(spec, "space", None)
        if space is None or not hasattr(space, "low"):
            raise ValueError(
                "actor must carry a bounded action spec (actor.spec with low/high)"
            )
        self.register_buffer(
            "low", space.low.detach().clone().to(torch.get_default_dtype())
        )
        self.register_buffer(
            "high", space.high.detach().clone().to(torch.get_default_dtype())
        )

    def _make_copies(self, actor: nn.Module) -> None:
        """References ``actor``; makes its gradient-free perturbed and scratch copies."""
        # the unperturbed actor is referenced, not owned: it is trained (and saved) by
        # the agent
        self.__dict__["actor"] = actor
        self.policy = copy.deepcopy(actor)
        self._scratch = copy.deepcopy(actor)
        for module in (self.policy, self._scratch):
            for p in module.parameters():
                p.requires_grad_(False)
        self._names = self._perturbed_names(actor)
        if not self._names:
            raise ValueError("actor has no nn.Linear parameters to perturb")

    def _perturbed_names(self, actor: nn.Module) -> list[str]:
        names = []
        for mod_name, module in actor.named_modules():
            if isinstance(module, nn.Linear) or (
                self.perturb_layer_norm and isinstance(module, nn.LayerNorm)
            ):
                for p_name, _ in module.named_parameters(recurse=False):
                    names.append(f"{mod_name}.{p_name}" if mod_name else p_name)
        return names

    def _perturb_into(self, target: nn.Module, sigma: float) -> None:
        source = dict(self.actor.named_parameters())
        dest = dict(target.named_parameters())
        with torch.no_grad():
            for name, p in source.items():
                dest[name].copy_(p)
            for name in self._names:
                p = dest[name]
                noise = torch.randn(p.shape, generator=self.generator, dtype=p.dtype)
                p.add_(noise.to(p.device), alpha=sigma)
            for (_name, buf), (_, dest_buf) in zip(
                self.actor.named_buffers(), target.named_buffers(), strict=True
            ):
                dest_buf.copy_(buf)

    def _deterministic_actions(
        self, module: nn.Module, observations: torch.Tensor
    ) -> torch.Tensor:
        td = TensorDict({self.observation_key: observations}, observations.shape[:-1])
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            action = module(td).get("action")
        if self.distance_space == "tanh":
            low, high = self.low.to(action.device), self.high.to(action.device)
            action = 2 * (action - low) / (high - low) - 1
        return action

    # ------------------------------------------------------------------ API
    def resample(self) -> None:
        """Draw a new perturbation of the current policy parameters into :attr:`policy`
        (once per episode)."""
        self._perturb_into(self.policy, self.sigma)
        self.num_resamples += 1

    def distance(
        self, observations: torch.Tensor, perturbed: nn.Module | None = None
    ) -> float:
        """``d(pi, pi~)`` on ``observations`` ``[..., obs_dim]`` (deterministic actions,
        see :attr:`distance_space`)."""
        perturbed = self.policy if perturbed is None else perturbed
        a = self._deterministic_actions(self.actor, observations)
        b = self._deterministic_actions(perturbed, observations)
        return float(((b - a) ** 2).mean().sqrt())

    def adapt(self, observations: torch.Tensor) -> float:
        """Measure d for a fresh perturbation of the current policy with the current
        sigma, then adapt sigma.

        ``sigma <- alpha sigma`` if ``d < delta`` else ``sigma / alpha``. Returns d.
        """
        if (
            not isinstance(observations, torch.Tensor)
            or observations.ndim < 2
            or observations.shape[0] == 0
        ):
            raise ValueError(
                "observations must be a non-empty tensor of shape [batch, obs_dim]"
            )
        self._perturb_into(self._scratch, self.sigma)
        d = self.distance(observations, self._scratch)
        self.update_sigma(d)
        return d

    def update_sigma(self, distance: float) -> float:
        """Apply the adaptation rule for a measured ``distance``; returns the new sigma."""
        if not math.isfinite(distance) or distance < 0:
            raise ValueError(f"distance must be a finite float >= 0, got {distance!r}")
        self.sigma = (
            self.sigma * self.alpha
            if distance < self.delta
            else self.sigma / self.alpha
        )
        self.last_distance = float(distance)
        self.num_adapts += 1
        return self.sigma

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Run the perturbed policy (same as ``self.policy(tensordict)``)."""
        return self.policy(tensordict)

    def state_dict(self, *args, **kwargs) -> dict:
        """sigma, generator state, counters and the current perturbed parameters."""
        return {
            "sigma": self.sigma,
            "generator": self.generator.get_state(),
            "num_resamples": self.num_resamples,
            "num_adapts": self.num_adapts,
            "last_distance": self.last_distance,
            "policy": {
                k: v.detach().clone() for k, v in self.policy.state_dict().items()
            },
            "hyper": {
                "delta": self.delta,
                "alpha": self.alpha,
                "sigma_init": self.sigma_init,
            },
        }

    def load_state_dict(
        self, state_dict: dict, strict: bool = True, assign: bool = False
    ):
        """Restore what :meth:`state_dict` saved (the perturbation in use and the generator)."""
        missing = {"sigma", "generator", "num_resamples", "num_adapts", "policy"} - set(
            state_dict
        )
        if missing:
            raise ValueError(f"state_dict is missing {sorted(missing)}")
        self.sigma = float(state_dict["sigma"])
        self.generator.set_state(state_dict["generator"])
        self.num_resamples = int(state_dict["num_resamples"])
        self.num_adapts = int(state_dict["num_adapts"])
        self.last_distance = float(state_dict.get("last_distance", float("nan")))
        self.policy.load_state_dict(state_dict["policy"], strict=strict)
        return None


def _check_hyper(sigma_init, delta, alpha, distance_space) -> None:
    check_number("sigma_init", sigma_init, low=0.0, low_open=True)
    check_number("delta", delta, low=0.0, low_open=True)
    if not (isinstance(alpha, (int, float)) and math.isfinite(alpha) and alpha > 1.0):
        raise ValueError(f"alpha must be a finite float > 1, got {alpha!r}")
    if distance_space not in DISTANCE_SPACES:
        raise ValueError(
            f"distance_space must be one of {DISTANCE_SPACES}, got {distance_space!r}"
        )


def _observation_key(actor: nn.Module, observation_key):
    """``observation_key``, or the actor's first in_key when it is None."""
    if observation_key is not None:
        return observation_key
    in_keys = list(getattr(actor, "in_keys", []))
    if not in_keys:
        raise ValueError(
            "observation_key: the actor has no in_keys; pass observation_key"
        )
    return in_keys[0]
