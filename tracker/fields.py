"""What every field of :class:`tracker.params.Params` carries, and how a value is checked.

Each field holds its group (the SPEC.md section it belongs to), unit, allowed range and a
one-line description in its metadata (:func:`param`); :func:`check` validates a value
against them and :func:`field_info` reads them back for a user interface. Bad values raise
:class:`ParamError` naming the field and the allowed range.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .controls import control_of

__all__ = ["GROUPS", "ParamError", "FieldInfo", "param", "check", "field_info"]

GROUPS: dict[str, str] = {
    "geometry": "Cameras and encoders (eq. 12)",
    "motion": "1. Motion detection (eq. 1)",
    "fovea": "2. Foveated image",
    "classes": "3-4. Classes and superclasses (eqs. 2-3)",
    "correspondence": "5. Correspondence along the sequence (eqs. 4-5)",
    "registration": "6. Binocular registration (eqs. 6-10)",
    "attention": "7. Attention (eq. 11)",
    "fixation": "8. Fixation and head control (eqs. 12-14)",
}


class ParamError(ValueError):
    """A parameter value is invalid; ``field`` names it, the message gives the allowed range.

    ``also``: the other fields refused with it (:meth:`tracker.Params.from_dict` names every
    bad field of a change, not the first only); :attr:`errors` lists all."""

    def __init__(self, field_name: str, message: str, *, also: tuple[ParamError, ...] = ()) -> None:
        super().__init__(f"{field_name}: {message}" + "".join(f"; {e}" for e in also))
        self.field = field_name
        self.message = message
        self.also = also

    @property
    def errors(self) -> tuple[ParamError, ...]:
        """This refusal and the others made with it."""
        return (self, *self.also)


@dataclass(frozen=True)
class FieldInfo:
    """Metadata of one parameter, for building a control: its allowed range (``min``,
    ``max``: what the tracker accepts) and, from :mod:`tracker.controls`, a ``label`` in words
    with the unit and the slider's tuning range ``tune_min..tune_max``, ``step`` and ``log``
    scale."""

    name: str
    group: str
    type: str  # "float" | "int" | "bool" | "choice"
    default: Any
    unit: str
    min: float | None
    max: float | None
    description: str
    choices: tuple[str, ...] = ()
    odd: bool = False
    label: str = ""
    tune_min: float | None = None
    tune_max: float | None = None
    step: float | None = None
    log: bool = False

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["choices"] = list(self.choices)
        return d


def param(
    default: Any,
    group: str,
    unit: str,
    lo: float | None,
    hi: float | None,
    description: str,
    *,
    choices: tuple[str, ...] = (),
    odd: bool = False,
) -> Any:
    return field(
        default=default,
        metadata={
            "group": group,
            "unit": unit,
            "min": lo,
            "max": hi,
            "description": description,
            "choices": choices,
            "odd": odd,
        },
    )


def field_info(f: dataclasses.Field) -> FieldInfo:
    """The metadata of one :func:`param` field."""
    m = f.metadata
    ctl = control_of(f.name)
    return FieldInfo(
        name=f.name,
        group=m["group"],
        type=_kind(f),
        default=f.default,
        unit=m["unit"],
        min=m["min"],
        max=m["max"],
        description=m["description"],
        choices=tuple(m["choices"]),
        odd=bool(m["odd"]),
        label=ctl.label,
        tune_min=ctl.lo,
        tune_max=ctl.hi,
        step=ctl.step,
        log=ctl.log,
    )


def _kind(f: dataclasses.Field) -> str:
    if f.metadata["choices"]:
        return "choice"
    return {"float": "float", "int": "int", "bool": "bool"}[
        f.type if isinstance(f.type, str) else f.type.__name__
    ]


def _range_text(m: dict[str, Any]) -> str:
    return f"[{m['min']:g}, {m['max']:g}]"


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def check(f: dataclasses.Field, value: Any) -> Any:
    """``value`` checked against ``f``'s metadata (an int where an int is due); ParamError."""
    kind = _kind(f)
    m = f.metadata
    name = f.name
    if kind == "choice":
        if not isinstance(value, str) or value not in m["choices"]:
            raise ParamError(name, f"must be one of {list(m['choices'])}; got {_short(value)}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ParamError(name, f"must be true or false; got {_short(value)}")
        return value
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ParamError(
            name,
            f"must be a number in {_range_text(m)}; got {type(value).__name__} {_short(value)}",
        )
    if isinstance(value, numbers.Integral):
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ParamError(
                name, f"must be a finite number in {_range_text(m)}; got {_short(value)}"
            )
    if not (m["min"] <= value <= m["max"]):
        raise ParamError(name, f"must be in {_range_text(m)}; got {_short(value)}")
    if kind == "int":
        if isinstance(value, float):
            if not value.is_integer():
                raise ParamError(
                    name, f"must be an integer in {_range_text(m)}; got {_short(value)}"
                )
            value = int(value)
    else:
        value = float(value)
    if not (m["min"] <= value <= m["max"]):
        raise ParamError(name, f"must be in {_range_text(m)}; got {_short(value)}")
    if m["odd"] and value % 2 == 0:
        raise ParamError(name, f"must be an odd integer in {_range_text(m)}; got {_short(value)}")
    return value
