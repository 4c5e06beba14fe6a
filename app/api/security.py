"""Who may call the API: the token, the console's origin (CORS) and the web guard.

Layers, outermost first: :class:`app.web_guard.OriginGuardMiddleware` (foreign ``Host``:
400; a change or WebSocket from a foreign ``Origin``: 403), CORS for the console's origin,
then :class:`TokenGuard` (401 without the token). With a token the viser console is served
behind it at ``/console/`` (:mod:`app.console_proxy`).
"""

from __future__ import annotations

import hmac
from collections.abc import Collection
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qs, urlsplit

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware

from app.console_proxy import COOKIE, mount_console_proxy
from app.web_guard import OriginGuardMiddleware, WebGuard

from .docs import DOCS_ASSETS
from .responses import error

__all__ = ["TokenGuard", "console_origins", "install_security"]


class TokenGuard:
    """ASGI middleware: every HTTP request and WebSocket but ``GET /api/health`` needs the
    token, as ``Authorization: Bearer <token>``, ``?token=<token>`` or the console's cookie
    (:data:`app.console_proxy.COOKIE`, set when the console page is opened with the token).
    """

    def __init__(self, app: Any, token: str) -> None:
        self.app = app
        self._token = token.encode()

    def _allowed(self, scope: dict[str, Any]) -> bool:
        if scope.get("method") in ("GET", "HEAD") and (
            scope["path"] == "/api/health" or scope["path"].startswith(DOCS_ASSETS + "/")
        ):
            return True  # liveness, and the public Swagger UI files
        for key, value in scope.get("headers", []):
            if key == b"authorization" and self._bearer(value):
                return True
            if key == b"cookie" and self._cookie(value):
                return True
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        return any(hmac.compare_digest(v.encode(), self._token) for v in query.get("token", []))

    def _bearer(self, value: bytes) -> bool:
        scheme, _, given = value.partition(b" ")
        return scheme.lower() == b"bearer" and hmac.compare_digest(given.strip(), self._token)

    def _cookie(self, value: bytes) -> bool:
        jar: SimpleCookie = SimpleCookie()
        jar.load(value.decode("latin-1"))
        given = jar.get(COOKIE)
        return given is not None and hmac.compare_digest(given.value.encode(), self._token)

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket") or self._allowed(scope):
            await self.app(scope, receive, send)
            return
        if scope["type"] == "websocket":
            await receive()  # websocket.connect
            await send({"type": "websocket.close", "code": 1008})
            return
        response = error(
            401,
            "token",
            "missing or wrong token: send 'Authorization: Bearer <token>' or '?token=<token>'",
            headers={"WWW-Authenticate": "Bearer"},
        )
        await response(scope, receive, send)


def console_origins(console_url: str) -> list[str]:
    """The console's origin, also spelt with localhost / 127.0.0.1 for a loopback console."""
    u = urlsplit(console_url)
    out = [f"{u.scheme}://{u.netloc}"]
    if u.hostname in ("127.0.0.1", "localhost") and u.port:
        out += [f"{u.scheme}://{h}:{u.port}" for h in ("127.0.0.1", "localhost")]
    return sorted(set(out))


def install_security(
    app: FastAPI,
    *,
    token: str | None,
    console_url: str | None,
    console_port: int | None,
    hosts: Collection[str] | None,
) -> None:
    """Add the console proxy (with a token) and the guards; call after every route.

    Parameters are those of :func:`app.api.create_api`.
    """
    if token and console_port:
        mount_console_proxy(app, console_port, token)
    if token:
        app.add_middleware(TokenGuard, token=token)
    if console_url:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=console_origins(console_url),
            allow_methods=["GET", "POST", "PUT", "PATCH", "DELETE"],
            allow_headers=["Authorization", "Content-Type"],
        )
    guard = WebGuard(
        hosts=frozenset(h.lower() for h in hosts) if hosts is not None else None,
        origins=frozenset(console_origins(console_url)) if console_url else frozenset(),
    )
    app.add_middleware(OriginGuardMiddleware, guard=guard)  # outermost: before the token
