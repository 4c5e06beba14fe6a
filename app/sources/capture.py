"""One camera's capture thread: latest-frame semantics, failure detection and reconnection.

A :class:`CaptureThread` owns one capture object (an OpenCV ``VideoCapture`` or anything with
``isOpened()``, ``grab()``, ``retrieve()`` and ``release()``; ``read()`` alone also works) and
reads it as fast as the camera delivers, in its own daemon thread:

- **Capture time**: ``clock()`` (``time.monotonic``) right after ``grab()`` returns, i.e. when
  the driver handed the frame over, before decoding (``retrieve()``). Driver latency is not
  compensated: it is the same for identical cameras and cancels in the pairing skew.
- **Latest frame**: every frame is converted to the tracker's grey images in this thread and
  put in a short ring (``buffer`` entries, default 4, enough for time pairing). A reader
  slower than the camera therefore always finds the newest frame; the frames it never took
  are counted as ``drops`` (exactly: the sequence numbers skipped between two frames taken).
  No queue builds up, so the tracker never processes a stale backlog.
- **Failure**: a ``grab()`` that returns False ``fail_after`` times in a row (default 3), an
  exception, or an open that fails marks the camera ``failed`` (with the message) and releases
  it; the thread then retries opening it with exponential backoff (``backoff_initial`` 0.25 s,
  doubling up to ``backoff_max`` 4 s; reset by the first good frame after a reconnection).
  A camera that is open but has delivered nothing for ``stall_s`` (2 s) reports ``stalled``.
- **Head at capture time**: an optional ``on_capture`` callback (the source's head reader) is
  called right after ``grab()``; its value is stored with the frame.

Thread safety: the ring is guarded by a :class:`threading.Condition` shared with the source
(passed in), which is notified on every new frame, so the source can wait on several cameras.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

__all__ = ["Capture", "Captured", "CaptureThread"]


class Capture(Protocol):
    """The part of ``cv2.VideoCapture`` a capture thread uses."""

    def isOpened(self) -> bool: ...  # noqa: N802 - OpenCV's name

    def grab(self) -> bool: ...

    def retrieve(self) -> tuple[bool, np.ndarray | None]: ...

    def release(self) -> None: ...


@dataclass(frozen=True)
class Captured:
    """One frame as stored by a capture thread.

    Attributes
    ----------
    seq : int
        Sequence number in this camera (0 first, never reused across reconnections).
    t : float
        Capture time (s, the thread's clock).
    wall : float
        ``time.monotonic()`` when the frame was stored (for ages and waits).
    views : tuple of numpy.ndarray
        The processed images (one for a camera, two for a side-by-side camera).
    head : Any
        The ``on_capture`` callback's value (a HeadState) or None.
    """

    seq: int
    t: float
    wall: float
    views: tuple[np.ndarray, ...]
    head: Any = None


class CaptureThread:
    """Reads one camera in a background thread (see the module docstring).

    Parameters
    ----------
    name : str
        Name in status reports (``dominant``, ``nondominant``, ``stereo``).
    opener : callable
        ``opener() -> Capture``; called for the first open and every reconnection. May raise.
    process : callable
        ``process(raw_image) -> tuple of uint8 images`` (grey conversion, resizing, split).
    cond : threading.Condition, optional
        Notified on every stored frame (shared between the cameras of one source).
    device : str
        Description of the device for status reports.
    on_capture : callable, optional
        Called after each successful ``grab()``; its value is stored with the frame.
    clock : callable
        Capture-time clock (default ``time.monotonic``).
    buffer : int
        Ring size (most recent frames kept for pairing).
    fail_after : int
        Consecutive failed grabs that mark the camera failed.
    backoff_initial, backoff_max : float
        Reconnection delays (s): first retry, and the cap of the doubling.
    stall_s : float
        Age of the last frame beyond which an open camera reports ``stalled``.
    """

    def __init__(
        self,
        name: str,
        opener: Callable[[], Capture],
        process: Callable[[np.ndarray], tuple[np.ndarray, ...]],
        *,
        cond: threading.Condition | None = None,
        device: str = "",
        on_capture: Callable[[], Any] | None = None,
        clock: Callable[[], float] = time.monotonic,
        buffer: int = 4,
        fail_after: int = 3,
        backoff_initial: float = 0.25,
        backoff_max: float = 4.0,
        stall_s: float = 2.0,
    ) -> None:
        if buffer < 1 or fail_after < 1:
            raise ValueError("buffer and fail_after must be >= 1")
        if not (0.0 < backoff_initial <= backoff_max):
            raise ValueError("need 0 < backoff_initial <= backoff_max")
        self.name = name
        self.device = device
        self.opener = opener
        self.process = process
        self.cond = cond if cond is not None else threading.Condition()
        self.on_capture = on_capture
        self.clock = clock
        self.fail_after = int(fail_after)
        self.backoff_initial = float(backoff_initial)
        self.backoff_max = float(backoff_max)
        self.stall_s = float(stall_s)
        self._ring: deque[Captured] = deque(maxlen=int(buffer))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._seq = 0
        self.state = "connecting"
        self.message = ""
        self.frames = 0
        self.drops = 0
        self.failures = 0
        self.reconnects = 0
        self.opens = 0
        self._consumed = -1
        self._period = None  # EMA of the frame interval (s)
        self._last_wall: float | None = None

    # --- lifecycle --------------------------------------------------------------------------
    def start(self) -> CaptureThread:
        """Start the thread (no-op if running); returns self."""
        if self._thread is None or not self._thread.is_alive():
            self._stop.clear()
            self._thread = threading.Thread(
                target=self._run, name=f"otelo-capture-{self.name}", daemon=True
            )
            self._thread.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        """Ask the thread to end and wait up to ``timeout`` s (the capture is released)."""
        self._stop.set()
        with self.cond:
            self.cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout)
        self._thread = None

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # --- reader side (call with ``cond`` held) ------------------------------------------------
    def fresh(self) -> list[Captured]:
        """Frames not yet consumed, oldest first (call with ``cond`` held)."""
        return [c for c in self._ring if c.seq > self._consumed]

    def candidates(self) -> list[Captured]:
        """Frames not older than the last one taken (it included), oldest first: the possible
        partners of a pair, so that an image may serve two pairs when the other camera's next
        frame is nearer to it in time (call with ``cond`` held)."""
        return [c for c in self._ring if c.seq >= self._consumed]

    def newest(self) -> Captured | None:
        """The most recent frame, consumed or not (call with ``cond`` held)."""
        return self._ring[-1] if self._ring else None

    def consume(self, item: Captured) -> int:
        """Mark ``item`` as taken; returns the frames skipped since the last one taken."""
        skipped = max(0, item.seq - self._consumed - 1)
        self.drops += skipped
        self._consumed = max(self._consumed, item.seq)
        return skipped

    def reset_counts(self) -> None:
        """Restart the frame and drop counters (frames already captured count as consumed)."""
        with self.cond:
            self.frames = 0
            self.drops = 0
            self._consumed = self._seq - 1

    @property
    def period(self) -> float | None:
        """Measured frame interval (s, exponential average), None before two frames."""
        return self._period

    def status(self) -> dict[str, Any]:
        """``name``, ``device``, ``ok``, ``state`` (ok, connecting, failed, stalled, stopped),
        ``message``, ``frames``, ``drops``, ``failures``, ``reconnects``, ``last_frame_age_s``,
        ``fps`` (measured)."""
        with self.cond:
            last = self._ring[-1].wall if self._ring else None
            state = self.state
            if not self.alive and state not in ("failed",):
                state = "stopped"
            age = None if last is None else time.monotonic() - last
            if state == "ok" and age is not None and age > self.stall_s:
                state = "stalled"
            return {
                "name": self.name,
                "device": self.device,
                "ok": state == "ok",
                "state": state,
                "message": self.message,
                "frames": self.frames,
                "drops": self.drops,
                "failures": self.failures,
                "reconnects": self.reconnects,
                "last_frame_age_s": age,
                "fps": (1.0 / self._period) if self._period else None,
            }

    # --- thread -----------------------------------------------------------------------------
    def _set(self, state: str, message: str = "") -> None:
        with self.cond:
            self.state = state
            self.message = message
            self.cond.notify_all()

    def _open(self) -> Capture | None:
        try:
            cap = self.opener()
        except Exception as exc:  # noqa: BLE001 - any driver error is a failed open
            self._set("failed", f"open failed: {type(exc).__name__}: {exc}")
            return None
        if cap is None or not cap.isOpened():
            if cap is not None:
                _release(cap)
            self._set("failed", f"cannot open {self.device or self.name}")
            return None
        self.opens += 1
        if self.opens > 1:
            self.reconnects += 1
        self._set("ok", "reconnected" if self.opens > 1 else "")
        return cap

    def _read(self, cap: Capture) -> tuple[bool, np.ndarray | None, float, Any]:
        if hasattr(cap, "grab") and hasattr(cap, "retrieve"):
            ok = bool(cap.grab())
            t = self.clock()
            if not ok:
                return False, None, t, None
            head = self.on_capture() if self.on_capture is not None else None
            ok, img = cap.retrieve()
            return bool(ok) and img is not None, img, t, head
        ok, img = cap.read()  # type: ignore[attr-defined]
        t = self.clock()
        head = self.on_capture() if (ok and self.on_capture is not None) else None
        return bool(ok) and img is not None, img, t, head

    def _run(self) -> None:
        cap: Capture | None = None
        delay = self.backoff_initial
        bad = 0
        try:
            while not self._stop.is_set():
                if cap is None:
                    cap = self._open()
                    if cap is None:
                        self._stop.wait(delay)
                        delay = min(delay * 2.0, self.backoff_max)
                        continue
                    bad = 0
                try:
                    ok, img, t, head = self._read(cap)
                    if ok:
                        views = self.process(img)  # type: ignore[arg-type]
                except Exception as exc:  # noqa: BLE001 - unplugging may raise in the driver
                    ok, msg = False, f"read error: {type(exc).__name__}: {exc}"
                    bad = self.fail_after
                else:
                    msg = "read failed"
                if not ok:
                    bad += 1
                    if bad >= self.fail_after:
                        self.failures += 1
                        _release(cap)
                        cap = None
                        self._last_wall = None  # measure the interval afresh when back
                        self._set("failed", f"{msg} ({bad} in a row); retrying")
                        self._stop.wait(delay)
                        delay = min(delay * 2.0, self.backoff_max)
                    continue
                bad = 0
                delay = self.backoff_initial
                now = time.monotonic()
                with self.cond:
                    if self._last_wall is not None:
                        dt = now - self._last_wall
                        if self._period is None:
                            self._period = dt
                        elif dt < 3.0 * self._period:  # a gap is not a frame interval
                            self._period = 0.8 * self._period + 0.2 * dt
                    self._last_wall = now
                    self._ring.append(Captured(self._seq, t, now, views, head))
                    self._seq += 1
                    self.frames += 1
                    if self.state != "ok":
                        self.state, self.message = "ok", "reconnected"
                    self.cond.notify_all()
        finally:
            if cap is not None:
                _release(cap)


def _release(cap: Any) -> None:
    try:
        cap.release()
    except Exception:  # noqa: BLE001 - releasing an unplugged device may fail
        pass
