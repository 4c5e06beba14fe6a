"""The Tuning tab in real headless Chromium (as tests/test_browser_review.py): a study started
from the tab shows its trials as they finish; applying the best set changes ``GET
/api/params``; the API follows the same study and saves its best set as a preset."""

from __future__ import annotations

import httpx
import pytest
from playwright.sync_api import sync_playwright

from app.headless import run_scenario
from app.server import start_servers
from app.session import Session
from tests.chromium import (
    ARGS,
    CHROMIUM,
    close_notifications,
    labelled_input,
    set_value,
    wait_for,
)

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tune-console")
    folder = tmp / "recordings"
    run_scenario("B", duration=2.0, seed=1, record=folder / "b1.mcap", progress=False)
    session = Session("sim:B", realtime=True, presets_dir=tmp / "presets", recordings_dir=folder)
    handle = start_servers(session, port=0, api_port=0)
    handle.console.dd_scene.value = "paused"  # the study needs no 3-D view: a lighter page
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        page.set_default_timeout(90_000)  # a machine shared with other work renders slowly
        page.goto(handle.console_url)
        page.wait_for_selector("#otelo-dominant", timeout=120_000)
        session.pause()  # nor live frames: the tab and the API are what is tested
        close_notifications(page)
        yield handle, page
        browser.close()
    handle.stop()


def test_tuning_tab_runs_a_study_and_applies_the_best_set(setup) -> None:
    handle, page = setup
    api = httpx.Client(base_url=handle.api_url, timeout=10.0)
    # a1 outside the tuning range [0, 32]: whichever trial is best, applying it changes a1
    assert api.patch("/api/params", json={"a1": 50.0}).status_code == 200
    page.get_by_role("tab", name="Tuning").click()
    form = handle.console.tune
    set_value(labelled_input(page, "recordings"), form.txt_recordings, "b1")
    set_value(labelled_input(page, "fields"), form.txt_space, "a1")
    set_value(labelled_input(page, "trials"), form.num_trials, 2)
    # the two trials at once, in two processes
    set_value(labelled_input(page, "workers"), form.num_workers, 2)
    page.get_by_role("button", name="Start", exact=True).click()
    rows = page.locator("tr.tune-trial")
    assert wait_for(lambda: rows.count() == 2, timeout=120), "the trials must be listed"
    # the last trial is listed a moment before the study is marked done (a loaded machine
    # showed 'running' between the two)
    done = wait_for(lambda: api.get("/api/tune/1").json()["state"] == "done", timeout=30)
    assert done, "the study must end once its trials are listed"
    study = api.get("/api/tune/1").json()
    assert [t["number"] for t in study["trials"]] == [0, 1]
    assert study["workers"] == 2
    assert wait_for(lambda: page.get_by_text("2/2 trials on 2 workers").count() == 1, timeout=10)
    best = study["best"]
    assert best["score"] == max(t["score"] for t in study["trials"])
    assert wait_for(lambda: page.locator("strong", has_text="done").count() == 1, timeout=10)
    page.get_by_role("button", name="Apply to the live tracker").click()
    got = wait_for(lambda: api.get("/api/params").json()["params"]["a1"] != 50.0, timeout=10)
    assert got, "applying the best set must change the live parameters"
    assert api.get("/api/params").json()["params"]["a1"] == best["values"]["a1"]
    r = api.post("/api/tune/1/preset", json={"name": "tuned b1", "trial": 1})
    assert r.status_code == 200 and "tuned b1" in r.json()["presets"]
    saved = api.post("/api/presets/tuned b1/load").json()["params"]
    assert saved["a1"] == study["trials"][1]["values"]["a1"]
    bad = api.post("/api/tune/1/apply", json={"trial": 9})
    assert bad.status_code == 422 and bad.json()["detail"][0]["field"] == "trial"
    # the history's trial axis is ticked at whole trials (it read 0, 0.5, 1, 1.5, 2)
    ticks = page.evaluate(
        """() => Object.values(window.__viserTestpoints?.uplots || {}).map(t => t.chart)
            .filter(c => (c.root?.querySelector('.u-title')?.textContent || '')
                .startsWith('Score against trial'))
            .map(c => c.axes[0]._splits || [])"""
    )
    assert len(ticks) == 1 and ticks[0], ticks
    assert all(float(v).is_integer() for v in ticks[0]), ticks
