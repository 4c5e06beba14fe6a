"""Pure view builders of the console (:mod:`app.console`): tables, plot series, head geometry.

Nothing here computes any part of the tracker: every number shown is read from a
:class:`app.session.FrameSummary`, :meth:`app.session.Session.metrics_dict` or a
:class:`tracker.HeadState`. The only geometry is for drawing the head in 3-D
(:mod:`.geometry`); :mod:`.plots` builds the series of the paper's figure 11 and
:mod:`.tables` the HTML and markdown.
"""

from .geometry import BASE_TO_WORLD, OBJECT_COLOURS, camera_poses, fixation_point
from .plots import (
    QUANTITIES,
    REORIENTATION_COLOUR,
    fill_empty,
    nice_step,
    plot_ids,
    series_values,
    target_colour,
    y_range,
)
from .tables import (
    MOTION_TEXT,
    STATUS_TEXT,
    api_base_js,
    compare_html,
    dynamic_list_html,
    head_markdown,
    metrics_html,
    recordings_html,
    review_markdown,
    stages_html,
)

__all__ = [
    "QUANTITIES",
    "REORIENTATION_COLOUR",
    "STATUS_TEXT",
    "MOTION_TEXT",
    "nice_step",
    "y_range",
    "fill_empty",
    "target_colour",
    "plot_ids",
    "series_values",
    "api_base_js",
    "dynamic_list_html",
    "metrics_html",
    "stages_html",
    "head_markdown",
    "review_markdown",
    "recordings_html",
    "compare_html",
    "camera_poses",
    "fixation_point",
    "BASE_TO_WORLD",
    "OBJECT_COLOURS",
]
