"""``/api/sources`` (what can be opened) and ``/api/source`` (the current one: status, switch)."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response

from app import bodies
from app.session import REPLAY_PREFIX

from ..deps import JsonObject, SessionDep, catalog_call
from ..docs import model_doc
from ..responses import PlainJSONResponse, reply

router = APIRouter(tags=["control"], default_response_class=PlainJSONResponse)


@router.get("/api/sources", summary="Sources and the current one")
def sources(session: SessionDep) -> Response:
    """The live sources, then ``replay:<path>`` for each readable recording."""
    return reply({"sources": session.sources(), "current": session.source})


@router.get("/api/source", summary="The current source and its status")
def source_status(session: SessionDep) -> Response:
    """Cameras: per camera ok/failed, message, frames, drops, last frame age, and the
    pairing skew; other sources: ``status`` is null. ``head``: the head driver's status
    (null for a simulated head). ``ok`` is false if either reports a fault."""
    src = getattr(session.runner, "source", None)
    status = getattr(src, "status", None)
    body = status() if callable(status) else None
    head = session.head_status()
    ok = all(x is None or bool(x.get("ok", True)) for x in (body, head))
    return reply({"source": session.source, "ok": ok, "status": body, "head": head})


@router.post(
    "/api/source",
    summary="Switch source (the tracker starts afresh, parameters kept)",
    openapi_extra=model_doc(bodies.SourceBody, 'e.g. {"source": "sim:A"}'),
)
def set_source(session: SessionDep, body: JsonObject) -> Response:
    """``replay:`` opens only recordings of the recordings folder (422 ``source``)."""
    src = bodies.validate(bodies.SourceBody, body).source
    if src.startswith(REPLAY_PREFIX):
        spec = src[len(REPLAY_PREFIX) :].strip()
        if spec:
            catalog = session.catalog
            src = REPLAY_PREFIX + str(catalog_call(lambda: catalog.replay_path(spec)))
    session.set_source(src)
    return reply(session.control_state())
