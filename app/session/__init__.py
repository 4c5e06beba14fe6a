"""A live session: one source, one tracker, one runner, shared by every user interface.

The console (viser), the HTTP API and any number of browsers act on one :class:`Session`;
every change goes through it, so a change made in one shows in all (each UI subscribes to
its events). The session knows no algorithm: it moves parameter sets, commands and frame
results between the engine (:mod:`tracker`) and the interfaces.

Layout: :mod:`.core` (the :class:`Session`: source, run control, parameters, attention,
frames), :mod:`.sources` (which runner a source spec opens), :mod:`.events`,
:mod:`.presets`, :mod:`.recordings` (recording and the recordings folder), :mod:`.review`
(the timeline of a recording under review), :mod:`.summaries` (what the interfaces show of
frames). The session holds its loop as an :class:`app.loop.Runner`.
"""

from .core import Session
from .errors import SessionError
from .presets import PRESET_NAME
from .sources import REPLAY_PREFIX, SOURCES
from .summaries import FrameSummary, target_status

__all__ = [
    "Session",
    "SessionError",
    "FrameSummary",
    "SOURCES",
    "REPLAY_PREFIX",
    "PRESET_NAME",
    "target_status",
]
