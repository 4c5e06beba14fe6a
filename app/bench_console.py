"""``otelo bench --console``: the console's cost to the engine, and frame-to-screen latency.

1. Engine rate with 0 and with N browser clients (headless Chromium pages on the viser
   console), at full speed and live at 25 fps. Windows alternate (alone, with clients,
   with clients, alone) and the ratio is median(with) / median(alone).

   The browsers run on this machine: on 2 cores without a GPU their own rendering (software
   compositing) competes with the engine for CPU, which a bench with the browsers on other
   devices does not have. Two priorities are measured:

   - ``same``: the browsers at the engine's priority, as a user's desktop runs them.
     Chromium started by root raises its GPU and browser processes to nice -8 (a normal
     user cannot); it is started without ``CAP_SYS_NICE`` (``setpriv``) so that it runs as
     a user's would.
   - ``nice``: the browsers at nice 10, standing in for browsers on other devices: what
     remains is the cost of serving them (sending, the viser server).

   Each window also notes the cores the engine's own process used (``/proc``), and so the
   pairs it made per CPU-second. Software compositing and WebGL take whatever CPU they get
   (three pages rendered 20-60 frames/s each when they could), so with the browsers at the
   engine's priority the kernel's fair share between process groups sets the engine's
   cores; pairs per CPU-second say whether the console made each pair dearer.

2. Latency at 25 fps with one client: the console draws each frame's number into its
   images as a machine-readable code (:func:`app.render.draw_frame_code`); the page reads
   the displayed dominant image back (canvas) every 2 ms and at every animation frame and
   notes, with ``Date.now()``, when each number first shows; the server notes, with
   ``time.time()`` (the same clock), when the engine produced that frame.
   latency = shown - produced, p50 and p95 over the run.
"""

from __future__ import annotations

import os
import shutil
import statistics
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from .display import FRAME_CODE_JS

__all__ = ["run_console_bench", "chromium_command", "CHROMIUM", "CHROMIUM_ARGS"]

CHROMIUM = "/usr/bin/chromium"
"""Debian's Chromium (Playwright's own browser download does not work here)."""
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

_WATCH = (
    """() => {
    window.__seen = [];
    const read = """
    + FRAME_CODE_JS
    + """;
    let last = null;
    const tick = () => {
        const v = read('otelo-dominant');
        if (v !== null && v !== last) { last = v; window.__seen.push([Date.now(), v]); }
    };
    setInterval(tick, 2);
    const loop = () => { tick(); requestAnimationFrame(loop); };
    loop();
}"""
)


def chromium_command(folder: Path, nice: int = 0) -> str:
    """A launcher of Debian's Chromium as a normal user's runs: without CAP_SYS_NICE
    (so it cannot raise its own priority above the engine's), at ``nice``."""
    setpriv = shutil.which("setpriv")
    parts = []
    if setpriv and os.geteuid() == 0:
        parts += [setpriv, "--bounding-set", "-sys_nice"]
    if nice:
        parts += ["nice", "-n", str(int(nice))]
    if not parts:
        return CHROMIUM
    path = folder / f"chromium-nice{nice}"
    # Playwright starts the browser in a session of its own; where the kernel schedules by
    # session (autogroup), the nice value that counts against the engine is the session's
    group = f"echo {int(nice)} > /proc/$$/autogroup 2>/dev/null\n" if nice else ""
    path.write_text("#!/bin/sh\n" + group + "exec " + " ".join(parts) + f' {CHROMIUM} "$@"\n')
    path.chmod(0o755)
    return str(path)


def _cpu_seconds(pid: int | None) -> float | None:
    """User + system CPU seconds of process ``pid`` so far (Linux ``/proc``), or None."""
    if pid is None:
        return None
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _rate(session: Any, seconds: float) -> tuple[float, float | None]:
    """Pairs/s over ``seconds``, and the cores the engine's process used meanwhile (None
    where the engine runs in this process: its cores are not its own there)."""
    pid = getattr(session.runner, "pid", None)
    c0 = _cpu_seconds(pid)
    n0, t0 = session.frames_done, time.perf_counter()
    time.sleep(seconds)
    dt = time.perf_counter() - t0
    c1 = _cpu_seconds(pid)
    cores = None if c0 is None or c1 is None else (c1 - c0) / dt
    return (session.frames_done - n0) / dt, cores


def _median_or_none(values: list[float | None]) -> float | None:
    known = [v for v in values if v is not None]
    return statistics.median(known) if known else None


def _open_pages(browser: Any, url: str, n: int) -> list[Any]:
    pages = []
    for _ in range(n):
        pg = browser.new_page(viewport={"width": 1280, "height": 800})
        pg.goto(url)
        pg.wait_for_selector("#otelo-dominant", timeout=60_000)
        pages.append(pg)
    return pages


def _one_mode(
    browser: Any, realtime: bool, clients: int, seconds: float, priority: str
) -> dict[str, Any]:
    from .server import start_servers
    from .session import Session

    tmp = Path(tempfile.mkdtemp(prefix="otelo-bench-"))
    session = Session("sim:B", realtime=realtime, presets_dir=tmp, recordings_dir=tmp)
    handle = start_servers(session, port=0, api_port=0)
    try:
        time.sleep(2.0)  # compiled code warm, first frames out
        alone = [_rate(session, seconds)]
        pages = _open_pages(browser, handle.console_url, clients)
        time.sleep(3.0)  # past the pages' start-up
        with_clients = [_rate(session, seconds), _rate(session, seconds)]
        for pg in pages:
            pg.close()
        time.sleep(1.0)
        alone.append(_rate(session, seconds))
    finally:
        handle.stop()
    a = statistics.median(r for r, _ in alone)
    w = statistics.median(r for r, _ in with_clients)
    ca = _median_or_none([c for _, c in alone])
    cw = _median_or_none([c for _, c in with_clients])
    return {
        "mode": "live 25 fps" if realtime else "full speed",
        "browsers": priority,
        "clients": clients,
        "pairs_per_s_alone": a,
        "pairs_per_s_with_clients": w,
        "windows_alone": [r for r, _ in alone],
        "windows_with_clients": [r for r, _ in with_clients],
        "ratio": w / a if a else None,
        # where the engine has a process of its own: the cores it got, and what it made of
        # them (pairs per CPU-second); equal work per pair with and without the browsers
        # means the shortfall is CPU the kernel gave the browsers, not work they added
        "engine_cores_alone": ca,
        "engine_cores_with_clients": cw,
        "pairs_per_cpu_s_alone": a / ca if ca else None,
        "pairs_per_cpu_s_with_clients": w / cw if cw else None,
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
                produced[int(payload.result.frame) % 65536] = time.time()

    session.subscribe(on_event)
    handle = start_servers(session, port=0, api_port=0)
    handle.console.frame_code = True
    try:
        if scene is not None:
            handle.console.dd_scene.value = scene
        (pg,) = _open_pages(browser, handle.console_url, 1)
        time.sleep(5.0)  # past the page's start-up (first layout, first 3D render)
        pg.evaluate(_WATCH)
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
    """Engine rate with and without ``clients`` browsers, and frame-to-screen latency."""
    from playwright.sync_api import sync_playwright

    out: dict[str, Any] = {"modes": [], "latency": []}
    folder = Path(tempfile.mkdtemp(prefix="otelo-chromium-"))
    with sync_playwright() as pw:
        for priority, nice in (("same", 0), ("nice", 10)):
            exe = chromium_command(folder, nice)
            browser = pw.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
            try:
                for rt in (False, True):
                    out["modes"].append(_one_mode(browser, rt, clients, seconds, priority))
                if priority == "same":
                    for scene in (None, "paused"):
                        out["latency"].append(_latency(browser, seconds, scene))
            finally:
                browser.close()
    return out
