"""Origin and Host checks for the console's two web servers (the API and viser).

A web page the operator opens in the same browser must not drive the console, and a page
of another site must not reach it by DNS rebinding. Two rules, for both servers:

* **Host**: the ``Host`` header names this console (loopback names, the ``--host`` given,
  this machine's names when bound to a wildcard address, and ``OTELO_ALLOWED_HOSTS``);
  any other name gets 400 (a rebinding page's requests carry its own name).
* **Origin**: a state-changing request (POST, PUT, PATCH, DELETE) and every WebSocket
  handshake must come from the console's own origins: the request's own
  (``http://<Host>``) or the viser console's (it calls the API on the other port). A
  foreign ``Origin`` (``null`` included), or no ``Origin`` with a browser's
  ``Sec-Fetch-Site: cross-site`` or ``same-site``, gets 403 and reaches no route. Requests
  without either header (curl, scripts) pass: a browser always sends ``Origin`` with
  these methods and with a WebSocket.

:class:`WebGuard` holds the rules; :class:`OriginGuardMiddleware` applies them to the API
(ASGI) and :func:`guard_viser` to viser's WebSocket server, whose handshake offers no hook
of its own (see its docstring).
"""

from __future__ import annotations

import os
import socket
import threading
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

__all__ = [
    "LOOPBACK_NAMES",
    "UNSAFE_METHODS",
    "Refusal",
    "WebGuard",
    "OriginGuardMiddleware",
    "allowed_hosts",
    "guard_viser",
    "unguard_viser",
]

LOOPBACK_NAMES = frozenset({"127.0.0.1", "localhost", "::1"})
UNSAFE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
_BROWSER_FOREIGN = frozenset({"cross-site", "same-site"})  # Sec-Fetch-Site values refused
ENV_HOSTS = "OTELO_ALLOWED_HOSTS"


@dataclass(frozen=True)
class Refusal:
    """Why a request is refused: HTTP ``status``, the header (``field``) and a message."""

    status: int
    field: str
    message: str


def _hostname(host: str) -> str | None:
    """The lower-case name of a ``Host`` header value (``[::1]:8081`` -> ``::1``), or None
    if it does not parse (bad port, empty)."""
    try:
        parts = urlsplit("//" + host)
        _ = parts.port  # raises ValueError for a port that is not a number in range
    except ValueError:
        return None
    return parts.hostname or None


@dataclass(frozen=True)
class WebGuard:
    """The Host and Origin rules of one server.

    Parameters
    ----------
    hosts : frozenset of str or None
        Host names (lower case) the ``Host`` header may carry; None: any (an in-process
        client such as Starlette's ``TestClient``; :func:`app.server.start_servers`
        always gives the names).
    origins : frozenset of str
        Origins (``scheme://host:port``, lower case) allowed besides the request's own.
    """

    hosts: frozenset[str] | None = None
    origins: frozenset[str] = frozenset()

    def host_refusal(self, host: str | None) -> Refusal | None:
        """400 unless ``host`` (the ``Host`` header) names this server."""
        if self.hosts is None:
            return None
        name = _hostname(host or "")
        if name is None or name not in self.hosts:
            return Refusal(
                400,
                "Host",
                f"{host!r} is not a name of this console; allowed: {sorted(self.hosts)} "
                f"(add names with {ENV_HOSTS})",
            )
        return None

    def origin_refusal(
        self, origin: str | None, fetch_site: str | None, host: str | None, scheme: str
    ) -> Refusal | None:
        """403 unless the request comes from the console's own origins (see the module)."""
        if origin is None:
            if fetch_site is not None and fetch_site.lower() in _BROWSER_FOREIGN:
                return Refusal(
                    403,
                    "Origin",
                    f"a {fetch_site} request without Origin: only the console's own pages "
                    "may change it",
                )
            return None
        given = origin.strip().lower()
        # the request's own origin, in either scheme: behind a TLS proxy the server sees
        # http while the page is https, and the Host check has made the name ours
        netloc = (host or "").lower()
        own = {f"{s}://{netloc}" for s in ("http", "https")}
        if given in own or given in self.origins:
            return None
        return Refusal(
            403,
            "Origin",
            f"{origin!r} may not change this console; only its own pages may "
            f"({sorted({f'{scheme}://{netloc}', *self.origins})})",
        )

    def refusal(
        self, method: str | None, headers: Mapping[str, str], scheme: str = "http"
    ) -> Refusal | None:
        """The refusal of a request (``method`` None: a WebSocket handshake), or None.

        ``headers`` maps lower-case header names to values.
        """
        host = headers.get("host")
        refused = self.host_refusal(host)
        if refused is None and (method is None or method.upper() in UNSAFE_METHODS):
            refused = self.origin_refusal(
                headers.get("origin"), headers.get("sec-fetch-site"), host, scheme
            )
        return refused


def origins_of(hosts: Iterable[str], ports: Iterable[int], scheme: str = "http") -> frozenset[str]:
    """Every ``scheme://host:port`` of ``hosts`` x ``ports`` (IPv6 names bracketed)."""
    out = set()
    for h in hosts:
        name = f"[{h}]" if ":" in h else h
        out.update(f"{scheme}://{name.lower()}:{int(p)}" for p in ports)
    return frozenset(out)


def allowed_hosts(bind: str, extra: Iterable[str] = ()) -> frozenset[str]:
    """The Host names of a console bound to ``bind``.

    Loopback names, ``bind`` itself, this machine's name and addresses when ``bind`` is a
    wildcard address (``0.0.0.0``, ``::``), ``extra``, and the comma-separated names of
    the ``OTELO_ALLOWED_HOSTS`` environment variable.
    """
    names = set(LOOPBACK_NAMES)
    if bind in ("0.0.0.0", "::", ""):
        names.update(_machine_names())
    elif bind:
        names.add(bind.strip("[]"))
    names.update(extra)
    names.update(x.strip() for x in os.environ.get(ENV_HOSTS, "").split(","))
    return frozenset(n.lower() for n in names if n)


def _machine_names() -> set[str]:
    """This machine's host name, fully qualified name and the addresses they resolve to."""
    names = {socket.gethostname(), socket.getfqdn()}
    for name in list(names):
        try:
            infos = socket.getaddrinfo(name, None)
        except OSError:
            continue
        names.update(str(info[4][0]) for info in infos)
    return names


# --- the API (ASGI) ---------------------------------------------------------------------------
class OriginGuardMiddleware:
    """ASGI middleware applying a :class:`WebGuard` to every HTTP request and WebSocket.

    A refused request is answered ``{"detail": [{"field": <header>, "message": ...}]}``
    with its status; a refused WebSocket is closed (code 1008) before it is accepted, so
    the route never runs.
    """

    def __init__(self, app: Any, guard: WebGuard) -> None:
        self.app = app
        self.guard = guard

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        websocket = scope["type"] == "websocket"
        scheme = {"ws": "http", "wss": "https"}.get(scope.get("scheme", ""), scope.get("scheme"))
        refused = self.guard.refusal(
            None if websocket else scope.get("method"), headers, scheme or "http"
        )
        if refused is None:
            await self.app(scope, receive, send)
        elif websocket:
            await receive()  # websocket.connect
            await send({"type": "websocket.close", "code": 1008, "reason": refused.message})
        else:
            await _refusal_response(refused)(scope, receive, send)


def _refusal_response(refused: Refusal) -> Any:
    from fastapi.responses import JSONResponse

    return JSONResponse(
        {"detail": [{"field": refused.field, "message": refused.message}]},
        status_code=refused.status,
    )


# --- viser's WebSocket server -------------------------------------------------------------------
_VISER_GUARDS: dict[int, WebGuard] = {}
_PATCH_LOCK = threading.Lock()
_patched = False


def guard_viser(port: int, guard: WebGuard) -> None:
    """Apply ``guard`` to the viser server listening on ``port`` (page, files, WebSocket).

    viser serves its page and its WebSocket from one ``websockets`` server whose
    ``process_request`` is a closure of viser's; it takes no Origin option. So the opening
    handshake of ``websockets``' server connections is wrapped once per process: on a
    guarded port the guard's refusal is answered (400/403, no upgrade) before viser's own
    ``process_request`` runs; every other server is untouched.
    """
    _patch_handshake()
    _VISER_GUARDS[int(port)] = guard


def unguard_viser(port: int) -> None:
    """Forget the guard of ``port`` (the server has stopped)."""
    _VISER_GUARDS.pop(int(port), None)


def _patch_handshake() -> None:
    global _patched
    from websockets.asyncio.server import ServerConnection

    with _PATCH_LOCK:
        if _patched:
            return
        original = ServerConnection.handshake

        async def handshake(self: Any, process_request: Any = None, *args: Any, **kw: Any) -> Any:
            guard = _VISER_GUARDS.get(_local_port(self))
            if guard is not None:
                process_request = _guarded(guard, process_request)
            return await original(self, process_request, *args, **kw)

        ServerConnection.handshake = handshake  # type: ignore[method-assign]
        _patched = True


def _local_port(connection: Any) -> int | None:
    try:
        return int(connection.local_address[1])
    except (AttributeError, IndexError, TypeError, ValueError, OSError):
        return None


def _guarded(guard: WebGuard, process_request: Any) -> Any:
    """``process_request`` preceded by ``guard``'s check."""

    def check(connection: Any, request: Any) -> Any:
        headers = {k.lower(): v for k, v in request.headers.raw_items()}
        upgrade = headers.get("upgrade", "").lower() == "websocket"
        refused = guard.refusal(None if upgrade else "GET", headers)
        if refused is not None:
            return connection.respond(refused.status, f"{refused.field}: {refused.message}\n")
        return process_request(connection, request) if process_request is not None else None

    return check
