"""How a user interface tunes each parameter: a label in words with its unit, and a tuning
range, step and scale for a slider.

The allowed range of a field (:mod:`tracker.fields`) says what the tracker accepts; a slider
that spans it cannot tune (a1..a5 span -100..100: a 5 px drag moved a3 from 0.3 to 3.6). The
tuning range is where a researcher moves a value in practice, about the paper's value
(SPEC.md); a number box beside the slider still takes any allowed value. A log scale is
used where the useful values span decades (thresholds of SSD and eq. 10, encoder scales).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Control", "CONTROLS", "control_of"]


@dataclass(frozen=True)
class Control:
    """A slider for one field: ``label`` (words and unit), range ``lo..hi``, ``step``, and
    ``log`` (the slider moves the value's logarithm; ``lo`` > 0)."""

    label: str
    lo: float | None = None
    hi: float | None = None
    step: float | None = None
    log: bool = False

    def __post_init__(self) -> None:
        if (self.lo is None) != (self.hi is None):
            raise ValueError(f"{self.label}: give both ends of the tuning range or neither")
        if self.lo is not None and self.hi is not None and not self.lo < self.hi:
            raise ValueError(f"{self.label}: tuning range {self.lo}..{self.hi} is empty")
        if self.log and not (self.lo is not None and self.lo > 0.0):
            raise ValueError(f"{self.label}: a log scale needs a positive range")


CONTROLS: dict[str, Control] = {
    # cameras and encoders (eq. 12)
    "f_u": Control("focal length f_u [px]", 50.0, 2000.0, 0.1, log=True),
    "counts_per_deg_verg": Control(
        "vergence encoder scale [counts/deg]", 10.0, 10000.0, 0.01, log=True
    ),
    "counts_per_deg_tilt": Control(
        "tilt encoder scale [counts/deg]", 10.0, 10000.0, 0.01, log=True
    ),
    "vergence_bounds": Control("bound the relative vergence"),
    "max_convergence": Control("vergence bound, converging [deg]", 5.0, 60.0, 0.5),
    "max_divergence": Control("vergence bound, diverging [deg]", 0.0, 10.0, 0.1),
    "encoder_latency": Control("encoder latency [s]", 0.0, 0.1, 0.001),
    "nondom_vergence": Control("non-dominant vergence"),
    "fixation_region": Control("fixation region side [px]", 2, 60, 1),
    "test_window": Control("test window side [px]", 4, 120, 1),
    # 1. motion detection (eq. 1)
    "stabilisation": Control("stabilisation of eq. 1"),
    "registration_exclusion": Control(
        "registration leaves out the last movers [px]", 0.0, 20.0, 0.5
    ),
    "max_registration_shift": Control("largest registration correction [px]", 0.0, 20.0, 0.1),
    "edge_tolerance": Control("edge tolerance [px]", 0.0, 3.0, 0.05),
    "shift_tolerance": Control("shift tolerance [px]", 0.0, 3.0, 0.05),
    "difference_span": Control("difference span [s]", 0.0, 0.5, 0.01),
    "opening_size": Control("opening size R [px]", 1, 9, 1),
    "motion_threshold": Control("motion threshold [grey levels]", 1.0, 60.0, 0.5),
    "gradient_threshold": Control("gradient threshold [grey levels]", 0.0, 300.0, 1.0),
    # 2. foveated image
    "fovea_fraction": Control("fovea side [fraction of the image]", 0.1, 1.0, 0.01),
    "periphery_block": Control("periphery cell side [px]", 1, 16, 1),
    "periphery_fraction": Control("periphery cell moving fraction", 0.05, 1.0, 0.01),
    # 3-4. classes and superclasses (eqs. 2-3)
    "l_d": Control("class distance L_d [px]", 1.0, 40.0, 0.5),
    "object_gap": Control("object gap [px]", 0.0, 20.0, 0.5),
    "object_centroid": Control("an object's centroid"),
    "superclass_factor": Control("superclass merge distance [x L_d]", 0.5, 8.0, 0.1),
    "density_ratio": Control("superclass density ratio", 0.0, 1.0, 0.01),
    # 5. correspondence along the sequence (eqs. 4-5)
    "pattern_size": Control("grey pattern side M = N [px]", 3, 15, 2),
    "search_size": Control("search area side P = Q [px]", 5, 61, 2),
    "l_ac": Control("SSD/SSP acceptance L_ac", 0.01, 2.0, 0.001, log=True),
    "overlap_continuation": Control("tracked target continued by overlap"),
    "merge_guard": Control("tracked target not continued by a merge"),
    "merge_guard_provisional": Control("merge guard counts provisional entries"),
    "overlap_association": Control("every target continued by overlap"),
    "remnant_ratio": Control(
        "remnant: share of the tracked target's recent size [ratio] (0: off)", 0.0, 1.0, 0.01
    ),
    "remnant_hold_s": Control("longest hold on remnants alone [s]", 0.0, 5.0, 0.1),
    "size_gate": Control("size gate of a continuation [ratio of #pix] (0: off)", 0.0, 10.0, 0.1),
    "speed_gate": Control("speed gate of eq. 5 [px/s] (0: off)", 0.0, 3000.0, 10.0),
    "position_gate": Control("position gate of a stale entry [px] (0: off)", 0.0, 100.0, 0.5),
    "still_gate": Control(
        "position gate from a still target's place [px] (0: position gate)", 0.0, 100.0, 0.5
    ),
    "position_gate_after_s": Control("an entry is stale after [s]", 0.0, 2.0, 0.04),
    "still_hold_s": Control("longest hold of a still tracked target [s] (0: off)", 0.0, 5.0, 0.1),
    "still_follow": Control("the still hold follows the target's pattern"),
    "still_follow_speed": Control(
        "fastest a followed still pattern moves [px/s] (0: no limit)", 0.0, 300.0, 1.0
    ),
    "absorb_fragments": Control("fragments of a target get no id"),
    "confirm_occurrences": Control("occurrences before a new target is listed", 1, 25, 1),
    "memory_s": Control("memory of lost targets [s] (0: none)", 0.0, 30.0, 0.1),
    "attend_memory_s": Control("memory of an attended target [s] (0: memory_s)", 0.0, 30.0, 0.1),
    "reid_on_confirm": Control("re-identification also at confirmation"),
    "reid_radius": Control("re-identification radius [px]", 0.0, 60.0, 0.5),
    "reid_depth": Control("re-identification by depth [px] (0: off)", 0.0, 5.0, 0.1),
    "reid_speed": Control(
        "re-identification speed from a pursued target's last place [px/s] (0: off)",
        0.0,
        300.0,
        5.0,
    ),
    "reid_match": Control("re-identification SSD/SSP limit", 0.01, 2.0, 0.001, log=True),
    "reid_size_ratio": Control("re-identification size ratio", 1.0, 10.0, 0.1),
    "reid_disparity": Control("re-identification disparity difference [px]", 0.0, 20.0, 0.5),
    # 6. binocular registration (eqs. 6-10)
    "l_disp": Control("registration acceptance L_disp [grey² px]", 25.0, 10000.0, 1.0, log=True),
    "min_pattern_std": Control("smallest pattern contrast [grey levels]", 0.0, 30.0, 0.5),
    "band_rows": Control("epipolar band height [px]", 1, 41, 2),
    "max_candidates": Control("registration candidates", 1, 50, 1),
    "lr_tolerance": Control("left-right check tolerance [px] (0: off)", 0.0, 4.0, 0.1),
    "uniqueness": Control("uniqueness margin of the correlation (0: off)", 0.0, 0.2, 0.001),
    "min_disparity_curvature": Control(
        "least curvature of the disparity's correlation peak (0: off)", 0.0, 1.0, 0.01
    ),
    "disparity_gate": Control(
        "fastest change of a tracked disparity [px/s] (0: off)", 0.0, 1000.0, 5.0
    ),
    "disparity_matcher": Control("registration matcher"),
    "census_support": Control("census matcher: aggregation half-side [px]", 1, 8, 1),
    "census_gamma": Control("census matcher: support weight scale [grey levels]", 1.0, 50.0, 0.5),
    "census_uniqueness": Control(
        "census matcher: best cost at most this times a rival's (1: ties only)", 0.5, 1.0, 0.01
    ),
    "sgm_p1": Control("semi-global: one-pixel change penalty [bits]", 0.0, 24.0, 0.5),
    "sgm_p2": Control("semi-global: larger change penalty [bits]", 0.0, 200.0, 1.0),
    "sgm_uniqueness": Control(
        "semi-global: least cost at most this times the least over 1 px away (1: off)",
        0.5,
        1.0,
        0.01,
    ),
    "sgm_agreement": Control("semi-global: neighbours' agreement share", 0.0, 1.0, 0.05),
    "sgm_reach": Control(
        "semi-global: disparities searched either side of 0 [px]", 4.0, 160.0, 1.0
    ),
    # 7. attention (eq. 11)
    "a1": Control("a1 #pix weight [x #pix/(W·H)]", 0.0, 32.0, 0.1),
    "a2": Control("a2 velocity weight [x |v|/max|v|]", 0.0, 2.0, 0.01),
    "a3": Control("a3 density weight", 0.0, 2.0, 0.01),
    "a4": Control("a4 timer decay [per timer count]", 0.0, 0.5, 0.001),
    "a5": Control("a5 disparity weight [x disp/W]", -8.0, 2.0, 0.05),
    "timer_unit": Control("timer counts"),
    "min_occurrences": Control("occurrences before a saccade [frames]", 1, 30, 1),
    "switch_margin": Control("interest margin to take the head [interest]", 0.0, 3.0, 0.01),
    "fragment_rule": Control("fragments stay with the tracked target"),
    "fragment_gap": Control("fragment gap [px]", 0.0, 20.0, 0.5),
    "return_inhibition": Control("inhibition of return [interest] (0: off)", 0.0, 4.0, 0.01),
    "return_decay": Control("inhibition of return decay [s]", 0.1, 30.0, 0.1),
    "hold_frames": Control("list held without motion [frames]", 0, 60, 1),
    # 8. fixation and head control (eqs. 12-14)
    "q": Control("saccade horizon q [frames]", 0.5, 20.0, 0.1),
    "filter_w0": Control("centroid filter weight w0 of cg(k)", 0.0, 1.0, 0.01),
    "filter_w1": Control("centroid filter weight w1 of cg(k-1)", 0.0, 1.0, 0.01),
    "filter_w2": Control("centroid filter weight w2 of cg(k-2)", 0.0, 1.0, 0.01),
    "held_pursuit": Control("held target pursued at its velocity"),
    "saccade_slip_compensation": Control("saccade cancels the slip velocity"),
    "stale_disparity": Control("void disparity: the last valid one"),
    "home_after": Control("home after static search [s] (0: never)", 0.0, 30.0, 0.5),
    "learn_reach": Control("learn the head's angle limits"),
    "mirror_reach": Control("assume a met angle limit mirrored about home"),
    "reach_horizon": Control("reach horizon of a new target [s]", 0.0, 10.0, 0.1),
}
"""The control of every field of :class:`tracker.Params` (a test checks that none is
missing and that each tuning range lies inside the allowed one)."""


def control_of(name: str) -> Control:
    """The control of field ``name`` (its name alone as the label if it has none)."""
    return CONTROLS.get(name, Control(name))
