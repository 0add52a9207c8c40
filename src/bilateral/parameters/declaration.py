"""What a parameter declaration is: :class:`Param` (one parameter) and :class:`Parameters` (one model's).

A declaration states each fact about a parameter once -- name, type,
default, range (with open or closed bounds), unit, tunable or fixed, the
equation it implements, a description -- and every layer reads it: the
core's validation (:meth:`Param.check`), the dataclasses that carry the
values (:func:`dataclass_fields`), the FMU faces' variables
(:func:`bilateral.fmi.variables.from_param`), the ``.ssv`` sets and the
the variable tables of docs/variables.md (generated from the FMUs), and the native edition's tables.

Plain Python: no numpy, no FMI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterator, Optional

REAL, INTEGER, BOOLEAN, ENUMERATION = "Real", "Integer", "Boolean", "Enumeration"
TYPES = (REAL, INTEGER, BOOLEAN, ENUMERATION)
PYTHON_TYPES = {REAL: float, INTEGER: int, BOOLEAN: bool, ENUMERATION: str}


def _num(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class Range:
    """``min``/``max`` (None: unbounded); ``min_open``/``max_open``: the bound itself is excluded."""

    min: Optional[float] = None
    max: Optional[float] = None
    min_open: bool = False
    max_open: bool = False

    def contains(self, x) -> bool:
        if self.min is not None and not (x > self.min if self.min_open else x >= self.min):
            return False
        if self.max is not None and not (x < self.max if self.max_open else x <= self.max):
            return False
        return True

    def __str__(self) -> str:
        """``in [0, 1)``, ``> 0``, ``>= 1``, ``< 1``, or ``unbounded``."""
        lo, hi = self.min, self.max
        if lo is not None and hi is not None:
            return f"in {'(' if self.min_open else '['}{_num(lo)}, {_num(hi)}{')' if self.max_open else ']'}"
        if lo is not None:
            return f"{'>' if self.min_open else '>='} {_num(lo)}"
        if hi is not None:
            return f"{'<' if self.max_open else '<='} {_num(hi)}"
        return "unbounded"


ANY = Range()
POSITIVE = Range(0.0, min_open=True)
NON_NEGATIVE = Range(0.0)
UNIT_INTERVAL_OPEN = Range(0.0, 1.0, min_open=True, max_open=True)


@dataclass(frozen=True)
class Param:
    """One parameter of a model.

    ``default`` None: no model-wide default (each preset gives the value, e.g.
    the paper's per-axis gains).  ``items`` (Enumeration only): the allowed
    values, in the order an FMU numbers them 1..n.  ``equation``: where the
    parameter acts, e.g. ``"eq. 37"``; :meth:`text` appends it to the
    description as ``" (eq. 37)"``, or puts it where the description says
    ``{eq}``.
    """

    name: str
    type: str = REAL
    default: Any = None
    range: Range = ANY
    unit: Optional[str] = None
    tunable: bool = False
    equation: str = ""
    description: str = ""
    items: tuple = ()

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: type must be one of {TYPES}")
        if (self.type == ENUMERATION) != bool(self.items):
            raise ValueError(f"{self.name}: items are given for, and only for, an Enumeration")
        if self.default is not None:
            self.check(self.default)

    def text(self) -> str:
        """The description with the equation reference."""
        if "{eq}" in self.description:
            return self.description.replace("{eq}", self.equation)
        return f"{self.description} ({self.equation})" if self.equation else self.description

    def reason(self, value) -> Optional[str]:
        """Why ``value`` is not acceptable (``"must be in [0, 1)"``...), or None."""
        if self.type == ENUMERATION:
            return None if value in self.items else f"must be one of {self.items}"
        if self.type == BOOLEAN:
            return None if value in (True, False) else "must be true or false"
        try:
            finite = math.isfinite(value)
        except TypeError:
            return "must be a number"
        if not finite:
            return "must be finite"
        if self.type == INTEGER and int(value) != value:
            return f"must be a whole number {self.range}"
        if not self.range.contains(value):
            return f"must be {self.range}"
        return None

    def check(self, value, name: Optional[str] = None) -> None:
        """ValueError ``"<name> = <value> <reason>"`` when ``value`` is not acceptable."""
        why = self.reason(value)
        if why:
            raise ValueError(f"{name or self.name} = {value!r} {why}")


class Parameters:
    """One model's parameters, in declaration order; ``params["k1"]`` looks one up by name."""

    def __init__(self, *params: Param):
        self._params = tuple(params)
        self._by_name = {p.name: p for p in self._params}
        if len(self._by_name) != len(self._params):
            raise ValueError("a parameter is declared twice")

    def __iter__(self) -> Iterator[Param]:
        return iter(self._params)

    def __len__(self) -> int:
        return len(self._params)

    def __getitem__(self, name: str) -> Param:
        return self._by_name[name]

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def __add__(self, other: "Parameters") -> "Parameters":
        return Parameters(*self, *other)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self._params)

    @property
    def tunable(self) -> tuple[str, ...]:
        return tuple(p.name for p in self._params if p.tunable)

    def defaults(self) -> dict[str, Any]:
        return {p.name: p.default for p in self._params}

    def check(self, values, names=None) -> None:
        """Check every declared parameter present in ``values`` (a mapping or an object with attributes);
        ``names`` maps a parameter to the name the error should use (e.g. an FMU variable's)."""
        get = values.get if isinstance(values, dict) else lambda n, d=None: getattr(values, n, d)
        for p in self._params:
            v = get(p.name, None)
            if v is not None:
                p.check(v, (names or {}).get(p.name, p.name))


def dataclass_fields(params: Parameters) -> list:
    """``(name, type, dataclasses.field)`` for :func:`dataclasses.make_dataclass`: the declaration order,
    the declared defaults (a parameter without one is a required field)."""
    from dataclasses import field

    out = []
    for p in params:
        typ = PYTHON_TYPES[p.type]
        out.append((p.name, typ) if p.default is None else (p.name, typ, field(default=p.default)))
    return out


def declared_dataclass(name: str, params: Parameters, module: str, doc: str, *, fields=(), **methods):
    """A frozen dataclass carrying a declaration's values: the ``fields`` given (``(name, type[, field])``)
    first, then one field per declared parameter (:func:`dataclass_fields`).  Its ``validate(names=None)``
    checks the declared ranges (:meth:`Parameters.check`) unless ``methods`` gives another."""
    from dataclasses import make_dataclass

    def validate(self, names=None) -> None:
        """ValueError naming the first field outside its declared range."""
        params.check(self, names)

    namespace = {"validate": validate, "__module__": module, "__doc__": doc, **methods}
    return make_dataclass(name, [*fields, *dataclass_fields(params)], frozen=True, namespace=namespace)
