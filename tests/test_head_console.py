"""A real head driver in a live session: the console's source runs on a video through the
driver, and the API's emergency stop halts the (emulated) servos and latches."""

import math
import time

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.api import create_api
from app.heads import HeadConfig, SafeHead
from app.heads.dynamixel import DynamixelHead
from app.heads.emulators import DynamixelBusEmulator
from app.session import Session
from tests.test_heads import dxl_dict
from tracker import HeadCommand


def _video(path, n=60):
    rng = np.random.default_rng(0)
    bg = cv2.GaussianBlur((rng.random((120, 160)) * 255).astype(np.uint8), (0, 0), 2)
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25, (320, 120), False)
    for _ in range(n):
        out.write(np.hstack([bg, bg]))
    out.release()


@pytest.fixture
def live(tmp_path):
    """A live session on a side-by-side video whose head is an emulated Dynamixel bus."""
    emu = DynamixelBusEmulator()
    cfg = HeadConfig.from_dict(dxl_dict(emu.path))
    head = SafeHead(
        DynamixelHead(cfg), cfg.limits, watchdog_s=cfg.watchdog_s, register_atexit=False
    )
    video = tmp_path / "sbs.avi"
    _video(video)
    session = Session(
        f"sbs-video:{video}?loop=1",
        realtime=True,
        head=head,
        presets_dir=tmp_path,
        recordings_dir=tmp_path,
    )
    session.start()
    yield session, head
    session.stop()
    head.close()
    emu.close()


def test_emergency_stop_through_the_api(live) -> None:
    session, head = live
    client = TestClient(create_api(session))
    assert client.get("/api/head").json()["state"] != "estop"
    end = time.monotonic() + 10
    while session.frames_done < 10 and time.monotonic() < end:
        time.sleep(0.02)
    assert session.frames_done >= 10  # the engine runs on the video through the driver
    session.pause()  # no more tracker commands: the test drives the head
    time.sleep(0.1)
    for _ in range(10):  # keep the watchdog fed while the axis accelerates
        head.command(HeadCommand("velocity", 0.0, 0.3, 0.3))
        time.sleep(0.02)
    assert abs(head.read().verg_dom_vel) > 0.1
    r = client.post("/api/head/stop")
    assert r.status_code == 200 and r.json()["state"] == "estop"
    time.sleep(0.3)
    assert all(abs(v) < 1e-3 for v in (head.read().tilt_vel, head.read().verg_dom_vel))
    head.command(HeadCommand("velocity", 0.0, 0.3, 0.3))  # ignored while latched
    time.sleep(0.2)
    assert abs(head.read().verg_dom_vel) < 1e-3
    assert client.post("/api/head/release").json()["state"] != "estop"
    src = client.get("/api/source").json()
    assert src["source"].startswith("sbs-video:") and src["status"] is not None
    assert math.isfinite(head.read().verg_dom)


def test_head_routes_without_a_driver() -> None:
    client = TestClient(create_api(Session("sim:A", realtime=False)))
    r = client.post("/api/head/stop")
    assert r.status_code == 404 and r.json()["detail"][0]["field"] == "head"


def test_console_shows_the_head_and_its_emergency_stop(live) -> None:
    from app.console import Console

    session, head = live
    console = Console(session, port=0)
    console.start()
    try:
        assert console.btn_estop.label == "EMERGENCY STOP"
        end = time.monotonic() + 10
        while "**Head**" not in console.md_devices.content and time.monotonic() < end:
            time.sleep(0.05)
        assert "**Head**:" in console.md_devices.content
        assert "**Source**:" in console.md_devices.content
        head.estop()
        end = time.monotonic() + 5
        while "estop" not in console.md_devices.content and time.monotonic() < end:
            time.sleep(0.05)
        assert "estop" in console.md_devices.content
    finally:
        console.stop()
