"""One palette for target ids and one for events, shared by the console's plots and tables
and the report's figures (:mod:`app.figure11`), and the y-axis labels of Figure 11.

The overlay (:mod:`app.render`) gives colours a meaning: green the tracked target, cyan the
selected one, orange the others, red a reorientation. Target ids therefore take colours that
are none of those (Paul Tol's muted set, cut), and which target is tracked is shown by line
width, not hue.
"""

from __future__ import annotations

from tracker.attention import FIGURE_11

__all__ = ["TARGET_PALETTE", "REORIENTATION_COLOUR", "QUANTITIES", "target_colour"]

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

REORIENTATION_COLOUR = "#e00000"
"""Reorientation marks (the overlay's red: an event colour, never a target's)."""

QUANTITIES = FIGURE_11
"""One plot per quantity of eq. 11, in the order of the paper's Figure 11
(:data:`tracker.attention.FIGURE_11`)."""


def target_colour(target_id: int) -> str:
    """A fixed colour per target id (plots, tables and figures agree)."""
    return TARGET_PALETTE[int(target_id) % len(TARGET_PALETTE)]
