"""Loading and freeing the FMU instances of a run, and the pool of loaded FMU libraries.

Idle ``FMU2Slave`` objects are kept per system and component from one run to the next (the
campaign's samples run one system again and again).  Creating fmpy's ``FMU2Slave`` loads the
library and wraps ~40 entry points (``inspect.signature`` for each: milliseconds; the master's
:class:`FMU2Slave` does that once per class), and fmpy's ``freeInstance`` also unloads the library,
which the next run loads again: for the native archive that was two thirds of a short sample
(docs/cosim.md, "Loaded libraries").  Keeping the library
is what FMI 2.0 provides for: after ``fmi2FreeInstance`` the FMU is back in its start state, where
``fmi2Instantiate`` may be called again, and an FMU that may be instantiated more than once per
process keeps no instance's state in its library.  :meth:`System.close` unloads the pool before
the files extracted for the system go.
"""

from __future__ import annotations

import os
import threading
import weakref
from typing import Callable

from fmpy.fmi2 import FMU2Slave as _FmpyFMU2Slave

from .fmi3 import FMI3Instance, is_fmi3

#: keep every FMU's loaded library for the next run of its system (False: load and unload per run,
#: the baseline of benchmarks/bench_sweep.py)
KEEP_LOADED_LIBRARIES = True

_BEFORE_LOAD: list = []
_POOLS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_POOL_LOCK = threading.Lock()


def before_load(hook: Callable[[], None]) -> None:
    """Call ``hook()`` before every FMU library is loaded (an application whose own native
    libraries must be loaded first registers one; it should return at once after the first call)."""
    if hook not in _BEFORE_LOAD:
        _BEFORE_LOAD.append(hook)


def runs_python(comp) -> bool:
    """A pythonfmu FMU: its slave is Python code run by this process's interpreter."""
    return os.path.isfile(os.path.join(comp.unzipdir, "resources", "slavemodule.txt"))


class _Bound:
    """fmpy's binding of the FMI functions done once per class: fmpy's ``_loadFunctions`` reads the
    argument and result types of each of its ~40 wrapper methods with ``inspect.getmembers`` and
    ``inspect.signature`` for every instance (a millisecond and more each), though they are the
    class's.  The first instance of a class binds them as fmpy does and the types are kept; the next
    ones give the same types to their library's entry points."""

    _TYPES: dict = {}  # class -> {function name: (argnames, argtypes, restype)}

    def _loadFunctions(self) -> None:  # noqa: N802 (fmpy's name)
        types = _Bound._TYPES.get(type(self))
        if types is None:
            super()._loadFunctions()
            _Bound._TYPES[type(self)] = {n: (f.argnames, f.argtypes, f.restype) for n, f in self._functions.items()}
            return
        for name, (argnames, argtypes, restype) in types.items():
            c_fun = getattr(self.dll, name)
            c_fun.argnames, c_fun.argtypes, c_fun.restype = argnames, argtypes, restype
            self._functions[name] = c_fun


# (fmpy picks the FMI prefix of the functions by the class name: "FMU2..." binds fmi2*, others fmi3*)
class FMU2Slave(_Bound, _FmpyFMU2Slave):
    """fmpy's ``FMU2Slave``, its FMI functions bound with the types kept (:class:`_Bound`): the class
    of the master's FMI 2.0 instances."""


class FMI3InstanceBound(_Bound, FMI3Instance):
    """:class:`bilateral.cosim.fmi3.FMI3Instance`, its FMI functions bound with the types kept."""


def take_slave(system, comp) -> FMU2Slave:
    """An ``FMU2Slave`` for ``comp`` (not instantiated): an idle pooled one, or a newly loaded library."""
    with _POOL_LOCK:
        idle = _POOLS.get(system, {}).get(comp.name)
        if idle:
            return idle.pop()
    for hook in _BEFORE_LOAD:
        hook()
    md = comp.model_description
    if is_fmi3(md):
        return FMI3InstanceBound(md, guid=md.guid, unzipDirectory=comp.unzipdir,
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=comp.name)
    return FMU2Slave(guid=md.guid, unzipDirectory=comp.unzipdir,
                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName=comp.name)


def _unload(pool: dict) -> None:
    for slaves in pool.values():
        for fmu in slaves:
            try:
                fmu.freeLibrary()
            except Exception:
                pass
    pool.clear()


def unload(system) -> None:
    """Unload the libraries kept for ``system`` (its close: before its extracted files go)."""
    with _POOL_LOCK:
        pool = _POOLS.pop(system, None)
    if pool:
        _unload(pool)


def _release_slave(system, comp, fmu: FMU2Slave) -> None:
    """fmi2FreeInstance and keep the loaded library for the next run of ``system``."""
    fmu.fmi2FreeInstance(fmu.component)
    fmu.component = None
    with _POOL_LOCK:
        pool = _POOLS.get(system)
        if pool is None:
            pool = _POOLS[system] = {}
            weakref.finalize(system, _unload, pool).atexit = False  # at exit: left to the OS
        pool.setdefault(comp.name, []).append(fmu)


def free_all(instances: list, fatal: set, system=None) -> None:
    """Terminate (unless fmi2Fatal) and free every ``(component, FMU2Slave)``, last first."""
    for comp, fmu in reversed(instances):
        if comp.name not in fatal:
            try:
                fmu.terminate()
            except Exception:
                pass
        try:
            if KEEP_LOADED_LIBRARIES and system is not None and comp.name not in fatal and not system.closed:
                _release_slave(system, comp, fmu)
            else:
                fmu.freeInstance()
        except Exception:
            pass
