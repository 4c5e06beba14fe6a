"""Where a study's recordings are re-run: in this process, in local worker processes, or on a
``dask.distributed`` cluster.

On one machine (``--workers K``, no scheduler) a :class:`ProcessExecutor` runs the tasks on
K spawned single-threaded processes (``concurrent.futures``). A Dask ``LocalCluster`` does the
same job slower on a small machine: on this 2-core machine the same 8 trial tasks took 27.5 s
on two plain processes and 33.4-34.8 s on a two-worker ``LocalCluster`` (one plain process:
44.8-49.5 s; the scheduler, two nannies and two worker event loops share the two cores with
the trials, and a Dask worker runs its task beside its event loop's thread).
:class:`DaskExecutor` is for clusters: with an address (``tcp://HOST:8786``) it joins a running
scheduler (``dask scheduler`` on one machine, ``dask worker tcp://HOST:8786 --nthreads 1
--nworkers N`` on each of the others, or a SLURM allocation by ``dask-jobqueue``, README);
``--scheduler local`` starts a ``LocalCluster`` of one single-threaded worker *process* per
core (the tracker holds the GIL for much of a frame: threads would not run trials side by
side), bound to 127.0.0.1, without a dashboard. Workers read the recordings from the paths
given: those must be on a file system every worker shares.

Every parallel executor starts the costliest tasks first (longest processing time first, on
each key's last measured seconds) so that a batch does not end with one worker running two
long tasks while the others wait. Only the order depends on the clock, never a result.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Protocol

__all__ = ["Executor", "SerialExecutor", "ProcessExecutor", "DaskExecutor", "make_executor"]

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

    def cancel(self) -> None: ...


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

    def cancel(self) -> None:
        """Nothing runs elsewhere: a study stops after its current task."""


class ProcessExecutor:
    """Tasks on ``workers`` spawned local processes, the costliest first (module docstring).

    :meth:`warm_up` starts every process and runs ``fn()`` in each before it takes a task
    (its initializer, which waits at a barrier until all have run it), so that what is timed
    after it is the trials alone.
    """

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1; got {workers}")
        self.workers = workers
        self._cost: dict[str, float] = {}
        self._pool: ProcessPoolExecutor | None = None

    def _start(self, fn: Callable[[], Any] | None) -> ProcessPoolExecutor:
        if self._pool is None:
            ctx = multiprocessing.get_context("spawn")
            barrier = ctx.Barrier(self.workers)
            pool = ProcessPoolExecutor(
                self.workers, mp_context=ctx, initializer=_ready, initargs=(fn, barrier)
            )
            try:
                # one task per process: none is idle before all have started (and passed
                # the barrier), so every process is spawned
                for f in [pool.submit(_nothing) for _ in range(self.workers)]:
                    f.result()
            except BaseException:
                _terminate(pool)
                raise
            self._pool = pool
        return self._pool

    def map(
        self, fn: Callable[..., Any], tasks: list[Task], keys: list[str] | None = None
    ) -> list[Any]:
        """The tasks on the processes, the costliest first; the results in task order."""
        pool = self._start(None)
        keys = keys if keys is not None else [str(i) for i in range(len(tasks))]
        futures = {
            i: pool.submit(_timed, fn, *tasks[i]) for i in _costliest_first(keys, self._cost)
        }
        timed = [futures[i].result() for i in range(len(tasks))]
        return _results(keys, timed, self._cost)

    def warm_up(self, fn: Callable[[], Any]) -> None:
        """Start the processes, each running ``fn()`` first (the class docstring)."""
        if self._pool is not None:
            raise RuntimeError("warm_up must come before the first map")
        self._start(fn)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def cancel(self) -> None:
        """Stop now: queued tasks are dropped and running ones killed (a waiting
        :meth:`map` raises)."""
        pool, self._pool = self._pool, None
        if pool is not None:
            _terminate(pool)


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Drop a pool's queued tasks and kill its processes."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        p.terminate()


_START_TIMEOUT_S = 300.0
"""How long a worker waits at the start barrier for the others (their imports and
warm-up) before giving up: a process that never starts must not hang the rest."""


def _ready(fn: Callable[[], Any] | None, barrier: Any) -> None:
    """A worker process's start: ``fn()``, then wait for every other one."""
    if fn is not None:
        fn()
    barrier.wait(_START_TIMEOUT_S)


def _nothing() -> None:
    """A task that only makes its process start."""


def _costliest_first(keys: list[str], cost: dict[str, float]) -> list[int]:
    """Task indices in order of each key's last measured seconds, longest first (stable)."""
    return sorted(range(len(keys)), key=lambda i: -cost.get(keys[i], _UNKNOWN_COST))


def _results(keys: list[str], timed: list[tuple[Any, float]], cost: dict[str, float]) -> list[Any]:
    """The results of ``(result, seconds)`` pairs, each key's seconds kept in ``cost``."""
    for key, (_, seconds) in zip(keys, timed, strict=True):
        cost[key] = seconds
    return [result for result, _ in timed]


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
        """The tasks on the cluster, the costliest first (module docstring)."""
        keys = keys if keys is not None else [str(i) for i in range(len(tasks))]
        order = _costliest_first(keys, self._cost)
        futures: dict[int, Any] = {}
        for rank, i in enumerate(order):
            futures[i] = self.client.submit(
                _timed, fn, *tasks[i], pure=False, priority=len(order) - rank
            )
        timed = self.client.gather([futures[i] for i in range(len(tasks))])
        return _results(keys, timed, self._cost)

    def warm_up(self, fn: Callable[[], Any]) -> None:
        """``fn()`` once on every worker."""
        self.client.run(fn)

    def cancel(self) -> None:
        """Cancel every task of the cluster this client submitted."""
        self.client.cancel(list(self.client.futures.values()), force=True)

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def _timed(fn: Callable[..., Any], *args: Any) -> tuple[Any, float]:
    """``fn(*args)`` and the seconds it took (for the order of later tasks only)."""
    t0 = time.perf_counter()
    return fn(*args), time.perf_counter() - t0


def make_executor(workers: int | None, scheduler: str | None) -> Executor:
    """Serial for one local worker, local processes for more; Dask whenever a scheduler is
    named (``"local"``: a ``LocalCluster`` of ``workers`` processes)."""
    if scheduler == "local":
        return DaskExecutor(workers, None)
    if scheduler is not None:
        return DaskExecutor(workers, scheduler)
    n = workers or os.cpu_count() or 1
    return SerialExecutor() if n == 1 else ProcessExecutor(n)
