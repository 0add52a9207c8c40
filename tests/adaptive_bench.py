"""The adaptive mode's targets (docs/adaptive.md), measured on the benches of :mod:`bilateral.sim.bench`.

``python benchmarks/bench_adaptive.py targets`` prints the table; ``tests/test_adaptive.py`` asserts the
same measurements.  Every function here runs plain Python (no FMU).  A helper of the tests and the
benchmark, not of the package: it draws the campaign's frequencies with the sweep's own generator, which
the simulator below the sweep must not import (tests/test_layers.py).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from bilateral.parameters.axes import METRIC_KEYS
from bilateral.plants.signals import Signal
from bilateral.sim import bench as B
from bilateral.sweep.campaign import Variable

PLANTS = ("printed", "continuous")
CAMPAIGN_SEED = 2023
CAMPAIGN_SAMPLES = 10
CAMPAIGN_BAND = (1.0, 20.0)
FREQ_VARIABLES = ("disturbance_s.frequency", "disturbance_I.frequency")


def campaign_draws(seed: int = CAMPAIGN_SEED, samples: int = CAMPAIGN_SAMPLES) -> list:
    """``[(f_scan, f_detector, noise seed)]``: the draws of ssp/campaigns/disturbance-frequency.toml
    (the campaign's own generator, :class:`bilateral.sweep.campaign.Variable`); noise seed k = draw k's
    (bilateral.sim.scenarios.build's seeds 1000 k + 10 axis + 1/2, the campaign's sequences)."""
    lo, hi = CAMPAIGN_BAND
    vs = [Variable(name, "uniform", {"low": lo, "high": hi}, type="Real") for name in FREQ_VARIABLES]
    return [(vs[0].draw(seed, k), vs[1].draw(seed, k), k) for k in range(samples)]


def campaign_bench(f_s: float, f_i: float, seed: int, plant: str = "printed") -> B.Bench:
    return replace(B.BENCHES["bench-B"], disturbances=(Signal("sine", 0.1, f_s), Signal("sine", 0.1, f_i)),
                   seed=seed, plant=plant)


class Recorder:
    """Wraps an :class:`~bilateral.control.adaptive.AdaptiveController`: per step the tracked frequencies and gates."""

    def __init__(self, controller):
        self.controller = controller
        self.f: list = []
        self.g: list = []

    def step(self, *args):
        status = self.controller.step(*args)
        rej = self.controller.rejection
        self.f.append([r.frequency for r in rej])
        self.g.append([r.g for r in rej])
        return status

    def __getattr__(self, name):
        return getattr(self.controller, name)


def settle_time(t, f_hat, f_true, t_change: float, tol: float = 0.02) -> float:
    """Time after ``t_change`` from which the tracked frequency stays within ``tol`` (relative) of the truth
    (inf if it never does)."""
    t = np.asarray(t)
    bad = (t >= t_change) & (np.abs(np.asarray(f_hat) - np.asarray(f_true)) > tol * np.asarray(f_true))
    if not bad.any():
        return 0.0
    last = int(np.nonzero(bad)[0][-1])
    return math.inf if last == len(t) - 1 else float(t[last + 1] - t_change)


def step_response(plant: str = "printed") -> dict:
    """bench-step with the adaptive mode: settle time of each axis' frequency estimate and the sync rms
    over [t_step + 2, end]."""
    from bilateral.control import adaptive

    b = replace(B.BENCHES["bench-step"], plant=plant)
    rec = Recorder(adaptive.adaptive_controller())
    tr = B.run("adaptive", b, controller=rec)
    f = np.array(rec.f)
    ts = b.disturbances[0].t_step
    out = {"diverged": tr.diverged}
    for i, key in enumerate(METRIC_KEYS):
        truth = [b.disturbances[i].frequency(t) for t in tr.t]
        out[f"settle_{key}"] = settle_time(tr.t, f[:, i], truth, ts)
    sync = tr.theta[:, 0] - tr.theta[:, 1]
    after = tr.t >= ts + 2.0
    out["sync_rms_after_2s"] = float(np.sqrt(np.mean(sync[after] ** 2)))
    return out


def event_response(variant: str, bench: B.Bench, t_event: float = B.EVENT_TIME, level: float = 0.02,
                   window: float = 0.1, **overrides) -> dict:
    """After an event at ``t_event``: the peak |sync error|, and the time from the event after which its rms
    over a sliding ``window`` (s) stays under ``level`` (inf if it never does; the noise alone gives
    instantaneous peaks of ~0.03, bench-B's sync_max); ``overrides``: the variant's parameters."""
    tr = B.run(variant, bench, **overrides)
    sync = tr.theta[:, 0] - tr.theta[:, 1]
    n = max(1, int(round(window / bench.dt)))
    rms = np.sqrt(np.convolve(sync ** 2, np.ones(n) / n)[:len(sync)])  # over the window ending at each sample
    after = tr.t >= t_event
    over = np.nonzero(after & (rms >= level))[0]
    back = 0.0 if not over.size else math.inf if over[-1] == len(tr.t) - 1 else float(tr.t[over[-1] + 1] - t_event)
    return {"peak": float(np.abs(sync[after]).max()), "back_under": back, "diverged": tr.diverged}


def load_class_rows(classes=None):
    """Per bench of :data:`bilateral.sim.bench.LOAD_CLASSES` (a generator): ``(class, bench, target, adaptive, robust, oracle,
    met)`` with the sync rms of each (transients: the peak after the event and the time back under 0.02)."""
    for cls, (names, target) in B.LOAD_CLASSES.items():
        if classes and cls not in classes:
            continue
        for name in names:
            b = B.BENCHES[name]
            if target == "peak":
                a, r = event_response("adaptive", b), event_response("robust", b)
                met = a["peak"] <= r["peak"] and a["back_under"] <= 1.0
                yield cls, name, target, a, r, None, met
                continue
            a, r, o = (B.record(v, b)["sync_rms"] for v in ("adaptive", "robust", "lqg-oracle"))
            met = a <= 1.5 * o if target == "oracle" else a <= 1.05 * r
            yield cls, name, target, a, r, o, met
