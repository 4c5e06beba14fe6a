"""The head's image motion from the encoders, refined by registering the two images.

Section 2.1 stabilises ``I_{t-1}`` with the rotation the encoders measured and names what
spoils it: "delays between image acquisition and encoder reading", encoder resolution, an
optical centre off the rotation axis. On real images each pixel of misregistration at an edge
is a false moving pixel. Decision beyond the paper (``stabilisation = "registered"``): the
encoder homography ``H`` is kept as the model and seed, and the residual image translation
``d`` left after it is measured by image registration and composed with it,
``H' = T(d) H``. The registration is Lucas-Kanade (Gauss-Newton on the brightness constancy of
the two images, Lucas & Kanade 1981) for a translation, on a coarse-to-fine pyramid of
Gaussian-reduced images (``cv2.pyrDown``; 80 pixels wide at 160 x 120, a quarter of the
width above 320), iterated to convergence, with

- the fovea (the central ``fovea_fraction`` of each side) left out: that is where the tracked
  target is, and it moves; the periphery is mostly background;
- the pixels that moved in the last frame, grown by ``registration_exclusion`` (6 px at
  160 px wide), left out: Huber weights alone did not make it robust to the walkers of a
  crowd (``vtest.avi``, frames 0-399, the head moving: 6.1 % of the moving pixels lay off
  every person, 2.0 % with exact encoders alone, 3.1 % with the exclusion; centroid on a
  person 83 % against 93 %). A redescending (Tukey) weight instead did as well there but
  let a 20 ms encoder delay through on fast sweeps (building.jpg at 20 deg/s: 6 % false
  frames against 0 %);
- Huber weights on the residuals (robust to the rest of the moving objects);
- the result kept only if it is below ``max_shift`` pixels and the system is well
  conditioned (an untextured periphery cannot be registered): otherwise ``H`` is used as is.

A translation suffices: between two frames 40 ms apart the residual of a pure rotation is a
rotation of a fraction of a degree, which moves every pixel of a 160 x 120 image by the same
amount to within hundredths of a pixel. ``stabilisation = "encoders"`` is the paper's.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit

from .types import HeadState

__all__ = ["Refinement", "refine_homography", "working_image", "extrapolate_head"]

_WORK_WIDTH = 80  # the image is reduced to about max(this, width / 4) pixels wide
_ITERATIONS = 4  # Gauss-Newton steps per level at most
_HUBER = 8.0  # grey levels: residuals beyond this get the weight HUBER / |r|
_MIN_EIGEN = 1e-3  # smallest eigenvalue of the normal matrix per pixel (grey^2 / px^2)


@dataclass(frozen=True)
class Refinement:
    """The refined stabilising homography and what registration measured.

    Attributes
    ----------
    homography : (3, 3) array
        ``T(shift) H`` when accepted, else the encoders' ``H``.
    shift : (float, float)
        Residual translation measured after ``H`` (pixels of the full image).
    accepted : bool
        Whether ``shift`` was applied.
    reduced : (h, w) float32 array
        The present image at the working level (:func:`working_image`), to be handed back
        as ``previous_reduced`` when this image is the previous one.
    """

    homography: np.ndarray
    shift: tuple[float, float]
    accepted: bool
    reduced: np.ndarray


def refine_homography(
    present: np.ndarray,
    previous: np.ndarray,
    homography: np.ndarray | None,
    *,
    fovea_fraction: float,
    max_shift: float,
    exclude: np.ndarray | None = None,
    previous_reduced: np.ndarray | None = None,
) -> Refinement:
    """Refine the encoders' previous-to-present homography by registering the images.

    Parameters
    ----------
    present, previous : (H, W) uint8 arrays
        I_t and I_{t-1} of the dominant camera.
    homography : (3, 3) array or None
        The encoders' previous-to-present map (None: the identity).
    fovea_fraction : float
        Side of the central region left out of the registration, as a fraction of each
        image side (the fovea of section 2.2.1).
    max_shift : float
        Largest correction accepted (pixels).
    exclude : (H, W) uint8 array, optional
        Non-zero where the registration must not look: the pixels that moved in the last
        frame, grown (the engine's ``registration_exclusion``).
    previous_reduced : (h, w) float32 array, optional
        ``working_image(previous)``, when known (``Refinement.reduced`` of the step that had
        ``previous`` as its present image).

    Returns
    -------
    Refinement

    References
    ----------
    Section 2.1 (stabilisation and its error sources); Lucas & Kanade (1981); Bouguet (2000)
    for the pyramidal scheme.
    """
    base = np.eye(3) if homography is None else np.asarray(homography, np.float64)
    scale = float(2 ** _levels(present.shape[1]))
    p_img = working_image(present)
    p_img.flags.writeable = False  # kept as the next steps' previous_reduced
    s_img = working_image(previous) if previous_reduced is None else previous_reduced
    # the previous image stabilised at the working level: D H D^-1, D = diag(1/s, 1/s, 1)
    hom_level = base * _level_factors(scale)
    lh, lw = p_img.shape
    stab = cv2.warpPerspective(
        s_img,
        hom_level,
        (lw, lh),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=-1.0,
    )
    weight = _periphery(lh, lw, fovea_fraction) * (stab >= 0.0)  # float32
    if exclude is not None:
        small = cv2.resize(exclude, (lw, lh), interpolation=cv2.INTER_AREA)
        weight = weight * (small == 0)
    d = _lucas_kanade(p_img, stab, weight)
    if d is None:
        return Refinement(base, (0.0, 0.0), False, p_img)
    shift = (float(d[0] * scale), float(d[1] * scale))
    if not (abs(shift[0]) <= max_shift and abs(shift[1]) <= max_shift):  # or not finite
        return Refinement(base, shift, False, p_img)
    move = np.array([[1.0, 0.0, shift[0]], [0.0, 1.0, shift[1]], [0.0, 0.0, 1.0]])
    return Refinement(move @ base, shift, True, p_img)


def working_image(image: np.ndarray) -> np.ndarray:
    """A uint8 image reduced by ``cv2.pyrDown`` to the working level of the registration
    (:func:`_levels`), as float32."""
    for _ in range(_levels(image.shape[1])):
        image = cv2.pyrDown(image)
    return image.astype(np.float32)


def _levels(width: int) -> int:
    """Pyramid reductions that bring ``width`` to about ``max(_WORK_WIDTH, width / 4)``."""
    n = 0
    target = max(_WORK_WIDTH, width / 4.0)
    while width > 1.5 * target and width >= 32:
        width = (width + 1) // 2
        n += 1
    return n


@functools.lru_cache(maxsize=8)
def _level_factors(scale: float) -> np.ndarray:
    """``D H D^-1 = H * F`` elementwise, ``D = diag(1/s, 1/s, 1)``: the factors ``F``."""
    f = np.array([[1.0, 1.0, 1.0 / scale], [1.0, 1.0, 1.0 / scale], [scale, scale, 1.0]])
    f.flags.writeable = False
    return f


@functools.lru_cache(maxsize=8)
def _periphery(h: int, w: int, fovea_fraction: float) -> np.ndarray:
    """1 outside the central fovea and a 2-pixel border, 0 inside (float32, read-only)."""
    m = np.zeros((h, w), np.float32)
    m[2:-2, 2:-2] = 1.0
    fw, fh = int(round(w * fovea_fraction)), int(round(h * fovea_fraction))
    x0, y0 = (w - fw) // 2, (h - fh) // 2
    m[y0 : y0 + fh, x0 : x0 + fw] = 0.0
    m.flags.writeable = False
    return m


def _lucas_kanade(p: np.ndarray, s: np.ndarray, weight: np.ndarray) -> tuple[float, float] | None:
    """Translation d with ``s(x) ~ p(x + d)``, Gauss-Newton with Huber weights.

    ``weight`` is 1 where a pixel counts and 0 elsewhere (float32). Returns None when the
    weighted normal matrix is ill conditioned (no texture). Each step's five sums come from
    one compiled pass over the pixels (:func:`_normal_sums`).
    """
    h, w = p.shape
    gx = cv2.Scharr(p, cv2.CV_32F, 1, 0, scale=1.0 / 32.0).ravel()
    gy = cv2.Scharr(p, cv2.CV_32F, 0, 1, scale=1.0 / 32.0).ravel()
    weight = weight.ravel()
    pf = p.ravel()
    n = float(cv2.countNonZero(weight))  # the sum of a 0/1 mask
    if n < 16.0:
        return None
    dx = dy = 0.0
    for _ in range(_ITERATIONS):
        if dx or dy:
            move = np.float32([[1.0, 0.0, dx], [0.0, 1.0, dy]])
            moved = cv2.warpAffine(
                s, move, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
            ).ravel()
        else:
            moved = s.ravel()
        axx, axy, ayy, bx, by = _normal_sums(moved, pf, gx, gy, weight)
        det = axx * ayy - axy * axy
        # smallest eigenvalue of [[axx, axy], [axy, ayy]]
        low = 0.5 * (axx + ayy) - ((0.25 * (axx - ayy) ** 2) + axy * axy) ** 0.5
        if not (low >= _MIN_EIGEN * n and det > 0.0):  # ill conditioned, or not finite
            return None
        sx, sy = (ayy * bx - axy * by) / det, (axx * by - axy * bx) / det
        dx, dy = dx + sx, dy + sy
        if max(abs(sx), abs(sy)) < 0.01:
            break
    return dx, dy


@njit(cache=True, nogil=True, fastmath=True)
def _normal_sums(moved, pf, gx, gy, weight):  # pragma: no cover - compiled
    """The Gauss-Newton sums of one step, in one pass (float64 accumulators).

    For the residuals ``r = moved - pf`` and the Huber weights ``q = weight min(1, HUBER /
    |r|)``: ``(sum q gx^2, sum q gx gy, sum q gy^2, sum q r gx, sum q r gy)``.
    """
    huber = np.float32(_HUBER)
    axx = axy = ayy = bx = by = 0.0
    for i in range(moved.shape[0]):
        r = moved[i] - pf[i]
        q = weight[i] * (huber / max(abs(r), huber))
        u, v = gx[i], gy[i]
        qu, qv = q * u, q * v
        axx += qu * u
        axy += qu * v
        ayy += qv * v
        bx += qu * r
        by += qv * r
    return axx, axy, ayy, bx, by


def extrapolate_head(
    head: HeadState, lag: float, commanded: tuple[float, float, float] | None
) -> HeadState:
    """Encoder angles carried forward over a known reading lag (section 2.1 names "delays
    between image acquisition and encoder reading" among the causes of bad stabilisation).

    The velocity used is the last one commanded (the head reaches it within milliseconds,
    while a lagging reading still reports the old one), else the reading's own.
    """
    vt, vd, vn = commanded or (head.tilt_vel, head.verg_dom_vel, head.verg_nondom_vel)
    return HeadState(
        tilt=head.tilt + vt * lag,
        verg_dom=head.verg_dom + vd * lag,
        verg_nondom=head.verg_nondom + vn * lag,
        tilt_vel=head.tilt_vel,
        verg_dom_vel=head.verg_dom_vel,
        verg_nondom_vel=head.verg_nondom_vel,
        ballistic=head.ballistic,
    )
