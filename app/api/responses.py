"""JSON replies and the one error shape of the API.

Every error is ``{"detail": [{"field": <name>, "message": <text>}]}``; :class:`ApiError`
raised by a route is answered so by the handlers of :mod:`app.api.errors`.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
from fastapi.responses import JSONResponse

from app.session import SessionError
from tracker import ParamError

__all__ = ["ApiError", "PlainJSONResponse", "dumps", "reply", "error", "message"]


class ApiError(Exception):
    """An HTTP error answered as ``{"detail": [{"field": ..., "message": ...}]}``."""

    def __init__(self, status: int, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.status = status
        self.field = field
        self.message = message


def _plain(obj: Any) -> Any:
    """JSON-ready copy: numpy scalars and arrays to Python values, NaN/inf to null."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    return obj


def dumps(obj: Any) -> str:
    """Compact JSON of ``obj`` (numpy values as Python values, non-finite floats as null)."""
    return json.dumps(_plain(obj), ensure_ascii=False, allow_nan=False, separators=(",", ":"))


class PlainJSONResponse(JSONResponse):
    """JSON response that accepts numpy values and writes non-finite floats as null."""

    def render(self, content: Any) -> bytes:
        return dumps(content).encode("utf-8")


def reply(content: Any, status: int = 200) -> PlainJSONResponse:
    """A JSON reply of ``content``."""
    return PlainJSONResponse(content, status_code=status)


def error(
    status: int, field: str, text: str, headers: dict[str, str] | None = None
) -> PlainJSONResponse:
    """The error reply naming ``field`` with the message ``text``."""
    return PlainJSONResponse(
        {"detail": [{"field": field, "message": text}]}, status_code=status, headers=headers
    )


def message(exc: ParamError | SessionError | Exception) -> str:
    """The message of a ParamError/SessionError without its ``field: `` prefix."""
    text = str(exc)
    prefix = f"{getattr(exc, 'field', '')}: "
    return text[len(prefix) :] if text.startswith(prefix) else text
