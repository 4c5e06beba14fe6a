"""Camera geometry shared by the engine and the simulator (SPEC.md, Geometry and conventions).

Camera frame: x right, y down, z forward (optical axis). Image: x = column, y = row, origin at
the top-left pixel centre; the principal point is the image centre ``((W-1)/2, (H-1)/2)``.

Head axes: a common tilt about the base x axis, then each camera's vergence about the tilt
platform's vertical axis. Positive vergence turns the optical axis towards +x of the image
(the scene then moves towards -x); positive tilt turns it towards +y.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .params import Params

__all__ = [
    "image_centre",
    "intrinsics",
    "rot_tilt",
    "rot_verg",
    "camera_rotation",
    "stabilising_homography",
    "fixation_vergence",
    "vergence_bounds",
    "vergence_bounds_of",
]


def image_centre(width: int, height: int) -> tuple[float, float]:
    """Principal point ``(cx, cy)`` in pixel coordinates."""
    return (width - 1) / 2.0, (height - 1) / 2.0


def intrinsics(f_u: float, width: int, height: int) -> np.ndarray:
    """Pinhole matrix K with square pixels and the principal point at the image centre."""
    cx, cy = image_centre(width, height)
    return np.array([[f_u, 0.0, cx], [0.0, f_u, cy], [0.0, 0.0, 1.0]])


def rot_tilt(theta: float) -> np.ndarray:
    """Rotation of the tilt platform: positive ``theta`` turns the optical axis towards +y."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


def rot_verg(gamma: float) -> np.ndarray:
    """Rotation of a vergence axis: positive ``gamma`` turns the optical axis towards +x."""
    c, s = math.cos(gamma), math.sin(gamma)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def camera_rotation(tilt: float, verg: float) -> np.ndarray:
    """Camera-to-base rotation ``R`` (a base-frame direction d is seen along ``R.T @ d``)."""
    return rot_tilt(tilt) @ rot_verg(verg)


def stabilising_homography(
    prev_tilt: float,
    prev_verg: float,
    tilt: float,
    verg: float,
    f_u: float,
    width: int,
    height: int,
) -> np.ndarray:
    """Homography taking a pixel of the previous image to the current one (SPEC.md section 1).

    For a pure rotation of the camera about its optical centre the map is ``K R2^T R1 K^-1``
    where ``R1``, ``R2`` are the camera rotations at the two frames, measured by the encoders.
    With the head still it is the identity.
    """
    k, k_inv = _pinhole(f_u, width, height)
    r = _kept_rotation(tilt, verg).T @ _kept_rotation(prev_tilt, prev_verg)
    return k @ r @ k_inv


@functools.lru_cache(maxsize=4)
def _pinhole(f_u: float, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """K and its inverse (read-only), remembered: every homography of a run uses one."""
    cx, cy = image_centre(width, height)
    k = np.array([[f_u, 0.0, cx], [0.0, f_u, cy], [0.0, 0.0, 1.0]])
    k_inv = np.array([[1.0 / f_u, 0.0, -cx / f_u], [0.0, 1.0 / f_u, -cy / f_u], [0.0, 0.0, 1.0]])
    k.flags.writeable = k_inv.flags.writeable = False
    return k, k_inv


@functools.lru_cache(maxsize=16)
def _kept_rotation(tilt: float, verg: float) -> np.ndarray:
    """:func:`camera_rotation`, read-only and remembered: a tracker's frame reading is the
    present one of several homographies, then the previous one of the next frame's."""
    r = camera_rotation(tilt, verg)
    r.flags.writeable = False
    return r


def fixation_vergence(relative: float, e_x: float, disparity: float, f_u: float) -> float:
    """The relative vergence (rad, non-dominant less dominant) at which the non-dominant
    camera fixates a point seen ``e_x`` px from the dominant image's centre column with
    ``disparity`` px (``x_nondom - x_dom``), from the present ``relative`` vergence.

    The non-dominant camera turns by the angle between where the point lies on its image
    and where the dominant camera sees it (the increment of eq. 12); the dominant camera's
    own turn to it does not change the difference.
    """
    return relative + math.atan((e_x + disparity) / f_u) - math.atan(e_x / f_u)


def vergence_bounds(
    on: bool, max_convergence_deg: float, max_divergence_deg: float
) -> tuple[float, float]:
    """The relative vergences (rad) a fixation may take: ``(-max_convergence,
    +max_divergence)``, or ``(-inf, inf)`` when ``on`` is False; a converging head has a
    negative relative vergence."""
    if not on:
        return -math.inf, math.inf
    return -math.radians(max_convergence_deg), math.radians(max_divergence_deg)


def vergence_bounds_of(params: Params) -> tuple[float, float]:
    """:func:`vergence_bounds` with ``params``' ``vergence_bounds``, ``max_convergence`` and
    ``max_divergence`` (the one place the three fields are read together)."""
    return vergence_bounds(params.vergence_bounds, params.max_convergence, params.max_divergence)
