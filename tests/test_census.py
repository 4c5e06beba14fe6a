"""The census matcher (``disparity_matcher = "census"``, :mod:`tracker.census`): the transform
hand-computed, the search on synthetic pairs, its checks, and its figures on the Middlebury
motorcycle pair and the simulator against the paper's pyramid."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from app.stereo_eval import evaluate, grid_points
from tracker import Params
from tracker.census import CENSUS_BITS, LazyCensus, census_match, census_transform
from tracker.registration import disparity_range

_P = Params()
SETTINGS = {
    "band_rows": _P.band_rows,
    "support": _P.census_support,
    "gamma": _P.census_gamma,
    "uniqueness": _P.census_uniqueness,
    "lr_tolerance": _P.lr_tolerance,
}


def _bits(v: int) -> int:
    return bin(int(v)).count("1")


def test_the_census_code_of_a_ramp_hand_computed() -> None:
    img = np.arange(49, dtype=np.float32).reshape(7, 7)
    codes = census_transform(img)
    assert CENSUS_BITS == 48
    # the centre (value 24): the 24 pixels before it in row-major order are darker, bits 0-23
    assert int(codes[3, 3]) == 2**24 - 1
    # the corner (0, 0) is the darkest pixel: no bit
    assert int(codes[0, 0]) == 0
    # the corner (6, 6), 48: the border is replicated, so the 15 samples at offsets (i, j) >= 0
    # (the centre skipped) are itself, not darker; the other 33 are
    assert _bits(codes[6, 6]) == 33


def test_the_lazy_transform_computes_the_rows_asked_and_equals_the_whole() -> None:
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (40, 30)).astype(np.float32)
    lazy = LazyCensus(img)
    part = lazy.rows(10, 14).copy()
    assert lazy.done.sum() == 5 and not part[9].any() and part[10:15].any()
    np.testing.assert_array_equal(lazy.rows(-5, 100), census_transform(img))


def _texture(h: int = 120, w: int = 160, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    noise = rng.normal(128, 60, (h, w)).astype(np.float32)
    return np.clip(cv2.GaussianBlur(noise, (0, 0), 1.2), 0, 255).astype(np.float32)


def _shifted(img: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """The image moved by (dx, dy) px: a point (x, y) of ``img`` appears at (x + dx, y + dy)."""
    m = np.float32([[1, 0, dx], [0, 1, dy]])
    h, w = img.shape
    return cv2.warpAffine(img, m, (w, h), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)


def _match(dom: np.ndarray, nondom: np.ndarray, x: int, y: int, **changes):
    s = {**SETTINGS, **changes}
    return census_match(
        census_transform(dom),
        census_transform(nondom),
        dom,
        nondom,
        x,
        y,
        d_range=(-40, 10),
        **s,
    )


@pytest.mark.parametrize(("dx", "dy"), [(-7.0, 2.0), (-12.0, -3.0), (4.0, 0.0)])
def test_the_search_finds_a_whole_pixel_shift_with_its_vertical_part(dx, dy) -> None:
    dom = _texture()
    nondom = _shifted(dom, dx, dy)
    for x, y in ((60, 50), (90, 70), (75, 40)):
        got = _match(dom, nondom, x, y)
        assert got.d == pytest.approx(dx, abs=0.2) and got.e == pytest.approx(dy, abs=0.2)
        assert got.peak > 0.95 and got.curvature > 0.0  # a clear, sharp minimum


def test_the_parabola_refines_a_half_pixel_shift() -> None:
    dom = _texture(seed=1)
    nondom = _shifted(dom, -9.5, 0.0)
    got = [_match(dom, nondom, x, y) for x, y in ((50, 40), (80, 60), (110, 80), (70, 90))]
    errors = [abs(g.d + 9.5) for g in got if g is not None]
    assert len(errors) == 4 and max(errors) <= 0.3


def test_a_repetitive_texture_is_void_and_a_texture_is_not() -> None:
    xs = np.arange(160, dtype=np.float32)
    stripes = np.tile(128 + 80 * np.sin(2 * np.pi * xs / 8.0), (120, 1)).astype(np.float32)
    # a period of 8 px: every column 8 px apart is as good a match; the uniqueness test alone
    # (no left-right check) voids it, even at 1 (ties only)
    moved = _shifted(stripes, -5.0, 0.0)
    assert _match(stripes, moved, 80, 60, lr_tolerance=0.0) is None
    assert _match(stripes, moved, 80, 60, lr_tolerance=0.0, uniqueness=1.0) is None
    dom = _texture(seed=2)
    assert _match(dom, _shifted(dom, -5.0, 0.0), 80, 60, lr_tolerance=0.0) is not None


def test_the_pruned_search_decides_as_the_whole_table_does() -> None:
    """Candidates left at inf once their partial sum passes the bound change neither the
    best, nor the uniqueness test's verdict, nor the parabola, against every cost computed
    (random textures, shifts and points; slack 1 / 0.9 and 1)."""
    from tracker.census import _best, _costs

    rng = np.random.default_rng(7)
    for trial in range(40):
        dom = _texture(seed=100 + trial)
        nondom = _shifted(dom, float(rng.uniform(-30, 5)), float(rng.integers(-2, 3)))
        nondom = nondom + rng.normal(0, 6, nondom.shape).astype(np.float32)
        ca, cb = census_transform(dom), census_transform(nondom)
        x, y = int(rng.integers(40, 120)), int(rng.integers(20, 100))
        for slack in (1 / 0.9, 1.0):
            whole = _best(_costs(ca, cb, dom, x, y, -40, 7, -6, 6, 3, 10.0, np.inf), -40, -6)
            pruned = _best(_costs(ca, cb, dom, x, y, -40, 7, -6, 6, 3, 10.0, slack), -40, -6)
            assert pruned[:6] == whole[:6]  # found, d, e, sub-pixel d and e, best cost
            assert (pruned[5] <= pruned[6] / slack) == (whole[5] <= whole[6] / slack)
            assert pruned[7] == whole[7]  # the curvature


def test_the_left_right_check_voids_a_match_that_registers_back_elsewhere() -> None:
    # a 15 x 15 patch twice on the dominant image (about columns 87 and 107) and once on the
    # other (about 87): from the copy at 107 the match is unique, d = -20; registering back
    # from it, the copy at 87 (d = 0, first in the search's order) is as good, 20 px from
    # where the search started
    dom = _texture(seed=4)
    patch = dom[50:65, 100:115].copy()
    dom[50:65, 80:95] = patch
    nondom = _texture(seed=5)
    nondom[50:65, 80:95] = patch
    codes = census_transform(dom), census_transform(nondom)

    def match(lr_tolerance: float):
        s = {**SETTINGS, "lr_tolerance": lr_tolerance}
        return census_match(*codes, dom, nondom, 107, 57, d_range=(-60, 10), **s)

    unchecked = match(0.0)
    assert unchecked is not None and unchecked.d == pytest.approx(-20.0, abs=0.3)
    assert match(1.0) is None


def test_the_disparity_range_is_what_the_head_can_fixate_hand_computed() -> None:
    from tracker.geometry import fixation_vergence

    p = Params()  # f_u 221.8, converging up to 30 deg, diverging up to 2 deg
    near = math.ceil(-221.8 * math.tan(math.radians(30.0)))  # -128.06 -> -128
    far = math.floor(221.8 * math.tan(math.radians(2.0)))  # 7.75 -> 7
    assert disparity_range(140, 0.0, 0.0, p, 160) == (near, far) == (-128, 7)
    # the image's columns bound it too: at x = 50 no match lies left of column 0
    assert disparity_range(50, 0.0, 0.0, p, 160) == (-50, 7)
    assert disparity_range(157, 0.0, 0.0, p, 160) == (-128, 2)
    # off the centre (e_x = 40 px) and converged by 10 deg, at x = 80 (the image allows
    # -80..79): the ends are the last whole disparities whose fixation lies within -30..+2
    # deg, by fixation_vergence itself (-78 and 50)
    rel = math.radians(-10.0)
    lo, hi = disparity_range(80, 40.0, rel, p, 160)
    assert (lo, hi) == (-78, 50)
    bounds = (math.radians(-30.0), math.radians(2.0))

    def inside(d: float) -> bool:
        return bounds[0] <= fixation_vergence(rel, 40.0, d, 221.8) <= bounds[1]

    assert inside(lo) and not inside(lo - 1) and inside(hi) and not inside(hi + 1)
    assert lo == math.ceil(221.8 * math.tan(math.radians(-20.0) + math.atan(40 / 221.8)) - 40)
    assert hi == math.floor(221.8 * math.tan(math.radians(12.0) + math.atan(40 / 221.8)) - 40)


@pytest.mark.parametrize("width", [160, 320, 640])
def test_on_the_motorcycle_census_beats_the_pyramid_where_it_falls_short(width) -> None:
    """Measured (within 1 px / gross / void, %): census 93.7 / 3.9 / 21.4 at 160 px, 93.5 /
    4.8 / 22.0 at 320, 92.3 / 4.4 / 29.1 at 640; the pyramid 90.0 / 5.5 / 23.3, 89.4 / 7.2 /
    31.7, 86.6 / 8.7 / 43.3. Neither meets issue 10's 92 / 3 / 15."""
    from test_stereo_eval import _motorcycle

    case = _motorcycle(width)
    pts = grid_points(case.left, case.truth)
    census = evaluate(case, Params(disparity_matcher="census"), pts)
    paper = evaluate(case, Params(), pts)
    assert census["within_1px"] >= 0.91 and census["void"] <= 0.30
    assert census["gross"] <= 0.065
    assert census["within_1px"] > paper["within_1px"] and census["void"] < paper["void"]
    if width > 160:
        assert census["gross"] < paper["gross"] - 0.02 and census["void"] < paper["void"] - 0.09


def test_census_registrations_of_the_simulated_pairs_are_right() -> None:
    """Visible part centres of scenarios A-D, one frame a second for 30 s: measured 136 of
    136 within 1 px, none void (the pyramid with its checks: all right, 11 % void)."""
    from test_closed_loop import _matcher_counts

    c = _matcher_counts(Params(disparity_matcher="census"))
    assert c["total"] >= 130
    assert c["void"] <= 1 and c["right"] >= c["total"] - c["void"] - 1
