"""The three success readings (UUVTaskConfig.success_mode): rewards, termination, and
the paper's sentence.

"The value of r_success was chosen in order to make sure that, for all trajectory lengths, the
maximum sum of returns is obtained only by stabilising the vehicle" (section V-A). The property
test below checks, over synthetic error sequences, which reading makes that true.
"""

import dataclasses

import gymnasium
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from torchrl_bier.envs import fixed_pid_poles, make_uuv_env
from torchrl_bier.envs.params import RexROV2Params
from torchrl_bier.envs.rexrov2 import RexROV2Env
from torchrl_bier.envs.scenarios import Scenario
from torchrl_bier.envs.task import SUCCESS_MODES, UUVTaskConfig, episode_rewards

P = RexROV2Params()
STILL = Scenario(
    name="still",
    setpoint=((0.0, 0.0),),
    orientation=((0.0, 0.0),),
    current_speed=((0.0, 0.0),),
)
HOLD = torch.tensor(
    [[0.0, 0.0, P.buoyancy - P.weight, 0.0, 0.0, 0.0]]
)  # cancels the net buoyancy


def _hold(
    mode: str, steps: int, *, horizon: int = 300, reset_counter_at: int | None = None
):
    env = RexROV2Env(
        num_envs=1,
        scenario=STILL,
        seed=0,
        max_episode_steps=horizon,
        task=UUVTaskConfig(success_mode=mode),
    )
    td = env.reset()
    rows = []
    for t in range(steps):
        if reset_counter_at is not None and t == reset_counter_at:
            env._state = (
                env.state._replace(  # the vehicle left the threshold for a step
                    in_threshold_steps=torch.zeros_like(env.state.in_threshold_steps)
                )
            )
        nxt = env.step(td.set("action", HOLD))["next"]
        rows.append(
            {
                k: nxt[k].item()
                for k in ("reward", "terminated", "truncated", "success", "step_count")
            }
        )
        if nxt["done"].item():
            break
    return rows


def test_terminate_pays_the_bonus_and_ends_at_success():
    rows = _hold("terminate", 300)
    assert (
        len(rows) == 100
        and rows[-1]["terminated"]
        and rows[-1]["reward"] == pytest.approx(1000.0)
    )
    assert all(39.9 < r["reward"] <= 40.0 for r in rows[:-1])


def test_terminal_value_pays_the_bonus_and_what_the_horizon_had_left():
    rows = _hold("terminal_value", 300, horizon=300)
    assert len(rows) == 100 and rows[-1]["terminated"] and not rows[-1]["truncated"]
    assert rows[-1]["reward"] == pytest.approx(1000.0 + 40.0 * (300 - 100))


@pytest.mark.parametrize("kernel", ["scalar", "tensor"])
def test_a_discounted_terminal_value_pays_the_discounted_sum_of_perfect_tracking(
    kernel,
):
    gamma, horizon = 0.99, 300
    env = RexROV2Env(
        num_envs=1,
        scenario=STILL,
        seed=0,
        max_episode_steps=horizon,
        kernel=kernel,
        task=UUVTaskConfig(success_mode="terminal_value", terminal_discount=gamma),
    )
    td = env.reset()
    for _ in range(horizon):
        nxt = env.step(td.set("action", HOLD))["next"]
        if nxt["done"].item():
            break
    left = horizon - nxt["step_count"].item()
    naive = sum(
        40.0 * gamma**k for k in range(1, left + 1)
    )  # perfect tracking after it
    assert left == 200 and nxt["terminated"].item()
    assert nxt["reward"].item() == pytest.approx(1000.0 + naive, rel=1e-6)
    assert (
        naive < 40.0 * gamma / (1 - gamma) < 40.0 * left
    )  # below the undiscounted value


def test_the_terminal_discount_is_checked():
    for bad in (0.0, 1.5, -0.1):
        with pytest.raises(ValueError, match="terminal_discount.*in \\(0, 1\\]"):
            UUVTaskConfig(terminal_discount=bad)


@pytest.mark.parametrize("success_reward", ["replace", "add"])
def test_continue_runs_the_horizon_and_pays_the_bonus_once_even_after_re_entering(
    success_reward,
):
    env_task = UUVTaskConfig(success_mode="continue", success_reward=success_reward)
    env = RexROV2Env(
        num_envs=1, scenario=STILL, seed=0, max_episode_steps=300, task=env_task
    )
    td = env.reset()
    rewards, done = [], []
    for t in range(300):
        if t == 150:
            env._state = env.state._replace(  # left the threshold: the counter restarts
                in_threshold_steps=torch.zeros_like(env.state.in_threshold_steps)
            )
        nxt = env.step(td.set("action", HOLD))["next"]
        rewards.append(nxt["reward"].item())
        done.append((nxt["terminated"].item(), nxt["truncated"].item()))
    extra = 40.0 if success_reward == "add" else 0.0
    assert rewards[99] == pytest.approx(1000.0 + extra, abs=0.1)
    # the run restarted at step 151 reaches 100 again at step 250: no second bonus
    assert max(rewards[100:]) <= 40.0
    assert not any(term for term, _ in done) and [trunc for _, trunc in done] == [
        False
    ] * 299 + [True]


def test_the_bonus_state_restarts_with_the_episode_and_survives_a_checkpoint():
    env = RexROV2Env(
        num_envs=1,
        scenario=STILL,
        seed=0,
        max_episode_steps=120,
        task=UUVTaskConfig(success_mode="continue"),
    )
    td = env.reset()
    for _ in range(110):
        td = env.step(td.set("action", HOLD))["next"]
    assert env.state.bonus_paid.all()
    clone = RexROV2Env(
        num_envs=1,
        scenario=STILL,
        seed=1,
        max_episode_steps=120,
        task=UUVTaskConfig(success_mode="continue"),
    )
    clone.load_state_dict(env.state_dict())
    assert clone.state.bonus_paid.all()
    env.reset()
    assert not env.state.bonus_paid.any()


@pytest.mark.parametrize("mode", SUCCESS_MODES)
@pytest.mark.parametrize("kernel", ["tensor", "scalar"])
def test_the_env_pays_what_the_naive_reference_says_on_closed_loop_episodes(
    mode, kernel
):
    """Both kernels, a real PID episode of each of 4 vehicles: rewards ==
    episode_rewards(errors)."""
    task = UUVTaskConfig(success_mode=mode, max_episode_steps=200)
    env = make_uuv_env(
        "train", num_envs=4, seed=5, task=task, kernel=kernel, dtype=torch.float64
    )
    td = env.reset()
    poles = fixed_pid_poles(torch.float64).expand(4, 18)
    errors, rewards = [], []
    live = torch.ones(4, dtype=torch.bool)
    for _ in range(200):
        td = env.step(td.set("action", poles))
        nxt = td["next"]
        errors.append(nxt["errors"].clone())
        rewards.append(
            torch.where(live, nxt["reward"][:, 0], torch.zeros(4, dtype=torch.float64))
        )
        live = live & ~nxt["done"][:, 0]
        td = env.step_mdp(td)
    ref, length = episode_rewards(torch.stack(errors, 1), task)
    got = torch.stack(rewards, 1)
    torch.testing.assert_close(got, ref, rtol=1e-9, atol=1e-6)
    if mode == "continue":
        assert (length == 200).all()
    else:
        assert (
            length < 200
        ).any()  # some vehicle succeeded and ended its episode (the PID settles ~140)


# ------------------------------------------------------------------------------------------------
# The paper's sentence, as a property of the reward rule
# ------------------------------------------------------------------------------------------------
SMALL = UUVTaskConfig(success_steps=10, max_episode_steps=60)


def _return(errors: np.ndarray, config: UUVTaskConfig, gamma: float) -> float:
    rewards, _ = episode_rewards(torch.tensor(errors, dtype=torch.float64), config)
    return float(
        (rewards * gamma ** torch.arange(rewards.shape[-1], dtype=torch.float64)).sum()
    )


def _never_succeeds(errors: np.ndarray, config: UUVTaskConfig) -> bool:
    run = 0
    for row in errors:
        run = run + 1 if (np.abs(row) <= config.success_threshold).all() else 0
        if run >= config.success_steps:
            return False
    return True


error_sequences = st.lists(
    st.lists(st.floats(0.0, 0.2, allow_nan=False), min_size=6, max_size=6),
    min_size=60,
    max_size=60,
).map(np.array)


@pytest.mark.parametrize("success_reward", ["replace", "add"])
@pytest.mark.parametrize("gamma", [1.0, 0.99])
@pytest.mark.parametrize("mode", ["continue", "terminal_value"])
@settings(max_examples=40, deadline=None)
@given(errors=error_sequences, switch=st.integers(0, 50))
def test_stabilising_from_any_step_beats_every_trajectory_that_does_not(
    mode, gamma, success_reward, errors, switch
):
    """Replacing a non-succeeding trajectory's tail (from any step) by stabilisation
    raises its return."""
    cfg = dataclasses.replace(SMALL, success_mode=mode, success_reward=success_reward)
    if not _never_succeeds(errors, cfg):
        return
    stabilised = errors.copy()
    stabilised[switch:] = (
        0.0  # on the set point from ``switch`` on: success 10 steps later (switch <= 50)
    )
    assert _return(stabilised, cfg, gamma) > _return(errors, cfg, gamma)


@pytest.mark.parametrize("gamma", [1.0, 0.99])
def test_the_literal_reading_pays_more_for_hovering_outside_the_threshold(gamma):
    """The counter-example to the sentence under "terminate": hover at 1.02 chi rather
    than stabilise."""
    cfg = dataclasses.replace(SMALL, success_mode="terminate")
    hover = np.zeros((60, 6))
    hover[:, 0] = 1.02 * cfg.success_threshold  # never in the threshold, ~31 a step
    stabilise = np.zeros((60, 6))
    assert _never_succeeds(hover, cfg) and not _never_succeeds(stabilise, cfg)
    assert _return(hover, cfg, gamma) > _return(stabilise, cfg, gamma)
    for mode in (
        "continue",
        "terminal_value",
    ):  # and the two other readings rank them the right way
        other = dataclasses.replace(cfg, success_mode=mode)
        assert _return(stabilise, other, gamma) > _return(hover, other, gamma)


def test_episode_rewards_validates_and_the_config_names_the_allowed_modes():
    with pytest.raises(ValueError, match="success_mode.*terminate"):
        UUVTaskConfig(success_mode="end")
    with pytest.raises(ValueError, match="max_episode_steps"):
        episode_rewards(torch.zeros(61, 6), SMALL)


def test_gymnasium_env_follows_the_reading():
    env = gymnasium.make(
        "torchrl_bier/RexROV2-v0",
        scenario="s1",
        task=UUVTaskConfig(success_mode="continue"),
    )
    env.reset(seed=0)
    poles = fixed_pid_poles().numpy()
    steps, succeeded = 0, False
    while True:
        _, _, terminated, truncated, info = env.step(poles)
        steps += 1
        succeeded |= bool(info["success"])
        assert not terminated
        if truncated:
            break
    assert steps == 500 and succeeded
    env = gymnasium.make(
        "torchrl_bier/RexROV2-v0",
        scenario="s1",
        task=UUVTaskConfig(success_mode="terminal_value"),
    )
    env.reset(seed=0)
    for steps in range(1, 501):  # noqa: B007 (the step count is read after the loop)
        _, reward, terminated, truncated, info = env.step(poles)
        if terminated or truncated:
            break
    assert (
        terminated
        and info["success"]
        and reward == pytest.approx(1000.0 + 40.0 * (500 - steps))
    )
