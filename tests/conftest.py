"""Fixtures shared by several test modules."""

from __future__ import annotations

import pytest

from app.render import OVERLAYS
from tests import overlay_crosshair


@pytest.fixture
def crosshair_layer():
    """The registry line of the new layer of :mod:`tests.overlay_crosshair`, for one test."""
    OVERLAYS.add(overlay_crosshair.LAYER)
    yield overlay_crosshair.LAYER
    OVERLAYS.remove(overlay_crosshair.LAYER.name)
