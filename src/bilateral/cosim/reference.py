"""The reference step loop: the master's co-simulation step written plainly, through fmpy.

It does what the generated loop (:mod:`.codegen`) does, call for call in the same order with the
same values -- a test holds the two bit-identical -- at several times the cost per step: fmpy's
``FMU2Slave`` methods build their ctypes arrays at every call.  Select it with
``simulate_system(..., loop="reference")`` or ``bilateral simulate --loop reference``.

One step from t (see docs/cosim.md for the sample semantics):

- ``gauss-seidel``: in the stepping order, each component gets its connected inputs from the
  current values (so a source that stepped earlier delivers its value after the step), steps,
  and its outputs become the current values;
- ``jacobi``: every component gets its inputs from the values before the step and steps; then
  every component's outputs are read.

Then the row after the step is recorded, and a non-zero ``status`` output stops the run.
"""

from __future__ import annotations

from fmpy.fmi1 import FMICallException

from .initialize import input_value
from .plan import RunPlan
from .rows import Tables


class ReferenceLoop:
    """``run(k0, k1, t0, h, b)`` as in :mod:`.codegen`, through fmpy's ``FMU2Slave`` methods."""

    def __init__(self, plan: RunPlan, fmus: dict, tables: Tables):
        self.plan, self.fmus, self.tables = plan, fmus, tables
        self.status_slots = [(comp, plan.values.slots[(comp.name, comp.status)])
                             for comp in plan.system.components if comp.status]

    def current(self, slot):
        return self.tables.table(slot.table)[slot.index]

    def set_inputs(self, comp) -> None:
        """The connected inputs of ``comp`` from the current values: one fmi2Set call per type."""
        by_type: dict = {}
        for conn in self.plan.inputs[comp.name]:
            vrs, values = by_type.setdefault(conn.type, ([], []))
            vrs.append(comp.variables[conn.dst_var].valueReference)
            values.append(input_value(conn, self.current(self.plan.values.source(conn))))
        fmu = self.fmus[comp.name]
        for typ in ("Real", "Integer", "Boolean", "String"):
            if typ in by_type:
                self.call(comp, f"fmi2Set{typ}", getattr(fmu, f"set{typ}"), *by_type[typ])

    def get_outputs(self, comp) -> None:
        """Every slot of ``comp`` into the current values: one fmi2Get call per type."""
        fmu = self.fmus[comp.name]
        for typ, slots in self.plan.values.per_comp[comp.name].items():
            if not slots:
                continue
            values = self.call(comp, f"fmi2Get{typ}", getattr(fmu, f"get{typ}"), [s.vr for s in slots])
            for s, v in zip(slots, values):
                if typ == "String":
                    v = v.decode("utf-8", "replace") if v is not None else ""
                elif typ != "Real":
                    v = int(v)
                self.tables.table(s.table)[s.index] = v

    def do_step(self, comp, t: float, h: float) -> None:
        self.call(comp, "fmi2DoStep", self.fmus[comp.name].doStep, t, h)

    @staticmethod
    def call(comp, what: str, fn, *args):
        try:
            return fn(*args)
        except FMICallException as exc:  # status > fmi2Warning
            raise _Stopped(comp.index, what, exc.status)

    def step(self, t: float, h: float) -> None:
        order = self.plan.order
        if self.plan.coupling == "gauss-seidel":
            for comp in order:
                self.set_inputs(comp)
                self.do_step(comp, t, h)
                self.get_outputs(comp)
        else:
            for comp in order:
                self.set_inputs(comp)
                self.do_step(comp, t, h)
            for comp in order:
                self.get_outputs(comp)

    def run(self, k0: int, k1: int, t0: float, h: float, b: int) -> tuple:
        k = k0
        try:
            for k in range(k0, k1):
                try:
                    self.step(t0 + k * h, h)
                except _Stopped as stop:
                    return k, stop.component, stop.what, stop.status
                self.tables.record(k - b)
                for comp, slot in self.status_slots:
                    value = self.current(slot)
                    if value:
                        return k + 1, comp.index, "status", value
        except KeyboardInterrupt:
            return k, None, "interrupt", 0
        return k1, None, None, 0


class _Stopped(Exception):
    def __init__(self, component: int, what: str, status: int):
        super().__init__(what)
        self.component, self.what, self.status = component, what, status


def reference_loop(plan: RunPlan, fmus: dict, tables: Tables):
    """``run(k0, k1, t0, h, b)``: the reference loop of a run."""
    return ReferenceLoop(plan, fmus, tables).run
