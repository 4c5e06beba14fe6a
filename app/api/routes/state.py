"""``/api/health``, ``/api/state``, ``/api/metrics``: what the session shows now."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response

from ..deps import SessionDep
from ..responses import PlainJSONResponse, reply

router = APIRouter(tags=["state"], default_response_class=PlainJSONResponse)


@router.get("/api/health", summary="Liveness and the basic run state")
def health(session: SessionDep) -> Response:
    ctl = session.control_state()
    return reply(
        {
            "status": "ok",
            "source": session.source,
            "frame": ctl["frame"],
            "frames_done": ctl["frames_done"],
            "paused": ctl["paused"],
        }
    )


@router.get("/api/state", summary="The latest frame's result")
def state(session: SessionDep) -> Response:
    """Targets with their terms of eq. 11, selection, motion, head and encoder counts."""
    return reply(session.state_dict())


@router.get("/api/metrics", summary="Per-target table, rates, ms per stage")
def metrics(session: SessionDep) -> Response:
    return reply(session.metrics_dict())
