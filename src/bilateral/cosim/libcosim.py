"""The project's archive in libcosim (DNV's Open Simulation Platform engine), as shipped.

    python -m bilateral.cosim.libcosim dist/bilateral.ssp [--parameter-set NAME] [--stop-time T]
                                       [--output OUT.csv]

libcosim loads one SSD per execution: from an ``.ssp`` archive always ``SystemStructure.ssd``
(the default set, :func:`bilateral.project.default_set`), or any ``.ssd`` file of an
extracted archive.  It applies component-level bindings only (and, through its C API, the first
one of each component), so the archive carries every parameter set as an SSP variant
``<set>.ssd`` with the set bound inline (:func:`bilateral.project.variant_ssd`).  This
module only picks that file: the values, the step (the SSD's OSP annotation) and the stop time
(``DefaultExperiment``) are libcosim's reading of the shipped files.  libcosim steps Jacobi; the
shipped sets count ``controller.delay`` for it, so the run equals
``bilateral simulate ... --coupling jacobi`` (tests/test_project_libcosim.py).

:func:`run_job` is the whole libcosimpy side (also used by the tests and benchmarks, in a
subprocess: pythonfmu's library destructor may abort a process at exit, after the work).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np


def run_job(job: dict) -> dict:
    """Run one libcosim execution: ``job = {"ssp": path, "steps": n, "step_ns": h or 0 (the
    SSD's), "starts": {component: [[vr, type, value], ...]}, "series": bool}``.

    Returns ``{"ok", "load_s", "run_s", "cpu_s", "slaves", "error", "series": {"comp.var":
    {"time_ns", "step", "values"}}}`` (every output of every slave, steps 0 .. n)."""
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy._internal import get_last_error_message

    log_output_level(CosimLogLevel.ERROR)  # the default, debug, is very chatty
    n, h_ns = job["steps"], job.get("step_ns") or None
    tic = time.perf_counter()
    try:
        ex = CosimExecution.from_ssp_file(job["ssp"], step_size=h_ns)
    except AssertionError:
        return {"error": "load: " + get_last_error_message()}
    idx = {i.name.decode(): i.index for i in ex.slave_infos()}
    setters = {"Real": ex.real_initial_value, "Integer": ex.integer_initial_value,
               "Boolean": ex.boolean_initial_value}
    for comp, rows in (job.get("starts") or {}).items():
        for vr, typ, value in rows:
            if not setters[typ](idx[comp], vr, value):
                return {"error": f"initial value {comp} vr {vr}: {get_last_error_message()}"}
    refs, obs = {}, None
    if job.get("series", True):
        obs = CosimObserver.create_time_series(buffer_size=n + 10)
        ex.add_observer(obs)
        for comp, i in idx.items():
            for v in ex.slave_variables(i):
                if v.causality == CosimVariableCausality.OUTPUT.value:
                    refs[f"{comp}.{v.name.decode()}"] = (i, v.reference, v.type)
                    obs.start_time_series(i, v.reference, CosimVariableType(v.type))
    load_s = time.perf_counter() - tic
    tic, cpu = time.perf_counter(), time.process_time()
    ok = ex.simulate_until(n * (h_ns or job["osp_step_ns"]))
    run_s, cpu_s = time.perf_counter() - tic, time.process_time() - cpu
    series = {}
    for name, (i, vr, typ) in refs.items():
        f = obs.time_series_real_samples if typ == CosimVariableType.REAL.value else obs.time_series_integer_samples
        # libcosimpy drops the last sample when from_step=0 (it counts step number 0 as empty)
        t0, s0, v0 = f(i, vr, from_step=0, sample_count=2)
        t, s, v = f(i, vr, from_step=1, sample_count=n)
        series[name] = {"time_ns": t0 + t, "step": s0 + s, "values": v0 + v}
    return {"ok": bool(ok), "load_s": load_s, "run_s": run_s, "cpu_s": cpu_s, "slaves": sorted(idx),
            "error": None if ok else get_last_error_message(), "series": series}


def _worker() -> None:  # python -c "from bilateral.cosim.libcosim import _worker; _worker()" < job.json
    print(json.dumps(run_job(json.loads(sys.stdin.read()))))
    sys.stdout.flush()
    os._exit(0)  # skip pythonfmu's exit handlers (see the module docstring)


def ssd_in(archive: Path, parameter_set, into: Path) -> Path:
    """The SSD libcosim loads for ``parameter_set`` (None: the default): the archive itself, or
    ``<set>.ssd`` of the archive extracted into ``into`` (a folder or an extracted archive as is)."""
    archive = Path(archive)
    if parameter_set is None:
        return archive
    if archive.is_dir():
        root = archive
    else:
        root = Path(into)
        with zipfile.ZipFile(archive) as zf:
            zf.extractall(root)
    name = Path(str(parameter_set)).name  # a set's name or its .ssv (gamma-1.065: not a suffix)
    ssd = root / f"{name[:-4] if name.endswith('.ssv') else name}.ssd"
    if not ssd.is_file():
        sets = sorted(p.stem for p in root.glob("*.ssd") if p.name != "SystemStructure.ssd")
        raise SystemExit(f"bilateral.cosim.libcosim: error: no variant {ssd.name} in {archive} "
                         f"(sets: {', '.join(sets)})")
    return ssd


def _experiment(ssd_or_archive: Path) -> tuple:
    """(stop time s, OSP step ns) of the SSD libcosim reads (its DefaultExperiment and annotation)."""
    from lxml import etree

    from bilateral.cosim.ssp import read_annotations

    p = Path(ssd_or_archive)
    if p.suffix == ".ssp":
        with zipfile.ZipFile(p) as zf:
            root = etree.fromstring(zf.read("SystemStructure.ssd"))
    else:
        root = etree.parse(str(p)).getroot()
    exp = read_annotations(root)
    return exp.stop, int(round(exp.step * 1e9))


def result_array(out: dict) -> np.ndarray:
    """The series of :func:`run_job` as a structured array: ``time`` (s), then every output."""
    names = sorted(out["series"])
    first = out["series"][names[0]]
    cols = [("time", np.float64)] + [(k, np.int32 if all(isinstance(x, int) for x in out["series"][k]["values"])
                                      else np.float64) for k in names]
    arr = np.zeros(len(first["values"]), dtype=cols)
    arr["time"] = np.asarray(first["time_ns"], dtype=np.int64) * 1e-9
    for k in names:
        arr[k] = out["series"][k]["values"]
    return arr


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bilateral.cosim.libcosim",
                                 description="Run the project's SSP archive in libcosim (libcosimpy), as shipped.")
    ap.add_argument("ssp", help="dist/bilateral.ssp, or the folder it was extracted into")
    ap.add_argument("--parameter-set", help="a set of the archive (default: the SSD's, paper-bilateral)")
    ap.add_argument("--stop-time", type=float, help="default: the SSD's DefaultExperiment stopTime")
    ap.add_argument("--output", help="CSV of every output (time, component.variable, ...)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bilateral_libcosim_") as tmp:
        ssd = ssd_in(Path(args.ssp), args.parameter_set, Path(tmp))
        stop, h_ns = _experiment(ssd if ssd.suffix == ".ssd" or ssd.suffix == ".ssp" else ssd / "SystemStructure.ssd")
        stop = args.stop_time if args.stop_time is not None else stop
        out = run_job({"ssp": str(ssd), "steps": int(round(stop * 1e9 / h_ns)), "step_ns": 0,
                       "osp_step_ns": h_ns, "series": bool(args.output)})
    if out.get("error") and not out.get("series"):
        print(f"bilateral.cosim.libcosim: error: {out['error']}", file=sys.stderr)
        sys.stdout.flush()
        os._exit(3)
    msg = f"libcosim: {ssd.name}: {'done' if out['ok'] else 'stopped: ' + str(out['error'])}"
    if args.output:
        from bilateral.cosim import write_csv

        arr = result_array(out)
        keep = arr[: max(len(s["values"]) for s in out["series"].values())]
        write_csv(args.output, keep, sidecar=False)
        msg += f", wrote {len(keep)} rows to {args.output}"
    print(msg, file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0 if out["ok"] else 3)


if __name__ == "__main__":
    main()
