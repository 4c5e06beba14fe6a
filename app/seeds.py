"""One scenario over many seeds (``otelo run --seeds 1-12``): each seed's truth figures and
their mean, minimum and maximum.

Why: the closed loop is chaotic where objects cross. One seed's figures move with any
change, and even between hosts: scenario B, seed 1, preset ``identity`` gave 2 identity
switches on one CPU and 4 on another, from one commit (float rounding differs between
OpenCV's and numba's code paths by CPU). A change to the tracker is judged on the mean over
seeds; the spread says how much one seed's figure means.

The seeds run in separate processes (``--jobs``, by default as many as there are cores and
seeds); each run is the one ``otelo run --seed N`` makes, so a seed's line here is that
command's figures.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

__all__ = ["FIGURES", "MAX_SEEDS", "parse_seeds", "run_seeds", "format_seeds"]

MAX_SEEDS = 1000
"""Most seeds one command runs."""

FIGURES: dict[str, str] = {
    "ids_per_object_per_min": "ids/object/min",
    "identity_switches": "switches",
    "clear_identity_switches": "clear sw.",
    "spurious_reorientations": "spurious",
    "lock_on_dominant": "lock-on dom",
    "lock_on_nondominant": "lock-on non-dom",
    "false_ids": "false ids",
    "reorientations": "reorientations",
}
"""The figures of each seed (keys of a run's ``truth``, and ``reorientations``) with their
column titles; lock-on shares are printed as percentages."""


def parse_seeds(text: str) -> list[int]:
    """Seeds from ``N``, ``N-M`` (inclusive) or a comma list of them, in the order given,
    each once.

    Raises
    ------
    ValueError
        Naming ``--seeds`` and the allowed forms, for anything else (a negative number
        among them), a range that runs backwards, or more than :data:`MAX_SEEDS` seeds.
    """
    seeds: list[int] = []
    for part in text.split(","):
        lo, dash, hi = part.strip().partition("-")
        try:
            first = int(lo)
            last = int(hi) if dash else first
        except ValueError:
            raise ValueError(
                f"--seeds: expected N, N-M or a comma list of them (seeds >= 0); got {text!r}"
            ) from None
        if last < first:
            raise ValueError(f"--seeds: a range N-M must have M >= N; got {part.strip()!r}")
        if last - first + 1 + len(seeds) > MAX_SEEDS:
            raise ValueError(f"--seeds: at most {MAX_SEEDS} seeds; got more in {text!r}")
        seeds.extend(s for s in range(first, last + 1) if s not in seeds)
    return seeds


@dataclass(frozen=True)
class _Job:
    scenario: str
    seed: int
    settings: dict[str, Any]


def _one(job: _Job) -> dict[str, Any]:
    """One seed's run, reduced to its figures (:data:`FIGURES`)."""
    from .headless import run_scenario

    report = run_scenario(job.scenario, seed=job.seed, progress=False, **job.settings)
    truth = report["truth"]
    figures = {k: truth[k] for k in FIGURES if k in truth}
    figures["reorientations"] = report["reorientations"]
    return {"seed": job.seed, **figures, "pairs_per_s": report["pairs_per_s"]}


def run_seeds(
    scenario: str, seeds: list[int], *, jobs: int | None = None, **settings: Any
) -> dict[str, Any]:
    """Run ``scenario`` once per seed (``settings``: the keywords of
    :func:`app.headless.run_scenario` but the seed) and summarise.

    Returns
    -------
    dict
        ``runs`` (one dict per seed, in ``seeds``' order: ``seed``, the figures,
        ``pairs_per_s``), and ``mean``, ``min`` and ``max`` of each figure over the seeds
        (a figure None in some seed, such as a lock-on rate with nothing tracked, is taken
        over the others).
    """
    if not seeds:
        raise ValueError("--seeds: no seed given")
    work = [_Job(scenario, s, settings) for s in seeds]
    n = max(1, min(jobs or os.cpu_count() or 1, len(work)))
    if n == 1:
        runs = [_one(j) for j in work]
    else:
        # spawned, not forked: a fork copies the locks other threads hold (a console's, a
        # test's servers) into the child, where nothing will release them
        with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn")) as pool:
            runs = list(pool.map(_one, work))
    summary: dict[str, Any] = {"scenario": scenario, "seeds": list(seeds), "runs": runs}
    for name, reduce in (("mean", _mean), ("min", min), ("max", max)):
        summary[name] = {
            k: (reduce(vals) if (vals := [r[k] for r in runs if r.get(k) is not None]) else None)
            for k in FIGURES
        }
    return summary


def _mean(values: list[float]) -> float:
    return sum(values) / len(values)


def format_seeds(summary: dict[str, Any]) -> str:
    """A table: one row per seed, then the mean, minimum and maximum rows."""
    keys = list(FIGURES)
    head = ["seed", *FIGURES.values()]
    rows = [[str(r["seed"]), *(_cell(k, r.get(k)) for k in keys)] for r in summary["runs"]]
    for name in ("mean", "min", "max"):
        rows.append([name, *(_cell(k, summary[name][k], name == "mean") for k in keys)])
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths, strict=True))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)


def _cell(key: str, value: Any, mean: bool = False) -> str:
    if value is None:
        return "-"
    if key.startswith("lock_on"):
        return f"{100 * value:.1f}%"
    if isinstance(value, float) or mean:
        return f"{value:.2f}"
    return str(value)
