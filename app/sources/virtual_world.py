"""The world of a virtual head (:mod:`app.sources.virtual`): the head's limits over it, a
still image as a world, homography helpers and the checks of the source's options."""

from __future__ import annotations

import math

import numpy as np

from tracker.sim.head import HeadLimits

from .base import SourceError

__all__ = ["world_limits", "apply_homography", "pixel_scale", "ImageWorld", "check_options"]


def world_limits(
    world_size: tuple[int, int], size: tuple[int, int], f_u: float, base: HeadLimits | None = None
) -> HeadLimits:
    """Head limits whose angle ranges keep a crop window inside the world.

    Parameters
    ----------
    world_size, size : (width, height)
        World image (at the tracker's focal length) and tracker image.
    f_u : float
        Focal length (px).
    base : HeadLimits, optional
        Speeds and acceleration to keep (defaults of :class:`HeadLimits`).
    """
    base = base if base is not None else HeadLimits()
    ww, wh = world_size
    w, h = size
    verg = max(0.5, math.degrees(math.atan(max(0.0, (ww - w) / 2.0) / f_u)))
    tilt = max(0.5, math.degrees(math.atan(max(0.0, (wh - h) / 2.0) / f_u)))
    return HeadLimits(
        tilt_min_deg=-tilt,
        tilt_max_deg=tilt,
        verg_min_deg=-verg,
        verg_max_deg=verg,
        pursuit_speed_deg=base.pursuit_speed_deg,
        ballistic_speed_deg=base.ballistic_speed_deg,
        accel_deg=base.accel_deg,
    )


def apply_homography(hom: np.ndarray, x: float, y: float) -> tuple[float, float]:
    """The point ``(x, y)`` mapped by a homography."""
    p = hom @ np.array([x, y, 1.0])
    return float(p[0] / p[2]), float(p[1] / p[2])


def pixel_scale(ss: int) -> np.ndarray:
    """Image pixel -> canvas pixel of a canvas ``ss`` times finer (pixel centres kept)."""
    return np.array([[ss, 0.0, 0.5 * ss - 0.5], [0.0, ss, 0.5 * ss - 0.5], [0.0, 0.0, 1.0]])


class ImageWorld:
    """A still world: one image, the same at every frame."""

    def __init__(self, img: np.ndarray, fps: float) -> None:
        self.img = img
        self.fps = float(fps)
        self.n_frames: int | None = None

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def get(self, index: int) -> tuple[np.ndarray, float, int]:
        return self.img, index / self.fps, 0


def check_options(
    width: int,
    height: int,
    scale: float,
    disparity: float,
    projection: str,
    fps: float | None,
    optical_offset: float,
    distance: float,
    lens_blur: float,
) -> None:
    """SourceError naming the first option of :class:`VirtualHeadSource` out of range."""
    if width < 8 or height < 8:
        raise SourceError(f"image size must be at least 8 x 8; got {width} x {height}")
    if not (math.isfinite(scale) and scale > 0.0):
        raise SourceError(f"scale must be a positive number; got {scale!r}")
    if not math.isfinite(disparity):
        raise SourceError("disparity must be finite")
    if projection not in ("rotation", "crop"):
        raise SourceError(f"projection must be 'rotation' or 'crop'; got {projection!r}")
    if fps is not None and not (math.isfinite(fps) and fps > 0.0):
        raise SourceError(f"fps must be positive; got {fps!r}")
    if not (math.isfinite(optical_offset) and abs(optical_offset) <= 0.5):
        raise SourceError(f"optical_offset must be in [-0.5, 0.5] m; got {optical_offset!r}")
    if not (math.isfinite(distance) and 0.1 <= distance <= 1e4):
        raise SourceError(f"distance must be in [0.1, 10000] m; got {distance!r}")
    if not (math.isfinite(lens_blur) and 0.0 <= lens_blur <= 5.0):
        raise SourceError(f"lens_blur must be in [0, 5] px; got {lens_blur!r}")
