"""The shared FMU face layer (FMI 2.0 co-simulation on pythonfmu).

- :mod:`bilateral.fmi.variables` -- :class:`Var` / :func:`declare`: each FMU's
  variables declared in exactly one place.
- :mod:`bilateral.fmi.face` -- :class:`FmuFace`: the base class of every
  face (calling sequence, input/parameter checks, fixed step, full FMU state,
  no exception ever escapes into pythonfmu).
- :mod:`bilateral.fmi.modeldesc` -- modelDescription.xml completed from the
  declaration (units, min/max, descriptions, enumerations, ModelStructure).
- :mod:`bilateral.fmi.bundle` -- digest of the bundled ``bilateral`` sources.

See docs/fmi.md.  Importing this package imports pythonfmu (the faces need
it); :mod:`bilateral.fmi.variables` alone does not.
"""

from .variables import UNITS, Var, Variables, declare

__all__ = ["UNITS", "Var", "Variables", "declare", "FmuFace"]


def __getattr__(name):
    if name == "FmuFace":
        from .face import FmuFace

        return FmuFace
    raise AttributeError(name)
