"""Writes ``docs/REPRODUCTION.md``: the measured answer to each claim of the paper (prose written
by hand, below) followed by the tables and figures that ``experiments/study_report.py``
recomputes from ``docs/results/`` alone.

    .venv/bin/python experiments/reproduction.py          # regenerates every table and figure too

Edit the prose here when a study adds results; the numbers in the tables always come from the
committed results.
"""
from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from study_report import assemble_reproduction  # noqa: E402

INTRO = """
Every number below is recomputed by `python experiments/reproduction.py` (which calls
`experiments/study_report.py`) from the runs committed under `docs/results/<study>/` (each with
its configuration, CSV logs, summary, evaluation table and `run_meta.json`: commit, machine, wall
time). Runs: `experiments/study.py`, two at a time on the project's 2-core x86-64 Xeon VM (no GPU,
one torch thread per run), 2026-12-15 onwards. Statistics: means and IQMs over seeds with 95 %
stratified-bootstrap CIs and probabilities of improvement (rliable), differences and ratios with
`scipy.stats.bootstrap`. A cell with one seed has no CI, and a comparison of one seed per arm is
reported as **not determinable**, whatever its point estimate.

**Scale.** A run here is capped at about 45 minutes of one core. The UUV study runs are
`uuv-study` (240,000 steps of 16 vehicles: 480 episodes' worth, about 16 % of the paper's 3000;
SAC v2 with automatic temperature instead of v1 with a fixed one, see the README's fidelity
table); the B1 ablation runs are shorter still (64,000 steps, 128 episodes' worth). The fixed PID
every learned controller is compared with is strong: tuned on the full-horizon Table-1 metric, it
scores 0.93 on the training distribution, above the paper's BIER (0.922) on every scenario.

**Status (end of 2026-12-15).** Finished: the fixed PID on every scenario and the UUV B1
ablation (7 variants x 2 seeds, and the first runs of seed 2; 64,000 steps each). Not yet run: the UUV main grid (BIER vs CER,
5 seeds), the uniform baseline and every MuJoCo study; their sections say so and give the
command that runs them (the runner resumes where it stopped).
"""

PROSE = {
    "uuv-training": (
        "**Not determinable yet**: the `uuv-main` study (BIER and CER, 5 seeds of `uuv-study`) has not "
        "run. What the shorter runs show so far: no learned controller of the B1 ablation (128 "
        "episodes' worth of steps) reaches the fixed PID's 0.93 on its periodic full-horizon "
        "evaluation; their best evaluations are 0.80-0.89 and fall back later in the run (see the "
        "ablation's curves below)."
    ),
    "uuv-table1": (
        "**Not determinable yet** (no `uuv-main` run). The fixed PID's row is measured (500 episodes "
        "per scenario, the same episodes every study run is evaluated on); the B1 ablation's final "
        "policies are in the ablation's Table 1 below. Both RMSE readings are reported: (b), the "
        "per-step RMSE over the six components, is the one whose magnitude matches the paper's."
    ),
    "b1-default": (
        "B1 alone (`buffer.kind=b1`) with each replay rule, and BIER as it was when the ablation began (B1 sequences of 8), 64,000 steps of "
        "`uuv-study`. {B1_VERDICT}"
    ),
    "mujoco-pendulums": "**Not run yet.**",
    "mujoco-hopper": "**Not run yet.** For scale, one seed of `--preset hopper buffer.kind=uniform` measured "
                     "on 2026-12-15 (before this study): deterministic evaluation 194 / 235 / 585 / 808 / 981 "
                     "at 20k / 40k / 60k / 80k / 100k steps.",
    "mujoco-walker-cheetah": "**Not run yet.**",
}

#: The reading of the B1 ablation, written from its tables (update it when seeds are added).
B1_VERDICT = (
    "**Measured (3 seeds of every variant, 64,000 steps each; seeds 3-4 not run: the main grid took "
    "the machine).** Final evaluation (32 deterministic full-horizon `baseline` episodes at 64k "
    "steps), mean of 3 seeds: sequences of 16 0.820, exponential 0.817, ERE 0.812, uniform 0.806, "
    "sequences of 4 0.799, sequences of 8 0.734 (0.649 / 0.742 / 0.811), BIER (B1 sequences of 8 + "
    "B2) 0.738. Evaluation AUC (mean of the 8 periodic evaluations): sequences of 16 0.801, the "
    "others 0.781-0.789, BIER 0.764. On the training episodes no rule differs. **Decision:** the "
    "default `sequence_length` became 16 (from the provisional 8) before `uuv-main` started: the "
    "nominal best of every B1 rule on both evaluation scores, and within the paper's rule "
    "(successive transitions of one trajectory). Plainly: it is not a significant winner (the "
    "seeds' spread, 0.05-0.15 on a final evaluation, is as large as the differences between the "
    "rules, and bootstrap CIs over 3 seeds understate it); the paper-faithful rule is not better "
    "than single-row rules here, at length 8 it was worse on the final policy, and adding B2 (BIER) "
    "lowered every score at this length. Every learned controller stays far below the fixed PID (0.93)."
)


def main() -> int:
    prose = dict(PROSE)
    prose["b1-default"] = prose["b1-default"].replace("{B1_VERDICT}", B1_VERDICT)
    path = assemble_reproduction(prose, intro=INTRO)
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
