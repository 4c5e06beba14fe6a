"""Target identity beyond the paper: association by overlap and a memory of lost targets.

The paper keeps only the latest pair of images (section 2.5): a target that eq. 5 does not
match in the present pair is deleted, and when it is seen again it is a new target with a
new identity (its experiment B gave 23 ids to two objects). On the simulator at 25 frames/s
this gave two objects 57 ids in a minute (scenario B) and one walker 176 (scenario C). Two
rules keep one object one id, as multi-object trackers do (SORT's association by overlap and
``max_age``, ByteTrack's lost buffer, norfair's re-identification by appearance):

**Association by overlap** (``overlap_association``). An entry of the previous pair that eq. 5
left without a partner is continued by the present segment that overlaps its predicted box
most (its rectangle carried by the head's rotation and its own velocity,
:func:`tracker.correspondence.predicted_rect`), each segment and each entry once, the largest
overlaps first. ``overlap_continuation`` did this for the tracked target only.

**Merge guard** (``merge_guard``, in the ``identity`` preset). When two targets meet, their
segments merge, and ``overlap_continuation`` gave the merged segment to the tracked target
(it lies over its predicted box), even when eq. 5 had paired it with the other: in scenario B
the tracked id then moved onto the other object and the head with it. With the guard the
tracked target does not take a segment that holds the predicted centroid of another listed
entry at least as large as it, nearer the segment's centroid than its own (a smaller entry
there is taken for a piece of it, as before); it is held, and lost if the merge lasts.
Scenario B, 60 s, seed 1, ``identity``: identity switches 5 -> 4, ids a minute 5.5 -> 5.0,
spurious reorientations 1 -> 0, lock-on 96.9/96.7 -> 97.5/96.6 %; A, C, D unchanged. In
``25fps`` it cost A 0.5 points of lock-on and a spurious reorientation, and D 0.8 points:
it is not a default.

**Remnants** (``remnant_ratio``, 0.25 in the ``identity`` preset; 0, off, in the defaults
and ``preset paper``). A well pursued target fades from the stabilised difference (eq. 1 sees
only its slip), and where an object stops (a sine path's turning point) it has no moving
pixel at all; what is left are 1-6 px remnants, often on another object that overlaps it in
the image, and eq. 5 paired them with the tracked target: in scenario B (seed 1, 16.4-17.2 s)
the tracked id went to 2-6 px pieces of the other object, every one a catch-up saccade to a
new place, for 0.8 s, and five of its eight identity switches were such remnants. A segment
under ``remnant_ratio`` of the tracked target's recent size (the peak of its #pix, decaying
with a 1-s time constant, :func:`tracker.dynamic_list.recent_size`) does not continue it,
by eq. 5 or by overlap; while it has no partner, one that nothing else continues and that
meets its predicted box grown by ``fragment_gap`` is a remnant of it, no target of its own,
and while one is seen the tracked target is held (the head pursues it at its velocity,
``held_pursuit``) without counting against ``hold_frames``, for at most ``remnant_hold_s``
(1.5 s) after it was last measured, then ``hold_frames`` more at most.

**Re-identification at confirmation** (``reid_on_confirm``, in the ``identity`` preset). A
lost entry is looked for when a present target is first seen, and that first view is often a
sliver of the object (it enters the view, it starts to move) whose size or pattern does not
match; it then becomes a provisional entry and, 12 occurrences on, a new id. With the option
a provisional entry is also re-identified, from its present view, when it is confirmed, and
takes the lost entry's id, first frame and occurrences (:func:`reclaimed`). By depth, the
continued targets it is told apart from are the others (its own disparity is not among them).

**The held target pursued** (``held_pursuit``, :mod:`tracker.fixation`; on by default, off
in ``preset paper``). While the tracked target is held unseen the head kept its last
command; after a catch-up saccade that is the saccade's velocity, which closes an error in q
frames and then overshoots: in scenario B (seed 3, 44.4-45.2 s) it carried the head 25 px
off a still object and back, and the remnants then seen lay on the other object. With the
option the head moves at the held target's own angular velocity (its grey pattern's), both
cameras alike.

Scenario B (25 frames/s, 60 s, ``identity``), mean over seeds 1-6, ids per object a minute /
identity switches / spurious reorientations / lock-on dominant: before these rules 3.42 /
8.2 / 0.8 / 95.6 %; with remnants 3.67 / 4.5 / 0.3 / 97.1 %; with re-identification at
confirmation and ``reid_depth`` 2.5 px instead of 1 (the carried disparities of the same
object differed by 1.4-2.0 px, those of the other object by 5 px and more) 2.75 / 4.0 / 0.5
/ 97.4 %; with the held target pursued 2.92 / 3.2 / 0.3 / 98.7 %, and also through frames
with no moving pixel (the default since) 2.75 / 4.5 / 0.8 / 98.8 %. Over seeds 1-12: 2.67 /
4.17 / 0.75 / 98.7 % against 3.50 / 6.75 / 0.75 / 95.7 % before these rules (the no-motion
pursuit's 3.2 -> 4.5 switches over seeds 1-6 is within the seeds' spread: 2-9 a run). Seed
1: 3 ids per object (3 and 3), 2 switches (44.8 and 45.3 s: segments mixing both objects
where they overlap in the image, both nearly still), lock-on 99.9 / 100.0 %, against 3.5 ids
a minute, 8 switches and 97.7 / 97.9 % before. Tried and left out (worse over the six
seeds): a held tracked target continued only by a segment over its predicted box (3.3 -> 3.7
switches, against the merge guard's provisional variant below; centred in it, 3.2 -> 3.7
switches and 0.3 -> 2.7 spurious reorientations against the held pursuit's stage), the merge
guard counting provisional entries and applied to eq. 5's pairs too (ids 2.75 -> 3.17 a
minute), and resuming a lost tracked target without a ballistic motion (no change: the
tracked target is rarely lost). The switches left cannot be told apart by depth: the mixed
segments' disparities are void.

**Position gate and still hold** (``position_gate`` 15 px at 160 px wide, scaled with the
width, ``position_gate_after_s`` 0.25 s, ``still_hold_s`` 1.5 s and
``merge_guard_provisional``, all in the ``identity`` preset; off in the defaults and
``preset paper``). Where scenario B's objects cross (44-46 s and 52-53 s, with every seed:
the paths do not depend on it), the tracked object stops at its sine path's turning point
and has no moving pixel for 0.3-0.9 s; its entry is then stale, and eq. 5 paired it with a
segment of the other object 14-68 px from where it stood (its grey pattern found in the
entry's old search area, the SSD/SSP minimum often on the area's border; seed 1, 45.20 s:
23.6 px, unseen 0.76 s), and the head went there: the first identity switch of 13 of the 14
such crossings (seeds 1-12), the switch back followed. Three rules:

- an entry unmeasured for over ``position_gate_after_s`` is continued (by eq. 5, by overlap
  or by overlap association) only by a segment within ``position_gate`` of where it is
  expected: where it was, carried by the head's rotation, or where its motion takes it
  (:func:`gap`; the stale pairs of the same object lay 0-18 px from the nearer, one at
  53 px), and whose pattern eq. 5 finds inside the entry's search area (an SSD/SSP minimum
  on the area's border may lie beyond it: the first switches left by the gate, 0.8-1.0 s
  after the object stopped, as the objects neared in the image, had theirs there);
- the tracked target's grey pattern found still in place in the present image
  (:func:`found_in_place`, within ``still_hold_s`` of its last measurement) holds it
  without counting the frame, so that a stopped object is not lost and re-acquired (a
  spurious reorientation by the truth's count), and the gate is measured from where the
  pattern lies, a measured place, with ``still_gate`` (10 px in the preset);
- the merge guard counts provisional entries too: at the second crossing (52.7 s) the other
  object was one still unconfirmed, and the merged segment went to the tracked id.

Scenario B, seeds 1-12 (``otelo run --scenario B --preset identity --duration 60 --seeds
1-12``), switches / spurious reorientations / ids per object a minute / lock-on dominant:
3.92 / 0.42 / 2.63 / 99.0 % without these rules, 3.33 / 0.00 / 2.75 / 98.7 % with them but
the border test and ``still_gate``, 1.92 / 0.00 / 2.50 / 99.0 % with the border test, 1.17 /
0.17 / 2.46 / 98.9 % with both (seeds 13-24: 3.08 / 0.08 / 3.13 / 98.3 % without
``still_gate``, 2.58 / 0.00 / 3.04 / 98.6 % with it). Seed 1 has no switch without
``still_gate`` and one with it (34.8 s, a pair 0.24 s old, not yet stale); it is kept for the
mean over 24 seeds (2.50 -> 1.88 switches a run), not for one seed. C and D (seeds 1-12) are
unchanged, A has 1.17 ids a minute and 0.17 spurious reorientations against 1.00 and 0 (one
seed of twelve re-acquired its object once). On real walkers the gate costs head motion
and tracked frames: over ``vtest.avi`` frames 0-399 (``otelo run --source
"virtual:.../vtest.avi?scale=2" --frames 400 --preset identity``) 10.5 reorientations a
minute against 6.0, the centroid on a person in 88.9 % of the tracked frames against 85.9 %,
frames holding a false target 2.9 % against 9.0 %, tracked in 72.5 % of the frames with
people against 79.8 % (at 10 frames/s an entry is stale after 3 unmeasured frames, and a
walker's pieces often are). Tried and left out: the gate applied to fresh
entries too while the tracked pattern is found in place (B 2.42 switches, but 0.75
spurious, and C 1.92 ids a minute and 0.83 spurious against 1.00 and 0: a walker's segments
spread wider than 15 px about its torso's pattern), the gate alone (2.67 / 1.08: a stopped
object was lost and re-acquired; at 20 px 3.08 / 0.83), and eq. 5's minimum required inside
the search area for every entry, without the gate (4.08 switches: the overlap continuation
took the refused segment), and ``position_gate_after_s`` 0.12 s (B 1.58-2.17
switches but 0.58-0.92 spurious; C 1.50-1.75 ids a minute against 1.00).

**A still hold that follows its target** (``still_follow``, ``still_follow_speed`` 30 px/s at
160 px wide, scaled with the width; in the ``identity`` preset, off in the defaults and
``preset paper``). The switches the rules above leave happen where B's tracked object stops
at a turning point of its path beside the other: the still hold looked for the pattern of
the entry's *last* measurement where the entry last was, and that measurement was often a
piece of the stopping object, or a segment it shared with the other one. With the option
the pattern looked for is that of its last *whole* measurement (an
:class:`~tracker.dynamic_list.Anchor`: a segment of at least
:data:`~tracker.dynamic_list.WHOLE_SHARE` of its recent size), about the place it was last
found, frame after frame; a find that moved faster than ``still_follow_speed`` is none (a
stopping object creeps; the neighbour's texture jumps); and the held target (its centroid,
box, and the pattern's velocity since it was last found, :func:`follow_still`) moves with
the find, its last measurement's time kept for the hold's length and the position gate.
Scenario B (``otelo run --scenario B --preset identity --duration 60 --seeds N-M``), ids per
object a minute / switches / clear switches / spurious reorientations / lock-on dominant,
without -> with: seeds 1-48 2.78 / 2.12 / 1.00 / 0.12 / 98.7 % -> 3.21 / 1.44 / 0.54 / 0.42 /
99.6 %; seeds 49-96 (not used to choose it) 2.92 / 2.19 / 1.31 / 0.31 / 98.9 % -> 3.10 /
1.17 / 0.42 / 0.31 / 99.5 %; seed 1 (``--seed 1``) 3.0 ids a minute, 1 switch (34.8 s), 0
spurious, 99.7 / 99.7 % -> 2.5, 0, 0, 100.0 / 100.0 %. A (seed 1) goes from 99.9 / 99.9 to
100.0 / 100.0 %, C and D are unchanged. It trades clear switches for a few more ids. Over
``vtest.avi`` (frames 0-399) one rendering is no measure: the six renderings ``scale=2``,
``1.7``, ``2.5``, ``2&lens_blur=1.0``, ``2.2&lens_blur=0.5`` and ``1.8&lens_blur=0.8`` move
the centroid-on-a-person share between 75 and 89 % with one code. Their means (centroid on a
person, fixation on one, reorientations a minute, false-target frames, tracked) without ->
with: 84.4 / 86.2 / 7.50 / 7.3 / 77.5 -> 84.7 / 85.3 / 6.25 / 8.0 / 77.4 %; on ``scale=2``
alone 88.9 -> 84.5 % of the tracked frames on a person. A first version took the held
target's velocity from its last segment's centroid, often a piece's, instead of from the
pattern's last place (B seeds 1-48 3.05 / 1.46 / 0.54 / 0.27, seeds 49-96 3.04 / 1.54 /
0.35 / 0.40, seed 1 3.0 ids, no switch, 1 spurious; vtest 82.0 / 83.6 / 6.25 / 8.2 / 79.9,
``scale=2`` 79.8 %). Keeping a followed target the pursued one (``tracked_t``) changes
nothing measurable. Also measured on that first version, not kept: a find also required to
correlate (zero-mean normalised) at 0.8 or more with the pattern (vtest 83.1 / 86.1 / 6.75 /
8.4 / 79.5 %, B seeds 1-48 3.15 / 1.48 / 0.62 / 0.42).

**Memory** (``memory_s``). An entry without a partner is not deleted but kept as *lost* for
``memory_s`` seconds (at most :data:`MAX_LOST` of them, the most recently seen kept), with what
identifies it: its grey pattern (the P x Q search area of eq. 4), its size (#pix), its
disparity and its place, predicted in the present image from the head's rotation since it was
last seen (a direction in the head frame does not change when the head turns) and its own
velocity. A present target that neither eq. 5 nor overlap continues takes back the id of the
lost entry that (:func:`reidentify`):

- is predicted within ``reid_radius`` px (plus a quarter of its predicted travel, since a
  velocity is not known exactly) of the target's centroid,
- matches its pattern: SSD/SSP of eq. 4 at most ``reid_match``,
- has a size within a factor ``reid_size_ratio`` of it,
- and, when both disparities are known, one within ``reid_disparity`` px,

the best pattern match of those first. An entry lost while it was the tracked target
(:func:`pursued_when_lost`) is predicted where the head's velocity then would have carried
it (the head pursued it: a well pursued target fades from the stabilised difference and is
lost while it still moves), and its size is not compared (its last one is a remnant). That rate
is the median of the head's last three readings while the target was seen
(:meth:`tracker.dynamic_list.Entry.head_rate`): a pursued target is often lost in a catch-up
saccade, and the saccade's rate carried such a prediction 50 px off in half a second (scenario
B, seed 3). So such an entry may also lie up to ``reid_speed`` px/s (75: half the speed gate's
bound; the simulator's continued pairs move at 25-80 px/s, median) from where it was last seen,
carried by the rotation alone, for at most :data:`REID_SPEED_HORIZON_S` of its absence (all of
it for the attended target: the operator's object is looked for anywhere in the view; with a
1-s horizon for it too, scenario B seed 5 released its request at 7.0 s). Before these two
rules an attend request on scenario B (``identity``, attended at 2.04 s) was released at 13.7,
13.5 and 7.0 s with seeds 3-5, while its object was in view under a new id.

The entry comes back with its id, its first frame and
time (the timer term of eq. 11 goes on counting: a target seen before is not new) and its
occurrences (the occurrence rule of section 2.5 does not make the head wait for it again).

**Re-identification by depth** (``reid_depth``, px; 2.5 in the ``identity`` preset, 0 off).
A target that left the view for seconds, or moved along a curved path, is not where its last
velocity predicts it (scenario B's objects follow sine paths: 94-120 px off after 6 s). If
:func:`reidentify` finds no lost entry for a present target, the lost entry whose disparity,
carried to the present vergence, agrees with the target's within ``reid_depth`` px is it,
provided it is the only such entry and continued targets lie at other disparities, none at
that one (:func:`reidentify_by_depth`): where everything lies at one depth (a flat scene, a
virtual head over footage), or nothing else is seen, depth says nothing, and nothing is
re-identified so. With ``memory_s`` 15 s
instead of 4 (the preset), scenario B (25 frames/s, 60 s) gives the second object 4, 4 and 3
ids with seeds 1-3 instead of 6, 6 and 3; A, C and D are unchanged.

**Attend memory** (``attend_memory_s``, 4 s; 0 in ``preset paper``). An operator's attend
request lasts while its target is listed or lost (:meth:`tracker.Tracker.attend`), so with
``memory_s = 0`` (the defaults) it ended with the target's first loss: on scenario B (25
frames/s, attended at 2.04 s) within 1.4-22 s with seeds 1-5. The attended target alone is
remembered at least ``attend_memory_s``, whatever ``memory_s``, and re-identified as above.

**Fragments** (``absorb_fragments``): a new segment touching a continued target is a piece
of it, no target of its own (:func:`fragments_of`).

**Speed gate** (``speed_gate``, px/s at 160 px wide, scaled with the width). Eq. 5 compares
the present pattern R_2 with *every* entry's search area, wherever the target lies now: on a
smooth texture a small segment far away can match an entry's area well enough, and the
entry jumps to it (in scenario B the tracked id went 58 px to a 16-pixel piece of the other
object in one frame). Such a pairing is refused when the grey pattern would have moved
faster than the gate since the entry was seen (:func:`too_fast`: where the SSD/SSP minimum
puts the pattern then, carried by the head's rotation, against where it is now; the
pattern's speed of section 2.3). Continued pairs on the simulator move at 25-80 px/s (median)
and 57-344 px/s (95th percentile) by scenario. The gate is on by default at 150 px/s (6 px a
frame at 25 frames/s, 15 at 10; off in ``preset paper``): over ``vtest.avi`` the tracked id
of a walker went to 1-16 pixel segments anywhere in its search area, and the head followed
(centroid on a person 54 % of the tracked frames without the gate, 83 % with it and the
reach of :mod:`tracker.reach`).

**Confirmation** (``confirm_occurrences``). A new entry has a provisional (negative) id and
is not in a frame's targets until its ``confirm_occurrences``-th occurrence; then it gets the
next id. SORT lists a track only after ``min_hits`` so. At 25 frames/s most new entries live
a few frames: a flicker at the image border after a saccade, a piece of a walker. Set to the
occurrence rule's ``min_occurrences`` (12 in the preset) nothing the head does changes: a
provisional entry is in the list (its pixels weigh in eq. 11's normalisers) but is never
selected, and it is not remembered as lost.

Measured (``otelo run --scenario X --fps 25 --duration 60 --seed 1``, ``--preset 25fps``,
the paper's identity rule, against ``--preset identity``: these rules, ``fragment_gap``
10 px instead of 4 and ``confirm_occurrences`` 12; both with the default speed gate), ids
per true object a minute, identity switches, truth lock-on dominant / non-dominant, spurious
reorientations:

======== ================================= =================================
scenario ``25fps``                           ``identity``
======== ================================= =================================
A        24.0, 0, 97.7 / 97.3 %, 0           1.0, 0, 97.8 / 97.4 %, 0
B        31.0, 6, 96.8 / 95.8 %, 1           5.5, 5, 96.9 / 95.8 %, 1
C        37.0, 0, 91.4 / 90.8 %, 0           1.0, 0, 91.4 / 90.8 %, 0
D        47.5, 1, 87.5 / 86.9 %, 0           1.0, 0, 87.3 / 86.4 %, 0
======== ================================= =================================

Before the reach rule, the switch margin, the rate presets' timer per second and the
registration's exclusion of the last movers the table read A
14.0 / 2.0 ids a minute, B 22.5 (28 switches) / 4.5 (7), C 42.0 / 1.0, D 48.5 (15) / 1.0.
Without the speed gate B had 6.0 ids a minute and 28 switches and D 2.0 and 2. With seeds 2
and 3 the gate takes D from 2.5 and 1.5 ids a minute (14 and 2 switches) to 1.0 and 1.0 (0
and 0), and B's switches from 10 and 15 to 16 and 10 (4-5 ids a minute either way). B falls
short of the 3 ids a minute that a researcher's per-target table needs: its new ids are
born where the two objects cross, their segments merge and split and a piece of one
continues the other's id. With the fragment gap at 4 px and no
confirmation the rules gave B 20.0 ids a minute and 2 spurious reorientations. They are off
by default and in ``preset paper`` (``memory_s = 0``: a target without a partner is deleted).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from .attention import pieces_of
from .correspondence import (
    Rect,
    carried,
    match_offset,
    minimum_on_border,
    ssd_ssp_surface,
    stabilised_velocity,
)
from .dynamic_list import MAX_LOST, Entry, Measured, listed, remember
from .types import HeadState, Target

__all__ = [
    "MAX_LOST",
    "REID_SPEED_HORIZON_S",
    "forget",
    "remember",
    "reidentify",
    "reidentify_by_depth",
    "overlap_pairs",
    "returned",
    "reclaimed",
    "fragments_of",
    "target_index",
    "listed_index",
    "too_fast",
    "follow_still",
    "moved_too_fast",
    "still_velocity",
    "gap",
    "found_in_place",
    "pursued_when_lost",
]

REID_SPEED_HORIZON_S = 1.0
"""The ``reid_speed`` gate grows for this long after a pursued target is lost, then stays
(not for an attended one): at 75 px/s it would cover a 160-px image after 2.5 s, and any new
target anywhere would match a target lost while pursued."""

Predict = Callable[[Entry], tuple[float, float]]
"""Where an entry's centroid lies in the present image (rotation and own velocity)."""


def forget(
    lost: list[Entry],
    t: float,
    memory_s: float,
    keep: int | None = None,
    keep_s: float = 0.0,
) -> list[Entry]:
    """The lost entries seen less than ``memory_s`` seconds before ``t``; the one with id
    ``keep`` (an attended target) less than ``max(memory_s, keep_s)``."""
    longest = max(memory_s, keep_s)
    return [e for e in lost if t - e.t < (longest if e.id == keep else memory_s)]


def overlap_pairs(
    predicted: dict[int, Rect],
    rects: list[Rect],
    free: list[int],
    allowed: Callable[[int, int], bool] | None = None,
) -> list[tuple[int, int]]:
    """Pairs ``(entry, segment)`` by overlap of predicted boxes and segment rectangles.

    Parameters
    ----------
    predicted : dict
        Entry index -> its predicted rectangle in the present image.
    rects : list
        Every present segment's rectangle ``(x0, y0, x1, y1)``, inclusive.
    free : list of int
        Segments not yet continued.
    allowed : callable, optional
        ``allowed(a, b)``: whether entry ``a`` may be continued by segment ``b`` at all.

    Returns
    -------
    list of (a, b)
        Greedy by intersection area, largest first; every entry and segment at most once;
        pairs without overlap are not made.
    """
    scored = []
    for a, (px0, py0, px1, py1) in predicted.items():
        for b in free:
            if allowed is not None and not allowed(a, b):
                continue
            x0, y0, x1, y1 = rects[b]
            iw = min(px1, x1) - max(px0, x0) + 1.0
            ih = min(py1, y1) - max(py0, y0) + 1.0
            if iw > 0 and ih > 0:
                scored.append((-(iw * ih), a, b))
    scored.sort()
    used_a: set[int] = set()
    used_b: set[int] = set()
    out = []
    for _, a, b in scored:
        if a in used_a or b in used_b:
            continue
        used_a.add(a)
        used_b.add(b)
        out.append((a, b))
    return out


def reidentify(
    lost: list[Entry],
    now: Measured,
    pattern: np.ndarray,
    predict: Predict,
    *,
    radius: float,
    match: float,
    size_ratio: float,
    disparity: float,
    t: float,
    seen: Predict | None = None,
    speed: float = 0.0,
    attended: int | None = None,
) -> int | None:
    """Index in ``lost`` of the entry that the present target ``now`` is (module
    docstring), or None.

    ``pattern`` is the target's R_2 pattern about its centroid (eq. 4), ``predict(e)`` the
    lost entry's centroid predicted in the present image, ``t`` the present time;
    ``seen(e)`` where it was last seen, carried by the head's rotation only, and ``speed``
    (px/s) how fast a target lost while pursued may have moved from there (module
    docstring): for :data:`REID_SPEED_HORIZON_S` of its absence, or all of it for the
    ``attended`` id (a top-down request looks for its object anywhere in the view).
    """
    best, best_ssd = None, math.inf
    for i, e in enumerate(lost):
        horizon = math.inf if e.id == attended else REID_SPEED_HORIZON_S
        if not _near(e, now.centroid, predict, seen, radius, speed, t, horizon):
            continue
        if not pursued_when_lost(e) and not _similar_size(e.npix, now.npix, size_ratio):
            continue
        d_now = now.disparity[0] if now.disparity is not None else None
        d_then = e.disparity if e.disparity is not None else e.last_disparity
        if d_now is not None and d_then is not None and abs(d_now - d_then) > disparity:
            continue
        ssd = float(ssd_ssp_surface(pattern, e.search).min())
        if ssd <= match and ssd < best_ssd:
            best, best_ssd = i, ssd
    return best


def reidentify_by_depth(
    lost: list[Entry],
    now: Measured,
    pattern: np.ndarray,
    *,
    vergence: float,
    f_u: float,
    present: Sequence[float],
    tolerance: float,
    match: float,
    size_ratio: float,
) -> int | None:
    """Index in ``lost`` of the one entry the present target ``now`` is by its depth, where
    :func:`reidentify` found none (``reid_depth``; module docstring), or None.

    A lost entry's last disparity is carried to the present relative vergence ``vergence``
    (rad): ``d - f_u (vergence - vergence then)``, as a stale disparity is
    (:func:`tracker.fixation.stale_turn`). It is a candidate when that agrees with ``now``'s
    disparity within ``tolerance`` px while continued targets (``present``, one at least)
    lie at other disparities (the depth sets it apart in this scene), its pattern matches
    (SSD/SSP ``<= match``) and its size agrees (not compared for a target lost while
    pursued). Only a sole candidate is returned.
    """
    if tolerance <= 0.0 or now.disparity is None:
        return None
    d_now = now.disparity[0]
    if not present or any(abs(d - d_now) <= tolerance for d in present):
        return None  # no continued target at another depth: depth tells nothing here
    found = []
    for i, e in enumerate(lost):
        carried_d = carried_disparity(e, vergence, f_u)
        if carried_d is None or abs(carried_d - d_now) > tolerance:
            continue
        if not pursued_when_lost(e) and not _similar_size(e.npix, now.npix, size_ratio):
            continue
        if float(ssd_ssp_surface(pattern, e.search).min()) <= match:
            found.append(i)
    return found[0] if len(found) == 1 else None


def _near(
    e: Entry,
    c: tuple[float, float],
    predict: Predict,
    seen: Predict | None,
    radius: float,
    speed: float,
    t: float,
    horizon: float,
) -> bool:
    """Whether ``c`` lies where the lost entry ``e`` may be now (:func:`reidentify`):
    ``speed`` px/s from where it was seen, for ``horizon`` s of its absence at most."""
    dt = max(t - e.t, 0.0)
    px, py = predict(e)
    travel = math.hypot(*e.slip_velocity()) * dt
    if math.hypot(c[0] - px, c[1] - py) <= radius + 0.25 * travel:
        return True
    if seen is None or speed <= 0.0 or not pursued_when_lost(e):
        return False
    sx, sy = seen(e)
    return math.hypot(c[0] - sx, c[1] - sy) <= radius + speed * min(dt, horizon)


def pursued_when_lost(e: Entry) -> bool:
    """Whether ``e`` was the tracked target when last seen: the head pursued it, so its
    world motion is the head's velocity then (plus its slip), and its last size is what a
    well pursued target leaves in the stabilised difference, a remnant (eq. 1 sees only its
    slip), which says nothing of its size."""
    return e.tracked_t is not None and e.tracked_t >= e.t


def _similar_size(a: int, b: int, ratio: float) -> bool:
    lo, hi = min(a, b), max(a, b)
    return lo > 0 and hi <= ratio * lo


def returned(old: Entry, fresh: Entry) -> Entry:
    """A re-identified entry: ``fresh`` (a new entry of the present pair, :func:`started`)
    with ``old``'s id, first frame and time, occurrences (one more), velocities and head
    rates."""
    return replace(
        fresh,
        id=old.id,
        birth_frame=old.birth_frame,
        birth_t=old.birth_t,
        occurrences=old.occurrences + 1,
        velocity=old.slip_velocity(),
        pattern_history=list(old.pattern_history),
        head_rates=[*old.head_rates[-2:], *fresh.head_rates],
        tracked_t=old.tracked_t,
        **_last_valid_disparity(fresh, old),
    )


def reclaimed(old: Entry, confirmed: Entry) -> Entry:
    """A provisional entry re-identified as it is confirmed (``reid_on_confirm``): itself,
    with ``old``'s id, first frame and time, both one's occurrences, ``old``'s last time
    tracked (inhibition of return, a target lost while pursued), and ``old``'s last valid
    disparity when it has none of its own (as :func:`returned`)."""
    return replace(
        confirmed,
        id=old.id,
        birth_frame=old.birth_frame,
        birth_t=old.birth_t,
        occurrences=old.occurrences + confirmed.occurrences,
        tracked_t=old.tracked_t,
        **_last_valid_disparity(confirmed, old),
    )


def _last_valid_disparity(new: Entry, old: Entry) -> dict[str, float | None]:
    """``new``'s last valid disparity and the relative vergence it was measured at, or
    ``old``'s when ``new`` has none (an entry that takes back ``old``'s id)."""
    src = new if new.last_disparity is not None else old
    return {
        "last_disparity": src.last_disparity,
        "last_disparity_vergence": src.last_disparity_vergence,
        "last_disparity_t": src.last_disparity_t,
    }


def fragments_of(
    rects: np.ndarray, partner: dict[int, tuple[int, float]], gap: float
) -> dict[int, int]:
    """Fragments: segments without a partner touching a continued one (``absorb_fragments``).

    A segment that continues no entry and whose rectangle, grown by ``gap`` px, touches the
    rectangle of a segment that continues one is a piece of that target (a limb the
    superclasses did not merge, a part split off under occlusion): it gets no id of its own
    and its moving pixels are the target's. Returns ``{fragment: its target's segment}``
    (the largest touching one).
    """
    out: dict[int, int] = {}
    for b in range(len(rects)):
        if b in partner:
            continue
        continuing = list(partner)
        others = [tuple(int(v) for v in rects[c]) for c in continuing]
        touching = pieces_of(tuple(int(v) for v in rects[b]), others, gap)
        best, best_area = None, -1.0
        for c, touch in zip(continuing, touching, strict=True):
            cx0, cy0, cx1, cy1 = (float(v) for v in rects[c])
            area = (cx1 - cx0 + 1.0) * (cy1 - cy0 + 1.0)
            if touch and area > best_area:
                best, best_area = c, area
        if best is not None:
            out[b] = best
    return out


def gap(point: tuple[float, float], places: Sequence[tuple[float, float]]) -> float:
    """Distance (px) from a segment's centroid ``point`` to the nearest of the ``places``
    where an entry is expected (``position_gate``): +inf when there is none."""
    return min((math.hypot(point[0] - q[0], point[1] - q[1]) for q in places), default=math.inf)


def found_in_place(
    search: np.ndarray, window: np.ndarray, centre: tuple[int, int], pattern_size: int, l_ac: float
) -> tuple[float, float] | None:
    """Where the grey pattern of an entry lies in the present image, if it is still there
    (``still_hold_s``); None if it is not.

    Parameters
    ----------
    search : (P, P) array
        The entry's search area R_1, about its centroid in the image it was last seen in: its
        central ``pattern_size`` square is the entry's own pattern (section 2.3).
    window : (P, P) array
        The present image about ``centre``, the pixel where the entry would lie had it not
        moved (its centroid carried by the head's rotation).
    l_ac : float
        Eq. 5's acceptance threshold on SSD/SSP.

    Returns
    -------
    (x, y) or None
        The SSD/SSP minimum's place in the present image, when it is at most ``l_ac`` and
        inside the window (a minimum on its border may lie beyond: no match).
    """
    q, r = search.shape[0] // 2, pattern_size // 2
    pattern = search[q - r : q + r + 1, q - r : q + r + 1]
    surface = ssd_ssp_surface(pattern, window)
    if float(surface.min()) > l_ac or minimum_on_border(surface):
        return None
    off = match_offset(surface)
    return (centre[0] + off[0], centre[1] + off[1])


MIN_DT = 1e-3
"""Shortest interval (s) a still pattern's speed is taken over (``still_follow``)."""


def follow_still(
    e: Entry,
    place: tuple[float, float],
    velocity: tuple[float, float],
    rotation: np.ndarray | None,
    head: HeadState,
    t: float,
) -> None:
    """Move the held tracked entry ``e`` to ``place``, where its still pattern is found in the
    present image moving at ``velocity`` px/s (``still_follow``), in place.

    Its centroid and box (carried by the head's ``rotation`` since it was seen, then shifted
    as the centroid) move to the find; its velocity is the pattern's (also appended to its
    pattern velocities: from where the pattern was last found, not from the last segment's
    centroid, which may be a piece's), its image is the present one (``head``, ``t``: its
    recent size, its memory when lost and its lost time count from the find), and it stays
    the target the head pursued (``tracked_t``, :func:`pursued_when_lost`) if it was.
    ``measured_t`` keeps when a segment last measured it, for the hold's length and the
    position gate (:func:`tracker.dynamic_list.measured_at`). Its search area stays the one
    measured: the pattern eq. 5 looks for is the target's, not the background's about the
    place.
    """
    c = carried(e.centroid, rotation)
    dx, dy = place[0] - c[0], place[1] - c[1]
    x0, y0, x1, y1 = e.rect
    corner = carried((float(x0), float(y0)), rotation)
    ox = int(round(corner[0] - x0 + dx))
    oy = int(round(corner[1] - y0 + dy))
    if e.measured_t is None:
        e.measured_t = e.t
    if pursued_when_lost(e):
        e.tracked_t = t
    e.pattern_history = [*e.pattern_history[-2:], velocity]
    e.velocity = velocity
    e.centroid = (float(place[0]), float(place[1]))
    e.rect = (x0 + ox, y0 + oy, x1 + ox, y1 + oy)
    e.head = head
    e.t = t


def still_velocity(
    found: tuple[float, float], expected: tuple[float, float], dt: float
) -> tuple[float, float]:
    """The velocity (px/s) of a still pattern ``found`` in the present image ``dt`` s after
    it was last found where it is ``expected`` now (its last place, carried by the head's
    rotation)."""
    return stabilised_velocity(expected, found, None, max(dt, MIN_DT))  # already carried


def moved_too_fast(velocity: tuple[float, float], speed: float) -> bool:
    """Whether a still pattern moved faster than ``speed`` px/s (``still_follow_speed``;
    0: no limit) at ``velocity`` (:func:`still_velocity`): :func:`too_fast`'s test."""
    return speed > 0.0 and too_fast(velocity, speed)


def carried_disparity(e: Entry, vergence: float, f_u: float) -> float | None:
    """``e``'s last valid disparity carried to the present relative vergence.

    Parameters
    ----------
    e : Entry
        The entry (its ``disparity``, else ``last_disparity``, and
        ``last_disparity_vergence``).
    vergence : float
        The present relative vergence (rad, non-dominant less dominant).
    f_u : float
        Focal length (px).

    Returns
    -------
    float or None
        ``d - f_u (vergence - vergence then)`` (px), as a stale disparity is carried
        (:func:`tracker.fixation.stale_turn`); None when it has none.
    """
    d_then = e.disparity if e.disparity is not None else e.last_disparity
    if d_then is None or e.last_disparity_vergence is None:
        return None
    return d_then - f_u * (vergence - e.last_disparity_vergence)


def depth_jumped(
    e: Entry, d_now: float, vergence: float, t: float, f_u: float, disparity_gate: float
) -> bool:
    """Whether a continued entry's new disparity ``d_now`` (px) lies further from its last
    valid one, carried to the present vergence (:func:`carried_disparity`), than its depth
    could have moved since: ``disparity_gate`` px/s times the time since that measurement,
    and never less than over :data:`GATE_MIN_S` (a parabola's half pixel and the carry's
    linear error at a high frame rate are no jump).

    Decision beyond the paper (``disparity_gate``, 0 in ``preset paper``): one wrong match
    turns the non-dominant camera at once by its whole error (eq. 13), and a target's depth
    does not jump between frames. On a flat grey target with a thin border (scenario A,
    25 frames/s) one -52.6 px match against a true 0 took the relative vergence from -5.5 to
    -16.2 degrees; a void disparity keeps the last valid one (:mod:`tracker.fixation`). A
    gated target whose depth did change is measured again once the allowance, growing with
    the time since its last valid disparity, covers the change.

    Parameters
    ----------
    e : Entry
        The entry the present target continues.
    d_now : float
        The present target's disparity (px).
    vergence : float
        The present relative vergence (rad).
    t : float
        The present time (s).
    f_u : float
        Focal length (px).
    disparity_gate : float
        Fastest change of the disparity (px/s; 0: off).

    Returns
    -------
    bool
        True where ``d_now`` is void; False when the gate is off or ``e`` has no valid
        disparity yet.
    """
    if disparity_gate <= 0.0 or e.last_disparity_t is None:
        return False
    carried = carried_disparity(e, vergence, f_u)
    if carried is None:
        return False
    return abs(d_now - carried) > disparity_gate * max(t - e.last_disparity_t, GATE_MIN_S)


GATE_MIN_S = 0.04
"""The least time (s) the disparity gate's allowance is reckoned over: one frame at 25
frames/s (:func:`depth_jumped`)."""


def too_fast(velocity: tuple[float, float], speed_gate: float) -> bool:
    """Whether pairing an entry with a present target (eq. 5) gives its grey pattern a
    ``velocity`` (px/s, :func:`tracker.dynamic_list.pattern_velocity`) over ``speed_gate``."""
    return math.hypot(*velocity) > speed_gate


def listed_index(index: np.ndarray, targets: Sequence[Target]) -> np.ndarray:
    """``index`` (segment -> position in ``targets``, -1: none) as positions among the
    frame's listed targets, those with an id: a provisional entry (negative id) is not
    listed before its ``confirm_occurrences``-th occurrence, and its segments get -1."""
    shown = np.array([listed(tg.id) for tg in targets], bool)
    if shown.all():
        return index
    remap = np.append(np.where(shown, np.cumsum(shown) - 1, -1), -1).astype(np.int32)
    return remap[index]  # -1 picks the appended -1


def target_index(
    n: int, parent: dict[int, int], remnants: frozenset[int] = frozenset()
) -> np.ndarray:
    """Index in the frame's target list of each of ``n`` segments: the kept segments in
    order, a fragment at its target's index (:func:`fragments_of`), a remnant of the held
    tracked target (``remnant_ratio``; it has no segment this frame) at none (-1)."""
    index = np.full(n, -1, np.int32)
    kept = [b for b in range(n) if b not in parent and b not in remnants]
    for i, b in enumerate(kept):
        index[b] = i
    for b, c in parent.items():
        index[b] = index[c]
    return index
