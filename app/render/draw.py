"""Drawing a frame's result onto its images (for the console and the MJPEG streams).

Pure drawing: every mark is read from a :class:`tracker.FrameResult` and the parameters'
window sizes; nothing here computes any part of the tracker. The layers are those of
:data:`app.render.registry.OVERLAYS`.

Display convention of the paper (section 4): the pair is shown non-dominant | dominant
(right camera | left camera).
"""

from __future__ import annotations

from collections.abc import Iterable

import cv2
import numpy as np

from tracker import FrameResult, Params

from .layer import Canvas, View
from .marks import label as _label
from .registry import OVERLAYS, LayerRegistry

__all__ = ["legend", "render_view", "to_jpeg", "draw_frame_code", "read_frame_code"]


def legend(params: Params) -> dict[str, str]:
    """What each layer of :data:`OVERLAYS` draws, with the sizes ``params`` gives them."""
    return OVERLAYS.legend(params)


def render_view(
    image: np.ndarray,
    result: FrameResult | None,
    params: Params,
    *,
    camera: str = "dominant",
    layers: Iterable[str] | None = None,
    scale: int = 2,
    label: str | None = None,
    registry: LayerRegistry = OVERLAYS,
) -> np.ndarray:
    """RGB image (``scale`` x the source) with the chosen overlay layers drawn.

    Parameters
    ----------
    image : (H, W) uint8
        The camera's grey image.
    result : FrameResult or None
        The tracker's result for this pair (None: the image alone, with the regions).
    params : Params
        For the sizes of the fixation region, test window, registration band.
    camera : "dominant" or "nondominant"
    layers : iterable of str, optional
        Names of ``registry``'s layers (default: all of them).
    scale : int
        Integer up-scaling (nearest neighbour) so that marks are readable.
    label : str, optional
        Text drawn in the top-left corner (e.g. the frame number).
    registry : LayerRegistry
        The layers known (default :data:`app.render.registry.OVERLAYS`).

    Notes
    -----
    Three passes (:mod:`app.render.layer`): every layer's ``under``, then each target with
    every layer's ``target``, then every layer's ``over``; within a pass in ``z`` order.
    """
    names = registry.names() if layers is None else tuple(layers)
    view = View(Canvas.of(image, scale), result, params, camera, frozenset(names))
    drawing = registry.drawing(names, camera)
    _label(view.canvas.out, label)  # first: a target's tag is drawn over it, never under
    for layer in drawing:
        if layer.under is not None:
            layer.under(view)
    if result is not None:
        for tg in result.targets:
            for layer in drawing:
                if layer.target is not None:
                    layer.target(view, tg)
        for layer in drawing:
            if layer.over is not None:
                layer.over(view)
    return view.canvas.out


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
