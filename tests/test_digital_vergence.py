"""A digital non-dominant vergence (pan-tilt unit): the non-dominant image is rotated
virtually, and the registered disparity equals the one a verged camera would give."""

import math

import numpy as np

from tracker import HeadState, Params, Tracker
from tracker.sim import Simulator


def _disparity(tracker: Tracker, frames) -> float | None:
    res = None
    for k, (dom, nd, head) in enumerate(frames):
        res = tracker.step(dom, nd, head=head, t=k * 0.04)
    assert res is not None and res.targets
    return res.targets[0].disparity


def test_digital_vergence_matches_a_motor() -> None:
    vd, vn = 0.05, 0.05 + math.radians(4.0)
    sims = [Simulator("A", fps=25, seed=1) for _ in range(2)]
    sims[0].head.reset(0.0, vd, vn)  # a motor turns the non-dominant camera
    sims[1].head.reset(0.0, vd, vd)  # digital: the camera stays on the common pan axis
    motor, digital = [], []
    for k in range(4):
        a = sims[0].render(k, k * 0.04)
        b = sims[1].render(k, k * 0.04)
        head = HeadState(tilt=0.0, verg_dom=vd, verg_nondom=vn)
        motor.append((a.dominant, a.nondominant, head))
        digital.append((b.dominant, b.nondominant, head))
    assert np.array_equal(motor[0][0], digital[0][0])  # same dominant image
    assert not np.array_equal(motor[0][1], digital[0][1])  # the non-dominant ones differ
    d_motor = _disparity(Tracker(Params()), motor)
    d_digital = _disparity(Tracker(Params(nondom_vergence="digital")), digital)
    d_plain = _disparity(Tracker(Params()), digital)  # not told the axis is digital
    assert d_motor is not None and d_digital is not None
    assert abs(d_digital - d_motor) <= 1.0
    # 4 degrees of vergence are ~15.5 px at f_u = 221.8: ignoring it is far off
    assert d_plain is None or abs(d_plain - d_motor) > 10.0
