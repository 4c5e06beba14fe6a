"""The HTTP API over a real Session: every route, bad input, streams, events, the token."""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from app import render
from app.api import create_api
from app.session import SOURCES, Session
from tracker import GROUPS, TERMS, Params

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


# --- helpers ---------------------------------------------------------------------------------
def wait_until(cond, timeout: float = 10.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.002)


def step(client: TestClient, session: Session, n: int = 1) -> None:
    """Advance exactly ``n`` frames through the API and wait for them (up to 120 s: the first
    frames of a fresh install load the simulator's photographs and compile the numba kernels,
    19 s on an idle 2-core host of 2026-12-22 and over 30 s on a loaded one)."""
    before = session.frames_done
    r = client.post(f"/api/control/step?n={n}")
    assert r.status_code == 200
    wait_until(lambda: session.frames_done >= before + n, timeout=120.0, what=f"{n} frames")


BOUNDARY = b"--frame"


def read_part(stream) -> tuple[dict[str, str], bytes, bytes]:
    """The first part from a byte iterator: (headers, body, rest of the buffer).

    Each part is closed by a boundary sent with it, so the whole part is there without
    the next frame."""
    buf = b""
    for chunk in stream:
        buf += chunk
        if not buf.startswith(BOUNDARY + b"\r\n"):
            continue
        head_end = buf.find(b"\r\n\r\n")
        if head_end < 0:
            continue
        lines = buf[len(BOUNDARY) + 2 : head_end].decode().split("\r\n")
        headers = {k.strip().lower(): v.strip() for k, v in (x.split(":", 1) for x in lines)}
        n = int(headers["content-length"])
        end = head_end + 4 + n
        if len(buf) >= end + len(BOUNDARY) + 4:
            assert buf[end : end + 2 + len(BOUNDARY)] == b"\r\n" + BOUNDARY
            return headers, buf[head_end + 4 : end], buf[end:]
    raise AssertionError("stream ended before a whole part")


def parse_parts(raw: bytes) -> list[tuple[str, dict[str, str], bytes]]:
    """Every part of a whole multipart body: (boundary line, headers, body); the body
    must end with the closing boundary."""
    parts = []
    assert raw.startswith(BOUNDARY + b"\r\n")
    pos = len(BOUNDARY) + 2
    while True:
        head_end = raw.index(b"\r\n\r\n", pos)
        lines = raw[pos:head_end].decode().split("\r\n")
        headers = {k.strip().lower(): v.strip() for k, v in (x.split(":", 1) for x in lines)}
        n = int(headers["content-length"])
        body = raw[head_end + 4 : head_end + 4 + n]
        parts.append((BOUNDARY.decode(), headers, body))
        rest = raw[head_end + 4 + n :]
        if rest == b"\r\n" + BOUNDARY + b"--\r\n":
            return parts
        assert rest.startswith(b"\r\n" + BOUNDARY + b"\r\n"), rest[:40]
        pos = head_end + 4 + n + 2 + len(BOUNDARY) + 2


def parse_browser_parts(raw: bytes) -> list[bytes]:
    """The bodies of a ``framing=browser`` multipart body: every boundary but the closing
    one is followed at once by the next part's headers (no length, no frame number)."""
    head = b"\r\nContent-Type: image/jpeg\r\n\r\n"
    assert raw.startswith(BOUNDARY + head)
    assert raw.endswith(b"\r\n" + BOUNDARY + b"--\r\n")
    body = raw[len(BOUNDARY + head) : -len(b"\r\n" + BOUNDARY + b"--\r\n")]
    return body.split(b"\r\n" + BOUNDARY + head)


def sse_events(lines) -> list[tuple[str, dict]]:
    """(event, data) pairs from SSE text lines (comments and retry lines skipped)."""
    out, kind, data = [], None, []
    for line in lines:
        if line == "":
            if kind is not None:
                out.append((kind, json.loads("\n".join(data))))
            kind, data = None, []
        elif line.startswith("event:"):
            kind = line[6:].strip()
        elif line.startswith("data:"):
            data.append(line[5:].strip())
    return out


def next_event(line_iter) -> tuple[str, dict]:
    kind, data = None, []
    for line in line_iter:
        if line == "" and kind is not None:
            return kind, json.loads("\n".join(data))
        if line.startswith("event:"):
            kind = line[6:].strip()
        elif line.startswith("data:"):
            data.append(line[5:].strip())
    raise AssertionError("event stream ended")


def decode(jpeg: bytes) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None, "not a decodable JPEG"
    return img


# --- fixtures --------------------------------------------------------------------------------
@pytest.fixture
def session(tmp_path):
    # the closed loop in a thread: a child process per test cost 1.5-2 s of setup each (the
    # engine process is tested in test_engine_process.py and by the browser tests)
    s = Session("sim:A", realtime=False, presets_dir=tmp_path, engine_process=False)
    s.start(paused=True)
    yield s
    s.stop()


@pytest.fixture
def client(session):
    return TestClient(create_api(session))


# --- state -----------------------------------------------------------------------------------
def test_health(client, session) -> None:
    r = client.get("/api/health")
    assert r.status_code == 200
    assert r.json() == {
        "status": "ok",
        "source": "sim:A",
        "frame": None,
        "frames_done": 0,
        "paused": True,
    }
    step(client, session, 2)
    health = client.get("/api/health").json()
    assert health["frames_done"] == 2 and health["frame"] == session.latest().result.frame == 1


def test_state_before_and_after_frames(client, session) -> None:
    before = client.get("/api/state").json()
    assert before["result"] is None and before["frame"] is None and before["paused"] is True
    assert before["frames_done"] == 0
    step(client, session, 3)
    st = client.get("/api/state").json()
    snap = session.latest()
    # one frame number: the result's (a new-user trial read frame = result.frame + 1)
    assert st["frame"] == st["result"]["frame"] == snap.result.frame == 2
    assert st["frames_done"] == 3 and st["frame_index"] == snap.frame.index
    res = st["result"]
    assert res["frame"] == snap.result.frame and res["motion"] == snap.result.motion
    assert res["selected_id"] == snap.result.selected_id
    assert [t["id"] for t in res["targets"]] == [t.id for t in snap.result.targets]
    assert res["targets"], "scenario A shows its target from the second frame"
    tg, ref = res["targets"][0], snap.result.targets[0]
    assert set(tg["terms"]) == set(TERMS)
    assert tg["interest"] == pytest.approx(ref.interest)
    assert tg["status"] in {"tracked", "selected", "new", "listed"}
    assert set(st["counts"]) == {"tilt", "verg_dom", "verg_nondom"}
    for ax, rad in res["head"].items():  # the engine's radians, and degrees beside them
        if ax in st["head_deg"]:
            assert st["head_deg"][ax] == pytest.approx(math.degrees(rad))
    assert set(st["head_deg"]) == {"tilt", "verg_dom", "verg_nondom"}


def test_metrics(client, session) -> None:
    step(client, session, 5)
    m = client.get("/api/metrics").json()
    assert m["source"] == "sim:A" and m["frames"] == 5
    assert set(m["stage_ms_recent"]) == set(session.metrics_dict()["stage_ms_recent"])
    assert m["pairs_per_s"] is None  # paused: no rate (a rate over the pause misread)
    assert isinstance(m["targets"], list)
    client.post("/api/control/resume")
    wait_until(lambda: session.frames_done >= 10, what="frames after resume")
    assert client.get("/api/metrics").json()["pairs_per_s"] > 0.0


# --- parameters ------------------------------------------------------------------------------
def test_get_params(client, session) -> None:
    d = client.get("/api/params").json()
    assert d["params"] == session.params.to_dict()
    assert d["params"]["min_occurrences"] == 12  # the 25 fps preset of the session
    assert d["version"] == 0
    assert [f["name"] for f in d["fields"]] == list(Params().to_dict())
    a1 = next(f for f in d["fields"] if f["name"] == "a1")
    assert (a1["group"], a1["min"], a1["max"], a1["type"]) == ("attention", -100.0, 100.0, "float")
    assert d["groups"] == GROUPS


BAD_BODIES = [
    pytest.param(b'{"a1": 1000}', "a1", "[-100, 100]", id="out-of-range"),
    pytest.param(b'{"l_d": 0.1}', "l_d", "[0.5, 200]", id="below-range"),
    pytest.param(b'{"l_d": "8"}', "l_d", "[0.5, 200]", id="string-for-number"),
    pytest.param(b'{"l_d": true}', "l_d", "[0.5, 200]", id="bool-for-number"),
    pytest.param(b'{"l_d": null}', "l_d", "[0.5, 200]", id="null"),
    pytest.param(b'{"l_d": [8]}', "l_d", "[0.5, 200]", id="array-for-number"),
    pytest.param(b'{"l_d": NaN}', "l_d", "finite", id="nan"),
    pytest.param(b'{"l_d": Infinity}', "l_d", "finite", id="infinity"),
    pytest.param(b'{"a2": -Infinity}', "a2", "finite", id="minus-infinity"),
    pytest.param(b'{"opening_size": 4}', "opening_size", "odd", id="even-for-odd"),
    pytest.param(b'{"hold_frames": 2.5}', "hold_frames", "integer", id="float-for-int"),
    pytest.param(b'{"timer_unit": "hours"}', "timer_unit", "paper_seconds", id="bad-choice"),
    pytest.param(b'{"filter_w0": 0.9}', "filter_w0", "must be 1", id="weights-not-1"),
    pytest.param(b'{"a3": 0.5, "a1": 1000}', "a1", "[-100, 100]", id="one-good-one-bad"),
    pytest.param(b'{"nope": 1}', "nope", "unknown", id="unknown-field"),
    pytest.param(b"", "body", "empty", id="empty-body"),
    pytest.param(b"{}", "body", "no parameter", id="empty-object"),
    pytest.param(b"[1, 2]", "body", "object", id="array"),
    pytest.param(b'"a1"', "body", "object", id="string"),
    pytest.param(b"3", "body", "object", id="number"),
    pytest.param(b"{a1: 1}", "body", "invalid JSON", id="invalid-json"),
    pytest.param(b'{"a1": 1, "a1": 2}', "a1", "more than once", id="duplicate-key"),
]


@pytest.mark.parametrize("method", ["PUT", "PATCH"])
@pytest.mark.parametrize(("body", "field", "text"), BAD_BODIES)
def test_bad_params_are_refused_and_change_nothing(client, session, method, body, field, text):
    client.patch("/api/params", json={"a3": 0.45})  # a non-default state to preserve
    before = client.get("/api/params").json()
    r = client.request(
        method, "/api/params", content=body, headers={"Content-Type": "application/json"}
    )
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert isinstance(detail, list) and len(detail) >= 1
    assert detail[0]["field"] == field
    assert text in detail[0]["message"]
    assert client.get("/api/params").json() == before
    assert session.params.a3 == 0.45


def test_every_bad_field_of_a_change_is_named_at_once(client, session) -> None:
    """A new-user trial fixed one field a try: the answer named ``foo`` only."""
    before = client.get("/api/params").json()
    r = client.patch("/api/params", json={"l_ac": 99, "a3": 0.5, "search_size": 99999, "foo": 1})
    assert r.status_code == 422
    detail = r.json()["detail"]
    by_field = {d["field"]: d["message"] for d in detail}
    assert [d["field"] for d in detail] == ["foo", "search_size", "l_ac"]  # fields' order
    assert by_field["foo"] == "unknown parameter"
    assert "[0, 10]" in by_field["l_ac"] and "got 99" in by_field["l_ac"]
    assert "99999" in by_field["search_size"] and "search_size" not in by_field["search_size"]
    assert client.get("/api/params").json() == before  # all or nothing


def test_good_patch_changes_exactly_that_field(client, session) -> None:
    before = client.get("/api/params").json()
    r = client.patch("/api/params", json={"a3": 0.55})
    assert r.status_code == 200
    assert r.json() == {"params": {**before["params"], "a3": 0.55}, "version": 1}
    after = client.get("/api/params").json()
    changed = {k for k in before["params"] if before["params"][k] != after["params"][k]}
    assert changed == {"a3"} and after["version"] == before["version"] + 1
    assert session.params.a3 == 0.55
    # an int for a float field and a whole float for an int field are accepted as numbers
    r = client.patch("/api/params", json={"l_d": 9, "hold_frames": 5.0})
    assert r.status_code == 200
    assert (session.params.l_d, session.params.hold_frames) == (9.0, 5)


def test_put_replaces_the_whole_set(client, session) -> None:
    assert session.params.min_occurrences == 12
    r = client.put("/api/params", json={"a3": 0.5})
    assert r.status_code == 200
    expected = Params(a3=0.5).to_dict()
    assert r.json()["params"] == expected
    assert client.get("/api/params").json()["params"] == expected
    assert session.params.min_occurrences == 3  # missing field: default


def test_reset_params(client, session) -> None:
    client.patch("/api/params", json={"a3": 0.9, "l_d": 12.0})
    r = client.post("/api/params/reset?group=attention")
    assert r.status_code == 200
    p = r.json()["params"]
    assert p["a3"] == Params().a3 and p["min_occurrences"] == 3  # attention group reset
    assert p["l_d"] == 12.0  # classes group kept
    r = client.post("/api/params/reset?group=nope")
    assert r.status_code == 422
    assert r.json()["detail"][0]["field"] == "group"
    assert "attention" in r.json()["detail"][0]["message"]
    r = client.post("/api/params/reset")
    assert r.status_code == 200 and r.json()["params"] == Params.preset("paper").to_dict()
    assert session.params == Params.preset("paper") and session.params.stabilisation == "encoders"
    # back to the start-up set: at 25 fps the preset 25fps (min_occurrences 12, not 3)
    r = client.post("/api/params/reset?to=start-up")
    assert r.status_code == 200 and session.params == Params.preset("25fps")
    assert session.params.min_occurrences == 12
    r = client.post("/api/params/reset?to=factory")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "to"
    assert session.params == Params.preset("25fps")  # refused: nothing changed


def test_presets(client, session, tmp_path) -> None:
    assert client.get("/api/presets").json() == {
        "presets": [],
        "builtin": ["paper", "25fps", "identity"],
    }
    r = client.post("/api/presets/paper/load")  # a built-in preset, not saved
    assert r.status_code == 200 and session.params == Params.preset("paper")
    r = client.post("/api/presets/25fps")  # a built-in name cannot be saved over
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "name"
    client.patch("/api/params", json={"a3": 0.42})
    r = client.post("/api/presets/lab 1")
    assert r.status_code == 200 and r.json()["presets"] == ["lab 1"]
    assert json.loads((tmp_path / "lab 1.json").read_text())["a3"] == 0.42
    assert client.get("/api/presets").json()["presets"] == ["lab 1"]
    client.patch("/api/params", json={"a3": 0.1})
    r = client.post("/api/presets/lab 1/load")
    assert r.status_code == 200 and r.json()["params"]["a3"] == 0.42
    assert session.params.a3 == 0.42
    r = client.post("/api/presets/missing/load")
    assert r.status_code == 404
    assert r.json()["detail"][0]["field"] == "name"
    assert "missing" in r.json()["detail"][0]["message"]
    r = client.post("/api/presets/-bad")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "name"
    (tmp_path / "broken.json").write_text('{"a1": 5000}')
    r = client.post("/api/presets/broken/load")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "a1"
    assert session.params.a3 == 0.42


# --- control ---------------------------------------------------------------------------------
def test_control_actions_change_frame_counting(client, session) -> None:
    r = client.post("/api/control/resume")
    assert r.status_code == 200 and r.json()["paused"] is False
    wait_until(lambda: session.frames_done > 10, what="running frames")
    r = client.post("/api/control/pause")
    assert r.status_code == 200 and r.json()["paused"] is True
    stopped = session.frames_done  # the pause's answer waits for a frame in progress
    time.sleep(0.2)
    assert session.frames_done == stopped
    r = client.post("/api/control/step")
    assert r.status_code == 200 and r.json()["paused"] is True
    wait_until(lambda: session.frames_done == stopped + 1, what="one step")
    time.sleep(0.1)
    assert session.frames_done == stopped + 1
    step(client, session, 3)
    assert session.frames_done == stopped + 4
    assert client.get("/api/health").json()["frames_done"] == stopped + 4
    r = client.post("/api/control/reset")
    assert r.status_code == 200 and r.json()["frames_done"] == 0
    assert r.json()["frame"] is None and r.json()["attend"] is None  # nothing of the old run
    assert client.get("/api/state").json()["result"] is None
    r = client.post("/api/control/explode")
    assert r.status_code == 404 and r.json()["detail"][0]["field"] == "action"
    assert client.post("/api/control/step?n=0").status_code == 422


def test_static_search(client, session) -> None:
    step(client, session, 25)
    assert session.latest().result.motion != "static_search"
    r = client.post("/api/control/static-search")
    assert r.status_code == 200 and set(r.json()) == {
        "paused",
        "frame",
        "frames_done",
        "source",
        "attending",
        "attend",
        "recording",
    }
    step(client, session, 1)
    assert client.get("/api/state").json()["result"]["motion"] == "static_search"


def test_state_says_whether_the_tracked_target_was_measured(client, session) -> None:
    # over scenario B's first 3 s the head tracks, and a tracked target is now and then held
    # through a frame without a partner or a frame not processed: the state says which
    seen = set()
    for _ in range(75):
        step(client, session, 1)
        st = client.get("/api/state").json()
        res = st["result"]
        ids = {t["id"] for t in res["targets"]}
        expected = None if res["tracked_id"] is None else res["tracked_id"] in ids
        assert st["tracked_measured"] is expected
        seen.add(expected)
    assert seen == {None, True, False}


def test_attend(client, session) -> None:
    r = client.post("/api/attend/1")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "target_id"
    step(client, session, 3)
    ids = [t["id"] for t in client.get("/api/state").json()["result"]["targets"]]
    assert ids
    r = client.post(f"/api/attend/{ids[0]}")
    assert r.status_code == 200 and r.json()["attending"] == ids[0]
    assert client.get("/api/state").json()["attending"] == ids[0]
    missing = max(ids) + 1000
    r = client.post(f"/api/attend/{missing}")
    assert r.status_code == 422
    assert r.json()["detail"][0]["field"] == "target_id"
    assert str(missing) in r.json()["detail"][0]["message"]
    assert client.get("/api/state").json()["attending"] == ids[0]
    r = client.post("/api/attend/abc")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "target_id"
    r = client.delete("/api/attend")
    assert r.status_code == 200 and r.json()["attending"] is None
    assert client.get("/api/state").json()["attending"] is None


def test_attend_at_a_pixel(client, session) -> None:
    step(client, session, 3)
    res = client.get("/api/state").json()["result"]
    tg = res["targets"][0]
    cx, cy = tg["centroid"]
    r = client.post(f"/api/attend-at?x={cx:.1f}&y={cy:.1f}")
    assert r.status_code == 200, r.text
    assert r.json()["target_id"] == tg["id"] and r.json()["attending"] == tg["id"]
    client.delete("/api/attend")
    w, h = res["image_size"]
    # background far from every box (scenario A: one object), out of range, NaN, wrong type
    x0, y0, x1, y1 = tg["bbox"]
    far_x = 2.0 if x0 > w / 2 else w - 3.0
    far_y = 2.0 if y0 > h / 2 else h - 3.0
    for query, field, text in [
        (f"x={far_x}&y={far_y}", "target", "no target at pixel"),
        (f"x={w + 5}&y=10", "x", f"[-0.5, {w - 0.5:g}]"),
        ("x=10&y=-3", "y", f"[-0.5, {h - 0.5:g}]"),
        ("x=nan&y=10", "x", "finite"),
        ("x=abc&y=10", "x", ""),
        ("y=10", "x", ""),
    ]:
        r = client.post(f"/api/attend-at?{query}")
        assert r.status_code == 422, query
        assert r.json()["detail"][0]["field"] == field, (query, r.json())
        assert text in r.json()["detail"][0]["message"], (query, r.json())
        assert client.get("/api/state").json()["attending"] is None


def test_attend_at_the_frame_the_browser_shows(client, session) -> None:
    """A click names the frame it was made on: its target is picked there, not in the latest
    frame, where the object has moved (issue: target identity, item 3)."""
    step(client, session, 20)
    shown = client.get("/api/state").json()
    frame, tg = shown["result"]["frame"], shown["result"]["targets"][0]
    step(client, session, 15)
    x, y = tg["centroid"]
    latest = client.get("/api/state").json()["result"]
    assert latest["frame"] == frame + 15
    r = client.post(f"/api/attend-at?x={x:.1f}&y={y:.1f}&frame={frame}")
    assert r.status_code == 200, r.text
    assert r.json()["target_id"] == tg["id"]
    att = client.get("/api/state").json()["attend"]
    assert att["id"] == tg["id"] and att["note"] in (
        f"target {tg['id']} chosen: tracked from the next frame",  # no frame since the click
        f"tracking target {tg['id']}",
        f"target {tg['id']} lost {att['lost_s'] or 0:.1f} s ago",
    )
    client.delete("/api/attend")
    assert client.get("/api/state").json()["attend"] is None
    r = client.post(f"/api/attend-at?x={x:.1f}&y={y:.1f}&frame={frame + 1000}")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "frame"
    assert (
        f"[{frame - 20 + 1}" in r.json()["detail"][0]["message"]
        or "last frames" in (r.json()["detail"][0]["message"])
    )


def test_sources(client, session) -> None:
    assert client.get("/api/sources").json() == {"sources": list(SOURCES), "current": "sim:A"}
    for body, field in [
        ({"source": "sim:Z"}, "source"),
        ({"source": 3}, "source"),
        ({}, "source"),
        ({"source": "sim:B", "x": 1}, "x"),
    ]:
        r = client.post("/api/source", json=body)
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == field
    json_type = {"Content-Type": "application/json"}
    assert client.post("/api/source", content=b"[]", headers=json_type).status_code == 422
    for ctype in ("text/plain", "application/x-www-form-urlencoded", None):
        r = client.post(
            "/api/source",
            content=b'{"source": "sim:B"}',
            headers={"Content-Type": ctype} if ctype else {},
        )
        assert r.status_code == 415, ctype
        assert r.json()["detail"][0]["field"] == "Content-Type"
    assert session.source == "sim:A"
    client.patch("/api/params", json={"a3": 0.33})
    r = client.post("/api/source", json={"source": "sim:B"})
    assert r.status_code == 200 and r.json()["source"] == "sim:B"
    assert r.json()["paused"] is True  # pause state is kept
    assert client.get("/api/sources").json()["current"] == "sim:B"
    assert client.get("/api/health").json()["source"] == "sim:B"
    assert session.params.a3 == 0.33  # parameters kept


# --- MJPEG -----------------------------------------------------------------------------------
@pytest.mark.parametrize("camera", ["dominant", "nondominant"])
def test_mjpeg_first_part_is_a_jpeg_twice_the_source(client, session, camera) -> None:
    step(client, session, 3)
    r = client.get(f"/api/stream/{camera}.mjpg?frames=1")
    assert r.status_code == 200
    assert r.headers["content-type"] == "multipart/x-mixed-replace; boundary=frame"
    parts = parse_parts(r.content)
    assert len(parts) == 1
    boundary, headers, body = parts[0]
    assert boundary == "--frame" and headers["content-type"] == "image/jpeg"
    img = decode(body)
    snap = session.latest()
    src = snap.frame.dominant if camera == "dominant" else snap.frame.nondominant
    assert img.shape == (2 * src.shape[0], 2 * src.shape[1], 3)
    # it is this frame drawn by the overlay (JPEG loss aside)
    ref = render.render_view(
        src, snap.result, session.params, camera=camera, label=f"frame {snap.frame.index}"
    )
    diff = np.abs(cv2.cvtColor(img, cv2.COLOR_BGR2RGB).astype(float) - ref.astype(float))
    assert diff.mean() < 4.0


def test_mjpeg_layers(client, session) -> None:
    step(client, session, 3)
    snap = session.latest()
    r = client.get("/api/stream/dominant.mjpg?frames=1&layers=")
    img = cv2.cvtColor(decode(parse_parts(r.content)[0][2]), cv2.COLOR_BGR2RGB).astype(float)
    bare = render.render_view(
        snap.frame.dominant,
        snap.result,
        session.params,
        layers=(),
        label=f"frame {snap.frame.index}",
    ).astype(float)
    full = render.render_view(
        snap.frame.dominant, snap.result, session.params, label=f"frame {snap.frame.index}"
    ).astype(float)
    assert np.abs(img - bare).mean() < np.abs(img - full).mean()
    r = client.get("/api/stream/dominant.mjpg?frames=1&layers=fovea,bogus")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "layers"
    assert client.get("/api/stream/dominant.mjpg?frames=0").status_code == 422


def test_mjpeg_rate_scale_and_view_are_checked(client, session) -> None:
    step(client, session, 2)
    r = client.get("/api/stream/dominant.mjpg?frames=1&scale=1")
    assert decode(parse_parts(r.content)[0][2]).shape == (120, 160, 3)
    for query, field in [
        ("fps=0", "fps"),
        ("fps=101", "fps"),
        ("fps=abc", "fps"),
        ("scale=5", "scale"),
        ("scale=0", "scale"),
        ("view=other", "view"),
        ("view=console", "view"),  # this API runs without a console
    ]:
        r = client.get(f"/api/stream/dominant.mjpg?frames=1&{query}")
        assert r.status_code == 422, query
        assert r.json()["detail"][0]["field"] == field, (query, r.json())


def test_mjpeg_browser_framing_sends_each_part_headers_ahead(client, session) -> None:
    """Chromium shows a part only once it has parsed the next part's headers: with
    ``framing=browser`` they go out with the part before (in the same write)."""
    from app.api import _browser_part

    step(client, session, 3)
    r = client.get("/api/stream/dominant.mjpg?frames=1&framing=browser&scale=1")
    (body,) = parse_browser_parts(r.content)
    assert decode(body).shape == (120, 160, 3)
    # the tools' framing of the same frame: the same image, with its length and frame
    ((_, headers, same),) = parse_parts(
        client.get("/api/stream/dominant.mjpg?frames=1&scale=1").content
    )
    assert same == body and int(headers["content-length"]) == len(body)
    assert int(headers["x-frame"]) == session.latest().frame.index
    # one write per image: the image, the boundary and the next part's headers
    assert _browser_part(b"JPEG") == b"JPEG\r\n--frame\r\nContent-Type: image/jpeg\r\n\r\n"
    assert _browser_part(b"JPEG", last=True) == b"JPEG\r\n--frame--\r\n"
    r = client.get("/api/stream/dominant.mjpg?frames=1&framing=fast")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "framing"


def test_mjpeg_is_capped_at_the_display_rate(session) -> None:
    """Full speed: the stream sends the newest frame at most ``fps`` times a second."""
    from app.api import MJPEG_FPS

    client = TestClient(create_api(session))
    client.post("/api/control/resume")
    t0 = time.perf_counter()
    r = client.get("/api/stream/dominant.mjpg?frames=6&fps=10")
    elapsed = time.perf_counter() - t0
    parts = parse_parts(r.content)
    frames = [int(h["x-frame"]) for _, h, _ in parts]
    assert len(parts) == 6 and elapsed >= 0.5 - 0.02  # 5 gaps of >= 0.1 s
    assert all(b > a for a, b in zip(frames, frames[1:], strict=False))
    assert 25.0 <= MJPEG_FPS <= 60.0  # a display's rate


def test_console_view_streams_the_published_images(session) -> None:
    from app.display import DisplayImages

    display = DisplayImages()
    client = TestClient(create_api(session, display=display, console_url="http://127.0.0.1:9"))
    a = render.to_jpeg(np.full((240, 320, 3), 10, np.uint8))
    b = render.to_jpeg(np.full((240, 320, 3), 200, np.uint8))
    display.publish(7, dominant=b, nondominant=a)
    r = client.get("/api/stream/nondominant.mjpg?view=console&frames=1")
    assert parse_browser_parts(r.content) == [a]
    r = client.get("/api/stream/dominant.mjpg?view=console&frames=1")
    assert parse_browser_parts(r.content) == [b]
    # two parts: the one published, then the next as it is published
    c = render.to_jpeg(np.full((240, 320, 3), 90, np.uint8))
    later = threading.Timer(0.2, lambda: display.publish(8, dominant=c, nondominant=a))
    later.start()
    r = client.get("/api/stream/dominant.mjpg?view=console&frames=2")
    later.join()
    assert parse_browser_parts(r.content) == [b, c]
    for bad in ("layers=fovea", "framing=tools"):
        r = client.get(f"/api/stream/dominant.mjpg?view=console&frames=1&{bad}")
        assert r.status_code == 422
        assert r.json()["detail"][0]["field"] == bad.split("=")[0]
    # the console's origin may read the stream and post clicks (CORS); another may not
    ok = client.get("/api/health", headers={"Origin": "http://localhost:9"})
    assert ok.headers["access-control-allow-origin"] == "http://localhost:9"
    other = client.get("/api/health", headers={"Origin": "http://evil.example"})
    assert "access-control-allow-origin" not in other.headers


def test_mjpeg_waits_for_each_new_frame(client, session) -> None:
    step(client, session, 2)
    got: list[bytes] = []

    def read() -> None:
        got.append(client.get("/api/stream/dominant.mjpg?frames=2").content)

    th = threading.Thread(target=read)
    th.start()
    time.sleep(0.4)
    assert th.is_alive(), "a paused session has no second frame to send"
    step(client, session, 1)
    th.join(10)
    assert not th.is_alive()
    parts = parse_parts(got[0])
    assert len(parts) == 2
    for _, _, body in parts:
        assert decode(body).shape == (240, 320, 3)
    assert parts[0][2] != parts[1][2]


def test_mjpeg_streams_while_running(client, session) -> None:
    client.post("/api/control/resume")
    with client.stream("GET", "/api/stream/nondominant.mjpg") as r:
        assert r.status_code == 200
        it = r.iter_bytes()
        headers, body, _ = read_part(it)
        assert decode(body).shape == (240, 320, 3)
    r = client.get("/api/stream/nondominant.mjpg?frames=3")
    assert len(parse_parts(r.content)) == 3


# --- events ----------------------------------------------------------------------------------
def test_events_deliver_frames(client, session) -> None:
    client.post("/api/control/resume")
    r = client.get("/api/events?limit=4")
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/event-stream")
    events = sse_events(r.text.split("\n"))
    assert events[0][0] == "hello" and events[0][1]["source"] == "sim:A"
    frames = [d for k, d in events[1:] if k == "frame"]
    assert len(events) == 5 and len(frames) >= 3
    keys = {"frame", "index", "t", "motion", "selected_id", "tracked_id", "n_targets", "wall"}
    assert keys <= set(frames[0])
    idx = [f["index"] for f in frames]
    assert idx == sorted(idx) and len(set(idx)) == len(idx)
    assert frames[0]["motion"] in {"static_search", "ballistic", "saccade", "smooth_pursuit"}


@pytest.fixture
def live(session, monkeypatch) -> list:
    """The session's current subscribers made by the API (subscribe wrapped to count)."""
    subs: list = []
    subscribe = session.subscribe

    def counting(fn):
        subs.append(fn)
        unsub = subscribe(fn)

        def unsubscribe():
            subs.remove(fn)
            unsub()

        return unsubscribe

    monkeypatch.setattr(session, "subscribe", counting)
    return subs


def test_events_params_control_and_unsubscribe(client, session, live) -> None:
    with client.stream("GET", "/api/events?limit=3") as r:
        lines = r.iter_lines()
        kind, hello = next_event(lines)
        assert kind == "hello" and hello["paused"] is True and len(live) == 1
        assert client.patch("/api/params", json={"a4": 0.07}).status_code == 200
        kind, data = next_event(lines)
        assert kind == "params" and data["a4"] == 0.07 and data == session.params.to_dict()
        client.post("/api/control/step")
        got = {next_event(lines)[0], next_event(lines)[0]}
        assert got == {"control", "frame"}
    wait_until(lambda: not live, what="unsubscribe after the stream ended")
    # a client that leaves mid-stream is unsubscribed too
    with client.stream("GET", "/api/events") as r:
        lines = r.iter_lines()
        assert next_event(lines)[0] == "hello"
        assert len(live) == 1
    wait_until(lambda: not live, what="unsubscribe after disconnect")
    client.post("/api/control/resume")
    with client.stream("GET", "/api/stream/dominant.mjpg") as r:
        chunks = r.iter_bytes()
        read_part(chunks)
        assert len(live) == 1
    wait_until(lambda: not live, what="MJPEG unsubscribe after disconnect")


def test_real_server_disconnect_unsubscribes(session, live) -> None:
    import httpx
    import uvicorn

    server = uvicorn.Server(
        uvicorn.Config(create_api(session), host="127.0.0.1", port=0, log_level="warning")
    )
    th = threading.Thread(target=server.run, daemon=True)
    th.start()
    try:
        wait_until(lambda: server.started, what="server start")
        port = server.servers[0].sockets[0].getsockname()[1]
        base = f"http://127.0.0.1:{port}"
        with httpx.stream("GET", base + "/api/events", timeout=5) as r:
            lines = r.iter_lines()  # kept: dropping the iterator closes the response
            assert next_event(lines)[0] == "hello"
            assert len(live) == 1
        wait_until(lambda: not live, what="SSE unsubscribe")
        session.step(2)
        wait_until(lambda: session.frames_done >= 2)
        with httpx.stream("GET", base + "/api/stream/dominant.mjpg", timeout=5) as r:
            chunks = r.iter_bytes()  # kept: dropping the iterator closes the response
            assert decode(read_part(chunks)[1]).shape == (240, 320, 3)
            time.sleep(0.1)
            assert len(live) == 1  # now idle: paused, no new frame
        wait_until(lambda: not live, what="MJPEG unsubscribe")
    finally:
        server.should_exit = True
        th.join(5)


# --- page, docs, token -----------------------------------------------------------------------
def test_page(session) -> None:
    client = TestClient(create_api(session, console_url="http://lab.example:8080/?a=1&b=2"))
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    page = r.text
    nd, d = page.index("/api/stream/nondominant.mjpg"), page.index("/api/stream/dominant.mjpg")
    assert nd < d  # non-dominant | dominant, as in the paper
    assert "Non-dominant" in page and "Dominant" in page
    assert 'href="/docs"' in page and "/api/events" in page and "/api/state" in page
    assert "http://lab.example:8080/?a=1&amp;b=2" in page
    plain = TestClient(create_api(session)).get("/").text
    assert "lab.example" not in plain
    for external in ('src="http', "src='http", 'href="http', "@import", "url(http"):
        assert external not in plain


def test_docs_and_openapi(client) -> None:
    r = client.get("/docs")
    assert r.status_code == 200 and "/openapi.json" in r.text
    paths = client.get("/openapi.json").json()["paths"]
    for p in [
        "/api/health",
        "/api/state",
        "/api/params",
        "/api/params/reset",
        "/api/presets",
        "/api/presets/{name}",
        "/api/presets/{name}/load",
        "/api/control/{action}",
        "/api/attend/{target_id}",
        "/api/attend-at",
        "/api/attend",
        "/api/metrics",
        "/api/sources",
        "/api/source",
        "/api/stream/dominant.mjpg",
        "/api/stream/nondominant.mjpg",
        "/api/events",
    ]:
        assert p in paths, p
    assert set(paths["/api/params"]) == {"get", "put", "patch"}


def test_token(session) -> None:
    client = TestClient(create_api(session, token="s3cret"))
    assert client.get("/api/health").status_code == 200
    auth = {"Authorization": "Bearer s3cret"}
    for method, url in [
        ("GET", "/api/state"),
        ("GET", "/api/params"),
        ("GET", "/"),
        ("GET", "/docs"),
        ("GET", "/openapi.json"),
        ("GET", "/api/events?limit=1"),
        ("GET", "/api/stream/dominant.mjpg?frames=1"),
        ("POST", "/api/control/step"),
        ("PATCH", "/api/params"),
    ]:
        r = client.request(method, url, json={"a3": 0.5} if method == "PATCH" else None)
        assert r.status_code == 401, url
        assert r.json()["detail"][0]["field"] == "token"
        assert r.headers["www-authenticate"] == "Bearer"
        wrong = client.request(method, url, headers={"Authorization": "Bearer nope"})
        assert wrong.status_code == 401, url
    assert session.frames_done == 0 and session.params.a3 != 0.5
    assert client.get("/api/state", headers=auth).status_code == 200
    assert client.get("/api/state?token=s3cret").status_code == 200
    assert client.get("/api/state?token=s3cre").status_code == 401
    r = client.patch("/api/params", json={"a3": 0.5}, headers=auth)
    assert r.status_code == 200 and session.params.a3 == 0.5
    assert client.get("/?token=s3cret").status_code == 200
    docs = client.get("/docs?token=s3cret")
    assert docs.status_code == 200 and "/openapi.json?token=s3cret" in docs.text
    schema = client.get("/openapi.json", headers=auth).json()
    assert schema["components"]["securitySchemes"]["bearer"]["scheme"] == "bearer"
    # without a token nothing is asked
    assert TestClient(create_api(session)).get("/api/state").status_code == 200


def test_docs_page_is_served_offline() -> None:
    """/docs uses Swagger UI files shipped in a package, not a CDN."""
    from fastapi.testclient import TestClient

    from app.api import create_api
    from app.session import Session

    client = TestClient(create_api(Session("sim:A", realtime=False), token="t0k"))
    page = client.get("/docs?token=t0k")
    assert page.status_code == 200
    assert "cdn" not in page.text.lower()
    js = client.get("/docs-assets/swagger-ui-bundle.js")
    assert js.status_code == 200 and len(js.content) > 100_000
    assert client.get("/openapi.json").status_code == 401  # the schema still needs the token


def test_recording_routes(tmp_path) -> None:
    """Start/stop a recording through the API, then list, describe, download, rename,
    delete it; ids cannot reach outside the recordings folder."""
    import time

    from fastapi.testclient import TestClient

    from app.api import create_api
    from app.recordings import open_recording
    from app.session import Session

    folder = tmp_path / "recs"
    session = Session("sim:A", realtime=False, recordings_dir=folder, presets_dir=tmp_path)
    session.start()
    try:
        client = TestClient(create_api(session))
        r = client.post("/api/recording/start")
        assert r.status_code == 200 and r.json()["recording"] is True
        assert client.post("/api/recording/start").status_code == 422  # already recording
        start = session.frames_done
        end = time.monotonic() + 10
        while session.frames_done < start + 30 and time.monotonic() < end:
            time.sleep(0.01)
        r = client.post("/api/recording/stop")
        assert r.status_code == 200 and r.json()["recording"] is False
        path = r.json()["last"]
        listing = client.get("/api/recordings").json()["recordings"]
        assert [x["name"] for x in listing] == [path.rsplit("/", 1)[1]]
        rec_id = listing[0]["id"]
        info = client.get(f"/api/recordings/{rec_id}").json()
        assert info["frames"] == open_recording(path).n_frames >= 30
        # listed in whole milliseconds (the frame times' sum read 4.119999 s)
        exact = open_recording(path).duration_s
        assert info["duration_s"] == round(exact, 3) and exact > 0.5
        assert info["source"] == "sim:A" and info["size"] > 0
        blob = client.get(f"/api/recordings/{rec_id}/download")
        assert blob.status_code == 200 and blob.content[:8] == b"\x89MCAP0\r\n"
        for bad in ("..%2F..%2Fetc%2Fpasswd", "%2Eevil", "a%2F..%2F..%2Fx"):
            assert client.get(f"/api/recordings/{bad}").status_code in (404, 422)
        assert client.get("/api/recordings/missing").status_code == 404
        r = client.post(f"/api/recordings/{rec_id}/rename", json={"name": "../escape"})
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "name"  # at fault
        r = client.post(f"/api/recordings/{rec_id}/rename", json={"name": "first run"})
        assert r.status_code == 200 and r.json()["id"] == "first run"
        assert (folder / "first run.mcap").is_file()
        # the last recording's path follows its file (it named the old one); another
        # recording's rename leaves it alone
        last = client.get("/api/recording").json()["last"]
        assert Path(last).resolve() == (folder / "first run.mcap").resolve()
        (folder / "other.mcap").write_bytes((folder / "first run.mcap").read_bytes())
        assert client.post("/api/recordings/other/rename", json={"name": "o2"}).status_code == 200
        assert client.get("/api/recording").json()["last"] == last
        assert client.delete("/api/recordings/o2").status_code == 200
        assert client.get("/api/recording").json()["last"] == last
        assert client.delete("/api/recordings/first run").status_code == 200
        assert list(folder.iterdir()) == []
        assert client.get("/api/recording").json()["last"] is None
    finally:
        session.stop()


# --- head home and limits ----------------------------------------------------------------------
def _off_centre_deg(state: dict) -> float:
    h = state["result"]["head"]
    return math.degrees(max(abs(h["tilt"]), abs(h["verg_dom"]), abs(h["verg_nondom"])))


def test_post_head_home_brings_the_simulated_head_to_the_centre(client, session) -> None:
    for _ in range(60):  # scenario A: the head follows the target away from the centre
        step(client, session, 5)
        if _off_centre_deg(client.get("/api/state").json()) > 2.0:
            break
    assert _off_centre_deg(client.get("/api/state").json()) > 2.0
    r = client.post("/api/head/home")
    assert r.status_code == 200
    step(client, session)  # this frame commands the ballistic motion home
    st = client.get("/api/state").json()
    assert st["result"]["motion"] == "ballistic" and st["result"]["command"]["kind"] == "position"
    for _ in range(20):  # the move takes a few frames (300 deg/s, 3000 deg/s^2)
        step(client, session)
        st = client.get("/api/state").json()
        if not st["result"]["head"]["ballistic"]:
            break
    assert st["result"]["motion"] != "smooth_pursuit"  # the reference frame at home
    assert _off_centre_deg(st) <= 0.5


def test_state_warns_of_an_axis_near_its_limit() -> None:
    from app.session.summaries import limit_warnings

    ranges = {"tilt": (-30.0, 30.0), "verg_dom": (-45.0, 45.0)}
    assert limit_warnings({"tilt": 28.5, "verg_dom": -10.0}, ranges) == [
        "tilt at 28.5°, 1.5° from its limit 30.0°"
    ]
    assert limit_warnings({"tilt": -27.0, "verg_dom": -44.0}, ranges, 2.0) == [
        "verg_dom at -44.0°, 1.0° from its limit -45.0°"
    ]
    assert limit_warnings({"tilt": 0.0}, None) == []


def test_state_lists_the_simulated_heads_ranges_and_no_warning_at_the_centre(
    client, session
) -> None:
    step(client, session)
    assert session.angle_ranges() == {
        "tilt": (-30.0, 30.0),
        "verg_dom": (-45.0, 45.0),
        "verg_nondom": (-45.0, 45.0),
    }
    assert client.get("/api/state").json()["limit_warnings"] == []
