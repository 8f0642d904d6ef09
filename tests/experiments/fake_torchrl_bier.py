"""A stand-in for the ``torchrl-bier`` console script in the study runner's tests (no torch,
~30 ms).

It speaks the runner's two command lines and leaves the files the real commands leave:

- ``--threads 1 train --preset P [--resume] key=value ...``: a run folder ``<log_dir>/<run_name>``
  with ``config.json``, ``checkpoint.pt`` (JSON text here: ``{"frames": ...}``), CSV logs
  (``logs/scalars/episode/norm_return.csv``, one line per 100 frames) and, when the run reaches
  ``total_frames`` (default 400), ``summary.json``. With ``--resume`` it continues from the
  checkpoint's frames and appends to ``resumes.jsonl``.
- ``--threads 1 evaluate (--checkpoint C --label L [--which best] | --fixed-pid
  [--simulator-pid]) --scenarios a,b --episodes K --seed S [--terminate-on-success] --out
  DIR``: ``DIR/table1.csv`` (with ``--simulator-pid``, also ``simulator PID`` rows) and
  ``DIR/table1.md``.

Every call appends its argv to the JSON-lines file named by ``$FAKE_TRAINER_CALLS``. When
``$FAKE_TRAINER_KILL`` names the run, the training stops half-way after its checkpoint and the
process kills itself with SIGKILL (a run killed mid-way); ``$FAKE_TRAINER_SLEEP`` seconds: it
sleeps half-way (a run still going); ``$FAKE_TRAINER_HANG_ONCE`` names a marker file: the
first training to reach half-way creates it and hangs there (a run whose worker is then
killed), the next ones go on.
"""

import csv
import json
import os
import signal
import sys
import time


def _opt(argv, name, default=None):
    return argv[argv.index(name) + 1] if name in argv else default


def train(argv):
    kv = dict(a.split("=", 1) for a in argv if "=" in a)
    run_dir = os.path.join(kv["log_dir"], kv["run_name"])
    os.makedirs(os.path.join(run_dir, "logs", "scalars", "episode"), exist_ok=True)
    total = int(kv.get("total_frames", 400))
    ckpt = os.path.join(run_dir, "checkpoint.pt")
    frames = 0
    if "--resume" in argv and os.path.isfile(ckpt):
        with open(ckpt) as f:
            frames = json.load(f)["frames"]
        with open(os.path.join(run_dir, "resumes.jsonl"), "a") as f:
            f.write(json.dumps({"frames": frames}) + "\n")
    with open(os.path.join(run_dir, "config.json"), "w") as f:
        json.dump({"preset": _opt(argv, "--preset"), **kv}, f)
    kill = os.environ.get("FAKE_TRAINER_KILL") == kv["run_name"]
    with open(
        os.path.join(run_dir, "logs", "scalars", "episode", "norm_return.csv"), "a"
    ) as log:
        while frames < total:
            frames += 100
            log.write(f"{frames // 100},{0.5 + frames / (10 * total)}\n")
            log.flush()
            with open(ckpt, "w") as f:
                json.dump({"frames": frames}, f)
            if kill and frames >= total // 2:
                os.kill(os.getpid(), signal.SIGKILL)
            if os.environ.get("FAKE_TRAINER_SLEEP") and frames >= total // 2:
                time.sleep(float(os.environ["FAKE_TRAINER_SLEEP"]))
            marker = os.environ.get("FAKE_TRAINER_HANG_ONCE")
            if marker and frames >= total // 2 and not os.path.exists(marker):
                open(marker, "w").close()
                time.sleep(120)
    with open(os.path.join(run_dir, "summary.json"), "w") as f:
        json.dump({"commit": "fake", "frames": frames, "episodes": frames // 100}, f)
    print(f"done: {frames} steps")
    return 0


def evaluate(argv):
    out = _opt(argv, "--out")
    os.makedirs(out, exist_ok=True)
    label = "PID" if "--fixed-pid" in argv else _opt(argv, "--label")
    labels = [label] + (["simulator PID"] if "--simulator-pid" in argv else [])
    fields = [
        "controller",
        "scenario",
        "horizon",
        "episodes",
        "rmse_mean",
        "rmse_step_mean",
        "norm_return_mean",
        "norm_return_std",
        "success_rate",
    ]
    with open(os.path.join(out, "table1.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(fields)
        for name in labels:
            for sc in _opt(argv, "--scenarios").split(","):
                w.writerow(
                    [
                        name,
                        sc,
                        "ends at success"
                        if "--terminate-on-success" in argv
                        else "full",
                        _opt(argv, "--episodes"),
                        0.1,
                        0.02,
                        0.7 if name == "simulator PID" else 0.8,
                        0.05,
                        0.5,
                    ]
                )
    with open(os.path.join(out, "table1.md"), "w") as f:
        f.write(f"| {label} |\n")
    return 0


def main(argv):
    calls = os.environ.get("FAKE_TRAINER_CALLS")
    if calls:
        with open(calls, "a") as f:
            f.write(json.dumps(argv) + "\n")
    args = argv[2:] if argv[:1] == ["--threads"] else argv
    return {"train": train, "evaluate": evaluate}[args[0]](args[1:])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
