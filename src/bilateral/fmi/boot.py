"""Bootstrap that every FMU script runs first (bundled as ``resources/bilateral_fmu_boot.py``).

Measured: pythonfmu inserts the instance's ``resources/`` at the front of
``sys.path`` at every instantiation, but Python keeps the first ``bilateral``
package it imported.  fmpy's ``simulate_fmu`` deletes its extraction folder
when it returns, so after one FMU has run, a later FMU in the same process
finds ``bilateral`` cached with a ``__path__`` into a deleted folder and any
submodule not imported yet fails (``No module named 'bilateral.plants.delay'``).

:func:`ensure_bilateral` drops such a dead ``bilateral`` (and its submodules)
from ``sys.modules`` so that the import that follows loads this FMU's bundled
copy.  A live package (the host's installed one, or another FMU's that still
exists) is kept: Python cannot hold two ``bilateral`` packages at once, and
swapping a live one under running instances would be worse.

pythonfmu also inserts ``resources/`` into ``sys.path`` again at every
instantiation (``PySlaveInstance.cpp``), so ``sys.path`` would grow by one
entry per instance and every later import would search the same folder
hundreds of times; :func:`ensure_bilateral` drops the repeated entries.

This file is standalone (no ``bilateral`` import) because it must work when
the cached ``bilateral`` is the broken one.
"""

import os
import sys


def ensure_bilateral(resources=None):
    """Make ``import bilateral...`` work for the FMU being instantiated.

    ``resources`` defaults to ``sys.path[0]``, which pythonfmu has just set to
    this instance's resources folder when it executes the script.
    Returns the path the package will come from (or None if unchanged).
    """
    res = resources if resources is not None else (sys.path[0] if sys.path else "")
    _drop_repeats(res)
    _require("numpy")
    bundled = os.path.join(res, "bilateral")
    mod = sys.modules.get("bilateral")
    if mod is None or not os.path.isdir(bundled):
        return None
    paths = list(getattr(mod, "__path__", []) or [])
    if paths and all(os.path.isdir(p) for p in paths):
        return None  # a live package: keep it
    for name in [n for n in sys.modules if n == "bilateral" or n.startswith("bilateral.")]:
        del sys.modules[name]
    if res not in sys.path[:1]:
        sys.path.insert(0, res)
    return bundled


def _drop_repeats(entry) -> None:
    """Keep the first ``entry`` in ``sys.path`` and remove its later copies (in place)."""
    if entry and sys.path.count(entry) > 1:
        first = sys.path.index(entry)
        sys.path[first + 1:] = [p for p in sys.path[first + 1:] if p != entry]


def _require(name: str) -> None:
    """Import ``name`` or say why the FMU cannot start on stderr, then fail (ImportError).

    The FMU's code runs in the host's Python, which must have ``name``.  A host that instantiates with
    logging off hears nothing from pythonfmu (its logger drops every message then), and some hosts do
    not survive the failed instantiation (docs/cosim.md, "Ecos"): the one line
    on stderr is what the user gets to see in any host."""
    try:
        __import__(name)
    except ImportError as exc:
        sys.stderr.write(f"bilateral FMU: cannot instantiate: {exc} in the host's Python {sys.version.split()[0]} "
                         f"({sys.executable or 'embedded'}); the FMU runs there and needs {name}\n")
        sys.stderr.flush()
        raise
