"""Short real training runs: every buffer on the UUV, one MuJoCo task, resume equivalence, CLI."""

import os

import pytest
import torch

from tests.training.helpers import kill_after, train_until_killed
from torchrl_bier.training import Trainer, apply_overrides, get_preset
from torchrl_bier.training.config import BUFFER_KINDS, ConfigError

SMALL = [
    "agent.num_cells=32,32",
    "progress=false",
    "agent.batch_size=32",
    "buffer.capacity=4000",
    "buffer.optimistic_capacity=500",
    "buffer.reward_window=400",
]


def _uuv(tmp_path, *extra):
    return apply_overrides(
        get_preset("uuv-quick"),
        [
            f"log_dir={tmp_path}",
            "num_envs=4",
            "total_frames=400",
            "frames_per_batch=80",
            "init_random_frames=80",
            "utd_ratio=0.25",
            "checkpoint_every_updates=10",
            *SMALL,
            *extra,
        ],
    )


@pytest.mark.parametrize("kind", BUFFER_KINDS)
def test_short_uuv_run_with_every_buffer(tmp_path, kind):
    prior = ["agent.action_prior=0.0"] if kind == "per" else []  # see the next test
    summary = Trainer(_uuv(tmp_path, f"buffer.kind={kind}", *prior)).train()
    assert summary["frames"] == 400
    assert summary["updates"] == int(0.25 * (400 - 80))
    run = summary["run_dir"]
    assert os.path.isfile(os.path.join(run, "checkpoint.pt"))
    rows = (
        open(os.path.join(run, "logs", "scalars", "train", "buffer_size.csv"))
        .read()
        .split()
    )
    assert len(rows) == 5
    for name in ("loss_qvalue", "loss_actor"):
        vals = [
            float(r.split(",")[1])
            for r in open(os.path.join(run, "logs", "scalars", "train", f"{name}.csv"))
            .read()
            .split()
        ]
        assert all(torch.isfinite(torch.tensor(vals)))


def test_the_actor_prior_with_prioritised_replay_is_refused_at_construction(tmp_path):
    with pytest.raises(ConfigError, match="action_prior.*buffer.kind='per'"):
        Trainer(_uuv(tmp_path, "buffer.kind=per", "agent.action_prior=0.01"))


@pytest.mark.parametrize("kind", BUFFER_KINDS)
def test_short_mujoco_run(tmp_path, kind):
    cfg = apply_overrides(
        get_preset("hopper"),
        [
            f"log_dir={tmp_path}",
            "total_frames=300",
            "frames_per_batch=100",
            "init_random_frames=100",
            "eval_every_frames=300",
            "eval_episodes=1",
            f"buffer.kind={kind}",
            *SMALL,
        ],
    )
    summary = Trainer(cfg).train()
    assert summary["frames"] == 300 and summary["updates"] == 200
    assert summary["episodes"] >= 1  # Hopper falls quickly under random actions
    assert "eval_return_mean" in summary


@pytest.mark.parametrize("sampler_shuffle", [True, False])
def test_v1_loss_receives_shuffled_batches(tmp_path, sampler_shuffle):
    """TorchRL's v1 Q loss (``full_batch_critics=false``) splits the batch across the Q networks:
    each half must mix both memories, even when the sampler returns the batch as
    [B1 block ; B2 block] (shuffle=False)."""
    cfg = apply_overrides(
        get_preset("uuv-paper"),
        [
            f"log_dir={tmp_path}",
            "num_envs=4",
            "total_frames=320",
            "frames_per_batch=80",
            "init_random_frames=80",
            "utd_ratio=0.25",
            "compile_env=false",
            "eval_every_frames=0",
            "buffer.kind=bier",
            "agent.full_batch_critics=false",
            "agent.shuffle_batch=true",
            *SMALL,
        ],
    )
    trainer = Trainer(cfg)
    trainer.train()
    assert trainer.config.agent.version == "v1"
    trainer.buffer.sampler.shuffle = sampler_shuffle
    sampled, seen = [], []
    sample, forward = trainer.buffer.sample, trainer.agent.loss_module.forward

    def sample_spy(*args, **kwargs):
        batch = sample(*args, **kwargs)
        sampled.append(batch)
        return batch

    def loss_spy(td):
        seen.append(td["observation"].clone())
        return forward(td)

    trainer.buffer.sample = sample_spy
    trainer.agent.loss_module.forward = loss_spy
    trainer._do_updates(16)
    assert len(seen) == len(sampled) == 4
    for batch, obs in zip(sampled, seen, strict=True):
        # memory of each row the loss saw, found by matching the row in the sampled batch
        match = (obs[:, None, :] == batch["observation"][None, :, :]).all(-1)
        memory = batch["memory"][match.float().argmax(1)]
        halves = memory.reshape(2, -1).float().mean(1)
        assert (0 < halves).all() and (halves < 1).all(), halves
    if (
        not sampler_shuffle
    ):  # the sampler's own order is blocked: the agent's shuffle did the mixing
        assert torch.equal(
            sampled[0]["memory"].reshape(2, -1).float().mean(1),
            torch.tensor([0.0, 1.0]),
        )


def _next_samples(trainer, n=3):
    state = trainer.buffer_rng.get_state()
    out = [trainer.buffer.sample()["observation"].clone() for _ in range(n)]
    trainer.buffer_rng.set_state(state)
    return out


def test_killed_run_resumes_to_the_same_counters_and_samples(tmp_path):
    base = ["total_frames=800", "checkpoint_every_updates=30", "buffer.kind=bier"]
    # Uninterrupted run: record counters and the buffer's next samples after every batch.
    record = {}

    def spy(trainer, _):
        record[trainer.updates] = (
            trainer.frames,
            trainer.iterations,
            _next_samples(trainer),
        )

    full = Trainer(_uuv(tmp_path / "full", *base, "run_name=r"), on_iteration=spy)
    full_summary = full.train()

    # Killed run: 20 updates per batch after the warm-up batch; checkpoints at 40 and 60 updates
    # (batches 3 and 4); killed after batch 5, so the work of batch 5 is lost.
    cfg = _uuv(tmp_path / "killed", *base, "run_name=r")
    train_until_killed(Trainer(cfg, on_iteration=kill_after(5)))
    resumed = Trainer(cfg, resume=True)
    assert (resumed.updates, resumed.iterations) == (60, 4)
    frames, iterations, samples = record[resumed.updates]
    assert (resumed.frames, resumed.iterations) == (frames, iterations)
    for a, b in zip(_next_samples(resumed), samples, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    summary = resumed.train()
    assert (summary["frames"], summary["updates"], summary["iterations"]) == (
        full_summary["frames"],
        full_summary["updates"],
        full_summary["iterations"],
    )
    # CSV logs hold no duplicated steps after the resume.
    steps = [
        int(float(r.split(",")[0]))
        for r in open(
            os.path.join(
                summary["run_dir"], "logs", "scalars", "train", "buffer_size.csv"
            )
        )
        .read()
        .split()
    ]
    assert steps == sorted(set(steps))


def test_cli_train_evaluate_plot_smoke(tmp_path, capsys):
    from torchrl_bier.cli import main

    args = [
        f"log_dir={tmp_path}",
        "num_envs=2",
        "total_frames=160",
        "frames_per_batch=80",
        "init_random_frames=80",
        "run_name=cli",
        *SMALL,
    ]
    assert main(["train", "--preset", "uuv-quick", *args]) == 0
    ckpt = tmp_path / "cli" / "checkpoint.pt"
    assert ckpt.is_file()
    assert (
        main(
            [
                "evaluate",
                "--checkpoint",
                str(ckpt),
                "--fixed-pid",
                "--scenarios",
                "s1",
                "--episodes",
                "2",
                "--out",
                str(tmp_path / "res"),
            ]
        )
        == 0
    )
    table = (tmp_path / "res" / "table1.md").read_text()
    assert "PID" in table and "SAC+BIER" in table and "| s1 |" in table
    # no episode ends in 80 steps per vehicle: plot a per-batch scalar instead
    assert (
        main(
            [
                "plot",
                "curves",
                "--run",
                f"BIER={tmp_path / 'cli'}",
                "--window",
                "2",
                "--metric",
                "train/buffer_size",
                "--out",
                str(tmp_path / "c.png"),
            ]
        )
        == 0
    )
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["train", "--preset", "uuv-quick", "buffer.kind=nope"]) == 2
    assert "buffer.kind must be one of" in capsys.readouterr().err


def test_cli_demo_smoke(tmp_path, capsys):
    from torchrl_bier.cli import main

    assert (
        main(
            [
                "demo",
                "--log-dir",
                str(tmp_path),
                "--scenarios",
                "s1,s3",
                "--episodes",
                "2",
                "num_envs=2",
                "total_frames=1000",
                "frames_per_batch=100",
                "init_random_frames=100",
                *SMALL,
            ]
        )
        == 0
    )  # 500 steps per vehicle: every episode ends (at the latest) by truncation
    out = capsys.readouterr().out
    rows = [line.split()[:2] for line in out.splitlines()]
    assert ["s1", "untrained"] in rows and ["s3", "PID"] in rows  # the compact table
    run = tmp_path / "uuv-bier-seed0"
    table = (run / "evaluation.md").read_text()
    assert "| s1 |" in table  # the full one
    assert "| PID (tuned on train-current) norm. return |" in table  # the second PID
    assert (run / "evaluation.csv").is_file() and (run / "learning_curve.png").is_file()
    assert (run / "episode.png").read_bytes()[:4] == b"\x89PNG"


def test_paper_configuration_adapts_the_parameter_noise(tmp_path):
    """uuv-paper's agent (SAC v1, fixed temperature) with the paper's parameter noise."""
    cfg = apply_overrides(
        get_preset("uuv-paper"),
        [
            f"log_dir={tmp_path}",
            "num_envs=2",
            "total_frames=1200",
            "frames_per_batch=100",
            "init_random_frames=100",
            "utd_ratio=0.1",
            "compile_env=false",
            "eval_every_frames=0",
            *SMALL,
        ],
    )
    trainer = Trainer(cfg)
    assert trainer.config.agent.version == "v1" and trainer.noise is not None
    before = [p.clone() for p in trainer.noise.policy.parameters()]
    summary = trainer.train()
    assert summary["episodes"] == 2  # one 500-step episode per vehicle, both truncated
    # one adaptation when the lockstep pair of episodes ended: sigma moved by exactly one factor
    sigma0, alpha = cfg.exploration.sigma_init, cfg.exploration.alpha
    assert trainer.noise.sigma in (
        pytest.approx(sigma0 * alpha),
        pytest.approx(sigma0 / alpha),
    )
    after = list(trainer.noise.policy.parameters())
    assert any(
        not torch.equal(a, b) for a, b in zip(before, after, strict=True)
    )  # a new perturbation was drawn
    sigma_log = (
        open(
            os.path.join(
                summary["run_dir"], "logs", "scalars", "train", "param_noise_sigma.csv"
            )
        )
        .read()
        .split()
    )
    assert len(sigma_log) == 12


def test_tensorboard_logging(tmp_path):
    # the optional `tensorboard` extra (in `dev`; the compatibility run installs `test` only)
    pytest.importorskip("tensorboard")
    cfg = _uuv(tmp_path, "tensorboard=true", "total_frames=160", "run_name=tb")
    Trainer(cfg).train()
    events = [
        f for _, _, files in os.walk(tmp_path / "tb" / "tensorboard") for f in files
    ]
    assert any(f.startswith("events.out.tfevents") for f in events)


def test_the_episode_tracker_reads_the_runs_error_scale(tmp_path):
    """``task.error_scale`` (C2) overridden: the tracked normalised return is the run's
    ``mean_t exp(-(C2 e_t)^2)``. Without a success bonus every step pays
    ``C1 exp(-(C2 e_t)^2)`` (the env's reward, computed apart from the tracker), so it is
    the episode's return over ``C1 x length``; the default C2 (10) would be far off."""
    cfg = _uuv(
        tmp_path,
        "task.error_scale=3",
        "task.success_bonus=0",
        "task.success_reward=add",
        "task.success_mode=continue",
        "task.max_episode_steps=40",
        "total_frames=320",
        "init_random_frames=320",
    )
    trainer = Trainer(cfg)
    assert trainer.tracker.error_scale == 3.0
    trainer.train()
    episodes = trainer.last_episodes
    assert len(episodes) == 8  # 4 vehicles x 80 steps, 40 a episode
    c1 = cfg.uuv_task.reward_scale
    for ep in episodes:
        expected = ep["return"] / (c1 * ep["length"])
        assert ep["norm_return"] == pytest.approx(expected, rel=1e-5)
        assert 0.0 < ep["rmse"]
