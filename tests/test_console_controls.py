"""Controls that cannot work are disabled, or hidden where viser cannot disable them (a
button group). A new-user trial pressed Play with no recording open, Open and Delete with
none in the folder, and Apply with no study."""

from __future__ import annotations

import time

import pytest

from app.console import Console
from app.session import Session


@pytest.fixture
def console(tmp_path):
    session = Session("sim:A", presets_dir=tmp_path, recordings_dir=tmp_path / "rec")
    console = Console(session, port=0).start()
    session.start()  # the engine runs: frames to record, targets to attend
    yield console
    console.stop()
    session.stop()


def test_with_no_recording_and_no_study_their_buttons_are_disabled(console) -> None:
    console.recordings.sync()
    console.review.sync()
    console.tune.sync_recordings()
    console.tune.sync()
    # viser cannot disable a button group: Open | Delete and the playback are hidden
    assert not console.recordings.btn_rec_action.visible and console.recordings.btn_rename.disabled
    assert not console.review.btn_playback.visible  # not reviewing a recording
    assert console.tune.btn_add.disabled  # nothing to tune on
    assert console.tune.btn_apply.disabled and console.tune.btn_preset.disabled


def test_a_recording_in_the_folder_enables_open_and_add(console) -> None:
    session = console.session
    session.start_recording()
    start, t0 = session.frames_done, time.monotonic()
    while session.frames_done < start + 5 and time.monotonic() - t0 < 20:
        time.sleep(0.05)
    assert session.frames_done >= start + 5
    session.stop_recording()
    console.recordings.sync()
    console.tune.sync_recordings()
    assert session.list_recordings(), "a recording was written"
    assert console.recordings.btn_rec_action.visible
    assert not console.recordings.btn_rename.disabled
    assert not console.tune.btn_add.disabled
    assert console.tune.btn_apply.disabled  # still no study


def _until(cond, timeout: float = 10.0) -> bool:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            return False
        time.sleep(0.05)
    return True


def test_record_is_disabled_on_a_recording_and_enabled_on_a_live_source(console) -> None:
    """A new-user trial opened a recording, went back to sim:C, and found Record still
    disabled (and, the other way, enabled on the replay): it followed the last recording
    event, not the source."""
    session = console.session
    session.start_recording()
    start = session.frames_done
    assert _until(lambda: session.frames_done >= start + 5)
    path = session.stop_recording()["last"]
    assert _until(lambda: not console.live.cb_record.disabled)
    session.set_source(f"replay:{path}")
    assert _until(lambda: console.live.cb_record.disabled)
    assert "Reviewing a recording" in console.live.md_recording.content
    session.set_source("sim:C")
    assert _until(lambda: not console.live.cb_record.disabled)
    assert console.live.md_recording.content.startswith("Not recording")


def test_the_target_list_keeps_a_choice_while_listed_and_falls_back_to_none(
    console, monkeypatch
) -> None:
    from app.console.panels.base import NONE
    from tests.test_identity_metric import _frame

    # the console's own loop pushes the live frames' targets too: it would race these
    monkeypatch.setattr(console, "_push_plots", lambda snap: None)
    live = console.live
    live.push_targets(_frame(10, [(4, 40.0), (9, 90.0)], 4))
    assert live.dd_attend.options == (NONE, "target 4", "target 9")
    assert live.dd_attend.value == NONE  # nothing chosen: not the first target
    live.dd_attend.value = "target 9"
    live.push_targets(_frame(11, [(4, 41.0), (9, 91.0), (12, 20.0)], 4))
    assert live.dd_attend.value == "target 9"  # still listed: the choice stands
    live.push_targets(_frame(12, [(4, 42.0)], 4))
    assert live.dd_attend.value == NONE  # it left: none, not whatever comes first
    # an attended target stays on the list while its request is held, seen or not
    from dataclasses import replace

    live.dd_attend.value = "target 4"
    live.push_targets(replace(_frame(13, [(12, 20.0)], 12), attended_id=4, attended_lost_s=0.5))
    assert live.dd_attend.options == (NONE, "target 4", "target 12")
    assert live.dd_attend.value == "target 4"
    live.push_targets(_frame(14, [(12, 21.0)], 12))  # released: it leaves the list
    assert live.dd_attend.options == (NONE, "target 12") and live.dd_attend.value == NONE


def test_the_attention_banner_says_what_the_truth_says_on_the_simulator(console) -> None:
    session, live = console.session, console.live
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        latest = session.latest()
        if latest is not None and latest.result.tracked_id is not None:
            break
        time.sleep(0.05)
    tid = session.latest().result.tracked_id
    assert tid is not None, "scenario A tracks its target"
    session.attend(tid)
    while time.monotonic() < deadline and not live._truth_note(tid):
        live._truth_t = -1e9  # read the truth again now
        time.sleep(0.1)
    live.sync_control()
    text = live.md_attending.content
    assert "Top-down attention:" in text and " · truth: on target1 " in text, text


def test_the_raw_timer_axis_says_what_the_timer_counts(console) -> None:
    """Under timer_unit = paper_seconds the raw timer plot had said frames (a new-user trial
    read 2.4 "frames" after 2.5 s of tracking)."""
    panel, session = console.attention, console.session
    panel.dd_mode.value = "raw"
    from tracker.attention import FIGURE_11

    timer = [row[0] for row in FIGURE_11].index("timer")
    for unit, axis in (("frames", "timer (frames)"), ("paper_seconds", "timer (s × 0.8)")):
        session.set_params({"timer_unit": unit})
        panel.push()
        assert panel.plots[timer].axes[1]["label"] == axis
    panel.dd_mode.value = "weighted"
    panel.push()
    assert panel.plots[timer].axes[1]["label"] == "1 − a4·timer"
