"""The initialization of a run: instantiate, set the start values, initialize with the connected
values propagated, read row 0 (the values at the start time, consistent through direct feedthrough)."""

from __future__ import annotations

from fmpy.fmi1 import FMICallException

from .errors import CosimError, FMUError, one_line
from .fmulog import FMULog, callbacks, status_name
from .instances import take_slave
from .plan import RunPlan, value_type
from .rows import Tables


def set_value(fmu, var, value) -> None:
    """One value through fmpy (FMICallException on a refusal)."""
    vr = [var.valueReference]
    t = var.type
    if t == "Real":
        fmu.setReal(vr, [float(value)])
    elif t in ("Integer", "Enumeration"):
        fmu.setInteger(vr, [int(value)])
    elif t == "Boolean":
        fmu.setBoolean(vr, [1 if value else 0])
    elif t == "String":
        fmu.setString(vr, [str(value)])
    else:  # pragma: no cover
        raise CosimError(f"{var.name}: type {t} not supported")


def get_value(fmu, var):
    """One value through fmpy (FMICallException on a refusal); a String as str."""
    vr = [var.valueReference]
    t = var.type
    if t == "Real":
        return fmu.getReal(vr)[0]
    if t in ("Integer", "Enumeration"):
        return fmu.getInteger(vr)[0]
    if t == "Boolean":
        return fmu.getBoolean(vr)[0]
    v = fmu.getString(vr)[0]
    return v.decode("utf-8", "replace") if v is not None else ""


def input_value(conn, v):
    """The value a connection delivers from its source value ``v`` (its LinearTransformation)."""
    return conn.factor * v + conn.offset if conn.transformed else v


class Failure:
    """Makes the :class:`FMUError` of a failed call during the initialization (with the FMU's last
    messages); notes an fmi2Fatal instance in ``fatal`` (it is then freed without fmi2Terminate)."""

    def __init__(self, log: FMULog, fatal: set, t0: float):
        self.log, self.fatal, self.t0 = log, fatal, t0

    def __call__(self, comp, what: str, exc: Exception) -> FMUError:
        status = getattr(exc, "status", None)
        msgs = self.log.last(comp.name)
        detail = f": {' | '.join(msgs)}" if msgs else ""
        st = f" returned {status_name(status)}" if status is not None else f" failed ({one_line(exc)})"
        if status is not None and status >= 4:
            self.fatal.add(comp.name)
        return FMUError(f"component '{comp.name}': {what}{st}{detail}", self.t0, comp.name, what, status, msgs)


def instantiate(plan: RunPlan, log: FMULog, instances: list, fail: Failure, logging_on: bool) -> dict:
    """Every component instantiated, its start values set, fmi2SetupExperiment called; returns
    ``{component name: FMU2Slave}``.  Each instance is appended to ``instances`` as soon as it
    exists (the caller frees them, whatever happens)."""
    fmus: dict = {}
    for comp in plan.system.components:
        try:
            fmu = take_slave(plan.system, comp)
        except Exception as exc:
            raise fail(comp, "loading the FMU's shared library", exc)
        log.instances.add(comp.name)
        try:
            fmu.instantiate(callbacks=callbacks(), loggingOn=logging_on)
        except Exception as exc:
            fmu.freeLibrary()
            raise fail(comp, "fmi2Instantiate", exc)
        instances.append((comp, fmu))
        fmus[comp.name] = fmu
        set_start_values(comp, fmu, plan.starts[comp.name], fail)
        try:
            fmu.setupExperiment(startTime=plan.t0, stopTime=plan.t_end)
        except FMICallException as exc:
            raise fail(comp, "fmi2SetupExperiment", exc)
    return fmus


def set_start_values(comp, fmu, values: dict, fail: Failure) -> None:
    """Set a component's start values: one fmi2Set call per type (in the resolved order within a
    type).  If a batched call fails, the values are set one by one so that the error names the
    variable."""
    batches: dict = {"Real": ([], []), "Integer": ([], []), "Boolean": ([], [])}
    singles = []
    for var, (value, origin) in values.items():
        mv = comp.variables[var]
        t = value_type(mv)
        if t in batches:
            batches[t][0].append(mv.valueReference)
            batches[t][1].append(float(value) if t == "Real" else int(value) if t == "Integer"
                                 else (1 if value else 0))
        else:
            singles.append((var, value, origin))
    try:
        for t, (vrs, vals) in batches.items():
            if vrs:
                getattr(fmu, f"set{t}")(vrs, vals)
    except FMICallException as batch_exc:
        for var, (value, origin) in values.items():
            try:
                set_value(fmu, comp.variables[var], value)
            except FMICallException as exc:
                raise fail(comp, f"setting {var} = {value!r} ({origin})", exc)
        raise fail(comp, "setting the start values", batch_exc)
    for var, value, origin in singles:
        try:
            set_value(fmu, comp.variables[var], value)
        except FMICallException as exc:
            raise fail(comp, f"setting {var} = {value!r} ({origin})", exc)


def initialize(plan: RunPlan, fmus: dict, tables: Tables, fail: Failure) -> None:
    """Initialization mode with the connected values propagated (N rounds for N components, like
    libcosim), then the values at the start time into the tables and buffer row 0."""
    system = plan.system
    for comp in system.components:
        try:
            fmus[comp.name].enterInitializationMode()
        except FMICallException as exc:
            raise fail(comp, "fmi2EnterInitializationMode", exc)
    values: dict = {}
    sources = {(c.src.name, c.src_var) for c in system.connections}
    for round_ in range(len(system.components)):
        changed = False
        for comp in plan.order:
            fmu = fmus[comp.name]
            for conn in plan.inputs[comp.name]:
                key = (conn.src.name, conn.src_var)
                if key in values:
                    try:
                        set_value(fmu, comp.variables[conn.dst_var], input_value(conn, values[key]))
                    except FMICallException as exc:
                        raise fail(comp, f"setting input {conn.dst_var} during initialization", exc)
            for (cname, var) in sources:
                if cname == comp.name:
                    try:
                        v = get_value(fmu, comp.variables[var])
                    except FMICallException as exc:
                        raise fail(comp, f"getting {var} during initialization", exc)
                    if values.get((cname, var), object()) != v:
                        changed = True
                    values[(cname, var)] = v
        if not changed and round_ > 0:
            break
    for comp in system.components:
        try:
            fmus[comp.name].exitInitializationMode()
        except FMICallException as exc:
            raise fail(comp, "fmi2ExitInitializationMode", exc)
    for comp in system.components:
        read_slots(plan, comp, fmus[comp.name], tables, fail)
    # then once more in the feedthrough order: connected inputs set from the values after
    # initialization, outputs re-read -- direct-feedthrough outputs become consistent at t0
    for comp in plan.init_order:
        fmu = fmus[comp.name]
        for conn in plan.inputs[comp.name]:
            src = plan.values.source(conn)
            try:
                set_value(fmu, comp.variables[conn.dst_var], input_value(conn, tables.table(src.table)[src.index]))
            except FMICallException as exc:
                raise fail(comp, f"setting input {conn.dst_var} at the start time", exc)
        read_slots(plan, comp, fmu, tables, fail)
    tables.record(0)


def read_slots(plan: RunPlan, comp, fmu, tables: Tables, fail: Failure) -> None:
    """Every slot of ``comp`` into the tables: one fmi2Get call per type (one by one if that
    fails, so that the error names the variable)."""
    groups = plan.values.per_comp[comp.name]
    try:
        for typ in ("Real", "Integer", "Boolean"):
            slots = groups[typ]
            if slots:
                vals = getattr(fmu, f"get{typ}")([s.vr for s in slots])
                table = tables.table(slots[0].table)
                for s, v in zip(slots, vals):
                    table[s.index] = v if typ == "Real" else int(v)
        singles = groups["String"]
    except FMICallException:
        singles = [s for s in plan.values.columns if s.comp is comp]
    for s in singles:
        try:
            v = get_value(fmu, comp.variables[s.var])
        except FMICallException as exc:
            raise fail(comp, f"getting {s.var} after initialization", exc)
        tables.table(s.table)[s.index] = int(v) if s.table == "VI" else v
