"""Hardware heads: the :class:`Head` protocol, JSON configs, the safety layer, drivers.

Typical use::

    from app.heads import open_head
    with open_head("heads/dynamixel-example.json") as head:   # a SafeHead
        state = head.read()
        head.command(HeadCommand("velocity", 0.1, 0.0, 0.0))
        print(head.status())
"""

from typing import Any

# The built-in drivers; each module registers its class (app.heads.registry).
from . import dynamixel, ptu  # noqa: F401
from .base import AXES, AxisLimits, DigitalAxis, Head, HeadFault, SoftLimits
from .config import AxisConfig, ConfigError, HeadConfig, ProtocolRules, load_config, open_head
from .registry import DRIVERS, register_driver
from .safety import SafeHead, max_speed_toward_limit

__all__ = [
    "AXES",
    "AxisLimits",
    "AxisConfig",
    "ConfigError",
    "DRIVERS",
    "DigitalAxis",
    "Head",
    "HeadConfig",
    "HeadFault",
    "ProtocolRules",
    "SafeHead",
    "SimHeadAdapter",
    "SoftLimits",
    "load_config",
    "max_speed_toward_limit",
    "open_head",
    "register_driver",
]


def __getattr__(name: str) -> Any:
    # The simulator's adapter is loaded on first use: a hardware head never imports tracker.sim.
    if name == "SimHeadAdapter":
        from .simulated import SimHeadAdapter

        return SimHeadAdapter
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
