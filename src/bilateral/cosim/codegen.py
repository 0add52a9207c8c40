"""The generated step loop: Python source specialised for one run (:func:`generated_loop`).

Value references, slots and function pointers are bound as closure constants, one batched
fmi2Set/fmi2Get call per type per FMU per step into pre-allocated ctypes arrays, the FMU's own
entry points called directly (from the library fmpy's FMU2Slave loaded): a step costs the FMI
calls plus well under a microsecond per FMU.  :mod:`.reference` is the same loop written plainly;
a test holds the two bit-identical.

Both loops are ``run(k0, k1, t0, h, b)``: steps k0 .. k1 - 1 from t = t0 + k h, row k + 1 (after
the step) recorded at buffer row ``k - b``; returns ``(k, component index or None, what, status)``
-- ``(k1, None, None, 0)`` when every step was done, else the step that stopped and why (an FMI
call's status > fmi2Warning, a non-zero ``status`` output, or ``"interrupt"``).
"""

from __future__ import annotations

import time
from ctypes import PYFUNCTYPE, byref, c_double, c_int, c_size_t, c_uint, c_void_p, cast

from fmpy.fmi1 import FMICallException

from .instances import runs_python
from .plan import RunPlan
from .rows import Tables

#: call a pythonfmu FMU's entry points keeping the GIL (see :func:`entry_point`)
HOLD_GIL_FOR_PYTHON_FMUS = True

_SETTERS = (("Real", "r", "fmi2SetReal", c_double), ("Integer", "n", "fmi2SetInteger", c_int),
            ("Boolean", "b", "fmi2SetBoolean", c_int))
_GETTERS = (("Real", "R", "fmi2GetReal", "V"), ("Integer", "N", "fmi2GetInteger", "VI"),
            ("Boolean", "B", "fmi2GetBoolean", "VI"))


def entry_point(fmu, name: str, argtypes=None, hold_gil: bool = False):
    """Our own function pointer to the FMU's entry point (fmpy's copy keeps its argtypes).

    ``hold_gil``: a ``PYFUNCTYPE`` pointer, which keeps the GIL during the call, for an FMU that
    runs Python in this interpreter (pythonfmu): its entry point takes the GIL back at once
    (``PyGILState_Ensure``), so releasing it first is two GIL hand-overs per call for nothing.
    A C FMU's calls release the GIL (other Python threads run meanwhile).
    """
    if hold_gil:
        proto = PYFUNCTYPE(c_int, *argtypes) if argtypes else PYFUNCTYPE(c_int)
        f = proto(cast(fmu.dll[name], c_void_p).value)
        if not argtypes:
            f.argtypes = None
        return f
    f = fmu.dll[name]
    f.argtypes = argtypes
    f.restype = c_int
    return f


def _string_setter(fmu, comp, conns, plan: RunPlan):
    vrs = [comp.variables[c.dst_var].valueReference for c in conns]
    srcs = [plan.values.source(c).index for c in conns]

    def set_strings(VS):
        try:
            fmu.setString(vrs, [VS[j] for j in srcs])
        except FMICallException as exc:
            return exc.status
        return 0

    return set_strings


def _string_getter(fmu, slots):
    vrs = [s.vr for s in slots]
    first = slots[0].index

    def get_strings(VS):
        try:
            vals = fmu.getString(vrs)
        except FMICallException as exc:
            return exc.status
        for j, v in enumerate(vals):
            VS[first + j] = v.decode("utf-8", "replace") if v is not None else ""
        return 0

    return get_strings


def _component_blocks(plan: RunPlan, comp, fmu, env: dict) -> tuple:
    """The set-inputs, doStep and get-outputs lines of one component; binds what they use in ``env``."""
    i = comp.index
    py = HOLD_GIL_FOR_PYTHON_FMUS and runs_python(comp)
    env[f"c{i}"] = c_void_p(fmu.component)
    set_lines, get_lines = [], []
    by_type: dict = {"Real": [], "Integer": [], "Boolean": [], "String": []}
    for conn in plan.inputs[comp.name]:
        by_type[conn.type].append(conn)
    for typ, letter, fn, ctype in _SETTERS:
        conns = by_type[typ]
        if not conns:
            continue
        m = len(conns)
        env[f"{letter}vr{i}"] = (c_uint * m)(*[comp.variables[c.dst_var].valueReference for c in conns])
        env[f"{letter}buf{i}"] = (ctype * m)()
        env[f"{letter}n{i}"] = c_size_t(m)
        env[f"{letter}set{i}"] = entry_point(fmu, fn, hold_gil=py)
        for pos, conn in enumerate(conns):
            src = plan.values.source(conn)
            expr = f"{src.table}[{src.index}]"
            if conn.transformed:
                expr = f"{expr} * {conn.factor!r} + {conn.offset!r}"
            set_lines.append(f"{letter}buf{i}[{pos}] = {expr}")
        set_lines.append(f"s = {letter}set{i}(c{i}, {letter}vr{i}, {letter}n{i}, {letter}buf{i})")
        set_lines.append(f"if s > 1: return k, {i}, {fn!r}, s")
    if by_type["String"]:
        env[f"sset{i}"] = _string_setter(fmu, comp, by_type["String"], plan)
        set_lines.append(f"s = sset{i}(VS)")
        set_lines.append(f"if s > 1: return k, {i}, 'fmi2SetString', s")
    groups = plan.values.per_comp[comp.name]
    for typ, letter, fn, table in _GETTERS:
        slots = groups[typ]
        if not slots:
            continue
        m = len(slots)
        env[f"{letter}vr{i}"] = (c_uint * m)(*[s.vr for s in slots])
        env[f"{letter}n{i}"] = c_size_t(m)
        size = 8 if typ == "Real" else 4
        env[f"{letter}ptr{i}"] = byref(env[table], slots[0].index * size)
        env[f"{letter}get{i}"] = entry_point(fmu, fn, hold_gil=py)
        get_lines.append(f"s = {letter}get{i}(c{i}, {letter}vr{i}, {letter}n{i}, {letter}ptr{i})")
        get_lines.append(f"if s > 1: return k, {i}, {fn!r}, s")
    if groups["String"]:
        env[f"sget{i}"] = _string_getter(fmu, groups["String"])
        get_lines.append(f"s = sget{i}(VS)")
        get_lines.append(f"if s > 1: return k, {i}, 'fmi2GetString', s")
    env[f"step{i}"] = entry_point(fmu, "fmi2DoStep", [c_void_p, c_double, c_double, c_int], hold_gil=py)
    step_lines = [f"s = step{i}(c{i}, t, h, 1)", f"if s > 1: return k, {i}, 'fmi2DoStep', s"]
    return set_lines, step_lines, get_lines


def loop_source(plan: RunPlan, fmus: dict, tables: Tables, env: dict, timed: bool = False) -> str:
    """Python source of ``make(**env) -> run``; fills ``env`` with the objects it binds.

    ``timed``: every component's set, doStep and get block and the recording wrapped in
    ``perf_counter_ns`` reads, accumulated in ``env["TS"]`` (3 slots per component, then one
    for the recording)."""
    env.update(V=tables.V, VI=tables.VI, VS=tables.VS, R=tables.R, RI=tables.RI, RS=tables.RS,
               Vn=tables.Vn, VIn=tables.VIn)
    comps = plan.system.components
    blocks = {c.index: _component_blocks(plan, c, fmus[c.name], env) for c in comps}
    if timed:
        env["clock"] = time.perf_counter_ns
        env["TS"] = [0] * (3 * len(comps) + 1)

        def clocked(lines, slot):
            return ["_c0 = clock()"] + lines + [f"TS[{slot}] += clock() - _c0"]

        blocks = {i: tuple(clocked(b, 3 * i + j) for j, b in enumerate(bl)) for i, bl in blocks.items()}
    body = []
    for comp, block in plan.step_sequence():
        body += ([f"# {comp.name}"] if block == 0 else []) + blocks[comp.index][block]
    values = plan.values
    rec = []
    if values.n_real:
        rec.append("R[k - b] = Vn")
    if values.n_int:
        rec.append("RI[k - b] = VIn")
    if values.n_str:
        rec.append("RS.append(list(VS))")
    body += clocked(rec, 3 * len(comps)) if timed else rec
    for comp in comps:
        if comp.status:
            s = values.slots[(comp.name, comp.status)]
            body.append(f"if VI[{s.index}]: return k + 1, {comp.index}, 'status', VI[{s.index}]")

    names = sorted(env)
    src = ["def make(" + ", ".join(names) + "):",
           "    def run(k0, k1, t0, h, b):",
           "        k = k0",
           "        try:",
           "            for k in range(k0, k1):",
           "                t = t0 + k * h"]
    src += ["                " + line for line in body]
    src += ["        except KeyboardInterrupt:",
            "            return k, None, 'interrupt', 0",
            "        return k1, None, None, 0",
            "    return run"]
    return "\n".join(src) + "\n"


def generated_loop(plan: RunPlan, fmus: dict, tables: Tables, timed: bool = False):
    """``(run, step_times)``: the compiled loop, and the list its ``timed`` clock reads add to
    (None unless ``timed``)."""
    env: dict = {}
    source = loop_source(plan, fmus, tables, env, timed)
    namespace: dict = {}
    exec(compile(source, f"<bilateral.cosim step loop: {plan.system.name}>", "exec"), namespace)
    return namespace["make"](**env), env.get("TS")
