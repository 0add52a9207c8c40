"""Planning a run: the stepping order, the delays and start values of the coupling scheme, and
where every value lives (:class:`RunPlan`, made once by :func:`plan_run` before any FMU is loaded).

A run flows one way: :func:`bilateral.cosim.load_system` reads the SSP (SSD, parameter sets, FMUs)
and resolves the system and its start values; :func:`plan_run` fixes everything the run needs from
it; the initialization (:mod:`.initialize`) and a step loop (:mod:`.codegen` or
:mod:`.reference`) read only the plan; the rows go to a sink (:mod:`.rows`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Optional

from .errors import CosimError
from .order import check_coupling
from .system import System

#: the most steps a run may have (1e9 steps of the project's loop take about 2 months of wall time)
MAX_STEPS = 1e9
TYPES = ("Real", "Integer", "Boolean", "String")


def steps_between(start: float, stop: float, step: float) -> int:
    """Number of fixed steps from start to stop (CosimError unless a whole number, or above
    :data:`MAX_STEPS`)."""
    if not (math.isfinite(step) and step > 0):
        raise CosimError(f"step size {step!r} must be a positive number")
    if not (math.isfinite(start) and math.isfinite(stop)) or stop <= start:
        raise CosimError(f"stop time {stop!r} must be after the start time {start!r}")
    span = stop - start
    if span / step > MAX_STEPS:
        raise CosimError(f"{span / step:.3g} steps of {step!r} s from {start!r} to {stop!r} s: more than "
                         f"{MAX_STEPS:.0e} steps is refused (a longer step, or a shorter run)")
    n = int(round(span / step))
    if n < 1 or abs(n * step - span) > 1e-6 * step:
        raise CosimError(f"the interval {start!r} .. {stop!r} s is not a whole number of steps of "
                         f"{step!r} s ({span / step!r} steps)")
    return n


def value_type(var) -> str:
    """The FMI 2.0 get/set type of a model variable (an Enumeration is an Integer)."""
    return "Integer" if var.type == "Enumeration" else var.type


class Slot:
    """One value the master reads: ``table[index]`` holds ``comp.var`` (value reference ``vr``).

    Tables: ``V`` (Real, c_double), ``VI`` (Integer and Boolean, c_int), ``VS`` (String, str)."""

    __slots__ = ("comp", "var", "type", "vr", "table", "index")

    def __init__(self, comp, var: str, type_: str, vr: int):
        self.comp, self.var, self.type, self.vr = comp, var, type_, vr
        self.table: Optional[str] = None
        self.index: Optional[int] = None

    @property
    def column(self) -> str:
        return f"{self.comp.name}.{self.var}"


class Slots:
    """Which values are read, where they live, and the result's columns.

    Read: every output, every connected input whose connection has a LinearTransformation, the
    recorded variables and the ``status`` outputs; per component in SSD order, variables in
    modelDescription order (the column order).  Per component, its Reals are consecutive in
    ``V`` and its Integers then Booleans in ``VI`` (one batched fmi2Get call per type)."""

    def __init__(self, system: System, record: list):
        wanted: dict = {c.name: {v.name for v in c.model_description.modelVariables
                                 if v.causality == "output"} for c in system.components}
        for conn in system.connections:
            wanted[conn.src.name].add(conn.src_var)
            if conn.transformed:
                wanted[conn.dst.name].add(conn.dst_var)
        for comp, var in record:
            wanted[comp.name].add(var)
        for comp in system.components:
            if comp.status:
                wanted[comp.name].add(comp.status)
        self.slots: dict = {}  # (comp name, var) -> Slot
        self.columns: list = []  # Slot in column order
        self.per_comp: dict = {}  # comp name -> {type: [Slot]}
        n_real = n_int = n_str = 0
        for comp in system.components:
            groups: dict = {t: [] for t in TYPES}
            for v in comp.model_description.modelVariables:
                if v.name in wanted[comp.name]:
                    s = Slot(comp, v.name, value_type(comp.variables[v.name]), v.valueReference)
                    groups[s.type].append(s)
                    self.slots[(comp.name, v.name)] = s
                    self.columns.append(s)
            for s in groups["Real"]:
                s.table, s.index = "V", n_real
                n_real += 1
            for s in groups["Integer"] + groups["Boolean"]:
                s.table, s.index = "VI", n_int
                n_int += 1
            for s in groups["String"]:
                s.table, s.index = "VS", n_str
                n_str += 1
            self.per_comp[comp.name] = groups
        self.n_real, self.n_int, self.n_str = n_real, n_int, n_str

    def source(self, conn) -> Slot:
        """The slot holding a connection's source value."""
        return self.slots[(conn.src.name, conn.src_var)]


@dataclass(frozen=True, eq=False)
class RunPlan:
    """Everything a run needs, fixed before any FMU is loaded (:func:`plan_run`)."""

    system: System
    coupling: str  # "gauss-seidel" | "jacobi"
    t0: float
    h: float
    n: int  # steps
    order: tuple  # the stepping order (components)
    init_order: tuple  # the feedthrough order of the consistent start values (SSD order if none)
    inputs: dict  # component name -> connections into it (SSD order)
    delays: dict  # connection -> samples of delay the master adds on it (0 or 1)
    starts: dict  # component name -> {variable: (value, origin)}, coupling offsets included
    values: Slots

    @property
    def t_end(self) -> float:
        return self.t0 + self.n * self.h

    def step_sequence(self) -> list:
        """The blocks of one step in call order, ``(component, 0 set inputs | 1 doStep | 2 get
        slots)``: Gauss-Seidel per component in the order; Jacobi every set and doStep, then every
        get (the generated and the compiled loop follow it)."""
        if self.coupling == "gauss-seidel":
            return [(c, b) for c in self.order for b in (0, 1, 2)]
        return [(c, b) for c in self.order for b in (0, 1)] + [(c, 2) for c in self.order]


def connection_delays(connections, coupling: str, order) -> dict:
    """Samples the master adds on each connection: 1 under Jacobi, and under Gauss-Seidel 0 if the
    source steps first (forward) and 1 otherwise (backward)."""
    if coupling == "jacobi":
        return {c: 1 for c in connections}
    pos = {comp.name: i for i, comp in enumerate(order)}
    return {c: 0 if pos[c.src.name] < pos[c.dst.name] else 1 for c in connections}


def plan_run(system: System, start: Optional[float] = None, stop: Optional[float] = None,
             step: Optional[float] = None, coupling: Optional[str] = None,
             record: Iterable[str] = ()) -> RunPlan:
    """The plan of a run (CosimError, AlgebraicLoopError on bad options, before anything is loaded)."""
    t0 = system.start_time if start is None else float(start)
    t_stop = system.stop_time if stop is None else float(stop)
    h = system.step_size if step is None else float(step)
    if t_stop is None:
        raise CosimError("no stop time: give one (--stop-time) or set DefaultExperiment stopTime in the SSD")
    if h is None:
        raise CosimError("no step size: give one (--step) or add the step-size annotation "
                         "(ssc:Annotation type=\"org.bilateral.cosim\", see docs/cosim.md) to the SSD")
    coupling = check_coupling(coupling or system.coupling)
    n = steps_between(t0, t_stop, h)
    order = tuple(system.order(coupling))  # AlgebraicLoopError before anything is instantiated
    if coupling == "gauss-seidel":
        init_order = order
    else:
        try:
            init_order = tuple(system.order("gauss-seidel"))
        except CosimError:  # an algebraic loop (Jacobi): one pass in SSD order
            init_order = tuple(system.components)
    inputs = {c.name: [conn for conn in system.connections if conn.dst is c] for c in system.components}
    return RunPlan(system=system, coupling=coupling, t0=t0, h=h, n=n, order=order, init_order=init_order,
                   inputs=inputs, delays=connection_delays(system.connections, coupling, order),
                   starts=system.start_values(coupling), values=Slots(system, system.select(list(record))))
