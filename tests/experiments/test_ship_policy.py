"""experiments.ship_policy's candidates: finished UUV BIER runs with a policy file, narrowed by
``--only`` patterns, and the smoothness bound that a smooth policy's candidates must meet."""

import json

import pytest

from experiments import ship_policy


def _run(results, runs, label, *, kind="bier", task="uuv", policy=True):
    folder = results / "study" / label
    folder.mkdir(parents=True)
    (folder / "summary.json").write_text("{}")
    (folder / "config.json").write_text(
        json.dumps({"task": task, "buffer": {"kind": kind}})
    )
    run = runs / "study" / label
    run.mkdir(parents=True)
    if policy:
        (run / "checkpoint.pt").write_bytes(b"")


def test_candidates_are_finished_bier_runs_with_a_policy_matching_only(tmp_path):
    results, runs = tmp_path / "results", tmp_path / "runs"
    _run(results, runs, "uuv-prior-smooth-caps-seed0")
    _run(results, runs, "uuv-prior-smooth-caps-seed1")
    _run(results, runs, "uuv-prior-midpoint-seed0")
    _run(results, runs, "uuv-cer-seed0", kind="cer")
    _run(results, runs, "uuv-prior-caps-seed0", policy=False)
    args = (str(runs), str(results))
    assert ship_policy.candidates("study", *args) == [
        "uuv-prior-midpoint-seed0",
        "uuv-prior-smooth-caps-seed0",
        "uuv-prior-smooth-caps-seed1",
    ]
    only = ship_policy.candidates("study", *args, only=["uuv-prior-smooth-caps-*"])
    assert only == ["uuv-prior-smooth-caps-seed0", "uuv-prior-smooth-caps-seed1"]
    assert ship_policy.candidates("study", *args, only=["nothing*"]) == []


def test_the_bound_excludes_candidates_on_either_group_and_is_parsed_as_two_numbers():
    scores = {
        "ok": {"wrench_rate_force_max": 50.0, "wrench_rate_moment_max": 50.0},
        "force": {"wrench_rate_force_max": 50.1, "wrench_rate_moment_max": 1.0},
        "moment": {"wrench_rate_force_max": 1.0, "wrench_rate_moment_max": 50.1},
    }
    assert ship_policy.within_bound(scores, [50.0, 50.0]) == ["ok"]
    assert ship_policy.within_bound(scores, None) == ["ok", "force", "moment"]
    args = ship_policy.build_parser().parse_args(
        ["--only", "a*", "b*", "--smooth-bound", "50", "40"]
    )
    assert args.only == ["a*", "b*"] and args.smooth_bound == [50.0, 40.0]
    with pytest.raises(SystemExit):
        ship_policy.build_parser().parse_args(["--smooth-bound", "50"])
