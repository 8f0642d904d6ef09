"""Ship the best BIER policy of a UUV study as package data (``torchrl_bier/data/policies/``).

Candidates: the study's finished BIER runs (their final checkpoints under
``runs/studies/<study>/``). Selection: the highest full-horizon normalised return on
``--episodes`` ``train`` episodes whose seed (``--seed``) differs from the Table-1
evaluation's, the same episodes for every candidate. The chosen actor is written with
its provenance (preset, seed, steps, commit, configuration, every candidate's selection
score, and the run's Table-1 evaluation from ``docs/results/``).

Checkpoints stay on the machine that trained them, so a study that spans machines has candidates
without one: the policy shipped now (``--name``, from the same study) is scored again on the same
episodes and competes as its run; it stays (unchanged weights, updated selection record) when it
is still the best. Earlier candidates whose checkpoints are gone keep their recorded scores in the
provenance (``selection.earlier_candidates``).

With ``--only`` the candidates are the runs whose label matches a pattern; with
``--smooth-bound F M`` only candidates whose selection episodes meet the steady-state bound
(largest mean |dW| per step of a force DoF <= F N, of a moment DoF <= M N m) compete::

    python -m experiments.ship_policy --study uuv-main   # the study's best BIER run
    python -m experiments.ship_policy --study uuv-adaptive-pilot --name uuv-bier-smooth \
        --only 'uuv-prior-smooth-caps-*' --which best --smooth-bound 50 50
"""

from __future__ import annotations

import argparse
import csv
import datetime
import fnmatch
import json
import os
import sys

import torch

from torchrl_bier.training.checkpoint import load_policy, policy_path
from torchrl_bier.training.evaluation import evaluate_policy
from torchrl_bier.training.policies import (
    export_policy,
    load_shipped_policy,
    shipped_policies,
    update_policy_metadata,
)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def candidates(
    study: str,
    runs_root: str,
    results_root: str,
    which: str = "last",
    only: list[str] | None = None,
) -> list[str]:
    """Labels of the study's finished BIER runs that still have their ``which`` policy
    (and match one of the ``only`` glob patterns, when given)."""
    out = []
    folder = os.path.join(results_root, study)
    for label in sorted(os.listdir(folder)) if os.path.isdir(folder) else []:
        cfg_path = os.path.join(folder, label, "config.json")
        if not os.path.isfile(
            os.path.join(folder, label, "summary.json")
        ) or not os.path.isfile(cfg_path):
            continue
        with open(cfg_path) as f:
            cfg = json.load(f)
        if not matches_only(label, only):
            continue
        if (
            cfg.get("task") == "uuv"
            and cfg.get("buffer", {}).get("kind") == "bier"
            and os.path.isfile(
                policy_path(os.path.join(runs_root, study, label), which=which)
            )
        ):
            out.append(label)
    return out


#: The selection episodes' default seed (Table 1 uses ``UUV_EVAL_SEED``, 2023; a run's periodic
#: evaluation its seed + 10,000).
SELECTION_SEED = 777


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m experiments.ship_policy``."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--study", default="uuv-main")
    p.add_argument("--name", default="uuv-bier", help="the shipped policy's name")
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument(
        "--seed",
        type=int,
        default=SELECTION_SEED,
        help="selection episodes' seed (Table 1 uses another)",
    )
    p.add_argument(
        "--which",
        choices=("last", "best"),
        default="last",
        help="each run's final policy (last) or the one of its best periodic evaluation",
    )
    p.add_argument(
        "--only",
        nargs="+",
        metavar="GLOB",
        help="candidates: only the runs whose label matches one of these patterns",
    )
    p.add_argument(
        "--smooth-bound",
        nargs=2,
        type=float,
        metavar=("FORCE_N", "MOMENT_NM"),
        help="candidates must meet the steady-state bound on the selection episodes: the "
        "largest mean |dW| per step of a force DoF <= FORCE_N and of a moment DoF <= "
        "MOMENT_NM (the smooth controllers' bound: 50 50)",
    )
    p.add_argument("--runs", default=os.path.join(ROOT, "runs", "studies"))
    p.add_argument("--results", default=os.path.join(ROOT, "docs", "results"))
    return p


def _policy_file(args, label: str) -> str:
    return policy_path(os.path.join(args.runs, args.study, label), which=args.which)


def score_candidates(args, labels: list[str]) -> dict[str, dict]:
    """Each candidate run's final policy on the selection episodes."""
    scores = {}
    for label in labels:
        actor, cfg = load_policy(_policy_file(args, label))
        res = evaluate_policy(
            actor, cfg, num_episodes=args.episodes, seed=args.seed, scenario="train"
        )
        scores[label] = res
        print(
            f"{label}: train norm. return {res['norm_return_mean']:.4f} +- "
            f"{res['norm_return_std']:.4f}, max |dW| F / M "
            f"{res['wrench_rate_force_max']:.0f} / {res['wrench_rate_moment_max']:.0f}"
        )
    return scores


def score_incumbent(args, scores: dict[str, dict]) -> tuple[dict | None, dict]:
    """The policy shipped now under ``--name``: scored beside the candidates when it is of
    this study and its run has no checkpoint here (into ``scores``); the incumbent's record
    and the earlier selections' scores on the same episodes."""
    incumbent, earlier = None, {}
    if args.name not in shipped_policies():
        return incumbent, earlier
    actor, cfg, meta = load_shipped_policy(args.name)
    selection = meta.get("selection", {})
    same_episodes = (selection.get("episodes"), selection.get("seed")) == (
        args.episodes,
        args.seed,
    )
    if (
        meta.get("study") == args.study
        and meta.get("run") not in scores
        and matches_only(meta.get("run", ""), args.only)
    ):
        incumbent = meta
        res = evaluate_policy(
            actor, cfg, num_episodes=args.episodes, seed=args.seed, scenario="train"
        )
        scores[meta["run"]] = res
        print(
            f"{meta['run']} (shipped now, no checkpoint here): train norm. return "
            f"{res['norm_return_mean']:.4f} +- {res['norm_return_std']:.4f}"
        )
    if meta.get("study") == args.study and same_episodes:
        earlier = {
            k: v
            for k, v in {
                **selection.get("earlier_candidates", {}),
                **selection.get("candidates", {}),
            }.items()
            if k not in scores
        }
    return incumbent, earlier


def matches_only(label: str, only: list[str] | None) -> bool:
    """Whether ``label`` matches one of the ``--only`` patterns (always without them): the
    shipped policy competes only when its run would be a candidate.

    Examples:
        >>> matches_only("uuv-prior-smooth-caps-seed1", ["uuv-prior-smooth-robust-caps-*"])
        False
        >>> matches_only("uuv-bier-seed1", None)
        True
    """
    return not only or any(fnmatch.fnmatchcase(label, pat) for pat in only)


def within_bound(scores: dict[str, dict], bound: list[float] | None) -> list[str]:
    """The candidates whose selection episodes meet ``bound`` ``(force N, moment N m)`` on
    the largest steady-state mean |dW| (all of them without a bound).

    Examples:
        >>> s = {"a": {"wrench_rate_force_max": 40.0, "wrench_rate_moment_max": 3.0},
        ...      "b": {"wrench_rate_force_max": 60.0, "wrench_rate_moment_max": 3.0}}
        >>> within_bound(s, None), within_bound(s, [50.0, 50.0])
        (['a', 'b'], ['a'])
    """
    if bound is None:
        return list(scores)
    force, moment = bound
    return [
        k
        for k, v in scores.items()
        if v["wrench_rate_force_max"] <= force and v["wrench_rate_moment_max"] <= moment
    ]


def provenance_record(args, argv, best: str, scores: dict, earlier: dict) -> dict:
    """The shipped policy's provenance: the selection, the run's summary and Table 1."""
    table = []
    table_path = os.path.join(args.results, args.study, best, "table1.csv")
    if os.path.isfile(table_path):
        with open(table_path) as f:
            table = list(csv.DictReader(f))
    with open(os.path.join(args.results, args.study, best, "summary.json")) as f:
        summary = json.load(f)
    return {
        "study": args.study,
        "run": best,
        "selection": {
            "metric": "full-horizon normalised return on 'train' episodes",
            "policy": args.which,
            "episodes": args.episodes,
            "seed": args.seed,
            "candidates": {k: v["norm_return_mean"] for k, v in scores.items()},
            **(
                {
                    "smooth_bound": {
                        "force_n": args.smooth_bound[0],
                        "moment_nm": args.smooth_bound[1],
                    },
                    "candidates_max_dw": {
                        k: [v["wrench_rate_force_max"], v["wrench_rate_moment_max"]]
                        for k, v in scores.items()
                    },
                }
                if getattr(args, "smooth_bound", None)
                else {}
            ),
            **({"earlier_candidates": earlier} if earlier else {}),
        },
        "summary": summary,
        "evaluation_table1": table,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec="seconds"
        ),
        "command": "python -m experiments.ship_policy "
        + " ".join(sys.argv[1:] if argv is None else argv),
    }


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    torch.set_num_threads(1)
    labels = candidates(args.study, args.runs, args.results, args.which, args.only)
    if not labels:
        print(
            f"ship_policy: no finished BIER run with a checkpoint in study {args.study!r}",
            file=sys.stderr,
        )
        return 2
    scores = score_candidates(args, labels)
    incumbent, earlier = score_incumbent(args, scores)
    admissible = within_bound(scores, args.smooth_bound)
    if not admissible:
        print(
            "ship_policy: no candidate meets the smoothness bound "
            f"{args.smooth_bound} on the selection episodes; nothing shipped",
            file=sys.stderr,
        )
        return 3
    best = max(admissible, key=lambda k: scores[k]["norm_return_mean"])
    provenance = provenance_record(args, argv, best, scores, earlier)
    if incumbent is not None and best == incumbent["run"]:
        # still the best: same weights, same run record, the new selection
        meta = {
            **incumbent,
            "selection": provenance["selection"],
            "date": provenance["date"],
            "command": provenance["command"],
        }
        js = update_policy_metadata(args.name, meta)
        print(f"kept {best} as {args.name} (still the best): {js}")
        return 0
    pt, js = export_policy(
        _policy_file(args, best),
        args.name,
        provenance=provenance,
    )
    print(f"shipped {best} as {args.name}: {pt}, {js}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
