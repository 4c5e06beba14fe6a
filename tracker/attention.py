"""Attentional management: the attention function, the dynamic list, selection (section 2.5).

Decisions beyond SPEC.md section 7:

- ``timer`` counts acquired frames since the target was first seen (frames dropped during a
  ballistic motion included), or, with ``timer_unit = "paper_seconds"``, seconds x 0.8.
- When no motion at all is detected the whole list is held (``hold_frames``). When motion is
  detected, entries without a partner in the present frame are deleted at once (the paper
  keeps only the latest pair of images), except the tracked target's: it is held the same
  ``hold_frames`` (its minute motion may have been removed by the opening, or another target
  taken its pixels for a frame), keeps competing with its last interest value, and the head
  continues its pursuit meanwhile.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .params import Params
from .types import TERMS, HeadState

__all__ = ["pieces_of", "attention_terms", "interest", "select", "Entry", "DynamicList"]


def attention_terms(
    npix: float,
    speed: float,
    density: float,
    timer: float,
    disparity: float | None,
    *,
    max_speed: float,
    width: int,
    height: int,
    params: Params,
) -> dict[str, float]:
    """The five weighted terms of eq. 11 for one target.

    Parameters
    ----------
    npix, speed, density, timer, disparity
        The target's #pix, |veloc| (px/s), dens, timer and disparity (px; None when void).
    max_speed : float
        max_veloc, the largest |veloc| among the present targets.
    width, height : int
        Image size (W H normalises #pix, W the disparity).
    params : Params
        Weights (stored normalised, see :mod:`tracker.params`).

    Returns
    -------
    dict
        ``npix = a1 #pix / (W H)``; ``velocity = a2 |veloc| / max_veloc`` (0 if max_veloc is
        0); ``density = a3 dens``; ``timer = 1 - a4 timer``; ``disparity = a5 disp / W``
        (0 when void). At 160 x 120 with the defaults these are the paper's a1...a5.
    """
    return {
        "npix": params.a1 * npix / float(width * height),
        "velocity": params.a2 * speed / max_speed if max_speed > 0 else 0.0,
        "density": params.a3 * density,
        "timer": 1.0 - params.a4 * timer,
        "disparity": params.a5 * disparity / float(width) if disparity is not None else 0.0,
    }


def interest(terms: dict[str, float]) -> float:
    """I(i) of eq. 11: the sum of the weighted terms."""
    return float(sum(terms[k] for k in TERMS))


def select(
    ids: list[int],
    interests: list[float],
    occurrences: list[int],
    min_occurrences: int = 3,
) -> tuple[int | None, bool]:
    """Pick the target to attend (section 2.5).

    The target of largest interest among those that occurred at least ``min_occurrences``
    times is selected and may be tracked. If none has, the requirement is relaxed one by one
    down to 1: the best of those is selected but not tracked. Ties go to the first target.

    Returns
    -------
    (selected_id, trackable)
    """
    for need in range(min_occurrences, 0, -1):
        best = None
        best_i = -np.inf
        for tid, val, occ in zip(ids, interests, occurrences, strict=True):
            if occ >= need and val > best_i:
                best, best_i = tid, val
        if best is not None:
            return best, need == min_occurrences
    return None, False


def pieces_of(
    rect: tuple[int, int, int, int], others: list[tuple[int, int, int, int]], gap: float
) -> list[bool]:
    """Which of ``others`` touch ``rect`` once both are grown by ``gap`` pixels.

    Decision beyond the paper (``fragment_rule``): on a real object the segmentation finds
    pieces beside the tracked target (a leg beside the torso) whose interest can exceed the
    tracked one's for a frame; the paper would then reorient to a piece of the object it is
    already fixating (section 2.5's occurrence rule filters new targets, not pieces of the
    tracked one). A target whose rectangle touches the tracked target's is taken as such a
    piece and may not become the tracked target while the tracked one is present.

    Rectangles are ``(x0, y0, x1, y1)``, inclusive.
    """
    x0, y0, x1, y1 = rect
    return [
        ox0 - gap <= x1 + gap
        and x0 - gap <= ox1 + gap
        and oy0 - gap <= y1 + gap
        and y0 - gap <= oy1 + gap
        for ox0, oy0, ox1, oy1 in others
    ]


@dataclass
class Entry:
    """One entry of the dynamic list: a target with its features from the latest pair.

    ``search`` is the P x Q search area about the centroid in the image where it was last
    seen (the R_1 windows of eq. 4), ``head`` and ``t`` that image's encoder reading and time,
    ``history`` the last three occurrences ``(frame, centroid)`` for eq. 14.
    """

    id: int
    centroid: tuple[float, float]
    npix: int
    density: float
    rect: tuple[int, int, int, int]
    velocity: tuple[float, float]
    disparity: float | None
    disparity_v: float | None
    occurrences: int
    birth_frame: int
    birth_t: float
    frame: int
    t: float
    head: HeadState
    search: np.ndarray
    history: list[tuple[int, tuple[float, float]]] = field(default_factory=list)
    last_disparity: float | None = None
    ssd: float | None = None
    uncertainty: object | None = None
    pattern_velocity: tuple[float, float] | None = None
    pattern_history: list[tuple[float, float]] = field(default_factory=list)
    interest: float = 0.0
    missed: int = 0  # frames the tracked target has been held without a partner

    def slip_velocity(self) -> tuple[float, float]:
        """The target's image velocity for head control (px/s, head rotation removed).

        Median of the grey-pattern velocities of the last three matches (one bad match, such
        as a fragment taking over an identity, is thereby rejected); the centroid velocity
        when no pattern velocity is known.
        """
        if not self.pattern_history:
            return self.velocity
        xs = sorted(v[0] for v in self.pattern_history)
        ys = sorted(v[1] for v in self.pattern_history)
        n = len(xs)
        if n % 2:
            return (xs[n // 2], ys[n // 2])
        return ((xs[n // 2 - 1] + xs[n // 2]) / 2.0, (ys[n // 2 - 1] + ys[n // 2]) / 2.0)

    def timer(self, frame: int, t: float, unit: str) -> float:
        if unit == "paper_seconds":
            return (t - self.birth_t) * 0.8
        return float(frame - self.birth_frame)


@dataclass
class DynamicList:
    """The tracker's state (section 2.5): entries, hold counter, tracked target, identities."""

    entries: list[Entry] = field(default_factory=list)
    next_id: int = 1
    held: int = 0
    tracked_id: int | None = None

    def new_id(self) -> int:
        tid = self.next_id
        self.next_id += 1
        return tid

    def find(self, target_id: int | None) -> Entry | None:
        if target_id is None:
            return None
        for e in self.entries:
            if e.id == target_id:
                return e
        return None

    def clear(self) -> None:
        """Back to static search: no entries, nothing tracked (identities keep counting)."""
        self.entries = []
        self.held = 0
        self.tracked_id = None
