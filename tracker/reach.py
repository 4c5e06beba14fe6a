"""The head's reach, learnt from its own encoder readings (beyond the paper).

The paper's head never meets its angle limits in the experiments of section 3. A real head
does, and so does a virtual head over footage (its view may not leave the world): the object
walks on, the head stops at the limit, and the tracker keeps "tracking" a target it can no
longer bring to the image centre. Over ``vtest.avi`` (frames 0-399, ``scale=2``) that was
half of the frames whose fixation was off every person, and a target already beyond a limit
could even be selected, with a ballistic motion that ended at the limit.

Decision: the tracker learns the limits instead of being told them (one home for a head's
limits: its driver or simulator). On each axis that it drives (tilt and the dominant
vergence), a head that was commanded to turn at ``MIN_SPEED`` or faster and turned less than
``MOVED_SHARE`` of the commanded angle for ``STUCK_FRAMES`` frames in a row is at a limit in
that direction, at the angle read. A limit only widens afterwards: a head read beyond a
learnt limit moves it there (a stall that was not a limit corrects itself). A target whose
centring angle (eq. 12: ``angle + atan(e / f_u)``) lies beyond a learnt limit by more than
the half side of the region of fixation cannot be fixated: attention may not select it and
the tracked target is released when it gets there (:func:`out_of_reach`). Nor may attention
select a target that its velocity (head rotation removed) carries out of reach within
``reach_horizon`` seconds: the head would follow it for a moment, then lose it at the limit.
Parameters ``learn_reach`` (off in ``preset paper``) and ``reach_horizon``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .types import HeadState

__all__ = ["Reach", "observe", "out_of_reach", "STUCK_FRAMES", "MIN_SPEED", "MOVED_SHARE"]

STUCK_FRAMES = 3
"""Consecutive frames a commanded axis must stay still to be at a limit."""

MIN_SPEED = math.radians(0.5)
"""Commanded angular speed (rad/s) below which a still axis is no evidence of a limit."""

MOVED_SHARE = 0.25
"""An axis that turned less than this share of the commanded angle did not obey."""

_AXES = ("tilt", "verg_dom")
_NOT_STUCK = ((0, 0), (0, 0))


@dataclass(frozen=True)
class Reach:
    """Learnt angle limits of the driven axes (rad; None: not met yet) and the run of frames
    each axis and direction has been stuck (``stuck[axis][0]`` downwards, ``[1]`` upwards).
    Axis 0 is the tilt, axis 1 the dominant vergence."""

    lower: tuple[float | None, float | None] = (None, None)
    upper: tuple[float | None, float | None] = (None, None)
    stuck: tuple[tuple[int, int], tuple[int, int]] = ((0, 0), (0, 0))

    @property
    def known(self) -> bool:
        """Whether any limit has been learnt."""
        return any(v is not None for v in (*self.lower, *self.upper))


def observe(
    reach: Reach,
    before: HeadState,
    now: HeadState,
    commanded: tuple[float, float, float] | None,
    dt: float,
) -> Reach:
    """``reach`` updated by one interval: the head read ``before`` and ``now``, ``dt`` s
    apart, under the velocity ``commanded`` (tilt, dominant, non-dominant; rad/s) in force.

    Returns
    -------
    Reach
        With a limit learnt on an axis that stayed stuck ``STUCK_FRAMES`` intervals, and
        every limit widened to the angles read.
    """
    idle = commanded is None or max(abs(commanded[0]), abs(commanded[1])) < MIN_SPEED
    if idle and reach.stuck == _NOT_STUCK and not reach.known:
        return reach  # no evidence, nothing learnt: nothing to widen or to count
    lower, upper, stuck = list(reach.lower), list(reach.upper), [list(s) for s in reach.stuck]
    for axis, name in enumerate(_AXES):
        angle = getattr(now, name)
        lo, hi = lower[axis], upper[axis]
        lower[axis] = None if lo is None else min(lo, angle)
        upper[axis] = None if hi is None else max(hi, angle)
        v = 0.0 if commanded is None else commanded[axis]
        if abs(v) < MIN_SPEED or dt <= 0.0:
            stuck[axis] = [0, 0]
            continue
        up = int(v > 0)
        turned = (angle - getattr(before, name)) * math.copysign(1.0, v)
        disobeyed = turned < MOVED_SHARE * abs(v) * dt
        stuck[axis][up] = stuck[axis][up] + 1 if disobeyed else 0
        stuck[axis][1 - up] = 0
        if stuck[axis][up] >= STUCK_FRAMES:
            if up:
                upper[axis] = angle if upper[axis] is None else max(upper[axis], angle)
            else:
                lower[axis] = angle if lower[axis] is None else min(lower[axis], angle)
    return Reach(
        (lower[0], lower[1]),
        (upper[0], upper[1]),
        ((stuck[0][0], stuck[0][1]), (stuck[1][0], stuck[1][1])),
    )


def out_of_reach(
    reach: Reach,
    head: HeadState,
    error: tuple[float, float],
    f_u: float,
    tolerance_px: float,
    velocity: tuple[float, float] = (0.0, 0.0),
    horizon: float = 0.0,
) -> bool:
    """Whether a target at ``error`` (px from the image centre: x, y) cannot be centred
    within ``tolerance_px``, now or ``horizon`` seconds on at its ``velocity`` (px/s, head
    rotation removed): its centring angle (eq. 12) then lies beyond a learnt limit by more
    than ``atan(tolerance_px / f_u)``."""
    ex, ey = error
    vx, vy = velocity
    slack = math.atan(tolerance_px / f_u)
    ahead = (vy * horizon / f_u, vx * horizon / f_u)
    needed = (
        head.tilt + math.atan(ey / f_u) + ahead[0],
        head.verg_dom + math.atan(ex / f_u) + ahead[1],
    )
    for axis in range(2):
        lo, hi = reach.lower[axis], reach.upper[axis]
        if hi is not None and needed[axis] > hi + slack:
            return True
        if lo is not None and needed[axis] < lo - slack:
            return True
    return False
