"""The stages that go beyond the paper for real images, against hand-computed cases.

Shift- and edge-tolerant differences (:mod:`tracker.motion`), the registration refinement of
the encoder homography (:mod:`tracker.egomotion`), object grouping (:mod:`tracker.objects`),
the fragment rule (:func:`tracker.attention.pieces_of`), the difference span (the engine), the
overlap continuation of the tracked target (:mod:`tracker.correspondence`), homing after a
static search (:func:`tracker.fixation.homing`), and that ``preset paper`` switches every one
of them off.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from tracker import Params, Tracker
from tracker.attention import pieces_of
from tracker.correspondence import overlap_partner, predicted_rect
from tracker.egomotion import refine_homography as _refine_homography
from tracker.fixation import HOME_TOLERANCE, homing
from tracker.motion import moving_pixels as _moving_pixels
from tracker.objects import group_objects
from tracker.params import PAPER
from tracker.superclasses import Segments
from tracker.types import HeadState

# the values these cases do not set: no tolerance (eq. 1), the paper's fovea and shift cap
moving_pixels = functools.partial(_moving_pixels, shift_tolerance=0.0, edge_tolerance=0.0)
refine_homography = functools.partial(_refine_homography, fovea_fraction=0.5, max_shift=4.0)


def _step_edge(shift: float, w: int = 40, h: int = 30) -> np.ndarray:
    """A vertical edge 50 -> 200 at column 20 + shift, sampled by pixel area (exact)."""
    x = np.arange(w, dtype=np.float64)
    edge = 20.0 + shift
    cover = np.clip(x + 0.5 - edge, 0.0, 1.0)  # share of each pixel right of the edge
    row = 50.0 + 150.0 * cover
    return np.tile(np.rint(row), (h, 1)).astype(np.uint8)


def _translation(dx: float) -> np.ndarray:
    return np.array([[1.0, 0.0, dx], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


# --- motion: shift and edge tolerance ----------------------------------------------------------
def test_a_half_pixel_misregistration_fires_eq1_but_not_the_tolerant_difference() -> None:
    # The previous image's edge is 0.5 px left of the present one's, and the encoders (wrongly)
    # say the head moved by 0.1 px: the stabilised edge is 0.4 px off, which leaves about
    # 0.4 * 150 = 60 grey levels at the edge pixel (eq. 1 fires there). Every stabilised value
    # lies between its neighbours in the present image, so the range test gives 0.
    present = _step_edge(0.0)
    previous = _step_edge(-0.5)
    hom = _translation(0.1)
    common = dict(opening_size=1, motion_threshold=6.0, gradient_threshold=40.0)
    eq1 = moving_pixels(present, previous, hom, **common)
    tolerant = moving_pixels(present, previous, hom, shift_tolerance=0.5, **common)
    assert eq1[:, 18:23].sum() >= 30  # the edge fires with eq. 1 (at least one column)
    assert tolerant.sum() == 0


def test_the_tolerant_difference_still_finds_an_object_that_moved_three_pixels() -> None:
    # A dark 6 x 6 block with a 1-px light stripe moves 3 px right on a light background; the
    # head did not move but the encoders report a 0.01 px turn (so the image is warped).
    prev = np.full((30, 40), 180, np.uint8)
    pres = prev.copy()
    prev[10:16, 10:16] = 40
    prev[12, 10:16] = 120
    pres[10:16, 13:19] = 40
    pres[12, 13:19] = 120
    m = moving_pixels(
        pres,
        prev,
        _translation(0.01),
        opening_size=3,
        motion_threshold=6.0,
        gradient_threshold=40.0,
        shift_tolerance=0.5,
    )
    ys, xs = np.nonzero(m)
    # the block's new right part (columns 16-18, dark where the light background was) fires;
    # where it left (10-12) the present image is flat background, which eq. 1's texture
    # condition (Prewitt of I_t) excludes, and the tolerance adds nothing outside the object
    assert set(range(16, 19)) <= set(xs.tolist())
    assert xs.min() >= 12 and xs.max() <= 19
    assert ys.min() >= 9 and ys.max() <= 16


def test_tolerances_do_not_apply_without_a_warp() -> None:
    # With the head still (no homography) the images share their sampling: eq. 1 exactly.
    rng = np.random.default_rng(3)
    a = rng.integers(0, 255, (30, 40), dtype=np.uint8)
    b = rng.integers(0, 255, (30, 40), dtype=np.uint8)
    common = dict(opening_size=3, motion_threshold=6.0, gradient_threshold=40.0)
    plain = moving_pixels(b, a, None, **common)
    assert np.array_equal(
        plain, moving_pixels(b, a, None, shift_tolerance=1.0, edge_tolerance=2.0, **common)
    )


def test_edge_tolerance_subtracts_delta_times_the_smaller_gradient() -> None:
    # A ramp of slope 4 grey/px (Prewitt 24 = 6 * 4) in both images, the present one brighter
    # by 10 everywhere: D = 10 - delta * 4. delta = 1 leaves 6, not above a threshold of 6;
    # delta = 0.5 leaves 8 > 6.
    x = np.arange(40, dtype=np.float64)
    prev = np.tile(40.0 + 4.0 * x, (30, 1)).astype(np.uint8)
    pres = prev + np.uint8(10)
    hom = _translation(1e-6)  # a warp that moves nothing measurable, but a warp
    common = dict(opening_size=1, motion_threshold=6.0, gradient_threshold=0.0)
    inner = (slice(3, -3), slice(3, -3))
    assert moving_pixels(pres, prev, hom, edge_tolerance=1.0, **common)[inner].sum() == 0
    assert moving_pixels(pres, prev, hom, edge_tolerance=0.5, **common)[inner].all()


def test_negative_tolerances_are_refused() -> None:
    img = np.zeros((20, 20), np.uint8)
    with pytest.raises(ValueError, match="shift_tolerance"):
        moving_pixels(
            img,
            img,
            None,
            opening_size=3,
            motion_threshold=6.0,
            gradient_threshold=40.0,
            shift_tolerance=-1,
        )


# --- egomotion ---------------------------------------------------------------------------------
def _texture(seed: int = 5, w: int = 320, h: int = 240) -> np.ndarray:
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, 1.0, (h // 4, w // 4)).astype(np.float32)
    img = np.clip(128 + 40 * np.kron(noise, np.ones((4, 4), np.float32)), 0, 255)
    import cv2

    return cv2.GaussianBlur(img, (0, 0), 1.2).astype(np.uint8)


@pytest.mark.parametrize("true_shift", [(0.3, -0.2), (1.6, 0.9), (-2.5, 1.5)])
def test_refinement_recovers_the_residual_translation(true_shift: tuple[float, float]) -> None:
    import cv2

    big = _texture()
    # previous = present content moved by -d: stab(x) = present(x + d) with d = -true_shift
    move = np.float32([[1, 0, true_shift[0]], [0, 1, true_shift[1]]])
    shifted = cv2.warpAffine(big, move, (320, 240), flags=cv2.INTER_LINEAR)
    present, previous = big[60:180, 80:240].copy(), shifted[60:180, 80:240].copy()
    ref = refine_homography(present, previous, None)
    assert ref.accepted
    # the refined homography maps previous to present: a shift of -true_shift
    assert ref.shift == pytest.approx((-true_shift[0], -true_shift[1]), abs=0.08)
    assert ref.homography[0, 2] == pytest.approx(-true_shift[0], abs=0.08)


def test_refinement_is_refused_on_a_flat_image_and_beyond_max_shift() -> None:
    flat = np.full((120, 160), 90, np.uint8)
    ref = refine_homography(flat, flat, None)
    assert not ref.accepted and np.array_equal(ref.homography, np.eye(3))
    big = _texture()
    present, previous = big[60:180, 80:240].copy(), big[60:180, 82:242].copy()
    ok = refine_homography(present, previous, None, max_shift=4.0)
    assert ok.accepted and ok.shift[0] == pytest.approx(2.0, abs=0.1)
    capped = refine_homography(present, previous, None, max_shift=1.0)
    assert not capped.accepted and np.array_equal(capped.homography, np.eye(3))


# --- objects and the fragment rule -------------------------------------------------------------
def test_group_objects_merges_touching_rectangles_with_pixel_weighted_means() -> None:
    seg = Segments(
        centroid=np.array([[5.0, 5.0], [12.0, 5.0], [50.0, 50.0]]),
        npix=np.array([10, 30, 5]),
        density=np.array([0.5, 0.1, 1.0]),
        rect=np.array([[0, 0, 9, 9], [12, 0, 14, 9], [48, 48, 52, 52]]),
        of_class=np.array([0, 1, 1, 2]),
    )
    # gap 1.5: 9 + 1.5 >= 12 - 1.5, so the first two are one object; the third stays alone
    g = group_objects(seg, 1.5)
    assert g.npix.tolist() == [40, 5]
    assert g.centroid[0].tolist() == [(10 * 5 + 30 * 12) / 40, 5.0]  # 10.25
    assert g.density[0] == pytest.approx((10 * 0.5 + 30 * 0.1) / 40)  # 0.2
    assert g.rect[0].tolist() == [0, 0, 14, 9]
    assert g.of_class.tolist() == [0, 0, 0, 1]
    # gap 1.4: 10.4 < 10.6, nothing merges; gap 0 is the paper (unchanged object)
    assert len(group_objects(seg, 1.4)) == 3
    assert group_objects(seg, 0.0) is seg


def test_an_objects_centroid_is_its_mean_on_a_member_else_its_largest_members() -> None:
    """Two people side by side (12 and 20 px, rectangles 2 px apart): the #pix-weighted mean
    x = (12 * 4 + 20 * 13) / 32 = 9.625 lies in neither rectangle (x 0-7 and 10-16), so
    ``member`` takes the larger one's centroid; a head over a torso (mean in the torso's
    rectangle) keeps the mean."""
    apart = Segments(
        centroid=np.array([[4.0, 10.0], [13.0, 12.0]]),
        npix=np.array([12, 20]),
        density=np.array([0.5, 0.5]),
        rect=np.array([[0, 0, 7, 20], [10, 0, 16, 24]]),
        of_class=np.array([0, 1]),
    )
    assert group_objects(apart, 2.0).centroid[0].tolist() == [9.625, (12 * 10 + 20 * 12) / 32]
    assert group_objects(apart, 2.0, centroid="member").centroid[0].tolist() == [13.0, 12.0]
    assert group_objects(apart, 2.0, centroid="largest").centroid[0].tolist() == [13.0, 12.0]
    person = Segments(
        centroid=np.array([[10.0, 3.0], [10.0, 14.0]]),  # head 8 px, torso 40 px
        npix=np.array([8, 40]),
        density=np.array([0.5, 0.5]),
        rect=np.array([[8, 0, 12, 5], [5, 7, 15, 22]]),
        of_class=np.array([0, 1]),
    )
    mean_y = (8 * 3 + 40 * 14) / 48  # 12.17, inside the torso's rectangle (y 7-22)
    assert group_objects(person, 2.0, centroid="member").centroid[0].tolist() == [10.0, mean_y]
    assert group_objects(person, 2.0, centroid="largest").centroid[0].tolist() == [10.0, 14.0]
    assert Params().object_centroid == "member"
    assert Params.preset("paper").object_centroid == "mean"


def test_group_objects_is_transitive() -> None:
    # a-b touch and b-c touch, a-c do not: one object of three
    rect = np.array([[0, 0, 4, 4], [6, 0, 10, 4], [12, 0, 16, 4]])
    seg = Segments(np.zeros((3, 2)), np.ones(3, np.int64), np.ones(3), rect, np.arange(3))
    assert len(group_objects(seg, 1.0)) == 1


def test_pieces_of_the_tracked_target() -> None:
    tracked = (10, 10, 20, 30)
    others = [(22, 10, 25, 12), (25, 10, 30, 12), (0, 0, 5, 5), (12, 12, 14, 14)]
    # gap 1: 20 + 1 >= 22 - 1 touches; 25 - 1 > 21 does not; far away; inside
    assert pieces_of(tracked, others, 1.0) == [True, False, False, True]


# --- engine: difference span and the paper preset ----------------------------------------------
def _frames(n: int, w: int = 64, h: int = 48) -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    return [rng.integers(0, 255, (h, w), dtype=np.uint8) for _ in range(n)]


@pytest.mark.parametrize(("fps", "frames_back"), [(25.0, 2), (10.0, 1), (50.0, 3)])
def test_difference_span_picks_the_newest_reference_at_least_that_old(
    fps: float, frames_back: int
) -> None:
    # span 0.06 s: at 25 fps the reference is 2 frames (0.08 s) old, at 10 fps 1 frame
    # (0.1 s), at 50 fps 3 frames (0.06 s)
    tr = Tracker(Params(difference_span=0.06))
    imgs = _frames(8)
    for k, img in enumerate(imgs):
        tr.step(img, img, head=HeadState(), t=k / fps)
        if k >= 4:
            assert tr._refs.current.t == pytest.approx((k + 1 - frames_back) / fps)


def test_preset_paper_switches_every_extension_off() -> None:
    paper = Params.preset("paper")
    assert paper.stabilisation == "encoders"
    assert paper.shift_tolerance == 0.0 and paper.edge_tolerance == 0.0
    assert paper.object_gap == 0.0 and paper.difference_span == 0.0
    assert paper.fragment_rule is False
    assert paper.overlap_continuation is False and paper.home_after == 0.0
    # the identity rules are off by default as in the paper (preset identity has them)
    assert paper.memory_s == 0.0 and paper.overlap_association is False
    assert paper.absorb_fragments is False and paper.size_gate == 0.0
    assert paper.remnant_ratio == 0.0 and paper.reid_on_confirm is False
    assert paper.held_pursuit is False and Params().held_pursuit is True
    assert paper.return_inhibition == 0.0
    defaults = Params()
    assert all(getattr(defaults, k) != v for k, v in PAPER.items())


# --- the tracked target continued by overlap --------------------------------------------------
def test_predicted_rect_carries_the_box_by_the_head_and_the_target_velocity() -> None:
    # the head's rotation shifts the image 4 px right, the target moves 10 px/s down for 0.2 s
    got = predicted_rect((10.0, 20.0, 30.0, 40.0), _translation(4.0), (0.0, 10.0), 0.2)
    assert got == pytest.approx((14.0, 22.0, 34.0, 42.0))
    assert predicted_rect((0.0, 0.0, 9.0, 9.0), None, (5.0, 0.0), 1.0) == (5.0, 0.0, 14.0, 9.0)


def test_overlap_partner_takes_the_largest_intersection_among_the_candidates() -> None:
    pred = (10.0, 10.0, 19.0, 19.0)  # 10 x 10 pixels
    rects = [(0.0, 0.0, 11.0, 11.0), (15.0, 12.0, 40.0, 30.0), (18.0, 18.0, 25.0, 25.0)]
    # intersections: 2 x 2 = 4, 5 x 8 = 40, 2 x 2 = 4
    assert overlap_partner(pred, rects, [0, 1, 2]) == 1
    assert overlap_partner(pred, rects, [0, 2]) == 0  # ties go to the first
    assert overlap_partner(pred, [(20.0, 20.0, 30.0, 30.0)], [0]) is None  # touching is not


# --- homing after a static search --------------------------------------------------------------
def test_homing_returns_the_increments_home_after_the_delay_only() -> None:
    home = HeadState(tilt=0.0, verg_dom=0.02, verg_nondom=-0.02)
    head = HeadState(tilt=0.3, verg_dom=-0.1, verg_nondom=0.05)
    assert homing(head, home, 3.0, 3.0, HOME_TOLERANCE) == pytest.approx((-0.3, 0.12, -0.07))
    assert homing(head, home, 2.9, 3.0, HOME_TOLERANCE) is None  # not yet
    assert homing(head, home, 100.0, 0.0, HOME_TOLERANCE) is None  # 0: never (the paper)
    near = HeadState(tilt=0.005, verg_dom=0.02, verg_nondom=-0.02)  # 0.29 deg off: home
    assert homing(near, home, 10.0, 3.0, HOME_TOLERANCE) is None


def test_the_tracker_sends_the_head_home_after_home_after_seconds_of_static_search() -> None:
    img = _frames(1)[0]
    tr = Tracker(Params(home_after=2.0))
    away = HeadState(tilt=0.1, verg_dom=-0.05, verg_nondom=-0.04)
    home = HeadState()
    tr.step(img, img, head=home, t=0.0)  # where the head starts is home
    head, sent = away, []
    for k in range(1, 80):
        cmd = tr.step(img, img, head=head, t=k / 10.0).command
        if cmd.kind == "position":
            sent.append((k / 10.0, cmd))
            head = home if len(sent) == 2 else head  # the head obeys the second command only
    # nothing moves: static search from t = 0, home at 2.0 s; the head did not go, so again
    # 2 s after the reference frame that follows a ballistic motion (2.1 s); then it is home
    assert [t for t, _ in sent] == pytest.approx([2.0, 4.2])
    for _, cmd in sent:
        assert (cmd.tilt, cmd.verg_dom, cmd.verg_nondom) == pytest.approx((-0.1, 0.05, 0.04))
    paper = Tracker(Params.preset("paper"))
    paper.step(img, img, head=HeadState(), t=0.0)
    kinds = {paper.step(img, img, head=away, t=k / 10.0).command.kind for k in range(1, 60)}
    assert "position" not in kinds


def test_go_home_sends_the_head_to_the_centre_at_the_next_step_and_releases_attention() -> None:
    img = _frames(1)[0]
    tr = Tracker(Params(home_after=0.0))  # no automatic homing: only the operator's command
    away = HeadState(tilt=0.1, verg_dom=-0.05, verg_nondom=0.03)
    tr.step(img, img, head=away, t=0.0)
    tr.attend(7)
    assert tr.step(img, img, head=away, t=0.1).command.kind != "position"
    tr.go_home()
    res = tr.step(img, img, head=away, t=0.2)
    assert res.motion == "ballistic" and res.command.kind == "position"
    assert (res.command.tilt, res.command.verg_dom, res.command.verg_nondom) == pytest.approx(
        (-0.1, 0.05, -0.03)
    )
    assert tr.attending is None and tr.state.entries == []
    # once: the next steps do not command it again
    assert tr.step(img, img, head=away, t=0.3).command.kind != "position"
    # at home already: a stop, and static search there
    tr.go_home()
    res = tr.step(img, img, head=HeadState(tilt=0.004), t=0.4)
    assert (res.motion, res.command.kind) == ("static_search", "stop")


def test_the_head_returns_home_within_home_after_once_its_targets_are_lost() -> None:
    """Scenario B at 25 fps, closed loop: the head follows a target away from the centre, then
    the world's objects vanish (every target lost); the head waits in static search and is
    home (every axis within 0.5 deg of zero) within ``home_after`` + 1 s."""
    from app.loop import ThreadRunner
    from tracker.sim import Simulator

    p = Params.preset("25fps")
    sim = Simulator("B", fps=25.0, seed=1, duration=60.0)
    runner = ThreadRunner(sim, params=p, realtime=False, max_frames=None)

    def off_centre_deg(snap) -> float:
        h = snap.result.head
        return math.degrees(max(abs(h.tilt), abs(h.verg_dom), abs(h.verg_nondom)))

    snap = runner.step_once()
    while off_centre_deg(snap) < 3.0 or snap.result.tracked_id is None:
        snap = runner.step_once()
        assert snap.frame.t < 30.0, "the head never left the centre"
    sim.scene.objects = []  # every target is lost from the next frame on
    lost_t = snap.frame.t
    away_at_home_after = None
    while off_centre_deg(snap) > math.degrees(HOME_TOLERANCE):
        snap = runner.step_once()
        if away_at_home_after is None and snap.frame.t >= lost_t + p.home_after - 0.3:
            away_at_home_after = off_centre_deg(snap)
        assert snap.frame.t <= lost_t + p.home_after + 1.0, "not home in time"
    assert p.home_after == 3.0
    assert away_at_home_after is not None and away_at_home_after >= 2.0  # it waited
