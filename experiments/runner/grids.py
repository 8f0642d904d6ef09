"""The grids: every study as data (a named list of runs: preset, overrides, seed, label).

Change a length here, in one place; a finished run is not re-run (its result folder is complete).
The UUV scenario names come from :data:`torchrl_bier.envs.scenarios.SCENARIOS`.

Examples:
    >>> [r.label for r in STUDIES["hopper"].runs[-4:]]
    ['hopper-bier-seed3', 'hopper-cer-seed3', 'hopper-bier-seed4', 'hopper-cer-seed4']
    >>> study = STUDIES["uuv-main"]
    >>> len(study.runs), study.runs[0].label, study.is_uuv
    (10, 'uuv-bier-seed0', True)
    >>> run = STUDIES["uuv-b1-ablation"].run("uuv-b1-seq4-seed1")
    >>> run.variant, run.seed, run.overrides[-1]
    ('b1-seq4', 1, 'buffer.sequence_length=4')
    >>> UUV_EVAL_SCENARIOS
    ('baseline', 's1', 's2', 's3', 's4', 's5', 's6')
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

from torchrl_bier.envs.scenarios import SCENARIOS, TABLE_SCENARIOS

#: The training distribution's name among the scenarios (the others are Table 1's).
TRAIN_SCENARIO = "train"
if (
    TRAIN_SCENARIO not in SCENARIOS
):  # pragma: no cover - a renamed scenario must be seen here
    raise ImportError(
        f"torchrl_bier.envs.scenarios.SCENARIOS has no {TRAIN_SCENARIO!r}."
    )
#: The UUV preset of every UUV grid (its length is the preset's, chosen from a measured pilot).
UUV_PRESET = "uuv-study"
#: Table 1 of every UUV run and of the fixed PID: these scenarios, episodes and seed (the same
#: episodes for every controller; the seed differs from every training and periodic-evaluation
#: seed).
UUV_EVAL_SCENARIOS = TABLE_SCENARIOS
UUV_EVAL_EPISODES = 500
UUV_EVAL_SEED = 2023
#: The fixed PID on the training distribution with episodes ending at success (the reading of
#: the training episodes' curves), for the learning curves' dashed line.
PID_TRAIN_EVAL_SEED = 2024
#: The B1 ablation's runs are shorter than the main grid's (uuv-study: 240,000 steps, ~45 min):
#: this many steps (128 episodes' worth of 16 vehicles, ~12 min; a multiple of 500, 800, 1000 and
#: 16,000, so it fits the frames_per_batch of every UUV preset), episodes unbounded, and a
#: deterministic evaluation every 8,000 steps (8 points along the curve instead of 4).
B1_ABLATION_TOTAL_FRAMES = 64_000
B1_ABLATION_EVAL_EVERY = 8_000
#: MuJoCo lengths, sized from a measured pilot (experiments/README.md): ~75 updates/s on one
#: core of this machine, one update per step after the presets' 10k random warm-up steps.
HOPPER_TOTAL_FRAMES = 100_000  # ~22 min a run
HOPPER_B1_ABLATION_TOTAL_FRAMES = 50_000  # ~10 min a run
PENDULUM_TOTAL_FRAMES = {
    "inverted-pendulum": 30_000,  # ~5 min a run
    "inverted-double-pendulum": 50_000,
}  # ~10 min a run
WALKER_CHEETAH_TOTAL_FRAMES = 100_000  # ~22 min a run
#: The seeds that take Hopper's BIER and CER and Walker2d / HalfCheetah from 3 to 5 seeds, run
#: after the first three of every cell (so the labels and commands of those do not change).
MUJOCO_EXTRA_SEEDS = (3, 4)
#: Every MuJoCo run: a checkpoint every 10k updates (~2 min of a run lost at most when killed).
MUJOCO_COMMON = ("checkpoint_every_updates=10000",)
PENDULUM_EVAL_EVERY = 5_000

#: Short task names used in run labels.
TASK_SHORT = {
    "uuv-study": "uuv",
    "uuv-paper": "uuv",
    "uuv-quick": "uuv",
    "hopper": "hopper",
    "inverted-pendulum": "ip",
    "inverted-double-pendulum": "idp",
    "walker2d": "walker2d",
    "halfcheetah": "halfcheetah",
}

#: Buffer variants: name -> overrides. ``b1-seq8`` equals ``b1`` with the default sequence rule.
VARIANTS: dict[str, tuple[str, ...]] = {
    "bier": ("buffer.kind=bier",),
    "cer": ("buffer.kind=cer",),
    "uniform": ("buffer.kind=uniform",),
    "b1": ("buffer.kind=b1",),
    "b2": ("buffer.kind=b2",),
    "b1-seq4": (
        "buffer.kind=b1",
        "buffer.recency=sequences",
        "buffer.sequence_length=4",
    ),
    "b1-seq8": (
        "buffer.kind=b1",
        "buffer.recency=sequences",
        "buffer.sequence_length=8",
    ),
    "b1-seq16": (
        "buffer.kind=b1",
        "buffer.recency=sequences",
        "buffer.sequence_length=16",
    ),
    "b1-ere": ("buffer.kind=b1", "buffer.recency=ere"),
    "b1-exponential": ("buffer.kind=b1", "buffer.recency=exponential"),
    "b1-uniform": ("buffer.kind=b1", "buffer.recency=uniform"),
}
B1_RULES = ("b1-seq4", "b1-seq8", "b1-seq16", "b1-ere", "b1-exponential", "b1-uniform")

#: The paper's literal reading (the success step pays the bonus and ends the episode; the action is
#: the 18 poles), pinned in the grids that ran under it before the presets' default changed.
LITERAL_READING = ("task.success_mode=terminate", "action_mode=absolute")
#: The objective pilot's readings (issue "A learned controller that beats the tuned PID"): BIER
#: under each success reading (``task.success_mode``) and action mode, ``<reading>-<action mode>``.
OBJECTIVE_VARIANTS: dict[str, tuple[str, ...]] = {
    f"{mode.replace('_', '-')}-{action}": (
        "buffer.kind=bier",
        f"task.success_mode={mode}",
        f"action_mode={action}",
    )
    for mode, action in (
        ("continue", "residual"),
        ("terminal_value", "residual"),
        ("continue", "absolute"),
        ("terminal_value", "absolute"),
        ("terminate", "absolute"),
    )
}
VARIANTS.update(OBJECTIVE_VARIANTS)
#: A smaller residual scale (kappa = ln 1.5: an action of +-1 scales a pole by 1.5): the remedy
#: the pilot's diagnostics point to (the learned residual moved the poles by ~1.8x where the
#: headroom needs small changes).
VARIANTS["terminal-value-residual-k-ln1.5"] = (
    *OBJECTIVE_VARIANTS["terminal-value-residual"],
    "residual_scale=0.4054651",
)
#: kappa = ln 3, the residual scale the objective pilot and main grid ran with (the presets'
#: default until it became ln 1.5): pinned in those grids.
RESIDUAL_SCALE_LN3 = "residual_scale=1.0986122886681098"
#: The learning pilot (issue "Learning that adds to the PID"): one change each on top of the
#: k15 reading (terminal_value, residual poles, kappa = ln 1.5); its control cell is
#: ``uuv-objective-k15``'s BIER seeds 0-1 (the same command).
LEARNING_PILOT_VARIANTS: dict[str, tuple[str, ...]] = {
    # rewards x 0.1 (C1 = 4, bonus 100): a smaller critic target, the same ranking
    "k15-reward-x0.1": ("task.reward_scale=4.0", "task.success_bonus=100.0"),
    # the terminal value discounted by the agent's gamma: C1 sum_k 0.99^k <= 3,960
    "k15-tv-discounted": ("task.terminal_discount=0.99",),
    # one factor per DoF (6 actions) instead of one per pole (18)
    "k15-per-dof": ("action_mode=residual_dof",),
    # a pull of the actor toward a = 0 (the PID): 0.01 x mean|Q| x mean(tanh(mu)^2)
    "k15-prior-0.01": ("agent.action_prior=0.01",),
    # one update per collected step instead of one per two
    "k15-utd1": ("utd_ratio=1.0",),
}
for _name, _changes in LEARNING_PILOT_VARIANTS.items():
    VARIANTS[_name] = (*VARIANTS["terminal-value-residual-k-ln1.5"], *_changes)
#: The learning pilot's cell that added most (seed 0: the only cell at or above the PID on
#: baseline-S3 and within 0.003 of it on S4-S6), compared again over 5 seeds (``uuv-prior-main``).
PRIOR_MAIN_VARIANT = "k15-prior-0.01"
#: The adaptation pilot (issue "Learning that adds to the PID", part 5): the best cell trained
#: on ``train-current`` (a distribution that contains s3-s6's conditions, jumps included).
VARIANTS["k15-prior-0.01-train-current"] = (
    *VARIANTS[PRIOR_MAIN_VARIANT],
    "scenario=train-current",
)
#: Issue 33's levers ("Adaptive control"), one each on top of ``uuv-prior-main``'s setting (the
#: cell ``k15-prior-0.01``), BIER, trained on the paper's ``train`` distribution unless named.
#: ``64``: 64 vehicles a batch at a lower update ratio, the same 30,000 updates on 4x the
#: experience (lever e); its evaluations every 32,000 steps keep the 8 of the other cells.
MANY_VEHICLES = (
    "num_envs=64",
    "frames_per_batch=1024",
    "utd_ratio=0.125",
    "total_frames=256000",
    "eval_every_frames=32000",
)
ADAPTIVE_PILOT_VARIANTS: dict[str, tuple[str, ...]] = {
    # lever (a): the box centred between the training-tuned and the train-current PIDs
    "prior-midpoint": ("residual_base=midpoint",),
    # (a) with (d) and (e): that box, trained on train-current with 64 vehicles
    "prior-midpoint-current-64": (
        "residual_base=midpoint",
        "scenario=train-current",
        *MANY_VEHICLES,
    ),
    # lever (b): the PID's integral state in the observation (a steady current shows there)
    "prior-integral": ("observation_integral=true",),
    # lever (c): critics that also see the current's velocity (asymmetric actor-critic)
    "prior-privileged": ("agent.privileged_critic=true",),
    # lever (d): each episode from train or train-current (train-mixture)
    "prior-mixture": ("scenario=train-mixture",),
    # lever (b): 20 frames (1 s) of history instead of 3 (150 ms)
    "prior-frames-20": ("observation_frames=20",),
    # the learner's smoothness term: CAPS on the actor's mean (weights a first guess: the
    # actor loss is in Q units, |Q| ~ 10^3)
    "prior-caps": ("agent.caps_temporal=10.0", "agent.caps_spatial=10.0"),
    # the smooth learner (uuv-bier-smooth's candidate): the box around the smooth fixed PID
    # (it meets the steady-state bound on baseline-S5) with CAPS on the actor's mean
    "prior-smooth-caps": (
        "residual_base=smooth",
        "agent.caps_temporal=10.0",
        "agent.caps_spatial=10.0",
    ),
    # the same around the robust smooth PID (its bound held on the worst 20 % of its
    # train-current tuning episodes: within the bound on all seven scenarios, S6 included)
    "prior-smooth-robust-caps": (
        "residual_base=smooth-robust",
        "agent.caps_temporal=10.0",
        "agent.caps_spatial=10.0",
    ),
    # and the reward's cost on the wrench's change beyond 50 N / 50 N m per step: the
    # robust PID sits at the edge of the limit cycle (its poles x 1/1.1 chatter at 177 N m
    # on baseline), so the learner has to feel where the edge is (c = 5: a DoF at twice
    # the bound costs 5/6 of a reward unit of C1 = 40 per step)
    "prior-smooth-robust-caps-rate": (
        "residual_base=smooth-robust",
        "agent.caps_temporal=10.0",
        "agent.caps_spatial=10.0",
        "task.wrench_rate_penalty=5.0",
    ),
}
for _name, _changes in ADAPTIVE_PILOT_VARIANTS.items():
    VARIANTS[_name] = (*VARIANTS[PRIOR_MAIN_VARIANT], *_changes)
#: Issue 33's combination, compared BIER vs CER over 5 seeds (``uuv-adaptive-main``): the
#: box around the oracle inside the midpoint box tuned on train-current
#: (``residual_base=box-current``: +0.0006..+0.0033 against the envelope on S3-S6 at a = 0,
#: -0.0012..-0.0021 on baseline-S2), trained on the paper's ``train``, where the learner adds
#: on nominal conditions (the pilot's ``prior-midpoint``: about +0.001 over its a = 0 on
#: baseline-S2, about 0 on S3-S6).
ADAPTIVE_MAIN_CHANGES = ("residual_base=box-current",)
#: The pilot's runs are the B1 ablation's length (64,000 steps, evaluation every 8,000).
OBJECTIVE_PILOT_TOTAL_FRAMES = 64_000
#: The reading the pilot found to learn best (its highest mean Table-1 baseline score over seeds),
#: with which BIER and CER are compared again (``uuv-objective-main``), at the pilot's length.
OBJECTIVE_MAIN_VARIANT = "terminal-value-residual"
OBJECTIVE_LENGTH = (
    f"total_frames={OBJECTIVE_PILOT_TOTAL_FRAMES}",
    "total_episodes=0",
    f"eval_every_frames={B1_ABLATION_EVAL_EVERY}",
)


#: The UUV studies that ran before the UUV presets' actor prior (``agent.action_prior=0.01``,
#: from the learning pilot and ``uuv-prior-main``): pinned at 0, so that their commands still
#: give the configurations they ran with (a cell's own setting, later in the overrides, wins).
NO_ACTION_PRIOR = "agent.action_prior=0.0"
BEFORE_ACTION_PRIOR = (
    "uuv-b1-ablation",
    "uuv-objective-pilot",
    "uuv-objective-main",
    "uuv-objective-scale",
    "uuv-objective-k15",
    "uuv-learning-pilot",
    "uuv-main",
    "uuv-uniform",
)


@dataclasses.dataclass(frozen=True)
class Run:
    """One training run of a study.

    Attributes:
        label: unique within its study; the run folder's name (``run_name``) and the result
            folder's name.
        preset: the trainer preset (``torchrl-bier train --preset``).
        seed: the run's seed.
        variant: the buffer variant (a key of :data:`VARIANTS` or any name); with ``preset`` it
            names the cell the report pools seeds in.
        overrides: ``key=value`` overrides, applied in order (the seed, log folder and run name
            are added by the runner).
    """

    label: str
    preset: str
    seed: int
    variant: str
    overrides: tuple[str, ...] = ()

    @property
    def is_uuv(self) -> bool:
        return self.preset.startswith("uuv")


@dataclasses.dataclass(frozen=True)
class Study:
    """A named grid of runs (see :data:`STUDIES`)."""

    name: str
    description: str
    runs: tuple[Run, ...]

    def __post_init__(self) -> None:
        labels = [r.label for r in self.runs]
        dup = sorted({x for x in labels if labels.count(x) > 1})
        if dup:
            raise ValueError(
                f"study {self.name!r}: run labels must be unique, repeated: {dup}."
            )

    @property
    def is_uuv(self) -> bool:
        return any(r.is_uuv for r in self.runs)

    def run(self, label: str) -> Run:
        for r in self.runs:
            if r.label == label:
                return r
        raise KeyError(f"study {self.name!r} has no run {label!r}.")


def grid(
    preset: str,
    variants: Iterable[str],
    seeds: Iterable[int],
    common: Sequence[str] = (),
) -> tuple[Run, ...]:
    """The runs of ``variants x seeds`` on one preset, labelled ``<task>-<variant>-seed<S>``.

    Seed-major order (every variant of seed 0, then of seed 1, ...): a study stopped half-way
    leaves complete seeds of every cell rather than all seeds of the first cells. ``common``
    overrides come before the variant's own (so a variant's setting wins).

    Examples:
        >>> [r.label for r in grid("hopper", ["bier", "cer"], [0, 1])]
        ['hopper-bier-seed0', 'hopper-cer-seed0', 'hopper-bier-seed1', 'hopper-cer-seed1']
    """
    short = TASK_SHORT.get(preset, preset)
    return tuple(
        Run(
            label=f"{short}-{v}-seed{s}",
            preset=preset,
            seed=s,
            variant=v,
            overrides=(*common, *VARIANTS[v]),
        )
        for s in seeds
        for v in variants
    )


def _study(name: str, description: str, *runs: Iterable[Run]) -> Study:
    return Study(
        name=name,
        description=description,
        runs=tuple(r for group in runs for r in group),
    )


_B1_ABLATION_LEN = (
    f"total_frames={B1_ABLATION_TOTAL_FRAMES}",
    "total_episodes=0",
    f"eval_every_frames={B1_ABLATION_EVAL_EVERY}",
    *LITERAL_READING,
)
#: The ablation's BIER cell keeps the B1 sequence length it began with (the default became 16
#: from the ablation's first three seeds).
ABLATION_BIER_SEQUENCE_LENGTH = "buffer.sequence_length=8"

STUDIES: dict[str, Study] = {
    s.name: s
    for s in (
        _study(
            "uuv-b1-ablation",
            "B1's replay rule on the UUV (B1 alone: trajectory sequences of 4, 8, 16, "
            "ERE single rows, exponential, uniform) and BIER with B1 sequences of 8 "
            "(the default when the ablation began); shortened runs.",
            *(
                (
                    *grid(UUV_PRESET, B1_RULES, [s], _B1_ABLATION_LEN),
                    # BIER as it ran when the ablation began (B1 sequences of 8, the
                    # provisional default then; pinned so that later seeds of the cell
                    # equal its first ones)
                    *grid(
                        UUV_PRESET,
                        ["bier"],
                        [s],
                        (*_B1_ABLATION_LEN, ABLATION_BIER_SEQUENCE_LENGTH),
                    ),
                )
                for s in range(5)
            ),
        ),
        _study(
            "uuv-objective-pilot",
            "BIER under the three success readings (terminate: the literal text; "
            "continue: full-horizon episodes, bonus once; terminal_value: the bonus plus "
            "C1 x steps left) with absolute poles, and continue / terminal_value with "
            "residual poles (a = 0 is the tuned PID); 2 seeds, 64,000 steps.",
            grid(
                UUV_PRESET,
                list(OBJECTIVE_VARIANTS),
                [0, 1],
                (*OBJECTIVE_LENGTH, RESIDUAL_SCALE_LN3),
            ),
        ),
        _study(
            "uuv-objective-main",
            "BIER vs CER (5 seeds each) under the reading the pilot found to learn best "
            f"({OBJECTIVE_MAIN_VARIANT}), 64,000 steps.",
            grid(
                UUV_PRESET,
                ["bier", "cer"],
                range(5),
                (
                    *OBJECTIVE_LENGTH,
                    RESIDUAL_SCALE_LN3,
                    *OBJECTIVE_VARIANTS[OBJECTIVE_MAIN_VARIANT][1:],
                ),
            ),
        ),
        _study(
            "uuv-objective-scale",
            "BIER, terminal_value, residual poles with kappa = ln 1.5 instead of ln 3; "
            "2 seeds, the pilot's length.",
            grid(
                UUV_PRESET,
                ["terminal-value-residual-k-ln1.5"],
                [0, 1],
                OBJECTIVE_LENGTH,
            ),
        ),
        _study(
            "uuv-objective-k15",
            "BIER vs CER (5 seeds each) under terminal_value with residual poles at "
            "kappa = ln 1.5 (uuv-objective-scale's setting), 64,000 steps.",
            grid(
                UUV_PRESET,
                ["bier", "cer"],
                range(5),
                (
                    *OBJECTIVE_LENGTH,
                    *VARIANTS["terminal-value-residual-k-ln1.5"][1:],
                ),
            ),
        ),
        _study(
            "uuv-learning-pilot",
            "One change each on top of uuv-objective-k15's reading (terminal_value, "
            "residual poles, kappa = ln 1.5): rewards x 0.1, a discounted terminal value, "
            "one residual per DoF, an actor prior toward the PID, one update per step; "
            "BIER, 2 seeds, 64,000 steps (control: uuv-objective-k15's BIER seeds 0-1).",
            grid(UUV_PRESET, list(LEARNING_PILOT_VARIANTS), [0, 1], OBJECTIVE_LENGTH),
        ),
        _study(
            "uuv-prior-main",
            "BIER vs CER (5 seeds each) with the learning pilot's best change: "
            "uuv-objective-k15's reading plus an actor prior toward the PID "
            "(agent.action_prior=0.01), 64,000 steps.",
            grid(
                UUV_PRESET,
                ["bier", "cer"],
                range(5),
                (
                    *OBJECTIVE_LENGTH,
                    *VARIANTS["terminal-value-residual-k-ln1.5"][1:],
                    *LEARNING_PILOT_VARIANTS[PRIOR_MAIN_VARIANT],
                ),
            ),
        ),
        _study(
            "uuv-current-pilot",
            "BIER with uuv-prior-main's setting trained on train-current (set point "
            "[0.1, 1.0], currents up to 1 m/s from any side, a jump in half of the "
            "episodes) instead of the paper's training distribution; 2 seeds, 64,000 steps "
            "(control: uuv-prior-main's BIER seeds 0-1).",
            grid(
                UUV_PRESET,
                ["k15-prior-0.01-train-current"],
                [0, 1],
                OBJECTIVE_LENGTH,
            ),
        ),
        _study(
            "uuv-adaptive-pilot",
            "Issue 33's levers, one each on top of uuv-prior-main's setting: the residual "
            "box centred between the training-tuned and the train-current PIDs "
            "(residual_base=midpoint), that box trained on train-current with 64 vehicles "
            "a batch, the PID's integral in the observation, a privileged critic, the "
            "train-mixture distribution, 20 frames of history, CAPS, the box around the "
            "smooth PID with CAPS (the smooth learner, 4 seeds), the same around the "
            "robust smooth PID, and with the reward's wrench-rate cost; BIER, 2 seeds, "
            "64,000 steps' worth of updates (control: uuv-prior-main's BIER seeds 0-1).",
            grid(UUV_PRESET, list(ADAPTIVE_PILOT_VARIANTS), [0, 1], OBJECTIVE_LENGTH),
            # the smooth learner's seeds 2-3 (its seed 1 met the bound on six scenarios of
            # seven and seed 0 on none: more seeds to select uuv-bier-smooth among)
            grid(UUV_PRESET, ["prior-smooth-caps"], [2, 3], OBJECTIVE_LENGTH),
        ),
        _study(
            "uuv-adaptive-main",
            "BIER vs CER (5 seeds each) with issue 33's combination: uuv-prior-main's "
            "setting with the residual box around the oracle inside the midpoint box tuned "
            "on train-current (residual_base=box-current), trained on train, 64,000 steps.",
            grid(
                UUV_PRESET,
                ["bier", "cer"],
                range(5),
                (
                    *OBJECTIVE_LENGTH,
                    *VARIANTS["terminal-value-residual-k-ln1.5"][1:],
                    *LEARNING_PILOT_VARIANTS[PRIOR_MAIN_VARIANT],
                    *ADAPTIVE_MAIN_CHANGES,
                ),
            ),
        ),
        _study(
            "uuv-main",
            "The paper's comparison on the UUV: BIER vs CER, 5 seeds (uuv-study preset).",
            grid(UUV_PRESET, ["bier", "cer"], range(5), LITERAL_READING),
        ),
        _study(
            "uuv-uniform",
            "Uniform replay on the UUV, 3 seeds (uuv-study preset), Table 1's third column.",
            grid(UUV_PRESET, ["uniform"], range(3), LITERAL_READING),
        ),
        _study(
            "hopper",
            "The paper's Hopper ablation: BIER, CER, B1 alone, B2 alone, 3 seeds; BIER and "
            "CER 5 seeds (the cross-task comparison).",
            grid(
                "hopper",
                ["bier", "cer", "b1", "b2"],
                range(3),
                (f"total_frames={HOPPER_TOTAL_FRAMES}", *MUJOCO_COMMON),
            ),
            # seeds 3-4 of BIER and CER only, after the first three seeds of every cell
            grid(
                "hopper",
                ["bier", "cer"],
                MUJOCO_EXTRA_SEEDS,
                (f"total_frames={HOPPER_TOTAL_FRAMES}", *MUJOCO_COMMON),
            ),
        ),
        _study(
            "hopper-b1-ablation",
            "B1's replay rule on Hopper (B1 alone), 2 seeds, shortened runs.",
            grid(
                "hopper",
                B1_RULES,
                [0, 1],
                (f"total_frames={HOPPER_B1_ABLATION_TOTAL_FRAMES}", *MUJOCO_COMMON),
            ),
        ),
        _study(
            "pendulums",
            "InvertedPendulum-v5 and InvertedDoublePendulum-v5: BIER vs CER, 3 seeds.",
            *(
                grid(
                    p,
                    ["bier", "cer"],
                    range(3),
                    (
                        f"total_frames={n}",
                        f"eval_every_frames={PENDULUM_EVAL_EVERY}",
                        *MUJOCO_COMMON,
                    ),
                )
                for p, n in PENDULUM_TOTAL_FRAMES.items()
            ),
        ),
        _study(
            "walker-cheetah",
            "Walker2d-v5 and HalfCheetah-v5: BIER vs CER, 5 seeds.",
            # seeds 0-2 of both tasks first (the order they ran in), then seeds 3-4
            *(
                grid(
                    p,
                    ["bier", "cer"],
                    seeds,
                    (f"total_frames={WALKER_CHEETAH_TOTAL_FRAMES}", *MUJOCO_COMMON),
                )
                for seeds in (range(3), MUJOCO_EXTRA_SEEDS)
                for p in ("walker2d", "halfcheetah")
            ),
        ),
    )
}
for _name in BEFORE_ACTION_PRIOR:
    STUDIES[_name] = dataclasses.replace(
        STUDIES[_name],
        runs=tuple(
            dataclasses.replace(r, overrides=(NO_ACTION_PRIOR, *r.overrides))
            for r in STUDIES[_name].runs
        ),
    )


def run_device(run: Run) -> str:
    """The device a run trains on: its last ``device=`` override, else its preset's.

    Examples:
        >>> run_device(Run("x", "hopper", 0, "bier", ("device=cuda:0",)))
        'cuda:0'
    """
    for override in reversed(run.overrides):
        key, _, value = override.partition("=")
        if key == "device":
            return value
    try:
        from torchrl_bier.training.config import PRESETS
    except ImportError:  # pragma: no cover - the package is installed with the runner
        return "cpu"
    preset = PRESETS.get(run.preset)
    return str(preset().device) if preset is not None else "cpu"
