"""The run-time layer of the Python edition's FMUs (FMI 2.0 co-simulation on pythonfmu).

- :mod:`bilateral.fmi.variables` -- :class:`Var` / :func:`declare`: each FMU's
  variables declared in exactly one place.
- :mod:`bilateral.fmi.face` -- :class:`FmuFace`: the base class of every
  face (calling sequence, input/parameter checks, fixed step, full FMU state,
  no exception ever escapes into pythonfmu), with its getters and setters
  (:mod:`bilateral.fmi.access`), its FMU state (:mod:`bilateral.fmi.fmu_state`),
  the calling-sequence modes (:mod:`bilateral.fmi.modes`) and the class reuse
  that stops pythonfmu's per-instantiation leak (:mod:`bilateral.fmi.class_reuse`).
- :mod:`bilateral.fmi.controller` -- the controller face's presets, a module per
  job: names, declared variables, run time (from the FMU's values), design time
  (to the FMU's values), design fingerprints.
- :mod:`bilateral.fmi.boot` -- the bootstrap each FMU's script runs first
  (bundled as resources/bilateral_fmu_boot.py).
- :mod:`bilateral.fmi.preload` -- slycot loaded before any FMU's library.
- :mod:`bilateral.fmi.bundle` -- digest of the bundled ``bilateral`` sources
  (written at build time, compared at run time).

What makes the FMUs (both editions, their C, modelDescription.xml, the
archives) is :mod:`bilateral.build`.  See docs/fmi.md.  Importing this package
imports pythonfmu (the faces need it); :mod:`bilateral.fmi.variables` alone
does not.
"""

from .variables import UNITS, Var, Variables, declare

__all__ = ["UNITS", "Var", "Variables", "declare", "FmuFace"]


def __getattr__(name):
    if name == "FmuFace":
        from .face import FmuFace

        return FmuFace
    raise AttributeError(name)
