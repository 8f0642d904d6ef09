"""The Ray executor: each job of a study is a Ray task on a cluster (``--executor ray``).

Why tasks and not Ray Tune trials: the runner already owns what Tune would add (the grid, the
resume from checkpoints, the result layout, the deadline policy), and a Tune trial would run
the trainer inside Tune's own checkpointing and experiment state, a second record of the same
runs. A task that runs the same command lines as the local executor keeps one code path.

Each task asks for ``num_cpus=1`` and, for a run on CUDA, ``num_gpus=gpus_per_run`` (a
fraction: several runs share a card; Ray sets the task's ``CUDA_VISIBLE_DEVICES``). A task
whose worker dies is retried by Ray (``max_retries``); the retry closes the dead attempt in
the run's attempt log and resumes the training from its last checkpoint (its commands get
``SIGKILL`` with their worker, so nothing trains twice). The driver holds one handle per run,
so a run lands and is counted once. The run folders must be on storage every node sees
(``--storage``), and every node must hold the checkout and its ``.venv`` at the driver's path.

``ray`` is the optional extra ``cluster`` (``pip install torchrl-bier[cluster]``).
"""

from __future__ import annotations

import os
from collections.abc import Collection

from .executors import Executor
from .processes import ProcessGroup
from .work import Work, WorkResult, execute

#: The retries of a task whose worker process or node dies (not of a failed training).
MAX_RETRIES = 3
#: The GPU share of a run on CUDA when ``--gpus-per-run`` is not given (four runs per card).
DEFAULT_GPUS_PER_RUN = 0.25
#: The checkout's root: the workers import the package ``experiments`` from it.
_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _import_ray():
    try:
        import ray
    except ImportError as err:
        raise ImportError(
            "executor='ray' needs Ray: pip install 'torchrl-bier[cluster]' "
            f"(or .venv/bin/pip install -e '.[cluster]'); {err}"
        ) from err
    return ray


def _execute_in_worker(work: Work) -> WorkResult:
    """The task's body: the job's commands die with this worker."""
    return execute(work, ProcessGroup(die_with_parent=True))


class RayExecutor(Executor):
    """Jobs as Ray tasks of the cluster at ``address``.

    Args:
        address: ``ray.init(address=...)``: ``"auto"`` joins the cluster this machine belongs
            to (``ray start``), ``"host:port"`` a given one; None starts a local Ray instance.
        jobs: the most tasks in flight (default: the cluster's CPUs, one per run).
        gpus_per_run: the GPU share of a run on CUDA (default :data:`DEFAULT_GPUS_PER_RUN`).
        max_retries: retries of a task whose worker dies.
        init_kwargs: more ``ray.init`` arguments for a local instance (``num_cpus``,
            ``_temp_dir``, ``object_store_memory``, ...).
    """

    name = "ray"

    def __init__(
        self,
        *,
        address: str | None = None,
        jobs: int | None = None,
        gpus_per_run: float | None = None,
        max_retries: int = MAX_RETRIES,
        **init_kwargs,
    ) -> None:
        if jobs is not None and (not isinstance(jobs, int) or jobs < 1):
            raise ValueError(f"jobs must be an integer >= 1 or None, got {jobs!r}.")
        gpus = DEFAULT_GPUS_PER_RUN if gpus_per_run is None else gpus_per_run
        if not 0 < gpus <= 1:
            raise ValueError(f"gpus_per_run must be in (0, 1], got {gpus_per_run!r}.")
        self._ray = ray = _import_ray()
        self._started = not ray.is_initialized()
        if self._started:
            if address is None:
                init_kwargs.setdefault("include_dashboard", False)
            ray.init(address=address or "local", **init_kwargs)
        self._jobs, self.gpus_per_run = jobs, gpus
        # the workers import this package from the checkout (same path on every node)
        self._task = ray.remote(_execute_in_worker)
        self._options = dict(
            num_cpus=1,
            max_retries=max_retries,
            retry_exceptions=False,
            runtime_env={"env_vars": {"PYTHONPATH": _ROOT}},
        )
        self._inflight: set = set()

    @property
    def slots(self) -> int:
        if self._jobs is not None:
            return self._jobs
        return max(1, int(self._ray.cluster_resources().get("CPU", 1)))

    def submit(self, work: Work, *, cuda: bool = False):
        options = {**self._options, "name": work.label}
        if cuda:
            options["num_gpus"] = self.gpus_per_run
        ref = self._task.options(**options).remote(work)
        self._inflight.add(ref)
        return ref

    def wait_one(self, handles: Collection) -> tuple[object, WorkResult]:
        (ref,), _ = self._ray.wait(list(handles), num_returns=1)
        self._inflight.discard(ref)
        try:
            return ref, self._ray.get(ref)
        except (
            Exception
        ) as err:  # the task crashed for good (retries spent) or was cancelled
            first = next(iter(str(err).splitlines()), "")
            reason = f"ray task failed: {type(err).__name__}: {first}".rstrip(": ")
            return ref, WorkResult("?", ok=False, message=reason)

    def terminate_all(self) -> None:
        for ref in list(self._inflight):
            self._ray.cancel(ref, force=True)

    def close(self) -> None:
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()
