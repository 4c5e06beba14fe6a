"""Correspondence of targets along the sequence and their velocity (section 2.3, eqs. 4-5).

Also the curvature of the SSD/SSP surface at its minimum (eq. 16, section 4): the Hessian's
eigenvectors are the directions of least and most uncertainty of the displacement.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .types import Uncertainty

__all__ = [
    "carried",
    "overlap_partner",
    "predicted_rect",
    "pad_for_patterns",
    "extract_window",
    "ssd_ssp_surface",
    "ssd_ssp",
    "correspond",
    "ssd_hessian",
    "hessian_uncertainty",
    "uncertainty_axes",
    "stabilised_velocity",
    "match_offset",
]


def pad_for_patterns(image: np.ndarray, search_size: int) -> np.ndarray:
    """Image as float32, padded by replication so every search area lies inside it."""
    pad = search_size // 2 + 1
    return cv2.copyMakeBorder(image.astype(np.float32), pad, pad, pad, pad, cv2.BORDER_REPLICATE)


def extract_window(
    padded: np.ndarray, centre: tuple[float, float], size: int, pad: int
) -> np.ndarray:
    """The ``size x size`` window of a padded image about the pixel nearest ``centre``."""
    x = int(math.floor(centre[0] + 0.5)) + pad
    y = int(math.floor(centre[1] + 0.5)) + pad
    h = size // 2
    hp, wp = padded.shape
    x = min(max(x, h), wp - h - 1)
    y = min(max(y, h), hp - h - 1)
    return padded[y - h : y + h + 1, x - h : x + h + 1]


def ssd_ssp_surface(r2: np.ndarray, search: np.ndarray) -> np.ndarray:
    """SSD/SSP for every offset of ``r2`` inside ``search`` (the bracket of eq. 4).

    Parameters
    ----------
    r2 : (M, N) array
        Pattern R_2 of I_t about a present target's centroid.
    search : (P, Q) array
        Search area of I_{t-1} about a previous target's centroid, P > M, Q > N.

    Returns
    -------
    (P - M + 1, Q - N + 1) float32 array
        ``sum (R_2 - R_1(offset))^2 / sum R_2^2``; +inf everywhere if R_2 is all zero.
    """
    r2 = np.asarray(r2, np.float32)
    search = np.asarray(search, np.float32)
    ssp = float(np.dot(r2.ravel(), r2.ravel()))
    if ssp <= 0.0:
        h = search.shape[0] - r2.shape[0] + 1
        w = search.shape[1] - r2.shape[1] + 1
        return np.full((h, w), np.inf, np.float32)
    ssd = cv2.matchTemplate(search, r2, cv2.TM_SQDIFF)
    return ssd / np.float32(ssp)


def ssd_ssp(r2: np.ndarray, search: np.ndarray) -> tuple[float, tuple[int, int]]:
    """SSD'(R_1, R_2) of eq. 4 and the offset ``(a, b)`` (column, row) where it is reached.

    The offset is that of the window's top-left corner inside ``search``; ties go to the
    first in raster order.
    """
    surf = ssd_ssp_surface(r2, search)
    if not np.isfinite(surf).any():
        return math.inf, (0, 0)
    min_val, _, min_loc, _ = cv2.minMaxLoc(surf)
    return float(min_val), (int(min_loc[0]), int(min_loc[1]))


def correspond(ssd_matrix: np.ndarray, l_ac: float) -> list[tuple[int, int, float]]:
    """Greedy assignment of eq. 5 over a matrix of SSD' values.

    Parameters
    ----------
    ssd_matrix : (n_prev, n_cur) array
        ``SSD'(p, q)`` for every previous target p and present target q.
    l_ac : float
        Acceptance threshold L_ac (paper: 0.15).

    Returns
    -------
    list of (p, q, ssd)
        Take the smallest SSD' over the remaining pairs, accept it if ``<= l_ac``, remove both
        targets, repeat (ties: lower p, then lower q). Unmatched present targets are new.
    """
    m = np.asarray(ssd_matrix, np.float64)
    if m.size == 0:
        return []
    flat = m.ravel()
    order = np.argsort(flat, kind="stable")
    used_p: set[int] = set()
    used_q: set[int] = set()
    out: list[tuple[int, int, float]] = []
    n_cur = m.shape[1]
    limit = min(m.shape)
    for idx in order:
        v = flat[idx]
        if not v <= l_ac:
            break
        p, q = divmod(int(idx), n_cur)
        if p in used_p or q in used_q:
            continue
        used_p.add(p)
        used_q.add(q)
        out.append((p, q, float(v)))
        if len(out) == limit:
            break
    return out


def ssd_hessian(surface: np.ndarray, loc: tuple[int, int]) -> np.ndarray:
    """Hessian of the SSD/SSP surface at ``loc = (col, row)`` by discrete differences (eq. 16).

    ``f_xx = f(x+1) - 2 f(x) + f(x-1)``, ``f_yy`` likewise, ``f_xy`` the central cross
    difference divided by 4. At the border of the surface the stencil is moved inwards by
    one sample (a minimum on the border is itself a sign of a poor match).
    """
    s = np.asarray(surface)
    h, w = s.shape
    if h < 3 or w < 3:
        raise ValueError(f"surface must be at least 3 x 3; got {s.shape}")
    x = min(max(loc[0], 1), w - 2)
    y = min(max(loc[1], 1), h - 2)
    # the 3 x 3 stencil as Python floats (float64 arithmetic, one conversion)
    stencil = s[y - 1 : y + 2, x - 1 : x + 2].astype(np.float64).tolist()
    (up_l, up, up_r), (left, mid, right), (lo_l, lo, lo_r) = stencil
    fxx = right - 2.0 * mid + left
    fyy = lo - 2.0 * mid + up
    fxy = (lo_r - lo_l - up_r + up_l) / 4.0
    return np.array([[fxx, fxy], [fxy, fyy]])


def hessian_uncertainty(hess: np.ndarray) -> Uncertainty:
    """Eigenvalues and orthonormal eigenvectors of a symmetric 2 x 2 Hessian (eqs. 16-19).

    ``lam1 >= lam2``; ``u`` belongs to ``lam1`` (largest curvature, least uncertainty),
    ``v`` to ``lam2`` (most uncertainty). ``u . v = 0`` (section 4).
    """
    a = float(hess[0, 0])
    b = float(hess[0, 1])
    d = float(hess[1, 1])
    mean = (a + d) / 2.0
    rad = math.hypot((a - d) / 2.0, b)
    lam1, lam2 = mean + rad, mean - rad
    if rad == 0.0:
        u = (1.0, 0.0)
    elif abs(b) > 1e-15:
        ux, uy = b, lam1 - a
        n = math.hypot(ux, uy)
        u = (ux / n, uy / n)
    else:
        u = (1.0, 0.0) if a >= d else (0.0, 1.0)
    v = (-u[1], u[0])
    return Uncertainty(lam1=lam1, lam2=lam2, u=u, v=v)


def uncertainty_axes(unc: Uncertainty, rise: float, cap: float) -> tuple[float, float]:
    """Half-lengths (px) along ``u`` and ``v`` of the displacements the match cannot tell
    from its minimum: where the SSD/SSP surface's quadratic model about the minimum,
    ``1/2 d^T H d`` (eq. 16), rises by no more than ``rise``: ``sqrt(2 rise / lam)`` on each
    eigenvector, at most ``cap`` (a curvature that is not positive bounds nothing; an
    infinite one pins the offset: 0).

    The console draws it with ``rise`` = L_ac, eq. 5's threshold as a scale of the surface
    (eq. 5 accepts a minimum up to L_ac, so the offsets it would accept as well rise by
    less: ``L_ac - SSD'`` at the minimum).
    """

    def half(lam: float) -> float:
        if lam == math.inf:
            return 0.0
        if not (lam > 0.0 and math.isfinite(lam)):
            return cap
        return min(cap, math.sqrt(2.0 * rise / lam))

    return half(unc.lam1), half(unc.lam2)


def minimum_on_border(surface: np.ndarray) -> bool:
    """Whether the SSD/SSP minimum (the first, as :func:`match_offset`'s) lies on the border of
    its surface: the pattern may lie beyond the search area, and the minimum is no match."""
    s = np.asarray(surface, np.float32)
    h, w = s.shape
    ix, iy = cv2.minMaxLoc(s)[2]
    return ix in (0, w - 1) or iy in (0, h - 1)


def match_offset(surface: np.ndarray) -> tuple[float, float]:
    """Sub-pixel position of the SSD/SSP minimum relative to the search area's centre.

    This is where the present pattern R_2 lay in the previous image, relative to the previous
    target's centroid: a displacement of the grey pattern itself, free of the centroid's
    fluctuations. A parabola through the minimum and its two neighbours refines each axis.
    """
    s = np.asarray(surface, np.float32)
    h, w = s.shape
    ix, iy = cv2.minMaxLoc(s)[2]  # the first minimum in row-major order, as argmin

    def vertex(m: float, c: float, p: float) -> float:
        m, c, p = float(m), float(c), float(p)
        den = m - 2.0 * c + p
        if not (den > 0 and math.isfinite(den)):
            return 0.0
        return min(0.5, max(-0.5, float(0.5 * (m - p) / den)))

    sx = vertex(s[iy, ix - 1], s[iy, ix], s[iy, ix + 1]) if 0 < ix < w - 1 else 0.0
    sy = vertex(s[iy - 1, ix], s[iy, ix], s[iy + 1, ix]) if 0 < iy < h - 1 else 0.0
    return (ix + sx - (w - 1) / 2.0, iy + sy - (h - 1) / 2.0)


def carried(point: tuple[float, float], homography: np.ndarray | None) -> tuple[float, float]:
    """A point of an older image carried into the present one by the stabilising homography
    (the head's rotation; None: the head did not turn)."""
    if homography is None:
        return point
    v = homography @ np.array([point[0], point[1], 1.0])
    return (v[0] / v[2], v[1] / v[2])


def stabilised_velocity(
    previous: tuple[float, float],
    present: tuple[float, float],
    homography: np.ndarray | None,
    dt: float,
) -> tuple[float, float]:
    """Image velocity (px/s) of a matched target with the head's rotation removed (section 2.3).

    The previous centroid is carried into the present image's frame by the stabilising
    homography; the velocity is the displacement over ``dt``.
    """
    if dt <= 0:
        raise ValueError(f"dt must be positive; got {dt}")
    px, py = carried(previous, homography)
    return ((present[0] - px) / dt, (present[1] - py) / dt)


Rect = tuple[float, float, float, float]


def predicted_rect(
    rect: Rect, homography: np.ndarray | None, velocity: tuple[float, float], dt: float
) -> Rect:
    """Where a target's rectangle ``(x0, y0, x1, y1)`` lies in the present image: carried
    by the stabilising homography (the head's rotation) and its own velocity (px/s) over dt.
    """
    x0, y0, x1, y1 = rect
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    nx, ny = carried((cx, cy), homography)
    dx, dy = nx - cx + velocity[0] * dt, ny - cy + velocity[1] * dt
    return (x0 + dx, y0 + dy, x1 + dx, y1 + dy)


def overlap_partner(predicted: Rect, rects: list[Rect], candidates: list[int]) -> int | None:
    """The candidate whose rectangle overlaps ``predicted`` most (intersection area, inclusive
    pixel rectangles); None if none overlaps.

    Decision beyond the paper (``overlap_continuation``): on a real object the segment's
    centroid jumps over the object from frame to frame (a walker's legs), so the 5 x 5
    pattern at it often finds no partner within L_ac (eq. 5) and the tracked target is lost
    although it is in view. A segment over where the tracked target is predicted continues
    it, as multi-object trackers associate by overlap (SORT's IoU).
    """
    px0, py0, px1, py1 = predicted
    best, best_area = None, 0.0
    for b in candidates:
        x0, y0, x1, y1 = rects[b]
        iw = min(px1, x1) - max(px0, x0) + 1.0
        ih = min(py1, y1) - max(py0, y0) + 1.0
        area = iw * ih if iw > 0 and ih > 0 else 0.0
        if area > best_area:
            best, best_area = b, area
    return best
