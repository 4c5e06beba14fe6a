"""FLIR (Directed Perception) pan-tilt unit over its ASCII protocol, with pyserial.

Axes: pan is the dominant vergence, tilt is tilt; the non-dominant vergence is digital
(:class:`app.heads.base.DigitalAxis`: an ideal angle the image source applies as a shift of
the registration band).

Start-up: ``ED`` (echo off), ``FT`` (terse feedback), ``I`` (immediate execution), ``PR`` /
``TR`` (resolution, arc-seconds per position: the encoder scale, checked against the
configuration when it gives one), ``PN``/``PX``/``TN``/``TX`` (the unit's own limits: goals
are clamped to them as well as to the soft limits), ``PA``/``TA`` (acceleration = the soft
limit), ``H`` (halt), ``CI`` (position control).

The unit stays in position control (``CI``): every goal is an absolute position inside
the soft limits and the unit's own, so that nothing the unit could keep doing after the
link dies carries an axis past one. (The pure velocity mode ``CV`` is never used: in it a
speed is kept until told otherwise.) Mapping of :class:`~tracker.types.HeadCommand`:

- ``position`` (ballistic): ``PS``/``TS`` = the speed limit, then ``PP``/``TP`` absolute
  goals = present + increment, clamped. (Absolute rather than ``PO``/``TO`` offsets: an
  offset adds to the *desired* position, which differs from the present one while a move is
  under way, so the clamp could not be guaranteed.)
- ``velocity``: a position-bounded speed move: ``PS``/``TS`` = the commanded speed ``|v|``
  (positions/s, clamped to the speed limit; sent only when it changes), then ``PP``/``TP``
  = where the axis gets in :attr:`PtuHead.horizon_s` at ``v`` (at least its braking
  distance), clamped. Sent again each frame by the safety layer, the goal keeps moving
  ahead; if commands stop, the axis decelerates into it (the unit's ``PA``/``TA`` ramp).
- ``stop``: ``H`` (both axes decelerate to rest).
- ``hold``: nothing.

Every command waits for its reply (``*`` ok, ``* <value>`` for a query, ``! <message>`` an
error) before the next is sent; a reply that does not come within ``reply_timeout_s``, does
not parse, or is an error raises :class:`~app.heads.base.HeadFault` after the line has been
drained, so that a late reply is never taken for the next command's.
"""

from __future__ import annotations

import math
import time
from typing import Any

import serial

from tracker.types import HeadCommand, HeadState

from .base import AXES, DigitalAxis, HeadFault, command_values, status_dict
from .config import AxisConfig, ConfigError, HeadConfig, ProtocolRules
from .link import SerialLink
from .registry import register_driver

__all__ = ["PtuHead", "PtuRules"]

BAUDS = (600, 1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200)
"""Rates of the unit's serial port."""
_SCALE_TOLERANCE = 0.005
STATE_MAX_AGE_S = 0.03
"""A velocity goal is computed from a reading at most this old (else a fresh one)."""


class PtuRules(ProtocolRules):
    """A PTU's configuration: its baud rates; axis ids ``"tilt"`` and ``"pan"`` (pan is the
    dominant vergence); the non-dominant vergence digital (two motors only). The encoder
    scale is optional: read from the unit (``PR``/``TR``) and checked against the file's."""

    bauds = BAUDS

    def axis_id(self, where: str, ident: Any) -> str:
        if ident not in ("pan", "tilt"):
            raise ConfigError(f"{where}: must be 'pan' or 'tilt' for a PTU; got {ident!r}")
        return ident

    def check(self, axes: tuple[AxisConfig, AxisConfig, AxisConfig]) -> None:
        if axes[0].id != "tilt" or axes[1].id != "pan":
            raise ConfigError("axes.tilt.id / axes.verg_dom.id: for a PTU must be 'tilt' and 'pan'")
        if not axes[2].digital:
            raise ConfigError("axes.verg_nondom.digital: must be true for a PTU (two motors only)")


class PtuHead(SerialLink):
    """A FLIR/DP pan-tilt unit as a :class:`~app.heads.base.Head` (see the module docstring).

    Parameters
    ----------
    config : HeadConfig
        ``protocol == "ptu"``.
    connect : bool
        Open and initialise now (raises :class:`HeadFault` on failure).
    reply_timeout_s : float
        Longest wait for one reply.
    """

    RULES = PtuRules()

    def __init__(
        self, config: HeadConfig, *, connect: bool = True, reply_timeout_s: float = 0.1
    ) -> None:
        if config.protocol != "ptu":
            raise ValueError(f"not a ptu config: protocol {config.protocol!r}")
        self.config = config
        self.limits = config.limits
        self.reply_timeout_s = float(reply_timeout_s)
        self.keepalive_s = None
        self.horizon_s = config.watchdog_s
        # unit letter of each motor axis: (axis index, config, "P" | "T")
        self.motors: list[tuple[int, AxisConfig, str]] = [
            (i, ax, "P" if ax.id == "pan" else "T")
            for i, ax in enumerate(config.axes())
            if not ax.digital
        ]
        self.digital = {
            i: DigitalAxis(ax.limits) for i, ax in enumerate(config.axes()) if ax.digital
        }
        self.ser: Any = None
        self.cpd: dict[str, float] = {}
        self.hw_limits: dict[str, tuple[int, int]] = {}
        self.mode: str | None = None
        self.goal: dict[str, int | None] = {"P": None, "T": None}
        self.speed_set: dict[str, int | None] = {"P": None, "T": None}
        self._seen: tuple[dict[str, int], dict[str, int]] = ({}, {})
        self._seen_t = -math.inf
        self._ballistic = False
        self.connected = False
        self.last_error: str | None = None
        self.async_events: list[str] = []
        if connect:
            self.connect()

    # --- link -------------------------------------------------------------------------------
    def _connect(self) -> None:
        """Open the port and initialise the unit (module docstring; :meth:`connect` retries)."""
        self.close()
        try:
            self.ser = serial.serial_for_url(
                self.config.port, baudrate=self.config.baud, timeout=0.002, write_timeout=0.5
            )
        except (serial.SerialException, OSError, ValueError) as e:
            raise HeadFault(f"cannot open {self.config.port}: {e}") from e
        self._drain()
        self._cmd("ED")
        self._cmd("FT")
        self._cmd("I")
        for _, ax, u in self.motors:
            res = self._query_float(f"{u}R")
            if not res > 0.0:
                raise HeadFault(f"{u}R: bad resolution {res}", retryable=False)
            cpd = 3600.0 / res
            if ax.counts_per_deg is not None and abs(cpd / ax.counts_per_deg - 1.0) > (
                _SCALE_TOLERANCE
            ):
                raise HeadFault(
                    f"axes.{ax.name}: the configuration says {ax.counts_per_deg:.4f} counts/deg,"
                    f" the unit {cpd:.4f} ({u}R = {res} arc-s/position)",
                    retryable=False,
                )
            self.cpd[u] = cpd
            self.hw_limits[u] = (self._query_int(f"{u}N"), self._query_int(f"{u}X"))
            self._cmd(f"{u}A{self._accel_units(ax, u)}")
        self._cmd("H")
        self._cmd("CI")
        self.mode = "position"
        self.speed_set = {"P": None, "T": None}
        self.goal = {"P": None, "T": None}
        for d in self.digital.values():
            d.reset()
        self.connected = True

    def _close_port(self) -> None:
        ser, self.ser = self.ser, None
        if ser is not None:
            ser.close()

    def _drain(self, quiet_s: float = 0.01, limit_s: float | None = None) -> None:
        """Read until the line has been quiet ``quiet_s``, then drop what came."""
        limit = time.monotonic() + (limit_s if limit_s is not None else 2 * self.reply_timeout_s)
        last = time.monotonic()
        while time.monotonic() < limit:
            if self.ser.read(4096):
                last = time.monotonic()
            elif time.monotonic() - last >= quiet_s:
                break
        self.ser.reset_input_buffer()

    def _cmd(self, text: str) -> str | None:
        """Send one command, wait for its reply; the query value or None."""
        if self.ser is None:
            raise HeadFault("not connected")
        try:
            return self._exchange(text)
        except HeadFault as e:
            self.last_error = str(e)
            try:
                self._drain()
            except Exception:  # noqa: BLE001
                self.connected = False
            raise
        except (serial.SerialException, OSError) as e:
            self.connected = False
            self.last_error = f"{text}: serial error: {e}"
            raise HeadFault(self.last_error) from e

    def _exchange(self, text: str) -> str | None:
        ser = self.ser
        ser.reset_input_buffer()
        ser.write(text.encode("ascii") + b" ")
        deadline = time.monotonic() + self.reply_timeout_s
        buf = bytearray()
        while True:
            ends = [i for i in (buf.find(b"\n"), buf.find(b"\r")) if i >= 0]
            if ends:
                i = min(ends)
                line = bytes(buf[:i])
                del buf[: i + 1]
                reply = self._parse_line(text, line)
                if reply is not None:
                    return reply[1]
            else:
                if time.monotonic() > deadline:
                    what = f"partial reply {bytes(buf)!r}" if buf else "no reply"
                    raise HeadFault(f"{text}: {what} within {self.reply_timeout_s * 1e3:.0f} ms")
                buf.extend(ser.read(max(1, ser.in_waiting)))

    def _parse_line(self, text: str, line: bytes) -> tuple[bool, str | None] | None:
        """``(True, value)`` for an ok reply, None for a line to skip; raises on errors."""
        if any(b > 0x7E or (b < 0x20 and b != 0x09) for b in line):
            raise HeadFault(f"{text}: garbled reply {line!r}")
        s = line.decode("ascii").strip()
        if not s:
            return None
        if s in ("!P", "!T"):  # asynchronous limit hit
            self.async_events.append(s)
            return None
        marks = [i for i in (s.find("*"), s.find("!")) if i >= 0]
        if not marks:
            raise HeadFault(f"{text}: garbled reply {s!r}")
        i = min(marks)
        prefix = s[:i].strip()
        if prefix and prefix.upper() != text.upper():
            raise HeadFault(f"{text}: garbled reply {s!r}")
        if s[i] == "!":
            raise HeadFault(f"{text}: unit error: {s[i + 1 :].strip()}", retryable=False)
        value = s[i + 1 :].strip()
        return True, (value or None)

    def _query_float(self, text: str) -> float:
        v = self._cmd(text)
        try:
            return float(v)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise HeadFault(f"{text}: expected a number, got {v!r}") from None

    def _query_int(self, text: str) -> int:
        return round(self._query_float(text))

    # --- units ------------------------------------------------------------------------------
    def _speed_units(self, ax: AxisConfig, u: str, rad_s: float) -> int:
        """Signed positions/s of an angular velocity, within the speed limit."""
        vmax = math.floor(math.degrees(ax.limits.max_speed) * self.cpd[u])
        v = round(ax.direction * math.degrees(rad_s) * self.cpd[u])
        return min(max(v, -vmax), vmax)

    def _accel_units(self, ax: AxisConfig, u: str) -> int:
        return max(1, math.floor(math.degrees(ax.limits.max_accel) * self.cpd.get(u, 1.0)))

    def _goal_units(self, ax: AxisConfig, u: str, angle: float) -> int:
        lo, hi = sorted(
            (ax.to_counts(ax.limits.min, self.cpd[u]), ax.to_counts(ax.limits.max, self.cpd[u]))
        )
        p = round(ax.to_counts(ax.limits.clamp(angle), self.cpd[u]))
        p = min(max(p, math.ceil(lo - 1e-9)), math.floor(hi + 1e-9))
        hlo, hhi = self.hw_limits[u]
        return min(max(p, hlo), hhi)

    def _set_speed(self, u: str, units: int) -> None:
        """``PS``/``TS`` (positions/s, at least 1), only when it changes."""
        units = max(1, units)
        if self.speed_set[u] != units:
            self.speed_set[u] = None  # unknown until the unit says ok
            self._cmd(f"{u}S{units}")
            self.speed_set[u] = units

    # --- head -------------------------------------------------------------------------------
    def _present(self) -> dict[str, int]:
        return {u: self._query_int(f"{u}P") for _, _, u in self.motors}

    def read(self) -> HeadState:
        """Angles (``PP``/``TP``) and speeds (``PD``/``TD``): four exchanges."""
        pos = self._present()
        speed = {u: self._query_int(f"{u}D") for _, _, u in self.motors}
        self._seen, self._seen_t = (pos, speed), time.monotonic()
        ang = [0.0, 0.0, 0.0]
        rate = [0.0, 0.0, 0.0]
        for i, ax, u in self.motors:
            ang[i] = ax.to_angle(pos[u], self.cpd[u])
            rate[i] = math.radians(ax.direction * speed[u] / self.cpd[u])
        for i, d in self.digital.items():
            ang[i], rate[i] = d.read()
        ballistic = self._ballistic and any(
            speed[u] != 0 or (self.goal[u] is not None and pos[u] != self.goal[u])
            for _, _, u in self.motors
        )
        return HeadState(*ang, *rate, ballistic=ballistic)

    def command(self, cmd: HeadCommand) -> None:
        if cmd.kind == "hold":
            return
        if cmd.kind == "stop":
            self.stop()
            return
        values = command_values(cmd)
        if cmd.kind == "position":
            pos = self._present()
            for i, ax, u in self.motors:
                g = self._goal_units(ax, u, ax.to_angle(pos[u], self.cpd[u]) + values[i])
                self._set_speed(u, self._speed_units(ax, u, ax.limits.max_speed))
                self._goal(u, g)
            self._ballistic = True
            for i, d in self.digital.items():
                d.move_by(values[i])
        elif cmd.kind == "velocity":
            pos, speed, age = self._recent(STATE_MAX_AGE_S)
            for i, ax, u in self.motors:
                cpd = self.cpd[u]
                x = ax.to_angle(pos[u], cpd)
                rate = math.radians(ax.direction * speed[u] / cpd)
                units, goal = self._speed_goal(ax, u, x + rate * age, rate, values[i])
                self._set_speed(u, units)
                self._goal(u, goal)
            self._ballistic = False
            for i, d in self.digital.items():
                d.set_velocity(values[i])
        else:
            raise HeadFault(f"unknown command kind {cmd.kind!r}", retryable=False)

    def _goal(self, u: str, goal: int) -> None:
        self._cmd(f"{u}P{goal}")
        self.goal[u] = goal

    def _recent(self, max_age: float) -> tuple[dict[str, int], dict[str, int], float]:
        """Positions and speeds of a reading at most ``max_age`` old, and its age (s)."""
        if time.monotonic() - self._seen_t > max_age:
            self.read()
        pos, speed = self._seen
        return pos, speed, time.monotonic() - self._seen_t

    def _speed_goal(self, ax: AxisConfig, u: str, x: float, w: float, v: float) -> tuple[int, int]:
        """Speed (positions/s) and goal (positions) of a velocity ``v`` for an axis at ``x``
        moving at ``w``: where ``v`` leads within the horizon, at least the braking distance
        of ``w`` when going on the same way, never past a soft or unit limit."""
        lim = ax.limits
        target, speed = lim.velocity_goal(x, w, v, self.horizon_s)
        units = abs(self._speed_units(ax, u, min(speed, lim.max_speed)))
        return units, self._goal_units(ax, u, target)

    def stop(self) -> None:
        """``H``: both axes decelerate to rest (the digital axis stops at once)."""
        for d in self.digital.values():
            d.stop()
        self._cmd("H")
        self.goal = {"P": None, "T": None}

    def status(self) -> dict[str, Any]:
        axes: dict[str, dict[str, Any]] = {}
        for i, name in enumerate(AXES):
            ax = self.config.axes()[i]
            if ax.digital:
                axes[name] = {
                    "digital": True,
                    "follows": "verg_dom",
                    "hardware_error": 0,
                    "flags": [],
                }
            else:
                u = "P" if ax.id == "pan" else "T"
                axes[name] = {
                    "digital": False,
                    "id": ax.id,
                    "counts_per_deg": self.cpd.get(u),
                    "unit_limits": self.hw_limits.get(u),
                    "hardware_error": 0,
                    "flags": [],
                }
        return status_dict(
            "ok" if self.connected else "fault",
            "connected" if self.connected else "disconnected",
            last_error=self.last_error,
            axes=axes,
            protocol="ptu",
            port=self.config.port,
            mode=self.mode,
            goal_horizon_s=self.horizon_s,
        )


register_driver("ptu", PtuHead)
