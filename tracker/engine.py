"""The tracker: composes the paper's stages, one call per stereo pair (figure 1).

``Tracker.step(dominant, nondominant, head=..., t=...)`` is the whole per-frame contract:

1. ballistic motion under way -> the frame is dropped; the first frame after it becomes the
   reference image for differencing (section 2.6);

Stage times (``FrameResult.stage_ms``, the rows of the paper's Table 1): ``static_search`` =
stabilisation and motion detection (the search for motion), ``segmentation`` = foveation,
classes and superclasses, ``velocity`` = correspondence, ``registration``, ``attention``
(dynamic list, eq. 11, selection), ``fixation`` (head command).
2. moving pixels of the dominant image, stabilised by the encoders (section 2.1, eq. 1);
3. foveation, classes, superclasses = targets (sections 2.2.1-2.2.3, eqs. 2-3);
4. correspondence with the dynamic list and velocities (section 2.3, eqs. 4-5, 16);
5. registration on the non-dominant image (section 2.4, eqs. 6-10);
6. attention function, dynamic list, selection (section 2.5, eq. 11);
7. fixation: ballistic motion, saccade or smooth pursuit, vergence correction (section 2.6,
   eqs. 12-14).

All state lives in the tracker's :class:`~tracker.attention.DynamicList` and the previous
image; the output is a pure function of the inputs (only ``stage_ms`` measures the machine).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque

import cv2
import numpy as np

from .attention import DynamicList, Entry, attention_terms, interest, pieces_of, select
from .classes import classes
from .correspondence import correspond as greedy_correspond
from .correspondence import (
    extract_window,
    hessian_uncertainty,
    match_offset,
    overlap_partner,
    pad_for_patterns,
    predicted_rect,
    ssd_hessian,
    ssd_ssp_surface,
    stabilised_velocity,
)
from .egomotion import refine_homography
from .fixation import (
    HOME_TOLERANCE,
    centroid_filter,
    homing,
    in_region,
    position_increment,
    saccade_increment,
    to_counts,
    vergence_velocity,
)
from .fovea import foveate
from .geometry import image_centre, stabilising_homography
from .motion import moving_pixels
from .objects import group_objects
from .params import Params
from .registration import pyramid, register_point
from .superclasses import superclasses
from .types import STAGES, FrameResult, HeadCommand, HeadState, Target

__all__ = ["Tracker"]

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
    frames) instead of being replaced, so that slow motion accumulates; when the
    tracked target is lost while other motion is present the head is stopped (static search);
    a top-down :meth:`attend` request overrides eq. 11 until released or the target is lost.

    Beyond the paper, for real images (each a field, off in ``preset paper``): the encoder
    homography is refined by image registration (:mod:`tracker.egomotion`); the difference
    tolerates a sub-pixel residue (:mod:`tracker.motion`); its reference I_{t-1} is the newest
    frame at least ``difference_span`` seconds old (at 25 fps two frames back, so that what a
    slow object moves in one frame, which the tolerance would absorb, doubles; at 10 fps the
    previous frame); touching superclasses are one object (:mod:`tracker.objects`); and a
    piece of the tracked target may not take the head from it
    (:func:`tracker.attention.pieces_of`).
    """

    def __init__(self, params: Params | None = None) -> None:
        self.params = params if params is not None else Params()
        self.reset()

    # --- control --------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget everything: static search, no reference image."""
        self.state = DynamicList()
        self._frame = -1
        self._prev: np.ndarray | None = None
        self._prev_head: HeadState | None = None
        self._prev_t: float | None = None
        self._refs: deque[tuple[np.ndarray, HeadState, float]] = deque(maxlen=16)
        self._await_ballistic = False
        self._intervals: deque[float] = deque(maxlen=10)
        self._last_t: float | None = None
        self._motion = "static_search"
        self._attend: int | None = None
        self._force_stop = False
        self._cmd_vel: tuple[float, float, float] | None = None
        self._home: HeadState | None = None  # where the head started (``home_after``)
        self._search_since: float | None = None

    def attend(self, target_id: int | None) -> None:
        """Top-down attention: track ``target_id`` regardless of eq. 11 (None releases)."""
        self._attend = target_id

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
        if self._home is None:
            self._home = head if head is not None else HeadState()
        res = self._go_home_if_idle(self._step(dominant, nondominant, head=head, t=t))
        cmd = res.command
        if cmd.kind == "velocity":
            self._cmd_vel = (cmd.tilt, cmd.verg_dom, cmd.verg_nondom)
        elif cmd.kind in ("stop", "position"):
            self._cmd_vel = (0.0, 0.0, 0.0)
        return res

    def _continue_tracked(self, prev_entries, partner, m, seg, head, t, w, h) -> None:
        """Give the tracked target, if eq. 5 left it without a partner, the free segment over
        its predicted box (:func:`tracker.correspondence.overlap_partner`)."""
        tracked = self.state.tracked_id
        a = next((i for i, e in enumerate(prev_entries) if e.id == tracked), None)
        if a is None or any(pa == a for pa, _ in partner.values()):
            return
        old = prev_entries[a]
        hom = None
        if old.head.tilt != head.tilt or old.head.verg_dom != head.verg_dom:
            hom = stabilising_homography(
                old.head.tilt, old.head.verg_dom, head.tilt, head.verg_dom, self.params.f_u, w, h
            )
        pred = predicted_rect(old.rect, hom, old.slip_velocity(), t - old.t)
        b = overlap_partner(pred, [tuple(map(float, r)) for r in seg.rect], list(range(len(seg))))
        if b is not None:
            partner[b] = (a, float(m[a, b]))

    def _go_home_if_idle(self, res: FrameResult) -> FrameResult:
        """After ``home_after`` s of static search, one ballistic motion home (:func:`homing`)."""
        if res.motion != "static_search":
            self._search_since = None
            return res
        if self._search_since is None:
            self._search_since = res.t
        assert self._home is not None
        p = self.params
        inc = homing(res.head, self._home, res.t - self._search_since, p.home_after, HOME_TOLERANCE)
        if inc is None:
            return res
        self.state.clear()
        self._await_ballistic = True
        self._search_since = None
        tilt, vd, vn = inc
        cmd = HeadCommand("position", tilt, vd, vn, self._counts(tilt, vd, vn))
        return dataclasses.replace(
            res, motion="ballistic", command=cmd, targets=(), tracked_id=None
        )

    def _step(self, dominant, nondominant, *, head, t) -> FrameResult:
        """:meth:`step` without the bookkeeping of the last commanded velocity."""
        p = self.params
        head = head if head is not None else HeadState()
        if p.encoder_latency > 0.0:
            head = _extrapolate(head, p.encoder_latency, self._cmd_vel)
        _check_images(dominant, nondominant)
        if not math.isfinite(t) or (self._last_t is not None and t <= self._last_t):
            raise ValueError(f"t must increase between steps; got {t} after {self._last_t}")
        self._frame += 1
        k = self._frame
        if self._last_t is not None:
            self._intervals.append(t - self._last_t)
        self._last_t = t
        h, w = dominant.shape
        stage = {s: 0.0 for s in STAGES}
        t0 = time.perf_counter()

        force_stop = self._force_stop
        self._force_stop = False
        # 1. ballistic motion under way: drop; the first frame after it is the reference only
        if head.ballistic:
            self._await_ballistic = True
            return self._bare(k, t, head, w, h, "ballistic", stage)
        if self._await_ballistic or self._prev is None or self._prev.shape != dominant.shape:
            motion = "ballistic" if self._await_ballistic else self._motion
            self._await_ballistic = False
            self._set_reference(dominant, head, t, restart=True)
            cmd = HeadCommand("stop") if force_stop else HeadCommand("hold")
            return self._bare(k, t, head, w, h, motion, stage, cmd)

        # 2-3. moving pixels, foveation, classes, superclasses
        hom = None
        prev_head = self._prev_head
        if prev_head is not None and (
            prev_head.tilt != head.tilt or prev_head.verg_dom != head.verg_dom
        ):
            hom = stabilising_homography(
                prev_head.tilt, prev_head.verg_dom, head.tilt, head.verg_dom, p.f_u, w, h
            )
        if p.stabilisation == "registered" and (hom is not None or self._head_moving(head)):
            hom = refine_homography(
                dominant,
                self._prev,
                hom,
                fovea_fraction=p.fovea_fraction,
                max_shift=p.max_registration_shift,
            ).homography
        motion_img = moving_pixels(
            dominant,
            self._prev,
            hom,
            opening_size=p.opening_size,
            motion_threshold=p.motion_threshold,
            gradient_threshold=p.gradient_threshold,
            shift_tolerance=p.shift_tolerance,
            edge_tolerance=p.edge_tolerance,
        )
        t1 = time.perf_counter()
        elements = foveate(
            motion_img,
            fovea_fraction=p.fovea_fraction,
            block=p.periphery_block,
            fraction=p.periphery_fraction,
        )
        cls = classes(elements, p.l_d)
        seg = superclasses(cls, p.l_d, factor=p.superclass_factor, ratio=p.density_ratio)
        seg = group_objects(seg, p.object_gap)
        t2 = time.perf_counter()
        stage["static_search"] = (t1 - t0) * 1e3
        stage["segmentation"] = (t2 - t1) * 1e3
        n = len(seg)
        st = self.state
        if n == 0:
            # Keep the older reference so that minute motion accumulates into a detectable
            # displacement (the paper's consecutive images were 1.25 s apart).
            self._ref_age += 1
            if self._ref_age > p.hold_frames:
                self._set_reference(dominant, head, t)
            return self._no_motion(k, t, head, w, h, stage, t2, force_stop)
        self._set_reference(dominant, head, t)

        # 4. correspondence along the sequence (eqs. 4-5) and velocity
        padded = pad_for_patterns(dominant, p.search_size)
        pad = p.search_size // 2 + 1
        cents = [(float(seg.centroid[i, 0]), float(seg.centroid[i, 1])) for i in range(n)]
        r2 = [extract_window(padded, c, p.pattern_size, pad) for c in cents]
        searches = [extract_window(padded, c, p.search_size, pad).copy() for c in cents]
        prev_entries = st.entries
        m = np.full((len(prev_entries), n), np.inf)
        surfaces: dict[tuple[int, int], np.ndarray] = {}
        for a, e in enumerate(prev_entries):
            for b in range(n):
                surf = ssd_ssp_surface(r2[b], e.search)
                surfaces[(a, b)] = surf
                m[a, b] = float(surf.min())
        matches = greedy_correspond(m, p.l_ac)
        partner: dict[int, tuple[int, float]] = {b: (a, v) for a, b, v in matches}
        if p.overlap_continuation:
            self._continue_tracked(prev_entries, partner, m, seg, head, t, w, h)
        t3 = time.perf_counter()
        stage["velocity"] = (t3 - t2) * 1e3

        # 5. registration (eqs. 6-10)
        if p.nondom_vergence == "digital" and head.verg_nondom != head.verg_dom:
            nondominant = _digital_vergence(nondominant, head, p.f_u)
        pyr_d, pyr_n = pyramid(dominant), pyramid(nondominant)
        disp = [
            register_point(
                pyr_d,
                pyr_n,
                c[0],
                c[1],
                l_disp=p.l_disp,
                min_pattern_std=p.min_pattern_std,
                band_rows=p.band_rows,
                max_candidates=p.max_candidates,
            )
            for c in cents
        ]
        t4 = time.perf_counter()
        stage["registration"] = (t4 - t3) * 1e3

        # 6. dynamic list and attention (eq. 11)
        entries: list[Entry] = []
        for b in range(n):
            rect = tuple(int(v) for v in seg.rect[b])
            d = disp[b]
            if b in partner:
                a, v = partner[b]
                old = prev_entries[a]
                h_old = None
                if old.head.tilt != head.tilt or old.head.verg_dom != head.verg_dom:
                    h_old = stabilising_homography(
                        old.head.tilt, old.head.verg_dom, head.tilt, head.verg_dom, p.f_u, w, h
                    )
                vel = stabilised_velocity(old.centroid, cents[b], h_old, t - old.t)
                surf = surfaces[(a, b)]
                iy, ix = np.unravel_index(int(np.argmin(surf)), surf.shape)
                unc = hessian_uncertainty(ssd_hessian(surf, (int(ix), int(iy))))
                off = match_offset(surf)
                was = (_rnd(old.centroid[0]) + off[0], _rnd(old.centroid[1]) + off[1])
                pvel = stabilised_velocity(
                    was, (_rnd(cents[b][0]), _rnd(cents[b][1])), h_old, t - old.t
                )
                history = [*old.history[-2:], (k, cents[b])]
                e = Entry(
                    id=old.id,
                    centroid=cents[b],
                    npix=int(seg.npix[b]),
                    density=float(seg.density[b]),
                    rect=rect,
                    velocity=vel,
                    disparity=None if d is None else d[0],
                    disparity_v=None if d is None else d[1],
                    occurrences=old.occurrences + 1,
                    birth_frame=old.birth_frame,
                    birth_t=old.birth_t,
                    frame=k,
                    t=t,
                    head=head,
                    search=searches[b],
                    history=history,
                    last_disparity=d[0] if d is not None else old.last_disparity,
                    ssd=v,
                    uncertainty=unc,
                    pattern_velocity=pvel,
                    pattern_history=[*old.pattern_history[-2:], pvel],
                )
            else:
                e = Entry(
                    id=st.new_id(),
                    centroid=cents[b],
                    npix=int(seg.npix[b]),
                    density=float(seg.density[b]),
                    rect=rect,
                    velocity=(0.0, 0.0),
                    disparity=None if d is None else d[0],
                    disparity_v=None if d is None else d[1],
                    occurrences=1,
                    birth_frame=k,
                    birth_t=t,
                    frame=k,
                    t=t,
                    head=head,
                    search=searches[b],
                    history=[(k, cents[b])],
                    last_disparity=None if d is None else d[0],
                )
            entries.append(e)
        targets = self._targets(entries, k, t, w, h)
        for e, tg in zip(entries, targets, strict=True):
            e.interest = tg.interest
        matched_ids = {e.id for e in entries}
        held = None
        if st.tracked_id is not None and st.tracked_id not in matched_ids:
            old = st.find(st.tracked_id)
            if old is not None and old.missed < p.hold_frames:
                old.missed += 1
                held = old
        st.entries = entries + ([held] if held is not None else [])
        st.held = 0

        # selection (section 2.5), top-down override first
        ids = [e.id for e in st.entries]
        if self._attend is not None and self._attend not in ids:
            self._attend = None
        if self._attend is not None:
            selected, trackable = self._attend, True
        else:
            pool = self._candidates(st.entries)
            selected, trackable = select(
                [e.id for e in pool],
                [e.interest for e in pool],
                [e.occurrences for e in pool],
                p.min_occurrences,
            )
        if st.tracked_id is not None and st.tracked_id not in ids:
            st.tracked_id = None
        t5 = time.perf_counter()
        stage["attention"] = (t5 - t4) * 1e3

        # 7. fixation (eqs. 12-14)
        res = self._fixation(k, t, head, w, h, targets, selected, trackable, force_stop)
        t6 = time.perf_counter()
        stage["fixation"] = (t6 - t5) * 1e3
        of_target = seg.of_class[cls.member] if len(elements) else _EMPTY_I
        return FrameResult(
            frame=k,
            t=t,
            processed=True,
            motion=res[0],
            targets=tuple(targets),
            selected_id=selected,
            tracked_id=st.tracked_id,
            command=res[1],
            reorientation=res[2],
            held=False,
            head=head,
            filtered_centroid=res[3],
            fixation_error=res[4],
            image_size=(w, h),
            stage_ms=stage,
            moving_xy=np.column_stack([elements.x, elements.y]),
            moving_weight=elements.weight,
            moving_target=of_target.astype(np.int32),
        )

    # --- helpers --------------------------------------------------------------------------
    def _candidates(self, entries: list[Entry]) -> list[Entry]:
        """The entries attention may select: all, less the pieces of the tracked target
        (:func:`tracker.attention.pieces_of`) while it is present and ``fragment_rule``."""
        p = self.params
        tracked = self.state.find(self.state.tracked_id)
        if not p.fragment_rule or tracked is None:
            return entries
        others = [e for e in entries if e.id != tracked.id]
        piece = pieces_of(tracked.rect, [e.rect for e in others], p.fragment_gap)
        return [tracked] + [e for e, is_piece in zip(others, piece, strict=True) if not is_piece]

    def _head_moving(self, head: HeadState) -> bool:
        """Whether the head may have turned since the reference image although the encoders
        say not (a lagging reading): it reports a velocity, or one was commanded."""
        velocities = (head.tilt_vel, head.verg_dom_vel, *(self._cmd_vel or (0.0, 0.0, 0.0)))
        return any(v != 0.0 for v in velocities)

    def _set_reference(
        self, image: np.ndarray, head: HeadState, t: float, *, restart: bool = False
    ) -> None:
        """Push a frame on the references; the I_{t-1} of eq. 1 for the next frame is the
        newest one at least ``difference_span`` seconds older than it will be, i.e. older
        than ``span - dt`` now (``restart``: forget the older ones, after a ballistic motion
        or at the start)."""
        self._ref_age = 0
        if restart:
            self._refs.clear()
        self._refs.append((image.copy(), head, t))
        due = t - (self.params.difference_span - self._dt())
        chosen = self._refs[0]
        for ref in reversed(self._refs):
            if ref[2] <= due + 1e-9:
                chosen = ref
                break
        while self._refs[0] is not chosen:
            self._refs.popleft()
        self._prev, self._prev_head, self._prev_t = chosen

    def _dt(self) -> float:
        if not self._intervals:
            return 1.0 / 25.0
        return float(sum(self._intervals) / len(self._intervals))

    def _targets(self, entries: list[Entry], k: int, t: float, w: int, h: int) -> list[Target]:
        p = self.params
        speeds = [float(np.hypot(*e.velocity)) for e in entries]
        vmax = max(speeds, default=0.0)
        out = []
        for e, sp in zip(entries, speeds, strict=True):
            timer = e.timer(k, t, p.timer_unit)
            terms = attention_terms(
                e.npix,
                sp,
                e.density,
                timer,
                e.disparity,
                max_speed=vmax,
                width=w,
                height=h,
                params=p,
            )
            raw = {
                "npix": float(e.npix),
                "velocity": sp,
                "density": e.density,
                "timer": timer,
                "disparity": e.disparity,
            }
            out.append(
                Target(
                    id=e.id,
                    centroid=e.centroid,
                    npix=e.npix,
                    density=e.density,
                    bbox=e.rect,
                    velocity=e.velocity,
                    disparity=e.disparity,
                    disparity_v=e.disparity_v,
                    occurrences=e.occurrences,
                    timer=timer,
                    terms=terms,
                    raw=raw,
                    interest=interest(terms),
                    new=e.occurrences == 1,
                    ssd=e.ssd,
                    uncertainty=e.uncertainty,  # type: ignore[arg-type]
                    pattern_velocity=e.pattern_velocity,
                )
            )
        return out

    def _counts(self, tilt: float, vd: float, vn: float) -> tuple[int, int, int]:
        p = self.params
        return (
            to_counts(tilt, p.counts_per_deg_tilt),
            to_counts(vd, p.counts_per_deg_verg),
            to_counts(vn, p.counts_per_deg_verg),
        )

    def _fixation(self, k, t, head, w, h, targets, selected, trackable, force_stop):
        """Motion in force and head command (section 2.6). Returns a tuple for the result."""
        p = self.params
        st = self.state
        cx, cy = image_centre(w, h)
        dt = self._dt()
        if force_stop:
            st.tracked_id = None
        # ballistic motion to a newly selected target that reached its occurrences
        if trackable and selected is not None and selected != st.tracked_id:
            entry = st.find(selected)
            assert entry is not None
            cf = centroid_filter(entry.history, (p.filter_w0, p.filter_w1, p.filter_w2))
            ex, ey = cf[0] - cx, cf[1] - cy
            gamma, theta = position_increment(ex, ey, p.f_u)
            d = entry.disparity if entry.disparity is not None else entry.last_disparity
            gamma_nd = position_increment(ex + d, ey, p.f_u)[0] if d is not None else gamma
            st.tracked_id = selected
            self._await_ballistic = True
            self._motion = "smooth_pursuit"  # what follows the ballistic motion
            cmd = HeadCommand(
                "position", theta, gamma, gamma_nd, self._counts(theta, gamma, gamma_nd)
            )
            return "ballistic", cmd, True, cf, (ex, ey)
        entry = st.find(st.tracked_id)
        if entry is not None and entry.missed > 0:
            # tracked target held without a partner: the head continues its pursuit
            return self._motion, HeadCommand("hold"), False, None, None
        if entry is None:
            st.tracked_id = None
            self._motion = "static_search"
            moving = force_stop or any(
                v != 0.0 for v in (head.tilt_vel, head.verg_dom_vel, head.verg_nondom_vel)
            )
            cmd = HeadCommand("stop") if moving else HeadCommand("hold")
            cf = None
            sel = st.find(selected)
            if sel is not None:
                cf = centroid_filter(sel.history, (p.filter_w0, p.filter_w1, p.filter_w2))
            err = None if cf is None else (cf[0] - cx, cf[1] - cy)
            return "static_search", cmd, False, cf, err
        cf = centroid_filter(entry.history, (p.filter_w0, p.filter_w1, p.filter_w2))
        ex, ey = cf[0] - cx, cf[1] - cy
        if p.saccade_slip_compensation:
            # the target's angular velocity: its grey pattern's, head rotation removed
            vel = entry.slip_velocity()
            base_dom, base_tilt = vel[0] / p.f_u, vel[1] / p.f_u
        else:
            base_dom, base_tilt = head.verg_dom_vel, head.tilt_vel
        if in_region(ex, ey, p.fixation_region):
            motion = "smooth_pursuit"
            v_tilt, v_dom = base_tilt, base_dom
        else:
            motion = "saccade"
            gamma, theta = position_increment(ex, ey, p.f_u)
            v_dom = base_dom + saccade_increment(gamma, p.q, dt)
            v_tilt = base_tilt + saccade_increment(theta, p.q, dt)
        d = entry.disparity if entry.disparity is not None else entry.last_disparity
        v_nd = vergence_velocity(v_dom, ex, d, p.f_u, p.q, dt)
        self._motion = motion
        cmd = HeadCommand("velocity", v_tilt, v_dom, v_nd, self._counts(v_tilt, v_dom, v_nd))
        return motion, cmd, False, cf, (ex, ey)

    def _no_motion(self, k, t, head, w, h, stage, t_start, force_stop) -> FrameResult:
        """No moving pixel: hold the list up to ``hold_frames`` frames, then static search."""
        st = self.state
        st.held += 1
        if st.held > self.params.hold_frames or force_stop or not st.entries:
            was_tracking = st.tracked_id is not None or force_stop
            st.clear()
            self._motion = "static_search"
            moving = any(v != 0.0 for v in (head.tilt_vel, head.verg_dom_vel, head.verg_nondom_vel))
            cmd = HeadCommand("stop") if (was_tracking or moving) else HeadCommand("hold")
            return self._bare(k, t, head, w, h, "static_search", stage, cmd, processed=True)
        motion = self._motion if st.tracked_id is not None else "static_search"
        stage["attention"] = (time.perf_counter() - t_start) * 1e3
        return FrameResult(
            frame=k,
            t=t,
            processed=True,
            motion=motion,
            targets=(),
            selected_id=None,
            tracked_id=st.tracked_id,
            command=HeadCommand("hold"),
            reorientation=False,
            held=True,
            head=head,
            filtered_centroid=None,
            fixation_error=None,
            image_size=(w, h),
            stage_ms=stage,
        )

    def _bare(
        self, k, t, head, w, h, motion, stage, cmd=None, processed: bool = False
    ) -> FrameResult:
        """A result with no targets: dropped, reference or static-search frame."""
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
            held=False,
            head=head,
            filtered_centroid=None,
            fixation_error=None,
            image_size=(w, h),
            stage_ms=stage,
        )


def _digital_vergence(image: np.ndarray, head: HeadState, f_u: float) -> np.ndarray:
    """The non-dominant image as a camera verged at ``verg_nondom`` would see it.

    With a digital non-dominant vergence (a pan-tilt unit carrying both cameras on one pan
    axis, the dominant vergence) the camera physically points along ``verg_dom``; the
    vergence the tracker controls is applied as the rotation homography of the difference,
    so that registration and the vergence loop work as with a motor (section 2.4, 2.6).
    """
    h, w = image.shape
    hom = stabilising_homography(head.tilt, head.verg_dom, head.tilt, head.verg_nondom, f_u, w, h)
    return cv2.warpPerspective(
        image, hom, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )


def _extrapolate(
    head: HeadState, lag: float, commanded: tuple[float, float, float] | None
) -> HeadState:
    """Encoder angles carried forward over a known reading lag (section 2.1 names "delays
    between image acquisition and encoder reading" among the causes of bad stabilisation).

    The velocity used is the last one commanded (the head reaches it within milliseconds,
    while a lagging reading still reports the old one), else the reading's own.
    """
    vt, vd, vn = commanded or (head.tilt_vel, head.verg_dom_vel, head.verg_nondom_vel)
    return HeadState(
        tilt=head.tilt + vt * lag,
        verg_dom=head.verg_dom + vd * lag,
        verg_nondom=head.verg_nondom + vn * lag,
        tilt_vel=head.tilt_vel,
        verg_dom_vel=head.verg_dom_vel,
        verg_nondom_vel=head.verg_nondom_vel,
        ballistic=head.ballistic,
    )


def _rnd(v: float) -> float:
    return float(np.floor(v + 0.5))


def _check_images(dominant: np.ndarray, nondominant: np.ndarray) -> None:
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
