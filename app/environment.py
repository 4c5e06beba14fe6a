"""The software a figure was measured with: versions of the packages that shape the numbers.

A closed loop amplifies small numerical differences: the same ``vtest.avi`` run (issue 9's
evaluation) gave a tracked centroid on a person in 89.3, 92.4, 92.1 and 89.7 % of its tracked
frames with OpenCV 4.13, 4.14, 5.0 and 5.1 (numpy 2.4.6, numba 0.68.1), every other figure
moving by up to 2 points too. Every run report therefore says what it ran on
(:func:`package_versions`, ``versions`` in the JSON of ``otelo run`` and ``otelo
eval-stereo``).
"""

from __future__ import annotations

import platform
from importlib.metadata import PackageNotFoundError, version

__all__ = ["MEASURING_PACKAGES", "package_versions"]

MEASURING_PACKAGES = ("otelo", "numpy", "opencv-python-headless", "numba", "scikit-image")
"""The distributions whose versions a report records (the tracker's arithmetic, the
simulator's textures)."""


def package_versions() -> dict[str, str | None]:
    """``{"python": "3.11.7", "cv2": "5.1.0", "numpy": "2.4.6", ...}``: the distributions'
    versions (None for one not installed), and ``cv2``, the OpenCV that is imported, whichever
    distribution (headless, contrib) brought it."""
    import cv2

    out: dict[str, str | None] = {"python": platform.python_version(), "cv2": cv2.__version__}
    for name in MEASURING_PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out
