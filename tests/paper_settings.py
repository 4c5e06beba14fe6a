"""The paper's stage settings (SPEC.md) that hand-computed and simulator tests state."""

from __future__ import annotations

import functools

from tracker import register as _register

register = functools.partial(
    _register,
    l_disp=625.0,
    min_pattern_std=4.0,
    band_rows=13,
    max_candidates=12,
    lr_tolerance=0.0,
    uniqueness=0.0,
)
"""Registration (eqs. 6-10) with the paper's L_disp, pattern floor, band and candidates, and
neither check beyond the paper."""
