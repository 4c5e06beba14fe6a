"""The tracker's one parameter set: every weight and threshold of SPEC.md, with metadata.

Each field carries its group (the SPEC.md section it belongs to), unit, allowed range and a
one-line description, so that a user interface can build its controls from this module alone
and nothing else holds a copy of a default. The metadata and the checks of a value are
:mod:`tracker.fields`.

Decisions not fixed by the paper (documented here, once):

- Weights of eq. 11 are stored normalised, so that one set of values works at any image size:
  ``a1`` multiplies ``#pix / (W H)`` (paper: a1 = 8 / (160 * 120), stored as 8),
  ``a2`` multiplies ``|veloc| / max_veloc`` (paper: 1 / (3 max_veloc), stored as 1/3),
  ``a5`` multiplies ``disp / W`` (paper: -1/160, stored as -1). At 160 x 120 every weighted
  term equals the paper's.
- The fovea is the central ``fovea_fraction`` of each image side (0.5: 80 x 60 of 160 x 120).
- ``motion_threshold``, ``gradient_threshold`` and ``l_d`` are not given in the paper
  ("a convenient threshold"); the defaults were chosen on the simulated scenarios.
- ``saccade_slip_compensation``: see :mod:`tracker.fixation`.
- Beyond the paper, on by default and off in ``preset paper`` (:data:`PAPER`):
  ``stabilisation = "registered"`` (:mod:`tracker.egomotion`), ``shift_tolerance = 1``
  (:mod:`tracker.motion`; ``edge_tolerance`` is there too, off), ``difference_span = 0.06``
  (the engine: the reference of the difference is at least that old), ``object_gap = 3``
  (:mod:`tracker.objects`), ``fragment_rule`` (:func:`tracker.attention.pieces_of`),
  ``speed_gate`` (eq. 5's pairs: :mod:`tracker.identity`),
  ``switch_margin`` (:func:`tracker.attention.select`), ``learn_reach`` and ``mirror_reach``
  (:mod:`tracker.reach`), ``stale_disparity = "compensated"`` (:mod:`tracker.fixation`),
  ``attend_memory_s = 4`` (:mod:`tracker.identity`), ``object_centroid = "member"``
  (:mod:`tracker.objects`), ``held_pursuit`` (:mod:`tracker.fixation`), the vergence
  bounds ``vergence_bounds`` (``max_convergence``, ``max_divergence``; :mod:`tracker.fixation`),
  the disparity gate ``disparity_gate`` (:func:`tracker.identity.depth_jumped`).
- Beyond the paper and off by default: ``disparity_matcher = "census"`` registers by census
  cost over the whole band (:mod:`tracker.census`) instead of the paper's pyramid;
  ``"semiglobal"`` by semi-global matching of the whole pair and a vote of each point's
  neighbours (:mod:`tracker.semiglobal`).
"""

from __future__ import annotations

import dataclasses
import difflib
import json
from dataclasses import dataclass
from typing import Any

from .fields import GROUPS, FieldInfo, ParamError, check, field_info, param

__all__ = ["Params", "ParamError", "FieldInfo", "GROUPS", "PRESETS"]

PAPER: dict[str, Any] = {
    "stabilisation": "encoders",
    "shift_tolerance": 0.0,
    "difference_span": 0.0,
    "object_gap": 0.0,
    "fragment_rule": False,
    "home_after": 0.0,
    "overlap_continuation": False,
    "learn_reach": False,
    "mirror_reach": False,
    "speed_gate": 0.0,
    "switch_margin": 0.0,
    "lr_tolerance": 0.0,
    "uniqueness": 0.0,
    "disparity_gate": 0.0,
    "stale_disparity": "paper",
    "held_pursuit": False,
    "attend_memory_s": 0.0,
    "object_centroid": "mean",
    "vergence_bounds": False,
}
"""The fields whose defaults go beyond the paper, at the paper's values."""

PRESETS: dict[str, dict[str, Any]] = {
    "paper": dict(PAPER),
    "25fps": {"min_occurrences": 12, "timer_unit": "paper_seconds"},
    "identity": {
        "min_occurrences": 12,
        "timer_unit": "paper_seconds",
        "overlap_association": True,
        "merge_guard": True,
        "absorb_fragments": True,
        "memory_s": 15.0,
        "confirm_occurrences": 12,
        "fragment_gap": 10.0,
        "reid_depth": 2.5,
        "reid_on_confirm": True,
        "remnant_ratio": 0.25,
        "position_gate": 15.0,
        "still_gate": 10.0,
        "still_hold_s": 1.5,
        "still_follow": True,
        "merge_guard_provisional": True,
    },
}
"""Named parameter sets, as changes from the defaults.

``paper``: the paper's values: stabilisation by the encoders alone, the plain difference of
eq. 1, the superclasses as targets (section 2.5: 3 occurrences before a ballistic motion).
The defaults (``Params()``) differ from it only in :data:`PAPER`'s fields, the robust
behaviour on real images: see :mod:`tracker.egomotion`, :mod:`tracker.motion` and
:mod:`tracker.objects` for each decision and what it measured.
``25fps``: the occurrence rule exists to keep tiny false targets from drawing the head
(section 2.5); at the paper's 0.8 frames/s three occurrences took 3.75 s, at 25 frames/s they
take 0.12 s and fragments of the tracked object then win attention from it (scenario B,
60 s, seed 1: 10 spurious reorientations with 3 occurrences, 1 with 12). Twelve frames
(0.48 s) restore the rule's purpose without delaying acquisition noticeably. For the same
reason the timer of eq. 11 counts the paper's seconds (``timer_unit = "paper_seconds"``): at
a4 = 0.05 per frame a tracked target lost 1.25 of interest a second at 25 frames/s (0.04 in
the paper), and the head left every walker of ``vtest.avi`` for a new one after 2-4 s.
``identity``: ``25fps`` with the identity rules of :mod:`tracker.identity` (association by
overlap, the merge guard, fragments within 10 px, a 15 s memory of lost targets,
re-identification by depth and at confirmation, remnants, the position gate and the still
hold that follows its pattern): one object keeps its id where it is lost and found again;
not the default yet (over ``vtest.avi``, ``scale=2``, it reorients 7.5 times a minute
against the defaults' 3.0; scenario B seed 1 has 2.5 ids a minute and no identity switch
here, 1.44 a run over seeds 1-48; see that module for what it measured).
"""


@dataclass(frozen=True)
class Params:
    """Every weight and threshold of the tracker, defaults from the paper (SPEC.md).

    Construct with keyword arguments; a wrong type, NaN/inf or a value outside the range raises
    :class:`ParamError` naming the field and the allowed range. Instances are immutable: use
    :meth:`replace` to derive a new, validated set.
    """

    # geometry
    f_u: float = param(
        221.8,
        "geometry",
        "px",
        10.0,
        20000.0,
        "Focal length in pixels of the images given to the tracker (paper: 221.8)",
    )
    counts_per_deg_verg: float = param(
        166.67, "geometry", "counts/deg", 1.0, 1e6, "Vergence encoder scale (eq. 12)"
    )
    counts_per_deg_tilt: float = param(
        44.4, "geometry", "counts/deg", 1.0, 1e6, "Tilt encoder scale (eq. 12)"
    )
    vergence_bounds: bool = param(
        True,
        "geometry",
        "",
        None,
        None,
        "Keep the non-dominant camera's relative vergence within max_convergence and "
        "max_divergence (off: the paper, no bound but the motors'; tracker.fixation)",
    )
    max_convergence: float = param(
        30.0,
        "geometry",
        "deg",
        0.0,
        180.0,
        "Most the non-dominant camera verges in from the dominant one's axis: the nearest "
        "fixation (30 deg: 0.43 m at a 0.25 m baseline; vergence_bounds)",
    )
    max_divergence: float = param(
        2.0,
        "geometry",
        "deg",
        0.0,
        180.0,
        "Most the non-dominant camera turns out beyond parallel: no real target lies beyond "
        "infinity (vergence_bounds)",
    )
    encoder_latency: float = param(
        0.0,
        "geometry",
        "s",
        0.0,
        1.0,
        "Known lag of encoder readings behind the images; angles are extrapolated by it",
    )
    nondom_vergence: str = param(
        "motor",
        "geometry",
        "",
        None,
        None,
        "Non-dominant vergence: a motor, or digital (its image is rotated virtually)",
        choices=("motor", "digital"),
    )
    fixation_region: int = param(
        10, "geometry", "px", 2, 400, "Side of the square region of fixation about the image centre"
    )
    test_window: int = param(
        30,
        "geometry",
        "px",
        2,
        800,
        "Side of the square test window of the lock-on metric (eq. 15)",
    )
    # 1. motion detection
    stabilisation: str = param(
        "registered",
        "motion",
        "",
        None,
        None,
        "Stabilise by the encoders (paper) or by the encoders refined by image registration",
        choices=("encoders", "registered"),
    )
    registration_exclusion: float = param(
        6.0,
        "motion",
        "px",
        0.0,
        100.0,
        "Pixels this near the last frame's moving pixels are left out of the registration",
    )
    max_registration_shift: float = param(
        4.0,
        "motion",
        "px",
        0.0,
        200.0,
        "Largest correction of the encoders' stabilisation that image registration may make",
    )
    edge_tolerance: float = param(
        0.0,
        "motion",
        "px",
        0.0,
        10.0,
        "Misregistration tolerated at edges: the difference minus this x the smaller gradient",
    )
    shift_tolerance: float = param(
        0.5,
        "motion",
        "px",
        0.0,
        3.0,
        "A pixel moves only if outside the other image's range this far about it (0: paper)",
    )
    difference_span: float = param(
        0.06,
        "motion",
        "s",
        0.0,
        0.5,
        "I_{t-1} of the difference is the newest frame at least this old (0: the previous)",
    )
    opening_size: int = param(
        3,
        "motion",
        "px",
        1,
        15,
        "Side of the square structuring element R of the opening (eq. 1)",
        odd=True,
    )
    motion_threshold: float = param(
        6.0, "motion", "grey", 1.0, 255.0, "Threshold on the opened difference image (eq. 1)"
    )
    gradient_threshold: float = param(
        40.0, "motion", "grey", 0.0, 1100.0, "Threshold on the Prewitt gradient magnitude of I_t"
    )
    # 2. fovea
    fovea_fraction: float = param(
        0.5, "fovea", "", 0.05, 1.0, "Fovea side as a fraction of the image side (0.5: 80x60)"
    )
    periphery_block: int = param(
        4, "fovea", "px", 1, 16, "Side of a periphery cell (block averaged then thresholded)"
    )
    periphery_fraction: float = param(
        0.5, "fovea", "", 0.01, 1.0, "Fraction of moving pixels that makes a periphery cell move"
    )
    # 3-4. classes and superclasses
    l_d: float = param(
        8.0,
        "classes",
        "px",
        0.5,
        200.0,
        "Class distance threshold L_d (eq. 2); small biases to many small classes",
    )
    object_gap: float = param(
        3.0,
        "classes",
        "px",
        0.0,
        100.0,
        "Superclasses whose rectangles lie this close are one object (0: paper, no grouping)",
    )
    object_centroid: str = param(
        "member",
        "classes",
        "",
        None,
        None,
        "An object's centroid: its superclasses' #pix-weighted mean (mean); that mean if it "
        "lies in one of their rectangles, else the largest one's centroid (member); always the "
        "largest one's (largest; tracker.objects)",
        choices=("mean", "member", "largest"),
    )
    superclass_factor: float = param(
        2.5, "classes", "L_d", 0.1, 20.0, "Superclass merge distance in units of L_d (eq. 3)"
    )
    density_ratio: float = param(
        2.0 / 3.0,
        "classes",
        "",
        0.0,
        1.0,
        "Merged density must be at least this times dens(c_i) (eq. 3)",
    )
    # 5. correspondence
    pattern_size: int = param(
        5,
        "correspondence",
        "px",
        3,
        31,
        "Side M = N of the grey pattern R_2 about a centroid (eq. 4)",
        odd=True,
    )
    search_size: int = param(
        21,
        "correspondence",
        "px",
        5,
        101,
        "Side P = Q of the search area in I_{t-1} (eq. 4)",
        odd=True,
    )
    l_ac: float = param(
        0.15, "correspondence", "", 0.0, 10.0, "Acceptance threshold L_ac on SSD/SSP (eq. 5)"
    )
    overlap_continuation: bool = param(
        True,
        "correspondence",
        "",
        None,
        None,
        "A segment over the tracked target's predicted box continues it when eq. 5 finds none",
    )
    merge_guard: bool = param(
        False,
        "correspondence",
        "",
        None,
        None,
        "The tracked target does not take, by overlap, a segment it merged into with another "
        "target as large (tracker.identity)",
    )
    merge_guard_provisional: bool = param(
        False,
        "correspondence",
        "",
        None,
        None,
        "The merge guard counts provisional (unconfirmed) entries too (tracker.identity)",
    )
    remnant_ratio: float = param(
        0.0,
        "correspondence",
        "",
        0.0,
        1.0,
        "A segment under this share of the tracked target's recent size does not measure it: "
        "the target is held on its prediction (0: off, the paper; tracker.identity)",
    )
    remnant_hold_s: float = param(
        1.5,
        "correspondence",
        "s",
        0.0,
        60.0,
        "Longest the tracked target is held while only remnants of it are seen "
        "(remnant_ratio; tracker.identity)",
    )
    overlap_association: bool = param(
        False,
        "correspondence",
        "",
        None,
        None,
        "Every entry eq. 5 leaves without a partner is continued by the segment over its "
        "predicted box (tracker.identity)",
    )
    size_gate: float = param(
        0.0,
        "correspondence",
        "",
        0.0,
        100.0,
        "Largest ratio of #pix between a target and the segment continuing it (0: off, the paper)",
    )
    position_gate: float = param(
        0.0,
        "correspondence",
        "px",
        0.0,
        1000.0,
        "Farthest a segment may lie from where a stale entry is expected for it to continue "
        "that entry, which also needs eq. 5's minimum inside its search area (0: off, the "
        "paper; tracker.identity)",
    )
    still_gate: float = param(
        0.0,
        "correspondence",
        "px",
        0.0,
        1000.0,
        "Farthest a segment may lie from where the stale tracked target's pattern is found "
        "still in place for it to continue that target (0: position_gate; tracker.identity)",
    )
    position_gate_after_s: float = param(
        0.25,
        "correspondence",
        "s",
        0.0,
        60.0,
        "An entry unmeasured for longer than this is stale: position_gate applies to it",
    )
    still_hold_s: float = param(
        0.0,
        "correspondence",
        "s",
        0.0,
        60.0,
        "Longest the tracked target is held uncounted while its grey pattern is found still in "
        "place (0: off, the paper; tracker.identity)",
    )
    still_follow: bool = param(
        False,
        "correspondence",
        "",
        None,
        None,
        "The still hold looks for the tracked target's pattern of its last whole measurement "
        "where it was last found, and the held target follows it (tracker.identity)",
    )
    still_follow_speed: float = param(
        30.0,
        "correspondence",
        "px/s",
        0.0,
        1000.0,
        "Fastest a followed still pattern may move; a faster find is none (0: no limit; "
        "still_follow, tracker.identity)",
    )
    speed_gate: float = param(
        150.0,
        "correspondence",
        "px/s",
        0.0,
        100000.0,
        "Largest speed of a target's grey pattern for eq. 5 to pair it with an entry (0: off, "
        "the paper; tracker.identity)",
    )
    absorb_fragments: bool = param(
        False,
        "correspondence",
        "",
        None,
        None,
        "A new segment touching a continued target is a fragment of it: no id of its own "
        "(tracker.identity)",
    )
    confirm_occurrences: int = param(
        1,
        "correspondence",
        "frames",
        1,
        50,
        "A new target is listed, with an id, from this occurrence on (1: from its first, the "
        "paper; tracker.identity)",
    )
    memory_s: float = param(
        0.0,
        "correspondence",
        "s",
        0.0,
        600.0,
        "A target without a partner is remembered as lost this long, to be re-identified "
        "(0: deleted at once, the paper)",
    )
    attend_memory_s: float = param(
        4.0,
        "correspondence",
        "s",
        0.0,
        600.0,
        "An attended target (a top-down request) is remembered as lost at least this long, "
        "to be re-identified, whatever memory_s (0: memory_s alone; tracker.identity)",
    )
    reid_on_confirm: bool = param(
        False,
        "correspondence",
        "",
        None,
        None,
        "A provisional target is also re-identified when it is confirmed, from its "
        "confirm_occurrences-th view (off: at its first view only; tracker.identity)",
    )
    reid_radius: float = param(
        12.0,
        "correspondence",
        "px",
        0.0,
        1000.0,
        "Re-identification: largest distance of a lost target's predicted place",
    )
    reid_depth: float = param(
        0.0,
        "correspondence",
        "px",
        0.0,
        100.0,
        "Re-identification by depth: a lost target whose disparity, carried to the present "
        "vergence, agrees this well, alone, is the new target (0: off; tracker.identity)",
    )
    reid_speed: float = param(
        75.0,
        "correspondence",
        "px/s",
        0.0,
        100000.0,
        "Re-identification of a target lost while pursued: it may also lie this fast from "
        "where it was last seen (0: only where the head's rate predicts it; tracker.identity)",
    )
    reid_match: float = param(
        0.3,
        "correspondence",
        "",
        0.0,
        10.0,
        "Re-identification: largest SSD/SSP of its grey pattern (eq. 4)",
    )
    reid_size_ratio: float = param(
        3.0,
        "correspondence",
        "",
        1.0,
        100.0,
        "Re-identification: largest ratio of the two #pix",
    )
    reid_disparity: float = param(
        4.0,
        "correspondence",
        "px",
        0.0,
        1000.0,
        "Re-identification: largest disparity difference, when both are known",
    )
    # 6. registration
    l_disp: float = param(
        625.0,
        "registration",
        "grey",
        0.0,
        65025.0,
        "Acceptance threshold L_disp of eq. 10 (25 grey levels x 25 pixels)",
    )
    min_pattern_std: float = param(
        4.0,
        "registration",
        "grey",
        0.0,
        128.0,
        "Below this standard deviation a pattern is void (section 2.4)",
    )
    band_rows: int = param(
        13, "registration", "px", 1, 241, "Height of the level-0 epipolar search band", odd=True
    )
    max_candidates: int = param(
        12, "registration", "", 1, 10000, "Level-2 candidates tried against eq. 10 before void"
    )
    lr_tolerance: float = param(
        1.0,
        "registration",
        "px",
        0.0,
        10.0,
        "Left-right check: void unless registering back lands this close (0: off)",
    )
    uniqueness: float = param(
        0.01,
        "registration",
        "",
        0.0,
        2.0,
        "Void unless the best correlation beats a candidate over 1 px away by this (0: off)",
    )
    min_disparity_curvature: float = param(
        0.0,
        "registration",
        "1/px^2",
        0.0,
        4.0,
        "Void a disparity whose correlation peak is flatter along the epipolar line (0: off)",
    )
    disparity_gate: float = param(
        60.0,
        "registration",
        "px/s",
        0.0,
        100000.0,
        "Void a tracked target's disparity that moved faster than this from its last valid "
        "one (0: off, the paper; tracker.identity.depth_jumped)",
    )
    disparity_matcher: str = param(
        "pyramid",
        "registration",
        "",
        None,
        None,
        "Register by the paper's coarse-to-fine correlation, by census cost over the whole "
        "band (tracker.census) or by semi-global matching of the pair (tracker.semiglobal)",
        choices=("pyramid", "census", "semiglobal"),
    )
    census_support: int = param(
        3, "registration", "px", 1, 15, "Census matcher: half-side of the aggregation window"
    )
    census_gamma: float = param(
        10.0,
        "registration",
        "grey",
        0.5,
        255.0,
        "Census matcher: grey-level scale of the support weights exp(-|dI| / gamma)",
    )
    census_uniqueness: float = param(
        0.9,
        "registration",
        "",
        0.05,
        1.0,
        "Census matcher: void unless the best cost is at most this times a rival's over 1 px "
        "away (1: ties only)",
    )
    sgm_p1: float = param(
        4.0,
        "registration",
        "bits",
        0.0,
        48.0,
        "Semi-global matcher: penalty of a one-pixel disparity change along a path",
    )
    sgm_p2: float = param(
        32.0,
        "registration",
        "bits",
        0.0,
        1000.0,
        "Semi-global matcher: penalty of a larger change (lowered at a grey-level step)",
    )
    sgm_uniqueness: float = param(
        0.95,
        "registration",
        "",
        0.05,
        1.0,
        "Semi-global matcher: void unless a pixel's least aggregated cost is at most this "
        "times the least over 1 px away (1: off)",
    )
    sgm_agreement: float = param(
        0.5,
        "registration",
        "",
        0.0,
        1.0,
        "Semi-global matcher: void unless neighbours holding this share of the vote's weight "
        "lie within 1 px of its median",
    )
    sgm_reach: float = param(
        36.0,
        "registration",
        "px",
        1.0,
        160.0,
        "Semi-global matcher: the disparities searched lie within this of zero",
    )
    # 7. attention
    a1: float = param(
        8.0,
        "attention",
        "x #pix/(WH)",
        -100.0,
        100.0,
        "Weight of the number of moving pixels (paper: 8/(160*120))",
    )
    a2: float = param(
        1.0 / 3.0,
        "attention",
        "x |v|/max|v|",
        -100.0,
        100.0,
        "Weight of the velocity magnitude (paper: 1/(3 max_veloc))",
    )
    a3: float = param(0.3, "attention", "", -100.0, 100.0, "Weight of the density")
    a4: float = param(
        0.05, "attention", "1/timer", -10.0, 10.0, "Decay of the timer term (1 - a4 timer)"
    )
    a5: float = param(
        -1.0,
        "attention",
        "x disp/W",
        -100.0,
        100.0,
        "Weight of the disparity when valid (paper: -1/160)",
    )
    timer_unit: str = param(
        "frames",
        "attention",
        "",
        None,
        None,
        "Timer counts frames (paper) or seconds x 0.8 (the paper's rate)",
        choices=("frames", "paper_seconds"),
    )
    min_occurrences: int = param(
        3,
        "attention",
        "frames",
        1,
        50,
        "Occurrences before a ballistic motion to a selected target",
    )
    switch_margin: float = param(
        1.0,
        "attention",
        "",
        0.0,
        100.0,
        "Interest by which another target must exceed the tracked one to take the head",
    )
    fragment_rule: bool = param(
        True,
        "attention",
        "",
        None,
        None,
        "A target touching the tracked one is a piece of it: no reorientation to it (paper: off)",
    )
    fragment_gap: float = param(
        4.0,
        "attention",
        "px",
        0.0,
        100.0,
        "Gap within which a target touches the tracked one (fragment rule)",
    )
    return_inhibition: float = param(
        0.0,
        "attention",
        "",
        0.0,
        100.0,
        "Inhibition of return: interest a just-tracked target loses (0: off, the paper)",
    )
    return_decay: float = param(
        2.0,
        "attention",
        "s",
        0.01,
        600.0,
        "Inhibition of return: its decay time",
    )
    hold_frames: int = param(
        8,
        "attention",
        "frames",
        0,
        1000,
        "Frames the list is held with no motion before static search",
    )
    # 8. fixation
    q: float = param(
        3.0,
        "fixation",
        "frames",
        0.5,
        100.0,
        "Frames ahead over which a saccade closes the error (eq. 13)",
    )
    filter_w0: float = param(
        0.6, "fixation", "", 0.0, 1.0, "Centroid filter weight of cg(k) (eq. 14)"
    )
    filter_w1: float = param(
        0.3, "fixation", "", 0.0, 1.0, "Centroid filter weight of cg(k-1) (eq. 14)"
    )
    filter_w2: float = param(
        0.1, "fixation", "", 0.0, 1.0, "Centroid filter weight of cg(k-2) (eq. 14)"
    )
    saccade_slip_compensation: bool = param(
        True, "fixation", "", None, None, "A saccade also cancels the measured slip velocity"
    )
    held_pursuit: bool = param(
        True,
        "fixation",
        "",
        None,
        None,
        "While the tracked target is held unseen, the head moves at its velocity (off: keeps "
        "the last command, a saccade's too; the paper; tracker.fixation)",
    )
    stale_disparity: str = param(
        "compensated",
        "fixation",
        "",
        None,
        None,
        "A void disparity: the last valid one as is (paper), or less the relative vergence "
        "turned since it was measured (compensated)",
        choices=("paper", "compensated"),
    )
    home_after: float = param(
        3.0,
        "fixation",
        "s",
        0.0,
        600.0,
        "Static search this long with nothing tracked sends the head home (0: never)",
    )
    learn_reach: bool = param(
        True,
        "fixation",
        "",
        None,
        None,
        "Learn the head's angle limits; no target beyond them is selected or kept (paper: off)",
    )
    mirror_reach: bool = param(
        True,
        "fixation",
        "",
        None,
        None,
        "With learn_reach: an axis's unmet end is the met one mirrored about home, for "
        "reach_horizon (paper: off)",
    )
    reach_horizon: float = param(
        6.0,
        "fixation",
        "s",
        0.0,
        60.0,
        "With learn_reach: no target its velocity carries out of reach this soon is selected",
    )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, check(f, getattr(self, f.name)))
        if self.search_size <= self.pattern_size:
            raise ParamError(
                "search_size",
                f"must be larger than pattern_size ({self.pattern_size}); got {self.search_size}",
            )
        total = self.filter_w0 + self.filter_w1 + self.filter_w2
        if abs(total - 1.0) > 1e-6:
            raise ParamError(
                "filter_w0", f"filter_w0 + filter_w1 + filter_w2 must be 1; got {total:.6g}"
            )

    # --- conversion -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain dict of every field (JSON-ready)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any], base: Params | None = None) -> Params:
        """Build from a dict; missing fields keep ``base``'s values (None: the defaults).
        Unknown fields and values out of their range raise one :class:`ParamError` naming
        them all (its ``errors``); a rule between fields (``search_size > pattern_size``, the
        filter weights' sum) is checked once every field is in range, and refused alone."""
        data = _fields(data)
        if base is not None:  # a partial set over another one (a recording's: otelo report)
            data = {**base.to_dict(), **data}
        _raise_all(cls._refusals(data))
        return cls(**data)

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @staticmethod
    def json_fields(text: str) -> dict[str, Any]:
        """The fields of a JSON parameter set, not yet checked against their ranges (for a
        file read before what it applies to is known); ParamError naming ``params`` if
        ``text`` is not JSON or not an object."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ParamError("params", f"invalid JSON: {exc}") from exc
        return _fields(data)

    @classmethod
    def from_json(cls, text: str) -> Params:
        return cls.from_dict(cls.json_fields(text))

    def replace_text(self, changes: dict[str, str]) -> Params:
        """A validated copy with ``changes`` given as text (``otelo run --set``), each read as
        its field's type: a number, ``true``/``false`` (also 1/0, on/off) or a choice.

        Raises
        ------
        ParamError
            Naming the field: unknown, not of its type, or out of its allowed range (all or
            nothing, as :meth:`replace`).
        """
        values, refused = self._typed(changes)
        order = list(changes)
        _raise_all(sorted(refused, key=lambda e: order.index(e.field)))
        return dataclasses.replace(self, **values)  # every field checked above

    def updated(self, fields: dict[str, Any], texts: dict[str, str]) -> Params:
        """A validated copy with a parameter file's ``fields`` and then ``texts`` (``otelo run
        --set``, read as :meth:`replace_text` reads them) in place. The rules between fields
        are checked once, on the result: a file's ``pattern_size`` 25 with ``--set
        search_size=41`` had been refused against the preset's search_size before the
        ``--set`` was applied.

        Raises
        ------
        ParamError
            Naming every unknown, mistyped or out-of-range field, or the broken rule.
        """
        values, refused = self._typed(texts)
        _raise_all(self._refusals(fields) + refused)
        return dataclasses.replace(self, **{**_fields(fields), **values})

    def _typed(self, changes: dict[str, str]) -> tuple[dict[str, Any], list[ParamError]]:
        """``changes`` (text) read as their fields' types, and each one refused (unknown, not
        of its type, out of its range)."""
        infos = {f.name: f for f in self.fields_info()}
        values: dict[str, Any] = {}
        refused: list[ParamError] = []
        for name, text in changes.items():
            info = infos.get(name)
            try:
                if info is None:
                    raise _unknown(name, infos)
                values[name] = _from_text(info, text.strip())
            except ParamError as exc:
                refused.append(exc)
        return values, refused + self._refusals(values)

    def replace(self, **changes: Any) -> Params:
        """A validated copy with ``changes`` applied (all or nothing).

        Raises
        ------
        ParamError
            Naming every unknown or out-of-range field of ``changes`` at once (its ``errors``),
            as :meth:`from_dict`; a rule between fields is checked once every one is in range.
        """
        _raise_all(self._refusals(changes))
        return dataclasses.replace(self, **changes)

    @classmethod
    def check_fields(cls, fields: dict[str, Any]) -> None:
        """ParamError naming every unknown or out-of-range field of ``fields`` at once; the
        rules between fields are not checked (a partial set is checked again over the set
        it completes, whose other fields they may involve)."""
        _raise_all(cls._refusals(fields))

    @classmethod
    def _refusals(cls, changes: dict[str, Any]) -> list[ParamError]:
        """Each field of ``changes`` that is unknown, then each out of its range, refused."""
        fields = {f.name: f for f in dataclasses.fields(cls)}
        refused = [_unknown(str(k), fields) for k in changes if k not in fields]
        for key, value in changes.items():
            if key in fields:
                try:
                    check(fields[key], value)
                except ParamError as exc:
                    refused.append(exc)
        return refused

    @classmethod
    def preset(cls, name: str) -> Params:
        """A named parameter set (see :data:`PRESETS`)."""
        if name not in PRESETS:
            raise ParamError("preset", f"must be one of {sorted(PRESETS)}; got {name!r}")
        return cls(**PRESETS[name])

    @staticmethod
    def rate_preset(fps: float) -> str:
        """Name of the preset for a frame rate: ``paper`` below 5 frames/s, else ``25fps``."""
        return "paper" if fps < 5.0 else "25fps"

    def scaled_to(self, width: int) -> Params:
        """Paper's geometry rescaled to images ``width`` pixels wide (160 is the paper's).

        Scales the focal length, L_d, the object and fragment gaps, the speed gate, the
        re-identification distances, the position and still gates, the disparity gate and
        the semi-global matcher's reach, the
        largest registration shift and its exclusion, the region of fixation, the test
        window, the search area and the registration band; pattern sizes (and the census
        matcher's support) stay as the paper gives them.
        """
        s = width / 160.0

        def odd(v: float) -> int:
            n = max(1, int(round(v)))
            return n if n % 2 else n + 1

        return self.replace(
            f_u=self.f_u * s,
            l_d=self.l_d * s,
            object_gap=self.object_gap * s,
            fragment_gap=self.fragment_gap * s,
            reid_radius=self.reid_radius * s,
            speed_gate=self.speed_gate * s,
            position_gate=self.position_gate * s,
            still_gate=self.still_gate * s,
            still_follow_speed=self.still_follow_speed * s,
            reid_speed=self.reid_speed * s,
            reid_disparity=self.reid_disparity * s,
            disparity_gate=self.disparity_gate * s,
            sgm_reach=self.sgm_reach * s,
            reid_depth=self.reid_depth * s,
            max_registration_shift=self.max_registration_shift * s,
            registration_exclusion=self.registration_exclusion * s,
            fixation_region=max(2, int(round(self.fixation_region * s))),
            test_window=max(2, int(round(self.test_window * s))),
            search_size=odd(self.search_size * s),
            band_rows=odd(self.band_rows * s),
        )

    @classmethod
    def fields_info(cls) -> list[FieldInfo]:
        """Metadata of every field in declaration (= group) order."""
        return [field_info(f) for f in dataclasses.fields(cls)]


def _unknown(name: str, known: Any) -> ParamError:
    """The refusal of an unknown field, naming the nearest known one when a name is that close
    (a typo: ``census_gama`` -> ``census_gamma``)."""
    near = difflib.get_close_matches(name, list(known), n=1, cutoff=0.8)
    hint = f" (did you mean {near[0]}?)" if near else ""
    return ParamError(name, "unknown parameter" + hint)


_TRUE = ("true", "1", "on", "yes")
_FALSE = ("false", "0", "off", "no")


def _fields(data: Any) -> dict[str, Any]:
    """``data`` if it is a dict of fields; ParamError naming ``params`` if not."""
    if not isinstance(data, dict):
        raise ParamError("params", f"expected an object of fields, got {type(data).__name__}")
    return data


def _raise_all(refused: list[ParamError]) -> None:
    """Raise one :class:`ParamError` naming every refused field, the first as its field."""
    if refused:
        first = refused[0]
        raise ParamError(first.field, first.message, also=tuple(refused[1:]))


def _from_text(info: FieldInfo, text: str) -> Any:
    """``text`` as a value of field ``info``'s type, where it reads as one (its type and range
    are checked by the class)."""
    if info.type == "bool":
        if text.lower() in _TRUE + _FALSE:
            return text.lower() in _TRUE
        raise ParamError(info.name, f"must be true or false; got {text!r}")
    if info.type in ("float", "int"):
        # what is no number, or no integer, goes on as it is: the class's check refuses it
        # naming the allowed range, as the API does (a bare "must be a number" had not)
        try:
            number = float(text)
        except ValueError:
            return text
        return int(number) if info.type == "int" and number.is_integer() else number
    return text
