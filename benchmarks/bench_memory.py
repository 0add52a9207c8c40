#!/usr/bin/env python3
"""Memory of long runs and of many FMU instances (issue 15): peak RSS and how flat it is.

    python benchmarks/bench_memory.py run [--ssp dist/bilateral.ssp] [--stop-time 3600]
                                          [--output /tmp/x.csv|.parquet] [--json]
    python benchmarks/bench_memory.py cycles [--dist dist] [--cycles 300] [--json]
    python benchmarks/bench_memory.py sweep [--campaign ssp/campaigns/plant-uncertainty.toml]
                                            [--dist dist] [--samples 1000] [--stop-time 0.2]
                                            [--archives native pythonfmu pythonfmu-no-restart dask-floor] [--json]

``run``: ``bilateral simulate SSP --parameter-set noise-free --stop-time T --output OUT`` in a
subprocess; its RSS is read from /proc every 0.2 s.  Printed: the peak RSS (VmHWM), the RSS at
10 %, 25 %, 50 %, 75 % and 100 % of the simulated time (from the rows in the output so far) and
the growth from 25 % to 100 %: a flat run has a growth near zero whatever T.  The baseline in
the same run: the same command with ``--stop-time 10`` (the cost of the process itself).

``cycles``: per pythonfmu FMU of ``--dist``, in a fresh process, ``--cycles`` times
instantiate, setupExperiment, initialize, one doStep, terminate, freeInstance on one loaded
library (what the master's pool does run after run); RSS growth after ``--warmup`` (50) cycles
that take the first-use costs (imports, caches, allocator arenas).

``sweep``: one local dask worker runs ``--samples`` samples of the campaign through
``run_campaign`` (what ``bilateral sweep`` does), three times in one command: on the native
archive (no restarts), on the pythonfmu archive with the runner's periodic worker restarts
(every 200 samples by default), and on the pythonfmu archive without restarts (the baseline:
pythonfmu's per-instance leak).  Printed per run: the worker's largest RSS in each tenth of the
samples (read by the worker after each sample), the growth from the first tenth to the end and
per sample, the growth over the second half (from the fifth tenth's largest RSS to the last's:
flat once the worker is warm), the number of worker processes (restarts + 1) and the wall time.
``dask-floor``: the same worker running tasks that compute nothing.  Every run uses the sweep's
embedded cluster (``bilateral.sweep.runner.dask_client``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def _status(pid: int, key: str) -> float:
    """MB of ``key`` (VmRSS, VmHWM) of process ``pid`` (0 if gone)."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


class _RowCounter:
    """Rows written so far to a CSV output (its temporary file while the run goes): newlines
    counted in the bytes added since the last call only."""

    def __init__(self, out: Path):
        self.out, self.file, self.offset, self.lines = out, None, 0, 0

    def __call__(self) -> int:
        if self.file is None or not self.file.exists():
            parts = sorted(self.out.parent.glob(f".{self.out.name}.*.part"))
            if not parts:
                return max(0, self.lines - 1)
            self.file, self.offset, self.lines = parts[0], 0, 0
        try:
            with open(self.file, "rb") as fh:
                fh.seek(self.offset)
                data = fh.read()
        except OSError:
            return max(0, self.lines - 1)
        self.offset += len(data)
        self.lines += data.count(b"\n")
        return max(0, self.lines - 1)


def measure_run(ssp: str, stop: float, out: Path, step: float = 0.002) -> dict:
    cmd = [sys.executable, "-m", "bilateral", "simulate", ssp, "--parameter-set", "noise-free",
           "--stop-time", str(stop), "--output", str(out), "--no-progress"]
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    tic = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    n = int(round(stop / step)) + 1
    marks = {0.1: None, 0.25: None, 0.5: None, 0.75: None}
    peak = last = 0.0
    count = _RowCounter(out) if out.suffix.lower() == ".csv" else None
    while p.poll() is None:
        last = _status(p.pid, "VmRSS") or last
        peak = max(peak, _status(p.pid, "VmHWM"))
        if count is not None and any(v is None for v in marks.values()):
            done = count() / n
            for f in marks:
                if marks[f] is None and done >= f:
                    marks[f] = round(last, 1)
                    print(f"  {stop:g} s run: {100 * f:.0f} % at {time.perf_counter() - tic:.0f} s, RSS "
                          f"{last:.1f} MB, peak {peak:.1f} MB", file=sys.stderr, flush=True)
        time.sleep(0.5)
    _, err = p.communicate()
    wall = time.perf_counter() - tic
    res = {"stop_time": stop, "rows": n, "peak_rss_mb": round(peak, 1), "rss_at_end_mb": round(last, 1),
           "rss_at_fraction_mb": {str(k): v for k, v in marks.items()}, "wall_s": round(wall, 1),
           "exit": p.returncode, "message": err.strip().splitlines()[-1] if err.strip() else "",
           "output_mb": round(out.stat().st_size / 1e6, 1) if out.exists() else None}
    if marks[0.25] is not None:
        res["growth_25_to_end_mb"] = round(last - marks[0.25], 1)
    return res


def cmd_run(args) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="bench-memory-"))
    suffix = Path(args.output).suffix if args.output else ".csv"
    out = Path(args.output) if args.output else tmp / f"run{suffix}"
    base = measure_run(args.ssp, 10.0, tmp / f"base{suffix}")
    res = measure_run(args.ssp, args.stop_time, out)
    if not args.output:
        for p in tmp.iterdir():
            p.unlink()
        tmp.rmdir()
    return {"baseline_10s": base, "run": res}


_CYCLES = r"""
import gc, os, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from bilateral.fmi.preload import before_fmu
before_fmu()
def rss():
    with open('/proc/self/status') as fh:
        for line in fh:
            if line.startswith('VmRSS'):
                return int(line.split()[1]) / 1024
d = extract(sys.argv[1]); md = read_model_description(d)
s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName='x')
def cycle():
    s.instantiate(loggingOn=False); s.setupExperiment(startTime=0.0)
    s.enterInitializationMode(); s.exitInitializationMode()
    try:
        s.doStep(0.0, 0.002)
    except Exception:
        pass
    s.terminate(); s.fmi2FreeInstance(s.component)
for _ in range(int(sys.argv[3])):
    cycle()
gc.collect(); r0 = rss(); p0 = len(sys.path)
for _ in range(int(sys.argv[2])):
    cycle()
gc.collect()
print(rss() - r0, len(sys.path) - p0)
sys.stdout.flush()
os._exit(0)
"""


def cmd_cycles(args) -> dict:
    out = {}
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    for fmu in sorted(Path(args.dist).glob("*.fmu")):
        r = subprocess.run([sys.executable, "-c", _CYCLES, str(fmu), str(args.cycles), str(args.warmup)], env=env,
                           capture_output=True, text=True)
        grow, paths = r.stdout.split()[-2:] if r.returncode == 0 else ("nan", "nan")
        out[fmu.stem] = {"rss_growth_mb": round(float(grow), 2), "sys_path_growth": int(float(paths))
                         if paths != "nan" else None, "cycles": args.cycles, "warmup": args.warmup}
    return out


def _worker_rss() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024
    return 0.0


SWEEP_RUNS = {  # label: (archive in dist/, restart_every: None = the runner's default)
    "native": ("bilateral-native.ssp", None),
    "pythonfmu": ("bilateral.ssp", None),
    "pythonfmu-no-restart": ("bilateral.ssp", 0),
    "dask-floor": (None, None),  # no FMU: what the dask worker itself grows by per task
}


def _floor_task(index: int, values: dict) -> dict:
    """A sample's record without a sample: the same keys and about the same size."""
    return {"index": index, "values": dict(values), "status": "ok", "message": "", "pid": os.getpid(),
            "metrics": {f"metric_{k}": float(k) for k in range(20)}, "rss_mb": round(_worker_rss(), 2)}


def dask_floor(samples: int) -> dict:
    """The floor of the sweep figure: one local dask worker (1 thread) runs ``samples`` tasks that
    return a sample-shaped record and compute nothing, submitted and released as the runner does."""
    from distributed import as_completed

    from bilateral.sweep.runner import dask_client

    tic = time.perf_counter()
    with dask_client(1) as (client, _):  # the sweep's embedded cluster
        futures = [client.submit(_floor_task, i, {"controller.beta": 0.1 * i}, key=f"floor-{i}", pure=False)
                   for i in range(samples)]
        recs = []
        for fut in as_completed(futures):
            recs.append(fut.result())
            fut.release()
    return _summary(recs, "(no archive)", time.perf_counter() - tic)


def _summary(recs: list, ssp: str, wall: float) -> dict:
    recs = sorted(recs, key=lambda r: r["index"])
    tenth = max(1, len(recs) // 10)
    marks = [round(max(r["rss_mb"] for r in recs[i:i + tenth]), 1) for i in range(0, len(recs), tenth)]
    statuses: dict = {}
    for r in recs:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    return {"ssp": ssp, "samples": len(recs), "statuses": statuses, "wall_s": round(wall, 1),
            "worker_processes": len({r["pid"] for r in recs}),
            "worker_rss_max_mb_per_tenth": marks,
            "growth_first_tenth_to_end_mb": round(marks[-1] - marks[0], 1),
            "growth_over_the_second_half_mb": round(marks[-1] - marks[len(marks) // 2 - 1], 1),
            "per_sample_kb": round((marks[-1] - marks[0]) * 1024 / max(1, len(recs) - tenth), 2)}


def sweep_memory(campaign_file: str, ssp: str, samples: int, stop_time: float, restart_every) -> dict:
    """One local dask worker runs ``samples`` samples through :func:`bilateral.sweep.run_campaign`
    (the CLI's path, restarts included); every record carries the worker's RSS after it."""
    from bilateral.sweep import load_campaign, run_campaign

    campaign = load_campaign(campaign_file)
    campaign.stop_time = stop_time
    campaign.steady_state = None
    campaign.samples = samples
    tic = time.perf_counter()
    rep = run_campaign(campaign, None, workers=1, ssp=ssp, indices=range(samples), restart_every=restart_every)
    return _summary(rep.records, Path(ssp).name, time.perf_counter() - tic)


def cmd_sweep(args) -> dict:
    dist = Path(args.dist)
    out = {"samples": args.samples, "stop_time": args.stop_time, "runs": {}}
    for label in args.archives:
        archive, every = SWEEP_RUNS[label]
        if archive is None:
            out["runs"][label] = dask_floor(args.samples)
            continue
        if label == "pythonfmu":
            every = args.restart_every
            archive = args.ssp or archive
        elif label == "pythonfmu-no-restart":
            archive = args.ssp or archive
        run = sweep_memory(args.campaign, str(dist / archive), args.samples, args.stop_time, every)
        run["restart_every"] = "default" if every is None else every
        out["runs"][label] = run
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    r = sub.add_parser("run")
    r.add_argument("--ssp", default=str(ROOT / "dist" / "bilateral.ssp"))
    r.add_argument("--stop-time", type=float, default=3600.0)
    r.add_argument("--output")
    c = sub.add_parser("cycles")
    c.add_argument("--dist", default=str(ROOT / "dist"))
    c.add_argument("--cycles", type=int, default=300)
    c.add_argument("--warmup", type=int, default=50,
                   help="cycles before the first reading (first-use costs: imports, caches, allocator arenas)")
    s = sub.add_parser("sweep")
    s.add_argument("--campaign", default=str(ROOT / "ssp" / "campaigns" / "plant-uncertainty.toml"))
    s.add_argument("--dist", default=str(ROOT / "dist"))
    s.add_argument("--ssp", help="the pythonfmu archive (default: DIST/bilateral.ssp)")
    s.add_argument("--samples", type=int, default=1000)
    s.add_argument("--stop-time", type=float, default=0.2)
    s.add_argument("--archives", nargs="+", choices=list(SWEEP_RUNS), default=list(SWEEP_RUNS),
                   help="which runs, in this order (default: all four)")
    s.add_argument("--restart-every", type=int, default=None,
                   help="samples between worker restarts for the pythonfmu run (default: the runner's)")
    for p in (r, c, s):
        p.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    res = {"run": cmd_run, "cycles": cmd_cycles, "sweep": cmd_sweep}[args.what](args)
    print(json.dumps(res, indent=1) if args.json else json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.stdout.flush()
    code = main()
    sys.stdout.flush()
    os._exit(code)  # pythonfmu's library destructor can abort at exit (see tests/conftest.py)
