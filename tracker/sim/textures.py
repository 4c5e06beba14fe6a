"""Deterministic procedural textures of the simulated world (grey level + alpha, uint8).

Every texture is defined in metres and sampled at ``ppm`` texels per metre, so the same seed
gives the same pattern at any image resolution (only sharper). All randomness comes from
``numpy.random.default_rng`` seeded by the caller.

Real photographs (:func:`photo_background`, :func:`photo_target`) are read from
scikit-image's data folder (its wheel ships them; a dependency of Otelo) when present; the
procedural textures are the fallback and the ``textures="procedural"`` choice.
"""

from __future__ import annotations

import functools
import importlib.util
import math
from pathlib import Path

import cv2
import numpy as np

__all__ = [
    "value_noise",
    "background_texture",
    "target_texture",
    "shirt_texture",
    "trousers_texture",
    "head_texture",
    "skin_sleeve",
    "with_alpha",
    "normalise",
    "photo_folders",
    "load_photo",
    "photo_background",
    "photo_target",
]


def _shape(width_m: float, height_m: float, ppm: float) -> tuple[int, int]:
    return max(2, int(round(height_m * ppm))), max(2, int(round(width_m * ppm)))


def value_noise(
    rng: np.random.Generator, width_m: float, height_m: float, cell_m: float, ppm: float
) -> np.ndarray:
    """Smooth zero-mean unit-variance-ish noise with features of about ``cell_m`` metres.

    A random grid fixed in metres is interpolated (bicubic) to the texel grid, so the pattern
    does not depend on ``ppm``.
    """
    h, w = _shape(width_m, height_m, ppm)
    gh = max(2, int(math.ceil(height_m / cell_m)) + 1)
    gw = max(2, int(math.ceil(width_m / cell_m)) + 1)
    grid = rng.standard_normal((gh, gw)).astype(np.float32)
    return cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC)


def normalise(img: np.ndarray, mean: float, std: float) -> np.ndarray:
    """Affine map of ``img`` to the given mean and standard deviation (float32)."""
    s = float(img.std())
    out = (img - float(img.mean())) * (std / s if s > 1e-9 else 0.0) + mean
    return out.astype(np.float32)


def with_alpha(grey: np.ndarray, alpha: np.ndarray | None = None) -> np.ndarray:
    """Stack grey (clipped to 0-255) and alpha (default opaque) into an (h, w, 2) uint8."""
    g = np.clip(np.rint(grey), 0, 255).astype(np.uint8)
    a = np.full_like(g, 255) if alpha is None else np.clip(np.rint(alpha), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(np.dstack([g, a]))


def _poly(img: np.ndarray, pts_m: np.ndarray, ppm: float, value: float) -> None:
    """Fill a polygon given in metres (texel centres at (i + 0.5) / ppm) with sub-pixel edges."""
    shift = 4
    pts = np.rint((pts_m * ppm - 0.5) * (1 << shift)).astype(np.int32).reshape(-1, 1, 2)
    cv2.fillPoly(img, [pts], float(value), lineType=cv2.LINE_AA, shift=shift)


def _rect(cx: float, cy: float, w: float, h: float, ang: float) -> np.ndarray:
    c, s = math.cos(ang), math.sin(ang)
    corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h]], np.float64) * 0.5
    rot = np.array([[c, -s], [s, c]])
    return corners @ rot.T + np.array([cx, cy])


def background_texture(
    rng: np.random.Generator, width_m: float, height_m: float, ppm: float
) -> np.ndarray:
    """Lab-wall background: moderate contrast (grey std ~20), structure at several scales.

    Octaves of value noise (2 m down to 3 cm) plus low-contrast rectangles (posters,
    shelves, doors) so that gradients exist everywhere without dominating the targets.
    """
    h, w = _shape(width_m, height_m, ppm)
    img = np.zeros((h, w), np.float32)
    for cell, amp in ((2.0, 1.0), (0.6, 0.8), (0.2, 0.6), (0.07, 0.5), (0.03, 0.35)):
        img += amp * value_noise(rng, width_m, height_m, cell, ppm)
    img = normalise(img, 0.0, 14.0)
    n_rect = int(width_m * height_m * 0.6)
    layer = np.zeros((h, w), np.float32)
    for _ in range(n_rect):
        cx, cy = rng.uniform(0, width_m), rng.uniform(0, height_m)
        rw, rh = rng.uniform(0.1, 1.5), rng.uniform(0.1, 1.2)
        _poly(layer, _rect(cx, cy, rw, rh, 0.0), ppm, rng.uniform(-22.0, 22.0))
    img += layer
    return with_alpha(normalise(img, 118.0, 20.0))


def target_texture(
    rng: np.random.Generator, width_m: float, height_m: float, ppm: float
) -> np.ndarray:
    """Paper with black tape: light paper, dark strips and blocks (grey std ~60)."""
    h, w = _shape(width_m, height_m, ppm)
    paper = 212.0 + 6.0 * value_noise(rng, width_m, height_m, 0.05, ppm)
    tape = np.zeros((h, w), np.float32)
    size = min(width_m, height_m)
    n = max(2, int(round(rng.uniform(5.0, 8.0) * width_m * height_m / 0.28**2)))
    for _ in range(n):
        kind = rng.random()
        cx, cy = rng.uniform(0.1, 0.9) * width_m, rng.uniform(0.1, 0.9) * height_m
        if kind < 0.6:  # a strip of tape
            ang = float(rng.choice([0.0, math.pi / 2, math.pi / 4, -math.pi / 4]))
            ang += rng.normal(0.0, 0.08)
            length = rng.uniform(0.4, 1.0) * size
            thick = rng.uniform(0.018, 0.03)
            _poly(tape, _rect(cx, cy, length, thick, ang), ppm, 1.0)
        else:  # a block
            bw, bh = rng.uniform(0.03, 0.08), rng.uniform(0.03, 0.08)
            _poly(tape, _rect(cx, cy, bw, bh, rng.normal(0.0, 0.2)), ppm, 1.0)
    border = 0.008
    ring = np.ones((h, w), np.float32)
    _poly(
        ring,
        _rect(width_m / 2, height_m / 2, width_m - 2 * border, height_m - 2 * border, 0),
        ppm,
        0.0,
    )
    tape = np.clip(tape + ring, 0.0, 1.0)
    ink = 58.0 + 4.0 * value_noise(rng, width_m, height_m, 0.04, ppm)
    grey = paper * (1.0 - tape) + ink * tape
    grey = cv2.GaussianBlur(grey, (0, 0), 0.35 * ppm / 100.0 + 0.3)
    return with_alpha(grey)


def shirt_texture(
    rng: np.random.Generator,
    width_m: float,
    height_m: float,
    ppm: float,
    base: float,
    stripe_angle: float = 0.0,
) -> np.ndarray:
    """Striped and checked cloth (grey std ~35): stripes of a few cm plus weave noise."""
    h, w = _shape(width_m, height_m, ppm)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    xs = (xs + 0.5) / ppm
    ys = (ys + 0.5) / ppm
    c, s = math.cos(stripe_angle), math.sin(stripe_angle)
    u = c * ys - s * xs
    period = rng.uniform(0.05, 0.08)
    stripes = np.sign(np.sin(2 * math.pi * u / period)).astype(np.float32)
    stripes = cv2.GaussianBlur(stripes, (0, 0), max(0.5, 0.004 * ppm))
    check = np.sign(np.sin(2 * math.pi * (c * xs + s * ys) / (2.1 * period))).astype(np.float32)
    grey = (
        base
        + 34.0 * stripes
        + 14.0 * check
        + 10.0 * value_noise(rng, width_m, height_m, 0.03, ppm)
        + 8.0 * value_noise(rng, width_m, height_m, 0.15, ppm)
    )
    return with_alpha(grey)


def trousers_texture(
    rng: np.random.Generator,
    width_m: float,
    height_m: float,
    ppm: float,
    base: float,
    shoe_m: float = 0.0,
) -> np.ndarray:
    """Dark cloth with a seam, pockets/patches and weave noise; optional shoe at the bottom."""
    h, w = _shape(width_m, height_m, ppm)
    grey = (
        base
        + 14.0 * value_noise(rng, width_m, height_m, 0.025, ppm)
        + 10.0 * value_noise(rng, width_m, height_m, 0.12, ppm)
    )
    patches = np.zeros((h, w), np.float32)
    for _ in range(3):
        cx, cy = rng.uniform(0.2, 0.8) * width_m, rng.uniform(0.1, 0.8) * height_m
        _poly(
            patches,
            _rect(cx, cy, rng.uniform(0.03, 0.07), rng.uniform(0.04, 0.1), 0.0),
            ppm,
            rng.choice([-35.0, 45.0]),
        )
    grey += patches
    seam = np.zeros((h, w), np.float32)
    _poly(seam, _rect(width_m * 0.5, height_m * 0.5, 0.008, height_m, 0.0), ppm, 40.0)
    grey += seam
    if shoe_m > 0.0:
        rows = int(round(shoe_m * ppm))
        grey[h - rows :, :] = 30.0 + 8.0 * value_noise(rng, width_m, shoe_m, 0.03, ppm)[:rows]
        grey[h - rows : h - rows + max(1, rows // 6), :] = 200.0  # white sole edge
    return with_alpha(grey)


def skin_sleeve(
    rng: np.random.Generator,
    width_m: float,
    height_m: float,
    ppm: float,
    base: float,
    hand_m: float,
) -> np.ndarray:
    """Lower arm: sleeve cloth down to a bare hand of ``hand_m`` metres."""
    tex = shirt_texture(rng, width_m, height_m, ppm, base, stripe_angle=math.pi / 2)
    grey = tex[..., 0].astype(np.float32)
    h = grey.shape[0]
    rows = int(round(hand_m * ppm))
    grey[h - rows :, :] = 185.0 + 10.0 * value_noise(rng, width_m, hand_m, 0.03, ppm)[:rows]
    grey[h - rows : h - rows + max(1, rows // 8), :] = 60.0  # cuff
    return with_alpha(grey)


def head_texture(
    rng: np.random.Generator, width_m: float, height_m: float, ppm: float
) -> np.ndarray:
    """Oval face seen roughly in profile: skin, dark hair, eye, ear, mouth; oval alpha."""
    h, w = _shape(width_m, height_m, ppm)
    grey = 180.0 + 8.0 * value_noise(rng, width_m, height_m, 0.03, ppm)
    hair = np.zeros((h, w), np.float32)
    _poly(
        hair, _rect(width_m * 0.5, height_m * 0.12, width_m * 1.1, height_m * 0.36, 0.0), ppm, 1.0
    )
    _poly(
        hair, _rect(width_m * 0.2, height_m * 0.35, width_m * 0.45, height_m * 0.4, 0.0), ppm, 1.0
    )
    grey = grey * (1 - hair) + (40.0 + 10.0 * value_noise(rng, width_m, height_m, 0.02, ppm)) * hair
    features = np.zeros((h, w), np.float32)
    for cx, cy, fw, fh, v in (
        (0.72, 0.45, 0.12, 0.06, -130.0),  # eye
        (0.72, 0.38, 0.2, 0.03, -110.0),  # brow
        (0.45, 0.5, 0.12, 0.2, -45.0),  # ear
        (0.75, 0.75, 0.22, 0.04, -90.0),  # mouth
        (0.92, 0.58, 0.1, 0.14, 25.0),  # nose highlight
    ):
        _poly(
            features, _rect(cx * width_m, cy * height_m, fw * width_m, fh * height_m, 0.0), ppm, v
        )
    grey += features
    alpha = np.zeros((h, w), np.float32)
    cv2.ellipse(
        alpha,
        ((w / 2 - 0.5, h / 2 - 0.5), (w - 1.0, h - 1.0), 0.0),
        255.0,
        -1,
        lineType=cv2.LINE_AA,
    )
    return with_alpha(grey, alpha)


# --- real photographs -----------------------------------------------------------------------
PHOTO_ROWS: tuple[tuple[str, ...], tuple[str, ...]] = (
    ("astronaut.png", "coffee.png", "chelsea.png", "rocket.jpg"),
    ("brick.png", "camera.png", "gravel.png", "grass.png"),
)
"""Photographs of scikit-image's data folder that tile the background wall, two rows."""

TARGET_PHOTOS: tuple[str, ...] = ("coffee.png", "chelsea.png", "astronaut.png")
"""Photographs printed on the rigid targets (a crop each)."""


def photo_folders() -> list[Path]:
    """Where real photographs are looked for: scikit-image's installed ``data`` folder (read
    as files, skimage is not imported), then Debian's opencv-doc examples."""
    folders = []
    spec = importlib.util.find_spec("skimage")
    if spec is not None and spec.submodule_search_locations:
        for loc in spec.submodule_search_locations:
            folders.append(Path(loc) / "data")
    folders.append(Path("/usr/share/doc/opencv-doc/examples/data"))
    return [f for f in folders if f.is_dir()]


@functools.lru_cache(maxsize=32)
def load_photo(name: str) -> np.ndarray | None:
    """A photograph as grey float32 (read-only), or None when no folder has it."""
    for folder in photo_folders():
        path = folder / name
        if path.is_file():
            img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            if img is not None:
                out = img.astype(np.float32)
                out.flags.writeable = False
                return out
    return None


def photo_background(width_m: float, height_m: float, ppm: float) -> np.ndarray | None:
    """A wall of real photographs (:data:`PHOTO_ROWS`), each row half the wall's height,
    mirrored along the row to fill its width; None when a photograph is missing.

    The photographs keep their natural contrast (grey std 40-70, against 20 for
    :func:`background_texture`), and their fine detail: the texture on which a stabilised
    difference meets real edges.
    """
    h, w = _shape(width_m, height_m, ppm)
    rows = []
    for k, names in enumerate(PHOTO_ROWS):
        row_h = h // 2 if k == 0 else h - h // 2
        tiles = []
        for name in names:
            img = load_photo(name)
            if img is None:
                return None
            scale = row_h / img.shape[0]
            size = (max(1, int(round(img.shape[1] * scale))), row_h)
            interp = cv2.INTER_AREA if scale < 1.0 else cv2.INTER_CUBIC
            tiles.append(cv2.resize(img, size, interpolation=interp))
        row = np.hstack(tiles)
        while row.shape[1] < w:
            row = np.hstack([row, row[:, ::-1]])
        rows.append(row[:, :w])
    wall = np.vstack(rows)
    return with_alpha(normalise(wall, 118.0, float(np.clip(wall.std(), 20.0, 60.0))))


def photo_target(
    rng: np.random.Generator, width_m: float, height_m: float, ppm: float
) -> np.ndarray | None:
    """A rigid target printed with a crop of a real photograph and a dark frame, or None."""
    name = TARGET_PHOTOS[int(rng.integers(len(TARGET_PHOTOS)))]
    img = load_photo(name)
    if img is None:
        return None
    h, w = _shape(width_m, height_m, ppm)
    ih, iw = img.shape
    side = int(min(ih, iw) * rng.uniform(0.4, 0.7))
    y0 = int(rng.integers(0, ih - side + 1))
    x0 = int(rng.integers(0, iw - side + 1))
    crop = img[y0 : y0 + side, x0 : x0 + side]
    interp = cv2.INTER_AREA if side > max(h, w) else cv2.INTER_CUBIC
    grey = cv2.resize(crop, (w, h), interpolation=interp)
    grey = normalise(grey, 128.0, 55.0)
    edge = max(1, int(round(0.01 * ppm)))
    grey[:edge, :] = grey[-edge:, :] = 40.0
    grey[:, :edge] = grey[:, -edge:] = 40.0
    return with_alpha(grey)
