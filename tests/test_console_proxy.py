"""With a token the viser console is served behind it on the API port (``/console/``)."""

from __future__ import annotations

import asyncio

import httpx
import pytest
import websockets
from playwright.sync_api import sync_playwright

from app.console_proxy import COOKIE
from app.server import start_servers
from app.session import Session
from tests.chromium import ARGS, ARTIFACTS, CHROMIUM, shown_frame, wait_for

TOKEN = "s3cret-token"


@pytest.fixture(scope="module")
def servers(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("proxy")
    session = Session("sim:B", realtime=True, presets_dir=tmp, recordings_dir=tmp)
    handle = start_servers(session, port=0, api_port=0, token=TOKEN)
    handle.console.frame_code = True
    yield handle
    handle.stop()


def test_console_page_needs_the_token_and_sets_the_cookie(servers) -> None:
    assert servers.console_url == f"{servers.api_url}/console/?token={TOKEN}"
    base = servers.api_url
    assert httpx.get(f"{base}/console/").status_code == 401
    assert httpx.get(f"{base}/console/?token=wrong").status_code == 401
    r = httpx.get(f"{base}/console/?token={TOKEN}")
    assert r.status_code == 200 and "<html" in r.text.lower()
    assert r.cookies.get(COOKIE) == TOKEN
    assert "httponly" in r.headers["set-cookie"].lower()
    # the same page as viser's own
    assert r.text == httpx.get(servers.local_console_url + "/").text
    again = httpx.get(f"{base}/console/", cookies={COOKIE: TOKEN})
    assert again.status_code == 200


def test_console_socket_needs_the_token(servers) -> None:
    url = servers.api_url.replace("http://", "ws://") + "/console"

    async def try_connect(headers: dict[str, str]) -> bytes | str:
        async with websockets.connect(
            url, additional_headers=headers, subprotocols=["viser-v1.1.1"]
        ) as ws:
            return await asyncio.wait_for(ws.recv(), 10)

    with pytest.raises(websockets.exceptions.InvalidStatus):
        asyncio.run(try_connect({}))
    with pytest.raises(websockets.exceptions.InvalidStatus):
        asyncio.run(try_connect({"Cookie": f"{COOKIE}=wrong"}))
    first = asyncio.run(try_connect({"Cookie": f"{COOKIE}={TOKEN}"}))
    assert len(first) > 0  # viser's first state message, relayed


def test_console_loads_behind_the_token_in_chromium(servers) -> None:
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(servers.console_url)
            page.wait_for_selector("#otelo-dominant", timeout=30_000)
            assert wait_for(lambda: page.get_by_text("Otelo console").count() >= 1, 30)
            assert wait_for(lambda: shown_frame(page) is not None, 30)
            n0 = shown_frame(page)
            assert wait_for(lambda: shown_frame(page) >= n0 + 5, 10), "images must update"
            ARTIFACTS.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(ARTIFACTS / "console-behind-token.png"))
            # the streams' address follows the page's host, not the one the server knows
            # (a browser elsewhere reaches a wildcard-bound API by the machine's name)
            other = servers.console_url.replace("127.0.0.1", "localhost")
            page.goto(other)
            page.wait_for_selector("#otelo-dominant", timeout=30_000)
            src = page.locator("#otelo-dominant").get_attribute("src")
            assert wait_for(
                lambda: (
                    page.locator("#otelo-dominant")
                    .evaluate("e => e.src")
                    .startswith(f"http://localhost:{servers.api_port}/api/stream/dominant.mjpg")
                ),
                10,
            ), src
            assert wait_for(lambda: shown_frame(page) is not None, 30)
        finally:
            browser.close()
