"""Value types exchanged between the tracker, heads, and user interfaces.

All are immutable dataclasses with a ``to_dict`` giving JSON-ready plain values, so that a
console, an HTTP API or a recorder can use them without knowing any algorithm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

__all__ = [
    "Match",
    "HeadState",
    "HeadCommand",
    "Target",
    "Uncertainty",
    "FrameResult",
    "AXES",
    "MOTIONS",
    "STAGES",
]

AXES = ("tilt", "verg_dom", "verg_nondom")
"""The head's three axes, the order of every per-axis triple (:class:`HeadState`,
:class:`HeadCommand`, the simulator's and the hardware heads' limits)."""

MOTIONS = ("static_search", "ballistic", "saccade", "smooth_pursuit")
"""The motions in force (section 2.6); one of them is part of every frame's result."""

STAGES = ("static_search", "segmentation", "velocity", "registration", "attention", "fixation")
"""Stages timed per frame, the rows of the paper's Table 1."""

Motion = Literal["static_search", "ballistic", "saccade", "smooth_pursuit"]
CommandKind = Literal["hold", "position", "velocity", "stop"]


@dataclass(frozen=True, slots=True)
class HeadState:
    """Head axes as read from the encoders at frame time.

    Angles in radians, velocities in rad/s. ``ballistic`` is true while a ballistic (position)
    motion is still under way: the tracker drops such frames (section 2.6).
    """

    tilt: float = 0.0
    verg_dom: float = 0.0
    verg_nondom: float = 0.0
    tilt_vel: float = 0.0
    verg_dom_vel: float = 0.0
    verg_nondom_vel: float = 0.0
    ballistic: bool = False

    def counts(self, counts_per_deg_tilt: float, counts_per_deg_verg: float) -> dict[str, int]:
        """Encoder counts of the three angles (eq. 12 scale)."""
        return {
            "tilt": round(math.degrees(self.tilt) * counts_per_deg_tilt),
            "verg_dom": round(math.degrees(self.verg_dom) * counts_per_deg_verg),
            "verg_nondom": round(math.degrees(self.verg_nondom) * counts_per_deg_verg),
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "tilt": self.tilt,
            "verg_dom": self.verg_dom,
            "verg_nondom": self.verg_nondom,
            "tilt_vel": self.tilt_vel,
            "verg_dom_vel": self.verg_dom_vel,
            "verg_nondom_vel": self.verg_nondom_vel,
            "ballistic": self.ballistic,
        }


@dataclass(frozen=True, slots=True)
class HeadCommand:
    """The head command of one frame (section 2.6).

    kind ``hold``: keep the present motion; ``stop``: halt every axis; ``position``: a ballistic
    move by the increments ``tilt``, ``verg_dom``, ``verg_nondom`` (radians, from the current
    angles, eq. 12); ``velocity``: the new angular velocity of each axis (rad/s, eq. 13
    applied). ``counts`` gives the same three numbers in encoder counts (position) or counts/s
    (velocity).
    """

    kind: CommandKind = "hold"
    tilt: float = 0.0
    verg_dom: float = 0.0
    verg_nondom: float = 0.0
    counts: tuple[int, int, int] = (0, 0, 0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "tilt": self.tilt,
            "verg_dom": self.verg_dom,
            "verg_nondom": self.verg_nondom,
            "counts": {
                "tilt": self.counts[0],
                "verg_dom": self.counts[1],
                "verg_nondom": self.counts[2],
            },
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> HeadCommand:
        """The inverse of :meth:`to_dict`."""
        counts = d.get("counts", {})
        return cls(
            kind=d["kind"],
            tilt=d["tilt"],
            verg_dom=d["verg_dom"],
            verg_nondom=d["verg_nondom"],
            counts=(
                counts.get("tilt", 0),
                counts.get("verg_dom", 0),
                counts.get("verg_nondom", 0),
            ),
        )


@dataclass(frozen=True, slots=True)
class Uncertainty:
    """Eigen-analysis of the SSD/SSP surface Hessian at its minimum (eq. 16, section 4).

    ``lam1 >= lam2``; ``u`` (unit, direction of largest curvature = least uncertainty) goes with
    ``lam1``, ``v`` (most uncertainty) with ``lam2``.
    """

    lam1: float
    lam2: float
    u: tuple[float, float]
    v: tuple[float, float]

    def to_dict(self) -> dict[str, Any]:
        return {"lam1": self.lam1, "lam2": self.lam2, "u": list(self.u), "v": list(self.v)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Uncertainty:
        """The inverse of :meth:`to_dict`."""
        return cls(d["lam1"], d["lam2"], tuple(d["u"]), tuple(d["v"]))


@dataclass(frozen=True, slots=True)
class Target:
    """One target of the current frame with its attentional features (sections 2.2-2.5).

    Coordinates are full-resolution pixels of the dominant image, ``(x, y)``.
    ``terms`` holds each weighted term of eq. 11 by name (see
    :data:`tracker.attention.TERMS`), ``raw`` the unweighted features; ``interest`` is their
    sum I(i).
    """

    id: int
    centroid: tuple[float, float]
    npix: int
    density: float
    bbox: tuple[int, int, int, int]  # x0, y0, x1, y1 inclusive
    velocity: tuple[float, float]  # px/s, head rotation removed
    disparity: float | None  # d* (px), None when void
    disparity_v: float | None  # e* (px)
    occurrences: int
    timer: float
    terms: dict[str, float]
    raw: dict[str, float | None]  # disparity None when void
    interest: float
    new: bool
    ssd: float | None = None  # SSD/SSP of the accepted correspondence (eq. 5)
    uncertainty: Uncertainty | None = None
    pattern_velocity: tuple[float, float] | None = None  # px/s of the grey pattern (SSD min)
    # curvature of the level-0 correlation peak along the epipolar line (section 4; per px^2)
    disparity_curvature: float | None = None

    @property
    def speed(self) -> float:
        return math.hypot(*self.velocity)

    @property
    def registered(self) -> tuple[float, float] | None:
        """Position of the target on the non-dominant image, or None when void."""
        if self.disparity is None or self.disparity_v is None:
            return None
        return (self.centroid[0] + self.disparity, self.centroid[1] + self.disparity_v)

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "centroid": list(self.centroid),
            "npix": self.npix,
            "density": self.density,
            "bbox": list(self.bbox),
            "velocity": list(self.velocity),
            "speed": self.speed,
            "disparity": self.disparity,
            "disparity_v": self.disparity_v,
            "registered": None if self.registered is None else list(self.registered),
            "occurrences": self.occurrences,
            "timer": self.timer,
            "terms": dict(self.terms),
            "raw": dict(self.raw),
            "interest": self.interest,
            "new": self.new,
            "ssd": self.ssd,
            "uncertainty": None if self.uncertainty is None else self.uncertainty.to_dict(),
            "pattern_velocity": None
            if self.pattern_velocity is None
            else list(self.pattern_velocity),
            "disparity_curvature": self.disparity_curvature,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Target:
        """The inverse of :meth:`to_dict`."""
        u = d.get("uncertainty")
        return cls(
            id=d["id"],
            centroid=tuple(d["centroid"]),
            npix=d["npix"],
            density=d["density"],
            bbox=tuple(d["bbox"]),
            velocity=tuple(d["velocity"]),
            disparity=d["disparity"],
            disparity_v=d["disparity_v"],
            occurrences=d["occurrences"],
            timer=d["timer"],
            terms=dict(d["terms"]),
            raw=dict(d["raw"]),
            interest=d["interest"],
            new=d["new"],
            ssd=d.get("ssd"),
            uncertainty=None if u is None else Uncertainty.from_dict(u),
            pattern_velocity=_tuple(d.get("pattern_velocity")),
            disparity_curvature=d.get("disparity_curvature"),
        )


@dataclass(frozen=True)
class FrameResult:
    """Everything the tracker computed for one stereo pair.

    ``processed`` is false for a frame dropped during a ballistic motion or kept only as the
    reference image after one. ``moving_xy`` (N x 2 float, full-resolution coordinates of the
    moving pixels and periphery-cell centres), ``moving_weight`` (1 or the cell's pixel count)
    and ``moving_target`` (index into ``targets``, -1 for none) let a viewer draw the moving
    pixels and a simulator find which object produced a target. ``stage_ms`` is the only
    field that depends on the machine (timings); everything else is a pure function of inputs.
    ``attended_id`` is the top-down request standing after this frame (:meth:`Tracker.attend
    <tracker.Tracker.attend>`), ``attended_lost_s`` how long its target has not been seen
    (None while it is present), ``released_id`` a request released at this frame because its
    target was lost longer than ``memory_s``.
    """

    frame: int
    t: float
    processed: bool
    motion: Motion
    targets: tuple[Target, ...]
    selected_id: int | None
    tracked_id: int | None
    command: HeadCommand
    reorientation: bool
    held: bool
    head: HeadState
    filtered_centroid: tuple[float, float] | None
    fixation_error: tuple[float, float] | None
    image_size: tuple[int, int]
    stage_ms: dict[str, float] = field(default_factory=dict)
    moving_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    moving_weight: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32), repr=False)
    moving_target: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32), repr=False)
    attended_id: int | None = None
    attended_lost_s: float | None = None
    released_id: int | None = None

    def target(self, target_id: int | None) -> Target | None:
        """The target with this id in this frame, or None."""
        if target_id is None:
            return None
        for tg in self.targets:
            if tg.id == target_id:
                return tg
        return None

    @property
    def tracked(self) -> Target | None:
        return self.target(self.tracked_id)

    @property
    def selected(self) -> Target | None:
        return self.target(self.selected_id)

    def to_dict(self, *, moving: bool = False) -> dict[str, Any]:
        """JSON-ready dict; ``moving=True`` adds the moving elements (larger)."""
        d: dict[str, Any] = {
            "frame": self.frame,
            "t": self.t,
            "processed": self.processed,
            "motion": self.motion,
            "targets": [tg.to_dict() for tg in self.targets],
            "selected_id": self.selected_id,
            "tracked_id": self.tracked_id,
            "command": self.command.to_dict(),
            "reorientation": self.reorientation,
            "held": self.held,
            "head": self.head.to_dict(),
            "filtered_centroid": None
            if self.filtered_centroid is None
            else list(self.filtered_centroid),
            "fixation_error": None if self.fixation_error is None else list(self.fixation_error),
            "image_size": list(self.image_size),
            "stage_ms": dict(self.stage_ms),
            "attended_id": self.attended_id,
            "attended_lost_s": self.attended_lost_s,
            "released_id": self.released_id,
        }
        if moving:
            d["moving_xy"] = self.moving_xy.tolist()
            d["moving_weight"] = self.moving_weight.tolist()
            d["moving_target"] = self.moving_target.tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FrameResult:
        """The inverse of ``to_dict(moving=True)`` (a recorded result, every field as it was
        recorded; without the moving elements they are empty)."""
        xy = np.asarray(d.get("moving_xy", []), dtype=float).reshape(-1, 2)
        return cls(
            frame=d["frame"],
            t=d["t"],
            processed=d["processed"],
            motion=d["motion"],
            targets=tuple(Target.from_dict(t) for t in d["targets"]),
            selected_id=d["selected_id"],
            tracked_id=d["tracked_id"],
            command=HeadCommand.from_dict(d["command"]),
            reorientation=d["reorientation"],
            held=d["held"],
            head=HeadState(**d["head"]),
            filtered_centroid=_tuple(d["filtered_centroid"]),
            fixation_error=_tuple(d["fixation_error"]),
            image_size=tuple(d["image_size"]),
            stage_ms=dict(d.get("stage_ms", {})),
            moving_xy=xy,
            moving_weight=np.asarray(d.get("moving_weight", []), dtype=np.int32),
            moving_target=np.asarray(d.get("moving_target", []), dtype=np.int32),
            attended_id=d.get("attended_id"),
            attended_lost_s=d.get("attended_lost_s"),
            released_id=d.get("released_id"),
        )


def _tuple(v: Any) -> tuple | None:
    return None if v is None else tuple(v)


@dataclass(frozen=True, slots=True)
class Match:
    """A registered point: its disparity and how sure the matcher is of it
    (:mod:`tracker.registration`, :mod:`tracker.census`, :mod:`tracker.semiglobal`).

    Attributes
    ----------
    d, e : float
        Disparity ``x_nondom - x_dom`` and its vertical component (px).
    peak : float
        Similarity at the accepted integer peak: the pyramid's level-0 normalised correlation
        (eqs. 6-9), -1 to 1; the census matcher's ``1 - cost / 48``, 0 to 1; the semi-global
        matcher's ``1 - cost / 48`` of the point's own pixel at the voted disparity, which
        need not be its least cost.
    curvature : float
        Curvature of the similarity along the epipolar line at the peak, ``2 s(0) - s(-1) -
        s(+1)`` (per px^2; 0 where the peak lies at either horizontal end of the search): for
        the pyramid the correlation surface's Hessian of section 4 along the direction the
        disparity is read in. A flat peak (a texture with no contrast across the line, a
        repetitive one) has a small curvature and a poorly determined disparity. For the
        semi-global matcher it is taken at the voted disparity, and may be negative.
    """

    d: float
    e: float
    peak: float
    curvature: float

    @property
    def disparity(self) -> tuple[float, float]:
        """``(d, e)``."""
        return (self.d, self.e)
