"""The closed loop of a simulated head in its own process, with the :class:`Runner` API.

Why a process: a console serves browsers from the same Python process as the engine. The
engine thread and the servers' threads (viser, the HTTP API, the console's drawing) then
share one interpreter lock, and every request served is time the engine waits: with three
browsers the engine's full-speed rate fell to ~0.63 of its rate alone even with the
browsers at low priority (``otelo bench --console``, session 2). In a process of its own
the engine shares nothing but the CPU.

The child is one thread: between frames it takes the parent's commands, in order, and it
writes every frame's :class:`~tracker.runner.Snapshot` and every command's reply on one
socket, in order. Hence what the parent reads has the threaded runner's semantics: when a
command's reply arrives, every frame processed before the command has been delivered to
the listeners, and none after it. :meth:`ProcessRunner.locked` holds the
child between frames (the threaded runner's lock), so several commands apply to the same
frame boundary.

Decisions:

- The child is a fresh interpreter (``python -m tracker.engine_process FD``, a socket pair
  between them): forking a process that runs servers' threads is unsafe, and
  multiprocessing's ``spawn`` would re-run the parent's main script.
- It runs in a session of its own: where the kernel groups processes by session for
  scheduling (autogroup, the Linux default), it then has its own share of the CPU instead
  of splitting one with the console's threads. It ends when its socket closes (the parent
  ended, however).
- Every frame is sent (about 50 KB pickled for a 160x120 pair with its result: ~0.1 ms a
  frame each side), so listeners such as a recorder see every frame. The simulator's
  ground truth goes without its label images (the metrics that need them are computed in
  the child: ``metrics.report``).
- The engine's thread writes what the socket takes and never waits for the parent unless
  64 MB are pending; the parent reads in large chunks.
- The mirror of the tracker's state (``frame_count``, ``attending``, ``params``) is
  updated from every message.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
import select
import socket
import struct
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .params import Params
from .runner import Observed, Runner, Snapshot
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
_LEN = struct.Struct("<I")


def _light(snap: Snapshot | None) -> Snapshot | None:
    """The snapshot without the ground truth's label images (40 KB of a 90 KB message)."""
    truth = getattr(getattr(snap, "frame", None), "truth", None)
    if truth is None or getattr(truth, "labels_dom", None) is None:
        return snap
    light = dataclasses.replace(truth, labels_dom=None, labels_nondom=None)
    return dataclasses.replace(snap, frame=dataclasses.replace(snap.frame, truth=light))


def _state(runner: Runner, paused: bool) -> dict[str, Any]:
    return {
        "frames_done": runner.frames_done,
        "frame_count": runner.tracker.frame_count,
        "attending": runner.tracker.attending,
        "paused": paused,
    }


class _Channel:
    """Length-prefixed pickles over a stream socket; the child's side never blocks to send.

    The engine writes what the socket takes and keeps the rest (written at the next frame
    or while it waits); only when ``limit`` bytes are pending does it wait for the parent
    (nothing is dropped). The parent reads in large chunks, so frames that piled up while
    its servers held its interpreter lock are taken in one go, not one wake-up each.
    """

    def __init__(self, sock: socket.socket, *, nonblocking: bool, limit: int = 64 << 20) -> None:
        self.sock = sock
        self._out = bytearray()
        self._in = bytearray()
        self._ready: deque[Any] = deque()
        self._limit = limit
        if nonblocking:
            sock.setblocking(False)

    # --- sending (child: non-blocking; parent: sendall) ----------------------------------------
    def put(self, item: Any) -> None:
        data = pickle.dumps(item, protocol=pickle.HIGHEST_PROTOCOL)
        self._out += _LEN.pack(len(data))
        self._out += data
        self.flush()
        while len(self._out) > self._limit:
            select.select([], [self.sock], [])
            self.flush()

    def flush(self) -> None:
        while self._out:
            try:
                n = self.sock.send(self._out)
            except (BlockingIOError, InterruptedError):
                return
            del self._out[:n]

    @property
    def pending(self) -> bool:
        return bool(self._out)

    def send_now(self, item: Any) -> None:
        data = pickle.dumps(item, protocol=pickle.HIGHEST_PROTOCOL)
        self.sock.sendall(_LEN.pack(len(data)) + data)

    # --- receiving -----------------------------------------------------------------------------
    def read_some(self) -> bool:
        """Read what is there (blocking socket: wait for some); False at end of stream."""
        try:
            chunk = self.sock.recv(1 << 20)
        except (BlockingIOError, InterruptedError):
            return True
        if not chunk:
            return False
        self._in += chunk
        return True

    def _parse(self) -> None:
        pos = 0
        buf = self._in
        while len(buf) - pos >= 4:
            (n,) = _LEN.unpack_from(buf, pos)
            if len(buf) - pos - 4 < n:
                break
            self._ready.append(pickle.loads(buf[pos + 4 : pos + 4 + n]))  # a copy
            pos += 4 + n
        if pos:
            del buf[:pos]

    def messages(self) -> list[Any]:
        """The complete messages read so far, in order (taken out of the channel)."""
        self._parse()
        out = list(self._ready)
        self._ready.clear()
        return out

    def recv_one(self, timeout: float | None) -> Any:
        """The next message (blocking socket), or raise TimeoutError / EOFError."""
        self.sock.settimeout(timeout)
        try:
            while True:
                self._parse()
                if self._ready:
                    return self._ready.popleft()
                if not self.read_some():
                    raise EOFError("the other side closed")
        finally:
            self.sock.settimeout(None)


def _child(ch: _Channel, spec: _Spec) -> None:  # pragma: no cover - runs in the child
    from .sim import Simulator

    sim = Simulator(spec.scenario, fps=spec.fps, seed=spec.seed)
    runner = Runner(sim, params=spec.params, realtime=False, max_frames=None)
    info = SourceInfo(float(sim.fps), float(sim.baseline), sim.width, sim.height)
    ch.put(("hello", info, _state(runner, True)))
    inbox: list[Any] = []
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
        # take the commands that came; wait for one up to ``timeout`` (None: until one),
        # writing pending output meanwhile
        deadline = None if timeout is None else time.perf_counter() + timeout
        eof = False
        while not inbox:
            wait = None if deadline is None else max(0.0, deadline - time.perf_counter())
            r, w, _ = select.select([ch.sock], [ch.sock] if ch.pending else [], [], wait)
            if w:
                ch.flush()
            if r:
                if not ch.read_some():
                    eof = True
                    break
                inbox.extend(ch.messages())
            if deadline is not None and time.perf_counter() >= deadline:
                break
        if eof:
            break
        if inbox:
            msg = inbox.pop(0)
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
                    value = _light(runner.step_once())
                    ch.put(("snap", value, _state(runner, paused)))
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
                    ch.put(("reply", call_id, True, None, _state(runner, paused)))
                    break
                else:
                    raise ValueError(f"unknown command {name!r}")
            except Exception as exc:  # noqa: BLE001 - the parent re-raises it
                ok, value = False, exc
            ch.put(("reply", call_id, ok, value, _state(runner, paused)))
            continue
        # 2. one frame
        if paused:
            steps -= 1
        snap = runner.step_once()
        ch.put(("snap", _light(snap), _state(runner, paused)))
    ch.sock.setblocking(True)
    ch.flush()
    ch.sock.close()


# --- the parent ----------------------------------------------------------------------------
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

    def reset(self) -> None:
        self._owner._call("tracker_reset")


class _MetricsProxy:
    def __init__(self, owner: ProcessRunner) -> None:
        self._owner = owner

    def report(self, **kwargs: Any) -> dict[str, Any]:
        """:meth:`tracker.metric.RunMetrics.report` of the child's metrics."""
        return self._owner._call("metrics_report", kwargs)


class ProcessRunner(Observed):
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
        self._ch = _Channel(ours, nonblocking=False)
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "tracker.engine_process", str(theirs.fileno())],
                pass_fds=(theirs.fileno(),),
                start_new_session=True,
                env={**os.environ, "PYTHONPATH": _pythonpath()},
            )
        finally:
            theirs.close()
        try:
            self._ch.send_now(_Spec(scenario, float(fps), int(seed), params, realtime))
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


def _pythonpath() -> str:
    """This package's folder first, so that the child imports the same ``tracker``."""
    root = str(Path(__file__).resolve().parents[1])
    rest = os.environ.get("PYTHONPATH", "")
    return root + (os.pathsep + rest if rest else "")


def _main(argv: list[str]) -> None:  # pragma: no cover - runs in the child
    """The child: one thread, OpenCV's thread pool off, quiet when its parent goes.

    ``cv2.setNumThreads(1)``: at 160x120 OpenCV's pool only spins. Measured with the
    simulated head at full speed: 441 pairs/s on 1.18 cores with the pool, 440 on 1.00
    without; with three same-priority browsers on this 2-core machine the engine then got
    0.66-0.70 of a core instead of 0.55-0.60 (the kernel shares a core between process
    groups, and a one-thread engine keeps its whole share on one core).
    """
    import cv2

    cv2.setNumThreads(1)
    sock = socket.socket(fileno=int(argv[0]))
    ch = _Channel(sock, nonblocking=False)
    try:
        spec = ch.recv_one(None)
        ch.sock.setblocking(False)
        _child(ch, spec)
    except (BrokenPipeError, ConnectionResetError):
        pass  # the parent is gone without a "stop": nothing to tell anyone


if __name__ == "__main__":  # pragma: no cover
    # through the package, so that what the child pickles names tracker.engine_process
    from tracker.engine_process import _main as _package_main

    _package_main(sys.argv[1:])
