"""Clustering moving pixels into classes (section 2.2.2, eq. 2).

The scan is sequential by nature (a class's centroid is refreshed only in case 3), so it is
compiled with numba; it gives exactly the classes of the paper's procedure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .fovea import MovingElements

__all__ = ["ClassSet", "classes"]


@dataclass(frozen=True)
class ClassSet:
    """Classes of one frame (section 2.2.2).

    Attributes
    ----------
    centroid : (n, 2) float64
        ``(x, y)`` recomputed from the members at the end of the scan.
    npix : (n,) int64
        #pix(class): 1 per fovea pixel, 16 per periphery cell.
    rect : (n, 4) int64
        Smallest enclosing rectangle ``x0, y0, x1, y1`` (inclusive).
    area : (n,) int64
        Area of the rectangle in pixels.
    density : (n,) float64
        dens(class) = #pix / area.
    member : (N,) int64
        Class index of each moving element, in the elements' order.
    """

    centroid: np.ndarray
    npix: np.ndarray
    rect: np.ndarray
    area: np.ndarray
    density: np.ndarray
    member: np.ndarray

    def __len__(self) -> int:
        return int(self.npix.shape[0])


@njit(cache=True, nogil=True)
def _nearest(x, y, cx, cy, nc, l2):  # pragma: no cover - compiled
    """Index of the class whose centroid is nearest and within sqrt(l2) (eq. 2), or -1."""
    best = -1
    bd = l2
    for k in range(nc):
        dx = x - cx[k]
        dy = y - cy[k]
        d = dx * dx + dy * dy
        if d <= bd and (best < 0 or d < bd):
            best = k
            bd = d
    return best


@njit(cache=True, nogil=True)
def _scan(ex, ey, ew, erect, l_d):  # pragma: no cover - compiled
    n = ex.shape[0]
    cx = np.empty(n)
    cy = np.empty(n)
    sx = np.empty(n)
    sy = np.empty(n)
    npix = np.empty(n, np.int64)
    rect = np.empty((n, 4), np.int64)
    member = np.empty(n, np.int64)
    l2 = l_d * l_d
    nc = 0
    dirty = False
    for i in range(n):
        x = ex[i]
        y = ey[i]
        best = _nearest(x, y, cx, cy, nc, l2)
        if best < 0 and dirty:
            # case 3: recompute every centroid from its members and try again
            for k in range(nc):
                cx[k] = sx[k] / npix[k]
                cy[k] = sy[k] / npix[k]
            dirty = False
            best = _nearest(x, y, cx, cy, nc, l2)
        w = ew[i]
        if best < 0:
            # case 1: a new class seeded by this element
            cx[nc] = x
            cy[nc] = y
            sx[nc] = x * w
            sy[nc] = y * w
            npix[nc] = w
            for c in range(4):
                rect[nc, c] = erect[i, c]
            member[i] = nc
            nc += 1
        else:
            # case 2: the nearest class within L_d takes it; its centroid is not updated
            sx[best] += x * w
            sy[best] += y * w
            npix[best] += w
            if erect[i, 0] < rect[best, 0]:
                rect[best, 0] = erect[i, 0]
            if erect[i, 1] < rect[best, 1]:
                rect[best, 1] = erect[i, 1]
            if erect[i, 2] > rect[best, 2]:
                rect[best, 2] = erect[i, 2]
            if erect[i, 3] > rect[best, 3]:
                rect[best, 3] = erect[i, 3]
            member[i] = best
            dirty = True
    cent = np.empty((nc, 2))
    area = np.empty(nc, np.int64)
    density = np.empty(nc)
    for k in range(nc):
        cent[k, 0] = sx[k] / npix[k]
        cent[k, 1] = sy[k] / npix[k]
        area[k] = (rect[k, 2] - rect[k, 0] + 1) * (rect[k, 3] - rect[k, 1] + 1)
        density[k] = npix[k] / area[k]
    return cent, npix[:nc].copy(), rect[:nc].copy(), area, density, member


def classes(elements: MovingElements, l_d: float) -> ClassSet:
    """Cluster moving elements into classes by the sequential scan of section 2.2.2 (eq. 2).

    Parameters
    ----------
    elements : MovingElements
        Moving pixels and periphery cells in raster order (:func:`tracker.fovea.foveate`).
    l_d : float
        Distance threshold L_d in full-resolution pixels (eq. 2).

    Returns
    -------
    ClassSet

    Notes
    -----
    For each element c in order: case 2, the class whose (possibly stale) centroid is
    nearest and within L_d takes c (#pix += weight, rectangle grows, centroid unchanged);
    case 3, if none is within L_d, every centroid is recomputed from its members and the search
    repeated; case 1, otherwise c seeds a new class. Ties go to the older class. Recomputing
    when no class changed since the last recomputation is skipped: it would give the same
    centroids. Centroids are recomputed at the end.

    References
    ----------
    Section 2.2.2, eq. 2; Fairhurst (1988).
    """
    if not l_d > 0:
        raise ValueError(f"l_d must be positive; got {l_d}")
    if len(elements) == 0:
        return ClassSet(
            centroid=np.zeros((0, 2)),
            npix=np.zeros(0, np.int64),
            rect=np.zeros((0, 4), np.int64),
            area=np.zeros(0, np.int64),
            density=np.zeros(0),
            member=np.zeros(0, np.int64),
        )
    cent, npix, rect, area, density, member = _scan(
        elements.x,
        elements.y,
        elements.weight.astype(np.int64),
        elements.rect.astype(np.int64),
        float(l_d),
    )
    return ClassSet(centroid=cent, npix=npix, rect=rect, area=area, density=density, member=member)
