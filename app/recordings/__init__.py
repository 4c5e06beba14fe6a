"""Recordings: a session to MCAP and back (issue 13: one package, one interface per part).

- :mod:`~app.recordings.schema`: the file format (topics, JSON schemas, operator actions);
- :mod:`~app.recordings.writer`: :class:`Recorder`, frame by frame, crash-safe;
- :mod:`~app.recordings.reader`: :func:`open_recording`, :meth:`Recording.items` (frames and
  events in file order, the public iterator every other part reads);
- :mod:`~app.recordings.rerun`: the tracker again on the recorded pairs, with the one
  dispatcher of recorded events (:func:`scheduled`, :func:`apply_event`);
- :mod:`~app.recordings.review`: random access and play in the console (a runner);
- :mod:`~app.recordings.catalog`: the recordings folder (list, describe, rename, delete);
- :mod:`~app.recordings.report`: per-target reports, comparisons, ``otelo report/replay``.
"""

from .catalog import ID_PATTERN, CatalogError, RecordingCatalog
from .reader import Event, RecordedFrame, Recording, RecordingError, open_recording
from .rerun import (
    ReplaySource,
    apply_event,
    comparable,
    iter_rerun,
    reproduces,
    rerun,
    result_from_dict,
    same_result,
    scheduled,
)
from .schema import OPERATOR_ACTIONS, SCHEMA_NAMES, TOPICS
from .writer import Recorder, RecordingPathError, default_path, software_version, unused_path

__all__ = [
    "CatalogError",
    "Event",
    "ID_PATTERN",
    "OPERATOR_ACTIONS",
    "RecordedFrame",
    "Recorder",
    "RecordingPathError",
    "Recording",
    "RecordingCatalog",
    "RecordingError",
    "ReplaySource",
    "SCHEMA_NAMES",
    "TOPICS",
    "apply_event",
    "comparable",
    "default_path",
    "iter_rerun",
    "open_recording",
    "reproduces",
    "rerun",
    "result_from_dict",
    "same_result",
    "scheduled",
    "software_version",
    "unused_path",
]
