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

import numpy as np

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


def fovea_bounds(width: int, height: int, fraction: float = 0.5) -> tuple[int, int, int, int]:
    """Fovea rectangle ``(x0, y0, x1, y1)``, end-exclusive, centred in the image."""
    fw = max(1, int(round(width * fraction)))
    fh = max(1, int(round(height * fraction)))
    x0 = (width - fw) // 2
    y0 = (height - fh) // 2
    return x0, y0, x0 + fw, y0 + fh


def foveate(
    motion: np.ndarray,
    *,
    fovea_fraction: float = 0.5,
    block: int = 4,
    fraction: float = 0.5,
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
    binary = (motion != 0).astype(np.uint8)

    fy, fx = np.nonzero(binary[fy0:fy1, fx0:fx1])
    fx = fx.astype(np.int32) + fx0
    fy = fy.astype(np.int32) + fy0

    if block > 1:
        pad_l = fx0 % block
        pad_t = fy0 % block
        pw = -(-(w + pad_l) // block) * block
        ph = -(-(h + pad_t) // block) * block
        padded = np.zeros((ph, pw), np.uint8)
        padded[pad_t : pad_t + h, pad_l : pad_l + w] = binary
        padded[pad_t + fy0 : pad_t + fy1, pad_l + fx0 : pad_l + fx1] = 0
        sums = padded.reshape(ph // block, block, pw // block, block).sum(axis=(1, 3))
        cy, cx = np.nonzero(sums >= fraction * block * block)
        cx0 = cx.astype(np.int32) * block - pad_l
        cy0 = cy.astype(np.int32) * block - pad_t
        # Cells wholly inside the fovea were zeroed above; the grid is aligned to it.
    else:
        cx0 = cy0 = np.zeros(0, np.int32)

    n_f = fx.size
    n_c = cx0.size
    top = np.concatenate([fy, cy0])
    left = np.concatenate([fx, cx0])
    order = np.lexsort((left, top))
    half = (block - 1) / 2.0
    x = np.concatenate([fx.astype(np.float64), cx0 + half])[order]
    y = np.concatenate([fy.astype(np.float64), cy0 + half])[order]
    weight = np.concatenate([np.ones(n_f, np.int32), np.full(n_c, block * block, np.int32)])
    rect = np.empty((n_f + n_c, 4), np.int32)
    rect[:n_f, 0] = fx
    rect[:n_f, 1] = fy
    rect[:n_f, 2] = fx
    rect[:n_f, 3] = fy
    rect[n_f:, 0] = cx0
    rect[n_f:, 1] = cy0
    rect[n_f:, 2] = cx0 + block - 1
    rect[n_f:, 3] = cy0 + block - 1
    return MovingElements(x=x, y=y, weight=weight[order], rect=rect[order])
