"""Review of a recording in the console, in real headless Chromium (as tests/test_browser.py):
open a recording from the Recordings tab, scrub the timeline with the keyboard and through
the API, and change a weight in re-run mode: the selection at a frame changes as
app.recordings.report.compare predicts."""

from __future__ import annotations

import re
import time
from pathlib import Path

import httpx
import pytest
from playwright.sync_api import Page, sync_playwright

from app.recordings import open_recording
from app.recordings.report import compare
from app.server import start_servers
from app.session import Session
from tests.chromium import (
    ARGS,
    ARTIFACTS,
    CHROMIUM,
    labelled_input,
    set_value,
    shown_frame,
    wait_for,
)
from tracker import Params
from tracker.metric import id_text

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

_wait = wait_for


def _control(page: Page, label: str):
    uuid = page.locator("label", has_text=re.compile("^" + re.escape(label) + "$")).first
    return page.locator(f'[id="{uuid.get_attribute("for")}"]')


def _record(folder: Path, n: int = 500) -> Path:
    """A recording of at least ``n`` frames of scenario B, from a running session (where it
    starts depends on timing, so its content varies between runs: ``n`` is long enough that
    a3 = 100 changes the selection somewhere in it every time)."""
    s = Session("sim:B", realtime=False, recordings_dir=folder, presets_dir=folder)
    s.start()
    try:
        assert _wait(lambda: s.frames_done > 10)
        s.start_recording()
        start = s.frames_done
        assert _wait(lambda: s.frames_done > start + n, timeout=30)
        return Path(s.stop_recording()["last"])
    finally:
        s.stop()


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("review-console")
    path = _record(tmp / "recordings")
    rec = open_recording(path)
    frames = list(rec.frames())
    session = Session(
        "sim:B", realtime=True, presets_dir=tmp / "presets", recordings_dir=tmp / "recordings"
    )
    handle = start_servers(session, port=0, api_port=0)
    handle.console.frame_code = True
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto(handle.console_url)
        page.wait_for_selector("#otelo-dominant", timeout=30_000)
        assert wait_for(lambda: shown_frame(page) is not None, timeout=30)
        yield handle, page, rec, frames
        browser.close()
    handle.stop()


def _review_text(page: Page) -> str:
    loc = page.locator("strong", has_text="Review: frame")
    return loc.first.inner_text(timeout=2000) if loc.count() else ""


def _shows_frame(page: Page, k: int, n: int) -> bool:
    return _review_text(page).startswith(f"Review: frame {k} / {n - 1}")


def _blob(page: Page) -> int | None:
    """The frame number shown in the dominant image."""
    return shown_frame(page, "dominant")


def _choose(page: Page, label: str, option: str) -> None:
    _control(page, label).click()
    page.get_by_role("option", name=option, exact=True).first.click()


def test_open_and_scrub(setup) -> None:
    handle, page, rec, frames = setup
    session = handle.session
    n = rec.n_frames
    page.get_by_role("tab", name="Recordings").click()
    assert _wait(lambda: page.locator("#otelo-recordings", has_text=rec.path.stem).count(), 10)
    _choose(page, "recording", rec.path.stem)
    page.get_by_role("button", name="Open", exact=True).click()
    assert _wait(lambda: session.reviewing, 10)
    assert session.source == f"replay:{rec.path}"
    page.get_by_role("tab", name="Review").click()
    assert _wait(lambda: _shows_frame(page, 0, n), 10)
    slider = _control(page, "timeline").locator('[role="slider"]')
    before = _blob(page)
    slider.focus()
    page.keyboard.press("End")
    assert _wait(lambda: session.review_state()["shown"] == n - 1, 5)
    assert _wait(lambda: _shows_frame(page, n - 1, n), 5)
    assert _wait(lambda: _blob(page) != before, 5), "the image must change on seek"
    page.keyboard.press("Home")
    for _ in range(5):
        page.keyboard.press("ArrowRight")
    assert _wait(lambda: session.review_state()["shown"] == 5, 5)
    assert _wait(lambda: _shows_frame(page, 5, n), 5)
    text = page.locator("p", has_text="when it was recorded").first.inner_text()
    assert f"the engine's frame {frames[5].index} when it was recorded " in text
    # through the API: the console follows (slider and text)
    api = httpx.Client(base_url=handle.api_url, timeout=10.0)
    before = _blob(page)
    assert api.post("/api/review/seek", json={"frame": 42}).status_code == 200
    assert _wait(lambda: _shows_frame(page, 42, n), 5)
    assert _wait(lambda: float(slider.get_attribute("aria-valuenow")) == 42, 5)
    assert _wait(lambda: _blob(page) != before, 5)
    text = page.locator("p", has_text="when it was recorded").first.inner_text()
    assert f"the engine's frame {frames[42].index} when it was recorded " in text
    assert api.get("/api/state").json()["frame_index"] == frames[42].index
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "console-review.png"))


def test_rerun_weight_change_follows_compare(setup) -> None:
    handle, page, rec, frames = setup
    session = handle.session
    assert session.reviewing
    base = rec.initial_params.to_dict()
    cmp = compare(rec, None, Params.from_dict({**base, "a3": 100.0}))  # typed in the a3 box
    diffs = [
        d
        for d in cmp["differences"]
        if d["a"]["selected_id"] != d["b"]["selected_id"]
        and d["b"]["selected_id"] != frames[d["seq"]].result["selected_id"]
    ]
    # the recording is deterministic (seeded simulator): a3 = 100 makes density dominate
    assert diffs, "a3 = 100 must change the selection somewhere in this recording"
    d = diffs[len(diffs) // 2]
    k, n = d["seq"], rec.n_frames
    page.get_by_role("tab", name="Review").click()
    page.get_by_role("button", name="Use the recorded parameters").click()
    assert _wait(lambda: session.params.to_dict() == base, 5)
    _choose(page, "replay", "re-run (current parameters)")
    assert _wait(lambda: session.review_state()["mode"] == "rerun", 5)
    api = httpx.Client(base_url=handle.api_url, timeout=10.0)
    api.post("/api/review/seek", json={"frame": k})
    assert session.review_wait(20)
    want_a = f"selected {id_text(d['a']['selected_id'])} "
    cmd = page.locator("p", has_text="command the tracker would give")
    assert _wait(lambda: _shows_frame(page, k, n) and want_a in cmd.first.inner_text(), 10)
    page.get_by_role("tab", name="Parameters").click()
    box = labelled_input(page, "a3 (exact)")  # any allowed value, beyond the slider's range
    set_value(box, handle.console.params._handles["a3"].box, "100")
    assert _wait(lambda: session.params.a3 == 100.0, 3)
    assert session.review_wait(20)
    assert session.latest().result.selected_id == d["b"]["selected_id"]
    page.get_by_role("tab", name="Review").click()
    want_b = f"selected {id_text(d['b']['selected_id'])} "
    assert _wait(lambda: _shows_frame(page, k, n) and want_b in cmd.first.inner_text(), 10)
    # the Compare folder shows the same prediction
    page.get_by_role("button", name="Compare recorded vs current parameters").click()
    table = page.locator("#otelo-compare-diffs")
    first = next(x for x in cmp["differences"] if x["a"]["selected_id"] != x["b"]["selected_id"])
    sel = f"tr[data-frame='{first['seq']}']"
    assert _wait(lambda: table.count() and table.locator(sel).count(), 20)
    cells = table.locator(sel).first.locator("td").all_inner_texts()
    assert cells[2:4] == [str(first["a"]["selected_id"]), str(first["b"]["selected_id"])]
    time.sleep(0.3)
    page.screenshot(path=str(ARTIFACTS / "console-review-compare.png"))
