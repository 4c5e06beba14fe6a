"""The console's 3-D view (viser's scene): head base, tilt bar, both camera frusta with their
live images, the optical axes, the fixation point and, in simulation, the true objects.

A click on the dominant frustum's image attends to the target there.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import viser
import viser.transforms as vtf

from tracker.geometry import rot_tilt

from .panels.base import Ui
from .panels.head import HeadPanel
from .views import BASE_TO_WORLD, OBJECT_COLOURS, camera_poses, fixation_point

__all__ = ["HeadScene"]

_FRUSTUM_SCALE = 0.15


class HeadScene:
    """The 3-D head of ``ui``'s session in ``server``'s scene; ``panel`` holds its options."""

    def __init__(self, ui: Ui, server: viser.ViserServer, panel: HeadPanel) -> None:
        self.ui = ui
        self.panel = panel
        scene = server.scene
        scene.set_up_direction("+z")
        server.initial_camera.position = (1.9, -0.9, 0.85)
        server.initial_camera.look_at = (0.05, 1.3, 0.35)
        q = vtf.SO3.from_matrix(BASE_TO_WORLD).wxyz
        # no floor grid: under software WebGL it made every redraw of the view ~40% slower
        scene.add_frame("/base", show_axes=False, wxyz=q)
        scene.add_box(
            "/base/box",
            color=(120, 120, 120),
            dimensions=(0.36, 0.08, 0.14),
            position=(0.0, 0.09, -0.02),
        )
        self.sc_tilt = scene.add_frame("/base/tilt", show_axes=False)
        scene.add_box(
            "/base/tilt/bar",
            color=(60, 60, 60),
            dimensions=(0.32, 0.02, 0.05),
            position=(0.0, 0.035, 0.0),
        )
        self._add_cameras(scene)
        self._add_axes(scene)

    def _add_cameras(self, scene: Any) -> None:
        w, h = self.ui.image_size
        fov = 2.0 * math.atan((h / 2.0) / self.ui.session.params.f_u)
        img = np.zeros((2 * h, 2 * w, 3), np.uint8)
        self._fov = fov
        self._aspect = w / h
        common = {"fov": fov, "aspect": w / h, "scale": _FRUSTUM_SCALE, "image": img}
        self.sc_dom = scene.add_camera_frustum(
            "/base/cam_dom",
            color=(30, 160, 60),
            format="jpeg",
            position=(-0.125, 0.0, 0.0),
            **common,
        )
        self.sc_nd = scene.add_camera_frustum(
            "/base/cam_nd",
            color=(40, 80, 220),
            format="jpeg",
            position=(0.125, 0.0, 0.0),
            **common,
        )
        self.sc_dom.on_click(self._on_frustum_click)
        self.sc_lbl_dom = scene.add_label(
            "/base/lbl_dom", "dominant (left)", position=(-0.125, -0.12, 0.0)
        )
        self.sc_lbl_nd = scene.add_label(
            "/base/lbl_nd", "non-dominant (right)", position=(0.125, 0.2, 0.0)
        )

    def _add_axes(self, scene: Any) -> None:
        segs = np.zeros((2, 2, 3), np.float32)
        segs[:, 1, 2] = 3.0
        self.sc_axes = scene.add_line_segments(
            "/base/axes",
            segs,
            colors=np.array([[30, 160, 60], [40, 80, 220]], np.uint8)[:, None].repeat(2, axis=1),
            thickness=0.008,
        )
        self.sc_fix = scene.add_icosphere(
            "/base/fixation", radius=0.04, color=(230, 30, 30), position=(0.0, 0.0, 3.0)
        )
        self.sc_truth = scene.add_point_cloud(
            "/base/truth",
            np.zeros((1, 3), np.float32),
            colors=(255, 0, 255),
            point_size=0.09,
            point_shape="circle",
            visible=False,
        )

    # --- a click on the dominant image (viser's thread pool) -------------------------------
    def _on_frustum_click(self, event: Any) -> None:
        """Map a click on the dominant frustum's image to a target (bbox contains it)."""
        session = self.ui.session
        snap = session.latest()
        if snap is None:
            return
        xy = self._click_to_pixel(event.ray_origin, event.ray_direction, snap.result)
        if xy is None:
            return
        x, y = xy
        hit = session.target_at(x, y)
        if hit is None:
            self.ui.notify(
                event.client, "Attend", f"No target at pixel ({x:.0f}, {y:.0f})", color="yellow"
            )
            return
        self.ui.call(session.attend, hit, client=event)

    def _click_to_pixel(self, origin: Any, direction: Any, res: Any) -> tuple[float, float] | None:
        if origin is None or direction is None:
            return None
        w, h = res.image_size if res.image_size else self.ui.image_size
        head = res.head
        (c_dom, r_dom), _ = camera_poses(
            head.tilt, head.verg_dom, head.verg_nondom, self.ui.baseline()
        )
        o = BASE_TO_WORLD.T @ np.asarray(origin, float)
        d = BASE_TO_WORLD.T @ np.asarray(direction, float)
        oc = r_dom.T @ (o - c_dom)
        dc = r_dom.T @ d
        # the frustum's image plane (as viser draws it)
        y0 = math.tan(self._fov / 2.0)
        x0 = y0 * self._aspect
        vs = (x0 * y0 / 3.0) ** (1.0 / 3.0)
        zp = _FRUSTUM_SCALE / vs
        if abs(dc[2]) < 1e-9:
            return None
        s = (zp - oc[2]) / dc[2]
        p = oc + s * dc
        xh, yh = x0 * zp, y0 * zp
        u, v = p[0] / xh, p[1] / yh
        if not (-1.0 <= u <= 1.0 and -1.0 <= v <= 1.0):
            return None
        return (u + 1.0) / 2.0 * w - 0.5, (v + 1.0) / 2.0 * h - 0.5

    # --- updates (the console's update thread) -------------------------------------------
    def push(self, snap: Any, dom_img: np.ndarray, nd_img: np.ndarray) -> None:
        """Poses, images, axes and fixation point of ``snap``; the true objects."""
        head = snap.result.head
        (c_d, r_d), (c_n, r_n) = camera_poses(
            head.tilt, head.verg_dom, head.verg_nondom, self.ui.baseline()
        )
        self.sc_dom.position = tuple(c_d)
        self.sc_dom.wxyz = tuple(vtf.SO3.from_matrix(r_d).wxyz)
        self.sc_nd.position = tuple(c_n)
        self.sc_nd.wxyz = tuple(vtf.SO3.from_matrix(r_n).wxyz)
        self.sc_lbl_dom.position = (float(c_d[0]), -0.12, 0.0)
        self.sc_lbl_nd.position = (float(c_n[0]), 0.2, 0.0)
        self.sc_dom.image = dom_img
        self.sc_nd.image = nd_img
        self.sc_tilt.wxyz = tuple(vtf.SO3.from_matrix(rot_tilt(head.tilt)).wxyz)
        a_d = r_d @ np.array([0.0, 0.0, 1.0])
        a_n = r_n @ np.array([0.0, 0.0, 1.0])
        fix, conv = fixation_point(c_d, a_d, c_n, a_n)
        segs = np.array([[c_d, fix], [c_n, fix]], np.float32)
        if not conv:
            segs = np.array([[c_d, c_d + 3.0 * a_d], [c_n, c_n + 3.0 * a_n]], np.float32)
        self.sc_axes.points = segs
        self.sc_fix.position = tuple(float(v) for v in fix)
        self._push_truth(snap)

    def _push_truth(self, snap: Any) -> None:
        truth = getattr(snap.frame, "truth", None)
        parts = getattr(truth, "parts", None) if truth is not None else None
        if not (parts and self.panel.cb_truth.value):
            self.sc_truth.visible = False
            return
        pts = np.array([p.centre for p in parts.values()], np.float32).reshape(-1, 3)
        names = [p.object for p in parts.values()]
        objs = sorted(set(names))
        cols = np.array(
            [_hex_rgb(OBJECT_COLOURS[objs.index(n) % len(OBJECT_COLOURS)]) for n in names],
            np.uint8,
        )
        self.sc_truth.points = pts
        self.sc_truth.colors = cols
        self.sc_truth.visible = True
        key = ", ".join(
            f"<span style='color:{OBJECT_COLOURS[k % len(OBJECT_COLOURS)]}'>&#9679;</span> {n}"
            for k, n in enumerate(objs)
        )
        text = f"True objects (simulation): {key}"
        if self.panel.md_truth.content != text:
            self.panel.md_truth.content = text


def _hex_rgb(colour: str) -> tuple[int, int, int]:
    c = colour.lstrip("#")
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)
