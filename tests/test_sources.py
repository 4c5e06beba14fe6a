"""Image sources (app.sources): source strings, cameras, files, folders, the virtual head.

Every test generates its own footage (MJPG in .avi, written by this OpenCV build) or uses fake
captures injected into the capture threads; nothing is downloaded, no camera is needed.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.loop import ThreadRunner as Runner
from app.sources import (
    FORMS,
    CameraSource,
    SourceError,
    UnhandledSource,
    VirtualHeadSource,
    find_frame_pairs,
    list_cameras,
    open_source,
    parse_source,
    sources_main,
)
from tracker import Params
from tracker.metric import in_window
from tracker.types import HeadCommand, HeadState

FOURCC = cv2.VideoWriter_fourcc(*"MJPG")


# --- helpers ---------------------------------------------------------------------------------
def write_video(path: Path, frames: list[np.ndarray], fps: float = 25.0) -> Path:
    h, w = frames[0].shape[:2]
    colour = frames[0].ndim == 3
    wr = cv2.VideoWriter(str(path), FOURCC, fps, (w, h), colour)
    assert wr.isOpened(), "this OpenCV build cannot write MJPG .avi"
    for f in frames:
        wr.write(f)
    wr.release()
    return path


_TLS = threading.local()


def tick_clock() -> float:
    """Capture clock of the fake cameras: the nominal time of the frame the calling capture
    thread just grabbed (free of sleep jitter), ``time.monotonic()`` elsewhere."""
    return getattr(_TLS, "tick", None) or time.monotonic()


def uniform(value: int, w: int = 320, h: int = 240) -> np.ndarray:
    return np.full((h, w, 3), value, np.uint8)


class FakeCamera:
    """A capture object on a shared frame grid: frame k at ``base + offset + k / fps``.

    ``plugged`` (an Event shared by every instance of one device) simulates the cable: while
    cleared, open fails and grab() returns False. Image pixel (0, 0) holds ``seq % 256`` and
    the left/right halves hold ``left``/``right`` grey levels (for side-by-side tests).
    """

    def __init__(
        self,
        base: float,
        fps: float,
        offset: float = 0.0,
        plugged: threading.Event | None = None,
        size: tuple[int, int] = (320, 240),
        left: int = 100,
        right: int = 100,
    ) -> None:
        self.base, self.period, self.offset = base, 1.0 / fps, offset
        self.plugged = plugged
        self.size = size
        self.left, self.right = left, right
        self.opened = plugged is None or plugged.is_set()
        self.k = 0

    def isOpened(self) -> bool:  # noqa: N802 - OpenCV's name
        return self.opened

    def grab(self) -> bool:
        if self.plugged is not None and not self.plugged.is_set():
            time.sleep(self.period)
            return False
        now = time.monotonic()
        k = math.ceil((now - self.base - self.offset) / self.period)
        due = self.base + self.offset + k * self.period
        if due > now:
            time.sleep(due - now)
        _TLS.tick = due
        self.k += 1
        return True

    def retrieve(self) -> tuple[bool, np.ndarray]:
        w, h = self.size
        img = np.empty((h, w, 3), np.uint8)
        img[:, : w // 2] = self.left
        img[:, w // 2 :] = self.right
        img[:4, :4] = (self.k - 1) % 256  # 4x4 block survives resizing by 2
        return True, img

    def release(self) -> None:
        self.opened = False


def fake_opener(**kw):
    return lambda: FakeCamera(**kw)


# --- 1. source strings -----------------------------------------------------------------------
def test_parse_good_forms() -> None:
    p = parse_source("cameras:0,1")
    assert (p.kind, p.args) == ("cameras", ("0", "1"))
    p = parse_source("cameras:/dev/video2,/dev/video4?size=640x480&timeout=0.5")
    assert p.args == ("/dev/video2", "/dev/video4")
    assert p.options == {"size": (640, 480), "timeout": 0.5}
    assert parse_source("sbs:0").args == ("0",)
    assert parse_source("video:a.avi,b.avi?loop=1").options == {"loop": True}
    assert parse_source("sbs-video:C:/clips/x.avi").args == ("C:/clips/x.avi",)
    assert parse_source("frames:/data/run1").kind == "frames"
    p = parse_source("virtual:w.mp4?scale=2&disparity=-3.5&projection=crop")
    assert p.options == {"scale": 2.0, "disparity": -3.5, "projection": "crop"}
    assert parse_source("sim:B") is None
    assert parse_source("replay:recordings/x.mcap") is None
    with pytest.raises(UnhandledSource, match="opened by the session"):
        open_source("sim:A")


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("", "empty source"),
        ("webcam", "missing 'KIND:' prefix"),
        ("usb:0", "unknown kind 'usb'"),
        ("cameras:0", "cameras: needs two devices separated by a comma"),
        ("cameras:0,1,2", "needs exactly two devices"),
        ("cameras:1,1", "the two devices must differ"),
        ("sbs:0,1", "sbs: takes one device"),
        ("video:left.avi", "video: needs two video files"),
        ("sbs-video:", "sbs-video: needs a file"),
        ("frames:", "frames: needs a folder"),
        ("virtual:w.avi?zoom=2", "unknown option 'zoom' for virtual; known: border, "),
        ("virtual:w.avi?scale=-1", "option scale='-1': expected a positive number"),
        ("video:a.avi,b.avi?loop=maybe", "option loop='maybe': expected 0 or 1"),
        ("cameras:0,1?size=640", "expected WIDTHxHEIGHT"),
        ("virtual:w.avi?projection=fisheye", "expected one of rotation, crop"),
        ("sbs:0?loop", "unknown option 'loop' for sbs"),
    ],
)
def test_parse_bad_forms_name_the_problem_and_the_allowed_forms(spec: str, message: str) -> None:
    with pytest.raises(SourceError) as err:
        parse_source(spec)
    text = str(err.value)
    assert message in text
    # a bad option of a right form lists the kind's options, not every form (a new-user
    # trial found the forms beside the point there)
    assert text.endswith("allowed: " + FORMS) == (" option " not in text)
    assert "\n" not in text


def test_a_misspelt_option_is_pointed_to_its_name() -> None:
    with pytest.raises(SourceError) as err:
        parse_source("virtual:w.avi?scal=2")
    assert str(err.value).startswith(
        "bad source 'virtual:w.avi?scal=2': unknown option 'scal' for virtual (did you mean "
        "scale?); known: "
    )


def test_open_reports_missing_files(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match="video file not found: .*nope.avi"):
        open_source(f"video:{tmp_path}/nope.avi,{tmp_path}/nope2.avi")
    with pytest.raises(SourceError, match="frames folder not found"):
        open_source(f"frames:{tmp_path}/none")
    with pytest.raises(SourceError, match="world video or image not found"):
        open_source(f"virtual:{tmp_path}/w.avi")
    with pytest.raises(SourceError, match="no image pairs"):
        open_source(f"frames:{tmp_path}")


# --- 2. files --------------------------------------------------------------------------------
def test_two_video_files_paired(tmp_path: Path) -> None:
    n = 20
    left = write_video(tmp_path / "l.avi", [uniform(40 + 5 * k) for k in range(n)])
    right = write_video(tmp_path / "r.avi", [uniform(220 - 5 * k) for k in range(n)])
    src = open_source(f"video:{left},{right}", realtime=False)
    assert src.n_frames == n and src.fps == pytest.approx(25.0)
    frames = []
    while not src.done:
        f = src.grab()
        if not f.stale:
            frames.append(f)
    assert len(frames) == n
    for k, f in enumerate(frames):
        for img in (f.dominant, f.nondominant):
            assert img.shape == (120, 160) and img.dtype == np.uint8 and img.ndim == 2
        assert f.index == k and f.t == pytest.approx(k / 25.0, abs=1e-6)
        assert abs(float(f.dominant.mean()) - (40 + 5 * k)) < 3
        assert abs(float(f.nondominant.mean()) - (220 - 5 * k)) < 3
        assert f.skew_ms == pytest.approx(0.0, abs=1e-6) and f.truth is None
        assert f.head == HeadState()
    st = src.status()
    assert st["pairs"] == n and st["cameras"][0]["frames"] == n and st["skew"]["max_abs_ms"] == 0
    last = src.grab()  # past the end: the last pair again, flagged
    assert last.stale and last.t > frames[-1].t
    src.reset()
    again = src.grab()
    assert again.index == 0 and abs(float(again.dominant.mean()) - 40) < 3
    src.close()


def test_live_video_is_paced_and_a_slow_reader_gets_the_newest_frame(tmp_path: Path) -> None:
    path = write_video(tmp_path / "sbs.avi", [uniform(k * 4, w=320, h=120) for k in range(60)])
    src = open_source(f"sbs-video:{path}", realtime=True)
    t0 = time.monotonic()
    first = [src.grab().seq[0] for _ in range(6)]  # a fast reader: paced at 25 frames/s
    elapsed = time.monotonic() - t0
    assert elapsed >= 5 / 25.0 - 0.005  # not as fast as possible (fast mode: ~5 ms)
    if elapsed < 0.25:  # (a heavily loaded machine may be late and skip)
        assert first == [0, 1, 2, 3, 4, 5] and src.status()["cameras"][0]["drops"] == 0
    seqs = []
    for _ in range(5):  # a reader 3x slower than the file
        time.sleep(0.12)
        seqs.append(src.grab().seq[0])
    steps = np.diff([first[-1], *seqs])
    assert all(s >= 2 for s in steps)  # never the next frame of a backlog
    assert src.status()["cameras"][0]["drops"] == seqs[-1] + 1 - 11  # all not taken
    src.close()


def test_side_by_side_split_left_half_is_dominant(tmp_path: Path) -> None:
    img = np.zeros((120, 320, 3), np.uint8)
    img[:, :160] = (0, 0, 255)  # left half red  -> grey 76
    img[:, 160:] = (255, 0, 0)  # right half blue -> grey 29
    cv2.rectangle(img, (20, 20), (60, 60), (255, 255, 255), -1)  # a white square, left only
    path = write_video(tmp_path / "sbs.avi", [img] * 5)
    src = open_source(f"sbs-video:{path}", realtime=False)
    f = src.grab()
    assert f.dominant.shape == (120, 160) == f.nondominant.shape
    assert f.dominant[40, 40] > 240 and abs(int(f.dominant[100, 120]) - 76) <= 3
    assert abs(int(f.nondominant[40, 40]) - 29) <= 3 and f.nondominant.max() < 60
    # the same from a live side-by-side camera
    base = time.monotonic()
    cam = CameraSource(
        [fake_opener(base=base, fps=50.0, size=(640, 240), left=200, right=30)], layout="sbs"
    )
    try:
        g = cam.grab()
        assert g.dominant.shape == (120, 160)
        assert abs(float(np.median(g.dominant)) - 200) < 1
        assert abs(float(np.median(g.nondominant)) - 30) < 1 and g.skew_ms == 0.0
    finally:
        cam.close()


def test_frames_folder_both_conventions(tmp_path: Path) -> None:
    flat = tmp_path / "flat"
    flat.mkdir()
    for k in (1, 2, 10):
        cv2.imwrite(str(flat / f"frame{k}_L.png"), uniform(10 * k, 320, 240))
        cv2.imwrite(str(flat / f"frame{k}_R.png"), uniform(250 - 10 * k, 320, 240))
    cv2.imwrite(str(flat / "frame11_L.png"), uniform(0))  # no partner: ignored
    pairs, unpaired = find_frame_pairs(flat)
    assert [p[0].name for p in pairs] == ["frame1_L.png", "frame2_L.png", "frame10_L.png"]
    assert unpaired == 1
    src = open_source(f"frames:{flat}", fps=10.0, realtime=False)
    got = [src.grab() for _ in range(3)]
    assert [int(f.dominant.mean()) for f in got] == [10, 20, 100]
    assert [int(f.nondominant.mean()) for f in got] == [240, 230, 150]
    assert [f.t for f in got] == pytest.approx([0.0, 0.1, 0.2])
    assert src.n_frames == 3 and src.status()["unpaired"] == 1 and src.grab().stale

    sub = tmp_path / "sub"
    (sub / "left").mkdir(parents=True)
    (sub / "right").mkdir()
    for k in range(4):
        cv2.imwrite(str(sub / "left" / f"{k:04d}.png"), np.full((60, 80), 30 + k, np.uint8))
        cv2.imwrite(str(sub / "right" / f"{k:04d}.png"), np.full((60, 80), 200 + k, np.uint8))
    src = open_source(f"frames:{sub}", realtime=False, width=80, height=60)
    f = [src.grab() for _ in range(4)]
    assert [int(x.dominant[0, 0]) for x in f] == [30, 31, 32, 33]
    assert [int(x.nondominant[0, 0]) for x in f] == [200, 201, 202, 203]


# --- 3. live cameras: pairing, latest frame, failure -----------------------------------------
@pytest.mark.parametrize("offset_ms", [12.0, -15.0])
def test_pairing_by_capture_time_reports_the_skew(offset_ms: float) -> None:
    base = time.monotonic()
    src = CameraSource(
        [
            fake_opener(base=base, fps=25.0, offset=0.0),
            fake_opener(base=base, fps=25.0, offset=offset_ms / 1e3),
        ],
        fps=25.0,
        clock=tick_clock,
    )
    try:
        frames = [src.grab() for _ in range(25)][3:]  # after warm-up
        skews = np.array([f.skew_ms for f in frames])
        assert not any(f.stale for f in frames)
        # the nearest partner (the other candidate is 40 - |offset| ms away): exactly the
        # offset, but for a frame a starved fake camera thread may have skipped
        exact = np.abs(skews - offset_ms) < 0.01
        assert exact.mean() >= 0.9, skews
        stats = src.status()["skew"]
        assert stats["mean_ms"] == pytest.approx(offset_ms, abs=3.0)
        intervals = np.diff([f.t for f in frames])
        assert np.median(intervals) == pytest.approx(0.04, abs=1e-6)
    finally:
        src.close()


def test_slow_reader_gets_the_newest_frame_and_drops_are_counted() -> None:
    base = time.monotonic()
    src = CameraSource(
        [fake_opener(base=base, fps=200.0), fake_opener(base=base, fps=200.0, offset=0.001)],
        fps=200.0,
    )
    try:
        seqs, ages = [], []
        for _ in range(8):
            time.sleep(0.05)  # the reader: 20 pairs/s; the cameras: 200 frames/s
            f = src.grab()
            age_ms = (time.monotonic() - f.t) * 1e3
            with src.cond:
                newest = src.cameras[0].newest().seq
            assert newest - f.seq[0] <= 2  # the newest frame, not a queued one
            ages.append(age_ms)
            assert int(f.dominant[0, 0]) == f.seq[0] % 256  # the image is that frame's
            seqs.append(f.seq[0])
        assert np.median(ages) < 10.0  # ~2 ms; the oldest of a queue would be >= 50 ms old
        assert np.all(np.diff(seqs) >= 3)  # ~10 frames between reads
        st = src.status()["cameras"][0]
        assert st["drops"] == seqs[-1] + 1 - len(seqs)  # every frame not taken is counted
        assert st["frames"] >= seqs[-1] + 1 and st["ok"]
    finally:
        src.close()


def test_unplugged_camera_fails_source_keeps_running_and_reconnects() -> None:
    base = time.monotonic()
    plugged = threading.Event()
    plugged.set()
    src = CameraSource(
        [
            fake_opener(base=base, fps=50.0),
            fake_opener(base=base, fps=50.0, offset=0.002, plugged=plugged),
        ],
        fps=50.0,
        clock=tick_clock,
        timeout=0.2,
        fail_after=2,
        backoff_initial=0.05,
        backoff_max=0.2,
    )
    try:
        fresh = [src.grab() for _ in range(5)]
        assert not any(f.stale for f in fresh) and src.status()["ok"]
        plugged.clear()  # unplug the right camera
        deadline = time.monotonic() + 3.0
        while src.status()["cameras"][1]["state"] != "failed" and time.monotonic() < deadline:
            time.sleep(0.02)
        st = src.status()
        assert st["cameras"][1]["state"] == "failed" and not st["cameras"][1]["ok"]
        assert "read failed" in st["cameras"][1]["message"]
        assert st["cameras"][0]["ok"] and not st["ok"]
        t0 = time.monotonic()
        stale = [src.grab() for _ in range(3)]
        assert all(f.stale for f in stale)
        assert time.monotonic() - t0 == pytest.approx(0.6, abs=0.15)  # timeout 0.2 s each
        assert [f.index for f in stale] == [5, 6, 7] and stale[0].t > fresh[-1].t
        assert np.array_equal(stale[0].dominant, fresh[-1].dominant)
        plugged.set()  # plug it back
        deadline = time.monotonic() + 3.0
        f = src.grab()
        while f.stale and time.monotonic() < deadline:
            f = src.grab()
        assert not f.stale
        st = src.status()
        assert st["ok"] and st["cameras"][1]["reconnects"] >= 1
        assert st["cameras"][1]["failures"] >= 1 and st["stale_pairs"] >= 3
        assert st["cameras"][1]["last_frame_age_s"] < 0.1
        # paired as before the outage (offset 2 ms), not with the neighbouring frame (-18 ms)
        skews = np.array([src.grab().skew_ms for _ in range(10)])
        assert np.mean(np.abs(skews - 2.0) < 0.01) >= 0.9, skews
    finally:
        src.close()


def test_head_driver_is_read_at_capture_and_commanded() -> None:
    class Head:
        def __init__(self) -> None:
            self.reads = 0
            self.commands: list[HeadCommand] = []

        def read(self) -> HeadState:
            self.reads += 1
            return HeadState(tilt=0.001 * self.reads)

        def command(self, cmd: HeadCommand) -> None:
            self.commands.append(cmd)

    head = Head()
    base = time.monotonic()
    src = CameraSource([fake_opener(base=base, fps=50.0)], layout="sbs", head=head)
    try:
        a, b = src.grab(), src.grab()
        assert 0.0 < a.head.tilt < b.head.tilt  # one reading per captured frame
        src.command(HeadCommand("velocity", tilt=0.1))
        assert head.commands[-1].kind == "velocity"
    finally:
        src.close()
    no_head = CameraSource([fake_opener(base=base, fps=50.0)], layout="sbs")
    try:
        assert no_head.grab().head == HeadState()
        no_head.command(HeadCommand("stop"))
        assert no_head.status()["commands_ignored"] == 1
    finally:
        no_head.close()


def test_list_cameras_and_sources_main(capsys: pytest.CaptureFixture[str]) -> None:
    class Cap:
        def __init__(self, i: int) -> None:
            self.i = i

        def isOpened(self) -> bool:  # noqa: N802
            return self.i in (1, 3)

        def read(self):
            return True, np.zeros((480, 640, 3), np.uint8)

        def get(self, prop: int) -> float:
            return 30.0

        def getBackendName(self) -> str:  # noqa: N802
            return "FAKE"

        def release(self) -> None:
            pass

    found = list_cameras(5, opener=Cap)
    assert [c["index"] for c in found] == [1, 3]
    assert found[0]["width"] == 640 and found[0]["height"] == 480 and found[0]["frame"]
    assert sources_main(["--max-index", "2"]) == 0
    out = capsys.readouterr().out
    assert "source strings: cameras:DEV,DEV" in out


# --- 4. the virtual head -----------------------------------------------------------------------
def _texture(rng: np.random.Generator, h: int, w: int, cell: int, lo: float, hi: float):
    small = rng.uniform(lo, hi, (h // cell + 2, w // cell + 2)).astype(np.float32)
    size = ((w // cell + 2) * cell, (h // cell + 2) * cell)
    return cv2.resize(small, size, interpolation=cv2.INTER_CUBIC)[:h, :w]


def make_world(path: Path, n: int = 300, fps: float = 25.0) -> list[tuple[float, float]]:
    """A 640 x 240 world: textured background, a 28 px textured square moving horizontally
    (x = 320 +- 200 px, period 12 s: up to 105 px/s, i.e. 27 deg/s at f_u = 221.8). Returns
    the square's true centre (world px) per frame."""
    rng = np.random.default_rng(3)
    w, h, side = 640, 240, 28
    bg = _texture(rng, h, w, 6, 60, 190)
    square = _texture(rng, side, side, 3, 0, 255)
    frames, centres = [], []
    for k in range(n):
        cx = (w - 1) / 2 + 200.0 * math.sin(2 * math.pi * (k / fps) / 12.0)
        cy = (h - 1) / 2 + 10.0
        x0, y0 = int(round(cx - side / 2)), int(round(cy - side / 2))
        img = bg.copy()
        img[y0 : y0 + side, x0 : x0 + side] = square
        centres.append((x0 + (side - 1) / 2, y0 + (side - 1) / 2))
        frames.append(np.clip(img + 0.5, 0, 255).astype(np.uint8))
    write_video(path, frames, fps)
    return centres


def test_virtual_geometry_follows_eq12(tmp_path: Path) -> None:
    world = np.full((240, 640), 50, np.uint8)
    f_u = Params().f_u
    gamma = math.radians(10.0)
    x = (640 - 1) / 2 + f_u * math.tan(gamma)
    cv2.circle(world, (round(x), 120), 2, 255, -1)
    for projection in ("rotation", "crop"):
        src = VirtualHeadSource(world, projection=projection)
        u, v = src.world_to_image(x, 119.5, angles=(0.0, gamma, gamma))
        assert (u, v) == pytest.approx((79.5, 59.5), abs=1e-6)
        src.grab()
        src.command(HeadCommand("position", tilt=0.0, verg_dom=gamma, verg_nondom=gamma))
        states = [src.grab() for _ in range(10)]
        assert states[0].head.ballistic and not states[-1].head.ballistic
        f = states[-1]
        assert f.angles[1] == pytest.approx(gamma, abs=1e-9)
        assert f.head.verg_dom == pytest.approx(gamma, abs=math.radians(1 / 166.67))
        ys, xs = np.nonzero(f.dominant > 200)
        assert abs(xs.mean() - 79.5) < 1.0 and abs(ys.mean() - 59.5) < 1.5


def test_virtual_head_keeps_the_moving_square_in_the_test_window(tmp_path: Path) -> None:
    path = tmp_path / "world.avi"
    centres = make_world(path)
    src = open_source(f"virtual:{path}", realtime=False)
    assert src.n_frames == 300 and src.world_size == (640, 240)
    runner = Runner(src, params=Params.preset("25fps"))
    tracked = inside = ballistic = 0
    travel = 0.0
    while (snap := runner.step_once()) is not None:
        res, frame = snap.result, snap.frame
        assert frame.truth is None
        travel = max(travel, abs(math.degrees(frame.angles[1])))
        if frame.head.ballistic:
            ballistic += 1
            assert not res.processed  # dropped during the ballistic motion, as in the sim
        if res.tracked_id is not None and res.motion in ("saccade", "smooth_pursuit"):
            tracked += 1
            p = src.world_to_image(*centres[frame.world_index], frame.angles)
            inside += in_window(p, 160, 120, 30)
    assert runner.frames_done == 300
    assert tracked >= 0.8 * 300  # it locks on and keeps tracking
    assert ballistic >= 1  # the acquisition is a ballistic move
    lock_on = inside / tracked
    print(f"virtual head lock-on: {inside}/{tracked} = {lock_on:.3f}")
    assert lock_on >= 0.8
    assert travel > 30.0  # the head really followed it over the world (+-42 deg)


def test_a_failing_head_read_gives_the_last_good_state() -> None:
    from app.sources import SourceHead

    class Flaky:
        def __init__(self) -> None:
            self.fail = False

        def read(self) -> HeadState:
            if self.fail:
                raise OSError("unplugged")
            return HeadState(tilt=0.25)

        def command(self, cmd: HeadCommand) -> None: ...

    drv = Flaky()
    head = SourceHead(drv)
    assert head.read().tilt == 0.25 and head.error == ""
    drv.fail = True
    assert head.read().tilt == 0.25  # the last good reading, the cameras go on
    assert head.errors == 1 and head.error == "OSError: unplugged"
    with pytest.raises(SourceError, match="read"):
        SourceHead(object())  # type: ignore[arg-type]
