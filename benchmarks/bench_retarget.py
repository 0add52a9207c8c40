"""Identification accuracy and the range `bilateral design` serves (docs/retarget.md).

1. Identification: K, tau and the delay of a motor from a 5 s PRBS experiment (its |u| sized to the motor by a
   1 s pilot, bilateral identify's default; --amplitude=A: a fixed |u| <= A) at the paper's noise
   (0.01 rad), 10 noise seeds each, on the paper's scan mirror, the docs' example motor and two corners; the
   target is K and tau within 2 %.
2. The range: the robust preset (docs/retarget.md) retargeted to every corner of K, tau in {0.3, 3} x the paper's,
delay in {10, 40} ms, noise in {0.01, 0.02} rad (and the centre), run on the predicting bench (bench-B's signals,
10 s, metrics over [5, 10] s) next to the shipped robust set; ``--preset=adaptive``: the adaptive preset the same
way, next to the shipped adaptive set (no identification table).
3. ``--decompose``: for each corner whose robust design misses the target (none: the worst corner), the sync error
of the retargeted design with only the encoder noise (the RDOBs' input), only the position noise (the Smith
predictor's), only the disturbance, and the encoder noise's floor noise x ||Q||_2 per axis (the angle's response to
it is -Q n).

    PYTHONPATH=src python benchmarks/bench_retarget.py [--short] [--identify-only] [--amplitude=A]
        [--preset=adaptive] [--decompose]

Prints one row per corner: the retargeted and the shipped set's sync rms (or where it diverges), the design
time; the target is sync rms <= 2 x 0.0159 (the shipped set on its own plant, bench-B)."""

from __future__ import annotations

import itertools
import sys
import time
import warnings

from bilateral.control.identification import MotorModel
from bilateral.retarget import design as dz
from bilateral.retarget.plantfile import AxisPlant, PlantFile

TARGET = 2 * 0.0159


def plant_file(ks: float, ts: float) -> PlantFile:
    axes = {name: AxisPlant(MotorModel(m.K * ks, m.tau * ts)) for name, m in zip(("scan_mirror", "detector"),
                                                                                  dz.PAPER_MOTORS)}
    return PlantFile(axes=axes, dt=0.002)


def corners():
    yield 1.0, 1.0, 0.02, 0.01
    yield from itertools.product((0.3, 3.0), (0.3, 3.0), (0.010, 0.040), (0.01, 0.02))


def identification(seeds: int = 10, amplitude: float | None = None) -> bool:
    """``amplitude`` None: the excitation sized to each motor by a pilot, as bilateral identify does without
    --amplitude (identification.sized_experiment, its defaults); else a fixed |u|."""
    import numpy as np

    from bilateral.control import identification as idf

    dt = 0.002
    print("| motor | K | tau (s) | delay (s) | |u| | max abs K error | max abs tau error | max abs delay error | "
          "mean stderr tau | fit (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    missed = []
    for label, K, tau, L in (("paper scan mirror", 700.0, 0.0039996, 0.020),
                             ("K 0.5x, tau 3x", 350.0, 0.012, 0.024),
                             ("K 3x, tau 3x", 2100.0, 0.012, 0.040), ("K 0.3x, tau 1x", 210.0, 0.004, 0.010)):
        true = idf.MotorModel(K, tau, L)
        eK, et, eL, se, amps, took = [], [], [], [], [], 0.0
        for seed in range(seeds):
            rng = np.random.default_rng(seed)  # the pilot's and the experiment's noise from one stream

            def run(u):
                return idf.simulate(true, u, dt) + 0.01 * rng.standard_normal(u.size)

            if amplitude is None:
                u, y, amp, _ = idf.sized_experiment(run, "prbs", 5.0, dt)
            else:
                amp = amplitude
                u = idf.excitation("prbs", 5.0, dt, amp)
                y = run(u)
            t0 = time.perf_counter()
            f = idf.fit(u, y, dt)
            took += time.perf_counter() - t0
            eK.append(abs(f.model.K / K - 1))
            et.append(abs(f.model.tau / tau - 1))
            eL.append(abs(f.model.delay - L))
            se.append(f.stderr["tau"] / tau)
            amps.append(amp)
        if not (max(eK) <= 0.02 and max(et) <= 0.02):
            missed.append(label)
        print(f"| {label} | {K:g} | {tau:g} | {L:g} | {min(amps):.3g}-{max(amps):.3g} | {100 * max(eK):.2f} % | "
              f"{100 * max(et):.2f} % | {1e3 * max(eL):.2f} ms | {100 * np.mean(se):.2f} % | {took / seeds:.2f} |",
              flush=True)
    print(f"\nK and tau within 2 %: {'met on every motor' if not missed else 'NOT met on ' + ', '.join(missed)}\n")
    return not missed


def _cell(r) -> str:
    return f"diverges at {r['t_diverged']:.3g} s" if r["diverged"] else f"{r['sync_rms']:.4f}"


def decompose(res, duration: float, t_ss: float) -> str:
    """One row: the retargeted robust design's sync rms on its bench with every source, with one source only
    (encoder noise, position noise, disturbance), and noise x ||Q||_2 per axis."""
    import math

    from bilateral.plants.noise import GaussianNoise
    from bilateral.plants.signals import Signal
    from bilateral.sim import bench as B
    from bilateral.sim.closed_loop import simulate
    from bilateral.sim.metrics import closed_loop_record

    b = dz.make_bench(res.motors, res.delay, res.noise, None, res.dt, duration, t_ss)
    cells = []
    for keep in ("all", "enc", "meas", "dist"):
        setups = B.make_setups(b)
        for s in setups:
            if keep not in ("all", "enc"):
                s.enc_noise = GaussianNoise(0.0)
            if keep not in ("all", "meas"):
                s.meas_noise = GaussianNoise(0.0)
            if keep not in ("all", "dist"):
                s.disturbance = Signal("constant")
        tr = simulate(dz._controller("robust", res.params), setups, b.reference, b.duration, b.dt, b.delay)
        cells.append(_cell(closed_loop_record(tr, t_ss=b.t_ss)))
    floor = [res.noise * d.q_h2 for d in res.rdobs]
    return " | ".join(cells) + " | " + " / ".join(f"{x:.4f}" for x in floor) + f" ({math.hypot(*floor):.4f})"


def main(short: bool = False) -> int:
    warnings.simplefilter("ignore")
    preset = next((a.split("=", 1)[1] for a in sys.argv if a.startswith("--preset=")), "robust")
    fixed = next((float(a.split("=", 1)[1]) for a in sys.argv if a.startswith("--amplitude=")), None)
    if preset == "robust":
        identification(3 if short else 10, fixed)
    if "--identify-only" in sys.argv:
        return 0
    duration, t_ss = (3.0, 1.5) if short else (10.0, 5.0)
    # synthesis time of each corner; a motor designed before in this process is memoised (0.0)
    print(f"{preset} preset:\n")
    print("| K x | tau x | delay (s) | noise | retargeted sync rms | shipped sync rms | synthesis (s) |")
    print("|---|---|---|---|---|---|---|")
    worst, missed, worst_res = 0.0, [], None
    for ks, ts, delay, noise in corners():
        t0 = time.perf_counter()
        try:
            res = dz.design(plant_file(ks, ts), preset, delay=delay, noise=noise, bench=False)
            took = time.perf_counter() - t0
            b = dz.make_bench(res.motors, res.delay, noise, None, res.dt, duration, t_ss)
            rec, _ = dz.run_bench(dz._controller(preset, res.params), b)
            shp, _ = dz.run_bench(dz._shipped_controller(preset, res.delay, res.dt), b)
            this = float("inf") if rec["diverged"] else rec["sync_rms"]
            if worst_res is None or this > worst:
                worst, worst_res = this, res
            if rec["diverged"] or rec["sync_rms"] > TARGET:
                missed.append(res)
            print(f"| {ks:g} | {ts:g} | {delay:g} | {noise:g} | {_cell(rec)} | {_cell(shp)} | {took:.1f} |", flush=True)
        except ValueError as exc:
            worst = float("inf")
            print(f"| {ks:g} | {ts:g} | {delay:g} | {noise:g} | refused: {exc} | | |", flush=True)
    verdict = "met" if worst <= TARGET else "NOT met"
    whose = "target" if preset == "robust" else "the robust preset's target"
    print(f"\nworst retargeted sync rms {worst:.4f} ({whose} <= {TARGET:.4f}): {verdict}")
    if "--decompose" in sys.argv and preset == "robust" and (missed or worst_res is not None):
        which = "the corners that miss it" if missed else "the worst corner"
        print(f"\n{which}, the retargeted design's sync rms with every source and with one only:\n")
        print("| K x | tau x | delay (s) | noise | all | encoder noise only | position noise only | disturbance only | "
              "noise x ||Q||_2 per axis (rss) |")
        print("|---|---|---|---|---|---|---|---|---|")
        for res in missed or [worst_res]:
            ks, ts = (res.motors[0][0] / dz.PAPER_MOTORS[0].K, res.motors[0][1] / dz.PAPER_MOTORS[0].tau)
            print(f"| {ks:.2g} | {ts:.2g} | {res.delay * res.dt:g} | {res.noise:g} | {decompose(res, duration, t_ss)} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main("--short" in sys.argv))
