"""The recording's file format: topics, schema names and JSON schemas, operator actions.

What :mod:`app.recordings.writer` writes and :mod:`app.recordings.reader` reads (see the
writer's docstring for the channels and their timing).
"""

from __future__ import annotations

from typing import Any

__all__ = ["OPERATOR_ACTIONS", "TOPICS", "SCHEMA_NAMES", "SCHEMAS", "FORMAT_VERSION"]

OPERATOR_ACTIONS = (
    "attend",
    "release",
    "pause",
    "resume",
    "step",
    "reset",
    "static-search",
    "home",
    "preset",
)
"""Operator actions a recording knows; attend, release, static-search, home and reset change what
the tracker computes and are re-applied by a replay, the others are informational."""

TOPICS = {
    "dominant": "/camera/dominant",
    "nondominant": "/camera/nondominant",
    "head": "/head",
    "result": "/tracker/result",
    "params": "/params",
    "operator": "/operator",
    "session": "/session",
    "truth": "/truth",
}

SCHEMA_NAMES = {
    "image": "foxglove.RawImage",  # exact name: Foxglove recognises images by it
    "head": "otelo.HeadState/1",
    "result": "otelo.FrameResult/1",
    "params": "otelo.Params/1",
    "operator": "otelo.Operator/1",
    "session": "otelo.Session/1",
    "truth": "otelo.Truth/1",
}

_TIME = {
    "type": "object",
    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
    "required": ["sec", "nsec"],
}

_LABELS = {
    "type": "object",
    "description": "A uint8 label image: 0 background, k the part labelled k",
    "properties": {
        "width": {"type": "integer"},
        "height": {"type": "integer"},
        "zlib": {"type": "string", "contentEncoding": "base64"},
    },
    "required": ["width", "height", "zlib"],
}

SCHEMAS: dict[str, dict[str, Any]] = {
    "image": {
        "title": "foxglove.RawImage",
        "description": "A raw image",
        "type": "object",
        "properties": {
            "timestamp": {**_TIME, "description": "Timestamp of the image"},
            "frame_id": {"type": "string", "description": "Frame of reference of the image"},
            "width": {"type": "integer", "minimum": 0, "description": "Image width"},
            "height": {"type": "integer", "minimum": 0, "description": "Image height"},
            "encoding": {"type": "string", "description": "Encoding of the raw image data"},
            "step": {"type": "integer", "minimum": 0, "description": "Bytes per row"},
            "data": {
                "type": "string",
                "contentEncoding": "base64",
                "description": "Raw image data",
            },
        },
        "required": ["timestamp", "frame_id", "width", "height", "encoding", "step", "data"],
    },
    "head": {
        "title": "otelo.HeadState/1",
        "description": "Encoder reading of one frame (tracker.types.HeadState), radians, rad/s",
        "type": "object",
        "properties": {
            "frame": {"type": "integer"},
            "t": {"type": "number"},
            "tilt": {"type": "number"},
            "verg_dom": {"type": "number"},
            "verg_nondom": {"type": "number"},
            "tilt_vel": {"type": "number"},
            "verg_dom_vel": {"type": "number"},
            "verg_nondom_vel": {"type": "number"},
            "ballistic": {"type": "boolean"},
            "counts": {"type": "object"},
            "wall": {"type": "number", "description": "Unix time of recording"},
            "process_ms": {"type": ["number", "null"]},
        },
    },
    "result": {
        "title": "otelo.FrameResult/1",
        "description": "tracker.types.FrameResult.to_dict(moving=True)",
        "type": "object",
        "properties": {
            "frame": {"type": "integer"},
            "t": {"type": "number"},
            "processed": {"type": "boolean"},
            "motion": {"type": "string"},
            "targets": {"type": "array", "items": {"type": "object"}},
            "selected_id": {"type": ["integer", "null"]},
            "tracked_id": {"type": ["integer", "null"]},
            "command": {"type": "object"},
            "reorientation": {"type": "boolean"},
            "held": {"type": "boolean"},
            "head": {"type": "object"},
            "filtered_centroid": {"type": ["array", "null"]},
            "fixation_error": {"type": ["array", "null"]},
            "image_size": {"type": "array"},
            "stage_ms": {"type": "object"},
            "moving_xy": {"type": "array"},
            "moving_weight": {"type": "array"},
            "moving_target": {"type": "array"},
            "attended_id": {"type": ["integer", "null"]},
            "attended_lost_s": {"type": ["number", "null"]},
            "released_id": {"type": ["integer", "null"]},
        },
    },
    "params": {
        "title": "otelo.Params/1",
        "description": "The full parameter set (tracker.params.Params.to_dict())",
        "type": "object",
        "properties": {
            "t": {"type": "number"},
            "frame": {"type": "integer", "description": "Takes effect before this frame"},
            "initial": {"type": "boolean"},
            "params": {"type": "object"},
        },
    },
    "operator": {
        "title": "otelo.Operator/1",
        "description": "An operator action",
        "type": "object",
        "properties": {
            "action": {"type": "string", "enum": list(OPERATOR_ACTIONS)},
            "t": {"type": "number"},
            "frame": {"type": "integer", "description": "Takes effect before this frame"},
        },
        "required": ["action"],
    },
    "session": {
        "title": "otelo.Session/1",
        "description": "Metadata of a recorded session",
        "type": "object",
        "properties": {
            "source": {"type": "string"},
            "scenario": {"type": ["string", "null"]},
            "seed": {"type": ["integer", "null"]},
            "software": {"type": "string"},
            "version": {"type": "string"},
            "start_time": {"type": "string", "description": "UTC, ISO 8601"},
            "fps": {"type": "number"},
            "image_size": {"type": ["array", "null"]},
            "format": {"type": "integer"},
        },
    },
    "truth": {
        "title": "otelo.Truth/1",
        "description": "The simulator's ground truth of one frame (app.recordings.truth): "
        "label images (zlib, base64), the parts' projections, the cameras and part planes",
        "type": "object",
        "properties": {
            "t": {"type": "number"},
            "labels_dom": _LABELS,
            "labels_nondom": _LABELS,
            "parts": {"type": "array", "items": {"type": "object"}},
            "dom": {"type": "object", "description": "Camera: centre C, rotation R, K, size"},
            "nondom": {"type": "object"},
            "planes": {"type": "array", "items": {"type": "object"}},
        },
        "required": ["labels_dom", "labels_nondom", "parts", "dom", "nondom", "planes"],
    },
}

FORMAT_VERSION = 1
"""Version of the file layout (topics and schemas above)."""
