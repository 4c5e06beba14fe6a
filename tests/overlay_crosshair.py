"""A new overlay layer, as a developer would add one: this module and one registry line
(the ``crosshair_layer`` fixture of ``conftest.py`` adds the line for a test's duration)."""

from __future__ import annotations

import cv2

from app.render import Layer, View
from tracker import Params
from tracker.geometry import image_centre

COLOUR = (0, 255, 128)  # spring green: no other layer draws it


def _square(v: View) -> None:
    """The region of fixation, filled, over everything else."""
    c = v.canvas
    cx, cy = image_centre(c.w, c.h)
    half = v.params.fixation_region / 2.0
    x0, y0 = c.pt(cx - half, cy - half)
    x1, y1 = c.pt(cx + half, cy + half)
    cv2.rectangle(c.out, (x0, y0), (x1 - 1, y1 - 1), COLOUR, -1)


def _legend(p: Params) -> str:
    return f"spring green: the {p.fixation_region}x{p.fixation_region} region of fixation, filled"


LAYER = Layer("crosshair", _legend, z=100, cameras=("dominant", "nondominant"), over=_square)
