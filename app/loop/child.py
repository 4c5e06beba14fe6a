"""The engine process: one thread running a source's closed loop for a parent's
:class:`app.loop.process.ProcessRunner` (``python -m app.loop.child FD``).

Between frames it takes the parent's commands, in order, and it writes every frame's
:class:`app.loop.thread.Snapshot` and every command's reply on one socket, in order.
"""

from __future__ import annotations

import dataclasses
import select
import socket
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from app.recordings.truth import has_labels, packed
from tracker.params import Params
from tracker.types import HeadCommand

from .channel import Channel
from .pacer import Pacer
from .thread import Snapshot, Source, ThreadRunner

__all__ = ["Spec", "SourceInfo"]


@dataclass(frozen=True)
class Spec:
    """What the parent sends first: how to make the source, and how to run it."""

    source: Callable[[], Source]  # picklable (a class, or functools.partial of one)
    params: Params
    realtime: bool


@dataclass(frozen=True)
class SourceInfo:
    """What the parent may read of the child's source."""

    fps: float
    baseline: float
    width: int
    height: int
    ranges_deg: dict[str, tuple[float, float]] | None = None  # the head's angle ranges


def _packed(snap: Snapshot | None) -> Snapshot | None:
    """The snapshot with the simulator's label images compressed
    (:class:`app.recordings.truth.PackedLabels`): in the console's process only a recorder
    reads them, and the metrics that need them are computed here."""
    truth = getattr(getattr(snap, "frame", None), "truth", None)
    if not has_labels(truth):
        return snap
    return dataclasses.replace(snap, frame=dataclasses.replace(snap.frame, truth=packed(truth)))


def _ranges_deg(src: Any) -> dict[str, tuple[float, float]] | None:
    """A simulated or virtual head's angle ranges (:meth:`tracker.sim.HeadLimits.ranges_deg`)."""
    limits = getattr(src, "limits", None)
    return limits.ranges_deg() if hasattr(limits, "ranges_deg") else None


class _Child:  # pragma: no cover - runs in the child
    """The child's loop: commands between frames, frames when due."""

    def __init__(self, ch: Channel, spec: Spec) -> None:
        self.ch = ch
        self.spec = spec
        self.source = spec.source()
        self.runner = ThreadRunner(self.source, params=spec.params, realtime=False, max_frames=None)
        self.started = False
        self.paused = True
        self.hold = False
        self.steps = 0
        self.pacer = Pacer()
        self.inbox: list[Any] = []

    def state(self) -> dict[str, Any]:
        runner = self.runner
        return {
            "frames_done": runner.frames_done,
            "frame_count": runner.tracker.frame_count,
            "attending": runner.tracker.attending,
            "paused": self.paused,
        }

    def run(self) -> None:
        src = self.source
        info = SourceInfo(
            float(src.fps),
            float(getattr(src, "baseline", 0.0)),
            int(getattr(src, "width", 0)),
            int(getattr(src, "height", 0)),
            _ranges_deg(src),
        )
        self.ch.put(("hello", info, self.state()))
        while True:
            if not self._wait_for_commands(self._timeout()):
                break  # the parent is gone
            if self.inbox:
                if not self._command(self.inbox.pop(0)):
                    break
                continue
            if self.paused:
                self.steps -= 1
            snap = self.runner.step_once()
            self.ch.put(("snap", _packed(snap), self.state()))
        self.ch.sock.setblocking(True)
        self.ch.flush()
        self.ch.sock.close()

    def _timeout(self) -> float | None:
        """How long to wait for a command before the next frame (None: until one comes)."""
        if self.hold or not self.started or (self.paused and self.steps == 0):
            return None
        if self.spec.realtime and not self.paused:
            fps = float(self.source.fps)
            return self.pacer.wait_s(self.runner.frames_done, fps, time.perf_counter())
        return 0.0

    def _wait_for_commands(self, timeout: float | None) -> bool:
        """Take the commands that came; wait for one up to ``timeout`` (None: until one),
        writing pending output meanwhile. False at the end of the stream."""
        ch = self.ch
        deadline = None if timeout is None else time.perf_counter() + timeout
        while not self.inbox:
            wait = None if deadline is None else max(0.0, deadline - time.perf_counter())
            r, w, _ = select.select([ch.sock], [ch.sock] if ch.pending else [], [], wait)
            if w:
                ch.flush()
            if r:
                if not ch.read_some():
                    return False
                self.inbox.extend(ch.messages())
            if deadline is not None and time.perf_counter() >= deadline:
                break
        return True

    def _command(self, msg: tuple) -> bool:
        """Do one command and reply; False after ``stop``."""
        call_id, name, args = msg
        if name == "stop":
            try:
                self.source.command(HeadCommand("stop"))
            except Exception:  # noqa: BLE001 - stopping must not fail
                pass
            self.ch.put(("reply", call_id, True, None, self.state()))
            return False
        ok, value = True, None
        try:
            value = self._do(name, args)
        except Exception as exc:  # noqa: BLE001 - the parent re-raises it
            ok, value = False, exc
        self.ch.put(("reply", call_id, ok, value, self.state()))
        return True

    def _do(self, name: str, args: tuple) -> Any:
        runner = self.runner
        if name == "start":
            self.started, self.paused = True, bool(args[0])
            self.pacer.restart()
        elif name == "pause":
            self.paused = True
        elif name == "resume":
            self.paused = False
            self.pacer.restart()
        elif name == "step":
            self.steps += int(args[0])
        elif name == "step_now":
            value = _packed(runner.step_once())
            self.ch.put(("snap", value, self.state()))
            return value
        elif name == "reset":
            runner.reset()
            self.pacer.restart()
        elif name in ("hold", "release"):
            self.hold = name == "hold"
        else:
            return self._tracker_command(name, args)
        return None

    def _tracker_command(self, name: str, args: tuple) -> Any:
        runner = self.runner
        if name == "set_params":
            runner.set_params(args[0])
        elif name == "attend":
            runner.tracker.attend(args[0])
        elif name == "force_static_search":
            runner.tracker.force_static_search()
        elif name == "go_home":
            runner.tracker.go_home()
        elif name == "tracker_reset":
            runner.tracker.reset()
        elif name == "metrics_report":
            return runner.metrics.report(**args[0])
        else:
            raise ValueError(f"unknown command {name!r}")
        return None


def _main(argv: list[str]) -> None:  # pragma: no cover - runs in the child
    """The child: one thread, OpenCV's thread pool off, quiet when its parent goes.

    ``cv2.setNumThreads(1)``: at 160x120 OpenCV's pool only spins. Measured with the
    simulated head at full speed: 441 pairs/s on 1.18 cores with the pool, 440 on 1.00
    without; with three same-priority browsers on this 2-core machine the engine then got
    0.66-0.70 of a core instead of 0.55-0.60 (the kernel shares a core between process
    groups, and a one-thread engine keeps its whole share on one core).
    """
    import cv2

    cv2.setNumThreads(1)
    sock = socket.socket(fileno=int(argv[0]))
    ch = Channel(sock, nonblocking=False)
    try:
        spec = ch.recv_one(None)
        ch.sock.setblocking(False)
        _Child(ch, spec).run()
    except (BrokenPipeError, ConnectionResetError):
        pass  # the parent is gone without a "stop": nothing to tell anyone


if __name__ == "__main__":  # pragma: no cover
    # through the package, so that what the child pickles names app.loop.child
    from app.loop.child import _main as _package_main

    _package_main(sys.argv[1:])
