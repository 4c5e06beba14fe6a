"""Record a session to MCAP: both images, the encoders, the full tracker result, parameters
and operator actions, frame by frame, so that a run can be replayed and re-analysed.

One file per session (``recordings/<UTC time>-<source>.mcap``), JSON messages with JSON
schemas, readable by Foxglove and by :mod:`app.recordings.rerun`::

    with Recorder(path, source="sim:B", scenario="B", seed=1, fps=25.0, params=p) as rec:
        rec.attach(runner)          # every frame of the runner is recorded
        runner.run()

Channels (schema name in brackets):

- ``/camera/dominant``, ``/camera/nondominant`` [``foxglove.RawImage``]: the stereo pair,
  ``mono8``, lossless;
- ``/head`` [``otelo.HeadState/1``]: the encoder reading of the frame (``HeadState.to_dict()``,
  plus ``counts``, ``frame``, ``t``, ``wall`` and ``process_ms``);
- ``/tracker/result`` [``otelo.FrameResult/1``]: ``FrameResult.to_dict(moving=True)``;
- ``/params`` [``otelo.Params/1``]: the full parameter set at the start and at every change;
- ``/operator`` [``otelo.Operator/1``]: operator actions (attend, release, pause, ...);
- ``/session`` [``otelo.Session/1``]: metadata, once, before the first frame;
- ``/truth`` [``otelo.Truth/1``]: a simulated source's ground truth of the frame
  (:mod:`app.recordings.truth`), before its images; no message where the source has none.

Timestamps (log and publish time) are the frame times in nanoseconds; a parameter change or an
operator action takes the time of the latest frame. The four messages of a frame (five with
its truth) share their MCAP ``sequence`` (the number of frames recorded before it). A
parameter change and an operator action carry ``frame``: the tracker frame number before
which it takes effect, so that :func:`app.recordings.rerun.rerun` applies it exactly where
the live run did.

Crash safety: messages are grouped in small compressed chunks (``chunk_size`` bytes, or
``max_chunk_s`` seconds, whichever comes first) and every finished chunk goes to the
operating system at once (the file is unbuffered), so a process killed by SIGKILL loses at
most the open chunk: one frame at 160 x 120 (a frame is larger than 64 KiB), or half a
second of smaller frames. Chunks hold whole frames (they are closed between frames). An
unfinished file lacks the MCAP summary; :func:`app.recordings.rerun.open_recording` recovers it by
reading straight through.
"""

from __future__ import annotations

import base64
import json
import re
import sys
import threading
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

from tracker import FrameResult, HeadState, Params

from .schema import FORMAT_VERSION, OPERATOR_ACTIONS, SCHEMA_NAMES, SCHEMAS, TOPICS
from .truth import has_labels, truth_message

__all__ = [
    "Recorder",
    "RecordingPathError",
    "default_path",
    "unused_path",
    "software_version",
    "OPERATOR_ACTIONS",
    "TOPICS",
    "SCHEMA_NAMES",
]


def software_version() -> str:
    """Installed version of the ``otelo`` distribution, or the source tree's."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("otelo")
    except PackageNotFoundError:
        return "0.1.0"


def default_path(source: str, *, when: datetime | None = None) -> Path:
    """``recordings/<UTC time>-<source>.mcap`` with a filesystem-safe name.

    ``sim:B`` recorded on 2025-03-01 at 12:00:05 UTC gives
    ``recordings/20250301T120005Z-sim_B.mcap``.
    """
    when = when or datetime.now(UTC)
    stamp = when.astimezone(UTC).strftime("%Y%m%dT%H%M%SZ")
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", source).strip("._") or "source"
    return Path("recordings") / f"{stamp}-{safe[:64]}.mcap"


def unused_path(path: str | Path) -> Path:
    """``path``, or, if a file is there, the first of ``<stem>-2<suffix>``, ``-3``, ... that
    is free: two recordings started within one second get :func:`default_path`'s name, and a
    console study keeps an earlier session's file."""
    path = Path(path)
    n = 2
    free = path
    while free.exists():
        free = path.with_name(f"{path.stem}-{n}{path.suffix}")
        n += 1
    return free


def _opened(path: Path) -> _Unbuffered:
    """A new file at ``path`` (its folder made), or :class:`RecordingPathError`."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RecordingPathError(f"{path}: cannot make its folder ({exc.strerror})") from None
    if path.is_dir():  # a folder had been said to be "a file there"
        raise RecordingPathError(f"{path}: is a folder; give a file name") from None
    try:
        return _Unbuffered(path)
    except FileExistsError:
        raise RecordingPathError(
            f"{path}: a file is there; a recording is never overwritten, choose another path"
        ) from None
    except OSError as exc:
        raise RecordingPathError(f"{path}: cannot write ({exc.strerror})") from None


class RecordingPathError(ValueError):
    """A recording's path that cannot be written: a file is there (a recording is never
    overwritten) or the folder cannot be made or written. The message names the path."""


class _Unbuffered:
    """The writer's output: every write goes to the operating system immediately.

    The MCAP writer writes a chunk (and its message indexes) in a few large writes when the
    chunk is finished; without a user-space buffer a finished chunk survives SIGKILL.
    """

    def __init__(self, path: Path) -> None:
        self._f = open(path, "xb", buffering=0)  # noqa: SIM115 - closed by close()
        self._pos = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view.nbytes:
            n = self._f.write(view)
            view = view[n:]
            self._pos += n
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass  # nothing is buffered

    def close(self) -> None:
        self._f.close()


def _ns(t: float) -> int:
    return max(0, int(round(t * 1e9)))


class Recorder:
    """Write one session to an MCAP file.

    Parameters
    ----------
    path : str or Path
        The file (its folder is created). An existing file is replaced.
    source : str
        Where the frames come from, e.g. ``sim:B``.
    scenario : str or None
        Simulated scenario, if any.
    seed : int or None
        Simulator seed, if any.
    fps : float
        Frame rate of the source.
    params : Params
        The tracker's parameters at the start.
    chunk_size : int
        Uncompressed bytes per chunk; a SIGKILL loses at most the open chunk.
    max_chunk_s : float
        A chunk is also closed when it spans this many seconds (frame time or wall time).
    compression : str
        ``zstd`` (default), ``lz4`` or ``none``.
    extra : dict, optional
        More metadata for ``/session`` (JSON-ready), e.g. ``speed_scale``, ``faults``,
        ``duration``; it cannot replace the fields above.

    Notes
    -----
    Thread-safe: frames may come from the runner's thread while actions come from a user
    interface. After :meth:`close`, further calls are ignored (a runner cannot drop a
    listener), and :attr:`frames` stops counting.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        source: str,
        scenario: str | None,
        seed: int | None,
        fps: float,
        params: Params,
        chunk_size: int = 64 * 1024,
        max_chunk_s: float = 0.5,
        compression: str = "zstd",
        extra: dict[str, Any] | None = None,
    ) -> None:
        if chunk_size < 1024:
            raise ValueError(f"chunk_size must be at least 1024 bytes; got {chunk_size}")
        if not isinstance(params, Params):
            raise TypeError(f"params must be a tracker.Params; got {type(params).__name__}")
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}.get(
            compression, CompressionType.NONE
        )
        if compression not in ("zstd", "lz4", "none"):
            raise ValueError(f"compression must be zstd, lz4 or none; got {compression!r}")
        self.path = Path(path)
        self.source = source
        self.scenario = scenario
        self.seed = seed
        self.fps = float(fps)
        self.params = params
        self.extra = dict(extra or {})
        json.dumps(self.extra)  # fails now, not at the first frame
        self.chunk_size = int(chunk_size)
        self.max_chunk_s = float(max_chunk_s)
        self.start_time = datetime.now(UTC)
        self.frames = 0
        self.error: BaseException | None = None
        self._lock = threading.Lock()
        self._closed = False
        self._started = False
        self._last_t = 0.0
        self._last_frame: int | None = None  # tracker frame number of the latest result
        self._runner: Any = None
        self._pending = 0  # bytes added since the last chunk was closed
        self._chunk_t0: float | None = None
        self._chunk_wall0 = time.monotonic()
        self._stream = _opened(self.path)
        # chunks are closed by _maybe_close_chunk only, at frame boundaries: a chunk holds whole
        # frames, so a cut file loses no part of a frame it kept
        self._writer = Writer(self._stream, chunk_size=1 << 40, compression=comp)
        self._writer.start(profile="", library=f"otelo {software_version()}")
        self._channels: dict[str, int] = {}
        for key, topic in TOPICS.items():
            kind = "image" if key in ("dominant", "nondominant") else key
            sid = self._writer.register_schema(
                name=SCHEMA_NAMES[kind],
                encoding="jsonschema",
                data=json.dumps(SCHEMAS[kind]).encode(),
            )
            self._channels[key] = self._writer.register_channel(
                topic=topic,
                message_encoding="json",
                schema_id=sid,
                metadata={"frame_id": key} if kind == "image" else {},
            )

    # --- context manager --------------------------------------------------------------------
    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    # --- writing ------------------------------------------------------------------------------
    def _add(self, key: str, payload: dict[str, Any], t: float, sequence: int) -> None:
        data = json.dumps(payload, separators=(",", ":")).encode()
        ns = _ns(t)
        self._writer.add_message(
            channel_id=self._channels[key],
            log_time=ns,
            publish_time=ns,
            data=data,
            sequence=sequence & 0xFFFFFFFF,
        )
        self._pending += len(data)

    def _maybe_close_chunk(self, t: float, *, force: bool = False) -> None:
        """Close the open chunk when it is big or old enough; it then reaches the OS."""
        if self._chunk_t0 is None:
            self._chunk_t0 = t
        now = time.monotonic()
        if (
            force
            or self._pending >= self.chunk_size
            or abs(t - self._chunk_t0) >= self.max_chunk_s
            or now - self._chunk_wall0 >= self.max_chunk_s
        ):
            self._writer.flush()
            self._pending = 0
            self._chunk_t0 = None
            self._chunk_wall0 = now

    def _start(self, image_size: tuple[int, int] | None) -> None:
        self._started = True
        session = {
            **self.extra,
            "source": self.source,
            "scenario": self.scenario,
            "seed": self.seed,
            "software": "otelo",
            "version": software_version(),
            "start_time": self.start_time.isoformat().replace("+00:00", "Z"),
            "fps": self.fps,
            "image_size": None if image_size is None else list(image_size),
            "format": FORMAT_VERSION,
        }
        self._add("session", session, self._last_t, 0)
        first = 0 if self._last_frame is None else self._last_frame + 1
        msg = {"t": self._last_t, "frame": first, "initial": True, "params": self.params.to_dict()}
        self._add("params", msg, self._last_t, 0)

    def _next_frame(self) -> int:
        """Tracker frame number that the next step will have (where an action applies)."""
        runner = self._runner
        if runner is not None:  # exact when called under runner.locked()
            return int(runner.tracker.frame_count)
        return 0 if self._last_frame is None else self._last_frame + 1

    def record(self, frame: Any, result: FrameResult, *, process_ms: float | None = None) -> bool:
        """Write one stereo pair, its encoder reading and the tracker's result.

        ``frame`` has ``index``, ``t``, ``dominant``, ``nondominant`` (2-D uint8) and ``head``;
        a simulator's frame also its ``truth``, written to ``/truth``.
        Returns False when the recorder is closed.
        """
        with self._lock:
            if self._closed:
                return False
            t = float(frame.t)
            dom, nondom = frame.dominant, frame.nondominant
            if not self._started:
                self._last_t = t
                self._start((int(dom.shape[1]), int(dom.shape[0])))
            seq = self.frames
            truth = getattr(frame, "truth", None)
            if has_labels(truth):
                self._add("truth", truth_message(truth, t), t, seq)
            for key, img in (("dominant", dom), ("nondominant", nondom)):
                self._add(key, _raw_image(img, t, key), t, seq)
            head: HeadState = frame.head
            hd = head.to_dict()
            hd["counts"] = head.counts(
                self.params.counts_per_deg_tilt, self.params.counts_per_deg_verg
            )
            hd["frame"] = int(frame.index)
            hd["t"] = t
            hd["wall"] = time.time()
            hd["process_ms"] = process_ms
            self._add("head", hd, t, seq)
            self._add("result", result.to_dict(moving=True), t, seq)
            self.frames += 1
            self._last_t = t
            self._last_frame = int(result.frame)
            self._maybe_close_chunk(t)
            return True

    def params_changed(self, params: Params, t: float | None = None) -> bool:
        """Record a new parameter set (the whole set); ``t`` defaults to the latest frame's.

        Call it when the set is handed to the tracker, under ``runner.locked()`` in a live
        session, so that the recorded frame number is the one it applies from.
        """
        with self._lock:
            if self._closed:
                return False
            self.params = params
            if not self._started:
                self._start(None)  # the initial set is the new one
                self._maybe_close_chunk(self._last_t, force=True)
                return True
            t = self._last_t if t is None else float(t)
            msg = {
                "t": t,
                "frame": self._next_frame(),
                "initial": False,
                "params": params.to_dict(),
            }
            self._add("params", msg, t, self.frames)
            self._maybe_close_chunk(t, force=True)
            return True

    def operator(self, action: str, t: float | None = None, **fields: Any) -> bool:
        """Record an operator action (see :data:`OPERATOR_ACTIONS`) with its fields.

        ``attend`` takes ``target_id``; ``preset`` takes ``name``. ``t`` defaults to the latest
        frame's time. Like :meth:`params_changed`, call it where the action is applied.
        """
        if action not in OPERATOR_ACTIONS:
            raise ValueError(f"action must be one of {list(OPERATOR_ACTIONS)}; got {action!r}")
        with self._lock:
            if self._closed:
                return False
            if not self._started:
                self._start(None)
            t = self._last_t if t is None else float(t)
            frame = 0 if action == "reset" else self._next_frame()
            msg = {**fields, "action": action, "t": t, "frame": frame}
            self._add("operator", msg, t, self.frames)
            self._maybe_close_chunk(t, force=True)
            return True

    def attach(self, runner: Any) -> Recorder:
        """Record every frame of ``runner`` (a :class:`app.loop.Runner`) from now on.

        A write error stops the recording (``error`` holds it, one line goes to stderr); it
        never stops the runner.
        """
        self._runner = runner

        def on_frame(snap: Any) -> None:
            if self._closed:
                return
            try:
                self.record(snap.frame, snap.result, process_ms=snap.process_ms)
            except Exception as exc:  # noqa: BLE001 - a full disk must not stop the tracker
                self.error = exc
                print(f"otelo: recording to {self.path} stopped: {exc}", file=sys.stderr)
                try:
                    self.close()
                except Exception:  # noqa: BLE001
                    self._closed = True

        runner.add_listener(on_frame)
        self._listener = on_frame
        return self

    def close(self) -> None:
        """Finish the file (summary and footer); idempotent. Detaches from the runner."""
        listener = getattr(self, "_listener", None)
        runner = getattr(self, "_runner", None)
        if listener is not None and runner is not None:
            runner.remove_listener(listener)
            self._listener = None
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                if not self._started:
                    self._start(None)
                self._writer.finish()
            finally:
                self._stream.close()


def _raw_image(img: Any, t: float, frame_id: str) -> dict[str, Any]:
    """``foxglove.RawImage`` (JSON) of a 2-D uint8 image, mono8."""
    if img.ndim != 2 or img.dtype.name != "uint8":
        raise ValueError(f"images must be 2-D uint8; got {img.dtype} {img.shape}")
    h, w = img.shape
    ns = _ns(t)
    return {
        "timestamp": {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000},
        "frame_id": frame_id,
        "width": int(w),
        "height": int(h),
        "encoding": "mono8",
        "step": int(w),
        "data": base64.b64encode(img.tobytes()).decode("ascii"),
    }
