"""A live session: one source, one tracker, one runner, shared by every user interface.

The console (viser), the HTTP API and any number of browsers act on one :class:`Session`;
every change goes through it, so a change made in one shows in all (each UI subscribes to
its events). The session knows no algorithm: it moves parameter sets, commands and frame
results between the engine (:mod:`tracker`) and the interfaces.
"""

from __future__ import annotations

import json
import math
import re
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tracker import STAGES, FrameResult, ParamError, Params
from tracker.engine_process import ProcessRunner
from tracker.runner import Runner, Snapshot
from tracker.sim import SCENARIOS, Simulator

__all__ = ["Session", "SessionError", "FrameSummary", "SOURCES", "REPLAY_PREFIX"]

SOURCES = tuple(f"sim:{s}" for s in sorted(SCENARIOS))
"""Live sources the session can open (simulated scenarios). Any recording is a source too,
``replay:<path>`` (see :meth:`Session.sources` and :meth:`Session.set_source`)."""

REPLAY_PREFIX = "replay:"

_PRESET_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 _.-]{0,63}$")


class SessionError(ValueError):
    """A request the session refuses; ``field`` names what was wrong."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


@dataclass(frozen=True)
class FrameSummary:
    """What the attention plots need of one processed frame (section 2.5, figure 11)."""

    frame: int
    t: float
    motion: str
    selected_id: int | None
    tracked_id: int | None
    reorientation: bool
    targets: tuple[dict[str, Any], ...]  # id, interest, terms, raw, occurrences, status


def target_status(res: FrameResult, target_id: int) -> str:
    """``tracked``, ``selected`` (selected but not tracked), ``new`` or ``listed``."""
    if target_id == res.tracked_id:
        return "tracked"
    if target_id == res.selected_id:
        return "selected"
    tg = res.target(target_id)
    return "new" if tg is not None and tg.new else "listed"


class Session:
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
    engine_process : bool
        Run a simulated head's closed loop in its own process
        (:class:`tracker.engine_process.ProcessRunner`, the default: the servers' threads
        then do not share the engine's interpreter lock) or in a thread of this one.

    Review of a recording (source ``replay:<path>``): the session drives an
    :class:`app.review.ReviewRunner` instead of the simulator's runner; every view works on
    the replayed frames. Timeline: :meth:`review_state`, :meth:`review_seek`,
    :meth:`review_play`, :meth:`review_pause`, :meth:`review_step`, :meth:`review_speed`,
    :meth:`review_loop`, :meth:`review_mode` (``as_recorded`` shows the recorded results;
    ``rerun`` feeds the recorded pairs to a tracker with the current parameters),
    :meth:`review_wait`, :meth:`review_recorded_params` and :meth:`review_compare`. Each
    raises :class:`SessionError` when the source is not a recording or a value is out of
    range. The recordings folder: :meth:`list_recordings`, :meth:`rename_recording`,
    :meth:`delete_recording`.
    """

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
        self.head = head  # a head driver for camera sources (read()/command()/stop())
        self.fps = float(fps)
        self.seed = int(seed)
        self.realtime = realtime
        self.presets_dir = Path(presets_dir)
        self._initial = params if params is not None else Params.preset(Params.rate_preset(fps))
        self._listeners: list[Callable[[str, Any], None]] = []
        self._listen_lock = threading.Lock()
        self._history: deque[FrameSummary] = deque(maxlen=max(10, int(history_s * fps)))
        self._hist_lock = threading.Lock()
        self._rate_times: deque[float] = deque(maxlen=64)
        self._stage_recent: deque[dict[str, float]] = deque(maxlen=50)
        self.params_version = 0
        self.recordings_dir = Path(recordings_dir)
        self._recorder: Any = None
        self._last_recording: str | None = None
        self._source = ""
        self.runner: Any = None
        self._live_paused = False
        self._compare_cache: tuple[tuple[str, str], dict[str, Any]] | None = None
        self._catalog: Any = None
        self._install(source, self._make_runner(source, self._initial))

    # --- source ---------------------------------------------------------------------------
    def _replay_path(self, spec: str) -> Path:
        p = Path(spec)
        candidates = [p]
        if not p.is_absolute():
            candidates += [self.recordings_dir / p, self.recordings_dir / p.name]
        candidates += [c.with_name(c.name + ".mcap") for c in list(candidates) if not c.suffix]
        for c in candidates:
            if c.is_file():
                return c
        return p

    def _make_runner(self, source: str, params: Params) -> Any:
        """The runner of ``source`` (nothing of the session changes); SessionError if not."""
        if not isinstance(source, str):
            raise SessionError("source", f"must be a string; got {source!r}")
        if source.startswith(REPLAY_PREFIX):
            from .replay import RecordingError, open_recording
            from .review import ReviewIndex, ReviewRunner

            spec = source[len(REPLAY_PREFIX) :].strip()
            if not spec:
                raise SessionError("source", "replay: needs a recording path, replay:<path>")
            try:
                index = ReviewIndex(open_recording(self._replay_path(spec)))
            except RecordingError as exc:
                raise SessionError("source", str(exc).splitlines()[0]) from None
            runner = ReviewRunner(index, params)
            runner.add_state_listener(lambda: self._emit("review", self.review_state()))
        elif source in SOURCES and self.engine_process:
            runner = ProcessRunner(
                source.split(":", 1)[1],
                fps=self.fps,
                seed=self.seed,
                params=params,
                realtime=self.realtime,
            )
        elif source in SOURCES:
            sim = Simulator(source.split(":", 1)[1], fps=self.fps, seed=self.seed)
            runner = Runner(sim, params=params, realtime=self.realtime, max_frames=None)
        else:
            from .sources import SourceError, handles, open_source

            if not handles(source):
                raise SessionError(
                    "source",
                    f"must be one of {list(SOURCES)}, replay:<recording> or a camera/video "
                    f"source (cameras:A,B, sbs:DEV, video:L,R, sbs-video:F, frames:DIR, "
                    f"virtual:VIDEO); got {source!r}",
                )
            try:
                src = open_source(source, fps=self.fps, realtime=True, head=self.head)
            except (SourceError, OSError, ValueError) as exc:
                raise SessionError("source", str(exc).splitlines()[0]) from None
            # cameras and paced files set the rate themselves: no extra pacing here
            runner = Runner(src, params=params, realtime=False, max_frames=None)
        return runner

    def _install(self, source: str, runner: Any) -> None:
        runner.add_listener(self._on_frame)
        self.runner = runner
        self._source = source
        with self._hist_lock:
            self._history.clear()
        self._rate_times.clear()
        self._stage_recent.clear()

    @property
    def source(self) -> str:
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
            _close_source(old)
        self._install(source, runner)
        if self.reviewing:
            runner.start(paused=True)
            runner.seek(0)
        else:
            runner.start(paused=self._live_paused)
        self._emit("source", {"source": source})
        if self.reviewing:
            self._emit("review", self.review_state())

    # --- lifecycle --------------------------------------------------------------------------
    def start(self, *, paused: bool = False) -> None:
        self.runner.start(paused=paused)  # type: ignore[union-attr]

    def stop(self) -> None:
        self.stop_recording()
        self.runner.stop()  # type: ignore[union-attr]
        _close_source(self.runner)

    # --- parameters ---------------------------------------------------------------------------
    @property
    def params(self) -> Params:
        return self.runner.tracker.params  # type: ignore[union-attr]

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
        with self.runner.locked():  # type: ignore[union-attr]
            self.runner.set_params(new)  # type: ignore[union-attr]
            if self._recorder is not None:
                self._recorder.params_changed(new)
        self.params_version += 1
        self._emit("params", new.to_dict())
        return new

    def _operator(self, action: str, **fields: Any) -> None:
        if self._recorder is not None:
            self._recorder.operator(action, **fields)

    # --- recording ----------------------------------------------------------------------------
    def start_recording(self, path: str | Path | None = None) -> dict[str, Any]:
        """Record every frame from now on to MCAP (default ``recordings/<UTC>-<source>``).

        The tracker restarts from static search as the recording starts (the head is
        stopped), so that re-running the file with its parameters reproduces it exactly:
        a recording holds one run of the tracker from a known state.
        """
        from .recording import Recorder, default_path

        if self.reviewing:
            raise SessionError("recording", "the source is a recording: record a live source")
        if self._recorder is not None:
            raise SessionError("recording", f"already recording to {self._recorder.path}")
        target = Path(path) if path else self.recordings_dir / default_path(self._source).name
        scenario = self._source.split(":", 1)[1] if self._source.startswith("sim:") else None
        with self.runner.locked():  # type: ignore[union-attr]
            self.runner.tracker.reset()  # type: ignore[union-attr]
            self.runner.tracker.force_static_search()  # type: ignore[union-attr]
            self._recorder = Recorder(
                target,
                source=self._source,
                scenario=scenario,
                seed=self.seed,
                fps=self.fps,
                params=self.params,
            ).attach(self.runner)
            self._recorder.operator("static-search")  # what the replay must redo at frame 0
        state = self.recording_state()
        self._emit("recording", state)
        return state

    def stop_recording(self) -> dict[str, Any]:
        """Finish the recording file (no error if not recording)."""
        rec = self._recorder
        self._recorder = None
        if rec is not None:
            rec.close()
            self._last_recording = str(rec.path)
        state = self.recording_state()
        self._emit("recording", state)
        return state

    def recording_state(self) -> dict[str, Any]:
        rec = self._recorder
        return {
            "recording": rec is not None,
            "path": str(rec.path) if rec is not None else None,
            "frames": int(getattr(rec, "frames", 0)) if rec is not None else None,
            "last": self._last_recording,
        }

    def reset_params(self, group: str | None = None) -> Params:
        """Back to the paper's values, for every field or one group of fields."""
        paper = Params()
        if group is None:
            return self._apply(paper)
        names = [f.name for f in Params.fields_info() if f.group == group]
        if not names:
            groups = sorted({f.group for f in Params.fields_info()})
            raise SessionError("group", f"must be one of {groups}; got {group!r}")
        return self.set_params({n: getattr(paper, n) for n in names})

    # --- presets ------------------------------------------------------------------------------
    def list_presets(self) -> list[str]:
        if not self.presets_dir.is_dir():
            return []
        return sorted(p.stem for p in self.presets_dir.glob("*.json"))

    def _preset_path(self, name: str) -> Path:
        if not isinstance(name, str) or not _PRESET_NAME.match(name):
            raise SessionError(
                "name",
                "must be 1-64 letters, digits, space, '_', '.' or '-', not starting "
                f"with a symbol; got {name!r}",
            )
        return self.presets_dir / f"{name}.json"

    def save_preset(self, name: str) -> Path:
        path = self._preset_path(name)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(self.params.to_json())
        tmp.replace(path)
        self._emit("presets", self.list_presets())
        return path

    def load_preset(self, name: str) -> Params:
        path = self._preset_path(name)
        if not path.is_file():
            raise SessionError("name", f"no preset {name!r}; have {self.list_presets()}")
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise SessionError("name", f"preset {name!r} is unreadable: {exc}") from exc
        new = self._apply(Params.from_dict(data))
        self._operator("preset", name=name)
        return new

    # --- run control --------------------------------------------------------------------------
    def pause(self) -> None:
        self.runner.pause()  # type: ignore[union-attr]
        self._operator("pause")
        self._emit("control", self.control_state())
        self._review_echo()

    def resume(self) -> None:
        self.runner.resume()  # type: ignore[union-attr]
        self._operator("resume")
        self._emit("control", self.control_state())
        self._review_echo()

    def step(self, n: int = 1) -> None:
        """Advance ``n`` frames; pauses first if running."""
        r = self.runner
        if not r.paused:  # type: ignore[union-attr]
            r.pause()  # type: ignore[union-attr]
        r.request_step(n)  # type: ignore[union-attr]
        self._operator("step", n=n)
        self._emit("control", self.control_state())
        self._review_echo()

    def reset(self) -> None:
        if self.reviewing:  # review: back to the first frame
            self.runner.reset()
            self._emit("control", self.control_state())
            self._emit("review", self.review_state())
            return
        if self._recorder is not None:  # a recording holds one run from a fresh tracker
            self.stop_recording()
        self.runner.reset()  # type: ignore[union-attr]
        with self._hist_lock:
            self._history.clear()
        self._emit("control", self.control_state())

    def _review_echo(self) -> None:
        if self.reviewing:
            self._emit("review", self.review_state())

    def _no_review(self, field: str, what: str) -> None:
        if self.reviewing:
            raise SessionError(
                field,
                f"{what} is not available while reviewing a recording (the re-run applies the "
                "recorded operator actions); switch to a live source",
            )

    def static_search(self) -> None:
        self._no_review("action", "static search")
        with self.runner.locked():  # type: ignore[union-attr]
            self.runner.tracker.force_static_search()  # type: ignore[union-attr]
            self._operator("static-search")
        self._emit("control", self.control_state())

    def attend(self, target_id: int | None) -> None:
        """Top-down attention to a target of the latest frame (None releases)."""
        self._no_review("target_id", "top-down attention")
        if target_id is not None:
            snap = self.latest()
            ids = [] if snap is None else [t.id for t in snap.result.targets]
            if target_id not in ids:
                raise SessionError("target_id", f"no target {target_id} now; targets: {ids}")
        with self.runner.locked():  # type: ignore[union-attr]
            self.runner.tracker.attend(target_id)  # type: ignore[union-attr]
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
        return _target_in(self.latest(), x, y)

    def attend_at(self, x: float, y: float) -> int:
        """Attend to :meth:`target_at` (x, y); SessionError if no target is there."""
        for name, v in (("x", x), ("y", y)):
            if not isinstance(v, int | float) or not math.isfinite(v):
                raise SessionError(name, f"must be a finite number of pixels; got {v!r}")
        snap = self.latest()
        if snap is not None:
            h, w = snap.frame.dominant.shape
            for name, v, top in (("x", x, w), ("y", y, h)):
                if not -0.5 <= v <= top - 0.5:
                    raise SessionError(name, f"must be in [-0.5, {top - 0.5:g}]; got {v:g}")
        tid = _target_in(snap, x, y)
        if tid is None:
            raise SessionError("target", f"no target at pixel ({x:.0f}, {y:.0f})")
        self.attend(tid)
        return tid

    def control_state(self) -> dict[str, Any]:
        r = self.runner
        return {
            "paused": r.paused,  # type: ignore[union-attr]
            "frame": r.frames_done,  # type: ignore[union-attr]
            "source": self._source,
            "attending": r.tracker.attending,  # type: ignore[union-attr]
            "recording": self._recorder is not None,
        }

    # --- frames -------------------------------------------------------------------------------
    def latest(self) -> Snapshot | None:
        return self.runner.latest()  # type: ignore[union-attr]

    @property
    def frames_done(self) -> int:
        return self.runner.frames_done  # type: ignore[union-attr]

    def history(self) -> list[FrameSummary]:
        with self._hist_lock:
            return list(self._history)

    @staticmethod
    def _summary(res: FrameResult) -> FrameSummary:
        return FrameSummary(
            frame=res.frame,
            t=res.t,
            motion=res.motion,
            selected_id=res.selected_id,
            tracked_id=res.tracked_id,
            reorientation=res.reorientation,
            targets=tuple(
                {
                    "id": tg.id,
                    "interest": tg.interest,
                    "terms": dict(tg.terms),
                    "raw": dict(tg.raw),
                    "occurrences": tg.occurrences,
                    "status": target_status(res, tg.id),
                }
                for tg in res.targets
            ),
        )

    def _on_frame(self, snap: Snapshot) -> None:
        res = snap.result
        now = time.perf_counter()
        self._rate_times.append(now)
        self._stage_recent.append(res.stage_ms)
        if getattr(snap, "jump", False):  # review: a seek, the history is rebuilt
            n = self._history.maxlen or 500
            past = self.runner.recent_results(snap.seq, n)
            hist = [self._summary(r) for r in past if r.processed]
            with self._hist_lock:
                self._history.clear()
                self._history.extend(hist)
        elif res.processed:
            summary = self._summary(res)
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
        with self._listen_lock:
            self._listeners.append(fn)

        def unsubscribe() -> None:
            with self._listen_lock:
                if fn in self._listeners:
                    self._listeners.remove(fn)

        return unsubscribe

    def _emit(self, kind: str, payload: Any) -> None:
        with self._listen_lock:
            listeners = list(self._listeners)
        for fn in listeners:
            try:
                fn(kind, payload)
            except Exception:  # noqa: BLE001 - one broken listener must not stop the engine
                pass

    # --- summaries for the interfaces -----------------------------------------------------
    def engine_rate(self) -> float:
        """Frames per second over the last ~64 frames (wall clock)."""
        ts = self._rate_times
        if len(ts) < 2:
            return 0.0
        span = ts[-1] - ts[0]
        return (len(ts) - 1) / span if span > 0 else 0.0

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

    def state_dict(self) -> dict[str, Any]:
        """The latest frame: targets with terms, selection, motion, head, and the head
        driver's status under ``head_status`` (``GET /api/state``)."""
        snap = self.latest()
        out: dict[str, Any] = {
            **self.control_state(),
            "params_version": self.params_version,
            "head_status": self.head_status(),
        }
        if snap is None:
            out.update(result=None, counts=None)
            return out
        res = snap.result
        p = self.params
        d = res.to_dict()
        for tg in d["targets"]:
            tg["status"] = target_status(res, tg["id"])
        out["result"] = d
        out["counts"] = res.head.counts(p.counts_per_deg_tilt, p.counts_per_deg_verg)
        out["frame_index"] = snap.frame.index
        if self.reviewing:
            out["review"] = self.review_state()
        return out

    def metrics_dict(self) -> dict[str, Any]:
        """The live per-target table, reorientations, pairs/s, ms per stage."""
        r = self.runner
        rep = r.metrics.report(source=self._source, fps=self.fps)  # type: ignore[union-attr]
        rep["pairs_per_s"] = self.engine_rate()
        recent = list(self._stage_recent)
        rep["stage_ms_recent"] = {
            s: (sum(x.get(s, 0.0) for x in recent) / len(recent)) if recent else 0.0 for s in STAGES
        }
        return rep

    # --- review of a recording (source replay:<path>) -------------------------------------
    def _review(self) -> Any:
        if not self.reviewing:
            raise SessionError(
                "source", f"not reviewing a recording (source {self._source!r}); open replay:<path>"
            )
        return self.runner

    def _review_call(self, field: str, fn: Callable[[], Any]) -> dict[str, Any]:
        try:
            fn()
        except ValueError as exc:
            raise SessionError(field, str(exc)) from None
        state = self.review_state()
        self._emit("review", state)
        self._emit("control", self.control_state())
        return state

    def review_state(self) -> dict[str, Any]:
        """The review's timeline: ``mode`` (``as_recorded`` or ``rerun``), ``frame`` (the
        frame asked for, 0-based position in the file), ``n_frames``, ``playing``,
        ``speed`` (times real time), ``loop``; also ``shown`` (the frame on screen), ``busy``
        (a re-run toward ``frame`` is under way), ``rerun_cached``, ``path``,
        ``frame_index``, ``t`` and ``tracker_frame`` of the frame shown."""
        return self._review().state()

    def review_seek(self, frame: int) -> dict[str, Any]:
        """Show frame ``frame`` (0 .. n_frames-1); in re-run mode the tracker runs up to it."""
        r = self._review()
        return self._review_call("frame", lambda: r.seek(frame))

    def review_play(self) -> dict[str, Any]:
        """Play from the frame shown at the review's speed (at the end: stop, or loop)."""
        r = self._review()
        return self._review_call("playing", lambda: r.set_playing(True))

    def review_pause(self) -> dict[str, Any]:
        r = self._review()
        return self._review_call("playing", lambda: r.set_playing(False))

    def review_step(self, n: int = 1) -> dict[str, Any]:
        """Pause and move ``n`` frames (negative: back; clipped to the recording)."""
        r = self._review()
        if isinstance(n, bool) or not isinstance(n, int) or not -10000 <= n <= 10000:
            raise SessionError("n", f"must be an integer in [-10000, 10000]; got {n!r}")
        return self._review_call("n", lambda: r.step(n))

    def review_speed(self, speed: float) -> dict[str, Any]:
        """Playback speed, 0.25 to 8 times real time (SessionError naming the range)."""
        r = self._review()
        return self._review_call("speed", lambda: r.set_speed(speed))

    def review_loop(self, loop: bool) -> dict[str, Any]:
        r = self._review()
        return self._review_call("loop", lambda: r.set_loop(loop))

    def review_mode(self, mode: str) -> dict[str, Any]:
        """``as_recorded`` (the recorded results) or ``rerun`` (the tracker again, current
        parameters, on the recorded pairs; the head is not moved)."""
        r = self._review()
        return self._review_call("mode", lambda: r.set_mode(mode))

    def review_wait(self, timeout: float = 30.0) -> bool:
        """Wait until the frame asked for is shown (re-run done); False on timeout."""
        return bool(self._review().wait_shown(timeout))

    def review_recorded_params(self) -> Params:
        """Make the recording's initial parameters the current ones (for a re-run)."""
        rec = self._review().recording
        return self._apply(rec.initial_params)

    def review_compare(self) -> dict[str, Any]:
        """:func:`app.report.compare` of the recording under its recorded parameters (run
        ``a``) and the current ones (run ``b``); the last answer is cached."""
        from .report import compare

        rec = self._review().recording
        params = self.params
        key = (str(rec.path), params.to_json())
        hit = self._compare_cache
        if hit is not None and hit[0] == key:
            return hit[1]
        out = compare(rec, None, params)
        self._compare_cache = (key, out)
        return out

    # --- the recordings folder ---------------------------------------------------------------
    @property
    def catalog(self) -> Any:
        """The :class:`app.catalog.RecordingCatalog` of :attr:`recordings_dir`."""
        if self._catalog is None or self._catalog.folder != self.recordings_dir:
            from .catalog import RecordingCatalog

            self._catalog = RecordingCatalog(self.recordings_dir)
        return self._catalog

    def list_recordings(self) -> list[dict[str, Any]]:
        """Every recording: id, name, time, duration_s, frames, source, size (newest first)."""
        return self.catalog.list()

    def _in_use(self, rec_id: str) -> None:
        path = self.catalog.path(rec_id).resolve()
        rec_path = self.recording_state()["path"]
        if rec_path is not None and Path(rec_path).resolve() == path:
            raise SessionError("id", f"{rec_id!r} is being recorded; stop the recording first")
        if self.reviewing and Path(self.runner.recording.path).resolve() == path:
            raise SessionError("id", f"{rec_id!r} is the source under review; open another first")

    def rename_recording(self, rec_id: str, new_id: str) -> dict[str, Any]:
        """Rename a recording (CatalogError 404/422 from the catalog; SessionError if in use)."""
        self._in_use(rec_id)
        out = self.catalog.rename(rec_id, new_id)
        self._emit("recordings", self.list_recordings())
        return out

    def delete_recording(self, rec_id: str) -> None:
        """Delete a recording (not the one being recorded or reviewed)."""
        self._in_use(rec_id)
        self.catalog.delete(rec_id)
        self._emit("recordings", self.list_recordings())


def _close_source(runner: Any) -> None:
    """Release a runner's source (camera threads, files) if it has anything to release."""
    close = getattr(getattr(runner, "source", None), "close", None)
    if callable(close):
        try:
            close()
        except Exception:  # noqa: BLE001 - a failing device must not prevent a switch
            pass


def _target_in(snap: Snapshot | None, x: float, y: float) -> int | None:
    """:meth:`Session.target_at` on one frame ``snap``."""
    if snap is None:
        return None
    hit, best = None, math.inf
    for tg in snap.result.targets:
        x0, y0, x1, y1 = tg.bbox
        d = math.hypot(tg.centroid[0] - x, tg.centroid[1] - y)
        inside = x0 - 2 <= x <= x1 + 2 and y0 - 2 <= y <= y1 + 2
        if (inside or d < 8.0) and d < best:
            hit, best = tg.id, d
    return hit
