"""The scalar step (float64 Python arithmetic) against the tensor kernel, and the env's
kernel choice."""

import dataclasses

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from torchrl_bier.envs.baseline import fixed_pid_poles
from torchrl_bier.envs.factory import make_uuv_env
from torchrl_bier.envs.params import RexROV2Params
from torchrl_bier.envs.rexrov2 import RexROV2Env, task_step
from torchrl_bier.envs.scalar_step import (
    SCALAR_MAX_ENVS,
    scalar_constants,
    task_step_scalar,
)
from torchrl_bier.envs.scenarios import SCENARIOS
from torchrl_bier.envs.state import StepResult, VehicleState
from torchrl_bier.envs.task import SUCCESS_MODES, UUVTaskConfig

P = RexROV2Params()
F64 = torch.float64
TASK = UUVTaskConfig()  # 0.05 s, C1 40, C2 10, bonus 1000, 500 steps, 100 in 0.05


def _random_inputs(n: int, seed: int, *, wrench_scale: float = 2000.0, dtype=F64):
    g = torch.Generator().manual_seed(seed)

    def r(*shape, scale=1.0):
        return (torch.randn(*shape, generator=g, dtype=F64) * scale).to(dtype)

    eta = r(n, 6, scale=0.5)
    eta[:, 3:] = r(n, 3, scale=2.5)  # angles beyond +-pi: the wrap is exercised
    return dict(
        eta=eta,
        nu=r(n, 6, scale=0.6),
        omega=r(n, 6, scale=30.0),
        current_ned=r(n, 3, scale=0.4),
        jump_current_ned=r(n, 3, scale=0.4),
        jump_step=torch.randint(-1, 3, (n, 1), generator=g),
        setpoint=r(n, 1).abs().to(dtype),
        step_count=torch.randint(0, 3, (n, 1), generator=g),
        in_threshold_steps=torch.randint(0, 100, (n, 1), generator=g),
        action=r(n, 6, scale=wrench_scale),
    )


def _both(inputs: dict, dtype=F64, *, bonus_paid=None, substeps=2, **task):
    """The tensor kernel and the scalar step on the same state (``inputs``'s fields)."""
    inputs = dict(inputs)
    action = inputs.pop("action")
    n = action.shape[0]
    state = VehicleState.zeros(n, num_thrusters=6, dtype=inputs["eta"].dtype)._replace(
        **inputs
    )
    if bonus_paid is not None:
        state = state._replace(bonus_paid=bonus_paid)
    cfg = dataclasses.replace(TASK, **task)
    kw = dict(substeps=substeps, time_constant=P.thruster_time_constant)
    return (
        task_step(state, action, P.tensors(dtype=dtype), cfg, **kw),
        task_step_scalar(state, action, scalar_constants(P), cfg, **kw),
    )


def _fields(result):
    """``(name, tensor)`` of every output: the next state's fields, then the outcome's."""
    yield from zip(VehicleState._fields, result.state, strict=True)
    yield from zip(StepResult._fields[1:], result[1:], strict=True)


@pytest.mark.parametrize("success_mode", SUCCESS_MODES)
@pytest.mark.parametrize("add_success_bonus", [False, True])
@pytest.mark.parametrize(
    "wrench_scale", [50.0, 2000.0, 1e5]
)  # gentle, typical, saturating every thruster
def test_scalar_step_equals_the_tensor_kernel_in_float64(
    success_mode, add_success_bonus, wrench_scale
):
    inputs = _random_inputs(
        64,
        seed=int(wrench_scale) + SUCCESS_MODES.index(success_mode),
        wrench_scale=wrench_scale,
    )
    # counters at the success boundary, and episodes that have / have not paid their bonus
    inputs["in_threshold_steps"][:32] = 99
    inputs["step_count"][24:40] = 499
    g = torch.Generator().manual_seed(5)
    bonus_paid = torch.rand(64, 1, generator=g) < 0.5
    ref, fast = _both(
        inputs,
        success_mode=success_mode,
        success_reward="add" if add_success_bonus else "replace",
        success_threshold=10.0,
        bonus_paid=bonus_paid,
    )  # a wide threshold: successes happen
    success = ref.state.success
    assert success.any() and (~success).any() and ref.truncated.any()  # every branch
    for (name, a), (_, b) in zip(_fields(ref), _fields(fast), strict=True):
        assert a.dtype == b.dtype and a.shape == b.shape, name
        if a.is_floating_point():
            torch.testing.assert_close(b, a, rtol=1e-10, atol=1e-9, msg=name)
        else:
            assert torch.equal(a, b), name


def test_the_inputs_reach_every_branch():
    """The random inputs above do exercise the rotor reversal, the saturation, the jump
    and the wrap."""
    inputs = _random_inputs(64, seed=1)
    omega_cmd_sign = (inputs["action"] @ P.tensors(dtype=F64).tam_pinv.T).sign()
    assert (
        (inputs["omega"].sign() * omega_cmd_sign) < 0
    ).any()  # a rotor reverses inside the step
    assert (inputs["step_count"] == inputs["jump_step"]).any() and (
        inputs["step_count"] != inputs["jump_step"]
    ).any()
    assert (inputs["eta"][:, 3:].abs() > torch.pi).any()
    saturating = _random_inputs(8, seed=100000, wrench_scale=1e5)
    f = saturating["action"] @ P.tensors(dtype=F64).tam_pinv.T
    assert (f.abs() > P.max_thrust).any()


def test_success_and_truncation_rows():
    inputs = _random_inputs(4, seed=3, wrench_scale=0.0)
    inputs["nu"].zero_()
    inputs["eta"][:, 3:].zero_()
    inputs["setpoint"].zero_()
    inputs["omega"].zero_()
    inputs["current_ned"].zero_()
    inputs["jump_step"].fill_(-1)
    inputs["in_threshold_steps"] = torch.tensor([[99], [98], [0], [99]])
    inputs["step_count"] = torch.tensor([[10], [499], [499], [499]])
    ref, fast = _both(inputs)
    assert (
        fast.state.success.flatten().tolist()
        == ref.state.success.flatten().tolist()
        == [True, False, False, True]
    )
    assert (
        fast.truncated.flatten().tolist()
        == ref.truncated.flatten().tolist()
        == [False, True, True, False]
    )
    assert fast.reward[0].item() == 1000.0


def test_float32_inputs_give_float32_outputs_close_to_the_float32_kernel():
    inputs = _random_inputs(16, seed=7, dtype=torch.float32)
    ref, fast = _both(inputs, dtype=torch.float32)
    for (name, a), (_, b) in zip(_fields(ref), _fields(fast), strict=True):
        assert a.dtype == b.dtype, name
        if a.is_floating_point():
            torch.testing.assert_close(b, a, rtol=1e-4, atol=1e-3, msg=name)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_closed_loop_episodes_agree_in_float64(scenario):
    """Episodes under the fixed PID (the env's own state, current jumps, Gauss-Markov), 200 steps.

    Later in the episode s3's closed loop amplifies round-off exponentially (measured: the two
    kernels' float64 difference is 1e-13 at step 200, 2e-11 at 250, 3e-8 at 300), as it would
    amplify any change in the order of the operations: agreement is checked before that.
    """
    envs = [
        make_uuv_env(
            scenario,
            num_envs=2,
            seed=11,
            dtype=F64,
            kernel=k,
            terminate_on_success=False,
        )
        for k in ("tensor", "scalar")
    ]
    assert [e.base_env.kernel for e in envs] == ["tensor", "scalar"]
    poles = fixed_pid_poles(F64).expand(2, -1)
    tds = []
    for env in envs:
        td = env.reset()
        out = []
        for _ in range(200):
            td["action"] = poles
            td = env.step(td)
            out.append(
                td["next"]
                .select("eta", "nu", "reward", "e_l2", "in_threshold_steps")
                .clone()
            )
            td = td["next"]
        tds.append(torch.stack(out, 1))
    a, b = tds
    for key in ("eta", "nu", "reward", "e_l2"):
        torch.testing.assert_close(
            b[key], a[key], rtol=1e-9, atol=1e-9, msg=lambda m, key=key: f"{key}: {m}"
        )
    assert torch.equal(a["in_threshold_steps"], b["in_threshold_steps"])


def test_auto_kernel_choice_and_errors():
    assert RexROV2Env(num_envs=1, seed=0).kernel == "scalar"
    assert RexROV2Env(num_envs=SCALAR_MAX_ENVS, seed=0).kernel == "scalar"
    assert RexROV2Env(num_envs=SCALAR_MAX_ENVS + 1, seed=0).kernel == "tensor"
    assert RexROV2Env(num_envs=1, seed=0, kernel="tensor").kernel == "tensor"
    assert RexROV2Env(num_envs=64, seed=0, kernel="scalar").kernel == "scalar"
    with pytest.raises(ValueError, match="kernel must be one of"):
        RexROV2Env(kernel="numpy")
    with pytest.raises(ValueError, match="kernel='scalar' cannot be compiled"):
        RexROV2Env(kernel="scalar", compile_step=True)


@pytest.mark.parametrize("num_envs,dtype", [(1, torch.float32), (3, F64)])
def test_scalar_env_passes_check_env_specs_and_round_trips(num_envs, dtype):
    env = RexROV2Env(
        num_envs=num_envs, scenario="s5", seed=0, dtype=dtype, kernel="scalar"
    )
    check_env_specs(env)
    env.reset()
    action = torch.full((num_envs, 6), 300.0, dtype=dtype)
    from tensordict import TensorDict

    td = TensorDict({"action": action}, [num_envs])
    for _ in range(5):
        env.step(td)
    saved = env.state_dict()
    first = [env.step(td)["next", "nu"].clone() for _ in range(3)]
    env.load_state_dict(saved)
    again = [env.step(td)["next", "nu"].clone() for _ in range(3)]
    for x, y in zip(first, again, strict=True):
        assert torch.equal(x, y)


def test_env_benchmark_compares_the_kernels(capsys):
    from benchmarks import bench_env as bench

    rows = bench.main(["--compare-kernels", "--sizes", "1", "--repeats", "1"])
    assert rows[0]["n"] == 1 and rows[0]["scalar_s"] > 0 and rows[0]["tensor_s"] > 0
    assert "scalar speed-up" in capsys.readouterr().out


@pytest.mark.parametrize("scenario", ["train", "s6"])
def test_scalar_step_fuzz_random_in_bounds_poles_stay_finite(scenario):
    """``tests/envs/test_fuzz.py`` for the scalar step: random in-bounds poles at every
    step, 8 vehicles, a whole episode (S6's current jump included), every value finite;
    also the extreme poles."""
    from tests.envs.test_fuzz import (
        _random_poles,
    )  # the same draw (uniform and log-uniform halves)
    from torchrl_bier.envs.pid import PIDConfig

    env = make_uuv_env(scenario, num_envs=8, seed=5, kernel="scalar")
    g = torch.Generator().manual_seed(3)
    td = env.reset()
    for t in range(500):
        poles = _random_poles(8, g)
        if t % 50 == 0:  # the stiffest and the slowest gains at once
            poles[:4], poles[4:] = PIDConfig.tau_min, PIDConfig.tau_max
        td["action"] = poles
        out, td = env.step_and_maybe_reset(td)
        nxt = out["next"]
        for value in (
            nxt["observation"],
            nxt["reward"],
            nxt["applied_wrench"],
            env.base_env.state.eta,
            env.base_env.state.nu,
            env.base_env.state.omega,
        ):
            assert torch.isfinite(value).all(), t


def test_the_wrench_rate_cost_is_the_same_in_both_kernels_and_a_naive_sum():
    """``wrench_rate_penalty``: the reward loses ``c x mean_d max(0, |dW_d| / b - 1)``
    (nothing on an episode's first step), in the tensor kernel and the scalar step alike."""
    inputs = _random_inputs(32, seed=11)
    g = torch.Generator().manual_seed(12)
    previous = torch.randn(32, 6, generator=g, dtype=F64) * 800.0
    inputs["applied_wrench"] = previous
    inputs["step_count"][:8] = 0  # first steps: no previous wrench
    plain, _ = _both(inputs)
    ref, fast = _both(inputs, wrench_rate_penalty=3.0, wrench_rate_bound=40.0)
    torch.testing.assert_close(fast.reward, ref.reward, rtol=1e-10, atol=1e-9)
    applied = ref.state.applied_wrench
    for i in range(32):
        if int(inputs["step_count"][i]) == 0:
            want = 0.0
        else:
            excess = [
                max(0.0, abs(float(applied[i, d] - previous[i, d])) / 40.0 - 1.0)
                for d in range(6)
            ]
            want = 3.0 * sum(excess) / 6
        got = float(plain.reward[i] - ref.reward[i])
        assert got == pytest.approx(want, rel=1e-9, abs=1e-9)
    moved = inputs["step_count"] > 0
    assert moved.sum() >= 12  # many rows pay, and they pay something
    assert bool(((plain.reward - ref.reward)[moved] > 0).all())
    for name, value in (("wrench_rate_penalty", -1.0), ("wrench_rate_bound", 0.0)):
        with pytest.raises(ValueError, match=name):
            UUVTaskConfig(**{name: value})
