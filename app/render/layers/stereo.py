"""Layers ``epipolar`` and ``registered`` on the non-dominant image: the registration's search
band and each target's registered point (section 2.3)."""

from __future__ import annotations

import cv2

from tracker import Target

from ..layer import Layer, View
from ..marks import BLUE, MAGENTA, RED, tag


def _band(v: View) -> None:
    """The search band around the tracked target's row (25 %)."""
    result = v.result
    if result is None or result.tracked is None:
        return
    c, ty, half = v.canvas, result.tracked.centroid[1], v.params.band_rows / 2.0
    s = c.s
    band = c.out.copy()
    cv2.rectangle(
        band,
        (0, int((ty - half + 0.5) * s)),
        (c.w * c.scale - 1, int((ty + half + 0.5) * s)),
        BLUE,
        -1,
    )
    cv2.addWeighted(band, 0.25, c.out, 0.75, 0, dst=c.out)


def _registered(v: View, tg: Target) -> None:
    """The registered point (and the tag, with layer ``tags``), or a red x where the tracked
    target's disparity is void."""
    c, result, reg = v.canvas, v.result, tg.registered
    if result is None:
        return
    if reg is not None:
        cv2.drawMarker(c.out, c.pt(*reg), MAGENTA, cv2.MARKER_CROSS, 10, 2)
        if "tags" in v.on:
            tag(c.out, str(tg.id), c.pt(reg[0] + 3, reg[1] - 10), tg.id == result.selected_id)
    elif tg.id == result.tracked_id:
        cv2.drawMarker(c.out, c.pt(*tg.centroid), RED, cv2.MARKER_TILTED_CROSS, 10, 2)


EPIPOLAR = Layer(
    "epipolar",
    lambda p: f"non-dominant: blue band = epipolar search band ({p.band_rows} rows)",
    z=4,
    cameras=("nondominant",),
    under=_band,
)
REGISTERED = Layer(
    "registered",
    lambda p: "non-dominant: magenta + registered point, red x void disparity",
    z=9,
    cameras=("nondominant",),
    target=_registered,
)
