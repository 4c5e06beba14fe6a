"""``otelo run --seeds``: one scenario over several seeds, each seed's figures those of its
own run, and their mean, minimum and maximum."""

from __future__ import annotations

import json

import pytest

from app.cli import main
from app.headless import run_scenario
from app.seeds import MAX_SEEDS, format_seeds, parse_seeds, run_seeds
from tracker import Params


def test_seeds_are_read_from_single_values_ranges_and_lists() -> None:
    assert parse_seeds("7") == [7]
    assert parse_seeds("1-4") == [1, 2, 3, 4]
    assert parse_seeds("3, 1-2,3") == [3, 1, 2]  # in the order given, each once
    assert parse_seeds("0") == [0]


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("a", "expected N, N-M or a comma list"),
        ("1-", "expected N, N-M"),
        ("5-1", "M >= N; got '5-1'"),
        ("-3", "expected N, N-M"),
        (f"1-{MAX_SEEDS + 1}", f"at most {MAX_SEEDS} seeds"),
    ],
)
def test_bad_seeds_are_refused_naming_the_option(text: str, says: str) -> None:
    with pytest.raises(ValueError, match="--seeds") as err:
        parse_seeds(text)
    assert says in str(err.value)


def test_each_seed_gives_its_own_runs_figures_and_the_summary_their_mean() -> None:
    settings = dict(fps=25.0, duration=3.0, params=Params.preset("identity"))
    summary = run_seeds("B", [2, 1], jobs=2, **settings)
    assert [r["seed"] for r in summary["runs"]] == [2, 1]
    for r in summary["runs"]:  # a seed's line is that seed's own run, in another process
        own = run_scenario("B", seed=r["seed"], progress=False, **settings)
        assert r["identity_switches"] == own["truth"]["identity_switches"]
        assert r["lock_on_dominant"] == own["truth"]["lock_on_dominant"]
        assert r["reorientations"] == own["reorientations"]
    a, b = summary["runs"]
    assert summary["mean"]["reorientations"] == (a["reorientations"] + b["reorientations"]) / 2
    assert summary["min"]["lock_on_dominant"] == min(a["lock_on_dominant"], b["lock_on_dominant"])
    assert summary["max"]["ids_per_object_per_min"] == max(
        a["ids_per_object_per_min"], b["ids_per_object_per_min"]
    )
    table = format_seeds(summary).splitlines()
    assert table[0].split()[:2] == ["seed", "ids/object/min"]
    assert [line.split()[0] for line in table[1:]] == ["2", "1", "mean", "min", "max"]


def test_the_command_prints_a_row_per_seed_and_writes_the_summary(tmp_path, capsys) -> None:
    out = tmp_path / "seeds.json"
    argv = ["run", "--scenario", "A", "--duration", "2", "--seeds", "1-2", "--jobs", "1"]
    assert main([*argv, "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "scenario A, 2 seeds, 2 s simulated at 25 fps" in printed
    summary = json.loads(out.read_text())
    assert summary["seeds"] == [1, 2] and len(summary["runs"]) == 2
    assert set(summary["mean"]) >= {"identity_switches", "lock_on_dominant"}


def test_the_command_refuses_what_does_not_go_with_seeds(tmp_path, capsys) -> None:
    base = ["run", "--scenario", "A", "--duration", "1"]
    assert main([*base, "--seeds", "3-1"]) == 2
    assert "--seeds: a range N-M must have M >= N; got '3-1'" in capsys.readouterr().err
    assert main([*base, "--seeds", "1-2", "--record", str(tmp_path / "r.mcap")]) == 2
    assert "--record records one run" in capsys.readouterr().err
    assert main([*base, "--seeds", "1-2", "--jobs", "0"]) == 2
    assert "--jobs must be >= 1; got 0" in capsys.readouterr().err
    assert main(["run", "--source", "virtual:nothing.avi", "--seeds", "1-2"]) == 2
    assert "--seeds is for a simulated scenario" in capsys.readouterr().err


def test_parameters_given_as_text_take_their_fields_types() -> None:
    p = Params.preset("identity").replace_text(
        {"a3": "0.5", "band_rows": "15", "held_pursuit": "off", "stale_disparity": "paper"}
    )
    assert (p.a3, p.band_rows, p.held_pursuit, p.stale_disparity) == (0.5, 15, False, "paper")
    assert p.reid_depth == 2.5  # the rest is the preset's
    for changes, says in (
        ({"a3": "1000"}, "a3: must be in [-100, 100]; got 1000.0"),
        # the allowed range named, as the API names it
        ({"band_rows": "2.5"}, "band_rows: must be an integer in [1, 241]; got 2.5"),
        ({"held_pursuit": "maybe"}, "held_pursuit: must be true or false; got 'maybe'"),
        ({"a3": "x"}, "a3: must be a number in [-100, 100]; got str 'x'"),
        ({"nothing": "1"}, "nothing: unknown parameter"),
    ):
        with pytest.raises(ValueError) as err:
            Params().replace_text(changes)
        assert str(err.value) == says


def test_set_changes_a_runs_parameters_and_a_seed_summary_records_them(tmp_path, capsys) -> None:
    one, many = tmp_path / "one.json", tmp_path / "many.json"
    base = ["run", "--scenario", "A", "--duration", "1", "--set", "a3=0.5"]
    assert main([*base, "--set", "held_pursuit=false", "--json", str(one)]) == 0
    assert "parameters preset 25fps with a3=0.5, held_pursuit=false" in capsys.readouterr().out
    params = json.loads(one.read_text())["params"]
    assert params["a3"] == 0.5 and params["held_pursuit"] is False
    assert main([*base, "--seeds", "1-2", "--jobs", "1", "--json", str(many)]) == 0
    assert json.loads(many.read_text())["params"]["a3"] == 0.5
    assert main([*base[:-1], "a3=1000"]) == 2
    assert "otelo run: --set a3: must be in [-100, 100]; got 1000.0" in capsys.readouterr().err
    assert main([*base[:-1], "a3"]) == 2
    assert "--set: expected NAME=VALUE; got 'a3'" in capsys.readouterr().err


def test_run_never_overwrites_a_recording(tmp_path, capsys) -> None:
    taken = tmp_path / "taken.mcap"
    taken.write_bytes(b"kept")
    assert main(["run", "--scenario", "A", "--duration", "0.2", "--record", str(taken)]) == 2
    err = capsys.readouterr().err
    assert f"otelo run: --record {taken}: a file is there; a recording is never overwritten" in err
    assert taken.read_bytes() == b"kept"
    # a folder is said to be one (a new-user trial: "a file is there")
    assert main(["run", "--scenario", "A", "--duration", "0.2", "--record", str(tmp_path)]) == 2
    assert f"otelo run: --record {tmp_path}: is a folder; give a file name" in (
        capsys.readouterr().err
    )
    blocked = tmp_path / "file"
    blocked.write_text("")
    assert (
        main(["run", "--scenario", "A", "--duration", "0.2", "--record", f"{blocked}/r.mcap"]) == 2
    )
    assert f"--record {blocked}/r.mcap: cannot make its folder (" in capsys.readouterr().err
