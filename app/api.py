"""HTTP API of Otelo: the live :class:`app.session.Session` over HTTP, with MJPEG and SSE.

Every route reads or changes the one session; nothing here computes any part of the tracker
(frames, parameters and results come from the session, images are drawn by
:mod:`app.overlay`). ``create_api(session)`` builds the app; serve it with uvicorn::

    uvicorn.run(create_api(session, token="secret"), host="127.0.0.1", port=8000)

Errors share one shape: ``{"detail": [{"field": <name>, "message": <text>}]}`` (422 for a
refused value, 404 for an unknown preset, recording or action, 401 without the token, 400
for a foreign ``Host``, 403 for a change from another site's page, 413/415 for a body too
large or not ``application/json``), and the OpenAPI schema lists them per route
(:mod:`app.openapi_errors`). Bodies are read by :mod:`app.bodies`; Origin and Host are
checked by :mod:`app.web_guard` before any route runs.

Streams: ``/api/stream/{dominant,nondominant}.mjpg`` (multipart/x-mixed-replace, one JPEG per
new frame) and ``/api/events`` (Server-Sent Events: ``hello`` once, then ``frame``,
``params``, ``control``, ``source``, ``presets``, ``recording``, ``recordings`` and ``review``
events). Both end when the client goes.

Review of a recording (source ``replay:<path>``, listed by ``GET /api/sources``):
``GET /api/review`` (the timeline: mode, frame, n_frames, playing, speed, loop, ...),
``POST /api/review/{seek,play,pause,step,speed,loop,mode}`` with the JSON bodies
``{"frame": k}``, none, none, ``{"n": k}`` (optional, negative steps back),
``{"speed": 0.25..8}``, ``{"loop": bool}``, ``{"mode": "as_recorded"|"rerun"}``, and
``GET /api/review/compare`` (:func:`app.report.compare` under the recorded and the current
parameters). Bad input: 422 naming the field and its range; not reviewing: 422 ``source``.
"""

from __future__ import annotations

import asyncio
import hmac
import html
import json
import math
import threading
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Collection
from http.cookies import SimpleCookie
from pathlib import Path
from typing import Annotated, Any, Literal
from urllib.parse import parse_qs, quote, urlsplit

import numpy as np
from fastapi import Depends, FastAPI, Query, Request
from fastapi import Path as PathParam
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.openapi.utils import get_openapi
from fastapi.responses import (
    FileResponse,
    HTMLResponse,
    JSONResponse,
    Response,
    StreamingResponse,
)
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match
from swagger_ui_bundle import swagger_ui_path

from app import bodies, overlay
from app.catalog import ID_PATTERN, CatalogError
from app.console_proxy import COOKIE, mount_console_proxy
from app.display import DisplayImages
from app.openapi_errors import document_errors
from app.session import _PRESET_NAME, REPLAY_PREFIX, Session, SessionError
from app.web_guard import OriginGuardMiddleware, WebGuard
from tracker import GROUPS, ParamError, Params

__all__ = ["create_api", "ApiError"]

STATIC_DIR = Path(__file__).resolve().parent.parent / "static"
_CONSOLE_PLACEHOLDER = "__OTELO_CONSOLE_URL__"
_EVENT_QUEUE = 256  # events buffered per SSE client (oldest dropped when full)
_SSE_KEEPALIVE_S = 15.0  # comment line sent when idle (also detects a vanished client)
_MJPEG_IDLE_S = 2.0  # while no frame comes, check this often whether the client left
_BOUNDARY = "frame"
_CAMERAS = ("dominant", "nondominant")
_CONTROL_DOC = "pause, resume, step (optional ?n=), reset, static-search"
_EVENT_KINDS = frozenset(
    {"frame", "params", "control", "source", "presets", "recording", "recordings", "review"}
)


class ApiError(Exception):
    """An HTTP error answered as ``{"detail": [{"field": ..., "message": ...}]}``."""

    def __init__(self, status: int, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.status = status
        self.field = field
        self.message = message


# --- JSON ------------------------------------------------------------------------------------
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


def _dumps(obj: Any) -> str:
    return json.dumps(_plain(obj), ensure_ascii=False, allow_nan=False, separators=(",", ":"))


class PlainJSONResponse(JSONResponse):
    """JSON response that accepts numpy values and writes non-finite floats as null."""

    def render(self, content: Any) -> bytes:
        return _dumps(content).encode("utf-8")


def _reply(content: Any, status: int = 200) -> PlainJSONResponse:
    return PlainJSONResponse(content, status_code=status)


def _error(status: int, field: str, message: str, headers: dict[str, str] | None = None):
    return PlainJSONResponse(
        {"detail": [{"field": field, "message": message}]}, status_code=status, headers=headers
    )


def _message(exc: ParamError | SessionError) -> str:
    """The message of a ParamError/SessionError without its ``field: `` prefix."""
    text = str(exc)
    prefix = f"{exc.field}: "
    return text[len(prefix) :] if text.startswith(prefix) else text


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
# Documented patterns only: the catalog and the session check them, with their own message.
RecordingId = Annotated[
    str,
    PathParam(
        description="a recording's id (its file name without .mcap)",
        json_schema_extra={"pattern": ID_PATTERN.pattern},
    ),
]
PresetName = Annotated[
    str,
    PathParam(description="a preset's name", json_schema_extra={"pattern": _PRESET_NAME.pattern}),
]
LayersQuery = Annotated[
    str | None, Query(description=f"comma-separated subset of {list(overlay.LAYERS)}")
]
FramesQuery = Annotated[int | None, Query(ge=1, description="stop after this many frames")]
MJPEG_FPS = 30.0
"""Default image rate of an MJPEG stream: a display's rate, whatever the engine's (above
25 so that a 25 fps camera's frames are each sent as they come, not up to a period later).
The console's view (``view=console``) is capped by the console's rendering rate instead."""
FpsQuery = Annotated[
    float | None,
    Query(gt=0, le=100, description=f"at most this many images per second (default {MJPEG_FPS:g})"),
]
ViewQuery = Annotated[
    Literal["console"] | None,
    Query(description="console: the console's own rendering (its overlay choices)"),
]
FramingQuery = Annotated[
    Literal["tools", "browser"] | None,
    Query(
        description="tools (default): each part with Content-Length and X-Frame; browser: "
        "each part's headers sent with the part before, so that an <img> shows each frame "
        "when it arrives rather than one frame later (always so with view=console)"
    ),
]
ScaleQuery = Annotated[
    int | None, Query(ge=1, le=4, description="integer up-scaling of the image (default 2)")
]


def _params_schema() -> dict[str, Any]:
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


def _model_doc(model: type[Any], description: str) -> dict[str, Any]:
    """The request body of a route that reads ``model`` (for /docs)."""
    return _body_doc(model.model_json_schema(), description)


def _body_doc(schema: dict[str, Any], description: str) -> dict[str, Any]:
    return {
        "requestBody": {
            "required": True,
            "description": description,
            "content": {"application/json": {"schema": schema}},
        }
    }


# --- session events into asyncio ---------------------------------------------------------------
class _Feed:
    """Session events handed to the running asyncio loop through a bounded queue.

    ``session.subscribe`` calls back from the engine thread (and from request threads); the
    callback only schedules a put on the loop, which drops the oldest item when full.
    """

    def __init__(self, session: Session, kinds: frozenset[str], maxsize: int) -> None:
        self._loop = asyncio.get_running_loop()
        self._queue: asyncio.Queue[tuple[str, Any]] = asyncio.Queue(maxsize)
        self._kinds = kinds
        self.dropped = 0
        self._unsubscribe: Callable[[], None] | None = session.subscribe(self._on_event)

    def _on_event(self, kind: str, payload: Any) -> None:
        if kind not in self._kinds:
            return
        try:
            self._loop.call_soon_threadsafe(self._put, (kind, payload))
        except RuntimeError:  # loop already closed: the client is gone
            pass

    def _put(self, item: tuple[str, Any]) -> None:
        if self._queue.full():
            self._queue.get_nowait()
            self.dropped += 1
        self._queue.put_nowait(item)

    async def get(self, timeout: float) -> tuple[str, Any] | None:
        """Next event, or None after ``timeout`` seconds without one."""
        try:
            return await asyncio.wait_for(self._queue.get(), timeout)
        except TimeoutError:
            return None

    def close(self) -> None:
        if self._unsubscribe is not None:
            self._unsubscribe()
            self._unsubscribe = None


def _frame_event(snap: Any) -> dict[str, Any]:
    """Small summary of a frame snapshot for the event stream (fields read, none computed)."""
    res = snap.result
    return {
        "frame": res.frame,
        "index": snap.frame.index,
        "t": res.t,
        "processed": res.processed,
        "motion": res.motion,
        "selected_id": res.selected_id,
        "tracked_id": res.tracked_id,
        "n_targets": len(res.targets),
        "reorientation": res.reorientation,
        "wall": snap.wall,
        "process_ms": snap.process_ms,
    }


def _sse(kind: str, data: Any, event_id: int) -> bytes:
    return f"id: {event_id}\nevent: {kind}\ndata: {_dumps(data)}\n\n".encode()


def _parse_layers(layers: str | None) -> tuple[str, ...]:
    if layers is None:
        return tuple(overlay.LAYERS)
    names = tuple(x.strip() for x in layers.split(",") if x.strip())
    bad = [x for x in names if x not in overlay.LAYERS]
    if bad:
        raise ApiError(
            422, "layers", f"unknown layer(s) {bad}; must be among {list(overlay.LAYERS)}"
        )
    return names


def _multipart(parts: AsyncIterator[bytes]) -> StreamingResponse:
    """An MJPEG response (multipart/x-mixed-replace) of ``parts``, never cached."""
    return StreamingResponse(
        parts,
        media_type=f"multipart/x-mixed-replace; boundary={_BOUNDARY}",
        headers={"Cache-Control": "no-cache, no-store", "X-Accel-Buffering": "no"},
    )


class _ImageCache:
    """The last JPEG per (camera, layers, scale): clients of one stream that ask for the
    same frame share one encoding (at full speed they rarely ask for the same frame: the
    console's own view, :class:`app.display.DisplayImages`, renders once for all)."""

    def __init__(self, session: Session) -> None:
        self._session = session
        self._lock = threading.Lock()
        self._last: dict[tuple[str, tuple[str, ...], int], tuple[Any, int, bytes]] = {}

    def jpeg(self, snap: Any, camera: str, layers: tuple[str, ...], scale: int) -> bytes:
        key = (camera, layers, scale)
        version = self._session.params_version
        with self._lock:
            hit = self._last.get(key)
            if hit is not None and hit[0] is snap and hit[1] == version:
                return hit[2]
            image = snap.frame.dominant if camera == "dominant" else snap.frame.nondominant
            rgb = overlay.render_view(
                image,
                snap.result,
                self._session.params,
                camera=camera,
                layers=layers,
                scale=scale,
                label=f"frame {snap.frame.index}",
            )
            data = overlay.to_jpeg(rgb)
            self._last[key] = (snap, version, data)
            return data


_OPEN = f"--{_BOUNDARY}\r\n".encode()
_NEXT = f"\r\n--{_BOUNDARY}\r\n".encode()
_LAST = f"\r\n--{_BOUNDARY}--\r\n".encode()
_NEXT_HEAD = b"Content-Type: image/jpeg\r\n\r\n"


def _part(jpeg: bytes, frame: int, last: bool = False) -> bytes:
    """One part for tools, with its length and frame number, closed by the next boundary at
    once (the stream opens with ``_OPEN``): a reader that splits at boundaries has the part
    without waiting for the next frame. Browsers: see :func:`_browser_part`."""
    head = f"Content-Type: image/jpeg\r\nX-Frame: {frame}\r\nContent-Length: {len(jpeg)}\r\n\r\n"
    return head.encode() + jpeg + (_LAST if last else _NEXT)


def _browser_part(jpeg: bytes, last: bool = False) -> bytes:
    """One part for a browser's ``<img>``: its headers went out with the part before, and it
    is closed by the next boundary *and the next part's headers* at once.

    Chromium (Blink's multipart image parser) shows part N only when it has parsed the
    headers of part N+1; closed by the boundary alone, every image stood one part late on
    the screen (a paused console showed the frame before the held one). The headers sent
    ahead cannot name the next part's length or frame, so this framing has neither: for
    tools, the plain streams keep ``Content-Length`` and ``X-Frame`` (see :func:`_part`).
    """
    return jpeg + (_LAST if last else _NEXT + _NEXT_HEAD)


async def _paced_parts(
    request: Request,
    frames: int | None,
    period: float,
    browser: bool,
    next_image: Callable[[float], Awaitable[tuple[bytes, int] | None]],
) -> AsyncIterator[bytes]:
    """The MJPEG body of one stream: ``next_image(timeout)`` gives (JPEG, frame) once
    there is a new one, or None after ``timeout`` s (the client is then checked for);
    at most one image per ``period`` s, ``frames`` in all (None: until the client goes),
    in :func:`_browser_part` or :func:`_part` framing."""
    sent, next_t = 0, 0.0
    yield _OPEN + (_NEXT_HEAD if browser else b"")
    while frames is None or sent < frames:
        wait = next_t - time.perf_counter()
        if wait > 0:
            await asyncio.sleep(wait)
        got = await next_image(_MJPEG_IDLE_S)
        if got is None:
            if await request.is_disconnected():
                break
            continue
        next_t = time.perf_counter() + period
        sent += 1
        jpeg, frame = got
        end = sent == frames
        yield _browser_part(jpeg, end) if browser else _part(jpeg, frame, end)


class _FrameWaiter:
    """Wakes an asyncio task when the session has a frame other than ``last``.

    The engine calls back on every frame; the callback does nothing (one attribute test)
    unless a task is waiting, so an idle or rate-capped stream costs the engine nothing
    per frame.
    """

    def __init__(self, session: Session) -> None:
        self._session = session
        self._loop = asyncio.get_running_loop()
        self._event: asyncio.Event | None = None
        self._unsubscribe: Callable[[], None] | None = session.subscribe(self._on_event)

    def _on_event(self, kind: str, payload: Any) -> None:
        event = self._event
        if event is None or kind != "frame":
            return
        self._event = None
        try:
            self._loop.call_soon_threadsafe(event.set)
        except RuntimeError:  # loop already closed: the client is gone
            pass

    async def wait(self, last: Any, timeout: float) -> bool:
        """Until a frame newer than ``last`` is there (True) or ``timeout`` s pass."""
        event = asyncio.Event()
        self._event = event
        snap = self._session.latest()
        if snap is not None and snap is not last:
            self._event = None
            return True
        try:
            await asyncio.wait_for(event.wait(), timeout)
            return True
        except TimeoutError:
            self._event = None
            return False

    def close(self) -> None:
        if self._unsubscribe is not None:
            self._unsubscribe()
            self._unsubscribe = None


# --- authentication --------------------------------------------------------------------------
_DOCS_ASSETS = "/docs-assets"


class _TokenGuard:
    """ASGI middleware: every HTTP request and WebSocket but ``GET /api/health`` needs the
    token, as ``Authorization: Bearer <token>``, ``?token=<token>`` or the console's cookie
    (:data:`app.console_proxy.COOKIE`, set when the console page is opened with the token).
    """

    def __init__(self, app: Any, token: str) -> None:
        self.app = app
        self._token = token.encode()

    def _allowed(self, scope: dict[str, Any]) -> bool:
        if scope.get("method") in ("GET", "HEAD") and (
            scope["path"] == "/api/health" or scope["path"].startswith(_DOCS_ASSETS + "/")
        ):
            return True  # liveness, and the public Swagger UI files
        for key, value in scope.get("headers", []):
            if key == b"authorization":
                scheme, _, given = value.partition(b" ")
                if scheme.lower() == b"bearer" and hmac.compare_digest(given.strip(), self._token):
                    return True
            if key == b"cookie":
                jar = SimpleCookie()
                jar.load(value.decode("latin-1"))
                given = jar.get(COOKIE)
                if given is not None and hmac.compare_digest(given.value.encode(), self._token):
                    return True
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        return any(hmac.compare_digest(v.encode(), self._token) for v in query.get("token", []))

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket") or self._allowed(scope):
            await self.app(scope, receive, send)
            return
        if scope["type"] == "websocket":
            await receive()  # websocket.connect
            await send({"type": "websocket.close", "code": 1008})
            return
        response = _error(
            401,
            "token",
            "missing or wrong token: send 'Authorization: Bearer <token>' or '?token=<token>'",
            headers={"WWW-Authenticate": "Bearer"},
        )
        await response(scope, receive, send)


# --- the app ---------------------------------------------------------------------------------
def create_api(
    session: Session,
    *,
    token: str | None = None,
    console_url: str | None = None,
    display: DisplayImages | None = None,
    console_port: int | None = None,
    hosts: Collection[str] | None = None,
) -> FastAPI:
    """The HTTP API of ``session``.

    Parameters
    ----------
    session : Session
        The live session every route reads and changes (not started or stopped here).
    token : str, optional
        If set, every route but ``GET /api/health`` needs it (401 otherwise).
    console_url : str, optional
        Address of the console, linked from the page at ``/``; its origin may call the API
        from the browser (CORS: the console's image panel streams and takes clicks here).
    display : DisplayImages, optional
        The console's rendered pair, streamed by ``/api/stream/{camera}.mjpg?view=console``.
    console_port : int, optional
        With a token: the loopback port of the viser console, served behind the token at
        ``/console/`` (:mod:`app.console_proxy`).
    hosts : collection of str, optional
        The names the ``Host`` header may carry (400 otherwise: no DNS rebinding);
        :func:`app.server.start_servers` gives :func:`app.web_guard.allowed_hosts`. None:
        any (in-process clients). Whatever ``hosts``, a state-changing request or a
        WebSocket from a foreign ``Origin`` gets 403 (:mod:`app.web_guard`).
    """
    app = FastAPI(
        title="Otelo API",
        version="0.1.0",
        description=(
            "Live session of the attention-driven binocular tracker: state, parameters, "
            "presets, run control, top-down attention, metrics, MJPEG streams and events. "
            "Errors: `{detail: [{field, message}]}`."
            + (" Authentication: `Authorization: Bearer <token>` or `?token=`." if token else "")
        ),
        docs_url=None,
        redoc_url=None,
        default_response_class=PlainJSONResponse,
    )

    # --- errors ------------------------------------------------------------------------------
    @app.exception_handler(ApiError)
    async def _api_error(_: Request, exc: ApiError) -> Response:
        return _error(exc.status, exc.field, exc.message)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException) -> Response:
        field = {404: "path", 405: "method"}.get(exc.status_code, "request")
        headers = dict(exc.headers or {})
        if exc.status_code == 405:  # every method of the path, not only its first route's
            headers["Allow"] = ", ".join(_path_methods(app, request.scope))
        return _error(exc.status_code, field, str(exc.detail), headers=headers)

    @app.exception_handler(bodies.BodyError)
    async def _body_error(_: Request, exc: bodies.BodyError) -> Response:
        return _error(exc.status, exc.field, exc.message)

    @app.exception_handler(ParamError)
    async def _param_error(_: Request, exc: ParamError) -> Response:
        return _error(422, exc.field, _message(exc))

    @app.exception_handler(SessionError)
    async def _session_error(_: Request, exc: SessionError) -> Response:
        return _error(422, exc.field, _message(exc))

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_: Request, exc: RequestValidationError) -> Response:
        detail = []
        for err in exc.errors():
            names = [str(x) for x in err.get("loc", ()) if x not in ("query", "path", "body")]
            field = names[-1] if names else "request"
            detail.append({"field": field, "message": f"{err.get('msg', 'invalid')}"})
        return PlainJSONResponse({"detail": detail}, status_code=422)

    # --- docs --------------------------------------------------------------------------------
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
            swagger_js_url=f"{_DOCS_ASSETS}/swagger-ui-bundle.js",
            swagger_css_url=f"{_DOCS_ASSETS}/swagger-ui.css",
            swagger_favicon_url=f"{_DOCS_ASSETS}/favicon-32x32.png",
        )

    # Swagger UI's files come from the swagger-ui-bundle package: /docs works offline.
    app.mount(_DOCS_ASSETS, StaticFiles(directory=str(swagger_ui_path)), name="docs-assets")

    # --- page --------------------------------------------------------------------------------
    @app.get("/", include_in_schema=False)
    def index() -> HTMLResponse:
        path = STATIC_DIR / "index.html"
        if not path.is_file():
            raise ApiError(404, "page", f"{path} is missing")
        text = path.read_text(encoding="utf-8")
        text = text.replace(_CONSOLE_PLACEHOLDER, html.escape(console_url or "", quote=True))
        return HTMLResponse(text, headers={"Cache-Control": "no-cache"})

    # --- state -------------------------------------------------------------------------------
    @app.get("/api/health", tags=["state"], summary="Liveness and the basic run state")
    def health() -> Response:
        ctl = session.control_state()
        return _reply(
            {
                "status": "ok",
                "source": session.source,
                "frame": session.frames_done,
                "paused": ctl["paused"],
            }
        )

    @app.get("/api/state", tags=["state"], summary="The latest frame's result")
    def state() -> Response:
        """Targets with their terms of eq. 11, selection, motion, head and encoder counts."""
        return _reply(session.state_dict())

    @app.get("/api/metrics", tags=["state"], summary="Per-target table, rates, ms per stage")
    def metrics() -> Response:
        return _reply(session.metrics_dict())

    # --- parameters ----------------------------------------------------------------------------
    def params_reply(p: Params) -> Response:
        return _reply({"params": p.to_dict(), "version": session.params_version})

    def need_fields(body: dict[str, Any]) -> None:
        if not body:
            raise ApiError(422, "body", "no parameter fields given")

    @app.get("/api/params", tags=["params"], summary="Parameters with their metadata")
    def get_params() -> Response:
        return _reply(
            {
                "params": session.params.to_dict(),
                "version": session.params_version,
                "fields": [f.as_dict() for f in Params.fields_info()],
                "groups": GROUPS,
            }
        )

    params_doc = _params_schema()

    @app.put(
        "/api/params",
        tags=["params"],
        summary="Replace the whole parameter set (missing fields: defaults)",
        openapi_extra=_body_doc(params_doc, "The full parameter object"),
    )
    def put_params(body: JsonObject) -> Response:
        need_fields(body)
        return params_reply(session.set_params(body, replace=True))

    @app.patch(
        "/api/params",
        tags=["params"],
        summary="Change some parameters (all or nothing)",
        openapi_extra=_body_doc(params_doc, "Some parameter fields"),
    )
    def patch_params(body: JsonObject) -> Response:
        need_fields(body)
        return params_reply(session.set_params(body))

    @app.post("/api/params/reset", tags=["params"], summary="Back to the paper's values")
    def reset_params(
        group: Annotated[
            str | None,
            Query(description=f"one of {list(GROUPS)}", json_schema_extra={"enum": list(GROUPS)}),
        ] = None,
    ) -> Response:
        return params_reply(session.reset_params(group))

    # --- presets -------------------------------------------------------------------------------
    @app.get("/api/presets", tags=["params"], summary="Names of the saved presets")
    def list_presets() -> Response:
        return _reply({"presets": session.list_presets()})

    @app.post("/api/presets/{name}", tags=["params"], summary="Save the current parameters")
    def save_preset(name: PresetName) -> Response:
        session.save_preset(name)
        return _reply({"name": name, "presets": session.list_presets()})

    @app.post("/api/presets/{name}/load", tags=["params"], summary="Load a saved preset")
    def load_preset(name: PresetName) -> Response:
        try:
            p = session.load_preset(name)
        except SessionError as exc:
            status = 404 if name not in session.list_presets() else 422
            raise ApiError(status, exc.field, _message(exc)) from exc
        return params_reply(p)

    # --- control -------------------------------------------------------------------------------
    actions: dict[str, Callable[[int], None]] = {
        "pause": lambda n: session.pause(),
        "resume": lambda n: session.resume(),
        "step": lambda n: session.step(n),
        "reset": lambda n: session.reset(),
        "static-search": lambda n: session.static_search(),
    }

    @app.post(
        "/api/control/{action}",
        tags=["control"],
        summary="Run control: " + _CONTROL_DOC,
    )
    def control(
        action: str,
        n: Annotated[int, Query(ge=1, le=10000, description="frames, for step")] = 1,
    ) -> Response:
        fn = actions.get(action)
        if fn is None:
            raise ApiError(404, "action", f"must be one of {list(actions)}; got {action!r}")
        fn(n)
        return _reply(session.control_state())

    @app.post("/api/attend/{target_id}", tags=["control"], summary="Attend to a target")
    def attend(target_id: int) -> Response:
        """Top-down attention to a target of the latest frame (422 if it is not there)."""
        session.attend(target_id)
        return _reply(session.control_state())

    @app.post(
        "/api/attend-at",
        tags=["control"],
        summary="Attend to the target at a pixel of the dominant image",
    )
    def attend_at(
        x: Annotated[float, Query(description="column, source pixels (0 = left)")],
        y: Annotated[float, Query(description="row, source pixels (0 = top)")],
    ) -> Response:
        """The target whose box holds (x, y), or whose centroid is within 8 px; 422 if
        none (the click of the console's dominant image)."""
        tid = session.attend_at(x, y)
        return _reply({**session.control_state(), "target_id": tid})

    @app.delete("/api/attend", tags=["control"], summary="Release top-down attention")
    def release() -> Response:
        session.attend(None)
        return _reply(session.control_state())

    catalog = session.catalog

    # --- sources -------------------------------------------------------------------------------
    @app.get("/api/sources", tags=["control"], summary="Sources and the current one")
    def sources() -> Response:
        """The live sources, then ``replay:<path>`` for each readable recording."""
        return _reply({"sources": session.sources(), "current": session.source})

    @app.get("/api/source", tags=["control"], summary="The current source and its status")
    def source_status() -> Response:
        """Cameras: per camera ok/failed, message, frames, drops, last frame age, and the
        pairing skew; other sources: ``status`` is null. ``head``: the head driver's status
        (null for a simulated head). ``ok`` is false if either reports a fault."""
        src = getattr(session.runner, "source", None)
        status = getattr(src, "status", None)
        body = status() if callable(status) else None
        head = session.head_status()
        ok = all(x is None or bool(x.get("ok", True)) for x in (body, head))
        return _reply({"source": session.source, "ok": ok, "status": body, "head": head})

    @app.post(
        "/api/source",
        tags=["control"],
        summary="Switch source (the tracker starts afresh, parameters kept)",
        openapi_extra=_model_doc(bodies.SourceBody, 'e.g. {"source": "sim:A"}'),
    )
    def set_source(body: JsonObject) -> Response:
        """``replay:`` opens only recordings of the recordings folder (422 ``source``)."""
        src = bodies.validate(bodies.SourceBody, body).source
        if src.startswith(REPLAY_PREFIX):
            spec = src[len(REPLAY_PREFIX) :].strip()
            if spec:
                src = REPLAY_PREFIX + str(catalog_call(lambda: catalog.replay_path(spec)))
        session.set_source(src)
        return _reply(session.control_state())

    # --- review of a recording -------------------------------------------------------------------
    @app.get("/api/review", tags=["review"], summary="The review's timeline")
    def review_state() -> Response:
        """mode, frame, n_frames, playing, speed, loop, shown, busy, ... (422 if the source
        is not a recording)."""
        return _reply(session.review_state())

    @app.get(
        "/api/review/compare",
        tags=["review"],
        summary="Re-run the recording under the recorded and the current parameters",
    )
    def review_compare() -> Response:
        """app.report.compare: frames where selection, tracking or motion differ, and both
        runs' reorientations and per-target lock-on tables (a: recorded, b: current)."""
        return _reply(session.review_compare())

    review_actions: dict[str, Callable[[dict[str, Any]], dict[str, Any]]] = {
        "seek": lambda b: session.review_seek(b["frame"]),
        "play": lambda b: session.review_play(),
        "pause": lambda b: session.review_pause(),
        "step": lambda b: session.review_step(b.get("n", 1)),
        "speed": lambda b: session.review_speed(b["speed"]),
        "loop": lambda b: session.review_loop(b["loop"]),
        "mode": lambda b: session.review_mode(b["mode"]),
    }

    def review_route(action: str, model: type[Any]) -> None:
        def review_action(body: OptionalJsonObject) -> Response:
            fields = bodies.validate(model, body).model_dump(exclude_unset=True)
            return _reply(review_actions[action](fields))

        doc = {**_model_doc(model, f"{action}: {model.__doc__ or 'JSON body'}")}
        doc["requestBody"]["required"] = False
        app.post(
            f"/api/review/{action}",
            tags=["review"],
            summary=f"Timeline: {action}",
            openapi_extra=doc,
            name=f"review_{action}",
        )(review_action)

    for review_name, review_model in bodies.REVIEW_BODIES.items():
        review_route(review_name, review_model)

    # --- streams -------------------------------------------------------------------------------
    images = _ImageCache(session)

    async def mjpeg(
        request: Request,
        camera: str,
        layers: str | None,
        frames: int | None,
        fps: float | None,
        scale: int | None,
        view: str | None,
        framing: str | None,
    ) -> StreamingResponse:
        chosen = _parse_layers(layers)
        period = 1.0 / (fps or MJPEG_FPS)
        console_period = 1.0 / fps if fps else 0.0
        zoom = scale or 2
        if view is not None:
            if display is None:
                raise ApiError(422, "view", "no console is running: omit view")
            for name, value in (("layers", layers), ("scale", scale), ("framing", framing)):
                if value is not None:
                    raise ApiError(422, name, "not with view=console (the console's choice)")
            seq = 0

            async def published(timeout: float) -> tuple[bytes, int] | None:
                nonlocal seq
                item = await display.next_after(seq, timeout)
                if item is None:
                    return None
                seq = item.seq
                return item.jpeg(camera), item.frame

            return _multipart(_paced_parts(request, frames, console_period, True, published))

        async def parts() -> AsyncIterator[bytes]:
            waiter = _FrameWaiter(session)
            last = None

            async def rendered(timeout: float) -> tuple[bytes, int] | None:
                nonlocal last
                snap = session.latest()
                if snap is None or snap is last:
                    if not await waiter.wait(last, timeout):
                        return None
                    snap = session.latest()
                    if snap is None or snap is last:  # reset meanwhile
                        return None
                last = snap
                jpeg = await asyncio.to_thread(images.jpeg, snap, camera, chosen, zoom)
                return jpeg, snap.frame.index

            try:
                async for part in _paced_parts(
                    request, frames, period, framing == "browser", rendered
                ):
                    yield part
            finally:
                waiter.close()

        return _multipart(parts())

    def stream_route(camera: str, label: str) -> None:
        async def stream(
            request: Request,
            layers: LayersQuery = None,
            frames: FramesQuery = None,
            fps: FpsQuery = None,
            scale: ScaleQuery = None,
            view: ViewQuery = None,
            framing: FramingQuery = None,
        ) -> StreamingResponse:
            return await mjpeg(request, camera, layers, frames, fps, scale, view, framing)

        app.get(
            f"/api/stream/{camera}.mjpg",
            tags=["streams"],
            summary=f"MJPEG of the {label} camera with overlays",
            response_class=StreamingResponse,
            name=f"stream_{camera}",
        )(stream)

    stream_route("dominant", "dominant (left)")
    stream_route("nondominant", "non-dominant (right)")

    @app.get(
        "/api/events",
        tags=["streams"],
        summary="Server-Sent Events: hello, then frame / params / control / source / presets",
        response_class=StreamingResponse,
    )
    async def events(
        request: Request,
        limit: Annotated[
            int | None, Query(ge=1, description="end after this many events (after hello)")
        ] = None,
    ) -> StreamingResponse:
        async def stream() -> AsyncIterator[bytes]:
            feed = _Feed(session, _EVENT_KINDS, maxsize=_EVENT_QUEUE)
            try:
                hello = {
                    **session.control_state(),
                    "params_version": session.params_version,
                }
                yield b"retry: 2000\n\n" + _sse("hello", hello, 0)
                sent = 0
                while limit is None or sent < limit:
                    item = await feed.get(_SSE_KEEPALIVE_S)
                    if item is None:
                        yield b": keepalive\n\n"
                        continue
                    kind, payload = item
                    data = _frame_event(payload) if kind == "frame" else payload
                    sent += 1
                    yield _sse(kind, data, sent)
            finally:
                feed.close()

        return StreamingResponse(
            stream(),
            media_type="text/event-stream",
            headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
        )

    # --- recordings (issue: recordings) ------------------------------------------------------
    def catalog_call(fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except CatalogError as exc:
            raise ApiError(exc.status, exc.field, _message(exc)) from None

    @app.get("/api/recording", tags=["recordings"], summary="Is the session recording?")
    def recording_state() -> Response:
        return _reply(session.recording_state())

    @app.post("/api/recording/start", tags=["recordings"], summary="Start recording to MCAP")
    def recording_start() -> Response:
        return _reply(session.start_recording())

    @app.post("/api/recording/stop", tags=["recordings"], summary="Finish the recording")
    def recording_stop() -> Response:
        return _reply(session.stop_recording())

    @app.get("/api/recordings", tags=["recordings"], summary="The recordings folder")
    def recordings() -> Response:
        """Each recording: id, name, time, duration, frames, source, size; ``skipped``:
        the entries that are no recording (a directory, a broken link, ...) and why."""
        return _reply(
            {
                "folder": str(catalog.folder),
                "recordings": catalog.list(),
                "skipped": catalog.skipped(),
            }
        )

    @app.get("/api/recordings/{rec_id}", tags=["recordings"], summary="One recording")
    def recording_info(rec_id: RecordingId) -> Response:
        return _reply(catalog_call(lambda: catalog.describe(rec_id)))

    @app.get("/api/recordings/{rec_id}/download", tags=["recordings"], summary="The MCAP file")
    def recording_download(rec_id: RecordingId) -> Response:
        path = catalog_call(lambda: catalog.path(rec_id))
        return FileResponse(path, media_type="application/octet-stream", filename=path.name)

    @app.delete("/api/recordings/{rec_id}", tags=["recordings"], summary="Delete a recording")
    def recording_delete(rec_id: RecordingId) -> Response:
        catalog_call(lambda: session.delete_recording(rec_id))
        return _reply({"deleted": rec_id})

    @app.post(
        "/api/recordings/{rec_id}/rename",
        tags=["recordings"],
        summary="Rename a recording",
        openapi_extra=_model_doc(bodies.RenameBody, 'e.g. {"name": "first run"}'),
    )
    def recording_rename(rec_id: RecordingId, body: JsonObject) -> Response:
        name = bodies.validate(bodies.RenameBody, body).name
        return _reply(catalog_call(lambda: session.rename_recording(rec_id, name)))

    # --- head (real drivers) -----------------------------------------------------------------
    def need_head() -> Any:
        head = getattr(session, "head", None)
        if head is None or not hasattr(head, "estop"):
            raise ApiError(404, "head", "no head driver in this session (start with --head)")
        return head

    @app.get("/api/head", tags=["head"], summary="Head driver status (limits, faults, e-stop)")
    def head_status() -> Response:
        return _reply(need_head().status())

    @app.post("/api/head/stop", tags=["head"], summary="Emergency stop: halt all axes, latch")
    def head_stop() -> Response:
        head = need_head()
        head.estop()
        return _reply(head.status())

    @app.post("/api/head/release", tags=["head"], summary="Release the emergency stop")
    def head_release() -> Response:
        head = need_head()
        head.release()
        return _reply(head.status())

    if token and console_port:
        mount_console_proxy(app, console_port, token)
    if token:
        app.add_middleware(_TokenGuard, token=token)
    if console_url:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=_console_origins(console_url),
            allow_methods=["GET", "POST", "PUT", "PATCH", "DELETE"],
            allow_headers=["Authorization", "Content-Type"],
        )
    guard = WebGuard(
        hosts=frozenset(h.lower() for h in hosts) if hosts is not None else None,
        origins=frozenset(_console_origins(console_url)) if console_url else frozenset(),
    )
    app.add_middleware(OriginGuardMiddleware, guard=guard)  # outermost: before the token
    return app


def _path_methods(app: FastAPI, scope: dict[str, Any]) -> list[str]:
    """The methods the routes of the request's path take (the ``Allow`` of a 405)."""
    methods: set[str] = set()
    for route in app.routes:
        match, _ = route.matches(scope)
        if match != Match.NONE:
            methods |= getattr(route, "methods", None) or set()
    return sorted(methods)


def _console_origins(console_url: str) -> list[str]:
    """The console's origin, also spelt with localhost / 127.0.0.1 for a loopback console."""
    u = urlsplit(console_url)
    out = [f"{u.scheme}://{u.netloc}"]
    if u.hostname in ("127.0.0.1", "localhost") and u.port:
        out += [f"{u.scheme}://{h}:{u.port}" for h in ("127.0.0.1", "localhost")]
    return sorted(set(out))
