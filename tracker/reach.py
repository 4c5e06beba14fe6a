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

Decision (``mirror_reach``, beyond the paper, off in ``preset paper``): until the other end of
an axis is met, the horizon test takes it to lie where the met end lies, mirrored about home
(every axis at zero, the head's centre; :func:`assumed`). The test that releases a target and
the test of what can be centred now use the ends met only, so on a head whose range is not
symmetric a target beyond the mirrored end may still be tracked there; it is not picked while
its centring angle, carried ``reach_horizon`` s on at its velocity, lies beyond the mirrored
end (a still target there too). A mirrored end is never nearer home than the head is: a head
that went past it shows the range reaches that far. Learnt alone, an end is unknown until the
head meets it: over ``vtest.avi`` (frames 0-399, ``scale=2``, ``25fps``) the head met +26.8
degrees of vergence at frame 135 (a virtual head's view may not leave the world), then at frame
148 picked a walker heading for the unmet -26.8 and lost it there 7 s later: three
reorientations in 40 s (4.5 a minute). With the mirror and ``reach_horizon`` 6 s (4 s before)
it picked at frame 207 a walker that stayed in reach: two (3.0 a minute; centroid on a person
94.6 %, image centre 85.1 %, a target tracked in 75.1 % of the frames with people in view).
Horizons of 4 and 5 s give three reorientations, 6 and 8 s two; the mirror alone, or the
horizon alone, three. Over six renderings of that footage (``scale`` 1.7 to 2.5, lens blur 0.5
to 1.0) the mean rate goes from 4.50 to 4.25 a minute and the tracked share from 72.6 to 70.0
%: the two to four reorientations of 40 s move by one either way from one rendering to the
next. The simulated heads never meet their limits in scenarios A-E (25 fps, 60 s, seed 1):
every figure there is unchanged. The same test against the driver's configured ranges from the
first frame (tried) cost scenario B with a 20 ms encoder delay 8 points of lock-on (93.2 ->
85.6 %): B's targets swing at up to 13 degrees/s, which carried 6 s on crosses +-45 degrees, so
they were refused at most moments of their swing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .types import HeadState

__all__ = [
    "Reach",
    "observe",
    "assumed",
    "out_of_reach",
    "STUCK_FRAMES",
    "MIN_SPEED",
    "MOVED_SHARE",
]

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


def assumed(reach: Reach, head: HeadState | None = None) -> Reach:
    """``reach`` with each axis's unmet end taken as the met one mirrored about home (zero),
    where that lies on the other side (``mirror_reach``, module docstring), and never nearer
    home than where ``head`` is now (the head is there: that far is in reach)."""
    lower, upper = list(reach.lower), list(reach.upper)
    for axis, name in enumerate(_AXES):
        lo, hi = lower[axis], upper[axis]
        now = 0.0 if head is None else getattr(head, name)
        if lo is None and hi is not None and hi > 0.0:
            lower[axis] = min(-hi, now)
        elif hi is None and lo is not None and lo < 0.0:
            upper[axis] = max(-lo, now)
    return Reach((lower[0], lower[1]), (upper[0], upper[1]), reach.stuck)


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
