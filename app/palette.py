"""One palette for target ids and one for events, shared by the console's plots and tables
and the report's figures (:mod:`app.figure11`), and the y-axis labels of Figure 11.

The overlay (:mod:`app.render`) gives colours a meaning: green the tracked target, cyan the
selected one, orange the others, red a reorientation. Target ids therefore take colours that
are none of those (Paul Tol's muted set, cut), and which target is tracked is shown by line
width, not hue.
"""

from __future__ import annotations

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

QUANTITIES: tuple[tuple[str, str, str, str], ...] = (
    # key, title, y axis weighted (a term of eq. 11, no unit), y axis raw (the feature, unit)
    ("interest", "a) interest value I", "I (eq. 11)", "I (eq. 11)"),
    ("density", "b) density", "a3·dens", "dens (moving/box px)"),
    ("npix", "c) number of moving pixels", "a1·#pix/(WH)", "#pix (px)"),
    ("velocity", "d) velocity magnitude", "a2·|v|/max|v|", "|v| (px/s)"),
    ("timer", "e) timer term", "1 − a4·timer", "timer (frames)"),
    ("disparity", "f) binocular disparity", "a5·disp/W", "disp (px)"),
)
"""One plot per quantity of eq. 11, in the order of the paper's Figure 11; the weighted
terms are :func:`tracker.attention.attention_terms`, the raw features its inputs."""


def target_colour(target_id: int) -> str:
    """A fixed colour per target id (plots, tables and figures agree)."""
    return TARGET_PALETTE[int(target_id) % len(TARGET_PALETTE)]
