"""Read a recording (:mod:`app.recording`) back: frames, results, parameters, actions; replay it.

::

    rec = open_recording("recordings/x.mcap")   # RecordingError if unreadable
    rec.metadata, rec.n_frames, rec.recovered    # recovered: the file was never finished
    for f in rec.frames(): f.dominant, f.head, f.result   # result: the recorded dict
    for res in rec.as_recorded(): ...            # the recorded results as FrameResult objects
    results = rerun(rec)                         # the tracker again on the recorded pairs
    runner = Runner(ReplaySource(rec), params=rec.initial_params)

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

import base64
import json
import struct
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Message

from app.loop.thread import ThreadRunner as Runner
from tracker import FrameResult, HeadCommand, HeadState, Params, Target
from tracker.engine import Tracker
from tracker.types import Uncertainty

from .recording import TOPICS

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

_MAGIC = b"\x89MCAP0\r\n"
_FRAME_KEYS = ("dominant", "nondominant", "head", "result")
_TOPIC_KEY = {topic: key for key, topic in TOPICS.items()}
_CUT = (EndOfFile, struct.error)  # what a file cut in a record raises (NOTES.md)
_READ_ERRORS = (EndOfFile, struct.error, McapError, ValueError, EOFError, OSError)
# zstd/lz4 raise their own errors (subclasses of Exception) on a damaged chunk
_ANY_DAMAGE = (*_READ_ERRORS, Exception)


class RecordingError(ValueError):
    """A recording cannot be read; the message is one line saying what and what was saved."""


@dataclass(frozen=True)
class RecordedFrame:
    """One recorded stereo pair: what the source gave and what the tracker made of it.

    ``index``, ``t``, ``dominant``, ``nondominant`` and ``head`` are what a source's frame has
    (:class:`app.loop.thread.Frame`); ``truth`` is always None (no ground truth is recorded).
    ``result`` is the recorded ``FrameResult.to_dict(moving=True)``; ``seq`` the frame's
    number in the file; ``wall`` its Unix time at recording; ``process_ms`` the tracker's time.
    """

    index: int
    t: float
    dominant: np.ndarray
    nondominant: np.ndarray
    head: HeadState
    result: dict[str, Any]
    seq: int
    wall: float | None = None
    process_ms: float | None = None
    counts: dict[str, int] | None = None
    truth: None = None


@dataclass(frozen=True)
class Event:
    """A recorded parameter change (``kind`` ``params``) or operator action (``operator``).

    ``frame`` is the tracker frame number before which it took effect, ``seq`` the number of
    frames recorded before it in the file, ``data`` the message.
    """

    kind: str
    t: float
    frame: int
    seq: int
    data: dict[str, Any]

    @property
    def action(self) -> str | None:
        return self.data.get("action") if self.kind == "operator" else None


@dataclass
class Recording:
    """A recording opened by :func:`open_recording` (frames are read lazily from the file).

    Attributes
    ----------
    path : Path
    metadata : dict
        The ``/session`` message: source, scenario, seed, version, start_time, fps,
        image_size.
    n_frames : int
        Complete frames (all four messages present).
    recovered : bool
        The file was never finished, was cut or is damaged: only its complete frames were
        read (an unfinished file straight through, without its summary).
    lost_note : str
        What was lost, when recovered (empty otherwise).
    params_changes : list[Event]
        The initial parameter set and every change, in file order.
    operator_actions : list[Event]
    first_t, last_t : float or None
        Times of the first and last complete frames.
    """

    path: Path
    metadata: dict[str, Any]
    n_frames: int
    recovered: bool
    lost_note: str
    params_changes: list[Event]
    operator_actions: list[Event]
    first_t: float | None
    last_t: float | None
    message_counts: dict[str, int] = field(default_factory=dict)
    complete: bool = True  # has its MCAP summary (read with the index)
    _limit: int = 0  # messages to read (recovered files stop before the damage)

    # --- metadata -----------------------------------------------------------------------------
    @property
    def fps(self) -> float:
        return float(self.metadata.get("fps") or 25.0)

    @property
    def source(self) -> str:
        return str(self.metadata.get("source") or "recording")

    @property
    def duration_s(self) -> float:
        if self.first_t is None or self.last_t is None:
            return 0.0
        return self.last_t - self.first_t

    @property
    def initial_params(self) -> Params:
        """The parameter set the recording started with."""
        if not self.params_changes:
            return Params.preset(Params.rate_preset(self.fps))
        return Params.from_dict(self.params_changes[0].data["params"])

    @property
    def events(self) -> list[Event]:
        """Parameter changes (after the initial set) and operator actions, in file order."""
        evs = self.params_changes[1:] + self.operator_actions
        return sorted(evs, key=lambda e: e.seq)

    def summary(self) -> str:
        """One line: what the file holds."""
        note = f"; recovered from an unfinished file ({self.lost_note})" if self.recovered else ""
        return (
            f"{self.path}: {self.source}, {self.n_frames} frames, {self.duration_s:.1f} s at "
            f"{self.fps:g} fps, {len(self.params_changes)} parameter sets, "
            f"{len(self.operator_actions)} operator actions{note}"
        )

    # --- reading --------------------------------------------------------------------------------
    def items(self) -> Iterator[tuple[str, Any]]:
        """("frame", RecordedFrame) and ("event", Event) in file order (read as you go)."""
        partial: dict[int, dict[str, Any]] = {}
        if self._limit == 0:
            return
        for n, (key, msg) in enumerate(_iter_messages(self.path, recovered=not self.complete)):
            if key in _FRAME_KEYS:
                parts = partial.setdefault(msg.sequence, {})
                parts[key] = msg.data
                parts.setdefault("_t", msg.log_time)
                if len(parts) == 5:
                    del partial[msg.sequence]
                    yield "frame", _decode_frame(msg.sequence, parts)
                    for stale in [s for s in partial if s < msg.sequence]:
                        del partial[stale]  # incomplete frame (cannot happen in one file)
            elif key in ("params", "operator"):
                data = json.loads(msg.data)
                yield "event", _event(key, data, msg.sequence)
            if n + 1 >= self._limit:
                return  # what follows is an incomplete frame or damage

    def frames(self) -> Iterator[RecordedFrame]:
        """Every complete recorded frame, in order (read from the file as you go)."""
        for kind, item in self.items():
            if kind == "frame":
                yield item

    def results(self) -> Iterator[dict[str, Any]]:
        """The recorded result dicts (``FrameResult.to_dict(moving=True)``)."""
        for f in self.frames():
            yield f.result

    def as_recorded(self) -> Iterator[FrameResult]:
        """The recorded results as :class:`FrameResult` objects, exactly as they were."""
        for f in self.frames():
            yield result_from_dict(f.result)


def _event(kind: str, data: dict[str, Any], seq: int) -> Event:
    return Event(kind, float(data.get("t", 0.0)), int(data.get("frame", 0)), seq, data)


def _decode_frame(seq: int, parts: dict[str, Any]) -> RecordedFrame:
    head = json.loads(parts["head"])
    result = json.loads(parts["result"])
    images = [_decode_image(parts[k]) for k in ("dominant", "nondominant")]
    hs = HeadState(
        tilt=head["tilt"],
        verg_dom=head["verg_dom"],
        verg_nondom=head["verg_nondom"],
        tilt_vel=head["tilt_vel"],
        verg_dom_vel=head["verg_dom_vel"],
        verg_nondom_vel=head["verg_nondom_vel"],
        ballistic=head["ballistic"],
    )
    return RecordedFrame(
        index=int(head.get("frame", result["frame"])),
        t=float(head.get("t", result["t"])),
        dominant=images[0],
        nondominant=images[1],
        head=hs,
        result=result,
        seq=seq,
        wall=head.get("wall"),
        process_ms=head.get("process_ms"),
        counts=head.get("counts"),
    )


def _decode_image(data: bytes) -> np.ndarray:
    msg = json.loads(data)
    if msg.get("encoding") != "mono8":
        raise RecordingError(f"unsupported image encoding {msg.get('encoding')!r}")
    w, h, step = int(msg["width"]), int(msg["height"]), int(msg["step"])
    raw = np.frombuffer(base64.b64decode(msg["data"]), np.uint8)
    return raw.reshape(h, step)[:, :w].copy()


# --- low-level reading ------------------------------------------------------------------------
class _Msg:
    __slots__ = ("sequence", "log_time", "data")

    def __init__(self, m: Message) -> None:
        self.sequence = m.sequence
        self.log_time = m.log_time
        self.data = m.data


def _iter_messages(
    path: Path, *, recovered: bool, damage: list[str] | None = None
) -> Iterator[tuple[str, _Msg]]:
    """(channel key, message) in file order, streamed (memory stays bounded).

    Both a finished and an unfinished file are read straight through with mcap's
    ``NonSeekingReader`` in file order (the seeking reader's file-order mode decompresses
    the whole file before the first message; its log-time order would shuffle frames after a
    reset). Damage (a cut, a chunk failing its CRC) ends the iteration quietly; its
    description is appended to ``damage`` if given. ``recovered`` only says what to expect.
    """
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, validate_crcs=True, record_size_limit=1 << 30)
        source = reader.iter_messages(log_time_order=False)
        while True:
            try:
                _schema, channel, message = next(source)
            except StopIteration:
                return
            except _ANY_DAMAGE as exc:
                if damage is not None and not (recovered and isinstance(exc, _CUT)):
                    damage.append(f"{type(exc).__name__} {exc}".strip())
                return
            key = _TOPIC_KEY.get(channel.topic)
            if key is not None:
                yield key, _Msg(message)


def _is_complete(path: Path) -> bool:
    """True when the file has its summary and footer (it was finished)."""
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        return summary is not None
    except _ANY_DAMAGE:
        return False


def open_recording(path: str | Path, *, recover: bool = True) -> Recording:
    """Open a recording; recover an unfinished or cut one.

    Parameters
    ----------
    path : str or Path
    recover : bool
        Read an unfinished or cut file straight through and keep every complete frame
        (``recovered`` is then true). False: such a file raises :class:`RecordingError`
        saying how many frames could be recovered.

    Raises
    ------
    RecordingError
        The file is missing, empty, not MCAP, not an Otelo recording, holds no complete
        frame, or is unfinished and ``recover`` is false; the message says what was found.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        with open(p, "rb") as f:
            head = f.read(len(_MAGIC))
    except OSError as exc:
        raise RecordingError(f"{p}: cannot read: {exc.strerror or exc}") from None
    if size == 0:
        raise RecordingError(f"{p}: empty file (0 bytes), nothing to recover")
    if head != _MAGIC:
        if _MAGIC.startswith(head):
            raise RecordingError(
                f"{p}: cut after {size} bytes, before any data: nothing to recover"
            )
        raise RecordingError(f"{p}: not an MCAP file ({size} bytes, no MCAP magic)")
    complete = _is_complete(p)
    counts: dict[str, int] = {}
    metadata: dict[str, Any] = {}
    params: list[Event] = []
    ops: list[Event] = []
    partial: dict[int, set[str]] = {}
    n_frames = 0
    n_msgs = 0  # messages up to the last complete frame or event
    total = 0
    first_t = last_t = None
    damaged = False
    damage: list[str] = []
    try:
        for key, msg in _iter_messages(p, recovered=not complete, damage=damage):
            total += 1
            counts[key] = counts.get(key, 0) + 1
            if key in _FRAME_KEYS:
                got = partial.setdefault(msg.sequence, set())
                got.add(key)
                if len(got) == 4:
                    del partial[msg.sequence]
                    n_frames += 1
                    n_msgs = total
                    t = msg.log_time / 1e9
                    first_t = t if first_t is None else first_t
                    last_t = t
            elif key == "session":
                metadata = json.loads(msg.data)
                n_msgs = total
            elif key in ("params", "operator"):
                ev = _event(key, json.loads(msg.data), msg.sequence)
                (params if key == "params" else ops).append(ev)
                n_msgs = total
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        damaged = True
        if n_frames == 0:
            raise RecordingError(f"{p}: unreadable message ({exc}); nothing to recover") from None
    if not metadata and n_frames == 0:
        what = (
            "not an Otelo recording"
            if complete and not damage
            else "unfinished, cut or damaged before the first complete chunk"
        )
        raise RecordingError(f"{p}: {what} ({size} bytes): no session, no frame to recover")
    if n_frames == 0:
        state = "finished" if complete else "unfinished or cut"
        raise RecordingError(f"{p}: {state} file ({size} bytes) with no complete frame")
    lost = ""
    if not complete:
        lost = (
            f"{n_frames} frames kept, up to t = {last_t:.2f} s; "
            f"the chunk being written when it stopped is lost"
        )
    elif damaged or damage:
        lost = f"{n_frames} frames kept, up to t = {last_t:.2f} s; damaged data after them"
    if lost and not recover:
        state = "unfinished or cut file (no MCAP summary)" if not complete else "damaged file"
        raise RecordingError(
            f"{p}: {state}, {size} bytes; {n_frames} frames up to t = {last_t:.2f} s "
            f"can be recovered"
        )
    return Recording(
        path=p,
        metadata=metadata,
        n_frames=n_frames,
        recovered=bool(lost),
        lost_note=lost,
        params_changes=params,
        operator_actions=ops,
        first_t=first_t,
        last_t=last_t,
        message_counts=counts,
        complete=complete,
        _limit=n_msgs,
    )


# --- results as objects ---------------------------------------------------------------------------
def _tuple(v: Any) -> tuple | None:
    return None if v is None else tuple(v)


def _target_from_dict(d: dict[str, Any]) -> Target:
    u = d.get("uncertainty")
    return Target(
        id=d["id"],
        centroid=tuple(d["centroid"]),
        npix=d["npix"],
        density=d["density"],
        bbox=tuple(d["bbox"]),
        velocity=tuple(d["velocity"]),
        disparity=d["disparity"],
        disparity_v=d["disparity_v"],
        occurrences=d["occurrences"],
        timer=d["timer"],
        terms=dict(d["terms"]),
        raw=dict(d["raw"]),
        interest=d["interest"],
        new=d["new"],
        ssd=d.get("ssd"),
        uncertainty=None
        if u is None
        else Uncertainty(u["lam1"], u["lam2"], tuple(u["u"]), tuple(u["v"])),
        pattern_velocity=_tuple(d.get("pattern_velocity")),
    )


def result_from_dict(d: dict[str, Any]) -> FrameResult:
    """The :class:`FrameResult` of a recorded dict (inverse of ``to_dict(moving=True)``)."""
    c = d["command"]
    counts = c.get("counts", {})
    h = d["head"]
    xy = np.asarray(d.get("moving_xy", []), dtype=float).reshape(-1, 2)
    return FrameResult(
        frame=d["frame"],
        t=d["t"],
        processed=d["processed"],
        motion=d["motion"],
        targets=tuple(_target_from_dict(t) for t in d["targets"]),
        selected_id=d["selected_id"],
        tracked_id=d["tracked_id"],
        command=HeadCommand(
            kind=c["kind"],
            tilt=c["tilt"],
            verg_dom=c["verg_dom"],
            verg_nondom=c["verg_nondom"],
            counts=(
                counts.get("tilt", 0),
                counts.get("verg_dom", 0),
                counts.get("verg_nondom", 0),
            ),
        ),
        reorientation=d["reorientation"],
        held=d["held"],
        head=HeadState(**h),
        filtered_centroid=_tuple(d["filtered_centroid"]),
        fixation_error=_tuple(d["fixation_error"]),
        image_size=tuple(d["image_size"]),
        stage_ms=dict(d.get("stage_ms", {})),
        moving_xy=xy,
        moving_weight=np.asarray(d.get("moving_weight", []), dtype=np.int32),
        moving_target=np.asarray(d.get("moving_target", []), dtype=np.int32),
    )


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
    reset); other events and actions (pause, step, preset, ...) change nothing of it."""
    action = ev.data.get("action")
    if action == "attend":
        tracker.attend(ev.data.get("target_id"))
    elif action == "release":
        tracker.attend(None)
    elif action == "static-search":
        tracker.force_static_search()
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
