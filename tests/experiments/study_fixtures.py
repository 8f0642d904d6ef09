"""Shared by the study runner's tests: the stand-in console script, a fake grid, a runner
on a temporary checkout, the stand-in's call log, and git in a temporary repository."""

import json
import os
import subprocess
import sys

from experiments import study

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
FAKE = [sys.executable, os.path.join(HERE, "fake_torchrl_bier.py")]


def fake_study(n=3, preset="uuv-quick"):
    runs = tuple(
        study.Run(
            label=f"r{i}",
            preset=preset,
            seed=i,
            variant="bier",
            overrides=("buffer.kind=bier", "total_frames=400"),
        )
        for i in range(n)
    )
    return study.Study(name="fake", description="a fake grid", runs=runs)


def make_runner(tmp_path, s, **kw):
    kw.setdefault("jobs", 2)
    return study.StudyRunner(
        s,
        repo=str(tmp_path),
        results_root="docs/results",
        runs_root=str(tmp_path / "runs"),
        base=FAKE,
        nice=None,
        eval_episodes=3,
        eval_scenarios=("baseline", "s1"),
        heartbeat_s=0.2,
        echo=lambda line: None,
        **kw,
    )


def read_calls(path):
    if not os.path.isfile(path):
        return []
    with open(path) as f:
        return [json.loads(line) for line in f]


def train_calls(path, label):
    return [c for c in read_calls(path) if "train" in c and f"run_name={label}" in c]


def git(repo, *args):
    return subprocess.run(
        ["git", *args], cwd=repo, capture_output=True, text=True, check=True
    ).stdout


TINY = (
    "buffer.kind=bier",
    "total_frames=200",
    "num_envs=2",
    "frames_per_batch=100",
    "init_random_frames=100",
    "agent.num_cells=16,16",
    "agent.batch_size=16",
    "buffer.capacity=1000",
    "eval_every_frames=0",
)
