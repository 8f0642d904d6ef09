"""The trainer keeps the policy of its best periodic evaluation (``best_policy.pt``)."""

from __future__ import annotations

import os

import pytest
import torch

from tests.training.helpers import kill_after, train_until_killed
from torchrl_bier.envs.metrics import scenario_seed
from torchrl_bier.training import Trainer, apply_overrides, get_preset
from torchrl_bier.training.checkpoint import (
    load_checkpoint,
    load_policy,
    policy_path,
    save_checkpoint,
)
from torchrl_bier.training.evaluation import evaluate_policy
from torchrl_bier.training.trainer import EVAL_SEED_OFFSET

SMALL = [
    "num_envs=2",
    "total_frames=300",
    "frames_per_batch=100",
    "init_random_frames=100",
    "eval_every_frames=100",
    "eval_episodes=2",
    "checkpoint_every_updates=50",
    "agent.num_cells=32,32",
    "agent.batch_size=32",
    "buffer.capacity=2000",
    "buffer.optimistic_capacity=200",
    "buffer.reward_window=400",
    "progress=false",
]
#: After the evaluation of this iteration (frames 100) the test scrambles the actor, so
#: that the later evaluations are worse: the best is not the last.
SCRAMBLE_AT_ITERATION = 1


def _config(tmp_path, name, *extra):
    return apply_overrides(
        get_preset("uuv-quick"),
        [*SMALL, f"log_dir={tmp_path}", f"run_name={name}", *extra],
    )


class _Recorder:
    """``on_iteration``: records every evaluation's score and weights; scrambles the actor
    once, after the evaluation of :data:`SCRAMBLE_AT_ITERATION`."""

    def __init__(self):
        self.evals: list[tuple[int, float, dict]] = []

    def __call__(self, trainer: Trainer, _call: int) -> None:
        actor = trainer.agent.actor
        self.evals.append(
            (
                trainer.frames,
                trainer.last_eval["norm_return_mean"],
                {k: v.clone() for k, v in actor.state_dict().items()},
            )
        )
        if trainer.iterations == SCRAMBLE_AT_ITERATION:
            gen = torch.Generator().manual_seed(0)
            with torch.no_grad():
                for p in actor.parameters():
                    p.copy_(3.0 * torch.randn(p.shape, generator=gen))


def _assert_state_equal(a: dict, b: dict) -> None:
    assert set(a) == set(b)
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=0)


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    """One uninterrupted short run: ``(trainer, summary, recorder)``."""
    rec = _Recorder()
    trainer = Trainer(
        _config(tmp_path_factory.mktemp("best"), "full"), on_iteration=rec
    )
    return trainer, trainer.train(), rec


def test_best_policy_is_the_best_evaluation_and_reproduces_it(full_run):
    trainer, summary, rec = full_run
    cfg = trainer.config
    scores = [score for _, score, _ in rec.evals]
    assert len(scores) == 3
    best_i = max(range(len(scores)), key=lambda i: (scores[i], -i))
    assert best_i != len(scores) - 1  # the premise: the best is not the last
    frames, score, weights = rec.evals[best_i]

    path = policy_path(trainer.run_dir, which="best")
    saved = load_checkpoint(path)
    assert (saved["frames"], saved["score"]) == (frames, score)
    assert saved["metric"] == "norm_return_mean"
    assert saved["eval_seed"] == cfg.seed + EVAL_SEED_OFFSET
    _assert_state_equal(saved["actor"], weights)
    assert summary["best_eval_frames"] == frames
    assert summary["best_eval_norm_return_mean"] == score
    # the checkpoint at the end of training (the "last" policy) is another policy
    last_actor, _ = load_policy(policy_path(trainer.run_dir))
    _assert_state_equal(last_actor.state_dict(), rec.evals[-1][2])

    actor, loaded_cfg = load_policy(path)
    again = evaluate_policy(
        actor,
        loaded_cfg,
        num_episodes=cfg.eval_episodes,
        seed=cfg.seed + EVAL_SEED_OFFSET,
    )
    assert again["norm_return_mean"] == score


def test_resume_keeps_the_best_so_far(tmp_path, full_run):
    best_full = load_checkpoint(full_run[0].best_policy_path)

    # interrupted after 2 batches (checkpoint at each), with a bogus best written after
    # the checkpoint (as if the run had died between the two writes): resume restores
    # the checkpoint's best, then carries on
    cfg = _config(tmp_path, "resumed")
    first = Trainer(cfg, on_iteration=kill_after(2, then=_Recorder()))
    train_until_killed(first)
    path = first.best_policy_path
    recorded = load_checkpoint(first.checkpoint_path)["best"]
    assert recorded["frames"] == best_full["frames"]
    bogus = load_checkpoint(path)
    bogus["score"] = 2.0
    save_checkpoint(path, bogus)

    resumed = Trainer(cfg, resume=True, on_iteration=_Recorder())
    assert load_checkpoint(path)["score"] == recorded["score"]
    resumed.train()
    best = load_checkpoint(path)
    assert (best["frames"], best["score"]) == (
        best_full["frames"],
        best_full["score"],
    )
    _assert_state_equal(best["actor"], best_full["actor"])
    assert resumed.best["score"] == best_full["score"]


def test_only_a_strictly_better_evaluation_replaces_the_best(tmp_path):
    trainer = Trainer(_config(tmp_path, "unit"))
    assert trainer.best is None and not os.path.exists(trainer.best_policy_path)
    actor = trainer.agent.actor
    first = {k: v.clone() for k, v in actor.state_dict().items()}
    for frames, score in ((100, 0.5), (200, 0.4), (300, 0.5), (400, 0.6)):
        trainer.frames = frames
        trainer._keep_best({"norm_return_mean": score, "success_rate": 1.0})
        with torch.no_grad():
            for p in actor.parameters():
                p.add_(1.0)
        saved = load_checkpoint(trainer.best_policy_path)
        expected = (100, 0.5) if frames < 400 else (400, 0.6)
        assert (saved["frames"], saved["score"]) == expected
        assert (trainer.best["frames"], trainer.best["score"]) == expected
        if frames < 400:  # the weights of the first evaluation, kept
            _assert_state_equal(saved["actor"], first)
    key = next(iter(first))
    torch.testing.assert_close(saved["actor"][key], first[key] + 3.0)

    off = Trainer(_config(tmp_path, "off", "keep_best=false"))
    off._keep_best({"norm_return_mean": 0.9})
    assert off.best is None and not os.path.exists(off.best_policy_path)


def test_periodic_evaluation_episodes_are_not_table1s_nor_the_selections():
    """Table 1: seed 2023 on baseline, s1..s6; shipped-policy selection: seed 777 on
    train; the periodic evaluation: seed + 10,000 on baseline."""
    from experiments import ship_policy as ship
    from experiments.runner.grids import UUV_EVAL_SCENARIOS, UUV_EVAL_SEED

    assert set(UUV_EVAL_SCENARIOS) == {"baseline", "s1", "s2", "s3", "s4", "s5", "s6"}
    taken = {scenario_seed(UUV_EVAL_SEED, sc) for sc in UUV_EVAL_SCENARIOS}
    taken.add(scenario_seed(ship.SELECTION_SEED, "train"))
    assert len(taken) == 8
    for seed in range(0, 100):
        assert scenario_seed(seed + EVAL_SEED_OFFSET, "baseline") not in taken
