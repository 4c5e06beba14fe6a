"""The command line: otelo run and otelo bench write the reports the README documents."""

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from app.cli import main
from app.server import console_preset
from tracker import Params

RUN_KEYS = {
    "source",
    "fps",
    "frames",
    "duration_s",
    "pairs_per_s",
    "reorientations",
    "stage_ms",
    "targets",
    "truth",
}
TARGET_KEYS = {
    "id",
    "detected_frames",
    "registered_pairs",
    "correct_registration_pairs",
    "tracked_frames",
    "in_window_dominant",
    "in_window_nondominant",
    "lock_on_dominant",
    "lock_on_nondominant",
}
TRUTH_KEYS = {
    "false_target_frames",
    "tracked_frames",
    "lock_on_dominant",
    "lock_on_nondominant",
    "identity_switches",
    "clear_identity_switches",
    "ids_per_object",
    "ids_per_object_per_min",
    "false_ids",
    "spurious_reorientations",
    "attention",
}
STAGES = {"static_search", "segmentation", "velocity", "registration", "attention", "fixation"}


def test_run_writes_the_report(tmp_path, capsys) -> None:
    out = tmp_path / "a.json"
    assert main(["run", "--scenario", "A", "--duration", "8", "--json", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert RUN_KEYS <= set(rep)
    assert rep["frames"] == 200 and rep["fps"] == 25.0
    assert rep["duration_s"] == 199 / 25
    assert set(rep["stage_ms"]) == STAGES
    assert TRUTH_KEYS == set(rep["truth"])
    assert rep["truth"]["attention"] is None  # no top-down request in a headless run
    # what the figures were measured with (they move with OpenCV's version: app.environment)
    assert rep["versions"]["numpy"] == np.__version__
    assert rep["versions"]["cv2"] == cv2.__version__
    assert rep["targets"] and TARGET_KEYS == set(rep["targets"][0])
    best = rep["targets"][0]
    assert best["tracked_frames"] > 100
    assert best["lock_on_dominant"] == best["in_window_dominant"] / best["tracked_frames"]
    text = capsys.readouterr().out
    assert "Lock-on rate dom/non-dom, P (%)" in text and f"Target {best['id']}" in text


def test_run_refuses_bad_arguments(tmp_path) -> None:
    bad = tmp_path / "p.json"
    bad.write_text('{"a3": "high"}')
    proc = subprocess.run(
        [sys.executable, "-m", "app.cli", "run", "--params", str(bad), "--duration", "1"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert "a3: must be a number in [-100, 100]" in proc.stderr
    assert "Traceback" not in proc.stderr
    proc = subprocess.run(
        [sys.executable, "-m", "app.cli", "run", "--fps", "-3"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "expected a positive number" in proc.stderr
    proc = subprocess.run(  # a new-user trial: numpy's traceback for a negative seed
        [sys.executable, "-m", "app.cli", "run", "--seed", "-1"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "argument --seed: must be >= 0; got -1" in proc.stderr
    assert "Traceback" not in proc.stderr
    # --frames stops a --source run; a scenario had taken it and ignored it
    assert main(["run", "--scenario", "A", "--frames", "10"]) == 2


def test_an_output_that_cannot_be_written_is_refused_before_the_run(
    tmp_path, capsys, monkeypatch
) -> None:
    """A new-user trial ran a whole experiment to end in a traceback at ``--json``; now the
    path is checked first (its folder made, as ``--record`` does), and a bench of no frames
    is refused by argparse instead of dividing by zero."""
    a_file = tmp_path / "f.txt"
    a_file.write_text("x")
    import app.cli

    def no_run(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        raise AssertionError("the scenario ran")

    with monkeypatch.context() as m:
        m.setattr(app.cli, "run_scenario", no_run)
        assert main(["run", "--scenario", "A", "--json", str(a_file / "r.json")]) == 2
        err = capsys.readouterr().err
        assert f"otelo run: --json {a_file / 'r.json'}: cannot make its folder" in err
        assert main(["run", "--scenario", "A", "--json", str(tmp_path)]) == 2
        assert "is a folder" in capsys.readouterr().err
    deep = tmp_path / "new" / "folder" / "r.json"
    assert main(["run", "--scenario", "A", "--duration", "1", "--json", str(deep)]) == 0
    assert json.loads(deep.read_text())["frames"] == 25
    for bad in (["--frames", "0"], ["--frames-large", "-1"], ["--seconds", "0"]):
        proc = subprocess.run(
            [sys.executable, "-m", "app.cli", "bench", *bad], capture_output=True, text=True
        )
        assert proc.returncode == 2 and "Traceback" not in proc.stderr
        assert bad[0] in proc.stderr and (">= 1" in proc.stderr or "positive" in proc.stderr)


def test_bench_reports_both_sizes(tmp_path) -> None:
    out = tmp_path / "b.json"
    assert main(["bench", "--frames", "40", "--frames-large", "8", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    sizes = [(c["width"], c["height"]) for c in res["cases"]]
    assert sizes == [(160, 120), (640, 480)]
    for c in res["cases"]:
        assert c["pairs_per_s"] > 0 and c["bare_opencv_per_s"] > 0
        # time_ratio = tracker time / bare pass time over the same frames
        assert c["time_ratio"] == pytest.approx(c["bare_opencv_per_s"] / c["pairs_per_s"])
        assert set(c["stage_ms"]) == STAGES
        # every matcher is timed, the semi-global one's registration stage too
        assert c["census_pairs_per_s"] > 0 and c["semiglobal_pairs_per_s"] > 0
        assert c["semiglobal_registration_ms"] > 0
        steps = c["semiglobal_steps_ms"]
        assert list(steps) == ["census", "cost_volume", "aggregation", "checks", "vote_per_point"]
        assert all(v >= 0 for v in steps.values()) and steps["aggregation"] > 0


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _free_pair() -> int:
    """A free port whose next port is free too (the console's and its API's)."""
    import socket

    for _ in range(50):
        port = _free_port()
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port + 1))
            except OSError:
                continue
        return port
    raise AssertionError("no two free ports in a row")


def test_a_taken_api_port_stops_the_console_before_it_starts(capsys) -> None:
    """A second console had run on with uvicorn's bind error in its log, its page driving
    the first console's API (a new-user trial): now it ends at once, status 2, naming the
    port and the way out, and nothing is served."""
    import socket

    from app.server import serve

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert serve(scenario="A", port=0, api_port=port) == 2
    said = capsys.readouterr()
    assert f"127.0.0.1:{port}" in said.err and "--api-port" in said.err and "in use" in said.err
    assert "Ctrl-C" not in said.out and said.out == ""


def test_a_taken_console_port_moves_the_console_past_its_api() -> None:
    """Something else listens on the console's port: viser takes the next free one, which
    is not the API's (the API's socket listens before viser starts; bound but not yet
    listening, viser had taken it and the API had failed in its thread, a review)."""
    import socket

    import httpx

    from app.server import start_servers
    from app.session import Session

    port = _free_pair()
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", port))
        taken.listen()
        session = Session("sim:A")
        handle = start_servers(session, port=port)
        try:
            assert handle.api_port == port + 1 and handle.console_port not in (port, port + 1)
            state = httpx.get(f"http://127.0.0.1:{port + 1}/api/state", timeout=10.0)
            assert state.status_code == 200 and state.json()["source"] == "sim:A"
        finally:
            handle.stop()


def test_console_records_into_the_folder_given(tmp_path) -> None:
    """``otelo console --recordings DIR``: a recording lands in DIR, not in recordings/ of the
    working directory (a new-user trial found no way to keep them out of a checkout); on the
    simulator the console starts with the identity rules."""
    import signal
    import time

    import httpx

    port = _free_pair()
    api_port = port + 1  # --port alone moves the API to the next port
    folder = tmp_path / "rec"
    code = "from app.cli import main; raise SystemExit(main())"
    args = ["console", "--scenario", "A", "--port", str(port)]
    args += ["--recordings", str(folder), "--presets", str(tmp_path / "pre")]
    proc = subprocess.Popen(
        [sys.executable, "-c", code, *args],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        lines = []
        while not any("Ctrl-C" in line for line in lines):
            line = proc.stdout.readline()
            assert line, "".join(lines)
            lines.append(line)
        assert f"recordings {folder.resolve()}" in "".join(lines)
        assert "scenario A at 25 fps, parameters: preset identity" in "".join(lines)
        api = httpx.Client(base_url=f"http://127.0.0.1:{api_port}", timeout=10.0)
        identity = Params.preset("identity").to_dict()
        assert api.get("/api/params").json()["params"] == identity
        assert api.post("/api/recording/start").status_code == 200
        time.sleep(1.0)
        assert api.post("/api/recording/stop").status_code == 200
        assert [r["id"] for r in api.get("/api/recordings").json()["recordings"]]
        assert list(folder.glob("*.mcap")) and not (tmp_path / "recordings").exists()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)


def test_the_console_starts_with_identity_on_the_simulator_and_the_rates_preset_elsewhere():
    assert console_preset("sim:B", 25.0) == "identity"
    assert console_preset("sim:B", 0.8) == "paper"  # the paper's rate: the paper's set
    assert console_preset("video:a.avi,b.avi", 25.0) == "25fps"
    assert console_preset("cameras:0,1", 4.0) == "paper"
    assert console_preset("sim:B", 25.0, "25fps") == "25fps"  # --preset chooses
