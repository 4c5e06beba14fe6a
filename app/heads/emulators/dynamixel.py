"""An emulated Dynamixel X-series bus (Protocol 2.0) on a pseudo-terminal."""

from __future__ import annotations

import math
import time

from .pty import PtyDevice, _toward

__all__ = ["DynamixelBusEmulator", "crc16_dxl", "TICKS_PER_REV"]


def crc16_dxl(data: bytes | bytearray) -> int:
    """CRC-16 of Protocol 2.0 (poly 0x8005, init 0, not reflected)."""
    crc = 0
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


# Control table (XM430): address -> size
_TABLE = {
    0: 2,  # model number
    6: 1,  # firmware
    7: 1,  # ID
    8: 1,  # baud
    10: 1,  # drive mode (bit 0 reverse, bit 2 time-based profile)
    11: 1,  # operating mode
    44: 4,  # velocity limit
    48: 4,  # max position limit
    52: 4,  # min position limit
    64: 1,  # torque enable
    70: 1,  # hardware error status
    98: 1,  # bus watchdog (20 ms units, 0 off, -1 tripped)
    104: 4,  # goal velocity
    108: 4,  # profile acceleration
    112: 4,  # profile velocity
    116: 4,  # goal position
    122: 1,  # moving
    128: 4,  # present velocity
    132: 4,  # present position
}
_RPM_PER_LSB = 0.229
_ACC_PER_LSB = 214.577  # rev/min^2
TICKS_PER_REV = 4096


def _vel_ticks(lsb: float) -> float:
    """Velocity LSB -> ticks/s."""
    return lsb * _RPM_PER_LSB / 60.0 * TICKS_PER_REV


class _Servo:
    def __init__(self, ident: int) -> None:
        self.id = ident
        self.mem = bytearray(256)
        self._set(0, 1020)  # XM430-W350
        self._set(6, 45)
        self._set(7, ident)
        self._set(8, 3)
        self._set(11, 3)
        self._set(44, 265)
        self._set(48, 4095)
        self._set(52, 0)
        self.x = 2048.0  # ticks
        self.v = 0.0  # ticks/s
        self.hw_error = 0
        self.last_rx = time.monotonic()
        self.watchdog_trips = 0
        self.x_min = self.x_max = self.x  # excursion since the last reset_excursion()
        self.publish()

    def _set(self, addr: int, value: int) -> None:
        size = _TABLE[addr]
        self.mem[addr : addr + size] = int(value).to_bytes(size, "little", signed=value < 0)

    def get(self, addr: int, signed: bool = True) -> int:
        size = _TABLE[addr]
        return int.from_bytes(self.mem[addr : addr + size], "little", signed=signed)

    @property
    def torque(self) -> bool:
        return self.mem[64] == 1

    def publish(self) -> None:
        self.x_min, self.x_max = min(self.x_min, self.x), max(self.x_max, self.x)
        moving = abs(self.v) > 0.5 or (self.mode in (3, 4) and self.torque and self._pending())
        self.mem[122] = 1 if moving else 0
        self._set(128, round(self.v / _vel_ticks(1.0)))
        self._set(132, round(self.x))
        self.mem[70] = self.hw_error

    @property
    def mode(self) -> int:
        return self.mem[11]

    def _pending(self) -> bool:
        return abs(self.get(116) - self.x) > 0.0

    def step(self, dt: float) -> None:
        if not self.torque or self.hw_error:
            self.v = 0.0
            self.publish()
            return
        acc_lsb = self.get(108)
        a = acc_lsb * _ACC_PER_LSB / 3600.0 * TICKS_PER_REV if acc_lsb > 0 else math.inf
        vlim = _vel_ticks(self.get(44))
        dv = a * dt
        if self.mode == 1:
            vt = max(-vlim, min(vlim, _vel_ticks(self.get(104))))
            self.v = vt if math.isinf(dv) else min(max(vt, self.v - dv), self.v + dv)
            self.x += self.v * dt
        elif self.mode in (3, 4):
            goal = float(self.get(116))
            pv = self.get(112)
            vp = _vel_ticks(pv) if pv > 0 else vlim
            vp = min(vp, vlim)
            self.x, self.v = _toward(self.x, self.v, goal, vp, a, dt)
        self.publish()

    def bus_watchdog(self, now: float) -> None:
        """Bus Watchdog (98): armed (1-127, 20 ms units) and torque on, no instruction
        packet for that long: stop (goal = 0 velocity, or present position) and refuse
        goals until 0 is written."""
        wd = self.get(98)
        if wd > 0 and self.torque and now - self.last_rx > wd * 0.02:
            self._set(98, -1)
            self.watchdog_trips += 1
            if self.mode == 1:
                self._set(104, 0)
            else:
                self._set(116, round(self.x))


class DynamixelBusEmulator(PtyDevice):
    """Dynamixel X-series servos on one Protocol 2.0 bus (see the module docstring).

    Instructions PING, READ, WRITE, SYNC_READ, SYNC_WRITE, REBOOT; control table of
    :data:`_TABLE` (XM430 addresses); a write may span several consecutive fields (e.g.
    Profile Velocity and Goal Position in one 8-byte write); operating modes 1 (velocity),
    3 (position), 4 (extended position); EEPROM (address < 64) writable only with torque
    off; goal velocities beyond the Velocity Limit refused (data limit error, as the servo
    does).

    X-series semantics that matter when the link fails:

    - Position Limits (48/52) hold in mode 3 only (a Goal Position outside them is refused
      with a data limit error); velocity mode (1) and extended position mode (4) ignore
      them: a goal velocity runs on for ever.
    - Bus Watchdog (98, 20 ms units): with the torque on, no instruction packet on the bus
      for its time and the servo stops (goal velocity 0, or goal position = present) and
      refuses goals until 0 is written; every instruction packet feeds it.
    - Unplugged (:meth:`~PtyDevice.unplug`), the servos keep their last goals: a goal
      velocity is kept until the bus watchdog, if armed, stops them.

    A hardware error (:meth:`inject_hardware_error`) turns the torque off and sets the alert
    bit (0x80) of every status packet until a REBOOT once the cause is cleared.
    """

    def __init__(self, ids: tuple[int, ...] = (1, 2, 3), path: str | None = None) -> None:
        self.servos = {i: _Servo(i) for i in ids}
        self._hw_cause: dict[int, int] = {}
        self.limit_violations = 0
        super().__init__(path)

    # --- test helpers -----------------------------------------------------------------------
    def set_position(self, ident: int, ticks: int) -> None:
        with self._lock:
            s = self.servos[ident]
            s.x, s.v = float(ticks), 0.0
            s.x_min = s.x_max = s.x
            s._set(116, ticks)
            s._set(104, 0)
            s.publish()

    def position(self, ident: int) -> int:
        with self._lock:
            self._advance_to_now()
            return round(self.servos[ident].x)

    def excursion(self, ident: int) -> tuple[float, float]:
        """Lowest and highest position (ticks) since :meth:`reset_excursion`, over every
        1 ms substep of the physics."""
        with self._lock:
            self._advance_to_now()
            s = self.servos[ident]
            return s.x_min, s.x_max

    def reset_excursion(self) -> None:
        with self._lock:
            self._advance_to_now()
            for s in self.servos.values():
                s.x_min = s.x_max = s.x

    def velocity_lsb(self, ident: int) -> int:
        with self._lock:
            self._advance_to_now()
            return self.servos[ident].get(128)

    def read_field(self, ident: int, addr: int) -> int:
        """A control-table field, once the requests already sent have been served."""
        self.settle()
        with self._lock:
            return self.servos[ident].get(addr)

    def inject_hardware_error(self, ident: int, bits: int = 0x20) -> None:
        """Set Hardware Error Status bits (0x20 overload): torque off, alert bit on."""
        with self._lock:
            self._hw_cause[ident] = bits
            s = self.servos[ident]
            s.hw_error |= bits
            s.mem[64] = 0
            s.publish()

    def clear_hardware_cause(self, ident: int) -> None:
        """Remove the cause: the flag stays until a REBOOT, as on the servo."""
        with self._lock:
            self._hw_cause.pop(ident, None)

    # --- protocol ---------------------------------------------------------------------------
    def _corrupt(self, data: bytes) -> bytes:
        if self.faults.bad_crc > 0 and len(data) > 2:
            self.faults.bad_crc -= 1
            return data[:-1] + bytes([data[-1] ^ 0x5A])
        return data

    def _status(self, servo: _Servo, error: int, params: bytes = b"") -> None:
        if servo.hw_error:
            error |= 0x80
        stuffed = _stuff(params)
        length = (len(stuffed) + 4).to_bytes(2, "little")  # inst, error, params, crc
        pkt = b"\xff\xff\xfd\x00" + bytes([servo.id]) + length + bytes([0x55, error]) + stuffed
        self._send(pkt + crc16_dxl(pkt).to_bytes(2, "little"))

    def _parse(self) -> None:
        buf = self._rx
        while True:
            i = buf.find(b"\xff\xff\xfd\x00")
            if i < 0:
                del buf[: max(0, len(buf) - 3)]
                return
            del buf[:i]
            if len(buf) < 10:
                return
            length = int.from_bytes(buf[5:7], "little")
            total = 7 + length
            if length < 3 or length > 1000:
                del buf[:4]
                continue
            if len(buf) < total:
                return
            pkt = bytes(buf[:total])
            del buf[:total]
            if crc16_dxl(pkt[:-2]) != int.from_bytes(pkt[-2:], "little"):
                if pkt[4] in self.servos:
                    self._status(self.servos[pkt[4]], 0x03)  # CRC error
                continue
            if self._request_lost():
                continue
            self.rx_times.append(time.perf_counter())
            now = time.monotonic()
            for s in self.servos.values():
                s.last_rx = now
            self._handle(pkt[4], pkt[7], pkt[8:-2])

    def _handle(self, ident: int, inst: int, p: bytes) -> None:
        servos = self.servos
        if inst == 0x01:  # PING
            targets = (
                servos.values() if ident == 0xFE else [servos[ident]] if ident in servos else []
            )
            for s in targets:
                self._status(s, 0, s.get(0).to_bytes(2, "little") + bytes([s.mem[6]]))
        elif inst == 0x02 and ident in servos:  # READ
            addr, n = int.from_bytes(p[0:2], "little"), int.from_bytes(p[2:4], "little")
            s = servos[ident]
            self._status(s, 0, bytes(s.mem[addr : addr + n]))
        elif inst == 0x03 and ident in servos:  # WRITE
            addr = int.from_bytes(p[0:2], "little")
            err = self._write(servos[ident], addr, p[2:])
            self._status(servos[ident], err)
        elif inst == 0x08 and ident in servos:  # REBOOT
            s = servos[ident]
            self._status(s, 0)
            if ident not in self._hw_cause:
                s.hw_error = 0
            s.mem[64] = 0
            s._set(98, 0)
            s.v = 0.0
            s.publish()
        elif inst == 0x82 and ident == 0xFE:  # SYNC_READ
            addr, n = int.from_bytes(p[0:2], "little"), int.from_bytes(p[2:4], "little")
            for i in p[4:]:
                if i in servos:
                    s = servos[i]
                    self._status(s, 0, bytes(s.mem[addr : addr + n]))
        elif inst == 0x83 and ident == 0xFE:  # SYNC_WRITE
            addr, n = int.from_bytes(p[0:2], "little"), int.from_bytes(p[2:4], "little")
            for k in range(4, len(p) - n + 1, n + 1):
                i = p[k]
                if i in servos:
                    self._write(servos[i], addr, p[k + 1 : k + 1 + n])
        elif ident in servos:
            self._status(servos[ident], 0x02)  # instruction error

    def _write(self, s: _Servo, addr: int, data: bytes) -> int:
        """Apply a write (one field or consecutive ones) as the servo would; the status
        error code (0 = ok). Every field is checked before any is written."""
        fields = _split_fields(addr, data)
        if fields is None:
            return 0x05 if addr in _TABLE else 0x07
        for a, d in fields:
            err = self._check_field(s, a, d)
            if err:
                return err
        for a, d in fields:
            s.mem[a : a + len(d)] = d
        s.publish()
        return 0

    def _check_field(self, s: _Servo, addr: int, data: bytes) -> int:
        """The error code a write of one field gets (0 = accepted)."""
        value = int.from_bytes(data, "little", signed=True)
        t = time.monotonic() - self._t0
        if addr in (104, 116):
            self.goal_log.append(
                (t, s.id, "goal_velocity" if addr == 104 else "goal_position", value)
            )
        if addr < 64 and s.torque:
            return 0x07  # access error: EEPROM with torque on
        if addr in (104, 116) and s.get(98) == -1:
            return 0x07  # bus watchdog tripped: goals refused until cleared
        if addr == 104 and abs(value) > s.get(44):
            self.limit_violations += 1
            return 0x06  # data limit error
        if addr == 64 and value == 1 and s.hw_error:
            return 0x80 | 0x01
        if addr == 11 and value not in (1, 3, 4):
            return 0x04
        if addr == 98 and value != 0 and s.get(98) == -1:
            return 0x04  # clear (write 0) first
        if addr == 116 and s.mode == 3 and not s.get(52) <= value <= s.get(48):
            self.limit_violations += 1
            return 0x06  # position mode: goal outside the Position Limits
        return 0

    def _substep(self, dt: float) -> None:
        now = time.monotonic()
        for s in self.servos.values():
            s.bus_watchdog(now)
            s.step(dt)


def _split_fields(addr: int, data: bytes) -> list[tuple[int, bytes]] | None:
    """The fields of :data:`_TABLE` a write covers, exactly; None if it is misaligned."""
    out, a, rest = [], addr, data
    while rest:
        size = _TABLE.get(a)
        if size is None or len(rest) < size:
            return None
        out.append((a, rest[:size]))
        a, rest = a + size, rest[size:]
    return out or None


def _stuff(params: bytes) -> bytes:
    """Byte stuffing of Protocol 2.0: FF FF FD -> FF FF FD FD."""
    return params.replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")


# === PTU ======================================================================================
