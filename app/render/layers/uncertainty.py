"""Layer ``uncertainty`` on the dominant image: each target's uncertainty ellipse (section 4).

The SSD/SSP surface's Hessian at the correspondence minimum (eq. 16) has eigenvectors ``u``
(largest curvature, least uncertainty) and ``v``; the ellipse's axes lie along them, each
half-length the offset at which the surface's quadratic model rises by eq. 5's L_ac
(:func:`tracker.correspondence.uncertainty_axes`), at most the surface's own reach (half the
search area less half the pattern: the offsets the SSD/SSP was computed at). A long
thin ellipse is a pattern that slides along an edge: its velocity is known across the edge
only.
"""

from __future__ import annotations

import math

import cv2

from tracker import Target
from tracker.correspondence import uncertainty_axes

from ..layer import Layer, View
from ..marks import target_colour


def _ellipse(v: View, tg: Target) -> None:
    if tg.uncertainty is None:
        return
    c, p = v.canvas, v.params
    reach = (p.search_size - p.pattern_size) / 2.0
    a_u, a_v = uncertainty_axes(tg.uncertainty, p.l_ac, reach)
    ux, uy = tg.uncertainty.u
    angle = math.degrees(math.atan2(uy, ux))
    axes = (max(1, round(a_u * c.s)), max(1, round(a_v * c.s)))
    colour = target_colour(v.result, tg.id)  # type: ignore[arg-type]
    cv2.ellipse(c.out, c.pt(*tg.centroid), axes, angle, 0, 360, colour, 1, cv2.LINE_AA)


UNCERTAINTY = Layer(
    "uncertainty",
    lambda p: (
        "ellipse: the offsets the SSD/SSP match cannot tell from its minimum (the surface "
        f"rises by L_ac = {p.l_ac:g}; eq. 16, axes along u and v)"
    ),
    z=6.5,
    target=_ellipse,
)
