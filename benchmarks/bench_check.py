#!/usr/bin/env python3
"""The targets of issue 22: the project's own checks and a failing check's report.

    python benchmarks/bench_check.py [--dist dist] [--jobs 2] [--repeat 1]

Prints, per repeat: the wall and CPU time (this process and its children) of
``bilateral check ssp/checks.toml`` on the native archive of ``--dist`` (every shipped set:
published figures and golden results; target <= 20 s on the 2-core machine), then the time of
writing the report (``--report``: index.html and one PNG per failure) of a failing check --
the project's checks with the golden results perturbed (``controller.c_s`` = 3 in every case),
timed from the finished runs to the last file written (target <= 2 s more): one failing case, and
all eight.  matplotlib's import is timed apart: ``bilateral check --report`` imports it in a
thread while the cases run.  The load average is
printed beside: the figures mean something only on an unloaded machine.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dist", default=str(ROOT / "dist"), help="the folder holding bilateral-native.ssp")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args(argv)
    import bilateral.fmi.preload  # noqa: F401
    from bilateral.check.checksfile import load_checks
    from bilateral.check.cli import run_cases
    from bilateral.check.outputs import write_report

    checks = ROOT / "ssp" / "checks.toml"
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for k in range(args.repeat):
        tic = time.perf_counter()
        cases = load_checks(checks, {"dist": args.dist})
        results = run_cases(cases, args.jobs)
        wall = time.perf_counter() - tic
        n = sum(len(r.verdicts) for r in results)
        bad = sum(not v.passed for r in results for v in r.verdicts)
        print(f"[{k + 1}] ssp/checks.toml: {len(cases)} cases, {n} checks ({bad} failed) in {wall:.2f} s wall "
              f"(--jobs {args.jobs}; target <= 20 s)")
        perturbed = [replace(c, overrides=c.overrides + ("controller.c_s=3.0",)) for c in cases
                     if c.name.startswith("golden")]
        failing = run_cases(perturbed, args.jobs)
        one = [r for r in failing if r.case.name == "golden[parameter_set=noise-free]"]
        tic = time.perf_counter()
        import matplotlib.figure  # noqa: F401  (bilateral check --report imports it while the cases run)
        print(f"[{k + 1}] importing matplotlib: {time.perf_counter() - tic:.2f} s (during the runs in bilateral check)")
        for what, res in (("one failing case", one), ("every golden case failing", failing)):
            n_fail = sum(not v.passed for r in res for v in r.verdicts)
            with tempfile.TemporaryDirectory() as tmp:
                tic = time.perf_counter()
                write_report(res, Path(tmp) / "report")
                rep = time.perf_counter() - tic
                pngs = len(list((Path(tmp) / "report").glob("*.png")))
            print(f"[{k + 1}] report of {what} ({n_fail} failures, {pngs} PNGs): {rep:.2f} s (target <= 2 s)")
    sys.stdout.flush()
    os._exit(0)  # pythonfmu's exit-time destructor (see bilateral.cli.entry)


if __name__ == "__main__":
    main()
