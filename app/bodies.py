"""Request bodies of the HTTP API: one reading path, then a pydantic model per route.

Every JSON body goes through :func:`read_json` (``Content-Type: application/json``, at most
:data:`MAX_BODY` bytes, UTF-8, at most :data:`MAX_DEPTH` levels of nesting, no key given
twice, integers of at most :data:`MAX_DIGITS` digits kept exact) and then through the
route's model (:class:`SourceBody`, :class:`RenameBody`, the review bodies), or, for the
parameters, through :class:`tracker.Params`, the one home of their rules. Every refusal is
a :class:`BodyError` naming the field: 413, 415 or 422, and nothing is changed.
"""

from __future__ import annotations

import json
import re
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from app.recordings import ID_PATTERN

__all__ = [
    "MAX_BODY",
    "MAX_DEPTH",
    "MAX_DIGITS",
    "BodyError",
    "read_json",
    "validate",
    "SourceBody",
    "RenameBody",
    "REVIEW_BODIES",
]

MAX_BODY = 64 * 1024
"""Largest body in bytes (413 above)."""
MAX_DEPTH = 32
"""Deepest nesting of arrays and objects (the bodies here need 1)."""
MAX_DIGITS = 64
"""Integers with more digits are read as floats (so ``1e400``-sized ones become inf and
are refused by the field's rule, naming it, not by the JSON reader)."""
_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
_BRACKET = re.compile(r"[\[\]{}]")
M = TypeVar("M", bound=BaseModel)


class BodyError(Exception):
    """A refused body: HTTP ``status``, the ``field`` and a ``message`` that names the rule."""

    def __init__(self, status: int, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.status = status
        self.field = field
        self.message = message


def _depth(text: str) -> int:
    """Deepest nesting of ``[``/``{`` in JSON ``text`` (brackets inside strings ignored)."""
    depth = deepest = 0
    for m in _BRACKET.finditer(_STRING.sub('""', text)):
        depth += 1 if m.group() in "[{" else -1
        deepest = max(deepest, depth)
    return deepest


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise BodyError(422, key, "given more than once")
        out[key] = value
    return out


def _int(text: str) -> int | float:
    return int(text) if len(text.lstrip("-")) <= MAX_DIGITS else float(text)


def _json_type(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int | float):
        return "number"
    names = {dict: "object", list: "array", str: "string", type(None): "null"}
    return names.get(type(value), type(value).__name__)


def _media_type(content_type: str | None) -> str:
    return (content_type or "").split(";", 1)[0].strip().lower()


def read_json(raw: bytes, content_type: str | None, *, optional: bool = False) -> dict[str, Any]:
    """The JSON object of a request body (``{}`` for an empty optional one).

    NaN and Infinity literals pass through as floats, so that the field's own rule refuses
    them, naming the field. Raises :class:`BodyError`.
    """
    if len(raw) > MAX_BODY:
        raise BodyError(413, "body", f"larger than {MAX_BODY} bytes")
    if not raw.strip():
        if optional:
            return {}
        raise BodyError(422, "body", "empty body: expected a JSON object")
    if _media_type(content_type) != "application/json":
        raise BodyError(
            415,
            "Content-Type",
            f"must be application/json; got {content_type or 'none'!r}",
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BodyError(422, "body", f"not UTF-8 text (byte {exc.start})") from None
    if _depth(text) > MAX_DEPTH:
        raise BodyError(422, "body", f"nested deeper than {MAX_DEPTH} levels")
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates, parse_int=_int)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError
        raise BodyError(422, "body", f"invalid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise BodyError(422, "body", f"expected a JSON object, got {_json_type(data)}")
    return data


def validate(model: type[M], data: dict[str, Any]) -> M:
    """``data`` as ``model``; BodyError 422 naming the first wrong field."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(x) for x in err["loc"]) or "body"
        if err["type"] == "extra_forbidden":
            allowed = sorted(model.model_fields)
            raise BodyError(422, field, f"unknown field; expected only {allowed}") from None
        if err["type"] == "missing":
            raise BodyError(422, field, "required") from None
        bounds = _range_of(model, field) if err["type"] in BOUND_ERRORS else None
        if bounds is not None:
            got = _short(err.get("input"))
            raise BodyError(422, field, f"must be in {bounds}; got {got}") from None
        raise BodyError(422, field, f"{err['msg']}; got {_short(err.get('input'))}") from None


BOUND_ERRORS = frozenset({"greater_than_equal", "less_than_equal", "greater_than", "less_than"})
"""Pydantic's range errors: each names one bound ("greater than or equal to 1"), and the
message gives both (:func:`_range_of`)."""


def _range_of(model: type[BaseModel], field: str) -> str | None:
    """The allowed range of ``model``'s top-level ``field`` (:func:`range_text`); None if it
    is not a top-level field with a bound."""
    info = model.model_fields.get(field)
    return None if info is None else range_text(info.metadata)


def range_text(metadata: Any) -> str | None:
    """The range a field's constraints (pydantic ``FieldInfo.metadata``) allow, as ``[1,
    500]`` (``(`` / ``)`` for strict bounds, ``inf`` for a missing one; of several bounds on
    one side, the tightest); None without a bound. Bodies and query parameters say it alike
    (:mod:`app.api.errors`)."""
    lows: list[tuple[Any, bool]] = []  # (bound, open)
    highs: list[tuple[Any, bool]] = []
    for m in metadata:
        for name, side, is_open in (("ge", lows, False), ("gt", lows, True)):
            if getattr(m, name, None) is not None:
                side.append((getattr(m, name), is_open))
        for name, side, is_open in (("le", highs, False), ("lt", highs, True)):
            if getattr(m, name, None) is not None:
                side.append((getattr(m, name), is_open))
    if not lows and not highs:
        return None
    # the tightest: the largest lower bound (open before closed at a tie), the smallest upper
    lo = max(lows, key=lambda b: (b[0], b[1])) if lows else None
    hi = min(highs, key=lambda b: (b[0], not b[1])) if highs else None
    left = "(-inf" if lo is None else ("(" if lo[1] else "[") + str(lo[0])
    right = "inf)" if hi is None else str(hi[0]) + (")" if hi[1] else "]")
    return f"{left}, {right}"


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


class _Body(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid")


class SourceBody(_Body):
    """``POST /api/source``."""

    source: str = Field(
        max_length=4096,
        description="sim:A..sim:D, a camera or video source, or replay:<recording> of the "
        "recordings folder",
    )


class RenameBody(_Body):
    """``POST /api/recordings/{id}/rename``."""

    name: str = Field(
        max_length=128,
        description="the new id (checked by the catalog, which names the rule)",
        json_schema_extra={"pattern": ID_PATTERN.pattern},
    )


def _value(kind: dict[str, Any], description: str, default: Any = ...) -> Any:
    """A review field: its type and range are the session's to check (they depend on the
    recording), so the message names the range; the schema documents the type."""
    return Field(default, description=description, json_schema_extra=kind)


class SeekBody(_Body):
    frame: Any = _value({"type": "integer", "minimum": 0}, "frame index of the recording")


class StepBody(_Body):
    n: Any = _value({"type": "integer"}, "frames to step (negative: back); default 1", 1)


class SpeedBody(_Body):
    speed: Any = _value({"type": "number", "minimum": 0.25, "maximum": 8}, "playback speed")


class LoopBody(_Body):
    loop: Any = _value({"type": "boolean"}, "play again from the start at the end")


class ModeBody(_Body):
    mode: Any = _value({"enum": ["as_recorded", "rerun"]}, "as recorded, or re-run now")


class NoBody(_Body):
    pass


REVIEW_BODIES: dict[str, type[_Body]] = {
    "seek": SeekBody,
    "play": NoBody,
    "pause": NoBody,
    "step": StepBody,
    "speed": SpeedBody,
    "loop": LoopBody,
    "mode": ModeBody,
}
"""The body model of each ``POST /api/review/{action}``."""
