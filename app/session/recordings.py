"""Recording the live session to MCAP, and the recordings folder (list, rename, delete).

A mixin of :class:`app.session.Session`: it reads the session's source, runner, parameters
and events.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import SessionError

if TYPE_CHECKING:
    from tracker import Params

    from ..loop import Runner

__all__ = ["RecordingControls"]


class RecordingControls:
    """Start/stop a recording of the live source; the recordings folder."""

    if TYPE_CHECKING:  # provided by the session
        runner: Runner
        recordings_dir: Path
        seed: int
        fps: float
        _source: str
        _recorder: Any
        _last_recording: str | None
        _last_lock: Any
        _catalog: Any

        @property
        def reviewing(self) -> bool: ...

        @property
        def params(self) -> Params: ...

        def _emit(self, kind: str, payload: Any) -> None: ...

    # --- recording ----------------------------------------------------------------------------
    def start_recording(self, path: str | Path | None = None) -> dict[str, Any]:
        """Record every frame from now on to MCAP (default ``recordings/<UTC>-<source>``).

        The tracker restarts from static search as the recording starts (the head is
        stopped), so that re-running the file with its parameters reproduces it exactly:
        a recording holds one run of the tracker from a known state.
        """
        from ..recordings import Recorder, RecordingPathError, default_path, unused_path

        if self.reviewing:
            raise SessionError("recording", "the source is a recording: record a live source")
        if self._recorder is not None:
            raise SessionError("recording", f"already recording to {self._recorder.path}")
        name = default_path(self._source).name
        target = Path(path) if path else unused_path(self.recordings_dir / name)
        scenario = self._source.split(":", 1)[1] if self._source.startswith("sim:") else None
        with self.runner.locked():
            try:  # the file first: a path that cannot be written changes nothing
                recorder = Recorder(
                    target,
                    source=self._source,
                    scenario=scenario,
                    seed=self.seed,
                    fps=self.fps,
                    params=self.params,
                )
            except RecordingPathError as exc:
                raise SessionError("recording", str(exc)) from None
            self.runner.tracker.reset()
            self.runner.tracker.force_static_search()
            self._recorder = recorder.attach(self.runner)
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
            with self._last_lock:
                self._last_recording = str(rec.path)
        state = self.recording_state()
        self._emit("recording", state)
        return state

    def recording_state(self) -> dict[str, Any]:
        """recording (bool), path and frames of the current file, the last file."""
        rec = self._recorder
        return {
            "recording": rec is not None,
            "path": str(rec.path) if rec is not None else None,
            "frames": int(getattr(rec, "frames", 0)) if rec is not None else None,
            "last": self._last_recording,
        }

    def _operator(self, action: str, **fields: Any) -> None:
        if self._recorder is not None:
            self._recorder.operator(action, **fields)

    # --- the recordings folder ---------------------------------------------------------------
    @property
    def catalog(self) -> Any:
        """The :class:`app.recordings.catalog.RecordingCatalog` of :attr:`recordings_dir`."""
        if self._catalog is None or self._catalog.folder != self.recordings_dir:
            from ..recordings import RecordingCatalog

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
        reviewed = getattr(self.runner, "recording", None) if self.reviewing else None
        if reviewed is not None and Path(reviewed.path).resolve() == path:
            raise SessionError("id", f"{rec_id!r} is the source under review; open another first")

    def rename_recording(self, rec_id: str, new_id: str) -> dict[str, Any]:
        """Rename a recording (CatalogError 404/422 from the catalog; SessionError if in use)."""
        self._in_use(rec_id)
        was = self.catalog.path(rec_id).resolve()  # while the file is there
        out = self.catalog.rename(rec_id, new_id)
        self._moved_last(was, str(self.catalog.path(new_id)))
        self._emit("recordings", self.list_recordings())
        return out

    def delete_recording(self, rec_id: str) -> None:
        """Delete a recording (not the one being recorded or reviewed)."""
        self._in_use(rec_id)
        was = self.catalog.path(rec_id).resolve()  # while the file is there
        self.catalog.delete(rec_id)
        self._moved_last(was, None)
        self._emit("recordings", self.list_recordings())

    def _moved_last(self, was: Path, now: str | None) -> None:
        """The last recording's path after its file ``was`` (resolved before it moved) was
        renamed to ``now`` (None: deleted), if it is that file: ``recording_state()["last"]``
        named a file no longer there. Compared and set under the lock ``stop_recording``
        sets it under, so that a recording stopped meanwhile stays the last one."""
        with self._last_lock:
            last = self._last_recording
            moved = last is not None and Path(last).resolve() == was
            if moved:
                self._last_recording = now
        if moved:
            self._emit("recording", self.recording_state())
