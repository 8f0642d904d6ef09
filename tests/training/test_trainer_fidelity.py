"""The trainer loop as the paper's comparison needs it: per-update CER, episode budgets, the task's
settings from the command line, B1 trajectories across a resume, and resumes that refuse to
change the learner."""

import json
import os

import pytest
import torch

from tests.training.helpers import kill_after, train_until_killed
from torchrl_bier.samplers.combined import forced_steps
from torchrl_bier.training import Trainer, apply_overrides, get_preset
from torchrl_bier.training.resume import ResumeConfigError

SMALL = [
    "agent.num_cells=32,32",
    "progress=false",
    "agent.batch_size=32",
    "eval_every_frames=0",
    "buffer.capacity=4000",
    "buffer.optimistic_capacity=500",
    "buffer.reward_window=400",
]


def _uuv(tmp_path, *extra):
    return apply_overrides(
        get_preset("uuv-quick"), [f"log_dir={tmp_path}", *SMALL, *extra]
    )


def _rows(td):
    """A row's identity: its observation and action (continuous values: unique)."""
    return torch.cat([td["observation"], td["action"]], -1)


@pytest.mark.parametrize("num_envs,utd", [(1, 1.0), (1, 0.5), (16, 1.0), (16, 0.5)])
def test_cer_forces_every_new_transition_in_time_order(tmp_path, num_envs, utd):
    frames_per_batch = 100 if num_envs == 1 else 320
    cfg = _uuv(
        tmp_path,
        f"num_envs={num_envs}",
        f"frames_per_batch={frames_per_batch}",
        f"total_frames={3 * frames_per_batch}",
        f"init_random_frames={frames_per_batch}",
        f"utd_ratio={utd}",
        "buffer.kind=cer",
    )
    trainer = Trainer(cfg)
    events = []
    extend, sample = trainer.buffer.extend, trainer.buffer.sample

    def extend_spy(data):
        assert (
            data.batch_size[-1] == frames_per_batch // num_envs
        )  # the collector's layout, as it comes
        events.append(("extend", data.clone()))
        return extend(data)

    def sample_spy(*args, **kwargs):
        batch = sample(*args, **kwargs)
        events.append(("sample", batch))
        return batch

    trainer.buffer.extend, trainer.buffer.sample = extend_spy, sample_spy
    trainer.train()
    periods = []
    for kind, payload in events:
        if kind == "extend":
            periods.append((payload, []))
        else:
            periods[-1][1].append(payload)
    checked = 0
    for data, batches in periods[1:]:  # the warm-up batch earns no update
        steps = data.shape[-1]
        K = len(batches)
        assert K == int(utd * frames_per_batch)
        new = _rows(
            data.reshape(num_envs, steps, *data.shape[2:])
            if data.ndim > 1
            else data.unsqueeze(0)
        )
        for k, batch in enumerate(batches):
            got = _rows(batch)
            lo, hi = forced_steps(k, steps, K)
            for t in range(lo, hi):
                for e in range(num_envs):
                    assert bool((got == new[e, t]).all(-1).any()), (k, t, e)
                    checked += 1
        # every new transition entered at least one mini-batch
        seen = torch.cat([_rows(b) for b in batches])
        for t in range(steps):
            for e in range(num_envs):
                assert bool((seen == new[e, t]).all(-1).any())
    assert checked >= 2 * frames_per_batch * min(1.0, utd) - 1


def test_total_episodes_and_task_settings_from_the_command_line(tmp_path):
    # 50-step episodes (task.max_episode_steps), 2 vehicles, 50 steps per batch: 2 episodes a batch
    cfg = _uuv(
        tmp_path,
        "num_envs=2",
        "frames_per_batch=100",
        "total_frames=100000",
        "init_random_frames=100",
        "utd_ratio=0.1",
        "total_episodes=5",
        "task.max_episode_steps=50",
        "task.success_bonus=500",
    )
    trainer = Trainer(cfg)
    assert trainer.env.base_env.task.success_bonus == 500.0
    assert trainer.env.base_env.max_episode_steps == 50
    summary = trainer.train()
    assert (
        summary["episodes"] == 6 and summary["frames"] == 300
    )  # the first boundary with >= 5
    saved = json.load(open(os.path.join(summary["run_dir"], "config.json")))
    assert saved["uuv_task"]["success_bonus"] == 500.0 and saved["total_episodes"] == 5
    with pytest.raises(ValueError, match="unknown configuration key"):
        apply_overrides(get_preset("uuv-quick"), ["task.nope=1"])


def test_resume_refuses_another_learner_and_records_allowed_changes(tmp_path, capsys):
    from torchrl_bier.cli import main

    base = [
        "num_envs=2",
        "frames_per_batch=100",
        "init_random_frames=100",
        "utd_ratio=0.2",
        "run_name=r",
    ]
    cfg = _uuv(tmp_path, *base, "total_frames=300")
    Trainer(cfg).train()
    config_before = open(tmp_path / "r" / "config.json").read()
    for change in (
        ["seed=5"],
        ["agent.lr=0.1"],
        ["buffer.kind=cer"],
        ["seed=5", "agent.lr=0.1"],
    ):
        with pytest.raises(ResumeConfigError) as err:
            Trainer(_uuv(tmp_path, *base, "total_frames=300", *change), resume=True)
        for item in change:
            assert item.split("=")[0] in str(err.value)
        # through the CLI: exit status 2 and the differing keys named
        args = [f"log_dir={tmp_path}", *SMALL, *base, "total_frames=300", *change]
        assert main(["train", "--preset", "uuv-quick", "--resume", *args]) == 2
        assert change[0].split("=")[0] in capsys.readouterr().err
    assert (
        open(tmp_path / "r" / "config.json").read() == config_before
    )  # the record is intact
    # a longer run is allowed, and recorded with the code version
    resumed = Trainer(_uuv(tmp_path, *base, "total_frames=500"), resume=True)
    summary = resumed.train()
    assert summary["frames"] == 500
    log = [json.loads(line) for line in open(tmp_path / "r" / "resumes.jsonl")]
    assert log[-1]["changed"] == {"total_frames": {"saved": 300, "requested": 500}}
    assert (
        log[-1]["frames"] == 300
        and "commit" in log[-1]
        and log[-1]["same_code"] is True
    )
    assert summary["commit"] == log[-1]["commit"]


def test_resume_without_a_newer_field_compares_equal_at_its_default(tmp_path):
    base = [
        "num_envs=2",
        "frames_per_batch=100",
        "init_random_frames=100",
        "utd_ratio=0.2",
        "run_name=r",
        "total_frames=200",
    ]
    trainer = Trainer(_uuv(tmp_path, *base))
    trainer.train()
    from torchrl_bier.training.checkpoint import load_checkpoint, save_checkpoint

    path = tmp_path / "r" / "checkpoint.pt"
    state = load_checkpoint(str(path))
    del (
        state["config"]["total_episodes"],
        state["config"]["buffer"]["sequence_length"],
    )  # an older run
    save_checkpoint(str(path), state)
    Trainer(_uuv(tmp_path, *base), resume=True)  # defaults: accepted
    with pytest.raises(ResumeConfigError, match="buffer.sequence_length"):
        Trainer(_uuv(tmp_path, *base, "buffer.sequence_length=4"), resume=True)


def test_b1_trajectories_restart_after_a_resume(tmp_path):
    base = [
        "num_envs=4",
        "frames_per_batch=120",
        "init_random_frames=120",
        "utd_ratio=0.1",
        "run_name=r",
        "buffer.kind=bier",
        "checkpoint_every_updates=1",
    ]
    cfg = _uuv(tmp_path, *base, "total_frames=600")
    # killed mid-episode (30 steps a batch, odd phase)
    train_until_killed(Trainer(cfg, on_iteration=kill_after(3)))
    resumed = Trainer(cfg, resume=True)
    storage = resumed.buffer.storage
    assert (
        storage.admission.traj_table["key"].numel() == 0
    )  # every open trajectory ended
    numbers_before, _ = storage.trajectory_links()
    top = int(numbers_before.max())
    n_before, cursor_before = len(storage.sequential), storage.sequential.cursor
    resumed.train()
    numbers, previous = storage.trajectory_links()
    new_slots = (
        torch.arange(len(storage.sequential) - n_before) + cursor_before
    ) % storage.sequential.capacity
    # rows after the resume belong to new trajectories, whose first rows link to nothing before it
    assert bool((numbers[new_slots] > top).all())
    first = new_slots[: cfg.num_envs]
    assert previous[first].tolist() == [-1] * cfg.num_envs
    assert not set(previous[new_slots].tolist()) & set(range(n_before)) - set(
        new_slots.tolist()
    )
