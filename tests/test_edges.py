"""Robust edges of the API: odd recordings-folder entries, hostile bodies, confinement of
``replay:`` and downloads to the recordings folder, head status beside the source's."""

from __future__ import annotations

import os
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

from app.api import create_api
from app.bodies import MAX_BODY, MAX_DEPTH
from app.loop import ThreadRunner as Runner
from app.recordings import Recorder, RecordingCatalog
from app.server import start_servers
from app.session import Session
from tracker import Params
from tracker.sim import Simulator

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")
JSON = {"Content-Type": "application/json"}


def _record(path: Path, seconds: float = 0.4) -> Path:
    """A short real recording of scenario A (10 frames)."""
    params = Params.preset("25fps")
    runner = Runner(Simulator("A", fps=25, duration=seconds, seed=1), params=params)
    with Recorder(path, source="sim:A", scenario="A", seed=1, fps=25.0, params=params) as rec:
        rec.attach(runner)
        runner.run()
    return path


@pytest.fixture(scope="module")
def odd_folder(tmp_path_factory) -> Path:
    """A recordings folder with one good recording, one damaged file and every odd entry."""
    root = tmp_path_factory.mktemp("odd")
    folder = root / "recs"
    folder.mkdir()
    _record(folder / "good.mcap")
    (folder / "junk.mcap").write_bytes(b"not an mcap file")  # listed, unreadable
    (folder / "x.mcap").mkdir()  # a directory
    os.symlink(folder / "gone.mcap", folder / "dangling.mcap")  # a link to nothing
    outside = _record(root / "outside.mcap")
    os.symlink(outside, folder / "link-out.mcap")  # a link out of the folder
    os.symlink("/etc/passwd", folder / "passwd.mcap")
    (folder / "-bad name!.mcap").write_bytes(b"x")  # no valid id
    return folder


SKIPPED = {
    "-bad name!.mcap": "not a recording id",
    "dangling.mcap": "link to nothing",
    "link-out.mcap": "out of the recordings folder",
    "passwd.mcap": "out of the recordings folder",
    "x.mcap": "not a regular file",
}


def test_catalog_skips_and_reports_odd_entries(odd_folder) -> None:
    cat = RecordingCatalog(odd_folder)
    listed = {r["name"]: r for r in cat.list()}
    assert set(listed) == {"good.mcap", "junk.mcap"}
    assert listed["good.mcap"]["readable"] and listed["good.mcap"]["frames"] == 10
    assert listed["junk.mcap"]["readable"] is False
    skipped = {s["name"]: s["reason"] for s in cat.skipped()}
    assert set(skipped) == set(SKIPPED)
    for name, words in SKIPPED.items():
        assert words in skipped[name], (name, skipped[name])
    # nothing about the files the links point to
    assert all("passwd" not in why and "outside" not in why for why in skipped.values())


@pytest.fixture(scope="module")
def odd_client(odd_folder, tmp_path_factory):
    session = Session(
        "sim:A",
        realtime=False,
        recordings_dir=odd_folder,
        presets_dir=tmp_path_factory.mktemp("presets"),
    )
    session.start(paused=True)
    yield TestClient(create_api(session)), session
    session.stop()


def test_recordings_and_sources_routes_list_around_odd_entries(odd_client, odd_folder) -> None:
    client, _ = odd_client
    r = client.get("/api/recordings")
    assert r.status_code == 200
    body = r.json()
    assert {x["name"] for x in body["recordings"]} == {"good.mcap", "junk.mcap"}
    assert {x["name"] for x in body["skipped"]} == set(SKIPPED)
    r = client.get("/api/sources")
    assert r.status_code == 200
    replays = [s for s in r.json()["sources"] if s.startswith("replay:")]
    assert replays == [f"replay:{odd_folder / 'good.mcap'}"]


@pytest.mark.parametrize("rec_id", ["x", "dangling", "link-out", "passwd"])
def test_odd_entries_cannot_be_described_or_downloaded(odd_client, rec_id) -> None:
    client, _ = odd_client
    for url in (f"/api/recordings/{rec_id}", f"/api/recordings/{rec_id}/download"):
        r = client.get(url)
        assert r.status_code == 404, (url, r.status_code)
        assert r.json()["detail"][0]["field"] == "id"
        assert "root:" not in r.text  # /etc/passwd's content never comes back


def test_replay_is_confined_to_the_recordings_folder(odd_client, odd_folder) -> None:
    client, session = odd_client
    outside = odd_folder.parent / "outside.mcap"
    messages = []
    for spec in (
        "/etc/passwd",
        "/etc/nothing-here.mcap",
        str(outside),
        "../outside.mcap",
        "link-out",
        "passwd.mcap",
        "x",
        ".",
        "a\x00b",
        "/good.mcap",  # an absolute path is taken as given
    ):
        r = client.post("/api/source", json={"source": f"replay:{spec}"})
        assert r.status_code == 422, spec
        d = r.json()["detail"][0]
        assert d["field"] == "source"
        messages.append(d["message"].replace(repr(spec), "SPEC"))
        assert session.source == "sim:A"
    # one message for all: nothing says whether or how big a file outside is
    assert len(set(messages)) == 1, messages
    assert "bytes" not in messages[0] and "MCAP" not in messages[0]
    r = client.post("/api/source", json={"source": "replay:good"})
    assert r.status_code == 200
    assert session.source == f"replay:{odd_folder / 'good.mcap'}"
    assert client.post("/api/source", json={"source": "sim:A"}).status_code == 200


def test_otelo_starts_with_odd_entries_and_survives_new_ones(odd_folder, tmp_path) -> None:
    folder = tmp_path / "recs"
    folder.mkdir()
    (folder / "x.mcap").mkdir()
    os.symlink(odd_folder.parent / "outside.mcap", folder / "out.mcap")
    session = Session("sim:A", realtime=True, recordings_dir=folder, presets_dir=tmp_path)
    handle = start_servers(session, port=0, api_port=0)
    try:
        for route in ("/api/recordings", "/api/sources"):
            assert httpx.get(handle.api_url + route).status_code == 200
        os.symlink(folder / "nothing.mcap", folder / "new-dangling.mcap")  # while running
        r = httpx.get(handle.api_url + "/api/recordings")
        assert r.status_code == 200
        assert {x["name"] for x in r.json()["skipped"]} == {
            "x.mcap",
            "out.mcap",
            "new-dangling.mcap",
        }
        assert httpx.get(handle.api_url + "/api/sources").status_code == 200
    finally:
        handle.stop()


# --- hostile bodies ----------------------------------------------------------------------------
@pytest.fixture
def client(tmp_path):
    session = Session("sim:A", realtime=False, recordings_dir=tmp_path, presets_dir=tmp_path)
    session.start(paused=True)
    _record(tmp_path / "take.mcap")
    yield TestClient(create_api(session)), session
    session.stop()


JSON_ROUTES = [
    ("PUT", "/api/params"),
    ("PATCH", "/api/params"),
    ("POST", "/api/source"),
    ("POST", "/api/recordings/take/rename"),
    ("POST", "/api/review/seek"),
]


def _unchanged(session: Session, tmp_path: Path) -> tuple:
    return (session.params.to_dict(), session.source, sorted(p.name for p in tmp_path.iterdir()))


@pytest.mark.parametrize(("method", "url"), JSON_ROUTES)
@pytest.mark.parametrize(
    ("body", "status", "field", "words"),
    [
        (b"[" * 5000, 422, "body", f"deeper than {MAX_DEPTH}"),
        (b"[" * 5000 + b"]" * 5000, 422, "body", f"deeper than {MAX_DEPTH}"),
        (b'{"a":' * 3000 + b"1" + b"}" * 3000, 422, "body", f"deeper than {MAX_DEPTH}"),
        (b'{"name": "\xff\xfe"}', 422, "body", "UTF-8"),
        (b'{"x": "' + b"a" * (MAX_BODY + 1) + b'"}', 413, "body", str(MAX_BODY)),
        (b'{"a": 1', 422, "body", "invalid JSON"),
    ],
    ids=["open-brackets", "deep-array", "deep-object", "bad-utf8", "too-large", "truncated"],
)
def test_hostile_bodies_get_4xx_and_change_nothing(
    client, tmp_path, method, url, body, status, field, words
) -> None:
    api, session = client
    before = _unchanged(session, tmp_path)
    r = api.request(method, url, content=body, headers=JSON)
    assert r.status_code == status, r.text[:200]
    detail = r.json()["detail"][0]
    assert detail["field"] == field and words in detail["message"], detail
    assert _unchanged(session, tmp_path) == before


@pytest.mark.parametrize(
    ("url", "body", "field"),
    [
        ("/api/recordings/take/rename", b'{"name": 1e400}', "name"),
        ("/api/recordings/take/rename", b'{"name": ' + b"9" * 5000 + b"}", "name"),
        ("/api/recordings/take/rename", b'{"name": ["a"]}', "name"),
        ("/api/recordings/take/rename", b'{"name": "x", "extra": 1}', "extra"),
        ("/api/recordings/take/rename", b"{}", "name"),
        ("/api/source", b'{"source": ' + b"1" * 5000 + b"}", "source"),
    ],
)
def test_wrong_values_name_the_field(client, tmp_path, url, body, field) -> None:
    api, session = client
    before = _unchanged(session, tmp_path)
    r = api.post(url, content=body, headers=JSON)
    assert r.status_code == 422, r.text
    assert r.json()["detail"][0]["field"] == field
    assert _unchanged(session, tmp_path) == before


@pytest.mark.parametrize(("name", "digits"), [("a1", 5000), ("hold_frames", 4400)])
def test_huge_numbers_in_params_name_the_field(client, name, digits) -> None:
    api, session = client
    before = session.params.to_dict()
    body = b'{"' + name.encode() + b'": ' + b"7" * digits + b"}"
    r = api.patch("/api/params", content=body, headers=JSON)
    assert r.status_code == 422
    d = r.json()["detail"][0]
    info = {f.name: f for f in Params.fields_info()}[name]
    assert d["field"] == name and f"{info.max:g}" in d["message"], d
    assert session.params.to_dict() == before


def test_rename_still_works(client, tmp_path) -> None:
    api, _ = client
    r = api.post("/api/recordings/take/rename", json={"name": "take two"})
    assert r.status_code == 200 and r.json()["id"] == "take two"
    assert (tmp_path / "take two.mcap").is_file()


# --- head status ---------------------------------------------------------------------------------
class FaultyHead:
    """A head driver in a serial fault."""

    def status(self) -> dict:
        return {"ok": False, "state": "fault", "message": "no reply from servo 2"}

    def estop(self) -> None: ...


def test_head_status_shows_in_state_and_source(tmp_path) -> None:
    session = Session("sim:A", realtime=False, presets_dir=tmp_path, head=FaultyHead())
    session.start(paused=True)
    try:
        api = TestClient(create_api(session))
        state = api.get("/api/state").json()
        assert state["head_status"]["state"] == "fault"
        assert state["head_status"]["message"] == "no reply from servo 2"
        src = api.get("/api/source").json()
        assert src["ok"] is False and src["head"]["state"] == "fault"
    finally:
        session.stop()
    plain = Session("sim:A", realtime=False, presets_dir=tmp_path)
    plain.start(paused=True)
    try:
        api = TestClient(create_api(plain))
        assert api.get("/api/state").json()["head_status"] is None
        src = api.get("/api/source").json()
        assert src["ok"] is True and src["head"] is None
    finally:
        plain.stop()


# --- the schema documents the errors ------------------------------------------------------------
def test_openapi_documents_the_error_responses_and_bodies_match(client) -> None:
    import jsonschema_rs  # comes with schemathesis (the test extra)

    api, _ = client
    schema = api.get("/openapi.json").json()
    error = schema["components"]["schemas"]["Error"]
    assert "HTTPValidationError" not in schema["components"]["schemas"]
    paths = schema["paths"]
    cases = [
        ("get", "/api/recordings/{rec_id}", "/api/recordings/missing", None, 404),
        ("post", "/api/source", "/api/source", {"source": "sim:Z"}, 422),
        ("post", "/api/control/{action}", "/api/control/explode", None, 404),
        ("post", "/api/control/{action}", "/api/control/step?n=0", None, 422),
        ("patch", "/api/params", "/api/params", {"a1": 1000}, 422),
        ("post", "/api/review/seek", "/api/review/seek", {"frame": 1}, 422),
    ]
    for method, doc_path, url, body, status in cases:
        documented = paths[doc_path][method]["responses"]
        for code in ("400", str(status)):
            ref = documented[code]["content"]["application/json"]["schema"]["$ref"]
            assert ref == "#/components/schemas/Error", (doc_path, code)
        r = api.request(method.upper(), url, json=body)
        assert r.status_code == status, (url, r.text)
        jsonschema_rs.validate(error, r.json())
    assert {"403", "413", "415", "422"} <= set(paths["/api/source"]["post"]["responses"])
    r = api.request("OPTIONS", "/api/params")
    assert r.status_code == 405 and r.headers["allow"] == "GET, PATCH, PUT"
    jsonschema_rs.validate(error, r.json())


def test_serve_names_the_skipped_entries(tmp_path, capsys) -> None:
    from app.server import _report_skipped

    (tmp_path / "x.mcap").mkdir()
    session = Session("sim:A", realtime=False, recordings_dir=tmp_path, presets_dir=tmp_path)
    _report_skipped(session)
    err = capsys.readouterr().err
    assert f"{tmp_path / 'x.mcap'}: skipped (not a regular file)" in err


def test_a_value_out_of_range_is_refused_with_both_bounds() -> None:
    """Pydantic names one bound ("greater than or equal to 1"); the refusal gives the whole
    range, open where the bound is strict or missing, and the value."""
    from pydantic import Field

    from app.bodies import BodyError, _Body, validate

    class Body(_Body):
        whole: int = Field(default=1, ge=1, le=500)
        share: float = Field(default=0.5, gt=0.0, lt=1.0)
        seed: int = Field(default=0, ge=0)

    said = {}
    for field, value in [("whole", 0), ("whole", 501), ("share", 1.0), ("seed", -1)]:
        with pytest.raises(BodyError) as err:
            validate(Body, {field: value})
        said[field, value] = (err.value.field, err.value.message)
    assert said == {
        ("whole", 0): ("whole", "must be in [1, 500]; got 0"),
        ("whole", 501): ("whole", "must be in [1, 500]; got 501"),
        ("share", 1.0): ("share", "must be in (0.0, 1.0); got 1.0"),
        ("seed", -1): ("seed", "must be in [0, inf); got -1"),
    }


def test_a_query_parameter_out_of_range_is_refused_with_its_range(client) -> None:
    """As a body's field: ``step?n=0`` had said pydantic's "Input should be greater than or
    equal to 1" (a new-user trial); the range and the value now, and nothing is stepped."""
    api, session = client
    before = api.get("/api/state").json()["frame"]
    for url, field, said in [
        ("/api/control/step?n=0", "n", "must be in [1, 10000]; got 0"),
        ("/api/control/step?n=10001", "n", "must be in [1, 10000]; got 10001"),
        ("/api/attend-at?x=1&y=1&frame=-1", "frame", "must be in [0, inf); got -1"),
    ]:
        r = api.post(url)
        assert r.status_code == 422 and r.json()["detail"] == [{"field": field, "message": said}]
    assert api.get("/api/state").json()["frame"] == before


def test_of_several_bounds_the_tightest_is_said() -> None:
    """A constraint in the type (gt 0) and one on the field (ge 2, le 9; lt 20 in the type):
    the range said is [2, 9], and 1 (inside (0, inf)) is refused with it."""
    from typing import Annotated

    from pydantic import Field

    from app.bodies import BodyError, _Body, validate

    class Body(_Body):
        n: Annotated[int, Field(gt=0, lt=20)] = Field(default=5, ge=2, le=9)

    for value in (1, 10):
        with pytest.raises(BodyError) as err:
            validate(Body, {"n": value})
        assert err.value.message == f"must be in [2, 9]; got {value}"
