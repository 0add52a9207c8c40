"""The BilateralController FMU's names: the presets, the filter blocks' lengths, how each field and
coefficient is named as an FMU parameter, and the command that designs a block.

FMU naming: an axis' own parameters carry the suffix ``_s`` (scan mirror) or ``_I`` (imaging
detector); the robust preset's are ``robust_<field>``; the adaptive preset reads every robust
parameter plus its own ``adaptive_<field>``; the parameters all presets read
(:data:`bilateral.parameters.sampled.SAMPLED`) keep their plain names.
"""

from __future__ import annotations

from bilateral.parameters import adaptive as A
from bilateral.parameters import paper as P
from bilateral.parameters import robust as R
from bilateral.parameters.axes import SUFFIXES, axis_name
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

SYNTHESISE = {"robust": "bilateral design PLANT.toml --preset robust",
              "adaptive": "bilateral design PLANT.toml --preset adaptive"}
"""The command that designs a preset's observer blocks for a motor: what a refused block's message points to
(both editions: the native one's ``BLC_SYNTHESISE_<PRESET>``, :mod:`bilateral.build.controller_config`)."""


def enum_value(param, item: str) -> int:
    """The FMU value (1..n) of an Enumeration item."""
    return param.items.index(item) + 1


def fmu_value(param, value):
    """``value`` as the FMU type of the declared ``param`` holds it (bool, int or float)."""
    return bool(value) if param.type == "Boolean" else int(value) if param.type == "Integer" else float(value)


# -- paper preset ---------------------------------------------------------------------------------
def paper_name(param: str, axis: int) -> str:
    return axis_name(param, axis)


def paper_filter_name(poly: str, axis: int, k: int) -> str:
    return f"rdob_{poly}_{SUFFIXES[axis]}_{k}"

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
NARROW = dict(q_num="n_num", q_den="n_den", ks_num="nks_num", ks_den="nks_den")
"""RDOB polynomial -> the :class:`bilateral.control.adaptive.AdaptiveDesign` field of Q_n's."""
