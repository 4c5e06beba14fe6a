"""Stereo from recorded footage: a pair of video files, one side-by-side video, an image folder.

These sources read in the caller's thread (no capture thread: a file is never "behind"), in
one of two modes:

- **fast** (``realtime=False``): every frame, in order, as fast as the reader asks: the run
  is deterministic (same files, same frames, same times).
- **live** (``realtime=True``): frames are paced at the file's rate from the first
  ``grab()`` (frame ``k`` is due ``t_k - t_0`` seconds after it); ``grab()`` sleeps until the
  next frame is due, and a reader slower than the file gets the newest frame that is due, the
  frames in between being skipped without decoding and counted as drops (the latest-frame
  semantics of a camera).

Times: ``t`` is the dominant file's timestamp (``CAP_PROP_POS_MSEC`` of the frame, seconds;
``k / fps`` if the container gives none) or ``k / fps`` for an image folder; a looped source
adds the length of the file on every pass so ``t`` keeps increasing. Two video files are
paired by time: the non-dominant frame taken is the one whose index ``round(t * fps_R)`` is
nearest the dominant frame's time (``skew_ms`` from their actual timestamps; zero for two
files of the same rate).

At the end of the footage (without ``loop``), ``grab()`` returns the last pair flagged
``stale`` with ``t`` advanced by one frame interval, and :attr:`SequenceSource.done` is true;
``n_frames`` (the dominant file's frame count) lets :class:`app.loop.ThreadRunner` stop there.

The image folder convention (``frames:DIR``) is :mod:`app.sources.readers`'s.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from tracker.types import HeadState

if TYPE_CHECKING:
    from app.heads.base import Head

from .base import (
    CommandForwarder,
    Fit,
    Pacer,
    SkewStats,
    SourceError,
    SourceHead,
    StereoFrame,
    split_side_by_side,
    to_tracker_image,
)
from .readers import FolderReader, VideoReader, find_frame_pairs

__all__ = [
    "SequenceSource",
    "video_pair",
    "side_by_side_video",
    "frame_folder",
]

Layout = Literal["pair", "sbs"]


class SequenceSource(CommandForwarder):
    """Stereo pairs from files (see the module docstring).

    Parameters
    ----------
    readers : sequence of VideoReader or FolderReader
        Dominant and non-dominant readers (``layout="pair"``) or one side-by-side reader.
    layout : {"pair", "sbs"}
        Two views, or one side-by-side view (left half = dominant).
    kind : str
        ``video``, ``sbs-video`` or ``frames`` (for ``status()``).
    width, height : int
        Tracker resolution.
    realtime : bool
        Live mode (paced, latest frame) or fast mode (every frame).
    loop : bool
        Start again at the end (``n_frames`` is then None).
    fit : {"crop", "stretch"}
        How views of another aspect ratio are fitted.
    head : Head, optional
        A head (:class:`app.heads.Head`, usually a SafeHead): read at each ``grab()``, given
        every ``command()``.
    unpaired : int
        Unpaired images of a folder (reported).
    """

    def __init__(
        self,
        readers: Sequence[VideoReader | FolderReader],
        *,
        layout: Layout = "pair",
        kind: str = "video",
        width: int = 160,
        height: int = 120,
        realtime: bool = True,
        loop: bool = False,
        fit: Fit = "crop",
        head: Head | None = None,
        unpaired: int = 0,
    ) -> None:
        need = {"pair": 2, "sbs": 1}.get(layout)
        if need is None or len(readers) != need:
            raise SourceError(f"layout {layout!r} needs {need} reader(s); got {len(readers)}")
        if width < 8 or height < 8:
            raise SourceError(f"image size must be at least 8 x 8; got {width} x {height}")
        self.readers = list(readers)
        self.layout = layout
        self.kind = kind
        self.width, self.height = int(width), int(height)
        self.realtime = bool(realtime)
        self.loop = bool(loop)
        self.fit: Fit = fit
        self.head = SourceHead(head) if head is not None else None
        self.unpaired = int(unpaired)
        self.fps = float(self.readers[0].fps)
        self.skew = SkewStats()
        self.commands_ignored = 0
        self._init_state()

    @property
    def n_frames(self) -> int | None:
        """Frames of the footage (dominant view), None when looping or unknown."""
        return None if self.loop else self.readers[0].n_frames

    @property
    def done(self) -> bool:
        """True once the end of the footage was reached (never when looping)."""
        return self._ended

    def _init_state(self) -> None:
        self.index = -1
        self._g = -1  # global frame counter along the dominant timeline (passes included)
        self._base = 0  # global index of the current pass's frame 0
        self._t_base = 0.0  # time offset of the current pass
        self._ended = False
        self._last: StereoFrame | None = None
        self._last_wall: float | None = None
        self.drops = [0, 0]
        self.frames = [0, 0]
        self.stale_pairs = 0
        self.passes = 1
        self.pacer = Pacer()
        self.skew.clear()

    def reset(self) -> None:
        """Back to the first frame (files reopened, statistics cleared)."""
        for r in self.readers:
            r.open()
        self._init_state()

    def close(self) -> None:
        """Release the files."""
        for r in self.readers:
            r.close()

    # --- frames -----------------------------------------------------------------------------
    def _next_global(self) -> int:
        g = self._g + 1
        return self.pacer.next_frame(g, self.fps) if self.realtime else g

    def _read_dominant(self, g: int) -> tuple[np.ndarray, float, int] | None:
        while True:
            n = self.readers[0].n_frames
            k = g - self._base
            if n is not None and k >= n:
                if not self.loop:
                    return None
                self._base += n
                self._t_base += n / self.fps
                self.passes += 1
                for r in self.readers:
                    r.open()
                continue
            got = self.readers[0].get(k)
            if got is None:
                if not self.loop or self.readers[0].n_frames in (None, 0):
                    return None
                continue  # true length found shorter than reported: wrap
            return got

    def grab(self) -> StereoFrame:
        """The next pair (paced in live mode); the last one flagged stale past the end."""
        if self._ended:
            return self._stale()
        g = self._next_global()
        got = self._read_dominant(g)
        if got is None:
            self._ended = True
            return self._stale()
        img_d, ts_d, k = got
        skipped = max(0, g - self._g - 1)
        self._g = g
        self.drops[0] += skipped
        self.frames[0] += 1
        dropped = skipped
        if self.layout == "sbs":
            left, right = split_side_by_side(img_d)
            dom = to_tracker_image(left, self.width, self.height, self.fit)
            nd = to_tracker_image(right, self.width, self.height, self.fit)
            skew, seq_n = 0.0, k
        else:
            r = self.readers[1]
            j = max(0, int(round(ts_d * r.fps)))
            if r.n_frames is not None:
                j = min(j, r.n_frames - 1)
            before = r.skipped
            got_n = r.get(j)
            if got_n is None:  # right file shorter: keep its last image
                got_n = r.last
            if got_n is None:
                self._ended = True
                return self._stale()
            img_n, ts_n, seq_n = got_n
            dropped += r.skipped - before
            self.drops[1] += r.skipped - before
            self.frames[1] += 1
            dom = to_tracker_image(img_d, self.width, self.height, self.fit)
            nd = to_tracker_image(img_n, self.width, self.height, self.fit)
            skew = (ts_n - ts_d) * 1e3
        t = self._t_base + ts_d
        if self._last is not None and t <= self._last.t:
            t = self._last.t + 1e-6
        head = self.head.read() if self.head is not None else HeadState()
        self.index += 1
        self.skew.add(skew)
        frame = StereoFrame(self.index, t, dom, nd, head, None, skew, False, (k, seq_n), dropped)
        self._last = frame
        self._last_wall = time.monotonic()
        return frame

    def _stale(self) -> StereoFrame:
        self.index += 1
        self.stale_pairs += 1
        if self.realtime:
            time.sleep(1.0 / self.fps)
        last = self._last
        if last is None:
            blank = np.full((self.height, self.width), 128, np.uint8)
            frame = StereoFrame(self.index, 0.0, blank, blank.copy(), HeadState(), stale=True)
        else:
            frame = last.again(self.index, last.t + 1.0 / self.fps)
        self._last = frame
        return frame

    # --- reporting --------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        """Per view (``cameras``: ok, state ok/ended, frames, drops, last_frame_age_s), skew
        statistics (ms), pair counts, mode."""
        age = None if self._last_wall is None else time.monotonic() - self._last_wall
        names = ("dominant", "nondominant") if self.layout == "pair" else ("stereo",)
        views = []
        for i, name in enumerate(names):
            r = self.readers[i]
            views.append(
                {
                    "name": name,
                    "device": r.describe(),
                    "ok": True,
                    "state": "ended" if self._ended else "ok",
                    "message": "end of footage" if self._ended else "",
                    "frames": self.frames[i],
                    "drops": self.drops[i],
                    "failures": 0,
                    "reconnects": 0,
                    "last_frame_age_s": age,
                    "fps": r.fps,
                }
            )
        return {
            "kind": self.kind,
            "ok": True,
            "cameras": views,
            "pairs": self.index + 1 - self.stale_pairs,
            "stale_pairs": self.stale_pairs,
            "skew": self.skew.to_dict(),
            "fps": self.fps,
            "size": [self.width, self.height],
            "mode": "live" if self.realtime else "fast",
            "loop": self.loop,
            "passes": self.passes,
            "n_frames": self.n_frames,
            "unpaired": self.unpaired,
            "ended": self._ended,
            "head": None
            if self.head is None
            else {"ok": not self.head.error, "message": self.head.error},
        }


# --- constructors ------------------------------------------------------------------------------
def video_pair(
    left: str | Path, right: str | Path, *, fps: float | None = None, **kw: Any
) -> SequenceSource:
    """Two video files (left = dominant), paired by time; options of :class:`SequenceSource`."""
    return SequenceSource([VideoReader(left, fps), VideoReader(right, fps)], kind="video", **kw)


def side_by_side_video(path: str | Path, *, fps: float | None = None, **kw: Any) -> SequenceSource:
    """One side-by-side video (left half = dominant); options of :class:`SequenceSource`."""
    return SequenceSource([VideoReader(path, fps)], layout="sbs", kind="sbs-video", **kw)


def frame_folder(folder: str | Path, *, fps: float = 25.0, **kw: Any) -> SequenceSource:
    """A folder of image pairs (convention in the module docstring), ``k / fps`` apart."""
    pairs, unpaired = find_frame_pairs(folder)
    readers = [FolderReader([p[0] for p in pairs], fps), FolderReader([p[1] for p in pairs], fps)]
    return SequenceSource(readers, kind="frames", unpaired=unpaired, **kw)
