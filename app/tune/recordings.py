"""What a study needs of a recording, and the two ways of re-running one under new parameters.

This is the tuner's only door to the recordings (:mod:`app.recordings`, :mod:`app.headless`).

**Closed loop** where the source can be made again from what the recording holds: other
weights would have moved the head elsewhere, so the run must be redone with the head obeying
the candidate's commands.

- ``sim``: a recording of ``otelo run --record`` (header ``scenario``, ``seed``, ``fps``,
  ``duration``, ``speed_scale``, ``faults``, ``rendering``) is the simulator run again from
  its first frame (:func:`app.headless.run_scenario`), scored by its ground truth.
- ``virtual``: a virtual head over a video (header ``source`` ``virtual:...``) recorded from
  the video's first frame is the same source opened again for the recorded number of frames
  (:func:`app.headless.run_source`), scored by the background-subtraction truth of
  :mod:`app.evaluate`.

**Open loop** otherwise (real cameras; a session's recording that started mid-run; a
``replay:``): the recorded images and encoder readings are fed to a tracker with the
candidate parameters (:func:`app.recordings.iter_rerun`, the review's re-run mode); the head is
not moved, the command it would give is what is scored. Recorded operator actions are *not*
re-applied (that would force the operator's choices on the candidate): they are what the
candidate's choices are compared with.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from app.recordings import RecordingError
from tracker import FrameResult, Params
from tracker.sim import Truth

__all__ = [
    "MODES",
    "RecordingError",
    "OpenFrame",
    "TuneRecording",
    "attend_frames",
    "describe",
    "iter_open",
    "run_closed",
]

MODES = ("sim", "virtual", "open")
"""How a recording is re-run: closed loop on the simulator or a virtual head, or open loop."""


@dataclass(frozen=True)
class TuneRecording:
    """A recording as a study sees it (plain data: it travels to the Dask workers).

    Attributes
    ----------
    path : str
        The file (workers read it from this path: it must be on a path they share).
    mode : str
        One of :data:`MODES`.
    source : str
        The recorded source string.
    fps : float
    n_frames : int
    params : dict
        The recording's initial parameter set: a candidate changes only the tuned fields.
    attends : int
        Operator attend actions recorded (the agreement is scored where there are any).
    recovered : str
        What :meth:`app.recordings.Recording.summary` says of a damaged file (cut or never
        finished, its complete chunks read), empty for a whole one.
    truth : bool
        Whether its frames carry the simulator's ground truth (:mod:`app.recordings.truth`):
        an open-loop re-run is scored by it.
    rerun : dict
        Closed loop: the keyword arguments that make the source again.
    """

    path: str
    mode: str
    source: str
    fps: float
    n_frames: int
    params: dict[str, Any]
    attends: int = 0
    recovered: str = ""
    truth: bool = False
    rerun: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return Path(self.path).stem

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def describe(path: str | Path) -> TuneRecording:
    """Read a recording's header and decide how it is re-run (module docstring).

    Raises
    ------
    RecordingError
        The file is no readable recording (the message says why).
    """
    from app.recordings import open_recording

    rec = open_recording(path)
    meta = rec.metadata
    source = rec.source
    first = next(rec.frames(), None)
    from_start = first is not None and int(first.index) == 0
    attends = sum(1 for ev in rec.operator_actions if ev.action == "attend")
    common = {
        "path": str(Path(path).resolve()),
        "source": source,
        "fps": rec.fps,
        "n_frames": rec.n_frames,
        "params": rec.initial_params.to_dict(),
        "attends": attends,
        "recovered": rec.summary() if rec.recovered else "",
        "truth": first is not None and first.truth_data is not None,
    }
    if meta.get("scenario") and meta.get("seed") is not None and "duration" in meta and from_start:
        rerun = {
            "scenario": str(meta["scenario"]),
            "seed": int(meta["seed"]),
            "fps": rec.fps,
            "duration": float(meta["duration"]),
            "speed_scale": float(meta.get("speed_scale", 1.0)),
            "faults": dict(meta.get("faults") or {}),
            "rendering": str(meta.get("rendering", "real")),
        }
        return TuneRecording(mode="sim", rerun=rerun, **common)
    if source.startswith("virtual:") and from_start and not rec.recovered:
        how = {  # as otelo run --source ran it (app.headless._recorder; the console: none)
            "sweep": meta.get("sweep"),
            "faults": dict(meta.get("faults") or {}),
            "duration": meta.get("duration"),
        }
        return TuneRecording(mode="virtual", rerun={"spec": source, **how}, **common)
    return TuneRecording(mode="open", **common)


def run_closed(rec: TuneRecording, params: Params) -> dict[str, Any]:
    """The closed-loop run of ``rec`` under ``params``: the headless JSON report."""
    from app.headless import RunOptions, run_scenario, run_source

    if rec.mode == "sim":
        return run_scenario(params=params, progress=False, **rec.rerun)
    if rec.mode == "virtual":
        seconds = rec.rerun.get("duration")  # a still image's world (None: the default)
        opts = RunOptions(
            frames=rec.n_frames,
            sweep=rec.rerun.get("sweep"),
            faults=dict(rec.rerun.get("faults") or {}),
            **({} if seconds is None else {"duration": float(seconds)}),
        )
        return run_source(rec.rerun["spec"], params, opts, progress=False)
    raise ValueError(f"{rec.name}: mode {rec.mode!r} is no closed loop")


@dataclass(frozen=True)
class OpenFrame:
    """One frame of an open-loop re-run: the new result, the live run's, and the frame's
    recorded ground truth (a simulator's recording, :mod:`app.recordings.truth`; else None).
    The images are the recorded ones, so their truth scores the new result too."""

    result: FrameResult
    recorded: dict[str, Any]
    truth: Truth | None = None


def iter_open(rec: TuneRecording, params: Params) -> Iterator[OpenFrame]:
    """The recorded frames re-run under ``params`` (operator actions not re-applied)."""
    from app.recordings import iter_rerun, open_recording

    recording = open_recording(rec.path)
    for frame, res in iter_rerun(recording, params, operator=False):
        yield OpenFrame(res, frame.result, frame.truth)


def attend_frames(path: str) -> list[int]:
    """Tracker frame numbers of the recorded attend actions (for the agreement)."""
    from app.recordings import open_recording

    rec = open_recording(path)
    return [ev.frame for ev in rec.operator_actions if ev.action == "attend"]
