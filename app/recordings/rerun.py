"""Re-run a recording (:mod:`app.recordings.writer`): the tracker again on the recorded pairs.

::

    rec = open_recording("recordings/x.mcap")   # RecordingError if unreadable
    rec.metadata, rec.n_frames, rec.recovered    # recovered: the file was never finished
    for f in rec.frames(): f.dominant, f.head, f.result   # result: the recorded dict
    for res in rec.as_recorded(): ...            # the recorded results as FrameResult objects
    results = rerun(rec)                         # the tracker again on the recorded pairs
    runner = Runner(ReplaySource(rec), params=rec.initial_params)

Reading a file is :mod:`app.recordings.reader` (its names are re-exported here). Recorded
events reach the tracker through one dispatcher: :func:`scheduled` says before which frame
each applies, :func:`apply_event` redoes it (a re-run here, a review in
:mod:`app.recordings.review`).

A finished file is read with the MCAP summary (``make_reader``). A file that was never
finished (the recording process was killed) or was cut has no summary: it is read straight
through and every frame of its complete chunks is recovered; ``recovered`` and
``lost_note`` say so. An empty file, a file that is not MCAP, or one with no complete frame
raises :class:`RecordingError` with a one-line message.

Re-running with the recorded parameters reproduces the recorded results exactly (every field
but ``stage_ms``) when the recording started with a fresh tracker (as ``otelo run --record``
does): the tracker is a pure function of the images, the encoder readings and the times, all
recorded losslessly, and :func:`rerun` re-applies recorded parameter changes and operator
actions (attend, release, static-search, home, reset) before the frame they applied to live.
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
    "apply_event",
    "scheduled",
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
        self._schedule = scheduled(self.recording.items())
        self._next: tuple[RecordedFrame, list[Event]] | None = None
        self.frame_index = -1

    def _fill(self) -> None:
        if self._next is None:
            self._next = next(self._schedule, None)

    def next_events(self) -> list[Event]:
        """The recorded events due before the next frame (:func:`scheduled`; each once)."""
        self._fill()
        if self._next is None:
            return []
        frame, events = self._next
        self._next = (frame, [])
        return events

    def peek(self) -> RecordedFrame | None:
        """The next frame without consuming it (None at the end)."""
        self._fill()
        return None if self._next is None else self._next[0]

    def grab(self) -> RecordedFrame:
        self._fill()
        if self._next is None:
            raise EOFError(f"{self.recording.path}: no frame after {self.frame_index + 1}")
        frame, self._next = self._next[0], None
        self.frame_index += 1
        return frame

    def command(self, cmd: HeadCommand) -> None:
        self.last_command = cmd  # the head is not moved in replay

    @property
    def done(self) -> bool:
        return self.frame_index >= self.n_frames - 1


def scheduled(items: Iterable[tuple[str, Any]]) -> Iterator[tuple[RecordedFrame, list[Event]]]:
    """Each recorded frame with the events due before it, from :meth:`Recording.items`.

    An event applies before the frame whose tracker frame number it carries. One made while
    the listener of the previous frame had not yet run carries the next frame number: it
    waits for it; one that was missed (an earlier number) applies at once, except a reset,
    which waits for the frame numbered as it is (the tracker restarts its count).
    """
    pending: list[Event] = []
    for kind, item in items:
        if kind != "frame":
            pending.append(item)
            continue
        due_frame = int(item.result["frame"])
        due, keep = [], []
        for ev in pending:
            late = ev.frame < due_frame and ev.action != "reset"
            (due if ev.frame == due_frame or late else keep).append(ev)
        pending = keep
        yield item, due


def apply_event(
    tracker: Tracker,
    ev: Event,
    *,
    set_params: Callable[[Params], None] | None = None,
    operator: bool = True,
) -> None:
    """Redo a recorded event: the one dispatcher of recorded parameter changes and operator
    actions (a re-run, a review).

    A parameter change (not the initial set) goes to ``set_params`` (None: ignored, the
    parameters are fixed). With ``operator``, the actions attend, release, static search and
    reset are redone on ``tracker``; other actions (pause, step, preset, ...) change nothing
    of it.
    """
    if ev.kind == "params":
        if set_params is not None and not ev.data.get("initial"):
            set_params(Params.from_dict(ev.data["params"]))
        return
    if not operator:
        return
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
    set_params = runner.set_params if params is None else None
    while True:
        events = src.next_events()
        if src.peek() is None:
            return
        for ev in events:
            apply_event(runner.tracker, ev, set_params=set_params, operator=operator)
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
        Re-apply recorded operator actions (attend, release, static-search, home, reset).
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
