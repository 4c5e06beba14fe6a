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

**Image folder convention** (``frames:DIR``), checked in this order:

1. ``DIR/left/`` and ``DIR/right/`` sub-folders (also ``L``/``R``, any case): images with the
   same file name form a pair; if no name is shared and both hold the same number of
   images, they pair in sorted order.
2. Otherwise files ``NAME_L.ext`` / ``NAME_R.ext`` in ``DIR`` (separator ``_`` or ``-``;
   suffix ``L``, ``R``, ``left`` or ``right``, any case): same ``NAME``, same pair.

Image files: png, jpg, jpeg, bmp, tif, tiff, pgm, ppm, webp. Pairs are ordered by a natural
sort of the names (``frame2`` before ``frame10``); names without a partner are ignored and
counted (``status()["unpaired"]``). Frame ``k`` has ``t = k / fps``.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import cv2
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

__all__ = [
    "IMAGE_EXTENSIONS",
    "VideoReader",
    "FolderReader",
    "SequenceSource",
    "find_frame_pairs",
    "video_pair",
    "side_by_side_video",
    "frame_folder",
]

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")


def _natural_key(name: str) -> list[Any]:
    return [int(p) if p.isdigit() else p.lower() for p in re.split(r"(\d+)", name)]


class VideoReader:
    """Forward reading of one video file by frame index (``cv2.VideoCapture``).

    :meth:`get` with an index beyond the current one skips the frames in between with
    ``grab()`` (no decoding into images); an index at or before the last one read returns the
    last image again (no seeking back).

    Parameters
    ----------
    path : str or Path
        The video file.
    fps : float, optional
        Rate to assume when the file reports none.
    """

    def __init__(self, path: str | Path, fps: float | None = None) -> None:
        self.path = Path(path)
        self._fallback_fps = fps
        self.fps = 0.0
        self.n_frames: int | None = None
        self._cap: Any = None
        self.skipped = 0
        self.open()

    def open(self) -> None:
        """(Re)open the file at its first frame."""
        self.close()
        if not self.path.is_file():
            raise SourceError(f"video file not found: {self.path}")
        cap = cv2.VideoCapture(str(self.path))
        if not cap.isOpened():
            raise SourceError(f"cannot open video {self.path} (unknown format or codec)")
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        if not (math.isfinite(fps) and fps > 0.0):
            fps = float(self._fallback_fps or 25.0)
        self.fps = fps
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self.n_frames = count if count > 0 else None
        self._cap = cap
        self._next = 0
        self._last: tuple[np.ndarray, float, int] | None = None

    def close(self) -> None:
        """Release the file."""
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    @property
    def last(self) -> tuple[np.ndarray, float, int] | None:
        """The last frame read, ``(image, timestamp_s, index)``, or None."""
        return self._last

    def describe(self) -> str:
        """The file, for status reports."""
        return str(self.path)

    def _timestamp(self, index: int) -> float:
        ms = float(self._cap.get(cv2.CAP_PROP_POS_MSEC) or 0.0)
        if index > 0 and ms <= 0.0:
            return index / self.fps
        return ms / 1e3

    def get(self, index: int) -> tuple[np.ndarray, float, int] | None:
        """Frame ``index``: ``(image, timestamp_s, index)``, or None past the end.

        ``index`` at or before the last frame read returns that frame (third element its own
        index)."""
        if self._last is not None and index <= self._last[2]:
            return self._last
        while self._next < index:
            if not self._cap.grab():
                self.n_frames = self._next
                return None
            self._next += 1
            self.skipped += 1
        if not self._cap.grab():
            self.n_frames = self._next
            return None
        ts = self._timestamp(self._next)
        ok, img = self._cap.retrieve()
        if not ok or img is None:
            self.n_frames = self._next
            return None
        self._last = (img, ts, self._next)
        self._next += 1
        return self._last


class FolderReader:
    """Random access to a list of image files (``cv2.imread``); frame ``k`` at ``k / fps``."""

    def __init__(self, paths: Sequence[Path], fps: float) -> None:
        if not paths:
            raise SourceError("no image in the list")
        self.paths = list(paths)
        self.fps = float(fps)
        self.n_frames: int | None = len(self.paths)
        self.skipped = 0
        self._last: tuple[np.ndarray, float, int] | None = None

    def open(self) -> None:
        """Back to the first image."""
        self._last = None

    def close(self) -> None:
        """Nothing to release."""

    @property
    def last(self) -> tuple[np.ndarray, float, int] | None:
        """The last image read, ``(image, timestamp_s, index)``, or None."""
        return self._last

    def describe(self) -> str:
        """The folder and image count, for status reports."""
        return f"{self.paths[0].parent} ({len(self.paths)} images)"

    def get(self, index: int) -> tuple[np.ndarray, float, int] | None:
        if index >= len(self.paths):
            return None
        if self._last is not None and self._last[2] == index:
            return self._last
        img = cv2.imread(str(self.paths[index]), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise SourceError(f"cannot read image {self.paths[index]}")
        if self._last is not None and index > self._last[2] + 1:
            self.skipped += index - self._last[2] - 1
        self._last = (img, index / self.fps, index)
        return self._last


def _images(folder: Path) -> list[Path]:
    return [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS]


def find_frame_pairs(folder: str | Path) -> tuple[list[tuple[Path, Path]], int]:
    """The image pairs of a folder (convention in the module docstring).

    Returns
    -------
    pairs : list of (Path, Path)
        ``(left, right)`` paths, in natural order of the names.
    unpaired : int
        Images without a partner (ignored).

    Raises
    ------
    SourceError
        Not a folder, or no pair found.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise SourceError(f"frames folder not found: {folder}")
    subs = {p.name.lower(): p for p in folder.iterdir() if p.is_dir()}
    left_dir = subs.get("left") or subs.get("l")
    right_dir = subs.get("right") or subs.get("r")
    if left_dir is not None and right_dir is not None:
        lefts = {p.name: p for p in _images(left_dir)}
        rights = {p.name: p for p in _images(right_dir)}
        common = sorted(set(lefts) & set(rights), key=_natural_key)
        if common:
            unpaired = len(lefts) + len(rights) - 2 * len(common)
            return [(lefts[n], rights[n]) for n in common], unpaired
        if lefts and len(lefts) == len(rights):
            ls = sorted(lefts.values(), key=lambda p: _natural_key(p.name))
            rs = sorted(rights.values(), key=lambda p: _natural_key(p.name))
            return list(zip(ls, rs, strict=True)), 0
        raise SourceError(
            f"frames folder {folder}: left/ and right/ hold no images with the same names "
            f"({len(lefts)} left, {len(rights)} right)"
        )
    pattern = re.compile(r"^(?P<name>.*?)[_-](?P<side>l|r|left|right)$", re.IGNORECASE)
    sides: dict[str, dict[str, Path]] = {}
    for p in _images(folder):
        m = pattern.match(p.stem)
        if m is None:
            continue
        side = m.group("side").lower()[0]
        sides.setdefault(m.group("name"), {})[side] = p
    names = sorted((n for n, s in sides.items() if len(s) == 2), key=_natural_key)
    if not names:
        raise SourceError(
            f"frames folder {folder}: no image pairs (expected NAME_L.png/NAME_R.png files "
            "or left/ and right/ sub-folders)"
        )
    unpaired = sum(1 for s in sides.values() if len(s) == 1)
    return [(sides[n]["l"], sides[n]["r"]) for n in names], unpaired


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

    def __enter__(self) -> SequenceSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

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
