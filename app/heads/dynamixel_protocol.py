"""The Dynamixel X series' side of Protocol 2.0 as the driver uses it: the control table,
the units (and an axis's conversions to them), the Hardware Error Status bits, and the
rules of a Dynamixel head's configuration.

Addresses and units of the XM430 control table (e-Manual); the driver's use of them is
described in :mod:`app.heads.dynamixel`.
"""

from __future__ import annotations

import math
from typing import Any

from .config import AxisConfig, ConfigError, ProtocolRules

__all__ = ["BAUDS", "DynamixelRules", "HW_ERROR_BITS", "hw_flags"]

ADDR_DRIVE_MODE = 10
DRIVE_MODE_TIME_BASED = 0x04  # bit 2: Profile Velocity read as a time (ms), not a speed
ADDR_OPERATING_MODE = 11
ADDR_VELOCITY_LIMIT = 44
ADDR_TORQUE_ENABLE = 64
ADDR_HW_ERROR = 70
ADDR_BUS_WATCHDOG = 98
ADDR_GOAL_VELOCITY = 104
ADDR_PROFILE_ACCEL = 108
ADDR_PROFILE_VELOCITY = 112
ADDR_GOAL_POSITION = 116
ADDR_MOVING = 122
ADDR_PRESENT_VELOCITY = 128
ADDR_PRESENT_POSITION = 132
READ_START, READ_LEN = ADDR_BUS_WATCHDOG, ADDR_PRESENT_POSITION + 4 - ADDR_BUS_WATCHDOG

MODE_VELOCITY, MODE_EXT_POSITION = 1, 4

RPM_PER_LSB = 0.229
ACCEL_RPM2_PER_LSB = 214.577
MOTOR_TICKS_PER_REV = 4096
EXT_POSITION_RANGE = 1_048_575  # +-256 turns

HW_ERROR_BITS = {
    0: "input voltage",
    2: "overheating",
    3: "motor encoder",
    4: "electrical shock",
    5: "overload",
}
"""Hardware Error Status bits of the X series."""


BAUDS = (
    9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600, 1000000,
    1152000, 2000000, 2500000, 3000000, 3500000, 4000000,
)  # fmt: skip
"""Rates dynamixel-sdk's PortHandler accepts."""
MAX_ID = 252


class DynamixelRules(ProtocolRules):
    """A Dynamixel head's configuration: the SDK's baud rates, integer servo ids, an encoder
    scale on every motor axis; three motors or two and a digital non-dominant vergence."""

    bauds = BAUDS

    def axis_id(self, where: str, ident: Any) -> int:
        if isinstance(ident, bool) or not isinstance(ident, int) or not 0 <= ident <= MAX_ID:
            raise ConfigError(
                f"{where}: must be an integer Dynamixel ID in [0, {MAX_ID}]; got {ident!r}"
            )
        return ident

    def scale(self, where: str, counts_per_deg: float | None) -> float:
        if counts_per_deg is None:
            raise ConfigError(
                f"{where}.ticks_per_rev: an encoder scale is required (or counts_per_deg)"
            )
        return counts_per_deg


def _signed32(v: int) -> int:
    v &= 0xFFFFFFFF
    return v - (1 << 32) if v & 0x80000000 else v


def _u32(v: int) -> list[int]:
    v &= 0xFFFFFFFF
    return [v & 0xFF, (v >> 8) & 0xFF, (v >> 16) & 0xFF, (v >> 24) & 0xFF]


def hw_flags(value: int) -> list[str]:
    """Names of the set bits of a Hardware Error Status."""
    return [name for bit, name in HW_ERROR_BITS.items() if value & (1 << bit)]


# --- units of an axis (its encoder scale gives the gear ratio) ---------------------------
def gear(ax: AxisConfig) -> float:
    """Motor turns per output turn."""
    assert ax.counts_per_deg is not None
    return ax.counts_per_deg * 360.0 / MOTOR_TICKS_PER_REV


def counts_per_deg(ax: AxisConfig) -> float:
    """Encoder counts per degree of the axis."""
    assert ax.counts_per_deg is not None
    return ax.counts_per_deg


def vel_lsb(ax: AxisConfig, rad_s: float) -> float:
    """Goal/Present Velocity units (signed, not rounded) of an output speed (rad/s)."""
    rpm = math.degrees(rad_s) / 6.0 * gear(ax)
    return ax.direction * rpm / RPM_PER_LSB


def vel_rad(ax: AxisConfig, lsb: int) -> float:
    """Output speed (rad/s) of a Present Velocity."""
    return math.radians(ax.direction * lsb * RPM_PER_LSB * 6.0 / gear(ax))


def speed_limit_lsb(ax: AxisConfig) -> int:
    """Velocity Limit / Profile Velocity of the axis's speed limit."""
    return max(1, math.floor(abs(vel_lsb(ax, ax.limits.max_speed))))


def accel_lsb(ax: AxisConfig) -> int:
    """Profile Acceleration of the axis's acceleration limit."""
    rpm2 = math.degrees(ax.limits.max_accel) * 10.0 * gear(ax)  # deg/s^2 -> rev/min^2
    return max(1, math.floor(rpm2 / ACCEL_RPM2_PER_LSB))


def goal_ticks(ax: AxisConfig, angle: float) -> int:
    """Ticks of an angle brought inside the soft limits (never outside, after rounding)."""
    lo, hi = sorted((ax.to_counts(ax.limits.min), ax.to_counts(ax.limits.max)))
    t = round(ax.to_counts(ax.limits.clamp(angle)))
    t = min(max(t, math.ceil(lo - 1e-9)), math.floor(hi + 1e-9))
    return min(max(t, -EXT_POSITION_RANGE), EXT_POSITION_RANGE)
