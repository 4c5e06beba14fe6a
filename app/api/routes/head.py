"""``/api/head``: a real head driver's status, emergency stop and release (404 without one)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from fastapi.responses import Response

from app.session import Session

from ..deps import SessionDep
from ..responses import ApiError, PlainJSONResponse, reply

router = APIRouter(tags=["head"], default_response_class=PlainJSONResponse)


def _need_head(session: Session) -> Any:
    head = getattr(session, "head", None)
    if head is None or not hasattr(head, "estop"):
        raise ApiError(404, "head", "no head driver in this session (start with --head)")
    return head


@router.post("/api/head/home", summary="Send the head home (the centre, every axis at 0)")
def head_home(session: SessionDep) -> Response:
    """At the next frame the dynamic list is dropped, top-down attention released, and the
    head makes one ballistic motion to the centre; static search resumes there."""
    session.home()
    return reply(session.control_state())


@router.get("/api/head", summary="Head driver status (limits, faults, e-stop)")
def head_status(session: SessionDep) -> Response:
    return reply(_need_head(session).status())


@router.post("/api/head/stop", summary="Emergency stop: halt all axes, latch")
def head_stop(session: SessionDep) -> Response:
    head = _need_head(session)
    head.estop()
    return reply(head.status())


@router.post("/api/head/release", summary="Release the emergency stop")
def head_release(session: SessionDep) -> Response:
    head = _need_head(session)
    head.release()
    return reply(head.status())
