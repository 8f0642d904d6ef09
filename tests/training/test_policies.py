"""Shipped policies: export from a checkpoint, load, act like the trained actor; the CLI
loads them."""

import json

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_bier.training import Trainer, apply_overrides, get_preset
from torchrl_bier.training.policies import (
    POLICY_FORMAT,
    export_policy,
    load_shipped_policy,
    shipped_policies,
    update_policy_metadata,
)

SMALL = [
    "agent.num_cells=16,16",
    "progress=false",
    "agent.batch_size=16",
    "eval_every_frames=0",
    "buffer.capacity=1000",
    "buffer.optimistic_capacity=100",
    "buffer.reward_window=100",
]


def _act(actor, obs):
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return actor(TensorDict({"observation": obs}, [obs.shape[0]]))["action"]


def test_export_and_load_reproduce_the_actor(tmp_path):
    cfg = apply_overrides(
        get_preset("uuv-quick"),
        [
            f"log_dir={tmp_path}",
            "run_name=r",
            "num_envs=2",
            "total_frames=200",
            "frames_per_batch=100",
            "init_random_frames=100",
            *SMALL,
        ],
    )
    trainer = Trainer(cfg)
    trainer.train()
    folder = tmp_path / "policies"
    pt, js = export_policy(
        str(tmp_path / "r" / "checkpoint.pt"),
        "tiny",
        folder=str(folder),
        provenance={"study": "test"},
    )
    assert shipped_policies(str(folder)) == ["tiny"]
    meta = json.loads(open(js).read())
    assert (
        meta["format"] == POLICY_FORMAT
        and meta["study"] == "test"
        and meta["checkpoint"]["frames"] == 200
    )
    actor, config, _ = load_shipped_policy("tiny", folder=str(folder))
    assert config.agent.num_cells == (16, 16)
    obs = torch.randn(5, 126)
    assert torch.equal(_act(actor, obs), _act(trainer.agent.actor, obs))
    torch.load(pt, weights_only=True)  # tensors only
    # the provenance can be rewritten (a new selection record), the weights stay byte-identical
    weights = open(pt, "rb").read()
    update_policy_metadata(
        "tiny", {**meta, "selection": {"candidates": {"r": 0.5}}}, folder=str(folder)
    )
    assert json.loads(open(js).read())["selection"] == {"candidates": {"r": 0.5}}
    assert open(pt, "rb").read() == weights
    before = open(js).read()
    with pytest.raises(ValueError, match="config"):
        update_policy_metadata("tiny", {**meta, "config": {}}, folder=str(folder))
    assert open(js).read() == before  # nothing written
    meta = json.loads(before)
    with pytest.raises(FileNotFoundError, match="tiny"):
        load_shipped_policy("nope", folder=str(folder))
    meta["format"] = "something else"
    open(js, "w").write(json.dumps(meta))
    with pytest.raises(ValueError, match="not a torchrl-bier policy"):
        load_shipped_policy("tiny", folder=str(folder))


@pytest.mark.parametrize("name", shipped_policies())
def test_every_shipped_policy_loads_and_controls_the_vehicle(name, tmp_path):
    from torchrl_bier.cli import main

    actor, config, meta = load_shipped_policy(name)
    assert meta["format"] == POLICY_FORMAT and "run" in meta and "selection" in meta
    assert (
        main(
            [
                "evaluate",
                "--policy",
                name,
                "--scenarios",
                "baseline",
                "--episodes",
                "2",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    rows = (tmp_path / "table1.csv").read_text().splitlines()
    assert len(rows) == 2 and f"shipped {name}" in rows[1]
