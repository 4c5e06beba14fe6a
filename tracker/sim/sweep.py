"""The head's own sweep: a fixed pursuit pattern that ignores the tracker (scenario E and
``otelo run --source virtual:IMAGE --sweep``).

Over a world in which nothing moves, every target the tracker finds while the head sweeps is
false: the share of frames with any target measures how well motion detection survives head
motion (section 2.1's stabilisation and its residues).
"""

from __future__ import annotations

import math

from tracker.types import HeadCommand

__all__ = ["SWEEP_RADIUS_DEG", "sweep_velocity"]

SWEEP_RADIUS_DEG = 4.0
"""Radius of the circular pursuit pattern (degrees of tilt and vergence)."""


def sweep_velocity(t: float, speed_deg: float) -> HeadCommand:
    """The sweep's velocity command at time ``t`` (s): a circle at ``speed_deg`` deg/s.

    Vergence ``-v sin(w t)``, tilt ``v cos(w t)`` (both cameras alike), ``w = v / r`` with
    ``r =`` :data:`SWEEP_RADIUS_DEG`: the optical axis runs round a circle of radius r, at
    every speed through every direction of the image.
    """
    v = math.radians(speed_deg)
    omega = speed_deg / SWEEP_RADIUS_DEG
    verg = -v * math.sin(omega * t)
    return HeadCommand("velocity", tilt=v * math.cos(omega * t), verg_dom=verg, verg_nondom=verg)
