"""A source's closed loop in its own process, with the runner's API (:class:`ProcessRunner`).

Why a process: a console serves browsers from the same Python process as the engine. The
engine thread and the servers' threads (viser, the HTTP API, the console's drawing) then
share one interpreter lock, and every request served is time the engine waits: with three
browsers the engine's full-speed rate fell to ~0.63 of its rate alone even with the
browsers at low priority (``otelo bench --console``, session 2). In a process of its own
the engine shares nothing but the CPU.

The child is one thread: between frames it takes the parent's commands, in order, and it
writes every frame's :class:`~app.loop.thread.Snapshot` and every command's reply on one
socket, in order. Hence what the parent reads has the threaded runner's semantics: when a
command's reply arrives, every frame processed before the command has been delivered to
the listeners, and none after it. :meth:`ProcessRunner.locked` holds the
child between frames (the threaded runner's lock), so several commands apply to the same
frame boundary.

Decisions:

- The child is a fresh interpreter (``python -m app.loop.child FD``, a socket pair
  between them): forking a process that runs servers' threads is unsafe, and
  multiprocessing's ``spawn`` would re-run the parent's main script.
- It runs in a session of its own: where the kernel groups processes by session for
  scheduling (autogroup, the Linux default), it then has its own share of the CPU instead
  of splitting one with the console's threads. It ends when its socket closes (the parent
  ended, however).
- Every frame is sent (about 50 KB pickled for a 160x120 pair with its result: ~0.1 ms a
  frame each side), so listeners such as a recorder see every frame. The simulator's
  ground truth goes with its label images compressed (:class:`app.recordings.truth.
  PackedLabels`, about 0.3 KB for the 38 KB of a 160 x 120 pair), so that a recording of the
  console keeps it; the metrics that need the images are computed in the child. Until
  2026-12-25 the label images were left out.
- The engine's thread writes what the socket takes and never waits for the parent unless
  64 MB are pending; the parent reads in large chunks.
- The mirror of the tracker's state (``frame_count``, ``attending``, ``params``) is
  updated from every message.
- The source is made in the child by a picklable factory (:class:`app.loop.child.Spec`):
  a scenario name stands for ``functools.partial(Simulator, scenario, fps=, seed=)``.

Layout: this module is the parent's side; :mod:`app.loop.child` the child's loop,
:mod:`app.loop.channel` the socket between them.
"""

from __future__ import annotations

import functools
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tracker.params import Params

from .channel import Channel
from .child import SourceInfo, Spec
from .thread import Observed, Snapshot, Source

__all__ = ["ProcessRunner", "EngineProcessError", "SourceInfo"]

_START_TIMEOUT_S = 60.0  # a cold start compiles the numba kernels
_CALL_TIMEOUT_S = 30.0


class EngineProcessError(RuntimeError):
    """The engine process is gone or did not answer."""


class _TrackerMirror:
    """The parent's view of the child's tracker: state mirrored, actions sent."""

    def __init__(self, owner: ProcessRunner, params: Params) -> None:
        self._owner = owner
        self._params = params
        self.frame_count = 0
        self.attending: int | None = None

    @property
    def params(self) -> Params:
        return self._params

    @params.setter
    def params(self, value: Params) -> None:
        self._owner.set_params(value)

    def attend(self, target_id: int | None) -> None:
        self._owner._call("attend", target_id)

    def force_static_search(self) -> None:
        self._owner._call("force_static_search")

    def go_home(self) -> None:
        self._owner._call("go_home")

    def reset(self) -> None:
        self._owner._call("tracker_reset")


class _MetricsProxy:
    def __init__(self, owner: ProcessRunner) -> None:
        self._owner = owner

    def report(self, **kwargs: Any) -> dict[str, Any]:
        """:meth:`tracker.metric.RunMetrics.report` of the child's metrics."""
        return self._owner._call("metrics_report", kwargs)


class ProcessRunner(Observed):
    """A source's closed loop in a child process (the :class:`app.loop.Runner` protocol).

    Parameters
    ----------
    source : str or callable
        A simulator scenario (``A``-``E``), or a picklable factory of the source, called
        in the child (e.g. ``functools.partial(Simulator, "B", fps=25.0)``).
    fps : float
        The simulated cameras' frame rate (a scenario only).
    seed : int
        Simulator seed (a scenario only).
    params : Params
        The tracker's parameters.
    realtime : bool
        Pace frames at ``fps`` (live); False: as fast as possible.

    The child starts at once and waits; :meth:`start` lets it run. Attributes as the
    threaded runner: ``tracker`` (mirror: ``params``, ``frame_count``, ``attending``,
    ``attend``, ``force_static_search``, ``reset``), ``metrics.report(...)``, ``source``
    (:class:`SourceInfo`), ``frames_done``, ``paused``, :meth:`latest`, listeners.
    """

    def __init__(
        self,
        source: str | Callable[[], Source],
        *,
        fps: float = 25.0,
        seed: int = 1,
        params: Params,
        realtime: bool,
    ) -> None:
        factory = _simulator(source, fps, seed) if isinstance(source, str) else source
        self.tracker = _TrackerMirror(self, params)
        self.metrics = _MetricsProxy(self)
        self.frames_done = 0
        self._paused = False
        self._latest: Snapshot | None = None
        self._listeners: list[Callable[[Snapshot], None]] = []
        self._op_lock = threading.RLock()  # one command (send, then reply) at a time
        self._replies: dict[int, list[Any]] = {}
        self._reply_cond = threading.Condition()
        self._next_id = 0
        self._dead: str | None = None
        ours, theirs = socket.socketpair()
        for sk in (ours, theirs):
            sk.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4 << 20)
            sk.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self._ch = Channel(ours, nonblocking=False)
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "app.loop.child", str(theirs.fileno())],
                pass_fds=(theirs.fileno(),),
                start_new_session=True,
                env={**os.environ, "PYTHONPATH": _pythonpath()},
            )
        finally:
            theirs.close()
        try:
            self._ch.send_now(Spec(factory, params, realtime))
            kind, info, state = self._ch.recv_one(_START_TIMEOUT_S)
        except (EOFError, OSError) as exc:
            self._proc.kill()
            ours.close()
            raise EngineProcessError(f"the engine process did not start: {exc}") from None
        self.source: SourceInfo = info
        self._apply_state(state)
        self._reader = threading.Thread(target=self._read, name="otelo-engine-reader", daemon=True)
        self._reader.start()

    # --- messages ------------------------------------------------------------------------------
    def _apply_state(self, state: dict[str, Any]) -> None:
        self.frames_done = state["frames_done"]
        self.tracker.frame_count = state["frame_count"]
        self.tracker.attending = state["attending"]

    def _read(self) -> None:
        while True:
            try:
                if not self._ch.read_some():
                    break
            except OSError:
                break
            for msg in self._ch.messages():
                self._dispatch(msg)
        self._dead = self._dead or "the engine process ended"
        with self._reply_cond:
            self._reply_cond.notify_all()

    def _dispatch(self, msg: tuple) -> None:
        if msg[0] == "snap":
            _, snap, state = msg
            self._latest = snap
            self._apply_state(state)
            for fn in list(self._listeners):
                fn(snap)
        else:
            _, call_id, ok, value, state = msg
            self._apply_state(state)
            with self._reply_cond:
                self._replies[call_id] = [ok, value]
                self._reply_cond.notify_all()

    def _call(self, name: str, *args: Any) -> Any:
        with self._op_lock:
            if self._dead is not None:
                raise EngineProcessError(self._dead)
            self._next_id += 1
            call_id = self._next_id
            try:
                self._ch.send_now((call_id, name, args))
            except OSError as exc:
                self._dead = f"the engine process is gone ({exc})"
                raise EngineProcessError(self._dead) from None
            end = time.monotonic() + _CALL_TIMEOUT_S
            with self._reply_cond:
                while call_id not in self._replies:
                    if self._dead is not None:
                        raise EngineProcessError(self._dead)
                    left = end - time.monotonic()
                    if left <= 0:
                        raise EngineProcessError(f"no reply to {name!r} in {_CALL_TIMEOUT_S} s")
                    self._reply_cond.wait(left)
                ok, value = self._replies.pop(call_id)
        if not ok:
            raise value
        return value

    # --- the Runner API ----------------------------------------------------------------------
    def start(self, *, paused: bool = False) -> None:
        self._paused = paused
        self._call("start", paused)

    def stop(self, timeout: float = 5.0) -> None:
        """End the child (the head is sent a stop command first)."""
        if self._dead is None and self._proc.poll() is None:
            try:
                self._call("stop")
            except EngineProcessError:
                pass
        self._dead = self._dead or "the engine process was stopped"
        try:
            self._proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(timeout)
        try:
            self._ch.sock.shutdown(socket.SHUT_RDWR)  # wakes the reader thread
        except OSError:
            pass
        self._ch.sock.close()
        self._reader.join(timeout)

    def pause(self) -> None:
        """Pause; when this returns, no frame comes any more (all earlier ones came)."""
        self._paused = True
        self._call("pause")

    def resume(self) -> None:
        self._paused = False
        self._call("resume")

    def request_step(self, n: int = 1) -> None:
        self._call("step", int(n))

    def step_once(self) -> Snapshot | None:
        """One frame now, synchronously (listeners called before this returns)."""
        return self._call("step_now")

    @property
    def paused(self) -> bool:
        return self._paused

    def reset(self) -> None:
        self._call("reset")
        self._latest = None

    @contextmanager
    def locked(self) -> Iterator[None]:
        """Hold the child between two frames (as the threaded runner's lock)."""
        with self._op_lock:
            self._call("hold")
            try:
                yield
            finally:
                if self._dead is None:
                    self._call("release")

    def set_params(self, params: Params) -> None:
        self._call("set_params", params)
        self.tracker._params = params

    @property
    def pid(self) -> int | None:
        """The child's process id."""
        return self._proc.pid


def _simulator(scenario: str, fps: float, seed: int) -> Callable[[], Source]:
    """The factory of a simulated scenario's source (picklable)."""
    from tracker.sim import Simulator

    return functools.partial(Simulator, scenario, fps=float(fps), seed=int(seed))


def _pythonpath() -> str:
    """This project's folder first, so that the child imports the same ``app`` and
    ``tracker``."""
    root = str(Path(__file__).resolve().parents[2])
    rest = os.environ.get("PYTHONPATH", "")
    return root + (os.pathsep + rest if rest else "")
