"""A study: Optuna's ask/tell over a search space, trials re-run on an executor, kept in a file.

::

    cfg = StudyConfig(recordings=[...], space=SearchSpace.parse("a1,a2"), trials=20)
    result = run_study(cfg, "study.journal", SerialExecutor())

**Storage.** The study lives in one file: an Optuna journal (``JournalStorage`` over a
``JournalFileBackend``, append-only: a process killed by SIGKILL loses at most the trials it
was running) or, for a name ending ``.db``/``.sqlite``, SQLite. Running the same command again
resumes it: trials that were running when the process died are re-run with the values they
had been given and told, then the study goes on until ``trials`` trials have finished. The
configuration (recordings, space, objective, seed, batch) is stored with the study; resuming
with another one is refused, naming the field.

**Determinism.** No trial reads the wall clock; a trial's score is a pure function of its
recordings and values (:mod:`app.tune.trial`). The suggestions are made deterministic:

- each suggestion is made by a sampler seeded from ``(seed, trial number)`` alone (a new
  ``TPESampler`` per ask; a grid sweep enqueues its cells in order), so it depends on the
  study's history, never on a sampler's state in memory (a resumed study suggests what an
  uninterrupted one would);
- trials are asked in batches of ``batch`` (stored with the study), the whole batch is
  evaluated (serially or on Dask, in any order), and told in trial-number order; TPE's
  ``constant_liar`` accounts for the batch's running trials. The history every ask sees is
  thus the same on one worker or many: one worker and two workers give the same trials and
  scores for the same seed and batch.

The first trial of a TPE study is the paper's set (``enqueue_trial``): the search starts from
it, and its train score is known.
"""

from __future__ import annotations

import itertools
import json
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from tracker import ParamError, Params

from .executor import Executor
from .objective import OBJECTIVES
from .recordings import TuneRecording, describe
from .space import SearchSpace, SpaceError
from .trial import candidate, combine, evaluate

__all__ = [
    "StudyConfig",
    "StudyError",
    "TrialRecord",
    "StudyResult",
    "open_study",
    "run_study",
    "paper_values",
    "score_set",
    "best_of",
    "conclude",
    "finished",
    "stored_config",
    "check_resumable",
]

STUDY_NAME = "otelo-tune"
N_STARTUP = 10
"""Random trials before TPE models the history (Optuna's default)."""


class StudyError(ValueError):
    """A study that cannot run as asked; ``field`` names the culprit."""

    def __init__(self, field_name: str, message: str) -> None:
        super().__init__(f"{field_name}: {message}")
        self.field = field_name


@dataclass
class StudyConfig:
    """What a study tunes, on what, and how.

    Attributes
    ----------
    recordings : list of str
        Train recordings (MCAP paths).
    space : SearchSpace
    trials : int
        Trials to finish (in all: a resumed study counts those already finished).
    holdout : list of str
        Recordings scored only at the end, for the best and the paper's set.
    objective : str
        One of :data:`app.tune.objective.OBJECTIVES`.
    seed : int
    batch : int
        Trials asked at once (default 1; the CLI gives the worker count).
    grid_points : int or None
        A grid sweep of the space's one or two fields, at this many values each, instead of
        TPE.
    """

    recordings: list[str]
    space: SearchSpace
    trials: int = 20
    holdout: list[str] = field(default_factory=list)
    objective: str = "composite"
    seed: int = 0
    batch: int = 1
    grid_points: int | None = None

    def check(self) -> None:
        if not self.recordings:
            raise StudyError("recordings", "give at least one recording")
        if isinstance(self.trials, bool) or not isinstance(self.trials, int):
            raise StudyError("trials", f"must be an integer in [1, 10000]; got {self.trials!r}")
        if not 1 <= self.trials <= 10000:
            raise StudyError("trials", f"must be in [1, 10000]; got {self.trials}")
        if self.objective not in OBJECTIVES:
            raise StudyError("objective", f"must be one of {list(OBJECTIVES)}")
        if not 1 <= self.batch <= 256:
            raise StudyError("batch", f"must be in [1, 256]; got {self.batch}")
        if self.grid_points is not None:
            try:
                self.space.grid(self.grid_points)
            except SpaceError as exc:
                raise StudyError(exc.field, str(exc).split(": ", 1)[1]) from None

    @cached_property
    def fingerprints(self) -> list[str]:
        """Each recording's :func:`fingerprint`, taken once: ``otelo tune`` checks a resumed
        study before its header and again as it opens it (each had read every recording's
        ends)."""
        return [fingerprint(p) for p in self.recordings]

    def stored(self) -> dict[str, Any]:
        """What is kept with the study and must match on resume."""
        return {
            "recordings": [str(Path(p).resolve()) for p in self.recordings],
            "fingerprints": self.fingerprints,
            "space": self.space.to_dicts(),
            "objective": self.objective,
            "seed": self.seed,
            "batch": self.batch,
            "grid_points": self.grid_points,
        }


@dataclass(frozen=True)
class TrialRecord:
    """One finished trial: its number, values, score and per-recording parts."""

    number: int
    values: dict[str, Any]
    score: float | None
    state: str
    recordings: list[dict[str, Any]]
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "number": self.number,
            "values": dict(self.values),
            "score": self.score,
            "state": self.state,
            "recordings": list(self.recordings),
            "error": self.error,
        }


@dataclass
class StudyResult:
    """A study's outcome: its trials, the best, and the best and paper's sets on train and
    holdout (per recording)."""

    trials: list[TrialRecord]
    best: TrialRecord | None
    paper: dict[str, Any]
    best_scores: dict[str, Any]
    paper_scores: dict[str, Any]
    modes: dict[str, str]

    @property
    def is_paper(self) -> bool:
        """Whether the best set is the paper's own."""
        return self.best is not None and self.best.values == self.paper

    @property
    def improves(self) -> bool:
        """Whether the best set scored above the paper's on the train recordings. A tie is
        no gain: a grid without the paper's values found five cells at the paper's score,
        and the first of them (a1 = 0, a5 = -8: the #pix term off) was saved as a preset."""
        best = self.best_scores.get("train", {}).get("score")
        paper = self.paper_scores.get("train", {}).get("score")
        if best is None:
            return False
        return paper is None or best > paper

    def to_dict(self) -> dict[str, Any]:
        return {
            "trials": [t.to_dict() for t in self.trials],
            "best": None if self.best is None else self.best.to_dict(),
            "paper": self.paper,
            "best_scores": self.best_scores,
            "paper_scores": self.paper_scores,
            "modes": self.modes,
            "improves": self.improves,
        }


SQLITE_SUFFIXES = (".db", ".sqlite", ".sqlite3")
"""A study file with one of these suffixes is SQLite (Optuna's RDB storage), any other a
journal."""


def _storage(path: str | Path) -> Any:
    import optuna

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    if p.suffix in SQLITE_SUFFIXES:
        return optuna.storages.RDBStorage(f"sqlite:///{p.resolve()}")
    from optuna.storages.journal import JournalFileBackend

    return optuna.storages.JournalStorage(JournalFileBackend(str(p)))


def stored_config(path: str | Path) -> dict[str, Any] | None:
    """The configuration kept in an existing study file (None: no such study yet)."""
    import optuna

    if not Path(path).is_file() or Path(path).stat().st_size == 0:
        return None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    why = _not_a_study(Path(path))
    if why is None:
        try:
            storage = _storage(path)
        except Exception as exc:  # noqa: BLE001 - Optuna raises KeyError, ValueError, SQL errors
            why = _why(exc)
    if why is not None:
        # a new-user trial: --study P.json ended in Optuna's traceback, and a file without a
        # final newline was taken as a journal cut mid-line, and the study written into it
        raise StudyError(
            "--study", f"{path}: not an Optuna study file, journal or SQLite ({why})"
        ) from None
    try:
        study = optuna.load_study(storage=storage, study_name=STUDY_NAME)
    except KeyError:
        return None
    return study.user_attrs.get("config")


SQLITE_MAGIC = b"SQLite format 3\x00"


def _not_a_study(path: Path) -> str | None:
    """Why the existing, non-empty ``path`` is no study file, read before Optuna opens it
    (Optuna appends to a journal it cannot read), or None: a ``.db`` file is SQLite, any
    other a journal whose first line is one of its JSON operations."""
    try:
        with path.open("rb") as f:
            head = f.read(len(SQLITE_MAGIC)) if path.suffix in SQLITE_SUFFIXES else f.readline()
    except OSError as exc:
        return f"cannot read it: {exc.strerror or exc}"
    if path.suffix in SQLITE_SUFFIXES:
        if head != SQLITE_MAGIC:
            return "not an SQLite file"
        return None if _has_optuna_tables(path) else "an SQLite file that holds no Optuna study"
    try:
        first = json.loads(head)
    except ValueError:
        return "its first line is no journal operation"
    return None if isinstance(first, dict) and "op_code" in first else "no journal operation"


def _has_optuna_tables(path: Path) -> bool:
    """Whether the SQLite file ``path`` holds Optuna's tables (read only: Optuna would add them
    to any database it is given, a user's own among them)."""
    import sqlite3

    try:
        with sqlite3.connect(f"file:{path.resolve()}?mode=ro", uri=True) as db:
            names = {row[0] for row in db.execute("SELECT name FROM sqlite_master")}
    except sqlite3.Error:
        return False
    return {"studies", "trials"} <= names


def _why(exc: BaseException) -> str:
    """An exception in a few words: its type, and its message where it has one."""
    text = " ".join(str(exc).split())[:120]
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def stored_text(key: str, value: Any) -> str:
    """A stored configuration entry (:meth:`StudyConfig.stored`) as a person reads it, every
    digit kept (two entries that differ never read alike): a space as ``a1=0.0:32.0, ...``,
    recordings as their paths."""
    if key == "space" and isinstance(value, list):
        return ", ".join(f"{d['name']}={d['low']!r}:{d['high']!r}" for d in value)
    if key == "recordings" and isinstance(value, list):
        return ", ".join(str(v) for v in value)  # whole paths: b.mcap may be in two folders
    return repr(value)


def open_study(cfg: StudyConfig, path: str | Path) -> Any:
    """Create the study in ``path``, or load it; StudyError if its stored config differs."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        storage=_storage(path), study_name=STUDY_NAME, direction="maximize", load_if_exists=True
    )
    stored = study.user_attrs.get("config")
    want = cfg.stored()
    if stored is None:
        for k, v in want.items():
            study.set_user_attr(k, v)
        study.set_user_attr("config", want)
        if cfg.grid_points is not None:
            for cell in _grid_cells(cfg):
                study.enqueue_trial(cell)
        elif _in_space(cfg.space, paper_values(cfg.space)):
            study.enqueue_trial(paper_values(cfg.space))
        return study
    check_resumable(cfg, stored, path)
    return study


FINGERPRINT_BYTES = 1 << 16
"""Bytes read at each end of a recording for its fingerprint."""


def fingerprint(path: str | Path) -> str:
    """A recording's size and a hash of its first and last :data:`FINGERPRINT_BYTES`: a file
    recorded again at the same path differs (a new-user trial resumed a study on a re-made
    ``b.mcap`` without a word), and no whole file is read."""
    import hashlib

    p = Path(path)
    try:
        size = p.stat().st_size
        with p.open("rb") as f:
            head = f.read(FINGERPRINT_BYTES)
            f.seek(max(0, size - FINGERPRINT_BYTES))
            tail = f.read(FINGERPRINT_BYTES)
    except OSError:
        return "missing"
    return f"{size}:{hashlib.sha1(head + tail).hexdigest()[:16]}"


def check_resumable(cfg: StudyConfig, stored: dict[str, Any], path: str | Path) -> None:
    """StudyError naming the first entry in which ``cfg`` differs from the configuration
    ``stored`` with the study in ``path`` (a study resumes only as it was made)."""
    for k, v in cfg.stored().items():
        if k == "fingerprints" and k not in stored:
            continue  # a study made before recordings were fingerprinted (2026-12-25)
        if k == "fingerprints" and stored[k] != v:
            changed = [
                Path(p).name
                for p, a, b in zip(cfg.recordings, stored[k], v, strict=False)
                if a != b
            ]
            raise StudyError(
                "recordings",
                f"{', '.join(changed) or 'a recording'} is not the file the study in {path} "
                "was made on (recorded again?); a new --study file for a new study",
            )
        if stored.get(k) != v:
            raise StudyError(
                k,
                f"the study in {path} was made with {stored_text(k, stored.get(k))}; got "
                f"{stored_text(k, v)} (a new --study file for a new study)",
            )


def _grid_cells(cfg: StudyConfig) -> list[dict[str, Any]]:
    """Every cell of a grid sweep, the last field varying fastest."""
    grid = cfg.space.grid(cfg.grid_points or 2)
    return [dict(zip(grid, vals, strict=True)) for vals in itertools.product(*grid.values())]


def paper_values(space: SearchSpace) -> dict[str, Any]:
    """The paper's value of every tuned field (:data:`tracker.PRESETS` ``paper``)."""
    paper = Params.preset("paper")
    return {n: getattr(paper, n) for n in space.names}


def _in_space(space: SearchSpace, values: dict[str, Any]) -> bool:
    return all(d.low <= values[d.name] <= d.high for d in space.dims)


def _sampler(cfg: StudyConfig, number: int) -> Any:
    """The sampler of trial ``number``: seeded from the study's seed and the number alone."""
    import optuna

    seed = (cfg.seed * 1_000_003 + number) % (2**32)
    if cfg.grid_points is not None:  # every cell is enqueued: nothing is sampled
        return optuna.samplers.RandomSampler(seed=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.samplers.TPESampler(
            seed=seed, n_startup_trials=N_STARTUP, multivariate=True, constant_liar=True
        )


def _distributions(space: SearchSpace) -> dict[str, Any]:
    from optuna.distributions import FloatDistribution, IntDistribution

    return {
        d.name: IntDistribution(int(d.low), int(d.high))
        if d.kind == "int"
        else FloatDistribution(d.low, d.high)
        for d in space.dims
    }


def _record(frozen: Any) -> TrialRecord:
    return TrialRecord(
        number=frozen.number,
        values=dict(frozen.params),
        score=frozen.value,
        state=frozen.state.name.lower(),
        recordings=list(frozen.user_attrs.get("recordings", [])),
        error=frozen.user_attrs.get("error"),
    )


def finished(study: Any) -> list[TrialRecord]:
    """The study's finished trials (complete or failed), by number."""
    from optuna.trial import TrialState

    done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.FAIL))
    return [_record(t) for t in sorted(done, key=lambda t: t.number)]


def score_set(
    recs: list[TuneRecording], values: dict[str, Any], objective: str, executor: Executor
) -> dict[str, Any]:
    """``{score, recordings: [parts...]}`` of one set on ``recs`` (None score if invalid)."""
    tasks = [(r.to_dict(), values, objective) for r in recs]
    parts = executor.map(evaluate, tasks, [r.path for r in recs])
    return {"score": combine(parts), "recordings": parts}


def _evaluate_batch(
    trials: list[Any], recs: list[TuneRecording], cfg: StudyConfig, executor: Executor
) -> list[tuple[list[dict[str, Any]] | None, str | None]]:
    """Every trial of a batch on every recording, as one set of tasks (workers stay busy)."""
    tasks, owners, keys, errors = [], [], [], {}
    for i, trial in enumerate(trials):
        try:
            for r in recs:
                candidate(r, trial.params)
        except ParamError as exc:
            errors[i] = str(exc)
            continue
        for r in recs:
            tasks.append((r.to_dict(), dict(trial.params), cfg.objective))
            owners.append(i)
            keys.append(r.path)
    results = executor.map(evaluate, tasks, keys)
    out: list[tuple[list[dict[str, Any]] | None, str | None]] = []
    for i in range(len(trials)):
        if i in errors:
            out.append((None, errors[i]))
        else:
            out.append(([res for o, res in zip(owners, results, strict=True) if o == i], None))
    return out


def _tell(study: Any, trial: Any, parts: list[dict[str, Any]] | None, error: str | None) -> Any:
    from optuna.trial import TrialState

    if parts is None:
        trial.set_user_attr("error", error)
        return study.tell(trial, state=TrialState.FAIL)
    trial.set_user_attr("recordings", parts)
    return study.tell(trial, combine(parts))


def _stale(study: Any) -> list[Any]:
    """Trials left running by a process that died: Trial handles with their values."""
    import optuna
    from optuna.trial import TrialState

    running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    return [optuna.trial.Trial(study, t._trial_id) for t in sorted(running, key=lambda t: t.number)]


def run_study(
    cfg: StudyConfig,
    path: str | Path,
    executor: Executor,
    *,
    on_trial: Callable[[TrialRecord], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> list[TrialRecord]:
    """Run (or resume) the study until ``cfg.trials`` trials have finished; its trials.

    ``on_trial(record)`` after each trial is told; ``should_stop()`` is asked between batches.
    """
    cfg.check()
    recs = [describe(p) for p in cfg.recordings]
    if cfg.objective == "agreement" and not any(r.attends for r in recs):
        raise StudyError(
            "objective",
            "agreement scores the operator's attend actions, and no train recording has "
            "any; record a session with attend requests, or choose another objective",
        )
    study = open_study(cfg, path)
    stale = _stale(study)
    if stale:  # re-run with the values they had: their suggestions stand
        for trial, (parts, err) in zip(
            stale, _evaluate_batch(stale, recs, cfg, executor), strict=True
        ):
            _report(on_trial, _tell(study, trial, parts, err))
    dists = _distributions(cfg.space)
    for _ in itertools.count():
        left = cfg.trials - len(finished(study))
        if left <= 0 or (should_stop is not None and should_stop()):
            break
        if cfg.grid_points is not None and left > 0 and _grid_done(study, cfg):
            break
        batch = []
        for _k in range(min(cfg.batch, left)):
            study.sampler = _sampler(cfg, len(study.get_trials(deepcopy=False)))
            batch.append(study.ask(dists))
        for trial, (parts, err) in zip(
            batch, _evaluate_batch(batch, recs, cfg, executor), strict=True
        ):
            _report(on_trial, _tell(study, trial, parts, err))
    return finished(study)


def _grid_done(study: Any, cfg: StudyConfig) -> bool:
    from optuna.trial import TrialState

    asked = [t for t in study.get_trials(deepcopy=False) if t.state != TrialState.WAITING]
    return len(asked) >= len(_grid_cells(cfg))


def _report(on_trial: Callable[[TrialRecord], None] | None, frozen: Any) -> None:
    if on_trial is not None:
        on_trial(_record(frozen))


def best_of(trials: list[TrialRecord], prefer: dict[str, Any] | None = None) -> TrialRecord | None:
    """The complete trial of highest score; on a tie the one with the values ``prefer``
    (the paper's: a tie is no gain over it), else the earliest."""
    done = [t for t in trials if t.score is not None]
    if not done:
        return None
    return max(done, key=lambda t: (t.score, prefer is not None and t.values == prefer, -t.number))


def conclude(cfg: StudyConfig, trials: list[TrialRecord], executor: Executor) -> StudyResult:
    """The best set and the paper's, scored on train (known or re-run) and holdout."""
    train = [describe(p) for p in cfg.recordings]
    hold = [describe(p) for p in cfg.holdout]
    paper = paper_values(cfg.space)
    best = best_of(trials, prefer=paper)  # a tie goes to the paper's set (a grid's earlier
    # cell had taken it)
    known = next((t for t in trials if t.values == paper and t.score is not None), None)
    paper_scores: dict[str, Any] = {
        "train": {"score": known.score, "recordings": known.recordings}
        if known is not None
        else score_set(train, paper, cfg.objective, executor)
    }
    best_scores: dict[str, Any] = {}
    if best is not None:
        best_scores["train"] = {"score": best.score, "recordings": best.recordings}
    if hold:
        paper_scores["holdout"] = score_set(hold, paper, cfg.objective, executor)
        if best is not None:
            best_scores["holdout"] = score_set(hold, best.values, cfg.objective, executor)
    modes = {r.name: r.mode for r in train + hold}
    return StudyResult(trials, best, paper, best_scores, paper_scores, modes)
