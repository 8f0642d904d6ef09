"""The paper's numbers and the public references the study is compared with.

Everything here is transcribed, not measured: the paper's Table 1, its claims' numbers
(docs/paper.md), and public SAC results with their sources.
"""

from __future__ import annotations

WINDOW = 100  # the paper's moving window (episodes)


#: The paper's Table 1 (Chaffre et al., IEEE Access 11 (2023), Table 1), transcribed in
#: docs/paper.md#table-1-of-the-paper: scenario -> controller -> (RMSE, normalised
#: return mean, std). The paper gives no numbers for its PID; it says the PID did best on S4, S5.
PAPER_TABLE1 = {
    "baseline": {"CER": (0.036, 0.910, 0.046), "BIER": (0.033, 0.922, 0.025)},
    "s1": {"CER": (0.037, 0.907, 0.031), "BIER": (0.037, 0.935, 0.026)},
    "s2": {"CER": (0.035, 0.911, 0.046), "BIER": (0.032, 0.924, 0.024)},
    "s3": {"CER": (0.045, 0.877, 0.045), "BIER": (0.042, 0.912, 0.027)},
    "s4": {"CER": (0.148, 0.408, 0.296), "BIER": (0.121, 0.507, 0.253)},
    "s5": {"CER": (0.166, 0.356, 0.285), "BIER": (0.151, 0.429, 0.257)},
    "s6": {"CER": (0.180, 0.324, 0.222), "BIER": (0.164, 0.397, 0.217)},
}


PAPER_TABLE1_SOURCE = (
    "Chaffre et al. 2023, Table 1 (docs/paper.md#table-1-of-the-paper)"
)


# : The paper's best controller per scenario (section VII: BIER best on S1, S2, S3, S6;
# PID on S4, S5).
PAPER_BEST = {
    "s1": "BIER",
    "s2": "BIER",
    "s3": "BIER",
    "s4": "PID",
    "s5": "PID",
    "s6": "BIER",
}


#: The paper's UUV training claims (section V-D): episodes until each first beats the fixed PID.
PAPER_CROSSING = {"bier": 500, "cer": 1200}


#: The paper's MuJoCo end-of-training ratios BIER / CER (section VI;
#: docs/paper.md#8-the-mujoco-ablation).
PAPER_RATIO = {"hopper": 3.0, "walker2d": 2.0, "halfcheetah": 4.0}


#: Public SAC references at 1M steps (docs/paper.md#8-the-mujoco-ablation): source -> preset ->
#: return.
SAC_REFERENCES = {
    "Tianshou SAC (max average return within 1M steps, 10 seeds)": {
        "hopper": "3542 +- 52",
        "walker2d": "5007 +- 252",
        "halfcheetah": "12139 +- 1049",
        "inverted-pendulum": "1000",
        "inverted-double-pendulum": "9360",
    },
    "SpinningUp SAC (~1M steps)": {
        "hopper": "~3150",
        "walker2d": "~4250",
        "halfcheetah": "~11520",
    },
    "SAC paper (Haarnoja et al. 2018, ~1M steps)": {
        "hopper": "~3370",
        "walker2d": "~3740",
        "halfcheetah": "~10400",
    },
}


#: Tianshou's SAC at the step counts of this study's MuJoCo runs (read from its published curves, as
#: docs/paper.md#8-the-mujoco-ablation asks): the mean over 10 seeds of each seed's deterministic
#: evaluation (10 episodes) at that step, +- the std over seeds (ddof 0), gym v3 tasks, 1 update per
#: step after 10,000 random steps (as here); read from thu-ml/tianshou, commit 39acf209,
# : ``examples/mujoco/benchmark/<Task>-v3/sac/test_rew_10seeds.csv`` (columns ``rew``,
# ``rew:shaded``).
#: One evaluation point, not a maximum: single points are noisy (Hopper 2079 at 95k, 2505 at 105k).
SAC_AT_STEPS_SOURCE = (
    "Tianshou SAC, v3 tasks, mean +- std over 10 seeds at that step "
    "(thu-ml/tianshou@39acf209, examples/mujoco/benchmark/*/sac/test_rew_10seeds.csv)"
)


SAC_AT_STEPS = {
    "hopper": {
        50_000: (851.2, 372.5),
        100_000: (2613.5, 990.8),
        200_000: (3234.4, 314.2),
    },
    "walker2d": {
        50_000: (695.4, 413.9),
        100_000: (1305.2, 795.1),
        200_000: (2530.5, 1300.1),
    },
    "halfcheetah": {
        50_000: (4747.2, 345.0),
        100_000: (6514.6, 514.2),
        200_000: (8207.6, 928.3),
    },
}


def sac_reference_at(preset: str, steps: int | float | None) -> str:
    """Tianshou's SAC return at exactly ``steps`` (:data:`SAC_AT_STEPS`), or ``"—"``.

    Examples:
        >>> sac_reference_at("hopper", 100_000), sac_reference_at("hopper", 90_000)
        ('2613.5 +- 990.8', '—')
        >>> sac_reference_at("x", 1)
        '—'
    """
    ref = SAC_AT_STEPS.get(preset, {}).get(int(steps or 0))
    return "—" if ref is None else f"{ref[0]:.1f} +- {ref[1]:.1f}"


#: This project's orientation run (issue "The paper's comparison, measured", 2026-12-15): one seed
#: of ``--preset hopper buffer.kind=uniform``, deterministic evaluation at these steps.
HOPPER_UNIFORM_ORIENTATION = {
    20_000: 194,
    40_000: 235,
    60_000: 585,
    80_000: 808,
    100_000: 981,
}


#: The MuJoCo tasks where the paper finds no difference between BIER and CER (section VI).
PAPER_NO_DIFFERENCE = ("inverted-pendulum", "inverted-double-pendulum")
#: The MuJoCo training lengths the presets read into the paper, which gives none
#: (docs/paper.md#8-the-mujoco-ablation: "step counts, seeds: not given"); the runs here are
#: shorter, so every comparison with the paper's factors says how long they were.
PAPER_LENGTH_READING = {
    "inverted-pendulum": 100_000,
    "inverted-double-pendulum": 200_000,
    "hopper": 1_000_000,
    "walker2d": 1_000_000,
    "halfcheetah": 1_000_000,
}


def paper_length(preset: str) -> str:
    """How long the paper trained on a MuJoCo task, as the report words it.

    Examples:
        >>> paper_length("hopper")
        'the paper trained longer: it gives no step count, the presets read 1,000,000 steps'
    """
    n = PAPER_LENGTH_READING.get(preset)
    return "the paper trained longer: it gives no step count" + (
        f", the presets read {n:,} steps" if n else ""
    )


def paper_claim(preset: str) -> str | None:
    """The paper's claim on a task, as the figures write it; None when it makes none.

    Examples:
        >>> paper_claim("walker2d")
        'paper: BIER about 2x CER at the end of training'
        >>> paper_claim("inverted-pendulum"), paper_claim("ant")
        ('paper: no difference between BIER and CER', None)
    """
    if preset in PAPER_RATIO:
        return f"paper: BIER about {PAPER_RATIO[preset]:g}x CER at the end of training"
    if preset in PAPER_NO_DIFFERENCE:
        return "paper: no difference between BIER and CER"
    if preset.startswith("uuv"):
        return (
            f"paper: BIER first beats the PID after ~{PAPER_CROSSING['bier']} episodes, "
            f"CER after ~{PAPER_CROSSING['cer']}"
        )
    return None
