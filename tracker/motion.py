"""Motion detection with image stabilisation (section 2.1, eq. 1).

The moving pixels of the dominant image are those where the grey-level opening of the
stabilised frame difference exceeds a threshold AND the present image has a strong Prewitt
gradient ("a moving target possesses a much richer texture than its surrounding background").
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

__all__ = ["stabilise", "prewitt_magnitude", "moving_pixels"]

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
    # A pixel is valid only if its whole bilinear footprint has a source.
    cover = cv2.warpPerspective(
        _full(h, w),
        homography,
        (w, h),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )
    _, valid = cv2.threshold(cover, 254, 255, cv2.THRESH_BINARY)
    return stab, valid


@functools.lru_cache(maxsize=8)
def _full(h: int, w: int) -> np.ndarray:
    img = np.full((h, w), 255, np.uint8)
    img.flags.writeable = False
    return img


def prewitt_magnitude(image: np.ndarray) -> np.ndarray:
    """Prewitt gradient magnitude ``sqrt(gx^2 + gy^2)`` as float32 (section 2.1).

    Borders are replicated. A vertical step of height h gives magnitude 3 h.
    """
    img = image.astype(np.float32)
    gx = cv2.filter2D(img, cv2.CV_32F, _PREWITT_X, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.filter2D(img, cv2.CV_32F, _PREWITT_Y, borderType=cv2.BORDER_REPLICATE)
    return cv2.magnitude(gx, gy)


def moving_pixels(
    present: np.ndarray,
    previous: np.ndarray,
    homography: np.ndarray | None = None,
    *,
    opening_size: int = 3,
    motion_threshold: float = 12.0,
    gradient_threshold: float = 40.0,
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
    if present.shape != previous.shape or present.ndim != 2:
        raise ValueError(
            f"present and previous must be 2-D images of one shape; got {present.shape} "
            f"and {previous.shape}"
        )
    stab, valid = stabilise(previous, homography)
    diff = cv2.absdiff(present, stab)
    if homography is not None:
        diff = cv2.bitwise_and(diff, valid)
    if opening_size > 1:
        kernel = np.ones((opening_size, opening_size), np.uint8)
        diff = cv2.morphologyEx(diff, cv2.MORPH_OPEN, kernel, borderType=cv2.BORDER_REPLICATE)
    _, motion = cv2.threshold(diff, motion_threshold, 1, cv2.THRESH_BINARY)
    grad = prewitt_magnitude(present)
    textured = (grad > gradient_threshold).view(np.uint8)
    return cv2.bitwise_and(motion, textured)
