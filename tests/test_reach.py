"""The head's reach learnt from its readings (tracker.reach) and the switch margin of the
selection (tracker.attention.select), against hand-computed cases and a closed loop."""

import math

import pytest

from tracker import Params, Tracker
from tracker.attention import select
from tracker.reach import MIN_SPEED, STUCK_FRAMES, Reach, assumed, observe, out_of_reach
from tracker.sim import Simulator
from tracker.sim.head import HeadLimits
from tracker.types import HeadState

DT = 0.04
V = math.radians(10.0)  # commanded dominant vergence velocity, rad/s


def _run(reach: Reach, angles: list[float], v: float = V) -> Reach:
    """``reach`` after the head read ``angles`` (dominant vergence) one DT apart under ``v``."""
    for before, now in zip(angles, angles[1:], strict=False):
        reach = observe(reach, HeadState(verg_dom=before), HeadState(verg_dom=now), (0, v, v), DT)
    return reach


def test_a_still_axis_under_command_is_a_limit_after_three_frames() -> None:
    a = 0.3
    two = _run(Reach(), [a] * STUCK_FRAMES)  # STUCK_FRAMES readings: 2 intervals
    assert two.upper == (None, None)
    three = _run(Reach(), [a] * (STUCK_FRAMES + 1))
    assert three.upper == (None, a)
    assert three.lower == (None, None)
    back = _run(Reach(), [-a] * (STUCK_FRAMES + 1), v=-V)
    assert back.lower == (None, -a)


def test_an_axis_that_turns_or_is_not_driven_learns_nothing() -> None:
    step = 0.3 * V * DT  # 30 % of the commanded angle: it obeys (MOVED_SHARE = 25 %)
    moving = _run(Reach(), [0.1 + i * step for i in range(8)])
    assert moving.upper == (None, None)
    slow = _run(Reach(), [0.1] * 8, v=0.9 * MIN_SPEED)
    assert slow.upper == (None, None)


def test_a_learnt_limit_only_widens() -> None:
    r = _run(Reach(), [0.2] * 4)
    assert r.upper[1] == pytest.approx(0.2)
    r = observe(r, HeadState(verg_dom=0.2), HeadState(verg_dom=0.25), (0, 0, 0), DT)
    assert r.upper[1] == pytest.approx(0.25)
    r = observe(r, HeadState(verg_dom=0.25), HeadState(verg_dom=0.1), (0, 0, 0), DT)
    assert r.upper[1] == pytest.approx(0.25)


def test_out_of_reach_hand_computed() -> None:
    reach = Reach(upper=(None, 0.2))
    head = HeadState(verg_dom=0.2)
    f_u, slack = 200.0, 15.0  # slack atan(15/200) = 0.0749 rad
    # 20 px right: centring angle 0.2 + atan(0.1) = 0.2997 > 0.2749
    assert out_of_reach(reach, head, (20.0, 0.0), f_u, slack)
    # 10 px right: 0.2 + 0.0500 = 0.2500 < 0.2749
    assert not out_of_reach(reach, head, (10.0, 0.0), f_u, slack)
    # 10 px right at 50 px/s, 2 s on: + 100 / 200 = 0.5 rad beyond
    assert out_of_reach(reach, head, (10.0, 0.0), f_u, slack, (50.0, 0.0), 2.0)
    # moving back towards the centre: 0.25 - 0.5 stays inside
    assert not out_of_reach(reach, head, (10.0, 0.0), f_u, slack, (-50.0, 0.0), 2.0)
    # far left of an upper limit is no concern; a tilt limit is
    assert not out_of_reach(reach, head, (-60.0, 0.0), f_u, slack)
    assert out_of_reach(Reach(lower=(-0.1, None)), HeadState(tilt=-0.1), (0, -40.0), f_u, slack)


def test_the_assumed_reach_mirrors_a_met_end_about_home() -> None:
    one = assumed(Reach(upper=(None, 0.3)))
    assert one.lower == (None, -0.3) and one.upper == (None, 0.3)
    tilt = assumed(Reach(lower=(-0.2, None)))
    assert tilt.upper == (0.2, None) and tilt.lower == (-0.2, None)
    both = Reach(lower=(-0.1, -0.5), upper=(0.4, 0.2))
    assert assumed(both) == both  # both ends met: as met
    # an end met on the other side of home (a head started off centre) mirrors nothing
    odd = assumed(Reach(upper=(None, -0.1)))
    assert odd.lower == (None, None)
    # the horizon test against it: 10 px left at 50 px/s leftwards, 2 s on, is beyond -0.3
    f_u, slack = 200.0, 15.0
    head = HeadState(verg_dom=-0.1)
    assert out_of_reach(one, head, (-10.0, 0.0), f_u, slack, (-50.0, 0.0), 2.0)
    assert not out_of_reach(
        Reach(upper=(None, 0.3)), head, (-10.0, 0.0), f_u, slack, (-50.0, 0.0), 2.0
    )
    # a head already past the mirrored end shows the range reaches there: the end is where
    # the head is, and a still target at the image centre stays selectable
    past = HeadState(verg_dom=-0.3)
    met = Reach(upper=(None, 0.1))
    assert assumed(met, past).lower == (None, -0.3)
    assert assumed(met, HeadState(verg_dom=0.05)).lower == (None, -0.1)
    assert not out_of_reach(assumed(met, past), past, (0.0, 0.0), f_u, 8.0, (0.0, 0.0), 6.0)


def test_switch_margin_keeps_the_tracked_target() -> None:
    ids, occ = [7, 9], [20, 20]
    assert select(ids, [1.0, 1.4], occ, 12) == (9, True)  # the paper: any difference
    assert select(ids, [1.0, 1.4], occ, 12, tracked=7, margin=0.5) == (7, True)
    assert select(ids, [1.0, 1.6], occ, 12, tracked=7, margin=0.5) == (9, True)
    # a challenger that may not be tracked yet leaves the paper's answer as it was
    assert select(ids, [1.0, 1.6], [20, 3], 12, tracked=7, margin=0.5) == (7, True)
    assert select([9], [1.6], [3], 12, tracked=7, margin=0.5) == (9, False)


def _beyond_reach_frames(learn: bool) -> tuple[int, Tracker]:
    """Scenario C, 30 s, with a head whose vergence stops at +-6 deg: frames in which a
    target is tracked while the head sits at a limit with it outside the test window."""
    sim = Simulator(
        scenario="C",
        fps=25,
        seed=1,
        duration=30,
        limits=HeadLimits(verg_min_deg=-6.0, verg_max_deg=6.0),
    )
    p = Params.preset("25fps").replace(learn_reach=learn)
    tracker = Tracker(p)
    stuck = 0
    for _ in range(sim.n_frames):
        fr = sim.grab()
        res = tracker.step(fr.dominant, fr.nondominant, head=fr.head, t=fr.t)
        sim.command(res.command)
        if res.tracked_id is not None and res.fixation_error is not None:
            at_limit = abs(math.degrees(res.head.verg_dom)) > 5.9
            stuck += int(at_limit and abs(res.fixation_error[0]) > p.test_window / 2)
    return stuck, tracker


def test_closed_loop_no_target_is_kept_beyond_the_heads_limit() -> None:
    stuck, tracker = _beyond_reach_frames(learn=True)
    assert stuck <= 10  # the frames that teach the limit (3 measured; 6 without the mirror)
    # the end met, and the other one assumed as its mirror (mirror_reach), is -+6 degrees;
    # the head need not meet the second: no walker is picked that would carry it there
    ends = assumed(tracker.reach)
    assert ends.lower[1] == pytest.approx(math.radians(-6.0), abs=math.radians(0.2))
    assert ends.upper[1] == pytest.approx(math.radians(6.0), abs=math.radians(0.2))
    met = [v for v in (tracker.reach.lower[1], tracker.reach.upper[1]) if v is not None]
    assert met and all(abs(abs(v) - math.radians(6.0)) < math.radians(0.2) for v in met)
    without, _ = _beyond_reach_frames(learn=False)
    assert without >= 100  # the paper's tracker sits at the limit
