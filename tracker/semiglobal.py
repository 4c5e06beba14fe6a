"""Binocular registration by semi-global matching and a support-weighted vote (beyond the paper).

The paper registers each target alone (section 2.4, eqs. 6-10; :mod:`tracker.registration`),
and so does the census matcher (:mod:`tracker.census`). A point alone cannot tell which
surface a depth edge's texture belongs to: a background pixel beside a foreground outline
sees mostly the outline in its window, and both searches (left to right and back) agree on
the foreground's disparity, so the left-right check passes a wrong match. This stage, chosen
by ``disparity_matcher = "semiglobal"`` (the pyramid stays the default and ``preset paper``'s),
registers the whole pair once per frame and then asks each point's neighbours:

1. **Matching cost**: the Hamming distance of the two pixels' census descriptions
   (:func:`tracker.census.census_transform`, 7 x 7, 48 bits) at every whole-pixel disparity
   of the searched range, on the point's own row (the pair is taken as rectified: the
   registration band is the pyramid's and the census matcher's answer to a vertical offset).
2. **Semi-global aggregation** (Hirschmüller 2008): along each of eight directions ``r``,
   ``L_r(p, d) = C(p, d) + min(L_r(p - r, d), L_r(p - r, d +/- 1) + P1, min_k L_r(p - r, k)
   + P2) - min_k L_r(p - r, k)``, summed over the directions. ``P1`` (``sgm_p1``) penalises
   a change of one pixel, ``P2`` (``sgm_p2``) a larger one, lowered where the grey level
   steps between ``p - r`` and ``p`` (``P2 / (1 + |dI| / P2_GREY_SCALE)``, not below ``P1``):
   a depth edge is likelier at a grey edge. The disparities the smooth surfaces agree on
   reach across the weakly textured pixels where a window alone finds none.
3. **Checks on the map**: a pixel is void unless its least aggregated cost is at most
   ``sgm_uniqueness`` times the least more than 1 px of disparity away, unless the map
   registered from the non-dominant image (the least cost over the pixels that land on each
   of its pixels, a tie to the least disparity) lands back within ``lr_tolerance`` px (0: no
   check), and where its match
   falls off the non-dominant image. A sub-pixel parabola through the aggregated costs
   refines the rest.
4. **Vote at the point**: the point takes the weighted median of the valid disparities of
   its ``(2 VOTE_RADIUS + 1)``-square neighbourhood, each pixel weighted by its grey-level
   likeness to the point and its nearness, ``exp(-|I(q) - I(p)| / census_gamma - |q - p| /
   VOTE_DISTANCE)``, and is void unless the pixels within 1 px of that median hold at least
   ``sgm_agreement`` of the whole neighbourhood's weight (void pixels count against it). A
   point on the background side of an outline so takes the disparity of the background
   pixels like it, and a point where its like neighbours disagree says it does not know.

The disparities searched are those the head can fixate at some column of the image
(:func:`tracker.registration.disparity_range`) within ``sgm_reach`` px of zero (the present
fixation's depth): a dense search costs in proportion to the range, and the fixable range
spans nearly the whole image width. The confidence carried (:class:`tracker.types.Match`) is
the census matcher's, in similarity units at the point's own pixel: ``peak = 1 - C(p, d) /
48`` and ``curvature = 2 s(d) - s(d - 1) - s(d + 1)``.

What it measured on the Middlebury 2014 motorcycle pair (``otelo eval-stereo ... --set
disparity_matcher=semiglobal``) and what it costs (``otelo bench``) is in the README.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .census import CENSUS_BITS, _popcount, _vertex, census_transform

__all__ = [
    "P2_GREY_SCALE",
    "VOTE_RADIUS",
    "VOTE_DISTANCE",
    "DIRECTIONS",
    "cost_volume",
    "aggregate",
    "disparity_map",
    "vote",
    "similarity",
]

P2_GREY_SCALE = 8.0
"""Grey-level step (levels) at which the large-change penalty ``P2`` halves."""

VOTE_RADIUS = 5
"""Half-side of a point's voting neighbourhood (px)."""

VOTE_DISTANCE = 5.0
"""Distance (px) over which a neighbour's vote falls by ``e``."""

DIRECTIONS = np.array(
    [(0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1)], np.int64
)
"""The eight aggregation directions ``(dy, dx)``: each path reaches ``p`` from ``p - r``."""


@njit(cache=True, nogil=True)
def cost_volume(codes_a, codes_b, d_lo, d_hi):  # pragma: no cover - compiled
    """Per pixel of the dominant image and disparity ``d_lo + k``, the Hamming distance of the
    census descriptions of ``(x, y)`` and ``(x + d, y)``; :data:`CENSUS_BITS` (the most) where
    ``x + d`` lies off the non-dominant image. Returns an (H, W, D) uint8 array (a quarter
    of float32's memory: 640 x 480 over 179 disparities is 55 MB)."""
    h, w = codes_a.shape
    n = d_hi - d_lo + 1
    out = np.empty((h, w, n), np.uint8)
    for y in range(h):
        for x in range(w):
            a = codes_a[y, x]
            for k in range(n):
                xb = x + d_lo + k
                if 0 <= xb < w:
                    out[y, x, k] = np.uint8(_popcount(a ^ codes_b[y, xb]))
                else:
                    out[y, x, k] = np.uint8(CENSUS_BITS)
    return out


@njit(cache=True, nogil=True, fastmath=True)
def _path_step(cost, y, x, prev, pi, grey_step, p1, p2, out, oi, total):  # pragma: no cover
    """One step of a path's recursion (module docstring, item 2): from ``prev[pi]`` into
    ``out[oi]``, added to ``total[y, x]``. Float32 throughout, the ends of the range apart so
    that the loop has no test, and ``fastmath`` (the costs are finite): the aggregation of a
    160 x 120 pair over 45 disparities 20 -> 16 ms."""
    n = cost.shape[2]
    least = prev[pi, 0]
    for k in range(1, n):
        least = min(least, prev[pi, k])
    jump = max(p1, p2 / (np.float32(1.0) + grey_step / np.float32(P2_GREY_SCALE)))
    far = least + jump
    if n == 1:
        r = np.float32(cost[y, x, 0]) + min(prev[pi, 0], far) - least
        out[oi, 0] = r
        total[y, x, 0] += r
        return
    r = np.float32(cost[y, x, 0]) + min(min(prev[pi, 0], prev[pi, 1] + p1), far) - least
    out[oi, 0] = r
    total[y, x, 0] += r
    for k in range(1, n - 1):
        near = min(prev[pi, k - 1], prev[pi, k + 1]) + p1
        r = np.float32(cost[y, x, k]) + min(min(prev[pi, k], near), far) - least
        out[oi, k] = r
        total[y, x, k] += r
    r = np.float32(cost[y, x, n - 1]) + min(min(prev[pi, n - 1], prev[pi, n - 2] + p1), far) - least
    out[oi, n - 1] = r
    total[y, x, n - 1] += r


@njit(cache=True, nogil=True)
def aggregate(cost, image, p1, p2):  # pragma: no cover - compiled
    """The sum over :data:`DIRECTIONS` of the paths' costs ``L_r`` (module docstring, item 2)
    of an (H, W, D) cost volume (:func:`cost_volume`); ``image`` (H, W) float32 gives the
    grey steps. The sums are float32."""
    h, w, n = cost.shape
    f1, f2 = np.float32(p1), np.float32(p2)
    total = np.zeros((h, w, n), np.float32)
    # a path's costs of the row before (of the row itself for a horizontal path) and of this
    before = np.empty((w, n), np.float32)
    here = np.empty((w, n), np.float32)
    for di in range(DIRECTIONS.shape[0]):
        dy, dx = DIRECTIONS[di, 0], DIRECTIONS[di, 1]
        for iy in range(h):
            y = iy if dy >= 0 else h - 1 - iy
            py = y - dy
            for ix in range(w):
                x = ix if dx >= 0 else w - 1 - ix
                px = x - dx
                if 0 <= py < h and 0 <= px < w:
                    step = abs(image[y, x] - image[py, px])
                    if dy == 0:
                        _path_step(cost, y, x, here, px, step, f1, f2, here, x, total)
                    else:
                        _path_step(cost, y, x, before, px, step, f1, f2, here, x, total)
                else:
                    for k in range(n):
                        c = np.float32(cost[y, x, k])
                        here[x, k] = c
                        total[y, x, k] += c
            before, here = here, before
    return total


@njit(cache=True, nogil=True)
def _checked(total, d_lo, uniqueness, lr_tolerance):  # pragma: no cover - compiled
    """The disparity map of aggregated costs (module docstring, item 3): NaN where void.

    Row by row, each pass over the volume in its memory order: the least cost per pixel, the
    map registered from the non-dominant image, then the checks. (Until 2026-12-25 the map
    registered back searched the disparities of each non-dominant column, striding across
    the volume; the same map, 7.2 -> 4.3 ms at 160 x 120 over 45 disparities, 257 -> 113 ms
    at 640 x 480 over 179.) An infinite cost is never a non-dominant column's least, as in
    that search."""
    h, w, n = total.shape
    out = np.full((h, w), np.nan)
    best_k = np.empty(w, np.int64)
    back = np.empty(w, np.int64)
    least = np.empty(w, total.dtype)
    for y in range(h):
        for x in range(w):
            row = total[y, x]
            kb = 0
            for k in range(1, n):
                if row[k] < row[kb]:
                    kb = k
            best_k[x] = kb
        # the map registered from the non-dominant image: per column x' the disparity whose
        # dominant pixel x' - d has the least cost. The pixels of one column come in falling
        # k, so a tie goes to the later one (the least k), as a search over k gives it.
        back[:] = -1
        least[:] = np.inf
        for x in range(w):
            row = total[y, x]
            for k in range(n):
                xb = x + d_lo + k
                if 0 <= xb < w and row[k] <= least[xb] and row[k] < np.inf:
                    least[xb] = row[k]
                    back[xb] = k
        for x in range(w):
            kb = best_k[x]
            xb = x + d_lo + kb
            if not 0 <= xb < w:
                continue
            row = total[y, x]
            best = row[kb]
            rival = np.inf
            for k in range(n):
                if abs(k - kb) > 1 and row[k] < rival:
                    rival = row[k]
            if not best <= uniqueness * rival:
                continue
            if lr_tolerance > 0.0 and abs(back[xb] - kb) > lr_tolerance:
                continue
            sub = 0.0
            if 0 < kb < n - 1:
                sub = _vertex(row[kb - 1], best, row[kb + 1])
            out[y, x] = d_lo + kb + sub
    return out


def disparity_map(
    dom: np.ndarray,
    nondom: np.ndarray,
    d_range: tuple[int, int],
    *,
    p1: float,
    p2: float,
    uniqueness: float,
    lr_tolerance: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The checked semi-global disparity map of a pair (module docstring, items 1-3).

    Parameters
    ----------
    dom, nondom : (H, W) arrays
        The grey images, dominant and non-dominant, rectified.
    d_range : (int, int)
        Least and greatest disparity ``x_nondom - x_dom`` searched (px; least <= greatest).
    p1, p2 : float
        The penalties of a one-pixel and of a larger disparity change (census bits).
    uniqueness : float
        Void unless the least aggregated cost is at most this times the least over 1 px of
        disparity away.
    lr_tolerance : float
        Void unless the map registered back lands within this many pixels (0: no check).

    Returns
    -------
    disparity : (H, W) float64 array
        ``x_nondom - x_dom`` (px), NaN where void.
    cost : (H, W, D) uint8 array
        The census cost volume, disparity ``d_range[0] + k`` at index ``k``.
    """
    d_lo, d_hi = int(d_range[0]), int(d_range[1])
    if d_hi < d_lo:
        raise ValueError(f"d_range must run from least to greatest; got {d_range}")
    a = np.ascontiguousarray(dom, np.float32)
    b = np.ascontiguousarray(nondom, np.float32)
    cost = cost_volume(census_transform(a), census_transform(b), d_lo, d_hi)
    total = aggregate(cost, a, float(p1), float(p2))
    return _checked(total, d_lo, float(uniqueness), float(lr_tolerance)), cost


@njit(cache=True, nogil=True)
def _vote_nb(disp, image, x, y, gamma, agreement):  # pragma: no cover - compiled
    """:func:`vote` compiled: ``(found, d)``."""
    h, w = disp.shape
    r = VOTE_RADIUS
    side = 2 * r + 1
    values = np.empty(side * side)
    weights = np.empty(side * side)
    m = 0
    whole = 0.0
    centre = image[y, x]
    for yy in range(max(0, y - r), min(h, y + r + 1)):
        for xx in range(max(0, x - r), min(w, x + r + 1)):
            wt = math.exp(
                -abs(image[yy, xx] - centre) / gamma - math.hypot(yy - y, xx - x) / VOTE_DISTANCE
            )
            whole += wt
            if np.isfinite(disp[yy, xx]):
                values[m] = disp[yy, xx]
                weights[m] = wt
                m += 1
    if m == 0:
        return False, 0.0
    order = np.argsort(values[:m])
    half = 0.0
    for i in range(m):
        half += weights[i]
    half *= 0.5
    run = 0.0
    median = values[order[m - 1]]
    for i in range(m):
        run += weights[order[i]]
        if run >= half:
            median = values[order[i]]
            break
    near = 0.0
    for i in range(m):
        if abs(values[i] - median) <= 1.0:
            near += weights[i]
    return near >= agreement * whole, median


def vote(
    disparity: np.ndarray, image: np.ndarray, x: int, y: int, *, gamma: float, agreement: float
) -> float | None:
    """A point's disparity voted by its neighbourhood of the map (module docstring, item 4).

    Parameters
    ----------
    disparity : (H, W) float array
        :func:`disparity_map`'s map (NaN void).
    image : (H, W) float32 array
        The dominant image (the votes' grey-level likeness).
    x, y : int
        The point (inside the image).
    gamma : float
        Grey-level scale of the votes' weights.
    agreement : float
        Least share of the neighbourhood's weight within 1 px of the weighted median.

    Returns
    -------
    float or None
        The weighted median, or None where the neighbourhood does not agree on it.
    """
    found, d = _vote_nb(disparity, image, int(x), int(y), float(gamma), float(agreement))
    return float(d) if found else None


def similarity(cost: np.ndarray, x: int, y: int, k: int) -> tuple[float, float]:
    """The census similarity ``s = 1 - C / 48`` of the point's own pixel at disparity index
    ``k`` of ``cost`` (:func:`disparity_map`), and its curvature ``2 s(k) - s(k - 1) -
    s(k + 1)`` along the epipolar line (0 at either end of the range)."""
    row = cost[y, x].astype(np.float64) / CENSUS_BITS
    peak = 1.0 - row[k]
    curvature = row[k - 1] + row[k + 1] - 2.0 * row[k] if 0 < k < row.size - 1 else 0.0
    return float(peak), float(curvature)
