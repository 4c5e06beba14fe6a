"""``otelo bench --console``: the console's cost to the engine, and frame-to-screen latency.

1. Engine rate with 0 and with N browser clients (headless Chromium pages on the viser
   console), at full speed and live at 25 fps. The clients' share of the machine is part of
   the measurement: on 2 cores the browsers compete with the engine for CPU.
2. Latency at 25 fps with one client: the console shows the frame counter beside the
   images; the page records, with ``Date.now()``, when each new value appears; the server
   records, with ``time.time()`` (the same clock), when that frame was produced.
   latency = shown - produced, p50 and p95 over the run.
"""

from __future__ import annotations

import re
import statistics
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

__all__ = ["run_console_bench"]

_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

_WATCH = """(uuid) => {
    window.__seen = [];
    const root = document.getElementById(uuid);
    const read = () => root.value ?? root.querySelector('input')?.value;
    let last = null;
    const tick = () => {
        const v = read();
        if (v !== last) { last = v; window.__seen.push([Date.now(), Number(v)]); }
    };
    setInterval(tick, 2);
    const loop = () => { tick(); requestAnimationFrame(loop); };
    loop();
}"""


def _rate(session: Any, seconds: float) -> float:
    n0, t0 = session.frames_done, time.perf_counter()
    time.sleep(seconds)
    return (session.frames_done - n0) / (time.perf_counter() - t0)


def _open_pages(browser: Any, url: str, n: int) -> list[Any]:
    pages = []
    for _ in range(n):
        pg = browser.new_page(viewport={"width": 1280, "height": 800})
        pg.goto(url)
        pg.wait_for_selector("img[src^='blob:']", timeout=60_000)
        pages.append(pg)
    return pages


def _one_mode(browser: Any, realtime: bool, clients: int, seconds: float) -> dict[str, Any]:
    from .server import start_servers
    from .session import Session

    tmp = Path(tempfile.mkdtemp(prefix="otelo-bench-"))
    session = Session("sim:B", realtime=realtime, presets_dir=tmp, recordings_dir=tmp)
    handle = start_servers(session, port=0, api_port=0)
    try:
        time.sleep(2.0)  # compiled code warm, first frames out
        alone = _rate(session, seconds)
        pages = _open_pages(browser, handle.console_url, clients)
        time.sleep(2.0)
        with_clients = _rate(session, seconds)
        for pg in pages:
            pg.close()
    finally:
        handle.stop()
    return {
        "mode": "live 25 fps" if realtime else "full speed",
        "clients": clients,
        "pairs_per_s_alone": alone,
        "pairs_per_s_with_clients": with_clients,
        "ratio": with_clients / alone if alone else None,
    }


def _latency(browser: Any, seconds: float, scene: str | None = None) -> dict[str, Any]:
    from .server import start_servers
    from .session import Session

    tmp = Path(tempfile.mkdtemp(prefix="otelo-bench-"))
    session = Session("sim:B", realtime=True, presets_dir=tmp, recordings_dir=tmp)
    produced: dict[int, float] = {}
    lock = threading.Lock()

    def on_event(kind: str, payload: Any) -> None:
        if kind == "frame":
            with lock:
                produced[session.frames_done] = time.time()

    session.subscribe(on_event)
    handle = start_servers(session, port=0, api_port=0)
    try:
        if scene is not None:
            handle.console.dd_scene.value = scene
        (pg,) = _open_pages(browser, handle.console_url, 1)
        time.sleep(5.0)  # past the page's start-up (first layout, first 3D render)
        label = pg.locator("label", has_text=re.compile("^frame$")).first
        pg.evaluate(_WATCH, label.get_attribute("for"))
        time.sleep(seconds)
        seen = pg.evaluate("() => window.__seen")
        pg.close()
    finally:
        handle.stop()
    with lock:
        lat = [(shown / 1000.0 - produced[n]) * 1e3 for shown, n in seen if int(n) in produced]
    lat = [v for v in lat if v >= 0]
    lat.sort()
    p95 = lat[int(0.95 * (len(lat) - 1))] if lat else None
    return {
        "fps": 25.0,
        "scene": scene or "default",
        "samples": len(lat),
        "p50_ms": statistics.median(lat) if lat else None,
        "p95_ms": p95,
        "max_ms": lat[-1] if lat else None,
    }


def run_console_bench(clients: int = 3, seconds: float = 8.0) -> dict[str, Any]:
    """Engine rate with and without ``clients`` browsers, and frame-to-screen latency.

    The browsers run on this machine and share its cores with the engine: on a 2-core
    machine without GPU (software WebGL) the ratio measures their CPU as much as the
    console's own cost. (Pinning the browsers to one core was tried: three software-WebGL
    pages on one core did not finish loading within a minute.)
    """
    from playwright.sync_api import sync_playwright

    out: dict[str, Any] = {"modes": [], "latency": []}
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=_ARGS)
        try:
            for rt in (False, True):
                out["modes"].append(_one_mode(browser, rt, clients, seconds))
            for scene in (None, "paused"):
                out["latency"].append(_latency(browser, seconds, scene))
        finally:
            browser.close()
    return out
