"""The closed-loop runner in a background thread: pause, step, resume, reset, latest."""

import time

from app.loop import ThreadRunner as Runner
from tracker import Params
from tracker.sim import Simulator


def _wait(cond, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return False


def test_pause_step_resume_reset() -> None:
    runner = Runner(Simulator("A", fps=25, duration=60, seed=1), params=Params())
    runner.start(paused=True)
    try:
        time.sleep(0.2)
        assert runner.frames_done == 0 and runner.latest() is None
        runner.request_step(3)
        assert _wait(lambda: runner.frames_done == 3)
        time.sleep(0.2)
        assert runner.frames_done == 3  # stepping stops after exactly three frames
        assert runner.latest().frame.index == 2
        runner.resume()
        assert _wait(lambda: runner.frames_done > 20)
        runner.pause()
        time.sleep(0.1)
        n = runner.frames_done
        time.sleep(0.2)
        assert runner.frames_done == n
        runner.reset()
        assert runner.frames_done == 0 and runner.latest() is None
        runner.request_step(1)
        assert _wait(lambda: runner.frames_done == 1)
        assert runner.latest().frame.index == 0 and runner.latest().result.frame == 0
    finally:
        runner.stop()


def test_realtime_paces_at_the_frame_rate() -> None:
    runner = Runner(Simulator("A", fps=25, duration=60, seed=1), realtime=True)
    runner.start()
    try:
        time.sleep(1.0)
        n = runner.frames_done
    finally:
        runner.stop()
    assert 15 <= n <= 30  # 25 frames in a second, with slack for a loaded machine


def test_params_set_from_another_thread_apply() -> None:
    runner = Runner(Simulator("A", fps=25, duration=60, seed=1))
    runner.start()
    try:
        assert _wait(lambda: runner.frames_done > 10)
        runner.set_params(Params(a3=0.77))
        assert _wait(
            lambda: (
                (s := runner.latest()) is not None
                and s.result.targets
                and s.result.targets[0].terms["density"] == 0.77 * s.result.targets[0].density
            )
        )
    finally:
        runner.stop()


class _GatedSource:
    """The simulator whose grab waits for ``gate`` once ``hold`` is set: a slow frame."""

    def __init__(self) -> None:
        import threading

        self.sim = Simulator("A", fps=25, duration=60, seed=1)
        self.fps = self.sim.fps
        self.hold = threading.Event()
        self.gate = threading.Event()
        self.grabbing = threading.Event()

    def grab(self):  # noqa: ANN201
        if self.hold.is_set():
            self.grabbing.set()
            self.gate.wait(10.0)
        return self.sim.grab()

    def __getattr__(self, name: str):  # noqa: ANN204 - command, reset, close, n_frames
        return getattr(self.sim, name)


def test_pause_returns_once_the_frame_in_progress_is_done() -> None:
    """No frame counts after a pause returns (CI saw a slow frame land after one)."""
    import threading

    source = _GatedSource()
    runner = Runner(source, params=Params())
    runner.start()
    try:
        assert _wait(lambda: runner.frames_done > 3)
        source.hold.set()
        assert source.grabbing.wait(5.0)  # a frame is in progress, held in its grab
        done = threading.Event()
        pauser = threading.Thread(target=lambda: (runner.pause(), done.set()))
        pauser.start()
        assert not done.wait(0.3)  # the pause waits for the frame in progress
        n = runner.frames_done
        source.hold.clear()
        source.gate.set()
        assert done.wait(5.0)
        assert runner.frames_done == n + 1  # that frame, and no other after the pause
        time.sleep(0.2)
        assert runner.frames_done == n + 1
        pauser.join()
    finally:
        source.gate.set()
        runner.stop()
