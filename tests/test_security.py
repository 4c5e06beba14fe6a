"""Web security of the console: no other site's page drives it, no rebinding name reaches it.

Every state-changing route of the API is found by iterating over the app's routes, so a
new route cannot escape the Origin check.
"""

from __future__ import annotations

import asyncio
import re

import httpx
import pytest
import viser
import websockets
from fastapi.routing import APIRoute
from fastapi.testclient import TestClient

from app.api import create_api
from app.console_proxy import COOKIE
from app.server import start_servers
from app.session import Session
from app.web_guard import UNSAFE_METHODS, WebGuard, allowed_hosts

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

EVIL = "http://evil.example"
CONSOLE = "http://127.0.0.1:8080"  # the viser console's origin given to create_api
VISER_PROTOCOL = f"viser-v{viser.__version__}"


class LatchedHead:
    """A head driver's e-stop interface: latched until released (counts the calls)."""

    def __init__(self) -> None:
        self.latched = True
        self.calls: list[str] = []

    def estop(self) -> None:
        self.calls.append("estop")
        self.latched = True

    def release(self) -> None:
        self.calls.append("release")
        self.latched = False

    def status(self) -> dict:
        return {"ok": not self.latched, "state": "estop" if self.latched else "ok"}


@pytest.fixture
def session(tmp_path):
    presets, recs = tmp_path / "presets", tmp_path / "recs"
    s = Session(
        "sim:A", realtime=False, presets_dir=presets, recordings_dir=recs, head=LatchedHead()
    )
    s.start(paused=True)
    s.save_preset("kept")
    yield s
    s.stop()


@pytest.fixture
def app(session):
    return create_api(
        session, console_url=CONSOLE, hosts=allowed_hosts("127.0.0.1"), console_port=None
    )


@pytest.fixture
def client(app):
    return TestClient(app, base_url="http://127.0.0.1:8081")


def unsafe_routes(app) -> list[tuple[str, str]]:
    """(method, concrete path) of every state-changing route, path parameters filled."""
    out = []
    for route in app.routes:
        if not isinstance(route, APIRoute):
            continue
        path = re.sub(r"\{[^}]+\}", "1", route.path)
        out += [(m, path) for m in sorted(route.methods & UNSAFE_METHODS)]
    return out


def snapshot(session: Session) -> dict:
    """Everything a state-changing route could change."""
    return {
        "control": session.control_state(),
        "params": session.params.to_dict(),
        "version": session.params_version,
        "frames": session.frames_done,
        "source": session.source,
        "presets": session.list_presets(),
        "recordings": sorted(p.name for p in session.recordings_dir.glob("*")),
        "head": (session.head.latched, list(session.head.calls)),
    }


def test_every_state_changing_route_is_found(app) -> None:
    routes = unsafe_routes(app)
    methods = {m for m, _ in routes}
    assert methods == {"POST", "PUT", "PATCH", "DELETE"}
    paths = {p for _, p in routes}
    for must in ("/api/head/release", "/api/control/1", "/api/source", "/api/params"):
        assert must in paths
    assert len(routes) >= 17  # today's count; a new route only adds


@pytest.mark.parametrize(
    "headers",
    [
        {"Origin": EVIL},
        {"Origin": "null"},
        {"Origin": "http://127.0.0.1:9999"},  # another local service's page
        {"Sec-Fetch-Site": "cross-site"},
        {"Sec-Fetch-Site": "same-site"},
    ],
    ids=["foreign", "null", "other-port", "cross-site-no-origin", "same-site-no-origin"],
)
def test_cross_origin_changes_are_refused_and_change_nothing(app, client, session, headers):
    before = snapshot(session)
    routes = unsafe_routes(app)
    for method, path in routes:
        body = {"source": "sim:B", "a3": 0.5, "name": "x", "frame": 0}
        r = client.request(method, path, json=body, headers=headers)
        assert r.status_code == 403, (method, path, r.status_code, r.text)
        assert r.json()["detail"][0]["field"] == "Origin"
    # the real ones, with the bodies they take
    client.patch("/api/params", json={"a3": 0.5}, headers=headers)
    client.post("/api/source", json={"source": "sim:B"}, headers=headers)
    client.post("/api/presets/kept/load", headers=headers)
    assert snapshot(session) == before


def test_the_console_origins_may_change(client, session) -> None:
    head = session.head
    # the console, its other spelling, the API's own page, and that page behind TLS
    for origin in (
        CONSOLE,
        "http://localhost:8080",
        "http://127.0.0.1:8081",
        "https://127.0.0.1:8081",
    ):
        head.latched = True
        r = client.post("/api/head/release", headers={"Origin": origin})
        assert r.status_code == 200, (origin, r.text)
        assert head.latched is False
    r = client.post("/api/control/step?n=2", headers={"Origin": "http://127.0.0.1:8081"})
    assert r.status_code == 200
    # curl and scripts send neither Origin nor Sec-Fetch-Site
    r = client.patch("/api/params", json={"a3": 0.5})
    assert r.status_code == 200 and session.params.a3 == 0.5
    r = client.post(
        "/api/control/pause", headers={"Sec-Fetch-Site": "same-origin", "Origin": CONSOLE}
    )
    assert r.status_code == 200


def test_reads_from_another_site_get_no_cors_grant(client) -> None:
    r = client.get("/api/state", headers={"Origin": EVIL})
    assert r.status_code == 200
    assert "access-control-allow-origin" not in r.headers
    ok = client.get("/api/state", headers={"Origin": CONSOLE})
    assert ok.headers["access-control-allow-origin"] == CONSOLE


@pytest.mark.parametrize("host", ["evil.example:8081", "evil.example", "127.0.0.1.nip.io:8081"])
def test_foreign_host_is_refused(app, session, host) -> None:
    client = TestClient(app, base_url="http://127.0.0.1:8081")
    before = snapshot(session)
    for method, url in [("GET", "/api/state"), ("GET", "/"), ("POST", "/api/control/step")]:
        r = client.request(method, url, headers={"Host": host})
        assert r.status_code == 400, (url, r.status_code)
        assert r.json()["detail"][0]["field"] == "Host"
    assert snapshot(session) == before
    for own in ("127.0.0.1:8081", "localhost:8081", "[::1]:8081", "LOCALHOST"):
        assert client.get("/api/health", headers={"Host": own}).status_code == 200


def test_allowed_hosts(monkeypatch) -> None:
    monkeypatch.setenv("OTELO_ALLOWED_HOSTS", "bench.lab, 10.0.0.7")
    names = allowed_hosts("192.168.1.20")
    assert {"127.0.0.1", "localhost", "::1", "192.168.1.20", "bench.lab", "10.0.0.7"} <= names
    assert "evil.example" not in names
    guard = WebGuard(hosts=names)
    assert guard.host_refusal("bench.lab:8081") is None
    assert guard.host_refusal("127.0.0.1:notaport").status == 400
    assert guard.host_refusal(None).status == 400


# --- real servers: both WebSockets and the Host check on the wire ---------------------------------
@pytest.fixture(scope="module")
def servers(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sec")
    session = Session("sim:A", realtime=True, presets_dir=tmp, recordings_dir=tmp)
    handle = start_servers(session, port=0, api_port=0)
    yield handle
    handle.stop()


@pytest.fixture(scope="module")
def token_servers(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sec-token")
    session = Session("sim:A", realtime=True, presets_dir=tmp, recordings_dir=tmp)
    handle = start_servers(session, port=0, api_port=0, token="t0ken")
    yield handle
    handle.stop()


async def _first_message(url: str, origin: str | None, headers: dict | None = None) -> bytes:
    async with websockets.connect(
        url,
        origin=origin,
        additional_headers=headers,
        subprotocols=[VISER_PROTOCOL],
        open_timeout=10,
    ) as ws:
        return await asyncio.wait_for(ws.recv(), 10)


def _refused_status(url: str, origin: str | None, headers: dict | None = None) -> int:
    with pytest.raises(websockets.exceptions.InvalidStatus) as info:
        asyncio.run(_first_message(url, origin, headers))
    return info.value.response.status_code


def test_viser_websocket_refuses_a_foreign_origin(servers) -> None:
    url = f"ws://127.0.0.1:{servers.console_port}"
    assert _refused_status(url, EVIL) == 403
    assert _refused_status(url, f"http://127.0.0.1:{servers.api_port + 1}") == 403
    assert _refused_status(url, None, {"Sec-Fetch-Site": "cross-site"}) == 403
    # the console's own page connects, and so does a tool without Origin
    own = asyncio.run(_first_message(url, f"http://127.0.0.1:{servers.console_port}"))
    assert len(own) > 0
    assert len(asyncio.run(_first_message(url, None))) > 0


def test_viser_refuses_a_foreign_host(servers) -> None:
    base = f"http://127.0.0.1:{servers.console_port}"
    r = httpx.get(base + "/", headers={"Host": f"evil.example:{servers.console_port}"})
    assert r.status_code == 400 and "Host" in r.text
    ok = httpx.get(base + "/")
    assert ok.status_code == 200 and "<html" in ok.text.lower()


def test_api_refuses_a_foreign_host_and_origin_on_the_wire(servers) -> None:
    base = servers.api_url
    session = servers.session
    r = httpx.get(f"{base}/api/state", headers={"Host": f"evil.example:{servers.api_port}"})
    assert r.status_code == 400
    paused = session.control_state()["paused"]
    r = httpx.post(f"{base}/api/control/pause", headers={"Origin": EVIL})
    assert r.status_code == 403 and session.control_state()["paused"] == paused


def test_console_proxy_websocket_refuses_a_foreign_origin(token_servers) -> None:
    url = token_servers.api_url.replace("http://", "ws://") + "/console"
    cookie = {"Cookie": f"{COOKIE}=t0ken"}
    assert _refused_status(url, EVIL, cookie) == 403
    assert _refused_status(url, None, {**cookie, "Sec-Fetch-Site": "cross-site"}) == 403
    first = asyncio.run(_first_message(url, token_servers.api_url, cookie))
    assert len(first) > 0


def test_token_cookie_is_strict(token_servers) -> None:
    r = httpx.get(f"{token_servers.api_url}/console/?token=t0ken")
    assert r.status_code == 200
    cookie = r.headers["set-cookie"].lower()
    assert "samesite=strict" in cookie and "httponly" in cookie and "path=/" in cookie
