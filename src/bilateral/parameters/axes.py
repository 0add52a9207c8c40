"""The two axes of the bilateral controller: the one axis table of the project.

Index 0 is the scan mirror, index 1 the imaging detector.  A per-axis parameter or FMU
variable is named ``<name>_<suffix>`` with the paper's subscripts ``s`` and ``I``
(``K_s``, ``K_I``, ``k1_s``, ``rdob_q_num_I_0``, ``u_I``).  ``metric`` is the axis' letter
in the published result keys of ``bilateral evaluate --json``, the campaigns and the
README tables (``track_s_rms``, ``track_i_rms``, ``u_i_rms``): kept as published.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Axis:
    index: int
    suffix: str  # the paper's subscript: parameter and FMU variable names end in _<suffix>
    name: str  # the model's name (bilateral.parameters.motor.PRINTED_MODELS, the scenarios)
    label: str  # in descriptions
    equation: int  # the printed discrete model's equation number
    metric: str  # the letter in the published result keys (track_<metric>_rms, u_<metric>_rms)


AXES = (Axis(0, "s", "scan_mirror", "scan mirror", 57, "s"),
        Axis(1, "I", "detector", "imaging detector", 62, "i"))
SUFFIXES = tuple(a.suffix for a in AXES)
NAMES = tuple(a.name for a in AXES)
METRIC_KEYS = tuple(a.metric for a in AXES)


def axis_name(name: str, axis: int) -> str:
    """``<name>_<suffix>`` of axis ``axis`` (0 = scan mirror): ``axis_name("K", 1) == "K_I"``."""
    return f"{name}_{SUFFIXES[axis]}"


def axis_value(values, name: str, axis: int):
    """The attribute ``<name>_<suffix>`` of ``values`` for axis ``axis``."""
    return getattr(values, axis_name(name, axis))


def nominal_motors(values, n_axes: int = 2) -> list[tuple[float, float]]:
    """``[(K, tau)]`` per axis from a parameter set carrying :data:`bilateral.parameters.robust.NOMINAL_MOTORS`."""
    return [(axis_value(values, "K", i), axis_value(values, "tau", i)) for i in range(n_axes)]
