"""``create_api``: the FastAPI app of one session, wired from the parts of :mod:`app.api`."""

from __future__ import annotations

from collections.abc import Collection

from fastapi import APIRouter, FastAPI

from app.display import DisplayImages
from app.session import Session

from .deps import ApiContext
from .docs import install_docs
from .errors import install_error_handlers
from .responses import PlainJSONResponse
from .routes import ROUTERS
from .security import install_security
from .streaming import ImageCache

__all__ = ["create_api"]

_DESCRIPTION = (
    "Live session of the attention-driven binocular tracker: state, parameters, "
    "presets, run control, top-down attention, metrics, MJPEG streams and events. "
    "Errors: `{detail: [{field, message}]}`."
)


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

    Returns
    -------
    FastAPI
        The app; serve it with uvicorn.
    """
    auth = " Authentication: `Authorization: Bearer <token>` or `?token=`." if token else ""
    app = FastAPI(
        title="Otelo API",
        version="0.1.0",
        description=_DESCRIPTION + auth,
        docs_url=None,
        redoc_url=None,
        default_response_class=PlainJSONResponse,
    )
    app.state.otelo = ApiContext(
        session=session,
        display=display,
        console_url=console_url,
        token=token,
        images=ImageCache(session),
    )
    install_error_handlers(app)
    install_docs(app, token)
    for router in ROUTERS:
        _add_routes(app, router)
    install_security(
        app, token=token, console_url=console_url, console_port=console_port, hosts=hosts
    )
    return app


def _add_routes(app: FastAPI, router: APIRouter) -> None:
    """Put the routes of ``router`` on ``app`` itself, in order.

    Not ``app.include_router``: since FastAPI 0.16x that adds the router as one lazily
    resolved entry, and ``app.routes`` would no longer list each route (the ``Allow`` of a
    405 and the security tests walk it).
    """
    app.router.routes.extend(router.routes)
