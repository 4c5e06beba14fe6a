"""A new head driver in one module: what a driver needs to be opened from a config file.

An ideal head (every command done at once, no link), registered by a test with
``app.heads.register_driver("fake", FakeHead)``; nothing else of ``app.heads`` changes.
"""

from __future__ import annotations

from typing import Any

from app.heads import ConfigError, HeadConfig, ProtocolRules
from app.heads.base import status_dict
from tracker.types import HeadCommand, HeadState


class FakeRules(ProtocolRules):
    """Any baud rate; axis ids are names; no encoder scale."""

    def axis_id(self, where: str, ident: Any) -> str:
        if not isinstance(ident, str):
            raise ConfigError(f"{where}: must be a name; got {ident!r}")
        return ident


class FakeHead:
    """Angles set by the commands it is sent (which it records), velocities integrated by
    nobody: enough to see what the safety layer lets through."""

    RULES = FakeRules()

    def __init__(self, config: HeadConfig) -> None:
        self.config = config
        self.limits = config.limits
        self.angles = [0.0, 0.0, 0.0]
        self.sent: list[HeadCommand] = []

    def read(self) -> HeadState:
        return HeadState(*self.angles)

    def command(self, cmd: HeadCommand) -> None:
        self.sent.append(cmd)
        if cmd.kind == "position":
            incs = (cmd.tilt, cmd.verg_dom, cmd.verg_nondom)
            self.angles = [a + d for a, d in zip(self.angles, incs, strict=True)]

    def stop(self) -> None:
        self.sent.append(HeadCommand("stop"))

    def status(self) -> dict[str, Any]:
        return status_dict("ok", "fake head", protocol="fake")
