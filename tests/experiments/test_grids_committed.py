"""The grids still describe the committed runs: every run under ``docs/results/`` (UUV and
MuJoCo) has the configuration its study's command gives today (a changed preset default must be
pinned in the grids that ran before it, as ``NO_ACTION_PRIOR`` and ``RESIDUAL_SCALE_LN3`` are),
and the seeds added to a grid come after the runs it had."""

import json
import os

import pytest

from experiments.runner.grids import STUDIES
from torchrl_bier.training import apply_overrides, get_preset

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: Fields a run may not record (added to the configuration after it ran), with the value that
#: reproduces what the code did before the field existed (None: the field changes nothing the
#: run did, e.g. keeping the best policy's copy or kappa under absolute poles).
ADDED_LATER = {
    "action_mode": "absolute",
    "residual_scale": None,
    "keep_best": None,
    "uuv_task.success_mode": "terminate",
    "uuv_task.terminal_discount": 1.0,
    "agent.action_prior": 0.0,
    "agent.compile": False,
    "agent.compile_mode": "default",
    "residual_scale_dof": (),
    "residual_base": "tuned",
    "observation_frames": 2,
    "observation_integral": False,
    "agent.privileged_critic": False,
    "agent.privileged_key": "privileged",
    "agent.caps_temporal": 0.0,
    "agent.caps_spatial": 0.0,
    "agent.caps_sigma": None,
    "uuv_task.wrench_rate_penalty": 0.0,
    "uuv_task.wrench_rate_bound": 50.0,
}
#: Fields that do not act in some runs: B1's sequence length under a recency rule that draws
#: single rows.
INERT = {("buffer.sequence_length", rule) for rule in ("ere", "exponential", "uniform")}
NOT_CONFIG = {"log_dir", "run_name", "progress"}


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in d.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = tuple(value) if isinstance(value, list) else value
    return out


def _committed():
    for name, study in STUDIES.items():
        for run in study.runs:
            path = os.path.join(REPO, "docs", "results", name, run.label, "config.json")
            if os.path.isfile(path):  # UUV and MuJoCo runs alike
                yield pytest.param(run, path, id=f"{name}/{run.label}")


RUNS = list(_committed())


def test_there_are_committed_runs_to_check():
    assert len(RUNS) >= 100
    assert sum(not run.is_uuv for run, _ in (p.values for p in RUNS)) >= 30


@pytest.mark.parametrize("study", ["hopper", "walker-cheetah"])
def test_the_added_seeds_come_after_the_first_three_of_every_cell(study):
    # a study stopped half-way leaves whole seeds, and the runs of seeds 0-2 keep their places
    runs = STUDIES[study].runs
    seeds = [run.seed for run in runs]
    first = seeds.index(3)
    assert set(seeds[:first]) == {0, 1, 2} and set(seeds[first:]) == {3, 4}
    for preset in {run.preset for run in runs}:  # seed-major within each task
        of_task = [run.seed for run in runs if run.preset == preset]
        assert of_task == sorted(of_task), preset


@pytest.mark.parametrize("run,path", RUNS)
def test_the_grid_gives_the_committed_configuration(run, path):
    with open(path) as f:
        old = _flat(json.load(f))
    new = _flat(
        apply_overrides(
            get_preset(run.preset), [*run.overrides, f"seed={run.seed}"]
        ).to_dict()
    )
    rule = old.get("buffer.recency")
    for key, value in old.items():
        if key in NOT_CONFIG or (key, rule) in INERT:
            continue
        assert key in new, f"{key} is no longer a configuration field"
        if isinstance(value, float):
            assert new[key] == pytest.approx(value, rel=1e-6), key
        else:
            assert new[key] == value, key
    for key in set(new) - set(old):
        assert key in ADDED_LATER, f"{key} is not recorded by {path}"
        if ADDED_LATER[key] is not None:
            assert new[key] == ADDED_LATER[key], key
