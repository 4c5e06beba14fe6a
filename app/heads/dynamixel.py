"""Dynamixel X-series head (Protocol 2.0) through ROBOTIS's ``dynamixel_sdk``.

Mapping of :class:`~tracker.types.HeadCommand`:

- ``position`` (ballistic): Operating Mode 4 (extended position), Profile Velocity = the
  axis's ``max_speed``, Profile Acceleration = ``max_accel``; Goal Position = present +
  increment, clamped to the soft limits, for all axes in one GroupSyncWrite.
- ``velocity`` (saccade, pursuit): Operating Mode 1, Goal Velocity (0.229 rpm/LSB), clamped
  to ``max_speed``, one GroupSyncWrite; Profile Acceleration limits the ramp.
- ``stop``: velocity mode: Goal Velocity 0; position mode: Goal Position = the braking point
  (present + v|v| / 2a), i.e. decelerate and hold, without a torque-off mode switch.
- ``hold``: nothing.

Changing Operating Mode needs the torque off (it is an EEPROM field), so a switch is: torque
off, mode, goal = present (position) or 0 (velocity), profiles, torque on.

Each :meth:`DynamixelHead.read` is one sync read of Moving (122) to Present Position (132) of
every servo. The replies are received with ``PacketHandler.readRx`` after
``GroupSyncRead.txPacket`` rather than ``GroupSyncRead.rxPacket``, which drops each status
packet's error byte: its bit 7 (hardware alert) is what reveals a hardware error, whose
Hardware Error Status (70) is then read and shown in :meth:`status`. Signed fields are
converted here (the SDK returns unsigned values).

The X-series Bus Watchdog (98) is armed at twice the configured watchdog: if this process or
the link dies, the servos stop by themselves. :attr:`keepalive_s` asks the safety layer to
keep the bus busy meanwhile.
"""

from __future__ import annotations

import math
import time
from typing import Any

import dynamixel_sdk as sdk

from tracker.types import HeadCommand, HeadState

from .base import AXES, DigitalAxis, HeadFault, status_dict
from .config import AxisConfig, HeadConfig

__all__ = ["DynamixelHead", "HW_ERROR_BITS"]

ADDR_OPERATING_MODE = 11
ADDR_VELOCITY_LIMIT = 44
ADDR_TORQUE_ENABLE = 64
ADDR_HW_ERROR = 70
ADDR_BUS_WATCHDOG = 98
ADDR_GOAL_VELOCITY = 104
ADDR_PROFILE_ACCEL = 108
ADDR_PROFILE_VELOCITY = 112
ADDR_GOAL_POSITION = 116
ADDR_MOVING = 122
ADDR_PRESENT_VELOCITY = 128
ADDR_PRESENT_POSITION = 132
READ_START, READ_LEN = ADDR_MOVING, ADDR_PRESENT_POSITION + 4 - ADDR_MOVING

MODE_VELOCITY, MODE_EXT_POSITION = 1, 4
RPM_PER_LSB = 0.229
ACCEL_RPM2_PER_LSB = 214.577
MOTOR_TICKS_PER_REV = 4096
EXT_POSITION_RANGE = 1_048_575  # +-256 turns

HW_ERROR_BITS = {
    0: "input voltage",
    2: "overheating",
    3: "motor encoder",
    4: "electrical shock",
    5: "overload",
}
"""Hardware Error Status bits of the X series."""


def _signed32(v: int) -> int:
    v &= 0xFFFFFFFF
    return v - (1 << 32) if v & 0x80000000 else v


def _u32(v: int) -> list[int]:
    v &= 0xFFFFFFFF
    return [v & 0xFF, (v >> 8) & 0xFF, (v >> 16) & 0xFF, (v >> 24) & 0xFF]


def hw_flags(value: int) -> list[str]:
    """Names of the set bits of a Hardware Error Status."""
    return [name for bit, name in HW_ERROR_BITS.items() if value & (1 << bit)]


class DynamixelHead:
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
        self.keepalive_s = config.watchdog_s / 2.0
        self.bus_watchdog_lsb = max(1, min(127, math.ceil(2.0 * config.watchdog_s / 0.02)))
        self.port: Any = None
        self.ph: Any = None
        self.mode: int | None = None
        self.hw_error = {ax.name: 0 for _, ax in self.motors}
        self.last_error: str | None = None
        self.last_goals: dict[str, float] = {}
        self._last_pos: dict[int, int] = {}
        self._last_io = 0.0
        self._maybe_tripped = False
        self.connected = False
        if connect:
            self.connect()

    # --- units ------------------------------------------------------------------------------
    @staticmethod
    def _gear(ax: AxisConfig) -> float:
        """Motor turns per output turn."""
        assert ax.counts_per_deg is not None
        return ax.counts_per_deg * 360.0 / MOTOR_TICKS_PER_REV

    def _vel_lsb(self, ax: AxisConfig, rad_s: float) -> float:
        rpm = math.degrees(rad_s) / 6.0 * self._gear(ax)
        return ax.direction * rpm / RPM_PER_LSB

    def _vel_rad(self, ax: AxisConfig, lsb: int) -> float:
        return math.radians(ax.direction * lsb * RPM_PER_LSB * 6.0 / self._gear(ax))

    def _speed_limit_lsb(self, ax: AxisConfig) -> int:
        return max(1, math.floor(abs(self._vel_lsb(ax, ax.limits.max_speed))))

    def _accel_lsb(self, ax: AxisConfig) -> int:
        rpm2 = math.degrees(ax.limits.max_accel) * 10.0 * self._gear(ax)  # deg/s^2 -> rev/min^2
        return max(1, math.floor(rpm2 / ACCEL_RPM2_PER_LSB))

    def _goal_ticks(self, ax: AxisConfig, angle: float) -> int:
        """Ticks of an angle brought inside the soft limits (never outside, after rounding)."""
        lo, hi = sorted((ax.to_counts(ax.limits.min), ax.to_counts(ax.limits.max)))
        t = round(ax.to_counts(ax.limits.clamp(angle)))
        t = min(max(t, math.ceil(lo - 1e-9)), math.floor(hi + 1e-9))
        return min(max(t, -EXT_POSITION_RANGE), EXT_POSITION_RANGE)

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

    def connect(self, attempts: int = 3) -> None:
        """Open the port, ping every servo, arm the bus watchdog, velocity mode at rest.

        A failed initialisation is tried again from the start, ``attempts`` times in all.
        """
        for k in range(attempts):
            try:
                self._connect()
                return
            except HeadFault as e:
                if not e.retryable or k == attempts - 1:
                    raise
                time.sleep(0.01 * (k + 1))

    def _connect(self) -> None:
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
            self._write(dxl_id, ax, ADDR_BUS_WATCHDOG, 1, 0)  # clears a tripped one too
        self.sync_write_vel = sdk.GroupSyncWrite(self.port, self.ph, ADDR_GOAL_VELOCITY, 4)
        self.sync_write_pos = sdk.GroupSyncWrite(self.port, self.ph, ADDR_GOAL_POSITION, 4)
        self.sync_read = sdk.GroupSyncRead(self.port, self.ph, READ_START, READ_LEN)
        for dxl_id, _ in self._ids():
            self.sync_read.addParam(dxl_id)
        self.mode = None
        self._set_mode(MODE_VELOCITY, init=True)
        for dxl_id, ax in self._ids():
            self._write(dxl_id, ax, ADDR_BUS_WATCHDOG, 1, self.bus_watchdog_lsb)
        for d in self.digital.values():
            d.reset()
        self._maybe_tripped = False
        self.connected = True

    def reconnect(self) -> None:
        self.connect()

    def close(self) -> None:
        """Close the port (no stop: :class:`SafeHead` stops before closing)."""
        if self.port is not None:
            try:
                self.port.closePort()
            except Exception:  # noqa: BLE001 - already gone
                pass
        self.port = None
        self.connected = False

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
            ADDR_HW_ERROR,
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

    # --- modes ------------------------------------------------------------------------------
    def _set_mode(self, mode: int, *, init: bool = False) -> None:
        if self.mode == mode and not init:
            return
        present = self._read_raw()[0] if mode == MODE_EXT_POSITION else {}
        for dxl_id, ax in self._ids():
            self._write(dxl_id, ax, ADDR_TORQUE_ENABLE, 1, 0)
            self._write(dxl_id, ax, ADDR_OPERATING_MODE, 1, mode)
            if init:
                self._write(dxl_id, ax, ADDR_VELOCITY_LIMIT, 4, self._speed_limit_lsb(ax))
            if mode == MODE_EXT_POSITION:
                # hold where it is, but never at a goal past a soft limit (a braking axis
                # may stand a tick beyond it): every goal goes through _goal_ticks
                goal = self._goal_ticks(ax, ax.to_angle(present[dxl_id]))
                self._write(dxl_id, ax, ADDR_GOAL_POSITION, 4, goal)
            else:
                self._write(dxl_id, ax, ADDR_GOAL_VELOCITY, 4, 0)
            self._write(dxl_id, ax, ADDR_PROFILE_ACCEL, 4, self._accel_lsb(ax))
            self._write(dxl_id, ax, ADDR_PROFILE_VELOCITY, 4, self._speed_limit_lsb(ax))
            self._write(dxl_id, ax, ADDR_TORQUE_ENABLE, 1, 1)
        self.mode = mode
        self._pos_goals = {}

    # --- reading ----------------------------------------------------------------------------
    def _read_raw(self) -> tuple[dict[int, int], dict[int, int], dict[int, int]]:
        """One sync read: present position, present velocity, moving, by id."""
        if self.port is None:
            raise HeadFault("not connected")
        result = self._io("sync read", self.sync_read.txPacket)
        if result != sdk.COMM_SUCCESS:
            raise HeadFault(f"sync read: {self.ph.getTxRxResult(result)}")
        pos, vel, moving = {}, {}, {}
        for dxl_id, ax in self._ids():
            data, result, error = self._io("sync read", self.ph.readRx, self.port, dxl_id, READ_LEN)
            self._check(f"sync read of id {dxl_id} ({ax.name})", result, error, ax.name)
            if len(data) < READ_LEN:
                raise HeadFault(f"sync read of id {dxl_id}: short reply", axis=ax.name)
            b = bytes(data)
            moving[dxl_id] = b[0]
            v = int.from_bytes(b[ADDR_PRESENT_VELOCITY - READ_START :][:4], "little")
            p = int.from_bytes(b[ADDR_PRESENT_POSITION - READ_START :][:4], "little")
            vel[dxl_id], pos[dxl_id] = _signed32(v), _signed32(p)
        self._last_pos = {i: self._goal_ticks(ax, ax.to_angle(pos[i])) for i, ax in self._ids()}
        return pos, vel, moving

    def read(self) -> HeadState:
        """Angles, velocities and the ballistic flag from one sync read of all servos."""
        pos, vel, moving = self._read_raw()
        ang = [0.0, 0.0, 0.0]
        rate = [0.0, 0.0, 0.0]
        for i, ax in self.motors:
            dxl_id = int(ax.id)  # type: ignore[arg-type]
            ang[i] = ax.to_angle(pos[dxl_id])
            rate[i] = self._vel_rad(ax, vel[dxl_id])
        for i, d in self.digital.items():
            ang[i], rate[i] = d.read()
        ballistic = self.mode == MODE_EXT_POSITION and (
            any(moving.values()) or any(abs(pos[i] - g) > 1 for i, g in self._pos_goals.items())
        )  # a goal just written may not show as Moving before the servo's next cycle
        return HeadState(*ang, *rate, ballistic=bool(ballistic))

    # --- commands ---------------------------------------------------------------------------
    def _rearm_if_idle(self) -> None:
        """After a silence the Bus Watchdog may have tripped (goals refused): re-arm it."""
        if not self._maybe_tripped and time.monotonic() - self._last_io < (
            0.8 * self.bus_watchdog_lsb * 0.02
        ):
            return
        self._maybe_tripped = False
        for dxl_id, ax in self._ids():
            self._write(dxl_id, ax, ADDR_BUS_WATCHDOG, 1, 0)
            self._write(dxl_id, ax, ADDR_BUS_WATCHDOG, 1, self.bus_watchdog_lsb)

    def command(self, cmd: HeadCommand) -> None:
        """Send one command (module docstring). Values must be finite."""
        values = (cmd.tilt, cmd.verg_dom, cmd.verg_nondom)
        if cmd.kind == "hold":
            return
        if self.port is None:
            raise HeadFault("not connected")
        self._rearm_if_idle()
        if cmd.kind == "stop":
            self.stop()
            return
        if not all(math.isfinite(v) for v in values):
            raise HeadFault(f"non-finite command {cmd!r}", retryable=False)
        if cmd.kind == "position":
            self._set_mode(MODE_EXT_POSITION)
            pos, _, _ = self._read_raw()
            goals = {}
            for i, ax in self.motors:
                dxl_id = int(ax.id)  # type: ignore[arg-type]
                goals[dxl_id] = self._goal_ticks(ax, ax.to_angle(pos[dxl_id]) + values[i])
            self._sync_write(self.sync_write_pos, goals, "goal position")
            self._pos_goals = goals
            for i, d in self.digital.items():
                d.move_by(values[i])
        elif cmd.kind == "velocity":
            self._set_mode(MODE_VELOCITY)
            goals = {}
            for i, ax in self.motors:
                lim = self._speed_limit_lsb(ax)
                lsb = round(self._vel_lsb(ax, values[i]))
                goals[int(ax.id)] = min(max(lsb, -lim), lim)  # type: ignore[arg-type]
            self._sync_write(self.sync_write_vel, goals, "goal velocity")
            for i, d in self.digital.items():
                d.set_velocity(values[i])
        else:
            raise HeadFault(f"unknown command kind {cmd.kind!r}", retryable=False)

    def _sync_write(self, group: Any, goals: dict[int, int], what: str) -> None:
        group.clearParam()
        for dxl_id, value in goals.items():
            group.addParam(dxl_id, _u32(value))
        result = self._io(f"sync write {what}", group.txPacket)
        if result != sdk.COMM_SUCCESS:
            raise HeadFault(f"sync write {what}: {self.ph.getTxRxResult(result)}")
        self.last_goals = {f"{what} {i}": v for i, v in goals.items()}

    def stop(self) -> None:
        """Halt every axis: goal velocity 0, or (position mode) hold at the braking point."""
        if self.port is None:
            raise HeadFault("not connected")
        self._rearm_if_idle()
        for d in self.digital.values():
            d.stop()
        if self.mode != MODE_EXT_POSITION:
            self._sync_write(self.sync_write_vel, {i: 0 for i, _ in self._ids()}, "goal velocity")
            return
        try:
            pos, vel, _ = self._read_raw()
        except HeadFault:
            if self._last_pos:  # cannot see the head: hold where it was last seen
                self._sync_write(self.sync_write_pos, dict(self._last_pos), "goal position")
            raise
        goals = {}
        for _, ax in self.motors:
            dxl_id = int(ax.id)  # type: ignore[arg-type]
            v = self._vel_rad(ax, vel[dxl_id])
            brake = v * abs(v) / (2.0 * ax.limits.max_accel)
            goals[dxl_id] = self._goal_ticks(ax, ax.to_angle(pos[dxl_id]) + brake)
        self._sync_write(self.sync_write_pos, goals, "goal position")
        self._pos_goals = goals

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
            mode={MODE_VELOCITY: "velocity", MODE_EXT_POSITION: "extended_position"}.get(
                self.mode or 0, "unknown"
            ),
            bus_watchdog_ms=self.bus_watchdog_lsb * 20,
        )
