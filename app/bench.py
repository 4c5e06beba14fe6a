"""``otelo bench``: the tracker alone over pre-rendered frames (the paper's Table 1).

Frames of scenario B are rendered once by a closed-loop run (so the head really moves and
the stabilisation is exercised), then the tracker is re-run over the stored pairs and encoder
readings, single thread, and timed; in the same run a bare OpenCV pass over the same dominant
frames (absdiff, threshold, connectedComponentsWithStats) gives a floor to compare with.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import cv2
import numpy as np

__all__ = ["render_frames", "run_bench"]


def render_frames(
    width: int, height: int, n: int, scenario: str = "B", seed: int = 1, fps: float = 25.0
) -> list[tuple[Any, Any, Any, float]]:
    """Closed-loop frames ``(dominant, nondominant, head, t)`` of a scenario at a size."""
    from tracker import Params, Tracker
    from tracker.sim import Simulator

    sim = Simulator(
        scenario=scenario, fps=fps, width=width, height=height, seed=seed, duration=n / fps + 1.0
    )
    tracker = Tracker(Params().scaled_to(width))
    out = []
    for _ in range(n):
        f = sim.grab()
        res = tracker.step(f.dominant, f.nondominant, head=f.head, t=f.t)
        sim.command(res.command)
        out.append((f.dominant, f.nondominant, f.head, f.t))
    return out


def _time_tracker(
    frames: list, width: int, params: Any = None
) -> tuple[list[float], dict[str, float]]:
    from tracker import STAGES, Params, Tracker

    tracker = Tracker((params if params is not None else Params()).scaled_to(width))
    per: list[float] = []
    stages = {s: 0.0 for s in STAGES}
    for dom, nd, head, t in frames:
        t0 = time.perf_counter()
        res = tracker.step(dom, nd, head=head, t=t)
        per.append(time.perf_counter() - t0)
        for k, v in res.stage_ms.items():
            stages[k] += v
    return per, {k: v / len(frames) for k, v in stages.items()}


def _time_bare(frames: list) -> float:
    total = 0.0
    prev = frames[0][0]
    for dom, _, _, _ in frames:
        t0 = time.perf_counter()
        diff = cv2.absdiff(dom, prev)
        _, binary = cv2.threshold(diff, 12, 255, cv2.THRESH_BINARY)
        cv2.connectedComponentsWithStats(binary, connectivity=8)
        total += time.perf_counter() - t0
        prev = dom
    return total


def _time_steps(frames: list, width: int) -> dict[str, float]:
    """Median CPU ms per pair of each step beyond the paper, on the same frames.

    ``registration_refine``: :func:`tracker.egomotion.refine_homography`;
    ``tolerant_difference``: :func:`tracker.motion.moving_pixels` with the default
    ``shift_tolerance`` minus the same call with eq. 1's plain difference (both warped by the
    encoders' homography); ``registration_exclusion``: growing the last pair's moving pixels
    by ``registration_exclusion`` and leaving them out of the refinement, against the
    refinement without; ``group_objects``: not timed apart (it runs on a handful of
    rectangles; its time is in ``segmentation``).
    """
    from tracker import Params
    from tracker.egomotion import refine_homography
    from tracker.geometry import stabilising_homography
    from tracker.motion import moving_pixels

    p = Params().scaled_to(width)
    motion = {
        "opening_size": p.opening_size,
        "motion_threshold": p.motion_threshold,
        "gradient_threshold": p.gradient_threshold,
        "edge_tolerance": p.edge_tolerance,
    }
    g = int(round(p.registration_exclusion))
    grow = np.ones((2 * g + 1, 2 * g + 1), np.uint8)
    refine, tolerant, plain, excluded = [], [], [], []
    last = None
    for (prev, _, ph, _), (dom, _, head, _) in zip(frames, frames[1:], strict=False):
        hom = stabilising_homography(
            ph.tilt, ph.verg_dom, head.tilt, head.verg_dom, p.f_u, dom.shape[1], dom.shape[0]
        )
        t0 = time.process_time()
        refine_homography(
            dom, prev, hom, fovea_fraction=p.fovea_fraction, max_shift=p.max_registration_shift
        )
        t1 = time.process_time()
        moving = moving_pixels(dom, prev, hom, **motion, shift_tolerance=p.shift_tolerance)
        t2 = time.process_time()
        moving_pixels(dom, prev, hom, **motion, shift_tolerance=0.0)
        t3 = time.process_time()
        if last is not None:
            refine_homography(
                dom,
                prev,
                hom,
                fovea_fraction=p.fovea_fraction,
                max_shift=p.max_registration_shift,
                exclude=cv2.dilate(last, grow),
            )
            excluded.append(time.process_time() - t3 - (t1 - t0))
        last = moving
        refine.append(t1 - t0)
        tolerant.append(t2 - t1)
        plain.append(t3 - t2)
    return {
        "registration_refine": statistics.mean(refine) * 1e3,
        "tolerant_difference": (statistics.mean(tolerant) - statistics.mean(plain)) * 1e3,
        "plain_difference": statistics.mean(plain) * 1e3,
        "registration_exclusion": statistics.mean(excluded) * 1e3 if excluded else 0.0,
    }


def _semiglobal_steps(frames: list, width: int) -> dict[str, float]:
    """Median CPU ms per pair of each step of the semi-global matcher (:mod:`tracker.semiglobal`,
    module docstring items 1-4) on the same frames, over the disparities the registration
    searches at each frame's head (:func:`tracker.registration.image_range` at its relative
    vergence): ``census`` (both images), ``cost_volume``, ``aggregation`` (the eight paths),
    ``checks`` (uniqueness, left-right, parabola; the module's private step, timed alone) and
    ``vote_per_point`` (one point's vote, the mean over a 6 px grid). Every frame with a
    range is timed; the registration stage skips a frame with no registrable point.
    """
    from tracker import Params
    from tracker.census import census_transform
    from tracker.dynamic_list import relative_vergence
    from tracker.geometry import image_centre
    from tracker.registration import image_range
    from tracker.semiglobal import _checked, aggregate, cost_volume, vote

    p = Params(disparity_matcher="semiglobal").scaled_to(width)
    steps: dict[str, list[float]] = {}
    for dom, nd, head, _ in frames:
        h, w = dom.shape
        lo, hi = image_range(relative_vergence(head), p, w, image_centre(w, h)[0])
        if hi < lo:
            continue
        a, b = dom.astype(np.float32), nd.astype(np.float32)
        t0 = time.process_time()
        ca, cb = census_transform(a), census_transform(b)
        t1 = time.process_time()
        cost = cost_volume(ca, cb, lo, hi)
        t2 = time.process_time()
        total = aggregate(cost, a, float(p.sgm_p1), float(p.sgm_p2))
        t3 = time.process_time()
        disp = _checked(total, lo, float(p.sgm_uniqueness), float(p.lr_tolerance))
        t4 = time.process_time()
        grid = [(x, y) for y in range(3, h, 6) for x in range(3, w, 6)]
        for x, y in grid:
            vote(disp, a, x, y, gamma=p.census_gamma, agreement=p.sgm_agreement)
        t5 = time.process_time()
        timed = {
            "census": t1 - t0,
            "cost_volume": t2 - t1,
            "aggregation": t3 - t2,
            "checks": t4 - t3,
            "vote_per_point": (t5 - t4) / len(grid),
        }
        for k, v in timed.items():
            steps.setdefault(k, []).append(v * 1e3)
    return {k: statistics.median(v) for k, v in steps.items()}


SEMIGLOBAL_FRAMES_LARGE = 20
"""Frames the semi-global matcher is timed on at 640x480."""


def run_bench(frames_small: int = 600, frames_large: int = 150) -> dict[str, Any]:
    """Benchmark at 160x120 and 640x480; returns ``{cases: [...]}`` (see README).

    Each case also times the tracker with ``preset paper``'s motion detection (``PAPER``'s
    fields) on the same frames, ``paper_pairs_per_s``, and the mean CPU ms of each step
    beyond the paper, ``extra_ms`` (:func:`_time_steps`); and with the census matcher
    (``disparity_matcher = "census"``, :mod:`tracker.census`), ``census_pairs_per_s`` and its
    registration stage's mean ms, ``census_registration_ms`` (``stage_ms["registration"]`` is
    the pyramid's); the same for the semi-global matcher (:mod:`tracker.semiglobal`),
    ``semiglobal_pairs_per_s``, ``semiglobal_registration_ms`` and the ms of its steps,
    ``semiglobal_steps_ms`` (:func:`_semiglobal_steps`), over the first
    :data:`SEMIGLOBAL_FRAMES_LARGE` frames only at 640x480 (it registers the whole pair, about
    a second a pair there).
    """
    cv2.setNumThreads(1)
    cases = []
    from tracker import Params
    from tracker.params import PAPER

    for (w, h), n in (((160, 120), frames_small), ((640, 480), frames_large)):
        frames = render_frames(w, h, n)
        # warm-up of every set timed below: compiled code, caches (the paper's motion
        # detection compiles its own functions: without its warm-up a first run after an
        # install counted the compilation, 16 pairs/s at 160x120 against 577 the next run)
        _time_tracker(frames[: min(50, n)], w)
        _time_tracker(frames[: min(50, n)], w, Params(**PAPER))
        _time_tracker(frames[: min(50, n)], w, Params(disparity_matcher="census"))
        _time_tracker(frames[: min(5, n)], w, Params(disparity_matcher="semiglobal"))
        per, stages = _time_tracker(frames, w)
        paper_per, _ = _time_tracker(frames, w, Params(**PAPER))
        census_per, census_stages = _time_tracker(frames, w, Params(disparity_matcher="census"))
        sgm_frames = frames if w <= 160 else frames[:SEMIGLOBAL_FRAMES_LARGE]
        sgm_per, sgm_stages = _time_tracker(sgm_frames, w, Params(disparity_matcher="semiglobal"))
        bare = _time_bare(frames)
        total = sum(per)
        cases.append(
            {
                "width": w,
                "height": h,
                "frames": n,
                "pairs_per_s": n / total,
                "median_ms": statistics.median(per) * 1e3,
                "stage_ms": stages,
                "bare_opencv_per_s": n / bare,
                "time_ratio": total / bare,
                "paper_pairs_per_s": n / sum(paper_per),
                "census_pairs_per_s": n / sum(census_per),
                "census_registration_ms": census_stages["registration"],
                "semiglobal_pairs_per_s": len(sgm_frames) / sum(sgm_per),
                "semiglobal_registration_ms": sgm_stages["registration"],
                "semiglobal_steps_ms": _semiglobal_steps(sgm_frames, w),
                "extra_ms": _time_steps(frames, w),
            }
        )
    return {"cases": cases}


def run_recording_bench(seconds: float = 10.0) -> dict[str, Any]:
    """Cost of recording to the engine, and the speed of re-running a recording.

    Live at 25 fps (paced), scenario B: process CPU time per frame with and without a
    recorder attached (the slow-down the engine would see on a loaded machine) and the
    achieved frame rate; full speed: pairs/s with and without recording; then re-running
    the recording (images and encoder readings read back, tracker only): pairs/s.
    """
    import tempfile
    from pathlib import Path

    from app.loop.thread import ThreadRunner as Runner
    from tracker import Params
    from tracker.sim import Simulator

    from .recordings import Recorder, iter_rerun, open_recording

    tmp = Path(tempfile.mkdtemp(prefix="otelo-recbench-"))
    out: dict[str, Any] = {}

    def live(record: bool) -> dict[str, float]:
        sim = Simulator("B", fps=25.0, duration=seconds + 5, seed=1)
        runner = Runner(sim, params=Params.preset("25fps"), realtime=True, max_frames=None)
        rec = None
        if record:
            rec = Recorder(
                tmp / "live.mcap",
                source="sim:B",
                scenario="B",
                seed=1,
                fps=25.0,
                params=runner.tracker.params,
            ).attach(runner)
        runner.start()
        time.sleep(1.0)
        n0, c0, w0 = runner.frames_done, time.process_time(), time.perf_counter()
        time.sleep(seconds)
        n1, c1, w1 = runner.frames_done, time.process_time(), time.perf_counter()
        runner.stop()
        if rec is not None:
            rec.close()
        return {"fps": (n1 - n0) / (w1 - w0), "cpu_ms_per_frame": (c1 - c0) / (n1 - n0) * 1e3}

    def full(record: bool) -> tuple[float, Path | None]:
        n = int(25 * seconds)
        sim = Simulator("B", fps=25.0, duration=n / 25.0, seed=1)
        runner = Runner(sim, params=Params.preset("25fps"))
        path = tmp / "full.mcap" if record else None
        rec = None
        if path is not None:
            rec = Recorder(
                path, source="sim:B", scenario="B", seed=1, fps=25.0, params=runner.tracker.params
            ).attach(runner)
        t0 = time.perf_counter()
        runner.run()
        wall = time.perf_counter() - t0
        if rec is not None:
            rec.close()
        return n / wall, path

    out["live_25fps"] = {"without": live(False), "with": live(True)}
    w = out["live_25fps"]
    w["cpu_increase"] = w["with"]["cpu_ms_per_frame"] / w["without"]["cpu_ms_per_frame"] - 1.0
    w["frame_period_share"] = (
        w["with"]["cpu_ms_per_frame"] - w["without"]["cpu_ms_per_frame"]
    ) / 40.0
    rate0, _ = full(False)
    rate1, path = full(True)
    out["full_speed"] = {"without": rate0, "with": rate1, "ratio": rate1 / rate0}
    rec = open_recording(path)  # type: ignore[arg-type]
    t0 = time.perf_counter()
    n = sum(1 for _ in iter_rerun(rec))
    out["rerun"] = {"frames": n, "pairs_per_s": n / (time.perf_counter() - t0)}
    return out
