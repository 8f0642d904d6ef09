"""The observation options (a longer history, the PID's integral) and the privileged entry."""

import math

import pytest
import torch

from torchrl_bier.envs import make_uuv_env
from torchrl_bier.envs.baseline import fixed_pid_poles
from torchrl_bier.envs.observation import (
    OBSERVATION_SIZE,
    STATE_SIZE,
    UUVObservation,
    extended_state_size,
)
from torchrl_bier.envs.params import RexROV2Params
from torchrl_bier.envs.privileged import PRIVILEGED_SIZE, privileged_vector

OBS = OBSERVATION_SIZE


def _rollout(steps=6, **options):
    env = make_uuv_env("s3", num_envs=3, seed=1, action_mode="residual", **options)
    torch.manual_seed(0)
    td = env.rollout(steps, break_when_any_done=False)
    return env, td


def test_the_default_observation_is_unchanged_by_the_options_code():
    _, plain = _rollout()
    _, explicit = _rollout(
        observation_frames=2, observation_integral=False, privileged_state=False
    )
    assert plain["next", "observation"].shape[-1] == STATE_SIZE
    assert torch.equal(plain["next", "observation"], explicit["next", "observation"])
    assert "privileged" not in plain.keys()


@pytest.mark.parametrize("frames", [3, 5])
def test_the_history_holds_the_earlier_observations(frames):
    env, td = _rollout(observation_frames=frames)
    _, plain = _rollout()
    width = extended_state_size(frames)
    assert width == STATE_SIZE + OBS * (frames - 2)
    assert env.observation_spec["observation"].shape == (3, width)
    obs = torch.cat(
        [td["observation"][:, :1], td["next", "observation"]], 1
    )  # s_0..s_T
    # the paper's part is the default env's state, bitwise
    assert torch.equal(
        td["next", "observation"][..., :STATE_SIZE], plain["next", "observation"]
    )
    o = obs[..., :OBS]  # o_0 .. o_T
    for t in range(obs.shape[1]):
        earlier = obs[:, t, STATE_SIZE:].reshape(3, frames - 2, OBS)
        for k in range(frames - 2):  # o_{t-2-k}, o_0 before the start
            assert torch.equal(earlier[:, k], o[:, max(t - 2 - k, 0)]), (t, k)


def test_the_integral_is_the_pid_state_scaled_per_dof():
    env, td = _rollout(observation_integral=True, normalize_observation=True)
    obs = td["next", "observation"]
    assert obs.shape[-1] == STATE_SIZE + 6
    # independent scale: k_i = m / (tau_1 tau_2 tau_3) of the base poles, over the limit
    params = RexROV2Params()
    tau = fixed_pid_poles(torch.float64).reshape(6, 3)
    inertia = torch.tensor(params.effective_inertia.copy(), dtype=torch.float64)
    limit = torch.tensor(params.max_axis_wrench.copy(), dtype=torch.float64)
    scale = (inertia / tau.prod(-1) / limit).to(obs.dtype)
    expected = td["next", "pid_integral"] * scale
    torch.testing.assert_close(obs[..., -6:], expected, rtol=1e-6, atol=0)
    assert bool((td["next", "pid_integral"] != 0).any())
    assert torch.equal(
        td["observation"][:, 0, -6:], torch.zeros(3, 6)
    )  # a reset: z = 0


def test_the_privileged_entry_is_the_body_frame_current_and_the_set_point():
    env, td = _rollout(privileged_state=True)
    priv = td["next", "privileged"]
    assert priv.shape == (3, 6, PRIVILEGED_SIZE)
    assert env.observation_spec["privileged"].shape == (3, PRIVILEGED_SIZE)
    euler = td["next", "eta"][..., 3:6].double()
    body = priv[..., :3].double()
    # rotate back with an independent Rz Ry Rx product
    phi, theta, psi = euler.unbind(-1)

    def rot(axis, a):
        c, s = torch.cos(a), torch.sin(a)
        one, zero = torch.ones_like(a), torch.zeros_like(a)
        rows = {
            "x": [[one, zero, zero], [zero, c, -s], [zero, s, c]],
            "z": [[c, -s, zero], [s, c, zero], [zero, zero, one]],
            "y": [[c, zero, s], [zero, one, zero], [-s, zero, c]],
        }[axis]
        return torch.stack([torch.stack(r, -1) for r in rows], -2)

    r = rot("z", psi) @ rot("y", theta) @ rot("x", phi)
    ned = (r @ body.unsqueeze(-1)).squeeze(-1)
    torch.testing.assert_close(
        ned, td["next", "current_ned"].double(), rtol=1e-5, atol=1e-6
    )
    assert torch.equal(priv[..., 3:], td["next", "setpoint"])
    # the privileged entry is not part of the observation
    _, plain = _rollout()
    assert torch.equal(td["next", "observation"], plain["next", "observation"])


def test_privileged_vector_of_a_yawed_vehicle():
    eta = torch.tensor([0.0, 0.0, 0.0, 0.0, 0.0, -math.pi / 2])  # heading west
    v = privileged_vector(eta, torch.tensor([0.0, 1.0, 0.0]), torch.tensor([0.2]))
    torch.testing.assert_close(
        v, torch.tensor([-1.0, 0.0, 0.0, 0.2]), atol=1e-6, rtol=0
    )


def test_the_options_are_checked():
    with pytest.raises(ValueError, match="frames"):
        UUVObservation(frames=1)
    with pytest.raises(ValueError, match="integral_scale"):
        UUVObservation(integral_scale=[1.0] * 5)
    with pytest.raises(ValueError, match="integral_scale"):
        UUVObservation(integral_scale=[0.0] * 6)
