"""Head geometry for the console's 3-D view: camera poses from the encoder angles, and the
closest point of the two optical axes (drawing only; nothing of the tracker).
"""

from __future__ import annotations

import numpy as np

from tracker.geometry import camera_rotation

__all__ = ["BASE_TO_WORLD", "OBJECT_COLOURS", "camera_poses", "fixation_point"]

BASE_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
"""Head base frame (x right, y down, z forward) to viser's world frame (z up, y forward)."""


OBJECT_COLOURS = ("#ff7f0e", "#9467bd", "#17becf", "#8c564b", "#e377c2", "#bcbd22")
"""Colours of the true objects in the 3-D view (no red: red is the fixation point)."""


def camera_poses(
    tilt: float, verg_dom: float, verg_nondom: float, baseline: float
) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``((C_dom, R_dom), (C_nondom, R_nondom))`` in the base frame.

    The dominant camera is the left one (x = -baseline / 2); R is camera-to-base.
    """
    dom = (np.array([-baseline / 2.0, 0.0, 0.0]), camera_rotation(tilt, verg_dom))
    nd = (np.array([baseline / 2.0, 0.0, 0.0]), camera_rotation(tilt, verg_nondom))
    return dom, nd


def fixation_point(
    c1: np.ndarray,
    d1: np.ndarray,
    c2: np.ndarray,
    d2: np.ndarray,
    fallback: float = 3.0,
    max_range: float = 30.0,
) -> tuple[np.ndarray, bool]:
    """Closest point of two optical axes (midpoint of their common perpendicular).

    Returns ``(point, converging)``; when the axes are parallel or meet behind the cameras,
    the point ``fallback`` metres ahead of the baseline's middle and False.
    """
    d1 = d1 / np.linalg.norm(d1)
    d2 = d2 / np.linalg.norm(d2)
    w0 = c1 - c2
    a, b, c = float(d1 @ d1), float(d1 @ d2), float(d2 @ d2)
    d, e = float(d1 @ w0), float(d2 @ w0)
    den = a * c - b * b
    if den > 1e-10:
        s = (b * e - c * d) / den
        t = (a * e - b * d) / den
        if 0.0 < s < max_range and 0.0 < t < max_range:
            return (c1 + s * d1 + c2 + t * d2) / 2.0, True
    mid = (c1 + c2) / 2.0
    ahead = d1 + d2
    ahead = ahead / (np.linalg.norm(ahead) or 1.0)
    return mid + fallback * ahead, False
