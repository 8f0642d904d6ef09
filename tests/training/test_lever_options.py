"""The lever options of a run (observation, privileged critic, CAPS, mixture): their keys,
checks, and that training, checkpoints, shipped policies and evaluation agree on them."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_bier.training import Trainer, apply_overrides, get_preset
from torchrl_bier.training.config import ConfigError, TrainConfig
from torchrl_bier.training.evaluation import evaluate_policy
from torchrl_bier.training.policies import export_policy, load_shipped_policy
from torchrl_bier.training.tasks import make_task_env, uuv_env_kwargs

LEVERS = [
    "observation_frames=3",
    "observation_integral=true",
    "agent.privileged_critic=true",
    "agent.caps_temporal=0.1",
    "agent.caps_spatial=0.2",
    "agent.caps_sigma=0.02",
    "scenario=train-mixture",
]
SMALL = [
    "agent.num_cells=16,16",
    "progress=false",
    "agent.batch_size=16",
    "eval_every_frames=0",
    "buffer.capacity=1000",
    "buffer.optimistic_capacity=100",
    "buffer.reward_window=100",
    "num_envs=2",
    "total_frames=200",
    "frames_per_batch=100",
    "init_random_frames=100",
]


def test_the_overrides_set_the_options_and_the_defaults_are_off():
    default = get_preset("uuv-quick")
    assert (default.observation_frames, default.observation_integral) == (2, False)
    assert not default.agent.privileged_critic
    assert default.agent.caps_temporal == default.agent.caps_spatial == 0.0
    cfg = apply_overrides(default, LEVERS).validate()
    assert (cfg.observation_frames, cfg.observation_integral) == (3, True)
    assert cfg.agent.privileged_critic and cfg.scenario == "train-mixture"
    assert (cfg.agent.caps_temporal, cfg.agent.caps_spatial) == (0.1, 0.2)
    assert cfg.agent.caps_sigma == 0.02
    kwargs = uuv_env_kwargs(cfg)
    assert kwargs["observation_frames"] == 3 and kwargs["observation_integral"]
    # a configuration saved before the options existed loads with them off
    old = default.to_dict()
    for key in ("observation_frames", "observation_integral"):
        del old[key]
    for key in ("privileged_critic", "caps_temporal", "caps_spatial", "caps_sigma"):
        del old["agent"][key]
    assert TrainConfig.from_dict(old) == default


@pytest.mark.parametrize(
    "overrides, match",
    [
        (["observation_frames=1"], "observation_frames"),
        (["task=Hopper-v5", "observation_integral=true"], "observation_integral"),
        (["task=Hopper-v5", "agent.privileged_critic=true"], "privileged_critic"),
        (["buffer.kind=per", "agent.action_prior=0", "agent.caps_temporal=1"], "per"),
        (["agent.caps_sigma=0"], "caps_sigma"),
    ],
)
def test_invalid_options_are_refused_naming_the_key(overrides, match):
    with pytest.raises(ConfigError, match=match):
        apply_overrides(get_preset("uuv-quick"), overrides).validate()


def test_a_run_with_every_lever_trains_ships_evaluates_and_resumes(tmp_path):
    cfg = apply_overrides(
        get_preset("uuv-quick"),
        [f"log_dir={tmp_path}", "run_name=r", *SMALL, *LEVERS],
    )
    trainer = Trainer(cfg)
    width = 126 + 42 + 6
    assert trainer.env.observation_spec["observation"].shape[-1] == width
    trainer.train()
    # the buffer holds the privileged entries with each transition
    sample = trainer.buffer.sample()
    assert sample["privileged"].shape[-1] == 4
    assert sample["next", "privileged"].shape[-1] == 4
    folder = tmp_path / "policies"
    export_policy(str(tmp_path / "r" / "checkpoint.pt"), "lev", folder=str(folder))
    actor, config, _ = load_shipped_policy("lev", folder=str(folder))
    assert config.observation_frames == 3 and config.observation_integral
    assert actor.in_keys == ["observation"]
    obs = torch.randn(4, width)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        act = actor(TensorDict({"observation": obs}, [4]))["action"]
        ref = trainer.agent.actor(TensorDict({"observation": obs}, [4]))["action"]
    assert torch.equal(act, ref)
    # evaluation builds the observation the policy was trained with (and no privileged)
    env = make_task_env(config, num_envs=1, seed=0)
    assert env.observation_spec["observation"].shape[-1] == width
    metrics = evaluate_policy(actor, config, num_episodes=1, seed=5, scenario="s1")
    assert 0.0 < metrics["norm_return_mean"] <= 1.0
    # the checkpoint resumes into the same agent (critics widened by the privileged state)
    resumed = Trainer(cfg, resume=True)
    assert resumed.frames == 200
    for a, b in zip(
        resumed.agent.loss_module.parameters(),
        trainer.agent.loss_module.parameters(),
        strict=True,
    ):
        assert torch.equal(a, b)
