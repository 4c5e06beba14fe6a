"""``otelo params``: the tracker's parameters, their values in a preset and the ranges they
take.

::

    otelo params [--preset paper|25fps|identity] [--group G] [--json]

What ``--set NAME=VALUE`` and a ``--params`` file may name (a new-user trial: ``--set nosuch=1``
was refused with no list of the names, which only ``GET /api/params`` gave). The metadata is
:meth:`tracker.Params.fields_info`'s, the one home of every field's range, unit and meaning.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from tracker import Params
from tracker.params import PRESETS

__all__ = ["add_parser", "cmd_params", "allowed", "rows", "names_hint", "NAMES_HINT"]

NAMES_HINT = "otelo params lists the names"
"""What a command line refusal of an unknown parameter adds (:func:`names_hint`)."""


def add_parser(sub: Any) -> None:
    """``otelo params`` on the command line's subparsers."""
    p = sub.add_parser(
        "params", help="list the tracker's parameters: value, allowed range, unit, meaning"
    )
    p.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        default=None,
        help="the values of this preset (default: the built-in defaults)",
    )
    p.add_argument("--group", default=None, help="only this group's fields (e.g. attention)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=cmd_params)


def allowed(info: Any) -> str:
    """A field's allowed values in words: ``[lo, hi]``, the choices, or true/false."""
    if info.type == "bool":
        return "true/false"
    if info.type == "choice":
        return "|".join(info.choices)
    lo = "-inf" if info.min is None else f"{info.min:g}"
    hi = "inf" if info.max is None else f"{info.max:g}"
    return f"[{lo}, {hi}]" + (", odd" if info.odd else "")


def rows(params: Params, group: str | None = None) -> list[dict[str, Any]]:
    """Each field of ``params`` (of ``group`` only, if given): name, group, value, allowed,
    unit, description."""
    values = params.to_dict()
    return [
        {
            "name": f.name,
            "group": f.group,
            "value": values[f.name],
            "allowed": allowed(f),
            "unit": f.unit,
            "description": f.description,
        }
        for f in Params.fields_info()
        if group is None or f.group == group
    ]


def cmd_params(ns: argparse.Namespace) -> int:
    """Print the table (or JSON); 2 with one line for an unknown group."""
    params = Params.preset(ns.preset) if ns.preset else Params()
    groups = sorted({f.group for f in Params.fields_info()})
    if ns.group is not None and ns.group not in groups:
        print(f"otelo params: --group must be one of {groups}; got {ns.group!r}", file=sys.stderr)
        return 2
    table = rows(params, ns.group)
    if ns.json:
        print(json.dumps(table, indent=2))
        return 0
    width = max(len(r["name"]) for r in table)
    shown = max(len(_value(r["value"])) for r in table)
    room = max(len(r["allowed"]) for r in table)
    print(f"{'name':<{width}}  {'value':<{shown}}  {'allowed':<{room}}  meaning")
    for r in table:
        unit = f" ({r['unit']})" if r["unit"] else ""
        print(
            f"{r['name']:<{width}}  {_value(r['value']):<{shown}}  {r['allowed']:<{room}}  "
            f"{' '.join(r['description'].split())}{unit}"
        )
    return 0


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return f"{v:g}" if isinstance(v, float) else str(v)


def names_hint(message: str) -> str:
    """``message`` with :data:`NAMES_HINT` where it refuses an unknown parameter (the engine's
    message knows no command line; the API's points to ``GET /api/params``)."""
    if "unknown parameter" not in message or NAMES_HINT in message:
        return message
    return f"{message}; {NAMES_HINT}"
