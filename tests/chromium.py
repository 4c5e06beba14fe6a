"""Shared by the browser tests: Debian's Chromium through Playwright, and a wait helper."""

from __future__ import annotations

import os
import re
import time
from pathlib import Path

from app import bench_console

CHROMIUM = bench_console.CHROMIUM  # the bench's browser and launch arguments: one of each
ARGS = bench_console.CHROMIUM_ARGS
ARTIFACTS = Path(
    os.environ.get("OTELO_ARTIFACTS", Path(__file__).resolve().parents[1] / "test-artifacts")
)


def wait_for(cond, timeout: float = 10.0, every: float = 0.05):
    """Poll ``cond()`` until it is truthy (returned) or ``timeout`` s pass (None)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = cond()
        if got:
            return got
        time.sleep(every)
    return None


def shown_frame(page, camera: str = "dominant") -> int | None:
    """The frame number coded into the console's ``camera`` image as displayed now
    (the console must have ``frame_code`` on)."""
    from app.display import FRAME_CODE_JS

    return page.evaluate(FRAME_CODE_JS, f"otelo-{camera}")


def close_notifications(page) -> None:  # noqa: ANN001
    """Close the console's notifications (they cover the images in screenshots)."""
    for btn in page.locator(".mantine-Notification-closeButton").all():
        try:
            btn.click(timeout=1000)
        except Exception:  # noqa: BLE001 - notification gone already
            pass


def labelled_input(page, label: str):  # noqa: ANN001
    """The text or number input of the console row labelled ``label`` (viser's label ``for``
    does not name a text input's id)."""
    lab = page.locator("label", has_text=re.compile("^" + re.escape(label) + "$")).first
    return lab.locator("xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input")


def set_value(box, handle, value: int | str) -> None:  # noqa: ANN001
    """Type ``value`` into a box and wait until the server holds it, typing it again if it
    does not: viser dropped the first edit of a box just after its tab opened, now and then
    (the trials box showed 2, the server kept 10 and the study ran 10 trials)."""
    for _ in range(3):
        box.fill(str(value))
        box.press("Tab")
        if wait_for(lambda: handle.value == value, timeout=3):
            return
    raise AssertionError(f"the server never got {value} (it holds {handle.value})")
