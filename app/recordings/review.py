"""Review of a recording in the live console: random access to its frames, play, re-run.

A :class:`ReviewRunner` takes the place of the simulator's :class:`app.loop.thread.ThreadRunner` in
:class:`app.session.Session` when the source is ``replay:<path>``. It has the runner's
interface (``tracker``, ``latest()``, ``frames_done``, ``metrics``, ``pause``/``resume``/
``request_step``/``reset``, ``locked()``, ``set_params``, listeners) so that the console and
the API need few changes, and adds a timeline: :meth:`seek`, :meth:`play`, :meth:`step`,
:meth:`set_speed`, :meth:`set_loop`, :meth:`set_mode`.

The file is indexed once when it is opened: every complete frame (images, encoder reading,
recorded result) is held in memory (a 2-minute recording at 25 fps and 160x120 is about
115 MB), with the recorded operator actions due before each frame.

Two modes:

``as_recorded``
    Each frame shows its recorded result (:func:`app.recordings.rerun.result_from_dict`).
``rerun``
    The recorded images and encoder readings are fed to a tracker with the *current* parameters
    (the session's, i.e. the sliders'), recorded operator actions (attend, release, static-
    search, reset) re-applied by :func:`app.recordings.rerun.apply_event` as a re-run does;
    recorded parameter changes are ignored. The head is not moved; the command the tracker would
    give is in the result. The tracker has state, so frame *k* needs frames 0..k-1 first: every
    result computed under the current parameters is cached (they form the prefix 0..m), a seek
    to k <= m is immediate, a seek beyond m runs on from m as fast as possible, and a change of
    parameters drops the cache and re-runs from the first frame up to the frame shown. The work
    happens in the review thread, frame by frame, so a parameter change or a new seek made
    meanwhile takes over at once (``busy`` in :meth:`state`).

Frames are given to listeners as :class:`ReviewSnapshot` (a Snapshot with ``seq``, the
frame's position in the file, and ``jump``: True when it does not follow the previous one
shown, so that time series are rebuilt with :meth:`recent_results`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from app.loop.thread import Observed
from tracker import FrameResult, Params, RunMetrics
from tracker.engine import Tracker

from .rerun import Event, RecordedFrame, Recording, apply_event, result_from_dict, scheduled

__all__ = ["MODES", "SPEED_RANGE", "ReviewIndex", "ReviewRunner", "ReviewSnapshot"]

MODES = ("as_recorded", "rerun")
SPEED_RANGE = (0.25, 8.0)


@dataclass(frozen=True)
class ReviewSnapshot:
    """One frame shown in review: like :class:`app.loop.thread.Snapshot`, plus its place."""

    frame: RecordedFrame
    result: FrameResult
    wall: float
    process_ms: float
    seq: int
    mode: str
    jump: bool


class ReviewIndex:
    """Every complete frame of a recording in memory, with the operator actions due before
    each (:func:`app.recordings.rerun.scheduled`, as a re-run has them)."""

    def __init__(self, recording: Recording) -> None:
        self.recording = recording
        self.fps = recording.fps
        frames: list[RecordedFrame] = []
        due: list[list[Event]] = []
        for frame, events in scheduled(recording.items()):
            frames.append(frame)
            due.append([ev for ev in events if ev.kind == "operator"])
        self.frames = frames
        self.actions_before = due
        self.n_frames = len(frames)

    def __len__(self) -> int:
        return self.n_frames


class ReviewRunner(Observed):
    """Timeline over a :class:`ReviewIndex` (see the module's docstring).

    Parameters
    ----------
    index : ReviewIndex
    params : Params
        The parameters of the re-run (the session's current ones).
    mode : str
        ``as_recorded`` (default) or ``rerun``.
    """

    def __init__(self, index: ReviewIndex, params: Params, *, mode: str = "as_recorded") -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {list(MODES)}; got {mode!r}")
        self.index = index
        self.recording = index.recording
        self.source = index  # what the console asks of a source (fps; no baseline)
        self.n_frames = index.n_frames
        self.tracker = Tracker(params)
        self.realtime = True
        self.finished = False
        self._lock = threading.Lock()  # held while one frame is re-run (Runner.locked())
        self._cond = threading.Condition()  # guards the timeline state below
        self._mode = mode
        self._target = 0
        self._shown = -1
        self._shown_key: tuple[str, int] | None = None
        self._delivered: tuple[int, tuple[str, int]] | None = None  # listeners done with it
        self._playing = False
        self._speed = 1.0
        self._loop = False
        self._gen = 0  # parameter generation of the re-run
        self._next_due: float | None = None
        self._rr: list[FrameResult] = []  # re-run results of frames 0..len-1 (current gen)
        self._rr_ms: list[float] = []
        self._recorded: dict[int, FrameResult] = {}
        self._latest: ReviewSnapshot | None = None
        self._metrics = RunMetrics(test_window=params.test_window)
        self._metrics_upto = -1
        self._metrics_key: tuple[str, int] | None = None
        self._listeners: list[Callable[[Any], None]] = []
        self._state_listeners: list[Callable[[], None]] = []
        self._stop = False
        self._thread: threading.Thread | None = None
        self._busy = False
        self._last_note = 0.0

    # --- runner interface -------------------------------------------------------------------
    def start(self, *, paused: bool = True) -> None:
        if self._thread is not None and self._thread.is_alive():
            return
        self._stop = False
        with self._cond:
            self._playing = not paused
            self._cond.notify_all()
        self._thread = threading.Thread(target=self._run, name="otelo-review", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop = True
        with self._cond:
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout)
        self._thread = None

    @property
    def paused(self) -> bool:
        return not self._playing

    def pause(self) -> None:
        self.set_playing(False)

    def resume(self) -> None:
        self.set_playing(True)

    def request_step(self, n: int = 1) -> None:
        self.step(n)

    def reset(self) -> None:
        """Back to the first frame (the review is paused)."""
        self.set_playing(False)
        self.seek(0)

    def locked(self) -> threading.Lock:
        return self._lock

    def set_params(self, params: Params) -> None:
        """New re-run parameters (call holding :meth:`locked`): the re-run starts again."""
        if params.to_dict() == self.tracker.params.to_dict():
            return
        self.tracker = Tracker(params)
        self._rr, self._rr_ms = [], []
        with self._cond:
            self._gen += 1
            self._cond.notify_all()

    @property
    def metrics(self) -> RunMetrics:
        """The run's figures over the frames up to the one shown (in the mode shown)."""
        return self._metrics

    @property
    def frames_done(self) -> int:
        """Frames up to and including the one shown (0 before the first is shown)."""
        return self._shown + 1

    def add_state_listener(self, fn: Callable[[], None]) -> None:
        """``fn()`` when the timeline's state changes (play/pause, end, re-run progress)."""
        self._state_listeners.append(fn)

    # --- timeline -------------------------------------------------------------------------------
    def _check_frame(self, frame: Any) -> int:
        if isinstance(frame, bool) or not isinstance(frame, int):
            raise ValueError(f"must be an integer in [0, {self.n_frames - 1}]; got {frame!r}")
        if not 0 <= frame < self.n_frames:
            raise ValueError(f"must be in [0, {self.n_frames - 1}]; got {frame}")
        return frame

    def seek(self, frame: int) -> None:
        """Show frame ``frame`` (0-based position in the file); ValueError if out of range."""
        frame = self._check_frame(frame)
        with self._cond:
            self._target = frame
            self._next_due = None
            self._cond.notify_all()

    def step(self, n: int = 1) -> None:
        """Pause and move ``n`` frames (negative: back), clipped to the recording."""
        with self._cond:
            self._playing = False
            self._target = min(max(self._target + int(n), 0), self.n_frames - 1)
            self._cond.notify_all()

    def set_playing(self, playing: bool) -> None:
        with self._cond:
            if playing and not self._loop and self._target >= self.n_frames - 1:
                self._target = 0  # play at the end starts again
            self._playing = bool(playing)
            self._next_due = None
            self._cond.notify_all()

    def set_speed(self, speed: float) -> None:
        lo, hi = SPEED_RANGE
        if isinstance(speed, bool) or not isinstance(speed, int | float):
            raise ValueError(f"must be a number in [{lo:g}, {hi:g}]; got {speed!r}")
        if not lo <= float(speed) <= hi:
            raise ValueError(f"must be in [{lo:g}, {hi:g}] (times real time); got {speed!r}")
        with self._cond:
            self._speed = float(speed)
            self._next_due = None

    def set_loop(self, loop: bool) -> None:
        if not isinstance(loop, bool):
            raise ValueError(f"must be true or false; got {loop!r}")
        with self._cond:
            self._loop = loop

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"must be one of {list(MODES)}; got {mode!r}")
        with self._cond:
            self._mode = mode
            self._cond.notify_all()

    @property
    def mode(self) -> str:
        return self._mode

    def state(self) -> dict[str, Any]:
        """``mode, frame, n_frames, playing, speed, loop`` and ``shown`` (frame on screen),
        ``busy`` (re-running toward ``frame``), ``rerun_cached`` (frames re-run under the
        current parameters), ``frame_index``/``t``/``tracker_frame`` of the frame shown and
        ``t_rec``, its time since the recording's first frame (``t`` is the source's: a
        console session's source opened minutes before the recording started)."""
        with self._cond:
            snap = self._latest
            out = {
                "mode": self._mode,
                "frame": self._target,
                "n_frames": self.n_frames,
                "playing": self._playing,
                "speed": self._speed,
                "loop": self._loop,
                "shown": self._shown,
                "busy": not self._up_to_date(),
                "rerun_cached": len(self._rr),
                "path": str(self.recording.path),
            }
        out["frame_index"] = None if snap is None else snap.frame.index
        out["t"] = None if snap is None else snap.frame.t
        first = self.recording.first_t  # t_rec: since the recording's first frame (Figure 11's)
        out["t_rec"] = None if snap is None or first is None else snap.frame.t - first
        out["tracker_frame"] = None if snap is None else snap.result.frame
        return out

    def wait_shown(self, timeout: float = 30.0) -> bool:
        """Wait until the frame asked for is shown in the current mode and parameters."""
        end = time.monotonic() + timeout
        with self._cond:
            while not self._up_to_date():
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(min(left, 0.05))
        return True

    def _key(self) -> tuple[str, int]:
        return (self._mode, self._gen if self._mode == "rerun" else 0)

    def _up_to_date(self) -> bool:
        key = self._key()
        shown = self._shown == self._target and self._shown_key == key
        return shown and self._delivered == (self._shown, key)

    # --- results --------------------------------------------------------------------------------
    def recorded_result(self, seq: int) -> FrameResult:
        res = self._recorded.get(seq)
        if res is None:
            res = result_from_dict(self.index.frames[seq].result)
            self._recorded[seq] = res
        return res

    def recent_results(self, seq: int, n: int) -> list[FrameResult]:
        """Results of frames ``seq-n+1 .. seq`` in the mode shown (those available)."""
        lo = max(0, seq - n + 1)
        if self._mode == "rerun":
            rr = self._rr
            return list(rr[lo : min(seq + 1, len(rr))])
        return [self.recorded_result(i) for i in range(lo, seq + 1)]

    def _rerun_to(self, goal: int, gen: int) -> bool:
        """Re-run frames until ``goal`` has a result; False if parameters or mode changed."""
        while True:
            if self._stop or self._mode != "rerun":
                return False
            if self._target != goal:
                return False  # a new seek: the loop starts over with it (results are kept)
            if len(self._rr) > goal:
                return True
            with self._lock:
                if self._gen != gen:
                    return False
                i = len(self._rr)
                for ev in self.index.actions_before[i]:
                    apply_event(self.tracker, ev)
                f = self.index.frames[i]
                t0 = time.perf_counter()
                res = self.tracker.step(f.dominant, f.nondominant, head=f.head, t=f.t)
                self._rr_ms.append((time.perf_counter() - t0) * 1e3)
                self._rr.append(res)
            now = time.perf_counter()
            if now - self._last_note > 0.3:
                self._last_note = now
                self._notify_state()

    def _result(self, seq: int, mode: str, gen: int) -> tuple[FrameResult, float] | None:
        if mode == "as_recorded":
            f = self.index.frames[seq]
            return self.recorded_result(seq), float(f.process_ms or 0.0)
        if len(self._rr) <= seq and not self._rerun_to(seq, gen):
            return None
        with self._lock:
            if self._gen != gen or len(self._rr) <= seq:
                return None
            return self._rr[seq], self._rr_ms[seq]

    def _update_metrics(self, seq: int, res: FrameResult, key: tuple[str, int]) -> None:
        if self._metrics_key == key and self._metrics_upto == seq - 1:
            self._metrics.update(res, None)
            self._metrics_upto = seq
            return
        if self._metrics_key == key and self._metrics_upto == seq:
            return
        m = RunMetrics(test_window=self.tracker.params.test_window)
        for r in self.recent_results(seq, seq + 1):
            m.update(r, None)
        self._metrics, self._metrics_upto, self._metrics_key = m, seq, key

    # --- the thread -----------------------------------------------------------------------------
    def _notify_state(self) -> None:
        for fn in list(self._state_listeners):
            try:
                fn()
            except Exception:  # noqa: BLE001 - a broken listener must not stop the review
                pass

    def _run(self) -> None:
        while not self._stop:
            ended = False
            with self._cond:
                if self._up_to_date():
                    if not self._playing:
                        self._cond.wait(0.25)
                        continue
                    now = time.perf_counter()
                    if self._next_due is None:
                        self._next_due = now + 1.0 / (self.index.fps * self._speed)
                    if now < self._next_due:
                        self._cond.wait(self._next_due - now)
                        continue
                    nxt = self._target + 1
                    if nxt >= self.n_frames:
                        if self._loop:
                            nxt = 0
                        else:
                            self._playing = False
                            ended = True
                            nxt = self._target
                    self._target = nxt
                    self._next_due += 1.0 / (self.index.fps * self._speed)
                    if now - self._next_due > 0.5:  # far behind (slow re-run): do not catch up
                        self._next_due = now
                seq, mode, key = self._target, self._mode, self._key()
                gen = self._gen
                prev = self._shown if self._shown_key == key else None
            if ended:
                self._notify_state()
                continue
            got = self._result(seq, mode, gen)
            if got is None:
                continue
            res, ms = got
            snap = ReviewSnapshot(
                frame=self.index.frames[seq],
                result=res,
                wall=time.time(),
                process_ms=ms,
                seq=seq,
                mode=mode,
                jump=prev is None or seq != prev + 1,
            )
            self._update_metrics(seq, res, key)
            with self._cond:
                if self._key() != key:
                    continue
                self._latest = snap
                self._shown = seq
                self._shown_key = key
                self._cond.notify_all()
            for fn in list(self._listeners):
                try:
                    fn(snap)
                except Exception:  # noqa: BLE001
                    pass
            with self._cond:  # wait_shown returns once the listeners (history, display) saw it
                self._delivered = (seq, key)
                self._cond.notify_all()
            if not self._playing or snap.jump:
                self._notify_state()
