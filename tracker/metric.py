"""The lock-on metric (section 4, eq. 15) and the per-target tables of the experiments.

Decisions beyond SPEC.md section 9:

- A frame counts in N_t when the target is tracked and the head is in saccade or smooth
  pursuit, whether the target is seen in it or held by the dynamic list (then it is not in
  N_c; the truth test uses the object part it last belonged to); the frame that starts the
  ballistic motion (the target's 3rd occurrence) and the frames dropped during it are not
  counted (eq. 15: "does not include the three occurrences
  before which a ballistic motion is engaged").
- N_c (dominant) tests the target's raw centroid, N_c (non-dominant) its registered position;
  a void disparity counts as outside.
- Truth (simulator): a target belongs to the object whose parts produced most of its moving
  pixels (read from the simulator's label image); the true projection tested is the centroid
  of that object's visible silhouette in each image (:func:`object_projection`).
  ``identity_switches`` counts the times a tracked id moves to another object: the object
  of its present frame is not the one it was last tracked on (frames of no object do not
  count); ``clear_identity_switches`` counts the same on the frames where the tracked target
  lies clearly on one object, at least :data:`CLEAR_SHARE` of its moving pixels' weight on
  objects (a segment covering two crossing objects lies on both: its majority flipped
  frame after frame and each flip counted a switch, 4 in the 4 frames 8.80-8.92 s of
  scenario B seed 20 with ``preset identity``; over seeds 1-48 of that run, 2.12 switches a
  run, 1.00 of them clear; CLEAR MOT likewise matches a hypothesis to an object only past an
  overlap threshold); ``ids_per_object`` gives, per true object, the ids whose detections it owned
  most often (an id belongs to one object), and ``ids_per_object_per_min`` their mean per
  minute of the run over the objects seen; ``false_ids`` the ids that never lay on an
  object;
  ``spurious_reorientations`` counts reorientations to a target of no object or of the same
  object as the previously tracked target; ``false_target_frames`` is the share of processed
  frames with a target none of whose moving pixels lies on an object (scenario E: any target).
- A registration is correct when ``|d - d_true| <= 1`` px at the target's centroid.
- ``attention`` follows the latest top-down request (:meth:`tracker.Tracker.attend`): its
  object is the one its target lay on when first seen after the request; ``held_s`` runs
  from the request's first processed frame with truth (the frame after the click) to its
  last; a processed frame of the request is ``lost`` when its target is not seen, else
  ``on`` or ``off`` as the tracked target lies on that object or not (a frame with nothing
  tracked, or before the object is known, counts in none); ``released`` whether the tracker
  let it go (its target lost too long), ``ended`` whether it no longer stands (released by
  the tracker or the operator, or replaced); a request for the same id after it ended is a
  new one.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from .geometry import image_centre
from .types import STAGES, FrameResult

__all__ = [
    "CLEAR_SHARE",
    "PURSUIT",
    "lock_on_rate",
    "in_window",
    "object_projection",
    "TargetStats",
    "RunMetrics",
    "format_table",
    "hidden_note",
    "truth_lines",
    "percent",
    "counted",
    "id_text",
    "table_rows",
    "N_T_FOOTNOTE",
    "TARGET_FIELDS",
]

CLEAR_SHARE = 2.0 / 3.0
"""Share of a target's moving-pixel weight on objects that one object must hold for the
target to lie clearly on it (``clear_identity_switches``, module docstring)."""


def _moved(last_on: dict[int, str], target_id: int, obj: str | None) -> int:
    """1 if ``target_id`` now lies on ``obj`` and was last on another object, else 0;
    ``last_on`` is updated (``obj`` None: no object this frame, nothing changes)."""
    if obj is None:
        return 0
    last = last_on.get(target_id)
    last_on[target_id] = obj
    return int(last is not None and last != obj)


def _part_weights(res: FrameResult, truth: TruthLike) -> list[np.ndarray | None]:
    """Per target of ``res`` (in its order), the weight of its moving pixels on each truth
    part label (``labels_dom``; index 0 the background), None for a target without moving
    pixels: what :meth:`RunMetrics._owners` and :meth:`RunMetrics._clear_object` read."""
    labels = truth.labels_dom
    hh, ww = labels.shape
    xs = np.clip(np.rint(res.moving_xy[:, 0]).astype(int), 0, ww - 1)
    ys = np.clip(np.rint(res.moving_xy[:, 1]).astype(int), 0, hh - 1)
    lab = labels[ys, xs].astype(np.int64)
    out: list[np.ndarray | None] = []
    for idx in range(len(res.targets)):
        sel = res.moving_target == idx
        out.append(np.bincount(lab[sel], weights=res.moving_weight[sel]) if sel.any() else None)
    return out


def lock_on_rate(n_c: int, n_t: int) -> float | None:
    """Lock-on rate ``P = N_c / N_t`` of eq. 15; None when the target was never tracked."""
    if n_t < 0 or n_c < 0 or n_c > n_t:
        raise ValueError(f"need 0 <= N_c <= N_t; got N_c={n_c}, N_t={n_t}")
    return n_c / n_t if n_t else None


def in_window(point: tuple[float, float] | None, width: int, height: int, side: float) -> bool:
    """Whether a point lies in the ``side x side`` window about the image centre."""
    if point is None:
        return False
    cx, cy = image_centre(width, height)
    h = side / 2.0
    return abs(point[0] - cx) <= h and abs(point[1] - cy) <= h


class TruthLike(Protocol):
    """What the metric needs of a simulator's ground truth for one frame."""

    labels_dom: np.ndarray
    parts: dict[int, Any]

    def true_disparity(self, x: float, y: float) -> float | None: ...


def object_projection(
    truth: TruthLike, part: int
) -> tuple[tuple[float, float] | None, tuple[float, float] | None]:
    """True projection, in each image, of the object that a part belongs to.

    The centroid of the object's visible silhouette (all its parts, from the simulator's
    label images); where none of it is visible, the projection of the part's centre. For a
    rigid target this is its centre; for the walking person it is the whole body's, which
    no single limb's centre stands for.
    """
    obj = truth.parts[part].object
    labels = [k for k, p in truth.parts.items() if p.object == obj]
    out = []
    for img, fallback in (
        (truth.labels_dom, truth.parts[part].dom_xy),
        (getattr(truth, "labels_nondom", None), truth.parts[part].nondom_xy),
    ):
        if img is None:
            out.append(fallback)
            continue
        mask = np.isin(img, labels)
        ys, xs = np.nonzero(mask)
        out.append((float(xs.mean()), float(ys.mean())) if xs.size else fallback)
    return out[0], out[1]


PURSUIT = ("saccade", "smooth_pursuit")
"""The motions in which a frame's tracked target counts as tracked (``N_t``, eq. 15; held
frames too): the table's and every truth's count (:mod:`app.evaluate`)."""


@dataclass
class TargetStats:
    """One column of the paper's Tables 3-6."""

    id: int
    detected_frames: int = 0
    registered_pairs: int = 0
    correct_registration_pairs: int | None = None
    tracked_frames: int = 0
    in_window_dominant: int = 0
    in_window_nondominant: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "detected_frames": self.detected_frames,
            "registered_pairs": self.registered_pairs,
            "correct_registration_pairs": self.correct_registration_pairs,
            "tracked_frames": self.tracked_frames,
            "in_window_dominant": self.in_window_dominant,
            "in_window_nondominant": self.in_window_nondominant,
            "lock_on_dominant": lock_on_rate(self.in_window_dominant, self.tracked_frames),
            "lock_on_nondominant": lock_on_rate(self.in_window_nondominant, self.tracked_frames),
        }


TARGET_FIELDS = tuple(TargetStats(id=0).to_dict())
"""Fields of one target in a run report (``targets[...]``), in order."""


@dataclass
class Request:
    """The frames of one top-down request so far (:meth:`RunMetrics.attention`)."""

    id: int
    first_t: float
    last_t: float
    object: str | None = None
    on: int = 0
    off: int = 0
    lost: int = 0
    released: bool = False
    ended: bool = False


@dataclass
class RunMetrics:
    """Accumulates a run's figures frame by frame (the rows of Tables 1-6).

    Call :meth:`update` with every :class:`FrameResult` (and the frame's truth if any).
    """

    test_window: int = 30
    targets: dict[int, TargetStats] = field(default_factory=dict)
    frames: int = 0
    processed: int = 0
    reorientations: int = 0
    first_t: float | None = None
    last_t: float | None = None
    stage_total: dict[str, float] = field(default_factory=lambda: {s: 0.0 for s in STAGES})
    has_truth: bool = False
    truth_tracked: int = 0
    truth_in_dom: int = 0
    truth_in_nondom: int = 0
    identity_switches: int = 0
    clear_identity_switches: int = 0
    spurious: int = 0
    truth_processed: int = 0
    false_target_frames: int = 0
    id_objects: dict[int, Counter[str]] = field(default_factory=dict)
    objects_seen: set[str] = field(default_factory=set)
    _tracked_on: dict[int, str] = field(default_factory=dict)
    _clearly_on: dict[int, str] = field(default_factory=dict)
    _prev_object: str | None = None
    _last_part: int | None = None
    request: Request | None = None

    def update(self, res: FrameResult, truth: TruthLike | None = None) -> None:
        """Add one frame."""
        self.frames += 1
        if self.first_t is None:
            self.first_t = res.t
        self.last_t = res.t
        for k, v in res.stage_ms.items():
            self.stage_total[k] = self.stage_total.get(k, 0.0) + v
        self._end_request(res)
        if not res.processed:
            return
        self.processed += 1
        w, h = res.image_size
        weights = _part_weights(res, truth) if truth is not None else []
        owners = self._owners(res, truth, weights) if truth is not None else {}
        if truth is not None:
            self.has_truth = True
            self.truth_processed += 1
            if any(owners.get(tg.id) is None for tg in res.targets):
                self.false_target_frames += 1
            self._count_objects(res, owners, truth)
            self._follow_request(res, owners, truth)
        for tg in res.targets:
            st = self.targets.get(tg.id)
            if st is None:
                st = self.targets[tg.id] = TargetStats(
                    id=tg.id, correct_registration_pairs=0 if truth is not None else None
                )
            st.detected_frames += 1
            if tg.disparity is not None:
                st.registered_pairs += 1
                if truth is not None:
                    d_true = truth.true_disparity(*tg.centroid)
                    if d_true is not None and abs(tg.disparity - d_true) <= 1.0:
                        st.correct_registration_pairs = (st.correct_registration_pairs or 0) + 1
        if res.reorientation:
            self.reorientations += 1
            if truth is not None:
                obj = self._object_of(owners.get(res.tracked_id), truth)
                if obj is None or obj == self._prev_object:
                    self.spurious += 1
        tracked = res.tracked
        pursuing = res.motion in PURSUIT
        if tracked is None and res.tracked_id is not None and pursuing:
            # tracked but not seen in this frame (held): counts in N_t, never in N_c
            st = self.targets.get(res.tracked_id)
            if st is not None:
                st.tracked_frames += 1
            if truth is not None:
                self.truth_tracked += 1
                part = self._last_part
                if part is not None and part in truth.parts:
                    self._truth_window(truth, part, w, h)
        if tracked is not None and pursuing:
            st = self.targets[tracked.id]
            st.tracked_frames += 1
            if in_window(tracked.centroid, w, h, self.test_window):
                st.in_window_dominant += 1
            if in_window(tracked.registered, w, h, self.test_window):
                st.in_window_nondominant += 1
            if truth is not None:
                part = owners.get(tracked.id)
                self._last_part = part
                self.truth_tracked += 1
                if part is not None:
                    self._truth_window(truth, part, w, h)
        if truth is not None and res.tracked_id is not None and tracked is not None:
            obj = self._object_of(owners.get(tracked.id), truth)
            self._track_identity(tracked.id, obj)
            clear = self._clear_object(res, truth, tracked.id, weights)
            self._track_clear_identity(tracked.id, clear)
            self._prev_object = obj

    def _follow_request(self, res: FrameResult, owners: dict[int, int | None], truth) -> None:  # noqa: ANN001
        """Add a frame to the latest top-down request (module docstring); a new request
        once the last one ended (:meth:`_end_request` ran on this frame already)."""
        if res.attended_id is None:
            return
        req = self.request
        if req is None or req.ended:
            req = self.request = Request(res.attended_id, res.t, res.t)
        req.last_t = res.t
        if req.object is None:
            req.object = self._object_of(owners.get(res.attended_id), truth)
        if res.attended_lost_s is not None:
            req.lost += 1
        elif req.object is not None and res.tracked is not None:
            if self._object_of(owners.get(res.tracked.id), truth) == req.object:
                req.on += 1
            else:
                req.off += 1

    def _end_request(self, res: FrameResult) -> None:
        """The latest request ends when the tracker releases it (``released``) or it no
        longer stands (the operator released it, or asked for another target)."""
        req = self.request
        if req is None or req.ended:
            return
        if res.released_id == req.id:
            req.released = req.ended = True
        elif res.attended_id != req.id:
            req.ended = True

    def attention(self) -> dict[str, Any] | None:
        """The latest top-down request's figures (module docstring), None if none came."""
        req = self.request
        if req is None:
            return None
        seen = req.on + req.off
        return {
            "id": req.id,
            "object": req.object,
            "held_s": float(req.last_t - req.first_t),
            "on_object": req.on / seen if seen else None,
            "on_frames": req.on,
            "off_frames": req.off,
            "lost_frames": req.lost,
            "released": req.released,
            "ended": req.ended,
        }

    def _count_objects(self, res: FrameResult, owners: dict[int, int | None], truth) -> None:  # noqa: ANN001
        """Which object each present target lay on (for ``ids_per_object``)."""
        self.objects_seen.update(str(p.object) for p in truth.parts.values())
        for tg in res.targets:
            seen = self.id_objects.setdefault(tg.id, Counter())
            obj = self._object_of(owners.get(tg.id), truth)
            if obj is not None:
                seen[obj] += 1

    def _track_identity(self, target_id: int, obj: str | None) -> None:
        """An identity switch: the tracked id lies on another object than it was last
        tracked on (a frame on no object neither switches nor resets)."""
        self.identity_switches += _moved(self._tracked_on, target_id, obj)

    def _track_clear_identity(self, target_id: int, obj: str | None) -> None:
        """:meth:`_track_identity` over the frames where the target lies clearly on one
        object (``obj``: :meth:`_clear_object`; None neither switches nor resets)."""
        self.clear_identity_switches += _moved(self._clearly_on, target_id, obj)

    @staticmethod
    def _clear_object(
        res: FrameResult, truth: TruthLike, target_id: int, weights: list[np.ndarray | None]
    ) -> str | None:
        """The object holding at least :data:`CLEAR_SHARE` of target ``target_id``'s moving-pixel
        weight on objects (the weights of an object's parts summed), None if none does;
        ``weights``: :func:`_part_weights` of ``res``."""
        idx = next((i for i, tg in enumerate(res.targets) if tg.id == target_id), None)
        counts = weights[idx] if idx is not None else None
        if counts is None:
            return None
        weight: Counter[str] = Counter()
        for part, c in enumerate(counts):
            if c > 0 and part in truth.parts:  # part 0, the background, is no object
                weight[str(truth.parts[part].object)] += float(c)
        total = sum(weight.values())
        if not total:
            return None
        obj, top = weight.most_common(1)[0]
        return obj if top >= CLEAR_SHARE * total else None

    def identities(self, minutes: float) -> dict[str, Any]:
        """``ids_per_object``, their mean per minute over the objects seen, ``false_ids``."""
        per: dict[str, int] = {o: 0 for o in sorted(self.objects_seen)}
        false_ids = 0
        for seen in self.id_objects.values():
            if not seen:
                false_ids += 1
                continue
            obj = max(sorted(seen), key=lambda o: seen[o])
            per[obj] = per.get(obj, 0) + 1
        mean = sum(per.values()) / len(per) if per else None
        return {
            "ids_per_object": per,
            "ids_per_object_per_min": (mean / minutes) if mean is not None and minutes else None,
            "false_ids": false_ids,
        }

    def _truth_window(self, truth: TruthLike, part: int, w: int, h: int) -> None:
        dom, nondom = object_projection(truth, part)
        if in_window(dom, w, h, self.test_window):
            self.truth_in_dom += 1
        if in_window(nondom, w, h, self.test_window):
            self.truth_in_nondom += 1

    @staticmethod
    def _object_of(part: int | None, truth: TruthLike) -> str | None:
        if part is None:
            return None
        return str(truth.parts[part].object)

    @staticmethod
    def _owners(
        res: FrameResult, truth: TruthLike, weights: list[np.ndarray | None] | None = None
    ) -> dict[int, int | None]:
        """Target id -> truth part label that produced most of its moving pixels
        (``weights``: :func:`_part_weights` of ``res``, computed here if not given)."""
        out: dict[int, int | None] = {}
        if res.moving_xy.shape[0] == 0:
            return out
        if weights is None:
            weights = _part_weights(res, truth)
        for tg, counts in zip(res.targets, weights, strict=True):
            if counts is None:
                out[tg.id] = None
                continue
            counts = counts.copy()
            counts[0] = 0.0  # background is no object
            best = int(np.argmax(counts))
            out[tg.id] = best if counts[best] > 0 and best in truth.parts else None
        return out

    def report(self, *, source: str, fps: float, wall_s: float | None = None) -> dict[str, Any]:
        """The JSON report of a run (see README)."""
        duration = 0.0 if self.first_t is None else float(self.last_t - self.first_t)
        n = max(self.frames, 1)
        stage_ms = {k: self.stage_total.get(k, 0.0) / n for k in STAGES}
        rep: dict[str, Any] = {
            "source": source,
            "fps": fps,
            "frames": self.frames,
            "processed_frames": self.processed,
            "duration_s": duration,
            "pairs_per_s": (self.frames / wall_s) if wall_s else None,
            "reorientations": self.reorientations,
            "stage_ms": stage_ms,
            "targets": [
                st.to_dict()
                for st in sorted(self.targets.values(), key=lambda s: (-s.tracked_frames, s.id))
            ],
        }
        if self.has_truth:
            rep["truth"] = {
                "tracked_frames": self.truth_tracked,
                "lock_on_dominant": lock_on_rate(self.truth_in_dom, self.truth_tracked),
                "lock_on_nondominant": lock_on_rate(self.truth_in_nondom, self.truth_tracked),
                "identity_switches": self.identity_switches,
                "clear_identity_switches": self.clear_identity_switches,
                **self.identities(duration / 60.0),
                "spurious_reorientations": self.spurious,
                "attention": self.attention(),
                "false_target_frames": (
                    self.false_target_frames / self.truth_processed
                    if self.truth_processed
                    else None
                ),
            }
        return rep


N_T_FOOTNOTE = (
    "N_t counts every frame the target was tracked (saccade or smooth pursuit), also the "
    "frames it was held without being detected, so N_t can exceed its detected frames; "
    "held frames never count in N_c. So P (eq. 15) can read lower than the simulator's "
    "truth lock-on, which asks where the true object lay in every tracked frame, held ones "
    "included."
)
"""The footnote of every per-target table: why N_t may exceed the detected frames."""


def table_rows(report: dict[str, Any], top: int = 5) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the paper's per-target table (Tables 3-6), most tracked first.

    Columns are the ``top`` most tracked targets (the first ``top`` targets if none was
    tracked); the registration row counts correct registrations when ground truth was
    available, valid ones otherwise. Empty lists when no target was detected.
    """
    cols = _columns(report, top)
    if not cols:
        return [], []

    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100 * v:.0f}"

    def reg(t: dict[str, Any]) -> str:
        c = t.get("correct_registration_pairs")
        return str(t["registered_pairs"] if c is None else c)

    truth = cols[0].get("correct_registration_pairs") is not None
    head = ["", *[f"Target {t['id']}" for t in cols]]
    rows = [
        ["Target detection (frames)", *[str(t["detected_frames"]) for t in cols]],
        [
            "Correct binocular registration (pairs)"
            if truth
            else "Valid binocular registration (pairs)",
            *[reg(t) for t in cols],
        ],
        ["Selected and tracked, N_t* (frames)", *[str(t["tracked_frames"]) for t in cols]],
        [
            "In test window dom/non-dom, N_c",
            *[f"{t['in_window_dominant']}/{t['in_window_nondominant']}" for t in cols],
        ],
        [
            "Lock-on rate dom/non-dom, P (%)",
            *[f"{pct(t['lock_on_dominant'])}/{pct(t['lock_on_nondominant'])}" for t in cols],
        ],
    ]
    return head, rows


def _columns(report: dict[str, Any], top: int) -> list[dict[str, Any]]:
    """The targets the per-target table shows: the ``top`` most tracked, or the first
    ``top`` if none was tracked."""
    cols = [t for t in report["targets"] if t["tracked_frames"] > 0][:top]
    return cols or report["targets"][:top]


def counted(n: int, noun: str) -> str:
    """``n noun``, the noun plural unless ``n`` is 1 ("1 reorientation", "3 reorientations")."""
    return f"{n} {noun}" + ("" if n == 1 else "s")


def id_text(target_id: int | None) -> str:
    """A target id in a report or the console, ``-`` for none (Python's ``None`` had shown)."""
    return "-" if target_id is None else str(target_id)


def percent(v: float | None) -> str:
    """A share as a percentage with one decimal, ``-`` where there is none."""
    return "-" if v is None else f"{100 * v:.1f}%"


def truth_lines(truth: dict[str, Any]) -> list[str]:
    """Two lines of a report's simulator truth (:meth:`RunMetrics.report`'s ``truth``): truth
    lock-on (eq. 15), identity switches, spurious reorientations, ids per object."""
    per = ", ".join(f"{o}: {n}" for o, n in truth["ids_per_object"].items())
    rate = truth["ids_per_object_per_min"]
    return [
        f"truth: tracked {truth['tracked_frames']} frames, lock-on dominant "
        f"{percent(truth['lock_on_dominant'])}, non-dominant "
        f"{percent(truth['lock_on_nondominant'])}, "
        f"identity switches {truth['identity_switches']} "
        f"({truth['clear_identity_switches']} clearly on one object), spurious reorientations "
        f"{truth['spurious_reorientations']}",
        f"truth: ids per object {per or '-'} (mean {'-' if rate is None else f'{rate:.1f}'}"
        f" per object per minute of the run), ids on no object {truth['false_ids']}",
    ]


def format_table(report: dict[str, Any], top: int = 5) -> str:
    """The paper's per-target table (Tables 3-6) for the most tracked targets, as text."""
    head, lines = table_rows(report, top)
    if not lines:
        return "no target detected"
    widths = [max(len(r[i]) for r in [head, *lines]) for i in range(len(head))]
    out = ["  ".join(c.ljust(widths[i]) for i, c in enumerate(r)) for r in [head, *lines]]
    note = hidden_note(report, top)
    if note:
        out.append(note)
    return "\n".join([*out, "", "* " + N_T_FOOTNOTE])


def hidden_note(report: dict[str, Any], top: int = 5) -> str | None:
    """What the per-target table of ``report`` leaves out (None: nothing), in words."""
    shown = {t["id"] for t in _columns(report, top)}
    left = [str(t["id"]) for t in report["targets"] if t["id"] not in shown]
    if not left:
        return None
    return (
        f"({len(left)} more target{'s' if len(left) > 1 else ''} not shown, ids "
        f"{', '.join(left[:12])}{', ...' if len(left) > 12 else ''}: the table shows at "
        f"most the {top} most tracked, and untracked ones only when none was tracked; "
        "the JSON report lists every one)"
    )
