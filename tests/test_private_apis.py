"""Pins of the private (underscore) torch/TorchRL/tensordict/OmegaConf APIs torchrl_bier keeps.

``docs/private-apis.md`` lists every private API the package uses, why, and whether it has a
public equivalent; this file pins the ones kept (no public equivalent with the same behaviour
and cost). Each test checks that the API still exists with the signature or attributes the
package calls, and that it behaves as the package assumes, so that a library upgrade that
removes or changes one fails here with a message naming it, rather than somewhere deep in a
training run. The tests build the libraries' own objects (plus torchrl_bier's subclasses where
the contract is between the two) and stay small: the whole file runs in a few seconds.
"""

from __future__ import annotations

import dataclasses
import inspect
import typing

import omegaconf
import pytest
import tensordict
import torch
import torchrl
from omegaconf import DictConfig, ListConfig, OmegaConf
from tensordict import TensorDict
from torchrl.data import (
    Bounded,
    LazyTensorStorage,
    PrioritizedSampler,
    RandomSampler,
    TensorDictReplayBuffer,
)
from torchrl.data.replay_buffers.samplers import Sampler
from torchrl.data.replay_buffers.storages import Storage, TensorStorage
from torchrl.data.replay_buffers.writers import RoundRobinWriter, Writer
from torchrl.objectives import AUTO_LOSS_MASK_KEYS, SACLoss, SoftUpdate
from torchrl.objectives.common import LossModule

from torchrl_bier.samplers import BIERSampler, CombinedSampler
from torchrl_bier.storages import BIERStorage
from torchrl_bier.writers import BIERWriter, FlatteningWriter

pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")

VERSIONS = (
    f"torch {torch.__version__}, torchrl {torchrl.__version__}, "
    f"tensordict {tensordict.__version__}, omegaconf {omegaconf.__version__}"
)


def broken(api: str, what: str) -> str:
    """The failure message of a pin: the API, what changed, the versions, where it is used."""
    return (
        f"private API {api}: {what} ({VERSIONS}). torchrl_bier relies on it: "
        "see docs/private-apis.md for where and for the public alternatives."
    )


def require(owner, name: str, api: str):
    """``getattr(owner, name)``, or a failure naming the private API."""
    if not hasattr(owner, name):
        pytest.fail(broken(api, "it no longer exists"))
    return getattr(owner, name)


def require_params(func, api: str, *names: str) -> None:
    """Fails, naming ``api``, unless ``func`` accepts every parameter in ``names``."""
    params = inspect.signature(func).parameters
    missing = [n for n in names if n not in params]
    assert not missing, broken(api, f"its signature lost {missing}: now {params}")


def td_rows(n: int, start: int = 0) -> TensorDict:
    x = torch.arange(start, start + n)
    return TensorDict(
        {"x": x, ("next", "reward"): x.float().unsqueeze(-1), "index": x.clone()}, [n]
    )


# ----------------------------------------------------------------------------------- torch
def test_torch_foreach_lerp_equals_per_tensor_lerp():
    api = "torch._foreach_lerp_ (agents/soft_update.py: FastSoftUpdate.step)"
    fn = require(torch, "_foreach_lerp_", api)
    g = torch.Generator().manual_seed(0)
    shapes = [(3, 4), (5,), (2, 1, 3)]
    targets = [torch.randn(s, generator=g) for s in shapes]
    sources = [torch.randn(s, generator=g) for s in shapes]
    expected = [t.clone().lerp_(s, 0.25) for t, s in zip(targets, sources, strict=True)]
    before = [t.data_ptr() for t in targets]
    fn(targets, sources, 0.25)
    assert [t.data_ptr() for t in targets] == before
    for t, e in zip(targets, expected, strict=True):
        assert torch.equal(t, e), broken(
            api, "it no longer equals per-tensor lerp_ in place"
        )


# ------------------------------------------------------------------------------ tensordict
def test_tensordict_new_unsafe_builds_what_the_constructor_builds():
    api = "TensorDict._new_unsafe (agents/fast_sac_loss.py, envs/rexrov2.py)"
    fn = require(TensorDict, "_new_unsafe", api)
    require_params(fn, api, "source", "batch_size", "device")
    loc, scale = torch.randn(4, 2), torch.rand(4, 2)
    done = torch.zeros(4, 1, dtype=torch.bool)
    source = {"loc": loc, "scale": scale, "done": done}
    for kwargs in (
        {"batch_size": torch.Size([4])},
        {"batch_size": torch.Size([4]), "device": torch.device("cpu")},
    ):
        fast = fn(dict(source), **kwargs)
        public = TensorDict(dict(source), **kwargs)
        assert type(fast) is TensorDict, broken(api, f"it returns {type(fast)}")
        assert fast.batch_size == public.batch_size, broken(api, "batch_size differs")
        assert fast.device == public.device, broken(api, "device differs")
        assert set(fast.keys()) == set(public.keys()), broken(api, "keys differ")
        for key, value in source.items():
            assert fast.get(key) is value, broken(api, f"{key!r} was copied")
    scalars = fn(
        {"loss": torch.tensor(1.0)}, torch.Size([])
    )  # positional, as the loss does
    assert scalars.batch_size == torch.Size([]) and float(scalars["loss"]) == 1.0, (
        broken(api, "the positional (source, batch_size) call changed")
    )


# ------------------------------------------------------------------------------- omegaconf
@dataclasses.dataclass
class _Section:
    a: int = 1


@dataclasses.dataclass
class _Schema:
    i: int = 0
    f: float | None = None
    t: tuple[int, ...] = (1, 2)
    s: str = "x"
    section: _Section = dataclasses.field(default_factory=_Section)


def test_omegaconf_node_get_node_metadata_and_is_optional():
    where = "(training/config.py: _node, _value, _config_error)"
    cfg = OmegaConf.structured(_Schema())
    get_node = require(cfg, "_get_node", f"DictConfig._get_node {where}")
    nodes = {key: get_node(key) for key in ("i", "f", "t", "s", "section")}
    assert isinstance(nodes["section"], DictConfig), broken(
        "DictConfig._get_node", "a section is no longer its DictConfig node"
    )
    assert isinstance(nodes["t"], ListConfig), broken(
        "DictConfig._get_node", "a tuple field is no longer a ListConfig node"
    )
    for node in nodes.values():
        meta = require(node, "_metadata", f"Node._metadata {where}")
        require(meta, "ref_type", f"Node._metadata.ref_type {where}")
        require(node, "_is_optional", f"Node._is_optional {where}")
    ref = {key: node._metadata.ref_type for key, node in nodes.items()}
    assert (ref["i"], ref["f"], ref["s"]) == (int, float, str), broken(
        "Node._metadata.ref_type", f"a field's declared type is now {ref}"
    )
    assert typing.get_args(ref["t"]) == (int, ...), broken(
        "Node._metadata.ref_type", f"a tuple field's ref_type is now {ref['t']}"
    )
    assert nodes["t"]._metadata.element_type is int, broken(
        "ListConfig._metadata.element_type", "it is no longer the item type"
    )
    optional = {key: node._is_optional() for key, node in nodes.items()}
    assert optional == {
        "i": False,
        "f": True,
        "t": False,
        "s": False,
        "section": False,
    }, broken("Node._is_optional()", f"it now says {optional}")


# ------------------------------------------------------------------- replay buffer: _rng
def test_set_rng_and_generator_reach_sampler_and_storage_rng():
    api = "Sampler._rng / Storage._rng (samplers/bier.py, samplers/combined.py, storages/bier.py)"
    assert "_rng" in Sampler.__dict__ and Sampler._rng is None, broken(
        api, "Sampler no longer declares _rng = None"
    )
    assert "_rng" in Storage.__dict__ and Storage._rng is None, broken(
        api, "Storage no longer declares _rng = None"
    )
    g = torch.Generator().manual_seed(1)
    buffers = {
        "set_rng, BIER": TensorDictReplayBuffer(
            storage=BIERStorage(sequential_capacity=8, optimistic_capacity=4),
            sampler=BIERSampler(),
            writer=BIERWriter(),
            batch_size=2,
        ),
        "generator=, CER": TensorDictReplayBuffer(
            storage=LazyTensorStorage(8),
            sampler=CombinedSampler(),
            writer=FlatteningWriter(),
            batch_size=2,
            generator=g,
        ),
    }
    buffers["set_rng, BIER"].set_rng(g)
    for name, rb in buffers.items():
        rb.extend(td_rows(4))
        assert rb.sampler._rng is g, broken(
            api, f"{name}: the sampler's _rng is not it"
        )
        assert rb.storage._rng is g, broken(
            api, f"{name}: the storage's _rng is not it"
        )
    # the samplers draw from that generator, not from the global RNG
    for make in (BIERSampler, CombinedSampler):
        draws = []
        for global_seed in (10, 20):
            rb = TensorDictReplayBuffer(
                storage=BIERStorage(sequential_capacity=8, optimistic_capacity=4)
                if make is BIERSampler
                else LazyTensorStorage(8),
                sampler=make(),
                writer=BIERWriter() if make is BIERSampler else FlatteningWriter(),
                batch_size=6,
                generator=torch.Generator().manual_seed(3),
            )
            rb.extend(td_rows(6))
            torch.manual_seed(global_seed)
            draws.append(torch.cat([rb.sample()["x"] for _ in range(4)]))
        assert torch.equal(*draws), broken(
            api, f"{make.__name__} no longer samples from the buffer's generator"
        )


# ------------------------------------------------------------------ the storage's hooks
def test_random_sampler_draws_through_storage_rand_given_ndim():
    api = "Storage._rand_given_ndim (storages/bier.py: BIERStorage overrides it)"
    require(Storage, "_rand_given_ndim", api)
    require_params(Storage._rand_given_ndim, api, "batch_size")
    calls = []

    class Spy(LazyTensorStorage):
        def _rand_given_ndim(self, batch_size):
            calls.append(batch_size)
            return torch.zeros(batch_size, dtype=torch.long)

    rb = TensorDictReplayBuffer(storage=Spy(8), sampler=RandomSampler(), batch_size=3)
    rb.extend(td_rows(5))
    assert torch.equal(rb.sample()["x"], torch.zeros(3, dtype=torch.long))
    assert calls == [3], broken(api, "RandomSampler.sample no longer calls it")


def test_empty_hooks_are_what_replay_buffer_empty_calls():
    api = (
        "Writer._empty / Sampler._empty / Storage._empty (writers, samplers, storages)"
    )
    require_params(Writer._empty, api, "empty_write_count")
    assert "_empty" in Sampler.__abstractmethods__, broken(
        api, "Sampler._empty is no longer abstract"
    )
    assert "_empty" in Writer.__abstractmethods__, broken(
        api, "Writer._empty is no longer abstract"
    )
    assert getattr(Storage._empty, "__isabstractmethod__", False), broken(
        api, "Storage._empty is no longer an abstract method"
    )
    rb = TensorDictReplayBuffer(
        storage=BIERStorage(sequential_capacity=8, optimistic_capacity=4, stride=1),
        sampler=BIERSampler(),
        writer=BIERWriter(),
        batch_size=2,
    )
    calls = []
    for part in (rb.writer, rb.sampler, rb.storage):
        original, name = part._empty, type(part).__name__

        def spy(*args, _original=original, _name=name, **kwargs):
            calls.append((_name, kwargs))
            return _original(*args, **kwargs)

        part._empty = spy
    rb.extend(td_rows(6))
    rb.empty(empty_write_count=False)
    assert calls == [
        ("BIERWriter", {"empty_write_count": False}),
        ("BIERSampler", {}),
        ("BIERStorage", {}),
    ], broken(api, f"rb.empty() now calls {calls}")
    assert len(rb) == 0 and rb.write_count == 6


def test_tensor_storage_storage_len_and_is_full():
    api = "TensorStorage._storage / _len / _is_full (storages/bier.py)"
    storage = LazyTensorStorage(6)
    rb = TensorDictReplayBuffer(storage=storage, batch_size=2)
    rb.extend(td_rows(4))
    backing = require(storage, "_storage", "TensorStorage._storage")
    assert isinstance(backing, TensorDict) and backing.batch_size == (6,), broken(
        "TensorStorage._storage",
        f"it is no longer the [max_size] TensorDict: {backing!r:.80}",
    )
    assert torch.equal(backing["x"][:4], torch.arange(4)), broken(
        "TensorStorage._storage", "its rows are no longer the written rows"
    )
    for name in ("_len", "_is_full"):
        prop = inspect.getattr_static(TensorStorage, name, None)
        assert isinstance(prop, property), broken(
            f"TensorStorage.{name}", "it is no longer a property"
        )
    assert TensorStorage._len.fset is not None, broken(
        "TensorStorage._len", "it can no longer be set"
    )
    assert storage._len == len(storage) == 4 and not storage._is_full, broken(
        api, "_len / _is_full no longer follow the written rows"
    )
    storage._len = 6
    assert len(storage) == 6 and storage._is_full, broken(
        "TensorStorage._len", "setting it no longer sets len(storage) / _is_full"
    )
    assert storage.state_dict()["_len"] == 6, broken(
        "TensorStorage._len", "state_dict() no longer saves it"
    )


def test_storage_mutation_revision_and_last_cursor():
    api = (
        "Storage._bump_mutation_revision / _set_last_cursor (storages/bier.py: _write)"
    )
    storage = LazyTensorStorage(6)
    bump = require(
        storage, "_bump_mutation_revision", "Storage._bump_mutation_revision"
    )
    set_cursor = require(storage, "_set_last_cursor", "Storage._set_last_cursor")
    require_params(set_cursor, api, "cursor")
    revision = require(storage, "_mutation_revision", "Storage._mutation_revision")
    bump()
    assert storage._mutation_revision == revision + 1, broken(
        "Storage._bump_mutation_revision", "it no longer advances _mutation_revision"
    )
    slots = torch.tensor([4, 1, 3])
    set_cursor(slots)
    assert storage._last_cursor is slots, broken(
        "Storage._set_last_cursor", "it no longer stores the cursor in _last_cursor"
    )
    assert storage._last_cursor_index == 3, broken(
        "Storage._set_last_cursor", "_last_cursor_index is no longer the last slot"
    )


def test_attached_entities_iter_yields_the_buffer_to_mark_update():
    api = "Storage._attached_entities_iter (writers/bier.py: BIERWriter.extend)"
    rb = TensorDictReplayBuffer(
        storage=LazyTensorStorage(8),
        sampler=PrioritizedSampler(8, alpha=0.6, beta=0.4),
        batch_size=2,
    )
    rb.extend(td_rows(2))
    entities = list(require(rb.storage, "_attached_entities_iter", api)())
    assert rb in entities, broken(
        api, "the buffer is no longer attached to its storage"
    )
    for ent in entities:
        require(ent, "mark_update", f"{api}: mark_update of {type(ent).__name__}")
    rb.sampler.update_priority(torch.tensor([5]), torch.tensor([0.01]))
    for ent in entities:
        ent.mark_update(torch.tensor([5]))
    assert float(rb.sampler._sum_tree[5]) > 0.01**0.6, broken(
        api, "mark_update(index) no longer gives the rows the default priority"
    )


def test_replay_buffer_write_count_reads_the_writer_write_count():
    api = "Writer._write_count (writers/bier.py: BIERWriter keeps it)"
    rb = TensorDictReplayBuffer(
        storage=BIERStorage(sequential_capacity=8, optimistic_capacity=4, stride=1),
        sampler=BIERSampler(),
        writer=BIERWriter(),
        batch_size=2,
    )
    rb.extend(td_rows(5))
    rb.writer._write_count = 41
    assert rb.write_count == 41, broken(
        api, "ReplayBuffer.write_count no longer returns writer._write_count"
    )
    assert isinstance(
        inspect.getattr_static(RoundRobinWriter, "_write_count"), property
    ), broken(api, "RoundRobinWriter no longer has it as a property")


def test_sample_draws_through_the_sample_hook():
    api = "ReplayBuffer._sample (prefetch.py: PrefetchedSampling overrides it)"
    require(TensorDictReplayBuffer, "_sample", api)
    calls = []

    class Spy(TensorDictReplayBuffer):
        def _sample(self, batch_size):
            calls.append(batch_size)
            return super()._sample(batch_size)

    rb = Spy(storage=LazyTensorStorage(8), batch_size=3)
    rb.extend(td_rows(5))
    data, info = rb._sample(2)
    assert data.shape == (2,) and "index" in info, broken(
        api, "it no longer returns (data, info) with the drawn index"
    )
    calls.clear()
    batch = rb.sample()
    assert calls == [3] and batch.shape == (3,), broken(
        api, "sample() no longer draws through self._sample(batch_size)"
    )


# ------------------------------------------------------------------- PrioritizedSampler
def test_prioritized_sampler_trees_and_state_attributes():
    where = "(samplers/prioritized.py: TensorStatePrioritizedSampler)"
    s = PrioritizedSampler(6, alpha=0.5, beta=0.4, eps=1e-6)
    for name in (
        "_eps",
        "_alpha",
        "_max_priority_within_buffer",
        "_sum_tree",
        "_min_tree",
    ):
        require(s, name, f"PrioritizedSampler.{name} {where}")
    assert s._eps == 1e-6 and s._alpha == 0.5, broken(
        "PrioritizedSampler._eps / _alpha",
        "they no longer hold the constructor's values",
    )
    version = require(
        PrioritizedSampler,
        "_STATE_SCHEMA_VERSION",
        "PrioritizedSampler._STATE_SCHEMA_VERSION",
    )
    assert isinstance(version, int) and version >= 1, broken(
        "PrioritizedSampler._STATE_SCHEMA_VERSION", f"it is now {version!r}"
    )
    stock = s.state_dict()
    assert stock["_schema_version"] == version and "_sum_tree" in stock, broken(
        "PrioritizedSampler.state_dict", f"its layout changed: {sorted(stock)}"
    )
    s.update_priority(torch.tensor([1, 4]), torch.tensor([2.0, 3.0]))
    index = torch.arange(6)
    for name in ("_sum_tree", "_min_tree"):
        tree = getattr(s, name)
        api = f"PrioritizedSampler.{name}"
        identity = require(tree, "identity_element", f"{api}.identity_element")
        assert isinstance(identity, float) and identity >= 0, broken(
            f"{api}.identity_element", f"it is {identity!r}"
        )
        leaves = torch.as_tensor(tree[index])
        assert leaves.shape == (6,), broken(api, "tree[tensor] no longer reads leaves")
        expected = torch.full((6,), identity, dtype=leaves.dtype)
        expected[[1, 4]] = (
            torch.tensor([2.0, 3.0], dtype=leaves.dtype).add(1e-6).pow(0.5)
        )
        assert torch.allclose(leaves, expected), broken(
            api, f"its leaves are no longer (p + eps) ** alpha: {leaves}"
        )
        tree[torch.tensor([0])] = torch.tensor([7.0])
        assert float(tree[0]) == 7.0, broken(
            api, "tree[tensor] = values no longer writes"
        )
    max_p, max_i = require(s, "_max_priority", "PrioritizedSampler._max_priority")
    assert float(max_p) == pytest.approx(3.0) and int(max_i) == 4, broken(
        "PrioritizedSampler._max_priority",
        "it is no longer (raw max priority, its index)",
    )
    s._alpha = 0.7  # set directly: the public setter re-transforms the trees
    assert s.alpha == 0.7 and float(s._sum_tree[1]) == pytest.approx(
        (2 + 1e-6) ** 0.5
    ), broken("PrioritizedSampler._alpha", "writing it now does more than set alpha")
    s._alpha = 0.5
    s._max_priority = (torch.tensor(9.0), torch.tensor(2))
    assert float(s.default_priority) == 9.0, broken(
        "PrioritizedSampler._max_priority", "setting it no longer sets default_priority"
    )
    s._recompute_max_priority_from_tree()
    assert float(s._max_priority[0]) == pytest.approx(7.0**2 - 1e-6), broken(
        "PrioritizedSampler._recompute_max_priority_from_tree",
        f"it no longer inverts the tree max: {s._max_priority}",
    )
    s._init()
    assert s._max_priority == (None, None) and float(s._sum_tree[1]) == 0.0, broken(
        "PrioritizedSampler._init", "it no longer gives fresh (identity) trees"
    )


# ----------------------------------------------------------------------------- SACLoss
@pytest.fixture(scope="module")
def sac_losses():
    from torchrl_bier.agents.sac import (
        SACAgentConfig,
        make_actor,
        make_qvalue,
        make_value,
    )

    torch.manual_seed(0)
    cfg = SACAgentConfig(num_cells=(4,))
    spec = Bounded(low=-1.0, high=1.0, shape=(2,))
    losses = {}
    for version, value in ((1, True), (2, False)):
        losses[version] = SACLoss(
            make_actor(observation_dim=3, action_spec=spec, config=cfg),
            [
                make_qvalue(observation_dim=3, action_dim=2, config=cfg)
                for _ in range(2)
            ],
            make_value(observation_dim=3, config=cfg) if value else None,
            loss_function="l2",
            delay_value=True,
            delay_qvalue=True,
        )
        losses[version].make_value_estimator(gamma=0.9)
    return losses


def sac_batch(n: int = 4) -> TensorDict:
    g = torch.Generator().manual_seed(0)
    return TensorDict(
        {
            "observation": torch.randn(n, 3, generator=g),
            "action": torch.rand(n, 2, generator=g) * 2 - 1,
            "next": {
                "observation": torch.randn(n, 3, generator=g),
                "reward": torch.randn(n, 1, generator=g),
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "terminated": torch.zeros(n, 1, dtype=torch.bool),
            },
        },
        [n],
    )


def test_sacloss_version_alpha_and_alpha_loss(sac_losses):
    where = "(agents/fast_sac_loss.py)"
    for version, loss in sac_losses.items():
        assert require(loss, "_version", f"SACLoss._version {where}") == version, (
            broken(
                "SACLoss._version",
                "it no longer says 1 with a value network, 2 without",
            )
        )
        alpha = require(loss, "_alpha", f"SACLoss._alpha {where}")
        assert not alpha.requires_grad and torch.equal(alpha, loss.log_alpha.exp()), (
            broken("SACLoss._alpha", "it is no longer log_alpha.exp() without gradient")
        )
        log_prob = torch.randn(5)
        expected = -loss.log_alpha * (log_prob + loss.target_entropy)
        # public since P3, but FastSACLoss relies on its meaning
        got = loss.alpha_loss(log_prob)
        assert torch.allclose(got, expected), broken(
            "SACLoss.alpha_loss",
            "it is no longer -log_alpha (log_prob + target_entropy)",
        )


def test_sacloss_vmap_qnetwork_and_cached_target_params(sac_losses):
    where = "(agents/fast_sac_loss.py: FullBatchSACLoss.qvalue_v1_loss)"
    loss = sac_losses[1]
    td = sac_batch(4)
    vmap_q = require(loss, "_vmap_qnetworkN0", f"SACLoss._vmap_qnetworkN0 {where}")
    out = vmap_q(
        td.select(*loss.qvalue_network.in_keys, strict=False),
        loss.qvalue_network_params,
    )
    q = out.get(loss.tensor_keys.state_action_value)
    assert q.shape == (2, 4, 1), broken(
        "SACLoss._vmap_qnetworkN0", f"it no longer gives [K, B, 1] Q values: {q.shape}"
    )
    for k in range(2):
        with loss.qvalue_network_params[k].to_module(loss.qvalue_network):
            ref = loss.qvalue_network(td.clone()).get(
                loss.tensor_keys.state_action_value
            )
        assert torch.allclose(q[k], ref), broken(
            "SACLoss._vmap_qnetworkN0",
            f"row {k} is no longer Q network {k} on the batch",
        )
    cached = require(
        loss,
        "_cached_target_params_actor_value",
        f"SACLoss._cached_target_params_actor_value {where}",
    )
    for part, params in (
        ("0", loss.target_actor_network_params),
        ("1", loss.target_value_network_params),
    ):
        got = cached.get(("module", part))
        assert set(got.keys(True, True)) == set(params.keys(True, True)) and all(
            torch.equal(got.get(k), params.get(k)) for k in params.keys(True, True)
        ), broken(
            "SACLoss._cached_target_params_actor_value",
            f"module.{part} is no longer the target {'actor' if part == '0' else 'value'} params",
        )
    target = loss.value_estimator.value_estimate(td.clone(), target_params=cached)
    assert target.shape == (4, 1), broken(
        "SACLoss._cached_target_params_actor_value",
        "value_estimate(target_params=...) no longer accepts it",
    )


def test_lossmodule_priority_weight_mask_keys_and_reduce_loss(sac_losses):
    where = "(agents/fast_sac_loss.py)"
    loss = sac_losses[2]
    td = sac_batch(4)
    get_weight = require(
        loss,
        "_maybe_get_priority_weight",
        f"LossModule._maybe_get_priority_weight {where}",
    )
    assert get_weight(td) is None, broken(
        "LossModule._maybe_get_priority_weight",
        "it returns weights for a batch without any",
    )
    weights = torch.tensor([1.0, 2.0, 3.0, 4.0])
    td.set(loss.tensor_keys.priority_weight, weights)
    assert get_weight(td) is weights, broken(
        "LossModule._maybe_get_priority_weight",
        f"it no longer returns the {loss.tensor_keys.priority_weight!r} entry",
    )
    mask_keys = require(
        loss, "_loss_mask_keys", f"LossModule._loss_mask_keys {where}"
    )()
    assert tuple(mask_keys) == tuple(AUTO_LOSS_MASK_KEYS), broken(
        "LossModule._loss_mask_keys",
        f"it no longer gives AUTO_LOSS_MASK_KEYS: {mask_keys}",
    )
    reduce_loss = require(loss, "_reduce_loss", f"LossModule._reduce_loss {where}")
    require_params(
        LossModule._reduce_loss, "LossModule._reduce_loss", "tensordict", "weights"
    )
    values = torch.tensor([1.0, 2.0, 3.0, 6.0])
    plain = sac_batch(4)
    assert torch.equal(
        reduce_loss(values, tensordict=plain, weights=None), values.mean()
    )
    weighted = reduce_loss(values, tensordict=plain, weights=weights)
    assert torch.allclose(weighted, (values * weights).sum() / weights.sum()), broken(
        "LossModule._reduce_loss",
        f"weights=... is no longer a weighted mean: {weighted}",
    )
    plain.set(mask_keys[-1], torch.tensor([True, True, False, False]))
    masked = reduce_loss(values, tensordict=plain, weights=None)
    assert torch.allclose(masked, torch.tensor(1.5)), broken(
        "LossModule._reduce_loss",
        f"a mask under {mask_keys[-1]!r} no longer drops rows",
    )


def test_soft_update_target_names_sources_and_targets(sac_losses):
    api = "TargetNetUpdater._target_names / _sources / _targets (agents/soft_update.py)"
    loss = sac_losses[1]
    updater = SoftUpdate(loss, tau=0.25)
    names = require(updater, "_target_names", "TargetNetUpdater._target_names")
    assert "target_value_network_params" in names and all(
        hasattr(loss, n) for n in names
    ), broken("TargetNetUpdater._target_names", f"it is now {names}")
    sources = require(updater, "_sources", "TargetNetUpdater._sources")
    targets = require(updater, "_targets", "TargetNetUpdater._targets")
    assert isinstance(sources, TensorDict) and isinstance(targets, TensorDict), broken(
        api, "they are no longer TensorDicts"
    )
    keys = list(sources.keys(True, True))
    pairs = []
    for key in keys:
        full = key if isinstance(key, tuple) else (key,)
        target = targets.get(("target_" + full[0], *full[1:]), None)
        assert target is not None, broken(api, f"no target for source {key!r}")
        pairs.append((sources.get(key), target))
    assert len(pairs) == len(list(targets.keys(True, True))), broken(
        api, "sources and targets no longer match one to one"
    )
    with torch.no_grad():
        for src, _ in pairs:
            src.add_(1.0)
    expected = [tgt.detach().clone().lerp_(src.detach(), 0.25) for src, tgt in pairs]
    updater.step()
    for (_, tgt), exp in zip(pairs, expected, strict=True):
        assert torch.allclose(tgt, exp), broken(
            api, "SoftUpdate.step no longer lerps exactly these target tensors"
        )
