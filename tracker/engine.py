"""The tracker: composes the paper's stages, one call per stereo pair (figure 1).

``Tracker.step(dominant, nondominant, head=..., t=...)`` is the whole per-frame contract:

1. ballistic motion under way -> the frame is dropped; the first frame after it becomes the
   reference image for differencing (section 2.6, :mod:`tracker.reference`);
2. moving pixels of the dominant image, stabilised by the encoders (section 2.1, eq. 1);
3. foveation, classes, superclasses = targets (sections 2.2.1-2.2.3, eqs. 2-3);
4. correspondence with the dynamic list (section 2.3, eqs. 4-5);
5. registration on the non-dominant image (section 2.4, eqs. 6-10);
6. dynamic list, velocities (eq. 16), attention function and selection (section 2.5, eq. 11);
7. fixation: ballistic motion, saccade or smooth pursuit, vergence correction (section 2.6,
   eqs. 12-14, :func:`tracker.fixation.decide`).

Stage times (``FrameResult.stage_ms``, the rows of the paper's Table 1): ``static_search`` =
stabilisation and motion detection (the search for motion), ``segmentation`` = foveation,
classes and superclasses, ``velocity`` = correspondence, ``registration``, ``attention``
(dynamic list, eq. 11, selection), ``fixation`` (head command).

All state lives in the tracker's :class:`~tracker.dynamic_list.DynamicList` and its reference
images; the output is a pure function of the inputs (only ``stage_ms`` measures the machine).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections import deque

import cv2
import numpy as np

from .attention import candidates, pieces_of, select, targets_of
from .classes import classes
from .correspondence import (
    carried,
    extract_window,
    minimum_on_border,
    overlap_partner,
    pad_for_patterns,
    predicted_rect,
    ssd_ssp_surface,
)
from .correspondence import correspond as greedy_correspond
from .dynamic_list import (
    DynamicList,
    Entry,
    continued,
    held_tracked,
    listed,
    measured_at,
    measured_targets,
    pattern_velocity,
    recent_size,
    relative_vergence,
    started,
)
from .egomotion import extrapolate_head, refine_homography
from .fixation import (
    HOME,
    HOME_TOLERANCE,
    Fixation,
    decide,
    held_pursuit,
    home_increments,
    homed,
    homing,
)
from .fovea import foveate
from .geometry import image_centre, stabilising_homography
from .identity import (
    depth_jumped,
    follow_still,
    forget,
    found_in_place,
    fragments_of,
    gap,
    listed_index,
    moved_too_fast,
    overlap_pairs,
    pursued_when_lost,
    reclaimed,
    reidentify,
    reidentify_by_depth,
    remember,
    returned,
    still_velocity,
    target_index,
    too_fast,
)
from .inputs import StageClock, check_images
from .motion import moving_pixels, square_kernel
from .objects import group_objects
from .params import Params
from .reach import Reach, assumed, observe, out_of_reach
from .reference import Reference, References
from .registration import digital_vergence, pyramid, register_with
from .superclasses import superclasses
from .types import FrameResult, HeadCommand, HeadState

__all__ = ["Tracker"]


@functools.lru_cache(maxsize=64)
def _homography(
    tilt0: float, verg0: float, tilt1: float, verg1: float, f_u: float, w: int, h: int
) -> np.ndarray:
    """:func:`tracker.geometry.stabilising_homography`, read-only and remembered: a frame asks
    it for the same pair of readings once per entry."""
    hom = stabilising_homography(tilt0, verg0, tilt1, verg1, f_u, w, h)
    hom.flags.writeable = False
    return hom


MAX_TARGETS = 64
"""Most targets (superclasses) a frame keeps, the largest by #pix. Eq. 5 compares every
present target with every entry of the list, so its cost grows as their product: with
``l_d`` 0.5 px a frame of scenario A gave 580 one-pixel targets and took 10 s (a request
fuzzer found it). The scenarios and ``vtest.avi`` give at most a few dozen; the rest of such
a frame is noise."""

_EMPTY_XY = np.zeros((0, 2))
_EMPTY_I = np.zeros(0, np.int32)


class Tracker:
    """The attention-driven binocular tracker of the paper.

    Parameters
    ----------
    params : Params, optional
        Weights and thresholds; may be replaced between two steps (``tracker.params = p``),
        the new set applies from the next step.

    Notes
    -----
    Decisions beyond SPEC.md: frames are indexed by every call of :meth:`step` (dropped ones
    included), so a ballistic motion breaks the consecutiveness that eq. 14 requires; the mean
    frame interval of eq. 13 is the mean of the last 10 intervals between calls; when no
    motion is found, the reference image for differencing is kept (up to ``hold_frames``
    frames) instead of being replaced; when the tracked target is lost while other motion is
    present the head is stopped (static search); a top-down :meth:`attend` request overrides
    eq. 11 until released or the target is lost.

    Beyond the paper, for real images (each a field, off in ``preset paper``): the encoder
    homography is refined by image registration (:mod:`tracker.egomotion`); the difference
    tolerates a sub-pixel residue (:mod:`tracker.motion`) against a reference at least
    ``difference_span`` s old (:mod:`tracker.reference`); touching superclasses are one object
    (:mod:`tracker.objects`); a segment over the tracked target's predicted box continues it
    (:func:`tracker.correspondence.overlap_partner`); a piece of the tracked target may not take
    the head from it (:func:`tracker.attention.pieces_of`); and after ``home_after`` s of static
    search the head goes home (:func:`tracker.fixation.homing`), as it does at once on
    :meth:`go_home`; a tracked target held unseen is pursued at its velocity (``held_pursuit``,
    :func:`tracker.fixation.held_pursuit`). Home is the centre: every axis at zero. Also: the
    registration leaves out the last frame's moving pixels (``registration_exclusion``); eq. 5
    pairs no pattern that moved faster than ``speed_gate`` (:mod:`tracker.identity`); the head's
    angle limits are learnt and no target beyond them is selected or kept
    (:mod:`tracker.reach`); another target takes the head only by ``switch_margin``
    (:func:`tracker.attention.select`).
    """

    def __init__(self, params: Params | None = None) -> None:
        self.params = params if params is not None else Params()
        self.reset()

    # --- control --------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget everything: static search, no reference image."""
        self.state = DynamicList()
        self._frame = -1
        self._refs = References()
        self._await_ballistic = False
        self._intervals: deque[float] = deque(maxlen=10)
        self._last_t: float | None = None
        self._motion = "static_search"
        self._attend: int | None = None
        self._released: int | None = None
        self._force_stop = False
        self._cmd_vel: tuple[float, float, float] | None = None
        self._search_since: float | None = None
        self._home_now = False
        self._last_motion: np.ndarray | None = None
        self._reach = Reach()
        self._last_head: HeadState | None = None
        self._still_at: tuple[float, float] | None = None
        self._still_velocity: tuple[float, float] = (0.0, 0.0)  # of the find (still_follow)

    def attend(self, target_id: int | None) -> None:
        """Top-down attention: track ``target_id`` regardless of eq. 11 (None releases)."""
        self._attend = target_id

    @property
    def reach(self) -> Reach:
        """The head's angle limits learnt so far (:mod:`tracker.reach`)."""
        return self._reach

    @property
    def frame_count(self) -> int:
        """Steps taken since the last reset: the frame number the next step will have."""
        return self._frame + 1

    @property
    def attending(self) -> int | None:
        return self._attend

    def force_static_search(self) -> None:
        """Drop the dynamic list and stop the head at the next step."""
        self.state.clear()
        self._motion = "static_search"
        self._force_stop = True

    def go_home(self) -> None:
        """Drop the dynamic list and send the head home (the centre) at the next step; static
        search resumes there."""
        self._home_now = True

    # --- the per-frame contract ----------------------------------------------------------
    def step(
        self,
        dominant: np.ndarray,
        nondominant: np.ndarray,
        *,
        head: HeadState | None = None,
        t: float,
    ) -> FrameResult:
        """Process one stereo pair and return everything computed for it.

        Parameters
        ----------
        dominant, nondominant : (H, W) uint8 arrays
            Left (dominant) and right images of one stereo pair.
        head : HeadState
            Encoder reading at the time of the pair (zeros if omitted).
        t : float
            Time of the pair in seconds (monotonic).

        Returns
        -------
        FrameResult
        """
        res = self._go_home_if_idle(self._step(dominant, nondominant, head=head, t=t))
        res = self._with_attend_state(res)
        cmd = res.command
        if cmd.kind == "velocity":
            self._cmd_vel = (cmd.tilt, cmd.verg_dom, cmd.verg_nondom)
        elif cmd.kind in ("stop", "position"):
            self._cmd_vel = (0.0, 0.0, 0.0)
        return res

    def _continue_tracked(
        self, prev_entries, partner, m, seg, cents, head, t, w, h, small, refused
    ) -> None:
        """Give the tracked target, if eq. 5 left it without a partner, the segment over its
        predicted box (:func:`tracker.correspondence.overlap_partner`), even one eq. 5 gave
        to another entry: over the tracked target's place that entry is a piece of it; with
        ``merge_guard``, not a segment it merged into with another target
        (:meth:`_merged`, :mod:`tracker.identity`), nor one of the ``refused`` pairs
        (:meth:`_stale_refusals`)."""
        a = self._tracked_index(prev_entries)
        if a is None or any(pa == a for pa, _ in partner.values()):
            return
        old = prev_entries[a]
        pred = self._predicted_box(old, head, t, w, h)
        fits = [
            b
            for b in range(len(seg))
            if b not in small
            and self._same_size(old.npix, int(seg.npix[b]))
            and (a, b) not in refused
        ]
        b = overlap_partner(pred, [tuple(map(float, r)) for r in seg.rect], fits)
        if b is None:
            return
        if self.params.merge_guard and self._merged(
            a, prev_entries, seg.rect[b], cents[b], head, t, w, h
        ):
            return  # the segment is the tracked target merged with another one
        partner[b] = (a, float(m[a, b]))

    def _tracked_still_at(
        self, padded: np.ndarray | None, head: HeadState, t: float, w: int, h: int
    ) -> tuple[float, float] | None:
        """Where the tracked target's grey pattern is found still in the present image
        (``padded``: :func:`tracker.correspondence.pad_for_patterns`; None with the option
        off), within ``still_hold_s`` of its last measurement
        (:func:`tracker.identity.found_in_place`); None if it is not, or with the option
        off. With ``still_follow`` the pattern is its last whole measurement's (its
        :class:`~tracker.dynamic_list.Anchor`), looked for about where it was last found,
        and a find that moved faster than ``still_follow_speed`` is none; the anchor then
        follows the find."""
        p = self.params
        e = self.state.find(self.state.tracked_id)
        if padded is None or e is None or t - measured_at(e) > p.still_hold_s:
            return None
        a = e.anchor if p.still_follow else None
        if a is None:
            search, at, seen_from, since = e.search, e.centroid, e.head, e.t
        else:
            search, at, seen_from, since = a.search, a.place, a.head, a.t
        c = carried(at, self._rotation(seen_from, head, w, h))
        centre = (int(math.floor(c[0] + 0.5)), int(math.floor(c[1] + 0.5)))
        window = extract_window(padded, centre, p.search_size, p.search_size // 2 + 1)
        found = found_in_place(search, window, centre, p.pattern_size, p.l_ac)
        if found is None or not p.still_follow:
            return found
        velocity = still_velocity(found, c, t - since)
        if moved_too_fast(velocity, p.still_follow_speed):
            return None
        if a is not None:
            e.anchor = dataclasses.replace(a, place=found, head=head, t=t)
        self._still_velocity = velocity
        return found

    def _follow_still(self, e: Entry | None, head: HeadState, t: float, w: int, h: int) -> None:
        """With ``still_follow``, the held tracked entry ``e`` moved to where its pattern is
        found still this frame (:func:`tracker.identity.follow_still`)."""
        if self.params.still_follow and e is not None and self._still_at is not None:
            rotation = self._rotation(e.head, head, w, h)
            follow_still(e, self._still_at, self._still_velocity, rotation, head, t)

    def _stale_refusals(self, entries, cents, surfaces, head, t, w, h) -> frozenset:
        """The pairs ``(entry, segment)`` that may not continue a stale entry (unmeasured for
        over ``position_gate_after_s``), by eq. 5 or by overlap: the segment lies beyond the
        gate of where the entry is expected (:meth:`_expected_places`), or eq. 5 does not
        find its pattern inside the entry's search area (the SSD/SSP minimum on the area's
        border: the pattern may lie beyond, :func:`tracker.correspondence.minimum_on_border`).
        Empty with ``position_gate`` 0."""
        p = self.params
        if p.position_gate <= 0.0:
            return frozenset()
        out = set()
        for a, e in enumerate(entries):
            expected = self._expected_places(e, head, t, w, h)
            if expected is None:
                continue
            places, gate = expected
            for b, c in enumerate(cents):
                if minimum_on_border(surfaces[(a, b)]) or gap(c, places) > gate:
                    out.add((a, b))
        return frozenset(out)

    def _expected_places(self, e: Entry, head, t, w, h):
        """``(places, gate)`` for a stale entry ``e`` (unmeasured for over
        ``position_gate_after_s``), None for a fresh one or with ``position_gate`` 0: where
        its pattern is found still in place if it is the tracked target
        (:meth:`_tracked_still_at`; ``still_gate`` px from there, a measured place), else
        where it was, carried by the head's rotation, and where its motion takes it
        (:meth:`_expected_centroid`), ``position_gate`` px from the nearer
        (:mod:`tracker.identity`). Computed once per entry: the head's rotation since it was
        seen is the same for every segment."""
        p = self.params
        if p.position_gate <= 0.0 or t - measured_at(e) <= p.position_gate_after_s:
            return None
        if e.id == self.state.tracked_id and self._still_at is not None:
            return [self._still_at], (p.still_gate or p.position_gate)
        stayed = carried(e.centroid, self._rotation(e.head, head, w, h))
        return [stayed, self._expected_centroid(e, head, t, w, h)], p.position_gate

    def _tracked_index(self, entries: list[Entry]) -> int | None:
        """Position of the tracked target in ``entries``, None if it is not there."""
        tracked = self.state.tracked_id
        return next((i for i, e in enumerate(entries) if e.id == tracked), None)

    def _too_small(self, seg, t: float) -> frozenset[int]:
        """Segments too small to measure the tracked target (``remnant_ratio``,
        :mod:`tracker.identity`): under that share of its recent size."""
        p = self.params
        e = self.state.find(self.state.tracked_id)
        if p.remnant_ratio <= 0.0 or e is None:
            return frozenset()
        floor = p.remnant_ratio * recent_size(e, t)
        return frozenset(b for b, n in enumerate(seg.npix) if n < floor)

    def _remnants(self, seg, small, partner, parent, head, t, w, h) -> frozenset[int]:
        """While the tracked target has no partner, the segments of ``small`` that nothing
        continued and that meet its predicted box grown by ``fragment_gap``: remnants of it,
        no targets of their own (:mod:`tracker.identity`)."""
        a = self._tracked_index(self.state.entries)
        free = [b for b in small if b not in partner and b not in parent]
        if a is None or not free or any(pa == a for pa, _ in partner.values()):
            return frozenset()
        pred = self._predicted_box(self.state.entries[a], head, t, w, h)
        # both grown by half the gap: the box meets the segment grown by the whole gap
        meets = pieces_of(pred, [tuple(seg.rect[b]) for b in free], self.params.fragment_gap / 2)
        return frozenset(b for b, m in zip(free, meets, strict=True) if m)

    def _predicted_box(self, e: Entry, head, t, w, h):
        """``e``'s rectangle in the present image (:func:`tracker.correspondence.predicted_rect`:
        the head's rotation since it was seen and its own slip velocity)."""
        hom = self._rotation(e.head, head, w, h)
        return predicted_rect(e.rect, hom, e.slip_velocity(), t - e.t)

    def _merged(self, a, prev_entries, rect, point, head, t, w, h) -> bool:
        """Whether another listed entry, at least as large as entry ``a``, has its predicted
        centroid in ``rect`` (a segment's) and nearer the segment's centroid ``point`` than
        ``a``'s: the segment is two targets merged and lies mostly on that other one (a
        smaller entry there is taken for a piece of ``a``)."""
        gaps = {}
        for i, e in enumerate(prev_entries):
            counted = listed(e.id) or self.params.merge_guard_provisional
            if i != a and (not counted or e.npix < prev_entries[a].npix):
                continue
            qx, qy = self._predicted_centroid(e, e.head, head, t, w, h)
            if i == a or (rect[0] <= qx <= rect[2] and rect[1] <= qy <= rect[3]):
                gaps[i] = math.hypot(point[0] - qx, point[1] - qy)
        return any(g < gaps[a] for i, g in gaps.items() if i != a)

    def _expected_centroid(self, e: Entry, head, t, w, h) -> tuple[float, float]:
        """Where ``e`` lies in the present image: :meth:`_predicted_centroid`, except for a
        target the head pursued when it was last seen (:func:`pursued_when_lost`): the object
        went on as the head did, at the head's rate then (:meth:`Entry.head_rate`), and sits
        where it was seen from there."""
        seen_from = e.head
        if pursued_when_lost(e):
            dt = t - e.t
            rate = e.head_rate()
            seen_from = HeadState(
                tilt=e.head.tilt + rate[0] * dt, verg_dom=e.head.verg_dom + rate[1] * dt
            )
        return self._predicted_centroid(e, seen_from, head, t, w, h)

    def _predicted_centroid(self, e: Entry, seen_from, head, t, w, h) -> tuple[float, float]:
        """``e``'s centroid in the present image: carried by the head's rotation from
        ``seen_from`` to ``head``, then moved by its own (slip) velocity since it was seen."""
        px, py = carried(e.centroid, self._rotation(seen_from, head, w, h))
        vx, vy = e.slip_velocity()
        return (px + vx * (t - e.t), py + vy * (t - e.t))

    def _associate_by_overlap(
        self, prev_entries, partner, m, seg, head, t, w, h, small, refused
    ) -> None:
        """Continue every entry that eq. 5 left without a partner by the free segment over
        its predicted box (:func:`tracker.identity.overlap_pairs`); not the tracked one by a
        segment of ``small``."""
        taken = {a for a, _ in partner.values()}
        tracked = self._tracked_index(prev_entries)
        predicted = {}
        for a, old in enumerate(prev_entries):
            if a not in taken:
                predicted[a] = self._predicted_box(old, head, t, w, h)
        rects = [tuple(map(float, r)) for r in seg.rect]
        free = [b for b in range(len(seg)) if b not in partner]

        def fits(a: int, b: int) -> bool:
            if (a == tracked and b in small) or (a, b) in refused:
                return False
            return self._same_size(prev_entries[a].npix, int(seg.npix[b]))

        for a, b in overlap_pairs(predicted, rects, free, fits):
            partner[b] = (a, float(m[a, b]))

    def _go_home_if_idle(self, res: FrameResult) -> FrameResult:
        """After ``home_after`` s of static search (:func:`homing`), or at once after
        :meth:`go_home`, one ballistic motion to :data:`HOME`."""
        asked, self._home_now = self._home_now, False
        if asked:
            self._attend = None
            inc = home_increments(res.head, HOME, HOME_TOLERANCE)
        else:
            if res.motion != "static_search":
                self._search_since = None
                return res
            if self._search_since is None:
                self._search_since = res.t
            waited = res.t - self._search_since
            inc = homing(res.head, HOME, waited, self.params.home_after, HOME_TOLERANCE)
            if inc is None:
                return res
        self.state.clear()
        self._search_since = None
        self._motion = "static_search"
        self._await_ballistic = self._await_ballistic or inc is not None
        return homed(res, inc, self.params)

    def _step(self, dominant, nondominant, *, head, t) -> FrameResult:
        """:meth:`step` without the bookkeeping of the last commanded velocity."""
        p = self.params
        head, k = self._advance(dominant, nondominant, head, t)
        h, w = dominant.shape
        clock = StageClock()
        force_stop = self._force_stop
        self._force_stop = False
        self._learn_reach(head)
        # 1. ballistic motion under way: drop; the first frame after it is the reference only
        if head.ballistic:
            self._await_ballistic = True
            return self._bare(k, t, head, w, h, "ballistic", clock.ms)
        ref = self._refs.current
        if self._await_ballistic or ref is None or ref.image.shape != dominant.shape:
            motion = "ballistic" if self._await_ballistic else self._motion
            self._await_ballistic = False
            self._last_motion = None  # the view moved: the last moving pixels are elsewhere
            self._set_reference(dominant, head, t, restart=True)
            cmd = HeadCommand("stop") if force_stop else HeadCommand("hold")
            return self._bare(k, t, head, w, h, motion, clock.ms, cmd)

        # the image padded for the grey patterns once a frame: here only if the still hold
        # needs it before the segmentation (else eq. 5 pads it, on frames with targets)
        padded = pad_for_patterns(dominant, p.search_size) if p.still_hold_s > 0.0 else None
        self._still_at = self._tracked_still_at(padded, head, t, w, h)
        # 2-3. moving pixels, foveation, classes, superclasses
        motion_img, reduced = self._moving_pixels(dominant, head, ref)
        clock.lap("static_search")
        elements, cls, seg = self._segment(motion_img)
        clock.lap("segmentation")
        if len(seg) == 0:
            # Keep the older reference so that minute motion accumulates into a detectable
            # displacement (the paper's consecutive images were 1.25 s apart).
            self._refs.age += 1
            if self._refs.age > p.hold_frames:
                self._set_reference(dominant, head, t, reduced)
            return self._no_motion(k, t, head, w, h, clock, force_stop)
        self._set_reference(dominant, head, t, reduced)

        # 4. correspondence along the sequence (eqs. 4-5)
        cents = [(float(c[0]), float(c[1])) for c in seg.centroid]
        small = self._too_small(seg, t)
        if padded is None:
            padded = pad_for_patterns(dominant, p.search_size)
        searches, partner, surfaces, patterns, velocities = self._correspond(
            padded, seg, cents, head, t, w, h, small
        )
        clock.lap("velocity")

        # 5. registration (eqs. 6-10)
        disp = self._register(dominant, nondominant, head, cents)
        clock.lap("registration")

        # 6. dynamic list, velocities and attention (eq. 11)
        measured = measured_targets(seg, cents, searches, disp)
        parent = fragments_of(seg.rect, partner, p.fragment_gap) if p.absorb_fragments else {}
        remnants = self._remnants(seg, small, partner, parent, head, t, w, h)
        targets, selected, trackable = self._attention(
            measured, partner, surfaces, patterns, velocities, parent, remnants, k, t, head, w, h
        )
        clock.lap("attention")

        # 7. fixation (eqs. 12-14)
        fix = self._fixate(selected, trackable, head, w, h, force_stop)
        clock.lap("fixation")
        of_segment = seg.of_class[cls.member] if len(elements) else _EMPTY_I
        index = listed_index(target_index(len(seg), parent, remnants), targets)
        of_target = np.where(of_segment >= 0, index[np.maximum(of_segment, 0)], -1)
        return FrameResult(
            frame=k,
            t=t,
            processed=True,
            motion=fix.motion,
            targets=tuple(tg for tg in targets if listed(tg.id)),
            selected_id=selected,
            tracked_id=self.state.tracked_id,
            command=fix.command,
            reorientation=fix.reorientation,
            held=False,
            head=head,
            filtered_centroid=fix.filtered_centroid,
            fixation_error=fix.fixation_error,
            image_size=(w, h),
            stage_ms=clock.ms,
            moving_xy=np.column_stack([elements.x, elements.y]),
            moving_weight=elements.weight,
            moving_target=of_target.astype(np.int32),
        )

    # --- the stages -----------------------------------------------------------------------
    def _advance(self, dominant, nondominant, head, t) -> tuple[HeadState, int]:
        """Check a step's inputs, count the frame and its interval; the head reading used
        (carried over ``encoder_latency``) and the frame number."""
        p = self.params
        head = head if head is not None else HeadState()
        if p.encoder_latency > 0.0:
            head = extrapolate_head(head, p.encoder_latency, self._cmd_vel)
        check_images(dominant, nondominant)
        if not math.isfinite(t) or (self._last_t is not None and t <= self._last_t):
            raise ValueError(f"t must increase between steps; got {t} after {self._last_t}")
        self._frame += 1
        if self._last_t is not None:
            self._intervals.append(t - self._last_t)
        self._last_t = t
        return head, self._frame

    def _moving_pixels(
        self, dominant: np.ndarray, head: HeadState, ref: Reference
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Eq. 1 against the reference image, stabilised by the encoders (section 2.1) and,
        with ``stabilisation="registered"``, refined by registration; and the dominant image
        at the registration's working level when it was computed (else None)."""
        p = self.params
        h, w = dominant.shape
        hom = self._rotation(ref.head, head, w, h)
        reduced = None
        if p.stabilisation == "registered" and (hom is not None or self._head_moving(head)):
            refined = refine_homography(
                dominant,
                ref.image,
                hom,
                fovea_fraction=p.fovea_fraction,
                max_shift=p.max_registration_shift,
                exclude=self._movers(dominant.shape),
                previous_reduced=ref.reduced,
            )
            hom, reduced = refined.homography, refined.reduced
        moving = moving_pixels(
            dominant,
            ref.image,
            hom,
            opening_size=p.opening_size,
            motion_threshold=p.motion_threshold,
            gradient_threshold=p.gradient_threshold,
            shift_tolerance=p.shift_tolerance,
            edge_tolerance=p.edge_tolerance,
        )
        self._last_motion = moving
        return moving, reduced

    def _movers(self, shape: tuple[int, ...]) -> np.ndarray | None:
        """The last frame's moving pixels grown by ``registration_exclusion`` px, left out of
        the registration (:func:`tracker.egomotion.refine_homography`); None: nothing."""
        last, g = self._last_motion, int(round(self.params.registration_exclusion))
        if g <= 0 or last is None or last.shape != shape:
            return None
        return cv2.dilate(last, square_kernel(2 * g + 1))

    def _segment(self, motion_img: np.ndarray):
        """Foveation, classes, superclasses, objects (sections 2.2.1-2.2.3, eqs. 2-3)."""
        p = self.params
        elements = foveate(
            motion_img,
            fovea_fraction=p.fovea_fraction,
            block=p.periphery_block,
            fraction=p.periphery_fraction,
        )
        cls = classes(elements, p.l_d)
        seg = superclasses(cls, p.l_d, factor=p.superclass_factor, ratio=p.density_ratio)
        objects = group_objects(seg, p.object_gap, centroid=p.object_centroid)
        return elements, cls, objects.largest(MAX_TARGETS)

    def _correspond(self, padded, seg, cents, head, t, w, h, small):
        """The present targets' search areas and their partners among the list's entries
        (eqs. 4-5; ``overlap_continuation`` for the tracked one, ``overlap_association`` for
        every one): ``(searches, partner, surfaces, patterns, velocities)``, ``partner[b] =
        (a, SSD')``, ``surfaces[(a, b)]`` the SSD/SSP surface, ``patterns[b]`` the R_2
        pattern and ``velocities[(a, b)]`` the grey pattern's velocity of a pair the speed
        gate tested. The segments ``small`` do not continue the tracked target
        (``remnant_ratio``, :meth:`_too_small`). ``padded`` is the dominant image as
        :func:`tracker.correspondence.pad_for_patterns` pads it."""
        p = self.params
        pad = p.search_size // 2 + 1
        r2 = [extract_window(padded, c, p.pattern_size, pad) for c in cents]
        searches = [extract_window(padded, c, p.search_size, pad).copy() for c in cents]
        prev_entries = self.state.entries
        m = np.full((len(prev_entries), len(cents)), np.inf)
        surfaces: dict[tuple[int, int], np.ndarray] = {}  # (entry, segment) -> SSD/SSP
        for a, e in enumerate(prev_entries):
            for b in range(len(cents)):
                surf = ssd_ssp_surface(r2[b], e.search)
                surfaces[(a, b)] = surf
                m[a, b] = float(surf.min())
        gated = m
        if p.size_gate > 0.0:
            gated = m.copy()
            for a, e in enumerate(prev_entries):
                for b in range(len(cents)):
                    if not self._same_size(e.npix, int(seg.npix[b])):
                        gated[a, b] = np.inf
        refused = self._stale_refusals(prev_entries, cents, surfaces, head, t, w, h)
        if refused:
            gated = gated.copy()
            for a, b in refused:
                gated[a, b] = np.inf
        tracked = self._tracked_index(prev_entries)
        if small and tracked is not None:
            gated = gated.copy()
            gated[tracked, sorted(small)] = np.inf
        velocities: dict[tuple[int, int], tuple[float, float]] = {}
        if p.speed_gate > 0.0:
            gated, velocities = self._speed_gated(
                gated, prev_entries, cents, surfaces, head, t, w, h
            )
        matches = greedy_correspond(gated, p.l_ac)
        partner: dict[int, tuple[int, float]] = {b: (a, v) for a, b, v in matches}
        if p.overlap_continuation:
            self._continue_tracked(
                prev_entries, partner, m, seg, cents, head, t, w, h, small, refused
            )
        if p.overlap_association:
            self._associate_by_overlap(prev_entries, partner, m, seg, head, t, w, h, small, refused)
        return searches, partner, surfaces, r2, velocities

    def _speed_gated(self, m, prev_entries, cents, surfaces, head, t, w, h):
        """``(gated, velocities)``: ``m`` with +inf where the present pattern would have
        moved faster than ``speed_gate`` since the entry was seen
        (:func:`tracker.identity.too_fast`), and the pattern velocity of each pair tested,
        for :func:`tracker.dynamic_list.continued`. Only the pairs eq. 5 could accept
        (``SSD' <= L_ac``) are tested: no other is ever paired."""
        gated = m.copy()
        velocities: dict[tuple[int, int], tuple[float, float]] = {}
        p = self.params
        for a, b in zip(*np.nonzero(m <= p.l_ac), strict=True):
            e = prev_entries[a]
            rot = self._rotation(e.head, head, w, h)
            v = pattern_velocity(e, cents[b], surfaces[(a, b)], rot, t)
            velocities[(int(a), int(b))] = v
            if too_fast(v, p.speed_gate):
                gated[a, b] = np.inf
        return gated, velocities

    def _register(self, dominant, nondominant, head, cents):
        """Each present target's disparity on the non-dominant image (eqs. 6-10)."""
        p = self.params
        if p.nondom_vergence == "digital" and head.verg_nondom != head.verg_dom:
            nondominant = digital_vergence(nondominant, head, p.f_u)
        return register_with(
            p, pyramid(dominant), pyramid(nondominant), cents, relative_vergence(head)
        )

    def _depth_gated(self, measured, partner, prev_entries, head, t):
        """``measured`` with the disparity of each continued target void where it jumped
        from its entry's last valid one (:func:`tracker.identity.depth_jumped`)."""
        p = self.params
        if p.disparity_gate <= 0.0:
            return measured
        rel = relative_vergence(head)
        out = list(measured)
        for b, (a, _) in partner.items():
            d = measured[b].disparity
            old = prev_entries[a]
            if d is not None and depth_jumped(old, d[0], rel, t, p.f_u, p.disparity_gate):
                out[b] = dataclasses.replace(measured[b], disparity=None, disparity_curvature=None)
        return out

    def _attention(
        self, measured, partner, surfaces, patterns, velocities, parent, remnants, k, t, head, w, h
    ):
        """The new dynamic list, the targets with their interest (eq. 11), and the selection
        (section 2.5; a top-down :meth:`attend` first): ``(targets, selected, trackable)``.
        A fragment (``parent[b]``, :func:`tracker.identity.fragments_of`) is no target."""
        p = self.params
        st = self.state
        prev_entries = st.entries
        st.lost = self._forget(st.lost, t)
        entries: list[Entry] = []
        measured = self._depth_gated(measured, partner, prev_entries, head, t)
        depths = {  # the continued targets' disparities, by segment
            b: measured[b].disparity[0] for b in partner if measured[b].disparity is not None
        }
        segments: list[int] = []  # the segment of each entry
        for b, now in enumerate(measured):
            if b in parent or b in remnants:
                continue
            segments.append(b)
            if b in partner:
                a, ssd = partner[b]
                old = prev_entries[a]
                rot = self._rotation(old.head, head, w, h)
                pv = velocities.get((a, b))
                entries.append(continued(old, now, ssd, surfaces[(a, b)], rot, k, t, head, pv))
            else:
                entries.append(
                    self._new_or_returned(now, patterns[b], k, t, head, w, h, list(depths.values()))
                )
        for j, e in enumerate(entries):  # confirmed: a provisional entry gets its id
            if not listed(e.id) and e.occurrences >= p.confirm_occurrences:
                b = segments[j]
                i = None
                if p.reid_on_confirm and st.lost:
                    others = [d for c, d in depths.items() if c != b]
                    i = self._lost_match(measured[b], patterns[b], head, t, w, h, others)
                if i is None:
                    e.id = st.new_id()
                else:
                    entries[j] = reclaimed(st.lost.pop(i), e)
        targets = targets_of(entries, k, t, w, h, p, st.tracked_id)
        for e, tg in zip(entries, targets, strict=True):
            e.interest = tg.interest
        until = p.remnant_hold_s if remnants else None
        if self._still_at is not None:
            until = max(until or 0.0, p.still_hold_s)
        held = held_tracked(st, entries, p.hold_frames, remnant_until=until, t=t)
        self._follow_still(held, head, t, w, h)
        st.entries = entries + ([held] if held is not None else [])
        st.held = 0
        ids = [e.id for e in st.entries]
        taken = {a for a, _ in partner.values()}
        gone = [
            e
            for a, e in enumerate(prev_entries)
            if a not in taken and e.id not in ids and listed(e.id)
        ]
        st.lost = self._forget(remember(st.lost, gone, keep=self._attend), t)
        far, soon = self._beyond_reach(st.entries, head, w, h)
        if st.tracked_id in far:
            st.tracked_id = None  # released: the head cannot bring it to the centre
        far |= soon - {st.tracked_id}  # the tracked one is kept until it is out of reach
        attending = self._attend_pending(ids)
        if attending is not None:
            selected, trackable = (attending, True) if attending in ids else (None, False)
        else:
            pool = [
                e
                for e in candidates(st.entries, st.find(st.tracked_id), p)
                if listed(e.id) and e.id not in far
            ]
            selected, trackable = select(
                [e.id for e in pool],
                [e.interest for e in pool],
                [e.occurrences for e in pool],
                p.min_occurrences,
                tracked=st.tracked_id,
                margin=p.switch_margin,
            )
        if st.tracked_id is not None and st.tracked_id not in ids:
            st.tracked_id = None
        return targets, selected, trackable

    def _new_or_returned(self, now, pattern, k, t, head, w, h, depths=()) -> Entry:
        """A present target without a partner: a lost entry come back
        (:func:`tracker.identity.reidentify`, then by depth among the continued targets'
        disparities ``depths``, :func:`tracker.identity.reidentify_by_depth`), or a new one
        with a new id."""
        st = self.state
        if st.lost:
            i = self._lost_match(now, pattern, head, t, w, h, depths)
            if i is not None:
                return returned(st.lost.pop(i), started(0, now, k, t, head))
        tid = st.new_id() if self.params.confirm_occurrences <= 1 else st.new_provisional_id()
        return started(tid, now, k, t, head)

    def _lost_match(self, now, pattern, head, t, w, h, depths) -> int | None:
        """Index in the lost entries of the one the present target ``now`` is
        (:func:`tracker.identity.reidentify`, then by depth among the continued targets'
        disparities ``depths``, :func:`tracker.identity.reidentify_by_depth`), or None."""
        p = self.params
        st = self.state
        i = reidentify(
            st.lost,
            now,
            pattern,
            lambda e: self._expected_centroid(e, head, t, w, h),
            radius=p.reid_radius,
            match=p.reid_match,
            size_ratio=p.reid_size_ratio,
            disparity=p.reid_disparity,
            t=t,
            seen=lambda e: carried(e.centroid, self._rotation(e.head, head, w, h)),
            speed=p.reid_speed,
            attended=self._attend,
        )
        if i is None:
            i = reidentify_by_depth(
                st.lost,
                now,
                pattern,
                vergence=relative_vergence(head),
                f_u=p.f_u,
                present=depths,
                tolerance=p.reid_depth,
                match=p.reid_match,
                size_ratio=p.reid_size_ratio,
            )
        return i

    def _forget(self, lost: list[Entry], t: float) -> list[Entry]:
        """The lost entries still remembered at ``t`` (``memory_s``; the attended one
        ``attend_memory_s`` at least, :func:`tracker.identity.forget`)."""
        p = self.params
        return forget(lost, t, p.memory_s, keep=self._attend, keep_s=p.attend_memory_s)

    def _attend_pending(self, ids: list[int]) -> int | None:
        """The top-down request still standing: its target is present, or lost for less than
        ``max(memory_s, attend_memory_s)`` (it may be re-identified); else released."""
        lost = {e.id for e in self.state.lost}
        if self._attend is not None and self._attend not in ids and self._attend not in lost:
            self._released, self._attend = self._attend, None
        return self._attend

    def _with_attend_state(self, res: FrameResult) -> FrameResult:
        """``res`` with the top-down request's state: its id, how long its target has not
        been seen, and a release for a target lost longer than ``max(memory_s,
        attend_memory_s)``."""
        st = self.state
        st.lost = self._forget(st.lost, res.t)
        self._attend_pending([e.id for e in st.entries])
        released, self._released = self._released, None
        lost_s = None
        if self._attend is not None and res.target(self._attend) is None:
            seen = st.find(self._attend) or next(e for e in st.lost if e.id == self._attend)
            lost_s = res.t - seen.t
        if self._attend is None and released is None:
            return res
        return dataclasses.replace(
            res, attended_id=self._attend, attended_lost_s=lost_s, released_id=released
        )

    def _fixate(self, selected, trackable, head, w, h, force_stop) -> Fixation:
        """Section 2.6's decision (:func:`tracker.fixation.decide`), applied to the state."""
        fix = decide(
            self.state,
            selected,
            trackable,
            head,
            image_centre(w, h),
            self._dt(),
            self._motion,
            force_stop,
            self.params,
        )
        self.state.tracked_id = fix.tracked_id
        tracked = self.state.find(fix.tracked_id)
        if tracked is not None:
            tracked.tracked_t = tracked.t
        self._motion = fix.pursuit
        self._await_ballistic = self._await_ballistic or fix.reorientation
        return fix

    def _rotation(self, old: HeadState, new: HeadState, w: int, h: int) -> np.ndarray | None:
        """The stabilising homography from an image taken at ``old`` to one at ``new``
        (section 2.1); None when the head did not turn."""
        if old.tilt == new.tilt and old.verg_dom == new.verg_dom:
            return None
        return _homography(old.tilt, old.verg_dom, new.tilt, new.verg_dom, self.params.f_u, w, h)

    # --- helpers --------------------------------------------------------------------------
    def _same_size(self, before: int, now: int) -> bool:
        """Whether a segment of ``now`` moving pixels may continue an entry of ``before``
        (``size_gate``, beyond the paper: when two objects cross, their pieces took each
        other's ids frame after frame, a target of 450 px continued by one of 120 px)."""
        gate = self.params.size_gate
        lo, hi = min(before, now), max(before, now)
        return gate <= 0.0 or (lo > 0 and hi <= gate * lo)

    def _head_moving(self, head: HeadState) -> bool:
        """Whether the head may have turned since the reference image although the encoders
        say not (a lagging reading): it reports a velocity, or one was commanded."""
        velocities = (head.tilt_vel, head.verg_dom_vel, *(self._cmd_vel or (0.0, 0.0, 0.0)))
        return any(v != 0.0 for v in velocities)

    def _set_reference(
        self,
        image: np.ndarray,
        head: HeadState,
        t: float,
        reduced: np.ndarray | None = None,
        *,
        restart: bool = False,
    ) -> None:
        """Keep a frame for differencing (:mod:`tracker.reference`; ``reduced``: its image
        at the registration's working level, if computed; ``restart``: forget the older
        ones, after a ballistic motion or at the start)."""
        if restart:
            self._refs.clear()
        self._refs.push(image, head, t, self.params.difference_span, self._dt(), reduced)

    def _learn_reach(self, head: HeadState) -> None:
        """Learn the head's angle limits from the last interval (:mod:`tracker.reach`)."""
        before, self._last_head = self._last_head, head
        if not self.params.learn_reach or before is None or head.ballistic or not self._intervals:
            return
        self._reach = observe(self._reach, before, head, self._cmd_vel, self._intervals[-1])

    def _beyond_reach(
        self, entries: list[Entry], head: HeadState, w: int, h: int
    ) -> tuple[set[int], set[int]]:
        """Ids of the entries the head cannot centre now, and of the others it could not
        ``reach_horizon`` s on at their velocity (:func:`tracker.reach.out_of_reach`; the
        latter against the mirrored reach with ``mirror_reach``)."""
        p = self.params
        now: set[int] = set()
        soon: set[int] = set()
        if not p.learn_reach or not self._reach.known:
            return now, soon
        cx, cy = image_centre(w, h)
        slack = p.test_window / 2.0
        ahead = assumed(self._reach, head) if p.mirror_reach else self._reach
        for e in entries:
            err = (e.centroid[0] - cx, e.centroid[1] - cy)
            if out_of_reach(self._reach, head, err, p.f_u, slack):
                now.add(e.id)
            elif out_of_reach(ahead, head, err, p.f_u, slack, e.slip_velocity(), p.reach_horizon):
                soon.add(e.id)
        return now, soon

    def _dt(self) -> float:
        if not self._intervals:
            return 1.0 / 25.0
        return float(sum(self._intervals) / len(self._intervals))

    def _no_motion(self, k, t, head, w, h, clock, force_stop) -> FrameResult:
        """No moving pixel: hold the list up to ``hold_frames`` frames, then static search;
        with ``held_pursuit`` the head pursues the tracked target at its velocity meanwhile
        (:func:`tracker.fixation.held_pursuit`)."""
        st = self.state
        if self._still_at is None:  # a tracked target still in place is held uncounted
            st.held += 1
        if st.held > self.params.hold_frames or force_stop or not st.entries:
            was_tracking = st.tracked_id is not None or force_stop
            st.clear()
            self._motion = "static_search"
            moving = any(v != 0.0 for v in (head.tilt_vel, head.verg_dom_vel, head.verg_nondom_vel))
            cmd = HeadCommand("stop") if (was_tracking or moving) else HeadCommand("hold")
            return self._bare(k, t, head, w, h, "static_search", clock.ms, cmd, processed=True)
        motion = self._motion if st.tracked_id is not None else "static_search"
        clock.lap("attention")
        tracked = st.find(st.tracked_id)
        self._follow_still(tracked, head, t, w, h)
        if self.params.held_pursuit and tracked is not None:  # the head pursues it unseen
            fix = held_pursuit(tracked, self.params)
            self._motion = fix.pursuit
            return self._bare(
                k, t, head, w, h, fix.motion, clock.ms, fix.command, processed=True, held=True
            )
        return self._bare(k, t, head, w, h, motion, clock.ms, processed=True, held=True)

    def _bare(
        self, k, t, head, w, h, motion, stage, cmd=None, processed: bool = False, held=False
    ) -> FrameResult:
        """A result with no targets: dropped, reference, static-search or held frame."""
        return FrameResult(
            frame=k,
            t=t,
            processed=processed,
            motion=motion,
            targets=(),
            selected_id=None,
            tracked_id=self.state.tracked_id,
            command=cmd or HeadCommand("hold"),
            reorientation=False,
            held=held,
            head=head,
            filtered_centroid=None,
            fixation_error=None,
            image_size=(w, h),
            stage_ms=stage,
        )
