"""Training distribution and evaluation scenarios of the paper (Table 1) as data, and their sampler.

Every range is a union of closed intervals ``((lo, hi), ...)``; a sample picks an
interval with probability proportional to its length (uniformly if all have length 0),
then a uniform value inside it. The scenarios' table, ``train-current`` (ours) and the
initial orientation: :guide:`docs/design-notes.md#envs-scenarios`. ``train-mixture`` draws each
episode from ``train-current`` or, with probability 0.5, from ``train`` (a scenario's
``alternative``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import torch

from torchrl_bier.envs.task import UUVTaskConfig

__all__ = [
    "Scenario",
    "ScenarioSample",
    "SCENARIOS",
    "TABLE_SCENARIOS",
    "TRAINING_SCENARIOS",
    "get_scenario",
    "sample_intervals",
    "sample_scenario",
    "UUVTaskConfig",
]

Intervals = tuple[tuple[float, float], ...]

_QUARTER = ((-math.pi / 4, math.pi / 4),)
_BACKWARD = ((-math.pi, -math.pi / 2), (math.pi / 2, math.pi))
#: the training angles and s4's together
_WIDE = ((-math.pi, -math.pi / 2), (-math.pi / 4, math.pi / 4), (math.pi / 2, math.pi))


def _check_intervals(owner: str, name: str, value, allow_none: bool = False) -> None:
    if value is None and allow_none:
        return
    ok = (
        isinstance(value, tuple)
        and len(value) >= 1
        and all(
            isinstance(iv, tuple) and len(iv) == 2 and float(iv[0]) <= float(iv[1])
            for iv in value
        )
    )
    if not ok:
        raise ValueError(
            f"{owner}.{name}={value!r} is invalid: expected a non-empty tuple of (lo, "
            "hi) with lo <= hi."
        )


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One episode distribution: set point, initial orientation, ocean current, optional jump.

    Keyword Args:
        name: label.
        setpoint: intervals of the surge set point v_x (m/s).
        orientation: intervals of each initial Euler angle (rad).
        current_speed, current_horizontal_angle, current_vertical_angle: intervals of
            (v_c, h_c, j_c) (m/s, rad, rad).
        jump_step: ``None`` or the inclusive (first, last) control steps of the jump of
            the current (it acts from that step on).
        jump_speed, jump_horizontal_angle, jump_vertical_angle: intervals of the new
            current (required with ``jump_step``).
        jump_probability: the probability, per episode, that the current jumps (1:
            always).
        gauss_markov_mu, gauss_markov_noise: decay rate (1/s) and noise amplitudes of
            the optional Gauss-Markov variation of (v_c, h_c, j_c) (zeros: constant
            current).
        alternative, alternative_probability: ``None``, or a scenario (without
            Gauss-Markov variation nor an alternative of its own) that each episode
            is drawn from with this probability instead (a mixture; ``train-mixture``).
            Neither may be set with a Gauss-Markov variation.

    Examples:
        >>> SCENARIOS["s6"].jump_step
        (100, 400)
        >>> Scenario(name="x", setpoint=((0.2, 0.2),)).current_speed
        ((0.1, 0.5),)
    """

    name: str = "train"
    setpoint: Intervals = ((0.1, 0.5),)
    orientation: Intervals = _QUARTER
    current_speed: Intervals = ((0.1, 0.5),)
    current_horizontal_angle: Intervals = _QUARTER
    current_vertical_angle: Intervals = _QUARTER
    jump_step: tuple[int, int] | None = None
    jump_speed: Intervals | None = None
    jump_horizontal_angle: Intervals | None = None
    jump_vertical_angle: Intervals | None = None
    jump_probability: float = 1.0
    gauss_markov_mu: float = 0.0
    gauss_markov_noise: tuple[float, float, float] = (0.0, 0.0, 0.0)
    alternative: Scenario | None = None
    alternative_probability: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "setpoint",
            "orientation",
            "current_speed",
            "current_horizontal_angle",
            "current_vertical_angle",
        ):
            _check_intervals("Scenario", name, getattr(self, name))
        if min(lo for lo, _ in self.current_speed) < 0:
            raise ValueError(
                f"Scenario.current_speed={self.current_speed!r} is invalid: speeds must be >= 0."
            )
        if self.jump_step is not None:
            js = self.jump_step
            if not (
                isinstance(js, tuple)
                and len(js) == 2
                and int(js[0]) == js[0]
                and int(js[1]) == js[1]
                and 1 <= js[0] <= js[1]
            ):
                raise ValueError(
                    f"Scenario.jump_step={js!r} is invalid: expected (first, last) "
                    "integers, 1 <= first <= last."
                )
            for name in ("jump_speed", "jump_horizontal_angle", "jump_vertical_angle"):
                _check_intervals("Scenario", name, getattr(self, name))
        p = self.jump_probability
        if not (isinstance(p, (int, float)) and 0.0 <= p <= 1.0):
            raise ValueError(
                f"Scenario.jump_probability={p!r} is invalid: expected a number in [0, 1]."
            )
        if self.gauss_markov_mu < 0:
            raise ValueError(
                f"Scenario.gauss_markov_mu={self.gauss_markov_mu!r} is invalid: expected >= 0."
            )
        if len(self.gauss_markov_noise) != 3 or min(self.gauss_markov_noise) < 0:
            raise ValueError(
                f"Scenario.gauss_markov_noise={self.gauss_markov_noise!r} is invalid: "
                "expected 3 values >= 0."
            )
        self._check_alternative()

    def _check_alternative(self) -> None:
        p, alt = self.alternative_probability, self.alternative
        if not (isinstance(p, (int, float)) and 0.0 <= p <= 1.0):
            raise ValueError(
                f"Scenario.alternative_probability={p!r} is invalid: expected a number "
                "in [0, 1]."
            )
        if alt is None:
            return
        if not isinstance(alt, Scenario) or alt.alternative is not None:
            raise ValueError(
                f"Scenario.alternative={alt!r} is invalid: expected None or a Scenario "
                "without an alternative of its own."
            )
        if self.has_gauss_markov or alt.has_gauss_markov:
            raise ValueError(
                "Scenario.alternative cannot go with a Gauss-Markov current (in the "
                "scenario or its alternative)."
            )

    @property
    def has_jump(self) -> bool:
        """Whether the current jumps during the episode."""
        return self.jump_step is not None

    @property
    def has_gauss_markov(self) -> bool:
        """Whether the current varies as a Gauss-Markov process."""
        return any(n > 0 for n in self.gauss_markov_noise) or self.gauss_markov_mu > 0


_TRAIN = Scenario(name="train")
_S4_CURRENT = dict(
    current_speed=((0.5, 1.0),),
    current_horizontal_angle=_BACKWARD,
    current_vertical_angle=_BACKWARD,
)

#: The paper's training distribution and evaluation scenarios (Table 1), by name.
SCENARIOS: dict[str, Scenario] = {
    "train": _TRAIN,
    "baseline": dataclasses.replace(_TRAIN, name="baseline"),
    "s1": dataclasses.replace(_TRAIN, name="s1", current_speed=((0.0, 0.0),)),
    "s2": dataclasses.replace(_TRAIN, name="s2"),
    "s3": dataclasses.replace(_TRAIN, name="s3", setpoint=((0.5, 1.0),)),
    "s4": dataclasses.replace(_TRAIN, name="s4", **_S4_CURRENT),
    "s5": dataclasses.replace(_TRAIN, name="s5", setpoint=((0.5, 1.0),), **_S4_CURRENT),
    "s6": dataclasses.replace(
        _TRAIN,
        name="s6",
        setpoint=((0.5, 1.0),),
        **_S4_CURRENT,
        jump_step=(100, 400),
        jump_speed=((0.5, 1.0),),
        jump_horizontal_angle=_BACKWARD,
        jump_vertical_angle=_BACKWARD,
    ),
    "train-current": Scenario(
        name="train-current",
        setpoint=((0.1, 1.0),),
        current_speed=((0.1, 1.0),),
        current_horizontal_angle=_WIDE,
        current_vertical_angle=_WIDE,
        jump_step=(100, 400),
        jump_speed=((0.1, 1.0),),
        jump_horizontal_angle=_WIDE,
        jump_vertical_angle=_WIDE,
        jump_probability=0.5,
    ),
}
SCENARIOS["train-mixture"] = dataclasses.replace(
    SCENARIOS["train-current"],
    name="train-mixture",
    alternative=_TRAIN,
    alternative_probability=0.5,
)

#: The training distributions (the paper's and ours); every other scenario is Table 1's.
TRAINING_SCENARIOS = ("train", "train-current", "train-mixture")

#: The scenarios of the paper's Table 1 (every scenario but the training distribution),
#: in the table's order: what ``torchrl-bier evaluate`` and the study evaluate by
#: default.
TABLE_SCENARIOS = tuple(name for name in SCENARIOS if name not in TRAINING_SCENARIOS)


def get_scenario(scenario: str | Scenario) -> Scenario:
    """A :class:`Scenario` by name (``"train"``, ``"baseline"``, ``"s1"`` .. ``"s6"``) or as given.

    Examples:
        >>> get_scenario("s3").setpoint
        ((0.5, 1.0),)
    """
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, str) and scenario in SCENARIOS:
        return SCENARIOS[scenario]
    raise ValueError(
        f"scenario={scenario!r} is invalid: expected a Scenario or one of {sorted(SCENARIOS)}."
    )


def sample_intervals(
    intervals: Intervals,
    shape: tuple[int, ...],
    *,
    generator: torch.Generator | None = None,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str = "cpu",
) -> torch.Tensor:
    """Uniform samples from a union of intervals (length-weighted choice of the interval).

    Examples:
        >>> g = torch.Generator().manual_seed(0)
        >>> x = sample_intervals(((-2.0, -1.0), (1.0, 2.0)), (1000,), generator=g)
        >>> bool(((x.abs() >= 1) & (x.abs() <= 2)).all())
        True
    """
    lo = torch.tensor(
        [float(a) for a, _ in intervals], dtype=torch.float64, device=device
    )
    hi = torch.tensor(
        [float(b) for _, b in intervals], dtype=torch.float64, device=device
    )
    u = torch.rand(shape, generator=generator, dtype=torch.float64, device=device)
    if len(intervals) == 1:
        return (lo[0] + (hi[0] - lo[0]) * u).to(dtype)
    length = hi - lo
    total = float(length.sum())
    if total <= 0:  # all points: choose one uniformly
        idx = torch.randint(len(intervals), shape, generator=generator, device=device)
        return lo[idx].to(dtype)
    # map u in [0, 1) onto the concatenated intervals (keeps one draw per sample)
    cum = torch.cumsum(length, 0)
    s = u * total
    idx = (
        torch.searchsorted(cum, s.reshape(-1), right=True)
        .clamp_max(len(intervals) - 1)
        .reshape(shape)
    )
    start = cum[idx] - length[idx]
    return (lo[idx] + (s - start)).clamp(min=lo[idx], max=hi[idx]).to(dtype)


class ScenarioSample(NamedTuple):
    """Per-episode draws of a scenario (all [n, k]).

    Fields: ``setpoint`` [n, 1]; ``orientation`` [n, 3]; ``current`` [n, 3] as (v_c,
    h_c, j_c); ``jump_step`` [n, 1] int64 (``-1`` when no jump); ``jump_current`` [n, 3]
    (v_c, h_c, j_c) after the jump (equal to ``current`` when no jump).
    """

    setpoint: torch.Tensor
    orientation: torch.Tensor
    current: torch.Tensor
    jump_step: torch.Tensor
    jump_current: torch.Tensor


def _sample_current(speed, horizontal, vertical, num: int, kw: dict) -> torch.Tensor:
    """``[num, 3]`` draws of (v_c, h_c, j_c), in this order."""
    return torch.stack(
        [
            sample_intervals(speed, (num,), **kw),
            sample_intervals(horizontal, (num,), **kw),
            sample_intervals(vertical, (num,), **kw),
        ],
        -1,
    )


def _sample_jump(
    scenario: Scenario, current: torch.Tensor, num: int, kw: dict
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(jump_step [num, 1], jump_current [num, 3])`` of a scenario with a jump."""
    generator, device = kw["generator"], kw["device"]
    first, last = scenario.jump_step
    jump_step = torch.randint(
        int(first), int(last) + 1, (num, 1), generator=generator, device=device
    )
    jump_current = _sample_current(
        scenario.jump_speed,
        scenario.jump_horizontal_angle,
        scenario.jump_vertical_angle,
        num,
        kw,
    )
    # drawn last, and only when < 1: the other scenarios' draws are unchanged
    if scenario.jump_probability < 1.0:
        u = torch.rand(
            (num, 1), generator=generator, dtype=torch.float64, device=device
        )
        still = u >= scenario.jump_probability
        jump_step = jump_step.masked_fill(still, -1)
        jump_current = torch.where(still, current, jump_current)
    return jump_step, jump_current


def sample_scenario(
    scenario: Scenario,
    num: int,
    *,
    generator: torch.Generator | None = None,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str = "cpu",
) -> ScenarioSample:
    """Draw ``num`` episodes' initial conditions from ``scenario``.

    Examples:
        >>> s = sample_scenario(SCENARIOS["s6"], 4, generator=torch.Generator().manual_seed(0))
        >>> s.setpoint.shape, s.jump_step.shape
        (torch.Size([4, 1]), torch.Size([4, 1]))
        >>> bool(((s.jump_step >= 100) & (s.jump_step <= 400)).all())
        True
    """
    own = _sample_own(scenario, num, generator=generator, dtype=dtype, device=device)
    if scenario.alternative is None:
        return own
    # the alternative's draws, then the choice, after the scenario's own: no other
    # scenario's draws change
    alt = _sample_own(
        scenario.alternative, num, generator=generator, dtype=dtype, device=device
    )
    u = torch.rand((num, 1), generator=generator, dtype=torch.float64, device=device)
    pick = u < scenario.alternative_probability
    return ScenarioSample(
        *(torch.where(pick, a, o) for a, o in zip(alt, own, strict=True))
    )


def _sample_own(scenario: Scenario, num: int, **kw) -> ScenarioSample:
    """:func:`sample_scenario` from the scenario's own fields (its alternative
    aside)."""
    device = kw["device"]
    setpoint = sample_intervals(scenario.setpoint, (num, 1), **kw)
    orientation = sample_intervals(scenario.orientation, (num, 3), **kw)
    current = _sample_current(
        scenario.current_speed,
        scenario.current_horizontal_angle,
        scenario.current_vertical_angle,
        num,
        kw,
    )
    if scenario.has_jump:
        jump_step, jump_current = _sample_jump(scenario, current, num, kw)
    else:
        jump_step = torch.full((num, 1), -1, dtype=torch.int64, device=device)
        jump_current = current.clone()
    return ScenarioSample(setpoint, orientation, current, jump_step, jump_current)
