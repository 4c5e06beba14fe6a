"""The console's display path: the machine-readable frame code and the image fan-out."""

from __future__ import annotations

import asyncio
import re

import cv2
import numpy as np
import pytest

from app.display import DisplayImages
from app.render import draw_frame_code, read_frame_code, to_jpeg


@pytest.mark.parametrize("number", [0, 1, 255, 256, 4660, 40961, 65535])
def test_frame_code_survives_jpeg(number: int) -> None:
    rng = np.random.default_rng(number)
    img = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)  # worst case: noise around it
    draw_frame_code(img, number)
    back = cv2.cvtColor(cv2.imdecode(np.frombuffer(to_jpeg(img), np.uint8), 1), cv2.COLOR_BGR2RGB)
    assert read_frame_code(back) == number


def test_frame_code_layout_and_wrap() -> None:
    img = np.full((240, 320, 3), 90, np.uint8)
    draw_frame_code(img, 0b1000_0000_0000_0001 + (1 << 16))  # wraps mod 2**16
    # 16 cells of 8x8 on the 8-px grid, bottom-right: x 192..319, y 232..239
    assert (img[232:240, 192:200] == 255).all() and (img[232:240, 312:320] == 255).all()
    assert (img[232:240, 200:312] == 0).all()
    assert (img[:232] == 90).all() and (img[232:, :192] == 90).all()
    assert read_frame_code(img) == 0b1000_0000_0000_0001
    with pytest.raises(ValueError, match="too small"):
        draw_frame_code(np.zeros((8, 100, 3), np.uint8), 1)


def test_display_wakes_waiters_once_per_publication() -> None:
    display = DisplayImages()

    async def scenario() -> list:
        got = []
        empty = await display.next_after(0, timeout=0.05)  # nothing published yet
        waiter = asyncio.ensure_future(display.next_after(0, timeout=2.0))
        await asyncio.sleep(0.05)
        assert not waiter.done()
        loop = asyncio.get_running_loop()
        await loop.run_in_executor(None, display.publish, 3, b"d", b"n")  # another thread
        first = await waiter
        got += [empty, first]
        got.append(await display.next_after(first.seq, timeout=0.05))  # no newer one: None
        return got

    empty, first, none = asyncio.run(scenario())
    assert empty is None and none is None
    assert (first.seq, first.frame, first.jpeg("dominant"), first.jpeg("nondominant")) == (
        1,
        3,
        b"d",
        b"n",
    )
    assert display.latest() is first


def test_the_overlay_legend_gives_the_sizes_of_the_parameters() -> None:
    from app.render import OVERLAYS, legend
    from tracker import Params

    texts = legend(Params(fixation_region=24, test_window=40, band_rows=9, periphery_block=8))
    assert "24x24 region of fixation" in texts["fixation"]
    assert "40x40 test window" in texts["test_window"]
    assert "(9 rows)" in texts["epipolar"] and "8x8 cells" in texts["fovea"]
    assert set(texts) == set(OVERLAYS.names())  # one line per layer, none missing


def test_the_per_target_tables_explain_why_n_t_can_exceed_the_detected_frames() -> None:
    from app.console.views.tables import metrics_html
    from tracker.metric import N_T_FOOTNOTE, format_table

    target = {
        "id": 3,
        "detected_frames": 10,
        "registered_pairs": 9,
        "correct_registration_pairs": None,
        "tracked_frames": 12,  # two frames held without being detected
        "in_window_dominant": 8,
        "in_window_nondominant": 7,
        "lock_on_dominant": 8 / 12,
        "lock_on_nondominant": 7 / 12,
    }
    report = {"targets": [target], "source": "sim:B", "frames": 12, "processed_frames": 12}
    text = format_table(report)
    assert re.search(r"Selected and tracked, N_t\* \(frames\) +12", text) and "67/58" in text
    assert text.endswith("* " + N_T_FOOTNOTE) and "not shown" not in text
    # a target never tracked, beside a tracked one, is named as left out
    idle = {**target, "id": 5, "tracked_frames": 0, "in_window_dominant": 0}
    text2 = format_table({**report, "targets": [target, idle]})
    assert "Target 5" not in text2 and "(1 more target not shown, ids 5:" in text2
    assert "held" in N_T_FOOTNOTE and "* N_t counts every frame" in metrics_html(report)
    # the run's frame count says what a frame that was not processed is
    report = {**report, "frames": 14}
    assert "frames grabbed (processed)</td><td" in metrics_html(report)
    assert "14 (12; the rest arrived during a ballistic motion" in metrics_html(report)
