"""The closed loop in its own process behaves as the threaded runner, frame for frame."""

from __future__ import annotations

import os
import socket
import threading
import time

import pytest

from app.loop import ThreadRunner as Runner
from app.loop.process import EngineProcessError, ProcessRunner
from tracker import Params
from tracker.sim import Simulator


def _same(a, b) -> None:
    da, db = a.result.to_dict(), b.result.to_dict()
    da.pop("stage_ms"), db.pop("stage_ms")  # timings differ
    assert da == db
    assert (a.frame.dominant == b.frame.dominant).all()
    assert a.frame.head == b.frame.head


@pytest.fixture
def proc():
    r = ProcessRunner("B", fps=25.0, seed=3, params=Params.preset("25fps"), realtime=False)
    yield r
    r.stop()


def test_same_frames_as_the_threaded_runner(proc) -> None:
    ref = Runner(Simulator("B", fps=25.0, seed=3), params=Params.preset("25fps"), max_frames=None)
    seen = []
    proc.add_listener(seen.append)
    for k in range(60):
        if k == 30:  # a command between frames applies to the same frame in both
            ref.tracker.force_static_search()
            proc.tracker.force_static_search()
        if k == 45:
            ref.tracker.go_home()
            proc.tracker.go_home()
        _same(ref.step_once(), proc.step_once())
    assert proc.frames_done == ref.frames_done == 60 == len(seen)
    assert proc.source.ranges_deg == ref.source.limits.ranges_deg()
    assert proc.tracker.frame_count == ref.tracker.frame_count
    got, want = (r.metrics.report(source="sim:B", fps=25.0) for r in (proc, ref))
    got.pop("stage_ms"), want.pop("stage_ms")  # timings differ
    assert got == want and got["targets"]


def test_pause_means_no_more_frames_and_step_gives_exactly_n(proc) -> None:
    count = []
    proc.add_listener(lambda s: count.append(s.result.frame))
    proc.start()
    while proc.frames_done < 40:
        time.sleep(0.01)
    proc.pause()
    n = proc.frames_done
    assert len(count) == n  # every frame before the reply was delivered
    time.sleep(0.3)
    assert proc.frames_done == n == len(count)
    proc.request_step(5)
    deadline = time.monotonic() + 10
    while proc.frames_done < n + 5 and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.2)
    assert proc.frames_done == n + 5 and count[-5:] == list(range(n, n + 5))  # 0-based
    proc.reset()
    assert proc.frames_done == 0 and proc.latest() is None
    assert proc.tracker.frame_count == 0


def test_locked_holds_the_child_between_frames(proc) -> None:
    proc.start()
    while proc.frames_done < 10:
        time.sleep(0.01)
    first = []
    ev = threading.Event()

    def on(snap) -> None:
        first.append(snap.result.frame)
        ev.set()

    with proc.locked():
        n = proc.frames_done
        time.sleep(0.2)
        assert proc.frames_done == n  # held: no frame while locked
        proc.tracker.reset()
        proc.tracker.force_static_search()
        assert proc.tracker.frame_count == 0
        # listening from inside the hold: the first frame after it cannot slip past
        proc.add_listener(on)
    assert ev.wait(5)
    assert first[0] == 0  # the first frame after the hold is the reset tracker's first


def test_errors_come_back_and_the_child_goes_with_its_parent(proc) -> None:
    with pytest.raises(ValueError, match="unknown command"):
        proc._call("bogus")
    assert proc.step_once() is not None  # still serving
    pid = proc.pid
    assert os.getsid(pid) != os.getsid(0)  # a session (scheduling group) of its own
    proc._ch.sock.shutdown(socket.SHUT_RDWR)  # as if the parent died
    deadline = time.monotonic() + 10
    while proc._proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc._proc.poll() is not None, "the engine must end when its parent is gone"
    with pytest.raises(EngineProcessError):
        proc.step_once()


def test_the_console_bench_reads_the_engine_process_cpu_time() -> None:
    """``otelo bench --console`` divides pairs by the engine process's CPU seconds."""
    from app.bench_console import _cpu_seconds

    runner = ProcessRunner("B", fps=25.0, seed=3, params=Params(), realtime=False)
    runner.start()
    try:
        time.sleep(0.3)
        c0 = _cpu_seconds(runner.pid)
        time.sleep(1.0)
        c1 = _cpu_seconds(runner.pid)
    finally:
        runner.stop()
    assert c0 is not None and c1 is not None
    # a full-speed engine is one busy thread: close to one core, never two
    assert 0.3 <= c1 - c0 <= 1.3
    assert _cpu_seconds(None) is None
    assert _cpu_seconds(2**22 + 12345) is None  # beyond pid_max: no such process
