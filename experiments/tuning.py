"""The differential-evolution scheme the PID tuners share (``experiments.tune_fixed_pid``,
``experiments.headroom``; ``experiments.oracle_pid`` through the first).

A stage is one run of scipy's differential evolution (vectorized, deferred updating, no
polish, ``tol=1e-4``) under a CPU-second budget. The whole population is simulated in ONE
batched environment of ``members * episodes`` vehicles, member i always in the same slot, and
every generation re-seeds the environment (common random numbers: DE's selection compares a
trial and its parent on the same episodes). After the stages the best distinct members are
re-scored on fresh episodes (:func:`finalists`); per-episode scores get a BCa bootstrap CI
(:func:`bootstrap_ci`).

Examples:
    >>> import numpy as np
    >>> pad_population(np.array([[1.0], [2.0]]), 3).ravel().tolist()
    [1.0, 2.0, 2.0]
    >>> cands = [(-0.5, np.array([1.0])), (-0.9, np.array([2.0])), (-0.8, np.array([2.0]))]
    >>> [float(x[0]) for x in finalists(cands, 2)]
    [2.0, 1.0]
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np
from scipy.optimize import differential_evolution
from scipy.stats import bootstrap, qmc


def pad_population(x: np.ndarray, members: int) -> np.ndarray:
    """A batch of ``S <= members`` search vectors ``[S, dim]`` padded to ``[members, dim]``
    with copies of its last row (scipy may hand fewer vectors than the population; the batched
    environment always holds ``members`` slots)."""
    s = x.shape[0]
    if s < members:
        return np.concatenate([x, np.repeat(x[-1:], members - s, axis=0)])
    return x


def population_objective(
    env,
    episode_scores: Callable[[object, np.ndarray], object],
    *,
    members: int,
    episodes: int,
    seed: int,
    on_scores: Callable[[np.ndarray], None],
) -> Callable[[np.ndarray], np.ndarray]:
    """The function DE minimises: a batch ``xs`` ``[dim, S]`` (scipy's vectorized layout)
    scored on the same episodes every call.

    Args:
        env: the batched environment of ``members * episodes`` vehicles.
        episode_scores: ``(env, full)`` -> the per-episode scores (a tensor of
            ``members * episodes``, member-major) of the padded batch ``full``
            ``[members, dim]``.
        members: the population size.
        episodes: episodes per member.
        seed: the environment's seed, set before every batch (common random numbers).
        on_scores: called with each batch's mean scores ``[S]`` (the tuner's log).

    Returns:
        ``objective(xs) -> -scores`` ``[S]``.
    """

    def objective(xs: np.ndarray) -> np.ndarray:
        x = xs.T
        s = x.shape[0]
        full = pad_population(x, members)
        env.set_seed(seed)  # common random numbers: slot i sees the same episodes
        out = episode_scores(env, full)
        score = out.reshape(members, episodes).mean(-1)[:s].double().numpy()
        on_scores(score)
        return -score

    return objective


def latin_hypercube(lo, hi, *, dim: int, members: int, seed: int) -> np.ndarray:
    """A stage-1 population: a latin hypercube between ``lo`` and ``hi`` ``[members, dim]``."""
    return lo + (hi - lo) * qmc.LatinHypercube(d=dim, seed=seed).random(members)


def around(best: np.ndarray, spread, lo, hi, *, members: int, seed: int) -> np.ndarray:
    """A stage-2 population: ``best`` with a normal spread (per dimension or one for all),
    clipped to the bounds; the first member exactly ``best``."""
    rng = np.random.default_rng(seed)
    dim = best.shape[-1]
    init = np.clip(best[None, :] + spread * rng.standard_normal((members, dim)), lo, hi)
    init[0] = best
    return init


def run_stage(
    objective: Callable[[np.ndarray], np.ndarray],
    *,
    structure: str,
    bounds: Sequence[tuple[float, float]],
    popsize: int,
    maxiter: int,
    budget_s: float,
    seed: int,
    init,
    cpu_start: float | None = None,
):
    """One stage of differential evolution, stopped after ``budget_s`` CPU seconds.

    Args:
        objective: from :func:`population_objective`.
        structure: the stage's name in the record (``"triple"`` or ``"full"``).
        bounds: per dimension.
        popsize: scipy's popsize multiplier.
        maxiter: the most generations.
        budget_s: CPU seconds of this process, counted from ``cpu_start``.
        seed: the optimiser's seed.
        init: the initial population (or ``"latinhypercube"``).
        cpu_start: the stage's start (``time.process_time()``; default: now).

    Returns:
        scipy's result and the stage's record (dimensions, population, generations run,
        objective calls, best objective, CPU time).
    """
    stage_start = time.process_time() if cpu_start is None else cpu_start
    result = differential_evolution(
        objective,
        bounds=list(bounds),
        popsize=popsize,
        maxiter=maxiter,
        seed=seed,
        vectorized=True,
        updating="deferred",
        polish=False,
        tol=1e-4,
        init=init,
        callback=lambda intermediate_result=None: time.process_time() - stage_start
        > budget_s,
    )
    dim = len(bounds)
    record = {
        "structure": structure,
        "dimensions": dim,
        "popsize_multiplier": popsize,
        "population": popsize * dim,
        "maxiter": maxiter,
        "generations_run": int(result.nit),
        "objective_calls": int(result.nfev),
        "best_objective": float(-result.fun),
        "cpu_time_s": round(time.process_time() - stage_start, 1),
    }
    return result, record


class BatchLog:
    """The per-batch history of a tuning run, printed as it goes.

    Called as ``log(structure, score)`` with each objective call's mean scores (the
    ``on_scores`` of :func:`population_objective`); :attr:`records` holds one dict per call
    (stage, wall and CPU seconds since ``start``, best and mean score).
    """

    def __init__(self, label: str = "", *, start: float | None = None) -> None:
        self.label = f"{label} " if label else ""
        self.start = time.time() if start is None else start
        self.cpu_start = time.process_time()
        self.records: list[dict] = []

    def __call__(self, structure: str, score: np.ndarray) -> None:
        record = {
            "stage": structure,
            "t": round(time.time() - self.start, 1),
            "cpu": round(time.process_time() - self.cpu_start, 1),
            "best": float(score.max()),
            "mean": float(score.mean()),
        }
        self.records.append(record)
        print(
            f"[{self.label}{record['t']:7.1f} s, {record['cpu']:7.1f} cpu-s] {structure} "
            f"batch {len(self.records):3d}: best {record['best']:.4f} "
            f"mean {record['mean']:.4f}",
            flush=True,
        )


def tune_stage(
    make_env: Callable[[int], object],
    episode_scores: Callable[[object, np.ndarray], object],
    *,
    structure: str,
    bounds: Sequence[tuple[float, float]],
    popsize: int,
    maxiter: int,
    budget_s: float,
    seed: int,
    episodes: int,
    init: Callable[[int], object],
    log: BatchLog,
):
    """One DE stage whose population is simulated in one batched environment.

    Args:
        make_env: ``num_envs -> env`` (``members * episodes`` vehicles, closed after).
        episode_scores: as in :func:`population_objective`.
        structure, bounds, popsize, maxiter, budget_s, seed: as in :func:`run_stage`.
        episodes: episodes per member.
        init: ``members ->`` the initial population (or ``"latinhypercube"``).
        log: the run's :class:`BatchLog`.

    Returns:
        :func:`run_stage`'s result and record.
    """
    members = popsize * len(bounds)
    env = make_env(members * episodes)
    cpu_start = time.process_time()
    objective = population_objective(
        env,
        episode_scores,
        members=members,
        episodes=episodes,
        seed=seed,
        on_scores=lambda score: log(structure, score),
    )
    try:
        return run_stage(
            objective,
            structure=structure,
            bounds=bounds,
            popsize=popsize,
            maxiter=maxiter,
            budget_s=budget_s,
            seed=seed,
            init=init(members),
            cpu_start=cpu_start,
        )
    finally:
        env.close()


def finalists(
    candidates: list[tuple[float, np.ndarray]],
    n: int,
    *,
    key: Callable[[np.ndarray], np.ndarray] = lambda x: x,
) -> list[np.ndarray]:
    """The ``n`` best distinct members of ``(energy, x)`` pairs (lowest energy first; two are
    the same controller when their ``key`` differs by at most 1e-6). Sorts ``candidates``."""
    candidates.sort(key=lambda c: c[0])
    chosen: list[np.ndarray] = []
    for _, x in candidates:
        if all(np.abs(key(x) - key(f)).max() > 1e-6 for f in chosen):
            chosen.append(x)
        if len(chosen) == n:
            break
    return chosen


def bootstrap_ci(
    x: np.ndarray, *, n_resamples: int, seed: int = 0, method: str = "BCa"
) -> tuple[float, float]:
    """The 95 % bootstrap CI of the mean of per-episode values (``scipy.stats.bootstrap``).

    Examples:
        >>> lo, hi = bootstrap_ci(np.arange(10.0), n_resamples=999)
        >>> bool(lo < 4.5 < hi)
        True
    """
    res = bootstrap(
        (x,),
        np.mean,
        confidence_level=0.95,
        n_resamples=n_resamples,
        method=method,
        rng=np.random.default_rng(seed),
        vectorized=True,
        axis=-1,
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)
