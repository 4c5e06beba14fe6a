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
the dominant one does. When the present disparity is void, the last valid one is used.
"""

from __future__ import annotations

import math

from .types import HeadState

HOME_TOLERANCE = math.radians(0.5)
"""A head within this angle (rad) of home on every axis is home (:func:`homing`)."""

__all__ = [
    "centroid_filter",
    "position_increment",
    "to_counts",
    "saccade_increment",
    "in_region",
    "vergence_velocity",
    "homing",
]


def centroid_filter(
    history: list[tuple[int, tuple[float, float]]],
    weights: tuple[float, float, float] = (0.6, 0.3, 0.1),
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
) -> float:
    """New non-dominant vergence velocity (rad/s) from the tracked target's disparity.

    The target lies at ``e_x + d`` on the non-dominant image; the correction is the eq. 13
    increment of the angle between where it lies and where the dominant camera sees it.
    With no disparity known, the camera moves with the dominant one.
    """
    if disparity is None:
        return dom_velocity
    inc = math.atan((e_x + disparity) / f_u) - math.atan(e_x / f_u)
    return dom_velocity + saccade_increment(inc, q, dt)


def homing(
    head: HeadState, home: HeadState, search_s: float, after_s: float, tolerance: float
) -> tuple[float, float, float] | None:
    """The position increments (tilt, dominant, non-dominant vergence; rad) that take the head
    back to ``home``, or None if it should stay.

    Decision beyond the paper (``home_after``, 0 in ``preset paper``): in static search the
    paper's head waits where it lost its last target (section 2.6). On a real scene that can
    be a wall or the head's limit, where nothing will ever move. After ``after_s`` seconds of
    static search (``search_s``) the head makes one ballistic motion back to where it started,
    unless it is already within ``tolerance`` rad of it on every axis
    (:data:`HOME_TOLERANCE`).
    """
    if after_s <= 0.0 or search_s < after_s:
        return None
    inc = (
        home.tilt - head.tilt,
        home.verg_dom - head.verg_dom,
        home.verg_nondom - head.verg_nondom,
    )
    if max(abs(v) for v in inc) <= tolerance:
        return None
    return inc
