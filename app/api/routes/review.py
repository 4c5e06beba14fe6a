"""``/api/review``: the timeline of a recording under review (source ``replay:<path>``).

``POST /api/review/{seek,play,pause,step,speed,loop,mode}`` take the bodies of
:data:`app.bodies.REVIEW_BODIES`; not reviewing: 422 ``source``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from fastapi import APIRouter
from fastapi.responses import Response

from app import bodies
from app.session import Session

from ..deps import OptionalJsonObject, SessionDep
from ..docs import model_doc
from ..responses import PlainJSONResponse, reply

router = APIRouter(tags=["review"], default_response_class=PlainJSONResponse)

_ACTIONS: dict[str, Callable[[Session, dict[str, Any]], dict[str, Any]]] = {
    "seek": lambda s, b: s.review_seek(b["frame"]),
    "play": lambda s, b: s.review_play(),
    "pause": lambda s, b: s.review_pause(),
    "step": lambda s, b: s.review_step(b.get("n", 1)),
    "speed": lambda s, b: s.review_speed(b["speed"]),
    "loop": lambda s, b: s.review_loop(b["loop"]),
    "mode": lambda s, b: s.review_mode(b["mode"]),
}


@router.get("/api/review", summary="The review's timeline")
def review_state(session: SessionDep) -> Response:
    """mode, frame, n_frames, playing, speed, loop, shown, busy, ... (422 if the source
    is not a recording)."""
    return reply(session.review_state())


@router.get(
    "/api/review/compare",
    summary="Re-run the recording under the recorded and the current parameters",
)
def review_compare(session: SessionDep) -> Response:
    """app.recordings.report.compare: frames where selection, tracking or motion differ, and both
    runs' reorientations and per-target lock-on tables (a: recorded, b: current)."""
    return reply(session.review_compare())


@router.get(
    "/api/review/compare.md",
    summary="The comparison as a markdown report listing every differing frame (download)",
    response_class=Response,
)
def review_compare_md(session: SessionDep) -> Response:
    """:func:`app.recordings.report.format_compare_md` of ``/api/review/compare``: both
    parameter sets, both runs' tables and every frame where they differ."""
    return Response(
        session.review_compare_md(),
        media_type="text/markdown; charset=utf-8",
        headers={"Content-Disposition": 'attachment; filename="compare.md"'},
    )


def _add_action(action: str, model: type[Any]) -> None:
    """``POST /api/review/<action>`` reading an optional body of ``model``."""

    def review_action(session: SessionDep, body: OptionalJsonObject) -> Response:
        fields = bodies.validate(model, body).model_dump(exclude_unset=True)
        return reply(_ACTIONS[action](session, fields))

    doc = {**model_doc(model, f"{action}: {model.__doc__ or 'JSON body'}")}
    doc["requestBody"]["required"] = False
    router.post(
        f"/api/review/{action}",
        summary=f"Timeline: {action}",
        openapi_extra=doc,
        name=f"review_{action}",
    )(review_action)


for _name, _model in bodies.REVIEW_BODIES.items():
    _add_action(_name, _model)
