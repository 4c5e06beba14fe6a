"""The simulator's ground truth in a recording: the ``/truth`` channel (``otelo.Truth/1``).

A run's truth figures (truth lock-on, identity switches, correct registrations: eq. 15 and
section 5 of the paper, :class:`tracker.RunMetrics`) need, per frame, the simulator's
:class:`tracker.sim.Truth`: both label images, every part's projections and the geometry that
answers :meth:`~tracker.sim.Truth.true_disparity`. A recording of a simulated source keeps it
beside each frame, so that ``otelo report`` and ``otelo replay`` give the same truth figures
as the live run, and a re-run under other parameters is scored against the same truth (the
re-run's images are the recorded ones, so the recorded truth is theirs).

Decisions:

- The label images go as zlib-compressed bytes (level 1) in base64 (a 160 x 120 frame of
  scenario B: 19 200 bytes each, about 150 compressed; a review measured level 6 at 1.85 ms
  a 640 x 480 image, level 1 at 0.66 ms); cameras and part planes as plain numbers, so that
  a decoded truth answers ray queries exactly as the live one (JSON keeps a float's every
  digit).
- The message is written before the frame's images, with the frame's sequence; a frame
  without it (a camera, a virtual head) has no truth, and a reader of an older recording
  sees none.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from tracker.sim import Camera, PartTruth, Truth, View

__all__ = ["PackedLabels", "packed", "truth_message", "truth_from_message", "has_labels"]


@dataclass(frozen=True)
class PackedLabels:
    """A label image compressed (zlib, level 1) for the trip from the engine's process to the
    console's (:mod:`app.loop.child`): only a recorder reads the labels there, and it writes
    these bytes as they are. 38 KB of a 160 x 120 pair's labels become about 0.3 KB (0.6 MB
    at 640 x 480: a review measured the pickled frame)."""

    width: int
    height: int
    zlib: bytes

    @classmethod
    def of(cls, img: np.ndarray) -> PackedLabels:
        """``img`` (H, W) uint8, compressed."""
        a = np.ascontiguousarray(img, np.uint8)
        return cls(int(a.shape[1]), int(a.shape[0]), zlib.compress(a.tobytes(), 1))

    def image(self) -> np.ndarray:
        """The (H, W) uint8 label image."""
        raw = zlib.decompress(self.zlib)
        return np.frombuffer(raw, np.uint8).reshape(self.height, self.width).copy()


def packed(truth: Truth) -> Truth:
    """``truth`` with both label images as :class:`PackedLabels` (for transport; a recorder
    takes it as it takes the truth itself)."""
    return dataclasses.replace(
        truth,
        labels_dom=PackedLabels.of(truth.labels_dom),
        labels_nondom=PackedLabels.of(truth.labels_nondom),
    )


def has_labels(truth: Any) -> bool:
    """Whether ``truth`` is a simulator truth with both label images, as arrays or packed
    (what is recorded)."""
    return (
        isinstance(truth, Truth)
        and truth.labels_dom is not None
        and truth.labels_nondom is not None
    )


def _labels(img: np.ndarray | PackedLabels) -> dict[str, Any]:
    """A label image as ``width``, ``height`` and ``zlib`` (base64 of its compressed rows)."""
    pack = img if isinstance(img, PackedLabels) else PackedLabels.of(img)
    text = base64.b64encode(pack.zlib).decode("ascii")
    return {"width": pack.width, "height": pack.height, "zlib": text}


def _unlabels(msg: dict[str, Any]) -> np.ndarray:
    """:func:`_labels` undone."""
    pack = PackedLabels(int(msg["width"]), int(msg["height"]), base64.b64decode(msg["zlib"]))
    return pack.image()


def _camera(cam: Camera) -> dict[str, Any]:
    """A camera's centre, rotation, intrinsics and size as plain numbers."""
    return {
        "C": np.asarray(cam.C, float).tolist(),
        "R": np.asarray(cam.R, float).tolist(),
        "K": np.asarray(cam.K, float).tolist(),
        "width": int(cam.width),
        "height": int(cam.height),
    }


def _uncamera(msg: dict[str, Any]) -> Camera:
    """:func:`_camera` undone."""
    return Camera(
        C=np.array(msg["C"], float),
        R=np.array(msg["R"], float),
        K=np.array(msg["K"], float),
        width=int(msg["width"]),
        height=int(msg["height"]),
    )


def truth_message(truth: Truth, t: float) -> dict[str, Any]:
    """The ``/truth`` message of one frame's truth (module docstring).

    Parameters
    ----------
    truth : tracker.sim.Truth
        With both label images (:func:`has_labels`), arrays or :class:`PackedLabels`.
    t : float
        The frame's time (s).
    """
    planes = [
        {
            "label": int(k),
            "origin": np.asarray(o, float).tolist(),
            "du": np.asarray(u, float).tolist(),
            "dv": np.asarray(v, float).tolist(),
        }
        for k, (o, u, v) in sorted(truth.view.planes.items())
    ]
    return {
        "t": float(t),
        "labels_dom": _labels(truth.labels_dom),
        "labels_nondom": _labels(truth.labels_nondom),
        "parts": [p.to_dict() for _k, p in sorted(truth.parts.items())],
        "dom": _camera(truth.view.dom),
        "nondom": _camera(truth.view.nondom),
        "planes": planes,
    }


def truth_from_message(data: bytes | str) -> Truth:
    """A recorded ``/truth`` message back to the :class:`tracker.sim.Truth` it was made of."""
    msg = json.loads(data)
    planes = {
        int(p["label"]): (
            np.array(p["origin"], float),
            np.array(p["du"], float),
            np.array(p["dv"], float),
        )
        for p in msg["planes"]
    }
    parts = {int(p["label"]): PartTruth.from_dict(p) for p in msg["parts"]}
    view = View(_uncamera(msg["dom"]), _uncamera(msg["nondom"]), planes)
    return Truth(_unlabels(msg["labels_dom"]), _unlabels(msg["labels_nondom"]), parts, view)
