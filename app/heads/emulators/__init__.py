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

from .dynamixel import DynamixelBusEmulator, crc16_dxl
from .ptu import PtuEmulator
from .pty import Faults, PtyDevice

__all__ = ["Faults", "PtyDevice", "DynamixelBusEmulator", "PtuEmulator", "crc16_dxl"]
