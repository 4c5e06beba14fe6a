"""Simulated binocular head and world: the embedded default image source of the tracker.

A textured world (:mod:`tracker.sim.world`: scenarios A-D of the paper's section 4) is seen
by a simulated head (:mod:`tracker.sim.head`: tilt, two vergences, baseline, finite speed and
acceleration, encoders in counts, faults) through two pinhole cameras
(:mod:`tracker.sim.render`). Geometry and signs follow :mod:`tracker.geometry`; the dominant
camera is the LEFT one (centre at x = -baseline / 2).

Time: frame k is taken at ``t = k / fps`` (real time). The world runs at ``speed_scale`` times
real time (every motion, the gait and the lighting drift included); the head always runs in
real time. At ``speed_scale = 1`` the peak angular speeds seen from the head at rest are:
A 14.4 deg/s; B 12.9 deg/s (target1, 2 m) and 6.0 deg/s (target2, 3 m); C the walking person
~30 deg/s at 2.3 m depth, ~18 deg/s at 3.9 m (limbs faster); D as C plus the small target
14.0 deg/s. ``speed_scale = 0.1`` makes them ten times slower; ``fps = 0.8`` reproduces the
paper's frame rate.

The paper's conditions: ``fps = 0.8`` with ``speed_scale = PAPER_SPEED_SCALE`` (0.2), i.e.
rigid targets at 1.2-2.9 deg/s and the person walking at 0.24 m/s. That is the speed its
pulleys and walking subjects must have had for the paper's system to work at all: at
0.8 pairs/s a target at 2.9 deg/s moves 14 px between two frames, about the largest
displacement that motion detection, the 21 x 21 correspondence search and a saccade with
q = 3 frames ahead still follow (scenario A at 0.8 fps: lock-on 98% at 0.2, 2% at 1.0). With
it, A tracks well, B less well, C and D poorly, as in the paper's Tables 3-6; at 25 fps and
``speed_scale = 1`` all four track (see the README).

Usage::

    sim = Simulator("B", fps=25.0)
    frame = sim.grab()                      # frame 0 at t = 0
    sim.command(HeadCommand("velocity", tilt=0.0, verg_dom=0.1, verg_nondom=0.1))
    frame = sim.grab()                      # frame 1 at t = 0.04, head moved meanwhile

Everything is deterministic: the same arguments give byte-identical frames (textures from
``seed``, sensor noise seeded per frame and camera, encoder noise per head substep).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from tracker.params import Params
from tracker.sim.head import AXES, SUBSTEP, HeadLimits, SimHead
from tracker.sim.render import Camera, PartTruth, Truth, View, head_cameras, render_view
from tracker.sim.sweep import SWEEP_RADIUS_DEG, sweep_velocity
from tracker.sim.world import SCENARIOS, Scene, make_scenario, own_copy
from tracker.types import HeadCommand, HeadState

__all__ = [
    "Simulator",
    "PAPER_SPEED_SCALE",
    "SimFrame",
    "SimFaults",
    "SimHead",
    "HeadLimits",
    "Truth",
    "PartTruth",
    "Camera",
    "SCENARIOS",
    "AXES",
    "SUBSTEP",
    "make_scenario",
    "SWEEP_RADIUS_DEG",
    "RENDERINGS",
    "sweep_velocity",
]

RENDERINGS: dict[str, dict] = {
    "real": {"supersample": 2, "textures": "photo", "lens_blur": 0.5},
    "classic": {"supersample": 1, "textures": "procedural", "lens_blur": 0.0},
}
"""The simulator's two looks: ``real`` (the default: real photographs on the wall and the
targets, area sampling, lens blur) and ``classic`` (procedural textures, one bilinear lookup
per pixel, no blur: the rendering before real imagery, kept to compare)."""

PAPER_SPEED_SCALE = 0.2
"""World speed at which ``fps = 0.8`` reproduces the paper's experiments (see above)."""

PAPER_F_U = Params().f_u
"""Focal length (px) at 160 pixels wide; the default scales with the width."""

LIGHTING_PERIODS = (47.0, 19.0)
"""Periods (s of world time) of the two sinusoids of the lighting drift."""


@dataclass(frozen=True)
class SimFaults:
    """Optional faults of the simulated head and cameras (all off but sensor noise).

    Attributes
    ----------
    encoder_noise : float
        Gaussian noise of each encoder reading, standard deviation in counts.
    encoder_delay : float
        Age (s) of the encoder readings.
    optical_offset : float
        Distance (m) of each optical centre in front of its vergence axis, along the optical
        axis (a rotation then also translates the camera: the stabilising homography is no
        longer exact).
    lighting_amplitude : float
        Amplitude (fraction) of a slow global gain drift ``1 + a (0.7 sin(2 pi t / 47 s) +
        0.3 sin(2 pi t / 19 s))``, world time.
    sensor_noise : float
        Gaussian image noise, standard deviation in grey levels.
    lens_blur : float
        Standard deviation (px) of a Gaussian point spread of the lens, applied to the
        area-sampled image (0: none).
    """

    encoder_noise: float = 0.0
    encoder_delay: float = 0.0
    optical_offset: float = 0.0
    lighting_amplitude: float = 0.0
    sensor_noise: float = 1.0
    lens_blur: float = 0.5

    def __post_init__(self) -> None:
        for name in (
            "encoder_noise",
            "encoder_delay",
            "lighting_amplitude",
            "sensor_noise",
            "lens_blur",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0; got {v!r}")
        if not math.isfinite(self.optical_offset):
            raise ValueError("optical_offset must be finite")
        if self.lighting_amplitude >= 1.0:
            raise ValueError("lighting_amplitude must be below 1")


@dataclass(frozen=True)
class SimFrame:
    """One stereo frame of the simulator.

    Attributes
    ----------
    index : int
        Frame number (0 first).
    t : float
        Real time (s) of the frame, ``index / fps``.
    dominant, nondominant : numpy.ndarray
        (H, W) uint8 images of the left (dominant) and right cameras.
    head : HeadState
        The encoders' reading at frame time.
    truth : Truth
        Ground truth (labels, part projections, disparity queries).
    """

    index: int
    t: float
    dominant: np.ndarray
    nondominant: np.ndarray
    head: HeadState
    truth: Truth


class Simulator:
    """A simulated head in a simulated world; ``grab()`` gives one stereo frame at a time.

    Parameters
    ----------
    scenario : str
        "A", "B", "C" or "D" (see :mod:`tracker.sim.world`).
    fps : float
        Frame rate (frames per second of real time).
    width, height : int
        Image size.
    seed : int
        Seed of the textures, the sensor noise and the encoder noise.
    speed_scale : float
        World time / real time (scales every speed in the world).
    duration : float
        Length of a run (s); ``n_frames = round(duration * fps)``. grab() keeps going after
        it (the world motions are periodic); check :attr:`done`.
    faults : SimFaults, optional
        Faults and sensor noise (default: sensor noise 1 grey level only).
    limits : HeadLimits, optional
        Head limits.
    f_u : float, optional
        Focal length in pixels (default 221.8 * width / 160).
    baseline : float
        Distance between the optical centres (m).
    supersample : int
        Each image is rendered on a grid this many times finer and averaged over each pixel
        (area sampling, as a sensor integrates light; 1: one bilinear lookup per pixel, the
        rendering before real textures were added, which forgives a stabilisation's
        sub-pixel error).
    textures : {"photo", "procedural"}
        Real photographs on the background wall and the rigid targets (the default), or the
        procedural textures (:func:`tracker.sim.world.make_scenario`).
    sweep_deg : float
        Scenario E: speed (deg/s) of the head's own sweep (tracker commands are ignored).

    Notes
    -----
    Scenario E's head follows :func:`sweep_velocity` (a circle of
    :data:`SWEEP_RADIUS_DEG`) whatever the tracker commands: nothing moves in its world, so
    every target found is false.
    """

    def __init__(
        self,
        scenario: str = "B",
        fps: float = 25.0,
        width: int = 160,
        height: int = 120,
        seed: int = 1,
        speed_scale: float = 1.0,
        duration: float = 120.0,
        faults: SimFaults | None = None,
        limits: HeadLimits | None = None,
        f_u: float | None = None,
        baseline: float = 0.25,
        supersample: int = 2,
        textures: str = "photo",
        sweep_deg: float = 10.0,
    ) -> None:
        if not (math.isfinite(fps) and fps > 0.0):
            raise ValueError(f"fps must be positive; got {fps!r}")
        if width < 8 or height < 8:
            raise ValueError("width and height must be at least 8")
        if not (math.isfinite(speed_scale) and speed_scale >= 0.0):
            raise ValueError("speed_scale must be >= 0")
        if not (math.isfinite(duration) and duration > 0.0):
            raise ValueError("duration must be positive")
        if not (isinstance(supersample, int) and 1 <= supersample <= 4):
            raise ValueError(f"supersample must be an integer in [1, 4]; got {supersample!r}")
        if not (math.isfinite(sweep_deg) and 0.0 < sweep_deg <= 100.0):
            raise ValueError(f"sweep_deg must be in (0, 100]; got {sweep_deg!r}")
        self.supersample = supersample
        self.sweep_deg = float(sweep_deg)
        self.scenario_name = scenario.upper()
        self.fps = float(fps)
        self.width = int(width)
        self.height = int(height)
        self.seed = int(seed)
        self.speed_scale = float(speed_scale)
        self.duration = float(duration)
        self.n_frames = int(round(self.duration * self.fps))
        self.faults = faults if faults is not None else SimFaults()
        self.limits = limits if limits is not None else HeadLimits()
        self.f_u = float(f_u) if f_u is not None else PAPER_F_U * self.width / 160.0
        self.baseline = float(baseline)
        self._noise_bank: np.ndarray | None = None
        texel_scale = round(min(8.0, max(0.25, supersample * self.f_u / PAPER_F_U)), 3)
        cached = make_scenario(self.scenario_name, self.seed, texel_scale, textures)
        self.scene: Scene = own_copy(cached)  # this simulator's to change
        self.head = SimHead(
            self.limits,
            encoder_noise=self.faults.encoder_noise,
            encoder_delay=self.faults.encoder_delay,
            seed=self.seed,
        )
        self.reset()

    # --- state ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the start: head at rest at zero angles, next grab() is frame 0 at t = 0."""
        self.head.reset()
        self.frame_index = -1
        self.t = 0.0

    @property
    def done(self) -> bool:
        """True once the last frame of the run (``n_frames - 1``) has been grabbed."""
        return self.frame_index >= self.n_frames - 1

    @property
    def world_time(self) -> float:
        """World time of the last frame (``t * speed_scale``)."""
        return self.t * self.speed_scale

    @property
    def sweeping(self) -> bool:
        """Whether the head sweeps by itself (scenario E)."""
        return self.scenario_name == "E"

    def command(self, cmd: HeadCommand) -> None:
        """Send a head command (applies from now until the next one; ignored in E)."""
        if not self.sweeping:
            self.head.command(cmd)

    def lighting_gain(self, world_t: float) -> float:
        """Global gain of the lighting drift at world time ``world_t``."""
        a = self.faults.lighting_amplitude
        if a == 0.0:
            return 1.0
        p1, p2 = LIGHTING_PERIODS
        return 1.0 + a * (
            0.7 * math.sin(2.0 * math.pi * world_t / p1)
            + 0.3 * math.sin(2.0 * math.pi * world_t / p2)
        )

    def cameras(self, supersample: int = 1) -> tuple[Camera, Camera]:
        """The (dominant, non-dominant) cameras at the head's true angles now, of images
        ``supersample`` times finer (same pixel-centre convention: ``x_fine = s (x + 1/2)
        - 1/2``)."""
        tilt, vd, vn = self.head.true_angles()
        dom, nd = head_cameras(
            tilt,
            vd,
            vn,
            self.f_u,
            self.width,
            self.height,
            self.baseline,
            self.faults.optical_offset,
        )
        if supersample == 1:
            return dom, nd
        fine = np.array(
            [
                [supersample, 0.0, 0.5 * supersample - 0.5],
                [0.0, supersample, 0.5 * supersample - 0.5],
                [0.0, 0.0, 1.0],
            ]
        )
        return tuple(  # type: ignore[return-value]
            Camera(c.C, c.R, fine @ c.K, c.width * supersample, c.height * supersample)
            for c in (dom, nd)
        )

    # --- frames -----------------------------------------------------------------------------
    def _noise(self, index: int, cam_id: int) -> np.ndarray:
        """Sensor noise of one image: a window of a seeded Gaussian bank at a seeded offset.

        The bank (2H x 2W, i.i.d. Gaussian, fixed by ``seed``) is drawn once; each frame and
        camera takes the window at an offset drawn from ``default_rng((seed, index, camera))``,
        so the noise is white within an image, different from frame to frame and
        reproducible, at a fraction of the cost of fresh Gaussian draws.
        """
        h, w = self.height, self.width
        if self._noise_bank is None:
            rng = np.random.default_rng([self.seed, 104723])
            bank = rng.standard_normal((2 * h, 2 * w), dtype=np.float32)
            self._noise_bank = bank * np.float32(self.faults.sensor_noise)
        oy, ox = np.random.default_rng([self.seed, 104729, index, cam_id]).integers(0, (h, w), 2)
        return self._noise_bank[oy : oy + h, ox : ox + w]

    def _sample(self, img: np.ndarray, labels: np.ndarray, planes: dict) -> tuple:
        """Area-sample a fine rendering to the image grid, then the lens blur; labels are
        the fine label at each pixel's centre."""
        ss = self.supersample
        if ss > 1:
            img = cv2.resize(img, (self.width, self.height), interpolation=cv2.INTER_AREA)
            labels = np.ascontiguousarray(labels[ss // 2 :: ss, ss // 2 :: ss])
        if self.faults.lens_blur > 0.0:
            img = cv2.GaussianBlur(img, (0, 0), self.faults.lens_blur)
        return img, labels, planes

    def grab(self) -> SimFrame:
        """The next stereo frame: advance head and world by 1 / fps (none for frame 0)."""
        k = self.frame_index + 1
        t = k / self.fps
        if self.sweeping:
            self.head.command(sweep_velocity(self.t, self.sweep_deg))
        if k > 0:
            self.head.advance(t - self.t)
        self.frame_index = k
        self.t = t
        return self.render(k, t)

    def render(self, index: int, t: float) -> SimFrame:
        """Render the frame of the present head state at real time ``t`` (no advance)."""
        wt = t * self.speed_scale
        placed = self.scene.place(wt)
        dom_cam, nd_cam = self.cameras()
        fine_d, fine_n = self.cameras(self.supersample)
        img_d, lab_d, planes = self._sample(*render_view(self.scene, placed, fine_d))
        img_n, lab_n, _ = self._sample(*render_view(self.scene, placed, fine_n))
        gain = self.lighting_gain(wt)
        images = []
        for cam_id, img in ((0, img_d), (1, img_n)):
            if gain != 1.0:
                img *= np.float32(gain)
            if self.faults.sensor_noise > 0.0:
                img += self._noise(index, cam_id)
            img += np.float32(0.5)
            np.clip(img, 0.0, 255.0, out=img)
            images.append(img.astype(np.uint8))
        count_d = np.bincount(lab_d.ravel(), minlength=256)
        count_n = np.bincount(lab_n.ravel(), minlength=256)
        parts: dict[int, PartTruth] = {}
        for _anchor, items in placed:
            for part, pose, _layer in items:
                c = pose.centre
                xd, yd, zd = dom_cam.project(c)
                xn, yn, zn = nd_cam.project(c)
                parts[part.label] = PartTruth(
                    label=part.label,
                    object=part.obj,
                    name=part.name,
                    centre=(float(c[0]), float(c[1]), float(c[2])),
                    dom_xy=(xd, yd) if zd > 0.0 else None,
                    nondom_xy=(xn, yn) if zn > 0.0 else None,
                    visible_dom=int(count_d[part.label]),
                    visible_nondom=int(count_n[part.label]),
                )
        truth = Truth(lab_d, lab_n, parts, View(dom_cam, nd_cam, planes))
        return SimFrame(index, t, images[0], images[1], self.head.read(), truth)

    def __iter__(self):
        """Iterate over the remaining frames of the run."""
        while not self.done:
            yield self.grab()
