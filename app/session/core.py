"""The :class:`Session`: one source, one tracker, one runner, shared by every interface."""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tracker import FrameResult, ParamError, Params
from tracker.params import PRESETS

from ..loop import Runner
from .errors import SessionError
from .events import Events
from .presets import PresetStore
from .recordings import RecordingControls
from .review import ReviewControls
from .sources import REPLAY_PREFIX, SOURCES, SourceOptions, close_source, open_runner
from .summaries import (
    FrameSummary,
    Rates,
    angle_ranges,
    angles_deg,
    attend_state,
    limit_warnings,
    summarise,
    target_in,
    target_status,
    tracked_measured,
)

__all__ = ["Session"]


RECENT_FRAMES = 256
"""Frames whose targets a click or an attend request may name (the browser shows a frame a
little older than the engine's latest)."""


class Session(ReviewControls, RecordingControls):
    """Engine, source and controls of one live experiment.

    Parameters
    ----------
    source : str
        One of :data:`SOURCES`.
    fps : float
        Frame rate of the simulated cameras (live: frames are paced in real time).
    seed : int
        Simulator seed.
    realtime : bool
        Pace the loop at ``fps`` (live mode); False runs as fast as possible.
    params : Params, optional
        Initial parameters (default: the preset for ``fps``).
    presets_dir : Path
        Folder of named parameter presets (JSON files).
    recordings_dir : Path
        Default folder of recordings (listed as ``replay:`` sources).
    history_s : float
        Seconds of frame summaries kept for the time-series plots.
    head : optional
        A head driver for camera sources (``read()``/``command()``/``stop()``).
    engine_process : bool
        Run a simulated head's closed loop in its own process
        (:class:`app.loop.process.ProcessRunner`, the default: the servers' threads
        then do not share the engine's interpreter lock) or in a thread of this one.

    Review of a recording (source ``replay:<path>``): the session drives an
    :class:`app.recordings.review.ReviewRunner` instead of the simulator's runner; every view
    works on the replayed frames. Timeline: :meth:`review_state`, :meth:`review_seek`,
    :meth:`review_play`, :meth:`review_pause`, :meth:`review_step`, :meth:`review_speed`,
    :meth:`review_loop`, :meth:`review_mode` (``as_recorded`` shows the recorded results;
    ``rerun`` feeds the recorded pairs to a tracker with the current parameters),
    :meth:`review_wait`, :meth:`review_recorded_params` and :meth:`review_compare`
    (:mod:`app.session.review`). Each raises :class:`SessionError` when the source is not a
    recording or a value is out of range. Recording and the recordings folder:
    :meth:`start_recording`, :meth:`list_recordings`, :meth:`rename_recording`,
    :meth:`delete_recording` (:mod:`app.session.recordings`).
    """

    runner: Runner

    def __init__(
        self,
        source: str = "sim:B",
        *,
        fps: float = 25.0,
        seed: int = 1,
        realtime: bool = True,
        params: Params | None = None,
        presets_dir: Path | str = "presets",
        recordings_dir: Path | str = "recordings",
        history_s: float = 20.0,
        head: Any = None,
        engine_process: bool = True,
    ) -> None:
        self.engine_process = engine_process
        self.head = head
        self.fps = float(fps)
        self.seed = int(seed)
        self.realtime = realtime
        self._presets = PresetStore(presets_dir)
        self._initial = params if params is not None else Params.preset(Params.rate_preset(fps))
        self._events = Events()
        self._history: deque[FrameSummary] = deque(maxlen=max(10, int(history_s * fps)))
        self._hist_lock = threading.Lock()
        self._rates = Rates()
        self._recent: deque[FrameResult] = deque(maxlen=RECENT_FRAMES)
        self._release: tuple[int, float] | None = None  # (id, t) of the last release by loss
        self.params_version = 0
        self.recordings_dir = Path(recordings_dir)
        self._recorder: Any = None
        self._last_recording: str | None = None
        self._last_lock = threading.Lock()  # _last_recording: stop, rename and delete
        self._source = ""
        self._live_paused = False
        self._compare_cache: tuple[tuple[str, str], dict[str, Any]] | None = None
        self._compare_runs: dict[str, Any] = {}
        self._catalog: Any = None
        self._install(source, self._make_runner(source, self._initial))

    @property
    def presets_dir(self) -> Path:
        """Folder of the named parameter presets."""
        return self._presets.folder

    @presets_dir.setter
    def presets_dir(self, folder: Path | str) -> None:
        self._presets = PresetStore(folder)

    # --- source ---------------------------------------------------------------------------
    def _make_runner(self, source: str, params: Params) -> Runner:
        """The runner of ``source`` (nothing of the session changes); SessionError if not."""
        opts = SourceOptions(
            self.fps, self.seed, self.realtime, self.engine_process, self.head, self.recordings_dir
        )
        runner = open_runner(source, params, opts)
        listen = getattr(runner, "add_state_listener", None)
        if callable(listen):  # a review: its timeline changes by itself while playing
            listen(lambda: self._emit("review", self.review_state()))
        return runner

    def _install(self, source: str, runner: Runner) -> None:
        runner.add_listener(self._on_frame)
        self.runner = runner
        self._source = source
        self._forget_run()

    def _forget_run(self) -> None:
        """Forget what the interfaces keep of the run: its history, rates, recent results
        and release (a new source, or a reset)."""
        with self._hist_lock:
            self._history.clear()
        self._rates.clear()
        self._recent.clear()
        self._release = None

    @property
    def source(self) -> str:
        """The current source spec."""
        return self._source

    @property
    def reviewing(self) -> bool:
        """Whether the source is a recording (review mode)."""
        return self._source.startswith(REPLAY_PREFIX)

    def sources(self) -> list[str]:
        """The live sources, then ``replay:<path>`` of every readable recording of
        :attr:`recordings_dir` (newest first); the current source is always listed."""
        out = list(SOURCES)
        try:
            recs = self.catalog.list()
        except OSError:
            recs = []
        for r in recs:
            if r.get("readable"):
                out.append(REPLAY_PREFIX + str(self.recordings_dir / r["name"]))
        if self._source and self._source not in out:
            out.append(self._source)
        return out

    def set_source(self, source: str) -> None:
        """Switch to another source (the tracker starts afresh, parameters are kept).

        ``replay:<path>`` opens a recording for review (paused at its first frame, mode
        ``as_recorded``); a path that is not found as given is looked for in
        :attr:`recordings_dir` (``.mcap`` may be left out). A missing, unreadable or invalid
        file raises :class:`SessionError` (field ``source``) with the reader's one-line
        message, and nothing changes.
        """
        runner = self._make_runner(source, self.params)  # refuses before anything changes
        self.stop_recording()
        old = self.runner
        if old is not None:
            if not self.reviewing:
                self._live_paused = old.paused
            old.stop()
            close_source(old)
        self._install(source, runner)
        if self.reviewing:
            runner.start(paused=True)
            self._review().seek(0)
        else:
            runner.start(paused=self._live_paused)
        self._emit("source", {"source": source})
        if self.reviewing:
            self._emit("review", self.review_state())

    # --- lifecycle --------------------------------------------------------------------------
    def start(self, *, paused: bool = False) -> None:
        """Start the loop (paused or running)."""
        self.runner.start(paused=paused)

    def stop(self) -> None:
        """Finish any recording, stop the loop and release the source."""
        self.stop_recording()
        self.runner.stop()
        close_source(self.runner)

    # --- parameters ---------------------------------------------------------------------------
    @property
    def params(self) -> Params:
        """The tracker's parameters now."""
        return self.runner.tracker.params

    def set_params(self, changes: dict[str, Any], *, replace: bool = False) -> Params:
        """Apply a validated parameter change from the next frame (all or nothing).

        ``replace=True`` takes ``changes`` as the whole set (missing fields: defaults).
        Raises :class:`tracker.ParamError` naming the field and its range; nothing changes
        then.
        """
        if not isinstance(changes, dict):
            raise ParamError("params", "expected an object of parameter fields")
        if replace:
            new = Params.from_dict(changes)
        else:
            new = Params.from_dict({**self.params.to_dict(), **changes})
        return self._apply(new)

    def _apply(self, new: Params) -> Params:
        with self.runner.locked():
            self.runner.set_params(new)
            if self._recorder is not None:
                self._recorder.params_changed(new)
        self.params_version += 1
        self._emit("params", new.to_dict())
        return new

    def reset_params(self, group: str | None = None, to: str = "paper") -> Params:
        """Back to the paper's values (``to="paper"``: :data:`tracker.params.PAPER`, the
        preset ``paper``) or to the set the session started with (``to="start-up"``), for
        every field or one group of fields."""
        targets = {"paper": Params.preset("paper"), "start-up": self._initial}
        if to not in targets:
            raise SessionError("to", f"must be one of {list(targets)}; got {to!r}")
        paper = targets[to]
        if group is None:
            return self._apply(paper)
        names = [f.name for f in Params.fields_info() if f.group == group]
        if not names:
            groups = sorted({f.group for f in Params.fields_info()})
            raise SessionError("group", f"must be one of {groups}; got {group!r}")
        return self.set_params({n: getattr(paper, n) for n in names})

    # --- presets ------------------------------------------------------------------------------
    def list_presets(self) -> list[str]:
        """The saved presets' names."""
        return self._presets.names()

    @staticmethod
    def builtin_presets() -> list[str]:
        """The built-in presets' names (:data:`tracker.params.PRESETS`: ``paper``, ``25fps``,
        ``identity``)."""
        return list(PRESETS)

    def preset_in_force(self) -> tuple[str, bool] | None:
        """The first preset whose values are the current parameters, built-in ones first, as
        ``(name, built_in)``; None when none is. (The console's preset list had shown
        ``paper`` while the default console ran ``identity``.)"""
        now = self.params
        for name in PRESETS:
            if Params.preset(name) == now:
                return name, True
        for name in self._presets.names():
            try:
                if self._presets.load(name) == now:
                    return name, False
            except (SessionError, ParamError):  # a saved file that no longer reads: not it
                continue
        return None

    def save_preset(self, name: str) -> Path:
        """Save the current parameters as preset ``name``; its file. A built-in preset's name
        is refused (it would hide the built-in set)."""
        path = self._presets.save(name, self.params)
        self._emit("presets", self.list_presets())
        return path

    def load_preset(self, name: str) -> Params:
        """Make preset ``name`` (saved, or built-in) the current parameters."""
        saved = name not in PRESETS or name in self._presets.names()
        new = self._apply(self._presets.load(name) if saved else Params.preset(name))
        self._operator("preset", name=name)
        return new

    # --- run control --------------------------------------------------------------------------
    def _controlled(self, action: str, **fields: Any) -> None:
        self._operator(action, **fields)
        self._emit("control", self.control_state())
        self._review_echo()

    def pause(self) -> None:
        """Hold the loop at the current frame."""
        self.runner.pause()
        self._controlled("pause")

    def resume(self) -> None:
        """Run again; the rate is measured afresh (the pause is no part of it)."""
        if self.runner.paused:
            self._rates.clear()
        self.runner.resume()
        self._controlled("resume")

    def step(self, n: int = 1) -> None:
        """Advance ``n`` frames; pauses first if running."""
        r = self.runner
        if not r.paused:
            r.pause()
        r.request_step(n)
        self._controlled("step", n=n)

    def reset(self) -> None:
        """Back to the first frame with a fresh tracker (a review: its first frame)."""
        if self.reviewing:
            self.runner.reset()
            self._emit("control", self.control_state())
            self._emit("review", self.review_state())
            return
        if self._recorder is not None:  # a recording holds one run from a fresh tracker
            self.stop_recording()
        self.runner.reset()
        self._forget_run()  # frame, attend and the click's frame belong to the old run
        self._emit("control", self.control_state())

    def _no_review(self, field: str, what: str) -> None:
        if self.reviewing:
            raise SessionError(
                field,
                f"{what} is not available while reviewing a recording (the re-run applies the "
                "recorded operator actions); switch to a live source",
            )

    def static_search(self) -> None:
        """Empty the dynamic list and return to static search."""
        self._no_review("action", "static search")
        with self.runner.locked():
            self.runner.tracker.force_static_search()
            self._operator("static-search")
        self._emit("control", self.control_state())

    def home(self) -> None:
        """Send the head home (the centre, :data:`tracker.fixation.HOME`); static search
        resumes there."""
        self._no_review("action", "home")
        with self.runner.locked():
            self.runner.tracker.go_home()
            self._operator("home")
        self._emit("control", self.control_state())

    def attend(self, target_id: int | None) -> None:
        """Top-down attention to a target of one of the last :data:`RECENT_FRAMES` frames
        (None releases); the tracker holds it through re-identification until it is released
        or its target is lost longer than ``memory_s``."""
        self._no_review("target_id", "top-down attention")
        if target_id is not None:
            ids = sorted({t.id for r in list(self._recent) for t in r.targets})
            if target_id not in ids:
                raise SessionError(
                    "target_id", f"no target {target_id} in the last frames; targets: {ids}"
                )
        self._release = None
        with self.runner.locked():
            self.runner.tracker.attend(target_id)
            if target_id is None:
                self._operator("release")
            else:
                self._operator("attend", target_id=target_id)
        self._emit("control", self.control_state())

    def target_at(self, x: float, y: float) -> int | None:
        """The target of the latest frame under pixel (x, y) of the dominant image.

        UI picking, not part of the paper: the target whose box (grown by 2 px) holds the
        point or whose centroid is within 8 px, the nearest centroid first; None if none.
        """
        snap = self.latest()
        return target_in(None if snap is None else snap.result, x, y)

    def attend_at(self, x: float, y: float, frame: int | None = None) -> int:
        """Attend to the target under (x, y) of tracker frame ``frame`` (the one the browser
        shows; default the latest), :func:`target_in`; SessionError if none is there."""
        for name, v in (("x", x), ("y", y)):
            if not isinstance(v, int | float) or not math.isfinite(v):
                raise SessionError(name, f"must be a finite number of pixels; got {v!r}")
        res = self.result_of(frame)
        if res is not None:
            w, h = res.image_size
            for name, v, top in (("x", x, w), ("y", y, h)):
                if not -0.5 <= v <= top - 0.5:
                    raise SessionError(name, f"must be in [-0.5, {top - 0.5:g}]; got {v:g}")
        tid = target_in(res, x, y)
        if tid is None:
            raise SessionError("target", f"no target at pixel ({x:.0f}, {y:.0f})")
        self.attend(tid)
        return tid

    def holds(self, frame: int) -> bool:
        """Whether the result of tracker frame ``frame`` is among the last kept."""
        return any(r.frame == frame for r in list(self._recent))

    def result_of(self, frame: int | None) -> FrameResult | None:
        """The result of tracker frame ``frame`` among the last :data:`RECENT_FRAMES` (None:
        the latest; SessionError if that frame is not kept)."""
        recent = list(self._recent)
        if frame is None:
            return recent[-1] if recent else None
        for res in reversed(recent):
            if res.frame == frame:
                return res
        span = f"[{recent[0].frame}, {recent[-1].frame}]" if recent else "none yet"
        raise SessionError("frame", f"must be one of the last frames {span}; got {frame}")

    def control_state(self) -> dict[str, Any]:
        """paused, frame (the latest result's engine frame, as the images, the event stream
        and ``result.frame`` give it; None before one), frames_done (how many frames since
        the source opened), source, attending (with ``attend``: its state in words and
        figures), recording."""
        r = self.runner
        latest = self._recent[-1] if self._recent else None
        return {
            "paused": r.paused,
            "frame": None if latest is None else latest.frame,
            "frames_done": r.frames_done,
            "source": self._source,
            "attending": r.tracker.attending,
            "attend": attend_state(latest, r.tracker.attending, self._release),
            "recording": self._recorder is not None,
        }

    # --- frames -------------------------------------------------------------------------------
    def latest(self) -> Any:
        """The latest :class:`app.loop.thread.Snapshot` (None before the first frame)."""
        return self.runner.latest()

    @property
    def frames_done(self) -> int:
        """Frames processed since the source opened (or was reset)."""
        return self.runner.frames_done

    def history(self) -> list[FrameSummary]:
        """The summaries of the processed frames of the last ``history_s`` seconds."""
        with self._hist_lock:
            return list(self._history)

    def _on_frame(self, snap: Any) -> None:
        res = snap.result
        self._rates.add(res)
        self._recent.append(res)
        if res.released_id is not None:
            self._release = (res.released_id, res.t)
        if getattr(snap, "jump", False):  # review: a seek, the history is rebuilt
            n = self._history.maxlen or 500
            past = self._review().recent_results(snap.seq, n)
            hist = [summarise(r) for r in past if r.processed]
            with self._hist_lock:
                self._history.clear()
                self._history.extend(hist)
        elif res.processed:
            summary = summarise(res)
            with self._hist_lock:
                self._history.append(summary)
        self._emit("frame", snap)

    # --- events ---------------------------------------------------------------------------
    def subscribe(self, fn: Callable[[str, Any], None]) -> Callable[[], None]:
        """Call ``fn(kind, payload)`` on every event; returns the unsubscribe function.

        Kinds: ``frame`` (a :class:`Snapshot`, from the engine thread: keep it short),
        ``params`` (dict), ``control`` (dict), ``source`` (dict), ``presets`` (list),
        ``recording`` (:meth:`recording_state`), ``recordings`` (:meth:`list_recordings`,
        after a rename or delete) and ``review`` (:meth:`review_state`).
        """
        return self._events.subscribe(fn)

    def _emit(self, kind: str, payload: Any) -> None:
        self._events.emit(kind, payload)

    # --- summaries for the interfaces -----------------------------------------------------
    def engine_rate(self) -> float | None:
        """Frames per second over the last ~64 frames since the last resume (wall clock);
        None while paused (a new-user trial read 3.6 pairs/s on a paused console)."""
        return None if self.runner.paused else self._rates.per_second()

    def head_status(self) -> dict[str, Any] | None:
        """The head driver's ``status()`` (ok, state, message, last_error, axes, ...), or
        None without a driver (a simulated head); a failing ``status()`` is reported as a
        fault, never raised."""
        status = getattr(self.head, "status", None)
        if not callable(status):
            return None
        try:
            return dict(status())
        except Exception as exc:  # noqa: BLE001 - the status route must answer during a fault
            return {"ok": False, "state": "fault", "message": f"status failed: {exc}"}

    def angle_ranges(self) -> dict[str, tuple[float, float]] | None:
        """Each axis's angle range in degrees (:func:`app.session.summaries.angle_ranges`)."""
        return angle_ranges(self.head_status(), getattr(self.runner, "source", None))

    def limit_warnings(self, res: FrameResult) -> list[str]:
        """The axes of ``res``'s head reading near an end of their range
        (:func:`app.session.summaries.limit_warnings`)."""
        return limit_warnings(angles_deg(res.head), self.angle_ranges())

    def state_dict(self) -> dict[str, Any]:
        """The latest frame: targets with terms, selection, motion, head (``result.head`` in
        radians, as the engine keeps it; ``head_deg`` in degrees, as the console and the
        limits give angles), and the head driver's status under ``head_status``
        (``GET /api/state``)."""
        snap = self.latest()
        out: dict[str, Any] = {
            **self.control_state(),
            "params_version": self.params_version,
            "head_status": self.head_status(),
        }
        if snap is None:
            out.update(result=None, counts=None)
            return out
        res: FrameResult = snap.result
        p = self.params
        d = res.to_dict()
        for tg in d["targets"]:
            tg["status"] = target_status(res, tg["id"])
        out["result"] = d
        out["tracked_measured"] = tracked_measured(res)
        out["counts"] = res.head.counts(p.counts_per_deg_tilt, p.counts_per_deg_verg)
        out["head_deg"] = angles_deg(res.head)  # result.head is the engine's radians
        out["frame_index"] = snap.frame.index
        out["limit_warnings"] = self.limit_warnings(res)
        if self.reviewing:
            out["review"] = self.review_state()
        return out

    def attention_truth(self) -> dict[str, Any] | None:
        """The truth's figures of the latest top-down request (the simulator's: on which
        object the head was, :meth:`tracker.metric.RunMetrics.attention`); None without a
        truth or a request."""
        rep = self.runner.metrics.report(source=self._source, fps=self.fps)
        return (rep.get("truth") or {}).get("attention")

    def metrics_dict(self) -> dict[str, Any]:
        """The live per-target table, reorientations, pairs/s, ms per stage."""
        rep = self.runner.metrics.report(source=self._source, fps=self.fps)
        rep["pairs_per_s"] = self.engine_rate()
        rep["stage_ms_recent"] = self._rates.stage_ms()
        return rep
