"""Named parameter sets: one JSON file each in a folder."""

from __future__ import annotations

import json
import re
from pathlib import Path

from tracker import Params
from tracker.params import PRESETS

from .errors import SessionError

__all__ = ["PRESET_NAME", "PresetStore"]

PRESET_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 _.-]{0,63}$")
"""A preset's name (also its file name without ``.json``)."""


class PresetStore:
    """The presets of ``folder`` (created when the first one is saved)."""

    def __init__(self, folder: Path | str) -> None:
        self.folder = Path(folder)

    def names(self) -> list[str]:
        """The presets' names, sorted."""
        if not self.folder.is_dir():
            return []
        return sorted(p.stem for p in self.folder.glob("*.json"))

    def path(self, name: str) -> Path:
        """The file of preset ``name``; SessionError (field ``name``) for a bad name."""
        if not isinstance(name, str) or not PRESET_NAME.match(name):
            raise SessionError(
                "name",
                "must be 1-64 letters, digits, space, '_', '.' or '-', not starting "
                f"with a symbol; got {name!r}",
            )
        return self.folder / f"{name}.json"

    def writable(self, name: str) -> Path:
        """The file preset ``name`` would be saved to; SessionError (field ``name``) for a bad
        name or a built-in preset's (a saved one would hide the built-in set)."""
        path = self.path(name)
        if name in PRESETS:
            raise SessionError("name", f"{name!r} is a built-in preset; choose another name")
        return path

    def save(self, name: str, params: Params) -> Path:
        """Write ``params`` as preset ``name`` (atomically, :meth:`writable`); its path."""
        path = self.writable(name)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(params.to_json())
        tmp.replace(path)
        return path

    def load(self, name: str) -> Params:
        """Preset ``name``; SessionError if missing or unreadable, ParamError if invalid."""
        path = self.path(name)
        if not path.is_file():
            raise SessionError("name", f"no preset {name!r}; have {self.names()}")
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise SessionError("name", f"preset {name!r} is unreadable: {exc}") from exc
        return Params.from_dict(data)
