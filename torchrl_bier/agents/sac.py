"""SAC agent as the paper configures it: networks, loss, optimisers, targets, one update.

The defaults are the paper's SAC v1 (Chaffre et al. 2023, section III-B);
:meth:`SACAgentConfig.original_sac_v2` is the MuJoCo preset (SAC v2). The readings
(weight decay, fast loss, batch shuffle, full-batch critics, bf16) are in
:guide:`docs/design-notes.md#agents-sac`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import InteractionType, NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import Bounded, Composite, TensorSpec
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate

from torchrl_bier.agents.fast_sac_loss import FastSACLoss, FullBatchSACLoss
from torchrl_bier.agents.networks import INITS, PaperMLP, activation_class
from torchrl_bier.agents.precision import warn_if_slow_precision
from torchrl_bier.agents.soft_update import FastSoftUpdate
from torchrl_bier.checks import check_bool, check_choice, check_int, check_number

VERSIONS = ("v1", "v2")
PRECISIONS = ("fp32", "bf16")
COMPILE_MODES = (
    "default",
    "reduce-overhead",
    "max-autotune",
    "max-autotune-no-cudagraphs",
)
LOSS_NAMES = ("loss_actor", "loss_qvalue", "loss_value", "loss_alpha")
LOSS_FUNCTIONS = ("l2", "l1", "smooth_l1")
SCALE_MAPPINGS = ("biased_softplus_1.0", "exp", "softplus", "relu")


@dataclass
class SACAgentConfig:
    """Every SAC hyper-parameter in one place. The defaults are the paper's SAC v1.

    Attributes:
        version: ``"v1"`` (V network + target V; the paper) or ``"v2"`` (Q targets,
            no V).
        num_cells, layer_norm, activation: hidden widths, LayerNorm before each hidden
            activation, its name (``leaky_relu``, ``relu``, ...).
        init: weight initialisation (``he_normal`` = N(0, sqrt(2/fan_in))).
        lr, alpha_lr: Adam learning rates of the networks and of the temperature.
        critic_weight_decay, actor_weight_decay: Adam L2 weight decay.
        batch_size: the mini-batch size the trainer should draw.
        gamma, tau: discount; Polyak coefficient of the targets.
        alpha_init, fixed_alpha, target_entropy: initial (or fixed) temperature; keep it
            fixed or learn it towards ``target_entropy`` (``"auto"``: -dim).
        loss_function: critic regression loss.
        num_qvalue_nets: Q ensemble size.
        scale_mapping, scale_lb: the actor's std mapping and lower bound.
        fast_loss: :class:`~torchrl_bier.agents.fast_sac_loss.FastSACLoss` instead of
            TorchRL's ``SACLoss`` (same losses and gradients).
        full_batch_critics: SAC v1: every Q network regresses on all rows (Eq. (13)).
        shuffle_batch: permute the batch rows before each update.
        precision: ``"fp32"`` or ``"bf16"`` wide matmuls (needs ``fast_loss``).
        fused_adam: ``torch.optim.Adam(fused=...)``; ``None`` picks fused on CPU/CUDA.
        compile, compile_mode: ``torch.compile`` the update's losses with this ``mode``.
        action_prior: weight ``lambda >= 0`` of the actor-loss penalty toward the centre
            of the action space (``0``: none; needs ``fast_loss``).
        privileged_critic: the Q (and v1 V) networks also read ``privileged_key``
            (an asymmetric critic, Pinto et al. 2018); the actor reads the observation
            only (:guide:`docs/design-notes.md#agents-privileged-critic`).
        privileged_key: the entry the privileged critic reads (the UUV env's
            ``"privileged"``: body-frame current and set point).
        caps_temporal, caps_spatial, caps_sigma: CAPS smoothness on the actor's mean
            (Mysore et al. 2021): the weights ``>= 0`` of ``||mu(s) - mu(s')||`` and
            ``||mu(s) - mu(s + sigma eps)||`` (``0``: off; needs ``fast_loss``) and
            ``sigma > 0`` (:guide:`docs/design-notes.md#agents-caps`).

    Raises:
        TypeError, ValueError: a field of the wrong type, or out of range (named).

    See :guide:`docs/design-notes.md#agents-sac` (the action prior's formula there).
    """

    version: str = "v1"
    num_cells: tuple[int, ...] = (256, 256)
    layer_norm: bool = True
    activation: str = "leaky_relu"
    init: str = "he_normal"
    lr: float = 3e-4
    alpha_lr: float = 3e-4
    critic_weight_decay: float = 1e-3
    actor_weight_decay: float = 0.0
    batch_size: int = 256
    gamma: float = 0.99
    tau: float = 0.005
    alpha_init: float = 1.0
    fixed_alpha: bool = True
    target_entropy: str | float = "auto"
    loss_function: str = "l2"
    num_qvalue_nets: int = 2
    scale_mapping: str = "biased_softplus_1.0"
    scale_lb: float = 1e-4
    fast_loss: bool = True
    full_batch_critics: bool = False
    shuffle_batch: bool = True
    precision: str = "fp32"
    fused_adam: bool | None = None
    compile: bool = False
    compile_mode: str = "default"
    action_prior: float = 0.0
    privileged_critic: bool = False
    privileged_key: str = "privileged"
    caps_temporal: float = 0.0
    caps_spatial: float = 0.0
    caps_sigma: float = 0.05

    def __post_init__(self) -> None:
        self.num_cells = tuple(self.num_cells)
        self.validate()

    @classmethod
    def paper_v1(cls, **overrides) -> SACAgentConfig:
        """The paper's SAC v1 (the defaults), for the UUV task.

        Examples:
            >>> SACAgentConfig.paper_v1().version
            'v1'
        """
        return cls(**overrides)

    @classmethod
    def original_sac_v2(cls, **overrides) -> SACAgentConfig:
        """The original SAC paper's (Haarnoja et al. 2018b) SAC v2, for MuJoCo.

        2 x 256 ReLU, no LayerNorm, Glorot-uniform init, automatic temperature, Q
        targets, no weight decay (:guide:`docs/design-notes.md#agents-sac`).

        Examples:
            >>> cfg = SACAgentConfig.original_sac_v2()
            >>> cfg.version, cfg.fixed_alpha, cfg.layer_norm, cfg.activation
            ('v2', False, False, 'relu')
        """
        values = dict(
            version="v2",
            num_cells=(256, 256),
            layer_norm=False,
            activation="relu",
            init="xavier_uniform",
            lr=3e-4,
            alpha_lr=3e-4,
            critic_weight_decay=0.0,
            batch_size=256,
            gamma=0.99,
            tau=0.005,
            alpha_init=1.0,
            fixed_alpha=False,
            target_entropy="auto",
            loss_function="l2",
            # v2 trains both Q networks on the whole batch (no v1 split), so no shuffle
            # is needed.
            shuffle_batch=False,
        )
        values.update(overrides)
        return cls(**values)

    def validate(self) -> None:
        """Check every field: ``TypeError`` for a value of the wrong type, ``ValueError``
        for one outside its allowed range, each naming the field."""
        self._check_fields()
        self._check_combinations()

    def _check_fields(self) -> None:
        """Each field on its own."""
        check_choice("version", self.version, VERSIONS)
        for name in (
            "fast_loss",
            "full_batch_critics",
            "shuffle_batch",
            "compile",
            "privileged_critic",
        ):
            check_bool(name, getattr(self, name))
        check_int("num_qvalue_nets", self.num_qvalue_nets, minimum=1)
        check_int("batch_size", self.batch_size, minimum=1)
        self._check_num_cells()
        activation_class(self.activation)
        check_choice("init", self.init, INITS)
        check_choice("loss_function", self.loss_function, LOSS_FUNCTIONS)
        check_choice("scale_mapping", self.scale_mapping, SCALE_MAPPINGS)
        check_choice("precision", self.precision, PRECISIONS)
        check_choice("compile_mode", self.compile_mode, COMPILE_MODES)
        for name in ("lr", "alpha_lr", "alpha_init", "scale_lb"):
            check_number(name, getattr(self, name), low=0.0, low_open=True)
        for name in ("critic_weight_decay", "actor_weight_decay"):
            check_number(name, getattr(self, name), low=0.0)
        check_number("gamma", self.gamma, low=0.0, high=1.0)
        check_number("tau", self.tau, low=0.0, high=1.0, low_open=True)
        check_number("action_prior", self.action_prior, low=0.0)
        check_number("caps_temporal", self.caps_temporal, low=0.0)
        check_number("caps_spatial", self.caps_spatial, low=0.0)
        check_number("caps_sigma", self.caps_sigma, low=0.0, low_open=True)
        if not isinstance(self.privileged_key, str) or not self.privileged_key:
            raise TypeError(
                f"privileged_key must be a non-empty str, got {self.privileged_key!r}"
            )

    def _check_num_cells(self) -> None:
        if any(isinstance(w, bool) or not isinstance(w, int) for w in self.num_cells):
            raise TypeError(f"num_cells must hold ints, got {self.num_cells!r}")
        if len(self.num_cells) == 0 or any(w < 1 for w in self.num_cells):
            raise ValueError(
                f"num_cells must be a non-empty sequence of positive ints, got {self.num_cells!r}"
            )

    def _check_combinations(self) -> None:
        """The fields that constrain one another (after each is valid on its own)."""
        for name in ("action_prior", "caps_temporal", "caps_spatial"):
            if getattr(self, name) > 0 and not self.fast_loss:
                raise ValueError(
                    f"{name}={getattr(self, name)} needs fast_loss=True (the term is "
                    "one of FastSACLoss's actor loss), got fast_loss=False"
                )
        if self.precision != "fp32" and not self.fast_loss:
            raise ValueError(
                f"precision={self.precision!r} needs fast_loss=True (the stock TorchRL loss has no "
                "mixed-precision path: under autocast its Q values and losses would "
                "be bf16), got fast_loss=False"
            )
        if (
            self.version == "v1"
            and not self.full_batch_critics
            and self.batch_size % self.num_qvalue_nets
        ):
            raise ValueError(
                "batch_size must be a multiple of "
                f"num_qvalue_nets={self.num_qvalue_nets} for SAC v1 "
                "(the v1 loss splits the batch between the Q networks; "
                "full_batch_critics=True lifts "
                f"this), got {self.batch_size}"
            )
        if not (
            self.target_entropy == "auto"
            or (
                isinstance(self.target_entropy, (int, float))
                and math.isfinite(self.target_entropy)
            )
        ):
            raise ValueError(
                f"target_entropy must be 'auto' or a finite float, got {self.target_entropy!r}"
            )

    def replace(self, **changes) -> SACAgentConfig:
        """A copy with some fields changed (validated).

        Examples:
            >>> SACAgentConfig().replace(lr=1e-3).lr
            0.001
        """
        return dataclasses.replace(self, **changes)


def action_bounds(action_spec: TensorSpec) -> tuple[torch.Tensor, torch.Tensor]:
    """The per-dimension ``(low, high)`` of a ``Bounded`` spec, shape ``[action_dim]``.

    A batched spec (``[N, d]``) must carry the same bounds in every row.

    Examples:
        >>> low, high = action_bounds(Bounded(low=0.025, high=3.338, shape=(4, 18)))
        >>> low.shape, float(high[0])
        (torch.Size([18]), 3.338...)
    """
    if isinstance(action_spec, Composite):
        if "action" not in action_spec.keys():
            raise ValueError(
                "action_spec: a Composite spec must hold an 'action' entry"
            )
        action_spec = action_spec["action"]
    if not isinstance(action_spec, Bounded):
        raise TypeError(
            "action_spec must be a torchrl Bounded spec (a tanh-squashed policy needs "
            f"finite bounds), got {type(action_spec).__name__}"
        )
    if len(action_spec.shape) == 0:
        raise ValueError(
            "action_spec must have at least one dimension (the action dimension)"
        )
    dim = action_spec.shape[-1]
    low = action_spec.space.low.reshape(-1, dim).to(torch.get_default_dtype())
    high = action_spec.space.high.reshape(-1, dim).to(torch.get_default_dtype())
    if not (
        torch.equal(low, low[:1].expand_as(low))
        and torch.equal(high, high[:1].expand_as(high))
    ):
        raise ValueError(
            "action_spec: every batch row of a batched spec must share the same bounds"
        )
    low, high = low[0].clone(), high[0].clone()
    if not bool((high > low).all()) or not bool(
        torch.isfinite(low).all() & torch.isfinite(high).all()
    ):
        raise ValueError(
            "action_spec: bounds must be finite with high > low in every dimension"
        )
    return low, high


def _observation_dim(observation_spec_or_dim, observation_key) -> int:
    if isinstance(observation_spec_or_dim, bool):
        raise TypeError(
            "observation_spec_or_dim must be an int >= 1 or a spec, got "
            f"{observation_spec_or_dim!r}"
        )
    if isinstance(observation_spec_or_dim, int):
        if observation_spec_or_dim < 1:
            raise ValueError(
                f"observation_spec_or_dim must be >= 1, got {observation_spec_or_dim}"
            )
        return observation_spec_or_dim
    spec = observation_spec_or_dim
    if isinstance(spec, Composite):
        if observation_key not in spec.keys(True):
            raise ValueError(
                f"observation_spec_or_dim: Composite spec has no {observation_key!r} entry"
            )
        spec = spec[observation_key]
    if isinstance(spec, TensorSpec) and len(spec.shape) >= 1:
        return int(spec.shape[-1])
    raise TypeError(
        "observation_spec_or_dim must be an int or a spec with a feature dimension, got "
        f"{spec!r}"
    )


def make_actor(
    *,
    observation_dim: int,
    action_spec: TensorSpec,
    config: SACAgentConfig,
    observation_key="observation",
) -> ProbabilisticActor:
    """The SAC policy: MLP -> (loc, scale) -> TanhNormal mapped to the action bounds.

    ``return_log_prob=True``; it samples by default, and under
    ``ExplorationType.DETERMINISTIC`` returns
    ``low + (high - low) (tanh(loc) + 1) / 2``.

    Examples:
        >>> from tensordict import TensorDict
        >>> actor = make_actor(observation_dim=3, action_spec=Bounded(low=-1.0,
        ...     high=1.0, shape=(2,)), config=SACAgentConfig())
        >>> actor(TensorDict({"observation": torch.zeros(5, 3)}, [5]))["action"].shape
        torch.Size([5, 2])
    """
    low, high = action_bounds(action_spec)
    action_dim = low.numel()
    mlp = PaperMLP(
        observation_dim,
        2 * action_dim,
        num_cells=config.num_cells,
        layer_norm=config.layer_norm,
        activation=config.activation,
        init=config.init,
    )
    net = nn.Sequential(
        mlp,
        NormalParamExtractor(
            scale_mapping=config.scale_mapping, scale_lb=config.scale_lb
        ),
    )
    module = TensorDictModule(net, in_keys=[observation_key], out_keys=["loc", "scale"])
    spec = Bounded(low=low, high=high, shape=(action_dim,), dtype=low.dtype)
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": low, "high": high},
        return_log_prob=True,
        default_interaction_type=InteractionType.RANDOM,
    )


def zero_action_mean_(actor: ProbabilisticActor) -> ProbabilisticActor:
    """Zeroes the weights and biases of the actor's ``loc`` outputs in place; returns it.

    The scale is untouched: the deterministic action is the centre of the bounds for
    every observation (in a residual action mode, the base controller).

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl.envs.utils import ExplorationType, set_exploration_type
        >>> actor = make_actor(observation_dim=3, action_spec=Bounded(-1.0, 1.0, (2,)),
        ...                    config=SACAgentConfig(num_cells=(8, 8)))
        >>> with set_exploration_type(ExplorationType.DETERMINISTIC):
        ...     td = zero_action_mean_(actor)(TensorDict({"observation": torch.randn(4, 3)}, [4]))
        >>> td["action"].abs().max().item()
        0.0
    """
    linears = [m for m in actor.modules() if isinstance(m, nn.Linear)]
    if not linears:
        raise ValueError("actor has no nn.Linear layer to zero")
    last = linears[-1]
    action_dim = last.out_features // 2  # NormalParamExtractor: [loc, scale] halves
    with torch.no_grad():
        last.weight[:action_dim].zero_()
        last.bias[:action_dim].zero_()
    return actor


def make_qvalue(
    *,
    observation_dim: int,
    action_dim: int,
    config: SACAgentConfig,
    observation_key="observation",
    privileged_dim: int = 0,
) -> ValueOperator:
    """One Q network ``Q(s, a)`` writing ``"state_action_value"``.

    ``privileged_dim > 0``: ``Q(s, p, a)`` reads ``config.privileged_key`` (that many
    values) between the observation and the action.

    Examples:
        >>> from tensordict import TensorDict
        >>> q = make_qvalue(observation_dim=3, action_dim=2, config=SACAgentConfig())
        >>> q(TensorDict({"observation": torch.zeros(4, 3), "action": torch.zeros(4,
        ...     2)}, [4]))["state_action_value"].shape
        torch.Size([4, 1])
    """
    mlp = PaperMLP(
        observation_dim + privileged_dim + action_dim,
        1,
        num_cells=config.num_cells,
        layer_norm=config.layer_norm,
        activation=config.activation,
        init=config.init,
    )
    return ValueOperator(
        mlp, in_keys=[*_critic_keys(observation_key, config, privileged_dim), "action"]
    )


def _critic_keys(observation_key, config: SACAgentConfig, privileged_dim: int) -> list:
    """What a critic reads besides the action: the observation (and the privileged
    entry)."""
    check_int("privileged_dim", privileged_dim, minimum=0)
    return [observation_key] + ([config.privileged_key] if privileged_dim else [])


def make_value(
    *,
    observation_dim: int,
    config: SACAgentConfig,
    observation_key="observation",
    privileged_dim: int = 0,
) -> ValueOperator:
    """The state-value network ``V(s)`` of SAC v1, writing ``"state_value"``
    (``V(s, p)`` with ``privileged_dim > 0``, as :func:`make_qvalue`).

    Examples:
        >>> from tensordict import TensorDict
        >>> v = make_value(observation_dim=3, config=SACAgentConfig())
        >>> v(TensorDict({"observation": torch.zeros(4, 3)}, [4]))["state_value"].shape
        torch.Size([4, 1])
    """
    mlp = PaperMLP(
        observation_dim + privileged_dim,
        1,
        num_cells=config.num_cells,
        layer_norm=config.layer_norm,
        activation=config.activation,
        init=config.init,
    )
    return ValueOperator(
        mlp, in_keys=_critic_keys(observation_key, config, privileged_dim)
    )


def make_sac_loss(
    *,
    actor: ProbabilisticActor,
    qvalue_networks: Sequence[TensorDictModule],
    value_network: TensorDictModule | None,
    config: SACAgentConfig,
    action_spec: TensorSpec | None = None,
) -> SACLoss:
    """The SAC loss module (TorchRL ``SACLoss``, or :class:`FastSACLoss` when ``config.fast_loss``).

    ``fast_loss=False`` with ``full_batch_critics`` gives
    :class:`~torchrl_bier.agents.fast_sac_loss.FullBatchSACLoss`. Each Q network keeps
    its own initialisation (:guide:`docs/design-notes.md#agents-sac`).

    Raises:
        ValueError: ``value_network`` missing for v1, or not ``num_qvalue_nets`` Q
            networks; ``config`` invalid (see :meth:`SACAgentConfig.validate`).

    Examples:
        >>> cfg = SACAgentConfig()
        >>> spec = Bounded(low=-1.0, high=1.0, shape=(2,))
        >>> actor = make_actor(observation_dim=3, action_spec=spec, config=cfg)
        >>> qs = [make_qvalue(observation_dim=3, action_dim=2, config=cfg) for _ in range(2)]
        >>> loss = make_sac_loss(actor=actor, qvalue_networks=qs,
        ...     value_network=make_value(observation_dim=3, config=cfg), config=cfg)
        >>> type(loss).__name__
        'FastSACLoss'
    """
    config.validate()
    if config.version == "v1" and value_network is None:
        raise ValueError("value_network is required for version='v1'")
    if len(qvalue_networks) != config.num_qvalue_nets:
        raise ValueError(
            f"qvalue_networks must hold num_qvalue_nets={config.num_qvalue_nets} "
            f"modules, got {len(qvalue_networks)}"
        )
    return _build_loss(actor, qvalue_networks, value_network, config, action_spec)


def _loss_class(config: SACAgentConfig) -> tuple[type[SACLoss], dict]:
    """The loss class the configuration asks for, and its own keyword arguments."""
    if config.fast_loss:
        extra = {
            "full_batch_critics": config.full_batch_critics,
            "precision": config.precision,
            "action_prior": config.action_prior,
            "caps_temporal": config.caps_temporal,
            "caps_spatial": config.caps_spatial,
            "caps_sigma": config.caps_sigma,
        }
        return FastSACLoss, extra
    if config.full_batch_critics:
        return FullBatchSACLoss, {"full_batch_critics": True}
    return SACLoss, {}


def _build_loss(actor, qvalue_networks, value_network, config, action_spec) -> SACLoss:
    """:func:`make_sac_loss` after its checks."""
    cls, extra = _loss_class(config)
    kwargs = dict(
        **extra,
        num_qvalue_nets=config.num_qvalue_nets,
        loss_function=config.loss_function,
        alpha_init=config.alpha_init,
        fixed_alpha=config.fixed_alpha,
        target_entropy=config.target_entropy,
        action_spec=action_spec,
        delay_actor=False,
    )
    if config.version == "v1":
        loss = cls(
            actor,
            list(qvalue_networks),
            value_network,
            delay_qvalue=False,
            delay_value=True,
            **kwargs,
        )
    else:
        loss = cls(actor, list(qvalue_networks), None, delay_qvalue=True, **kwargs)
    loss.make_value_estimator(gamma=config.gamma)
    if config.privileged_critic:
        # the targets read the next privileged entry too (TorchRL's in_keys hold the
        # next entries of the actor's keys only)
        loss.in_keys = list({*loss.in_keys, ("next", config.privileged_key)})
    return loss


class SACAgent(nn.Module):
    """Actor, loss, optimisers and target updater of one SAC learner, with a one-call update step.

    Build it with :func:`make_sac_agent`; ``actor`` is the policy for a collector.

    Examples:
        >>> from tensordict import TensorDict
        >>> agent = make_sac_agent(observation_spec_or_dim=3, action_spec=Bounded(-1.0,
        ...     1.0, (2,)), config=SACAgentConfig(num_cells=(16, 16)))
        >>> no = torch.zeros(8, 1, dtype=torch.bool)
        >>> batch = TensorDict({"observation": torch.randn(8, 3), "action": torch.rand(8, 2),
        ...     "next": {"observation": torch.randn(8, 3), "reward": torch.randn(8, 1),
        ...              "done": no, "terminated": no}}, [8])
        >>> sorted(agent.update(batch))
        ['alpha', 'entropy', 'loss_actor', 'loss_alpha', 'loss_qvalue', 'loss_value']
    """

    def __init__(
        self,
        *,
        actor: ProbabilisticActor,
        loss_module: SACLoss,
        config: SACAgentConfig,
        seed: int | None = None,
    ) -> None:
        super().__init__()
        self.config = config
        self.actor = actor
        self.loss_module = loss_module
        self.target_updater = (FastSoftUpdate if config.fast_loss else SoftUpdate)(
            loss_module, tau=config.tau
        )
        self.optimizers = self._make_optimizers()
        self.generator = torch.Generator(device="cpu")
        self.generator.manual_seed(
            int(torch.randint(0, 2**62, (1,)).item()) if seed is None else int(seed)
        )
        self.num_updates = 0
        out_keys = set(loss_module.out_keys)
        self._loss_names = tuple(k for k in LOSS_NAMES if k in out_keys)
        self._stat_names = self._loss_names + ("alpha", "entropy")
        self._losses = self._loss_step
        if config.compile:
            self._losses = torch.compile(self._loss_step, mode=config.compile_mode)

    def _make_optimizers(self) -> dict[str, torch.optim.Optimizer]:
        cfg, loss = self.config, self.loss_module
        fused = cfg.fused_adam
        if fused is None:
            fused = next(loss.parameters()).device.type in ("cpu", "cuda")

        def adam(params, lr, weight_decay):
            return torch.optim.Adam(
                params, lr=lr, weight_decay=weight_decay, fused=fused
            )

        optimizers = {
            "actor": adam(
                list(loss.actor_network_params.values(True, True)),
                cfg.lr,
                cfg.actor_weight_decay,
            ),
            "qvalue": adam(
                list(loss.qvalue_network_params.values(True, True)),
                cfg.lr,
                cfg.critic_weight_decay,
            ),
        }
        if cfg.version == "v1":
            optimizers["value"] = adam(
                list(loss.value_network_params.values(True, True)),
                cfg.lr,
                cfg.critic_weight_decay,
            )
        if not cfg.fixed_alpha:
            optimizers["alpha"] = adam([loss.log_alpha], cfg.alpha_lr, 0.0)
        return optimizers

    def update(
        self, batch: TensorDictBase, *, shuffle: bool | None = None
    ) -> dict[str, float]:
        """One gradient step on every loss, then one Polyak step. Returns losses, alpha and entropy.

        Args:
            batch: a ``[B]`` TensorDict with the observation, ``"action"`` and
                ``("next", ...)`` entries (``observation``, ``reward``, ``done``,
                ``terminated``). More dimensions (e.g. ``[2, n]``) are flattened first,
                and the ``"td_error"`` then goes into the flattened copy.

        Keyword Args:
            shuffle: permute the rows first (default ``config.shuffle_batch``); the
                ``"td_error"`` is written back into ``batch`` in its own row order
                (:guide:`docs/design-notes.md#agents-sac`).

        Raises:
            ValueError: SAC v1 with the split critics and ``B`` not a multiple of
                ``num_qvalue_nets``.
        """
        if batch.ndim != 1:
            batch = batch.reshape(-1)
        n = batch.shape[0]
        self._check_batch_size(n)
        # only the entries the loss reads (a shallow selection): the same keys on every
        # call, whatever else the caller's batch holds (a compiled loss guards on them)
        keys = self.loss_module.tensor_keys
        work = batch.select(
            *self.loss_module.in_keys, keys.priority_weight, strict=False
        )
        perm = None
        if self.config.shuffle_batch if shuffle is None else shuffle:
            perm = torch.randperm(n, generator=self.generator).to(batch.device)
            work = work[perm]
        for opt in self.optimizers.values():
            opt.zero_grad(set_to_none=True)
        total, td_error, stats = self._losses(work)
        total.backward()
        for opt in self.optimizers.values():
            opt.step()
        self.target_updater.step()
        self.num_updates += 1
        if td_error is not None:
            self._write_td_error(batch, td_error, perm)
        return dict(zip(self._stat_names, stats.tolist(), strict=True))

    def _check_batch_size(self, n: int) -> None:
        if (
            self.config.version == "v1"
            and not self.config.full_batch_critics
            and n % self.config.num_qvalue_nets
        ):
            raise ValueError(
                "batch: SAC v1 needs a batch size that is a multiple of "
                f"num_qvalue_nets={self.config.num_qvalue_nets}, got {n}"
            )

    def _write_td_error(
        self, batch: TensorDictBase, td_error: torch.Tensor, perm: torch.Tensor | None
    ) -> None:
        """Writes the TD errors into ``batch`` in its own row order (PER reads them)."""
        if perm is not None:
            restored = torch.empty_like(td_error)
            restored[perm] = td_error
            td_error = restored
        batch.set(self.loss_module.tensor_keys.priority, td_error)

    def _loss_step(
        self, work: TensorDictBase
    ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor]:
        """The losses of ``work``: (their sum, detached TD error or None, statistics).

        The statistics are one tensor (:attr:`_stat_names`), read with one ``tolist``.
        """
        losses = self.loss_module(work)
        total = sum(losses.get(key) for key in self._loss_names)
        stats = torch.stack(
            [losses.get(key).detach().reshape(()) for key in self._stat_names]
        )
        td_error = work.get(self.loss_module.tensor_keys.priority, default=None)
        return total, None if td_error is None else td_error.detach(), stats

    def state_dict(
        self, destination: dict | None = None, prefix: str = "", keep_vars: bool = False
    ) -> dict:
        """Networks, target networks, temperature, optimisers, the shuffling generator
        and the counter.

        ``destination``, ``prefix`` and ``keep_vars`` mean what they mean for
        ``nn.Module``; unlike it the result is nested (``loss_module``, ``optimizers``,
        ``generator``, ``num_updates``, ``config``).

        Examples:
            >>> agent = make_sac_agent(observation_spec_or_dim=3, action_spec=Bounded(-1.0,
            ...     1.0, (2,)), config=SACAgentConfig(num_cells=(8, 8)))
            >>> sorted(agent.state_dict(prefix="agent.").keys())
            ['agent.config', 'agent.generator', 'agent.loss_module',
            'agent.num_updates', 'agent.optimizers']
        """
        out = destination if destination is not None else {}
        out[prefix + "loss_module"] = self.loss_module.state_dict(keep_vars=keep_vars)
        out[prefix + "optimizers"] = {
            name: opt.state_dict() for name, opt in self.optimizers.items()
        }
        out[prefix + "generator"] = self.generator.get_state()
        out[prefix + "num_updates"] = self.num_updates
        out[prefix + "config"] = dataclasses.asdict(self.config)
        return out

    def load_state_dict(
        self, state_dict: dict, strict: bool = True, assign: bool = False
    ):
        """Restore what :meth:`state_dict` saved (the configuration's structural fields must match).

        ``strict`` and ``assign`` as ``nn.Module``'s (``strict=False`` also skips the
        configuration check).

        Raises:
            ValueError: structural fields or the optimisers differ from the saved ones.
        """
        saved = state_dict.get("config")
        if saved is not None and strict:
            current = dataclasses.asdict(self.config)

            def norm(v):
                return tuple(v) if isinstance(v, (list, tuple)) else v

            diff = [
                k for k in current if k in saved and norm(saved[k]) != norm(current[k])
            ]
            structural = {
                "version",
                "num_cells",
                "layer_norm",
                "activation",
                "num_qvalue_nets",
                "fixed_alpha",
                "privileged_critic",
            }
            if structural.intersection(diff):
                raise ValueError(
                    f"state_dict: saved config differs in {sorted(structural.intersection(diff))}"
                )
        self.loss_module.load_state_dict(
            state_dict["loss_module"], strict=strict, assign=assign
        )
        if set(state_dict["optimizers"]) != set(self.optimizers):
            raise ValueError(
                f"state_dict: optimizers {sorted(state_dict['optimizers'])} do not "
                f"match {sorted(self.optimizers)}"
            )
        for name, opt in self.optimizers.items():
            # deep copy: Optimizer.load_state_dict keeps same-device tensors by
            # reference, so an in-memory round trip would otherwise share Adam moments
            # with the source agent
            opt.load_state_dict(copy.deepcopy(state_dict["optimizers"][name]))
        self.generator.set_state(state_dict["generator"])
        self.num_updates = int(state_dict["num_updates"])
        return None


def make_sac_agent(
    *,
    observation_spec_or_dim,
    action_spec: TensorSpec,
    config: SACAgentConfig | None = None,
    device: torch.device | str = "cpu",
    observation_key="observation",
    seed: int | None = None,
) -> SACAgent:
    """Build a :class:`SACAgent` (actor, Q ensemble, V for v1, loss, Adam optimisers, SoftUpdate).

    Keyword Args:
        observation_spec_or_dim: the observation width, or a spec (``Composite`` holding
            ``observation_key``, or the leaf) whose last dimension is the width. With
            ``config.privileged_critic`` a ``Composite`` that also holds
            ``config.privileged_key`` (the critics' extra input).
        action_spec: a TorchRL ``Bounded`` spec (``[d]`` or batched ``[N, d]``).
        config: hyper-parameters (default: the paper's SAC v1).
        device: where the networks live.
        observation_key: the observation entry the networks read.
        seed: seeds the batch-shuffling generator (network init uses torch's global
            RNG).

    Raises:
        TypeError, ValueError: an argument of the wrong type or out of range (named).

    Examples:
        >>> agent = make_sac_agent(observation_spec_or_dim=126,
        ...     action_spec=Bounded(low=0.025, high=3.338, shape=(18,)))
        >>> sorted(agent.optimizers)
        ['actor', 'qvalue', 'value']
    """
    config = SACAgentConfig() if config is None else config
    if not isinstance(config, SACAgentConfig):
        raise TypeError(f"config must be a SACAgentConfig, got {type(config).__name__}")
    config.validate()
    warn_if_slow_precision(config.precision, device)
    obs_dim = _observation_dim(observation_spec_or_dim, observation_key)
    privileged_dim = _privileged_dim(observation_spec_or_dim, config)
    actor, qvalues, value = _make_networks(
        obs_dim, action_spec, config, observation_key, device, privileged_dim
    )
    loss = _build_loss(actor, qvalues, value, config, actor.spec)
    return SACAgent(actor=actor, loss_module=loss, config=config, seed=seed)


def _privileged_dim(spec, config: SACAgentConfig) -> int:
    """The width of the privileged critic's extra input (0 without one)."""
    if not config.privileged_critic:
        return 0
    key = config.privileged_key
    if not isinstance(spec, Composite) or key not in spec.keys(True):
        raise ValueError(
            "observation_spec_or_dim: privileged_critic=True needs a Composite spec "
            f"holding {key!r} (a UUV env built with privileged_state=True), got {spec!r}"
        )
    return _observation_dim(spec, key)


def _make_networks(
    obs_dim, action_spec, config, observation_key, device, privileged_dim=0
):
    """The actor (on the observation only), the Q ensemble and (v1) the V network (on
    the observation and ``privileged_dim`` privileged values), on ``device``."""
    low, _ = action_bounds(action_spec)
    action_dim = low.numel()
    actor = make_actor(
        observation_dim=obs_dim,
        action_spec=action_spec,
        config=config,
        observation_key=observation_key,
    )
    qvalues = [
        make_qvalue(
            observation_dim=obs_dim,
            action_dim=action_dim,
            config=config,
            observation_key=observation_key,
            privileged_dim=privileged_dim,
        )
        for _ in range(config.num_qvalue_nets)
    ]
    value = (
        make_value(
            observation_dim=obs_dim,
            config=config,
            observation_key=observation_key,
            privileged_dim=privileged_dim,
        )
        if config.version == "v1"
        else None
    )
    actor = actor.to(device)
    qvalues = [q.to(device) for q in qvalues]
    value = value.to(device) if value is not None else None
    return actor, qvalues, value
