"""The session's refusal."""

from __future__ import annotations

__all__ = ["SessionError"]


class SessionError(ValueError):
    """A request the session refuses; ``field`` names what was wrong."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message
