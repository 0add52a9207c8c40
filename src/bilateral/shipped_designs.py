"""DESIGN TIME: which designs the project ships, what each one means, and how to check it again.

A *kind* of design is one synthesis routine with its inputs (:data:`KINDS`):

- ``paper-rdob``: :func:`bilateral.control.hinf.design_rdob`, the paper's RDOB (eq. 5-16, 58-60) of one
  axis model at one gamma;
- ``band-rdob``: :func:`bilateral.control.robust.design_rdob_axis`, the band-weighted RDOB of the robust,
  adaptive (Q_w and Q_n) and pid-smith modes;
- ``lqg``: :func:`bilateral.control.lqg.design_lqg`, the Kalman and LQR gains of the LQG baselines.

:func:`shipped` finds the designs the project ships by building everything that ships with the
store in recording mode (:func:`bilateral.designs.recording`): the parameter sets, the controller
FMU's start values, every benchmark variant and every ``bilateral evaluate`` scenario.  Each record
keeps its figures of merit (:func:`record`); :func:`verify` synthesises each committed design again on
this machine and checks what the design *means* -- the bisection's gamma within its tolerance, the
specification met, the filters' frequency responses close over the band -- never its bits.

It builds the project (:mod:`bilateral.project`, :mod:`bilateral.sim`), so it sits above them; the store
it reads and writes, :mod:`bilateral.designs`, sits below :mod:`bilateral.control`, which asks it
(tests/test_layers.py).  ``python -m bilateral.designs`` is its command.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

from bilateral import designs

#: frequency grid (Hz) of the response comparisons: 0.1 Hz to just below Nyquist of the 2 ms sample
GRID_HZ = np.geomspace(0.1, 249.0, 600)


def _resp(num, den, dt: float, f=GRID_HZ) -> np.ndarray:
    z = np.exp(-2j * np.pi * np.asarray(f) * dt)  # z^-1 on the unit circle
    return np.polyval(np.asarray(num, float)[::-1], z) / np.polyval(np.asarray(den, float)[::-1], z)


def _pole_radius(den) -> float:
    r = np.roots(np.asarray(den, float))  # z^-1 array = descending powers of z: its roots are the poles
    return float(np.max(np.abs(r))) if r.size else 0.0


def _filter_merit(d: dict, dt: float) -> dict:
    """Figures of merit of an RDOB's realised filters: the largest pole radius, |S| = |1 - Q| at the paper's
    disturbance frequencies, and the peaks of |S| and |KS| over :data:`GRID_HZ`."""
    q = _resp(d["q_num"], d["q_den"], dt)
    ks = _resp(d["ks_num"], d["ks_den"], dt)
    s_band = np.abs(1.0 - _resp(d["q_num"], d["q_den"], dt, [2.5, 7.5]))
    return {"pole_radius": max(_pole_radius(d["q_den"]), _pole_radius(d["ks_den"])),
            "s_2_5": float(s_band[0]), "s_7_5": float(s_band[1]),
            "peak_S": float(np.max(np.abs(1.0 - q))), "peak_KS": float(np.max(np.abs(ks)))}


def _response_error(a: dict, b: dict, dt: float, floor: float) -> float:
    """The largest difference of S = 1 - Q and of KS between two filter sets over :data:`GRID_HZ`, each relative
    to the first set's magnitude but not below ``floor`` (|S| is ~1e-5 deep in the band: an absolute floor
    keeps round-off there from counting)."""
    err = 0.0
    for num, den, one_minus in (("q_num", "q_den", True), ("ks_num", "ks_den", False)):
        ra, rb = _resp(a[num], a[den], dt), _resp(b[num], b[den], dt)
        if one_minus:
            ra, rb = 1.0 - ra, 1.0 - rb
        err = max(err, float(np.max(np.abs(ra - rb) / np.maximum(np.abs(ra), floor))))
    return err


@dataclass(frozen=True)
class Finding:
    """One check of :func:`verify`: whether it holds, and what was measured."""

    ok: bool
    text: str


@dataclass(frozen=True)
class Kind:
    """One kind of design: how to synthesise it from a record's inputs, its figures of merit, and the
    tolerances :func:`verify` holds a fresh synthesis to (each one says why it is that size)."""

    synthesise: Callable[[dict], dict]
    merit: Callable[[dict, dict], dict]
    check: Callable[[dict, dict, dict], list]


# -- paper-rdob -----------------------------------------------------------------------------------
def _paper_synthesise(inputs: dict) -> dict:
    from bilateral.control import hinf

    return hinf.rdob_to_data(hinf.design_rdob(inputs["a"], inputs["b"], dt=inputs["dt"], gamma=inputs["gamma"]))


def _paper_merit(inputs: dict, result: dict) -> dict:
    return {"gamma": result["gamma"], "gamma_opt": result["gamma_opt"], "norm": result["norm"],
            "cl_radius": result["cl_radius"], **_filter_merit(result, inputs["dt"])}


#: gamma_opt is the upper end of a bisection bracket of relative width 1e-4 (design_rdob's rtol): two
#: kernels may end one bracket apart
PAPER_GAMMA_RTOL = 2e-4
#: the paper designs sit at a fixed gamma (0.98, 1.065) well above gamma_opt: a new kernel moves their
#: coefficients in the 8th digit (measured: 1e-8 relative); 1e-5 of |S|, |KS| is far above that and far
#: below anything a simulation shows
PAPER_RESPONSE_RTOL = 1e-5


def _paper_check(inputs: dict, committed: dict, fresh: dict) -> list:
    d_gamma = abs(fresh["gamma_opt"] - committed["gamma_opt"]) / committed["gamma_opt"]
    err = _response_error(committed, fresh, inputs["dt"], 1e-3)
    m = _paper_merit(inputs, committed)
    return [
        Finding(d_gamma <= PAPER_GAMMA_RTOL, f"gamma_opt {fresh['gamma_opt']:.6g} here, {committed['gamma_opt']:.6g} "
                f"committed ({d_gamma:.2g} relative, tolerance {PAPER_GAMMA_RTOL:g})"),
        Finding(err <= PAPER_RESPONSE_RTOL, f"S, KS {err:.3g} (relative) from the committed filters "
                f"(tolerance {PAPER_RESPONSE_RTOL:g})"),
        Finding(m["pole_radius"] < 1.0 and committed["cl_radius"] < 1.0,
                f"committed filters' pole radius {m['pole_radius']:.6g}, loop radius {committed['cl_radius']:.6g} (< 1)"),
        Finding(committed["norm"] <= committed["gamma"] * (1 + 1e-6),
                f"committed norm {committed['norm']:.6g} <= its gamma {committed['gamma']:.6g}"),
    ]


# -- band-rdob ------------------------------------------------------------------------------------
def _band_synthesise(inputs: dict) -> dict:
    from dataclasses import asdict

    from bilateral.control import robust

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return asdict(robust.design_rdob_axis(**inputs))


def _band_merit(inputs: dict, result: dict) -> dict:
    keep = ("gamma", "gamma_opt", "fit_error", "q_h2", "ks_h2")
    return {**{k: result[k] for k in keep}, **_filter_merit(result, inputs["dt"])}


#: gamma_opt of a band design: the bisection's bracket (1e-3) plus its window over SB10DD's scattered failures
#: (:data:`bilateral.control.robust.BISECTION_WINDOW`, 5e-3); measured across kernels: within 0.3 %
BAND_GAMMA_RTOL = 1e-2
#: S and KS of a band design synthesised again at the committed gamma, relative to max(|.|, 1e-3) (|S| below
#: 1e-3 is rejection beyond 60 dB): the realisation of a 9th-order filter from a design at 1.05 x gamma_opt is
#: itself accurate to ~0.5 % (``fit_error``), and kernels measured up to 4.3 % apart (the adopted scan-mirror design
#: on Sandybridge, `python -m bilateral.designs verify -v`); a design for another motor or
#: weight is off by far more (tests/test_designs.py)
BAND_RESPONSE_RTOL = 0.1


def _band_check(inputs: dict, committed: dict, fresh_rule: dict) -> list:
    from dataclasses import asdict

    from bilateral.control import robust

    d_gamma = abs(fresh_rule["gamma_opt"] - committed["gamma_opt"]) / committed["gamma_opt"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        again = asdict(robust.design_rdob_axis(**inputs, gamma=committed["gamma"]))
    err = _response_error(committed, again, inputs["dt"], 1e-3)
    radius = _filter_merit(committed, inputs["dt"])["pole_radius"]
    return [
        Finding(d_gamma <= BAND_GAMMA_RTOL, f"gamma_opt {fresh_rule['gamma_opt']:.6g} here, "
                f"{committed['gamma_opt']:.6g} committed ({d_gamma:.2g} relative, tolerance {BAND_GAMMA_RTOL:g})"),
        Finding(err <= BAND_RESPONSE_RTOL, f"synthesised again at the committed gamma {committed['gamma']:.6g}: S, KS "
                f"{err:.3g} (relative) from the committed filters (tolerance {BAND_RESPONSE_RTOL:g})"),
        Finding(radius < 1.0, f"committed filters' pole radius {radius:.6g} (< 1)"),
        Finding(committed["fit_error"] < 1e-2, f"committed realisation fit {committed['fit_error']:.3g} (< 0.01)"),
    ]


# -- lqg ------------------------------------------------------------------------------------------
def _lqg_params(inputs: dict):
    from bilateral.control import lqg

    return lqg.LQGParameters(**inputs["params"])


def _lqg_synthesise(inputs: dict) -> dict:
    from bilateral.control import lqg

    return lqg.lqg_to_data(lqg.design_lqg(_lqg_params(inputs), inputs["n_axes"], inputs.get("lines", ())))


def _lqg_merit(inputs: dict, result: dict) -> dict:
    return {"estimator_radius": max(max(a["poles_est"]) for a in result["axes"]),
            "loop_radius": max(result["poles_cl"])}


#: the Kalman and LQR gains: kernels measured up to 2.3e-5 apart (the lqg-oracle's 1e-16 process-noise
#: intensities make its Riccati equation ill-conditioned; the plain lqg's agree to ~1e-12); another design
#: (other weights, another motor) differs in the first digits
LQG_RTOL = 1e-3


def _lqg_check(inputs: dict, committed: dict, fresh: dict) -> list:
    def rel(x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        return float(np.max(np.abs(x - y)) / max(np.max(np.abs(x)), 1e-300))

    e = max([rel(committed["K_lqr"], fresh["K_lqr"])]
            + [rel(a["M"], b["M"]) for a, b in zip(committed["axes"], fresh["axes"])])
    m = _lqg_merit(inputs, committed)
    return [
        Finding(e <= LQG_RTOL, f"Kalman and LQR gains {e:.3g} (relative) from the committed ones (tolerance {LQG_RTOL:g})"),
        Finding(m["estimator_radius"] < 1.0 and m["loop_radius"] < 1.0,
                f"committed estimator radius {m['estimator_radius']:.6g}, loop radius {m['loop_radius']:.6g} (< 1)"),
    ]


KINDS: dict[str, Kind] = {
    "paper-rdob": Kind(_paper_synthesise, _paper_merit, _paper_check),
    "band-rdob": Kind(_band_synthesise, _band_merit, _band_check),
    "lqg": Kind(_lqg_synthesise, _lqg_merit, _lqg_check),
}


# -- what ships -----------------------------------------------------------------------------------
def build_everything_that_ships() -> None:
    """Make every design-dependent thing the project ships, without simulating: the parameter sets
    (and so the archives' variant SSDs), the controller FMU's start values, every benchmark variant's
    controller, every ``bilateral evaluate`` scenario's observers."""
    from bilateral.control import adaptive, robust
    from bilateral.control.plant import DETECTOR, SCAN_MIRROR
    from bilateral.control.hinf import rdob_design
    from bilateral.project import parameter_set_files
    from bilateral.sim import bench, scenarios

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parameter_set_files()
        robust.design_robust(robust.RobustParameters())  # the controller FMU's defaults (its build hook)
        adaptive.design_adaptive()
        for model in (SCAN_MIRROR, DETECTOR):
            rdob_design(model.a, model.b, dt=model.dt, gamma=0.98)
        for b in bench.BENCHES.values():
            for variant in bench.VARIANTS:
                extra = bench.oracle_overrides(b) if variant == "lqg-oracle" else {}
                bench.make_controller(variant, **extra)
        for variants in scenarios.SCENARIOS.values():
            for _, spec in variants.values():
                scenarios.build(spec)


def shipped(fresh: bool = False) -> dict[str, list[dict]]:
    """``{kind: [record]}`` of every design the project ships: the committed record where its inputs are
    unchanged, a synthesis on this machine for new inputs (``fresh``: for every one)."""
    with designs.recording(fresh) as calls:
        build_everything_that_ships()
    out: dict[str, dict[str, dict]] = {}
    for kind, inputs, got in calls:
        kept = isinstance(got, dict) and "provenance" in got and "inputs" in got
        out.setdefault(kind, {})[designs.key(inputs)] = got if kept else record(kind, inputs, got)
    return {kind: list(recs.values()) for kind, recs in out.items()}


def record(kind: str, inputs: dict, result: dict, provenance: str | None = None) -> dict:
    return {"inputs": inputs, "result": result, "merit": KINDS[kind].merit(inputs, result),
            "provenance": provenance or f"python -m bilateral.designs write ({kernel()})"}


def kernel() -> str:
    """The BLAS library and kernel this process runs (threadpoolctl), e.g. ``openblas 0.3.30 Haswell``."""
    try:
        from threadpoolctl import threadpool_info

        info = [i for i in threadpool_info() if i.get("user_api") == "blas"]
        return ", ".join(f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')}" for i in info) or "?"
    except Exception:  # noqa: BLE001  (a provenance note only)
        return "?"


# -- the two commands -----------------------------------------------------------------------------
def verify(data=designs.DATA, kinds=None) -> list[tuple[str, Finding]]:
    """Re-synthesise every committed design on this machine: ``[(design, finding)]`` of every check (a
    synthesis that fails here is a failed finding)."""
    out = []
    for kind, spec in KINDS.items():
        if kinds and kind not in kinds:
            continue
        for k, rec in designs.records(kind, data).items():
            name = f"{kind} {k}"
            try:
                fresh = spec.synthesise(rec["inputs"])
                found = spec.check(rec["inputs"], rec["result"], fresh)
            except Exception as exc:  # noqa: BLE001  (reported with the design's name)
                found = [Finding(False, f"synthesis failed here: {type(exc).__name__}: {exc}")]
            out += [(name, f) for f in found]
    return out


def moved(old: dict, new: dict) -> list[str]:
    """What a rewrite changes: designs added or removed, and the largest relative change of each record's
    merit and result numbers."""
    lines = []
    for kind in sorted(set(old) | set(new)):
        o, n = old.get(kind, {}), new.get(kind, {})
        for k in sorted(set(o) - set(n)):
            lines.append(f"{kind}: removed {k}")
        for k in sorted(set(n) - set(o)):
            lines.append(f"{kind}: added {k}")
        for k in sorted(set(o) & set(n)):
            a, b = _numbers(o[k]["result"]), _numbers(n[k]["result"])
            if a != b:
                d = max((abs(x - y) / max(abs(x), 1e-300) for x, y in zip(a, b)), default=math.inf) \
                    if len(a) == len(b) else math.inf
                lines.append(f"{kind}: {k}: result moved by {d:.3g} (relative)")
    return lines


def _numbers(x) -> list:
    if isinstance(x, dict):
        return [v for k in sorted(x) for v in _numbers(x[k])]
    if isinstance(x, (list, tuple)):
        return [v for e in x for v in _numbers(e)]
    return [float(x)] if isinstance(x, (int, float)) else []
