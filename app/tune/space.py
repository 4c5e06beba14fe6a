"""The search space of a study: which fields of :class:`tracker.Params` are tuned, over which
range, and the values of a grid sweep.

The weights of eq. 11 may take any value in [-100, 100] (:mod:`tracker.params`); searched over
that, almost every trial would be absurd. So each attention weight has a *tuning range* about
the paper's value (each field's tuning range, :mod:`tracker.controls`: the range of its
slider in the console too), in the units :mod:`tracker.params` stores them in
(normalised: at 160 x 120 the paper's a1 = 8 / (160 * 120) is stored as 8):

======  ==========  ==============================================
field   range       why
======  ==========  ==============================================
a1      [0, 32]     paper 8: up to four times the weight of size
a2      [0, 2]      paper 1/3: up to six times the weight of speed
a3      [0, 2]      paper 0.3: density
a4      [0, 0.5]    paper 0.05: the timer's decay, up to ten times
a5      [-8, 2]     paper -1: nearer wins; a small positive value too
======  ==========  ==============================================

Any other numeric field is tuned over its tuning range likewise unless ``FIELD=LO:HI`` narrows it
(``--space a1,a2=0:1,min_occurrences``). Integer fields stay integers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tracker import ParamError, Params

__all__ = ["Dimension", "SearchSpace", "SpaceError"]


class SpaceError(ValueError):
    """A search space that cannot be used; ``field`` names the culprit."""

    def __init__(self, field_name: str, message: str) -> None:
        super().__init__(f"{field_name}: {message}")
        self.field = field_name


@dataclass(frozen=True)
class Dimension:
    """One tuned field: its name, range and kind (``float`` or ``int``)."""

    name: str
    low: float
    high: float
    kind: str

    def grid(self, points: int) -> list[float | int]:
        """``points`` evenly spaced values from ``low`` to ``high`` (distinct integers for an
        integer field)."""
        if points < 2:
            return [self.cast((self.low + self.high) / 2.0)]
        step = (self.high - self.low) / (points - 1)
        values = [self.cast(self.low + i * step) for i in range(points)]
        return list(dict.fromkeys(values))

    def cast(self, value: float) -> float | int:
        return int(round(value)) if self.kind == "int" else round(float(value), 10)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "low": self.low, "high": self.high, "kind": self.kind}


@dataclass(frozen=True)
class SearchSpace:
    """The tuned fields, in the order given."""

    dims: tuple[Dimension, ...]

    @classmethod
    def parse(cls, text: str | list[str]) -> SearchSpace:
        """``"a1,a2,a3=0:1"`` (or its items as a list) to a space; SpaceError naming the item."""
        items = text.split(",") if isinstance(text, str) else list(text)
        items = [i.strip() for i in items if i.strip()]
        if not items:
            raise SpaceError("space", "name at least one field, e.g. a1,a2,a3,a4,a5")
        dims = [_dimension(item) for item in items]
        names = [d.name for d in dims]
        if len(set(names)) != len(names):
            raise SpaceError("space", f"a field is named twice: {names}")
        return cls(tuple(dims))

    @classmethod
    def from_dicts(cls, dims: list[dict[str, Any]]) -> SearchSpace:
        return cls(tuple(Dimension(**d) for d in dims))

    @property
    def names(self) -> list[str]:
        return [d.name for d in self.dims]

    def to_dicts(self) -> list[dict[str, Any]]:
        return [d.to_dict() for d in self.dims]

    def suggest(self, trial: Any) -> dict[str, float | int]:
        """The values an Optuna trial suggests for every dimension."""
        out: dict[str, float | int] = {}
        for d in self.dims:
            if d.kind == "int":
                out[d.name] = trial.suggest_int(d.name, int(d.low), int(d.high))
            else:
                out[d.name] = trial.suggest_float(d.name, d.low, d.high)
        return out

    def grid(self, points: int) -> dict[str, list[float | int]]:
        """A grid sweep's values of every dimension (at most two: a sweep or a heat map)."""
        if len(self.dims) > 2:
            raise SpaceError("grid", f"a grid sweeps one or two fields; got {self.names}")
        if not 2 <= points <= 50:
            raise SpaceError("grid_points", f"must be in [2, 50]; got {points}")
        return {d.name: d.grid(points) for d in self.dims}


def _dimension(item: str) -> Dimension:
    name, _, rng = item.partition("=")
    name = name.strip()
    info = {f.name: f for f in Params.fields_info()}.get(name)
    if info is None:
        raise SpaceError(name or "space", "unknown parameter (see GET /api/params for the fields)")
    if info.type not in ("float", "int") or info.odd:
        raise SpaceError(name, f"cannot be tuned: a {'odd ' if info.odd else ''}{info.type} field")
    low, high = (
        (info.tune_min, info.tune_max) if info.tune_min is not None else (info.min, info.max)
    )
    if rng:
        low, high = _range(name, rng)
    if not (info.min <= low < high <= info.max):
        raise SpaceError(
            name, f"range must lie in [{info.min:g}, {info.max:g}] with LO < HI; got {low}:{high}"
        )
    _check_values(name, low, high)
    return Dimension(name, float(low), float(high), info.type)


def _range(name: str, text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return float(lo), float(hi)
    except ValueError:
        raise SpaceError(name, f"range must be LO:HI (numbers); got {text!r}") from None


def _check_values(name: str, low: float, high: float) -> None:
    """Both ends must be values the field accepts (a range's other checks are Params')."""
    for v in (low, high):
        try:
            Params().replace(**{name: int(v) if float(v).is_integer() else v})
        except ParamError as exc:
            raise SpaceError(name, str(exc)) from None
