"""Unit tests of the tracker's stages against hand-computed numbers (SPEC.md sections 1-9).

Every expected value is worked out in the test from first principles (by hand, written in
the comments) or by a direct numpy loop written here; the function under test is never used
to produce its own expectation.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np
import pytest

from tests.paper_settings import register
from tracker.attention import attention_terms, interest
from tracker.attention import select as _select
from tracker.classes import ClassSet, classes
from tracker.correspondence import correspond as _correspond
from tracker.correspondence import (
    hessian_uncertainty,
    ssd_hessian,
    ssd_ssp,
    ssd_ssp_surface,
    stabilised_velocity,
)
from tracker.fixation import centroid_filter as _centroid_filter
from tracker.fixation import (
    in_region,
    position_increment,
    saccade_increment,
    to_counts,
    vergence_velocity,
)
from tracker.fovea import MovingElements
from tracker.fovea import foveate as _foveate
from tracker.metric import in_window, lock_on_rate
from tracker.motion import moving_pixels as _moving_pixels
from tracker.motion import prewitt_magnitude, stabilise
from tracker.params import Params
from tracker.registration import mismatch, normalised_correlation, pyramid
from tracker.superclasses import merge_criterion as _merge_criterion
from tracker.superclasses import superclasses as _superclasses

# The stages take every value from the caller (one home: Params). These hand-computed cases
# state theirs: the paper's (SPEC.md), with the motion threshold of eq. 1 at 12 grey levels.
moving_pixels = functools.partial(
    _moving_pixels,
    opening_size=3,
    motion_threshold=12.0,
    gradient_threshold=40.0,
    shift_tolerance=0.0,
    edge_tolerance=0.0,
)
foveate = functools.partial(_foveate, fovea_fraction=0.5, block=4, fraction=0.5)
merge_criterion = functools.partial(_merge_criterion, factor=2.5, ratio=2.0 / 3.0)
superclasses = functools.partial(_superclasses, factor=2.5, ratio=2.0 / 3.0)
correspond = functools.partial(_correspond, l_ac=0.15)
select = functools.partial(_select, min_occurrences=3)
centroid_filter = functools.partial(_centroid_filter, weights=(0.6, 0.3, 0.1))

# --------------------------------------------------------------------------------------------
# reference implementations written for the tests (plain numpy, replicated borders)
# --------------------------------------------------------------------------------------------


def _windows(a: np.ndarray, k: int) -> np.ndarray:
    p = np.pad(a, k // 2, mode="edge")
    return np.lib.stride_tricks.sliding_window_view(p, (k, k))


def _ref_opening(d: np.ndarray, k: int = 3) -> np.ndarray:
    eroded = _windows(d.astype(np.int64), k).min(axis=(2, 3))
    return _windows(eroded, k).max(axis=(2, 3))


def _ref_prewitt(img: np.ndarray) -> np.ndarray:
    p = np.pad(img.astype(np.float64), 1, mode="edge")
    h, w = img.shape
    gx = np.zeros((h, w))
    gy = np.zeros((h, w))
    for dy in range(3):
        gx += p[dy : dy + h, 2 : 2 + w] - p[dy : dy + h, 0:w]
    for dx in range(3):
        gy += p[2 : 2 + h, dx : dx + w] - p[0:h, dx : dx + w]
    return np.hypot(gx, gy)


def _ref_moving(present, previous, k=3, t_motion=12.0, t_grad=40.0) -> np.ndarray:
    d = np.abs(present.astype(np.int64) - previous.astype(np.int64))
    return ((_ref_opening(d, k) > t_motion) & (_ref_prewitt(present) > t_grad)).astype(np.uint8)


def _stripes_y(h: int, w: int, hi: int = 200) -> np.ndarray:
    """Horizontal stripes of period 4 (0, hi, hi, 0, ...): |Prewitt| = 3 hi on every pixel.

    I(y+1) - I(y-1) = +-hi inside; with replicated borders also on row 0 (hi - 0) and on the
    last row when h is even.
    """
    assert h % 2 == 0
    rows = np.array([0, hi, hi, 0] * (h // 4 + 1))[:h]
    return np.repeat(rows[:, None], w, axis=1).astype(np.uint8)


def _smooth_texture(h: int, w: int, sigma: float, seed: int) -> np.ndarray:
    """Periodic Gaussian-blurred noise (float, mean 128, std 40), blurred in Fourier space."""
    rng = np.random.default_rng(seed)
    spec = np.fft.fft2(rng.standard_normal((h, w)))
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.fftfreq(w)[None, :]
    spec *= np.exp(-2.0 * np.pi**2 * sigma**2 * (fx**2 + fy**2))
    t = np.real(np.fft.ifft2(spec))
    return 128.0 + 40.0 * (t - t.mean()) / t.std()


def _shift(tex: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """``out(x, y) = tex(x - dx, y - dy)`` (exact for the periodic band-limited texture)."""
    h, w = tex.shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.fftfreq(w)[None, :]
    spec = np.fft.fft2(tex) * np.exp(-2j * np.pi * (fx * dx + fy * dy))
    return np.real(np.fft.ifft2(spec))


def _u8(a: np.ndarray) -> np.ndarray:
    return np.clip(np.round(a), 0, 255).astype(np.uint8)


def _elements(items: list[tuple[float, float, int]]) -> MovingElements:
    """MovingElements from ``(x, y, weight)``; weight 16 = periphery cell centred at (x, y)."""
    x = np.array([it[0] for it in items], np.float64)
    y = np.array([it[1] for it in items], np.float64)
    w = np.array([it[2] for it in items], np.int32)
    rect = np.zeros((len(items), 4), np.int32)
    for n, (ex, ey, ew) in enumerate(items):
        if ew == 1:
            rect[n] = (ex, ey, ex, ey)
        else:
            rect[n] = (ex - 1.5, ey - 1.5, ex + 1.5, ey + 1.5)
    return MovingElements(x=x, y=y, weight=w, rect=rect)


# --------------------------------------------------------------------------------------------
# 1. motion detection (eq. 1)
# --------------------------------------------------------------------------------------------


def test_prewitt_vertical_step_gives_3h():
    h = 50
    img = np.zeros((9, 20), np.uint8)
    img[:, 10:] = h
    mag = prewitt_magnitude(img)
    expected = np.zeros((9, 20))
    expected[:, 9] = 3 * h  # (h + h + h) - 0
    expected[:, 10] = 3 * h
    np.testing.assert_allclose(mag, expected, atol=1e-4)


def test_prewitt_horizontal_step_and_ramp():
    img = np.zeros((12, 10), np.uint8)
    img[6:, :] = 70
    mag = prewitt_magnitude(img)
    assert mag[5, 4] == pytest.approx(210.0)
    assert mag[6, 4] == pytest.approx(210.0)
    assert mag[3, 4] == 0.0 and mag[9, 4] == 0.0
    # ramp I = 5 x: gx = 3 * (5 (x+1) - 5 (x-1)) = 30 inside, gy = 0
    ramp = (5 * np.arange(10))[None, :].repeat(6, axis=0).astype(np.uint8)
    assert prewitt_magnitude(ramp)[3, 1:9] == pytest.approx(np.full(8, 30.0))


def test_prewitt_matches_reference_on_random_image():
    img = np.random.default_rng(1).integers(0, 256, (15, 17)).astype(np.uint8)
    np.testing.assert_allclose(prewitt_magnitude(img), _ref_prewitt(img), rtol=1e-5, atol=1e-3)


def test_moving_block_detected_on_its_edges():
    # A flat bright block (200 on 50) moves 5 px to the right: D = 150 on the uncovered strip
    # (cols 10..14) and the newly covered one (cols 20..24), rows 10..19. Both are 5 x 10 so the
    # 3 x 3 opening keeps them whole. The present block (cols 15..24) is flat inside, so the
    # gradient AND keeps only the strip pixels next to its edges:
    #   col 14 (left of the present left edge), rows 10..19             -> 10 pixels
    #   col 24 (the present right edge column), rows 10..19             -> 10 pixels
    #   rows 10 and 19 (top / bottom edge rows) of cols 20..23          ->  8 pixels
    prev = np.full((40, 40), 50, np.uint8)
    prev[10:20, 10:20] = 200
    pres = np.full((40, 40), 50, np.uint8)
    pres[10:20, 15:25] = 200
    expected = np.zeros((40, 40), np.uint8)
    expected[10:20, 14] = 1
    expected[10:20, 24] = 1
    expected[10, 20:24] = 1
    expected[19, 20:24] = 1
    got = moving_pixels(pres, prev)
    assert got.dtype == np.uint8
    assert int(got.sum()) == 28
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(got, _ref_moving(pres, prev))


def test_thin_difference_strip_removed_by_opening():
    prev = _stripes_y(30, 40)  # gradient 600 everywhere: only the opening decides
    for width in (1, 2):
        pres = prev.copy()
        pres[:, 20 : 20 + width] += 50
        assert moving_pixels(pres, prev).sum() == 0, f"{width}-px strip survived the opening"
    pres = prev.copy()
    pres[:, 20:23] += 50  # 3 px wide: survives a 3 x 3 opening whole
    expected = np.zeros_like(prev)
    expected[:, 20:23] = 1
    np.testing.assert_array_equal(moving_pixels(pres, prev), expected)
    # a 5 x 5 element removes the 3-px strip too
    assert moving_pixels(pres, prev, opening_size=5).sum() == 0


def test_difference_on_flat_region_rejected_by_gradient():
    # left half textured (stripes), right half flat; a uniform change of +30 everywhere
    prev = np.full((24, 40), 100, np.uint8)
    prev[:, :20] = _stripes_y(24, 20, hi=150) + 20
    pres = prev + 30
    got = moving_pixels(pres, prev)
    assert got[:, :19].all()  # textured: D = 30 > 12 and |grad| = 450 > 40
    assert got[:, 21:].sum() == 0  # flat: D = 30 but |grad| = 0
    # a whole flat image brightened: nothing moves
    flat = np.full((20, 20), 90, np.uint8)
    assert moving_pixels(flat + 40, flat).sum() == 0


def test_motion_threshold_is_strict():
    prev = _stripes_y(20, 20)
    pres = prev + 12  # D = 12 everywhere: not strictly above 12
    assert moving_pixels(pres, prev).sum() == 0
    pres = prev + 13
    assert moving_pixels(pres, prev).all()


def test_moving_pixels_matches_reference_on_random_pair():
    rng = np.random.default_rng(7)
    prev = rng.integers(0, 256, (30, 36)).astype(np.uint8)
    pres = prev.copy()
    pres[5:20, 8:25] = rng.integers(0, 256, (15, 17)).astype(np.uint8)
    got = moving_pixels(pres, prev, motion_threshold=20.0, gradient_threshold=60.0)
    np.testing.assert_array_equal(got, _ref_moving(pres, prev, 3, 20.0, 60.0))
    assert got.sum() > 0


def test_stabilise_identity_and_none():
    prev = np.random.default_rng(2).integers(0, 256, (10, 12)).astype(np.uint8)
    for hom in (None, np.eye(3)):
        stab, valid = stabilise(prev, hom)
        np.testing.assert_array_equal(stab, prev)
        assert (valid == 255).all()


def test_stabilise_translation_shifts_and_marks_uncovered_strip():
    prev = np.random.default_rng(3).integers(0, 256, (20, 25)).astype(np.uint8)
    hom = np.array([[1.0, 0.0, 3.0], [0.0, 1.0, 2.0], [0.0, 0.0, 1.0]])  # prev (x, y) -> (x+3, y+2)
    stab, valid = stabilise(prev, hom)
    np.testing.assert_array_equal(stab[2:, 3:], prev[:-2, :-3])
    expected_valid = np.zeros((20, 25), np.uint8)
    expected_valid[2:, 3:] = 255
    np.testing.assert_array_equal(valid, expected_valid)
    # negative, non-integer shift x -> x - 2.5: the last ceil(2.5) = 3 columns have no source
    hom = np.array([[1.0, 0.0, -2.5], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    _, valid = stabilise(prev, hom)
    assert (valid[:, :22] == 255).all()
    assert (valid[:, 22:] == 0).all()


def _cover_by_warp(h: int, w: int, hom: np.ndarray) -> np.ndarray:
    """The valid pixels as an image of 255s warped and thresholded (the definition)."""
    full = np.full((h, w), 255, np.uint8)
    cover = cv2.warpPerspective(full, hom, (w, h), flags=cv2.INTER_LINEAR, borderValue=0)
    return np.where(cover > 254, 255, 0).astype(np.uint8)


@pytest.mark.parametrize("h, w, spread", [(120, 160, 0.01), (120, 160, 0.04), (30, 36, 0.05)])
def test_stabilise_valid_region_matches_the_warped_cover(h, w, spread):
    # head rotations of a camera with f = 1.2 w plus a residual translation: the row
    # intervals never call valid a pixel whose bilinear footprint leaves the previous image,
    # and lose almost none of the others (the warp's cover above 254 also counts a point
    # up to about 1/510 px outside the previous image)
    rng = np.random.default_rng(7)
    f = 1.2 * w
    k = np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])
    prev = np.full((h, w), 100, np.uint8)
    wrong = lost = total = 0
    for _ in range(60):
        hom = k @ cv2.Rodrigues(rng.normal(0.0, spread, 3))[0] @ np.linalg.inv(k)
        hom[:2, 2] += rng.normal(0.0, 0.5, 2)
        _, valid = stabilise(prev, hom)
        ref = _cover_by_warp(h, w, hom)
        wrong += int(((valid > 0) & (ref == 0)).sum())
        lost += int(((valid == 0) & (ref > 0)).sum())
        total += int((ref > 0).sum())
    assert wrong == 0
    assert total > 0.5 * 60 * h * w
    assert lost <= 1e-3 * total


def test_stabilise_valid_region_of_a_turn_behind_the_camera_falls_back_to_the_warp():
    # H^-1's denominator changes sign over the image and points behind the camera map into
    # the previous image: row intervals would call them valid; the warp does not
    hom = np.linalg.inv(np.array([[-0.3, 0.0, 0.0], [0.0, -1.0, 0.0], [-0.02, 0.0, 1.0]]))
    _, valid = stabilise(np.full((20, 100), 50, np.uint8), hom)
    np.testing.assert_array_equal(valid, _cover_by_warp(20, 100, hom))
    assert 0 < int((valid > 0).sum()) < 20 * 100


def test_stabilise_valid_region_of_a_singular_or_nan_homography_is_empty():
    prev = np.full((12, 16), 50, np.uint8)
    for hom in (np.diag([1.0, 1.0, 0.0]), np.full((3, 3), np.nan)):
        _, valid = stabilise(prev, hom)
        assert int((valid > 0).sum()) == 0


def test_stabilise_valid_region_with_a_boundary_along_a_row():
    # previous (x, y) -> (x, y + 5) with a rounding-size shear: rows 0-4 have no source (a
    # near-zero slope put the bound past int64 and marked them valid)
    prev = np.full((120, 160), 50, np.uint8)
    for shear in (-1e-18, -1e-19, -1e-30):
        hom = np.array([[1.0, 0.0, 0.0], [shear, 1.0, 5.0], [0.0, 0.0, 1.0]])
        _, valid = stabilise(prev, hom)
        assert int((valid[:5] > 0).sum()) == 0
        assert (valid[5:] == 255).all()


def test_moving_pixels_with_head_rotation_compensated():
    # the present image is the previous one translated by the head motion: with the measured
    # homography nothing moves (the uncovered strip has no source and counts as 0)
    base = np.random.default_rng(4).integers(0, 256, (30, 40)).astype(np.uint8)
    prev = base
    pres = np.zeros_like(base)
    pres[:, 4:] = base[:, :-4]
    pres[:, :4] = np.random.default_rng(5).integers(0, 256, (30, 4))
    hom = np.array([[1.0, 0.0, 4.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    assert moving_pixels(pres, prev, hom).sum() == 0
    assert moving_pixels(pres, prev).sum() > 100  # without stabilisation: lots of motion


# --------------------------------------------------------------------------------------------
# 2. foveated image (section 2.2.1)
# --------------------------------------------------------------------------------------------


def _elist(el: MovingElements) -> list[tuple[float, float, int]]:
    return [(float(a), float(b), int(c)) for a, b, c in zip(el.x, el.y, el.weight, strict=True)]


def test_full_periphery_block_is_one_cell_of_16_at_block_centre():
    # fovea x 40..119, y 30..89; the periphery grid is aligned to the fovea corner (40, 30),
    # so periphery cells span rows ..., 2..5, ..., 26..29, 30..33, ... and cols 0..3, 4..7, ...
    m = np.zeros((120, 160), np.uint8)
    m[2:6, 0:4] = 1
    el = foveate(m)
    assert _elist(el) == [(1.5, 3.5, 16)]
    np.testing.assert_array_equal(el.rect, [[0, 2, 3, 5]])
    assert el.npix == 16
    m = np.zeros((120, 160), np.uint8)
    m[34:38, 124:128] = 255  # right periphery beside the fovea, any non-zero value moves
    el = foveate(m)
    assert _elist(el) == [(125.5, 35.5, 16)]
    np.testing.assert_array_equal(el.rect, [[124, 34, 127, 37]])


def test_periphery_fraction_half():
    m = np.zeros((120, 160), np.uint8)
    block = np.zeros(16, np.uint8)
    block[[0, 2, 5, 7, 8, 11, 13]] = 1  # 7 of 16
    m[94:98, 140:144] = block.reshape(4, 4)
    assert len(foveate(m)) == 0
    block[15] = 1  # 8 of 16 = 0.5: moves
    m[94:98, 140:144] = block.reshape(4, 4)
    el = foveate(m)
    assert _elist(el) == [(141.5, 95.5, 16)]


def test_fovea_pixels_keep_weight_one_and_periphery_ignores_them():
    m = np.zeros((120, 160), np.uint8)
    m[30, 40] = 1  # fovea corners
    m[89, 119] = 1
    m[50, 60] = 1
    m[30, 39] = 1  # periphery: 1/16 of its cell, dropped
    m[89, 120] = 1  # periphery: dropped
    el = foveate(m)
    assert _elist(el) == [(40.0, 30.0, 1), (60.0, 50.0, 1), (119.0, 89.0, 1)]
    np.testing.assert_array_equal(el.rect, [[40, 30, 40, 30], [60, 50, 60, 50], [119, 89, 119, 89]])
    # a 4 x 4 moving square straddling the fovea's left edge: cols 38, 39 (periphery, 8 of the
    # cell 36..39 x 30..33 -> 0.5, moves) and cols 40, 41 (8 fovea pixels)
    m = np.zeros((120, 160), np.uint8)
    m[30:34, 38:42] = 1
    el = foveate(m)
    assert el.npix == 16 + 8
    cells = [e for e in _elist(el) if e[2] == 16]
    assert cells == [(37.5, 31.5, 16)]
    pix = sorted((e[1], e[0]) for e in _elist(el) if e[2] == 1)
    assert pix == [(float(y), float(x)) for y in range(30, 34) for x in (40, 41)]


def test_foveate_raster_order():
    m = np.zeros((120, 160), np.uint8)
    m[40, 70] = 1  # fovea pixel, row 40
    m[30, 100] = 1  # fovea pixel, row 30
    m[30:34, 0:4] = 1  # cell top row 30, col 0
    m[30:34, 152:156] = 1  # cell top row 30, col 152
    m[30, 41] = 1  # fovea pixel row 30 col 41
    m[22:26, 44:48] = 1  # cell top row 22 (above the fovea)
    el = foveate(m)
    # raster order of the top-left pixel: (22, 44) (30, 0) (30, 41) (30, 100) (30, 152) (40, 70)
    assert _elist(el) == [
        (45.5, 23.5, 16),
        (1.5, 31.5, 16),
        (41.0, 30.0, 1),
        (100.0, 30.0, 1),
        (153.5, 31.5, 16),
        (70.0, 40.0, 1),
    ]


# --------------------------------------------------------------------------------------------
# 3. classes (section 2.2.2, eq. 2)
# --------------------------------------------------------------------------------------------


def test_classes_nearest_class_takes_the_element():
    # L_d = 3.5; raster order (0,0) (4,0) (3,1) (1,2)
    # (0,0): case 1 -> A at (0,0).  (4,0): d_A = 4 > 3.5 -> case 3 recomputes A = (0,0), still
    # 4 -> case 1, B at (4,0).  (3,1): d_A = sqrt(10) = 3.16, d_B = sqrt(2) = 1.41 -> B (the
    # nearer, not the first).  (1,2): d_A = sqrt(5) = 2.24, d_B = sqrt(13) = 3.6 -> A.
    cs = classes(_elements([(0, 0, 1), (4, 0, 1), (3, 1, 1), (1, 2, 1)]), 3.5)
    assert len(cs) == 2
    np.testing.assert_array_equal(cs.member, [0, 1, 1, 0])
    np.testing.assert_array_equal(cs.npix, [2, 2])
    np.testing.assert_array_equal(cs.rect, [[0, 0, 1, 2], [3, 0, 4, 1]])
    np.testing.assert_array_equal(cs.area, [6, 4])  # 2 x 3, 2 x 2
    np.testing.assert_allclose(cs.density, [2 / 6, 2 / 4])
    np.testing.assert_allclose(cs.centroid, [[0.5, 1.0], [3.5, 0.5]])


def test_classes_centroid_not_updated_in_case_2():
    # L_d = 2.5; (10,0) seeds A; (12,0): d = 2 -> A, centroid stays (10,0) (the member mean
    # would be (11,0)); (8,1): d to the stale (10,0) = sqrt(5) = 2.24 <= 2.5 -> A.
    # Had the centroid been updated to (11,0): d = sqrt(10) = 3.16 > 2.5, a second class.
    cs = classes(_elements([(10, 0, 1), (12, 0, 1), (8, 1, 1)]), 2.5)
    assert len(cs) == 1
    np.testing.assert_array_equal(cs.member, [0, 0, 0])
    assert cs.npix[0] == 3
    np.testing.assert_array_equal(cs.rect[0], [8, 0, 12, 1])
    assert cs.area[0] == 10  # 5 x 2
    assert cs.density[0] == pytest.approx(0.3)
    np.testing.assert_allclose(cs.centroid[0], [10.0, 1.0 / 3.0])  # recomputed at the end


def test_classes_case_3_recompute_makes_far_element_join():
    # L_d = 2; (0,0) seeds A; (2,0): d = 2 <= 2 -> A (centroid stays (0,0)).
    # (2,1): d to (0,0) = sqrt(5) = 2.24 > 2 -> case 3: A recomputed = (1,0), d = sqrt(2) -> A.
    # (5,1): d to (1,0) = sqrt(17) > 2 -> case 3: A = (4/3, 1/3), d = sqrt(121/9 + 4/9) = 3.73
    # -> case 1, B at (5,1).
    cs = classes(_elements([(0, 0, 1), (2, 0, 1), (2, 1, 1), (5, 1, 1)]), 2.0)
    assert len(cs) == 2
    np.testing.assert_array_equal(cs.member, [0, 0, 0, 1])
    np.testing.assert_array_equal(cs.npix, [3, 1])
    np.testing.assert_array_equal(cs.rect, [[0, 0, 2, 1], [5, 1, 5, 1]])
    np.testing.assert_array_equal(cs.area, [6, 1])
    np.testing.assert_allclose(cs.density, [0.5, 1.0])
    np.testing.assert_allclose(cs.centroid, [[4.0 / 3.0, 1.0 / 3.0], [5.0, 1.0]])


def test_classes_periphery_cells_count_16_and_grow_4x4():
    # an isolated cell: #pix 16, area 16, dens 1 (case 1)
    cs = classes(_elements([(1.5, 3.5, 16)]), 3.0)
    np.testing.assert_array_equal(cs.npix, [16])
    np.testing.assert_array_equal(cs.area, [16])
    np.testing.assert_array_equal(cs.rect, [[0, 2, 3, 5]])
    assert cs.density[0] == 1.0
    # cell (36..39 x 30..33, centre (37.5, 31.5)) then fovea pixel (40, 30):
    # d = sqrt(2.5^2 + 1.5^2) = 2.92 <= 3 -> joins; #pix 17, rect 36..40 x 30..33 (area 20)
    cs = classes(_elements([(37.5, 31.5, 16), (40, 30, 1)]), 3.0)
    assert len(cs) == 1
    assert cs.npix[0] == 17
    np.testing.assert_array_equal(cs.rect[0], [36, 30, 40, 33])
    assert cs.area[0] == 20
    assert cs.density[0] == pytest.approx(17 / 20)
    np.testing.assert_allclose(cs.centroid[0], [(16 * 37.5 + 40) / 17, (16 * 31.5 + 30) / 17])
    # two adjacent cells 4 apart with L_d = 4: one class of 32 pixels on an 8 x 4 rectangle
    cs = classes(_elements([(1.5, 3.5, 16), (5.5, 3.5, 16)]), 4.0)
    np.testing.assert_array_equal(cs.npix, [32])
    np.testing.assert_array_equal(cs.rect, [[0, 2, 7, 5]])
    assert cs.density[0] == 1.0
    np.testing.assert_allclose(cs.centroid[0], [3.5, 3.5])


def test_classes_on_foveated_blob():
    # a 3 x 3 square of fovea pixels (raster order from foveate), L_d = 1.5:
    # (50,50) seeds A; (51,50) d=1 -> A; (52,50) d=2 > 1.5 -> case 3: A = (50.5,50), d=1.5 -> A;
    # (50,51), (51,51): d to the stale (50.5,50) = sqrt(1.25) -> A; (52,51): d = sqrt(3.25) >
    # 1.5 -> case 3: mean of 5 = (50.8, 50.4), d = sqrt(1.44 + 0.36) = 1.34 -> A;
    # (50,52): d to (50.8,50.4) = sqrt(0.64 + 2.56) = 1.79 -> case 3: mean of 6 = (51, 50.5),
    # d = sqrt(3.25) = 1.80 -> case 1, B at (50,52); (51,52): d_A = 1.5, d_B = 1 -> B (nearer);
    # (52,52): d_B = 2, d_A = 1.80 -> case 3: B = (50.5, 52), d_B = 1.5 -> B.
    m = np.zeros((120, 160), np.uint8)
    m[50:53, 50:53] = 1
    cs = classes(foveate(m), 1.5)
    np.testing.assert_array_equal(cs.member, [0, 0, 0, 0, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(cs.npix, [6, 3])
    np.testing.assert_array_equal(cs.rect, [[50, 50, 52, 51], [50, 52, 52, 52]])
    np.testing.assert_allclose(cs.density, [1.0, 1.0])
    np.testing.assert_allclose(cs.centroid, [[51.0, 50.5], [51.0, 52.0]])


# --------------------------------------------------------------------------------------------
# 4. superclasses and targets (eq. 3, Appendix A)
# --------------------------------------------------------------------------------------------


def _classset(cent, npix, dens, rect) -> ClassSet:
    rect = np.asarray(rect, np.int64)
    area = (rect[:, 2] - rect[:, 0] + 1) * (rect[:, 3] - rect[:, 1] + 1)
    return ClassSet(
        centroid=np.asarray(cent, np.float64),
        npix=np.asarray(npix, np.int64),
        rect=rect,
        area=area,
        density=np.asarray(dens, np.float64),
        member=np.zeros(0, np.int64),
    )


def test_merge_criterion_distance_and_density():
    # L_d = 2: merge within 2.5 * 2 = 5
    assert merge_criterion((0, 0), (3, 4), 10, 10, 0.5, 0.5, 2.0)  # d = 5 exactly
    assert not merge_criterion((0, 0), (3, 4.01), 10, 10, 0.5, 0.5, 2.0)
    # density: (0.9 * 10 + 0.2 * 10) / 20 = 0.55 < 2/3 * 0.9 = 0.6 -> no
    assert not merge_criterion((0, 0), (1, 0), 10, 10, 0.9, 0.2, 2.0)
    # (0.9 * 10 + 0.4 * 10) / 20 = 0.65 >= 0.6 -> yes
    assert merge_criterion((0, 0), (1, 0), 10, 10, 0.9, 0.4, 2.0)
    # not symmetric: relative to dens(c_i); swapped, (0.2*10 + 0.9*10)/20 = 0.55 >= 2/3*0.2
    assert merge_criterion((1, 0), (0, 0), 10, 10, 0.2, 0.9, 2.0)
    # #pix weighting: (0.9 * 10 + 0.2 * 1) / 11 = 0.836 >= 0.6 -> yes
    assert merge_criterion((0, 0), (1, 0), 10, 1, 0.9, 0.2, 2.0)


def test_superclasses_hand_built():
    # L_d = 2 -> merge distance 5.
    # c0 (0,0) #10 d.5; c1 (4,0) #20 d.6; c2 (8,0) #10 d.5: c0-c1 (d 4, (5+12)/30 = .567 >= .333)
    # and c1-c2 (d 4, .567 >= .4) chain into one superclass although c0-c2 are 8 apart.
    # c3 (13.1,0): 5.1 from c2 -> rejected by distance, alone.
    # c4 (4,3) #100 d.05: within 5 of c0, c1 and c2 (5, 3, 5) but rejected by density:
    #   (5 + 5)/110 = .091 < .333 (c0, c2), (12 + 5)/120 = .142 < .4 (c1).
    # c5 (4,8) #10 d1.0: only near c4 (d 5); pair (4, 5): (5 + 10)/110 = .136 >= 2/3 * .05:
    #   merges, because the condition is relative to dens(c4), the earlier class
    #   (relative to dens(c5) = 1 it would fail: .136 < .667).
    cs = _classset(
        cent=[(0, 0), (4, 0), (8, 0), (13.1, 0), (4, 3), (4, 8)],
        npix=[10, 20, 10, 10, 100, 10],
        dens=[0.5, 0.6, 0.5, 0.5, 0.05, 1.0],
        rect=[
            (-2, -1, 2, 1),
            (2, -2, 6, 2),
            (6, -1, 10, 1),
            (12, -1, 14, 1),
            (-6, -2, 14, 8),
            (3, 7, 5, 9),
        ],
    )
    seg = superclasses(cs, 2.0)
    assert len(seg) == 3
    np.testing.assert_array_equal(seg.of_class, [0, 0, 0, 1, 2, 2])
    np.testing.assert_array_equal(seg.npix, [40, 10, 110])
    # dens = sum dens #pix / sum #pix: (5 + 12 + 5)/40, 0.5, (5 + 10)/110
    np.testing.assert_allclose(seg.density, [22 / 40, 0.5, 15 / 110])
    # centroid = sum c #pix / sum #pix: x (0 + 80 + 80)/40 = 4; (400 + 40)/110, (300 + 80)/110
    np.testing.assert_allclose(seg.centroid, [[4.0, 0.0], [13.1, 0.0], [4.0, 380 / 110]])
    np.testing.assert_array_equal(seg.rect, [[-2, -2, 10, 2], [12, -1, 14, 1], [-6, -2, 14, 9]])


def test_superclasses_pair_links_two_superclasses():
    # c0 (0,0) and c1 (10,0) are 10 apart; c2 (5,0) is 5 from each: pairs (0,2) and (1,2)
    # join both into one target.
    cs = _classset(
        cent=[(0, 0), (10, 0), (5, 0)],
        npix=[4, 4, 8],
        dens=[1.0, 1.0, 0.5],
        rect=[(0, 0, 1, 1), (9, 0, 10, 1), (4, 0, 7, 3)],
    )
    seg = superclasses(cs, 2.0)
    np.testing.assert_array_equal(seg.of_class, [0, 0, 0])
    np.testing.assert_array_equal(seg.npix, [16])
    # (4 + 4 + 4)/16 = 0.75 ; x = (0 + 40 + 40)/16 = 5
    np.testing.assert_allclose(seg.density, [0.75])
    np.testing.assert_allclose(seg.centroid, [[5.0, 0.0]])


def test_superclasses_all_isolated_and_empty():
    cs = _classset(
        cent=[(0, 0), (20, 0)], npix=[3, 5], dens=[1.0, 0.5], rect=[(0, 0, 0, 2), (19, 0, 20, 4)]
    )
    seg = superclasses(cs, 2.0)
    np.testing.assert_array_equal(seg.of_class, [0, 1])
    np.testing.assert_allclose(seg.centroid, [[0, 0], [20, 0]])
    empty = _classset(cent=np.zeros((0, 2)), npix=[], dens=[], rect=np.zeros((0, 4)))
    assert len(superclasses(empty, 2.0)) == 0


# --------------------------------------------------------------------------------------------
# 5. correspondence (eqs. 4-5) and the Hessian (eq. 16)
# --------------------------------------------------------------------------------------------


def _ref_surface(r2: np.ndarray, search: np.ndarray) -> np.ndarray:
    m, n = r2.shape
    p, q = search.shape
    out = np.empty((p - m + 1, q - n + 1))
    ssp = float((r2.astype(np.float64) ** 2).sum())
    for b in range(p - m + 1):
        for a in range(q - n + 1):
            out[b, a] = ((r2 - search[b : b + m, a : a + n]) ** 2).sum() / ssp
    return out


def test_ssd_ssp_exact_match_at_the_right_offset():
    search = np.random.default_rng(11).integers(0, 256, (21, 21)).astype(np.float64)
    r2 = search[7:12, 4:9].copy()  # top-left at column 4, row 7
    val, (a, b) = ssd_ssp(r2, search)
    assert (a, b) == (4, 7)
    assert abs(val) < 1e-6


def test_ssd_ssp_one_pixel_perturbed_by_10():
    search = np.random.default_rng(12).integers(20, 236, (21, 21)).astype(np.float64)
    r2 = search[3:8, 12:17].copy()
    r2[2, 2] += 10.0
    val, (a, b) = ssd_ssp(r2, search)
    assert (a, b) == (12, 3)
    # float32 SQDIFF (sum I^2 - 2 I.T + sum T^2) cancels to ~0.05 grey^2 of ~5e5: rel 1e-3
    assert val == pytest.approx(100.0 / float((r2**2).sum()), rel=1e-3)


def test_ssd_ssp_surface_matches_direct_loop():
    rng = np.random.default_rng(13)
    search = rng.integers(0, 256, (21, 21)).astype(np.float64)
    r2 = rng.integers(0, 256, (5, 5)).astype(np.float64)
    surf = ssd_ssp_surface(r2, search)
    assert surf.shape == (17, 17)
    ref = _ref_surface(r2, search)
    np.testing.assert_allclose(surf, ref, rtol=1e-4, atol=1e-6)
    val, (a, b) = ssd_ssp(r2, search)
    rb, ra = np.unravel_index(np.argmin(ref), ref.shape)
    assert (a, b) == (ra, rb)
    assert val == pytest.approx(ref.min(), rel=1e-4)


def test_ssd_ssp_zero_pattern_is_infinite():
    val, _ = ssd_ssp(np.zeros((5, 5)), np.ones((21, 21)))
    assert val == math.inf


def test_correspond_greedy_threshold():
    # greedy takes 0.05 (0,0) first; the remaining pair (1,1) = 0.20 > 0.15 is rejected.
    # The optimal assignment (0,1) + (1,0) = 0.06 + 0.07 would have matched both: greedy,
    # not optimal.
    m = np.array([[0.05, 0.06], [0.07, 0.20]])
    assert correspond(m) == [(0, 0, 0.05)]
    # 3 previous x 3 present
    m = np.array(
        [
            [0.10, 0.02, 0.90],
            [0.03, 0.01, 0.15],
            [0.50, 0.40, 0.16],
        ]
    )
    # 0.01 (1,1); then 0.10 (0,0) [0.02, 0.03 use removed targets]; then (2,2) 0.16 > 0.15
    assert correspond(m) == [(1, 1, 0.01), (0, 0, 0.10)]
    # L_ac is inclusive: 0.15 is accepted
    assert correspond(np.array([[0.15]])) == [(0, 0, 0.15)]
    assert correspond(np.array([[0.1501]])) == []
    assert correspond(np.array([[0.3]]), l_ac=0.5) == [(0, 0, 0.3)]
    assert correspond(np.zeros((0, 3))) == []
    assert correspond(np.array([[np.inf, 0.1]])) == [(0, 1, 0.1)]


def test_ssd_hessian_of_quadratic_surface():
    a, b, c = 0.3, 0.1, 0.05
    yy, xx = np.mgrid[0:17, 0:17].astype(np.float64)
    x = xx - 8.3
    y = yy - 7.6
    surf = a * x**2 + b * x * y + c * y**2 + 0.2 * x - 0.1 * y + 4.0
    expected = np.array([[2 * a, b], [b, 2 * c]])
    np.testing.assert_allclose(ssd_hessian(surf, (8, 8)), expected, atol=1e-12)
    np.testing.assert_allclose(ssd_hessian(surf, (3, 12)), expected, atol=1e-12)
    # on the border the stencil moves inwards; a quadratic's second differences are constant
    np.testing.assert_allclose(ssd_hessian(surf, (0, 16)), expected, atol=1e-12)


def test_hessian_uncertainty_against_eigh():
    for hess in (
        np.array([[0.6, 0.1], [0.1, 0.1]]),
        np.array([[0.2, -0.3], [-0.3, 0.9]]),
        np.array([[0.1, 0.0], [0.0, 0.5]]),
        np.array([[2.0, 0.0], [0.0, 0.5]]),
    ):
        unc = hessian_uncertainty(hess)
        w, vecs = np.linalg.eigh(hess)  # ascending
        assert unc.lam1 == pytest.approx(w[1])
        assert unc.lam2 == pytest.approx(w[0])
        u = np.array(unc.u)
        v = np.array(unc.v)
        assert np.linalg.norm(u) == pytest.approx(1.0)
        assert np.linalg.norm(v) == pytest.approx(1.0)
        assert abs(u @ v) < 1e-12
        assert abs(abs(u @ vecs[:, 1]) - 1.0) < 1e-9  # u parallel to the lam1 eigenvector
        assert abs(abs(v @ vecs[:, 0]) - 1.0) < 1e-9
        np.testing.assert_allclose(hess @ u, unc.lam1 * u, atol=1e-12)
        np.testing.assert_allclose(hess @ v, unc.lam2 * v, atol=1e-12)
    # diagonal with larger y curvature: u = (0, +-1)
    unc = hessian_uncertainty(np.array([[0.1, 0.0], [0.0, 0.5]]))
    assert abs(unc.u[1]) == pytest.approx(1.0)


def test_uncertainty_axes_where_the_quadratic_model_rises_by_the_level():
    from tracker.correspondence import uncertainty_axes

    # 1/2 lam d^2 = rise: d = sqrt(2 x 0.15 / 0.3) = 1 px along u, sqrt(0.3 / 0.0075) = 6.32 px
    unc = hessian_uncertainty(np.array([[0.3, 0.0], [0.0, 0.0075]]))
    a_u, a_v = uncertainty_axes(unc, 0.15, 10.0)
    assert a_u == pytest.approx(1.0) and a_v == pytest.approx(math.sqrt(40.0))
    # against the surface itself: a quadratic rises by 0.15 at those offsets
    surf = lambda d: 0.5 * (0.3 * d[0] ** 2 + 0.0075 * d[1] ** 2)  # noqa: E731
    assert surf((a_u, 0.0)) == pytest.approx(0.15) and surf((0.0, a_v)) == pytest.approx(0.15)
    # capped; a curvature that is not positive bounds nothing
    assert uncertainty_axes(unc, 0.15, 3.0) == (pytest.approx(1.0), 3.0)
    flat = hessian_uncertainty(np.array([[0.2, 0.0], [0.0, -0.01]]))
    assert uncertainty_axes(flat, 0.15, 8.0)[1] == 8.0
    from tracker.types import Uncertainty

    pinned = Uncertainty(math.inf, 0.3, (1.0, 0.0), (0.0, 1.0))
    assert uncertainty_axes(pinned, 0.15, 8.0) == (0.0, pytest.approx(1.0))


def test_stabilised_velocity():
    assert stabilised_velocity((10, 10), (13, 8), None, 0.5) == pytest.approx((6.0, -4.0))
    hom = np.array([[1.0, 0.0, 3.0], [0.0, 1.0, -2.0], [0.0, 0.0, 1.0]])
    # previous (10, 10) carried to (13, 8); present (15, 9): ((15-13)/0.5, (9-8)/0.5)
    assert stabilised_velocity((10, 10), (15, 9), hom, 0.5) == pytest.approx((4.0, 2.0))
    with pytest.raises(ValueError):
        stabilised_velocity((0, 0), (1, 1), None, 0.0)


def test_stabilised_velocity_static_point_under_vergence_is_zero():
    # a world-static point at the image centre seen before and after a vergence of +0.05 rad:
    # positive vergence moves the scene towards -x, to cx - f tan(0.05)
    from tracker.geometry import stabilising_homography

    f, w, h = 221.8, 160, 120
    cx, cy = (w - 1) / 2, (h - 1) / 2
    hom = stabilising_homography(0.0, 0.0, 0.0, 0.05, f, w, h)
    now = (cx - f * math.tan(0.05), cy)
    vx, vy = stabilised_velocity((cx, cy), now, hom, 1.25)
    assert abs(vx) < 1e-9 and abs(vy) < 1e-9


# --------------------------------------------------------------------------------------------
# 6. binocular registration (eqs. 6-10)
# --------------------------------------------------------------------------------------------


def _ref_ncc(f: np.ndarray, g: np.ndarray) -> float:
    fd = f.astype(np.float64) - f.mean()
    gd = g.astype(np.float64) - g.mean()
    return float((fd * gd).sum() / math.sqrt((fd**2).sum() * (gd**2).sum()))


def test_normalised_correlation_against_direct_formula():
    rng = np.random.default_rng(21)
    for _ in range(5):
        f = rng.integers(0, 256, (7, 7)).astype(np.float64)
        g = rng.integers(0, 256, (7, 7)).astype(np.float64)
        assert normalised_correlation(f, g) == pytest.approx(_ref_ncc(f, g), abs=1e-12)
    f = rng.integers(0, 256, (3, 3)).astype(np.float64)
    assert normalised_correlation(f, 3 * f + 7) == pytest.approx(1.0)
    assert normalised_correlation(f, -2 * f + 255) == pytest.approx(-1.0)
    assert normalised_correlation(f, np.full((3, 3), 9.0)) == 0.0  # no contrast


def test_normalised_correlation_hand_computed():
    # f = [1 2 3 4], g = [2 4 5 9]: fbar = 2.5, gbar = 5;
    # cov = (1*2 + 2*4 + 3*5 + 4*9) - 4 * 2.5 * 5 = 61 - 50 = 11
    # s_f^2 = 30 - 25 = 5 ; s_g^2 = 4 + 16 + 25 + 81 - 100 = 26 ; c = 11 / sqrt(130)
    f = np.array([[1.0, 2.0], [3.0, 4.0]])
    g = np.array([[2.0, 4.0], [5.0, 9.0]])
    assert normalised_correlation(f, g) == pytest.approx(11.0 / math.sqrt(130.0))


def test_correlation_surface_is_eqs_6_9_at_every_position():
    """The compiled surface of the registration search is eq. 6-9's correlation of the
    pattern with each window, with OpenCV's conventions for a flat pattern (1) and a flat
    window (0); on high-contrast noise it agrees with OpenCV's TM_CCOEFF_NORMED (which it
    replaced for speed) to 1e-5 (OpenCV's float32 sums err more on low-contrast windows)."""
    from tracker.registration import _ccoeff_normed

    rng = np.random.default_rng(23)
    region = rng.integers(0, 256, (11, 14)).astype(np.float32)
    region[:6, :6] = 40.0  # flat windows
    pattern = rng.integers(0, 256, (5, 5)).astype(np.float32)
    surface = _ccoeff_normed(region, pattern)
    assert surface.shape == (7, 10)
    for r in range(7):
        for c in range(10):
            window = region[r : r + 5, c : c + 5]
            assert surface[r, c] == pytest.approx(normalised_correlation(pattern, window), abs=1e-6)
    assert surface[0, 0] == 0.0  # flat window
    opencv = cv2.matchTemplate(region, pattern, cv2.TM_CCOEFF_NORMED)
    assert float(np.abs(opencv - surface).max()) < 1e-5
    assert (_ccoeff_normed(region, np.full((3, 3), 7.0, np.float32)) == 1.0).all()


def test_mismatch_eq10_hand_computed():
    f = np.arange(25, dtype=np.float64).reshape(5, 5)
    assert mismatch(f, f + 10.0) == pytest.approx(0.0)  # the mean is removed
    g = f.copy()
    g[1, 3] += 25.0  # g mean rises by 1: 24 pixels differ by 1, the changed one by 24
    assert mismatch(f, g) == pytest.approx(48.0)
    # |.| is essential: the signed sum of eq. 10 as printed would always be 0
    g2 = f.copy()
    g2[0, 0] -= 50.0  # mean falls by 2: 24 * 2 + |0 - (-50 + 2)| = 48 + 48
    assert mismatch(f, g2) == pytest.approx(96.0)


def test_pyramid_levels_are_exact_block_means():
    img = np.random.default_rng(22).integers(0, 256, (120, 160)).astype(np.uint8)
    pyr = pyramid(img)
    assert pyr.shape == ((120, 160), (30, 40), (15, 20))
    p = pyr.pad
    l0 = pyr.levels[0][p:-p, p:-p]
    l1 = pyr.levels[1][p:-p, p:-p]
    l2 = pyr.levels[2][p:-p, p:-p]
    assert l1.shape == (30, 40) and l2.shape == (15, 20)
    np.testing.assert_array_equal(l0, img.astype(np.float32))
    ref1 = np.empty((30, 40))
    for r in range(30):
        for c in range(40):
            ref1[r, c] = img[4 * r : 4 * r + 4, 4 * c : 4 * c + 4].astype(np.float64).mean()
    ref2 = np.empty((15, 20))
    for r in range(15):
        for c in range(20):
            ref2[r, c] = img[8 * r : 8 * r + 8, 8 * c : 8 * c + 8].astype(np.float64).mean()
    # means of integer grey levels over 16 and 64 pixels are exact in float32
    np.testing.assert_array_equal(l1, ref1.astype(np.float32))
    np.testing.assert_array_equal(l2, ref2.astype(np.float32))


_REG_POINTS = [(80.0, 60.0), (50.0, 40.0), (112.0, 83.0), (30.0, 95.0), (76.0, 58.0)]


@pytest.mark.parametrize("d_true", [-8.0, 8.0, -16.0, 16.0])
def test_register_grid_aligned_disparity(d_true):
    # A disparity that is a multiple of 8 px shifts every pyramid level by whole cells, so the
    # true candidate has correlation 1 at every level and eq. 10's mismatch is 0 there: the
    # coarse-to-fine search must return it (sub-pixel refinement may move it < 0.5 px).
    tex = _smooth_texture(120, 160, sigma=3.0, seed=31)
    dom = _u8(tex)
    nondom = _u8(_shift(tex, d_true, 0.0))  # nondom(x + d) = dom(x)
    res = register(dom, nondom, _REG_POINTS)
    for pt, r in zip(_REG_POINTS, res, strict=True):
        assert r is not None, f"void at {pt}"
        assert abs(r[0] - d_true) <= 0.5, f"{pt}: d = {r[0]}, true {d_true}"
        assert abs(r[1]) <= 0.5, f"{pt}: e = {r[1]}"


@pytest.mark.parametrize(("d_true", "e_true"), [(-6.0, 0.0), (3.4, 0.0), (-8.0, 2.0), (3.4, -1.0)])
def test_register_integer_and_subpixel_disparity(d_true, e_true):
    # Smooth texture (Gaussian-blurred noise, sigma 3 px), shifted exactly in Fourier space.
    tex = _smooth_texture(120, 160, sigma=3.0, seed=31)
    dom = _u8(tex)
    nondom = _u8(_shift(tex, d_true, e_true))
    res = register(dom, nondom, _REG_POINTS)
    for pt, r in zip(_REG_POINTS, res, strict=True):
        assert r is not None, f"void at {pt}"
        assert abs(r[0] - d_true) <= 0.5, f"{pt}: d = {r[0]}, true {d_true}"
        assert abs(r[1] - e_true) <= 0.5, f"{pt}: e = {r[1]}, true {e_true}"


def test_a_match_carries_its_correlation_and_the_peaks_curvature_along_the_line():
    from tracker.registration import match_point, normalised_correlation, pyramid

    tex = _smooth_texture(120, 160, sigma=3.0, seed=31)
    dom, nondom = _u8(tex), _u8(_shift(tex, -6.0, 0.0))
    pd, pn = pyramid(dom), pyramid(nondom)
    kw = dict(l_disp=625.0, min_pattern_std=4.0, band_rows=13, max_candidates=12)
    kw |= dict(lr_tolerance=0.0, uniqueness=0.0)
    m = match_point(pd, pn, 80.0, 60.0, **kw)
    assert m is not None and m.disparity == pytest.approx((-6.0, 0.0), abs=0.5)
    # the 7 x 7 level-0 pattern against the windows 1 px either side of the integer peak
    f = dom[57:64, 77:84].astype(np.float64)
    c = [normalised_correlation(f, nondom[57:64, 77 + k : 84 + k]) for k in (-7, -6, -5)]
    assert m.peak == pytest.approx(c[1], abs=1e-5)
    assert m.curvature == pytest.approx(2 * c[1] - c[0] - c[2], abs=1e-5)
    assert m.curvature > 0.01
    assert match_point(pd, pn, 80.0, 60.0, **kw, min_curvature=m.curvature + 1e-3) is None
    # horizontal stripes: every column correlates alike, the peak has no curvature: void
    stripes = np.tile((128 + 60 * np.sin(np.arange(120) / 2.0))[:, None], (1, 160))
    ps = pyramid(_u8(stripes))
    flat = match_point(ps, ps, 80.0, 60.0, **kw)
    assert flat is not None and flat.curvature == pytest.approx(0.0, abs=1e-6)
    assert match_point(ps, ps, 80.0, 60.0, **kw, min_curvature=0.01) is None


def test_register_vertical_disparity_outside_band_is_not_found():
    # e = 8 lies outside the 13-row level-0 band (+-6): whatever is returned is not (d, 8)
    tex = _smooth_texture(120, 160, sigma=3.0, seed=31)
    res = register(_u8(tex), _u8(_shift(tex, 8.0, 8.0)), [(80.0, 60.0)])
    assert res[0] is None or abs(res[0][1]) <= 6.0 + 1e-9


def test_register_flat_patch_is_void():
    tex = _smooth_texture(120, 160, sigma=2.0, seed=33)
    dom = _u8(tex)
    dom[40:80, 60:100] = 128
    nondom = _u8(_shift(dom.astype(np.float64), -3.0, 0.0))
    nondom[40:80, 57:97] = 128
    res = register(dom, nondom, [(80.0, 60.0), (30.0, 30.0)])
    assert res[0] is None  # flat 7 x 7 pattern: void
    assert res[1] is not None  # the textured point still registers


# --------------------------------------------------------------------------------------------
# 7. attention (eq. 11) and selection
# --------------------------------------------------------------------------------------------


def test_attention_terms_paper_weights_at_160x120():
    prm = Params()
    # speeds 10, 30, 0 -> max_veloc 30, a2 = 1/(3 * 30) = 1/90
    targets = [
        # npix, speed, dens, timer, disp
        (960, 10.0, 0.5, 4, -16.0),
        (192, 30.0, 1.0, 0, None),
        (4800, 0.0, 0.25, 10, 8.0),
    ]
    expected = [
        # a1 #pix = 8/19200 * #pix ; a2 |v| ; 0.3 dens ; 1 - 0.05 timer ; -disp/160
        {"npix": 0.4, "velocity": 10 / 90, "density": 0.15, "timer": 0.8, "disparity": 0.1},
        {"npix": 0.08, "velocity": 1 / 3, "density": 0.3, "timer": 1.0, "disparity": 0.0},
        {"npix": 2.0, "velocity": 0.0, "density": 0.075, "timer": 0.5, "disparity": -0.05},
    ]
    for (npix, v, dens, timer, disp), exp in zip(targets, expected, strict=True):
        terms = attention_terms(
            npix, v, dens, timer, disp, max_speed=30.0, width=160, height=120, params=prm
        )
        assert set(terms) == set(exp)
        for k in exp:
            assert terms[k] == pytest.approx(exp[k], abs=1e-12), k
        assert interest(terms) == pytest.approx(sum(exp.values()))
    # I = 0.4 + 0.1111 + 0.15 + 0.8 + 0.1 = 1.5611; 0.08 + 0.3333 + 0.3 + 1 = 1.7133;
    # 2 + 0 + 0.075 + 0.5 - 0.05 = 2.525
    assert sum(expected[0].values()) == pytest.approx(1.561111, abs=1e-6)


def test_attention_no_motion_max_veloc_zero_and_zero_disparity():
    prm = Params()
    terms = attention_terms(100, 0.0, 0.5, 0, 0.0, max_speed=0.0, width=160, height=120, params=prm)
    assert terms["velocity"] == 0.0
    assert terms["disparity"] == 0.0
    assert terms["npix"] == pytest.approx(8 * 100 / 19200)


def test_attention_weights_normalised_for_other_size():
    # at 320 x 240 the stored weights mean a1 = 8 / (320 * 240), a5 = -1/320
    prm = Params()
    terms = attention_terms(
        7680, 5.0, 0.0, 0, -32.0, max_speed=5.0, width=320, height=240, params=prm
    )
    assert terms["npix"] == pytest.approx(8 * 7680 / 76800)
    assert terms["disparity"] == pytest.approx(0.1)
    assert terms["velocity"] == pytest.approx(1 / 3)


def test_select_occurrence_rule():
    ids = [1, 2, 3]
    vals = [0.5, 0.9, 0.7]
    assert select(ids, vals, [3, 1, 4]) == (3, True)  # 2 is best but occurred once
    assert select(ids, vals, [3, 3, 4]) == (2, True)
    assert select(ids, vals, [2, 1, 2]) == (3, False)  # relaxed to 2: selected, not tracked
    assert select(ids, vals, [1, 1, 1]) == (2, False)  # relaxed to 1
    assert select(ids, vals, [2, 1, 1]) == (1, False)
    assert select([], [], []) == (None, False)
    assert select([4, 5], [1.0, 1.0], [3, 3]) == (4, True)  # tie: the first
    assert select(ids, vals, [2, 5, 1], min_occurrences=2) == (2, True)


# --------------------------------------------------------------------------------------------
# 8. fixation (eqs. 12-14)
# --------------------------------------------------------------------------------------------


def test_position_increment_and_counts():
    gamma, theta = position_increment(22.18, -44.36, 221.8)
    assert gamma == pytest.approx(math.atan(0.1))  # 0.0996687 rad = 5.710593 deg
    assert theta == pytest.approx(math.atan(-0.2))  # -0.1973956 rad = -11.309932 deg
    assert gamma == pytest.approx(0.09966865249, abs=1e-10)
    # 5.710593 deg * 166.67 counts/deg = 951.78 -> 952 ; -11.309932 * 44.4 = -502.16 -> -502
    assert to_counts(gamma, 166.67) == 952
    assert to_counts(theta, 44.4) == -502
    assert to_counts(math.radians(1.0), 166.67) == 167
    assert to_counts(math.radians(-10.0), 44.4) == -444
    assert position_increment(0.0, 0.0, 221.8) == (0.0, 0.0)


def test_saccade_increment_eq13():
    assert saccade_increment(0.3, 3, 0.5) == pytest.approx(0.2)
    assert saccade_increment(-0.09, 3, 1.25) == pytest.approx(-0.024)
    with pytest.raises(ValueError):
        saccade_increment(0.1, 0, 1.0)
    with pytest.raises(ValueError):
        saccade_increment(0.1, 3, 0.0)


def test_centroid_filter_eq14():
    hist = [(5, (10.0, 20.0)), (6, (12.0, 22.0)), (7, (16.0, 30.0))]
    # 0.6*16 + 0.3*12 + 0.1*10 = 14.2 ; 0.6*30 + 0.3*22 + 0.1*20 = 26.6
    assert centroid_filter(hist) == pytest.approx((14.2, 26.6))
    # more history: only the last three count
    assert centroid_filter([(1, (0.0, 0.0))] + hist) == pytest.approx((14.2, 26.6))
    # not consecutive -> raw latest
    assert centroid_filter([(4, (10.0, 20.0)), (6, (12.0, 22.0)), (7, (16.0, 30.0))]) == (
        16.0,
        30.0,
    )
    assert centroid_filter([(5, (10.0, 20.0)), (6, (12.0, 22.0)), (8, (16.0, 30.0))]) == (
        16.0,
        30.0,
    )
    # fewer than three -> raw latest
    assert centroid_filter([(6, (12.0, 22.0)), (7, (16.0, 30.0))]) == (16.0, 30.0)
    assert centroid_filter([(7, (16.0, 30.0))]) == (16.0, 30.0)
    with pytest.raises(ValueError):
        centroid_filter([])


def test_in_region_edges():
    assert in_region(5.0, -5.0, 10)
    assert in_region(0.0, 0.0, 10)
    assert not in_region(5.01, 0.0, 10)
    assert not in_region(0.0, -5.01, 10)
    # integer pixel columns inside the 10 x 10 region about cx = 79.5: 75..84, ten of them
    cols = [x for x in range(160) if in_region(x - 79.5, 0.0, 10)]
    assert cols == list(range(75, 85))


def test_vergence_velocity():
    f, q, dt = 221.8, 3.0, 0.5
    # target at e_x = 10 on the dominant image, at 10 - 22.18 on the non-dominant one
    inc = math.atan((10 - 22.18) / f) - math.atan(10 / f)
    assert vergence_velocity(0.02, 10.0, -22.18, f, q, dt) == pytest.approx(0.02 + inc / 1.5)
    assert vergence_velocity(0.02, 10.0, None, f, q, dt) == 0.02
    assert vergence_velocity(0.0, 0.0, 0.0, f, q, dt) == 0.0
    # at the centre, d = 22.18 px -> atan(0.1) over q dt
    assert vergence_velocity(0.0, 0.0, 22.18, f, q, dt) == pytest.approx(math.atan(0.1) / 1.5)


def test_a_stale_disparity_is_less_the_vergence_turned_since() -> None:
    f, q, dt = 221.8, 3.0, 0.04
    # d = 22.18 px at the centre: atan(0.1) to turn; 0.06 rad turned already: 0.04 left
    left = math.atan(0.1) - 0.06
    got = vergence_velocity(0.0, 0.0, 22.18, f, q, dt, turned=0.06)
    assert got == pytest.approx(left / (q * dt))


def _stale_pursuit(mode: str, frames: int = 50, **bounds: bool) -> list[float]:
    """The relative vergence (rad) of a head pursuing a target whose disparity was -20 px at
    relative vergence 0 and is void from then on, frame after frame (``bounds``: the
    vergence bounds, by default the defaults')."""
    from dataclasses import replace

    from tracker import Params
    from tracker.dynamic_list import Entry
    from tracker.fixation import _pursue
    from tracker.types import HeadState

    p = Params(stale_disparity=mode, **bounds)
    entry = Entry(
        id=1, centroid=(79.5, 59.5), npix=100, density=1.0, rect=(70, 50, 89, 69),
        velocity=(0.0, 0.0), disparity=None, disparity_v=None, occurrences=20,
        birth_frame=1, birth_t=0.0, frame=20, t=1.0, head=HeadState(),
        search=np.zeros((21, 21), np.uint8), history=[(20, (79.5, 59.5))],
        last_disparity=-20.0, last_disparity_vergence=0.0,
    )  # fmt: skip
    head, out = HeadState(), []
    for _ in range(frames):
        cmd = _pursue(entry, head, (79.5, 59.5), dt=0.04, params=p).command
        head = replace(head, verg_nondom=head.verg_nondom + cmd.verg_nondom * 0.04)
        out.append(head.verg_nondom - head.verg_dom)
    return out


def test_a_void_disparity_makes_one_correction_not_a_runaway() -> None:
    """Compensated: the -20 px correction (atan(-20 / f_u) = -0.0899 rad) is made once: each
    frame turns 1/q of what is left (q = 3: (2/3)^k of it is left after k frames), and the
    camera then moves with the dominant one. The paper's rule re-applies the whole correction
    every frame: after 2 s (50 frames at 25 fps) it has turned 16.7 times as far, or, with
    the default vergence bounds, to 30 degrees of convergence and no further."""
    from tracker import Params

    inc = math.atan(-20.0 / Params().f_u)
    compensated = _stale_pursuit("compensated")
    for k in (0, 2, 9):
        assert compensated[k] == pytest.approx(inc * (1.0 - (2.0 / 3.0) ** (k + 1)), rel=1e-9)
    assert compensated[-1] == pytest.approx(inc, abs=1e-9)
    paper = _stale_pursuit("paper", vergence_bounds=False)
    assert paper[-1] == pytest.approx(50 * inc / 3.0, rel=1e-6)
    bounded = _stale_pursuit("paper")
    assert min(bounded) >= -math.radians(30.0) - 1e-9
    assert bounded[-1] == pytest.approx(-math.radians(30.0), abs=1e-4)


# --------------------------------------------------------------------------------------------
# 9. metric (eq. 15)
# --------------------------------------------------------------------------------------------


def test_lock_on_rate_eq15():
    assert lock_on_rate(7, 10) == pytest.approx(0.7)
    assert lock_on_rate(0, 4) == 0.0
    assert lock_on_rate(5, 5) == 1.0
    assert lock_on_rate(0, 0) is None
    with pytest.raises(ValueError):
        lock_on_rate(6, 5)
    with pytest.raises(ValueError):
        lock_on_rate(-1, 5)


def test_in_window_edges():
    # 160 x 120: centre (79.5, 59.5); 30 x 30 window -> |dx|, |dy| <= 15
    assert in_window((64.5, 59.5), 160, 120, 30)
    assert in_window((94.5, 74.5), 160, 120, 30)
    assert in_window((94.5, 44.5), 160, 120, 30)
    assert not in_window((64.4, 59.5), 160, 120, 30)
    assert not in_window((94.6, 59.5), 160, 120, 30)
    assert not in_window((79.5, 74.6), 160, 120, 30)
    assert not in_window(None, 160, 120, 30)
    cols = [x for x in range(160) if in_window((float(x), 59.5), 160, 120, 30)]
    assert cols == list(range(65, 95))  # exactly 30 pixel columns
    rows = [y for y in range(120) if in_window((79.5, float(y)), 160, 120, 30)]
    assert rows == list(range(45, 75))


def test_largest_keeps_the_targets_with_most_pixels_hand_computed():
    """Four targets of 5, 9, 9 and 1 px: the two largest are targets 1 and 2 (the ties kept
    in order); classes 0 and 3, and a class of no target (-1), map to -1."""
    from tracker.superclasses import Segments

    seg = Segments(
        centroid=np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0], [4.0, 4.0]]),
        npix=np.array([5, 9, 9, 1]),
        density=np.array([0.1, 0.2, 0.3, 0.4]),
        rect=np.arange(16).reshape(4, 4),
        of_class=np.array([0, 1, 2, 3, 1, -1]),
    )
    two = seg.largest(2)
    assert two.npix.tolist() == [9, 9] and two.centroid[:, 0].tolist() == [2.0, 3.0]
    assert two.density.tolist() == [0.2, 0.3] and two.rect[:, 0].tolist() == [4, 8]
    assert two.of_class.tolist() == [-1, 0, 1, -1, 0, -1]
    assert seg.largest(4) is seg


def test_a_frame_keeps_at_most_max_targets_the_largest():
    """100 blobs 6 px apart in the fovea (one of 3 x 3 px, the rest single pixels; L_d 1 px):
    the frame keeps MAX_TARGETS (64) targets, the 9-pixel one among them."""
    from tracker import Params, Tracker
    from tracker.engine import MAX_TARGETS

    motion = np.zeros((120, 160), np.uint8)
    ys, xs = np.mgrid[32:88:6, 42:118:6]
    pts = list(zip(ys.ravel(), xs.ravel(), strict=True))[:100]
    for y, x in pts:
        motion[y, x] = 1
    y0, x0 = pts[50]
    motion[y0 - 1 : y0 + 2, x0 - 1 : x0 + 2] = 1
    _, _, seg = Tracker(Params(l_d=1.0, object_gap=0.0))._segment(motion)
    assert MAX_TARGETS == 64 and len(seg) == 64
    assert int(seg.npix.max()) == 9
