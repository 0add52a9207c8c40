"""The metaclass that keeps pythonfmu from leaking a face class per instantiation (see
:class:`OneClassPerModule`)."""

from __future__ import annotations

import sys

from pythonfmu import Fmi2Slave

#: module namespaces kept alive on behalf of pythonfmu (see OneClassPerModule)
_PINNED: list = []


class OneClassPerModule(type(Fmi2Slave)):
    """Re-running an FMU script's ``class`` statement gives back the module's existing class.

    pythonfmu 0.7.0 (``findClass`` in ``PySlaveInstance.cpp``) imports the script as a module
    once, then at *every* ``fmi2Instantiate`` executes the script's source again with the
    module's namespace as globals and a fresh dict as locals, and instantiates the module's
    class (``getattr(module, name)``), not the one that second execution made.  That new class
    is garbage, but pythonfmu leaks it (a ``PySequence_List`` of its ``__mro__`` is never
    released): about 170 kB per instantiate for the controller.  Returning the module's class
    from the re-executed statement leaves nothing new to leak.

    The same function also ``Py_DECREF``s the module's namespace, which it only borrowed, once per
    instantiate; the leaked classes' functions used to make up for it.  So a reused class pins
    the namespace once in ``_PINNED`` (8 bytes per instantiate instead of ~170 kB).
    """

    def __new__(mcls, name, bases, ns, **kwargs):
        existing = _module_class(name, ns)
        if existing is not None:
            return existing
        return super().__new__(mcls, name, bases, ns, **kwargs)


def _module_class(name: str, ns: dict):
    """The module's class ``name`` if this class statement is pythonfmu re-running a script's
    module-level code with separate locals (else None)."""
    try:
        frame = sys._getframe(2)  # the statement's frame (1 is OneClassPerModule.__new__)
    except ValueError:  # pragma: no cover
        return None
    g = frame.f_globals
    if frame.f_code.co_name != "<module>" or frame.f_locals is g or "<locals>" in ns.get("__qualname__", "<locals>"):
        return None
    existing = g.get(name)
    if (isinstance(existing, OneClassPerModule) and existing.__module__ == ns.get("__module__")
            and existing.__qualname__ == ns.get("__qualname__") and g.get("__name__") == existing.__module__):
        _PINNED.append(g)
        return existing
    return None
