"""Fuzz: random in-bounds poles on every scenario, whole episodes, never a NaN or inf anywhere.

Every scenario (train, baseline, s1..s6) runs a batch of vehicles for a whole episode (500 control
steps, so that S6's current jump, drawn in steps [100, 400], happens) with fresh random poles at
every step: half the vehicles draw them uniformly in [tau_min, tau_max], half log-uniformly (which
visits the smallest time constants, the largest gains, far more often). Every step the
observation, the reward, the vehicle state (pose, velocities, rotor speeds), the delivered wrench,
the current and the PID state must be finite.

Vehicles: 256 per scenario (8 x 256 vehicles x 500 steps): about 1.5-2 s per scenario, 15 s in
all, on one shared core (load average 1.5), so no scenario is cut down.
"""

import math

import pytest
import torch

from torchrl_bier.envs import SCENARIOS, make_uuv_env
from torchrl_bier.envs.pid import PID_STATE_KEYS, PIDConfig

STEPS = 500
VEHICLES = {name: 256 for name in SCENARIOS}


def _random_poles(n: int, generator: torch.Generator) -> torch.Tensor:
    lo, hi = PIDConfig.tau_min, PIDConfig.tau_max
    u = torch.rand(n, 18, generator=generator)
    uniform = lo + (hi - lo) * u
    log_uniform = torch.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * u)
    return torch.where(
        torch.arange(n).unsqueeze(-1) % 2 == 0, uniform, log_uniform
    ).clamp(lo, hi)


def test_the_fuzz_covers_every_scenario():
    assert set(VEHICLES) == {
        "train",
        "train-current",
        "train-mixture",
        "baseline",
        "s1",
        "s2",
        "s3",
        "s4",
        "s5",
        "s6",
    }


@pytest.mark.parametrize("scenario", list(VEHICLES))
def test_random_in_bounds_poles_never_produce_a_non_finite_value(scenario):
    n = VEHICLES[scenario]
    env = make_uuv_env(scenario, num_envs=n, seed=2024)
    base = env.base_env
    g = torch.Generator().manual_seed(7)
    td = env.reset()
    first_current = base.state.current_ned.clone()
    jump_step = base.state.jump_step.clone()
    ever_done = torch.zeros(n, dtype=torch.bool)
    finite = torch.ones(
        STEPS, dtype=torch.bool
    )  # one flag per step, read once at the end
    for t in range(STEPS):
        td["action"] = _random_poles(n, g)
        out, td = env.step_and_maybe_reset(td)
        nxt = out["next"]
        values = [
            nxt["observation"],
            nxt["reward"],
            nxt["applied_wrench"],
            nxt["errors"],
            *(nxt[k] for k in PID_STATE_KEYS),
            base.state.eta,
            base.state.nu,
            base.state.omega,
            base.state.current_ned,
        ]
        finite[t] = torch.stack([torch.isfinite(v).all() for v in values]).all()
        if t < STEPS - 1:
            ever_done |= nxt["done"].reshape(n)
    bad = (~finite).nonzero().flatten().tolist()
    assert not bad, f"{scenario}: non-finite values at steps {bad[:10]}"
    assert bool(nxt["done"].reshape(n)[~ever_done].all())  # whole episodes were run
    assert bool((nxt["step_count"].reshape(n)[~ever_done] == STEPS).all())
    if scenario == "s6":
        # the jump happened: vehicles that ran the whole episode without a reset (most of them;
        # some reach success and restart) ended in the jump current, different from their first
        # one, and the jump steps span [100, 400]
        whole = ~ever_done
        assert int(whole.sum()) >= n // 2
        final = out["next", "current_ned"]
        assert bool(((final - first_current).abs().max(-1).values > 1e-3)[whole].all())
        assert int(jump_step.min()) >= 100 and int(jump_step.max()) <= 400
        assert int(jump_step.max()) - int(jump_step.min()) > 200
