"""Tab Metrics: the paper's per-target table, reorientations, pairs/s, ms per stage."""

from __future__ import annotations

from typing import Any

from ..views import metrics_html, stages_html
from .base import Ui

__all__ = ["MetricsPanel"]


class MetricsPanel:
    """The Metrics tab: two HTML tables, redrawn from :meth:`Session.metrics_dict`."""

    def __init__(self, ui: Ui, gui: Any) -> None:
        self.ui = ui
        self.html_metrics = gui.add_html("<p>No frame yet.</p>")
        self.html_stages = gui.add_html("")

    def push(self) -> None:
        """Both tables from the session's metrics."""
        try:
            rep = self.ui.session.metrics_dict()
        except RuntimeError:  # the engine changed the tables meanwhile: next time
            return
        self.html_metrics.content = metrics_html(rep)
        self.html_stages.content = stages_html(rep.get("stage_ms_recent", {}), rep.get("stage_ms"))
