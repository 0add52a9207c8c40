"""Design fingerprints: no silent mismatch of an observer and its design (docs/designs.md, "Which design a
set carries").

Each observer block of a set carries what it was designed for (``*_design_*``) and a fingerprint over
that and its coefficients.  DESIGN TIME, :func:`design_record` writes them (:mod:`.to_fmu`); RUN TIME,
:func:`check_designs` refuses a block run with another motor or dt, or mixed with another design.  The
native edition checks the same over the same generated list (``native/models/controller/blc_checks.c``).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from bilateral.parameters import paper as P
from bilateral.parameters.axes import AXES, SUFFIXES, axis_name

from .names import (ADAPTIVE_TAPS, PAPER_TAPS, PRESET, RDOB_POLYS, ROBUST_NAMES, ROBUST_TAPS, adaptive_filter_name,
                    enum_value, paper_filter_name, paper_name, robust_filter_name)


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
    their filters, :func:`bilateral.fmi.controller.from_fmu.robust_from_fmu`), then every used block's fingerprint."""
    used = used_blocks(values)
    for b in used:
        if b.preset == "paper":
            check_designed_for(values, b)
    for b in used:
        check_fingerprint(values, b)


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
