"""``GET /``: the small page with both MJPEG streams, linked to the console."""

from __future__ import annotations

import html
from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import HTMLResponse

from ..deps import ContextDep
from ..responses import ApiError, PlainJSONResponse

router = APIRouter(default_response_class=PlainJSONResponse)

STATIC_DIR = Path(__file__).resolve().parents[3] / "static"
_CONSOLE_PLACEHOLDER = "__OTELO_CONSOLE_URL__"


@router.get("/", include_in_schema=False)
def index(ctx: ContextDep) -> HTMLResponse:
    path = STATIC_DIR / "index.html"
    if not path.is_file():
        raise ApiError(404, "page", f"{path} is missing")
    text = path.read_text(encoding="utf-8")
    text = text.replace(_CONSOLE_PLACEHOLDER, html.escape(ctx.console_url or "", quote=True))
    return HTMLResponse(text, headers={"Cache-Control": "no-cache"})
