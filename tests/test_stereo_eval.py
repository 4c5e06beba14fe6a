"""Registration on a real stereo pair with ground truth (Middlebury 2014 "motorcycle", as
scikit-image ships it), and the truth readers of :mod:`app.stereo_eval`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import skimage

from app.stereo_eval import evaluate, grid_points, load_case, load_truth, sgbm_scores
from tracker import Params
from tracker.params import PAPER

DATA = Path(skimage.__file__).parent / "data"


def _motorcycle(width: int):
    return load_case(
        DATA / "motorcycle_left.png",
        DATA / "motorcycle_right.png",
        DATA / "motorcycle_disp.npz",
        width,
    )


def test_a_pfm_truth_is_read_bottom_up_with_unknowns_as_nan(tmp_path) -> None:
    # a 3 x 2 little-endian PFM: rows are stored bottom first; inf and 0 are unknown
    rows_bottom_first = np.array([[4.0, np.inf, 6.0], [1.0, 2.0, 0.0]], "<f4")
    path = tmp_path / "disp.pfm"
    path.write_bytes(b"Pf\n3 2\n-1.0\n" + rows_bottom_first.tobytes())
    got = load_truth(path)
    np.testing.assert_array_equal(got[0], [1.0, 2.0, np.nan])
    np.testing.assert_array_equal(got[1], [4.0, np.nan, 6.0])


def test_the_case_is_resized_with_its_disparities_in_the_tracker_convention() -> None:
    full, small = _motorcycle(741), _motorcycle(160)
    assert small.left.shape == (108, 160)  # 500 * 160 / 741 = 108
    # d = x_right - x_left is negative for a Middlebury disparity, and scales with the width
    ratio = np.nanmedian(small.truth) / np.nanmedian(full.truth)
    assert np.nanmax(small.truth) < 0 and ratio == pytest.approx(160 / 741, rel=0.05)


def test_the_left_right_check_trades_wrong_disparities_for_void_ones() -> None:
    case = _motorcycle(160)
    pts = grid_points(case.left, case.truth)
    paper = evaluate(case, Params().replace(**PAPER), pts)
    checked = evaluate(case, Params(), pts)
    sgbm = sgbm_scores(case, pts)
    assert paper["points"] == checked["points"] == sgbm["points"] == len(pts) >= 200
    # measured: within 1 px 0.76 -> 0.90, gross 0.19 -> 0.06, void 0.02 -> 0.23 (SGBM 0.87,
    # 0.09, 0.08)
    assert paper["within_1px"] <= 0.80 and paper["gross"] >= 0.15
    assert checked["within_1px"] >= 0.88 and checked["gross"] <= 0.08
    assert checked["void"] <= 0.25
    assert checked["within_1px"] > sgbm["within_1px"] and checked["gross"] < sgbm["gross"]
    # every point void with the check was registered without it: it only removes
    assert np.all(np.isnan(checked["disparity"]) >= np.isnan(paper["disparity"]))


def test_otelo_eval_stereo_reports_both_matchers_and_draws_each_point(tmp_path, capsys) -> None:
    import cv2

    from app.cli import main

    pic, out = tmp_path / "p.png", tmp_path / "r.json"
    files = [str(DATA / f"motorcycle_{n}") for n in ("left.png", "right.png", "disp.npz")]
    assert main(["eval-stereo", *files, "--picture", str(pic), "--json", str(out)]) == 0
    import json

    got = json.loads(out.read_text())
    case = _motorcycle(160)
    want = evaluate(case, Params(), grid_points(case.left, case.truth))
    assert got["otelo"]["within_1px"] == pytest.approx(want["within_1px"])
    assert got["otelo"]["void"] == pytest.approx(want["void"])
    # the points the right camera does not see, and the shares over the others
    assert 0.0 < got["otelo"]["occluded"] < 0.2 and got["otelo"]["occluded"] == want["occluded"]
    assert got["otelo"]["nonocc"]["within_1px"] == pytest.approx(want["nonocc"]["within_1px"])
    assert got["otelo"]["nonocc"]["points"] < got["otelo"]["points"]
    assert got["sgbm"]["points"] == want["points"]
    img = cv2.imread(str(pic))
    assert img.shape == (108 * 3 + 2 * 22, 160 * 3, 3)  # 3x zoom, the title and legend lines
    assert got["matcher"] == "pyramid" and got["preset"] == "defaults"  # what was measured
    assert got["params"] == Params().to_dict()
    assert "otelo (pyramid)" in capsys.readouterr().out
    # bad input names the argument and writes nothing
    bad = tmp_path / "q.png"
    assert main(["eval-stereo", "nope.png", *files[1:], "--picture", str(bad)]) == 2
    assert "LEFT: no such file" in capsys.readouterr().err and not bad.exists()
    assert main(["eval-stereo", *files, "--width", "5000", "--picture", str(bad)]) == 2
    assert "width must be between 16 and 741" in capsys.readouterr().err and not bad.exists()
    assert main(["eval-stereo", "--chessboard", str(tmp_path), "--picture", str(bad)]) == 2
    assert "no picture is drawn for --chessboard" in capsys.readouterr().err
    assert not bad.exists()


def test_eval_stereo_set_changes_the_matcher_and_refuses_what_is_out_of_range(
    tmp_path, capsys
) -> None:
    import json

    from app.cli import main

    files = [str(DATA / f"motorcycle_{n}") for n in ("left.png", "right.png", "disp.npz")]
    pic, out = tmp_path / "p.png", tmp_path / "r.json"
    args = ["eval-stereo", *files, "--picture", str(pic), "--json", str(out)]
    assert main([*args, "--set", "disparity_matcher=census"]) == 0
    case = _motorcycle(160)
    want = evaluate(case, Params(disparity_matcher="census"), grid_points(case.left, case.truth))
    got = json.loads(out.read_text())["otelo"]
    assert got["within_1px"] == pytest.approx(want["within_1px"])
    assert got["void"] == pytest.approx(want["void"])
    capsys.readouterr()
    pic.unlink()
    assert main([*args, "--set", "census_support=0"]) == 2
    assert "census_support: must be in [1, 15]; got 0" in capsys.readouterr().err
    assert main([*args, "--set", "census_support"]) == 2
    assert "--set: expected NAME=VALUE; got 'census_support'" in capsys.readouterr().err
    assert not pic.exists()


def test_eval_stereo_refuses_truth_and_picture_it_cannot_use_before_the_run(
    tmp_path, capsys
) -> None:
    """A new-user trial: a colour image as GT was said to differ in size, a truncated PFM gave
    numpy's reshape message, and a --picture folder or extension ended the finished run in a
    traceback. Each is one line naming the file, and nothing is written."""
    import cv2

    from app.cli import main

    files = [str(DATA / f"motorcycle_{n}") for n in ("left.png", "right.png")]
    short = tmp_path / "short.pfm"
    short.write_bytes(b"Pf\n741 500\n-1.0\n" + np.zeros(10, "<f4").tobytes())
    npy = tmp_path / "d.npy"
    np.save(npy, np.zeros((2, 2)))
    fake = tmp_path / "fake.npz"  # a .npy file under an .npz name: np.load gives no archive
    fake.write_bytes(npy.read_bytes())
    negative = tmp_path / "neg.pfm"
    negative.write_bytes(b"Pf\n-3 2\n-1.0\n" + np.zeros(6, "<f4").tobytes())
    out = tmp_path / "r.json"
    for gt, said in [
        (files[0], f"GT: {files[0]} is 500 x 741 x 3; a disparity map is one channel, H x W"),
        (str(short), f"GT: {short}: truncated PFM (10 of 370500 values for 741 x 500)"),
        (str(npy), f"GT: cannot read {npy}; expected PFM, PNG (16-bit: 1/256 px; 8-bit"),
        (str(fake), f"GT: cannot read {fake} as NPZ ("),
        (str(negative), f"GT: {negative}: the PFM header's size -3 x 2 is not positive"),
    ]:
        assert main(["eval-stereo", *files, gt, "--json", str(out)]) == 2
        err = capsys.readouterr().err
        assert said in err and err.count("\n") == 1, err
    gt = str(DATA / "motorcycle_disp.npz")
    for pic, said in [
        (tmp_path, "is a folder; give a file name"),
        (tmp_path / "noext", "OpenCV writes no image of that extension (give .png or .jpg)"),
    ]:
        assert main(["eval-stereo", *files, gt, "--picture", str(pic), "--json", str(out)]) == 2
        assert f"--picture {pic}: {said}" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "noext").exists()
    # an 8-bit PNG truth is in whole pixels, a 16-bit one in 1/256 px
    eight, sixteen = tmp_path / "d8.png", tmp_path / "d16.png"
    cv2.imwrite(str(eight), np.full((2, 3), 7, np.uint8))
    cv2.imwrite(str(sixteen), np.full((2, 3), 7 * 256, np.uint16))
    np.testing.assert_array_equal(load_truth(eight), np.full((2, 3), 7.0))
    np.testing.assert_array_equal(load_truth(sixteen), np.full((2, 3), 7.0))
    assert main(["eval-stereo", "--chessboard", str(tmp_path / "none")]) == 2
    assert f"--chessboard: no such folder {tmp_path / 'none'}" in capsys.readouterr().err


def test_eval_stereo_without_picture_writes_the_named_default(tmp_path, monkeypatch, capsys):
    from app.cli import main
    from app.stereo_eval import DEFAULT_PICTURE

    monkeypatch.chdir(tmp_path)
    files = [str(DATA / f"motorcycle_{n}") for n in ("left.png", "right.png", "disp.npz")]
    assert main(["eval-stereo", *files]) == 0
    assert f"picture: {DEFAULT_PICTURE}" in capsys.readouterr().out
    assert (tmp_path / DEFAULT_PICTURE).is_file()


def test_occlusion_in_the_right_image_hand_computed() -> None:
    """A bar 4 px wide at disparity -6 (near) over a background at -2 (tracker convention,
    x_R - x_L), one row: left columns 10-13 land on right columns 4-7; the background's
    columns 6-9 land on 4-7 too, behind the bar: occluded. Column 5 lands on 3, seen; column
    1 on -1, off the right image: not seen either."""
    from app.stereo_eval import occluded_in_right

    truth = np.full((1, 20), -2.0)
    truth[0, 10:14] = -6.0
    truth[0, 0] = np.nan  # unknown: never occluded, never occluding
    occ = occluded_in_right(truth)
    assert np.flatnonzero(occ[0]).tolist() == [1, 6, 7, 8, 9]  # 1 lands on -1: off the image
    # a bar nearer by less than the margin (1 px of disparity) occludes nothing: at -2.9
    # its column 10 lands on 7 (rint 7.1) as the background's column 9 does
    truth[0, 10:14] = -2.9
    assert np.flatnonzero(occluded_in_right(truth)[0]).tolist() == [1]
    assert np.flatnonzero(occluded_in_right(truth, margin=0.0)[0]).tolist() == [1, 9]
    # a pixel carried off the right image is not seen either: column 1 at -2 lands on -1
    assert occluded_in_right(np.full((1, 20), -2.0))[0].tolist() == [True, True] + [False] * 18


OPENCV_DATA = Path("/usr/share/doc/opencv-doc/examples/data")


def test_the_chessboard_truth_pairs_each_left_corner_with_its_right_corner() -> None:
    import cv2

    from app.stereo_eval import chessboard_scores, chessboard_truth

    if not (OPENCV_DATA / "left01.jpg").is_file():
        pytest.skip("opencv-doc's chessboard pairs missing: apt-get install opencv-doc")
    left = cv2.imread(str(OPENCV_DATA / "left01.jpg"), cv2.IMREAD_GRAYSCALE)
    right = cv2.imread(str(OPENCV_DATA / "right01.jpg"), cv2.IMREAD_GRAYSCALE)
    pts, d = chessboard_truth(left, right)
    assert pts.shape == (54, 2)  # 9 x 6 inner corners
    # one board at one depth: every corner's disparity within a few pixels of the others'
    assert -140.0 < d.min() and d.max() < -110.0
    pairs = [(OPENCV_DATA / f"left{k:02d}.jpg", OPENCV_DATA / f"right{k:02d}.jpg") for k in (1, 2)]
    r = chessboard_scores(pairs, Params(), 160)
    assert r["pairs_used"] == 2 and r["points"] == 108


def test_the_truth_span_marks_the_points_about_a_depth_step_hand_computed() -> None:
    """A step from 10 to 20 px of disparity between full-resolution columns 29 and 30, the
    image resized to a third: each tested pixel's 3 x 3 footprint is the 9 x 9 full-resolution
    pixels about its centre sample (column 3 j + 1), so columns j whose 3 j + 1 lies in 26..33
    (j = 9, 10: full-resolution columns 24-32 and 27-35) mix both surfaces: a span of 10 px at
    full resolution, 10/3 at the tested scale; the others span 0."""
    from app.stereo_eval import EDGE_SPAN, truth_span

    full = np.full((30, 60), 10.0, np.float32)
    full[:, 30:] = 20.0
    full[0, 0] = np.nan  # unknown samples are left out of the range
    span = truth_span(full, (20, 10), 1.0 / 3.0)
    assert span.shape == (10, 20)
    assert np.flatnonzero(span[5] > 0).tolist() == [9, 10]
    assert span[5, 9:11] == pytest.approx([10.0 / 3.0] * 2)
    assert np.all(span[:, 9:11] > EDGE_SPAN) and np.all(span[:, :9] == 0.0)
    assert np.all(span[:, 11:] == 0.0)


def test_a_resized_pixels_truth_is_the_sample_at_its_centre(tmp_path) -> None:
    """Full-resolution disparities 1..80 along an 80-column row (column c holds c + 1),
    resized to 16 columns (scale 0.2): pixel x averages columns 5 x .. 5 x + 4, centre
    5 x + 2, so its truth is (5 x + 3) * 0.2 = x + 0.6, negated (the tracker's convention);
    the footprint's first column would give x + 0.2, the truth from half a pixel left."""
    import cv2

    disp = np.tile(np.arange(1, 81, dtype=np.float32), (40, 1))
    grey = np.tile((np.arange(80) * 3).astype(np.uint8), (40, 1))
    paths = []
    for name in ("l.png", "r.png"):
        cv2.imwrite(str(tmp_path / name), grey)
        paths.append(tmp_path / name)
    np.savez(tmp_path / "gt.npz", disp)
    case = load_case(paths[0], paths[1], tmp_path / "gt.npz", 16)
    assert case.truth.shape == (8, 16)
    np.testing.assert_allclose(case.truth[3], -(np.arange(16) + 0.6), rtol=1e-6)


def test_the_pixel_span_is_the_range_over_a_pixels_own_footprint_hand_computed() -> None:
    """Truth 10 px in columns 0-2 and 16 in column 3 of a 4 x 4 image, one sample unknown;
    resized to 2 x 2 (scale 0.5) each pixel covers 2 x 2 samples: the right ones mix 10 and
    16, a span of 6 at full resolution, 3 at the tested scale. Resized to 3 wide (scale 0.75)
    pixel columns start at floor(x / 0.75) = 0, 1, 2: the last covers columns 2-3."""
    from app.stereo_eval import pixel_span

    full = np.full((4, 4), 10.0, np.float32)
    full[:, 3] = 16.0
    full[0, 0] = np.nan
    np.testing.assert_allclose(pixel_span(full, (2, 2), 0.5), [[0.0, 3.0], [0.0, 3.0]])
    np.testing.assert_allclose(pixel_span(full, (3, 3), 0.75)[1], [0.0, 0.0, 4.5])
    # the motorcycle: some points mix surfaces in their own pixel, fewer than on the 3 x 3
    case = _motorcycle(160)
    pts = grid_points(case.left, case.truth)
    got = evaluate(case, Params(), pts)
    # measured: 6.9 % mixed, 15.3 % occluded or mixed (9.5 % occluded), 26.0 % on an edge
    assert 0.05 < got["mixed"] < got["depth_edge"]
    assert max(got["mixed"], got["occluded"]) < got["no_answer"] <= got["mixed"] + got["occluded"]


def test_the_shares_off_and_on_depth_edges_split_the_points() -> None:
    case = _motorcycle(160)
    pts = grid_points(case.left, case.truth)
    got = evaluate(case, Params(), pts)
    off, on = got["off_edges"], got["on_edges"]
    assert off["points"] + on["points"] == got["points"]
    assert got["depth_edge"] == pytest.approx(on["points"] / got["points"])
    # measured: 26.0 % of the points on an edge; off them within 1 px 94.5 %, gross 1.2 %,
    # void 14.9 %; on them 69.4, 25.0, 47.1 %: the wrong disparities lie on the edges
    assert 0.15 <= got["depth_edge"] <= 0.35
    assert off["gross"] <= 0.02 < 0.15 <= on["gross"]
    assert off["within_1px"] >= 0.93 and off["void"] < on["void"]
