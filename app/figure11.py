"""The paper's Figure 11 as a PNG: the attention function of eq. 11 and its weighted terms
per target over time (OpenCV, no matplotlib)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from tracker import FrameResult

__all__ = ["PANELS", "figure_size", "plot_attention"]

PANELS = (
    ("a) Interest value I(i)", None),
    ("b) Density term", "density"),
    ("c) Number of moving pixels term", "npix"),
    ("d) Velocity magnitude term", "velocity"),
    ("e) Timer term", "timer"),
    ("f) Binocular disparity term", "disparity"),
)
"""The panels of Figure 11, top to bottom: title and the key of ``Target.terms`` (None:
the interest value, eq. 11)."""

_COLOURS = [(200, 90, 20), (30, 30, 220), (40, 160, 40), (160, 40, 160), (0, 150, 200)]  # BGR
_REORIENT = (0, 0, 230)  # BGR
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_FIG_W = 1200
_PANEL_H = 150
_TOP, _BOTTOM, _LEFT, _RIGHT, _GAP = 44, 44, 96, 20, 10


def figure_size(width: int = _FIG_W, panel_height: int = _PANEL_H) -> tuple[int, int]:
    """(width, height) in pixels of :func:`plot_attention`'s figure."""
    return width, _TOP + len(PANELS) * panel_height + _BOTTOM


def _top_targets(results: list[FrameResult], n: int) -> list[int]:
    tracked: dict[int, int] = {}
    seen: dict[int, int] = {}
    for res in results:
        if res.tracked_id is not None and res.motion in ("saccade", "smooth_pursuit"):
            tracked[res.tracked_id] = tracked.get(res.tracked_id, 0) + 1
        for tg in res.targets:
            seen[tg.id] = seen.get(tg.id, 0) + 1
    order = sorted(seen, key=lambda i: (-tracked.get(i, 0), -seen[i], i))
    return order[:n]


@dataclass(frozen=True)
class _TimeAxis:
    """Seconds ``t0..t1`` drawn from column ``x0`` to ``x1``."""

    t0: float
    t1: float
    x0: int
    x1: int

    def x(self, t: float) -> int:
        return int(round(self.x0 + (t - self.t0) / (self.t1 - self.t0) * (self.x1 - self.x0)))


def plot_attention(
    results: list[FrameResult],
    path: str | Path,
    *,
    targets: list[int] | None = None,
    top: int = 3,
    t_range: tuple[float, float] | None = None,
    width: int = _FIG_W,
    panel_height: int = _PANEL_H,
    title: str = "",
) -> Path:
    """Draw the attention plots of the paper's Figure 11 as a PNG (OpenCV, no matplotlib).

    Six stacked time series for ``targets`` (default: the ``top`` most tracked): a) the
    interest value I(i) of eq. 11, then its weighted terms b) density, c) #pix, d) velocity,
    e) timer, f) disparity. Reorientations are vertical red lines. A target absent from a
    frame leaves a gap. The figure is :func:`figure_size` pixels.
    """
    if width < 300 or panel_height < 40:
        raise ValueError("the figure needs width >= 300 and panel_height >= 40")
    ids = list(targets) if targets is not None else _top_targets(results, top)
    if t_range is not None:
        results = [r for r in results if t_range[0] <= r.t <= t_range[1]]
    w, h = figure_size(width, panel_height)
    img = np.full((h, w, 3), 255, np.uint8)
    ts = np.array([r.t for r in results], float)
    t0, t1 = (float(ts[0]), float(ts[-1])) if ts.size else (0.0, 1.0)
    if t1 <= t0:
        t1 = t0 + 1.0
    ax = _TimeAxis(t0, t1, _LEFT, w - _RIGHT)
    _legend(img, ids, ax.x0, title or "Attention function (eq. 11) per target")
    reorient = [r.t for r in results if r.reorientation]
    for p, (label, key) in enumerate(PANELS):
        y0 = _TOP + p * panel_height + _GAP
        y1 = _TOP + (p + 1) * panel_height - _GAP
        series = {tid: _values(results, tid, key) for tid in ids}
        _panel(img, ax, (y0, y1), label, ts, ids, series, reorient)
    _time_ticks(img, ax, _TOP + len(PANELS) * panel_height - _GAP, h)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), img):
        raise OSError(f"cannot write {out}")
    return out


def _legend(img: np.ndarray, ids: list[int], x0: int, head: str) -> None:
    """The title, then a line sample per target and the reorientation marker."""
    cv2.putText(img, head, (x0, 18), _FONT, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    lx = x0
    for k, tid in enumerate(ids):
        col = _COLOURS[k % len(_COLOURS)]
        cv2.line(img, (lx, 32), (lx + 24, 32), col, 2, cv2.LINE_AA)
        cv2.putText(img, f"Target {tid}", (lx + 30, 36), _FONT, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        lx += 120
    cv2.line(img, (lx, 32), (lx + 24, 32), _REORIENT, 1)
    cv2.putText(img, "reorientation", (lx + 30, 36), _FONT, 0.45, (0, 0, 0), 1, cv2.LINE_AA)


def _values(results: list[FrameResult], tid: int, key: str | None) -> np.ndarray:
    """Target ``tid``'s interest (``key`` None) or weighted term per frame; NaN if absent."""
    vals = np.full(len(results), np.nan)
    for i, res in enumerate(results):
        tg = res.target(tid)
        if tg is not None:
            vals[i] = tg.interest if key is None else tg.terms.get(key, np.nan)
    return vals


def _panel(
    img: np.ndarray,
    ax: _TimeAxis,
    rows: tuple[int, int],
    label: str,
    ts: np.ndarray,
    series_ids: list[int],
    series: dict[int, np.ndarray],
    reorient: list[float],
) -> None:
    """One panel between image rows ``rows``: frame, zero line, reorientations, series."""
    y0, y1 = rows
    allv = np.concatenate([v[np.isfinite(v)] for v in series.values()] + [np.zeros(1)])
    lo, hi = float(allv.min()), float(allv.max())
    if hi - lo < 1e-9:
        lo, hi = lo - 0.5, hi + 0.5
    pad = 0.05 * (hi - lo)
    lo, hi = lo - pad, hi + pad

    def ypix(v: float) -> int:
        return int(round(y1 - (v - lo) / (hi - lo) * (y1 - y0)))

    x0, x1 = ax.x0, ax.x1
    cv2.rectangle(img, (x0, y0), (x1, y1), (120, 120, 120), 1)
    if lo < 0 < hi:
        cv2.line(img, (x0, ypix(0.0)), (x1, ypix(0.0)), (215, 215, 215), 1)
    for t in reorient:
        cv2.line(img, (ax.x(t), y0), (ax.x(t), y1), _REORIENT, 1)
    for k, tid in enumerate(series_ids):
        vals = series[tid]
        col = _COLOURS[k % len(_COLOURS)]
        ok = np.isfinite(vals)
        # polylines over runs of consecutive frames where the target exists
        edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            pts = np.array([[ax.x(ts[i]), ypix(vals[i])] for i in range(a, b)], np.int32)
            pts = pts.reshape(-1, 1, 2)
            if b - a == 1:
                cv2.circle(img, tuple(pts[0, 0]), 1, col, -1)
            else:
                cv2.polylines(img, [pts], False, col, 1, cv2.LINE_AA)
    cv2.putText(img, label, (x0 + 6, y0 + 14), _FONT, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    for v in (hi - pad, lo + pad):
        cv2.putText(img, f"{v:.3g}", (6, ypix(v) + 4), _FONT, 0.38, (60, 60, 60), 1, cv2.LINE_AA)


def _time_ticks(img: np.ndarray, ax: _TimeAxis, yb: int, h: int) -> None:
    """Ticks and labels of the time axis below the last panel, at about 12 steps."""
    span = ax.t1 - ax.t0
    step = next(
        s for s in (0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 30, 60, 120, 300, 600, 1e9) if span / s <= 12
    )
    tick = np.ceil(ax.t0 / step) * step
    while tick <= ax.t1 + 1e-9:
        x = ax.x(tick)
        cv2.line(img, (x, yb), (x, yb + 5), (60, 60, 60), 1)
        cv2.putText(img, f"{tick:g}", (x - 10, yb + 20), _FONT, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
        tick += step
    cv2.putText(img, "t (s)", (ax.x1 - 40, h - 6), _FONT, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
