"""Review of a recording in the session: record live, open it as a source, seek, re-run,
compare, and the review routes of the API."""

from __future__ import annotations

import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.api import create_api
from app.recordings import comparable, open_recording, result_from_dict
from app.recordings.report import compare
from app.session import Session, SessionError
from tracker import Params

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


WEIGHT_CHANGES = ({"a3": 100.0}, {"a2": 0.0}, {"a4": 0.0}, {"a5": 0.0}, {"a1": 0.0}, {"a3": 0.0})


def _wait(cond, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return False


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A live recording of scenario B (about 400 frames, 16 s) and its frames."""
    tmp = tmp_path_factory.mktemp("review")
    s = Session("sim:B", realtime=False, recordings_dir=tmp, presets_dir=tmp)
    s.start()
    try:
        assert _wait(lambda: s.frames_done > 10)
        s.start_recording()
        start = s.frames_done
        assert _wait(lambda: s.frames_done > start + 400)
        path = s.stop_recording()["last"]
    finally:
        s.stop()
    rec = open_recording(path)
    assert rec.message_counts["truth"] == rec.n_frames  # every frame kept its truth
    return tmp, path, rec, list(rec.frames())


@pytest.fixture
def review(recorded):
    tmp, path, rec, _frames = recorded
    s = Session("sim:A", realtime=False, recordings_dir=tmp, presets_dir=tmp)
    s.start(paused=True)
    s.set_source(f"replay:{path}")
    assert s.review_wait(10)
    yield s
    s.stop()


def _result_dict(res) -> dict:
    return comparable(res.to_dict(moving=True))


def test_recordings_are_sources_and_bad_files_are_refused(recorded, tmp_path) -> None:
    tmp, path, _rec, _frames = recorded
    s = Session("sim:A", realtime=False, recordings_dir=tmp, presets_dir=tmp_path)
    s.start(paused=True)
    try:
        assert f"replay:{path}" in s.sources()
        bad = tmp_path / "bad.mcap"
        bad.write_bytes(b"not an mcap file at all")
        for src, msg in (
            (f"replay:{bad}", "not an MCAP file"),
            (f"replay:{tmp_path / 'missing.mcap'}", "cannot read"),
            ("replay:", "needs a recording path"),
        ):
            with pytest.raises(SessionError, match=msg) as err:
                s.set_source(src)
            assert err.value.field == "source" and "\n" not in str(err.value)
            assert s.source == "sim:A" and not s.reviewing
        with pytest.raises(SessionError, match="not reviewing"):
            s.review_state()
    finally:
        s.stop()


def test_seek_as_recorded_shows_the_recorded_frame(review, recorded) -> None:
    _tmp, _path, rec, frames = recorded
    st = review.review_state()
    assert st["mode"] == "as_recorded" and st["n_frames"] == rec.n_frames == len(frames)
    assert st["frame"] == 0 and not st["playing"]
    for k in (37, 5, rec.n_frames - 1):
        review.review_seek(k)
        assert review.review_wait(10)
        snap = review.latest()
        assert snap.seq == k and review.review_state()["shown"] == k
        assert _result_dict(snap.result) == _result_dict(result_from_dict(frames[k].result))
        assert np.array_equal(snap.frame.dominant, frames[k].dominant)
        assert np.array_equal(snap.frame.nondominant, frames[k].nondominant)
        assert snap.frame.index == frames[k].index
        # the simulator's truth, recorded by the console (its engine process sends it whole)
        assert np.array_equal(snap.frame.truth.labels_dom, frames[k].truth.labels_dom)
        assert (snap.frame.truth.labels_dom > 0).any()
        assert review.state_dict()["frame_index"] == frames[k].index
        # time since the recording's start, as Figure 11 counts it (the source's own clock
        # had run before the console started recording: a trial read t = 243 s at frame 0)
        st = review.review_state()
        assert st["t_rec"] == pytest.approx(frames[k].t - frames[0].t) and frames[0].t > 0.3
    # the history holds the frames before the one shown
    hist = review.history()
    assert hist and hist[-1].frame == frames[rec.n_frames - 1].result["frame"]
    # step and play
    review.review_seek(10)
    review.review_step(3)
    assert review.review_wait(5) and review.latest().seq == 13
    review.review_step(-2)
    assert review.review_wait(5) and review.latest().seq == 11
    review.review_speed(8)
    review.review_play()
    assert _wait(lambda: review.latest().seq >= 20, 5)
    review.review_pause()
    assert not review.review_state()["playing"]
    # the metrics are those of the frames up to the one shown
    review.review_seek(rec.n_frames - 1)
    assert review.review_wait(5)
    assert review.metrics_dict()["frames"] == rec.n_frames


def test_rerun_with_recorded_params_reproduces_the_recording(review, recorded) -> None:
    _tmp, _path, rec, frames = recorded
    review.set_params(rec.initial_params.to_dict(), replace=True)
    review.review_mode("rerun")
    for k in (0, 60, 25, rec.n_frames - 1):
        review.review_seek(k)
        assert review.review_wait(20)
        got = review.latest()
        assert got.mode == "rerun" and got.seq == k
        want = comparable(frames[k].result)
        assert _result_dict(got.result) == want, f"frame {k}"
    assert review.review_state()["rerun_cached"] == rec.n_frames


def test_changing_a_weight_changes_the_rerun_as_compare_predicts(review, recorded) -> None:
    _tmp, _path, rec, frames = recorded
    base = rec.initial_params.to_dict()
    for change in WEIGHT_CHANGES:  # the first weight change that alters the selection
        cmp = compare(rec, None, Params.from_dict({**base, **change}))
        diffs = [d for d in cmp["differences"] if d["a"]["selected_id"] != d["b"]["selected_id"]]
        diffs = [
            d for d in diffs if d["b"]["selected_id"] != frames[d["seq"]].result["selected_id"]
        ]
        if diffs:
            break
    assert diffs, "some weight change must change the selection in scenario B"
    ((name, value),) = change.items()
    d = diffs[len(diffs) // 2]
    k = d["seq"]
    review.set_params(rec.initial_params.to_dict(), replace=True)
    review.review_mode("rerun")
    review.review_seek(k)
    assert review.review_wait(20)
    assert review.latest().result.selected_id == d["a"]["selected_id"]
    review.set_params(change)  # the sliders: the re-run starts again
    assert review.review_wait(20)
    snap = review.latest()
    assert snap.seq == k and snap.result.selected_id == d["b"]["selected_id"]
    assert snap.result.selected_id != frames[k].result["selected_id"]
    # as recorded is unchanged by the parameters
    review.review_mode("as_recorded")
    assert review.review_wait(10)
    assert review.latest().result.selected_id == frames[k].result["selected_id"]
    # the session's comparison is report.compare with (recorded, current)
    got = review.review_compare()
    assert got["differing_frames"] == cmp["differing_frames"]
    assert [d["t_rec"] for d in got["differences"]] == pytest.approx(
        [d["t"] - frames[0].t for d in got["differences"]]
    )
    assert got["params_changed"] == {name: {"a": base[name], "b": value}}
    # both runs' results are kept for the figure
    runs = review.review_compare_runs()
    assert len(runs["a"]) == len(runs["b"]) == got["frames"]
    # the download lists every differing frame, more than the console's table shows (30).
    # How many frames a weight change alters depends on where the recording started (the
    # engine thread's frame then): a3 = 100 altered 240 in one recording, 28 in another.
    # Saccading to a target at its first occurrence alters most frames of any (386-400).
    review.set_params(rec.initial_params.to_dict(), replace=True)
    review.set_params({"min_occurrences": 1})
    assert review.review_wait(20)
    section = review.review_compare_md().split("## Differing frames", 1)[1]
    rows = [ln for ln in section.splitlines() if ln.startswith("| ")]
    assert len(rows) == 1 + review.review_compare()["differing_frames"] > 31  # no cut list


def test_bad_review_values_are_refused(review, recorded) -> None:
    _tmp, _path, rec, _frames = recorded
    before = review.review_state()
    for fn, arg, field, msg in (
        (review.review_speed, 9.0, "speed", r"\[0.25, 8\]"),
        (review.review_speed, 0.1, "speed", r"\[0.25, 8\]"),
        (review.review_speed, "fast", "speed", r"\[0.25, 8\]"),
        (review.review_seek, rec.n_frames, "frame", rf"\[0, {rec.n_frames - 1}\]"),
        (review.review_seek, -1, "frame", "must be in"),
        (review.review_mode, "live", "mode", "as_recorded"),
        (review.review_loop, "yes", "loop", "true or false"),
    ):
        with pytest.raises(SessionError, match=msg) as err:
            fn(arg)
        assert err.value.field == field
    after = review.review_state()
    assert {k: after[k] for k in ("speed", "frame", "mode", "loop")} == {
        k: before[k] for k in ("speed", "frame", "mode", "loop")
    }
    with pytest.raises(SessionError, match="not available while reviewing"):
        review.attend(None)
    with pytest.raises(SessionError, match="record a live source"):
        review.start_recording()


def test_review_routes(recorded, tmp_path) -> None:
    tmp, path, rec, frames = recorded
    s = Session("sim:A", realtime=False, recordings_dir=tmp, presets_dir=tmp_path)
    s.start(paused=True)
    try:
        client = TestClient(create_api(s))
        r = client.get("/api/review")
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "source"
        assert f"replay:{path}" in client.get("/api/sources").json()["sources"]
        r = client.post("/api/source", json={"source": f"replay:{tmp_path}/nope.mcap"})
        assert r.status_code == 422 and "cannot read" in r.json()["detail"][0]["message"]
        assert client.post("/api/source", json={"source": f"replay:{path}"}).status_code == 200
        st = client.get("/api/review").json()
        assert st["n_frames"] == rec.n_frames and st["mode"] == "as_recorded"
        r = client.post("/api/review/seek", json={"frame": 42})
        assert r.status_code == 200 and r.json()["frame"] == 42
        assert s.review_wait(10)
        state = client.get("/api/state").json()
        assert state["frame_index"] == frames[42].index
        assert state["result"]["selected_id"] == frames[42].result["selected_id"]
        bad = [
            ("seek", {"frame": rec.n_frames}, "frame", f"[0, {rec.n_frames - 1}]"),
            ("seek", {"frame": "x"}, "frame", "integer"),
            ("seek", {}, "frame", "required"),
            ("seek", {"frame": 1, "extra": 2}, "extra", "unknown field"),
            ("speed", {"speed": 10}, "speed", "[0.25, 8]"),
            ("speed", {"speed": True}, "speed", "[0.25, 8]"),
            ("loop", {"loop": 1}, "loop", "true or false"),
            ("mode", {"mode": "fast"}, "mode", "as_recorded"),
            ("step", {"n": 0.5}, "n", "integer"),
        ]
        for action, body, field, msg in bad:
            r = client.post(f"/api/review/{action}", json=body)
            assert r.status_code == 422, (action, body)
            detail = r.json()["detail"][0]
            assert detail["field"] == field and msg in detail["message"], (action, detail)
        json_type = {"Content-Type": "application/json"}
        r = client.post("/api/review/seek", content=b"[1]", headers=json_type)
        assert r.status_code == 422  # a JSON body that is not an object
        assert client.post("/api/review/seek", content=b"[1]").status_code == 415
        assert client.post("/api/review/explode", json={}).status_code == 404
        for action, body, key, value in (
            ("speed", {"speed": 2}, "speed", 2.0),
            ("loop", {"loop": True}, "loop", True),
            ("mode", {"mode": "rerun"}, "mode", "rerun"),
            ("step", {"n": 2}, "frame", 44),
            ("play", None, "playing", True),
            ("pause", None, "playing", False),
        ):
            r = client.post(f"/api/review/{action}", json=body)
            assert r.status_code == 200 and r.json()[key] == value, (action, r.json())
        r = client.get("/api/review/compare")
        assert r.status_code == 200
        body = r.json()
        assert body["frames"] == rec.n_frames and body["differing_frames"] == 0
        assert set(body["a"]) == {"reorientations", "report"}
        r = client.get("/api/review/compare.md")
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/markdown")
        assert "attachment" in r.headers["content-disposition"]
        assert f"0 of {rec.n_frames} frames differ" in r.text
        # the file under review cannot be deleted
        rec_id = rec.path.stem
        r = client.delete(f"/api/recordings/{rec_id}")
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "id"
    finally:
        s.stop()
