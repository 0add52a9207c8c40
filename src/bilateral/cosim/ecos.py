"""The project's archives in Ecos (an SSP co-simulation engine in C++ with FMI 1/2/3; PyPI ``ecospy``).

    python -m bilateral.cosim.ecos ARCHIVE [-p SET] [--stop-time T] [--output OUT.csv|OUT.parquet]

``ARCHIVE``: ``dist/bilateral-native.ssp`` (FMI 2.0), ``dist/bilateral-fmi3.ssp`` (FMI 3.0),
``dist/bilateral.ssp`` (pythonfmu, in this Python process), or a folder an archive was extracted into.

What Ecos does on its own, and what this adapter adds (docs/cosim.md, "Ecos"):

- Ecos reads ``SystemStructure.ssd`` only, and applies a component's inline bindings only for the
  parameter set whose *name* is passed to its ``init`` (without one: the FMU defaults, silently).  The
  archive's ``SystemStructure.ssd`` binds the default set; any other set is the archive's variant
  ``<set>.ssd`` (:func:`bilateral.project.variant_ssd`), which this adapter puts in place of
  ``SystemStructure.ssd`` in a private extraction.  It passes the set's name to ``init`` in both cases.
- Ecos steps Jacobi (every FMU on the values before the step, like libcosim): the run equals
  ``bilateral simulate ARCHIVE -p SET --coupling jacobi`` bit for bit (tests/test_cosim_ecos.py).
- Ecos carries on after an FMU refuses a step (fmi2Discard / fmi3Discard): the FMU then refuses every
  later call and the values go on without it.  This adapter steps one step at a time and stops at the
  first refusal: a non-zero ``status`` output (the master's divergence rule, exit code 4) or an FMU
  message with status Discard, Error or Fatal in Ecos' log (exit code 3), with the FMU's reason.
  Ecos has no log callback: it writes its log (and the FMU messages, at level debug) to the process's
  standard output, which the adapter reads from a file during the run.
- The rows are read with Ecos' getters after every step (its own CSV writer prints 6 decimals) and
  written by the master's :class:`bilateral.cosim.results.ResultWriter` (CSV or Parquet with the
  sidecar), stamped ``t0 + k h`` like the master's (Ecos' clock adds ``h`` at every step; the two
  differ by round-off).
- ecospy's library needs ``libtbb.so.12``: it is loaded from the pip package ``tbb`` first
  (:func:`load_tbb`), so no system package is needed.

Exit codes as ``bilateral simulate``'s: 0 done, 2 bad input, 3 an FMU refused (or Ecos failed),
4 diverged.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import re
import sys
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Optional

import numpy as np

from .cli import EXIT_DIVERGED, EXIT_FMU, EXIT_INPUT  # bilateral simulate's exit codes

#: an FMU message in Ecos' log: "[<instance or FMU path>] <status> <message>" (fmi2/fmi3 prefix or not)
_FMU_MESSAGE = re.compile(r"\[([^\]]+)\] (?:fmi[23])?(OK|Warning|Discard|Error|Fatal|Pending) (.*)")
#: Ecos' own warnings and errors in its log ("[time] [ecos] [warning] text")
_WARNING = re.compile(r"\[ecos\] \[(?:warning|error|critical)\] (.*)")
ROWS_PER_CHUNK = 4096


class EcosError(Exception):
    """Ecos refused to load, initialize or step the system."""


def load_tbb() -> str:
    """Load ``libtbb.so.12`` (ecospy's library needs it) process-wide: the pip package ``tbb``'s copy
    (``<prefix>/lib``), else the system's.  Returns the path loaded."""
    if os.name == "nt":
        return ""
    candidates = []
    try:
        from importlib.metadata import PackageNotFoundError, files

        try:
            candidates += [Path(p.locate()).resolve() for p in files("tbb") or () if p.name == "libtbb.so.12"]
        except PackageNotFoundError:
            pass
    except ImportError:  # pragma: no cover
        pass
    candidates += [Path(sys.prefix) / "lib" / "libtbb.so.12", Path("libtbb.so.12")]
    errors = []
    for path in candidates:
        try:
            ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
            return str(path)
        except OSError as exc:
            errors.append(str(exc))
    raise EcosError("cannot load libtbb.so.12 for ecospy (pip install tbb): " + "; ".join(errors[-1:]))


def import_ecospy():
    """ecospy's module, its TBB loaded first (EcosError if either is missing)."""
    load_tbb()
    try:
        import ecospy
    except (ImportError, OSError) as exc:
        raise EcosError(f"cannot import ecospy (pip install ecospy tbb): {exc}")
    return ecospy


def ssp_for(archive: Path, parameter_set: Optional[str], default_set: Optional[str], into: Path) -> Path:
    """What Ecos loads for ``parameter_set``: the archive itself for its default set (or none), else an
    extraction into ``into`` with the variant ``<set>.ssd`` as its ``SystemStructure.ssd``."""
    archive = Path(archive)
    if parameter_set in (None, default_set):
        return archive
    if archive.is_dir():
        src = archive
    else:
        src = Path(into) / "archive"
        with zipfile.ZipFile(archive) as zf:
            zf.extractall(src)
    variant = src / f"{parameter_set}.ssd"
    if not variant.is_file():
        sets = sorted(p.stem for p in src.glob("*.ssd") if p.name != "SystemStructure.ssd")
        raise EcosError(f"no variant {variant.name} in {archive} (sets: {', '.join(sets)})")
    if src == archive:  # an extracted archive: never changed; a copy with the variant in place
        import shutil

        copy = Path(into) / "archive"
        shutil.copytree(src, copy)
        src = copy
    (src / "SystemStructure.ssd").write_bytes(variant.read_bytes())
    return src


class StdoutFile:
    """The process's standard output (fd 1) into a file while open: Ecos' log and the FMUs' messages.
    :meth:`new` returns what arrived since the last call."""

    def __init__(self, folder: Path):
        self.path = Path(folder) / "ecos.log"
        self._saved = None
        self._pos = 0
        self.warnings: list = []  # Ecos' own warnings and errors (e.g. a variable it leaves out)

    def __enter__(self) -> "StdoutFile":
        sys.stdout.flush()
        self._fh = open(self.path, "w+b")
        self._saved = os.dup(1)
        os.dup2(self._fh.fileno(), 1)
        return self

    def new(self) -> str:
        _flush_c_stdout()
        size = os.fstat(self._fh.fileno()).st_size
        if size == self._pos:
            return ""
        self._fh.seek(self._pos)
        data = self._fh.read(size - self._pos)
        self._pos = size
        text = data.decode("utf-8", "replace")
        self.warnings += [m.group(1) for m in _WARNING.finditer(text)]
        return text

    def __exit__(self, *exc) -> None:
        _flush_c_stdout()
        os.dup2(self._saved, 1)
        os.close(self._saved)
        self._fh.close()


def _flush_c_stdout() -> None:
    """fmi4c prints with the C library's printf (buffered when stdout is a file)."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # pragma: no cover
        pass


def refusals(log_text: str) -> list:
    """``(who, status, message)`` of the FMU messages with status Discard, Error or Fatal in Ecos' log."""
    out = []
    for line in log_text.splitlines():
        m = _FMU_MESSAGE.search(line)
        if m and m.group(2) in ("Discard", "Error", "Fatal"):
            out.append((m.group(1), m.group(2), m.group(3).strip()))
    return out


class Outcome:
    """How a run ended: ``rows`` written, ``stopped`` (None: complete), ``code`` (the exit code) and ``message``."""

    def __init__(self, rows: int, code: int = 0, stopped: Optional[str] = None, stopped_at=None, message=""):
        self.rows, self.code, self.stopped, self.stopped_at, self.message = rows, code, stopped, stopped_at, message
        self.warnings: list = []  # Ecos' own warnings (a variable it leaves out of its model, ...)
        self.run_s = self.cpu_s = 0.0  # wall and CPU time of Ecos' initialization and the steps


def run(archive, parameter_set: Optional[str] = None, stop: Optional[float] = None, output=None,
        log_level: str = "debug") -> Outcome:
    """Run ``archive`` in Ecos.  The rows (the master's columns of a Jacobi run) go to ``output``
    (CSV or Parquet and the sidecar, :class:`bilateral.cosim.results.ResultWriter`) or, without one,
    to ``Outcome.result`` (a structured array).  Raises :class:`bilateral.cosim.CosimError` for bad
    input and :class:`EcosError` when Ecos cannot load or initialize the system."""
    from .plan import plan_run
    from .results import ResultWriter
    from .rows import Collect
    from .load import load_system

    ecospy = import_ecospy()
    archive = Path(archive)
    with load_system(archive, parameter_set=parameter_set) as system, \
            tempfile.TemporaryDirectory(prefix="bilateral_ecos_") as tmp:
        plan = plan_run(system, stop=stop, coupling="jacobi")
        default = _default_set(archive)
        set_name = _set_name(parameter_set) if parameter_set is not None else default
        where = ssp_for(archive, set_name, default, Path(tmp))
        sink = ResultWriter(output, system, inputs=[archive]) if output else Collect()
        try:
            outcome = _run(ecospy, plan, where, set_name, sink, log_level, Path(tmp))
        except BaseException:
            if output:
                sink.abort()
            raise
        if output:
            meta = {"ssp": str(archive), "system": system.name, "engine": "ecos", "coupling": "jacobi",
                    "start": plan.t0, "stop": plan.t_end, "step": plan.h, "parameter_set": set_name,
                    "rows": outcome.rows, "stopped": outcome.stopped, "stopped_at": outcome.stopped_at,
                    "message": outcome.message if outcome.stopped else None, "warnings": outcome.warnings}
            sink.finish(meta, complete=outcome.stopped is None)
        else:
            outcome.result = sink.result()
    return outcome


def _set_name(parameter_set) -> str:
    """A set's name from a name or a path to its .ssv (``gamma-1.065``: not a file suffix)."""
    name = Path(str(parameter_set)).name
    return name[: -len(".ssv")] if name.endswith(".ssv") else name


def _default_set(archive: Path) -> Optional[str]:
    """The name of the parameter set SystemStructure.ssd binds inline (the archive's default)."""
    from lxml import etree

    if Path(archive).is_dir():
        data = (Path(archive) / "SystemStructure.ssd").read_bytes()
    else:
        with zipfile.ZipFile(archive) as zf:
            data = zf.read("SystemStructure.ssd")
    names = {e.get("name") for e in etree.fromstring(data).iter("{*}ParameterSet")}
    return names.pop() if len(names) == 1 else None


def _run(ecospy, plan, where: Path, set_name: Optional[str], sink, log_level: str, tmp: Path) -> Outcome:
    from .rows import result_dtype

    system, n, h, t0 = plan.system, plan.n, plan.h, plan.t0
    dtype = result_dtype(plan.values)
    columns = [(s.column, f"{s.comp.name}::{s.var}", s.type) for s in plan.values.columns]
    status = [f"{c.name}::{c.status}" for c in system.components if c.status]
    sink.start(dtype)
    written = 0
    with StdoutFile(tmp) as out:
        ecospy.EcosLib.set_log_level(log_level)
        saved = os.environ.get("TMPDIR")
        os.environ["TMPDIR"] = str(tmp)  # Ecos unpacks the archive and the FMUs there and leaves them
        try:
            sim = ecospy.EcosSimulation(h, ssp_path=str(where))
        except Exception as exc:
            raise EcosError(f"Ecos cannot load {where}: {exc} {_tail(out.new())}".strip())
        try:
            getters = {"Real": sim.get_real, "Integer": sim.get_integer, "Boolean": sim.get_bool,
                       "String": sim.get_string}
            read = [(col, ident, getters[typ]) for col, ident, typ in columns]
            tic, cpu = time.perf_counter(), time.process_time()  # Ecos' initialization and the steps
            if not sim.init(t0, set_name):
                raise EcosError(f"Ecos cannot initialize {where} (set {set_name}): "
                                f"{ecospy.EcosLib.get_last_error()} {_tail(out.new())}".strip())
            buf = np.zeros(min(n + 1, ROWS_PER_CHUNK), dtype=dtype)

            def row(k: int, j: int) -> None:
                buf[j]["time"] = t0 + k * h
                for col, ident, get in read:
                    buf[j][col] = get(ident)

            try:
                row(0, 0)
            except Exception as exc:
                raise EcosError(f"Ecos cannot read {exc}")
            j, k, outcome = 1, 0, None
            bad = refusals(out.new())
            if bad:
                outcome = _refused(bad, t0, 0, [(i, sim.get_integer(i)) for i in status])
            while outcome is None and k < n:
                sim.step(1)
                bad = refusals(out.new())
                if bad:  # the step was refused: its row is not the system's
                    outcome = _refused(bad, t0 + k * h, k + 1, [(i, sim.get_integer(i)) for i in status])
                    break
                k += 1
                row(k, j)
                j += 1
                for ident in status:
                    value = sim.get_integer(ident)
                    if value:
                        outcome = Outcome(0, EXIT_DIVERGED, "diverged", t0 + k * h,
                                          f"{ident.replace('::', '.')} = {value} at t = {t0 + k * h:.12g} s: "
                                          "diverged, run stopped")
                if j == len(buf) or outcome is not None:
                    sink.write(buf[:j].copy())
                    written += j
                    j = 0
            if j:
                sink.write(buf[:j].copy())
                written += j
            run_s, cpu_s = time.perf_counter() - tic, time.process_time() - cpu
            try:
                sim.terminate()
            except Exception:
                pass
        finally:
            sim.free()
            if saved is None:
                os.environ.pop("TMPDIR", None)
            else:
                os.environ["TMPDIR"] = saved
    outcome = outcome or Outcome(0, 0, None, None, f"{k} steps of {h:.12g} s")
    outcome.rows = written
    outcome.warnings = sorted(set(out.warnings), key=out.warnings.index)
    outcome.run_s, outcome.cpu_s = run_s, cpu_s
    return outcome


def _refused(bad: list, t: float, step: int, statuses: list) -> Outcome:
    """The Outcome of the first refusal in a step (or the initialization, step 0): a divergence if a
    ``status`` output is non-zero (the master's rule), else the FMU's refusal."""
    who, status, message = bad[0]
    where = "the initialization" if step == 0 else f"the step from t = {t:.12g} s"
    reason = f"{Path(who).stem} returned {status}: {message}"
    for ident, value in statuses:
        if value:
            return Outcome(0, EXIT_DIVERGED, "diverged", t, f"{ident.replace('::', '.')} = {value} in {where} "
                                                             f"({reason}): diverged, run stopped")
    return Outcome(0, EXIT_FMU, status.lower(), t, f"{where}: {reason}")


def _tail(text: str) -> str:
    lines = [ln for ln in text.splitlines() if ln.strip()]
    return f"({' | '.join(lines[-3:])})" if lines else ""


def _worker() -> None:  # python -c "from bilateral.cosim.ecos import _worker; _worker()" < jobs.json
    """Several runs in one process (the tests): ``[{"ssp", "set", "stop", "out"}]`` on stdin; each
    result saved to ``out`` (numpy .npy); prints ``[{"code", "rows", "message"}]``."""
    import json

    done = []
    for job in json.loads(sys.stdin.read()):
        outcome = run(job["ssp"], job.get("set"), job.get("stop"))
        np.save(job["out"], outcome.result)
        done.append({"code": outcome.code, "rows": outcome.rows, "message": outcome.message,
                     "warnings": outcome.warnings, "run_s": outcome.run_s, "cpu_s": outcome.cpu_s})
    print(json.dumps(done))
    _exit(0)


def main(argv=None) -> int:
    from .errors import CosimError

    ap = argparse.ArgumentParser(prog="python -m bilateral.cosim.ecos",
                                 description="Run a project SSP archive in Ecos (ecospy), stopping at the first refused step.")
    ap.add_argument("ssp", help="dist/bilateral-native.ssp, dist/bilateral-fmi3.ssp, ... or an extracted archive")
    ap.add_argument("-p", "--parameter-set", help="a set of the archive (default: the one SystemStructure.ssd binds)")
    ap.add_argument("--stop-time", type=float, help="default: the SSD's DefaultExperiment stopTime")
    ap.add_argument("--output", help="OUT.csv or OUT.parquet (+ OUT.json sidecar), as bilateral simulate writes")
    ap.add_argument("--log-level", default="debug", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    def say(msg: str) -> None:
        print(f"bilateral.cosim.ecos: {msg}", file=sys.stderr)

    try:
        outcome = run(args.ssp, args.parameter_set, args.stop_time, output=args.output, log_level=args.log_level)
    except (CosimError, EcosError) as exc:
        say(f"error: {exc}")
        return _exit(EXIT_INPUT if isinstance(exc, CosimError) else EXIT_FMU)
    for w in outcome.warnings:
        say(f"warning: Ecos: {w}")
    tail = ""
    if args.output:
        tail = f"; wrote {outcome.rows} rows{' (truncated)' if outcome.stopped else ''} to {args.output}"
    text = outcome.message if outcome.stopped else f"done: {outcome.message}"
    say(f"{'error: ' if outcome.code == EXIT_FMU else ''}{text}{tail}")
    return _exit(outcome.code)


def _exit(code: int) -> int:
    """End the process (a pythonfmu FMU's library destructor may abort a process at exit, after the work)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    main()
