"""The run record: the schema of ``docs/results/<study>/<label>/run_meta.json``.

One definition for its two users: the study runner (``experiments/runner/``) writes a record
when a run lands, the report (:mod:`.results`) reads the complete ones. A result folder counts
as finished exactly when its record says ``"complete": true``.

Two kinds of record share the file name: :class:`RunRecord` (a training run) and
:class:`PidRecord` (a UUV study's fixed-PID evaluation, folder :data:`PID_LABEL`). The JSON
keys are the dataclass fields, in their order; records written before a field existed lack
it, so readers use ``meta.get(...)`` for everything but the identity fields.

Examples:
    >>> import tempfile
    >>> folder = tempfile.mkdtemp()
    >>> write_record(folder, {"label": "r0", "complete": False})
    >>> is_complete(folder), read_record(folder)["label"]
    (False, 'r0')
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping, Sequence

#: The record's file name inside a result folder.
RUN_META = "run_meta.json"
#: The result folder of a UUV study's fixed-PID evaluation (on the study's Table-1 episodes).
PID_LABEL = "fixed-pid"
#: Its second evaluation, on training episodes that end at success (the curves' reading).
PID_TRAIN_SUBDIR = "train-ends-at-success"
#: What a record's attempt list counts as training and as evaluation (``attempt["kind"]``).
TRAIN, EVALUATE = "train", "evaluate"


@dataclasses.dataclass(frozen=True)
class RunRecord:
    """A finished training run (``run_meta.json`` of ``docs/results/<study>/<label>/``).

    ``attempts`` lists every attempt (killed ones included: ``"killed": true``, their wall time
    the last heartbeat's), each with its kind (``"train"`` / ``"evaluate"``), start, end, wall
    seconds, exit status, machine and code. The machine fields (``hostname`` ... ``python``) are
    those of the run's last training attempt (on a cluster, the worker that trained it);
    ``git`` is the driver's code when the run landed; ``executor`` is ``"local"`` or ``"ray"``
    (absent from the records written before executors existed).
    """

    study: str
    label: str
    preset: str
    variant: str
    seed: int
    overrides: list[str]
    task: str
    train_command: list[str] | None
    evaluate_command: list[str] | None
    eval: dict | None
    attempts: list[dict]
    started_at: str | None
    train_attempts: int
    train_wall_s: float
    eval_wall_s: float
    trained_on_commit: str | None
    commit_at_start: str | None
    frames: int | None
    episodes: int | None
    train_log_tail: list[str]
    git: dict
    hostname: str
    cpu_model: str
    cpu_count: int | None
    platform: str
    python: str
    finished_at: str
    executor: str
    complete: bool = True
    #: The best periodic-evaluation policy's Table 1 (``evaluation-best/``); None when the
    #: run kept none (and in records written before it existed).
    evaluate_best_command: list[str] | None = None


@dataclasses.dataclass(frozen=True)
class PidRecord:
    """A UUV study's fixed-PID evaluation (``docs/results/<study>/fixed-pid/run_meta.json``)."""

    study: str
    label: str
    controller: str
    eval_scenarios: list[str]
    eval_episodes: int
    eval_seed: int
    train_eval_seed: int
    commands: list[list[str]]
    attempts: list[dict]
    eval_wall_s: float
    hostname: str
    cpu_model: str
    cpu_count: int | None
    platform: str
    python: str
    git: dict
    finished_at: str
    executor: str
    complete: bool = True


def wall_s(attempts: Sequence[Mapping], kind: str) -> float:
    """The summed wall seconds of the attempts of one ``kind``, rounded to 0.1 s.

    Examples:
        >>> wall_s([{"kind": "train", "wall_s": 1.5}, {"kind": "evaluate", "wall_s": 2}], "train")
        1.5
    """
    return round(
        sum(float(a.get("wall_s") or 0) for a in attempts if a["kind"] == kind), 1
    )


def read_record(folder: str) -> dict | None:
    """The record of a result folder as a dict, or None when it is missing or unreadable."""
    try:
        with open(os.path.join(folder, RUN_META)) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def is_complete(folder: str) -> bool:
    """Whether the result folder holds a record marked complete (the run is done)."""
    meta = read_record(folder)
    return bool(meta and meta.get("complete"))


def is_run_record(meta: Mapping | None) -> bool:
    """A complete record of a training run (not the fixed PID's): what the report pools."""
    return bool(meta and meta.get("complete") and "variant" in meta)


def write_record(folder: str, record: RunRecord | PidRecord | Mapping) -> None:
    """Writes ``record`` to ``<folder>/run_meta.json`` atomically (temporary file, then rename)."""
    data = dataclasses.asdict(record) if dataclasses.is_dataclass(record) else record
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, RUN_META)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2, default=str)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
