"""Binocular registration by a census transform searched along the whole band (beyond the paper).

The paper registers a target by coarse-to-fine normalised correlation (section 2.4, eqs.
6-10; :mod:`tracker.registration`). Its level-2 search on 8 x 8 block means picks the
candidates that level 0 refines; on a real pair the right one is often not among them, and a
wider image makes it worse (the pyramid's levels do not grow with the width). Stereo matchers
instead compare each candidate at full resolution. This stage does so, selectable as
``disparity_matcher = "census"`` (``"pyramid"``, the paper's, stays the default and is
``preset paper``'s):

- Each pixel is described by its census transform (Zabih & Woodfill 1994): one bit per pixel
  of its 7 x 7 neighbourhood, set where that pixel is darker than the centre (48 bits). The
  description survives a gain or offset between the cameras and an outlier in the window.
- The cost of a candidate ``(d, e)`` is the Hamming distance of the two descriptions summed
  over a ``(2 census_support + 1)``-square window, each pixel weighted by its grey-level
  likeness to the point on the dominant image, ``exp(-|I(q) - I(p)| / census_gamma)``
  (adaptive support weights, Yoon & Kweon 2006). Near a depth edge the window's pixels of the
  other surface then count little; without the weights the stronger texture of a foreground
  drags a background point to the foreground's disparity.
- Every column of the disparity range on every row of the band (``band_rows``) is tried.
  The range is what the head can fixate (:func:`tracker.registration.disparity_range`).
- The match is void when its pattern is flat (``min_pattern_std``), when the best cost is
  above ``census_uniqueness`` times the rival's, or not below it (the rival: the least cost
  more than 1 px of disparity away that is a minimum along its own row; a rival as good says
  nothing about which is right), and when registering back from the match
  on the dominant image does not land within ``lr_tolerance`` px (left-right consistency; the
  reverse search weighs by the non-dominant image).
- The disparity is refined by a parabola through the costs about the best column (and row).
  The confidence carried (:class:`tracker.registration.Match`) is in similarity units,
  ``s = 1 - cost / 48``: ``peak`` the best similarity, ``curvature`` ``2 s(0) - s(-1) - s(+1)``
  along the epipolar line, as the correlation surface's is for the pyramid.

Eq. 10 (the sum of absolute differences against ``L_disp``) belongs to the pyramid search and
is not applied here: the census cost and its checks take its place.

What it measured on the Middlebury 2014 motorcycle pair (``otelo eval-stereo ...
--set disparity_matcher=census``) is in the README.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .types import Match

__all__ = ["CENSUS_RADIUS", "CENSUS_BITS", "LazyCensus", "census_transform", "census_match"]

CENSUS_RADIUS = 3
"""Half-side of the census neighbourhood (7 x 7)."""

CENSUS_BITS = (2 * CENSUS_RADIUS + 1) ** 2 - 1
"""Bits of one pixel's description (48)."""


def census_transform(image: np.ndarray) -> np.ndarray:
    """The census transform of an image (Zabih & Woodfill 1994).

    Parameters
    ----------
    image : (H, W) array
        Grey levels.

    Returns
    -------
    (H, W) uint64 array
        Per pixel, bit ``k`` set where the ``k``-th pixel of its 7 x 7 neighbourhood (row-major,
        the centre skipped) is darker than it; the border is replicated.
    """
    if image.ndim != 2:
        raise ValueError(f"image must be 2-D; got shape {image.shape}")
    lazy = LazyCensus(image)
    return lazy.rows(0, image.shape[0] - 1)


class LazyCensus:
    """The census transform of an image, computed a row at a time as searches need them
    (a target's search reads a few rows; the whole transform of a 640 x 480 image costs more
    than the searches)."""

    def __init__(self, image: np.ndarray) -> None:
        r = CENSUS_RADIUS
        img = np.ascontiguousarray(image, dtype=np.float32)
        self.padded = cv2.copyMakeBorder(img, r, r, r, r, cv2.BORDER_REPLICATE)
        self.codes = np.zeros(img.shape, np.uint64)
        self.done = np.zeros(img.shape[0], np.bool_)

    def rows(self, first: int, last: int) -> np.ndarray:
        """The transform, with rows ``first..last`` (clipped to the image) computed."""
        h = self.codes.shape[0]
        _census_rows_nb(self.padded, self.codes, self.done, max(first, 0), min(last, h - 1))
        return self.codes


@njit(cache=True, nogil=True)
def _census_rows_nb(padded, out, done, r0, r1):  # pragma: no cover - compiled
    """Fill rows ``r0..r1`` of ``out`` with the census codes where not ``done``; ``padded``
    is the image with its border replicated by :data:`CENSUS_RADIUS` pixels."""
    r = CENSUS_RADIUS
    h, w = out.shape
    for y in range(r0, r1 + 1):
        if done[y]:
            continue
        done[y] = True
        row = out[y]
        centre = padded[y + r, r : r + w]
        row[:] = 0
        k = 0
        # one neighbour offset at a time over the whole row: a loop without branches
        for i in range(-r, r + 1):
            for j in range(-r, r + 1):
                if i == 0 and j == 0:
                    continue
                src = padded[y + i + r]
                bit = np.uint64(1) << np.uint64(k)
                for x in range(w):
                    if src[x + j + r] < centre[x]:
                        row[x] |= bit
                k += 1


@intrinsic
def _popcount(typingctx, v):  # pragma: no cover - compiled
    """Set bits of a uint64: LLVM's ``ctpop`` (one instruction where the CPU has it)."""
    sig = types.uint64(types.uint64)

    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic("llvm.ctpop", [ir.IntType(64)])
        return builder.call(fn, args)

    return sig, codegen


@njit(cache=True, nogil=True)
def _weights(ia, x, y, support, gamma):  # pragma: no cover - compiled
    """The support weights about ``(x, y)``, ``exp(-|I(q) - I(p)| / gamma)`` (0 off the
    image), and their sum."""
    h, w = ia.shape
    side = 2 * support + 1
    weight = np.zeros((side, side))
    centre = ia[y, x]
    for i in range(side):
        for j in range(side):
            yy, xx = y + i - support, x + j - support
            if 0 <= yy < h and 0 <= xx < w:
                weight[i, j] = math.exp(-abs(ia[yy, xx] - centre) / gamma)
    return weight, weight.sum()


@njit(cache=True, nogil=True, inline="always")
def _cost(ca, cb, weight, wsum, limit, x, y, d, e, support):  # pragma: no cover - compiled
    """The weighted Hamming cost of candidate ``(d, e)``, or inf once the weighted sum passes
    ``limit`` (its cost then exceeds ``limit`` / the weights' sum) or the candidate's centre
    lies off the image."""
    h, w = ca.shape
    if not (0 <= y + e < h and 0 <= x + d < w):
        return np.inf
    side = 2 * support + 1
    total = 0.0
    norm = 0.0
    inside = (
        support <= min(y, y + e, x, x + d)
        and max(y, y + e) + support < h
        and max(x, x + d) + support < w
    )
    # rows from the centre out: the centre's rows hold most of the weight, so a poor
    # candidate passes the limit soonest
    if inside:  # the common case, without a test per pixel
        for k in range(side):
            i = support + (k + 1) // 2 if k % 2 else support - k // 2
            ra = ca[y + i - support]
            rb = cb[y + e + i - support]
            for j in range(side):
                total += weight[i, j] * np.float64(
                    _popcount(ra[x + j - support] ^ rb[x + d + j - support])
                )
            if total > limit:
                return np.inf
        return total / wsum
    # near the border: a fixed trip count with tests inside compiles faster than clipped
    # ranges (0.09 against 0.13 ms for 13 rows x 108 columns)
    for k in range(side):
        i = support + (k + 1) // 2 if k % 2 else support - k // 2
        ya, yb = y + i - support, y + e + i - support
        if ya < 0 or ya >= h or yb < 0 or yb >= h:
            continue
        for j in range(side):
            xa, xb = x + j - support, x + d + j - support
            if xa < 0 or xa >= w or xb < 0 or xb >= w:
                continue
            wt = weight[i, j]
            total += wt * np.float64(_popcount(ca[ya, xa] ^ cb[yb, xb]))
            norm += wt
        if total > limit:
            return np.inf
    return total / norm


@njit(cache=True, nogil=True)
def _costs(ca, cb, ia, x, y, d_lo, d_hi, e_lo, e_hi, support, gamma, slack):  # pragma: no cover
    """Weighted Hamming cost of the candidates ``(e, d)``: rows ``e_lo..e_hi``, columns
    ``d_lo..d_hi`` (inf where the candidate's centre lies off the image).

    A candidate costlier than ``slack`` times the least cost found before it is left at inf
    as soon as its partial sum shows it (a sum only grows, and the weights' sum bounds its
    divisor): the least cost, every cost within ``slack`` of it (the uniqueness test's
    rivals, ``slack = 1 / census_uniqueness``) and the least cost's neighbours along both
    axes (the parabola) are exact. ``slack = inf``: every cost exact."""
    weight, wsum = _weights(ia, x, y, support, gamma)
    # a cost equal to the bound must stay: (T / w) * w may round below T
    slack = slack * (1.0 + 1e-9)
    out = np.full((e_hi - e_lo + 1, d_hi - d_lo + 1), np.inf)
    best = np.inf
    br = bc = -1
    # the middle row first: the least cost usually lies on it, and its cost bounds the rest
    mid = (e_lo + e_hi) // 2
    for k in range(e_hi - e_lo + 1):
        e = mid if k == 0 else (e_lo + k - 1 if e_lo + k - 1 < mid else e_lo + k)
        r = e - e_lo
        for d in range(d_lo, d_hi + 1):
            v = _cost(ca, cb, weight, wsum, best * slack * wsum, x, y, d, e, support)
            c = d - d_lo
            out[r, c] = v
            # ties go to the first in row-major order, whatever order the rows are scanned in
            if v < best or (v == best and (r < br or (r == br and c < bc))):
                best, br, bc = v, r, c
    if br >= 0:
        rows, cols = out.shape
        for r, c in ((br, bc - 1), (br, bc + 1), (br - 1, bc), (br + 1, bc)):
            if 0 <= r < rows and 0 <= c < cols and not np.isfinite(out[r, c]):
                out[r, c] = _cost(ca, cb, weight, wsum, np.inf, x, y, c + d_lo, r + e_lo, support)
    return out


@njit(cache=True, nogil=True)
def _vertex(cm, c0, cp):  # pragma: no cover - compiled
    """Offset of the vertex of the parabola through three costs about the least one ``c0``,
    clipped to +/- 0.5 (0 unless it opens upwards or a neighbour is missing)."""
    den = cm - 2.0 * c0 + cp
    if not (den > 0.0 and np.isfinite(den)):
        return 0.0
    q = 0.5 * (cm - cp) / den
    return min(max(q, -0.5), 0.5)


@njit(cache=True, nogil=True)
def _best(costs, d_lo, e_lo):  # pragma: no cover - compiled
    """``(found, d, e, sub_d, sub_e, best, rival, curvature)`` of a cost table: the least cost
    (first in row-major order), the least more than 1 px of disparity from it, the parabola's
    offsets and the cost's curvature along the row (0 at either end)."""
    rows, cols = costs.shape
    best = np.inf
    br = bc = 0
    for r in range(rows):
        for c in range(cols):
            if costs[r, c] < best:
                best = costs[r, c]
                br, bc = r, c
    if not np.isfinite(best):
        return False, 0, 0, 0.0, 0.0, best, best, 0.0
    rival = np.inf
    for r in range(rows):
        for c in range(cols):
            v = costs[r, c]
            if abs(c - bc) <= 1 or not v < rival:
                continue
            # a rival is a minimum of its own along the row, not the best one's slope
            if (c == 0 or v <= costs[r, c - 1]) and (c == cols - 1 or v <= costs[r, c + 1]):
                rival = v
    sub_d = sub_e = curvature = 0.0
    if 0 < bc < cols - 1:
        cm, cp = costs[br, bc - 1], costs[br, bc + 1]
        sub_d = _vertex(cm, best, cp)
        if np.isfinite(cm) and np.isfinite(cp):
            curvature = cm + cp - 2.0 * best
    if 0 < br < rows - 1:
        sub_e = _vertex(costs[br - 1, bc], best, costs[br + 1, bc])
    return True, bc + d_lo, br + e_lo, sub_d, sub_e, best, rival, curvature


@njit(cache=True, nogil=True)
def _match_nb(
    ca, cb, ia, ib, x, y, d_lo, d_hi, half_band, support, gamma, uniqueness, lr_tolerance
):  # pragma: no cover - compiled
    """:func:`census_match` on compiled arrays: ``(found, d, e, peak, curvature)``."""
    slack = 1.0 / uniqueness
    costs = _costs(ca, cb, ia, x, y, d_lo, d_hi, -half_band, half_band, support, gamma, slack)
    ok, d, e, sub_d, sub_e, best, rival, curvature = _best(costs, d_lo, -half_band)
    if not ok or not (best < rival and best <= uniqueness * rival):
        return False, 0.0, 0.0, 0.0, 0.0
    if lr_tolerance > 0.0:
        back = _costs(
            cb, ca, ib, x + d, y + e, -d_hi, -d_lo, -half_band, half_band, support, gamma, 1.0
        )
        ok_b, d_b, _, _, _, _, _, _ = _best(back, -d_hi, -half_band)
        if not ok_b or abs(d_b + d) > lr_tolerance:
            return False, 0.0, 0.0, 0.0, 0.0
    bits = np.float64(CENSUS_BITS)
    return True, d + sub_d, e + sub_e, 1.0 - best / bits, curvature / bits


def census_match(
    dom_census: np.ndarray,
    nondom_census: np.ndarray,
    dom: np.ndarray,
    nondom: np.ndarray,
    x: int,
    y: int,
    *,
    d_range: tuple[int, int],
    band_rows: int,
    support: int,
    gamma: float,
    uniqueness: float,
    lr_tolerance: float,
) -> Match | None:
    """The registration of one dominant-image pixel by census cost (module docstring).

    Parameters
    ----------
    dom_census, nondom_census : (H, W) uint64 arrays
        :func:`census_transform` of the two images.
    dom, nondom : (H, W) float32 arrays
        The images (the support weights' grey levels).
    x, y : int
        The point on the dominant image (inside it).
    d_range : (int, int)
        Least and greatest disparity ``x_nondom - x_dom`` searched (px).
    band_rows : int
        Rows of the band about the point's row (odd).
    support : int
        Half-side of the aggregation window (px).
    gamma : float
        Grey-level scale of the support weights.
    uniqueness : float
        Void unless the best cost is at most this times the rival's and below it (the rival:
        the least cost more than 1 px of disparity away that is a minimum along its row; 1:
        only a tie is void).
    lr_tolerance : float
        Void unless registering back lands within this many pixels (0: no check).

    Returns
    -------
    Match or None
        The disparity, its vertical component, the best similarity ``1 - cost / 48`` and its
        curvature along the epipolar line; None where void.
    """
    ok, d, e, peak, curvature = _match_nb(
        dom_census,
        nondom_census,
        dom,
        nondom,
        int(x),
        int(y),
        int(d_range[0]),
        int(d_range[1]),
        band_rows // 2,
        support,
        gamma,
        uniqueness,
        lr_tolerance,
    )
    return Match(d, e, peak, curvature) if ok else None
