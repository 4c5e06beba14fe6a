"""The reference image I_{t-1} of eq. 1 (section 2.1) and how it is chosen.

Decisions beyond SPEC.md:

- When no motion is found the reference is kept (up to ``hold_frames`` frames) instead of
  being replaced, so that slow motion accumulates into a detectable displacement (the paper's
  consecutive images were 1.25 s apart).
- ``difference_span`` (0 in ``preset paper``): the reference is the newest kept frame at
  least that many seconds older than the next one. At 25 fps that is two frames back, so
  that what a slow object moves in one frame, which the shift tolerance would absorb,
  doubles; at 10 fps the previous frame.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .types import HeadState

__all__ = ["Reference", "References"]


@dataclass(frozen=True)
class Reference:
    """A kept frame: the dominant image, its encoder reading and its time, and the image at
    the working level of :func:`tracker.egomotion.refine_homography` when that was computed
    (``reduced``, else None)."""

    image: np.ndarray
    head: HeadState
    t: float
    reduced: np.ndarray | None = None


class References:
    """The frames kept for differencing; :attr:`current` is I_{t-1} for the next frame.

    Parameters
    ----------
    keep : int
        Most frames kept (the span never needs more at the rates the head runs).
    """

    def __init__(self, keep: int = 16) -> None:
        self._kept: deque[Reference] = deque(maxlen=keep)
        self.age = 0  # frames without motion since the reference was last pushed

    @property
    def current(self) -> Reference | None:
        """The reference for the next frame (None before the first push)."""
        return self._kept[0] if self._kept else None

    def clear(self) -> None:
        self._kept.clear()
        self.age = 0

    def push(
        self,
        image: np.ndarray,
        head: HeadState,
        t: float,
        span: float,
        dt: float,
        reduced: np.ndarray | None = None,
    ) -> None:
        """Keep a frame (and its working-level image ``reduced``, see :class:`Reference`);
        the reference becomes the newest kept frame at least ``span`` seconds older than the
        next frame will be (older than ``span - dt`` now, ``dt`` the mean frame interval),
        and older ones are forgotten."""
        self.age = 0
        self._kept.append(Reference(image.copy(), head, t, reduced))
        due = t - (span - dt)
        chosen = self._kept[0]
        for ref in reversed(self._kept):
            if ref.t <= due + 1e-9:
                chosen = ref
                break
        while self._kept[0] is not chosen:
            self._kept.popleft()
