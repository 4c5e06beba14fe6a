"""Studies in the background of a live session, for the console's Tuning tab and ``/api/tune``.

One :class:`Tuner` per session (:func:`tuner_of`). :meth:`Tuner.start` runs a study in a
thread (serially, or on ``workers`` local processes, so that the live
tracker keeps its core), in a study file under ``<recordings folder>/studies/``; every
finished trial is kept on the :class:`TuneJob` and emitted as a ``tune`` event of the
session (``/api/events``), with the job's state. :meth:`Tuner.apply` makes a trial's set the
live parameters; :meth:`Tuner.save_preset` saves it as a named preset.
"""

from __future__ import annotations

import itertools
import threading
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.recordings.writer import unused_path
from app.session import Session, SessionError
from app.session.presets import PresetStore

from . import STUDIES_FOLDER
from .executor import Executor, make_executor
from .space import SearchSpace, SpaceError
from .study import StudyConfig, StudyError, TrialRecord, best_of, paper_values, run_study

__all__ = ["MAX_WORKERS", "TuneJob", "Tuner", "tuner_of", "close_tuner"]

MAX_WORKERS = 64
"""Most worker processes one console study may ask for (the API's and the Tuning tab's
bound)."""

_TUNERS: weakref.WeakKeyDictionary[Session, Tuner] = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


def tuner_of(session: Session) -> Tuner:
    """The session's tuner (made at the first call)."""
    with _LOCK:
        tuner = _TUNERS.get(session)
        if tuner is None:
            tuner = _TUNERS[session] = Tuner(session)
        return tuner


@dataclass
class TuneJob:
    """One study started from the console or the API."""

    id: int
    config: StudyConfig
    study_path: str
    recordings: list[str]
    state: str = "running"  # running | done | stopped | failed
    error: str | None = None
    trials: list[TrialRecord] = field(default_factory=list)
    stop: threading.Event = field(default_factory=threading.Event)

    @property
    def best(self) -> TrialRecord | None:
        """The best finished trial; a tie goes to the paper's set, as ``otelo tune``'s."""
        return best_of(self.trials, prefer=paper_values(self.config.space))

    def to_dict(self) -> dict[str, Any]:
        best = self.best
        return {
            "id": self.id,
            "state": self.state,
            "error": self.error,
            "recordings": list(self.recordings),
            "space": self.config.space.names,
            "objective": self.config.objective,
            "trials_wanted": self.config.trials,
            "workers": self.config.batch,
            "study": self.study_path,
            "trials": [t.to_dict() for t in self.trials],
            "best": None if best is None else best.to_dict(),
        }


class Tuner:
    """The studies of one session (module docstring)."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self.jobs: dict[int, TuneJob] = {}
        self._ids = itertools.count(1)
        self._lock = threading.Lock()
        self._running: dict[int, Executor] = {}

    def _emit(self, job: TuneJob) -> None:
        # the session's event bus: /api/events and the console both listen to it
        self.session._emit("tune", job.to_dict())  # noqa: SLF001 - the one event emitter

    def start(
        self,
        recordings: list[str],
        space: list[str],
        *,
        trials: int = 10,
        objective: str = "composite",
        seed: int = 0,
        workers: int = 1,
    ) -> TuneJob:
        """Start a study over recordings of the session's folder (ids); the job.

        Raises
        ------
        SessionError
            ``recordings`` names no recording of the folder; a study is already running;
            ``space``/``trials``/``objective`` invalid (the field named).
        """
        if any(j.state == "running" for j in self.jobs.values()):
            raise SessionError("study", "a study is running; stop it first")
        if not recordings:
            raise SessionError("recordings", "choose at least one recording")
        if not 1 <= workers <= MAX_WORKERS:
            raise SessionError("workers", f"must be between 1 and {MAX_WORKERS}; got {workers}")
        paths = [self._path(r) for r in recordings]
        try:
            cfg = StudyConfig(
                recordings=paths,
                space=SearchSpace.parse(list(space)),
                trials=trials,
                objective=objective,
                seed=seed,
                batch=workers,
            )
            cfg.check()
        except (SpaceError, StudyError) as exc:
            raise SessionError(exc.field, str(exc).split(": ", 1)[1]) from None
        with self._lock:
            job_id = next(self._ids)
        folder = Path(self.session.recordings_dir) / STUDIES_FOLDER
        folder.mkdir(parents=True, exist_ok=True)
        job = TuneJob(job_id, cfg, str(_new_study_file(folder, job_id)), list(recordings))
        self.jobs[job_id] = job
        threading.Thread(
            target=self._run, args=(job, workers), name=f"otelo-tune-{job_id}", daemon=True
        ).start()
        self._emit(job)
        return job

    def _path(self, rec_id: str) -> str:
        try:
            return str(self.session.catalog.path(rec_id))
        except Exception as exc:  # noqa: BLE001 - CatalogError: unknown id or bad name
            raise SessionError("recordings", str(exc)) from None

    def _run(self, job: TuneJob, workers: int) -> None:
        executor: Executor | None = None
        try:
            executor = make_executor(workers, None)
            self._running[job.id] = executor

            def on_trial(rec: TrialRecord) -> None:
                job.trials.append(rec)
                self._emit(job)

            run_study(
                job.config, job.study_path, executor, on_trial=on_trial, should_stop=job.stop.is_set
            )
            job.state = "stopped" if job.stop.is_set() else "done"
        except Exception as exc:  # noqa: BLE001 - the job reports it, the console stays up
            if job.stop.is_set():  # cancelled (close)
                job.state = "stopped"
            else:
                job.state, job.error = "failed", str(exc)
        finally:
            self._running.pop(job.id, None)
            if executor is not None:
                executor.close()
        self._emit(job)

    def job(self, job_id: int) -> TuneJob:
        """Job ``job_id``; SessionError (field ``id``) if there is none."""
        job = self.jobs.get(job_id)
        if job is None:
            raise SessionError("id", f"no study {job_id}; have {sorted(self.jobs)}")
        return job

    def stop(self, job_id: int) -> TuneJob:
        """Ask a running study to stop after its current batch."""
        job = self.job(job_id)
        job.stop.set()
        return job

    def close(self) -> None:
        """Stop every running study now (the session ends): on local processes its running
        trials are killed; a serial study (one worker) stops after the trial it is running.
        Finished trials stay in the study file."""
        for job_id, executor in list(self._running.items()):
            self.jobs[job_id].stop.set()
            executor.cancel()

    def trial_values(self, job_id: int, trial: int | None) -> dict[str, Any]:
        """The values of trial ``trial`` of a job (None: its best)."""
        job = self.job(job_id)
        if trial is None:
            best = job.best
            if best is None:
                raise SessionError("trial", "no trial has finished yet")
            return dict(best.values)
        for t in job.trials:
            if t.number == trial:
                return dict(t.values)
        have = [t.number for t in job.trials]
        raise SessionError("trial", f"no finished trial {trial}; have {have}")

    def apply(self, job_id: int, trial: int | None = None) -> dict[str, Any]:
        """Make a trial's set (default the best) the live parameters; the new parameters."""
        values = self.trial_values(job_id, trial)
        return self.session.set_params(values).to_dict()

    def save_preset(self, job_id: int, name: str, trial: int | None = None) -> str:
        """Save the live parameters with a trial's values as preset ``name``; its path."""
        params = self.session.params.replace(**self.trial_values(job_id, trial))
        path = PresetStore(self.session.presets_dir).save(name, params)
        self.session._emit("presets", self.session.list_presets())  # noqa: SLF001
        return str(path)


def close_tuner(session: Session) -> None:
    """:meth:`Tuner.close` of the session's tuner, if it has one."""
    with _LOCK:
        tuner = _TUNERS.get(session)
    if tuner is not None:
        tuner.close()


def _new_study_file(folder: Path, job_id: int) -> Path:
    """A study file of ``folder`` that does not exist yet: ``study-<id>.journal``, or with
    ``-2``, ``-3``... (a study of an earlier session keeps its file)."""
    return unused_path(folder / f"study-{job_id}.journal")
