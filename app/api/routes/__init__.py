"""The API's routers, one per resource, in the order :func:`app.api.create_api` mounts them."""

from . import control, head, meta, page, params, recordings, review, sources, state, streams, tune

__all__ = ["ROUTERS"]

ROUTERS = (
    page.router,
    state.router,
    meta.router,
    params.router,
    control.router,
    sources.router,
    review.router,
    streams.router,
    recordings.router,
    head.router,
    tune.router,
)
