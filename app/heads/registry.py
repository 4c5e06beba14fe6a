"""The head drivers by protocol name, and :func:`open_head` (a configuration to a driver).

A new driver is its own module (a class taking a :class:`app.heads.config.HeadConfig`) and a
line in :data:`DRIVERS`; the configuration module imports no driver, so no import circle.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .config import HeadConfig, load_config
from .dynamixel import DynamixelHead
from .ptu import PtuHead
from .safety import SafeHead

__all__ = ["DRIVERS", "open_head"]

DRIVERS: dict[str, type[Any]] = {"dynamixel": DynamixelHead, "ptu": PtuHead}
"""Driver class per ``protocol`` of a head's configuration."""


def open_head(config: HeadConfig | str | Path, *, safe: bool = True) -> Any:
    """The driver of a configuration, connected; wrapped in a SafeHead unless ``safe=False``.

    Parameters
    ----------
    config : HeadConfig or path
        The configuration or its file.
    safe : bool
        Return ``SafeHead(driver, config.limits, watchdog_s=config.watchdog_s)``.

    Returns
    -------
    SafeHead or driver
        The connected head.
    """
    cfg = config if isinstance(config, HeadConfig) else load_config(config)
    head = DRIVERS[cfg.protocol](cfg)
    if not safe:
        return head
    return SafeHead(head, cfg.limits, watchdog_s=cfg.watchdog_s)
