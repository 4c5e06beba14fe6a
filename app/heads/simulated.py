"""The simulator's head (:class:`tracker.sim.head.SimHead`) as a :class:`~app.heads.base.Head`.

The only module of :mod:`app.heads` that imports the simulator: the protocol, the safety
layer and the hardware drivers do not.
"""

from __future__ import annotations

import time
from typing import Any

from tracker.sim.head import HeadLimits, SimHead
from tracker.types import HeadCommand, HeadState

from .base import AxisLimits, SoftLimits, status_dict

__all__ = ["SimHeadAdapter", "sim_soft_limits"]


def sim_soft_limits(lim: HeadLimits) -> SoftLimits:
    """The simulator's limits as soft limits (pursuit speed as the speed limit)."""
    tilt = AxisLimits.from_degrees(
        lim.tilt_min_deg, lim.tilt_max_deg, lim.pursuit_speed_deg, lim.accel_deg
    )
    verg = AxisLimits.from_degrees(
        lim.verg_min_deg, lim.verg_max_deg, lim.pursuit_speed_deg, lim.accel_deg
    )
    return SoftLimits(tilt, verg, verg)


class SimHeadAdapter:
    """:class:`tracker.sim.head.SimHead` as a :class:`Head` that runs in wall-clock time.

    Each call first advances the simulated head by the wall time elapsed since the previous
    one, so that a :class:`~app.heads.safety.SafeHead` (watchdog included) sees it move as
    a real head would.

    Parameters
    ----------
    head : SimHead, optional
        A new ``SimHead()`` if omitted.
    clock : callable, optional
        Time source (s); ``time.monotonic`` by default.
    """

    def __init__(self, head: SimHead | None = None, clock: Any = time.monotonic) -> None:
        self.head = head if head is not None else SimHead()
        self.limits = sim_soft_limits(self.head.limits)
        self._clock = clock
        self._t = clock()

    def _advance(self) -> None:
        now = self._clock()
        self.head.advance(max(0.0, now - self._t))
        self._t = now

    def read(self) -> HeadState:
        self._advance()
        return self.head.read()

    def command(self, cmd: HeadCommand) -> None:
        self._advance()
        self.head.command(cmd)

    def stop(self) -> None:
        self._advance()
        self.head.stop()

    def status(self) -> dict[str, Any]:
        return status_dict("ok", "simulated head", protocol="sim")
