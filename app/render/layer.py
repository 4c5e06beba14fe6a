"""What an overlay layer is: a name, a legend built from Params, and its drawing.

A layer draws on a :class:`View` (the up-scaled image of one camera, the frame's result, the
parameters, the layers switched on) in up to three passes of :func:`app.render.render_view`:
``under`` (before any target: regions, bands, moving pixels), ``target`` (once per target, in
the result's order), ``over`` (after every target). Within a pass, layers draw in the order of
their ``z`` (lower first); the registry's order is the order they are listed in (toggles,
legend, ``?layers=``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from tracker import FrameResult, Params, Target

__all__ = ["Canvas", "View", "Layer", "CAMERAS"]

CAMERAS = ("dominant", "nondominant")


@dataclass
class Canvas:
    """The up-scaled RGB image being drawn on, and source-pixel to image-pixel mapping."""

    out: np.ndarray
    scale: int
    w: int
    h: int

    @classmethod
    def of(cls, image: np.ndarray, scale: int) -> Canvas:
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


@dataclass(frozen=True)
class View:
    """One camera's image being drawn: what every layer's drawing reads."""

    canvas: Canvas
    result: FrameResult | None
    params: Params
    camera: str
    on: frozenset[str]

    @property
    def dominant(self) -> bool:
        return self.camera == "dominant"


@dataclass(frozen=True)
class Layer:
    """An overlay layer (see the module docstring).

    Attributes
    ----------
    name : str
        The toggle's name, the key of the legend and of ``?layers=``.
    legend : callable
        ``legend(params) -> str``: what the layer draws, with the sizes ``params`` gives.
    z : float
        Drawing order within a pass (lower first).
    cameras : tuple of str
        The cameras it draws on.
    under, over : callable, optional
        ``draw(view)`` before and after the targets.
    target : callable, optional
        ``draw(view, target)`` for each target of the result.
    """

    name: str
    legend: Callable[[Params], str]
    z: float
    cameras: tuple[str, ...] = ("dominant",)
    under: Callable[[View], None] | None = None
    target: Callable[[View, Target], None] | None = None
    over: Callable[[View], None] | None = None

    def __post_init__(self) -> None:
        bad = [c for c in self.cameras if c not in CAMERAS]
        if bad or not self.cameras:
            raise ValueError(f"layer {self.name!r}: cameras must be among {list(CAMERAS)}")
