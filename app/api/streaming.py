"""Session events into asyncio, and the framing of the MJPEG and SSE streams.

The engine calls back from its own thread; :class:`EventFeed` and :class:`FrameWaiter` hand
its events to the running asyncio loop. :func:`paced_parts` writes one MJPEG body in either
framing (:func:`part` for tools, :func:`browser_part` for an ``<img>``).
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any

from fastapi import Request
from fastapi.responses import StreamingResponse

from app import render
from app.session import Session

from .responses import dumps

__all__ = [
    "MJPEG_FPS",
    "EventFeed",
    "FrameWaiter",
    "ImageCache",
    "browser_part",
    "frame_event",
    "multipart",
    "paced_parts",
    "part",
    "sse",
]

MJPEG_FPS = 30.0
"""Default image rate of an MJPEG stream: a display's rate, whatever the engine's (above
25 so that a 25 fps camera's frames are each sent as they come, not up to a period later).
The console's view (``view=console``) is capped by the console's rendering rate instead."""
_MJPEG_IDLE_S = 2.0  # while no frame comes, check this often whether the client left
_BOUNDARY = "frame"
_OPEN = f"--{_BOUNDARY}\r\n".encode()
_NEXT = f"\r\n--{_BOUNDARY}\r\n".encode()
_LAST = f"\r\n--{_BOUNDARY}--\r\n".encode()
_NEXT_HEAD = b"Content-Type: image/jpeg\r\n\r\n"


class EventFeed:
    """Session events handed to the running asyncio loop through a bounded queue.

    ``session.subscribe`` calls back from the engine thread (and from request threads); the
    callback only schedules a put on the loop, which drops the oldest item when full.
    """

    def __init__(self, session: Session, kinds: frozenset[str], maxsize: int) -> None:
        self._loop = asyncio.get_running_loop()
        self._queue: asyncio.Queue[tuple[str, Any]] = asyncio.Queue(maxsize)
        self._kinds = kinds
        self.dropped = 0
        self._unsubscribe: Callable[[], None] | None = session.subscribe(self._on_event)

    def _on_event(self, kind: str, payload: Any) -> None:
        if kind not in self._kinds:
            return
        try:
            self._loop.call_soon_threadsafe(self._put, (kind, payload))
        except RuntimeError:  # loop already closed: the client is gone
            pass

    def _put(self, item: tuple[str, Any]) -> None:
        if self._queue.full():
            self._queue.get_nowait()
            self.dropped += 1
        self._queue.put_nowait(item)

    async def get(self, timeout: float) -> tuple[str, Any] | None:
        """Next event, or None after ``timeout`` seconds without one."""
        try:
            return await asyncio.wait_for(self._queue.get(), timeout)
        except TimeoutError:
            return None

    def close(self) -> None:
        """Stop listening to the session."""
        if self._unsubscribe is not None:
            self._unsubscribe()
            self._unsubscribe = None


class FrameWaiter:
    """Wakes an asyncio task when the session has a frame other than ``last``.

    The engine calls back on every frame; the callback does nothing (one attribute test)
    unless a task is waiting, so an idle or rate-capped stream costs the engine nothing
    per frame.
    """

    def __init__(self, session: Session) -> None:
        self._session = session
        self._loop = asyncio.get_running_loop()
        self._event: asyncio.Event | None = None
        self._unsubscribe: Callable[[], None] | None = session.subscribe(self._on_event)

    def _on_event(self, kind: str, payload: Any) -> None:
        event = self._event
        if event is None or kind != "frame":
            return
        self._event = None
        try:
            self._loop.call_soon_threadsafe(event.set)
        except RuntimeError:  # loop already closed: the client is gone
            pass

    async def wait(self, last: Any, timeout: float) -> bool:
        """Until a frame newer than ``last`` is there (True) or ``timeout`` s pass."""
        event = asyncio.Event()
        self._event = event
        snap = self._session.latest()
        if snap is not None and snap is not last:
            self._event = None
            return True
        try:
            await asyncio.wait_for(event.wait(), timeout)
            return True
        except TimeoutError:
            self._event = None
            return False

    def close(self) -> None:
        """Stop listening to the session."""
        if self._unsubscribe is not None:
            self._unsubscribe()
            self._unsubscribe = None


class ImageCache:
    """The last JPEG per (camera, layers, scale): clients of one stream that ask for the
    same frame share one encoding (at full speed they rarely ask for the same frame: the
    console's own view, :class:`app.display.DisplayImages`, renders once for all)."""

    def __init__(self, session: Session) -> None:
        self._session = session
        self._lock = threading.Lock()
        self._last: dict[tuple[str, tuple[str, ...], int], tuple[Any, int, bytes]] = {}

    def jpeg(self, snap: Any, camera: str, layers: tuple[str, ...], scale: int) -> bytes:
        """The JPEG of ``camera`` in ``snap`` with ``layers`` drawn, ``scale`` times up."""
        key = (camera, layers, scale)
        version = self._session.params_version
        with self._lock:
            hit = self._last.get(key)
            if hit is not None and hit[0] is snap and hit[1] == version:
                return hit[2]
            image = snap.frame.dominant if camera == "dominant" else snap.frame.nondominant
            rgb = render.render_view(
                image,
                snap.result,
                self._session.params,
                camera=camera,
                layers=layers,
                scale=scale,
                label=f"frame {snap.frame.index}",
            )
            data = render.to_jpeg(rgb)
            self._last[key] = (snap, version, data)
            return data


def frame_event(snap: Any) -> dict[str, Any]:
    """Small summary of a frame snapshot for the event stream (fields read, none computed)."""
    res = snap.result
    return {
        "frame": res.frame,
        "index": snap.frame.index,
        "t": res.t,
        "processed": res.processed,
        "motion": res.motion,
        "selected_id": res.selected_id,
        "tracked_id": res.tracked_id,
        "attended_id": res.attended_id,
        "attended_lost_s": res.attended_lost_s,
        "n_targets": len(res.targets),
        "reorientation": res.reorientation,
        "wall": snap.wall,
        "process_ms": snap.process_ms,
    }


def sse(kind: str, data: Any, event_id: int) -> bytes:
    """One Server-Sent Event."""
    return f"id: {event_id}\nevent: {kind}\ndata: {dumps(data)}\n\n".encode()


def multipart(parts: AsyncIterator[bytes]) -> StreamingResponse:
    """An MJPEG response (multipart/x-mixed-replace) of ``parts``, never cached."""
    return StreamingResponse(
        parts,
        media_type=f"multipart/x-mixed-replace; boundary={_BOUNDARY}",
        headers={"Cache-Control": "no-cache, no-store", "X-Accel-Buffering": "no"},
    )


def part(jpeg: bytes, frame: int, last: bool = False) -> bytes:
    """One part for tools, with its length and frame number, closed by the next boundary at
    once (the stream opens with ``_OPEN``): a reader that splits at boundaries has the part
    without waiting for the next frame. Browsers: see :func:`browser_part`."""
    head = f"Content-Type: image/jpeg\r\nX-Frame: {frame}\r\nContent-Length: {len(jpeg)}\r\n\r\n"
    return head.encode() + jpeg + (_LAST if last else _NEXT)


def browser_part(jpeg: bytes, last: bool = False) -> bytes:
    """One part for a browser's ``<img>``: its headers went out with the part before, and it
    is closed by the next boundary *and the next part's headers* at once.

    Chromium (Blink's multipart image parser) shows part N only when it has parsed the
    headers of part N+1; closed by the boundary alone, every image stood one part late on
    the screen (a paused console showed the frame before the held one). The headers sent
    ahead cannot name the next part's length or frame, so this framing has neither: for
    tools, the plain streams keep ``Content-Length`` and ``X-Frame`` (see :func:`part`).
    """
    return jpeg + (_LAST if last else _NEXT + _NEXT_HEAD)


async def paced_parts(
    request: Request,
    frames: int | None,
    period: float,
    browser: bool,
    next_image: Callable[[float], Awaitable[tuple[bytes, int] | None]],
) -> AsyncIterator[bytes]:
    """The MJPEG body of one stream: ``next_image(timeout)`` gives (JPEG, frame) once
    there is a new one, or None after ``timeout`` s (the client is then checked for);
    at most one image per ``period`` s, ``frames`` in all (None: until the client goes),
    in :func:`browser_part` or :func:`part` framing."""
    sent, next_t = 0, 0.0
    yield _OPEN + (_NEXT_HEAD if browser else b"")
    while frames is None or sent < frames:
        wait = next_t - time.perf_counter()
        if wait > 0:
            await asyncio.sleep(wait)
        got = await next_image(_MJPEG_IDLE_S)
        if got is None:
            if await request.is_disconnected():
                break
            continue
        next_t = time.perf_counter() + period
        sent += 1
        jpeg, frame = got
        end = sent == frames
        yield browser_part(jpeg, end) if browser else part(jpeg, frame, end)
