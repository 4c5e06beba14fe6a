"""The review of a recording (source ``replay:<path>``): the timeline and the comparison.

A mixin of :class:`app.session.Session`. Each method raises :class:`SessionError` when the
source is not a recording or a value is out of range; a change emits ``review`` and
``control``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, cast

from .errors import SessionError

if TYPE_CHECKING:
    from tracker import Params

    from ..loop import ReviewLoop, Runner

__all__ = ["ReviewControls"]


class ReviewControls:
    """The ``review_*`` methods of a session."""

    if TYPE_CHECKING:  # provided by the session
        runner: Runner
        _source: str
        _compare_cache: tuple[tuple[str, str], dict[str, Any]] | None
        _compare_runs: dict[str, Any]

        @property
        def reviewing(self) -> bool: ...

        @property
        def params(self) -> Params: ...

        def _emit(self, kind: str, payload: Any) -> None: ...

        def _apply(self, new: Params) -> Params: ...

        def control_state(self) -> dict[str, Any]: ...

    def _review(self) -> ReviewLoop:
        if not self.reviewing:
            raise SessionError(
                "source", f"not reviewing a recording (source {self._source!r}); open replay:<path>"
            )
        return cast("ReviewLoop", self.runner)

    def _review_call(self, field: str, fn: Callable[[], Any]) -> dict[str, Any]:
        try:
            fn()
        except ValueError as exc:
            raise SessionError(field, str(exc)) from None
        state = self.review_state()
        self._emit("review", state)
        self._emit("control", self.control_state())
        return state

    def _review_echo(self) -> None:
        if self.reviewing:
            self._emit("review", self.review_state())

    def review_state(self) -> dict[str, Any]:
        """The review's timeline: ``mode`` (``as_recorded`` or ``rerun``), ``frame`` (the
        frame asked for, 0-based position in the file), ``n_frames``, ``playing``,
        ``speed`` (times real time), ``loop``; also ``shown`` (the frame on screen), ``busy``
        (a re-run toward ``frame`` is under way), ``rerun_cached``, ``path``,
        ``frame_index``, ``t`` and ``tracker_frame`` of the frame shown."""
        return self._review().state()

    def review_seek(self, frame: int) -> dict[str, Any]:
        """Show frame ``frame`` (0 .. n_frames-1); in re-run mode the tracker runs up to it."""
        r = self._review()
        return self._review_call("frame", lambda: r.seek(frame))

    def review_play(self) -> dict[str, Any]:
        """Play from the frame shown at the review's speed (at the end: stop, or loop)."""
        r = self._review()
        return self._review_call("playing", lambda: r.set_playing(True))

    def review_pause(self) -> dict[str, Any]:
        """Stop playing at the frame shown."""
        r = self._review()
        return self._review_call("playing", lambda: r.set_playing(False))

    def review_step(self, n: int = 1) -> dict[str, Any]:
        """Pause and move ``n`` frames (negative: back; clipped to the recording)."""
        r = self._review()
        if isinstance(n, bool) or not isinstance(n, int) or not -10000 <= n <= 10000:
            raise SessionError("n", f"must be an integer in [-10000, 10000]; got {n!r}")
        return self._review_call("n", lambda: r.step(n))

    def review_speed(self, speed: float) -> dict[str, Any]:
        """Playback speed, 0.25 to 8 times real time (SessionError naming the range)."""
        r = self._review()
        return self._review_call("speed", lambda: r.set_speed(speed))

    def review_loop(self, loop: bool) -> dict[str, Any]:
        """Start again at the end (or not)."""
        r = self._review()
        return self._review_call("loop", lambda: r.set_loop(loop))

    def review_mode(self, mode: str) -> dict[str, Any]:
        """``as_recorded`` (the recorded results) or ``rerun`` (the tracker again, current
        parameters, on the recorded pairs; the head is not moved)."""
        r = self._review()
        return self._review_call("mode", lambda: r.set_mode(mode))

    def review_wait(self, timeout: float = 30.0) -> bool:
        """Wait until the frame asked for is shown (re-run done); False on timeout."""
        return bool(self._review().wait_shown(timeout))

    def review_recorded_params(self) -> Params:
        """Make the recording's initial parameters the current ones (for a re-run)."""
        rec = self._review().recording
        return self._apply(rec.initial_params)

    def review_compare(self) -> dict[str, Any]:
        """:func:`app.recordings.report.compare` of the recording under its recorded parameters (run
        ``a``) and the current ones (run ``b``); the last answer is cached."""
        from ..recordings.report import compare

        rec = self._review().recording
        params = self.params
        key = (str(rec.path), params.to_json())
        hit = self._compare_cache
        if hit is not None and hit[0] == key:
            return hit[1]
        runs: dict[str, Any] = {}
        out = compare(rec, None, params, results=runs)
        self._compare_cache = (key, out)
        self._compare_runs = runs
        return out

    def review_compare_runs(self) -> dict[str, Any]:
        """Each run's results of the last :meth:`review_compare` (``a``, ``b``; empty
        before one), for drawing both runs' curves."""
        return dict(self._compare_runs)

    def review_compare_md(self) -> str:
        """The whole comparison as markdown, every differing frame listed (the download)."""
        from ..recordings.report import format_compare_md

        return format_compare_md(self.review_compare())
