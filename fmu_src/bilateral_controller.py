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
from bilateral.control.interface import DIVERGED
from bilateral.control.nsmp import CompoundController
from bilateral.fmi.controller.declarations import (adaptive_only, io_variables, paper_only, parameter_variables,
                                                   robust_only)
from bilateral.fmi.controller.fingerprints import check_designs
from bilateral.fmi.controller.from_fmu import adaptive_from_fmu, paper_from_fmu, robust_from_fmu
from bilateral.fmi.controller.names import ADAPTIVE, PAPER, PRESET, ROBUST, ROBUST_FIELDS, ROBUST_NAMES
from bilateral.fmi.controller.to_fmu import adaptive_fmu_parameters, paper_axis_fmu_parameters, robust_fmu_parameters
from bilateral.parameters.axes import SUFFIXES
from bilateral.parameters.paper import AXIS_GAINS

from pythonfmu.enums import Fmi2Status

from bilateral.fmi.face import FmuFace
from bilateral.fmi.variables import declare

class BilateralController(FmuFace):
    model_name = "BilateralController"
    description = ("Bilateral sliding-mode predictive compound controller of Ren & Wang (2023), scan mirror (_s) "
                   "and imaging detector (_I), sampled at dt. preset = 1: the paper's NSMP + RDOB (parameters "
                   "'paper preset'); preset = 2: the robust mode (Smith predictor, 2-step sliding-mode law, "
                   "band-designed RDOB; parameters robust_*). dt, delay, encoder_delay, beta, divergence_bound: "
                   "both presets, same defaults; the other preset's parameters are ignored")
    fixed_step_parameter = "dt"

    variables = declare(
        *io_variables(),  # the inputs and outputs (the native build reads the same list)
        *parameter_variables(),  # the three presets' parameters (the native build reads the same list)
    )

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
            preset = PRESET[v["preset"] - 1]
            self._log(Fmi2Status.warning,
                      f"ignored in the {preset} preset (parameters of the other preset): "
                      + ", ".join(f"{n} = {v[n]!r}" for n in odd))

    def setup(self):
        # validates; a ValueError names the FMU parameter
        self._warn_ignored(self._ignored())
        preset = self.values["preset"]
        if preset == ADAPTIVE:
            self.controller = adaptive.AdaptiveController(adaptive_from_fmu(self.values))
        elif preset == ROBUST:
            self.controller = robust.RobustController(robust_from_fmu(self.values))
        else:
            self.controller = CompoundController(*paper_from_fmu(self.values))
        check_designs(self.values)  # no silent mismatch of an observer and its design (docs/designs.md)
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
            u, s = ([row[k] for row in c.tripped] for k in (0, 4))  # as computed, not as held
            raise ValueError(f"controller diverged at t = {t:.6g} s (u = {u}, s = {s}); status = 1")

    def retune(self, names):
        ignored = [n for n in names if n in self._ignored()]
        if ignored:
            self._warn_ignored(ignored)
        for name in sorted(set(names) - set(ignored)):
            if self.values["preset"] in (ROBUST, ADAPTIVE):  # the adaptive preset's tunables are the robust ones
                field = ROBUST_FIELDS.get(name)
                if field == "beta":
                    self.controller.set_beta(self.values[name], names=ROBUST_NAMES)
                elif field in robust.TUNABLE_GAINS:
                    self.controller.set_gains(names=ROBUST_NAMES, **{field: self.values[name]})
                else:
                    raise ValueError(f"{name} cannot be changed while running")
                continue
            if name == "beta":
                self.controller.set_beta(self.values["beta"])
                continue
            gain, _, sfx = name.rpartition("_")
            if gain not in AXIS_GAINS or sfx not in SUFFIXES:
                raise ValueError(f"{name} cannot be changed while running")
            self.controller.set_gains(SUFFIXES.index(sfx), **{gain: self.values[name]})

    def get_state(self):
        return self.controller.get_state()

    def set_state(self, state):
        self.controller.set_state(state)

    @classmethod
    def build_hook(cls, ctx):
        """The RDOB filters for the default axis models, from the committed designs (docs/designs.md; no
        synthesis at build time): the paper's (H-infinity S/KS at gamma = 0.98), the robust preset's
        (band-designed, :func:`bilateral.control.robust.design_robust`) and the adaptive preset's low-noise
        Q_n (:func:`bilateral.control.adaptive.design_adaptive`)."""
        from bilateral.control.hinf import rdob_design
        from bilateral.control.plant import DETECTOR, SCAN_MIRROR

        decl = cls.variables
        robust_values = robust_fmu_parameters(robust.design_robust(robust.RobustParameters()))
        for name, value in robust_values.items():  # every default of the robust preset is the robust mode's
            if not name.startswith("robust_rdob_") and decl[name].start != value:
                raise ValueError(f"{name}: FMU default {decl[name].start!r} != robust-mode default {value!r}")
        start = {n: v for n, v in robust_values.items() if n.startswith("robust_rdob_")}
        adaptive_values = adaptive_fmu_parameters(adaptive.design_adaptive())
        for name, value in adaptive_values.items():  # every default of the adaptive preset is the adaptive mode's
            if name.startswith(("adaptive_rdob_", "robust_rdob_")):
                start[name] = value  # robust_rdob_*: the same synthesis as above (cached)
            elif decl[name].start != value:
                raise ValueError(f"{name}: FMU default {decl[name].start!r} != adaptive-mode default {value!r}")
        for axis, gains in enumerate((presets.NSMP_SCAN_MIRROR, presets.NSMP_DETECTOR)):
            model = (SCAN_MIRROR, DETECTOR)[axis]
            design = rdob_design(model.a, model.b, dt=model.dt, gamma=0.98)
            start.update((n, v) for n, v in paper_axis_fmu_parameters(axis, gains, model, design).items()
                         if n.startswith("rdob_"))
        return {"start": start}


ROBUST_ONLY = robust_only(BilateralController.variables)
"""The robust preset's own parameters (the adaptive preset reads them too)."""
ADAPTIVE_ONLY = adaptive_only(BilateralController.variables)
"""Parameters only the adaptive preset reads."""
PAPER_ONLY = paper_only(BilateralController.variables)
"""Parameters only the paper preset reads."""
