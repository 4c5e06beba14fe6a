"""Closed loop against the simulator's ground truth (issue: engine, "What it must show")."""

import numpy as np
import pytest

from app.cli import run_scenario
from tests.paper_settings import register
from tracker import Params
from tracker.sim import Simulator


@pytest.fixture(scope="module")
def reports() -> dict[str, dict]:
    return {
        sc: run_scenario(
            sc,
            fps=25,
            duration=60,
            seed=1,
            params=Params.preset("25fps"),
            progress=False,
            rendering="classic",  # the engine issue's figures (real imagery: test_real_imagery)
        )
        for sc in "AB"
    }


def test_scenario_a_locks_on(reports: dict[str, dict]) -> None:
    truth = reports["A"]["truth"]
    assert truth["tracked_frames"] >= 0.9 * reports["A"]["frames"]
    assert truth["lock_on_dominant"] >= 0.95
    assert truth["lock_on_nondominant"] >= 0.90


def test_scenario_b_locks_on_with_few_spurious_reorientations(reports: dict[str, dict]) -> None:
    rep = reports["B"]
    truth = rep["truth"]
    assert truth["tracked_frames"] >= 0.85 * rep["frames"]
    assert truth["lock_on_dominant"] >= 0.90
    assert truth["lock_on_nondominant"] >= 0.85
    assert truth["spurious_reorientations"] <= 1  # 60 s: at most one per minute
    assert rep["reorientations"] >= 2  # attention does move between the two targets


def test_same_seed_same_report(reports: dict[str, dict]) -> None:
    again = run_scenario(
        "A",
        fps=25,
        duration=60,
        seed=1,
        params=Params.preset("25fps"),
        progress=False,
        rendering="classic",
    )
    for key in ("pairs_per_s", "stage_ms"):
        again.pop(key)
    first = dict(reports["A"])
    for key in ("pairs_per_s", "stage_ms"):
        first.pop(key)
    assert again == first


def _visible_part_centres(frame):
    """Dominant-image centres of parts seen unoccluded in both images, with true disparity."""
    pts, truth = [], []
    h, w = frame.dominant.shape
    for label, part in frame.truth.parts.items():
        if part.dom_xy is None or part.visible_dom < 100:
            continue
        x, y = part.dom_xy
        if not (8 < x < w - 8 and 8 < y < h - 8):
            continue
        if frame.truth.labels_dom[round(y), round(x)] != label:
            continue
        reg = frame.truth.true_registration(x, y)
        if reg is None:
            continue
        xn, yn = reg
        if not (8 < xn < w - 8 and 8 < yn < h - 8):
            continue
        if frame.truth.labels_nondom[round(yn), round(xn)] != label:
            continue
        pts.append((x, y))
        truth.append(xn - x)
    return pts, truth


def test_registration_on_simulated_pairs_is_within_one_pixel() -> None:
    good = total = 0
    for scenario in "ABCD":
        sim = Simulator(scenario, fps=25, duration=30, seed=1)
        for i in range(750):
            frame = sim.grab()
            if i % 25:
                continue
            pts, truth = _visible_part_centres(frame)
            for got, d in zip(register(frame.dominant, frame.nondominant, pts), truth, strict=True):
                total += 1
                good += got is not None and abs(got[0] - d) <= 1.0
    assert total >= 100
    assert good / total >= 0.90


def test_registration_is_void_on_a_textureless_patch() -> None:
    sim = Simulator("A", fps=25, seed=1)
    frame = sim.grab()
    dom = frame.dominant.copy()
    nd = frame.nondominant.copy()
    dom[40:80, 20:60] = 128
    nd[40:80, 10:50] = 128
    textured = [(p.dom_xy[0], p.dom_xy[1]) for p in frame.truth.parts.values()]
    got = register(dom, nd, [(40.0, 60.0), *textured])
    assert got[0] is None
    assert got[1] is not None  # the textured target in the same pair still registers
    assert np.isfinite(got[1][0])
