"""The :class:`Console`: the viser server, its panels and the update thread."""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import viser

from app.display import DisplayImages
from app.session import Session

from .panels.attention import AttentionPanel
from .panels.base import PLOT_HZ, Ui
from .panels.head import HeadPanel
from .panels.live import LivePanel
from .panels.metrics import MetricsPanel
from .panels.pair import PairPanel
from .panels.params import ParamsPanel
from .panels.recordings import RecordingsPanel
from .panels.review import ReviewPanel
from .panels.tune import TunePanel
from .scene import HeadScene

__all__ = ["Console", "IMAGE_HZ", "PLOT_HZ", "METRICS_HZ"]

log = logging.getLogger(__name__)

IMAGE_HZ = 30.0
"""Most renderings of the stereo pair per second (the display rate): above a 25 fps
camera's rate so that live each frame is drawn as it comes, not up to a tick later."""
METRICS_HZ = 2.0
RECORDINGS_CHECK_S = 5.0
"""Recordings may come from elsewhere (command line, API): the folder is re-read this often."""

_EVENT_MARKS: dict[str, tuple[str, ...]] = {
    "params": ("params",),
    "presets": ("presets",),
    "control": ("control",),
    # a recording cannot be recorded: Record follows the source (it had kept the last
    # source's state until another recording event, a new-user trial)
    "source": ("control", "params", "review", "recordings", "recording"),
    "recording": ("recording", "recordings"),
    "recordings": ("recordings",),
    "review": ("review",),
    "tune": ("tune",),
}
"""What each session event asks the update thread to bring up to date."""


class Console:
    """A browser console on a :class:`Session` (viser).

    Parameters
    ----------
    session : Session
        The live session; the console only talks to it.
    host, port : str, int
        Where viser listens (``port=0``: any free port; see :attr:`port`).
    api_port : int, optional
        The HTTP API's port (the browser reaches it on the page's own host, see
        :func:`app.console.views.api_base_js`). The stereo pair is shown as two MJPEG streams
        of the console's own rendering from there (``?view=console``), and a click on the
        dominant image posts ``/api/attend-at``. viser's GUI images report no clicks, and a
        browser decodes an MJPEG stream natively, far cheaper than a GUI image message
        (`otelo bench --console`). Without it the pair panel says that no API runs.
    token : str, optional
        The API's token, put in those URLs.

    Attributes
    ----------
    display : DisplayImages
        The pair as rendered for display (JPEG), once per tick at :data:`IMAGE_HZ`.
    frame_code : bool
        Also draw the frame number as a machine-readable code in the images' bottom-right
        corner (:func:`app.render.draw_frame_code`), for latency measurements.
    """

    def __init__(
        self,
        session: Session,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        api_port: int | None = None,
        token: str | None = None,
    ) -> None:
        self.session = session
        self._api_port = int(api_port) if api_port else None
        self._token = token
        self.display = DisplayImages()
        self.frame_code = False
        self.host = host
        self._port = int(port)
        self.server: viser.ViserServer | None = None
        self._ui: Ui | None = None
        self._unsubscribe: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._frame_seq = 0  # counted by the session's frame events (engine thread)
        self._last_image_seq = -1
        self._last_plot = 0.0
        self._last_scene = 0.0
        self._last_metrics = 0.0
        self._last_recordings_check = 0.0
        self.images_pushed = 0

    # --- lifecycle ---------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The port viser actually listens on (after :meth:`start`)."""
        if self.server is not None:
            return int(self.server.get_port())
        return self._port

    @property
    def url(self) -> str:
        """The console's address."""
        return f"http://{self.host}:{self.port}"

    def start(self) -> Console:
        """Serve the console, build the GUI, subscribe to the session, start updating."""
        if self.server is not None:
            return self
        self.server = viser.ViserServer(host=self.host, port=self._port, verbose=False)
        self._ui = Ui(self.session, self.server, self._api_port, self._token)
        self._build(self._ui)
        self._unsubscribe = self.session.subscribe(self._on_event)
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="otelo-console", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop updating, unsubscribe and shut the viser server down."""
        self._stop.set()
        if self._ui is not None:
            self._ui.wake.set()
        if self._unsubscribe is not None:
            self._unsubscribe()
            self._unsubscribe = None
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None
        if self.server is not None:
            try:
                self.server.stop()
            finally:
                self.server = None

    # --- the widgets tests and benches reach -------------------------------------------
    @property
    def dd_scene(self) -> Any:
        """The 3-D view's rate dropdown (tab Head)."""
        return self.head.dd_scene

    @property
    def md_devices(self) -> Any:
        """The head driver's and cameras' status line (tab Head)."""
        return self.head.md_devices

    @property
    def btn_estop(self) -> Any:
        """The emergency stop button (tab Head, a real head only)."""
        return self.head.btn_estop

    # --- session events (any thread: record only) ----------------------------------------
    def _on_event(self, kind: str, payload: Any) -> None:
        ui = self._ui
        if ui is None:
            return
        if kind == "frame":
            self._frame_seq += 1
        ui.mark(*_EVENT_MARKS.get(kind, ()))

    # --- building the GUI ----------------------------------------------------------------------
    def _build(self, ui: Ui) -> None:
        server = ui.server
        gui = server.gui
        gui.configure_theme(
            control_width="large", show_share_button=False, dark_mode=False, show_logo=False
        )
        gui.set_panel_label("Otelo console")
        gui.main_panel.dock_right()
        gui.main_panel.set_width(470)
        snap = self.session.latest()
        if snap is not None:
            h, w = snap.frame.dominant.shape
            ui.image_size = (w, h)
        self.pair = PairPanel(ui, gui)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Live", viser.Icon.PLAYER_PLAY):
            self.live = LivePanel(ui, gui)
        with tabs.add_tab("Attention", viser.Icon.CHART_LINE):
            self.attention = AttentionPanel(ui, gui)
        with tabs.add_tab("Head", viser.Icon.CUBE):
            self.head = HeadPanel(ui, gui)
        with tabs.add_tab("Metrics", viser.Icon.TABLE):
            self.metrics = MetricsPanel(ui, gui)
        with tabs.add_tab("Parameters", viser.Icon.ADJUSTMENTS):
            self.params = ParamsPanel(ui, gui)
        with tabs.add_tab("Review", viser.Icon.PLAYER_TRACK_NEXT):
            self.review = ReviewPanel(ui, gui)
        with tabs.add_tab("Recordings", viser.Icon.DATABASE):
            self.recordings = RecordingsPanel(ui, gui)
        with tabs.add_tab("Tuning", viser.Icon.ADJUSTMENTS_ALT):
            self.tune = TunePanel(ui, gui)
        self.tabs = tabs
        self.scene = HeadScene(ui, server, self.head)

    # --- the update thread -------------------------------------------------------------
    def _loop(self) -> None:
        ui = self._ui
        assert ui is not None
        period = 1.0 / IMAGE_HZ
        next_t = 0.0
        while not self._stop.is_set():
            ui.wake.wait(0.25)
            ui.wake.clear()
            if self._stop.is_set():
                break
            now = time.perf_counter()
            if now < next_t:
                time.sleep(next_t - now)
                now = time.perf_counter()
            next_t = now + period
            try:
                self._tick(ui, now)
            except Exception:  # noqa: BLE001 - the console must keep running
                log.exception("console update failed")

    def _tick(self, ui: Ui, now: float) -> None:
        # the new frame's images first: everything else may wait, they may not (latency)
        snap = self.session.latest()
        seq = self._frame_seq
        if snap is not None and seq != self._last_image_seq:
            self._last_image_seq = seq
            self._push_frame(snap, now)
        self._sync_marked(ui, now)
        if self.attention.forced or now - self._last_plot >= 1.0 / PLOT_HZ:
            self.attention.forced = False
            self._last_plot = now
            # at the plots' rate, not every tick: each GUI message costs every browser a
            # re-render (the frame number is drawn into the images every tick anyway)
            self._push_plots(snap)
        if now - self._last_metrics >= 1.0 / METRICS_HZ:
            self._last_metrics = now
            self.metrics.push()
            self.head.push_devices()

    def _push_frame(self, snap: Any, now: float) -> None:
        """Render and publish the pair; the review's timeline; the 3-D view at its rate."""
        dom, nd = self.pair.render(snap, self.live.layers(), self.display, self.frame_code)
        # with the images, not at the plots' rate: it lagged their label by up to 7 frames
        self.live.num_frame.value = int(snap.result.frame)
        self.images_pushed += 1
        if getattr(snap, "seq", None) is not None:
            self.review.sync()
        hz = self.head.scene_hz()
        if hz > 0 and now - self._last_scene >= 1.0 / hz:
            self._last_scene = now
            self.scene.push(snap, dom, nd)

    def _sync_marked(self, ui: Ui, now: float) -> None:
        """Bring up to date what the session's events (or a callback) marked."""
        if ui.take("params"):
            self.params.sync_params()
        if ui.take("presets"):
            self.params.sync_presets()
        if ui.take("control"):
            self.live.sync_control()
        if now - self._last_recordings_check >= RECORDINGS_CHECK_S:
            self._last_recordings_check = now
            ui.mark("recordings")
        if ui.take("recordings"):
            self.recordings.sync()
            self.live.sync_sources()
            self.tune.sync_recordings()
        if ui.take("recording"):
            self.live.sync_recording()
        if ui.take("review"):
            self.review.sync()
        if ui.take("tune"):
            self.tune.sync()

    def _push_plots(self, snap: Any) -> None:
        """Attention plots, status, head state (at :data:`PLOT_HZ`)."""
        res = None if snap is None else snap.result
        if res is None:  # no frame since a reset: the field goes back to 0 with the images
            self.live.num_frame.value = 0
        self.attention.push()
        self.live.push_status(res)
        if snap is not None:
            self.head.push_head(res)
        self.live.push_targets(res)
        if self.session.recording_state()["recording"]:
            self.live.sync_recording()
