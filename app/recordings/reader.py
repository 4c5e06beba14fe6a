"""Read a recording (:mod:`app.recordings.writer`) back: frames, results, parameters, actions.

::

    rec = open_recording("recordings/x.mcap")   # RecordingError if unreadable
    rec.metadata, rec.n_frames, rec.recovered    # recovered: the file was never finished
    for f in rec.frames(): f.dominant, f.head, f.result   # result: the recorded dict
    f.truth                                      # a simulator's ground truth, or None
    for res in rec.as_recorded(): ...            # the recorded results as FrameResult objects
    for kind, item in rec.items(): ...           # frames and events in file order

A finished file is read with the MCAP summary (``make_reader``). A file that was never
finished (the recording process was killed) or was cut has no summary: it is read straight
through and every frame of its complete chunks is recovered; ``recovered`` and
``lost_note`` say so. An empty file, a file that is not MCAP, or one with no complete frame
raises :class:`RecordingError` with a one-line message. Re-running a recording is
:mod:`app.recordings.rerun`.
"""

from __future__ import annotations

import base64
import functools
import json
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Message

from tracker import FrameResult, HeadState, Params
from tracker.sim import Truth

from .schema import TOPICS
from .truth import truth_from_message

result_from_dict = FrameResult.from_dict
"""A recorded result dict back to a :class:`tracker.FrameResult` (its ``from_dict``)."""

__all__ = [
    "RecordingError",
    "Recording",
    "RecordedFrame",
    "Event",
    "open_recording",
    "result_from_dict",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The first bytes of every MCAP file."""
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
    (:class:`app.loop.thread.Frame`); :attr:`truth` is the simulator's ground truth where it
    was recorded (:mod:`app.recordings.truth`), else None (a camera, a virtual head, a file of
    before 2026-12-25). ``result`` is the recorded ``FrameResult.to_dict(moving=True)``;
    ``seq`` the frame's number in the file; ``wall`` its Unix time at recording;
    ``process_ms`` the tracker's time; ``truth_data`` the ``/truth`` message as recorded.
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
    truth_data: bytes | None = field(default=None, repr=False)

    @functools.cached_property
    def truth(self) -> Truth | None:
        """The frame's ground truth, decoded when first asked for (a reader that does not ask,
        such as an open-loop re-run, does not pay for it: 0.2 ms a frame at 160 x 120).

        Raises
        ------
        RecordingError
            The message cannot be read (damaged, or of another format); it names the frame.
        """
        if self.truth_data is None:
            return None
        try:
            return truth_from_message(self.truth_data)
        except (KeyError, TypeError, ValueError, zlib.error) as exc:
            raise RecordingError(
                f"frame {self.seq}: its /truth message cannot be read ({type(exc).__name__}: {exc})"
            ) from None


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
        truths: dict[int, bytes] = {}  # a frame's truth, written before its images
        if self._limit == 0:
            return
        for n, (key, msg) in enumerate(_iter_messages(self.path, recovered=not self.complete)):
            if key == "truth":
                truths[msg.sequence] = msg.data
            elif key in _FRAME_KEYS:
                parts = partial.setdefault(msg.sequence, {})
                parts[key] = msg.data
                parts.setdefault("_t", msg.log_time)
                if len(parts) == 5:
                    del partial[msg.sequence]
                    truth = truths.pop(msg.sequence, None)
                    yield "frame", _decode_frame(msg.sequence, parts, truth)
                    for stale in [s for s in partial if s < msg.sequence]:
                        del partial[stale]  # incomplete frame (cannot happen in one file)
                    for stale in [s for s in truths if s < msg.sequence]:
                        del truths[stale]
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


def _decode_frame(seq: int, parts: dict[str, Any], truth: bytes | None = None) -> RecordedFrame:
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
        truth_data=truth,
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
    size = _mcap_size(p)
    complete = _is_complete(p)
    scan = _scan(p, complete)
    _need_frames(p, scan, complete, size)
    lost = ""
    if not complete:
        lost = (
            f"{scan.n_frames} frames kept, up to t = {scan.last_t:.2f} s; "
            f"the chunk being written when it stopped is lost"
        )
    elif scan.damaged or scan.damage:
        lost = (
            f"{scan.n_frames} frames kept, up to t = {scan.last_t:.2f} s; damaged data after them"
        )
    if lost and not recover:
        state = "unfinished or cut file (no MCAP summary)" if not complete else "damaged file"
        raise RecordingError(
            f"{p}: {state}, {size} bytes; {scan.n_frames} frames up to t = {scan.last_t:.2f} s "
            f"can be recovered"
        )
    return Recording(
        path=p,
        metadata=scan.metadata,
        n_frames=scan.n_frames,
        recovered=bool(lost),
        lost_note=lost,
        params_changes=scan.params,
        operator_actions=scan.ops,
        first_t=scan.first_t,
        last_t=scan.last_t,
        message_counts=scan.counts,
        complete=complete,
        _limit=scan.n_msgs,
    )


def is_recording(path: str | Path) -> bool:
    """Whether ``path`` is a file that starts as an MCAP file does (one cut before its
    magic ended too), read without the MCAP library."""
    try:
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
    except OSError:
        return False
    return bool(head) and MCAP_MAGIC.startswith(head)


def _mcap_size(p: Path) -> int:
    """The size of ``p``; RecordingError if it is unreadable, empty or not MCAP."""
    try:
        size = p.stat().st_size
        with open(p, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise RecordingError(f"{p}: cannot read: {exc.strerror or exc}") from None
    if size == 0:
        raise RecordingError(f"{p}: empty file (0 bytes), nothing to recover")
    if head != MCAP_MAGIC:
        if MCAP_MAGIC.startswith(head):
            raise RecordingError(
                f"{p}: cut after {size} bytes, before any data: nothing to recover"
            )
        raise RecordingError(f"{p}: not an MCAP file ({size} bytes, no MCAP magic)")
    return size


@dataclass
class _Scan:
    """What one pass over a file's messages found."""

    counts: dict[str, int] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)
    params: list[Event] = field(default_factory=list)
    ops: list[Event] = field(default_factory=list)
    n_frames: int = 0
    n_msgs: int = 0  # messages up to the last complete frame or event
    first_t: float | None = None
    last_t: float | None = None
    damaged: bool = False
    damage: list[str] = field(default_factory=list)


def _scan(p: Path, complete: bool) -> _Scan:
    """Count the complete frames and read the session, parameter and operator messages."""
    scan = _Scan()
    partial: dict[int, set[str]] = {}
    total = 0
    try:
        for key, msg in _iter_messages(p, recovered=not complete, damage=scan.damage):
            total += 1
            scan.counts[key] = scan.counts.get(key, 0) + 1
            if key in _FRAME_KEYS:
                got = partial.setdefault(msg.sequence, set())
                got.add(key)
                if len(got) == 4:
                    del partial[msg.sequence]
                    scan.n_frames += 1
                    scan.n_msgs = total
                    t = msg.log_time / 1e9
                    scan.first_t = t if scan.first_t is None else scan.first_t
                    scan.last_t = t
            elif key == "session":
                scan.metadata = json.loads(msg.data)
                scan.n_msgs = total
            elif key in ("params", "operator"):
                ev = _event(key, json.loads(msg.data), msg.sequence)
                (scan.params if key == "params" else scan.ops).append(ev)
                scan.n_msgs = total
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        scan.damaged = True
        if scan.n_frames == 0:
            raise RecordingError(f"{p}: unreadable message ({exc}); nothing to recover") from None
    return scan


def _need_frames(p: Path, scan: _Scan, complete: bool, size: int) -> None:
    """RecordingError unless the file is an Otelo recording with a complete frame."""
    if not scan.metadata and scan.n_frames == 0:
        what = (
            "not an Otelo recording"
            if complete and not scan.damage
            else "unfinished, cut or damaged before the first complete chunk"
        )
        raise RecordingError(f"{p}: {what} ({size} bytes): no session, no frame to recover")
    if scan.n_frames == 0:
        state = "finished" if complete else "unfinished or cut"
        raise RecordingError(f"{p}: {state} file ({size} bytes) with no complete frame")
