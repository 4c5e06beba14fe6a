"""Dynamixel X-series head (Protocol 2.0) through ROBOTIS's ``dynamixel_sdk``.

Every goal the servos get is a position inside the soft limits, so that no goal a servo
could keep after the link dies carries it past one: the servos stay in Operating Mode 4
(extended position) and every command is one GroupSyncWrite of Profile Velocity (112) and
Goal Position (116) together (8 bytes a servo); Profile Acceleration (108) = ``max_accel``.
Velocity mode (1) is never used: in it the servo ignores its position limits and keeps a
goal velocity for ever. Mapping of :class:`~tracker.types.HeadCommand`:

- ``position`` (ballistic): Profile Velocity = the axis's ``max_speed``; Goal Position =
  present + increment, clamped to the soft limits.
- ``velocity`` (saccade, pursuit): a position-bounded speed move. Profile Velocity = the
  commanded speed ``|v|`` (clamped to ``max_speed``); Goal Position = where the axis gets in
  :attr:`DynamixelHead.horizon_s` (:data:`GOAL_HORIZON_S`, 0.1 s, or ``watchdog_s`` if
  shorter) at ``v`` (at least its braking distance and :data:`MIN_LEAD_TICKS`), clamped
  to the soft limits; Drive Mode's time-based-profile bit is cleared at start-up. The safety
  layer sends one each frame (``hold`` included) and, between frames, every
  :attr:`refresh_s` (25 ms), so the goal keeps moving ahead and the servo runs at ``|v|``;
  if commands stop coming, for whatever reason, the servo decelerates into a goal no
  further than ``|v| horizon_s`` ahead (12 deg at 120 deg/s) and never past a limit.
  ``v = 0``: the goal is the braking point.
- ``stop``: Goal Position = the braking point (present + v|v| / 2a), i.e. decelerate and
  hold; if the servos cannot be read, the position last seen.
- ``hold``: nothing.

Each :meth:`DynamixelHead.read` is one sync read of Bus Watchdog (98) to Present Position
(132) of every servo. The replies are received with ``PacketHandler.readRx`` after
``GroupSyncRead.txPacket`` rather than ``GroupSyncRead.rxPacket``, which drops each status
packet's error byte: its bit 7 (hardware alert) is what reveals a hardware error, whose
Hardware Error Status (70) is then read and shown in :meth:`status`. Signed fields are
converted here (the SDK returns unsigned values).

The X-series Bus Watchdog (98) is armed at :data:`BUS_WATCHDOG_S` (100 ms): the safety layer
exchanges a packet with the servos at least every :attr:`keepalive_s` (25 ms) while this
process lives, so the watchdog trips only when the process or the link is gone (or is held
up for four keepalive periods); then the servos stop by themselves. A tripped watchdog (seen
as -1 in the sync read, or presumed after a silence that long) is cleared and re-armed before
the next goal, since a tripped servo refuses goals.
"""

from __future__ import annotations

import math
import time
from typing import Any

import dynamixel_sdk as sdk

from tracker.types import HeadCommand, HeadState

from . import dynamixel_protocol as dxl
from .base import AXES, DigitalAxis, HeadFault, command_values, status_dict
from .config import AxisConfig, HeadConfig
from .dynamixel_protocol import HW_ERROR_BITS, DynamixelRules, hw_flags
from .link import SerialLink
from .registry import register_driver

__all__ = ["DynamixelHead", "DynamixelRules", "HW_ERROR_BITS"]

BUS_WATCHDOG_S = 0.1
"""Bus Watchdog period: 5 x 20 ms, four keepalive periods (jitter of a loaded machine)."""
KEEPALIVE_S = BUS_WATCHDOG_S / 4.0
MIN_LEAD_TICKS = 8
"""A velocity's goal lies at least this far ahead (0.7 deg at 4096 ticks/rev): at a crawl,
a goal a tick or two ahead would be reached before the next refresh, and the servo would
stop and go instead of running at the speed asked."""
GOAL_HORIZON_S = 0.1
"""How far ahead (s at the commanded speed) a velocity's position goal lies: four refresh
periods, so a refresh a little late on a loaded machine does not slow the servo down."""
SERIAL_POLL_S = 0.002
"""Read timeout of the SDK's serial port: the longest sleep of one poll for a reply."""
STATE_MAX_AGE_S = 0.03
"""A velocity goal is computed from a sync read at most this old (else a fresh one)."""


class DynamixelHead(SerialLink):
    """A three-axis head of Dynamixel X servos (module docstring for the mapping).

    Parameters
    ----------
    config : HeadConfig
        ``protocol == "dynamixel"``; axis ids, scales, offsets, soft limits.
    connect : bool
        Open the port and initialise the servos now (raises :class:`HeadFault` on failure).

    Notes
    -----
    Not thread-safe: :class:`~app.heads.safety.SafeHead` serialises the calls.
    """

    RULES = DynamixelRules()
    _speed_limit_lsb = staticmethod(dxl.speed_limit_lsb)  # Profile Velocity of max_speed

    def __init__(self, config: HeadConfig, *, connect: bool = True) -> None:
        if config.protocol != "dynamixel":
            raise ValueError(f"not a dynamixel config: protocol {config.protocol!r}")
        self.config = config
        self.limits = config.limits
        self.motors: list[tuple[int, AxisConfig]] = [
            (i, ax) for i, ax in enumerate(config.axes()) if not ax.digital
        ]
        self.digital = {
            i: DigitalAxis(ax.limits) for i, ax in enumerate(config.axes()) if ax.digital
        }
        self.keepalive_s = KEEPALIVE_S
        self.bus_watchdog_lsb = max(1, min(127, round(BUS_WATCHDOG_S / 0.02)))
        self.refresh_s = KEEPALIVE_S
        self.horizon_s = min(GOAL_HORIZON_S, config.watchdog_s)
        self.port: Any = None
        self.ph: Any = None
        self.mode: int | None = None
        self.hw_error = {ax.name: 0 for _, ax in self.motors}
        self.last_error: str | None = None
        self.last_goals: dict[str, float] = {}
        self._last_pos: dict[int, int] = {}
        self._raw: tuple[dict[int, int], dict[int, int]] = ({}, {})
        self._raw_t = -math.inf
        self._pos_goals: dict[int, int] = {}
        self._ballistic = False
        self._last_io = 0.0
        self._maybe_tripped = False
        self.watchdog_rearms = 0
        self.connected = False
        if connect:
            self.connect()

    # --- link -------------------------------------------------------------------------------
    def _check(self, what: str, result: int, error: int = 0, axis: str | None = None) -> None:
        if result != sdk.COMM_SUCCESS:
            raise HeadFault(f"{what}: {self.ph.getTxRxResult(result)}", axis=axis)
        if error & 0x80:
            self._hw_alert(axis)
        if error & 0x7F:
            raise HeadFault(
                f"{what}: {self.ph.getRxPacketError(error)}", retryable=False, axis=axis
            )

    def _io(self, what: str, fn: Any, *args: Any) -> Any:
        """Run an SDK call, turning serial exceptions into HeadFault."""
        try:
            t = time.monotonic()
            if t - self._last_io > 0.8 * self.bus_watchdog_lsb * 0.02:
                self._maybe_tripped = True  # silent for the bus watchdog's time
            out = fn(*args)
            self._last_io = t
            return out
        except HeadFault:
            raise
        except Exception as e:  # noqa: BLE001 - pyserial/OS errors of an unplugged device
            if self.port is not None:
                self.port.is_using = False  # the SDK leaves the port "busy" after an exception
            self.connected = False
            raise HeadFault(f"{what}: serial error: {e}") from e

    def _write(self, dxl_id: int, ax: AxisConfig, addr: int, size: int, value: int) -> None:
        fn = {1: self.ph.write1ByteTxRx, 4: self.ph.write4ByteTxRx}[size]
        v = value & 0xFFFFFFFF if size == 4 else value & 0xFF
        result, error = self._io(f"write {addr} to id {dxl_id}", fn, self.port, dxl_id, addr, v)
        self._check(f"write {addr} to id {dxl_id} ({ax.name})", result, error, ax.name)

    def _open_port(self) -> None:
        self.close()
        cfg = self.config
        self.port = sdk.PortHandler(cfg.port)
        self.ph = sdk.PacketHandler(2.0)
        opened = self._io(f"open {cfg.port}", self.port.openPort)
        if not opened:
            raise HeadFault(f"cannot open {cfg.port}")
        if not self._io("set baud", self.port.setBaudRate, cfg.baud):
            raise HeadFault(f"baud {cfg.baud} refused by the port")
        # The SDK polls a non-blocking port while it waits for a reply (up to ~34 ms a
        # try): a short read timeout makes each poll sleep in select() instead, so a slow
        # bus does not starve the engine's threads of the CPU and the GIL.
        self.port.ser.timeout = SERIAL_POLL_S

    def _connect(self) -> None:
        """Open the port, ping every servo, arm the bus watchdog, extended position mode at
        rest (:meth:`connect` retries it)."""
        self._open_port()
        for dxl_id, ax in self._ids():
            _, result, error = self._io(f"ping id {dxl_id}", self.ph.ping, self.port, dxl_id)
            if result != sdk.COMM_SUCCESS:
                raise HeadFault(
                    f"no reply from id {dxl_id} ({ax.name}): {self.ph.getTxRxResult(result)}",
                    axis=ax.name,
                )
            self._read_hw_error(dxl_id, ax)
            if self.hw_error[ax.name]:
                raise HeadFault(self._hw_message(), retryable=False, axis=ax.name)
            self._write(dxl_id, ax, dxl.ADDR_BUS_WATCHDOG, 1, 0)  # clears a tripped one too
        self.sync_write_goal = sdk.GroupSyncWrite(self.port, self.ph, dxl.ADDR_PROFILE_VELOCITY, 8)
        self.sync_write_watchdog = sdk.GroupSyncWrite(self.port, self.ph, dxl.ADDR_BUS_WATCHDOG, 1)
        self.sync_read = sdk.GroupSyncRead(self.port, self.ph, dxl.READ_START, dxl.READ_LEN)
        for dxl_id, _ in self._ids():
            self.sync_read.addParam(dxl_id)
        self.mode = None
        self._init_servos()
        for dxl_id, ax in self._ids():
            self._write(dxl_id, ax, dxl.ADDR_BUS_WATCHDOG, 1, self.bus_watchdog_lsb)
        for d in self.digital.values():
            d.reset()
        self._maybe_tripped = False
        self.connected = True

    def _close_port(self) -> None:
        port, self.port = self.port, None
        if port is not None:
            port.closePort()

    def clear_faults(self) -> None:
        """Reboot every servo (clears Hardware Error Status once its cause is gone), reinit."""
        if self.port is None or not self.connected:
            self._open_port()  # not connect(): it refuses a servo that shows an error
        for dxl_id, _ in self._ids():
            result, _ = self._io(f"reboot id {dxl_id}", self.ph.reboot, self.port, dxl_id)
            if result != sdk.COMM_SUCCESS:
                raise HeadFault(f"reboot id {dxl_id}: {self.ph.getTxRxResult(result)}")
        time.sleep(0.01)
        self.hw_error = {k: 0 for k in self.hw_error}
        self.connect()

    def _ids(self) -> list[tuple[int, AxisConfig]]:
        return [(int(ax.id), ax) for _, ax in self.motors]  # type: ignore[arg-type]

    # --- hardware errors --------------------------------------------------------------------
    def _read_hw_error(self, dxl_id: int, ax: AxisConfig) -> None:
        value, result, _ = self._io(
            f"read hardware error of id {dxl_id}",
            self.ph.read1ByteTxRx,
            self.port,
            dxl_id,
            dxl.ADDR_HW_ERROR,
        )
        if result == sdk.COMM_SUCCESS:
            self.hw_error[ax.name] = int(value)

    def _hw_alert(self, axis: str | None) -> None:
        for dxl_id, ax in self._ids():
            if axis is None or ax.name == axis:
                self._read_hw_error(dxl_id, ax)
        raise HeadFault(self._hw_message(), retryable=False, axis=axis)

    def _hw_message(self) -> str:
        bad = [
            f"{name} (id {self._id_of(name)}): {', '.join(hw_flags(v)) or hex(v)}"
            for name, v in self.hw_error.items()
            if v
        ]
        return "hardware error: " + ("; ".join(bad) if bad else "alert bit set")

    def _id_of(self, name: str) -> int:
        return next(i for i, ax in self._ids() if ax.name == name)

    # --- initialisation ---------------------------------------------------------------------
    def _init_servos(self) -> None:
        """Extended position mode (an EEPROM field: torque off first), Velocity Limit, the
        profiles, and a goal where each servo stands, then torque on.

        The goal is the present position brought inside the soft limits (an axis may stand a
        tick beyond one): every goal goes through :func:`~app.heads.dynamixel_protocol.goal_ticks`.
        """
        present = self._read_raw()[0]
        for dxl_id, ax in self._ids():
            self._write(dxl_id, ax, dxl.ADDR_TORQUE_ENABLE, 1, 0)
            self._velocity_based_profile(dxl_id, ax)
            self._write(dxl_id, ax, dxl.ADDR_OPERATING_MODE, 1, dxl.MODE_EXT_POSITION)
            self._write(dxl_id, ax, dxl.ADDR_VELOCITY_LIMIT, 4, dxl.speed_limit_lsb(ax))
            goal = dxl.goal_ticks(ax, ax.to_angle(present[dxl_id]))
            self._write(dxl_id, ax, dxl.ADDR_GOAL_POSITION, 4, goal)
            self._write(dxl_id, ax, dxl.ADDR_PROFILE_ACCEL, 4, dxl.accel_lsb(ax))
            self._write(dxl_id, ax, dxl.ADDR_PROFILE_VELOCITY, 4, dxl.speed_limit_lsb(ax))
            self._write(dxl_id, ax, dxl.ADDR_TORQUE_ENABLE, 1, 1)
        self.mode = dxl.MODE_EXT_POSITION
        self._pos_goals = {}
        self._ballistic = False

    def _velocity_based_profile(self, dxl_id: int, ax: AxisConfig) -> None:
        """Clear Drive Mode's time-based-profile bit (a servo set up elsewhere may have it):
        Profile Velocity must be a speed for a velocity to become a speed move. The other
        bits (reverse mode...) are left as they are."""
        value, result, error = self._io(
            f"read drive mode of id {dxl_id}",
            self.ph.read1ByteTxRx,
            self.port,
            dxl_id,
            dxl.ADDR_DRIVE_MODE,
        )
        self._check(f"read drive mode of id {dxl_id} ({ax.name})", result, error, ax.name)
        if int(value) & dxl.DRIVE_MODE_TIME_BASED:
            self._write(
                dxl_id, ax, dxl.ADDR_DRIVE_MODE, 1, int(value) & ~dxl.DRIVE_MODE_TIME_BASED & 0xFF
            )

    # --- reading ----------------------------------------------------------------------------
    def _read_raw(self) -> tuple[dict[int, int], dict[int, int], dict[int, int]]:
        """One sync read: present position, present velocity, moving, by id."""
        if self.port is None:
            raise HeadFault("not connected")
        result = self._io("sync read", self.sync_read.txPacket)
        if result != sdk.COMM_SUCCESS:
            raise HeadFault(f"sync read: {self.ph.getTxRxResult(result)}")
        pos, vel, moving = {}, {}, {}
        tripped = False
        for dxl_id, ax in self._ids():
            data, result, error = self._io(
                "sync read", self.ph.readRx, self.port, dxl_id, dxl.READ_LEN
            )
            self._check(f"sync read of id {dxl_id} ({ax.name})", result, error, ax.name)
            if len(data) < dxl.READ_LEN:
                raise HeadFault(f"sync read of id {dxl_id}: short reply", axis=ax.name)
            b = bytes(data)
            tripped |= b[0] == 0xFF  # -1: the Bus Watchdog tripped
            moving[dxl_id] = b[dxl.ADDR_MOVING - dxl.READ_START]
            v = int.from_bytes(b[dxl.ADDR_PRESENT_VELOCITY - dxl.READ_START :][:4], "little")
            p = int.from_bytes(b[dxl.ADDR_PRESENT_POSITION - dxl.READ_START :][:4], "little")
            vel[dxl_id], pos[dxl_id] = dxl._signed32(v), dxl._signed32(p)
        self._last_pos = {i: dxl.goal_ticks(ax, ax.to_angle(pos[i])) for i, ax in self._ids()}
        self._raw, self._raw_t = (pos, vel), time.monotonic()
        self._maybe_tripped |= tripped
        return pos, vel, moving

    def read(self) -> HeadState:
        """Angles, velocities and the ballistic flag from one sync read of all servos."""
        pos, vel, moving = self._read_raw()
        ang = [0.0, 0.0, 0.0]
        rate = [0.0, 0.0, 0.0]
        for i, ax in self.motors:
            dxl_id = int(ax.id)  # type: ignore[arg-type]
            ang[i] = ax.to_angle(pos[dxl_id])
            rate[i] = dxl.vel_rad(ax, vel[dxl_id])
        for i, d in self.digital.items():
            ang[i], rate[i] = d.read()
        ballistic = self._ballistic and (
            any(moving.values()) or any(abs(pos[i] - g) > 1 for i, g in self._pos_goals.items())
        )  # a goal just written may not show as Moving before the servo's next cycle
        return HeadState(*ang, *rate, ballistic=bool(ballistic))

    # --- commands ---------------------------------------------------------------------------
    def _rearm_if_idle(self) -> None:
        """Clear and re-arm a Bus Watchdog that tripped (seen in the last sync read) or may
        have (a silence that long): a tripped servo refuses goals."""
        if not self._maybe_tripped and time.monotonic() - self._last_io < (
            0.8 * self.bus_watchdog_lsb * 0.02
        ):
            return
        for value in (0, self.bus_watchdog_lsb):
            self.sync_write_watchdog.clearParam()
            for dxl_id, _ in self._ids():
                self.sync_write_watchdog.addParam(dxl_id, [value])
            result = self._io("sync write bus watchdog", self.sync_write_watchdog.txPacket)
            if result != sdk.COMM_SUCCESS:
                raise HeadFault(f"sync write bus watchdog: {self.ph.getTxRxResult(result)}")
        self._maybe_tripped = False  # after the writes: the first one saw the silence too
        self.watchdog_rearms += 1

    def command(self, cmd: HeadCommand) -> None:
        """Send one command (module docstring). Values must be finite; any size is clamped.

        Raises
        ------
        HeadFault
            On a serial fault, a bad reply, a hardware error, or a non-finite value
            (not retryable).
        """
        if cmd.kind == "hold":
            return
        if self.port is None:
            raise HeadFault("not connected")
        self._rearm_if_idle()
        if cmd.kind == "stop":
            self.stop()
            return
        values = command_values(cmd)
        if cmd.kind == "position":
            pos, _, _ = self._read_raw()
            goals = {}
            for i, ax in self.motors:
                dxl_id = int(ax.id)  # type: ignore[arg-type]
                goal = dxl.goal_ticks(ax, ax.to_angle(pos[dxl_id]) + values[i])
                goals[dxl_id] = (dxl.speed_limit_lsb(ax), goal)
            self._sync_goals(goals)
            self._ballistic = True
            for i, d in self.digital.items():
                d.move_by(values[i])
        elif cmd.kind == "velocity":
            angle, rate = self._present(STATE_MAX_AGE_S)
            goals = {}
            for i, ax in self.motors:
                dxl_id = int(ax.id)  # type: ignore[arg-type]
                goals[dxl_id] = self._speed_goal(ax, angle[dxl_id], rate[dxl_id], values[i])
            self._sync_goals(goals)
            self._ballistic = False
            for i, d in self.digital.items():
                d.set_velocity(values[i])
        else:
            raise HeadFault(f"unknown command kind {cmd.kind!r}", retryable=False)

    def _present(self, max_age: float) -> tuple[dict[int, float], dict[int, float]]:
        """Angles (rad) and rates (rad/s) by id, predicted to now from a sync read at most
        ``max_age`` old (a fresh one if the last is older)."""
        if time.monotonic() - self._raw_t > max_age:
            self._read_raw()
        pos, vel = self._raw
        age = time.monotonic() - self._raw_t
        angle, rate = {}, {}
        for dxl_id, ax in self._ids():
            rate[dxl_id] = dxl.vel_rad(ax, vel[dxl_id])
            angle[dxl_id] = ax.to_angle(pos[dxl_id]) + rate[dxl_id] * age
        return angle, rate

    def _speed_goal(self, ax: AxisConfig, x: float, u: float, v: float) -> tuple[int, int]:
        """Profile Velocity and Goal Position of a velocity ``v`` for an axis at ``x``
        moving at ``u``: the goal ``v`` leads to within the horizon, at least the braking
        distance of ``u`` when going on the same way, and never past a soft limit."""
        lim = ax.limits
        lead = math.radians(MIN_LEAD_TICKS / dxl.counts_per_deg(ax))
        target, speed = lim.velocity_goal(x, u, v, self.horizon_s, lead)
        pv = round(abs(dxl.vel_lsb(ax, min(speed, lim.max_speed))))
        return min(max(pv, 1), dxl.speed_limit_lsb(ax)), dxl.goal_ticks(ax, target)

    def _sync_goals(self, goals: dict[int, tuple[int, int]]) -> None:
        """One GroupSyncWrite of Profile Velocity + Goal Position per servo."""
        group = self.sync_write_goal
        group.clearParam()
        for dxl_id, (pv, goal) in goals.items():
            group.addParam(dxl_id, dxl._u32(pv) + dxl._u32(goal))
        result = self._io("sync write goal", group.txPacket)
        if result != sdk.COMM_SUCCESS:
            raise HeadFault(f"sync write goal: {self.ph.getTxRxResult(result)}")
        self._pos_goals = {i: g for i, (_, g) in goals.items()}
        self.last_goals = {
            f"{name} {i}": v
            for i, (pv, g) in goals.items()
            for name, v in (("profile velocity", pv), ("goal position", g))
        }

    def stop(self) -> None:
        """Halt every axis: hold at the braking point (or where last seen, if unreadable)."""
        if self.port is None:
            raise HeadFault("not connected")
        self._rearm_if_idle()
        for d in self.digital.values():
            d.stop()
        speeds = {dxl_id: dxl.speed_limit_lsb(ax) for dxl_id, ax in self._ids()}
        try:
            pos, vel, _ = self._read_raw()
        except HeadFault:
            if self._last_pos:  # cannot see the head: hold where it was last seen
                self._sync_goals({i: (speeds[i], g) for i, g in self._last_pos.items()})
            raise
        goals = {}
        for _, ax in self.motors:
            dxl_id = int(ax.id)  # type: ignore[arg-type]
            v = dxl.vel_rad(ax, vel[dxl_id])
            brake = v * abs(v) / (2.0 * ax.limits.max_accel)
            goals[dxl_id] = (speeds[dxl_id], dxl.goal_ticks(ax, ax.to_angle(pos[dxl_id]) + brake))
        self._sync_goals(goals)

    # --- status -----------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        axes: dict[str, dict[str, Any]] = {}
        for i, name in enumerate(AXES):
            ax = self.config.axes()[i]
            if ax.digital:
                axes[name] = {"digital": True, "hardware_error": 0, "flags": []}
            else:
                v = self.hw_error.get(name, 0)
                axes[name] = {
                    "digital": False,
                    "id": ax.id,
                    "hardware_error": v,
                    "flags": hw_flags(v),
                }
        bad = any(self.hw_error.values())
        return status_dict(
            "fault" if bad or not self.connected else "ok",
            self._hw_message() if bad else ("connected" if self.connected else "disconnected"),
            axes=axes,
            protocol="dynamixel",
            port=self.config.port,
            mode={dxl.MODE_VELOCITY: "velocity", dxl.MODE_EXT_POSITION: "extended_position"}.get(
                self.mode or 0, "unknown"
            ),
            bus_watchdog_ms=self.bus_watchdog_lsb * 20,
            bus_watchdog_rearms=self.watchdog_rearms,
            goal_horizon_s=self.horizon_s,
        )


register_driver("dynamixel", DynamixelHead)
