"""Tab Review: a recording's timeline, play/pause/step, speed, loop, as recorded or re-run
with the current parameters, and the comparison of the recorded and current parameters."""

from __future__ import annotations

import base64
import threading
from typing import Any

from app.figure11 import compare_figure, png_bytes

from ..views import api_base_js, compare_html, review_markdown
from .base import Ui

__all__ = ["ReviewPanel", "SPEEDS", "REVIEW_MODES", "PLAYBACK"]

SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x", "8x")
REVIEW_MODES = {"as recorded": "as_recorded", "re-run (current parameters)": "rerun"}
PLAYBACK = ("Play", "Pause", "Back", "Forward")
"""Review buttons: play, pause, one frame back, one frame forward."""


class ReviewPanel:
    """The Review tab's widgets, each with its callback beside it."""

    def __init__(self, ui: Ui, gui: Any) -> None:
        self.ui = ui
        session = ui.session
        self._compare_busy = False
        self.md_review = gui.add_markdown(review_markdown(None, None))
        self.sl_timeline = gui.add_slider(
            "timeline", 0, 1, 1, 0, disabled=True, hint="Frame of the recording (0-based)"
        )
        self.sl_timeline.on_update(self._on_timeline)
        self.btn_playback = gui.add_button_group("playback", PLAYBACK)
        self.btn_playback.on_click(self._on_playback)
        self.dd_speed = gui.add_dropdown("speed", SPEEDS, initial_value="1x")
        self.dd_speed.on_update(self._on_speed)
        self.cb_loop = gui.add_checkbox("loop", False, hint="Start again at the end")
        self.cb_loop.on_update(self._on_loop)
        self.dd_review_mode = gui.add_dropdown(
            "replay",
            tuple(REVIEW_MODES),
            initial_value="as recorded",
            hint="as recorded: the recorded result of each frame; re-run: the recorded images "
            "and encoder readings fed to a tracker with the current parameters (the head is "
            "not moved; the command it would give is shown)",
        )
        self.dd_review_mode.on_update(self._on_review_mode)
        self.btn_recorded_params = gui.add_button(
            "Use the recorded parameters", hint="Set the sliders to the recording's parameters"
        )
        self.btn_recorded_params.on_click(
            lambda e: ui.call(session.review_recorded_params, client=e)
        )
        with gui.add_folder("Compare"):
            self.md_compare = gui.add_markdown(
                "Re-run the recording under its recorded parameters (a) and the current ones "
                "(b): the frames where the selection differs, both runs' reorientations and "
                "lock-on tables."
            )
            self.btn_compare = gui.add_button("Compare recorded vs current parameters")
            self.btn_compare.on_click(self._on_compare)
            self.html_compare = gui.add_html("")

    # --- callbacks (viser's thread pool) ---------------------------------------------------
    def _user_change(self, event: Any) -> bool:
        """A change by a user (not the echo of a server-side update) while reviewing."""
        return event.client is not None and self.ui.session.reviewing

    def _on_timeline(self, event: Any) -> None:
        if not self._user_change(event):
            return
        frame = int(round(float(self.sl_timeline.value)))
        if frame != self.ui.session.review_state()["frame"]:
            self.ui.call(self.ui.session.review_seek, frame, client=event)

    def _on_playback(self, event: Any) -> None:
        s = self.ui.session
        fn = {
            "Play": s.review_play,
            "Pause": s.review_pause,
            "Back": lambda: s.review_step(-1),
            "Forward": lambda: s.review_step(1),
        }.get(event.target.value)
        if fn is not None:
            self.ui.call(fn, client=event)

    def _on_speed(self, event: Any) -> None:
        if self._user_change(event):
            speed = float(self.dd_speed.value.rstrip("x"))
            self.ui.call(self.ui.session.review_speed, speed, client=event)

    def _on_loop(self, event: Any) -> None:
        if self._user_change(event):
            self.ui.call(self.ui.session.review_loop, bool(self.cb_loop.value), client=event)

    def _on_review_mode(self, event: Any) -> None:
        if not self._user_change(event):
            return
        mode = REVIEW_MODES.get(self.dd_review_mode.value)
        if mode is not None and mode != self.ui.session.review_state()["mode"]:
            self.ui.call(self.ui.session.review_mode, mode, client=event)

    def _on_compare(self, event: Any) -> None:
        if not self.ui.session.reviewing:
            self.ui.notify(event.client, "Compare", "Open a recording first (source replay:...)")
            return
        if self._compare_busy:
            return
        self._compare_busy = True
        self.md_compare.content = "Comparing: re-running the recording twice..."
        threading.Thread(target=self._compare, name="otelo-compare", daemon=True).start()

    def _compare(self) -> None:
        try:
            cmp = self.ui.session.review_compare()
        except ValueError as exc:  # SessionError is a ValueError
            self.md_compare.content = f"**Compare refused:** {exc}"
            return
        finally:
            self._compare_busy = False
        n = cmp["differing_frames"]
        self.md_compare.content = (
            f"{n} of {cmp['frames']} frames differ (a: recorded parameters, b: current)."
        )
        runs = self.ui.session.review_compare_runs()
        figure = compare_figure(
            [runs.get("a", []), runs.get("b", [])], ["a: recorded parameters", "b: current"]
        )
        png = base64.b64encode(png_bytes(figure)).decode()
        api = api_base_js(self.ui.api_port) if self.ui.api_port is not None else None
        link = (
            f"<a id='otelo-compare-download' href='#' onclick=\"this.href={api}+"
            f"'/api/review/compare.md{self.ui.token_query('?')}'\" download='compare.md'>"
            "Download the full report (every differing frame, markdown)</a>"
            if api is not None
            else ""
        )
        self.html_compare.content = (
            f"<div style='margin:0 8px;font-size:11px'>{link}</div>"
            + compare_html(cmp)
            + f"<img id='otelo-compare-figure' style='width:100%' alt='both runs, Figure 11' "
            f"src='data:image/png;base64,{png}'>"
        )

    # --- updates (the console's update thread) -------------------------------------------
    def sync(self) -> None:
        """The timeline and its controls to the session's review state."""
        session = self.ui.session
        reviewing = session.reviewing
        self.btn_playback.visible = reviewing  # a button group cannot be disabled in viser
        for h in (
            self.sl_timeline,
            self.dd_speed,
            self.cb_loop,
            self.dd_review_mode,
            self.btn_recorded_params,
            self.btn_compare,
        ):
            h.disabled = not reviewing
        if not reviewing:
            self.md_review.content = review_markdown(None, None)
            return
        st = session.review_state()
        self._sync_controls(st)
        snap = session.latest()
        text = review_markdown(st, None if snap is None else snap.result)
        if self.md_review.content != text:
            self.md_review.content = text

    def _sync_controls(self, st: dict[str, Any]) -> None:
        top = max(1, st["n_frames"] - 1)
        if self.sl_timeline.max != top:
            self.sl_timeline.max = top
        if int(self.sl_timeline.value) != st["frame"]:
            self.sl_timeline.value = st["frame"]
        speed = f"{st['speed']:g}x"
        if speed in SPEEDS and self.dd_speed.value != speed:
            self.dd_speed.value = speed
        if bool(self.cb_loop.value) != st["loop"]:
            self.cb_loop.value = st["loop"]
        label = next(k for k, v in REVIEW_MODES.items() if v == st["mode"])
        if self.dd_review_mode.value != label:
            self.dd_review_mode.value = label
