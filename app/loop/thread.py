"""The threaded closed loop: a source of stereo pairs with a head, the tracker, the metrics.

A *source* gives stereo pairs with the encoder reading taken with them and accepts the
tracker's head commands; the simulator is one (:class:`tracker.sim.Simulator`), real cameras
and heads will be others behind the same two methods::

    frame = source.grab()      # .index, .t, .dominant, .nondominant, .head, .truth (or None)
    source.command(cmd)        # HeadCommand of the frame just processed

:class:`ThreadRunner` drives the loop, either synchronously as fast as the machine allows
(:meth:`ThreadRunner.run`) or in a background thread (:meth:`ThreadRunner.start`) that a user
interface can pause, step, resume and reset, reading the latest frame with
:meth:`ThreadRunner.latest` without
slowing the loop (the snapshot is replaced by one reference assignment per frame).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from tracker.engine import Tracker
from tracker.metric import RunMetrics
from tracker.params import Params
from tracker.types import FrameResult, HeadCommand, HeadState

from .pacer import Pacer

__all__ = ["Source", "Frame", "Snapshot", "Observed", "ThreadRunner", "PAUSE_WAIT_S"]

PAUSE_WAIT_S = 2.0
"""Longest :meth:`ThreadRunner.pause` waits for the frame in progress (a camera read may
block; the pause then holds from the next frame)."""


class Frame(Protocol):
    index: int
    t: float
    dominant: np.ndarray
    nondominant: np.ndarray
    head: HeadState
    truth: Any


class Source(Protocol):
    """What the runner needs of a camera pair with a head."""

    fps: float

    def grab(self) -> Frame: ...

    def command(self, cmd: HeadCommand) -> None: ...

    def reset(self) -> None: ...


@dataclass(frozen=True)
class Snapshot:
    """The latest frame of a running loop: the pair, the tracker's result, wall time."""

    frame: Frame
    result: FrameResult
    wall: float
    process_ms: float


class Observed:
    """The latest snapshot and the per-frame listeners, as every runner has them
    (:class:`ThreadRunner`, :class:`app.loop.process.ProcessRunner`, the console's review
    runner). A subclass sets ``_latest`` and ``_listeners`` and calls the listeners."""

    _latest: Any
    _listeners: list[Callable[[Any], None]]

    def latest(self) -> Any:
        """The most recent frame and result (never blocks)."""
        return self._latest

    def add_listener(self, fn: Callable[[Any], None]) -> None:
        """Call ``fn(snapshot)`` after every frame, from the loop's thread: keep it short."""
        self._listeners.append(fn)

    def remove_listener(self, fn: Callable[[Any], None]) -> None:
        """Stop calling ``fn`` (no error if it was not added)."""
        if fn in self._listeners:
            self._listeners.remove(fn)


class ThreadRunner(Observed):
    """Connect a source/head to a tracker, frame by frame.

    Parameters
    ----------
    source : Source
        Gives frames and takes commands.
    tracker : Tracker, optional
        A new ``Tracker(params)`` if omitted.
    params : Params, optional
        Used only when ``tracker`` is omitted.
    realtime : bool
        In the background thread, pace frames at the source's frame rate (live mode);
        otherwise run as fast as possible.
    max_frames : int, None or "source"
        Stop after this many frames; None: never (live mode); "source" (default): the
        source's ``n_frames`` if it has one.
    """

    def __init__(
        self,
        source: Source,
        tracker: Tracker | None = None,
        *,
        params: Params | None = None,
        realtime: bool = False,
        max_frames: int | None | str = "source",
    ) -> None:
        self.source = source
        self.tracker = tracker if tracker is not None else Tracker(params)
        self.realtime = realtime
        self.max_frames: int | None = (
            getattr(source, "n_frames", None) if max_frames == "source" else max_frames
        )  # type: ignore[assignment]
        self.metrics = RunMetrics(test_window=self.tracker.params.test_window)
        self._latest: Snapshot | None = None
        self._lock = threading.Lock()  # serialises steps and resets
        self._wake = threading.Condition()
        self._paused = False
        self._steps = 0
        self._busy = False  # a frame decided on and not yet done (under _wake)
        self._stop = False
        self._thread: threading.Thread | None = None
        self._listeners: list[Callable[[Snapshot], None]] = []
        self.frames_done = 0
        self.finished = False
        self._pacer = Pacer()

    # --- one iteration ----------------------------------------------------------------------
    def step_once(self) -> Snapshot | None:
        """Grab, track, command, account: one frame. None when the source is exhausted."""
        with self._lock:
            if self.max_frames is not None and self.frames_done >= self.max_frames:
                self.finished = True
                return None
            frame = self.source.grab()
            t0 = time.perf_counter()
            res = self.tracker.step(frame.dominant, frame.nondominant, head=frame.head, t=frame.t)
            ms = (time.perf_counter() - t0) * 1e3
            self.source.command(res.command)
            self.metrics.update(res, getattr(frame, "truth", None))
            self.frames_done += 1
            snap = Snapshot(frame=frame, result=res, wall=time.time(), process_ms=ms)
            self._latest = snap
        for fn in list(self._listeners):
            fn(snap)
        return snap

    def run(self, progress: Callable[[int, int | None], None] | None = None) -> RunMetrics:
        """Run synchronously to the end of the source, as fast as possible."""
        while True:
            snap = self.step_once()
            if snap is None:
                break
            if progress is not None:
                progress(self.frames_done, self.max_frames)
        return self.metrics

    # --- background thread ------------------------------------------------------------------
    def start(self, *, paused: bool = False) -> None:
        """Run the loop in a daemon thread."""
        if self._thread is not None and self._thread.is_alive():
            return
        self._stop = False
        self._paused = paused
        self._thread = threading.Thread(target=self._loop, name="otelo-runner", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """End the thread (the head is sent a stop command)."""
        self._stop = True
        with self._wake:
            self._wake.notify_all()
        if self._thread is not None:
            self._thread.join(timeout)
        self._thread = None
        try:
            self.source.command(HeadCommand("stop"))
        except Exception:  # noqa: BLE001 - a failing head must not prevent shutdown
            pass

    def pause(self) -> None:
        """Hold the loop; returns once the frame in progress, if any, is done (at most
        :data:`PAUSE_WAIT_S`), so that no frame counts after it: under load a frame in
        progress finished a quarter second after a pause, and the next step then seemed to
        advance two frames (found by CI)."""
        with self._wake:
            self._paused = True
            if threading.current_thread() is not self._thread:  # a listener: its own frame
                self._wake.wait_for(lambda: not self._busy, timeout=PAUSE_WAIT_S)

    def resume(self) -> None:
        with self._wake:
            self._paused = False
            self._pacer.restart()
            self._wake.notify_all()

    def request_step(self, n: int = 1) -> None:
        """While paused, advance exactly ``n`` frames."""
        with self._wake:
            self._steps += n
            self._wake.notify_all()

    @property
    def paused(self) -> bool:
        return self._paused

    def reset(self) -> None:
        """Back to the source's first frame, a fresh tracker state and fresh metrics."""
        with self._lock:
            self.source.reset()
            self.tracker.reset()
            self.metrics = RunMetrics(test_window=self.tracker.params.test_window)
            self.frames_done = 0
            self.finished = False
            self._latest = None
            self._pacer.restart()

    def locked(self) -> threading.Lock:
        """The lock held while a frame is processed: hold it to change the tracker's state
        between two frames (``with runner.locked(): ...``)."""
        return self._lock

    def set_params(self, params: Params) -> None:
        """Replace the tracker's parameters; they apply from the next frame."""
        self.tracker.params = params

    def _loop(self) -> None:
        while not self._stop:
            with self._wake:
                while self._paused and self._steps == 0 and not self._stop:
                    self._wake.wait(0.1)
                if self._stop:
                    break
                stepping = self._paused and self._steps > 0
                if stepping:
                    self._steps -= 1
                self._busy = True
            try:
                snap = self.step_once()
            finally:
                with self._wake:
                    self._busy = False
                    self._wake.notify_all()
            if snap is None:
                self._paused = True
                continue
            if self.realtime and not stepping:
                fps = float(getattr(self.source, "fps", 25.0))
                wait = self._pacer.wait_s(self.frames_done, fps, time.perf_counter())
                if wait > 0:
                    time.sleep(wait)
