"""Writes ``docs/REPRODUCTION.md``: the measured answer to each claim of the paper (prose written
by hand, below) followed by the tables and figures that ``experiments/study_report.py``
recomputes from ``docs/results/`` alone.

    .venv/bin/python -m experiments.reproduction                   # regenerates every table and figure too
    .venv/bin/python -m experiments.reproduction --no-regenerate   # prose only, over the tables already written

Edit the prose here when a study adds results; the numbers in the tables always come from the
committed results.
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.reproduction"
    )

import argparse
import os

from experiments.study_report import assemble_reproduction

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

INTRO = """
Every number below is recomputed by `python -m experiments.reproduction` (which calls
`experiments/study_report.py`) from the runs committed under `docs/results/<study>/` (each with
its configuration, CSV logs, summary, evaluation table and `run_meta.json`: commit, machine, wall
time). Runs: `experiments/study.py`, two at a time on the project's 2-core x86-64 VM (Intel Xeon
until 2026-12-16, AMD EPYC on 2026-12-17; no GPU, one torch thread per run), 2026-12-15 onwards. Statistics: means and IQMs over seeds with 95 %
stratified-bootstrap CIs and probabilities of improvement (rliable), differences and ratios with
`scipy.stats.bootstrap`. A cell with one seed has no CI, and a comparison of one seed per arm is
reported as **not determinable**, whatever its point estimate.

**Scale.** A run here is sized to about 45 minutes of one core (the UUV main grid's runs took 36-55 min of training: the AMD EPYC VM ran 4 of its 10 runs over that). The UUV study runs are
`uuv-study` (240,000 steps of 16 vehicles: 480 episodes' worth, about 16 % of the paper's 3000;
SAC v2 with automatic temperature instead of v1 with a fixed one, see the README's fidelity
table); the B1 ablation runs are shorter still (64,000 steps, 128 episodes' worth; on Hopper 50,000
steps, half the Hopper grid's 100,000). The fixed PID
every learned controller is compared with is strong: tuned on the full-horizon Table-1 metric, it
scores 0.93 on the training distribution and matches or beats the paper's BIER on every scenario (Table 1 below: above it on baseline, S2 and S4-S6, equal on S1 and S3 at three decimals).

**The objective (2026-12-18, afternoon).** The literal success rule pays more for hovering just outside the
threshold than for stabilising, against the paper's stated intent; the UUV studies `uuv-main`,
`uuv-uniform` and `uuv-b1-ablation` (the literal reading) trained under it. The section "UUV objective" measures
the readings that honour the sentence, the ceiling of simple adaptive schedules over the PID (+0.007), and
the pilot that chose `terminal_value` with residual poles; `uuv-objective-main` re-runs BIER vs CER under it
(5 seeds each, 64,000 steps), shown next to the literal-reading results in the two UUV claims below.

**Status (2026-12-18).** Finished: the fixed PID on every scenario; the UUV B1 ablation (7
variants x 3 seeds, 64,000 steps each), which set B1's `sequence_length` to 16; the UUV main grid
(`uuv-main`, BIER vs CER, 5 seeds each); the uniform UUV baseline (`uuv-uniform`, 3 seeds);
InvertedPendulum and InvertedDoublePendulum (BIER vs CER, 3 seeds each); Hopper (BIER, CER, B1
alone, B2 alone, 3 seeds each, 100,000 steps); the Hopper B1 ablation ({HOPPER_B1_DONE}). Not run:
Walker2d and HalfCheetah, which the issue asks for "if the budget allows" (about 5 core-hours);
their section gives the measured per-run cost and the command (the runner resumes where it
stopped; `--finish-by HH:MM --unmeasured-cost 26` starts only runs that end in time).

**Status (2026-12-25).** Added: the oracle of every scenario, the oracle inside the action box,
the adaptive-control pilot (`uuv-adaptive-pilot`) and its 5 + 5 comparison
(`uuv-adaptive-main`), the robust smooth PID and the smooth learner, `uuv-prior-main`'s last
three seeds (now 5 + 5), the cross-task answer (`cross-task`: Hopper 5 + 5 seeds, HalfCheetah
4 + 4, Walker2d 3 + 3, all 100,000 steps). Not run, for time (~23-35 min a run on one core):
Walker2d's seeds 3-4 and HalfCheetah's seed 4 (6 runs; `python -m experiments.study --study
walker-cheetah --jobs 2 --git-commit` runs and resumes them). **Status (2026-12-20).**
Added: the section "UUV: a learned controller that adds to the PID it
starts from" (the learning pilot, `uuv-prior-main`, the oracle and the robust PID, training on
`train-current`, the shipped policy against both PIDs). Not finished, for time (a 64,000-step run
took 30-40 min of one core on this machine, three times the ~10 min measured before): the
learning pilot's second seeds, the second seed of
`uuv-current-pilot`, the oracle of S1, S2, S3 and S5; `python -m experiments.study` resumes each
where it stopped.
"""

PROSE = {
    "uuv-learning": "{UUV_LEARNING}",
    "uuv-training": "{UUV_TRAINING}",
    "uuv-table1": "{UUV_TABLE1}",
    "uuv-objective": "{UUV_OBJECTIVE}",
    "b1-default": (
        "B1 alone (`buffer.kind=b1`) with each replay rule, and BIER as it was when "
        "the ablation began (B1 sequences of 8), 64,000 steps of "
        "`uuv-study`. {B1_VERDICT}"
    ),
    "mujoco-pendulums": (
        "**Consistent with the paper at the end of training (no difference); on "
        "InvertedDoublePendulum "
        "CER learns faster.** 3 seeds per arm. InvertedPendulum-v5, 30,000 steps "
        "(2026-12-16): BIER's "
        "final deterministic evaluation is 1,000 on every seed, CER's on 2 of 3 (143.6 on seed 0); "
        "evaluation AUC 371.0 against 324.8; every BIER - CER CI includes 0. "
        "InvertedDoublePendulum-v5, "
        "50,000 steps (2026-12-17, AMD EPYC VM): both arms end at the task's ceiling "
        "(final evaluation "
        "9,357 against 9,356, BIER - CER 1.5 [-3.1, 6.0]), but **CER gets there "
        "sooner**: evaluation "
        "AUC 5,938 [5,683, 6,264] against 6,639 [6,634, 6,646], BIER - CER -700 [-955, -376] (CI "
        "below 0, 3 seeds). Both tasks saturate, so the end of training cannot tell buffers apart, "
        "which is what the paper reports; the paper does not report the speed of learning on them."
    ),
    "mujoco-hopper": (
        "**Not reproduced at this scale: at the end BIER is nominally ahead of CER, "
        "but neither 3x nor significantly; "
        "B1 + B2 beats B2 alone clearly and B1 alone not at all; B2 alone is worst "
        "from the start, not best "
        "early.** (This paragraph is the ablation of 2026-12-18, 3 seeds per cell; BIER and "
        "CER have 5 + 5 seeds since 2026-12-25: BIER / CER 1.516 [0.733, 3.217] on the final "
        "evaluation, still not determinable, and 1.648 [1.084, 2.986] on the mean of the last "
        "three evaluations, above 1 but below the paper's 3x; the generated block below and "
        "the `hopper` report's claims give them.) "
        "3 seeds per cell, 100,000 steps each (10k random warm-up, 90,000 "
        "updates: 10 % of the "
        "paper's 1M), 2026-12-18, AMD EPYC VM, 22.9-28.6 min a run. Final "
        "deterministic evaluation (10 "
        "episodes at 100k steps), mean over seeds: BIER 1,641 [835, 3,076], CER 1,313 "
        "[629, 2,625], B1 "
        "alone 1,767 [841, 2,389], B2 alone 88 [-1, 205]. BIER / CER is 1.25 [0.45, "
        "3.68] on the final "
        "evaluation and 1.55 [0.86, 3.12] on the mean of the last three evaluations: "
        "the paper's 3x lies "
        "inside both CIs, and so does 1, so the claim is not determinable with 3 "
        "seeds; one reading goes "
        "BIER's way: on evaluation AUC (the whole run) BIER leads CER by 291 [24, "
        "507] (ratio 1.52 [1.03, "
        "2.26], CI above 1; a bootstrap CI over 3 seeds is coarse). B2 alone "
        "(only the 10,000-transition optimistic memory) collapses on every seed (last "
        "three evaluations "
        "0.6-69): BIER - B2 alone 1,553 [738, 2,966] (holds), but BIER - B1 alone is "
        "-126 [-1,376, 1,308] "
        "on the final evaluation and 163 [-849, 1,154] on the last three: B1 alone "
        "does as well as BIER. "
        '"B2 alone is best early" does not hold: it is the worst cell from the first '
        "evaluation after "
        "the warm-up on (first third of the evaluations: BIER 338, B1 alone 332, CER "
        "320, B2 alone 76). "
        "Our SAC is at the level of the field at this step count: Tianshou's SAC at "
        "100k steps (Hopper-v3, "
        "10 seeds) is 2,614 +- 991 (std over seeds); our BIER, CER and B1 seeds end "
        "at 629-3,076, inside "
        "that spread. One 10-episode evaluation is noisy (a BIER seed: 2,557 at 80k, "
        "1,041 at 90k, 3,076 "
        "at 100k), hence the mean of the last three next to it."
    ),
    "mujoco-walker-cheetah": (
        "The answer per task (first below) is generated from the runs committed under "
        "`docs/results/walker-cheetah/` (`python -m experiments.study_report --study "
        "walker-cheetah cross-task`): the number of seeds, the final evaluations and BIER / CER "
        "with its 95 % CI against the paper's factor. **The runs are 100,000 steps** (10k "
        "random warm-up, 90,000 updates, an evaluation of 10 deterministic episodes every "
        "10,000 steps), as the Hopper grid's, so the tasks stay comparable; the paper trained "
        "longer (it gives no step count; the presets read 1M steps), so its factors are held "
        "against runs a tenth of the presets' length. What a run costs was measured before the "
        "grid: pilots on 2026-12-17 (AMD EPYC VM, one free core each) ran 68-70 (Walker2d-v5) "
        "and 72-74 (HalfCheetah-v5) updates/s, ~22-26 min a run; each run's own wall time is in "
        "`provenance.md` of the study's report. Public SAC at 100k steps for scale (Tianshou, "
        "10 seeds, v3 tasks): Walker2d 1305 +- 795, HalfCheetah 6515 +- 514 (*references* "
        "below)."
    ),
    "mujoco-cross-task": (
        "Generated from the committed runs of `pendulums`, `hopper` and `walker-cheetah` "
        "(`python -m experiments.study_report --study cross-task`): per task BIER / CER with "
        "its 95 % CI and the reading against the paper; across the tasks the IQM of the final "
        "evaluations normalised by CER's mean on each task and the probability of improvement "
        "(rliable, stratified bootstrap); and the steps each buffer needs to reach 0.8 x CER's "
        "final return, the seeds that never do kept as censored (Kaplan-Meier medians). A task "
        "without runs is listed as missing. The runs are shorter than the paper's (30,000 / "
        "50,000 steps on the pendulums, 100,000 on the others)."
    ),
}

#: The reading of the B1 ablation, written from its tables (update it when seeds are added).
B1_VERDICT = (
    "**Measured (3 seeds of every variant, 64,000 steps each; seeds 3-4 not run: the "
    "main grid took "
    "the machine).** Final evaluation (32 deterministic full-horizon `baseline` episodes at 64k "
    "steps), mean of 3 seeds: sequences of 16 0.820, exponential 0.817, ERE 0.812, uniform 0.806, "
    "sequences of 4 0.799, sequences of 8 0.734 (0.649 / 0.742 / 0.811), BIER (B1 sequences of 8 + "
    "B2) 0.738. Evaluation AUC (mean of the 8 periodic evaluations): sequences of 16 0.801, the "
    "others 0.781-0.789, BIER 0.764. On the training episodes no B1 rule differs from sequences of 8 (every CI includes 0); BIER is below it over all training episodes (sequences of 8 - BIER 0.013 [0.006, 0.020]). **Decision:** the "
    "default `sequence_length` became 16 (from the provisional 8) before `uuv-main` started: the "
    "nominal best of every B1 rule on both evaluation scores, and within the paper's rule "
    "(successive transitions of one trajectory). Plainly: it is not a significant winner (the "
    "range of the three seeds' final evaluations, 0.02-0.16 per rule, is as large as "
    "the differences between the "
    "rules, and bootstrap CIs over 3 seeds understate it); the paper-faithful rule is not better "
    "than single-row rules here, at length 8 it was worse on the final policy, and "
    "adding B2 (BIER) "
    "left the final evaluation where it was at this length (0.738 against 0.734) and "
    "lowered the evaluation "
    "AUC (0.764 against 0.787) and the training scores. Every learned controller "
    "stays far below the fixed PID (0.93)."
)

#: How far the Hopper B1 ablation got (the intro's status line).
HOPPER_B1_DONE = (
    "the six B1 rules, 50,000 steps each: 2 seeds of sequences of 4, 8 and 16, 1 seed of ERE, "
    "exponential and uniform; their seed 1 was not run, for time"
)
#: The reading of the Hopper B1 ablation, written from its tables.
HOPPER_B1_VERDICT = (
    "**Hopper (`hopper-b1-ablation`, B1 alone, 50,000 steps, 2026-12-18, AMD EPYC VM, "
    "13.8-15.4 min a "
    "run): not determinable; the default stays.** 2 seeds of sequences of 4 / 8 / 16, "
    "1 seed of ERE, "
    "exponential and uniform (their seed 1 was not run: the session's time went to the uniform UUV "
    "runs). Final deterministic evaluation (10 episodes at 50k), mean of the seeds: sequences of 8 "
    "463.6 (646.2 / 281.1), of 4 416.8 (513.1 / 320.5), of 16 387.2 (345.4 / 429.0); "
    "one seed each: "
    "exponential 336.5, ERE 316.0, uniform 290.1. Evaluation AUC: sequences of 4 "
    "347.9, of 16 258.6, "
    "of 8 255.4, the single-row rules 213.6-218.2. The two seeds of one rule differ "
    "by up to 365 (of 8), "
    "more than any two rules, so no rule is shown better; nominally the "
    "trajectory-sequence rules (the "
    "paper's) are ahead of the single-row ones on Hopper at this length, and shorter "
    "sequences ahead "
    "of 16. The default `sequence_length=16` is kept: it is the UUV ablation's "
    "choice, the UUV is the "
    "paper's task, and every main grid ran with it. A check of determinism came with "
    "it: the 50,000-"
    "step runs of sequences of 16 reproduce the first 50,000 steps of the Hopper "
    "grid's B1-alone runs "
    "(100,000 steps, same seeds 0 and 1) to every digit of every evaluation."
)

#: The reading of ``uuv-main`` (update it when seeds are added; the numbers are the tables' below).
UUV_TRAINING = (
    "**Does not hold at this scale** (5 seeds per arm, 240,000 steps = 955-1,275 training episodes "
    "each, i.e. as many episodes as the paper's crossing points, but 16 % of its steps). Neither "
    "learned controller reaches the fixed PID. On the training episodes (moving mean of 100, "
    "episodes ending at success, as the paper draws them) BIER ends at 0.702 [0.691, "
    "0.710] and CER "
    "at 0.728 [0.712, 0.745] against 0.766 for the fixed PID on the same kind of "
    "episodes: **no seed "
    'of either arm crosses the PID** ("not within N episodes" in the table below), so "BIER first '
    'beats the PID after about 500 episodes, CER after about 1200" is not confirmed and the '
    "time-to-PID ratio is not determinable. The periodic deterministic full-horizon "
    "evaluation (the "
    "Table-1 metric) is flat from its first point on: the mean over seeds is already "
    "0.79 (BIER) and "
    "0.74 (CER) at 16,000 steps (about 30 episodes' worth) and stays within 0.70-0.82 to the end "
    "(single seeds 0.52-0.87), against the PID's 0.934: the learned controllers reach their level "
    "early and do not improve on it at this scale (for orientation, not as an explanation: the "
    "fixed controller tuned on the training return, the reward SAC maximises, scores 0.808 on this "
    "metric, where both settle; the one tuned on the metric itself 0.934; README, PID table); at the end BIER 0.794 [0.782, 0.806] and CER 0.808 [0.797, 0.817] (both CIs far below the PID). "
    "BIER's spread across training episodes is not smaller than CER's (CER - BIER 0.001 [-0.003, "
    "0.005]), and both arms drop far below the PID about equally often (22-37 % of the second "
    "half's episodes more than 0.1 below it for BIER, 26-29 % for CER), not only CER. **If "
    "anything, CER is slightly ahead**: BIER - CER on the final evaluation is -0.013 "
    "[-0.029, 0.002] "
    "(with 3 seeds it was -0.011 [-0.020, -0.001]; the two added seeds widened the CI "
    "to include 0) "
    "and on the last 100 training episodes -0.027 [-0.047, -0.008]; CER's runs reach success more "
    "often during training (more, shorter episodes: 1,182-1,275 against 955-1,127). Seeds 0-2 ran "
    "on 2026-12-16 on a 2-core Intel Xeon VM, seeds 3-4 on 2026-12-17 on a 2-core AMD EPYC VM "
    "(`run_meta.json`: machine and commit of every attempt). The commits differ from run to run "
    "because the runner commits each finished run's results; the package code (`torchrl_bier/`) "
    "is the same for seeds 0-3 but for the shipped policy's files, which training does not read, "
    "and seed 4 adds the scalar step for at most 8 vehicles, which does not run in a 16-vehicle "
    "training or a 32- or 500-episode evaluation (`git diff --stat` between the recorded commits); "
    "`uuv-cer-seed2` records `+dirty` (uncommitted edits somewhere in the tree when it finished; "
    "which ones is not recorded). **Uniform replay** (`uuv-uniform`, 3 seeds, "
    "2026-12-18, AMD EPYC VM) "
    "lands where the two prioritised buffers do: final evaluation 0.808 [0.786, "
    "0.830] (BIER 0.794, CER "
    "0.808), last 100 training episodes 0.705 [0.700, 0.714] (BIER 0.702, CER 0.728), "
    "no seed crosses the "
    "PID within its 1,246-1,263 episodes, and 29-38 % of the second half's episodes "
    "drop more than 0.1 "
    "below it. Per-seed values are in the tables below."
    "\n\n**Under the reading that honours the paper's sentence** "
    "(`uuv-objective-main`, 5 seeds per arm, "
    "64,000 steps = 441-459 training episodes per run, residual poles; tables and curves marked "
    "*uuv-objective-main* below): **the learned controllers start at the fixed PID "
    "and stay just below it**: "
    "final evaluation BIER - PID -0.006 [-0.008, -0.003], CER - PID -0.017 [-0.032, "
    "-0.007] (both CIs below 0). "
    "The training-curve crossings (2 of 5 BIER seeds, 5 of 5 CER seeds, at episodes "
    "312-429) are not the paper's "
    "claim in this setting: a residual policy starts at the PID, and its stochastic "
    "training episodes sit at the "
    "PID's training-episode level (0.766) from the start (BIER - PID on the last 100 "
    "training episodes -0.004 "
    "[-0.008, 0.000], CER +0.002 [-0.002, 0.006]), so a crossing there is noise "
    "around the start, not learning "
    "past it. **BIER ends above CER** (final evaluation 0.012 [0.001, 0.027], CI "
    "above 0 with 5 seeds), the "
    "opposite of the literal reading's nominal result; spread and drops: not "
    "determinable. BIER's seeds 0 and 1 "
    "reproduce the pilot's `terminal_value` + residual seeds 0 and 1 to every digit "
    "(same configuration; "
    "determinism check)."
)
UUV_TABLE1 = (
    "**BIER >= CER on every scenario: does not hold; the fixed PID is best on every scenario, not "
    "only S4 and S5.** Final policies of `uuv-main` (5 seeds per arm), 500 episodes per scenario, "
    "the same episodes for every controller. CER is nominally ahead on all seven scenarios; "
    "BIER - CER has its CI below 0 on S1 (-0.030 [-0.042, -0.015]) and S2 (-0.015 [-0.029, "
    "-0.001]) and includes 0 elsewhere. The tuned fixed PID (0.84-0.94) is above both everywhere. "
    "On the hard scenarios S4-S6 the learned controllers' returns (BIER 0.43-0.60, CER 0.49-0.63) "
    "are at or above the paper's (BIER 0.51 / 0.43 / 0.40, CER 0.41 / 0.36 / 0.32); on the "
    "nominal ones (baseline, S1, S2: 0.80-0.85) they are well below the paper's 0.91-0.94. One "
    "reading goes BIER's way: its policies meet the success condition (100 consecutive steps "
    "within 0.05 on every error) in far more episodes than CER's (baseline 0.91 [0.85, 0.97] "
    "against 0.49 [0.33, 0.65]; S3-S6 0.15-0.30 against 0.05-0.10), while CER's track with a "
    "smaller error on average (RMSE (a) 0.115 against 0.122 on baseline), which is what the "
    "normalised return rewards. Both RMSE readings are reported: on baseline-S3 (b), the per-step "
    "RMSE over the six components, is the one whose magnitude matches the paper's (0.02-0.04 "
    "against 0.03-0.05), on S4-S6 the paper's (0.12-0.18) lies between (b) (0.04-0.06) and (a) "
    "(0.14-0.23): the paper does not say which it computed. **Uniform replay** (3 "
    "seeds, third column) "
    "is where CER is on the nominal scenarios (baseline 0.817, S1 0.838, S2 0.815) "
    "and below both on the "
    "hardest (S5 0.360, S6 0.323); BIER - uniform has its CI below 0 on S1 only (-0.022 [-0.041, "
    "-0.003]) and includes 0 elsewhere (nominally BIER's way on S3-S6): neither "
    "prioritised buffer is shown to beat uniform "
    "replay at this scale. Uniform's policies meet the success condition about as often as BIER's "
    "(baseline 0.90, S3-S6 0.16-0.27), CER's far less often: the low success rate "
    "goes with CER's rule "
    "(the newest transition in every batch), not with the absence of prioritisation."
    "\n\n**Under the reading that honours the paper's sentence** "
    "(`uuv-objective-main`: `task.success_mode="
    "terminal_value`, residual poles, 64,000 steps, 5 seeds per arm, 2026-12-18, "
    "Intel Xeon VM; the tables marked "
    "*uuv-objective-main* below): **BIER >= CER holds on baseline, S1 and S2** (BIER "
    "- CER 0.010 [0.001, 0.023], "
    "0.009 [0.001, 0.021], 0.011 [0.002, 0.024]) and is not determinable on S3-S6 "
    "(CIs include 0, nominally "
    "BIER's way everywhere). **The fixed PID is still ahead on every scenario** (on "
    "S1 within the CI): BIER - PID -0.005 [-0.007, "
    "-0.001] on baseline, -0.003 [-0.005, 0.001] on S1 (CI includes 0), -0.004 on S2, "
    "-0.028 on S3, and -0.10 to "
    "-0.18 on S4-S6; CER is further below (-0.012 to -0.185). Against the literal "
    "reading's runs (`uuv-main`, "
    "240,000 steps) both learned controllers gain 0.08-0.13 on baseline-S2, 0.15-0.19 "
    "on S3 and 0.14-0.26 on "
    "S4-S6, in a quarter of the steps: the reading, not the buffer, was what held the "
    "learned controllers "
    "back.\n"
)


UUV_OBJECTIVE = (
    "**The literal reading breaks the sentence; `continue` and `terminal_value` "
    "honour it, and under them learning "
    "happens; the best learned controller starts at the tuned PID (residual poles) "
    "and ends 0.007 below it on "
    "baseline, far below it under strong currents. No learned controller beats the PID here.** "
    "Measured 2026-12-18 on the 2-core Intel Xeon VM (one torch thread per run).\n\n"
    "*What each reading pays* (`python -m experiments.incentives`: 64 `train` "
    "episodes, the same for every "
    "controller, rewards computed from the recorded errors by the rule's naive reference "
    "`torchrl_bier.envs.task.episode_rewards`). Under the literal rule (`terminate`) "
    "the PID that never succeeds "
    "collects 3.1x the return of the PID that stabilises at ~138 steps, and more also "
    "when discounted (2,524 "
    "against 2,202 at gamma 0.99): SAC is paid to hover just outside the threshold. "
    "Under `continue` and "
    "`terminal_value` the order flips, discounted and not. B2 sees the reward as "
    "paid: under `terminal_value` a "
    "success step pays up to ~17,000, the running mean (~143 per transition) lies "
    "above every tracking reward, and "
    "B2 admits about 1 % of transitions (essentially the success steps); under "
    "`continue` it admits ~80 %, under "
    "`terminate` ~50 %. A property test over synthetic error sequences "
    "(`tests/envs/test_success_modes.py`) shows "
    "that `continue` and `terminal_value` make stabilising from any step beat every "
    "trajectory that does not "
    "(undiscounted and at 0.99, both success-reward readings) and exhibits the "
    "literal rule's counter-example.\n\n"
    "{INCENTIVES}\n\n"
    "*The headroom: how much better than the fixed PID can a pole schedule be?* "
    "(`python -m experiments.headroom`, "
    "21.5 min of one core: three adaptive schedules tuned with the PID's own "
    "differential-evolution scheme and "
    "budget, re-scored on the PID's 500 final `train` episodes, paired CIs over "
    "episodes.) **+0.007** on the "
    "training distribution (0.940 against 0.933; every schedule's CI excludes 0), "
    "gained in the opening transient "
    "(the time switch flips at step 27: a faster surge pole first, slower, more "
    "damped poles once settled); the "
    "same on S1 and S2, nothing on S3, and below the PID on S5 and S6 (-0.006 to "
    "-0.055), where the current jumps "
    "or is strong. That is the whole margin a learned schedule is chasing on the "
    "nominal scenarios, about 2 % of "
    "the PID's distance to a perfect score.\n\n"
    "{HEADROOM}\n\n"
    "*The pilot* (`uuv-objective-pilot`: BIER, 2 seeds per cell, 64,000 steps of "
    "`uuv-study`, 10.5-11.4 min a "
    'run, 2026-12-18; tables and curves below; with 2 seeds a "CI" over seeds is '
    "little more than their "
    "range). **Learning happens under the new readings with absolute poles**: the "
    "periodic full-horizon "
    "evaluation of `continue` rises from 0.70-0.71 at 8,000 steps to 0.85-0.87 at "
    "best and ends at 0.84 (final "
    "evaluation, mean of 2 seeds), against 0.74 for the literal rule and 0.79 for "
    "`terminal_value`; Table 1's "
    "baseline: `continue` 0.851, `terminal_value` 0.795, literal 0.740. **Residual "
    "poles start at the PID and "
    "lose ground**: the first evaluation (2,000 updates) is the PID's own score on "
    "those episodes (0.936-0.937), "
    "no residual run ends above it, and `continue` ends at 0.897 and 0.925 with dips "
    "to 0.79 on the way; `terminal_value` "
    "stays closest (0.927 and 0.928 at the end, the steadiest curves of the grid), so "
    "it is the reading the "
    "presets now train under and the one the main comparison uses. Against the PID on "
    "the same 500 episodes per "
    "scenario, `terminal_value` + residual is -0.007 on baseline, -0.005 on S1, "
    "-0.006 on S2, -0.025 on S3, and "
    "-0.12 to -0.17 on S4-S6: the adaptation it learns on the training distribution "
    "costs a lot under strong "
    "currents, where the PID is robust.\n\n"
    "*Why the residual policy does not improve on the PID* (`python -m "
    "experiments.pilot_diagnostics --study "
    "uuv-objective-pilot`: logs and final checkpoints). The critic's RMS TD error at "
    "the end is 78-106 reward "
    "units under `continue` and `terminate`, 516-588 under `terminal_value` (terminal "
    "rewards of ~17,000), "
    "against a per-step reward gap of 0.37 between the PID and a schedule 1 % better: "
    "the value estimate is two to "
    "three orders of magnitude too coarse to rank the actions that matter. The "
    "policy's entropy has reached its "
    "target (-17 to -19 for -18) and the temperature has fallen (0.05-0.7), so "
    "exploration noise is not what is "
    "left at the end. What the actor does with that critic: its deterministic "
    "residual moves the poles by "
    "factors 0.45-2.05 from the PID's (mean |a| 0.51-0.56, i.e. typical factors of "
    "1.8), on every DoF and in both "
    "phases, where the headroom's schedules gain their 0.007 from surge alone in the "
    "first ~27 steps. The "
    "observation is not the limit either: a schedule of e_L2 alone (in the "
    "observation) already reaches the "
    "headroom. **A smaller residual scale, tried last** (`uuv-objective-scale`: kappa "
    "= ln 1.5 instead of ln 3, "
    "`terminal_value`, 2 seeds, 64,000 steps, 9.2-9.4 min a run, 2026-12-18): the "
    "final policies tie the PID on "
    "the nominal scenarios (minus PID -0.001 on baseline, -0.002 on S1, -0.001 on S2, "
    "+0.001 on S3, every CI "
    "including 0; seed 0 is +0.001 to +0.004 above it on baseline-S3) and lose only "
    "0.009-0.020 on S4-S6 "
    "(against 0.10-0.18 with ln 3): bounding the residual bounds the damage a coarse "
    "critic can do.\n\n"
    "**BIER vs CER at kappa = ln 1.5** (`uuv-objective-k15`: 5 seeds per arm, "
    "`terminal_value`, 64,000 steps, 9.5-13 min a run two at a time, 2026-12-18 "
    "evening; Table 1 in *uuv-objective-k15* below): BIER ties the fixed PID on the "
    "nominal scenarios (BIER - PID -0.002 [-0.004, 0.000] on baseline, -0.002 on S1 "
    "and S2, -0.001 on S3, every CI including 0) and is below it under strong "
    "currents (-0.008 / -0.015 / -0.017 on S4 / S5 / S6); CER is below the PID on "
    "every scenario (-0.005 to -0.030). **BIER >= CER holds on all seven scenarios** "
    "(BIER - CER +0.004 [0.001, 0.007] on baseline, +0.003 to +0.014 elsewhere, every "
    "CI above 0; P(BIER > CER) 0.84-0.96): the paper's second Table-1 claim, measured "
    "here for the first time with learning that does not lose ground. No learned "
    "controller beats the PID: the goal is still unmet. Next steps: kappa = ln 1.5 as "
    "the presets' default (not yet: the demo and the shipped policy would have to be "
    "re-made with it), a penalty on |a| (a prior at the PID), a critic without the "
    "bonus's variance, longer runs.\n\n"
    "{DIAGNOSTICS}"
)


LEARNING_VERDICT = (
    "**Holds against the paper's baseline; against the best fixed PID of each scenario the "
    "shipped policy holds on all seven scenarios (issue 33's combination, `uuv-adaptive-main`: "
    "+0.0012 to +0.0042 over 500 paired episodes, every CI above 0), while the mean of its "
    "recipe's five seeds' final policies is above it on baseline, S2 and S3, -0.0003 on S1 "
    "and -0.0008 to -0.0031 on S4-S6.** "
    "The adaptive part is the *combination* and *shipped policies* paragraphs below. The "
    "round before it: `uuv-prior-main` (2026-12-19/20, 2-core Intel "
    "Xeon VM, one torch thread, 30-40 min a run; BIER 5 seeds, CER 5, the last three "
    "runs added 2026-12-25 on the AMD EPYC VM; "
    "`terminal_value`, residual poles at kappa = ln 1.5, actor prior 0.01; Table 1 in "
    "*uuv-prior-main* below, with the tuned PID, the UUV Simulator's PID and the paper's "
    "numbers as its three references). Against the **simulator's PID** (the paper's baseline) "
    "PID+BIER is ahead on every scenario by 0.07-0.13, on S4 and S5 too, where the paper has it "
    "below (the paper's S4-S6 scores, 0.40-0.51, are far below every controller here). Against "
    "the **tuned PID** four BIER seeds' final policies of five are above it on baseline, S1, "
    "S2 and S3 (+0.0007 to +0.0030 per seed), seed 4's below (-0.0014 to -0.0042); the mean is "
    "+0.0005 to +0.0006 there, and below the PID under strong currents (mean -0.0035 on S4, "
    "-0.011 on S5, -0.016 on S6). The policy of each run's best periodic evaluation is a little "
    "better on S4-S6. BIER is ahead of CER at the end of training on every scenario (+0.005 to "
    "+0.008, 5 against 5 seeds; final periodic evaluation +0.004 [+0.001, +0.008], "
    "*comparisons* below), not on the best-evaluation policies, where CER catches up (-0.004 to "
    '+0.001, CER nominally ahead on S3, S5 and S6). "Twice as fast" is not determinable: '
    "3 seeds of 5 of each buffer are above the tuned PID from the first periodic evaluation "
    "(58 episodes), the other two never (Kaplan-Meier medians 58 episodes for both, *time to "
    "the PID* below). The shipped policy (below) is "
    "above the "
    "tuned PID on baseline, S1, S2 and S3 with paired CIs above 0, 0.003 below on S4, 0.011 on "
    "S5 and 0.023 on S6. The paper's adaptive-control claim (the learned gains adapt to the "
    "current) is not shown: where the current is strong, a fixed PID tuned for robustness does "
    "better than any learned controller here."
)
UUV_LEARNING = (
    "{VERDICT}\n\n"
    "*The learning pilot* (`uuv-learning-pilot`: one change each on top of "
    "`uuv-objective-k15`'s reading, BIER, 64,000 steps, seed 0 of each cell; the machine was "
    "loaded; table below, `python -m experiments.learning_pilot`). An actor prior toward a = 0, "
    "the PID (`agent.action_prior=0.01`: 0.01 x mean|Q| x mean(tanh(mu)^2) in the actor loss), "
    "was the only cell at or above the tuned PID on baseline-S3 and within 0.003 of it on S4-S6; "
    "rewards x 0.1 cut the critic's relative TD error from ~12.6 C1 to 2.9 and doubled the "
    "evaluation's slope, but lost 0.004-0.011 on S4-S6; a discounted terminal value and one "
    "residual per DoF were worse than the control. The update ratio (`k15-utd1`) was not run. "
    "So the prior is what `uuv-prior-main` compares over seeds, and what the UUV presets now "
    "train with.\n\n"
    "{PILOT}\n\n"
    "*Where adaptation could pay: the oracle and a robust PID.* A fixed PID tuned on a "
    "scenario's own episodes (`python -m experiments.oracle_pid`, the tuned PID's "
    "differential-evolution scheme and budget; scored on Table 1's episodes) gains +0.0022 / "
    "+0.0005 / +0.0030 / +0.0033 / +0.0045 / +0.0205 [+0.0185, +0.0224] on S1 / S2 / S3 / S4 "
    "/ S5 / S6 over the training-tuned PID (all six tuned since 2026-12-25). But a single fixed PID tuned on `train-current`, a training distribution "
    "that contains S3-S6's conditions (set point [0.1, 1.0], currents to 1 m/s from any side, a "
    "jump in half the episodes; `python -m experiments.current_pid`), captures most of it "
    "without adapting: +0.018 [+0.015, +0.020] on S6, +0.002 on S3 and S4, at a cost of "
    "0.0015-0.0025 on baseline, S1 and S2 (every CI excludes 0). Neither fixed PID dominates, "
    "so the tables keep the training-tuned one (stronger on the nominal scenarios, the paper's "
    "training distribution) and report this one beside it: S6's headroom is robustness to "
    "strong currents, which a fixed PID can have, more than adaptation.\n\n"
    "{ORACLE}\n\n{CURRENT_PID}\n\n"
    "*Adaptive control (issue 33, 2026-12-25, 2-core AMD EPYC VM).* The action box does "
    "not block the gain: tuned inside the policy's box (poles within ln 1.5 of the "
    "training-tuned PID's; `python -m experiments.box_oracle`), S6's oracle gains +0.0210 on "
    "S6, as much as unboxed. A box centred between the two fixed PIDs "
    "(`residual_base=midpoint`) holds fixed PIDs that beat the envelope (the better fixed "
    "PID of each scenario) on S3-S6 by +0.0006 to +0.0033 and lose to it on baseline-S2 by "
    "0.0012-0.0021: no single gain set is best everywhere. The pilot of the levers "
    "(`uuv-adaptive-pilot`, one seed each, `python -m experiments.adaptive_pilot`; the "
    "machine was loaded for these): the midpoint box ends at +0.0003 to +0.0010 against the "
    "envelope on baseline, S1, S2, S3 and S5, -0.0003 on S4, -0.0039 on S6 (the control: "
    "-0.031 / -0.040 on S6), most of it from its a = 0 (that fixed PID alone: -0.0046 on "
    "S6); the PID's integral in the observation is worse than the control under strong "
    "currents, a privileged critic ends near the control (-0.030 on S6), `train-mixture` "
    "below the envelope everywhere. 20 frames (1 s) of history (`observation_frames=20`, "
    "seed 0, run 2026-12-25 on the free machine): within 0.0003 of the envelope on "
    "baseline-S2, -0.0013 / -0.0037 / -0.0044 / -0.020 on S3-S6, better than the control "
    "under strong currents (-0.031 on S6), short of the box centre's gain. CAPS alone "
    "(`agent.caps_temporal=10 agent.caps_spatial=10` around the tuned PID, seed 0): below "
    "the envelope everywhere (-0.003 to -0.028) and no smoother in the wrench (790 N on "
    "baseline): CAPS smooths the poles, not the loop's limit cycle.\n\n"
    "*The combination* (`uuv-adaptive-main`, BIER and CER, 5 seeds each, 64,000 steps, "
    "13-16 min a run two at a time on the free machine): the box around the oracle inside "
    "the midpoint box, the fixed PID tuned on `train-current` with its poles held in that "
    "box (`residual_base=box-current`; at a = 0 it is +0.0006 to +0.0033 above the envelope "
    "on S3-S6 and 0.0012-0.0021 below on baseline-S2), trained on the paper's `train`, "
    "where the learner adds on nominal conditions. Mean over the 5 BIER seeds of Table 1 "
    "minus the envelope, final policies: +0.0006 / -0.0003 / +0.0006 / +0.0019 / -0.0012 "
    "/ -0.0008 / -0.0031 on baseline / S1 / ... / S6 (the control, `uuv-prior-main`: "
    "-0.031 to -0.040 on S6), so S6's loss is a tenth of what it was; the best-evaluation "
    "policies +0.0014 / +0.0006 / +0.0014 / +0.0026 / -0.0000 / +0.0003 / -0.0013, two "
    "seeds of five at or above the envelope on all seven scenarios. CER with the same "
    "setting ends at -0.0019 to -0.0051 (BIER ahead of CER on every scenario at the end of "
    "training, as in `uuv-prior-main`), and its best-evaluation policies match BIER's "
    "(+0.0017 to -0.0031). Per-cell means with their CIs are the last tables of the pilot "
    "table below; the study's own report is *uuv-adaptive-main* below.\n\n"
    "*The smooth learner* (`prior-smooth-caps`, 4 seeds: the box around the mean-bound smooth "
    "fixed PID, CAPS on the actor's mean, `agent.caps_temporal=10 agent.caps_spatial=10`): "
    "seeds 1 and 3 end within the 50 N / 50 N m bound on baseline-S5 and above that smooth "
    "PID on all seven scenarios of Table 1 (+0.0034 to +0.0108 and +0.0007 to +0.0091); "
    "seeds 0 and 2 exceed the bound from S3 on (up to 381 N). That smooth PID itself breaks "
    "the bound on S6 (161 N), and not through the jump's transient (195 N over steps "
    "450-500; `python -m experiments.smooth_pid --late-window`): per episode the "
    "steady-state |dW| is near 0 or in the loop's limit cycle, and S6's jump kicks 64 % of "
    "the episodes into it. *The robust smooth PID* holds the bound on the mean of its worst "
    "20 % of tuning episodes, tuned on `train-current` (`python -m "
    "experiments.tune_fixed_pid --smooth --smooth-worst 0.2 --scenario train-current`; "
    "[design note](design-notes.md#pid-steady-state-chatter)): within the bound on all seven "
    "scenarios (at most 20 N / 29 N m, on S6) at 0.003-0.020 below the tuned PID's return "
    "(`python -m experiments.smooth_pid`); it is the smooth PID of every table now. Around "
    "it (`prior-smooth-robust-caps`, 2 seeds, `residual_base=smooth-robust`), seed 1's "
    "best-evaluation policy is within the bound on all seven scenarios; seed 0's final "
    "policy breaks it in yaw (59 N m on baseline) and its best one on S6 (109 N). With the "
    "reward's cost on the wrench's change beyond the bound added "
    "(`prior-smooth-robust-caps-rate`, `task.wrench_rate_penalty=5`, seed 0 only: its seed "
    "1 was stopped for time), seed 0's final policy is within the bound on all seven "
    "scenarios (at most 24 N / 38 N m, S6).\n\n"
    "{BOX_ORACLE}\n\n{ADAPTIVE_PILOT}\n\n"
    "*Training on `train-current`* (`uuv-current-pilot`: the prior cell trained on it, seed 0; "
    "its seed 1 was stopped for time): the policy does not learn the robust PID's gains. Its "
    "final policy is -0.001 to +0.001 against the tuned PID on baseline-S3 and -0.008 / -0.010 "
    "/ -0.015 on S4 / S5 / S6, worse than the same cell trained on the paper's distribution; "
    "at 64,000 steps a wider distribution adds variance the critic does not resolve. The "
    "Table 1 of this cell is in *uuv-current-pilot* below.\n\n"
    "*The shipped policies.* `uuv-bier` is the best-evaluation policy of "
    "`uuv-adaptive-main`'s BIER seed 1, chosen among the five BIER seeds on 500 `train` "
    "episodes of seed 777 (`python -m experiments.ship_policy --study uuv-adaptive-main "
    "--which best`; it replaces `uuv-prior-main`'s seed 1). Against the fixed PIDs on 500 "
    "paired episodes per scenario of a seed used nowhere else (`python -m "
    "experiments.shipped_vs_pid`) it is above the best fixed PID of every scenario, every CI "
    "above 0: issue 33's goal is met by this policy (not yet by every seed of its recipe, "
    "above):\n\n"
    "{SHIPPED}\n\n"
    "`uuv-bier-smooth` is the best-evaluation policy of `prior-smooth-robust-caps`'s seed "
    "1, chosen among that cell's policies within the bound on the selection episodes "
    "(`python -m experiments.ship_policy --study uuv-adaptive-pilot --name uuv-bier-smooth "
    "--only 'uuv-prior-smooth-robust-caps-seed*' --which best --smooth-bound 50 50`). It is "
    "within the bound on all seven scenarios (at most 18 N / 30 N m, on S6) and above the "
    "smooth fixed PID on all seven (every CI above 0); it is above the tuned PID on S3 and "
    "S6 too:\n\n"
    "{SHIPPED_SMOOTH}"
)


def uuv_learning() -> str:
    """The learning section's prose with its tables read from ``docs/results/``."""

    def body(*parts: str) -> str:
        text = _result_text(*parts)
        return text.split("\n", 1)[1].strip() if text.startswith("#") else text

    return (
        UUV_LEARNING.replace("{VERDICT}", LEARNING_VERDICT)
        .replace("{PILOT}", body("uuv-learning-pilot", "pilot.md"))
        .replace("{ORACLE}", body("oracle-pid", "table.md"))
        .replace("{CURRENT_PID}", body("current-pid", "table.md"))
        .replace("{BOX_ORACLE}", body("box-oracle", "table.md"))
        .replace("{ADAPTIVE_PILOT}", body("uuv-adaptive-pilot", "pilot.md"))
        .replace("{SHIPPED}", body("shipped-policy", "uuv-bier.md"))
        .replace("{SHIPPED_SMOOTH}", body("shipped-policy", "uuv-bier-smooth.md"))
    )


def _result_text(*parts: str) -> str:
    path = os.path.join(ROOT, "docs", "results", *parts)
    if not os.path.isfile(path):
        return f"*`docs/results/{'/'.join(parts)}` is not written yet.*"
    with open(path) as f:
        return f.read().strip()


def uuv_objective() -> str:
    """The objective section's prose with the incentive, headroom and diagnostics tables read from
    ``docs/results/`` (written by ``incentives.py``, ``headroom.py``, ``pilot_diagnostics.py``)."""
    return (
        UUV_OBJECTIVE.replace(
            "{INCENTIVES}", _result_text("incentives", "incentives.md")
        )
        .replace(
            "{HEADROOM}",
            _result_text("headroom", "headroom.md").split("\n", 1)[1].strip(),
        )
        .replace(
            "{DIAGNOSTICS}",
            _result_text("uuv-objective-pilot", "report", "diagnostics.md"),
        )
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--no-regenerate",
        action="store_true",
        help="rewrite the prose only, over the tables and figures already written",
    )
    args = parser.parse_args(argv)
    prose = dict(PROSE)
    prose["b1-default"] = prose["b1-default"].replace("{B1_VERDICT}", B1_VERDICT) + (
        f"\n\n{HOPPER_B1_VERDICT}" if HOPPER_B1_VERDICT else ""
    )
    prose["uuv-training"] = UUV_TRAINING
    prose["uuv-table1"] = UUV_TABLE1
    prose["uuv-learning"] = uuv_learning()
    prose["uuv-objective"] = uuv_objective()
    path = assemble_reproduction(
        prose,
        intro=INTRO.replace("{HOPPER_B1_DONE}", HOPPER_B1_DONE),
        regenerate=not args.no_regenerate,
    )
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
