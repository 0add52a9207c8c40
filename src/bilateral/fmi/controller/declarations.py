"""The BilateralController FMU's variables, in value-reference order: its inputs and outputs
(:func:`io_variables`) and every parameter of the three presets (:func:`parameter_variables`), built from
the declarations (:mod:`bilateral.parameters.paper`, :mod:`~bilateral.parameters.robust`,
:mod:`~bilateral.parameters.adaptive`).

The pythonfmu face declares these lists and the native build generates its C from the same
(:mod:`bilateral.build.controller_config`).
"""

from __future__ import annotations

import functools

from bilateral.fmi.variables import Var, from_param
from bilateral.parameters import adaptive as A
from bilateral.parameters import paper as P
from bilateral.parameters import robust as R
from bilateral.parameters.axes import AXES, SUFFIXES
from bilateral.parameters.motor import PRINTED_MODELS
from bilateral.parameters.sampled import SAMPLED

from .fingerprints import DESIGN_BLOCKS
from .names import (ADAPTIVE_TAPS, DOB_TAPS, PAPER, PAPER_TAPS, PRESET, RDOB_POLYS, ROBUST_NAMES,
                    ROBUST_TAPS, SHARED, adaptive_filter_name, adaptive_name, paper_filter_name, paper_name,
                    robust_filter_name, robust_name)

_PAPER_ORDER = ("structure", "beta", "solve", "predictor", "switching", "observer", "delay", "encoder_delay",
                "preview", "dt", "divergence_bound")
"""The paper preset's options in value-reference order (kept: new parameters are appended)."""
_ENUM_TYPES = {"structure": "Structure", "solve": "Solve", "predictor": "Predictor", "switching": "Switching",
               "observer": "Observer"}


def _filter_text(poly: str) -> str:
    return (f"{'Q = GK/(1+GK)' if poly.startswith('q') else 'KS = K/(1+GK)'} "
            f"{'numerator' if poly.endswith('num') else 'denominator'}")


def _unit_start(poly: str, k: int) -> float:
    """A filter block's neutral start value: the polynomial 1 for denominators, 0 for numerators."""
    return 1.0 if poly.endswith("den") and k == 0 else 0.0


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
