"""Replay a recording (:mod:`app.recording`): the tracker again on the recorded pairs.

::

    rec = open_recording("recordings/x.mcap")   # RecordingError if unreadable
    rec.metadata, rec.n_frames, rec.recovered    # recovered: the file was never finished
    for f in rec.frames(): f.dominant, f.head, f.result   # result: the recorded dict
    for res in rec.as_recorded(): ...            # the recorded results as FrameResult objects
    results = rerun(rec)                         # the tracker again on the recorded pairs
    runner = Runner(ReplaySource(rec), params=rec.initial_params)

Reading a file is :mod:`app.reader` (its names are re-exported here).

A finished file is read with the MCAP summary (``make_reader``). A file that was never
finished (the recording process was killed) or was cut has no summary: it is read straight
through and every frame of its complete chunks is recovered; ``recovered`` and
``lost_note`` say so. An empty file, a file that is not MCAP, or one with no complete frame
raises :class:`RecordingError` with a one-line message.

Re-running with the recorded parameters reproduces the recorded results exactly (every field
but ``stage_ms``) when the recording started with a fresh tracker (as ``otelo run --record``
does): the tracker is a pure function of the images, the encoder readings and the times, all
recorded losslessly, and :func:`rerun` re-applies recorded parameter changes and operator
actions (attend, release, static-search, reset) before the frame they applied to live.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from app.loop.thread import ThreadRunner as Runner
from tracker import FrameResult, HeadCommand, Params
from tracker.engine import Tracker

from .reader import (
    Event,
    RecordedFrame,
    Recording,
    RecordingError,
    open_recording,
    result_from_dict,
)

__all__ = [
    "RecordingError",
    "apply_action",
    "Recording",
    "RecordedFrame",
    "Event",
    "ReplaySource",
    "open_recording",
    "rerun",
    "iter_rerun",
    "same_result",
    "result_from_dict",
    "comparable",
    "reproduces",
]


# --- replay ---------------------------------------------------------------------------------------
class ReplaySource:
    """A recording as a runner source: the recorded pairs and encoder readings, in order.

    ``command()`` is ignored (the head is not moved in replay: every frame brings the encoder
    reading recorded with it). ``grab()`` past the end raises ``EOFError``; a runner stops
    before (``n_frames``). :meth:`next_events` gives the recorded parameter changes and
    operator actions due before the next frame, for :func:`rerun`.
    """

    def __init__(self, recording: Recording) -> None:
        self.recording = recording
        self.fps = recording.fps
        self.n_frames = recording.n_frames
        self.last_command: HeadCommand | None = None
        self.reset()

    def reset(self) -> None:
        self._items = self.recording.items()
        self._next: RecordedFrame | None = None
        self._events: list[Event] = []
        self.frame_index = -1

    def _fill(self) -> None:
        while self._next is None:
            try:
                kind, item = next(self._items)
            except StopIteration:
                return
            if kind == "frame":
                self._next = item
            else:
                self._events.append(item)

    def next_events(self) -> list[Event]:
        """Events recorded before the next frame (removed from the queue)."""
        self._fill()
        evs, self._events = self._events, []
        return evs

    def peek(self) -> RecordedFrame | None:
        """The next frame without consuming it (None at the end)."""
        self._fill()
        return self._next

    def grab(self) -> RecordedFrame:
        self._fill()
        if self._next is None:
            raise EOFError(f"{self.recording.path}: no frame after {self.frame_index + 1}")
        frame, self._next = self._next, None
        self.frame_index += 1
        return frame

    def command(self, cmd: HeadCommand) -> None:
        self.last_command = cmd  # the head is not moved in replay

    @property
    def done(self) -> bool:
        return self.frame_index >= self.n_frames - 1


def _apply(runner: Runner, ev: Event, *, params_fixed: bool, operator: bool) -> None:
    tr = runner.tracker
    if ev.kind == "params":
        if not params_fixed and not ev.data.get("initial"):
            runner.set_params(Params.from_dict(ev.data["params"]))
        return
    if operator:
        apply_action(tr, ev)


def apply_action(tracker: Tracker, ev: Event) -> None:
    """Redo a recorded operator action on ``tracker`` (attend, release, static search,
    home, reset); other events and actions (pause, step, preset, ...) change nothing of it."""
    action = ev.data.get("action")
    if action == "attend":
        tracker.attend(ev.data.get("target_id"))
    elif action == "release":
        tracker.attend(None)
    elif action == "static-search":
        tracker.force_static_search()
    elif action == "home":
        tracker.go_home()
    elif action == "reset":
        tracker.reset()


def iter_rerun(
    rec: Recording,
    params: Params | None = None,
    *,
    operator: bool = True,
    progress: Callable[[int, int | None], None] | None = None,
) -> Iterator[tuple[RecordedFrame, FrameResult]]:
    """Run the tracker again on the recorded pairs and encoder readings, frame by frame.

    Yields each recorded frame with its new result (the file is read as the run goes, so
    memory stays bounded on long recordings). Arguments as :func:`rerun`.
    """
    src = ReplaySource(rec)
    runner = Runner(src, params=params if params is not None else rec.initial_params)
    pending: list[Event] = []
    while True:
        pending += src.next_events()
        nxt = src.peek()
        if nxt is None:
            return
        due_frame = int(nxt.result["frame"])
        keep = []
        for ev in pending:
            # an action made while the listener of the previous frame had not yet run carries
            # the next frame number: it waits; one that was missed applies at once (not reset)
            if ev.frame == due_frame or (ev.frame < due_frame and ev.action != "reset"):
                _apply(runner, ev, params_fixed=params is not None, operator=operator)
            else:
                keep.append(ev)
        pending = keep
        snap = runner.step_once()
        if snap is None:
            return
        yield snap.frame, snap.result  # type: ignore[misc]
        if progress is not None:
            progress(runner.frames_done, rec.n_frames)


def rerun(
    rec: Recording,
    params: Params | None = None,
    *,
    operator: bool = True,
    progress: Callable[[int, int | None], None] | None = None,
) -> list[FrameResult]:
    """Run the tracker again on the recorded pairs and encoder readings.

    Parameters
    ----------
    rec : Recording
    params : Params, optional
        None: the recorded parameters, changes included, each from the frame it applied to.
        Given: this set throughout (recorded changes are ignored).
    operator : bool
        Re-apply recorded operator actions (attend, release, static-search, reset).
    progress : callable, optional
        ``progress(done, total)`` after each frame.

    Returns
    -------
    list of FrameResult
        One per recorded frame.

    Notes
    -----
    A re-run is open loop: the head is not moved, every frame brings the encoder reading
    recorded with it. With the recorded parameters the commands are those that moved the
    head, and the results are identical; under other parameters they are what the tracker
    would have made of the same images, not what a live run would have seen.
    """
    return [res for _f, res in iter_rerun(rec, params, operator=operator, progress=progress)]


def comparable(d: dict[str, Any]) -> dict[str, Any]:
    """A result dict without its machine-dependent field (``stage_ms``), JSON-normalised."""
    d = json.loads(json.dumps(d))
    d.pop("stage_ms", None)
    return d


def same_result(recorded: dict[str, Any], res: FrameResult) -> bool:
    """Whether a re-run result equals a recorded one (every field but ``stage_ms``)."""
    return comparable(recorded) == comparable(res.to_dict(moving=True))


def reproduces(
    rec: Recording, results: Iterable[FrameResult] | None = None
) -> tuple[int, int | None]:
    """Compare a re-run (default: with the recorded parameters) with the recorded results.

    Returns ``(frames equal before the first difference, first differing recorded frame
    number or None)``.
    """
    if results is None:
        results = (res for _f, res in iter_rerun(rec))
    n = 0
    for recorded, res in zip(rec.results(), results, strict=False):
        if not same_result(recorded, res):
            return n, int(recorded["frame"])
        n += 1
    return n, None
