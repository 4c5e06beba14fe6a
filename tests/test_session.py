"""The live session: recording from the console reproduces exactly on re-run."""

import dataclasses
import time
from pathlib import Path

import pytest

from app.recordings import open_recording, reproduces
from app.session import Session, SessionError
from tracker import ParamError, Params


def _wait(cond, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return False


def test_console_recording_replays_exactly(tmp_path) -> None:
    s = Session("sim:B", realtime=False, recordings_dir=tmp_path, presets_dir=tmp_path)
    s.start()
    try:
        assert _wait(lambda: s.frames_done > 30)
        state = s.start_recording()
        assert state["recording"] and state["path"].startswith(str(tmp_path))
        with pytest.raises(SessionError, match="already recording"):
            s.start_recording()
        start = s.frames_done
        assert _wait(lambda: s.frames_done > start + 40)
        s.set_params({"a3": 0.6})
        assert _wait(lambda: (snap := s.latest()) is not None and snap.result.targets)
        s.attend(s.latest().result.targets[0].id)
        assert _wait(lambda: s.frames_done > start + 80)
        path = s.stop_recording()["last"]
    finally:
        s.stop()
    rec = open_recording(path)
    assert rec.n_frames > 80
    assert [e.data["action"] for e in rec.operator_actions] == ["static-search", "attend"]
    assert rec.params_changes[-1].data["params"]["a3"] == 0.6
    n, first_diff = reproduces(rec)
    assert first_diff is None and n == rec.n_frames


def test_bad_parameter_change_changes_nothing(tmp_path) -> None:
    s = Session("sim:A", realtime=False, presets_dir=tmp_path)
    before = s.params.to_dict()
    version = s.params_version
    with pytest.raises(ParamError, match=r"l_d: must be in \[0.5, 200\]"):
        s.set_params({"a3": 0.5, "l_d": -1.0})
    assert s.params.to_dict() == before and s.params_version == version
    with pytest.raises(ParamError, match="nope: unknown parameter"):
        s.set_params({"nope": 1})
    assert s.params.to_dict() == before


def test_presets_round_trip_and_names_are_confined(tmp_path) -> None:
    s = Session("sim:A", realtime=False, presets_dir=tmp_path)
    s.set_params({"a3": 0.45, "q": 5.0})
    s.save_preset("fast pursuit")
    s.reset_params()
    assert s.params.a3 == 0.3 and s.params == Params.preset("paper")
    s.load_preset("fast pursuit")
    assert s.params.a3 == 0.45 and s.params.q == 5.0
    assert s.list_presets() == ["fast pursuit"]
    for bad in ("../evil", "/etc/passwd", "", ".hidden"):
        with pytest.raises(SessionError):
            s.save_preset(bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fast pursuit.json"]


def test_a_release_by_loss_is_told_for_ten_seconds_then_no_more() -> None:
    from app.session.summaries import RELEASE_NOTE_S, attend_state
    from tests.test_identity_metric import _frame

    res = _frame(250, [], None)  # t = 10.0 s
    told = attend_state(res, None, (12, 8.0))
    assert told is not None and told["released_id"] == 12
    assert told["note"] == "target 12 lost longer than the memory: released 2.0 s ago"
    assert RELEASE_NOTE_S == 10.0
    assert attend_state(res, None, (12, 0.0)) is not None  # 10.0 s ago: still told
    assert attend_state(res, None, (12, -0.04)) is None  # 10.04 s ago: no more
    chosen = attend_state(res, 12, None)  # the latest frame tracks none: asked for since
    assert chosen["note"] == "target 12 chosen: tracked from the next frame"
    seen = dataclasses.replace(_frame(251, [(12, 80.0), (7, 20.0)], 7), attended_id=12)
    assert attend_state(seen, 12, None)["note"] == "target 12 chosen: the head turns to it"
    tracking = attend_state(_frame(251, [(12, 80.0)], 12), 12, (12, -100.0))
    assert tracking["note"] == "tracking target 12"


def test_the_truths_word_on_a_request_names_the_object_and_the_share() -> None:
    from app.session.summaries import attention_truth_note

    truth = {"id": 7, "object": "target2", "on_object": 0.234}
    assert attention_truth_note(truth, 7) == " · truth: on target2 23 % of the frames"
    assert attention_truth_note(truth, 8) == ""  # another request
    assert attention_truth_note({**truth, "on_object": None}, 7) == ""  # no frame seen yet
    assert attention_truth_note(None, 7) == ""  # no truth (a real source)


def test_two_recordings_started_in_one_second_get_two_files(tmp_path) -> None:
    # the default name is the UTC second: the second file once overwrote the first
    s = Session("sim:A", realtime=False, recordings_dir=tmp_path, presets_dir=tmp_path)
    s.start()
    try:
        first = s.start_recording()["path"]
        s.stop_recording()
        second = s.start_recording()["path"]
        s.stop_recording()
    finally:
        s.stop()
    if Path(first).stem[:16] == Path(second).stem[:16]:  # the same second: the -2 name
        assert second == first.removesuffix(".mcap") + "-2.mcap"
    assert first != second and Path(first).exists() and Path(second).exists()


def test_recording_to_a_taken_path_is_refused_and_changes_nothing(tmp_path) -> None:
    taken = tmp_path / "taken.mcap"
    taken.write_bytes(b"a researcher's recording")
    s = Session("sim:A", realtime=False, recordings_dir=tmp_path, presets_dir=tmp_path)
    s.start()
    try:
        assert _wait(lambda: s.frames_done > 5)
        frames = s.frames_done
        with pytest.raises(SessionError, match="taken.mcap: a file is there; a recording is"):
            s.start_recording(taken)
        assert not s.recording_state()["recording"]
        assert _wait(lambda: s.frames_done > frames + 5)  # the tracker ran on, not restarted
    finally:
        s.stop()
    assert taken.read_bytes() == b"a researcher's recording"
