"""What a tracker step checks of its inputs and measures of its stages.

:func:`check_images` is the contract of :meth:`tracker.engine.Tracker.step` on the pair;
:class:`StageClock` gives ``FrameResult.stage_ms``, the rows of the paper's Table 1 (the only
part of a result that measures the machine).
"""

from __future__ import annotations

import time

import numpy as np

from .types import STAGES

__all__ = ["StageClock", "check_images"]


class StageClock:
    """Milliseconds per stage of one step, from the clock's creation, lap by lap."""

    def __init__(self) -> None:
        self.ms: dict[str, float] = {s: 0.0 for s in STAGES}
        self._last = time.perf_counter()

    def lap(self, stage: str) -> None:
        """Charge the time since the previous lap (or the start) to ``stage``."""
        now = time.perf_counter()
        self.ms[stage] = (now - self._last) * 1e3
        self._last = now


def check_images(dominant: np.ndarray, nondominant: np.ndarray) -> None:
    """ValueError unless both images are 2-D uint8 arrays of one shape, 16 x 16 or more."""
    for name, img in (("dominant", dominant), ("nondominant", nondominant)):
        if not isinstance(img, np.ndarray) or img.ndim != 2 or img.dtype != np.uint8:
            raise ValueError(
                f"{name} must be a 2-D uint8 array; got "
                f"{getattr(img, 'dtype', type(img))} {getattr(img, 'shape', '')}"
            )
        if img.shape[0] < 16 or img.shape[1] < 16:
            raise ValueError(f"{name} must be at least 16 x 16; got {img.shape}")
    if dominant.shape != nondominant.shape:
        raise ValueError(
            f"dominant and nondominant must have one shape; got {dominant.shape} and "
            f"{nondominant.shape}"
        )
