#!/usr/bin/env python3
"""dist/BilateralLoop.fmu (the closed loop as one FMU): speed through ``fmpy simulate`` and in a plain C host.

    python benchmarks/bench_loop.py [--dist dist/] [--repeat 3] [--stop-time 10] [--no-floor]
    python benchmarks/bench_loop.py [--dist dist/] --compare robust-bilateral noise-free ...

One run of everything, the baseline measured in the same run:

- ``fmpy simulate``: the command a user types, ``fmpy simulate dist/BilateralLoop.fmu
  --output-interval 0.002``, wall time of the whole process (Python start, extraction, the run,
  the CSV), best of ``--repeat``; and ``fmpy.simulate_fmu`` in this process (extraction excluded);
- ``C host``: benchmarks/loop_host.c (compiled here with gcc -O2 -Wall -Wextra -Werror), doStep plus
  one fmi2GetReal of four outputs per step, wall time of the steps only (initialization printed
  apart).  An FMU that embeds pythonfmu FMUs needs libpython in the process: the host then gets
  ``LD_PRELOAD`` (fmi-facts), and the figure is that of the Python edition;
- baseline: the master (``bilateral.cosim.simulate_system``, Gauss-Seidel) on dist/bilateral.ssp
  with the same set, in this process;
- floor: the same container (eight instances, the SSD's links and order, every output) of a
  no-op C FMU (benchmarks/floor_fmu.c), through ``fmpy simulate`` and the C host: what the
  container, fmpy and the host cost before any model runs.

Targets (issue 14, for the native edition): >= 200x real time through ``fmpy simulate``, >= 2000x
in the C host.  Which FMUs the loop embeds is printed (build_fmu.LOOP_FMUS).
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


FLOOR_MD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Floor" guid="{{5b0c0f1e-0000-4000-8000-00000000f100}}"
    variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Floor" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.002"/>
  <ModelVariables>
{variables}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{outputs}
    </Outputs>
    <InitialUnknowns>
{outputs}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def floor_loop(tmp: Path, ssp: Path) -> Path:
    """The project's loop as a container of eight no-op C FMUs (benchmarks/floor_fmu.c), wired like
    dist/BilateralLoop.fmu (the SSD's components, connections, order and outputs; no parameters)."""
    import fmpy
    from fmu_manipulation_toolbox.assembly import Assembly

    from bilateral.cosim import load_system

    d = tmp / "floor"
    (d / "fmu" / "binaries" / "linux64").mkdir(parents=True)
    subprocess.run(["gcc", "-std=c99", "-O2", "-shared", "-fPIC", "-Wall", "-Wextra", "-Werror",
                    f"-I{Path(fmpy.__file__).parent / 'c-code'}", str(ROOT / "benchmarks" / "floor_fmu.c"),
                    "-o", str(d / "fmu" / "binaries" / "linux64" / "Floor.so")], check=True)
    sv = [f'    <ScalarVariable name="u{i}" valueReference="{i}" causality="input"><Real start="0"/>'
          "</ScalarVariable>" for i in range(8)]
    sv += [f'    <ScalarVariable name="y{i}" valueReference="{8 + i}" causality="output" initial="calculated">'
           "<Real/></ScalarVariable>" for i in range(16)]
    outs = "\n".join(f'      <Unknown index="{9 + i}" dependencies=""/>' for i in range(16))
    (d / "fmu" / "modelDescription.xml").write_text(FLOOR_MD.format(variables="\n".join(sv), outputs=outs))
    with zipfile.ZipFile(d / "Floor.fmu", "w") as zf:
        for f in (d / "fmu").rglob("*"):
            if f.is_file():
                zf.write(f, f.relative_to(d / "fmu").as_posix())
    with load_system(ssp) as system:
        order = [c.name for c in system.order("gauss-seidel")]
        port = {}
        for c in system.components:
            ins = [v.name for v in c.model_description.modelVariables if v.causality == "input"]
            outs_ = [v.name for v in c.model_description.modelVariables if v.causality == "output"]
            port.update({(c.name, n): f"u{i}" for i, n in enumerate(ins)})
            port.update({(c.name, n): f"y{i}" for i, n in enumerate(outs_)})
        desc = {"name": "FloorLoop.fmu", "step_size": H, "sequential": True, "mt": False, "auto_link": False,
                "auto_input": False, "auto_output": False, "fmu": [f"{n}.fmu" for n in order],
                "path": {f"{n}.fmu": "Floor.fmu" for n in order},
                "link": [[f"{c.src.name}.fmu", port[(c.src.name, c.src_var)], f"{c.dst.name}.fmu",
                          port[(c.dst.name, c.dst_var)]] for c in system.connections],
                "output": [[f"{c}.fmu", p, f"{c}.{v}"] for (c, v), p in port.items() if p.startswith("y")]}
    (d / "FloorLoop.json").write_text(json.dumps(desc))
    Assembly("FloorLoop.json", fmu_directory=d).make_fmu()
    return d / "FloorLoop.fmu"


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
            print(f"{name}: fmpy simulate wrote no rows (exit {p.returncode}; a diverging set: the container "
                  f"reports the controller's Discard as Error)")
            continue
        theirs = read_csv(str(out))
        with load_system(dist / "bilateral.ssp", parameter_set=name) as s:
            try:
                ours = simulate_system(s)
            except Diverged as exc:
                ours = exc.result
        n = min(len(theirs), len(ours))
        worst = max(float(np.max(np.abs(theirs[k][:n].astype(float) - ours[k][:n].astype(float))))
                    for k in theirs.dtype.names)
        print(f"{name}: {len(theirs)} rows (master {len(ours)}), every output: max |fmpy simulate - bilateral "
              f"simulate| = {worst}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dist", default=str(ROOT / "dist"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--stop-time", type=float, default=10.0)
    ap.add_argument("--no-floor", action="store_true", help="skip the container of no-op C FMUs")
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
    import build_fmu
    import fmpy

    from bilateral.cosim import load_system, simulate_system

    steps = int(round(args.stop_time / H))
    tmp = Path(tempfile.mkdtemp(prefix="bench_loop_"))
    try:
        rows = {}

        def command(path):
            cmd = [sys.executable, "-m", "fmpy.cli", "simulate", str(path), "--output-interval", repr(H),
                   "--stop-time", repr(args.stop_time), "--output-file", str(tmp / "out.csv")]
            times = []
            for _ in range(args.repeat):
                tic = time.perf_counter()
                p = subprocess.run(cmd, capture_output=True)
                if p.returncode not in (0, -6) or not (tmp / "out.csv").is_file():  # -6: pythonfmu at exit
                    raise SystemExit(f"fmpy simulate {path.name} failed: {p.stderr[-800:]}")
                times.append(time.perf_counter() - tic)
                (tmp / "out.csv").unlink()
            return times

        rows["fmpy simulate (the command, whole process)"] = command(fmu)
        def in_process(path):
            times = []
            for _ in range(args.repeat):
                unzipdir = fmpy.extract(str(path))
                tic = time.perf_counter()
                fmpy.simulate_fmu(unzipdir, stop_time=args.stop_time, output_interval=H, output=list(OUTPUTS),
                                  validate=False)
                times.append(time.perf_counter() - tic)
                shutil.rmtree(unzipdir, ignore_errors=True)
            return times

        rows["fmpy.simulate_fmu (in process, extracted)"] = in_process(fmu)
        exe = compile_host(tmp)
        host = [run_host(exe, fmu, tmp, steps) for _ in range(args.repeat)]
        rows["C host (loop_host.c, steps only)"] = [r["wall_s"] for r in host]
        rows["  ... its CPU time"] = [r["cpu_s"] for r in host]
        times = []
        with load_system(dist / "bilateral.ssp", parameter_set="robust-bilateral") as s:
            ours = simulate_system(s, stop=args.stop_time)  # also the warm-up
            for _ in range(args.repeat):
                tic = time.perf_counter()
                simulate_system(s, stop=args.stop_time)
                times.append(time.perf_counter() - tic)
        same = [float(ours[n][-1]) for n in OUTPUTS] == host[0]["last"]
        rows["baseline: master on bilateral.ssp (8 FMUs)"] = times
        if not args.no_floor:
            floor = floor_loop(tmp, dist / "bilateral.ssp")
            rows["floor: fmpy simulate, the loop of 8 no-op C FMUs"] = command(floor)
            rows["floor: fmpy.simulate_fmu, the same (in process)"] = in_process(floor)
            runs = [run_host(exe, floor, tmp, steps) for _ in range(args.repeat)]
            rows["floor: C host, the loop of 8 no-op C FMUs"] = [r["wall_s"] for r in runs]
            rows["  ... its CPU time (floor)"] = [r["cpu_s"] for r in runs]
        load = os.getloadavg()[0]
        print(f"BilateralLoop.fmu ({'pythonfmu' if embeds_python(fmu) else 'native'} edition inside; "
              f"build_fmu.LOOP_FMUS = {build_fmu.LOOP_FMUS!r}), robust-bilateral, {args.stop_time:g} s at "
              f"{H * 1e3:g} ms ({steps} steps); best of {args.repeat} (median); {os.cpu_count()} CPUs, "
              f"load average {load:.1f}")
        print(f"{'':<46}{'wall s':>16}{'x real time':>13}")
        for name, t in rows.items():
            print(f"{name:<46}{min(t):>8.3f} ({statistics.median(t):.3f}){args.stop_time / min(t):>12.1f}x")
        print(f"  C host initialization (instantiate .. exitInitializationMode): {min(r['init_s'] for r in host):.3f} s;"
              f" its last row {'=' if same else '!='} the master's ({', '.join(OUTPUTS)})")
        print(json.dumps({k: min(v) for k, v in rows.items()}))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
