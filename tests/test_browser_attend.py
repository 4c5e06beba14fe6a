"""In Chromium: a target clicked on the live dominant image keeps the attention for 30 s.

Scenario B at 25 fps (the console's default set, ``25fps``), seed 2, paced in real time. The
engine is paused and stepped to 2.04 s of the scenario (the closed-loop test of
``tests/test_identity.py`` attends there too), the first target of that held frame is
clicked on the displayed image, the engine resumes, and after 30 s of the scenario the
console's own truth figures (``/api/metrics``, ``truth.attention``) say on which object the
head spent the request. A well pursued target fades from the difference and is lost; the
attended one is remembered (``attend_memory_s``) and re-identified where the head's pursuit
carried it. (Run without the browser, the same request holds 30 s with seeds 1-8; with seed 8
the tracked id moves to the other object when it passes over the attended one.)
"""

from __future__ import annotations

from pathlib import Path

import httpx
import pytest
from playwright.sync_api import sync_playwright

from app.server import start_servers
from app.session import Session
from tests.chromium import ARGS, ARTIFACTS, CHROMIUM, close_notifications, shown_frame, wait_for

ATTEND_AT_S = 2.04
HOLD_S = 30.0


@pytest.fixture(scope="module")
def console(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("attend")
    session = Session(
        "sim:B",
        seed=2,
        realtime=True,
        presets_dir=tmp / "presets",
        recordings_dir=tmp / "recordings",
    )
    handle = start_servers(session, port=0, api_port=0)
    handle.console.frame_code = True  # the frame number, machine-readable, in the images
    yield handle
    handle.stop()


def _result(api: httpx.Client) -> dict:
    return api.get("/api/state").json()["result"] or {}


def _step_to(api: httpx.Client, t: float) -> dict:
    """Step the paused engine until a frame at or after ``t`` s has a target; that result."""
    for _ in range(400):
        res = _result(api)
        if res.get("t", -1.0) >= t and res.get("targets"):
            return res
        frame = res.get("frame")
        api.post("/api/control/step")
        wait_for(lambda f=frame: _result(api).get("frame") != f, timeout=3, every=0.01)
    pytest.fail(f"no frame with a target after {t} s")


def test_a_clicked_target_keeps_the_attention_for_30_s(console) -> None:
    assert Path(CHROMIUM).exists(), "Debian's chromium is needed (apt-get install chromium)"
    api = httpx.Client(base_url=console.api_url, timeout=5.0)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(console.console_url)
            page.wait_for_selector("#otelo-dominant", timeout=60_000)
            assert wait_for(lambda: shown_frame(page, "dominant") is not None, timeout=60)
            close_notifications(page)
            api.post("/api/control/pause")
            # back to the first frame: the page took a host-dependent time to load, and the
            # request must start where the docstring says (it failed on one CI host from a
            # later frame, whose first target was lost and not found again)
            api.post("/api/control/reset")
            res = _step_to(api, ATTEND_AT_S)
            assert res["t"] <= ATTEND_AT_S + 1.0, res["t"]
            frame = res["frame"]
            assert wait_for(lambda: shown_frame(page, "dominant") == frame % 65536, timeout=5)
            target = res["targets"][0]
            img = page.locator("#otelo-dominant")
            box = img.bounding_box()
            w, h = res["image_size"]
            x, y = target["centroid"]
            page.mouse.click(
                box["x"] + (x + 0.5) * box["width"] / w, box["y"] + (y + 0.5) * box["height"] / h
            )
            assert wait_for(lambda: api.get("/api/state").json()["attending"] == target["id"], 3)
            clicked_t = res["t"]
            api.post("/api/control/resume")
            done = wait_for(lambda: _result(api).get("t", 0.0) >= clicked_t + HOLD_S, 120, 0.5)
            assert done, "the scenario did not run 30 s in 2 minutes"
            close_notifications(page)
            page.screenshot(path=str(ARTIFACTS / "console-attend-30s.png"))
            # the console's run table says how the request went, in words
            page.get_by_role("tab", name="Metrics").click()
            row = f"truth: attention to {target['id']}"
            assert wait_for(lambda: page.get_by_text(row).count() >= 1, timeout=10), row
            page.screenshot(path=str(ARTIFACTS / "console-attend-metrics.png"))
        finally:
            browser.close()
    att = api.get("/api/metrics").json()["truth"]["attention"]
    assert att["id"] == target["id"] and att["object"] is not None, att
    assert not att["released"] and att["held_s"] >= HOLD_S - 0.5, att
    assert api.get("/api/state").json()["attending"] == target["id"]
    # through losses: frames in which its target was not seen at all
    assert att["lost_frames"] >= 5, att
    # the head spent the request on that object (750 frames in 30 s; ballistic ones and
    # the unseen ones aside)
    assert att["on_frames"] >= 600 and att["on_object"] >= 0.95, att
