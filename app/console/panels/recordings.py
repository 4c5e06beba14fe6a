"""Tab Recordings: the recordings folder (open, delete, rename, refresh)."""

from __future__ import annotations

from typing import Any

from app.recordings import CatalogError
from app.session import SessionError

from ..views import recordings_html
from .base import NONE, Ui

__all__ = ["RecordingsPanel"]


class RecordingsPanel:
    """The Recordings tab's widgets, each with its callback beside it."""

    def __init__(self, ui: Ui, gui: Any) -> None:
        self.ui = ui
        self._select: str | None = None
        self.html_recordings = gui.add_html(recordings_html([], None))
        self.dd_recording = gui.add_dropdown("recording", (NONE,), initial_value=NONE)
        self.btn_rec_action = gui.add_button_group("recording action", ("Open", "Delete"))
        self.btn_rec_action.on_click(self._on_action)
        self.txt_rename = gui.add_text("new name", "")
        self.btn_rename = gui.add_button("Rename")
        self.btn_rename.on_click(self._on_rename)
        self.btn_rec_refresh = gui.add_button("Refresh list")
        self.btn_rec_refresh.on_click(lambda _e: self._refresh())

    def _refresh(self, select: str | None = None) -> None:
        """Re-read the folder at the next tick (and then choose ``select``)."""
        if select is not None:
            self._select = select
        self.ui.mark("recordings")

    def _selected(self, event: Any) -> str | None:
        rec_id = self.dd_recording.value
        if rec_id == NONE:
            self.ui.notify(event.client, "Recordings", "Choose a recording first")
            return None
        return str(rec_id)

    def _on_action(self, event: Any) -> None:
        rec_id = self._selected(event)
        if rec_id is None:
            return
        session = self.ui.session
        if event.target.value == "Open":
            try:
                path = session.catalog.path(rec_id)
            except CatalogError as exc:
                self.ui.notify(event.client, "Open refused", str(exc))
                return
            live = session.source
            self.ui.call(session.set_source, f"replay:{path}", client=event)
            if session.source != live:  # opened (a refusal keeps the source)
                # the live run stops: say so, and the way back (a new-user trial found none)
                self.ui.notify(
                    event.client,
                    "Reviewing " + rec_id,
                    f"The live source {live} stopped; Live → source brings it back (a new run).",
                    color="blue",
                )
        elif event.target.value == "Delete":
            try:
                session.delete_recording(rec_id)
            except (CatalogError, SessionError, OSError) as exc:
                self.ui.notify(event.client, "Delete refused", str(exc))
                return
            self.ui.notify(event.client, "Deleted", rec_id, color="green")
        self._refresh()

    def _on_rename(self, event: Any) -> None:
        rec_id = self._selected(event)
        if rec_id is None:
            return
        new = self.txt_rename.value.strip()
        try:
            self.ui.session.rename_recording(rec_id, new)
        except (CatalogError, SessionError, OSError) as exc:
            self.ui.notify(event.client, "Rename refused", str(exc))
            return
        self.ui.notify(event.client, "Renamed", f"{rec_id} -> {new}", color="green")
        self._refresh(select=new)

    # --- updates (the console's update thread) -------------------------------------------
    def sync(self) -> None:
        """The table and the dropdown from the recordings folder."""
        session = self.ui.session
        try:
            recs = session.list_recordings()
        except OSError:
            recs = []
        current = None
        if session.reviewing:
            current = session.review_state()["path"]
        self.html_recordings.content = recordings_html(recs, current)
        ids = tuple(r["id"] for r in recs) or (NONE,)
        # nothing to open, delete, rename (a button group cannot be disabled in viser)
        self.btn_rec_action.visible = bool(recs)
        self.btn_rename.disabled = not recs
        if tuple(self.dd_recording.options) != ids:
            keep = self._select or self.dd_recording.value
            self.dd_recording.options = ids
            if keep in ids:
                self.dd_recording.value = keep
        self._select = None
