"""``otelo report`` and ``otelo replay``: the command line of :mod:`app.recordings.report`.

``otelo report PATH.mcap [--params P.json] [--format md|json|csv|png|pdf|svg] [--plots DIR]
[--min-frames N] [--compare P.json|REC2.mcap] [--top N] [--output FILE]``; ``otelo replay
PATH.mcap [--json OUT] [--params P.json]``. Errors: one line on stderr, exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.argtypes import at_least_one, folder_error, output_error
from app.figure11 import (
    FORMATS,
    MIN_FRAMES,
    attention_figure,
    compare_figure,
    lock_on_figure,
    save,
)
from app.params_cli import names_hint
from app.progress import Progress
from tracker import FrameResult, ParamError, Params, RunMetrics
from tracker.metric import counted, truth_lines

from .report import (
    compare,
    format_compare_md,
    format_csv,
    format_md,
    md_table,
    recording_info,
    report,
)
from .rerun import Recording, RecordingError, iter_rerun, open_recording, same_result

__all__ = ["write_figures", "cmd_report", "cmd_replay", "add_parsers"]


# --- command line --------------------------------------------------------------------------------
@dataclass(frozen=True)
class ParamsFile:
    """A parameter file's fields, and how a message names it (``--params P.json``)."""

    label: str
    fields: dict[str, Any]


def _read_params(path: str, option: str = "--params") -> ParamsFile:
    """The fields of a JSON parameter file (``--params``, ``--compare P.json``), read and
    parsed before the recording is opened (a bad file is refused first,
    :meth:`tracker.Params.json_fields`, and each field against its range); ValueError naming
    ``option`` and the file (a new-user trial could not tell which of two files was wrong)."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ValueError(f"{option} {path}: cannot read it: {exc.strerror or exc}") from None
    try:
        data = Params.json_fields(text)
        Params.check_fields(data)  # each field in range (a rule between fields waits for _over)
    except ParamError as exc:
        raise ValueError(f"{option} {path}: {names_hint(str(exc))}") from None
    return ParamsFile(f"{option} {path}", data)


def _over(data: ParamsFile | None, rec: Recording) -> Params | None:
    """The recorded set with a parameter file's fields in place (None: no file): a partial
    file changes what it names, and keeps the recorded value of every other field (it
    filled them from the defaults, so that a file naming only ``a1`` also undid every other
    field the session had tuned). ValueError naming the file if the set breaks a rule."""
    if data is None:
        return None
    try:
        return Params.from_dict(data.fields, base=rec.initial_params)
    except ParamError as exc:
        raise ValueError(f"{data.label}: {exc}") from None


def _is_mcap(path: str) -> bool:
    """Whether ``--compare`` names a recording (else a parameter file)."""
    return str(path).endswith(".mcap")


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


def write_figures(
    results: list[FrameResult],
    rep: dict[str, Any],
    directory: str | Path,
    stem: str,
    *,
    fmt: str = "png",
    min_frames: int = MIN_FRAMES,
) -> list[Path]:
    """Figure 11 and the lock-on table of one run, as ``DIR/STEM-figure11.FMT`` and
    ``DIR/STEM-lock-on.FMT``."""
    mode = {"as_recorded": "as recorded", "rerun": "re-run"}.get(rep.get("mode"), "as recorded")
    title = f"{stem}: attention function (eq. 11), {mode}"
    fig = attention_figure(results, title=title, min_frames=min_frames)
    table = lock_on_figure(rep, title=f"{stem}: lock-on rate per target (eq. 15)")
    return [
        save(fig, Path(directory) / f"{stem}-figure11", fmt),
        save(table, Path(directory) / f"{stem}-lock-on", fmt),
    ]


def _formats(fmt: str, plots: str | None) -> tuple[str, str]:
    """(text format, figure format) of ``--format``: md, json, csv, or a figure format (the
    text is then markdown; it needs ``--plots``)."""
    if fmt in FORMATS:
        if not plots:
            raise ValueError(f"--format {fmt} is a figure format: it needs --plots DIR")
        return "md", fmt
    if fmt not in ("md", "json", "csv"):
        raise ValueError(f"--format must be md, json, csv, png, pdf or svg; got {fmt!r}")
    return fmt, "png"


def _compare_cmd(
    ns: argparse.Namespace,
    rec: Recording,
    params: Params | None,
    other_file: ParamsFile | None,
    text_fmt: str,
    fig_fmt: str,
) -> None:
    """``--compare P.json`` (both runs re-run) or ``--compare REC2.mcap`` (both as recorded)."""
    plots = getattr(ns, "plots", None)
    min_frames = int(getattr(ns, "min_frames", MIN_FRAMES))
    if _is_mcap(ns.compare):
        other = open_recording(ns.compare)
        (rep_a, res_a), (rep_b, res_b) = report(rec, params), report(other, params)
        cmp = {"a": rep_a, "b": rep_b}
        labels = [rec.path.name, other.path.name]
        text = json.dumps(cmp, indent=2) + "\n"
        if text_fmt != "json":
            text = format_md(rep_a, int(ns.top)) + "\n" + format_md(rep_b, int(ns.top))
    else:
        runs: dict[str, list[FrameResult]] = {}
        other_params = _over(other_file, rec)
        cmp = compare(rec, params, other_params, results=runs if plots else None)
        res_a, res_b = runs.get("a", []), runs.get("b", [])
        labels = ["a: " + ("--params" if params else "recorded set"), "b: " + str(ns.compare)]
        text = json.dumps(cmp, indent=2) + "\n" if text_fmt == "json" else format_compare_md(cmp)
    _emit(text, getattr(ns, "output", None))
    if plots:
        fig = compare_figure([res_a, res_b], labels, min_frames=min_frames)
        out = save(fig, Path(plots) / f"{rec.path.stem}-compare", fig_fmt)
        print(f"figure written to {out}", file=sys.stderr)


def cmd_report(ns: argparse.Namespace) -> int:
    """``otelo report PATH.mcap [--params P.json] [--format md|json|csv|png|pdf|svg]
    [--plots DIR] [--min-frames N] [--compare P.json|REC2.mcap] [--top N] [--output FILE]``;
    errors: one line, exit status 2."""
    top = int(getattr(ns, "top", 5))
    output = getattr(ns, "output", None)
    plots = getattr(ns, "plots", None)
    bad = output_error("--output", output) or folder_error("--plots", plots)
    if bad:  # before the re-run: a report is not lost at its end, nor written over a recording
        return _fail("report", bad)
    try:
        text_fmt, fig_fmt = _formats(getattr(ns, "format", "md") or "md", plots)
        data = _read_params(ns.params) if getattr(ns, "params", None) else None
        against = getattr(ns, "compare", None)
        other = _read_params(against, "--compare") if against and not _is_mcap(against) else None
        rec = _open(ns)
        params = _over(data, rec)
        if against:
            _compare_cmd(ns, rec, params, other, text_fmt, fig_fmt)
            return 0
        bar = Progress("report", getattr(ns, "progress", None), min_total=200)
        rep, results = report(rec, params, progress=bar)
        if text_fmt == "json":
            text = json.dumps(rep, indent=2) + "\n"
        elif text_fmt == "csv":
            text = format_csv(rep)
        else:
            text = format_md(rep, top)
        _emit(text, output)
        if plots:
            min_frames = int(getattr(ns, "min_frames", MIN_FRAMES))
            for out in write_figures(
                results, rep, plots, rec.path.stem, fmt=fig_fmt, min_frames=min_frames
            ):
                print(f"figure written to {out}", file=sys.stderr)
        return 0
    except (RecordingError, ParamError, ValueError, OSError) as exc:
        return _fail("report", str(exc))


def cmd_replay(ns: argparse.Namespace) -> int:
    """``otelo replay PATH.mcap --json OUT [--params P.json]``: re-run, check, write the report.

    With the recorded parameters the re-run is checked against the recorded results (the
    report's ``reproduced``); a difference is reported on stderr but is not an error.
    """
    bad = output_error("--json", getattr(ns, "json", None))
    if bad:
        return _fail("replay", bad)
    try:
        data = _read_params(ns.params) if getattr(ns, "params", None) else None
        rec = _open(ns)
        params = _over(data, rec)
        bar = Progress("replay", getattr(ns, "progress", None), min_total=200)
        used = params if params is not None else rec.initial_params
        metrics = RunMetrics(test_window=used.test_window)
        n_same, first = 0, None
        t0 = time.perf_counter()
        for f, res in iter_rerun(rec, params, progress=bar):
            metrics.update(res, f.truth)
            if params is None and first is None:
                if same_result(f.result, res):
                    n_same += 1
                else:
                    first = int(f.result["frame"])
        rep = metrics.report(source=rec.source, fps=rec.fps, wall_s=time.perf_counter() - t0)
        rep.setdefault("truth", None)
        rep["mode"] = "rerun"
        rep["recording"] = recording_info(rec)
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
        turns = counted(rep["reorientations"], "reorientation")
        print(
            f"replay of {rec.path}: {rep['frames']} frames, {rep['duration_s']:.1f} s, "
            f"{rep['pairs_per_s']:.0f} pairs/s, {turns}{same}"
        )
        print("\n".join(md_table(rep, 5)))
        if rep["truth"] is not None:
            print("\n".join(truth_lines(rep["truth"])))
        if out:
            print(f"report written to {out}")
        return 0
    except (RecordingError, ParamError, ValueError, OSError) as exc:
        return _fail("replay", str(exc))


def add_parsers(subparsers: Any) -> None:
    """Add ``report`` and ``replay`` to an argparse subparsers object (``func`` is set)."""
    r = subparsers.add_parser("report", help="per-target table and plots of a recording")
    r.add_argument("path", help="recording (.mcap)")
    r.add_argument(
        "--params",
        help="re-run with this JSON parameter set instead of as recorded (fields it leaves "
        "out keep their recorded values)",
    )
    r.add_argument(
        "--format",
        choices=["md", "json", "csv", *FORMATS],
        default="md",
        help="text report (md, json, csv) or, with --plots, the figures' format (text: md)",
    )
    r.add_argument("--plots", metavar="DIR", help="write Figure 11 and the lock-on table here")
    r.add_argument(
        "--min-frames",
        type=at_least_one,
        default=MIN_FRAMES,
        help="plot every target detected in at least this many frames (default %(default)s)",
    )
    r.add_argument(
        "--compare",
        metavar="P.json|REC2.mcap",
        help="a parameter set: re-run under the recorded (or --params) set and this one (its "
        "fields over the recorded ones); a recording: both as recorded. With --plots, both "
        "runs' curves side by side",
    )
    r.add_argument(
        "--top",
        type=at_least_one,
        default=5,
        help="targets in the table (md; default %(default)s)",
    )
    r.add_argument("-o", "--output", help="write the report here instead of stdout")
    r.set_defaults(func=cmd_report)
    p = subparsers.add_parser("replay", help="re-run the tracker on a recording and report")
    p.add_argument("path", help="recording (.mcap)")
    p.add_argument("--json", metavar="OUT", help="write the JSON report here")
    p.add_argument(
        "--params",
        help="JSON parameter set (default: the recorded ones; fields it leaves out keep their "
        "recorded values)",
    )
    p.set_defaults(func=cmd_replay)
