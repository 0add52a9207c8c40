#!/usr/bin/env python3
"""The robust-mode benchmark: every figure quoted in docs/robust-mode.md.

    python benchmarks/bench_controllers.py table      # 5 variants x bench-A/B/C x printed/continuous
    python benchmarks/bench_controllers.py long       # bench-B over 60 s (metrics over [55, 60] s)
    python benchmarks/bench_controllers.py ablation   # each change of the robust mode undone, one at a time
    python benchmarks/bench_controllers.py beta       # sync error vs beta (robust) and kc (pid-smith)
    python benchmarks/bench_controllers.py grid       # +-20 % K and tau of both motors (plant side)
    python benchmarks/bench_controllers.py rdob       # |1 - Q| in the band, ||Q||_2, ||KS||_2 of the observers
    python benchmarks/bench_controllers.py printed-pole  # Smith prediction on the printed eq. 57 vs integrator-exact
    python benchmarks/bench_controllers.py timing     # run-time cost per controller step
    python benchmarks/bench_controllers.py design-timing  # RDOB synthesis time: higher-order W_S vs eq. 58's

All runs are deterministic (seeded noise, see bilateral.sim.bench).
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

from bilateral.sim import bench as B  # noqa: E402

KEYS = ("track_s_rms", "track_i_rms", "sync_rms", "sync_max_all", "u_s_rms", "u_i_rms")


def _row(label: str, r: dict) -> str:
    if r["diverged"]:
        return f"| {label} | " + " | ".join("-" for _ in KEYS) + f" | at {r['t_diverged']:.3f} s |"
    return f"| {label} | " + " | ".join(f"{r[k]:.4f}" for k in KEYS) + " | no |"


def _head(first: str) -> str:
    return f"| {first} | " + " | ".join(KEYS) + " | diverged |\n|" + "---|" * (len(KEYS) + 2)


def cmd_table(_args) -> None:
    print(B.comparison_table())


def cmd_long(_args) -> None:
    print(_head("plant / variant"))
    for plant in ("printed", "continuous"):
        b = replace(B.BENCHES["bench-B-60s"], plant=plant)
        for v in B.VARIANTS:
            print(_row(f"{plant} / {v}", B.record(v, b)))


def cmd_ablation(_args) -> None:
    from bilateral.control import observers, presets, robust
    from bilateral.control.nsmp import CompoundController
    from bilateral.sim.bench import _paper_rdob_designs

    band = robust.design_robust()
    paper_rdob = _paper_rdob_designs()
    b = B.BENCHES["bench-B"]

    def paper_nsmp_with(obs_filters, switching="saturation"):
        cfg = presets.paper_bilateral(switching=switching)
        return CompoundController(cfg, [observers.RDOB(*f) for f in obs_filters])

    band_filters = [(band.ks_num[i], band.ks_den[i], band.q_num[i], band.q_den[i]) for i in range(2)]
    paper_filters = [(d.ks_num, d.ks_den, d.q_num, d.q_den) for d in paper_rdob]
    robust_paper_obs = robust.RobustController(replace(
        band, q_num=tuple(f[2] for f in paper_filters), q_den=tuple(f[3] for f in paper_filters),
        ks_num=tuple(f[0] for f in paper_filters), ks_den=tuple(f[1] for f in paper_filters)))
    rows = [
        ("paper-sat (GPC, NMRL+sat, paper RDOB)", B.record("paper-sat", b)),
        ("paper-sat with the band RDOB", B.record("paper-sat", b, controller=paper_nsmp_with(band_filters))),
        ("robust with the paper's RDOB (eq. 58 weights)", B.record("robust", b, controller=robust_paper_obs)),
        ("robust without observer", B.record("robust", b, observer=0)),
        ("robust, horizon 1 (B zero inverted), beta 0", B.record("robust", b, horizon=1, beta=0.0)),
        ("robust, beta 0", B.record("robust", b, beta=0.0)),
        ("robust, k1 = 40", B.record("robust", b, k1=40.0)),
        ("robust (defaults)", B.record("robust", b)),
    ]
    print("bench-B, printed plant\n")
    print(_head("variant"))
    for label, r in rows:
        print(_row(label, r))
    # the B-zero inversion shows in the control signal of the noise-only bench
    a = B.BENCHES["bench-A"]
    print("\nbench-A (noise only), nominal-input rms u_f over [5, 10] s:")
    import numpy as np

    for h, beta in ((1, 0.0), (2, 0.0)):
        tr = B.run("robust", a, horizon=h, beta=beta, k1=40.0)
        ss = tr.t >= 5.0
        uf = np.sqrt(np.mean(tr.uf[ss] ** 2, axis=0))
        print(f"  horizon {h}, beta {beta}, k1 40: u_f rms = {uf[0]:.5f} (scan), {uf[1]:.5f} (detector)"
              + (f"; diverged at {tr.t_diverged:.3f} s" if tr.diverged else ""))
    for h in (1, 2):
        poles = robust.correction_loop_poles(robust.RobustParameters(horizon=h, beta=0.0))
        print(f"  correction-loop poles, horizon {h}: {np.round(np.sort_complex(poles), 4)}")
    print(f"  correction-loop radius, horizon 1, beta 1: "
          f"{robust.correction_loop_radius(robust.RobustParameters(horizon=1, beta=1.0)):.4f}")


def cmd_beta(_args) -> None:
    print("sync_rms vs beta (robust) and kc (pid-smith); bench-B printed (observer on), and the coupling's\n"
          "own job: observer off, K x1.2 (scan) / x0.8 (detector), continuous plant, no disturbances\n")
    mis = replace(B.BENCHES["bench-B"], plant="continuous", K_scale=(1.2, 0.8), disturbances=B.NO_DISTURBANCE)
    print("| beta or kc | robust bench-B | pid-smith bench-B | robust, observer off, K mismatch |")
    print("|---|---|---|---|")
    for beta in (0.0, 0.5, 1.0, 2.0, 4.0):
        r = B.record("robust", B.BENCHES["bench-B"], beta=beta)
        p = B.record("pid-smith", B.BENCHES["bench-B"], kc=beta)
        m = B.record("robust", mis, beta=beta, observer=0)
        print(f"| {beta:g} | {r['sync_rms']:.4f} | {p['sync_rms']:.4f} | {m['sync_rms']:.4f} |")


GRID = (((0.8, 0.8), (0.8, 0.8)), ((0.8, 0.8), (1.2, 1.2)), ((1.2, 1.2), (0.8, 0.8)),
        ((1.2, 1.2), (1.2, 1.2)), ((0.8, 1.2), (1.2, 0.8)), ((1.2, 0.8), (0.8, 1.2)))


def cmd_grid(_args) -> None:
    print("bench-B, continuous plant with K, tau scaled (scan, detector); controllers keep their nominal model\n")
    print(_head("K scale / tau scale / variant"))
    for ks, ts in GRID:
        b = replace(B.BENCHES["bench-B"], plant="continuous", K_scale=ks, tau_scale=ts)
        for v in ("robust", "pid-smith", "lqg"):
            print(_row(f"{ks} / {ts} / {v}", B.record(v, b)))


def cmd_rdob(_args) -> None:
    import numpy as np

    from bilateral.control import robust
    from bilateral.sim.bench import _paper_rdob_designs

    def h2(num, den):
        from scipy.signal import lfilter

        x = np.zeros(20000)
        x[0] = 1.0
        return float(np.sqrt(np.sum(lfilter(num, den, x) ** 2)))

    print("| observer | axis | gamma | \\|1-Q\\| 2.5 Hz | \\|1-Q\\| 7.5 Hz | \\|\\|Q\\|\\|_2 | \\|\\|KS\\|\\|_2 | order |")
    print("|---|---|---|---|---|---|---|---|")
    for name, d in zip(("scan mirror", "detector"), _paper_rdob_designs()):
        print(f"| paper (eq. 58-59, gamma 0.98) | {name} | {d.gamma:.3f} | {abs(d.s_at(2.5)):.3g} | "
              f"{abs(d.s_at(7.5)):.3g} | {h2(d.q_num, d.q_den):.3f} | {h2(d.ks_num, d.ks_den):.3f} | "
              f"{len(d.q_den) - 1} |")
    for name, d in zip(("scan mirror", "detector"), robust.design_robust().rdob):
        print(f"| robust (band W_S) | {name} | {d.gamma:.3f} | {d.s_2_5:.3g} | {d.s_7_5:.3g} | {d.q_h2:.3f} | "
              f"{d.ks_h2:.3f} | {len(d.q_den) - 1} |")


def cmd_printed_pole(_args) -> None:
    """Open-loop Smith prediction error on the continuous plant: printed-eq.-57 model vs integrator-exact."""
    from bilateral.control.plant import SCAN_MIRROR, identify
    from bilateral.control.smith import SmithPredictor
    from bilateral.plants.motor import MotorPlant

    servo = identify(SCAN_MIRROR)
    plant = MotorPlant(K=servo.K, tau=servo.tau, model="continuous")
    exact = SmithPredictor(servo.K, servo.tau, 10)
    a, b = SCAN_MIRROR.a, SCAN_MIRROR.b
    yp = [0.0, 0.0]  # printed model output y(k), y(k-1)
    up = 0.0
    hist = [0.0] * 11
    delayed = [0.0] * 10
    worst = {}
    for k in range(int(60.0 / 0.002)):
        t = k * 0.002
        y_m = delayed.pop(0)
        delayed.append(plant.theta)
        e_exact = exact.predict(y_m) - plant.theta
        e_printed = (yp[0] + y_m - hist[-1]) - plant.theta
        for t_mark in (10, 20, 30, 40, 50, 60):
            if t < t_mark:
                worst[t_mark] = max(worst.get(t_mark, (0, 0))[0], abs(e_exact)), \
                    max(worst.get(t_mark, (0, 0))[1], abs(e_printed))
                break
        u = 0.0045 * math.cos(2 * math.pi * t) + 1e-4 * math.sin(2 * math.pi * 2.5 * t)
        exact.advance(u)
        y_next = -a[1] * yp[0] - a[2] * yp[1] + b[0] * u + b[1] * up
        yp = [y_next, yp[0]]
        up = u
        hist = [yp[0]] + hist[:-1]
        plant.step(u, 0.0, 0.002)
    print("max |y^ - theta| of the Smith predictor, continuous scan-mirror plant, u = 1 Hz sine (open loop)")
    print("| window | integrator-exact model | printed eq. 57 model |\n|---|---|---|")
    lo = 0
    for t_mark, (e1, e2) in sorted(worst.items()):
        print(f"| {lo}-{t_mark} s | {e1:.2e} | {e2:.2e} |")
        lo = t_mark


class _Timed:
    """Delegates to a controller and records the wall time of each ``step``."""

    def __init__(self, ctrl):
        self._c = ctrl
        self.ns = []

    def step(self, *a):
        t0 = time.perf_counter_ns()
        st = self._c.step(*a)
        self.ns.append(time.perf_counter_ns() - t0)
        return st

    def __getattr__(self, name):
        return getattr(self._c, name)


def cmd_timing(args) -> None:
    print("run-time cost of one controller step (both axes) inside the bench-B closed loop (continuous plant),\n"
          "median over the steps of a 10 s run; a diverged run is reported as such")
    b = replace(B.BENCHES["bench-B"], plant="continuous")
    for v in B.VARIANTS:
        ctrl = _Timed(B.make_controller(v))
        tr = B.run(v, b, controller=ctrl)
        ns = sorted(ctrl.ns)
        note = f" (diverged at {tr.t_diverged:.3f} s, {len(ns)} steps)" if tr.diverged else ""
        print(f"  {v:10s} {ns[len(ns) // 2] / 1000:7.1f} us{note}")


def cmd_design_timing(_args) -> None:
    """The H-inf RDOB synthesis with a second-order W_S and W_KS = 0.5 against the paper's eq. 58 weight
    (the baseline), both measured here, best of 5 after a warm-up."""
    import numpy as np

    from bilateral.control import hinf as H

    a, b = H.A_IMG, H.B_IMG
    ws2 = (np.convolve(H.WS_PAPER[0], [1.0, -0.5]), np.convolve(H.WS_PAPER[1], [1.0, -0.8]))
    cases = {"eq. 58 W_S (baseline)": {}, "second-order W_S, W_KS 0.5": dict(ws=ws2, wks=([0.5, 0.0], [1.0, 0.0]))}
    H.design_rdob(a, b)  # warm-up (imports)
    best = {}
    for label, kw in cases.items():
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            H.design_rdob(a, b, gamma=None, **kw)
            times.append(time.perf_counter() - t0)
        best[label] = min(times)
    base = best["eq. 58 W_S (baseline)"]
    for label, t in best.items():
        print(f"  {label:28s} {t * 1000:8.1f} ms  ({t / base:.2f} x baseline)")


def main(argv=None) -> int:
    warnings.simplefilter("ignore")
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=("table", "long", "ablation", "beta", "grid", "rdob", "printed-pole", "timing",
                                    "design-timing"))
    args = ap.parse_args(argv)
    globals()["cmd_" + args.what.replace("-", "_")](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
