"""Dependencies of the routes: the session and what else :func:`app.api.create_api` was given,
and the JSON body read by :mod:`app.bodies`.

:func:`app.api.create_api` puts one :class:`ApiContext` on ``app.state.otelo``; a route takes
``session: SessionDep`` (or ``ctx: ContextDep``) instead of closing over it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, TypeVar

from fastapi import Depends, Request

from app import bodies
from app.display import DisplayImages
from app.recordings import CatalogError
from app.session import Session

from .responses import ApiError, message

__all__ = [
    "ApiContext",
    "ContextDep",
    "SessionDep",
    "JsonObject",
    "OptionalJsonObject",
    "catalog_call",
]

T = TypeVar("T")


@dataclass(frozen=True)
class ApiContext:
    """What the routes of one API read: the session and the console's pieces.

    Attributes
    ----------
    session : Session
        The live session every route reads and changes.
    display : DisplayImages or None
        The console's rendered pair (``?view=console`` streams), if a console runs.
    console_url : str or None
        The console's address, linked from the page at ``/``.
    token : str or None
        The API's token (the Swagger page passes it on to the schema).
    images : Any
        The stream's JPEG cache (:class:`app.api.streaming.ImageCache`).
    """

    session: Session
    display: DisplayImages | None
    console_url: str | None
    token: str | None
    images: Any


async def _context(request: Request) -> ApiContext:
    return request.app.state.otelo


async def _session(request: Request) -> Session:
    return request.app.state.otelo.session


ContextDep = Annotated[ApiContext, Depends(_context)]
SessionDep = Annotated[Session, Depends(_session)]


async def _raw_body(request: Request) -> bytes:
    """The request body, read up to :data:`app.bodies.MAX_BODY` bytes (413 beyond)."""
    length = request.headers.get("content-length", "")
    if length.isdigit() and int(length) > bodies.MAX_BODY:
        raise ApiError(413, "body", f"larger than {bodies.MAX_BODY} bytes")
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > bodies.MAX_BODY:
            raise ApiError(413, "body", f"larger than {bodies.MAX_BODY} bytes")
        chunks.append(chunk)
    return b"".join(chunks)


async def _json_object(request: Request) -> dict[str, Any]:
    """The request body as a JSON object (:func:`app.bodies.read_json`)."""
    raw = await _raw_body(request)
    return bodies.read_json(raw, request.headers.get("content-type"))


async def _optional_json_object(request: Request) -> dict[str, Any]:
    """Like :func:`_json_object`, but an empty body is an empty object."""
    raw = await _raw_body(request)
    return bodies.read_json(raw, request.headers.get("content-type"), optional=True)


JsonObject = Annotated[dict[str, Any], Depends(_json_object)]
OptionalJsonObject = Annotated[dict[str, Any], Depends(_optional_json_object)]


def catalog_call(fn: Callable[[], T]) -> T:
    """``fn()``, a :class:`app.recordings.CatalogError` answered with its status and field."""
    try:
        return fn()
    except CatalogError as exc:
        raise ApiError(exc.status, exc.field, message(exc)) from None
