"""Every buffer, storage, sampler and writer prints a complete, balanced repr naming its settings.

The exported classes are read from the modules' ``__all__``: a new class without an entry
in ``EXPECTED`` fails ``test_every_exported_class_is_covered``.
"""

import inspect
import re

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import RewardScaling

import torchrl_bier.replay_buffers as replay_buffers
import torchrl_bier.samplers as samplers
import torchrl_bier.storages as storages
import torchrl_bier.writers as writers
from tests.test_replay_buffers import random_batch
from torchrl_bier.replay_buffers import (
    REPLAY_BUFFER_KINDS,
    BIERReplayBuffer,
    CERReplayBuffer,
    make_replay_buffer,
)
from torchrl_bier.samplers import RECENCY_RULES, BIERSampler, CombinedSampler
from torchrl_bier.samplers.prioritized import TensorStatePrioritizedSampler
from torchrl_bier.storages import (
    BIERDefaults,
    BIERMemory,
    BIERSettings,
    BIERStorage,
)
from torchrl_bier.writers import BIERWriter, FlatteningWriter

MODULES = (storages, samplers, writers, replay_buffers)


def check_repr(text: str, names=()) -> None:
    """Balanced (), [], {} outside quotes, no empty field, every name present."""
    bare = re.sub(r"'[^']*'|\"[^\"]*\"", "''", text)
    pairs, stack = {")": "(", "]": "[", "}": "{"}, []
    for char in bare:
        if char in "([{":
            stack.append(char)
        elif char in pairs:
            assert stack and stack.pop() == pairs[char], (
                f"unbalanced {char!r} in {text}"
            )
    assert not stack, f"unclosed {stack} in {text}"
    for pattern in (r",\s*,", r"\(\s*,", r",\s*\)", r"=\s*,", r"=\s*\)"):
        assert not re.search(pattern, bare), f"empty field ({pattern}) in {text}"
    for name in names:
        assert name in text, f"{name!r} missing from {text}"


def _filled_bier(**kwargs):
    rb = BIERReplayBuffer(
        sequential_capacity=100,
        optimistic_capacity=10,
        reward_window=20,
        batch_size=8,
        **kwargs,
    )
    rb.extend(random_batch(60))
    return rb


def _filled_cer(**kwargs):
    rb = CERReplayBuffer(capacity=100, batch_size=8, **kwargs)
    rb.extend(random_batch(60).reshape(3, 20))
    rb.sample()
    return rb


# class -> [(factory, names its repr must hold)]
EXPECTED = {
    BIERStorage: [
        (
            lambda: BIERStorage(sequential_capacity=10, optimistic_capacity=5),
            [
                "sequential=0/10",
                "optimistic=0/5",
                "stride=2",
                "reward_window=",
                "memories='both'",
                "reward_key=",
                "device=",
            ],
        ),
        (
            lambda: _filled_bier().storage,
            ["sequential=", "optimistic=", "stride=2", "reward_window=20"],
        ),
        (
            lambda: BIERStorage(memories="optimistic", stride=3),
            ["memories='optimistic'", "sequential=0/0", "stride=3"],
        ),
    ],
    BIERMemory: [
        (
            lambda: _filled_bier().storage.sequential,
            ["sequential", "len=", "capacity=100"],
        ),
        (
            lambda: _filled_bier().storage.optimistic,
            ["optimistic", "len=", "capacity=10"],
        ),
    ],
    BIERSampler: [
        (
            lambda: BIERSampler(),
            [
                "recency='sequences'",
                "optimistic_fraction=0.5",
                "sequence_length=16",
                "sequence_weighting='exponential'",
                "exponential_half_life=",
                "shuffle=True",
            ],
        ),
        (
            lambda: BIERSampler(sequence_weighting="window", sequence_window=50),
            ["sequence_weighting='window'", "sequence_window=50"],
        ),
        (
            lambda: BIERSampler(recency="ere"),
            ["recency='ere'", "ere_eta=", "ere_c_min=", "ere_horizon="],
        ),
        (lambda: BIERSampler(recency="exponential"), ["exponential_half_life="]),
        (lambda: BIERSampler(recency="slices"), ["slice_len=8", "slice_window="]),
        (
            lambda: BIERSampler(recency="uniform", shuffle=False),
            ["recency='uniform'", "shuffle=False"],
        ),
    ],
    CombinedSampler: [
        (lambda: CombinedSampler(), ["new_steps=0", "envs=0", "k=0", "period=1"]),
        (lambda: _filled_cer().sampler, ["new_steps=20", "envs=3", "k=1", "period=20"]),
    ],
    TensorStatePrioritizedSampler: [
        (
            lambda: TensorStatePrioritizedSampler(10, alpha=0.6, beta=0.4),
            ["alpha=0.6", "beta=0.4"],
        ),
    ],
    BIERWriter: [
        (lambda: BIERWriter(), ["write_count=0"]),
        (lambda: _filled_bier().writer, ["write_count=60"]),
    ],
    FlatteningWriter: [
        (lambda: _filled_cer().writer, ["cursor=", "full_storage="]),
    ],
    BIERReplayBuffer: [
        (
            lambda: BIERReplayBuffer(),
            [
                "storage=BIERStorage(",
                "sampler=BIERSampler(recency='sequences',",
                "writer=BIERWriter(",
                "batch_size=256",
                "prefetch=0",
                "shared=False",
            ],
        ),
        (
            lambda: _filled_bier(recency="ere", prefetch=2),
            ["recency='ere'", "ere_eta=", "write_count=60", "prefetch=2"],
        ),
        (
            lambda: _filled_bier(
                transform=RewardScaling(0.0, 2.0, in_keys=[("next", "reward")])
            ),
            ["transform=Compose(", "RewardScaling("],
        ),
        (
            lambda: BIERReplayBuffer(delayed_init=True),
            ["storage=None", "batch_size=256"],
        ),
    ],
    CERReplayBuffer: [
        (
            lambda: _filled_cer(prefetch=1),
            [
                "storage=LazyTensorStorage(",
                "sampler=CombinedSampler(",
                "writer=Flattening",
                "batch_size=8",
                "prefetch=1",
            ],
        ),
    ],
    BIERSettings: [(lambda: BIERSettings(), ["recency='sequences'", "stride=2"])],
    BIERDefaults: [
        (lambda: BIERDefaults(), ["sequential_capacity=", "batch_size=256"])
    ],
}


def test_every_exported_class_is_covered():
    exported = {
        obj
        for module in MODULES
        for name in module.__all__
        if inspect.isclass(obj := getattr(module, name))
    }
    assert exported == set(EXPECTED)


@pytest.mark.parametrize(
    "cls, case",
    [(cls, i) for cls, cases in EXPECTED.items() for i in range(len(cases))],
    ids=lambda v: v.__name__ if inspect.isclass(v) else str(v),
)
def test_repr_is_complete(cls, case):
    factory, names = EXPECTED[cls][case]
    obj = factory()
    assert type(obj) is cls
    check_repr(repr(obj), [cls.__name__, *names])


def test_bier_buffer_repr_was_cut_before():
    """The sampler's repr used to stop at "recency='sequences', " (a lost f-string)."""
    text = repr(BIERReplayBuffer())
    assert ", ," not in text and "optimistic_fraction=0.5" in text


@pytest.mark.parametrize("kind", REPLAY_BUFFER_KINDS)
def test_every_kind_of_make_replay_buffer(kind):
    rb = make_replay_buffer(kind, capacity=100, batch_size=4)
    rb.extend(random_batch(30))
    check_repr(repr(rb), ["storage=", "sampler=", "writer=", "batch_size=4"])


@pytest.mark.parametrize("recency", RECENCY_RULES)
def test_every_recency_rule_after_sampling(recency):
    rb = _filled_bier(recency=recency)
    rb.sample()
    check_repr(repr(rb), [f"recency={recency!r}"])


def test_check_repr_catches_what_it_should():
    for bad in ("A(x=1, ", "A(x=1, , y=2)", "A(x=(1, 2)", "A(x=)", "A(, x=1)"):
        with pytest.raises(AssertionError):
            check_repr(bad)
    check_repr("A(x='(', y=[1, {2: 3}], z=<empty>)")
    check_repr(repr(TensorDict({"a": torch.zeros(2)}, [2])))
