"""Reports of a recording: the paper's per-target table, attention plots, comparisons.

``otelo report PATH.mcap`` gives the figures of the run as it was recorded (the recorded
results, counted by :class:`tracker.RunMetrics`); with ``--params P.json`` the tracker is
re-run on the recorded pairs under another parameter set. ``otelo replay PATH.mcap --json
OUT`` re-runs with the recorded parameters, checks that the recorded results are reproduced
and writes the report. The JSON report has the fields of ``otelo run --json`` (``truth`` is
null: a recording has no ground truth) plus ``mode``, ``recording`` and ``params``.

``--plots DIR`` draws the attention plots of the paper's Figure 11 (six stacked time series
for the most tracked targets: interest value, then the density, #pix, velocity, timer and
disparity terms of eq. 11; reorientations as vertical lines) with OpenCV.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tracker import FrameResult, ParamError, Params, RunMetrics
from tracker.metric import TARGET_FIELDS, table_rows

from .progress import Progress
from .replay import (
    Recording,
    RecordingError,
    iter_rerun,
    open_recording,
    result_from_dict,
    same_result,
)

__all__ = [
    "Progress",
    "report",
    "report_of_results",
    "format_md",
    "format_csv",
    "plot_attention",
    "figure_size",
    "compare",
    "format_compare_md",
    "cmd_report",
    "cmd_replay",
    "add_parsers",
    "PANELS",
]


PANELS = (
    ("a) Interest value I(i)", None),
    ("b) Density term", "density"),
    ("c) Number of moving pixels term", "npix"),
    ("d) Velocity magnitude term", "velocity"),
    ("e) Timer term", "timer"),
    ("f) Binocular disparity term", "disparity"),
)
"""The panels of Figure 11, top to bottom: title and the key of ``Target.terms`` (None:
the interest value, eq. 11)."""

_COLOURS = [(200, 90, 20), (30, 30, 220), (40, 160, 40), (160, 40, 160), (0, 150, 200)]  # BGR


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


def _recording_info(rec: Recording) -> dict[str, Any]:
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
            metrics.update(res, None)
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
        for _f, res in iter_rerun(rec, params, progress=progress):
            metrics.update(res, None)
            kept.append(_light(res))
        wall_s = time.perf_counter() - t0
    rep = metrics.report(source=rec.source, fps=rec.fps, wall_s=wall_s)
    rep["truth"] = None
    rep["mode"] = mode
    rep["recording"] = _recording_info(rec)
    rep["params"] = used.to_dict()
    return rep, kept


_NO_XY = np.zeros((0, 2))
_NO_I = np.zeros(0, np.int32)


def _light(res: FrameResult) -> FrameResult:
    """The result without its moving elements (kept for plots of long recordings)."""
    return dataclasses.replace(res, moving_xy=_NO_XY, moving_weight=_NO_I, moving_target=_NO_I)


def _md_table(rep: dict[str, Any], top: int) -> list[str]:
    head, rows = table_rows(rep, top)
    if not rows:
        return ["no target detected"]
    out = ["| | " + " | ".join(head[1:]) + " |", "|---|" + "---|" * (len(head) - 1)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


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
        f"{rate} pairs/s, {rep['reorientations']} reorientations.",
    ]
    if r.get("recovered"):
        lines.append(f"Recovered from an unfinished file: {r.get('lost')}.")
    lines += ["", *_md_table(rep, top), ""]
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


# --- Figure 11 ------------------------------------------------------------------------------------
_FIG_W = 1200
_PANEL_H = 150
_TOP, _BOTTOM, _LEFT, _RIGHT, _GAP = 44, 44, 96, 20, 10


def figure_size(width: int = _FIG_W, panel_height: int = _PANEL_H) -> tuple[int, int]:
    """(width, height) in pixels of :func:`plot_attention`'s figure."""
    return width, _TOP + len(PANELS) * panel_height + _BOTTOM


def _top_targets(results: list[FrameResult], n: int) -> list[int]:
    tracked: dict[int, int] = {}
    seen: dict[int, int] = {}
    for res in results:
        if res.tracked_id is not None and res.motion in ("saccade", "smooth_pursuit"):
            tracked[res.tracked_id] = tracked.get(res.tracked_id, 0) + 1
        for tg in res.targets:
            seen[tg.id] = seen.get(tg.id, 0) + 1
    order = sorted(seen, key=lambda i: (-tracked.get(i, 0), -seen[i], i))
    return order[:n]


def plot_attention(
    results: list[FrameResult],
    path: str | Path,
    *,
    targets: list[int] | None = None,
    top: int = 3,
    t_range: tuple[float, float] | None = None,
    width: int = _FIG_W,
    panel_height: int = _PANEL_H,
    title: str = "",
) -> Path:
    """Draw the attention plots of the paper's Figure 11 as a PNG (OpenCV, no matplotlib).

    Six stacked time series for ``targets`` (default: the ``top`` most tracked): a) the
    interest value I(i) of eq. 11, then its weighted terms b) density, c) #pix, d) velocity,
    e) timer, f) disparity. Reorientations are vertical red lines. A target absent from a
    frame leaves a gap. The figure is :func:`figure_size` pixels.
    """
    if width < 300 or panel_height < 40:
        raise ValueError("the figure needs width >= 300 and panel_height >= 40")
    ids = list(targets) if targets is not None else _top_targets(results, top)
    if t_range is not None:
        results = [r for r in results if t_range[0] <= r.t <= t_range[1]]
    w, h = figure_size(width, panel_height)
    img = np.full((h, w, 3), 255, np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    ts = np.array([r.t for r in results], float)
    t0, t1 = (float(ts[0]), float(ts[-1])) if ts.size else (0.0, 1.0)
    if t1 <= t0:
        t1 = t0 + 1.0
    x0, x1 = _LEFT, w - _RIGHT

    def xpix(t: float) -> int:
        return int(round(x0 + (t - t0) / (t1 - t0) * (x1 - x0)))

    head = title or "Attention function (eq. 11) per target"
    cv2.putText(img, head, (x0, 18), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    lx = x0
    for k, tid in enumerate(ids):
        col = _COLOURS[k % len(_COLOURS)]
        cv2.line(img, (lx, 32), (lx + 24, 32), col, 2, cv2.LINE_AA)
        cv2.putText(img, f"Target {tid}", (lx + 30, 36), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        lx += 120
    cv2.line(img, (lx, 32), (lx + 24, 32), (0, 0, 230), 1)
    cv2.putText(img, "reorientation", (lx + 30, 36), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    reorient = [r.t for r in results if r.reorientation]
    for p, (label, key) in enumerate(PANELS):
        y0 = _TOP + p * panel_height + _GAP
        y1 = _TOP + (p + 1) * panel_height - _GAP
        series = {}
        for tid in ids:
            vals = np.full(len(results), np.nan)
            for i, res in enumerate(results):
                tg = res.target(tid)
                if tg is not None:
                    vals[i] = tg.interest if key is None else tg.terms.get(key, np.nan)
            series[tid] = vals
        allv = np.concatenate([v[np.isfinite(v)] for v in series.values()] + [np.zeros(1)])
        lo, hi = float(allv.min()), float(allv.max())
        if hi - lo < 1e-9:
            lo, hi = lo - 0.5, hi + 0.5
        pad = 0.05 * (hi - lo)
        lo, hi = lo - pad, hi + pad

        def ypix(v: float, lo: float = lo, hi: float = hi, y0: int = y0, y1: int = y1) -> int:
            return int(round(y1 - (v - lo) / (hi - lo) * (y1 - y0)))

        cv2.rectangle(img, (x0, y0), (x1, y1), (120, 120, 120), 1)
        if lo < 0 < hi:
            cv2.line(img, (x0, ypix(0.0)), (x1, ypix(0.0)), (215, 215, 215), 1)
        for t in reorient:
            cv2.line(img, (xpix(t), y0), (xpix(t), y1), (0, 0, 230), 1)
        for k, tid in enumerate(ids):
            vals = series[tid]
            ok = np.isfinite(vals)
            # polylines over runs of consecutive frames where the target exists
            edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
            for a, b in zip(edges[::2], edges[1::2], strict=True):
                pts = np.array(
                    [[xpix(ts[i]), ypix(vals[i])] for i in range(a, b)], np.int32
                ).reshape(-1, 1, 2)
                if b - a == 1:
                    cv2.circle(img, tuple(pts[0, 0]), 1, _COLOURS[k % len(_COLOURS)], -1)
                else:
                    cv2.polylines(img, [pts], False, _COLOURS[k % len(_COLOURS)], 1, cv2.LINE_AA)
        cv2.putText(img, label, (x0 + 6, y0 + 14), font, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
        for v in (hi - pad, lo + pad):
            cv2.putText(img, f"{v:.3g}", (6, ypix(v) + 4), font, 0.38, (60, 60, 60), 1, cv2.LINE_AA)
    # time axis
    yb = _TOP + len(PANELS) * panel_height - _GAP
    span = t1 - t0
    step = next(
        s for s in (0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 30, 60, 120, 300, 600, 1e9) if span / s <= 12
    )
    tick = np.ceil(t0 / step) * step
    while tick <= t1 + 1e-9:
        x = xpix(tick)
        cv2.line(img, (x, yb), (x, yb + 5), (60, 60, 60), 1)
        cv2.putText(img, f"{tick:g}", (x - 10, yb + 20), font, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
        tick += step
    cv2.putText(img, "t (s)", (x1 - 40, h - 6), font, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), img):
        raise OSError(f"cannot write {out}")
    return out


# --- comparison ----------------------------------------------------------------------------------
def compare(
    rec: Recording,
    params_a: Params | None,
    params_b: Params | None,
    *,
    progress: Callable[[int, int | None], None] | None = None,
) -> dict[str, Any]:
    """Re-run a recording under two parameter sets (None: the recorded ones) and compare.

    Returns ``frames``, ``differing_frames`` and ``differences`` (each frame where the
    selected or tracked target or the motion differs: ``seq``, ``frame``, ``t``, and per run
    ``selected_id``, ``tracked_id``, ``motion``), and per run (``a``, ``b``) its
    ``reorientations`` and its ``report`` (the per-target lock-on table). Target ids are each
    run's own: equal behaviour under different ids shows as a difference. Both runs are open
    loop on the recorded images (see :func:`report`); they are read side by side.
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
    for (_fa, a), (_fb, b) in zip(runs["a"], runs["b"], strict=True):
        for name, res in (("a", a), ("b", b)):
            metrics[name].update(res, None)
            if res.reorientation:
                reorient[name].append(
                    {"frame": res.frame, "t": res.t, "tracked_id": res.tracked_id}
                )
        ka = (a.selected_id, a.tracked_id, a.motion)
        kb = (b.selected_id, b.tracked_id, b.motion)
        if ka != kb:
            diffs.append(
                {
                    "seq": n,
                    "frame": a.frame,
                    "t": a.t,
                    "a": dict(zip(("selected_id", "tracked_id", "motion"), ka, strict=True)),
                    "b": dict(zip(("selected_id", "tracked_id", "motion"), kb, strict=True)),
                }
            )
        n += 1
    out: dict[str, Any] = {"recording": _recording_info(rec), "frames": n}
    out["differing_frames"] = len(diffs)
    pa, pb = used["a"].to_dict(), used["b"].to_dict()
    out["params_changed"] = {k: {"a": pa[k], "b": v} for k, v in pb.items() if pa[k] != v}
    out["differences"] = diffs
    for name, p in (("a", params_a), ("b", params_b)):
        rep = metrics[name].report(source=rec.source, fps=rec.fps, wall_s=spent[name] or None)
        rep["truth"] = None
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


def format_compare_md(cmp: dict[str, Any], top: int = 5, max_rows: int = 40) -> str:
    """Markdown of :func:`compare`: the changed parameters, both tables, the differing frames."""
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
        re_list = ", ".join(f"{r['t']:.2f} s -> {r['tracked_id']}" for r in run["reorientations"])
        lines += [
            "",
            f"## Run {name}: {len(run['reorientations'])} reorientations"
            + (f" ({re_list})" if re_list else ""),
            "",
            *_md_table(run["report"], top),
        ]
    if cmp["differences"]:
        lines += [
            "",
            "## Differing frames",
            "",
            "| frame | t (s) | a: sel/tracked/motion | b: sel/tracked/motion |",
            "|---|---|---|---|",
        ]
        for d in cmp["differences"][:max_rows]:
            a, b = d["a"], d["b"]
            lines.append(
                f"| {d['frame']} | {d['t']:.2f} | {a['selected_id']}/{a['tracked_id']}/"
                f"{a['motion']} | {b['selected_id']}/{b['tracked_id']}/{b['motion']} |"
            )
        if len(cmp["differences"]) > max_rows:
            lines.append(f"| ... | {len(cmp['differences']) - max_rows} more | | |")
    return "\n".join(lines) + "\n"


# --- command line --------------------------------------------------------------------------------
def _load_params(path: str) -> Params:
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ParamError("params", f"cannot read {path}: {exc.strerror or exc}") from None
    return Params.from_json(text)


def _fail(cmd: str, msg: str) -> int:
    print(f"otelo {cmd}: {' '.join(str(msg).split())}", file=sys.stderr)
    return 2


def _open(ns: argparse.Namespace) -> Recording:
    rec = open_recording(ns.path)
    if rec.recovered:
        print(f"warning: {rec.summary()}", file=sys.stderr)
    return rec


def _emit(text: str, output: str | None) -> None:
    if output:
        Path(output).write_text(text)
    else:
        sys.stdout.write(text)


def cmd_report(ns: argparse.Namespace) -> int:
    """``otelo report PATH.mcap [--params P.json] [--format md|json|csv] [--plots DIR]
    [--compare P.json] [--top N] [--output FILE]``; errors: one line, exit status 2."""
    fmt = getattr(ns, "format", "md") or "md"
    top = int(getattr(ns, "top", 5) or 5)
    output = getattr(ns, "output", None)
    try:
        if fmt not in ("md", "json", "csv"):
            raise ValueError(f"--format must be md, json or csv; got {fmt!r}")
        params = _load_params(ns.params) if getattr(ns, "params", None) else None
        other = _load_params(ns.compare) if getattr(ns, "compare", None) else None
        rec = _open(ns)
        bar = Progress("report", getattr(ns, "progress", None), min_total=200)
        if other is not None:
            cmp = compare(rec, params, other, progress=bar)
            text = json.dumps(cmp, indent=2) + "\n" if fmt == "json" else format_compare_md(cmp)
            _emit(text, output)
            return 0
        rep, results = report(rec, params, progress=bar)
        if fmt == "json":
            text = json.dumps(rep, indent=2) + "\n"
        elif fmt == "csv":
            text = format_csv(rep)
        else:
            text = format_md(rep, top)
        _emit(text, output)
        if getattr(ns, "plots", None):
            png = plot_attention(
                results,
                Path(ns.plots) / f"{rec.path.stem}-attention.png",
                title=f"{rec.path.name}: attention function (eq. 11), {rep['mode']}",
            )
            print(f"plot written to {png}", file=sys.stderr)
        return 0
    except (RecordingError, ParamError, ValueError, OSError) as exc:
        return _fail("report", str(exc))


def cmd_replay(ns: argparse.Namespace) -> int:
    """``otelo replay PATH.mcap --json OUT [--params P.json]``: re-run, check, write the report.

    With the recorded parameters the re-run is checked against the recorded results (the
    report's ``reproduced``); a difference is reported on stderr but is not an error.
    """
    try:
        params = _load_params(ns.params) if getattr(ns, "params", None) else None
        rec = _open(ns)
        bar = Progress("replay", getattr(ns, "progress", None), min_total=200)
        used = params if params is not None else rec.initial_params
        metrics = RunMetrics(test_window=used.test_window)
        n_same, first = 0, None
        t0 = time.perf_counter()
        for f, res in iter_rerun(rec, params, progress=bar):
            metrics.update(res, None)
            if params is None and first is None:
                if same_result(f.result, res):
                    n_same += 1
                else:
                    first = int(f.result["frame"])
        rep = metrics.report(source=rec.source, fps=rec.fps, wall_s=time.perf_counter() - t0)
        rep["truth"] = None
        rep["mode"] = "rerun"
        rep["recording"] = _recording_info(rec)
        rep["params"] = used.to_dict()
        if params is None:
            rep["reproduced"] = {
                "frames": n_same,
                "identical": first is None,
                "first_difference": first,
            }
            if first is not None:
                print(
                    f"otelo replay: the re-run differs from the recording from frame {first} "
                    f"(did the recording start with a fresh tracker?)",
                    file=sys.stderr,
                )
        else:
            rep["reproduced"] = None
        out = getattr(ns, "json", None)
        if out:
            Path(out).write_text(json.dumps(rep, indent=2) + "\n")
        same = ""
        if rep["reproduced"] is not None:
            same = (
                ", recorded results reproduced"
                if rep["reproduced"]["identical"]
                else (", recorded results NOT reproduced")
            )
        print(
            f"replay of {rec.path}: {rep['frames']} frames, {rep['duration_s']:.1f} s, "
            f"{rep['pairs_per_s']:.0f} pairs/s, {rep['reorientations']} reorientations{same}"
        )
        print("\n".join(_md_table(rep, 5)))
        if out:
            print(f"report written to {out}")
        return 0
    except (RecordingError, ParamError, ValueError, OSError) as exc:
        return _fail("replay", str(exc))


def add_parsers(subparsers: Any) -> None:
    """Add ``report`` and ``replay`` to an argparse subparsers object (``func`` is set)."""
    r = subparsers.add_parser("report", help="per-target table and plots of a recording")
    r.add_argument("path", help="recording (.mcap)")
    r.add_argument("--params", help="re-run with this JSON parameter set instead of as recorded")
    r.add_argument("--format", choices=["md", "json", "csv"], default="md")
    r.add_argument("--plots", metavar="DIR", help="write the Figure 11 attention plots here")
    r.add_argument(
        "--compare",
        metavar="P.json",
        help="re-run under the recorded (or --params) set and this one; compare them",
    )
    r.add_argument("--top", type=int, default=5, help="targets in the table (md)")
    r.add_argument("-o", "--output", help="write the report here instead of stdout")
    r.set_defaults(func=cmd_report)
    p = subparsers.add_parser("replay", help="re-run the tracker on a recording and report")
    p.add_argument("path", help="recording (.mcap)")
    p.add_argument("--json", metavar="OUT", help="write the JSON report here")
    p.add_argument("--params", help="JSON parameter set (default: the recorded ones)")
    p.set_defaults(func=cmd_replay)
