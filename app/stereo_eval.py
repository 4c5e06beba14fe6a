"""Binocular registration against a stereo pair with ground truth (``otelo eval-stereo``).

The points tested are the textured points of a regular grid of the dominant (left) image:
every ``step`` pixels where the Sobel gradient magnitude exceeds ``min_gradient`` and the
truth is known. Both images and the truth are resized to ``width`` pixels wide (disparities
scaled alike). The tracker's convention is ``d = x_nondominant - x_dominant``, the negative
of a Middlebury disparity. Shares: ``within_1px`` and ``gross`` (error > 2 px) of the
non-void registrations, ``void`` of all points. OpenCV's StereoSGBM (block 5) on the same
points is the reference (its void: no valid disparity there).

**Occluded points** (:func:`occluded_in_right`). A point of the left image that the right
camera does not see has no right match: any disparity registered there is wrong, and void is
the right answer. The truth of the left image tells which they are (Middlebury ships such
masks, ``mask0nocc``; scikit-image's copy of the pair does not): a left pixel is occluded when
a nearer one lands on the same right pixel, or when it lands off the right image. The shares
are also given over the points that are not occluded (``nonocc``, as Middlebury's tables give
them) and, for the occluded ones, the share declared void (``occluded_void``). On the
motorcycle pair 25 of the 262 points at 160 px are occluded (9.5 %), 79 of 829 at 320 and 198
of 2439 at 640; 4 of the 11, 17 of the 41 and 33 of the 120 registrations off by more than 2
px (defaults) lie on them.

**Depth edges** (:func:`truth_span`). The grid's points are textured, and texture often is an
object's outline: a tested pixel there is an area mean of two surfaces, and its one truth
(the full-resolution sample nearest its centre, :func:`load_case`) stands for either. A point
lies on a depth edge when the full-resolution truth over its 3 x 3 footprint spans more than
:data:`EDGE_SPAN` px at the tested scale; the shares are also given off and on the edges
(``off_edges``, ``on_edges``; SGBM's ``off_edges`` beside them). On the motorcycle at 160 px
26.0 % of the points lie on an edge and hold 9 of the 11 gross errors (off the edges within 1
px 94.5 %, gross 1.2 %, void 14.9 %; SGBM there 95.6, 1.1, 6.7 %); at 640 px (the pair is 741
px wide) 7.7 % do, and off them the registration gives 88.7 / 6.6 / 41.7 % (SGBM 91.8 / 5.4 /
9.5): there the matcher, not the edges, falls short.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from app.argtypes import output_error
from app.environment import package_versions
from tracker import Params
from tracker.registration import pyramid, register_with

__all__ = [
    "StereoCase",
    "load_truth",
    "load_case",
    "grid_points",
    "occluded_in_right",
    "evaluate",
    "sgbm_scores",
]


@dataclass(frozen=True)
class StereoCase:
    """A rectified pair at the tested width and its truth (tracker convention, NaN unknown);
    ``span``: per pixel, the range of the full-resolution truth over its 3 x 3 footprint, at
    the tested scale (:func:`truth_span`; None when not computed); ``pixel_span``: the same
    over the pixel's own footprint (:func:`pixel_span`)."""

    left: np.ndarray
    right: np.ndarray
    truth: np.ndarray
    span: np.ndarray | None = None
    pixel_span: np.ndarray | None = None


TRUTH_FORMATS = "PFM, PNG (16-bit: 1/256 px; 8-bit: whole px) or NPZ (its first array)"
"""The ground-truth disparity files read (:func:`load_truth`), as its errors name them."""


def load_truth(path: str | Path) -> np.ndarray:
    """A Middlebury disparity map (:data:`TRUTH_FORMATS`) as float32 with NaN where unknown
    (inf or 0); ValueError naming the file when it is none."""
    p = Path(path)
    if p.suffix.lower() == ".npz":
        try:
            with np.load(p) as z:
                gt = np.asarray(z[z.files[0]], np.float32)
        except (OSError, ValueError, IndexError, TypeError) as exc:  # TypeError: a .npy file
            raise ValueError(f"GT: cannot read {p} as NPZ ({exc})") from None
    elif p.suffix.lower() == ".pfm":
        gt = _read_pfm(p)
    else:
        raw = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise ValueError(f"GT: cannot read {p}; expected {TRUTH_FORMATS}")
        gt = raw.astype(np.float32) / (256.0 if raw.dtype == np.uint16 else 1.0)
    if gt.ndim != 2:  # a colour image given as the truth, say
        raise ValueError(
            f"GT: {p} is {' x '.join(map(str, gt.shape))}; a disparity map is one channel, "
            f"H x W ({TRUTH_FORMATS})"
        )
    gt = gt.copy()
    gt[~np.isfinite(gt) | (gt <= 0)] = np.nan
    return gt


def _read_pfm(path: Path) -> np.ndarray:
    with open(path, "rb") as f:
        kind = f.readline().strip()
        if kind not in (b"Pf", b"PF"):
            raise ValueError(f"GT: {path} is not a PFM file")
        try:
            w, h = (int(v) for v in f.readline().split())
            scale = float(f.readline())
        except ValueError:
            raise ValueError(f"GT: {path}: the PFM header's size or scale is unreadable") from None
        if w <= 0 or h <= 0:
            raise ValueError(f"GT: {path}: the PFM header's size {w} x {h} is not positive")
        data = np.fromfile(f, "<f4" if scale < 0 else ">f4")
    channels = 3 if kind == b"PF" else 1
    if data.size < w * h * channels:
        raise ValueError(
            f"GT: {path}: truncated PFM ({data.size} of {w * h * channels} values for {w} x {h})"
        )
    img = data[: w * h * channels].reshape(h, w, channels)[..., 0]
    return np.flipud(img).astype(np.float32)


def load_case(left: str | Path, right: str | Path, gt: str | Path, width: int) -> StereoCase:
    """Read, convert to grey, resize to ``width`` (area), and scale the truth alike.

    A resized pixel's truth is the full-resolution sample nearest its centre (OpenCV's
    ``INTER_NEAREST_EXACT``): the pixel ``x`` averages full-resolution columns ``x / s`` to
    ``(x + 1) / s``, whose centre is ``(x + 0.5) / s``. (``INTER_NEAREST`` takes column
    ``floor(x / s)``, the footprint's first: half a tested pixel off, which at a depth edge
    gives a point the truth of the surface beside it.)"""
    imgs = []
    for name, path in (("LEFT", left), ("RIGHT", right), ("GT", gt)):
        if not Path(path).is_file():
            raise ValueError(f"{name}: no such file {path}")
    for name, path in (("LEFT", left), ("RIGHT", right)):
        im = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if im is None:
            raise ValueError(f"{name}: cannot read {path}")
        imgs.append(im)
    truth = load_truth(gt)
    h0, w0 = imgs[0].shape
    if imgs[1].shape != (h0, w0) or truth.shape != (h0, w0):
        raise ValueError(
            f"LEFT, RIGHT and GT must have one size; got {imgs[0].shape}, {imgs[1].shape}, "
            f"{truth.shape}"
        )
    if not 16 <= width <= w0:
        raise ValueError(f"width must be between 16 and {w0}; got {width}")
    small, s = _resized(imgs, width)
    size = (small[0].shape[1], small[0].shape[0])
    gt_small = cv2.resize(truth, size, interpolation=cv2.INTER_NEAREST_EXACT) * s
    span = truth_span(truth, size, s)
    own = pixel_span(truth, size, s)
    return StereoCase(small[0], small[1], -gt_small, span, own)  # tracker convention: x_R - x_L


def truth_span(truth: np.ndarray, size: tuple[int, int], scale: float) -> np.ndarray:
    """Per pixel of the resized image (``size`` = (w, h)), the range of the full-resolution
    ``truth`` (NaN unknown) over the footprint of its 3 x 3 neighbourhood, times ``scale``:
    the disparities the area-resized pixels about a point mix. Over ``EDGE_SPAN`` px the
    point lies on a depth edge, where a tested pixel's one truth (the nearest full-resolution
    sample) stands for two surfaces (module docstring). 0 where nothing is known."""
    k = max(1, int(round(3.0 / scale)))
    kernel = np.ones((k, k), np.uint8)
    known = np.isfinite(truth)
    edge = {"borderType": cv2.BORDER_REPLICATE}  # the default border is +/- FLT_MAX
    hi = cv2.dilate(np.where(known, truth, -np.inf).astype(np.float32), kernel, **edge)
    lo = cv2.erode(np.where(known, truth, np.inf).astype(np.float32), kernel, **edge)
    both = np.isfinite(hi) & np.isfinite(lo)
    rng = np.zeros(hi.shape, np.float32)
    rng[both] = hi[both] - lo[both]
    return cv2.resize(rng, size, interpolation=cv2.INTER_NEAREST_EXACT) * scale


def pixel_span(truth: np.ndarray, size: tuple[int, int], scale: float) -> np.ndarray:
    """Per pixel of the resized image (``size`` = (w, h)), the range of the full-resolution
    ``truth`` (NaN unknown) over the pixel's own footprint, times ``scale``: the full-resolution
    pixels whose top-left corner lies in it (columns ``floor(x / scale)`` to ``floor((x + 1) /
    scale) - 1``, rows alike). Over ``EDGE_SPAN`` px the pixel itself mixes two surfaces, and
    no disparity is right for the whole of it (module docstring). 0 where nothing is known."""
    w, h = size
    h0, w0 = truth.shape
    cols = np.minimum(np.floor(np.arange(w) / scale).astype(int), w0 - 1)
    rows = np.minimum(np.floor(np.arange(h) / scale).astype(int), h0 - 1)
    known = np.isfinite(truth)
    hi = np.where(known, truth, -np.inf)
    lo = np.where(known, truth, np.inf)
    hi = np.maximum.reduceat(np.maximum.reduceat(hi, rows, axis=0), cols, axis=1)
    lo = np.minimum.reduceat(np.minimum.reduceat(lo, rows, axis=0), cols, axis=1)
    both = np.isfinite(hi) & np.isfinite(lo)
    return np.where(both, hi - lo, 0.0).astype(np.float32) * scale


EDGE_SPAN = 2.0
"""Truth span (px, :func:`truth_span`) over which a point lies on a depth edge: the gross
error's bound, past which one truth cannot stand for the point."""


def _on_edge(case: StereoCase, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Whether each point ``(xs, ys)`` lies on a depth edge (:data:`EDGE_SPAN`); none does
    when the case has no span."""
    return _over_edge_span(case.span, xs, ys)


def _over_edge_span(span: np.ndarray | None, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Whether ``span`` (:func:`truth_span`, :func:`pixel_span`) exceeds :data:`EDGE_SPAN` at
    each point ``(xs, ys)``; nowhere when there is no span."""
    if span is None:
        return np.zeros(len(xs), bool)
    return span[ys, xs] > EDGE_SPAN


def _resized(images: list[np.ndarray], width: int) -> tuple[list[np.ndarray], float]:
    """Images of one size resized (area) to ``width`` pixels wide, and the scale used."""
    h0, w0 = images[0].shape
    s = width / w0
    size = (width, max(8, round(h0 * s)))
    return [cv2.resize(im, size, interpolation=cv2.INTER_AREA) for im in images], s


def grid_points(image: np.ndarray, truth: np.ndarray, step: int = 6, min_gradient: float = 60.0):
    """Textured grid points with known truth: ``(x, y)`` rows of an (N, 2) float array."""
    gx = cv2.Sobel(image, cv2.CV_32F, 1, 0)
    gy = cv2.Sobel(image, cv2.CV_32F, 0, 1)
    mag = np.hypot(gx, gy)
    h, w = image.shape
    ys, xs = np.mgrid[step // 2 : h : step, step // 2 : w : step]
    xs, ys = xs.ravel(), ys.ravel()
    keep = (mag[ys, xs] > min_gradient) & np.isfinite(truth[ys, xs])
    return np.column_stack([xs[keep], ys[keep]]).astype(np.float64)


def occluded_in_right(truth: np.ndarray, margin: float = 1.0) -> np.ndarray:
    """Left-image pixels that the right camera does not see (module docstring).

    ``truth`` is the left image's disparity in the tracker convention (``x_R - x_L``, NaN
    unknown). Every known pixel is carried to its right-image column, the nearest one (the
    most negative disparity) kept per column as a z-buffer does; a pixel is occluded when a
    pixel nearer than it by more than ``margin`` px of disparity lands within half a pixel
    of its column, or when its column lies off the right image. Returns a bool mask of
    ``truth``'s shape (False where unknown).
    """
    h, w = truth.shape
    known = np.isfinite(truth)
    target = np.rint(np.arange(w, dtype=np.float64)[None, :] + np.where(known, truth, 0.0))
    target = target.astype(np.int64)
    inside = known & (target >= 0) & (target < w)
    rows = np.repeat(np.arange(h), w).reshape(h, w)
    nearest = np.full((h, w), np.inf)
    np.minimum.at(nearest, (rows[inside], target[inside]), truth[inside])
    hidden = np.zeros((h, w), bool)
    hidden[inside] = nearest[rows[inside], target[inside]] < truth[inside] - margin
    return hidden | (known & ~inside)


def _shares(err: np.ndarray, void: np.ndarray) -> dict[str, Any]:
    n = int(err.size)
    ok = ~void
    k = int(ok.sum())
    return {
        "points": n,
        "within_1px": float((np.abs(err[ok]) <= 1.0).mean()) if k else None,
        "gross": float((np.abs(err[ok]) > 2.0).mean()) if k else None,
        "void": float(void.mean()) if n else None,
    }


def evaluate(case: StereoCase, params: Params, points: np.ndarray) -> dict[str, Any]:
    """The tracker's registration (eqs. 6-10 and the checks ``params`` switches on) at
    ``points``: shares, and per point ``(d, error)`` (NaN where void)."""
    p = params.scaled_to(case.left.shape[1])
    pd, pn = pyramid(case.left), pyramid(case.right)
    got = register_with(p, pd, pn, points)
    d = np.array([np.nan if g is None else g.d for g in got], np.float64)
    truth = case.truth[points[:, 1].astype(int), points[:, 0].astype(int)]
    void = np.isnan(d)
    err = np.where(void, 0.0, d - truth)
    xs, ys = points[:, 0].astype(int), points[:, 1].astype(int)
    occ = occluded_in_right(case.truth)[ys, xs]
    edge = _on_edge(case, xs, ys)
    mixed = _over_edge_span(case.pixel_span, xs, ys)
    return {
        **_shares(err, void),
        "occluded": float(occ.mean()) if occ.size else None,
        "mixed": float(mixed.mean()) if mixed.size else None,
        "no_answer": float((occ | mixed).mean()) if occ.size else None,
        "nonocc": _shares(err[~occ], void[~occ]),
        "occluded_void": float(void[occ].mean()) if occ.any() else None,
        "depth_edge": float(edge.mean()) if edge.size else None,
        "off_edges": _shares(err[~edge], void[~edge]),
        "on_edges": _shares(err[edge], void[edge]),
        "disparity": d,
        "error": np.where(void, np.nan, err),
    }


def sgbm_scores(case: StereoCase, points: np.ndarray, block: int = 5) -> dict[str, Any]:
    """OpenCV StereoSGBM on the same points (the reference to beat)."""
    w = case.left.shape[1]
    num = max(16, int(np.ceil(np.nanmax(-case.truth) * 1.2 / 16.0)) * 16)
    num = min(num, (w // 16) * 16 or 16)
    sgbm = cv2.StereoSGBM_create(
        minDisparity=0,
        numDisparities=num,
        blockSize=block,
        P1=8 * block * block,
        P2=32 * block * block,
        uniquenessRatio=10,
        mode=cv2.STEREO_SGBM_MODE_SGBM,
    )
    disp = sgbm.compute(case.left, case.right).astype(np.float32) / 16.0
    xs, ys = points[:, 0].astype(int), points[:, 1].astype(int)
    got = disp[ys, xs]
    void = got < 0
    truth = case.truth[ys, xs]
    err = np.where(void, 0.0, -got - truth)
    edge = _on_edge(case, xs, ys)
    return {**_shares(err, void), "off_edges": _shares(err[~edge], void[~edge])}


# --- the picture and the command ---------------------------------------------------------------
DEFAULT_PICTURE = "stereo-eval.png"
"""Where ``eval-stereo`` writes its picture without ``--picture``."""

ERROR_COLOURS = ((1.0, (80, 200, 80)), (2.0, (0, 200, 255)), (np.inf, (60, 60, 255)))
"""Point colours (BGR) by the absolute error's upper bound: within 1 px green, over 1 and
within 2 px amber, gross red; void points are blue crosses."""
VOID_COLOUR = (255, 120, 0)


def picture(
    case: StereoCase, points: np.ndarray, error: np.ndarray, zoom: int = 3, title: str = ""
) -> np.ndarray:
    """The dominant image (``zoom`` x) with each point coloured by its registration error,
    over a legend strip (``title`` on its first line, then the marks)."""
    img = cv2.cvtColor(case.left, cv2.COLOR_GRAY2BGR)
    img = cv2.resize(img, None, fx=zoom, fy=zoom, interpolation=cv2.INTER_NEAREST)
    for (x, y), e in zip(points, error, strict=True):
        c = (int(x * zoom + zoom // 2), int(y * zoom + zoom // 2))
        if np.isnan(e):
            cv2.drawMarker(img, c, VOID_COLOUR, cv2.MARKER_TILTED_CROSS, 2 * zoom, 1)
            continue
        colour = next(col for bound, col in ERROR_COLOURS if abs(e) <= bound)
        cv2.circle(img, c, max(1, zoom - 1), colour, -1)
    return np.vstack([img, _legend(img.shape[1], title)])


LEGEND_ROW = 22
"""Height (px) of a line of the picture's legend strip."""


def _legend(width: int, title: str = "") -> np.ndarray:
    """A strip naming the marks of :func:`picture`, as drawn there (a void point's cross),
    under ``title`` when one is given."""
    rows = 2 if title else 1
    strip = np.full((LEGEND_ROW * rows, width, 3), 255, np.uint8)
    if title:  # shrunk to the strip's width (a narrow pair's title had been cut off)
        scale = 0.4
        while scale > 0.2 and cv2.getTextSize(title, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] > (
            width - 12
        ):
            scale *= 0.95
        cv2.putText(strip, title, (6, 15), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 1)
    y = LEGEND_ROW * (rows - 1) + 11
    x = 6
    step = min(96, (width - 12) // 4)  # the four marks fit a narrow pair's picture too
    for text, colour in (
        ("<= 1 px", ERROR_COLOURS[0][1]),
        ("1-2 px", ERROR_COLOURS[1][1]),
        ("> 2 px", ERROR_COLOURS[2][1]),
        ("void", VOID_COLOUR),
    ):
        if text == "void":
            cv2.drawMarker(strip, (x + 4, y), colour, cv2.MARKER_TILTED_CROSS, 8, 1)
        else:
            cv2.circle(strip, (x + 4, y), 4, colour, -1)
        cv2.putText(strip, text, (x + 12, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
        x += step
    return strip


def add_parser(subparsers: Any) -> None:
    """Add ``eval-stereo`` to an argparse subparsers object (``func`` is set)."""
    e = subparsers.add_parser(
        "eval-stereo", help="registration against a stereo pair's ground-truth disparity"
    )
    e.add_argument("left", nargs="?", help="left (dominant) image")
    e.add_argument("right", nargs="?", help="right (non-dominant) image")
    e.add_argument("gt", nargs="?", help="ground-truth disparity of the left image (PFM, PNG, NPZ)")
    e.add_argument(
        "--chessboard",
        metavar="DIR",
        help="instead: the pairs leftNN.jpg/rightNN.jpg of DIR, truth from the board's corners",
    )
    e.add_argument("--width", type=int, default=160, help="width the pair is resized to")
    e.add_argument("--preset", default=None, help="parameter preset (default: Params())")
    e.add_argument(
        "--set",
        action="append",
        metavar="NAME=VALUE",
        help="a parameter changed from the preset, repeatable (e.g. --set "
        "disparity_matcher=census); out of range is refused, naming the field",
    )
    e.add_argument(
        "--picture",
        default=None,
        help=f"write the picture here (default: {DEFAULT_PICTURE}; not drawn for --chessboard)",
    )
    e.add_argument("--json", help="write the JSON result here")
    e.set_defaults(func=cmd_eval_stereo)


def cmd_eval_stereo(args: Any) -> int:
    """``otelo eval-stereo LEFT RIGHT GT``: shares of the tracker's and SGBM's registrations."""
    import json
    import sys

    from tracker import ParamError

    try:
        params = Params.preset(args.preset) if args.preset else Params()
        if args.set:
            from app.cli import set_changes

            try:
                params = params.replace_text(set_changes(args.set))
            except ValueError as exc:
                raise ValueError(f"--set: {exc}") from exc
        if args.chessboard:
            if args.picture:
                raise ValueError("--picture: no picture is drawn for --chessboard (use --json)")
            return _chessboard_command(args, params)
        if not (args.left and args.right and args.gt):
            raise ValueError("LEFT, RIGHT and GT are needed (or --chessboard DIR)")
        case = load_case(args.left, args.right, args.gt, args.width)
        where = args.picture or DEFAULT_PICTURE
        unwritable = output_error("--json", args.json) or _picture_error(where)
        if unwritable:
            raise ValueError(unwritable)
    except (ValueError, ParamError) as exc:
        print(f"otelo eval-stereo: {exc}", file=sys.stderr)
        return 2
    pts = grid_points(case.left, case.truth)
    ours = evaluate(case, params, pts)
    ref = sgbm_scores(case, pts)
    label = _label(params)
    result = {
        "width": args.width,
        **_measured(args, params),
        "otelo": {
            k: ours[k]
            for k in (
                "points",
                "within_1px",
                "gross",
                "void",
                "occluded",
                "mixed",
                "no_answer",
                "nonocc",
                "occluded_void",
                "depth_edge",
                "off_edges",
                "on_edges",
            )
        },
        "sgbm": ref,
        "versions": package_versions(),
    }
    for name, shown in (("otelo", label), ("sgbm", "opencv sgbm")):
        r = result[name]
        print(
            f"{shown:20s} {r['points']} points: within 1 px {_pc(r['within_1px'])} of "
            f"non-void, gross (> 2 px) {_pc(r['gross'])}, void {_pc(r['void'])}"
        )
    r = result["otelo"]
    print(
        f"       {_pc(r['occluded'])} of the points are occluded in the right image; on the "
        f"others: within 1 px {_pc(r['nonocc']['within_1px'])}, gross "
        f"{_pc(r['nonocc']['gross'])}, void {_pc(r['nonocc']['void'])}; occluded points "
        f"declared void {_pc(r['occluded_void'])}"
    )
    off, on = r["off_edges"], r["on_edges"]
    print(
        f"       {_pc(r['depth_edge'])} of the points lie on a depth edge (the truth spans over "
        f"{EDGE_SPAN:g} px about them); off the edges: within 1 px {_pc(off['within_1px'])}, "
        f"gross {_pc(off['gross'])}, void {_pc(off['void'])}; on them: within 1 px "
        f"{_pc(on['within_1px'])}, gross {_pc(on['gross'])}, void {_pc(on['void'])} (sgbm off "
        f"the edges: {_pc(ref['off_edges']['within_1px'])}, {_pc(ref['off_edges']['gross'])}, "
        f"{_pc(ref['off_edges']['void'])})"
    )
    print(
        f"       {_pc(r['mixed'])} of the points mix surfaces over {EDGE_SPAN:g} px apart in "
        f"their own pixel; with the occluded ones, {_pc(r['no_answer'])} have no one right "
        "disparity"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
        print(f"result written to {args.json}")
    title = (
        f"{label} at {args.width} px: within 1 px {_pc(r['within_1px'])}, gross "
        f"{_pc(r['gross'])}, void {_pc(r['void'])} of {r['points']} points"
    )
    if not cv2.imwrite(where, picture(case, pts, ours["error"], title=title)):
        print(f"otelo eval-stereo: --picture {where}: could not be written", file=sys.stderr)
        return 1
    print(f"picture: {where}")
    return 0


def _label(params: Params) -> str:
    """How a result names the tracker's registration: ``otelo (MATCHER)``."""
    return f"otelo ({params.disparity_matcher})"


def _measured(args: Any, params: Params) -> dict[str, Any]:
    """What a result was measured with: the matcher, the preset and ``--set`` changes, and
    every parameter (two results' files had been told apart only by their figures)."""
    return {
        "matcher": params.disparity_matcher,
        "preset": args.preset or "defaults",
        "set": list(args.set or []),
        "params": params.to_dict(),
    }


def _picture_error(path: str) -> str | None:
    """Why the picture cannot be written to ``path`` (checked before the work, as ``--json``:
    a folder or an unknown extension had ended the finished run in a traceback, a missing
    folder in no file and exit status 0), or None; its folder is made."""
    if not Path(path).is_dir() and not cv2.haveImageWriter(path):
        return f"--picture {path}: OpenCV writes no image of that extension (give .png or .jpg)"
    return output_error("--picture", path)


def _chessboard_command(args: Any, params: Params) -> int:
    import json

    folder = Path(args.chessboard)
    if not folder.is_dir():
        raise ValueError(f"--chessboard: no such folder {folder}")
    unwritable = output_error("--json", args.json)
    if unwritable:
        raise ValueError(unwritable)
    pairs = [
        (lp, folder / ("right" + lp.name[len("left") :]))
        for lp in sorted(folder.glob("left[0-9][0-9].jpg"))
        if (folder / ("right" + lp.name[len("left") :])).is_file()
    ]
    if not pairs:
        raise ValueError(f"--chessboard: no leftNN.jpg / rightNN.jpg pairs in {folder}")
    r = chessboard_scores(pairs, params, args.width)
    print(
        f"{_label(params)} {r['points']} corners of {r['pairs_used']} pairs: "
        "within 1 px "
        f"{_pc(r['within_1px'])} of non-void, gross (> 2 px) {_pc(r['gross'])}, "
        f"void {_pc(r['void'])}"
    )
    if args.json:
        result = {
            "width": args.width,
            **_measured(args, params),
            "otelo": r,
            "versions": package_versions(),
        }
        Path(args.json).write_text(json.dumps(result, indent=1))
    return 0


def _pc(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.1f} %"


# --- chessboard pairs: truth from the corners ----------------------------------------------------
CHESSBOARD = (9, 6)
"""Inner corners of the board in OpenCV's stereo calibration samples (left01.jpg ...)."""


def chessboard_truth(
    left: np.ndarray, right: np.ndarray, pattern: tuple[int, int] = CHESSBOARD
) -> tuple[np.ndarray, np.ndarray] | None:
    """Corners of the board in both images (sub-pixel, full resolution): ``(points, d)``
    with ``d = x_right - x_left`` per left corner; None if either image's board is not found."""
    found = []
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)
    for img in (left, right):
        ok, corners = cv2.findChessboardCorners(img, pattern)
        if not ok:
            return None
        found.append(cv2.cornerSubPix(img, corners, (11, 11), (-1, -1), crit).reshape(-1, 2))
    pl, pr = found
    return pl.astype(np.float64), (pr[:, 0] - pl[:, 0]).astype(np.float64)


def chessboard_scores(
    pairs: list[tuple[str | Path, str | Path]], params: Params, width: int
) -> dict[str, Any]:
    """The registration at each board corner of every pair, resized to ``width``; the truth
    is the corresponding corner (the pairs are not rectified: a corner's row differs a
    little, which the registration band allows). Pairs whose board is not found in both
    images are skipped (``pairs_used``)."""
    errs, voids, used = [], [], 0
    for lp, rp in pairs:
        left = cv2.imread(str(lp), cv2.IMREAD_GRAYSCALE)
        right = cv2.imread(str(rp), cv2.IMREAD_GRAYSCALE)
        if left is None or right is None:
            raise ValueError(f"cannot read the pair {lp}, {rp}")
        truth = chessboard_truth(left, right)
        if truth is None:
            continue
        used += 1
        small, s = _resized([left, right], width)
        p = params.scaled_to(width)
        pd, pn = pyramid(small[0]), pyramid(small[1])
        pts, d_true = truth[0] * s, truth[1] * s
        for got, dt in zip(register_with(p, pd, pn, pts), d_true, strict=True):
            voids.append(got is None)
            errs.append(0.0 if got is None else got.d - dt)
    return {**_shares(np.array(errs), np.array(voids, bool)), "pairs_used": used}
