"""``/api/recording`` (the session's recording: state, start, stop) and ``/api/recordings``
(the recordings folder: list, describe, download, delete, rename)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter
from fastapi import Path as PathParam
from fastapi.responses import FileResponse, Response

from app import bodies
from app.recordings import ID_PATTERN

from ..deps import JsonObject, SessionDep, catalog_call
from ..docs import model_doc
from ..responses import PlainJSONResponse, reply

router = APIRouter(tags=["recordings"], default_response_class=PlainJSONResponse)

# Documented pattern only: the catalog checks it, with its own message.
RecordingId = Annotated[
    str,
    PathParam(
        description="a recording's id (its file name without .mcap)",
        json_schema_extra={"pattern": ID_PATTERN.pattern},
    ),
]


@router.get("/api/recording", summary="Is the session recording?")
def recording_state(session: SessionDep) -> Response:
    return reply(session.recording_state())


@router.post("/api/recording/start", summary="Start recording to MCAP")
def recording_start(session: SessionDep) -> Response:
    return reply(session.start_recording())


@router.post("/api/recording/stop", summary="Finish the recording")
def recording_stop(session: SessionDep) -> Response:
    return reply(session.stop_recording())


@router.get("/api/recordings", summary="The recordings folder")
def recordings(session: SessionDep) -> Response:
    """Each recording: id, name, time, duration, frames, source, size; ``skipped``:
    the entries that are no recording (a directory, a broken link, ...) and why."""
    catalog = session.catalog
    return reply(
        {
            "folder": str(catalog.folder),
            "recordings": catalog.list(),
            "skipped": catalog.skipped(),
        }
    )


@router.get("/api/recordings/{rec_id}", summary="One recording")
def recording_info(session: SessionDep, rec_id: RecordingId) -> Response:
    return reply(catalog_call(lambda: session.catalog.describe(rec_id)))


@router.get("/api/recordings/{rec_id}/download", summary="The MCAP file")
def recording_download(session: SessionDep, rec_id: RecordingId) -> Response:
    path = catalog_call(lambda: session.catalog.path(rec_id))
    return FileResponse(path, media_type="application/octet-stream", filename=path.name)


@router.delete("/api/recordings/{rec_id}", summary="Delete a recording")
def recording_delete(session: SessionDep, rec_id: RecordingId) -> Response:
    catalog_call(lambda: session.delete_recording(rec_id))
    return reply({"deleted": rec_id})


@router.post(
    "/api/recordings/{rec_id}/rename",
    summary="Rename a recording",
    openapi_extra=model_doc(bodies.RenameBody, 'e.g. {"name": "first run"}'),
)
def recording_rename(session: SessionDep, rec_id: RecordingId, body: JsonObject) -> Response:
    name = bodies.validate(bodies.RenameBody, body).name
    return reply(catalog_call(lambda: session.rename_recording(rec_id, name)))
