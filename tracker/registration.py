"""Binocular registration by coarse-to-fine normalised correlation (section 2.4, eqs. 6-10).

``disparity_matcher = "census"`` (beyond the paper, off by default) registers each point by
census cost over the whole band instead (:mod:`tracker.census`, :func:`register_with`);
``"semiglobal"`` registers the whole pair by semi-global matching and lets each point's
neighbours vote (:mod:`tracker.semiglobal`).

Decisions not fixed by the paper (SPEC.md section 6 settles the rest):

- The pyramid uses the largest top-left region whose sides are multiples of 8 (all of a
  160 x 120 image); levels are exact block means.
- Windows near the border read a reflected border (``BORDER_REFLECT_101``) of each level.
- Refinement searches +/- 1 coarse cell (scaled) about the up-scaled guess: +/- 2 at level 1,
  +/- 4 at level 0, the latter also kept inside the level-0 band (13 rows by default).
- A level-2 pattern with no contrast (a texture finer than 8 px) gives no correlation order:
  its candidates are then taken nearest-first along the band.
- The accepted level-0 disparity is refined to sub-pixel precision by a parabola through the
  correlation peak and its neighbours (eq. 10 is tested at the integer peak).
- Level-2 candidates are tried best-first up to ``max_candidates`` (a parameter), in batches
  of ``batch``: each candidate of a batch is refined, and eq. 10 is tested in the order of
  the refined level-0 correlation. On 8 x 8 block means the level-2 order puts the true
  candidate first only about three times in four, and eq. 10 (25 grey levels per pixel)
  accepts many wrong ones, so the strict order (``batch = 1``) registers wrongly far more
  often (measured on the simulator).
- Every registered point carries its confidence (:class:`Match`): the level-0 correlation at
  the accepted peak and the correlation surface's curvature along the epipolar line there,
  the correlation Hessian that section 4 proposes as a confidence. A disparity whose peak is
  flatter than ``min_disparity_curvature`` is void; the default is 0 (off), as measured: on
  the motorcycle pair (``otelo eval-stereo``, defaults) the wrong matches that pass the
  left-right and uniqueness checks have *sharper* peaks than the right ones at 160 px (median
  curvature, gross errors against matches within 1 px: 0.83 against 0.42) and about as sharp
  at 320 and 640 (0.30 against 0.39, 0.20 against 0.26), so a floor voids right and wrong
  alike: at 160 px a floor of 0.02, 0.05, 0.1 takes within-1 px / gross / void from 89.9 /
  5.5 / 22.3 % to 90.7 / 5.7 / 24.6, 90.2 / 6.0 / 28.5, 89.7 / 6.3 / 31.6 %. The peak
  correlation separates a little better (median, within 1 px against gross: 0.96 against 0.90
  at 160 px; a floor of 0.85 gives 92.4 / 4.1 / 32.8 %), at a void share twice the goal's.
- A match whose fixation would take the head's relative vergence beyond its bounds
  (``max_convergence``, ``max_divergence``: nearer than the nearest fixation, or beyond
  infinity; :mod:`tracker.fixation`) is void: a stereo matcher's disparity range, from the
  head's geometry. ``otelo eval-stereo`` takes the pair's cameras as parallel. Motorcycle,
  within 1 px / gross / void: 160 px 89.9 / 5.5 / 22.3 -> 90.4 / 5.1 / 22.7 %, 320 px 87.2 /
  8.9 / 32.3 -> 87.5 / 8.5 / 32.5 %, 640 px 85.5 / 9.3 / 42.8 -> 86.1 / 8.6 / 43.2 %; the
  chessboard pairs 34.5 / 65.5 / 71.5 -> 36.1 / 63.9 / 72.8 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numba import njit

from .census import LazyCensus, census_match
from .geometry import fixation_vergence, image_centre, stabilising_homography, vergence_bounds_of
from .params import Params
from .semiglobal import disparity_map, similarity, vote
from .types import HeadState, Match

__all__ = [
    "digital_vergence",
    "register_with",
    "within_vergence_bounds",
    "Pyramid",
    "pyramid",
    "normalised_correlation",
    "mismatch",
    "register",
    "register_point",
    "match_point",
    "Match",
]

_PAD = 4  # reflected border of every level, >= the largest pattern half-size + 1


@dataclass(frozen=True)
class Pyramid:
    """Three levels of one image (level 0 full size, level 1 4x4 means, level 2 8x8 means).

    Each level is float32 and padded by ``pad`` reflected pixels on every side.
    """

    levels: tuple[np.ndarray, np.ndarray, np.ndarray]
    shape: tuple[tuple[int, int], tuple[int, int], tuple[int, int]]
    pad: int = _PAD


def pyramid(image: np.ndarray) -> Pyramid:
    """Build the three-level pyramid of section 2.4 (160x120 -> 40x30 -> 20x15)."""
    if image.ndim != 2:
        raise ValueError(f"image must be 2-D; got shape {image.shape}")
    img = image.astype(np.float32)
    h, w = img.shape
    h8, w8 = (h // 8) * 8, (w // 8) * 8
    if h8 < 8 or w8 < 8:
        raise ValueError(f"image must be at least 8 x 8 for the pyramid; got {image.shape}")
    base = img[:h8, :w8]
    # two halvings: the same 4 x 4 means as one quarter-size INTER_AREA (sums of integer grey
    # levels over 4 are exact in float32), by OpenCV's faster halving path (9.5 -> 6.2 us)
    half = cv2.resize(base, (w8 // 2, h8 // 2), interpolation=cv2.INTER_AREA)
    l1 = cv2.resize(half, (w8 // 4, h8 // 4), interpolation=cv2.INTER_AREA)
    l2 = cv2.resize(l1, (w8 // 8, h8 // 8), interpolation=cv2.INTER_AREA)
    levels = tuple(
        cv2.copyMakeBorder(lv, _PAD, _PAD, _PAD, _PAD, cv2.BORDER_REFLECT_101)
        for lv in (img, l1, l2)
    )
    shape = ((h, w), l1.shape, l2.shape)
    return Pyramid(levels=levels, shape=shape)  # type: ignore[arg-type]


def normalised_correlation(f: np.ndarray, g: np.ndarray) -> float:
    """Normalised correlation of two equal-size patterns, eqs. 6-9.

    ``cov / (sigma_f sigma_g)`` with ``cov = sum f g - n fbar gbar`` and
    ``sigma^2 = sum f^2 - n fbar^2``; 0 when either pattern has no contrast.
    """
    f = np.asarray(f, np.float64).ravel()
    g = np.asarray(g, np.float64).ravel()
    n = f.size
    fm, gm = f.mean(), g.mean()
    cov = float(f @ g) - n * fm * gm
    vf = float(f @ f) - n * fm * fm
    vg = float(g @ g) - n * gm * gm
    if vf <= 0 or vg <= 0:
        return 0.0
    return cov / math.sqrt(vf * vg)


def mismatch(f: np.ndarray, g: np.ndarray) -> float:
    """Left side of eq. 10: sum of |mean-removed f - mean-removed g| over 5 x 5 patterns."""
    f = np.asarray(f, np.float64)
    g = np.asarray(g, np.float64)
    if f.shape != g.shape or f.ndim != 2:
        raise ValueError(f"f and g must be 2-D patterns of one shape; got {f.shape}, {g.shape}")
    return float(_mismatch_nb(f, g))


@njit(cache=True, nogil=True)
def _ccoeff_normed(region, pattern):  # pragma: no cover - compiled
    """Normalised correlation (eqs. 6-9) of ``pattern`` at every position of ``region``.

    ``cv2.matchTemplate(region, pattern, cv2.TM_CCOEFF_NORMED)`` computed directly in
    float64 (float32 out): 1 everywhere for a flat pattern, as OpenCV gives, and 0 where
    the window is flat. OpenCV's call costs about 12 us on these 3 x 3 to 7 x 7 patterns,
    mostly set-up; this loop takes 1-4 us. It is also exact where OpenCV is not: against
    float64 sums OpenCV's float32 surfaces err by 2e-6 (median) up to 1e-3 on low-contrast
    windows of the motorcycle pair (up to 1e-2 between the two on full-width level-0
    surfaces), enough to reorder near-ties: 0.4 % of random points of that pair at 160 px
    registered differently (none turned void), 4 of 9000 points of scenarios B-D by over
    1e-3 px (0.14 at most). With this surface the coarse-to-fine search is the previous one
    exactly (193,800 points compared).
    """
    ph, pw = pattern.shape
    oh = region.shape[0] - ph + 1
    ow = region.shape[1] - pw + 1
    out = np.empty((oh, ow), np.float32)
    n = ph * pw
    tmean = 0.0
    for i in range(ph):
        for j in range(pw):
            tmean += pattern[i, j]
    tmean /= n
    centred = np.empty((ph, pw))
    tvar = 0.0
    for i in range(ph):
        for j in range(pw):
            d = pattern[i, j] - tmean
            centred[i, j] = d
            tvar += d * d
    if tvar / n < 2.220446049250313e-16:
        out[:, :] = 1.0
        return out
    tnorm = math.sqrt(tvar)
    for r in range(oh):
        for c in range(ow):
            s = 0.0
            s2 = 0.0
            num = 0.0
            for i in range(ph):
                for j in range(pw):
                    v = np.float64(region[r + i, c + j])
                    s += v
                    s2 += v * v
                    num += centred[i, j] * v
            # one pass: the window's sum of squared deviations is s2 - s^2 / n; below
            # 1e-9 of s2 it is rounding, and the window is flat
            wvar = s2 - s * s / n
            den = math.sqrt(wvar) * tnorm
            out[r, c] = num / den if wvar > 1e-9 * s2 else 0.0
    return out


@njit(cache=True, nogil=True)
def _first_max(corr, r0, r1, c0, c1):  # pragma: no cover - compiled
    """``(column, row)`` of the first maximum of ``corr`` over rows r0..r1 and columns
    c0..c1 in row-major order, as ``cv2.minMaxLoc`` finds it (a NaN never wins)."""
    best = -np.inf
    bc, br = c0, r0
    for r in range(r0, r1 + 1):
        for c in range(c0, c1 + 1):
            if corr[r, c] > best:
                best = corr[r, c]
                bc, br = c, r
    return bc, br


@njit(cache=True, nogil=True)
def _parabola(cm, c0, cp):  # pragma: no cover - compiled
    """Vertex offset of the parabola through three float32 correlations about the peak
    ``c0``, clipped to +/- 0.5 (0 unless it opens downwards), in float32 arithmetic."""
    den = cm - np.float32(2.0) * c0 + cp
    if den >= 0 or not np.isfinite(den):
        return 0.0
    q = np.float32(0.5) * (cm - cp) / den
    m = q if q > -0.5 else -0.5
    return m if m < 0.5 else 0.5


@njit(cache=True, nogil=True)
def _subpixel_peak(corr):  # pragma: no cover - compiled
    """The first maximum of a float32 correlation surface, the parabola's sub-pixel offsets
    about it and the surface's curvature along the row there (``2 c0 - c(x-1) - c(x+1)``,
    positive at a peak): ``(peak, column, row, sub_x, sub_y, curvature)``; an offset is 0 on
    the surface's border across it, the curvature 0 at its first or last column."""
    h, w = corr.shape
    cx, cy = _first_max(corr, 0, h - 1, 0, w - 1)
    c0 = corr[cy, cx]
    sx = sy = kx = 0.0
    if 0 < cx < w - 1:
        sx = _parabola(corr[cy, cx - 1], c0, corr[cy, cx + 1])
        kx = 2.0 * np.float64(c0) - np.float64(corr[cy, cx - 1]) - np.float64(corr[cy, cx + 1])
    if 0 < cy < h - 1:
        sy = _parabola(corr[cy - 1, cx], c0, corr[cy + 1, cx])
    return float(c0), cx, cy, sx, sy, kx


@dataclass(frozen=True)
class _Search:
    """The settings of one registration search (see :func:`match_point`)."""

    l_disp: float
    min_pattern_std: float
    band_rows: int
    max_candidates: int
    uniqueness: float
    batch: int


def register_point(
    dom: Pyramid, nondom: Pyramid, x: float, y: float, **settings: Any
) -> tuple[float, float] | None:
    """Disparity ``(d*, e*)`` of one dominant-image point, or None when void (section 2.4):
    :func:`match_point`'s disparity, with its keywords."""
    got = match_point(dom, nondom, x, y, **settings)
    return None if got is None else got.disparity


def match_point(
    dom: Pyramid,
    nondom: Pyramid,
    x: float,
    y: float,
    *,
    l_disp: float,
    min_pattern_std: float,
    band_rows: int,
    max_candidates: int,
    lr_tolerance: float,
    uniqueness: float,
    batch: int = 4,
    min_curvature: float = 0.0,
) -> Match | None:
    """The registration of one dominant-image point with its confidence, or None when void
    (section 2.4, eqs. 6-10; the confidence of section 4).

    Parameters
    ----------
    dom, nondom : Pyramid
        Pyramids of the dominant and non-dominant images.
    x, y : float
        Point (a target centroid) on the dominant image, full-resolution pixels.
    l_disp : float
        Threshold of eq. 10 (paper: 25 grey levels x 25 pixels).
    min_pattern_std : float
        Void when the 7 x 7 level-0 pattern's standard deviation is below this.
    band_rows : int
        Height of the level-0 search band about the point's row (paper: 13).
    max_candidates : int
        Level-2 candidates tried, best correlation first.
    lr_tolerance : float
        Left-right consistency (beyond the paper; 0 in ``preset paper``): the match found is
        registered back on the dominant image, and the disparity is void unless the two
        agree within this many pixels (0: no check). Stereo matchers reject false matches so
        (a wrong disparity drives the non-dominant vergence to a wrong depth; a void one
        keeps the last valid one).
    uniqueness : float
        Void unless the accepted candidate's level-0 correlation exceeds that of every
        refined candidate of its batch more than 1 px away by this much (beyond the paper;
        0: off): eq. 10 may accept a candidate whose correlation a rival matches, and such
        a peak says nothing about which one is right.
    batch : int
        Level-2 candidates refined together; within a batch eq. 10 is tested in the order of
        the refined level-0 correlation (1: the strict level-2 order).
    min_curvature : float
        Void when the correlation surface's curvature along the epipolar line at the peak is
        below this (beyond the paper, section 4's confidence; 0: off).

    Returns
    -------
    Match or None
        ``d = x_nondom - x_dom`` (negative: nearer than the fixation point), ``e`` the vertical
        component, the peak's correlation and curvature; None (void) if no candidate satisfies
        eq. 10, the pattern is too flat, or a check fails.
    """
    kw = _Search(l_disp, min_pattern_std, band_rows, max_candidates, uniqueness, batch)
    got = _register_one(dom, nondom, x, y, kw)
    if got is None or got.curvature < min_curvature:
        return None
    if lr_tolerance <= 0.0:
        return got
    back = _register_one(nondom, dom, x + got.d, y + got.e, kw)
    if back is None or abs(back.d + got.d) > lr_tolerance:
        return None
    return got


def _register_one(dom: Pyramid, nondom: Pyramid, x: float, y: float, s: _Search) -> Match | None:
    """:func:`match_point` without the left-right check (compiled: :func:`_register_nb`)."""
    ok, d, e, peak, curvature = _register_nb(
        dom.levels[0],
        dom.levels[1],
        dom.levels[2],
        nondom.levels[0],
        nondom.levels[1],
        nondom.levels[2],
        dom.shape[0][0],
        dom.shape[0][1],
        dom.shape[1][0],
        dom.shape[1][1],
        dom.shape[2][0],
        dom.shape[2][1],
        x,
        y,
        s.l_disp,
        s.min_pattern_std,
        s.band_rows,
        s.max_candidates,
        s.uniqueness,
        s.batch,
    )
    return Match(d, e, peak, curvature) if ok else None


@njit(cache=True, nogil=True)
def _std(p):  # pragma: no cover - compiled
    """Population standard deviation of a pattern (as ``cv2.meanStdDev``), float64."""
    n = p.size
    m = 0.0
    for v in p.flat:
        m += v
    m /= n
    q = 0.0
    for v in p.flat:
        q += (v - m) * (v - m)
    return math.sqrt(q / n)


@njit(cache=True, nogil=True)
def _mismatch_nb(f, g):  # pragma: no cover - compiled
    """:func:`mismatch` of two equal-size float32 patterns, in float64."""
    n = f.size
    mf = 0.0
    mg = 0.0
    for i in range(f.shape[0]):
        for j in range(f.shape[1]):
            mf += f[i, j]
            mg += g[i, j]
    shift = (mf - mg) / n
    total = 0.0
    for i in range(f.shape[0]):
        for j in range(f.shape[1]):
            total += abs(np.float64(f[i, j]) - np.float64(g[i, j]) - shift)
    return total


@njit(cache=True, nogil=True)
def _register_nb(
    d0,
    d1,
    d2,
    n0,
    n1,
    n2,
    h0,
    w0,
    h1,
    w1,
    h2,
    w2,
    x,
    y,
    l_disp,
    min_std,
    band_rows,
    max_candidates,
    uniqueness,
    batch,
):  # pragma: no cover - compiled
    """Coarse-to-fine registration of one point (section 2.4; module docstring).

    ``d*``/``n*`` are the padded levels of the dominant and non-dominant pyramids,
    ``(h*, w*)`` their unpadded shapes. Returns ``(found, d, e, peak, curvature)``
    (:class:`Match`).
    """
    pad = _PAD
    xi = int(math.floor(x + 0.5))
    yi = int(math.floor(y + 0.5))
    if not (0 <= xi < w0 and 0 <= yi < h0):
        return False, 0.0, 0.0, 0.0, 0.0
    p0 = d0[yi + pad - 3 : yi + pad + 4, xi + pad - 3 : xi + pad + 4]
    if _std(p0) < min_std:
        return False, 0.0, 0.0, 0.0, 0.0
    f5 = d0[yi + pad - 2 : yi + pad + 3, xi + pad - 2 : xi + pad + 3]
    # level 2: 3x3 pattern against a band 3 cells tall, all columns
    x2 = min(xi // 8, w2 - 1)
    y2 = min(yi // 8, h2 - 1)
    p2 = d2[y2 + pad - 1 : y2 + pad + 2, x2 + pad - 1 : x2 + pad + 2]
    by2, r1 = max(y2 - 1, 0), min(y2 + 1, h2 - 1)
    corr2 = _ccoeff_normed(n2[by2 + pad - 1 : r1 + pad + 2, pad - 1 : w2 + pad + 1], p2)
    rows, cols = corr2.shape
    if _std(p2) < 1e-3:
        key = np.empty(rows * cols, np.int64)
        for r in range(rows):
            for c in range(cols):
                key[r * cols + c] = abs(c - x2) * 4 + abs(r + by2 - y2)
        order = np.argsort(key, kind="mergesort")
    else:
        order = np.argsort(-corr2.ravel(), kind="mergesort")
    x1 = min(xi // 4, w1 - 1)
    y1 = min(yi // 4, h1 - 1)
    half_band = band_rows // 2
    # every candidate's level-1 window lies in this surface, computed once (a window's
    # correlations do not depend on the region they are computed in)
    p1 = d1[y1 + pad - 2 : y1 + pad + 3, x1 + pad - 2 : x1 + pad + 3]
    oy1, q1 = max(y1 - 4, 0), min(y1 + 4, h1 - 1)
    corr1 = _ccoeff_normed(n1[oy1 + pad - 2 : q1 + pad + 3, pad - 2 : w1 + pad + 2], p1)
    band0, band1 = max(yi - half_band, 0), min(yi + half_band, h0 - 1)
    tried = order[:max_candidates]
    peak1, found = _level1_peaks(corr1, 0, oy1, x1, y1, tried, cols, -x2, by2 - y2)
    # the level-0 result of each level-1 peak: candidates that reach one level-1 peak have
    # one level-0 search (about one in eight on the bench frames)
    at0 = np.full((h1, w1), -1, np.int64)
    res_c = np.empty(tried.shape[0])
    res_d = np.empty(tried.shape[0], np.int64)
    res_e = np.empty(tried.shape[0], np.int64)
    res_sx = np.empty(tried.shape[0])
    res_sy = np.empty(tried.shape[0])
    res_k = np.empty(tried.shape[0])
    res_ok = np.zeros(tried.shape[0], np.bool_)
    n_res = 0
    batch_of = np.empty(batch, np.int64)
    for b0 in range(0, tried.shape[0], batch):
        m = 0
        for k in range(b0, min(b0 + batch, tried.shape[0])):
            if not found[k]:
                continue
            px, py = peak1[k, 0], peak1[k, 1]
            if at0[py, px] < 0:
                at0[py, px] = n_res
                ok, c, dd, ee, sx, sy, kx = _refine0(
                    n0, p0, xi, yi, xi + 4 * (px - x1), yi + 4 * (py - y1), w0 - 1, band0, band1
                )
                res_ok[n_res], res_c[n_res], res_d[n_res], res_e[n_res] = ok, c, dd, ee
                res_sx[n_res], res_sy[n_res], res_k[n_res] = sx, sy, kx
                n_res += 1
            j = at0[py, px]
            if res_ok[j]:
                # within a batch, eq. 10 is tested best refined (level-0) correlation first
                # (a stable insertion: equal correlations keep the candidates' order)
                i = m
                while i > 0 and res_c[batch_of[i - 1]] < res_c[j]:
                    batch_of[i] = batch_of[i - 1]
                    i -= 1
                batch_of[i] = j
                m += 1
        for i in range(m):
            j = batch_of[i]
            dd, ee = res_d[j], res_e[j]
            g5 = n0[yi + ee + pad - 2 : yi + ee + pad + 3, xi + dd + pad - 2 : xi + dd + pad + 3]
            if _mismatch_nb(f5, g5) <= l_disp:
                if uniqueness > 0.0:
                    rival = -1.0
                    for q in range(m):
                        if abs(res_d[batch_of[q]] - dd) > 1:
                            rival = max(rival, res_c[batch_of[q]])
                    if res_c[j] - rival < uniqueness:
                        return False, 0.0, 0.0, 0.0, 0.0
                return True, dd + res_sx[j], ee + res_sy[j], res_c[j], res_k[j]
    return False, 0.0, 0.0, 0.0, 0.0


@njit(cache=True, nogil=True)
def _level1_peaks(corr, ox, oy, x1, y1, tried, cols, dx2, dy2):  # pragma: no cover - compiled
    """Level 1 of the coarse-to-fine refinement of each tried level-2 candidate.

    Candidate ``idx`` (row-major in a level-2 surface of ``cols`` columns) has the level-2
    disparity ``(idx % cols + dx2, idx // cols + dy2)``; its level-1 peak is the first
    maximum (row-major, as ``cv2.minMaxLoc``) of the level-1 surface ``corr`` (whose
    element [0, 0] is position ``(ox, oy)``) over +/- 2 cells about the up-scaled guess,
    clipped to the surface. Returns the peaks' positions ``(x, y)`` and whether each
    window was non-empty.
    """
    ch, cw = corr.shape
    peaks = np.zeros((tried.shape[0], 2), np.int64)
    found = np.zeros(tried.shape[0], np.bool_)
    for k in range(tried.shape[0]):
        g1x = x1 + 2 * (tried[k] % cols + dx2)
        g1y = y1 + 2 * (tried[k] // cols + dy2)
        c0, c1 = max(g1x - 2 - ox, 0), min(g1x + 2 - ox, cw - 1)
        r0, r1 = max(g1y - 2 - oy, 0), min(g1y + 2 - oy, ch - 1)
        if c0 <= c1 and r0 <= r1:
            c, r = _first_max(corr, r0, r1, c0, c1)
            peaks[k, 0] = c + ox
            peaks[k, 1] = r + oy
            found[k] = True
    return peaks, found


@njit(cache=True, nogil=True)
def _refine0(image0, p0, xi, yi, g0x, g0y, last, band0, band1):  # pragma: no cover - compiled
    """Level 0 of the coarse-to-fine refinement: +/- 4 px about the up-scaled guess
    ``(g0x, g0y)``, inside the band, and the sub-pixel peak: ``(found, corr0, d, e, sub_x,
    sub_y, curvature)``."""
    x0, x1 = max(g0x - 4, 0), min(g0x + 4, last)
    y0, y1 = max(g0y - 4, band0), min(g0y + 4, band1)
    if x0 > x1 or y0 > y1:
        return False, 0.0, 0, 0, 0.0, 0.0, 0.0
    region = image0[y0 + _PAD - 3 : y1 + _PAD + 4, x0 + _PAD - 3 : x1 + _PAD + 4]
    peak, cx, cy, sx, sy, kx = _subpixel_peak(_ccoeff_normed(region, p0))
    return True, peak, cx + x0 - xi, cy + y0 - yi, sx, sy, kx


def register(
    dominant: np.ndarray,
    nondominant: np.ndarray,
    points: list[tuple[float, float]] | np.ndarray,
    *,
    pyramids: tuple[Pyramid, Pyramid] | None = None,
    **settings: Any,
) -> list[tuple[float, float] | None]:
    """Register dominant-image points on the non-dominant image (section 2.4, eqs. 6-10).

    Parameters
    ----------
    dominant, nondominant : (H, W) uint8 arrays
        The stereo pair (dominant = left camera).
    points : sequence of (x, y)
        Points of the dominant image (target centroids).
    pyramids : (Pyramid, Pyramid), optional
        Pre-built pyramids of the two images.
    **settings
        The keywords of :func:`match_point` (``l_disp``, ``min_pattern_std``,
        ``band_rows``, ``max_candidates``, ``lr_tolerance``, ``uniqueness``; ``batch`` and
        ``min_curvature`` optional).

    Returns
    -------
    list
        For each point, its disparity ``(d*, e*)`` in pixels, or None where void.

    References
    ----------
    Section 2.4, eqs. 6-10; Sun (1997) for the fast correlation estimators.
    """
    if dominant.shape != nondominant.shape:
        raise ValueError(
            f"both images must have one shape; got {dominant.shape} and {nondominant.shape}"
        )
    pd, pn = pyramids if pyramids is not None else (pyramid(dominant), pyramid(nondominant))
    return [register_point(pd, pn, float(px), float(py), **settings) for px, py in points]


def digital_vergence(image: np.ndarray, head: HeadState, f_u: float) -> np.ndarray:
    """The non-dominant image as a camera verged at ``verg_nondom`` would see it.

    With a digital non-dominant vergence (a pan-tilt unit carrying both cameras on one pan
    axis, the dominant vergence) the camera physically points along ``verg_dom``; the
    vergence the tracker controls is applied as the rotation homography of the difference,
    so that registration and the vergence loop work as with a motor (section 2.4, 2.6).
    """
    h, w = image.shape
    hom = stabilising_homography(head.tilt, head.verg_dom, head.tilt, head.verg_nondom, f_u, w, h)
    return cv2.warpPerspective(
        image, hom, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )


def register_with(
    params: Params,
    dom: Pyramid,
    nondom: Pyramid,
    points: list[tuple[float, float]] | np.ndarray,
    relative_vergence: float = 0.0,
) -> list[Match | None]:
    """:func:`match_point` at each point with ``params``' registration settings (eq. 10's
    L_disp, the pattern floor, the band, the candidates and the checks beyond the paper), or
    the matcher ``disparity_matcher`` names (:mod:`tracker.census`, :mod:`tracker.semiglobal`),
    void where fixating the match would take the head's relative vergence (``relative_vergence``
    now, rad; 0: parallel cameras) out of its bounds (:func:`within_vergence_bounds`)."""
    centre_x = image_centre(dom.shape[0][1], dom.shape[0][0])[0]
    if params.disparity_matcher == "census":
        found = _census_matches(params, dom, nondom, points, relative_vergence, centre_x)
    elif params.disparity_matcher == "semiglobal":
        found = _semiglobal_matches(params, dom, nondom, points, relative_vergence, centre_x)
    else:
        found = [
            match_point(
                dom,
                nondom,
                float(x),
                float(y),
                l_disp=params.l_disp,
                min_pattern_std=params.min_pattern_std,
                band_rows=params.band_rows,
                max_candidates=params.max_candidates,
                lr_tolerance=params.lr_tolerance,
                uniqueness=params.uniqueness,
                min_curvature=params.min_disparity_curvature,
            )
            for x, y in points
        ]
    return [
        m
        if m is None or within_vergence_bounds(m.d, float(x) - centre_x, relative_vergence, params)
        else None
        for m, (x, _) in zip(found, points, strict=True)
    ]


def _census_matches(
    params: Params,
    dom: Pyramid,
    nondom: Pyramid,
    points: list[tuple[float, float]] | np.ndarray,
    relative: float,
    centre_x: float,
) -> list[Match | None]:
    """:func:`tracker.census.census_match` at each point (``disparity_matcher = "census"``):
    the disparity range the head can fixate, the pattern floor, the band, the support, the
    uniqueness and left-right checks of ``params``; the peak's curvature floor as for the
    pyramid."""
    w = dom.shape[0][1]
    a, b = _level0(dom), _level0(nondom)
    lazy_a, lazy_b = LazyCensus(a), LazyCensus(b)
    # rows the searches read: the other image's about the band, the dominant's also about the
    # band of the match's row, which the left-right check searches back from
    half = params.band_rows // 2
    reach_a, reach_b = 2 * half + params.census_support, half + params.census_support
    out: list[Match | None] = []
    for x, y in points:
        xi, yi = _pixel(x, y)
        if not _registrable(dom, xi, yi, params.min_pattern_std):
            out.append(None)
            continue
        ca, cb = lazy_a.rows(yi - reach_a, yi + reach_a), lazy_b.rows(yi - reach_b, yi + reach_b)
        got = census_match(
            ca,
            cb,
            a,
            b,
            xi,
            yi,
            d_range=disparity_range(xi, xi - centre_x, relative, params, w),
            band_rows=params.band_rows,
            support=params.census_support,
            gamma=params.census_gamma,
            uniqueness=params.census_uniqueness,
            lr_tolerance=params.lr_tolerance,
        )
        out.append(None if got is None or got.curvature < params.min_disparity_curvature else got)
    return out


def _semiglobal_matches(
    params: Params,
    dom: Pyramid,
    nondom: Pyramid,
    points: list[tuple[float, float]] | np.ndarray,
    relative: float,
    centre_x: float,
) -> list[Match | None]:
    """:mod:`tracker.semiglobal` at each point (``disparity_matcher = "semiglobal"``): one map
    of the pair over the disparities the head can fixate within ``sgm_reach`` of zero
    (:func:`image_range`), then each point's vote (void where it lands off the non-dominant
    image), the pattern floor, and the curvature floor when one is set (> 0): the curvature is
    the point's own census similarity's at the voted disparity, which need not be its least
    cost (:func:`tracker.semiglobal.similarity`). No point, no map."""
    w = dom.shape[0][1]
    cells = [_pixel(x, y) for x, y in points]
    wanted = [_registrable(dom, xi, yi, params.min_pattern_std) for xi, yi in cells]
    d_range = image_range(relative, params, w, centre_x)
    if not any(wanted) or d_range[1] < d_range[0]:
        return [None] * len(cells)
    a, b = _level0(dom), _level0(nondom)
    disp, cost = disparity_map(
        a,
        b,
        d_range,
        p1=params.sgm_p1,
        p2=params.sgm_p2,
        uniqueness=params.sgm_uniqueness,
        lr_tolerance=params.lr_tolerance,
    )
    out: list[Match | None] = []
    for (xi, yi), ok in zip(cells, wanted, strict=True):
        if not ok:
            out.append(None)
            continue
        d = vote(disp, a, xi, yi, gamma=params.census_gamma, agreement=params.sgm_agreement)
        # the vote takes its neighbours' disparity: it may land off the non-dominant image
        # (whose pixels span -0.5 .. w - 0.5 about their centres)
        if d is None or not -0.5 <= xi + d <= w - 0.5:
            out.append(None)
            continue
        k = min(max(int(round(d)) - d_range[0], 0), cost.shape[2] - 1)
        peak, curvature = similarity(cost, xi, yi, k)
        # the voted disparity need not be the point's own least cost: its curvature there may
        # be negative, and a floor of 0 is off
        flat = params.min_disparity_curvature > 0.0 and curvature < params.min_disparity_curvature
        out.append(None if flat else Match(d, 0.0, peak, curvature))
    return out


def image_range(relative: float, params: Params, width: int, centre_x: float) -> tuple[int, int]:
    """The whole-pixel disparities a search of the whole image tries: those the head can
    fixate at some column (:func:`disparity_range`), within ``sgm_reach`` px of zero;
    ``(0, -1)`` (empty) when nothing is left."""
    ranges = [disparity_range(x, x - centre_x, relative, params, width) for x in range(width)]
    found = [r for r in ranges if r[0] <= r[1]]
    if not found:
        return (0, -1)
    reach = int(math.floor(params.sgm_reach))
    first = max(min(r[0] for r in found), -reach)
    last = min(max(r[1] for r in found), reach)
    return (first, last) if first <= last else (0, -1)


def _level0(pyr: Pyramid) -> np.ndarray:
    """The full-resolution image of a pyramid, without its padding."""
    h, w = pyr.shape[0]
    return pyr.levels[0][pyr.pad : pyr.pad + h, pyr.pad : pyr.pad + w]


def _pixel(x: float, y: float) -> tuple[int, int]:
    """The pixel a point lies on (rounded half up)."""
    return int(math.floor(float(x) + 0.5)), int(math.floor(float(y) + 0.5))


def _registrable(dom: Pyramid, xi: int, yi: int, min_pattern_std: float) -> bool:
    """Whether pixel ``(xi, yi)`` lies on the dominant image and its 7 x 7 pattern has the
    contrast the pattern floor asks (:func:`_pattern0`)."""
    h, w = dom.shape[0]
    inside = 0 <= xi < w and 0 <= yi < h
    return inside and _std(_pattern0(dom.levels[0], xi, yi)) >= min_pattern_std


def _pattern0(level0: np.ndarray, xi: int, yi: int) -> np.ndarray:
    """The 7 x 7 level-0 pattern about ``(xi, yi)`` of a padded level (reflected border), the
    one whose contrast :func:`_register_nb` tests against ``min_pattern_std``."""
    return level0[yi + _PAD - 3 : yi + _PAD + 4, xi + _PAD - 3 : xi + _PAD + 4]


def disparity_range(
    x: int, e_x: float, relative: float, params: Params, width: int
) -> tuple[int, int]:
    """The whole-pixel disparities a stereo search tries for a point at column ``x``: those
    the head could fixate (:func:`within_vergence_bounds`) that land on the non-dominant image.

    Parameters
    ----------
    x : int
        Column of the point on the dominant image.
    e_x : float
        Its offset from the dominant image's centre column (px).
    relative : float
        The present relative vergence (rad, non-dominant less dominant).
    params : Params
        ``f_u`` and the vergence bounds (``vergence_bounds``, ``max_convergence``,
        ``max_divergence``).
    width : int
        Image width (px).

    Returns
    -------
    (int, int)
        Least and greatest disparity ``x_nondom - x_dom``: the inverse of
        :func:`tracker.geometry.fixation_vergence` at the bounds, clipped to ``-x .. width - 1
        - x``; ``(0, -1)`` (empty) when nothing is left.
    """
    lo, hi = vergence_bounds_of(params)
    toward = math.atan(e_x / params.f_u) - relative
    half = math.pi / 2 - 1e-9

    def disparity_at(angle: float) -> float:
        return params.f_u * math.tan(min(max(angle + toward, -half), half)) - e_x

    first = max(-x, math.ceil(disparity_at(lo)))
    last = min(width - 1 - x, math.floor(disparity_at(hi)))
    return (first, last) if first <= last else (0, -1)


def within_vergence_bounds(d: float, e_x: float, relative: float, params: Params) -> bool:
    """Whether the non-dominant camera could fixate a point with disparity ``d`` seen ``e_x``
    px from the dominant image's centre column: the relative vergence it takes
    (:func:`tracker.geometry.fixation_vergence`) lies within ``max_convergence`` /
    ``max_divergence``. A match beyond them (a point nearer than the nearest fixation, or
    beyond infinity) is a false one: stereo matchers bound their disparity range so."""
    lo, hi = vergence_bounds_of(params)
    return lo <= fixation_vergence(relative, e_x, d, params.f_u) <= hi
