"""The dynamic list of section 2.5: its entries, their identities, and how each present
target continues an entry of the previous pair or starts a new one (sections 2.3, 2.5).

Decisions beyond SPEC.md section 7:

- ``timer`` counts acquired frames since the target was first seen (frames dropped during a
  ballistic motion included), or, with ``timer_unit = "paper_seconds"``, seconds x 0.8.
- When no motion at all is detected the whole list is held (``hold_frames``); with
  ``held_pursuit`` (default) the head pursues the tracked target at its velocity meanwhile
  (:mod:`tracker.fixation`). While only remnants of the tracked target are seen
  (``remnant_ratio``, :mod:`tracker.identity`) its hold lasts up to ``remnant_hold_s``. When
  motion is detected, entries without a partner in the present frame are deleted at once
  (the paper keeps only the latest pair of images), except the tracked target's: it is held
  the same ``hold_frames`` (its minute motion may have been removed by the opening, or
  another target taken its pixels for a frame), keeps competing with its last interest
  value, and the head continues its pursuit meanwhile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from .correspondence import (
    hessian_uncertainty,
    match_offset,
    ssd_hessian,
    stabilised_velocity,
)
from .types import HeadState

__all__ = [
    "Anchor",
    "Entry",
    "DynamicList",
    "MAX_LOST",
    "remember",
    "Measured",
    "continued",
    "started",
    "held_tracked",
    "measured_at",
    "measured_targets",
]


@dataclass(frozen=True, slots=True)
class Anchor:
    """The tracked target's grey pattern from its last whole measurement, and where it was
    last found (``still_follow``, :mod:`tracker.identity`).

    ``search`` is the search area about the centroid then (its central ``pattern_size``
    square is the pattern looked for), ``place`` where the pattern was last found, in the
    image taken at ``head`` at time ``t``.
    """

    search: np.ndarray
    place: tuple[float, float]
    head: HeadState
    t: float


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
    last_disparity_vergence: float | None = None  # verg_nondom - verg_dom (rad) then
    last_disparity_t: float | None = None  # when it was measured (s)
    ssd: float | None = None
    uncertainty: object | None = None
    pattern_velocity: tuple[float, float] | None = None
    disparity_curvature: float | None = None  # of the latest registration (Match)
    pattern_history: list[tuple[float, float]] = field(default_factory=list)
    interest: float = 0.0
    missed: int = 0  # frames the tracked target has been held without a partner
    tracked_t: float | None = None  # last time it was the tracked target (inhibition of return)
    head_rates: list[tuple[float, float]] = field(default_factory=list)  # (tilt, verg_dom) rad/s
    size_ref: float = 0.0  # its recent size, a decaying peak of npix (recent_size)
    measured_t: float | None = None  # last measured, while its pattern is followed (else t)
    anchor: Anchor | None = None  # its pattern of the last whole measurement (still_follow)

    def head_rate(self) -> tuple[float, float]:
        """The head's ``(tilt, verg_dom)`` velocity (rad/s) over the target's last sightings.

        Median of the last three encoder readings, as :meth:`slip_velocity` takes the median
        of the pattern velocities: a target is often last seen as a catch-up saccade starts,
        and that one reading is the saccade's speed, not the pursuit's (the speed the object
        moves at when the head pursued it, :func:`tracker.identity.pursued_when_lost`).
        """
        rates = self.head_rates or [(self.head.tilt_vel, self.head.verg_dom_vel)]
        return (_median([r[0] for r in rates]), _median([r[1] for r in rates]))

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


MAX_LOST = 32
"""Most lost entries kept (the most recently seen); bounds the cost of re-identification
(:mod:`tracker.identity`)."""


def remember(lost: list[Entry], gone: list[Entry], keep: int | None = None) -> list[Entry]:
    """The lost entries with ``gone`` (entries without a partner in the present pair) added;
    a re-added id replaces its older copy; the :data:`MAX_LOST` most recently seen kept, and
    the one with id ``keep`` (an attended target) whatever its age."""
    ids = {e.id for e in gone}
    kept = [e for e in lost if e.id not in ids] + list(gone)
    kept.sort(key=lambda e: -e.t)
    return kept[:MAX_LOST] + [e for e in kept[MAX_LOST:] if e.id == keep]


def listed(target_id: int) -> bool:
    """Whether an id is a listed target's, not a provisional entry's (negative,
    :meth:`DynamicList.new_provisional_id`)."""
    return target_id > 0


@dataclass
class DynamicList:
    """The tracker's state (section 2.5): entries, hold counter, tracked target, identities."""

    entries: list[Entry] = field(default_factory=list)
    lost: list[Entry] = field(default_factory=list)  # :mod:`tracker.identity`
    next_id: int = 1
    held: int = 0
    tracked_id: int | None = None
    next_provisional: int = -1

    def new_id(self) -> int:
        tid = self.next_id
        self.next_id += 1
        return tid

    def new_provisional_id(self) -> int:
        """A negative id for an entry not yet confirmed (``confirm_occurrences``): it is in
        the list, never in a frame's targets, and never selected."""
        tid = self.next_provisional
        self.next_provisional -= 1
        return tid

    def find(self, target_id: int | None) -> Entry | None:
        if target_id is None:
            return None
        for e in self.entries:
            if e.id == target_id:
                return e
        return None

    def clear(self) -> None:
        """Back to static search: no entries, nothing tracked (identities keep counting; the
        entries join the lost ones, :mod:`tracker.identity`)."""
        self.lost = remember(self.lost, self.entries)
        self.entries = []
        self.held = 0
        self.tracked_id = None


@dataclass(frozen=True)
class Measured:
    """One present target as the stages measured it, before it joins the list.

    ``search`` is its P x Q search area in the present image (eq. 4), ``disparity`` the
    registration's ``(d, d_v)`` (None: void, eq. 10) and ``disparity_curvature`` its
    correlation peak's curvature (:class:`tracker.registration.Match`).
    """

    centroid: tuple[float, float]
    npix: int
    density: float
    rect: tuple[int, int, int, int]
    search: np.ndarray
    disparity: tuple[float, float] | None
    disparity_curvature: float | None = None  # the registration's (:class:`Match`)


def continued(
    old: Entry,
    now: Measured,
    ssd: float,
    surface: np.ndarray,
    homography: np.ndarray | None,
    k: int,
    t: float,
    head: HeadState,
    pvel: tuple[float, float] | None = None,
) -> Entry:
    """The entry ``old`` continued by its partner ``now`` of frame ``k`` (eq. 5).

    Velocities (section 2.3) are the centroid's and the grey pattern's displacement at the
    SSD/SSP minimum of ``surface``, with the head's rotation (``homography``, from ``old``'s
    image to the present one; None if the head did not turn) removed; the uncertainty is
    the surface's Hessian at its minimum (eq. 16). ``pvel``: the pattern's velocity when
    already known (:func:`pattern_velocity` of the same pair).
    """
    dt = t - old.t
    vel = stabilised_velocity(old.centroid, now.centroid, homography, dt)
    ix, iy = cv2.minMaxLoc(surface)[2]  # the first minimum in row-major order, as argmin
    unc = hessian_uncertainty(ssd_hessian(surface, (ix, iy)))
    if pvel is None:
        pvel = pattern_velocity(old, now.centroid, surface, homography, t)
    size = max(float(now.npix), recent_size(old, t))
    d = now.disparity
    return Entry(
        id=old.id,
        centroid=now.centroid,
        npix=now.npix,
        density=now.density,
        rect=now.rect,
        velocity=vel,
        disparity=None if d is None else d[0],
        disparity_v=None if d is None else d[1],
        disparity_curvature=now.disparity_curvature,
        occurrences=old.occurrences + 1,
        birth_frame=old.birth_frame,
        birth_t=old.birth_t,
        frame=k,
        t=t,
        head=head,
        search=now.search,
        history=[*old.history[-2:], (k, now.centroid)],
        last_disparity=d[0] if d is not None else old.last_disparity,
        last_disparity_vergence=relative_vergence(head)
        if d is not None
        else old.last_disparity_vergence,
        last_disparity_t=t if d is not None else old.last_disparity_t,
        ssd=ssd,
        uncertainty=unc,
        pattern_velocity=pvel,
        pattern_history=[*old.pattern_history[-2:], pvel],
        tracked_t=old.tracked_t,
        head_rates=[*old.head_rates[-2:], (head.tilt_vel, head.verg_dom_vel)],
        size_ref=size,
        anchor=anchor_of(old, now, size, head, t),
    )


def pattern_velocity(
    old: Entry,
    centroid: tuple[float, float],
    surface: np.ndarray,
    homography: np.ndarray | None,
    t: float,
) -> tuple[float, float]:
    """Velocity (px/s, head rotation removed) of the grey pattern about ``centroid`` at
    ``t``, found at the SSD/SSP minimum of ``surface`` in ``old``'s search area (section 2.3):
    where it lay then (about ``old``'s centroid) and where it is now."""
    off = match_offset(surface)
    was = (_rnd(old.centroid[0]) + off[0], _rnd(old.centroid[1]) + off[1])
    now = (_rnd(centroid[0]), _rnd(centroid[1]))
    return stabilised_velocity(was, now, homography, t - old.t)


def started(target_id: int, now: Measured, k: int, t: float, head: HeadState) -> Entry:
    """A new entry for a present target without a partner (its first occurrence)."""
    d = now.disparity
    return Entry(
        id=target_id,
        centroid=now.centroid,
        npix=now.npix,
        density=now.density,
        rect=now.rect,
        velocity=(0.0, 0.0),
        disparity=None if d is None else d[0],
        disparity_v=None if d is None else d[1],
        disparity_curvature=now.disparity_curvature,
        occurrences=1,
        birth_frame=k,
        birth_t=t,
        frame=k,
        t=t,
        head=head,
        search=now.search,
        history=[(k, now.centroid)],
        last_disparity=None if d is None else d[0],
        last_disparity_vergence=None if d is None else relative_vergence(head),
        last_disparity_t=None if d is None else t,
        head_rates=[(head.tilt_vel, head.verg_dom_vel)],
        size_ref=float(now.npix),
    )


SIZE_MEMORY_S = 1.0
"""Time constant (s) of an entry's recent size (:func:`recent_size`)."""


def recent_size(e: Entry, t: float) -> float:
    """``e``'s recent size at ``t``: the peak of its #pix, decaying with
    :data:`SIZE_MEMORY_S` since it was last seen (``remnant_ratio``, :mod:`tracker.identity`)."""
    return e.size_ref * math.exp(-max(t - e.t, 0.0) / SIZE_MEMORY_S)


WHOLE_SHARE = 0.5
"""A measurement covering at least this share of a target's recent size is whole: its grey
pattern is the one the still hold follows (``still_follow``, :class:`Anchor`)."""


def anchor_of(old: Entry, now: Measured, size: float, head: HeadState, t: float) -> Anchor | None:
    """The :class:`Anchor` of an entry continued by ``now`` at ``t``: ``now``'s pattern if it
    is a whole measurement (:data:`WHOLE_SHARE` of the recent ``size``, ``now`` included),
    else the old entry's."""
    if now.npix >= WHOLE_SHARE * size:
        return Anchor(search=now.search, place=now.centroid, head=head, t=t)
    return old.anchor


def measured_at(e: Entry) -> float:
    """When ``e`` was last measured by a segment: ``e.t`` unless a followed still hold has
    moved it since (``still_follow``, :func:`tracker.identity.follow_still`)."""
    return e.t if e.measured_t is None else e.measured_t


def relative_vergence(head: HeadState) -> float:
    """The non-dominant camera's vergence relative to the dominant one's (rad)."""
    return head.verg_nondom - head.verg_dom


def held_tracked(
    state: DynamicList,
    present: list[Entry],
    hold_frames: int,
    *,
    remnant_until: float | None = None,
    t: float | None = None,
) -> Entry | None:
    """The tracked entry, held one more frame, if it has no partner among ``present`` and
    has been held fewer than ``hold_frames`` frames (module docstring); else None.

    ``remnant_until`` (a remnant of it is seen at ``t``, ``remnant_ratio``,
    :mod:`tracker.identity`): it is held, the frame not counted, while it was last measured
    at most that many seconds before ``t``; after that the frames count again (at most
    ``hold_frames`` more)."""
    if state.tracked_id is None or any(e.id == state.tracked_id for e in present):
        return None
    old = state.find(state.tracked_id)
    if old is None:
        return None
    if remnant_until is not None and t is None:
        raise ValueError("held_tracked: t is needed with remnant_until")
    if remnant_until is not None and t - measured_at(old) <= remnant_until:
        old.missed = max(old.missed, 1)
        return old
    if old.missed >= hold_frames:
        return None
    old.missed += 1
    return old


def _median(values: list[float]) -> float:
    v = sorted(values)
    n = len(v)
    return v[n // 2] if n % 2 else (v[n // 2 - 1] + v[n // 2]) / 2.0


def _rnd(v: float) -> float:
    return float(np.floor(v + 0.5))


def measured_targets(seg, cents, searches, matches) -> list[Measured]:  # noqa: ANN001
    """The present targets as measured (segments ``seg``, their centroids, search areas and
    registrations: :class:`tracker.registration.Match` or None), in the order of the
    segmentation."""
    return [
        Measured(
            cents[b],
            int(seg.npix[b]),
            float(seg.density[b]),
            tuple(int(v) for v in seg.rect[b]),  # type: ignore[arg-type]
            searches[b],
            None if matches[b] is None else matches[b].disparity,
            None if matches[b] is None else matches[b].curvature,
        )
        for b in range(len(seg))
    ]
