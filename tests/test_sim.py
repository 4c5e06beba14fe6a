"""Behaviour of the simulated head and world (tracker.sim), with real numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracker.geometry import rot_tilt
from tracker.sim import HeadLimits, SimFaults, SimHead, Simulator
from tracker.sim.head import SUBSTEP
from tracker.sim.render import render_view
from tracker.types import HeadCommand

NO_NOISE = SimFaults(sensor_noise=0.0, lens_blur=0.0)
CLASSIC = {"supersample": 1, "textures": "procedural"}  # one bilinear lookup, procedural
CPD_VERG = 166.67
CPD_TILT = 44.4


def aim(p: np.ndarray, baseline: float = 0.25) -> tuple[float, float, float]:
    """Tilt and vergences that put base-frame point ``p`` on both optical axes."""
    tilt = math.atan2(p[1], p[2])
    vergs = []
    for x in (-baseline / 2.0, baseline / 2.0):
        q = rot_tilt(tilt).T @ (p - np.array([x, 0.0, 0.0]))
        vergs.append(math.atan2(q[0], q[2]))
    return tilt, vergs[0], vergs[1]


def run_until_arrived(head: SimHead, t_max: float = 2.0) -> float:
    """Advance in substeps until the ballistic flag drops; return the elapsed time."""
    t = 0.0
    while head.read().ballistic:
        head.advance(SUBSTEP)
        t += SUBSTEP
        assert t < t_max, "ballistic move did not finish"
    return t


# --- rendering ----------------------------------------------------------------------------
@pytest.mark.parametrize("angles", [(0.0, 0.0, 0.0), (0.06, 0.12, 0.09)])
def test_true_projection_matches_rendered_texture(angles: tuple[float, float, float]) -> None:
    sim = Simulator("A", faults=NO_NOISE, **CLASSIC)
    sim.head.reset(*angles)
    frame = sim.render(0, 0.0)
    placed = sim.scene.place(0.0)
    dom, nondom = sim.cameras()
    part = frame.truth.parts[1]
    for cam, img, xy, labels in (
        (dom, frame.dominant, part.dom_xy, frame.truth.labels_dom),
        (nondom, frame.nondominant, part.nondom_xy, frame.truth.labels_nondom),
    ):
        empty, _, _ = render_view(sim.scene, [], cam)  # the same view without the target
        diff = np.abs(img.astype(np.float32) - np.rint(empty)) > 3
        ys, xs = np.nonzero(diff)
        assert xs.size > 300  # a 0.28 m square at 2.5 m is ~25 x 25 px
        assert abs(xs.mean() - xy[0]) < 0.7 and abs(ys.mean() - xy[1]) < 0.7
        ly, lx = np.nonzero(labels == 1)
        assert abs(lx.mean() - xy[0]) < 0.5 and abs(ly.mean() - xy[1]) < 0.5
        assert abs(lx.size - 25.0**2) < 120
    assert placed  # the scene has the target
    assert part.visible_dom == int((frame.truth.labels_dom == 1).sum())


def test_static_world_still_head_identical_but_noise() -> None:
    sim = Simulator("D", speed_scale=0.0, faults=NO_NOISE)
    f0, f1 = sim.grab(), sim.grab()
    assert np.array_equal(f0.dominant, f1.dominant)
    assert np.array_equal(f0.nondominant, f1.nondominant)
    noisy = Simulator("D", speed_scale=0.0, faults=SimFaults(sensor_noise=2.0, lens_blur=0.0))
    g0, g1 = noisy.grab(), noisy.grab()
    d = g0.dominant.astype(float) - g1.dominant.astype(float)
    assert 2.0 * math.sqrt(2) * 0.85 < d.std() < 2.0 * math.sqrt(2) * 1.15
    assert abs(d.mean()) < 0.1
    assert np.abs(g0.dominant.astype(float) - f0.dominant).mean() < 2.0


def test_background_and_target_contrast() -> None:
    sim = Simulator("A", faults=NO_NOISE, speed_scale=0.0, **CLASSIC)
    f = sim.grab()
    bg = f.dominant[f.truth.labels_dom == 0].astype(float)
    tg = f.dominant[f.truth.labels_dom == 1].astype(float)
    assert 12.0 < bg.std() < 30.0
    assert tg.std() > 40.0
    gy, gx = np.gradient(f.dominant.astype(float))
    mag = np.hypot(gx, gy)
    # gradients everywhere: most 8 x 8 background blocks have some texture
    blocks = mag[:112, :160].reshape(14, 8, 20, 8).max(axis=(1, 3))
    assert (blocks > 4.0).mean() > 0.9


def test_background_fills_view_at_head_limits() -> None:
    sim = Simulator("A", faults=NO_NOISE)
    lim = sim.limits
    for tilt in (lim.tilt_min_deg, lim.tilt_max_deg):
        for verg in (lim.verg_min_deg, lim.verg_max_deg):
            sim.head.reset(math.radians(tilt), math.radians(verg), math.radians(verg))
            f = sim.render(0, 0.0)
            for cam in sim.cameras():
                for x, y in ((0, 0), (159, 0), (0, 119), (159, 119)):
                    p = cam.C + 100.0 * cam.ray(x, y)
                    # the corner ray meets the wall at z = 6 inside its 50 m x 24 m extent
                    lam = (6.0 - cam.C[2]) / cam.ray(x, y)[2]
                    q = cam.C + lam * cam.ray(x, y)
                    assert lam > 0 and abs(q[0]) < 25.0 and abs(q[1]) < 12.0, (tilt, verg, p)
            assert f.dominant.min() > 0


# --- head ---------------------------------------------------------------------------------
def test_ballistic_10_degrees_triangular_profile() -> None:
    head = SimHead()
    head.command(HeadCommand("position", verg_dom=math.radians(10.0)))
    assert head.read().ballistic
    t = run_until_arrived(head)
    # 10 deg at 3000 deg/s^2 never reaches 300 deg/s (that needs 30 deg): t = 2 sqrt(d / a)
    assert t == pytest.approx(2.0 * math.sqrt(10.0 / 3000.0), abs=0.003)  # 0.1155 s
    c = head.counts()
    assert abs(c[1] - round(10.0 * CPD_VERG)) <= 1
    assert c[0] == 0 and c[2] == 0
    s = head.read()
    assert s.verg_dom_vel == 0.0 and not s.ballistic


def test_ballistic_60_degrees_trapezoid_and_limits_on_speed_and_accel() -> None:
    head = SimHead()
    head.reset(verg_nondom=math.radians(-30.0))
    head.command(HeadCommand("position", tilt=math.radians(5.0), verg_nondom=math.radians(60.0)))
    vels, t = [], 0.0
    while head.ballistic:
        head.advance(SUBSTEP)
        t += SUBSTEP
        vels.append(head.true_velocities()[2])
    # accelerate 0.1 s (15 deg), cruise 30 deg at 300 deg/s (0.1 s), brake 0.1 s
    assert t == pytest.approx(0.3, abs=0.003)
    v = np.degrees(np.array(vels))
    assert v.max() <= 300.0 + 1e-9
    assert np.abs(np.diff(v)).max() <= 3000.0 * SUBSTEP + 1e-6
    assert math.degrees(head.true_angles()[2]) == pytest.approx(30.0, abs=1e-9)
    assert math.degrees(head.true_angles()[0]) == pytest.approx(5.0, abs=1e-9)


def test_velocity_commands_clamped_and_soft_limits_never_passed() -> None:
    lim = HeadLimits()
    head = SimHead(lim)
    head.command(HeadCommand("velocity", tilt=1e3, verg_dom=-1e3, verg_nondom=50.0))
    head.advance(0.1)
    vt, vd, vn = np.degrees(head.true_velocities())
    assert vt == pytest.approx(120.0) and vd == pytest.approx(-120.0)
    assert vn == pytest.approx(120.0)
    peak = 0.0
    for _ in range(3000):
        head.advance(SUBSTEP)
        tilt, vd_, vn_ = np.degrees(head.true_angles())
        assert lim.tilt_min_deg <= tilt <= lim.tilt_max_deg
        assert lim.verg_min_deg <= vd_ <= lim.verg_max_deg
        assert lim.verg_min_deg <= vn_ <= lim.verg_max_deg
        peak = max(peak, *np.abs(np.degrees(head.true_velocities())))
    assert peak <= 120.0 + 1e-9
    assert np.allclose(np.degrees(head.true_angles()), [30.0, -45.0, 45.0], atol=1e-6)
    assert head.true_velocities() == (0.0, 0.0, 0.0)
    # an absurd position command ends at the limit, never beyond
    head.command(HeadCommand("position", tilt=-100.0, verg_dom=100.0, verg_nondom=-1e9))
    run_until_arrived(head)
    assert np.allclose(np.degrees(head.true_angles()), [-30.0, 45.0, -45.0], atol=1e-9)
    with pytest.raises(ValueError):
        head.command(HeadCommand("velocity", tilt=math.nan))


def test_stop_decelerates_and_hold_keeps_motion() -> None:
    head = SimHead()
    head.command(HeadCommand("velocity", verg_dom=math.radians(100.0)))
    head.advance(0.2)
    head.command(HeadCommand("hold"))
    head.advance(0.1)
    assert math.degrees(head.true_velocities()[1]) == pytest.approx(100.0)
    head.stop()
    head.advance(0.02)
    assert math.degrees(head.true_velocities()[1]) == pytest.approx(40.0, abs=1e-6)
    head.command(HeadCommand("stop"))
    head.advance(0.05)
    assert head.true_velocities()[1] == 0.0


def test_advance_chunking_does_not_matter() -> None:
    a, b = SimHead(), SimHead()
    cmd = HeadCommand("velocity", tilt=0.3, verg_dom=-0.7, verg_nondom=1.0)
    a.command(cmd)
    b.command(cmd)
    a.advance(1.0)
    for _ in range(25):
        b.advance(0.04)
    assert a.true_angles() == b.true_angles()
    for _ in range(7):
        b.advance(0.0013)
    a.advance(0.0091)
    assert a.true_angles() == b.true_angles()


def test_encoder_counts_and_quantised_reading() -> None:
    head = SimHead()
    head.reset(tilt=math.radians(-7.31), verg_dom=math.radians(3.21), verg_nondom=0.01)
    c = head.counts()
    assert c == (
        round(-7.31 * CPD_TILT),
        round(3.21 * CPD_VERG),
        round(math.degrees(0.01) * CPD_VERG),
    )
    s = head.read()
    assert s.verg_dom == pytest.approx(math.radians(round(3.21 * CPD_VERG) / CPD_VERG), abs=1e-12)
    assert s.tilt == pytest.approx(math.radians(c[0] / CPD_TILT), abs=1e-12)
    assert s.counts(CPD_TILT, CPD_VERG) == {"tilt": c[0], "verg_dom": c[1], "verg_nondom": c[2]}
    assert abs(s.verg_dom - math.radians(3.21)) <= math.radians(0.5 / CPD_VERG)


def test_encoder_faults_noise_and_delay() -> None:
    head = SimHead(encoder_noise=2.0, seed=3)
    head.reset(verg_dom=math.radians(5.0))
    counts = []
    for _ in range(400):
        head.advance(SUBSTEP)
        counts.append(head.counts()[1])
    assert np.std(counts) == pytest.approx(2.0, rel=0.2)
    assert np.mean(counts) == pytest.approx(5.0 * CPD_VERG, abs=0.5)
    assert head.counts() == head.counts()  # a reading is a function of time
    slow, live = SimHead(encoder_delay=0.1), SimHead()
    for h in (slow, live):
        h.command(HeadCommand("velocity", verg_dom=math.radians(50.0)))
    slow.advance(0.1)
    assert slow.read().verg_dom == 0.0 and slow.read().verg_dom_vel == 0.0
    live.advance(0.4)
    then = live.read()  # the live head at t = 0.4 s
    slow.advance(0.4)  # t = 0.5 s, reading 0.1 s old
    assert slow.read() == then
    assert math.degrees(live.true_angles()[1]) == pytest.approx(50.0 * (0.4 - 1 / 120), abs=0.05)


@pytest.mark.parametrize("angles", [(0.0, 0.0, 0.0), (0.06, 0.12, 0.09)])
def test_area_sampled_rendering_keeps_the_truth_where_the_target_is(
    angles: tuple[float, float, float],
) -> None:
    # supersample 2: the label image is the fine label at each pixel centre, and the
    # image is the 2 x 2 mean of the fine rendering: the target's label centroid stays on its
    # true projection, and the image equals INTER_AREA of the fine render exactly
    import cv2

    sim = Simulator("A", faults=NO_NOISE, supersample=2)
    sim.head.reset(*angles)
    frame = sim.render(0, 0.0)
    xy = frame.truth.parts[1].dom_xy
    ly, lx = np.nonzero(frame.truth.labels_dom == 1)
    assert abs(lx.mean() - xy[0]) < 0.5 and abs(ly.mean() - xy[1]) < 0.5
    fine, _ = sim.cameras(2)
    img, _, _ = render_view(sim.scene, sim.scene.place(0.0), fine)
    area = cv2.resize(img, (160, 120), interpolation=cv2.INTER_AREA)
    assert np.abs(np.clip(area + 0.5, 0, 255).astype(np.uint8) - frame.dominant).max() <= 1


# --- disparity ----------------------------------------------------------------------------
def test_true_disparity_zero_at_fixation_negative_nearer() -> None:
    sim = Simulator("B", faults=NO_NOISE, **CLASSIC)
    near = np.array(sim.render(0, 0.0).truth.parts[1].centre)  # target1, 2 m
    cx, cy = (sim.width - 1) / 2.0, (sim.height - 1) / 2.0
    sim.head.reset(*aim(near))
    f = sim.render(0, 0.0)
    p1 = f.truth.parts[1]
    assert p1.dom_xy == pytest.approx((cx, cy), abs=1e-6)
    assert p1.nondom_xy == pytest.approx((cx, cy), abs=1e-6)
    assert f.truth.true_disparity(cx, cy) == pytest.approx(0.0, abs=1e-6)
    assert abs(f.truth.true_disparity(cx + 3.0, cy - 2.0)) < 0.3  # same plane, near centre
    # fixate a point twice as far along target1's direction: target1 is then nearer
    sim.head.reset(*aim(2.0 * near))
    f = sim.render(0, 0.0)
    x1, y1 = f.truth.parts[1].dom_xy
    d1 = f.truth.true_disparity(x1, y1)
    # f b (1/Z - 1/Z0), Z ~ 2.0, Z0 ~ 4.0: about -6.9 px
    dist = float(np.linalg.norm(near))
    assert d1 is not None and d1 == pytest.approx(-221.8 * 0.25 * (1 / dist - 0.5 / dist), rel=0.1)
    # the wall at 6 m is farther than the fixation point: positive
    ys, xs = np.nonzero(f.truth.labels_dom == 0)
    d_bg = f.truth.true_disparity(float(xs[0]), float(ys[0]))
    assert d_bg is not None and d_bg > 1.0
    # the images agree: target1's label centroid moves by the true disparity
    ly, lx = np.nonzero(f.truth.labels_nondom == 1)
    assert lx.mean() - x1 == pytest.approx(d1, abs=0.5)
    assert f.truth.true_disparity(-5.0, 3.0) is None


# --- determinism and scenarios ------------------------------------------------------------
def test_determinism() -> None:
    def frames(seed: int) -> list:
        sim = Simulator("D", seed=seed, faults=SimFaults(encoder_noise=1.0, sensor_noise=1.5))
        out = [sim.grab()]
        sim.command(HeadCommand("velocity", 0.1, 0.3, 0.25))
        out += [sim.grab() for _ in range(3)]
        return out

    a, b, c = frames(4), frames(4), frames(5)
    for fa, fb in zip(a, b, strict=True):
        assert fa.dominant.tobytes() == fb.dominant.tobytes()
        assert fa.nondominant.tobytes() == fb.nondominant.tobytes()
        assert fa.head == fb.head
    assert a[0].t == 0.0 and a[0].index == 0 and a[3].t == pytest.approx(3 / 25)
    assert not np.array_equal(a[0].dominant, c[0].dominant)
    sim = Simulator("D", seed=4, faults=SimFaults(encoder_noise=1.0, sensor_noise=1.5))
    sim.grab()
    sim.reset()
    assert sim.grab().dominant.tobytes() == a[0].dominant.tobytes()


def _peak_speed_deg(sim: Simulator, frames: int) -> float:
    f_u = sim.f_u
    cx = (sim.width - 1) / 2.0
    cy = (sim.height - 1) / 2.0
    angles = []
    for _ in range(frames):
        xy = sim.grab().truth.parts[1].dom_xy
        angles.append((math.atan((xy[0] - cx) / f_u), math.atan((xy[1] - cy) / f_u)))
    a = np.degrees(np.array(angles))
    return float(np.hypot(*np.diff(a, axis=0).T).max() * sim.fps)


def test_scenario_a_angular_speed_and_speed_scale() -> None:
    full = _peak_speed_deg(Simulator("A", fps=10.0, faults=NO_NOISE), 120)  # one period
    assert 5.0 < full < 20.0
    slow = _peak_speed_deg(Simulator("A", fps=1.0, speed_scale=0.1, faults=NO_NOISE), 120)
    assert slow == pytest.approx(full / 10.0, rel=0.03)


def test_scenarios_start_in_view_and_have_their_objects() -> None:
    expected = {
        "A": {"target1"},
        "B": {"target1", "target2"},
        "C": {"person"},
        "D": {"person", "small"},
    }
    for name, objs in expected.items():
        sim = Simulator(name, faults=NO_NOISE)
        assert sim.n_frames == 3000 and sim.duration == 120.0
        f = sim.grab()
        assert set(f.truth.objects) == objs
        for obj, labels in f.truth.objects.items():
            assert sum(f.truth.parts[k].visible_dom for k in labels) > 100, (name, obj)
    assert len(Simulator("C").grab().truth.objects["person"]) == 10


def test_person_moves_non_rigidly_and_changes_scale() -> None:
    sim = Simulator("C", fps=5.0, faults=NO_NOISE)
    sim.head.reset()
    thigh_axis, torso_depth, knee_gap = [], [], []
    for _ in range(40):  # 8 s, more than a lap
        f = sim.grab()
        placed = dict((p.name, pose) for _, items in sim.scene.place(f.t) for p, pose, _ in items)
        thigh_axis.append(
            math.degrees(
                math.atan2(
                    placed["thigh_l"].down[0] * np.sign(placed["torso"].right[0]),
                    placed["thigh_l"].down[1],
                )
            )
        )
        torso_depth.append(f.truth.parts[2].centre[2])
        knee_gap.append(np.linalg.norm(placed["thigh_l"].centre - placed["thigh_r"].centre))
    assert np.ptp(thigh_axis) > 40.0  # legs swing +-30 deg
    assert min(torso_depth) < 2.5 and max(torso_depth) > 3.7
    assert np.ptp(knee_gap) > 0.1


def test_optical_offset_and_lighting_faults() -> None:
    plain = Simulator("A", faults=NO_NOISE)
    off = Simulator("A", faults=SimFaults(sensor_noise=0.0, optical_offset=0.05))
    for s in (plain, off):
        s.head.reset(verg_dom=0.3)
    c_plain, c_off = plain.cameras()[0].C, off.cameras()[0].C
    assert c_off - c_plain == pytest.approx(0.05 * np.array([math.sin(0.3), 0, math.cos(0.3)]))
    lit = Simulator("A", faults=SimFaults(sensor_noise=0.0, lighting_amplitude=0.2))
    gains = [lit.lighting_gain(t) for t in np.arange(0.0, 120.0, 0.5)]
    assert 0.8 <= min(gains) < 0.9 and 1.1 < max(gains) <= 1.2
    assert np.abs(np.diff(gains)).max() < 0.02  # slow
    f_lit = lit.render(0, 11.75)  # near the first maximum of the drift
    f_ref = plain.render(0, 11.75)
    assert f_lit.dominant.mean() > 1.05 * f_ref.dominant.mean()


def test_a_simulators_scene_is_its_own() -> None:
    """Emptying one simulator's objects, or replacing a part, leaves the next simulator of
    the same scenario as it was (the scenes are cached: a test that did so changed every
    later one, the Dynamixel closed loop got scenario A's object flat)."""
    import dataclasses

    first = Simulator("A", fps=25, duration=1, seed=1)
    part = first.scene.objects[0].parts[0]
    first.scene.objects[0].parts[0] = dataclasses.replace(part, tex=part.tex[:2, :2])
    first.scene.objects = []
    second = Simulator("A", fps=25, duration=1, seed=1)
    assert len(second.scene.objects) == 1
    assert second.scene.objects[0].parts[0].tex.shape == part.tex.shape
    walker = Simulator("C", fps=25, duration=1, seed=1).scene.objects[0]
    walker.parts.clear()
    assert len(Simulator("C", fps=25, duration=1, seed=1).scene.objects[0].parts) == 10
