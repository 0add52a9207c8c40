"""``bilateral report``: the paper's simulation section, run through the FMUs and the SSP master.

Every experiment of the paper's section "Experimental simulation and
analysis" -- disturbance estimation (Fig. 4), gamma (Fig. 5), prediction
under the 20 ms delay (Figs 6, 8), unilateral vs bilateral structure (Figs 9,
10) -- for noise 0 and the paper's 0.01, on the printed-discrete and on the
continuous plant, is co-simulated with ``dist/bilateral.ssp``
(:func:`bilateral.project.records.run_spec`) and run in plain Python
(:func:`bilateral.sim.scenarios.run`) from the same
:class:`~bilateral.sim.scenarios.RunSpec`.

Writes ``results/metrics.json`` (``bilateral evaluate``'s schema with two
more levels: plant, then ``fmu`` / ``core``), one PNG per paper figure and
``results/report.md`` (our figure next to the paper's claim, with a
measured reason for every claim that does not reproduce).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from bilateral.sim import scenarios as sc

PLANTS = ("printed", "continuous")
NOISES = (0.0, sc.DEFAULT_NOISE)
PAPER_SCENARIOS = ("dob-low", "dob-high", "gamma", "nsmp-delay", "bilateral-step", "bilateral-sine")


def add_parser(sub) -> None:
    p = sub.add_parser("report", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="results", help="output folder (default: results/)")
    p.add_argument("--ssp", default="dist/bilateral.ssp", help="the SSP archive (default: dist/bilateral.ssp)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--readme", metavar="README.md",
                   help="also rewrite the short results table of this README (between its results markers)")
    p.add_argument("--results", metavar="DOC.md",
                   help="also write the whole report as this documentation page (e.g. docs/results.md)")
    p.add_argument("--figures", metavar="DIR", help="also copy the figures into DIR (e.g. docs/figures)")
    p.set_defaults(func=main)


def run_all(ssp: str, progress: bool = True):
    """``(metrics, trajectories)``: metrics as in metrics.json, trajectories[(scenario, variant, noise, plant)]
    = (fmu Trajectory, core Trajectory)."""
    from bilateral.project.records import run_spec

    jobs = [(name, variant, kind, spec, noise, plant)
            for name in PAPER_SCENARIOS for variant, (kind, spec) in sc.SCENARIOS[name].items()
            for noise in NOISES for plant in PLANTS]
    from bilateral.cosim.progress import ProgressBar

    bar = ProgressBar(delay=0.0, force=progress) if progress else None
    metrics: dict = {}
    trajs: dict = {}
    for k, (name, variant, kind, spec, noise, plant) in enumerate(jobs):
        if bar is not None:
            bar.draw(k / len(jobs), f"{k}/{len(jobs)} {name} {variant} noise {noise:g} {plant:<12}")
        s = replace(spec, noise=noise, plant=plant)
        fmu, core = run_spec(ssp, s), sc.run(s)
        trajs[(name, variant, noise, plant)] = (fmu, core)
        level = metrics.setdefault(name, {}).setdefault(variant, {}).setdefault(f"noise-{noise:g}", {})
        level[plant] = {"fmu": sc.record(kind, fmu), "core": sc.record(kind, core)}
    if bar is not None:
        bar.close()
    return metrics, trajs


# ------------------------------------------------------------------ measured explanations
def facts() -> dict:
    """Measurements the report's sentences quote (computed here, never typed in)."""
    from bilateral.control.gpc import diophantine
    from bilateral.control.observers import PAPER_QS_DEN, PAPER_QS_NUM
    from bilateral.control.plant import SCAN_MIRROR

    design = sc.rdob_design(SCAN_MIRROR, 0.98)

    def qs(f):
        z = np.exp(-2j * math.pi * f * 0.002)
        num = sum(c * z**i for i, c in enumerate(PAPER_QS_NUM))
        den = sum(c * z**i for i, c in enumerate(PAPER_QS_DEN))
        return num / den

    out = {
        "rdob_S_2.5": abs(design.s_at(2.5)), "rdob_S_7.5": abs(design.s_at(7.5)),
        # what the DOB's error d^(k) - d(k-1) tends to: |Q_S - 1|, (Q_S applied to d(k-1))
        "dob_S_2.5": abs(qs(2.5) - 1.0), "dob_S_7.5": abs(qs(7.5) - 1.0),
        "gamma_opt": design.gamma_opt,
        "gpc_noise_gain": float(np.linalg.norm(diophantine(SCAN_MIRROR.a, 10)[1])),
    }
    quiet = dict(noise=0.0, disturbances=(sc.ZERO, sc.ZERO), observer="none")
    rec = sc.record("closed", sc.run(sc.RunSpec(reference=sc.SINE, **quiet)))
    out["nsmp_no_disturbance_track"] = max(rec["track_s_max"], rec["track_i_max"])
    rec = sc.record("closed", sc.run(sc.RunSpec(axes=sc.SCAN_ONLY, reference=sc.STEP, predictor="none",
                                                gains=(sc.presets.NMRL,), delay=0, noise=0.0,
                                                disturbances=(sc.ZERO,), observer="none")))
    out["nmrl_no_delay_track"] = rec["track_s_max"]
    rec = sc.record("closed", sc.run(sc.RunSpec(reference=sc.SINE, switching="saturation")))
    out["sat_noisy"] = rec
    return out


def _f(v, digits=3) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v:.{digits}g}"


def _cell(rec: dict, key: str) -> str:
    if rec.get("diverged"):
        return f"diverged at {rec['t_diverged']:.3f} s"
    return _f(rec.get(key))


def _agree(metrics: dict) -> float:
    """Largest |fmu - core| over every number of every record where both ran the same loop."""
    worst = 0.0
    for name, variants in metrics.items():
        if name == "controller-comparison":
            continue
        for variant, levels in variants.items():
            if name == "nsmp-delay" and variant == "nmrl":
                continue  # the SSP also runs the detector axis, which diverges first (see the report)
            for level in levels.values():
                for plant in level.values():
                    for k, v in plant["fmu"].items():
                        c = plant["core"][k]
                        if isinstance(v, float) and isinstance(c, float):
                            worst = max(worst, abs(v - c))
                        elif v != c and not (k == "t_diverged" and v is not None and abs(v - c) < 1e-9):
                            worst = math.inf
    return worst


def markdown(metrics: dict, fx: dict) -> str:
    m = metrics
    P = "printed"

    def r(name, variant, noise, plant=P, which="fmu"):
        return m[name][variant][f"noise-{noise:g}"][plant][which]

    L = ["# Paper experiments through the FMUs", "",
         "Generated by `bilateral report` (`make demo`): every number below is a co-simulation of "
         "`dist/bilateral.ssp` with the project's master (Gauss-Seidel, 2 ms), metrics over t ∈ [5, 10] s "
         "on the true outputs, printed-discrete plant unless stated. `metrics.json` has every experiment "
         "for both plants, and the same numbers from the plain-Python core.", "",
         f"FMU vs core: the largest difference over all records is **{_f(_agree(m))}** "
         "(the NMRL row excepted, see below).", ""]

    # Fig. 4
    L += ["## Disturbance estimation, RDOB vs traditional DOB (Fig. 4)", "",
          "Error d̂(k) − d(k−1) on the scan mirror, max over the steady state (the paper's δ).", "",
          "| disturbance | observer | paper δ | ours, noise 0 | ours, noise 0.01 | reproduces |",
          "|---|---|---|---|---|---|"]
    claims = {("dob-low", "rdob"): 4e-4, ("dob-low", "dob"): 2e-3, ("dob-high", "rdob"): 1.3e-3,
              ("dob-high", "dob"): 7e-3}
    for (name, var), claim in claims.items():
        a, b = r(name, var, 0.0), r(name, var, 0.01)
        ok = a["err_max"] is not None and a["err_max"] <= 1.5 * claim
        L.append(f"| {'0.1 sin(5πt)' if name == 'dob-low' else '0.1 sin(15πt)'} | {var.upper()} | {_f(claim)} | "
                 f"{_cell(a, 'err_max')} | {_cell(b, 'err_max')} | {'yes' if ok else 'no'} |")
    L += ["", f"Why the RDOB does not reach the paper's figures: with the paper's weight W_S (eq. 58) the "
          f"H∞ optimum is γ_opt = {fx['gamma_opt']:.4f}, and the design at γ = 0.98 leaves |1 − Q| = "
          f"{fx['rdob_S_2.5']:.3f} at 2.5 Hz and {fx['rdob_S_7.5']:.3f} at 7.5 Hz, so about "
          f"{fx['rdob_S_2.5'] * 0.1:.1e} and {fx['rdob_S_7.5'] * 0.1:.1e} of the 0.1 amplitude pass. The printed "
          f"Q_S of the traditional DOB passes |1 − Q_S| = {fx['dob_S_2.5']:.3f} and {fx['dob_S_7.5']:.3f}: "
          "it is the better estimator here, the opposite of the paper's ranking. The printed K_s (eq. 60), "
          "which might explain the paper's numbers, destabilises the loop (docs/hinf-design.md §5).", ""]

    # Fig. 5
    g1, g2 = r("gamma", "gamma-0.98", 0.0), r("gamma", "gamma-1.065", 0.0)
    L += ["## γ = 0.98 vs 1.065 (Fig. 5)", "",
          "| γ | err rms, noise 0 | err max, noise 0 | err rms, noise 0.01 |", "|---|---|---|---|"]
    for var in ("gamma-0.98", "gamma-1.065"):
        a, b = r("gamma", var, 0.0), r("gamma", var, 0.01)
        L.append(f"| {var[6:]} | {_cell(a, 'err_rms')} | {_cell(a, 'err_max')} | {_cell(b, 'err_rms')} |")
    ok = g1["err_rms"] < g2["err_rms"]
    L += ["", f"The paper's claim that the smaller γ estimates better **{'reproduces' if ok else 'does not reproduce'}** "
          "noise-free. With noise the larger γ can come out ahead: its filter is slightly more low-pass.", ""]

    # Figs 6, 8
    L += ["## Prediction under the 20 ms delay: NMRL vs NSMP (Figs 6, 8)", "",
          "Scan mirror, 1 rad step, RDOB; the paper's tracking accuracy δ read as the max tracking error "
          "in steady state, its control accuracy as the rms control.", "",
          "| controller | paper tracking δ | ours, noise 0 | ours, noise 0.01 | paper control δ | ours u rms, noise 0 |",
          "|---|---|---|---|---|---|"]
    for var, tc, cc in (("nmrl", 0.35, 0.3), ("nsmp", 5e-5, 1e-3)):
        a, b = r("nsmp-delay", var, 0.0), r("nsmp-delay", var, 0.01)
        c = r("nsmp-delay", var, 0.0, which="core")
        extra = f" (core, scan mirror alone: {_cell(c, 'track_s_max')})" if var == "nmrl" else ""
        L.append(f"| {var.upper()} | {_f(tc)} | {_cell(a, 'track_s_max')}{extra} | {_cell(b, 'track_s_max')} | "
                 f"{_f(cc)} | {_cell(a, 'u_s_rms')} |")
    L += ["", "Neither reproduces. NMRL without prediction diverges under the 10-sample delay; the same law "
          f"tracks a step to {_f(fx['nmrl_no_delay_track'])} rad when there is no delay. (In the SSP both axes run "
          "the NMRL law, and the detector axis diverges first, which stops the co-simulation earlier than the "
          "core's single scan-mirror axis.) NSMP with the GPC predictor tracks the reference exactly when there is "
          f"no disturbance (max error {_f(fx['nsmp_no_disturbance_track'])} rad over both axes, noise-free); the "
          "remaining error is the disturbance that the RDOB lets through (above), corrected by a reaching law "
          "that moves the surface by T·k1 = 0.2 % per sample. With the paper's noise of 0.01 rad the 10-step "
          f"predictor multiplies the measurement noise by ‖F₁₀‖ = {fx['gpc_noise_gain']:.0f}.", ""]

    # Figs 9, 10
    L += ["## Unilateral vs bilateral structure (Figs 9, 10)", "",
          "Both axes, paper disturbances (0.1 sin(5πt) scan mirror, 0.1 sin(15πt) detector), RDOB. "
          "Synchronisation error θ_s − θ_I, max in steady state (the paper's δ).", "",
          "| reference | structure | paper sync δ | ours, noise 0 | ours, noise 0.01 | ours u_s rms, noise 0 |",
          "|---|---|---|---|---|---|"]
    for name in ("bilateral-step", "bilateral-sine"):
        for var, claim in (("traditional", 7e-3), ("unilateral", None), ("bilateral", 5e-4)):
            a, b = r(name, var, 0.0), r(name, var, 0.01)
            L.append(f"| {name.split('-')[1]} | {var} | {_f(claim) if claim else '–'} | {_cell(a, 'sync_max')} | "
                     f"{_cell(b, 'sync_max')} | {_cell(a, 'u_s_rms')} |")
    sat = fx["sat_noisy"]
    L += ["", "The bilateral structure does synchronise better than the unilateral one noise-free, but both are "
          "far from the paper's figures, for the reason above (the disturbance the RDOB passes). The paper's "
          "\"traditional\" gains violate its own Theorem 1 (1 − T·k1/g0 < 0) and diverge. With the paper's noise, "
          "the literal fal (eq. 56) — unbounded and discontinuous — diverges within tens of milliseconds: the "
          "amplified noise drives s outside the boundary layer, where fal = s/ρ grows without bound. With a "
          f"saturating boundary layer instead, the bilateral sine run survives: sync rms {_f(sat['sync_rms'])} rad, "
          f"tracking rms {_f(sat['track_s_rms'])} / {_f(sat['track_i_rms'])} rad (core). See docs/robust-mode.md for "
          "a design that works on the noisy sensor.", ""]
    L += ["## Continuous plant", "",
          "`metrics.json` holds every experiment again with the continuous motor K/(s(τs+1)) (K, τ identified "
          "from the printed coefficients). Differences from the printed model come from the rounding of the "
          "printed a1 (the printed scan-mirror pole at 1.00127).", ""]
    return "\n".join(L) + "\n"


# ------------------------------------------------------------------ beyond the paper
BENCH_NAMES = ("bench-A", "bench-B", "bench-C")


def run_comparison(ssp: str):
    """The five controllers of docs/robust-mode.md on bench-A/B/C, both plants (plain Python), and
    the robust preset through the FMUs on bench-B (printed plant, ``robust-bilateral`` set)."""
    from bilateral.sim import bench as B
    from bilateral.sim.metrics import closed_loop_record

    out: dict = {}
    trajs: dict = {}
    for name in BENCH_NAMES:
        for plant in PLANTS:
            b = replace(B.BENCHES[name], plant=plant)
            for v in B.VARIANTS:
                traj = B.run(v, b)
                if plant == "printed":
                    trajs[(name, v)] = traj
                rec = closed_loop_record(traj, t_ss=b.t_ss)
                out.setdefault(name, {}).setdefault(v, {}).setdefault(f"noise-{b.noise:g}", {})[plant] = {"core": rec}
    from bilateral.cosim import load_system, simulate_system
    from bilateral.project.records import trajectory
    from bilateral.sim.metrics import closed_loop_record

    b = B.BENCHES["bench-B"]
    with load_system(ssp, parameter_set="robust-bilateral") as system:
        res = simulate_system(system, coupling="gauss-seidel")
    fmu = closed_loop_record(trajectory(res, 2, int(round(b.duration / b.dt))), t_ss=b.t_ss)
    out["bench-B"]["robust"][f"noise-{b.noise:g}"]["printed"]["fmu"] = fmu
    with load_system(ssp, parameter_set="adaptive-bilateral") as system:
        res = simulate_system(system, coupling="gauss-seidel")
    fmu = closed_loop_record(trajectory(res, 2, int(round(b.duration / b.dt))), t_ss=b.t_ss)
    out["bench-B"]["adaptive"][f"noise-{b.noise:g}"]["printed"]["fmu"] = fmu
    return out, trajs


def comparison_markdown(comp: dict) -> str:
    from bilateral.sim import bench as B

    L = [f"## Beyond the paper: {len(B.VARIANTS)} controllers on the noisy sensor", "",
         "bench-A: 1 rad step at 0.1 s, no disturbance; bench-B: 0.5 sin(2πt), the paper's disturbances; "
         "bench-C: bench-B without noise. Both axes, 20 ms delay, noise 0.01 rad on the delayed measurement and "
         "on the encoder, printed-discrete plant, rms over t ∈ [5, 10] s (docs/robust-mode.md; both plants in "
         "metrics.json). `paper` is the faithful design (literal fal), `paper-sat` the same with a saturating "
         "boundary layer; `robust`, `pid-smith` and `lqg` are described in docs/robust-mode.md, `adaptive` (tracks "
         "the disturbance frequencies online) and `lqg-oracle` (an LQG told the true frequencies, an anchor, not a "
         "bound) in docs/adaptive.md.", "",
         "| bench | variant | track_s rms | track_i rms | sync rms | u_s rms | u_I rms | diverged |",
         "|---|---|---|---|---|---|---|---|"]
    for name in BENCH_NAMES:
        for v in B.VARIANTS:
            rec = next(iter(comp[name][v].values()))["printed"]["core"]
            cells = [_f(rec[k]) for k in ("track_s_rms", "track_i_rms", "sync_rms", "u_s_rms", "u_i_rms")]
            div = f"at {rec['t_diverged']:.3f} s" if rec["diverged"] else "no"
            L.append(f"| {name} | {v} | " + " | ".join(cells) + f" | {div} |")
    paper = next(iter(comp["bench-B"]["paper"].values()))["printed"]["core"]
    fmu = next(iter(comp["bench-B"]["robust"].values()))["printed"]
    L += ["", f"**The paper's literal design diverges under its own noise assumption** (bench-A and bench-B: at "
          f"{paper['t_diverged']:.3f} s). Through the FMUs (`--parameter-set robust-bilateral`), the robust "
          f"preset gives sync rms {_f(fmu['fmu']['sync_rms'])} rad on bench-B, the same as in plain Python "
          f"({_f(fmu['core']['sync_rms'])}); |difference| = {_f(abs(fmu['fmu']['sync_rms'] - fmu['core']['sync_rms']))}.",
          ""] + _adaptive_sentence(comp) + [
          "", "Figures: `comparison_bench-A.png`, `comparison_bench-B.png`, `comparison_bench-C.png` "
          "(synchronisation error of every variant over time).", ""]
    return "\n".join(L) + "\n"


def _adaptive_sentence(comp: dict) -> list:
    """The adaptive preset through the FMUs, and robust / lqg per metric (lqg is a reference, not a bound)."""
    level = next(iter(comp["bench-B"]["adaptive"]))
    a = comp["bench-B"]["adaptive"][level]["printed"]
    keys = ("track_s_rms", "track_i_rms", "sync_rms")
    ratios = {name: {k: comp[name]["robust"][level]["printed"]["core"][k] / comp[name]["lqg"][level]["printed"]["core"][k]
                     for k in keys} for name in ("bench-A", "bench-B")}
    rs = "; ".join(f"{name}: " + ", ".join(f"{k.removesuffix('_rms')} {r[k]:.2f}" for k in keys) for name, r in ratios.items())
    return [f"Robust / lqg per metric (lqg is a reference, not a bound): {rs}. Through the FMUs "
            f"(`--parameter-set adaptive-bilateral`), the adaptive preset gives sync rms {_f(a['fmu']['sync_rms'])} rad "
            f"on bench-B (plain Python {_f(a['core']['sync_rms'])}; |difference| = "
            f"{_f(abs(a['fmu']['sync_rms'] - a['core']['sync_rms']))})."]


def comparison_figures(trajs: dict, out: Path) -> list[Path]:
    """Sync error of every variant per bench.  A diverged run is drawn up to its divergence only and marked
    there (x, clipped into the axis); the y-axis is scaled on the runs that did not diverge."""
    from bilateral.sim import bench as B

    paths = []
    for name in BENCH_NAMES:
        curves, marks, peak = [], [], 0.0
        for v in B.VARIANTS:
            tr = trajs[(name, v)]
            sync = tr.theta[:, 0] - tr.theta[:, 1]
            if tr.diverged:
                curves.append((tr.t, sync, f"{v} (diverged at {tr.t_diverged:.3f} s)"))
                marks.append((tr.t_diverged, float(sync[-1]), f"{v} diverged"))
            else:
                curves.append((tr.t, sync, v))
                peak = max(peak, float(np.max(np.abs(sync))))
        lim = 1.15 * peak if peak > 0 else None
        p = out / f"comparison_{name}.png"
        _figure(p, f"{name}: synchronisation error θ_s − θ_I of the {len(B.VARIANTS)} controllers (printed plant)",
                [("θ_s − θ_I (rad)", curves, {"ylim": lim, "marks": marks})])
        paths.append(p)
    return paths


# ------------------------------------------------------------------ figures
def _figure(path: Path, title: str, panels: list) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 2.6 * len(panels)))
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (ylabel, curves, *opts) in zip(axes, panels):
        opts = opts[0] if opts else {}
        lim = opts.get("ylim")
        for t, y, label in curves:
            ax.plot(t, y if lim is None else np.clip(y, -lim, lim), label=label, lw=0.9)
        for t, y, label in opts.get("marks", ()):  # a run that diverged: where it stopped
            y = y if lim is None else float(np.clip(y, -0.97 * lim, 0.97 * lim))
            ax.plot([t], [y], "x", color="k", ms=8)
            ax.annotate(label, (t, y), textcoords="offset points", xytext=(6, -10), fontsize=8)
        if lim is not None:
            ax.set_ylim(-lim, lim)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def figures(trajs: dict, out: Path) -> list[Path]:
    P, N0 = "printed", 0.0
    paths = []

    def tr(name, var, noise=N0):
        return trajs[(name, var, noise, P)][0]

    # Fig. 4: estimation curves and errors, low and high frequency
    panels = []
    for name, label in (("dob-low", "2.5 Hz"), ("dob-high", "7.5 Hz")):
        a, b = tr(name, "rdob"), tr(name, "dob")
        panels.append((f"d, d̂ ({label})", [(a.t, a.d[:, 0], "d"), (a.t, a.d_hat[:, 0], "RDOB d̂"),
                                            (b.t, b.d_hat[:, 0], "DOB d̂")]))
        panels.append((f"d̂(k) − d(k−1) ({label})", [(a.t[1:], a.d_hat[1:, 0] - a.d[:-1, 0], "RDOB"),
                                                      (b.t[1:], b.d_hat[1:, 0] - b.d[:-1, 0], "DOB")]))
    p = out / "fig4_disturbance_estimation.png"
    _figure(p, "Fig. 4: disturbance estimation on the scan mirror (FMU co-simulation, noise 0)", panels)
    paths.append(p)
    # Fig. 5: gamma
    a, b = tr("gamma", "gamma-0.98"), tr("gamma", "gamma-1.065")
    p = out / "fig5_gamma.png"
    _figure(p, "Fig. 5: RDOB at γ = 0.98 and 1.065 (2.5 Hz disturbance, noise 0)", [
        ("d, d̂", [(a.t, a.d[:, 0], "d"), (a.t, a.d_hat[:, 0], "γ = 0.98"), (b.t, b.d_hat[:, 0], "γ = 1.065")]),
        ("d̂(k) − d(k−1)", [(a.t[1:], a.d_hat[1:, 0] - a.d[:-1, 0], "γ = 0.98"),
                            (b.t[1:], b.d_hat[1:, 0] - b.d[:-1, 0], "γ = 1.065")])])
    paths.append(p)
    # Figs 6/8: NMRL vs NSMP
    curves = {v: tr("nsmp-delay", v) for v in ("nmrl", "nsmp")}
    p = out / "fig6_8_prediction.png"
    _figure(p, "Figs 6, 8: NMRL (no prediction) vs NSMP under the 20 ms delay (scan mirror, noise 0)", [
        ("θ_s, yr (rad)", [(curves["nsmp"].t, curves["nsmp"].yr, "yr")]
         + [(c.t, c.theta[:, 0], v.upper()) for v, c in curves.items()]),
        ("yr − θ_s (rad)", [(c.t, c.yr - c.theta[:, 0], v.upper()) for v, c in curves.items()]),
        ("u_s", [(c.t, c.u[:, 0], v.upper()) for v, c in curves.items()])])
    paths.append(p)
    # Figs 9/10: structures, sine reference
    curves = {v: tr("bilateral-sine", v) for v in ("unilateral", "bilateral")}
    p = out / "fig9_10_structure.png"
    _figure(p, "Figs 9, 10: unilateral vs bilateral structure (sine reference, noise 0)", [
        ("θ (rad)", [(curves["bilateral"].t, curves["bilateral"].yr, "yr")]
         + [(c.t, c.theta[:, i], f"{v} {ax}") for v, c in curves.items() for i, ax in ((0, "θ_s"), (1, "θ_I"))]),
        ("θ_s − θ_I (rad)", [(c.t, c.theta[:, 0] - c.theta[:, 1], v) for v, c in curves.items()]),
        ("u", [(c.t, c.u[:, i], f"{v} u_{ax}") for v, c in curves.items() for i, ax in ((0, "s"), (1, "I"))])])
    paths.append(p)
    return paths


def main(args: argparse.Namespace) -> int:
    ssp = Path(args.ssp)
    if not ssp.is_file():
        raise FileNotFoundError(f"{ssp} not found: build it first (python build_fmu.py, or make fmus)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    metrics, trajs = run_all(str(ssp), progress=not args.no_progress and sys.stderr.isatty())
    comparison, comp_trajs = run_comparison(str(ssp))
    metrics["controller-comparison"] = comparison
    fx = facts()
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    (out / "report.md").write_text(markdown(metrics, fx) + comparison_markdown(comparison))
    pngs = figures(trajs, out) + comparison_figures(comp_trajs, out)
    if args.figures:
        import shutil

        Path(args.figures).mkdir(parents=True, exist_ok=True)
        for png in pngs:
            shutil.copyfile(png, Path(args.figures) / png.name)
    if args.results:
        Path(args.results).write_text(results_page((out / "report.md").read_text()))
    if args.readme:
        update_readme(Path(args.readme), metrics)
    print(f"wrote {out / 'metrics.json'}, {out / 'report.md'} and {len(pngs)} figures "
          f"in {time.perf_counter() - t0:.0f} s")
    return 0


README_MARKERS = ("<!-- results:start -->", "<!-- results:end -->")
#: what docs/results.md says first (the rest is results/report.md as `bilateral report` writes it)
RESULTS_HEAD = ("<!-- generated by `bilateral report --results docs/results.md --figures docs/figures`; "
                "tests/test_report.py fails when it drifts -->\n")


def results_page(report_md: str) -> str:
    """docs/results.md: the whole report, its figures under docs/figures/."""
    return RESULTS_HEAD + report_md + "\n" + "\n".join(
        f"![{name}](figures/{name}.png)" for name in ("fig4_disturbance_estimation", "fig5_gamma", "fig6_8_prediction",
                                                    "fig9_10_structure", "comparison_bench-B")) + "\n"


def summary_markdown(metrics: dict) -> str:
    """The README's short results table: each paper claim next to ours, and the noisy-sensor bench
    (the whole report: docs/results.md)."""
    P = "printed"

    def r(name, variant, noise, which="fmu"):
        return metrics[name][variant][f"noise-{noise:g}"][P][which]

    def bench(variant, key="sync_rms"):
        rec = next(iter(metrics["controller-comparison"]["bench-B"][variant].values()))[P]["fmu" if variant in ("robust", "adaptive") else "core"]
        return f"diverged at {rec['t_diverged']:.3f} s" if rec["diverged"] else _f(rec[key])

    rows = [
        ("disturbance estimate δ, RDOB, 0.1 sin(5πt) (Fig. 4)", "0.0004", _cell(r("dob-low", "rdob", 0.0), "err_max"),
         _cell(r("dob-low", "rdob", 0.01), "err_max")),
        ("the same, traditional DOB (Fig. 4)", "0.002", _cell(r("dob-low", "dob", 0.0), "err_max"),
         _cell(r("dob-low", "dob", 0.01), "err_max")),
        ("tracking δ, NSMP, 20 ms delay (Figs 6, 8)", "5e-05", _cell(r("nsmp-delay", "nsmp", 0.0), "track_s_max"),
         _cell(r("nsmp-delay", "nsmp", 0.01), "track_s_max")),
        ("sync δ, bilateral, sine (Figs 9, 10)", "0.0005", _cell(r("bilateral-sine", "bilateral", 0.0), "sync_max"),
         _cell(r("bilateral-sine", "bilateral", 0.01), "sync_max")),
        ("sync δ, traditional gains (Figs 9, 10)", "0.007", _cell(r("bilateral-sine", "traditional", 0.0), "sync_max"),
         _cell(r("bilateral-sine", "traditional", 0.01), "sync_max")),
    ]
    L = ["| the paper's experiment | paper | ours, noise 0 | ours, noise 0.01 |", "|---|---|---|---|"]
    L += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    L += ["", "bench-B (the paper's disturbances, 0.01 rad noise, 20 ms delay), sync rms in rad: "
          f"paper {bench('paper')}; robust preset {bench('robust')}; adaptive preset {bench('adaptive')}; "
          f"PID + Smith {bench('pid-smith')}; an LQG told the disturbance frequencies {bench('lqg-oracle')}."]
    return "\n".join(L)



def update_readme(readme: Path, metrics: dict) -> None:
    from bilateral.build.docs import replace_between

    readme.write_text(replace_between(readme.read_text(), *README_MARKERS, summary_markdown(metrics)))
