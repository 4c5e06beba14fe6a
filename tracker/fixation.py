"""Binocular fixation and head control (section 2.6, eqs. 12-14).

Decision on the saccade (eq. 13). Read literally, a saccade adds ``inc_pos / (q dt)`` to the
present angular velocity. With the error measured every frame that loop is a double
integrator: per frame ``e' = e + w - u``, ``u' = u + e / q`` has eigenvalues ``1 +/- i/sqrt(q)``
of modulus ``sqrt(1 + 1/q) > 1``, an oscillation that grows. The paper's own words fix it:
saccades correct "a velocity mismatch between the camera and the object projection". With
``saccade_slip_compensation`` (default) the new velocity is the target's angular velocity
(its image velocity with the head's rotation removed, over f_u) plus the eq. 13 increment,
which closes the position error in q frames, and smooth pursuit keeps the camera at the
target's angular velocity (zero slip) rather than at whatever velocity the last saccade left,
which would carry that saccade's error-closing part on and overshoot. The target's angular
velocity is taken from the displacement of its grey pattern at the SSD/SSP minimum
(:func:`tracker.correspondence.match_offset`), because the centroid's frame-to-frame
fluctuation (several pixels) swamps the motion at 25 frames/s. Without the option, the
literal form is used: a saccade adds the increment to the present velocity and pursuit keeps
the present velocity.

The non-dominant camera does not pursue: every frame its velocity is the dominant camera's
new velocity plus the eq. 13 increment of the disparity error, so that it fixates the point
the dominant one does. When the present disparity is void, the last valid one is used: the
paper takes it as is, "in spite of changing vergence angles" (section 2.6,
``stale_disparity = "paper"``). At 25 frames/s that re-applies one measured correction every
frame, and the camera turns on until a valid disparity comes, or to its limit (measured:
scenario B, a 58 px mismatch followed by 1.5 s of void disparities took the non-dominant
vergence from 15 to -45 degrees). By default (``"compensated"``) the increment of the last
valid disparity is reduced by the relative vergence (non-dominant less dominant) turned since
it was measured: the correction is made once (each frame 1/q of what is left), and the camera
then moves with the dominant one.

While the tracked target is held unseen (no partner, or no moving pixel at all) the paper's
head keeps its last velocity command (``held_pursuit`` off, ``preset paper``). After a
saccade that command holds an increment meant for q frames, and kept for more it overshoots
on every axis: a flat grey target (scenario A's object replaced by a 0.7 m square with a
thin border, 25 frames/s; the square was, by a slip, translucent: its alpha was its grey)
registered one wrong disparity (-10.7 px against 0.7) on a 1-px remnant, and the 14 held
frames after it turned the non-dominant camera from -2.3 to -16.1 degrees of relative
vergence; in scenario B the dominant camera went 25 px off a still object. By default the
held target is pursued at its own angular velocity (its grey pattern's, :func:`held_pursuit`),
both cameras alike, no increment: the translucent square's relative vergence stayed within
-5.4..0 degrees and its centroid lay on the object in 95 tracked frames instead of 8. On the
opaque square the hold makes no difference to the vergence (-16.2 degrees with either
hold, from two wrong matches); the disparity gate does (:func:`tracker.identity.depth_jumped`:
above -5.6 degrees with either). Scenarios (25 frames/s, 60 s, seeds 1 and 2) truth lock-on
dominant: A 97.1, 97.6 -> 98.1, 98.9 %; B 97.3, 94.4 -> 98.6, 97.3 %; C and D unchanged;
``vtest.avi`` 0-399 unchanged; B with a 20-ms encoder delay 93.2 -> 92.3 %.

Vergence bounds (``vergence_bounds``: ``max_convergence`` 30 degrees, ``max_divergence`` 2;
off in ``preset paper``). The paper bounds nothing but the motors. In scenario B (seed 9,
``identity``, 41.48 s) a new target at the image border carried one false disparity (+84 px;
the truth -13): its ballistic motion turned the non-dominant camera 21 degrees out, to +16.9
degrees of relative vergence (non-dominant less dominant; a converging head has it
negative), where the target's true disparity (-98 px) lies beyond the search, and two more
false matches took it to +66 degrees: the non-dominant camera was off the target for 18 s
(lock-on 68.4 %). No real target lies beyond infinity (relative vergence above 0, plus a
margin for the calibration), nor nearer than the nearest fixation (30 degrees: 0.43 m at the
simulator's 0.25 m baseline). A ballistic motion's non-dominant increment is cut at the
bounds (:func:`bounded_vergence_increment`); a velocity that would cross one in a frame, or
any while outside, becomes the one closing the distance to the bound in q frames
(:func:`bounded_vergence_velocity`); the registration voids a disparity whose fixation lies
beyond them (:func:`tracker.registration.within_vergence_bounds`). Seed 9 then keeps 99.9 %
non-dominant lock-on. Over seeds 1-12 (``otelo run --scenario X --duration 60 --seeds
1-12``) nothing else changes but the non-dominant lock-on: defaults A 97.2 -> 97.4 %, D 88.3
-> 88.5 %; ``identity`` B 96.4 -> 99.0 %, C 90.1 -> 90.3 %; ``vtest.avi`` 0-399 unchanged.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .dynamic_list import DynamicList, Entry, relative_vergence
from .geometry import fixation_vergence, vergence_bounds_of
from .params import Params
from .types import FrameResult, HeadCommand, HeadState, Motion


@dataclass(frozen=True)
class Fixation:
    """What the fixation stage decided for one frame (section 2.6).

    ``motion`` is the head's motion in force, ``command`` what the head is sent,
    ``reorientation`` whether attention moved to a new target (a ballistic motion),
    ``filtered_centroid`` eq. 14's centroid of the target fixated (or selected) and
    ``fixation_error`` its offset from the image centre (px); both None without a target.
    ``tracked_id`` is the target tracked from now on, ``pursuit`` the motion in force while a
    tracked target is held without a partner (after a ballistic motion, smooth pursuit).
    """

    motion: Motion
    command: HeadCommand
    reorientation: bool
    filtered_centroid: tuple[float, float] | None
    fixation_error: tuple[float, float] | None
    tracked_id: int | None = None
    pursuit: Motion = "static_search"


HOME_TOLERANCE = math.radians(0.5)
"""A head within this angle (rad) of home on every axis is home (:func:`homing`)."""

HOME = HeadState()
"""Home: the centre, every axis at zero (tilt level, both optical axes straight ahead).
The operator's Home command (:meth:`tracker.Tracker.go_home`) and ``home_after`` go there."""

__all__ = [
    "HOME",
    "home_increments",
    "homed",
    "Fixation",
    "decide",
    "command_counts",
    "centroid_filter",
    "position_increment",
    "to_counts",
    "saccade_increment",
    "in_region",
    "vergence_velocity",
    "bounded_vergence_increment",
    "bounded_vergence_velocity",
    "homing",
    "held_pursuit",
]


def centroid_filter(
    history: list[tuple[int, tuple[float, float]]],
    weights: tuple[float, float, float],
) -> tuple[float, float]:
    """Filtered centroid of eq. 14 from the last occurrences ``(frame, (x, y))``, oldest first.

    ``cg_f(k) = 0.6 cg(k) + 0.3 cg(k-1) + 0.1 cg(k-2)`` when the last three occurrences are
    consecutive frames; otherwise the raw (latest) centroid.
    """
    if not history:
        raise ValueError("history must hold at least one occurrence")
    if len(history) < 3:
        return history[-1][1]
    (k2, c2), (k1, c1), (k0, c0) = history[-3:]
    if not (k0 - k1 == 1 and k1 - k2 == 1):
        return c0
    w0, w1, w2 = weights
    return (w0 * c0[0] + w1 * c1[0] + w2 * c2[0], w0 * c0[1] + w1 * c1[1] + w2 * c2[1])


def position_increment(e_x: float, e_y: float, f_u: float) -> tuple[float, float]:
    """Angular increments ``(gamma, theta)`` in radians that centre the error (eq. 12).

    ``gamma = atan(e_x / f_u)`` (vergence), ``theta = atan(e_y / f_u)`` (tilt).
    """
    return math.atan(e_x / f_u), math.atan(e_y / f_u)


def to_counts(angle: float, counts_per_deg: float) -> int:
    """An angle (rad) or angular velocity (rad/s) in encoder counts (or counts/s), eq. 12."""
    return round(math.degrees(angle) * counts_per_deg)


def saccade_increment(inc_pos: float, q: float, dt: float) -> float:
    """Velocity increment of eq. 13: ``inc_vel = inc_pos / (q dt)``."""
    if q <= 0 or dt <= 0:
        raise ValueError(f"q and dt must be positive; got q={q}, dt={dt}")
    return inc_pos / (q * dt)


def in_region(e_x: float, e_y: float, side: float) -> bool:
    """Whether an error (px) lies inside the square region of ``side`` about the centre."""
    h = side / 2.0
    return abs(e_x) <= h and abs(e_y) <= h


def vergence_velocity(
    dom_velocity: float,
    e_x: float,
    disparity: float | None,
    f_u: float,
    q: float,
    dt: float,
    turned: float = 0.0,
) -> float:
    """New non-dominant vergence velocity (rad/s) from the tracked target's disparity.

    The target lies at ``e_x + d`` on the non-dominant image; the correction is the eq. 13
    increment of the angle between where it lies and where the dominant camera sees it,
    less ``turned``, the relative vergence turned since a stale disparity was measured
    (module docstring). With no disparity known, the camera moves with the dominant one.
    """
    if disparity is None:
        return dom_velocity
    inc = fixation_vergence(0.0, e_x, disparity, f_u) - turned
    return dom_velocity + saccade_increment(inc, q, dt)


def bounded_vergence_increment(
    gamma: float, gamma_nd: float, head: HeadState, params: Params
) -> float:
    """The non-dominant increment of a ballistic motion (rad), cut so that the relative
    vergence it leaves lies within ``max_convergence`` / ``max_divergence`` (module
    docstring); ``gamma`` is the dominant camera's increment."""
    lo, hi = vergence_bounds_of(params)
    rel = relative_vergence(head)
    after = min(max(rel + gamma_nd - gamma, lo), hi)
    return gamma + after - rel


def bounded_vergence_velocity(
    v_dom: float, v_nd: float, head: HeadState, dt: float, params: Params
) -> float:
    """The non-dominant velocity (rad/s) that keeps the relative vergence within
    ``max_convergence`` / ``max_divergence`` (module docstring): ``v_nd`` unless a frame of
    it would cross a bound, else (and from outside the bounds) the velocity that closes the
    distance to the nearer bound in q frames, as a saccade closes an error (eq. 13); reaching
    it in one frame overshot by 1.8 degrees, the head's readings lagging a frame behind.
    ``v_dom`` is the dominant camera's new velocity."""
    lo, hi = vergence_bounds_of(params)
    rel = relative_vergence(head)
    after = rel + (v_nd - v_dom) * dt
    if lo <= rel <= hi and lo <= after <= hi:
        return v_nd
    bound = hi if after > hi or rel > hi else lo
    return v_dom + saccade_increment(bound - rel, params.q, dt)


def stale_turn(entry: Entry, head: HeadState, params: Params) -> float:
    """The relative vergence (rad) turned since ``entry``'s last valid disparity, when its
    present one is void and ``stale_disparity`` is compensated; else 0 (module docstring)."""
    then = entry.last_disparity_vergence
    if entry.disparity is not None or params.stale_disparity != "compensated" or then is None:
        return 0.0
    return relative_vergence(head) - then


def homing(
    head: HeadState, home: HeadState, search_s: float, after_s: float, tolerance: float
) -> tuple[float, float, float] | None:
    """The position increments (tilt, dominant, non-dominant vergence; rad) that take the head
    back to ``home``, or None if it should stay.

    Decision beyond the paper (``home_after``, 0 in ``preset paper``): in static search the
    paper's head waits where it lost its last target (section 2.6). On a real scene that can
    be a wall or the head's limit, where nothing will ever move. After ``after_s`` seconds of
    static search (``search_s``) the head makes one ballistic motion back home (:data:`HOME`),
    unless it is already within ``tolerance`` rad of it on every axis
    (:data:`HOME_TOLERANCE`).
    """
    if after_s <= 0.0 or search_s < after_s:
        return None
    return home_increments(head, home, tolerance)


def home_increments(
    head: HeadState, home: HeadState, tolerance: float
) -> tuple[float, float, float] | None:
    """The position increments (tilt, dominant, non-dominant vergence; rad) from ``head`` to
    ``home``; None if every axis is within ``tolerance`` rad of it already."""
    inc = (
        home.tilt - head.tilt,
        home.verg_dom - head.verg_dom,
        home.verg_nondom - head.verg_nondom,
    )
    if max(abs(v) for v in inc) <= tolerance:
        return None
    return inc


def homed(res: FrameResult, inc: tuple[float, float, float] | None, params: Params) -> FrameResult:
    """``res`` as the frame that sends the head home: no targets, nothing tracked, one
    ballistic position move by the increments ``inc`` (:func:`home_increments`), or, with
    ``inc`` None (home already), a stop and static search there."""
    if inc is None:
        cmd, motion = HeadCommand("stop"), "static_search"
    else:
        cmd, motion = HeadCommand("position", *inc, command_counts(*inc, params)), "ballistic"
    return dataclasses.replace(res, motion=motion, command=cmd, targets=(), tracked_id=None)


def command_counts(tilt: float, vd: float, vn: float, params: Params) -> tuple[int, int, int]:
    """The three axes' angles (or velocities) in encoder counts (eq. 12)."""
    return (
        to_counts(tilt, params.counts_per_deg_tilt),
        to_counts(vd, params.counts_per_deg_verg),
        to_counts(vn, params.counts_per_deg_verg),
    )


def decide(
    state: DynamicList,
    selected: int | None,
    trackable: bool,
    head: HeadState,
    centre: tuple[float, float],
    dt: float,
    last_motion: Motion,
    force_stop: bool,
    params: Params,
) -> Fixation:
    """The motion in force and the head command for one frame (section 2.6).

    A newly selected target that reached its occurrences gets a ballistic motion (eq. 12);
    the tracked target, a smooth pursuit inside the region of fixation or else a saccade
    (eq. 13), with the non-dominant camera verging on the disparity; while the tracked target
    is held without a partner the head pursues it at its velocity (``held_pursuit``,
    :func:`held_pursuit`) or, in ``preset paper``, keeps its motion (``last_motion``); with
    nothing tracked, static search. ``state`` is read, not changed: the caller applies
    :attr:`Fixation.tracked_id` and :attr:`Fixation.pursuit`.
    """
    tracked = None if force_stop else state.tracked_id
    if trackable and selected is not None and selected != tracked:
        entry = state.find(selected)
        assert entry is not None
        return _ballistic(entry, head, centre, params)
    entry = state.find(tracked)
    if entry is not None and entry.missed > 0:
        if params.held_pursuit:
            return held_pursuit(entry, params)
        return Fixation(last_motion, HeadCommand("hold"), False, None, None, tracked, last_motion)
    if entry is None:
        return _static_search(head, state.find(selected), force_stop, centre, params)
    return _pursue(entry, head, centre, dt, params)


def held_pursuit(entry: Entry, params: Params) -> Fixation:
    """The tracked target held without a partner (``held_pursuit``): a smooth pursuit at its
    angular velocity (its grey pattern's, head rotation removed, over f_u), both cameras
    alike, with no position increment (its position is not measured this frame). It takes
    the pattern's velocity whatever ``saccade_slip_compensation``: without it a pursuit keeps
    the head's present velocity, which after a saccade is the overshoot this removes."""
    vx, vy = entry.slip_velocity()
    v_dom, v_tilt = vx / params.f_u, vy / params.f_u
    counts = command_counts(v_tilt, v_dom, v_dom, params)
    cmd = HeadCommand("velocity", v_tilt, v_dom, v_dom, counts)
    return Fixation("smooth_pursuit", cmd, False, None, None, entry.id, "smooth_pursuit")


def _filtered(entry: Entry, centre: tuple[float, float], params: Params):
    """Eq. 14's filtered centroid of ``entry`` and its error from the image centre."""
    p = params
    cf = centroid_filter(entry.history, (p.filter_w0, p.filter_w1, p.filter_w2))
    return cf, (cf[0] - centre[0], cf[1] - centre[1])


def _ballistic(
    entry: Entry, head: HeadState, centre: tuple[float, float], params: Params
) -> Fixation:
    """A ballistic motion that centres a newly selected target (eq. 12)."""
    cf, (ex, ey) = _filtered(entry, centre, params)
    gamma, theta = position_increment(ex, ey, params.f_u)
    d = entry.disparity if entry.disparity is not None else entry.last_disparity
    gamma_nd = gamma
    if d is not None:
        gamma_nd = position_increment(ex + d, ey, params.f_u)[0] - stale_turn(entry, head, params)
    gamma_nd = bounded_vergence_increment(gamma, gamma_nd, head, params)
    counts = command_counts(theta, gamma, gamma_nd, params)
    cmd = HeadCommand("position", theta, gamma, gamma_nd, counts)
    return Fixation("ballistic", cmd, True, cf, (ex, ey), entry.id, "smooth_pursuit")


def _static_search(
    head: HeadState,
    selected: Entry | None,
    force_stop: bool,
    centre: tuple[float, float],
    params: Params,
) -> Fixation:
    """Nothing tracked: the head stops (or stays); the selection's error is reported."""
    moving = force_stop or any(
        v != 0.0 for v in (head.tilt_vel, head.verg_dom_vel, head.verg_nondom_vel)
    )
    cmd = HeadCommand("stop") if moving else HeadCommand("hold")
    if selected is None:
        return Fixation("static_search", cmd, False, None, None, None, "static_search")
    cf, err = _filtered(selected, centre, params)
    return Fixation("static_search", cmd, False, cf, err, None, "static_search")


def _pursue(
    entry: Entry, head: HeadState, centre: tuple[float, float], dt: float, params: Params
) -> Fixation:
    """Smooth pursuit inside the region of fixation, else a saccade (eq. 13); the
    non-dominant camera verges on the disparity (module docstring)."""
    p = params
    cf, (ex, ey) = _filtered(entry, centre, p)
    if p.saccade_slip_compensation:
        # the target's angular velocity: its grey pattern's, head rotation removed
        vel = entry.slip_velocity()
        base_dom, base_tilt = vel[0] / p.f_u, vel[1] / p.f_u
    else:
        base_dom, base_tilt = head.verg_dom_vel, head.tilt_vel
    motion: Motion
    if in_region(ex, ey, p.fixation_region):
        motion = "smooth_pursuit"
        v_tilt, v_dom = base_tilt, base_dom
    else:
        motion = "saccade"
        gamma, theta = position_increment(ex, ey, p.f_u)
        v_dom = base_dom + saccade_increment(gamma, p.q, dt)
        v_tilt = base_tilt + saccade_increment(theta, p.q, dt)
    d = entry.disparity if entry.disparity is not None else entry.last_disparity
    v_nd = vergence_velocity(v_dom, ex, d, p.f_u, p.q, dt, stale_turn(entry, head, p))
    v_nd = bounded_vergence_velocity(v_dom, v_nd, head, dt, p)
    cmd = HeadCommand("velocity", v_tilt, v_dom, v_nd, command_counts(v_tilt, v_dom, v_nd, p))
    return Fixation(motion, cmd, False, cf, (ex, ey), entry.id, motion)
