"""The Gymnasium view: registration, spaces, the passive env checker, seeding, same numbers as the
TorchRL stack."""

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import torchrl_bier.envs  # noqa: F401  (registers the environment)
from torchrl_bier.envs import GYM_ENV_ID, make_uuv_env, register_envs
from torchrl_bier.envs.gym_env import RexROV2GymEnv


def test_registered_and_idempotent():
    register_envs()
    register_envs()
    assert GYM_ENV_ID == "torchrl_bier/RexROV2-v0"
    assert GYM_ENV_ID in gymnasium.registry


@pytest.mark.filterwarnings(
    "ignore::UserWarning"
)  # the checker's advice on unbounded/unnormalised boxes
def test_make_spaces_and_check_env():
    env = gymnasium.make(GYM_ENV_ID)
    assert env.observation_space.shape == (126,)
    assert env.action_space.shape == (18,)
    np.testing.assert_allclose(env.action_space.low, 0.025, rtol=1e-6)
    np.testing.assert_allclose(env.action_space.high, 3.338, rtol=1e-3)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert (
        obs.shape == (126,)
        and obs.dtype == np.float32
        and env.observation_space.contains(obs)
    )
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert isinstance(reward, float) and 0.0 < reward <= 40.0
    assert terminated is False and truncated is False
    assert info["errors"].shape == (6,) and info["applied_wrench"].shape == (6,)
    assert info["e_l2"] == pytest.approx(
        float(np.linalg.norm(info["errors"])), rel=1e-5
    )
    env.close()


def test_seeded_reset_reproduces_and_matches_the_torchrl_stack():
    env = gymnasium.make(GYM_ENV_ID, scenario="s3")
    poles = np.linspace(0.3, 2.5, 18).astype(np.float32)

    def run(seed):
        obs, _ = env.reset(seed=seed)
        seq = [obs]
        for _ in range(5):
            obs, *_ = env.step(poles)
            seq.append(obs)
        return np.stack(seq)

    a, b = run(7), run(7)
    np.testing.assert_array_equal(a, b)
    tenv = make_uuv_env("s3", num_envs=1, seed=7)
    td = tenv.reset()
    ref = [td["observation"][0].numpy()]
    for _ in range(5):
        td["action"] = torch.as_tensor(poles).reshape(1, 18)
        td = tenv.step(td)
        ref.append(td["next", "observation"][0].numpy())
        td = tenv.step_mdp(td)
    np.testing.assert_allclose(a, np.stack(ref), rtol=1e-6, atol=1e-6)


def test_truncates_after_the_episode_length_and_validates():
    env = RexROV2GymEnv(scenario="train", max_episode_steps=4)
    env.reset(seed=1)
    flags = [env.step(np.full(18, 3.3, dtype=np.float32))[3] for _ in range(4)]
    assert flags == [False, False, False, True]
    with pytest.raises(ValueError, match="18 poles"):
        env.step(np.ones(5))
    with pytest.raises(ValueError, match="render_mode"):
        RexROV2GymEnv(render_mode="human")


def test_module_prefixed_id_imports_and_registers():
    env = gymnasium.make("torchrl_bier.envs:torchrl_bier/RexROV2-v0", scenario="s4")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (126,) and env.spec.id == GYM_ENV_ID
    env.close()
