"""Stop signals during a run: SIGINT, SIGTERM and SIGHUP only set a flag (:class:`StopSignals`)."""

from __future__ import annotations

import threading
from typing import Optional


class StopSignals:
    """SIGINT, SIGTERM and SIGHUP during a run only set a flag, checked between chunks of steps.

    A KeyboardInterrupt raised while a pythonfmu FMU's Python code runs (doStep
    executes in this interpreter) escapes the slave callback, and pythonfmu
    then frees the instance twice: the process crashes later.  A handler that
    raises nothing also means the writing of results, the sidecar and the
    cleanup of temporary files are never cut short.  So every stop signal is
    alike: the first one asks the run to stop at the next chunk boundary
    (<= ~0.1 s), the signals after it are counted and change nothing (the stop
    is under way).  ``signum`` is the first signal's number (exit status
    128 + signum, the shell's convention).

    Installed by the CLI for the whole command; :func:`simulate_system` uses
    the one installed (or installs its own for the run).  Only in the main
    thread (elsewhere a no-op: signals go to the main thread).
    """

    SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")
    active: "Optional[StopSignals]" = None

    def __init__(self):
        self.signum: Optional[int] = None
        self.count = 0
        self._old: dict = {}

    @property
    def hit(self) -> bool:
        return self.signum is not None

    @property
    def name(self) -> str:
        import signal

        return signal.Signals(self.signum).name if self.signum is not None else ""

    def _handler(self, signum, frame):
        self.count += 1
        if self.signum is None:
            self.signum = signum

    def install(self) -> "StopSignals":
        import signal

        if threading.current_thread() is not threading.main_thread() or StopSignals.active is not None:
            return self
        for name in self.SIGNALS:
            sig = getattr(signal, name, None)
            if sig is None:  # pragma: no cover - not on this platform
                continue
            try:
                self._old[sig] = signal.signal(sig, self._handler)
            except (ValueError, OSError):  # pragma: no cover
                pass
        if self._old:
            StopSignals.active = self
        return self

    def restore(self) -> None:
        import signal

        for sig, old in self._old.items():
            try:
                signal.signal(sig, old if old is not None else signal.SIG_DFL)
            except (ValueError, OSError, TypeError):  # pragma: no cover
                pass
        self._old = {}
        if StopSignals.active is self:
            StopSignals.active = None

    def __enter__(self) -> "StopSignals":
        return self.install()

    def __exit__(self, *exc) -> None:
        self.restore()
