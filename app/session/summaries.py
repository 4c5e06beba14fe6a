"""What the interfaces show of frames, read from the engine's results (nothing computed):
the frame summaries of the attention plots, target picking, rates."""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

from tracker import STAGES, FrameResult

__all__ = [
    "FrameSummary",
    "Rates",
    "summarise",
    "target_in",
    "target_status",
    "tracked_measured",
    "tracked_label",
    "attend_state",
    "attention_truth_note",
    "LIMIT_MARGIN_DEG",
    "angles_deg",
    "angle_ranges",
    "limit_warnings",
]

LIMIT_MARGIN_DEG = 3.0
"""An axis this close (degrees) to an end of its angle range gets a warning in the console."""


def angle_ranges(
    head_status: dict[str, Any] | None, source: Any
) -> dict[str, tuple[float, float]] | None:
    """Each axis's angle range (degrees): a head driver's soft limits (its ``status()``),
    else the simulated or virtual head's ranges; None if the source has no head."""
    limits = (head_status or {}).get("limits")
    if isinstance(limits, dict):
        return {ax: (v["min_deg"], v["max_deg"]) for ax, v in limits.items()}
    ranges = getattr(source, "ranges_deg", None)
    if isinstance(ranges, dict):  # a process runner's SourceInfo
        return ranges
    lim = getattr(source, "limits", None)
    return lim.ranges_deg() if hasattr(lim, "ranges_deg") else None


def angles_deg(head: Any) -> dict[str, float]:
    """A head reading's three angles in degrees, by the names of :data:`tracker.types.AXES`."""
    return {ax: math.degrees(getattr(head, ax)) for ax in ("tilt", "verg_dom", "verg_nondom")}


def limit_warnings(
    angles_deg: dict[str, float],
    ranges_deg: dict[str, tuple[float, float]] | None,
    margin_deg: float = LIMIT_MARGIN_DEG,
) -> list[str]:
    """One line per axis within ``margin_deg`` of an end of its range, e.g. ``"tilt at 28.6°,
    1.4° from its limit 30.0°"``; empty without ranges or when every axis is clear."""
    out: list[str] = []
    for axis, (lo, hi) in (ranges_deg or {}).items():
        angle = angles_deg.get(axis)
        if angle is None:
            continue
        end = hi if abs(hi - angle) <= abs(angle - lo) else lo
        gap = abs(end - angle)
        if gap <= margin_deg:
            out.append(f"{axis} at {angle:.1f}°, {gap:.1f}° from its limit {end:.1f}°")
    return out


@dataclass(frozen=True)
class FrameSummary:
    """What the attention plots need of one processed frame (section 2.5, figure 11)."""

    frame: int
    t: float
    motion: str
    selected_id: int | None
    tracked_id: int | None
    reorientation: bool
    targets: tuple[dict[str, Any], ...]  # id, interest, terms, raw, occurrences, status


def target_status(res: FrameResult, target_id: int) -> str:
    """``tracked``, ``selected`` (selected but not tracked), ``new`` or ``listed``."""
    if target_id == res.tracked_id:
        return "tracked"
    if target_id == res.selected_id:
        return "selected"
    tg = res.target(target_id)
    return "new" if tg is not None and tg.new else "listed"


def tracked_measured(res: FrameResult) -> bool | None:
    """Whether the tracked target was measured in this frame (it is among ``res.targets``);
    None with no tracked target. A tracked target may be held without a partner for a few
    frames (section 2.5: the head keeps its motion), or the frame was not processed (a
    ballistic motion): its id is then tracked but it has no row this frame."""
    if res.tracked_id is None:
        return None
    return res.tracked is not None


def tracked_label(res: FrameResult) -> str:
    """The tracked id for a status line, saying when it was not measured this frame."""
    if tracked_measured(res) is False:
        return f"{res.tracked_id} (held: not measured this frame)"
    return str(res.tracked_id)


def summarise(res: FrameResult) -> FrameSummary:
    """The :class:`FrameSummary` of one result."""
    return FrameSummary(
        frame=res.frame,
        t=res.t,
        motion=res.motion,
        selected_id=res.selected_id,
        tracked_id=res.tracked_id,
        reorientation=res.reorientation,
        targets=tuple(
            {
                "id": tg.id,
                "interest": tg.interest,
                "terms": dict(tg.terms),
                "raw": dict(tg.raw),
                "occurrences": tg.occurrences,
                "status": target_status(res, tg.id),
                # eq. 16's curvatures (lam1 >= lam2) of the correspondence; None if new
                "curvature": None
                if tg.uncertainty is None
                else (tg.uncertainty.lam1, tg.uncertainty.lam2),
                # the registration's confidence: its correlation peak's curvature along the
                # epipolar line (section 4); None where the disparity is void
                "disparity_curvature": tg.disparity_curvature,
            }
            for tg in res.targets
        ),
    )


def target_in(res: FrameResult | None, x: float, y: float) -> int | None:
    """The target of ``res`` under pixel (x, y) of the dominant image, or None.

    UI picking, not part of the paper: the target whose box (grown by 2 px) holds the
    point or whose centroid is within 8 px, the nearest centroid first.
    """
    if res is None:
        return None
    hit, best = None, math.inf
    for tg in res.targets:
        x0, y0, x1, y1 = tg.bbox
        d = math.hypot(tg.centroid[0] - x, tg.centroid[1] - y)
        inside = x0 - 2 <= x <= x1 + 2 and y0 - 2 <= y <= y1 + 2
        if (inside or d < 8.0) and d < best:
            hit, best = tg.id, d
    return hit


RELEASE_NOTE_S = 10.0
"""Seconds (of the source's time) a release by loss is told after it: long enough to be
read; it stood until Release was pressed, and a new-user trial found it 68 s old."""


def attend_state(
    res: FrameResult | None, attending: int | None, release: tuple[int, float] | None
) -> dict[str, Any] | None:
    """The top-down request as the console says it: ``{id, lost_s, note}`` while one stands
    ("tracking target 12", "target 12 lost 3.0 s ago"; "target 12 chosen: tracked from the
    next frame" until a frame has seen the request, "target 12 chosen: the head turns to it"
    until it is the tracked one: a new-user trial, paused, read "tracking target 200" beside
    "tracked: 187"; ``attending`` is the tracker's request, ``res`` the latest result, which
    says how long its target has been lost);
    after a release by loss ``{id: None, released_id, note}`` ("target 12 lost longer than
    the memory: released 2.0 s ago") for :data:`RELEASE_NOTE_S`; None otherwise."""
    if attending is not None:
        lost = res.attended_lost_s if res is not None and res.attended_id == attending else None
        if lost is not None:
            note = f"target {attending} lost {lost:.1f} s ago"
        elif res is not None and res.tracked_id == attending:
            note = f"tracking target {attending}"
        elif res is not None and res.attended_id == attending:  # seen: the head turns to it
            note = f"target {attending} chosen: the head turns to it"
        else:  # asked for after the latest frame (paused, or between frames)
            note = f"target {attending} chosen: tracked from the next frame"
        # to the ms: a difference of frame times read 3.1599999999999966 in /api/state
        return {"id": attending, "lost_s": None if lost is None else round(lost, 3), "note": note}
    if release is not None and res is not None and res.t - release[1] <= RELEASE_NOTE_S:
        tid, t = release
        note = f"target {tid} lost longer than the memory: released {res.t - t:.1f} s ago"
        return {"id": None, "released_id": tid, "lost_s": None, "note": note}
    return None


def attention_truth_note(truth: dict[str, Any] | None, attending: int | None) -> str:
    """What the simulator's truth says of the request for ``attending``: " · truth: on
    target2 23 % of the frames" (the head's share on the object first attended). Empty
    without a truth, for another request, or before a frame was seen. A second new-user
    trial watched the banner say "tracking target 7" while the id had moved to the other
    object and the head was on the attended one 23 % of the time."""
    if truth is None or attending is None or truth.get("id") != attending:
        return ""
    share, obj = truth.get("on_object"), truth.get("object")
    if share is None or obj is None:
        return ""
    return f" · truth: on {obj} {100.0 * share:.0f} % of the frames"


class Rates:
    """Frames per second and ms per stage over the last frames (wall clock)."""

    def __init__(self) -> None:
        self._times: deque[float] = deque(maxlen=64)
        self._stages: deque[dict[str, float]] = deque(maxlen=50)

    def clear(self) -> None:
        """Forget every frame (a new source)."""
        self._times.clear()
        self._stages.clear()

    def add(self, res: FrameResult) -> None:
        """Account one frame, now."""
        self._times.append(time.perf_counter())
        self._stages.append(res.stage_ms)

    def per_second(self) -> float:
        """Frames per second over the last ~64 frames."""
        ts = list(self._times)  # a copy: the engine thread appends, a resume clears
        if len(ts) < 2:
            return 0.0
        span = ts[-1] - ts[0]
        return (len(ts) - 1) / span if span > 0 else 0.0

    def stage_ms(self) -> dict[str, float]:
        """Mean ms per stage over the last ~50 frames."""
        recent = list(self._stages)
        return {
            s: (sum(x.get(s, 0.0) for x in recent) / len(recent)) if recent else 0.0 for s in STAGES
        }
