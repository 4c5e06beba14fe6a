"""Tab Head: 3-D view rate, emergency stop (a real head), devices, angles and counts."""

from __future__ import annotations

import json
from typing import Any

from ..views import head_markdown
from .base import Ui

__all__ = ["HeadPanel", "SCENE_RATES", "DEFAULT_SCENE_RATE"]

SCENE_RATES = {"live (10 Hz)": 10.0, "slow (2 Hz)": 2.0, "paused": 0.0}
DEFAULT_SCENE_RATE = "slow (2 Hz)"
"""Default redraw rate of the 3D view. Measured on this 2-core machine without GPU (the
latency part of `otelo bench --console`, one Chromium page, software WebGL): frame-to-screen
p95 at 25 fps 12 ms with the view paused, 33 ms at 2 Hz, 44-47 ms at 10 Hz. Each update opens
a short window of continuous frames in viser's client (16 WebGL renders/s at 2 Hz, 29 at
10 Hz), CPU that a GPU-less machine shares with the engine: 2 Hz by default, and a lab
browser with a GPU can take "live"."""


class HeadPanel:
    """The Head tab's widgets (the 3-D view itself is :class:`app.console.scene.HeadScene`)."""

    def __init__(self, ui: Ui, gui: Any) -> None:
        self.ui = ui
        self.dd_scene = gui.add_dropdown(
            "3D view",
            tuple(SCENE_RATES),
            initial_value=DEFAULT_SCENE_RATE,
            hint="How often the 3D head view is redrawn. Without a GPU (software WebGL) "
            "each redraw takes the browser's CPU: keep it slow or paused there.",
        )
        self.md_devices = gui.add_markdown("")
        head = getattr(ui.session, "head", None)
        if head is not None and hasattr(head, "estop"):
            # a real head: the emergency stop halts all axes and holds until released
            self.btn_estop = gui.add_button(
                "EMERGENCY STOP", color="red", hint="Halts all axes at once; holds until released"
            )
            self.btn_estop.on_click(lambda e: ui.call(head.estop, client=e))
            self.btn_release = gui.add_button("Release emergency stop")
            self.btn_release.on_click(lambda e: ui.call(head.release, client=e))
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

    def scene_hz(self) -> float:
        """The chosen redraw rate of the 3-D view (0: paused)."""
        return SCENE_RATES.get(self.dd_scene.value, 0.0)

    def push_head(self, res: Any) -> None:
        """Motion, angles, velocities and encoder counts of the latest frame."""
        try:
            counts = self.ui.session.state_dict().get("counts")
        except Exception:  # noqa: BLE001 - a frame replaced meanwhile
            counts = None
        self.md_head.content = head_markdown(res, counts)

    def push_devices(self) -> None:
        """Head driver and camera status (real devices only)."""
        lines = []
        session = self.ui.session
        head = getattr(session, "head", None)
        if head is not None and hasattr(head, "status"):
            st = head.status()
            lines.append(f"**Head**: {st.get('state', '?')} — {st.get('message') or 'ok'}")
        src = getattr(getattr(session, "runner", None), "source", None)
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


def _short_status(status: Any, limit: int = 300) -> str:
    """A one-line summary of a source's status dict (cameras: state, drops, skew)."""
    text = json.dumps(status, default=str) if not isinstance(status, str) else status
    return text if len(text) <= limit else text[: limit - 3] + "..."
