#!/usr/bin/env python3
"""The native (C) BilateralController FMU against its floors and the pythonfmu edition, one run.

    python benchmarks/bench_native.py [--steps 200000] [--fmpy-steps 20000] [--repeat 3]

Measured side by side (best of --repeat, each a mean over the steps):

- ``C host``: the plain C test host (tests/native/host.c, no Python in the process) calls
  6 x fmi2SetReal + fmi2DoStep + 2 x fmi2GetReal per step on the native controller (paper
  preset: both axes, RDOB, joint solve, GPC prediction; robust preset) and on a no-op native FMU
  with the same inputs and outputs (the FMI call floor);
- ``fmpy``: the same calls through fmpy's FMU2Slave (6 setReal + doStep + 2 getReal, one value
  each) on the native controller, the no-op native FMU and the pythonfmu controller.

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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=200_000, help="steps per C-host measurement")
    ap.add_argument("--fmpy-steps", type=int, default=20_000, help="steps per fmpy measurement")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--loop", action="store_true", help="also the 10 s closed loop through the master")
    args = ap.parse_args(argv)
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
