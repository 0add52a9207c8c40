"""One sample of a campaign: one co-simulation through the master, in whichever process runs it.

The SSP is loaded (FMUs unpacked, modelDescriptions read, base parameter set
and the campaign's ``[set]`` values resolved) **once per worker thread** and
kept.  A sample then only changes the start values of its varied variables
on that cached :class:`~bilateral.cosim.System`, runs
:func:`~bilateral.cosim.simulate_system` -- which instantiates fresh FMU
instances, initializes, steps and frees them, so no FMU instance outlives a
sample -- and restores the start values in a ``finally``.  The cache is
per thread (``threading.local``), so a worker with several threads never
shares a System between two running samples.

Every outcome is a record (a dict), never an exception: ``ok``,
``diverged`` (the controller's ``status`` output), ``fmu-error`` (an FMU
refused a value or a step), ``error`` (anything else, e.g. a value of the
wrong type).
"""

from __future__ import annotations

import math
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np

#: every outcome a sample can have: the four above, and ``crashed`` (its worker died; set by the runner)
STATUSES = ("ok", "diverged", "fmu-error", "error", "crashed")


@dataclass(frozen=True)
class SystemSpec:
    """Everything a worker needs to load the campaign's base system (picklable, small)."""

    ssp_name: str  # file name of the archive (or the folder path when not shipped)
    ssp_digest: str
    parameter_set: Optional[str]  # a name inside the SSP, or a file name shipped in ps_bytes
    ps_bytes: Optional[bytes]
    fixed: tuple  # ((name, value), ...)
    start: Optional[float]
    stop: float
    step: Optional[float]
    coupling: Optional[str]
    t_ss: float
    pythonfmu: bool = False  # a pythonfmu FMU in the SSP (its memory grows with every instance)


# ------------------------------------------------------------------ metrics
def metrics_of(result: np.ndarray, t_ss: float, diverged_at: Optional[float] = None) -> dict:
    """The ``bilateral evaluate`` record (:func:`bilateral.sim.metrics.closed_loop_record`) of a
    co-simulation of the project's SSP (adapter: :func:`bilateral.project.records.trajectory`).

    ``diverged_at``: the time of the sample that diverged (the master's ``Diverged.time`` plus one
    step, as ``bilateral evaluate`` reports it), None if the run did not diverge.
    """
    from bilateral.project.records import trajectory
    from bilateral.sim.metrics import closed_loop_record

    names = set(result.dtype.names or ())
    missing = [c for c in ("reference.y", "scan_mirror.theta", "detector.theta", "controller.u_s",
                           "controller.u_I") if c not in names]
    if missing:
        raise KeyError(f"the result has no column {missing[0]!r}: the metrics need the project's SSP")
    rec = closed_loop_record(trajectory(result, 2, None, diverged_at), t_ss=t_ss)
    for k, v in rec.items():  # a non-finite figure without a divergence report is a divergence too
        if isinstance(v, float) and not math.isfinite(v) and k != "t_diverged":
            rec[k] = None
    return rec


# ------------------------------------------------------------- system cache
_LOCAL = threading.local()
_PROCESS_DIR = None  # this process's OwnedFolder (_process_dir)
_LOCK = threading.RLock()
#: per-process counters (read by tests and the benchmark): loads and samples
STATS = {"loads": 0, "samples": 0}


def _process_dir() -> str:
    """This process's folder for the shipped SSP and the extracted FMUs, a
    ``bilateral-sweep-PID-*`` :class:`~bilateral.cosim.outputs.OwnedFolder` removed at exit.  In
    a dask worker it is inside the worker's ``local_directory``, which dask removes when the
    worker closes or restarts and purges at the next start when its owner died (dask's own lock
    on the folder); elsewhere in the temporary directory."""
    global _PROCESS_DIR
    with _LOCK:
        if _PROCESS_DIR is None:
            from bilateral.cosim.outputs import OwnedFolder

            try:
                from distributed import get_worker

                where = get_worker().local_directory
            except (ImportError, ValueError):  # not in a dask worker
                where = None
            try:
                _PROCESS_DIR = OwnedFolder("bilateral-sweep", dir=where)
            except OSError:  # the worker's folder refused it: the temporary directory then
                if where is None:
                    raise
                _PROCESS_DIR = OwnedFolder("bilateral-sweep")
            import atexit

            atexit.register(_remove_process_dir)
        return str(_PROCESS_DIR.path)


def _remove_process_dir() -> None:
    global _PROCESS_DIR
    with _LOCK:
        if _PROCESS_DIR is not None:
            _PROCESS_DIR.remove()
        _PROCESS_DIR = None


def remove_dead_process_dirs(folder: Optional[str] = None) -> list:
    """Remove the ``bilateral-sweep-PID-*`` folders (extracted FMUs) that a serial run killed with
    SIGKILL left in ``folder`` (default: the temporary directory); returns what was removed."""
    from bilateral.cosim.outputs import remove_dead_pid_folders

    return remove_dead_pid_folders("bilateral-sweep", folder)


#: SSP archives shipped to this process by :class:`ShipSSP`, by digest
_SHIPPED: dict = {}


@dataclass(frozen=True)
class Shipped:
    """A task's SSP argument: the archive :class:`ShipSSP` gave every worker (by digest)."""

    digest: str


try:
    from distributed.diagnostics.plugin import WorkerPlugin as _WorkerPlugin
except ImportError:  # pragma: no cover - serial runs only
    _WorkerPlugin = object


class ShipSSP(_WorkerPlugin):
    """A dask worker plugin carrying the SSP's bytes: set up on every worker, also on one that
    joins or restarts later (data scattered to the workers would be lost with the restarted
    process), so no shared file system is needed."""

    def __init__(self, digest: str, data: bytes):
        self.digest, self.data = digest, data
        self.name = f"bilateral-sweep-ssp-{digest[:16]}"

    def setup(self, worker=None) -> None:
        _SHIPPED[self.digest] = self.data


def _materialize(spec: SystemSpec, ssp: Any) -> tuple:
    """(ssp path, parameter set) usable in this process: shipped bytes are written once."""
    if isinstance(ssp, Shipped):
        ssp = _SHIPPED[ssp.digest]
    if isinstance(ssp, (bytes, bytearray, memoryview)):
        target = Path(_process_dir(), f"{spec.ssp_digest[:16]}-{Path(spec.ssp_name).name}")
        with _LOCK:
            if not target.exists():
                tmp = target.with_suffix(target.suffix + ".tmp")
                tmp.write_bytes(bytes(ssp))
                tmp.replace(target)
        path = str(target)
    else:
        path = str(ssp)
    ps = spec.parameter_set
    if spec.ps_bytes is not None:
        target = Path(_process_dir(), f"{spec.ssp_digest[:16]}-ps-{Path(ps).name}")
        with _LOCK:
            if not target.exists():
                target.write_bytes(spec.ps_bytes)
        ps = str(target)
    return path, ps


def cached_system(spec: SystemSpec, ssp: Any):
    """This thread's System for ``spec`` (loaded on first use, then reused)."""
    from bilateral.cosim import load_system

    key = (spec.ssp_digest, spec.parameter_set, spec.ps_bytes, spec.fixed)
    cur = getattr(_LOCAL, "entry", None)
    if cur is not None and cur[0] == key:
        return cur[1]
    if cur is not None:
        _LOCAL.entry = None
        cur[1].close()
    path, ps = _materialize(spec, ssp)
    from bilateral.cosim.outputs import TemporariesIn

    with _LOCK, TemporariesIn(_process_dir()):  # load_system's extracted FMUs: in our folder
        system = load_system(path, parameter_set=ps, overrides=dict(spec.fixed))
    _LOCAL.entry = (key, system)
    STATS["loads"] += 1
    return system


def release(process_dir: bool = True) -> None:
    """Close this thread's cached System (its extracted FMUs are deleted) and, with
    ``process_dir``, this process's folder (the serial run's end: the command exits with
    ``os._exit``, so no atexit hook would)."""
    cur = getattr(_LOCAL, "entry", None)
    _LOCAL.entry = None
    if cur is not None:
        cur[1].close()
    if process_dir:
        _remove_process_dir()


class _Applied:
    """Start values of one sample on a cached System; the previous ones come back on exit."""

    def __init__(self, system, values: dict):
        self.system, self.values = system, values
        self.saved: dict = {}

    def __enter__(self):
        from bilateral.cosim.errors import CosimError
        from bilateral.cosim.values import parse_value, settable

        try:
            for name, raw in self.values.items():
                comp, var = self.system.resolve(name, f"sample value {name}")
                conn = self.system.connection_into(comp, var)
                if conn is not None:
                    raise CosimError(f"{name} is connected ({conn.name}); vary the source instead")
                mv = comp.variables[var]
                why = settable(mv)
                if why:
                    raise CosimError(f"{name}: cannot be given a start value ({why})")
                value = parse_value(mv, raw, f"sample value {name}")
                if comp.name not in self.saved:
                    self.saved[comp.name] = comp.start
                    comp.start = dict(comp.start)
                comp.start.pop(var, None)  # re-inserted last, as load_system's overrides are
                comp.start[var] = (value, "--set")
        except BaseException:
            self.__exit__()
            raise
        return self.system

    def __exit__(self, *exc):
        for cname, start in self.saved.items():
            self.system.by_name[cname].start = start
        self.saved = {}


def rss_mb() -> float:
    """This process's resident set size in MB (0.0 where /proc is not there)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20
    except (OSError, ValueError, IndexError):  # pragma: no cover - not Linux
        return 0.0


def has_pythonfmu(system) -> bool:
    """Whether any FMU of ``system`` is a pythonfmu one (their memory grows with every instance)."""
    return any("pythonfmu" in (getattr(c.model_description, "generationTool", None) or "").lower()
               for c in system.components)


def run_sample(spec: SystemSpec, ssp: Any, index: int, values: dict) -> dict:
    """Run one sample; return its record (never raises, except KeyboardInterrupt in-process)."""
    from bilateral.cosim import CosimError, Diverged, FMUError, Interrupted, simulate_system
    from bilateral.cosim.errors import one_line

    tic, cpu0 = time.perf_counter(), time.thread_time()
    rec: dict = {"index": int(index), "values": dict(values), "status": "ok", "message": "",
                 "metrics": None, "pid": os.getpid()}
    try:
        system = cached_system(spec, ssp)
        with _Applied(system, values):
            try:
                result = simulate_system(system, start=spec.start, stop=spec.stop, step=spec.step,
                                         coupling=spec.coupling)
                rec["metrics"] = metrics_of(result, spec.t_ss)
                if rec["metrics"].get("diverged"):
                    rec["status"] = "diverged"
            except Diverged as exc:
                rec["status"], rec["message"] = "diverged", one_line(exc)
                h = spec.step if spec.step is not None else system.step_size
                rec["metrics"] = metrics_of(exc.result, spec.t_ss, float(f"{exc.time + h:.12g}"))
            except FMUError as exc:
                rec["status"], rec["message"] = "fmu-error", one_line(exc)
    except Interrupted:  # Ctrl-C in a serial run (the master stops between FMU calls): stop the campaign
        raise
    except CosimError as exc:
        rec["status"], rec["message"] = "error", one_line(exc)
    except Exception as exc:  # a bug or an unexpected state: a row, not a lost campaign
        rec["status"], rec["message"] = "error", f"{type(exc).__name__}: {one_line(exc)}"
    STATS["samples"] += 1
    rec["loads"] = STATS["loads"]
    rec["wall_s"] = time.perf_counter() - tic
    rec["cpu_s"] = time.thread_time() - cpu0  # this thread's CPU: wall >> cpu means a busy machine
    rec["rss_mb"] = round(rss_mb(), 2)  # the worker's memory after the sample (benchmarks/bench_memory.py)
    return rec
