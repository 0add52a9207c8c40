"""The single declaration of an FMU's variables.

A face declares its variables once, as a tuple of :class:`Var` passed to
:func:`declare`.  Everything else is derived from that one declaration:

- the pythonfmu registration (value references = declaration order, 0-based),
- the run-time checks in :class:`bilateral.fmi.face.FmuFace` (finite values,
  min/max, enumeration range, fixed parameters, who may set what and when),
- the modelDescription.xml post-processing in :mod:`bilateral.build.modeldesc`
  (units, min/max, descriptions, enumeration types, ModelStructure).

Only numbers/strings live here; nothing imports pythonfmu, so the build
script and the tests can read a declaration without an FMU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator, Optional

CAUSALITIES = ("parameter", "input", "output")
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
VARIABILITIES = ("constant", "fixed", "tunable", "discrete", "continuous")
INITIALS = ("exact", "approx", "calculated")

#: Units the post-processor knows how to define, as SI base-unit exponents.
#: Add a unit here before a declaration uses it (``declare`` refuses unknown units).
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "s": {"s": 1},
    "Hz": {"s": -1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
}


@dataclass(frozen=True)
class Var:
    """One FMU variable.

    ``min``/``max`` are inclusive (as in FMI) unless ``min_exclusive`` /
    ``max_exclusive`` is set; an exclusive bound is still written to the XML
    as min/max (the nearest thing FMI 2.0 can say) and enforced strictly at
    run time.

    ``depends`` (outputs only) names the inputs the output depends on at a
    communication point (ModelStructure/Outputs); ``()`` means no direct
    feedthrough, ``None`` means "depends on all inputs" (attribute omitted).

    ``items`` (Enumeration only) are the item names for the values 1..n;
    ``enum_type`` names the generated SimpleType.
    """

    name: str
    causality: str
    type: str = "Real"
    start: Any = None
    description: str = ""
    unit: Optional[str] = None
    quantity: Optional[str] = None
    min: Optional[float] = None
    max: Optional[float] = None
    min_exclusive: bool = False
    max_exclusive: bool = False
    variability: Optional[str] = None
    initial: Optional[str] = None
    depends: Optional[tuple] = ()
    items: tuple = ()
    enum_type: Optional[str] = None

    def __post_init__(self):
        # derive the defaults (frozen: go through object.__setattr__)
        def put(name, value):
            object.__setattr__(self, name, value)

        if self.causality not in CAUSALITIES:
            raise ValueError(f"{self.name}: causality must be one of {CAUSALITIES}")
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: type must be one of {TYPES}")
        if self.variability is None:
            if self.causality == "parameter":
                put("variability", "fixed")
            else:
                put("variability", "continuous" if self.type == "Real" else "discrete")
        if self.variability not in VARIABILITIES:
            raise ValueError(f"{self.name}: variability must be one of {VARIABILITIES}")
        if self.causality == "parameter" and self.variability not in ("fixed", "tunable"):
            # fmpy refuses parameter + continuous (measured): insist on fixed/tunable
            raise ValueError(f"{self.name}: a parameter must be fixed or tunable")
        if self.type != "Real" and self.variability == "continuous":
            raise ValueError(f"{self.name}: only Real variables can be continuous")
        if self.initial is None:
            if self.causality == "parameter":
                put("initial", "exact")
            elif self.causality == "output":
                put("initial", "calculated")
        if self.initial is not None and self.initial not in INITIALS:
            raise ValueError(f"{self.name}: initial must be one of {INITIALS}")
        if self.causality == "input" and self.initial is not None:
            raise ValueError(f"{self.name}: inputs take no 'initial' attribute")
        needs_start = self.causality in ("parameter", "input") or self.initial in ("exact", "approx")
        if needs_start and self.start is None:
            raise ValueError(f"{self.name}: a start value is required")
        if self.initial == "calculated" and self.start is not None:
            raise ValueError(f"{self.name}: initial='calculated' must not have a start value")
        if self.type == "Enumeration":
            if not self.items:
                raise ValueError(f"{self.name}: an Enumeration needs items")
            if self.enum_type is None:
                put("enum_type", self.name[:1].upper() + self.name[1:] + "Kind")
            put("min", 1 if self.min is None else self.min)
            put("max", len(self.items) if self.max is None else self.max)
        elif self.items:
            raise ValueError(f"{self.name}: items are for Enumeration variables only")
        if self.unit is not None:
            if self.type != "Real":
                raise ValueError(f"{self.name}: only Real variables carry a unit")
            if self.unit not in UNITS:
                raise ValueError(f"{self.name}: unit {self.unit!r} is not in bilateral.fmi.variables.UNITS")
        if self.causality != "output":
            put("depends", None)
        elif self.depends is not None:
            put("depends", tuple(self.depends))
        if self.type in ("Boolean", "String") and (self.min is not None or self.max is not None):
            raise ValueError(f"{self.name}: {self.type} takes no min/max")
        if self.start is not None:
            reason = self.check_value(self.start)
            if reason:
                raise ValueError(f"{self.name}: start value {self.start!r}: {reason}")

    # -- value checks shared by the run-time face and the build ----------------
    def coerce(self, value):
        """Convert a value to the Python type of this variable (may raise)."""
        t = self.type
        if t == "Real":
            return float(value)
        if t in ("Integer", "Enumeration"):
            if isinstance(value, float):
                if not value.is_integer():
                    raise ValueError("not an integer")
            return int(value)
        if t == "Boolean":
            return bool(value)
        return str(value)

    def check_value(self, value) -> Optional[str]:
        """Return why ``value`` is not acceptable for this variable, or None."""
        if self.type == "Real":
            try:
                x = float(value)
            except (TypeError, ValueError):
                return f"{value!r} is not a number"
            if math.isnan(x):
                return "NaN is not a valid value"
            if math.isinf(x):
                return f"{x} is not finite"
        elif self.type in ("Integer", "Enumeration"):
            try:
                x = self.coerce(value)
            except (TypeError, ValueError):
                return f"{value!r} is not an integer"
        else:
            return None
        if self.min is not None:
            if self.min_exclusive and not x > self.min:
                return f"must be > {self.min}"
            if not self.min_exclusive and not x >= self.min:
                return f"must be >= {self.min}"
        if self.max is not None:
            if self.max_exclusive and not x < self.max:
                return f"must be < {self.max}"
            if not self.max_exclusive and not x <= self.max:
                return f"must be <= {self.max}"
        return None

    @property
    def pythonfmu_type(self) -> str:
        """pythonfmu has no Enumeration: it is registered as Integer."""
        return "Integer" if self.type == "Enumeration" else self.type

    def item(self, value: int) -> str:
        """The item name of an Enumeration value."""
        return self.items[int(value) - 1]


@dataclass(frozen=True)
class Variables:
    """An ordered, checked set of :class:`Var`; index = value reference."""

    vars: tuple
    by_name: dict = field(compare=False, repr=False, default_factory=dict)

    def __iter__(self) -> Iterator[Var]:
        return iter(self.vars)

    def __len__(self) -> int:
        return len(self.vars)

    def __getitem__(self, name: str) -> Var:
        return self.by_name[name]

    def __contains__(self, name: str) -> bool:
        return name in self.by_name

    def vr(self, name: str) -> int:
        """Value reference of a variable (its position in the declaration)."""
        return self.vars.index(self.by_name[name])

    def index(self, name: str) -> int:
        """1-based XML index of a variable (ModelStructure uses these)."""
        return self.vr(name) + 1

    def of(self, causality: str) -> list[Var]:
        return [v for v in self.vars if v.causality == causality]

    def starts(self) -> dict[str, Any]:
        return {v.name: v.start for v in self.vars}


def from_param(param, name: Optional[str] = None, description: Optional[str] = None, start: Any = None,
               **var_fields) -> Var:
    """A parameter :class:`Var` from a declaration (:class:`bilateral.parameters.Param`): its type, start
    (``param.default`` unless ``start`` is given; an Enumeration item becomes its number 1..n), range, unit,
    variability (tunable or fixed), items and description (``param.text()`` unless ``description`` is
    given).  ``var_fields``: further :class:`Var` fields (``enum_type``, ``quantity``, ...)."""
    if start is None:
        start = param.default
    if param.type == "Enumeration" and isinstance(start, str):
        start = param.items.index(start) + 1
    r = param.range
    return Var(name or param.name, "parameter", param.type, start=start,
               description=param.text() if description is None else description, unit=param.unit,
               min=r.min, max=r.max, min_exclusive=r.min_open, max_exclusive=r.max_open,
               variability="tunable" if param.tunable else "fixed", items=param.items, **var_fields)


def declare(*variables: Var | Iterable[Var]) -> Variables:
    """Check and freeze a declaration (names unique, dependencies exist)."""
    flat: list[Var] = []
    for v in variables:
        if isinstance(v, Var):
            flat.append(v)
        else:
            flat.extend(v)
    by_name: dict[str, Var] = {}
    for v in flat:
        if v.name in by_name:
            raise ValueError(f"variable {v.name!r} declared twice")
        if not v.name.replace("_", "a").isalnum() or v.name[0].isdigit():
            raise ValueError(f"variable name {v.name!r} is not a plain identifier")
        by_name[v.name] = v
    for v in flat:
        for dep in v.depends or ():
            if dep not in by_name or by_name[dep].causality != "input":
                raise ValueError(f"{v.name}: dependency {dep!r} is not a declared input")
    enum_types: dict[str, tuple] = {}
    for v in flat:
        if v.type == "Enumeration":
            if enum_types.setdefault(v.enum_type, v.items) != v.items:
                raise ValueError(f"enumeration type {v.enum_type!r} declared with different items")
    return Variables(tuple(flat), by_name)
