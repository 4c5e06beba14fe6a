"""Tab Live: run control, source, recording, top-down attention, overlay toggles, legend."""

from __future__ import annotations

import time
from typing import Any

from app.render import OVERLAYS
from app.session.summaries import attention_truth_note, tracked_label

from .base import NONE, Ui

__all__ = ["LivePanel"]


class LivePanel:
    """The Live tab's widgets, each with its callback beside it."""

    def __init__(self, ui: Ui, gui: Any) -> None:
        self.ui = ui
        session = ui.session
        self.md_pair = gui.add_markdown(
            "Stereo pair as in the paper: **non-dominant (right) | dominant (left)** "
            "(floating window, top left). Click a target on the dominant image (or on the "
            "dominant camera's image in the 3-D view) to attend to it."
        )
        self.md_attending = gui.add_markdown("", visible=False)
        self.num_frame = gui.add_number(
            "frame",
            0,
            disabled=True,
            hint="Engine frame of the latest result: the frame of the images shown",
        )
        self.md_status = gui.add_markdown("")
        self.btn_run = gui.add_button_group("Run", ("Pause", "Resume", "Step", "Reset"))
        self.btn_run.on_click(self._on_run)
        self.btn_static = gui.add_button(
            "Force static search", hint="Empty the dynamic list and return to static search"
        )
        self.btn_static.on_click(lambda _e: ui.call(session.static_search))
        self.btn_home = gui.add_button(
            "Home", hint="Send the head to the centre (every axis at 0°); static search there"
        )
        self.btn_home.on_click(lambda e: ui.call(session.home, client=e))
        self.md_limits = gui.add_markdown("", visible=False)
        self.dd_source = gui.add_dropdown(
            "source",
            tuple(session.sources()),
            initial_value=session.source,
            hint="Camera pair / scenario, or a recording (replay:<path>) to review",
        )
        self.dd_source.on_update(self._on_source)
        with gui.add_folder("Recording"):
            self._build_recording(gui)
        with gui.add_folder("Top-down attention"):
            self.dd_attend = gui.add_dropdown(
                "target", (NONE,), initial_value=NONE, hint="A target of the latest frame"
            )
            self.btn_attend = gui.add_button_group("attend", ("Attend", "Release"))
            self.btn_attend.on_click(self._on_attend)
        texts = OVERLAYS.legend(self.ui.session.params)
        with gui.add_folder("Overlays"):
            self.layer_boxes = {
                name: gui.add_checkbox(name, True, hint=texts[name]) for name in OVERLAYS.names()
            }
        with gui.add_folder("Legend"):
            lines = ["Display: **non-dominant (right) | dominant (left)**, as in the paper.", ""]
            lines += [f"- **{k}**: {v}" for k, v in texts.items()]
            self.md_legend = gui.add_markdown("\n".join(lines))
        self._last_ids: tuple[int, ...] = ()
        self._attend_shown: str | None = None  # the request the target list last followed
        self._truth_t, self._truth_text = -1e9, ""  # the truth's word on the request, cached

    def _build_recording(self, gui: Any) -> None:
        self.cb_record = gui.add_checkbox(
            "Record",
            False,
            hint="Record every frame to MCAP in the recordings folder (the tracker restarts "
            "from static search as the recording starts)",
        )
        self.cb_record.on_update(self._on_record)
        self.md_recording = gui.add_markdown("Not recording.")

    # --- callbacks (viser's thread pool) ---------------------------------------------------
    def _on_run(self, event: Any) -> None:
        s = self.ui.session
        fn = {"Pause": s.pause, "Resume": s.resume, "Step": s.step, "Reset": s.reset}.get(
            event.target.value
        )
        if fn is not None:
            self.ui.call(fn, client=event)

    def _on_source(self, event: Any) -> None:
        if event.client is None:
            return  # the echo of a server-side update
        session = self.ui.session
        value = self.dd_source.value
        if value == session.source:
            return
        try:
            session.set_source(value)
        except ValueError as exc:  # SessionError is a ValueError
            self.ui.notify(event.client, "Source refused", str(exc))
            self.dd_source.value = session.source

    def _on_record(self, event: Any) -> None:
        if event.client is None:
            return  # the echo of a server-side update
        session = self.ui.session
        want = bool(self.cb_record.value)
        if want == session.recording_state()["recording"]:
            return
        fn = session.start_recording if want else session.stop_recording
        state = self.ui.call(fn, client=event)
        if want and state is not None:
            self.ui.notify(
                event.client,
                "Recording",
                f"to {state['path']}. The tracker restarted from static search (frame 0, "
                "target ids from 1), so that replaying the file reproduces it exactly.",
                color="green",
            )
        self.ui.mark("recording")

    def _on_attend(self, event: Any) -> None:
        session = self.ui.session
        if event.target.value == "Release":
            self.ui.call(session.attend, None, client=event)
            return
        value = self.dd_attend.value
        if value == NONE:
            self.ui.notify(event.client, "Attend", "Choose a target first")
            return
        try:
            tid = int(str(value).split()[1])
        except (IndexError, ValueError):
            return
        self.ui.call(session.attend, tid, client=event)

    # --- updates (the console's update thread) -------------------------------------------
    def layers(self) -> list[str]:
        """The overlay layers switched on."""
        return [k for k, box in self.layer_boxes.items() if box.value]

    def sync_control(self) -> None:
        """Source dropdown and the top-down attention note from the session."""
        session = self.ui.session
        st = session.control_state()
        if self.dd_source.value != st["source"]:
            if st["source"] not in self.dd_source.options:
                self.dd_source.options = tuple(session.sources())
            self.dd_source.value = st["source"]
        att = st.get("attend")
        chosen = f"target {att['id']}" if att is not None and att["id"] is not None else None
        if chosen != self._attend_shown and (chosen is None or chosen in self.dd_attend.options):
            # a new request (a click on the image, the API): the list follows it once, and
            # is left alone while the user picks another target
            self._attend_shown = chosen
            if chosen is not None:
                self.dd_attend.value = chosen
        if att is None:
            self.md_attending.visible = False
        else:
            held = " (held until Release)" if att["id"] is not None else ""
            text = f"> **Top-down attention: {att['note']}**{held}{self._truth_note(att['id'])}"
            if self.md_attending.content != text:
                self.md_attending.content = text
            self.md_attending.visible = True

    def _truth_note(self, attending: int | None) -> str:
        """:func:`app.session.summaries.attention_truth_note`, read at most once a second
        (it asks the run's metrics for their report)."""
        if attending is None:
            return ""
        now = time.monotonic()
        if now - self._truth_t >= 1.0:
            self._truth_t = now
            self._truth_text = attention_truth_note(self.ui.session.attention_truth(), attending)
        return self._truth_text

    def sync_sources(self) -> None:
        """The source dropdown's options (recordings come and go)."""
        session = self.ui.session
        sources = tuple(session.sources())
        if tuple(self.dd_source.options) != sources:
            self.dd_source.options = sources
            if self.dd_source.value != session.source:
                self.dd_source.value = session.source

    def sync_recording(self) -> None:
        """The Record checkbox and its note."""
        session = self.ui.session
        st = session.recording_state()
        if bool(self.cb_record.value) != st["recording"]:
            self.cb_record.value = st["recording"]
        self.cb_record.disabled = session.reviewing
        if st["recording"]:
            text = f"**Recording** to `{st['path']}` · {st['frames']} frames"
        elif session.reviewing:
            text = "Reviewing a recording: choose a live source to record."
        elif st["last"]:
            text = f"Not recording. Last: `{st['last']}`"
        else:
            text = "Not recording."
        if self.md_recording.content != text:
            self.md_recording.content = text

    def push_status(self, res: Any) -> None:
        """Run state line, the attend dropdown's targets (of ``res``), control."""
        session = self.ui.session
        st = session.control_state()
        motion = "-" if res is None else res.motion.replace("_", " ")
        txt = (
            f"**{'paused' if st['paused'] else 'running'}** · source `{st['source']}` · "
            f"motion: **{motion}** · tracked: {None if res is None else tracked_label(res)} · "
            f"selected: {None if res is None else res.selected_id} · "
            f"{_rate_text(session.engine_rate())}"
        )
        if self.md_status.content != txt:
            self.md_status.content = txt
        warn = session.limit_warnings(res) if res is not None else []
        text = "  \n".join(f"⚠ **near a limit**: {w}" for w in warn)
        if self.md_limits.content != text:
            self.md_limits.content = text
            self.md_limits.visible = bool(text)

    def push_targets(self, res: Any) -> None:
        """The attend dropdown: "(none)", then the targets of the latest frame and the
        attended one while its request is held, seen or not. The choice stands while its
        target is listed, else it is "(none)": with the targets alone as options, viser
        showed the first one whenever the choice left, and Attend attended whatever it
        showed; and a lost attended target left the list, the dropdown saying "(none)" while
        the banner said it was held (both found by new-user trials)."""
        ids: tuple[int, ...] = ()
        if res is not None:
            held = {res.attended_id} if res.attended_id is not None else set()
            ids = tuple(sorted({t.id for t in res.targets} | held))
        if ids != self._last_ids:
            self._last_ids = ids
            opts = (NONE, *(f"target {i}" for i in ids))
            current = self.dd_attend.value
            self.dd_attend.options = opts
            self.dd_attend.value = current if current in opts else NONE
        self.sync_control()


def _rate_text(rate: float | None) -> str:
    """The engine's rate on the status line; none while paused."""
    return "- pairs/s (paused)" if rate is None else f"{rate:.1f} pairs/s"
