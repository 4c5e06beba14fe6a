"""Foveated motion image by subsampling (section 2.2.1).

Only the binary motion image is foveated: inside the central fovea it is kept at full
resolution; in the periphery each block of ``block x block`` pixels is averaged and
thresholded into one cell that stands for ``block**2`` pixels at the block centre.

Decisions: the fovea is the central ``fovea_fraction`` of each side (80 x 60 of 160 x 120);
the periphery grid is anchored at the fovea's top-left corner so that cells tile the fovea's
border exactly; cells cut by the image border are averaged over the whole block (missing
pixels count as still) and keep their whole 4 x 4 rectangle, so that dens <= 1 holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit

__all__ = ["MovingElements", "fovea_bounds", "foveate"]


@dataclass(frozen=True)
class MovingElements:
    """Moving pixels and periphery cells in raster order (the input of section 2.2.2).

    Attributes
    ----------
    x, y : (N,) float64
        Full-resolution coordinates (pixel, or the cell's block centre).
    weight : (N,) int32
        Pixels each element stands for: 1 in the fovea, ``block**2`` in the periphery.
    rect : (N, 4) int32
        Rectangle covered by the element ``x0, y0, x1, y1`` (inclusive; a border cell's may
        reach outside the image).
    """

    x: np.ndarray
    y: np.ndarray
    weight: np.ndarray
    rect: np.ndarray

    def __len__(self) -> int:
        return int(self.x.shape[0])

    @property
    def npix(self) -> int:
        return int(self.weight.sum())


def fovea_bounds(width: int, height: int, fraction: float) -> tuple[int, int, int, int]:
    """Fovea rectangle ``(x0, y0, x1, y1)``, end-exclusive, centred in the image."""
    fw = max(1, int(round(width * fraction)))
    fh = max(1, int(round(height * fraction)))
    x0 = (width - fw) // 2
    y0 = (height - fh) // 2
    return x0, y0, x0 + fw, y0 + fh


def foveate(
    motion: np.ndarray,
    *,
    fovea_fraction: float,
    block: int,
    fraction: float,
) -> MovingElements:
    """Foveate a binary motion image into moving elements (section 2.2.1).

    Parameters
    ----------
    motion : (H, W) uint8 array
        1 (or any non-zero) for a moving pixel.
    fovea_fraction : float
        Fovea side over image side (0.5: the paper's 80 x 60 of 160 x 120).
    block : int
        Periphery cell side (paper: 4).
    fraction : float
        A cell moves when the mean of its block is at least this (paper: thresholded mean).

    Returns
    -------
    MovingElements
        Sorted in raster order of each element's top-left pixel (row, then column).
    """
    if motion.ndim != 2:
        raise ValueError(f"motion must be a 2-D binary image; got shape {motion.shape}")
    h, w = motion.shape
    fx0, fy0, fx1, fy1 = fovea_bounds(w, h, fovea_fraction)
    binary = motion if motion.dtype == np.uint8 else (motion != 0).astype(np.uint8)
    need = fraction * block * block
    points = cv2.findNonZero(np.ascontiguousarray(binary))  # (x, y), raster order; or None
    points = _NO_POINTS if points is None else points.reshape(-1, 2)
    x, y, weight, rect = _foveate(points, h, w, fx0, fy0, fx1, fy1, max(block, 1), float(need))
    return MovingElements(x=x, y=y, weight=weight, rect=rect)


_NO_POINTS = np.zeros((0, 2), np.int32)


@njit(cache=True, nogil=True)
def _foveate(points, h, w, fx0, fy0, fx1, fy1, block, need):  # pragma: no cover - compiled
    """The elements of the moving pixels ``points`` ((x, y) rows, in raster order) of an
    h x w image: the fovea's pixels as they are, the periphery's counted per cell."""
    pad_l = fx0 % block
    pad_t = fy0 % block
    nbx = (w + pad_l + block - 1) // block
    nby = (h + pad_t + block - 1) // block
    sums = np.zeros((nby, nbx), np.int64)
    fovea = np.empty((points.shape[0], 2), np.int64)  # the fovea's points, in raster order
    n_f = 0
    for i in range(points.shape[0]):
        xx, yy = points[i, 0], points[i, 1]
        if fy0 <= yy < fy1 and fx0 <= xx < fx1:
            fovea[n_f, 0] = xx
            fovea[n_f, 1] = yy
            n_f += 1
        else:
            sums[(yy + pad_t) // block, (xx + pad_l) // block] += 1
    n_c = 0
    for by in range(nby):
        for bx in range(nbx):
            if sums[by, bx] >= need:
                n_c += 1
    n = n_f + n_c
    x = np.empty(n)
    y = np.empty(n)
    weight = np.empty(n, np.int32)
    rect = np.empty((n, 4), np.int32)
    half = (block - 1) / 2.0
    k = 0
    j = 0  # the next fovea point
    # raster order of each element's top-left pixel; a cell's top row is by*block - pad_t
    for row in range(-pad_t, h):
        cell_row = (row + pad_t) % block == 0
        by = (row + pad_t) // block
        bx = 0
        while True:
            # next cell of this row
            while cell_row and bx < nbx and sums[by, bx] < need:
                bx += 1
            has_cell = cell_row and bx < nbx
            # next fovea pixel of this row
            has_pix = j < n_f and fovea[j, 1] == row
            if not has_cell and not has_pix:
                break
            cx0 = bx * block - pad_l
            if has_pix and (not has_cell or fovea[j, 0] <= cx0):
                xx = fovea[j, 0]
                x[k] = xx
                y[k] = row
                weight[k] = 1
                rect[k, 0] = xx
                rect[k, 1] = row
                rect[k, 2] = xx
                rect[k, 3] = row
                j += 1
            else:
                x[k] = cx0 + half
                y[k] = row + half
                weight[k] = block * block
                rect[k, 0] = cx0
                rect[k, 1] = row
                rect[k, 2] = cx0 + block - 1
                rect[k, 3] = row + block - 1
                bx += 1
            k += 1
    return x, y, weight, rect
