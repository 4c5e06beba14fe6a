"""The non-dominant camera's vergence bounds (``max_convergence``, ``max_divergence``):
hand-computed geometry, the registration's disparity range, the fixation's cut, and a closed
loop fed a false disparity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracker import HeadState, Params, Tracker
from tracker.fixation import bounded_vergence_increment, bounded_vergence_velocity
from tracker.geometry import fixation_vergence, vergence_bounds
from tracker.registration import Match, pyramid, register_with, within_vergence_bounds
from tracker.sim import Simulator

F = 221.8
NO_BOUNDS = {"vergence_bounds": False}


def test_fixation_vergence_and_bounds_hand_computed() -> None:
    # parallel cameras, a point on the centre column 7.7 px right in the non-dominant image:
    # the non-dominant camera turns out by atan(7.7 / 221.8) = 1.988 degrees
    assert math.degrees(fixation_vergence(0.0, 0.0, 7.7, F)) == pytest.approx(1.9883, abs=1e-4)
    # 40 px off centre, the angle is the difference of the two rays' angles
    want = math.atan(30.0 / F) - math.atan(40.0 / F) + math.radians(-5.0)
    assert fixation_vergence(math.radians(-5.0), 40.0, -10.0, F) == pytest.approx(want)
    lo, hi = vergence_bounds(True, 30.0, 2.0)
    assert (lo, hi) == pytest.approx((-math.pi / 6, math.pi / 90))
    assert vergence_bounds(False, 30.0, 2.0) == (-math.inf, math.inf)
    assert Params.preset("paper").vergence_bounds is False  # the paper bounds nothing


def test_a_disparity_beyond_the_bounds_is_void() -> None:
    p = Params()  # 30 degrees of convergence, 2 of divergence
    assert within_vergence_bounds(7.7, 0.0, 0.0, p)  # 1.99 degrees out: still allowed
    assert not within_vergence_bounds(8.0, 0.0, 0.0, p)  # 2.07: beyond infinity
    assert within_vergence_bounds(-128.0, 0.0, 0.0, p)  # 29.99 degrees in
    assert not within_vergence_bounds(-129.0, 0.0, 0.0, p)  # 30.18: nearer than the nearest
    # verged 5 degrees in, a point 20 px out is at 0.16 degrees: allowed
    assert within_vergence_bounds(20.0, 0.0, math.radians(-5.0), p)


def test_registration_voids_a_match_beyond_infinity_on_parallel_cameras() -> None:
    rng = np.random.default_rng(3)
    left = (rng.random((120, 160)) * 255).astype(np.uint8)
    right = np.roll(left, 20, axis=1)  # every point 20 px right: d = +20, beyond infinity
    pts = [(60.0, 40.0), (80.0, 60.0), (100.0, 80.0)]
    pl, pr = pyramid(left), pyramid(right)
    free = register_with(Params(**NO_BOUNDS), pl, pr, pts)
    assert [round(m.d) for m in free] == [20, 20, 20]  # found, with no bound
    assert register_with(Params(), pl, pr, pts) == [None, None, None]
    # verged 10 degrees in, the same match is a fixation at 10 - 5.2 degrees in: allowed
    verged = register_with(Params(), pl, pr, pts, math.radians(-10.0))
    assert [round(m.d) for m in verged] == [20, 20, 20]


def _head(relative_deg: float) -> HeadState:
    return HeadState(verg_dom=0.3, verg_nondom=0.3 + math.radians(relative_deg))


def test_a_ballistic_motion_leaves_the_vergence_at_the_bound() -> None:
    p = Params()
    # scenario B, seed 9, 41.48 s: an 84-px false disparity asked the non-dominant camera to
    # turn 21 degrees relative to the dominant one, from -4.13 to +16.9 degrees
    gamma, gamma_nd = -0.3086, 0.0584
    got = bounded_vergence_increment(gamma, gamma_nd, _head(-4.13), p)
    assert math.degrees(got - gamma) == pytest.approx(4.13 + 2.0)  # to +2 degrees
    assert bounded_vergence_increment(gamma, gamma_nd, _head(-4.13), Params(**NO_BOUNDS)) == (
        pytest.approx(gamma_nd)
    )
    # inside the bounds nothing is cut
    assert bounded_vergence_increment(gamma, gamma - 0.02, _head(-4.13), p) == (
        pytest.approx(gamma - 0.02)
    )


def test_a_vergence_velocity_is_cut_at_the_bound_and_brings_it_back_from_outside() -> None:
    p, dt = Params(), 0.04
    # inside, a velocity that stays inside for a frame is kept
    assert bounded_vergence_velocity(0.1, 0.2, _head(-5.0), dt, p) == pytest.approx(0.2)
    # one that would cross +2 degrees in the frame closes a third of the way to it (q = 3)
    got = bounded_vergence_velocity(0.1, 0.1 + 2.0, _head(1.0), dt, p)
    assert math.degrees((got - 0.1) * dt) == pytest.approx(1.0 / 3.0)
    # and at -30 degrees likewise, in the other direction
    got = bounded_vergence_velocity(0.1, 0.1 - 2.0, _head(-29.0), dt, p)
    assert math.degrees((got - 0.1) * dt) == pytest.approx(-1.0 / 3.0)
    # from +10 degrees: back to +2 in q = 3 frames, whatever the disparity asked
    got = bounded_vergence_velocity(0.1, 0.5, _head(10.0), dt, p)
    assert got == pytest.approx(0.1 + math.radians(-8.0) / (3 * dt))


def _run_with_a_false_disparity(params: Params) -> float:
    """Scenario A, 6 s at 25 frames/s, seed 1; from 3 s on the tracked target's registration
    says +84 px for 0.4 s (a false match beyond the bounds' reach, as scenario B seed 9 had
    one): the highest relative vergence (degrees) the head reached."""
    tr = Tracker(params)
    real = tr._register
    sim = Simulator("A", fps=25, duration=6, seed=1)
    state = {"t": 0.0}

    def false_after_3s(dominant, nondominant, head, cents):  # noqa: ANN001
        got = real(dominant, nondominant, head, cents)
        if 3.0 <= state["t"] < 3.4:
            return [Match(84.0, 0.0, 0.99, 1.0) for _ in got]
        return got

    tr._register = false_after_3s
    highest = -90.0
    for _ in range(sim.n_frames):
        f = sim.grab()
        state["t"] = f.t
        res = tr.step(f.dominant, f.nondominant, head=f.head, t=f.t)
        sim.command(res.command)
        highest = max(highest, math.degrees(res.head.verg_nondom - res.head.verg_dom))
    return highest


def test_a_false_disparity_does_not_turn_the_vergence_past_parallel() -> None:
    bounded = _run_with_a_false_disparity(Params.preset("25fps"))
    assert bounded <= 2.0 + 0.5  # the bound, and the head's one-frame lag
    # the disparity gate (tracker.identity.depth_jumped) also voids this jump; without it
    # and the bounds the camera turns past parallel
    free = _run_with_a_false_disparity(
        Params.preset("25fps").replace(**NO_BOUNDS, disparity_gate=0.0)
    )
    assert free >= 10.0
    gated = _run_with_a_false_disparity(Params.preset("25fps").replace(**NO_BOUNDS))
    assert gated <= 2.0 + 0.5
