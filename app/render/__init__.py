"""Overlays: a frame's result drawn onto its images, layer by layer from one registry.

- :mod:`~app.render.layer`: what a layer is (name, legend from Params, drawing passes);
- :mod:`~app.render.layers`: the layers, one module per theme;
- :mod:`~app.render.registry`: :data:`OVERLAYS`, the layers every user reads (the console's
  toggles and legend, ``?layers=`` of the streams, ``GET /api/meta``);
- :mod:`~app.render.draw`: :func:`render_view`, JPEG, the frame code.
"""

from .draw import draw_frame_code, legend, read_frame_code, render_view, to_jpeg
from .layer import Canvas, Layer, View
from .registry import OVERLAYS, LayerRegistry

__all__ = [
    "Canvas",
    "Layer",
    "LayerRegistry",
    "OVERLAYS",
    "View",
    "draw_frame_code",
    "legend",
    "read_frame_code",
    "render_view",
    "to_jpeg",
]
