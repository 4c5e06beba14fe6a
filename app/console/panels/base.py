"""What every panel of the console shares: the session, notifications, refusals, and the
marks that tell the update thread what to redraw.

A panel builds its widgets with their callbacks beside them (viser's examples' style) and
talks to the session's public interface only; a callback that changes something the update
thread shows calls :meth:`Ui.mark`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any
from urllib.parse import quote

import viser

from app.session import Session, SessionError
from tracker import ParamError

__all__ = ["NONE", "Ui"]

NONE = "(none)"
PLOT_HZ = 5.0
"""Updates a second of the attention plots, the status line and the frame counter (each GUI
message costs every browser a re-render; the images carry their own frame number)."""
"""The entry of an empty dropdown."""

MARKS = ("params", "presets", "control", "recording", "review", "recordings", "tune")
"""What the update thread may have to bring up to date (all of it at the start)."""


class Ui:
    """The console's shared state for its panels.

    Parameters
    ----------
    session : Session
        The live session.
    server : viser.ViserServer
        The console's viser server.
    api_port : int, optional
        The HTTP API's port (the pair and the dynamic list link there).
    token : str, optional
        The API's token, put in those links.
    """

    def __init__(
        self,
        session: Session,
        server: viser.ViserServer,
        api_port: int | None,
        token: str | None,
    ) -> None:
        self.session = session
        self.server = server
        self.api_port = api_port
        self.token = token
        self.wake = threading.Event()
        self._marks = set(MARKS)
        self.image_size = (160, 120)
        """(width, height) of the source's images."""

    def mark(self, *what: str) -> None:
        """Ask the update thread to bring ``what`` (of :data:`MARKS`) up to date."""
        self._marks.update(what)
        self.wake.set()

    def take(self, what: str) -> bool:
        """Whether ``what`` was marked; the mark is cleared."""
        if what not in self._marks:
            return False
        self._marks.discard(what)
        return True

    def notify(self, client: Any, title: str, body: str, color: str = "red") -> None:
        """A notification to ``client`` (None: every client)."""
        targets = [client] if client is not None else list(self.server.get_clients().values())
        for c in targets:
            try:
                c.add_notification(title, body, auto_close_seconds=6.0, color=color)
            except Exception:  # noqa: BLE001 - a closed client
                pass

    def call(self, fn: Callable[..., Any], *args: Any, client: Any = None) -> Any:
        """``fn(*args)``; a refusal is notified to the event's client and gives None."""
        cl = getattr(client, "client", None)
        try:
            out = fn(*args)
        except (SessionError, ParamError, ValueError) as exc:
            self.notify(cl, "Refused", str(exc))
            return None
        self.wake.set()
        return out

    def token_query(self, first: str = "&") -> str:
        """``&token=T`` (or ``?token=T``) for the API's URLs, empty without a token."""
        return f"{first}token={quote(self.token)}" if self.token else ""

    def baseline(self) -> float:
        """The head's baseline (m) for the 3-D view, 0.25 when the source names none."""
        src = getattr(self.session.runner, "source", None)
        b = getattr(src, "baseline", None)
        return float(b) if b else 0.25
