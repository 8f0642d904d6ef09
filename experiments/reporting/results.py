"""Reading the committed results: one :class:`RunResult` per finished run folder.

A study's folder ``docs/results/<study>/`` holds one folder per finished run (``run_meta.json``,
``summary.json``, ``logs/scalars/*.csv``, a UUV run's ``table1.csv`` and, when the run kept a
best policy, ``evaluation-best/table1.csv``) and the study's fixed PID (``fixed-pid/``, whose
Table 1 may also hold the UUV Simulator's PID); nothing else is read.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
from collections.abc import Iterable, Mapping

import numpy as np

from .records import PID_LABEL, PID_TRAIN_SUBDIR, is_run_record, read_record

DEFAULT_RESULTS = os.path.join("docs", "results")


REPORT_DIR = "report"
#: A run's Table 1 of its best periodic-evaluation policy, inside its result folder.
BEST_SUBDIR = "evaluation-best"
#: Controller labels of the fixed PID's Table 1: the fixed PID, the UUV Simulator's PID.
FIXED_PID_CONTROLLER, SIMULATOR_PID_CONTROLLER = "PID", "simulator PID"


@dataclasses.dataclass
class RunResult:
    """One finished run's result folder; ``meta`` is its record (:class:`.records.RunRecord`,
    as JSON)."""

    path: str
    meta: dict
    summary: dict

    @property
    def label(self) -> str:
        return self.meta["label"]

    @property
    def preset(self) -> str:
        return self.meta["preset"]

    @property
    def variant(self) -> str:
        return self.meta["variant"]

    @property
    def seed(self) -> int:
        return int(self.meta["seed"])

    @property
    def is_uuv(self) -> bool:
        return self.meta.get("task") == "uuv" or self.preset.startswith("uuv")

    @property
    def train_metric(self) -> str:
        return "episode/norm_return" if self.is_uuv else "episode/return"

    @property
    def eval_metric(self) -> str:
        return "eval/norm_return_mean" if self.is_uuv else "eval/return_mean"

    def scalar(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """``(steps, values)`` of a CSV log (``step,value`` lines); empty arrays if absent."""
        return read_scalar(self.path, name)

    def table1(self) -> list[dict]:
        return read_table(os.path.join(self.path, "table1.csv"))

    def best(self) -> RunResult | None:
        """The same run seen through its best policy's Table 1 (``evaluation-best/``): a
        :class:`RunResult` whose :meth:`table1` is that table; None when there is none."""
        path = os.path.join(self.path, BEST_SUBDIR)
        if not os.path.isfile(os.path.join(path, "table1.csv")):
            return None
        return RunResult(path, self.meta, self.summary)

    @property
    def learning_starts(self) -> int:
        """The step after which the agent updates (the run's ``init_random_frames``, from its
        ``config.json``; 0 when absent): an evaluation at or before it scores the untrained policy,
        the same for every buffer of a seed."""
        config = _read_json(os.path.join(self.path, "config.json")) or {}
        try:
            return int(config.get("init_random_frames") or 0)
        except (TypeError, ValueError):
            return 0


def read_scalar(run_dir: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(steps, values)`` of ``<run_dir>/logs/scalars/<name>.csv``; empty arrays if absent."""
    path = os.path.join(run_dir, "logs", "scalars", name + ".csv")
    steps, values = [], []
    if os.path.isfile(path):
        with open(path) as f:
            for row in csv.reader(f):
                if len(row) >= 2:
                    steps.append(float(row[0]))
                    values.append(float(row[1]))
    order = np.argsort(steps, kind="stable")
    return np.asarray(steps)[order], np.asarray(values, dtype=np.float64)[order]


def read_table(path: str) -> list[dict]:
    """Rows of an evaluation ``table1.csv`` (numbers as floats where they parse); ``[]`` if
    absent."""
    if not os.path.isfile(path):
        return []
    rows = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            out = {}
            for k, v in row.items():
                try:
                    out[k] = float(v)
                except (TypeError, ValueError):
                    out[k] = v
            rows.append(out)
    return rows


def _read_json(path: str):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def load_study(results_root: str, study: str) -> list[RunResult]:
    """The finished runs of a study (complete ``run_meta.json``), sorted by preset, variant,
    seed."""
    root = os.path.join(results_root, study)
    runs = []
    if not os.path.isdir(root):
        return runs
    for name in sorted(os.listdir(root)):
        if name in (PID_LABEL, REPORT_DIR):
            continue
        meta = read_record(os.path.join(root, name))
        if is_run_record(meta):
            runs.append(
                RunResult(
                    os.path.join(root, name),
                    meta,
                    _read_json(os.path.join(root, name, "summary.json")) or {},
                )
            )
    return sorted(runs, key=lambda r: (r.preset, r.variant, r.seed))


def find_studies(results_root: str) -> list[str]:
    """Studies under ``results_root`` with at least one finished run."""
    if not os.path.isdir(results_root):
        return []
    return [n for n in sorted(os.listdir(results_root)) if load_study(results_root, n)]


def load_pid(results_root: str, study: str) -> dict[str, list[dict]]:
    """The study's fixed-PID rows: ``{"table1": [...], "train": [...], "simulator": [...]}``
    (empty lists if absent; ``"simulator"``: the UUV Simulator's PID on the same episodes, in
    the studies whose fixed-PID table has it)."""
    root = os.path.join(results_root, study, PID_LABEL)
    rows = read_table(os.path.join(root, "table1.csv"))
    return {
        "table1": [r for r in rows if r.get("controller") != SIMULATOR_PID_CONTROLLER],
        "train": read_table(os.path.join(root, PID_TRAIN_SUBDIR, "table1.csv")),
        "simulator": [
            r for r in rows if r.get("controller") == SIMULATOR_PID_CONTROLLER
        ],
    }


def group_cells(runs: Iterable[RunResult]) -> dict[tuple[str, str], list[RunResult]]:
    """``{(preset, variant): runs sorted by seed}`` in the order the grid lists them."""
    cells: dict[tuple[str, str], list[RunResult]] = {}
    for r in runs:
        cells.setdefault((r.preset, r.variant), []).append(r)
    return {k: sorted(v, key=lambda r: r.seed) for k, v in cells.items()}


def pid_references(
    pid: Mapping[str, list[dict]], override: float | None = None
) -> dict[str, float | None]:
    """The dashed lines: ``train`` (the PID on training episodes that end at success, the
    reading of the training curves; ``override`` replaces it) and ``eval`` (the PID on
    ``baseline``, full horizon, the reading of the periodic evaluation)."""
    train = next(
        (
            r["norm_return_mean"]
            for r in pid.get("train", [])
            if r.get("scenario") == "train"
        ),
        None,
    )
    base = next(
        (
            r["norm_return_mean"]
            for r in pid.get("table1", [])
            if r.get("scenario") == "baseline"
        ),
        None,
    )
    return {"train": override if override is not None else train, "eval": base}
