"""Tab Attention: the paper's figure 11 live (one plot per quantity of eq. 11, weighted or
raw, reorientations marked) and the dynamic list."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import viser

from tracker.attention import raw_axis

from ..views import (
    QUANTITIES,
    REORIENTATION_COLOUR,
    dynamic_list_html,
    fill_empty,
    plot_ids,
    series_values,
    target_colour,
    y_range,
)
from .base import Ui

__all__ = ["AttentionPanel", "N_SLOTS", "DEFAULT_WINDOW_S", "RELAYOUT_S"]

RELAYOUT_S = 2.0
"""Seconds after which a plot whose scales have not changed is laid out again. The browser
lays a plot's fixed x axis out when the plot is made, and one made in the hidden tab showed no
x ticks until its y range next changed (2.5 s after the tab was opened, in a new-user trial);
new scales make it anew, laid out in view."""

N_SLOTS = 6
"""Target series per attention plot (>= 4 top targets plus the selected/tracked one)."""
DEFAULT_WINDOW_S = 10.0
TRACKED_WIDTH = 3.5
"""Line width (px) of the tracked (or selected) target: emphasis by width, not colour."""
OTHER_WIDTH = 2.0
"""Line width (px) of the other targets: thin, still readable beside the tracked one."""


class AttentionPanel:
    """The Attention tab's widgets and the plots' update."""

    def __init__(self, ui: Ui, gui: Any) -> None:
        self.ui = ui
        self.forced = False
        self.dd_mode = gui.add_dropdown(
            "values",
            ("weighted", "raw"),
            initial_value="weighted",
            hint="weighted: the terms of eq. 11; raw: the unweighted features",
        )
        self.dd_mode.on_update(lambda _e: self._force())
        self.sl_window = gui.add_slider(
            "window (s)", 2.0, 20.0, 1.0, DEFAULT_WINDOW_S, hint="Seconds of history plotted"
        )
        self.sl_window.on_update(lambda _e: self._force())
        self.md_plot_note = gui.add_markdown(
            "x: seconds before the latest frame. Broad grey band: the tracked target at each "
            "time; red dots: attentional reorientations. One colour per target id in every "
            "panel (the legend of each); the currently tracked target's line is the thickest "
            "(selected but not tracked: thick dashed). Weighted: the terms of eq. 11 (no "
            "unit); raw: the features, with their units."
        )
        self.plots = [
            self._add_plot(gui, i, title) for i, (_k, title, _w, _r) in enumerate(QUANTITIES)
        ]
        self._series_key: list[tuple] = [()] * len(QUANTITIES)
        self._yranges: list[tuple[float, float] | None] = [None] * len(QUANTITIES)
        self._y_names: list[str | None] = [None] * len(QUANTITIES)
        self._scale_window: list[float] = [DEFAULT_WINDOW_S] * len(QUANTITIES)
        self._laid_out: list[float] = [0.0] * len(QUANTITIES)  # monotonic s of the last layout
        self._nudged: list[bool] = [False] * len(QUANTITIES)
        self.html_list = gui.add_html(dynamic_list_html(None))

    def _add_plot(self, gui: Any, i: int, title: str) -> Any:
        x = np.array([-DEFAULT_WINDOW_S, 0.0])
        nan = np.array([np.nan, np.nan])
        series = _series_for([], None, None)
        return gui.add_uplot(
            (x, *([nan] * (len(series) - 1))),
            series,
            title=f"{title}",
            scales=_scales(DEFAULT_WINDOW_S),
            axes=_axes(QUANTITIES[i][2]),
            legend={"show": True, "live": False},
            padding=(14, 10, 0, 0),  # room above the top tick label
            height=190,
            aspect=1.6,
        )

    def _force(self) -> None:
        """Redraw the plots at the next tick (a changed mode or window)."""
        self.forced = True
        self.ui.wake.set()

    def push(self) -> None:
        """Every plot from the session's history, and the dynamic list."""
        hist = self.ui.session.history()
        latest = hist[-1] if hist else None
        raw = self.dd_mode.value == "raw"
        window = float(self.sl_window.value)
        t_end = latest.t if latest is not None else 0.0
        if latest is not None:
            hist = [s for s in hist if s.t >= t_end - window - 1e-9]
        # the latest frame with a non-empty list (it empties briefly, e.g. at a ballistic move)
        ref = next((s for s in reversed(hist) if s.targets), latest)
        ids = plot_ids(ref, 4, N_SLOTS)
        tracked = None if ref is None else ref.tracked_id
        selected = None if ref is None else ref.selected_id
        for i in range(len(QUANTITIES)):
            self._push_plot(i, hist, ids, (tracked, selected), t_end, window, raw)
        ui = self.ui
        self.html_list.content = dynamic_list_html(
            latest,
            ui.session.control_state().get("attending"),
            api_port=ui.api_port,
            query=ui.token_query("?"),
        )

    def _push_plot(
        self,
        i: int,
        hist: list[Any],
        ids: list[int],
        marked: tuple[int | None, int | None],
        t_end: float,
        window: float,
        raw: bool,
    ) -> None:
        key, title, w_name, _ = QUANTITIES[i]
        r_name = raw_axis(key, self.ui.session.params.timer_unit)
        plot = self.plots[i]
        if len(hist) >= 2:
            t, per, trk, marks = series_values(hist, ids, key, raw)
            t = t - t_end
        else:
            t = np.array([-window, 0.0])
            per, trk, marks = [], np.full(2, np.nan), np.full(2, np.nan)
        slots = [per[k] if k < len(per) else np.full(t.shape, np.nan) for k in range(N_SLOTS)]
        yr = y_range([trk, *slots], self._yranges[i])
        now = time.monotonic()
        changed = yr != self._yranges[i] or window != self._scale_window[i]
        if changed or now - self._laid_out[i] > RELAYOUT_S:
            # unchanged scales go out nudged every other time: equal ones would be ignored
            self._nudged[i] = not changed and not self._nudged[i]
            self._yranges[i] = yr
            self._scale_window[i] = window
            self._laid_out[i] = now
            plot.scales = _scales(window, yr, nudge=self._nudged[i])
        top = yr[1] - 0.05 * (yr[1] - yr[0])
        marks = np.where(np.isfinite(marks), top, np.nan)
        cols = [fill_empty(trk), *[fill_empty(a) for a in slots], marks]
        skey = (tuple(ids), *marked)
        if self._series_key[i] != skey:
            self._series_key[i] = skey
            plot.series = _series_for(ids, *marked)
        full = f"{title} ({'raw' if raw else 'weighted'})"
        y_name = r_name if raw else w_name
        if plot.title != full or self._y_names[i] != y_name:
            plot.title = full
            self._y_names[i] = y_name
            plot.axes = _axes(y_name)
        plot.data = (t, *cols)


def _scales(
    window: float, yr: tuple[float, float] = (-1.0, 1.0), *, nudge: bool = False
) -> dict[str, Any]:
    """The plots' scales: x the window before the latest frame, y ``yr``. ``nudge`` moves the
    y range's top by a part in 10^9 (not seen), so that the browser lays the plot out
    again (:data:`RELAYOUT_S`)."""
    top = float(yr[1]) + (1e-9 * (float(yr[1]) - float(yr[0])) if nudge else 0.0)
    return {
        "x": {"time": False, "range": (-float(window), 0.0)},
        "y": {"auto": False, "range": (float(yr[0]), top)},
    }


def _axes(y_label: str) -> tuple[Any, ...]:
    """x: seconds before the latest frame; y: the quantity (``y_label``, with its unit)."""
    return (
        viser.uplot.Axis(label="t − t_latest (s)", size=34, labelSize=16),
        viser.uplot.Axis(label=y_label, size=56, labelSize=16),
    )


def _series_for(ids: list[int], tracked: int | None, selected: int | None) -> tuple:
    """uPlot series: time, the tracked target, :data:`N_SLOTS` targets, reorientations."""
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
                    width=TRACKED_WIDTH if tag else OTHER_WIDTH,
                    dash=() if tid == tracked or not tag else (6, 3),
                )
            )
        else:
            series.append(viser.uplot.Series(label=" ", stroke="rgba(0,0,0,0)", width=1))
    series.append(
        # width 0: no line between the dots; uPlot's legend marker then takes the points'
        # stroke (it had taken the transparent line's: an entry with no marker)
        viser.uplot.Series(
            label="reorientation",
            stroke=REORIENTATION_COLOUR,
            width=0,
            points={
                "show": True,
                "size": 8,
                "width": 2,
                "fill": REORIENTATION_COLOUR,
                "stroke": REORIENTATION_COLOUR,
            },
        )
    )
    return tuple(series)
