"""A one-line progress bar on stderr, for long runs, reports and replays."""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """A one-line progress bar on stderr; silent unless stderr is a terminal (or forced)."""

    def __init__(self, label: str, enabled: bool | None = None, min_total: int = 0) -> None:
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.min_total = min_total
        self._last = 0.0
        self._t0 = time.perf_counter()

    def __call__(self, done: int, total: int | None) -> None:
        if not self.enabled or (total is not None and total < self.min_total):
            return
        now = time.perf_counter()
        if now - self._last < 0.1 and done != total:
            return
        self._last = now
        rate = done / max(now - self._t0, 1e-9)
        if total:
            n = int(30 * done / total)
            bar = "#" * n + "-" * (30 - n)
            sys.stderr.write(f"\r{self.label} [{bar}] {done}/{total} ({rate:.0f} pairs/s)")
        else:
            sys.stderr.write(f"\r{self.label} {done} ({rate:.0f} pairs/s)")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()
