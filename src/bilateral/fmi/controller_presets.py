"""The BilateralController FMU's three presets: their FMU parameters and the mapping to the controllers.

One way for every preset (``fmu_src/bilateral_controller.py`` is the face):

- ``io_variables()`` / ``parameter_variables()``: the FMU's inputs and outputs and every parameter, in
  value-reference order -- the list the face declares and the native build generates its C from
  (:mod:`bilateral.build.controller_config`);

- ``paper_variables()`` / ``robust_variables()`` / ``adaptive_variables()``: the presets' parameters
  as FMU variables, built from the declarations (:mod:`bilateral.parameters.paper`,
  :mod:`bilateral.parameters.robust`, :mod:`bilateral.parameters.adaptive`);
- ``paper_from_fmu(values)`` / ``robust_from_fmu(values)`` / ``adaptive_from_fmu(values)``: RUN TIME,
  the controller's configuration from the FMU's values, validated (a ValueError names the FMU parameter);
- ``paper_axis_fmu_parameters(...)`` / ``robust_fmu_parameters(design)`` /
  ``adaptive_fmu_parameters(design)``: DESIGN TIME, ``{FMU parameter name: value}`` for a
  configuration (the build's start values, the ``.ssv`` sets), each observer block with its design record;
- :data:`DESIGN_BLOCKS`, :func:`check_designs`: no silent mismatch -- an observer block run with another
  K, tau, nominal model or dt than it was designed for, or mixed with another design, is refused at set-up
  (docs/designs.md, "Which design a set carries").

FMU naming: an axis' own parameters carry the suffix ``_s`` (scan mirror) or ``_I`` (imaging
detector); the robust preset's are ``robust_<field>``; the adaptive preset reads every robust
parameter plus its own ``adaptive_<field>``; the parameters all presets read
(:data:`bilateral.parameters.sampled.SAMPLED`) keep their plain names.
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass

from bilateral.fmi.variables import Var, from_param
from bilateral.parameters import adaptive as A
from bilateral.parameters import paper as P
from bilateral.parameters import robust as R
from bilateral.parameters.axes import AXES, SUFFIXES, axis_name
from bilateral.parameters.motor import PRINTED_MODELS
from bilateral.parameters.sampled import SAMPLED

PRESET = ("paper", "robust", "adaptive")
PAPER, ROBUST, ADAPTIVE = 1, 2, 3
SHARED = SAMPLED.names
"""Parameters every preset reads (same name, meaning and default)."""
RDOB_POLYS = ("q_num", "q_den", "ks_num", "ks_den")
PAPER_TAPS = 8
"""Coefficients per RDOB polynomial parameter block of the paper preset (order <= 7; unused taps are 0)."""
ROBUST_TAPS = 12
"""Coefficients per RDOB polynomial block of the robust preset (order <= 11; the default design has order 9)."""
ADAPTIVE_TAPS = 8
"""Coefficients per low-noise RDOB (Q_n) polynomial block of the adaptive preset (order <= 7; the default design
has order 5)."""
DOB_TAPS = len(P.PRINTED_QS_NUM)

_PAPER_ORDER = ("structure", "beta", "solve", "predictor", "switching", "observer", "delay", "encoder_delay",
                "preview", "dt", "divergence_bound")
"""The paper preset's options in value-reference order (kept: new parameters are appended)."""
_ENUM_TYPES = {"structure": "Structure", "solve": "Solve", "predictor": "Predictor", "switching": "Switching",
               "observer": "Observer"}


def enum_value(param, item: str) -> int:
    """The FMU value (1..n) of an Enumeration item."""
    return param.items.index(item) + 1


def _filter_text(poly: str) -> str:
    return (f"{'Q = GK/(1+GK)' if poly.startswith('q') else 'KS = K/(1+GK)'} "
            f"{'numerator' if poly.endswith('num') else 'denominator'}")


def _unit_start(poly: str, k: int) -> float:
    """A filter block's neutral start value: the polynomial 1 for denominators, 0 for numerators."""
    return 1.0 if poly.endswith("den") and k == 0 else 0.0


# -- paper preset ---------------------------------------------------------------------------------
def paper_name(param: str, axis: int) -> str:
    return axis_name(param, axis)


def paper_filter_name(poly: str, axis: int, k: int) -> str:
    return f"rdob_{poly}_{SUFFIXES[axis]}_{k}"


def _paper_option(name: str) -> Var:
    if name in SHARED:
        return from_param(SAMPLED[name], description=f"both presets: {SAMPLED[name].text()}")
    p = P.OPTIONS[name]
    return from_param(p, description=f"paper preset: {p.text()}", enum_type=_ENUM_TYPES.get(name))


def paper_variables(axis_gains) -> list:
    """The paper preset's parameters; ``axis_gains`` the default gains per axis (the printed presets)."""
    out = [_paper_option(n) for n in _PAPER_ORDER]
    for axis, name, label, eq in ((ax.index, ax.name, ax.label, ax.equation) for ax in AXES):
        for p in P.AXIS_GAINS:
            out.append(from_param(p, name=paper_name(p.name, axis), start=getattr(axis_gains[axis], p.name),
                                  description=f"paper preset: {label}: {p.text()}"))
        a, b = PRINTED_MODELS[name]
        for p, value in zip(P.NOMINAL_MODEL, (a[1], a[2], b[0], b[1])):
            out.append(from_param(p, name=paper_name(p.name, axis), start=value,
                                  description=f"paper preset: {label} {p.description} ({p.equation}; default: the "
                                              f"printed eq. {eq})"))
        for poly in RDOB_POLYS:
            for k in range(PAPER_TAPS):
                out.append(Var(paper_filter_name(poly, axis, k), "parameter", start=_unit_start(poly, k),
                               description=f"paper preset: {label} RDOB filter {_filter_text(poly)}, coefficient "
                                           f"of z^-{k} (H-inf S/KS, committed design: docs/designs.md)"))
    for part, coeffs in (("num", P.PRINTED_QS_NUM), ("den", P.PRINTED_QS_DEN)):
        for k in range(DOB_TAPS):
            out.append(Var(f"dob_q_{part}_{k}", "parameter", start=coeffs[k],
                           description=f"paper preset: traditional DOB filter Q_S "
                                       f"{'numerator' if part == 'num' else 'denominator'} coefficient of z^-{k} "
                                       f"(printed)"))
    return out


def _trimmed(coeffs) -> list:
    coeffs = list(coeffs)
    while len(coeffs) > 1 and coeffs[-1] == 0.0:
        coeffs.pop()
    return coeffs


def paper_from_fmu(values):
    """RUN TIME: ``(ControllerConfig, observers)`` of the paper preset from the FMU's values."""
    from bilateral.control.nsmp import AxisConfig, AxisGains, ControllerConfig
    from bilateral.control.observers import DOB, RDOB, NoObserver
    from bilateral.control.plant import DiscreteModel

    v = values
    kind = P.OBSERVER.items[v["observer"] - 1]
    axes, observers = [], []
    for axis, name in enumerate(ax.name for ax in AXES):
        model = DiscreteModel(a=(1.0, v[paper_name("a1", axis)], v[paper_name("a2", axis)]),
                              b=(v[paper_name("b0", axis)], v[paper_name("b1", axis)]), dt=v["dt"])
        axes.append(AxisConfig(name, model, AxisGains(**{g: v[paper_name(g, axis)] for g in P.AXIS_GAINS.names})))
        if kind == "none":
            observers.append(NoObserver())
        elif kind == "dob":
            observers.append(DOB(model.a, model.b, [v[f"dob_q_num_{k}"] for k in range(DOB_TAPS)],
                                 [v[f"dob_q_den_{k}"] for k in range(DOB_TAPS)]))
        else:
            poly = {p: _trimmed(v[paper_filter_name(p, axis, k)] for k in range(PAPER_TAPS)) for p in RDOB_POLYS}
            for p in ("q_den", "ks_den"):
                if poly[p][0] == 0.0:
                    raise ValueError(f"{paper_filter_name(p, axis, 0)} must be non-zero (the RDOB filter "
                                     f"denominator)")
            observers.append(RDOB(poly["ks_num"], poly["ks_den"], poly["q_num"], poly["q_den"]))
    options = {n: (P.CONTROLLER[n].items[v[n] - 1] if P.CONTROLLER[n].items else v[n])
               for n in P.CONTROLLER.names}
    options["preview"] = bool(options["preview"])
    return ControllerConfig(axes=tuple(axes), **options), observers


def paper_axis_fmu_parameters(axis: int, gains, model, rdob=None) -> dict:
    """DESIGN TIME: ``{FMU name: value}`` of one axis of the paper preset: its gains, nominal model and
    (``rdob``: an object with ``q_num, q_den, ks_num, ks_den``) RDOB filters padded to :data:`PAPER_TAPS`."""
    out = {paper_name(g, axis): getattr(gains, g) for g in P.AXIS_GAINS.names}
    out.update(zip((paper_name(n, axis) for n in P.NOMINAL_MODEL.names), (model.a[1], model.a[2], *model.b)))
    if rdob is not None:
        for poly in RDOB_POLYS:
            coeffs = [float(x) for x in getattr(rdob, poly)]
            if len(coeffs) > PAPER_TAPS:
                raise ValueError(f"RDOB {poly} has {len(coeffs)} coefficients, more than {PAPER_TAPS}")
            for k in range(PAPER_TAPS):
                out[paper_filter_name(poly, axis, k)] = coeffs[k] if k < len(coeffs) else 0.0
        out.update(design_record(blocks_of("paper", axis)[0], (model.a[1], model.a[2], *model.b, model.dt), out))
    return out


# -- robust preset --------------------------------------------------------------------------------
def robust_name(field: str) -> str:
    """FMU parameter name of a run-time field: shared ones as they are, the others ``robust_<field>``."""
    return field if field in SHARED else "robust_" + field


def robust_filter_name(poly: str, axis: int, k) -> str:
    """FMU parameter name of coefficient ``k`` (of z^-k) of one RDOB polynomial of one axis (0 = scan mirror);
    ``k`` None: the block."""
    return f"robust_rdob_{poly}_{SUFFIXES[axis]}" + ("" if k is None else f"_{k}")


ROBUST_NAMES = {f: robust_name(f) for f in R.RUN_TIME}
ROBUST_FIELDS = {v: k for k, v in ROBUST_NAMES.items()}


def _robust_weights(defaults, a: str) -> str:
    d = defaults
    return (f"W_S order {d['ws_order_' + a]}, corner {d['ws_band_hz_' + a]:g} Hz, low-frequency gain "
            f"1/{d['ws_lf_' + a]:g}, high-frequency 1/{d['ws_hf_' + a]:g}, W_KS {d['wks_' + a]:g}, "
            f"{_committed_gamma(a)}")


def _committed_gamma(a: str) -> str:
    """The gamma of the committed default design of axis ``a`` against the design rule's (docs/designs.md)."""
    from bilateral import designs
    from bilateral.control.robust import RobustParameters, axis_rdob

    p = RobustParameters()
    rule = f"design rule gamma {p.gamma_margin:g} x optimum"
    try:
        with designs.committed_only():
            d = axis_rdob(p, SUFFIXES.index(a))
    except designs.DesignMissing:
        return rule
    return f"gamma {d.gamma:.4g} = {d.gamma / d.gamma_opt:.3g} x optimum {d.gamma_opt:.4g} ({rule})"


def robust_variables() -> list:
    """The robust preset's own parameters (the shared ones are the paper preset's variables)."""
    out = [from_param(R.ROBUST[f], name=robust_name(f), description=f"robust preset: {R.ROBUST[f].text()}")
           for f in R.RUN_TIME if f not in SHARED]
    defaults = R.ROBUST.defaults()
    for axis, sfx, label in ((ax.index, ax.suffix, ax.label) for ax in AXES):
        for poly in RDOB_POLYS:
            for k in range(ROBUST_TAPS):
                out.append(Var(robust_filter_name(poly, axis, k), "parameter", start=_unit_start(poly, k),
                               description=f"robust preset: {label} band-designed RDOB filter {_filter_text(poly)}, "
                                           f"coefficient of z^-{k} (H-inf S/KS, committed design for the default "
                                           f"robust_K_{sfx}, robust_tau_{sfx}: {_robust_weights(defaults, sfx)})"))
    return out


def _fmu_value(param, value):
    return bool(value) if param.type == "Boolean" else int(value) if param.type == "Integer" else float(value)


def robust_fmu_parameters(design) -> dict:
    """DESIGN TIME: ``{FMU parameter name: value}`` of everything the FMU's robust preset reads -- the
    run-time fields of ``design.params`` (a :class:`bilateral.control.robust.RobustDesign`) and the
    synthesised RDOB filters, padded with zeros to :data:`ROBUST_TAPS`.  Two-axis designs only."""
    p = design.params
    if len(design.q_num) != 2:
        raise ValueError("the FMU runs both axes: design with n_axes = 2")
    out = {ROBUST_NAMES[f]: _fmu_value(R.ROBUST[f], getattr(p, f)) for f in R.RUN_TIME}
    out.update(_filters_to_fmu({poly: getattr(design, poly) for poly in RDOB_POLYS}, robust_filter_name,
                               ROBUST_TAPS, "RDOB"))
    return _with_designs(out, "robust", p)


def _with_designs(out: dict, preset: str, robust_params) -> dict:
    """``out`` with the design records of ``preset``'s blocks, designed for ``robust_params``' motors and dt."""
    for b in blocks_of(preset):
        K, tau = (getattr(robust_params, axis_name(n, b.axis)) for n in ("K", "tau"))
        out.update(design_record(b, (K, tau, robust_params.dt), out))
    return out


def _filters_to_fmu(filters: dict, name, taps: int, label: str) -> dict:
    """``{name(poly, axis, k): coefficient}`` of ``filters`` (``{poly: per-axis coefficient lists}``), padded
    with zeros to ``taps``; a ValueError when a polynomial has more coefficients than that."""
    out = {}
    for axis in range(2):
        for poly, per_axis in filters.items():
            coeffs = [float(x) for x in per_axis[axis]]
            if len(coeffs) > taps:
                raise ValueError(f"{label} {poly} of axis {SUFFIXES[axis]} has {len(coeffs)} coefficients, "
                                 f"more than the FMU's {taps}")
            for k in range(taps):
                out[name(poly, axis, k)] = coeffs[k] if k < len(coeffs) else 0.0
    return out


def _filters_from_fmu(values, params, name, taps: int, check: bool, synthesise: str, preset: str) -> dict:
    """``{poly: (axis 0 coefficients, axis 1 coefficients)}`` of one RDOB parameter block, trailing zeros
    dropped; ``check``: per axis :func:`check_designed_for` (``preset``'s block) and
    :func:`bilateral.control.robust.check_filters` (the filters belong to ``robust_K_*``, ``robust_tau_*``
    and ``dt``), ``name(poly, axis, k)`` naming the coefficients."""
    from bilateral.control.robust import check_filters

    filt = {poly: [] for poly in RDOB_POLYS}
    for axis in range(len(SUFFIXES)):
        for poly in RDOB_POLYS:
            filt[poly].append(tuple(_trimmed(float(values[name(poly, axis, k)]) for k in range(taps))))
        if check:
            check_designed_for(values, blocks_of(preset, axis)[0])
            K, tau = axis_name("K", axis), axis_name("tau", axis)
            check_filters(params, axis, *(filt[poly][axis] for poly in RDOB_POLYS),
                          coefficient=lambda poly, k, _a=axis: name(poly, _a, k),
                          model=f"{ROBUST_NAMES[K]}, {ROBUST_NAMES[tau]}, dt", synthesise=synthesise)
    return {poly: tuple(c) for poly, c in filt.items()}


def robust_from_fmu(values):
    """RUN TIME (the FMU's setup): the inverse of :func:`robust_fmu_parameters`, a
    :class:`bilateral.control.robust.RobustDesign`.

    Validates with the FMU's names: the parameter ranges, then -- with the observer on -- per axis
    :func:`bilateral.control.robust.check_filters` (the filters belong to ``robust_K_*``,
    ``robust_tau_*`` and ``dt``).  No synthesis; the design-time fields keep their defaults.
    """
    from bilateral.control.robust import RobustDesign, RobustParameters

    p = RobustParameters(**{f: _fmu_value(R.ROBUST[f], values[ROBUST_NAMES[f]]) for f in R.RUN_TIME})
    p.validate(names=ROBUST_NAMES)
    filt = _filters_from_fmu(values, p, robust_filter_name, ROBUST_TAPS, p.observer,
                             "bilateral.fmi.controller_presets.robust_fmu_parameters(design_robust(RobustParameters(...)))",
                             "robust")
    return RobustDesign(params=p, **filt)


# -- adaptive preset ------------------------------------------------------------------------------
def adaptive_name(field: str) -> str:
    """FMU parameter name of one of the adaptive mode's own run-time fields."""
    return "adaptive_" + field


def adaptive_filter_name(poly: str, axis: int, k) -> str:
    """FMU parameter name of coefficient ``k`` (of z^-k) of one low-noise RDOB (Q_n) polynomial of one axis;
    ``k`` None: the block."""
    return f"adaptive_rdob_{poly}_{SUFFIXES[axis]}" + ("" if k is None else f"_{k}")


ADAPTIVE_NAMES = {**ROBUST_NAMES, **{f: adaptive_name(f) for f in A.RUN_TIME}}
"""Every run-time field the adaptive preset reads (the robust ones and its own) -> its FMU name."""
_NARROW = dict(q_num="n_num", q_den="n_den", ks_num="nks_num", ks_den="nks_den")
"""RDOB polynomial -> the :class:`bilateral.control.adaptive.AdaptiveDesign` field of Q_n's."""


def adaptive_variables() -> list:
    """The adaptive preset's own parameters (it also reads every robust preset's and the shared ones)."""
    out = [from_param(A.ADAPTIVE[f], name=adaptive_name(f), description=f"adaptive preset: {A.ADAPTIVE[f].text()}")
           for f in A.RUN_TIME]
    for axis, label in ((ax.index, ax.label) for ax in AXES):
        for poly in RDOB_POLYS:
            for k in range(ADAPTIVE_TAPS):
                out.append(Var(adaptive_filter_name(poly, axis, k), "parameter", start=_unit_start(poly, k),
                               description=f"adaptive preset: {label} low-noise RDOB Q_n "
                                           f"{'Q' if poly.startswith('q') else 'KS'} "
                                           f"{'numerator' if poly.endswith('num') else 'denominator'}, coefficient "
                                           f"of z^-{k} (H-inf S/KS, committed design_adaptive: docs/designs.md)"))
    return out


def adaptive_fmu_parameters(design) -> dict:
    """DESIGN TIME: ``{FMU parameter name: value}`` of everything the adaptive preset reads (``design``: a
    :class:`bilateral.control.adaptive.AdaptiveDesign`): the robust preset's (:func:`robust_fmu_parameters`,
    the outer loop and the broadband RDOB Q_w), the adaptive_* fields and Q_n's filters, padded with zeros
    to :data:`ADAPTIVE_TAPS`."""
    out = robust_fmu_parameters(design.robust)
    p = design.params
    out.update((adaptive_name(f), _fmu_value(A.ADAPTIVE[f], getattr(p, f))) for f in A.RUN_TIME)
    out.update(_filters_to_fmu({poly: getattr(design, attr) for poly, attr in _NARROW.items()},
                               adaptive_filter_name, ADAPTIVE_TAPS, "low-noise RDOB"))
    return _with_designs(out, "adaptive", design.robust.params)


def adaptive_from_fmu(values):
    """RUN TIME (the FMU's setup): the inverse of :func:`adaptive_fmu_parameters`, a
    :class:`bilateral.control.adaptive.AdaptiveDesign`.

    The robust part as :func:`robust_from_fmu` does it; the adaptive_* fields validated with the FMU's
    names; with the observer on, Q_n passes the very checks of the robust RDOB (Q = G KS on the nominal
    model, strictly proper Q, stable filters).  No synthesis; the design-time fields keep their defaults.
    """
    from bilateral.control.adaptive import AdaptiveDesign, AdaptiveParameters

    rd = robust_from_fmu(values)
    p = AdaptiveParameters(robust=rd.params,
                           **{f: _fmu_value(A.ADAPTIVE[f], values[adaptive_name(f)]) for f in A.RUN_TIME})
    p.validate(names=ADAPTIVE_NAMES)
    filt = _filters_from_fmu(values, rd.params, adaptive_filter_name, ADAPTIVE_TAPS, rd.params.observer,
                             "bilateral.fmi.controller_presets.adaptive_fmu_parameters(design_adaptive(...))",
                             "adaptive")
    return AdaptiveDesign(params=p, robust=rd, **{attr: filt[poly] for poly, attr in _NARROW.items()})


_RAD = dict(unit="rad")


def _outputs():
    out = []
    for sfx, label in ((ax.suffix, ax.label) for ax in AXES):
        out += [
            Var(f"u_{sfx}", "output", description=f"{label}: compound control input u = u_f - d_hat (held over the step)"),
            Var(f"uf_{sfx}", "output", description=f"{label}: NSMP output u_f"),
            Var(f"d_hat_{sfx}", "output", description=f"{label}: disturbance estimate d_hat"),
            Var(f"y_hat_{sfx}", "output", description=f"{label}: predicted position at the current sample", **_RAD),
            Var(f"s_{sfx}", "output", description=f"{label}: predicted sliding variable s (eq. 35)"),
        ]
    return out


def io_variables() -> tuple:
    """The BilateralController FMU's inputs and outputs, in value-reference order (before its parameters,
    :func:`parameter_variables`); the native build generates ``blc_Inputs`` and ``blc_Outputs`` from them."""
    return (
        Var("yr", "input", start=0.0, description="position reference yr(t)", **_RAD),
        Var("yr_next", "input", start=0.0, description="position reference one sample ahead, yr(t + dt) (preview)", **_RAD),
        Var("y_s", "input", start=0.0, description="scan mirror position measurement, delayed by `delay` samples", **_RAD),
        Var("y_I", "input", start=0.0, description="imaging detector position measurement, delayed by `delay` samples", **_RAD),
        Var("enc_s", "input", start=0.0, description="scan mirror encoder (undelayed), read by its observer", **_RAD),
        Var("enc_I", "input", start=0.0, description="imaging detector encoder (undelayed), read by its observer", **_RAD),
        *_outputs(),
        Var("status", "output", "Integer", description="0 = running, 1 = diverged (the step that diverged returns fmi2Discard)"),
    )


@functools.lru_cache(maxsize=None)
def parameter_variables() -> tuple:
    """Every parameter of the BilateralController FMU, in value-reference order (after its inputs and
    outputs): the paper preset's, ``preset``, the robust and adaptive presets' own and the design records.
    The pythonfmu face declares them and the native build generates the C config from the same list
    (:mod:`bilateral.build.controller_config`)."""
    from bilateral.control import presets

    return (
        *paper_variables((presets.NSMP_SCAN_MIRROR, presets.NSMP_DETECTOR)),
        # appended after the paper's variables: their value references are unchanged
        Var("preset", "parameter", "Enumeration", start=PAPER, items=PRESET, enum_type="Preset",
            description="structural: the controller, 1 = paper (NSMP + RDOB of Ren & Wang 2023: the 'paper preset' "
                        "parameters), 2 = robust (bilateral.control.robust: the robust_* parameters), 3 = adaptive "
                        "(bilateral.control.adaptive: robust_* and adaptive_*); all read "
                        "dt, delay, encoder_delay, beta, divergence_bound (same defaults)"),
        *robust_variables(),
        *adaptive_variables(),  # preset = 3 reads these and every robust_* parameter
        *design_variables(),  # what each observer was designed for, and its fingerprint (docs/designs.md)
    )


def paper_only(variables) -> tuple:
    """Names of the parameters only the paper preset reads."""
    return tuple(v.name for v in variables if v.causality == "parameter" and v.name != "preset"
                 and v.name not in SHARED and not v.name.startswith(("robust_", "adaptive_")))


def robust_only(variables) -> tuple:
    """Names of the robust preset's own parameters (the adaptive preset reads them too)."""
    return tuple(v.name for v in variables if v.causality == "parameter" and v.name.startswith("robust_"))


def adaptive_only(variables) -> tuple:
    """Names of the parameters only the adaptive preset reads."""
    return tuple(v.name for v in variables if v.causality == "parameter" and v.name.startswith("adaptive_"))



# -- the declared ranges the native algorithm checks ----------------------------------------------
def range_groups() -> dict:
    """DESIGN TIME: ``{group: [(FMU name, FMU name, Param)]}``, each group in the order the Python edition
    checks it (the native edition's ``BilateralController_ranges.h``, :func:`bilateral.build.cgen.ranges_header`):
    ``PAPER`` (ControllerConfig.validate), ``GAINS_<suffix>`` per axis (AxisGains.validate), ``ROBUST``
    (RobustParameters.validate, run-time fields), ``ADAPTIVE`` (AdaptiveParameters.validate, own fields)."""
    groups = {"PAPER": [(n, n, P.CONTROLLER[n]) for n in P.CONTROLLER.names]}
    for axis, sfx in enumerate(SUFFIXES):
        groups[f"GAINS_{sfx}"] = [(paper_name(g, axis), paper_name(g, axis), P.AXIS_GAINS[g])
                                  for g in P.AXIS_GAINS.names]
    groups["ROBUST"] = [(ROBUST_NAMES[f], ROBUST_NAMES[f], R.ROBUST[f]) for f in R.RUN_TIME]
    groups["ADAPTIVE"] = [(adaptive_name(f), adaptive_name(f), A.ADAPTIVE[f]) for f in A.RUN_TIME]
    return groups


# -- design fingerprints: no silent mismatch (docs/designs.md, "Which design a set carries") -----------
@dataclass(frozen=True)
class DesignBlock:
    """One axis' observer coefficients of one preset, the design that made them and their fingerprint.

    ``inputs``: ``(run-time parameter, design parameter)`` pairs -- the FMU parameter the observer is run
    with and the one recording the value the coefficients were designed for (equal bit for bit, or the
    controller refuses); ``coefficients`` the filter block; ``fingerprint`` the Integer parameter holding
    :func:`fingerprint` over the design parameters and the coefficients, in that order."""

    preset: str
    axis: int
    prefix: str  # of the coefficient names, e.g. "robust_rdob_"
    inputs: tuple
    coefficients: tuple
    fingerprint: str

    @property
    def hashed(self) -> tuple:
        """The parameters the fingerprint covers, in the order it covers them."""
        return (*(d for _, d in self.inputs), *self.coefficients)

    @property
    def block(self) -> str:
        """The coefficients' names as the messages give them: ``robust_rdob_*_s``."""
        return f"{self.prefix}*_{SUFFIXES[self.axis]}"


def _design_block(preset: str, axis: int, prefix: str, runtime: tuple, design: tuple, name, taps: int):
    sfx = SUFFIXES[axis]
    return DesignBlock(preset, axis, prefix,
                       tuple((r, f"{prefix}design_{d}_{sfx}") for r, d in zip(runtime, design)),
                       tuple(name(poly, axis, k) for poly in RDOB_POLYS for k in range(taps)),
                       f"{prefix}fingerprint_{sfx}")


def _motor_inputs(axis: int) -> tuple:
    return (ROBUST_NAMES[axis_name("K", axis)], ROBUST_NAMES[axis_name("tau", axis)], "dt")


DESIGN_BLOCKS = (
    *(_design_block("paper", ax.index, "rdob_", (*(paper_name(n, ax.index) for n in P.NOMINAL_MODEL.names), "dt"),
                    (*P.NOMINAL_MODEL.names, "dt"), paper_filter_name, PAPER_TAPS) for ax in AXES),
    *(_design_block("robust", ax.index, "robust_rdob_", _motor_inputs(ax.index), ("K", "tau", "dt"),
                    robust_filter_name, ROBUST_TAPS) for ax in AXES),
    *(_design_block("adaptive", ax.index, "adaptive_rdob_", _motor_inputs(ax.index), ("K", "tau", "dt"),
                    adaptive_filter_name, ADAPTIVE_TAPS) for ax in AXES),
)
"""Per preset and axis, what a set must carry for its observer: the paper preset's RDOB (designed for the
nominal model ``a1 ... b1`` and ``dt``: :func:`bilateral.control.hinf.rdob_design`), the robust preset's
band RDOB and the adaptive preset's low-noise Q_n (both designed for ``robust_K``, ``robust_tau``, ``dt``).
The design's other inputs (weights, gamma) are not FMU parameters: the coefficients carry them."""
DESIGN_PARAMETERS = tuple(n for b in DESIGN_BLOCKS for n in (*(d for _, d in b.inputs), b.fingerprint))
"""Every FMU parameter that records a design (appended after the others: earlier value references stay)."""

_FNV_OFFSET, _FNV_PRIME, _MASK64 = 14695981039346656037, 1099511628211, (1 << 64) - 1


def fingerprint(values, block: DesignBlock) -> int:
    """DESIGN TIME and RUN TIME: the fingerprint of ``block`` in ``values`` (``{FMU name: value}``): 64-bit
    FNV-1a (the native layer's state checksum) over the IEEE-754 bits of each value of ``block.hashed``,
    8 bytes little-endian each, folded to 31 bits (``(h ^ h >> 32) & 0x7fffffff``, an FMI Integer >= 0).
    ``native/models/controller`` computes the same over the same generated list."""
    h = _FNV_OFFSET
    for name in block.hashed:
        for byte in struct.pack("<d", float(values[name])):
            h = ((h ^ byte) * _FNV_PRIME) & _MASK64
    return (h ^ (h >> 32)) & 0x7FFFFFFF


def design_record(block: DesignBlock, designed_for, values) -> dict:
    """DESIGN TIME: ``{design parameter: value, fingerprint parameter: fingerprint}`` of ``block``, whose
    coefficients are in ``values`` and which was designed for ``designed_for`` (the values of the run-time
    parameters of ``block.inputs``, in order: what the design function was given)."""
    out = {d: float(x) for (_, d), x in zip(block.inputs, designed_for)}
    out[block.fingerprint] = fingerprint({**values, **out}, block)
    return out


def check_designed_for(values, block: DesignBlock) -> None:
    """RUN TIME: ValueError unless every run-time input of ``block`` equals, bit for bit, the value its
    coefficients were designed for (``K``, ``tau``, ``dt`` or the nominal model ``a1 ... b1``)."""
    for runtime, design in block.inputs:
        if struct.pack("<d", float(values[runtime])) != struct.pack("<d", float(values[design])):
            raise ValueError(
                f"{block.preset} preset: {runtime} = {float(values[runtime])!r} but {block.block} were designed "
                f"for {runtime} = {float(values[design])!r} ({design}): design the observer for this motor "
                f"(bilateral design) or set {runtime} back")


def check_fingerprint(values, block: DesignBlock) -> None:
    """RUN TIME: ValueError unless ``block``'s fingerprint matches its design parameters and coefficients
    (no coefficient edited, no block taken from another design)."""
    got, want = fingerprint(values, block), int(values[block.fingerprint])
    if got != want:
        raise ValueError(
            f"{block.preset} preset: {block.block} and {block.prefix}design_*_{SUFFIXES[block.axis]} do not match "
            f"{block.fingerprint} = {want} (they give {got}): the coefficients were edited or come from different "
            f"designs; set the whole block of one design (bilateral design writes it)")


def used_blocks(values) -> tuple:
    """The blocks of :data:`DESIGN_BLOCKS` the preset in ``values`` runs: the paper preset's with
    ``observer = rdob``; the robust preset's (and the adaptive preset's Q_n) with ``robust_observer``."""
    preset = PRESET[values["preset"] - 1]
    if preset == "paper":
        return blocks_of("paper") if values["observer"] == enum_value(P.OBSERVER, "rdob") else ()
    if not values[ROBUST_NAMES["observer"]]:
        return ()
    return blocks_of("robust") + (blocks_of("adaptive") if preset == "adaptive" else ())


def check_designs(values) -> None:
    """RUN TIME, the last check of the set-up (after every check of single values and filters): the paper
    preset's observers designed for ``a1 ... b1``, ``dt`` (the robust and adaptive ones were checked with
    their filters, :func:`_filters_from_fmu`), then every used block's fingerprint."""
    used = used_blocks(values)
    for b in used:
        if b.preset == "paper":
            check_designed_for(values, b)
    for b in used:
        check_fingerprint(values, b)


def design_variables() -> list:
    """The design parameters and fingerprints of :data:`DESIGN_BLOCKS` as FMU variables (start values: the
    build's, from the default designs)."""
    out = []
    for b in DESIGN_BLOCKS:
        for runtime, design in b.inputs:
            out.append(Var(design, "parameter", start=0.0,
                           description=f"{b.preset} preset: the value of {runtime} that {b.block} were designed for "
                                       f"(must equal {runtime}, or the set-up is refused; docs/designs.md)"))
        out.append(Var(b.fingerprint, "parameter", "Integer", start=0, min=0, max=0x7FFFFFFF,
                       description=f"{b.preset} preset: fingerprint of {b.block} and their design parameters "
                                   f"(64-bit FNV-1a over their bits, folded to 31 bits; docs/designs.md)"))
    return out


def blocks_of(preset: str, axis=None) -> tuple:
    return tuple(b for b in DESIGN_BLOCKS if b.preset == preset and (axis is None or b.axis == axis))


def signed(values) -> dict:
    """``values`` with the fingerprint of every block whose parameters it carries computed again over its
    design parameters and coefficients as they are: for a set whose coefficients were changed on purpose
    (a hand-made filter, a test), taking the responsibility that they belong to the design parameters."""
    out = dict(values)
    for b in DESIGN_BLOCKS:
        if all(n in out for n in b.hashed):
            out[b.fingerprint] = fingerprint(out, b)
    return out
