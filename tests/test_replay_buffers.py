"""The ready-made buffers: factory, checkpoints, collector, SAC / TD3 updates, bad input."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Bounded, Composite, TensorDictReplayBuffer, Unbounded
from torchrl.envs import EnvBase
from torchrl.envs.utils import check_env_specs
from torchrl.modules import Actor, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate, TD3Loss

import torchrl_bier
from tests.storages.naive_bier import NaiveBIER
from torchrl_bier.replay_buffers import (
    REPLAY_BUFFER_KINDS,
    BIERReplayBuffer,
    CERReplayBuffer,
    make_replay_buffer,
)

OBS, ACT = 6, 2


class DummyEnv(EnvBase):
    """A batched toy env: obs drifts with the action, episodes end after 5 + env_index steps."""

    def __init__(self, num_envs: int = 2):
        super().__init__(batch_size=torch.Size([num_envs]))
        self.observation_spec = Composite(
            observation=Unbounded((num_envs, OBS)), shape=(num_envs,)
        )
        self.action_spec = Bounded(-1.0, 1.0, (num_envs, ACT))
        self.reward_spec = Unbounded((num_envs, 1))
        self._t = torch.zeros(num_envs, dtype=torch.long)
        self._obs = torch.zeros(num_envs, OBS)
        self._horizon = 5 + torch.arange(num_envs)

    def _reset(self, tensordict):
        mask = torch.ones(self.batch_size, dtype=torch.bool)
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict["_reset"].reshape(self.batch_size)
        self._t[mask] = 0
        self._obs[mask] = torch.randn(int(mask.sum()), OBS)
        return TensorDict(
            {
                "observation": self._obs.clone(),
                "done": torch.zeros(*self.batch_size, 1, dtype=torch.bool),
                "terminated": torch.zeros(*self.batch_size, 1, dtype=torch.bool),
            },
            self.batch_size,
        )

    def _step(self, tensordict):
        action = tensordict["action"]
        self._obs = self._obs + 0.1 * action.repeat(1, OBS // ACT)
        self._t += 1
        done = (self._t >= self._horizon).unsqueeze(-1)
        reward = -self._obs.pow(2).mean(-1, keepdim=True)
        return TensorDict(
            {
                "observation": self._obs.clone(),
                "reward": reward,
                "done": done,
                "terminated": done.clone(),
            },
            self.batch_size,
        )

    def _set_seed(self, seed):
        torch.manual_seed(seed)


def random_batch(
    n: int, start: int = 0, gen: torch.Generator | None = None
) -> TensorDict:
    g = gen or torch.Generator().manual_seed(start)
    return TensorDict(
        {
            "id": torch.arange(start, start + n),
            "observation": torch.randn(n, OBS, generator=g),
            "action": torch.rand(n, ACT, generator=g) * 2 - 1,
            ("next", "observation"): torch.randn(n, OBS, generator=g),
            ("next", "reward"): torch.randn(n, 1, generator=g),
            ("next", "done"): torch.rand(n, 1, generator=g) < 0.05,
            ("next", "terminated"): torch.zeros(n, 1, dtype=torch.bool),
        },
        [n],
    )


def small(kind: str, **kwargs):
    if kind in ("bier", "b1", "b2"):
        kwargs.setdefault("optimistic_capacity", 50)
        kwargs.setdefault("reward_window", 40)
    return make_replay_buffer(kind, capacity=300, batch_size=32, **kwargs)


def test_exported_names():
    assert torchrl_bier.BIERReplayBuffer is BIERReplayBuffer
    assert torchrl_bier.CERReplayBuffer is CERReplayBuffer
    assert torchrl_bier.make_replay_buffer is make_replay_buffer


@pytest.mark.parametrize("kind", REPLAY_BUFFER_KINDS)
def test_every_kind_extends_and_samples(kind):
    rb = small(kind)
    rb.extend(random_batch(100).reshape(4, 25))  # [num_envs, T] as a collector gives it
    rb.extend(random_batch(200, start=100).reshape(4, 50))
    batch = rb.sample()
    assert batch.shape == (32,)
    assert ("memory" in batch.keys()) == (kind in ("bier", "b1", "b2"))
    assert batch["observation"].shape == (32, OBS)


def test_paper_defaults():
    rb = BIERReplayBuffer()
    assert (
        rb.storage.sequential.capacity == 1_000_000
        and rb.storage.optimistic.capacity == 10_000
    )
    assert rb.storage.stride == 2 and rb.storage.reward_window == 50_000
    assert rb.sampler.optimistic_fraction == 0.5 and rb.batch_size == 256
    assert isinstance(rb, BIERReplayBuffer) and isinstance(rb, TensorDictReplayBuffer)
    assert rb.sampler.recency == "sequences" and rb.sampler.sequence_length == 16


@pytest.mark.parametrize("kind", ["bier", "cer"])
def test_buffers_are_classes_and_pickle(kind):
    import pickle

    rb = (
        BIERReplayBuffer(sequential_capacity=500, optimistic_capacity=50, batch_size=8)
        if kind == "bier"
        else CERReplayBuffer(capacity=500, batch_size=8)
    )
    rb.set_rng(torch.Generator().manual_seed(0))
    rb.extend(random_batch(120, start=0, gen=torch.Generator().manual_seed(1)))
    copy = pickle.loads(pickle.dumps(rb))
    assert type(copy) is type(rb)
    assert torch.equal(copy.sample()["id"], rb.sample()["id"])
    if kind == "bier":
        assert copy.settings == rb.settings
        with pytest.raises(TypeError, match="unexpected keyword"):
            BIERReplayBuffer(sequence_lenght=3)


def _reference_pair(kind, tmp_path, how):
    gen = torch.Generator().manual_seed(0)
    rb = small(kind)
    rb.set_rng(torch.Generator().manual_seed(1))
    for i in range(5):
        rb.extend(random_batch(80, start=80 * i, gen=gen))
        rb.sample()
    other = small(kind)
    if how == "state_dict":
        other.load_state_dict(rb.state_dict())
    else:
        rb.dumps(tmp_path / "rb")
        other.loads(tmp_path / "rb")
    return rb, other, gen


@pytest.mark.parametrize("how", ["state_dict", "dumps"])
@pytest.mark.parametrize("kind", REPLAY_BUFFER_KINDS)
def test_checkpoint_round_trip(kind, how, tmp_path):
    rb, other, gen = _reference_pair(kind, tmp_path, how)
    assert len(rb) == len(other) and rb.write_count == other.write_count
    for _ in range(3):
        assert torch.equal(rb.sample()["id"], other.sample()["id"])
    # the same next admission decisions (B2's running mean, B1's phase), the same next samples
    more = random_batch(120, start=10_000, gen=gen)
    assert torch.equal(rb.extend(more.clone()), other.extend(more.clone()))
    assert torch.equal(
        rb.storage[:]["id"]
        if kind not in ("bier", "b1", "b2")
        else rb.storage.get(slice(None))["id"],
        other.storage[:]["id"]
        if kind not in ("bier", "b1", "b2")
        else other.storage.get(slice(None))["id"],
    )
    assert torch.equal(rb.sample()["id"], other.sample()["id"])


def test_bier_round_trip_keeps_admission_state(tmp_path):
    # a checkpoint taken mid-trajectory and mid-window continues exactly like the naive reference
    gen = torch.Generator().manual_seed(5)
    rb = small("bier", stride=3)
    naive = NaiveBIER(cap1=300, cap2=50, stride=3, window=40)
    trajectory = 0

    def feed(td):
        nonlocal trajectory
        for i in range(td.shape[0]):
            naive.feed(
                dict(
                    id=int(td["id"][i]),
                    reward=float(td["next", "reward"][i]),
                    key=trajectory,
                )
            )
            if bool(td["next", "done"][i]):
                trajectory += 1

    for i in range(3):
        td = random_batch(70, start=70 * i, gen=gen)
        feed(td)
        rb.extend(td)
    rb.dumps(tmp_path / "bier")
    restored = small("bier", stride=3)
    restored.loads(tmp_path / "bier")
    td = random_batch(90, start=1000, gen=gen)
    feed(td)
    restored.extend(td)
    assert restored.storage.sequential.read_in_order()["id"].tolist() == list(naive.b1)
    assert restored.storage.optimistic.read_in_order()["id"].tolist() == list(naive.b2)


def test_collector_integration():
    env = DummyEnv(num_envs=2)
    check_env_specs(env)
    rb = small("bier")
    collector = Collector(
        env, None, frames_per_batch=40, total_frames=120, replay_buffer=rb
    )
    for _ in collector:
        rb.sample()
    collector.shutdown()
    assert rb.write_count == 120
    # horizons 5 and 6 steps, stride 2: 3 of every 5 rows of env 0, 3 of every 6 of env 1 are kept
    assert len(rb.storage.sequential) == 60 // 5 * 3 + 60 // 6 * 3
    # the same data extended by hand gives the same memories (the reference path)
    env = DummyEnv(num_envs=2)
    env.set_seed(0)
    collector = Collector(env, None, frames_per_batch=40, total_frames=120)
    by_hand = small("bier")
    cer = small("cer")
    for data in collector:
        by_hand.extend(data.clone())
        cer.extend(data.clone())
        steps = data.shape[-1]
        cer.sampler.set_period(
            steps
        )  # one update per new step: update t holds step t of each env
        for t in range(steps):
            batch = cer.sample()
            for e in range(2):
                assert bool(
                    (batch["next", "observation"] == data["next", "observation"][e, t])
                    .all(-1)
                    .any()
                )
    collector.shutdown()
    assert len(by_hand.storage.sequential) == len(rb.storage.sequential)


class _Q(nn.Module):
    """A tiny Q(s, a) network for the loss smoke tests."""

    def __init__(self):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(OBS + ACT, 16), nn.Tanh(), nn.Linear(16, 1))

    def forward(self, obs, act):
        return self.net(torch.cat([obs, act], -1))


def _qvalue():
    return ValueOperator(_Q(), in_keys=["observation", "action"])


def _sac_loss():
    actor_net = nn.Sequential(
        nn.Linear(OBS, 16), nn.Tanh(), nn.Linear(16, 2 * ACT), NormalParamExtractor()
    )
    actor = ProbabilisticActor(
        TensorDictModule(actor_net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        spec=Bounded(-1.0, 1.0, (ACT,)),
    )

    qvalue = _qvalue()
    value = ValueOperator(
        nn.Sequential(nn.Linear(OBS, 16), nn.Tanh(), nn.Linear(16, 1)),
        in_keys=["observation"],
    )
    loss = SACLoss(
        actor,
        qvalue,
        value_network=value,
        fixed_alpha=True,
        loss_function="l2",
        delay_value=True,
        delay_qvalue=False,
    )
    loss.make_value_estimator(gamma=0.99)
    return loss


def _td3_loss():
    actor = Actor(
        nn.Sequential(nn.Linear(OBS, 16), nn.Tanh(), nn.Linear(16, ACT), nn.Tanh()),
        in_keys=["observation"],
        spec=Bounded(-1.0, 1.0, (ACT,)),
    )

    qvalue = _qvalue()
    loss = TD3Loss(actor, qvalue, action_spec=Bounded(-1.0, 1.0, (ACT,)))
    loss.make_value_estimator(gamma=0.99)
    return loss


@pytest.mark.parametrize("make_loss", [_sac_loss, _td3_loss], ids=["sac", "td3"])
@pytest.mark.parametrize("kind", REPLAY_BUFFER_KINDS)
def test_loss_updates(kind, make_loss):
    torch.manual_seed(0)
    rb = small(kind)
    rb.extend(random_batch(200))
    loss = make_loss()
    opt = torch.optim.Adam(loss.parameters(), lr=1e-3)
    target_update = SoftUpdate(loss, tau=0.005)
    before = [p.detach().clone() for p in loss.parameters()]
    for _ in range(3):
        batch = rb.sample()
        out = loss(batch)
        total = sum(v for k, v in out.items() if k.startswith("loss_"))
        assert torch.isfinite(total)
        opt.zero_grad()
        total.backward()
        opt.step()
        target_update.step()
        if kind == "per":
            batch["td_error"] = torch.rand(batch.shape[0])
            rb.update_tensordict_priority(batch)
    assert any(
        not torch.equal(a, b) for a, b in zip(before, loss.parameters(), strict=True)
    )


def test_bad_input():
    with pytest.raises(ValueError, match="kind"):
        make_replay_buffer("lifo")
    for bad, error in (
        (0, ValueError),
        (-3, ValueError),
        (2.0, TypeError),
        (True, TypeError),
    ):
        for kind in ("uniform", "per", "cer", "bier", "b2"):
            # named as passed: not the storage's sequential_capacity
            with pytest.raises(error, match="^capacity must be an int"):
                make_replay_buffer(kind, capacity=bad)
        with pytest.raises(error, match="batch_size"):
            make_replay_buffer("bier", batch_size=bad)
        with pytest.raises(error, match="capacity"):
            CERReplayBuffer(capacity=bad)
    with pytest.raises(ValueError, match="optimistic_fraction"):
        BIERReplayBuffer(optimistic_fraction=-0.1)
    with pytest.raises(ValueError, match="reward_window"):
        BIERReplayBuffer(reward_window=0)
    with pytest.raises(ValueError, match="alpha"):
        make_replay_buffer("per", alpha=-1.0)
    with pytest.raises(TypeError, match="extra"):
        make_replay_buffer("cer", stride=2)
    for kind in REPLAY_BUFFER_KINDS:
        with pytest.raises(RuntimeError):
            small(kind).sample()


def test_used_buffer_loads_a_checkpoint_and_add(tmp_path):
    gen = torch.Generator().manual_seed(9)
    source = small("bier")
    for i in range(3):
        source.extend(random_batch(60, start=60 * i, gen=gen))
    target = small("bier")
    target.extend(random_batch(60, start=5000, gen=gen))  # used before loading
    source.dumps(tmp_path / "src")
    target.loads(tmp_path / "src")
    more = random_batch(30, start=9000, gen=gen)
    source.extend(more.clone())
    target.extend(more.clone())
    assert torch.equal(
        source.storage.get(slice(None))["id"], target.storage.get(slice(None))["id"]
    )
    # a single transition through rb.add
    rb = small("bier", stride=1)
    for i in range(3):
        index = rb.add(random_batch(1, start=20_000 + i, gen=gen)[0])
        assert index.shape == () and int(rb.storage.get(int(index))["id"]) == 20_000 + i
    assert rb.storage.sequential.read_in_order()["id"].tolist() == [
        20_000,
        20_001,
        20_002,
    ]


def test_collector_with_a_gym_env_flat_output():
    from torchrl.envs import GymEnv

    env = GymEnv(
        "Pendulum-v1"
    )  # unbatched: flat [T] batches, episodes truncated at 200 steps
    env.set_seed(0)
    rb = BIERReplayBuffer(
        sequential_capacity=1000,
        optimistic_capacity=100,
        reward_window=100,
        batch_size=16,
    )
    collector = Collector(
        env, None, frames_per_batch=150, total_frames=450, replay_buffer=rb
    )
    for _ in collector:
        assert rb.sample()["observation"].shape == (16, 3)
    collector.shutdown()
    # trajectories of 200, 200 and 50 steps, one step out of two kept, first step included
    assert len(rb.storage.sequential) == 100 + 100 + 25
    assert 0 < len(rb.storage.optimistic) <= 100


def test_empty_resets_bier_like_a_fresh_buffer():
    gen = torch.Generator().manual_seed(3)
    first, second = random_batch(150, gen=gen), random_batch(150, start=150, gen=gen)
    used = small("bier")
    used.extend(first.clone())
    used.sample()
    used.empty()
    assert (
        len(used) == 0 and len(used.storage.sequential) == 0 and used.write_count == 0
    )
    fresh = small("bier")
    assert torch.equal(used.extend(second.clone()), fresh.extend(second.clone()))
    assert (
        used.storage.optimistic.read_in_order()["id"].tolist()
        == fresh.storage.optimistic.read_in_order()["id"].tolist()
    )
