"""RexROV2Env(terminate_on_success=False): the full-horizon evaluation env keeps going
after success."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from torchrl_bier.envs import make_uuv_env
from torchrl_bier.envs.params import RexROV2Params
from torchrl_bier.envs.rexrov2 import RexROV2Env
from torchrl_bier.envs.scenarios import Scenario
from torchrl_bier.envs.task import UUVTaskConfig

P = RexROV2Params()
STILL = Scenario(
    name="still",
    setpoint=((0.0, 0.0),),
    orientation=((0.0, 0.0),),
    current_speed=((0.0, 0.0),),
)
HOLD = torch.tensor(
    [0.0, 0.0, P.buoyancy - P.weight, 0.0, 0.0, 0.0]
)  # cancels the net buoyancy (FRD z down)
ROLL = HOLD + torch.tensor([0.0, 0.0, 0.0, 600.0, 0.0, 0.0])


def _run(env, action, steps):
    td = env.reset()
    keys = (
        "reward",
        "success",
        "terminated",
        "truncated",
        "done",
        "in_threshold_steps",
    )
    hist = {k: [] for k in keys}
    for _ in range(steps):
        td = env.step(td.set("action", action))["next"]
        for k in keys:
            hist[k].append(td[k][:, 0].clone())
    return {k: torch.stack(v, 1) for k, v in hist.items()}


@pytest.mark.parametrize("success_reward", ["replace", "add"])
def test_no_termination_after_success_bonus_once_truncation_at_the_horizon(
    success_reward,
):
    task = UUVTaskConfig(success_reward=success_reward)
    env = RexROV2Env(
        num_envs=2,
        scenario=STILL,
        seed=0,
        max_episode_steps=130,
        terminate_on_success=False,
        task=task,
    )
    h = _run(env, torch.stack([HOLD, ROLL]), 130)
    assert not h["terminated"].any()
    # vehicle 0 holds still: success from step 100 on (the condition holds), the episode goes on
    assert h["in_threshold_steps"][0].tolist() == list(range(1, 131))
    assert not h["success"][0, :99].any() and h["success"][0, 99:].all()
    assert not h["done"][0, :129].any() and h["truncated"][0, 129] and h["done"][0, 129]
    # the bonus is paid once, on the 100th in-threshold step; the other steps pay the
    # tracking reward
    r = h["reward"][0]
    bonus = r[99].item() - (40.0 if success_reward == "add" else 0.0)
    assert bonus == pytest.approx(1000.0, abs=0.1)
    others = torch.cat([r[:99], r[100:]])
    assert (others <= 40.0).all() and (others > 39.9).all()
    # vehicle 1 rolls away: never succeeds, truncated at the horizon
    assert not h["success"][1].any() and h["truncated"][1].tolist() == [False] * 129 + [
        True
    ]


def test_the_dynamics_do_not_depend_on_the_flag():
    a = make_uuv_env("s2", num_envs=3, seed=7, terminate_on_success=True)
    b = make_uuv_env("s2", num_envs=3, seed=7, terminate_on_success=False)
    ta, tb = a.reset(), b.reset()
    poles = torch.full((3, 18), 0.5)
    for _ in range(
        200
    ):  # past success of these episodes: a terminating env keeps simulating if stepped
        ta, tb = a.step(ta.set("action", poles)), b.step(tb.set("action", poles))
        for k in ("eta", "nu", "errors", "in_threshold_steps", "success"):
            torch.testing.assert_close(ta["next", k], tb["next", k])
        ta, tb = a.step_mdp(ta), b.step_mdp(tb)
    assert tb["success"].any()  # the comparison went past a success step


def test_specs_and_validation():
    check_env_specs(
        RexROV2Env(num_envs=2, scenario="s1", seed=0, terminate_on_success=False)
    )
    assert RexROV2Env(num_envs=1).terminate_on_success
    with pytest.raises(TypeError, match="terminate_on_success"):
        RexROV2Env(num_envs=1, terminate_on_success=1)
