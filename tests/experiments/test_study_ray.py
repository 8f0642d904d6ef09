"""The study runner on a real Ray instance (``--executor ray``): a two-run grid lands and is
committed, as with the local executor; one real tiny ``torchrl-bier train`` runs as a Ray task;
a worker killed mid-run (its process ended by id) is retried, resumes from the checkpoint and
lands once; ``--finish-by`` and the drain behave as with the local executor.

One local Ray instance (``num_cpus=2``, its own temporary folder, no dashboard) serves the
module; the tests share one xdist group (``make test`` runs ``--dist loadgroup``), so a single
worker starts it. Skipped without the ``cluster`` extra.
"""

import json
import os
import signal
import tempfile
import threading
import time

import pytest

from tests.experiments.study_fixtures import (
    REPO,
    TINY,
    fake_study,
    git,
    make_runner,
    read_calls,
    study,
    train_calls,
)

ray = pytest.importorskip("ray")
pytestmark = pytest.mark.xdist_group("ray")

# after the importorskip
from experiments.runner.ray_executor import RayExecutor  # noqa: E402


@pytest.fixture(scope="module")
def executor():
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths
    ex = RayExecutor(
        num_cpus=2,
        num_gpus=0,
        _temp_dir=temp,
        object_store_memory=80 * 2**20,
        log_to_driver=False,
    )
    yield ex
    ex.close()


def _env(tmp_path, **more):
    return {"FAKE_TRAINER_CALLS": str(tmp_path / "calls.jsonl"), **more}


def _tree(root):
    return sorted(
        os.path.relpath(os.path.join(d, f), root)
        for d, _, fs in os.walk(root)
        for f in fs
    )


def test_a_two_run_grid_lands_and_is_committed_as_with_the_local_executor(
    tmp_path, executor
):
    for name in ("ray", "local"):
        repo = tmp_path / name
        repo.mkdir()
        git(str(repo), "init", "-q")
        git(str(repo), "config", "user.email", "t@example.com")
        git(str(repo), "config", "user.name", "t")
        (repo / ".gitignore").write_text("runs/\n")
        runner = make_runner(
            repo, fake_study(2, preset="hopper"), git_commit=True, env=_env(repo)
        )
        ex = executor if name == "ray" else None
        outcomes = runner.run(progress=False, executor=ex)
        assert sorted((o.label, o.status, o.message) for o in outcomes) == [
            ("r0", "done", "committed docs/results/fake/r0"),
            ("r1", "done", "committed docs/results/fake/r1"),
        ]
        assert len(read_calls(repo / "calls.jsonl")) == 2
    ray_tree = _tree(tmp_path / "ray/docs/results")
    assert ray_tree == _tree(tmp_path / "local/docs/results") and ray_tree
    metas = [
        json.loads((tmp_path / n / "docs/results/fake/r0/run_meta.json").read_text())
        for n in ("ray", "local")
    ]
    assert list(metas[0]) == list(metas[1])
    assert [m["executor"] for m in metas] == ["ray", "local"]
    assert metas[0]["train_attempts"] == 1 and metas[0]["complete"]
    subjects = git(str(tmp_path / "ray"), "log", "--format=%s").split("\n")
    assert sorted(x for x in subjects if x) == [
        "study fake: results of r0",
        "study fake: results of r1",
    ]
    paths = git(str(tmp_path / "ray"), "log", "--format=", "--name-only").split()
    assert paths and all(p.startswith("docs/results/fake/r") for p in paths)


def test_a_real_tiny_training_runs_as_a_ray_task(tmp_path, executor):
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
        nice=None,
        eval_episodes=2,
        eval_scenarios=("baseline",),
        echo=lambda _: None,
    )
    pid = tmp_path / "results/tiny" / study.PID_LABEL
    pid.mkdir(parents=True)
    (pid / "run_meta.json").write_text('{"complete": true}')  # not this test's
    (outcome,) = runner.run(progress=False, executor=executor)
    assert outcome.status == "done", outcome.message
    res = tmp_path / "results/tiny/uuv-bier-seed0"
    assert json.loads((res / "summary.json").read_text())["frames"] == 200
    assert (
        (res / "table1.csv")
        .read_text()
        .splitlines()[1]
        .startswith("SAC+BIER,baseline,")
    )
    meta = json.loads((res / "run_meta.json").read_text())
    assert meta["executor"] == "ray" and [a["kind"] for a in meta["attempts"]] == [
        "train",
        "evaluate",
    ]
    assert not list(res.rglob("*.pt"))


def _wait_for(predicate, timeout_s=60.0):
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout_s:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError("timed out")


def _worker_pid(open_attempt, marker):
    if not marker.exists() or not open_attempt.exists():
        return None
    try:
        return json.loads(open_attempt.read_text()).get("worker_pid")
    except ValueError:
        return None


def test_a_killed_worker_is_resumed_from_its_checkpoint_and_lands_once(
    tmp_path, executor
):
    marker = tmp_path / "hung"
    env = _env(tmp_path, FAKE_TRAINER_HANG_ONCE=str(marker))
    runner = make_runner(tmp_path, fake_study(1, preset="hopper"), env=env)
    result = {}
    driver = threading.Thread(
        target=lambda: result.update(out=runner.run(progress=False, executor=executor))
    )
    driver.start()
    open_attempt = tmp_path / "runs/fake/r0/study_attempt.json"
    worker = _wait_for(lambda: _worker_pid(open_attempt, marker))
    assert worker != os.getpid()
    os.kill(worker, signal.SIGKILL)  # the worker dies; its training dies with it
    driver.join(timeout=90)
    assert not driver.is_alive()
    (out,) = result["out"]
    assert (out.label, out.status) == ("r0", "done"), out.message
    calls = train_calls(tmp_path / "calls.jsonl", "r0")
    assert len(calls) == 2 and "--resume" not in calls[0] and "--resume" in calls[1]
    res = tmp_path / "docs/results/fake/r0"
    meta = json.loads((res / "run_meta.json").read_text())
    assert [(a["killed"], a["rc"]) for a in meta["attempts"]] == [
        (True, None),
        (False, 0),
    ]
    assert meta["train_attempts"] == 2
    assert json.loads((res / "resumes.jsonl").read_text()) == {"frames": 200}
    rows = (res / "logs/scalars/episode/norm_return.csv").read_text().splitlines()
    assert [int(r.split(",")[0]) for r in rows] == [1, 2, 3, 4]  # each batch once


def test_finish_by_and_the_drain_behave_as_with_the_local_executor(tmp_path, executor):
    root = tmp_path / "docs/results"
    folder = root / "other/w"
    folder.mkdir(parents=True)
    (folder / "run_meta.json").write_text(
        json.dumps(
            {
                "label": "w",
                "preset": "walker2d",
                "variant": "bier",
                "seed": 0,
                "overrides": ["total_frames=400"],
                "train_wall_s": 10_000.0,
                "complete": True,
            }
        )
    )
    runs = fake_study(2, preset="hopper").runs + tuple(
        study.Run(
            label=f"w{i}",
            preset="walker2d",
            seed=i,
            variant="bier",
            overrides=("total_frames=400",),
        )
        for i in range(2)
    )
    s = study.Study(name="fake", description="", runs=runs)
    runner = make_runner(tmp_path, s, env=_env(tmp_path))
    lines = []
    outcomes = study.run_studies(
        [runner],
        executor=executor,
        progress=False,
        echo=lines.append,
        finish_by=time.time() + 600,
    )
    assert {o.label: o.status for o in outcomes} == {
        "r0": "done",
        "r1": "done",
        "w0": "deferred",
        "w1": "deferred",
    }
    assert "166.7 min" in next(o.message for o in outcomes if o.label == "w0")
    assert any("2 at a time (ray)" in line for line in lines)
    assert not (tmp_path / "runs/fake/w0").exists()
    # a drain set as the first run lands: the runs going land, no other starts
    (root / "other/w").rename(root / "other/w-gone")
    for label in ("r0", "r1"):
        (root / "fake" / label).rename(root / "fake" / f"{label}-old")
    drain = threading.Event()
    original = runner.collect

    def collect_then_drain(run, **kw):
        drain.set()
        return original(run, **kw)

    runner.collect = collect_then_drain
    again = study.run_studies(
        [runner], executor=executor, progress=False, echo=lambda _: None, drain=drain
    )
    status = {o.label: o.status for o in again}
    assert status["r0"] == status["r1"] == "done"  # both were going (2 slots)
    assert status["w0"] == status["w1"] == "deferred"
    assert not (tmp_path / "runs/fake/w0").exists()


def test_a_run_on_cuda_asks_ray_for_a_share_of_a_gpu(executor, monkeypatch):
    asked = []

    class Task:
        def options(self, **options):
            asked.append(options)
            return self

        def remote(self, work):
            return ray.put(None)

    monkeypatch.setattr(executor, "_task", Task())
    work = study.StudyRunner(fake_study(1, preset="hopper")).work(fake_study(1).runs[0])
    executor._inflight.add(executor.submit(work, cuda=True))
    executor._inflight.add(executor.submit(work, cuda=False))
    executor._inflight.clear()
    assert asked[0]["num_gpus"] == 0.25 and asked[0]["num_cpus"] == 1
    assert "num_gpus" not in asked[1] and asked[1]["max_retries"] == 3
    run = study.Run("x", "uuv-quick", 0, "bier", ("device=cuda",))
    assert (
        study.run_device(run) == "cuda"
        and study.run_device(fake_study(1).runs[0]) == "cpu"
    )


def test_stopping_the_runner_cancels_its_tasks_and_their_runs_resume_later(
    tmp_path, executor
):
    marker = tmp_path / "hung"
    env = _env(tmp_path, FAKE_TRAINER_HANG_ONCE=str(marker))
    runner = make_runner(tmp_path, fake_study(1, preset="hopper"), env=env)
    result = {}
    driver = threading.Thread(
        target=lambda: result.update(out=runner.run(progress=False, executor=executor))
    )
    driver.start()
    _wait_for(marker.exists)
    runner.terminate_all()  # what `kill <runner>` does
    driver.join(timeout=60)
    assert not driver.is_alive()
    (out,) = result["out"]
    # the task is cancelled, or its training killed first (Ray ends the worker's children)
    assert out.status == "failed" and (
        "ray task failed" in out.message or "exit status -9" in out.message
    )
    assert not (tmp_path / "docs/results/fake/r0").exists()
    (again,) = runner.run(progress=False, executor=executor)
    assert again.status == "done", again.message
    calls = train_calls(tmp_path / "calls.jsonl", "r0")
    assert len(calls) == 2 and "--resume" in calls[1]
    meta = json.loads((tmp_path / "docs/results/fake/r0/run_meta.json").read_text())
    first, last = meta["attempts"]
    assert (first["killed"] or first["rc"] == -9) and last["rc"] == 0
