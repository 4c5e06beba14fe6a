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
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from typing import Any
from urllib.parse import quote

import numpy as np
import viser
import viser.transforms as vtf

from app.catalog import CatalogError
from app.console_views import (
    BASE_TO_WORLD,
    OBJECT_COLOURS,
    QUANTITIES,
    api_base_js,
    camera_poses,
    compare_html,
    dynamic_list_html,
    fill_empty,
    fixation_point,
    head_markdown,
    metrics_html,
    nice_step,
    plot_ids,
    recordings_html,
    review_markdown,
    series_values,
    stages_html,
    target_colour,
    y_range,
)
from app.display import DisplayImages
from app.overlay import LAYERS, LEGEND, draw_frame_code, render_view, to_jpeg
from app.session import Session, SessionError
from tracker import GROUPS, ParamError, Params
from tracker.geometry import rot_tilt

__all__ = ["Console"]

log = logging.getLogger(__name__)

IMAGE_HZ = 30.0
"""Most renderings of the stereo pair per second (the display rate): above a 25 fps
camera's rate so that live each frame is drawn as it comes, not up to a tick later."""
PANEL_WIDTH = 320
"""Display width of each image of the pair (css px; 2x a 160x120 source)."""
PLOT_HZ = 5.0
SCENE_RATES = {"live (10 Hz)": 10.0, "slow (2 Hz)": 2.0, "paused": 0.0}
DEFAULT_SCENE_RATE = "slow (2 Hz)"
"""Default redraw rate of the 3D view. Measured on this 2-core machine without GPU (the
latency part of `otelo bench --console`, one Chromium page, software WebGL): frame-to-screen
p95 at 25 fps 12 ms with the view paused, 33 ms at 2 Hz, 44-47 ms at 10 Hz. Each update opens
a short window of continuous frames in viser's client (16 WebGL renders/s at 2 Hz, 29 at
10 Hz), CPU that a GPU-less machine shares with the engine: 2 Hz by default, and a lab
browser with a GPU can take "live"."""
METRICS_HZ = 2.0
N_SLOTS = 6
"""Target series per attention plot (>= 4 top targets plus the selected/tracked one)."""
DEFAULT_WINDOW_S = 10.0
_NONE = "(none)"
SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x", "8x")
REVIEW_MODES = {"as recorded": "as_recorded", "re-run (current parameters)": "rerun"}
PLAYBACK = ("Play", "Pause", "Back", "Forward")
"""Review buttons: play, pause, one frame back, one frame forward."""


def _same(a: Any, b: Any) -> bool:
    """Equal values of one parameter (floats within a relative 1e-9)."""
    if isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or isinstance(b, str):
        return a == b
    try:
        fa, fb = float(a), float(b)
    except (TypeError, ValueError):
        return a == b
    return abs(fa - fb) <= 1e-9 * max(1.0, abs(fb))


def _decimals(step: float) -> int:
    if step >= 1:
        return 0
    return max(0, -math.floor(math.log10(step) + 1e-9))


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
        :func:`app.console_views.api_base_js`). The stereo pair is shown as two MJPEG streams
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
        corner (:func:`app.overlay.draw_frame_code`), for latency measurements.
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
        self._unsubscribe: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._wake = threading.Event()
        # flags set by session events (any thread), consumed by the update thread
        self._frame_seq = 0
        self._params_dirty = True
        self._presets_dirty = True
        self._control_dirty = True
        self._recording_dirty = True
        self._review_dirty = True
        self._recordings_dirty = True
        self._last_recordings_check = 0.0
        self._compare_busy = False
        self._rec_select: str | None = None
        self._plock = threading.RLock()  # serialises parameter changes and their echo
        # GUI handles
        self._param_handles: dict[str, Any] = {}
        self._layer_boxes: dict[str, Any] = {}
        self._plots: list[Any] = []
        self._plot_series_key: list[tuple] = []
        self._last_image_seq = -1
        self._last_plot = 0.0
        self._last_scene = 0.0
        self._last_metrics = 0.0
        self._last_ids: tuple[int, ...] = ()
        self._plot_window = DEFAULT_WINDOW_S
        self._yranges: list[tuple[float, float] | None] = [None] * len(QUANTITIES)
        self._scale_window: list[float] = [DEFAULT_WINDOW_S] * len(QUANTITIES)
        self._image_size = (160, 120)
        self._error_text = ""
        self._last_refusal: dict[str, float] = {}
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
        return f"http://{self.host}:{self.port}"

    def start(self) -> Console:
        """Serve the console, build the GUI, subscribe to the session, start updating."""
        if self.server is not None:
            return self
        self.server = viser.ViserServer(host=self.host, port=self._port, verbose=False)
        self._build()
        self._unsubscribe = self.session.subscribe(self._on_event)
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="otelo-console", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop updating, unsubscribe and shut the viser server down."""
        self._stop.set()
        self._wake.set()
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

    # --- session events (any thread: record only) ----------------------------------------
    def _on_event(self, kind: str, payload: Any) -> None:
        if kind == "frame":
            self._frame_seq += 1
        elif kind == "params":
            self._params_dirty = True
        elif kind == "presets":
            self._presets_dirty = True
        elif kind in ("control", "source"):
            self._control_dirty = True
            if kind == "source":
                self._params_dirty = True
                self._review_dirty = True
                self._recordings_dirty = True
        elif kind == "recording":
            self._recording_dirty = True
            self._recordings_dirty = True
        elif kind == "recordings":
            self._recordings_dirty = True
        elif kind == "review":
            self._review_dirty = True
        self._wake.set()

    # --- building the GUI ----------------------------------------------------------------------
    def _build(self) -> None:
        server = self.server
        assert server is not None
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
            self._image_size = (w, h)

        # The stereo pair in one floating panel: non-dominant (right) | dominant (left).
        self.panel_pair = gui.add_panel()
        with self.panel_pair.add_tab("Stereo pair", viser.Icon.CAMERA):
            self.html_pair = gui.add_html(self._pair_html())
        ph = int(PANEL_WIDTH * self._image_size[1] / self._image_size[0]) + 110
        self.panel_pair.float(x=8, y=8, width=2 * PANEL_WIDTH + 44, height=ph)

        tabs = gui.add_tab_group()
        with tabs.add_tab("Live", viser.Icon.PLAYER_PLAY):
            self._build_live(gui)
        with tabs.add_tab("Attention", viser.Icon.CHART_LINE):
            self._build_attention(gui)
        with tabs.add_tab("Head", viser.Icon.CUBE):
            self.dd_scene = gui.add_dropdown(
                "3D view",
                tuple(SCENE_RATES),
                initial_value=DEFAULT_SCENE_RATE,
                hint="How often the 3D head view is redrawn. Without a GPU (software WebGL) "
                "each redraw takes the browser's CPU: keep it slow or paused there.",
            )
            self._build_head(gui)
        with tabs.add_tab("Metrics", viser.Icon.TABLE):
            self._build_metrics(gui)
        with tabs.add_tab("Parameters", viser.Icon.ADJUSTMENTS):
            self._build_params(gui)
        with tabs.add_tab("Review", viser.Icon.PLAYER_TRACK_NEXT):
            self._build_review(gui)
        with tabs.add_tab("Recordings", viser.Icon.DATABASE):
            self._build_recordings(gui)
        self.tabs = tabs
        self._build_scene()

    def _build_live(self, gui: Any) -> None:
        self.md_pair = gui.add_markdown(
            "Stereo pair as in the paper: **non-dominant (right) | dominant (left)** "
            "(floating window, top left). Click a target on the dominant image (or on the "
            "dominant camera's image in the 3-D view) to attend to it."
        )
        self.md_attending = gui.add_markdown("", visible=False)
        self.num_frame = gui.add_number("frame", 0, disabled=True, hint="Frames done (live)")
        self.md_status = gui.add_markdown("")
        self.btn_run = gui.add_button_group("Run", ("Pause", "Resume", "Step", "Reset"))
        self.btn_run.on_click(self._on_run)
        self.btn_static = gui.add_button(
            "Force static search", hint="Empty the dynamic list and return to static search"
        )
        self.btn_static.on_click(lambda _e: self._call(self.session.static_search))
        self.dd_source = gui.add_dropdown(
            "source",
            tuple(self.session.sources()),
            initial_value=self.session.source,
            hint="Camera pair / scenario, or a recording (replay:<path>) to review",
        )
        self.dd_source.on_update(self._on_source)
        with gui.add_folder("Recording"):
            self.cb_record = gui.add_checkbox(
                "Record",
                False,
                hint="Record every frame to MCAP in the recordings folder (the tracker restarts "
                "from static search as the recording starts)",
            )
            self.cb_record.on_update(self._on_record)
            self.md_recording = gui.add_markdown("Not recording.")
        with gui.add_folder("Top-down attention"):
            self.dd_attend = gui.add_dropdown(
                "target", (_NONE,), initial_value=_NONE, hint="A target of the latest frame"
            )
            self.btn_attend = gui.add_button_group("attend", ("Attend", "Release"))
            self.btn_attend.on_click(self._on_attend)
        with gui.add_folder("Overlays"):
            for name in LAYERS:
                box = gui.add_checkbox(name, True, hint=LEGEND.get(name, name))
                self._layer_boxes[name] = box
        with gui.add_folder("Legend"):
            lines = ["Display: **non-dominant (right) | dominant (left)**, as in the paper.", ""]
            lines += [f"- **{k}**: {v}" for k, v in LEGEND.items()]
            self.md_legend = gui.add_markdown("\n".join(lines))

    def _build_attention(self, gui: Any) -> None:
        self.dd_mode = gui.add_dropdown(
            "values",
            ("weighted", "raw"),
            initial_value="weighted",
            hint="weighted: the terms of eq. 11; raw: the unweighted features",
        )
        self.sl_window = gui.add_slider(
            "window (s)", 2.0, 20.0, 1.0, DEFAULT_WINDOW_S, hint="Seconds of history plotted"
        )
        self.dd_mode.on_update(lambda _e: self._force_plot())
        self.sl_window.on_update(lambda _e: self._force_plot())
        self.md_plot_note = gui.add_markdown(
            "x: seconds before the latest frame. Thick grey: the tracked target at each "
            "time; red dots: attentional reorientations; the currently tracked target's line "
            "is thick (selected but not tracked: thick dashed)."
        )
        x = np.array([-DEFAULT_WINDOW_S, 0.0])
        nan = np.array([np.nan, np.nan])
        for i, (key, title, _w, _r) in enumerate(QUANTITIES):
            series, data = self._empty_series(x, nan, i == 0)
            plot = gui.add_uplot(
                data,
                series,
                title=f"{title}",
                scales=self._scales(DEFAULT_WINDOW_S),
                legend={"show": i == 0, "live": False},
                height=125 if i else 150,
                aspect=2.5,
            )
            self._plots.append(plot)
            self._plot_series_key.append(())
            del key
        self.html_list = gui.add_html(dynamic_list_html(None))

    @staticmethod
    def _scales(window: float, yr: tuple[float, float] = (-1.0, 1.0)) -> dict[str, Any]:
        return {
            "x": {"time": False, "range": (-float(window), 0.0)},
            "y": {"auto": False, "range": (float(yr[0]), float(yr[1]))},
        }

    def _empty_series(self, x: np.ndarray, nan: np.ndarray, legend: bool) -> tuple:
        series = self._series_for([], None, None)
        data = (x, *([nan] * (len(series) - 1)))
        return series, data

    def _build_head(self, gui: Any) -> None:
        head = getattr(self.session, "head", None)
        self.md_devices = gui.add_markdown("")
        if head is not None and hasattr(head, "estop"):
            # a real head: the emergency stop halts all axes and holds until released
            self.btn_estop = gui.add_button(
                "EMERGENCY STOP", color="red", hint="Halts all axes at once; holds until released"
            )
            self.btn_estop.on_click(lambda e: self._call(head.estop, client=e))
            self.btn_release = gui.add_button("Release emergency stop")
            self.btn_release.on_click(lambda e: self._call(head.release, client=e))
        self.md_head = gui.add_markdown("No frame yet.")
        self.cb_truth = gui.add_checkbox(
            "show true objects", True, hint="Simulation: a point per part of each true object"
        )
        self.md_scene = gui.add_markdown(
            "**3-D view** (background): grey box = head base, bar = tilt platform; frusta = "
            "cameras with their live images (dominant left, green; non-dominant right, blue); "
            "lines = optical axes; red sphere = fixation point (closest point of the two axes, "
            "or 3 m ahead when they do not converge); coloured dots = true object parts "
            "(simulation). Click a target on the dominant frustum's image to attend to it."
        )
        self.md_truth = gui.add_markdown("")

    def _build_metrics(self, gui: Any) -> None:
        self.html_metrics = gui.add_html("<p>No frame yet.</p>")
        self.html_stages = gui.add_html("")

    def _build_params(self, gui: Any) -> None:
        self.md_param_error = gui.add_markdown("", visible=False)
        self.btn_reset_all = gui.add_button("Reset all to paper", hint="session.reset_params()")
        self.btn_reset_all.on_click(lambda e: self._call(self.session.reset_params, client=e))
        with gui.add_folder("Presets"):
            self.txt_preset = gui.add_text("preset name", "my preset")
            self.btn_save = gui.add_button("Save preset")
            self.btn_save.on_click(self._on_save_preset)
            names = self.session.list_presets() or [_NONE]
            self.dd_preset = gui.add_dropdown("preset", tuple(names), initial_value=names[0])
            self.btn_load = gui.add_button("Load preset")
            self.btn_load.on_click(self._on_load_preset)
        params = self.session.params
        infos = Params.fields_info()
        for group, title in GROUPS.items():
            fields = [f for f in infos if f.group == group]
            if not fields:
                continue
            with gui.add_folder(title, expand_by_default=group == "attention"):
                btn = gui.add_button(f"Reset {group} to paper", hint=f"reset_params({group!r})")
                btn.on_click(lambda e, g=group: self._call(self.session.reset_params, g, client=e))
                for f in fields:
                    self._param_handles[f.name] = self._param_control(gui, f, params)

    def _param_control(self, gui: Any, f: Any, params: Params) -> Any:
        value = getattr(params, f.name)
        label = f"{f.name} [{f.unit}]" if f.unit else f.name
        hint = f.description
        if f.type in ("float", "int"):
            hint += f". Range [{f.min:g}, {f.max:g}] {f.unit}".rstrip()
        hint += f"; paper: {f.default!r}"
        if f.type == "bool":
            h = gui.add_checkbox(label, bool(value), hint=hint)
        elif f.type == "choice":
            h = gui.add_dropdown(label, tuple(f.choices), initial_value=value, hint=hint)
        elif f.type == "int":
            step = 2 if f.odd else 1
            h = gui.add_slider(label, int(f.min), int(f.max), step, int(value), hint=hint)
        else:
            step = nice_step(f.min, f.max)
            h = gui.add_slider(
                label, float(f.min), float(f.max), float(step), float(value), hint=hint
            )
            try:
                h.precision = min(6, max(int(h.precision), _decimals(step) + 2))
            except Exception:  # noqa: BLE001 - display precision only
                pass
        h.on_update(lambda e, name=f.name, kind=f.type: self._on_param(name, kind, e))
        return h

    def _build_review(self, gui: Any) -> None:
        self.md_review = gui.add_markdown(review_markdown(None, None))
        self.sl_timeline = gui.add_slider(
            "timeline", 0, 1, 1, 0, disabled=True, hint="Frame of the recording (0-based)"
        )
        self.sl_timeline.on_update(self._on_timeline)
        self.btn_playback = gui.add_button_group("playback", PLAYBACK)
        self.btn_playback.on_click(self._on_playback)
        self.dd_speed = gui.add_dropdown("speed", SPEEDS, initial_value="1x")
        self.dd_speed.on_update(self._on_speed)
        self.cb_loop = gui.add_checkbox("loop", False, hint="Start again at the end")
        self.cb_loop.on_update(self._on_loop)
        self.dd_review_mode = gui.add_dropdown(
            "replay",
            tuple(REVIEW_MODES),
            initial_value="as recorded",
            hint="as recorded: the recorded result of each frame; re-run: the recorded images "
            "and encoder readings fed to a tracker with the current parameters (the head is "
            "not moved; the command it would give is shown)",
        )
        self.dd_review_mode.on_update(self._on_review_mode)
        self.btn_recorded_params = gui.add_button(
            "Use the recorded parameters", hint="Set the sliders to the recording's parameters"
        )
        self.btn_recorded_params.on_click(
            lambda e: self._call(self.session.review_recorded_params, client=e)
        )
        with gui.add_folder("Compare"):
            self.md_compare = gui.add_markdown(
                "Re-run the recording under its recorded parameters (a) and the current ones "
                "(b): the frames where the selection differs, both runs' reorientations and "
                "lock-on tables."
            )
            self.btn_compare = gui.add_button("Compare recorded vs current parameters")
            self.btn_compare.on_click(self._on_compare)
            self.html_compare = gui.add_html("")

    def _build_recordings(self, gui: Any) -> None:
        self.html_recordings = gui.add_html(recordings_html([], None))
        self.dd_recording = gui.add_dropdown("recording", (_NONE,), initial_value=_NONE)
        self.btn_rec_action = gui.add_button_group("recording action", ("Open", "Delete"))
        self.btn_rec_action.on_click(self._on_recording_action)
        self.txt_rename = gui.add_text("new name", "")
        self.btn_rename = gui.add_button("Rename")
        self.btn_rename.on_click(self._on_rename)
        self.btn_rec_refresh = gui.add_button("Refresh list")
        self.btn_rec_refresh.on_click(lambda _e: self._mark_recordings())

    def _build_scene(self) -> None:
        server = self.server
        assert server is not None
        scene = server.scene
        scene.set_up_direction("+z")
        server.initial_camera.position = (1.9, -0.9, 0.85)
        server.initial_camera.look_at = (0.05, 1.3, 0.35)
        q = vtf.SO3.from_matrix(BASE_TO_WORLD).wxyz
        # no floor grid: under software WebGL it made every redraw of the view ~40% slower
        scene.add_frame("/base", show_axes=False, wxyz=q)
        scene.add_box(
            "/base/box",
            color=(120, 120, 120),
            dimensions=(0.36, 0.08, 0.14),
            position=(0.0, 0.09, -0.02),
        )
        self.sc_tilt = scene.add_frame("/base/tilt", show_axes=False)
        scene.add_box(
            "/base/tilt/bar",
            color=(60, 60, 60),
            dimensions=(0.32, 0.02, 0.05),
            position=(0.0, 0.035, 0.0),
        )
        w, h = self._image_size
        f_u = self.session.params.f_u
        fov = 2.0 * math.atan((h / 2.0) / f_u)
        img = np.zeros((2 * h, 2 * w, 3), np.uint8)
        self._frustum_fov = fov
        self._frustum_aspect = w / h
        self._frustum_scale = 0.15
        self.sc_dom = scene.add_camera_frustum(
            "/base/cam_dom",
            fov=fov,
            aspect=w / h,
            scale=0.15,
            color=(30, 160, 60),
            image=img,
            format="jpeg",
            position=(-0.125, 0.0, 0.0),
        )
        self.sc_nd = scene.add_camera_frustum(
            "/base/cam_nd",
            fov=fov,
            aspect=w / h,
            scale=0.15,
            color=(40, 80, 220),
            image=img,
            format="jpeg",
            position=(0.125, 0.0, 0.0),
        )
        self.sc_dom.on_click(self._on_frustum_click)
        self.sc_lbl_dom = scene.add_label(
            "/base/lbl_dom", "dominant (left)", position=(-0.125, -0.12, 0.0)
        )
        self.sc_lbl_nd = scene.add_label(
            "/base/lbl_nd", "non-dominant (right)", position=(0.125, 0.2, 0.0)
        )
        segs = np.zeros((2, 2, 3), np.float32)
        segs[:, 1, 2] = 3.0
        self.sc_axes = scene.add_line_segments(
            "/base/axes",
            segs,
            colors=np.array([[30, 160, 60], [40, 80, 220]], np.uint8)[:, None].repeat(2, axis=1),
            thickness=0.008,
        )
        self.sc_fix = scene.add_icosphere(
            "/base/fixation", radius=0.04, color=(230, 30, 30), position=(0.0, 0.0, 3.0)
        )
        self.sc_truth = scene.add_point_cloud(
            "/base/truth",
            np.zeros((1, 3), np.float32),
            colors=(255, 0, 255),
            point_size=0.09,
            point_shape="circle",
            visible=False,
        )

    # --- GUI callbacks (viser thread pool) -----------------------------------------------
    def _notify(self, client: Any, title: str, body: str, color: str = "red") -> None:
        server = self.server
        if server is None:
            return
        targets = [client] if client is not None else list(server.get_clients().values())
        for c in targets:
            try:
                c.add_notification(title, body, auto_close_seconds=6.0, color=color)
            except Exception:  # noqa: BLE001 - a closed client
                pass

    def _call(self, fn: Any, *args: Any, client: Any = None) -> Any:
        cl = getattr(client, "client", None)
        try:
            out = fn(*args)
        except (SessionError, ParamError, ValueError) as exc:
            self._notify(cl, "Refused", str(exc))
            return None
        self._wake.set()
        return out

    def _on_run(self, event: Any) -> None:
        action = event.target.value
        s = self.session
        fn = {"Pause": s.pause, "Resume": s.resume, "Step": s.step, "Reset": s.reset}.get(action)
        if fn is not None:
            self._call(fn, client=event)

    def _on_source(self, event: Any) -> None:
        if event.client is None:
            return  # the echo of a server-side update
        value = self.dd_source.value
        if value == self.session.source:
            return
        try:
            self.session.set_source(value)
        except (SessionError, ValueError) as exc:
            self._notify(event.client, "Source refused", str(exc))
            self.dd_source.value = self.session.source

    def _on_record(self, event: Any) -> None:
        if event.client is None:
            return  # the echo of a server-side update
        want = bool(self.cb_record.value)
        if want == self.session.recording_state()["recording"]:
            return
        fn = self.session.start_recording if want else self.session.stop_recording
        self._call(fn, client=event)
        self._recording_dirty = True

    def _on_timeline(self, event: Any) -> None:
        if event.client is None or not self.session.reviewing:
            return
        frame = int(round(float(self.sl_timeline.value)))
        if frame != self.session.review_state()["frame"]:
            self._call(self.session.review_seek, frame, client=event)

    def _on_playback(self, event: Any) -> None:
        s = self.session
        action = event.target.value
        fn = {
            "Play": s.review_play,
            "Pause": s.review_pause,
            "Back": lambda: s.review_step(-1),
            "Forward": lambda: s.review_step(1),
        }.get(action)
        if fn is not None:
            self._call(fn, client=event)

    def _on_speed(self, event: Any) -> None:
        if event.client is None or not self.session.reviewing:
            return
        self._call(self.session.review_speed, float(self.dd_speed.value.rstrip("x")), client=event)

    def _on_loop(self, event: Any) -> None:
        if event.client is None or not self.session.reviewing:
            return
        self._call(self.session.review_loop, bool(self.cb_loop.value), client=event)

    def _on_review_mode(self, event: Any) -> None:
        if event.client is None or not self.session.reviewing:
            return
        mode = REVIEW_MODES.get(self.dd_review_mode.value)
        if mode is not None and mode != self.session.review_state()["mode"]:
            self._call(self.session.review_mode, mode, client=event)

    def _on_compare(self, event: Any) -> None:
        if not self.session.reviewing:
            self._notify(event.client, "Compare", "Open a recording first (source replay:...)")
            return
        if self._compare_busy:
            return
        self._compare_busy = True
        self.md_compare.content = "Comparing: re-running the recording twice..."

        def work() -> None:
            try:
                cmp = self.session.review_compare()
            except (SessionError, ValueError) as exc:
                self.md_compare.content = f"**Compare refused:** {exc}"
                return
            finally:
                self._compare_busy = False
            n = cmp["differing_frames"]
            self.md_compare.content = (
                f"{n} of {cmp['frames']} frames differ (a: recorded parameters, b: current)."
            )
            self.html_compare.content = compare_html(cmp)

        threading.Thread(target=work, name="otelo-compare", daemon=True).start()

    def _selected_recording(self, event: Any) -> str | None:
        rec_id = self.dd_recording.value
        if rec_id == _NONE:
            self._notify(event.client, "Recordings", "Choose a recording first")
            return None
        return str(rec_id)

    def _on_recording_action(self, event: Any) -> None:
        rec_id = self._selected_recording(event)
        if rec_id is None:
            return
        if event.target.value == "Open":
            try:
                path = self.session.catalog.path(rec_id)
            except CatalogError as exc:
                self._notify(event.client, "Open refused", str(exc))
                return
            self._call(self.session.set_source, f"replay:{path}", client=event)
        elif event.target.value == "Delete":
            try:
                self.session.delete_recording(rec_id)
            except (CatalogError, SessionError, OSError) as exc:
                self._notify(event.client, "Delete refused", str(exc))
                return
            self._notify(event.client, "Deleted", rec_id, color="green")
        self._mark_recordings()

    def _on_rename(self, event: Any) -> None:
        rec_id = self._selected_recording(event)
        if rec_id is None:
            return
        new = self.txt_rename.value.strip()
        try:
            self.session.rename_recording(rec_id, new)
        except (CatalogError, SessionError, OSError) as exc:
            self._notify(event.client, "Rename refused", str(exc))
            return
        self._notify(event.client, "Renamed", f"{rec_id} -> {new}", color="green")
        self._mark_recordings(select=new)

    def _mark_recordings(self, select: str | None = None) -> None:
        self._recordings_dirty = True
        if select is not None:
            self._rec_select = select
        self._wake.set()

    def _on_attend(self, event: Any) -> None:
        if event.target.value == "Release":
            self._call(self.session.attend, None, client=event)
            return
        value = self.dd_attend.value
        if value == _NONE:
            self._notify(event.client, "Attend", "Choose a target first")
            return
        try:
            tid = int(str(value).split()[1])
        except (IndexError, ValueError):
            return
        self._call(self.session.attend, tid, client=event)

    def _on_frustum_click(self, event: Any) -> None:
        """Map a click on the dominant frustum's image to a target (bbox contains it)."""
        snap = self.session.latest()
        if snap is None:
            return
        res = snap.result
        xy = self._click_to_pixel(event.ray_origin, event.ray_direction, res)
        if xy is None:
            return
        x, y = xy
        hit = self.session.target_at(x, y)
        if hit is None:
            self._notify(
                event.client, "Attend", f"No target at pixel ({x:.0f}, {y:.0f})", color="yellow"
            )
            return
        self._call(self.session.attend, hit, client=event)

    def _click_to_pixel(self, origin: Any, direction: Any, res: Any) -> tuple[float, float] | None:
        if origin is None or direction is None:
            return None
        w, h = res.image_size if res.image_size else self._image_size
        head = res.head
        (c_dom, r_dom), _ = camera_poses(
            head.tilt, head.verg_dom, head.verg_nondom, self._baseline()
        )
        o = BASE_TO_WORLD.T @ np.asarray(origin, float)
        d = BASE_TO_WORLD.T @ np.asarray(direction, float)
        oc = r_dom.T @ (o - c_dom)
        dc = r_dom.T @ d
        # the frustum's image plane (as viser draws it)
        y0 = math.tan(self._frustum_fov / 2.0)
        x0 = y0 * self._frustum_aspect
        vs = (x0 * y0 / 3.0) ** (1.0 / 3.0)
        zp = self._frustum_scale / vs
        if abs(dc[2]) < 1e-9:
            return None
        s = (zp - oc[2]) / dc[2]
        p = oc + s * dc
        xh, yh = x0 * zp, y0 * zp
        u, v = p[0] / xh, p[1] / yh
        if not (-1.0 <= u <= 1.0 and -1.0 <= v <= 1.0):
            return None
        return (u + 1.0) / 2.0 * w - 0.5, (v + 1.0) / 2.0 * h - 0.5

    def _on_save_preset(self, event: Any) -> None:
        name = self.txt_preset.value.strip()
        out = self._call(self.session.save_preset, name, client=event)
        if out is not None:
            self._notify(event.client, "Preset saved", f"{name} -> {out}", color="green")
            self._presets_dirty = True

    def _on_load_preset(self, event: Any) -> None:
        name = self.dd_preset.value
        if name == _NONE:
            return
        self._call(self.session.load_preset, name, client=event)

    def _on_param(self, name: str, kind: str, event: Any) -> None:
        handle = self._param_handles.get(name)
        if handle is None:
            return
        with self._plock:
            value = handle.value
            current = getattr(self.session.params, name)
            if _same(value, current):
                return  # the echo of a server-side update, or no change
            if kind == "int":
                value = int(round(float(value)))
            elif kind == "float":
                value = float(f"{float(value):.10g}")
            try:
                self.session.set_params({name: value})
            except (ParamError, SessionError, ValueError) as exc:
                self._set_error(f"**Refused:** {exc}")
                now = time.monotonic()
                if now - self._last_refusal.get(name, -1e9) > 3.0:  # one per drag, not per step
                    self._last_refusal[name] = now
                    self._notify(getattr(event, "client", None), f"Parameter {name}", str(exc))
                handle.value = getattr(self.session.params, name)
                return
            self._set_error("")

    def _set_error(self, text: str) -> None:
        self._error_text = text
        self.md_param_error.content = text
        self.md_param_error.visible = bool(text)

    def _force_plot(self) -> None:
        self._last_plot = 0.0
        self._wake.set()

    # --- the update thread -------------------------------------------------------------
    def _loop(self) -> None:
        period = 1.0 / IMAGE_HZ
        next_t = 0.0
        while not self._stop.is_set():
            self._wake.wait(0.25)
            self._wake.clear()
            if self._stop.is_set():
                break
            now = time.perf_counter()
            if now < next_t:
                time.sleep(next_t - now)
                now = time.perf_counter()
            next_t = now + period
            try:
                self._tick(now)
            except Exception:  # noqa: BLE001 - the console must keep running
                log.exception("console update failed")

    def _tick(self, now: float) -> None:
        # the new frame's images first: everything else may wait, they may not (latency)
        snap = self.session.latest()
        seq = self._frame_seq
        if snap is not None and seq != self._last_image_seq:
            self._last_image_seq = seq
            self._push_images(snap, now)
        if self._params_dirty:
            self._params_dirty = False
            self._sync_params()
        if self._presets_dirty:
            self._presets_dirty = False
            self._sync_presets()
        if self._control_dirty:
            self._control_dirty = False
            self._sync_control()
        if now - self._last_recordings_check >= 5.0:
            self._last_recordings_check = now
            self._recordings_dirty = True  # files may come from elsewhere (CLI, API)
        if self._recordings_dirty:
            self._recordings_dirty = False
            self._sync_recordings()
        if self._recording_dirty:
            self._recording_dirty = False
            self._sync_recording()
        if self._review_dirty:
            self._review_dirty = False
            self._sync_review()
        if now - self._last_plot >= 1.0 / PLOT_HZ:
            self._last_plot = now
            # at the plots' rate, not every tick: each GUI message costs every browser a
            # re-render (the frame number is drawn into the images every tick anyway)
            self.num_frame.value = int(self.session.frames_done)
            self._push_attention()
            self._push_status(snap)
            if self.session.recording_state()["recording"]:
                self._sync_recording()
        if now - self._last_metrics >= 1.0 / METRICS_HZ:
            self._last_metrics = now
            self._push_metrics()
            self._push_devices()

    def _sync_params(self) -> None:
        params = self.session.params
        with self._plock:
            for name, h in self._param_handles.items():
                v = getattr(params, name)
                if not _same(h.value, v):
                    h.value = v
        if self._error_text:
            self._set_error("")

    def _sync_recording(self) -> None:
        st = self.session.recording_state()
        if bool(self.cb_record.value) != st["recording"]:
            self.cb_record.value = st["recording"]
        self.cb_record.disabled = self.session.reviewing
        if st["recording"]:
            text = f"**Recording** to `{st['path']}` · {st['frames']} frames"
        elif self.session.reviewing:
            text = "Reviewing a recording: choose a live source to record."
        elif st["last"]:
            text = f"Not recording. Last: `{st['last']}`"
        else:
            text = "Not recording."
        if self.md_recording.content != text:
            self.md_recording.content = text

    def _sync_recordings(self) -> None:
        try:
            recs = self.session.list_recordings()
        except OSError:
            recs = []
        current = None
        if self.session.reviewing:
            current = str(self.session.runner.recording.path)
        self.html_recordings.content = recordings_html(recs, current)
        ids = tuple(r["id"] for r in recs) or (_NONE,)
        if tuple(self.dd_recording.options) != ids:
            keep = getattr(self, "_rec_select", None) or self.dd_recording.value
            self.dd_recording.options = ids
            if keep in ids:
                self.dd_recording.value = keep
        self._rec_select = None
        sources = tuple(self.session.sources())
        if tuple(self.dd_source.options) != sources:
            self.dd_source.options = sources
            if self.dd_source.value != self.session.source:
                self.dd_source.value = self.session.source

    def _sync_review(self) -> None:
        reviewing = self.session.reviewing
        for h in (
            self.sl_timeline,
            self.dd_speed,
            self.cb_loop,
            self.dd_review_mode,
            self.btn_recorded_params,
            self.btn_compare,
        ):
            h.disabled = not reviewing
        if not reviewing:
            self.md_review.content = review_markdown(None, None)
            return
        st = self.session.review_state()
        top = max(1, st["n_frames"] - 1)
        if self.sl_timeline.max != top:
            self.sl_timeline.max = top
        if int(self.sl_timeline.value) != st["frame"]:
            self.sl_timeline.value = st["frame"]
        speed = f"{st['speed']:g}x"
        if speed in SPEEDS and self.dd_speed.value != speed:
            self.dd_speed.value = speed
        if bool(self.cb_loop.value) != st["loop"]:
            self.cb_loop.value = st["loop"]
        label = next(k for k, v in REVIEW_MODES.items() if v == st["mode"])
        if self.dd_review_mode.value != label:
            self.dd_review_mode.value = label
        snap = self.session.latest()
        text = review_markdown(st, None if snap is None else snap.result)
        if self.md_review.content != text:
            self.md_review.content = text

    def _sync_presets(self) -> None:
        names = tuple(self.session.list_presets()) or (_NONE,)
        if tuple(self.dd_preset.options) != names:
            current = self.dd_preset.value
            self.dd_preset.options = names
            if current in names:
                self.dd_preset.value = current

    def _sync_control(self) -> None:
        st = self.session.control_state()
        if self.dd_source.value != st["source"]:
            if st["source"] not in self.dd_source.options:
                self.dd_source.options = tuple(self.session.sources())
            self.dd_source.value = st["source"]
        att = st.get("attending")
        if att is None:
            self.md_attending.visible = False
        else:
            self.md_attending.content = (
                f"> **Top-down attention: target {att}** (released when lost)"
            )
            self.md_attending.visible = True

    def _baseline(self) -> float:
        src = getattr(self.session.runner, "source", None)
        b = getattr(src, "baseline", None)
        return float(b) if b else 0.25

    def _pair_html(self) -> str:
        """The pair panel: two <img> on the API's MJPEG streams of :attr:`display`; a click
        on the dominant one posts its source pixel to ``/api/attend-at``."""
        if self._api_port is None:
            return "<p>No HTTP API runs with this console: the stereo pair is not shown.</p>"
        w, h = self._image_size
        tok = f"&token={quote(self._token)}" if self._token else ""
        api = api_base_js(self._api_port)
        height = round(PANEL_WIDTH * h / w)
        click = (
            "var r=this.getBoundingClientRect();"
            f"var x=(event.clientX-r.left)*{w}/r.width-0.5,"
            f"y=(event.clientY-r.top)*{h}/r.height-0.5;"
            "var m=document.getElementById('otelo-click');"
            f"fetch({api}+'/api/attend-at?x='+x.toFixed(1)+'&y='+y.toFixed(1)+'{tok}',"
            "{method:'POST'}).then(function(q){return q.json().then(function(j){"
            "m.textContent=q.ok?'Attending to target '+j.target_id:"
            "(j.detail&&j.detail[0]?j.detail[0].message:'refused');});})"
            ".catch(function(e){m.textContent='API unreachable: '+e;});"
        )

        def img(camera: str, caption: str, extra: str = "", cursor: str = "default") -> str:
            # innerHTML runs no <script>: the stream's address is set by the handler of the
            # placeholder's load error, from the page's own location
            path = f"/api/stream/{camera}.mjpg?view=console{tok}"
            load = f"this.onerror=null;this.src={api}+'{path}'"
            return (
                f'<figure style="margin:0"><img id="otelo-{camera}" crossorigin="anonymous" '
                f'src="data:," onerror="{load}" '
                f'width="{PANEL_WIDTH}" height="{height}" alt="{caption}" '
                f'style="display:block;background:#000;image-rendering:pixelated;cursor:{cursor}"{extra}>'
                f'<figcaption style="font-size:12px">{caption}</figcaption></figure>'
            )

        return (
            '<div style="display:flex;gap:8px">'
            + img("nondominant", "non-dominant (right camera)")
            + img(
                "dominant",
                "dominant (left camera): click a target to attend",
                f' title="Click a target to attend to it" onclick="{click}"',
                cursor="crosshair",
            )
            + '</div><div id="otelo-click" style="font-size:12px;min-height:1.3em"></div>'
        )

    def _push_images(self, snap: Any, now: float) -> None:
        res = snap.result
        params = self.session.params
        layers = [k for k, box in self._layer_boxes.items() if box.value]
        label = f"frame {res.frame}"
        h, w = snap.frame.dominant.shape
        if (w, h) != self._image_size:
            self._image_size = (w, h)
            self.html_pair.content = self._pair_html()
        scale = 2 if w <= PANEL_WIDTH else 1
        views = []
        for camera, image in (
            ("nondominant", snap.frame.nondominant),
            ("dominant", snap.frame.dominant),
        ):
            rgb = render_view(
                image, res, params, camera=camera, layers=layers, scale=scale, label=label
            )
            if self.frame_code:
                draw_frame_code(rgb, res.frame)
            views.append(rgb)
        nd, dom = views
        self.display.publish(res.frame, to_jpeg(dom), to_jpeg(nd))
        self.images_pushed += 1
        if getattr(snap, "seq", None) is not None:
            self._sync_review()
        hz = SCENE_RATES.get(self.dd_scene.value, 0.0)
        if hz > 0 and now - self._last_scene >= 1.0 / hz:
            self._last_scene = now
            self._push_scene(snap, dom, nd)

    def _push_scene(self, snap: Any, dom_img: np.ndarray, nd_img: np.ndarray) -> None:
        res = snap.result
        head = res.head
        (c_d, r_d), (c_n, r_n) = camera_poses(
            head.tilt, head.verg_dom, head.verg_nondom, self._baseline()
        )
        self.sc_dom.position = tuple(c_d)
        self.sc_dom.wxyz = tuple(vtf.SO3.from_matrix(r_d).wxyz)
        self.sc_nd.position = tuple(c_n)
        self.sc_nd.wxyz = tuple(vtf.SO3.from_matrix(r_n).wxyz)
        self.sc_lbl_dom.position = (float(c_d[0]), -0.12, 0.0)
        self.sc_lbl_nd.position = (float(c_n[0]), 0.2, 0.0)
        self.sc_dom.image = dom_img
        self.sc_nd.image = nd_img
        self.sc_tilt.wxyz = tuple(vtf.SO3.from_matrix(rot_tilt(head.tilt)).wxyz)
        a_d = r_d @ np.array([0.0, 0.0, 1.0])
        a_n = r_n @ np.array([0.0, 0.0, 1.0])
        fix, _conv = fixation_point(c_d, a_d, c_n, a_n)
        segs = np.array([[c_d, fix], [c_n, fix]], np.float32)
        if not _conv:
            segs = np.array([[c_d, c_d + 3.0 * a_d], [c_n, c_n + 3.0 * a_n]], np.float32)
        self.sc_axes.points = segs
        self.sc_fix.position = tuple(float(v) for v in fix)
        truth = getattr(snap.frame, "truth", None)
        parts = getattr(truth, "parts", None) if truth is not None else None
        if parts and self.cb_truth.value:
            pts = np.array([p.centre for p in parts.values()], np.float32).reshape(-1, 3)
            names = [p.object for p in parts.values()]
            objs = sorted(set(names))
            cols = np.array(
                [_hex_rgb(OBJECT_COLOURS[objs.index(n) % len(OBJECT_COLOURS)]) for n in names],
                np.uint8,
            )
            self.sc_truth.points = pts
            self.sc_truth.colors = cols
            self.sc_truth.visible = True
            key = ", ".join(
                f"<span style='color:{OBJECT_COLOURS[k % len(OBJECT_COLOURS)]}'>&#9679;</span> {n}"
                for k, n in enumerate(objs)
            )
            text = f"True objects (simulation): {key}"
            if self.md_truth.content != text:
                self.md_truth.content = text
        else:
            self.sc_truth.visible = False

    def _push_status(self, snap: Any) -> None:
        st = self.session.control_state()
        res = None if snap is None else snap.result
        motion = "-" if res is None else res.motion.replace("_", " ")
        txt = (
            f"**{'paused' if st['paused'] else 'running'}** · source `{st['source']}` · "
            f"motion: **{motion}** · tracked: {None if res is None else res.tracked_id} · "
            f"selected: {None if res is None else res.selected_id} · "
            f"{self.session.engine_rate():.1f} pairs/s"
        )
        if self.md_status.content != txt:
            self.md_status.content = txt
        if snap is not None:
            try:
                counts = self.session.state_dict().get("counts")
            except Exception:  # noqa: BLE001 - a frame replaced meanwhile
                counts = None
            self.md_head.content = head_markdown(res, counts)
        # attend dropdown: the targets of the latest frame
        ids = tuple(sorted(t.id for t in res.targets)) if res is not None else ()
        if ids != self._last_ids:
            self._last_ids = ids
            opts = tuple(f"target {i}" for i in ids) or (_NONE,)
            current = self.dd_attend.value
            self.dd_attend.options = opts
            if current in opts:
                self.dd_attend.value = current
        self._sync_control()

    def _push_attention(self) -> None:
        hist = self.session.history()
        latest = hist[-1] if hist else None
        raw = self.dd_mode.value == "raw"
        window = float(self.sl_window.value)
        t_end = latest.t if latest is not None else 0.0
        if latest is not None:
            hist = [s for s in hist if s.t >= t_end - window - 1e-9]
        self._plot_window = window
        # the latest frame with a non-empty list (it empties briefly, e.g. at a ballistic move)
        ref = next((s for s in reversed(hist) if s.targets), latest)
        ids = plot_ids(ref, 4, N_SLOTS)
        tracked = None if ref is None else ref.tracked_id
        selected = None if ref is None else ref.selected_id
        for i, (key, title, w_name, r_name) in enumerate(QUANTITIES):
            plot = self._plots[i]
            if len(hist) >= 2:
                t, per, trk, marks = series_values(hist, ids, key, raw)
                t = t - t_end
            else:
                t = np.array([-window, 0.0])
                per, trk, marks = [], np.full(2, np.nan), np.full(2, np.nan)
            slots = [per[k] if k < len(per) else np.full(t.shape, np.nan) for k in range(N_SLOTS)]
            yr = y_range([trk, *slots], self._yranges[i])
            if yr != self._yranges[i] or self._plot_window != self._scale_window[i]:
                self._yranges[i] = yr
                self._scale_window[i] = self._plot_window
                plot.scales = self._scales(self._plot_window, yr)
            top = yr[1] - 0.05 * (yr[1] - yr[0])
            marks = np.where(np.isfinite(marks), top, np.nan)
            cols = [fill_empty(trk), *[fill_empty(a) for a in slots], marks]
            skey = (tuple(ids), tracked, selected)
            if self._plot_series_key[i] != skey:
                self._plot_series_key[i] = skey
                plot.series = self._series_for(ids, tracked, selected)
            name = r_name if raw else w_name
            full = f"{title} — {name}"
            if plot.title != full:
                plot.title = full
            plot.data = (t, *cols)
        self.html_list.content = dynamic_list_html(
            latest,
            self.session.control_state().get("attending"),
            api_port=self._api_port,
            query=f"?token={quote(self._token)}" if self._token else "",
        )

    def _series_for(self, ids: list[int], tracked: int | None, selected: int | None) -> tuple:
        series = [
            viser.uplot.Series(label="t (s)"),
            viser.uplot.Series(label="tracked (at each t)", stroke="rgba(0,0,0,0.22)", width=7),
        ]
        for k in range(N_SLOTS):
            if k < len(ids):
                tid = ids[k]
                tag = " tracked" if tid == tracked else (" selected" if tid == selected else "")
                series.append(
                    viser.uplot.Series(
                        label=f"T{tid}{tag}",
                        stroke=target_colour(tid),
                        width=3.0 if tag else 1.25,
                        dash=() if tid == tracked or not tag else (6, 3),
                    )
                )
            else:
                series.append(viser.uplot.Series(label=" ", stroke="rgba(0,0,0,0)", width=1))
        series.append(
            viser.uplot.Series(
                label="reorientation",
                stroke="rgba(0,0,0,0)",
                width=1,
                points={"show": True, "size": 8, "fill": "#e00000", "stroke": "#e00000"},
            )
        )
        return tuple(series)

    def _push_devices(self) -> None:
        """Head driver and camera status (real devices only)."""
        lines = []
        head = getattr(self.session, "head", None)
        if head is not None and hasattr(head, "status"):
            st = head.status()
            lines.append(f"**Head**: {st.get('state', '?')} — {st.get('message') or 'ok'}")
        src = getattr(getattr(self.session, "runner", None), "source", None)
        status = getattr(src, "status", None)
        if callable(status) and not hasattr(src, "scene"):
            try:
                cams = status()
            except Exception as exc:  # noqa: BLE001 - a failing device is shown, not raised
                cams = {"error": str(exc)}
            lines.append(f"**Source**: `{_short_status(cams)}`")
        text = "  \n".join(lines)
        if self.md_devices.content != text:
            self.md_devices.content = text

    def _push_metrics(self) -> None:
        try:
            rep = self.session.metrics_dict()
        except RuntimeError:  # the engine changed the tables meanwhile: next time
            return
        self.html_metrics.content = metrics_html(rep)
        self.html_stages.content = stages_html(rep.get("stage_ms_recent", {}), rep.get("stage_ms"))


def _hex_rgb(colour: str) -> tuple[int, int, int]:
    c = colour.lstrip("#")
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


def _short_status(status: Any, limit: int = 300) -> str:
    """A one-line summary of a source's status dict (cameras: state, drops, skew)."""
    text = json.dumps(status, default=str) if not isinstance(status, str) else status
    return text if len(text) <= limit else text[: limit - 3] + "..."
