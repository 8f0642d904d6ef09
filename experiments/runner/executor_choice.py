"""Which executor ``--executor`` names: :data:`EXECUTORS` and :func:`make_executor`.

The one module that knows both executors, so that neither imports the other
(:mod:`.executors` holds the interface and the local executor, :mod:`.ray_executor` the Ray
one, which imports ``ray`` only when it is built).

Examples:
    >>> with make_executor("local", jobs=1) as ex:
    ...     ex.slots
    1
"""

from __future__ import annotations

from .executors import Executor, LocalExecutor
from .ray_executor import RayExecutor

EXECUTORS = ("local", "ray")


def make_executor(
    name: str,
    *,
    jobs: int | None = None,
    ray_address: str | None = None,
    gpus_per_run: float | None = None,
) -> Executor:
    """The executor ``--executor name`` asks for (``jobs``: the local executor's slots, 2 by
    default; Ray's default is the cluster's CPUs)."""
    if name == "local":
        return LocalExecutor(jobs=2 if jobs is None else jobs)
    if name == "ray":
        return RayExecutor(address=ray_address, jobs=jobs, gpus_per_run=gpus_per_run)
    raise ValueError(f"executor must be one of {EXECUTORS}, got {name!r}.")
