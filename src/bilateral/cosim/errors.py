"""Exceptions of the co-simulation master.

Every message is one line (the CLI prints it as is).  ``CosimError`` is a
``ValueError``: a problem with the input (SSP, SSV, names, values, options).
Problems during a run are ``SimulationStopped`` subclasses and carry the rows
recorded so far in ``.result`` (a numpy structured array, possibly empty; None when the run
streamed its rows to a sink) and their count in ``.rows``.
"""

from __future__ import annotations

import difflib
from typing import Any, Optional


def one_line(text: Any) -> str:
    """Collapse a message to one line (newlines -> ' | ')."""
    parts = [p.strip() for p in str(text).splitlines() if p.strip()]
    return " | ".join(parts)


def suggest(name: str, options) -> str:
    """`` (did you mean: a, b?)`` with the options closest to a mistyped ``name``, or nothing."""
    close = difflib.get_close_matches(name, list(options), n=3)
    return f" (did you mean: {', '.join(close)}?)" if close else ""


class CosimError(ValueError):
    """Bad input: the SSP, a parameter set, a name, a value or an option."""

    def __init__(self, message: str):
        super().__init__(one_line(message))


class AlgebraicLoopError(CosimError):
    """Gauss-Seidel found a loop in which every component has direct feedthrough."""

    def __init__(self, message: str, components: list[str]):
        super().__init__(message)
        self.components = components


class SimulationStopped(Exception):
    """The run ended before the stop time; ``result`` holds the rows recorded so far.

    ``time`` is the time of the last complete row (the run is valid up to it).
    """

    reason = "stopped"

    def __init__(self, message: str, time: float, result: Any = None):
        super().__init__(one_line(message))
        self.time = time
        self.result = result
        #: rows recorded (in ``result``, or handed to the run's sink)
        self.rows = 0 if result is None else len(result)


class FMUError(SimulationStopped):
    """An FMU returned fmi2Discard/fmi2Error/fmi2Fatal (or failed to instantiate)."""

    reason = "fmu-error"

    def __init__(self, message: str, time: float, component: str, function: str,
                 status: Optional[int] = None, log: Optional[list[str]] = None, result: Any = None):
        super().__init__(message, time, result)
        self.component = component
        self.function = function
        self.status = status
        self.log = list(log or [])


class Diverged(SimulationStopped):
    """An Integer output named ``status`` became non-zero."""

    reason = "diverged"

    def __init__(self, message: str, time: float, component: str, value: int, result: Any = None):
        super().__init__(message, time, result)
        self.component = component
        self.value = value


class Interrupted(SimulationStopped, KeyboardInterrupt):
    """A stop signal (SIGINT, SIGTERM, SIGHUP) or a KeyboardInterrupt during the run; also a
    KeyboardInterrupt."""

    reason = "interrupted"
