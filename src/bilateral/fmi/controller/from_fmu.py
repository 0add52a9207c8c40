"""RUN TIME: the controller's configuration from the FMU's values, validated with the FMU's names (a
ValueError names the FMU parameter): :func:`paper_from_fmu`, :func:`robust_from_fmu`,
:func:`adaptive_from_fmu`.  The inverse of :mod:`.to_fmu`; no synthesis.
"""

from __future__ import annotations

from bilateral.parameters import adaptive as A
from bilateral.parameters import paper as P
from bilateral.parameters import robust as R
from bilateral.parameters.axes import AXES, SUFFIXES, axis_name

from .fingerprints import blocks_of, check_designed_for
from .names import (ADAPTIVE_NAMES, ADAPTIVE_TAPS, DOB_TAPS, NARROW, PAPER_TAPS, RDOB_POLYS, ROBUST_NAMES, ROBUST_TAPS,
                    SYNTHESISE, adaptive_filter_name, adaptive_name, fmu_value, paper_filter_name, paper_name,
                    robust_filter_name)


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

    p = RobustParameters(**{f: fmu_value(R.ROBUST[f], values[ROBUST_NAMES[f]]) for f in R.RUN_TIME})
    p.validate(names=ROBUST_NAMES)
    filt = _filters_from_fmu(values, p, robust_filter_name, ROBUST_TAPS, p.observer,
                             SYNTHESISE["robust"], "robust")
    return RobustDesign(params=p, **filt)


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
                           **{f: fmu_value(A.ADAPTIVE[f], values[adaptive_name(f)]) for f in A.RUN_TIME})
    p.validate(names=ADAPTIVE_NAMES)
    filt = _filters_from_fmu(values, rd.params, adaptive_filter_name, ADAPTIVE_TAPS, rd.params.observer,
                             SYNTHESISE["adaptive"], "adaptive")
    return AdaptiveDesign(params=p, robust=rd, **{attr: filt[poly] for poly, attr in NARROW.items()})
