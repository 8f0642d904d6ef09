"""``torchrl-bier evaluate --simulator-pid`` and ``--checkpoint RUN --which best|last``."""

from __future__ import annotations

import csv
import os

import torch

from torchrl_bier.cli import main
from torchrl_bier.training import Trainer, apply_overrides, get_preset
from torchrl_bier.training.checkpoint import load_policy, policy_path

EVAL = ["--scenarios", "s1", "--episodes", "1", "--seed", "4"]


def _rows(out):
    with open(os.path.join(out, "table1.csv"), newline="") as f:
        return list(csv.DictReader(f))


def test_simulator_pid_row(tmp_path):
    out = str(tmp_path / "t")
    assert (
        main(["evaluate", "--simulator-pid", "--fixed-pid", *EVAL, "--out", out]) == 0
    )
    rows = _rows(out)
    assert [r["controller"] for r in rows] == ["PID", "simulator PID"]
    assert rows[0]["norm_return_mean"] != rows[1]["norm_return_mean"]


def test_which_best_and_last_of_a_run(tmp_path, capsys):
    cfg = apply_overrides(
        get_preset("uuv-quick"),
        [
            "num_envs=2",
            "agent.num_cells=16,16",
            "progress=false",
            f"log_dir={tmp_path}",
        ],
    )
    trainer = Trainer(cfg)
    run = trainer.run_dir
    # no best policy yet: a user error naming the file
    trainer.save()
    code = main(
        ["evaluate", "--checkpoint", run, "--which", "best", *EVAL, "--out", "x"]
    )
    assert code == 2 and "best_policy.pt" in capsys.readouterr().err
    # the best policy is the actor of the evaluation it scored; the last is the checkpoint's
    trainer._keep_best({"norm_return_mean": 0.5})
    with torch.no_grad():
        for p in trainer.agent.actor.parameters():
            p.add_(1.0)  # another policy (0 would act as the untrained one: a = 0)
    trainer.save()
    best_actor, _ = load_policy(policy_path(run, which="best"))
    last_actor, _ = load_policy(policy_path(run, which="last"))
    key = next(iter(best_actor.state_dict()))
    assert not torch.equal(best_actor.state_dict()[key], last_actor.state_dict()[key])
    tables = {}
    for which in ("best", "last"):
        out = str(tmp_path / which)
        args = ["evaluate", "--checkpoint", run, "--which", which, *EVAL, "--out", out]
        assert main(args) == 0
        tables[which] = _rows(out)[0]["norm_return_mean"]
    assert tables["best"] != tables["last"]
