"""Motion detection with image stabilisation (section 2.1, eq. 1).

The moving pixels of the dominant image are those where the grey-level opening of the
stabilised frame difference exceeds a threshold AND the present image has a strong Prewitt
gradient ("a moving target possesses a much richer texture than its surrounding background").

Decisions beyond the paper, both about the residue of a stabilisation that is right only to
a fraction of a pixel. On real texture such a stabilisation still leaves much of the edge
contrast in ``|I_t - S|`` (``S = I_{t-1,stab}``) at every high-contrast edge: each image is
an area sample of the scene and the stabilised one is interpolated once more, so a residual
shift of ``delta`` pixels leaves about ``delta |grad I|`` grey levels, and where edges crowd
(windows, foliage, text) the 3 x 3 opening keeps it. A head sweeping at 2-20 deg/s over a
still photograph found false motion in 34-76 % of the frames with eq. 1 as printed (README).

Both apply only to a stabilised (warped) previous image: with the head still the two images
share their sampling and eq. 1 is exact.

- **Edge tolerance** (``edge_tolerance = delta``, default 0, off): the difference is reduced by
  what a misregistration of ``delta`` pixels can explain at that pixel,
  ``D = max(0, |I_t - S| - delta min(|grad I_t|, |grad S|))``, where ``|grad|`` is the
  Prewitt magnitude / 6 (grey levels per pixel on a ramp). The *smaller* of the two images'
  gradients is used: a misregistered edge is an edge in both images, while where an object
  moved, one of the two images shows the background there and keeps the difference.
  Measured (``otelo run --source virtual:... --sweep``, encoder delay 20 ms, noise 2
  counts, views rendered by one bilinear lookup): false-target frames 0-1 % with
  ``delta = 1`` against 32-86 % for eq. 1, and 48 % of eq. 1's moving pixels on the
  pedestrians of ``vtest.avi`` remain (using ``|grad S|`` alone: 35 %). On area-sampled
  views (``scale = 2``), whose aliasing no interpolation of the previous image reproduces, it
  still left up to 7 % (eq. 1: 84-100 %): hence not the default.
- **Shift tolerance** (``shift_tolerance = r``, default 0.5 px): a pixel's difference is how
  far its grey level lies *outside the range* the other image spans within r pixels of it,
  taken both ways and the smaller kept:
  ``D = min(dist(I_t, range_r S), dist(S, range_r I_t))``. For ``r = 1`` the range is the
  3 x 3 min and max; for ``r < 1`` it is shrunk towards the pixel's own value,
  ``[o - r (o - min_3x3 o), o + r (max_3x3 o - o)]``, which for r = 1/2 is exactly the range
  of the values bilinearly interpolated half a pixel away. A misregistration of up to r pixels
  then gives 0. The opening is skipped: it exists to remove thin residues of stabilisation
  (section 2.1), which the range test removes, and after the range test it would also remove
  the thin strips a slow object leaves.
  Measured (views area-sampled, scale 2, lens blur 0.5 px; ``otelo run --source
  virtual:PHOTO?scale=2 --sweep S``): ``r = 0.5`` gives 0-2 % false-target frames on
  building.jpg, astronaut, coffee and camera at 2-20 deg/s (eq. 1: 84-100 %) and keeps the
  simulated walker trackable (scenario C); ``r = 1`` also clears fine fur and long straight
  high-contrast edges (scikit-image's chelsea, rocket: 41-73 % at r = 0.5) but removes most
  of the walker's motion (C lock-on 0.46). The default is the compromise; the issue's
  figures give both.

``edge_tolerance = 0`` and ``shift_tolerance = 0`` are eq. 1 as printed (``preset paper``).
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np
from numba import njit

__all__ = ["stabilise", "prewitt_magnitude", "moving_pixels", "square_kernel"]

_PREWITT_X = np.array([[-1, 0, 1], [-1, 0, 1], [-1, 0, 1]], dtype=np.float32)
_PREWITT_Y = _PREWITT_X.T.copy()
_EYE = np.eye(3)


def stabilise(previous: np.ndarray, homography: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Warp the previous image into the present one's frame (section 2.1, figure 2).

    Parameters
    ----------
    previous : (H, W) uint8 array
        I_{t-1}.
    homography : (3, 3) array or None
        Map from previous to present pixel coordinates (``K R2^T R1 K^-1``, see
        :func:`tracker.geometry.stabilising_homography`). None or the identity: no warp.

    Returns
    -------
    stabilised : (H, W) uint8 array
        I_{t-1, stabilised}.
    valid : (H, W) uint8 array
        255 where the stabilised image has a source pixel, 0 elsewhere.
    """
    h, w = previous.shape
    if homography is None or float(np.abs(homography - _EYE).max()) < 1e-12:
        return previous, np.full((h, w), 255, np.uint8)
    stab = cv2.warpPerspective(
        previous,
        homography,
        (w, h),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )
    return stab, _valid_region(h, w, homography)


def _valid_region(h: int, w: int, homography: np.ndarray) -> np.ndarray:
    """255 where the stabilised image's whole bilinear footprint has a source, 0 elsewhere.

    Pixel ``x`` of the stabilised image samples the previous image at ``H^-1 x``; its
    bilinear footprint lies wholly on the previous image when that point lies in the
    rectangle of its pixel centres, ``[0, w-1] x [0, h-1]``. On each row that is four linear
    inequalities in the column (the denominator of ``H^-1`` is positive over the image), so
    the valid pixels of a row are one interval, found exactly (:func:`_valid_rows`): a few
    microseconds where warping an image of 255s and thresholding it took 45 us at 160 x 120
    on this machine. The warp's definition (a cover above 254 of 255) also counts a point up
    to about 1/510 px outside; this one 1e-9 px (checked against the warp over random
    rotations, tests/test_stages.py). A singular or non-finite homography, or one whose
    inverse's denominator is not positive at every image corner, falls back to the warp.
    """
    valid = _valid_rows(np.asarray(homography, np.float64), h, w)
    return valid if valid.shape == (h, w) else _warped_cover(h, w, homography)


@njit(cache=True, nogil=True)
def _valid_rows(hom, h, w):  # pragma: no cover - compiled
    """Per row, the columns whose point ``hom^-1 x`` lies in ``[0, w-1] x [0, h-1]`` (to
    within ``tol`` source pixels), as 255; an empty array when ``hom`` is singular or not
    finite, or the denominator of ``hom^-1`` is not positive at every corner (it is affine
    in the pixel, so then it is positive over the whole image).
    """
    inv = _inverse3(hom)
    if not np.isfinite(inv).all():
        return np.zeros((0, 0), np.uint8)
    for cx in (0.0, w - 1.0):
        for cy in (0.0, h - 1.0):
            if not inv[2, 0] * cx + inv[2, 1] * cy + inv[2, 2] > 1e-9:
                return np.zeros((0, 0), np.uint8)
    out = np.zeros((h, w), np.uint8)
    tol = 1e-9  # source pixels: rounding of the inverse, far inside OpenCV's leniency
    u_max, v_max = w - 1.0 + tol, h - 1.0 + tol
    for y in range(h):
        lo, hi = 0.0, w - 1.0
        # u = (a x + b)/(g x + e), v = (c x + d)/(g x + e), denominator > 0
        a, b = inv[0, 0], inv[0, 1] * y + inv[0, 2]
        c, d = inv[1, 0], inv[1, 1] * y + inv[1, 2]
        g, e = inv[2, 0], inv[2, 1] * y + inv[2, 2]
        for k in range(4):
            if k == 0:  # u >= -tol
                alpha, beta = a + tol * g, b + tol * e
            elif k == 1:  # u <= w - 1 + tol
                alpha, beta = u_max * g - a, u_max * e - b
            elif k == 2:  # v >= -tol
                alpha, beta = c + tol * g, d + tol * e
            else:  # v <= h - 1 + tol
                alpha, beta = v_max * g - c, v_max * e - d
            # alpha x + beta >= 0
            if alpha > 0.0:
                lo = max(lo, -beta / alpha)
            elif alpha < 0.0:
                hi = min(hi, -beta / alpha)
            elif beta < 0.0:
                hi = -1.0
        if lo > hi:  # also keeps a huge bound (a near-zero alpha) away from int()
            continue
        first = int(math.ceil(lo))
        last = int(math.floor(hi))
        if last >= first:
            out[y, first : last + 1] = 255
    return out


@njit(cache=True, nogil=True)
def _inverse3(m):  # pragma: no cover - compiled
    """Inverse of a 3 x 3 matrix by its adjugate."""
    inv = np.empty((3, 3))
    inv[0, 0] = m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]
    inv[0, 1] = m[0, 2] * m[2, 1] - m[0, 1] * m[2, 2]
    inv[0, 2] = m[0, 1] * m[1, 2] - m[0, 2] * m[1, 1]
    inv[1, 0] = m[1, 2] * m[2, 0] - m[1, 0] * m[2, 2]
    inv[1, 1] = m[0, 0] * m[2, 2] - m[0, 2] * m[2, 0]
    inv[1, 2] = m[0, 2] * m[1, 0] - m[0, 0] * m[1, 2]
    inv[2, 0] = m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]
    inv[2, 1] = m[0, 1] * m[2, 0] - m[0, 0] * m[2, 1]
    inv[2, 2] = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    det = m[0, 0] * inv[0, 0] + m[0, 1] * inv[1, 0] + m[0, 2] * inv[2, 0]
    return inv / det


def _warped_cover(h: int, w: int, homography: np.ndarray) -> np.ndarray:
    """The valid pixels by warping an image of 255s: a pixel is valid only if its whole
    bilinear footprint has a source."""
    cover = cv2.warpPerspective(
        _full(h, w),
        homography,
        (w, h),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )
    _, valid = cv2.threshold(cover, 254, 255, cv2.THRESH_BINARY)
    return valid


def _outside(
    value: np.ndarray, other: np.ndarray, window: np.ndarray, alpha: float = 1.0
) -> np.ndarray:
    """How far ``value`` lies outside ``other``'s range over ``window`` (0 inside), uint8.

    The range is ``[o - alpha (o - min_R o), o + alpha (max_R o - o)]``: with ``alpha = 1``
    the window's min and max; with ``alpha = 1/2`` and a 3 x 3 window, the extremes of the
    values interpolated half a pixel away (``(o + o_neighbour) / 2``).
    """
    lo = cv2.erode(other, window, borderType=cv2.BORDER_REPLICATE)
    hi = cv2.dilate(other, window, borderType=cv2.BORDER_REPLICATE)
    if alpha < 1.0:
        lo = cv2.addWeighted(other, 1.0 - alpha, lo, alpha, 0.0)
        hi = cv2.addWeighted(other, 1.0 - alpha, hi, alpha, 0.0)
    return cv2.max(cv2.subtract(value, hi), cv2.subtract(lo, value))


@functools.lru_cache(maxsize=8)
def square_kernel(side: int) -> np.ndarray:
    """A ``side x side`` structuring element of ones (uint8, read-only, remembered)."""
    k = np.ones((side, side), np.uint8)
    k.flags.writeable = False
    return k


@functools.lru_cache(maxsize=8)
def _full(h: int, w: int) -> np.ndarray:
    img = np.full((h, w), 255, np.uint8)
    img.flags.writeable = False
    return img


def prewitt_magnitude(image: np.ndarray) -> np.ndarray:
    """Prewitt gradient magnitude ``sqrt(gx^2 + gy^2)`` as float32 (section 2.1).

    Borders are replicated. A vertical step of height h gives magnitude 3 h. The image is
    converted to float32 once: OpenCV filters float32 to float32 faster than uint8 to float32,
    and with integer grey levels both give the same exact sums.
    """
    grey = image.astype(np.float32)
    gx = cv2.filter2D(grey, -1, _PREWITT_X, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.filter2D(grey, -1, _PREWITT_Y, borderType=cv2.BORDER_REPLICATE)
    return cv2.magnitude(gx, gy)


def moving_pixels(
    present: np.ndarray,
    previous: np.ndarray,
    homography: np.ndarray | None = None,
    *,
    opening_size: int,
    motion_threshold: float,
    gradient_threshold: float,
    shift_tolerance: float,
    edge_tolerance: float,
) -> np.ndarray:
    """Binary image of the moving pixels of ``present`` (section 2.1, eq. 1).

    Parameters
    ----------
    present, previous : (H, W) uint8 arrays
        I_t and I_{t-1} of the dominant camera.
    homography : (3, 3) array or None
        Previous-to-present map for the head rotation measured by the encoders; None when
        the head did not move.
    opening_size : int
        Side of the square structuring element R of the grey-level opening.
    motion_threshold : float
        A pixel moves when the opened difference is strictly above this grey level.
    gradient_threshold : float
        ... and the Prewitt gradient magnitude of ``present`` is strictly above this.
    shift_tolerance : int
        r of the shift-tolerant difference (module docstring); 0 is eq. 1's ``|I_t - S|``.
    edge_tolerance : float
        delta of the edge tolerance (pixels, module docstring); 0 is eq. 1's difference.

    Returns
    -------
    (H, W) uint8 array, 1 for a moving pixel, 0 elsewhere.

    Notes
    -----
    Eq. 1: ``D = |I_t - I_{t-1,stab}|`` (0 where the stabilised image has no source),
    ``opened = max_R(min_R(D))``, moving = ``(opened > motion_threshold) AND
    (|grad I_t| > gradient_threshold)``. Erosion and dilation use replicated borders.

    References
    ----------
    Bispo & Waldmann, "Attentional management for multiple target tracking by a binocular
    vision head", section 2.1, eq. 1; Murray & Basu (1994) for the opening.
    """
    _check_inputs(present, previous, shift_tolerance, edge_tolerance)
    stab, valid = stabilise(previous, homography)
    warped = stab is not previous
    tolerant = warped and shift_tolerance > 0
    if tolerant:
        diff, valid = _tolerant_difference(present, stab, valid, shift_tolerance)
    else:
        diff = cv2.absdiff(present, stab)
    grad = prewitt_magnitude(present)
    if warped and edge_tolerance > 0.0:
        explained = cv2.min(grad, prewitt_magnitude(stab))
        explained *= np.float32(edge_tolerance / 6.0)
        diff = cv2.subtract(diff.astype(np.float32), explained)
        diff = np.clip(diff, 0.0, 255.0).astype(np.uint8)
    if homography is not None:
        diff = cv2.bitwise_and(diff, valid)
    if opening_size > 1 and not tolerant:
        kernel = np.ones((opening_size, opening_size), np.uint8)
        diff = cv2.morphologyEx(diff, cv2.MORPH_OPEN, kernel, borderType=cv2.BORDER_REPLICATE)
    _, motion = cv2.threshold(diff, motion_threshold, 1, cv2.THRESH_BINARY)
    textured = (grad > gradient_threshold).view(np.uint8)
    return cv2.bitwise_and(motion, textured)


def _check_inputs(
    present: np.ndarray, previous: np.ndarray, shift_tolerance: float, edge_tolerance: float
) -> None:
    """ValueError for images of two shapes or a negative tolerance."""
    if present.shape != previous.shape or present.ndim != 2:
        raise ValueError(
            f"present and previous must be 2-D images of one shape; got {present.shape} "
            f"and {previous.shape}"
        )
    if shift_tolerance < 0 or not edge_tolerance >= 0.0:
        raise ValueError(
            f"shift_tolerance and edge_tolerance must be >= 0; got {shift_tolerance}, "
            f"{edge_tolerance}"
        )


def _tolerant_difference(
    present: np.ndarray, stab: np.ndarray, valid: np.ndarray, shift_tolerance: float
) -> tuple[np.ndarray, np.ndarray]:
    """The shift-tolerant difference (module docstring) and the pixels whose window lies
    wholly on stabilised data."""
    reach = math.ceil(shift_tolerance)
    window = square_kernel(2 * reach + 1)
    alpha = shift_tolerance / reach
    diff = cv2.min(_outside(present, stab, window, alpha), _outside(stab, present, window, alpha))
    valid = cv2.erode(valid, window, borderType=cv2.BORDER_CONSTANT, borderValue=255)
    return diff, valid
