"""Argument types of the command line (argparse ``type=``): a bad value is refused by argparse,
which names the option, before anything runs."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

__all__ = ["positive", "at_least_one", "seed", "port", "output_error", "folder_error"]


def positive(text: str) -> float:
    """A finite number > 0."""
    try:
        v = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from exc
    if not v > 0 or not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def at_least_one(text: str) -> int:
    """A whole number >= 1."""
    return _whole(text, 1)


def seed(text: str) -> int:
    """A random seed: a whole number >= 0 (numpy's generators take no negative seed)."""
    return _whole(text, 0)


def _whole(text: str, least: int) -> int:
    """``text`` as a whole number of at least ``least``, or argparse's refusal."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be a whole number >= {least}; got {text!r}"
        ) from None
    if n < least:
        raise argparse.ArgumentTypeError(f"must be >= {least}; got {n}")
    return n


def port(text: str) -> int:
    """A TCP port, 0 (a free one) to 65534: the console's API takes the port after it."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a port in [0, 65534]; got {text!r}") from None
    if not 0 <= n <= 65534:
        raise argparse.ArgumentTypeError(f"must be a port in [0, 65534]; got {n}")
    return n


def output_error(option: str, path: str | None) -> str | None:
    """Why ``path`` cannot take a command's output (``option`` names it), or None; its folder
    is made, as ``--record`` makes a recording's. Checked before a run, so that a long run's
    report is not lost at its end (a new-user trial: ``--json /nonexistent/x.json`` ran the
    whole experiment, then ended in a traceback)."""
    if not path:
        return None
    target = Path(path)
    if target.is_dir():
        return f"{option} {path}: is a folder; give a file name"
    if _is_recording(target):  # a new-user trial: report -o X.mcap replaced the recording read
        return f"{option} {path}: is a recording (MCAP); no output is written over one"
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"{option} {path}: cannot make its folder ({exc.strerror or exc})"
    if not os.access(target.parent, os.W_OK):
        return f"{option} {path}: its folder cannot be written"
    return None


def folder_error(option: str, path: str | None) -> str | None:
    """Why ``path`` cannot be the folder of a command's figures (``option`` names it), or
    None; the folder is made. Checked before the work, as :func:`output_error`."""
    if not path:
        return None
    target = Path(path)
    if target.exists() and not target.is_dir():
        return f"{option} {path}: is a file; give a folder"
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"{option} {path}: cannot make the folder ({exc.strerror or exc})"
    if not os.access(target, os.W_OK):
        return f"{option} {path}: the folder cannot be written"
    return None


def _is_recording(path: Path) -> bool:
    """Whether ``path`` is a recording (:func:`app.recordings.reader.is_recording`; imported
    here, where an output is given: the command line starts without the MCAP reader)."""
    from app.recordings.reader import is_recording

    return is_recording(path)
