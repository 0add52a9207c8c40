"""Stop signals during a run: SIGINT, SIGTERM and SIGHUP only set a flag (:class:`StopSignals`)."""

from __future__ import annotations

import threading
from contextlib import contextmanager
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
    128 + signum, the shell's convention): the first to ARRIVE, read from the
    interpreter's wakeup pipe (``signal.set_wakeup_fd``), where the C-level
    handler writes each signal's number as it comes -- two signals pending
    at once are otherwise handled in signal-number order, so a SIGINT 10 ms
    after a SIGTERM would be taken for the first.

    Installed by the CLI for the whole command; :func:`simulate_system` uses
    the one installed (or installs its own for the run).  Only in the main
    thread (elsewhere a no-op: signals go to the main thread).  A signal the
    process inherited as ignored (``nohup``: SIGHUP) is left ignored.
    """

    SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")
    active: "Optional[StopSignals]" = None

    def __init__(self):
        self.signum: Optional[int] = None
        self.count = 0
        self._old: dict = {}
        self._wakeup: Optional[tuple] = None  # (read fd, write fd, the previous wakeup fd)

    @property
    def hit(self) -> bool:
        return self.signum is not None

    @property
    def name(self) -> str:
        import signal

        return signal.Signals(self.signum).name if self.signum is not None else ""

    def _arrived_first(self, signum: int) -> int:
        import os

        if self._wakeup is not None:
            try:
                arrived = os.read(self._wakeup[0], 64)
            except OSError:  # (empty: nothing but this signal)
                arrived = b""
            if arrived:
                return arrived[0]
        return signum

    def _handler(self, signum, frame):
        self.count += 1
        if self.signum is None:
            self.signum = self._arrived_first(signum)

    def install(self) -> "StopSignals":
        import signal

        if threading.current_thread() is not threading.main_thread() or StopSignals.active is not None:
            return self
        for name in self.SIGNALS:
            sig = getattr(signal, name, None)
            if sig is None:  # pragma: no cover - not on this platform
                continue
            if signal.getsignal(sig) is signal.SIG_IGN:
                # inherited ignored (``nohup`` ignores SIGHUP, a batch system may ignore SIGINT):
                # it stays ignored, the run goes on when the ssh session closes
                continue
            try:
                self._old[sig] = signal.signal(sig, self._handler)
            except (ValueError, OSError):  # pragma: no cover
                pass
        if self._old:
            StopSignals.active = self
            self._open_wakeup()
        return self

    def _open_wakeup(self) -> None:
        import os
        import signal

        r, w = os.pipe()
        os.set_blocking(r, False)
        os.set_blocking(w, False)
        try:
            old = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        except (ValueError, OSError):  # pragma: no cover - not the main thread
            os.close(r)
            os.close(w)
            return
        self._wakeup = (r, w, old)

    def restore(self) -> None:
        import signal

        for sig, old in self._old.items():
            try:
                signal.signal(sig, old if old is not None else signal.SIG_DFL)
            except (ValueError, OSError, TypeError):  # pragma: no cover
                pass
        self._old = {}
        if self._wakeup is not None:
            import os

            r, w, old = self._wakeup
            self._wakeup = None
            try:
                signal.set_wakeup_fd(old)
            except (ValueError, OSError):  # pragma: no cover
                pass
            os.close(r)
            os.close(w)
        if StopSignals.active is self:
            StopSignals.active = None

    def __enter__(self) -> "StopSignals":
        return self.install()

    def __exit__(self, *exc) -> None:
        self.restore()


@contextmanager
def stop_signals_kept_from_children():
    """Threads started inside the block, and every process they start, never receive a stop
    signal (:attr:`StopSignals.SIGNALS`): they leave it to this process.

    Ctrl-C and a closing terminal send SIGINT / SIGHUP to the terminal's whole foreground process
    group, and a batch scheduler often sends SIGTERM to every process of a job: a dask worker this
    process started would die of it (of a Ctrl-C with a traceback) while this process -- whose
    :class:`StopSignals` takes the signal -- stops the campaign in order and closes the cluster
    itself.  The signals are blocked in this thread for the block (one arriving meanwhile stays
    pending and is delivered when the block ends: nothing lost); threads created meanwhile (the
    cluster's event loop and the threads that start its processes) keep that mask, and a child
    process inherits it through exec.  Dask's nanny still stops a worker: it asks it to close,
    then sends SIGKILL.
    """
    import signal

    sigs = {getattr(signal, n) for n in StopSignals.SIGNALS if hasattr(signal, n)}
    if not hasattr(signal, "pthread_sigmask") or not sigs:  # pragma: no cover - not POSIX
        yield
        return
    from multiprocessing import resource_tracker

    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    # multiprocessing starts its resource tracker (a child too) with SIGINT and SIGTERM blocked
    # and then UNBLOCKS them instead of restoring the mask it found, which would undo ours in the
    # thread that starts the first worker: start it here, then block again
    resource_tracker.ensure_running()
    signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
