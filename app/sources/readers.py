"""Reading footage by frame index: a video file, an image folder, and the pairing of a
folder's images (the readers of :mod:`app.sources.files` and :mod:`app.sources.virtual`).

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
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from .base import SourceError

__all__ = ["IMAGE_EXTENSIONS", "VideoReader", "FolderReader", "find_frame_pairs"]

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
