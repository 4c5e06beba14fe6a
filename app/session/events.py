"""The session's events: every user interface subscribes, the session emits."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

__all__ = ["Events"]


class Events:
    """Listeners of ``(kind, payload)`` events, called in the emitting thread."""

    def __init__(self) -> None:
        self._listeners: list[Callable[[str, Any], None]] = []
        self._lock = threading.Lock()

    def subscribe(self, fn: Callable[[str, Any], None]) -> Callable[[], None]:
        """Call ``fn(kind, payload)`` on every event; returns the unsubscribe function."""
        with self._lock:
            self._listeners.append(fn)

        def unsubscribe() -> None:
            with self._lock:
                if fn in self._listeners:
                    self._listeners.remove(fn)

        return unsubscribe

    def emit(self, kind: str, payload: Any) -> None:
        """Call every listener; one that raises is skipped, never the engine stopped."""
        with self._lock:
            listeners = list(self._listeners)
        for fn in listeners:
            try:
                fn(kind, payload)
            except Exception:  # noqa: BLE001 - one broken listener must not stop the engine
                pass
