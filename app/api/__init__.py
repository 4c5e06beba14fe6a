"""HTTP API of Otelo: the live :class:`app.session.Session` over HTTP, with MJPEG and SSE.

Every route reads or changes the one session; nothing here computes any part of the tracker
(frames, parameters and results come from the session, images are drawn by
:mod:`app.render`). ``create_api(session)`` builds the app; serve it with uvicorn::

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
``GET /api/review/compare`` (:func:`app.recordings.report.compare` under the recorded and
the current parameters). Bad input: 422 naming the field and its range; not reviewing:
422 ``source``.

Layout: :mod:`app.api.main` wires the app; one router per resource in
:mod:`app.api.routes` (``state``, ``params``, ``control``, ``sources``, ``review``,
``streams``, ``recordings``, ``head``, ``page``); the session reaches a route as a dependency
(:mod:`app.api.deps`); :mod:`app.api.security` holds the token and the guards,
:mod:`app.api.docs` the schema and ``/docs``, :mod:`app.api.errors` the error handlers,
:mod:`app.api.streaming` the MJPEG and SSE framing.
"""

from .main import create_api
from .responses import ApiError
from .streaming import MJPEG_FPS
from .streaming import browser_part as _browser_part  # noqa: F401  (tests)

__all__ = ["create_api", "ApiError", "MJPEG_FPS"]
