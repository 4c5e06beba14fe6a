"""``/api/stream/{dominant,nondominant}.mjpg`` (MJPEG with overlays) and ``/api/events`` (SSE).

Both end when the client goes. Images are drawn by :mod:`app.render` (or, with
``?view=console``, taken from the console's own rendering, :class:`app.display.DisplayImages`).
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Annotated, Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import StreamingResponse

from app.display import DisplayImages
from app.render import OVERLAYS
from app.session import Session

from ..deps import ContextDep, SessionDep
from ..responses import ApiError, PlainJSONResponse
from ..streaming import (
    MJPEG_FPS,
    EventFeed,
    FrameWaiter,
    ImageCache,
    frame_event,
    multipart,
    paced_parts,
    sse,
)

router = APIRouter(tags=["streams"], default_response_class=PlainJSONResponse)

_EVENT_QUEUE = 256  # events buffered per SSE client (oldest dropped when full)
_SSE_KEEPALIVE_S = 15.0  # comment line sent when idle (also detects a vanished client)
_EVENT_KINDS = frozenset(
    {"frame", "params", "control", "source", "presets", "recording", "recordings", "review"}
    | {"tune"}  # app.tune.service: a study's trials as they finish
)

LayersQuery = Annotated[
    str | None, Query(description=f"comma-separated subset of {list(OVERLAYS.names())}")
]
FramesQuery = Annotated[int | None, Query(ge=1, description="stop after this many frames")]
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


def _parse_layers(layers: str | None) -> tuple[str, ...]:
    if layers is None:
        return OVERLAYS.names()
    names = tuple(x.strip() for x in layers.split(",") if x.strip())
    bad = OVERLAYS.unknown(names)
    if bad:
        raise ApiError(
            422, "layers", f"unknown layer(s) {bad}; must be among {list(OVERLAYS.names())}"
        )
    return names


def _console_view(
    request: Request,
    display: DisplayImages | None,
    camera: str,
    frames: int | None,
    fps: float | None,
    given: dict[str, object],
) -> StreamingResponse:
    """The console's own rendering of ``camera``, at most ``fps`` images per second."""
    if display is None:
        raise ApiError(422, "view", "no console is running: omit view")
    for name, value in given.items():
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

    period = 1.0 / fps if fps else 0.0
    return multipart(paced_parts(request, frames, period, True, published))


async def _rendered_parts(
    request: Request,
    session: Session,
    images: ImageCache,
    camera: str,
    layers: tuple[str, ...],
    zoom: int,
    frames: int | None,
    period: float,
    browser: bool,
) -> AsyncIterator[bytes]:
    """The session's frames of ``camera`` drawn with ``layers``, one JPEG per new frame."""
    waiter = FrameWaiter(session)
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
        jpeg = await asyncio.to_thread(images.jpeg, snap, camera, layers, zoom)
        return jpeg, snap.frame.index

    try:
        async for chunk in paced_parts(request, frames, period, browser, rendered):
            yield chunk
    finally:
        waiter.close()


def _add_stream(camera: str, label: str) -> None:
    """``GET /api/stream/<camera>.mjpg``."""

    async def stream(
        request: Request,
        ctx: ContextDep,
        layers: LayersQuery = None,
        frames: FramesQuery = None,
        fps: FpsQuery = None,
        scale: ScaleQuery = None,
        view: ViewQuery = None,
        framing: FramingQuery = None,
    ) -> StreamingResponse:
        chosen = _parse_layers(layers)
        if view is not None:
            given = {"layers": layers, "scale": scale, "framing": framing}
            return _console_view(request, ctx.display, camera, frames, fps, given)
        period = 1.0 / (fps or MJPEG_FPS)
        browser = framing == "browser"
        parts = _rendered_parts(
            request, ctx.session, ctx.images, camera, chosen, scale or 2, frames, period, browser
        )
        return multipart(parts)

    router.get(
        f"/api/stream/{camera}.mjpg",
        summary=f"MJPEG of the {label} camera with overlays",
        response_class=StreamingResponse,
        name=f"stream_{camera}",
    )(stream)


_add_stream("dominant", "dominant (left)")
_add_stream("nondominant", "non-dominant (right)")


@router.get(
    "/api/events",
    summary="Server-Sent Events: hello, then frame / params / control / source / presets",
    response_class=StreamingResponse,
)
async def events(
    request: Request,
    session: SessionDep,
    limit: Annotated[
        int | None, Query(ge=1, description="end after this many events (after hello)")
    ] = None,
) -> StreamingResponse:
    async def stream() -> AsyncIterator[bytes]:
        feed = EventFeed(session, _EVENT_KINDS, maxsize=_EVENT_QUEUE)
        try:
            hello = {**session.control_state(), "params_version": session.params_version}
            yield b"retry: 2000\n\n" + sse("hello", hello, 0)
            sent = 0
            while limit is None or sent < limit:
                item = await feed.get(_SSE_KEEPALIVE_S)
                if item is None:
                    yield b": keepalive\n\n"
                    continue
                kind, payload = item
                data = frame_event(payload) if kind == "frame" else payload
                sent += 1
                yield sse(kind, data, sent)
        finally:
            feed.close()

    return StreamingResponse(
        stream(),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )
