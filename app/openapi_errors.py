"""The error responses of the HTTP API, written into its OpenAPI schema.

Every error the API gives has one body, ``{"detail": [{"field": ..., "message": ...}]}``
(:data:`ERROR_SCHEMA`); :func:`document_errors` lists under each operation the statuses it
can answer with, and replaces FastAPI's own 422 schema (``HTTPValidationError``, a shape
this API never sends).
"""

from __future__ import annotations

from typing import Any

__all__ = ["ERROR_SCHEMA", "document_errors"]

ERROR_SCHEMA: dict[str, Any] = {
    "title": "Error",
    "type": "object",
    "required": ["detail"],
    "properties": {
        "detail": {
            "type": "array",
            "minItems": 1,
            "items": {
                "type": "object",
                "required": ["field", "message"],
                "properties": {
                    "field": {"type": "string", "description": "the refused field or header"},
                    "message": {"type": "string", "description": "why, and what is allowed"},
                },
            },
        }
    },
}
_REF = {"$ref": "#/components/schemas/Error"}
_WHY = {
    400: "Host header that names no host of this console",
    401: "missing or wrong token",
    403: "a state-changing request or WebSocket from another site (Origin)",
    404: "no such resource (id, name, action, head driver)",
    413: "body larger than the limit",
    415: "body not sent as application/json",
    422: "a value refused, naming the field and the allowed range; nothing changed",
}
_UNSAFE = {"post", "put", "patch", "delete"}
_METHODS = _UNSAFE | {"get", "head", "options"}
_NOT_FOUND_PATHS = ("/api/head", "/api/presets/{name}/load")
_REFUSED_READS = ("/api/review",)  # GET routes the session refuses in the wrong state


def _statuses(path: str, method: str, op: dict[str, Any], token: bool) -> set[int]:
    """The error statuses ``method path`` can answer with."""
    out = {400}
    params = op.get("parameters", [])
    if token and op.get("security") != []:
        out.add(401)
    if method in _UNSAFE:
        out |= {403, 422}
    if "requestBody" in op:
        out |= {413, 415, 422}
    if params:
        out.add(422)
    if any(p.get("in") == "path" for p in params) or path.startswith(_NOT_FOUND_PATHS):
        out.add(404)
    if method == "get" and path.startswith(_REFUSED_READS):
        out.add(422)
    return out


def document_errors(schema: dict[str, Any], *, token: bool) -> dict[str, Any]:
    """``schema`` with each operation's error responses and the one error body."""
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    for name in ("HTTPValidationError", "ValidationError"):
        components.pop(name, None)
    components["Error"] = ERROR_SCHEMA
    for path, item in schema.get("paths", {}).items():
        for method, op in item.items():
            if method not in _METHODS:
                continue
            responses = op.setdefault("responses", {})
            for status in sorted(_statuses(path, method, op, token)):
                responses[str(status)] = {
                    "description": _WHY[status],
                    "content": {"application/json": {"schema": _REF}},
                }
    return schema
