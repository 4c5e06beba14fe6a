"""The overlay layers the console, the API streams (``?layers=``) and the legend know.

One line per layer, in the order they are listed (toggles, legend); a new layer is its own
module under :mod:`app.render.layers` and one line here.
"""

from __future__ import annotations

from collections.abc import Iterable

from tracker import Params

from .layer import Layer
from .layers import moving, regions, stereo, targets, uncertainty

__all__ = ["LayerRegistry", "OVERLAYS"]


class LayerRegistry:
    """Overlay layers by name, in listing order."""

    def __init__(self, layers: Iterable[Layer]) -> None:
        self._layers: dict[str, Layer] = {}
        for layer in layers:
            self.add(layer)

    def add(self, layer: Layer) -> None:
        """List ``layer`` last (ValueError if its name is taken)."""
        if layer.name in self._layers:
            raise ValueError(f"overlay layer {layer.name!r} exists already")
        self._layers[layer.name] = layer

    def remove(self, name: str) -> None:
        """Take a layer off the list (KeyError if there is none of that name)."""
        del self._layers[name]

    def names(self) -> tuple[str, ...]:
        """The layers' names, in listing order."""
        return tuple(self._layers)

    def legend(self, params: Params) -> dict[str, str]:
        """What each layer draws, with the sizes ``params`` gives them (one home: Params)."""
        return {name: layer.legend(params) for name, layer in self._layers.items()}

    def unknown(self, names: Iterable[str]) -> list[str]:
        """The names among ``names`` that are no layer."""
        return [n for n in names if n not in self._layers]

    def drawing(self, names: Iterable[str], camera: str) -> list[Layer]:
        """The layers ``names`` that draw on ``camera``, in drawing order (``z``)."""
        chosen = [self._layers[n] for n in dict.fromkeys(names) if n in self._layers]
        return sorted((ly for ly in chosen if camera in ly.cameras), key=lambda ly: ly.z)


OVERLAYS = LayerRegistry(
    [
        regions.FOVEA,
        regions.FIXATION,
        regions.TEST_WINDOW,
        moving.MOVING,
        targets.TARGETS,
        targets.TAGS,
        targets.CENTROIDS,
        targets.VELOCITY,
        uncertainty.UNCERTAINTY,
        stereo.EPIPOLAR,
        stereo.REGISTERED,
    ]
)
"""The registry every user of overlays reads (one line per layer)."""
