"""The closed loop around the engine: the :class:`Runner` protocol a session holds."""

from .base import ReviewLoop, Runner, TrackerControls

__all__ = ["Runner", "ReviewLoop", "TrackerControls"]
