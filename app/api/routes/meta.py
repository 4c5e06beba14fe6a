"""``GET /api/meta``: what a page lists, from its one home: the overlay layers of
:data:`app.render.OVERLAYS` with their legend (sizes from the session's parameters) and the
terms of eq. 11 (:data:`tracker.TERMS`)."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response

from app.render import OVERLAYS
from tracker import TERMS

from ..deps import SessionDep
from ..responses import PlainJSONResponse, reply

router = APIRouter(tags=["state"], default_response_class=PlainJSONResponse)


@router.get("/api/meta", summary="Overlay layers with their legend, and the terms of eq. 11")
def meta(session: SessionDep) -> Response:
    """``layers``: ``[{name, legend}]`` in listing order (the names ``?layers=`` of the
    streams takes); ``terms``: the names of the weighted terms of eq. 11, in the order of a
    target's ``terms``."""
    legend = OVERLAYS.legend(session.params)
    layers = [{"name": name, "legend": text} for name, text in legend.items()]
    return reply({"layers": layers, "terms": list(TERMS)})
