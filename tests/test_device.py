"""Storage, samplers, buffers, environment and trainer on every available device.

Each test runs on ``"cpu"`` and, where ``torch.cuda.is_available()``, on ``"cuda"`` (the
CUDA cases are skipped elsewhere, never faked). The device runs are compared with a CPU
reference: the samplers draw their indices on the CPU from the buffer's generator, so a
buffer on any device stores and samples the same rows as one on the CPU.
"""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import TensorDictReplayBuffer
from torchrl.envs.utils import check_env_specs

from torchrl_bier.envs import make_uuv_env
from torchrl_bier.envs.geometry import wrap_angle
from torchrl_bier.envs.params import RexROV2Params
from torchrl_bier.envs.rexrov2 import DEFAULT_SUBSTEPS, RexROV2Env, plant_step
from torchrl_bier.replay_buffers import (
    BIERReplayBuffer,
    CERReplayBuffer,
    make_replay_buffer,
)
from torchrl_bier.samplers import BIERSampler
from torchrl_bier.samplers.bier import RECENCY_RULES
from torchrl_bier.storages import BIERStorage
from torchrl_bier.training import Trainer, apply_overrides, get_preset
from torchrl_bier.writers import BIERWriter

CUDA = pytest.mark.skipif(
    not torch.cuda.is_available(), reason="no CUDA device on this machine"
)
DEVICES = [pytest.param("cpu", id="cpu"), pytest.param("cuda", marks=CUDA, id="cuda")]


def _transitions(
    num_envs: int, steps: int, *, seed: int, flags: bool, device="cpu"
) -> TensorDict:
    """A ``[num_envs, steps]`` batch of transitions, with or without done / is_init."""
    g = torch.Generator().manual_seed(seed)
    shape = (num_envs, steps)
    td = TensorDict(
        {
            "observation": torch.randn(*shape, 3, generator=g),
            "action": torch.rand(*shape, 2, generator=g),
            ("next", "observation"): torch.randn(*shape, 3, generator=g),
            ("next", "reward"): torch.randn(*shape, 1, generator=g),
        },
        list(shape),
    )
    if flags:
        done = torch.rand(*shape, 1, generator=g) < 0.1
        td["next", "done"] = done
        td["next", "terminated"] = done.clone()
        td["is_init"] = torch.zeros(*shape, 1, dtype=torch.bool)
        td["is_init"][:, 0] = True
    return td.to(device)


def _assert_same_rows(actual: TensorDict, expected: TensorDict, device) -> None:
    assert actual.device == torch.device(device)
    for key in expected.keys(include_nested=True, leaves_only=True):
        value = actual.get(key)
        assert value.device == torch.device(device), key
        torch.testing.assert_close(value.cpu(), expected.get(key), rtol=0, atol=0)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("flags", [True, False], ids=["done-flags", "no-flags"])
@pytest.mark.parametrize("data_on", ["device", "cpu"])
def test_bier_storage_on_a_device_keeps_the_rows_of_a_cpu_storage(
    device, flags, data_on
):
    def fill(storage_device, data_device):
        storage = BIERStorage(
            sequential_capacity=64,
            optimistic_capacity=16,
            reward_window=10,
            stride=2,
            device=storage_device,
        )
        rb = TensorDictReplayBuffer(storage=storage, writer=BIERWriter())
        # three batches: the first allocates, the next two take the in-place path,
        # the third wraps both rings
        index = [
            rb.extend(_transitions(2, 20, seed=s, flags=flags, device=data_device))
            for s in range(3)
        ]
        return storage, index

    ref, ref_index = fill("cpu", "cpu")
    storage, index = fill(device, device if data_on == "device" else "cpu")
    for got, want in zip(index, ref_index, strict=True):
        assert got.device == torch.device("cpu")
        assert torch.equal(got, want)
    assert (len(storage.sequential), len(storage.optimistic)) == (
        len(ref.sequential),
        len(ref.optimistic),
    )
    assert storage.admission.cursors == ref.admission.cursors
    _assert_same_rows(storage[:], ref[:], device)
    _assert_same_rows(
        storage.sequential.read_in_order(), ref.sequential.read_in_order(), device
    )
    _assert_same_rows(
        storage.optimistic.read_in_order(), ref.optimistic.read_in_order(), device
    )
    for got, want in zip(
        storage.trajectory_links(), ref.trajectory_links(), strict=True
    ):
        assert torch.equal(got, want)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("recency", RECENCY_RULES)
def test_bier_buffer_on_a_device_samples_the_rows_of_a_cpu_buffer(device, recency):
    def batches(buffer_device):
        rb = BIERReplayBuffer(
            sequential_capacity=200,
            optimistic_capacity=40,
            reward_window=20,
            batch_size=32,
            recency=recency,
            exponential_half_life=50.0,
            sequence_window=100,
            slice_window=100,
            ere_c_min=10,
            generator=torch.Generator().manual_seed(3),
            device=buffer_device,
        )
        assert isinstance(rb.sampler, BIERSampler)
        cap1 = rb.storage.sequential_capacity
        out = []
        for s in range(3):
            rb.extend(_transitions(4, 30, seed=s, flags=True, device=buffer_device))
            for _ in range(2):
                batch = rb.sample()
                assert batch.batch_size == torch.Size([32])
                # each row is the stored row its index names; "memory" tells which memory
                index = batch["index"].cpu()
                assert torch.equal(batch["memory"].cpu(), (index >= cap1).long())
                stored = rb.storage[index.to(buffer_device)]
                _assert_same_rows(
                    stored, batch.exclude("index", "memory").cpu(), buffer_device
                )
                out.append(batch)
        return out

    ref = batches("cpu")
    for batch, want in zip(batches(device), ref, strict=True):
        _assert_same_rows(batch, want, device)


@pytest.mark.parametrize("device", DEVICES)
def test_cer_buffer_on_a_device_forces_the_new_steps_as_on_the_cpu(device):
    def batches(buffer_device):
        rb = CERReplayBuffer(
            capacity=100,
            batch_size=8,
            generator=torch.Generator().manual_seed(5),
            device=buffer_device,
        )
        out = []
        for s in range(3):
            data = _transitions(2, 30, seed=s, flags=True, device=buffer_device)
            index = rb.extend(data)  # on the data's device (TorchRL's writer)
            rb.sampler.set_period(30)
            out.append((index, [rb.sample() for _ in range(30)]))
        return out

    ref = batches("cpu")
    for (index, got), (ref_index, want) in zip(batches(device), ref, strict=True):
        assert torch.equal(index.cpu(), ref_index)
        for t, (batch, expected) in enumerate(zip(got, want, strict=True)):
            _assert_same_rows(batch, expected, device)
            # update t holds step t of both environments (Combined Experience Replay)
            assert set(ref_index[:, t].tolist()) <= set(batch["index"].cpu().tolist())


@pytest.mark.parametrize("device", DEVICES)
def test_per_buffer_on_a_device_takes_priorities_from_the_device(device):
    rb = make_replay_buffer(
        "per",
        capacity=64,
        batch_size=16,
        generator=torch.Generator().manual_seed(0),
        device=device,
    )
    rb.extend(_transitions(2, 20, seed=0, flags=True, device=device))
    batch = rb.sample()
    assert batch.device == torch.device(device)
    # one row gets all the priority: the next batches draw nothing else
    favourite = int(batch["index"][0])
    td_error = torch.full((16,), 1e-6, device=device)
    td_error[batch["index"] == favourite] = 1e6
    batch.set("td_error", td_error)
    rb.update_tensordict_priority(batch)
    drawn = torch.cat([rb.sample()["index"].cpu() for _ in range(4)])
    assert (drawn == favourite).float().mean() > 0.9


@pytest.mark.parametrize("device", DEVICES)
def test_rexrov2_env_on_a_device_is_the_plant_step_of_the_pure_functions(device):
    # kernel="tensor": the CPU case runs the batched kernel a CUDA env runs
    env = RexROV2Env(
        num_envs=3,
        scenario="s2",
        seed=4,
        dtype=torch.float64,
        device=device,
        kernel="tensor",
    )
    check_env_specs(env)
    td = env.reset()
    for value in td.values(include_nested=True, leaves_only=True):
        assert value.device == torch.device(device)
    params = RexROV2Params().tensors(dtype=torch.float64)
    eta, nu = td["eta"].cpu(), td["nu"].cpu()
    om, cur = torch.zeros(3, 6, dtype=torch.float64), td["current_ned"].cpu()
    g = torch.Generator().manual_seed(1)
    for _ in range(5):
        action = torch.randn(3, 6, generator=g, dtype=torch.float64) * 1000
        td = env.step(td.set("action", action.to(device)))["next"]
        eta, nu, om, wrench = plant_step(
            eta,
            nu,
            om,
            action,
            cur,
            params,
            dt=0.05,
            substeps=DEFAULT_SUBSTEPS,
            time_constant=0.05,
        )
        assert td["applied_wrench"].device == torch.device(device)
        torch.testing.assert_close(td["applied_wrench"].cpu(), wrench)
    torch.testing.assert_close(td["nu"].cpu(), nu)
    torch.testing.assert_close(
        td["eta"].cpu(), torch.cat([eta[:, :3], wrap_angle(eta[:, 3:])], -1)
    )


@pytest.mark.parametrize("device", DEVICES)
def test_uuv_env_with_the_pid_rolls_out_on_a_device_and_reproduces_its_seed(device):
    def rollout():
        env = make_uuv_env("s6", num_envs=4, seed=7, device=device)
        torch.manual_seed(0)  # rand_action draws from the global generator
        return env.rollout(12)

    a, b = rollout(), rollout()
    assert a.batch_size == torch.Size([4, 12])
    for key, value in a.items(include_nested=True, leaves_only=True):
        assert value.device == torch.device(device), key
        assert torch.equal(value, b.get(key)), key
        if value.is_floating_point():
            assert bool(torch.isfinite(value).all()), key


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("kind", ["bier", "cer", "per"])
def test_short_uuv_training_on_a_device(tmp_path, device, kind):
    cfg = apply_overrides(
        get_preset("uuv-quick"),
        [
            f"log_dir={tmp_path}",
            f"device={device}",
            f"buffer.kind={kind}",
            "num_envs=4",
            "total_frames=240",
            "frames_per_batch=80",
            "init_random_frames=80",
            "utd_ratio=0.25",
            "agent.num_cells=32,32",
            "agent.batch_size=32",
            "buffer.capacity=2000",
            "buffer.optimistic_capacity=200",
            "buffer.reward_window=100",
            "progress=false",
            # PER's weights take TorchRL's stock loss, which has no actor prior
            *(["agent.action_prior=0.0"] if kind == "per" else []),
        ],
    )
    trainer = Trainer(cfg)
    summary = trainer.train()
    assert summary["frames"] == 240
    assert summary["updates"] == int(0.25 * (240 - 80))
    for p in trainer.agent.loss_module.parameters():
        assert p.device.type == torch.device(device).type
        assert bool(torch.isfinite(p).all())
