"""Which runner a source spec opens: a simulated scenario, a recording, cameras or files."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tracker import Params
from tracker.sim import SCENARIOS, Simulator

from ..loop import Runner
from ..loop.process import ProcessRunner
from ..loop.thread import ThreadRunner
from .errors import SessionError

__all__ = ["SOURCES", "REPLAY_PREFIX", "SourceOptions", "open_runner", "replay_path"]

SOURCES = tuple(f"sim:{s}" for s in sorted(SCENARIOS))
"""Live sources the session can open (simulated scenarios). Any recording is a source too,
``replay:<path>`` (see :meth:`Session.sources` and :meth:`Session.set_source`)."""

REPLAY_PREFIX = "replay:"


@dataclass(frozen=True)
class SourceOptions:
    """How a session opens its sources (see :class:`app.session.Session`)."""

    fps: float
    seed: int
    realtime: bool
    engine_process: bool
    head: Any
    recordings_dir: Path


def replay_path(spec: str, recordings_dir: Path) -> Path:
    """The recording ``spec`` names: as given, else in ``recordings_dir`` (``.mcap`` optional)."""
    p = Path(spec)
    candidates = [p]
    if not p.is_absolute():
        candidates += [recordings_dir / p, recordings_dir / p.name]
    candidates += [c.with_name(c.name + ".mcap") for c in list(candidates) if not c.suffix]
    for c in candidates:
        if c.is_file():
            return c
    return p


def open_runner(source: str, params: Params, opts: SourceOptions) -> Runner:
    """The runner of ``source`` (not started); SessionError (field ``source``) if not."""
    if not isinstance(source, str):
        raise SessionError("source", f"must be a string; got {source!r}")
    if source.startswith(REPLAY_PREFIX):
        return _review_runner(source[len(REPLAY_PREFIX) :].strip(), params, opts)
    if source in SOURCES:
        scenario = source.split(":", 1)[1]
        if opts.engine_process:
            return ProcessRunner(
                scenario, fps=opts.fps, seed=opts.seed, params=params, realtime=opts.realtime
            )
        sim = Simulator(scenario, fps=opts.fps, seed=opts.seed)
        return ThreadRunner(sim, params=params, realtime=opts.realtime, max_frames=None)
    return _device_runner(source, params, opts)


def _review_runner(spec: str, params: Params, opts: SourceOptions) -> Runner:
    from ..recordings import RecordingError, open_recording
    from ..recordings.review import ReviewIndex, ReviewRunner

    if not spec:
        raise SessionError("source", "replay: needs a recording path, replay:<path>")
    try:
        index = ReviewIndex(open_recording(replay_path(spec, opts.recordings_dir)))
    except RecordingError as exc:
        raise SessionError("source", str(exc).splitlines()[0]) from None
    return ReviewRunner(index, params)


def _device_runner(source: str, params: Params, opts: SourceOptions) -> Runner:
    from ..sources import SourceError, handles, open_source

    if not handles(source):
        raise SessionError(
            "source",
            f"must be one of {list(SOURCES)}, replay:<recording> or a camera/video "
            f"source (cameras:A,B, sbs:DEV, video:L,R, sbs-video:F, frames:DIR, "
            f"virtual:VIDEO); got {source!r}",
        )
    try:
        src = open_source(source, fps=opts.fps, realtime=True, head=opts.head)
    except (SourceError, OSError, ValueError) as exc:
        raise SessionError("source", str(exc).splitlines()[0]) from None
    # cameras and paced files set the rate themselves: no extra pacing here
    return ThreadRunner(src, params=params, realtime=False, max_frames=None)


def close_source(runner: Any) -> None:
    """Release a runner's source (camera threads, files) if it has anything to release."""
    close = getattr(getattr(runner, "source", None), "close", None)
    if callable(close):
        try:
            close()
        except Exception:  # noqa: BLE001 - a failing device must not prevent a switch
            pass
