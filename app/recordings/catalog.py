"""The recordings folder: list, describe, rename and delete recordings by id.

An id is a file name without its ``.mcap`` suffix. Ids are checked against a strict pattern
and the resolved path must lie directly in the folder, so no id reaches outside it.

An entry the catalog cannot serve (a directory named ``x.mcap``, a symbolic link to nothing
or out of the folder, a name that is no id, a file that cannot be read) is skipped and
reported by :meth:`RecordingCatalog.skipped`; it never stops a listing. Messages name the
entry and why it is skipped, never anything of a file outside the folder.
"""

from __future__ import annotations

import re
import threading
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .reader import RecordingError, open_recording

__all__ = ["RecordingCatalog", "CatalogError", "ID_PATTERN"]

ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 _.+-]{0,127}$")
_ID = ID_PATTERN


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
        """The file of ``rec_id`` (which must exist, as a file of the folder)."""
        path = self._path(rec_id)
        problem = self._problem(path)
        if problem is not None:
            raise CatalogError(404, "id", f"no recording {rec_id!r} ({problem})")
        return path

    def _problem(self, path: Path) -> str | None:
        """Why ``path`` (an entry of the folder) is no recording, or None if it is one."""
        try:
            if path.is_symlink():
                if not path.exists():
                    return "a symbolic link to nothing"
                if path.resolve().parent != self.folder.resolve():
                    return "a symbolic link out of the recordings folder"
            if not path.exists():
                return "no such file"
            if not path.is_file():
                return "not a regular file"
            with path.open("rb"):
                pass
        except ValueError:  # a NUL byte
            return "no such file"
        except OSError as exc:
            return f"cannot be read ({exc.strerror or exc.__class__.__name__})"
        return None

    def _in_folder(self, path: Path) -> bool:
        """Whether ``path`` is an entry of the folder itself (not of a sub-folder)."""
        try:
            return path.parent.resolve() == self.folder.resolve()
        except (OSError, ValueError):  # a loop of links, a NUL byte
            return False

    def replay_path(self, spec: str) -> Path:
        """The recording of the folder that ``replay:<spec>`` names (a path or an id, with
        or without ``.mcap``); CatalogError 422 (field ``source``) for anything else,
        with the same message whether or not such a file exists elsewhere."""
        given = Path(spec)
        candidates = [given]
        if not given.is_absolute():  # an id, or a path relative to here or to the folder
            candidates += [self.folder / given, self.folder / given.name]
        candidates += [
            c.with_name(c.name + ".mcap") for c in list(candidates) if c.name and not c.suffix
        ]
        for c in candidates:
            if c.suffix == ".mcap" and self._in_folder(c) and self._problem(c) is None:
                return c
        raise CatalogError(
            422,
            "source",
            f"cannot read {spec!r}: replay: opens only the recordings of the recordings "
            f"folder ({self.folder}); see GET /api/recordings",
        )

    def _path(self, rec_id: str, field: str = "id") -> Path:
        """The file of a recording id; ``field`` names the value in an error (``name`` for a
        rename's new name: a new-user trial was told ``id`` was wrong when the name was)."""
        if not isinstance(rec_id, str) or not _ID.fullmatch(rec_id):
            raise CatalogError(
                422,
                field,
                "must be 1-128 letters, digits, space, '_', '.', '+' or '-', "
                f"starting with a letter or digit; got {rec_id!r}",
            )
        path = self.folder / f"{rec_id}.mcap"
        if not self._in_folder(path):  # a link itself: _problem
            raise CatalogError(422, field, f"{rec_id!r} is outside the recordings folder")
        return path

    def list(self) -> list[dict[str, Any]]:
        """Every recording: id, name, time, duration, frames, source, size (newest first);
        entries that are no recording are left out (:meth:`skipped`)."""
        out = []
        for path, problem in self._entries():
            if problem is None:
                try:
                    out.append(self.describe(path.stem))
                except (CatalogError, OSError):  # gone or changed since the scan
                    continue
        return sorted(out, key=lambda d: d["time"] or "", reverse=True)

    def skipped(self) -> list[dict[str, str]]:
        """The ``*.mcap`` entries of the folder that are no recording: name and reason."""
        return [{"name": p.name, "reason": why} for p, why in self._entries() if why]

    def _entries(self) -> list[tuple[Path, str | None]]:
        """Each ``*.mcap`` entry of the folder with why it is no recording (None: it is)."""
        try:
            paths = sorted(self.folder.glob("*.mcap")) if self.folder.is_dir() else []
        except OSError:
            return []
        out: list[tuple[Path, str | None]] = []
        for p in paths:
            if not _ID.fullmatch(p.stem):
                out.append((p, "the name is not a recording id (letters, digits, ' _.+-')"))
            else:
                out.append((p, self._problem(p)))
        return out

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
                duration_s=round(rec.duration_s, 3),  # ms: frame times, not float noise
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
        dst = self._path(new_id, "name")
        if dst.exists() or dst.is_symlink():
            raise CatalogError(422, "name", f"a recording {new_id!r} exists already")
        src.rename(dst)
        return self.describe(new_id)
