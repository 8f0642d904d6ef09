"""The Gymnasium view: registration (and the forms that work from a fresh interpreter), spaces,
the env checker, seeding, same numbers as the TorchRL stack, ``rgb_array`` frames."""

import os
import subprocess
import sys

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


# ------------------------------------------------------------------- fresh interpreters
def _fresh(code: str) -> subprocess.CompletedProcess:
    """Runs ``code`` in a new interpreter (nothing of this package imported before it)."""
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )


def test_the_documented_forms_work_from_a_fresh_interpreter():
    code = (
        "import sys, gymnasium\n"
        "assert 'torchrl_bier' not in sys.modules\n"
        "env = gymnasium.make('torchrl_bier:torchrl_bier/RexROV2-v0', scenario='s4')\n"
        "obs, _ = env.reset(seed=0)\n"
        "assert obs.shape == (126,) and env.spec.id == 'torchrl_bier/RexROV2-v0'\n"
        "import torchrl_bier\n"
        "gymnasium.register_envs(torchrl_bier)\n"
        "env = gymnasium.make('torchrl_bier/RexROV2-v0')\n"
        "print('ok', env.unwrapped.scenario_name if hasattr(env.unwrapped, "
        "'scenario_name') else '')\n"
    )
    done = _fresh(code)
    assert done.returncode == 0 and done.stdout.startswith("ok"), done.stderr


def test_gymnasium_loads_no_entry_point_so_the_bare_id_needs_the_import():
    """Why the README writes the ``module:`` form: Gymnasium 1.x loads no plugins."""
    done = _fresh(
        "import gymnasium\n"
        "try:\n"
        "    gymnasium.make('torchrl_bier/RexROV2-v0')\n"
        "except gymnasium.error.NamespaceNotFound:\n"
        "    print('namespace not found')\n"
    )
    assert done.returncode == 0 and "namespace not found" in done.stdout, done.stderr


# --------------------------------------------------------------------------- rendering
def test_rgb_array_frames_show_the_episode():
    env = gymnasium.make(GYM_ENV_ID, scenario="s3", render_mode="rgb_array")
    assert env.render_mode == "rgb_array"
    assert env.metadata["render_fps"] == 20  # one frame per 0.05 s control step
    env.reset(seed=0)
    first = env.render()
    assert first.dtype == np.uint8 and first.shape == (480, 640, 3)
    assert first.std() > 10  # a picture, not a blank canvas
    for _ in range(20):
        env.step(np.full(18, 0.5, dtype=np.float32))
    later = env.render()
    assert later.shape == first.shape and (later != first).mean() > 0.01
    env.close()


def test_rgb_array_check_env_and_errors(monkeypatch):
    env = RexROV2GymEnv(render_mode="rgb_array")
    with pytest.raises(RuntimeError, match="reset"):
        env.render()
    with pytest.warns(UserWarning):  # the checker's advice on unbounded boxes
        check_env(env)
    assert RexROV2GymEnv().render() is None  # no render mode, no frame
    with pytest.raises(
        ValueError, match=r"render_mode must be None .* \('rgb_array',\)"
    ):
        RexROV2GymEnv(render_mode="human")
    monkeypatch.setitem(sys.modules, "matplotlib.backends.backend_agg", None)
    with pytest.raises(ImportError, match=r"pip install \"torchrl-bier\[plots\]\""):
        RexROV2GymEnv(render_mode="rgb_array")


def test_record_video_writes_an_episode(tmp_path):
    pytest.importorskip("moviepy", reason="RecordVideo's own dependency (moviepy)")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(
        gymnasium.make(GYM_ENV_ID, render_mode="rgb_array", max_episode_steps=10),
        str(tmp_path),
        episode_trigger=lambda k: True,
        disable_logger=True,
    )
    env.reset(seed=0)
    truncated = False
    while not truncated:
        *_, truncated, _ = env.step(env.action_space.sample())
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 0
