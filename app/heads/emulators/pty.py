"""A device on a pseudo-terminal (:class:`PtyDevice`), its link faults, shared dynamics."""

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

__all__ = ["SUBSTEP", "Faults", "PtyDevice"]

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

    def settle(self, timeout: float = 0.5) -> bool:
        """Wait until every byte written to the device so far has been served.

        Returns
        -------
        bool
            False if the device thread had not gone round twice within ``timeout`` seconds.
        """
        start = self._loops
        end = time.monotonic() + timeout
        while self._loops < start + 2:
            if time.monotonic() >= end:
                return False
            time.sleep(0.0002)
        return True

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
