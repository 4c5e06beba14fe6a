"""Pure view builders of the console (:mod:`app.console`): tables, plot series, head geometry.

Nothing here computes any part of the tracker: every number shown is read from a
:class:`app.session.FrameSummary`, :meth:`app.session.Session.metrics_dict` or a
:class:`tracker.HeadState`. The only geometry is for drawing the head in 3-D
(:mod:`.geometry`); :mod:`.plots` builds the series of the paper's figure 11 and
:mod:`.tables` the HTML and markdown.
"""

from . import geometry, plots, tables
from .geometry import *  # noqa: F403 - re-exported: each module's __all__ is the one list
from .plots import *  # noqa: F403
from .tables import *  # noqa: F403

__all__ = [*plots.__all__, *tables.__all__, *geometry.__all__]
