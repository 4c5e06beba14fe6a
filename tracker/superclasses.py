"""Clustering classes into superclasses and target formation (section 2.2.3, eq. 3, App. A).

Appendix A passes over the pairs ``i < j`` of classes; when ``C(c_i, c_j)`` holds, ``c_j``
joins the superclass of ``c_i`` and superclasses that the pair links are merged; a class that
links with nobody forms a superclass alone. The result is the partition of the classes into
the connected components of the graph whose edges are the pairs ``i < j`` with
``C(c_i, c_j)`` true, which is what :func:`superclasses` computes (union-find over the same
pass). Note that C is not symmetric: the density condition is relative to ``dens(c_i)``
of the earlier class of the pair.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .classes import ClassSet

__all__ = ["Segments", "merge_criterion", "superclasses"]


@dataclass(frozen=True)
class Segments:
    """Targets of one frame before identities are given (section 2.2.3).

    Attributes
    ----------
    centroid : (n, 2) float64
        #pix-weighted mean of the member classes' centroids.
    npix : (n,) int64
        Sum of the member classes' #pix.
    density : (n,) float64
        #pix-weighted mean of the member classes' densities.
    rect : (n, 4) int64
        Union of the member classes' rectangles (for display).
    of_class : (n_classes,) int64
        Target index of each class.
    """

    centroid: np.ndarray
    npix: np.ndarray
    density: np.ndarray
    rect: np.ndarray
    of_class: np.ndarray

    def __len__(self) -> int:
        return int(self.npix.shape[0])

    def largest(self, n: int) -> Segments:
        """The ``n`` targets with the most #pix, in their order (ties: the first), the other
        classes mapped to -1 (no target); ``self`` if it has ``n`` or fewer."""
        if len(self) <= n:
            return self
        keep = np.sort(np.argsort(-self.npix, kind="stable")[:n])
        new = np.full(len(self), -1, np.int64)
        new[keep] = np.arange(keep.shape[0])
        mapped = np.where(self.of_class >= 0, new[np.maximum(self.of_class, 0)], -1)
        return Segments(
            centroid=self.centroid[keep],
            npix=self.npix[keep],
            density=self.density[keep],
            rect=self.rect[keep],
            of_class=mapped,
        )


def merge_criterion(
    ci: tuple[float, float],
    cj: tuple[float, float],
    npix_i: float,
    npix_j: float,
    dens_i: float,
    dens_j: float,
    l_d: float,
    factor: float,
    ratio: float,
) -> bool:
    """The merge criterion C(c_i, c_j) of eq. 3.

    ``|c_i - c_j| <= factor * L_d`` AND
    ``(dens_i #pix_i + dens_j #pix_j) / (#pix_i + #pix_j) >= ratio * dens_i``.
    """
    dx = ci[0] - cj[0]
    dy = ci[1] - cj[1]
    near = dx * dx + dy * dy <= (factor * l_d) ** 2
    merged = (dens_i * npix_i + dens_j * npix_j) / (npix_i + npix_j)
    return bool(near and merged >= ratio * dens_i)


@njit(cache=True, nogil=True)
def _components(cent, npix, dens, lim2, ratio):  # pragma: no cover - compiled
    n = cent.shape[0]
    parent = np.arange(n)
    for i in range(n):
        for j in range(i + 1, n):
            dx = cent[i, 0] - cent[j, 0]
            dy = cent[i, 1] - cent[j, 1]
            if dx * dx + dy * dy > lim2:
                continue
            merged = (dens[i] * npix[i] + dens[j] * npix[j]) / (npix[i] + npix[j])
            if merged < ratio * dens[i]:
                continue
            a = i
            while parent[a] != a:
                a = parent[a]
            b = j
            while parent[b] != b:
                b = parent[b]
            if a != b:
                if a < b:
                    parent[b] = a
                else:
                    parent[a] = b
    # label components in order of their smallest class index
    label = np.full(n, -1, np.int64)
    of_class = np.empty(n, np.int64)
    count = 0
    for i in range(n):
        r = i
        while parent[r] != r:
            r = parent[r]
        if label[r] < 0:
            label[r] = count
            count += 1
        of_class[i] = label[r]
    return of_class, count


def superclasses(
    cls: ClassSet,
    l_d: float,
    *,
    factor: float,
    ratio: float,
) -> Segments:
    """Merge nearby, similarly dense classes into targets (section 2.2.3, eq. 3, Appendix A).

    Parameters
    ----------
    cls : ClassSet
        Classes from :func:`tracker.classes.classes`.
    l_d : float
        L_d of eq. 2; classes merge within ``factor * l_d``.
    factor : float
        2.5 in eq. 3.
    ratio : float
        2/3 in eq. 3.

    Returns
    -------
    Segments
        One target per non-empty superclass, numbered by their first class. Per target:
        #pix = sum, dens = #pix-weighted mean of class densities, centroid = #pix-weighted
        mean of class centroids (Appendix A).

    References
    ----------
    Section 2.2.3, eq. 3 and Appendix A.
    """
    n = len(cls)
    if n == 0:
        return Segments(
            centroid=np.zeros((0, 2)),
            npix=np.zeros(0, np.int64),
            density=np.zeros(0),
            rect=np.zeros((0, 4), np.int64),
            of_class=np.zeros(0, np.int64),
        )
    of_class, count = _components(
        cls.centroid,
        cls.npix.astype(np.float64),
        cls.density,
        float((factor * l_d) ** 2),
        float(ratio),
    )
    cent, npix, dens, rect = _aggregate(
        of_class,
        count,
        cls.npix.astype(np.float64),
        cls.centroid,
        cls.density,
        cls.rect.astype(np.int64),
    )
    return Segments(centroid=cent, npix=npix, density=dens, rect=rect, of_class=of_class)


@njit(cache=True, nogil=True)
def _aggregate(of_class, count, w, cent, dens, crect):  # pragma: no cover - compiled
    """Appendix A's target formation: sums and #pix-weighted means per superclass."""
    npix = np.zeros(count)
    sx = np.zeros(count)
    sy = np.zeros(count)
    sd = np.zeros(count)
    rect = np.empty((count, 4), np.int64)
    seen = np.zeros(count, np.bool_)
    for i in range(of_class.shape[0]):
        k = of_class[i]
        npix[k] += w[i]
        sx[k] += w[i] * cent[i, 0]
        sy[k] += w[i] * cent[i, 1]
        sd[k] += w[i] * dens[i]
        if not seen[k]:
            seen[k] = True
            for c in range(4):
                rect[k, c] = crect[i, c]
        else:
            rect[k, 0] = min(rect[k, 0], crect[i, 0])
            rect[k, 1] = min(rect[k, 1], crect[i, 1])
            rect[k, 2] = max(rect[k, 2], crect[i, 2])
            rect[k, 3] = max(rect[k, 3], crect[i, 3])
    out = np.empty((count, 2))
    for k in range(count):
        out[k, 0] = sx[k] / npix[k]
        out[k, 1] = sy[k] / npix[k]
        sd[k] = sd[k] / npix[k]
    return out, npix.astype(np.int64), sd, rect
