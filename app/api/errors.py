"""Exception handlers: every refusal in the one shape of :func:`app.api.responses.error`.

A route raises :class:`~app.api.responses.ApiError`, :class:`tracker.ParamError` or
:class:`app.session.SessionError`; FastAPI's own 404/405/422 and :mod:`app.bodies`' 413/415
are answered in the same shape.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from app import bodies
from app.session import SessionError
from tracker import ParamError

from .responses import ApiError, PlainJSONResponse, error, message

__all__ = ["install_error_handlers"]


async def _api_error(_: Request, exc: ApiError) -> Response:
    return error(exc.status, exc.field, exc.message)


async def _http_error(request: Request, exc: StarletteHTTPException) -> Response:
    field = {404: "path", 405: "method"}.get(exc.status_code, "request")
    headers = dict(exc.headers or {})
    if exc.status_code == 405:  # every method of the path, not only its first route's
        headers["Allow"] = ", ".join(_path_methods(request.app, request.scope))
    return error(exc.status_code, field, str(exc.detail), headers=headers)


async def _body_error(_: Request, exc: bodies.BodyError) -> Response:
    return error(exc.status, exc.field, exc.message)


async def _refused_value(_: Request, exc: ParamError | SessionError) -> Response:
    if isinstance(exc, ParamError) and exc.also:  # every field refused, each with its range
        detail = [{"field": e.field, "message": e.message} for e in exc.errors]
        return PlainJSONResponse({"detail": detail}, status_code=422)
    return error(422, exc.field, message(exc))


async def _validation_error(request: Request, exc: RequestValidationError) -> Response:
    detail = []
    for err in exc.errors():
        names = [str(x) for x in err.get("loc", ()) if x not in ("query", "path", "body")]
        field = names[-1] if names else "request"
        detail.append({"field": field, "message": _said(err, request)})
    return PlainJSONResponse({"detail": detail}, status_code=422)


def _said(err: dict[str, Any], request: Request) -> str:
    """One validation error's message: a query or path parameter out of its range as the
    rest of the API says it (``must be in [1, 10000]; got 0``, :func:`app.bodies.range_text`),
    where pydantic names one bound ("Input should be greater than or equal to 1"); else
    pydantic's own words."""
    loc = err.get("loc", ())
    if err.get("type") in bodies.BOUND_ERRORS and len(loc) == 2 and loc[0] in ("query", "path"):
        bounds = _param_range(request, str(loc[1]))
        if bounds is not None:
            return f"must be in {bounds}; got {err.get('input')}"
    return str(err.get("msg", "invalid"))


def _param_range(request: Request, name: str) -> str | None:
    """The range the route's query or path parameter ``name`` allows, or None."""
    dependant = getattr(request.scope.get("route"), "dependant", None)
    params = (dependant.query_params + dependant.path_params) if dependant is not None else []
    for p in params:
        if p.alias == name:
            return bodies.range_text(p.field_info.metadata)
    return None


def install_error_handlers(app: FastAPI) -> None:
    """Answer every refusal of ``app`` as ``{"detail": [{"field", "message"}]}``."""
    app.add_exception_handler(ApiError, _api_error)  # type: ignore[arg-type]
    app.add_exception_handler(StarletteHTTPException, _http_error)  # type: ignore[arg-type]
    app.add_exception_handler(bodies.BodyError, _body_error)  # type: ignore[arg-type]
    app.add_exception_handler(ParamError, _refused_value)  # type: ignore[arg-type]
    app.add_exception_handler(SessionError, _refused_value)  # type: ignore[arg-type]
    app.add_exception_handler(RequestValidationError, _validation_error)  # type: ignore[arg-type]


def _path_methods(app: Any, scope: dict[str, Any]) -> list[str]:
    """The methods the routes of the request's path take (the ``Allow`` of a 405)."""
    methods: set[str] = set()
    for route in app.routes:
        match, _ = route.matches(scope)
        if match != Match.NONE:
            methods |= getattr(route, "methods", None) or set()
    return sorted(methods)
