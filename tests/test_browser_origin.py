"""In real Chromium: the console's own pages change the session with the right Origin and
Content-Type, and a page of another site, open in the same browser, changes nothing."""

from __future__ import annotations

import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest
import viser
from playwright.sync_api import sync_playwright

from app.server import start_servers
from app.session import Session
from tests.chromium import ARGS, CHROMIUM, wait_for

VISER_PROTOCOL = f"viser-v{viser.__version__}"  # what viser's own client offers


class _EvilPage(BaseHTTPRequestHandler):
    html = b""

    def do_GET(self) -> None:  # noqa: N802 - http.server's name
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.send_header("Content-Length", str(len(self.html)))
        self.end_headers()
        self.wfile.write(self.html)

    def log_message(self, *args) -> None:
        pass


@pytest.fixture
def evil_site():
    """Another site on this machine (``evil.localhost``: loopback for Chromium), so that
    the browser lets its page reach the console and only the console can refuse."""
    server = ThreadingHTTPServer(("127.0.0.1", 0), _EvilPage)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://evil.localhost:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


@pytest.fixture(scope="module")
def servers(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("origin")
    session = Session("sim:B", realtime=True, presets_dir=tmp, recordings_dir=tmp)
    handle = start_servers(session, port=0, api_port=0)
    yield handle
    handle.stop()


@pytest.fixture(scope="module")
def browser():
    assert Path(CHROMIUM).exists(), "Debian's chromium is needed (apt-get install chromium)"
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def _until(page, cond, timeout: float = 10.0):
    """``wait_for`` that lets Playwright deliver the page's events meanwhile."""
    for _ in range(int(timeout / 0.05)):
        got = cond()
        if got:
            return got
        page.wait_for_timeout(50)
    return cond()


def _changes(page, api_url: str) -> list[dict]:
    """Every state-changing request the page sends to the API, with its answer."""
    seen: list[dict] = []

    def on_response(resp) -> None:
        req = resp.request
        if req.url.startswith(api_url) and req.method in ("POST", "PUT", "PATCH", "DELETE"):
            headers = req.all_headers()
            seen.append(
                {
                    "path": req.url[len(api_url) :].split("?")[0],
                    "origin": headers.get("origin"),
                    "type": headers.get("content-type"),
                    "body": req.post_data,
                    "status": resp.status,
                }
            )

    page.on("response", on_response)
    return seen


def test_the_api_page_sends_same_origin_json(servers, browser) -> None:
    session = servers.session
    page = browser.new_page()
    seen = _changes(page, servers.api_url)
    page.goto(servers.api_url + "/")
    page.wait_for_selector("#source option", state="attached", timeout=20_000)
    session.resume()
    page.get_by_role("button", name="Pause", exact=True).click()
    assert wait_for(lambda: session.control_state()["paused"], 5)
    page.select_option("#source", "sim:A")
    assert wait_for(lambda: session.source == "sim:A", 10)
    assert _until(page, lambda: len(seen) >= 2, 5), seen
    by_path = {s["path"]: s for s in seen}
    for path in ("/api/control/pause", "/api/source"):
        s = by_path[path]
        assert s["origin"] == servers.api_url and s["status"] == 200, s
    assert by_path["/api/source"]["type"] == "application/json"
    assert by_path["/api/source"]["body"] == '{"source":"sim:A"}'
    page.close()


def test_the_viser_console_calls_the_api_from_its_own_origin(servers, browser) -> None:
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    seen = _changes(page, servers.api_url)
    page.goto(servers.console_url)
    img = page.locator("#otelo-dominant")
    img.wait_for(timeout=30_000)
    assert wait_for(lambda: img.evaluate("e => e.naturalWidth") > 0, 30)
    for _ in range(3):  # the panel may be re-rendered under the first click while it loads
        box = img.bounding_box()
        page.mouse.click(box["x"] + 5, box["y"] + 5)  # a corner: likely no target (422)
        if _until(page, lambda: seen, 5):
            break
    assert seen, "the click must post /api/attend-at"
    s = seen[0]
    assert s["path"] == "/api/attend-at"
    assert s["origin"] == f"http://127.0.0.1:{servers.console_port}"
    assert s["status"] in (200, 422), s
    page.close()


EVIL_PAGE = """<!doctype html><html><body>
<form id="f" method="POST" enctype="text/plain" action="{api}/api/source">
  <input name='{{"source":"sim:C","x":"' value='"}}'>
</form>
<script>
window.done = {{}};
fetch("{api}/api/control/resume", {{method: "POST", mode: "no-cors"}})
  .then(() => window.done.fetch = "sent", () => window.done.fetch = "blocked");
fetch("{api}/api/source", {{method: "POST", mode: "no-cors",
  body: new Blob(['{{"source": "sim:D"}}'])}})  // a body with no Content-Type at all
  .then(() => window.done.blob = "sent", () => window.done.blob = "blocked");
const ws = new WebSocket("ws://127.0.0.1:{console_port}", ["{protocol}"]);
ws.onmessage = () => window.done.ws = "message";
ws.onclose = () => {{ if (!window.done.ws) window.done.ws = "closed"; }};
</script></body></html>"""


def test_a_page_of_another_site_changes_nothing(servers, browser, evil_site) -> None:
    session = servers.session
    session.pause()
    before = (session.source, session.params.a3, session.control_state()["paused"])
    page = browser.new_page()
    seen = _changes(page, servers.api_url)
    page_html = EVIL_PAGE.format(
        api=servers.api_url, console_port=servers.console_port, protocol=VISER_PROTOCOL
    )
    _EvilPage.html = page_html.encode()
    page.goto(evil_site + "/")
    assert wait_for(lambda: page.evaluate("Object.keys(window.done).length") == 3, 15)
    done = page.evaluate("window.done")
    assert done == {"fetch": "sent", "blob": "sent", "ws": "closed"}, done  # no state sent
    page.evaluate("document.getElementById('f').submit()")
    assert _until(page, lambda: len(seen) >= 3, 10), seen
    for s in seen:  # the requests reached the API, which refused them
        assert s["status"] == 403, s
        assert s["origin"] in (evil_site, None), s  # no-cors: Playwright may not see it
    assert sorted(s["path"] for s in seen) == [
        "/api/control/resume",
        "/api/source",
        "/api/source",
    ]
    assert (session.source, session.params.a3, session.control_state()["paused"]) == before
    page.close()
