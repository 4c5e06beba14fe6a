"""Pure plot helpers of the console's Attention tab: the series of the paper's figure 11.

Nothing here computes any part of the tracker: every number is read from a
:class:`app.session.FrameSummary`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from app.palette import QUANTITIES, REORIENTATION_COLOUR, target_colour

__all__ = [
    "QUANTITIES",
    "REORIENTATION_COLOUR",
    "nice_step",
    "target_colour",
    "plot_ids",
    "y_range",
    "fill_empty",
    "series_values",
]


def nice_step(lo: float, hi: float) -> float:
    """About (hi - lo) / 1000, rounded to 1, 2 or 5 times a power of ten."""
    span = float(hi) - float(lo)
    if not math.isfinite(span) or span <= 0:
        return 1.0
    raw = span / 1000.0
    exp = math.floor(math.log10(raw))
    base = 10.0**exp
    for m in (1.0, 2.0, 5.0, 10.0):
        if raw <= m * base * 1.0000001:
            return float(f"{m * base:.12g}")
    return float(f"{10 * base:.12g}")


def plot_ids(summary: Any, n_top: int = 4, n_max: int = 6) -> list[int]:
    """Targets to plot: the tracked and selected ones first, then the best by interest.

    ``summary`` is the latest :class:`app.session.FrameSummary` (or None).
    """
    if summary is None:
        return []
    ranked = [t["id"] for t in sorted(summary.targets, key=lambda t: -float(t["interest"]))]
    ids: list[int] = []
    for tid in (summary.tracked_id, summary.selected_id):
        if tid is not None and tid in ranked and tid not in ids:
            ids.append(tid)
    top = ranked[:n_top]
    for tid in top:
        if tid not in ids:
            ids.append(tid)
    for tid in ranked:
        if len(ids) >= max(n_max - 1, n_top + 1):
            break
        if tid not in ids:
            ids.append(tid)
    return ids[:n_max]


def y_range(
    arrays: Sequence[np.ndarray], current: tuple[float, float] | None
) -> tuple[float, float]:
    """A y range holding every finite value, kept while it still fits (fewer chart rebuilds).

    uPlot cannot auto-range data holding NaN (the gaps of absent targets), so the console
    gives each plot an explicit range.
    """
    vals = np.concatenate([np.asarray(a, float).ravel() for a in arrays]) if arrays else []
    vals = np.asarray(vals, float)
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return current if current is not None else (-1.0, 1.0)
    lo, hi = float(vals.min()), float(vals.max())
    span = hi - lo
    if span <= 1e-12:
        span = max(abs(hi) * 0.2, 1e-3)
        lo, hi = lo - span / 2, hi + span / 2
    lo, hi = lo - 0.08 * span, hi + 0.08 * span
    if current is not None:
        c0, c1 = current
        if c0 <= lo and c1 >= hi and (c1 - c0) <= 2.5 * (hi - lo):
            return current
    step = nice_step(0.0, (hi - lo) * 100.0)  # about span / 10
    return (math.floor(lo / step) * step, math.ceil(hi / step) * step)


def fill_empty(a: np.ndarray) -> np.ndarray:
    """An all-NaN series stops uPlot drawing the series after it: give it one finite value."""
    if a.size and not np.isfinite(a).any():
        a = a.copy()
        a[-1] = 0.0
    return a


def _value(tg: dict[str, Any], key: str, raw: bool) -> float:
    if key == "interest":
        v = tg.get("interest")
    else:
        v = (tg.get("raw") if raw else tg.get("terms") or {}).get(key)  # type: ignore[union-attr]
    if v is None:
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def series_values(
    summaries: Sequence[Any], ids: Sequence[int], key: str, raw: bool
) -> tuple[np.ndarray, list[np.ndarray], np.ndarray, np.ndarray]:
    """Time series of one quantity for the plot.

    Returns ``(t, per_id, tracked, reorient)``: seconds; one array per id (NaN where the
    target is absent); the value of whichever target was tracked at each frame (NaN when
    none); and reorientation markers (NaN except at a reorientation, where the value is the
    top of the data so that the markers sit on the plot's upper edge).
    """
    n = len(summaries)
    t = np.array([float(s.t) for s in summaries], dtype=np.float64)
    per = [np.full(n, np.nan) for _ in ids]
    tracked = np.full(n, np.nan)
    index = {tid: k for k, tid in enumerate(ids)}
    reo = np.zeros(n, dtype=bool)
    for i, s in enumerate(summaries):
        reo[i] = bool(s.reorientation)
        for tg in s.targets:
            v = _value(tg, key, raw)
            k = index.get(tg["id"])
            if k is not None:
                per[k][i] = v
            if s.tracked_id is not None and tg["id"] == s.tracked_id:
                tracked[i] = v
    stack = [a for a in (*per, tracked) if a.size]
    top = (
        np.nanmax(np.concatenate(stack))
        if stack and np.isfinite(np.concatenate(stack)).any()
        else 1.0
    )
    marks = np.where(reo, top, np.nan)
    return t, per, tracked, marks
