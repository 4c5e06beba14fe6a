"""The paper's Figure 11 and lock-on table from a recording, with matplotlib.

:func:`attention_figure` draws the six panels of Figure 11 (section 3, experiment B): a) the
interest value I(i) of eq. 11, then its weighted terms b) density, c) #pix, d) velocity,
e) timer, f) disparity, per target over time. :func:`compare_figure` draws two runs side by
side, :func:`lock_on_figure` the per-target table of eq. 15 (Tables 3-6). :func:`save`
writes a figure as PNG, PDF or SVG.

Choices beyond the paper (which plots three targets by hand):

- Time runs from the recording's first frame (seconds), not the simulator's clock.
- Every target detected in at least ``min_frames`` frames is drawn (the threshold is in the
  legend's title), in the target-id palette of :mod:`app.palette` that the console uses.
- A target's curve is thin; where it is the tracked target (saccade or smooth pursuit) it
  is drawn again, thick: emphasis by width, not colour.
- Reorientations are dashed red vertical lines across every panel.
"""

from __future__ import annotations

import io
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only: no display, no GUI toolkit

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from tracker import FrameResult  # noqa: E402
from tracker.metric import N_T_FOOTNOTE  # noqa: E402

from .palette import QUANTITIES, REORIENTATION_COLOUR, distinct_styles  # noqa: E402

__all__ = [
    "FORMATS",
    "MIN_FRAMES",
    "attention_figure",
    "compare_figure",
    "lock_on_figure",
    "plotted_targets",
    "png_bytes",
    "save",
]

FORMATS = ("png", "pdf", "svg")
"""Figure file formats of ``otelo report --plots``."""
MIN_FRAMES = 25
"""Default threshold: a target is drawn if detected in at least this many frames (1 s at
25 fps)."""
X_LABEL = "time since the recording's start (s)"
THIN, THICK = 1.0, 3.0
"""Line widths (pt) of a target's curve and of its tracked stretches."""


def plotted_targets(results: Sequence[FrameResult], min_frames: int = MIN_FRAMES) -> list[int]:
    """Targets detected in at least ``min_frames`` frames, most tracked first."""
    seen: dict[int, int] = {}
    tracked: dict[int, int] = {}
    for res in results:
        for tg in res.targets:
            seen[tg.id] = seen.get(tg.id, 0) + 1
        if res.tracked_id is not None and res.motion in ("saccade", "smooth_pursuit"):
            tracked[res.tracked_id] = tracked.get(res.tracked_id, 0) + 1
    ids = [tid for tid, n in seen.items() if n >= min_frames]
    return sorted(ids, key=lambda i: (-tracked.get(i, 0), -seen[i], i))


def _series(results: Sequence[FrameResult], tid: int, key: str) -> tuple[np.ndarray, np.ndarray]:
    """Target ``tid``'s value of ``key`` per frame (NaN where absent), and where it is the
    tracked target."""
    vals = np.full(len(results), np.nan)
    on = np.zeros(len(results), bool)
    for i, res in enumerate(results):
        tg = res.target(tid)
        if tg is not None:
            vals[i] = tg.interest if key == "interest" else tg.terms.get(key, np.nan)
        on[i] = res.tracked_id == tid and res.motion in ("saccade", "smooth_pursuit")
    return vals, on


def _draw_run(
    axes: Sequence[Any], results: Sequence[FrameResult], ids: list[int], with_labels: bool
) -> None:
    """One run's curves and reorientations on the six ``axes`` of Figure 11."""
    t0 = results[0].t if results else 0.0
    t = np.array([r.t - t0 for r in results], float)
    reorient = [r.t - t0 for r in results if r.reorientation]
    styles = distinct_styles(ids)  # no two targets of the figure drawn alike
    for ax, (key, title, y_label, _raw) in zip(axes, QUANTITIES, strict=True):
        for tid in ids:
            vals, on = _series(results, tid, key)
            colour, style = styles[tid]
            ax.plot(t, vals, color=colour, ls=style, lw=THIN, label=f"target {tid}")
            ax.plot(t, np.where(on, vals, np.nan), color=colour, ls=style, lw=THICK)
        for k, tr in enumerate(reorient):
            ax.axvline(
                tr,
                color=REORIENTATION_COLOUR,
                ls="--",
                lw=0.8,
                label="reorientation" if k == 0 else None,
            )
        ax.set_title(title, loc="left", fontsize=10)
        if with_labels:
            ax.set_ylabel(y_label)
        ax.grid(True, alpha=0.3)
        # a little room at both ends: a reorientation at the last frame lay on the frame's
        # edge, out of sight (a new-user trial counted one line for two reorientations)
        ax.margins(x=0.01)
    axes[-1].set_xlabel(X_LABEL)


def _legend(fig: Figure, axes: Sequence[Any], min_frames: int) -> None:
    """One legend for every panel (the same targets and colours throughout), beside each."""
    for ax in axes:
        ax.legend(
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize=7,
            title=f"detected ≥ {min_frames} frames,\nmost tracked first" if ax is axes[0] else None,
            title_fontsize=7,
            frameon=False,
        )


def attention_figure(
    results: Sequence[FrameResult],
    *,
    title: str = "",
    min_frames: int = MIN_FRAMES,
    targets: list[int] | None = None,
) -> Figure:
    """The six panels of Figure 11 for one run (see the module's docstring)."""
    ids = list(targets) if targets is not None else plotted_targets(results, min_frames)
    fig = Figure(figsize=(11.0, 13.0), layout="constrained")
    axes = fig.subplots(len(QUANTITIES), 1, sharex=True)
    _draw_run(axes, results, ids, with_labels=True)
    _legend(fig, axes, min_frames)
    fig.suptitle(title or "Attention function (eq. 11) per target", fontsize=12)
    return fig


def compare_figure(
    runs: Sequence[Sequence[FrameResult]],
    labels: Sequence[str],
    *,
    min_frames: int = MIN_FRAMES,
    title: str = "",
) -> Figure:
    """Figure 11 of two (or more) runs side by side, one column each, shared y per panel."""
    fig = Figure(figsize=(7.0 * len(runs), 13.0), layout="constrained")
    grid = fig.subplots(len(QUANTITIES), len(runs), sharex=True, sharey="row", squeeze=False)
    for col, (results, label) in enumerate(zip(runs, labels, strict=True)):
        axes = grid[:, col]
        _draw_run(axes, results, plotted_targets(results, min_frames), with_labels=col == 0)
        axes[0].set_title(f"{label}\n{QUANTITIES[0][1]}", loc="left", fontsize=10)
        _legend(fig, axes, min_frames)
    fig.suptitle(title or "Attention function (eq. 11): two runs", fontsize=12)
    return fig


FOOTNOTE_CHARS = 150
"""Characters a line of the lock-on table's footnote holds (7 pt on 8 in)."""

FOOTNOTE_LINE_IN = 0.13
"""Height of one line of that footnote (in)."""


def lock_on_figure(report: dict[str, Any], *, top: int = 10, title: str = "") -> Figure:
    """The per-target table (Tables 3-6 of the paper, eq. 15) of the ``top`` most tracked
    targets, with the N_t footnote."""
    targets = [t for t in report.get("targets") or [] if t.get("tracked_frames", 0) > 0][:top]
    head = ["target", "detected", "N_t", "N_c dom / non-dom", "P dom / non-dom (%)"]

    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100 * v:.0f}"

    rows = [
        [
            str(t["id"]),
            str(t["detected_frames"]),
            str(t["tracked_frames"]),
            f"{t['in_window_dominant']} / {t['in_window_nondominant']}",
            f"{pct(t['lock_on_dominant'])} / {pct(t['lock_on_nondominant'])}",
        ]
        for t in targets
    ] or [["-", "-", "-", "-", "no tracked target"]]
    # the footnote wrapped here, its height given to the figure: matplotlib's wrap=True ran
    # its last line below the bottom edge (a new-user trial saw it cut)
    note = textwrap.wrap("N_t: " + N_T_FOOTNOTE, FOOTNOTE_CHARS)
    note_in = FOOTNOTE_LINE_IN * len(note)
    fig = Figure(figsize=(8.0, 0.9 + 0.3 * len(rows) + note_in), layout="constrained")
    ax = fig.subplots()
    ax.axis("off")
    table = ax.table(cellText=rows, colLabels=head, loc="upper center", cellLoc="center")
    table.auto_set_font_size(False)
    table.set_fontsize(9)
    ax.set_title(title or "Lock-on rate per target (eq. 15)", fontsize=11)
    fig.text(0.01, 0.02 / fig.get_figheight(), "\n".join(note), fontsize=7, va="bottom")
    return fig


def png_bytes(fig: Figure, dpi: int = 70) -> bytes:
    """``fig`` as PNG bytes (for a page)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def save(fig: Figure, path: str | Path, fmt: str = "png") -> Path:
    """Write ``fig`` to ``path`` with the suffix of ``fmt`` (one of :data:`FORMATS`)."""
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {list(FORMATS)}; got {fmt!r}")
    out = Path(path).with_suffix("." + fmt)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format=fmt, dpi=100)
    return out
