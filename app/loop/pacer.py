"""Real-time pacing of a closed loop: when the next frame is due."""

from __future__ import annotations

__all__ = ["Pacer"]

BEHIND_S = 1.0
"""A loop this far behind its schedule starts afresh instead of catching up."""


class Pacer:
    """Frames at a fixed rate from a start frame, against the wall clock.

    The schedule starts at the first :meth:`wait_s` after :meth:`restart` (a resume, a
    reset): frame ``k`` frames after the start is due ``k / fps`` s after it.
    """

    def __init__(self) -> None:
        self._t0: float | None = None
        self._f0 = 0

    def restart(self) -> None:
        """Start the schedule afresh at the next :meth:`wait_s`."""
        self._t0 = None

    def wait_s(self, frames_done: int, fps: float, now: float) -> float:
        """Seconds until the frame after ``frames_done`` is due (0: now).

        Parameters
        ----------
        frames_done : int
            Frames processed so far.
        fps : float
            The rate to keep.
        now : float
            ``time.perf_counter()``.
        """
        if self._t0 is None:
            self._t0, self._f0 = now, frames_done
        due = self._t0 + (frames_done - self._f0) / fps
        if now - due > BEHIND_S:  # fell far behind: do not try to catch up
            self._t0 = None
            return 0.0
        return max(0.0, due - now)
