"""The simulated world: planar textured parts moving in the head's base frame.

Base frame (the head's, fixed): origin at the middle of the baseline on the tilt axis, x right,
y down, z forward, metres. The floor is the plane ``y = FLOOR_Y`` (the cameras are 1.4 m above
it). Every object is a set of planar textured quads (:class:`Part`); at world time ``t`` an
object gives each of its parts a :class:`Pose` (centre and the unit ``right`` and ``down``
axes of the quad) and a layer (drawing order within the object, larger = nearer).

Scenarios (the paper's experiments, section 4), 120 s each; angular speeds are as seen from
the head at rest at zero angles, at ``speed_scale`` 1 (they scale linearly with it):

- **A**: ``target1``, a 0.28 m square of paper with black tape at 2.5 m depth, x = 1.2 sin
  (2 pi t / 12 s) m (starting at x = 0.4 m), y small (+-0.08 m, 17 s). Peak 14.4 deg/s.
- **B**: ``target1`` 0.26 m at 2.0 m, x = 1.0 sin(2 pi t / 14 s) m, peak 12.9 deg/s;
  ``target2`` 0.30 m at 3.0 m, x = 1.3 sin(2 pi t / 26 s + pi + 0.5) m, peak 6.0 deg/s.
  Their paths cross about every 7-9 s (target1 passes in front).
- **C**: ``person``, 1.75 m tall, 10 parts (head, torso, upper/lower arms, thighs, shins),
  walking at 1.2 m/s round an ellipse (x +-1.8 m, depth 2.3-3.9 m, one lap in ~7.1 s; at
  t = 0 straight ahead on the far side at 3.9 m, walking to the left of the image),
  stride 0.9 Hz, arms +-25 deg, thighs +-30 deg, knee and elbow flexion, torso bob 2.5 cm.
  Lateral speed 1.2 m/s: peak ~30 deg/s at 2.3 m, ~18 deg/s on the far side; the limbs swing
  up to ~60 deg/s more in the image.
- **D**: C plus ``small``, a 0.15 m square at 1.8 m depth above the person's shoulders,
  x = 0.7 sin(2 pi t / 10 s) m, peak 14.0 deg/s.

The background is a 50 m x 24 m textured wall at 6 m depth (moderate contrast, grey std 20),
large enough that the head at its angle limits sees only the wall at the image edges.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from dataclasses import dataclass, field

import numpy as np

from tracker.sim import textures as tx

__all__ = [
    "FLOOR_Y",
    "Pose",
    "Part",
    "SinePath",
    "RigidTarget",
    "Walker",
    "Scene",
    "SCENARIOS",
    "make_scenario",
]

FLOOR_Y = 1.4
"""Floor height in the base frame (y down): the cameras are 1.4 m above the floor."""

_DOWN = np.array([0.0, 1.0, 0.0])
_RIGHT = np.array([1.0, 0.0, 0.0])

SCENARIOS: dict[str, str] = {
    "A": "One rigid textured target translating mainly horizontally over the background",
    "B": "Two rigid targets at 2 m and 3 m translating independently; their paths cross",
    "C": "A walking person: 10 parts moving non-rigidly, rotating and changing scale",
    "D": "The walking person plus a small rigid translating target",
    "E": "Nothing moves; the head sweeps over the real-textured wall by itself (any target "
    "is false)",
}


@dataclass(frozen=True)
class Pose:
    """Placement of a quad: ``centre`` and unit axes ``right`` (texture +x), ``down`` (+y)."""

    centre: np.ndarray
    right: np.ndarray
    down: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        """Unit normal ``right x down`` (points away from a viewer who sees the texture)."""
        return np.cross(self.right, self.down)


@dataclass(eq=False)
class Part:
    """One planar textured quad of an object.

    Attributes
    ----------
    label : int
        Label in the ground-truth label images (0 is the background).
    obj : str
        Name of the object the part belongs to.
    name : str
        Name of the part (e.g. ``"torso"``).
    size : tuple of float
        Width and height (m).
    tex : numpy.ndarray
        (h, w, 2) uint8: grey level and alpha.
    """

    label: int
    obj: str
    name: str
    size: tuple[float, float]
    tex: np.ndarray

    def __post_init__(self) -> None:
        self.grey = np.ascontiguousarray(self.tex[..., 0])  # for single-channel warps

    def texel_frame(self, pose: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(origin, du, dv)``: the 3-D point of texel (0, 0) and the steps of one texel.

        Texel (s, t) (its centre, OpenCV convention) lies at ``origin + s du + t dv``; the
        texture centre ``((w-1)/2, (h-1)/2)`` is the pose centre.
        """
        th, tw = self.tex.shape[:2]
        wm, hm = self.size
        du = pose.right * (wm / tw)
        dv = pose.down * (hm / th)
        origin = pose.centre - du * ((tw - 1) / 2.0) - dv * ((th - 1) / 2.0)
        return origin, du, dv


@dataclass(frozen=True)
class SinePath:
    """``centre + amp * sin(2 pi t / period + phase)`` per coordinate (m, s, rad)."""

    centre: tuple[float, float, float]
    amp: tuple[float, float, float]
    period: tuple[float, float, float]
    phase: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def at(self, t: float) -> np.ndarray:
        """Position at world time ``t``."""
        return np.array(
            [
                c + a * math.sin(2.0 * math.pi * t / p + ph)
                for c, a, p, ph in zip(self.centre, self.amp, self.period, self.phase, strict=True)
            ]
        )


class SceneObject:
    """An object of the world: parts and their poses over world time."""

    name: str
    parts: list[Part]

    def place(self, t: float) -> list[tuple[Part, Pose, int]]:
        """Every part with its pose and layer at world time ``t``."""
        raise NotImplementedError

    def anchor(self, t: float) -> np.ndarray:
        """A representative 3-D point (for ordering objects by distance)."""
        raise NotImplementedError


class RigidTarget(SceneObject):
    """A fronto-parallel square translating along a :class:`SinePath`."""

    def __init__(self, name: str, label: int, size: float, path: SinePath, tex: np.ndarray):
        self.name = name
        self.path = path
        self.parts = [Part(label, name, name, (size, size), tex)]

    def place(self, t: float) -> list[tuple[Part, Pose, int]]:
        return [(self.parts[0], Pose(self.path.at(t), _RIGHT, _DOWN), 0)]

    def anchor(self, t: float) -> np.ndarray:
        return self.path.at(t)


@dataclass(frozen=True)
class _Limb:
    name: str
    width: float
    length: float


class Walker(SceneObject):
    """An articulated person walking round an ellipse, every part a quad facing the head.

    Parameters
    ----------
    name : str
        Object name.
    first_label : int
        Label of the first part; the 10 parts take consecutive labels in the order head,
        torso, upper_arm_l, upper_arm_r, lower_arm_l, lower_arm_r, thigh_l, thigh_r, shin_l,
        shin_r.
    rng : numpy.random.Generator
        Source of the clothes' textures.
    ppm : float
        Texels per metre.
    centre_z, semi_x, semi_z : float
        The ellipse ``x = semi_x sin(phi)``, ``z = centre_z - semi_z cos(phi)`` (m).
    speed : float
        Walking speed (m/s); the gait runs at ``stride_hz`` strides per second.
    start : float
        Fraction of a lap walked at t = 0 (0.5: at x = 0 on the far side, walking left).
    """

    OVERLAP = 0.03
    NAMES = (
        "head",
        "torso",
        "upper_arm_l",
        "upper_arm_r",
        "lower_arm_l",
        "lower_arm_r",
        "thigh_l",
        "thigh_r",
        "shin_l",
        "shin_r",
    )

    def __init__(
        self,
        name: str,
        first_label: int,
        rng: np.random.Generator,
        ppm: float,
        centre_z: float = 3.1,
        semi_x: float = 1.8,
        semi_z: float = 0.8,
        speed: float = 1.2,
        stride_hz: float = 0.9,
        arm_swing_deg: float = 25.0,
        leg_swing_deg: float = 30.0,
        bob: float = 0.025,
        start: float = 0.5,
    ) -> None:
        self.name = name
        self.centre_z, self.semi_x, self.semi_z = centre_z, semi_x, semi_z
        self.speed, self.stride_hz = speed, stride_hz
        self.arm_swing = math.radians(arm_swing_deg)
        self.leg_swing = math.radians(leg_swing_deg)
        self.bob = bob
        self.start = float(start)
        phi = np.linspace(0.0, 2.0 * math.pi, 4097)
        xs, zs = semi_x * np.sin(phi), centre_z - semi_z * np.cos(phi)
        seg = np.hypot(np.diff(xs), np.diff(zs))
        self._phi = phi
        self._arc = np.concatenate([[0.0], np.cumsum(seg)])
        self.lap = float(self._arc[-1])
        shirt = float(rng.uniform(125.0, 165.0))
        trousers = float(rng.uniform(55.0, 85.0))
        ov = self.OVERLAP
        self.limbs = {
            "upper_arm": _Limb("upper_arm", 0.09, 0.30),
            "lower_arm": _Limb("lower_arm", 0.08, 0.30),
            "thigh": _Limb("thigh", 0.15, 0.45),
            "shin": _Limb("shin", 0.12, 0.48),
        }
        texs: dict[str, tuple[tuple[float, float], np.ndarray]] = {
            "head": ((0.19, 0.24), tx.head_texture(rng, 0.19, 0.24, ppm)),
            "torso": ((0.34, 0.58), tx.shirt_texture(rng, 0.34, 0.58, ppm, shirt)),
        }
        for side in ("l", "r"):
            lb = self.limbs["upper_arm"]
            texs[f"upper_arm_{side}"] = (
                (lb.width, lb.length + ov),
                tx.shirt_texture(rng, lb.width, lb.length + ov, ppm, shirt, math.pi / 2),
            )
        for side in ("l", "r"):
            lb = self.limbs["lower_arm"]
            texs[f"lower_arm_{side}"] = (
                (lb.width, lb.length + ov),
                tx.skin_sleeve(rng, lb.width, lb.length + ov, ppm, shirt, 0.09),
            )
        for side in ("l", "r"):
            lb = self.limbs["thigh"]
            texs[f"thigh_{side}"] = (
                (lb.width, lb.length + ov),
                tx.trousers_texture(rng, lb.width, lb.length + ov, ppm, trousers),
            )
        for side in ("l", "r"):
            lb = self.limbs["shin"]
            texs[f"shin_{side}"] = (
                (lb.width, lb.length + ov),
                tx.trousers_texture(rng, lb.width, lb.length + ov, ppm, trousers, 0.08),
            )
        self.parts = [
            Part(first_label + i, name, n, texs[n][0], texs[n][1]) for i, n in enumerate(self.NAMES)
        ]
        self._by_name = {p.name: p for p in self.parts}

    # --- path -------------------------------------------------------------------------------
    def ground(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Ground point under the person and unit walking direction at world time ``t``."""
        s = (self.speed * t + self.start * self.lap) % self.lap
        phi = float(np.interp(s, self._arc, self._phi))
        p = np.array(
            [self.semi_x * math.sin(phi), FLOOR_Y, self.centre_z - self.semi_z * math.cos(phi)]
        )
        d = np.array([self.semi_x * math.cos(phi), 0.0, self.semi_z * math.sin(phi)])
        return p, d / np.linalg.norm(d)

    def anchor(self, t: float) -> np.ndarray:
        p, _ = self.ground(t)
        return p + np.array([0.0, -1.1, 0.0])

    # --- body -------------------------------------------------------------------------------
    def place(self, t: float) -> list[tuple[Part, Pose, int]]:
        g, walk = self.ground(t)
        horiz = np.array([g[0], 0.0, g[2]])
        n = -horiz / np.linalg.norm(horiz)  # towards the head
        r = np.array([g[2], 0.0, -g[0]]) / np.linalg.norm(horiz)  # image right seen from head
        sgn = 1.0 if float(walk @ r) >= 0.0 else -1.0
        ph = 2.0 * math.pi * self.stride_hz * t
        lift = self.bob * 0.5 * (1.0 - math.cos(2.0 * ph))  # up twice per stride

        def at(h_above_floor: float, lateral: float, towards: float) -> np.ndarray:
            return g + _DOWN * (-(h_above_floor + lift)) + r * lateral + n * towards

        def limb_pose(joint: np.ndarray, ang: float, limb: _Limb) -> tuple[Pose, np.ndarray]:
            # angle in the billboard plane, positive = towards the walking direction
            a = sgn * ang
            direction = math.sin(a) * r + math.cos(a) * _DOWN
            right = math.cos(a) * r - math.sin(a) * _DOWN
            centre = joint + direction * ((limb.length - self.OVERLAP) / 2.0)
            return Pose(centre, right, direction), joint + direction * limb.length

        out: list[tuple[Part, Pose, int]] = []
        lt = self.limbs
        for side, phase_sign in (("l", 1.0), ("r", -1.0)):
            near = (side == "l") == (sgn > 0)  # walking right, the left side faces the head
            depth = 0.07 if near else -0.07
            layer = 10 if near else 0
            lat = 0.03 if near else -0.03
            sw = math.sin(ph) * phase_sign
            thigh_a = self.leg_swing * sw
            knee_flex = math.radians(5.0 + 35.0 * max(0.0, math.sin(ph * phase_sign + 1.9)))
            arm_a = -self.arm_swing * sw
            elbow = math.radians(18.0 + 12.0 * max(0.0, -sw))
            hip = at(0.92, lat, depth)
            pose, knee = limb_pose(hip, thigh_a, lt["thigh"])
            out.append((self._by_name[f"thigh_{side}"], pose, layer + 0))
            pose, _ = limb_pose(knee, thigh_a - knee_flex, lt["shin"])
            out.append((self._by_name[f"shin_{side}"], pose, layer + 1))
            shoulder = at(1.43, lat, depth * 1.2)
            pose, elb = limb_pose(shoulder, arm_a, lt["upper_arm"])
            out.append((self._by_name[f"upper_arm_{side}"], pose, layer + 2))
            pose, _ = limb_pose(elb, arm_a + elbow, lt["lower_arm"])
            out.append((self._by_name[f"lower_arm_{side}"], pose, layer + 3))
        out.append((self._by_name["torso"], Pose(at(1.17, 0.0, 0.0), r, _DOWN), 5))
        head_r = r * sgn  # the face looks where the person walks (texture mirrored)
        out.append((self._by_name["head"], Pose(at(1.62, 0.02 * sgn, 0.02), head_r, _DOWN), 6))
        return out


@dataclass(eq=False)
class Scene:
    """A scenario: the background wall and the moving objects.

    Attributes
    ----------
    name : str
        Scenario letter.
    description : str
        One line.
    background : Part
        The wall (label 0), fronto-parallel at ``background_pose``.
    objects : list of SceneObject
        The moving objects.
    """

    name: str
    description: str
    background: Part
    background_pose: Pose
    objects: list[SceneObject] = field(default_factory=list)

    @property
    def parts(self) -> list[Part]:
        """Every moving part (background excluded)."""
        return [p for o in self.objects for p in o.parts]

    def place(self, t: float) -> list[tuple[np.ndarray, list[tuple[Part, Pose, int]]]]:
        """``(anchor, placed parts)`` of every object at world time ``t``."""
        return [(o.anchor(t), o.place(t)) for o in self.objects]


BACKGROUND_SIZE = (50.0, 24.0)
BACKGROUND_DEPTH = 6.0


def own_copy(scene: Scene) -> Scene:
    """A copy of a (cached, :func:`make_scenario`) scene that one simulator may change: its
    object list and each object's parts are its own, the textures shared (read only). Tests
    that emptied a simulator's objects, or gave scenario A a flat target, changed the cached
    scene for every simulator built after them in the same process."""
    objects = []
    for o in scene.objects:
        mine = copy.copy(o)
        mine.parts = list(o.parts)
        if isinstance(o, Walker):
            mine._by_name = dict(o._by_name)
        objects.append(mine)
    return dataclasses.replace(scene, objects=objects)


@functools.lru_cache(maxsize=6)
def make_scenario(
    name: str, seed: int = 1, texel_scale: float = 1.0, textures: str = "photo"
) -> Scene:
    """Build scenario ``name`` ("A" to "E"), textures seeded by ``seed``.

    Parameters
    ----------
    name : str
        Scenario letter (case-insensitive).
    seed : int
        Seed of every texture.
    texel_scale : float
        Texture resolution relative to one texel per pixel at 160 x 120 (use f_u / 221.8).
    textures : {"photo", "procedural"}
        The background wall and the rigid targets textured from real photographs
        (:func:`tracker.sim.textures.photo_background`; procedural where one is missing), or
        the procedural textures throughout.

    Returns
    -------
    Scene
        Cached: the same arguments return the same object (treat it as read-only).
    """
    key = name.upper()
    if key not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose one of {sorted(SCENARIOS)}")
    rng = np.random.default_rng([seed, ord(key)])
    bg_rng = np.random.default_rng([seed, 0])
    ppm_bg = 37.0 * texel_scale
    ppm = 110.0 * texel_scale
    if textures not in ("photo", "procedural"):
        raise ValueError(f"textures must be 'photo' or 'procedural'; got {textures!r}")
    photo = textures == "photo"
    bw, bh = BACKGROUND_SIZE
    wall = tx.photo_background(bw, bh, ppm_bg) if photo else None
    if wall is None:
        wall = tx.background_texture(bg_rng, bw, bh, ppm_bg)
    background = Part(0, "background", "background", (bw, bh), wall)

    def printed(size_m: float) -> np.ndarray:
        tex = tx.photo_target(rng, size_m, size_m, ppm) if photo else None
        return tex if tex is not None else tx.target_texture(rng, size_m, size_m, ppm)

    bg_pose = Pose(np.array([0.0, 0.0, BACKGROUND_DEPTH]), _RIGHT, _DOWN)
    objects: list[SceneObject] = []
    if key == "A":
        path = SinePath(
            (0.0, 0.05, 2.5),
            (1.2, 0.08, 0.05),
            (12.0, 17.0, 23.0),
            (math.asin(0.4 / 1.2), 0.0, 0.0),
        )
        objects.append(RigidTarget("target1", 1, 0.28, path, printed(0.28)))
    elif key == "B":
        p1 = SinePath((0.0, -0.05, 2.0), (1.0, 0.06, 0.0), (14.0, 19.0, 1.0), (0.3, 0.0, 0.0))
        p2 = SinePath(
            (0.0, 0.12, 3.0), (1.3, 0.05, 0.0), (26.0, 23.0, 1.0), (math.pi + 0.5, 1.0, 0.0)
        )
        objects.append(RigidTarget("target1", 1, 0.26, p1, printed(0.26)))
        objects.append(RigidTarget("target2", 2, 0.30, p2, printed(0.30)))
    elif key == "E":
        pass  # nothing moves: the head sweeps by itself (tracker.sim.Simulator)
    else:
        objects.append(Walker("person", 1, rng, ppm))
        if key == "D":
            p = SinePath(
                (0.0, -0.35, 1.8),
                (0.7, 0.1, 0.0),
                (10.0, 13.0, 1.0),
                (-math.asin(0.35 / 0.7), 0.0, 0.0),
            )
            objects.append(RigidTarget("small", 11, 0.15, p, printed(0.15)))
    return Scene(key, SCENARIOS[key], background, bg_pose, objects)
