"""Source strings (command line ``--source`` and the console's selector), opening, discovery.

Grammar: ``KIND:ARGUMENTS[?KEY=VALUE&KEY=VALUE...]``. Only the first ``:`` separates the kind,
so paths and URLs may contain colons; two-item arguments are split at the first ``,``
(file names with commas are not supported there).

====================  =========================================================================
``cameras:A,B``       two cameras, A = left = dominant; each an index (``0``) or a path/URL
``sbs:DEV``           one side-by-side stereo camera (left half = dominant)
``video:LEFT,RIGHT``  two video files, paired by time
``sbs-video:FILE``    one side-by-side video file
``frames:DIR``        a folder of image pairs (``NAME_L.png``/``NAME_R.png`` or ``left/``,
                      ``right/``; see :mod:`app.sources.files`)
``virtual:VIDEO``     a virtual head over a wide monocular video or image
                      (:mod:`app.sources.virtual`)
``sim:A``..``sim:D``  the simulator, and ``replay:FILE`` a recording: not opened here
                      (:func:`parse_source` returns None, :func:`open_source` raises
                      :class:`UnhandledSource`) so the caller dispatches them
====================  =========================================================================

Options (after ``?``):

- every kind: ``fit=crop|stretch`` (aspect-ratio handling);
- ``cameras``, ``sbs``: ``timeout=S`` (longest wait for a fresh pair), ``size=WxH`` (capture
  size requested from the driver);
- ``video``, ``sbs-video``, ``frames``, ``virtual``: ``loop=0|1``;
- ``virtual``: ``scale=S`` (footage pixels per tracker pixel), ``disparity=PX``,
  ``projection=rotation|crop``, ``duration=S`` (image worlds), ``border=0..255``, and the
  head's faults ``encoder_noise=COUNTS``, ``encoder_delay=S``, ``optical_offset=M`` (the
  optical centre this far in front of the rotation axes), ``distance=M`` (of the world plane,
  for the optical offset's parallax), ``lens_blur=PX`` (Gaussian, default 0.5).

Examples: ``cameras:0,1``, ``cameras:/dev/video2,/dev/video4?size=640x480``,
``video:left.avi,right.avi``, ``virtual:street.mp4?scale=4&disparity=-3``.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import cv2

from .base import SourceError
from .cameras import CameraSource, device_opener, parse_device
from .files import frame_folder, side_by_side_video, video_pair
from .virtual import VirtualHeadSource

if TYPE_CHECKING:
    from app.heads.base import Head

__all__ = [
    "KINDS",
    "FORMS",
    "SourceSpec",
    "UnhandledSource",
    "parse_source",
    "open_source",
    "handles",
    "list_cameras",
    "sources_main",
]

KINDS = ("cameras", "sbs", "video", "sbs-video", "frames", "virtual")
"""Kinds opened by this package."""

OTHER_KINDS = ("sim", "replay")
"""Kinds opened elsewhere (the simulator, recordings)."""

FORMS = (
    "cameras:DEV,DEV | sbs:DEV | video:LEFT,RIGHT | sbs-video:FILE | frames:DIR | "
    "virtual:VIDEO (options after '?', e.g. virtual:world.mp4?disparity=4&loop=1; "
    "sim:A..E and replay:FILE are opened by the session)"
)
"""The allowed forms, as quoted in every parsing error."""

_COMMON = {"fit"}
_OPTIONS: dict[str, set[str]] = {
    "cameras": _COMMON | {"timeout", "size"},
    "sbs": _COMMON | {"timeout", "size"},
    "video": _COMMON | {"loop"},
    "sbs-video": _COMMON | {"loop"},
    "frames": _COMMON | {"loop"},
    "virtual": {
        "loop",
        "scale",
        "disparity",
        "projection",
        "duration",
        "border",
        "encoder_noise",
        "encoder_delay",
        "optical_offset",
        "distance",
        "lens_blur",
    },
}


class UnhandledSource(SourceError):
    """A valid source string of a kind opened elsewhere (``sim:``, ``replay:``)."""


@dataclass(frozen=True)
class SourceSpec:
    """A parsed source string.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    args : tuple of str
        The devices, files or folder.
    options : dict
        Typed options from the ``?`` part.
    text : str
        The original string.
    """

    kind: str
    args: tuple[str, ...]
    options: dict[str, Any] = field(default_factory=dict)
    text: str = ""


def _bad(spec: str, what: str, forms: bool = True) -> SourceError:
    """The error of a malformed source string: what is wrong, then the allowed forms unless
    the form is right and only an option is not (its error lists the kind's options)."""
    return SourceError(f"bad source {spec!r}: {what}" + (f"; allowed: {FORMS}" if forms else ""))


def _bool(v: str) -> bool:
    low = v.strip().lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise ValueError("expected 0 or 1")


def _positive(v: str) -> float:
    x = float(v)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError("expected a positive number")
    return x


def _non_negative(v: str) -> float:
    x = float(v)
    if not (math.isfinite(x) and x >= 0.0):
        raise ValueError("expected a number >= 0")
    return x


def _finite(v: str) -> float:
    x = float(v)
    if not math.isfinite(x):
        raise ValueError("expected a finite number")
    return x


def _size(v: str) -> tuple[int, int]:
    parts = v.lower().split("x")
    if len(parts) != 2:
        raise ValueError("expected WIDTHxHEIGHT, e.g. 640x480")
    w, h = int(parts[0]), int(parts[1])
    if w < 8 or h < 8:
        raise ValueError("expected at least 8x8")
    return w, h


def _choice(*allowed: str) -> Callable[[str], str]:
    def conv(v: str) -> str:
        if v not in allowed:
            raise ValueError(f"expected one of {', '.join(allowed)}")
        return v

    return conv


def _grey(v: str) -> int:
    x = int(v)
    if not 0 <= x <= 255:
        raise ValueError("expected 0..255")
    return x


_CONVERT: dict[str, Callable[[str], Any]] = {
    "fit": _choice("crop", "stretch"),
    "timeout": _positive,
    "size": _size,
    "loop": _bool,
    "scale": _positive,
    "disparity": _finite,
    "projection": _choice("rotation", "crop"),
    "duration": _positive,
    "border": _grey,
    "encoder_noise": _non_negative,
    "encoder_delay": _non_negative,
    "optical_offset": _finite,
    "distance": _positive,
    "lens_blur": _non_negative,
}


def parse_source(spec: str) -> SourceSpec | None:
    """Parse and check the syntax of a source string (files are checked when opening).

    Returns
    -------
    SourceSpec or None
        None for ``sim:...`` and ``replay:...`` (valid, dispatched by the caller).

    Raises
    ------
    SourceError
        One line: what is wrong, then the allowed forms.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise _bad(str(spec), "empty source")
    text = spec.strip()
    kind, sep, rest = text.partition(":")
    kind = kind.strip().lower()
    if not sep:
        raise _bad(text, "missing 'KIND:' prefix")
    if kind in OTHER_KINDS:
        return None
    if kind not in KINDS:
        raise _bad(text, f"unknown kind {kind!r}")
    body, _, query = rest.partition("?")
    body = body.strip()
    options: dict[str, Any] = {}
    if query:
        for item in query.split("&"):
            if not item:
                continue
            key, eq, value = item.partition("=")
            key = key.strip().lower()
            if key not in _OPTIONS[kind]:
                allowed = ", ".join(sorted(_OPTIONS[kind]))
                near = difflib.get_close_matches(key, sorted(_OPTIONS[kind]), n=1)
                hint = f" (did you mean {near[0]}?)" if near else ""
                raise _bad(
                    text, f"unknown option {key!r} for {kind}{hint}; known: {allowed}", forms=False
                )
            if not eq:
                raise _bad(text, f"option {key!r} needs a value ({key}=...)", forms=False)
            try:
                options[key] = _CONVERT[key](value.strip())
            except ValueError as exc:
                raise _bad(text, f"option {key}={value!r}: {exc}", forms=False) from None
    if kind in ("cameras", "video"):
        what = "two devices" if kind == "cameras" else "two video files"
        parts = [p.strip() for p in body.split(",", 1)] if body else []
        if len(parts) != 2 or not all(parts):
            raise _bad(text, f"{kind}: needs {what} separated by a comma")
        if "," in parts[1]:
            raise _bad(text, f"{kind}: needs exactly {what}, got more")
        args = tuple(parts)
        if kind == "cameras":
            if args[0] == args[1]:
                raise _bad(text, "cameras: the two devices must differ (use sbs:DEV for one)")
            for a in args:
                parse_device(a)
    else:
        if not body:
            noun = {"sbs": "device", "frames": "folder"}.get(kind, "file")
            raise _bad(text, f"{kind}: needs a {noun}")
        if kind == "sbs" and "," in body:
            raise _bad(text, "sbs: takes one device (use cameras:A,B for two)")
        args = (body,)
    return SourceSpec(kind, args, options, text)


def handles(spec: str) -> bool:
    """Whether :func:`open_source` opens this kind (False for sim:, replay:, unknown)."""
    kind = spec.strip().partition(":")[0].strip().lower() if isinstance(spec, str) else ""
    return kind in KINDS


def open_source(
    spec: str,
    *,
    width: int = 160,
    height: int = 120,
    fps: float = 25.0,
    realtime: bool = True,
    head: Head | None = None,
    **overrides: Any,
) -> CameraSource | Any:
    """Open the source a string names (see the module docstring for the forms).

    Parameters
    ----------
    spec : str
        The source string.
    width, height : int
        Tracker resolution of each view.
    fps : float
        Cameras: requested and nominal rate; image folders and image worlds: their rate;
        video files: fallback when the file gives none (their own rate is used).
    realtime : bool
        Files and the virtual head: live mode (paced at their rate, newest due frame) or
        fast mode (every frame, as fast as possible). Cameras are always live.
    head : Head, optional
        A head (:class:`app.heads.Head`, usually a SafeHead) for camera and file sources.
    **overrides
        Constructor keywords of the source class, overriding the string's options.

    Returns
    -------
    Source
        A :class:`~app.sources.cameras.CameraSource`,
        :class:`~app.sources.files.SequenceSource` or
        :class:`~app.sources.virtual.VirtualHeadSource`.

    Raises
    ------
    UnhandledSource
        For ``sim:`` and ``replay:`` (the caller opens those).
    SourceError
        A malformed string, a missing file or folder, an unreadable video.
    """
    parsed = parse_source(spec)
    if parsed is None:
        raise UnhandledSource(
            f"source {spec!r} is opened by the session (sim:/replay:), not app.sources"
        )
    if not (isinstance(width, int) and isinstance(height, int) and width >= 8 and height >= 8):
        raise SourceError(f"source {spec!r}: image size must be at least 8 x 8 integers")
    if not (math.isfinite(fps) and fps > 0.0):
        raise SourceError(f"source {spec!r}: fps must be positive; got {fps!r}")
    opts = {**parsed.options, **overrides}
    try:
        return _open(parsed, width, height, float(fps), bool(realtime), head, opts)
    except UnhandledSource:
        raise
    except SourceError as exc:
        raise SourceError(f"source {spec!r}: {exc}") from None


def _open(
    p: SourceSpec,
    width: int,
    height: int,
    fps: float,
    realtime: bool,
    head: Head | None,
    opts: dict[str, Any],
) -> Any:
    kind, args = p.kind, p.args
    if kind in ("cameras", "sbs"):
        size = opts.pop("size", None)
        devices = [parse_device(a) for a in args]
        openers = [device_opener(d, fps=fps, size=size) for d in devices]
        return CameraSource(
            openers,
            layout="pair" if kind == "cameras" else "sbs",
            devices=[str(d) for d in devices],
            width=width,
            height=height,
            fps=fps,
            head=head,
            **opts,
        )
    common = {"width": width, "height": height, "realtime": realtime, "head": head}
    if kind == "video":
        return video_pair(args[0], args[1], fps=fps, **common, **opts)
    if kind == "sbs-video":
        return side_by_side_video(args[0], fps=fps, **common, **opts)
    if kind == "frames":
        return frame_folder(args[0], fps=fps, **common, **opts)
    if head is not None:
        raise SourceError("virtual: has its own simulated head; no head driver can be attached")
    return VirtualHeadSource(
        args[0], width=width, height=height, fps=fps, realtime=realtime, **opts
    )


# --- discovery ---------------------------------------------------------------------------------
def list_cameras(
    max_index: int = 8, *, opener: Callable[[int], Any] | None = None
) -> list[dict[str, Any]]:
    """Try device indices ``0 .. max_index - 1`` and report those that open.

    Parameters
    ----------
    max_index : int
        Number of indices tried.
    opener : callable, optional
        ``opener(index) -> capture`` (default ``cv2.VideoCapture``; a fake for tests).

    Returns
    -------
    list of dict
        One per device that opens: ``index``, ``source`` (``sbs:N``), ``frame`` (whether a
        frame could be read), ``width``, ``height`` (of that frame, or the driver's), ``fps``
        and ``backend``.
    """
    if max_index < 1:
        raise ValueError("max_index must be >= 1")
    open_fn = opener if opener is not None else cv2.VideoCapture
    found: list[dict[str, Any]] = []
    level = None
    try:
        level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    except AttributeError:  # pragma: no cover - older builds
        level = None
    try:
        for i in range(max_index):
            cap = open_fn(i)
            try:
                if not cap.isOpened():
                    continue
                ok, img = cap.read()
                entry: dict[str, Any] = {"index": i, "source": f"sbs:{i}", "frame": bool(ok)}
                if ok and img is not None:
                    entry["width"], entry["height"] = int(img.shape[1]), int(img.shape[0])
                else:
                    entry["width"] = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH) or 0)
                    entry["height"] = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT) or 0)
                entry["fps"] = float(cap.get(cv2.CAP_PROP_FPS) or 0.0) or None
                try:
                    entry["backend"] = cap.getBackendName()
                except Exception:  # noqa: BLE001 - not every capture has one
                    entry["backend"] = None
                found.append(entry)
            finally:
                cap.release()
    finally:
        if level is not None:
            cv2.utils.logging.setLogLevel(level)
    return found


def sources_main(argv: Sequence[str] | None = None) -> int:
    """``otelo sources``: print the cameras that open and the source-string forms.

    Returns the exit status (0).
    """
    ap = argparse.ArgumentParser(prog="otelo sources", description="List image sources.")
    ap.add_argument("--max-index", type=int, default=8, help="device indices to try (8)")
    ap.add_argument("--json", action="store_true", help="print JSON")
    ns = ap.parse_args(argv)
    cams = list_cameras(ns.max_index)
    if ns.json:
        print(json.dumps({"cameras": cams, "forms": FORMS}, indent=2))
        return 0
    if cams:
        print(f"cameras (indices 0..{ns.max_index - 1} tried):")
        for c in cams:
            size = f"{c['width']}x{c['height']}" if c.get("width") else "size unknown"
            rate = f"{c['fps']:.0f} fps" if c.get("fps") else "fps unknown"
            note = "" if c["frame"] else "  (opens, but gave no frame)"
            print(f"  {c['index']}: {size}, {rate}, {c.get('backend') or '?'}{note}")
        if len(cams) >= 2:
            print(f"  e.g. --source cameras:{cams[0]['index']},{cams[1]['index']}")
        else:
            print(f"  e.g. --source sbs:{cams[0]['index']} (one side-by-side stereo camera)")
    else:
        print(f"no camera opens at indices 0..{ns.max_index - 1}")
    print("source strings: " + FORMS)
    return 0
