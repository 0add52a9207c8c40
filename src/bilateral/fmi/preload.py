"""Load-order workaround for processes that run pythonfmu FMUs *and* slycot.

Measured here: when a pythonfmu FMU's shared library is loaded before
slycot (python-control's Fortran back end, with libgfortran), and slycot's
H-infinity routines run afterwards, the process aborts at exit in about half
of the runs ("corrupted double-linked list", in libgfortran's cleanup).
Importing slycot first avoids it (0 aborts in 8 runs against 4 in 8).  The
project's own hosts -- the test host :class:`bilateral.fmi.host.Instance`,
the SSP master and build_fmu.py -- call :func:`before_fmu` before they load an
FMU.  A host that never imports slycot is not affected.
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
