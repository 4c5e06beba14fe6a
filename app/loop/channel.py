"""Length-prefixed pickles over a stream socket: the engine process's one channel."""

from __future__ import annotations

import pickle
import select
import socket
import struct
from collections import deque
from typing import Any

__all__ = ["Channel"]

_LEN = struct.Struct("<I")


class Channel:
    """Length-prefixed pickles over a stream socket; the child's side never blocks to send.

    The engine writes what the socket takes and keeps the rest (written at the next frame
    or while it waits); only when ``limit`` bytes are pending does it wait for the parent
    (nothing is dropped). The parent reads in large chunks, so frames that piled up while
    its servers held its interpreter lock are taken in one go, not one wake-up each.
    """

    def __init__(self, sock: socket.socket, *, nonblocking: bool, limit: int = 64 << 20) -> None:
        self.sock = sock
        self._out = bytearray()
        self._in = bytearray()
        self._ready: deque[Any] = deque()
        self._limit = limit
        if nonblocking:
            sock.setblocking(False)

    # --- sending (child: non-blocking; parent: sendall) ----------------------------------------
    def put(self, item: Any) -> None:
        data = pickle.dumps(item, protocol=pickle.HIGHEST_PROTOCOL)
        self._out += _LEN.pack(len(data))
        self._out += data
        self.flush()
        while len(self._out) > self._limit:
            select.select([], [self.sock], [])
            self.flush()

    def flush(self) -> None:
        while self._out:
            try:
                n = self.sock.send(self._out)
            except (BlockingIOError, InterruptedError):
                return
            del self._out[:n]

    @property
    def pending(self) -> bool:
        return bool(self._out)

    def send_now(self, item: Any) -> None:
        data = pickle.dumps(item, protocol=pickle.HIGHEST_PROTOCOL)
        self.sock.sendall(_LEN.pack(len(data)) + data)

    # --- receiving -----------------------------------------------------------------------------
    def read_some(self) -> bool:
        """Read what is there (blocking socket: wait for some); False at end of stream."""
        try:
            chunk = self.sock.recv(1 << 20)
        except (BlockingIOError, InterruptedError):
            return True
        if not chunk:
            return False
        self._in += chunk
        return True

    def _parse(self) -> None:
        pos = 0
        buf = self._in
        while len(buf) - pos >= 4:
            (n,) = _LEN.unpack_from(buf, pos)
            if len(buf) - pos - 4 < n:
                break
            self._ready.append(pickle.loads(buf[pos + 4 : pos + 4 + n]))  # a copy
            pos += 4 + n
        if pos:
            del buf[:pos]

    def messages(self) -> list[Any]:
        """The complete messages read so far, in order (taken out of the channel)."""
        self._parse()
        out = list(self._ready)
        self._ready.clear()
        return out

    def recv_one(self, timeout: float | None) -> Any:
        """The next message (blocking socket), or raise TimeoutError / EOFError."""
        self.sock.settimeout(timeout)
        try:
            while True:
                self._parse()
                if self._ready:
                    return self._ready.popleft()
                if not self.read_some():
                    raise EOFError("the other side closed")
        finally:
            self.sock.settimeout(None)
