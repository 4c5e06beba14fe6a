"""Otelo's engine: the attention-driven binocular tracker of Bispo & Waldmann.

Public API::

    from tracker import Params, Tracker, HeadState
    tr = Tracker(Params())
    res = tr.step(dominant, nondominant, head=HeadState(...), t=seconds)

Each stage of the paper is a public function of its own module (see README).
"""

from .attention import TERMS, attention_terms, interest, select
from .classes import ClassSet, classes
from .correspondence import (
    correspond,
    hessian_uncertainty,
    ssd_hessian,
    ssd_ssp,
    ssd_ssp_surface,
    stabilised_velocity,
)
from .engine import Tracker
from .fixation import (
    centroid_filter,
    in_region,
    position_increment,
    saccade_increment,
    to_counts,
    vergence_velocity,
)
from .fovea import MovingElements, fovea_bounds, foveate
from .geometry import stabilising_homography
from .metric import RunMetrics, format_table, in_window, lock_on_rate
from .motion import moving_pixels, prewitt_magnitude, stabilise
from .params import GROUPS, FieldInfo, ParamError, Params
from .registration import mismatch, normalised_correlation, pyramid, register
from .superclasses import Segments, merge_criterion, superclasses
from .types import MOTIONS, STAGES, FrameResult, HeadCommand, HeadState, Target

__all__ = [
    "Params",
    "ParamError",
    "FieldInfo",
    "GROUPS",
    "Tracker",
    "HeadState",
    "HeadCommand",
    "Target",
    "FrameResult",
    "MOTIONS",
    "STAGES",
    "TERMS",
    "moving_pixels",
    "prewitt_magnitude",
    "stabilise",
    "stabilising_homography",
    "foveate",
    "fovea_bounds",
    "MovingElements",
    "classes",
    "ClassSet",
    "superclasses",
    "merge_criterion",
    "Segments",
    "ssd_ssp",
    "ssd_ssp_surface",
    "correspond",
    "ssd_hessian",
    "hessian_uncertainty",
    "stabilised_velocity",
    "pyramid",
    "normalised_correlation",
    "mismatch",
    "register",
    "attention_terms",
    "interest",
    "select",
    "centroid_filter",
    "position_increment",
    "saccade_increment",
    "to_counts",
    "in_region",
    "vergence_velocity",
    "lock_on_rate",
    "in_window",
    "RunMetrics",
    "format_table",
]
