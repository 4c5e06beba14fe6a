"""In real Chromium: the API's page lists the overlay layers and the terms of eq. 11 that
``GET /api/meta`` serves (no copy in the page), a new layer included."""

from __future__ import annotations

import pytest

from app.render import OVERLAYS
from tests.test_browser_origin import browser, servers  # noqa: F401 - the shared fixtures
from tracker import TERMS

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def test_the_page_toggles_the_layers_of_api_meta(servers, browser, crosshair_layer) -> None:  # noqa: F811
    page = browser.new_page()
    metas = []
    page.on("response", lambda r: metas.append(r) if "/api/meta" in r.url else None)
    page.goto(servers.api_url + "/")
    page.wait_for_selector("#layers input[data-layer='crosshair']", timeout=20_000)
    boxes = page.locator("#layers label")
    names = [t.strip() for t in boxes.all_inner_texts()]
    assert names == list(OVERLAYS.names()) and names[-1] == "crosshair"
    served = metas[0].json()["layers"]
    assert names == [x["name"] for x in served]
    titles = [boxes.nth(i).get_attribute("title") for i in range(len(names))]
    assert titles == [x["legend"] for x in served]
    assert titles[-1] == "spring green: the 10x10 region of fixation, filled"
    heads = [t.strip() for t in page.locator("#target-heads th").all_inner_texts()]
    assert heads[3 : 3 + len(TERMS)] == list(TERMS)
    # the streams ask for the layers switched on, the new one among them until it is off
    src = page.get_attribute("#view-dominant", "src")
    assert "layers=" + ",".join(names) in src
    page.uncheck("#layers input[data-layer='crosshair']")
    src = page.get_attribute("#view-dominant", "src")
    assert "layers=" + ",".join(names[:-1]) in src and "crosshair" not in src
    page.close()
