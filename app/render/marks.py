"""Colours and small marks shared by the overlay layers (tags, dashed rectangles, labels)."""

from __future__ import annotations

import cv2
import numpy as np

from tracker import FrameResult

GREEN = (60, 220, 60)
CYAN = (40, 220, 230)
ORANGE = (255, 150, 40)
YELLOW = (250, 230, 40)
MAGENTA = (255, 60, 255)
RED = (255, 40, 40)
BLUE = (70, 110, 255)


def target_colour(result: FrameResult, target_id: int) -> tuple[int, int, int]:
    """Green the tracked target, cyan the selected one not yet tracked, orange the others."""
    if target_id == result.tracked_id:
        return GREEN
    if target_id == result.selected_id:
        return CYAN
    return ORANGE


def tag(img: np.ndarray, text: str, org: tuple[int, int], selected: bool) -> None:
    """A target's number: selected white on black, others inverted (as in the paper)."""
    fg, bg = ((255, 255, 255), (0, 0, 0)) if selected else ((0, 0, 0), (255, 255, 255))
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.35, 1)
    x, y = max(org[0], 0), max(org[1] - th - 3, 0)
    cv2.rectangle(img, (x, y), (x + tw + 2, y + th + base + 1), bg, -1)
    cv2.putText(img, text, (x + 1, y + th + 1), cv2.FONT_HERSHEY_SIMPLEX, 0.35, fg, 1, cv2.LINE_AA)


def label(img: np.ndarray, text: str | None) -> None:
    """White text on black in the top-left corner (nothing if ``text`` is empty)."""
    if not text:
        return
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
    cv2.rectangle(img, (2, 2), (8 + tw, 8 + th + base), (0, 0, 0), -1)
    cv2.putText(
        img, text, (5, 5 + th), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA
    )


def dashed_rect(img: np.ndarray, p0: tuple[int, int], p1: tuple[int, int]) -> None:
    """A grey rectangle of 4-pixel dashes."""
    color = (150, 150, 150)
    x0, y0 = p0
    x1, y1 = p1
    for x in range(x0, x1, 8):
        cv2.line(img, (x, y0), (min(x + 4, x1), y0), color, 1)
        cv2.line(img, (x, y1), (min(x + 4, x1), y1), color, 1)
    for y in range(y0, y1, 8):
        cv2.line(img, (x0, y), (x0, min(y + 4, y1)), color, 1)
        cv2.line(img, (x1, y), (x1, min(y + 4, y1)), color, 1)
