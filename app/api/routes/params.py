"""``/api/params`` (read, replace, patch, reset) and ``/api/presets`` (list, save, load).

A refused value is a :class:`tracker.ParamError`: 422 naming the field and its range,
nothing changed.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query
from fastapi import Path as PathParam
from fastapi.responses import Response

from app.session import PRESET_NAME, Session, SessionError
from tracker import GROUPS, Params

from ..deps import JsonObject, SessionDep
from ..docs import body_doc, params_schema
from ..responses import ApiError, PlainJSONResponse, message, reply

router = APIRouter(tags=["params"], default_response_class=PlainJSONResponse)

# Documented pattern only: the session checks it, with its own message.
PresetName = Annotated[
    str,
    PathParam(description="a preset's name", json_schema_extra={"pattern": PRESET_NAME.pattern}),
]
_PARAMS_DOC = params_schema()


def _params_reply(session: Session, p: Params) -> Response:
    return reply({"params": p.to_dict(), "version": session.params_version})


def _need_fields(body: dict[str, Any]) -> None:
    if not body:
        raise ApiError(422, "body", "no parameter fields given")


@router.get("/api/params", summary="Parameters with their metadata")
def get_params(session: SessionDep) -> Response:
    return reply(
        {
            "params": session.params.to_dict(),
            "version": session.params_version,
            "fields": [f.as_dict() for f in Params.fields_info()],
            "groups": GROUPS,
        }
    )


@router.put(
    "/api/params",
    summary="Replace the whole parameter set (missing fields: defaults)",
    openapi_extra=body_doc(_PARAMS_DOC, "The full parameter object"),
)
def put_params(session: SessionDep, body: JsonObject) -> Response:
    _need_fields(body)
    return _params_reply(session, session.set_params(body, replace=True))


@router.patch(
    "/api/params",
    summary="Change some parameters (all or nothing)",
    openapi_extra=body_doc(_PARAMS_DOC, "Some parameter fields"),
)
def patch_params(session: SessionDep, body: JsonObject) -> Response:
    _need_fields(body)
    return _params_reply(session, session.set_params(body))


@router.post("/api/params/reset", summary="Back to the paper's values (or the start-up set)")
def reset_params(
    session: SessionDep,
    group: Annotated[
        str | None,
        Query(description=f"one of {list(GROUPS)}", json_schema_extra={"enum": list(GROUPS)}),
    ] = None,
    to: Annotated[
        str,
        Query(
            description="paper (the preset paper) or start-up (the set the console started with)",
            json_schema_extra={"enum": ["paper", "start-up"]},
        ),
    ] = "paper",
) -> Response:
    return _params_reply(session, session.reset_params(group, to))


@router.get("/api/presets", summary="Names of the saved and of the built-in presets")
def list_presets(session: SessionDep) -> Response:
    return reply({"presets": session.list_presets(), "builtin": session.builtin_presets()})


@router.post("/api/presets/{name}", summary="Save the current parameters")
def save_preset(session: SessionDep, name: PresetName) -> Response:
    session.save_preset(name)
    return reply({"name": name, "presets": session.list_presets()})


@router.post("/api/presets/{name}/load", summary="Load a saved preset")
def load_preset(session: SessionDep, name: PresetName) -> Response:
    try:
        p = session.load_preset(name)
    except SessionError as exc:
        status = 404 if name not in session.list_presets() else 422
        raise ApiError(status, exc.field, message(exc)) from exc
    return _params_reply(session, p)
