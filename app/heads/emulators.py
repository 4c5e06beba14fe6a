"""Device emulators on pseudo-terminals: a Dynamixel X-series bus and a FLIR PTU.

Each emulator owns the master side of ``os.openpty()`` (raw mode, the slave fd kept open
so that reading the master never fails while no client is attached) and publishes the
slave under a stable symlink, :attr:`PtyDevice.path`, like a udev ``/dev/serial/by-id``
name: :meth:`PtyDevice.unplug` closes the pty (the client's next read/write fails),
:meth:`PtyDevice.replug` opens a new one behind the same path. A thread serves requests
and integrates simple dynamics in 1 ms substeps of wall-clock time.

Fault injection (:class:`Faults`): drop one byte of the next ``n`` replies, corrupt their
CRC (Dynamixel) or garble them (PTU), answer ``late_s`` late, stay mute; a bad cable's
random faults (every reply ``delay_s`` late, each reply garbled with probability
``garble_p`` or lost with ``drop_p``, each request lost with ``drop_request_p``, from a
seeded generator); plus unplug/replug and a hardware error bit (Dynamixel) or an axis
fault (PTU). Unplugged, a device goes on with its last goals, as a real one does: the
emulated physics keeps running.

Every goal a client sends is appended to ``goal_log`` as ``(time, id, field, value)`` (raw
device units), accepted or not, so that a test can check what a driver really sent.
"""

from __future__ import annotations

import math
import os
import random
import select
import tempfile
import threading
import time
import tty
from dataclasses import dataclass
from typing import Any

__all__ = ["Faults", "PtyDevice", "DynamixelBusEmulator", "PtuEmulator", "crc16_dxl"]

SUBSTEP = 1e-3


@dataclass
class Faults:
    """Faults of the link.

    Attributes
    ----------
    drop_byte, bad_crc, late : int
        Applied to the next replies (each counter decreases as a reply goes out): one byte
        dropped, the CRC corrupted (Dynamixel) or the text garbled (PTU), ``late_s`` late.
    mute : bool
        No reply at all.
    delay_s : float
        Every reply this late (a slow adapter or a device's return delay).
    garble_p, drop_p : float
        Probability that a reply is garbled (one random byte changed: a Dynamixel reply then
        fails its CRC or its header) or lost altogether.
    drop_request_p : float
        Probability that a request is lost on the way: the device never sees it (no reply,
        no effect, and it does not feed a bus watchdog).
    seed : int, optional
        Seed of the generator drawing the random faults (set with :meth:`PtyDevice.seed`).
    """

    drop_byte: int = 0
    bad_crc: int = 0
    late: int = 0
    late_s: float = 0.1
    mute: bool = False
    delay_s: float = 0.0
    garble_p: float = 0.0
    drop_p: float = 0.0
    drop_request_p: float = 0.0

    def clear(self) -> None:
        """No fault any more."""
        self.drop_byte = self.bad_crc = self.late = 0
        self.mute = False
        self.delay_s = self.garble_p = self.drop_p = self.drop_request_p = 0.0


class PtyDevice:
    """A device on a pseudo-terminal, reachable at :attr:`path` (a stable symlink)."""

    def __init__(self, path: str | None = None) -> None:
        self._dir = tempfile.mkdtemp(prefix="otelo-pty-")
        self.path = path or os.path.join(self._dir, "tty")
        self.faults = Faults()
        self.rng = random.Random(0)
        self.goal_log: list[tuple[float, Any, str, float]] = []
        self.rx_times: list[float] = []  # perf_counter of each complete request
        self._lock = threading.RLock()
        self._master: int | None = None
        self._slave: int | None = None
        self._outbox: list[tuple[float, bytes]] = []
        self._rx = bytearray()
        self._stop = False
        self._loops = 0
        self._t0 = time.monotonic()
        self._steps = 0
        self._plug()
        self._thread = threading.Thread(target=self._run, name=type(self).__name__, daemon=True)
        self._thread.start()

    # --- plug -------------------------------------------------------------------------------
    def _plug(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        link = self.path + ".new"
        if os.path.lexists(link):
            os.unlink(link)
        os.symlink(os.ttyname(slave), link)
        os.replace(link, self.path)
        self._master, self._slave = master, slave
        self._rx.clear()
        self._outbox.clear()

    def unplug(self) -> None:
        """Cut the link: the client's port fails until :meth:`replug`."""
        with self._lock:
            for fd in (self._master, self._slave):
                if fd is not None:
                    os.close(fd)
            self._master = self._slave = None
            if os.path.lexists(self.path):
                os.unlink(self.path)

    def replug(self) -> None:
        """A new pty behind the same :attr:`path`."""
        with self._lock:
            if self._master is None:
                self._plug()

    @property
    def plugged(self) -> bool:
        return self._master is not None

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=1.0)
        self.unplug()

    def __enter__(self) -> PtyDevice:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- serving ----------------------------------------------------------------------------
    def seed(self, value: int) -> None:
        """Seed the generator of the random faults (reproducible fault sequences)."""
        self.rng.seed(value)

    def _send(self, data: bytes) -> None:
        """Queue a reply, with the faults applied."""
        f = self.faults
        if f.mute or (f.drop_p > 0.0 and self.rng.random() < f.drop_p):
            return
        if f.drop_byte > 0 and len(data) > 1:
            f.drop_byte -= 1
            i = self._drop_index(data)
            data = data[:i] + data[i + 1 :]
        data = self._corrupt(data)
        if f.garble_p > 0.0 and self.rng.random() < f.garble_p:
            data = self._garble(data)
        due = time.monotonic() + f.delay_s
        if f.late > 0:
            f.late -= 1
            due += f.late_s
        self._outbox.append((due, data))

    def _request_lost(self) -> bool:
        """Draw whether the request just received is lost on the way (``drop_request_p``)."""
        p = self.faults.drop_request_p
        return p > 0.0 and self.rng.random() < p

    def _corrupt(self, data: bytes) -> bytes:
        return data

    def _garble(self, data: bytes) -> bytes:
        """One random byte changed (noise on the line)."""
        i = self.rng.randrange(len(data))
        return data[:i] + bytes([data[i] ^ self.rng.randrange(1, 256)]) + data[i + 1 :]

    def _drop_index(self, data: bytes) -> int:
        """Which byte a dropped-byte fault removes."""
        return len(data) // 2

    def settle(self, timeout: float = 0.5) -> None:
        """Wait until every byte written to the device so far has been served."""
        start = self._loops
        end = time.monotonic() + timeout
        while self._loops < start + 2 and time.monotonic() < end:
            time.sleep(0.0002)

    def _run(self) -> None:
        while not self._stop:
            self._loops += 1
            with self._lock:
                fd = self._master
            if fd is None:
                time.sleep(SUBSTEP)
                with self._lock:
                    self._advance_to_now()
                continue
            try:
                r, _, _ = select.select([fd], [], [], SUBSTEP)
                with self._lock:
                    if self._master != fd:
                        continue
                    if r:
                        try:
                            chunk = os.read(fd, 4096)
                        except BlockingIOError:
                            chunk = b""
                        self._advance_to_now()
                        if chunk:
                            self._rx.extend(chunk)
                            self._parse()
                    else:
                        self._advance_to_now()
                    now = time.monotonic()
                    due = [o for o in self._outbox if o[0] <= now]
                    self._outbox = [o for o in self._outbox if o[0] > now]
                    for _, data in due:
                        os.write(fd, data)
            except OSError:
                time.sleep(SUBSTEP)

    def _advance_to_now(self) -> None:
        """Integrate the physics up to now (the lock is held): a reading of the state by a
        test is then of this instant, however late this device's thread runs."""
        n = int((time.monotonic() - self._t0) / SUBSTEP) - self._steps
        for _ in range(min(n, 5000)):
            self._substep(SUBSTEP)
        self._steps += n

    # --- for subclasses ---------------------------------------------------------------------
    def _parse(self) -> None:
        raise NotImplementedError

    def _substep(self, dt: float) -> None:
        raise NotImplementedError


# === Dynamixel =================================================================================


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


def _toward(x: float, v: float, goal: float, vmax: float, a: float, dt: float):
    """One substep of a trapezoidal move to ``goal``: new ``(x, v)``; stops on the goal."""
    e = goal - x
    if abs(e) < 1e-9:
        return goal, 0.0
    vdes = math.copysign(min(vmax, math.sqrt(2.0 * a * abs(e))), e)
    v = vdes if math.isinf(a) else min(max(vdes, v - a * dt), v + a * dt)
    step = v * dt
    if step * e > 0 and abs(step) >= abs(e):  # arrives within this substep
        return goal, 0.0
    return x + step, v


def _stuff(params: bytes) -> bytes:
    """Byte stuffing of Protocol 2.0: FF FF FD -> FF FF FD FD."""
    return params.replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")


# === PTU ======================================================================================


class _PtuAxis:
    def __init__(self, res: float, lo: int, hi: int) -> None:
        self.res = res  # arc-seconds per position
        self.lo, self.hi = lo, hi
        self.x = 0.0
        self.v = 0.0
        self.x_min = self.x_max = 0.0
        self.goal = 0
        self.speed = 1000  # desired speed (positions/s; signed in velocity mode)
        self.accel = 2000
        self.upper = 6000  # upper speed limit

    def step(self, dt: float, velocity_mode: bool) -> None:
        a = float(self.accel)
        dv = a * dt
        if velocity_mode:
            self.v = min(max(float(self.speed), self.v - dv), self.v + dv)
            self.x += self.v * dt
        else:
            self.x, self.v = _toward(self.x, self.v, float(self.goal), abs(self.speed), a, dt)
        if self.x >= self.hi:
            self.x, self.v = float(self.hi), 0.0
        elif self.x <= self.lo:
            self.x, self.v = float(self.lo), 0.0
        self.x_min, self.x_max = min(self.x_min, self.x), max(self.x_max, self.x)

    def halt(self, velocity_mode: bool) -> None:
        if velocity_mode:
            self.speed = 0
        else:
            brake = self.v * abs(self.v) / (2.0 * self.accel)
            self.goal = round(min(max(self.x + brake, self.lo), self.hi))


class PtuEmulator(PtyDevice):
    """A FLIR (Directed Perception) pan-tilt unit speaking the ASCII protocol.

    Commands: ``ED``/``EE`` echo, ``FT``/``FV`` feedback, ``PR``/``TR`` resolution,
    ``PN``/``PX``/``TN``/``TX`` limits, ``PP``/``TP`` absolute, ``PO``/``TO`` offset,
    ``PS``/``TS`` speed, ``PA``/``TA`` acceleration, ``PD``/``TD`` current speed (query) or
    delta speed, ``PU``/``TU`` upper speed, ``CI``/``CV`` position or pure velocity control
    (in ``CV`` the speed is signed and the axis runs at it), ``H``/``HP``/``HT`` halt,
    ``A`` await, ``I``/``S`` execution mode, ``V`` version. Replies ``*`` / ``* <value>`` /
    ``! <message>``, each ended by CR LF. Echo and verbose feedback are on at power-up.
    ``axis_fault`` makes every motion command fail with ``! ... axis fault`` and halts.
    """

    def __init__(self, path: str | None = None, res: float = 46.2857) -> None:
        self.axes = {"P": _PtuAxis(res, -7000, 7000), "T": _PtuAxis(res, -2000, 2000)}
        self.echo = True
        self.terse = False
        self.velocity_mode = False
        self.axis_fault = False
        self._awaiting = False
        super().__init__(path)

    def position(self, axis: str) -> int:
        with self._lock:
            self._advance_to_now()
            return round(self.axes[axis].x)

    def speed(self, axis: str) -> float:
        with self._lock:
            self._advance_to_now()
            return self.axes[axis].v

    def excursion(self, axis: str) -> tuple[float, float]:
        """Lowest and highest position of an axis (positions) since
        :meth:`reset_excursion` or :meth:`set_position`, over every 1 ms substep."""
        with self._lock:
            self._advance_to_now()
            ax = self.axes[axis]
            return ax.x_min, ax.x_max

    def reset_excursion(self) -> None:
        with self._lock:
            self._advance_to_now()
            for ax in self.axes.values():
                ax.x_min = ax.x_max = ax.x

    def set_position(self, axis: str, pos: int) -> None:
        with self._lock:
            ax = self.axes[axis]
            ax.x, ax.v, ax.goal = float(pos), 0.0, pos
            ax.x_min = ax.x_max = ax.x
            if self.velocity_mode:
                ax.speed = 0

    def _corrupt(self, data: bytes) -> bytes:
        if self.faults.bad_crc > 0:
            self.faults.bad_crc -= 1
            return b"\x8f?#\xfe" + data[4:]
        return data

    def _drop_index(self, data: bytes) -> int:
        return 0  # the '*': a digit lost would go unnoticed (ASCII has no checksum)

    def _garble(self, data: bytes) -> bytes:
        """Line noise a driver can see: one byte turned into a non-ASCII one (a changed
        digit would go unnoticed, ASCII has no checksum)."""
        i = self.rng.randrange(len(data))
        return data[:i] + bytes([0x80 | self.rng.randrange(128)]) + data[i + 1 :]

    def _reply(self, text: str) -> None:
        self._send(text.encode("latin-1") + b"\r\n")

    def _parse(self) -> None:
        buf = self._rx
        while True:
            cut = [i for i in (buf.find(b" "), buf.find(b"\r"), buf.find(b"\n")) if i >= 0]
            if not cut:
                return
            i = min(cut)
            token = bytes(buf[:i]).decode("latin-1", "replace").strip().upper()
            del buf[: i + 1]
            if not token or self._request_lost():
                continue
            self.rx_times.append(time.perf_counter())
            if self.echo:  # the echo is not a reply: no fault applies to it
                self._outbox.append((time.monotonic(), token.encode() + b" "))
            self._command(token)

    def _ok(self, value: Any = None, verbose: str = "") -> None:
        if value is None:
            self._reply("*")
        elif self.terse:
            self._reply(f"* {value}")
        else:
            self._reply(f"* {verbose}{value}")

    def _command(self, tok: str) -> None:
        t = time.monotonic() - self._t0
        head, num = tok, None
        for k, ch in enumerate(tok):
            if ch in "-+0123456789.":
                head, num = tok[:k], tok[k:]
                break
        try:
            val = None if num is None else int(float(num))
        except ValueError:
            self._reply("! Illegal argument")
            return
        simple = {"ED": ("echo", False), "EE": ("echo", True), "FT": ("terse", True)}
        if head in simple:
            attr, v = simple[head]
            setattr(self, attr, v)
            self._ok()
            return
        if head == "FV":
            self.terse = False
            self._ok()
        elif head in ("I", "S", "R"):
            self._ok()
        elif head == "V":
            self._ok("Pan-Tilt Controller emulator v1.0 (Otelo)")
        elif head == "A":
            self._awaiting = True
        elif head in ("CI", "CV"):
            if self.axis_fault:
                self._reply("! axis fault")
                return
            vm = head == "CV"
            if vm != self.velocity_mode:
                for ax in self.axes.values():
                    ax.goal = round(ax.x)
                    ax.speed = 0 if vm else abs(ax.speed) or 1000
            self.velocity_mode = vm
            self._ok()
        elif head == "C":
            self._ok("CV" if self.velocity_mode else "CI")
        elif head in ("H", "HP", "HT"):
            names = "PT" if head == "H" else head[1]
            for n in names:
                self.axes[n].halt(self.velocity_mode)
            self._ok()
        elif len(head) == 2 and head[0] in "PT" and head[1] in "RNXPOSADU":
            self._axis_command(head[0], head[1], val, t)
        else:
            self._reply("! Illegal command")

    def _axis_command(self, n: str, c: str, val: int | None, t: float) -> None:
        ax = self.axes[n]
        name = "Pan" if n == "P" else "Tilt"
        if val is None:  # queries
            q = {
                "R": (f"{ax.res:.4f}", f"{name} resolution is ", " seconds arc per position"),
                "N": (ax.lo, f"Minimum {name} position is ", ""),
                "X": (ax.hi, f"Maximum {name} position is ", ""),
                "P": (round(ax.x), f"Current {name} position is ", ""),
                "O": (ax.goal - round(ax.x), f"{name} offset is ", ""),
                "S": (ax.speed, f"Desired {name} speed is ", " positions/sec"),
                "A": (ax.accel, f"{name} acceleration is ", " positions/sec^2"),
                "D": (round(ax.v), f"Current {name} speed is ", " positions/sec"),
                "U": (ax.upper, f"Maximum {name} speed is ", " positions/sec"),
            }[c]
            self._ok(q[0], q[1])
            return
        if c in "POSD" and self.axis_fault:
            self._reply(f"! {name} axis fault")
            ax.halt(self.velocity_mode)
            return
        if c in "PO":
            goal = val if c == "P" else ax.goal + val
            self.goal_log.append((t, n, "position", goal))
            if self.velocity_mode:
                self._reply("! Position commands are illegal in velocity mode")
            elif not ax.lo <= goal <= ax.hi:
                self._reply(f"! Illegal {name} position")
            else:
                ax.goal = goal
                self._ok()
        elif c in "SD":
            speed = val if c == "S" else ax.speed + val
            self.goal_log.append((t, n, "velocity" if self.velocity_mode else "speed", speed))
            ok = abs(speed) <= ax.upper if self.velocity_mode else 0 <= speed <= ax.upper
            if not ok:
                self._reply(f"! Illegal {name} speed")
            else:
                ax.speed = speed
                self._ok()
        elif c == "A":
            if val <= 0:
                self._reply("! Illegal acceleration")
            else:
                ax.accel = val
                self._ok()
        elif c in "NX":
            if c == "N":
                ax.lo = val
            else:
                ax.hi = val
            self._ok()
        else:
            self._reply("! Illegal command")

    def _substep(self, dt: float) -> None:
        for ax in self.axes.values():
            ax.step(dt, self.velocity_mode)
        if self._awaiting and all(
            ax.v == 0.0 and (self.velocity_mode or round(ax.x) == ax.goal)
            for ax in self.axes.values()
        ):
            self._awaiting = False
            self._ok()
