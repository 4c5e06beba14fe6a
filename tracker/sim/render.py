"""Pinhole rendering of the planar world by homographies, and the ground truth of a frame.

A quad with texel frame ``(origin, du, dv)`` (see :meth:`tracker.sim.world.Part.texel_frame`)
maps to the image of a camera with centre ``C`` and camera-to-base rotation ``R`` by the
homography ``K R^T [du | dv | origin - C]``. Each part is warped (grey + alpha, bilinear) into
the bounding box of its projection only, and composited far to near: objects by distance from
the camera, parts within an object by their layer. A quad partly behind the camera is masked
to the half-plane of the image in front of it; one wholly behind is skipped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from tracker.geometry import camera_rotation, intrinsics, rot_tilt
from tracker.sim.world import Part, Scene

__all__ = ["Camera", "head_cameras", "render_view", "PartTruth", "Truth", "View"]

_NEAR = 0.02  # m: corners nearer than this to the camera plane count as behind


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: centre ``C`` (base frame, m), camera-to-base rotation ``R``, K."""

    C: np.ndarray
    R: np.ndarray
    K: np.ndarray
    width: int
    height: int

    def project(self, p: np.ndarray) -> tuple[float, float, float]:
        """``(x, y, depth)`` of base-frame point ``p`` (depth along the optical axis)."""
        q = self.R.T @ (np.asarray(p, float) - self.C)
        z = float(q[2])
        if abs(z) < 1e-12:
            return math.nan, math.nan, z
        u = self.K @ q
        return float(u[0] / u[2]), float(u[1] / u[2]), z

    def ray(self, x: float, y: float) -> np.ndarray:
        """Base-frame direction (unnormalised, unit depth) of the ray through pixel (x, y)."""
        k = self.K
        d = np.array([(x - k[0, 2]) / k[0, 0], (y - k[1, 2]) / k[1, 1], 1.0])
        return self.R @ d

    def homography(self, origin: np.ndarray, du: np.ndarray, dv: np.ndarray) -> np.ndarray:
        """Texture-to-image homography of a quad with texel frame ``(origin, du, dv)``."""
        m = np.column_stack([du, dv, origin - self.C])
        return self.K @ (self.R.T @ m)


def head_cameras(
    tilt: float,
    verg_dom: float,
    verg_nondom: float,
    f_u: float,
    width: int,
    height: int,
    baseline: float,
    optical_offset: float = 0.0,
) -> tuple[Camera, Camera]:
    """The (dominant = left, non-dominant = right) cameras at the given true head angles.

    Each centre is the tilt rotation of ``(-+baseline / 2, 0, 0)`` plus ``optical_offset``
    metres along the camera's optical axis (the optical centre in front of the vergence axis).
    """
    k = intrinsics(f_u, width, height)
    rt = rot_tilt(tilt)
    cams = []
    for x, verg in ((-baseline / 2.0, verg_dom), (baseline / 2.0, verg_nondom)):
        r = camera_rotation(tilt, verg)
        c = rt @ np.array([x, 0.0, 0.0]) + optical_offset * r[:, 2]
        cams.append(Camera(c, r, k, width, height))
    return cams[0], cams[1]


@dataclass(frozen=True)
class PartTruth:
    """Ground truth of one part in one frame.

    Attributes
    ----------
    label : int
        Its value in the label images.
    object : str
        Name of the object it belongs to ("target1", "target2", "person", "small").
    name : str
        Name of the part ("torso", "thigh_l", ...; a rigid target's part has its object name).
    centre : tuple of float
        3-D centre in the base frame (m).
    dom_xy, nondom_xy : tuple of float or None
        True projection of the centre in each image (None when behind the camera); may lie
        outside the image.
    visible_dom, visible_nondom : int
        Pixels of the part visible in each image (label image count).
    """

    label: int
    object: str
    name: str
    centre: tuple[float, float, float]
    dom_xy: tuple[float, float] | None
    nondom_xy: tuple[float, float] | None
    visible_dom: int
    visible_nondom: int

    def to_dict(self) -> dict:
        return {
            "label": self.label,
            "object": self.object,
            "name": self.name,
            "centre": list(self.centre),
            "dom_xy": None if self.dom_xy is None else list(self.dom_xy),
            "nondom_xy": None if self.nondom_xy is None else list(self.nondom_xy),
            "visible_dom": self.visible_dom,
            "visible_nondom": self.visible_nondom,
        }

    @classmethod
    def from_dict(cls, d: dict) -> PartTruth:
        """:meth:`to_dict` undone (a recording's truth, :mod:`app.recordings.truth`)."""

        def point(v: list | None) -> tuple[float, float] | None:
            return None if v is None else (float(v[0]), float(v[1]))

        return cls(
            label=int(d["label"]),
            object=str(d["object"]),
            name=str(d["name"]),
            centre=tuple(float(c) for c in d["centre"]),
            dom_xy=point(d["dom_xy"]),
            nondom_xy=point(d["nondom_xy"]),
            visible_dom=int(d["visible_dom"]),
            visible_nondom=int(d["visible_nondom"]),
        )


@dataclass(frozen=True)
class View:
    """Geometry of one rendered frame kept for ray queries: cameras and the part planes."""

    dom: Camera
    nondom: Camera
    planes: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]  # label -> origin, du, dv


@dataclass(frozen=True)
class Truth:
    """Ground truth of a stereo frame.

    Attributes
    ----------
    labels_dom, labels_nondom : numpy.ndarray
        (H, W) uint8: 0 background, k > 0 the part with label k (alpha > 0.5 wins, nearest on
        top).
    parts : dict of int to PartTruth
        Every moving part by label.
    view : View
        Cameras and planes, for :meth:`true_disparity`.
    """

    labels_dom: np.ndarray
    labels_nondom: np.ndarray
    parts: dict[int, PartTruth]
    view: View = field(repr=False)

    @property
    def objects(self) -> dict[str, list[int]]:
        """Labels of the parts of each object."""
        out: dict[str, list[int]] = {}
        for k, p in self.parts.items():
            out.setdefault(p.object, []).append(k)
        return out

    def object_of_label(self, label: int) -> str | None:
        """Object name of a label (None for the background or an unknown label)."""
        p = self.parts.get(int(label))
        return None if p is None else p.object

    def point(self, x: float, y: float) -> np.ndarray | None:
        """3-D point (base frame) seen at dominant pixel (x, y), or None outside the image.

        The plane is the one of the label rendered at the nearest pixel (the background when
        0); the exact ray through (x, y) is intersected with it.
        """
        lab = self.labels_dom
        h, w = lab.shape
        ix, iy = int(round(x)), int(round(y))
        if not (0 <= ix < w and 0 <= iy < h):
            return None
        plane = self.view.planes.get(int(lab[iy, ix]))
        if plane is None:
            return None
        origin, du, dv = plane
        n = np.cross(du, dv)
        cam = self.view.dom
        d = cam.ray(x, y)
        den = float(n @ d)
        if abs(den) < 1e-12:
            return None
        lam = float(n @ (origin - cam.C)) / den
        if lam <= 0.0:
            return None
        return cam.C + lam * d

    def true_registration(self, x: float, y: float) -> tuple[float, float] | None:
        """Where the point seen at dominant pixel (x, y) projects in the non-dominant image."""
        p = self.point(x, y)
        if p is None:
            return None
        xn, yn, z = self.view.nondom.project(p)
        if z <= 0.0:
            return None
        return xn, yn

    def true_disparity(self, x: float, y: float) -> float | None:
        """``x_nondom - x_dom`` of the point seen at dominant pixel (x, y) (px).

        Negative for a point nearer than the fixation point; None outside the image or when
        the point is behind the non-dominant camera.
        """
        r = self.true_registration(x, y)
        return None if r is None else r[0] - x


def _warp_part(
    img: np.ndarray,
    labels: np.ndarray,
    cam: Camera,
    part: Part,
    frame: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """Composite one part over ``img`` (float32) and write its label where alpha > 0.5."""
    origin, du, dv = frame
    hm = cam.homography(origin, du, dv)
    th, tw = part.tex.shape[:2]
    corners = np.array(
        [[-0.5, -0.5, 1.0], [tw - 0.5, -0.5, 1.0], [tw - 0.5, th - 0.5, 1.0], [-0.5, th - 0.5, 1.0]]
    )
    proj = corners @ hm.T
    # depth of each corner = third row of K R^T (P - C) = proj[:, 2] (K's last row is 0 0 1)
    depth = proj[:, 2]
    h, w = img.shape
    if np.all(depth <= _NEAR):
        return
    partial = bool(np.any(depth <= _NEAR))
    if partial:
        x0, y0, x1, y1 = 0, 0, w, h
    else:
        xs = proj[:, 0] / depth
        ys = proj[:, 1] / depth
        x0 = max(0, int(math.floor(xs.min())) - 1)
        y0 = max(0, int(math.floor(ys.min())) - 1)
        x1 = min(w, int(math.ceil(xs.max())) + 2)
        y1 = min(h, int(math.ceil(ys.max())) + 2)
        if x0 >= x1 or y0 >= y1:
            return
    shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
    warped = cv2.warpPerspective(
        part.tex,
        shift @ hm,
        (x1 - x0, y1 - y0),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )
    grey = warped[..., 0].astype(np.float32)
    alpha = warped[..., 1].astype(np.float32) * np.float32(1.0 / 255.0)
    if partial:
        # for a pixel p, q = H^-1 p has q_3 = 1 / depth of the plane point seen there
        inv = np.linalg.inv(shift @ hm)
        yy, xx = np.mgrid[0 : y1 - y0, 0 : x1 - x0]
        alpha *= ((inv[2, 0] * xx + inv[2, 1] * yy + inv[2, 2]) > 0).astype(np.float32)
    roi = img[y0:y1, x0:x1]
    roi += alpha * (grey - roi)
    lab = labels[y0:y1, x0:x1]
    lab[alpha > 0.5] = part.label


def render_view(
    scene: Scene, placed: list, cam: Camera
) -> tuple[np.ndarray, np.ndarray, dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """Render one camera's noiseless image of the placed scene.

    Parameters
    ----------
    scene : Scene
        Gives the background.
    placed : list
        :meth:`Scene.place` output: ``(anchor, [(part, pose, layer), ...])`` per object.
    cam : Camera
        The camera.

    Returns
    -------
    image : numpy.ndarray
        (H, W) float32 grey levels.
    labels : numpy.ndarray
        (H, W) uint8 labels.
    planes : dict
        Label to texel frame ``(origin, du, dv)`` of every part (0: the background).
    """
    w, h = cam.width, cam.height
    bg = scene.background
    bframe = bg.texel_frame(scene.background_pose)
    hm = cam.homography(*bframe)
    img = cv2.warpPerspective(
        bg.grey, hm, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
    ).astype(np.float32)
    labels = np.zeros((h, w), np.uint8)
    planes: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {0: bframe}
    order = sorted(placed, key=lambda item: -float(np.linalg.norm(item[0] - cam.C)))
    for _obj, items in order:
        for part, pose, _layer in sorted(items, key=lambda it: it[2]):
            frame = part.texel_frame(pose)
            planes[part.label] = frame
            _warp_part(img, labels, cam, part, frame)
    return img, labels, planes
