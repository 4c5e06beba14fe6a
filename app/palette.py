"""One palette for target ids and one for events, shared by the console's plots and tables
and the report's figures (:mod:`app.figure11`), and the y-axis labels of Figure 11.

The overlay (:mod:`app.render`) gives colours a meaning: green the tracked target, cyan the
selected one, orange the others, red a reorientation. Target ids therefore take colours that
are none of those (Paul Tol's muted set, cut), and which target is tracked is shown by line
width, not hue.
"""

from __future__ import annotations

from collections.abc import Sequence

from tracker.attention import FIGURE_11

__all__ = [
    "TARGET_PALETTE",
    "LINE_STYLES",
    "REORIENTATION_COLOUR",
    "QUANTITIES",
    "target_colour",
    "distinct_styles",
]

TARGET_PALETTE = (
    "#332288",  # indigo
    "#44aa99",  # teal
    "#999933",  # olive
    "#882255",  # wine
    "#aa4499",  # purple
    "#8c564b",  # brown
    "#6677aa",  # slate
    "#555555",  # dark grey
)
"""Target-id colours: none is the overlay's green, cyan, orange, yellow, magenta or blue,
nor the red of reorientations."""

LINE_STYLES = ("-", (0, (4, 2)), (0, (1, 1.5)), (0, (5, 1.5, 1, 1.5)))
"""Line styles that tell apart targets sharing a colour in one figure (past eight)."""

REORIENTATION_COLOUR = "#e00000"
"""Reorientation marks (the overlay's red: an event colour, never a target's)."""

QUANTITIES = FIGURE_11
"""One plot per quantity of eq. 11, in the order of the paper's Figure 11
(:data:`tracker.attention.FIGURE_11`)."""


def target_colour(target_id: int) -> str:
    """A fixed colour per target id (plots, tables and figures agree)."""
    return TARGET_PALETTE[int(target_id) % len(TARGET_PALETTE)]


def distinct_styles(ids: Sequence[int]) -> dict[int, tuple[str, object]]:
    """``(colour, line style)`` for each of ``ids``, no two alike within one figure.

    Each id keeps its own colour (:func:`target_colour`, as the console shows it) where no
    earlier id of ``ids`` has it, else takes the first colour still free; past
    ``len(TARGET_PALETTE)`` ids the line styles (:data:`LINE_STYLES`) differ, and past
    ``len(TARGET_PALETTE) * len(LINE_STYLES)`` they repeat. By id alone, targets 1 and 9 of
    one figure were drawn in the same teal.
    """
    pairs = [(c, s) for s in range(len(LINE_STYLES)) for c in TARGET_PALETTE]
    free = list(pairs)
    out: dict[int, tuple[str, object]] = {}
    for tid in ids:
        if not free:
            free = list(pairs)
        style = free[0][1]  # the first style with a colour still free
        pick = next((p for p in free if p == (target_colour(tid), style)), free[0])
        free.remove(pick)
        out[tid] = (pick[0], LINE_STYLES[pick[1]])
    return out
