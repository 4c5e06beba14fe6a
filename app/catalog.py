"""The recordings folder: list, describe, rename and delete recordings by id.

An id is a file name without its ``.mcap`` suffix. Ids are checked against a strict pattern
and the resolved path must lie directly in the folder, so no id reaches outside it.
"""

from __future__ import annotations

import re
import threading
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .replay import RecordingError, open_recording

__all__ = ["RecordingCatalog", "CatalogError"]

_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 _.+-]{0,127}$")


class CatalogError(ValueError):
    """A refused request; ``status`` is the HTTP status that fits (404 or 422)."""

    def __init__(self, status: int, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.status = status
        self.field = field


class RecordingCatalog:
    """The recordings in one folder (descriptions cached by file size and time)."""

    def __init__(self, folder: Path | str) -> None:
        self.folder = Path(folder)
        self._cache: dict[Path, tuple[tuple[int, int], dict[str, Any]]] = {}
        self._lock = threading.Lock()

    def path(self, rec_id: str) -> Path:
        """The file of ``rec_id`` (which must exist)."""
        path = self._path(rec_id)
        if not path.is_file():
            raise CatalogError(404, "id", f"no recording {rec_id!r}")
        return path

    def _path(self, rec_id: str) -> Path:
        if not isinstance(rec_id, str) or not _ID.match(rec_id) or ".." in rec_id:
            raise CatalogError(
                422,
                "id",
                "must be 1-128 letters, digits, space, '_', '.', '+' or '-', "
                f"starting with a letter or digit; got {rec_id!r}",
            )
        path = self.folder / f"{rec_id}.mcap"
        if path.resolve().parent != self.folder.resolve():
            raise CatalogError(422, "id", f"{rec_id!r} is outside the recordings folder")
        return path

    def list(self) -> list[dict[str, Any]]:
        """Every recording: id, name, time, duration, frames, source, size (newest first)."""
        if not self.folder.is_dir():
            return []
        out = [self.describe(p.stem) for p in self.folder.glob("*.mcap") if _ID.match(p.stem)]
        return sorted(out, key=lambda d: d["time"] or "", reverse=True)

    def describe(self, rec_id: str) -> dict[str, Any]:
        path = self.path(rec_id)
        st = path.stat()
        key = (st.st_size, st.st_mtime_ns)
        with self._lock:
            hit = self._cache.get(path)
        if hit is not None and hit[0] == key:
            return dict(hit[1])
        info: dict[str, Any] = {
            "id": rec_id,
            "name": path.name,
            "size": st.st_size,
            "time": datetime.fromtimestamp(st.st_mtime, UTC).isoformat(),
        }
        try:
            rec = open_recording(path)
        except RecordingError as exc:
            info.update(readable=False, error=str(exc), frames=0, duration_s=0.0, source=None)
        else:
            info.update(
                readable=True,
                error=None,
                frames=rec.n_frames,
                duration_s=rec.duration_s,
                source=rec.source,
                fps=rec.fps,
                recovered=rec.recovered,
                time=rec.metadata.get("start_time") or info["time"],
                parameter_sets=len(rec.params_changes),
                operator_actions=len(rec.operator_actions),
            )
        with self._lock:
            self._cache[path] = (key, info)
        return dict(info)

    def delete(self, rec_id: str) -> None:
        self.path(rec_id).unlink()

    def rename(self, rec_id: str, new_id: str) -> dict[str, Any]:
        src = self.path(rec_id)
        dst = self._path(new_id)
        if dst.exists():
            raise CatalogError(422, "name", f"a recording {new_id!r} exists already")
        src.rename(dst)
        return self.describe(new_id)
