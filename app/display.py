"""The console's stereo pair as JPEG, rendered once per display tick for every viewer.

The console draws the pair with its overlay choices at the display rate
(:data:`app.console.IMAGE_HZ`), whether or not a browser watches; every browser's image
panel is an MJPEG stream of these bytes (``/api/stream/{camera}.mjpg?view=console``). The
cost of the views is thus one rendering per tick, the same with no viewer as with ten: a
viewer adds only the sending.
"""

from __future__ import annotations

import asyncio
import threading
from dataclasses import dataclass
from typing import Any

__all__ = ["DisplayFrame", "DisplayImages"]


@dataclass(frozen=True)
class DisplayFrame:
    """One rendered pair: ``seq`` counts publications, ``frame`` is the source frame."""

    seq: int
    frame: int
    dominant: bytes
    nondominant: bytes

    def jpeg(self, camera: str) -> bytes:
        return self.dominant if camera == "dominant" else self.nondominant


class DisplayImages:
    """Latest :class:`DisplayFrame`, with an asyncio wait for the next one (thread-safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._latest: DisplayFrame | None = None
        self._seq = 0
        self._waiters: list[tuple[Any, asyncio.Event]] = []

    def publish(self, frame: int, dominant: bytes, nondominant: bytes) -> DisplayFrame:
        with self._lock:
            self._seq += 1
            self._latest = DisplayFrame(self._seq, int(frame), dominant, nondominant)
            waiters, self._waiters = self._waiters, []
            out = self._latest
        for loop, event in waiters:
            try:
                loop.call_soon_threadsafe(event.set)
            except RuntimeError:  # that loop is closed: its client is gone
                pass
        return out

    def latest(self) -> DisplayFrame | None:
        return self._latest

    async def next_after(self, seq: int, timeout: float) -> DisplayFrame | None:
        """Await the first frame with ``seq`` above ``seq`` (None after ``timeout`` s)."""
        event = asyncio.Event()
        with self._lock:
            cur = self._latest
            if cur is not None and cur.seq > seq:
                return cur
            self._waiters.append((asyncio.get_running_loop(), event))
        try:
            await asyncio.wait_for(event.wait(), timeout)
        except TimeoutError:
            with self._lock:
                self._waiters = [w for w in self._waiters if w[1] is not event]
        cur = self._latest
        return cur if cur is not None and cur.seq > seq else None


FRAME_CODE_JS = """(id) => {
    // The frame number app.render.draw_frame_code wrote into <img id=id> (null if none).
    const img = document.getElementById(id);
    if (!img || !img.naturalWidth) return null;
    const W = img.naturalWidth, H = img.naturalHeight, BITS = 16, CELL = 8;
    const c = window.__oteloCode || (window.__oteloCode = document.createElement('canvas'));
    c.width = BITS * CELL; c.height = CELL;
    const y0 = Math.floor((H - CELL) / CELL) * CELL;
    const x0 = Math.floor((W - BITS * CELL) / CELL) * CELL;
    const ctx = c.getContext('2d', {willReadFrequently: true});
    ctx.drawImage(img, x0, y0, BITS * CELL, CELL, 0, 0, BITS * CELL, CELL);
    const d = ctx.getImageData(0, 0, BITS * CELL, CELL).data;
    let n = 0;
    for (let i = 0; i < BITS; i++) {
        let s = 0;
        for (let y = 2; y < CELL - 2; y++)
            for (let x = 2; x < CELL - 2; x++) s += d[(y * BITS * CELL + i * CELL + x) * 4];
        n = (n << 1) | (s / ((CELL - 4) * (CELL - 4)) > 128 ? 1 : 0);
    }
    return n;
}"""
"""JavaScript reading the frame code of an image element (a canvas ``getImageData``; the
streams are served with CORS to the console so the canvas is readable)."""
