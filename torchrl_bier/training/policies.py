"""Shipped policies: trained actors as package data, with their provenance.

A shipped policy is two files in ``torchrl_bier/data/policies/``: ``<name>.pt``, the
actor's ``state_dict`` (tensors only, read with ``torch.load(weights_only=True)``), and
``<name>.json``, its provenance (the run's configuration, preset, seed, steps, episodes,
git commit, how it was selected and its evaluation). :func:`load_shipped_policy`
rebuilds the actor from the two; ``torchrl-bier evaluate --policy NAME`` and
``torchrl-bier demo`` use it. :func:`export_policy` writes them from a training
checkpoint (``experiments/ship_policy.py`` picks the run).

Examples:
    >>> names = shipped_policies()
    >>> all(isinstance(n, str) for n in names)
    True
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from importlib import resources
from typing import Any

import torch

from torchrl_bier.training.checkpoint import load_checkpoint, load_policy
from torchrl_bier.training.config import TrainConfig
from torchrl_bier.training.tasks import make_task_agent

__all__ = [
    "POLICY_FORMAT",
    "shipped_policies",
    "load_shipped_policy",
    "export_policy",
    "policy_dir",
    "update_policy_metadata",
]

#: Marker written into every policy's JSON (and checked on load).
POLICY_FORMAT = "torchrl-bier-policy/1"


def policy_dir() -> str:
    """The folder of the shipped policies (inside the installed package)."""
    return str(resources.files("torchrl_bier") / "data" / "policies")


def shipped_policies(folder: str | None = None) -> list[str]:
    """Names of the policies in ``folder`` (default: the package's)."""
    folder = folder or policy_dir()
    if not os.path.isdir(folder):
        return []
    return sorted(
        f[:-5]
        for f in os.listdir(folder)
        if f.endswith(".json") and os.path.isfile(os.path.join(folder, f[:-5] + ".pt"))
    )


def _actor(config: TrainConfig):
    return make_task_agent(config).actor


def load_shipped_policy(name: str, *, folder: str | None = None):
    """Rebuilds shipped policy ``name`` from ``folder`` (default: the package's).

    Returns:
        ``(actor, config, metadata)``: the SAC policy, the run's
        :class:`~torchrl_bier.training.config.TrainConfig` and the provenance dict.

    Raises:
        FileNotFoundError: ``name`` is not a shipped policy (the message lists those that
            are).
        ValueError: ``<name>.json`` is not a torchrl-bier policy.
    """
    folder = folder or policy_dir()
    names = shipped_policies(folder)
    if name not in names:
        raise FileNotFoundError(
            f"no shipped policy {name!r} in {folder}; shipped: {names}."
        )
    with open(os.path.join(folder, name + ".json")) as f:
        meta = json.load(f)
    if meta.get("format") != POLICY_FORMAT:
        raise ValueError(
            f"{name}.json is not a torchrl-bier policy (format {meta.get('format')!r})."
        )
    config = TrainConfig.from_dict(meta["config"])
    actor = _actor(config)
    state = torch.load(
        os.path.join(folder, name + ".pt"), map_location="cpu", weights_only=True
    )
    actor.load_state_dict(state)
    return actor, config, meta


def export_policy(
    checkpoint_path: str,
    name: str,
    *,
    folder: str | None = None,
    provenance: dict[str, Any] | None = None,
) -> tuple[str, str]:
    """Writes the actor of a training checkpoint (or of a run's ``best_policy.pt``) as shipped
    policy ``name`` (atomically).

    The JSON holds the format, ``name``, the run's configuration, the checkpoint's frames,
    updates and starting commit, and the entries of ``provenance``. ``folder`` defaults to
    the package's (:func:`policy_dir`).

    Returns:
        The paths of the ``.pt`` and ``.json`` files.
    """
    folder = folder or policy_dir()
    os.makedirs(folder, exist_ok=True)
    actor, config = load_policy(checkpoint_path)
    state = load_checkpoint(checkpoint_path)
    actor_state = {k: v.detach().clone() for k, v in actor.state_dict().items()}
    meta = {
        "format": POLICY_FORMAT,
        "name": name,
        "config": config.to_dict(),
        "checkpoint": {  # a training checkpoint's counters, or a best-policy file's
            "frames": state["counters"]["frames"]
            if "counters" in state
            else state["frames"],
            "updates": state["counters"]["updates"]
            if "counters" in state
            else state["updates"],
            "commit_at_start": state.get("commit_at_start"),
            **({"best_score": state["score"]} if "score" in state else {}),
        },
        **(provenance or {}),
    }
    pt_path, json_path = (
        os.path.join(folder, name + ".pt"),
        os.path.join(folder, name + ".json"),
    )
    buffer = io.BytesIO()
    torch.save(actor_state, buffer)
    _write_atomically(pt_path, buffer.getvalue())
    _write_atomically(
        json_path, (json.dumps(meta, indent=1, default=str) + "\n").encode()
    )
    return pt_path, json_path


def update_policy_metadata(
    name: str, metadata: dict[str, Any], *, folder: str | None = None
) -> str:
    """Rewrites the provenance (``<name>.json``) of shipped policy ``name`` atomically,
    weights unchanged.

    ``metadata`` must keep the policy's ``format``, ``name`` and ``config`` (a
    ``ValueError`` otherwise, before anything is written). Returns the path of the JSON
    file.
    """
    folder = folder or policy_dir()
    if name not in shipped_policies(folder):
        raise FileNotFoundError(
            f"no shipped policy {name!r} in {folder}; shipped: {shipped_policies(folder)}."
        )
    with open(os.path.join(folder, name + ".json")) as f:
        current = json.load(f)
    for key in ("format", "name", "config"):
        if metadata.get(key) != current.get(key):
            raise ValueError(
                f"metadata[{key!r}] must stay {current.get(key)!r} (the weights' own), "
                f"got {metadata.get(key)!r}"
            )
    path = os.path.join(folder, name + ".json")
    _write_atomically(
        path, (json.dumps(metadata, indent=1, default=str) + "\n").encode()
    )
    return path


def _write_atomically(path: str, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(
        prefix=".policy-", dir=os.path.dirname(os.path.abspath(path))
    )
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        # package data: readable by every user
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
