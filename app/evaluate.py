"""Evaluation on real footage: an independent truth for a virtual head over a static camera.

Two measurements, both headless (``otelo run --source virtual:...``):

**Foreground truth** (:class:`ForegroundTruth`). For a virtual head over footage from a
*static* camera (OpenCV's ``vtest.avi``, say) the moving objects of every world frame are
found without the tracker: OpenCV's MOG2 background subtractor
(``cv2.createBackgroundSubtractorMOG2``) learns the background over the frames used (a first
pass), then a second pass with learning off gives each frame's foreground (no shadow
detection: on grey frames it labels dark clothes on a light ground as shadow), the mask is
opened and closed, and every connected component of at least ``min_area`` world pixels is an
object: its bounding box grown by ``margin``, and its mask dilated by ``margin``. A point is
*on an object* when it lies in a box and in the dilated mask (so the gap between two people
whose masks touch is not). The tracker never sees these masks. :class:`TruthScore` then
scores every processed frame:

- ``tracked_frames``: frames with a tracked target in saccade or smooth pursuit, as the
  paper's ``N_t`` counts them (:mod:`tracker.metric`; frames with a target selected in
  static search had counted here too, so the truth's count exceeded the table's);
- ``centroid_on_object``: of those, the share whose tracked target's centroid (mapped into
  the world at the frame's true head angles) lies on an object;
- ``fixation_on_object``: of those, the share whose image centre (the fixation point) lies on
  an object;
- ``reorientations_per_min``: attentional reorientations per minute of footage;
- ``false_target_frames``: share of processed frames with a target whose centroid lies on no
  object;
- ``tracked_share_in_view``: share of the processed frames with at least one object in the
  dominant view in which a target is tracked.

**Sweep over a still image** (:class:`SweepSource`): the head follows a fixed pursuit
pattern (a circle of ``SWEEP_RADIUS_DEG`` at constant angular speed) over a still photograph
and ignores the tracker's commands; nothing in the world moves, so every target is false and
the figure is the share of processed frames with any target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from tracker.metric import PURSUIT
from tracker.sim.sweep import SWEEP_RADIUS_DEG, sweep_velocity
from tracker.types import FrameResult, HeadCommand

__all__ = [
    "SWEEP_RADIUS_DEG",
    "ForegroundTruth",
    "TruthScore",
    "SweepSource",
    "SweepScore",
    "sweep_velocity",
]

Box = tuple[float, float, float, float]  # x0, y0, x1, y1 (world pixels, inclusive)


@dataclass(frozen=True)
class ForegroundTruth:
    """Moving objects of each world frame, from background subtraction (module docstring).

    Attributes
    ----------
    boxes : list of list of Box
        Per world frame index, the objects' boxes ``(x0, y0, x1, y1)`` in world pixels.
    masks_area : list of int
        Foreground pixels per frame (after cleaning), for reports.
    near : list of (H, W) bool arrays
        Per frame, the pixels within ``margin`` of the foreground: a point is on an object
        when it lies in an object's box *and* here, so that the gap between two people whose
        masks touch (one box) does not count.
    """

    boxes: list[list[Box]]
    masks_area: list[int] = field(default_factory=list)
    near: list[np.ndarray] = field(default_factory=list, repr=False)

    @classmethod
    def from_frames(
        cls,
        frames: list[np.ndarray],
        *,
        min_area: int = 40,
        margin: float = 4.0,
        var_threshold: float = 16.0,
    ) -> ForegroundTruth:
        """Run MOG2 twice over ``frames`` (grey world frames) and box the foreground.

        Parameters
        ----------
        frames : list of (H, W) uint8 arrays
            The world frames, at the tracker's focal length.
        min_area : int
            Smallest object (world pixels of foreground).
        margin : float
            Pixels added on every side of an object's box.
        var_threshold : float
            MOG2's squared Mahalanobis distance threshold.
        """
        if not frames:
            raise ValueError("frames: at least one world frame is needed")
        mog = cv2.createBackgroundSubtractorMOG2(
            history=len(frames), varThreshold=var_threshold, detectShadows=False
        )
        for f in frames:
            mog.apply(f)
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
        close = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
        boxes: list[list[Box]] = []
        areas: list[int] = []
        nears: list[np.ndarray] = []
        grow = cv2.getStructuringElement(
            cv2.MORPH_ELLIPSE, (2 * int(margin) + 1, 2 * int(margin) + 1)
        )
        for f in frames:
            fg = mog.apply(f, learningRate=0.0)
            fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, kernel)
            fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, close)
            n, _, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
            frame_boxes = []
            for i in range(1, n):
                x, y, w, h, area = (int(v) for v in stats[i])
                if area >= min_area:
                    frame_boxes.append(
                        (x - margin, y - margin, x + w - 1 + margin, y + h - 1 + margin)
                    )
            boxes.append(frame_boxes)
            areas.append(int(np.count_nonzero(fg)))
            nears.append(cv2.dilate(fg, grow) > 0)
        return cls(boxes, areas, nears)

    def objects_at(self, index: int) -> list[Box]:
        """Boxes of world frame ``index`` (the last frame's beyond the end)."""
        return self.boxes[min(index, len(self.boxes) - 1)]

    def on_object(self, index: int, p: tuple[float, float]) -> bool:
        """Whether world point ``p`` lies on an object of frame ``index`` (box and mask)."""
        k = min(index, len(self.boxes) - 1)
        if not _inside(p, self.boxes[k]):
            return False
        if not self.near:
            return True
        near = self.near[k]
        ix, iy = int(round(p[0])), int(round(p[1]))
        return 0 <= iy < near.shape[0] and 0 <= ix < near.shape[1] and bool(near[iy, ix])


def _inside(p: tuple[float, float], boxes: list[Box]) -> bool:
    x, y = p
    return any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in boxes)


def _box_in_view(box: Box, corners: np.ndarray) -> bool:
    """Whether a world box meets the view's footprint (its axis-aligned world bounds)."""
    x0, y0, x1, y1 = box
    return not (
        x1 < corners[:, 0].min()
        or x0 > corners[:, 0].max()
        or y1 < corners[:, 1].min()
        or y0 > corners[:, 1].max()
    )


@dataclass
class TruthScore:
    """Scores a closed-loop run of a virtual head against a :class:`ForegroundTruth`.

    Call :meth:`update` with each frame (a :class:`~app.sources.virtual.VirtualFrame`) and its
    result; :meth:`report` gives the figures of the module docstring.
    """

    truth: ForegroundTruth
    source: Any  # VirtualHeadSource: image_to_world, fps
    processed: int = 0
    tracked: int = 0
    centroid_on: int = 0
    fixation_on: int = 0
    false_frames: int = 0
    in_view: int = 0
    tracked_in_view: int = 0
    reorientations: int = 0
    frames: int = 0

    def update(self, frame: Any, res: FrameResult) -> None:
        """Score one frame (dropped frames count for time only)."""
        self.frames += 1
        self.reorientations += int(res.reorientation)
        if not res.processed:
            return
        self.processed += 1
        boxes = self.truth.objects_at(frame.world_index)
        w, h = res.image_size
        to_world = self.source.image_to_world
        corners = np.array(
            [
                to_world(x, y, frame.angles)
                for x, y in ((0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1))
            ]
        )
        visible = any(_box_in_view(b, corners) for b in boxes)
        self.in_view += int(visible)
        on = self.truth.on_object
        k = frame.world_index
        if any(not on(k, to_world(*tg.centroid, frame.angles)) for tg in res.targets):
            self.false_frames += 1
        if res.tracked_id is None or res.motion not in PURSUIT:
            return
        self.tracked += 1
        self.tracked_in_view += int(visible)
        tracked = next((tg for tg in res.targets if tg.id == res.tracked_id), None)
        if tracked is not None and on(k, to_world(*tracked.centroid, frame.angles)):
            self.centroid_on += 1
        centre = ((w - 1) / 2.0, (h - 1) / 2.0)
        if on(k, to_world(*centre, frame.angles)):
            self.fixation_on += 1

    def report(self) -> dict[str, Any]:
        """``{tracked_frames, centroid_on_object, fixation_on_object, ...}`` (shares 0-1)."""
        minutes = self.frames / float(self.source.fps) / 60.0

        def share(n: int, d: int) -> float | None:
            return None if d == 0 else n / d

        return {
            "frames": self.frames,
            "processed_frames": self.processed,
            "tracked_frames": self.tracked,
            "centroid_on_object": share(self.centroid_on, self.tracked),
            "fixation_on_object": share(self.fixation_on, self.tracked),
            "reorientations": self.reorientations,
            "reorientations_per_min": self.reorientations / minutes if minutes > 0 else None,
            "false_target_frames": share(self.false_frames, self.processed),
            "frames_with_objects_in_view": self.in_view,
            "tracked_share_in_view": share(self.tracked_in_view, self.in_view),
        }


class SweepSource:
    """A virtual head that sweeps by itself: the tracker's commands are not obeyed.

    Parameters
    ----------
    source : VirtualHeadSource
        Over a still image (nothing in the world moves).
    speed_deg : float
        Angular speed of the pursuit pattern (deg/s, > 0).
    """

    def __init__(self, source: Any, speed_deg: float) -> None:
        if not (math.isfinite(speed_deg) and 0.0 < speed_deg <= 100.0):
            raise ValueError(f"sweep: speed must be in (0, 100] deg/s; got {speed_deg!r}")
        self.inner = source
        self.speed_deg = float(speed_deg)
        self.fps = source.fps

    @property
    def n_frames(self) -> int | None:
        return self.inner.n_frames

    def grab(self) -> Any:
        frame = self.inner.grab()
        self.inner.command(sweep_velocity(frame.t, self.speed_deg))
        return frame

    def command(self, cmd: HeadCommand) -> None:
        """Ignored: the sweep moves the head."""

    def reset(self) -> None:
        self.inner.reset()

    def close(self) -> None:
        self.inner.close()


@dataclass
class SweepScore:
    """Share of processed frames with any target during a sweep (all of them are false)."""

    processed: int = 0
    with_target: int = 0
    targets: int = 0

    def update(self, frame: Any, res: FrameResult) -> None:
        if not res.processed:
            return
        self.processed += 1
        self.with_target += int(len(res.targets) > 0)
        self.targets += len(res.targets)

    def report(self) -> dict[str, Any]:
        n = self.processed
        return {
            "processed_frames": n,
            "false_target_frames": None if n == 0 else self.with_target / n,
            "false_targets_per_frame": None if n == 0 else self.targets / n,
        }
