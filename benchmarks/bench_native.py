#!/usr/bin/env python3
"""The native (C) BilateralController FMU against its floors and the pythonfmu edition, one run.

    python benchmarks/bench_native.py [--steps 200000] [--fmpy-steps 20000] [--repeat 3]
    python benchmarks/bench_native.py --libcosim [--dist dist] [--seconds 10] [--repeat 3]

Measured side by side (best of --repeat, each a mean over the steps):

- ``C host``: the plain C test host (tests/native/host.c, no Python in the process) calls
  6 x fmi2SetReal + fmi2DoStep + 2 x fmi2GetReal per step on the native controller (paper
  preset: both axes, RDOB, joint solve, GPC prediction; robust preset; adaptive preset) and on a no-op native FMU
  with the same inputs and outputs (the FMI call floor);
- ``fmpy``: the same calls through fmpy's FMU2Slave (6 setReal + doStep + 2 getReal, one value
  each) on the native controller, the no-op native FMU and the pythonfmu controller.

With ``--libcosim`` (only that): libcosim on dist/bilateral-native.ssp (its noise-free set) against libcosim's own
floor in the same run -- the same SSD with each of its 8 components a no-op native FMU (the
NoopController, connectors mapped in order, so the same slaves and the same 12 connections) --
and dist/bilateral.ssp (pythonfmu) for reference (issue 12: native within 1.5x of the floor).

With ``--loop`` (instead): the 10 s closed loop (noise-free, Jacobi, 2 ms) end to end, CSV included,
as times real time and by stage (load, run, write, close), side by side in one run (interleaved,
best of --repeat): the master on dist/bilateral-native.ssp with the generated and with the
reference loop, on dist/bilateral.ssp (pythonfmu), and the floor: 22 raw ctypes calls per step on
8 no-op native FMUs.  ``--dist dist`` uses a built dist/ instead of building one.

The FMUs are built (linux64) into a temporary folder.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))

from bilateral.build import fmi2, python_edition  # noqa: E402
from bilateral.build.dist import build_all  # noqa: E402

H = 0.002
INPUTS = ("yr", "yr_next", "y_s", "y_I", "enc_s", "enc_I")


def recorded_rows() -> list:
    """The controller's inputs in the project's 1 s closed loop (bilateral.build.crosscheck): a step at
    0.1 s, the paper's disturbances from 0.2 s; replayed from initialization again after the end."""
    from bilateral.build.crosscheck import _controller_inputs

    cols = _controller_inputs()
    return [[float(cols[n][k]) for n in INPUTS] for k in range(len(cols["yr"]))]


def host_ns(host: Path, fmu, params: dict, steps: int, rows_file: Path) -> float:
    from native_host import init_lines, run_host

    lines = init_lines(fmu, params, {}) + ["exit 0",
                                           f"bench 0 {steps} {H!r} {fmu.vr('u_s')} {fmu.vr('u_I')} {rows_file}"]
    ans = run_host(host, lines, timeout=600)
    if ans.results[-1].startswith("failed"):
        raise RuntimeError(f"the C host's run was refused: {ans.logs[-3:]}")
    return float(ans.results[-1])


def fmpy_us(path: Path, params: dict, steps: int, rows: list) -> float:
    from fmu_host import Instance

    with Instance(path, logging=False) as m:
        f = m.fmu
        ins = [[m.vr(n)] for n in INPUTS]
        outs = [[m.vr("u_s")], [m.vr("u_I")]]
        done, elapsed, first = 0, 0.0, True
        while done < steps:
            if not first:
                f.reset()
            first = False
            m.initialize(**params, **dict(zip(INPUTS, rows[0])))
            t = 0.0
            t0 = time.perf_counter()
            for row in rows[1:steps - done + 1]:
                for vr, v in zip(ins, row):
                    f.setReal(vr, [v])
                f.doStep(t, H)
                t += H
                for vr in outs:
                    f.getReal(vr)
            elapsed += time.perf_counter() - t0
            done += min(len(rows) - 1, steps - done)
        return elapsed / steps * 1e6


class _TimedSink:
    """A sink that times the sink it wraps (the CSV writing)."""

    def __init__(self, sink):
        self.sink, self.seconds = sink, 0.0

    def start(self, dtype) -> None:
        self.sink.start(dtype)

    def write(self, chunk) -> None:
        t0 = time.perf_counter()
        self.sink.write(chunk)
        self.seconds += time.perf_counter() - t0


def master_run(archive: Path, out: Path, loop: str, parameter_set: str | None = "noise-free") -> dict:
    """``bilateral simulate ARCHIVE -p noise-free --coupling jacobi --output OUT.csv`` in this process, timed
    by stage: load (read the archive, extract, resolve), run (instantiate, initialize, step: the CSV
    writing taken out), write (the CSV and its sidecar), close (the extracted FMUs removed)."""
    from bilateral.cosim import load_system, plan_run, run_plan
    from bilateral.cosim.results import ResultWriter

    t0 = time.perf_counter()
    system = load_system(archive, parameter_set=parameter_set)
    t1 = time.perf_counter()
    writer = ResultWriter(out, system, inputs=[archive])
    sink = _TimedSink(writer)
    prof = {"blocks": False}  # init and loop times, the loop untimed inside
    rows = run_plan(plan_run(system, coupling="jacobi", stop=10.0), sink=sink, loop=loop, profile=prof)
    t2 = time.perf_counter()
    writer.finish({"rows": rows}, complete=True)
    t3 = time.perf_counter()
    system.close()
    t4 = time.perf_counter()
    # (flush_s: the rows handed to the sink during the loop; the last chunk goes after it)
    return {"total": t4 - t0, "load": t1 - t0, "init": prof["init_s"], "loop": prof["loop_s"] - prof["flush_s"],
            "write": sink.seconds + t3 - t2, "close": t4 - t3}


def floor_run(noop: Path, steps: int = 5000) -> dict:
    """22 raw ctypes calls per step (7 fmi2SetReal, 8 fmi2DoStep, 7 fmi2GetReal, one value each: the
    master's calls on the native loop) on 8 instances of the no-op native FMU, as the generated loop
    makes them (our own function pointers, pre-allocated arrays, a status check per call)."""
    from ctypes import c_double, c_int, c_size_t, c_uint, c_void_p

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from bilateral.cosim.codegen import entry_point
    from bilateral.cosim.fmulog import callbacks

    unzipdir = extract(str(noop))
    md = read_model_description(unzipdir)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    calls, slaves = [], []
    for i in range(8):
        f = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=f"noop{i}")
        f.instantiate(callbacks=callbacks(), loggingOn=False)
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        slaves.append(f)
        calls.append((c_void_p(f.component), entry_point(f, "fmi2SetReal"), entry_point(f, "fmi2GetReal"),
                      entry_point(f, "fmi2DoStep", [c_void_p, c_double, c_double, c_int]), i > 0))
    vin, vout, one, buf = (c_uint * 1)(vr["yr"]), (c_uint * 1)(vr["u_s"]), c_size_t(1), (c_double * 1)(0.5)
    t0 = time.perf_counter()
    for k in range(steps):
        t = k * H
        for c, set_real, get_real, do_step, has_io in calls:
            if has_io and set_real(c, vin, one, buf) > 1:
                raise RuntimeError("fmi2SetReal refused")
            if do_step(c, t, H, 1) > 1:
                raise RuntimeError("fmi2DoStep refused")
            if has_io and get_real(c, vout, one, buf) > 1:
                raise RuntimeError("fmi2GetReal refused")
    total = time.perf_counter() - t0
    for f in slaves:
        f.terminate()
        f.freeInstance()
    return {"total": total, "load": 0.0, "init": 0.0, "loop": total, "write": 0.0, "close": 0.0}


def loop_bench(repeat: int, dist: Path | None) -> None:
    """The 10 s closed loop (noise-free, Jacobi, 2 ms, 5000 steps) end to end, CSV included, side by side."""
    with tempfile.TemporaryDirectory(prefix="bench_native_loop_") as tmp:
        tmp = Path(tmp)
        if dist is None:
            dist = tmp / "dist"
            build_all(dist, verbose=False, native_platforms=("linux64",))
        noop = fmi2.build_native("NoopController", tmp / "noop", ("linux64",), verbose=False)
        cases = (("master, native archive, generated loop", lambda: master_run(dist / "bilateral-native.ssp",
                                                                                tmp / "n.csv", "generated")),
                 ("master, native archive, reference loop", lambda: master_run(dist / "bilateral-native.ssp",
                                                                                tmp / "r.csv", "reference")),
                 ("master, pythonfmu archive, generated loop", lambda: master_run(dist / "bilateral.ssp",
                                                                                   tmp / "p.csv", "generated")),
                 ("floor: 22 raw ctypes calls/step, 8 no-op native FMUs", lambda: floor_run(noop)))
        best: dict = {}
        for _ in range(repeat):  # interleaved: the machine's load hits every case alike
            for label, fn in cases:
                r = fn()
                if label not in best or r["total"] < best[label]["total"]:
                    best[label] = r
        print("| 10 s closed loop (noise-free, jacobi, 5000 steps of 2 ms), CSV included | x real time | "
              "s total | load | instantiate + init | step loop | write CSV | close | us per step (loop) |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
        for label, _ in cases:
            r = best[label]
            print(f"| {label} | {10.0 / r['total']:.1f} | {r['total']:.3f} | {r['load']:.3f} | {r['init']:.3f} | "
                  f"{r['loop']:.3f} | {r['write']:.3f} | {r['close']:.3f} | {r['loop'] / 5000 * 1e6:.1f} |")
        gen = best[cases[0][0]]
        print(f"\nnative, generated loop: without the CSV {10.0 / (gen['total'] - gen['write']):.1f}x real time; "
              f"the step loop alone {10.0 / gen['loop']:.1f}x; the floor's calls are "
              f"{100 * best[cases[3][0]]['loop'] / gen['loop']:.0f}% of the step loop\n")


# ---------------------------------------------------- libcosim and its floor
NOOP_INPUTS, NOOP_OUTPUTS = INPUTS, ("u_s", "u_I")


def noop_floor_ssp(archive: Path, noop_fmu: Path, into: Path) -> Path:
    """The libcosim floor of ``archive``: the same SSD (its 8 components, 12 connections, step
    annotation, experiment) with every component a NoopController instance (native, nothing
    computed): component k's i-th connected input becomes the no-op's i-th input, its j-th
    connected output the no-op's j-th output; the other connectors and the parameter bindings go
    (the no-op has none of them).  So
    libcosim steps the same number of slaves and moves the same number of values per step; only
    the models' own work is gone.  Written as an SSP folder; returns its SystemStructure.ssd."""
    import shutil
    import zipfile

    from lxml import etree

    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    with zipfile.ZipFile(archive) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    used = {(c.get(e), c.get(k)) for c in root.iterfind(".//ssd:Connection", ns)
            for e, k in (("startElement", "startConnector"), ("endElement", "endConnector"))}
    rename = {}
    for comp in root.iterfind(".//ssd:Component", ns):
        comp.set("source", "resources/NoopController.fmu")
        ins = outs = 0
        conns = comp.find("ssd:Connectors", ns)
        for c in list(conns):
            kind = c.get("kind") if (comp.get("name"), c.get("name")) in used else None
            if kind == "input" and ins < len(NOOP_INPUTS):
                rename[(comp.get("name"), c.get("name"))] = NOOP_INPUTS[ins]
                c.set("name", NOOP_INPUTS[ins])
                ins += 1
            elif kind == "output" and outs < len(NOOP_OUTPUTS):
                rename[(comp.get("name"), c.get("name"))] = NOOP_OUTPUTS[outs]
                c.set("name", NOOP_OUTPUTS[outs])
                outs += 1
            else:  # parameters and the rest: the no-op has none
                conns.remove(c)
        for pb in comp.findall("ssd:ParameterBindings", ns):
            comp.remove(pb)
    for conn in root.iterfind(".//ssd:Connection", ns):
        for el, co in (("startElement", "startConnector"), ("endElement", "endConnector")):
            conn.set(co, rename[(conn.get(el), conn.get(co))])
    folder = into / "noop-floor"
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    shutil.copy(noop_fmu, folder / "resources" / "NoopController.fmu")
    ssd = folder / "SystemStructure.ssd"
    ssd.write_bytes(etree.tostring(root, xml_declaration=True, encoding="UTF-8"))
    return ssd


def libcosim_bench(dist: Path, repeat: int, seconds: float) -> None:
    """libcosim on bilateral-native.ssp (as shipped: its noise-free set) against the no-op floor of
    the same system, and bilateral.ssp (pythonfmu) for reference; best of ``repeat``, same run."""
    from bench_cosim import libcosim_ssd_of, run_libcosim

    with tempfile.TemporaryDirectory(prefix="bench_native_libcosim_") as tmp:
        tmp = Path(tmp)
        noop = fmi2.build_native("NoopController", tmp / "native", ("linux64",), verbose=False)
        floor = noop_floor_ssp(dist / "bilateral-native.ssp", noop, tmp)
        n = int(round(seconds / H))
        # the noise-free set as shipped for libcosim (<set>.ssd: the default set diverges at 0.084 s)
        runs = {"no-op floor (8 no-op native FMUs, same SSD)": floor,
                "bilateral-native.ssp": libcosim_ssd_of(dist / "bilateral-native.ssp", "noise-free", tmp / "n"),
                "bilateral.ssp (pythonfmu)": libcosim_ssd_of(dist / "bilateral.ssp", "noise-free", tmp / "p")}
        best = {k: float("inf") for k in runs}
        for _ in range(repeat):  # interleaved: outside load hits each alike
            for label, ssp in runs.items():
                r = run_libcosim(ssp, {}, n, series=False)
                if r.get("error") or not r.get("ok"):
                    raise SystemExit(f"libcosim on {label}: {r.get('error')}")
                best[label] = min(best[label], r["run_s"])
    floor_s = best["no-op floor (8 no-op native FMUs, same SSD)"]
    print(f"| libcosim, {seconds:g} s at {H * 1000:g} ms ({n} steps), best of {repeat} | s wall | us per step "
          "| x real time | x the floor |")
    print("|---|---:|---:|---:|---:|")
    for label, t in best.items():
        print(f"| {label} | {t:.3f} | {t / n * 1e6:.1f} | {seconds / t:.1f} | {t / floor_s:.2f} |")
    print()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=200_000, help="steps per C-host measurement")
    ap.add_argument("--fmpy-steps", type=int, default=20_000, help="steps per fmpy measurement")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--loop", action="store_true", help="only the 10 s closed loop through the master")
    ap.add_argument("--libcosim", action="store_true",
                    help="only libcosim: bilateral-native.ssp against its no-op floor (and bilateral.ssp)")
    ap.add_argument("--dist", type=Path,
                    help="the built dist/ to use (--loop: default build one; --libcosim: default ./dist)")
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated time per libcosim run")
    args = ap.parse_args(argv)
    if args.libcosim:
        libcosim_bench(args.dist or ROOT / "dist", args.repeat, args.seconds)
        return 0
    if args.loop:
        loop_bench(args.repeat, args.dist)
        return 0

    from native_host import Fmu, compile_host

    with tempfile.TemporaryDirectory(prefix="bench_native_") as tmp:
        tmp = Path(tmp)
        dist = tmp / "dist"
        python_edition.build_one(python_edition.FmuSpec("fmu_src/bilateral_controller.py"), dist, verbose=False)
        native = fmi2.build_native("BilateralController", dist / "native", ("linux64",), verbose=False)
        noop = fmi2.build_native("NoopController", dist / "native", ("linux64",), verbose=False)
        host = compile_host(tmp / "host", ("-O2",))
        cn, nn = Fmu.open(native, tmp / "c"), Fmu.open(noop, tmp / "n")
        rows_data = recorded_rows()
        rows_file = tmp / "rows.txt"
        rows_file.write_text("".join(" ".join(repr(x) for x in r) + "\n" for r in rows_data))
        rows = []
        best = lambda f: min(f() for _ in range(args.repeat))  # noqa: E731
        for label, fmu, params in (("native controller, paper preset", cn, {}),
                                   ("native controller, robust preset", cn, {"preset": 2}),
                                   ("native controller, adaptive preset", cn, {"preset": 3}),
                                   ("no-op native FMU (floor)", nn, {})):
            rows.append(("C host", label, best(lambda: host_ns(host, fmu, params, args.steps, rows_file)) / 1000.0))
        for label, path, params in (("native controller, paper preset", native, {}),
                                    ("native controller, robust preset", native, {"preset": 2}),
                                    ("native controller, adaptive preset", native, {"preset": 3}),
                                    ("no-op native FMU (floor)", noop, {}),
                                    ("pythonfmu controller, paper preset", dist / "BilateralController.fmu", {}),
                                    ("pythonfmu controller, robust preset", dist / "BilateralController.fmu",
                                     {"preset": 2}),
                                    ("pythonfmu controller, adaptive preset", dist / "BilateralController.fmu",
                                     {"preset": 3})):
            rows.append(("fmpy FMU2Slave", label, best(lambda: fmpy_us(path, params, args.fmpy_steps, rows_data))))
    print("| host | FMU | us per step (6 setReal + doStep + 2 getReal) |")
    print("|---|---|---:|")
    for host_name, label, us in rows:
        print(f"| {host_name} | {label} | {us:.3f} |")
    c = {label: us for h, label, us in rows if h == "C host"}
    f = {label: us for h, label, us in rows if h == "fmpy FMU2Slave"}
    floor_c, floor_f = c["no-op native FMU (floor)"], f["no-op native FMU (floor)"]
    print()
    for preset in ("paper", "robust", "adaptive"):
        name = f"native controller, {preset} preset"
        print(f"{preset}: C host {c[name]:.3f} us (controller over the floor {c[name] - floor_c:.3f} us); "
              f"fmpy {f[name]:.2f} us = floor + {f[name] - floor_f:.2f} us; "
              f"pythonfmu {f[f'pythonfmu controller, {preset} preset']:.2f} us "
              f"({f[f'pythonfmu controller, {preset} preset'] / f[name]:.1f}x the native)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
