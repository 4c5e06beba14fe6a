"""Motion that fails safe: no link fault carries an axis past a soft limit, and the engine
never waits on a faulty bus.

Against the pty Dynamixel X-series emulator (:mod:`app.heads.emulators`), which keeps a
goal velocity after the link dies, ignores its position limits in velocity mode and runs
its Bus Watchdog, the head pursues towards its limits at full speed while the link is
unplugged, slow (50 ms replies), garbled or lossy (30 %). The emulator's physics is sampled
at every 1 ms substep (:meth:`~app.heads.emulators.DynamixelBusEmulator.excursion`).
"""

from __future__ import annotations

import json
import math
import threading
import time
from dataclasses import dataclass

import dynamixel_sdk as sdk
import pytest

from app.heads import HeadConfig, SafeHead
from app.heads.dynamixel import DynamixelHead
from app.heads.emulators import DynamixelBusEmulator, PtuEmulator
from app.heads.ptu import PtuHead
from tests.test_heads import TPD, dxl_dict, ptu_dict, wait_until
from tracker.types import HeadCommand

FRAME_S = 0.04  # one frame at 25 fps
OVERSHOOT_DEG = 0.5


@dataclass(frozen=True)
class Run:
    """What one pursuit under a fault showed."""

    overshoot_deg: float  # worst excursion past a soft limit over all axes (< 0: short of it)
    closest_deg: float  # how near the axes came to their limits (pursuit did happen)
    command_wait_ms: float  # longest command() call
    read_wait_ms: float  # longest read() call
    machine_wait_ms: float  # longest wake-up from a bare wait of the same length, meanwhile
    calls: int
    retries: int  # the fault was felt: retried operations...
    faults: int  # ...and faults entered


def overshoot_deg(emu: DynamixelBusEmulator, cfg: HeadConfig) -> tuple[float, float]:
    """Worst excursion past a soft limit (deg) and the smallest distance left to one, from
    the emulator's physics since its last ``reset_excursion``."""
    worst, closest = -math.inf, math.inf
    for ax in cfg.axes():
        lo_t, hi_t = emu.excursion(int(ax.id))
        angles = (ax.to_angle(lo_t), ax.to_angle(hi_t))
        past_max = math.degrees(max(angles) - ax.limits.max)
        past_min = math.degrees(ax.limits.min - min(angles))
        worst = max(worst, past_max, past_min)
        closest = min(closest, -max(past_max, past_min))
    return worst, closest


class WakeProbe(threading.Thread):
    """How late this machine wakes a thread from a bare ``Event.wait(wait_s)``, at the same
    time as the test: a loaded machine's scheduling delay is not the bus's doing."""

    def __init__(self, wait_s: float) -> None:
        super().__init__(daemon=True)
        self.wait_s, self.worst, self._halt = wait_s, 0.0, threading.Event()

    def run(self) -> None:
        idle = threading.Event()
        while not self._halt.is_set():
            t = time.perf_counter()
            idle.wait(self.wait_s)
            self.worst = max(self.worst, time.perf_counter() - t)
            time.sleep(0.002)

    def stop(self) -> float:
        self._halt.set()
        self.join()
        return self.worst


def pursue(safe: SafeHead, seconds: float, waits: dict[str, list[float]]) -> None:
    """The engine's loop at 25 fps: read, then a full-speed velocity towards the limits."""
    lim = safe.limits
    cmd = HeadCommand(
        "velocity", lim.tilt.max_speed, -lim.verg_dom.max_speed, lim.verg_nondom.max_speed
    )
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        start = time.perf_counter()
        safe.read()
        mid = time.perf_counter()
        safe.command(cmd)
        done = time.perf_counter()
        waits["read"].append(mid - start)
        waits["command"].append(done - mid)
        time.sleep(max(0.0, FRAME_S - (done - start)))


def _apply(emu: DynamixelBusEmulator | PtuEmulator, fault: str) -> None:
    f = emu.faults
    if fault == "unplug":
        emu.unplug()
    elif fault == "delay_50ms":
        f.delay_s = 0.05
    elif fault == "garble_30":
        f.garble_p = 0.3
    elif fault == "drop_30":
        f.drop_p = f.drop_request_p = 0.3
    elif fault == "garble_drop_30":
        f.garble_p = f.drop_p = f.drop_request_p = 0.3


def _heal(emu: DynamixelBusEmulator | PtuEmulator) -> None:
    emu.faults.clear()
    emu.replug()


@pytest.mark.parametrize(
    "fault", ["unplug", "delay_50ms", "garble_30", "drop_30", "garble_drop_30"]
)
def test_pursuit_towards_the_limits_under_link_faults(fault, capsys):
    emu = DynamixelBusEmulator()
    emu.seed(15)
    cfg = HeadConfig.from_dict(dxl_dict(emu.path))
    safe = SafeHead(DynamixelHead(cfg), cfg.limits, watchdog_s=cfg.watchdog_s)
    waits: dict[str, list[float]] = {"read": [], "command": []}
    probe = WakeProbe(safe.wait_s)
    probe.start()
    try:
        pursue(safe, 0.12, waits)  # up to full speed, 15-30 deg from the limits
        _apply(emu, fault)
        pursue(safe, 1.0, waits)
        if fault == "unplug":  # unreachable, the servos stopped themselves
            assert all(emu.servos[i].get(98) == -1 for i in (1, 2, 3))
        _heal(emu)
        assert wait_until(lambda: safe.status()["state"] != "fault", 3.0), safe.status()
        pursue(safe, 0.8, waits)  # recovered, the pursuit goes on into the limits
        safe.stop()
        time.sleep(0.1)
        worst, closest = overshoot_deg(emu, cfg)
        counters = safe.status()["counters"]
        machine = probe.stop()
        run = Run(
            worst,
            closest,
            max(waits["command"]) * 1e3,
            max(waits["read"]) * 1e3,
            machine * 1e3,
            len(waits["command"]),
            counters["retries"],
            counters["faults"],
        )
    finally:
        probe.stop()
        safe.close()
        emu.close()
    with capsys.disabled():
        print(f"\nfail-safe under {fault}:", json.dumps(run.__dict__))
    assert run.overshoot_deg <= OVERSHOOT_DEG, run
    assert run.closest_deg <= 2.0, run  # the pursuit did reach its limits
    assert run.retries + run.faults > 0, run  # and the link did fail under it
    if fault == "unplug":
        assert run.faults >= 1, run
    # one frame; on a machine so loaded that it wakes a thread from a bare wait later than
    # half a frame, twice that delay (a call may meet it twice: the hand-over and the wait)
    bound_ms = max(FRAME_S, 2.0 * machine) * 1e3
    assert run.command_wait_ms < bound_ms, run
    assert run.read_wait_ms < bound_ms, run


def test_a_velocity_command_kept_after_the_link_dies_stops_at_the_limit():
    """Without the safety layer's speed rules: the driver alone sends 120 deg/s towards a
    limit 20 deg away, and the link dies at once. The servo keeps its last goal, which is a
    position inside the soft limits: it stops there."""
    emu = DynamixelBusEmulator()
    cfg = HeadConfig.from_dict(dxl_dict(emu.path))
    drv = DynamixelHead(cfg)
    try:
        emu.set_position(1, round(2048 + 10 * TPD))  # tilt at 10 deg, limit 30
        drv.read()
        emu.reset_excursion()
        drv.command(HeadCommand("velocity", 1e308, -1e308, 1e308))  # clamped, no overflow
        emu.settle()
        emu.unplug()
        time.sleep(0.6)
        worst, _ = overshoot_deg(emu, cfg)
        assert worst <= 0.0, worst  # not a tick past any limit
        assert all(emu.velocity_lsb(i) == 0 for i in (1, 2, 3))
    finally:
        drv.close()
        emu.close()


def test_emulated_velocity_mode_ignores_the_limits_until_the_bus_watchdog():
    """The emulator's X-series semantics the drivers are tested against: in velocity mode a
    servo passes its Position Limits and keeps its goal velocity when the link dies; only
    its Bus Watchdog stops it, one watchdog period after the last packet."""
    emu = DynamixelBusEmulator(ids=(1,))
    port, ph = sdk.PortHandler(emu.path), sdk.PacketHandler(2.0)
    try:
        assert port.openPort() and port.setBaudRate(1000000)
        for addr, size, value in [
            (11, 1, 1),  # velocity mode
            (48, 4, 2100),  # Max Position Limit: 4.6 deg above the start
            (64, 1, 1),  # torque on
            (98, 1, 10),  # Bus Watchdog 200 ms
            (104, 4, 200),  # 45.8 rpm = 275 deg/s
        ]:
            write = ph.write1ByteTxRx if size == 1 else ph.write4ByteTxRx
            assert write(port, 1, addr, value) == (sdk.COMM_SUCCESS, 0)
        t_last = time.monotonic()
        emu.unplug()
        assert wait_until(lambda: emu.servos[1].get(98) == -1, 1.0)
        tripped_after = time.monotonic() - t_last
        _, x_max = emu.excursion(1)
        run_deg = (x_max - 2048) / TPD
        # 10 x 20 ms after the last packet (received a little before t_last), then the poll
        assert 0.18 <= tripped_after < 0.6, tripped_after
        assert run_deg > 40.0, run_deg  # 200 ms at 275 deg/s, far past the 4.6 deg limit
        time.sleep(0.1)
        assert emu.velocity_lsb(1) == 0  # stopped by its watchdog
    finally:
        port.closePort()
        emu.close()


def test_dxl_command_does_not_overflow_on_huge_values():
    emu = DynamixelBusEmulator()
    cfg = HeadConfig.from_dict(dxl_dict(emu.path))
    drv = DynamixelHead(cfg)
    try:
        for kind in ("velocity", "position"):
            drv.command(HeadCommand(kind, 1e308, -1e308, 1e308))
        goals = drv.last_goals
        lim = drv._speed_limit_lsb(cfg.tilt)
        assert goals["profile velocity 1"] == lim  # position: the ballistic speed
        for ax in cfg.axes():
            lo, hi = sorted((ax.to_counts(ax.limits.min), ax.to_counts(ax.limits.max)))
            assert lo - 1e-9 <= goals[f"goal position {ax.id}"] <= hi + 1e-9
    finally:
        drv.close()
        emu.close()


def ptu_overshoot_deg(emu: PtuEmulator, drv: PtuHead) -> tuple[float, float]:
    """As :func:`overshoot_deg`, for the PTU's two motors (the digital axis cannot pass its
    limits: it is clamped in software)."""
    worst, closest = -math.inf, math.inf
    for _, ax, u in drv.motors:
        lo_p, hi_p = emu.excursion(u)
        angles = (ax.to_angle(lo_p, drv.cpd[u]), ax.to_angle(hi_p, drv.cpd[u]))
        past_max = math.degrees(max(angles) - ax.limits.max)
        past_min = math.degrees(ax.limits.min - min(angles))
        worst = max(worst, past_max, past_min)
        closest = min(closest, -max(past_max, past_min))
    return worst, closest


@pytest.mark.parametrize("fault", ["unplug", "delay_50ms", "garble_30", "drop_30"])
def test_ptu_pursuit_towards_the_limits_under_link_faults(fault, capsys):
    """The same for the FLIR PTU: its velocities are speed moves to positions inside the
    soft limits and the unit's own, so a unit cut off mid-pursuit stops inside them (in
    its pure velocity mode it would run on to its hardware limits, 5.7 deg past the soft
    tilt limit and 30 deg past the soft pan limit of this configuration)."""
    emu = PtuEmulator()
    emu.seed(15)
    cfg = HeadConfig.from_dict(ptu_dict(emu.path))
    drv = PtuHead(cfg)
    safe = SafeHead(drv, cfg.limits, watchdog_s=cfg.watchdog_s)
    waits: dict[str, list[float]] = {"read": [], "command": []}
    probe = WakeProbe(safe.wait_s)
    probe.start()
    try:
        emu.reset_excursion()
        pursue(safe, 0.12, waits)
        _apply(emu, fault)
        pursue(safe, 1.0, waits)
        _heal(emu)
        assert wait_until(lambda: safe.status()["state"] != "fault", 3.0), safe.status()
        pursue(safe, 1.0, waits)
        safe.stop()
        time.sleep(0.1)
        worst, closest = ptu_overshoot_deg(emu, drv)
        counters = safe.status()["counters"]
        machine = probe.stop()
        run = Run(
            worst,
            closest,
            max(waits["command"]) * 1e3,
            max(waits["read"]) * 1e3,
            machine * 1e3,
            len(waits["command"]),
            counters["retries"],
            counters["faults"],
        )
        nondom = safe.read().verg_nondom
    finally:
        probe.stop()
        safe.close()
        emu.close()
    with capsys.disabled():
        print(f"\nPTU fail-safe under {fault}:", json.dumps(run.__dict__))
    assert run.overshoot_deg <= OVERSHOOT_DEG, run
    assert run.closest_deg <= 2.0, run
    if fault != "delay_50ms":  # 50 ms is within the PTU's 100 ms reply timeout: slow, no fault
        assert run.retries + run.faults > 0, run
    assert cfg.limits.verg_nondom.min <= nondom <= cfg.limits.verg_nondom.max
    bound_ms = max(FRAME_S, 2.0 * machine) * 1e3
    assert run.command_wait_ms < bound_ms, run
    assert run.read_wait_ms < bound_ms, run


def test_dxl_bus_watchdog_is_armed_at_100_ms_and_rearmed_after_a_trip():
    """The servos stop 100 ms after the last packet; the driver sees the trip (-1 in its
    sync read) and clears and re-arms the watchdog before its next goal, which a tripped
    servo would refuse."""
    emu = DynamixelBusEmulator()
    cfg = HeadConfig.from_dict(dxl_dict(emu.path))
    drv = DynamixelHead(cfg)
    try:
        assert [emu.read_field(i, 98) for i in (1, 2, 3)] == [5, 5, 5]  # 5 x 20 ms
        drv.command(HeadCommand("velocity", 0.5, 0.0, 0.0))
        time.sleep(0.3)  # silence: tripped, the servo holds where it stopped
        assert all(emu.servos[i].watchdog_trips == 1 for i in (1, 2, 3))
        stopped_at = emu.position(1)
        assert emu.velocity_lsb(1) == 0
        drv.read()
        drv.command(HeadCommand("velocity", 0.5, 0.0, 0.0))
        assert wait_until(lambda: emu.position(1) > stopped_at + 5, 0.5)
        assert [emu.read_field(i, 98) for i in (1, 2, 3)] == [5, 5, 5]
        assert drv.status()["bus_watchdog_rearms"] == 1
    finally:
        drv.close()
        emu.close()


def test_dxl_clears_a_time_based_profile_and_keeps_the_other_drive_mode_bits():
    """With Drive Mode bit 2 set, Profile Velocity is a time, not a speed: a velocity
    would not become the speed move the driver means. The driver clears that bit only."""
    emu = DynamixelBusEmulator()
    for s in emu.servos.values():
        s._set(10, 0x05)  # reverse mode + time-based profile, set up elsewhere
    cfg = HeadConfig.from_dict(dxl_dict(emu.path))
    drv = DynamixelHead(cfg)
    try:
        assert [emu.read_field(i, 10) for i in (1, 2, 3)] == [0x01, 0x01, 0x01]
    finally:
        drv.close()
        emu.close()
