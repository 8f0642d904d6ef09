"""experiments/incentives.py: what each success reading pays, on error sequences with
known answers."""

import json
import os

import pytest
import torch

from experiments import incentives
from torchrl_bier.envs.task import UUVTaskConfig

SMALL = dict(success_steps=10, max_episode_steps=60)


def _errors(kind: str) -> torch.Tensor:
    e = torch.zeros(1, 60, 6)
    if kind == "hover":
        e[..., 0] = 0.051  # never in the threshold: 40 exp(-0.51^2) = 30.9 a step
    return e


@pytest.mark.parametrize(
    "mode, stabilise_wins",
    [("terminate", False), ("continue", True), ("terminal_value", True)],
)
def test_the_readings_rank_stabilising_against_hovering(mode, stabilise_wins):
    cfg = UUVTaskConfig(success_mode=mode, **SMALL)
    stab = incentives.incentives(_errors("stabilise"), cfg, 0.99)
    hover = incentives.incentives(_errors("hover"), cfg, 0.99)
    assert (stab["return"] > hover["return"]) == stabilise_wins
    assert stab["success_rate"] == 1.0 and hover["success_rate"] == 0.0
    assert hover["length"] == 60 and stab["length"] == (
        60 if mode == "continue" else 10
    )
    if mode == "terminal_value":  # 9 x 40 + (1000 + 40 x 50)
        assert stab["return"] == pytest.approx(9 * 40 + 1000 + 40 * 50)
        assert stab["max_reward"] == pytest.approx(3000.0)


def test_the_script_writes_its_table_and_record(tmp_path):
    rows = incentives.main(["--episodes", "2", "--out-dir", str(tmp_path)])
    assert len(rows) == 9 and {r["success_mode"] for r in rows} == {
        "terminate",
        "continue",
        "terminal_value",
    }
    record = json.load(open(os.path.join(tmp_path, "incentives.json")))
    assert record["meta"]["episodes"] == 2 and "cpu_model" in record["meta"]["machine"]
    assert (
        "| `terminal_value` |" in open(os.path.join(tmp_path, "incentives.md")).read()
    )
