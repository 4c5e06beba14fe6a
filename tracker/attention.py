"""Attentional management: the attention function and selection (section 2.5, eq. 11).

The dynamic list itself (its entries, their identities and how they are carried from frame to
frame) is :mod:`tracker.dynamic_list`.
"""

from __future__ import annotations

import numpy as np

from .dynamic_list import DynamicList, Entry
from .params import Params
from .types import Target

__all__ = [
    "TERMS",
    "FIGURE_11",
    "TIMER_AXIS",
    "raw_axis",
    "pieces_of",
    "attention_terms",
    "interest",
    "select",
    "return_inhibition",
    "targets_of",
    "candidates",
    "Entry",
    "DynamicList",
]

TERMS = ("npix", "velocity", "density", "timer", "disparity")
"""Names of the five terms of eq. 11, in the paper's order (:func:`attention_terms`)."""

FIGURE_11: tuple[tuple[str, str, str, str], ...] = (
    # key, panel title, y axis weighted (a term of eq. 11, no unit), y axis raw (the feature)
    ("interest", "a) interest value I", "I (eq. 11)", "I (eq. 11)"),
    ("density", "b) density", "a3·dens", "dens (moving/box px)"),
    ("npix", "c) number of moving pixels", "a1·#pix/(WH)", "#pix (px)"),
    ("velocity", "d) velocity magnitude", "a2·|v|/max|v|", "|v| (px/s)"),
    ("timer", "e) timer term", "1 − a4·timer", "timer (frames)"),
    ("disparity", "f) binocular disparity", "a5·disp/W", "disp (px)"),
)
"""The panels of the paper's Figure 11: I(i), then each term of :data:`TERMS` weighted (the
values of :func:`attention_terms`) or raw (its inputs). The console's plots and the report's
figure draw these rows; a new term adds its row here."""

TIMER_AXIS = {"frames": "timer (frames)", "paper_seconds": "timer (s × 0.8)"}
"""The raw timer's axis per ``timer_unit`` (:mod:`tracker.dynamic_list`): it counts frames,
or seconds times the paper's 0.8 frames/s."""


def raw_axis(key: str, timer_unit: str) -> str:
    """The raw y axis of :data:`FIGURE_11`'s row ``key`` under ``timer_unit``: the timer's
    says what it counts (it had said frames under ``paper_seconds`` too)."""
    if key == "timer":
        return TIMER_AXIS[timer_unit]
    return next(row[3] for row in FIGURE_11 if row[0] == key)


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
    """I(i) of eq. 11: the sum of the weighted terms (and of ``inhibition``, when
    :func:`return_inhibition` is on)."""
    return float(sum(terms.values()))


def return_inhibition(tracked_t: float | None, t: float, weight: float, decay: float) -> float:
    """Inhibition of return, beyond the paper (``return_inhibition``, off in ``preset
    paper``): the classic active-vision rule that a place just attended is not attended again
    at once (Posner and Cohen; Itti and Koch's saliency model). A target that was the
    tracked one ``t - tracked_t`` seconds ago loses ``weight exp(-(t - tracked_t) / decay)``
    of interest; 0 for a target never tracked, or with ``weight = 0``."""
    if weight <= 0.0 or tracked_t is None:
        return 0.0
    return weight * float(np.exp(-max(t - tracked_t, 0.0) / decay))


def select(
    ids: list[int],
    interests: list[float],
    occurrences: list[int],
    min_occurrences: int,
    *,
    tracked: int | None = None,
    margin: float = 0.0,
) -> tuple[int | None, bool]:
    """Pick the target to attend (section 2.5).

    The target of largest interest among those that occurred at least ``min_occurrences``
    times is selected and may be tracked. If none has, the requirement is relaxed one by one
    down to 1: the best of those is selected but not tracked. Ties go to the first target.

    Beyond the paper (``switch_margin``, 0 in ``preset paper``): the ``tracked`` target, when
    among ``ids``, stays selected unless another may be tracked and its interest exceeds the
    tracked one's by more than ``margin``. The paper's argmax changes the tracked target on
    any difference: on real footage the interests of walkers differ by a few hundredths
    from frame to frame (the velocity term, normalised by the fastest target, and the
    density fluctuate), and with identities that persist (:mod:`tracker.identity`) the head
    jumped between two walkers frame after frame (``vtest.avi`` frames 0-399: 22 a
    minute). The margin is hysteresis against that noise; eq. 11's timer term still moves
    attention on, a margin's worth later.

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
            trackable = need == min_occurrences
            if trackable and margin > 0.0 and tracked in ids and best != tracked:
                if best_i <= interests[ids.index(tracked)] + margin:
                    return tracked, True
            return best, trackable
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


def targets_of(
    entries: list[Entry],
    k: int,
    t: float,
    w: int,
    h: int,
    params: Params,
    tracked_id: int | None = None,
) -> list[Target]:
    """The present targets with their eq. 11 terms and interest, one per entry.

    ``max_veloc`` (the velocity term's normaliser) is the largest speed among ``entries``;
    ``k`` and ``t`` are the present frame and time (the timer term); every target but the
    tracked one (``tracked_id``) gets :func:`return_inhibition` as the term ``inhibition``
    when it is on.
    """
    speeds = [float(np.hypot(*e.velocity)) for e in entries]
    vmax = max(speeds, default=0.0)
    out = []
    for e, sp in zip(entries, speeds, strict=True):
        held_back = 0.0
        if e.id != tracked_id:
            held_back = return_inhibition(
                e.tracked_t, t, params.return_inhibition, params.return_decay
            )
        out.append(_target(e, sp, vmax, k, t, w, h, params, held_back))
    return out


def _target(
    e: Entry,
    speed: float,
    vmax: float,
    k: int,
    t: float,
    w: int,
    h: int,
    params: Params,
    held_back: float = 0.0,
) -> Target:
    timer = e.timer(k, t, params.timer_unit)
    terms = attention_terms(
        e.npix,
        speed,
        e.density,
        timer,
        e.disparity,
        max_speed=vmax,
        width=w,
        height=h,
        params=params,
    )
    if params.return_inhibition > 0.0:
        terms["inhibition"] = -held_back
    raw = {
        "npix": float(e.npix),
        "velocity": speed,
        "density": e.density,
        "timer": timer,
        "disparity": e.disparity,
    }
    return Target(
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
        disparity_curvature=e.disparity_curvature,
    )


def candidates(entries: list[Entry], tracked: Entry | None, params: Params) -> list[Entry]:
    """The entries attention may select: all, less the pieces of the tracked target
    (:func:`pieces_of`) while it is present and ``fragment_rule`` is on."""
    if not params.fragment_rule or tracked is None:
        return entries
    others = [e for e in entries if e.id != tracked.id]
    piece = pieces_of(tracked.rect, [e.rect for e in others], params.fragment_gap)
    return [tracked] + [e for e, is_piece in zip(others, piece, strict=True) if not is_piece]
