#!/usr/bin/env python3
"""Every engine side by side on the same archive and sets (issue 24), one command:

    python benchmarks/bench_engines.py [--dist dist] [--repeat 3] [--seconds 10] [--samples 12]

On dist/bilateral-native.ssp (the 8 native FMUs), the ``noise-free`` and ``robust-bilateral``
sets, 10 s at 2 ms (5000 steps), best of ``--repeat`` (interleaved: outside load hits each alike):

0. start-up: ``bilateral --help`` and a 1-step ``bilateral simulate`` (with a CSV, and without output);
1. stepping, Jacobi and Gauss-Seidel: the master's compiled, generated and reference loops
   (``profile["loop_s"]``: the step loop alone), libcosim (``simulate_until``; Jacobi only), Ecos
   (ecospy, one ``step(n)`` call: its fastest path; Jacobi only) if importable; the models' own
   work (dist/BilateralLoop.fmu, the same models as one FMU, in a plain C host); and each engine's
   floor: the same SSD with every component a no-op native FMU (benchmarks/bench_native.py's
   ``noop_floor_ssp``: the same slaves and connections, no model work);
2. whole processes: ``bilateral simulate ... --output x.csv`` (compiled, and generated as today's)
   against Ecos's whole process without output (import, load, init, step(n));
3. the 8-FMU loop in process, load to close, with Parquet and with CSV (× real time; always 10 s:
   benchmarks/bench_native.py's master_run);
4. the pythonfmu archive (dist/bilateral.ssp) in process with CSV: compiled against generated;
5. a campaign's samples/s on one core (``run_campaign(workers=0)``: what one Dask worker, a
   process with one thread, does; ``--samples`` samples against one, the fixed cost cancelled) on
   the native archive, compiled against generated.

Whole processes run with bytecode caching on (``PYTHONDONTWRITEBYTECODE`` removed), as an
installed package does.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "tests"))

H = 0.002
SETS = ("noise-free", "robust-bilateral")
COUPLINGS = ("jacobi", "gauss-seidel")
ECOS_SCRIPT = """
import ctypes, sys, time
t0 = time.perf_counter()
ctypes.CDLL(sys.prefix + "/lib/libtbb.so.12", mode=ctypes.RTLD_GLOBAL)
from ecospy import EcosLib, EcosSimulation
EcosLib.set_log_level("warn")
sim = EcosSimulation(%(h)r, ssp_path=%(folder)r)
sim.init(0.0, %(set)r)
t1 = time.perf_counter()
sim.step(%(n)d)
t2 = time.perf_counter()
theta = sim.get_real("scan_mirror::theta") if %(set)r else 0.0
sim.terminate()
sim.free()
print(t1 - t0, t2 - t1, repr(theta))
"""


def env() -> dict:
    e = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src")] + [x for x in [os.environ.get("PYTHONPATH")] if x])
    return e


def ecos_available() -> bool:
    try:
        ctypes.CDLL(os.path.join(sys.prefix, "lib", "libtbb.so.12"), mode=ctypes.RTLD_GLOBAL)
        import ecospy  # noqa: F401
    except (OSError, ImportError):
        return False
    return True


def ecos_folder(archive: Path, parameter_set, into: Path) -> tuple:
    """An SSP folder Ecos loads for ``parameter_set`` (its variant SSD as SystemStructure.ssd; Ecos
    applies the inline bindings of the set it is given by name) and that name."""
    folder = into / f"ecos-{archive.stem}-{parameter_set or 'floor'}"
    if folder.exists():
        shutil.rmtree(folder)
    with zipfile.ZipFile(archive) as z:
        z.extractall(folder)
    if parameter_set is None:
        return folder, None
    ssd = (folder / f"{parameter_set}.ssd").read_text()
    (folder / "SystemStructure.ssd").write_text(ssd)
    return folder, re.search(r'ParameterSet[^>]*name="([^"]+)"', ssd).group(1)


def run_ecos(folder: Path, set_name, n: int) -> dict:
    """Ecos in a fresh process: ``{"process", "load", "step", "theta"}`` (s; theta at the end)."""
    script = ECOS_SCRIPT % {"h": H, "folder": str(folder), "set": set_name, "n": n}
    tic = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env(), timeout=600)
    wall = time.perf_counter() - tic
    if r.returncode != 0:
        raise RuntimeError(f"ecos: {r.stderr[-1000:]}")
    load, step, theta = r.stdout.split()[-3:]
    return {"process": wall, "load": float(load), "step": float(step), "theta": float(theta)}


def master_steps(archive, parameter_set, coupling: str, loop: str, n: int) -> dict:
    """The master's step loop alone on ``archive`` (``profile["loop_s"]``, no file written)."""
    from bilateral.cosim import load_system, plan_run, run_plan
    from bilateral.cosim.errors import Diverged

    with load_system(archive, parameter_set=parameter_set) as system:
        prof = {"blocks": False}
        try:
            run_plan(plan_run(system, coupling=coupling, stop=n * H), loop=loop, profile=prof, sink=_Null())
        except Diverged:
            pass
    return {"step": prof["loop_s"], "cpu": prof["loop_cpu_s"], "init": prof["init_s"], "loop": prof["loop"]}


class _Null:
    def start(self, dtype) -> None:
        pass

    def write(self, chunk) -> None:
        pass


def whole_process(archive: Path, out: Path, loop: str, n: int) -> float:
    return timed([sys.executable, "-m", "bilateral", "simulate", str(archive), "-p", "noise-free", "--coupling",
                  "jacobi", "--stop-time", repr(n * H), "--output", str(out), "--loop", loop])


def timed(args) -> float:
    """Wall seconds of one process running ``args`` (it must succeed)."""
    tic = time.perf_counter()
    r = subprocess.run(args, capture_output=True, text=True, env=env(), timeout=600)
    wall = time.perf_counter() - tic
    if r.returncode != 0:
        raise RuntimeError(r.stderr[-1000:])
    return wall


def startup(native: Path, tmp: Path, repeat: int) -> None:
    """Issue 24's start-up target: ``bilateral --help`` and a 1-step ``bilateral simulate`` (with a CSV and
    without output) in <= 0.5 s wall each, best of ``repeat``, bytecode cached as an installed package's."""
    cli = [sys.executable, "-m", "bilateral"]
    one = [*cli, "simulate", str(native), "-p", "robust-bilateral", "--stop-time", repr(H)]
    rows = {"bilateral --help": [*cli, "--help"], "1-step bilateral simulate, CSV": [*one, "--output", str(tmp / "1.csv")],
            "1-step bilateral simulate, no output": one}
    for args in rows.values():
        timed(args)  # bytecode written once
    print("| start-up (target <= 0.5 s) | s wall |")
    print("|---|---:|")
    for label, args in rows.items():
        print(f"| {label} | {best(lambda: timed(args), repeat):.3f} |")
    print()


def campaign_rate(ssp: Path, samples: int, loop: str) -> float:
    """Samples/s of ssp/campaigns/plant-uncertainty.toml in this process (one core: what a Dask
    worker, a process with one thread, does), the master's default loop set to ``loop``: ``samples``
    samples against 1, so the campaign's fixed cost (its preparation loads the SSP once) cancels."""
    from bilateral.cosim import loops
    from bilateral.sweep import load_campaign, run_campaign

    old = loops.DEFAULT
    loops.DEFAULT = loop
    try:
        def batch(indices) -> float:
            c = load_campaign(ROOT / "ssp" / "campaigns" / "plant-uncertainty.toml")
            tic = time.perf_counter()
            run_campaign(c, None, workers=0, ssp=str(ssp), indices=indices)
            return time.perf_counter() - tic

        batch([0])  # warm: the worker's cached system
        return (samples - 1) / (batch(list(range(samples))) - batch([0]))
    finally:
        loops.DEFAULT = old


def best(fn, repeat: int, key=None):
    runs = [fn() for _ in range(repeat)]
    return min(runs, key=key) if key else min(runs)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dist", type=Path, default=ROOT / "dist")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--samples", type=int, default=12, help="campaign samples per timing")
    ap.add_argument("--skip", nargs="*", default=[], choices=["startup", "stepping", "process", "inproc",
                                                              "pythonfmu", "campaign"])
    args = ap.parse_args(argv)
    from bilateral.build import fmi2
    from bench_cosim import libcosim_ssd_of, run_libcosim
    from bench_native import master_run, noop_floor_ssp

    n = int(round(args.seconds / H))
    native, pyfmu = args.dist / "bilateral-native.ssp", args.dist / "bilateral.ssp"
    ecos = ecos_available()
    print(f"# bench_engines: {n} steps of {H} s, best of {args.repeat}; load average "
          f"{os.getloadavg()[0]:.2f}; ecospy {'importable' if ecos else 'NOT importable (skipped)'}\n")
    with tempfile.TemporaryDirectory(prefix="bench_engines_") as tmp:
        tmp = Path(tmp)
        noop = fmi2.build_native("NoopController", tmp / "noop", ("linux64",), verbose=False)
        floor_ssd = noop_floor_ssp(native, noop, tmp)
        if "startup" not in args.skip:
            startup(native, tmp, args.repeat)
        if "stepping" not in args.skip:
            stepping(args, n, native, floor_ssd, ecos, tmp, libcosim_ssd_of, run_libcosim)
        if "process" not in args.skip:
            rows = {}
            whole_process(native, tmp / "warm.csv", "compiled", 10)  # bytecode written once
            for label, loop in (("bilateral simulate, compiled, CSV", "compiled"),
                                ("bilateral simulate, generated, CSV", "generated")):
                rows[label] = best(lambda: whole_process(native, tmp / "p.csv", loop, n), args.repeat)
            # the floors: a process that only starts, one that only imports numpy (fmpy's package imports it),
            # one that only imports what a CSV run needs before its first step and for its output
            for label, code in (("floor: python -c pass", "pass"), ("floor: python -c 'import numpy'", "import numpy"),
                                ("floor: python -c 'import fmpy.fmi2, pyarrow.csv'", "import fmpy.fmi2, pyarrow.csv")):
                rows[label] = best(lambda: timed([sys.executable, "-c", code]), args.repeat)
            if ecos:
                folder, name = ecos_folder(native, "noise-free", tmp)
                rows["Ecos process (import, load, init, step(n)), no output"] = best(
                    lambda: run_ecos(folder, name, n)["process"], args.repeat)
            print("| whole process, native archive, noise-free, jacobi | s wall | x real time |")
            print("|---|---:|---:|")
            for label, t in rows.items():
                print(f"| {label} | {t:.3f} | {args.seconds / t:.1f} |")
            print()
        if "inproc" not in args.skip:
            print("| 8-FMU native loop in process, load to close (noise-free, jacobi) | x real time | s total | "
                  "load | init | step loop | write | close |")
            print("|---|---:|---:|---:|---:|---:|---:|---:|")
            # the floor: the same SSD with every component the no-op FMU (the same load, calls and rows to write)
            for label, archive, pset, loops in (("", native, "noise-free", ("compiled", "generated")),
                                                ("no-op floor, ", floor_ssd, None, ("compiled",))):
                for loop in loops:
                    for fmt in ("parquet", "csv"):
                        r = best(lambda: master_run(archive, tmp / f"o.{fmt}", loop, pset), args.repeat,
                                 key=lambda r: r['total'])
                        print(f"| {label}{loop}, {fmt} | {10.0 / r['total']:.0f} | {r['total']:.3f} | {r['load']:.3f} | "
                              f"{r['init']:.3f} | {r['loop']:.3f} | {r['write']:.3f} | {r['close']:.3f} |")
            print()
        if "pythonfmu" not in args.skip:
            res = {loop: best(lambda: master_run(pyfmu, tmp / "py.csv", loop), args.repeat, key=lambda r: r["total"])
                   for loop in ("compiled", "generated")}
            print("| pythonfmu archive in process, CSV (noise-free, jacobi) | s total | step loop | us/step |")
            print("|---|---:|---:|---:|")
            for loop, r in res.items():
                print(f"| {loop} | {r['total']:.3f} | {r['loop']:.3f} | {r['loop'] / n * 1e6:.1f} |")
            print(f"\npythonfmu archive: compiled {res['generated']['total'] / res['compiled']['total']:.2f}x the "
                  f"generated loop (whole run), {res['generated']['loop'] / res['compiled']['loop']:.2f}x (step loop)\n")
        if "campaign" not in args.skip:
            rates = {loop: max(campaign_rate(native, args.samples, loop) for _ in range(args.repeat))
                     for loop in ("compiled", "generated")}
            print("| campaign plant-uncertainty on the native archive, one core (a Dask worker's share) | samples/s |")
            print("|---|---:|")
            for loop, r in rates.items():
                print(f"| {loop} | {r:.2f} |")
            print(f"\ncampaign: compiled {rates['compiled'] / rates['generated']:.2f}x the generated loop\n")
    return 0


def stepping(args, n, native, floor_ssd, ecos, tmp, libcosim_ssd_of, run_libcosim) -> None:
    floor_dir = floor_ssd.parent
    # the master's floor: the same SSD without the coupling offsets of the controller's delays (the
    # no-op has no such parameters)
    master_floor = floor_dir / "master-floor.ssd"
    master_floor.write_text(re.sub(r"<bc:CouplingOffset[^>]*/>", "", floor_ssd.read_text()))
    table: dict = {}
    cpu: dict = {}

    def put(key, value, cpu_s=None):
        table[key] = min(table.get(key, float("inf")), value)
        if cpu_s is not None:
            cpu[key] = min(cpu.get(key, float("inf")), cpu_s)

    def master(key, *a):
        r = master_steps(*a)
        put(key, r["step"], r["cpu"])

    import bench_loop

    loop_host = bench_loop.compile_host(tmp)

    ecos_runs = {}
    if ecos:
        for s in SETS:
            ecos_runs[s] = ecos_folder(native, s, tmp)
        ecos_runs[None] = (floor_dir, None)
    lc_ssd = {s: libcosim_ssd_of(native, s, tmp / f"lc-{s}") for s in SETS}
    for _ in range(args.repeat):
        for s in SETS:
            for coupling in COUPLINGS:
                for loop in ("compiled", "generated") + (("reference",) if _ == 0 else ()):
                    master((s, coupling, f"master {loop}"), native, s, coupling, loop, n)
            r = run_libcosim(lc_ssd[s], {}, n, series=False)
            put((s, "jacobi", "libcosim"), r["run_s"])
            if ecos:
                put((s, "jacobi", "Ecos step(n)"), run_ecos(*ecos_runs[s], n)["step"])
        for coupling in COUPLINGS:
            master(("floor", coupling, "master compiled"), master_floor, None, coupling, "compiled", n)
            master(("floor", coupling, "master generated"), master_floor, None, coupling, "generated", n)
        # the models' own work: the same models as one FMU (dist/BilateralLoop.fmu, its defaults:
        # robust-bilateral) stepped by a plain C host (benchmarks/loop_host.c), no FMI call between them
        r = bench_loop.run_host(loop_host, args.dist / "BilateralLoop.fmu", tmp, n)
        put(("robust-bilateral", "gauss-seidel", "models' own: BilateralLoop.fmu in a C host"), r["wall_s"],
            r["cpu_s"])
        put(("floor", "jacobi", "libcosim"), run_libcosim(floor_ssd, {}, n, series=False)["run_s"])
        if ecos:
            put(("floor", "jacobi", "Ecos step(n)"), run_ecos(floor_dir, None, n)["step"])
    if ecos:  # the same system and set: Ecos ends where the master's Jacobi run ends
        from bilateral.cosim import load_system, simulate_system

        for s in SETS:
            with load_system(native, parameter_set=s) as system:
                ours = float(simulate_system(system, coupling="jacobi", stop=n * H)["scan_mirror.theta"][-1])
            theirs = run_ecos(*ecos_runs[s], n)["theta"]
            print(f"{s}: scan_mirror.theta at the end, master (jacobi) {ours!r}, Ecos {theirs!r}: "
                  f"{'equal' if ours == theirs else 'DIFFERENT'}")
        print()
    print(f"| stepping, native archive, {n} steps | set | coupling | s | us per step | CPU us per step | "
          "x real time | master compiled faster by |")
    print("|---|---|---|---:|---:|---:|---:|---:|")
    for (s, coupling, engine), t in sorted(table.items(), key=lambda kv: (kv[0][0] == "floor", kv[0])):
        ours = table.get((s, coupling, "master compiled"))
        c = cpu.get((s, coupling, engine))
        print(f"| {engine} | {s} | {coupling} | {t:.4f} | {t / n * 1e6:.2f} | "
              f"{'' if c is None else f'{c / n * 1e6:.2f}'} | {args.seconds / t:.0f} | {t / ours:.1f}x |")
    print()
    for s in SETS:
        c = table[(s, "jacobi", "master compiled")]
        parts = [f"{s}, jacobi: master compiled {c / n * 1e6:.2f} us/step"]
        if (s, "jacobi", "Ecos step(n)") in table:
            parts.append(f"{table[(s, 'jacobi', 'Ecos step(n)')] / c:.1f}x Ecos (target >= 4)")
        parts.append(f"{table[(s, 'jacobi', 'libcosim')] / c:.1f}x libcosim (target >= 10)")
        fl = table[("floor", "jacobi", "master compiled")]
        parts.append(f"{c / fl:.2f}x its own no-op floor ({fl / n * 1e6:.2f} us/step)")
        print("; ".join(parts))
    own = cpu[("robust-bilateral", "gauss-seidel", "models' own: BilateralLoop.fmu in a C host")]
    ours = cpu[("robust-bilateral", "gauss-seidel", "master compiled")]
    print(f"robust-bilateral, gauss-seidel, CPU time: master compiled {ours / n * 1e6:.2f} us/step against the "
          f"models' own {own / n * 1e6:.2f} us/step in a C host: {ours / own:.2f}x (target <= 2)")
    print()


if __name__ == "__main__":
    raise SystemExit(main())
