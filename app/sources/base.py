"""Shared pieces of the image sources: the frame type, errors, image conversion, the head.

Every source of :mod:`app.sources` satisfies the runner's protocol
(:class:`app.loop.thread.Source`): ``grab()`` returns a :class:`StereoFrame` (``index``, ``t``,
``dominant``, ``nondominant``, ``head``, ``truth``), ``command(cmd)`` takes the tracker's
:class:`tracker.types.HeadCommand`, ``reset()`` starts over and ``fps`` is the nominal frame
rate. Images are 2-D ``uint8`` at the tracker's resolution (default 160 x 120); the dominant
image is the LEFT camera's, as in the simulator.

Image conversion (:func:`to_tracker_image`): colour (BGR/BGRA, OpenCV's order) becomes grey
with ``cv2.cvtColor``, 16-bit images are scaled to 8 bits, and the image is fitted to the
tracker's size. ``fit="crop"`` (default) first cuts the largest centred region with the
tracker's aspect ratio, so pixels stay square and the focal length scales with the width
alone (the assumption behind ``f_u = 221.8 px at 160 px wide``, eq. 12); ``fit="stretch"``
resizes without cropping (non-square pixels when the aspect ratios differ).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import cv2
import numpy as np

from tracker.types import HeadCommand, HeadState

if TYPE_CHECKING:
    from app.heads.base import Head

__all__ = [
    "SourceError",
    "StereoFrame",
    "SourceHead",
    "SkewStats",
    "Fit",
    "to_grey",
    "to_tracker_image",
    "split_side_by_side",
    "Pacer",
    "CommandForwarder",
]

Fit = Literal["crop", "stretch"]


class SourceError(ValueError):
    """A source string or a source's configuration is invalid (the message is one line)."""


class SourceHead:
    """A source's head (an :class:`app.heads.Head`): read with each frame, never raising.

    A camera source reads the head in the dominant camera's capture thread, right after each
    frame is grabbed (so the reading goes with the frame's capture time), while the tracker
    calls ``command()`` from its own thread. The head must therefore be safe to call from two
    threads: a :class:`app.heads.SafeHead` (what :func:`app.heads.open_head` and ``otelo
    --head`` give) is, since its bus thread is the only one that calls the driver; that is
    the only lock around a head, there is none here. Only ``read()`` and ``command()`` of
    the protocol are used.

    Parameters
    ----------
    head : Head
        The head, usually a SafeHead (or any object with the two methods).
    """

    def __init__(self, head: Head) -> None:
        if not (callable(getattr(head, "read", None)) and callable(getattr(head, "command", None))):
            raise SourceError("head driver needs read() -> HeadState and command(cmd) methods")
        self.head = head
        self.last = HeadState()
        self.error = ""
        self.errors = 0

    def read(self) -> HeadState:
        """The head's reading, or the last good one (with :attr:`error` set) if it raises."""
        try:
            state = self.head.read()
        except Exception as exc:  # noqa: BLE001 - a failing head must not stop the cameras
            self.errors += 1
            self.error = f"{type(exc).__name__}: {exc}"
            return self.last
        self.last = state
        self.error = ""
        return state

    def command(self, cmd: HeadCommand) -> None:
        """Forward a command to the head (exceptions propagate to the caller)."""
        self.head.command(cmd)


@dataclass(frozen=True)
class StereoFrame:
    """One stereo pair of a camera, video or virtual-head source.

    Attributes
    ----------
    index : int
        Number of the pair among those returned by ``grab()`` since the last reset (0 first).
    t : float
        Capture time (s) of the dominant image: ``time.monotonic()`` when a camera delivered
        it, the file's timestamp for a video, ``k / fps`` for an image folder. Strictly
        increasing from one ``grab()`` to the next (the tracker requires it).
    dominant, nondominant : numpy.ndarray
        (H, W) uint8 images of the left (dominant) and right views.
    head : HeadState
        Encoder reading taken with the pair (a fixed ``HeadState()`` without a head).
    truth : None
        Always None: real footage has no ground truth.
    skew_ms : float
        Capture time of the non-dominant image minus that of the dominant one (ms).
    stale : bool
        True when no new pair arrived within the timeout and this is the last good pair again
        (with a new ``index`` and ``t``), or a blank pair if none ever arrived.
    seq : tuple of int
        Capture sequence numbers of the two images in their cameras (-1: none).
    dropped : int
        Images captured but never delivered since the previous pair (both views).
    """

    index: int
    t: float
    dominant: np.ndarray = field(repr=False)
    nondominant: np.ndarray = field(repr=False)
    head: HeadState = field(default_factory=HeadState)
    truth: Any = None
    skew_ms: float = 0.0
    stale: bool = False
    seq: tuple[int, int] = (-1, -1)
    dropped: int = 0

    def again(self, index: int, t: float) -> StereoFrame:
        """This pair returned once more as ``stale`` (no new pair came), with a new index
        and time; nothing dropped since."""
        return dataclasses.replace(self, index=index, t=t, truth=None, stale=True, dropped=0)


class SkewStats:
    """Running statistics of the pairing skew (ms) over the last ``window`` pairs.

    Parameters
    ----------
    window : int
        Number of most recent pairs the statistics cover.
    """

    def __init__(self, window: int = 1000) -> None:
        self._values: deque[float] = deque(maxlen=window)
        self.count = 0

    def add(self, skew_ms: float) -> None:
        """Add one pair's skew."""
        self._values.append(float(skew_ms))
        self.count += 1

    def clear(self) -> None:
        """Forget every value."""
        self._values.clear()
        self.count = 0

    def to_dict(self) -> dict[str, float | int | None]:
        """``count`` (all pairs), ``last``, ``mean``, ``std``, ``mean_abs``, ``max_abs`` (ms,
        over the window; None before the first pair)."""
        if not self._values:
            return {
                "count": 0,
                "last_ms": None,
                "mean_ms": None,
                "std_ms": None,
                "mean_abs_ms": None,
                "max_abs_ms": None,
            }
        v = np.asarray(self._values)
        return {
            "count": self.count,
            "last_ms": float(v[-1]),
            "mean_ms": float(v.mean()),
            "std_ms": float(v.std()),
            "mean_abs_ms": float(np.abs(v).mean()),
            "max_abs_ms": float(np.abs(v).max()),
        }


def to_grey(img: np.ndarray) -> np.ndarray:
    """Any captured image (grey, BGR, BGRA; 8 or 16 bits, float) as 2-D uint8 grey."""
    if img.ndim == 3:
        if img.shape[2] == 1:
            img = img[:, :, 0]
        elif img.shape[2] == 3:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        elif img.shape[2] == 4:
            img = cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY)
        else:
            raise SourceError(f"cannot convert an image with {img.shape[2]} channels to grey")
    elif img.ndim != 2:
        raise SourceError(f"expected a 2-D or 3-D image; got shape {img.shape}")
    if img.dtype == np.uint8:
        return img
    if img.dtype == np.uint16:
        return (img >> 8).astype(np.uint8)
    if np.issubdtype(img.dtype, np.floating):
        scale = 255.0 if float(np.nanmax(img, initial=0.0)) <= 1.0 else 1.0
        return np.clip(np.nan_to_num(img) * scale + 0.5, 0, 255).astype(np.uint8)
    return np.clip(img, 0, 255).astype(np.uint8)


def to_tracker_image(img: np.ndarray, width: int, height: int, fit: Fit = "crop") -> np.ndarray:
    """Convert a captured image to the tracker's grey ``(height, width)`` uint8 image.

    Parameters
    ----------
    img : numpy.ndarray
        (H, W) grey or (H, W, 3|4) BGR(A) image, 8 or 16 bits (or float in [0, 1]).
    width, height : int
        The tracker's resolution.
    fit : {"crop", "stretch"}
        ``crop``: cut the largest centred region of the tracker's aspect ratio, then resize
        (square pixels kept); ``stretch``: resize the whole image.

    Returns
    -------
    numpy.ndarray
        C-contiguous (height, width) uint8 image.
    """
    grey = to_grey(np.asarray(img))
    h, w = grey.shape
    if fit == "crop":
        target = width / height
        if w / h > target + 1e-9:
            cw = max(1, int(round(h * target)))
            x0 = (w - cw) // 2
            grey = grey[:, x0 : x0 + cw]
        elif w / h < target - 1e-9:
            ch = max(1, int(round(w / target)))
            y0 = (h - ch) // 2
            grey = grey[y0 : y0 + ch, :]
    elif fit != "stretch":
        raise SourceError(f"fit must be 'crop' or 'stretch'; got {fit!r}")
    h, w = grey.shape
    if (w, h) != (width, height):
        interp = cv2.INTER_AREA if w > width else cv2.INTER_LINEAR
        grey = cv2.resize(grey, (width, height), interpolation=interp)
    return np.ascontiguousarray(grey)


def split_side_by_side(img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split a side-by-side stereo image into its halves: ``(left, right)``.

    The left half is the left camera's view, which is the dominant one. An odd width drops
    the middle column.
    """
    w = img.shape[1]
    half = w // 2
    if half < 1:
        raise SourceError(f"side-by-side image too narrow to split: width {w}")
    return img[:, :half], img[:, w - half :]


class Pacer:
    """Maps media time to wall time for sources that play files in live mode.

    Frame ``k`` of media time ``t_k`` is due at ``wall0 + (t_k - t0)``; the first frame given
    to :meth:`start` fixes ``wall0`` and ``t0``.
    """

    def __init__(self, clock: Any = time.monotonic) -> None:
        self.clock = clock
        self.wall0: float | None = None
        self.t0 = 0.0

    def start(self, t0: float) -> None:
        """Anchor media time ``t0`` at the present wall time."""
        self.wall0 = self.clock()
        self.t0 = t0

    def media_now(self) -> float:
        """The media time due now (``t0`` if not started)."""
        if self.wall0 is None:
            return self.t0
        return self.t0 + (self.clock() - self.wall0)

    def wait_until(self, t_media: float) -> None:
        """Sleep until media time ``t_media`` is due."""
        if self.wall0 is None:
            return
        delay = self.wall0 + (t_media - self.t0) - self.clock()
        if delay > 0.0 and math.isfinite(delay):
            time.sleep(delay)

    def next_frame(self, g: int, fps: float) -> int:
        """The index of the frame to give after ``g - 1`` at ``fps`` frames per media
        second: ``g`` once it is due (waiting for it; the first call anchors the clock), or
        the newest due frame when behind (the frames between are dropped)."""
        if self.wall0 is None:
            self.start(g / fps)
            return g
        due = int(math.floor(self.media_now() * fps + 1e-9))
        if due > g:
            return due
        self.wait_until(g / fps)
        return g


class CommandForwarder:
    """The runner's ``command()`` for a source with an optional head driver, and the
    context manager that closes the source.

    A command goes to ``head``; without one it is ignored and counted in
    ``commands_ignored`` (holds are not counted). The source sets both attributes.
    """

    head: Any
    commands_ignored: int

    def command(self, cmd: HeadCommand) -> None:
        """Forward a head command to the head driver (ignored and counted without one)."""
        if self.head is not None:
            self.head.command(cmd)
        elif cmd.kind != "hold":
            self.commands_ignored += 1

    def close(self) -> None:
        """Release the source's devices or files (each source its own)."""

    def __enter__(self) -> Any:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
