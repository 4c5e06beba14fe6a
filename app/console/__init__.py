"""The lab console: a viser web UI on one :class:`app.session.Session`.

``Console(session).start()`` serves a browser console (viser) that shows, live, the stereo pair
with its overlays (non-dominant | dominant, the paper's convention), the attention terms of
eq. 11 over time (the paper's figure 11) with the dynamic list, the head (motion in force,
angles, encoder counts, a 3-D view with both cameras, their optical axes, the fixation point
and, in simulation, the true objects) and the live metrics (the paper's Tables 1 and 3-6). It
has a control for every tracker parameter, presets, run control and top-down attention, a
record toggle, a review of any recording (tab Review: timeline, play/pause/step, speed,
loop, as recorded or re-run with the current parameters, and a comparison of the recorded and
the current parameters) and a browser of the recordings folder (tab Recordings).

The console knows no algorithm: everything it shows is read from the session (frame results,
summaries, metrics) and every change goes through the session, so several browsers (and the
HTTP API) stay in step. Threads: viser runs its own server thread and calls the GUI callbacks
from its thread pool; the session's ``frame`` event comes from the engine thread and only
records that a new frame exists; a small update thread pushes the latest frame to the GUI at
most ~25 times a second (frames in between are skipped).

Layout: :mod:`app.console.app` holds the :class:`Console` (viser server, update thread);
one module per tab in :mod:`app.console.panels` builds its widgets with their callbacks
beside them and reads only the session's public interface; :mod:`app.console.scene` is the
3-D view; :mod:`app.console.views` the pure HTML and plot builders.
"""

from .app import IMAGE_HZ, Console

__all__ = ["Console", "IMAGE_HZ"]
