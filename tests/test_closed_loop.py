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


def _registration_counts(reg) -> dict[str, int]:  # noqa: ANN001
    """``reg`` (a registration of a pair at points) at the visible part centres of
    scenarios A-D, 30 s each, one frame a second: points, void ones, ones within 1 px."""
    counts = {"total": 0, "void": 0, "right": 0}
    for scenario in "ABCD":
        sim = Simulator(scenario, fps=25, duration=30, seed=1)
        for i in range(750):
            frame = sim.grab()
            if i % 25:
                continue
            pts, truth = _visible_part_centres(frame)
            for got, d in zip(reg(frame.dominant, frame.nondominant, pts), truth, strict=True):
                counts["total"] += 1
                counts["void"] += got is None
                counts["right"] += got is not None and abs(got[0] - d) <= 1.0
    return counts


def _matcher_counts(params: Params) -> dict[str, int]:
    """:func:`_registration_counts` of :func:`tracker.registration.register_with` with
    ``params`` (its matcher and checks)."""
    from tracker.registration import pyramid, register_with

    def reg(dom, nondom, pts):  # noqa: ANN001, ANN202
        got = register_with(params, pyramid(dom), pyramid(nondom), pts)
        return [None if g is None else g.disparity for g in got]

    return _registration_counts(reg)


def test_registration_on_simulated_pairs_is_within_one_pixel() -> None:
    c = _registration_counts(register)
    assert c["total"] >= 100
    assert c["right"] / c["total"] >= 0.90


def test_default_registration_on_simulated_pairs_is_right_or_void() -> None:
    """With the defaults' left-right and uniqueness checks (beyond the paper), every non-void
    registration of the visible part centres (136 points) is within 1 px of the truth, and
    11 % are void; the paper's settings give 92.6 % within 1 px and none void."""
    import functools

    from tracker import register as plain

    p = Params()
    names = ("l_disp", "min_pattern_std", "band_rows", "max_candidates")
    settings = {n: getattr(p, n) for n in (*names, "lr_tolerance", "uniqueness")}
    assert settings["lr_tolerance"] > 0 and settings["uniqueness"] > 0
    c = _registration_counts(functools.partial(plain, **settings))
    assert c["total"] >= 100 and c["void"] < c["total"]
    assert c["right"] / (c["total"] - c["void"]) >= 0.95
    assert c["void"] / c["total"] <= 0.20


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


def _flat_target_run(params: Params) -> tuple[dict[str, int], float]:
    """Scenario A, 10 s at 25 frames/s, seed 1, its object an opaque flat grey (150) 0.7 m
    square with a dark (40) border (a textureless target): the tracked target's
    registrations while its centroid lies on the object (void, within 1 px of the truth, or
    wrong), and the lowest relative vergence (non-dominant less dominant, degrees) the head
    reached."""
    import dataclasses
    import math

    from tracker import Tracker

    sim = Simulator("A", fps=25, duration=10, seed=1)
    obj = sim.scene.objects[0]
    part = obj.parts[0]
    tex = part.tex.copy()  # grey and alpha: only the grey is flat, the square stays opaque
    tex[..., 0] = 150
    b = max(2, tex.shape[0] // 12)
    tex[:b, :, 0] = tex[-b:, :, 0] = 40
    tex[:, :b, 0] = tex[:, -b:, 0] = 40
    tex[..., 1] = 255
    obj.parts[0] = dataclasses.replace(part, tex=tex, size=(0.7, 0.7))
    tr = Tracker(params)
    counts = {"void": 0, "right": 0, "wrong": 0}
    lowest = 0.0
    for _ in range(sim.n_frames):
        f = sim.grab()
        res = tr.step(f.dominant, f.nondominant, head=f.head, t=f.t)
        sim.command(res.command)
        lowest = min(lowest, math.degrees(res.head.verg_nondom - res.head.verg_dom))
        tg = res.tracked
        if tg is None or not res.processed:
            continue
        x, y = (
            min(max(int(round(v)), 0), n - 1) for v, n in zip(tg.centroid, (160, 120), strict=True)
        )
        if f.truth.labels_dom[y, x] == 0:
            continue  # on the background
        d_true = f.truth.true_disparity(*tg.centroid)
        if tg.disparity is None:
            counts["void"] += 1
        elif d_true is not None and abs(tg.disparity - d_true) <= 1.0:
            counts["right"] += 1
        else:
            counts["wrong"] += 1
    return counts, lowest


def test_a_textureless_target_is_void_or_right_and_does_not_turn_the_vergence() -> None:
    """The flat target, with the ``25fps`` preset (the defaults at 25 frames/s, what ``otelo
    run --fps 25`` uses): its centroid lies on it in 88 tracked frames, 29 of them void, 59
    right (at its border), none wrong, and the relative vergence stays above -5.6 degrees.
    Without the disparity gate (:func:`tracker.identity.depth_jumped`) two wrong matches
    (-52.6 px against 0, -47.8 against 1.8) turn the non-dominant camera to -16.2 degrees.
    The census matcher voids 73 of its 88 frames, none wrong (above -5.7 degrees); the
    semi-global one registers 87 of them right. Until the
    square was made opaque (its alpha had been set to the grey, 150 of 255) the test looked at
    a translucent sheet over the textured background."""
    counts, lowest = _flat_target_run(Params.preset("25fps"))
    on = sum(counts.values())
    assert on >= 60, counts
    assert counts["void"] >= 0.25 * on and counts["wrong"] <= 1, counts
    assert lowest >= -6.0
    _, ungated = _flat_target_run(Params.preset("25fps").replace(disparity_gate=0.0))
    assert ungated <= -12.0
    # the gate, not the held pursuit, holds the vergence: with the paper's hold too
    _, paper_hold = _flat_target_run(Params.preset("25fps").replace(held_pursuit=False))
    assert paper_hold >= -6.0
    census, census_lowest = _flat_target_run(
        Params.preset("25fps").replace(disparity_matcher="census")
    )
    assert sum(census.values()) >= 60, census
    assert census["void"] >= 0.6 * sum(census.values()) and census["wrong"] <= 1, census
    assert census_lowest >= -6.0
    # the semi-global matcher carries the square's textured border into its flat inside:
    # measured 87 of 88 right, 1 void, none wrong (without the gate 86 right, 1 wrong)
    sgm, sgm_lowest = _flat_target_run(
        Params.preset("25fps").replace(disparity_matcher="semiglobal")
    )
    assert sgm["right"] >= 0.9 * sum(sgm.values()) and sgm["wrong"] <= 1, sgm
    assert sgm_lowest >= -6.0
