"""Target identity (issue: target identity): a target hidden for 2 s keeps its id where its
motion predicts it; another object there gets a new one; fragments and the paper's rule."""

import numpy as np
import pytest

from tracker import Params, Tracker
from tracker.types import HeadState

W, H, FPS = 160, 120, 25.0
SIDE = 16
SPEED = 20.0  # px/s to the right
HIDDEN = (1.6, 3.6)  # s: hidden for 2 s (behind an occluder of the background's texture)


def _texture(seed: int, shape: tuple[int, int], lo: int, hi: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    coarse = rng.integers(lo, hi, size=(shape[0] // 2 + 1, shape[1] // 2 + 1))
    return np.kron(coarse, np.ones((2, 2)))[: shape[0], : shape[1]].astype(np.uint8)


BACKGROUND = np.full((H, W), 110, np.uint8) + (_texture(1, (H, W), 0, 12)).astype(np.uint8)
SQUARE_A = _texture(2, (SIDE, SIDE), 0, 255)
SQUARE_B = 255 - _texture(3, (SIDE, SIDE), 0, 255)[::-1]


def _frame(t: float, square: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The scene at ``t``: the square at x = 30 + SPEED t, hidden during HIDDEN; after it,
    ``after`` appears on the same path (the same object, or another one)."""
    img = BACKGROUND.copy()
    if HIDDEN[0] <= t < HIDDEN[1]:
        return img
    x0 = int(round(30 + SPEED * t))
    y0 = 52
    img[y0 : y0 + SIDE, x0 : x0 + SIDE] = square if t < HIDDEN[0] else after
    return img


def _ids(params: Params, after: np.ndarray) -> tuple[set[int], set[int]]:
    """Ids seen before the target was hidden and after it came back."""
    tr = Tracker(params)
    before, back = set(), set()
    for k in range(int(5.0 * FPS)):
        t = k / FPS
        img = _frame(t, SQUARE_A, after)
        res = tr.step(img, img, head=HeadState(), t=t)
        ids = {tg.id for tg in res.targets}
        (before if t < HIDDEN[0] else back).update(ids)
    return before, back


@pytest.fixture(scope="module")
def params() -> Params:
    # the head stays still (no command reaches it here): attention only picks and numbers
    return Params.preset("identity")


def test_a_target_hidden_for_two_seconds_keeps_its_id(params: Params) -> None:
    before, back = _ids(params, SQUARE_A)
    assert len(before) == 1
    assert back == before


def test_another_object_where_it_was_predicted_gets_a_new_id(params: Params) -> None:
    before, back = _ids(params, SQUARE_B)
    assert len(before) == 1
    assert back and not (back & before)


def test_the_paper_forgets_a_target_without_partner(params: Params) -> None:
    paper = Params.preset("25fps")  # the default identity rule, the paper's
    before, back = _ids(paper, SQUARE_A)
    assert len(before) >= 1
    assert back and not (back & before)


def _attend_run(params: Params) -> list:
    """Attend to the square at 1.0 s; every result from then on."""
    tr = Tracker(params)
    out = []
    for k in range(int(5.0 * FPS)):
        t = k / FPS
        img = _frame(t, SQUARE_A, SQUARE_A)
        res = tr.step(img, img, head=HeadState(), t=t)
        if k == int(1.0 * FPS):
            tr.attend(res.targets[0].id)
        elif k > int(1.0 * FPS):
            out.append(res)
    return out


def test_an_attend_request_holds_while_its_target_is_lost(params: Params) -> None:
    results = _attend_run(params)
    tid = results[0].attended_id
    assert tid is not None
    assert all(r.attended_id == tid for r in results)
    hidden = [r for r in results if HIDDEN[0] + 0.5 <= r.t < HIDDEN[1]]
    # lost since the last frame it was seen (just before HIDDEN[0]): about t - 1.6 s
    assert hidden[-1].attended_lost_s == pytest.approx(hidden[-1].t - HIDDEN[0], abs=0.1)
    back = [r for r in results if r.t >= HIDDEN[1] and r.targets]
    assert back[0].t == pytest.approx(HIDDEN[1])  # re-identified on the first frame back
    assert all(r.attended_lost_s is None and r.selected_id == tid for r in back)


def test_an_attend_request_is_released_when_lost_longer_than_the_memory(params: Params) -> None:
    results = _attend_run(params.replace(memory_s=1.0, attend_memory_s=1.0))
    tid = results[0].attended_id
    released = [r for r in results if r.released_id is not None]
    assert [r.released_id for r in released] == [tid]
    # released 1 s after the target was last seen
    assert released[0].t == pytest.approx(HIDDEN[0] + 1.0, abs=0.1)
    assert all(r.attended_id is None for r in results if r.t >= released[0].t)


def test_the_defaults_remember_an_attended_target_alone() -> None:
    """The defaults keep no lost target (``memory_s = 0``) but the attended one, for
    ``attend_memory_s``: the request holds through the 2-s loss and its target comes back
    with its id on the first frame; with ``attend_memory_s = 0`` it ends with the loss."""
    defaults = Params.preset("25fps")
    assert defaults.memory_s == 0.0 and defaults.attend_memory_s == 4.0
    results = _attend_run(defaults)
    tid = results[0].attended_id
    assert tid is not None and all(r.attended_id == tid for r in results)
    back = [r for r in results if r.t >= HIDDEN[1] and r.targets]
    assert back[0].t == pytest.approx(HIDDEN[1]) and back[0].selected_id == tid
    assert [tg.id for tg in back[0].targets] == [tid]
    forgotten = _attend_run(defaults.replace(attend_memory_s=0.0))
    released = [r for r in forgotten if r.released_id is not None]
    assert [r.released_id for r in released] == [tid]
    assert released[0].t < HIDDEN[0] + 0.5  # within the hold of a lost tracked target


def test_inhibition_of_return_hand_computed() -> None:
    from tracker.attention import return_inhibition

    # 0.5 exp(-(3.0 - 1.0) / 2.0) = 0.5 / e
    assert return_inhibition(1.0, 3.0, 0.5, 2.0) == pytest.approx(0.18393972)
    assert return_inhibition(None, 3.0, 0.5, 2.0) == 0.0
    assert return_inhibition(1.0, 3.0, 0.0, 2.0) == 0.0


def test_inhibition_of_return_lowers_a_just_tracked_target_only() -> None:
    from tracker.attention import targets_of
    from tracker.dynamic_list import Measured, started

    def entry(tid: int, tracked_t: float | None):
        m = Measured((80.0, 60.0), 100, 0.5, (70, 50, 90, 70), np.zeros((21, 21)), None)
        e = started(tid, m, 10, 1.0, HeadState())
        e.tracked_t = tracked_t
        return e

    on = Params(return_inhibition=0.5, return_decay=2.0)
    a, b, c = entry(1, 0.0), entry(2, None), entry(3, 0.5)
    plain = targets_of([a, b, c], 10, 2.0, W, H, Params())
    held = targets_of([a, b, c], 10, 2.0, W, H, on, tracked_id=3)
    assert held[0].interest == pytest.approx(plain[0].interest - 0.5 * np.exp(-1.0))
    assert held[0].terms["inhibition"] == pytest.approx(-0.5 * np.exp(-1.0))
    assert held[1].interest == pytest.approx(plain[1].interest)  # never tracked
    assert held[2].interest == pytest.approx(plain[2].interest)  # the tracked one
    assert "inhibition" not in plain[0].terms


def _listing(params: Params, flash: bool) -> tuple[list[tuple[int, int]], int]:
    """(id, occurrences) of each frame's first listed target, and the frames whose moving
    pixels belong to no listed target while some move. With ``flash``, another square shows
    for 3 frames (t = 2.0 to 2.12 s) at the bottom of the image."""
    tr = Tracker(params)
    firsts, unlisted = [], 0
    for k in range(int(3.0 * FPS)):
        t = k / FPS
        img = _frame(min(t, HIDDEN[0] - 0.5 / FPS), SQUARE_A, SQUARE_A)  # never hidden
        if flash and 2.0 <= t < 2.0 + 3 / FPS:
            img[90:106, 120:136] = SQUARE_B
        res = tr.step(img, img, head=HeadState(), t=t)
        if res.targets:
            firsts.append((res.targets[0].id, res.targets[0].occurrences))
        if len(res.moving_target) and (res.moving_target < 0).all():
            unlisted += 1
    return firsts, unlisted


def test_a_new_target_is_listed_from_its_confirming_occurrence(params: Params) -> None:
    assert params.confirm_occurrences == 12
    firsts, unlisted = _listing(params, flash=True)
    # listed with the first id there is, at its 12th occurrence; its 11 earlier frames
    # had moving pixels on no listed target
    assert firsts[0] == (1, 12)
    assert unlisted >= 11
    # the square flashed for 3 frames is never listed and takes no id
    assert {i for i, _ in firsts} == {1}


def test_without_confirmation_a_target_is_listed_at_once(params: Params) -> None:
    firsts, unlisted = _listing(params.replace(confirm_occurrences=1), flash=True)
    assert firsts[0] == (1, 1) and unlisted == 0
    assert len({i for i, _ in firsts}) >= 2  # the flash gets an id of its own


def _entry_at(x: float, y: float, t: float):
    from tracker.dynamic_list import Entry

    return Entry(
        id=1, centroid=(x, y), npix=100, density=1.0, rect=(40, 40, 20, 20),
        velocity=(0.0, 0.0), disparity=None, disparity_v=None, occurrences=5,
        birth_frame=1, birth_t=0.0, frame=5, t=t, head=HeadState(),
        search=np.zeros((21, 21), np.uint8),
    )  # fmt: skip


def test_the_disparity_gate_hand_computed() -> None:
    """Last valid disparity -3.0 px at t = 1.0 s, relative vergence 0.010 rad; now t = 1.2 s,
    0.012 rad, f_u 200: carried, -3.0 - 200 * 0.002 = -3.4 px, and a 60 px/s gate allows
    60 * 0.2 = 12 px: -15.3 (11.9 off) passes, -15.5 (12.1 off) and +8.7 (12.1 off) jump.
    Without a valid disparity, or with the gate off, nothing jumps."""
    from tracker.identity import carried_disparity, depth_jumped

    e = _entry_at(80.0, 60.0, t=1.1)
    assert not depth_jumped(e, -50.0, 0.012, 1.2, 200.0, 60.0)  # nothing valid yet
    e.last_disparity, e.last_disparity_vergence, e.last_disparity_t = -3.0, 0.010, 1.0
    assert carried_disparity(e, 0.012, 200.0) == pytest.approx(-3.4)
    assert not depth_jumped(e, -15.3, 0.012, 1.2, 200.0, 60.0)
    assert depth_jumped(e, -15.5, 0.012, 1.2, 200.0, 60.0)
    assert depth_jumped(e, 8.7, 0.012, 1.2, 200.0, 60.0)
    assert not depth_jumped(e, 8.7, 0.012, 1.2, 200.0, 0.0)  # the gate off (preset paper)
    # the allowance grows with the time since the last valid disparity: at 1.5 s, 30 px
    assert not depth_jumped(e, 8.7, 0.012, 1.5, 200.0, 60.0)


def test_reidentification_by_depth_hand_computed() -> None:
    """A lost entry measured at d = -3.0 px when the relative vergence was 0.010 rad; now it
    is 0.012 rad: carried, d = -3.0 - 200 * 0.002 = -3.4 px. With a 0.3-px tolerance a new
    target at -3.3 px (0.1 off) is it while a continued target lies at -1.0; one at -3.0
    (where no carry would put it, 0.4 off) or at -2.6 (where a carry of the wrong sign would,
    0.8 off) is not; nor when a continued target lies at -3.5 or none is seen (the depth does
    not set it apart), nor when a second lost entry agrees too."""
    from dataclasses import replace

    from tracker.dynamic_list import Measured
    from tracker.identity import reidentify_by_depth

    tex = _texture(5, (21, 21), 0, 255)
    lost = replace(_entry_at(20.0, 60.0, t=1.0), search=tex, disparity=-3.0)
    lost.last_disparity, lost.last_disparity_vergence = -3.0, 0.010
    pattern = tex[8:13, 8:13].astype(np.float32)  # its own 5 x 5 pattern: SSD/SSP 0

    def target(d: float) -> Measured:
        return Measured((140.0, 30.0), 100, 1.0, (130, 20, 150, 40), tex, (d, 0.0))

    def find(d: float, entries=(lost,), present=(-1.0,)) -> int | None:
        kw = dict(vergence=0.012, f_u=200.0, tolerance=0.3, match=0.3, size_ratio=3.0)
        return reidentify_by_depth(list(entries), target(d), pattern, present=present, **kw)

    assert find(-3.3) == 0
    assert find(-3.0) is None and find(-2.6) is None
    assert find(-3.3, present=[-3.5]) is None
    assert find(-3.3, present=[]) is None  # nothing else seen: depth tells nothing
    twin = replace(lost, id=2)
    twin.last_disparity, twin.last_disparity_vergence = -3.0, 0.010
    assert find(-3.3, entries=(lost, twin)) is None
    assert Params().reid_depth == 0.0 and Params.preset("identity").reid_depth == 2.5


def test_a_pursued_lost_target_is_looked_for_near_its_last_place_unless_attended() -> None:
    """Lost at t = 1 s while pursued (the head still: predicted where it was seen, (20, 60));
    a matching target at (120, 60) 2 s later lies 100 px away. The ``reid_speed`` gate (75
    px/s) grows for 1 s only: 12 + 75 = 87 px < 100, not it; for the attended target it grows
    all the while: 12 + 150 = 162 px, it is. The attended one is also kept past MAX_LOST."""
    from dataclasses import replace

    from tracker.dynamic_list import MAX_LOST, Measured, remember
    from tracker.identity import REID_SPEED_HORIZON_S, reidentify

    tex = _texture(6, (21, 21), 0, 255)
    lost = replace(_entry_at(20.0, 60.0, t=1.0), search=tex)
    lost.tracked_t = 1.0  # pursued when lost
    now = Measured((120.0, 60.0), 30, 1.0, (110, 50, 130, 70), tex, None)
    pattern = tex[8:13, 8:13].astype(np.float32)

    def find(attended: int | None) -> int | None:
        kw = dict(radius=12.0, match=0.3, size_ratio=3.0, disparity=4.0, t=3.0, speed=75.0)
        place = lambda e: e.centroid  # noqa: E731 - the head did not move
        return reidentify([lost], now, pattern, place, seen=place, attended=attended, **kw)

    assert REID_SPEED_HORIZON_S == 1.0
    assert find(None) is None and find(lost.id) == 0
    old = [replace(lost, id=100 + k, t=float(k)) for k in range(MAX_LOST + 1)]
    assert 100 not in {e.id for e in remember([], old)}  # the oldest falls out...
    assert 100 in {e.id for e in remember([], old, keep=100)}  # ...unless it is attended


def test_speed_gate_is_the_grey_patterns_speed() -> None:
    from tracker.dynamic_list import pattern_velocity
    from tracker.identity import too_fast

    # SSD/SSP surface with its minimum 2 px right of the centre of a 7 x 7 surface: the
    # present pattern lay at (52, 50) then; now it is at (62, 50), 0.04 s later: 250 px/s
    surface = np.ones((7, 7), np.float32)
    surface[3, 5] = 0.0
    old = _entry_at(50.0, 50.0, t=1.0)
    v = pattern_velocity(old, (62.0, 50.0), surface, None, 1.04)
    assert v == pytest.approx((250.0, 0.0))
    assert not too_fast(v, 260.0)
    assert too_fast(v, 240.0)
    # a head rotation that carried the old image 10 px right explains the move: 0 px/s
    shift = np.array([[1.0, 0.0, 10.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    assert not too_fast(pattern_velocity(old, (62.0, 50.0), surface, shift, 1.04), 1.0)


def test_two_objects_keep_few_ids_in_a_minute_of_closed_loop() -> None:
    """Scenario B, 60 s at 25 fps, seed 1, preset identity (remnants, re-identification at
    confirmation, depth within 2.5 px, the held target pursued, the position gate and the
    still hold that follows its pattern): 2.5 ids a minute, no identity switch, no spurious
    reorientation, lock-on 100.0 / 100.0 % on this host (3.0 ids and 1 switch at 34.8 s
    without ``still_follow``). The loop is chaotic where the objects cross, and another CPU
    rounds floats differently (seed 1 had 2 switches on one host and 4 on another with one
    commit before the position gate); over seeds 1-48 ``still_follow`` leaves 1.44 switches a
    run (2.12 without), so the bound leaves room for one. Before the identity rules: 3.5 ids
    a minute and 8 switches."""
    from app.headless import run_scenario

    truth = run_scenario(
        "B", fps=25, duration=60, seed=1, params=Params.preset("identity"), progress=False
    )["truth"]
    per = truth["ids_per_object"]
    assert sum(per.values()) / len(per) <= 3.0, per  # in the run's minute (its last frame 59.96 s)
    assert truth["identity_switches"] <= 1
    assert truth["spurious_reorientations"] <= 1
    assert truth["lock_on_dominant"] >= 0.95 and truth["lock_on_nondominant"] >= 0.95


@pytest.mark.parametrize("scenario", ["C", "D"])
def test_one_object_keeps_few_ids_in_a_minute_of_closed_loop(scenario: str) -> None:
    """Scenarios C and D, 60 s at 25 fps, seed 1, preset identity, scored by the truth."""
    from app.headless import run_scenario

    truth = run_scenario(
        scenario, fps=25, duration=60, seed=1, params=Params.preset("identity"), progress=False
    )["truth"]
    assert truth["identity_switches"] == 0
    assert truth["ids_per_object_per_min"] <= 3.0, truth["ids_per_object"]
    assert truth["false_ids"] <= 1
    assert truth["lock_on_dominant"] >= 0.80 and truth["lock_on_nondominant"] >= 0.80


@pytest.mark.parametrize("follow", [False, True])
def test_an_attended_object_is_held_through_its_losses_in_closed_loop(follow: bool) -> None:
    """Scenario B at 25 fps, seed 2, preset identity: attend to the target at 2.04 s. A well
    pursued target fades from the stabilised difference and is lost; without
    ``still_follow`` it is re-identified where the head's velocity carried it, so the request
    holds on that object for 30 s. (Before the head's rate was the median of three
    readings, ``reid_speed`` and the 15-s memory, seed 1 was released at 13.6 s and seeds
    3-5 at 13.7, 13.5 and 7.0 s, each after a loss of over 4 s, the memory then.) With
    ``still_follow`` (the preset) the unseen object is held where its pattern is found
    instead, unmeasured for over 0.3 s at a time, and not lost for over 0.3 s. (The request
    is held 30 s with seeds 1-8 either way; on seed 8 the objects pass over each other and
    the tracked id moves to the other one: 188 frames on the object and 360 off, against 80
    and 538 without.)"""
    from tracker.dynamic_list import measured_at
    from tracker.metric import RunMetrics
    from tracker.sim import Simulator

    sim = Simulator(scenario="B", fps=25, seed=2, duration=40.0)  # its paths depend on it
    tr = Tracker(Params.preset("identity").replace(still_follow=follow))
    metrics = RunMetrics(test_window=tr.params.test_window)
    attended, obj, losses, unmeasured, on, off = None, None, 0, 0, 0, 0
    for _ in range(int(32.0 * 25)):
        f = sim.grab()
        res = tr.step(f.dominant, f.nondominant, head=f.head, t=f.t)
        sim.command(res.command)
        metrics.update(res, f.truth)
        assert res.released_id is None
        losses += res.attended_lost_s is not None and res.attended_lost_s > 0.3
        seen = tr.state.find(attended) if attended is not None else None
        unmeasured += seen is not None and f.t - measured_at(seen) > 0.3
        if not res.processed or f.truth is None or not res.targets:
            continue
        owners = RunMetrics._owners(res, f.truth)
        if attended is None and f.t >= 2.04:
            attended = res.targets[0].id
            obj = f.truth.parts[owners[attended]].object
            tr.attend(attended)
        elif attended is not None and res.tracked is not None:
            part = owners.get(res.tracked.id)
            hit = part is not None and f.truth.parts[part].object == obj
            on, off = on + hit, off + (not hit)
    assert tr.attending == attended
    # lost for over 0.3 s (8 frames) at least once, or (following) held unmeasured instead
    assert losses > 0 if not follow else (losses == 0 and unmeasured >= 8), (losses, unmeasured)
    assert on >= 600 and off <= 0.05 * (on + off), (on, off)
    # the run's own figures of the request (what the console shows) say the same
    att = metrics.attention()
    assert att["id"] == attended and att["object"] == str(obj) and not att["released"]
    assert att["held_s"] >= 29.5 and not att["ended"], att
    assert att["lost_frames"] >= 8
    assert abs(att["on_frames"] - on) <= 0.05 * on and att["on_object"] >= 0.95, (att, on)


def test_the_merge_guard_keeps_the_tracked_id_off_a_merge_with_a_larger_target() -> None:
    """Scenario B at 13.68 s (seed 1): the tracked target (114 px at (80, 55)) and a larger
    one (420 px at (43, 38)) merge into one segment whose centroid, (51, 41), lies nearer the
    larger one's prediction: that segment is not the tracked target's. Against a smaller
    entry (a piece of it) or with the segment's centroid nearer its own prediction, it is."""
    from dataclasses import replace

    tr = Tracker(Params.preset("identity"))
    tracked = replace(_entry_at(80.0, 55.0, t=1.0), npix=114)
    other = replace(_entry_at(43.0, 38.0, t=1.0), id=2, npix=420)
    merged_rect = (30, 28, 88, 62)

    def merged(entries, point) -> bool:
        return tr._merged(0, entries, merged_rect, point, HeadState(), 1.04, 160, 120)

    assert merged([tracked, other], (51.0, 41.0))
    assert not merged([tracked, replace(other, npix=60)], (51.0, 41.0))  # a piece of it
    assert not merged([tracked, other], (72.0, 50.0))  # lies mostly on the tracked one
    provisional = replace(other, id=-3)  # not yet listed: the preset counts it
    assert merged([tracked, provisional], (51.0, 41.0))
    tr.params = tr.params.replace(merge_guard_provisional=False)
    assert not merged([tracked, provisional], (51.0, 41.0))
    tr.params = Params.preset("identity")
    outside = replace(other, centroid=(20.0, 38.0))  # predicted outside the segment
    assert not merged([tracked, outside], (51.0, 41.0))


def test_a_request_released_by_the_operator_ends_and_a_new_one_starts_afresh() -> None:
    """Scenario B, seed 2: attend at 2.04 s, release (the operator) at 6 s, attend the same
    id again at 10 s: the figures are those of the second request alone."""
    from tracker.metric import RunMetrics
    from tracker.sim import Simulator

    sim = Simulator(scenario="B", fps=25, seed=2, duration=20.0)
    tr = Tracker(Params.preset("identity"))
    metrics = RunMetrics(test_window=tr.params.test_window)
    tid, ended_first, second_from, last = None, None, None, None
    for _ in range(int(14.0 * 25)):
        f = sim.grab()
        res = tr.step(f.dominant, f.nondominant, head=f.head, t=f.t)
        sim.command(res.command)
        metrics.update(res, f.truth)
        if tid is None and f.t >= 2.04 and res.targets:
            tid = res.targets[0].id
            tr.attend(tid)
        elif tid is not None and 6.0 <= f.t < 6.04:
            tr.attend(None)
        elif tid is not None and 6.2 <= f.t < 6.24:
            ended_first = metrics.attention()
        elif tid is not None and 10.0 <= f.t < 10.04:
            tr.attend(tid)
        if res.processed and f.t > 10.02:  # the second request's frames (a ballistic motion
            second_from = second_from or f.t  # in progress at 10 s drops the first ones)
            last = f.t
    assert ended_first["ended"] and not ended_first["released"]
    assert ended_first["held_s"] == pytest.approx(6.0 - 2.08, abs=0.1), ended_first
    second = metrics.attention()
    assert second["id"] == tid and not second["ended"], second
    # the first processed frame after the request: 10.04, or a few frames later when a
    # ballistic motion is in progress (10.2 on one host, 10.16 on another: the closed loop
    # differs in float rounding between CPUs)
    assert 10.04 <= second_from <= 10.3, second_from
    assert second["held_s"] == pytest.approx(last - second_from, abs=0.05), second
    assert 3.5 <= second["held_s"] <= 3.95  # not the first request's 3.9 s added
    assert second["on_frames"] + second["off_frames"] + second["lost_frames"] <= 4.0 * 25 + 1


def test_recent_size_is_a_decaying_peak_hand_computed() -> None:
    """Seen at t = 1 s with a recent size of 100 px: at 2 s it is 100 e^-1 = 36.79 px; a
    continuation by 30 px keeps the decayed peak, one by 50 px takes its own size."""
    from dataclasses import replace

    from tracker.dynamic_list import SIZE_MEMORY_S, Measured, continued, recent_size

    assert SIZE_MEMORY_S == 1.0
    old = replace(_entry_at(50.0, 50.0, t=1.0), size_ref=100.0)
    assert recent_size(old, 2.0) == pytest.approx(36.788, abs=1e-3)
    surface = np.ones((17, 17), np.float32)
    surface[8, 8] = 0.0

    def grown(npix: int) -> float:
        now = Measured((50.0, 50.0), npix, 1.0, (40, 40, 60, 60), old.search, None)
        return continued(old, now, 0.0, surface, None, 30, 2.0, HeadState()).size_ref

    assert grown(30) == pytest.approx(36.788, abs=1e-3)
    assert grown(50) == 50.0


def test_small_segments_over_the_tracked_target_are_its_remnants_hand_computed() -> None:
    """Tracked, recent size 100 px at t = 1.00 s, box (40, 40)-(60, 60), still; at 1.04 s
    the floor is 0.25 x 100 e^-0.04 = 24.02 px. Segments of 24, 25 and 3 px: the 24 and the
    3 are too small to measure it; the 24, over its box, is a remnant of it, the 3, 60 px
    away (beyond the 10-px fragment gap), is not; the 25 may continue it."""
    from dataclasses import replace
    from types import SimpleNamespace

    p = Params.preset("identity")
    assert p.remnant_ratio == 0.25 and p.fragment_gap == 10.0
    tr = Tracker(p)
    tracked = replace(_entry_at(50.0, 50.0, t=1.0), rect=(40, 40, 60, 60), size_ref=100.0)
    tr.state.entries, tr.state.tracked_id = [tracked], 1
    seg = SimpleNamespace(
        npix=np.array([24, 25, 3]),
        rect=np.array([[45, 45, 50, 52], [52, 41, 66, 58], [120, 100, 122, 102]]),
    )
    small = tr._too_small(seg, 1.04)
    assert small == {0, 2}
    assert tr._remnants(seg, small, {}, {}, HeadState(), 1.04, 160, 120) == {0}
    assert tr._remnants(seg, small, {0: (0, 0.01)}, {}, HeadState(), 1.04, 160, 120) == set()
    off = Tracker(Params())  # the same state, the rule off (the defaults)
    off.state.entries, off.state.tracked_id = [tracked], 1
    assert off._too_small(seg, 1.04) == set()


def test_a_remnant_holds_the_tracked_target_without_counting_the_frame() -> None:
    """Tracked, last measured at t = 1.0 s, ``hold_frames`` 2, ``remnant_hold_s`` 1.0: with a
    remnant seen it is held at 1.5 and 2.0 s, ``missed`` staying 1; at 2.1 s (1.1 s after it
    was measured) the frames count again: held once more (missed 2), then dropped."""
    from tracker.dynamic_list import DynamicList, held_tracked

    st = DynamicList(entries=[_entry_at(50.0, 50.0, t=1.0)], tracked_id=1)

    def held(t: float, until: float | None = 1.0):
        return held_tracked(st, [], 2, remnant_until=until, t=t)

    assert held(1.5) is st.entries[0] and st.entries[0].missed == 1
    assert held(2.0) is not None and st.entries[0].missed == 1
    assert held(2.1) is not None and st.entries[0].missed == 2
    assert held(2.2) is None
    st.entries[0].missed = 0
    assert held(2.2, None) is not None and st.entries[0].missed == 1  # no remnant
    with pytest.raises(ValueError, match="t is needed"):
        held_tracked(st, [], 2, remnant_until=1.0)


def test_a_provisional_target_reclaims_a_lost_id_hand_computed() -> None:
    """Lost id 7 (first seen at frame 3, 2.0 s, 40 occurrences) and a provisional entry at its
    12th occurrence: the confirmed entry is the provisional one with id 7, first frame 3 and
    2.0 s, and 52 occurrences."""
    from dataclasses import replace

    from tracker.identity import reclaimed

    old = replace(_entry_at(20.0, 20.0, t=5.0), id=7, birth_frame=3, birth_t=2.0, occurrences=40)
    fresh = replace(_entry_at(90.0, 60.0, t=9.0), id=-4, birth_frame=200, birth_t=8.5)
    fresh.occurrences = 12
    back = reclaimed(old, fresh)
    assert (back.id, back.birth_frame, back.birth_t, back.occurrences) == (7, 3, 2.0, 52)
    assert back.centroid == (90.0, 60.0) and back.t == 9.0


def test_a_held_target_is_pursued_at_its_velocity_hand_computed() -> None:
    """Tracked, held one frame unseen, its grey pattern last moving 20, 20 and 26 px/s right
    and -4, -4, 2 down (median 20, -4): with ``held_pursuit`` the head is sent a velocity of
    20 / f_u and -4 / f_u rad/s (both cameras alike), not told to keep its last command (a
    catch-up saccade's velocity, which carried the head 25 px off a still object in scenario
    B)."""
    from dataclasses import replace

    from tracker.dynamic_list import DynamicList
    from tracker.fixation import decide

    e = replace(_entry_at(80.0, 60.0, t=1.0), missed=1)
    e.pattern_history = [(20.0, -4.0), (26.0, 2.0), (20.0, -4.0)]
    st = DynamicList(entries=[e], tracked_id=1)
    p = Params()
    assert p.held_pursuit and not Params.preset("paper").held_pursuit
    fix = decide(st, 1, True, HeadState(), (80.0, 60.0), 0.04, "saccade", False, p)
    c = fix.command
    assert c.kind == "velocity" and fix.motion == "smooth_pursuit" and fix.tracked_id == 1
    assert c.verg_dom == pytest.approx(20.0 / p.f_u) and c.verg_nondom == c.verg_dom
    assert c.tilt == pytest.approx(-4.0 / p.f_u)
    paper = Params.preset("paper")
    keep = decide(st, 1, True, HeadState(), (80.0, 60.0), 0.04, "saccade", False, paper)
    assert keep.command.kind == "hold" and keep.motion == "saccade"


def test_with_no_moving_pixel_the_head_pursues_the_held_target() -> None:
    """Two identical pairs: no moving pixel, the list is held (``hold_frames``). The tracked
    target's pattern last moved 30 px/s right: the head is sent 30 / f_u rad/s on both
    vergence axes (the paper's hold keeps the last command: "hold")."""
    from dataclasses import replace

    img = BACKGROUND.copy()

    def second_command(params: Params):
        tr = Tracker(params)
        tr.step(img, img, head=HeadState(), t=0.0)  # the reference
        e = replace(_entry_at(80.0, 60.0, t=0.0), pattern_history=[(30.0, 0.0)] * 3)
        tr.state.entries, tr.state.tracked_id = [e], 1
        return tr.step(img, img, head=HeadState(), t=0.1)

    res = second_command(Params())
    assert res.held and res.tracked_id == 1 and res.motion == "smooth_pursuit"
    assert res.command.kind == "velocity"
    assert res.command.verg_dom == pytest.approx(30.0 / Params().f_u)
    assert res.command.verg_nondom == res.command.verg_dom and res.command.tilt == 0.0
    assert second_command(Params.preset("paper")).command.kind == "hold"


def test_a_still_pattern_is_found_in_place_hand_computed() -> None:
    """The entry's 5 x 5 pattern (the centre of its 21 x 21 search area, cut about (40, 30))
    is looked for in the present image's 21 x 21 window about (40, 30): the same image puts
    it at (40, 30); the image moved 3 px right, at (43, 30) (each within the sub-pixel fit's
    0.5 px); moved 9 px (beyond the window's
    +-8 px of offsets) or replaced by another texture, it is not found (None)."""
    from tracker.correspondence import extract_window, pad_for_patterns
    from tracker.identity import found_in_place

    img = _texture(7, (60, 80), 0, 255)

    def window(image: np.ndarray) -> np.ndarray:
        return extract_window(pad_for_patterns(image, 21), (40.0, 30.0), 21, 11)

    search = window(img).copy()
    # the sub-pixel parabola of match_offset moves the exact minimum by up to 0.5 px
    assert found_in_place(search, window(img), (40, 30), 5, 0.15) == pytest.approx(
        (40.0, 30.0), abs=0.5
    )
    moved = np.roll(img, 3, axis=1)
    assert found_in_place(search, window(moved), (40, 30), 5, 0.15) == pytest.approx(
        (43.0, 30.0), abs=0.5
    )
    assert found_in_place(search, window(np.roll(img, 9, axis=1)), (40, 30), 5, 0.15) is None
    other = _texture(8, (60, 80), 0, 255)
    assert found_in_place(search, window(other), (40, 30), 5, 0.15) is None


def test_the_position_gate_refuses_a_far_segment_for_a_stale_entry_only() -> None:
    """``position_gate`` 15 px (at 160 px wide), stale after 0.25 s. An entry seen at
    (80, 60) at 1.0 s, still (no velocity), the head still: a segment at (92, 69) is 15.0 px
    off (9-12-15 triangle) and may continue it, one at (93, 69) (15.8 px) may not when the
    entry is stale (1.3 s), both may when it is fresh (1.2 s); with the gate off (0, the
    defaults and the paper) every one may. The tracked entry found still at (70, 60) is
    gated from there, by ``still_gate`` (10 px in the preset): (92, 69) is 23.8 px off and
    (81, 60) 11 px, (79, 60) 9 px is not."""
    from dataclasses import replace

    from tracker.identity import gap

    assert gap((3.0, 4.0), [(0.0, 0.0), (10.0, 10.0)]) == pytest.approx(5.0)
    assert gap((3.0, 4.0), []) == float("inf")
    tr = Tracker(Params.preset("identity"))
    e = replace(_entry_at(80.0, 60.0, t=1.0), rect=(70, 50, 90, 70))

    inside = np.ones((17, 17), np.float32)  # eq. 5's minimum inside: the place alone decides
    inside[8, 9] = 0.01

    def out(point, t) -> bool:
        refused = tr._stale_refusals([e], [point], {(0, 0): inside}, HeadState(), t, 160, 120)
        return (0, 0) in refused

    assert not out((92.0, 69.0), 1.3) and out((93.0, 69.0), 1.3)
    assert not out((93.0, 69.0), 1.2)
    tr.state.tracked_id, tr._still_at = e.id, (70.0, 60.0)
    assert out((92.0, 69.0), 1.3) and out((81.0, 60.0), 1.3) and not out((79.0, 60.0), 1.3)
    tr.params = Params()
    assert tr.params.position_gate == 0.0 and Params.preset("paper").position_gate == 0.0
    assert not out((150.0, 100.0), 1.3)


def test_a_stale_entry_is_refused_a_segment_its_pattern_is_not_found_for() -> None:
    """``position_gate`` on: an entry stale at 1.3 s (seen at 1.0 s at (80, 60)) is refused a
    segment 5 px off whose SSD/SSP minimum lies on the search area's border (the pattern may
    lie beyond it) and one 20 px off (out of place), not one 5 px off with an inside
    minimum; fresh (at 1.2 s) none is refused; with the gate off (the defaults) none is."""
    from dataclasses import replace

    tr = Tracker(Params.preset("identity"))
    e = replace(_entry_at(80.0, 60.0, t=1.0), rect=(70, 50, 90, 70))
    inside = np.ones((17, 17), np.float32)
    inside[8, 9] = 0.01
    border = np.ones((17, 17), np.float32)
    border[8, 16] = 0.01
    cents = [(85.0, 60.0), (85.0, 60.0), (100.0, 60.0)]
    surfaces = {(0, 0): inside, (0, 1): border, (0, 2): inside}

    def refused(t, params=None) -> frozenset:
        if params is not None:
            tr.params = params
        return tr._stale_refusals([e], cents, surfaces, HeadState(), t, 160, 120)

    assert refused(1.3) == {(0, 1), (0, 2)}
    assert refused(1.2) == frozenset()
    assert refused(1.3, Params()) == frozenset()


def test_a_held_target_follows_its_still_pattern_hand_computed() -> None:
    """``still_follow``: the held entry seen at (50, 40) at 1.0 s, box (45, 35)-(55, 45),
    tracked then, is found still at (53, 41) at 1.5 s with the head still, its pattern moving
    at (6, 2) px/s: centroid (53, 41), box shifted by (3, 1), velocity (6, 2) (also its last
    pattern velocity), seen at 1.5 s and still the pursued target (tracked at 1.5 s), last
    measured at 1.0 s. Found again at (54, 41) at 2.0 s: still measured at 1.0 s."""
    from dataclasses import replace

    from tracker.dynamic_list import measured_at
    from tracker.identity import follow_still, pursued_when_lost

    e = replace(_entry_at(50.0, 40.0, t=1.0), rect=(45, 35, 55, 45), velocity=(20.0, 0.0))
    e.tracked_t = 1.0
    follow_still(e, (53.0, 41.0), (6.0, 2.0), None, HeadState(), 1.5)
    assert e.centroid == (53.0, 41.0) and e.rect == (48, 36, 58, 46)
    assert e.velocity == (6.0, 2.0) and e.pattern_history[-1] == e.velocity
    assert e.t == 1.5 and measured_at(e) == 1.0
    assert e.tracked_t == 1.5 and pursued_when_lost(e)
    follow_still(e, (54.0, 41.0), (2.0, 0.0), None, HeadState(), 2.0)
    assert e.rect == (49, 36, 59, 46) and measured_at(e) == 1.0
    other = replace(_entry_at(50.0, 40.0, t=1.0), rect=(45, 35, 55, 45))  # never tracked
    follow_still(other, (53.0, 41.0), (6.0, 2.0), None, HeadState(), 1.5)
    assert other.tracked_t is None and not pursued_when_lost(other)


def test_a_still_find_faster_than_the_limit_is_none_hand_computed() -> None:
    """``still_follow_speed`` 30 px/s: 1 px in 0.04 s (25 px/s) is a find, 2 px (50 px/s)
    is not, and 0 sets no limit; an interval under 1 ms counts as 1 ms."""
    from tracker.identity import moved_too_fast, still_velocity

    slow = still_velocity((51.0, 40.0), (50.0, 40.0), 0.04)
    fast = still_velocity((52.0, 40.0), (50.0, 40.0), 0.04)
    assert slow == pytest.approx((25.0, 0.0)) and fast == pytest.approx((50.0, 0.0))
    assert not moved_too_fast(slow, 30.0) and moved_too_fast(fast, 30.0)
    assert not moved_too_fast(fast, 0.0)
    assert still_velocity((50.0, 43.0), (50.0, 40.0), 0.0) == pytest.approx((0.0, 3000.0))


def test_the_anchor_is_the_last_whole_measurement_hand_computed() -> None:
    """An entry of recent size 100 px continued by a segment of 60 px (>= half of 100) takes
    that segment's pattern and place as its anchor; by one of 40 px it keeps the anchor it
    had."""
    from dataclasses import replace

    from tracker.dynamic_list import Anchor, Measured, anchor_of

    old = replace(_entry_at(50.0, 40.0, t=1.0), size_ref=100.0)
    kept = Anchor(
        search=np.zeros((21, 21), np.float32), place=(50.0, 40.0), head=HeadState(), t=1.0
    )
    old.anchor = kept
    search = _texture(9, (21, 21), 0, 255).astype(np.float32)

    def measured(npix: int) -> Measured:
        return Measured(
            centroid=(52.0, 40.0), npix=npix, density=1.0, rect=(45, 35, 59, 45),
            search=search, disparity=None,
        )  # fmt: skip

    whole = anchor_of(old, measured(60), 100.0, HeadState(), 1.0)
    assert whole is not kept and whole.place == (52.0, 40.0) and whole.search is search
    assert anchor_of(old, measured(40), 100.0, HeadState(), 1.0) is kept


def test_the_still_hold_follows_its_anchor_below_the_speed_limit() -> None:
    """The tracked entry's anchor is its pattern about (40, 30) at 1.0 s. The image moved
    1 px right at 1.1 s (10 px/s): found at (41, 30), and the anchor follows it there. Then
    3 px more at 1.15 s (60 px/s, over ``still_follow_speed`` 30): no find, the anchor stays.
    Without ``still_follow`` the entry's own pattern is found 4 px off at 1.15 s."""
    from dataclasses import replace

    from tracker.correspondence import extract_window, pad_for_patterns
    from tracker.dynamic_list import Anchor

    img = _texture(7, (120, 160), 0, 255)
    pad = 21 // 2 + 1
    search = extract_window(pad_for_patterns(img, 21), (40.0, 30.0), 21, pad).copy()
    params = Params.preset("identity")
    assert params.still_follow and params.still_follow_speed == 30.0

    def tracker(p: Params) -> Tracker:
        tr = Tracker(p)
        e = replace(_entry_at(40.0, 30.0, t=1.0), search=search)
        e.anchor = Anchor(search=search, place=(40.0, 30.0), head=HeadState(), t=1.0)
        tr.state.entries, tr.state.tracked_id = [e], 1
        return tr

    def still_at(tr: Tracker, shift: int, t: float):
        padded = pad_for_patterns(np.roll(img, shift, axis=1), 21)
        return tr._tracked_still_at(padded, HeadState(), t, 160, 120)

    tr = tracker(params)
    assert still_at(tr, 1, 1.1) == pytest.approx((41.0, 30.0), abs=0.5)
    anchor = tr.state.entries[0].anchor
    assert anchor.place == pytest.approx((41.0, 30.0), abs=0.5) and anchor.t == 1.1
    assert still_at(tr, 4, 1.15) is None
    assert tr.state.entries[0].anchor is anchor
    unlimited = tracker(params.replace(still_follow_speed=0.0))  # the limit refused it
    assert still_at(unlimited, 4, 1.15) == pytest.approx((44.0, 30.0), abs=0.5)
    plain = tracker(params.replace(still_follow=False))
    assert still_at(plain, 4, 1.15) == pytest.approx((44.0, 30.0), abs=0.5)
    # the hold ends ``still_hold_s`` (1.5 s) after the last measurement, not after the find
    late = tracker(params)
    late.state.entries[0].t = 2.5  # followed until 2.5 s
    assert still_at(late, 0, 2.55) == pytest.approx((40.0, 30.0), abs=0.5)
    late.state.entries[0].measured_t = 1.0  # measured at 1.0 s: 1.55 s ago
    assert still_at(late, 0, 2.55) is None
