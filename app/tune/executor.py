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
from collections.abc import Callable
from typing import Any, Protocol

__all__ = ["Executor", "SerialExecutor", "DaskExecutor", "make_executor"]

Task = tuple[Any, ...]


class Executor(Protocol):
    """Runs ``fn(*task)`` for every task; the results in the order of the tasks."""

    workers: int

    def map(self, fn: Callable[..., Any], tasks: list[Task]) -> list[Any]: ...

    def warm_up(self, fn: Callable[[], Any]) -> None: ...

    def close(self) -> None: ...


class SerialExecutor:
    """Every task in this process, one after the other."""

    workers = 1

    def map(self, fn: Callable[..., Any], tasks: list[Task]) -> list[Any]:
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

    def map(self, fn: Callable[..., Any], tasks: list[Task]) -> list[Any]:
        futures = [self.client.submit(fn, *t, pure=False) for t in tasks]
        return self.client.gather(futures)

    def warm_up(self, fn: Callable[[], Any]) -> None:
        """``fn()`` once on every worker."""
        self.client.run(fn)

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_executor(workers: int | None, scheduler: str | None) -> Executor:
    """Serial for one local worker, Dask otherwise (or whenever a scheduler is named)."""
    if scheduler is None and workers == 1:
        return SerialExecutor()
    return DaskExecutor(workers, scheduler)
