"""Drawing a frame's result onto its images (for the console and the MJPEG streams).

Pure drawing: every mark is read from a :class:`tracker.FrameResult` and the parameters'
window sizes; nothing here computes any part of the tracker.

Display convention of the paper (section 4): the pair is shown non-dominant | dominant
(right camera | left camera).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from tracker import FrameResult, Params, Target
from tracker.fovea import fovea_bounds
from tracker.geometry import image_centre

__all__ = ["LAYERS", "legend", "render_view", "to_jpeg", "draw_frame_code", "read_frame_code"]

LAYERS = (
    "fovea",
    "fixation",
    "test_window",
    "moving",
    "targets",
    "tags",
    "centroids",
    "velocity",
    "epipolar",
    "registered",
)
"""Overlay layers, each toggled on its own."""


def legend(params: Params) -> dict[str, str]:
    """What each layer draws, with the sizes ``params`` gives them (one home: Params)."""
    p = params
    cell = f"{p.periphery_block}x{p.periphery_block}"
    return {
        "fovea": f"grey dashed: fovea (full resolution; periphery in {cell} cells)",
        "fixation": f"black square: {p.fixation_region}x{p.fixation_region} region of fixation",
        "test_window": (
            f"white square: {p.test_window}x{p.test_window} test window of the lock-on metric"
        ),
        "moving": "yellow: moving pixels (fovea) and periphery cells",
        "targets": "boxes: targets (green tracked, cyan selected not tracked, orange others)",
        "tags": "tags: selected white on black, others inverted (the paper's convention)",
        "centroids": "+ raw centroid, o filtered centroid (eq. 14)",
        "velocity": "line: image velocity over 0.2 s",
        "epipolar": f"non-dominant: blue band = epipolar search band ({p.band_rows} rows)",
        "registered": "non-dominant: magenta + registered point, red x void disparity",
    }


_GREEN = (60, 220, 60)
_CYAN = (40, 220, 230)
_ORANGE = (255, 150, 40)
_YELLOW = (250, 230, 40)
_MAGENTA = (255, 60, 255)
_RED = (255, 40, 40)
_BLUE = (70, 110, 255)


def render_view(
    image: np.ndarray,
    result: FrameResult | None,
    params: Params,
    *,
    camera: str = "dominant",
    layers: Iterable[str] = LAYERS,
    scale: int = 2,
    label: str | None = None,
) -> np.ndarray:
    """RGB image (``scale`` x the source) with the chosen overlay layers drawn.

    Parameters
    ----------
    image : (H, W) uint8
        The camera's grey image.
    result : FrameResult or None
        The tracker's result for this pair (None: the image alone).
    params : Params
        For the sizes of the fixation region, test window, registration band.
    camera : "dominant" or "nondominant"
    layers : iterable of str
        Subset of :data:`LAYERS`.
    scale : int
        Integer up-scaling (nearest neighbour) so that marks are readable.
    label : str, optional
        Text drawn in the top-left corner (e.g. the frame number).
    """
    on = set(layers)
    c = _Canvas.of(image, scale)
    cx, cy = image_centre(c.w, c.h)
    dominant = camera == "dominant"
    if result is not None and "moving" in on and dominant and result.moving_xy.shape[0]:
        _moving(c, result)
    if "fovea" in on and dominant:
        fx0, fy0, fx1, fy1 = fovea_bounds(c.w, c.h, params.fovea_fraction)
        s = c.s
        _dashed_rect(c.out, (int(fx0 * s), int(fy0 * s)), (int(fx1 * s) - 1, int(fy1 * s) - 1))
    if "test_window" in on:
        c.square(cx, cy, params.test_window, (255, 255, 255))
    if "fixation" in on and dominant:
        c.square(cx, cy, params.fixation_region, (0, 0, 0), 2)
    if result is None:
        _label(c.out, label)
        return c.out
    if "epipolar" in on and not dominant and result.tracked is not None:
        _epipolar_band(c, result.tracked.centroid[1], params.band_rows)
    for tg in result.targets:
        if dominant:
            _dominant_target(c, tg, _target_colour(result, tg.id), on, result.selected_id)
        else:
            _registered_target(c, tg, on, result)
    if dominant and "centroids" in on and result.filtered_centroid is not None:
        cv2.circle(c.out, c.pt(*result.filtered_centroid), 5, _GREEN, 1, cv2.LINE_AA)
    _label(c.out, label)
    return c.out


@dataclass
class _Canvas:
    """The up-scaled RGB image being drawn on, and source-pixel to image-pixel mapping."""

    out: np.ndarray
    scale: int
    w: int
    h: int

    @classmethod
    def of(cls, image: np.ndarray, scale: int) -> _Canvas:
        h, w = image.shape
        big = cv2.resize(image, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
        return cls(cv2.cvtColor(big, cv2.COLOR_GRAY2RGB), scale, w, h)

    @property
    def s(self) -> float:
        return float(self.scale)

    def pt(self, x: float, y: float) -> tuple[int, int]:
        """The image pixel of source pixel (x, y)."""
        s = self.s
        return int(round((x + 0.5) * s)), int(round((y + 0.5) * s))

    def square(self, cx: float, cy: float, side: float, color: Any, thick: int = 1) -> None:
        """A square of ``side`` source pixels centred on (cx, cy)."""
        s, half = self.s, side / 2.0
        x0, y0 = int(round((cx - half + 0.5) * s)), int(round((cy - half + 0.5) * s))
        x1, y1 = int(round((cx + half + 0.5) * s)) - 1, int(round((cy + half + 0.5) * s)) - 1
        cv2.rectangle(self.out, (x0, y0), (x1, y1), color, thick)


def _moving(c: _Canvas, result: FrameResult) -> None:
    """Layer ``moving``: moving pixels of the fovea, periphery cells as squares (60 %)."""
    overlay = c.out.copy()
    s, scale = c.s, c.scale
    for (x, y), wt in zip(result.moving_xy, result.moving_weight, strict=True):
        if wt == 1:
            x0, y0 = int(x * s), int(y * s)
            overlay[y0 : y0 + scale, x0 : x0 + scale] = _YELLOW
        else:
            half = (np.sqrt(wt) - 1) / 2.0
            cv2.rectangle(overlay, c.pt(x - half, y - half), c.pt(x + half, y + half), _YELLOW, 1)
    cv2.addWeighted(overlay, 0.6, c.out, 0.4, 0, dst=c.out)


def _epipolar_band(c: _Canvas, ty: float, band_rows: float) -> None:
    """Layer ``epipolar``: the registration's search band around row ``ty`` (25 %)."""
    s, half = c.s, band_rows / 2.0
    band = c.out.copy()
    cv2.rectangle(
        band,
        (0, int((ty - half + 0.5) * s)),
        (c.w * c.scale - 1, int((ty + half + 0.5) * s)),
        _BLUE,
        -1,
    )
    cv2.addWeighted(band, 0.25, c.out, 0.75, 0, dst=c.out)


def _target_colour(result: FrameResult, target_id: int) -> tuple[int, int, int]:
    if target_id == result.tracked_id:
        return _GREEN
    if target_id == result.selected_id:
        return _CYAN
    return _ORANGE


def _dominant_target(
    c: _Canvas, tg: Target, color: Any, on: set[str], selected_id: int | None
) -> None:
    """Layers ``targets``, ``centroids``, ``velocity`` and ``tags`` of one target."""
    x0, y0, x1, y1 = tg.bbox
    if "targets" in on:
        cv2.rectangle(c.out, c.pt(x0 - 0.5, y0 - 0.5), c.pt(x1 + 0.5, y1 + 0.5), color, 1)
    if "centroids" in on:
        cv2.drawMarker(c.out, c.pt(*tg.centroid), color, cv2.MARKER_CROSS, 8, 1)
    if "velocity" in on:
        vx, vy = tg.velocity
        a = c.pt(*tg.centroid)
        b = c.pt(tg.centroid[0] + 0.2 * vx, tg.centroid[1] + 0.2 * vy)
        cv2.line(c.out, a, b, color, 1, cv2.LINE_AA)
    if "tags" in on:
        _tag(c.out, str(tg.id), c.pt(x0 - 0.5, y0 - 0.5), tg.id == selected_id)


def _registered_target(c: _Canvas, tg: Target, on: set[str], result: FrameResult) -> None:
    """Layers ``registered`` and ``tags`` of one target on the non-dominant image."""
    if "registered" not in on:
        return
    reg = tg.registered
    if reg is not None:
        cv2.drawMarker(c.out, c.pt(*reg), _MAGENTA, cv2.MARKER_CROSS, 10, 2)
        if "tags" in on:
            _tag(c.out, str(tg.id), c.pt(reg[0] + 3, reg[1] - 10), tg.id == result.selected_id)
    elif tg.id == result.tracked_id:
        cv2.drawMarker(c.out, c.pt(*tg.centroid), _RED, cv2.MARKER_TILTED_CROSS, 10, 2)


CODE_BITS = 16
CODE_CELL = 8  # px: one bit is an 8x8 cell (one JPEG block), black 0 / white 1


def _code_origin(rgb: np.ndarray) -> tuple[int, int]:
    """Top-left (x0, y0) of the frame code: bottom-right, on the 8-pixel grid."""
    h, w = rgb.shape[:2]
    return (w - CODE_BITS * CODE_CELL) // CODE_CELL * CODE_CELL, (
        h - CODE_CELL
    ) // CODE_CELL * CODE_CELL


def draw_frame_code(rgb: np.ndarray, number: int) -> np.ndarray:
    """Write ``number`` (mod 2**16) into the bottom-right corner as 16 black/white cells.

    A machine-readable frame number for measuring frame-to-screen latency: a page reads it
    back from the displayed image (a canvas ``getImageData``). The cells sit on the 8-pixel
    JPEG grid, so quality-85 JPEG keeps every cell's mean far from the 128 threshold.
    Bit order: most significant first, left to right. Draws in place and returns ``rgb``.
    """
    x0, y0 = _code_origin(rgb)
    if x0 < 0 or y0 < 0:
        h, w = rgb.shape[:2]
        raise ValueError(f"image {w}x{h} too small for a {CODE_BITS}-cell frame code")
    n = int(number) % (1 << CODE_BITS)
    for i in range(CODE_BITS):
        bit = (n >> (CODE_BITS - 1 - i)) & 1
        x = x0 + i * CODE_CELL
        rgb[y0 : y0 + CODE_CELL, x : x + CODE_CELL] = 255 if bit else 0
    return rgb


def read_frame_code(rgb: np.ndarray) -> int:
    """The number :func:`draw_frame_code` wrote (mean of each cell's centre vs 128)."""
    x0, y0 = _code_origin(rgb)
    n = 0
    for i in range(CODE_BITS):
        x = x0 + i * CODE_CELL
        cell = rgb[y0 + 2 : y0 + CODE_CELL - 2, x + 2 : x + CODE_CELL - 2]
        n = (n << 1) | int(cell.mean() > 128)
    return n


def to_jpeg(rgb: np.ndarray, quality: int = 85) -> bytes:
    """JPEG bytes of an RGB image."""
    ok, buf = cv2.imencode(
        ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
    )
    if not ok:
        raise ValueError("JPEG encoding failed")
    return buf.tobytes()


def _tag(img: np.ndarray, text: str, org: tuple[int, int], selected: bool) -> None:
    # selected: white on black; others inverted (black on white), as in the paper
    fg, bg = ((255, 255, 255), (0, 0, 0)) if selected else ((0, 0, 0), (255, 255, 255))
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.35, 1)
    x, y = max(org[0], 0), max(org[1] - th - 3, 0)
    cv2.rectangle(img, (x, y), (x + tw + 2, y + th + base + 1), bg, -1)
    cv2.putText(img, text, (x + 1, y + th + 1), cv2.FONT_HERSHEY_SIMPLEX, 0.35, fg, 1, cv2.LINE_AA)


def _label(img: np.ndarray, text: str | None) -> None:
    if not text:
        return
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
    cv2.rectangle(img, (2, 2), (8 + tw, 8 + th + base), (0, 0, 0), -1)
    cv2.putText(
        img, text, (5, 5 + th), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA
    )


def _dashed_rect(img: np.ndarray, p0: tuple[int, int], p1: tuple[int, int]) -> None:
    color = (150, 150, 150)
    x0, y0 = p0
    x1, y1 = p1
    for x in range(x0, x1, 8):
        cv2.line(img, (x, y0), (min(x + 4, x1), y0), color, 1)
        cv2.line(img, (x, y1), (min(x + 4, x1), y1), color, 1)
    for y in range(y0, y1, 8):
        cv2.line(img, (x0, y), (x0, min(y + 4, y1)), color, 1)
        cv2.line(img, (x1, y), (x1, min(y + 4, y1)), color, 1)
