"""Recording to MCAP, recovery of cut files, replay, reports (app.recordings)."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader

from app.headless import RunOptions, run_scenario, run_source
from app.loop import ThreadRunner as Runner
from app.recordings import (
    Recorder,
    RecordingError,
    RecordingPathError,
    ReplaySource,
    comparable,
    default_path,
    open_recording,
    reproduces,
    rerun,
    result_from_dict,
    unused_path,
)
from app.recordings.report import (
    compare,
    format_compare_md,
    format_csv,
    format_md,
    report,
)
from app.recordings.report_cli import add_parsers
from app.recordings.truth import truth_from_message, truth_message
from tests.chromium import ARTIFACTS
from tracker import Params
from tracker.sim import Simulator

ROOT = Path(__file__).resolve().parents[1]
CHANGE_AT = 200  # frame before which the parameters change
STATIC_AT = 330  # frame before which the operator forces static search


class Run:
    """The recorded run of the module (20 s of scenario B at 25 fps, seed 1)."""

    path: Path
    report: dict
    images: list[tuple[np.ndarray, np.ndarray]]
    results: list[dict]
    record_s: list[float]
    step_ms: list[float]
    truths: list


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    out = Run()
    out.path = tmp_path_factory.mktemp("rec") / "b.mcap"
    params = Params.preset("25fps")
    runner = Runner(Simulator("B", fps=25, duration=20, seed=1), params=params)
    changed = params.replace(a3=0.6, min_occurrences=6)
    out.images, out.results, out.record_s, out.step_ms, out.truths = [], [], [], [], []
    with Recorder(
        out.path,
        source="sim:B",
        scenario="B",
        seed=1,
        fps=25.0,
        params=params,
        extra={"speed_scale": 1.0, "source": "overridden?"},
    ) as rec:
        inner = rec.record

        def timed(frame, result, **kw):
            t0 = time.perf_counter()
            ok = inner(frame, result, **kw)
            out.record_s.append(time.perf_counter() - t0)
            return ok

        rec.record = timed  # type: ignore[method-assign]
        rec.attach(runner)

        def events(snap) -> None:
            out.images.append((snap.frame.dominant.copy(), snap.frame.nondominant.copy()))
            out.results.append(snap.result.to_dict(moving=True))
            out.step_ms.append(snap.process_ms)
            out.truths.append(snap.frame.truth)
            if snap.result.frame == CHANGE_AT - 1:  # as a console does, between two frames
                with runner.locked():
                    runner.set_params(changed)
                    rec.params_changed(changed)
            if snap.result.frame == STATIC_AT - 1:
                with runner.locked():
                    runner.tracker.force_static_search()
                    rec.operator("static-search")
                rec.operator("pause", note="informational")

        runner.add_listener(events)
        metrics = runner.run()
    out.report = metrics.report(source="sim:B", fps=25.0)
    return out


def _targets(rep: dict) -> dict[int, dict]:
    return {t["id"]: t for t in rep["targets"]}


def test_report_of_the_recording_equals_the_runs_own(run: Run) -> None:
    rec = open_recording(run.path)
    assert rec.n_frames == 500 and not rec.recovered
    own = _targets(run.report)
    assert sum(t["tracked_frames"] for t in own.values()) > 300  # something was tracked
    as_rec, _ = report(rec)
    re_run, _ = report(rec, rec.initial_params.replace())  # fixed set: ignores the change
    replayed, _ = report(rec, replay=True)
    assert _targets(as_rec) == own
    assert as_rec["reorientations"] == run.report["reorientations"]
    assert as_rec["frames"] == 500
    # the simulator's truth was recorded: the truth figures are the live run's, to the bit
    assert as_rec["truth"] == run.report["truth"] and as_rec["truth"]["tracked_frames"] > 300
    assert any(t["correct_registration_pairs"] > 0 for t in own.values())
    assert replayed["mode"] == "rerun" and _targets(replayed) == own
    assert replayed["truth"] == run.report["truth"]
    assert _targets(re_run) != own  # the recorded parameter change matters
    assert re_run["truth"] != run.report["truth"]  # and the re-run is scored on the truth


def test_rerun_reproduces_the_recorded_results_exactly(run: Run) -> None:
    rec = open_recording(run.path)
    assert [e.kind for e in rec.events] == ["params", "operator", "operator"]
    assert rec.params_changes[1].frame == CHANGE_AT
    assert rec.operator_actions[0].frame == STATIC_AT
    first = rerun(rec)
    second = rerun(rec)
    assert len(first) == 500
    assert reproduces(rec, first) == (500, None)
    assert [comparable(r.to_dict(moving=True)) for r in first] == [
        comparable(r.to_dict(moving=True)) for r in second
    ]
    # without the recorded static search the run differs from that frame on
    no_ops = rerun(rec, operator=False)
    assert reproduces(rec, no_ops)[1] == STATIC_AT
    # the runner's own loop on a ReplaySource: same until the first recorded change
    runner = Runner(ReplaySource(rec), params=rec.initial_params)
    runner.run()
    assert runner.frames_done == 500
    last = runner.latest().frame.truth  # the replayed frame carries the recorded truth
    assert np.array_equal(last.labels_dom, run.truths[-1].labels_dom)
    assert runner.metrics.report(source="replay", fps=25.0)["truth"]["tracked_frames"] > 300


def test_the_simulators_truth_round_trips_through_its_message() -> None:
    """The person of scenario C (many parts, some hidden): the decoded truth's labels, parts
    and true disparities are the live truth's, exactly (JSON keeps every digit)."""
    sim = Simulator("C", fps=25, duration=4, seed=3)
    checked, labelled = 0, 0
    for _ in range(60):
        frame = sim.grab()
        if frame is None:
            break
        live = frame.truth
        back = truth_from_message(json.dumps(truth_message(live, frame.t)).encode())
        assert np.array_equal(back.labels_dom, live.labels_dom)
        assert np.array_equal(back.labels_nondom, live.labels_nondom)
        assert back.parts == live.parts
        labelled += int((live.labels_dom > 0).sum() + (live.labels_nondom > 0).sum())
        h, w = live.labels_dom.shape
        for y in range(0, h, 7):
            for x in range(0, w, 7):
                assert back.true_disparity(x + 0.3, y) == live.true_disparity(x + 0.3, y)
                checked += live.true_disparity(x + 0.3, y) is not None
    assert checked > 60 * 300  # nearly every grid point has a disparity
    assert len(live.parts) > 5 and labelled > 60 * 200  # the parts were in view


def test_a_replayed_simulator_run_gives_the_live_runs_truth(tmp_path: Path) -> None:
    """``otelo run --source replay:X`` re-runs a recording of ``otelo run --record`` with its
    own parameters and scores it on the recorded truth: the live run's truth figures."""
    path = tmp_path / "a.mcap"
    preset = Params.preset("25fps")  # not the built-in defaults: a --set must keep it
    live = run_scenario("A", duration=8, seed=4, record=path, params=preset, progress=False)
    again = run_source(f"replay:{path}", progress=False)
    assert live["truth"]["tracked_frames"] > 100
    assert again["truth"] == live["truth"]
    assert again["params"] == live["params"]
    # --set changes the recording's own set, one field; on Params() it had replaced the set
    changed = run_source(f"replay:{path}", options=RunOptions(sets={"a3": "0.6"}), progress=False)
    assert changed["params"] == {**live["params"], "a3": 0.6}


def _record_sim(path: Path, frames: int, truth: bool = True) -> None:
    """``frames`` frames of scenario A recorded, with or without the simulator's truth (as a
    camera's, or a file of before the truth was recorded)."""
    import dataclasses

    from tracker import Tracker

    sim = Simulator("A", fps=25, duration=frames / 25 + 1, seed=2)
    tracker = Tracker(Params())
    with Recorder(path, source="sim:A", scenario="A", seed=2, fps=25.0, params=Params()) as rec:
        for _ in range(frames):
            f = sim.grab()
            res = tracker.step(f.dominant, f.nondominant, head=f.head, t=f.t)
            sim.command(res.command)
            rec.record(f if truth else dataclasses.replace(f, truth=None), res)


def test_a_recording_without_truth_reports_none_and_a_bad_truth_says_where(
    tmp_path: Path, monkeypatch
) -> None:
    bare = tmp_path / "bare.mcap"
    _record_sim(bare, 30, truth=False)
    rec = open_recording(bare)
    assert "truth" not in rec.message_counts and rec.n_frames == 30
    rep, _ = report(rec)
    assert rep["truth"] is None and "truth:" not in format_md(rep)
    # a /truth message that cannot be read: one line naming the frame, not a traceback
    import app.recordings.writer as writer

    monkeypatch.setattr(writer, "truth_message", lambda truth, t: {"t": t, "planes": []})
    bad = tmp_path / "bad.mcap"
    _record_sim(bad, 5)
    with pytest.raises(RecordingError, match=r"frame 0: its /truth message cannot be read"):
        report(open_recording(bad))


def test_recorded_results_round_trip(run: Run) -> None:
    rec = open_recording(run.path)
    recorded = list(rec.results())
    assert [comparable(d) for d in recorded] == [comparable(d) for d in run.results]
    for d in recorded:
        assert result_from_dict(d).to_dict(moving=True) == d


def test_file_is_standard_mcap_with_foxglove_images(run: Run) -> None:
    with open(run.path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        images = {"/camera/dominant": [], "/camera/nondominant": []}
        session = params = operator = None
        n_params = n_ops = 0
        for schema, channel, msg in reader.iter_messages():
            if channel.topic in images:
                images[channel.topic].append(json.loads(msg.data))
            elif channel.topic == "/session":
                session = json.loads(msg.data)
            elif channel.topic == "/params":
                params, n_params = json.loads(msg.data), n_params + 1
            elif channel.topic == "/operator":
                operator, n_ops = json.loads(msg.data), n_ops + 1
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
    assert topics["/camera/dominant"] == "foxglove.RawImage"
    assert topics["/camera/nondominant"] == "foxglove.RawImage"
    assert topics["/tracker/result"] == "otelo.FrameResult/1"
    assert {"/head", "/params", "/operator", "/session"} <= set(topics)
    assert session["source"] == "sim:B" and session["scenario"] == "B" and session["seed"] == 1
    assert session["fps"] == 25.0 and session["image_size"] == [160, 120]
    assert session["speed_scale"] == 1.0  # extra metadata, which cannot replace source
    assert datetime.fromisoformat(session["start_time"]).tzinfo is not None
    assert session["version"]
    assert n_params == 2 and params["params"]["a3"] == 0.6 and params["frame"] == CHANGE_AT
    assert n_ops == 2 and operator["action"] == "pause"
    first = images["/camera/dominant"][7]
    assert first["encoding"] == "mono8" and first["step"] == first["width"] == 160
    assert first["timestamp"] == {"sec": 0, "nsec": 280_000_000}
    assert summary.statistics.message_start_time == 0
    assert summary.statistics.message_end_time == 19_960_000_000
    # the images round-trip exactly
    rec = open_recording(run.path)
    for f, (dom, nondom) in zip(rec.frames(), run.images, strict=True):
        assert f.dominant.dtype == np.uint8 and f.dominant.shape == (120, 160)
        assert np.array_equal(f.dominant, dom) and np.array_equal(f.nondominant, nondom)


def test_recording_is_compressed(run: Run) -> None:
    # the cost per frame is measured by `otelo bench --recording` (speed is a benchmark
    # figure, not a test: under CI load the timed assertion failed at 5.3 ms against 4 ms)
    per_frame = float(np.mean(run.record_s))
    step = float(np.mean(run.step_ms)) / 1e3
    print(f"record {1e3 * per_frame:.3f} ms/frame, tracker step {1e3 * step:.3f} ms")
    assert os.path.getsize(run.path) < 500 * 2 * 160 * 120 * 1.5  # compressed, not base64-bloat


_CHILD = r"""
import sys, time
from tracker import Params
from app.loop import ThreadRunner as Runner
from tracker.sim import Simulator
from app.recordings import Recorder
runner = Runner(Simulator("B", fps=25, duration=600, seed=1), params=Params.preset("25fps"),
                realtime=True, max_frames=None)
rec = Recorder(sys.argv[1], source="sim:B", scenario="B", seed=1, fps=25.0,
               params=runner.tracker.params)
rec.attach(runner)
runner.add_listener(lambda s: print(s.result.frame, flush=True))
print("start", flush=True)
runner.start()
time.sleep(60)
"""


def test_sigkill_loses_at_most_a_second(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen(
        [sys.executable, "-c", _CHILD, str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=ROOT,
        env=env,
        text=True,
    )
    try:
        assert child.stdout.readline().strip() == "start"
        time.sleep(3.0)
        child.send_signal(signal.SIGKILL)
        out, _ = child.communicate(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
    done = [int(x) for x in out.split()]
    assert child.returncode == -signal.SIGKILL
    assert len(done) >= 40  # ~75 frames in 3 s at 25 fps
    processed = done[-1] + 1
    with pytest.raises(RecordingError, match="can be recovered"):
        open_recording(path, recover=False)
    rec = open_recording(path)
    assert rec.recovered and "frames kept" in rec.lost_note
    print(f"child processed {processed} frames, {rec.n_frames} recovered")
    # a chunk holds whole frames and reaches the OS when closed: at most the frame being
    # written is lost (the requirement is ~1 s, 25 frames)
    assert processed - 3 <= rec.n_frames <= processed + 1
    assert reproduces(rec) == (rec.n_frames, None)


def test_damaged_files_raise_one_line_errors(run: Run, tmp_path: Path) -> None:
    data = run.path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(RecordingError) as err:
        open_recording(cut, recover=False)
    assert "\n" not in str(err.value) and "can be recovered" in str(err.value)
    rec = open_recording(cut)
    assert rec.recovered and 200 < rec.n_frames < 300
    assert [f.index for f in rec.frames()] == list(range(rec.n_frames))
    flipped = bytearray(data)  # a finished file with one chunk damaged at 30%
    at = int(0.3 * len(data))
    flipped[at : at + 64] = bytes(b ^ 0x55 for b in flipped[at : at + 64])
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(flipped))
    with pytest.raises(RecordingError, match="damaged file.*can be recovered"):
        open_recording(damaged, recover=False)
    rec = open_recording(damaged)
    assert rec.recovered and rec.complete and 100 < rec.n_frames < 160
    assert sum(1 for _ in rec.frames()) == rec.n_frames
    cases = {
        "empty.mcap": b"",
        "garbage.mcap": os.urandom(5000),
        "header.mcap": data[:200],  # cut before the first complete chunk
        "magic.mcap": data[:5],
        "text.mcap": b"hello, this is not a recording\n" * 10,
    }
    for name, content in cases.items():
        p = tmp_path / name
        p.write_bytes(content)
        with pytest.raises(RecordingError) as err:
            open_recording(p)
        msg = str(err.value)
        assert "\n" not in msg and name in msg and len(msg) < 200, msg
    with pytest.raises(RecordingError, match="cannot read"):
        open_recording(tmp_path / "missing.mcap")


def _cli(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="otelo")
    add_parsers(ap.add_subparsers(dest="cmd"))
    return ap.parse_args(argv)


RUN_KEYS = {"source", "fps", "frames", "duration_s", "pairs_per_s", "reorientations", "stage_ms"}
TARGET_KEYS = {
    "id",
    "detected_frames",
    "registered_pairs",
    "correct_registration_pairs",
    "tracked_frames",
    "in_window_dominant",
    "in_window_nondominant",
    "lock_on_dominant",
    "lock_on_nondominant",
}


def test_cli_report_and_replay(run: Run, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    ns = _cli(["report", str(run.path), "--format", "json", "--plots", str(tmp_path / "p")])
    assert ns.func(ns) == 0
    captured = capsys.readouterr()
    rep = json.loads(captured.out)
    assert RUN_KEYS | {"targets", "truth"} <= set(rep) and rep["truth"] == run.report["truth"]
    assert set(rep["targets"][0]) == TARGET_KEYS
    assert _targets(rep) == _targets(run.report)
    assert rep["mode"] == "as_recorded" and set(rep["stage_ms"]) == set(run.report["stage_ms"])
    png = cv2.imread(str(tmp_path / "p" / "b-figure11.png"))
    assert png is not None and (png.shape[1], png.shape[0]) == (1100, 1300)  # 11 x 13 in
    assert (png < 128).any(axis=2).mean() > 0.01  # curves were drawn, not a blank page
    assert cv2.imread(str(tmp_path / "p" / "b-lock-on.png")) is not None
    ARTIFACTS.mkdir(parents=True, exist_ok=True)  # kept to be looked at
    for name in ("b-figure11.png", "b-lock-on.png"):
        shutil.copy(tmp_path / "p" / name, ARTIFACTS / f"report-{name}")

    out = tmp_path / "replay.json"
    ns = _cli(["replay", str(run.path), "--json", str(out)])
    assert ns.func(ns) == 0
    assert "reproduced" in capsys.readouterr().out
    rp = json.loads(out.read_text())
    assert RUN_KEYS | {"targets"} <= set(rp) and rp["pairs_per_s"] > 0
    assert rp["reproduced"] == {"frames": 500, "identical": True, "first_difference": None}
    assert _targets(rp) == _targets(run.report)

    ns = _cli(["report", str(run.path)])
    assert ns.func(ns) == 0
    md = capsys.readouterr().out
    top = max(run.report["targets"], key=lambda t: t["tracked_frames"])
    assert "| Target detection (frames) |" in md and f"Target {top['id']}" in md
    assert f"| Selected and tracked, N_t\\* (frames) | {top['tracked_frames']} |" in md
    assert "\\* N_t counts every frame" in md  # the asterisk's footnote

    ns = _cli(["report", str(run.path), "--format", "csv"])
    assert ns.func(ns) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split(",")[:2] == ["id", "detected_frames"]
    assert len(lines) == 1 + len(run.report["targets"])
    assert lines[1].startswith(f"{top['id']},{top['detected_frames']},{top['registered_pairs']},")

    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x00" * 100)
    for argv in (["report", str(bad)], ["replay", str(bad), "--json", str(out)]):
        ns = _cli(argv)
        assert ns.func(ns) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "not an MCAP file" in err
    (tmp_path / "p.json").write_text('{"a3": 99999}')
    ns = _cli(["report", str(run.path), "--params", str(tmp_path / "p.json")])
    assert ns.func(ns) == 2
    assert "a3" in capsys.readouterr().err
    for flag, value in [("--top", "0"), ("--min-frames", "-1")]:  # once taken silently
        with pytest.raises(SystemExit) as stop:
            _cli(["report", str(run.path), flag, value])
        assert stop.value.code == 2
        assert f"argument {flag}: must be >= 1; got {value}" in capsys.readouterr().err


def test_compare_two_parameter_sets(run: Run) -> None:
    rec = open_recording(run.path)
    other = rec.initial_params.replace(min_occurrences=3)
    runs: dict = {}
    cmp = compare(rec, None, other, results=runs)
    assert cmp["frames"] == 500 and cmp["params_changed"] == {"min_occurrences": {"a": 12, "b": 3}}
    assert 0 < cmp["differing_frames"] == len(cmp["differences"]) <= 500
    d = cmp["differences"][0]
    assert (d["a"]["selected_id"], d["a"]["tracked_id"], d["a"]["motion"]) != (
        d["b"]["selected_id"],
        d["b"]["tracked_id"],
        d["b"]["motion"],
    )
    assert len(cmp["a"]["reorientations"]) == run.report["reorientations"]
    assert _targets(cmp["a"]["report"]) == _targets(run.report)
    assert len(cmp["b"]["reorientations"]) != len(cmp["a"]["reorientations"])
    # each run scored on the recorded truth, run a (the recorded set) as the live run was
    assert cmp["a"]["report"]["truth"] == run.report["truth"]
    md = format_compare_md(cmp)
    lock = cmp["b"]["report"]["truth"]["lock_on_dominant"]
    assert md.count("truth: tracked") == 2 and f"lock-on dominant {100 * lock:.1f}%" in md
    # every differing frame in the markdown, no cut list
    section = md.split("## Differing frames", 1)[1]
    rows = [ln for ln in section.splitlines() if ln.startswith("| ")]
    assert len(rows) == 1 + cmp["differing_frames"] and "more |" not in section  # + header
    assert "None" not in md  # no target is "-" (a new-user trial read None/1/ballistic)
    if any(d["a"]["selected_id"] is None for d in cmp["differences"]):
        assert "| -/" in section
    # both runs' curves side by side: six rows of two panels, each run's reorientations
    from app.figure11 import compare_figure

    fig = compare_figure([runs["a"], runs["b"]], ["a", "b"])
    axes = fig.get_axes()
    assert len(axes) == 12 and len(runs["a"]) == len(runs["b"]) == 500
    for col, name in ((0, "a"), (1, "b")):
        top = axes[col]  # row-major: the interest panel of column col
        dashed = [ln for ln in top.get_lines() if ln.get_linestyle() == "--"]
        assert len(dashed) == len(cmp[name]["reorientations"])


def test_report_plots_as_pdf_that_pdftoppm_renders(run: Run, tmp_path: Path) -> None:
    ns = _cli(["report", str(run.path), "--plots", str(tmp_path), "--format", "pdf"])
    assert ns.func(ns) == 0
    pdf = tmp_path / "b-figure11.pdf"
    assert pdf.read_bytes()[:5] == b"%PDF-" and (tmp_path / "b-lock-on.pdf").exists()
    assert shutil.which("pdftoppm"), "poppler-utils is needed (apt-get install poppler-utils)"
    subprocess.run(["pdftoppm", "-png", "-r", "30", str(pdf), str(tmp_path / "page")], check=True)
    page = cv2.imread(str(tmp_path / "page-1.png"))
    assert page is not None and page.shape[:2] == (390, 330)  # 13 x 11 in at 30 dpi
    assert (page < 128).any(axis=2).mean() > 0.01
    ns = _cli(["report", str(run.path), "--format", "svg"])
    assert ns.func(ns) == 2  # a figure format needs --plots


def test_formats(run: Run) -> None:
    rec = open_recording(run.path)
    rep, _results = report(rec)
    md, csv_text = format_md(rep), format_csv(rep)
    assert md.count("\n| ") >= 6 and "500 frames" in md
    assert csv_text.count("\n") == len(rep["targets"]) + 1


def test_figure_11_has_six_labelled_panels_every_target_above_the_threshold_and_the_reorientations(
    run: Run,
) -> None:
    from app.figure11 import attention_figure, plotted_targets

    rec = open_recording(run.path)
    rep, results = report(rec)
    shown = plotted_targets(results, 25)
    detected = {t["id"]: t["detected_frames"] for t in rep["targets"]}
    assert shown and set(shown) == {i for i, n in detected.items() if n >= 25}
    fig = attention_figure(results, min_frames=25)
    axes = fig.get_axes()
    assert len(axes) == 6
    ylabels = [ax.get_ylabel() for ax in axes]
    assert ylabels == ["I (eq. 11)", "a3·dens", "a1·#pix/(WH)", "a2·|v|/max|v|",
                       "1 − a4·timer", "a5·disp/W"]  # fmt: skip
    assert axes[-1].get_xlabel() == "time since the recording's start (s)"
    t0 = results[0].t
    x_max = max(float(np.nanmax(line.get_xdata())) for line in axes[0].get_lines())
    assert x_max == pytest.approx(results[-1].t - t0)  # time from the recording's start
    for ax in axes:  # a legend on every panel: each shown target and the reorientations
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert labels[: len(shown)] == [f"target {i}" for i in shown]
        assert ("reorientation" in labels) == (rep["reorientations"] > 0)
    dashed = [ln for ln in axes[0].get_lines() if ln.get_linestyle() == "--"]
    assert len(dashed) == rep["reorientations"] > 0
    looks = {
        (ln.get_color(), ln.get_linestyle())
        for ln in axes[0].get_lines()
        if ln.get_label().startswith("target ")
    }
    assert len(looks) == len(shown)  # no two targets drawn alike


def test_targets_of_one_figure_get_distinct_colours_then_styles() -> None:
    from app.palette import LINE_STYLES, TARGET_PALETTE, distinct_styles

    indigo, teal, olive = TARGET_PALETTE[:3]
    # 1 and 9 share teal by id: 9 takes the first colour still free
    assert distinct_styles([1, 9, 17]) == {1: (teal, "-"), 9: (indigo, "-"), 17: (olive, "-")}
    assert distinct_styles([2, 1]) == {2: (olive, "-"), 1: (teal, "-")}  # their own colours
    nine = distinct_styles([1 + 8 * k for k in range(9)])
    assert len(set(nine.values())) == 9
    assert nine[65] == (teal, LINE_STYLES[1])  # the palette used up: teal again, dashed


def test_default_path_is_safe() -> None:
    p = default_path("sim:B / cam*?", when=datetime(2025, 3, 1, 12, 0, 5, tzinfo=UTC))
    assert p == Path("recordings/20250301T120005Z-sim_B_cam.mcap")
    assert default_path("sim:A").parent == Path("recordings")


def test_a_recording_path_is_never_overwritten(tmp_path) -> None:
    taken = tmp_path / "20250301T120005Z-sim_B.mcap"
    taken.write_bytes(b"first")
    assert unused_path(taken) == tmp_path / "20250301T120005Z-sim_B-2.mcap"
    (tmp_path / "20250301T120005Z-sim_B-2.mcap").write_bytes(b"second")
    assert unused_path(taken) == tmp_path / "20250301T120005Z-sim_B-3.mcap"
    assert unused_path(tmp_path / "free.mcap") == tmp_path / "free.mcap"
    with pytest.raises(RecordingPathError, match="sim_B.mcap: a file is there"):
        Recorder(taken, source="sim:B", scenario="B", seed=1, fps=25.0, params=Params())
    assert taken.read_bytes() == b"first"


def test_a_partial_parameter_file_changes_only_what_it_names(run: Run, tmp_path, capsys) -> None:
    """``replay --params`` with a file naming only a3: the re-run's set is the recorded one
    (preset 25fps: min_occurrences 12, the paper's seconds) with a3 0.6; the file used to be
    filled from the defaults (min_occurrences 3, frames). ``report --compare`` alike."""
    part = tmp_path / "a3.json"
    part.write_text(json.dumps({"a3": 0.6}))
    out = tmp_path / "replay.json"
    ns = _cli(["replay", str(run.path), "--json", str(out), "--params", str(part)])
    assert ns.func(ns) == 0
    used = json.loads(out.read_text())["params"]
    recorded = Params.preset("25fps")
    assert used == recorded.replace(a3=0.6).to_dict()
    assert used["min_occurrences"] == 12 != Params().min_occurrences
    capsys.readouterr()
    ns = _cli(["report", str(run.path), "--compare", str(part), "--format", "json"])
    assert ns.func(ns) == 0
    cmp = json.loads(capsys.readouterr().out)
    assert cmp["params_changed"] == {"a3": {"a": recorded.a3, "b": 0.6}}
    # otelo run --source replay: --params alike (a new-user trial: the built-in defaults had
    # filled what the file left out, giving another run than replay --params)
    from app.cli import main

    again = tmp_path / "run.json"
    argv = ["run", "--source", f"replay:{run.path}", "--params", str(part), "--json", str(again)]
    assert main(argv) == 0
    assert json.loads(again.read_text())["params"] == used  # (replay also re-applies the
    # recorded operator actions, which a replay: source does not: their targets differ)


def test_run_source_records_a_virtual_head_that_replays_and_tunes_in_closed_loop(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """``otelo run --source virtual:... --record P`` writes the run (``--record`` had been
    taken and ignored with ``--source``): replayed under its own set it gives the same
    targets, ``otelo tune`` re-runs it in closed loop, and a second run to the same path is
    refused naming ``--record`` without touching the file."""
    from app.cli import main
    from app.tune.recordings import describe

    video = "/usr/share/doc/opencv-doc/examples/data/vtest.avi"
    spec = f"virtual:{video}?scale=2"
    path, out = tmp_path / "v.mcap", tmp_path / "v.json"
    argv = ["run", "--source", spec, "--frames", "40", "--record", str(path), "--json", str(out)]
    assert main(argv) == 0
    assert f"recorded to {path}" in capsys.readouterr().out
    live = json.loads(out.read_text())
    assert live["recording"] == str(path) and live["frames"] == 40
    rec = open_recording(path)
    assert rec.source == spec and rec.n_frames == 40
    replayed, _ = report(rec, replay=True)
    assert _targets(replayed) == _targets(live) and live["targets"]
    tune = describe(path)
    how = {"spec": spec, "sweep": None, "faults": {}, "duration": 120.0}  # run's default
    assert (tune.mode, tune.rerun, tune.truth) == ("virtual", how, False)
    before = path.read_bytes()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("otelo run: --record ") and "a file is there" in err
    assert path.read_bytes() == before


def test_no_report_is_written_over_a_recording(run: Run, tmp_path: Path, capsys) -> None:
    """A new-user trial's ``otelo report X.mcap -o X.mcap`` replaced the recording with its
    report. Now an output that is a recording, and ``--plots`` that is a file, are refused
    before anything is re-run or written; the files are as they were."""
    copy = tmp_path / "b.mcap"
    shutil.copy(run.path, copy)
    before = copy.read_bytes()
    a_file = tmp_path / "notes.txt"
    a_file.write_text("mine")
    for argv, said in [
        (["report", str(copy), "-o", str(copy)], f"--output {copy}: is a recording (MCAP)"),
        (["report", str(copy), "--plots", str(a_file)], f"--plots {a_file}: is a file; give"),
        (["replay", str(copy), "--json", str(copy)], f"--json {copy}: is a recording (MCAP)"),
    ]:
        ns = _cli(argv)
        assert ns.func(ns) == 2, argv
        captured = capsys.readouterr()
        assert said in captured.err and captured.err.count("\n") == 1, captured.err
        assert captured.out == "", argv  # refused before the report was printed
    assert copy.read_bytes() == before and a_file.read_text() == "mine"
    report_md = tmp_path / "r.md"
    report_md.write_text("an old report")  # any other file is a report's to replace
    ns = _cli(["report", str(copy), "-o", str(report_md)])
    assert ns.func(ns) == 0 and report_md.read_text().startswith(f"# Report of {copy}")


def test_a_bad_parameter_file_is_named_and_unknown_names_point_to_the_list(
    run: Run, tmp_path: Path, capsys
) -> None:
    """A new-user trial: ``report --params bad.json`` said ``a1: must be ...`` without the
    file, ``--compare bad.json`` said ``params: invalid JSON`` (which of two files?), and
    ``--set nosuch=1`` gave no list of the names; ``otelo params`` is that list."""
    from app.cli import main

    out_of_range = tmp_path / "range.json"
    out_of_range.write_text('{"a1": 999}')
    not_json = tmp_path / "broken.json"
    not_json.write_text("{a1: 1")
    for argv, said in [
        (["report", str(run.path), "--params", str(out_of_range)],
         f"otelo report: --params {out_of_range}: a1: must be in [-100, 100]; got 999"),
        (["report", str(run.path), "--compare", str(not_json)],
         f"otelo report: --compare {not_json}: params: invalid JSON"),
        (["replay", str(run.path), "--params", str(not_json)],
         f"otelo replay: --params {not_json}: params: invalid JSON"),
        (["run", "--scenario", "A", "--duration", "1", "--set", "nosuch=1"],
         "otelo run: --set nosuch: unknown parameter; otelo params lists the names"),
    ]:  # fmt: skip
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith(said) and err.count("\n") == 1, (argv, err)
    assert main(["params", "--group", "attention"]) == 0
    listing = capsys.readouterr().out.splitlines()
    assert listing[0].split() == ["name", "value", "allowed", "meaning"]
    a1 = next(line for line in listing if line.startswith("a1 "))
    assert a1.split()[:3] == ["a1", "8", "[-100,"] and "moving pixels" in a1
    assert main(["params", "--preset", "25fps", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["min_occurrences"]["value"] == 12 and rows["min_occurrences"]["allowed"] == (
        "[1, 50]"
    )
    assert set(rows) == set(Params().to_dict())


def test_a_recorded_sweep_is_tuned_as_it_was_run(tmp_path: Path, capsys) -> None:
    """A review: ``run --source virtual:IMG --sweep S --fault F --record`` had kept neither
    the sweep nor the fault, and tune's closed loop re-ran a still head with no fault. Now
    the header keeps them, and a trial under the recorded set is the recorded run again."""
    from app.cli import main
    from app.tune.recordings import describe
    from app.tune.trial import evaluate

    image = "/usr/share/doc/opencv-doc/examples/data/building.jpg"
    spec = f"virtual:{image}?scale=2"
    path, out = tmp_path / "s.mcap", tmp_path / "s.json"
    argv = ["run", "--source", spec, "--sweep", "20", "--fault", "encoder_noise=0.5",
            "--duration", "2", "--record", str(path), "--json", str(out)]  # fmt: skip
    assert main(argv) == 0
    live = json.loads(out.read_text())
    rec = describe(path)
    assert rec.mode == "virtual"
    assert rec.rerun == {
        "spec": spec, "sweep": 20.0, "faults": {"encoder_noise": 0.5}, "duration": 2.0
    }  # fmt: skip
    again = evaluate(rec.to_dict(), {}, "composite")
    assert live["truth"]["kind"] == "sweep" and live["frames"] == rec.n_frames
    assert again["false_target_frames"] == live["truth"]["false_target_frames"]
    assert again["reorientations_per_min"] == pytest.approx(
        live["reorientations"] / (live["frames"] / live["fps"] / 60.0)
    )
    capsys.readouterr()
    # --json on the --record path had overwritten the new recording with the report
    same = ["run", "--source", spec, "--duration", "1", "--record", str(tmp_path / "x.mcap"),
            "--json", str(tmp_path / "x.mcap")]  # fmt: skip
    assert main(same) == 2 and not (tmp_path / "x.mcap").exists()
    assert "--json" in capsys.readouterr().err


def test_a_partial_file_is_checked_over_the_set_it_completes(tmp_path: Path, capsys) -> None:
    """A review: the early check of a parameter file held its rules between fields against
    the built-in defaults (pattern_size 25 refused for search_size 21, where the recording
    had 41); and an error of the file over a replay's set was said as a --set error."""
    from app.cli import main

    path = tmp_path / "s41.mcap"
    argv = ["run", "--scenario", "B", "--duration", "1", "--set", "search_size=41",
            "--record", str(path)]  # fmt: skip
    assert main(argv) == 0
    p25 = tmp_path / "p25.json"
    p25.write_text('{"pattern_size": 25}')
    out = tmp_path / "r.json"
    assert main(["replay", str(path), "--params", str(p25), "--json", str(out)]) == 0
    used = json.loads(out.read_text())["params"]
    assert (used["pattern_size"], used["search_size"]) == (25, 41)
    assert (
        main(["run", "--source", f"replay:{path}", "--params", str(p25), "--json", str(out)]) == 0
    )
    assert json.loads(out.read_text())["params"]["search_size"] == 41
    s3 = tmp_path / "s3.json"
    s3.write_text('{"pattern_size": 25, "search_size": 21}')
    capsys.readouterr()
    assert main(["run", "--source", f"replay:{path}", "--params", str(s3)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"otelo run: --params {s3}: search_size: must be larger"), err
    # the file's fields and the --set changes are checked together, on the set they make
    both = ["run", "--scenario", "B", "--duration", "1", "--params", str(p25), "--set",
            "search_size=41", "--json", str(out)]  # fmt: skip
    assert main(both) == 0
    used = json.loads(out.read_text())["params"]
    assert (used["pattern_size"], used["search_size"]) == (25, 41)
