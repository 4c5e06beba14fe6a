"""Tests of tracker.params.Params: the paper's defaults, metadata, validation, serialisation."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from tracker.params import FieldInfo, ParamError, Params

# The paper's values (SPEC.md), written out by hand.
PAPER_DEFAULTS = {
    "f_u": 221.8,
    "counts_per_deg_verg": 166.67,
    "counts_per_deg_tilt": 44.4,
    "fixation_region": 10,
    "test_window": 30,
    "opening_size": 3,
    "fovea_fraction": 0.5,
    "periphery_block": 4,
    "periphery_fraction": 0.5,
    "superclass_factor": 2.5,
    "density_ratio": 2.0 / 3.0,
    "pattern_size": 5,
    "search_size": 21,
    "l_ac": 0.15,
    "l_disp": 625.0,
    "band_rows": 13,
    "a1": 8.0,  # x #pix / (W H): 8 / (160 * 120) per pixel at 160 x 120
    "a2": 1.0 / 3.0,  # x |v| / max_veloc: 1 / (3 max_veloc)
    "a3": 0.3,
    "a4": 0.05,
    "a5": -1.0,  # x disp / W: -1/160 at 160 x 120
    "timer_unit": "frames",
    "min_occurrences": 3,
    "hold_frames": 8,
    "q": 3.0,
    "filter_w0": 0.6,
    "filter_w1": 0.3,
    "filter_w2": 0.1,
}


def _info() -> dict[str, FieldInfo]:
    return {fi.name: fi for fi in Params.fields_info()}


def _numeric() -> list[FieldInfo]:
    return [fi for fi in Params.fields_info() if fi.type in ("float", "int")]


def _range_text(fi: FieldInfo) -> str:
    return f"[{fi.min:g}, {fi.max:g}]"


# --- defaults ------------------------------------------------------------------------------


def test_defaults_are_the_papers():
    p = Params()
    for name, value in PAPER_DEFAULTS.items():
        got = getattr(p, name)
        if isinstance(value, float):
            assert got == pytest.approx(value, rel=1e-12), name
        else:
            assert got == value, name
    assert 2.5 * p.l_d > 0  # L_d is not given by the paper; only positive


def test_defaults_types():
    p = Params()
    assert isinstance(p.opening_size, int) and not isinstance(p.opening_size, bool)
    assert isinstance(p.f_u, float)
    assert isinstance(p.saccade_slip_compensation, bool)
    assert p.filter_w0 + p.filter_w1 + p.filter_w2 == pytest.approx(1.0)


# --- metadata ------------------------------------------------------------------------------


def test_every_field_has_metadata():
    names = [f.name for f in dataclasses.fields(Params)]
    infos = Params.fields_info()
    assert [fi.name for fi in infos] == names
    p = Params()
    for fi in infos:
        assert isinstance(fi.unit, str), fi.name
        assert isinstance(fi.description, str) and len(fi.description) > 5, fi.name
        assert fi.group, fi.name
        assert fi.default == getattr(p, fi.name), fi.name
        if fi.type in ("float", "int"):
            assert fi.min is not None and fi.max is not None, fi.name
            assert math.isfinite(fi.min) and math.isfinite(fi.max), fi.name
            assert fi.min < fi.max, fi.name
            assert fi.min <= fi.default <= fi.max, fi.name
        elif fi.type == "choice":
            assert fi.default in fi.choices, fi.name
        else:
            assert fi.type == "bool", fi.name
        d = fi.as_dict()
        json.dumps(d)
        assert {"name", "unit", "min", "max", "description", "default"} <= set(d)


def test_units_of_dimensioned_fields():
    info = _info()
    assert info["f_u"].unit == "px"
    assert info["counts_per_deg_verg"].unit == "counts/deg"
    assert info["counts_per_deg_tilt"].unit == "counts/deg"
    assert info["opening_size"].odd and info["pattern_size"].odd and info["search_size"].odd
    assert info["band_rows"].odd
    assert not info["f_u"].odd
    assert info["timer_unit"].type == "choice"
    assert set(info["timer_unit"].choices) == {"frames", "paper_seconds"}


# --- validation ----------------------------------------------------------------------------


def _raises(field: str, value, *fragments: str) -> ParamError:
    with pytest.raises(ParamError) as ei:
        Params(**{field: value})
    err = ei.value
    assert err.field == field
    msg = str(err)
    assert field in msg
    for frag in fragments:
        assert frag in msg, (msg, frag)
    return err


@pytest.mark.parametrize("bad", ["221.8", "abc", None, [1.0], {"v": 1}, True, False])
def test_wrong_type_for_float(bad):
    _raises("f_u", bad, "[10, 20000]")


@pytest.mark.parametrize("bad", ["3", True, 3.5, None])
def test_wrong_type_for_int(bad):
    _raises("opening_size", bad, "[1, 15]")


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nan_and_inf_rejected(bad):
    for fi in _numeric():
        _raises(fi.name, bad, f"{fi.min:g}", f"{fi.max:g}")


def test_out_of_range_every_numeric_field():
    for fi in _numeric():
        span = fi.max - fi.min
        below = fi.min - max(1.0, 0.5 * span) if fi.type == "int" else fi.min - 0.01 * span - 1e-3
        above = fi.max + max(1.0, 0.5 * span) if fi.type == "int" else fi.max + 0.01 * span + 1e-3
        if fi.type == "int":
            below, above = int(math.floor(below)), int(math.ceil(above))
            if fi.odd:
                below -= (below + 1) % 2  # keep it odd: the range, not parity, must fail
                above += (above + 1) % 2
        for v in (below, above):
            err = _raises(fi.name, v, _range_text(fi))
            assert "odd" not in str(err) or fi.odd


def test_range_edges_inclusive():
    assert Params(f_u=10.0).f_u == 10.0
    assert Params(f_u=20000).f_u == 20000.0
    assert isinstance(Params(f_u=200).f_u, float)  # an int is accepted for a float
    assert Params(l_ac=0.0).l_ac == 0.0
    _raises("l_ac", -1e-9, "[0, 10]")
    _raises("f_u", 9.999, "[10, 20000]")


def test_integral_float_for_int_field():
    p = Params(opening_size=5.0)
    assert p.opening_size == 5 and isinstance(p.opening_size, int)
    _raises("opening_size", 5.5, "[1, 15]")


@pytest.mark.parametrize(
    ("field", "value"),
    [("opening_size", 4), ("pattern_size", 6), ("search_size", 20), ("band_rows", 12)],
)
def test_even_value_for_odd_field(field, value):
    _raises(field, value, "odd")


def test_bool_and_choice_fields():
    _raises("saccade_slip_compensation", 1, "true or false")
    _raises("saccade_slip_compensation", "yes")
    _raises("timer_unit", "seconds", "frames", "paper_seconds")
    _raises("timer_unit", 0)
    assert Params(timer_unit="paper_seconds").timer_unit == "paper_seconds"
    assert Params(saccade_slip_compensation=False).saccade_slip_compensation is False


def test_cross_field_rules():
    with pytest.raises(ParamError) as ei:
        Params(pattern_size=21, search_size=21)
    assert ei.value.field == "search_size"
    with pytest.raises(ParamError) as ei:
        Params(filter_w0=0.5)  # 0.5 + 0.3 + 0.1 = 0.9
    assert "filter_w0" in str(ei.value)
    assert Params(filter_w0=0.5, filter_w1=0.4).filter_w1 == 0.4


def test_huge_integer_for_float_is_param_error():
    # 10**400 is out of range (and not representable as a float): must be a ParamError
    # naming the field, not an OverflowError
    _raises("f_u", 10**400, "[10, 20000]")
    with pytest.raises(ParamError):
        Params.from_json('{"f_u": 1' + "0" * 400 + "}")


# --- serialisation -------------------------------------------------------------------------


def test_unknown_field_in_from_dict():
    with pytest.raises(ParamError) as ei:
        Params.from_dict({"f_u": 300.0, "focal": 1.0})
    assert ei.value.field == "focal"
    assert "focal" in str(ei.value)
    with pytest.raises(ParamError):
        Params.from_dict([("f_u", 300.0)])  # type: ignore[arg-type]


def test_an_unknown_field_close_to_a_known_one_names_it():
    """A typo is named with the field meant; a name like none is refused plainly, and the
    change is refused whole either way."""
    with pytest.raises(ParamError) as ei:
        Params().replace_text({"census_gama": "12", "a1": "4"})
    assert str(ei.value) == "census_gama: unknown parameter (did you mean census_gamma?)"
    with pytest.raises(ParamError) as ei:
        Params.from_dict({"dispartiy_gate": 1.0})
    assert ei.value.message == "unknown parameter (did you mean disparity_gate?)"
    with pytest.raises(ParamError) as ei:
        Params().replace(focal=1.0)
    assert ei.value.message == "unknown parameter"


def test_from_dict_partial_uses_defaults_and_validates():
    p = Params.from_dict({"l_d": 4.0, "opening_size": 5})
    assert p.l_d == 4.0 and p.opening_size == 5
    assert p.f_u == 221.8
    with pytest.raises(ParamError) as ei:
        Params.from_dict({"opening_size": 4})
    assert ei.value.field == "opening_size"


def test_round_trips():
    p = Params(
        f_u=300.0,
        opening_size=5,
        l_ac=0.2,
        timer_unit="paper_seconds",
        saccade_slip_compensation=False,
        a5=-2.0,
        min_occurrences=2,
    )
    d = p.to_dict()
    assert set(d) == {f.name for f in dataclasses.fields(Params)}
    assert d["f_u"] == 300.0 and d["opening_size"] == 5
    assert Params.from_dict(d) == p
    text = p.to_json()
    assert json.loads(text) == d
    assert Params.from_json(text) == p
    assert Params.from_json(Params().to_json(indent=None)) == Params()


def test_from_json_errors():
    with pytest.raises(ParamError):
        Params.from_json("{not json")
    with pytest.raises(ParamError) as ei:
        Params.from_json('{"f_u": "big"}')
    assert ei.value.field == "f_u"
    with pytest.raises(ParamError):
        Params.from_json("[1, 2]")


def test_replace_validated_and_all_or_nothing():
    p = Params()
    q = p.replace(f_u=300.0, l_d=3.0)
    assert (q.f_u, q.l_d) == (300.0, 3.0)
    assert p.f_u == 221.8  # immutable
    with pytest.raises(ParamError) as ei:
        p.replace(f_u=300.0, opening_size=4)  # one good, one bad: nothing applied
    assert ei.value.field == "opening_size"
    assert p == Params()
    with pytest.raises(ParamError) as ei:
        p.replace(nope=1)
    assert ei.value.field == "nope"
    with pytest.raises(ParamError):
        p.replace(l_ac=math.nan)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.f_u = 1.0  # type: ignore[misc]


def test_replace_and_replace_text_name_every_bad_field_in_the_order_given() -> None:
    p = Params()
    with pytest.raises(ParamError) as ei:
        p.replace(a1=1000.0, f_u=300.0, nope=1, l_d=-1.0)
    assert [e.field for e in ei.value.errors] == ["nope", "a1", "l_d"]  # unknown ones first
    assert "a1: must be in [-100, 100]; got 1000.0" in str(ei.value)
    with pytest.raises(ParamError) as ei:
        p.replace_text({"merge_guard": "maybe", "l_d": "3", "a1": "1000", "bogus": "1"})
    assert [e.field for e in ei.value.errors] == ["merge_guard", "a1", "bogus"]
    assert "merge_guard: must be true or false; got 'maybe'" in str(ei.value)
    assert p.replace_text({"l_d": "3", "merge_guard": "on"}).l_d == 3.0


def test_every_field_has_a_label_and_a_tuning_range_inside_its_allowed_range() -> None:
    from tracker.controls import CONTROLS
    from tracker.params import PRESETS

    infos = {f.name: f for f in Params.fields_info()}
    assert set(CONTROLS) == set(infos)  # no field without a control, none stale
    for name, f in infos.items():
        assert f.label and f.label != name, name  # words, not the field's name
        if f.type not in ("float", "int"):
            assert f.tune_min is None, name
            continue
        assert f.min <= f.tune_min < f.tune_max <= f.max, name
        span = f.tune_max - f.tune_min
        assert f.step is not None and 0 < f.step <= (span / 2 if f.type == "int" else span / 10)
        assert not f.log or f.tune_min > 0, name
        for preset in PRESETS:  # every built-in set sits inside the slider's range
            assert f.tune_min <= getattr(Params.preset(preset), name) <= f.tune_max, (name, preset)
    # the weights are tunable: a3's slider spans 2, not its allowed 200
    a3 = infos["a3"]
    assert (a3.tune_min, a3.tune_max, a3.label) == (0.0, 2.0, "a3 density weight")
    assert (infos["a1"].tune_min, infos["a1"].tune_max) == (0.0, 32.0)  # otelo tune's too
    assert infos["l_ac"].log and infos["motion_threshold"].label == "motion threshold [grey levels]"
