#!/usr/bin/env python3
"""The project's closed loop (dist/bilateral.ssp, 10 s at 2 ms) on every engine, side by side.

    python benchmarks/bench_cosim.py [--dist dist/] [--repeat 7] [--parameter-set noise-free]
                                     [--no-libcosim] [--no-simulate-ssp] [--no-ecos] [--no-profile]

One process, one run of everything (the baseline is measured in the same run):

- ``core``: the plain-Python simulator, ``bilateral.sim.scenarios.run(spec)`` on the RunSpec the
  parameter set was generated from (the RDOB synthesis is cached by a warm-up call first);
- ``master gauss-seidel`` / ``master jacobi``: ``bilateral.cosim.simulate_system`` on a loaded
  system (FMU extraction excluded; instantiation, initialization, stepping and recording
  included);
- ``libcosim``: libcosimpy's ``CosimExecution`` in a subprocess on the shipped archive's variant
  ``<set>.ssd`` (:mod:`bilateral.cosim.libcosim`; no value set from outside); the time is
  ``simulate_until`` (libcosim's initialization and the steps), loading is reported apart;
- ``Ecos``: :mod:`bilateral.cosim.ecos` (ecospy) in a subprocess on the archive with the set's name;
  the time is Ecos' initialization and the steps, one at a time with every output read after each
  (loading is not in it);
- ``fmpy simulate_ssp``: ``fmpy.ssp.simulate_ssp`` with the parameter set it needs
  (:func:`simulate_ssp_parameter_set`); one call extracts, instantiates and runs.

Every engine's wall time is the best of ``--repeat`` runs (the machine is shared: the best is the
least disturbed), the median is printed too, and the CPU time of the running thread(s); core and
master runs are interleaved so that they see the same load, and their run-by-run ratio is
printed.  Then the agreement of libcosim and simulate_ssp
with the master's ``jacobi`` run, and where the master's time goes: microseconds per FMU per step
(set, doStep, get; ``simulate_system(profile=...)``) next to the floor of pythonfmu + ctypes,
measured in the same run on a chain of 8 trivial pythonfmu FMUs (one setReal, doStep, getReal
each; ``tests/cosim_fixtures.py``).

The helpers are used by tests/test_project_libcosim.py, so the benchmark compares what the tests
check.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "src"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

H = 0.002
STOP = 10.0


# ------------------------------------------------------------------ the archive
def ensure_archive(dist: Path | None) -> Path:
    """dist/bilateral.ssp, built into a temporary folder when ``dist`` has none."""
    if dist is not None and (Path(dist) / "bilateral.ssp").is_file():
        return Path(dist) / "bilateral.ssp"
    from bilateral.build import dist

    out = Path(tempfile.mkdtemp(prefix="bench_cosim_"))
    dist.build_all(out, verbose=False, loop=False)
    return out / "bilateral.ssp"


# -------------------------------------------------------------------- libcosim
def libcosim_ssd_of(archive: Path, parameter_set: str, into: Path) -> Path:
    """The shipped SSD libcosim loads for ``parameter_set``: ``<set>.ssd`` of the extracted archive."""
    from bilateral.cosim.libcosim import ssd_in

    return ssd_in(archive, parameter_set, into)


def start_value_table(system, coupling: str) -> dict:
    """``{component: [[value reference, "Real"|"Integer"|"Boolean", value], ...]}``: the master's
    resolved start values for ``coupling`` (SSD bindings, parameter set, --set, CouplingOffset),
    for libcosim's ``*_initial_value`` calls."""
    out = {}
    for comp in system.components:
        rows = []
        for var, (value, _origin) in system.start_values(coupling)[comp.name].items():
            mv = comp.variables[var]
            typ = "Integer" if mv.type == "Enumeration" else mv.type
            if typ == "Real":
                value = float(value)
            elif typ == "Integer":
                value = int(value)
            elif typ == "Boolean":
                value = bool(value)
            else:
                raise ValueError(f"{comp.name}.{var}: {typ} start values are not passed to libcosim")
            rows.append([mv.valueReference, typ, value])
        out[comp.name] = rows
    return out


def run_libcosim(ssp, starts: dict, steps: int, h: float = H, series: bool = True, timeout: float = 600) -> dict:
    """Run libcosim in a subprocess; ``{"ok", "load_s", "run_s", "error", "series": {name:
    {"time_ns", "step", "values"}}}`` (every output of every slave)."""
    job = {"ssp": str(ssp), "steps": int(steps), "step_ns": int(round(h * 1e9)), "starts": starts,
           "series": series}
    worker = "from bilateral.cosim.libcosim import _worker; _worker()"  # bilateral.cosim.libcosim.run_job
    p = subprocess.run([sys.executable, "-c", worker], input=json.dumps(job), capture_output=True,
                       text=True, timeout=timeout, env={**os.environ, "PYTHONPATH": os.pathsep.join(
                           [str(ROOT / "src")] + [x for x in [os.environ.get("PYTHONPATH")] if x])})
    lines = p.stdout.strip().splitlines()
    if p.returncode != 0 or not lines:
        raise RuntimeError(f"libcosim worker failed (exit {p.returncode}): {p.stderr[-2000:]}")
    return json.loads(lines[-1])


def libcosim_difference(ours: np.ndarray, lc: dict) -> dict:
    """``{column: max |libcosim - master|}`` over every row (same time stamps: step j at t_j)."""
    out = {}
    n = len(ours)
    for name, s in lc["series"].items():
        if s["step"] != list(range(n)):
            raise AssertionError(f"{name}: libcosim steps {s['step'][:3]}... do not match the master's {n} rows")
        out[name] = float(np.max(np.abs(np.asarray(s["values"], dtype=float) - ours[name].astype(float))))
    return out


# ------------------------------------------------------------- fmpy simulate_ssp
def run_ecos(archives: list, parameter_set: str, stop: float, into: Path, timeout: float = 1200) -> list:
    """``[(result, outcome)]`` of :mod:`bilateral.cosim.ecos` runs of ``archives``, in one subprocess."""
    into.mkdir(parents=True, exist_ok=True)
    jobs = [{"ssp": str(a), "set": parameter_set, "stop": stop, "out": str(into / f"{i}.npy")}
            for i, a in enumerate(archives)]
    p = subprocess.run([sys.executable, "-c", "from bilateral.cosim.ecos import _worker; _worker()"],
                       input=json.dumps(jobs), capture_output=True, text=True, timeout=timeout)
    if p.returncode != 0:
        raise RuntimeError(f"Ecos worker failed (exit {p.returncode}): {p.stderr[-2000:]}")
    outcomes = json.loads(p.stdout.strip().splitlines()[-1])
    return [(np.load(j["out"], allow_pickle=True), o) for j, o in zip(jobs, outcomes)]


def simulate_ssp_parameter_set(path, resource=None, system=None, coupling: str = "jacobi"):
    """fmpy's ParameterSet for ``simulate_ssp``: an .ssv read with fmpy's ``read_ssv`` (a file,
    or ``resource`` inside the archive ``path``), plus the SSD's CouplingOffset for ``coupling``
    (fmpy applies neither the SSD's bindings nor its annotation).  Booleans become 1.0/0.0: fmpy
    sets a Boolean to ``value != 0.0``, which is true for the text "false" as well."""
    from fmpy.ssp.ssd import Parameter, read_ssv

    ps = read_ssv(str(path), resource=resource)
    offsets = system.coupling_offsets(coupling) if system is not None else {}
    by_name = {p.name: p for p in ps.parameters}
    for (comp, var), add in offsets.items():
        key = f"{comp}.{var}"
        p = by_name.get(key)
        if p is None:
            mv = system.component(comp).variables[var]
            p = Parameter(name=key)
            p.type, p.value = mv.type, mv.start
            ps.parameters.append(p)
        base = float(p.value)
        p.value = str(int(base + add)) if p.type in ("Integer", "Enumeration") else repr(base + add)
    for p in ps.parameters:
        if p.type == "Boolean":
            p.value = 1.0 if str(p.value).strip().lower() in ("true", "1") else 0.0
    return ps


def run_simulate_ssp(archive, parameter_set, stop: float = STOP, h: float = H):
    """(result, (wall s, CPU s)) of one ``fmpy.ssp.simulate_ssp`` call."""
    from fmpy.ssp.simulation import simulate_ssp

    tic, cpu = time.perf_counter(), time.thread_time()
    r = simulate_ssp(str(archive), stop_time=stop, step_size=h, parameter_set=parameter_set)
    return r, (time.perf_counter() - tic, time.thread_time() - cpu)


def simulate_ssp_difference(ours: np.ndarray, theirs: np.ndarray, skip: int = 0) -> dict:
    """``{column: max |simulate_ssp row k - master row k+1|}`` over k >= ``skip``: simulate_ssp
    stamps a row with its step's start time, so its row k holds the values at t_{k+1}."""
    m = min(len(theirs), len(ours) - 1)
    out = {"time": float(np.max(np.abs(theirs["time"][:m] - ours["time"][:m])))}
    for name in theirs.dtype.names[1:]:
        if name in ours.dtype.names:
            d = np.abs(theirs[name][skip:m].astype(float) - ours[name][skip + 1:m + 1].astype(float))
            out[name] = float(np.max(d)) if len(d) else 0.0
    return out


# ------------------------------------------------------------------- the floor
FLOOR_SCRIPT = """
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class BenchCosimFloor(Fmi2Slave):
    # y = u after each step; the setter, the getter and do_step do the least they can
    def __init__(self, **kw):
        super().__init__(**kw)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def set_real(self, vrs, values):
        self.u = values[0]

    def get_real(self, vrs):
        return [self.y]

    def do_step(self, t, h):
        self.y = self.u
        return True
"""


def floor_system(tmp: Path, steps: int = 5000) -> Path:
    """An SSP folder of 8 minimal pythonfmu FMUs in a chain (``FLOOR_SCRIPT``: one setReal,
    doStep and getReal per step, each a line of Python): what pythonfmu + ctypes cost per call.

    Build it before any pythonfmu FMU is instantiated in the process: pythonfmu puts each
    instance's resources/ first on sys.path, and an ``import pythonfmu`` after that finds the
    FMU's bundled copy of pythonfmu, which has no binaries (the built FMU would have none).
    """
    from pythonfmu.builder import FmuBuilder

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the test fixtures
    from cosim_fixtures import SSDBuilder

    src = tmp / "floor_src"
    src.mkdir(parents=True, exist_ok=True)
    script = src / "bench_cosim_floor.py"  # a unique module name (pythonfmu imports it by name)
    script.write_text(FLOOR_SCRIPT)
    fmu = Path(FmuBuilder.build_FMU(script, dest=src))
    b = SSDBuilder("floor")
    prev = None
    for i in range(8):
        b.component(f"f{i}", "resources/Floor.fmu", [("u", "input", "Real"), ("y", "output", "Real")])
        if prev:
            b.connect(prev, "y", f"f{i}", "u")
        prev = f"f{i}"
    b.experiment(start=0.0, stop=steps * H, step=H)
    return b.write_dir(tmp / "floor", {"resources/Floor.fmu": fmu})


def floor_per_call(ssp: Path, repeat: int = 5) -> dict:
    """µs per call of the master's loop on :func:`floor_system` (best of ``repeat``):
    ``{"set", "doStep", "get", "fmu_step"}`` (fmu_step: set + doStep + get)."""
    from bilateral.cosim import load_system, simulate_system

    with load_system(ssp) as s:
        best = None
        for _ in range(repeat):
            prof: dict = {}
            simulate_system(s, profile=prof)
            if best is None or prof["loop_s"] < best["loop_s"]:
                best = prof
    n = best["steps"]
    comps = [best["components"][f"f{i}"] for i in range(1, 8)]  # f0 has no connected input
    out = {k: statistics.median(c[k] for c in comps) / n * 1e6 for k in ("set", "doStep", "get")}
    out["fmu_step"] = out["set"] + out["doStep"] + out["get"]
    return out


# ----------------------------------------------------------------------- main
def _timed(fn, repeat):
    """(last result, [(wall s, CPU s of this thread), ...])."""
    times, out = [], None
    for _ in range(repeat):
        tic, cpu = time.perf_counter(), time.thread_time()
        out = fn()
        times.append((time.perf_counter() - tic, time.thread_time() - cpu))
    return out, times


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dist", default=str(ROOT / "dist"), help="folder with bilateral.ssp (built if missing)")
    ap.add_argument("--parameter-set", default="noise-free")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--no-libcosim", action="store_true")
    ap.add_argument("--no-simulate-ssp", action="store_true")
    ap.add_argument("--no-ecos", action="store_true")
    ap.add_argument("--no-profile", action="store_true")
    args = ap.parse_args(argv)

    from bilateral.cosim import load_system, simulate_system
    from bilateral.project import PARAMETER_SETS
    from bilateral.sim import scenarios as sc

    archive = ensure_archive(Path(args.dist))
    spec = PARAMETER_SETS[args.parameter_set][0]
    R = max(1, args.repeat)
    tmp = Path(tempfile.mkdtemp(prefix="bench_cosim_"))
    floor_ssp = None if args.no_profile else floor_system(tmp)  # first: see floor_system
    rows = {}  # engine -> (times, note)

    sc.run(spec)  # warm-up: the RDOB design is cached
    results = {}
    with load_system(archive, parameter_set=args.parameter_set) as system:
        n = int(round(STOP / system.step_size))
        simulate_system(system)  # warm-up: first loads of the libraries
        # interleaved, so that the three see the same load of the (shared) machine
        engines = {"core (plain Python)": (lambda: sc.run(spec), "bilateral.sim.scenarios.run"),
                   "master gauss-seidel": (lambda: simulate_system(system, coupling="gauss-seidel"),
                                           "bilateral.cosim.simulate_system"),
                   "master jacobi": (lambda: simulate_system(system, coupling="jacobi"),
                                     "bilateral.cosim.simulate_system")}
        for name, (_, note) in engines.items():
            rows[name] = ([], note)
        outs = {}
        for _ in range(R):
            for name, (fn, _) in engines.items():
                outs[name], t = _timed(fn, 1)
                rows[name][0].extend(t)
        assert not outs["core (plain Python)"].diverged
        results["gauss-seidel"], results["jacobi"] = outs["master gauss-seidel"], outs["master jacobi"]
        system_calls = []  # FMI calls per step per component: a batched set/get per type
        for comp in system.components:
            into = {c.type for c in system.connections if c.dst is comp}
            outs = {("Integer" if v.type in ("Enumeration", "Integer") else v.type)
                    for v in comp.model_description.modelVariables if v.causality == "output"}
            system_calls.append({"set": len(into), "doStep": 1, "get": len(outs)})
        profile = None
        if not args.no_profile:
            best = None
            for _ in range(R):
                prof: dict = {}
                simulate_system(system, coupling="gauss-seidel", profile=prof)
                if best is None or prof["loop_s"] < best["loop_s"]:
                    best = prof
            profile = best
        ps = None if args.no_simulate_ssp else simulate_ssp_parameter_set(
            archive, f"parameters/{args.parameter_set}.ssv", system)

    agreement = {}
    lc_load = None
    if not args.no_libcosim:
        try:
            import libcosimpy  # noqa: F401
        except ImportError:
            print("libcosimpy is not installed: libcosim skipped")
        else:
            copy = libcosim_ssd_of(archive, args.parameter_set, tmp / "libcosim")  # as shipped: no values set
            first = run_libcosim(copy, {}, n, series=True)
            if first.get("error"):
                raise SystemExit(f"libcosim: {first['error']}")
            diff = libcosim_difference(results["jacobi"], first)
            agreement["libcosim vs master jacobi, every output, every row"] = max(diff.values())
            runs = [first] + [run_libcosim(copy, {}, n, series=False) for _ in range(R - 1)]
            rows["libcosim 0.0.6"] = ([(r["run_s"], r["cpu_s"]) for r in runs],
                                      "CosimExecution.simulate_until (subprocess; CPU of all its threads)")
            lc_load = min(r["load_s"] for r in runs)
    if not args.no_ecos:
        ecos = run_ecos([archive] * R, args.parameter_set, STOP, tmp / "ecos")
        agreement["Ecos vs master jacobi, every output, every row"] = max(
            float(np.max(np.abs(ecos[0][0][k] - results["jacobi"][k]))) for k in results["jacobi"].dtype.names)
        rows["Ecos 0.7.2"] = ([(o["run_s"], o["cpu_s"]) for _, o in ecos],
                              "bilateral.cosim.ecos (subprocess; init + steps, one at a time)")
    if ps is not None:
        sim_runs = [run_simulate_ssp(archive, ps) for _ in range(max(1, min(R, 3)))]
        rows["fmpy simulate_ssp"] = ([t for _, t in sim_runs], "fmpy.ssp.simulate_ssp (extract + run)")
        d_all = simulate_ssp_difference(results["jacobi"], sim_runs[0][0])
        d_late = simulate_ssp_difference(results["jacobi"], sim_runs[0][0], skip=int(round(1.0 / H)))
        agreement["simulate_ssp row k vs master jacobi row k+1, every row"] = max(
            v for k, v in d_all.items() if k != "time")
        agreement["  ... from t = 1 s on"] = max(v for k, v in d_late.items() if k != "time")
        agreement["  ... time stamps (simulate_ssp accumulates t += h)"] = d_all["time"]

    def best(name, i=0):
        return min(t[i] for t in rows[name][0])

    base_gs, base_core = best("master gauss-seidel"), best("core (plain Python)")
    cpu_gs, cpu_core = best("master gauss-seidel", 1), best("core (plain Python)", 1)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"closed loop {args.parameter_set}: {STOP:g} s at {H * 1e3:g} ms ({n} steps), 8 FMUs; "
          f"best of {R} (median in brackets); {os.cpu_count()} CPUs, load average {load:.1f}")
    print(f"{'engine':<22}{'wall s':>16}{'x real time':>13}{'/ master GS':>12}{'/ core':>8}"
          f"{'CPU s':>8}{'CPU / core':>11}")
    for name, (times, note) in rows.items():
        w, c = best(name), best(name, 1)
        print(f"{name:<22}{w:>8.3f} ({statistics.median(t[0] for t in times):.3f}){STOP / w:>12.1f}x"
              f"{w / base_gs:>11.2f}x{w / base_core:>7.2f}x{c:>8.3f}{c / cpu_core:>10.2f}x   {note}")
    if lc_load is not None:
        print(f"  (libcosim load + instantiate, not in its wall time: {lc_load:.3f} s)")
    if agreement:
        print("\nagreement (max abs difference):")
        for k, v in agreement.items():
            print(f"  {k:<58}{v:.3g}")
    if profile is not None:
        steps = profile["steps"]
        print(f"\nwhere the master's time goes (gauss-seidel, profiled run, us per step; loop "
              f"{profile['loop_s'] / steps * 1e6:.1f} us/step, initialization {profile['init_s'] * 1e3:.0f} ms)")
        print(f"  {'component':<15}{'set':>7}{'doStep':>8}{'get':>7}{'total':>8}")
        total = 0.0
        for comp, d in profile["components"].items():
            us = [d[k] / steps * 1e6 for k in ("set", "doStep", "get")]
            total += sum(us)
            print(f"  {comp:<15}{us[0]:>7.2f}{us[1]:>8.2f}{us[2]:>7.2f}{sum(us):>8.2f}")
        print(f"  {'recording':<15}{profile['record_s'] / steps * 1e6:>30.2f}")
        fl = floor_per_call(floor_ssp, repeat=R)
        calls = {"set": 0, "doStep": 0, "get": 0}
        for comp in system_calls:
            for k, m in comp.items():
                calls[k] += m
        floor_total = sum(calls[k] * fl[k] for k in calls)
        print(f"  sum of the FMU blocks: {total:.1f} us/step ({total / 8:.1f} us per FMU-step)")
        print(f"  floor, pythonfmu + ctypes with one-line Python methods (same run): set {fl['set']:.2f}, "
              f"doStep {fl['doStep']:.2f}, get {fl['get']:.2f} us per call")
        print(f"  the loop makes {calls['set']} set, {calls['doStep']} doStep and {calls['get']} get calls per "
              f"step: floor {floor_total:.1f} us/step; the FMUs' own Python (faces + models) "
              f"{total - floor_total:.1f} us/step")
    gs = base_gs
    pair = [g[0] / c[0] for g, c in zip(rows["master gauss-seidel"][0], rows["core (plain Python)"][0])]
    print(f"\nmaster gauss-seidel / core, run by run (interleaved): median {statistics.median(pair):.2f}x, "
          f"range {min(pair):.2f}-{max(pair):.2f}x")
    print("targets (best wall time; CPU time in brackets):")
    print(f"  master >= 40x real time ({STOP:g} s in <= {STOP / 40:.2f} s): {STOP / gs:.1f}x "
          f"({STOP / cpu_gs:.1f}x) -> {'met' if gs <= STOP / 40 else 'NOT met'}")
    if "libcosim 0.0.6" in rows:
        lc = best("libcosim 0.0.6")
        print(f"  master faster than libcosim: {lc / gs:.1f}x faster -> {'met' if gs < lc else 'NOT met'}")
    print(f"  master <= 3x the plain-Python simulator: {gs / base_core:.2f}x ({cpu_gs / cpu_core:.2f}x) -> "
          f"{'met' if gs <= 3 * base_core else 'NOT met'}")
    sys.stdout.flush()
    import shutil

    shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    # see LIBCOSIM_WORKER: pythonfmu's exit-time destructor may abort the process after the work
    os._exit(code)
