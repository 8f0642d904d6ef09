"""States saved before BIER's settings were grouped (issue 28) still load, exactly.

``tests/storages/data`` was written by ``torchrl_bier`` at commit d87693b (the script is in
the docstring of :func:`test_old_states_load_and_sample_the_same`): a BIER and a CER
buffer's ``state_dict`` and the observations of three samples drawn right after saving with
``torch.Generator().manual_seed(7)``, in ``buffer_states_v1.json`` (tensors as
``{"__tensor__": dtype, "shape", "values"}``, tuples as ``{"__tuple__": [...]}``, ordered dicts (a
state_dict's, with its ``_metadata``) as ``{"__ordered__": {...}, "__metadata__": {...}}``,
sizes and devices as ``{"__size__": [...]}``, ``{"__device__": "cpu"}``; converted
from the ``buffer_states_v1.pt`` of commit f4ebe90, checked equal, dtypes included).
``bier_dumps_v1.json`` is the BIER buffer's ``dumps`` folder of the same run (committed as
files in 089c08f, removed in f4ebe90) as text: each JSON file as it was, each memmap's
values, the pickled prefetch record and the storage's ``bier_state.pt`` (tensors as
``{"__tensor__": dtype, "shape", "values"}``); :func:`_rebuild_dumps` writes the folder back,
byte for byte the removed files (checked when the fixture was made).
"""

from __future__ import annotations

import json
import pickle
from collections import OrderedDict
from pathlib import Path

import numpy as np
import torch

from torchrl_bier.replay_buffers import BIERReplayBuffer, CERReplayBuffer

DATA = Path(__file__).parent / "data"


def _bier():
    return BIERReplayBuffer(
        sequential_capacity=12,
        optimistic_capacity=5,
        reward_window=4,
        recency="ere",
        ere_c_min=3,
        batch_size=4,
    )


def _samples(rb):
    rb.set_rng(torch.Generator().manual_seed(7))
    return torch.stack([rb.sample()["obs"] for _ in range(3)])


def _decoded(value):
    if isinstance(value, dict) and "__tensor__" in value:
        dtype = getattr(torch, value["__tensor__"])
        return torch.tensor(value["values"], dtype=dtype).reshape(value["shape"])
    if isinstance(value, dict) and "__size__" in value:
        return torch.Size(value["__size__"])
    if isinstance(value, dict) and "__device__" in value:
        return torch.device(value["__device__"])
    if isinstance(value, dict) and "__ordered__" in value:
        # a torch state_dict: an OrderedDict whose _metadata tensordict reads back
        out = OrderedDict((k, _decoded(v)) for k, v in value["__ordered__"].items())
        if "__metadata__" in value:
            out._metadata = OrderedDict(
                (k, _decoded(v)) for k, v in value["__metadata__"].items()
            )
        return out
    if isinstance(value, dict) and "__tuple__" in value:
        return tuple(_decoded(item) for item in value["__tuple__"])
    if isinstance(value, dict):
        return {key: _decoded(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_decoded(item) for item in value]
    return value


def _states() -> dict:
    return _decoded(json.loads((DATA / "buffer_states_v1.json").read_text()))


def _rebuild_dumps(folder: Path) -> Path:
    """Writes ``bier_dumps_v1.json`` back into the ``dumps`` folder layout under ``folder``."""
    fixture = json.loads((DATA / "bier_dumps_v1.json").read_text())
    for section, files in fixture.items():
        for rel, value in files.items():
            path = folder / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            if section == "json":
                path.write_text(json.dumps(value))
            elif section == "memmap":
                np.asarray(value["values"], dtype=value["dtype"]).tofile(path)
            elif section == "pickle":
                with open(path, "wb") as file:
                    pickle.dump({**value, "queue": tuple(value["queue"])}, file)
            else:
                torch.save(_decoded(value), path)
    return folder


def test_old_states_load_and_sample_the_same():
    """Fixture made with: two extends of ``[2, 9]`` and ``[2, 7]`` batches (trajectory
    ids, ``done`` flags), ``set_period(3)`` and three samples in between, on the buffers
    built here (generator seed 0)."""
    states = _states()
    bier = _bier()
    bier.load_state_dict(states["bier"])
    assert torch.equal(_samples(bier), states["bier_expected"])
    cer = CERReplayBuffer(capacity=16, batch_size=4)
    cer.load_state_dict(states["cer"])
    assert torch.equal(_samples(cer), states["cer_expected"])


def test_old_dumps_load_and_sample_the_same(tmp_path):
    states = _states()
    bier = _bier()
    bier.loads(_rebuild_dumps(tmp_path / "bier_dumps_v1"))
    assert torch.equal(_samples(bier), states["bier_expected"])
    assert bier.state_dict()["_storage"]["bier"]["lens"] == [12, 5]
