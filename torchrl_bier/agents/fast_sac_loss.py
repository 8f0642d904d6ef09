"""``FastSACLoss``: TorchRL's ``SACLoss``, same losses and gradients, with shared work.

Any configuration or batch outside its fast path falls back to the stock
``SACLoss.forward``. :class:`FullBatchSACLoss` (its base) adds ``full_batch_critics``
(the paper's Eq. (13)). Details and the tests that pin the equivalence:
:guide:`docs/design-notes.md#agents-fast-sac-loss`.
"""

from __future__ import annotations

import warnings

import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import (
    NormalParamExtractor,
    ProbabilisticTensorDictModule,
    TensorDictModule,
    dispatch,
)
from torch import Tensor
from torchrl.envs.utils import set_exploration_type
from torchrl.modules import TanhNormal
from torchrl.objectives import SACLoss
from torchrl.objectives.utils import distance_loss
from torchrl.objectives.value import TD0Estimator
from torchrl.objectives.value.functional import td0_return_estimate

from torchrl_bier.agents.networks import (
    LOW_PRECISION_MIN_FEATURES,
    low_precision_params,
    mlp_forward,
    stacked_mlp_forward,
    stacked_mlp_plan,
    unbind_params,
)
from torchrl_bier.agents.tanh_normal import (
    squash_constants,
    tanh_normal_rsample_and_log_prob,
)
from torchrl_bier.checks import check_bool, check_number

PRECISIONS = {"fp32": None, "bf16": torch.bfloat16}
"""``precision`` values of :class:`FastSACLoss` and the low-precision matmul dtype each selects."""


def _mlp_of(module) -> tuple[object, tuple[str, ...]] | None:
    """The plan of a ``TensorDictModule(MLP)`` and the parameter prefix of the MLP, or ``None``."""
    if not isinstance(module, TensorDictModule):
        return None
    plan = stacked_mlp_plan(module.module)
    if plan is None:
        return None
    return plan, ("module",)


def _checked_caps(temporal, spatial, sigma) -> tuple[float, float, float]:
    """The CAPS weights (``>= 0``) and noise std (``> 0``) as floats, checked."""
    check_number("caps_temporal", temporal, low=0.0)
    check_number("caps_spatial", spatial, low=0.0)
    check_number("caps_sigma", sigma, low=0.0, low_open=True)
    return float(temporal), float(spatial), float(sigma)


class FullBatchSACLoss(SACLoss):
    """TorchRL's ``SACLoss`` (same constructor) with an optional full-batch v1 Q regression.

    Keyword Args:
        full_batch_critics (bool): SAC v1 only. ``False`` (default): TorchRL's v1 Q loss
            (Q_i regresses on the i-th chunk of the batch; ``td_error`` squared).
            ``True``: every Q network on all B rows, ``loss_qvalue`` the mean over
            networks and rows of ``d(Q_k(s_j, a_j), y_j)``, ``td_error_j = max_k
            |Q_k - y_j|`` (:guide:`docs/design-notes.md#agents-fast-sac-loss`). No effect on v2.

    Raises:
        ValueError: ``full_batch_critics`` is not a bool.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from torchrl_bier.agents.sac import SACAgentConfig, make_actor, make_qvalue, make_value
        >>> cfg = SACAgentConfig(num_cells=(8, 8))
        >>> actor = make_actor(observation_dim=3, action_spec=Bounded(-1.0, 1.0, (2,)), config=cfg)
        >>> qs = [make_qvalue(observation_dim=3, action_dim=2, config=cfg) for _ in range(2)]
        >>> loss = FullBatchSACLoss(actor, qs, make_value(observation_dim=3, config=cfg),
        ...     fixed_alpha=True, delay_qvalue=False, full_batch_critics=True)
        >>> loss.make_value_estimator(gamma=0.99)
        >>> no = torch.zeros(5, 1, dtype=torch.bool)
        >>> td = TensorDict({"observation": torch.randn(5, 3), "action": torch.rand(5, 2),
        ...     "next": {"observation": torch.randn(5, 3), "reward": torch.randn(5, 1),
        ...              "done": no, "terminated": no}}, [5])
        >>> loss(td)["loss_qvalue"].shape, td["td_error"].shape  # 5 rows, no split
        (torch.Size([]), torch.Size([5]))
    """

    def __init__(self, *args, full_batch_critics: bool = False, **kwargs) -> None:
        check_bool("full_batch_critics", full_batch_critics)
        super().__init__(*args, **kwargs)
        self.full_batch_critics = full_batch_critics

    def qvalue_v1_loss(
        self, tensordict: TensorDictBase
    ) -> tuple[Tensor, dict[str, Tensor]]:
        """The v1 Q loss: TorchRL's split (``full_batch_critics=False``) or every Q
        network on every row."""
        if not self.full_batch_critics:
            return super().qvalue_v1_loss(tensordict)
        weights = self._maybe_get_priority_weight(tensordict)
        with set_exploration_type(self.deterministic_sampling_mode):
            target_value = self.value_estimator.value_estimate(
                tensordict, target_params=self._cached_target_params_actor_value
            ).squeeze(-1)
        td_q = self._vmap_qnetworkN0(
            tensordict.select(*self.qvalue_network.in_keys, strict=False),
            self.qvalue_network_params,
        )
        # [K, *B]
        pred_val = td_q.get(self.tensor_keys.state_action_value).squeeze(-1)
        loss_value = distance_loss(
            pred_val, target_value.expand_as(pred_val), loss_function=self.loss_function
        ).mean(0)
        loss_value = self._reduce_loss(
            loss_value, tensordict=tensordict, weights=weights
        )
        td_error = (pred_val - target_value).detach().abs().max(0)[0]
        return loss_value, {"td_error": td_error}


class FastSACLoss(FullBatchSACLoss):
    """Drop-in ``SACLoss`` subclass that shares work between the loss terms (same constructor).

    Accepts ``full_batch_critics`` as :class:`FullBatchSACLoss` does.

    Keyword Args:
        precision (str): ``"fp32"`` (default) or ``"bf16"`` (wide matmuls in bfloat16;
            a fallback batch runs in fp32 with a one-time warning).
        action_prior (float): ``lambda >= 0`` of the actor-loss pull toward the
            centre of the action space (``0``: the stock actor loss; formula in the
            design note).
        caps_temporal, caps_spatial (float): weights ``>= 0`` of CAPS's temporal and
            spatial smoothness terms on the actor's mean (Mysore et al. 2021; ``0``:
            off).
        caps_sigma (float): ``> 0``, the std of the spatial term's observation noise.

    The Q (and v1 V) networks may read more entries than the actor's observation: their
    ``in_keys`` are ``(observation, *extra, action)``, the input the concatenation in
    that order (an asymmetric critic's privileged entries;
    :guide:`docs/design-notes.md#agents-privileged-critic`).

    Raises:
        ValueError: a ``precision`` or ``action_prior`` not allowed, or one that needs
            the fast path where it is unavailable (also for a fallback batch with an
            action prior).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from torchrl_bier.agents.sac import SACAgentConfig, make_actor, make_qvalue, make_value
        >>> cfg = SACAgentConfig(num_cells=(8, 8))
        >>> actor = make_actor(observation_dim=3, action_spec=Bounded(-1.0, 1.0, (2,)), config=cfg)
        >>> qs = [make_qvalue(observation_dim=3, action_dim=2, config=cfg) for _ in range(2)]
        >>> loss = FastSACLoss(actor, qs, make_value(observation_dim=3, config=cfg),
        ...     loss_function="l2", fixed_alpha=True, delay_qvalue=False)
        >>> loss.make_value_estimator(gamma=0.99)
        >>> false = torch.zeros(4, 1, dtype=torch.bool)
        >>> td = TensorDict({"observation": torch.randn(4, 3), "action": torch.rand(4, 2),
        ...     "next": {"observation": torch.randn(4, 3), "reward": torch.randn(4, 1),
        ...              "done": false, "terminated": false}}, [4])
        >>> sorted(loss(td).keys())
        ['alpha', 'entropy', 'loss_actor', 'loss_alpha', 'loss_qvalue', 'loss_value']
    """

    def __init__(
        self,
        *args,
        precision: str = "fp32",
        action_prior: float = 0.0,
        caps_temporal: float = 0.0,
        caps_spatial: float = 0.0,
        caps_sigma: float = 0.05,
        **kwargs,
    ) -> None:
        if precision not in PRECISIONS:
            raise ValueError(
                f"precision must be one of {tuple(PRECISIONS)}, got {precision!r}"
            )
        if not (isinstance(action_prior, (int, float)) and action_prior >= 0):
            raise ValueError(
                f"action_prior must be a number >= 0, got {action_prior!r}"
            )
        caps = _checked_caps(caps_temporal, caps_spatial, caps_sigma)
        super().__init__(*args, **kwargs)
        self.action_prior = float(action_prior)
        self.caps_temporal, self.caps_spatial, self.caps_sigma = caps
        self.precision = precision
        self._lowp = PRECISIONS[precision]
        self._fast_reason = self._plan_fast_path()
        if self._actor_terms() and self._fast_reason is not None:
            raise ValueError(
                f"{self._actor_terms()} needs FastSACLoss's fast path, "
                f"unavailable here: {self._fast_reason}"
            )
        if self._lowp is not None:
            if self._fast_reason is not None:
                raise ValueError(
                    f"precision={precision!r} needs FastSACLoss's fast path, "
                    f"unavailable here: {self._fast_reason}"
                )
            net = self._actor_net
            plan = (
                stacked_mlp_plan(net[0])
                if isinstance(net, torch.nn.Sequential) and len(net) == 2
                else None
            )
            if plan is None or not isinstance(net[1], NormalParamExtractor):
                raise ValueError(
                    f"precision={precision!r} needs an actor network "
                    "nn.Sequential(MLP, NormalParamExtractor)"
                )
            self._actor_plan = plan
            self.__dict__["_actor_mlp"] = net[0]
            self.__dict__["_actor_extractor"] = net[1]

    # ------------------------------------------------------- structure checks
    def _plan_fast_path(self) -> str | None:
        """Check the structure the fast path needs and record its plans (the Q, V and actor
        plans, keys and bounds); return why it cannot run (``None`` when it can)."""
        mods = list(getattr(self.actor_network, "module", []))
        return (
            self._options_reason()
            or self._actor_reason(mods)
            or self._plan_q()
            or self._plan_value()
            or self._plan_actor(mods)
        )

    def _options_reason(self) -> str | None:
        if self.delay_actor:
            return "delay_actor=True"
        if self.reduction != "mean":
            return f"reduction={self.reduction!r}"
        if (
            isinstance(self.tensor_keys.action, tuple)
            and len(self.tensor_keys.action) > 1
        ):
            return "nested action key"
        return None

    def _actor_reason(self, mods: list) -> str | None:
        if (
            len(mods) != 2
            or not isinstance(mods[0], TensorDictModule)
            or not isinstance(mods[1], ProbabilisticTensorDictModule)
        ):
            return "actor is not TensorDictModule + ProbabilisticTensorDictModule"
        if len(mods[0].in_keys) != 1 or set(mods[0].out_keys) != set(mods[1].in_keys):
            return "actor module keys"
        own = {id(p) for p in mods[0].module.parameters()}
        if {id(p) for p in self.actor_network_params.values(True, True)} != own:
            return "actor parameters are not the module's own"
        return None

    def _plan_q(self) -> str | None:
        q = _mlp_of(self.qvalue_network)
        if q is None or list(self.qvalue_network.out_keys) != [
            self.tensor_keys.state_action_value
        ]:
            return "qvalue network is not a TensorDictModule(MLP)"
        self._q_plan = q[0]
        linears = [
            m
            for m in self.qvalue_network.module.modules()
            if isinstance(m, torch.nn.Linear)
        ]
        if self._q_plan[0][0] != "linear" or linears[-1].out_features != 1:
            return "qvalue MLP must start with a Linear and end with one output"
        self._q_in_keys = list(self.qvalue_network.in_keys)
        return None

    def _plan_value(self) -> str | None:
        if self._version != 1:
            return None
        v = _mlp_of(self.value_network)
        if v is None:
            return "value network is not a TensorDictModule(MLP)"
        self._v_plan = v[0]
        own_v = {id(p) for p in self.value_network.module.parameters()}
        if {id(p) for p in self.value_network_params.values(True, True)} != own_v:
            return "value parameters are not the module's own"
        if list(self.value_network.out_keys) != [self.tensor_keys.value]:
            return "value network out_keys"
        return None

    def _plan_actor(self, mods: list) -> str | None:
        """Records the actor's plan; checks its keys against the critics'."""
        self._actor_in_key = mods[0].in_keys[0]
        # stored outside _modules so that state_dict / parameters() are exactly the
        # stock loss's
        self.__dict__["_actor_net"] = mods[0].module
        self._actor_out_keys = list(mods[0].out_keys)
        self.__dict__["_dist_module"] = mods[1]
        self._tanh_bounds = self._tanh_normal_bounds(mods[1])
        if (
            len(self._q_in_keys) < 2
            or self._q_in_keys[0] != self._actor_in_key
            or self._q_in_keys[-1] != self.tensor_keys.action
        ):
            return "Q in_keys must be (the actor's observation, *extra, action)"
        # what the critics read: the actor's observation, then any privileged entries
        self._critic_keys = self._q_in_keys[:-1]
        if self._version == 1 and list(self.value_network.in_keys) != self._critic_keys:
            return "value network must read what the Q networks read, less the action"
        return None

    @staticmethod
    def _tanh_normal_bounds(dist_module) -> tuple[Tensor, Tensor] | None:
        """``(low, high)`` when the actor's distribution is a plain TanhNormal, else
        None."""
        if dist_module.distribution_class is not TanhNormal:
            return None
        kwargs = dict(dist_module.distribution_kwargs or {})
        if not kwargs.pop("safe_tanh", True) or kwargs.pop("tanh_loc", False):
            return None
        if kwargs.pop("event_dims", 1) != 1:
            return None
        low = torch.as_tensor(kwargs.pop("low", -1.0), dtype=torch.get_default_dtype())
        high = torch.as_tensor(kwargs.pop("high", 1.0), dtype=torch.get_default_dtype())
        # only used with tanh_loc=True
        kwargs.pop("upscale", None)
        if kwargs or not bool((high > low).all()):
            return None
        return low, high

    def _fast_path_ok(self, tensordict: TensorDictBase) -> bool:
        if self._fast_reason is not None:
            return False
        if (
            not isinstance(self.value_estimator, TD0Estimator)
            or self.value_estimator.average_rewards
        ):
            return False
        if self._maybe_get_priority_weight(tensordict) is not None:
            return False
        if tensordict.ndim != 1:
            return False
        for key in self._loss_mask_keys():
            if tensordict.get(key, default=None) is not None:
                return False
        if (
            tensordict.get(
                self.value_estimator.tensor_keys.steps_to_next_obs, default=None
            )
            is not None
        ):
            return False
        if (
            self._version == 1
            and not self.full_batch_critics
            and tensordict.shape[0] % self.num_qvalue_nets
        ):
            return False
        return True

    # ------------------------------------------------------------------ pieces
    def _dist(self, loc: Tensor, scale: Tensor):
        keys = self._actor_out_keys
        td = TensorDict._new_unsafe({keys[0]: loc, keys[1]: scale}, loc.shape[:-1])
        return self._dist_module.get_dist(td)

    def _rsample(self, loc: Tensor, scale: Tensor) -> tuple[Tensor, Tensor]:
        """``TanhNormal(loc, scale, ...).rsample_and_log_prob()`` (same draws for the
        same RNG state)."""
        if self._tanh_bounds is not None:
            constants = self.__dict__.get("_squash_constants")
            if constants is None or constants[0].device != loc.device:
                low, high = (t.to(loc.device) for t in self._tanh_bounds)
                constants = self.__dict__["_squash_constants"] = squash_constants(
                    low, high
                )
            return tanh_normal_rsample_and_log_prob(loc, scale, constants=constants)
        return self._dist(loc, scale).rsample_and_log_prob()

    def _lp(self, plan, params):
        """``params`` with the wide Linear layers cast to the low-precision dtype
        (unchanged in fp32)."""
        return (
            params
            if self._lowp is None
            else low_precision_params(plan, params, self._lowp)
        )

    def _actor_params(self):
        """The actor MLP's parameters with the wide layers cast (``None`` in fp32: the
        module runs itself)."""
        if self._lowp is None:
            return None
        return low_precision_params(
            self._actor_plan, dict(self._actor_mlp.named_parameters()), self._lowp
        )

    def _actor_forward(self, obs: Tensor, params) -> tuple[Tensor, Tensor]:
        """``(loc, scale)`` of the policy on ``obs`` (``params`` from :meth:`_actor_params`)."""
        if params is None:
            return self._actor_net(obs)
        return self._actor_extractor(mlp_forward(self._actor_plan, params, obs))

    def _value_forward(self, params, obs: Tensor) -> Tensor:
        """V (online or target ``params``, a TensorDict holding ``"module"``) on ``obs``
        -> ``[B, 1]``."""
        return mlp_forward(
            self._v_plan, self._lp(self._v_plan, params.get("module")), obs
        )

    def _q(self, params, obs: Tensor, action: Tensor) -> Tensor:
        """Q ensemble with stacked ``params`` (a TensorDict) on ``(obs, action)`` -> ``[K, B]``."""
        return stacked_mlp_forward(
            self._q_plan,
            self._lp(self._q_plan, params.get("module")),
            torch.cat([obs, action], -1),
        ).squeeze(-1)

    def _q_views(
        self, obs_dim: int
    ) -> tuple[list[dict[str, Tensor]], list[dict[str, Tensor]]]:
        """Per-network views of the stacked Q parameters, with and without autograd
        (fresh each call; low precision: :guide:`docs/design-notes.md#agents-fast-sac-loss`)."""
        params = self.qvalue_network_params.get("module")
        if self._lowp is None:
            online = unbind_params(self._q_plan, params)
        else:
            first = self._q_plan[0][1]
            flat = low_precision_params(self._q_plan, params, self._lowp, keep=(first,))
            online = unbind_params(self._q_plan, flat)
            weight = flat[f"{first}.weight"]
            if min(obs_dim, weight.shape[-2]) >= LOW_PRECISION_MIN_FEATURES:
                for p, w in zip(
                    online, weight[..., :obs_dim].to(self._lowp).unbind(0), strict=True
                ):
                    p[f"{first}.obs_weight"] = w
        return online, [{name: t.detach() for name, t in p.items()} for p in online]

    def _obs_projection(self, per_net_params, obs: Tensor) -> list[Tensor]:
        """The observation half of each Q network's first layer, ``obs @ W_obs^T`` (no bias)."""
        name = self._q_plan[0][1]
        d = obs.shape[-1]
        out = []
        for p in per_net_params:
            low = p.get(f"{name}.obs_weight")
            if low is not None:
                out.append(F.linear(obs.to(low.dtype), low))
            else:
                out.append(F.linear(obs, p[f"{name}.weight"][:, :d]))
        return out

    def _q_from_projection(
        self, per_net_params, projections, action: Tensor, *, with_bias: bool = False
    ) -> Tensor:
        """Q ensemble from observation projections ``P = obs @ W_obs^T`` -> ``[K, B]``.

        ``with_bias``: ``P`` already holds the first layer's bias (design note).
        """
        name = self._q_plan[0][1]
        out = []
        for p, proj in zip(per_net_params, projections, strict=True):
            weight = p[f"{name}.weight"]
            w_act = weight[:, weight.shape[-1] - action.shape[-1] :]
            if with_bias and proj.dtype == weight.dtype:
                h = torch.addmm(proj, action, w_act.t())
            elif with_bias:
                h = F.linear(action, w_act).add_(proj)
            else:
                h = proj + F.linear(action, w_act, p[f"{name}.bias"])
            out.append(mlp_forward(self._q_plan[1:], p, h))
        return torch.stack(out).squeeze(-1)

    def _q_ensemble(self, per_net_params, obs: Tensor, action: Tensor) -> Tensor:
        """Q ensemble with per-network flat parameter dicts on ``(obs, action)`` -> ``[K, B]``."""
        x = torch.cat([obs, action], -1)
        return torch.stack(
            [mlp_forward(self._q_plan, p, x) for p in per_net_params]
        ).squeeze(-1)

    # ------------------------------------------------------------------ forward
    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if not self._fast_path_ok(tensordict):
            if self._actor_terms():
                raise ValueError(
                    f"FastSACLoss({self._actor_terms()}): this batch "
                    "(prioritised weights, a loss mask, n-step data or another value "
                    "estimator) would take TorchRL's stock forward, which has no prior "
                    "term and no CAPS term"
                )
            if self._lowp is not None and not self.__dict__.get("_warned_fallback"):
                self.__dict__["_warned_fallback"] = True
                warnings.warn(
                    f"FastSACLoss(precision={self.precision!r}): this batch "
                    "(prioritised weights, a loss mask, "
                    "n-step data or another value estimator) takes TorchRL's stock "
                    "forward, which runs in fp32",
                    stacklevel=2,
                )
            return super().forward(tensordict)
        if self._version == 1:
            return self._forward_v1(tensordict)
        return self._forward_v2(tensordict)

    def _actor_terms(self) -> str:
        """The actor-loss terms the stock loss lacks that are on, as ``name=value``
        (``""``: none)."""
        names = ("action_prior", "caps_temporal", "caps_spatial")
        return ", ".join(f"{n}={getattr(self, n)}" for n in names if getattr(self, n))

    def _caps_term(self, obs: Tensor, next_obs: Tensor, loc: Tensor, params):
        """CAPS on the actor's mean ``mu = tanh(loc)``: ``caps_temporal x mean_j
        ||mu(s_j) - mu(s'_j)||_2 + caps_spatial x mean_j ||mu(s_j) - mu(s_j +
        caps_sigma eps_j)||_2``, ``eps ~ N(0, I)`` drawn last; ``0.0`` when off."""
        term = 0.0
        if not (self.caps_temporal or self.caps_spatial):
            return term
        mu = torch.tanh(loc)
        if self.caps_temporal:
            next_mu = torch.tanh(self._actor_forward(next_obs, params)[0])
            term = self.caps_temporal * (mu - next_mu).norm(dim=-1).mean()
        if self.caps_spatial:
            noisy = obs + self.caps_sigma * torch.randn_like(obs)
            noisy_mu = torch.tanh(self._actor_forward(noisy, params)[0])
            term = term + self.caps_spatial * (mu - noisy_mu).norm(dim=-1).mean()
        return term

    def _prior_term(self, loc: Tensor, q: Tensor) -> Tensor | float:
        """``action_prior x mean|q| (detached) x mean(tanh(loc)^2)``; ``0.0`` when off."""
        if not self.action_prior:
            return 0.0
        scale = q.detach().abs().mean()
        return self.action_prior * scale * torch.tanh(loc).pow(2).mean()

    def _common_inputs(self, tensordict):
        """``(obs, action, next_obs, reward, terminated, critic_obs,
        next_critic_obs)``; the critic's are the actor's where it reads nothing
        more."""
        keys = self.tensor_keys
        obs = tensordict.get(self._actor_in_key)
        action = tensordict.get(keys.action)
        nxt = tensordict.get("next")
        next_obs = nxt.get(self._actor_in_key)
        reward = nxt.get(keys.reward)
        done = nxt.get(keys.done)
        terminated = nxt.get(keys.terminated, default=done)
        critic_obs, next_critic_obs = obs, next_obs
        if len(self._critic_keys) > 1:
            extra = self._critic_keys[1:]
            critic_obs = torch.cat([obs, *(tensordict.get(k) for k in extra)], -1)
            next_critic_obs = torch.cat([next_obs, *(nxt.get(k) for k in extra)], -1)
        return obs, action, next_obs, reward, terminated, critic_obs, next_critic_obs

    def _finish(
        self, tensordict, loss_actor, loss_qvalue, loss_value, log_prob, td_error, alpha
    ) -> TensorDictBase:
        loss_alpha = self.alpha_loss(log_prob).mean()
        tensordict.set(self.tensor_keys.priority, td_error)
        out = {
            "loss_actor": loss_actor,
            "loss_qvalue": loss_qvalue,
            "loss_alpha": loss_alpha,
        }
        if loss_value is not None:
            out["loss_value"] = loss_value
        out["alpha"] = alpha
        out["entropy"] = -log_prob.mean()
        return TensorDict._new_unsafe(out, torch.Size([]))

    def _forward_v1(self, tensordict: TensorDictBase) -> TensorDictBase:
        obs, action, next_obs, reward, terminated, c_obs, c_next = self._common_inputs(
            tensordict
        )
        target_value = self._v1_target(c_next, reward, terminated)
        q_online, q_detached = self._q_views(c_obs.shape[-1])
        q_loss = self._v1_q_full_batch if self.full_batch_critics else self._v1_q_chunks
        loss_qvalue, td_error, projections = q_loss(
            q_online, q_detached, c_obs, action, target_value
        )
        alpha = self._alpha
        loss_value, loss_actor, logp_pi = self._v1_value_and_actor(
            (obs, next_obs, c_obs), q_detached, projections, alpha
        )
        return self._finish(
            tensordict,
            loss_actor,
            loss_qvalue,
            loss_value,
            logp_pi.detach(),
            td_error,
            alpha,
        )

    def _v1_target(self, next_obs: Tensor, reward: Tensor, terminated: Tensor):
        """``r + gamma (1 - terminated) V_target(s')`` (stock: TD0 through
        ActorCriticWrapper), without gradient."""
        with torch.no_grad():
            next_value = self._value_forward(self.target_value_network_params, next_obs)
            return td0_return_estimate(
                gamma=self.value_estimator.gamma,
                next_state_value=next_value,
                reward=reward,
                terminated=terminated,
            ).squeeze(-1)

    def _v1_q_full_batch(self, q_online, q_detached, obs, action, target_value):
        """v1 Q loss with every Q network on all rows (mean over networks and rows);
        returns ``(loss, td_error, projections)``, the observation projections with
        their bias, detached, for the value and actor terms."""
        own = self._obs_projection(q_online, obs)
        pred = self._q_from_projection(q_online, own, action)
        loss_qvalue = distance_loss(
            pred, target_value.expand_as(pred), loss_function=self.loss_function
        ).mean()
        td_error = (pred.detach() - target_value).abs().max(0)[0]
        bias_name = f"{self._q_plan[0][1]}.bias"
        with torch.no_grad():
            projections = [
                proj + p[bias_name] for proj, p in zip(own, q_detached, strict=True)
            ]
        return loss_qvalue, td_error, projections

    def _v1_q_chunks(self, q_online, q_detached, obs, action, target_value):
        """The stock v1 Q loss (``Q_i`` on the i-th chunk of the batch); returns what
        :meth:`_v1_q_full_batch` returns."""
        n, k = obs.shape[0], self.num_qvalue_nets
        bias_name = f"{self._q_plan[0][1]}.bias"
        obs_chunks = obs.reshape(k, n // k, -1).unbind(0)
        act_chunks = action.reshape(k, n // k, -1).unbind(0)
        preds, projections = [], []
        for i, (p, p_det) in enumerate(zip(q_online, q_detached, strict=True)):
            own = self._obs_projection([p], obs_chunks[i])[0]
            preds.append(self._q_from_projection([p], [own], act_chunks[i]))
            with torch.no_grad():
                parts = [
                    own if j == i else self._obs_projection([p_det], obs_chunks[j])[0]
                    for j in range(k)
                ]
                projections.append(torch.cat(parts, 0) + p_det[bias_name])
        pred = torch.cat(preds, 0)
        target_chunks = target_value.reshape(k, n // k)
        loss_qvalue = (
            distance_loss(pred, target_chunks, loss_function=self.loss_function)
            .view(n)
            .mean()
        )
        td_error = (pred - target_chunks).pow(2).flatten(0, 1)
        return loss_qvalue, td_error, projections

    def _v1_value_and_actor(self, observations, q_detached, projections, alpha):
        """The v1 value and actor losses (one actor forward) of ``observations``, the
        actor's, its next and the critic's; returns ``(loss_value, loss_actor,
        log_prob)``."""
        actor_obs, next_obs, obs = observations
        if self._lowp is None:
            pred_v = self.value_network.module(obs.detach()).squeeze(-1)
        else:
            pred_v = self._value_forward(
                self.value_network_params, obs.detach()
            ).squeeze(-1)
        actor_params = self._actor_params()
        loc, scale = self._actor_forward(actor_obs, actor_params)
        a_value, logp_value = self._rsample(loc.detach(), scale.detach())
        a_pi, logp_pi = self._rsample(loc, scale)
        # stock: target (= detached) Q params and a detached sample: no graph either
        with torch.no_grad():
            if self.delay_qvalue:
                target_params = self._lp(
                    self._q_plan, self.target_qvalue_network_params.get("module")
                )
                q_value_term = self._q_ensemble(
                    unbind_params(self._q_plan, target_params), obs, a_value
                )
            else:
                q_value_term = self._q_from_projection(
                    q_detached, projections, a_value, with_bias=True
                )
        q_actor_term = self._q_from_projection(
            q_detached, projections, a_pi, with_bias=True
        )
        target_v = q_value_term.min(0)[0] - alpha * logp_value
        loss_value = distance_loss(
            pred_v, target_v, loss_function=self.loss_function
        ).mean()
        q_min = q_actor_term.min(0)[0]
        loss_actor = (alpha * logp_pi - q_min).mean() + self._prior_term(loc, q_min)
        if self.caps_temporal or self.caps_spatial:
            loss_actor = loss_actor + self._caps_term(
                actor_obs, next_obs, loc, actor_params
            )
        return loss_value, loss_actor, logp_pi

    def _forward_v2(self, tensordict: TensorDictBase) -> TensorDictBase:
        obs, action, next_obs, reward, terminated, c_obs, c_next = self._common_inputs(
            tensordict
        )
        alpha = self._alpha
        # cast once: with gradient for the actor term, detached for the target
        actor_params = self._actor_params()
        target_value = self._v2_target(
            (next_obs, c_next), reward, terminated, actor_params, alpha
        )
        # Q loss: every Q network on the whole batch; the observation projections are
        # reused (detached)
        q_online, q_detached = self._q_views(c_obs.shape[-1])
        projections = self._obs_projection(q_online, c_obs)
        pred = self._q_from_projection(q_online, projections, action)
        td_error = (pred - target_value).abs()
        loss_qvalue = (
            distance_loss(
                pred, target_value.expand_as(pred), loss_function=self.loss_function
            )
            .sum(0)
            .mean()
        )
        # actor loss
        loc, scale = self._actor_forward(obs, actor_params)
        a_pi, logp_pi = self._rsample(loc, scale)
        with torch.no_grad():
            biased = [
                proj + p[f"{self._q_plan[0][1]}.bias"]
                for proj, p in zip(projections, q_detached, strict=True)
            ]
        q_pi = self._q_from_projection(q_detached, biased, a_pi, with_bias=True)
        q_min = q_pi.min(0)[0]
        loss_actor = (alpha * logp_pi - q_min).mean() + self._prior_term(loc, q_min)
        if self.caps_temporal or self.caps_spatial:
            loss_actor = loss_actor + self._caps_term(obs, next_obs, loc, actor_params)
        return self._finish(
            tensordict,
            loss_actor,
            loss_qvalue,
            None,
            logp_pi.detach(),
            td_error.detach().max(0)[0],
            alpha,
        )

    def _v2_target(self, next_obs, reward, terminated, actor_params, alpha) -> Tensor:
        """The v2 target (stock: ``_compute_target_v2``, sampled first, no gradient);
        ``next_obs`` the actor's and the critic's next observations."""
        next_obs, next_critic_obs = next_obs
        with torch.no_grad():
            detached = (
                None
                if actor_params is None
                else {k: v.detach() for k, v in actor_params.items()}
            )
            next_loc, next_scale = self._actor_forward(next_obs, detached)
            next_action, next_logp = self._rsample(next_loc, next_scale)
            q_next = self._q(
                self.target_qvalue_network_params, next_critic_obs, next_action
            )
            next_state_value = (q_next - alpha * next_logp).min(0)[0].unsqueeze(-1)
            return td0_return_estimate(
                gamma=self.value_estimator.gamma,
                next_state_value=next_state_value,
                reward=reward,
                terminated=terminated,
            ).squeeze(-1)
