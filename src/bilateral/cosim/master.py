"""The fixed-step master: ``simulate_system(system, ...)``.

A run, in one direction: plan (:func:`bilateral.cosim.plan.plan_run`: the stepping order, the
delays and start values of the coupling scheme, the value slots) -> instantiate and initialize
(:mod:`.initialize`: start values set, connected values propagated through the initialization,
row 0 read at the start time) -> step (the compiled loop of :mod:`.compiled`, the generated loop
of :mod:`.codegen` or the plain :mod:`.reference` loop: the same results; :mod:`.loops`) in
chunks between which the rows go to the sink, the progress is shown and the stop signals are
checked -> free.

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
"""

from __future__ import annotations

import time
from typing import Callable, Iterable, Optional

from . import rows
from .codegen import generated_loop
from .errors import CosimError, Diverged, FMUError, Interrupted
from .fmulog import FMULog, status_name
from .initialize import Failure, get_value, initialize, instantiate
from .instances import free_all
from .loops import choose_loop
from .plan import RunPlan, plan_run
from .reference import reference_loop
from .rows import Collect, Tables, result_dtype
from .signals import StopSignals
from .system import System

#: rows recorded in memory before they are handed to the sink (about 2 s of wall time at most)
CHUNK_ROWS = 4096
FLUSH_S = 2.0


def ft(t: float) -> str:
    """A time for messages: 0.026, not 0.026000000000000002."""
    return f"{t:.12g}"


def simulate_system(system: System, start: Optional[float] = None, stop: Optional[float] = None,
                    step: Optional[float] = None, coupling: Optional[str] = None,
                    record: Iterable[str] = (), *, progress: Optional[Callable] = None,
                    callback: Optional[Callable] = None, logging_on: bool = True,
                    fmu_log: Optional[Callable[[str], None]] = None,
                    profile: Optional[dict] = None, sink=None, loop: Optional[str] = None):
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

    ``loop``: ``"compiled"`` (chunks of steps in the C engine, :mod:`.compiled`), ``"generated"``
    (the Python step loop generated for the run, :mod:`.codegen`) or ``"reference"`` (the plain
    loop through fmpy, :mod:`.reference`): the same results.  None (the default): the compiled
    loop where it runs (every FMU FMI 2.0, no String values, the engine built), else the generated
    one (:func:`choose_loop`; ``profile["loop"]`` says which ran).

    ``profile``: a dict to fill with where the time went (the generated loop is then made with a
    clock read around every block, unless the dict holds ``blocks=False``; the results are the
    same): ``steps``, ``init_s`` (instantiate
    to row 0), ``loop_s``, ``record_s``, ``flush_s`` (rows handed to the sink) and ``components`` =
    ``{name: {"set": s, "doStep": s, "get": s}}``, summed over the steps.

    ``sink``: stream the rows instead of returning them: ``sink.start(dtype)`` before the
    FMUs are instantiated, then ``sink.write(rows)`` with consecutive chunks of rows (a
    structured array, at most :data:`CHUNK_ROWS` rows and about 2 s of wall time each) as the
    run goes, the last one before the function returns or raises; memory stays flat whatever the
    run's length.  The function then returns the number of rows written, and a stop exception's
    ``.result`` is None (``.rows`` is the count in both modes).

    SIGINT, SIGTERM and SIGHUP stop the run at the next chunk of steps with
    :class:`Interrupted` (see :class:`StopSignals`).
    """
    return run_plan(plan_run(system, start, stop, step, coupling, record), progress=progress, callback=callback,
                    logging_on=logging_on, fmu_log=fmu_log, profile=profile, sink=sink, loop=loop)


def run_plan(plan: RunPlan, *, progress: Optional[Callable] = None, callback: Optional[Callable] = None,
             logging_on: bool = True, fmu_log: Optional[Callable[[str], None]] = None,
             profile: Optional[dict] = None, sink=None, loop: Optional[str] = None):
    """Run a plan (:func:`bilateral.cosim.plan.plan_run`); the rest as :func:`simulate_system`."""
    loop = choose_loop(plan, loop)
    dtype = result_dtype(plan.values)
    collect = None
    if sink is None:  # every row in memory: refuse what cannot fit, before allocating
        need = (plan.n + 1) * 2 * dtype.itemsize  # the chunks, then the joined array
        avail = rows.available_memory()
        if avail is not None and need > avail:
            raise CosimError(f"{plan.n + 1} rows of {dtype.itemsize} bytes would need {need / 1e9:.3g} GB of "
                             f"memory ({avail / 1e9:.3g} GB available): stream them to a file instead "
                             "(--output, or simulate_system(..., sink=...))")
        sink = collect = Collect()
    run = _Run(plan, Tables(plan.values, min(plan.n + 1, CHUNK_ROWS)), sink, FMULog(echo=fmu_log))
    sink.start(dtype)
    stop_exc = run.execute(loop, logging_on, progress, callback, profile)
    if stop_exc is not None:
        stop_exc.result = collect.result() if collect is not None else None
        stop_exc.rows = run.written
        raise stop_exc
    return collect.result() if collect is not None else run.written


class _Run:
    """One run of a plan: its instances, its value tables and the rows handed to the sink."""

    def __init__(self, plan: RunPlan, tables: Tables, sink, log: FMULog):
        self.plan, self.tables, self.sink, self.log = plan, tables, sink, log
        self.instances: list = []  # (component, FMU2Slave), in load order
        self.fmus: dict = {}
        self.fatal: set = set()
        self.written = 0  # rows handed to the sink
        self.flush_s = 0.0
        self.loop = None  # the step loop that runs (a name of loops.LOOPS)

    def flush(self, upto: int) -> None:
        """Hand rows written .. upto - 1 (the buffer's first upto - written rows) to the sink."""
        if upto > self.written:
            tic = time.perf_counter()
            self.sink.write(self.tables.rows(upto - self.written, self.plan.t0, self.plan.h, self.written))
            del self.tables.RS[:]
            self.written = upto
            self.flush_s += time.perf_counter() - tic

    def execute(self, loop: str, logging_on: bool, progress, callback, profile) -> Optional[Exception]:
        """Initialize, step, free; the rows are flushed.  Returns the exception that stopped the run."""
        plan = self.plan
        self.loop = loop
        stop = StopSignals.active or StopSignals()
        own_signals = stop is not StopSignals.active
        last_row = -1
        stop_exc = None
        with self.log:
            try:
                if own_signals:
                    stop.install()
                tic = time.perf_counter()
                try:
                    fail = Failure(self.log, self.fatal, plan.t0)
                    self.fmus = instantiate(plan, self.log, self.instances, fail, logging_on)
                    initialize(plan, self.fmus, self.tables, fail)
                    last_row = 0
                except KeyboardInterrupt:
                    raise Interrupted("interrupted during initialization", plan.t0)
                if stop.hit:
                    raise Interrupted(f"interrupted during initialization ({stop.name})", plan.t0)
                stop_exc = self.diverged_at_start()
                init_s = time.perf_counter() - tic
                tic, cpu = time.perf_counter(), time.thread_time()
                step_times = None
                if stop_exc is None:
                    timed = profile is not None and profile.get("blocks", True)  # per-block clock reads
                    if loop == "reference":
                        step = reference_loop(plan, self.fmus, self.tables)
                    elif loop == "compiled":
                        from .compiled import compiled_loop

                        step, step_times = compiled_loop(plan, self.fmus, self.tables, timed=timed)
                    else:
                        step, step_times = generated_loop(plan, self.fmus, self.tables, timed=timed)
                    last_row, stop_exc = self.step_in_chunks(step, stop, progress, callback)
                if profile is not None:
                    self.fill_profile(profile, step_times, last_row, init_s, time.perf_counter() - tic)
                    profile["loop_cpu_s"] = time.thread_time() - cpu  # (this thread's CPU: the load of others left out)
            except (FMUError, Interrupted) as exc:
                stop_exc = exc
            finally:
                try:
                    free_all(self.instances, self.fatal, plan.system)
                finally:
                    if own_signals:
                        stop.restore()
        self.flush(last_row + 1)
        return stop_exc

    def diverged_at_start(self) -> Optional[Diverged]:
        for comp in self.plan.system.components:  # status at the start time
            if comp.status:
                s = self.plan.values.slots[(comp.name, comp.status)]
                value = self.tables.VI[s.index]
                if value:
                    return Diverged(f"{comp.name}.{comp.status} = {value} at t = {ft(self.plan.t0)} s "
                                    "(initialization): diverged, run stopped", self.plan.t0, comp.name, int(value))
        return None

    def step_in_chunks(self, step, stop: StopSignals, progress, callback) -> tuple:
        """``step(k0, k1, t0, h, b)`` over the run in chunks of ~0.1 s of wall time; between chunks the
        rows are flushed (the buffer full, or every :data:`FLUSH_S`), the progress shown, the stop
        signals checked.  Returns ``(last row, the exception that stopped the run or None)``."""
        plan, n, t0, h = self.plan, self.plan.n, self.plan.t0, self.plan.h
        cap = self.tables.capacity
        k, chunk = 0, 64
        tic_flush = time.perf_counter()
        while k < n:
            if k + 1 - self.written >= cap or time.perf_counter() - tic_flush > FLUSH_S:
                self.flush(k + 1)
                tic_flush = time.perf_counter()
            k1 = min(n, k + chunk, self.written + cap - 1)  # rows k + 1 .. k1 fit in the buffer
            tic = time.perf_counter()
            try:
                row, ci, what, status = step(k, k1, t0, h, self.written - 1)
            except KeyboardInterrupt:  # arrived between our checks
                row, ci, what, status = k, None, "interrupt", 0
            if what is not None:
                return row, self.stop_exception(row, ci, what, status)
            k = k1
            t = t0 + k * h
            if stop.hit:
                return k, Interrupted(f"interrupted at t = {ft(t)} s ({stop.name})", t)
            try:
                if progress is not None:
                    progress(k, n, t, plan.t_end)
                if callback is not None:
                    callback(k, n, t)
            except KeyboardInterrupt:
                return k, Interrupted(f"interrupted at t = {ft(t)} s", t)
            el = time.perf_counter() - tic
            chunk = int(min(100000, max(16, chunk * (0.1 / el) if el > 0 else chunk * 2)))
        return n, None

    def stop_exception(self, row: int, ci: Optional[int], what: str, status: int) -> Exception:
        """The exception for a loop's stop ``(row, component index, what, status)``."""
        t_row = self.plan.t0 + row * self.plan.h
        if what == "interrupt":
            return Interrupted(f"interrupted at t = {ft(t_row)} s", t_row)
        comp = self.plan.system.components[ci]
        if what == "status":
            return Diverged(f"{comp.name}.{comp.status} = {status} at t = {ft(t_row)} s: diverged, run stopped",
                            t_row, comp.name, int(status))
        if status >= 4:
            self.fatal.add(comp.name)
        msgs = self.log.last(comp.name)
        detail = f": {' | '.join(msgs)}" if msgs else " (the FMU logged no message)"
        if what == "fmi2DoStep" and comp.status and status < 4:
            # a controller that refuses the step because it diverged: report the divergence
            try:
                value = get_value(self.fmus[comp.name], comp.variables[comp.status])
            except Exception:
                value = 0
            if value:
                return Diverged(f"{comp.name}.{comp.status} = {value} in the step from t = {ft(t_row)} s "
                                f"(doStep returned {status_name(status)}{detail}): diverged, run stopped",
                                t_row, comp.name, int(value))
        where = f"doStep at t = {ft(t_row)} s" if what == "fmi2DoStep" else f"{what} at t = {ft(t_row)} s"
        return FMUError(f"component '{comp.name}': {where} returned {status_name(status)}{detail}",
                        t_row, comp.name, what, status, msgs)

    def fill_profile(self, profile: dict, step_times, last_row: int, init_s: float, loop_s: float) -> None:
        comps = self.plan.system.components
        TS = step_times or [0] * (3 * len(comps) + 1)
        profile.update(loop=self.loop, steps=max(0, last_row), init_s=init_s, loop_s=loop_s, record_s=TS[-1] * 1e-9,
                       flush_s=self.flush_s, components={
                           c.name: {"set": TS[3 * i] * 1e-9, "doStep": TS[3 * i + 1] * 1e-9,
                                    "get": TS[3 * i + 2] * 1e-9}
                           for i, c in enumerate(comps)})
