"""Layers ``fovea``, ``fixation`` and ``test_window``: the image regions the tracker works in
(section 2.1's fovea, section 2.5's region of fixation, section 4's test window)."""

from __future__ import annotations

from tracker import Params
from tracker.fovea import fovea_bounds
from tracker.geometry import image_centre

from ..layer import Layer, View
from ..marks import dashed_rect


def _fovea(v: View) -> None:
    c = v.canvas
    fx0, fy0, fx1, fy1 = fovea_bounds(c.w, c.h, v.params.fovea_fraction)
    s = c.s
    dashed_rect(c.out, (int(fx0 * s), int(fy0 * s)), (int(fx1 * s) - 1, int(fy1 * s) - 1))


def _test_window(v: View) -> None:
    c = v.canvas
    cx, cy = image_centre(c.w, c.h)
    c.square(cx, cy, v.params.test_window, (255, 255, 255))


def _fixation(v: View) -> None:
    c = v.canvas
    cx, cy = image_centre(c.w, c.h)
    c.square(cx, cy, v.params.fixation_region, (0, 0, 0), 2)


def _fovea_legend(p: Params) -> str:
    cell = f"{p.periphery_block}x{p.periphery_block}"
    return f"grey dashed: fovea (full resolution; periphery in {cell} cells)"


FOVEA = Layer("fovea", _fovea_legend, z=1, under=_fovea)
FIXATION = Layer(
    "fixation",
    lambda p: f"black square: {p.fixation_region}x{p.fixation_region} region of fixation",
    z=3,
    under=_fixation,
)
TEST_WINDOW = Layer(
    "test_window",
    lambda p: f"white square: {p.test_window}x{p.test_window} test window of the lock-on metric",
    z=2,
    cameras=("dominant", "nondominant"),
    under=_test_window,
)
