"""Target identity in the run metric (issue: target identity, item 4): ids per true object
and identity switches, against a hand-made truth."""

from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np
import pytest

from tracker import RunMetrics
from tracker.types import FrameResult, HeadCommand, HeadState, Target


@dataclass
class FakeTruth:
    """Two objects: part 1 ("a") fills x < 40, part 2 ("b") fills x >= 120; 0 between."""

    labels_dom: np.ndarray = field(default_factory=lambda: _labels())
    parts: dict = field(
        default_factory=lambda: {
            1: SimpleNamespace(object="a", dom_xy=(20.0, 60.0), nondom_xy=(20.0, 60.0)),
            2: SimpleNamespace(object="b", dom_xy=(140.0, 60.0), nondom_xy=(140.0, 60.0)),
        }
    )

    def true_disparity(self, x: float, y: float) -> float | None:
        return None


def _labels() -> np.ndarray:
    lab = np.zeros((120, 160), np.int32)
    lab[:, :40] = 1
    lab[:, 120:] = 2
    return lab


def _target(tid: int, x: float) -> Target:
    return Target(
        id=tid,
        centroid=(x, 60.0),
        npix=10,
        density=1.0,
        bbox=(int(x) - 2, 58, int(x) + 2, 62),
        velocity=(0.0, 0.0),
        disparity=None,
        disparity_v=None,
        occurrences=5,
        timer=5.0,
        terms={},
        raw={},
        interest=1.0,
        new=False,
    )


def _frame(k: int, placed: list[tuple[int, float]], tracked: int | None) -> FrameResult:
    """Frame ``k`` with targets ``(id, x)``; each has one moving pixel at its centroid."""
    return FrameResult(
        frame=k,
        t=k / 25.0,
        processed=True,
        motion="smooth_pursuit" if tracked is not None else "static_search",
        targets=tuple(_target(i, x) for i, x in placed),
        selected_id=tracked,
        tracked_id=tracked,
        command=HeadCommand("hold"),
        reorientation=False,
        held=False,
        head=HeadState(),
        filtered_centroid=None,
        fixation_error=None,
        image_size=(160, 120),
        moving_xy=np.array([[x, 60.0] for _, x in placed]).reshape(-1, 2),
        moving_weight=np.ones(len(placed), np.int32),
        moving_target=np.arange(len(placed), dtype=np.int32),
    )


def test_ids_per_object_and_identity_switches_hand_counted() -> None:
    truth = FakeTruth()
    frames = [
        _frame(0, [(1, 20.0), (2, 140.0)], tracked=1),  # 1 on a, 2 on b
        _frame(1, [(1, 22.0), (3, 80.0)], tracked=1),  # 3 lies on no object
        _frame(2, [(1, 140.0), (4, 25.0)], tracked=1),  # tracked 1 moves to b: a switch
        _frame(3, [(1, 80.0), (4, 26.0)], tracked=1),  # 1 on nothing: neither switch nor reset
        _frame(4, [(1, 141.0), (4, 27.0)], tracked=1),  # back on b after nothing: no switch
        _frame(5, [(1, 143.0), (5, 28.0)], tracked=5),  # 5 on a; tracked now 5
    ]
    m = RunMetrics()
    for f in frames:
        m.update(f, truth)
    ident = m.identities(minutes=2.0)
    # id 1: a twice (frames 0, 1), b three times (2, 4, 5): b. id 2: b. id 4, 5: a. id 3: none.
    assert ident["ids_per_object"] == {"a": 2, "b": 2}
    assert ident["false_ids"] == 1
    assert ident["ids_per_object_per_min"] == pytest.approx(2.0 / 2.0)
    assert m.identity_switches == 1
    assert m.report(source="fake", fps=25)["truth"]["identity_switches"] == 1


def test_an_object_never_detected_counts_zero_ids() -> None:
    truth = FakeTruth()
    m = RunMetrics()
    m.update(_frame(0, [(7, 20.0)], tracked=None), truth)
    assert m.identities(minutes=1.0)["ids_per_object"] == {"a": 1, "b": 0}
    assert m.identities(minutes=1.0)["ids_per_object_per_min"] == pytest.approx(0.5)


def test_tracked_label_says_when_the_tracked_target_was_not_measured() -> None:
    from app.session.summaries import tracked_label, tracked_measured

    held = _frame(0, [(2, 40.0)], tracked=7)  # 7 is tracked, not among this frame's targets
    seen = _frame(1, [(7, 40.0)], tracked=7)
    idle = _frame(2, [(2, 40.0)], tracked=None)
    assert [tracked_measured(f) for f in (held, seen, idle)] == [False, True, None]
    assert tracked_label(held) == "7 (held: not measured this frame)"
    assert tracked_label(seen) == "7" and tracked_label(idle) == "None"


def _spread_frame(k: int, xs: list[float]) -> FrameResult:
    """Frame ``k`` with one tracked target, id 1, whose moving pixels lie at ``xs``."""
    base = _frame(k, [(1, float(np.mean(xs)))], tracked=1)
    return replace(
        base,
        moving_xy=np.array([[x, 60.0] for x in xs]),
        moving_weight=np.ones(len(xs), np.int32),
        moving_target=np.zeros(len(xs), np.int32),
    )


def test_clear_identity_switches_skip_a_segment_lying_on_two_objects() -> None:
    truth = FakeTruth()
    a, b = 20.0, 140.0
    frames = [
        _spread_frame(0, [a, a, a]),  # clearly on a
        _spread_frame(1, [a, a, b, b, b]),  # majority b (a strict switch); b 3/5 < 2/3: unclear
        _spread_frame(2, [a, a, a, b, b]),  # majority a (strict switch 2); a 3/5: unclear
        _spread_frame(3, [b, b, b]),  # b (strict switch 3); clearly on b after a: clear switch 1
        _spread_frame(4, [a, b, b]),  # b 2/3 >= 2/3: clearly on b, no switch of either kind
    ]
    m = RunMetrics()
    for f in frames:
        m.update(f, truth)
    assert (m.identity_switches, m.clear_identity_switches) == (3, 1)
    truth_rep = m.report(source="fake", fps=25)["truth"]
    assert truth_rep["clear_identity_switches"] == 1
