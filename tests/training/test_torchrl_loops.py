"""BIER and CER in the training loops of TorchRL's SAC and TD3 example scripts.

Each test builds what ``sota-implementations/sac`` and ``.../td3`` build (a Gymnasium
MuJoCo env with the examples' transforms, a ``Collector`` driven by the policy, the loss
with its value estimator, ``SoftUpdate``, one Adam per loss term, the buffer with the
examples' keywords ``pin_memory=False, prefetch=3``) and runs a few hundred updates on
InvertedPendulum-v5 with small networks, then checks what a user of the buffer relies on:
finite losses, the buffer holding what its rules keep of the collected frames, batches
carrying the loss's keys, trained parameters and moved target networks.
"""

import pytest
import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.envs import (
    Compose,
    DoubleToFloat,
    GymEnv,
    InitTracker,
    RewardSum,
    StepCounter,
    TransformedEnv,
)
from torchrl.modules import (
    MLP,
    AdditiveGaussianModule,
    ProbabilisticActor,
    TanhModule,
    TanhNormal,
    ValueOperator,
)
from torchrl.objectives import SACLoss, SoftUpdate, TD3Loss

from tests.storages.naive_bier import NaiveBIER
from torchrl_bier.replay_buffers import BIERReplayBuffer, CERReplayBuffer

FRAMES, PER_BATCH, RANDOM_FRAMES, UPDATES_PER_BATCH, BATCH = 800, 100, 200, 40, 64
# the batches from the one that completes RANDOM_FRAMES on are followed by updates: 280
UPDATES = (FRAMES - RANDOM_FRAMES + PER_BATCH) // PER_BATCH * UPDATES_PER_BATCH
CELLS = [32, 32]


def make_env(seed: int = 0):
    env = TransformedEnv(
        GymEnv("InvertedPendulum-v5"),
        Compose(InitTracker(), StepCounter(), DoubleToFloat(), RewardSum()),
    )
    env.set_seed(seed)
    return env


def make_buffer(kind: str):
    # the examples' TensorDictReplayBuffer(pin_memory=False, prefetch=3, batch_size=...)
    common = dict(
        batch_size=BATCH,
        pin_memory=False,
        prefetch=3,
        generator=torch.Generator().manual_seed(0),
    )
    if kind == "bier":
        return BIERReplayBuffer(
            sequential_capacity=10_000,
            optimistic_capacity=300,
            reward_window=200,
            **common,
        )
    return CERReplayBuffer(capacity=10_000, **common)


def sac_modules(env):
    spec = env.action_spec_unbatched
    n_obs, n_act = env.observation_spec["observation"].shape[-1], spec.shape[-1]
    actor = ProbabilisticActor(
        TensorDictModule(
            torch.nn.Sequential(
                MLP(in_features=n_obs, out_features=2 * n_act, num_cells=CELLS),
                NormalParamExtractor(),
            ),
            in_keys=["observation"],
            out_keys=["loc", "scale"],
        ),
        in_keys=["loc", "scale"],
        spec=spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": spec.space.low, "high": spec.space.high},
        return_log_prob=False,
    )
    qvalue = ValueOperator(
        MLP(in_features=n_obs + n_act, out_features=1, num_cells=CELLS),
        in_keys=["action", "observation"],
    )
    return actor, qvalue


def td3_modules(env):
    spec = env.action_spec_unbatched
    n_obs, n_act = env.observation_spec["observation"].shape[-1], spec.shape[-1]
    actor = TensorDictSequential(
        TensorDictModule(
            MLP(in_features=n_obs, out_features=n_act, num_cells=CELLS),
            in_keys=["observation"],
            out_keys=["param"],
        ),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=spec),
    )
    qvalue = ValueOperator(
        MLP(in_features=n_obs + n_act, out_features=1, num_cells=CELLS),
        in_keys=["action", "observation"],
    )
    exploration = TensorDictSequential(
        actor,
        AdditiveGaussianModule(
            spec=spec, sigma_init=1.0, sigma_end=1.0, mean=0.0, std=0.1
        ),
    )
    return actor, qvalue, exploration


def expected_memories(rb, frames):
    """What BIER's rules keep of the collected frames (the naive reference)."""
    naive = NaiveBIER(cap1=10_000, cap2=300, stride=2, window=200)
    rewards = torch.cat([f["next", "reward"].reshape(-1) for f in frames])
    keys = torch.cat([f["collector", "traj_ids"].reshape(-1) for f in frames])
    for i, (reward, key) in enumerate(
        zip(rewards.tolist(), keys.tolist(), strict=True)
    ):
        naive.feed({"id": i, "reward": reward, "key": key})
    observations = torch.cat([f["observation"] for f in frames])
    return observations[list(naive.b1)], observations[list(naive.b2)]


def check_buffer(kind, rb, frames, batches_after_extend):
    collected = sum(f.numel() for f in frames)
    assert collected == FRAMES and rb.write_count == FRAMES
    if kind == "cer":
        assert len(rb) == FRAMES
        # CER: the batch right after each extend holds that extend's first step
        trained = frames[len(frames) - len(batches_after_extend) :]
        for data, batch in zip(trained, batches_after_extend, strict=True):
            first = data["observation"][0]
            assert bool((batch["observation"] == first).all(-1).any())
    else:
        b1, b2 = expected_memories(rb, frames)
        assert torch.equal(rb.storage.sequential.read_in_order()["observation"], b1)
        assert torch.equal(rb.storage.optimistic.read_in_order()["observation"], b2)
        assert len(rb) == len(b1) + len(b2)
        assert set(batches_after_extend[-1]["memory"].tolist()) == {0, 1}


def train(collector, rb, update):
    """The examples' loop: extend with each collected batch, then the updates."""
    frames, after_extend, losses = [], [], []
    for data in collector:
        frames.append(data.clone())
        rb.extend(data.reshape(-1))
        if sum(f.numel() for f in frames) < RANDOM_FRAMES:
            continue
        for u in range(UPDATES_PER_BATCH):
            batch = rb.sample()
            if u == 0:
                after_extend.append(batch.clone())
            losses.append(update(batch))
    collector.shutdown()
    return frames, after_extend, torch.tensor(losses)


def snapshot(params):
    return [p.detach().clone() for p in params.values(True, True)]


def moved(before, params):
    return any(
        not torch.equal(a, b)
        for a, b in zip(before, params.values(True, True), strict=True)
    )


@pytest.mark.parametrize("kind", ["bier", "cer"])
def test_sac_example_loop(kind):
    torch.manual_seed(0)
    env = make_env()
    actor, qvalue = sac_modules(env)
    loss = SACLoss(
        actor_network=actor,
        qvalue_network=qvalue,
        num_qvalue_nets=2,
        loss_function="l2",
        delay_actor=False,
        delay_qvalue=True,
        alpha_init=1.0,
    )
    loss.make_value_estimator(gamma=0.99)
    target_update = SoftUpdate(loss, eps=0.99)
    opt_actor = torch.optim.Adam(loss.actor_network_params.values(True, True), lr=3e-4)
    opt_q = torch.optim.Adam(loss.qvalue_network_params.values(True, True), lr=3e-4)
    opt_alpha = torch.optim.Adam([loss.log_alpha], lr=3e-4)
    rb = make_buffer(kind)
    collector = Collector(
        env,
        actor,
        frames_per_batch=PER_BATCH,
        total_frames=FRAMES,
        init_random_frames=RANDOM_FRAMES,
    )
    actor_before = snapshot(loss.actor_network_params)
    q_before = snapshot(loss.qvalue_network_params)
    target_before = snapshot(loss.target_qvalue_network_params)
    keys = set(loss.in_keys)

    def update(batch):
        assert keys <= set(batch.keys(True, True))
        out = loss(batch)
        terms = ("loss_qvalue", "loss_actor", "loss_alpha")
        optimizers = (opt_q, opt_actor, opt_alpha)
        for opt in optimizers:
            opt.zero_grad()
        sum(out[k] for k in terms).backward()  # each term's gradient reaches its own
        for opt in optimizers:
            opt.step()
        target_update.step()
        return [out[k].item() for k in terms]

    frames, after_extend, losses = train(collector, rb, update)
    rb.shutdown()
    assert losses.shape == (UPDATES, 3)
    assert bool(torch.isfinite(losses).all())
    check_buffer(kind, rb, frames, after_extend)
    assert moved(actor_before, loss.actor_network_params)
    assert moved(q_before, loss.qvalue_network_params)
    assert moved(target_before, loss.target_qvalue_network_params)
    # Polyak: the targets trail the online critic, they are not a copy of it
    assert moved(
        snapshot(loss.qvalue_network_params), loss.target_qvalue_network_params
    )


@pytest.mark.parametrize("kind", ["bier", "cer"])
def test_td3_example_loop(kind):
    torch.manual_seed(0)
    env = make_env()
    actor, qvalue, exploration = td3_modules(env)
    loss = TD3Loss(
        actor_network=actor,
        qvalue_network=qvalue,
        num_qvalue_nets=2,
        loss_function="l2",
        delay_actor=True,
        delay_qvalue=True,
        action_spec=env.action_spec_unbatched,
        policy_noise=0.2,
        noise_clip=0.5,
    )
    loss.make_value_estimator(gamma=0.99)
    target_update = SoftUpdate(loss, eps=0.99)
    opt_actor = torch.optim.Adam(loss.actor_network_params.values(True, True), lr=3e-4)
    opt_q = torch.optim.Adam(loss.qvalue_network_params.values(True, True), lr=3e-4)
    rb = make_buffer(kind)
    collector = Collector(
        env,
        exploration,
        frames_per_batch=PER_BATCH,
        total_frames=FRAMES,
        init_random_frames=RANDOM_FRAMES,
    )
    actor_before = snapshot(loss.actor_network_params)
    q_before = snapshot(loss.qvalue_network_params)
    targets_before = [
        snapshot(loss.target_actor_network_params),
        snapshot(loss.target_qvalue_network_params),
    ]
    keys = set(loss.in_keys)
    step = [0]

    def update(batch):
        assert keys <= set(batch.keys(True, True))
        step[0] += 1
        q_loss, _ = loss.value_loss(batch)
        opt_q.zero_grad()
        q_loss.backward()
        opt_q.step()
        actor_loss = torch.zeros(())
        if step[0] % 2 == 0:  # the example's policy_update_delay
            actor_loss, _ = loss.actor_loss(batch)
            opt_actor.zero_grad()
            actor_loss.backward()
            opt_actor.step()
            target_update.step()
        return [q_loss.item(), actor_loss.item()]

    frames, after_extend, losses = train(collector, rb, update)
    rb.shutdown()
    assert losses.shape == (UPDATES, 2)
    assert bool(torch.isfinite(losses).all())
    check_buffer(kind, rb, frames, after_extend)
    assert moved(actor_before, loss.actor_network_params)
    assert moved(q_before, loss.qvalue_network_params)
    assert moved(targets_before[0], loss.target_actor_network_params)
    assert moved(targets_before[1], loss.target_qvalue_network_params)
