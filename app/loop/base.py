"""The one interface of a closed loop, whatever runs it.

Three runners drive a :class:`tracker.Tracker`: the threaded :class:`app.loop.thread.ThreadRunner`
(any source), :class:`app.loop.process.ProcessRunner` (a source in its own
process) and :class:`app.recordings.review.ReviewRunner` (a recording under review). A
:class:`app.session.Session` holds one of them as a :class:`Runner` and reaches nothing
else of it; a review adds the timeline of :class:`ReviewLoop`.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import Any, Protocol, runtime_checkable

from tracker import FrameResult, Params

__all__ = ["TrackerControls", "Runner", "ReviewLoop"]


class TrackerControls(Protocol):
    """What a runner's ``tracker`` offers between frames (the tracker or its mirror)."""

    params: Params

    @property
    def attending(self) -> int | None: ...

    def attend(self, target_id: int | None) -> None: ...

    def force_static_search(self) -> None: ...

    def go_home(self) -> None: ...

    def reset(self) -> None: ...


class RunReport(Protocol):
    """The run's metrics (:class:`tracker.RunMetrics` or a proxy of them)."""

    def report(self, **kwargs: Any) -> dict[str, Any]: ...


@runtime_checkable
class Runner(Protocol):
    """A closed loop a user interface can start, pause, step, reset and watch.

    Frames arrive from the loop's thread to the listeners (:meth:`add_listener`); the
    latest is :meth:`latest` (never blocks). A change of the tracker's state between two
    frames is made while holding :meth:`locked`.
    """

    @property
    def tracker(self) -> TrackerControls: ...

    @property
    def metrics(self) -> RunReport: ...

    @property
    def paused(self) -> bool: ...

    @property
    def frames_done(self) -> int: ...

    def start(self, *, paused: bool = False) -> None: ...

    def stop(self, timeout: float = 5.0) -> None: ...

    def pause(self) -> None: ...

    def resume(self) -> None: ...

    def request_step(self, n: int = 1) -> None: ...

    def reset(self) -> None: ...

    def set_params(self, params: Params) -> None: ...

    def locked(self) -> AbstractContextManager[Any]: ...

    def latest(self) -> Any: ...

    def add_listener(self, fn: Callable[[Any], None]) -> None: ...


@runtime_checkable
class ReviewLoop(Runner, Protocol):
    """A :class:`Runner` over a recording, with its timeline
    (:class:`app.recordings.review.ReviewRunner`)."""

    @property
    def recording(self) -> Any: ...

    def state(self) -> dict[str, Any]: ...

    def seek(self, frame: int) -> None: ...

    def step(self, n: int = 1) -> None: ...

    def set_playing(self, playing: bool) -> None: ...

    def set_speed(self, speed: float) -> None: ...

    def set_loop(self, loop: bool) -> None: ...

    def set_mode(self, mode: str) -> None: ...

    def wait_shown(self, timeout: float = 30.0) -> bool: ...

    def recent_results(self, seq: int, n: int) -> list[FrameResult]: ...
