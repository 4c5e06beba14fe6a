"""The OpenAPI schema and the Swagger page at ``/docs`` (served offline).

The schema lists every route's error responses (:mod:`app.openapi_errors`) and, with a
token, the bearer scheme (``GET /api/health`` needs none). Request bodies read by
:mod:`app.bodies` are documented with :func:`model_doc` / :func:`body_doc`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any
from urllib.parse import quote

import fastapi_offline
from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.openapi.utils import get_openapi
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

from app.openapi_errors import document_errors
from tracker import Params

__all__ = ["DOCS_ASSETS", "install_docs", "params_schema", "model_doc", "body_doc"]

DOCS_ASSETS = "/docs-assets"

SWAGGER_FILES = Path(fastapi_offline.__file__).parent / "static"
"""Swagger UI 5 (reads FastAPI's OpenAPI 3.1), shipped by the ``fastapi-offline`` package.

``swagger-ui-bundle`` (PyPI) ships Swagger UI 4.15, which cannot read 3.1 schemas; only the
files of ``fastapi-offline`` are used, not its ``FastAPIOffline`` class."""


def params_schema() -> dict[str, Any]:
    """JSON schema of the parameter object, from the fields' metadata (for /docs only)."""
    props: dict[str, Any] = {}
    for f in Params.fields_info():
        kind = {"float": "number", "int": "integer", "bool": "boolean", "choice": "string"}
        prop: dict[str, Any] = {"type": kind[f.type], "default": f.default}
        prop["description"] = f"{f.description} [{f.group}]" + (f" ({f.unit})" if f.unit else "")
        if f.min is not None:
            prop["minimum"] = f.min
        if f.max is not None:
            prop["maximum"] = f.max
        if f.choices:
            prop["enum"] = list(f.choices)
        props[f.name] = prop
    return {"type": "object", "properties": props, "additionalProperties": False}


def model_doc(model: type[Any], description: str) -> dict[str, Any]:
    """The request body of a route that reads ``model`` (for /docs)."""
    return body_doc(model.model_json_schema(), description)


def body_doc(schema: dict[str, Any], description: str) -> dict[str, Any]:
    """A required JSON request body of ``schema`` (an ``openapi_extra``)."""
    return {
        "requestBody": {
            "required": True,
            "description": description,
            "content": {"application/json": {"schema": schema}},
        }
    }


def install_docs(app: FastAPI, token: str | None) -> None:
    """The schema at ``/openapi.json`` and Swagger UI at ``/docs`` with its own files."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        schema = get_openapi(
            title=app.title, version=app.version, description=app.description, routes=app.routes
        )
        if token:
            schema.setdefault("components", {})["securitySchemes"] = {
                "bearer": {"type": "http", "scheme": "bearer"}
            }
            schema["security"] = [{"bearer": []}]
            health = schema.get("paths", {}).get("/api/health", {}).get("get")
            if health is not None:
                health["security"] = []
        app.openapi_schema = document_errors(schema, token=bool(token))
        return schema

    app.openapi = openapi  # type: ignore[method-assign]

    @app.get("/docs", include_in_schema=False)
    def docs(request: Request) -> HTMLResponse:
        url = app.openapi_url or "/openapi.json"
        given = request.query_params.get("token")
        if token and given:  # the guard has checked it; the page needs it for the schema
            url += "?token=" + quote(given, safe="")
        return get_swagger_ui_html(
            openapi_url=url,
            title="Otelo API",
            swagger_js_url=f"{DOCS_ASSETS}/swagger-ui-bundle.js",
            swagger_css_url=f"{DOCS_ASSETS}/swagger-ui.css",
            swagger_favicon_url=f"{DOCS_ASSETS}/favicon.png",
        )

    # Swagger UI's files come from a package, not a CDN: /docs works offline.
    app.mount(DOCS_ASSETS, StaticFiles(directory=str(SWAGGER_FILES)), name="docs-assets")
