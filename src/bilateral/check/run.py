"""Running a case and judging it: the run (the master's :func:`~bilateral.cosim.plan_run` and
:func:`~bilateral.cosim.run_plan`, or libcosim in a subprocess), then every requirement and
reference (:class:`Verdict`), as plain data that pickles (a case runs in another process under
``--jobs``)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from . import expr as _expr
from .checksfile import Case, ChecksFileError
from .reference import compare_reference
from .verdict import Verdict


@dataclass
class CaseResult:
    case: Case
    verdicts: list
    rows: int
    stopped: Optional[str]  # None, or "diverged: ..." / "fmu-error: ..."
    wall_s: float
    result: Optional[np.ndarray] = field(default=None, repr=False)  # kept for --update-references


def _fmt(x: Optional[float]) -> str:
    return "n/a" if x is None else ("inf" if math.isinf(x) else f"{x:.6g}")


def run_master(case: Case, loop: Optional[str] = None) -> tuple:
    """(result array, units, stopped reason or None) of a case run by the master (``loop``: None,
    the master's default -- the compiled loop where it runs --, or one of its loops)."""
    from bilateral.cosim import Interrupted, SimulationStopped, load_system, plan_run, run_plan
    from bilateral.cosim.rows import result_units

    with load_system(case.system, parameter_set=case.parameter_set, overrides=list(case.overrides)) as system:
        plan = plan_run(system, start=case.start, stop=case.stop, step=case.step,
                        coupling=case.coupling or system.coupling, record=())
        stopped = None
        try:
            result = run_plan(plan, loop=loop)
        except Interrupted:  # Ctrl-C stops the whole check (exit 130), not one case
            raise
        except SimulationStopped as exc:
            result, stopped = exc.result, f"{exc.reason}: {exc}"
        return result, result_units(system, result), stopped


def run_libcosim(case: Case) -> tuple:
    """(result array, units, stopped) of a case run by libcosim (the archive's variant SSD of the
    parameter set, as shipped; in a subprocess: pythonfmu may abort a process at exit)."""
    from bilateral.cosim.libcosim import _experiment, result_array, ssd_in

    if case.overrides:
        raise ChecksFileError(case.source, case.line, f"case {case.name!r}: libcosim runs the archive as "
                              "shipped: no set/overrides")
    if case.coupling not in (None, "jacobi"):
        raise ChecksFileError(case.source, case.line, f"case {case.name!r}: libcosim steps Jacobi only")
    if case.start not in (None, 0.0):
        raise ChecksFileError(case.source, case.line, f"case {case.name!r}: libcosim starts at 0")
    with tempfile.TemporaryDirectory(prefix="bilateral-check-libcosim-") as tmp:
        try:
            ssd = ssd_in(case.system, case.parameter_set, Path(tmp))
        except SystemExit as exc:
            raise ChecksFileError(case.source, case.line, str(exc).split("error: ", 1)[-1])
        stop, h_ns = _experiment(ssd)
        h_ns = int(round(case.step * 1e9)) if case.step else h_ns
        stop = case.stop if case.stop is not None else stop
        job = {"ssp": str(ssd), "steps": int(round(stop * 1e9 / h_ns)), "step_ns": h_ns, "series": True}
        proc = subprocess.run([sys.executable, "-c", "from bilateral.cosim.libcosim import _worker; _worker()"],
                              input=json.dumps(job), capture_output=True, text=True)
    if proc.returncode != 0 or not proc.stdout.strip():
        return None, {}, f"fmu-error: libcosim failed ({proc.stderr.strip()[-300:]})"
    out = json.loads(proc.stdout)
    if out.get("error") and not out.get("series"):
        return None, {}, f"fmu-error: {out['error']}"
    result = result_array(out)
    result = result[: max(len(s["values"]) for s in out["series"].values())]
    units = libcosim_units(case, result)
    return result, units, None if out["ok"] else f"fmu-error: {out['error']}"


def libcosim_units(case: Case, result: np.ndarray) -> dict:
    """The units of a libcosim result's columns, from the same archive's modelDescriptions."""
    from bilateral.cosim import CosimError, load_system
    from bilateral.cosim.rows import result_units

    try:
        with load_system(case.system) as system:
            return result_units(system, result)
    except (CosimError, KeyError):
        return {"time": "s"}


def start_values_file(case: Case) -> Path:
    """One FMU's parameter set: a ``.txt`` of ``name value`` lines (fmpy's --start-values), given
    as a path or as NAME of ``<FMU folder>/<FMU stem>/NAME.txt`` (dist/BilateralLoop/<set>.txt)."""
    ps = Path(str(case.parameter_set))
    for p in (ps, Path(case.source).parent / ps, case.system.parent / case.system.stem / f"{ps.name}.txt"):
        if p.suffix == ".txt" and p.is_file():
            return p
    raise ChecksFileError(case.source, case.line, f"case {case.name!r}: no start-values file {ps} (nor "
                          f"{case.system.parent / case.system.stem / (ps.name + '.txt')})")


def _start_value(text: str):
    low = text.strip().lower()
    return {"true": True, "false": False}[low] if low in ("true", "false") else float(text)


def run_fmu(case: Case) -> tuple:
    """(result, units, stopped) of one FMU run by fmpy's ``simulate_fmu`` with the case's input
    file, parameter set (a start-values file) and ``set`` values.  The columns are every output:
    ``<model name>.<variable>``, or the variable's own name when it already holds a dot (the loop
    FMU's ``scan_mirror.theta``: the same names as the SSP's)."""
    from fmpy import read_csv, read_model_description, simulate_fmu

    md = read_model_description(str(case.system))
    comp = md.modelName
    unit_of = {}
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
        unit_of[v.name] = unit
    items = []
    if case.parameter_set:
        f = start_values_file(case)
        items += [tuple(ln.split(None, 1)) for ln in f.read_text().splitlines() if ln.strip()]
    items += [tuple(item.split("=", 1)) for item in case.overrides]
    starts = {}
    for key, value in items:
        key = key.strip()
        var = key if key in unit_of else key.split(".", 1)[1] if key.startswith(comp + ".") else key
        if var not in unit_of:
            raise ChecksFileError(case.source, case.line, f"case {case.name!r}: {md.modelName} has no variable {key!r}")
        try:
            starts[var] = _start_value(value)
        except ValueError:
            raise ChecksFileError(case.source, case.line, f"case {case.name!r}: {key} = {value!r} is not a number") from None
    exp = md.defaultExperiment
    t0 = case.start if case.start is not None else float((exp.startTime if exp else None) or 0.0)
    step = case.step if case.step is not None else (exp.stepSize if exp else None)
    stop = case.stop if case.stop is not None else (exp.stopTime if exp else None)
    if step is None or stop is None:
        raise ChecksFileError(case.source, case.line, f"case {case.name!r}: give step and stop (the FMU has "
                              "no DefaultExperiment)")
    signals = read_csv(str(case.input)) if case.input else None
    stopped = None
    try:
        res = simulate_fmu(str(case.system), start_time=t0, stop_time=float(stop), output_interval=float(step),
                           fmi_type="CoSimulation", input=signals, start_values=starts,
                           output=[v.name for v in md.modelVariables if v.causality == "output"])
    except Exception as exc:  # fmpy raises on a bad status
        return None, {}, f"fmu-error: {exc}"
    names = res.dtype.names
    col = {n: n if "." in n else f"{comp}.{n}" for n in names[1:]}
    out = np.zeros(len(res), dtype=[("time", float)] + [(col[n], res.dtype[n]) for n in names[1:]])
    out["time"] = res["time"]
    for n in names[1:]:
        out[col[n]] = res[n]
    units = {"time": "s", **{col[n]: unit_of.get(n) for n in names[1:]}}
    return out, units, stopped


def run_case(case: Case, references: bool = True) -> CaseResult:
    """Run a case and judge every requirement and (``references``) reference (ChecksFileError on
    bad input)."""
    import time

    from bilateral.cosim import CosimError

    tic = time.perf_counter()
    try:
        if case.engine == "libcosim":
            result, units, stopped = run_libcosim(case)
        elif case.engine == "fmpy":
            result, units, stopped = run_fmu(case)
        else:
            result, units, stopped = run_master(case, "reference" if case.engine == "master-reference" else None)
    except CosimError as exc:
        raise ChecksFileError(case.source, case.line, f"case {case.name!r}: {exc}") from None
    wall = time.perf_counter() - tic
    verdicts = []
    reason = stopped.split(":", 1)[0] if stopped else None
    if stopped or case.expect:
        if case.expect:
            ok = reason == case.expect
            msg = (f"stopped as expected ({case.expect}): {stopped}" if ok else
                   f"expected the run to stop ({case.expect}); "
                   + (f"it stopped: {stopped}" if stopped else "it ran to the end"))
        else:
            ok, msg = False, f"the run stopped early: {stopped}"
        verdicts.append(Verdict(case.name, "run", "run", ok, msg))
    if result is None or len(result) == 0:
        for r in case.requirements:
            verdicts.append(Verdict(case.name, "requirement", r.name, False, "no rows recorded"))
        return CaseResult(case, verdicts, 0, stopped, wall, None)
    columns = {n: result[n] for n in result.dtype.names[1:]}
    ctx = _expr.Context(result["time"], columns, units)
    for r in case.requirements:
        verdicts.append(judge_requirement(case, r, ctx, stopped))
    for ref in case.references if references else ():
        verdicts.extend(compare_reference(case, ref, result))
    return CaseResult(case, verdicts, len(result), stopped, wall, result)


def judge_requirement(case: Case, req, ctx, stopped: Optional[str] = None) -> Verdict:
    """The verdict of one requirement on a run (an unknown signal: ChecksFileError, with the line;
    a window after an early stop: a failure)."""
    try:
        out = _expr.check(req.tree, ctx)
    except _expr.ExprError as exc:
        if stopped and "holds no sample" in str(exc):
            return Verdict(case.name, "requirement", req.name, False, f"not evaluated: {exc} (the run stopped early)")
        raise ChecksFileError(case.source, req.line, f"case {case.name!r}, requirement {req.text!r}: {exc}") from None
    unit = f" {out.unit}" if out.unit else ""
    window = f" over [{_fmt(out.window[0])}, {_fmt(out.window[1])}] s" if out.window else ""
    if out.measured is not None:
        msg = (f"measured {_fmt(out.measured)}{unit}, bound {out.op} {_fmt(out.bound)}{unit}{window}: "
               f"{'holds' if out.passed else 'violated'}")
    else:
        msg = f"{'holds' if out.passed else 'violated'}{window}" + (f"; {out.detail}" if out.detail else "")
    plot = None
    if not out.passed and out.series is not None:
        plot = {"t": np.asarray(ctx.time), "y": np.asarray(out.series), "label": out.label, "unit": out.unit,
                "bound": out.bound, "window": out.window, "title": req.text,
                "bound_is_value": out.measured is not None and out.series is not None}
    return Verdict(case.name, "requirement", req.name, out.passed, msg, out.measured, out.bound,
                   out.window, out.unit, plot)


def worker_init() -> None:
    """A --jobs worker process: slycot before the first FMU library (the master's load hook)."""
    import bilateral.fmi.preload  # noqa: F401


def run_case_in_worker(case: Case, references: bool = True):
    """run_case for a process pool or a Dask worker: errors travel back as values (a
    ChecksFileError pickles badly)."""
    worker_init()
    try:
        return run_case(case, references)
    except ChecksFileError as exc:
        return ("error", exc.path, exc.line, exc.reason)
