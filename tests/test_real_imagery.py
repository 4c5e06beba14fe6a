"""Real imagery: sweeps over still photographs, pedestrians of ``vtest.avi``, scenario E.

The photographs come from scikit-image's wheel (a test extra) and Debian's ``opencv-doc``
(``.ci/run`` installs it); only frames 0-399 of ``vtest.avi`` are ever read (later frames are
kept for an independent check). A test whose data is missing says which package brings it.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.cli import main
from app.evaluate import ForegroundTruth, SweepScore, SweepSource, TruthScore
from app.headless import RunOptions, run_source
from app.loop import ThreadRunner as Runner
from app.sources.virtual import VirtualHeadSource
from tracker import FrameResult, HeadCommand, HeadState, Params
from tracker.params import PAPER
from tracker.sim import Simulator
from tracker.sim.textures import load_photo
from tracker.types import Target

OPENCV_DATA = Path("/usr/share/doc/opencv-doc/examples/data")
VTEST = OPENCV_DATA / "vtest.avi"
VTEST_FRAMES = 400  # frames 400 and later are kept back: never read them here


def _skimage_photo(name: str) -> Path:
    skimage = pytest.importorskip("skimage", reason="scikit-image (test extra) ships the photos")
    path = Path(skimage.__file__).parent / "data" / name
    if not path.is_file():
        pytest.skip(f"{path} missing from the scikit-image wheel")
    return path


def _opencv(name: str) -> Path:
    path = OPENCV_DATA / name
    if not path.is_file():
        pytest.skip(f"{path} missing: apt-get install opencv-doc (.ci/run does)")
    return path


@pytest.fixture(scope="module")
def photos() -> dict[str, Path]:
    return {
        "building": _opencv("building.jpg"),
        "astronaut": _skimage_photo("astronaut.png"),
        "coffee": _skimage_photo("coffee.png"),
        "camera": _skimage_photo("camera.png"),
    }


def _sweep_share(world: Path, speed: float, params: Params, seconds: float, **faults) -> float:
    src = SweepSource(VirtualHeadSource(world, scale=2, duration=seconds, **faults), speed)
    score = SweepScore()
    runner = Runner(src, params=params)
    runner.add_listener(lambda snap: score.update(snap.frame, snap.result))
    runner.run()
    assert score.processed >= seconds * 25 - 3
    return score.report()["false_target_frames"]


# --- sweeps over still photographs ---------------------------------------------------------
@pytest.mark.parametrize("speed", [2.0, 5.0, 10.0, 20.0])
def test_a_sweep_over_still_photographs_finds_no_motion(
    photos: dict[str, Path], speed: float
) -> None:
    params = Params.preset("25fps")
    shares = {name: _sweep_share(p, speed, params, 3.0) for name, p in photos.items()}
    assert max(shares.values()) <= 0.02, shares


def test_a_sweep_with_encoder_delay_noise_and_an_optical_offset_stays_below_5_percent(
    photos: dict[str, Path],
) -> None:
    params = Params.preset("25fps")
    faults = dict(encoder_delay=0.02, encoder_noise=2.0, optical_offset=0.03)
    shares = [_sweep_share(p, s, params, 3.0, **faults) for p in photos.values() for s in (5, 20)]
    assert max(shares) <= 0.05, shares


def test_the_papers_motion_detection_fires_on_the_same_sweeps(photos: dict[str, Path]) -> None:
    # the test above can fail: with eq. 1 as printed most frames have a false target
    paper = Params.preset("paper").replace(min_occurrences=12)
    shares = [_sweep_share(p, 10.0, paper, 3.0) for p in photos.values()]
    assert min(shares) >= 0.3, shares


# --- the virtual head's geometry --------------------------------------------------------------
def test_image_to_world_inverts_world_to_image_and_the_optical_offset_adds_parallax() -> None:
    world = np.tile(np.arange(400, dtype=np.uint8)[None, :] % 251, (300, 1))
    src = VirtualHeadSource(world, scale=1.0, optical_offset=0.03, distance=2.0)
    angles = (0.05, -0.1, -0.1)
    x, y = src.world_to_image(250.0, 120.0, angles)
    assert src.image_to_world(x, y, angles) == pytest.approx((250.0, 120.0), abs=1e-9)
    # with the offset the camera centre C = 0.03 * optical axis moves as it turns; a world
    # point at 2 m seen at the image centre with no offset shifts by about f C_x / Z pixels
    no_offset = VirtualHeadSource(world, scale=1.0)
    cx, cy = no_offset.world_to_image(200.0, 150.0, (0.0, -0.1, -0.1))
    ox, _ = src.world_to_image(200.0, 150.0, (0.0, -0.1, -0.1))
    c_x = 0.03 * np.sin(-0.1)  # the optical axis' x component, times the offset
    assert ox - cx == pytest.approx(-src.f_u * c_x / 2.0 / np.cos(0.1), rel=0.05)


def test_views_are_area_sampled_from_the_full_resolution_footage() -> None:
    # a 1-px checkerboard at footage resolution, scale 2: each view pixel averages a 2 x 2
    # block (one black, one white pixel per row): 127.5 everywhere, not aliased stripes
    board = ((np.indices((480, 640)).sum(axis=0) % 2) * 255).astype(np.uint8)
    src = VirtualHeadSource(board, scale=2.0)
    assert src.supersample == 2
    view = src.grab().dominant
    assert abs(float(view[20:100, 20:140].mean()) - 127.5) < 1.0
    assert float(view[20:100, 20:140].std()) < 2.0


# --- the foreground truth and its score, on hand-made data ---------------------------------
def test_foreground_truth_boxes_a_moving_square_and_nothing_else() -> None:
    # a 12 x 20 square crosses a flat, slightly noisy ground at 4 px/frame: each pixel is
    # covered 3 frames of 40, which MOG2 keeps as foreground
    rng = np.random.default_rng(4)
    frames = []
    for k in range(40):
        f = np.clip(100 + rng.normal(0, 2, (120, 160)), 0, 255).astype(np.uint8)
        f[40:60, 4 * k : 12 + 4 * k] = 220
        frames.append(f)
    truth = ForegroundTruth.from_frames(frames, min_area=40, margin=2.0)
    for k in (5, 15, 30):
        assert len(truth.boxes[k]) == 1
        x0, y0, x1, y1 = truth.boxes[k][0]
        assert (x0, y0, x1, y1) == pytest.approx((4 * k - 2, 38, 13 + 4 * k, 61), abs=1.5)
        assert truth.on_object(k, (6 + 4 * k, 50))
        assert not truth.on_object(k, (6 + 4 * k, 100))


class _FixedSource:
    fps = 10.0

    def image_to_world(self, x: float, y: float, angles) -> tuple[float, float]:
        return (x + 100.0, y)  # the view's left edge is world column 100


def _result(targets: list[tuple[int, float, float]], tracked: int | None) -> FrameResult:
    tgs = tuple(
        Target(
            id=i,
            centroid=(x, y),
            npix=10,
            density=1.0,
            bbox=(0, 0, 1, 1),
            velocity=(0.0, 0.0),
            disparity=None,
            disparity_v=None,
            occurrences=3,
            timer=1.0,
            terms={},
            raw={},
            interest=0.0,
            new=False,
        )  # fmt: skip
        for i, x, y in targets
    )
    return FrameResult(
        frame=0, t=0.0, processed=True, motion="smooth_pursuit", targets=tgs,
        selected_id=tracked, tracked_id=tracked, command=HeadCommand("hold"),
        reorientation=False, held=False, head=HeadState(), filtered_centroid=None,
        fixation_error=None, image_size=(160, 120), stage_ms={},
    )  # fmt: skip


class _Frame:
    world_index = 0
    angles = (0.0, 0.0, 0.0)


def test_truth_score_counts_by_hand() -> None:
    # one object, world box 150..190 x 40..80 (mask everywhere inside); the view's centre
    # (79.5, 59.5) is world (179.5, 59.5): on the object
    near = np.zeros((120, 400), bool)
    near[40:81, 150:191] = True
    truth = ForegroundTruth([[(150.0, 40.0, 190.0, 80.0)]], [1], [near])
    score = TruthScore(truth, _FixedSource())
    score.update(_Frame(), _result([(1, 60.0, 50.0), (2, 10.0, 10.0)], tracked=1))  # on; a false
    score.update(_Frame(), _result([(1, 5.0, 50.0)], tracked=1))  # centroid at world 105: off
    score.update(_Frame(), _result([], tracked=None))
    rep = score.report()
    assert rep["tracked_frames"] == 2
    assert rep["centroid_on_object"] == pytest.approx(1 / 2)
    assert rep["fixation_on_object"] == pytest.approx(2 / 2)
    assert rep["false_target_frames"] == pytest.approx(2 / 3)
    assert rep["tracked_share_in_view"] == pytest.approx(2 / 3)


# --- vtest.avi: pedestrians, static camera (frames 0-399 only) ---------------------------------
@pytest.fixture(scope="module")
def vtest_reports() -> dict[str, dict]:
    if not VTEST.is_file():
        pytest.skip(f"{VTEST} missing: apt-get install opencv-doc (.ci/run does)")
    spec = f"virtual:{VTEST}?scale=2"
    robust = Params.preset("25fps")
    # the same rate preset with eq. 1, the encoders' stabilisation and the paper's targets
    paper = robust.replace(**PAPER)
    opts = RunOptions(frames=VTEST_FRAMES)
    return {
        "robust": run_source(spec, robust, opts, progress=False),
        "paper": run_source(spec, paper, opts, progress=False),
        "unmirrored": run_source(spec, robust.replace(mirror_reach=False), opts, progress=False),
    }


def test_vtest_truth_finds_people_in_most_frames(vtest_reports: dict[str, dict]) -> None:
    truth = vtest_reports["robust"]["truth"]
    assert truth["kind"] == "foreground"
    assert truth["frames"] == VTEST_FRAMES
    # the head also looks at the lawn, where nobody walks; still most views show people
    assert truth["frames_with_objects_in_view"] >= 0.5 * truth["processed_frames"]
    # the truth counts the tracked frames as the table's N_t does (a new-user trial: 296
    # against the targets' 294, frames with a target selected in static search)
    for run in vtest_reports.values():
        n_t = sum(t["tracked_frames"] for t in run["targets"])
        assert run["truth"]["tracked_frames"] == n_t > 0


def test_vtest_robust_defaults_track_people_in_view_with_fewer_false_targets(
    vtest_reports: dict[str, dict],
) -> None:
    robust = vtest_reports["robust"]["truth"]
    paper = vtest_reports["paper"]["truth"]
    # measured (OpenCV 5.1.0): false-target frames 0.198 against 0.47, centroid on a person
    # 0.95 against 0.42, image centre on one 0.85 against 0.18, 3.0 reorientations a minute
    # against 7.5, a target tracked in 0.75 of the frames with people in view against 0.70
    # (issue 9's goals: 0.90, 0.80, <= 4 a minute, 0.70); with the pieces' mean as the
    # object's centroid the first came out 0.897 with this OpenCV (app/environment.py)
    assert paper["false_target_frames"] >= 0.4
    assert robust["false_target_frames"] <= 0.75 * paper["false_target_frames"]
    assert robust["centroid_on_object"] >= 0.9
    assert robust["centroid_on_object"] >= paper["centroid_on_object"] + 0.3
    assert robust["fixation_on_object"] >= 0.8
    assert robust["fixation_on_object"] >= paper["fixation_on_object"] + 0.4
    assert robust["reorientations_per_min"] <= 4.0
    assert robust["tracked_share_in_view"] >= 0.7
    # the head goes home from an empty view (home_after): people are in most views
    assert robust["frames_with_objects_in_view"] >= 0.9 * robust["processed_frames"]


def test_vtest_a_met_limit_mirrored_keeps_the_head_off_a_walker_it_would_lose(
    vtest_reports: dict[str, dict],
) -> None:
    # learnt only, the head met +26.8 degrees at frame 135 and then picked a walker heading
    # for the unmet -26.8, lost there 7 s later: 3 reorientations in 40 s against 2
    robust = vtest_reports["robust"]["truth"]
    unmirrored = vtest_reports["unmirrored"]["truth"]
    assert unmirrored["reorientations"] > robust["reorientations"]
    assert robust["tracked_share_in_view"] >= 0.7


def test_scenario_e_has_no_false_target_with_the_defaults_and_many_with_the_paper() -> None:
    from app.cli import run_scenario

    robust = run_scenario("E", duration=8.0, params=Params.preset("25fps"), progress=False)
    paper = run_scenario("E", duration=8.0, params=Params.preset("paper"), progress=False)
    assert robust["truth"]["false_target_frames"] <= 0.02
    assert paper["truth"]["false_target_frames"] >= 0.05
    assert robust["processed_frames"] >= 190


def test_the_simulator_textures_its_wall_from_real_photographs() -> None:
    _skimage_photo("astronaut.png")
    sim = Simulator("E", supersample=2)
    img = sim.grab().dominant
    procedural = Simulator("E", supersample=2, textures="procedural").grab().dominant
    # photographs keep their natural contrast: far above the procedural wall's ~20
    assert float(img.std()) > 1.5 * float(procedural.std())
    assert load_photo("no-such-photo.png") is None


def test_scenario_e_ignores_the_trackers_commands_and_sweeps() -> None:
    sim = Simulator("E", sweep_deg=10.0)
    for _ in range(26):
        sim.grab()
        sim.command(HeadCommand("stop"))
    tilt, verg, _ = sim.head.true_angles()
    # after 1 s on a circle of radius 4 deg at 10 deg/s the axis has turned 2.5 rad of it
    assert np.degrees(np.hypot(tilt, verg)) > 2.0


# --- the command line --------------------------------------------------------------------------
def test_otelo_run_source_sweep_prints_and_writes_the_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    photo = _skimage_photo("coffee.png")
    out = tmp_path / "r.json"
    spec = f"virtual:{photo}?scale=2"
    assert (
        main(["run", "--source", spec, "--sweep", "10", "--duration", "2", "--json", str(out)]) == 0
    )
    text = capsys.readouterr().out
    assert "processed frames have a target (every one false" in text
    # the rate and the parameters, as a scenario's first line gives them (a new-user trial)
    assert f"source {spec}: 50 frames at 25 fps (" in text
    assert "), parameters preset 25fps: " in text
    rep = json.loads(out.read_text())
    assert rep["truth"]["kind"] == "sweep" and rep["sweep_deg_per_s"] == 10.0
    assert rep["frames"] == 50


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "--sweep", "10"], "--sweep needs --source virtual:IMAGE"),
        (["run", "--source", "video:a.avi,b.avi", "--fault", "encoder_delay=0.1"], "takes no"),
        (["run", "--source", "virtual:x.png", "--fault", "lighting_amplitude=1"], "one of"),
        (["run", "--source", "nope:1"], "unknown kind"),
        (["run", "--source", "virtual:x.png", "--frames", "0"], "--frames must be >= 1"),
        # a new-user trial: --duration 3 over vtest.avi had run all its 795 frames, into the
        # frames kept back; the scenario's other options had changed nothing, unsaid
        (["run", "--source", "virtual:w.avi", "--duration", "3"], "--duration is for a simul"),
        (["run", "--source", "video:a.avi,b.avi", "--fps", "5"], "own frame rate"),
        (["run", "--source", "virtual:w.avi", "--seed", "3"], "--seed is for a simulated"),
        (["run", "--source", "frames:d", "--speed-scale", "5"], "--speed-scale is for a simu"),
        (["run", "--source", "virtual:x.png", "--rendering", "classic"], "--rendering is for"),
        (["run", "--source", "virtual:x.png?duration=5", "--duration", "3"], "give one"),
    ],
)
def test_otelo_run_source_refuses_bad_input_with_the_field(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_otelo_run_on_a_frame_folder_runs_headless(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    for k in range(6):
        img = rng.integers(0, 255, (120, 160), dtype=np.uint8)
        cv2.imwrite(str(tmp_path / f"{k:03d}_L.png"), img)
        cv2.imwrite(str(tmp_path / f"{k:03d}_R.png"), img)
    rep = run_source(f"frames:{tmp_path}", None, RunOptions(), progress=False)
    assert rep["frames"] == 6 and "truth" not in rep
