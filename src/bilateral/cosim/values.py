"""A model variable's values: a start value parsed to its type and range, whether one may be set, its unit."""

from __future__ import annotations

import math
from typing import Any, Optional

from .errors import CosimError


def variable_unit(v) -> Optional[str]:
    """A model variable's unit, its own or its declared type's (None if neither has one)."""
    if getattr(v, "unit", None):
        return v.unit
    dt = getattr(v, "declaredType", None)
    return getattr(dt, "unit", None) if dt is not None else None


def value_type(v) -> str:
    """The FMI 2.0 type a variable's values travel as (an Enumeration's: Integer)."""
    return "Integer" if v.type == "Enumeration" else v.type


_TRUE = {"true", "1", "yes", "on"}
_FALSE = {"false", "0", "no", "off"}


#: an FMI 2.0 Integer (and an Enumeration) is a C int: Int32
INT32_MIN, INT32_MAX = -2 ** 31, 2 ** 31 - 1


def _integer_in_range(var, value: int, raw: Any, where: str) -> int:
    """``value`` if it is an Int32 and within the variable's declared min/max; else CosimError (the
    FMU would receive it wrapped to 32 bits: 4294967307 runs as 11)."""
    if not INT32_MIN <= value <= INT32_MAX:
        raise CosimError(f"{where}: {raw!r} is out of the range of an FMI 2.0 {var.type} "
                         f"({INT32_MIN} .. {INT32_MAX})")
    for bound, ok in ((getattr(var, "min", None), lambda b: value >= b), (getattr(var, "max", None),
                                                                          lambda b: value <= b)):
        if bound is None:
            continue
        try:
            b = int(float(bound))
        except (TypeError, ValueError, OverflowError):
            continue
        if not ok(b):
            raise CosimError(f"{where}: {raw!r} is outside {var.name}'s declared range "
                             f"[{var.min if var.min is not None else ''} .. "
                             f"{var.max if var.max is not None else ''}]")
    return value


def parse_value(var, raw: Any, where: str) -> Any:
    """A Python value of the variable's type from a string / number (CosimError if not); an
    Integer or Enumeration must fit an FMI 2.0 Integer (Int32) and its declared min/max."""
    if var.type in ("Integer", "Enumeration"):
        value = _parse_value(var, raw, where)
        return _integer_in_range(var, value, raw, where)
    return _parse_value(var, raw, where)


def _parse_value(var, raw: Any, where: str) -> Any:
    t = var.type
    why = f"not a valid {t} value for {var.name}"
    try:
        if t == "Real":
            if isinstance(raw, bool):
                raise ValueError
            f = float(raw)
            if math.isfinite(f):  # NaN, inf in any spelling (nan, NaN, -INF, Infinity, 1e999): refused
                return f
            why = "not a finite number (NaN and infinities are refused)"
            raise ValueError
        if t in ("Integer", "Enumeration"):
            if isinstance(raw, bool):
                raise ValueError
            if isinstance(raw, int):
                return raw
            if isinstance(raw, float):
                if raw != int(raw):
                    raise ValueError
                return int(raw)
            s = str(raw).strip()
            try:
                return int(s)
            except ValueError:
                f = float(s)
                if f != int(f):
                    raise
                return int(f)
        if t == "Boolean":
            if isinstance(raw, bool):
                return raw
            if isinstance(raw, (int, float)) and raw in (0, 1):
                return bool(raw)
            s = str(raw).strip().lower()
            if s in _TRUE:
                return True
            if s in _FALSE:
                return False
            raise ValueError
        if t == "String":
            return str(raw)
    except (TypeError, ValueError, OverflowError):
        pass
    else:
        raise CosimError(f"{where}: variable type {t} is not supported")
    raise CosimError(f"{where}: {raw!r} is {why}")


def settable(var) -> Optional[str]:
    """None if FMI 2.0 lets a start value be set before initialization; else why not."""
    if var.variability == "constant":
        return "it is a constant"
    if var.causality in ("calculatedParameter", "independent"):
        return f"its causality is {var.causality}"
    if var.causality in ("parameter", "input", "structuralParameter"):
        return None
    if var.initial in ("exact", "approx"):
        return None
    return f"it is a{'n' if var.causality[0] in 'aeiou' else ''} {var.causality} with initial={var.initial}"


#: (type of a value given, variable type) pairs a start value may cross
TYPE_OK = {
    ("Real", "Real"), ("Integer", "Integer"), ("Integer", "Real"), ("Boolean", "Boolean"),
    ("String", "String"), ("Enumeration", "Integer"), ("Integer", "Enumeration"),
    ("Enumeration", "Enumeration"),
}
