#!/usr/bin/env python3
"""The adaptive mode's benchmark: every figure quoted in docs/adaptive.md.

    python benchmarks/bench_adaptive.py targets    # the targets table, both plants (~3 min)
    python benchmarks/bench_adaptive.py compare    # robust / lqg / adaptive / lqg-oracle on every adaptive bench
    python benchmarks/bench_adaptive.py campaign   # the frequency campaign's draws in plain Python, adaptive + robust
    python benchmarks/bench_adaptive.py ratios     # robust / lqg per metric on bench-A/B (docs/robust-mode.md, "What to choose")
    python benchmarks/bench_adaptive.py timing     # run-time cost per controller step, adaptive vs robust
    python benchmarks/bench_adaptive.py fmu [SSP]  # robust-/adaptive-bilateral through the SSP vs plain Python
    python benchmarks/bench_adaptive.py classes [CLASS ...]  # issue 23's loads: per class the ratio to the
                                                   # multi-line lqg-oracle and to robust (peaks after events)
    python benchmarks/bench_adaptive.py reaction   # load-amplitude-step: how soon a detector must shut the gate,
                                                   # how soon any detector can know, what its false alarms cost

Deterministic (seeded noise, see bilateral.sim.bench).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))  # the measurements tests/test_adaptive.py asserts

import adaptive_bench as AB  # noqa: E402
from bilateral.sim import bench as B  # noqa: E402

GRID = (((0.8, 0.8), (0.8, 0.8)), ((0.8, 0.8), (1.2, 1.2)), ((1.2, 1.2), (0.8, 0.8)),
        ((1.2, 1.2), (1.2, 1.2)), ((0.8, 1.2), (1.2, 0.8)), ((1.2, 0.8), (0.8, 1.2)))
KEYS = ("track_s_rms", "track_i_rms", "sync_rms", "sync_max", "u_s_rms", "u_i_rms")


def _fmt(r, k):
    return "-" if r["diverged"] else f"{r[k]:.4f}"


def _ok(flag):
    return "yes" if flag else "**no**"


def cmd_targets(_args) -> None:
    rows = []
    for plant in AB.PLANTS:
        r = B.record("adaptive", replace(B.BENCHES["bench-B"], plant=plant))
        ok = not r["diverged"] and r["sync_rms"] <= 0.008 and r["track_s_rms"] <= 0.006 and r["track_i_rms"] <= 0.009
        rows.append((f"bench-B ({plant}): sync <= 0.008, track <= 0.006 / 0.009",
                     f"{_fmt(r, 'sync_rms')} / {_fmt(r, 'track_s_rms')} / {_fmt(r, 'track_i_rms')}", ok))
        for name in ("bench-B-swapped", "bench-B-15Hz"):
            r = B.record("adaptive", replace(B.BENCHES[name], plant=plant))
            rows.append((f"{name} ({plant}): sync <= 0.03", _fmt(r, "sync_rms"), not r["diverged"] and r["sync_rms"] <= 0.03))
        worst, div = 0.0, 0
        for fs, fi, seed in AB.campaign_draws():
            r = B.record("adaptive", AB.campaign_bench(fs, fi, seed, plant))
            div += r["diverged"]
            worst = max(worst, r["sync_rms"] or 0.0)
        rows.append((f"frequency campaign draws, plain Python ({plant}): worst sync <= 0.03, none diverged",
                     f"{worst:.4f}, {div} diverged", worst <= 0.03 and div == 0))
        r = B.record("adaptive", replace(B.BENCHES["bench-chirp"], plant=plant))
        rows.append((f"bench-chirp 2 -> 10 Hz ({plant}): sync over [1, 10] s <= 0.03", _fmt(r, "sync_rms"),
                     not r["diverged"] and r["sync_rms"] <= 0.03))
        ra = B.record("adaptive", replace(B.BENCHES["bench-random"], plant=plant))
        rr = B.record("robust", replace(B.BENCHES["bench-random"], plant=plant))
        rows.append((f"bench-random ({plant}): sync rms no worse than robust", f"{ra['sync_rms']:.4f} vs {rr['sync_rms']:.4f}",
                     ra["sync_rms"] <= rr["sync_rms"]))
        st = AB.step_response(plant)
        rows.append((f"bench-step ({plant}): frequency within 2 % <= 2 s after the change; sync over [7, 10] s",
                     f"{st['settle_s']:.2f} s / {st['settle_i']:.2f} s; {st['sync_rms_after_2s']:.4f}",
                     max(st["settle_s"], st["settle_i"]) <= 2.0 and st["sync_rms_after_2s"] <= 0.03))
    worst, div = 0.0, 0
    for ks, ts in GRID:
        r = B.record("adaptive", replace(B.BENCHES["bench-B"], plant="continuous", K_scale=ks, tau_scale=ts))
        div += r["diverged"]
        worst = max(worst, r["sync_rms"] or 0.0)
    rows.append(("+-20 % K and tau, 6 corners (continuous): no divergence (worst sync)", f"{div} diverged ({worst:.4f})", div == 0))
    for plant in AB.PLANTS:
        r = B.record("adaptive", replace(B.BENCHES["bench-B-60s"], plant=plant))
        rows.append((f"bench-B-60s ({plant}): no divergence (sync over [55, 60] s)",
                     "diverged" if r["diverged"] else f"no ({r['sync_rms']:.4f})", not r["diverged"]))
    print("| target | measured | met? |\n|---|---|---|")
    for label, val, ok in rows:
        print(f"| {label} | {val} | {_ok(ok)} |")


def cmd_compare(_args) -> None:
    names = ("bench-A", "bench-B", "bench-B-swapped", "bench-B-15Hz", "bench-chirp", "bench-random", "bench-step")
    print("| bench | plant | variant | " + " | ".join(KEYS) + " |\n|" + "---|" * (len(KEYS) + 3))
    for name in names:
        for plant in AB.PLANTS:
            for v in ("robust", "lqg", "adaptive", "lqg-oracle"):
                r = B.record(v, replace(B.BENCHES[name], plant=plant))
                div = f" (diverged at {r['t_diverged']:.3f} s)" if r["diverged"] else ""
                print(f"| {name} | {plant} | {v}{div} | " + " | ".join(_fmt(r, k) for k in KEYS) + " |")


def cmd_campaign(_args) -> None:
    print("| draw | f_s (Hz) | f_I (Hz) | robust sync | adaptive sync |\n|---|---|---|---|---|")
    for fs, fi, seed in AB.campaign_draws():
        b = AB.campaign_bench(fs, fi, seed)
        rr, ra = B.record("robust", b), B.record("adaptive", b)
        print(f"| {seed} | {fs:.2f} | {fi:.2f} | {_fmt(rr, 'sync_rms')} | {_fmt(ra, 'sync_rms')} |")


def cmd_ratios(_args) -> None:
    print("| bench | plant | " + " | ".join(f"robust / lqg {k}" for k in ("track_s_rms", "track_i_rms", "sync_rms")) + " |")
    print("|---|---|---|---|---|")
    for name in ("bench-A", "bench-B"):
        for plant in AB.PLANTS:
            b = replace(B.BENCHES[name], plant=plant)
            r, q = B.record("robust", b), B.record("lqg", b)
            print(f"| {name} | {plant} | " + " | ".join(f"{r[k] / q[k]:.2f}" for k in ("track_s_rms", "track_i_rms", "sync_rms")) + " |")


def cmd_timing(_args) -> None:
    b = replace(B.BENCHES["bench-B"], duration=2.0, t_ss=1.0)
    for v in ("robust", "adaptive"):
        c = B.make_controller(v)
        t0 = time.perf_counter()
        B.run(v, b, controller=c)
        dt = time.perf_counter() - t0
        print(f"{v}: {dt / 1000 * 1e6:.0f} us per closed-loop step (controller + plants, 1000 steps)")


def cmd_fmu(args) -> None:
    import numpy as np

    from bilateral.cosim import load_system, simulate_system
    from bilateral.project.records import trajectory
    from bilateral.sim.metrics import closed_loop_record

    b = B.BENCHES["bench-B"]
    keys = ("track_s_rms", "track_i_rms", "sync_rms", "track_s_max", "sync_max", "u_s_rms", "u_i_rms")
    print("| parameter set | metric | co-simulation | plain Python | difference |\n|---|---|---|---|---|")
    for pset, v in (("robust-bilateral", "robust"), ("adaptive-bilateral", "adaptive")):
        with load_system(args.ssp, parameter_set=pset) as system:
            res = simulate_system(system, coupling="gauss-seidel")
        fmu = trajectory(res, 2, int(round(b.duration / b.dt)))
        core = B.run(v, b)
        rf, rc = closed_loop_record(fmu, t_ss=b.t_ss), closed_loop_record(core, t_ss=b.t_ss)
        for k in keys:
            print(f"| {pset} | {k} | {rf[k]:.11g} | {rc[k]:.11g} | {rf[k] - rc[k]:.2g} |")
        print(f"| {pset} | max over the run of \\|theta\\|, \\|u\\| differences | | | "
              f"{np.max(np.abs(fmu.theta - core.theta)):.2g}, {np.max(np.abs(fmu.u - core.u)):.2g} |")


def cmd_classes(args) -> None:
    print("| class | bench | target | adaptive | robust | lqg-oracle | adaptive / oracle | adaptive / robust | met? |")
    print("|---|---|---|---|---|---|---|---|---|")
    for cls, name, target, a, r, o, met in AB.load_class_rows(args.classes or None):
        if target == "peak":
            print(f"| {cls} | {name} | peak <= robust's, under 0.02 within 1 s | peak {a['peak']:.4f}, back in "
                  f"{a['back_under']:.2f} s | peak {r['peak']:.4f}, back in {r['back_under']:.2f} s | - | - | "
                  f"{a['peak'] / r['peak']:.2f} | {_ok(met)} |")
        else:
            goal = "<= 1.5 x oracle" if target == "oracle" else "<= 1.05 x robust"
            print(f"| {cls} | {name} | {goal} | {a:.4f} | {r:.4f} | {o:.4f} | {a / o:.2f} | {a / r:.2f} | {_ok(met)} |")


def _forced_shut(ctrl, shut) -> None:
    """Make each axis' gate (A10) 0 at the samples ``shut[axis](j)`` says (j counted from the run's start): the
    robust mode's compensation there, then the gate's own law again (an oracle's or a false alarm's switch)."""
    for axis, when in shut.items():
        rej = ctrl.rejection[axis]
        update, gate, count = rej.update, rej._gate, [-1]

        def counted(y, update=update, count=count):
            count[0] += 1
            return update(y)

        def forced(r, g, gate=gate, count=count, when=when):
            return 0.0 if when(count[0]) else gate(r, g)

        rej.update, rej._gate = counted, forced


NO_EVENT_DETECTOR = {"event_threshold": 1e150}
"""The adaptive mode without (A18)-(A19): the threshold out of reach."""


def _sync_peak(bench, shut, t_event=B.EVENT_TIME, **overrides) -> float:
    import numpy as np

    ctrl = B.make_controller("adaptive", **overrides)
    _forced_shut(ctrl, shut)
    tr = B.run("adaptive", bench, controller=ctrl)
    sync = tr.theta[:, 0] - tr.theta[:, 1]
    return float(np.abs(sync[tr.t >= t_event]).max())


def event_signature(bench, samples: int) -> list:
    """Per axis, the event's own effect on the encoder at the samples ``j = 0 .. samples-1`` after it, in units of
    the encoder noise: the plant from rest driven by the disturbance's change alone (what a controller that
    knows the plant, the event's time and its shape sees above the noise; the loop's reaction is its own input,
    known to it)."""
    n0 = int(round(B.EVENT_TIME / bench.dt))
    out = []
    for ax, d in zip(B.make_setups(bench), bench.disturbances):
        plant, sig = ax.plant, []
        for j in range(samples):
            t = (n0 + j) * bench.dt
            sig.append(plant.theta / bench.noise)
            plant.step(0.0, d.value(t) - d.a_before * math.sin(2 * math.pi * d.frequency * t), bench.dt)
        out.append(sig)
    return out


def cmd_reaction(_args) -> None:
    """Issue 23's amplitude step: the gate must be shut by a given sample after the event (part 1), the event is
    only so far above the encoder noise by then (part 2), and a detector that fires that early on the noise
    alone shuts the gate that often on bench-B (part 3)."""
    import numpy as np
    from statistics import NormalDist

    b = B.BENCHES["load-amplitude-step"]
    n0 = int(round(B.EVENT_TIME / b.dt))
    robust = AB.event_response("robust", b)["peak"]
    print(f"1. load-amplitude-step, the adaptive mode without the event detector (A18)-(A19): the peak |sync error| "
          f"after the event when an oracle shuts each axis' gate from sample j after it on (robust's peak "
          f"{robust:.4f}; the gates' own law: {_sync_peak(b, {}, **NO_EVENT_DETECTOR):.4f}; with the event "
          f"detector: {_sync_peak(b, {}):.4f})\n")
    print("| scan mirror's gate shut from j | detector's from j | peak | / robust's |\n|---|---|---|---|")
    for js, jd in ((0, 0), (7, 4), (6, 5), (7, 5), (5, 6), (None, 4), (4, None)):
        shut = {ax: (lambda k, j=j: k >= n0 + j) for ax, j in ((0, js), (1, jd)) if j is not None}
        pk = _sync_peak(b, shut, **NO_EVENT_DETECTOR)
        print(f"| {'-' if js is None else js} | {'-' if jd is None else jd} | {pk:.4f} | {pk / robust:.4f} |")
    sig = event_signature(b, 9)
    print("\n2. the event on each encoder, in encoder-noise units, at sample j after it: single sample | matched "
          "filter over samples 0..j (the Neyman-Pearson best for a known shape and time)\n")
    print("| axis | " + " | ".join(f"j = {j}" for j in range(1, 9)) + " |\n|---|" + "---|" * 8)
    for name, s in zip(("scan mirror", "detector"), sig):
        cum = np.sqrt(np.cumsum(np.square(s)))
        print(f"| {name} | " + " | ".join(f"{abs(s[j]):.1f} \\| {cum[j]:.1f}" for j in range(1, 9)) + " |")
    ctrl, seen = B.make_controller("adaptive"), ([], [])
    for rej, out in zip(ctrl.rejection, seen):
        def update(y, det=rej.event, update=rej.update, out=out):
            d_c = update(y)
            out.append((det.e, det.s2))
            return d_c
        rej.update = update
    B.run("adaptive", b, controller=ctrl)
    before = slice(n0 - int(round(1.0 / b.dt)), n0)  # [4, 5) s
    print("\nthe event detector (A18)-(A19) on the same run over [4, 5) s, before the step, in encoder-noise units: "
          "the rms of its innovation e, and of e high-passed (sqrt(s2) at the step)")
    for name, rec in zip(("scan mirror", "detector"), seen):
        e = np.array([x[0] for x in rec[before]])
        print(f"- {name}: e {np.sqrt(np.mean(e ** 2)) / b.noise:.1f}, high-passed {math.sqrt(rec[n0][1]) / b.noise:.1f}")
    print("\n3. a detector testing each sample's innovation (the event's single-sample size above plus unit noise) "
          "against a threshold T: the chance it is in time for robust's peak (part 1: the detector axis by j = 4, "
          "or by j = 5 with the scan mirror by j = 6), and bench-B with its false alarms (each axis' gate shut at "
          "random samples at the two-sided rate 2 Q(T), seeded; without the event detector)\n")
    nd = NormalDist()
    bench_b = B.BENCHES["bench-B"]
    n = int(round(bench_b.duration / bench_b.dt))
    rng = np.random.default_rng(23)
    print("| T (noise sigmas) | false alarms per axis per 10 s | P(in time) | "
          "bench-B sync rms (0.0070 without) |\n|---|---|---|---|")

    def fired_by(s, last, T):
        return 1 - math.prod(nd.cdf(T - abs(x)) for x in s[:last + 1])

    for T in (3.0, 4.0, 5.0, 5.5):
        rate = 2 * (1 - nd.cdf(T))
        d4, d5, s6 = fired_by(sig[1], 4, T), fired_by(sig[1], 5, T), fired_by(sig[0], 6, T)
        alarms = {ax: set(np.nonzero(rng.random(n) < rate)[0].tolist()) for ax in (0, 1)}
        ctrl = B.make_controller("adaptive", **NO_EVENT_DETECTOR)
        _forced_shut(ctrl, {ax: (lambda k, a=a: k in a) for ax, a in alarms.items()})
        rms = B.record("adaptive", bench_b, controller=ctrl)["sync_rms"]
        print(f"| {T:g} | {rate * n:.3f} | {d4 + (d5 - d4) * s6:.3f} | {rms:.4f} |")


def main(argv=None) -> int:
    warnings.simplefilter("ignore")
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=("targets", "compare", "campaign", "ratios", "timing", "fmu", "classes", "reaction"))
    ap.add_argument("rest", nargs="*", help="fmu: the SSP archive (default dist/bilateral.ssp); classes: the classes")
    args = ap.parse_args(argv)
    args.ssp = args.rest[0] if args.what == "fmu" and args.rest else str(ROOT / "dist" / "bilateral.ssp")
    args.classes = args.rest if args.what == "classes" else []
    globals()["cmd_" + args.what](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
