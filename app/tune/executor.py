"""Where a study's recordings are re-run: in this process, or on a ``dask.distributed`` cluster.

A :class:`DaskExecutor` without an address starts a ``LocalCluster`` of one single-threaded
worker *process* per core (the tracker holds the GIL for much of a frame: threads would not
run trials side by side), bound to 127.0.0.1, without a dashboard. With an address
(``tcp://HOST:8786``) it joins a running scheduler: ``dask scheduler`` on one machine,
``dask worker tcp://HOST:8786 --nthreads 1 --nworkers N`` on each of the others, or a SLURM
allocation by ``dask-jobqueue`` (README). Workers read the recordings from the paths given:
those must be on a file system every worker shares.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any, Protocol

__all__ = ["Executor", "SerialExecutor", "DaskExecutor", "make_executor"]

Task = tuple[Any, ...]

_UNKNOWN_COST = 1.0
"""Cost of a task whose key has not run yet (seconds: any positive value keeps the order)."""


class Executor(Protocol):
    """Runs ``fn(*task)`` for every task; the results in the order of the tasks.

    ``keys`` (optional, one per task) names what a task's cost depends on (a recording):
    an executor may start the costliest first.
    """

    workers: int

    def map(
        self, fn: Callable[..., Any], tasks: list[Task], keys: list[str] | None = None
    ) -> list[Any]: ...

    def warm_up(self, fn: Callable[[], Any]) -> None: ...

    def close(self) -> None: ...


class SerialExecutor:
    """Every task in this process, one after the other."""

    workers = 1

    def map(
        self, fn: Callable[..., Any], tasks: list[Task], keys: list[str] | None = None
    ) -> list[Any]:
        return [fn(*t) for t in tasks]

    def warm_up(self, fn: Callable[[], Any]) -> None:
        """``fn()`` here (what every worker does once before it is timed)."""
        fn()

    def close(self) -> None:
        """Nothing to release."""


class DaskExecutor:
    """Tasks on a ``dask.distributed`` cluster (module docstring).

    Parameters
    ----------
    workers : int, optional
        Worker processes of the local cluster (default: the machine's cores).
    scheduler : str, optional
        Address of a running scheduler; then ``workers`` is what it reports.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None) -> None:
        from dask.distributed import Client, LocalCluster

        self._cluster = None
        self._cost: dict[str, float] = {}
        if scheduler:
            self.client = Client(scheduler)
        else:
            n = workers or os.cpu_count() or 1
            self._cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            )
            self.client = Client(self._cluster)
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))

    def map(
        self, fn: Callable[..., Any], tasks: list[Task], keys: list[str] | None = None
    ) -> list[Any]:
        """The tasks on the cluster, the costliest first (longest processing time first:
        each key's last measured seconds; a worker takes the next task when it is free), so
        that a batch does not end with one worker running two long tasks while the other
        waits. Only the order depends on the clock, never a result."""
        keys = keys if keys is not None else [str(i) for i in range(len(tasks))]
        order = sorted(range(len(tasks)), key=lambda i: -self._cost.get(keys[i], _UNKNOWN_COST))
        futures: dict[int, Any] = {}
        for rank, i in enumerate(order):
            futures[i] = self.client.submit(
                _timed, fn, *tasks[i], pure=False, priority=len(order) - rank
            )
        timed = self.client.gather([futures[i] for i in range(len(tasks))])
        for key, (_, seconds) in zip(keys, timed, strict=True):
            self._cost[key] = seconds
        return [result for result, _ in timed]

    def warm_up(self, fn: Callable[[], Any]) -> None:
        """``fn()`` once on every worker."""
        self.client.run(fn)

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def _timed(fn: Callable[..., Any], *args: Any) -> tuple[Any, float]:
    """``fn(*args)`` and the seconds it took (for the order of later tasks only)."""
    t0 = time.perf_counter()
    return fn(*args), time.perf_counter() - t0


def make_executor(workers: int | None, scheduler: str | None) -> Executor:
    """Serial for one local worker, Dask otherwise (or whenever a scheduler is named)."""
    if scheduler is None and workers == 1:
        return SerialExecutor()
    return DaskExecutor(workers, scheduler)
