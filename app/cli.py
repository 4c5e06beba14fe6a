"""Command line: ``otelo [console]``, ``otelo run``, ``otelo bench``, ``otelo report``,
``otelo replay``, ``otelo tune``."""

from __future__ import annotations

import argparse
import inspect
import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["main", "run_scenario"]

from tracker.metric import counted, percent, truth_lines
from tracker.params import PRESETS

from .argtypes import at_least_one, output_error, port, positive, seed
from .headless import own_duration, run_scenario
from .params_cli import names_hint


def _cmd_run(args: argparse.Namespace) -> int:
    from tracker import Params, format_table

    if args.source is not None and not args.source.strip().lower().startswith("sim:"):
        given = _scenario_only(args)
        if given:  # a video had run whole under --duration 3, into vtest's kept-back frames
            print(
                f"otelo run: {given} is for a simulated scenario (--scenario or --source sim:X), "
                f"not --source {args.source}{_SOURCE_HINT.get(given, '')}",
                file=sys.stderr,
            )
            return 2
        if args.duration is not None and own_duration(args.source):
            print(
                "otelo run: --duration and the source's own duration= both set the still "
                "image's world length; give one",
                file=sys.stderr,
            )
            return 2
        return _cmd_run_source(args)
    for name, value in SCENARIO_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    if args.source is not None:
        args.scenario = args.source.partition(":")[2].strip().upper()
        if args.scenario not in ("A", "B", "C", "D", "E"):
            print(f"otelo run: --source {args.source}: scenario must be A..E", file=sys.stderr)
            return 2
    if args.sweep is not None:
        print("otelo run: --sweep needs --source virtual:IMAGE", file=sys.stderr)
        return 2
    if args.frames is not None:  # a scenario runs for --duration; it had been ignored
        print(
            "otelo run: --frames stops a --source run; a scenario runs for --duration seconds",
            file=sys.stderr,
        )
        return 2
    preset = args.preset if args.preset != "auto" else Params.rate_preset(args.fps)
    params = _run_params(args, Params.preset(preset))
    if params is _BAD:
        return 2
    try:
        faults = _faults(args.fault)
    except ValueError as exc:
        print(f"otelo run: --fault: {exc}", file=sys.stderr)
        return 2
    if args.seeds is not None:
        return _cmd_run_seeds(args, params, preset, faults)
    from .recordings import RecordingPathError

    try:
        report = run_scenario(
            args.scenario,
            seed=args.seed,
            record=args.record,
            **_scenario_settings(args, params, faults),
        )
    except RecordingPathError as exc:  # raised before the run starts
        print(f"otelo run: --record {exc}", file=sys.stderr)
        return 2
    print(
        f"scenario {args.scenario}: {report['frames']} frames, {report['duration_s']:.1f} s "
        f"simulated at {args.fps:g} fps (speed scale {args.speed_scale:g}, seed {args.seed}, "
        f"parameters {_described(args, preset)}): {report['pairs_per_s']:.0f} "
        f"pairs/s, {counted(report['reorientations'], 'reorientation')}"
    )
    print(format_table(report))
    if "truth" in report:
        print("\n".join(truth_lines(report["truth"])))
    print("ms per frame: " + ", ".join(f"{k} {v:.3f}" for k, v in report["stage_ms"].items()))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))
        print(f"report written to {args.json}")
    if "recording" in report:
        print(f"recorded to {report['recording']}")
    return 0


SCENARIO_OPTIONS = ("fps", "duration", "seed", "speed_scale", "rendering")
"""``otelo run``'s options that set a simulated scenario. Given with another ``--source``
they are refused (:func:`_scenario_only`); ``--duration`` is also a still image's world
length (``virtual:IMAGE``, :data:`STILL_SECONDS`)."""

SCENARIO_DEFAULTS: dict[str, Any] = {
    name: inspect.signature(run_scenario).parameters[name].default for name in SCENARIO_OPTIONS
}
"""Their defaults: :func:`app.headless.run_scenario`'s own (one home)."""

STILL_SECONDS = SCENARIO_DEFAULTS["duration"]
"""Seconds of a still-image world (``otelo run --source virtual:IMAGE``) unless
``--duration`` says: a scenario's default length."""

_SOURCE_HINT = {
    "--duration": " (a still image's world takes it, virtual:IMAGE; a video runs its own "
    "frames: --frames N stops it)",
    "--fps": " (a source runs at its own frame rate)",
}


def _scenario_only(args: argparse.Namespace) -> str | None:
    """The first option given that sets a simulated scenario only, as written on the command
    line, with a ``--source`` that is no scenario; None if there is none. ``--duration`` is
    allowed with a still image (:func:`app.headless.is_still_world`)."""
    from .headless import is_still_world

    if args.seeds is not None:
        return "--seeds"
    for name in SCENARIO_OPTIONS:
        if getattr(args, name) is None:
            continue
        if name == "duration" and is_still_world(args.source):
            continue
        return "--" + name.replace("_", "-")
    return None


def _scenario_settings(args: argparse.Namespace, params: Any, faults: Any) -> dict[str, Any]:
    """The keywords of :func:`app.headless.run_scenario` that ``otelo run`` gives every run of
    a scenario (all but the seed and the recording)."""
    return {
        "fps": args.fps,
        "duration": args.duration,
        "speed_scale": args.speed_scale,
        "params": params,
        "faults": faults,
        "rendering": args.rendering,
    }


def _cmd_run_seeds(args: argparse.Namespace, params: Any, preset: str, faults: Any) -> int:
    """``otelo run --seeds``: the scenario once per seed, and the figures' mean
    (:mod:`app.seeds`)."""
    from .seeds import format_seeds, parse_seeds, run_seeds

    try:
        seeds = parse_seeds(args.seeds)
        if args.record is not None:
            raise ValueError("--record records one run; it cannot go with --seeds")
        if args.jobs is not None and args.jobs < 1:
            raise ValueError(f"--jobs must be >= 1; got {args.jobs}")
    except ValueError as exc:
        print(f"otelo run: {exc}", file=sys.stderr)
        return 2
    summary = run_seeds(
        args.scenario, seeds, jobs=args.jobs, **_scenario_settings(args, params, faults)
    )
    print(
        f"scenario {args.scenario}, {len(seeds)} seeds, {args.duration:g} s simulated at "
        f"{args.fps:g} fps each (speed scale {args.speed_scale:g}, parameters "
        f"{_described(args, preset)}):"
    )
    print(format_seeds(summary))
    if args.json:
        summary["params"] = params.to_dict()  # every seed's, for the record
        Path(args.json).write_text(json.dumps(summary, indent=2))
        print(f"summary written to {args.json}")
    return 0


_BAD: Any = object()
"""What :func:`_run_params` and :func:`_params_fields` return for parameters they could not
use (the error is printed)."""


def _described(args: argparse.Namespace, preset: str, base: str | None = None) -> str:
    """The parameters of a run in words: the file, else ``base`` or the preset, and the
    ``--set`` changes."""
    text = args.params or base or f"preset {preset}"
    return text + (f" with {', '.join(args.set)}" if args.set else "")


def _processed(report: dict[str, Any]) -> str:
    """How many of a run's frames were processed, and why not the rest, if any."""
    done = report["processed_frames"]
    if done >= report["frames"]:
        return f"{done} processed"
    return (
        f"{done} processed; the rest arrived during a ballistic motion or as the reference "
        "after one"
    )


def _source_params(args: argparse.Namespace, fps: float) -> str:
    """The parameters of a ``--source`` run in words (:func:`_described`): the file, the
    preset given, or the source's own set (a recording's, else its frame rate's preset)."""
    from tracker import Params

    if args.params or args.preset != "auto":
        return _described(args, args.preset)
    if args.source.strip().lower().startswith("replay:"):
        return _described(args, "", base="the recording's own set")
    return _described(args, Params.rate_preset(fps))


def _run_params(args: argparse.Namespace, base: Any) -> Any:
    """``base`` (the run's preset) with the fields of ``--params FILE`` and then the ``--set``
    changes in place (a file may name only some fields: the others keep the preset's values,
    as a replay's keep the recording's), :data:`_BAD` on error (printed)."""
    from tracker import ParamError

    from .headless import with_changes

    fields = _params_fields(args)
    if fields is _BAD:
        return _BAD
    try:
        sets = set_changes(args.set or [])
    except ValueError as exc:
        print(f"otelo run: --set: {exc}", file=sys.stderr)
        return _BAD
    try:
        return with_changes(base, fields or {}, sets)
    except ParamError as exc:
        print(_param_error(exc, args, sets), file=sys.stderr)
        return _BAD


def _param_error(exc: Any, args: argparse.Namespace, sets: dict[str, str]) -> str:
    """The refusal of the run's parameters, naming where the field came from: the ``--set``
    changes go on last, so theirs unless the field is only the ``--params`` file's."""
    origin = "--set" if exc.field in sets or not args.params else f"--params {args.params}:"
    return f"otelo run: {origin} {names_hint(str(exc))}"


def set_changes(items: list[str]) -> dict[str, str]:
    """The ``--set NAME=VALUE`` items as ``{name: text}``; ValueError names a malformed one."""
    changes: dict[str, str] = {}
    for item in items:
        name, eq, value = item.partition("=")
        if not eq or not name.strip():
            raise ValueError(f"expected NAME=VALUE; got {item!r}")
        changes[name.strip()] = value
    return changes


def _params_fields(args: argparse.Namespace) -> Any:
    """The fields of ``--params FILE`` (each in its range; the file may name only some), None
    without one, :data:`_BAD` on error (printed, naming the file)."""
    from tracker import ParamError, Params

    if not args.params:
        return None
    try:
        fields = Params.json_fields(Path(args.params).read_text())
        Params.check_fields(fields)  # now, naming the file, not after the source opened
    except (OSError, ParamError) as exc:
        print(f"otelo run: --params {args.params}: {names_hint(str(exc))}", file=sys.stderr)
        return _BAD
    return fields


def _cmd_run_source(args: argparse.Namespace) -> int:
    """``otelo run --source SPEC`` for every source but ``sim:`` (:mod:`app.headless`)."""
    from tracker import ParamError, Params, format_table

    from .headless import VIRTUAL_FAULTS, RunOptions, run_source
    from .sources import SourceError

    fields = _params_fields(args)
    if fields is _BAD:
        return 2
    params = Params.preset(args.preset) if args.preset != "auto" else None
    try:
        faults = _faults(args.fault, allowed=VIRTUAL_FAULTS)
    except ValueError as exc:
        print(f"otelo run: --fault: {exc}", file=sys.stderr)
        return 2
    try:
        sets = set_changes(args.set or [])
    except ValueError as exc:
        print(f"otelo run: --set: {exc}", file=sys.stderr)
        return 2
    if args.frames is not None and args.frames < 1:  # said with the source, as its other errors
        print(f"otelo run: --frames must be >= 1; got {args.frames}", file=sys.stderr)
        return 2
    # the --set changes go on the source's own set (a recording's, the rate's preset) where
    # neither --params nor --preset gives one: on Params() they had replaced it whole
    options = RunOptions(
        frames=args.frames,
        duration=args.duration if args.duration is not None else STILL_SECONDS,
        sweep=args.sweep,
        faults=faults,
        fields=fields or {},
        sets=sets,
        record=args.record,
    )
    from .recordings import RecordingPathError

    try:
        report = run_source(args.source, params, options)
    except ParamError as exc:
        print(_param_error(exc, args, sets), file=sys.stderr)
        return 2
    except RecordingPathError as exc:  # raised before the run starts
        print(f"otelo run: --record {exc}", file=sys.stderr)
        return 2
    except (SourceError, ValueError, OSError) as exc:
        print(f"otelo run: --source: {exc}", file=sys.stderr)  # the error names what it is
        return 2
    print(
        f"source {args.source}: {report['frames']} frames at {report['fps']:g} fps "
        f"({_processed(report)}), parameters {_source_params(args, report['fps'])}: "
        f"{report['pairs_per_s']:.0f} pairs/s, "
        f"{counted(report['reorientations'], 'reorientation')}"
    )
    print(format_table(report))
    truth = report.get("truth")
    if truth is not None:  # a replayed simulator recording's truth has no kind
        lines = ["truth: " + _truth_line(truth)] if "kind" in truth else truth_lines(truth)
        print("\n".join(lines))
    print("ms per frame: " + ", ".join(f"{k} {v:.3f}" for k, v in report["stage_ms"].items()))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))
        print(f"report written to {args.json}")
    if "recording" in report:
        print(f"recorded to {report['recording']}")
    return 0


def _truth_line(truth: dict[str, Any]) -> str:
    """One line of a virtual head's truth figures (shares as percentages)."""
    if truth["kind"] == "sweep":
        return (
            f"{percent(truth['false_target_frames'])} of {truth['processed_frames']} processed "
            "frames have a target (every one false: nothing moves)"
        )
    rate = truth["reorientations_per_min"]
    return (
        f"tracked {truth['tracked_frames']} frames, centroid on a moving object "
        f"{percent(truth['centroid_on_object'])}, fixation on one "
        f"{percent(truth['fixation_on_object'])}, "
        f"{'-' if rate is None else f'{rate:.1f}'} reorientations/min, frames with a false "
        f"target {percent(truth['false_target_frames'])}, tracked in "
        f"{percent(truth['tracked_share_in_view'])} of the frames with objects in view"
    )


def _faults(items: list[str] | None, allowed: tuple[str, ...] | None = None) -> dict[str, float]:
    """``name=value`` pairs for :class:`tracker.sim.SimFaults`, validated by it."""
    import dataclasses

    from tracker.sim import SimFaults

    names = set(allowed) if allowed is not None else {f.name for f in dataclasses.fields(SimFaults)}
    out: dict[str, float] = {}
    for item in items or []:
        name, _, value = item.partition("=")
        if name not in names:
            raise ValueError(f"unknown fault {name!r}; one of {sorted(names)}")
        try:
            out[name] = float(value)
        except ValueError:
            raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if allowed is None:
        SimFaults(**out)
    return out


def _cmd_bench(args: argparse.Namespace) -> int:
    if args.console:
        return _cmd_bench_console(args)
    if args.recording:
        from .bench import run_recording_bench

        res = run_recording_bench(seconds=args.seconds)
        lv = res["live_25fps"]
        print(
            f"live 25 fps: {lv['without']['fps']:.1f} fps, {lv['without']['cpu_ms_per_frame']:.2f}"
            f" ms CPU/frame without recording; {lv['with']['fps']:.1f} fps, "
            f"{lv['with']['cpu_ms_per_frame']:.2f} ms with ({100 * lv['frame_period_share']:.1f}"
            " % of the 40 ms frame period)"
        )
        fs = res["full_speed"]
        print(f"full speed: {fs['without']:.0f} pairs/s without, {fs['with']:.0f} with recording")
        print(
            f"re-running the recording: {res['rerun']['pairs_per_s']:.0f} pairs/s "
            f"({res['rerun']['frames']} frames)"
        )
        if args.json:
            Path(args.json).write_text(json.dumps(res, indent=2))
        return 0
    from .bench import run_bench

    result = run_bench(frames_small=args.frames, frames_large=args.frames_large)
    for c in result["cases"]:
        print(
            f"{c['width']}x{c['height']}: {c['pairs_per_s']:.0f} pairs/s "
            f"(median {c['median_ms']:.3f} ms/pair), bare OpenCV {c['bare_opencv_per_s']:.0f}"
            f"/s, time ratio {c['time_ratio']:.1f}"
        )
        print("  ms per stage: " + ", ".join(f"{k} {v:.3f}" for k, v in c["stage_ms"].items()))
        print(
            f"  preset paper's motion detection: {c['paper_pairs_per_s']:.0f} pairs/s; "
            "CPU ms per pair of each step beyond the paper: "
            + ", ".join(f"{k} {v:.3f}" for k, v in c["extra_ms"].items())
        )
        print(
            f"  census matcher: {c['census_pairs_per_s']:.0f} pairs/s, registration "
            f"{c['census_registration_ms']:.3f} ms (pyramid {c['stage_ms']['registration']:.3f})"
        )
        print(
            f"  semi-global matcher: {c['semiglobal_pairs_per_s']:.0f} pairs/s, registration "
            f"{c['semiglobal_registration_ms']:.3f} ms; its steps, CPU ms per pair: "
            + ", ".join(f"{k} {v:.3f}" for k, v in c["semiglobal_steps_ms"].items())
        )
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
        print(f"written to {args.json}")
    return 0


def _cmd_bench_console(args: argparse.Namespace) -> int:
    from .bench_console import run_console_bench

    result = run_console_bench(clients=args.clients, seconds=args.seconds)
    where = {
        "same": "at the engine's priority",
        "nice": "at nice 10 (as if on other devices)",
    }
    for m in result["modes"]:
        print(
            f"{m['mode']}: {m['pairs_per_s_alone']:.1f} pairs/s alone, "
            f"{m['pairs_per_s_with_clients']:.1f} with {m['clients']} browsers "
            f"{where[m['browsers']]} (ratio {m['ratio']:.2f})"
        )
        if m["engine_cores_alone"] and m["engine_cores_with_clients"]:
            print(
                f"  engine process: {m['engine_cores_alone']:.2f} cores alone, "
                f"{m['engine_cores_with_clients']:.2f} with the browsers; "
                f"{m['pairs_per_cpu_s_alone']:.0f} vs {m['pairs_per_cpu_s_with_clients']:.0f} "
                "pairs per CPU-second"
            )
    for lat in result["latency"]:
        print(
            f"frame-to-screen latency at 25 fps, 3D view {lat['scene']}: p50 "
            f"{lat['p50_ms']:.0f} ms, p95 {lat['p95_ms']:.0f} ms, max {lat['max_ms']:.0f} ms "
            f"({lat['samples']} frames shown)"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
        print(f"written to {args.json}")
    return 0


def _cmd_console(args: argparse.Namespace) -> int:
    from .server import serve

    head = None
    if args.head:
        from .heads import ConfigError, open_head

        if not args.source or args.source.startswith(("sim:", "replay:")):
            print(
                "otelo: --head needs a camera or video --source (e.g. cameras:0,1)", file=sys.stderr
            )
            return 2
        try:
            head = open_head(args.head)
        except (ConfigError, OSError) as exc:
            print(f"otelo: --head {args.head}: {exc}", file=sys.stderr)
            return 2

    return serve(
        scenario=args.scenario,
        host=args.host,
        port=args.port,
        api_port=args.api_port,
        fps=args.fps,
        token=args.token,
        source=args.source,
        head=head,
        recordings_dir=args.recordings,
        presets_dir=args.presets,
        preset=args.preset,
    )


def build_parser() -> argparse.ArgumentParser:
    """The ``otelo`` command line: console (default), run, bench, sources, report, replay,
    eval-stereo, tune, params."""
    ap = argparse.ArgumentParser(
        prog="otelo",
        description="Otelo, the lab console of attention-driven multi-target tracking on a "
        "binocular head. With no command: the live console on the simulated head (otelo "
        "console). Each command's --help says more.",
    )
    sub = ap.add_subparsers(dest="cmd")
    _add_console(sub)
    _add_run(sub)
    _add_bench(sub)
    sub.add_parser("sources", help="list the cameras that open and the source forms")
    from .recordings.report_cli import add_parsers
    from .stereo_eval import add_parser as add_eval_stereo

    add_parsers(sub)  # report, replay
    add_eval_stereo(sub)
    from .tune.cli import add_parser as add_tune

    add_tune(sub)
    from .params_cli import add_parser as add_params

    add_params(sub)
    return ap


def _scenario_arg(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument(
        "--scenario",
        choices=["A", "B", "C", "D", "E"],
        default=default,
        help="simulated experiment of the paper (default %(default)s)",
    )


def _add_console(sub: Any) -> None:
    """``otelo console``: the live console in the browser."""
    c = sub.add_parser("console", help="live console in the browser (default command)")
    _scenario_arg(c, "B")
    c.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to serve on (default loopback; others need --token)",
    )
    c.add_argument(
        "--port",
        type=port,
        default=8080,
        help="console (viser) port (default %(default)s; taken: viser takes the next free one)",
    )
    c.add_argument(
        "--api-port",
        type=port,
        default=None,
        help="HTTP API port (default: the console's --port plus 1, 8081; 0: a free one)",
    )
    c.add_argument(
        "--fps", type=positive, default=25.0, help="simulated frame rate (default %(default)s)"
    )
    c.add_argument(
        "--head",
        default=None,
        metavar="CONFIG.json",
        help="drive a real head (heads/*-example.json) from a camera --source",
    )
    c.add_argument(
        "--source",
        default=None,
        help="sim:A..E (default sim:<scenario>), replay:REC.mcap, cameras:A,B, sbs:DEV, "
        "video:L,R, sbs-video:FILE, frames:DIR, virtual:VIDEO (otelo sources lists cameras)",
    )
    c.add_argument(
        "--token",
        default=None,
        help="API token (or OTELO_TOKEN); required with a non-loopback --host",
    )
    c.add_argument(
        "--recordings",
        default="recordings",
        metavar="DIR",
        help="folder of the session's recordings (default: recordings/ here)",
    )
    c.add_argument(
        "--preset",
        choices=["auto", *PRESETS],
        default="auto",
        help="parameters to start with; auto: identity on the simulator from 5 fps, else "
        "paper below 5 fps and 25fps from 5 fps (app.server.console_preset)",
    )
    c.add_argument(
        "--presets",
        default="presets",
        metavar="DIR",
        help="folder of the saved parameter presets (default: presets/ here)",
    )


def _add_run(sub: Any) -> None:
    """``otelo run``: a scenario or any source headless, with the report."""
    r = sub.add_parser("run", help="run a scenario or any source headless and report")
    _scenario_arg(r, "B")
    r.add_argument(
        "--source",
        default=None,
        help="any source of the console instead of --scenario: sim:A..E, replay:REC.mcap, "
        "video:L,R, sbs-video:F, frames:DIR, virtual:VIDEO_OR_IMAGE (a virtual head over a "
        "static camera's video is scored against a background-subtraction truth)",
    )
    r.add_argument(
        "--sweep",
        type=positive,
        default=None,
        metavar="DEG_PER_S",
        help="with --source virtual:IMAGE: the head sweeps over the still image by itself "
        "(a circle at this speed); every target found is false",
    )
    r.add_argument(
        "--frames",
        type=int,
        default=None,
        help="with --source (not a scenario): stop after this many frames (a video world "
        "uses only these)",
    )
    r.add_argument(
        "--fps",
        type=positive,
        default=None,
        help=f"a scenario's frame rate (default {SCENARIO_DEFAULTS['fps']:g}; 0.8 = the paper's)",
    )
    r.add_argument(
        "--duration",
        type=positive,
        default=None,
        help="seconds simulated, or of a still-image world, virtual:IMAGE (default "
        f"{STILL_SECONDS:g}; a video runs its own frames: --frames N stops it)",
    )
    r.add_argument(
        "--seed",
        type=seed,
        default=None,
        help=f"the simulator's random seed (default {SCENARIO_DEFAULTS['seed']})",
    )
    r.add_argument(
        "--seeds",
        default=None,
        metavar="N-M",
        help="instead of --seed: run the scenario once per seed (N, N-M or a comma list) and "
        "print each seed's truth figures and their mean, min and max (app.seeds)",
    )
    r.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="with --seeds: processes running seeds at once (default: the cores)",
    )
    r.add_argument(
        "--speed-scale",
        type=positive,
        default=None,
        help="a scenario's world speed factor (see tracker.sim; default "
        f"{SCENARIO_DEFAULTS['speed_scale']:g} = realistic)",
    )
    r.add_argument("--params", help="JSON file of tracker parameters (overrides --preset)")
    r.add_argument(
        "--preset",
        choices=["auto", *PRESETS],
        default="auto",
        help="parameter preset; auto: paper below 5 fps, 25fps from 5 fps (tracker.params; "
        "a replay: source, the recording's own set)",
    )
    r.add_argument(
        "--set",
        action="append",
        metavar="NAME=VALUE",
        help="a parameter changed from the preset or --params file (with --source and "
        "neither: from the source's own set, a recording's or its rate's preset), repeatable (e.g. "
        "--set a3=0.5 --set held_pursuit=false); out of range is refused, naming the field",
    )
    r.add_argument(
        "--fault",
        action="append",
        metavar="NAME=VALUE",
        help="simulator fault, repeatable: encoder_noise (counts), encoder_delay (s), "
        "optical_offset (m), lighting_amplitude (fraction), sensor_noise (grey), "
        "lens_blur (px; else the --rendering's own)",
    )
    r.add_argument(
        "--rendering",
        choices=["real", "classic"],
        default=None,
        help="simulator images: real (photographs, area sampling, lens blur; default) or "
        "classic (procedural textures, one bilinear lookup, no blur)",
    )
    r.add_argument("--json", help="write the JSON report here")
    r.add_argument(
        "--record",
        nargs="?",
        const="",
        default=None,
        metavar="PATH",
        help="record the run to MCAP (default recordings/<UTC time>-<source>.mcap, the source "
        "sim_<S> for a scenario)",
    )


def _add_bench(sub: Any) -> None:
    """``otelo bench``: the tracker's, the console's or recording's speed."""
    b = sub.add_parser("bench", help="tracker speed at 160x120 and 640x480 (paper's Table 1)")
    b.add_argument(
        "--frames", type=at_least_one, default=600, help="pairs at 160x120 (default %(default)s)"
    )
    b.add_argument(
        "--frames-large",
        type=at_least_one,
        default=150,
        help="pairs at 640x480 (default %(default)s)",
    )
    b.add_argument("--json", help="write the JSON result here")
    b.add_argument(
        "--console",
        action="store_true",
        help="instead: engine rate with browsers on the console, and latency",
    )
    b.add_argument(
        "--clients",
        type=at_least_one,
        default=3,
        help="browsers for --console (default %(default)s)",
    )
    b.add_argument(
        "--recording",
        action="store_true",
        help="instead: the cost of recording at 25 fps and the speed of re-running one",
    )
    b.add_argument(
        "--seconds",
        type=positive,
        default=8.0,
        help="seconds per measurement (default %(default)s)",
    )


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in {
        "console",
        "run",
        "bench",
        "report",
        "replay",
        "sources",
        "eval-stereo",
        "tune",
        "params",
        "-h",
        "--help",
    }:
        argv = ["console", *argv]  # the console is the default command
    args = build_parser().parse_args(argv)
    json_out = getattr(args, "json", None)
    record = getattr(args, "record", None)
    if isinstance(json_out, str) and record and Path(json_out).resolve() == Path(record).resolve():
        print(f"otelo {args.cmd}: --json {json_out}: is the --record path", file=sys.stderr)
        return 2
    # tune checks its outputs itself, in its own order (a refused --preset-name first)
    checked = isinstance(json_out, str) and args.cmd != "tune"
    bad = output_error("--json", json_out) if checked else None
    if bad:
        print(f"otelo {args.cmd}: {bad}", file=sys.stderr)
        return 2
    if args.cmd == "run":
        return _cmd_run(args)
    if args.cmd == "bench":
        return _cmd_bench(args)
    if args.cmd in ("report", "replay", "eval-stereo", "tune", "params"):
        return args.func(args)
    if args.cmd == "sources":
        from .sources import sources_main

        return int(sources_main([]) or 0)
    return _cmd_console(args)


if __name__ == "__main__":
    raise SystemExit(main())
