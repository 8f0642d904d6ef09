"""Scenarios: the paper's Table 1 as data, the sampler, validation, and the s6 current
jump in the env."""

import dataclasses
import math

import pytest
import torch

from torchrl_bier.envs.rexrov2 import RexROV2Env
from torchrl_bier.envs.scenarios import (
    SCENARIOS,
    Scenario,
    get_scenario,
    sample_intervals,
    sample_scenario,
)

Q = math.pi / 4
TRAIN_CURRENT = (((0.1, 0.5),), ((-Q, Q),), ((-Q, Q),))
S4_CURRENT = (
    ((0.5, 1.0),),
    ((-math.pi, -math.pi / 2), (math.pi / 2, math.pi)),
    ((-math.pi, -math.pi / 2), (math.pi / 2, math.pi)),
)
WIDE = (
    (-math.pi, -math.pi / 2),
    (-math.pi / 4, math.pi / 4),
    (math.pi / 2, math.pi),
)
EXPECTED = {  # name: (set point, (speed, horizontal, vertical))
    "train": (((0.1, 0.5),), TRAIN_CURRENT),
    "baseline": (((0.1, 0.5),), TRAIN_CURRENT),
    "s1": (((0.1, 0.5),), (((0.0, 0.0),), ((-Q, Q),), ((-Q, Q),))),
    "s2": (((0.1, 0.5),), TRAIN_CURRENT),
    "s3": (((0.5, 1.0),), TRAIN_CURRENT),
    "s4": (((0.1, 0.5),), S4_CURRENT),
    "s5": (((0.5, 1.0),), S4_CURRENT),
    "s6": (((0.5, 1.0),), S4_CURRENT),
    "train-current": (((0.1, 1.0),), (((0.1, 1.0),), WIDE, WIDE)),
    # its own fields are train-current's; half its episodes come from "train"
    "train-mixture": (((0.1, 1.0),), (((0.1, 1.0),), WIDE, WIDE)),
}


def _flat(ivs):
    if isinstance(ivs, (tuple, list)):
        return [x for iv in ivs for x in _flat(iv)]
    return [float(ivs)]


def _same(a, b):
    return _flat(a) == pytest.approx(_flat(b)) and len(_flat(a)) == len(_flat(b))


def test_table_of_the_paper():
    assert set(SCENARIOS) == set(EXPECTED)
    for name, (setpoint, current) in EXPECTED.items():
        s = SCENARIOS[name]
        assert _same(s.setpoint, setpoint)
        assert _same(
            (s.current_speed, s.current_horizontal_angle, s.current_vertical_angle),
            current,
        )
        assert _same(s.orientation, ((-Q, Q),))
        assert s.has_jump == (name in ("s6", "train-current", "train-mixture"))
        assert not s.has_gauss_markov
    s6 = SCENARIOS["s6"]
    assert s6.jump_step == (100, 400)
    assert _same(
        (s6.jump_speed, s6.jump_horizontal_angle, s6.jump_vertical_angle), S4_CURRENT
    )


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_samples_lie_in_the_ranges(name):
    sc = SCENARIOS[name]
    s = sample_scenario(
        sc, 20000, generator=torch.Generator().manual_seed(0), dtype=torch.float64
    )

    def inside(x, ivs):
        return torch.stack([(x >= lo) & (x <= hi) for lo, hi in ivs]).any(0).all()

    assert inside(s.setpoint, sc.setpoint)
    assert inside(s.orientation, sc.orientation)
    for k, ivs in enumerate(
        (sc.current_speed, sc.current_horizontal_angle, sc.current_vertical_angle)
    ):
        assert inside(s.current[:, k], ivs)
    if sc.has_jump:
        jumps = s.jump_step >= 0
        # a mixture's alternative ("train") never jumps
        expected = sc.jump_probability * (1.0 - sc.alternative_probability)
        assert jumps.double().mean().item() == pytest.approx(
            expected, abs=0.015
        )  # 20,000 draws: 3.3 binomial sd at p = 0.5
        torch.testing.assert_close(
            s.jump_current[~jumps[:, 0]], s.current[~jumps[:, 0]]
        )
        assert (s.jump_step[~jumps] == -1).all()
        s = s._replace(
            jump_step=s.jump_step[jumps].unsqueeze(-1),
            jump_current=s.jump_current[jumps[:, 0]],
        )
        assert ((s.jump_step >= 100) & (s.jump_step <= 400)).all()
        assert s.jump_step.min() < 110 and s.jump_step.max() > 390
        for k, ivs in enumerate(
            (sc.jump_speed, sc.jump_horizontal_angle, sc.jump_vertical_angle)
        ):
            assert inside(s.jump_current[:, k], ivs)
    else:
        assert (s.jump_step == -1).all()
        torch.testing.assert_close(s.jump_current, s.current)


def test_union_of_intervals_is_sampled_uniformly():
    g = torch.Generator().manual_seed(1)
    ivs = ((-3.0, -2.0), (0.0, 3.0))
    x = sample_intervals(ivs, (200000,), generator=g, dtype=torch.float64)
    frac_left = (x < -1).double().mean().item()
    assert frac_left == pytest.approx(0.25, abs=0.005)  # length-weighted
    hist = torch.histc(x[x > -1], bins=6, min=0.0, max=3.0)
    assert ((hist / hist.mean()) - 1).abs().max() < 0.03
    assert x.min() >= -3 and x.max() <= 3


def test_point_intervals_and_reproducibility():
    x = sample_intervals(
        ((0.2, 0.2),), (10,), generator=torch.Generator().manual_seed(0)
    )
    assert (x == torch.tensor(0.2)).all()
    y = sample_intervals(
        ((1.0, 1.0), (2.0, 2.0)), (4000,), generator=torch.Generator().manual_seed(0)
    )
    assert (
        set(y.tolist()) == {1.0, 2.0}
        and abs((y == 1).float().mean().item() - 0.5) < 0.03
    )
    a = sample_scenario(SCENARIOS["s6"], 50, generator=torch.Generator().manual_seed(5))
    b = sample_scenario(SCENARIOS["s6"], 50, generator=torch.Generator().manual_seed(5))
    for u, v in zip(a, b, strict=True):
        torch.testing.assert_close(u, v)


@pytest.mark.parametrize(
    "kwargs,field",
    [
        (dict(setpoint=((0.5, 0.1),)), "setpoint"),
        (dict(setpoint=()), "setpoint"),
        (dict(current_speed=((-1.0, 0.5),)), "current_speed"),
        (
            dict(
                jump_step=(0, 10),
                jump_speed=((0.5, 1.0),),
                jump_horizontal_angle=((0.0, 1.0),),
                jump_vertical_angle=((0.0, 1.0),),
            ),
            "jump_step",
        ),
        (dict(jump_step=(10, 20)), "jump_speed"),
        (dict(gauss_markov_mu=-1.0), "gauss_markov_mu"),
        (dict(jump_probability=1.5), "jump_probability"),
        (dict(jump_probability=-0.1), "jump_probability"),
    ],
)
def test_bad_scenarios_raise(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Scenario(**kwargs)


def test_jump_probability_only_removes_jumps():
    """The per-episode jump draw comes after every other draw: the same seed gives the same
    episodes with and without it, and the episodes kept jumping keep their step and current."""
    every = dataclasses.replace(SCENARIOS["train-current"], jump_probability=1.0)
    half = SCENARIOS["train-current"]
    a = sample_scenario(every, 2000, generator=torch.Generator().manual_seed(7))
    b = sample_scenario(half, 2000, generator=torch.Generator().manual_seed(7))
    for name in ("setpoint", "orientation", "current"):
        torch.testing.assert_close(getattr(a, name), getattr(b, name))
    kept = b.jump_step[:, 0] >= 0
    assert 0.45 < kept.double().mean().item() < 0.55
    torch.testing.assert_close(b.jump_step[kept], a.jump_step[kept])
    torch.testing.assert_close(b.jump_current[kept], a.jump_current[kept])
    never = dataclasses.replace(half, jump_probability=0.0)
    c = sample_scenario(never, 100, generator=torch.Generator().manual_seed(7))
    assert (c.jump_step == -1).all()


def test_training_distributions_are_not_table_scenarios():
    from torchrl_bier.envs.scenarios import TABLE_SCENARIOS, TRAINING_SCENARIOS

    assert TABLE_SCENARIOS == ("baseline", "s1", "s2", "s3", "s4", "s5", "s6")
    assert set(TRAINING_SCENARIOS) | set(TABLE_SCENARIOS) == set(SCENARIOS)


def test_get_scenario():
    assert get_scenario("s4") is SCENARIOS["s4"]
    custom = dataclasses.replace(SCENARIOS["train"], name="custom")
    assert get_scenario(custom) is custom
    with pytest.raises(ValueError, match="scenario"):
        get_scenario("s7")


@pytest.mark.parametrize("name", ["s6", "train-current"])
def test_current_jumps_exactly_at_the_drawn_step(name):
    env = RexROV2Env(num_envs=6, scenario=name, seed=3)
    env.reset()
    td = env.reset()
    jump, before, after = (
        env.state.jump_step.clone(),
        env.state.current_ned.clone(),
        env.state.jump_current_ned.clone(),
    )
    jumping = jump[:, 0] >= 0
    assert not torch.allclose(before[jumping], after[jumping])
    torch.testing.assert_close(before[~jumping], after[~jumping])
    action = torch.zeros(6, 6)
    currents = []
    for _ in range(int(jump.max()) + 1):
        td = env.step(td.set("action", action))["next"]
        currents.append(td["current_ned"])
    currents = torch.stack(
        currents, 1
    )  # [N, T, 3]; step index k uses the current of step k
    for i in range(6):
        k = int(jump[i]) if jump[i] >= 0 else currents.shape[1]
        torch.testing.assert_close(currents[i, :k], before[i].expand(k, 3))
        torch.testing.assert_close(
            currents[i, k:], after[i].expand(currents.shape[1] - k, 3)
        )


def test_s1_has_no_current_and_train_has_one():
    env = RexROV2Env(num_envs=64, scenario="s1", seed=0)
    assert env.reset()["current_ned"].abs().max() == 0
    env = RexROV2Env(num_envs=64, scenario="train", seed=0)
    speed = env.reset()["current_ned"].norm(dim=-1)
    assert (speed >= 0.1 - 1e-6).all() and (speed <= 0.5 + 1e-6).all()


def test_gauss_markov_scenario_varies_the_current_within_bounds():
    sc = dataclasses.replace(
        SCENARIOS["train"],
        name="gm",
        gauss_markov_mu=0.0,
        gauss_markov_noise=(0.05, 0.0, 0.0),
    )
    env = RexROV2Env(num_envs=16, scenario=sc, seed=0)
    td = env.reset()
    c0 = td["current_ned"].norm(dim=-1)
    dir0 = td["current_ned"] / c0.unsqueeze(-1)
    speeds = []
    for _ in range(40):
        td = env.step(td.set("action", torch.zeros(16, 6)))["next"]
        speeds.append(td["current_ned"].norm(dim=-1))
    s = torch.stack(speeds)
    assert (s >= 0.1 - 1e-6).all() and (s <= 0.5 + 1e-6).all()
    assert (s[-1] - c0).abs().max() > 1e-3
    # direction unchanged (no noise on the angles)
    torch.testing.assert_close(td["current_ned"] / s[-1].unsqueeze(-1), dir0)


def test_the_mixture_draws_each_episode_from_one_of_its_two_scenarios():
    mix = SCENARIOS["train-mixture"]
    assert mix.alternative is SCENARIOS["train"] and mix.alternative_probability == 0.5
    n, seed = 4000, 3
    out = sample_scenario(mix, n, generator=torch.Generator().manual_seed(seed))
    # an independent replay of the draws: train-current's, train's, then the choice
    g = torch.Generator().manual_seed(seed)
    own = sample_scenario(SCENARIOS["train-current"], n, generator=g)
    alt = sample_scenario(SCENARIOS["train"], n, generator=g)
    pick = torch.rand((n, 1), generator=g, dtype=torch.float64) < 0.5
    for field, a, o, m in zip(out._fields, alt, own, out, strict=True):
        assert torch.equal(m, torch.where(pick, a, o)), field
    assert 0.45 < float(pick.double().mean()) < 0.55
    # the "train" episodes never jump and keep train's set points
    assert bool((out.jump_step[pick] == -1).all())
    assert float(out.setpoint[pick.squeeze(-1)].max()) <= 0.5
    assert float(out.setpoint[~pick.squeeze(-1)].max()) > 0.5


def test_the_existing_scenarios_draws_are_unchanged_by_the_mixture_option():
    for name in ("train", "train-current", "s6"):
        g = torch.Generator().manual_seed(0)
        a = sample_scenario(SCENARIOS[name], 64, generator=g)
        after = torch.rand(1, generator=g)
        g = torch.Generator().manual_seed(0)
        b = sample_scenario(
            dataclasses.replace(SCENARIOS[name], alternative_probability=0.3),
            64,
            generator=g,
        )
        assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
        assert torch.equal(after, torch.rand(1, generator=g))  # no extra draw


def test_the_mixture_options_are_checked():
    with pytest.raises(ValueError, match="alternative_probability"):
        Scenario(alternative_probability=1.5)
    nested = Scenario(alternative=Scenario(), alternative_probability=0.5)
    with pytest.raises(ValueError, match="alternative"):
        Scenario(alternative=nested)
    with pytest.raises(ValueError, match="Gauss-Markov"):
        Scenario(alternative=Scenario(gauss_markov_mu=0.1))
