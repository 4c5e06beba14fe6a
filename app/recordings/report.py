"""Reports of a recording: the paper's per-target table, attention plots, comparisons.

``otelo report PATH.mcap`` gives the figures of the run as it was recorded (the recorded
results, counted by :class:`tracker.RunMetrics`); with ``--params P.json`` the tracker is
re-run on the recorded pairs under another parameter set. ``otelo replay PATH.mcap --json
OUT`` re-runs with the recorded parameters, checks that the recorded results are reproduced
and writes the report. The JSON report has the fields of ``otelo run --json`` plus ``mode``,
``recording`` and ``params``. ``truth`` holds the simulator's truth figures (lock-on, identity
switches) where the recording kept the simulator's ground truth (:mod:`app.recordings.truth`);
a re-run is scored against the same truth, its images being the recorded ones. It is null
for a recording of a camera or a virtual head, and of the simulator before 2026-12-25.

The command line is :mod:`app.recordings.report_cli`. ``--plots DIR`` draws the paper's
Figure 11 (six panels: interest value, then the density,
#pix, velocity, timer and disparity terms of eq. 11, every target detected in at least
``--min-frames`` frames, reorientations as dashed red lines) and the lock-on table with
matplotlib (:mod:`app.figure11`), as PNG, or PDF or SVG with ``--format pdf|svg`` (the text
report is then markdown). ``--compare`` takes a parameter set (re-run under both) or a second
recording (both as recorded); with ``--plots`` both runs' curves are drawn side by side.
The markdown of a comparison lists every differing frame.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any

import numpy as np

from app.progress import Progress
from tracker import FrameResult, Params, RunMetrics
from tracker.metric import (
    N_T_FOOTNOTE,
    TARGET_FIELDS,
    counted,
    hidden_note,
    id_text,
    table_rows,
    truth_lines,
)

from .rerun import (
    Recording,
    iter_rerun,
    result_from_dict,
)

__all__ = [
    "Progress",
    "report",
    "report_of_results",
    "md_table",
    "recording_info",
    "format_md",
    "format_csv",
    "compare",
    "format_compare_md",
]


# --- the table ------------------------------------------------------------------------------------
def report_of_results(
    results: Iterable[FrameResult],
    *,
    source: str,
    fps: float,
    test_window: int,
    wall_s: float | None = None,
) -> dict[str, Any]:
    """The ``otelo run`` report of a sequence of results (no truth: ``truth`` is None)."""
    metrics = RunMetrics(test_window=test_window)
    for res in results:
        metrics.update(res, None)
    rep = metrics.report(source=source, fps=fps, wall_s=wall_s)
    rep["truth"] = None
    return rep


def recording_info(rec: Recording) -> dict[str, Any]:
    return {
        "path": str(rec.path),
        "recovered": rec.recovered,
        "lost": rec.lost_note or None,
        "metadata": rec.metadata,
        "params_changes": len(rec.params_changes) - 1 if rec.params_changes else 0,
        "operator_actions": len(rec.operator_actions),
    }


def report(
    rec: Recording,
    params: Params | None = None,
    *,
    replay: bool = False,
    progress: Callable[[int, int | None], None] | None = None,
) -> tuple[dict[str, Any], list[FrameResult]]:
    """The per-target report of a recording, and the results it counts (without their
    moving elements).

    ``params`` None and ``replay`` False: the results as recorded (``mode`` ``as_recorded``;
    ``pairs_per_s`` is the recorded rate, ``stage_ms`` the recorded timings). ``replay``
    True: the tracker re-run on the recorded pairs with the recorded parameters (changes
    included; identical figures). ``params`` given: re-run with this set throughout.
    Either re-run gives ``mode`` ``rerun`` and ``pairs_per_s`` the re-run's speed.

    A re-run is open loop: the head is not moved, the images are those the recorded run's
    head motion produced. Under other parameters the tracker may want to look elsewhere;
    the figures then say how it would have selected and tracked on these images, not what
    a live run with those parameters would have achieved.
    """
    used = params if params is not None else rec.initial_params
    metrics = RunMetrics(test_window=used.test_window)
    kept: list[FrameResult] = []
    if params is None and not replay:
        mode = "as_recorded"
        walls = []
        for f in rec.frames():
            res = result_from_dict(f.result)
            metrics.update(res, f.truth)
            kept.append(_light(res))
            if f.wall is not None:
                walls.append(f.wall)
            if progress is not None:
                progress(len(kept), rec.n_frames)
        span = walls[-1] - walls[0] if len(walls) > 1 else 0.0
        wall_s = span * len(walls) / (len(walls) - 1) if span > 0 else None
    else:
        mode = "rerun"
        t0 = time.perf_counter()
        for f, res in iter_rerun(rec, params, progress=progress):
            metrics.update(res, f.truth)
            kept.append(_light(res))
        wall_s = time.perf_counter() - t0
    rep = metrics.report(source=rec.source, fps=rec.fps, wall_s=wall_s)
    rep.setdefault("truth", None)
    rep["mode"] = mode
    rep["recording"] = recording_info(rec)
    rep["params"] = used.to_dict()
    return rep, kept


_NO_XY = np.zeros((0, 2))
_NO_I = np.zeros(0, np.int32)


def _light(res: FrameResult) -> FrameResult:
    """The result without its moving elements (kept for plots of long recordings)."""
    return dataclasses.replace(res, moving_xy=_NO_XY, moving_weight=_NO_I, moving_target=_NO_I)


def md_table(rep: dict[str, Any], top: int) -> list[str]:
    head, rows = table_rows(rep, top)
    if not rows:
        return ["no target detected"]
    out = ["| | " + " | ".join(head[1:]) + " |", "|---|" + "---|" * (len(head) - 1)]
    out += ["| " + " | ".join(c.replace("*", "\\*") for c in r) + " |" for r in rows]
    note = hidden_note(rep, top)  # run's table says it; report's had left them out unsaid
    return [*out, *(["", note] if note else []), "", "\\* " + N_T_FOOTNOTE]


def format_md(rep: dict[str, Any], top: int = 5) -> str:
    """Markdown: the run's figures, then the paper's per-target table (Tables 3-6)."""
    r = rep.get("recording") or {}
    mode = "as recorded" if rep.get("mode") == "as_recorded" else "re-run on the recorded pairs"
    rate = "-" if rep["pairs_per_s"] is None else f"{rep['pairs_per_s']:.1f}"
    lines = [
        f"# Report of {r.get('path', rep['source'])}",
        "",
        f"Source {rep['source']}, {mode}: {rep['frames']} frames "
        f"({rep['processed_frames']} processed), {rep['duration_s']:.1f} s at {rep['fps']:g} fps, "
        f"{rate} pairs/s, {counted(rep['reorientations'], 'reorientation')}.",
    ]
    if r.get("recovered"):
        lines.append(f"Recovered from an unfinished file: {r.get('lost')}.")
    lines += ["", *md_table(rep, top), ""]
    if rep.get("truth") is not None:
        lines += [*truth_lines(rep["truth"]), ""]
    stages = ", ".join(f"{k} {v:.3f}" for k, v in rep["stage_ms"].items())
    lines.append(f"ms per frame: {stages}")
    return "\n".join(lines) + "\n"


def format_csv(rep: dict[str, Any]) -> str:
    """CSV: one row per target (every target), the fields of the JSON report."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(TARGET_FIELDS)
    for t in rep["targets"]:
        w.writerow(["" if t.get(k) is None else t.get(k) for k in TARGET_FIELDS])
    return buf.getvalue()


# --- comparison ----------------------------------------------------------------------------------
def compare(
    rec: Recording,
    params_a: Params | None,
    params_b: Params | None,
    *,
    progress: Callable[[int, int | None], None] | None = None,
    results: dict[str, list[FrameResult]] | None = None,
) -> dict[str, Any]:
    """Re-run a recording under two parameter sets (None: the recorded ones) and compare.

    Returns ``frames``, ``differing_frames`` and ``differences`` (each frame where the
    selected or tracked target or the motion differs: ``seq``, ``frame``, ``t`` (the source's
    time), ``t_rec`` (seconds since the recording's first frame: a console session's source
    opened minutes before its recording started), and per run
    ``selected_id``, ``tracked_id``, ``motion``), and per run (``a``, ``b``) its
    ``reorientations`` and its ``report`` (the per-target lock-on table). Target ids are each
    run's own: equal behaviour under different ids shows as a difference. Both runs are open
    loop on the recorded images (see :func:`report`); they are read side by side. Given a
    dict ``results``, each run's results (without moving elements) are put in it under
    ``a`` and ``b`` (for :func:`app.figure11.compare_figure`).
    """
    used = {
        "a": params_a if params_a is not None else rec.initial_params,
        "b": params_b if params_b is not None else rec.initial_params,
    }
    metrics = {k: RunMetrics(test_window=p.test_window) for k, p in used.items()}
    reorient: dict[str, list[dict[str, Any]]] = {"a": [], "b": []}
    spent = {"a": 0.0, "b": 0.0}
    runs = {
        "a": _timed(iter_rerun(rec, params_a, progress=progress), spent, "a"),
        "b": _timed(iter_rerun(rec, params_b), spent, "b"),
    }
    diffs = []
    n = 0
    t0: float | None = None  # the first frame's time: t_rec counts from it, as Figure 11 does
    for (fa, a), (_fb, b) in zip(runs["a"], runs["b"], strict=True):
        t0 = a.t if t0 is None else t0
        for name, res in (("a", a), ("b", b)):
            metrics[name].update(res, fa.truth)
            if results is not None:
                results.setdefault(name, []).append(_light(res))
            if res.reorientation:
                reorient[name].append(
                    {
                        "frame": res.frame,
                        "t": res.t,
                        "t_rec": res.t - t0,
                        "tracked_id": res.tracked_id,
                    }
                )
        ka = (a.selected_id, a.tracked_id, a.motion)
        kb = (b.selected_id, b.tracked_id, b.motion)
        if ka != kb:
            diffs.append(
                {
                    "seq": n,
                    "frame": a.frame,
                    "t": a.t,
                    "t_rec": a.t - t0,
                    "a": dict(zip(("selected_id", "tracked_id", "motion"), ka, strict=True)),
                    "b": dict(zip(("selected_id", "tracked_id", "motion"), kb, strict=True)),
                }
            )
        n += 1
    out: dict[str, Any] = {"recording": recording_info(rec), "frames": n}
    out["differing_frames"] = len(diffs)
    pa, pb = used["a"].to_dict(), used["b"].to_dict()
    out["params_changed"] = {k: {"a": pa[k], "b": v} for k, v in pb.items() if pa[k] != v}
    out["differences"] = diffs
    for name, p in (("a", params_a), ("b", params_b)):
        rep = metrics[name].report(source=rec.source, fps=rec.fps, wall_s=spent[name] or None)
        rep.setdefault("truth", None)
        rep["params"] = used[name].to_dict()
        rep["recorded_params"] = p is None
        out[name] = {"reorientations": reorient[name], "report": rep}
    return out


def _timed(gen: Iterator[Any], spent: dict[str, float], key: str) -> Iterator[Any]:
    """``gen``, adding the time spent producing each item to ``spent[key]``."""
    while True:
        t0 = time.perf_counter()
        try:
            item = next(gen)
        except StopIteration:
            return
        finally:
            spent[key] += time.perf_counter() - t0
        yield item


def format_compare_md(cmp: dict[str, Any], top: int = 5, max_rows: int | None = None) -> str:
    """Markdown of :func:`compare`: the changed parameters, both tables, the differing frames
    (all of them, or the first ``max_rows``)."""
    lines = [f"# Comparison on {cmp['recording']['path']}", ""]
    if cmp["params_changed"]:
        ch = ", ".join(f"{k} {v['a']} -> {v['b']}" for k, v in cmp["params_changed"].items())
        lines.append(f"Parameters changed (a -> b): {ch}.")
    else:
        lines.append("The two parameter sets are equal.")
    lines.append(
        f"{cmp['differing_frames']} of {cmp['frames']} frames differ in selection, tracking "
        "or motion."
    )
    for name in ("a", "b"):
        run = cmp[name]
        re_list = ", ".join(
            f"{r['t_rec']:.2f} s -> {id_text(r['tracked_id'])}" for r in run["reorientations"]
        )
        lines += [
            "",
            f"## Run {name}: {counted(len(run['reorientations']), 'reorientation')}"
            + (f" ({re_list})" if re_list else ""),
            "",
            *md_table(run["report"], top),
        ]
        if run["report"].get("truth") is not None:
            lines += ["", *truth_lines(run["report"]["truth"])]
    if cmp["differences"]:
        lines += [
            "",
            "## Differing frames",
            "",
            "| frame | t since the recording's start (s) | a: sel/tracked/motion | "
            "b: sel/tracked/motion |",
            "|---|---|---|---|",
        ]
        for d in cmp["differences"][:max_rows]:  # [:None]: every one
            a, b = d["a"], d["b"]
            lines.append(
                f"| {d['frame']} | {d['t_rec']:.2f} | {id_text(a['selected_id'])}/"
                f"{id_text(a['tracked_id'])}/{a['motion']} | {id_text(b['selected_id'])}/"
                f"{id_text(b['tracked_id'])}/{b['motion']} |"
            )
        if max_rows is not None and len(cmp["differences"]) > max_rows:
            lines.append(f"| ... | {len(cmp['differences']) - max_rows} more | | |")
    return "\n".join(lines) + "\n"
