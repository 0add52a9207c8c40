"""FMU log messages: one process-wide callbacks struct, dispatched to the runs under way.

:func:`callbacks` is the ``fmi2CallbackFunctions`` every instance of the master (and of the
project's one-FMU test host) is created with.  Its logger never goes away and hands every message
to the listeners (:func:`add_listener`); the master's listener files it under the :class:`FMULog`
of the run that owns the instance name.

fmpy's ``addLoggerProxy`` is deliberately not used: it keeps ONE global target, the last logger
anybody registered.  ``fmpy.simulate_fmu`` registers its own per-run logger there and frees it when
the run ends, so every later message through the proxy calls freed memory -- measured as rare heap
corruption and segfaults in processes that mix ``simulate_fmu`` with longer-lived instances.
Without the proxy the message arrives unformatted, which is what pythonfmu sends anyway; a C FMU's
printf arguments would be missing.
"""

from __future__ import annotations

from typing import Callable, Optional

STATUS_NAMES = ["fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending"]


def status_name(status: int) -> str:
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"status {status}"


_LISTENERS: list = []  # callables (instance, status, category, message)
_CALLBACKS = None


def add_listener(fn: Callable[[str, int, str, str], None]) -> None:
    """Receive every FMU message that reaches :func:`callbacks`' logger: ``fn(instance, status, category, msg)``."""
    if fn not in _LISTENERS:
        _LISTENERS.append(fn)


def dispatch(env, instance, status, category, message):
    """Hand one message (bytes, as an FMU logs it) to the listeners; never raises."""
    # the message is a printf format (FMI): '%%' is a literal '%'
    try:
        inst = (instance or b"").decode("utf-8", "replace")
        cat = (category or b"").decode("utf-8", "replace")
        msg = (message or b"").decode("utf-8", "replace").replace("%%", "%")
        for fn in list(_LISTENERS):
            fn(inst, int(status), cat, msg)
    except Exception:  # never raise into the FMU
        pass


def callbacks():
    """The process-wide ``fmi2CallbackFunctions`` (created once; see the module's docstring)."""
    global _CALLBACKS
    if _CALLBACKS is None:
        from fmpy.fmi2 import (
            calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free,
        )

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(dispatch)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        _CALLBACKS = cb
    return _CALLBACKS


class FMULog:
    """FMU log messages of one run, per instance name (while :func:`collecting`)."""

    KEEP = 10000  # messages kept (the oldest half dropped beyond)

    def __init__(self, echo: Optional[Callable[[str], None]] = None):
        self.messages: list = []  # (instance, status, category, message)
        self.echo = echo
        self.instances: set = set()

    def add(self, inst: str, status: int, cat: str, msg: str) -> None:
        self.messages.append((inst, status, cat, msg))
        if len(self.messages) > self.KEEP:
            del self.messages[: self.KEEP // 2]
        if self.echo is not None:
            self.echo(f"[{inst}] {status_name(status)}: {msg}")

    def last(self, instance: str, n: int = 3) -> list:
        """The last ``n`` messages of ``instance``, the worst status first chosen (errors, else warnings)."""
        mine = [m for m in self.messages if m[0] == instance]
        bad = [m for m in mine if m[1] >= 2] or [m for m in mine if m[1] >= 1] or mine
        return [m[3] for m in bad[-n:]]

    def __enter__(self) -> "FMULog":
        _ACTIVE.append(self)
        return self

    def __exit__(self, *exc) -> None:
        _ACTIVE.remove(self)


_ACTIVE: list = []  # the FMULogs of the runs under way


def _to_active_logs(inst: str, status: int, cat: str, msg: str) -> None:
    for log in list(_ACTIVE):
        if inst in log.instances:
            log.add(inst, status, cat, msg)


add_listener(_to_active_logs)
