"""``/api/control/{action}`` (run control) and ``/api/attend`` (top-down attention)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated

from fastapi import APIRouter, Query
from fastapi.responses import Response

from app.session import Session

from ..deps import ContextDep, SessionDep
from ..responses import ApiError, PlainJSONResponse, reply

router = APIRouter(tags=["control"], default_response_class=PlainJSONResponse)

_ACTIONS: dict[str, Callable[[Session, int], None]] = {
    "pause": lambda s, n: s.pause(),
    "resume": lambda s, n: s.resume(),
    "step": lambda s, n: s.step(n),
    "reset": lambda s, n: s.reset(),
    "static-search": lambda s, n: s.static_search(),
}
_CONTROL_DOC = "pause, resume, step (optional ?n=), reset, static-search"


@router.post("/api/control/{action}", summary="Run control: " + _CONTROL_DOC)
def control(
    session: SessionDep,
    action: str,
    n: Annotated[int, Query(ge=1, le=10000, description="frames, for step")] = 1,
) -> Response:
    """The control state as the action leaves it. A step is taken by the running loop after
    this reply: its ``frame`` is the one before the step (``GET /api/state`` then gives the
    new one)."""
    fn = _ACTIONS.get(action)
    if fn is None:
        raise ApiError(404, "action", f"must be one of {list(_ACTIONS)}; got {action!r}")
    fn(session, n)
    return reply(session.control_state())


@router.post("/api/attend/{target_id}", summary="Attend to a target")
def attend(session: SessionDep, target_id: int) -> Response:
    """Top-down attention to a target of the latest frame (422 if it is not there)."""
    session.attend(target_id)
    return reply(session.control_state())


@router.post("/api/attend-at", summary="Attend to the target at a pixel of the dominant image")
def attend_at(
    ctx: ContextDep,
    x: Annotated[float, Query(description="column, source pixels (0 = left)")],
    y: Annotated[float, Query(description="row, source pixels (0 = top)")],
    frame: Annotated[
        int | None,
        Query(
            ge=0,
            description="tracker frame the click was made on (default: the frame the "
            "console's view shows, else the latest)",
        ),
    ] = None,
) -> Response:
    """The target whose box holds (x, y), or whose centroid is within 8 px, in the frame
    the browser shows; 422 if none (the click of the console's dominant image)."""
    session = ctx.session
    if frame is None and ctx.display is not None:
        shown = ctx.display.latest()
        frame = shown.frame if shown is not None and session.holds(shown.frame) else None
    tid = session.attend_at(x, y, frame)
    return reply({**session.control_state(), "target_id": tid})


@router.delete("/api/attend", summary="Release top-down attention")
def release(session: SessionDep) -> Response:
    session.attend(None)
    return reply(session.control_state())
