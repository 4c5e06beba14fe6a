"""The closed loop of a simulated head in its own process, with the :class:`Runner` API.

Why a process: a console serves browsers from the same Python process as the engine. The
engine thread and the servers' threads (viser, the HTTP API, the console's drawing) then
share one interpreter lock, and every request served is time the engine waits: with three
browsers the engine's full-speed rate fell to ~0.63 of its rate alone even with the
browsers at low priority (``otelo bench --console``, session 2). In a process of its own
the engine shares nothing but the CPU.

The child is one thread: it takes the parent's commands between frames, in order, and
sends every frame's :class:`~tracker.runner.Snapshot` and every command's reply on one
pipe, in order. Hence what the parent reads is exactly the threaded runner's semantics:
when a command's reply arrives, every frame processed before the command has been
delivered to the listeners, and none after it. :meth:`ProcessRunner.locked` holds the
child between frames (the threaded runner's lock), so several commands apply to the same
frame boundary.

Decisions: the child is started with ``spawn`` (a fresh interpreter: forking a process
that runs servers' threads is unsafe); every frame is sent (about 90 KB pickled for a
160x120 pair with its result and ground truth: ~0.1 ms per frame each side), so listeners
such as a recorder see every frame; the mirror of the tracker's state (``frame_count``,
``attending``, ``params``) is updated from every message.
"""

from __future__ import annotations

import multiprocessing as mp
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from .params import Params
from .runner import Runner, Snapshot
from .types import HeadCommand

__all__ = ["ProcessRunner", "EngineProcessError"]

_START_TIMEOUT_S = 60.0  # a cold start compiles the numba kernels
_CALL_TIMEOUT_S = 30.0


class EngineProcessError(RuntimeError):
    """The engine process is gone or did not answer."""


@dataclass(frozen=True)
class _Spec:
    scenario: str
    fps: float
    seed: int
    params: Params
    realtime: bool


@dataclass(frozen=True)
class SourceInfo:
    """What the parent may read of the child's simulator."""

    fps: float
    baseline: float
    width: int
    height: int


# --- the child -----------------------------------------------------------------------------
def _state(runner: Runner, paused: bool) -> dict[str, Any]:
    return {
        "frames_done": runner.frames_done,
        "frame_count": runner.tracker.frame_count,
        "attending": runner.tracker.attending,
        "paused": paused,
    }


def _child(conn: Any, spec: _Spec) -> None:  # pragma: no cover - runs in the child
    from .sim import Simulator

    sim = Simulator(spec.scenario, fps=spec.fps, seed=spec.seed)
    runner = Runner(sim, params=spec.params, realtime=False, max_frames=None)
    info = SourceInfo(float(sim.fps), float(sim.baseline), sim.width, sim.height)
    conn.send(("hello", info, _state(runner, True)))
    started = False
    paused = True
    hold = False
    steps = 0
    t0_wall: float | None = None
    t0_frame = 0
    while True:
        # 1. wait for a command, or until the next frame is due
        if hold or not started or (paused and steps == 0):
            timeout: float | None = None
        elif spec.realtime and not paused:
            now = time.perf_counter()
            if t0_wall is None:
                t0_wall, t0_frame = now, runner.frames_done
            due = t0_wall + (runner.frames_done - t0_frame) / sim.fps
            if now - due > 1.0:  # fell far behind: do not try to catch up
                t0_wall = None
                due = now
            timeout = max(0.0, due - now)
        else:
            timeout = 0.0
        if conn.poll(timeout):
            try:
                msg = conn.recv()
            except EOFError:
                break
            call_id, name, args = msg
            value: Any = None
            ok = True
            try:
                if name == "start":
                    started, paused, t0_wall = True, bool(args[0]), None
                elif name == "pause":
                    paused = True
                elif name == "resume":
                    paused, t0_wall = False, None
                elif name == "step":
                    steps += int(args[0])
                elif name == "step_now":
                    value = runner.step_once()
                    conn.send(("snap", value, _state(runner, paused)))
                elif name == "reset":
                    runner.reset()
                    t0_wall = None
                elif name == "set_params":
                    runner.set_params(args[0])
                elif name == "attend":
                    runner.tracker.attend(args[0])
                elif name == "force_static_search":
                    runner.tracker.force_static_search()
                elif name == "tracker_reset":
                    runner.tracker.reset()
                elif name == "metrics_report":
                    value = runner.metrics.report(**args[0])
                elif name == "hold":
                    hold = True
                elif name == "release":
                    hold = False
                elif name == "stop":
                    try:
                        sim.command(HeadCommand("stop"))
                    except Exception:  # noqa: BLE001 - stopping must not fail
                        pass
                    conn.send(("reply", call_id, True, None, _state(runner, paused)))
                    break
                else:
                    raise ValueError(f"unknown command {name!r}")
            except Exception as exc:  # noqa: BLE001 - the parent re-raises it
                ok, value = False, exc
            conn.send(("reply", call_id, ok, value, _state(runner, paused)))
            continue
        # 2. one frame
        if paused:
            steps -= 1
        snap = runner.step_once()
        conn.send(("snap", snap, _state(runner, paused)))
    conn.close()


# --- the parent ----------------------------------------------------------------------------
class _TrackerMirror:
    """The parent's view of the child's tracker: state mirrored, actions sent."""

    def __init__(self, owner: ProcessRunner, params: Params) -> None:
        self._owner = owner
        self._params = params
        self.frame_count = 1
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

    def reset(self) -> None:
        self._owner._call("tracker_reset")


class _MetricsProxy:
    def __init__(self, owner: ProcessRunner) -> None:
        self._owner = owner

    def report(self, **kwargs: Any) -> dict[str, Any]:
        """:meth:`tracker.metric.RunMetrics.report` of the child's metrics."""
        return self._owner._call("metrics_report", kwargs)


class ProcessRunner:
    """A simulated scenario's closed loop in a child process (:class:`Runner`'s API).

    Parameters
    ----------
    scenario : str
        Simulator scenario (``A``-``D``).
    fps : float
        The simulated cameras' frame rate.
    seed : int
        Simulator seed.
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
        self, scenario: str, *, fps: float, seed: int, params: Params, realtime: bool
    ) -> None:
        self.realtime = realtime
        self.max_frames = None
        self.finished = False
        self.tracker = _TrackerMirror(self, params)
        self.metrics = _MetricsProxy(self)
        self.frames_done = 0
        self._paused = False
        self._latest: Snapshot | None = None
        self._listeners: list[Callable[[Snapshot], None]] = []
        self._op_lock = threading.RLock()  # one command at a time; held by locked()
        self._send_lock = threading.Lock()
        self._replies: dict[int, list[Any]] = {}
        self._reply_cond = threading.Condition()
        self._next_id = 0
        self._dead: str | None = None
        ctx = mp.get_context("spawn")
        self._conn, child_conn = ctx.Pipe(duplex=True)
        self._proc = ctx.Process(
            target=_child,
            args=(child_conn, _Spec(scenario, float(fps), int(seed), params, realtime)),
            name=f"otelo-engine-{scenario}",
            daemon=True,
        )
        self._proc.start()
        child_conn.close()
        if not self._conn.poll(_START_TIMEOUT_S):
            self._proc.kill()
            raise EngineProcessError(f"the engine process did not start in {_START_TIMEOUT_S} s")
        kind, info, state = self._conn.recv()
        assert kind == "hello"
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
                msg = self._conn.recv()
            except (EOFError, OSError):
                break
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
        self._dead = self._dead or "the engine process ended"
        with self._reply_cond:
            self._reply_cond.notify_all()

    def _call(self, name: str, *args: Any) -> Any:
        with self._op_lock:
            if self._dead is not None:
                raise EngineProcessError(self._dead)
            with self._send_lock:
                self._next_id += 1
                call_id = self._next_id
                self._conn.send((call_id, name, args))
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
        if self._dead is None and self._proc.is_alive():
            try:
                self._call("stop")
            except EngineProcessError:
                pass
        self._dead = self._dead or "the engine process was stopped"
        self._proc.join(timeout)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(timeout)
        self._conn.close()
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

    def latest(self) -> Snapshot | None:
        return self._latest

    def add_listener(self, fn: Callable[[Snapshot], None]) -> None:
        self._listeners.append(fn)

    def remove_listener(self, fn: Callable[[Snapshot], None]) -> None:
        if fn in self._listeners:
            self._listeners.remove(fn)

    @property
    def pid(self) -> int | None:
        """The child's process id."""
        return self._proc.pid
