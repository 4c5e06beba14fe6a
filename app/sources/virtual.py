"""A virtual head over real footage: a wide monocular video (or image) is the world.

The head (a :class:`tracker.sim.head.SimHead`: finite speed and acceleration, ballistic
position moves, angle limits, encoders in counts) looks at the world through two virtual
pinhole cameras of the tracker's resolution and focal length ``f_u``. Closed-loop tracking
on recorded footage, without a head.

**World pixel scale.** The world image is taken to be the view of a camera at zero angles
with the same principal-point convention (the image centre) and focal length
``f_w = scale * f_u`` world pixels; on loading, each world frame is resized by ``1 / scale``
so that the stored world is rendered *at the tracker's focal length* (one world pixel = one
tracker pixel at the image centre). ``scale = 1`` (default) uses the footage as is; e.g. a
1280-pixel-wide video with ``scale = 2`` gives a 640-pixel world.

**Rendering.** Each view is rendered from the *full-resolution* footage onto a canvas
``supersample = min(4, floor(scale))`` times finer than the image, then averaged over each
image pixel (``cv2.INTER_AREA``): area sampling, as a sensor integrates light over a pixel,
so that every frame has the same blur whatever its sub-pixel offset. With ``scale = 1`` there
is nothing finer to sample and a view is one bilinear lookup per pixel, which blurs each frame
by its own fractional offset (a test the tracker must also survive, but not what a camera
does): use ``scale >= 2`` to evaluate on real footage. A Gaussian lens blur of ``lens_blur``
pixels (default 0.5, as the simulator's) follows: no camera images a scene with the sharpness
of an ideal area sampler (optics, and the demosaicing of a colour sensor, blur it), and
without it fine texture (fur, gravel) aliases as no real camera does.

**Projection** (``projection="rotation"``, default): a world pixel ``p_w`` is the direction
``K_w^-1 p_w`` of the base frame; the camera at (tilt, vergence) with rotation
``R = camera_rotation(tilt, verg)`` (:mod:`tracker.geometry`) sees it at
``p = K R^T K_w^-1 p_w``, so each view is ``cv2.warpPerspective`` of the world by that
homography. The optical axis then meets the world at ``(c_x + f_u tan(gamma), c_y + ...)``
(eq. 12: a vergence of gamma moves the window centre by ``f_u tan(gamma)`` world pixels;
positive vergence to +x, positive tilt to +y), and the tracker's stabilising homography
``K R2^T R1 K^-1`` is exact for it. ``projection="crop"`` moves a plain crop window by
``(f_u tan(gamma), f_u tan(theta))`` instead (a translation). It matches the tracker's
rotation model only near zero angles: a small rotation ``d gamma`` shifts the crop by
``f_u d gamma / cos^2(gamma)`` where the tracker expects ``f_u d gamma`` (+3 % at 10 deg,
+70 % at 40 deg), and off-centre pixels move as under a translation. Measured on the test's
world (a square swept over +-42 deg): lock-on 99 % with "rotation", 17 % with "crop". Use
"crop" only for worlds a few tens of degrees wide at most, or to study that mismatch.

**Non-dominant view**: the same world warped with the non-dominant vergence, after
shifting the world by ``disparity`` pixels along x: with equal vergences, a world point seen
at ``x`` in the dominant image is at ``x + disparity`` in the non-dominant one (the
tracker's sign: ``registered = centroid + disparity``). Default 0 (the world is far away).

**Time and dynamics**, as in the simulator: frame ``k`` is the world video's frame ``k`` at
``t = k / fps`` (the video's rate); before rendering it the head is advanced by the time
since the previous frame at the true angles, and ``head`` is :meth:`SimHead.read` (quantised
encoders, true velocities, ``ballistic`` while a position move is under way, so the tracker
drops those frames exactly as with the simulator). Fast mode (``realtime=False``) gives every
frame; live mode paces frames at the video's rate and, when the reader is slower, skips to
the newest due frame (drops counted) with the head advanced by the whole elapsed time.

**Angle limits** (``limits=None``): the simulator's speeds and acceleration
(:class:`~tracker.sim.head.HeadLimits` defaults) with angle ranges that keep a crop window
inside the world: ``|gamma| <= atan((W_w - W) / 2 / f_u)`` and likewise for tilt (at least
0.5 degree); with the rotation projection the view's corners may then show some border.

Ground truth for evaluations: :meth:`VirtualHeadSource.world_to_image` maps a world pixel to
either view at given (or the last frame's) true angles; every frame also carries its true
``angles`` and ``world_index``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from tracker.geometry import camera_rotation, intrinsics
from tracker.params import Params
from tracker.sim.head import HeadLimits, SimHead
from tracker.types import HeadCommand

from .base import Pacer, SourceError, StereoFrame, to_grey
from .readers import IMAGE_EXTENSIONS, VideoReader
from .virtual_world import ImageWorld, apply_homography, check_options, pixel_scale, world_limits

__all__ = ["VirtualHeadSource", "VirtualFrame", "world_limits"]

Projection = Literal["rotation", "crop"]
View = Literal["dominant", "nondominant"]
Angles = tuple[float, float, float]
"""True (tilt, verg_dom, verg_nondom) of the virtual head, radians."""


@dataclass(frozen=True)
class VirtualFrame(StereoFrame):
    """A :class:`~app.sources.base.StereoFrame` with the virtual head's ground truth.

    Attributes
    ----------
    angles : tuple of float
        True ``(tilt, verg_dom, verg_nondom)`` (radians) the views were rendered at.
    world_index : int
        Frame of the world video shown (0 first; an image world: always 0).
    """

    angles: tuple[float, float, float] = (0.0, 0.0, 0.0)
    world_index: int = 0


class VirtualHeadSource:
    """Virtual binocular head looking at a wide video (see the module docstring).

    Parameters
    ----------
    world : str, Path or numpy.ndarray
        A video file, an image file, or an image array (grey or BGR).
    width, height : int
        Tracker resolution.
    fps : float, optional
        Frame rate of an image world (a video's own rate is used otherwise; this is the
        fallback when the file gives none).
    f_u : float, optional
        Focal length of the virtual cameras (px); default ``Params().f_u * width / 160``.
    scale : float
        World pixels per tracker pixel of the footage (``f_w = scale * f_u``).
    disparity : float
        Fixed horizontal disparity of the non-dominant view (px).
    realtime : bool
        Live mode (paced at the video's rate, newest due frame) or fast mode (every frame).
    loop : bool
        Restart the world video at its end (the head keeps its state).
    limits : HeadLimits, optional
        Head limits; default :func:`world_limits`.
    projection : {"rotation", "crop"}
        Rotation homography (exact for the tracker) or a translated crop window.
    border : int
        Grey level outside the world.
    duration : float, optional
        Length of a run over an image world (s): ``n_frames = round(duration * fps)``.
    encoder_noise, encoder_delay : float
        Encoder faults of the :class:`SimHead` (counts, s).
    """

    def __init__(
        self,
        world: str | Path | np.ndarray,
        *,
        width: int = 160,
        height: int = 120,
        fps: float | None = None,
        f_u: float | None = None,
        scale: float = 1.0,
        disparity: float = 0.0,
        realtime: bool = False,
        loop: bool = False,
        limits: HeadLimits | None = None,
        projection: Projection = "rotation",
        border: int = 128,
        duration: float | None = None,
        encoder_noise: float = 0.0,
        encoder_delay: float = 0.0,
        optical_offset: float = 0.0,
        distance: float = 3.0,
        lens_blur: float = 0.5,
    ) -> None:
        check_options(
            width, height, scale, disparity, projection, fps, optical_offset, distance, lens_blur
        )
        self.lens_blur = float(lens_blur)
        self.optical_offset = float(optical_offset)
        self.distance = float(distance)
        self.width, self.height = int(width), int(height)
        self.f_u = float(f_u) if f_u is not None else Params().f_u * self.width / 160.0
        self.scale = float(scale)
        self.disparity = float(disparity)
        self.realtime = bool(realtime)
        self.loop = bool(loop)
        self.projection: Projection = projection
        self.border = int(border)
        self.world_name = "array" if isinstance(world, np.ndarray) else str(world)
        self._reader: VideoReader | ImageWorld
        if isinstance(world, np.ndarray):
            self._reader = ImageWorld(world, fps or 25.0)
        else:
            path = Path(world)
            if not path.is_file():
                raise SourceError(f"world video or image not found: {path}")
            if path.suffix.lower() in IMAGE_EXTENSIONS:
                img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
                if img is None:
                    raise SourceError(f"cannot read world image {path}")
                self._reader = ImageWorld(img, fps or 25.0)
            else:
                self._reader = VideoReader(path, fps)
        self.fps = float(self._reader.fps)
        if duration is not None and not (math.isfinite(duration) and duration > 0.0):
            raise SourceError("duration must be positive")
        self.duration = duration
        first = self._reader.get(0)
        if first is None:
            raise SourceError(f"world {self.world_name} has no frame")
        self._full0 = to_grey(np.asarray(first[0]))
        self._world0 = self._prepare(first[0])
        wh, ww = self._world0.shape
        self.world_size = (ww, wh)
        self.limits = (
            limits
            if limits is not None
            else world_limits(self.world_size, (self.width, self.height), self.f_u)
        )
        self.head = SimHead(self.limits, encoder_noise=encoder_noise, encoder_delay=encoder_delay)
        fh, fw = self._full0.shape
        # footage pixel -> world pixel (cv2.resize's centre convention, per axis)
        sx, sy = ww / fw, wh / fh
        self._from_footage = np.array(
            [[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]]
        )
        self.supersample = int(min(4, max(1, math.floor(min(fw / ww, fh / wh) + 1e-9))))
        self._k_t = intrinsics(self.f_u, self.width, self.height)
        self._k_w_inv = np.linalg.inv(intrinsics(self.f_u, ww, wh))
        self.reset()

    # --- world ------------------------------------------------------------------------------
    def _prepare(self, img: np.ndarray) -> np.ndarray:
        grey = to_grey(np.asarray(img))
        if self.scale != 1.0:
            h, w = grey.shape
            size = (max(1, int(round(w / self.scale))), max(1, int(round(h / self.scale))))
            interp = cv2.INTER_AREA if self.scale > 1.0 else cv2.INTER_LINEAR
            grey = cv2.resize(grey, size, interpolation=interp)
        return grey

    @property
    def n_frames(self) -> int | None:
        """World video frames (None when looping; an image world: from ``duration``)."""
        if self.loop:
            return None
        if isinstance(self._reader, ImageWorld):
            return None if self.duration is None else int(round(self.duration * self.fps))
        return self._reader.n_frames

    @property
    def world_is_image(self) -> bool:
        """Whether the world is a still image (not a video)."""
        return isinstance(self._reader, ImageWorld)

    @property
    def done(self) -> bool:
        n = self.n_frames
        return n is not None and self.index >= n - 1

    # --- geometry ---------------------------------------------------------------------------
    def homography(self, tilt: float, verg: float, view: View = "dominant") -> np.ndarray:
        """World pixel -> image pixel homography of one view at the given true angles."""
        shift = np.eye(3)
        if view == "nondominant":
            shift[0, 2] = self.disparity
        elif view != "dominant":
            raise ValueError(f"view must be 'dominant' or 'nondominant'; got {view!r}")
        if self.projection == "rotation":
            r = camera_rotation(tilt, verg)
            # camera centre C = optical_offset * optical axis; world plane z = distance:
            # X - C = (distance K_w^-1 - C e3^T) p_w for a world pixel p_w = (x, y, 1)
            centre = (self.optical_offset / self.distance) * r[:, 2]
            plane = self._k_w_inv - np.outer(centre, [0.0, 0.0, 1.0])
            return self._k_t @ r.T @ plane @ shift
        ww, wh = self.world_size
        tx = (self.width - 1) / 2.0 - (ww - 1) / 2.0 - self.f_u * math.tan(verg)
        ty = (self.height - 1) / 2.0 - (wh - 1) / 2.0 - self.f_u * math.tan(tilt)
        return np.array([[1.0, 0.0, tx], [0.0, 1.0, ty], [0.0, 0.0, 1.0]]) @ shift

    def world_to_image(
        self, x: float, y: float, angles: Angles | None = None, view: View = "dominant"
    ) -> tuple[float, float]:
        """Image position (px) of world pixel ``(x, y)`` in one view.

        Parameters
        ----------
        x, y : float
            World pixel (of the world at the tracker's focal length, i.e. footage pixels
            divided by ``scale``).
        angles : tuple, optional
            True ``(tilt, verg_dom, verg_nondom)``; default: those of the last frame.
        view : {"dominant", "nondominant"}
        """
        return apply_homography(self._view_homography(angles, view), x, y)

    def _view_homography(self, angles: tuple[float, float, float] | None, view: View) -> np.ndarray:
        """World -> image homography of ``view`` at ``angles`` (default: the last frame's)."""
        tilt, vd, vn = angles if angles is not None else self.angles
        return self.homography(tilt, vd if view == "dominant" else vn, view)

    def image_to_world(
        self, x: float, y: float, angles: Angles | None = None, view: View = "dominant"
    ) -> tuple[float, float]:
        """World pixel seen at image pixel ``(x, y)`` of one view (inverse of
        :meth:`world_to_image`)."""
        return apply_homography(np.linalg.inv(self._view_homography(angles, view)), x, y)

    def world_frames(self, limit: int | None = None) -> list[np.ndarray]:
        """The world's frames as the views are rendered from (grey, at the tracker's focal
        length), from the first to ``limit`` (or the end); an image world: one frame."""
        if isinstance(self._reader, ImageWorld):
            return [self._world0]
        out = []
        self._reader.open()
        k = 0
        while limit is None or k < limit:
            got = self._reader.get(k)
            if got is None:
                break
            out.append(self._prepare(got[0]))
            k += 1
        self._reader.open()
        self._world_key = (0, -1)  # the next grab re-reads its frame
        return out

    def _render(self, footage: np.ndarray, tilt: float, verg: float, view: View) -> np.ndarray:
        """One view as a camera sees it: the footage frame (full resolution) warped onto a
        canvas ``supersample`` times finer than the image, then each image pixel the mean of
        its canvas pixels (area sampling, as a sensor integrates over a pixel). A single
        bilinear lookup would blur each frame by a different amount (by its fractional
        offset), which a real camera does not do."""
        ss = self.supersample
        hom = pixel_scale(ss) @ self.homography(tilt, verg, view) @ self._from_footage
        canvas = cv2.warpPerspective(
            footage,
            hom,
            (self.width * ss, self.height * ss),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=self.border,
        )
        view = canvas
        if ss > 1:
            view = cv2.resize(canvas, (self.width, self.height), interpolation=cv2.INTER_AREA)
        if self.lens_blur > 0.0:
            view = cv2.GaussianBlur(view, (0, 0), self.lens_blur)
        return view

    # --- runner protocol --------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the world's first frame with the head at rest at zero angles."""
        self.head.reset()
        self._reader.open()
        self.index = -1
        self._g = -1
        self._base = 0
        self._world: np.ndarray = self._full0
        self._world_index = 0
        self._world_key = (1, 0)
        self.angles: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.drops = 0
        self.passes = 1
        self.pacer = Pacer()
        self.ended = False

    def command(self, cmd: HeadCommand) -> None:
        """Send a head command to the virtual head (applies from now until the next one)."""
        self.head.command(cmd)

    def _next_global(self) -> int:
        g = self._g + 1
        return self.pacer.next_frame(g, self.fps) if self.realtime else g

    def _world_frame(self, g: int) -> None:
        while True:
            k = g - self._base
            n = self._reader.n_frames
            if n is not None and k >= n:
                if not self.loop:
                    self.ended = True
                    return  # the world freezes on its last frame
                self._base += n
                self.passes += 1
                self._reader.open()
                continue
            got = self._reader.get(k)
            if got is None:  # shorter than reported
                if not self.loop or not self._reader.n_frames:
                    self.ended = True
                    return
                continue
            key = (self.passes, got[2])
            if key != self._world_key:
                self._world = to_grey(np.asarray(got[0]))
                self._world_key = key
            self._world_index = got[2]
            return

    def grab(self) -> VirtualFrame:
        """Advance head and world to the next frame and render both views."""
        g = self._next_global()
        skipped = 0
        if self._g >= 0:
            self.head.advance((g - self._g) / self.fps)
            skipped = g - self._g - 1
            self.drops += skipped
        self._g = g
        self._world_frame(g)
        self.index += 1
        tilt, vd, vn = self.head.true_angles()
        self.angles = (tilt, vd, vn)
        dom = self._render(self._world, tilt, vd, "dominant")
        nd = self._render(self._world, tilt, vn, "nondominant")
        return VirtualFrame(
            index=self.index,
            t=g / self.fps,
            dominant=dom,
            nondominant=nd,
            head=self.head.read(),
            truth=None,
            skew_ms=0.0,
            stale=False,
            seq=(self._world_index, self._world_index),
            dropped=skipped,
            angles=self.angles,
            world_index=self._world_index,
        )

    def close(self) -> None:
        """Release the world video."""
        self._reader.close()

    def __enter__(self) -> VirtualHeadSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def status(self) -> dict[str, Any]:
        """World, head angles (degrees) and limits, drops, mode."""
        tilt, vd, vn = self.angles
        return {
            "kind": "virtual",
            "ok": True,
            "world": self.world_name,
            "world_size": list(self.world_size),
            "world_index": self._world_index,
            "passes": self.passes,
            "ended": self.ended,
            "frames": self.index + 1,
            "drops": self.drops,
            "fps": self.fps,
            "size": [self.width, self.height],
            "mode": "live" if self.realtime else "fast",
            "projection": self.projection,
            "disparity": self.disparity,
            "angles_deg": {
                "tilt": math.degrees(tilt),
                "verg_dom": math.degrees(vd),
                "verg_nondom": math.degrees(vn),
            },
            "ballistic": self.head.ballistic,
            "limits": {
                "tilt_deg": [self.limits.tilt_min_deg, self.limits.tilt_max_deg],
                "verg_deg": [self.limits.verg_min_deg, self.limits.verg_max_deg],
            },
            "cameras": [],
        }
