"""Hardware heads: configs, SafeHead rules, the Dynamixel and PTU drivers against emulators.

The drivers run for real (dynamixel-sdk, pyserial) on pseudo-terminals served by
:mod:`app.heads.emulators`; times are wall-clock, so tolerances allow a loaded machine.
"""

from __future__ import annotations

import copy
import json
import math
import statistics
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from app.heads import (
    ConfigError,
    Head,
    HeadConfig,
    SafeHead,
    SimHeadAdapter,
    load_config,
    max_speed_toward_limit,
)
from app.heads.base import HeadFault
from app.heads.dynamixel import DynamixelHead
from app.heads.emulators import DynamixelBusEmulator, PtuEmulator, crc16_dxl
from app.heads.ptu import PtuHead
from tracker import Params
from tracker.engine import Tracker
from tracker.sim import Simulator
from tracker.types import HeadCommand

ROOT = Path(__file__).resolve().parents[1]
WATCHDOG = 0.2
TPD = 4096 / 360.0  # ticks per degree


def _axis(ident, lo, hi, direction=1, **kw):
    d = {
        "id": ident,
        "ticks_per_rev": 4096,
        "zero_offset": 2048,
        "direction": direction,
        "min_deg": lo,
        "max_deg": hi,
        "max_speed_deg_s": 120,
        "max_accel_deg_s2": 3000,
    }
    d.update(kw)
    return d


def dxl_dict(port: str) -> dict:
    return {
        "protocol": "dynamixel",
        "port": port,
        "baud": 1000000,
        "watchdog_s": WATCHDOG,
        "axes": {
            "tilt": _axis(1, -30, 30),
            "verg_dom": _axis(2, -45, 45),
            "verg_nondom": _axis(3, -45, 45, direction=-1),
        },
    }


def ptu_dict(port: str) -> dict:
    d = json.loads((ROOT / "heads" / "ptu-example.json").read_text())
    d["port"] = port
    d["watchdog_s"] = WATCHDOG
    return d


def wait_until(pred, timeout: float = 2.0, period: float = 0.005) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(period)
    return bool(pred())


def commanded(emu: DynamixelBusEmulator, ident: int) -> int:
    """The signed speed (Profile Velocity LSB) a servo is told to move at: towards its Goal
    Position, 0 once it is there (the driver turns velocities into position goals)."""
    assert emu.settle(timeout=10.0), "the emulated bus did not serve its bytes in 10 s"
    with emu._lock:
        s = emu.servos[ident]
        e = s.get(116) - s.x
        return 0 if abs(e) <= 1.0 else (s.get(112) if e > 0 else -s.get(112))


def at_rest(emu: DynamixelBusEmulator, ids=(1, 2, 3)) -> bool:
    """Every servo still and at its goal."""
    return all(emu.velocity_lsb(i) == 0 and commanded(emu, i) == 0 for i in ids)


def settled(safe: SafeHead) -> bool:
    """One frame of a ballistic wait: hold (keeps the watchdog fed), then read."""
    safe.command(HeadCommand("hold"))
    return not safe.read().ballistic


def engine_loop(safe: SafeHead, seconds: float, cmd: HeadCommand | None = None) -> int:
    """What the runner does each frame: read, then command. Counts the iterations."""
    n = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        safe.read()
        safe.command(cmd or HeadCommand("velocity", 0.2, 0.0, 0.0))
        n += 1
        time.sleep(0.02)
    return n


@pytest.fixture
def dxl():
    emu = DynamixelBusEmulator()
    cfg = HeadConfig.from_dict(dxl_dict(emu.path))
    drv = DynamixelHead(cfg)
    safe = SafeHead(drv, cfg.limits, watchdog_s=cfg.watchdog_s, register_atexit=False, wait_s=1)
    yield emu, safe, cfg
    safe.close()
    emu.close()


@pytest.fixture
def ptu():
    emu = PtuEmulator()
    cfg = HeadConfig.from_dict(ptu_dict(emu.path))
    drv = PtuHead(cfg)
    safe = SafeHead(drv, cfg.limits, watchdog_s=cfg.watchdog_s, register_atexit=False, wait_s=1)
    yield emu, safe, cfg
    safe.close()
    emu.close()


# --- configuration ----------------------------------------------------------------------------
def test_example_configs_load():
    d = load_config(ROOT / "heads" / "dynamixel-example.json")
    assert d.protocol == "dynamixel" and [a.id for a in d.axes()] == [1, 2, 3]
    assert d.tilt.counts_per_deg == pytest.approx(4096 / 360)
    assert d.limits.tilt.max == pytest.approx(math.radians(30))
    p = load_config(ROOT / "heads" / "ptu-example.json")
    assert p.verg_nondom.digital and p.verg_dom.id == "pan" and p.tilt.id == "tilt"
    assert p.tilt.counts_per_deg == pytest.approx(3600 / 46.2857)


@pytest.mark.parametrize(
    ("path", "value", "expect"),
    [
        (("protocol",), "can", "protocol: must be 'dynamixel' or 'ptu'"),
        (("baud",), 12345, "baud: must be one of"),
        (("watchdog_s",), 0.0, "watchdog_s: must be in [0.02, 5.0]"),
        (("axes", "tilt", "id"), 300, "axes.tilt.id: must be an integer Dynamixel ID in [0, 252]"),
        (("axes", "tilt", "max_deg"), 120, "axes.tilt.max_deg: must be in [-90.0, 90.0]"),
        (
            ("axes", "verg_dom", "max_speed_deg_s"),
            -1,
            "axes.verg_dom.max_speed_deg_s: must be in (0.0, 1000.0]",
        ),
        (
            ("axes", "verg_dom", "max_accel_deg_s2"),
            float("nan"),
            "axes.verg_dom.max_accel_deg_s2: must be a number",
        ),
        (("axes", "verg_nondom", "direction"), 0, "axes.verg_nondom.direction: must be 1 or -1"),
        (("axes", "verg_nondom", "min_deg"), 50, "axes.verg_nondom.max_deg: must be above min_deg"),
        (("axes", "tilt", "speed"), 1, "axes.tilt.speed: unknown field"),
        (
            ("axes", "tilt", "ticks_per_rev"),
            0,
            "axes.tilt.ticks_per_rev: must be an integer in [1,",
        ),
        (("axes", "verg_dom", "id"), 1, "axes.*.id: ids must be distinct"),
    ],
)
def test_config_errors_name_the_field_and_range(path, value, expect):
    d = dxl_dict("/dev/null")
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    with pytest.raises(ConfigError) as e:
        HeadConfig.from_dict(d)
    assert expect in str(e.value)


def test_ptu_config_requires_digital_nondominant(tmp_path):
    d = ptu_dict("/dev/null")
    d["axes"]["verg_nondom"] = _axis("pan", -5, 5)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(d))
    with pytest.raises(ConfigError, match="bad.json: axes"):
        load_config(f)


# --- emulator sanity --------------------------------------------------------------------------
def test_crc16_matches_sdk():
    import dynamixel_sdk as sdk

    data = bytes([0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00])
    ph = sdk.PacketHandler(2.0)
    assert crc16_dxl(data) == ph.updateCRC(0, list(data), len(data)) == 0x151D  # bytes 1D 15


# --- Dynamixel: reads, ballistic, velocity ----------------------------------------------------
def test_dxl_read_gives_the_right_state(dxl):
    emu, safe, cfg = dxl
    emu.set_position(1, 2048 + 341)  # +30 ticks... 341 ticks = 29.97 deg
    emu.set_position(2, 2048 - 100)
    emu.set_position(3, 2048 + 200)  # direction -1
    s = safe.read()
    assert s.tilt == pytest.approx(math.radians(341 / TPD), abs=1e-9)
    assert s.verg_dom == pytest.approx(math.radians(-100 / TPD), abs=1e-9)
    assert s.verg_nondom == pytest.approx(math.radians(-200 / TPD), abs=1e-9)
    assert (s.tilt_vel, s.verg_dom_vel, s.verg_nondom_vel) == (0.0, 0.0, 0.0)
    assert not s.ballistic


def test_dxl_ballistic_reaches_target_within_one_count(dxl):
    emu, safe, _ = dxl
    inc = (math.radians(12.0), math.radians(-20.0), math.radians(7.5))
    safe.command(HeadCommand("position", *inc))
    assert safe.read().ballistic
    assert wait_until(lambda: settled(safe), 2.0)
    expected = [2048 + 12.0 * TPD, 2048 - 20.0 * TPD, 2048 - 7.5 * TPD]
    for i, exp in zip((1, 2, 3), expected, strict=True):
        assert abs(emu.position(i) - exp) <= 1.0
    s = safe.read()
    for got, want in zip((s.tilt, s.verg_dom, s.verg_nondom), inc, strict=True):
        assert abs(math.degrees(got - want)) * TPD <= 1.0


def test_dxl_velocity_gives_the_commanded_rate(dxl):
    emu, safe, _ = dxl
    vel = (0.5, -0.3, 0.2)  # rad/s
    safe.command(HeadCommand("velocity", *vel))
    engine_loop(safe, 0.1, HeadCommand("hold"))  # ramp done (3000 deg/s^2)
    p0, t0 = [emu.position(i) for i in (1, 2, 3)], time.monotonic()
    for _ in range(20):
        time.sleep(0.02)
        safe.command(HeadCommand("hold"))
    p1, t1 = [emu.position(i) for i in (1, 2, 3)], time.monotonic()
    signs = (1, 1, -1)
    lsb = 0.229 * 2 * math.pi / 60  # rad/s of one Goal Velocity unit
    for a, b, v, sg in zip(p0, p1, vel, signs, strict=True):
        rate = math.radians((b - a) / TPD / (t1 - t0)) * sg
        assert rate == pytest.approx(round(v / lsb) * lsb, rel=0.03)  # v to the servo's LSB
    s = safe.read()
    assert s.tilt_vel == pytest.approx(0.5, abs=lsb / 2)
    assert s.verg_dom_vel == pytest.approx(-0.3, abs=lsb / 2)
    assert s.verg_nondom_vel == pytest.approx(0.2, abs=lsb / 2)


def test_dxl_closed_loop_with_the_tracker():
    """Tracker -> SafeHead -> DynamixelHead -> emulated servos -> encoders -> images.

    The simulator is only the image source: each frame is rendered at the angles the
    emulated encoders report, and those readings are the tracker's head state.
    """
    emu = DynamixelBusEmulator()
    cfg = HeadConfig.from_dict(dxl_dict(emu.path))
    sim = Simulator("A", fps=25, duration=4.0)
    tracker = Tracker(Params.preset("25fps"))
    tracker.step(*(lambda f: (f.dominant, f.nondominant))(sim.render(0, 0.0)), t=0.0)  # JIT
    tracker.reset()
    log = []
    with SafeHead(DynamixelHead(cfg), cfg.limits, watchdog_s=WATCHDOG) as safe:
        t_start = time.monotonic()
        for k in range(sim.n_frames):
            t = k / sim.fps
            time.sleep(max(0.0, t_start + t - time.monotonic()))
            head = safe.read()  # the emulated encoders are the head state
            sim.head.reset(head.tilt, head.verg_dom, head.verg_nondom)
            frame = sim.render(k, t)  # the world seen from there
            res = tracker.step(frame.dominant, frame.nondominant, head=head, t=t)
            safe.command(res.command)
            safe.flush()
            goals = {i: commanded(emu, i) for i in (1, 2, 3)}
            log.append((res, head, safe.last_sent, goals))
        status = safe.status()
    emu.close()
    assert status["counters"]["faults"] == 0
    kinds = [r.command.kind for r, *_ in log]
    assert "position" in kinds and "velocity" in kinds
    # frames taken while the emulated Moving flag is up are not processed (ballistic)
    assert any(h.ballistic for _, h, *_ in log)
    assert all(not r.processed for r, h, *_ in log if h.ballistic)
    # every velocity the tracker commanded reached the servos as the clamped speed towards a
    # position goal ahead, to 1 LSB (a speed under half an LSB is a hold at 1 LSB)
    lsb = 0.229 * 2 * math.pi / 60
    for r, _, sent, goals in log:
        if r.command.kind == "velocity":
            for i, v, sg in zip(
                (1, 2, 3), (sent.tilt, sent.verg_dom, sent.verg_nondom), (1, 1, -1), strict=True
            ):
                if abs(v) >= lsb:
                    assert abs(goals[i] * lsb * sg - v) <= lsb / 2 + 1e-9, (goals[i], v)
    # and the loop tracks: the target sits in the 30 x 30 test window most of the last 2 s
    late = [r for r, *_ in log[-50:] if r.tracked is not None]
    inside = [
        r
        for r in late
        if abs(r.tracked.centroid[0] - 80) <= 15 and abs(r.tracked.centroid[1] - 60) <= 15
    ]
    assert len(late) >= 25 and len(inside) >= 0.8 * len(late), (len(late), len(inside))


# --- hypothesis: no goal outside the soft limits -----------------------------------------------
wild = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, 1e9, -1e9, 3.0, -3.0, 0.5, -0.5, 1e-6]),
    st.floats(-2.0, 2.0),
)
commands = st.lists(
    st.tuples(
        st.sampled_from(["hold", "position", "velocity", "stop", "velocity", "position"]),
        wild,
        wild,
        wild,
        st.floats(0.0, 0.05),
    ),
    min_size=1,
    max_size=10,
)


def _tick_bounds(ax):
    a, b = ax.to_counts(ax.limits.min), ax.to_counts(ax.limits.max)
    return min(a, b), max(a, b)


def test_property_dxl_never_sends_a_goal_outside_the_soft_limits():
    emu = DynamixelBusEmulator()
    cfg = HeadConfig.from_dict(dxl_dict(emu.path))
    drv = DynamixelHead(cfg)
    safe = SafeHead(drv, cfg.limits, watchdog_s=WATCHDOG, register_atexit=False, wait_s=1)
    axes = {int(ax.id): ax for ax in cfg.axes()}

    @settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
    @given(commands, st.booleans())
    def run(seq, near_limit):
        safe.stop()
        start = {1: 2048 + 29.5 * TPD, 2: 2048 - 44 * TPD, 3: 2048} if near_limit else {}
        for i in (1, 2, 3):
            emu.set_position(i, round(start.get(i, 2048)))
        for kind, a, b, c, pause in seq:
            safe.command(HeadCommand(kind, a, b, c))  # never raises
            safe.read()
            time.sleep(pause)
        time.sleep(0.02)
        for _, ident, field, value in emu.goal_log:
            ax = axes[ident]
            if field == "goal_position":
                lo, hi = _tick_bounds(ax)
                assert lo - 1e-9 <= value <= hi + 1e-9, (ident, value, lo, hi)
            else:
                assert abs(value) <= drv._speed_limit_lsb(ax), (ident, value)
        for ident, ax in axes.items():  # and the servo itself never went past a limit
            lo, hi = _tick_bounds(ax)
            xmin, xmax = emu.excursion(ident)
            assert xmin >= min(lo, start.get(ident, 2048)) - 0.5 * TPD
            assert xmax <= max(hi, start.get(ident, 2048)) + 0.5 * TPD
        emu.goal_log.clear()
        assert emu.limit_violations == 0

    try:
        run()
        assert safe.status()["counters"]["faults"] == 0, safe.status()["last_error"]
    finally:
        safe.close()
        emu.close()


link_faults = st.sampled_from(
    ["none", "none", "none", "unplug", "unplug", "replug", "delay", "garble", "drop", "heal"]
)
pursuit = st.one_of(wild, st.sampled_from([3.0, -3.0]))  # full speed towards a limit
faulty_commands = st.lists(
    st.tuples(
        st.sampled_from(["hold", "position", "velocity", "stop", "velocity", "velocity"]),
        pursuit,
        pursuit,
        pursuit,
        st.floats(0.0, 0.06),
        link_faults,
    ),
    min_size=1,
    max_size=8,
)


def _link_fault(emu: DynamixelBusEmulator | PtuEmulator, fault: str) -> None:
    """One step of a link-fault sequence: a fault begins, or the link heals."""
    f = emu.faults
    if fault == "unplug":
        emu.unplug()
    elif fault == "replug":
        emu.replug()
    elif fault == "delay":
        f.delay_s = 0.05
    elif fault == "garble":
        f.garble_p = 0.3
    elif fault == "drop":
        f.drop_p = f.drop_request_p = 0.3
    elif fault == "heal":
        f.clear()
        emu.replug()


def test_property_dxl_axes_stay_within_the_soft_limits_under_link_faults():
    """Any command sequence plus any link-fault sequence (unplug, replug, 50 ms delay, 30 %
    garble or drop, heal), from any start inside the limits: on the emulator's physics,
    sampled every 1 ms, no axis goes more than 0.5 deg past a soft limit, during the
    sequence or after it while the servos play out what they were last told."""
    fraction = st.floats(-0.98, 0.98)

    @settings(max_examples=20, deadline=None, suppress_health_check=list(HealthCheck))
    @given(faulty_commands, fraction, fraction, fraction, st.integers(0, 2**16))
    @example(
        [("velocity", 3.0, -3.0, 3.0, 0.05, "unplug"), ("hold", 0, 0, 0, 0, "none")], 0, 0, 0, 1
    )
    def run(seq, f1, f2, f3, seed):
        emu = DynamixelBusEmulator()
        emu.seed(seed)
        cfg = HeadConfig.from_dict(dxl_dict(emu.path))
        for ax, frac in zip(cfg.axes(), (f1, f2, f3), strict=True):
            mid, half = (ax.limits.max + ax.limits.min) / 2, (ax.limits.max - ax.limits.min) / 2
            emu.set_position(int(ax.id), round(ax.to_counts(mid + frac * half)))
        safe = SafeHead(DynamixelHead(cfg), cfg.limits, watchdog_s=WATCHDOG, register_atexit=False)
        try:
            emu.reset_excursion()
            for kind, a, b, c, pause, fault in seq:
                safe.read()
                safe.command(HeadCommand(kind, a, b, c))  # never raises
                time.sleep(pause)
                _link_fault(emu, fault)  # strikes while the command is under way
            time.sleep(0.6)  # the last goals play out (and any bus watchdog trips)
            for ax in cfg.axes():
                lo, hi = _tick_bounds(ax)
                xmin, xmax = emu.excursion(int(ax.id))
                assert xmin >= lo - 0.5 * TPD and xmax <= hi + 0.5 * TPD, (ax.name, xmin, xmax)
        finally:
            safe.close()
            emu.close()

    run()


def test_property_ptu_axes_stay_within_the_soft_limits_under_link_faults():
    """The same for the PTU: any command sequence plus any link-fault sequence, from any
    start inside the limits; on the emulator's physics no motor goes more than 0.5 deg past
    a soft limit, and the digital axis stays inside its own."""
    fraction = st.floats(-0.98, 0.98)

    @settings(max_examples=10, deadline=None, suppress_health_check=list(HealthCheck))
    @given(faulty_commands, fraction, fraction, st.integers(0, 2**16))
    @example([("velocity", 3.0, -3.0, 3.0, 0.05, "unplug"), ("hold", 0, 0, 0, 0, "none")], 0, 0, 1)
    def run(seq, f_tilt, f_pan, seed):
        emu = PtuEmulator()
        emu.seed(seed)
        cfg = HeadConfig.from_dict(ptu_dict(emu.path))
        cpd = 3600 / 46.2857
        for ax, u, frac in ((cfg.tilt, "T", f_tilt), (cfg.verg_dom, "P", f_pan)):
            mid, half = (ax.limits.max + ax.limits.min) / 2, (ax.limits.max - ax.limits.min) / 2
            emu.set_position(u, round(ax.to_counts(mid + frac * half, cpd)))
        drv = PtuHead(cfg)
        safe = SafeHead(drv, cfg.limits, watchdog_s=WATCHDOG, register_atexit=False)
        try:
            emu.reset_excursion()
            for kind, a, b, c, pause, fault in seq:
                safe.read()
                safe.command(HeadCommand(kind, a, b, c))
                time.sleep(pause)
                _link_fault(emu, fault)
            time.sleep(0.6)
            for _, ax, u in drv.motors:
                lo, hi = emu.excursion(u)
                angles = [ax.to_angle(p, drv.cpd[u]) for p in (lo, hi)]
                tol = math.radians(0.5)
                assert min(angles) >= ax.limits.min - tol, (ax.name, angles)
                assert max(angles) <= ax.limits.max + tol, (ax.name, angles)
            nondom = drv.digital[2].read()[0]
            assert cfg.limits.verg_nondom.min <= nondom <= cfg.limits.verg_nondom.max
        finally:
            safe.close()
            emu.close()

    run()


def test_property_ptu_never_sends_a_goal_outside_the_soft_limits():
    emu = PtuEmulator()
    cfg = HeadConfig.from_dict(ptu_dict(emu.path))
    drv = PtuHead(cfg)
    safe = SafeHead(drv, cfg.limits, watchdog_s=WATCHDOG, register_atexit=False, wait_s=1)
    unit = {"P": cfg.verg_dom, "T": cfg.tilt}

    @settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck))
    @given(commands)
    def run(seq):
        safe.stop()
        for kind, a, b, c, pause in seq:
            safe.command(HeadCommand(kind, a, b, c))
            safe.read()
            time.sleep(pause)
        for _, u, field, value in emu.goal_log:
            ax = unit[u]
            cpd = drv.cpd[u]
            if field == "position":
                lo, hi = sorted(
                    (ax.to_counts(ax.limits.min, cpd), ax.to_counts(ax.limits.max, cpd))
                )
                assert lo - 1e-9 <= value <= hi + 1e-9, (u, value, lo, hi)
            else:
                assert abs(value) <= math.degrees(ax.limits.max_speed) * cpd + 1e-9, (u, value)
        s = safe.read()
        assert cfg.limits.verg_nondom.min <= s.verg_nondom <= cfg.limits.verg_nondom.max
        emu.goal_log.clear()

    try:
        run()
        assert safe.status()["counters"]["faults"] == 0, safe.status()["last_error"]
    finally:
        safe.close()
        emu.close()


class _Recorder:
    """A head that records the commands SafeHead forwards; its state is set by the test."""

    def __init__(self, limits):
        from tracker.types import HeadState

        self.limits = limits
        self.state = HeadState()
        self.sent: list[HeadCommand] = []

    def read(self):
        return self.state

    def command(self, cmd):
        self.sent.append(cmd)

    def stop(self):
        self.sent.append(HeadCommand("stop"))

    def status(self):
        return {}


@settings(max_examples=300, deadline=None)
@given(commands, st.floats(-0.6, 0.6), st.floats(-0.9, 0.9))
def test_property_safehead_clamps_every_command(seq, tilt0, verg0):
    from tracker.types import HeadState

    limits = HeadConfig.from_dict(dxl_dict("/dev/null")).limits
    clock = [0.0]
    rec = _Recorder(limits)
    safe = SafeHead(
        rec, watchdog_s=WATCHDOG, register_atexit=False, clock=lambda: clock[0], wait_s=1
    )
    try:
        rec.state = HeadState(tilt0, verg0, -verg0)
        x = (tilt0, verg0, -verg0)
        for kind, a, b, c, pause in seq:
            n = len(rec.sent)
            safe.command(HeadCommand(kind, a, b, c))
            for cmd in rec.sent[n:]:
                vals = (cmd.tilt, cmd.verg_dom, cmd.verg_nondom)
                assert all(math.isfinite(v) for v in vals)
                for lim, xi, v in zip(limits.axes(), x, vals, strict=True):
                    if cmd.kind == "position":
                        assert (
                            lim.min - 1e-12 <= xi + v <= lim.max + 1e-12
                            or v == 0.0
                            or (abs(lim.clamp(xi) - (xi + v)) < 1e-12)
                        )
                    elif cmd.kind == "velocity":
                        assert abs(v) <= lim.max_speed + 1e-12
                        room = (lim.max - xi) if v > 0 else (xi - lim.min)
                        assert (
                            abs(v)
                            <= max_speed_toward_limit(room, lim.max_accel, safe.horizon_s) + 1e-9
                        )
            clock[0] += pause
    finally:
        safe.close()


# --- faults ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("fault", "words"),
    [
        ("drop_byte", "Incorrect status packet"),
        ("bad_crc", "Incorrect status packet"),
        ("late", "no status packet"),
    ],
)
def test_dxl_serial_faults_stop_the_head_and_recover(dxl, fault, words):
    emu, safe, _ = dxl
    safe.command(HeadCommand("velocity", 0.3, 0.0, 0.0))
    # transient: two bad replies are absorbed by the retries
    engine_loop(safe, 0.05, HeadCommand("hold"))  # ramp done
    setattr(emu.faults, fault, 2)
    emu.faults.late_s = 0.08
    s = safe.read()
    assert safe.status()["state"] == "ok" and safe.status()["counters"]["retries"] >= 1
    assert s.tilt_vel == pytest.approx(0.3, rel=0.05)
    # persistent: the engine loop survives, the head stops, the status says why
    setattr(emu.faults, fault, 10**9)
    emu.faults.late_s = 0.5  # beyond the loop: no stale reply is taken for a fresh one
    engine_loop(safe, 0.4)
    assert wait_until(lambda: safe.status()["state"] == "fault", 3.0)  # retries take a while
    st_ = safe.status()
    assert st_["state"] == "fault" and not st_["ok"]
    assert words in st_["message"], st_["message"]
    # stopped: the braking goal went out (a sync write needs no reply)
    assert wait_until(lambda: at_rest(emu, (1,)), 1.0)
    # the link heals: reconnected, stopped, and commands work again
    emu.faults.clear()
    assert wait_until(lambda: safe.status()["state"] != "fault", 3.0), safe.status()
    assert safe.status()["counters"]["reconnects"] >= 1
    safe.command(HeadCommand("velocity", 0.3, 0.0, 0.0))
    assert safe.flush() and commanded(emu, 1) > 0


def test_dxl_unplug_and_replug(dxl):
    emu, safe, _ = dxl
    safe.command(HeadCommand("velocity", 0.3, 0.0, 0.0))
    time.sleep(0.05)
    assert emu.velocity_lsb(1) > 0
    emu.unplug()
    engine_loop(safe, 0.3)  # no exception escapes
    st_ = safe.status()
    assert st_["state"] == "fault" and "serial error" in st_["message"], st_
    # unreachable, the servo stops itself: at its position goal, or by its bus watchdog
    assert wait_until(lambda: emu.velocity_lsb(1) == 0, 1.0)
    emu.replug()
    assert wait_until(lambda: safe.status()["state"] != "fault", 3.0), safe.status()
    assert "reconnected" in safe.status()["message"]
    safe.command(HeadCommand("velocity", 0.3, 0.0, 0.0))
    assert wait_until(lambda: emu.velocity_lsb(1) > 0, 0.5)


def test_dxl_hardware_error_is_reported_and_cleared(dxl):
    emu, safe, _ = dxl
    safe.command(HeadCommand("velocity", 0.3, 0.3, 0.3))
    time.sleep(0.05)
    emu.inject_hardware_error(2, 0x20)  # overload on verg_dom
    engine_loop(safe, 0.2)
    assert wait_until(lambda: safe.status()["state"] == "fault", 3.0)
    st_ = safe.status()
    assert st_["state"] == "fault"
    assert "overload" in st_["message"] and "verg_dom" in st_["message"]
    assert st_["axes"]["verg_dom"]["flags"] == ["overload"]
    assert st_["axes"]["tilt"]["hardware_error"] == 0
    assert wait_until(lambda: at_rest(emu, (1, 3)), 1.0)  # the others were stopped
    assert wait_until(lambda: all(emu.velocity_lsb(i) == 0 for i in (1, 2, 3)), 1.0)
    assert not safe.clear_faults()  # cause still there: reboot does not clear it
    emu.clear_hardware_cause(2)
    assert safe.clear_faults()
    assert safe.status()["axes"]["verg_dom"]["hardware_error"] == 0
    safe.command(HeadCommand("velocity", 0.0, 0.3, 0.0))
    assert wait_until(lambda: emu.velocity_lsb(2) > 0, 0.5)


# --- watchdog, e-stop, refusal, exit ------------------------------------------------------------
def test_watchdog_stops_the_head(dxl):
    emu, safe, _ = dxl
    safe.command(HeadCommand("velocity", 0.4, -0.4, 0.4))
    time.sleep(0.05)
    assert commanded(emu, 1) != 0 and emu.velocity_lsb(2) != 0
    time.sleep(WATCHDOG * 0.5)
    assert commanded(emu, 1) != 0  # not yet
    assert wait_until(lambda: safe.status()["state"] == "watchdog", WATCHDOG)
    assert wait_until(lambda: at_rest(emu), 0.5)
    st_ = safe.status()
    assert st_["state"] == "watchdog" and "watchdog" in st_["message"]
    safe.command(HeadCommand("velocity", 0.2, 0.0, 0.0))  # a fresh command re-arms
    assert safe.flush() and commanded(emu, 1) > 0 and safe.status()["state"] == "ok"


def test_estop_latches_until_release(dxl):
    emu, safe, _ = dxl
    safe.command(HeadCommand("velocity", 0.4, 0.4, 0.4))
    time.sleep(0.03)
    safe.estop()
    assert wait_until(lambda: at_rest(emu), 0.5)
    goals = [emu.read_field(i, 116) for i in (1, 2, 3)]
    for _ in range(5):
        safe.command(HeadCommand("velocity", 0.4, 0.4, 0.4))
        safe.command(HeadCommand("position", 0.2, 0.2, 0.2))
    assert [emu.read_field(i, 116) for i in (1, 2, 3)] == goals and at_rest(emu)
    st_ = safe.status()
    assert st_["state"] == "estop" and not st_["ok"] and st_["counters"]["ignored"] == 10
    safe.release()
    safe.command(HeadCommand("velocity", 0.4, 0.0, 0.0))
    assert safe.flush() and commanded(emu, 1) > 0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_command_is_refused_and_stops(dxl, bad):
    emu, safe, _ = dxl
    safe.command(HeadCommand("velocity", 0.4, 0.0, 0.0))
    safe.command(HeadCommand("velocity", 0.1, bad, 0.0))
    assert safe.flush() and wait_until(lambda: at_rest(emu, (1,)), 0.5)
    st_ = safe.status()
    assert "refused" in st_["message"] and st_["counters"]["refused"] == 1


def test_exit_stops_the_head():
    emu = DynamixelBusEmulator()
    cfg = HeadConfig.from_dict(dxl_dict(emu.path))
    with SafeHead(DynamixelHead(cfg), watchdog_s=5.0) as safe:
        safe.command(HeadCommand("velocity", 0.4, 0.0, 0.0))
        assert safe.flush() and commanded(emu, 1) > 0
    assert wait_until(lambda: at_rest(emu, (1,)), 0.5) and safe.status()["state"] == "closed"
    emu.close()


def test_velocity_toward_a_limit_is_cut(dxl):
    emu, safe, cfg = dxl
    emu.set_position(1, round(2048 + 29.0 * TPD))  # 1 deg below the tilt limit
    safe.command(HeadCommand("velocity", 2.0, 0.0, 0.0))
    v = safe.last_sent.tilt
    lim = cfg.limits.tilt
    assert 0.0 < v <= max_speed_toward_limit(math.radians(1.0), lim.max_accel, safe.horizon_s)
    assert v < 0.1  # far below the 2 rad/s asked
    engine_loop(safe, 0.5, HeadCommand("hold"))
    assert emu.excursion(1)[1] <= 2048 + 30.0 * TPD + 1
    safe.command(HeadCommand("velocity", -2.0, 0.0, 0.0))  # away from it: accel-limited only
    assert safe.last_sent.tilt < -1.0


def test_acceleration_is_limited_per_command():
    clock = [0.0]
    limits = HeadConfig.from_dict(dxl_dict("/dev/null")).limits
    rec = _Recorder(limits)
    safe = SafeHead(
        rec, watchdog_s=WATCHDOG, register_atexit=False, clock=lambda: clock[0], wait_s=1
    )
    try:
        a = limits.verg_dom.max_accel  # 52.4 rad/s^2
        clock[0] = 0.01
        safe.command(HeadCommand("velocity", 0.0, 1.5, 0.0))  # first: a * watchdog_s allowed
        assert rec.sent[-1].verg_dom == pytest.approx(1.5)
        clock[0] = 0.02
        safe.command(HeadCommand("velocity", 0.0, -1.5, 0.0))
        assert rec.sent[-1].verg_dom == pytest.approx(1.5 - a * 0.01)
        clock[0] = 0.06
        safe.command(HeadCommand("hold"))  # a hold goes on towards the -1.5 asked
        assert rec.sent[-1].verg_dom == pytest.approx(1.5 - a * 0.05)
        clock[0] = 1.0
        safe.command(HeadCommand("velocity", 0.0, 0.0, 9.0))  # long pause: dt capped
        assert rec.sent[-1].verg_nondom == pytest.approx(limits.verg_nondom.max_speed)
    finally:
        safe.close()


def test_sim_adapter_is_a_head():
    adapter = SimHeadAdapter()
    assert isinstance(adapter, Head)
    with SafeHead(adapter, watchdog_s=0.1, register_atexit=False) as safe:
        safe.command(HeadCommand("velocity", 0.2, 0.0, 0.0))
        time.sleep(0.1)
        assert safe.read().tilt > 0.005
        assert wait_until(lambda: safe.status()["state"] == "watchdog", 0.5)


# --- PTU --------------------------------------------------------------------------------------
def test_ptu_ballistic_velocity_and_digital_axis(ptu):
    emu, safe, cfg = ptu
    cpd = 3600 / 46.2857
    assert safe.status()["axes"]["verg_nondom"]["digital"] is True
    safe.command(HeadCommand("position", math.radians(-5.0), math.radians(10.0), math.radians(2.0)))
    assert wait_until(lambda: settled(safe), 2.0)
    assert abs(emu.position("T") - (-5.0 * cpd)) <= 1.0
    assert abs(emu.position("P") - 10.0 * cpd) <= 1.0
    s = safe.read()
    assert s.verg_nondom == pytest.approx(math.radians(2.0))  # the digital axis
    safe.command(HeadCommand("velocity", 0.1, -0.2, 0.05))
    time.sleep(0.15)
    p0, t0 = emu.position("P"), time.monotonic()
    engine_loop(safe, 0.4, HeadCommand("hold"))
    p1, t1 = emu.position("P"), time.monotonic()
    assert math.radians((p1 - p0) / cpd / (t1 - t0)) == pytest.approx(-0.2, rel=0.05)
    s = safe.read()
    assert s.tilt_vel == pytest.approx(0.1, rel=0.05)
    assert s.verg_nondom_vel == pytest.approx(0.05)
    time.sleep(WATCHDOG * 2)  # watchdog
    assert wait_until(lambda: emu.speed("P") == 0.0 and emu.speed("T") == 0.0, 1.0)


@pytest.mark.parametrize("fault", ["drop_byte", "bad_crc", "late"])
def test_ptu_faults_and_recovery(ptu, fault):
    emu, safe, _ = ptu
    setattr(emu.faults, fault, 10**9)
    emu.faults.late_s = 0.15
    engine_loop(safe, 0.3)
    assert wait_until(lambda: safe.status()["state"] == "fault", 3.0)  # retries take a while
    st_ = safe.status()
    assert st_["state"] == "fault"
    words = {"bad_crc": ("garbled",), "late": ("within",)}.get(fault, ("garbled", "within"))
    assert any(w in st_["message"] for w in words), st_["message"]
    emu.faults.clear()
    assert wait_until(lambda: safe.status()["state"] != "fault", 3.0), safe.status()
    safe.command(HeadCommand("velocity", 0.0, 0.2, 0.0))
    assert wait_until(lambda: emu.speed("P") > 0, 0.5)


def test_ptu_unplug_replug_and_unit_error(ptu):
    emu, safe, _ = ptu
    emu.unplug()
    engine_loop(safe, 0.2)
    assert wait_until(lambda: safe.status()["state"] == "fault", 3.0)
    emu.replug()
    assert wait_until(lambda: safe.status()["state"] != "fault", 3.0), safe.status()
    emu.axis_fault = True
    retries = safe.status()["counters"]["retries"]
    safe.command(HeadCommand("velocity", 0.0, 0.2, 0.0))
    st_ = safe.status()
    assert st_["state"] == "fault" and "axis fault" in st_["message"]
    assert st_["counters"]["retries"] == retries  # a unit error is not retried


def test_ptu_scale_mismatch_is_refused():
    emu = PtuEmulator(res=185.1428)
    d = ptu_dict(emu.path)
    with pytest.raises(HeadFault, match="axes.tilt: the configuration says"):
        PtuHead(HeadConfig.from_dict(d))
    emu.close()


# --- control-cycle figures --------------------------------------------------------------------
def test_control_cycle_figures(capsys):
    """Median over 200: sync write (call -> emulator has the packet), sync read of 3 axes."""
    emu = DynamixelBusEmulator()
    cfg = HeadConfig.from_dict(dxl_dict(emu.path))
    drv = DynamixelHead(cfg)
    drv.command(HeadCommand("velocity", 0.0, 0.0, 0.0))
    write_ms, delivered_ms, read_ms = [], [], []
    failures = 0
    for k in range(200):
        n = len(emu.rx_times)
        t0 = time.perf_counter()
        drv.command(HeadCommand("velocity", 0.01 * (k % 3), 0.0, 0.0))
        t1 = time.perf_counter()
        assert wait_until(lambda n=n: len(emu.rx_times) > n, 0.5, period=0)
        write_ms.append((t1 - t0) * 1e3)
        delivered_ms.append((emu.rx_times[n] - t0) * 1e3)
        t0 = time.perf_counter()
        try:
            drv.read()
        except HeadFault:  # a starved emulator thread on a loaded machine: not a figure
            failures += 1
            continue
        read_ms.append((time.perf_counter() - t0) * 1e3)
    drv.close()
    emu.close()
    pemu = PtuEmulator()
    pdrv = PtuHead(HeadConfig.from_dict(ptu_dict(pemu.path)))
    ptu_read_ms = []
    for _ in range(200):
        t0 = time.perf_counter()
        pdrv.read()
        ptu_read_ms.append((time.perf_counter() - t0) * 1e3)
    pdrv.close()
    pemu.close()
    fig = {
        "dxl_sync_write_call_ms": statistics.median(write_ms),
        "dxl_sync_write_delivered_ms": statistics.median(delivered_ms),
        "dxl_sync_read_3_axes_ms": statistics.median(read_ms),
        "ptu_read_4_queries_ms": statistics.median(ptu_read_ms),
    }
    fig["dxl_read_failures_of_200"] = failures
    with capsys.disabled():
        print("\ncontrol cycle (median of 200, pty emulators):", json.dumps(fig, indent=1))
    assert fig["dxl_sync_read_3_axes_ms"] < 10.0
    assert fig["dxl_sync_write_delivered_ms"] < 10.0
    assert failures <= 5


def test_open_head_from_a_config_file(tmp_path):
    emu = DynamixelBusEmulator()
    f = tmp_path / "head.json"
    f.write_text(json.dumps(dxl_dict(emu.path)))
    from app.heads import open_head

    with open_head(f) as head:
        assert isinstance(head, SafeHead) and head.status()["driver"]["protocol"] == "dynamixel"
        assert head.read().tilt == 0.0
    emu.close()


def test_copy_of_dict_unchanged():
    d = dxl_dict("/dev/null")
    before = copy.deepcopy(d)
    HeadConfig.from_dict(d)
    assert d == before


def test_dxl_switch_to_position_mode_past_a_limit_sends_no_goal_outside_it(dxl):
    """A braking axis may stand a tick past its soft limit; entering position mode there
    (to hold it) must not write that present position back as the goal."""
    emu, safe, cfg = dxl
    ax = next(a for a in cfg.axes() if int(a.id) == 2)
    lo, hi = _tick_bounds(ax)
    safe.command(HeadCommand("velocity", 0.0, -0.2, 0.0))  # velocity mode first
    safe.read()
    emu.set_position(2, int(lo) - 1)  # one tick past the lower limit
    emu.goal_log.clear()
    safe.command(HeadCommand("position", 0.0, 0.0, 0.0))  # position mode: hold there
    safe.read()
    time.sleep(0.02)
    goals = [v for _, ident, field, v in emu.goal_log if ident == 2 and field == "goal_position"]
    assert goals, "entering position mode writes a goal"
    assert all(lo <= v <= hi for v in goals), (goals, lo, hi)
