"""The viser console behind the API's token: ``/console/`` on the API port.

viser has no authentication, so with a token (``--token``; required for a non-loopback
``--host``) the viser server itself listens on 127.0.0.1 only and the API serves it at
``http://HOST:API_PORT/console/?token=T``: the page and its files through HTTP, its
WebSocket (``/console``, the address the viser client derives from the page's) through a
relay. The first request carries the token in the query; the reply sets it as an
HttpOnly, SameSite=Strict cookie, which the browser then sends with the WebSocket
handshake and the files (the viser client drops the page's query when it connects).
The token itself is checked by the API's guard (:class:`app.api.security.TokenGuard`).
"""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any

import httpx
from fastapi import FastAPI, Request, WebSocket
from fastapi.responses import RedirectResponse, Response
from starlette.websockets import WebSocketDisconnect

__all__ = ["COOKIE", "mount_console_proxy"]

COOKIE = "otelo_token"
_HOP = {"connection", "keep-alive", "transfer-encoding", "content-encoding", "content-length"}


def mount_console_proxy(app: FastAPI, console_port: int, token: str) -> None:
    """Serve the viser console of ``127.0.0.1:console_port`` at ``/console/``."""
    base = f"http://127.0.0.1:{int(console_port)}"

    @app.get("/console", include_in_schema=False)
    def console_root(request: Request) -> Response:
        query = f"?{request.url.query}" if request.url.query else ""
        return RedirectResponse(f"/console/{query}")

    @app.get("/console/{path:path}", include_in_schema=False)
    async def console_files(path: str, request: Request) -> Response:
        async with httpx.AsyncClient(timeout=30.0) as client:
            up = await client.get(f"{base}/{path}")
        headers = {k: v for k, v in up.headers.items() if k.lower() not in _HOP}
        out = Response(up.content, status_code=up.status_code, headers=headers)
        if request.query_params.get("token"):
            out.set_cookie(COOKIE, token, httponly=True, samesite="strict", path="/")
        return out

    @app.websocket("/console")
    async def console_socket(websocket: WebSocket) -> None:
        import websockets

        offered = list(websocket.scope.get("subprotocols", []))
        try:
            upstream = await websockets.connect(
                base.replace("http://", "ws://"),
                subprotocols=offered or None,
                max_size=None,
                compression=None,
            )
        except OSError:
            await websocket.close(code=1011)
            return
        await websocket.accept(subprotocol=upstream.subprotocol)

        async def to_viser() -> None:
            while True:
                msg = await websocket.receive()
                if msg["type"] == "websocket.disconnect":
                    return
                data: Any = msg.get("bytes")
                await upstream.send(data if data is not None else msg.get("text", ""))

        async def to_browser() -> None:
            async for data in upstream:
                if isinstance(data, bytes):
                    await websocket.send_bytes(data)
                else:
                    await websocket.send_text(data)

        tasks = [asyncio.ensure_future(to_viser()), asyncio.ensure_future(to_browser())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for t in tasks:
                t.cancel()
            await upstream.close()
            with contextlib.suppress(RuntimeError, WebSocketDisconnect):
                await websocket.close()
