"""The tracker's per-frame contract (engine.Tracker.step) on synthetic and simulated input."""

import json
import math

import numpy as np
import pytest

from tracker import HeadState, ParamError, Params, Tracker
from tracker.sim import Simulator


def _sim_frames(n: int, scenario: str = "A", seed: int = 1):
    sim = Simulator(scenario, fps=25, duration=n / 25 + 1, seed=seed)
    tr = Tracker()
    out = []
    for _ in range(n):
        f = sim.grab()
        res = tr.step(f.dominant, f.nondominant, head=f.head, t=f.t)
        sim.command(res.command)
        out.append((f.dominant, f.nondominant, f.head, f.t))
    return out


def _strip(d: dict) -> dict:
    d = dict(d)
    d.pop("stage_ms")
    return d


def test_same_inputs_same_outputs() -> None:
    frames = _sim_frames(60)
    a, b = Tracker(), Tracker()
    for dom, nd, head, t in frames:
        ra = a.step(dom, nd, head=head, t=t)
        rb = b.step(dom, nd, head=head, t=t)
        assert _strip(ra.to_dict(moving=True)) == _strip(rb.to_dict(moving=True))
    # and the run really tracked something, so the comparison covered targets and commands
    assert any(r.processed for r in [ra]) and a.state.next_id > 1


def test_result_is_json_and_names_every_term() -> None:
    frames = _sim_frames(12)
    tr = Tracker()
    results = [tr.step(d, n, head=h, t=t) for d, n, h, t in frames]
    with_targets = [r for r in results if r.targets]
    assert with_targets
    d = json.loads(json.dumps(with_targets[-1].to_dict()))
    tg = d["targets"][0]
    assert set(tg["terms"]) == {"npix", "velocity", "density", "timer", "disparity"}
    assert tg["interest"] == pytest.approx(sum(tg["terms"].values()))
    assert set(d["stage_ms"]) == {
        "static_search",
        "segmentation",
        "velocity",
        "registration",
        "attention",
        "fixation",
    }


def test_params_replaced_between_steps_apply_next_step() -> None:
    frames = _sim_frames(12)
    tr = Tracker()
    for d, n, h, t in frames[:-1]:
        tr.step(d, n, head=h, t=t)
    tr.params = Params(a3=0.9)
    d, n, h, t = frames[-1]
    res = tr.step(d, n, head=h, t=t)
    assert res.targets
    for tg in res.targets:
        assert tg.terms["density"] == pytest.approx(0.9 * tg.density)


def test_first_acquisition_is_a_ballistic_motion_by_eq_12() -> None:
    # a single textured square moving right over a flat background, head still
    rng = np.random.default_rng(0)
    tex = (rng.random((6, 6)) > 0.5).astype(np.float32) * 180 + 40
    tex = np.kron(tex, np.ones((4, 4), np.float32))
    import cv2

    tex = cv2.GaussianBlur(tex, (0, 0), 1.0).astype(np.uint8)
    tr = Tracker()
    res = None
    for k in range(6):
        img = np.full((120, 160), 90, np.uint8)
        x = 100 + 3 * k
        img[40:64, x : x + 24] = tex
        res = tr.step(img, img, t=k * 0.04)
        if res.command.kind == "position":
            break
    assert res is not None and res.command.kind == "position"
    assert res.motion == "ballistic" and res.reorientation
    tg = res.tracked
    assert tg.occurrences == 3
    ex = res.filtered_centroid[0] - 79.5
    ey = res.filtered_centroid[1] - 59.5
    assert res.command.verg_dom == pytest.approx(math.atan(ex / 221.8))
    assert res.command.tilt == pytest.approx(math.atan(ey / 221.8))
    assert res.command.counts[1] == round(math.degrees(math.atan(ex / 221.8)) * 166.67)
    assert res.command.counts[0] == round(math.degrees(math.atan(ey / 221.8)) * 44.4)
    # same image in both cameras: disparity 0, so the non-dominant camera moves the same
    assert res.command.verg_nondom == pytest.approx(res.command.verg_dom, abs=1e-3)
    # while the head reports the ballistic motion, frames are dropped ...
    img = np.full((120, 160), 90, np.uint8)
    r = tr.step(img, img, head=HeadState(verg_dom=0.1, ballistic=True), t=1.0)
    assert not r.processed and r.motion == "ballistic" and r.command.kind == "hold"
    # ... and the first frame after it is only the new reference image
    r = tr.step(img, img, head=HeadState(verg_dom=0.2), t=1.04)
    assert not r.processed and r.targets == ()


def test_bad_input_is_a_clear_error_and_changes_nothing() -> None:
    tr = Tracker()
    img = np.zeros((120, 160), np.uint8)
    tr.step(img, img, t=0.0)
    with pytest.raises(ValueError, match="dominant must be a 2-D uint8 array"):
        tr.step(img.astype(np.float32), img, t=0.04)
    with pytest.raises(ValueError, match="one shape"):
        tr.step(img, img[:, :100], t=0.04)
    with pytest.raises(ValueError, match="t must increase"):
        tr.step(img, img, t=0.0)
    assert tr.step(img, img, t=0.04).frame == 1  # the bad calls did not count
    with pytest.raises(ParamError, match=r"a3: must be in \[-100, 100\]"):
        tr.params = tr.params.replace(a3=1000.0)
    assert tr.params.a3 == 0.3


def test_targets_carry_their_disparitys_curvature_and_a_floor_voids_flat_peaks() -> None:
    from tracker.sim import Simulator

    def run(params: Params) -> list:
        sim = Simulator("B", fps=25, duration=3, seed=1)
        tr = Tracker(params)
        seen = []
        for _ in range(sim.n_frames):
            fr = sim.grab()
            res = tr.step(fr.dominant, fr.nondominant, head=fr.head, t=fr.t)
            sim.command(res.command)
            seen += list(res.targets)
        return seen

    base = Params.preset("25fps")
    seen = run(base)
    registered = [tg for tg in seen if tg.disparity is not None]
    assert len(registered) > 20
    assert all(tg.disparity_curvature is not None for tg in registered)
    assert all(tg.disparity_curvature is None for tg in seen if tg.disparity is None)
    # the recorded form keeps it
    back = type(registered[0]).from_dict(registered[0].to_dict())
    assert back.disparity_curvature == registered[0].disparity_curvature
    # no correlation peak is that sharp (2 c0 - c-1 - c+1 <= 4): every disparity void
    floor = run(base.replace(min_disparity_curvature=4.0))
    assert floor and all(tg.disparity is None for tg in floor)
