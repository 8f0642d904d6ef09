"""Bitwise comparison of the replay buffers (and the PID resets) of two source trees.

``python tools/compare_buffers.py TREE_A TREE_B`` runs :func:`record` once with each tree
first on ``PYTHONPATH`` (in a separate process) and compares what they recorded with
``torch.equal``: for fixed seeds, the sample sequences, ``state_dict``s, the files and
the round trip of ``dumps`` / ``loads`` of every kind of ``make_replay_buffer``, with and
without ``prefetch``, of a shared buffer written from a forked process, the messages of
refused keywords, and the partial resets of the two PID transforms. Exits 1 on any
difference and names it.
"""

from __future__ import annotations

import os
import pickle
import re
import subprocess
import sys
import tempfile
from pathlib import Path

KINDS = ("bier", "b1", "b2", "cer", "uniform", "per")


def _batch(torch, TensorDict, seed: int, envs: int = 3, steps: int = 40):
    gen = torch.Generator().manual_seed(seed)
    shape = (envs, steps)
    done = torch.rand(*shape, 1, generator=gen) < 0.05
    traj = torch.cumsum(done.squeeze(-1).long(), dim=-1) + 100 * torch.arange(
        envs
    ).unsqueeze(-1)
    return TensorDict(
        {
            "observation": torch.randn(*shape, 4, generator=gen),
            "action": torch.randn(*shape, 2, generator=gen),
            ("next", "observation"): torch.randn(*shape, 4, generator=gen),
            ("next", "reward"): torch.randn(*shape, 1, generator=gen),
            ("next", "done"): done,
            ("next", "terminated"): done.clone(),
            ("collector", "traj_ids"): traj,
        },
        list(shape),
    )


def _files(path: Path) -> dict:
    return {
        str(p.relative_to(path)): p.read_bytes()
        for p in sorted(path.rglob("*"))
        if p.is_file()
    }


def _schedule(torch, TensorDict, rb, out: dict, tag: str, tmp: Path) -> None:
    """Extends, announces periods, samples; then state_dict, dumps, loads, samples."""
    samples = []
    for i in range(4):
        rb.extend(_batch(torch, TensorDict, seed=10 + i))
        if hasattr(rb, "on_collected"):
            rb.on_collected(steps=120, updates=5)
        for _ in range(5):
            batch = rb.sample()
            samples.append(batch.exclude("index") if "index" in batch.keys() else batch)
            if "td_error" in batch.keys() or tag.startswith("per"):
                batch.set("td_error", batch["next", "reward"].abs().squeeze(-1) + 0.1)
                rb.update_tensordict_priority(batch)
        rb.add(_batch(torch, TensorDict, seed=50 + i)[0, 0])
        samples.append(rb.sample(7))
    out[f"{tag}/samples"] = [s.to_dict() for s in samples]
    out[f"{tag}/state_dict"] = rb.state_dict()
    out[f"{tag}/len"] = (len(rb), rb.write_count)
    path = tmp / tag
    rb.dumps(path)
    out[f"{tag}/files"] = _files(path)
    return path


def record(out_file: str) -> None:
    import torch
    from tensordict import TensorDict

    import torchrl_bier
    from torchrl_bier.replay_buffers import (
        BIERReplayBuffer,
        CERReplayBuffer,
        make_replay_buffer,
    )

    print("recording", os.path.dirname(torchrl_bier.__file__), flush=True)
    # storage rows not written yet are torch.empty: filled (NaN, int max) for the comparison
    torch.use_deterministic_algorithms(True, warn_only=True)
    torch.utils.deterministic.fill_uninitialized_memory = True
    torch.manual_seed(0)
    out: dict = {}
    tmp = Path(tempfile.mkdtemp())

    gens = {}

    def build(kind, prefetch=None, seed=0):
        kwargs = dict(capacity=400, batch_size=16)
        kwargs["generator"] = gens[kind, seed] = torch.Generator().manual_seed(seed)
        if kind in ("bier", "b1", "b2"):
            kwargs.update(optimistic_capacity=50, reward_window=60)
        if prefetch is not None and kind in ("bier", "b1", "b2", "cer"):
            kwargs["prefetch"] = prefetch
        return make_replay_buffer(kind, **kwargs)

    for kind in KINDS:
        for prefetch in (None, 2):
            tag = f"{kind}-prefetch{prefetch}"
            rb = build(kind, prefetch)
            path = _schedule(torch, TensorDict, rb, out, tag, tmp)
            other = build(kind, prefetch, seed=1)
            other.loads(path)
            out[f"{tag}/loaded_state_dict"] = other.state_dict()
            gens[kind, 1].manual_seed(3)
            out[f"{tag}/after_load"] = [other.sample().to_dict() for _ in range(3)]
            fresh = build(kind, prefetch, seed=1)
            fresh.load_state_dict(rb.state_dict())
            gens[kind, 1].manual_seed(4)
            out[f"{tag}/after_load_state_dict"] = [
                fresh.sample().to_dict() for _ in range(3)
            ]
            out[f"{tag}/repr"] = re.sub(" at 0x[0-9a-f]+", "", repr(rb))
            if hasattr(rb, "shutdown"):
                rb.shutdown()

    # the settings of BIER's kinds: sequences, ERE, ...
    for recency in ("sequences", "ere", "exponential", "slices", "uniform"):
        rb = BIERReplayBuffer(
            sequential_capacity=400,
            optimistic_capacity=50,
            batch_size=16,
            recency=recency,
            generator=torch.Generator().manual_seed(5),
        )
        _schedule(torch, TensorDict, rb, out, f"recency-{recency}", tmp)

    # a shared buffer written from a forked process (through the owner)
    import multiprocessing

    for cls, kwargs in (
        (BIERReplayBuffer, dict(sequential_capacity=400, optimistic_capacity=50)),
        (CERReplayBuffer, dict(capacity=400)),
    ):
        rb = cls(batch_size=8, generator=torch.Generator().manual_seed(2), **kwargs)
        rb.share()
        proc = multiprocessing.get_context("fork").Process(
            target=_child_extend, args=(rb,)
        )
        proc.start()
        proc.join()
        tag = f"shared-{cls.__name__}"
        out[f"{tag}/exitcode"] = proc.exitcode
        out[f"{tag}/len"] = (len(rb), rb.write_count, rb.is_owner)
        # the writer's pid differs from run to run; the rows and their order do not
        out[f"{tag}/forwarded"] = [rows for _, rows in rb.forwarded_writes]
        out[f"{tag}/samples"] = [rb.sample().to_dict() for _ in range(5)]
        out[f"{tag}/state_dict"] = rb.state_dict()
        rb.share(False)

    # the refused keywords and their messages
    bad = [
        ("BIER", dict(sequence_lenght=3)),
        ("BIER", dict(storage=object())),
        ("BIER", dict(sampler=object(), writer=object())),
        ("BIER", dict(dim_extend=1)),
        ("BIER", dict(consume_after_n_samples=1)),
        ("BIER", dict(prefetch=2, batch_size=None)),
        ("BIER", dict(settings=3)),
        ("CER", dict(stride=2)),
        ("CER", dict(writer=object())),
        ("CER", dict(dim_extend=1)),
        ("CER", dict(consume_after_n_samples=1)),
        ("CER", dict(prefetch=-1)),
        ("uniform", dict(storage=object())),
        ("uniform", dict(consume_after_n_samples=1)),
        ("uniform", dict(dim_extend=2)),
        ("per", dict(alpha=-1.0)),
        ("per", dict(consume_after_n_samples=1)),
        ("per", dict(stride=2)),
        ("cer", dict(stride=2)),
        ("BIER", dict(checkpointer=3)),
    ]
    from torchrl.data.replay_buffers.checkpointers import FlatStorageCheckpointer
    from torchrl.data.replay_buffers.sample_units import Sequence

    for name in ("BIER", "CER", "uniform"):
        bad.append((name, dict(checkpointer=FlatStorageCheckpointer())))
        bad.append((name, dict(sample_unit=Sequence(length=2))))
    for i, (name, kwargs) in enumerate(bad):
        try:
            if name == "BIER":
                BIERReplayBuffer(**kwargs)
            elif name == "CER":
                CERReplayBuffer(**kwargs)
            else:
                make_replay_buffer(name, **kwargs)
            out[f"refused/{i}"] = "accepted"
        except Exception as err:  # the message is what is compared
            out[f"refused/{i}/type"] = type(err).__name__
            out[f"refused/{i}/message"] = str(err)

    _record_pid(torch, out)
    with open(out_file, "wb") as file:
        pickle.dump(out, file)


def _child_extend(rb) -> None:
    import torch
    from tensordict import TensorDict

    for i in range(3):
        rb.extend(_batch(torch, TensorDict, seed=70 + i).reshape(-1))


def _record_pid(torch, out: dict) -> None:
    """The PID transforms' state after a partial and a full reset, and rollouts."""
    from torchrl_bier.envs import make_uuv_env
    from torchrl_bier.envs.simulator_pid import make_simulator_pid_env

    for name, factory in (
        ("uuv", make_uuv_env),
        ("simulator", make_simulator_pid_env),
    ):
        torch.manual_seed(0)
        env = factory("s2", num_envs=3, seed=4, dtype=torch.float64)
        td = env.reset()
        rollout = env.rollout(6, auto_reset=False, tensordict=td)
        out[f"pid-{name}/rollout"] = rollout.to_dict()
        last = rollout[..., -1]["next"].clone()
        last["_reset"] = torch.tensor([[True], [False], [True]])
        after = env.reset(last)
        out[f"pid-{name}/partial_reset"] = after.to_dict()
        out[f"pid-{name}/full_reset"] = env.reset().to_dict()


def _bits(tensor):
    """The tensor's bytes (NaN equal to the same NaN), as torch.equal compares them."""
    import torch

    return tensor.detach().contiguous().reshape(-1).view(torch.uint8)


def _compare(a, b, where: str, diffs: list) -> None:
    import torch

    if isinstance(a, torch.Tensor) or isinstance(b, torch.Tensor):
        if not (
            isinstance(a, torch.Tensor)
            and isinstance(b, torch.Tensor)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and torch.equal(_bits(a), _bits(b))
        ):
            diffs.append(where)
    elif isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            diffs.append(f"{where}: keys {sorted(set(a) ^ set(b), key=str)}")
        for key in set(a) & set(b):
            _compare(a[key], b[key], f"{where}/{key}", diffs)
    elif isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b) or type(a) is not type(b):
            diffs.append(f"{where}: length or type")
        for i, (x, y) in enumerate(zip(a, b, strict=False)):
            _compare(x, y, f"{where}[{i}]", diffs)
    elif a != b:
        diffs.append(f"{where}: {a!r} != {b!r}")


def main(tree_a: str, tree_b: str) -> int:
    import torch  # noqa: F401 (unpickling the tensors)

    results = []
    for tree in (tree_a, tree_b):
        out_file = tempfile.mktemp(suffix=".pkl")
        env = dict(
            os.environ, PYTHONPATH=os.path.abspath(tree), PYTHONWARNINGS="ignore"
        )
        env["RL_LOGGING_LEVEL"] = "WARNING"
        subprocess.run(
            [sys.executable, __file__, "--record", out_file],
            check=True,
            env=env,
            cwd=tempfile.gettempdir(),
        )
        with open(out_file, "rb") as file:
            results.append(pickle.load(file))
        os.remove(out_file)
    diffs: list[str] = []
    _compare(results[0], results[1], "", diffs)
    print(f"{len(results[0])} records compared; {len(diffs)} differences")
    for line in diffs:
        print("  ", line)
    return 1 if diffs else 0


if __name__ == "__main__":
    if sys.argv[1] == "--record":
        record(sys.argv[2])
    else:
        sys.exit(main(sys.argv[1], sys.argv[2]))
