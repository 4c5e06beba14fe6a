"""A recorded result dict back to a :class:`tracker.FrameResult`: the inverse of
``FrameResult.to_dict(moving=True)`` (every field as it was recorded)."""

from __future__ import annotations

from typing import Any

import numpy as np

from tracker import FrameResult, HeadCommand, HeadState, Target
from tracker.types import Uncertainty

__all__ = ["result_from_dict"]


def _tuple(v: Any) -> tuple | None:
    return None if v is None else tuple(v)


def _target_from_dict(d: dict[str, Any]) -> Target:
    u = d.get("uncertainty")
    return Target(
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
        uncertainty=None
        if u is None
        else Uncertainty(u["lam1"], u["lam2"], tuple(u["u"]), tuple(u["v"])),
        pattern_velocity=_tuple(d.get("pattern_velocity")),
    )


def result_from_dict(d: dict[str, Any]) -> FrameResult:
    """The :class:`FrameResult` of a recorded dict (inverse of ``to_dict(moving=True)``)."""
    c = d["command"]
    counts = c.get("counts", {})
    h = d["head"]
    xy = np.asarray(d.get("moving_xy", []), dtype=float).reshape(-1, 2)
    return FrameResult(
        frame=d["frame"],
        t=d["t"],
        processed=d["processed"],
        motion=d["motion"],
        targets=tuple(_target_from_dict(t) for t in d["targets"]),
        selected_id=d["selected_id"],
        tracked_id=d["tracked_id"],
        command=HeadCommand(
            kind=c["kind"],
            tilt=c["tilt"],
            verg_dom=c["verg_dom"],
            verg_nondom=c["verg_nondom"],
            counts=(
                counts.get("tilt", 0),
                counts.get("verg_dom", 0),
                counts.get("verg_nondom", 0),
            ),
        ),
        reorientation=d["reorientation"],
        held=d["held"],
        head=HeadState(**h),
        filtered_centroid=_tuple(d["filtered_centroid"]),
        fixation_error=_tuple(d["fixation_error"]),
        image_size=tuple(d["image_size"]),
        stage_ms=dict(d.get("stage_ms", {})),
        moving_xy=xy,
        moving_weight=np.asarray(d.get("moving_weight", []), dtype=np.int32),
        moving_target=np.asarray(d.get("moving_target", []), dtype=np.int32),
    )
