"""The soft limits' arithmetic of the safety layer (rule 4 of :mod:`app.heads.safety`)."""

from __future__ import annotations

import math

__all__ = ["max_speed_toward_limit"]


def max_speed_toward_limit(dist: float, accel: float, horizon: float) -> float:
    """Largest speed ``v >= 0`` with ``v T + v^2 / (2 a) <= dist``.

    Going on at ``v`` for the horizon ``T`` then braking at ``a`` covers exactly ``dist``.
    """
    if dist <= 0.0:
        return 0.0
    t = horizon
    return accel * (math.sqrt(t * t + 2.0 * dist / accel) - t)
