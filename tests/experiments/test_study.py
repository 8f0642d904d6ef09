"""The study runner (experiments/study.py): its grids, its commands against the real CLI, the
resumption of a half-finished grid, the records it keeps, its git commits, and one tiny real run.

The runner's subprocesses are a stand-in (``fake_torchrl_bier.py``, same command line, no torch)
except in the last test, which trains and evaluates a 200-step UUV run with the real CLI.
"""

import dataclasses
import doctest
import json
import signal
import socket
import subprocess
import sys
import time

import pytest

from tests.experiments.study_fixtures import REPO, TINY, study
from tests.experiments.study_fixtures import fake_study as _fake_study
from tests.experiments.study_fixtures import git as _git
from tests.experiments.study_fixtures import make_runner as _runner
from tests.experiments.study_fixtures import read_calls as _calls
from tests.experiments.study_fixtures import train_calls as _train_calls


def test_docstring_examples():
    result = doctest.testmod(
        study, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    )
    assert result.attempted > 0 and result.failed == 0


# ------------------------------------------------------------------------------------ the grids
def _cells(s):
    return {
        (r.preset, r.variant): sorted(
            x.seed for x in s.runs if (x.preset, x.variant) == (r.preset, r.variant)
        )
        for r in s.runs
    }


def test_the_grids_are_the_issue_s():
    S = study.STUDIES
    b1 = _cells(S["uuv-b1-ablation"])
    assert set(b1) == {
        ("uuv-study", v)
        for v in (
            "b1-seq4",
            "b1-seq8",
            "b1-seq16",
            "b1-ere",
            "b1-exponential",
            "b1-uniform",
            "bier",
        )
    }
    assert all(seeds == [0, 1, 2, 3, 4] for seeds in b1.values())
    assert _cells(S["uuv-main"]) == {
        ("uuv-study", "bier"): [0, 1, 2, 3, 4],
        ("uuv-study", "cer"): [0, 1, 2, 3, 4],
    }
    assert _cells(S["uuv-uniform"]) == {("uuv-study", "uniform"): [0, 1, 2]}
    # BIER and CER 5 seeds (the cross-task comparison), B1 alone and B2 alone 3
    assert _cells(S["hopper"]) == {
        ("hopper", v): [0, 1, 2, 3, 4] if v in ("bier", "cer") else [0, 1, 2]
        for v in ("bier", "cer", "b1", "b2")
    }
    assert _cells(S["pendulums"]) == {
        (p, v): [0, 1, 2]
        for p in ("inverted-pendulum", "inverted-double-pendulum")
        for v in ("bier", "cer")
    }
    assert _cells(S["walker-cheetah"]) == {
        (p, v): [0, 1, 2, 3, 4]
        for p in ("walker2d", "halfcheetah")
        for v in ("bier", "cer")
    }
    assert _cells(S["uuv-prior-main"]) == {
        ("uuv-study", v): [0, 1, 2, 3, 4] for v in ("bier", "cer")
    }
    # issue 33's combination: uuv-prior-main's setting and the box-current base, 5 + 5
    assert _cells(S["uuv-adaptive-main"]) == {
        ("uuv-study", v): [0, 1, 2, 3, 4] for v in ("bier", "cer")
    }
    prior = {r.label: r.overrides for r in S["uuv-prior-main"].runs}
    for run in S["uuv-adaptive-main"].runs:
        assert sorted(run.overrides) == sorted(
            (*prior[run.label], "residual_base=box-current")
        )


@pytest.mark.parametrize("name", sorted(study.STUDIES))
def test_every_run_is_a_valid_command_of_the_real_cli(name, tmp_path):
    """Each run's command parses with the real ``torchrl-bier`` parser and gives the intended
    config."""
    from torchrl_bier.cli import build_parser
    from torchrl_bier.training import apply_overrides, get_preset

    s = study.STUDIES[name]
    for run in s.runs:
        cmd = study.train_command(
            run, log_dir=f"runs/studies/{name}", resume=False, base=[]
        )
        args = build_parser().parse_args(cmd)
        cfg = apply_overrides(get_preset(args.preset), args.overrides).validate()
        assert (cfg.seed, cfg.run_name, cfg.progress) == (run.seed, run.label, False)
        assert cfg.buffer.kind == study.VARIANTS[run.variant][0].split("=")[1]
        if name == "uuv-b1-ablation":
            assert (cfg.total_frames, cfg.total_episodes) == (
                study.B1_ABLATION_TOTAL_FRAMES,
                0,
            )
            if run.variant.startswith("b1-seq"):
                assert (cfg.buffer.recency, cfg.buffer.sequence_length) == (
                    "sequences",
                    int(run.variant[6:]),
                )
            elif run.variant.startswith("b1-"):
                assert cfg.buffer.recency == run.variant[3:]
            else:
                # BIER as the ablation began it: the defaults but for B1 sequences of 8
                assert cfg.buffer == dataclasses.replace(
                    get_preset("uuv-study").buffer, sequence_length=8
                )
        elif name in ("uuv-main", "uuv-uniform"):
            assert cfg.total_frames == get_preset("uuv-study").total_frames
        elif name == "hopper":
            assert cfg.total_frames == study.HOPPER_TOTAL_FRAMES
        elif name == "pendulums":
            assert cfg.total_frames == study.PENDULUM_TOTAL_FRAMES[run.preset]
    pid = study.evaluate_command(
        out="x", base=[], terminate_on_success=True, scenarios=("train",)
    )
    args = build_parser().parse_args(pid)
    assert args.fixed_pid and args.terminate_on_success and args.scenarios == ["train"]
    table1 = study.evaluate_command(out="x", base=[], simulator_pid=True)
    assert build_parser().parse_args(table1).simulator_pid
    ckpt = tmp_path / "c.pt"  # the CLI checks that the checkpoint exists
    ckpt.touch()
    one = study.evaluate_command(
        out="x", base=[], checkpoint=str(ckpt), label="SAC+BIER"
    )
    args = build_parser().parse_args(one)
    assert (args.checkpoint, args.label, args.episodes, args.seed) == (
        [str(ckpt)],
        "SAC+BIER",
        500,
        study.UUV_EVAL_SEED,
    )
    assert args.scenarios == ["baseline", "s1", "s2", "s3", "s4", "s5", "s6"]
    assert args.which == "last"
    best = study.evaluate_command(
        out="x", base=[], checkpoint=str(ckpt), label="SAC+BIER", which="best"
    )
    assert build_parser().parse_args(best).which == "best"


def test_the_command_line_lists_and_dry_runs(capsys):
    assert study.main(["--list"]) == 0
    listed = capsys.readouterr().out
    assert all(f"{name} (" in listed for name in study.STUDIES)
    assert study.main(["--study", "pendulums", "--dry-run", "--only", "idp-cer-*"]) == 0
    out = capsys.readouterr().out.splitlines()
    runs = [line for line in out if "] idp-" in line]
    assert len(runs) == 3 and all(
        "--preset inverted-double-pendulum" in line and "buffer.kind=cer" in line
        for line in runs
    )
    assert (
        study.main(
            ["--study", "pendulums", "hopper", "--dry-run", "--only", "hopper-b1-seed0"]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "study pendulums: no run matches" in out and "] hopper-b1-seed0:" in out


def test_labels_must_be_unique_and_only_must_match():
    run = study.Run(label="a", preset="hopper", seed=0, variant="bier")
    with pytest.raises(ValueError, match="unique"):
        study.Study(name="x", description="", runs=(run, run))
    runner = study.StudyRunner(study.STUDIES["hopper"], jobs=1)
    assert [r.label for r in runner.selected(["hopper-b2-*"])] == [
        "hopper-b2-seed0",
        "hopper-b2-seed1",
        "hopper-b2-seed2",
    ]
    with pytest.raises(ValueError, match="matches no run"):
        runner.selected(["nope"])
    with pytest.raises(ValueError, match="jobs"):
        study.StudyRunner(study.STUDIES["hopper"], jobs=0)


# ------------------------------------------------------------------ the runner, with the stand-in
def test_a_half_finished_grid_skips_resumes_and_starts(tmp_path, calls):
    s = _fake_study()
    runner = _runner(tmp_path, s)
    # r0 finished in an earlier session (results present), r1 killed mid-way (checkpoint at 200
    # of 400 frames, no summary), r2 never started.
    done = tmp_path / "docs/results/fake/r0"
    done.mkdir(parents=True)
    (done / "summary.json").write_text('{"frames": 400}')
    (done / "run_meta.json").write_text('{"complete": true}')
    half = tmp_path / "runs/fake/r1"
    half.mkdir(parents=True)
    (half / "checkpoint.pt").write_text('{"frames": 200}')
    assert [runner.state(r) for r in s.runs] == ["done", "resume", "new"]
    assert "--resume" in runner.train_command(
        s.runs[1]
    ) and "--resume" not in runner.train_command(s.runs[2])
    described = runner.describe()
    assert (
        "[   done] r0" in described
        and "[ resume] r1" in described
        and "[    new] r2" in described
    )

    outcomes = {o.label: o.status for o in runner.run(progress=False)}
    assert outcomes == {
        "r0": "skipped",
        "r1": "done",
        "r2": "done",
        study.PID_LABEL: "done",
    }
    assert _train_calls(calls, "r0") == []
    (c1,), (c2,) = _train_calls(calls, "r1"), _train_calls(calls, "r2")
    assert "--resume" in c1 and "--resume" not in c2
    assert c1[:4] == ["--threads", "1", "train", "--preset"]
    # r1 continued from frame 200: one resume record, its log holds frames 100..400 once each
    res = tmp_path / "docs/results/fake/r1"
    assert json.loads((res / "resumes.jsonl").read_text()) == {"frames": 200}
    assert json.loads((res / "summary.json").read_text())["frames"] == 400
    for label in ("r1", "r2"):
        res = tmp_path / "docs/results/fake" / label
        assert sorted(p.name for p in res.iterdir()) == sorted(
            [
                "config.json",
                "summary.json",
                "logs",
                "run_meta.json",
                "table1.csv",
                "table1.md",
            ]
            + (["resumes.jsonl"] if label == "r1" else [])
        )
        assert (res / "logs/scalars/episode/norm_return.csv").is_file()
        assert not list(res.rglob("*.pt"))  # checkpoints stay under runs/
        meta = json.loads((res / "run_meta.json").read_text())
        assert (
            meta["complete"]
            and meta["label"] == label
            and meta["seed"] == int(label[1])
        )
        assert (
            meta["train_attempts"] == 1
            and meta["train_wall_s"] >= 0
            and meta["eval_wall_s"] >= 0
        )
        assert meta["hostname"] and meta["cpu_model"] and meta["frames"] == 400
        assert meta["train_log_tail"][-1] == "done: 400 steps"
        assert (
            meta["evaluate_command"][meta["evaluate_command"].index("--episodes") + 1]
            == "3"
        )
        assert [a["kind"] for a in meta["attempts"]] == ["train", "evaluate"]
        assert (
            meta["attempts"][0]["rc"] == 0
            and "start" in meta["attempts"][0]
            and "end" in meta["attempts"][0]
        )
        assert meta["started_at"] == meta["attempts"][0]["start"] <= meta["finished_at"]
    # every evaluation uses the same seed; the PID is evaluated once, on both readings
    evals = [c for c in _calls(calls) if "evaluate" in c]
    assert {
        c[c.index("--seed") + 1] for c in evals if "--terminate-on-success" not in c
    } == {str(study.UUV_EVAL_SEED)}
    assert sum("--fixed-pid" in c for c in evals) == 2
    pid = tmp_path / "docs/results/fake" / study.PID_LABEL
    assert (pid / "table1.csv").is_file() and (
        pid / study.PID_TRAIN_SUBDIR / "table1.csv"
    ).is_file()
    assert json.loads((pid / "run_meta.json").read_text())["complete"]

    # a second invocation finds everything done and runs nothing
    before = len(_calls(calls))
    outcomes = runner.run(progress=False)
    assert {o.status for o in outcomes} == {"skipped"} and len(_calls(calls)) == before


def test_several_studies_run_as_one_queue(tmp_path, calls, monkeypatch):
    """Two studies, two jobs: the second study's runs start as soon as a slot frees (one queue, the
    order given), every run of both lands, outcomes are labelled ``study/label``."""
    # each run lasts a second: the first two start before either ends, however loaded the machine
    monkeypatch.setenv("FAKE_TRAINER_SLEEP", "1")
    a = _fake_study(1, preset="hopper")
    b = study.Study(
        name="other",
        description="",
        runs=tuple(
            study.Run(
                label=f"q{i}",
                preset="hopper",
                seed=i,
                variant="cer",
                overrides=("buffer.kind=cer", "total_frames=400"),
            )
            for i in range(3)
        ),
    )
    runners = [_runner(tmp_path, a), _runner(tmp_path, b)]
    outcomes = study.run_studies(
        runners, jobs=2, progress=False, echo=lambda line: None
    )
    assert sorted((o.label, o.status) for o in outcomes) == [
        ("fake/r0", "done"),
        ("other/q0", "done"),
        ("other/q1", "done"),
        ("other/q2", "done"),
    ]
    starts = [c for c in _calls(calls) if "train" in c]
    started = [next(x for x in c if x.startswith("run_name="))[9:] for c in starts]
    assert set(started[:2]) == {
        "r0",
        "q0",
    }  # the first two slots: each study's first run
    for path in ("fake/r0", "other/q0", "other/q1", "other/q2"):
        assert json.loads(
            (tmp_path / "docs/results" / path / "run_meta.json").read_text()
        )["complete"]
    # --only selects in every study; a study with no match is skipped when several are given
    again = study.run_studies(
        runners, ["q1"], jobs=2, progress=False, echo=lambda line: None
    )
    assert [(o.label, o.status) for o in again] == [("other/q1", "skipped")]
    with pytest.raises(ValueError, match="matches no run"):
        study.run_studies(
            runners[:1], ["q1"], jobs=1, progress=False, echo=lambda line: None
        )
    with pytest.raises(ValueError, match="jobs"):
        study.run_studies(runners, jobs=0)


def test_a_killed_run_is_recorded_and_resumed_and_a_failure_does_not_stop_the_others(
    tmp_path, calls, monkeypatch
):
    s = _fake_study(2, preset="hopper")  # MuJoCo: no evaluation step, no PID
    monkeypatch.setenv("FAKE_TRAINER_KILL", "r0")
    outcomes = {o.label: o for o in _runner(tmp_path, s).run(progress=False)}
    assert (
        outcomes["r0"].status == "failed" and "exit status -9" in outcomes["r0"].message
    )
    assert outcomes["r1"].status == "done"
    assert not (tmp_path / "docs/results/fake/r0").exists()
    # the runner itself was killed during a later attempt: its open record is closed with the
    # last heartbeat
    (tmp_path / "runs/fake/r0/study_attempt.json").write_text(
        json.dumps(
            {
                "kind": "train",
                "start": "2026-01-01T00:00:00+00:00",
                "last_seen": "2026-01-01T00:00:12+00:00",
                "last_seen_s": 12.0,
                "command": ["x"],
            }
        )
    )
    monkeypatch.delenv("FAKE_TRAINER_KILL")
    outcomes = {o.label: o.status for o in _runner(tmp_path, s).run(progress=False)}
    assert outcomes == {"r0": "done", "r1": "skipped"}
    calls_r0 = _train_calls(calls, "r0")
    assert (
        len(calls_r0) == 2
        and "--resume" not in calls_r0[0]
        and "--resume" in calls_r0[1]
    )
    meta = json.loads((tmp_path / "docs/results/fake/r0/run_meta.json").read_text())
    attempts = meta["attempts"]
    assert [(a["rc"], a["killed"]) for a in attempts] == [
        (-9, False),
        (None, True),
        (0, False),
    ]
    assert attempts[1]["wall_s"] == 12.0
    assert meta["train_wall_s"] == pytest.approx(
        sum(a["wall_s"] for a in attempts), abs=0.2
    )
    assert meta["eval_wall_s"] == 0 and meta["evaluate_command"] is None
    assert (
        json.loads((tmp_path / "docs/results/fake/r0/resumes.jsonl").read_text())[
            "frames"
        ]
        == 200
    )


def test_a_run_still_going_elsewhere_is_not_started_twice(tmp_path, calls):
    s = _fake_study(2, preset="hopper")
    rd = tmp_path / "runs/fake/r0"
    rd.mkdir(parents=True)
    other = subprocess.Popen(
        [sys.executable, "-c", "import time; time.sleep(60)", "run_name=r0"]
    )
    try:
        (rd / "study_attempt.json").write_text(
            json.dumps(
                {
                    "kind": "train",
                    "start": "2026-01-01T00:00:00+00:00",
                    "pid": other.pid,
                    "hostname": socket.gethostname(),
                    "command": ["torchrl-bier", "train", "run_name=r0"],
                }
            )
        )
        outcomes = {o.label: o for o in _runner(tmp_path, s).run(progress=False)}
        assert (
            outcomes["r0"].status == "failed"
            and f"already running in process {other.pid}" in outcomes["r0"].message
        )
        assert outcomes["r1"].status == "done" and _train_calls(calls, "r0") == []
    finally:
        other.kill()
        other.wait()
    outcomes = {o.label: o.status for o in _runner(tmp_path, s).run(progress=False)}
    assert outcomes == {
        "r0": "done",
        "r1": "skipped",
    }  # its process gone, the run goes on


def test_stopping_the_runner_stops_its_runs(tmp_path, calls, monkeypatch):
    import threading
    import time

    monkeypatch.setenv("FAKE_TRAINER_SLEEP", "60")
    s = _fake_study(1, preset="hopper")
    runner = _runner(tmp_path, s, jobs=1)
    result = {}
    worker = threading.Thread(
        target=lambda: result.update(out=runner.run(progress=False))
    )
    worker.start()
    ckpt = tmp_path / "runs/fake/r0/checkpoint.pt"
    for _ in range(200):
        if ckpt.is_file() and json.loads(ckpt.read_text() or "{}").get("frames") == 200:
            break
        time.sleep(0.05)
    t0 = time.perf_counter()
    runner.terminate_all()
    worker.join(timeout=20)
    assert not worker.is_alive() and time.perf_counter() - t0 < 10
    (out,) = result["out"]
    assert out.status == "failed" and f"exit status {-signal.SIGTERM}" in out.message
    attempts = [
        json.loads(x)
        for x in (tmp_path / "runs/fake/r0/study_attempts.jsonl")
        .read_text()
        .splitlines()
    ]
    assert [a["rc"] for a in attempts] == [-signal.SIGTERM] and not (
        tmp_path / "runs/fake/r0/study_attempt.json"
    ).exists()


def test_a_trained_run_whose_copy_was_interrupted_is_not_retrained(tmp_path, calls):
    s = _fake_study(1, preset="hopper")
    runner = _runner(tmp_path, s)
    rd = tmp_path / "runs/fake/r0"
    rd.mkdir(parents=True)
    (rd / "checkpoint.pt").write_text('{"frames": 400}')
    (rd / "summary.json").write_text(
        '{"frames": 400}'
    )  # written after the last checkpoint
    partial = tmp_path / "docs/results/fake/r0"
    partial.mkdir(parents=True)
    (partial / "stale.txt").write_text("from an interrupted copy")
    assert runner.state(s.runs[0]) == "trained"
    assert [o.status for o in runner.run(progress=False)] == ["done"]
    assert _train_calls(calls, "r0") == [] and not (partial / "stale.txt").exists()
    assert (partial / "summary.json").is_file()


def test_git_commit_commits_only_the_run_folder(tmp_path, calls):
    repo = str(tmp_path)
    _git(repo, "init", "-q")
    _git(repo, "config", "user.email", "t@example.com")
    _git(repo, "config", "user.name", "t")
    (tmp_path / "other.txt").write_text("another agent's work")
    (tmp_path / "staged.txt").write_text("staged by someone else")
    _git(repo, "add", "staged.txt")
    (tmp_path / ".gitignore").write_text("runs/\n")
    s = _fake_study(2, preset="hopper")
    outcomes = _runner(tmp_path, s, git_commit=True).run(progress=False)
    assert {o.message for o in outcomes} == {
        "committed docs/results/fake/r0",
        "committed docs/results/fake/r1",
    }
    log = _git(repo, "log", "--format=%s", "--name-only")
    assert "study fake: results of r0" in log and "study fake: results of r1" in log
    committed = {p for p in _git(repo, "log", "--format=", "--name-only").split() if p}
    assert committed and all(p.startswith("docs/results/fake/r") for p in committed)
    status = _git(repo, "status", "--porcelain")
    assert "A  staged.txt" in status and "?? other.txt" in status  # untouched


# ------------------------------------------------------------------------ one tiny real run
def test_a_tiny_real_run_trains_evaluates_and_lands_in_results(tmp_path):
    s = study.Study(
        name="tiny",
        description="",
        runs=(
            study.Run(
                label="uuv-bier-seed0",
                preset="uuv-quick",
                seed=0,
                variant="bier",
                overrides=TINY,
            ),
        ),
    )
    runner = study.StudyRunner(
        s,
        repo=REPO,
        results_root=str(tmp_path / "results"),
        runs_root=str(tmp_path / "runs"),
        jobs=1,
        nice=None,
        eval_episodes=2,
        eval_scenarios=("baseline",),
        echo=lambda _: None,
    )
    pid = tmp_path / "results/tiny" / study.PID_LABEL
    pid.mkdir(parents=True)
    (pid / "run_meta.json").write_text(
        '{"complete": true}'
    )  # the PID's two evaluations: not this test's
    (outcome,) = [o for o in runner.run(progress=False) if o.label != study.PID_LABEL]
    assert outcome.status == "done", outcome.message
    res = tmp_path / "results/tiny/uuv-bier-seed0"
    summary = json.loads((res / "summary.json").read_text())
    assert summary["frames"] == 200 and summary["commit"]
    assert json.loads((res / "config.json").read_text())["agent"]["num_cells"] == [
        16,
        16,
    ]
    header = (res / "table1.csv").read_text().splitlines()[0].split(",")
    assert {"controller", "scenario", "rmse_mean", "norm_return_mean"} <= set(header)
    assert (
        (res / "table1.csv")
        .read_text()
        .splitlines()[1]
        .startswith("SAC+BIER,baseline,")
    )
    assert (res / "logs/scalars/train/buffer_size.csv").is_file()
    assert not list(res.rglob("*.pt"))


def test_a_drained_queue_finishes_the_runs_going_and_starts_no_other(tmp_path, calls):
    """``drain`` set while the first run lands: it lands, the others are ``deferred`` (not
    started, no run folder), and a later call runs them; a ``start_until`` already past starts
    nothing."""
    import threading

    s = _fake_study(3, preset="hopper")
    runner = _runner(tmp_path, s)
    drain = threading.Event()
    original = runner.collect

    def collect_then_drain(run, **kw):
        drain.set()  # the signal arrives while this run lands (before the next one's turn)
        return original(run, **kw)

    runner.collect = collect_then_drain
    lines = []
    outcomes = {
        o.label: o
        for o in study.run_studies(
            [runner], jobs=1, progress=False, echo=lines.append, drain=drain
        )
    }
    assert {k: o.status for k, o in outcomes.items()} == {
        "r0": "done",
        "r1": "deferred",
        "r2": "deferred",
    }
    assert "draining" in outcomes["r1"].message and any(
        "2 not started" in line for line in lines
    )
    assert [
        next(x for x in c if x.startswith("run_name="))[9:]
        for c in _calls(calls)
        if "train" in c
    ] == ["r0"]
    assert not (tmp_path / "runs/fake/r1").exists()
    runner.collect = original
    past = study.run_studies(
        [runner],
        jobs=2,
        progress=False,
        echo=lambda line: None,
        start_until=time.time() - 1,
    )
    assert sorted((o.label, o.status) for o in past) == [
        ("r0", "skipped"),
        ("r1", "deferred"),
        ("r2", "deferred"),
    ]
    again = study.run_studies(
        [runner],
        jobs=2,
        progress=False,
        echo=lambda line: None,
        start_until=time.time() + 3600,
    )
    assert sorted((o.label, o.status) for o in again) == [
        ("r0", "skipped"),
        ("r1", "done"),
        ("r2", "done"),
    ]


@pytest.mark.parametrize("text", ["24:00", "7", "ab:cd", "12:60"])
def test_start_until_is_validated(text):
    with pytest.raises(SystemExit):
        study.build_parser().parse_args(["--study", "hopper", "--start-until", text])


def test_start_until_is_the_next_occurrence():
    when = study.clock_time("00:00")
    assert 0 < when - time.time() <= 24 * 3600


def _meta(
    root,
    study_name,
    label,
    *,
    preset,
    overrides,
    train_s,
    eval_s=0.0,
    complete=True,
    frames=None,
):
    folder = root / study_name / label
    folder.mkdir(parents=True)
    (folder / "run_meta.json").write_text(
        json.dumps(
            {
                "label": label,
                "preset": preset,
                "variant": "bier",
                "seed": 0,
                "overrides": overrides,
                "train_wall_s": train_s,
                "eval_wall_s": eval_s,
                "complete": complete,
                "frames": frames,
            }
        )
    )


def test_the_measured_cost_of_a_run_is_the_median_of_runs_like_it(tmp_path):
    root = tmp_path / "docs/results"
    length = ["total_frames=400"]
    _meta(
        root,
        "other",
        "a",
        preset="hopper",
        overrides=["buffer.kind=cer", *length],
        train_s=600.0,
        eval_s=300.0,
    )
    _meta(
        root,
        "other",
        "b",
        preset="hopper",
        overrides=["buffer.kind=b1", *length],
        train_s=1200.0,
    )
    _meta(
        root,
        "other",
        "c",
        preset="hopper",
        overrides=["buffer.kind=b2", *length],
        train_s=700.0,
    )
    _meta(
        root, "other", "zero", preset="hopper", overrides=length, train_s=0.0
    )  # no wall time recorded: ignored
    _meta(
        root,
        "other",
        "longer",
        preset="hopper",
        overrides=["total_frames=800"],
        train_s=9000.0,
        frames=800,
    )
    _meta(root, "other", "walker", preset="walker2d", overrides=length, train_s=9000.0)
    _meta(
        root,
        "other",
        "killed",
        preset="hopper",
        overrides=length,
        train_s=50.0,
        complete=False,
    )
    runner = _runner(tmp_path, _fake_study(2, preset="hopper"))
    # median of 900 (600 train + 300 evaluation), 1200 and 700: buffers differ, the length is
    # the same
    assert runner.measured_wall_s("r0") == 900.0
    assert runner.measured_wall_s(study.PID_LABEL) is None
    assert (
        _runner(tmp_path, _fake_study(2, preset="walker2d")).measured_wall_s("r1")
        == 9000.0
    )
    assert (
        _runner(tmp_path, _fake_study(2, preset="halfcheetah")).measured_wall_s("r0")
        is None
    )
    _meta(root, "other", "d", preset="hopper", overrides=length, train_s=800.0)
    assert (
        runner.measured_wall_s("r1") == 850.0
    )  # even count: the mean of the middle two (800, 900)
    # nothing of the same length: runs of the same preset that differ only in total_frames, scaled
    short = study.Study(
        name="short",
        description="",
        runs=(
            study.Run(
                label="s0",
                preset="hopper",
                seed=0,
                variant="bier",
                overrides=("buffer.kind=bier", "total_frames=200"),
            ),
        ),
    )
    assert (
        _runner(tmp_path, short).measured_wall_s("s0") == 2250.0
    )  # 9000 s for 800 frames, at 200 frames
    other_eval = study.Study(
        name="x",
        description="",
        runs=(
            study.Run(
                label="e0",
                preset="hopper",
                seed=0,
                variant="bier",
                overrides=("total_frames=200", "eval_episodes=3"),
            ),
        ),
    )
    assert (
        _runner(tmp_path, other_eval).measured_wall_s("e0") is None
    )  # another length key differs: not scaled


def test_a_run_that_resumes_is_charged_what_it_has_left(tmp_path):
    root = tmp_path / "docs/results"
    _meta(
        root,
        "other",
        "a",
        preset="hopper",
        overrides=["total_frames=400"],
        train_s=1000.0,
    )
    runner = _runner(tmp_path, _fake_study(3, preset="hopper"))
    assert runner.remaining_wall_s("r0") == 1000.0  # new
    rdir = tmp_path / "runs/fake/r1"
    rdir.mkdir(parents=True)
    (rdir / "checkpoint.pt").write_bytes(b"x")
    (rdir / "study_attempts.jsonl").write_text(
        json.dumps({"kind": "train", "wall_s": 700.0})
        + "\n"
        + json.dumps({"kind": "evaluate", "wall_s": 50.0})
        + "\n"
    )
    assert (
        runner.remaining_wall_s("r1") == 300.0
    )  # resumes: 1000 less its 700 s of training
    (rdir / "study_attempts.jsonl").write_text(
        json.dumps({"kind": "train", "wall_s": 5000.0}) + "\n"
    )
    assert runner.remaining_wall_s("r1") == 100.0  # at least a tenth
    r2 = tmp_path / "runs/fake/r2"
    r2.mkdir(parents=True)
    (r2 / "summary.json").write_text("{}")  # trained, copy/evaluation missing
    assert runner.remaining_wall_s("r2") == 100.0


def test_finish_by_starts_only_the_runs_that_end_in_time(tmp_path, calls):
    root = tmp_path / "docs/results"
    s = study.Study(
        name="fake",
        description="",
        runs=(
            study.Run(
                label="quick",
                preset="hopper",
                seed=0,
                variant="bier",
                overrides=("total_frames=400",),
            ),
            study.Run(
                label="slow",
                preset="walker2d",
                seed=0,
                variant="bier",
                overrides=("total_frames=400",),
            ),
            study.Run(
                label="unmeasured",
                preset="halfcheetah",
                seed=0,
                variant="bier",
                overrides=("total_frames=400",),
            ),
        ),
    )
    _meta(
        root, "other", "h", preset="hopper", overrides=["total_frames=400"], train_s=5.0
    )
    _meta(
        root,
        "other",
        "w",
        preset="walker2d",
        overrides=["total_frames=400"],
        train_s=10_000.0,
    )
    runner = _runner(tmp_path, s)
    lines = []
    outcomes = {
        o.label: o
        for o in study.run_studies(
            [runner],
            jobs=1,
            progress=False,
            echo=lines.append,
            finish_by=time.time() + 600,
        )
    }
    assert {k: o.status for k, o in outcomes.items()} == {
        "quick": "done",
        "slow": "deferred",
        "unmeasured": "done",
    }
    assert (
        "would end after --finish-by" in outcomes["slow"].message
        and "166.7 min" in outcomes["slow"].message
    )
    assert any(
        "1 runs of unmeasured cost" in line and "unmeasured" in line for line in lines
    )
    assert not (tmp_path / "runs/fake/slow").exists()
    # once the time has passed nothing starts, measured or not
    (root / "fake" / "unmeasured").rename(root / "fake" / "unmeasured-old")
    late = study.run_studies(
        [runner],
        jobs=1,
        progress=False,
        echo=lambda line: None,
        finish_by=time.time() - 1,
    )
    assert {o.label: o.status for o in late} == {
        "quick": "skipped",
        "slow": "deferred",
        "unmeasured": "deferred",
    }
    assert "its turn came after --finish-by" in next(
        o.message for o in late if o.label == "unmeasured"
    )


def test_unmeasured_cost_charges_the_runs_nothing_measures(tmp_path, calls):
    root = tmp_path / "docs/results"
    s = study.Study(
        name="fake",
        description="",
        runs=(
            study.Run(
                label="quick",
                preset="hopper",
                seed=0,
                variant="bier",
                overrides=("total_frames=400",),
            ),
            study.Run(
                label="unmeasured",
                preset="halfcheetah",
                seed=0,
                variant="bier",
                overrides=("total_frames=400",),
            ),
        ),
    )
    _meta(
        root, "other", "h", preset="hopper", overrides=["total_frames=400"], train_s=5.0
    )
    runner = _runner(tmp_path, s)
    lines = []
    outcomes = {
        o.label: o
        for o in study.run_studies(
            [runner],
            jobs=1,
            progress=False,
            echo=lines.append,
            finish_by=time.time() + 600,
            unmeasured_cost_s=1500.0,
        )
    }
    assert {k: o.status for k, o in outcomes.items()} == {
        "quick": "done",
        "unmeasured": "deferred",
    }
    assert "25.0 min, --unmeasured-cost" in outcomes["unmeasured"].message
    assert any(
        "1 runs of unmeasured cost are charged --unmeasured-cost 25 min" in line
        for line in lines
    )
    assert not (tmp_path / "runs/fake/unmeasured").exists()
    # a measured cost wins over it: the Hopper run is charged its 5 s, not 25 min
    (root / "fake" / "quick").rename(root / "fake" / "quick-old")
    again = study.run_studies(
        [runner],
        jobs=1,
        progress=False,
        echo=lambda line: None,
        finish_by=time.time() + 600,
        unmeasured_cost_s=1500.0,
    )
    assert {o.label: o.status for o in again} == {
        "quick": "done",
        "unmeasured": "deferred",
    }
    with pytest.raises(ValueError, match="unmeasured_cost_s must be"):
        study.run_studies(
            [runner],
            jobs=1,
            progress=False,
            finish_by=time.time() + 600,
            unmeasured_cost_s=0.0,
        )


def test_finish_by_reads_the_cost_when_the_run_s_turn_comes(tmp_path, calls):
    """A run that lands during the session tells the runs after it what they cost."""
    root = tmp_path / "docs/results"
    s = _fake_study(2, preset="walker2d")
    runner = _runner(tmp_path, s)
    original = runner.collect

    def run_then_record_a_slow_run_like_it(run, **kw):
        out = original(run, **kw)
        _meta(
            root,
            "other",
            f"slow-{run.label}",
            preset="walker2d",
            overrides=["buffer.kind=cer", "total_frames=400"],
            train_s=10_000.0,
        )
        return out

    runner.collect = run_then_record_a_slow_run_like_it
    outcomes = {
        o.label: o.status
        for o in study.run_studies(
            [runner],
            jobs=1,
            progress=False,
            echo=lambda line: None,
            finish_by=time.time() + 600,
        )
    }
    assert outcomes == {"r0": "done", "r1": "deferred"}


def test_finish_by_is_parsed_like_start_until():
    args = study.build_parser().parse_args(
        ["--study", "hopper", "--finish-by", "00:00"]
    )
    assert 0 < args.finish_by - time.time() <= 24 * 3600
    with pytest.raises(SystemExit):
        study.build_parser().parse_args(["--study", "hopper", "--finish-by", "25:00"])
    assert (
        study.build_parser()
        .parse_args(["--study", "hopper", "--unmeasured-cost", "25"])
        .unmeasured_cost
        == 1500.0
    )
    for bad in ("0", "-3", "nan", "inf", "soon"):
        with pytest.raises(SystemExit):
            study.build_parser().parse_args(
                ["--study", "hopper", "--unmeasured-cost", bad]
            )
    with pytest.raises(SystemExit):  # a cost for --finish-by only
        study.main(["--study", "hopper", "--unmeasured-cost", "25"])


RUNNER_MODULES = (
    "grids",
    "commands",
    "work",
    "processes",
    "executors",
    "executor_choice",
    "costs",
    "deadline",
)


@pytest.mark.parametrize("name", RUNNER_MODULES)
def test_runner_docstring_examples(name):
    import importlib

    module = importlib.import_module(f"experiments.runner.{name}")
    result = doctest.testmod(
        module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    )
    assert result.attempted > 0 and result.failed == 0


def test_the_run_record_is_one_schema_for_the_runner_and_the_report(tmp_path):
    import importlib

    records = importlib.import_module("experiments.reporting.records")
    results = importlib.import_module("experiments.reporting.results")
    assert results.PID_LABEL is records.PID_LABEL == study.PID_LABEL
    records.write_record(str(tmp_path), {"label": "x", "complete": True})
    assert records.is_complete(str(tmp_path)) and not records.is_run_record(
        records.read_record(str(tmp_path))
    )
    assert not (tmp_path / "run_meta.json.tmp").exists()


def test_the_executor_is_chosen_on_the_command_line(monkeypatch):
    args = study.build_parser().parse_args(["--study", "hopper"])
    assert (args.executor, args.jobs, args.storage) == ("local", None, "runs/studies")
    args = study.build_parser().parse_args(["--study", "hopper", "--runs", "/x"])
    assert args.storage == "/x"
    with pytest.raises(SystemExit):  # Ray's options without Ray
        study.main(["--study", "hopper", "--ray-address", "auto"])
    with pytest.raises(SystemExit):
        study.build_parser().parse_args(["--study", "hopper", "--gpus-per-run", "2"])
    with pytest.raises(ValueError, match="executor must be one of"):
        study.make_executor("slurm")
    ex = study.make_executor("local")
    assert (ex.name, ex.slots) == ("local", 2)
    ex.close()
    monkeypatch.setitem(sys.modules, "ray", None)  # not installed
    with pytest.raises(ImportError, match=r"torchrl-bier\[cluster\]"):
        study.make_executor("ray")


def test_a_uuv_run_evaluates_its_best_policy_when_it_kept_one(tmp_path, calls):
    s = _fake_study(n=2)
    runner = _runner(tmp_path, s)
    work = runner.work(s.runs[0])
    best = work.steps[-1]
    assert best.requires == "best_policy.pt" and "--which" in best.argv
    assert best.argv[best.argv.index("--which") + 1] == "best"
    assert best.argv[best.argv.index("--out") + 1].endswith("evaluation-best")
    assert best.skipped(runner.run_dir(s.runs[0]))
    table1 = runner._pid_commands()[0]
    assert (
        "--simulator-pid" in table1
        and "--simulator-pid" not in (runner._pid_commands()[1])
    )
    # r1 kept a best policy (written before its training starts, as the trainer would)
    rdir = tmp_path / runner.run_dir(s.runs[1])  # an absolute path stays itself
    rdir.mkdir(parents=True)
    (rdir / "best_policy.pt").touch()
    outcomes = {o.label: o.status for o in runner.run(progress=False)}
    assert set(outcomes.values()) == {"done"}
    evaluated = [c for c in _calls(calls) if "evaluate" in c]
    assert sum("--which" in c for c in evaluated) == 1
    res = tmp_path / "docs/results/fake"
    assert (res / "r1/evaluation-best/table1.csv").is_file()
    assert not (res / "r0/evaluation-best").exists()
    meta = json.loads((res / "r1/run_meta.json").read_text())
    assert "--which" in meta["evaluate_best_command"]
    assert (
        json.loads((res / "r0/run_meta.json").read_text())["evaluate_best_command"]
        is None
    )
    pid_rows = (res / study.PID_LABEL / "table1.csv").read_text()
    assert "simulator PID,baseline" in pid_rows


def test_the_experiments_package_has_no_import_circle():
    """No module of experiments/ imports, even lazily, one that imports it back."""
    import ast
    import pathlib

    root = pathlib.Path(REPO) / "experiments"
    modules = {
        ".".join(p.relative_to(REPO).with_suffix("").parts).removesuffix(".__init__"): p
        for p in root.rglob("*.py")
    }
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")[
                        : len(package.split(".")) - node.level + 1
                    ]
                    base = ".".join(parts + ([node.module] if node.module else []))
                names = [base] + [f"{base}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            deps |= {n for n in names if n in modules and n != name}
        graph[name] = deps

    def reaches(start, goal, seen):
        return any(
            d == goal or (d not in seen and not seen.add(d) and reaches(d, goal, seen))
            for d in graph[start]
        )

    assert [m for m in graph if reaches(m, m, set())] == []
