"""BilateralController FMU: the compound controller of Ren & Wang (2023), both axes.

A thin FMI face over :class:`bilateral.control.nsmp.CompoundController` --
the very class that ``bilateral evaluate`` and the unit tests run -- with one
disturbance observer per axis (:mod:`bilateral.control.observers`).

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
who changes ``a1_s ... b1_I`` must supply matching coefficients.

The file name is unique on purpose (pythonfmu imports the script by its
module name).
"""

try:  # must come first: see bilateral/fmi/boot.py
    import bilateral_fmu_boot
except ImportError:  # running outside an FMU
    pass
else:
    bilateral_fmu_boot.ensure_bilateral()

from bilateral.control import presets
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
    description = ("Bilateral sliding-mode predictive compound controller (NSMP + RDOB) of Ren & Wang (2023), "
                   "scan mirror (_s) and imaging detector (_I); sampled at dt")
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
        Var("structure", "parameter", "Enumeration", start=1, items=STRUCTURES, enum_type="Structure",
            description="1 = bilateral (eq. 33 coupling with gain beta), 2 = unilateral (beta ignored)"),
        Var("beta", "parameter", start=1.0, min=0.0, variability="tunable",
            description="bilateral coupling gain: each axis' error carries beta (partner - self) (eq. 33)"),
        Var("solve", "parameter", "Enumeration", start=1, items=SOLVES, enum_type="Solve",
            description="1 = joint 2x2 solve of both reaching laws, 2 = decentralised (partner's increment taken as 0)"),
        Var("predictor", "parameter", "Enumeration", start=1, items=PREDICTORS, enum_type="Predictor",
            description="1 = GPC j-step prediction over the delay (NSMP, eq. 22), 2 = none (NMRL baseline, eq. 61)"),
        Var("switching", "parameter", "Enumeration", start=1, items=SWITCHING, enum_type="Switching",
            description="switching function: 1 = fal as printed (eq. 56), 2 = saturation sat(s/rho), 3 = sgn"),
        Var("observer", "parameter", "Enumeration", start=1, items=OBSERVERS, enum_type="Observer",
            description="disturbance observer per axis: 1 = RDOB (H-inf), 2 = traditional DOB (printed Q_S), 3 = none"),
        Var("delay", "parameter", "Integer", start=10, min=0,
            description="total loop delay of the position measurement in samples = prediction horizon j (eq. 22)"),
        Var("encoder_delay", "parameter", "Integer", start=0, min=0,
            description="extra samples of delay on the encoder path added by the master (e.g. 1 under Jacobi "
                        "coupling); the observers delay their input history by as much"),
        Var("preview", "parameter", "Boolean", start=True,
            description="true: w(now+1) uses yr_next; false: both samples use yr (literal eq. 31-32)"),
        Var("dt", "parameter", start=0.002, min=0.0, min_exclusive=True, unit="s",
            description="sample period T; the communication step must equal it"),
        Var("divergence_bound", "parameter", start=1e6, min=0.0, min_exclusive=True,
            description="|u|, |u_f|, |s| or |y_hat| above this (or non-finite) means diverged"),
        *_axis_variables(),
        *(Var(f"dob_q_{part}_{i}", "parameter", start=coeffs[i],
              description=f"traditional DOB filter Q_S {part}erator/denominator coefficient of z^-{i} (printed)")
          for part, coeffs in (("num", PAPER_QS_NUM), ("den", PAPER_QS_DEN)) for i in range(4)),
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

    def setup(self):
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
        self._y = [0.0, 0.0]
        self._e = [0.0, 0.0]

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
        for name in names:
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
        """Synthesise the RDOB filters (H-infinity S/KS at gamma = 0.98) for the default axis models."""
        from bilateral.control.hinf import design_rdob

        start = {}
        for sfx, _, model, _, _ in AXES:
            design = design_rdob(model.a, model.b, dt=model.dt, gamma=0.98)
            for poly in RDOB_POLYS:
                coeffs = [float(x) for x in getattr(design, poly)]
                if len(coeffs) > FILTER_TAPS:
                    raise ValueError(f"RDOB {poly} has {len(coeffs)} coefficients, more than {FILTER_TAPS}")
                for i in range(FILTER_TAPS):
                    start[f"rdob_{poly}_{sfx}_{i}"] = coeffs[i] if i < len(coeffs) else 0.0
        return {"start": start}
