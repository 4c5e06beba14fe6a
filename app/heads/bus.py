"""The bus thread of a :class:`~app.heads.safety.SafeHead`: the only caller of the driver.

The callers hand their requests to it (an operator's first, then the engine's command, then a
read) and wait a bounded time; between requests it runs the watchdog, the keepalive of a
hardware bus watchdog, the refresh of a velocity's position goal, and the reconnection of a
faulted driver with backoff. Each driver call is retried with exponential backoff
(:meth:`BusThread._call`); a call that still fails puts the head in the fault state.
The rules themselves (what is sent) are :class:`~app.heads.safety.SafeHead`'s.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable
from typing import Any

from .base import HeadFault

__all__ = ["BusThread"]


class _Failed(Exception):
    """Internal: a driver operation failed after its retries (already handled)."""


class _Job:
    """One request to the bus thread; :attr:`done` is set once it ran or was dropped."""

    __slots__ = ("fn", "t", "done", "result")

    def __init__(self, fn: Callable[[], Any]) -> None:
        self.fn = fn
        self.t = time.monotonic()
        self.done = threading.Event()
        self.result: Any = None


class BusThread:
    """The request queue and the loop of the bus thread, as a part of SafeHead (which
    provides the state and the rules it calls: ``_enter_fault``, ``_fresh_state``,
    ``_resend_velocity``, ``_halt``, ``_reconnect_driver``, ``_recovered``, ``_set``)."""

    def _start_bus(self) -> None:
        # requests to the bus thread: operator's first, then the engine's command, then a read
        self._q = threading.Condition(threading.Lock())
        self._control: collections.deque[_Job] = collections.deque()
        self._pending_cmd: _Job | None = None
        self._pending_read: _Job | None = None
        self._busy = False
        self._flushers = 0
        self._thread = threading.Thread(target=self._bus_loop, name="safehead-bus", daemon=True)
        self._thread.start()

    # --- hand-over to the bus thread --------------------------------------------------------
    def _submit_control(self, fn: Callable[[], Any]) -> _Job:
        job = _Job(fn)
        with self._q:
            if self._closed or self._stopping:
                job.done.set()
                return job
            if fn == self._close_now:
                self._stopping = True
            self._control.append(job)
            self._q.notify_all()
        return job

    def _await(self, job: _Job) -> None:
        """Wait for a job of the engine at most :attr:`wait_s` (wall-clock)."""
        t = time.monotonic()
        job.done.wait(self.wait_s)
        self.max_wait_s = max(self.max_wait_s, time.monotonic() - t)

    def flush(self, timeout: float = 1.0) -> bool:
        """Wait until every request made so far has been run (for tests and tools).

        Returns
        -------
        bool
            False if the bus thread was still busy after ``timeout`` seconds.
        """
        end = time.monotonic() + timeout
        with self._q:
            self._flushers += 1
            try:
                while self._busy or self._control or self._pending_cmd or self._pending_read:
                    left = end - time.monotonic()
                    if left <= 0.0 or self._closed:
                        return False
                    self._q.wait(min(left, self._poll_s))
            finally:
                self._flushers -= 1
        return True

    # --- driver calls -----------------------------------------------------------------------
    def _call(self, fn: Any, *args: Any, retries: int | None = None) -> Any:
        """Call a driver operation with bounded retries; on failure enter the fault state."""
        n = self.retries if retries is None else retries
        err: BaseException | None = None
        for attempt in range(n + 1):
            try:
                out = fn(*args)
                self._last_io_t = self._clock()
                return out
            except Exception as e:  # noqa: BLE001 - every driver failure is handled here
                err = e
                self._last_error = _describe(e)
                if isinstance(e, HeadFault) and not e.retryable:
                    break
                if attempt < n:
                    self.counters["retries"] += 1
                    time.sleep(self.backoff_s * (2**attempt))
        self._enter_fault(_describe(err))
        raise _Failed

    # --- the loop: requests, watchdog, keepalive, reconnection ------------------------------
    def _bus_loop(self) -> None:
        while not self._closed:
            job = self._next_job()
            if job is not None:
                self._run(job)
            try:
                if not self._closed:
                    self._tick()
            except Exception as e:  # noqa: BLE001 - the bus thread must never die
                self._last_error = f"bus thread: {e!r}"
            self._busy = False
            if self._flushers:  # the lock only when someone waits for it: callers need it
                with self._q:
                    self._q.notify_all()

    def _next_job(self) -> _Job | None:
        """The next request (operator's, then command, then read), waiting a poll period."""
        with self._q:
            job = self._take()
            if job is None and not self._closed:
                self._q.wait(self._poll_s)
                job = self._take()
            self._busy = job is not None
            return job

    def _take(self) -> _Job | None:
        if self._control:
            return self._control.popleft()
        job, self._pending_cmd = self._pending_cmd, None
        if job is not None:
            if time.monotonic() - job.t <= self.deadline_s:
                return job
            self.counters["expired"] += 1  # too late to be this frame's command
            job.done.set()
        job, self._pending_read = self._pending_read, None
        return job

    def _run(self, job: _Job) -> None:
        try:
            job.result = job.fn()
        except _Failed:
            pass
        except Exception as e:  # noqa: BLE001 - nothing may escape into the engine
            self._enter_fault(f"internal error: {e!r}")
        finally:
            job.done.set()

    def _tick(self) -> None:
        now = self._clock()
        if self._fault is not None:
            if now >= self._next_reconnect:
                self._try_reconnect()
            return
        if self.keepalive_s is not None and now - self._last_io_t > self.keepalive_s:
            try:  # keep the link (and a hardware bus watchdog) alive while idle
                self._fresh_state(0.0)
            except _Failed:
                return
        if self._mode == "stopped":
            return
        idle = now - self._last_cmd_t
        if (
            self._mode == "velocity"
            and idle <= self.watchdog_s
            and self.refresh_s is not None
            and now - self._last_sent_t > self.refresh_s
        ):
            try:  # between the engine's frames: the goal a short horizon ahead moves on
                self._resend_velocity(now)
            except _Failed:
                return
        if idle > self.watchdog_s:
            self.counters["watchdog_stops"] += 1
            try:
                self._halt(
                    "watchdog",
                    f"watchdog: no command for {idle:.3f} s (limit {self.watchdog_s} s); "
                    "head stopped",
                )
            except _Failed:
                pass

    def _try_reconnect(self) -> None:
        try:
            self._reconnect_driver()
        except Exception as e:  # noqa: BLE001
            self._last_error = _describe(e)
            self._reconnect_wait = min(self._reconnect_wait * 2.0, self.reconnect_s[1])
            self._next_reconnect = self._clock() + self._reconnect_wait
            self._set("fault", f"fault, head stopped: {self._fault}; reconnecting")
            return
        self.counters["reconnects"] += 1
        self._recovered("reconnected")


def _describe(e: BaseException | None) -> str:
    if e is None:
        return "unknown error"
    text = str(e) or e.__class__.__name__
    return text if isinstance(e, HeadFault) else f"{e.__class__.__name__}: {text}"
