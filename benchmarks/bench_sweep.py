#!/usr/bin/env python3
"""Campaign throughput: samples per second with 1 and 2 local dask workers, pythonfmu against
native archive, in one run.

    python benchmarks/bench_sweep.py [--campaign ssp/campaigns/plant-uncertainty.toml]
                                     [--ssp dist/bilateral.ssp dist/bilateral-native.ssp]
                                     [--samples 24] [--repeat 3] [--stop-time T] [--workers 1 2] [--json]

Each SSP (default: the pythonfmu archive and the native one) is measured on the same clusters,
the SSPs interleaved batch by batch; the last lines give samples/s per worker of the second
against the first (issue 12: native >= 2x).

For each worker count: start the embedded cluster of ``bilateral sweep``
(``bilateral.sweep.runner.dask_client``: processes, one thread each, on
127.0.0.1) and warm it up (every worker loads the SSP once: a short campaign
of 2 samples per worker on the same system).  Then time batches of
``--samples`` samples of the campaign through
:func:`bilateral.sweep.run_campaign` on each cluster (``scheduler=`` its
address), ``--repeat`` times, interleaved (1 worker, 2 workers, 1, 2, ...),
and keep the best batch of each (the median is printed too): the figure is
the steady throughput of the co-simulations, not the cluster's start-up
(reported separately), and a burst of outside load hits both alike.  A
serial in-process run of the same samples gives the per-core reference, and
before it the same serial run with ``cosim.instances.KEEP_LOADED_LIBRARIES``
off (every FMU library loaded and unloaded per sample; before issue 15 the
master did so for every FMU but the pythonfmu ones) is the baseline of the
kept libraries.

Printed per configuration: cluster start-up and warm-up time, wall time,
samples/s, the speed-up against 1 worker, the mean wall and CPU time of one
sample inside the worker (its thread's CPU), the number of SSP loads during
the timed part (0: the per-worker cache held), the samples per worker, the
CPU the client and the scheduler took (this process), and the CPU that other
processes took meanwhile (/proc/stat busy time minus ours): on a 2-core
machine a sample's wall time above its CPU time means someone else had the
core.  "CPU-bound speed-up" = workers x (CPU per sample with 1 worker) / (CPU
per sample now): the speed-up the workers' own cost allows when each has a
free core (a model, not a measurement; the measured one is "speed-up").
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def busy_cores_since(stamp):
    """(seconds, busy CPU seconds) since ``stamp`` from /proc/stat (None off Linux)."""
    now = _proc_stat()
    if stamp is None or now is None:
        return None
    (t0, b0), (t1, b1) = stamp, now
    return t1 - t0, b1 - b0


def _proc_stat():
    try:
        with open("/proc/stat") as fh:
            f = [int(x) for x in fh.readline().split()[1:]]
    except OSError:
        return None
    hz = os.sysconf("SC_CLK_TCK")
    idle = f[3] + (f[4] if len(f) > 4 else 0)
    return time.perf_counter(), (sum(f[:8]) - idle) / hz


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", default=str(ROOT / "ssp" / "campaigns" / "plant-uncertainty.toml"))
    ap.add_argument("--ssp", nargs="+", default=None,
                    help="SSPs to compare, in this order (default: dist/bilateral.ssp and "
                    "dist/bilateral-native.ssp)")
    ap.add_argument("--samples", type=int, default=24, help="timed samples per batch")
    ap.add_argument("--repeat", type=int, default=3, help="timed batches per worker count (interleaved)")
    ap.add_argument("--stop-time", type=float, default=None, help="override the campaign's stop time")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--no-serial", action="store_true", help="skip the serial in-process reference")
    ap.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    args = ap.parse_args(argv)

    from contextlib import ExitStack

    from bilateral.sweep.runner import dask_client

    ssps = args.ssp or [str(ROOT / "dist" / "bilateral.ssp"), str(ROOT / "dist" / "bilateral-native.ssp")]
    clusters, t_start = {}, {}
    with ExitStack() as stack:
        for w in args.workers:  # the same clusters for every SSP; idle workers cost nothing
            t0 = time.perf_counter()
            client, _ = stack.enter_context(dask_client(w))  # the embedded cluster of `bilateral sweep`
            clusters[w] = client.scheduler.address
            t_start[w] = time.perf_counter() - t0
        results = {}
        for _ in range(args.repeat):  # SSPs interleaved too: outside load hits both alike
            for ssp in ssps:
                one = measure(args, ssp, clusters, t_start, repeat=1)
                if ssp not in results:
                    results[ssp] = one
                else:
                    for w in args.workers:
                        results[ssp]["info"][w]["batches"] += one["info"][w]["batches"]
                    for key in ("serial", "serial_reloading"):
                        if key in one and one[key]["wall_s"] < results[ssp][key]["wall_s"]:
                            results[ssp][key] = one[key]
    outs = {ssp: summarize(args, r) for ssp, r in results.items()}
    if args.json:
        print(json.dumps(outs, indent=1))
        return 0
    for ssp, out in outs.items():
        print(f"{Path(ssp).name}:")
        report(args, out)
    if len(ssps) == 2:
        a, b = (outs[s] for s in ssps)
        print(f"samples/s per dask worker, {Path(ssps[1]).name} against {Path(ssps[0]).name} (same run, "
              "best batch):")
        for ra, rb in zip(a["runs"], b["runs"]):
            w = ra["workers"]
            print(f"  {w} worker{'s' if w > 1 else ''}: {rb['samples_per_s'] / w:.2f} against "
                  f"{ra['samples_per_s'] / w:.2f} per worker = {rb['samples_per_s'] / ra['samples_per_s']:.2f}x "
                  f"(median {rb['median_samples_per_s'] / ra['median_samples_per_s']:.2f}x; CPU per sample "
                  f"{ra['sample_cpu_s'] / rb['sample_cpu_s']:.2f}x)")
        if "serial" in a and "serial" in b:
            print(f"  serial: {b['serial']['samples_per_s']:.2f} against {a['serial']['samples_per_s']:.2f} = "
                  f"{b['serial']['samples_per_s'] / a['serial']['samples_per_s']:.2f}x")
    return 0


def measure(args, ssp, clusters, t_start, repeat) -> dict:
    from bilateral.sweep import load_campaign, run_campaign

    def campaign():
        c = load_campaign(args.campaign)
        if args.stop_time is not None:
            c.stop_time = args.stop_time
            c.steady_state = None
        return c

    c0 = campaign()
    n_total = c0.n_samples
    if n_total < args.samples + 2 * max(args.workers):
        c0.samples = args.samples + 2 * max(args.workers)
    total = c0.n_samples
    warm_n = lambda w: list(range(total - 2 * w, total))  # noqa: E731  (samples not timed)
    timed = list(range(args.samples))

    def fresh():
        c = campaign()
        c.samples = c0.samples
        return c

    out = {"campaign": c0.name, "ssp": ssp, "stop_time": args.stop_time or c0.stop_time, "samples": args.samples,
           "cpus": os.cpu_count(), "load_before": os.getloadavg(), "runs": [], "timed": timed}
    if not args.no_serial:
        from bilateral.cosim import instances

        run_campaign(fresh(), None, workers=0, ssp=ssp, indices=[total - 1])  # warm the process
        for key, keep in (("serial_reloading", False), ("serial", True)):  # the baseline first
            instances.KEEP_LOADED_LIBRARIES = keep
            try:
                tic = time.perf_counter()
                rep = run_campaign(fresh(), None, workers=0, ssp=ssp, indices=timed)
                wall = time.perf_counter() - tic
            finally:
                instances.KEEP_LOADED_LIBRARIES = True
            out[key] = {"wall_s": wall, "samples_per_s": len(timed) / wall,
                        "sample_s": statistics.mean(r["wall_s"] for r in rep.records)}
    info = {}
    for w in args.workers:
        t1 = time.perf_counter()
        warm = run_campaign(fresh(), None, scheduler=clusters[w], ssp=ssp, indices=warm_n(w))
        info[w] = {"cluster_start_s": t_start[w], "warmup_s": time.perf_counter() - t1,
                   "loads_before": {r["pid"]: r["loads"] for r in warm.records}, "batches": []}
    for _ in range(repeat):  # interleaved: 1, 2, 1, 2, ... so that outside load hits both alike
        for w in args.workers:
            stamp, main_cpu = _proc_stat(), time.process_time()
            tic = time.perf_counter()
            rep = run_campaign(fresh(), None, scheduler=clusters[w], ssp=ssp, indices=timed)
            wall = time.perf_counter() - tic
            info[w]["batches"].append((wall, rep.records, busy_cores_since(stamp), time.process_time() - main_cpu,
                                       info[w]["loads_before"]))
    out["info"] = info
    return out


def summarize(args, out) -> dict:
    info, timed = out.pop("info"), out.pop("timed")
    base = base_cpu = None
    for w in args.workers:
        d = info[w]
        walls = sorted(b[0] for b in d["batches"])
        wall, records, busy, main_cpu, _ = min(d["batches"], key=lambda b: b[0])  # the best batch
        # loads after each batch's warm-up: a worker's count went up, or a worker not seen in it
        reloads = sum(sum(max(0, r["loads"] - b[4].get(r["pid"], 0)) for r in b[1] if r["pid"] in b[4])
                      + len({r["pid"] for r in b[1]} - set(b[4])) for b in d["batches"])
        per_worker = {}
        for r in records:
            per_worker[r["pid"]] = per_worker.get(r["pid"], 0) + 1
        row = {"workers": w, "cluster_start_s": d["cluster_start_s"], "warmup_s": d["warmup_s"],
               "wall_s": wall, "walls_s": walls, "samples_per_s": len(timed) / wall,
               "median_samples_per_s": len(timed) / statistics.median(walls),
               "sample_s": statistics.mean(r["wall_s"] for r in records),
               "sample_cpu_s": statistics.mean(r["cpu_s"] for r in records),
               "client_scheduler_cores": main_cpu / wall,
               "loads_during_timed": reloads, "samples_per_worker": sorted(per_worker.values()),
               "statuses": sorted({r["status"] for r in records})}
        if busy is not None:
            span, cpu = busy
            ours = sum(r["cpu_s"] for r in records) + main_cpu
            row["other_processes_cores"] = max(0.0, (cpu - ours) / span)
        if base is None:
            base, base_med, base_cpu = row["samples_per_s"], row["median_samples_per_s"], row["sample_cpu_s"]
        row["speedup"] = row["samples_per_s"] / base
        row["median_speedup"] = row["median_samples_per_s"] / base_med
        # what the workers' CPU cost per sample allows if each had a core of its own
        row["cpu_bound_speedup"] = w * base_cpu / row["sample_cpu_s"]
        out["runs"].append(row)
    out["load_after"] = os.getloadavg()
    return out


def report(args, out) -> None:
    print(f"campaign {out['campaign']!r}: batches of {args.samples} samples of {out['stop_time']:g} s, "
          f"best of {args.repeat} (interleaved), {out['cpus']} CPUs, load average before "
          f"{out['load_before'][0]:.2f}, after {out['load_after'][0]:.2f}")
    if "serial" in out:
        s = out["serial"]
        print(f"  serial (in process): {s['samples_per_s']:.2f} samples/s, {s['sample_s'] * 1000:.0f} ms a sample")
        b = out["serial_reloading"]
        print(f"  baseline, serial with every FMU library loaded and unloaded per sample: "
              f"{b['samples_per_s']:.2f} samples/s, {b['sample_s'] * 1000:.0f} ms a sample "
              f"(kept libraries: {s['samples_per_s'] / b['samples_per_s']:.2f}x)")
    print("  workers  start (s)  warm-up (s)  best batch (s)  samples/s  speed-up  (median)  "
          "sample wall/CPU (ms)  loads  split  client+sched.  other procs  CPU-bound speed-up")
    for r in out["runs"]:
        other = f"{r['other_processes_cores']:.2f} cores" if "other_processes_cores" in r else "?"
        print(f"  {r['workers']:7d}  {r['cluster_start_s']:9.2f}  {r['warmup_s']:11.2f}  {r['wall_s']:14.2f}  "
              f"{r['samples_per_s']:9.2f}  {r['speedup']:7.2f}x  ({r['median_speedup']:.2f}x)  "
              f"{r['sample_s'] * 1000:11.0f} / {r['sample_cpu_s'] * 1000:<6.0f}  {r['loads_during_timed']:5d}  "
              f"{'/'.join(map(str, r['samples_per_worker'])):5s}  {r['client_scheduler_cores']:7.2f} cores  "
              f"{other:>11s}  {r['cpu_bound_speedup']:17.2f}x")


if __name__ == "__main__":
    raise SystemExit(main())
