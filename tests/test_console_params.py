"""The Parameters tab's controls against the session, without a browser: a box being typed
in is not reset by the sync of a change to another field, and a refusal stays shown until a
value changes (CI once lost a refusal to a late sync on a loaded host)."""

from __future__ import annotations

import math

import pytest

from app.console import Console
from app.console.panels import params as params_panel
from app.console.panels.params import changed_fields, unfinished
from app.session import Session
from tracker import Params


@pytest.fixture
def console(tmp_path):
    session = Session("sim:A", presets_dir=tmp_path, recordings_dir=tmp_path)
    console = Console(session, port=0).start()
    yield console
    console.stop()


def test_changed_fields_are_those_whose_value_differs_from_the_shown_one() -> None:
    params = Params().replace(a3=0.5)
    shown = {"a1": params.a1, "a3": 0.25}
    assert changed_fields(params, shown, ["a1", "a3", "a2"]) == ["a3", "a2"]


def test_a_box_being_typed_in_survives_the_sync_of_another_fields_change(console) -> None:
    panel, session = console.params, console.session
    box = panel._handles["a3"].box
    box.value = "10"  # typed so far, not yet settled
    session.set_params({"a2": session.params.a2 + 0.25})
    panel.sync_params()
    assert box.value == "10"
    session.set_params({"a3": 0.75})  # its own field changed: the box shows the new value
    panel.sync_params()
    assert box.value == "0.75"


def test_a_number_still_being_typed_waits(console, monkeypatch) -> None:
    """Cleared to type another value, the box had been refused for its empty text after the
    pause, and ``0.`` had been applied as 0 (a new-user trial): a text that is empty or ends
    in a sign, a point or an ``e`` is not applied, whatever the pause."""
    import time

    assert [unfinished(t) for t in ("", " ", "0.", "-", "1e", "1E-", "+")] == [True] * 7
    assert [unfinished(t) for t in ("0", "0.7", "-3", "1e-3", ".5", "abc")] == [False] * 6
    monkeypatch.setattr(params_panel, "BOX_SETTLE_S", 0.05)
    panel, session = console.params, console.session
    ctl = panel._handles["a3"]
    before = session.params.a3
    for text in ("", "0.", "-"):
        ctl.box.value = text
        panel._on_box(ctl, None)
        time.sleep(0.3)
        assert session.params.a3 == before and not panel.md_param_error.visible
        assert ctl.box.value == text  # left as typed
    ctl.box.value = "0.7"
    panel._on_box(ctl, None)
    t0 = time.monotonic()
    while session.params.a3 != 0.7 and time.monotonic() - t0 < 5.0:
        time.sleep(0.02)
    assert session.params.a3 == 0.7 and ctl.box.value == "0.7"


def test_a_refusal_stays_shown_until_a_value_changes(console) -> None:
    panel, session = console.params, console.session
    ctl = panel._handles["a3"]
    ctl.box.value = "1000"
    panel._on_param(ctl, ctl.box, None)
    assert panel.md_param_error.content == "**Refused:** a3: must be in [-100, 100]; got 1000.0"
    # the box keeps what was typed, to be mended: put back to the old value, the next keys
    # had been added to it (0.5 then 0.7 typed gave 0.50.7, a new-user trial)
    assert ctl.box.value == "1000"
    kept = f"{session.params.a3:.10g}"
    assert ctl.note.visible  # and under the field itself, with the value it keeps
    assert (
        ctl.note.content
        == f"⚠ **Refused:** a3: must be in [-100, 100]; got 1000.0. It stays {kept}."
    )
    panel.sync_params()
    assert panel.md_param_error.visible and ctl.note.visible
    session.set_params({"a1": session.params.a1 + 0.25})
    panel.sync_params()
    assert not panel.md_param_error.visible and not ctl.note.visible


def test_a_controls_hint_names_the_papers_value_and_the_default_where_they_differ(
    console,
) -> None:
    handles = console.params._handles
    assert handles["vergence_bounds"].main.hint.endswith("; paper: False, default: True")
    assert handles["a3"].main.hint.endswith("; paper: 0.3")  # the paper's value is the default


def test_a_log_scale_slider_is_marked_with_values_not_logarithms(console) -> None:
    from app.console.panels.params import log_marks

    marks = log_marks(50.0, 2000.0)
    assert [t for _, t in marks] == ["50", "100", "1000", "2000"]
    assert [v for v, _ in marks] == pytest.approx([math.log10(50.0), 2.0, 3.0, math.log10(2000.0)])
    assert [t for _, t in log_marks(0.001, 0.5)] == ["0.001", "0.01", "0.1", "0.5"]
    f_u = console.params._handles["f_u"].main
    shown = f_u._impl.props._marks  # what viser sends the browser
    assert [m.label for m in shown] == ["50", "100", "1000", "2000"]  # f_u's tuning range


def test_a_slider_stretches_to_a_value_beyond_its_tuning_range(console) -> None:
    panel, session = console.params, console.session
    a4 = panel._handles["a4"]
    info = a4.info
    assert (a4.main.min, a4.main.max) == (info.tune_min, info.tune_max)  # 0 .. 0.5
    session.set_params({"a4": 2.0})  # allowed, beyond the slider's 0.5
    panel.sync_params()
    assert a4.main.value == 2.0 and a4.main.max == 2.0 and a4.main.min == info.tune_min
    session.set_params({"a4": 0.1})  # back inside: the tuning range again
    panel.sync_params()
    assert (a4.main.value, a4.main.min, a4.main.max) == (0.1, info.tune_min, info.tune_max)
    f_u = panel._handles["f_u"]  # a log scale stretches in log10
    session.set_params({"f_u": 10000.0})
    panel.sync_params()
    assert f_u.main.value == pytest.approx(4.0)
    assert 4.0 <= f_u.main.max < 4.0 + f_u.main.step  # stretched by whole steps
    q = panel._handles["superclass_factor"]  # tuning 0.5..8 by 0.1: stretched by whole steps
    session.set_params({"superclass_factor": 0.25})
    panel.sync_params()
    assert q.main.min == 0.2 and q.main.value == 0.25
    assert (1.0 - q.main.min) / q.main.step == pytest.approx(8.0)  # 1.0 still on the grid
    session.set_params({"l_ac": 0.0})  # no place on a log scale: the slider's left end
    panel.sync_params()
    l_ac = panel._handles["l_ac"]
    assert l_ac.main.value == pytest.approx(math.log10(l_ac.info.tune_min))
    assert l_ac.box.value == "0"


def test_the_preset_list_opens_on_the_preset_in_force(tmp_path) -> None:
    """A new-user trial: the default console runs preset identity, and its preset list showed
    paper (built-in), one Load preset away from switching the run to the paper's set."""
    session = Session(
        "sim:A", params=Params.preset("identity"), presets_dir=tmp_path, recordings_dir=tmp_path
    )
    assert session.preset_in_force() == ("identity", True)
    console = Console(session, port=0).start()
    try:
        assert console.params.dd_preset.value == "identity (built-in)"
    finally:
        console.stop()
    session.set_params({"a3": 0.55})
    assert session.preset_in_force() is None  # changed since: no preset is in force
    session.save_preset("mine")
    assert session.preset_in_force() == ("mine", False)
    session.set_params({"a3": 0.3})
    assert session.preset_in_force() == ("identity", True)  # the built-in ones first
