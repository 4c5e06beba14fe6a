"""``otelo console``: the engine on a live source, the viser console and the HTTP API.

One process: the engine runs in its runner thread, viser in its own server thread, uvicorn
(FastAPI) in another; the main thread waits for Ctrl-C or SIGTERM and then stops all three
(the head is sent a stop command).

Safe by default: both servers bind 127.0.0.1. A non-loopback ``--host`` is refused unless a
token is given (``--token`` or the ``OTELO_TOKEN`` environment variable); the HTTP API then
requires it on every route but ``/api/health``. viser has no authentication of its own, so
with a non-loopback host the viser console itself stays on 127.0.0.1 (reach it through an
SSH tunnel); the API and its page serve the remote bench.
"""

from __future__ import annotations

import ipaddress
import os
import signal
import socket
import sys
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import quote

from .web_guard import WebGuard, allowed_hosts, guard_viser, unguard_viser

__all__ = ["is_loopback", "ServerHandle", "start_servers", "serve", "console_preset"]


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass
class ServerHandle:
    """Running servers of one console process."""

    session: Any
    console: Any
    api_server: Any
    api_thread: threading.Thread
    api_port: int
    console_port: int
    host: str
    token: str | None = None

    @property
    def console_url(self) -> str:
        """Where a browser opens the console: with a token, behind it on the API port."""
        if self.token:
            return f"{self.api_url}/console/?token={quote(self.token)}"
        return f"http://{self.host}:{self.console_port}"

    @property
    def local_console_url(self) -> str:
        """viser itself (loopback)."""
        return f"http://127.0.0.1:{self.console_port}"

    @property
    def api_url(self) -> str:
        return f"http://{browser_host(self.host)}:{self.api_port}"

    def stop(self) -> None:
        from app.tune.service import close_tuner

        close_tuner(self.session)  # a running study's trials are killed, not waited for
        self.api_server.should_exit = True
        self.api_thread.join(5.0)
        try:
            self.console.stop()
        finally:
            unguard_viser(self.console_port)
            self.session.stop()


def browser_host(host: str) -> str:
    """How a browser on this machine reaches a server bound to ``host`` (a wildcard
    address is reached on loopback)."""
    if host in ("0.0.0.0", ""):
        return "127.0.0.1"
    if host == "::":
        return "[::1]"
    return f"[{host}]" if ":" in host else host


class PortInUse(OSError):
    """The API's port cannot be bound (another console, or another server, holds it); the
    message names the port. Nothing was started."""


def api_socket(host: str, port: int) -> socket.socket:
    """A socket listening on the API's address (``port`` 0: a free one), for uvicorn.

    Made before anything starts (:func:`serve`: before the source or the head is opened), so
    that a taken port stops the console at once: uvicorn binding it itself had logged the
    error in its thread while the console ran on, its page pointing at the other session's
    API (a new-user trial, 2026-12-25). It listens at once: a port bound but not listening
    could still be taken by viser moving past a taken console port (review).

    Raises
    ------
    PortInUse
        The port cannot be had; the message names it.
    """
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
        sock.listen(2048)
    except OSError as exc:
        sock.close()
        raise PortInUse(f"{host}:{port}: {exc.strerror or exc}") from None
    return sock


def start_servers(
    session: Any,
    *,
    host: str = "127.0.0.1",
    port: int = 8080,
    api_port: int | None = None,
    token: str | None = None,
    paused: bool = False,
    hosts: Iterable[str] = (),
    api_sock: socket.socket | None = None,
) -> ServerHandle:
    """Start the session's loop, the viser console and the API; return their handle.

    ``port=0`` / ``api_port=0`` pick free ports; ``api_port`` None is
    :func:`default_api_port`; ``api_sock`` (:func:`api_socket`) is one made already. Raises
    ValueError for a non-loopback host without a token, :class:`PortInUse` (before anything
    starts) when the API's port is taken or the API did not start; viser takes the next free
    port after a taken ``port`` (the handle has the one it took). Both servers answer only to
    the names of :func:`app.web_guard.allowed_hosts` (``host``'s, ``hosts`` and
    ``OTELO_ALLOWED_HOSTS``) and take changes and WebSockets only from the console's own
    origins.
    """
    import uvicorn

    from .api import create_api
    from .console import Console

    if not is_loopback(host) and not token:
        raise ValueError(
            f"--host {host} is not a loopback address: give --token (or set OTELO_TOKEN) so "
            "that the API requires it"
        )
    console_host = host if is_loopback(host) else "127.0.0.1"
    names = allowed_hosts(host, hosts)
    if api_sock is None:
        api_sock = api_socket(host, default_api_port(port, api_port))
    api_port = int(api_sock.getsockname()[1])
    if port:
        guard_viser(port, WebGuard(hosts=names))  # from its first connection on
    session.start(paused=paused)
    console = Console(
        session,
        host=console_host,
        port=port,
        api_port=api_port,
        token=token,
    )
    console.start()
    console_port = int(console.port)
    guard_viser(console_port, WebGuard(hosts=names))
    if port and port != console_port:  # viser took the next free port
        unguard_viser(port)
    api = create_api(
        session,
        token=token,
        console_url=f"http://{console_host}:{console_port}",
        display=console.display,
        console_port=console_port,
        hosts=names,
    )
    config = uvicorn.Config(
        api, host=host, port=api_port, log_level="warning", access_log=False, lifespan="off"
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(
        target=server.run, kwargs={"sockets": [api_sock]}, name="otelo-api", daemon=True
    )
    thread.start()
    for _ in range(500):  # wait until uvicorn serves (max ~5 s)
        if server.started:
            break
        threading.Event().wait(0.01)
    handle = ServerHandle(session, console, server, thread, api_port, console_port, host, token)
    if not server.started:
        handle.stop()
        raise PortInUse(f"{host}:{api_port}: the API did not start within 5 s")
    return handle


def serve(
    *,
    scenario: str = "B",
    host: str = "127.0.0.1",
    port: int = 8080,
    api_port: int | None = None,
    fps: float = 25.0,
    token: str | None = None,
    source: str | None = None,
    head: Any = None,
    recordings_dir: str = "recordings",
    presets_dir: str = "presets",
    preset: str = "auto",
) -> int:
    """Run the console until interrupted; the exit status. Recordings and saved presets go
    to ``recordings_dir`` and ``presets_dir`` (relative to the working directory); the
    tracker starts with ``preset`` (:func:`console_preset`). The API serves on ``api_port``,
    by default the port after the console's (:func:`default_api_port`); a taken API port
    ends it with status 2 and a message, before the head or the simulator starts."""
    from .session import Session

    token = token or os.environ.get("OTELO_TOKEN") or None
    if not is_loopback(host) and not token:
        print(
            f"otelo: refusing --host {host}: it is not a loopback address; give --token or "
            "set OTELO_TOKEN (the API then requires it)",
            file=sys.stderr,
        )
        return 2
    from tracker import Params

    from .session import SessionError

    try:  # before the source or the head is opened: a taken port stops it at once
        sock = api_socket(host, default_api_port(port, api_port))
    except PortInUse as exc:
        print(_port_taken(exc, api_port), file=sys.stderr)
        if head is not None:
            head.close()
        return 2
    spec = source or f"sim:{scenario}"
    chosen = console_preset(spec, fps, preset)
    params = Params.preset(chosen)
    if head is not None and _digital_nondom(head):
        # a pan-tilt unit: the non-dominant vergence is applied to the image, not a motor
        params = params.replace(nondom_vergence="digital")
    try:
        session = Session(
            spec,
            fps=fps,
            realtime=True,
            head=head,
            params=params,
            recordings_dir=recordings_dir,
            presets_dir=presets_dir,
        )
    except SessionError as exc:
        sock.close()
        print(f"otelo: --source {spec}: {exc}", file=sys.stderr)
        return 2
    _report_skipped(session)
    try:
        handle = start_servers(session, host=host, port=port, token=token, api_sock=sock)
    except PortInUse as exc:
        print(_port_taken(exc, api_port), file=sys.stderr)
        session.stop()
        if head is not None:
            head.close()
        return 2
    what = f"simulated head, scenario {scenario}" if spec.startswith("sim:") else spec
    print(f"otelo: {what} at {fps:g} fps, parameters: preset {chosen}")
    print(f"  console  {handle.console_url}")
    print(f"  API      {handle.api_url}/api  (OpenAPI: {handle.api_url}/docs)")
    print(f"  streams  {handle.api_url}/   (a small page: both MJPEG streams and the state)")
    print(f"  recordings {Path(recordings_dir).resolve()}, presets {Path(presets_dir).resolve()}")
    if token:
        print("  the API requires the token: header 'Authorization: Bearer <token>' or ?token=")
    print("Ctrl-C to stop.", flush=True)
    done = threading.Event()

    def _stop(*_: Any) -> None:
        done.set()

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    try:
        while not done.wait(0.5):
            pass
    finally:
        handle.stop()
        if head is not None:
            head.close()  # stops the head
    return 0


def _port_taken(exc: PortInUse, api_port: int | None) -> str:
    """The console's message for a taken API port, with the way out."""
    out = "give another --api-port N (0: a free one)"
    if api_port is None:
        out += " or another --port (its API takes the next port)"
    return f"otelo: the API's port is taken ({exc}); is another otelo running? {out}"


def default_api_port(port: int, api_port: int | None = None) -> int:
    """The API's port: ``api_port`` where given, else the one after the console's (8080:
    8081), so that ``--port`` alone moves both; 0 (a free console port) gives a free one
    too."""
    if api_port is not None:
        return api_port
    return port + 1 if port else 0


def _report_skipped(session: Any) -> None:
    """Name on stderr each entry of the recordings folder that is no recording, and why."""
    for entry in session.catalog.skipped():
        print(
            f"otelo: {session.recordings_dir / entry['name']}: skipped ({entry['reason']})",
            file=sys.stderr,
        )


def console_preset(spec: str, fps: float, preset: str = "auto") -> str:
    """The preset the console starts with: ``preset``, or for ``auto`` ``identity`` on the
    simulator at 5 frames/s and more, else the rate's (:meth:`tracker.Params.rate_preset`).

    The simulator's console runs the identity rules because a user attends to targets by
    their id: with the ``25fps`` preset a new-user trial saw 25.7 ids per object a minute and
    15 identity switches in 5.5 minutes of scenario B, and the target clicked was lost
    within 1.5 s; with ``identity``, 2.5 ids a minute and 1.2 switches a minute-long run
    (seeds 1-12). On real footage ``identity`` is not the default yet: over ``vtest.avi``
    it reorients 10.5 times a minute against 3.0 (see :data:`tracker.params.PRESETS`).
    This is the start-up set only: a source chosen later in the console keeps the
    parameters in force (Parameters: presets, or Reset all).
    """
    if preset != "auto":
        return preset
    if spec.strip().lower().startswith("sim:") and fps >= 5.0:
        return "identity"
    from tracker import Params

    return Params.rate_preset(fps)


def _digital_nondom(head: Any) -> bool:
    """Whether a head driver reports its non-dominant vergence as digital (no motor)."""
    try:
        return bool(head.status()["axes"]["verg_nondom"]["digital"])
    except (KeyError, TypeError, AttributeError):
        return False
