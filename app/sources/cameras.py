"""Live stereo from two cameras or one side-by-side stereo camera (OpenCV ``VideoCapture``).

Each camera is read by its own :class:`~app.sources.capture.CaptureThread` (latest-frame
semantics, drops counted, failure and reconnection with backoff). ``grab()`` pairs the two
cameras' frames by capture time:

1. it takes the newest dominant (left) frame not used yet;
2. among the non-dominant frames not older than the last one used (that one included: when
   the non-dominant camera skipped a frame, its previous image may serve a second pair rather
   than pair with a farther one) it picks the one closest in capture time; when
   that one is older than the dominant frame and the non-dominant camera's next frame is
   expected sooner than 1.5 of its frame intervals, it waits for it (so the skew stays below
   about half a frame interval for free-running cameras at the same rate);
3. a pair is made only if the two capture times differ by at most ``max_skew`` (default 0.6
   of a frame interval), so a stopped camera's last frames are never paired with new ones;
4. the pair's ``skew_ms`` (non-dominant minus dominant capture time) is recorded and
   summarised in ``status()["skew"]``.

A side-by-side camera gives both views in one image (left half = dominant): skew 0.

**When a camera fails** (unplugged, driver error), ``grab()`` waits up to ``timeout`` seconds
(default ``max(0.25, 5 / fps)``) for a fresh pair, then returns the last good pair again with
``stale=True`` (new ``index``, ``t`` = the clock now, the old images and head reading, so the
tracker sees a still scene and stays consistent); before any pair has arrived it waits
``first_timeout`` (5 s) and then returns mid-grey images flagged stale. The source keeps
running; the failed camera's thread retries opening it with backoff and the pairs resume,
fresh, when it is back. ``status()`` shows each camera's state.

Head: without a driver, every frame carries a fixed ``HeadState()`` and ``command()`` is a
no-op (counted in ``status()``). With a head (``head=``, an :class:`app.heads.Head`, usually the
:class:`~app.heads.SafeHead` of ``otelo --head``), the dominant camera's thread reads it right
after each grab, so the reading goes with the frame's capture time, and ``command()`` forwards
to it (:class:`~app.sources.base.SourceHead`; the SafeHead's bus thread serialises the calls).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Literal

import cv2
import numpy as np

from tracker.types import HeadState

if TYPE_CHECKING:
    from app.heads.base import Head

from .base import (
    CommandForwarder,
    Fit,
    SkewStats,
    SourceError,
    SourceHead,
    StereoFrame,
    split_side_by_side,
    to_tracker_image,
)
from .capture import Capture, Captured, CaptureThread

__all__ = ["CameraSource", "device_opener", "parse_device"]

Layout = Literal["pair", "sbs"]


def parse_device(token: str) -> int | str:
    """A device token of a source string: an integer index (``0``) or a path/URL as is."""
    token = token.strip()
    if not token:
        raise SourceError("empty camera device (expected an index like 0 or a path/URL)")
    try:
        return int(token)
    except ValueError:
        return token


def device_opener(
    device: int | str, *, fps: float | None = None, size: tuple[int, int] | None = None
) -> Callable[[], Capture]:
    """An opener for :class:`CaptureThread`: ``cv2.VideoCapture(device)`` with a one-frame
    driver buffer (least latency) and, if given, the requested rate and capture size.
    Reconnection attempts open with OpenCV's warnings silenced (they repeat every retry)."""

    attempts = [0]

    def _open() -> Capture:
        attempts[0] += 1
        if attempts[0] == 1:
            cap = cv2.VideoCapture(device)
        else:  # retries of a missing device: OpenCV's warnings once are enough
            cap = _quiet_open(device)
        if cap.isOpened():
            cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
            if fps:
                cap.set(cv2.CAP_PROP_FPS, float(fps))
            if size is not None:
                cap.set(cv2.CAP_PROP_FRAME_WIDTH, size[0])
                cap.set(cv2.CAP_PROP_FRAME_HEIGHT, size[1])
        return cap

    return _open


def _quiet_open(device: int | str) -> Any:
    """``cv2.VideoCapture(device)`` with OpenCV's log level at ERROR meanwhile."""
    try:
        level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    except AttributeError:  # pragma: no cover - builds without the logging module
        return cv2.VideoCapture(device)
    try:
        return cv2.VideoCapture(device)
    finally:
        cv2.utils.logging.setLogLevel(level)


class CameraSource(CommandForwarder):
    """Live stereo pairs from cameras (see the module docstring).

    Parameters
    ----------
    openers : sequence of callables
        Two openers (dominant = left, non-dominant = right) for ``layout="pair"``, one for
        ``layout="sbs"``; each returns a capture (``cv2.VideoCapture`` or a fake for tests).
    layout : {"pair", "sbs"}
        Two cameras, or one side-by-side camera (left half = dominant).
    devices : sequence of str, optional
        Device descriptions for ``status()``.
    width, height : int
        Tracker resolution of each view.
    fps : float
        Nominal frame rate (``self.fps``; also the pairing wait before a rate is measured).
    fit : {"crop", "stretch"}
        How a view of another aspect ratio is fitted (:func:`~app.sources.base.to_tracker_image`).
    head : Head, optional
        A head (:class:`app.heads.Head`, usually a SafeHead; ``read()``, ``command(cmd)``).
    timeout : float, optional
        Longest wait (s) for a fresh pair before a stale one is returned.
    first_timeout : float
        Same, before the first pair (camera warm-up).
    max_skew : float, optional
        Largest capture-time difference (s) of a pair; default 0.6 of a frame interval (the
        larger of ``1 / fps`` and the cameras' measured intervals). Without a partner that close
        (a camera stopped), no fresh pair is made.
    clock : callable
        Capture-time clock (``time.monotonic``).
    start : bool
        Start the capture threads now (else on the first ``grab()``).
    **capture_options
        ``buffer``, ``fail_after``, ``backoff_initial``, ``backoff_max``, ``stall_s`` of
        :class:`~app.sources.capture.CaptureThread`.
    """

    def __init__(
        self,
        openers: Sequence[Callable[[], Capture]],
        *,
        layout: Layout = "pair",
        devices: Sequence[str] | None = None,
        width: int = 160,
        height: int = 120,
        fps: float = 25.0,
        fit: Fit = "crop",
        head: Head | None = None,
        timeout: float | None = None,
        first_timeout: float = 5.0,
        max_skew: float | None = None,
        clock: Callable[[], float] = time.monotonic,
        start: bool = True,
        **capture_options: Any,
    ) -> None:
        n = {"pair": 2, "sbs": 1}.get(layout)
        if n is None:
            raise SourceError(f"layout must be 'pair' or 'sbs'; got {layout!r}")
        if len(openers) != n:
            raise SourceError(f"layout {layout!r} needs {n} camera(s); got {len(openers)}")
        if not (fps > 0.0):
            raise SourceError(f"fps must be positive; got {fps!r}")
        if width < 8 or height < 8:
            raise SourceError(f"image size must be at least 8 x 8; got {width} x {height}")
        self.layout = layout
        self.width, self.height = int(width), int(height)
        self.fps = float(fps)
        self.fit: Fit = fit
        self.timeout = float(timeout) if timeout is not None else max(0.25, 5.0 / self.fps)
        self.first_timeout = float(first_timeout)
        self.max_skew = float(max_skew) if max_skew is not None else None
        self.clock = clock
        self.head = SourceHead(head) if head is not None else None
        self.cond = threading.Condition()
        devices = list(devices) if devices is not None else [f"camera {i}" for i in range(n)]
        names = ("dominant", "nondominant") if layout == "pair" else ("stereo",)
        self.cameras: list[CaptureThread] = []
        for i, (opener, name) in enumerate(zip(openers, names, strict=True)):
            self.cameras.append(
                CaptureThread(
                    name,
                    opener,
                    self._process_sbs if layout == "sbs" else self._process_one,
                    cond=self.cond,
                    device=str(devices[i]),
                    on_capture=self.head.read if (self.head is not None and i == 0) else None,
                    clock=clock,
                    **capture_options,
                )
            )
        self.skew = SkewStats()
        self.commands_ignored = 0
        self._closed = False
        self._reset_counters()
        if start:
            self.start()

    # --- image processing (capture threads) -------------------------------------------------
    def _process_one(self, img: np.ndarray) -> tuple[np.ndarray, ...]:
        return (to_tracker_image(img, self.width, self.height, self.fit),)

    def _process_sbs(self, img: np.ndarray) -> tuple[np.ndarray, ...]:
        left, right = split_side_by_side(img)
        return (
            to_tracker_image(left, self.width, self.height, self.fit),
            to_tracker_image(right, self.width, self.height, self.fit),
        )

    # --- lifecycle --------------------------------------------------------------------------
    def start(self) -> None:
        """Start the capture threads (idempotent)."""
        for cam in self.cameras:
            cam.start()

    def close(self) -> None:
        """Stop the capture threads and release the cameras."""
        self._closed = True
        for cam in self.cameras:
            cam.stop()

    def _reset_counters(self) -> None:
        self.index = -1
        self.stale_pairs = 0
        self.pairs = 0
        self._last: StereoFrame | None = None
        self.skew.clear()

    def reset(self) -> None:
        """Restart frame numbering and statistics (the cameras keep running; the head is not
        moved). Frames captured before the reset are not delivered."""
        with self.cond:
            self._reset_counters()
            for cam in self.cameras:
                cam.reset_counts()

    # --- runner protocol --------------------------------------------------------------------
    def grab(self) -> StereoFrame:
        """The next stereo pair: fresh when both views arrived within the timeout, else the
        last good pair again flagged ``stale`` (see the module docstring)."""
        if self._closed:
            raise RuntimeError("grab() on a closed source")
        self.start()
        wait = self.timeout if self._last is not None else self.first_timeout
        deadline = time.monotonic() + wait
        with self.cond:
            while True:
                now = time.monotonic()
                found, wake = self._try_pair(now)
                if found is not None:
                    return self._deliver(*found)
                remaining = deadline - now
                if remaining <= 0.0:
                    return self._stale()
                self.cond.wait(min(remaining, wake) if wake is not None else remaining)

    def _try_pair(self, now: float) -> tuple[tuple[Captured, Captured | None] | None, float | None]:
        """Under ``cond``: ``((dom, nd), None)`` when a pair is ready, else ``(None, wake)``
        with ``wake`` the seconds after which to look again without a notification."""
        dom = self.cameras[0]
        fresh_d = dom.fresh()
        if not fresh_d:
            return None, None
        d = fresh_d[-1]
        if self.layout == "sbs":
            return (d, None), None
        nd = self.cameras[1]
        cands = nd.candidates()
        if not cands:
            return None, None
        best = min(cands, key=lambda c: abs(c.t - d.t))
        newest = cands[-1]
        if best.t < d.t and best is newest:
            period = nd.period or (1.0 / self.fps)
            gap = d.t - best.t
            expected_wall = newest.wall + period
            # the next non-dominant frame (about period after newest) would be closer: wait
            if abs(period - gap) < gap and now < newest.wall + 1.5 * period:
                return None, max(1e-3, min(expected_wall - now, 1.5 * period))
        if abs(best.t - d.t) > self._max_skew():
            return None, None  # no partner close enough in time (a camera stopped)
        return (d, best), None

    def _max_skew(self) -> float:
        """Largest pairing skew accepted (s): ``max_skew``, or 0.6 of the frame interval (the
        larger of the nominal and the measured ones): free-running cameras of one rate are
        never more than half an interval apart, a partner one interval away is the wrong one."""
        if self.max_skew is not None:
            return self.max_skew
        periods = [1.0 / self.fps] + [c.period for c in self.cameras if c.period]
        return 0.6 * max(periods)

    def _deliver(self, d: Captured, n: Captured | None) -> StereoFrame:
        dropped = self.cameras[0].consume(d)
        if n is None:
            dom_img, nd_img = d.views
            skew = 0.0
            seq = (d.seq, d.seq)
        else:
            dropped += self.cameras[1].consume(n)
            dom_img, nd_img = d.views[0], n.views[0]
            skew = (n.t - d.t) * 1e3
            seq = (d.seq, n.seq)
        t = d.t
        if self._last is not None and t <= self._last.t:
            t = self._last.t + 1e-6  # a clock step back (e.g. a reopened stream): keep order
        self.index += 1
        self.pairs += 1
        self.skew.add(skew)
        head = d.head if isinstance(d.head, HeadState) else HeadState()
        frame = StereoFrame(self.index, t, dom_img, nd_img, head, None, skew, False, seq, dropped)
        self._last = frame
        return frame

    def _stale(self) -> StereoFrame:
        self.index += 1
        self.stale_pairs += 1
        now = self.clock()
        last = self._last
        if last is None:
            blank = np.full((self.height, self.width), 128, np.uint8)
            head = self.head.last if self.head is not None else HeadState()
            frame = StereoFrame(self.index, now, blank, blank.copy(), head, None, 0.0, True)
        else:
            frame = last.again(self.index, max(now, last.t + 1e-3))
        self._last = frame
        return frame

    # --- reporting --------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        """Per camera (``cameras``: ok, state, message, frames, drops, failures, reconnects,
        last_frame_age_s, fps), the pairing skew statistics (``skew``, ms), pair counts and
        the head driver's state."""
        cams = [c.status() for c in self.cameras]
        with self.cond:
            out: dict[str, Any] = {
                "kind": "sbs" if self.layout == "sbs" else "cameras",
                "ok": all(c["ok"] for c in cams),
                "cameras": cams,
                "pairs": self.pairs,
                "stale_pairs": self.stale_pairs,
                "skew": self.skew.to_dict(),
                "fps": self.fps,
                "size": [self.width, self.height],
            }
        if self.head is not None:
            out["head"] = {
                "ok": not self.head.error,
                "message": self.head.error,
                "errors": self.head.errors,
            }
        else:
            out["head"] = None
            out["commands_ignored"] = self.commands_ignored
        return out
