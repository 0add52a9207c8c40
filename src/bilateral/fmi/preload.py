"""Load-order workaround for processes that run pythonfmu FMUs *and* slycot.

Measured here: when a pythonfmu FMU's shared library is loaded before
slycot (python-control's Fortran back end, with libgfortran), and slycot's
H-infinity routines run afterwards, the process aborts at exit in about half
of the runs ("corrupted double-linked list", in libgfortran's cleanup).
Importing slycot first avoids it (0 aborts in 8 runs against 4 in 8).  The
project's own hosts -- the test host (tests/fmu_host.py: ``Instance``),
build_fmu.py -- call :func:`before_fmu` before they load an FMU, and importing this module
registers it with the generic SSP master (:func:`bilateral.cosim.instances.before_load`; the
application layer :mod:`bilateral.project` and the CLI import it).  A host that never imports
slycot is not affected.
"""

from __future__ import annotations

_done = False


def before_fmu() -> None:
    """Import slycot (if installed) before the first FMU library is loaded in this process."""
    global _done
    if _done:
        return
    _done = True
    try:
        import slycot  # noqa: F401
    except Exception:  # not installed (an FMU user's host): nothing to order
        pass


def _register_with_the_master() -> None:
    from bilateral.cosim.instances import before_load

    before_load(before_fmu)


_register_with_the_master()
