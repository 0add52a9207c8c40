"""``bilateral design``: every observer and derived parameter of a preset for an identified plant.

The design functions are the project's own: the robust preset's band RDOB (:func:`bilateral.control.robust.
design_robust`, :func:`~bilateral.control.robust.design_rdob_axis`), the adaptive preset's low-noise RDOB
(:func:`bilateral.control.adaptive.design_adaptive`), the paper preset's RDOB (:func:`bilateral.control.hinf.
design_rdob`, eq. 5-16, 58-59) and nominal model (eq. 4).  The parameter set is written by the functions that
write the shipped sets (:mod:`bilateral.project.parameter_sets`: :func:`~bilateral.project.parameter_sets.
robust_controller`, :func:`~bilateral.project.parameter_sets.adaptive_controller`,
:func:`~bilateral.project.parameter_sets.parameters_for`, :func:`~bilateral.project.parameter_sets.shipped`,
:func:`~bilateral.project.parameter_sets.ssv_text`), so the set is what every edition and the SSP take.  A motor the
project does not ship is synthesised on the spot (the designs store's rule for a design tool,
docs/designs.md).

The weights follow the plant and the specification (docs/retarget.md):

- ``--band f1-f2``: the W_S corner of both axes at :data:`BAND_CORNER` x f2 (the shipped scan mirror's 8 Hz
  for its 2.5 Hz disturbance), and the bench's disturbance a sine at f2;
- ``--noise``: W_KS scaled with the noise (0.3 at the paper's 0.01 rad), within :data:`WKS_SCALE`;
- where that design misses the target on the predicting bench (the robust preset; e.g. twice the paper's noise on
  strong motors), a small deterministic search (:func:`tune_to_noise`): W_KS per axis over :data:`WKS_CANDIDATES`,
  a sharper W_S per axis (:data:`WS_STEP`, within the FMU's taps), then the outer loop's gains over
  :data:`GAIN_SCALES`, the predicted sync rms as the cost;
- where the realisation fails at the rule's gamma, gamma is raised (:data:`GAMMA_MARGINS`) and lf relaxed
  (:data:`LF_RELAXATION`) before the design is refused.

Every design is run on a simulated bench with the identified plant (:mod:`bilateral.sim`): a design that
diverges there is refused (exit 2).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from functools import lru_cache

from bilateral.control.plant import identify
from bilateral.parameters.axes import AXES, NAMES
from bilateral.sim import bench as _bench

PRESETS = ("robust", "adaptive", "paper")

PAPER_NOISE = 0.01
"""The paper's position noise (rad), at which the shipped W_KS (0.3) was chosen."""
WKS_SCALE = (0.5, 2.0)
"""The range of the noise scaling of W_KS (noise / 0.01 clipped to it)."""
BAND_CORNER = 3.2
"""W_S corner / the band's upper end (the shipped scan mirror: 8 Hz for 2.5 Hz)."""
MAX_CORNER_DT = 0.2
"""The W_S corner must stay below this fraction of the sample rate (0.2 / dt: 100 Hz at 2 ms)."""
GAMMA_MARGINS = (1.05, 1.1, 1.2, 1.3, 1.5)
"""gamma / gamma_opt tried in turn when the realisation of the rule's design fails."""
LF_RELAXATION = (1.0, 10.0)
"""W_S's low-frequency demand lf times these, tried per axis at each gamma margin (a slow motor's realisation
is ill-conditioned: its loop poles cluster near z = 1, and which (gamma, lf) realises within the 1e-2 rule
changes with the 7th digit of tau, docs/retarget.md)."""

SERVED = {"K": (0.3, 3.0), "tau": (0.3, 3.0), "delay": (0.010, 0.040), "noise": (0.0, 2 * PAPER_NOISE)}
"""The range the design is tested over (tests/test_retarget.py): K and tau as multiples of the paper's (eq. 57,
62), the measurement delay in s, the noise in rad.  Outside it the design still runs, and says so."""

BENCH_DURATION, BENCH_T_SS = 6.0, 3.0
"""The predicting bench: bench-B's signals over 6 s, metrics over [3, 6] s."""
MISMATCH = ((0.9, 0.8), (0.9, 1.2), (1.1, 0.8), (1.1, 1.2))
"""(K, tau) factors of the true motors against the identified ones (the corners of K +-10 %, tau +-20 %: ten times
what bilateral identify's standard errors are in a 5 s experiment at the paper's noise) on which the retargeted set
must hold (3 s each, metrics over [1.5, 3] s)."""
MISMATCH_SYNC_FACTOR = 3.0
"""On those corners the sync rms may grow to this multiple of the nominal prediction; beyond, the design is refused
(e.g. a delay too long for the mismatch: a Smith predictor's tolerance shrinks with the delay)."""

TARGET_FACTOR = 2.0
"""The target (issue 27): the retargeted sync rms within this multiple of the shipped preset's on its own plant (the
paper's motors, 20 ms, the paper's noise) on the same bench; beyond, ``design`` warns (measured: at twice the
paper's noise on the fast motors, docs/retarget.md)."""
OWN_DELAY_S = 0.020
"""The shipped presets' own measurement delay (s)."""
WKS_CANDIDATES = (1.0, 1.0 / 3.0)
"""W_KS as multiples of the shipped one (0.3) that :func:`tune_to_noise` tries per axis besides the noise rule's:
W_KS bounds K S = Q / G, so for a strong motor (large |G|) it hardly bounds Q, through which the encoder noise
reaches the angle, and a smaller W_KS buys a deeper S at the disturbance for little noise (measured,
docs/retarget.md); for a weak motor the rule's larger W_KS is better."""
WS_STEP = (1, 3.0, 0.5)
"""The sharper W_S that :func:`tune_to_noise` tries per axis after W_KS: (order + this, lf x this, hf x this), taken
where its realised filters fit the :data:`~bilateral.fmi.controller.names.ROBUST_TAPS` coefficients the FMU carries
per filter.  One order more makes S steeper at the band's edge for the same log-area (the discrete Bode integral),
and the lower hf spreads the peak of |S| > 1 above the band, where Q passes the encoder noise, over a wider range
(measured on the K 3x, tau 3x detector at 0.02 rad: ||Q||_2 x 0.02 from 0.0261 to 0.0247 with |S| at 7.5 Hz
nearly kept, docs/retarget.md)."""
GAIN_SCALES = (0.5, 0.25)
"""Multiples of the outer loop's gains (the reaching law's k1 and k3 and the bilateral coupling beta, eq. 33, 37)
that :func:`tune_to_noise` tries after W_KS: the sliding-mode law acts on the Smith predictor's measured mismatch,
which carries the delayed position noise and the RDOB's residual; gentler gains pass less of it."""
OUTER_GAINS = ("k1", "k3", "beta")
"""The run-time gains :data:`GAIN_SCALES` multiplies."""

PAPER_MOTORS = tuple(identify(m) for m in _bench.MODELS)


class Unservable(ValueError):
    """The specification cannot be met for this plant (one line saying what to change)."""


@dataclass
class Result:
    preset: str
    motors: tuple  # (K, tau) per axis
    delay_s: float
    delay: int  # samples
    noise: float
    band: tuple | None
    dt: float
    params: object  # RobustParameters / AdaptiveParameters / (ControllerConfig, [RDOBDesign])
    controller: dict  # {"controller.name": value}, the set's entries (parameters_for's convention)
    rdobs: tuple  # per axis: an object with q_num, q_den, ks_num, ks_den, gamma (gamma_opt)
    bench: object = None  # the predicting Bench
    predicted: dict = field(default_factory=dict)  # record of the retargeted design on the bench
    shipped: dict = field(default_factory=dict)  # record of the shipped preset on the same bench
    trajectories: dict = field(default_factory=dict)
    mismatch: dict = field(default_factory=dict)  # (K factor, tau factor) -> record of the retargeted set
    own: dict = field(default_factory=dict)  # record of the shipped preset on its own plant (the target's basis)
    notes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)


def _spec(delay: int, dt: float):
    from bilateral.sim import scenarios as sc

    return sc.RunSpec(delay=delay, dt=dt)


def _wks_scale(noise: float) -> float:
    """The noise rule: W_KS / the shipped W_KS = noise / 0.01 within :data:`WKS_SCALE`."""
    return min(max(noise / PAPER_NOISE, WKS_SCALE[0]), WKS_SCALE[1]) if noise > 0 else WKS_SCALE[0]


def _weights(band, noise, dt, wks_scales=None):
    """``{field: value}`` of the robust RDOB weights for the band and the noise (``wks_scales``: per axis, W_KS
    as a multiple of the shipped one in place of the noise rule's)."""
    from bilateral.control.robust import RobustParameters

    d = RobustParameters()
    out = {}
    scales = wks_scales or (_wks_scale(noise),) * len(AXES)
    for a, scale in zip(AXES, scales):
        out[f"wks_{a.suffix}"] = getattr(d, f"wks_{a.suffix}") * scale
        if band is not None:
            out[f"ws_band_hz_{a.suffix}"] = BAND_CORNER * band[1]
    return out


def _check_band(band, dt):
    if band is None:
        return
    corner = BAND_CORNER * band[1]
    if corner > MAX_CORNER_DT / dt:
        raise Unservable(f"a band up to {band[1]:g} Hz cannot be served at dt = {dt:g} s: the observer's corner "
                         f"{corner:g} Hz must stay below {MAX_CORNER_DT / dt:g} Hz; lower f2 or the sample time")


def _robust_params(motors, delay, dt, extra):
    from bilateral.control import robust

    (Ks, ts), (Ki, ti) = motors
    return robust.RobustParameters(K_s=Ks, tau_s=ts, K_I=Ki, tau_I=ti, delay=delay, dt=dt, **extra)


def _search_robust(motors, delay, dt, extra, what: str, check=None):
    """RobustParameters for ``motors`` whose band RDOBs synthesise and realise: the first gamma margin of
    :data:`GAMMA_MARGINS` at which every axis realises with one of :data:`LF_RELAXATION` x its lf.
    ``check(params)`` (e.g. the adaptive preset's own RDOBs) must pass too."""
    from bilateral.control import robust
    from bilateral.control.hinf import HinfInfeasible

    base = _robust_params(motors, delay, dt, extra)
    last = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for gm in GAMMA_MARGINS:
            fields = {"gamma_margin": gm}
            for axis, a in enumerate(AXES):
                lf0 = getattr(base, f"ws_lf_{a.suffix}")
                for r in LF_RELAXATION:
                    trial = replace(base, **fields, **{f"ws_lf_{a.suffix}": lf0 * r})
                    try:
                        robust.axis_rdob(trial, axis)
                    except HinfInfeasible as exc:
                        last = exc
                        continue
                    fields[f"ws_lf_{a.suffix}"] = lf0 * r
                    break
                else:
                    break
            else:
                params = replace(base, **fields)
                try:
                    return check(params) if check else params
                except HinfInfeasible as exc:
                    last = exc
    raise Unservable(f"no {what} for this plant ({last}); try another --band or --noise")


def _paper_design(motors, delay, dt):
    """The paper preset for ``motors``: eq. 4's nominal model per axis, the NSMP gains of the paper's axes and the
    RDOB of eq. 5-16 (W_S eq. 58, W_KS eq. 59) at the paper's gamma (0.98) or, where that is below the optimum,
    at 1.01 gamma_opt."""
    from bilateral.control import hinf
    from bilateral.control.nsmp import AxisConfig
    from bilateral.control.plant import DiscreteModel
    from bilateral.sim import scenarios as sc
    from bilateral.control.smith import NominalModel

    models, rdobs = [], []
    for (K, tau), name in zip(motors, NAMES):
        a, b = NominalModel(K, tau, dt).ab
        model = DiscreteModel(a=tuple(a), b=tuple(b), dt=dt, name=f"retargeted {name}")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    d = hinf.design_rdob(a, b, dt=dt, gamma=hinf.GAMMA_PAPER)
                except hinf.HinfInfeasible:
                    d = hinf.design_rdob(a, b, dt=dt, gamma=None)
        except hinf.HinfInfeasible as exc:
            raise Unservable(f"no paper RDOB (eq. 16) for {name} K = {K:.4g}, tau = {tau:.4g} s ({exc})") from None
        models.append(model)
        rdobs.append(d)
    spec = replace(_spec(delay, dt), observer="rdob")
    cfg = sc.controller_config(spec)
    cfg = replace(cfg, axes=tuple(AxisConfig(ax.name, m, ax.gains) for ax, m in zip(cfg.axes, models)))
    return cfg, tuple(models), tuple(rdobs)


def _paper_controller_entries(spec, cfg, models, rdobs) -> dict:
    """The paper preset's ``controller.*``: :func:`bilateral.project.parameter_sets.parameters_for` of the spec,
    each axis' nominal model and RDOB replaced by the retargeted ones (the same writer, paper_axis_fmu_parameters)."""
    from bilateral.fmi.controller.to_fmu import paper_axis_fmu_parameters
    from bilateral.project import parameter_sets

    p = {k: v for k, v in parameter_sets.parameters_for(spec).items() if k.startswith("controller.")}
    for index, (ax, model, rdob) in enumerate(zip(cfg.axes, models, rdobs)):
        p.update((f"controller.{k}", v) for k, v in paper_axis_fmu_parameters(index, ax.gains, model, rdob).items())
    return p


def _controller(preset: str, params):
    """A fresh run-time controller of ``params`` (the bench runs it)."""
    if preset == "robust":
        from bilateral.control import robust

        return robust.robust_controller(params)
    if preset == "adaptive":
        from bilateral.control import adaptive

        return adaptive.adaptive_controller(params)
    from bilateral.control import observers
    from bilateral.control.nsmp import CompoundController

    cfg, _, rdobs = params
    return CompoundController(cfg, [observers.RDOB.from_design(d) for d in rdobs])


def _shipped_controller(preset: str, delay: int, dt: float):
    if preset == "robust":
        from bilateral.control import robust

        return robust.robust_controller(robust.RobustParameters(delay=delay, dt=dt))
    if preset == "adaptive":
        from bilateral.control import adaptive

        p = adaptive.AdaptiveParameters()
        return adaptive.adaptive_controller(replace(p, robust=replace(p.robust, delay=delay, dt=dt)))
    from bilateral.control import observers
    from bilateral.control.nsmp import CompoundController
    from bilateral.sim import scenarios as sc

    spec = _spec(delay, dt)
    return CompoundController(sc.controller_config(spec), [observers.RDOB.from_design(d)
                                                          for d in _bench._paper_rdob_designs()])


def make_bench(motors, delay: int, noise: float, band, dt: float, duration: float = BENCH_DURATION,
               t_ss: float = BENCH_T_SS):
    """bench-B's signals on the continuous plant ``motors`` (per axis K, tau), ``delay`` samples, ``noise``; with
    a band, its upper end as the disturbance frequency of both axes."""
    from bilateral.plants.signals import Signal

    dist = _bench.DISTURBANCES if band is None else (Signal("sine", 0.1, band[1]),) * 2
    return _bench.Bench(plant="continuous", noise=noise, delay=delay, dt=dt, duration=duration, t_ss=t_ss,
                        disturbances=dist,
                        K_scale=tuple(K / m.K for (K, _), m in zip(motors, PAPER_MOTORS)),
                        tau_scale=tuple(t / m.tau for (_, t), m in zip(motors, PAPER_MOTORS)))


def run_bench(controller, b):
    from bilateral.sim.metrics import closed_loop_record

    traj = _bench.run("robust", b, controller=controller)
    return closed_loop_record(traj, t_ss=b.t_ss), traj


def design(plant, preset: str = "robust", delay: float | None = None, noise: float | None = None,
           band=None, dt: float = 0.002, bench: bool = True) -> Result:
    """Design ``preset`` for the plant file ``plant`` (:class:`bilateral.retarget.plantfile.PlantFile`).

    ``delay`` (s): the loop's measurement delay (default: the plant file's largest fitted delay, at least one
    sample); ``noise`` (rad): the position noise (default: the plant file's largest residual rms); ``band``
    (f1, f2) Hz: the disturbance band.  Raises :class:`Unservable` (a ValueError, one line) when no design
    meets it, or when the design diverges on the predicting bench.
    """
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"--dt must be positive, got {dt!r}")
    axes = [plant.axis(n) for n in NAMES]
    motors = tuple((a.model.K, a.model.tau) for a in axes)
    delay_s = max(a.model.delay for a in axes) if delay is None else float(delay)
    if not (delay_s >= 0 and math.isfinite(delay_s)):
        raise ValueError(f"--delay must be >= 0 s, got {delay_s!r}")
    n_delay = max(1, int(round(delay_s / dt)))
    sigma = max(a.residual_rms for a in axes) if noise is None else float(noise)
    if not (sigma >= 0 and math.isfinite(sigma)):
        raise ValueError(f"--noise must be >= 0 rad, got {sigma!r}")
    _check_band(band, dt)
    notes = []
    if abs(n_delay * dt - delay_s) > 1e-9 and delay_s > 0:
        notes.append(f"the delay {delay_s:g} s is taken as {n_delay} samples ({n_delay * dt:g} s)")
    for (K, tau), m, name in zip(motors, PAPER_MOTORS, NAMES):
        for what, v, ref in (("K", K, m.K), ("tau", tau, m.tau)):
            lo, hi = SERVED[what]
            if not lo <= v / ref <= hi:
                notes.append(f"{name}: {what} = {v:.4g} is {v / ref:.3g} x the paper's, outside the tested "
                             f"{lo:g}-{hi:g} x")
    if not SERVED["delay"][0] - 1e-12 <= n_delay * dt <= SERVED["delay"][1] + 1e-12:
        notes.append(f"the delay {n_delay * dt:g} s is outside the tested {SERVED['delay'][0]:g}-"
                     f"{SERVED['delay'][1]:g} s")
    if sigma > SERVED["noise"][1]:
        notes.append(f"the noise {sigma:g} rad is above the tested {SERVED['noise'][1]:g} rad")
    spec = _spec(n_delay, dt)
    from bilateral.project import parameter_sets

    if preset == "robust":
        extra = _weights(band, sigma, dt)
        params = _search_robust(motors, n_delay, dt, extra, "robust RDOB")
        params, tuned = tune_to_noise(motors, n_delay, dt, band, sigma, params)
        notes += tuned
        controller = parameter_sets.robust_controller(spec, params)
        from bilateral.control.robust import design_robust

        rdobs = design_robust(params).rdob
    elif preset == "adaptive":
        from bilateral.control import adaptive

        extra = _weights(band, sigma, dt)

        def check(robust_params):
            p = adaptive.AdaptiveParameters(robust=robust_params)
            adaptive.design_adaptive(p)
            return p

        params = _search_robust(motors, n_delay, dt, extra, "adaptive RDOBs", check)
        controller = parameter_sets.adaptive_controller(spec, params)
        from bilateral.control.robust import design_robust

        rdobs = design_robust(params.robust).rdob
    else:
        cfg, models, rdobs = _paper_design(motors, n_delay, dt)
        params = (cfg, models, rdobs)
        controller = _paper_controller_entries(spec, cfg, models, rdobs)
    res = Result(preset=preset, motors=motors, delay_s=delay_s, delay=n_delay, noise=sigma, band=band, dt=dt,
                 params=params, controller=controller, rdobs=tuple(rdobs), notes=notes)
    if bench:
        predict(res)
        predict_mismatch(res)
        check_target(res)
    return res


def predict(res: Result) -> None:
    """The retargeted and the shipped preset on the predicting bench; :class:`Unservable` if the retargeted one
    diverges."""
    b = make_bench(res.motors, res.delay, res.noise, res.band, res.dt)
    res.bench = b
    res.predicted, res.trajectories["retargeted"] = run_bench(_controller(res.preset, res.params), b)
    res.shipped, res.trajectories["shipped"] = run_bench(_shipped_controller(res.preset, res.delay, res.dt), b)
    if res.predicted["diverged"]:
        if res.preset == "paper" and res.noise > 0:
            raise Unservable(f"the paper design diverges on the simulated bench at t = "
                             f"{res.predicted['t_diverged']:.3g} s with noise {res.noise:g} rad (its GPC predictor "
                             f"amplifies the noise, docs/robust-mode.md): use --preset robust")
        raise Unservable(f"the {res.preset} design diverges on the simulated bench at t = "
                         f"{res.predicted['t_diverged']:.3g} s (delay {res.delay * res.dt:g} s, noise "
                         f"{res.noise:g} rad): shorten the delay, lower the band or the noise")


@lru_cache(maxsize=None)
def _own_record(preset: str, band, dt: float) -> dict:
    """The shipped ``preset`` on its own plant (the paper's motors, :data:`OWN_DELAY_S`, the paper's noise) on the
    predicting bench's signals: the target's basis (memoised: the same for every design of a band and dt)."""
    delay = max(1, int(round(OWN_DELAY_S / dt)))
    b = make_bench(tuple((m.K, m.tau) for m in PAPER_MOTORS), delay, PAPER_NOISE, band, dt)
    return run_bench(_shipped_controller(preset, delay, dt), b)[0]


def _target(preset: str, band, dt: float) -> float:
    own = _own_record(preset, band, dt)
    return math.inf if own["diverged"] else TARGET_FACTOR * own["sync_rms"]


def _sharper(sharp) -> dict:
    """``{field: value}`` of :data:`WS_STEP`'s W_S on the axes ``sharp`` marks (the declared W_S otherwise)."""
    from bilateral.control.robust import RobustParameters

    d, (d_order, f_lf, f_hf), out = RobustParameters(), WS_STEP, {}
    for a, on in zip(AXES, sharp):
        if on:
            out[f"ws_order_{a.suffix}"] = getattr(d, f"ws_order_{a.suffix}") + d_order
            out[f"ws_lf_{a.suffix}"] = getattr(d, f"ws_lf_{a.suffix}") * f_lf
            out[f"ws_hf_{a.suffix}"] = getattr(d, f"ws_hf_{a.suffix}") * f_hf
    return out


def _fits(params) -> bool:
    """Every realised RDOB filter of ``params`` fits the FMU's :data:`~bilateral.fmi.controller.names.ROBUST_TAPS`."""
    from bilateral.control import robust
    from bilateral.fmi.controller.names import ROBUST_TAPS

    return all(len(c) <= ROBUST_TAPS for i in range(len(AXES)) for c in
               (lambda d: (d.q_num, d.q_den, d.ks_num, d.ks_den))(robust.axis_rdob(params, i)))


def tune_to_noise(motors, delay: int, dt: float, band, noise: float, params):
    """The robust design ``params`` (the noise rule's, :func:`_weights`) or, where it misses the target on the
    predicting bench (:data:`TARGET_FACTOR` x the shipped set on its own plant), the best of a small search with
    the predicted sync rms as the cost (deterministic: the bench is seeded; ties keep the earlier candidate):

    1. W_KS per axis: both axes at each of the rule's scale and :data:`WKS_CANDIDATES`, then each axis at the
       scale that gave it the smallest tracking rms (the axes' errors add in quadrature in the sync error:
       their noise and disturbances are independent);
    2. W_S per axis on the best of 1: :data:`WS_STEP`'s sharper W_S on each axis alone (where it realises within
       the FMU's taps), then on both if it lowered each one's tracking rms;
    3. the outer loop's gains :data:`OUTER_GAINS` times each of :data:`GAIN_SCALES` on the best of 2.

    Returns ``(params, notes)``; the notes say what was changed and the prediction before and after.  A design
    that meets the target is returned unchanged (the shipped motors at the paper's noise: the committed design).
    """
    from bilateral.control import robust
    from bilateral.parameters.axes import METRIC_KEYS

    target = _target("robust", band, dt)
    b = make_bench(motors, delay, noise, band, dt)
    n = len(AXES)
    plain = (False,) * n

    def cost(p):
        rec, _ = run_bench(robust.robust_controller(p), b)
        return (math.inf, rec) if rec["diverged"] else (rec["sync_rms"], rec)

    def track(key, i):
        return runs[key][1][f"track_{METRIC_KEYS[i]}_rms"]

    first, rec0 = cost(params)
    if first <= target:
        return params, []
    rule = _wks_scale(noise)
    runs = {((rule,) * n, plain): (first, rec0, params)}  # (W_KS scales, sharper W_S per axis) -> cost, record, params

    def trial(scales, sharp=plain):
        key = (scales, sharp)
        if key not in runs:
            try:
                p = _search_robust(motors, delay, dt, {**_weights(band, noise, dt, scales), **_sharper(sharp)},
                                   "robust RDOB")
            except Unservable:
                return None
            if not _fits(p):
                return None
            runs[key] = (*cost(p), p)
        return key

    for c in WKS_CANDIDATES:
        trial((c,) * n)
    uniform = [k for k in runs if len(set(k[0])) == 1 and not math.isinf(runs[k][0])]
    if uniform:
        trial(tuple(min(uniform, key=lambda k: track(k, i))[0][i] for i in range(n)))
    scales, _ = min(runs, key=lambda k: runs[k][0])  # dicts keep insertion order: ties keep the earlier
    base = (scales, plain)
    better = []
    for i in range(n):
        key = trial(scales, tuple(j == i for j in range(n)))
        if key is not None and not math.isinf(runs[key][0]) and track(key, i) < track(base, i):
            better.append(i)
    if len(better) > 1:
        trial(scales, tuple(j in better for j in range(n)))
    best_key = min(runs, key=lambda k: runs[k][0])
    best, _, chosen = runs[best_key]
    gain = 1.0
    for g in GAIN_SCALES:
        trial_p = replace(chosen, **{f: getattr(chosen, f) * g for f in OUTER_GAINS})
        c, _ = cost(trial_p)
        if c < best:
            best, gain, tuned = c, g, trial_p
    if gain != 1.0:
        chosen = tuned
    if not best < first:
        return params, [f"the noise rule's design misses the target (predicted sync rms {first:.4g} > {target:.4g} "
                        f"rad); no candidate of the search did better"]
    scales, sharp = best_key
    wks = " / ".join(f"{s:.3g}" for s in scales)
    ws = "".join(f", W_S of the {a.label} order {getattr(chosen, f'ws_order_{a.suffix}')}, lf "
                 f"{getattr(chosen, f'ws_lf_{a.suffix}'):.3g}, hf {getattr(chosen, f'ws_hf_{a.suffix}'):.3g}"
                 for a, on in zip(AXES, sharp) if on)
    return chosen, [f"tuned to the noise (the rule's design predicted sync rms {first:.4g} > the target {target:.4g} "
                    f"rad): W_KS x {wks} of the shipped per axis{ws}, the outer gains {', '.join(OUTER_GAINS)} x "
                    f"{gain:g}; predicted {best:.4g} rad"]


def check_target(res: Result) -> None:
    """The shipped preset on its own plant (the paper's motors, :data:`OWN_DELAY_S`, the paper's noise) on the same
    bench's signals (``res.own``); a warning in ``res.warnings`` when the retargeted prediction misses
    :data:`TARGET_FACTOR` x its sync rms.  For the robust preset the warning names the floor: the encoder noise
    through each axis' RDOB, noise x ||Q||_2 (the angle's response to it is -Q n on the nominal plant,
    docs/adaptive.md (A1))."""
    res.own = dict(_own_record(res.preset, res.band, res.dt))
    if res.own["diverged"] or res.predicted["diverged"]:
        return
    target = TARGET_FACTOR * res.own["sync_rms"]
    if res.predicted["sync_rms"] > target:
        if res.preset == "robust":
            floor = [res.noise * d.q_h2 for d in res.rdobs]
            why = (f"the floor is the encoder noise through the RDOBs ({res.noise:g} rad x ||Q||_2 = "
                   + " / ".join(f"{x:.3g}" for x in floor) + f" rad on the axes, {math.hypot(*floor):.3g} rad "
                   "together): a quieter encoder lowers it, or, for a periodic disturbance, --preset adaptive "
                   "(its line observer rejects the lines without that bandwidth; docs/retarget.md)")
        else:
            why = f"the floor is the position noise ({res.noise:g} rad) through the loop: a quieter measurement lowers it"
        res.warnings.append(
            f"predicted sync rms {res.predicted['sync_rms']:.4g} rad misses the target {TARGET_FACTOR:g} x "
            f"{res.own['sync_rms']:.4g} = {target:.4g} rad (the shipped {res.preset} set on its own plant, the same "
            f"bench); {why}")


def predict_mismatch(res: Result) -> None:
    """The retargeted set on motors off the identified ones by :data:`MISMATCH` (``res.mismatch``)."""
    for kf, tf in MISMATCH:
        motors = tuple((K * kf, t * tf) for K, t in res.motors)
        b = make_bench(motors, res.delay, res.noise, res.band, res.dt, duration=3.0, t_ss=1.5)
        res.mismatch[(kf, tf)], _ = run_bench(_controller(res.preset, res.params), b)
    limit = MISMATCH_SYNC_FACTOR * res.predicted["sync_rms"]
    for (kf, tf), rec in res.mismatch.items():
        if rec["diverged"] or not rec["sync_rms"] <= limit:
            what = f"diverges at t = {rec['t_diverged']:.3g} s" if rec["diverged"] else \
                (f"reaches sync rms {rec['sync_rms']:.3g} rad (> {MISMATCH_SYNC_FACTOR:g} x "
                 f"{res.predicted['sync_rms']:.3g})")
            raise Unservable(f"the {res.preset} design {what} on a motor with K x {kf:g}, tau x {tf:g} (delay "
                             f"{res.delay * res.dt:g} s): shorten the delay or identify the motor more closely")


def set_text(res: Result, name: str) -> str:
    """The .ssv of the retargeted controller: :func:`bilateral.project.parameter_sets.shipped` (Jacobi sample
    counting, as every shipped set) of the ``controller.*`` entries, by
    :func:`bilateral.project.parameter_sets.ssv_text`."""
    from bilateral.project import parameter_sets

    motors = ", ".join(f"{n} K = {K:.6g}, tau = {t:.6g} s" for n, (K, t) in zip(NAMES, res.motors))
    desc = (f"the {res.preset} preset retargeted by bilateral design to {motors}; delay {res.delay} samples, "
            f"noise {res.noise:g} rad" + (f", band {res.band[0]:g}-{res.band[1]:g} Hz" if res.band else "")
            + parameter_sets.JACOBI_NOTE)
    return parameter_sets.ssv_text(name, parameter_sets.shipped(res.controller), desc,
                                   origin="written by bilateral design")


def ssp_parameters(res: Result) -> dict:
    """The project's SSP running the retargeted set on its predicting bench: bench-B's signals (or the band's),
    the identified motors (continuous, K and tau per axis), the delay and the noise, and the set's
    ``controller.*`` entries, counted as the shipped sets count them (:func:`bilateral.project.parameter_sets.shipped`).
    ``bilateral simulate dist/bilateral-native.ssp --parameter-set`` takes it as a file; so does
    :func:`bilateral.build.loop.set_start_values` (the loop FMU's start-values file)."""
    from bilateral.project import parameter_sets

    b = res.bench or make_bench(res.motors, res.delay, res.noise, res.band, res.dt)
    p = {k: v for k, v in parameter_sets.parameters_for(parameter_sets.bench_spec(b)).items()
         if not k.startswith("controller.")}
    for name, (K, tau) in zip(NAMES, res.motors):
        p[f"{name}.K"], p[f"{name}.tau"] = K, tau
    p.update(res.controller)
    return parameter_sets.shipped(p)


def ssp_set_text(res: Result, name: str) -> str:
    """The .ssv of :func:`ssp_parameters`."""
    from bilateral.project import parameter_sets

    motors = ", ".join(f"{n} K = {K:.6g}, tau = {t:.6g} s" for n, (K, t) in zip(NAMES, res.motors))
    desc = (f"the {res.preset} preset retargeted by bilateral design on its predicting bench in the project's SSP: "
            f"{motors} (continuous), delay {res.delay} samples, noise {res.noise:g} rad" + parameter_sets.JACOBI_NOTE)
    return parameter_sets.ssv_text(name, ssp_parameters(res), desc, origin="written by bilateral design")


def summary(res: Result) -> str:
    lines = [f"{res.preset} preset for " + "; ".join(f"{n}: K = {K:.5g}, tau = {t:.4g} s"
                                                     for n, (K, t) in zip(NAMES, res.motors))
             + f"; delay {res.delay} samples, noise {res.noise:g} rad"]
    for n, d in zip(NAMES, res.rdobs):
        g = getattr(d, "gamma", float("nan"))
        lines.append(f"  {n}: RDOB gamma = {g:.4g} (gamma_opt {getattr(d, 'gamma_opt', float('nan')):.4g})")
    for label, rec in (("retargeted", res.predicted), ("shipped", res.shipped)):
        if rec:
            if rec["diverged"]:
                lines.append(f"  {label:>10} on the bench: diverges at t = {rec['t_diverged']:.3g} s")
            else:
                lines.append(f"  {label:>10} on the bench: sync rms {rec['sync_rms']:.4g} rad, tracking rms "
                             f"{rec['track_s_rms']:.4g} / {rec['track_i_rms']:.4g} rad")
    lines += [f"  note: {n}" for n in res.notes]
    lines += [f"  warning: {w}" for w in res.warnings]
    return "\n".join(lines)
