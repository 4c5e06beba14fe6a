"""One trial's work: a recording re-run under a candidate set, scored; the trial's score.

:func:`evaluate` is what a worker process (local or Dask) runs (plain data in and out, no
clock, no shared state): the same recording and values give the same parts on any worker, in
any order.

A trial runs on one core: OpenCV's thread pool is set to one thread while it runs
(:func:`one_thread`). With its default pool (a thread per core) one worker already spread
over both cores of this machine for a 6 % gain (1.4 cores busy), and two workers fought
for them: 2 workers gave 1.10x the trials per minute of one. A worker is a core.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import cv2

from tracker import Params

from .objective import OpenScore, objective_value, parts_from_report
from .recordings import TuneRecording, attend_frames, iter_open, run_closed

__all__ = ["candidate", "evaluate", "combine", "warm_up", "one_thread"]


def candidate(rec: TuneRecording, values: dict[str, Any]) -> Params:
    """The recording's own parameter set with the tuned ``values``
    (:class:`tracker.ParamError` if the set is invalid)."""
    return Params.from_dict(rec.params).replace(**values)


@contextmanager
def one_thread() -> Iterator[None]:
    """OpenCV on one thread inside the block, its previous pool size after (module
    docstring)."""
    before = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(before)


def evaluate(rec: dict[str, Any], values: dict[str, Any], objective: str) -> dict[str, Any]:
    """Re-run one recording on one core (:func:`one_thread`); see :func:`_evaluate`."""
    with one_thread():
        return _evaluate(rec, values, objective)


def _evaluate(rec: dict[str, Any], values: dict[str, Any], objective: str) -> dict[str, Any]:
    """Re-run one recording (a :meth:`TuneRecording.to_dict`) under ``values``; its parts.

    Returns
    -------
    dict
        ``recording`` (name), ``mode``, ``score`` (the objective's value) and every part of
        :mod:`app.tune.objective`.
    """
    r = TuneRecording(**rec)
    params = candidate(r, values)
    if r.mode == "open":
        score = OpenScore(r.fps, params.test_window, attend_frames(r.path) if r.attends else [])
        for f in iter_open(r, params):
            score.update(f.result, f.recorded, f.truth)
        parts = score.parts()
    else:
        parts = parts_from_report(run_closed(r, params), r.mode)
    return {
        "recording": r.name,
        "mode": r.mode,
        "score": objective_value(parts, objective),
        **parts,
    }


def combine(per_recording: list[dict[str, Any]]) -> float:
    """A trial's score: the mean of its recordings' scores."""
    if not per_recording:
        raise ValueError("a trial needs at least one recording")
    return sum(p["score"] for p in per_recording) / len(per_recording)


def warm_up() -> None:
    """Load what a first trial would (modules, compiled kernels, textures): a 0.2 s run."""
    from app.headless import run_scenario

    with one_thread():
        run_scenario("B", duration=0.2, progress=False)
