"""DESIGN TIME: ``{FMU parameter name: value}`` of a designed configuration -- the build's start values,
the ``.ssv`` sets, ``bilateral design`` --, each observer block with its design record
(:mod:`.fingerprints`): :func:`paper_axis_fmu_parameters`, :func:`robust_fmu_parameters`,
:func:`adaptive_fmu_parameters`.  The inverse of :mod:`.from_fmu`.
"""

from __future__ import annotations

from bilateral.parameters import adaptive as A
from bilateral.parameters import paper as P
from bilateral.parameters import robust as R
from bilateral.parameters.axes import SUFFIXES, axis_name

from .fingerprints import blocks_of, design_record
from .names import (ADAPTIVE_TAPS, NARROW, PAPER_TAPS, RDOB_POLYS, ROBUST_NAMES, ROBUST_TAPS, adaptive_filter_name,
                    adaptive_name, fmu_value, paper_filter_name, paper_name, robust_filter_name)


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


def robust_fmu_parameters(design) -> dict:
    """DESIGN TIME: ``{FMU parameter name: value}`` of everything the FMU's robust preset reads -- the
    run-time fields of ``design.params`` (a :class:`bilateral.control.robust.RobustDesign`) and the
    synthesised RDOB filters, padded with zeros to :data:`ROBUST_TAPS`.  Two-axis designs only."""
    p = design.params
    if len(design.q_num) != 2:
        raise ValueError("the FMU runs both axes: design with n_axes = 2")
    out = {ROBUST_NAMES[f]: fmu_value(R.ROBUST[f], getattr(p, f)) for f in R.RUN_TIME}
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
def adaptive_fmu_parameters(design) -> dict:
    """DESIGN TIME: ``{FMU parameter name: value}`` of everything the adaptive preset reads (``design``: a
    :class:`bilateral.control.adaptive.AdaptiveDesign`): the robust preset's (:func:`robust_fmu_parameters`,
    the outer loop and the broadband RDOB Q_w), the adaptive_* fields and Q_n's filters, padded with zeros
    to :data:`ADAPTIVE_TAPS`."""
    out = robust_fmu_parameters(design.robust)
    p = design.params
    out.update((adaptive_name(f), fmu_value(A.ADAPTIVE[f], getattr(p, f))) for f in A.RUN_TIME)
    out.update(_filters_to_fmu({poly: getattr(design, attr) for poly, attr in NARROW.items()},
                               adaptive_filter_name, ADAPTIVE_TAPS, "low-noise RDOB"))
    return _with_designs(out, "adaptive", design.robust.params)
