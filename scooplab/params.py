"""Declared parameters: what a scene, controller or outcome criterion accepts from a protocol.

Each registered component declares a mapping name -> `Param`. The protocol validator checks every key of a
protocol against these declarations (type from the default, range, choices), so an unknown key or an
out-of-range value is a clear error before any trial runs, and every physical constant is stated once,
here in the component that owns it, with its unit and its source.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Param:
    """One declared parameter.

    Attributes:
        default: the value when a protocol does not set it; its type is the parameter's type
            (an int is accepted where the default is a float).
        doc: meaning, unit and source or reasoning, in one sentence or two.
        lo, hi: inclusive bounds for numbers, or None.
        choices: allowed values for strings, or None.
        evidence: what a physical constant rests on: "sourced" (a datasheet, the authors' files, a standard;
            the doc gives the reference), "assumed" (the doc gives the reasoning, and lo .. hi is its plausible
            range: the only kind a calibration may fit), "calibrated" (the doc names the study, its fit rows
            and the range searched), or "" (a setting, not a physical constant, or not yet classified).
        plausible: for an assumed constant, the (low, high) range its reasoning supports: a calibration
            searches inside it (lo .. hi only bound what a protocol may set).
    """

    default: Any
    doc: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] | None = None
    evidence: str = ""
    plausible: tuple[float, float] | None = None

    def check(self, value: Any) -> str | None:
        """None when `value` is acceptable, else what was expected (for an error message)."""
        kind = type(self.default)
        if kind is bool:
            if not isinstance(value, bool):
                return "expected true or false"
            return None
        if kind in (int, float):
            if isinstance(value, bool) or not isinstance(value, int | float):
                return f"expected a number, got {type(value).__name__}"
            if kind is int and not isinstance(value, int):
                return "expected an integer"
            if not finite_number(value):
                return "expected a finite number"
            if self.lo is not None and value < self.lo:
                return f"expected >= {self.lo}, got {value}"
            if self.hi is not None and value > self.hi:
                return f"expected <= {self.hi}, got {value}"
            return None
        if kind is str:
            if not isinstance(value, str):
                return f"expected a string, got {type(value).__name__}"
            if self.choices is not None and value not in self.choices:
                shown = repr(value) if len(value) <= 60 else repr(value[:60]) + "..."  # a file may hold megabytes
                return f"expected one of {', '.join(self.choices)}, got {shown}"
            return None
        return None


def finite_number(value: Any) -> bool:
    """True for an int or float (not a bool) that is a finite float: TOML integers have no size limit, and one
    beyond float range would make `math.isfinite` raise and a later `float()` fail, or print 400 digits."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def defaults(spec: dict[str, Param]) -> dict[str, Any]:
    """The default value of every declared parameter."""
    return {name: p.default for name, p in spec.items()}
