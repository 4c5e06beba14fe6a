"""The head drivers by protocol name: the one table the configuration loader dispatches on.

A driver is a class taking a :class:`app.heads.config.HeadConfig` (connecting in its
constructor), offering the :class:`app.heads.base.Head` protocol, and carrying its
protocol's rules as ``RULES`` (an :class:`app.heads.config.ProtocolRules`). Its module ends
with one line, ``register_driver("name", TheDriver)``; :mod:`app.heads` imports the built-in
driver modules. This module imports none of them, nor the configuration module, so there is
no import circle: config -> registry, driver -> config, registry.
"""

from __future__ import annotations

from typing import Any

__all__ = ["DRIVERS", "driver_class", "protocols", "register_driver"]

DRIVERS: dict[str, type[Any]] = {}
"""Driver class per ``protocol`` of a head's configuration."""


def register_driver(protocol: str, driver: type[Any]) -> None:
    """Make ``driver`` the class of configurations whose ``protocol`` is ``protocol``.

    Raises
    ------
    ValueError
        If the name is taken by another class, or the class has no ``RULES``.
    """
    if not (isinstance(protocol, str) and protocol):
        raise ValueError(f"a protocol name must be a non-empty string; got {protocol!r}")
    if getattr(driver, "RULES", None) is None:
        raise ValueError(f"driver {driver.__name__} needs RULES (app.heads.config.ProtocolRules)")
    other = DRIVERS.get(protocol)
    if other is not None and other is not driver:
        raise ValueError(f"protocol {protocol!r} is already {other.__name__}'s")
    DRIVERS[protocol] = driver


def protocols() -> tuple[str, ...]:
    """The registered protocol names, in the order they were registered."""
    return tuple(DRIVERS)


def driver_class(protocol: str) -> type[Any]:
    """The driver class of a protocol (KeyError if none is registered)."""
    return DRIVERS[protocol]
