"""The driver's side of a finished job: its small outputs copied into ``docs/results/``.

A run's result folder ``docs/results/<study>/<label>/`` gets ``config.json``,
``summary.json``, ``resumes.jsonl``, the CSV logs (``logs/scalars/**/*.csv``) and its
evaluation's files (``table1.csv``, ``table1.md``) from the run folder on the storage;
checkpoints and logs of the commands stay there; the evaluation of the run's best policy
(``evaluation-best/``), when there is one, goes to the subfolder of the same name. A partial
copy of an earlier attempt is replaced whole.
"""

from __future__ import annotations

import json
import os
import shutil

from .work import EVAL_BEST_SUBDIR, EVAL_SUBDIR, SUMMARY

#: The run folder's files copied as they are.
RUN_FILES = ("config.json", SUMMARY, "resumes.jsonl")
SCALARS = os.path.join("logs", "scalars")


def _csv_only(folder: str, names: list[str]) -> list[str]:
    return [
        n
        for n in names
        if os.path.isfile(os.path.join(folder, n)) and not n.endswith(".csv")
    ]


def copy_evaluation(run_dir: str, out: str) -> None:
    """The files the evaluations wrote under ``<run_dir>/evaluation/``, into ``out``."""
    src = os.path.join(run_dir, EVAL_SUBDIR)
    if os.path.isdir(src):
        shutil.copytree(src, out, dirs_exist_ok=True)


def copy_run_outputs(run_dir: str, out: str) -> None:
    """Replaces ``out`` with the run's small outputs (see the module docstring)."""
    if os.path.isdir(out):
        shutil.rmtree(out)  # a partial copy of an earlier attempt
    os.makedirs(out)
    for name in RUN_FILES:
        src = os.path.join(run_dir, name)
        if os.path.isfile(src):
            shutil.copy2(src, os.path.join(out, name))
    scalars = os.path.join(run_dir, SCALARS)
    if os.path.isdir(scalars):
        shutil.copytree(scalars, os.path.join(out, SCALARS), ignore=_csv_only)
    copy_evaluation(run_dir, out)
    best = os.path.join(run_dir, EVAL_BEST_SUBDIR)
    if os.path.isdir(best):
        shutil.copytree(best, os.path.join(out, EVAL_BEST_SUBDIR), dirs_exist_ok=True)


def tail(path: str, n: int) -> list[str]:
    """The last ``n`` non-empty lines of a text file (``[]`` if it is missing)."""
    try:
        with open(path, errors="replace") as f:
            lines = [line.rstrip("\n") for line in f if line.strip()]
    except OSError:
        return []
    return lines[-n:]


def read_json(path: str):
    """The JSON file at ``path``, or None when it is missing or unreadable."""
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None
