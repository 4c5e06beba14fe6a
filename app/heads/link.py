"""What every serial head driver does with its link: connect with retries, reconnect, close.

A driver subclasses :class:`SerialLink` and provides ``_connect()`` (open the port and
initialise the head, raising :class:`~app.heads.base.HeadFault`) and ``_close_port()``
(close and forget its port handle); it keeps ``connected`` up to date.
"""

from __future__ import annotations

import time

from .base import HeadFault

__all__ = ["SerialLink"]


class SerialLink:
    """Connect, reconnect and close of a driver on one serial port (module docstring)."""

    connected: bool = False

    def _connect(self) -> None:
        raise NotImplementedError

    def _close_port(self) -> None:
        raise NotImplementedError

    def connect(self, attempts: int = 3) -> None:
        """Open the port and initialise the head; a failed initialisation is tried again from
        the start (after 10 ms, 20 ms, ...), ``attempts`` times in all, unless not retryable."""
        for k in range(attempts):
            try:
                self._connect()
                return
            except HeadFault as e:
                if not e.retryable or k == attempts - 1:
                    raise
                time.sleep(0.01 * (k + 1))

    def reconnect(self) -> None:
        """Connect again (the safety layer's recovery after a fault)."""
        self.connect()

    def close(self) -> None:
        """Close the port, whatever state it is in (no stop: the safety layer stops first)."""
        try:
            self._close_port()
        except Exception:  # noqa: BLE001 - already gone
            pass
        self.connected = False
