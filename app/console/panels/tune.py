"""Tab Tuning: studies of the attention function on recordings (:mod:`app.tune.service`).

Pick recordings of the folder and the fields to tune, start a study in the background, watch
its trials arrive (the score of each trial with the best so far; each field against the
score), apply the best set or any trial's to the live tracker, save it as a preset.
"""

from __future__ import annotations

import html
from typing import Any

import numpy as np
import viser

from app.session import SessionError
from app.tune.service import MAX_WORKERS, tuner_of

from .base import NONE, Ui

__all__ = ["TunePanel"]

BEST = "best"
"""The trial dropdown's entry for the study's best trial."""

WHOLE_STEPS = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0)
"""Tick steps of the trial-number axis: whole trials only (it had ticks at 0.5)."""


class TunePanel:
    """The Tuning tab's widgets, each with its callback beside it."""

    def __init__(self, ui: Ui, gui: Any) -> None:
        self.ui = ui
        self.job_id: int | None = None
        gui.add_markdown(
            "Re-runs recordings under candidate weights (Optuna TPE) and scores them: closed "
            "loop on recordings of `otelo run --record` (the simulator again, scored by its "
            "truth), open loop on the others, this console's included (the recorded images; "
            "weights that do not change what is tracked score the same). See `otelo tune`."
        )
        self.dd_add = gui.add_dropdown("recording", (NONE,), initial_value=NONE)
        self.btn_add = gui.add_button("Add recording")
        self.btn_add.on_click(self._on_add)
        self.txt_recordings = gui.add_text("recordings", "", hint="ids, comma-separated")
        self.txt_space = gui.add_text("fields", "a1,a2,a3,a4,a5", hint="FIELD or FIELD=LO:HI")
        self.num_trials = gui.add_number("trials", 10, min=1, max=500, step=1)
        self.num_workers = gui.add_number(
            "workers",
            1,
            min=1,
            max=MAX_WORKERS,
            step=1,
            hint="trials asked for and run at once, each in its own process (1: one by one)",
        )
        self.btn_start = gui.add_button_group("study", ("Start", "Stop"))
        self.btn_start.on_click(self._on_study)
        self.md_state = gui.add_markdown("No study yet.")
        self.plot_history = gui.add_uplot(
            (np.array([0.0, 1.0]), np.full(2, np.nan), np.full(2, np.nan)),
            (
                viser.uplot.Series(label="trial"),
                viser.uplot.Series(label="score", stroke="#1f77b4", width=0, points={"size": 6}),
                viser.uplot.Series(label="best so far", stroke="#d62728", width=2),
            ),
            title="Score against trial",
            scales={"x": {"time": False}, "y": {"auto": True}},
            axes=(
                viser.uplot.Axis(label="trial number", incrs=WHOLE_STEPS),
                viser.uplot.Axis(label="score"),
            ),
            legend={"show": True, "live": False},
            height=150,
            aspect=2.5,
        )
        self.dd_field = gui.add_dropdown("field plotted", ("a1",), initial_value="a1")
        self.dd_field.on_update(lambda _e: self.ui.mark("tune"))
        self.plot_field = gui.add_uplot(
            (np.array([0.0, 1.0]), np.full(2, np.nan)),
            (
                viser.uplot.Series(label="value"),
                viser.uplot.Series(label="score", stroke="#2ca02c", width=0, points={"size": 6}),
            ),
            title="Score against a1",
            scales={"x": {"time": False}, "y": {"auto": True}},
            axes=(viser.uplot.Axis(label="value of the field"), viser.uplot.Axis(label="score")),
            legend={"show": False, "live": False},
            height=150,
            aspect=2.5,
        )
        self.html_trials = gui.add_html(trials_html(None))
        self.dd_trial = gui.add_dropdown("trial", (BEST,), initial_value=BEST)
        self.btn_apply = gui.add_button("Apply to the live tracker", disabled=True)
        self.btn_apply.on_click(self._on_apply)
        self.txt_preset = gui.add_text("preset name", "tuned")
        self.btn_preset = gui.add_button("Save as preset", disabled=True)
        self.btn_preset.on_click(self._on_preset)

    # --- callbacks --------------------------------------------------------------------------
    def _on_add(self, event: Any) -> None:
        rec = self.dd_add.value
        if rec == NONE:
            self.ui.notify(event.client, "Tuning", "Choose a recording first")
            return
        have = [r for r in self.txt_recordings.value.split(",") if r.strip()]
        if rec not in have:
            self.txt_recordings.value = ",".join([*have, rec])

    def _on_study(self, event: Any) -> None:
        tuner = tuner_of(self.ui.session)
        if event.target.value == "Stop":
            if self.job_id is not None:
                self.ui.call(tuner.stop, self.job_id, client=event)
            return
        recs = [r.strip() for r in self.txt_recordings.value.split(",") if r.strip()]
        space = [s.strip() for s in self.txt_space.value.split(",") if s.strip()]

        def start() -> Any:
            return tuner.start(
                recs, space, trials=int(self.num_trials.value), workers=int(self.num_workers.value)
            )

        job = self.ui.call(start, client=event)
        if job is not None:
            self.job_id = job.id
            self.dd_field.options = tuple(job.config.space.names)
            self.dd_field.value = job.config.space.names[0]
            self.ui.mark("tune")

    def _trial(self) -> int | None:
        value = self.dd_trial.value
        return None if value == BEST else int(value)

    def _on_apply(self, event: Any) -> None:
        if self.job_id is None:
            self.ui.notify(event.client, "Tuning", "Start a study first")
            return
        tuner = tuner_of(self.ui.session)
        if self.ui.call(tuner.apply, self.job_id, self._trial(), client=event) is not None:
            self.ui.notify(event.client, "Applied", f"trial {self.dd_trial.value}", color="green")

    def _on_preset(self, event: Any) -> None:
        if self.job_id is None:
            self.ui.notify(event.client, "Tuning", "Start a study first")
            return
        tuner = tuner_of(self.ui.session)
        name = self.txt_preset.value.strip()
        path = self.ui.call(tuner.save_preset, self.job_id, name, self._trial(), client=event)
        if path is not None:
            self.ui.notify(event.client, "Saved", f"preset {name!r}", color="green")

    # --- updates (the console's update thread) -------------------------------------------
    def sync_recordings(self) -> None:
        """The recording dropdown from the recordings folder."""
        try:
            ids = tuple(r["id"] for r in self.ui.session.list_recordings()) or (NONE,)
        except (OSError, SessionError):
            ids = (NONE,)
        self.btn_add.disabled = ids == (NONE,)  # no recording to tune on
        if tuple(self.dd_add.options) != ids:
            keep = self.dd_add.value
            self.dd_add.options = ids
            if keep in ids:
                self.dd_add.value = keep

    def sync(self) -> None:
        """The study's state, plots, table and trial dropdown; Apply and Save as preset
        only once a trial has a score."""
        job = None if self.job_id is None else tuner_of(self.ui.session).jobs.get(self.job_id)
        d = None if job is None else job.to_dict()
        done = [] if d is None else [t for t in d["trials"] if t["score"] is not None]
        for h in (self.btn_apply, self.btn_preset):
            h.disabled = not done
        if d is None:
            return
        best = d["best"]
        best_text = "-" if best is None else f"{best['score']:.4f} (trial {best['number']})"
        workers = f"{d['workers']} worker" + ("s" if d["workers"] > 1 else "")
        self.md_state.content = (
            f"Study {d['id']}: **{d['state']}**, {len(d['trials'])}/{d['trials_wanted']} "
            f"trials on {workers}, best {best_text}"
            + (f". Error: {d['error']}" if d["error"] else "")
        )
        self._push_history(done)
        self._push_field(done)
        self.html_trials.content = trials_html(d)
        options = (BEST, *[str(t["number"]) for t in done])
        if tuple(self.dd_trial.options) != options:
            keep = self.dd_trial.value
            self.dd_trial.options = options
            self.dd_trial.value = keep if keep in options else BEST

    def _push_history(self, done: list[dict[str, Any]]) -> None:
        if not done:
            return
        x = np.array([t["number"] for t in done], dtype=float)
        y = np.array([t["score"] for t in done], dtype=float)
        self.plot_history.data = (x, y, np.maximum.accumulate(y))

    def _push_field(self, done: list[dict[str, Any]]) -> None:
        name = self.dd_field.value
        pts = sorted((t["values"][name], t["score"]) for t in done if name in t["values"])
        self.plot_field.title = f"Score against {name}"
        if pts:
            self.plot_field.data = (
                np.array([p[0] for p in pts], dtype=float),
                np.array([p[1] for p in pts], dtype=float),
            )


def trials_html(job: dict[str, Any] | None) -> str:
    """The trials of a study as a table (newest first), best marked."""
    if job is None or not job["trials"]:
        return "<p style='font-size:12px'>No trial yet.</p>"
    fields = job["space"]
    best = job["best"]["number"] if job["best"] else None
    head = "".join(f"<th>{html.escape(f)}</th>" for f in fields)
    rows = []
    for t in reversed(job["trials"]):
        score = "failed" if t["score"] is None else f"{t['score']:.4f}"
        cells = "".join(f"<td>{t['values'].get(f, 0):.4g}</td>" for f in fields)
        mark = " style='font-weight:bold'" if t["number"] == best else ""
        rows.append(
            f"<tr class='tune-trial'{mark}><td>{t['number']}</td><td>{score}</td>{cells}</tr>"
        )
    return (
        "<table style='font-size:12px;width:100%'><tr><th>trial</th><th>score</th>"
        f"{head}</tr>{''.join(rows)}</table>"
    )
