"""Tab Parameters: a control for every field of :class:`tracker.Params` (grouped as SPEC.md),
reset to the paper's values or to the start-up set, presets (built-in and saved).

The controls come from ``Params.fields_info()`` (label, allowed and tuning ranges, unit,
description, paper value; :mod:`tracker.controls`): a new field gets its control without a
line here. A number field has a slider over its tuning range (over the value's log10 where
the field is on a log scale) and a box, ``<name> (exact)``, taking any allowed value with its
full precision.

The box is a text input, applied once its text has stood for :data:`BOX_SETTLE_S`: a number
input sent every keystroke, so typing ``1000`` applied 1, 10 and 100 before the server
refused 1000, and it dropped the ``e`` of ``1e9`` and applied 19 (found by a new-user trial).
Now what was typed is applied whole, or refused whole with the field and its range named.
A text still being typed (:func:`unfinished`: empty, or ending in a sign, a point or an ``e``)
waits, and a refused text stays in the box, to be mended, beside a note saying which value
stays in force.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any

from app.session import SessionError
from tracker import GROUPS, ParamError, Params

from ..views import nice_step
from .base import NONE, Ui

__all__ = ["ParamsPanel"]

PAPER_SET = Params.preset("paper")
"""The paper's values, named in each control's hint (a field beyond the paper has one too,
the value that behaves as the paper did)."""


class ParamsPanel:
    """The Parameters tab's widgets, each with its callback beside it."""

    def __init__(self, ui: Ui, gui: Any) -> None:
        self.ui = ui
        session = ui.session
        self._lock = threading.RLock()  # serialises parameter changes and their echo
        self._handles: dict[str, Any] = {}
        self._error_text = ""
        self._last_refusal: dict[str, float] = {}
        self._noted: set[str] = set()  # the fields whose refusal note shows
        self._box_timers: dict[str, threading.Timer] = {}
        self.md_param_error = gui.add_markdown("", visible=False)
        self.btn_reset_all = gui.add_button(
            "Reset all to paper", hint="Every field to the paper's value (the preset paper)"
        )
        self.btn_reset_all.on_click(lambda e: ui.call(session.reset_params, client=e))
        self.btn_reset_start = gui.add_button(
            "Reset all to start-up set", hint="Every field to the set the console started with"
        )
        self.btn_reset_start.on_click(
            lambda e: ui.call(session.reset_params, None, "start-up", client=e)
        )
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
        # each field's value as its controls last showed it (:meth:`sync_params`)
        self._shown: dict[str, Any] = {name: getattr(params, name) for name in self._handles}

    def _build_presets(self, gui: Any) -> None:
        self.txt_preset = gui.add_text("preset name", "my preset")
        self.btn_save = gui.add_button("Save preset")
        self.btn_save.on_click(self._on_save_preset)
        names = self._preset_options()
        self.dd_preset = gui.add_dropdown(
            "preset",
            names,
            initial_value=self._option_in_force(names),
            hint="Load preset applies the one chosen; shown at first: the preset in force as "
            "the console started, if one is",
        )
        self.btn_load = gui.add_button("Load preset")
        self.btn_load.on_click(self._on_load_preset)

    def _on_save_preset(self, event: Any) -> None:
        name = self.txt_preset.value.strip()
        out = self.ui.call(self.ui.session.save_preset, name, client=event)
        if out is not None:
            self.ui.notify(event.client, "Preset saved", f"{name} -> {out}", color="green")
            self.ui.mark("presets")

    def _preset_options(self) -> tuple[str, ...]:
        """The dropdown's options: the built-in presets, then the saved ones."""
        session = self.ui.session
        return tuple(f"{n}{BUILTIN}" for n in session.builtin_presets()) + tuple(
            session.list_presets()
        )

    def _option_in_force(self, names: tuple[str, ...]) -> str:
        """The dropdown's option of the preset in force (:meth:`app.session.Session.
        preset_in_force`), else its first option."""
        found = self.ui.session.preset_in_force()
        if found is None:
            return names[0]
        name, built_in = found
        option = f"{name}{BUILTIN}" if built_in else name
        return option if option in names else names[0]

    def _on_load_preset(self, event: Any) -> None:
        name = self.dd_preset.value.removesuffix(BUILTIN)
        if name == NONE:
            return
        if self.ui.call(self.ui.session.load_preset, name, client=event) is not None:
            self.ui.notify(event.client, "Preset loaded", name, color="green")

    def _control(self, gui: Any, f: Any, params: Params) -> Field:
        """The controls of field ``f`` (checkbox, dropdown, or slider and number box) and
        their callbacks."""
        value = getattr(params, f.name)
        label = f.label or f.name
        hint = f"{f.name}: {f.description}"
        if f.type in ("float", "int"):
            hint += f". Allowed [{f.min:g}, {f.max:g}] {f.unit}".rstrip()
        paper = getattr(PAPER_SET, f.name)
        hint += f"; paper: {paper!r}" + ("" if paper == f.default else f", default: {f.default!r}")
        if f.type == "bool":
            h = gui.add_checkbox(label, bool(value), hint=hint)
            ctl = Field(f, h)
        elif f.type == "choice":
            h = gui.add_dropdown(label, tuple(f.choices), initial_value=value, hint=hint)
            ctl = Field(f, h)
        else:
            ctl = Field(f, _slider(gui, f, label, value, hint), _box(gui, f, value, hint))
            ctl.note = gui.add_markdown("", visible=False)
        ctl.main.on_update(lambda e, c=ctl: self._on_param(c, c.main, e))
        if ctl.box is not None:
            ctl.box.on_update(lambda e, c=ctl: self._on_box(c, e))
        return ctl

    def _on_box(self, ctl: Field, event: Any) -> None:
        """Apply the box's text once it has stood :data:`BOX_SETTLE_S` unchanged, unless it is
        a number still being typed (:func:`unfinished`)."""
        text = str(ctl.box.value)

        def settled() -> None:
            if str(ctl.box.value) == text and not unfinished(text):
                self._on_param(ctl, ctl.box, event)

        with self._lock:
            old = self._box_timers.pop(ctl.info.name, None)
            if old is not None:
                old.cancel()
            timer = threading.Timer(BOX_SETTLE_S, settled)
            timer.daemon = True
            self._box_timers[ctl.info.name] = timer
            timer.start()

    def _on_param(self, ctl: Field, src: Any, event: Any) -> None:
        session = self.ui.session
        name = ctl.info.name
        with self._lock:
            value = ctl.value_of(src)
            current = getattr(session.params, name)
            if _same(value, current) or ctl.echoes(src, current):
                return  # the echo of a server-side update, or no change
            try:
                session.set_params({name: value})
            except (ParamError, SessionError, ValueError) as exc:
                self._refused(name, exc, event)
                self._shown[name] = getattr(session.params, name)
                # the box keeps what was typed, to be mended (the note beside it says what
                # stays in force): put back, the next keys had been added to the old value
                ctl.show(self._shown[name], but=src if src is ctl.box else None)
                return
            self._shown[name] = value
            ctl.show(value, but=src)
            self._set_error("")

    def _refused(self, name: str, exc: Exception, event: Any) -> None:
        self._set_error(f"**Refused:** {exc}")
        for other in tuple(self._noted - {name}):  # one refusal shows: the latest
            self._handles[other].note.visible = False
            self._noted.discard(other)
        note = self._handles[name].note
        if note is not None:  # beside the field too: the tab's top may be far above it
            kept = _box_text(getattr(self.ui.session.params, name))
            note.content = f"⚠ **Refused:** {exc}. It stays {kept}."
            note.visible = True
            self._noted.add(name)
        now = time.monotonic()
        if now - self._last_refusal.get(name, -1e9) > 3.0:  # one per drag, not per step
            self._last_refusal[name] = now
            self.ui.notify(getattr(event, "client", None), f"Parameter {name}", str(exc))

    def _set_error(self, text: str) -> None:
        """The refusal at the tab's top; clearing it clears the fields' notes too."""
        self._error_text = text
        self.md_param_error.content = text
        self.md_param_error.visible = bool(text)
        if not text:
            with self._lock:
                for name in tuple(self._noted):
                    self._handles[name].note.visible = False
                self._noted.clear()

    # --- updates (the console's update thread) -------------------------------------------
    def sync_params(self) -> None:
        """The controls of every field whose value changed since they last showed it.

        A field that did not change is left alone: its box may hold text being typed (a
        late sync after a change of another field, or of this one, reset the box mid-word
        and dropped its refusal; found by CI on a loaded host). The refusal shown stays
        until a value changes."""
        params = self.ui.session.params
        with self._lock:
            changed = changed_fields(params, self._shown, self._handles)
            for name in changed:
                self._shown[name] = getattr(params, name)
                self._handles[name].show(self._shown[name])
        if changed and self._error_text:
            self._set_error("")

    def sync_presets(self) -> None:
        """The preset dropdown's names."""
        names = self._preset_options()
        if tuple(self.dd_preset.options) != names:
            current = self.dd_preset.value
            self.dd_preset.options = names
            if current in names:
                self.dd_preset.value = current


def changed_fields(params: Params, shown: dict[str, Any], names: Any) -> list[str]:
    """The fields among ``names`` whose value in ``params`` differs from ``shown`` (a field
    never shown counts as changed)."""
    return [n for n in names if n not in shown or not _same(shown[n], getattr(params, n))]


BUILTIN = " (built-in)"
"""Suffix of a built-in preset's name in the preset dropdown."""

BOX_SETTLE_S = 0.8
"""Seconds an exact-value box's text must stand unchanged before it is applied (module
docstring)."""


@dataclass
class Field:
    """The controls of one field: its main handle (slider, checkbox or dropdown) and, for a
    number, the exact-value box; the slider of a log-scale field holds log10 of the value."""

    info: Any
    main: Any
    box: Any = None
    note: Any = None  # under the box: why the last value typed there was refused

    def handles(self) -> tuple[Any, ...]:
        return (self.main,) if self.box is None else (self.main, self.box)

    def value_of(self, handle: Any) -> Any:
        """The field's value as ``handle`` gives it (the slider's log undone, ints rounded;
        the box's text as a number, or as typed if it is none, for the check to refuse)."""
        f, v = self.info, handle.value
        if handle is self.box:
            return _parsed(str(v), f.type)
        if f.type == "int":
            return int(round(float(v)))
        if f.type == "float":
            if handle is self.main and f.log:
                v = 10.0 ** float(v)
            return float(f"{float(v):.10g}")
        return v

    def echoes(self, handle: Any, value: Any) -> bool:
        """True if ``handle`` is the slider and shows ``value`` already: its update event is
        the echo of showing it."""
        if handle is not self.main or self.box is None:
            return False
        return _same(handle.value, _slider_value(self.info, value))

    def show(self, value: Any, but: Any = None) -> None:
        """Every handle (except ``but``) to ``value``; a slider's range first stretched to
        take it (:func:`slider_ends`)."""
        for h in self.handles():
            if h is but:
                continue
            if h is self.box:
                if not _same(_parsed(str(h.value), self.info.type), value):
                    h.value = _box_text(value)
                continue
            if h is self.main and self.box is not None:
                self._stretch(value)
                shown = _slider_value(self.info, value)
            else:
                shown = value
            if not _same(h.value, shown):
                h.value = shown

    def _stretch(self, value: Any) -> None:
        """The slider's ends to the tuning range stretched to ``value`` (log10 on a log
        scale), so that it never shows another value than the one in force."""
        lo, hi = slider_ends(self.info, value, self.main.step)
        if not (_same(self.main.min, lo) and _same(self.main.max, hi)):
            self.main.min, self.main.max = lo, hi


def tuning_range(f: Any) -> tuple[float, float]:
    """Field ``f``'s tuning range (its allowed range where it has none)."""
    return (f.tune_min, f.tune_max) if f.tune_min is not None else (f.min, f.max)


def slider_ends(f: Any, value: float, step: float) -> tuple[float, float]:
    """The ends (slider positions: log10 on a log scale) of field ``f``'s slider while it
    shows ``value``: its tuning range, stretched by whole ``step``s to take ``value`` when
    that lies beyond (set by the exact box, the API, a preset or a study), so that the
    steps still fall on the tuning range's grid (the slider counts them from its left
    end). A new-user trial found a4 = 2 shown as 0.5, the end of its 0..0.5 slider, with
    nothing saying so, and a nudge of the slider would have dropped it to 0.5."""
    lo, hi = _on_slider(f, tuning_range(f))
    v = _slider_value(f, value)
    if v < lo:
        lo = _tidy(lo - math.ceil((lo - v) / step - 1e-9) * step)
    if v > hi:
        hi = _tidy(hi + math.ceil((v - hi) / step - 1e-9) * step)
    return lo, hi


def _tidy(x: float) -> float:
    """``x`` without the float noise of adding steps (12 significant digits); ints stay."""
    return x if isinstance(x, int) else float(f"{x:.12g}")


def _on_slider(f: Any, values: tuple[float, float]) -> tuple[float, float]:
    """Values as positions on field ``f``'s slider: log10 on a log scale, ints rounded."""
    if f.log:
        return math.log10(values[0]), math.log10(values[1])
    if f.type == "int":
        return int(math.floor(values[0])), int(math.ceil(values[1]))
    return values


def _slider_value(f: Any, value: float) -> float:
    """Where ``value`` sits on field ``f``'s slider (log10 on a log scale; a value <= 0 at
    the left end, the exact box shows it)."""
    v = float(value)
    if f.log:
        return math.log10(v if v > 0.0 else tuning_range(f)[0])
    return int(v) if f.type == "int" else v


def log_marks(lo: float, hi: float) -> tuple[tuple[float, str], ...]:
    """The marks of a log-scale slider over ``lo..hi`` (both > 0): the ends and every power
    of ten between, each at its log10 and labelled with its value, not the logarithm (a
    new-user trial read the focal length's ends, 1.69897 and 3.30103, as its values)."""
    decades = range(math.ceil(math.log10(lo)), math.floor(math.log10(hi)) + 1)
    values = sorted({lo, hi, *(10.0**d for d in decades)})
    return tuple((math.log10(v), f"{v:g}") for v in values)


def _slider(gui: Any, f: Any, label: str, value: Any, hint: str) -> Any:
    """A slider over ``f``'s tuning range, stretched to ``value`` (:func:`slider_ends`;
    log10 of it on a log scale)."""
    t_lo, t_hi = tuning_range(f)
    if f.type == "int":
        step = 2 if f.odd else max(1, int(f.step or 1))
        lo, hi = slider_ends(f, value, step)
        return gui.add_slider(label, lo, hi, step, _slider_value(f, value), hint=hint)
    marks = None
    if f.log:
        marks = log_marks(t_lo, t_hi)
        step = nice_step(math.log10(t_lo), math.log10(t_hi))
        label = f"{label} (log10)"
    else:
        step = float(f.step) if f.step else nice_step(t_lo, t_hi)
    lo, hi = slider_ends(f, value, step)
    h = gui.add_slider(
        label, float(lo), float(hi), float(step), _slider_value(f, value), marks=marks, hint=hint
    )
    try:
        h.precision = min(6, max(int(h.precision), _decimals(step) + 1))
    except Exception:  # noqa: BLE001 - display precision only
        pass
    return h


def _box(gui: Any, f: Any, value: Any, hint: str) -> Any:
    """The exact-value box of a number field: any allowed value, full precision, as text
    (module docstring)."""
    return gui.add_text(f"{f.name} (exact)", _box_text(value), hint="Any allowed value. " + hint)


def unfinished(text: str) -> bool:
    """Whether a box's text is a number still being typed: empty, or ending in a sign, a
    point or an exponent's ``e`` (``0.`` is not yet 0, ``1e`` not yet 1). A new-user trial
    cleared a box to type another value and the pause refused the empty text; paused after
    ``0.``, the tracker ran with 0 for a moment."""
    t = text.strip().lower()
    return t == "" or t[-1] in "+-.e"


def _box_text(value: Any) -> str:
    return f"{value:.10g}" if isinstance(value, float) else str(value)


def _parsed(text: str, kind: str) -> Any:
    """A box's text as the field's number (an int field takes only integers), else the text
    itself (the parameter check then refuses it, naming the field and its range)."""
    try:
        v = float(text.strip())
    except ValueError:
        return text
    if kind == "int":
        return int(v) if v.is_integer() else v
    return float(f"{v:.10g}")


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
