"""Simulated binocular head: three axes with finite speed and acceleration, encoders in counts.

Axes: the common tilt and the vergence of each camera (dominant = left, non-dominant = right),
signs as in :mod:`tracker.geometry`. Every axis is integrated in fixed substeps of
:data:`SUBSTEP` seconds, so a run does not depend on how :meth:`SimHead.advance` is chunked.

Command semantics (:class:`tracker.types.HeadCommand`):

- ``hold``: nothing changes, the present motion goes on (a ballistic move in progress too).
- ``stop``: every axis decelerates at the acceleration limit to zero velocity.
- ``position``: a ballistic move of every axis by the given increments (radians, from the
  true angles at the moment of the command), time-optimal under the ballistic speed and the
  acceleration (a trapezoidal or, for short moves, triangular velocity profile). The head
  reports ``ballistic`` until every axis has arrived and stopped; the axis then holds still.
- ``velocity``: every axis is given a new target angular velocity (rad/s), clamped to the
  pursuit speed and reached at the acceleration limit.

Limits are hard: an axis brakes in time to stop exactly at its angle limit and never passes
it, a goal angle outside the range is clamped to it, no speed exceeds the pursuit (velocity
mode) or ballistic (position mode) speed, no velocity change exceeds the acceleration.

Encoders: ``counts = round(angle_deg * counts_per_deg)``; :meth:`SimHead.read` returns the
angles converted back from the counts (so quantised), with the optional faults applied
(Gaussian noise in counts, seeded by the substep index so that a reading is a pure function of
time; a delay, the reading being the value ``delay`` seconds old). Velocities are the true
ones (delayed with the angles).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from tracker.params import Params
from tracker.types import AXES, HeadCommand, HeadState

__all__ = ["HeadLimits", "SimHead", "SUBSTEP", "AXES"]

SUBSTEP = 1e-3
"""Integration substep (s)."""

_DEFAULTS = Params()


@dataclass(frozen=True)
class HeadLimits:
    """Mechanical limits of the simulated head (degrees, deg/s, deg/s^2).

    Attributes
    ----------
    tilt_min_deg, tilt_max_deg : float
        Angle range of the tilt axis.
    verg_min_deg, verg_max_deg : float
        Angle range of each vergence axis.
    pursuit_speed_deg : float
        Largest speed of a velocity command (smooth pursuit, saccade).
    ballistic_speed_deg : float
        Largest speed of a position (ballistic) move.
    accel_deg : float
        Largest acceleration, every mode.
    """

    tilt_min_deg: float = -30.0
    tilt_max_deg: float = 30.0
    verg_min_deg: float = -45.0
    verg_max_deg: float = 45.0
    pursuit_speed_deg: float = 120.0
    ballistic_speed_deg: float = 300.0
    accel_deg: float = 3000.0

    def __post_init__(self) -> None:
        if not self.tilt_min_deg < self.tilt_max_deg:
            raise ValueError("tilt_min_deg must be below tilt_max_deg")
        if not self.verg_min_deg < self.verg_max_deg:
            raise ValueError("verg_min_deg must be below verg_max_deg")
        for name in ("pursuit_speed_deg", "ballistic_speed_deg", "accel_deg"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive")

    def range_rad(self, axis: int) -> tuple[float, float]:
        """Angle range (radians) of axis 0 (tilt), 1 or 2 (vergences)."""
        if axis == 0:
            return math.radians(self.tilt_min_deg), math.radians(self.tilt_max_deg)
        return math.radians(self.verg_min_deg), math.radians(self.verg_max_deg)

    def ranges_deg(self) -> dict[str, tuple[float, float]]:
        """Angle range (degrees) of each axis, by the names of :data:`AXES`."""
        tilt = (self.tilt_min_deg, self.tilt_max_deg)
        verg = (self.verg_min_deg, self.verg_max_deg)
        return {"tilt": tilt, "verg_dom": verg, "verg_nondom": verg}


def _brake_speed(dist: float, accel: float, dt: float) -> float:
    """Largest speed from which the discrete integrator stops within ``dist`` (>= 0).

    Braking at ``accel`` from ``n accel dt`` covers ``accel dt^2 n (n + 1) / 2`` when every
    substep moves with its new velocity; this solves for ``n``.
    """
    if dist <= 0.0:
        return 0.0
    q = accel * dt * dt
    n = 0.5 * (math.sqrt(1.0 + 8.0 * dist / q) - 1.0)
    return n * accel * dt


class _Axis:
    __slots__ = ("x", "v", "mode", "goal", "vtarget", "lo", "hi")

    def __init__(self, lo: float, hi: float) -> None:
        self.x = 0.0
        self.v = 0.0
        self.mode = "velocity"  # or "position"
        self.goal = 0.0
        self.vtarget = 0.0
        self.lo = lo
        self.hi = hi


class SimHead:
    """A simulated head with the axes of the real one (see the module docstring).

    Parameters
    ----------
    limits : HeadLimits, optional
        Angle, speed and acceleration limits.
    counts_per_deg_tilt, counts_per_deg_verg : float, optional
        Encoder scales; defaults from :class:`tracker.params.Params` (44.4 and 166.67).
    encoder_noise : float
        Standard deviation of the Gaussian noise added to each reading, in counts.
    encoder_delay : float
        Age (s) of the value a reading returns (0: the present one).
    seed : int
        Seed of the encoder noise.
    """

    def __init__(
        self,
        limits: HeadLimits | None = None,
        counts_per_deg_tilt: float | None = None,
        counts_per_deg_verg: float | None = None,
        encoder_noise: float = 0.0,
        encoder_delay: float = 0.0,
        seed: int = 1,
    ) -> None:
        self.limits = limits if limits is not None else HeadLimits()
        self.counts_per_deg_tilt = float(
            counts_per_deg_tilt
            if counts_per_deg_tilt is not None
            else _DEFAULTS.counts_per_deg_tilt
        )
        self.counts_per_deg_verg = float(
            counts_per_deg_verg
            if counts_per_deg_verg is not None
            else _DEFAULTS.counts_per_deg_verg
        )
        if encoder_noise < 0.0 or encoder_delay < 0.0:
            raise ValueError("encoder_noise and encoder_delay must be >= 0")
        self.encoder_noise = float(encoder_noise)
        self.encoder_delay = float(encoder_delay)
        self.seed = int(seed)
        self._accel = math.radians(self.limits.accel_deg)
        self._v_pursuit = math.radians(self.limits.pursuit_speed_deg)
        self._v_ballistic = math.radians(self.limits.ballistic_speed_deg)
        self._delay_steps = int(round(self.encoder_delay / SUBSTEP))
        self.reset()

    # --- state ------------------------------------------------------------------------------
    def reset(self, tilt: float = 0.0, verg_dom: float = 0.0, verg_nondom: float = 0.0) -> None:
        """Put the head at rest at the given angles (radians, clamped), time 0."""
        self._axes = [_Axis(*self.limits.range_rad(i)) for i in range(3)]
        for ax, x in zip(self._axes, (tilt, verg_dom, verg_nondom), strict=True):
            ax.x = min(max(float(x), ax.lo), ax.hi)
            ax.goal = ax.x
        self._clock = 0.0
        self._steps = 0
        self._history: deque[tuple[tuple[float, ...], tuple[float, ...], bool]] = deque(
            maxlen=self._delay_steps + 1
        )
        self._history.append(self._snapshot())

    @property
    def t(self) -> float:
        """Head time (s) since the last reset."""
        return self._clock

    @property
    def ballistic(self) -> bool:
        """True while a position move is under way on some axis."""
        return any(ax.mode == "position" for ax in self._axes)

    def true_angles(self) -> tuple[float, float, float]:
        """True ``(tilt, verg_dom, verg_nondom)`` in radians (no quantisation, no fault)."""
        a = self._axes
        return a[0].x, a[1].x, a[2].x

    def true_velocities(self) -> tuple[float, float, float]:
        """True angular velocities (rad/s) in the order of :data:`AXES`."""
        a = self._axes
        return a[0].v, a[1].v, a[2].v

    def _snapshot(self) -> tuple[tuple[float, ...], tuple[float, ...], bool]:
        return self.true_angles(), self.true_velocities(), self.ballistic

    # --- encoders ---------------------------------------------------------------------------
    def _reading(self) -> tuple[tuple[float, ...], tuple[float, ...], bool]:
        """The state the encoders report: ``delay`` old, or the live one."""
        return self._history[0] if self._delay_steps else self._snapshot()

    def counts(self) -> tuple[int, int, int]:
        """Encoder counts ``(tilt, verg_dom, verg_nondom)`` as read now (faults applied)."""
        angles, _, _ = self._reading()
        scales = (self.counts_per_deg_tilt, self.counts_per_deg_verg, self.counts_per_deg_verg)
        raw = [math.degrees(a) * s for a, s in zip(angles, scales, strict=True)]
        if self.encoder_noise > 0.0:
            rng = np.random.default_rng([self.seed, 7919, self._steps])
            noise = rng.normal(0.0, self.encoder_noise, 3)
            raw = [r + float(n) for r, n in zip(raw, noise, strict=True)]
        return tuple(int(round(r)) for r in raw)  # type: ignore[return-value]

    def read(self) -> HeadState:
        """The head as the encoders report it: quantised (and faulty) angles, true velocities.

        Returns
        -------
        HeadState
            Angles from the counts, velocities and the ballistic flag (delayed with the
            angles when an encoder delay is configured).
        """
        c = self.counts()
        _, vel, ballistic = self._reading()
        return HeadState(
            tilt=math.radians(c[0] / self.counts_per_deg_tilt),
            verg_dom=math.radians(c[1] / self.counts_per_deg_verg),
            verg_nondom=math.radians(c[2] / self.counts_per_deg_verg),
            tilt_vel=vel[0],
            verg_dom_vel=vel[1],
            verg_nondom_vel=vel[2],
            ballistic=ballistic,
        )

    # --- commands ---------------------------------------------------------------------------
    def command(self, cmd: HeadCommand) -> None:
        """Apply a head command from now on (semantics in the module docstring).

        Raises
        ------
        ValueError
            For an unknown kind or a non-finite value.
        """
        values = (cmd.tilt, cmd.verg_dom, cmd.verg_nondom)
        if cmd.kind == "hold":
            return
        if cmd.kind == "stop":
            self.stop()
            return
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"non-finite head command {cmd!r}")
        if cmd.kind == "position":
            for ax, inc in zip(self._axes, values, strict=True):
                ax.mode = "position"
                ax.goal = min(max(ax.x + float(inc), ax.lo), ax.hi)
        elif cmd.kind == "velocity":
            for ax, vel in zip(self._axes, values, strict=True):
                ax.mode = "velocity"
                ax.vtarget = min(max(float(vel), -self._v_pursuit), self._v_pursuit)
        else:
            raise ValueError(f"unknown head command kind {cmd.kind!r}")

    def stop(self) -> None:
        """Decelerate every axis to rest (at the acceleration limit)."""
        for ax in self._axes:
            ax.mode = "velocity"
            ax.vtarget = 0.0

    # --- dynamics ---------------------------------------------------------------------------
    def advance(self, dt: float) -> None:
        """Advance the head by ``dt`` seconds (whole substeps; remainders carry over)."""
        if dt < 0.0:
            raise ValueError("dt must be >= 0")
        self._clock += dt
        n = int(math.floor(self._clock / SUBSTEP + 1e-6)) - self._steps
        for _ in range(max(0, n)):
            self._substep()

    def _substep(self) -> None:
        a = self._accel
        dt = SUBSTEP
        dv = a * dt
        for ax in self._axes:
            if ax.mode == "position":
                e = ax.goal - ax.x
                vdes = math.copysign(min(self._v_ballistic, _brake_speed(abs(e), a, dt)), e)
                vmax = self._v_ballistic
            else:
                if ax.v == 0.0 and ax.vtarget == 0.0:
                    continue
                vdes = ax.vtarget
                vmax = self._v_pursuit
            # brake in time for the angle limits
            vdes = min(vdes, _brake_speed(ax.hi - ax.x, a, dt), vmax)
            vdes = max(vdes, -_brake_speed(ax.x - ax.lo, a, dt), -vmax)
            v = min(max(vdes, ax.v - dv), ax.v + dv)
            if ax.mode == "position":
                e = ax.goal - ax.x
                if e == 0.0 and abs(ax.v) <= dv * (1.0 + 1e-9):
                    ax.v = 0.0  # arrived and stopped
                    ax.mode = "velocity"
                    ax.vtarget = 0.0
                    continue
                if abs(e) <= abs(v) * dt + 1e-12 and abs(v) <= dv * (1.0 + 1e-9):
                    ax.x = ax.goal  # the last substep of the move
                    ax.v = v
                    continue
            x = ax.x + v * dt
            if x >= ax.hi:
                x, v = ax.hi, 0.0
            elif x <= ax.lo:
                x, v = ax.lo, 0.0
            if abs(v) < 1e-12:
                v = 0.0
            ax.x, ax.v = x, v
        self._steps += 1
        if self._delay_steps:
            self._history.append(self._snapshot())
