"""Command-line interface: ``bilateral <command> ...`` (also ``python -m bilateral``)."""

from __future__ import annotations

import argparse
import os
import sys


def _paper_layout(result):
    """The project's SSP gets the paper's figure layout (``bilateral simulate --plot``)."""
    from bilateral.project.layout import default_layout

    return default_layout(result)


def build_parser() -> argparse.ArgumentParser:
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
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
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
