"""Layer ``moving``: the moving pixels of the fovea and the periphery's cells (section 2.1)."""

from __future__ import annotations

import cv2
import numpy as np

from ..layer import Layer, View
from ..marks import YELLOW


def _moving(v: View) -> None:
    """Moving pixels of the fovea, periphery cells as squares (60 %)."""
    c, result = v.canvas, v.result
    if result is None or not result.moving_xy.shape[0]:
        return
    overlay = c.out.copy()
    s, scale = c.s, c.scale
    for (x, y), wt in zip(result.moving_xy, result.moving_weight, strict=True):
        if wt == 1:
            x0, y0 = int(x * s), int(y * s)
            overlay[y0 : y0 + scale, x0 : x0 + scale] = YELLOW
        else:
            half = (np.sqrt(wt) - 1) / 2.0
            cv2.rectangle(overlay, c.pt(x - half, y - half), c.pt(x + half, y + half), YELLOW, 1)
    cv2.addWeighted(overlay, 0.6, c.out, 0.4, 0, dst=c.out)


MOVING = Layer(
    "moving", lambda p: "yellow: moving pixels (fovea) and periphery cells", z=0, under=_moving
)
