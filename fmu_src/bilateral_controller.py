"""BilateralController FMU: the compound controller of Ren & Wang (2023), both axes.

A thin FMI face over two controllers, selected by the structural (fixed)
Enumeration parameter ``preset``:

- ``preset = 1`` (paper, the default): :class:`bilateral.control.nsmp.CompoundController`
  -- the very class that ``bilateral evaluate`` and the unit tests run -- with
  one disturbance observer per axis (:mod:`bilateral.control.observers`);
- ``preset = 2`` (robust): :class:`bilateral.control.robust.RobustController`
  (docs/robust-mode.md), the class ``bilateral evaluate bench-*`` runs as the
  ``robust`` variant;
- ``preset = 3`` (adaptive): :class:`bilateral.control.adaptive.AdaptiveController`
  (docs/adaptive.md): the robust preset's parameters plus ``adaptive_*``.

Parameters (docs/robust-mode.md, "The robust preset in the FMU and the SSP"):
``dt``, ``delay``, ``encoder_delay``, ``beta`` and ``divergence_bound`` mean
the same in both presets and have the same default, so they are shared; the
paper's own knobs keep their names (descriptions start with "paper preset");
the robust mode's knobs are ``robust_*`` (descriptions start with "robust
preset").  FMI start values are static, so "the preset sets every default"
means: the defaults of the parameters a preset reads are that preset's
defaults.  Parameters of the other preset are ignored (a warning names any
that differ from their default).  Both inputs/outputs sets are the same; in
the robust preset ``y_hat`` is the Smith prediction and ``s`` = c E (eq. 35).

Sampled controller: the communication step must equal the parameter ``dt``
(2 ms); any other step is refused (fmi2Discard from doStep, with a log line
that says so).  It takes one sample per communication point:

- at the end of initialization (``exitInitializationMode``) from the inputs
  set then (the values at t0): its outputs are the control for [t0, t0 + h];
- in each ``doStep(t, h)`` from the inputs set before it: its outputs are the
  control for [t + h, t + 2h].

With Gauss-Seidel coupling and the controller stepped after the plants, the
inputs set before ``doStep(t, h)`` are the values at t + h, so every sample
sees the present; with Jacobi coupling they are the values at t, one sample
old (the master's ``CouplingOffset`` adds that sample to ``delay`` and
``encoder_delay``).  The diagnostic outputs (y_hat, s, d_hat) belong to the
same sample as u.  The outputs change only at these points, so they have no
direct feedthrough.

The RDOB filter coefficients are synthesised **at build time** by
``build_fmu.py`` (H-infinity S/KS, python-control + slycot, gamma = 0.98) and
become the start values of the ``rdob_*`` parameters; at run time the FMU
needs only Python and numpy.  They belong to the default axis models: a user
who changes ``a1_s ... b1_I`` must supply matching coefficients.  Likewise
the robust preset's band-designed RDOB (``robust_rdob_*``, order 9,
:func:`bilateral.control.robust.design_robust` at build time) belongs to
``robust_K_*``, ``robust_tau_*`` and ``dt``; the robust preset checks that
(Q = G KS) and refuses filters that do not match, naming them.

The file name is unique on purpose (pythonfmu imports the script by its
module name).
"""

try:  # must come first: see bilateral/fmi/boot.py
    import bilateral_fmu_boot
except ImportError:  # running outside an FMU
    pass
else:
    bilateral_fmu_boot.ensure_bilateral()

from bilateral.control import adaptive, presets, robust
from bilateral.control.nsmp import (
    DIVERGED,
    PREDICTORS,
    SOLVES,
    STRUCTURES,
    AxisConfig,
    AxisGains,
    CompoundController,
    ControllerConfig,
    NoObserver,
)
from bilateral.control.observers import DOB, PAPER_QS_DEN, PAPER_QS_NUM, RDOB
from bilateral.control.plant import DETECTOR, SCAN_MIRROR, DiscreteModel
from bilateral.control.reaching import SWITCHING
from dataclasses import replace

from pythonfmu.enums import Fmi2Status

from bilateral.fmi.face import FmuFace
from bilateral.fmi.variables import Var, declare

OBSERVERS = ("rdob", "dob", "none")
AXES = (("s", "scan_mirror", SCAN_MIRROR, presets.NSMP_SCAN_MIRROR, "scan mirror"),
        ("I", "detector", DETECTOR, presets.NSMP_DETECTOR, "imaging detector"))
FILTER_TAPS = 8
"""Coefficients per RDOB polynomial parameter block (order <= 7; unused taps are 0)."""
RDOB_POLYS = ("q_num", "q_den", "ks_num", "ks_den")

# name, min, max, min exclusive, max exclusive, description  (eq. numbers of the paper)
GAIN_RULES = (
    ("alpha", 0.0, 1.0, False, True, "softening factor of the reference trajectory (eq. 26)"),
    ("c", 0.0, None, True, False, "sliding-surface gain c (eq. 35)"),
    ("k1", 0.0, None, True, False, "exponential reaching gain k1 (eq. 37)"),
    ("k2", 0.0, None, False, False, "power reaching gain k2 (eq. 37)"),
    ("k3", 0.0, None, False, False, "double-power reaching gain k3 (eq. 37)"),
    ("alpha1", 0.0, 1.0, True, True, "power alpha1 of the k2 term, 0 < alpha1 < 1 (eq. 37)"),
    ("alpha2", 1.0, 2.0, False, True, "power alpha2 of the k3 term, 1 <= alpha2 < 2 (eq. 37)"),
    ("rho", 0.0, 1.0, True, True, "boundary layer rho of the switching function, 0 < rho < 1 (eq. 56)"),
)
GAINS = tuple(r[0] for r in GAIN_RULES)
RAD = dict(unit="rad")

PRESETS = ("paper", "robust", "adaptive")
PAPER, ROBUST, ADAPTIVE = 1, 2, 3
SHARED = robust.FMU_SHARED
"""Parameters both presets read (same meaning and default; a test checks the defaults)."""
ROBUST_DEFAULTS = robust.RobustParameters()

# robust-mode field: type, min, max, min exclusive, max exclusive, unit, description
ROBUST_RULES = {
    "K_s": ("Real", 0.0, None, True, False, None,
            "scan mirror nominal motor gain K of K/(s (tau s + 1)) (identify(eq. 57)); the Smith predictor's and "
            "reference model's integrator-exact model"),
    "tau_s": ("Real", 0.0, None, True, False, "s", "scan mirror nominal motor time constant tau (identify(eq. 57))"),
    "K_i": ("Real", 0.0, None, True, False, None, "imaging detector nominal motor gain K (identify(eq. 62))"),
    "tau_i": ("Real", 0.0, None, True, False, "s", "imaging detector nominal motor time constant tau (identify(eq. 62))"),
    "c": ("Real", 0.0, None, True, False, None, "sliding-surface gain, s_i = c E_i (eq. 35), both axes"),
    "k1": ("Real", 0.0, None, False, False, None,
           "linear reaching gain k1 (1/s), both axes: the tracking mode converges at k1, the sync mode at "
           "k1 (1 + 2 beta)"),
    "k2": ("Real", 0.0, None, False, False, None, "power reaching term k2 |s|^alpha1 sat(s/phi) (eq. 37), both axes"),
    "k3": ("Real", 0.0, None, False, False, None,
           "double-power reaching term k3 |s|^alpha2 sat(s/phi) (eq. 37), both axes"),
    "alpha1": ("Real", 0.0, 1.0, True, False, None, "power alpha1 of the k2 term, 0 < alpha1 <= 1"),
    "alpha2": ("Real", 1.0, None, False, False, None, "power alpha2 of the k3 term, alpha2 >= 1"),
    "phi": ("Real", 0.0, None, True, False, None, "boundary layer phi of sat(s/phi) in place of sgn/fal"),
    "horizon": ("Integer", 1, None, False, False, None,
                "samples ahead the reaching law is imposed with the correction held (1 inverts the B zero as "
                "eq. 39 does and needs beta = 0)"),
    "mismatch_pole": ("Real", 0.0, 1.0, False, True, None,
                      "pole of a low-pass on the Smith predictor's measured mismatch (0 = the classical Smith "
                      "predictor)"),
    "observer": ("Boolean", None, None, False, False, None,
                 "true: the band-designed RDOB per axis (robust_rdob_*); false: no disturbance observer"),
}
ROBUST_TUNABLE = ("beta",) + robust.TUNABLE_GAINS


def _robust_weights(sfx: str) -> str:
    p, a = ROBUST_DEFAULTS, sfx.lower()
    return (f"W_S order {getattr(p, 'ws_order_' + a)}, corner {getattr(p, 'ws_band_hz_' + a):g} Hz, "
            f"low-frequency gain 1/{getattr(p, 'ws_lf_' + a):g}, high-frequency 1/{getattr(p, 'ws_hf_' + a):g}, "
            f"W_KS {getattr(p, 'wks_' + a):g}, gamma {p.gamma_margin:g} x optimum")


def _robust_variables():
    out = []
    for field in robust.RUN_TIME_FIELDS:
        if field in SHARED:
            continue
        typ, lo, hi, lo_x, hi_x, unit, desc = ROBUST_RULES[field]
        start = getattr(ROBUST_DEFAULTS, field)
        start = bool(start) if typ == "Boolean" else int(start) if typ == "Integer" else float(start)
        out.append(Var(robust.fmu_name(field), "parameter", typ, start=start, min=lo, max=hi, min_exclusive=lo_x,
                       max_exclusive=hi_x, unit=unit,
                       variability="tunable" if field in robust.TUNABLE_GAINS else "fixed",
                       description=f"robust preset: {desc}"))
    for axis, (sfx, _, _, _, label) in enumerate(AXES):
        for poly in RDOB_POLYS:
            for i in range(robust.FMU_TAPS):
                out.append(Var(robust.fmu_filter_name(poly, axis, i), "parameter",
                               start=1.0 if poly.endswith("den") and i == 0 else 0.0,
                               description=f"robust preset: {label} band-designed RDOB filter "
                                           f"{'Q = GK/(1+GK)' if poly.startswith('q') else 'KS = K/(1+GK)'} "
                                           f"{'numerator' if poly.endswith('num') else 'denominator'}, coefficient "
                                           f"of z^-{i} (H-inf S/KS at build time on the default robust_K_{sfx}, "
                                           f"robust_tau_{sfx}: {_robust_weights(sfx)})"))
    return out


def _adaptive_variables():
    """preset = 3 (docs/adaptive.md): the robust preset's parameters plus these (appended: earlier value
    references unchanged).  Declared from adaptive.FMU_RULES; defaults = AdaptiveParameters()."""
    out = []
    defaults = adaptive.AdaptiveParameters()
    for field, (typ, lo, hi, lo_x, hi_x, unit, desc) in adaptive.FMU_RULES.items():
        out.append(Var(adaptive.fmu_name(field), "parameter", typ, start=float(getattr(defaults, field)), min=lo,
                       max=hi, min_exclusive=lo_x, max_exclusive=hi_x, unit=unit,
                       description=f"adaptive preset: {desc}"))
    for sfx, _, _, _, label in AXES:
        for poly in RDOB_POLYS:
            for i in range(adaptive.FMU_TAPS):
                out.append(Var(f"adaptive_rdob_{poly}_{sfx}_{i}", "parameter",
                               start=1.0 if poly.endswith("den") and i == 0 else 0.0,
                               description=f"adaptive preset: {label} low-noise RDOB Q_n "
                                           f"{'Q' if poly.startswith('q') else 'KS'} "
                                           f"{'numerator' if poly.endswith('num') else 'denominator'}, coefficient "
                                           f"of z^-{i} (H-inf S/KS at build time, design_adaptive)"))
    return out


def _paper(variables):
    """Mark the paper preset's own parameters (ignored in the robust preset)."""
    return [replace(v, description=f"paper preset: {v.description}") for v in variables]


def _axis_variables():
    out = []
    for sfx, _, model, gains, label in AXES:
        for name, lo, hi, lo_x, hi_x, desc in GAIN_RULES:
            out.append(Var(f"{name}_{sfx}", "parameter", start=getattr(gains, name), min=lo, max=hi,
                           min_exclusive=lo_x, max_exclusive=hi_x, variability="tunable",
                           description=f"{label}: {desc}"))
        for name, value in (("a1", model.a[1]), ("a2", model.a[2]), ("b0", model.b[0]), ("b1", model.b[1])):
            out.append(Var(f"{name}_{sfx}", "parameter", start=value,
                           description=f"{label} nominal model A = 1 + a1 z^-1 + a2 z^-2, B = b0 + b1 z^-1 "
                                       f"(eq. 4; default: the printed eq. {57 if sfx == 's' else 62})"))
        for poly in RDOB_POLYS:
            for i in range(FILTER_TAPS):
                out.append(Var(f"rdob_{poly}_{sfx}_{i}", "parameter", start=1.0 if poly.endswith("den") and i == 0 else 0.0,
                               description=f"{label} RDOB filter {'Q = GK/(1+GK)' if poly.startswith('q') else 'KS = K/(1+GK)'} "
                                           f"{'numerator' if poly.endswith('num') else 'denominator'}, "
                                           f"coefficient of z^-{i} (H-inf S/KS design at build time)"))
    return out


def _outputs():
    out = []
    for sfx, _, _, _, label in AXES:
        out += [
            Var(f"u_{sfx}", "output", description=f"{label}: compound control input u = u_f - d_hat (held over the step)"),
            Var(f"uf_{sfx}", "output", description=f"{label}: NSMP output u_f"),
            Var(f"d_hat_{sfx}", "output", description=f"{label}: disturbance estimate d_hat"),
            Var(f"y_hat_{sfx}", "output", description=f"{label}: predicted position at the current sample", **RAD),
            Var(f"s_{sfx}", "output", description=f"{label}: predicted sliding variable s (eq. 35)"),
        ]
    return out


class BilateralController(FmuFace):
    model_name = "BilateralController"
    description = ("Bilateral sliding-mode predictive compound controller of Ren & Wang (2023), scan mirror (_s) "
                   "and imaging detector (_I), sampled at dt. preset = 1: the paper's NSMP + RDOB (parameters "
                   "'paper preset'); preset = 2: the robust mode (Smith predictor, 2-step sliding-mode law, "
                   "band-designed RDOB; parameters robust_*). dt, delay, encoder_delay, beta, divergence_bound: "
                   "both presets, same defaults; the other preset's parameters are ignored")
    fixed_step_parameter = "dt"

    variables = declare(
        Var("yr", "input", start=0.0, description="position reference yr(t)", **RAD),
        Var("yr_next", "input", start=0.0, description="position reference one sample ahead, yr(t + dt) (preview)", **RAD),
        Var("y_s", "input", start=0.0, description="scan mirror position measurement, delayed by `delay` samples", **RAD),
        Var("y_I", "input", start=0.0, description="imaging detector position measurement, delayed by `delay` samples", **RAD),
        Var("enc_s", "input", start=0.0, description="scan mirror encoder (undelayed), read by its observer", **RAD),
        Var("enc_I", "input", start=0.0, description="imaging detector encoder (undelayed), read by its observer", **RAD),
        *_outputs(),
        Var("status", "output", "Integer", description="0 = running, 1 = diverged (the step that diverged returns fmi2Discard)"),
        *_paper([Var("structure", "parameter", "Enumeration", start=1, items=STRUCTURES, enum_type="Structure",
                     description="1 = bilateral (eq. 33 coupling with gain beta), 2 = unilateral (beta ignored)")]),
        Var("beta", "parameter", start=1.0, min=0.0, variability="tunable",
            description="both presets: bilateral coupling gain: each axis' error carries beta (partner - self) "
                        "(eq. 33)"),
        *_paper([
            Var("solve", "parameter", "Enumeration", start=1, items=SOLVES, enum_type="Solve",
                description="1 = joint 2x2 solve of both reaching laws, 2 = decentralised (partner's increment taken as 0)"),
            Var("predictor", "parameter", "Enumeration", start=1, items=PREDICTORS, enum_type="Predictor",
                description="1 = GPC j-step prediction over the delay (NSMP, eq. 22), 2 = none (NMRL baseline, eq. 61)"),
            Var("switching", "parameter", "Enumeration", start=1, items=SWITCHING, enum_type="Switching",
                description="switching function: 1 = fal as printed (eq. 56), 2 = saturation sat(s/rho), 3 = sgn"),
            Var("observer", "parameter", "Enumeration", start=1, items=OBSERVERS, enum_type="Observer",
                description="disturbance observer per axis: 1 = RDOB (H-inf), 2 = traditional DOB (printed Q_S), 3 = none"),
        ]),
        Var("delay", "parameter", "Integer", start=10, min=0,
            description="both presets: total loop delay of the position measurement in samples = prediction "
                        "horizon j (eq. 22) / Smith predictor delay"),
        Var("encoder_delay", "parameter", "Integer", start=0, min=0,
            description="both presets: extra samples of delay on the encoder path added by the master (e.g. 1 "
                        "under Jacobi coupling); the observers delay their input history by as much"),
        *_paper([Var("preview", "parameter", "Boolean", start=True,
                     description="true: w(now+1) uses yr_next; false: both samples use yr (literal eq. 31-32); "
                                 "the robust preset always uses yr_next")]),
        Var("dt", "parameter", start=0.002, min=0.0, min_exclusive=True, unit="s",
            description="both presets: sample period T; the communication step must equal it"),
        Var("divergence_bound", "parameter", start=1e6, min=0.0, min_exclusive=True,
            description="both presets: |u|, |u_f|, |s| or |y_hat| above this (or non-finite) means diverged"),
        *_paper(_axis_variables()),
        *_paper(Var(f"dob_q_{part}_{i}", "parameter", start=coeffs[i],
                    description=f"traditional DOB filter Q_S {part}erator/denominator coefficient of z^-{i} (printed)")
                for part, coeffs in (("num", PAPER_QS_NUM), ("den", PAPER_QS_DEN)) for i in range(4)),
        # appended after the paper's variables: their value references are unchanged
        Var("preset", "parameter", "Enumeration", start=PAPER, items=PRESETS, enum_type="Preset",
            description="structural: the controller, 1 = paper (NSMP + RDOB of Ren & Wang 2023: the 'paper preset' "
                        "parameters), 2 = robust (bilateral.control.robust: the robust_* parameters), 3 = adaptive "
                        "(bilateral.control.adaptive: robust_* and adaptive_*); all read "
                        "dt, delay, encoder_delay, beta, divergence_bound (same defaults)"),
        *_robust_variables(),
        *_adaptive_variables(),  # preset = 3 reads these and every robust_* parameter
    )

    # ------------------------------------------------------------------ model
    def _model(self, sfx: str) -> DiscreteModel:
        p = self.values
        return DiscreteModel(a=(1.0, p[f"a1_{sfx}"], p[f"a2_{sfx}"]), b=(p[f"b0_{sfx}"], p[f"b1_{sfx}"]), dt=p["dt"])

    def _gains(self, sfx: str) -> AxisGains:
        return AxisGains(**{g: self.values[f"{g}_{sfx}"] for g in GAINS})

    def _poly(self, name: str, sfx: str) -> list[float]:
        coeffs = [self.values[f"rdob_{name}_{sfx}_{i}"] for i in range(FILTER_TAPS)]
        while len(coeffs) > 1 and coeffs[-1] == 0.0:
            coeffs.pop()
        return coeffs

    def _observer(self, sfx: str, model: DiscreteModel):
        kind = OBSERVERS[self.values["observer"] - 1]
        if kind == "none":
            return NoObserver()
        if kind == "dob":
            p = self.values
            return DOB(model.a, model.b, [p[f"dob_q_num_{i}"] for i in range(4)], [p[f"dob_q_den_{i}"] for i in range(4)])
        q_den, ks_den = self._poly("q_den", sfx), self._poly("ks_den", sfx)
        for name, den in (("q_den", q_den), ("ks_den", ks_den)):
            if den[0] == 0.0:
                raise ValueError(f"rdob_{name}_{sfx}_0 must be non-zero (the RDOB filter denominator)")
        return RDOB(self._poly("ks_num", sfx), ks_den, self._poly("q_num", sfx), q_den)

    # ------------------------------------------------------------------ preset
    def _default(self, name: str):
        """The start value of a variable (the declaration's, or the build-time one)."""
        return self.build_info.get("start", {}).get(name, type(self).variables[name].start)

    def _ignored(self) -> tuple:
        """Names of the parameters the active preset does not read."""
        preset = self.values["preset"]
        if preset == ADAPTIVE:
            return PAPER_ONLY
        return ROBUST_ONLY + ADAPTIVE_ONLY if preset == PAPER else PAPER_ONLY + ADAPTIVE_ONLY

    def _warn_ignored(self, names) -> None:
        """One warning naming parameters of the other preset that differ from their default (once each)."""
        warned = self.__dict__.setdefault("_warned", set())
        v = self.values
        odd = [n for n in names if n not in warned and v[n] != self._default(n)]
        if odd:
            warned.update(odd)
            preset = PRESETS[v["preset"] - 1]
            self._log(Fmi2Status.warning,
                      f"ignored in the {preset} preset (parameters of the other preset): "
                      + ", ".join(f"{n} = {v[n]!r}" for n in odd))

    def setup(self):
        if self.values["preset"] == ADAPTIVE:
            self._warn_ignored(self._ignored())
            self.controller = adaptive.AdaptiveController(adaptive.design_from_fmu(self.values))
        elif self.values["preset"] == ROBUST:
            self._warn_ignored(self._ignored())
            # validates; ValueError names the FMU parameter
            self.controller = robust.RobustController(robust.design_from_fmu(self.values))
        else:
            self._warn_ignored(self._ignored())
            self._setup_paper()
        self._y = [0.0, 0.0]
        self._e = [0.0, 0.0]

    def _setup_paper(self):
        p = self.values
        axes, observers = [], []
        for sfx, name, _, _, _ in AXES:
            model = self._model(sfx)
            axes.append(AxisConfig(name, model, self._gains(sfx)))
            observers.append(self._observer(sfx, model))
        config = ControllerConfig(
            axes=tuple(axes),
            structure=STRUCTURES[p["structure"] - 1],
            beta=p["beta"],
            solve=SOLVES[p["solve"] - 1],
            predictor=PREDICTORS[p["predictor"] - 1],
            switching=SWITCHING[p["switching"] - 1],
            delay=p["delay"],
            dt=p["dt"],
            preview=bool(p["preview"]),
            divergence_bound=p["divergence_bound"],
            encoder_delay=p["encoder_delay"],
        )
        self.controller = CompoundController(config, observers)  # validates, ValueError names the parameter

    def start(self):
        self.values["status"] = 0
        self._sample(self.time)

    def step(self, t, h):
        self._sample(t + h)

    def _sample(self, t):
        v = self.values
        c = self.controller
        y, e = self._y, self._e
        y[0], y[1], e[0], e[1] = v["y_s"], v["y_I"], v["enc_s"], v["enc_I"]
        status = c.step(v["yr"], v["yr_next"], y, e)
        (v["u_s"], v["u_I"]), (v["uf_s"], v["uf_I"]) = c.u, c.uf
        (v["d_hat_s"], v["d_hat_I"]), (v["y_hat_s"], v["y_hat_I"]), (v["s_s"], v["s_I"]) = c.d_hat, c.y_hat, c.s
        if status == DIVERGED:
            v["status"] = 1
            raise ValueError(f"controller diverged at t = {t:.6g} s (u = {c.u}, s = {c.s}); status = 1")

    def retune(self, names):
        ignored = [n for n in names if n in self._ignored()]
        if ignored:
            self._warn_ignored(ignored)
        for name in sorted(set(names) - set(ignored)):
            if self.values["preset"] in (ROBUST, ADAPTIVE):
                field = robust.FMU_FIELDS.get(name)
                if field == "beta":
                    self.controller.set_beta(self.values[name], names=robust.FMU_NAMES)
                elif field in robust.TUNABLE_GAINS:
                    self.controller.set_gains(names=robust.FMU_NAMES, **{field: self.values[name]})
                else:
                    raise ValueError(f"{name} cannot be changed while running")
                continue
            if name == "beta":
                self.controller.set_beta(self.values["beta"])
                continue
            gain, _, sfx = name.rpartition("_")
            if gain not in GAINS or sfx not in ("s", "I"):
                raise ValueError(f"{name} cannot be changed while running")
            self.controller.set_gains(0 if sfx == "s" else 1, **{gain: self.values[name]})

    def get_state(self):
        return self.controller.get_state()

    def set_state(self, state):
        self.controller.set_state(state)

    @classmethod
    def build_hook(cls, ctx):
        """Synthesise the RDOB filters for the default axis models: the paper's (H-infinity S/KS at
        gamma = 0.98) and the robust preset's (band-designed, :func:`bilateral.control.robust.design_robust`)."""
        from bilateral.control.hinf import design_rdob

        decl = cls.variables
        robust_values = robust.fmu_parameters(robust.design_robust(ROBUST_DEFAULTS))
        for name, value in robust_values.items():  # every default of the robust preset is the robust mode's
            if not name.startswith("robust_rdob_") and decl[name].start != value:
                raise ValueError(f"{name}: FMU default {decl[name].start!r} != robust-mode default {value!r}")
        start = {n: v for n, v in robust_values.items() if n.startswith("robust_rdob_")}
        adaptive_values = adaptive.fmu_parameters(adaptive.design_adaptive())
        for name, value in adaptive_values.items():  # every default of the adaptive preset is the adaptive mode's
            if name.startswith(("adaptive_rdob_", "robust_rdob_")):
                start[name] = value  # robust_rdob_*: the same synthesis as above (cached)
            elif decl[name].start != value:
                raise ValueError(f"{name}: FMU default {decl[name].start!r} != adaptive-mode default {value!r}")
        for sfx, _, model, _, _ in AXES:
            design = design_rdob(model.a, model.b, dt=model.dt, gamma=0.98)
            for poly in RDOB_POLYS:
                coeffs = [float(x) for x in getattr(design, poly)]
                if len(coeffs) > FILTER_TAPS:
                    raise ValueError(f"RDOB {poly} has {len(coeffs)} coefficients, more than {FILTER_TAPS}")
                for i in range(FILTER_TAPS):
                    start[f"rdob_{poly}_{sfx}_{i}"] = coeffs[i] if i < len(coeffs) else 0.0
        return {"start": start}


_NAMES = [v.name for v in BilateralController.variables if v.causality == "parameter" and v.name != "preset"]
ROBUST_ONLY = tuple(n for n in _NAMES if n.startswith("robust_"))
"""Parameters only the robust preset reads (the adaptive preset reads them too)."""
ADAPTIVE_ONLY = tuple(n for n in _NAMES if n.startswith("adaptive_"))
"""Parameters only the adaptive preset reads."""
PAPER_ONLY = tuple(n for n in _NAMES if n not in SHARED and not n.startswith(("robust_", "adaptive_")))
"""Parameters only the paper preset reads."""
