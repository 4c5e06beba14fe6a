"""Binocular registration against a stereo pair with ground truth (``otelo eval-stereo``).

The points tested are the textured points of a regular grid of the dominant (left) image:
every ``step`` pixels where the Sobel gradient magnitude exceeds ``min_gradient`` and the
truth is known. Both images and the truth are resized to ``width`` pixels wide (disparities
scaled alike). The tracker's convention is ``d = x_nondominant - x_dominant``, the negative
of a Middlebury disparity. Shares: ``within_1px`` and ``gross`` (error > 2 px) of the
non-void registrations, ``void`` of all points. OpenCV's StereoSGBM (block 5) on the same
points is the reference (its void: no valid disparity there).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tracker import Params
from tracker.registration import pyramid, register_point

__all__ = ["StereoCase", "load_truth", "load_case", "grid_points", "evaluate", "sgbm_scores"]


@dataclass(frozen=True)
class StereoCase:
    """A rectified pair at the tested width and its truth (tracker convention, NaN unknown)."""

    left: np.ndarray
    right: np.ndarray
    truth: np.ndarray


def load_truth(path: str | Path) -> np.ndarray:
    """A Middlebury disparity map (PFM, 16-bit PNG in 1/256 px, or NPZ's first array) as
    float32 with NaN where unknown (inf or 0)."""
    p = Path(path)
    if p.suffix.lower() == ".npz":
        with np.load(p) as z:
            gt = np.asarray(z[z.files[0]], np.float32)
    elif p.suffix.lower() == ".pfm":
        gt = _read_pfm(p)
    else:
        raw = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise ValueError(f"GT: cannot read {p}")
        gt = raw.astype(np.float32) / (256.0 if raw.dtype == np.uint16 else 1.0)
    gt = gt.copy()
    gt[~np.isfinite(gt) | (gt <= 0)] = np.nan
    return gt


def _read_pfm(path: Path) -> np.ndarray:
    with open(path, "rb") as f:
        kind = f.readline().strip()
        if kind not in (b"Pf", b"PF"):
            raise ValueError(f"GT: {path} is not a PFM file")
        w, h = (int(v) for v in f.readline().split())
        scale = float(f.readline())
        data = np.fromfile(f, "<f4" if scale < 0 else ">f4")
    img = data.reshape(h, w, 3 if kind == b"PF" else 1)[..., 0]
    return np.flipud(img).astype(np.float32)


def load_case(left: str | Path, right: str | Path, gt: str | Path, width: int) -> StereoCase:
    """Read, convert to grey, resize to ``width`` (area), and scale the truth alike."""
    imgs = []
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
    s = width / w0
    size = (width, max(8, round(h0 * s)))
    small = [cv2.resize(im, size, interpolation=cv2.INTER_AREA) for im in imgs]
    gt_small = cv2.resize(truth, size, interpolation=cv2.INTER_NEAREST) * s
    return StereoCase(small[0], small[1], -gt_small)  # tracker convention: x_R - x_L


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
    d = np.full(len(points), np.nan)
    for i, (x, y) in enumerate(points):
        got = register_point(
            pd,
            pn,
            float(x),
            float(y),
            l_disp=p.l_disp,
            min_pattern_std=p.min_pattern_std,
            band_rows=p.band_rows,
            max_candidates=p.max_candidates,
            lr_tolerance=p.lr_tolerance,
            uniqueness=p.uniqueness,
        )
        if got is not None:
            d[i] = got[0]
    truth = case.truth[points[:, 1].astype(int), points[:, 0].astype(int)]
    void = np.isnan(d)
    err = np.where(void, 0.0, d - truth)
    return {**_shares(err, void), "disparity": d, "error": np.where(void, np.nan, err)}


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
    return _shares(err, void)
