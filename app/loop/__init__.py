"""The closed loop around the engine.

:class:`Runner` is the one interface a :class:`app.session.Session` holds
(:mod:`app.loop.base`); :class:`ThreadRunner` runs a loop in a thread
(:mod:`app.loop.thread`, with the :class:`Source` and :class:`Frame` protocols of a
source), :class:`app.loop.process.ProcessRunner` in a child process
(:mod:`app.loop.child`, :mod:`app.loop.channel`); both pace real time with one
:class:`Pacer`.
"""

from .base import ReviewLoop, Runner, TrackerControls
from .pacer import Pacer
from .thread import Frame, Observed, Snapshot, Source, ThreadRunner

__all__ = [
    "Runner",
    "ReviewLoop",
    "TrackerControls",
    "Pacer",
    "ThreadRunner",
    "Observed",
    "Snapshot",
    "Source",
    "Frame",
]
