"""``/api/tune``: studies of the attention function on recordings of the folder
(:mod:`app.tune.service`): start, follow (also as ``tune`` events on ``/api/events``), stop,
apply a trial's set to the live tracker, save it as a preset."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter
from fastapi import Path as PathParam
from fastapi.responses import Response
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field

from app import bodies
from app.recordings import ID_PATTERN, CatalogError
from app.tune.objective import OBJECTIVES
from app.tune.service import MAX_WORKERS, tuner_of

from ..deps import JsonObject, OptionalJsonObject, SessionDep
from ..docs import model_doc
from ..responses import ApiError, PlainJSONResponse, message, reply

router = APIRouter(tags=["tune"], default_response_class=PlainJSONResponse)

JobId = Annotated[int, PathParam(description="a study's id (from POST /api/tune)", ge=1)]


def _whole(value: object) -> object:
    """A JSON integer written ``54.0`` is the integer 54 (JSON Schema's ``integer``)."""
    return int(value) if isinstance(value, float) and value.is_integer() else value


Whole = Annotated[int, BeforeValidator(_whole)]


class _Body(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid")


class TuneBody(_Body):
    """``POST /api/tune``."""

    recordings: list[Annotated[str, Field(max_length=128, pattern=ID_PATTERN.pattern)]] = Field(
        min_length=1, max_length=32, description="ids of recordings in the recordings folder"
    )
    space: list[str] = Field(
        default=["a1", "a2", "a3", "a4", "a5"],
        min_length=1,
        max_length=16,
        description="fields to tune, FIELD or FIELD=LO:HI (app.tune.space)",
    )
    trials: Whole = Field(default=10, ge=1, le=500, description="trials to run")
    objective: str = Field(
        default="composite",
        description="what to maximise",
        json_schema_extra={"enum": list(OBJECTIVES)},
    )
    seed: Whole = Field(default=0, ge=0, le=2**31 - 1, description="the study's seed")
    workers: Whole = Field(
        default=1, ge=1, le=MAX_WORKERS, description="worker processes (1: a thread)"
    )


class TrialBody(_Body):
    """``POST /api/tune/{id}/apply``: which trial's set (default the best)."""

    trial: Whole | None = Field(default=None, ge=0, description="trial number; null: the best")


class PresetBody(TrialBody):
    """``POST /api/tune/{id}/preset``."""

    name: str = Field(max_length=64, description="the preset's name")


@router.post(
    "/api/tune",
    summary="Start a study in the background",
    status_code=202,
    responses={404: {"description": "a recording id names no recording of the folder"}},
    openapi_extra=model_doc(TuneBody, 'e.g. {"recordings": ["run1"], "space": ["a1"]}'),
)
def tune_start(session: SessionDep, body: JsonObject) -> Response:
    req = bodies.validate(TuneBody, body)
    for rec_id in req.recordings:  # an unknown id: 404, naming the field
        try:
            session.catalog.path(rec_id)
        except CatalogError as exc:
            raise ApiError(exc.status, "recordings", message(exc)) from None
    if req.objective not in OBJECTIVES:
        raise ApiError(
            422, "objective", f"must be one of {list(OBJECTIVES)}; got {req.objective!r}"
        )
    job = tuner_of(session).start(
        req.recordings,
        req.space,
        trials=req.trials,
        objective=req.objective,
        seed=req.seed,
        workers=req.workers,
    )
    return reply(job.to_dict(), status=202)


@router.get("/api/tune", summary="Every study of this session")
def tune_list(session: SessionDep) -> Response:
    jobs = tuner_of(session).jobs.values()
    return reply({"studies": [{"id": j.id, "state": j.state} for j in jobs]})


@router.get("/api/tune/{job_id}", summary="A study: its state, trials and best set")
def tune_get(session: SessionDep, job_id: JobId) -> Response:
    return reply(_job(session, job_id).to_dict())


@router.post("/api/tune/{job_id}/stop", summary="Stop a study after its current batch")
def tune_stop(session: SessionDep, job_id: JobId) -> Response:
    _job(session, job_id)
    return reply(tuner_of(session).stop(job_id).to_dict())


@router.post(
    "/api/tune/{job_id}/apply",
    summary="Make a trial's set (default the best) the live parameters",
    openapi_extra=model_doc(TrialBody, 'e.g. {"trial": 3} or {}'),
)
def tune_apply(session: SessionDep, job_id: JobId, body: OptionalJsonObject) -> Response:
    _job(session, job_id)
    req = bodies.validate(TrialBody, body)
    params = tuner_of(session).apply(job_id, req.trial)
    return reply({"params": params, "version": session.params_version})


@router.post(
    "/api/tune/{job_id}/preset",
    summary="Save a trial's set (default the best) as a named preset",
    openapi_extra=model_doc(PresetBody, 'e.g. {"name": "tuned"}'),
)
def tune_preset(session: SessionDep, job_id: JobId, body: JsonObject) -> Response:
    _job(session, job_id)
    req = bodies.validate(PresetBody, body)
    path = tuner_of(session).save_preset(job_id, req.name, req.trial)
    return reply({"name": req.name, "path": path, "presets": session.list_presets()})


def _job(session: SessionDep, job_id: int):  # noqa: ANN202 - a TuneJob
    tuner = tuner_of(session)
    if job_id not in tuner.jobs:
        raise ApiError(404, "id", f"no study {job_id}; have {sorted(tuner.jobs)}")
    return tuner.jobs[job_id]
