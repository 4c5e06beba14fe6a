"""What every head offers the engine: the :class:`Head` protocol, soft limits, faults.

A head is the simulator's (:class:`tracker.sim.head.SimHead`, through
:class:`app.heads.simulated.SimHeadAdapter`) or a hardware driver
(:class:`app.heads.dynamixel.DynamixelHead`, :class:`app.heads.ptu.PtuHead`). The engine
never talks to a driver directly: it goes through :class:`app.heads.safety.SafeHead`, which
clamps every command to the :class:`SoftLimits`, runs the watchdog and turns driver
exceptions (:class:`HeadFault`) into a status.

Axes are always ``tilt, verg_dom, verg_nondom`` (:data:`tracker.types.AXES`), angles in
radians, velocities in rad/s, as in :class:`tracker.types.HeadState`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from tracker.types import AXES, HeadCommand, HeadState

__all__ = [
    "AXES",
    "AxisLimits",
    "SoftLimits",
    "HeadFault",
    "Head",
    "DigitalAxis",
    "command_values",
    "status_dict",
]


class HeadFault(Exception):
    """A head could not do what it was asked: serial fault, bad reply, hardware error.

    Parameters
    ----------
    message : str
        What went wrong, in words an operator can act on.
    retryable : bool
        False when trying again cannot help (a hardware error flag, a refused command): the
        safety layer then stops at once instead of retrying.
    axis : str, optional
        The axis concerned, when there is one.
    """

    def __init__(self, message: str, *, retryable: bool = True, axis: str | None = None):
        super().__init__(message)
        self.retryable = retryable
        self.axis = axis


@dataclass(frozen=True)
class AxisLimits:
    """Soft limits of one axis (radians, rad/s, rad/s^2).

    Attributes
    ----------
    min, max : float
        Angle range; no goal outside it is ever sent.
    max_speed : float
        Largest speed of a velocity command, and the profile speed of a ballistic move.
    max_accel : float
        Largest change of velocity per second.
    """

    min: float
    max: float
    max_speed: float
    max_accel: float

    def __post_init__(self) -> None:
        vals = (self.min, self.max, self.max_speed, self.max_accel)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"axis limits must be finite; got {self!r}")
        if not self.min < self.max:
            raise ValueError(f"axis limit min ({self.min}) must be below max ({self.max})")
        if not (self.max_speed > 0.0 and self.max_accel > 0.0):
            raise ValueError("max_speed and max_accel must be positive")

    def clamp(self, angle: float) -> float:
        """The angle brought into ``[min, max]``."""
        return min(max(angle, self.min), self.max)

    def velocity_goal(
        self, x: float, u: float, v: float, horizon: float, min_lead: float = 0.0
    ) -> tuple[float, float]:
        """Goal angle and speed of a velocity ``v`` for an axis at ``x`` moving at ``u``, as
        the hardware drivers send it: where ``v`` (within ``max_speed``) leads in ``horizon``
        seconds (at least ``min_lead``), at least the braking distance of ``u`` when going
        on the same way; ``v = 0``: the braking point. Not yet clamped to the limits."""
        v = min(max(v, -self.max_speed), self.max_speed)  # also tames 1e308
        braking = u * u / (2.0 * self.max_accel)
        if v == 0.0:
            return x + math.copysign(braking, u), abs(u)
        reach = max(abs(v) * horizon, min_lead)
        if u * v > 0.0:
            reach = max(reach, braking)
        return x + math.copysign(reach, v), abs(v)

    @classmethod
    def from_degrees(
        cls, min_deg: float, max_deg: float, speed_deg_s: float, accel_deg_s2: float
    ) -> AxisLimits:
        return cls(
            math.radians(min_deg),
            math.radians(max_deg),
            math.radians(speed_deg_s),
            math.radians(accel_deg_s2),
        )

    def to_dict(self) -> dict[str, float]:
        """Degrees, deg/s, deg/s^2 (for a user interface)."""
        return {
            "min_deg": math.degrees(self.min),
            "max_deg": math.degrees(self.max),
            "max_speed_deg_s": math.degrees(self.max_speed),
            "max_accel_deg_s2": math.degrees(self.max_accel),
        }


@dataclass(frozen=True)
class SoftLimits:
    """Soft limits of the three axes, in the order of :data:`AXES`."""

    tilt: AxisLimits
    verg_dom: AxisLimits
    verg_nondom: AxisLimits

    def axes(self) -> tuple[AxisLimits, AxisLimits, AxisLimits]:
        return (self.tilt, self.verg_dom, self.verg_nondom)

    def to_dict(self) -> dict[str, dict[str, float]]:
        return {name: ax.to_dict() for name, ax in zip(AXES, self.axes(), strict=True)}


@runtime_checkable
class Head(Protocol):
    """A three-axis vision head, simulated or real.

    ``read`` gives the encoders' reading now; ``command`` applies one
    :class:`~tracker.types.HeadCommand` (semantics of :mod:`tracker.sim.head`); ``stop``
    halts every axis; ``status`` is a JSON-ready dict (see :func:`status_dict`). A driver
    raises :class:`HeadFault` (or any exception of its serial layer) on failure; the safety
    layer catches it. Drivers may also offer ``reconnect()``, ``clear_faults()`` and
    ``close()``, used by :class:`~app.heads.safety.SafeHead` when present.

    The one head type of the application: the image sources of :mod:`app.sources` take a
    Head too (and use its ``read`` and ``command``). A driver is not thread-safe; a SafeHead
    is (its bus thread is the only caller of the driver: the only lock around a head), so a
    source, called from a capture thread and the tracker's, is given a SafeHead.
    """

    limits: SoftLimits

    def read(self) -> HeadState: ...

    def command(self, cmd: HeadCommand) -> None: ...

    def stop(self) -> None: ...

    def status(self) -> dict[str, Any]: ...


def status_dict(
    state: str,
    message: str = "",
    *,
    last_error: str | None = None,
    axes: dict[str, dict[str, Any]] | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """The common shape of ``status()``.

    Parameters
    ----------
    state : str
        ``"ok"``, ``"stopped"``, ``"watchdog"``, ``"fault"``, ``"estop"``, ``"closed"``.
    message : str
        Why the head is in this state.
    last_error : str, optional
        The most recent error, kept after recovery.
    axes : dict, optional
        Per axis: ``hardware_error`` (raw flags, 0 = none), ``flags`` (their names),
        ``digital`` (True for an axis that is not a motor).
    """
    return {
        "ok": state not in ("fault", "estop", "closed"),
        "state": state,
        "message": message,
        "last_error": last_error,
        "axes": axes
        if axes is not None
        else {a: {"hardware_error": 0, "flags": [], "digital": False} for a in AXES},
        **extra,
    }


def command_values(cmd: HeadCommand) -> tuple[float, float, float]:
    """``(tilt, verg_dom, verg_nondom)`` of a position or velocity command, for a driver.

    Raises
    ------
    HeadFault
        Not retryable, if a value is not finite.
    """
    values = (cmd.tilt, cmd.verg_dom, cmd.verg_nondom)
    if not all(math.isfinite(v) for v in values):
        raise HeadFault(f"non-finite command {cmd!r}", retryable=False)
    return values


class DigitalAxis:
    """An axis that is not a motor: an ideal angle integrated from the commands.

    On a pan-tilt unit carrying both cameras, the non-dominant vergence cannot turn: the
    driver keeps this virtual angle (within its soft limits, at its speed limit) and reports
    it in :class:`~tracker.types.HeadState`; the image source shifts the non-dominant
    registration band by ``f_u * tan(verg_nondom - verg_dom)`` pixels instead of turning a
    camera.
    """

    def __init__(self, limits: AxisLimits, clock: Any = time.monotonic) -> None:
        self.limits = limits
        self._clock = clock
        self.angle = limits.clamp(0.0)
        self.velocity = 0.0
        self._t = clock()

    def _advance(self) -> None:
        now = self._clock()
        dt = max(0.0, now - self._t)
        self._t = now
        if self.velocity == 0.0:
            return
        x = self.angle + self.velocity * dt
        if not self.limits.min < x < self.limits.max:
            self.velocity = 0.0
        self.angle = self.limits.clamp(x)

    def read(self) -> tuple[float, float]:
        """``(angle, velocity)`` now."""
        self._advance()
        return self.angle, self.velocity

    def move_by(self, increment: float) -> None:
        """A ballistic move: instantaneous for an image shift."""
        self._advance()
        self.angle = self.limits.clamp(self.angle + increment)
        self.velocity = 0.0

    def set_velocity(self, velocity: float) -> None:
        self._advance()
        vmax = self.limits.max_speed
        self.velocity = min(max(velocity, -vmax), vmax)

    def stop(self) -> None:
        self._advance()
        self.velocity = 0.0

    def reset(self) -> None:
        self.angle = self.limits.clamp(0.0)
        self.velocity = 0.0
        self._t = self._clock()
