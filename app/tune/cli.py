"""``otelo tune``: tune the attention function on recordings (Optuna; local processes or Dask).

::

    otelo tune REC.mcap... --space a1,a2,a3,a4,a5 --trials 60 --holdout H.mcap... \\
        --study tune.journal --workers 2 --plots DIR --preset-name tuned

``--workers-bench 1,2`` instead runs the same small study once per worker count (each in a
fresh study file) and reports trials per minute and whether the scores agree.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from app.argtypes import folder_error, output_error, seed

from . import STUDIES_FOLDER

__all__ = ["add_parser"]


def add_parser(sub: Any) -> None:
    """``otelo tune`` on the command line's subparsers."""
    t = sub.add_parser(
        "tune", help="tune the attention function on recordings (Optuna, processes or Dask)"
    )
    t.add_argument("recordings", nargs="+", metavar="REC.mcap", help="train recordings")
    t.add_argument(
        "--space",
        default="a1,a2,a3,a4,a5",
        help="fields to tune, FIELD or FIELD=LO:HI, comma-separated (default %(default)s)",
    )
    t.add_argument("--trials", type=int, default=None, help="trials in all (default 20)")
    t.add_argument(
        "--objective",
        choices=["composite", "lock_on", "spurious", "agreement"],
        default="composite",
        help="what to maximise (app.tune.objective; default %(default)s)",
    )
    t.add_argument(
        "--holdout",
        nargs="*",
        default=[],
        metavar="REC.mcap",
        help="recordings the best set and the paper's are scored on at the end, never tuned on",
    )
    t.add_argument(
        "--study",
        default=None,
        help="study file (journal; .db: SQLite); an existing one is resumed (default: a new "
        "tune-<time>.journal in --studies)",
    )
    t.add_argument(
        "--studies",
        default=str(Path("recordings") / STUDIES_FOLDER),
        metavar="DIR",
        help="folder of the default study file, where the console keeps its studies "
        "(default %(default)s)",
    )
    t.add_argument("--workers", type=int, default=None, help="worker processes (default cores)")
    t.add_argument(
        "--scheduler",
        default=None,
        help="a running Dask scheduler, tcp://HOST:8786, or local: a Dask LocalCluster of "
        "--workers processes (default: plain local processes)",
    )
    t.add_argument("--batch", type=int, default=None, help="trials asked at once (default workers)")
    t.add_argument("--seed", type=seed, default=0, help="the study's seed (>= 0)")
    t.add_argument(
        "--grid",
        default=None,
        metavar="FIELD[,FIELD2]",
        help="sweep one or two fields on a grid instead of TPE (ranges as in --space)",
    )
    t.add_argument("--grid-points", type=int, default=5, help="values per grid field")
    t.add_argument("--plots", default=None, metavar="DIR", help="write the PNG figures here")
    t.add_argument("--preset-name", default=None, help="save the best set as this preset")
    t.add_argument("--presets", default="presets", help="presets folder (default %(default)s)")
    t.add_argument("--json", default=None, help="write the study's result here")
    t.add_argument(
        "--workers-bench",
        default=None,
        metavar="K1,K2",
        help="instead: trials per minute with each worker count (same seed, fresh studies)",
    )
    t.add_argument("--no-progress", action="store_true", help="no progress line")
    t.set_defaults(func=cmd_tune)


def _fail(msg: str) -> int:
    print(f"otelo tune: {msg}", file=sys.stderr)
    return 2


def _config(args: argparse.Namespace, batch: int) -> Any:
    from .space import SearchSpace
    from .study import StudyConfig

    space = SearchSpace.parse(args.grid if args.grid else args.space)
    grid_points = args.grid_points if args.grid else None
    trials = args.trials
    if trials is None:
        trials = len(list(_grid_cells(space, grid_points))) if grid_points else 20
    cfg = StudyConfig(
        recordings=list(args.recordings),
        space=space,
        trials=trials,
        holdout=list(args.holdout or []),
        objective=args.objective,
        seed=args.seed,
        batch=batch,
        grid_points=grid_points,
    )
    cfg.check()
    return cfg


def _grid_cells(space: Any, points: int) -> Any:
    import itertools

    return itertools.product(*space.grid(points).values())


def cmd_tune(args: argparse.Namespace) -> int:
    """Run ``otelo tune``; 0, or 2 with a one-line message for bad input."""
    from .recordings import RecordingError
    from .space import SpaceError
    from .study import StudyError

    if args.workers is not None and args.workers < 1:
        return _fail(f"--workers must be >= 1; got {args.workers}")
    unwritable = _unwritable_outputs(args)  # found now, not after every trial has run
    if unwritable:
        return _fail(unwritable)
    try:
        if args.workers_bench:
            return _bench(args)
        return _tune(args)
    except (SpaceError, StudyError, RecordingError) as exc:
        return _fail(str(exc))


def _tune(args: argparse.Namespace) -> int:
    from .executor import make_executor
    from .recordings import describe
    from .study import StudyError, check_resumable, conclude, run_study, stored_config

    workers = args.workers or os.cpu_count() or 1
    scheduler = _scheduler(args.scheduler)
    study_path = args.study or str(_new_study_path(args.studies))
    stored = stored_config(study_path)
    batch = args.batch if args.batch is not None else (stored["batch"] if stored else workers)
    cfg = _config(args, batch)
    if stored is not None:  # refused before the study's header is printed as if it would run
        check_resumable(cfg, stored, study_path)
    if not args.study:  # made once the study is known to run: a refusal leaves no folder
        _make_folder(Path(study_path).parent)
    for p in cfg.recordings + cfg.holdout:
        r = describe(p)
        role = "holdout" if p in cfg.holdout else "train"
        print(f"{role} {r.name}: {r.n_frames} frames at {r.fps:g} fps, {_mode_text(r)}")
        if r.recovered:
            print(f"warning: {r.recovered}", file=sys.stderr)
    try:
        executor = make_executor(workers, scheduler)
    except (OSError, TimeoutError) as exc:  # a Dask scheduler that does not answer
        raise StudyError("--scheduler", f"{args.scheduler}: cannot connect ({exc})") from None
    print(
        f"study {study_path}: {cfg.trials} trials of {', '.join(cfg.space.names)} "
        f"({'grid' if cfg.grid_points else 'TPE'}, seed {cfg.seed}, batch {cfg.batch}) on "
        f"{executor.workers} worker{'s' if executor.workers > 1 else ''}",
        flush=True,
    )
    bar = _Bar(cfg.trials, not args.no_progress)
    try:
        t0 = time.perf_counter()
        trials = run_study(cfg, study_path, executor, on_trial=bar)
        bar.close()
        minutes = (time.perf_counter() - t0) / 60.0
        result = conclude(cfg, trials, executor)
    finally:
        executor.close()
    print(f"{bar.count} trials run in {minutes:.1f} min ({len(trials)} finished in all)")
    _print_result(result, cfg)
    if result.best is not None and args.preset_name:
        if result.improves or result.is_paper:
            _save_preset(args, cfg, result)
        else:
            print(f"preset {args.preset_name!r} not saved: no trial scored above the paper's set")
    if args.plots:
        from .plots import write_plots

        paths = write_plots(
            trials,
            cfg.space.names,
            args.plots,
            objective=cfg.objective,
            paper=result.paper,
            grid=cfg.grid_points is not None,
        )
        print("plots: " + ", ".join(str(p) for p in paths))
    if args.json:
        Path(args.json).write_text(json.dumps(result.to_dict(), indent=2))
        print(f"result written to {args.json}")
    return 0


def _scheduler(text: str | None) -> str | None:
    """``--scheduler`` checked: None, ``local``, or a Dask address ``tcp://HOST:PORT`` (also
    ``tls://``, ``ws://``, ``wss://``, ``inproc://``); StudyError naming it otherwise (a
    new-user trial: ``bogus`` ended in Dask's traceback)."""
    from urllib.parse import urlsplit

    from .study import StudyError

    if text is None or text == "local":
        return text
    parts = urlsplit(text)
    try:
        port_ok = parts.port is not None
    except ValueError:  # not a number, or out of range
        port_ok = False
    if (
        parts.scheme not in ("tcp", "tls", "ws", "wss", "inproc")
        or not parts.hostname
        or (not port_ok and parts.scheme != "inproc")
    ):
        raise StudyError(
            "--scheduler", f"expected local or a Dask address tcp://HOST:PORT; got {text!r}"
        )
    return text


def _new_study_path(studies: str) -> Path:
    """A new study file for a tune run without ``--study``: ``tune-<time>.journal`` in
    ``studies`` (by default the recordings folder's ``studies/``, where the console keeps its
    studies, :mod:`app.tune.service`), never an earlier one
    (:func:`app.recordings.writer.unused_path`); it was left in the working folder."""
    from app.recordings.writer import unused_path

    return unused_path(Path(studies) / f"tune-{time.strftime('%Y%m%dT%H%M%S')}.journal")


def _make_folder(folder: Path) -> None:
    """``folder`` and its parents, or a StudyError naming ``--studies`` and why not."""
    from .study import StudyError

    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StudyError(
            "--studies", f"{folder}: cannot make the folder ({exc.strerror})"
        ) from None


def _unwritable_outputs(args: argparse.Namespace) -> str | None:
    """What is wrong with the outputs asked for (``--preset-name``, ``--plots``, ``--json``),
    None if they can all be written."""
    from app.session.errors import SessionError
    from app.session.presets import PresetStore

    if args.preset_name is not None:
        try:
            PresetStore(args.presets).writable(args.preset_name)
        except SessionError as exc:
            return f"--preset-name: {exc.message}"
    bad_json = output_error("--json", args.json)  # makes its folder, as otelo run's
    if bad_json:
        return bad_json
    return folder_error("--plots", args.plots)  # last: it makes its folder too


def _mode_text(rec: Any) -> str:
    """How the trials re-run ``rec`` (a :class:`app.tune.recordings.TuneRecording`)."""
    if rec.mode == "sim":  # the scenario again, as long as it was asked, whatever the file holds
        return (
            f"closed loop (the simulator again for {rec.rerun['duration']:g} s, scored by its "
            "truth)"
        )
    if rec.mode == "virtual":
        return "closed loop (the virtual head again, foreground truth)"
    if rec.truth:
        return "open loop (the recorded images, scored by their recorded truth)"
    return "open loop (the recorded images, the paper's lock-on P)"


def _save_preset(args: argparse.Namespace, cfg: Any, result: Any) -> None:
    from app.session.presets import PresetStore

    from .recordings import describe
    from .trial import candidate

    params = candidate(describe(cfg.recordings[0]), result.best.values)
    store = PresetStore(args.presets)
    replaced = args.preset_name in store.names()
    path = store.save(args.preset_name, params)
    note = ", replacing the one saved before" if replaced else ""
    print(f"best set saved as preset {args.preset_name!r} ({path}){note}")


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _print_result(result: Any, cfg: Any) -> None:
    best = result.best
    if best is None:
        print("no trial finished")
        return
    print(f"best: trial {best.number}")
    print(f"{'field':<10} {'paper':>10} {'best':>10}")
    for name in cfg.space.names:
        print(f"{name:<10} {_fmt(result.paper[name]):>10} {_fmt(best.values[name]):>10}")
    for split in ("train", "holdout"):
        p = result.paper_scores.get(split)
        b = result.best_scores.get(split)
        if p is None or b is None:
            continue
        print(f"{split} score ({cfg.objective}): paper {p['score']:.4f}, best {b['score']:.4f}")
        if split == "train" and result.is_paper:
            print("  the paper's set is the best (no trial scored above it)")
        elif split == "train" and not result.improves:
            print("  no trial scored above the paper's set: the best is a tie or worse")
        for pr, br in zip(p["recordings"], b["recordings"], strict=True):
            print(
                f"  {pr['recording']} [{pr['mode']}]: lock-on {_pct(pr['lock_on'])} -> "
                f"{_pct(br['lock_on'])}, spurious/min {_fmt(pr['spurious_per_min'])} -> "
                f"{_fmt(br['spurious_per_min'])}, reorientations/min "
                f"{_fmt(pr['reorientations_per_min'])} -> {_fmt(br['reorientations_per_min'])}"
                f", tracked {_pct(pr['tracked_share'])} -> {_pct(br['tracked_share'])}"
            )


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.1f}%"


class _Bar:
    """The progress line: trials done, the last score, the best so far."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total = total
        self.enabled = enabled and sys.stderr.isatty()
        self.count = 0
        self.best: tuple[float, int] | None = None
        self.lines = not self.enabled and enabled

    def __call__(self, rec: Any) -> None:
        self.count += 1
        if rec.score is not None and (self.best is None or rec.score > self.best[0]):
            self.best = (rec.score, rec.number)
        best = "-" if self.best is None else f"{self.best[0]:.4f} (trial {self.best[1]})"
        score = "failed" if rec.score is None else f"{rec.score:.4f}"
        text = f"trial {rec.number}: {score}, best {best}"
        if self.enabled:
            n = int(30 * min(rec.number + 1, self.total) / self.total)
            sys.stderr.write(f"\r[{'#' * n}{'-' * (30 - n)}] {text}   ")
            sys.stderr.flush()
        elif self.lines:
            print(text, flush=True)

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


def _bench(args: argparse.Namespace) -> int:
    """Trials per minute with each worker count, on fresh studies of the same seed (the
    cluster's start and each worker's first imports are not timed)."""
    from .executor import make_executor
    from .study import run_study
    from .trial import warm_up

    try:
        counts = [int(k) for k in args.workers_bench.split(",")]
    except ValueError:
        return _fail(f"--workers-bench must be worker counts like 1,2; got {args.workers_bench}")
    if any(k < 1 for k in counts):
        return _fail(f"--workers-bench: every count must be >= 1; got {counts}")
    # more tasks than workers: none waits at a batch end
    batch = args.batch if args.batch is not None else 2 * max(counts)
    scheduler = _scheduler(args.scheduler)
    cfg = _config(args, batch)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in counts:
            executor = make_executor(k, scheduler)
            try:
                executor.warm_up(warm_up)  # imports, compiled kernels: not what is measured
                t0 = time.perf_counter()
                trials = run_study(cfg, Path(tmp) / f"bench-{k}.journal", executor)
                minutes = (time.perf_counter() - t0) / 60.0
            finally:
                executor.close()
            rows.append((k, len(trials) / minutes, [t.score for t in trials]))
            print(
                f"{k} worker(s): {len(trials)} trials in {minutes:.2f} min, "
                f"{len(trials) / minutes:.2f} trials/min"
            )
    base = rows[0][1]
    for k, rate, _s in rows[1:]:
        print(f"{k} workers vs {rows[0][0]}: {rate / base:.2f}x the trials per minute")
    same = all(r[2] == rows[0][2] for r in rows)
    print(f"same trial scores with every worker count: {'yes' if same else 'NO'}")
    return 0 if same else 1
