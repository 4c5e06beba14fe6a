"""``otelo run --source SPEC``: the tracker headless on any source, with the JSON report.

Every source form of the console (:mod:`app.sources.spec`, ``sim:``, ``replay:``) runs as
fast as the machine allows (files and the virtual head in fast mode, every frame), with the
progress bar, and gives the report of :meth:`tracker.metric.RunMetrics.report`. Where an
independent truth exists it is added under ``truth``:

- ``sim:X``: the simulator's ground truth (lock-on, identity switches), and so ``replay:``
  of a recording that kept it (:mod:`app.recordings.truth`; run with the recording's initial
  parameters unless others are given);
- ``virtual:VIDEO`` (footage from a static camera): the moving objects found by background
  subtraction on the whole-world frames (:class:`app.evaluate.ForegroundTruth`), scored by
  :class:`app.evaluate.TruthScore` (``kind = "foreground"``);
- ``virtual:IMAGE`` with ``sweep``: the head sweeps over the still image by itself and every
  target is false (:class:`app.evaluate.SweepScore`, ``kind = "sweep"``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.loop.thread import ThreadRunner as Runner
from tracker import Params

from .environment import package_versions
from .evaluate import ForegroundTruth, SweepScore, SweepSource, TruthScore
from .progress import Progress

__all__ = [
    "RunOptions",
    "run_source",
    "run_scenario",
    "with_changes",
    "is_still_world",
    "own_duration",
    "VIRTUAL_FAULTS",
]

VIRTUAL_FAULTS = ("encoder_noise", "encoder_delay", "optical_offset")
"""Faults a virtual head takes (the simulator takes these and more)."""


@dataclass(frozen=True)
class RunOptions:
    """How to run a source headless.

    Attributes
    ----------
    frames : int, optional
        Stop after this many frames (a video world: only its first ``frames`` frames are used,
        for the truth too); default: the source's end.
    duration : float
        Seconds of a still-image world or a simulated scenario.
    sweep : float, optional
        Sweep speed (deg/s) of a virtual head over a still image.
    faults : dict
        ``encoder_noise`` (counts), ``encoder_delay`` (s), ``optical_offset`` (m) of a virtual
        head; any :class:`tracker.sim.SimFaults` field for ``sim:``.
    truth : bool
        Compute the foreground truth of a virtual head over a video.
    fields : dict
        Parameter fields (``otelo run --params FILE``, which may name only some) on the
        parameters given, or where none are, on the source's own set: a replayed recording's
        initial set keeps every field the file does not name, as ``otelo replay --params``
        does (a new-user trial: they had come from the built-in defaults).
    sets : dict
        Parameter changes as text (``otelo run --set``, :meth:`tracker.Params.replace_text`)
        over ``fields``, on the parameters given, or where none are, on the source's own set.
    record : str, optional
        Record the run to this MCAP path (``""``: :func:`app.recordings.default_path` of the
        source); a recording of a virtual head from its video's first frame is one that
        ``otelo tune`` re-runs in closed loop.
    """

    frames: int | None = None
    duration: float = 20.0
    sweep: float | None = None
    faults: dict[str, float] = field(default_factory=dict)
    truth: bool = True
    fields: dict[str, Any] = field(default_factory=dict)
    sets: dict[str, str] = field(default_factory=dict)
    record: str | None = None


def run_source(
    spec: str,
    params: Params | None = None,
    options: RunOptions | None = None,
    *,
    progress: bool | None = None,
) -> dict[str, Any]:
    """Run ``spec`` headless and return the JSON report (see the module docstring).

    Raises
    ------
    tracker.ParamError
        A change of ``options.sets`` that is unknown or out of range (the source is closed).
    app.sources.SourceError
        A malformed source string, a missing file, a fault the source does not take.
    ValueError
        ``sweep`` on a source that is not a virtual head over a still image.
    """
    opts = options or RunOptions()
    kind = spec.strip().partition(":")[0].lower()
    if kind == "sim":
        return _run_sim(spec, params, opts, progress)
    if opts.sweep is not None and kind != "virtual":
        raise ValueError(f"--sweep needs a virtual: source over a still image; got {spec!r}")
    source, score = _open(spec, opts)
    try:
        params = with_changes(
            params if params is not None else _default_params(source), opts.fields, opts.sets
        )
        limit = opts.frames if opts.frames is not None else "source"
        runner = Runner(source, params=params, max_frames=limit)
        if score is not None:
            runner.add_listener(lambda snap: score.update(snap.frame, snap.result))
        recorder = _recorder(spec, opts, float(source.fps), params, runner)
        bar = Progress(f"source {spec}", progress)
        t0 = time.perf_counter()
        try:
            metrics = runner.run(progress=bar)
        finally:
            if recorder is not None:
                recorder.close()
        wall = time.perf_counter() - t0
    finally:
        close = getattr(source, "close", None)
        if close is not None:
            close()
    report = metrics.report(source=spec, fps=float(source.fps), wall_s=wall)
    report["params"] = params.to_dict()
    report["faults"] = dict(opts.faults)
    report["versions"] = package_versions()
    if score is not None:
        kind_name = "sweep" if isinstance(score, SweepScore) else "foreground"
        report["truth"] = {"kind": kind_name, **score.report()}
        if opts.sweep is not None:
            report["sweep_deg_per_s"] = opts.sweep
    if recorder is not None:
        report["recording"] = str(recorder.path)
    return report


def _recorder(spec: str, opts: RunOptions, fps: float, params: Params, runner: Runner) -> Any:
    """A :class:`app.recordings.Recorder` of ``spec`` attached to ``runner``, or None
    (``opts.record`` None); :class:`app.recordings.RecordingPathError` before the run
    starts. The header keeps how the source was run (``sweep``, ``faults``, ``duration``),
    so that ``otelo tune`` runs it again alike (:func:`app.tune.recordings.describe`)."""
    if opts.record is None:
        return None
    from .recordings import Recorder, default_path, unused_path

    path = Path(opts.record) if opts.record else unused_path(default_path(spec))
    how = {"sweep": opts.sweep, "faults": dict(opts.faults), "duration": opts.duration}
    return Recorder(
        path, source=spec, scenario=None, seed=None, fps=fps, params=params, extra=how
    ).attach(runner)


def run_scenario(
    scenario: str,
    *,
    fps: float = 25.0,
    duration: float = 120.0,
    seed: int = 1,
    speed_scale: float = 1.0,
    params: Any = None,
    progress: bool | None = None,
    faults: dict[str, float] | None = None,
    record: str | Path | None = None,
    rendering: str = "real",
) -> dict[str, Any]:
    """Run one simulated scenario headless, as fast as possible; return the JSON report.

    ``rendering``: ``"real"`` (default: photographs, area sampling, lens blur) or
    ``"classic"`` (procedural textures, one bilinear lookup, no blur: the simulator before
    real imagery, which forgives a stabilisation's sub-pixel error).
    """
    from tracker.sim import RENDERINGS, SimFaults, Simulator

    if rendering not in RENDERINGS:
        raise ValueError(f"rendering must be one of {sorted(RENDERINGS)}; got {rendering!r}")
    look = RENDERINGS[rendering]
    sim = Simulator(
        scenario=scenario,
        fps=fps,
        seed=seed,
        duration=duration,
        speed_scale=speed_scale,
        faults=SimFaults(**{"lens_blur": look["lens_blur"], **(faults or {})}),
        supersample=look["supersample"],
        textures=look["textures"],
    )
    runner = Runner(sim, params=params if params is not None else Params())
    recorder = None
    if record is not None:  # "" = the default path
        from .recordings import Recorder, default_path, unused_path

        recorder = Recorder(
            Path(record) if record else unused_path(default_path(f"sim:{scenario}")),
            source=f"sim:{scenario}",
            scenario=scenario,
            seed=seed,
            fps=fps,
            params=runner.tracker.params,
            extra={
                "duration": duration,
                "speed_scale": speed_scale,
                "faults": dict(faults or {}),
                "rendering": rendering,
            },
        ).attach(runner)
    bar = Progress(f"scenario {scenario}", progress)
    t0 = time.perf_counter()
    try:
        metrics = runner.run(progress=bar)
    finally:
        if recorder is not None:
            recorder.close()
    wall = time.perf_counter() - t0
    report = metrics.report(source=f"sim:{scenario}", fps=fps, wall_s=wall)
    report["seed"] = seed
    report["speed_scale"] = speed_scale
    report["params"] = runner.tracker.params.to_dict()
    report["faults"] = dict(faults or {})
    report["rendering"] = rendering
    report["versions"] = package_versions()
    if recorder is not None:
        report["recording"] = str(recorder.path)
    return report


def with_changes(params: Params, fields: dict[str, Any], sets: dict[str, str]) -> Params:
    """``params`` with a parameter file's ``fields`` and then the ``--set`` changes ``sets``
    (text) in place (:meth:`tracker.Params.updated`); ParamError if one is unknown or out of
    range, or a rule between fields breaks on the result."""
    return params.updated(fields, sets) if fields or sets else params


def _run_sim(spec: str, params: Params | None, opts: RunOptions, progress: bool | None) -> dict:
    from tracker.sim import SCENARIOS

    name = spec.partition(":")[2].strip().upper()
    if name not in SCENARIOS:
        raise ValueError(f"source {spec!r}: scenario must be one of {sorted(SCENARIOS)}")
    if opts.sweep is not None:
        raise ValueError("--sweep needs a virtual: source over a still image")
    if opts.fields or opts.sets:
        params = with_changes(params if params is not None else Params(), opts.fields, opts.sets)
    return run_scenario(
        name,
        duration=opts.duration,
        params=params,
        progress=progress,
        faults=opts.faults,
        record=opts.record,
    )


def _default_params(source: Any) -> Params:
    """A recording's own initial parameters for a ``replay:`` (its figures are then those of
    the recorded run, as ``otelo replay`` gives them, changes apart); else the preset of the
    source's frame rate."""
    recording = getattr(source, "recording", None)
    if recording is not None:
        return recording.initial_params
    return Params.preset(Params.rate_preset(source.fps))


def _open(spec: str, opts: RunOptions) -> tuple[Any, Any]:
    """The source, fast mode, and the score that goes with it (or None)."""
    from .recordings import ReplaySource, open_recording
    from .sources import SourceError, open_source

    kind = spec.strip().partition(":")[0].lower()
    if kind == "replay":
        if opts.faults:
            raise SourceError("replay: takes no faults (the recorded frames are replayed)")
        return ReplaySource(open_recording(spec.partition(":")[2].strip())), None
    if kind != "virtual":
        if opts.faults:
            raise SourceError(f"{kind}: takes no faults (only virtual: and sim: do)")
        return open_source(spec, realtime=False), None
    unknown = sorted(set(opts.faults) - set(VIRTUAL_FAULTS))
    if unknown:
        raise SourceError(f"virtual: fault {unknown[0]!r} unknown; one of {list(VIRTUAL_FAULTS)}")
    source = open_source(spec, realtime=False, **_duration(spec, opts), **opts.faults)
    still = source.n_frames is None or source.world_is_image
    if opts.sweep is not None:
        if not still:
            source.close()
            raise ValueError("--sweep needs a still image as the world, not a video")
        return SweepSource(source, opts.sweep), SweepScore()
    if still or not opts.truth:
        return source, None
    truth = ForegroundTruth.from_frames(source.world_frames(opts.frames))
    source.reset()
    return source, TruthScore(truth, source)


def is_still_world(spec: str) -> bool:
    """Whether ``spec`` is a virtual head over a still image (``virtual:IMAGE``, told by the
    file's extension as :class:`app.sources.virtual.VirtualHeadSource` tells it), whose world
    lasts ``duration`` seconds; a malformed string is not (its error comes on opening)."""
    from .sources import SourceError
    from .sources.readers import IMAGE_EXTENSIONS
    from .sources.spec import parse_source

    try:
        parsed = parse_source(spec)
    except SourceError:
        return False
    return (
        parsed is not None
        and parsed.kind == "virtual"
        and Path(parsed.args[0]).suffix.lower() in IMAGE_EXTENSIONS
    )


def own_duration(spec: str) -> bool:
    """Whether a source string gives its own ``duration=`` option (after its ``?``)."""
    return "duration=" in spec.partition("?")[2]


def _duration(spec: str, opts: RunOptions) -> dict[str, float]:
    """``duration`` for an image world unless the string gives one (:func:`own_duration`)."""
    return {} if own_duration(spec) else {"duration": opts.duration}
