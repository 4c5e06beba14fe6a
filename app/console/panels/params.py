"""Tab Parameters: a control for every field of :class:`tracker.Params` (grouped as SPEC.md),
reset to the paper's values, presets.

The controls come from ``Params.fields_info()`` (range, unit, description, paper value): a
new field gets its control without a line here.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from app.session import SessionError
from tracker import GROUPS, ParamError, Params

from ..views import nice_step
from .base import NONE, Ui

__all__ = ["ParamsPanel"]


class ParamsPanel:
    """The Parameters tab's widgets, each with its callback beside it."""

    def __init__(self, ui: Ui, gui: Any) -> None:
        self.ui = ui
        session = ui.session
        self._lock = threading.RLock()  # serialises parameter changes and their echo
        self._handles: dict[str, Any] = {}
        self._error_text = ""
        self._last_refusal: dict[str, float] = {}
        self.md_param_error = gui.add_markdown("", visible=False)
        self.btn_reset_all = gui.add_button("Reset all to paper", hint="session.reset_params()")
        self.btn_reset_all.on_click(lambda e: ui.call(session.reset_params, client=e))
        with gui.add_folder("Presets"):
            self._build_presets(gui)
        params = session.params
        infos = Params.fields_info()
        for group, title in GROUPS.items():
            fields = [f for f in infos if f.group == group]
            if not fields:
                continue
            with gui.add_folder(title, expand_by_default=group == "attention"):
                btn = gui.add_button(f"Reset {group} to paper", hint=f"reset_params({group!r})")
                btn.on_click(lambda e, g=group: ui.call(session.reset_params, g, client=e))
                for f in fields:
                    self._handles[f.name] = self._control(gui, f, params)

    def _build_presets(self, gui: Any) -> None:
        self.txt_preset = gui.add_text("preset name", "my preset")
        self.btn_save = gui.add_button("Save preset")
        self.btn_save.on_click(self._on_save_preset)
        names = self.ui.session.list_presets() or [NONE]
        self.dd_preset = gui.add_dropdown("preset", tuple(names), initial_value=names[0])
        self.btn_load = gui.add_button("Load preset")
        self.btn_load.on_click(self._on_load_preset)

    def _on_save_preset(self, event: Any) -> None:
        name = self.txt_preset.value.strip()
        out = self.ui.call(self.ui.session.save_preset, name, client=event)
        if out is not None:
            self.ui.notify(event.client, "Preset saved", f"{name} -> {out}", color="green")
            self.ui.mark("presets")

    def _on_load_preset(self, event: Any) -> None:
        name = self.dd_preset.value
        if name == NONE:
            return
        self.ui.call(self.ui.session.load_preset, name, client=event)

    def _control(self, gui: Any, f: Any, params: Params) -> Any:
        """The control of field ``f`` (checkbox, dropdown or slider) and its callback."""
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

    def _on_param(self, name: str, kind: str, event: Any) -> None:
        handle = self._handles.get(name)
        if handle is None:
            return
        session = self.ui.session
        with self._lock:
            value = handle.value
            if _same(value, getattr(session.params, name)):
                return  # the echo of a server-side update, or no change
            if kind == "int":
                value = int(round(float(value)))
            elif kind == "float":
                value = float(f"{float(value):.10g}")
            try:
                session.set_params({name: value})
            except (ParamError, SessionError, ValueError) as exc:
                self._refused(name, exc, event)
                handle.value = getattr(session.params, name)
                return
            self._set_error("")

    def _refused(self, name: str, exc: Exception, event: Any) -> None:
        self._set_error(f"**Refused:** {exc}")
        now = time.monotonic()
        if now - self._last_refusal.get(name, -1e9) > 3.0:  # one per drag, not per step
            self._last_refusal[name] = now
            self.ui.notify(getattr(event, "client", None), f"Parameter {name}", str(exc))

    def _set_error(self, text: str) -> None:
        self._error_text = text
        self.md_param_error.content = text
        self.md_param_error.visible = bool(text)

    # --- updates (the console's update thread) -------------------------------------------
    def sync_params(self) -> None:
        """Every control to the session's parameters."""
        params = self.ui.session.params
        with self._lock:
            for name, h in self._handles.items():
                v = getattr(params, name)
                if not _same(h.value, v):
                    h.value = v
        if self._error_text:
            self._set_error("")

    def sync_presets(self) -> None:
        """The preset dropdown's names."""
        names = tuple(self.ui.session.list_presets()) or (NONE,)
        if tuple(self.dd_preset.options) != names:
            current = self.dd_preset.value
            self.dd_preset.options = names
            if current in names:
                self.dd_preset.value = current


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
