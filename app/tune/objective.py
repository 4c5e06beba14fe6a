"""What a trial scores on one recording, and the objectives a study maximises.

Every part is reported, whatever the objective (``parts`` of :func:`score_recording`):

``lock_on``
    Closed loop on the simulator: the mean of the *true* lock-on of both cameras (the tracked
    object's true projection in the test window, :mod:`tracker.metric`). Virtual head: the
    share of tracked frames whose fixation point lies on a moving object (:mod:`app.evaluate`).
    Open loop: where the recording kept the simulator's ground truth (a console session on
    the simulator, :mod:`app.recordings.truth`), the true lock-on as in closed loop, the
    candidate's tracked object tested in the recorded head's images; otherwise the paper's
    lock-on P of eq. 15 (N_c / N_t over every tracked target), mean of both cameras. None
    counts as 0 (nothing tracked).
``paper_lock_on``
    Open loop only: the paper's P, with or without truth (both cameras' mean).
``tracked_share``
    Share of processed frames with a tracked target.
``spurious_per_min``
    Where there is truth (the simulator, closed loop or recorded): reorientations to no
    object or to the object already tracked, per minute.
``reorientations_per_min``
    Every attentional reorientation, per minute.
``identity_switches_per_min``
    Where there is truth: times a tracked id moved to another true object, per minute.
``ids_per_object_per_min``
    Where there is truth: distinct target ids per true object, per minute (target identity).
``agreement``
    Open loop where the operator attended to targets: over the ``AGREEMENT_S`` seconds after
    each recorded attend action, the share of frames in which the candidate tracks a target
    within half a test window of the one the live run tracked (the operator's choice). None
    without attend actions.

The default objective, ``composite`` (higher is better), with the weights of
:data:`COMPOSITE_WEIGHTS`::

    score = 1.0 lock_on + 0.25 tracked_share - 0.02 spurious_per_min       (truth)
    score = 1.0 lock_on + 0.25 tracked_share - 0.01 reorientations_per_min (no truth)
            + 0.5 agreement                                  (where attend actions exist)

Lock-on alone rewards a set that tracks one easy object for a moment and then never again:
the tracked share keeps the head at work. A spurious reorientation per minute costs 0.02,
so ten of them cost as much as eight points of lock-on. Without truth, a reorientation is not
known to be spurious: it costs half as much. Other objectives: ``lock_on``, ``spurious``
(minus spurious reorientations per minute, reorientations where there is no truth) and
``agreement``. A trial's score is the mean of its recordings' scores.
"""

from __future__ import annotations

from typing import Any

from tracker import FrameResult, RunMetrics
from tracker.metric import TruthLike

__all__ = [
    "AGREEMENT_S",
    "COMPOSITE_WEIGHTS",
    "OBJECTIVES",
    "objective_value",
    "parts_from_report",
    "OpenScore",
]

AGREEMENT_S = 2.0
"""Seconds after an attend action over which the agreement is counted."""

COMPOSITE_WEIGHTS: dict[str, float] = {
    "lock_on": 1.0,
    "tracked_share": 0.25,
    "spurious_per_min": -0.02,
    "reorientations_per_min": -0.01,  # only where spurious_per_min is unknown
    "agreement": 0.5,  # only where the operator attended
}
"""Weights of the ``composite`` objective (module docstring)."""

OBJECTIVES = ("composite", "lock_on", "spurious", "agreement")
"""Names a study may maximise."""


def _mean(a: float | None, b: float | None) -> float:
    return ((a or 0.0) + (b or 0.0)) / 2.0


def _per_min(n: float, frames: int, fps: float) -> float:
    minutes = frames / fps / 60.0
    return n / minutes if minutes > 0 else 0.0


def parts_from_report(report: dict[str, Any], mode: str) -> dict[str, Any]:
    """The parts of a closed-loop run from its headless report (``sim`` or ``virtual``)."""
    frames, fps = int(report["frames"]), float(report["fps"])
    processed = max(int(report["processed_frames"]), 1)
    truth = report.get("truth") or {}
    reorient = _per_min(report["reorientations"], frames, fps)
    if mode == "sim":
        return {
            "lock_on": _mean(truth.get("lock_on_dominant"), truth.get("lock_on_nondominant")),
            "lock_on_dominant": truth.get("lock_on_dominant"),
            "lock_on_nondominant": truth.get("lock_on_nondominant"),
            "tracked_share": truth.get("tracked_frames", 0) / processed,
            "spurious_per_min": _per_min(truth.get("spurious_reorientations", 0), frames, fps),
            "reorientations_per_min": reorient,
            "identity_switches_per_min": _per_min(truth.get("identity_switches", 0), frames, fps),
            "ids_per_object_per_min": truth.get("ids_per_object_per_min"),
            "false_target_frames": truth.get("false_target_frames"),
            "agreement": None,
        }
    return {
        "lock_on": truth.get("fixation_on_object") or 0.0,
        "lock_on_dominant": truth.get("fixation_on_object"),
        "lock_on_nondominant": None,
        "tracked_share": truth.get("tracked_frames", 0) / processed,
        "spurious_per_min": None,
        "reorientations_per_min": reorient,
        "identity_switches_per_min": None,
        "ids_per_object_per_min": None,
        "false_target_frames": truth.get("false_target_frames"),
        "agreement": None,
    }


class OpenScore:
    """The parts of an open-loop re-run, frame by frame (:meth:`update`, :meth:`parts`).

    Parameters
    ----------
    fps : float
    test_window : int
        Side of the test window (eq. 15), px.
    attend_frames : list of int
        Tracker frame numbers of the recorded attend actions.
    """

    def __init__(self, fps: float, test_window: int, attend_frames: list[int]) -> None:
        self.fps = fps
        self.metrics = RunMetrics(test_window=test_window)
        self.half = test_window / 2.0
        span = max(1, int(round(AGREEMENT_S * fps)))
        self.windows = [(f, f + span) for f in attend_frames]
        self.agree_frames = 0
        self.agree_total = 0

    def update(
        self, res: FrameResult, recorded: dict[str, Any], truth: TruthLike | None = None
    ) -> None:
        """Add one re-run frame: the candidate's ``res``, the live run's ``recorded`` result
        and the frame's recorded ``truth`` (None where none was kept)."""
        self.metrics.update(res, truth)
        n = int(recorded["frame"])
        if not any(lo <= n < hi for lo, hi in self.windows):
            return
        live = _tracked_centroid(recorded)
        if live is None:
            return
        self.agree_total += 1
        mine = res.tracked
        if mine is not None and _near(mine.centroid, live, self.half):
            self.agree_frames += 1

    def parts(self) -> dict[str, Any]:
        m = self.metrics
        n_t = sum(t.tracked_frames for t in m.targets.values())
        dom = sum(t.in_window_dominant for t in m.targets.values())
        nondom = sum(t.in_window_nondominant for t in m.targets.values())
        p_dom = dom / n_t if n_t else None
        p_nondom = nondom / n_t if n_t else None
        paper = {
            "lock_on": _mean(p_dom, p_nondom),
            "lock_on_dominant": p_dom,
            "lock_on_nondominant": p_nondom,
            "tracked_share": n_t / max(m.processed, 1),
            "spurious_per_min": None,
            "reorientations_per_min": _per_min(m.reorientations, m.frames, self.fps),
            "identity_switches_per_min": None,
            "ids_per_object_per_min": None,
            "false_target_frames": None,
        }
        known = self._truth_parts() if m.has_truth else {}
        return {
            **paper,
            **known,
            "paper_lock_on": paper["lock_on"],
            "agreement": (self.agree_frames / self.agree_total) if self.windows else None,
        }

    def _truth_parts(self) -> dict[str, Any]:
        """The parts the recorded truth gives, as a closed-loop run's report gives them."""
        return parts_from_report(self.metrics.report(source="", fps=self.fps), "sim")


def _near(a: tuple[float, float], b: tuple[float, float], half: float) -> bool:
    """Whether ``a`` lies in the window of half-side ``half`` about ``b``."""
    return abs(a[0] - b[0]) <= half and abs(a[1] - b[1]) <= half


def _tracked_centroid(recorded: dict[str, Any]) -> tuple[float, float] | None:
    tid = recorded.get("tracked_id")
    for t in recorded.get("targets", []):
        if t["id"] == tid:
            return float(t["centroid"][0]), float(t["centroid"][1])
    return None


def objective_value(parts: dict[str, Any], objective: str = "composite") -> float:
    """The value ``objective`` (one of :data:`OBJECTIVES`) gives one recording's parts."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {list(OBJECTIVES)}; got {objective!r}")
    if objective == "lock_on":
        return float(parts["lock_on"])
    if objective == "spurious":
        s = parts["spurious_per_min"]
        return -float(s if s is not None else parts["reorientations_per_min"])
    if objective == "agreement":
        return float(parts["agreement"] or 0.0)
    w = COMPOSITE_WEIGHTS
    score = w["lock_on"] * parts["lock_on"] + w["tracked_share"] * parts["tracked_share"]
    if parts["spurious_per_min"] is not None:
        score += w["spurious_per_min"] * parts["spurious_per_min"]
    else:
        score += w["reorientations_per_min"] * parts["reorientations_per_min"]
    if parts["agreement"] is not None:
        score += w["agreement"] * parts["agreement"]
    return float(score)
