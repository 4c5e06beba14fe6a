"""An emulated FLIR pan-tilt unit (ASCII protocol) on a pseudo-terminal."""

from __future__ import annotations

import time
from typing import Any

from .pty import PtyDevice, _toward

__all__ = ["PtuEmulator"]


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
