"""A hardware head described by a small JSON file: read it, check the fields every head
shares, and hand the protocol's own fields to its driver's rules through the registry.

Format (every field required unless marked optional; unknown fields are errors, so that a
typo never silently leaves a default in force)::

    {
      "name": "lab-head",                  # optional, free text
      "protocol": "dynamixel",             # a name in app.heads.registry: "dynamixel" | "ptu"
      "port": "/dev/ttyUSB0",              # device path (pyserial URL for "ptu")
      "baud": 1000000,                     # one of the driver's rates
      "watchdog_s": 0.25,                  # no command for this long: the head is stopped
                                           # (PTU: also how far ahead, in time, a velocity's
                                           # position goal lies)
      "axes": {
        "tilt":        {AXIS},
        "verg_dom":    {AXIS},
        "verg_nondom": {AXIS} | {"digital": true, limits...}
      }
    }

    AXIS = {
      "id": 1,                   # the driver's: Dynamixel ID 0-252; PTU "tilt" or "pan"
      "ticks_per_rev": 4096,     # encoder scale: exactly one of ticks_per_rev,
                                 # counts_per_deg, arcsec_per_position (PTU: optional,
                                 # read from the unit with PR/TR and checked against it)
      "zero_offset": 0,          # optional, encoder counts at angle 0 (default 0)
      "direction": 1,            # optional, +1 or -1 (mounting sense, default +1)
      "min_deg": -30, "max_deg": 30,        # soft angle limits
      "max_speed_deg_s": 120,               # speed limit (and ballistic profile speed)
      "max_accel_deg_s2": 3000              # acceleration limit
    }

What a protocol adds (its baud rates, what an axis id is, whether an encoder scale is
required, how its axes may be laid out) is its driver's :class:`ProtocolRules`, in the
driver's modules (:class:`app.heads.dynamixel_protocol.DynamixelRules`,
:class:`app.heads.ptu.PtuRules`): this module knows no protocol. A ``digital`` axis (only
``verg_nondom``) is not a motor: the registration band is shifted instead
(:class:`app.heads.base.DigitalAxis`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tracker.types import AXES

from .base import AxisLimits, SoftLimits
from .registry import driver_class, protocols
from .safety import SafeHead

__all__ = ["ConfigError", "AxisConfig", "HeadConfig", "ProtocolRules", "load_config", "open_head"]

_ANGLE_RANGE = {"tilt": (-90.0, 90.0), "verg_dom": (-180.0, 180.0), "verg_nondom": (-180.0, 180.0)}
_SPEED_RANGE = (0.0, 1000.0)  # deg/s, exclusive of 0
_ACCEL_RANGE = (0.0, 100000.0)  # deg/s^2, exclusive of 0
_WATCHDOG_RANGE = (0.02, 5.0)  # s
_OFFSET_RANGE = (-(2**31) + 1, 2**31 - 1)
_AXIS_KEYS = {
    "id",
    "digital",
    "ticks_per_rev",
    "counts_per_deg",
    "arcsec_per_position",
    "zero_offset",
    "direction",
    "min_deg",
    "max_deg",
    "max_speed_deg_s",
    "max_accel_deg_s2",
}
_SCALES = ("ticks_per_rev", "counts_per_deg", "arcsec_per_position")
_TOP_KEYS = {"name", "protocol", "port", "baud", "watchdog_s", "axes"}


class ConfigError(ValueError):
    """A head configuration field is missing or out of range; the message names it."""


class ProtocolRules:
    """What a protocol adds to the shared fields: each driver's module subclasses it.

    A driver class carries its rules as ``RULES`` (``DynamixelHead.RULES``); the
    configuration loader finds them through :func:`app.heads.registry.driver_class`.
    The defaults accept any id and need no encoder scale.
    """

    bauds: tuple[int, ...] = ()
    """The baud rates the protocol's link accepts (empty: any positive integer)."""

    def axis_id(self, where: str, ident: Any) -> int | str | None:
        """The checked ``id`` of a motor axis (``where`` names the field in errors)."""
        return ident

    def scale(self, where: str, counts_per_deg: float | None) -> float | None:
        """The encoder scale of a motor axis (None: none given in the file)."""
        return counts_per_deg

    def check(self, axes: tuple[AxisConfig, AxisConfig, AxisConfig]) -> None:
        """The axes taken together (layout, which may be digital); raise ConfigError."""


@dataclass(frozen=True)
class AxisConfig:
    """One axis of a head configuration (see the module docstring).

    ``counts_per_deg`` is None for a PTU axis whose scale is read from the unit, and for a
    digital axis.
    """

    name: str
    id: int | str | None
    digital: bool
    counts_per_deg: float | None
    zero_offset: int
    direction: int
    limits: AxisLimits

    def to_counts(self, angle_rad: float, counts_per_deg: float | None = None) -> float:
        """Encoder counts (not rounded) of an angle."""
        cpd = counts_per_deg or self.counts_per_deg
        assert cpd is not None
        return self.zero_offset + self.direction * math.degrees(angle_rad) * cpd

    def to_angle(self, counts: float, counts_per_deg: float | None = None) -> float:
        """Angle (rad) of an encoder count."""
        cpd = counts_per_deg or self.counts_per_deg
        assert cpd is not None
        return math.radians(self.direction * (counts - self.zero_offset) / cpd)


@dataclass(frozen=True)
class HeadConfig:
    """A validated head configuration (build with :meth:`from_dict` or :func:`load_config`)."""

    protocol: str
    port: str
    baud: int
    watchdog_s: float
    tilt: AxisConfig
    verg_dom: AxisConfig
    verg_nondom: AxisConfig
    name: str = ""

    def axes(self) -> tuple[AxisConfig, AxisConfig, AxisConfig]:
        return (self.tilt, self.verg_dom, self.verg_nondom)

    @property
    def limits(self) -> SoftLimits:
        return SoftLimits(self.tilt.limits, self.verg_dom.limits, self.verg_nondom.limits)

    @classmethod
    def from_dict(cls, d: Any) -> HeadConfig:
        """Validate a parsed JSON document.

        Raises
        ------
        ConfigError
            Naming the first bad field and the allowed values or range.
        """
        if not isinstance(d, dict):
            raise ConfigError("config: must be a JSON object")
        _no_unknown(d, _TOP_KEYS, "")
        protocol = d.get("protocol")
        names = protocols()
        if protocol not in names:
            choices = " or ".join(", ".join(repr(n) for n in names).rsplit(", ", 1))
            raise ConfigError(f"protocol: must be {choices}; got {protocol!r}")
        rules: ProtocolRules = driver_class(protocol).RULES
        port = d.get("port")
        if not isinstance(port, str) or not port.strip():
            raise ConfigError(f"port: must be a non-empty string (device path); got {port!r}")
        baud = d.get("baud")
        if rules.bauds:
            if isinstance(baud, bool) or baud not in rules.bauds:
                raise ConfigError(
                    f"baud: must be one of {list(rules.bauds)} for {protocol}; got {baud!r}"
                )
        elif isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
            raise ConfigError(f"baud: must be a positive integer; got {baud!r}")
        watchdog = _number(d, "watchdog_s", "watchdog_s", *_WATCHDOG_RANGE)
        name = d.get("name", "")
        if not isinstance(name, str):
            raise ConfigError(f"name: must be a string; got {name!r}")
        axes_d = d.get("axes")
        if not isinstance(axes_d, dict):
            raise ConfigError(f"axes: must be an object with keys {list(AXES)}")
        _no_unknown(axes_d, set(AXES), "axes.")
        tilt, verg_dom, verg_nondom = (_axis(rules, a, axes_d.get(a)) for a in AXES)
        axes = (tilt, verg_dom, verg_nondom)
        ids = [ax.id for ax in axes if not ax.digital]
        if len(set(ids)) != len(ids):
            raise ConfigError(f"axes.*.id: ids must be distinct; got {ids}")
        rules.check(axes)
        return cls(protocol, port, int(baud), watchdog, *axes, name=name)


def _no_unknown(d: dict[str, Any], allowed: set[str], prefix: str) -> None:
    for key in d:
        if key not in allowed:
            raise ConfigError(f"{prefix}{key}: unknown field; allowed: {sorted(allowed)}")


def _number(
    d: dict[str, Any], key: str, where: str, lo: float, hi: float, *, open_lo: bool = False
) -> float:
    v = d.get(key)
    rng = f"({lo}, {hi}]" if open_lo else f"[{lo}, {hi}]"
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ConfigError(f"{where}: must be a number in {rng}; got {v!r}")
    if not (lo < v <= hi if open_lo else lo <= v <= hi):
        raise ConfigError(f"{where}: must be in {rng}; got {v!r}")
    return float(v)


def _axis(rules: ProtocolRules, name: str, d: Any) -> AxisConfig:
    w = f"axes.{name}"
    if not isinstance(d, dict):
        raise ConfigError(f"{w}: must be an object")
    _no_unknown(d, _AXIS_KEYS, w + ".")
    digital = d.get("digital", False)
    if not isinstance(digital, bool):
        raise ConfigError(f"{w}.digital: must be true or false; got {digital!r}")
    if digital and name != "verg_nondom":
        raise ConfigError(f"{w}.digital: only verg_nondom may be digital")
    amin, amax = _ANGLE_RANGE[name]
    min_deg = _number(d, "min_deg", f"{w}.min_deg", amin, amax)
    max_deg = _number(d, "max_deg", f"{w}.max_deg", amin, amax)
    if not min_deg < max_deg:
        raise ConfigError(f"{w}.max_deg: must be above min_deg ({min_deg}); got {max_deg}")
    speed = _number(d, "max_speed_deg_s", f"{w}.max_speed_deg_s", *_SPEED_RANGE, open_lo=True)
    accel = _number(d, "max_accel_deg_s2", f"{w}.max_accel_deg_s2", *_ACCEL_RANGE, open_lo=True)
    limits = AxisLimits.from_degrees(min_deg, max_deg, speed, accel)
    if digital:
        for key in ("id", *_SCALES):
            if key in d:
                raise ConfigError(f"{w}.{key}: a digital axis has no {key}")
        return AxisConfig(name, None, True, None, 0, 1, limits)
    ident = rules.axis_id(f"{w}.id", d.get("id"))
    cpd = rules.scale(w, _scale(d, w))
    zero = d.get("zero_offset", 0)
    if (
        isinstance(zero, bool)
        or not isinstance(zero, int)
        or not (_OFFSET_RANGE[0] <= zero <= _OFFSET_RANGE[1])
    ):
        raise ConfigError(
            f"{w}.zero_offset: must be an integer in {list(_OFFSET_RANGE)}; got {zero!r}"
        )
    direction = d.get("direction", 1)
    if isinstance(direction, bool) or direction not in (1, -1):
        raise ConfigError(f"{w}.direction: must be 1 or -1; got {direction!r}")
    return AxisConfig(name, ident, False, cpd, int(zero), int(direction), limits)


def _scale(d: dict[str, Any], w: str) -> float | None:
    """Counts per degree of the one encoder scale given (None: none)."""
    scales = [k for k in _SCALES if k in d]
    if len(scales) > 1:
        raise ConfigError(f"{w}.{scales[1]}: give only one encoder scale; also got {scales[0]}")
    if not scales:
        return None
    if scales[0] == "ticks_per_rev":
        tpr = d["ticks_per_rev"]
        if isinstance(tpr, bool) or not isinstance(tpr, int) or not 1 <= tpr <= 2**24:
            raise ConfigError(f"{w}.ticks_per_rev: must be an integer in [1, {2**24}]; got {tpr!r}")
        return tpr / 360.0
    if scales[0] == "counts_per_deg":
        return _number(d, "counts_per_deg", f"{w}.counts_per_deg", 0.0, 1e6, open_lo=True)
    arcsec = _number(
        d, "arcsec_per_position", f"{w}.arcsec_per_position", 0.0, 3600.0, open_lo=True
    )
    return 3600.0 / arcsec


def load_config(path: str | Path) -> HeadConfig:
    """Read and validate a head configuration file.

    Raises
    ------
    ConfigError
        If the file is not JSON or a field is missing or out of range (the message names
        the file and the field).
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except OSError as e:
        raise ConfigError(f"{p}: cannot read ({e.strerror})") from e
    except json.JSONDecodeError as e:
        raise ConfigError(f"{p}: not valid JSON ({e.msg}, line {e.lineno})") from e
    try:
        return HeadConfig.from_dict(doc)
    except ConfigError as e:
        raise ConfigError(f"{p}: {e}") from None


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
    head = driver_class(cfg.protocol)(cfg)
    if not safe:
        return head
    return SafeHead(head, cfg.limits, watchdog_s=cfg.watchdog_s)
