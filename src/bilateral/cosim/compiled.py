"""The compiled step loop: whole chunks of steps in the C engine (engine/cosim_engine.c).

:func:`compiled_loop` turns the run's plan into the engine's program -- per block of
:meth:`RunPlan.step_sequence`, a batched fmi2Set/fmi2Get per type or the doStep, with the FMU's
own entry points (their addresses in the libraries fmpy's ``FMU2Slave`` loaded), the value
references, the value slots and the LinearTransformations -- and returns ``run(k0, k1, t0, h, b)``
with the generated loop's meaning (:mod:`.codegen`): the same calls in the same order with the
same arguments, so the same bits (tested against the generated and the reference loop).

The GIL.  The engine is called through ``ctypes.CDLL`` (the GIL is released for the chunk) when
every FMU is native code.  A pythonfmu FMU's entry points take the GIL themselves
(``PyGILState_Ensure`` / ``PyGILState_Release`` around every call in pythonfmu's
``PySlaveInstance.cpp``; its library imports both), as they must under fmpy, whose ``CDLL`` calls
release it too; so a plan with a pythonfmu FMU calls the engine through ``ctypes.PyDLL`` instead:
the GIL stays held for the chunk and each entry point's ``PyGILState_Ensure`` is a nested take,
no hand-over (both loops follow :data:`.codegen.HOLD_GIL_FOR_PYTHON_FMUS`).  The FMUs' log callbacks (fmpy's
ctypes callbacks) take the GIL themselves in either case.

What it does not run (:func:`unsupported` says why; the master then takes the generated loop):
String connections or recorded Strings, FMUs that are not FMI 2.0 co-simulation slaves with the
fmi2 entry points.

The library: built at ``pip install`` (setup.py), else compiled on first use into a cache
folder (:mod:`.engine.build`: one code path); only a library built from these very sources is
loaded.
"""

from __future__ import annotations

import ctypes
import os
import tempfile
import threading
from ctypes import POINTER, Structure, c_char_p, c_double, c_int, c_longlong, c_size_t, c_ubyte, c_uint, c_void_p
from pathlib import Path
from typing import Optional

from . import codegen
from .engine import build
from .instances import runs_python
from .plan import RunPlan
from .rows import Tables

#: the calls a refusal reports, by the engine's kind (BL_SET_REAL ... BL_STATUS)
WHAT = ("fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean",
        "fmi2DoStep", "status")
_SET = {"Real": 0, "Integer": 1, "Boolean": 2}
_GET = {"Real": 3, "Integer": 4, "Boolean": 5}
DO_STEP = 6
ABI = 1


class Op(Structure):
    _fields_ = [("kind", c_int), ("component", c_int), ("instance", c_void_p), ("fn", c_void_p), ("n", c_size_t),
                ("vr", POINTER(c_uint)), ("src", POINTER(c_int)), ("factor", POINTER(c_double)),
                ("offset", POINTER(c_double)), ("transformed", POINTER(c_ubyte)), ("rbuf", POINTER(c_double)),
                ("ibuf", POINTER(c_int)), ("first", c_size_t)]


class Loop(Structure):
    _fields_ = [("ops", POINTER(Op)), ("nops", c_size_t), ("V", POINTER(c_double)), ("nV", c_size_t),
                ("VI", POINTER(c_int)), ("nVI", c_size_t), ("R", POINTER(c_double)), ("RI", POINTER(c_int)),
                ("status_slot", POINTER(c_size_t)), ("status_component", POINTER(c_int)), ("nstatus", c_size_t),
                ("op_ns", POINTER(c_longlong))]


class Stop(Structure):
    _fields_ = [("k", c_longlong), ("component", c_int), ("what", c_int), ("status", c_int)]


_LOCK = threading.Lock()
_LIBRARY: dict = {}  # "path" | "error" -> the loaded library's path, or why there is none


def cache_dir() -> Path:
    """Where a library compiled on first use goes: ``$BILATERAL_ENGINE_CACHE``, else the user's
    cache folder (``$XDG_CACHE_HOME`` or ``~/.cache``)/bilateral/engine-<digest>."""
    env = os.environ.get("BILATERAL_ENGINE_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "bilateral" / f"engine-{build.source_digest()}"


def _matches(path: Path, digest: str) -> bool:
    try:
        lib = ctypes.CDLL(str(path))
        lib.bl_cosim_source_digest.restype = c_char_p
        return lib.bl_cosim_abi() == ABI and lib.bl_cosim_source_digest().decode() == digest
    except (OSError, AttributeError):
        return False


def library_path() -> Path:
    """The engine's library built from the current sources: the installed one, else the cached
    one, else compiled now into the cache (RuntimeError with the reasons if it cannot be)."""
    with _LOCK:
        if "path" in _LIBRARY:
            return _LIBRARY["path"]
        if "error" in _LIBRARY:
            raise RuntimeError(_LIBRARY["error"])
        digest = build.source_digest()
        name = build.library_name()
        for candidate in (build.HERE / name, cache_dir() / name):
            if candidate.is_file() and _matches(candidate, digest):
                _LIBRARY["path"] = candidate
                return candidate
        errors = []
        for folder in (cache_dir(), Path(tempfile.gettempdir()) / f"bilateral-engine-{digest}"):
            try:
                path = build.compile_library(folder / name)
            except (RuntimeError, OSError) as exc:
                errors.append(str(exc))
                continue
            if _matches(path, digest):
                _LIBRARY["path"] = path
                return path
            errors.append(f"{path}: built, but does not load")
        _LIBRARY["error"] = "; ".join(errors)
        raise RuntimeError(_LIBRARY["error"])


def available() -> Optional[str]:
    """None if the engine can be loaded, else why not."""
    try:
        library_path()
    except RuntimeError as exc:
        return str(exc)
    return None


def unsupported(plan: RunPlan, fmus: Optional[dict] = None) -> Optional[str]:
    """Why the compiled loop cannot run ``plan`` (None if it can)."""
    if plan.values.n_str or any(c.type == "String" for c in plan.system.connections):
        return "String values are not handled by the compiled loop"
    for comp in plan.system.components:
        md = comp.model_description
        if getattr(md, "fmiVersion", "2.0") != "2.0" or md.coSimulation is None:
            return f"component '{comp.name}' is not an FMI 2.0 co-simulation FMU"
        if fmus is not None and not hasattr(fmus[comp.name], "dll"):
            return f"component '{comp.name}' has no fmi2 library handle"
    return None


def _address(fmu, name: str) -> int:
    return ctypes.cast(fmu.dll[name], c_void_p).value


class CompiledLoop:
    """The engine's program for one run and the arrays it points into (kept alive here)."""

    def __init__(self, plan: RunPlan, fmus: dict, tables: Tables, timed: bool = False):
        why = unsupported(plan, fmus)
        if why:
            raise RuntimeError(why)
        path = library_path()
        hold_gil = codegen.HOLD_GIL_FOR_PYTHON_FMUS and any(runs_python(c) for c in plan.system.components)
        lib = (ctypes.PyDLL if hold_gil else ctypes.CDLL)(str(path))
        self.engine = lib.bl_cosim_run
        self.engine.argtypes = [POINTER(Loop), c_longlong, c_longlong, c_double, c_double, c_longlong,
                                POINTER(Stop)]
        self.engine.restype = c_int
        self.plan, self.tables = plan, tables
        self.keep: list = []
        ops = []
        self.op_component: list = []  # per op: (component index, block)
        for comp, block in plan.step_sequence():
            fmu = fmus[comp.name]
            for op in self._ops(comp, block, fmu):
                ops.append(op)
                self.op_component.append((comp.index, block))
        self.ops = (Op * max(1, len(ops)))(*ops)
        values = plan.values
        status = [(values.slots[(c.name, c.status)].index, c.index) for c in plan.system.components if c.status]
        self.status_slot = (c_size_t * max(1, len(status)))(*[s for s, _ in status])
        self.status_component = (c_int * max(1, len(status)))(*[c for _, c in status])
        self.op_ns = (c_longlong * (len(ops) + 1))() if timed else None
        self.loop = Loop(ops=self.ops, nops=len(ops), V=ctypes.cast(tables.V, POINTER(c_double)), nV=values.n_real,
                         VI=ctypes.cast(tables.VI, POINTER(c_int)), nVI=values.n_int,
                         R=tables.R.ctypes.data_as(POINTER(c_double)), RI=tables.RI.ctypes.data_as(POINTER(c_int)),
                         status_slot=self.status_slot, status_component=self.status_component, nstatus=len(status),
                         op_ns=self.op_ns)
        self.stop = Stop()
        self.times = [0] * (3 * len(plan.system.components) + 1) if timed else None

    def _array(self, ctype, values):
        a = (ctype * max(1, len(values)))(*values)
        self.keep.append(a)
        return a

    def _ops(self, comp, block: int, fmu) -> list:
        """The engine's operations of one block of one component (as codegen's _component_blocks)."""
        c = fmu.component
        if block == 1:
            return [Op(kind=DO_STEP, component=comp.index, instance=c, fn=_address(fmu, "fmi2DoStep"))]
        out = []
        if block == 0:
            by_type: dict = {"Real": [], "Integer": [], "Boolean": []}
            for conn in self.plan.inputs[comp.name]:
                by_type[conn.type].append(conn)
            for typ, conns in by_type.items():
                if not conns:
                    continue
                m = len(conns)
                op = Op(kind=_SET[typ], component=comp.index, instance=c, fn=_address(fmu, f"fmi2Set{typ}"), n=m,
                        vr=self._array(c_uint, [comp.variables[x.dst_var].valueReference for x in conns]),
                        src=self._array(c_int, [self.plan.values.source(x).index for x in conns]))
                if typ == "Real":
                    op.rbuf = self._array(c_double, [0.0] * m)
                    if any(x.transformed for x in conns):
                        op.transformed = self._array(c_ubyte, [1 if x.transformed else 0 for x in conns])
                        op.factor = self._array(c_double, [float(x.factor) if x.transformed else 1.0 for x in conns])
                        op.offset = self._array(c_double, [float(x.offset) if x.transformed else 0.0 for x in conns])
                else:
                    op.ibuf = self._array(c_int, [0] * m)
                out.append(op)
            return out
        groups = self.plan.values.per_comp[comp.name]
        for typ in ("Real", "Integer", "Boolean"):
            slots = groups[typ]
            if slots:
                out.append(Op(kind=_GET[typ], component=comp.index, instance=c, fn=_address(fmu, f"fmi2Get{typ}"),
                              n=len(slots), vr=self._array(c_uint, [s.vr for s in slots]), first=slots[0].index))
        return out

    def run(self, k0: int, k1: int, t0: float, h: float, b: int) -> tuple:
        """Steps k0 .. k1 - 1 (see :mod:`.codegen`): ``(k, component index or None, what, status)``."""
        stopped = self.engine(ctypes.byref(self.loop), k0, k1, t0, h, b, ctypes.byref(self.stop))
        if self.op_ns is not None:
            self._add_times()
        st = self.stop
        if not stopped:
            return k1, None, None, 0
        return st.k, st.component, WHAT[st.what], st.status

    def _add_times(self) -> None:
        """The engine's per-operation ns into the generated loop's layout (set, doStep, get per
        component, then the recording), and the accumulators back to 0."""
        for j, (ci, block) in enumerate(self.op_component):
            self.times[3 * ci + block] += self.op_ns[j]
            self.op_ns[j] = 0
        self.times[-1] += self.op_ns[len(self.op_component)]
        self.op_ns[len(self.op_component)] = 0


def compiled_loop(plan: RunPlan, fmus: dict, tables: Tables, timed: bool = False):
    """``(run, step_times)`` as :func:`.codegen.generated_loop` (RuntimeError if it cannot run)."""
    loop = CompiledLoop(plan, fmus, tables, timed)
    return loop.run, loop.times
