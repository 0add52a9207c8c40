#!/usr/bin/env python3
"""The native (C) BilateralController FMU against its floors and the pythonfmu edition, one run.

    python benchmarks/bench_native.py [--steps 200000] [--fmpy-steps 20000] [--repeat 3]
    python benchmarks/bench_native.py --libcosim [--dist dist] [--seconds 10] [--repeat 3]

Measured side by side (best of --repeat, each a mean over the steps):

- ``C host``: the plain C test host (tests/native/host.c, no Python in the process) calls
  6 x fmi2SetReal + fmi2DoStep + 2 x fmi2GetReal per step on the native controller (paper
  preset: both axes, RDOB, joint solve, GPC prediction; robust preset) and on a no-op native FMU
  with the same inputs and outputs (the FMI call floor);
- ``fmpy``: the same calls through fmpy's FMU2Slave (6 setReal + doStep + 2 getReal, one value
  each) on the native controller, the no-op native FMU and the pythonfmu controller.

With ``--libcosim`` (only that): libcosim on dist/bilateral-native.ssp (its noise-free set) against libcosim's own
floor in the same run -- the same SSD with each of its 8 components a no-op native FMU (the
NoopController, connectors mapped in order, so the same slaves and the same 12 connections) --
and dist/bilateral.ssp (pythonfmu) for reference (issue 12: native within 1.5x of the floor).

With ``--loop``: the 10 s closed loop (noise-free, Jacobi, 2 ms) through the project's master on
dist/bilateral-native.ssp against dist/bilateral.ssp, end to end (load, run), as times real time.

The FMUs are built (linux64) into a temporary folder.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))

import build_fmu  # noqa: E402

H = 0.002
INPUTS = ("yr", "yr_next", "y_s", "y_I", "enc_s", "enc_I")


def recorded_rows() -> list:
    """The controller's inputs in the project's 1 s closed loop (bilateral.fmi.crosscheck): a step at
    0.1 s, the paper's disturbances from 0.2 s; replayed from initialization again after the end."""
    from bilateral.fmi.crosscheck import _controller_inputs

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
    from bilateral.fmi.host import Instance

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


def loop_bench(repeat: int) -> None:
    from bilateral.cosim import load_system, simulate_system

    with tempfile.TemporaryDirectory(prefix="bench_native_loop_") as tmp:
        dist = Path(tmp)
        build_fmu.build_all(dist, verbose=False, native_platforms=("linux64",))
        print("| 10 s closed loop (noise-free, jacobi, 2 ms), master | s wall | x real time |")
        print("|---|---:|---:|")
        for label, archive in (("bilateral.ssp (pythonfmu)", dist / "bilateral.ssp"),
                               ("bilateral-native.ssp (native)", dist / "bilateral-native.ssp")):
            best = float("inf")
            for _ in range(repeat):
                t0 = time.perf_counter()
                with load_system(archive, parameter_set="noise-free") as s:
                    simulate_system(s, coupling="jacobi", stop=10.0, logging_on=False)
                best = min(best, time.perf_counter() - t0)
            print(f"| {label} | {best:.3f} | {10.0 / best:.1f} |")
        print()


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
        noop = build_fmu.build_native("NoopController", tmp / "native", ("linux64",), verbose=False)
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
    ap.add_argument("--loop", action="store_true", help="also the 10 s closed loop through the master")
    ap.add_argument("--libcosim", action="store_true",
                    help="only libcosim: bilateral-native.ssp against its no-op floor (and bilateral.ssp)")
    ap.add_argument("--dist", default=str(ROOT / "dist"), help="the built archives (--libcosim)")
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated time per libcosim run")
    args = ap.parse_args(argv)
    if args.libcosim:
        libcosim_bench(Path(args.dist), args.repeat, args.seconds)
        return 0
    if args.loop:
        loop_bench(args.repeat)

    from native_host import Fmu, compile_host

    with tempfile.TemporaryDirectory(prefix="bench_native_") as tmp:
        tmp = Path(tmp)
        dist = tmp / "dist"
        build_fmu.build_one(build_fmu.FmuSpec("fmu_src/bilateral_controller.py"), dist, verbose=False)
        native = build_fmu.build_native("BilateralController", dist / "native", ("linux64",), verbose=False)
        noop = build_fmu.build_native("NoopController", dist / "native", ("linux64",), verbose=False)
        host = compile_host(tmp / "host", ("-O2",))
        cn, nn = Fmu.open(native, tmp / "c"), Fmu.open(noop, tmp / "n")
        rows_data = recorded_rows()
        rows_file = tmp / "rows.txt"
        rows_file.write_text("".join(" ".join(repr(x) for x in r) + "\n" for r in rows_data))
        rows = []
        best = lambda f: min(f() for _ in range(args.repeat))  # noqa: E731
        for label, fmu, params in (("native controller, paper preset", cn, {}),
                                   ("native controller, robust preset", cn, {"preset": 2}),
                                   ("no-op native FMU (floor)", nn, {})):
            rows.append(("C host", label, best(lambda: host_ns(host, fmu, params, args.steps, rows_file)) / 1000.0))
        for label, path, params in (("native controller, paper preset", native, {}),
                                    ("native controller, robust preset", native, {"preset": 2}),
                                    ("no-op native FMU (floor)", noop, {}),
                                    ("pythonfmu controller, paper preset", dist / "BilateralController.fmu", {}),
                                    ("pythonfmu controller, robust preset", dist / "BilateralController.fmu",
                                     {"preset": 2})):
            rows.append(("fmpy FMU2Slave", label, best(lambda: fmpy_us(path, params, args.fmpy_steps, rows_data))))
    print("| host | FMU | us per step (6 setReal + doStep + 2 getReal) |")
    print("|---|---|---:|")
    for host_name, label, us in rows:
        print(f"| {host_name} | {label} | {us:.3f} |")
    c = {label: us for h, label, us in rows if h == "C host"}
    f = {label: us for h, label, us in rows if h == "fmpy FMU2Slave"}
    floor_c, floor_f = c["no-op native FMU (floor)"], f["no-op native FMU (floor)"]
    print()
    for preset in ("paper", "robust"):
        name = f"native controller, {preset} preset"
        print(f"{preset}: C host {c[name]:.3f} us (controller over the floor {c[name] - floor_c:.3f} us); "
              f"fmpy {f[name]:.2f} us = floor + {f[name] - floor_f:.2f} us; "
              f"pythonfmu {f[f'pythonfmu controller, {preset} preset']:.2f} us "
              f"({f[f'pythonfmu controller, {preset} preset'] / f[name]:.1f}x the native)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
