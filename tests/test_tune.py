"""``otelo tune`` (issue 14): the search space, the objective, closed- and open-loop trials
against the recorded runs, the same trials serially and on a Dask LocalCluster of two
workers, a study killed by SIGKILL and resumed, a grid with its figures and preset, and the
API's refusals."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from app.cli import main
from app.headless import run_scenario
from app.tune.executor import DaskExecutor, ProcessExecutor, SerialExecutor
from app.tune.objective import objective_value
from app.tune.recordings import describe
from app.tune.space import SearchSpace, SpaceError
from app.tune.study import StudyConfig, finished, open_study, run_study
from app.tune.trial import evaluate

SPACE = "a1,min_occurrences=3:30"
"""Two fields whose values change a 2 s run's scores (a1 alone hardly does)."""


@pytest.fixture(scope="module")
def recs(tmp_path_factory):
    """Two 2 s recordings of scenario B (seeds 1, 2) made by ``otelo run --record``, with
    the reports of the runs that made them."""
    folder = tmp_path_factory.mktemp("tune")
    out = {}
    for seed in (1, 2):
        path = folder / f"b{seed}.mcap"
        report = run_scenario("B", fps=25.0, duration=2.0, seed=seed, record=path, progress=False)
        out[seed] = (path, report)
    return out


def test_space_ranges_and_refusals() -> None:
    space = SearchSpace.parse("a1,a5,min_occurrences=3:30,a2=0.1:0.5")
    assert [(d.name, d.low, d.high, d.kind) for d in space.dims] == [
        ("a1", 0.0, 32.0, "float"),
        ("a5", -8.0, 2.0, "float"),
        ("min_occurrences", 3.0, 30.0, "int"),
        ("a2", 0.1, 0.5, "float"),
    ]
    assert SearchSpace.parse("a1").grid(5) == {"a1": [0.0, 8.0, 16.0, 24.0, 32.0]}
    assert SearchSpace.parse("min_occurrences=3:5").grid(5) == {"min_occurrences": [3, 4, 5]}
    for text, field, words in [
        ("bogus", "bogus", "unknown parameter"),
        ("a1=0:200", "a1", "[-100, 100]"),
        ("a1=5:1", "a1", "LO < HI"),
        ("a1=x", "a1", "LO:HI"),
        ("stabilisation", "stabilisation", "cannot be tuned"),
        ("a1,a1", "space", "twice"),
    ]:
        with pytest.raises(SpaceError) as err:
            SearchSpace.parse(text)
        assert err.value.field == field and words in str(err.value), text
    with pytest.raises(SpaceError, match="one or two fields"):
        SearchSpace.parse("a1,a2,a3").grid(3)


def test_composite_is_the_documented_sum() -> None:
    sim = {
        "lock_on": 0.9,
        "tracked_share": 0.8,
        "spurious_per_min": 3.0,
        "reorientations_per_min": 10.0,
        "agreement": None,
    }
    assert objective_value(sim) == pytest.approx(0.9 + 0.25 * 0.8 - 0.02 * 3.0)
    real = {**sim, "spurious_per_min": None, "agreement": 0.5}
    assert objective_value(real) == pytest.approx(0.9 + 0.2 - 0.01 * 10.0 + 0.5 * 0.5)
    assert objective_value(real, "spurious") == -10.0
    assert objective_value(sim, "lock_on") == 0.9


def test_closed_loop_trial_is_the_recorded_run_again(recs) -> None:
    """Under the recording's own weights a closed-loop trial is the run that made it: the
    same true lock-on and spurious reorientations; other weights give another run."""
    path, report = recs[1]
    rec = describe(path)
    assert rec.mode == "sim" and rec.rerun["seed"] == 1 and rec.n_frames == 50
    same = evaluate(rec.to_dict(), {"a1": rec.params["a1"]}, "composite")
    truth = report["truth"]
    assert same["lock_on_dominant"] == truth["lock_on_dominant"]
    assert same["lock_on_nondominant"] == truth["lock_on_nondominant"]
    assert same["tracked_share"] == truth["tracked_frames"] / report["processed_frames"]
    assert same["spurious_per_min"] == pytest.approx(truth["spurious_reorientations"] * 60.0 / 2.0)
    assert same["reorientations_per_min"] == pytest.approx(report["reorientations"] * 30.0)
    later = evaluate(rec.to_dict(), {"min_occurrences": 30}, "composite")
    assert later["tracked_share"] < same["tracked_share"]  # 30 occurrences: 1.2 s to start


def test_open_loop_trial_scores_the_recorded_truth_and_the_papers_lock_on(recs) -> None:
    """Open loop on the recorded images under the recorded weights re-makes the recorded
    results. The recording kept the simulator's truth, so the trial's lock-on, spurious
    reorientations and identity switches are the live run's truth figures; the paper's P
    (eq. 15) over every tracked target is the recorded run's, and the lock-on where no
    truth is given."""
    from app.tune.objective import OpenScore
    from app.tune.recordings import iter_open
    from app.tune.trial import candidate

    path, report = recs[1]
    rec = dataclasses.replace(describe(path), mode="open")
    got = evaluate(rec.to_dict(), {"a1": rec.params["a1"]}, "composite")
    truth = report["truth"]
    n_t = sum(t["tracked_frames"] for t in report["targets"])
    n_c = sum(t["in_window_dominant"] for t in report["targets"])
    n_c2 = sum(t["in_window_nondominant"] for t in report["targets"])
    assert n_t > 0 and truth["tracked_frames"] > 0
    assert got["lock_on_dominant"] == truth["lock_on_dominant"]
    assert got["lock_on_nondominant"] == truth["lock_on_nondominant"]
    assert got["tracked_share"] == truth["tracked_frames"] / report["processed_frames"]
    assert got["spurious_per_min"] == pytest.approx(truth["spurious_reorientations"] * 30.0)
    assert got["identity_switches_per_min"] == pytest.approx(truth["identity_switches"] * 30.0)
    assert got["paper_lock_on"] == pytest.approx((n_c + n_c2) / (2 * n_t))
    assert got["agreement"] is None
    assert got["reorientations_per_min"] == pytest.approx(report["reorientations"] * 30.0)
    expected = 1.0 * got["lock_on"] + 0.25 * got["tracked_share"] - 0.02 * got["spurious_per_min"]
    assert got["score"] == pytest.approx(expected)
    params = candidate(rec, {})
    blind = OpenScore(rec.fps, params.test_window, attend_frames=[])
    for f in iter_open(rec, params):
        assert f.truth is not None
        blind.update(f.result, f.recorded)  # the same frames, no truth given
    parts = blind.parts()
    assert parts["lock_on_dominant"] == pytest.approx(n_c / n_t)
    assert parts["lock_on"] == parts["paper_lock_on"] == pytest.approx(got["paper_lock_on"])
    assert parts["spurious_per_min"] is None and parts["identity_switches_per_min"] is None


def test_agreement_with_the_operators_choice(recs) -> None:
    """Agreement: over 2 s after an attend action, the share of the live run's tracked frames
    in which the candidate tracks a target within half a test window of the live one. The
    recorded set re-made open loop agrees everywhere; 30 occurrences start tracking late."""
    from app.tune.objective import OpenScore
    from app.tune.recordings import iter_open
    from app.tune.trial import candidate

    rec = dataclasses.replace(describe(recs[1][0]), mode="open")

    def agreement(values: dict) -> float:
        params = candidate(rec, values)
        score = OpenScore(rec.fps, params.test_window, attend_frames=[0])
        for f in iter_open(rec, params):
            score.update(f.result, f.recorded)
        return score.parts()["agreement"]

    assert agreement({}) == 1.0
    late = agreement({"min_occurrences": 30})
    assert 0.0 <= late < 0.7, late


def _scores(trials):
    return [(t.number, t.values, t.score) for t in trials]


@pytest.mark.parametrize("kind", ["processes", "dask"])
def test_same_trials_serially_and_on_two_workers(recs, tmp_path, kind) -> None:
    """Two local worker processes, and a Dask LocalCluster of two, run the study; with the
    same seed its trials (values and scores) are those of the serial run."""
    cfg = StudyConfig(
        recordings=[str(recs[1][0]), str(recs[2][0])],
        space=SearchSpace.parse(SPACE),
        trials=3,
        seed=5,
        batch=2,
    )
    serial = run_study(cfg, tmp_path / "serial.journal", SerialExecutor())
    assert [t.number for t in serial] == [0, 1, 2]
    assert serial[0].values == {"a1": 8.0, "min_occurrences": 3}  # the paper's set first
    assert len({t.score for t in serial}) == 3, "the trials must differ to compare them"
    ex = ProcessExecutor(2) if kind == "processes" else DaskExecutor(workers=2)
    try:
        assert ex.workers == 2
        if kind == "processes":
            ex.warm_up(_where)
        parallel = run_study(cfg, tmp_path / f"{kind}.journal", ex)
        if kind == "processes":  # both processes were started and warmed up before a trial
            pids = ex.map(_pid_after_warm_up, [(), (), (), ()])
            assert 0 not in pids and len(set(pids)) == 2, pids
    finally:
        ex.close()
    assert _scores(parallel) == _scores(serial)
    assert [r["recording"] for r in parallel[1].recordings] == ["b1", "b2"]


def test_process_executor_cancel_kills_running_trials_and_a_failed_start_does_not_hang() -> None:
    import threading
    from concurrent.futures.process import BrokenProcessPool

    ex = ProcessExecutor(2)
    got: list = []

    def run() -> None:
        try:
            ex.map(time.sleep, [(30.0,), (30.0,), (30.0,)])
        except BaseException as exc:  # noqa: BLE001 - what map raised is the result
            got.append(exc)

    worker = threading.Thread(target=run)
    worker.start()
    time.sleep(3.0)  # both processes started and sleeping
    t0 = time.monotonic()
    ex.cancel()
    worker.join(20.0)
    assert not worker.is_alive() and time.monotonic() - t0 < 15.0
    assert got and isinstance(got[0], BrokenProcessPool), got
    ex.close()  # nothing left: returns at once
    # a warm-up that fails in the workers: warm_up raises, and close() does not wait forever
    bad = ProcessExecutor(2)
    t0 = time.monotonic()
    with pytest.raises(BrokenProcessPool):
        bad.warm_up(_fail)
    bad.close()
    assert time.monotonic() - t0 < 30.0


def _fail() -> None:
    raise RuntimeError("warm-up failed")


_WARMED: list[int] = []


def _where() -> None:
    """A warm-up that leaves a mark in the process that ran it."""
    _WARMED.append(os.getpid())


def _pid_after_warm_up() -> int:
    """This process's id, if it was warmed up (else 0)."""
    time.sleep(0.3)  # long enough that both processes take a task
    return os.getpid() if _WARMED == [os.getpid()] else 0


def test_killed_study_resumes_without_losing_a_trial(recs, tmp_path) -> None:
    study = tmp_path / "study.journal"
    cmd = [
        sys.executable, "-m", "app.cli", "tune", str(recs[1][0]), "--space", SPACE,
        "--trials", "10", "--workers", "1", "--study", str(study), "--seed", "2",
    ]  # fmt: skip
    cfg = StudyConfig(recordings=[str(recs[1][0])], space=SearchSpace.parse(SPACE), seed=2)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        end = time.monotonic() + 120
        done: list = []
        while time.monotonic() < end and not done:
            time.sleep(0.1)
            if study.is_file() and proc.poll() is None:
                done = finished(open_study(cfg, study))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    before = _scores(finished(open_study(cfg, study)))
    assert 1 <= len(before) < 10, before
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    after = _scores(finished(open_study(cfg, study)))
    assert [n for n, _v, _s in after] == list(range(10))
    assert after[: len(before)] == before, "a finished trial changed or was lost"
    assert f"{10 - len(before)} trials run" in again.stdout


def test_grid_with_plots_and_preset(recs, tmp_path, capsys) -> None:
    plots = tmp_path / "plots"
    code = main(
        [
            "tune",
            str(recs[1][0]),
            "--grid",
            "min_occurrences=3:30",
            "--grid-points",
            "3",
            "--workers",
            "1",
            "--study",
            str(tmp_path / "g.journal"),
            "--plots",
            str(plots),
            "--preset-name",
            "grid best",
            "--presets",
            str(tmp_path / "presets"),
            "--json",
            str(tmp_path / "r.json"),
            "--holdout",
            str(recs[2][0]),
        ]  # fmt: skip
    )
    assert code == 0
    result = json.loads((tmp_path / "r.json").read_text())
    values = sorted(t["values"]["min_occurrences"] for t in result["trials"])
    assert values == [3, 16, 30]
    best = result["best"]
    assert best["score"] == max(t["score"] for t in result["trials"])
    preset = json.loads((tmp_path / "presets" / "grid best.json").read_text())
    assert preset["min_occurrences"] == best["values"]["min_occurrences"]
    assert preset["a1"] == 8.0  # the recording's own set otherwise
    assert set(result["best_scores"]) == {"train", "holdout"}
    assert result["modes"] == {"b1": "sim", "b2": "sim"}
    for name in ("history.png", "score_vs_min_occurrences.png"):
        assert (plots / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out = capsys.readouterr().out
    assert "train b1: 50 frames at 25 fps, closed loop (the simulator again for 2 s" in out
    assert "holdout score (composite): paper" in out


def test_cli_refuses_bad_input(recs, capsys, tmp_path) -> None:
    rec = str(recs[1][0])
    assert main(["tune", rec, "--space", "a1=0:500", "--study", str(tmp_path / "x")]) == 2
    assert "a1: range must lie in [-100, 100]" in capsys.readouterr().err
    assert main(["tune", rec, "--trials", "0", "--study", str(tmp_path / "x")]) == 2
    assert "trials: must be in [1, 10000]" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    # outputs that cannot be written are refused before any trial runs (they crashed after)
    presets = tmp_path / "presets"
    study = ["--trials", "1", "--workers", "1", "--study", str(tmp_path / "x")]
    for extra, said in [
        (["--preset-name", "paper"], "--preset-name: 'paper' is a built-in preset; choose"),
        (["--preset-name", "bad/name"], "--preset-name: must be 1-64 letters, digits"),
        (["--plots", "/proc/nope"], "--plots /proc/nope: cannot make the folder ("),
        (["--plots", rec], f"--plots {rec}: is a file; give a folder"),  # as otelo report's
        (["--json", "/proc/nope/r.json"], "--json /proc/nope/r.json: cannot make its folder"),
    ]:
        assert main(["tune", rec, *study, "--presets", str(presets), *extra]) == 2, extra
        assert said in capsys.readouterr().err, extra
    assert not (tmp_path / "x").exists() and not presets.exists()
    # agreement needs the operator's attend actions: these runs of `otelo run` have none
    assert main(["tune", rec, *study, "--objective", "agreement"]) == 2
    assert "objective: agreement scores the operator's attend actions, and no train" in (
        capsys.readouterr().err
    )
    assert not (tmp_path / "x").exists()
    # a new-user trial's tracebacks: each is now one line naming the option
    notes = tmp_path / "notes.json"
    notes.write_text('{"a": 1}')  # no final newline: Optuna had appended its study
    for extra, said in [
        (["--scheduler", "bogus"], "--scheduler: expected local or a Dask address tcp://HOST:P"),
        (["--scheduler", "tcp://host:99999"], "--scheduler: expected local or a Dask address"),
        (["--batch", "0"], "batch: must be in [1, 256]; got 0"),  # had run with batch 1
        (["--study", str(notes)], f"--study: {notes}: not an Optuna study file, journal or"),
    ]:
        argv = ["tune", rec, "--trials", "1", "--workers", "1", "--study", str(tmp_path / "x")]
        assert main([*argv, *extra]) == 2, extra
        err = capsys.readouterr().err
        assert said in err and err.count("\n") == 1, (extra, err)
    assert notes.read_text() == '{"a": 1}' and not (tmp_path / "x").exists()
    # a user's own SQLite database is no study: Optuna had added its tables to it
    import sqlite3

    mine = tmp_path / "mine.db"
    with sqlite3.connect(mine) as db:
        db.execute("CREATE TABLE notes (x TEXT)")
    before = mine.read_bytes()
    assert main(["tune", rec, "--trials", "1", "--workers", "1", "--study", str(mine)]) == 2
    assert "an SQLite file that holds no Optuna study" in capsys.readouterr().err
    assert mine.read_bytes() == before
    # --workers-bench takes the same checks (a review: it had kept batch 0 and bogus)
    for extra, said in [
        (["--batch", "0"], "batch: must be in [1, 256]; got 0"),
        (["--scheduler", "bogus"], "--scheduler: expected local or a Dask address"),
    ]:
        assert main(["tune", rec, "--trials", "1", "--workers-bench", "1", *extra]) == 2, extra
        assert said in capsys.readouterr().err, extra
    with pytest.raises(SystemExit) as stop:
        main(["tune", rec, "--seed", "-1"])
    assert stop.value.code == 2 and "argument --seed: must be >= 0; got -1" in (
        capsys.readouterr().err
    )


def test_a_tie_with_the_papers_set_saves_no_preset(recs, tmp_path, capsys) -> None:
    """A grid whose best only ties the paper's score is no gain: the preset asked for is not
    saved, and the result says so (a grid of a5 on a 2 s run: every cell scores alike)."""
    presets = tmp_path / "presets"
    argv = [
        "tune", str(recs[1][0]), "--grid", "a5=-8:-4", "--grid-points", "2", "--workers", "1",
        "--study", str(tmp_path / "t.journal"), "--preset-name", "tie", "--presets",
        str(presets), "--json", str(tmp_path / "r.json"),
    ]  # fmt: skip
    assert main(argv) == 0
    result = json.loads((tmp_path / "r.json").read_text())
    paper = result["paper_scores"]["train"]["score"]
    assert [t["score"] for t in result["trials"]] == [paper, paper], result["trials"]
    assert result["improves"] is False and not (presets / "tie.json").exists()
    assert result["best"]["values"] != result["paper"]  # the paper's a5 (-1) is off the grid
    out = capsys.readouterr().out
    assert "preset 'tie' not saved: no trial scored above the paper's set" in out


def test_a_damaged_recording_is_said_and_its_scenario_rerun_whole(recs, tmp_path, capsys) -> None:
    whole = recs[1][0].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole[: len(whole) // 2])  # a recording process killed half way
    rec = describe(cut)
    assert rec.mode == "sim" and 0 < rec.n_frames < 50 and rec.recovered
    study = ["--trials", "1", "--workers", "1", "--study", str(tmp_path / "s.journal")]
    assert main(["tune", str(cut), *study, "--json", str(tmp_path / "r.json")]) == 0
    said = capsys.readouterr()
    assert f"warning: {rec.recovered}" in said.err
    assert f"train cut: {rec.n_frames} frames at 25 fps, closed loop (the simulator again " in (
        said.out
    )
    # the closed loop re-simulates the scenario's whole 2 s, not only the frames kept
    assert rec.rerun["duration"] == 2.0


def test_without_study_the_journal_goes_to_the_recordings_studies(
    recs, tmp_path, capsys, monkeypatch
) -> None:
    """No ``--study``: a new tune-<time>.journal in ``--studies`` (recordings/studies by
    default, the console's), none in the working folder; the run says where, so that
    ``--study`` can resume it. A refused run makes no folder; one that cannot be made is said
    in one line."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    args = ["tune", str(recs[1][0]), "--trials", "1", "--workers", "1"]
    assert main([*args, "--space", "a1=0:500"]) == 2  # refused: no folder is made
    assert list(work.iterdir()) == []
    capsys.readouterr()
    assert main(args) == 0
    journals = list((work / "recordings" / "studies").glob("tune-*.journal"))
    assert len(journals) == 1 and journals[0].stat().st_size > 0
    assert f"study {journals[0].relative_to(work)}: 1 trials" in capsys.readouterr().out
    assert [p.name for p in work.iterdir()] == ["recordings"]
    assert main([*args, "--studies", "/proc/nope"]) == 2
    assert "otelo tune: --studies: /proc/nope: cannot make the folder (" in capsys.readouterr().err


def test_api_refuses_bad_studies(recs, tmp_path) -> None:
    from fastapi.testclient import TestClient

    from app.api import create_api
    from app.session import Session

    folder = tmp_path / "recordings"
    folder.mkdir()
    (folder / "b1.mcap").write_bytes(recs[1][0].read_bytes())
    session = Session(
        "sim:B", realtime=False, recordings_dir=folder, presets_dir=tmp_path, engine_process=False
    )
    client = TestClient(create_api(session))
    for body, field, words in [
        ({"recordings": ["b1"], "trials": 0}, "trials", "must be in [1, 500]; got 0"),
        ({"recordings": []}, "recordings", "at least 1"),
        ({"recordings": ["-x"]}, "recordings.0", "pattern"),
        ({"recordings": ["b1"], "space": ["zz"]}, "zz", "unknown parameter"),
        ({"recordings": ["b1"], "objective": "fun"}, "objective", "composite"),
        ({"recordings": ["b1"], "workers": 65}, "workers", "must be in [1, 64]; got 65"),
    ]:
        r = client.post("/api/tune", json=body)
        assert r.status_code == 422, (body, r.text)
        detail = r.json()["detail"][0]
        assert detail["field"] == field and words in detail["message"], (body, detail)
    r = client.post("/api/tune", json={"recordings": ["nope"]})
    assert r.status_code == 404 and r.json()["detail"][0]["field"] == "recordings"
    # the Tuning tab calls the service itself: the same bound, the field named
    from app.session import SessionError
    from app.tune.service import tuner_of

    with pytest.raises(SessionError) as err:
        tuner_of(session).start(["b1"], ["a1"], workers=0)
    assert err.value.field == "workers" and "between 1 and 64; got 0" in str(err.value)
    assert client.get("/api/tune/7").status_code == 404
    assert client.get("/api/tune").json() == {"studies": []}


def test_a_new_console_study_never_overwrites_an_earlier_sessions_file(tmp_path) -> None:
    """Study ids restart with each console session; their files must not (a restart used to
    delete ``study-1.journal`` and its finished trials)."""
    from app.tune.service import _new_study_file

    (tmp_path / "study-1.journal").write_text("earlier session")
    (tmp_path / "study-1-2.journal").write_text("and the one after")
    assert _new_study_file(tmp_path, 1) == tmp_path / "study-1-3.journal"
    assert _new_study_file(tmp_path, 2) == tmp_path / "study-2.journal"
    assert (tmp_path / "study-1.journal").read_text() == "earlier session"


def test_the_history_is_ticked_at_whole_trials() -> None:
    """Three trials (0, 1, 2): every tick of the trial axis inside the plotted range is a
    whole number (matplotlib's default put them at 0.25-steps)."""
    from types import SimpleNamespace

    from app.tune.plots import _pyplot, field_figure, history_figure

    done = [SimpleNamespace(number=n, score=s) for n, s in [(0, 0.5), (1, 0.7), (2, 0.6)]]
    fig = history_figure(done, "composite")
    ax = fig.axes[0]
    lo, hi = ax.get_xlim()
    ticks = [t for t in ax.get_xticks() if lo <= t <= hi]
    assert ticks and all(float(t).is_integer() for t in ticks), ticks
    _pyplot().close(fig)
    # the score-against-a-field figure's colour bar of trial numbers alike (0.5, 1.5, 2.5)
    for t, v in zip(done, (0.0, 8.0, 16.0), strict=True):
        t.values = {"a1": v}
    fig = field_figure(done, "a1", "composite", 8.0)
    bar = fig.axes[1]
    lo, hi = bar.get_ylim()
    ticks = [t for t in bar.get_yticks() if lo <= t <= hi]
    assert ticks and all(float(t).is_integer() for t in ticks), ticks
    _pyplot().close(fig)


def test_a_study_is_not_resumed_on_a_recording_made_again(
    recs, tmp_path, capsys, monkeypatch
) -> None:
    """A new-user trial recorded b.mcap again at the same path and resumed its study without a
    word: its trials had scored another file. The study keeps each recording's fingerprint
    (size and a hash of its ends) and refuses to resume on a changed one."""
    import shutil

    from app.tune import study as study_module

    rec = tmp_path / "b.mcap"
    shutil.copy(recs[1][0], rec)
    argv = ["tune", str(rec), "--space", "a1", "--trials", "1", "--workers", "1",
            "--study", str(tmp_path / "s.journal")]  # fmt: skip
    assert main(argv) == 0
    taken = []
    real = study_module.fingerprint
    monkeypatch.setattr(study_module, "fingerprint", lambda p: taken.append(p) or real(p))
    assert main([*argv[:5], "2", *argv[6:]]) == 0  # the same file: resumed, one more trial
    assert "1 trials run in" in capsys.readouterr().out
    assert taken == [str(rec)]  # read once, though checked before the header and on opening
    shutil.copy(recs[2][0], rec)  # recorded again (another seed) at the same path
    assert main([*argv[:5], "3", *argv[6:]]) == 2
    err = capsys.readouterr().err
    assert "recordings: b.mcap is not the file the study in" in err and err.count("\n") == 1
