#!/usr/bin/env python3
"""dist/BilateralLoop.fmu (the closed loop as one FMU): speed in a plain C host and through fmpy, each
beside its floor, measured in the same run.

    python benchmarks/bench_loop.py [--dist dist/] [--repeat 3] [--stop-time 10] [--no-perf]
    python benchmarks/bench_loop.py [--dist dist/] --compare robust-bilateral noise-free ...

Rows (robust-bilateral, the FMU's defaults; 2 ms steps; best of ``--repeat``, median in brackets):

- ``C host``: benchmarks/loop_host.c (gcc -O2), doStep plus one fmi2GetReal of four outputs per
  step, wall and CPU time of the steps only; its floor: the same host on a no-op C FMU
  (benchmarks/floor_fmu.c) with the loop's modelDescription (same variables);
- ``fmpy.simulate_fmu`` in this process (extracted; every output recorded, as ``fmpy simulate``
  does) on the loop, on a minimal no-op FMU (one output) and on the no-op FMU with the loop's
  variables: what fmpy's loop and its recorder cost per step;
- ``fmpy simulate`` as a process (``fmpy simulate X.fmu --output-interval 0.002``: Python start,
  imports, extraction, the run, the CSV) on the same three, and ``python -c "import fmpy.cli"``:
  the start-up no FMU can avoid;
- baseline: the master (``bilateral.cosim.simulate_system``, Gauss-Seidel) on
  dist/bilateral-native.ssp with the same set, in this process;
- where the C host's time goes: ``perf record`` of the C host on the loop FMU's own sources/
  built with -g (the FMU's flags otherwise), per source file (skipped without perf).

Targets (issue 14): >= 2000x real time in the C host, >= 200x through ``fmpy simulate``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "src"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

H = 0.002
OUTPUTS = ("scan_mirror.theta", "detector.theta", "controller.u_s", "controller.u_I")


def compile_host(tmp: Path) -> Path:
    import fmpy

    exe = tmp / "loop_host"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{include}",
                    str(ROOT / "benchmarks" / "loop_host.c"), "-o", str(exe), "-ldl"], check=True)
    return exe


MINIMAL_MD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Floor" guid="{5b0c0f1e-0000-4000-8000-00000000f100}"
    variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Floor" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.002"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="1" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def noop_fmu(tmp: Path, name: str, md: bytes) -> Path:
    """A no-op C FMU (benchmarks/floor_fmu.c, built with as many values as ``md`` has variables) with
    the modelDescription ``md`` (its modelIdentifier set to Floor, no SourceFiles)."""
    import fmpy
    from lxml import etree

    root = etree.fromstring(md)
    cs = root.find("CoSimulation")
    cs.set("modelIdentifier", "Floor")
    for sf in cs.findall("SourceFiles"):
        cs.remove(sf)
    n = len(root.find("ModelVariables"))
    d = tmp / name
    (d / "binaries" / "linux64").mkdir(parents=True)
    subprocess.run(["gcc", "-std=c99", "-O2", "-shared", "-fPIC", "-Wall", "-Wextra", "-Werror", f"-DNVARS={n}",
                    f"-I{Path(fmpy.__file__).parent / 'c-code'}", str(ROOT / "benchmarks" / "floor_fmu.c"),
                    "-o", str(d / "binaries" / "linux64" / "Floor.so")], check=True)
    (d / "modelDescription.xml").write_bytes(etree.tostring(root, xml_declaration=True, encoding="UTF-8"))
    path = tmp / f"{name}.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        for f in d.rglob("*"):
            if f.is_file():
                zf.write(f, f.relative_to(d).as_posix())
    return path


def perf_profile(fmu: Path, exe: Path, tmp: Path, steps: int):
    """``[(percent, source file)]`` of the C host's run of the loop FMU, its sources/ built with -g
    (the native build's flags otherwise); None without perf."""
    from bilateral.build.toolchain import CFLAGS

    if not shutil.which("perf"):
        return None
    d = tmp / "perf"
    zipfile.ZipFile(fmu).extractall(d)
    import fmpy

    md = fmpy.read_model_description(str(fmu), validate=False)
    ident = md.coSimulation.modelIdentifier
    src = d / "sources"
    subprocess.run(["cc", *CFLAGS, "-g", "-shared", "-fPIC", "-I", ".", *sorted(p.name for p in src.glob("*.c")),
                    "-o", str(d / "binaries" / "linux64" / f"{ident}.so"), "-lm"], cwd=src, check=True)
    data = tmp / "perf.data"
    p = subprocess.run(["perf", "record", "-q", "-o", str(data), str(exe), str(d), ident, md.guid, str(steps),
                        repr(H)], capture_output=True, text=True)
    if p.returncode != 0:
        return None
    rep = subprocess.run(["perf", "report", "-i", str(data), "--stdio", "--sort", "srcfile"], capture_output=True,
                         text=True).stdout
    out = []
    for line in rep.splitlines():
        parts = line.split()
        if len(parts) >= 1 and parts[0].endswith("%") and not line.startswith("#"):
            out.append((float(parts[0][:-1]), parts[1] if len(parts) > 1 else "(unknown)"))
    return out


#: source files -> what they are (the rest: the C library)
PARTS = (("generic system engine (native/system)", ("bl_system.c",)),
         ("neutral core and FMI 2.0 face (native/core, native/fmi2)", ("bl_core.c", "bl_fmi2.c", "bl_repr.c")),
         ("the models' faces (native/faces)", ("BilateralController.c", "MotorPlant.c", "SignalSource.c",
                                               "TransportDelay.c")),
         ("the models' algorithms (native/models)", ("bilateral_controller.c", "blc_filters.c", "blc_checks.c",
                                                     "blc_paper.c", "blc_robust.c", "blc_adaptive.c", "motor_plant.c",
                                                     "noise.c", "bl_math.c", "signal_source.c", "transport_delay.c")))


def embeds_python(fmu: Path) -> bool:
    with zipfile.ZipFile(fmu) as zf:
        return any(n.endswith("pythonfmu/__init__.py") or "/pythonfmu/" in n for n in zf.namelist())


def host_env(fmu: Path) -> dict:
    env = dict(os.environ)
    if embeds_python(fmu):
        libdir = sysconfig.get_config_var("LIBDIR")
        env["LD_PRELOAD"] = str(Path(libdir) / sysconfig.get_config_var("LDLIBRARY"))
        # the embedded interpreter uses its own site-packages, not the venv's: give it the venv's
        env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p.endswith("site-packages"))
    return env


def run_host(exe: Path, fmu: Path, tmp: Path, steps: int) -> dict:
    import fmpy

    md = fmpy.read_model_description(str(fmu), validate=False)
    vr = {v.name: v.valueReference for v in md.modelVariables if v.causality == "output"}
    d = tmp / f"extracted-{fmu.stem}"
    if not d.exists():
        zipfile.ZipFile(fmu).extractall(d)
    p = subprocess.run([str(exe), str(d), md.coSimulation.modelIdentifier, md.guid, str(steps), repr(H),
                        *[str(vr[n]) for n in OUTPUTS]], capture_output=True, text=True, env=host_env(fmu),
                       timeout=3600)
    if p.returncode != 0:
        raise SystemExit(f"loop_host failed ({p.returncode}): {p.stderr[-1500:]}")
    words = p.stdout.split()
    out = {words[i]: float(words[i + 1]) for i in range(0, 12, 2)}
    out["last"] = [float(x) for x in words[13:]]
    return out


def compare(dist: Path, sets, tmp: Path) -> None:
    """``fmpy simulate dist/BilateralLoop.fmu --output-interval 0.002 [--start-values ...]`` over the whole
    DefaultExperiment against the master on dist/bilateral.ssp with the same set: max |difference|."""
    import numpy as np
    from fmpy.util import read_csv

    from bilateral.cosim import Diverged, load_system, simulate_system

    for name in sets:
        values = (dist / "BilateralLoop" / f"{name}.txt").read_text().split()
        out = tmp / f"{name}.csv"
        p = subprocess.run([sys.executable, "-m", "fmpy.cli", "simulate", str(dist / "BilateralLoop.fmu"),
                            "--output-interval", repr(H), "--output-file", str(out)]
                           + (["--start-values", *values] if values else []), capture_output=True, text=True)
        if not out.is_file():
            print(f"{name}: fmpy simulate wrote no rows (exit {p.returncode}): {p.stderr[-300:]}")
            continue
        theirs = read_csv(str(out))
        with load_system(dist / "bilateral-native.ssp", parameter_set=name) as s:
            try:
                ours = simulate_system(s)
            except Diverged as exc:
                ours = exc.result
        n = len(ours)  # a diverging set: fmpy samples the last successful time once more
        worst = max(float(np.max(np.abs(theirs[k][:n].astype(float) - ours[k][:n].astype(float))))
                    for k in theirs.dtype.names)
        print(f"{name}: {len(theirs)} rows (master {len(ours)}), every output: max |fmpy simulate - bilateral "
              f"simulate| = {worst}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dist", default=str(ROOT / "dist"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--stop-time", type=float, default=10.0)
    ap.add_argument("--no-perf", action="store_true", help="skip the perf profile of the C host")
    ap.add_argument("--compare", nargs="+", metavar="SET",
                    help="instead: compare fmpy simulate on the loop FMU with bilateral simulate, whole experiment")
    args = ap.parse_args(argv)
    dist = Path(args.dist)
    fmu = dist / "BilateralLoop.fmu"
    if not fmu.is_file():
        raise SystemExit(f"{fmu} is missing: python build_fmu.py")
    if args.compare:
        with tempfile.TemporaryDirectory(prefix="bench_loop_") as tmp:
            compare(dist, args.compare, Path(tmp))
        return 0
    import fmpy

    from bilateral.cosim import load_system, simulate_system

    steps = int(round(args.stop_time / H))
    tmp = Path(tempfile.mkdtemp(prefix="bench_loop_"))
    try:
        with zipfile.ZipFile(fmu) as zf:
            loop_md = zf.read("modelDescription.xml")
        minimal = noop_fmu(tmp, "NoopMinimal", MINIMAL_MD.encode())
        sized = noop_fmu(tmp, "NoopLoopSized", loop_md)
        n_vars = len(fmpy.read_model_description(str(fmu)).modelVariables)
        rows = {}  # name -> (times, seconds of simulated time)

        def process(path):
            cmd = [sys.executable, "-m", "fmpy.cli", "simulate", str(path), "--output-interval", repr(H),
                   "--stop-time", repr(args.stop_time), "--output-file", str(tmp / "out.csv")]
            times = []
            for _ in range(args.repeat):
                tic = time.perf_counter()
                p = subprocess.run(cmd, capture_output=True)
                if p.returncode != 0 or not (tmp / "out.csv").is_file():
                    raise SystemExit(f"fmpy simulate {path.name} failed: {p.stderr[-800:]}")
                times.append(time.perf_counter() - tic)
                (tmp / "out.csv").unlink()
            return times

        def in_process(path, interval=H):
            times = []
            for _ in range(args.repeat):
                unzipdir = fmpy.extract(str(path))
                tic = time.perf_counter()
                fmpy.simulate_fmu(unzipdir, stop_time=args.stop_time, output_interval=interval, validate=False)
                times.append(time.perf_counter() - tic)
                shutil.rmtree(unzipdir, ignore_errors=True)
            return times

        exe = compile_host(tmp)
        host = [run_host(exe, fmu, tmp, steps) for _ in range(args.repeat)]
        floor = [run_host(exe, sized, tmp, steps) for _ in range(args.repeat)]
        rows["C host: the loop FMU (wall)"] = [r["wall_s"] for r in host]
        rows["C host: the loop FMU (CPU)"] = [r["cpu_s"] for r in host]
        rows[f"C host: no-op FMU, the loop's {n_vars} variables (wall)"] = [r["wall_s"] for r in floor]
        rows[f"C host: no-op FMU, the loop's {n_vars} variables (CPU)"] = [r["cpu_s"] for r in floor]
        rows["fmpy.simulate_fmu in process: the loop FMU"] = in_process(fmu)
        rows["fmpy.simulate_fmu in process: no-op FMU, 1 output"] = in_process(minimal)
        rows[f"fmpy.simulate_fmu in process: no-op FMU, {n_vars} variables"] = in_process(sized)
        rows["  ... the loop FMU, a row every 20 ms (10 loop steps a doStep)"] = in_process(fmu, 10 * H)
        rows["fmpy simulate (process): the loop FMU"] = process(fmu)
        rows["fmpy simulate (process): no-op FMU, 1 output"] = process(minimal)
        rows[f"fmpy simulate (process): no-op FMU, {n_vars} variables"] = process(sized)
        startup = []
        for _ in range(args.repeat):
            tic = time.perf_counter()
            subprocess.run([sys.executable, "-c", "import fmpy.cli, fmpy.simulation"], check=True)
            startup.append(time.perf_counter() - tic)
        rows["  python -c 'import fmpy.cli' (no FMU, no run)"] = startup
        times = []
        with load_system(dist / "bilateral-native.ssp", parameter_set="robust-bilateral") as s:
            ours = simulate_system(s, stop=args.stop_time)  # also the warm-up
            for _ in range(args.repeat):
                tic = time.perf_counter()
                simulate_system(s, stop=args.stop_time)
                times.append(time.perf_counter() - tic)
        same = [float(ours[n][-1]) for n in OUTPUTS] == host[0]["last"]
        rows["baseline: the master on bilateral-native.ssp (8 FMUs)"] = times
        load = os.getloadavg()[0]
        print(f"BilateralLoop.fmu, robust-bilateral, {args.stop_time:g} s at {H * 1e3:g} ms ({steps} steps); best of "
              f"{args.repeat} (median); {os.cpu_count()} CPUs, load average {load:.1f}")
        print(f"{'':<62}{'s':>16}{'x real time':>13}")
        for name, t in rows.items():
            print(f"{name:<62}{min(t):>8.4f} ({statistics.median(t):.4f}){args.stop_time / min(t):>12.1f}x")
        init = min(r["init_s"] for r in host)
        print(f"C host initialization of the loop (instantiate .. exitInitializationMode): {init:.4f} s; its last row "
              f"{'=' if same else '!='} the master's ({', '.join(OUTPUTS)})")
        per = {k: 1e6 * min(v) / steps for k, v in rows.items()}
        print(f"per step: C host {per['C host: the loop FMU (CPU)']:.2f} us CPU (no-op floor "
              f"{per[f'C host: no-op FMU, the loop' + chr(39) + f's {n_vars} variables (CPU)']:.2f}); fmpy in process "
              f"{per['fmpy.simulate_fmu in process: the loop FMU']:.2f} us (no-op 1 output "
              f"{per['fmpy.simulate_fmu in process: no-op FMU, 1 output']:.2f}, {n_vars} variables "
              f"{per[f'fmpy.simulate_fmu in process: no-op FMU, {n_vars} variables']:.2f})")
        if not args.no_perf:
            prof = perf_profile(fmu, exe, tmp, 10 * steps)
            if prof is None:
                print("perf: not available (no profile)")
            else:
                print(f"where the C host's time goes (perf record, {10 * steps} steps, by source file):")
                for label, files in PARTS:
                    print(f"  {sum(p for p, f in prof if f in files):5.1f} %  {label}")
                rest = sum(p for p, f in prof if not any(f in files for _, files in PARTS))
                libm = sum(p for p, f in prof if f.startswith(("s_sin", "e_pow", "w_pow", "e_hypot", "s_frexp",
                                                                "e_log", "w_log", "e_exp", "s_cos", "fenv")))
                print(f"  {rest:5.1f} %  the C library (of which libm sin/pow/log/...: {libm:.1f} %) and the host")
        print(json.dumps({k: min(v) for k, v in rows.items()}))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
