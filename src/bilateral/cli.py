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


#: the commands: name -> (module with its add_parser, or module:function, one line of help); only the module of the
#: command run is imported (``bilateral --help`` and ``bilateral simulate`` start without numpy's
#: users they do not need: dask, matplotlib, control, slycot, pandas, scipy)
COMMANDS = {
    "evaluate": ("bilateral.sim.evaluate", "run the paper's scenarios in plain Python and print metrics"),
    "simulate": ("bilateral.cosim.cli", None),  # its own (generic) help: bilateral.cosim.cli.HELP
    "sweep": ("bilateral.sweep.cli", "run a Monte-Carlo / parameter-sweep campaign of the SSP on dask.distributed"),
    "report": ("bilateral.report", "run the paper's experiments through the FMUs and write results/"),
    "check": ("bilateral.check.cli",
              "run the co-simulation checks of a checks file (requirements, golden references) for CI"),
    "identify": ("bilateral.retarget.cli:add_identify_parser",
                 "fit a motor model K/(s(tau s+1)) with delay from an FMU or measured data"),
    "design": ("bilateral.retarget.cli:add_design_parser",
               "synthesise a controller parameter set for an identified plant"),
}


class _Subcommands:
    """The subparsers as the commands' add_parser functions see them: each gets its line of help
    from :data:`COMMANDS`."""

    def __init__(self, sub, helps: dict):
        self.sub, self.helps = sub, helps

    def add_parser(self, name, **kw):
        kw.setdefault("help", self.helps[name])
        return self.sub.add_parser(name, **kw)


def _command_of(argv) -> "str | None":
    for a in argv:
        if a in COMMANDS:
            return a
        if not a.startswith("-"):
            return None
    return None


def build_parser(argv=None) -> argparse.ArgumentParser:
    """The parser of ``argv``'s command, with every other command listed by name and help only
    (``argv`` None: every command's full parser)."""
    import argparse  # here, not at the top: main's start-up signal handlers come first
    import importlib

    from bilateral.cosim.cli import HELP as simulate_help

    parser = argparse.ArgumentParser(
        prog="bilateral",
        description="Bilateral sliding-mode predictive compound control (Ren & Wang, 2023): "
        "paper scenarios, FMUs and co-simulation.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    helps = {name: help_ or simulate_help for name, (_, help_) in COMMANDS.items()}
    wanted = _command_of(argv) if argv is not None else None
    for name, (module, _) in COMMANDS.items():
        if argv is not None and name != wanted:
            sub.add_parser(name, help=helps[name], add_help=False)
            continue
        module, _, function = module.partition(":")
        add_parser = getattr(importlib.import_module(module), function or "add_parser")
        kw = {"default_layout": _paper_layout} if name == "simulate" else {}
        add_parser(_Subcommands(sub, helps), **kw)
    return parser


def main(argv: list[str] | None = None) -> int:
    early = _early_stop_signals()  # before the heavy imports of build_parser
    try:
        argv = sys.argv[1:] if argv is None else list(argv)
        parser = build_parser(argv)
        args = parser.parse_args(argv)
    finally:
        _restore_signals(early)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    if args.command != "simulate":
        # slycot before the first FMU library (the master's load hook; bilateral/fmi/preload.py).  A
        # simulate runs no synthesis, and the console script ends it with os._exit: no exit-time abort
        import bilateral.fmi.preload  # noqa: F401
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
