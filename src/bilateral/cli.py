"""Command-line interface: ``bilateral <command> ...`` (also ``python -m bilateral``)."""

from __future__ import annotations

import os
import sys

#: the stop signals (as bilateral.cosim.signals.StopSignals.SIGNALS, not imported: it is for before
#: the imports)
_STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


def _stop_while_starting(signum, frame):  # pragma: no cover - runs in a subprocess in the tests
    """A stop signal before the command has started (imports, argument parsing): nothing is written
    yet, so the process ends at once, with the one line and exit status (128 + N) a run gives."""
    import signal

    os.write(2, f"bilateral: interrupted ({signal.Signals(signum).name}) while starting; nothing "
                f"written\n".encode())
    os._exit(128 + signum)


def _early_stop_signals() -> dict:
    """Minimal handlers for the start-up: every stop signal that is not inherited as ignored
    (``nohup``) ends the process with one line (:func:`_stop_while_starting`) instead of a
    traceback of the imports (SIGINT) or a silent death (SIGTERM, SIGHUP).  Returns the handlers
    replaced, for :func:`_restore_signals` once the command runs (which installs its own)."""
    import signal
    import threading

    old = {}
    if threading.current_thread() is not threading.main_thread():
        return old
    for name in _STOP_SIGNALS:
        sig = getattr(signal, name, None)
        if sig is None or signal.getsignal(sig) is signal.SIG_IGN:
            continue
        try:
            old[sig] = signal.signal(sig, _stop_while_starting)
        except (ValueError, OSError):  # pragma: no cover
            pass
    return old


def _restore_signals(old: dict) -> None:
    import signal

    for sig, handler in old.items():
        try:
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        except (ValueError, OSError, TypeError):  # pragma: no cover
            pass



def _paper_layout(result):
    """The project's SSP gets the paper's figure layout (``bilateral simulate --plot``)."""
    from bilateral.project.layout import default_layout

    return default_layout(result)


def build_parser() -> argparse.ArgumentParser:
    import argparse  # here, not at the top: main's start-up signal handlers come first

    parser = argparse.ArgumentParser(
        prog="bilateral",
        description="Bilateral sliding-mode predictive compound control (Ren & Wang, 2023): "
        "paper scenarios, FMUs and co-simulation.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    import bilateral.fmi.preload  # noqa: F401  (slycot before the first FMU library: the master's load hook)
    from bilateral.sim import evaluate as _evaluate

    _evaluate.add_parser(sub)
    from bilateral.cosim import cli as _cosim_cli; _cosim_cli.add_parser(sub, default_layout=_paper_layout)  # noqa: E702
    from bilateral.sweep import cli as _sweep_cli; _sweep_cli.add_parser(sub)  # noqa: E702
    from bilateral import report as _report; _report.add_parser(sub)  # noqa: E702
    from bilateral.check import cli as _check_cli; _check_cli.add_parser(sub)  # noqa: E702
    from bilateral.retarget import cli as _retarget_cli; _retarget_cli.add_parser(sub)  # noqa: E702
    return parser


def main(argv: list[str] | None = None) -> int:
    early = _early_stop_signals()  # before the heavy imports of build_parser
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
    finally:
        _restore_signals(early)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # e.g. piped into `head`: not an error
        # what stdout still buffers goes nowhere (else the flush at exit fails again, and reports it)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (FileNotFoundError, ValueError, KeyError) as exc:  # user errors: one plain line
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"bilateral: error: {msg}", file=sys.stderr)
        return 2


def entry() -> None:
    """The console script: :func:`main`, then a hard exit.

    pythonfmu 0.7's shared library reads freed memory in its destructor at
    process exit (seen with valgrind; about 1 process in 30 aborts after the
    work is done, even with bilateral.fmi.preload).  Everything is written and
    flushed before, so skipping the interpreter's exit-time teardown loses
    nothing and keeps the exit code the command's own.
    """
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    raise SystemExit(main())
