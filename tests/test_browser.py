"""The console in real headless Chromium (Debian's, driven by Playwright) against a live
session: loading, live images, sliders both ways, top-down attention, pause and step.

Screenshots of every tab at 1280x800 are written to ``test-artifacts/`` (or
``$OTELO_ARTIFACTS``).
"""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import httpx
import pytest
from playwright.sync_api import Page, sync_playwright

from app.console.panels.attention import RELAYOUT_S
from app.server import start_servers
from app.session import Session
from tests.chromium import (
    ARGS,
    ARTIFACTS,
    CHROMIUM,
    close_notifications,
    labelled_input,
    shown_frame,
    wait_for,
)

_wait = wait_for


@pytest.fixture(scope="module")
def servers(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("console")
    session = Session(
        "sim:B", realtime=True, presets_dir=tmp / "presets", recordings_dir=tmp / "recordings"
    )
    handle = start_servers(session, port=0, api_port=0)
    handle.console.frame_code = True  # the frame number, machine-readable, in the images
    yield handle
    handle.stop()


@pytest.fixture(scope="module")
def browser():
    assert Path(CHROMIUM).exists(), "Debian's chromium is needed (apt-get install chromium)"
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def page(servers, browser) -> Page:
    pg = browser.new_page(viewport={"width": 1280, "height": 800})
    pg.goto(servers.console_url)
    for cam in ("dominant", "nondominant"):  # both images, decoded (a cold start is slow)
        pg.wait_for_selector(f"#otelo-{cam}", timeout=60_000)
        assert wait_for(lambda c=cam: shown_frame(pg, c) is not None, timeout=60), cam
    close_notifications(pg)
    return pg


def _steady(read, times: int = 3, every: float = 0.2, timeout: float = 5.0):
    """The value ``read()`` gives ``times`` reads in a row, ``every`` s apart (None if it
    keeps changing for ``timeout`` s)."""
    seen: list = []

    def same() -> bool:
        seen.append(read())
        return len(seen) >= times and all(v == seen[-1] for v in seen[-times:])

    return seen[-1] if _wait(same, timeout=timeout, every=every) else None


def _api(servers) -> httpx.Client:
    return httpx.Client(base_url=servers.api_url, timeout=5.0)


def _control(page: Page, label: str):
    uuid = page.locator("label", has_text=re.compile("^" + re.escape(label) + "$")).first
    return page.locator(f'[id="{uuid.get_attribute("for")}"]')


def _frame_counter(page: Page) -> int:
    value = _control(page, "frame").evaluate(
        "e => e.value ?? e.querySelector('input')?.value", timeout=5000
    )
    return int(float(value))


def test_console_loads_and_both_images_update(page: Page, servers) -> None:
    sizes = [
        page.locator(f"#otelo-{cam}").evaluate("e => [e.naturalWidth, e.naturalHeight]")
        for cam in ("nondominant", "dominant")
    ]
    assert sizes == [[320, 240], [320, 240]]  # 2x the 160x120 source
    first = {cam: shown_frame(page, cam) for cam in ("nondominant", "dominant")}
    done = servers.session.frames_done
    # the code is the frame's number: a recent one, not a stale or garbled image
    assert all(done - 50 <= n <= done + 5 for n in first.values()), (first, done)
    changed = _wait(
        lambda: all(shown_frame(page, cam) >= first[cam] + 5 for cam in first), timeout=5
    )
    assert changed, "both stereo images must update live"
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "console-live.png"))


def _density_plot_values(page: Page) -> list[float]:
    """Latest plotted values of every series of the density plot (weighted by default)."""
    return page.evaluate(
        """() => {
        const charts = Object.values(window.__viserTestpoints?.uplots || {}).map(t => t.chart);
        const title = c => (c.root?.querySelector('.u-title')?.textContent || '').toLowerCase();
        const c = charts.find(c => title(c).includes(') density'));
        if (!c) return [];
        const out = [];
        for (let s = 1; s < c.data.length; s++) {
            if ((c.series[s]?.label || '').startsWith('reorientation')) continue;
            const col = Array.from(c.data[s]).slice(-10).filter(v => v !== null && !isNaN(v));
            out.push(...col);
        }
        return out;
    }"""
    )


def test_the_frame_field_is_set_with_the_images(servers) -> None:
    """The Live tab's frame field is set in the same step as the images it describes (a trial
    read it up to 7 frames behind them: it was set at the plots' 5 Hz). Checked on the
    server: the browser gets the images over MJPEG and the field over the websocket, two
    channels a loaded machine delivers at different times (CI read gaps of 0 to 6 frames)."""
    import dataclasses

    session, console = servers.session, servers.console
    session.pause()
    try:
        time.sleep(0.5)  # the console has pushed the last frame before the pause
        snap = session.latest()
        later = snap.result.frame + 100_000  # no frame the engine has made
        shown = dataclasses.replace(snap, result=dataclasses.replace(snap.result, frame=later))
        console._push_frame(shown, time.perf_counter())
        assert console.live.num_frame.value == later
    finally:
        session.resume()


def test_a3_slider_changes_params_and_the_density_plot(page: Page, servers) -> None:
    api = _api(servers)
    page.get_by_role("tab", name="Attention").click()
    assert _wait(lambda: len(_density_plot_values(page)) > 0, timeout=10)
    assert max(_density_plot_values(page)) <= 0.3 + 1e-9  # a3 = 0.3 and dens <= 1
    page.get_by_role("tab", name="Parameters").click()
    slider = _control(page, "a3 density weight").locator('[role="slider"]')
    slider.focus()
    t0 = time.monotonic()
    page.keyboard.press("End")  # a3 to the top of its tuning range, 2
    got = _wait(
        lambda: api.get("/api/params").json()["params"]["a3"] == 2.0, timeout=1.0, every=0.02
    )
    assert got, "GET /api/params must show the slider's value within 1 s"
    assert time.monotonic() - t0 <= 1.0 + 0.1
    page.get_by_role("tab", name="Attention").click()
    # the weighted density term follows: a3 dens exceeds 0.3 once a3 = 2 (dens > 0.15)
    assert _wait(lambda: max(_density_plot_values(page), default=0) > 0.3 + 1e-6, timeout=5)
    page.screenshot(path=str(ARTIFACTS / "console-attention.png"))


def test_put_params_moves_the_slider(page: Page, servers) -> None:
    api = _api(servers)
    body = api.get("/api/params").json()["params"]
    body["a3"] = 0.5
    assert api.put("/api/params", json=body).status_code == 200
    page.get_by_role("tab", name="Parameters").click()
    slider = _control(page, "a3 density weight").locator('[role="slider"]')
    assert _wait(lambda: float(slider.get_attribute("aria-valuenow")) == 0.5, timeout=3)
    page.screenshot(path=str(ARTIFACTS / "console-parameters.png"))


def test_a_20_px_drag_tunes_a3_finely_and_the_box_takes_any_allowed_value(
    page: Page, servers
) -> None:
    from tracker.controls import CONTROLS

    api = _api(servers)
    page.get_by_role("tab", name="Parameters").click()
    tune = CONTROLS["a3"]
    slider = _control(page, "a3 density weight").locator('[role="slider"]')
    before = api.get("/api/params").json()["params"]["a3"]
    box = slider.bounding_box()
    assert box is not None
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 10, y)
    page.mouse.move(x + 20, y)
    page.mouse.up()
    moved = _wait(lambda: (a := api.get("/api/params").json()["params"]["a3"]) != before and a)
    assert moved, "the drag changed a3"
    assert 0 < moved - before <= 0.1 * (tune.hi - tune.lo)  # 0.2 of the range 0..2
    # the slider's last drag update may trail the first one (viser throttles a drag): let
    # it land before typing, or it would overwrite the typed value
    settled = _steady(lambda: api.get("/api/params").json()["params"]["a3"])
    assert settled is not None and 0 < settled - before <= 0.1 * (tune.hi - tune.lo)
    exact = labelled_input(page, "a3 (exact)")
    exact.fill("37.5")  # outside the tuning range, inside the allowed -100..100
    exact.press("Enter")
    assert _wait(lambda: api.get("/api/params").json()["params"]["a3"] == 37.5, timeout=3)
    # the slider stretches to the value in force, never showing another (its end, 2)
    assert _wait(lambda: float(slider.get_attribute("aria-valuenow")) == 37.5, timeout=3)
    assert float(slider.get_attribute("aria-valuemax")) == 37.5
    # typed key by key, a value beyond the allowed range is refused whole: none of 1, 10,
    # 100 on the way is applied (a number input sent each keystroke); nor is 1e9 read as 19
    for typed, got in (("1000", "got 1000.0"), ("1e9", "got 1000000000.0")):
        exact.fill("")
        exact.press_sequentially(typed, delay=60)
        error = page.locator("p", has_text=f"a3: must be in [-100, 100]; {got}")
        # (5 s was missed once on a loaded host: the console answers each keystroke)
        assert _wait(lambda e=error: e.count() >= 1, timeout=15), typed
        assert api.get("/api/params").json()["params"]["a3"] == 37.5, typed
        # the refused text stays, to be mended, and the note beside it says what stays
        assert exact.input_value() == typed
        assert page.get_by_text("It stays 37.5").count() >= 1, typed
    api.patch("/api/params", json={"a3": before})


def test_choosing_a_target_makes_it_the_tracked_one(page: Page, servers) -> None:
    api = _api(servers)
    page.get_by_role("tab", name="Live").click()
    try:
        for _ in range(10):  # a target other than the tracked one, held while we choose it
            tg = _paused_with_an_untracked_target(page, api)
            assert tg is not None, "scenario B shows a target that is not tracked"
            tid = tg["id"]
            option = page.get_by_role("option", name=f"target {tid}")
            _control(page, "target").click()
            if not _wait(lambda o=option: o.count() >= 1, timeout=3):
                page.keyboard.press("Escape")  # in the frame, not yet in the dropdown
                continue
            option.first.click(timeout=3000)
            page.get_by_role("button", name="Attend").click()
            # the frame is held: the target chosen is still there (unless the dropdown's
            # choice reached the server after the button's, on a loaded machine: try again)
            if not _wait(lambda t=tid: api.get("/api/state").json()["attending"] == t, 5):
                continue
            banner = page.get_by_text(
                f"Top-down attention: target {tid} chosen: tracked from the next frame"
            )
            assert _wait(lambda b=banner: b.count() >= 1, 5), "the override must show"
            api.post("/api/control/resume")
            tracked = _wait(
                lambda t=tid: (
                    (r := api.get("/api/state").json()["result"]) and r["tracked_id"] == t
                ),
                timeout=5,
            )
            if tracked:
                break  # else the target left the view before the head reached it: try again
        else:
            pytest.fail("could not attend any target")
        page.screenshot(path=str(ARTIFACTS / "console-attend.png"))
        page.get_by_role("button", name="Release").click()
        assert _wait(lambda: api.get("/api/state").json()["attending"] is None, timeout=3)
    finally:
        api.post("/api/control/resume")


def _click_pixel(page: Page, img, x: float, y: float, size: tuple[int, int]) -> None:
    """Click the centre of source pixel (x, y) of the displayed image ``img``."""
    box = img.bounding_box()
    w, h = size
    page.mouse.click(
        box["x"] + (x + 0.5) * box["width"] / w, box["y"] + (y + 0.5) * box["height"] / h
    )


def _untracked(res: dict) -> list[dict]:
    return [t for t in res.get("targets", []) if t["id"] != res.get("tracked_id")]


def _paused_with_an_untracked_target(page: Page, api: httpx.Client) -> dict | None:
    """Pause the engine, then step it one frame at a time until a frame has a target other
    than the tracked one and the page shows that frame; return that target (None if none
    came in 600 frames, about a quarter of a minute of scenario B at 25 fps, or 90 s).

    Stepping a held engine makes the search independent of how fast a loaded machine
    runs it, and what the page shows and what the server picks from are the same frame.
    """
    api.post("/api/control/pause")
    end = time.monotonic() + 90.0
    for k in range(600):
        if time.monotonic() > end:
            break
        res = api.get("/api/state").json()["result"] or {}
        frame = res.get("frame")
        others = _untracked(res)
        if others and frame is not None:
            if _wait(lambda f=frame: shown_frame(page, "dominant") == f % 65536, timeout=3):
                return others[0]
        if k % 150 == 149:  # the head has held one target for 6 s: let go of it
            api.post("/api/control/static-search")
        api.post("/api/control/step")
        _wait(
            lambda f=frame: (r := api.get("/api/state").json()["result"]) and r["frame"] != f,
            timeout=3,
            every=0.01,
        )
    return None


def test_clicking_a_target_on_the_dominant_image_attends_to_it(page: Page, servers) -> None:
    api = _api(servers)
    page.get_by_role("tab", name="Live").click()
    img = page.locator("#otelo-dominant")
    msg = page.locator("#otelo-click")
    try:
        for _ in range(15):
            tg = _paused_with_an_untracked_target(page, api)
            if tg is None:
                continue
            res = api.get("/api/state").json()["result"]
            _click_pixel(page, img, *tg["centroid"], res["image_size"])
            # the frame is held: the click picks exactly the target drawn under it
            assert _wait(lambda t=tg["id"]: api.get("/api/state").json()["attending"] == t, 3)
            want = f"Attending to target {tg['id']}"
            assert _wait(lambda m=msg, t=want: m.inner_text() == t, 3)
            # the Live tab's target list follows the click
            chosen = _control(page, "target")
            assert _wait(lambda c=chosen, t=tg["id"]: c.input_value() == f"target {t}", 3)
            # the answer to the click, not a state: it goes after CLICK_NOTE_S (5 s)
            assert _wait(lambda m=msg: m.inner_text() == "", 8)
            api.post("/api/control/resume")
            tracked = _wait(
                lambda t=tg["id"]: (
                    (r := api.get("/api/state").json()["result"]) and r["tracked_id"] == t
                ),
                timeout=5,
            )
            if not tracked:
                continue  # the target left the view before the head reached it: try again
            # the override shows clearly while it holds
            banner = _wait(
                lambda t=tg["id"]: page.get_by_text(
                    f"Top-down attention: tracking target {t}"
                ).count(),
                timeout=3,
            )
            if banner:
                break
            # lost meanwhile: the request is held (until Release), and the banner says so
            lost = page.get_by_text(f"Top-down attention: target {tg['id']} lost")
            assert _wait(lambda w=lost: w.count() >= 1, timeout=3), "override not shown"
            api.delete("/api/attend")
        else:
            pytest.fail("no click on the dominant image made its target the tracked one")
        page.screenshot(path=str(ARTIFACTS / "console-attend-click.png"))
        page.get_by_role("button", name="Release").click()
        assert _wait(lambda: api.get("/api/state").json()["attending"] is None, timeout=3)
        # a click on empty background (of a held frame) names what is wrong, changes nothing
        api.post("/api/control/pause")
        res = api.get("/api/state").json()["result"]
        w, h = res["image_size"]

        def clear(x: float, y: float) -> bool:  # farther from every target than picking reaches
            return all(
                not (t["bbox"][0] - 12 <= x <= t["bbox"][2] + 12)
                or not (t["bbox"][1] - 12 <= y <= t["bbox"][3] + 12)
                for t in res["targets"]
            )

        x, y = next(p for p in [(3, 3), (w - 4, 3), (3, h - 4), (w / 2, 3)] if clear(*p))
        _click_pixel(page, img, x, y, (w, h))
        assert _wait(lambda: "no target at pixel" in msg.inner_text(), 3)
        assert api.get("/api/state").json()["attending"] is None
    finally:
        api.post("/api/control/resume")


def test_clicking_a_row_of_the_dynamic_list_attends_to_it(page: Page, servers) -> None:
    api = _api(servers)
    page.get_by_role("tab", name="Attention").click()
    try:
        for _ in range(15):
            tg = _paused_with_an_untracked_target(page, api)
            if tg is None:
                continue
            row = page.locator(f'#otelo-dynamic-list tr[data-target-id="{tg["id"]}"]')
            if not _wait(lambda r=row: r.count() == 1, timeout=3):
                api.post("/api/control/step")  # in the frame, not yet in the list
                continue
            row.click(timeout=3000)
            # the frame is held: the list stands still, and the row clicked is the one
            assert _wait(lambda t=tg["id"]: api.get("/api/state").json()["attending"] == t, 3)
            break
        else:
            pytest.fail("no frame had a target besides the tracked one to click in the list")
        assert _wait(lambda: page.get_by_text("(top-down)").count() >= 1, timeout=3)
    finally:
        api.post("/api/control/resume")
    api.delete("/api/attend")
    assert _wait(lambda: api.get("/api/state").json()["attending"] is None, timeout=3)


def test_the_dynamic_list_fits_the_sidebar_so_no_scrollbar_lies_over_its_rows(
    page: Page, servers
) -> None:
    # at 6 px cell padding the list was 16 px wider than the sidebar: its horizontal
    # scrollbar then lay over the last rows and took their clicks
    page.get_by_role("tab", name="Attention").click()
    rows = page.locator("#otelo-dynamic-list tr[data-target-id]")
    assert _wait(lambda: rows.count() >= 1, timeout=10)
    widths = page.evaluate(
        "() => [...document.querySelectorAll('.mantine-ScrollArea-viewport')]"
        ".filter(v => v.offsetParent && v.contains(document.querySelector("
        "'#otelo-dynamic-list'))).map(v => [v.scrollWidth, v.clientWidth])"
    )
    assert widths, "the list is in no scroll area of the sidebar"
    over = [scroll - client for scroll, client in widths]
    assert max(over) <= 0, f"the sidebar scrolls {max(over)} px sideways"


def test_the_dynamic_list_shows_each_targets_curvatures_as_the_api_gives_them(
    page: Page, servers
) -> None:
    api = _api(servers)
    page.get_by_role("tab", name="Attention").click()
    api.post("/api/control/pause")
    try:
        for _ in range(200):  # a frame with a continued target (a new one has no Hessian)
            res = api.get("/api/state").json()["result"] or {}
            known = [t for t in res.get("targets", []) if t.get("uncertainty")]
            if known:
                break
            api.post("/api/control/step")
            time.sleep(0.02)
        else:
            pytest.fail("no continued target in 200 frames of scenario B")
        tg = known[0]
        unc = tg["uncertainty"]
        want = f"{unc['lam1']:.2f}/{unc['lam2']:.2f}"
        assert unc["lam1"] >= unc["lam2"]
        kappa = tg["disparity_curvature"]  # the registration's confidence, its own column
        want_kappa = "-" if kappa is None else f"{kappa:.2f}"
        row = page.locator(f'#otelo-dynamic-list tr[data-target-id="{tg["id"]}"]')
        cells = row.locator("td")
        assert _wait(lambda: row.count() == 1 and want in row.inner_text(), timeout=5), want
        assert cells.nth(8).inner_text() == want and cells.nth(9).inner_text() == want_kappa
        head = page.locator("#otelo-dynamic-list tr").first.inner_text()
        assert "λ1/λ2" in head and "κd" in head
    finally:
        api.post("/api/control/resume")


def test_pause_stops_the_frame_counter_and_step_advances_one(page: Page, servers) -> None:
    page.get_by_role("tab", name="Live").click()
    page.get_by_role("button", name="Pause").click()
    assert _wait(lambda: servers.session.runner.paused, timeout=2)
    time.sleep(0.3)
    held = servers.session.latest().result.frame
    # one frame number: the Live field, the images' frame code and the engine's frame
    before = _wait(lambda: (n := _frame_counter(page)) == held and n, timeout=3)
    assert before
    # the images show the held frame itself (a browser shows an MJPEG part only once the
    # next part's headers come: sent late, the screen stood one frame behind)
    assert _wait(lambda: shown_frame(page, "dominant") == held % 65536, timeout=3)
    time.sleep(0.8)
    assert _frame_counter(page) == before  # paused: the counter stands still
    assert shown_frame(page, "dominant") == shown_frame(page, "nondominant") == held % 65536
    page.get_by_role("button", name="Step").click()
    assert _wait(lambda: _frame_counter(page) == before + 1, timeout=3)
    assert _wait(lambda: shown_frame(page, "dominant") == (held + 1) % 65536, timeout=3)
    time.sleep(0.5)
    assert _frame_counter(page) == before + 1 == servers.session.latest().result.frame
    assert shown_frame(page, "nondominant") == (held + 1) % 65536
    page.get_by_role("button", name="Resume").click()
    assert _wait(lambda: _frame_counter(page) > before + 5, timeout=5)


def test_docs_renders_the_openapi_31_schema_and_lists_the_routes(browser, servers) -> None:
    pg = browser.new_page(viewport={"width": 1280, "height": 800})
    try:
        pg.goto(servers.api_url + "/docs")
        pg.wait_for_selector(".opblock", timeout=30_000)
        routes = pg.locator(".opblock").count()
        errors = pg.locator(".errors-wrapper, .swagger-ui .error").count()
        title = pg.locator(".info .title").first.inner_text()
        pg.screenshot(path=str(ARTIFACTS / "docs.png"))
    finally:
        pg.close()
    assert routes >= 20
    assert errors == 0
    assert "OAS 3.1" in title  # Swagger UI 5 read the 3.1 schema


def _off_centre_deg(api: httpx.Client) -> float:
    h = api.get("/api/state").json()["result"]["head"]
    return math.degrees(max(abs(h["tilt"]), abs(h["verg_dom"]), abs(h["verg_nondom"])))


def test_home_brings_every_axis_within_half_a_degree_of_zero(page: Page, servers) -> None:
    api = _api(servers)
    page.get_by_role("tab", name="Live").click()
    assert _wait(lambda: _off_centre_deg(api) > 2.0, timeout=60), "the head never left the centre"
    page.get_by_role("button", name="Home", exact=True).click()
    # the bound is for a loaded machine: the head is home well within a second when idle
    assert _wait(lambda: _off_centre_deg(api) <= 0.5, timeout=15, every=0.02)


_PLOT_PANELS_JS = """() => {
    const charts = Object.values(window.__viserTestpoints?.uplots || {}).map(t => t.chart);
    return charts
      .map(c => ({
        title: c.root?.querySelector('.u-title')?.textContent || '',
        legend: c.root?.querySelector('.u-legend')?.offsetHeight || 0,
        entries: Array.from(c.root?.querySelectorAll('.u-legend .u-series') || [])
          .map(e => e.textContent.trim()).filter(t => t),
        x: c.axes[0]?.label || '', y: c.axes[1]?.label || '',
        // a series not drawn yet has no _stroke, and uPlot keeps its colour as a function
        strokes: c.series.slice(2, -1)
          .map((s, i) => s._stroke
            || (typeof s.stroke === 'function' ? s.stroke(c, i + 2) : s.stroke))
          .map(String),
        widths: c.series.slice(2, -1).map(s => s.width),
        xticks: (c.axes[0]._splits || []).length,  // uPlot's x axis as laid out
        marker: (() => {  // the reorientation entry's legend marker: border colour, width
          const row = Array.from(c.root?.querySelectorAll('.u-legend .u-series') || [])
            .find(e => e.textContent.trim().startsWith('reorientation'));
          const m = row?.querySelector('.u-marker');
          if (!m) return '';
          const st = getComputedStyle(m);
          return st.borderTopColor + ' ' + st.borderTopWidth;
        })(),
      }))
      .filter(p => /^[a-f]\\) /.test(p.title));
}"""


def test_every_attention_plot_has_a_legend_labelled_axes_and_the_id_palette(
    page: Page,
) -> None:
    from app.palette import TARGET_PALETTE as _PALETTE

    page.get_by_role("tab", name="Attention").click()
    panels = _wait(lambda: (got := page.evaluate(_PLOT_PANELS_JS)) and len(got) == 6 and got, 20)
    assert panels, "six plots of figure 11"
    # the x axis is laid out within RELAYOUT_S of the tab's opening (a plot made in the hidden
    # tab had no x ticks until its y range changed: 2.5 s after the click in a trial)
    laid_out = _wait(
        lambda: all(p["xticks"] >= 5 for p in page.evaluate(_PLOT_PANELS_JS)),
        timeout=RELAYOUT_S + 1.0,
    )
    assert laid_out, page.evaluate(_PLOT_PANELS_JS)
    overlay = {"#3cdc3c", "#28dce6", "#ff9628", "#e00000"}  # tracked, selected, other, reor.
    for p in panels:
        assert p["legend"] > 0 and "reorientation" in p["entries"], p["title"]
        assert p["marker"] == "rgb(224, 0, 0) 2px", p  # REORIENTATION_COLOUR, seen
        assert p["x"] == "t − t_latest (s)" and p["y"], p["title"]
        drawn = [c for c, w in zip(p["strokes"], p["widths"], strict=True) if w > 1]
        assert drawn and all(c in _PALETTE and c not in overlay for c in drawn), p
    ys = {p["title"][:2]: p["y"] for p in panels}
    assert ys["b)"] == "a3·dens" and ys["d)"] == "a2·|v|/max|v|"
    page.screenshot(path=str(ARTIFACTS / "tab-attention-plots.png"))


def _pair_geometry(page: Page) -> dict:
    return page.evaluate(
        """() => {
        const pair = document.getElementById('otelo-pair');
        const d = document.getElementById('otelo-dominant').getBoundingClientRect();
        const n = document.getElementById('otelo-nondominant').getBoundingClientRect();
        let panel = pair.parentElement;
        while (panel && panel.getBoundingClientRect().width <= pair.offsetWidth + 1)
            panel = panel.parentElement;
        return {pair: pair.getBoundingClientRect().width, dom: d.width, nd: n.width,
                panel: pair.parentElement.getBoundingClientRect().width};
    }"""
    )


def test_the_stereo_pair_scales_and_fills_the_panel_at_fit(page: Page) -> None:
    page.get_by_role("tab", name="Live").click()
    try:
        _control(page, "pair size").click()
        page.get_by_role("option", name="2x", exact=True).first.click()
        assert _wait(lambda: _pair_geometry(page)["dom"] == 640, timeout=10)
        _control(page, "pair size").click()
        page.get_by_role("option", name="fit", exact=True).first.click()
        assert _wait(lambda: _pair_geometry(page)["dom"] != 640, timeout=10)
        time.sleep(0.5)
        g = _pair_geometry(page)
        # both images share the panel's width: all of it but the 8 px gap between them
        assert g["dom"] + g["nd"] + 8 == pytest.approx(g["panel"], abs=2)
        assert g["dom"] == pytest.approx(g["nd"], abs=1) and g["dom"] > 320
        page.screenshot(path=str(ARTIFACTS / "pair-fit.png"))
    finally:
        _control(page, "pair size").click()
        page.get_by_role("option", name="1x", exact=True).first.click()


def test_screenshots_of_every_tab(page: Page) -> None:
    for tab in ("Live", "Attention", "Head", "Metrics", "Parameters"):
        page.get_by_role("tab", name=tab).click()
        time.sleep(0.8)
        path = ARTIFACTS / f"tab-{tab.lower()}.png"
        page.screenshot(path=str(path))
        assert path.stat().st_size > 10_000
