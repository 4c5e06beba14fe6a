"""Image sources for the tracker: cameras, video files, image folders, a virtual head.

Every source implements the runner's protocol (:class:`app.loop.thread.Source`): ``grab()``
returns a :class:`StereoFrame` (``index``, ``t``, ``dominant``, ``nondominant`` as 2-D uint8
at the tracker's resolution, ``head``, ``truth=None``, plus ``skew_ms``, ``stale``, ``seq``,
``dropped``); ``command(cmd)``; ``reset()``; ``fps``; and ``status()`` (per camera: ok/state,
message, frames, drops, last frame age; pairing skew statistics), ``close()``.

- :class:`CameraSource` (``cameras:A,B``, ``sbs:DEV``): OpenCV ``VideoCapture`` per camera,
  each in its own capture thread with latest-frame semantics, pairing by capture time,
  failure detection and reconnection (:mod:`app.sources.cameras`, :mod:`app.sources.capture`).
- :class:`SequenceSource` (``video:L,R``, ``sbs-video:FILE``, ``frames:DIR``): footage, paced
  at its rate (live) or every frame as fast as possible (fast) (:mod:`app.sources.files`).
- :class:`VirtualHeadSource` (``virtual:VIDEO``): a simulated head whose tilt and vergences
  move two virtual cameras over a wide video (:mod:`app.sources.virtual`).

:func:`open_source` opens a source string (:mod:`app.sources.spec`), :func:`list_cameras`
and :func:`sources_main` list the cameras that open.
"""

from .base import SkewStats, SourceError, SourceHead, StereoFrame, to_tracker_image
from .cameras import CameraSource, device_opener
from .capture import Captured, CaptureThread
from .files import SequenceSource, frame_folder, side_by_side_video, video_pair
from .readers import find_frame_pairs
from .spec import (
    FORMS,
    KINDS,
    SourceSpec,
    UnhandledSource,
    handles,
    list_cameras,
    open_source,
    parse_source,
    sources_main,
)
from .virtual import VirtualFrame, VirtualHeadSource, world_limits

__all__ = [
    "FORMS",
    "KINDS",
    "CameraSource",
    "CaptureThread",
    "Captured",
    "SequenceSource",
    "SkewStats",
    "SourceError",
    "SourceHead",
    "SourceSpec",
    "StereoFrame",
    "UnhandledSource",
    "VirtualFrame",
    "VirtualHeadSource",
    "device_opener",
    "find_frame_pairs",
    "frame_folder",
    "handles",
    "list_cameras",
    "open_source",
    "parse_source",
    "side_by_side_video",
    "sources_main",
    "to_tracker_image",
    "video_pair",
    "world_limits",
]
