"""BIERReplayBuffer / CERReplayBuffer take every keyword of TorchRL's buffer constructors.

Each keyword of ``TensorDictReplayBuffer.__init__`` and ``ReplayBuffer.__init__`` is in
``TORCHRL_KEYWORDS`` (a new TorchRL keyword fails the first test), the passed ones reach
TorchRL, the refused ones say which keyword and why, and each one the buffers keep does
what TorchRL's own buffer does with it, with BIER's and CER's rules intact.
"""

import inspect
import pickle
import time
import warnings

import pytest
import torch
from torchrl.data import LazyTensorStorage, ReplayBuffer, TensorDictReplayBuffer
from torchrl.data.replay_buffers.checkpointers import (
    FlatStorageCheckpointer,
    H5StorageCheckpointer,
    NestedStorageCheckpointer,
    TensorStorageCheckpointer,
)
from torchrl.data.replay_buffers.sample_units import Sequence, Transition
from torchrl.envs import Compose, RewardScaling, Transform

from tests.test_replay_buffers import random_batch
from torchrl_bier.replay_buffers import (
    REPLAY_BUFFER_KINDS,
    TORCHRL_KEYWORDS,
    BIERReplayBuffer,
    CERReplayBuffer,
    make_replay_buffer,
)
from torchrl_bier.storages.defaults import BIERSettings

CLASSES = {"bier": BIERReplayBuffer, "cer": CERReplayBuffer}


def build(kind: str, **kwargs):
    if kind == "bier":
        kwargs.setdefault("sequential_capacity", 300)
        kwargs.setdefault("optimistic_capacity", 40)
        kwargs.setdefault("reward_window", 30)
    else:
        kwargs.setdefault("capacity", 300)
    kwargs.setdefault("batch_size", 16)
    return CLASSES[kind](**kwargs)


def torchrl_keywords() -> set[str]:
    names = set()
    for init in (TensorDictReplayBuffer.__init__, ReplayBuffer.__init__):
        for name, param in inspect.signature(init).parameters.items():
            if name != "self" and param.kind is not inspect.Parameter.VAR_KEYWORD:
                names.add(name)
    return names


def test_every_torchrl_keyword_is_handled():
    """Fails when TorchRL adds (or drops) a constructor keyword: decide how the buffers
    treat it, in TORCHRL_KEYWORDS and in replay_buffers._Layout.torchrl_kwargs."""
    assert torchrl_keywords() == set(TORCHRL_KEYWORDS)
    assert set(TORCHRL_KEYWORDS.values()) == {"built", "own", "checked", "passed"}
    assert not set(TORCHRL_KEYWORDS) & set(BIERSettings.__dataclass_fields__)


PASSED_VALUES = {
    "collate_fn": lambda x: x,
    "pin_memory": True,
    "transform": Compose(),
    "transform_factory": Compose,
    "priority_key": "my_priority",
    "shared": False,
    "delayed_init": True,
    "transport": "direct",
    "transport_options": None,
    "dim_extend": 0,
    "sample_unit": Transition(),
    "consume_after_n_samples": None,
    "checkpointer": TensorStorageCheckpointer(),
}


@pytest.mark.parametrize("kind", CLASSES)
def test_passed_keywords_reach_torchrl(kind, monkeypatch):
    seen = {}
    original = TensorDictReplayBuffer.__init__

    def spy(self, **kwargs):
        seen.update(kwargs)
        original(self, **kwargs)

    monkeypatch.setattr(TensorDictReplayBuffer, "__init__", spy)
    passed = {k for k, how in TORCHRL_KEYWORDS.items() if how in ("passed", "checked")}
    # the metaclass consumes these two before __init__ (checked in the next test)
    passed -= {"service_backend", "service_backend_options"}
    assert passed <= set(PASSED_VALUES)
    for key in sorted(passed):
        value = PASSED_VALUES[key]
        seen.clear()
        build(kind, **{key: value})
        assert key in seen and seen[key] is value, key
    # the class's own: a generator and a batch size reach TorchRL as given
    gen = torch.Generator()
    seen.clear()
    build(kind, generator=gen, batch_size=7, compilable=True)
    assert seen["generator"] is gen and seen["batch_size"] == 7 and seen["compilable"]
    assert "prefetch" not in seen or seen["prefetch"] is None


@pytest.mark.parametrize("kind", CLASSES)
def test_service_backend_direct_is_the_class(kind):
    rb = build(kind, service_backend="direct", transport="direct")
    assert type(rb) is CLASSES[kind]
    with pytest.raises(ValueError, match="service_backend_options"):
        build(kind, service_backend_options={"remote_config": {}})


@pytest.mark.parametrize("kind", CLASSES)
@pytest.mark.parametrize("key", ["storage", "sampler", "writer"])
def test_storage_sampler_writer_are_refused(kind, key):
    with pytest.raises(TypeError, match=f"builds its own {key}.*no {key}="):
        build(kind, **{key: object()})
    if kind == "cer":
        with pytest.raises(TypeError, match=f"no {key}="):
            make_replay_buffer("uniform", **{key: object()})


@pytest.mark.parametrize("kind", CLASSES)
@pytest.mark.parametrize(
    "key, value, why",
    [
        ("dim_extend", 1, "swap its time steps and environments"),
        ("sample_unit", Sequence(length=2), "rows next to it in the storage"),
        ("consume_after_n_samples", 1, "RandomSampler or ConsumingSampler"),
        ("checkpointer", FlatStorageCheckpointer(), "as the next row's"),
        ("checkpointer", NestedStorageCheckpointer(), "as the next row's"),
        ("checkpointer", H5StorageCheckpointer(), "as the next row's"),
        ("checkpointer", FlatStorageCheckpointer, "as the next row's"),  # a factory
    ],
)
def test_values_that_break_the_buffer_are_refused(kind, key, value, why):
    with pytest.raises(ValueError, match=f"{key}=") as err:
        build(kind, **{key: value})
    assert why in str(err.value)


def test_a_refused_checkpointer_would_have_changed_the_rows(tmp_path):
    """Why FlatStorageCheckpointer is refused: on the same pieces, its round trip differs."""
    from torchrl_bier.samplers import CombinedSampler
    from torchrl_bier.writers import FlatteningWriter

    def stock():
        return TensorDictReplayBuffer(
            storage=LazyTensorStorage(300),
            sampler=CombinedSampler(),
            writer=FlatteningWriter(),
            checkpointer=FlatStorageCheckpointer(),
        )

    rb = stock()
    rb.extend(random_batch(100).reshape(2, 50))  # two environments, as a collector
    rb.dumps(tmp_path / "flat")
    other = stock()
    other.loads(tmp_path / "flat")
    assert not torch.equal(
        rb.storage[:]["next", "observation"], other.storage[:]["next", "observation"]
    )


def test_unknown_keywords_list_bier_settings_and_torchrl_keywords():
    with pytest.raises(TypeError, match="unexpected keyword") as err:
        BIERReplayBuffer(sequence_lenght=3)
    message = str(err.value)
    assert "sequence_length" in message and "pin_memory" in message
    assert "'prefetch'" in message and "sequence_lenght" in message
    with pytest.raises(TypeError, match="belong to BIERReplayBuffer"):
        CERReplayBuffer(stride=2)
    with pytest.raises(TypeError, match="prefetch must be an int"):
        BIERReplayBuffer(prefetch=True)
    with pytest.raises(ValueError, match="prefetch must be an integer >= 0"):
        CERReplayBuffer(prefetch=-1)
    with pytest.raises(ValueError, match="batch_size=None"):
        BIERReplayBuffer(prefetch=2, batch_size=None)
    # a keyword the kind does not take is a TypeError, as Python raises for one
    with pytest.raises(TypeError, match="extra arguments"):
        make_replay_buffer("per", stride=2)
    with pytest.raises(
        TypeError, match=r"make_replay_buffer\('cer'\).*extra arguments"
    ):
        make_replay_buffer("cer", stride=2)


def test_bier_settings_overrides_still_work():
    rb = BIERReplayBuffer(
        recency="ere", sequence_length=4, stride=3, prefetch=1, pin_memory=False
    )
    assert rb.settings.recency == "ere" and rb.sampler.recency == "ere"
    assert rb.storage.stride == 3 and rb.prefetch == 1


# --------------------------------------------------------------------- prefetch
def _schedule(rb, gen, periods=4):
    """A trainer's schedule: extend, announce the period, sample it; plus add and a
    sample of another size. Returns the sampled ids."""
    out = []
    for p in range(periods):
        data = random_batch(60, start=60 * p, gen=gen)
        rb.extend(
            data if p != 2 or isinstance(rb, BIERReplayBuffer) else data.reshape(3, 20)
        )
        rb.sampler.set_period(7)
        out += [rb.sample()["id"] for _ in range(7)]
        if p == 1:
            rb.add(random_batch(1, start=10_000, gen=gen)[0])
            out.append(rb.sample(5)["id"])
    return torch.cat(out)


@pytest.mark.parametrize("kind", CLASSES)
@pytest.mark.parametrize("prefetch", [1, 3])
def test_prefetch_returns_the_batches_of_no_prefetch(kind, prefetch):
    def run(prefetch):
        rb = build(kind, prefetch=prefetch, generator=torch.Generator().manual_seed(2))
        ids = _schedule(rb, torch.Generator().manual_seed(3))
        rb.shutdown()
        return ids

    assert torch.equal(run(prefetch), run(None))


def test_prefetch_keeps_cers_promise():
    """Every new step reaches one of the K batches after its extend, with prefetch."""
    rb = CERReplayBuffer(capacity=10_000, batch_size=4, prefetch=2)
    rb.extend(random_batch(2000, start=-5000))
    for p in range(3):
        # 2 envs x 100 steps over 50 samples: each batch is 2 steps x 2 envs, all forced
        data = random_batch(200, start=200 * p).reshape(2, 100)
        time.sleep(0.1)  # the batches drawn ahead are ready (stale, unless dropped)
        rb.extend(data)
        rb.sampler.set_period(50)
        seen = torch.cat([rb.sample()["id"] for _ in range(50)])
        assert set(data["id"].reshape(-1).tolist()) <= set(seen.tolist())
    rb.shutdown()


@pytest.mark.parametrize("kind", CLASSES)
@pytest.mark.parametrize("how", ["state_dict", "dumps", "pickle"])
def test_prefetch_checkpoint_round_trip(kind, how, tmp_path):
    """A checkpoint of a buffer with batches drawn ahead restores the next samples; the
    buffer itself goes on with the batches it would have drawn without prefetch."""
    gen = torch.Generator().manual_seed(4)
    rb = build(kind, prefetch=2, generator=torch.Generator().manual_seed(5))
    plain = build(kind, generator=torch.Generator().manual_seed(5))
    for i in range(3):
        data = random_batch(50, start=50 * i, gen=gen)
        rb.extend(data.clone())
        plain.extend(data.clone())
        for _ in range(4):
            assert torch.equal(rb.sample()["id"], plain.sample()["id"])
    if how == "pickle":
        other = pickle.loads(pickle.dumps(rb))
        assert other.prefetch == 2
    else:
        other = build(kind, prefetch=2)
        if how == "state_dict":
            other.load_state_dict(rb.state_dict())
        else:
            rb.dumps(tmp_path / "rb")
            other.loads(tmp_path / "rb")
    for _ in range(3):
        expected = plain.sample()["id"]
        assert torch.equal(rb.sample()["id"], expected)
        assert torch.equal(other.sample()["id"], expected)
    more = random_batch(40, start=5000, gen=gen)
    for buffer in (rb, other, plain):
        buffer.extend(more.clone())
    expected = plain.sample()["id"]
    assert torch.equal(rb.sample()["id"], expected)
    assert torch.equal(other.sample()["id"], expected)
    rb.shutdown()
    other.shutdown()


def test_prefetch_after_empty_draws_from_the_new_rows():
    rb = build("bier", prefetch=2)
    rb.extend(random_batch(100))
    rb.sample()
    rb.empty()
    rb.extend(random_batch(100, start=1000))
    assert bool((rb.sample()["id"] >= 1000).all())
    rb.shutdown()


def _write_from_another_process(rb):
    rb.extend(random_batch(20, start=500))  # forwarded to the owner


def test_prefetch_in_the_owner_of_a_shared_buffer():
    """A write forwarded from another process drops the owner's batches drawn ahead too."""
    import multiprocessing

    rb = CERReplayBuffer(capacity=1000, batch_size=4, prefetch=2).share()
    try:
        rb.extend(random_batch(10))
        rb.sample()  # two batches are being drawn ahead from the first 10 rows
        proc = multiprocessing.get_context("fork").Process(
            target=_write_from_another_process, args=(rb,)
        )
        proc.start()
        proc.join(60)
        assert proc.exitcode == 0 and len(rb) == 30
        rb.sampler.set_period(20)
        first = rb.sample()["id"]
        assert 500 in first.tolist()  # not a batch drawn before the write
        seen = torch.cat([first] + [rb.sample()["id"] for _ in range(19)])
        assert set(range(500, 520)) <= set(seen.tolist())
    finally:
        rb.share(False)
        rb.shutdown()


# ------------------------------------------------------------ the other keywords
class _NegateRewardOnWrite(Transform):
    """An inverse transform on the reward: what extend stores is the negated reward."""

    def __init__(self):
        super().__init__(
            in_keys=[],
            out_keys=[],
            in_keys_inv=[("next", "reward")],
            out_keys_inv=[("next", "reward")],
        )

    def _inv_apply_transform(self, reward):
        return -reward


def test_transform_sample_side_leaves_bier_admission_on_the_stored_reward():
    data = random_batch(120, gen=torch.Generator().manual_seed(6))
    plain = build("bier")
    scaled = build(
        "bier", transform=RewardScaling(0.0, 10.0, in_keys=[("next", "reward")])
    )
    assert torch.equal(plain.extend(data.clone()), scaled.extend(data.clone()))
    batch = scaled.sample()
    stored = scaled.storage.get(batch["index"])
    assert torch.allclose(batch["next", "reward"], 10 * stored["next", "reward"])
    assert "memory" in batch.keys()


def test_transform_inverse_is_what_bier_admits():
    data = random_batch(120, gen=torch.Generator().manual_seed(7))
    negated = data.clone()
    negated["next", "reward"] = -negated["next", "reward"]
    reference = build("bier")
    rb = build("bier", transform=_NegateRewardOnWrite())
    assert torch.equal(rb.extend(data.clone()), reference.extend(negated))
    assert torch.equal(
        rb.storage.optimistic.read_in_order()["next", "reward"],
        reference.storage.optimistic.read_in_order()["next", "reward"],
    )


@pytest.mark.parametrize("kind", CLASSES)
def test_transform_factory_and_delayed_init(kind):
    gen = torch.Generator().manual_seed(8)
    data = random_batch(80, gen=gen)
    eager = build(kind, generator=torch.Generator().manual_seed(1))
    lazy = build(kind, delayed_init=True, generator=torch.Generator().manual_seed(1))
    made = build(
        kind, transform_factory=Compose, generator=torch.Generator().manual_seed(1)
    )
    assert not lazy.initialized and not made.initialized
    assert "storage=None" in repr(lazy)
    for rb in (eager, lazy, made):
        rb.extend(data.clone())
    assert lazy.initialized and made.initialized
    expected = eager.sample()["id"]
    assert torch.equal(lazy.sample()["id"], expected)
    assert torch.equal(made.sample()["id"], expected)


@pytest.mark.parametrize("kind", CLASSES)
def test_collate_fn_applies_to_samples(kind):
    calls = []

    def collate(batch):
        calls.append(batch.shape)
        return batch

    rb = build(kind, collate_fn=collate)
    rb.extend(random_batch(50))
    assert rb.sample().shape == (16,) and calls == [torch.Size([16])]


@pytest.mark.parametrize("kind", CLASSES)
def test_pin_memory_does_what_torchrl_does(kind):
    stock = TensorDictReplayBuffer(
        storage=LazyTensorStorage(100), pin_memory=True, batch_size=4
    )
    stock.extend(random_batch(20))
    rb = build(kind, pin_memory=True)
    rb.extend(random_batch(50))
    try:
        expected = stock.sample()["observation"].is_pinned()
    except RuntimeError as err:  # no accelerator: TorchRL's pin_memory raises
        with pytest.raises(type(err)):
            rb.sample()
    else:
        assert expected and rb.sample()["observation"].is_pinned()


@pytest.mark.parametrize("kind", CLASSES)
def test_compilable_reaches_storage_and_writer(kind):
    gen = torch.Generator().manual_seed(9)
    data = random_batch(90, gen=gen)
    plain = build(kind, generator=torch.Generator().manual_seed(2))
    rb = build(kind, compilable=True, generator=torch.Generator().manual_seed(2))
    assert rb.storage._compilable and rb.writer._compilable
    assert torch.equal(rb.extend(data.clone()), plain.extend(data.clone()))
    assert len(rb) == len(plain) and rb.write_count == plain.write_count
    assert torch.equal(rb.sample()["id"], plain.sample()["id"])


@pytest.mark.parametrize("kind", CLASSES)
def test_shared_in_one_process_changes_nothing(kind):
    gen = torch.Generator().manual_seed(10)
    data = random_batch(90, gen=gen)
    plain = build(kind, generator=torch.Generator().manual_seed(3))
    rb = build(kind, shared=True, generator=torch.Generator().manual_seed(3))
    try:
        assert rb.shared and rb.is_owner
        assert torch.equal(rb.extend(data.clone()), plain.extend(data.clone()))
        assert torch.equal(rb.sample()["id"], plain.sample()["id"])
    finally:
        rb.share(False)


@pytest.mark.parametrize("kind", CLASSES)
def test_priority_key_is_kept_and_unused(kind):
    data = random_batch(60)
    data["my_priority"] = torch.rand(60)
    rb = build(kind, priority_key="my_priority")
    plain = build(kind)
    assert rb.priority_key == "my_priority"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        index = rb.extend(data.clone())
    assert any("not prioritized" in str(w.message) for w in caught)  # TorchRL's
    assert torch.equal(index, plain.extend(data.clone()))


@pytest.mark.parametrize("kind", CLASSES)
@pytest.mark.parametrize(
    "checkpointer", [TensorStorageCheckpointer(), TensorStorageCheckpointer]
)
def test_checkpointer_that_saves_rows_as_they_are(kind, checkpointer, tmp_path):
    gen = torch.Generator().manual_seed(11)
    rb = build(
        kind, checkpointer=checkpointer, generator=torch.Generator().manual_seed(4)
    )
    for i in range(3):
        rb.extend(random_batch(70, start=70 * i, gen=gen))
        rb.sample()
    rb.dumps(tmp_path / "rb")
    other = build(kind, checkpointer=checkpointer)
    other.loads(tmp_path / "rb")
    assert isinstance(other.storage.checkpointer, TensorStorageCheckpointer)
    for _ in range(3):
        assert torch.equal(rb.sample()["id"], other.sample()["id"])


@pytest.mark.parametrize("kind", CLASSES)
def test_batch_size_none_and_neutral_values(kind):
    rb = build(kind, batch_size=None, dim_extend=0, sample_unit=Transition())
    rb.extend(random_batch(40))
    with pytest.raises(RuntimeError, match="batch_size not specified"):
        rb.sample()
    assert rb.sample(6).shape == (6,)


@pytest.mark.parametrize("kind", REPLAY_BUFFER_KINDS)
def test_make_replay_buffer_passes_torchrl_keywords(kind):
    calls = []
    rb = make_replay_buffer(
        kind,
        capacity=300,
        batch_size=8,
        prefetch=1,
        collate_fn=lambda b: calls.append(1) or b,
    )
    rb.extend(random_batch(60))
    assert rb.sample().shape == (8,) and calls
    rb.shutdown()
