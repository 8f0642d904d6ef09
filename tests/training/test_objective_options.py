"""The training config reaches the success reading and the residual action mode; a = 0
trains from the PID."""

import pytest
import torch

from torchrl_bier.envs import evaluate_controller, fixed_pid_poles
from torchrl_bier.training import Trainer, apply_overrides, get_preset
from torchrl_bier.training.evaluation import evaluate_policy


def test_overrides_reach_the_success_mode_and_the_action_mode():
    cfg = apply_overrides(
        get_preset("uuv-quick"),
        ["task.success_mode=continue", "action_mode=residual", "residual_scale=0.7"],
    )
    assert (cfg.uuv_task.success_mode, cfg.action_mode, cfg.residual_scale) == (
        "continue",
        "residual",
        0.7,
    )
    with pytest.raises(ValueError, match="success_mode"):
        apply_overrides(get_preset("uuv-quick"), ["task.success_mode=forever"])
    with pytest.raises(ValueError, match="action_mode must be one of"):
        apply_overrides(get_preset("uuv-quick"), ["action_mode=delta"]).validate()
    with pytest.raises(ValueError, match="residual_scale"):
        apply_overrides(get_preset("uuv-quick"), ["residual_scale=-1"]).validate()


def test_the_untrained_residual_policy_is_the_tuned_pid(tmp_path):
    cfg = apply_overrides(
        get_preset("uuv-quick"),
        [
            "action_mode=residual",
            "task.success_mode=continue",
            "num_envs=2",
            "total_frames=200",
            "frames_per_batch=100",
            "init_random_frames=100",
            "progress=false",
            f"log_dir={tmp_path}",
        ],
    )
    trainer = Trainer(cfg)
    assert trainer.env.full_action_spec["action"].space.high.max() == 1.0
    assert trainer.env.base_env.success_mode == "continue"
    policy = evaluate_policy(
        trainer.agent.actor, cfg, num_episodes=8, seed=3, scenario="baseline"
    )
    pid = evaluate_controller(
        fixed_pid_poles(), scenario="baseline", num_episodes=8, seed=3
    )
    for key in ("norm_return_mean", "rmse_mean", "rmse_step_mean", "success_rate"):
        assert policy[key] == pytest.approx(pid[key], abs=1e-6), key
    # and training moves it off the PID (the stochastic policy explores around a = 0)
    trainer.train()
    with torch.no_grad():
        loc = trainer.agent.actor.module[0](trainer.env.reset())["loc"]
    assert loc.abs().max() > 0


@pytest.mark.parametrize(
    "preset, mode, action",
    [
        ("uuv-paper", "terminate", "absolute"),
        ("uuv-quick", "terminal_value", "residual"),
        ("uuv-study", "terminal_value", "residual"),
    ],
)
def test_each_uuv_preset_trains_under_its_documented_reading(preset, mode, action):
    cfg = get_preset(preset)
    assert (cfg.uuv_task.success_mode, cfg.action_mode) == (mode, action)
