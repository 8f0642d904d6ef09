"""RexROV2Env: TorchRL contract, task logic, partial resets, seeding, sub-step
convergence, robustness."""

import math

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from torchrl_bier.envs.convergence import closed_loop_episode
from torchrl_bier.envs.geometry import wrap_angle
from torchrl_bier.envs.params import RexROV2Params
from torchrl_bier.envs.rexrov2 import DEFAULT_SUBSTEPS, RexROV2Env, plant_step
from torchrl_bier.envs.scenarios import Scenario
from torchrl_bier.envs.task import (
    UUVTaskConfig,
    tracking_reward,
    update_in_threshold_steps,
)

P = RexROV2Params()
KEYS6 = ("eta", "nu", "errors", "applied_wrench")
#: a vehicle at rest, level, in still water, with a zero set point: zero errors if held in place
STILL = Scenario(
    name="still",
    setpoint=((0.0, 0.0),),
    orientation=((0.0, 0.0),),
    current_speed=((0.0, 0.0),),
)
HOLD = torch.tensor(
    [0.0, 0.0, P.buoyancy - P.weight, 0.0, 0.0, 0.0]
)  # cancels the net buoyancy (FRD z down)


@pytest.mark.parametrize(
    "num_envs,dtype", [(1, torch.float32), (5, torch.float32), (3, torch.float64)]
)
def test_check_env_specs(num_envs, dtype):
    env = RexROV2Env(num_envs=num_envs, scenario="s6", seed=0, dtype=dtype)
    check_env_specs(env)
    td = env.rollout(4)
    assert td.batch_size == (num_envs, 4)
    for k in KEYS6:
        assert td["next", k].shape == (num_envs, 4, 6) and td["next", k].dtype == dtype
    for k in ("setpoint", "e_l2", "reward"):
        assert td["next", k].shape == (num_envs, 4, 1)
    for k in ("done", "terminated", "truncated", "success"):
        assert td["next", k].dtype == torch.bool
    assert (
        td["next", "step_count"].dtype == torch.int64
        and td["next", "in_threshold_steps"].dtype == torch.int64
    )
    assert env.action_spec.shape == (num_envs, 6)


def test_reset_initial_conditions():
    env = RexROV2Env(num_envs=256, scenario="train", seed=1)
    td = env.reset()
    eta, nu = td["eta"], td["nu"]
    assert (eta[:, :2] == 0).all() and (eta[:, 2] == 40.0).all()
    assert (eta[:, 3:].abs() <= math.pi / 4 + 1e-6).all() and eta[:, 3:].std() > 0.3
    assert (nu == 0).all() and (td["applied_wrench"] == 0).all()
    assert ((td["setpoint"] >= 0.1 - 1e-7) & (td["setpoint"] <= 0.5 + 1e-7)).all()
    expected_err = torch.cat([-td["setpoint"], torch.zeros(256, 2), eta[:, 3:]], -1)
    torch.testing.assert_close(td["errors"], expected_err)
    torch.testing.assert_close(td["e_l2"], expected_err.norm(dim=-1, keepdim=True))
    assert (td["step_count"] == 0).all() and (td["in_threshold_steps"] == 0).all()
    assert not td["done"].any() and not td["success"].any()


def test_step_outputs_are_consistent():
    env = RexROV2Env(num_envs=8, scenario="s3", seed=2)
    td = env.reset()
    g = torch.Generator().manual_seed(0)
    for _ in range(30):
        td = env.step(td.set("action", torch.randn(8, 6, generator=g) * 2000))["next"]
    eta, nu = td["eta"], td["nu"]
    assert (eta[:, 3:] > -math.pi).all() and (eta[:, 3:] <= math.pi).all()
    err = torch.cat([nu[:, :1] - td["setpoint"], nu[:, 1:3], eta[:, 3:]], -1)
    torch.testing.assert_close(td["errors"], err)
    torch.testing.assert_close(
        td["reward"],
        40.0 * torch.exp(-((10.0 * td["errors"].norm(dim=-1, keepdim=True)) ** 2)),
    )
    assert (td["step_count"] == 30).all()


def test_base_env_is_the_plant_step_of_the_pure_functions():
    env = RexROV2Env(num_envs=3, scenario="s2", seed=4, dtype=torch.float64)
    td = env.reset()
    eta, nu, om = (
        td["eta"].clone(),
        td["nu"].clone(),
        torch.zeros(3, 6, dtype=torch.float64),
    )
    cur = td["current_ned"].clone()
    g = torch.Generator().manual_seed(1)
    for _ in range(5):
        a = torch.randn(3, 6, generator=g, dtype=torch.float64) * 1000
        td = env.step(td.set("action", a))["next"]
        eta, nu, om, w = plant_step(
            eta,
            nu,
            om,
            a,
            cur,
            P.tensors(dtype=torch.float64),
            dt=0.05,
            substeps=DEFAULT_SUBSTEPS,
            time_constant=0.05,
        )
        torch.testing.assert_close(td["applied_wrench"], w)
    torch.testing.assert_close(td["nu"], nu)
    torch.testing.assert_close(
        td["eta"], torch.cat([eta[:, :3], wrap_angle(eta[:, 3:])], -1)
    )


def test_scripted_error_sequences_counter_and_reward():
    cfg = UUVTaskConfig()
    seq = [0.01, 0.02, 0.2, 0.0, 0.049, 0.05, 0.0501, 0.0]
    counter, counts = torch.zeros(1, 1, dtype=torch.int64), []
    for e in seq:
        errors = torch.zeros(1, 6)
        errors[0, 4] = -e  # any component, either sign
        counter = update_in_threshold_steps(errors, counter, cfg.success_threshold)
        counts.append(int(counter))
    assert counts == [1, 2, 0, 1, 2, 3, 0, 1]
    e = torch.tensor([0.0, 0.05, 0.1, 1.0])
    success = torch.tensor([False, False, True, False])
    tracking = [40.0, 40 * math.exp(-0.25), 40 * math.exp(-1.0), 40 * math.exp(-100)]
    # the paper (default): the success step pays the bonus instead of the tracking reward
    replace = [
        x if not s else 1000.0 for x, s in zip(tracking, success.tolist(), strict=True)
    ]
    torch.testing.assert_close(tracking_reward(e, success, cfg), torch.tensor(replace))
    # the additive reading, on request
    add = [x + 1000.0 * s for x, s in zip(tracking, success.tolist(), strict=True)]
    torch.testing.assert_close(
        tracking_reward(e, success, UUVTaskConfig(success_reward="add")),
        torch.tensor(add),
    )
    # a scripted error sequence through the counter into the reward: success on the 3rd
    # in-threshold step
    cfg3 = UUVTaskConfig(success_steps=3, success_bonus=7.0)
    seq = torch.tensor([0.01, 0.2, 0.01, 0.02, 0.03, 0.04])
    counter, paid = torch.zeros(1, 1, dtype=torch.int64), []
    for x in seq:
        errors = torch.zeros(1, 6)
        errors[0, 0] = x
        counter = update_in_threshold_steps(errors, counter, cfg3.success_threshold)
        paid.append(
            float(
                tracking_reward(errors.norm(dim=-1, keepdim=True), counter >= 3, cfg3)
            )
        )
    ref = [40 * math.exp(-((10 * float(x)) ** 2)) for x in seq]
    ref[4] = ref[5] = 7.0  # the counter reaches 3 at step 5 and stays >= 3
    assert paid == pytest.approx(ref, rel=1e-6)


def test_success_reward_is_validated():
    with pytest.raises(ValueError, match="success_reward"):
        UUVTaskConfig(success_reward="sum")
    assert UUVTaskConfig(success_reward="add").success_reward == "add"


@pytest.mark.parametrize("success_reward", ["replace", "add"])
def test_success_after_100_in_threshold_steps_pays_bonus_and_terminates(success_reward):
    env = RexROV2Env(
        num_envs=2,
        scenario=STILL,
        seed=0,
        task=UUVTaskConfig(success_reward=success_reward),
    )
    td = env.reset()
    action = torch.stack(
        [HOLD, HOLD + torch.tensor([0.0, 0.0, 0.0, 600.0, 0.0, 0.0])]
    )  # env 1 rolls away
    rewards, dones = [], []
    for _ in range(100):
        td = env.step(td.set("action", action))["next"]
        rewards.append(td["reward"])
        dones.append(td["terminated"])
    r, d = torch.stack(rewards, 1)[..., 0], torch.stack(dones, 1)[..., 0]
    assert td["in_threshold_steps"][0].item() == 100 and td["success"][0].item()
    if (
        success_reward == "replace"
    ):  # the paper: r_success = 1000 on the success step, nothing else
        assert r[0, -1].item() == 1000.0
    # near-zero error (the rotors spin up from rest: a few mm/s of heave at first):
    # about C1 + bonus
    else:
        assert 1039.9 < r[0, -1].item() <= 1040.0
    assert (r[0, :-1] <= 40.0).all() and (r[0, :-1] > 39.9).all()
    assert (
        d[0, -1]
        and not d[0, :-1].any()
        and td["done"][0].item()
        and not td["truncated"][0].item()
    )
    assert (
        not d[1].any()
        and td["in_threshold_steps"][1].item() < 100
        and not td["success"][1].item()
    )


def test_truncation_after_max_episode_steps_and_auto_reset():
    env = RexROV2Env(num_envs=2, scenario="train", seed=0, max_episode_steps=3)
    td = env.rollout(7, break_when_any_done=False)
    assert td["next", "step_count"][0, :, 0].tolist() == [1, 2, 3, 1, 2, 3, 1]
    assert td["next", "truncated"][0, :, 0].tolist() == [False, False, True] * 2 + [
        False
    ]
    assert not td["next", "terminated"].any()
    torch.testing.assert_close(td["next", "done"], td["next", "truncated"])
    # after the automatic reset the vehicle is back at its initial depth and at rest
    assert td["eta"][0, 3, 2].item() == 40.0 and (td["nu"][0, 3] == 0).all()


def test_partial_reset_only_touches_the_masked_envs():
    env = RexROV2Env(num_envs=3, scenario="train", seed=5)
    td = env.reset()
    for _ in range(10):
        td = env.step(td.set("action", torch.full((3, 6), 300.0)))["next"]
    before = td.clone()
    td.set("_reset", torch.tensor([[False], [True], [False]]))
    out = env.reset(td)
    for k in (
        "eta",
        "nu",
        "errors",
        "setpoint",
        "step_count",
        "current_ned",
        "applied_wrench",
    ):
        torch.testing.assert_close(out[k][[0, 2]], before[k][[0, 2]])
    assert (
        out["step_count"][1].item() == 0
        and (out["nu"][1] == 0).all()
        and out["eta"][1, 2].item() == 40.0
    )
    assert (out["applied_wrench"][1] == 0).all()
    assert not torch.equal(out["setpoint"][1], before["setpoint"][1])
    # the internal state followed: stepping continues envs 0 and 2 from where they were
    nxt = env.step(out.set("action", torch.full((3, 6), 300.0)))["next"]
    assert nxt["step_count"][:, 0].tolist() == [11, 1, 11]


def test_seeds_reproduce_rollouts():
    def roll(seed):
        env = RexROV2Env(num_envs=4, scenario="s6", seed=seed)
        torch.manual_seed(
            123
        )  # rand_action uses the global RNG; the env uses its own generator
        return env.rollout(20)

    a, b, c = roll(7), roll(7), roll(8)
    for k in ("eta", "nu", "errors", "current_ned", "setpoint"):
        torch.testing.assert_close(a["next", k], b["next", k], rtol=0, atol=0)
    assert not torch.equal(a["next", "setpoint"], c["next", "setpoint"])
    env = RexROV2Env(num_envs=4, scenario="train", seed=0)
    s1 = env.reset()["setpoint"]
    env.set_seed(0)
    torch.testing.assert_close(env.reset()["setpoint"], s1, rtol=0, atol=0)


def test_global_rng_untouched_by_env():
    torch.manual_seed(0)
    x = torch.rand(3)
    torch.manual_seed(0)
    env = RexROV2Env(num_envs=4, scenario="s6", seed=1)
    env.reset()
    env.step(TensorDict({"action": torch.zeros(4, 6)}, [4]))
    torch.testing.assert_close(torch.rand(3), x)


def test_float64_on_request_agrees_with_float32():
    e32 = RexROV2Env(num_envs=4, scenario="train", seed=9)
    e64 = RexROV2Env(num_envs=4, scenario="train", seed=9, dtype=torch.float64)
    t32, t64 = e32.reset(), e64.reset()
    a = torch.full((4, 6), 500.0)
    for _ in range(50):
        t32 = e32.step(t32.set("action", a))["next"]
        t64 = e64.step(t64.set("action", a.double()))["next"]
    assert t64["nu"].dtype == torch.float64
    torch.testing.assert_close(t32["nu"].double(), t64["nu"], atol=1e-4, rtol=1e-4)


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(num_envs=0), "num_envs"),
        (dict(substeps=0), "substeps"),
        (dict(dt=0.0), "dt"),
        (dict(dt=-0.05), "dt"),
        (dict(max_episode_steps=0), "max_episode_steps"),
        (dict(success_steps=0), "success_steps"),
        (dict(success_threshold=0.0), "success_threshold"),
        (dict(dtype=torch.float16), "dtype"),
        (dict(scenario="s9"), "scenario"),
    ],
)
def test_bad_arguments_raise_value_error(kwargs, name):
    with pytest.raises(ValueError, match=name):
        RexROV2Env(**kwargs)


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(num_envs=2.5), "num_envs"),
        (dict(substeps=True), "substeps"),
        (dict(params="x"), "params"),
        (dict(task=1), "task"),
    ],
)
def test_arguments_of_the_wrong_type_raise_type_error(kwargs, name):
    with pytest.raises(TypeError, match=name):
        RexROV2Env(**kwargs)


def test_default_substeps_converge():
    """DEFAULT_SUBSTEPS keeps a whole closed-loop episode within 1e-6 (relative, per
    state component, scaled by its largest magnitude over the episode) of the converged
    integration; one fewer does not.

    The converged error is estimated by Richardson extrapolation (RK4: err(S) ~ 16/15 |x_S - x_2S|);
    ``benchmarks/bench_dynamics.py`` checks the same against a 100x finer integration directly.
    """
    runs = {
        s: closed_loop_episode(s)
        for s in (DEFAULT_SUBSTEPS - 1, DEFAULT_SUBSTEPS, 2 * DEFAULT_SUBSTEPS)
    }
    scale = runs[2 * DEFAULT_SUBSTEPS].abs().amax(dim=(0, 1))

    def rel_err(a, b):
        return (
            float(((runs[a] - runs[b]).abs().amax(dim=(0, 1)) / scale).max()) * 16 / 15
        )

    assert rel_err(DEFAULT_SUBSTEPS, 2 * DEFAULT_SUBSTEPS) < 1e-6
    assert rel_err(DEFAULT_SUBSTEPS - 1, DEFAULT_SUBSTEPS) > 1e-6


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    wrench=st.lists(st.floats(-1e5, 1e5, allow_nan=False), min_size=6, max_size=6),
    flip=st.integers(1, 30),
    speed=st.floats(0.0, 1.0),
    h=st.floats(-math.pi, math.pi),
    j=st.floats(-math.pi / 2, math.pi / 2),
    setpoint=st.floats(0.0, 1.0),
)
def test_no_nan_for_any_action_and_current(wrench, flip, speed, h, j, setpoint):
    sc = Scenario(
        name="prop",
        setpoint=((setpoint, setpoint),),
        current_speed=((speed, speed),),
        current_horizontal_angle=((h, h),),
        current_vertical_angle=((j, j),),
    )
    env = RexROV2Env(num_envs=2, scenario=sc, seed=0)
    td = env.reset()
    a = torch.tensor(wrench, dtype=torch.float32).expand(2, 6).clone()
    a[1] = -a[1]
    for t in range(60):
        td = env.step(td.set("action", a if (t // flip) % 2 == 0 else -a))["next"]
        for k in ("eta", "nu", "errors", "applied_wrench", "reward", "e_l2"):
            assert torch.isfinite(td[k]).all(), (k, t)
    assert (
        td["applied_wrench"].abs() <= torch.tensor(P.max_axis_wrench).sum() * 3
    ).all()


def test_state_dict_round_trip_continues_the_same_trajectories():
    env = RexROV2Env(num_envs=3, scenario="s6", seed=11)
    td = env.reset()
    a = torch.full((3, 6), 400.0)
    for _ in range(5):
        td = env.step(td.set("action", a))["next"]
    sd = env.state_dict()
    cont = [env.step(td.set("action", a))["next"]["nu"].clone()]
    cont.append(env.reset()["setpoint"].clone())  # uses the generator
    other = RexROV2Env(num_envs=3, scenario="s6", seed=999)
    other.reset()
    other.load_state_dict(sd)
    td2 = TensorDict({"action": a}, [3])
    torch.testing.assert_close(other.step(td2)["next", "nu"], cont[0], rtol=0, atol=0)
    torch.testing.assert_close(other.reset()["setpoint"], cont[1], rtol=0, atol=0)
    with pytest.raises(RuntimeError, match="num_envs"):
        RexROV2Env(num_envs=2, seed=0).load_state_dict(sd)


def test_task_reflects_overrides():
    env = RexROV2Env(
        num_envs=1, max_episode_steps=7, success_steps=3, success_threshold=0.1, seed=0
    )
    assert (
        env.task.max_episode_steps,
        env.task.success_steps,
        env.task.success_threshold,
    ) == (7, 3, 0.1)
    assert env.task.reward_scale == UUVTaskConfig().reward_scale
