"""Layers ``targets``, ``tags``, ``centroids`` and ``velocity`` on the dominant image: each
target's box, number, raw centroid and image velocity, and the filtered centroid (eq. 14)."""

from __future__ import annotations

import cv2

from tracker import Target

from ..layer import Layer, View
from ..marks import GREEN, tag, target_colour


def _box(v: View, tg: Target) -> None:
    c, (x0, y0, x1, y1) = v.canvas, tg.bbox
    colour = target_colour(v.result, tg.id)  # type: ignore[arg-type]
    cv2.rectangle(c.out, c.pt(x0 - 0.5, y0 - 0.5), c.pt(x1 + 0.5, y1 + 0.5), colour, 1)


def _centroid(v: View, tg: Target) -> None:
    c, colour = v.canvas, target_colour(v.result, tg.id)  # type: ignore[arg-type]
    cv2.drawMarker(c.out, c.pt(*tg.centroid), colour, cv2.MARKER_CROSS, 8, 1)


def _filtered(v: View) -> None:
    if v.result is not None and v.result.filtered_centroid is not None:
        c = v.canvas
        cv2.circle(c.out, c.pt(*v.result.filtered_centroid), 5, GREEN, 1, cv2.LINE_AA)


VELOCITY_SPAN_S = 1.0
"""The velocity arrow shows the displacement over this time (0.2 s gave arrows of 1-3 px)."""


def _velocity(v: View, tg: Target) -> None:
    c, colour = v.canvas, target_colour(v.result, tg.id)  # type: ignore[arg-type]
    vx, vy = tg.velocity
    a = c.pt(*tg.centroid)
    b = c.pt(tg.centroid[0] + VELOCITY_SPAN_S * vx, tg.centroid[1] + VELOCITY_SPAN_S * vy)
    if a != b:
        cv2.arrowedLine(c.out, a, b, colour, 2, cv2.LINE_AA, tipLength=0.25)


def _tag(v: View, tg: Target) -> None:
    x0, y0 = tg.bbox[0], tg.bbox[1]
    selected = tg.id == v.result.selected_id  # type: ignore[union-attr]
    tag(v.canvas.out, str(tg.id), v.canvas.pt(x0 - 0.5, y0 - 0.5), selected)


TARGETS = Layer(
    "targets",
    lambda p: "boxes: targets (green tracked, cyan selected not tracked, orange others)",
    z=5,
    target=_box,
)
TAGS = Layer(
    "tags",
    lambda p: "tags: selected white on black, others inverted (the paper's convention)",
    z=8,
    target=_tag,
)
CENTROIDS = Layer(
    "centroids",
    lambda p: "+ raw centroid, o filtered centroid (eq. 14)",
    z=6,
    target=_centroid,
    over=_filtered,
)
VELOCITY = Layer(
    "velocity",
    lambda p: f"arrow: image velocity, the displacement over {VELOCITY_SPAN_S:g} s",
    z=7,
    target=_velocity,
)
