"""make_sac_agent: actor bounds and modes, configuration checks, updates, state_dict round trips."""

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import SACLoss

from tests.agents.helpers import make_batch, uuv_spec
from torchrl_bier.agents.fast_sac_loss import FastSACLoss
from torchrl_bier.agents.networks import mlp_forward, stacked_mlp_plan
from torchrl_bier.agents.sac import SACAgentConfig, action_bounds, make_sac_agent

pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")
SMALL = dict(num_cells=(32, 32))


def _agent(config=None, obs=6, spec=None, seed=0):
    torch.manual_seed(seed)
    return make_sac_agent(
        observation_spec_or_dim=obs,
        action_spec=spec or uuv_spec(),
        config=config or SACAgentConfig(**SMALL),
        seed=seed,
    )


def test_paper_v1_defaults():
    cfg = SACAgentConfig()
    assert (cfg.version, cfg.num_cells, cfg.layer_norm, cfg.activation, cfg.init) == (
        "v1",
        (256, 256),
        True,
        "leaky_relu",
        "he_normal",
    )
    assert (cfg.lr, cfg.critic_weight_decay, cfg.batch_size, cfg.gamma, cfg.tau) == (
        3e-4,
        1e-3,
        256,
        0.99,
        0.005,
    )
    assert (
        cfg.fixed_alpha
        and cfg.loss_function == "l2"
        and cfg.fast_loss
        and cfg.shuffle_batch
    )
    v2 = SACAgentConfig.original_sac_v2()
    assert (
        v2.version,
        v2.fixed_alpha,
        v2.layer_norm,
        v2.activation,
        v2.critic_weight_decay,
    ) == ("v2", False, False, "relu", 0.0)


def test_agent_components_for_v1_and_v2():
    a1 = _agent()
    assert isinstance(a1.loss_module, FastSACLoss) and a1.loss_module._version == 1
    assert set(a1.optimizers) == {"actor", "qvalue", "value"}
    assert a1.optimizers["qvalue"].defaults["weight_decay"] == 1e-3
    assert a1.optimizers["value"].defaults["weight_decay"] == 1e-3
    assert a1.optimizers["actor"].defaults["weight_decay"] == 0.0
    assert all(opt.defaults["lr"] == 3e-4 for opt in a1.optimizers.values())
    # the optimisers together cover every trainable parameter of the loss exactly once
    covered = [
        id(p)
        for opt in a1.optimizers.values()
        for g in opt.param_groups
        for p in g["params"]
    ]
    assert sorted(covered) == sorted(
        id(p) for p in a1.loss_module.parameters() if p.requires_grad
    )
    a2 = _agent(SACAgentConfig.original_sac_v2(**SMALL, fast_loss=False))
    assert type(a2.loss_module) is SACLoss and a2.loss_module._version == 2
    assert set(a2.optimizers) == {"actor", "qvalue", "alpha"}


@pytest.mark.parametrize(
    "spec", [uuv_spec(), uuv_spec((4, 18)), Bounded(low=-1.0, high=1.0, shape=(3,))]
)
def test_actions_respect_bounds_random_and_deterministic(spec):
    agent = _agent(spec=spec)
    low, high = action_bounds(spec)
    # large observations push the pre-tanh values far into saturation
    obs = 50 * torch.randn(512, 6, generator=torch.Generator().manual_seed(0))
    for mode in (ExplorationType.RANDOM, ExplorationType.DETERMINISTIC):
        with set_exploration_type(mode), torch.no_grad():
            td = agent.actor(TensorDict({"observation": obs}, [512]))
        a = td["action"]
        assert a.shape == (512, low.numel())
        assert bool(((a >= low) & (a <= high)).all()), mode
        assert (
            torch.isfinite(td["action_log_prob"]).all()
            or mode == ExplorationType.DETERMINISTIC
        )


def test_deterministic_action_is_squashed_mean_and_random_varies():
    agent = _agent()
    obs = torch.randn(16, 6)
    with torch.no_grad():
        loc = agent.actor.module[0](TensorDict({"observation": obs}, [16]))["loc"]
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            a1 = agent.actor(TensorDict({"observation": obs}, [16]))["action"]
            a2 = agent.actor(TensorDict({"observation": obs}, [16]))["action"]
        with set_exploration_type(ExplorationType.RANDOM):
            r1 = agent.actor(TensorDict({"observation": obs}, [16]))["action"]
            r2 = agent.actor(TensorDict({"observation": obs}, [16]))["action"]
    expected = 0.025 + (3.338 - 0.025) * (torch.tanh(loc) + 1) / 2
    torch.testing.assert_close(a1, expected, rtol=1e-6, atol=1e-6)
    assert torch.equal(a1, a2) and not torch.equal(r1, r2)


@pytest.mark.parametrize(
    "field, value",
    [
        ("version", "v3"),
        ("num_cells", ()),
        ("num_cells", (64, -1)),
        ("activation", "gelu-ish"),
        ("init", "orthogonal"),
        ("lr", 0.0),
        ("alpha_lr", -1.0),
        ("alpha_init", 0.0),
        ("critic_weight_decay", -1e-3),
        ("gamma", 1.5),
        ("tau", 0.0),
        ("tau", 1.5),
        ("loss_function", "huber"),
        ("batch_size", 255),
        ("num_qvalue_nets", 0),
        ("scale_mapping", "sigmoid"),
        ("target_entropy", "max"),
    ],
)
def test_bad_config_raises_value_error_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        SACAgentConfig(**{field: value})


@pytest.mark.parametrize(
    "field, value",
    [
        ("fast_loss", 1),
        ("compile", "yes"),
        ("batch_size", 256.0),
        ("num_qvalue_nets", "2"),
        ("num_cells", (64, 2.5)),
        ("gamma", "0.99"),
    ],
)
def test_wrongly_typed_config_raises_type_error_naming_the_field(field, value):
    with pytest.raises(TypeError, match=field):
        SACAgentConfig(**{field: value})


def test_bad_specs_raise_type_or_value_error():
    with pytest.raises(TypeError, match="action_spec"):
        make_sac_agent(
            observation_spec_or_dim=6,
            action_spec=Unbounded(shape=(2,)),
            config=SACAgentConfig(**SMALL),
        )
    with pytest.raises(ValueError, match="observation_spec_or_dim"):
        make_sac_agent(
            observation_spec_or_dim=0,
            action_spec=uuv_spec(),
            config=SACAgentConfig(**SMALL),
        )
    with pytest.raises(TypeError, match="config"):
        make_sac_agent(
            observation_spec_or_dim=6, action_spec=uuv_spec(), config={"version": "v1"}
        )
    with pytest.raises(TypeError, match="observation_spec_or_dim"):
        make_sac_agent(
            observation_spec_or_dim=True,
            action_spec=uuv_spec(),
            config=SACAgentConfig(),
        )
    ragged = Bounded(
        low=torch.tensor([[0.0, 0.0], [0.0, 0.5]]), high=torch.ones(2, 2), shape=(2, 2)
    )
    with pytest.raises(ValueError, match="action_spec"):
        action_bounds(ragged)


def test_observation_spec_inputs():
    spec = Composite(observation=Unbounded(shape=(4, 126)), shape=(4,))
    agent = make_sac_agent(
        observation_spec_or_dim=spec,
        action_spec=uuv_spec((4, 18)),
        config=SACAgentConfig(**SMALL),
    )
    assert agent.actor.module[0].module[0][0].in_features == 126


def test_update_returns_floats_and_changes_networks():
    agent = _agent()
    before = {k: v.clone() for k, v in agent.loss_module.state_dict().items()}
    info = agent.update(make_batch(64, 6, uuv_spec()))
    assert set(info) == {
        "loss_actor",
        "loss_qvalue",
        "loss_value",
        "loss_alpha",
        "alpha",
        "entropy",
    }
    assert all(isinstance(v, float) and math.isfinite(v) for v in info.values())
    after = agent.loss_module.state_dict()
    changed = {k for k in before if not torch.equal(before[k], after[k])}
    assert any(k.startswith("actor_network_params") for k in changed)
    assert any(k.startswith("qvalue_network_params") for k in changed)
    assert any(k.startswith("target_value_network_params") for k in changed)
    assert agent.num_updates == 1


def test_v1_update_rejects_odd_batch():
    with pytest.raises(ValueError, match="batch"):
        _agent().update(make_batch(63, 6, uuv_spec()))


def test_shuffle_mixes_the_q_split_and_writes_td_error_back_in_order():
    # rows 0..n/2-1 come from "memory 1", the rest from "memory 2"; without shuffling Q1
    # only sees memory 1
    agent = _agent(SACAgentConfig(**SMALL, fast_loss=False), seed=1)
    batch = make_batch(64, 6, uuv_spec(), seed=2)
    seen = []
    original = agent.loss_module.forward

    def spy(td):
        seen.append(td["observation"].clone())
        return original(td)

    agent.loss_module.forward = spy
    agent.update(batch)
    first_half = {tuple(r.tolist()) for r in batch["observation"][:32]}
    q1_rows = {tuple(r.tolist()) for r in seen[0][:32]}
    assert 0 < len(q1_rows & first_half) < 32  # Q1's half mixes both memories
    assert {tuple(r.tolist()) for r in seen[0]} == {
        tuple(r.tolist()) for r in batch["observation"]
    }
    # td_error is written back per caller row: (Q_k(s_i, a_i) - y_i)^2 with k the half
    # row i landed in
    td_error = batch["td_error"]
    agent_ref = _agent(
        SACAgentConfig(**SMALL, fast_loss=False), seed=1
    )  # same init and generator state
    perm = torch.randperm(64, generator=agent_ref.generator)
    loss = agent_ref.loss_module
    with torch.no_grad():
        v_next = loss.value_network(batch["next"].select("observation").clone())[
            "state_value"
        ].squeeze(-1)
        y = (
            batch["next", "reward"].squeeze(-1)
            + 0.99 * (~batch["next", "terminated"].squeeze(-1)).float() * v_next
        )
        q = torch.stack(
            [
                mlp_forward(
                    stacked_mlp_plan(loss.qvalue_network.module),
                    {
                        ".".join(k[1:]): v[i]
                        for k, v in loss.qvalue_network_params.items(True, True)
                    },
                    torch.cat([batch["observation"], batch["action"]], -1),
                ).squeeze(-1)
                for i in range(2)
            ]
        )
    half = torch.empty(64, dtype=torch.long)
    half[perm] = torch.arange(64) // 32
    expected = (q[half, torch.arange(64)] - y) ** 2
    torch.testing.assert_close(td_error, expected, rtol=1e-4, atol=1e-4)


def test_shuffle_is_reproducible_from_the_seed():
    b = make_batch(32, 6, uuv_spec(), seed=3)
    r1 = [_agent(seed=5).update(b.clone()) for _ in range(2)]
    assert r1[0] == r1[1]


@pytest.mark.parametrize("version", ["v1", "v2"])
def test_losses_decrease_on_a_fixed_toy_problem(version):
    # one-step problem: terminated transitions, reward = -|a - 1|^2 summed: Q must
    # regress it, the actor climb it
    torch.manual_seed(0)
    spec = Bounded(low=-2.0, high=2.0, shape=(2,))
    cfg = (
        SACAgentConfig(**SMALL, lr=3e-3, alpha_init=0.05)
        if version == "v1"
        else SACAgentConfig.original_sac_v2(**SMALL, lr=3e-3)
    )
    agent = make_sac_agent(
        observation_spec_or_dim=3, action_spec=spec, config=cfg, seed=0
    )
    g = torch.Generator().manual_seed(1)
    obs = torch.randn(128, 3, generator=g)
    act = 4 * torch.rand(128, 2, generator=g) - 2
    reward = -((act - 1) ** 2).sum(-1, keepdim=True)
    ones = torch.ones(128, 1, dtype=torch.bool)
    batch = TensorDict(
        {
            "observation": obs,
            "action": act,
            "next": {
                "observation": obs,
                "reward": reward,
                "done": ones,
                "terminated": ones,
            },
        },
        [128],
    )
    hist = [agent.update(batch) for _ in range(150)]
    # the critics' regression losses fall; the actor loss is measured against a moving Q, so the
    # actor is judged by what it does: its deterministic action approaches the optimum a = 1
    assert all(math.isfinite(v) for h in hist for v in h.values())
    for key in ("loss_qvalue",) + (("loss_value",) if version == "v1" else ()):
        start = sum(h[key] for h in hist[:10]) / 10
        end = sum(h[key] for h in hist[-10:]) / 10
        assert math.isfinite(end) and end < start, (key, start, end)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        a = agent.actor(TensorDict({"observation": obs}, [128]))["action"]
    assert ((a - 1) ** 2).sum(-1).mean() < ((act - 1) ** 2).sum(
        -1
    ).mean() / 4  # the policy moved towards a = 1


def test_state_dict_round_trip_reproduces_updates_and_actions():
    batch = make_batch(32, 6, uuv_spec(), seed=4)
    a = _agent(SACAgentConfig(**SMALL, fixed_alpha=False), seed=7)
    for _ in range(3):
        a.update(batch)
    state = a.state_dict()
    b = _agent(
        SACAgentConfig(**SMALL, fixed_alpha=False), seed=99
    )  # other init and generator
    b.load_state_dict(state)
    assert b.num_updates == 3
    torch.manual_seed(0)
    ia = a.update(batch.clone())
    torch.manual_seed(0)
    ib = b.update(batch.clone())
    assert ia == ib
    obs = TensorDict({"observation": torch.randn(8, 6)}, [8])
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        assert torch.equal(
            a.actor(obs.clone())["action"], b.actor(obs.clone())["action"]
        )
    sa, sb = a.loss_module.state_dict(), b.loss_module.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)  # nets, targets, log_alpha


def test_checkpoint_of_fast_agent_loads_into_stock_agent():
    fast = _agent(SACAgentConfig(**SMALL), seed=1)
    fast.update(make_batch(32, 6, uuv_spec(), seed=1))
    stock = _agent(SACAgentConfig(**SMALL, fast_loss=False), seed=2)
    stock.load_state_dict(fast.state_dict())
    sa, sb = fast.loss_module.state_dict(), stock.loss_module.state_dict()
    assert sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


def test_load_state_dict_rejects_structural_mismatch():
    state = _agent().state_dict()
    other = _agent(SACAgentConfig(num_cells=(16, 16)))
    with pytest.raises(ValueError, match="num_cells"):
        other.load_state_dict(state)


def test_actor_works_with_a_torchrl_collector():
    from torchrl.collectors import Collector
    from torchrl.envs import GymEnv

    env = GymEnv("Pendulum-v1")
    agent = make_sac_agent(
        observation_spec_or_dim=env.observation_spec,
        action_spec=env.action_spec,
        config=SACAgentConfig(**SMALL),
    )
    collector = Collector(
        env,
        agent.actor,
        frames_per_batch=20,
        total_frames=40,
        auto_register_policy_transforms=False,
    )
    for data in collector:
        assert data["action"].shape == (20, 1)
        assert bool((data["action"].abs() <= 2.0).all())
        info = agent.update(data.reshape(-1))
        assert math.isfinite(info["loss_qvalue"])
    collector.shutdown()


def test_state_dict_honours_nn_module_arguments():
    agent = _agent(SACAgentConfig(num_cells=(8, 8)))
    prefixed = agent.state_dict(prefix="agent.")
    assert set(prefixed) == {f"agent.{k}" for k in agent.state_dict()}
    into = {"other": 1}
    assert (
        agent.state_dict(destination=into) is into
        and "other" in into
        and "loss_module" in into
    )
    kept = agent.state_dict(keep_vars=True)["loss_module"]
    assert any(
        isinstance(v, torch.nn.Parameter) and v.requires_grad for v in kept.values()
    )
    detached = agent.state_dict()["loss_module"]
    assert not any(v.requires_grad for v in detached.values())
    # assign=True: the networks take the saved tensors themselves
    other = _agent(SACAgentConfig(num_cells=(8, 8)), seed=1)
    state = agent.state_dict()
    other.load_state_dict(state, assign=True)
    name = next(iter(state["loss_module"]))
    assert (
        other.loss_module.state_dict()[name].data_ptr()
        == state["loss_module"][name].data_ptr()
    )
