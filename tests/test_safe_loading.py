"""Opening a checkpoint never runs code: weights_only loading, the format marker, and the states
(generators, PER priorities, whole trainers) stored in forms that the safe loader accepts."""

import os
import pickle
import random

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import PrioritizedSampler

from torchrl_bier.replay_buffers import (
    TensorStatePrioritizedSampler,
    make_replay_buffer,
)
from torchrl_bier.training import Trainer, apply_overrides, get_preset
from torchrl_bier.training.checkpoint import (
    CHECKPOINT_FORMAT,
    CheckpointError,
    global_rng_state,
    load_checkpoint,
    save_checkpoint,
    set_global_rng_state,
)


class RunsCode:
    """Unpickling this object writes a file: what a malicious checkpoint would do."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return exec, (f"open({self.marker!r}, 'w').write('code ran')",)


def assert_same(a, b, where="state"):
    """Deep equality of nested dicts / lists / tuples of tensors and plain values."""
    if isinstance(a, torch.Tensor):
        assert (
            isinstance(b, torch.Tensor) and a.dtype == b.dtype and a.shape == b.shape
        ), where
        torch.testing.assert_close(a, b, rtol=0, atol=0, equal_nan=True, msg=where)
    elif isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (where, set(a) ^ set(b))
        for k in a:
            assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    else:
        assert a == b, (where, a, b)


def plain_leaves(obj, where="state"):
    """The key paths of every leaf that is neither a tensor nor a plain Python value."""
    if (
        isinstance(obj, torch.Tensor)
        or obj is None
        or type(obj) in (str, int, float, bool)
    ):
        return []
    if isinstance(obj, dict):
        return [p for k, v in obj.items() for p in plain_leaves(v, f"{where}[{k!r}]")]
    if isinstance(obj, (list, tuple)):
        return [p for i, v in enumerate(obj) for p in plain_leaves(v, f"{where}[{i}]")]
    return [f"{where}: {type(obj).__name__}"]


# ------------------------------------------------------------------------------- untrusted files
def test_a_crafted_pickle_is_refused_and_its_code_does_not_run(tmp_path):
    marker = tmp_path / "code_ran.txt"
    evil = tmp_path / "evil.pt"
    # the worst case: a file with the right marker around an object that runs code when unpickled
    torch.save(
        {
            "format": CHECKPOINT_FORMAT,
            "version": 1,
            "state": {"agent": RunsCode(marker)},
        },
        evil,
    )
    with pytest.raises(
        CheckpointError, match=r"refused to load .*evil\.pt.*builtins\.exec"
    ) as info:
        load_checkpoint(str(evil))
    assert isinstance(info.value.__cause__, pickle.UnpicklingError)
    assert not marker.exists()
    # a raw pickle (not even a torch.save file) is refused the same way
    raw = tmp_path / "raw.pkl"
    with open(raw, "wb") as f:
        pickle.dump({"x": RunsCode(marker)}, f, protocol=2)
    with pytest.raises(CheckpointError, match="not a torchrl-bier checkpoint"):
        load_checkpoint(str(raw))
    assert not marker.exists()
    # the payload is live: the unsafe loader that load_checkpoint used to call runs it
    torch.load(evil, weights_only=False)
    assert marker.read_text() == "code ran"


@pytest.mark.parametrize(
    "content, message",
    [
        (b"", "not a file written by torch.save"),
        (b"hello, this is not a checkpoint", "not a file written by torch.save"),
        (b"PK\x03\x04 a broken zip", "not a file written by torch.save"),
    ],
)
def test_files_that_are_not_checkpoints_give_a_clear_error(tmp_path, content, message):
    path = tmp_path / "f.pt"
    path.write_bytes(content)
    with pytest.raises(CheckpointError, match=message):
        load_checkpoint(str(path))


def test_a_torch_file_without_the_marker_or_of_a_newer_version_is_refused(tmp_path):
    path = tmp_path / "f.pt"
    torch.save(
        {"agent": {"w": torch.ones(2)}}, path
    )  # loads under weights_only, but is not ours
    with pytest.raises(
        CheckpointError, match=r"lacks the marker 'format': 'torchrl-bier-checkpoint'"
    ):
        load_checkpoint(str(path))
    torch.save([1, 2], path)
    with pytest.raises(CheckpointError, match="lacks the marker"):
        load_checkpoint(str(path))
    torch.save({"format": CHECKPOINT_FORMAT, "version": 99, "state": {}}, path)
    with pytest.raises(CheckpointError, match="version 99 is not supported"):
        load_checkpoint(str(path))
    torch.save({"format": CHECKPOINT_FORMAT, "version": 1, "state": [1]}, path)
    with pytest.raises(CheckpointError, match="'state' is not a dict"):
        load_checkpoint(str(path))


def test_the_saved_file_is_marked_and_loads_with_weights_only(tmp_path):
    path = tmp_path / "c.pt"
    save_checkpoint(
        str(path), {"w": torch.arange(4), "n": 3, "s": "x", "t": (1, 2.5, None)}
    )
    raw = torch.load(path, weights_only=True)
    assert raw["format"] == CHECKPOINT_FORMAT and raw["version"] == 1
    assert_same(
        load_checkpoint(str(path)),
        {"w": torch.arange(4), "n": 3, "s": "x", "t": (1, 2.5, None)},
    )


def test_save_refuses_what_the_loader_would_refuse_and_keeps_the_previous_file(
    tmp_path,
):
    path = tmp_path / "c.pt"
    save_checkpoint(str(path), {"v": torch.arange(3)})
    before = path.read_bytes()
    with pytest.raises(
        TypeError,
        match=r"numpy\.ndarray.*state\['extra'\]\['rng'\]\[1\]: numpy\.ndarray",
    ):
        save_checkpoint(
            str(path), {"v": torch.arange(5), "extra": {"rng": np.random.get_state()}}
        )
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["c.pt"]


# ------------------------------------------------------------------------------ generator states
def test_global_generator_states_round_trip_exactly_through_a_checkpoint(tmp_path):
    np.random.seed(123)
    random.seed(5)
    torch.manual_seed(9)
    np.random.randn(
        3
    )  # an odd number of normals: numpy holds a cached Gaussian (has_gauss = 1)
    random.gauss(0.0, 1.0)  # Python's gauss also caches its second value
    state = global_rng_state()
    assert state["numpy"]["has_gauss"] == 1
    assert not plain_leaves(state), plain_leaves(state)
    path = tmp_path / "rng.pt"
    save_checkpoint(str(path), {"rng": state})
    loaded = load_checkpoint(str(path))["rng"]

    def draws():
        return (
            np.random.randn(5).tolist(),
            np.random.rand(4).tolist(),
            np.random.randint(0, 2**31, 3).tolist(),
            [random.random() for _ in range(3)],
            random.gauss(0.0, 1.0),
            torch.rand(3).tolist(),
        )

    expected = draws()
    np.random.seed(0)  # scramble all three
    random.seed(0)
    torch.manual_seed(0)
    set_global_rng_state(loaded)
    assert draws() == expected
    assert isinstance(loaded["python"], tuple) and isinstance(
        loaded["python"][1], tuple
    )


def test_set_global_rng_state_rejects_a_malformed_numpy_key():
    state = global_rng_state()
    state["numpy"]["key"] = state["numpy"]["key"][:10]
    with pytest.raises(ValueError, match="624 values"):
        set_global_rng_state(state)


# ------------------------------------------------------------------------------------ PER state
def _filled_per(capacity=500, seed=0):
    rb = make_replay_buffer(
        "per",
        capacity=capacity,
        batch_size=32,
        generator=torch.Generator().manual_seed(seed),
    )
    rb.extend(
        TensorDict(
            {
                "obs": torch.arange(300.0).unsqueeze(-1),
                ("next", "reward"): torch.randn(300, 1),
            },
            [300],
        )
    )
    g = torch.Generator().manual_seed(1)
    for _ in range(10):
        batch = rb.sample()
        batch["td_error"] = 5 * torch.rand(32, generator=g)
        rb.update_tensordict_priority(batch)
    return rb


def test_stock_per_state_is_refused_by_the_safe_loader(tmp_path):
    """Why TensorStatePrioritizedSampler exists: TorchRL's own state holds the C++ trees."""
    stock = PrioritizedSampler(10, alpha=0.6, beta=0.4)
    stock.update_priority(torch.tensor([1, 2]), torch.tensor([1.0, 2.0]))
    torch.save(stock.state_dict(), tmp_path / "s.pt")
    with pytest.raises(pickle.UnpicklingError, match="SegmentTree"):
        torch.load(tmp_path / "s.pt", weights_only=True)


def test_per_state_is_tensors_only_and_sampling_continues_identically_after_a_round_trip(
    tmp_path,
):
    rb = _filled_per()
    assert isinstance(rb.sampler, TensorStatePrioritizedSampler)
    state = rb.state_dict()
    assert not plain_leaves(state), plain_leaves(state)
    path = tmp_path / "per.pt"
    save_checkpoint(str(path), {"buffer": state, "rng": rb._rng.get_state()})
    loaded = load_checkpoint(str(path))
    other = make_replay_buffer(
        "per", capacity=500, batch_size=32, generator=torch.Generator()
    )
    other.load_state_dict(loaded["buffer"])
    other._rng.set_state(loaded["rng"])
    g1, g2 = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    for _ in range(
        5
    ):  # samples, then the same priority updates on both, then samples again
        (a, ia), (b, ib) = rb.sample(return_info=True), other.sample(return_info=True)
        assert torch.equal(ia["index"], ib["index"]) and torch.equal(a["obs"], b["obs"])
        assert torch.equal(ia["priority_weight"], ib["priority_weight"])
        a["td_error"] = 5 * torch.rand(32, generator=g1)
        b["td_error"] = 5 * torch.rand(32, generator=g2)
        rb.update_tensordict_priority(a)
        other.update_tensordict_priority(b)
    assert_same(rb.sampler.state_dict(), other.sampler.state_dict())
    assert rb.sampler._sum_tree.query(0, 300) == other.sampler._sum_tree.query(0, 300)


def test_per_loads_torchrls_own_layout_and_checks_the_capacity():
    rb = _filled_per()
    stock = PrioritizedSampler.state_dict(
        rb.sampler
    )  # TorchRL's layout, with the tree objects
    fresh = TensorStatePrioritizedSampler(500, alpha=0.6, beta=0.4)
    fresh.load_state_dict(stock)
    assert_same(fresh.state_dict(), rb.sampler.state_dict())
    small = TensorStatePrioritizedSampler(100, alpha=0.6, beta=0.4)
    with pytest.raises(ValueError, match="holds 500 priorities.*max_capacity is 100"):
        small.load_state_dict(rb.sampler.state_dict())


# ------------------------------------------------------------------------------ whole trainers
@pytest.mark.filterwarnings("ignore:No target network updater")
@pytest.mark.parametrize("kind", ["bier", "cer", "uniform", "per"])
def test_a_full_trainer_checkpoint_loads_with_weights_only(kind, tmp_path):
    cfg = apply_overrides(
        get_preset("uuv-quick"),
        [
            "num_envs=2",
            "total_frames=200",
            "frames_per_batch=100",
            "init_random_frames=100",
            "progress=false",
            f"log_dir={tmp_path}",
            f"buffer.kind={kind}",
            "buffer.capacity=2000",
            # PER's weights take TorchRL's stock loss, which has no actor prior
            *(["agent.action_prior=0.0"] if kind == "per" else []),
        ],
    )
    trainer = Trainer(cfg)
    trainer.train()  # ends with trainer.save()
    state = trainer.state_dict()
    assert not plain_leaves(state), plain_leaves(state)[:5]
    path = tmp_path / "roundtrip.pt"
    save_checkpoint(str(path), state)
    assert torch.load(path, weights_only=True)["format"] == CHECKPOINT_FORMAT
    assert_same(load_checkpoint(str(path)), state)
    # the trainer's own checkpoint resumes, and its buffer draws the same next batches
    resumed = Trainer(cfg, resume=True)
    assert (resumed.frames, resumed.updates) == (trainer.frames, trainer.updates)
    for _ in range(3):
        a, b = trainer.buffer.sample(), resumed.buffer.sample()
        assert_same(a.to_dict(), b.to_dict())
