"""The fixed-step master: ``simulate_system(system, ...)``.

Per run: instantiate every component through fmpy's ``FMU2Slave`` (with a
logger callback that keeps the FMUs' messages), set the resolved start
values, ``setupExperiment``, ``enterInitializationMode``, propagate the
connected values through the initialization (N rounds for N components, like
libcosim), ``exitInitializationMode``, read the values at the start time
(row 0), then step.

Sample semantics (see docs/cosim.md).  Let y(t_j) be an output's value at
communication point t_j = t0 + j*h (after the source's doStep(t_{j-1}, h), or
after initialization for j = 0).  In doStep(t_k, h) a connected input holds

- ``jacobi``: y(t_k) for every connection (every FMU steps on the previous
  outputs, like libcosim's fixed-step algorithm);
- ``gauss-seidel``: y(t_{k+1}) if the source comes earlier in the order
  (forward connection), y(t_k) otherwise (backward connection).

Row j of the result holds every recorded value at t_j (time stamps are the
communication points *after* the step, unlike fmpy's simulate_ssp, which
stamps a row with the step's start time).

The step loop is generated Python source specialised for the system (value
references, slots and function pointers bound as closure constants, one
batched set/get per type per FMU per step, pre-allocated ctypes arrays, the
FMU's own entry points called directly -- the library fmpy's FMU2Slave
loaded), so a step costs the FMI calls plus well under a microsecond per FMU.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time as _time
import weakref
from ctypes import PYFUNCTYPE, byref, c_double, c_int, c_size_t, c_uint, c_void_p, cast
from typing import Callable, Iterable, Optional

import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from .errors import CosimError, Diverged, FMUError, Interrupted, one_line
from .system import System, check_coupling

STATUS_NAMES = ["fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending"]
_HOLD_GIL = True  # see _cfunc
_DTYPES = {"Real": np.float64, "Integer": np.int32, "Boolean": np.bool_, "String": object}


def ft(t: float) -> str:
    """A time for messages: 0.026, not 0.026000000000000002."""
    return f"{t:.12g}"


def _status_name(s: int) -> str:
    return STATUS_NAMES[s] if 0 <= s < len(STATUS_NAMES) else f"status {s}"


class FMULog:
    """FMU log messages of one run, per instance name (fed by the process-wide logger)."""

    def __init__(self, echo: Optional[Callable[[str], None]] = None):
        self.messages: list = []  # (instance, status, category, message)
        self.echo = echo
        self.instances: set = set()

    def add(self, inst: str, status: int, cat: str, msg: str) -> None:
        self.messages.append((inst, status, cat, msg))
        if len(self.messages) > 10000:
            del self.messages[:5000]
        if self.echo is not None:
            self.echo(f"[{inst}] {_status_name(status)}: {msg}")

    def last(self, instance: str, n: int = 3) -> list:
        mine = [m for m in self.messages if m[0] == instance]
        bad = [m for m in mine if m[1] >= 2] or [m for m in mine if m[1] >= 1] or mine
        return [m[3] for m in bad[-n:]]


# The FMUs are instantiated with the project's one process-wide callbacks struct
# (bilateral.fmi.host.callbacks: no fmpy logger proxy, see there); its messages are
# dispatched to the FMULogs of the runs under way.
_ACTIVE_LOGS: list = []


def _to_logs(inst: str, status: int, cat: str, msg: str) -> None:
    for log in list(_ACTIVE_LOGS):
        if inst in log.instances:
            log.add(inst, status, cat, msg)


def _callbacks():
    from bilateral.fmi import host

    host.add_listener(_to_logs)
    return host.callbacks()


# -------------------------------------------------------------------- plan
class _Slot:
    __slots__ = ("comp", "var", "type", "vr", "table", "index")

    def __init__(self, comp, var, type_, vr):
        self.comp, self.var, self.type, self.vr = comp, var, type_, vr
        self.table = self.index = None


def _vtype(v) -> str:
    return "Integer" if v.type == "Enumeration" else v.type


class _Plan:
    """Slots (which values are read, where they live) and the columns of the result."""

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
        self.slots: dict = {}  # (comp name, var) -> _Slot
        self.columns: list = []  # _Slot in column order
        n_real = n_int = n_str = 0
        self.per_comp: dict = {}
        for comp in system.components:
            order = [v.name for v in comp.model_description.modelVariables if v.name in wanted[comp.name]]
            groups = {"Real": [], "Integer": [], "Boolean": [], "String": []}
            for name in order:
                v = comp.variables[name]
                s = _Slot(comp, name, _vtype(v), v.valueReference)
                groups[s.type].append(s)
                self.slots[(comp.name, name)] = s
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


# ----------------------------------------------------------------- codegen
def _gen_loop(system: System, order: list, coupling: str, plan: _Plan, env: dict,
              timed: bool = False) -> str:
    """Python source of ``make(env) -> run(k0, k1, t0, h, b)``; fills env with the objects it binds.

    ``run`` records row k + 1 (after the step from t0 + k h) at ``R[k - b]`` (a chunk buffer whose
    first row is row b + 1).

    ``timed``: wrap every component's set, doStep and get block and the recording in
    ``perf_counter_ns`` reads, accumulated in ``env["TS"]`` (3 slots per component, then one for
    the recording), for :func:`simulate_system`'s ``profile``."""
    idx = {c.name: i for i, c in enumerate(system.components)}
    set_blocks, step_blocks, get_blocks = {}, {}, {}
    for comp in system.components:
        i = idx[comp.name]
        fmu = env[f"fmu{i}"]
        py = _HOLD_GIL and _runs_python(comp)
        env[f"c{i}"] = c_void_p(fmu.component)
        L_set, L_get = [], []
        into = [c for c in system.connections if c.dst is comp]
        by_type = {"Real": [], "Integer": [], "Boolean": [], "String": []}
        for conn in into:
            by_type[conn.type].append(conn)
        for typ, letter, fn, ctype in (("Real", "r", "fmi2SetReal", c_double),
                                       ("Integer", "n", "fmi2SetInteger", c_int),
                                       ("Boolean", "b", "fmi2SetBoolean", c_int)):
            conns = by_type[typ]
            if not conns:
                continue
            m = len(conns)
            env[f"{letter}vr{i}"] = (c_uint * m)(*[comp.variables[c.dst_var].valueReference for c in conns])
            env[f"{letter}buf{i}"] = (ctype * m)()
            env[f"{letter}n{i}"] = c_size_t(m)
            env[f"{letter}set{i}"] = _cfunc(fmu, fn, hold_gil=py)
            for pos, conn in enumerate(conns):
                src = plan.slots[(conn.src.name, conn.src_var)]
                expr = f"{src.table}[{src.index}]"
                if conn.transformed:
                    expr = f"{expr} * {conn.factor!r} + {conn.offset!r}"
                elif typ == "Boolean":
                    expr = f"{expr}"
                L_set.append(f"{letter}buf{i}[{pos}] = {expr}")
            L_set.append(f"s = {letter}set{i}(c{i}, {letter}vr{i}, {letter}n{i}, {letter}buf{i})")
            L_set.append(f"if s > 1: return k, {i}, {fn!r}, s")
        if by_type["String"]:
            env[f"sset{i}"] = _string_setter(fmu, comp, by_type["String"], plan)
            L_set.append(f"s = sset{i}(VS)")
            L_set.append(f"if s > 1: return k, {i}, 'fmi2SetString', s")
        groups = plan.per_comp[comp.name]
        for typ, letter, fn, table in (("Real", "R", "fmi2GetReal", "V"),
                                       ("Integer", "N", "fmi2GetInteger", "VI"),
                                       ("Boolean", "B", "fmi2GetBoolean", "VI")):
            slots = groups[typ]
            if not slots:
                continue
            m = len(slots)
            env[f"{letter}vr{i}"] = (c_uint * m)(*[s.vr for s in slots])
            env[f"{letter}n{i}"] = c_size_t(m)
            size = 8 if typ == "Real" else 4
            env[f"{letter}ptr{i}"] = byref(env[table], slots[0].index * size)
            env[f"{letter}get{i}"] = _cfunc(fmu, fn, hold_gil=py)
            L_get.append(f"s = {letter}get{i}(c{i}, {letter}vr{i}, {letter}n{i}, {letter}ptr{i})")
            L_get.append(f"if s > 1: return k, {i}, {fn!r}, s")
        if groups["String"]:
            env[f"sget{i}"] = _string_getter(fmu, groups["String"])
            L_get.append(f"s = sget{i}(VS)")
            L_get.append(f"if s > 1: return k, {i}, 'fmi2GetString', s")
        env[f"step{i}"] = _cfunc(fmu, "fmi2DoStep", [c_void_p, c_double, c_double, c_int], hold_gil=py)
        set_blocks[i] = L_set
        step_blocks[i] = [f"s = step{i}(c{i}, t, h, 1)", f"if s > 1: return k, {i}, 'fmi2DoStep', s"]
        get_blocks[i] = L_get

    if timed:
        env["clock"] = _time.perf_counter_ns
        env["TS"] = [0] * (3 * len(system.components) + 1)

        def clocked(lines, slot):
            return ["_c0 = clock()"] + lines + [f"TS[{slot}] += clock() - _c0"]

        for i in set_blocks:
            set_blocks[i] = clocked(set_blocks[i], 3 * i)
            step_blocks[i] = clocked(step_blocks[i], 3 * i + 1)
            get_blocks[i] = clocked(get_blocks[i], 3 * i + 2)
    body = []
    seq = [idx[c.name] for c in order]
    if coupling == "gauss-seidel":
        for i in seq:
            body += [f"# {system.components[i].name}"] + set_blocks[i] + step_blocks[i] + get_blocks[i]
    else:
        for i in seq:
            body += [f"# {system.components[i].name}"] + set_blocks[i] + step_blocks[i]
        for i in seq:
            body += get_blocks[i]
    rec = []
    if plan.n_real:
        rec.append("R[k - b] = Vn")
    if plan.n_int:
        rec.append("RI[k - b] = VIn")
    if plan.n_str:
        rec.append("RS.append(list(VS))")
    body += clocked(rec, 3 * len(system.components)) if timed else rec
    for comp in system.components:
        if comp.status:
            s = plan.slots[(comp.name, comp.status)]
            body.append(f"if VI[{s.index}]: return k + 1, {idx[comp.name]}, 'status', VI[{s.index}]")

    names = sorted(k for k in env if not k.startswith("fmu"))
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


def _cfunc(fmu: FMU2Slave, name: str, argtypes=None, hold_gil: bool = False):
    """Our own function pointer to the FMU's entry point (fmpy's copy keeps its argtypes).

    ``hold_gil``: a ``PYFUNCTYPE`` pointer, which keeps the GIL during the call, for an FMU that
    runs Python in this interpreter (pythonfmu): its entry point takes the GIL back at once
    (``PyGILState_Ensure``), so releasing it first is two GIL hand-overs per call for nothing.
    A C FMU's calls release the GIL as before (other Python threads run meanwhile).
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


def _runs_python(comp) -> bool:
    """A pythonfmu FMU: its slave is Python code run by this process's interpreter."""
    return os.path.isfile(os.path.join(comp.unzipdir, "resources", "slavemodule.txt"))


def _string_setter(fmu, comp, conns, plan):
    vrs = [comp.variables[c.dst_var].valueReference for c in conns]
    srcs = [plan.slots[(c.src.name, c.src_var)].index for c in conns]

    def sset(VS):
        try:
            fmu.setString(vrs, [VS[j] for j in srcs])
        except FMICallException as exc:
            return exc.status
        return 0

    return sset


def _string_getter(fmu, slots):
    vrs = [s.vr for s in slots]
    first = slots[0].index

    def sget(VS):
        try:
            vals = fmu.getString(vrs)
        except FMICallException as exc:
            return exc.status
        for j, v in enumerate(vals):
            VS[first + j] = v.decode("utf-8", "replace") if v is not None else ""
        return 0

    return sget


# ------------------------------------------------------------------ helpers
def _set_value(fmu, var, value):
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


def _get_value(fmu, var):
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


#: the most steps a run may have (1e9 steps of the project's loop take about 2 months of wall time)
MAX_STEPS = 1e9
#: rows recorded in memory before they are handed to the sink (about 2 s of wall time at most)
CHUNK_ROWS = 4096
FLUSH_S = 2.0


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


class ProgressBar:
    """A progress bar on stderr, shown once a run has taken more than ``delay`` seconds."""

    DELAY = 1.0

    def __init__(self, stream=None, delay: Optional[float] = None, width: int = 30, force: bool = False):
        self.stream = stream or sys.stderr
        self.delay = self.DELAY if delay is None else delay
        self.width = width
        self.enabled = force or getattr(self.stream, "isatty", lambda: False)()
        self.t_start = _time.perf_counter()
        self.shown = False
        self._last = 0.0

    def __call__(self, k: int, n: int, t: float, t1: float) -> None:
        if not self.enabled:
            return
        now = _time.perf_counter()
        el = now - self.t_start
        if el < self.delay or (now - self._last < 0.1 and k < n):
            return
        self._last = now
        frac = k / n if n else 1.0
        eta = el / frac * (1 - frac) if frac > 0 else float("inf")
        self.draw(frac, f"{100 * frac:5.1f}%  t = {t:.4g} s  elapsed {el:.1f} s  eta {eta:.1f} s ")

    def draw(self, frac: float, text: str) -> None:
        """Redraw the bar at ``frac`` (0..1) followed by ``text`` (the one drawing routine of
        every progress bar in the project: runs, campaigns, the report)."""
        fill = int(round(self.width * frac))
        self.stream.write(f"\r[{'#' * fill}{'.' * (self.width - fill)}] {text}")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False


# -------------------------------------------------------------------- run
class StopSignals:
    """SIGINT, SIGTERM and SIGHUP during a run only set a flag, checked between chunks of steps.

    A KeyboardInterrupt raised while a pythonfmu FMU's Python code runs (doStep
    executes in this interpreter) escapes the slave callback, and pythonfmu
    then frees the instance twice: the process crashes later.  A handler that
    raises nothing also means the writing of results, the sidecar and the
    cleanup of temporary files are never cut short.  So every stop signal is
    alike: the first one asks the run to stop at the next chunk boundary
    (<= ~0.1 s), the signals after it are counted and change nothing (the stop
    is under way).  ``signum`` is the first signal's number (exit status
    128 + signum, the shell's convention).

    Installed by the CLI for the whole command; :func:`simulate_system` uses
    the one installed (or installs its own for the run).  Only in the main
    thread (elsewhere a no-op: signals go to the main thread).
    """

    SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")
    active: "Optional[StopSignals]" = None

    def __init__(self):
        self.signum: Optional[int] = None
        self.count = 0
        self._old: dict = {}

    @property
    def hit(self) -> bool:
        return self.signum is not None

    @property
    def name(self) -> str:
        import signal

        return signal.Signals(self.signum).name if self.signum is not None else ""

    def _handler(self, signum, frame):
        self.count += 1
        if self.signum is None:
            self.signum = signum

    def install(self) -> "StopSignals":
        import signal

        if threading.current_thread() is not threading.main_thread() or StopSignals.active is not None:
            return self
        for name in self.SIGNALS:
            sig = getattr(signal, name, None)
            if sig is None:  # pragma: no cover - not on this platform
                continue
            try:
                self._old[sig] = signal.signal(sig, self._handler)
            except (ValueError, OSError):  # pragma: no cover
                pass
        if self._old:
            StopSignals.active = self
        return self

    def restore(self) -> None:
        import signal

        for sig, old in self._old.items():
            try:
                signal.signal(sig, old if old is not None else signal.SIG_DFL)
            except (ValueError, OSError, TypeError):  # pragma: no cover
                pass
        self._old = {}
        if StopSignals.active is self:
            StopSignals.active = None

    def __enter__(self) -> "StopSignals":
        return self.install()

    def __exit__(self, *exc) -> None:
        self.restore()


class _Collect:
    """The default sink: keeps every chunk; ``result()`` joins them."""

    def __init__(self):
        self.chunks: list = []
        self.dtype = None

    def start(self, dtype) -> None:
        self.dtype = dtype

    def write(self, chunk: np.ndarray) -> None:
        self.chunks.append(chunk)

    def result(self) -> np.ndarray:
        if not self.chunks:
            return np.zeros(0, dtype=self.dtype)
        return self.chunks[0] if len(self.chunks) == 1 else np.concatenate(self.chunks)


def simulate_system(system: System, start: Optional[float] = None, stop: Optional[float] = None,
                    step: Optional[float] = None, coupling: Optional[str] = None,
                    record: Iterable[str] = (), *, progress: Optional[Callable] = None,
                    callback: Optional[Callable] = None, logging_on: bool = True,
                    fmu_log: Optional[Callable[[str], None]] = None,
                    profile: Optional[dict] = None, sink=None):
    """Run ``system`` with a fixed step; return a numpy structured array.

    Fields: ``time`` then ``component.variable`` for every output of every
    component (so every connection's value), every connected input whose
    connection has a LinearTransformation, and ``record`` (names or glob
    patterns), per component in SSD order, variables in modelDescription order.  Row j
    is time ``start + j * step`` (j = 0 after initialization).

    ``progress(k, n, t, t_stop)`` and ``callback(k, n, t)`` are called between
    chunks of steps (a callback may raise KeyboardInterrupt to stop the run).

    Raises :class:`CosimError` before the run (bad options), and during the
    run :class:`FMUError`, :class:`Diverged` (an Integer output named
    ``status`` became non-zero) or :class:`Interrupted` -- each with
    ``.result`` holding the rows recorded up to ``.time``.

    ``profile``: a dict to fill with where the time went (the step loop is then generated with a
    clock read around every block; the results are the same): ``steps``, ``init_s`` (instantiate
    to row 0), ``loop_s``, ``record_s`` and ``components`` = ``{name: {"set": s, "doStep": s,
    "get": s}}``, summed over the steps.

    ``sink``: stream the rows instead of returning them: ``sink.start(dtype)`` before the
    FMUs are instantiated, then ``sink.write(rows)`` with consecutive chunks of rows (a
    structured array, at most :data:`CHUNK_ROWS` rows and about 2 s of wall time each) as the
    run goes, the last one before the function returns or raises; memory stays flat whatever the
    run's length.  The function then returns the number of rows written, and a stop exception's
    ``.result`` is None (``.rows`` is the count in both modes).

    SIGINT, SIGTERM and SIGHUP stop the run at the next chunk of steps with
    :class:`Interrupted` (see :class:`StopSignals`).
    """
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
    t_end = t0 + n * h
    order = system.order(coupling)  # AlgebraicLoopError before anything is instantiated
    starts = system.start_values(coupling)  # with the coupling scheme's offsets
    selected = system.select(list(record))
    plan = _Plan(system, selected)
    dtype = _dtype(plan)
    collect = None
    if sink is None:  # every row in memory: refuse what cannot fit, before allocating
        need = (n + 1) * 2 * dtype.itemsize  # the chunks, then the joined array
        avail = _available_memory()
        if avail is not None and need > avail:
            raise CosimError(f"{n + 1} rows of {dtype.itemsize} bytes would need {need / 1e9:.3g} GB of "
                             f"memory ({avail / 1e9:.3g} GB available): stream them to a file instead "
                             "(--output, or simulate_system(..., sink=...))")
        sink = collect = _Collect()

    log = FMULog(echo=fmu_log)
    env: dict = {}
    V = (c_double * max(1, plan.n_real))()
    VI = (c_int * max(1, plan.n_int))()
    VS = [""] * plan.n_str
    env.update(V=V, VI=VI, VS=VS)
    cap = min(n + 1, CHUNK_ROWS)
    R = np.empty((cap, plan.n_real), dtype=np.float64)
    RI = np.empty((cap, plan.n_int), dtype=np.int32)
    RS: list = []
    env.update(R=R, RI=RI, RS=RS, Vn=np.ctypeslib.as_array(V)[: plan.n_real],
               VIn=np.ctypeslib.as_array(VI)[: plan.n_int])

    fmus: list = []
    fatal: set = set()
    last_row = -1
    written = 0  # rows handed to the sink

    def flush(upto: int) -> None:
        """Hand rows written .. upto - 1 (the buffer's first upto - written rows) to the sink."""
        nonlocal written
        if upto > written:
            sink.write(_assemble(plan, R, RI, RS, upto - written, t0, h, first=written))
            del RS[:]
            written = upto

    stop_exc = None
    stop = StopSignals.active or StopSignals()
    own_signals = stop is not StopSignals.active
    sink.start(dtype)
    _ACTIVE_LOGS.append(log)
    try:
        if own_signals:
            stop.install()
        tic_init = _time.perf_counter()
        try:
            last_row = _initialize(system, order, plan, log, env, fmus, fatal, t0, t_end, logging_on, starts)
        except KeyboardInterrupt:
            raise Interrupted("interrupted during initialization", t0)
        if stop.hit:
            raise Interrupted(f"interrupted during initialization ({stop.name})", t0)
        if last_row == 0:
            for comp in system.components:  # status at the start time
                if comp.status:
                    s = plan.slots[(comp.name, comp.status)]
                    if VI[s.index]:
                        stop_exc = Diverged(f"{comp.name}.{comp.status} = {VI[s.index]} at t = {ft(t0)} s "
                                            "(initialization): diverged, run stopped", t0, comp.name,
                                            int(VI[s.index]))
        init_s = _time.perf_counter() - tic_init
        tic_loop = _time.perf_counter()
        if stop_exc is None:
            source = _gen_loop(system, order, coupling, plan, env, timed=profile is not None)
            ns: dict = {}
            exec(compile(source, f"<bilateral.cosim step loop: {system.name}>", "exec"), ns)
            bound = {k: v for k, v in env.items() if not k.startswith("fmu")}
            run = ns["make"](**bound)
            k = 0
            chunk = 64
            tic_flush = _time.perf_counter()
            while k < n:
                if k + 1 - written >= cap or _time.perf_counter() - tic_flush > FLUSH_S:
                    flush(k + 1)
                    tic_flush = _time.perf_counter()
                k1 = min(n, k + chunk, written + cap - 1)  # rows k + 1 .. k1 fit in the buffer
                tic = _time.perf_counter()
                try:
                    row, ci, what, status = run(k, k1, t0, h, written - 1)
                except KeyboardInterrupt:  # arrived between our checks
                    row, ci, what, status = k, None, "interrupt", 0
                last_row = row
                if what is not None:
                    stop_exc = _stop_exception(system, log, row, ci, what, status, t0, h, fatal, env)
                    break
                k = k1
                if stop.hit:
                    stop_exc = Interrupted(f"interrupted at t = {ft(t0 + k * h)} s ({stop.name})", t0 + k * h)
                    break
                try:
                    if progress is not None:
                        progress(k, n, t0 + k * h, t_end)
                    if callback is not None:
                        callback(k, n, t0 + k * h)
                except KeyboardInterrupt:
                    stop_exc = Interrupted(f"interrupted at t = {ft(t0 + k * h)} s", t0 + k * h)
                    break
                el = _time.perf_counter() - tic
                chunk = int(min(100000, max(16, chunk * (0.1 / el) if el > 0 else chunk * 2)))
        if profile is not None:
            TS = env.get("TS") or [0] * (3 * len(system.components) + 1)
            profile.update(steps=max(0, last_row), init_s=init_s, loop_s=_time.perf_counter() - tic_loop,
                           record_s=TS[-1] * 1e-9, components={
                               c.name: {"set": TS[3 * i] * 1e-9, "doStep": TS[3 * i + 1] * 1e-9,
                                        "get": TS[3 * i + 2] * 1e-9}
                               for i, c in enumerate(system.components)})
    except FMUError as exc:
        stop_exc = exc
    except Interrupted as exc:
        stop_exc = exc
    finally:
        try:
            _free(fmus, fatal, system)
        finally:
            if own_signals:
                stop.restore()
            _ACTIVE_LOGS.remove(log)
    flush(last_row + 1)
    if stop_exc is not None:
        stop_exc.result = collect.result() if collect is not None else None
        stop_exc.rows = written
        raise stop_exc
    return collect.result() if collect is not None else written


def _stop_exception(system, log, row, ci, what, status, t0, h, fatal, env):
    t_row = t0 + row * h
    if what == "interrupt":
        return Interrupted(f"interrupted at t = {ft(t_row)} s", t_row)
    comp = system.components[ci]
    if what == "status":
        return Diverged(f"{comp.name}.{comp.status} = {status} at t = {ft(t_row)} s: diverged, run stopped",
                        t_row, comp.name, int(status))
    if status >= 4:
        fatal.add(comp.name)
    msgs = log.last(comp.name)
    detail = f": {' | '.join(msgs)}" if msgs else " (the FMU logged no message)"
    if what == "fmi2DoStep" and comp.status and status < 4:
        # a controller that refuses the step because it diverged: report the divergence
        try:
            value = _get_value(env[f"fmu{ci}"], comp.variables[comp.status])
        except Exception:
            value = 0
        if value:
            return Diverged(f"{comp.name}.{comp.status} = {value} in the step from t = {ft(t_row)} s "
                            f"(doStep returned {_status_name(status)}{detail}): diverged, run stopped",
                            t_row, comp.name, int(value))
    where = f"doStep at t = {ft(t_row)} s" if what == "fmi2DoStep" else f"{what} at t = {ft(t_row)} s"
    return FMUError(f"component '{comp.name}': {where} returned {_status_name(status)}{detail}",
                    t_row, comp.name, what, status, msgs)


def _initialize(system, order, plan, log, env, fmus, fatal, t0, t_end, logging_on, starts) -> int:
    """Instantiate, set start values, initialize, read row 0.  Returns 0."""
    idx = {c.name: i for i, c in enumerate(system.components)}

    def fail(comp, what, exc, t=t0):
        status = getattr(exc, "status", None)
        msgs = log.last(comp.name)
        detail = f": {' | '.join(msgs)}" if msgs else ""
        st = f" returned {_status_name(status)}" if status is not None else f" failed ({one_line(exc)})"
        if status is not None and status >= 4:
            fatal.add(comp.name)
        return FMUError(f"component '{comp.name}': {what}{st}{detail}", t, comp.name, what, status, msgs)

    for comp in system.components:
        try:
            fmu = _take_slave(system, comp)
        except Exception as exc:
            raise fail(comp, "loading the FMU's shared library", exc)
        log.instances.add(comp.name)
        try:
            fmu.instantiate(callbacks=_callbacks(), loggingOn=logging_on)
        except Exception as exc:
            fmu.freeLibrary()
            raise fail(comp, "fmi2Instantiate", exc)
        fmus.append((comp, fmu))
        env[f"fmu{idx[comp.name]}"] = fmu
        _set_start_values(comp, fmu, starts[comp.name], fail)
        try:
            fmu.setupExperiment(startTime=t0, stopTime=t_end)
        except FMICallException as exc:
            raise fail(comp, "fmi2SetupExperiment", exc)
    for comp, fmu in fmus:
        try:
            fmu.enterInitializationMode()
        except FMICallException as exc:
            raise fail(comp, "fmi2EnterInitializationMode", exc)
    # propagate connected values through the initialization
    values: dict = {}
    srcs = {(c.src.name, c.src_var) for c in system.connections}
    by = {c.name: f for c, f in fmus}
    for _round in range(len(system.components)):
        changed = False
        for comp in order:
            fmu = by[comp.name]
            for conn in system.connections:
                if conn.dst is comp and (conn.src.name, conn.src_var) in values:
                    v = values[(conn.src.name, conn.src_var)]
                    if conn.transformed:
                        v = conn.factor * v + conn.offset
                    try:
                        _set_value(fmu, comp.variables[conn.dst_var], v)
                    except FMICallException as exc:
                        raise fail(comp, f"setting input {conn.dst_var} during initialization", exc)
            for (cn, var) in srcs:
                if cn == comp.name:
                    try:
                        v = _get_value(fmu, comp.variables[var])
                    except FMICallException as exc:
                        raise fail(comp, f"getting {var} during initialization", exc)
                    if values.get((cn, var), object()) != v:
                        changed = True
                    values[(cn, var)] = v
        if not changed and _round > 0:
            break
    for comp, fmu in fmus:
        try:
            fmu.exitInitializationMode()
        except FMICallException as exc:
            raise fail(comp, "fmi2ExitInitializationMode", exc)
    # row 0: every slot at the start time
    V, VI, VS = env["V"], env["VI"], env["VS"]
    tables = {"V": V, "VI": VI, "VS": VS}

    def read(comp):
        """Every slot of ``comp``: one fmi2Get call per type (one by one if that fails, so that
        the error names the variable)."""
        fmu = by[comp.name]
        groups = plan.per_comp[comp.name]
        try:
            for typ in ("Real", "Integer", "Boolean"):
                slots = groups[typ]
                if slots:
                    vals = getattr(fmu, f"get{typ}")([s.vr for s in slots])
                    table = tables[slots[0].table]
                    for s, v in zip(slots, vals):
                        table[s.index] = v if typ == "Real" else int(v)
            singles = groups["String"]
        except FMICallException:
            singles = [s for s in plan.columns if s.comp is comp]
        for s in singles:
            try:
                v = _get_value(fmu, comp.variables[s.var])
            except FMICallException as exc:
                raise fail(comp, f"getting {s.var} after initialization", exc)
            tables[s.table][s.index] = int(v) if s.table == "VI" else v

    for comp in system.components:
        read(comp)
    # then once more in the feedthrough order: connected inputs set from the values after
    # initialization, outputs re-read -- direct-feedthrough outputs become consistent at t0
    try:
        init_order = system.order("gauss-seidel")
    except CosimError:  # an algebraic loop (Jacobi): one pass in SSD order
        init_order = system.components
    for comp in init_order:
        fmu = by[comp.name]
        for conn in system.connections:
            if conn.dst is comp:
                src = plan.slots[(conn.src.name, conn.src_var)]
                v = tables[src.table][src.index]
                if conn.transformed:
                    v = conn.factor * v + conn.offset
                try:
                    _set_value(fmu, comp.variables[conn.dst_var], v)
                except FMICallException as exc:
                    raise fail(comp, f"setting input {conn.dst_var} at the start time", exc)
        read(comp)
    if plan.n_real:
        env["R"][0] = env["Vn"]
    if plan.n_int:
        env["RI"][0] = env["VIn"]
    if plan.n_str:
        env["RS"].append(list(VS))
    return 0


def _set_start_values(comp, fmu, values: dict, fail) -> None:
    """Set a component's start values: one fmi2Set call per type (in the resolved order within a
    type).  If a batched call fails, the values are set one by one so that the error names the
    variable."""
    batches: dict = {"Real": ([], []), "Integer": ([], []), "Boolean": ([], [])}
    singles = []
    for var, (value, origin) in values.items():
        mv = comp.variables[var]
        t = "Integer" if mv.type == "Enumeration" else mv.type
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
                _set_value(fmu, comp.variables[var], value)
            except FMICallException as exc:
                raise fail(comp, f"setting {var} = {value!r} ({origin})", exc)
        raise fail(comp, "setting the start values", batch_exc)
    for var, value, origin in singles:
        try:
            _set_value(fmu, comp.variables[var], value)
        except FMICallException as exc:
            raise fail(comp, f"setting {var} = {value!r} ({origin})", exc)


# Idle FMU2Slave objects of pythonfmu FMUs, per system and component, kept from one run to the
# next.  Creating an FMU2Slave loads the library and wraps ~40 entry points (inspect.signature
# for each: milliseconds), and fmpy's freeInstance also unloads the library, which the next run
# loads again.  A pythonfmu library holds no model state (the slave is a Python object of this
# interpreter, released by fmi2FreeInstance), so its loaded library is reused.  Other FMUs are
# loaded and unloaded per run as before (a C FMU may keep state in its library).
_POOLS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_POOL_LOCK = threading.Lock()


def _take_slave(system: System, comp) -> FMU2Slave:
    if _runs_python(comp):  # (also False once the system is closed: its folder is gone)
        with _POOL_LOCK:
            idle = _POOLS.get(system, {}).get(comp.name)
            if idle:
                return idle.pop()
    md = comp.model_description
    from bilateral.fmi.preload import before_fmu

    before_fmu()  # load order matters when slycot runs later in the process (see bilateral/fmi/preload.py)
    return FMU2Slave(guid=md.guid, unzipDirectory=comp.unzipdir,
                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName=comp.name)


def _unload(pool: dict) -> None:
    for slaves in pool.values():
        for fmu in slaves:
            try:
                fmu.freeLibrary()
            except Exception:
                pass
    pool.clear()


def _release_slave(system: System, comp, fmu: FMU2Slave) -> None:
    """fmi2FreeInstance and keep the loaded library for the next run (pythonfmu FMUs)."""
    fmu.fmi2FreeInstance(fmu.component)
    fmu.component = None
    with _POOL_LOCK:
        pool = _POOLS.get(system)
        if pool is None:
            pool = _POOLS[system] = {}
            weakref.finalize(system, _unload, pool).atexit = False  # at exit: left to the OS
        pool.setdefault(comp.name, []).append(fmu)


def _free(fmus: list, fatal: set, system: Optional[System] = None) -> None:
    for comp, fmu in reversed(fmus):
        if comp.name not in fatal:
            try:
                fmu.terminate()
            except Exception:
                pass
        try:
            if system is not None and comp.name not in fatal and _runs_python(comp):
                _release_slave(system, comp, fmu)
            else:
                fmu.freeInstance()
        except Exception:
            pass


def _dtype(plan: _Plan) -> np.dtype:
    return np.dtype([("time", np.float64)] + [(f"{s.comp.name}.{s.var}", _DTYPES[s.type])
                                              for s in plan.columns])


def _available_memory() -> Optional[int]:
    """Bytes of memory available to a new allocation (MemAvailable), None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return None


def _assemble(plan: _Plan, R, RI, RS, m: int, t0: float, h: float, first: int = 0) -> np.ndarray:
    """Rows first .. first + m - 1 from the buffers' first m rows."""
    m = max(0, m)
    out = np.zeros(m, dtype=_dtype(plan))
    out["time"] = t0 + np.arange(first, first + m) * h
    for s in plan.columns:
        name = f"{s.comp.name}.{s.var}"
        if s.table == "V":
            out[name] = R[:m, s.index]
        elif s.table == "VI":
            out[name] = RI[:m, s.index] != 0 if s.type == "Boolean" else RI[:m, s.index]
        else:
            out[name] = [row[s.index] for row in RS[:m]]
    return out


def result_units(system: System, result: np.ndarray) -> dict:
    """{column: unit or None} from the modelDescriptions ('s' for time)."""
    out = {"time": "s"}
    for name in result.dtype.names[1:]:
        comp, var = system.resolve(name)
        out[name] = comp.unit(var)
    return out
