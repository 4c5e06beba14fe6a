"""The semi-global matcher (``disparity_matcher = "semiglobal"``, :mod:`tracker.semiglobal`):
the cost volume and the path recursion hand-computed, the map and its checks on synthetic
pairs, the vote, and its figures on the Middlebury motorcycle pair and the simulator."""

from __future__ import annotations

import numpy as np
import pytest
from test_census import _shifted, _texture

from app.stereo_eval import evaluate, grid_points
from tracker import Params
from tracker.census import CENSUS_BITS, _vertex
from tracker.geometry import image_centre
from tracker.registration import image_range, pyramid, register_with
from tracker.semiglobal import aggregate, cost_volume, disparity_map, vote

SETTINGS = {"p1": Params().sgm_p1, "p2": Params().sgm_p2, "uniqueness": 0.95, "lr_tolerance": 1.0}


def test_the_cost_volume_is_the_hamming_distance_hand_computed() -> None:
    a = np.array([[0b1011, 0b0001, 0b1111]], np.uint64)
    b = np.array([[0b0011, 0b1110, 0b0000]], np.uint64)
    got = cost_volume(a, b, -1, 1)  # disparities -1, 0, +1: column x + d of b
    assert got.shape == (1, 3, 3)
    # x = 0: d = -1 lands off the image (the most a cost can be), d = 0: 1011 ^ 0011, one
    # bit; d = +1: 1011 ^ 1110 = 0101, two
    np.testing.assert_array_equal(got[0, 0], [CENSUS_BITS, 1, 2])
    # x = 1 (0001): against 0011 one bit, 1110 four, 0000 one
    np.testing.assert_array_equal(got[0, 1], [1, 4, 1])
    # x = 2 (1111): against 1110 one bit, 0000 four, off the image
    np.testing.assert_array_equal(got[0, 2], [1, 4, CENSUS_BITS])


def test_the_paths_add_up_hand_computed() -> None:
    """One row of two pixels, three disparities, P1 = 1, P2 = 3, no grey step. From the left
    (direction (0, 1)): L(0) = C(0) = [0, 5, 5]; L(1) = C(1) + min(L(0)[k], L(0)[k +/- 1] + 1,
    min L(0) + 3) - min L(0) = [5 + 0, 0 + 1, 5 + 3] = [5, 1, 8]. From the right: L(1) = C(1)
    = [5, 0, 5]; L(0) = [0 + 1, 5 + 0, 5 + 1] = [1, 5, 6]. The other six directions have no
    pixel before on a single row: each adds C. Sums: [0 + 1 + 0, 5 + 5 + 30, 5 + 6 + 30] =
    [1, 40, 41] and [5 + 5 + 30, 1 + 0 + 0, 8 + 5 + 30] = [40, 1, 43]."""
    cost = np.array([[[0, 5, 5], [5, 0, 5]]], np.float32)
    image = np.zeros((1, 2), np.float32)
    got = aggregate(cost, image, 1.0, 3.0)
    np.testing.assert_allclose(got[0], [[1, 40, 41], [40, 1, 43]])
    # a grey step of P2_GREY_SCALE (8) halves P2 along the row (not below P1): from the left
    # L(1)[2] = 5 + min(5, 5 + 1, 0 + 1.5) = 6.5, and from the right L(0)[2] = 5 + 1 = 6
    stepped = aggregate(cost, np.array([[0.0, 8.0]], np.float32), 1.0, 3.0)
    assert stepped[0, 1, 2] == pytest.approx(6.5 + 5 + 30)
    assert stepped[0, 0, 2] == pytest.approx(6.0 + 5 + 30)


def _paths_by_recursion(cost, image, p1, p2):
    """Hirschmüller's recursion written out per direction and pixel, without buffers."""
    from tracker.semiglobal import DIRECTIONS, P2_GREY_SCALE

    h, w, n = cost.shape
    total = np.zeros((h, w, n))
    for dy, dx in DIRECTIONS:
        memo: dict[tuple[int, int], np.ndarray] = {}

        def path(y: int, x: int, dy: int = dy, dx: int = dx, memo=memo) -> np.ndarray:
            if (y, x) in memo:
                return memo[(y, x)]
            py, px = y - dy, x - dx
            if not (0 <= py < h and 0 <= px < w):
                out = cost[y, x].astype(float)
            else:
                prev = path(py, px)
                jump = max(p1, p2 / (1.0 + abs(image[y, x] - image[py, px]) / P2_GREY_SCALE))
                shifted = [
                    min([prev[k], *(prev[j] + p1 for j in (k - 1, k + 1) if 0 <= j < n)])
                    for k in range(n)
                ]
                shifted = np.minimum(shifted, prev.min() + jump)
                out = cost[y, x] + shifted - prev.min()
            memo[(y, x)] = out
            return out

        for y in range(h):
            for x in range(w):
                total[y, x] += path(y, x)
    return total


def test_the_eight_paths_agree_with_the_recursion_written_out() -> None:
    """On a random 5 x 6 volume of 4 disparities with grey steps, the compiled buffers (rows
    before, reversed scans, diagonals) give the recursion's sums."""
    rng = np.random.default_rng(11)
    cost = rng.integers(0, 49, (5, 6, 4)).astype(np.uint8)
    image = rng.integers(0, 40, (5, 6)).astype(np.float32)
    np.testing.assert_allclose(
        aggregate(cost, image, 4.0, 32.0), _paths_by_recursion(cost, image, 4.0, 32.0), rtol=1e-5
    )


def test_the_map_checks_hand_computed() -> None:
    """Aggregated costs of one row, 4 pixels, disparities -1, 0, +1 (index k = d + 1):
    x = 0 is least at d = -1, off the non-dominant image: void. x = 1 is least at d = 0, and
    the non-dominant pixel 1 is least from it (the pixels landing there cost 3, 2, 9): d = 0.
    x = 2 is least at +1, but the non-dominant pixel 3 is least from x = 3 at d = 0 (cost 0
    against 1): the left-right check voids it at a tolerance of 0.5 px. x = 3 is least at 0
    with neighbours 4 and 0.1: the parabola's vertex 0.5 (4 - 0.1) / 4.1 = 0.476 px."""
    from tracker.semiglobal import _checked

    total = np.array([[[0, 5, 9], [9, 2, 9], [3, 9, 1], [4, 0, 0.1]]], np.float32)
    got = _checked(total, -1, 0.95, 0.5)
    assert np.isnan(got[0, 0]) and got[0, 1] == 0.0 and np.isnan(got[0, 2])
    assert got[0, 3] == pytest.approx(0.5 * 3.9 / 4.1, abs=1e-6)
    assert _checked(total, -1, 0.95, 1.0)[0, 2] == 1.0  # within 1 px: kept
    # uniqueness: the least (1) against the least over 1 px away (1.02): void at 0.95, kept
    # at 1 (off)
    flat = np.array([[[1.0, 5.0, 5.0, 1.02]]], np.float32)
    assert np.isnan(_checked(flat, 0, 0.95, 1.0)[0, 0])
    assert _checked(flat, 0, 1.0, 1.0)[0, 0] == 0.0


def _checked_written_out(total, d_lo, uniqueness, lr_tolerance):
    """Item 3 of the module docstring as a search: per non-dominant pixel, its disparities
    in rising order, the first least finite cost kept (-1 where none)."""
    h, w, n = total.shape
    out = np.full((h, w), np.nan)
    for y in range(h):
        back = []
        for xb in range(w):
            ks = [k for k in range(n) if 0 <= xb - d_lo - k < w]
            ks = [k for k in ks if np.isfinite(total[y, xb - d_lo - k, k])]
            back.append(min(ks, key=lambda k, xb=xb: total[y, xb - d_lo - k, k], default=-1))
        for x in range(w):
            row = total[y, x]
            kb = int(np.argmin(row))
            xb = x + d_lo + kb
            rival = min((row[k] for k in range(n) if abs(k - kb) > 1), default=np.inf)
            if not 0 <= xb < w or not row[kb] <= uniqueness * rival:
                continue
            if lr_tolerance > 0 and abs(back[xb] - kb) > lr_tolerance:
                continue
            sub = _vertex(row[kb - 1], row[kb], row[kb + 1]) if 0 < kb < n - 1 else 0.0
            out[y, x] = d_lo + kb + sub
    return out


@pytest.mark.parametrize(
    ("seed", "d_lo", "n", "top"),
    [(3, -5, 9, 5), (4, -5, 9, 48), (5, 3, 9, 5), (6, -12, 25, 5), (7, 0, 1, 5), (8, -1, 2, 5)],
)
@pytest.mark.parametrize("lr_tolerance", [0.0, 0.5, 1.0])
def test_the_map_checks_are_the_search_written_out(seed, d_lo, n, top, lr_tolerance) -> None:
    """The checks visit the volume in its memory order; on random volumes of whole costs
    below ``top`` (small: many ties, which the non-dominant map must give to the least
    disparity), with ranges that run off the image's left (d_lo < 0) and right (d_lo + n - 1
    > 0) edges, and one or two disparities, they give the map of the search written out,
    pixel for pixel."""
    from tracker.semiglobal import _checked

    rng = np.random.default_rng(seed)
    total = rng.integers(0, top, (4, 23, n)).astype(np.float32)
    want = _checked_written_out(total, d_lo, 0.95, lr_tolerance)
    np.testing.assert_array_equal(_checked(total, d_lo, 0.95, lr_tolerance), want)
    if n > 2:  # the checks keep some and void others
        assert np.isfinite(want).sum() > 5 and np.isnan(want).sum() > 5


def test_the_map_checks_of_infinite_costs() -> None:
    """A non-dominant column reached only through infinite costs has no least: at 0.5 px of
    tolerance the pixels landing there are void (a float64 volume, too)."""
    from tracker.semiglobal import _checked

    total = np.full((1, 5, 1), np.inf)
    assert np.isnan(_checked(total, 0, 2.0, 0.5)).all()
    total[0, 2, 0] = 1.0
    got = _checked(total, 0, 2.0, 0.5)
    assert got[0, 2] == 0.0 and np.isnan(got[0, [0, 1, 3, 4]]).all()


@pytest.mark.parametrize("dx", [-7.0, -12.5, 3.0])
def test_the_map_of_a_shifted_texture_is_its_shift(dx) -> None:
    dom = _texture(seed=4)
    nondom = _shifted(dom, dx, 0.0)
    disp, cost = disparity_map(dom, nondom, (-24, 8), **SETTINGS)
    assert cost.shape == (120, 160, 33)
    inner = disp[10:-10, 20:-20]
    # measured: all within 1 px, the median error 0.02-0.1 px (a half-pixel shift's parabola
    # leans toward the whole pixel, up to 0.75 px)
    assert np.mean(np.abs(inner - dx) <= 1.0) >= 0.99
    assert np.nanmedian(np.abs(inner - dx)) <= 0.25
    # columns whose match falls off the non-dominant image: the least cost there lies off it
    # or registers back elsewhere, void (measured 94-98 %; the reflected border of the moved
    # image matches a few)
    off = slice(0, int(-dx) - 1) if dx < 0 else slice(160 - int(dx) + 1, 160)
    assert np.isnan(disp[:, off]).mean() >= 0.9


def test_a_repetitive_texture_is_resolved_from_the_border_right_or_wrong() -> None:
    """Stripes of an 8 px period: along a row every 8th disparity costs alike, and the
    uniqueness test alone would void them all. The paths bring in the image border, where
    the range is cut short and fewer candidates remain. With the defaults (disparities -36 to
    +8) the points registered are right at shifts of -3, -5 and -10 px (measured: half void,
    none wrong). That is the border's luck, not a check: with a reach of 24 px (-24 to +8) a
    shift of -10 leaves the border two candidates (-10 and -18), and a fifth of the points
    registered take -18 (measured: 38 % void, 20 % of the rest wrong). The census matcher,
    which registers each point alone, voids 90 % of them and is never wrong."""
    xs = np.arange(160, dtype=np.float32)
    stripes = np.tile(128 + 80 * np.sin(2 * np.pi * xs / 8.0), (120, 1)).astype(np.float32)
    pts = [(x, y) for x in range(30, 131, 5) for y in range(20, 101, 10)]

    def shares(params: Params, shift: float) -> tuple[float, float]:
        moved = _shifted(stripes, shift, 0.0)
        got = register_with(params, pyramid(stripes), pyramid(moved), pts)
        ds = np.array([g.d for g in got if g is not None])
        return 1.0 - ds.size / len(pts), float(np.mean(np.abs(ds - shift) > 1.0))

    sgm = Params(disparity_matcher="semiglobal")
    for shift in (-3.0, -5.0, -10.0):
        void, wrong = shares(sgm, shift)
        assert 0.3 <= void <= 0.7 and wrong == 0.0, (shift, void, wrong)
    void, wrong = shares(sgm.replace(sgm_reach=24.0), -10.0)
    assert 0.25 <= void <= 0.6 and 0.05 <= wrong <= 0.3
    void, wrong = shares(Params(disparity_matcher="census"), -10.0)
    assert void >= 0.85 and wrong == 0.0
    dom = _texture(seed=5)
    disp, _ = disparity_map(dom, _shifted(dom, -5.0, 0.0), (-24, 8), **SETTINGS)
    assert np.isnan(disp[:, 30:-30]).mean() <= 0.02


def test_the_vote_follows_the_neighbours_like_the_point() -> None:
    """Map: -3 px on the left half of an 11 x 11 neighbourhood (columns 0-5, the point's
    own among them), -10 on the right half. On a flat image every neighbour is alike and only
    nearness weighs: the halves hold 0.56 and 0.44 of the weight, neither the agreement of
    0.6: void. Where the right half is 100 grey levels brighter its weights are
    e^-10 of the left's: the point on the left takes -3, agreed by nearly the whole weight."""
    disp = np.full((11, 11), -3.0)
    disp[:, 6:] = -10.0
    flat = np.full((11, 11), 100.0, np.float32)
    assert vote(disp, flat, 5, 5, gamma=10.0, agreement=0.6) is None
    sided = flat.copy()
    sided[:, 6:] = 200.0
    assert vote(disp, sided, 5, 5, gamma=10.0, agreement=0.6) == -3.0
    assert vote(disp, sided, 5, 5, gamma=10.0, agreement=0.99) == -3.0
    # void pixels count against the agreement: half the point's side void, and its share of
    # the whole neighbourhood's weight falls below 0.6
    holed = disp.copy()
    holed[:6, :6] = np.nan
    assert vote(holed, sided, 5, 5, gamma=10.0, agreement=0.6) is None
    assert vote(holed, sided, 5, 5, gamma=10.0, agreement=0.3) == -3.0


def test_the_image_range_is_the_fixable_one_within_the_reach() -> None:
    """At 160 px the head fixates, at some column, disparities from about -159 (the nearest
    fixation at the right border) to +8 (2 degrees of divergence); the reach cuts the near
    side at -36. Scaled to 640 px the reach grows fourfold (-144) and the far side to +34."""
    p = Params()
    assert image_range(0.0, p, 160, image_centre(160, 120)[0]) == (-36, 8)
    q = p.scaled_to(640)
    assert image_range(0.0, q, 640, image_centre(640, 480)[0]) == (-144, 34)
    assert image_range(0.0, p.replace(sgm_reach=100.0), 160, 79.5)[0] == -100


def test_the_paper_preset_keeps_the_pyramid_and_no_point_makes_no_map(monkeypatch) -> None:
    assert Params.preset("paper").disparity_matcher == "pyramid"
    p = Params(disparity_matcher="semiglobal")
    dom = _texture(seed=6)
    import tracker.registration as registration

    def no_map(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        raise AssertionError("a map was built")

    with monkeypatch.context() as m:
        m.setattr(registration, "disparity_map", no_map)
        flat = np.full((120, 160), 90.0, np.float32)
        assert register_with(p, pyramid(dom), pyramid(dom), []) == []
        # off the image, and below the pattern floor: no point to register
        assert register_with(p, pyramid(flat), pyramid(flat), [(80.0, 60.0), (-5.0, 9.0)]) == [
            None,
            None,
        ]
    got = register_with(p, pyramid(dom), pyramid(_shifted(dom, -6.0, 0.0)), [(80.0, 60.0)])
    assert got[0] is not None and got[0].d == pytest.approx(-6.0, abs=0.2) and got[0].e == 0.0
    assert got[0].peak > 0.9 and got[0].curvature > 0.0


def test_a_vote_landing_off_the_non_dominant_image_is_void() -> None:
    """At column 5 of a texture moved by -6 px the point's own match lies off the image; its
    neighbours further right vote -5.8, which lands at column -0.8: void (it had come back
    with the off-image cost, similarity 0)."""
    dom = _texture(seed=4)
    p = Params(disparity_matcher="semiglobal")
    moved = pyramid(_shifted(dom, -6.0, 0.0))
    near_border, inside = register_with(p, pyramid(dom), moved, [(5.0, 30.0), (40.0, 30.0)])
    assert near_border is None
    assert inside is not None and inside.d == pytest.approx(-6.0, abs=0.2)


@pytest.mark.parametrize("width", [160, 320, 640])
def test_on_the_motorcycle_semiglobal_is_right_or_void_more_often(width) -> None:
    """Measured (within 1 px / gross / void, %): 92.5 / 4.9 / 13.7 at 160 px, 94.7 / 3.8 /
    15.1 at 320, 94.9 / 3.5 / 15.3 at 640; census 93.7 / 3.9 / 21.4, 93.5 / 4.8 / 22.0, 92.3 /
    4.4 / 29.1. Issue 10's within 1 px goal holds at each width, its void goal at 160 px (320:
    125 of 829 void, 1 point over; 640: 374 of 2439, 9 over), its gross one (3 %) at none."""
    from test_stereo_eval import _motorcycle

    case = _motorcycle(width)
    pts = grid_points(case.left, case.truth)
    sgm = evaluate(case, Params(disparity_matcher="semiglobal"), pts)
    census = evaluate(case, Params(disparity_matcher="census"), pts)
    assert sgm["within_1px"] >= 0.92
    assert sgm["void"] <= {160: 0.15, 320: 0.152, 640: 0.155}[width]
    assert sgm["gross"] <= 0.055
    assert sgm["void"] < census["void"] - 0.06
    if width > 160:
        assert sgm["within_1px"] > census["within_1px"] and sgm["gross"] < census["gross"]


def test_semiglobal_registrations_of_the_simulated_pairs_are_right_or_void() -> None:
    """Visible part centres of scenarios A-D, one frame a second for 30 s: measured 136 of
    136 within 1 px, none void (with a reach of 24 px, 21 void: their disparities lay beyond
    it)."""
    from test_closed_loop import _matcher_counts

    c = _matcher_counts(Params(disparity_matcher="semiglobal"))
    assert c["total"] >= 130
    assert c["right"] >= 0.95 * (c["total"] - c["void"]) and c["void"] <= 0.05 * c["total"]
