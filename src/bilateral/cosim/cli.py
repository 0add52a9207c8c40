"""``bilateral simulate``: run an SSP with the fixed-step master.

Exit status: 0 done; 2 bad input (SSP, SSV, names, values, options, an
output that must not be written or that another run holds); 3 an FMU failed
(fmi2Discard/Error/Fatal); 4 a ``status`` output became non-zero (diverged);
128 + the signal's number when a stop signal arrived (SIGINT 130, SIGTERM 143,
SIGHUP 129; 130 for a KeyboardInterrupt raised by a hook).  The rows are
streamed to ``--output`` as the run goes; whatever was recorded before a stop
is in it (valid, truncated at a whole row; the sidecar says so).
"""

from __future__ import annotations

import argparse
import sys
import time

from .errors import CosimError, Diverged, FMUError, Interrupted, SimulationStopped, one_line
from .loops import LOOPS

EXIT_INPUT, EXIT_FMU, EXIT_DIVERGED, EXIT_INTERRUPTED = 2, 3, 4, 130
HELP = "co-simulate an SSP (.ssp archive or SSP directory) of FMI 2.0 / 3.0 CS FMUs"


def add_parser(sub, default_layout=None) -> None:
    """The ``simulate`` command.  ``default_layout(result)``: the plot layout when no
    ``--plot-layout`` is given (None: one panel per component), e.g. an application's own figure."""
    p = sub.add_parser(
        "simulate",
        help=HELP,
        description="Co-simulate an SSP with a fixed step (Gauss-Seidel or Jacobi). Start/stop come "
        "from the SSD's DefaultExperiment, the step and coupling from its org.bilateral.cosim "
        "annotation (or the OSP FixedStepAlgorithm one); options override them. "
        "See docs/cosim.md.",
    )
    p.add_argument("ssp", help=".ssp archive, SSP directory, or a .ssd file")
    p.add_argument("--parameter-set", "-p", metavar="P",
                   help="an .ssv file, or NAME of parameters/NAME.ssv (or resources/NAME.ssv) in the SSP")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="C.V=X",
                   help="start value of component C's variable V (repeatable; applied last)")
    p.add_argument("--start", type=float, metavar="T0", help="start time in s")
    p.add_argument("--stop-time", type=float, metavar="T1", help="stop time in s")
    p.add_argument("--step", type=float, metavar="H", help="communication step in s")
    p.add_argument("--coupling", choices=("gauss-seidel", "jacobi"),
                   help="coupling scheme (default: the SSD's annotation, else gauss-seidel)")
    p.add_argument("--order", metavar="A,B,...",
                   help="Gauss-Seidel stepping order, every component once (default: the SSD's "
                   "annotation, else fewest backward connections)")
    p.add_argument("--output", "-o", metavar="OUT.csv",
                   help="stream the recorded signals to OUT.csv, or OUT.parquet (+ OUT.csv.json with "
                   "units and the run's description)")
    p.add_argument("--record", action="append", default=[], metavar="C.V",
                   help="also record this variable (repeatable; glob patterns like 'controller.*')")
    p.add_argument("--plot", metavar="OUT.png",
                   help="draw the recorded signals into an image (from at most 20 000 evenly spaced "
                   "rows: memory stays flat)")
    p.add_argument("--plot-layout", metavar="L",
                   help="registered layout name, module:function, or a .json list of panels")
    p.add_argument("--info", action="store_true",
                   help="print the system (order, per-connection delays, start values) and exit")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", dest="progress", action="store_true", default=None,
                   help="always show the progress bar (default: on a terminal, after 1 s)")
    g.add_argument("--no-progress", dest="progress", action="store_false")
    p.add_argument("--fmu-log", action="store_true", help="echo the FMUs' log messages to stderr")
    p.add_argument("--loop", choices=LOOPS, default=None,
                   help="the step loop: compiled (chunks of steps in C; the default where every FMU is "
                   "FMI 2.0 and no String is recorded), generated (Python generated for the run; the "
                   "default otherwise), or the plain reference loop through fmpy: the same results")
    p.set_defaults(func=run, default_layout=default_layout)


def _say(msg: str) -> None:
    print(f"bilateral: {one_line(msg)}", file=sys.stderr)


class _Count:
    """The sink when no file is written: counts the rows, keeps none."""

    def __init__(self):
        self.rows = 0

    def start(self, dtype) -> None:
        pass

    def write(self, chunk) -> None:
        self.rows += len(chunk)


class _Tee:
    """Rows to the file writer and to the plot's decimated rows (--plot)."""

    def __init__(self, *sinks):
        self.sinks = sinks

    def start(self, dtype) -> None:
        for s in self.sinks:
            s.start(dtype)

    def write(self, chunk) -> None:
        for s in self.sinks:
            s.write(chunk)


def run_inputs(args: argparse.Namespace) -> list:
    """Files and folders the run reads (never replaced by its outputs)."""
    from pathlib import Path

    ssp = Path(args.ssp)
    inputs = [ssp.parent if ssp.suffix.lower() == ".ssd" else ssp]
    if args.parameter_set and Path(args.parameter_set).is_file():
        inputs.append(Path(args.parameter_set))
    return inputs


def run(args: argparse.Namespace) -> int:
    from .outputs import OwnedFolder, TemporariesIn, plain_temp_dir, remove_dead_pid_folders
    from .signals import StopSignals

    # every stop signal, from the start: loading, the run and the writing finish cleanly.  The FMUs
    # extracted for the run (those the FMU cache does not hold) go into a bilateral-run-PID-* folder:
    # what a run killed with SIGKILL left is removed by the next one (its owner lock is free)
    with StopSignals() as stop:  # (the cleanup too: a second signal must not cut it)
        try:  # (a TMPDIR whose path pythonfmu cannot take: /tmp instead)
            base = plain_temp_dir()
        except CosimError as exc:
            _say(f"error: {exc}")
            return EXIT_INPUT
        remove_dead_pid_folders("bilateral-run", base)
        with OwnedFolder("bilateral-run", dir=base) as folder, TemporariesIn(folder.path):
            return _run(args, stop)


def _plot_format(path) -> None:
    """CosimError before the run if matplotlib cannot write the --plot file's format."""
    from pathlib import Path

    from matplotlib.backend_bases import FigureCanvasBase

    kinds = FigureCanvasBase.get_supported_filetypes()
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in kinds:
        raise CosimError(f"plot {path}: {'no file type' if not suffix else f'.{suffix} is not a file type'} "
                         f"matplotlib writes (use one of {', '.join('.' + k for k in sorted(kinds))})")


def _interrupted(stop, what: str) -> int:
    _say(f"interrupted ({stop.name}) {what}; nothing written")
    return 128 + stop.signum


def _run(args: argparse.Namespace, stop) -> int:
    from .outputs import output_target
    from .results import ResultWriter
    from .load import load_system

    try:
        inputs = run_inputs(args)
        if args.plot:
            output_target(args.plot, inputs, what="plot")
            _plot_format(args.plot)
        system = load_system(args.ssp, parameter_set=args.parameter_set, overrides=args.overrides)
    except CosimError as exc:
        _say(f"error: {exc}")
        return EXIT_INPUT
    except KeyboardInterrupt:
        _say("interrupted while loading")
        return EXIT_INTERRUPTED
    with system:
        if stop.hit:
            return _interrupted(stop, "while loading")
        for w in system.warnings:
            _say(f"warning: {w}")
        coupling = args.coupling or system.coupling
        if args.order:
            try:
                system.set_order([n.strip() for n in args.order.split(",") if n.strip()], "--order")
            except CosimError as exc:
                _say(f"error: {exc}")
                return EXIT_INPUT
        if args.info:
            try:
                print(system.describe(coupling))
            except CosimError as exc:
                _say(f"error: {exc}")
                return EXIT_INPUT
            return 0
        writer = None
        if args.output:
            try:
                writer = ResultWriter(args.output, system, inputs=inputs)
            except CosimError as exc:
                _say(f"error: {exc}")
                return EXIT_INPUT
        try:
            return _simulate(args, stop, system, coupling, writer)
        finally:
            if writer is not None:
                writer.abort()  # (a no-op once finished) no temporary file, no lock left


def _simulate(args, stop, system, coupling, writer) -> int:
    from .master import ft, run_plan
    from .plan import plan_run
    from .progress import ProgressBar
    from .results import Decimated, plot_result
    from .rows import result_units

    memory = Decimated() if args.plot else None  # flat memory: every k-th row, k doubling
    counter = _Count()
    sinks = [s for s in (writer, memory) if s is not None] or [counter]
    sink = sinks[0] if len(sinks) == 1 else _Tee(*sinks)
    bar = ProgressBar(force=bool(args.progress)) if args.progress is not False else None
    echo = (lambda m: print(m, file=sys.stderr)) if args.fmu_log else None
    tic = time.perf_counter()
    stopped: SimulationStopped | None = None
    rows = 0
    try:
        plan = plan_run(system, start=args.start, stop=args.stop_time, step=args.step, coupling=coupling,
                        record=args.record)
        rows = run_plan(plan, progress=bar, fmu_log=echo, sink=sink, loop=args.loop)
    except CosimError as exc:
        _say(f"error: {exc}")
        return EXIT_INPUT
    except SimulationStopped as exc:
        stopped, rows = exc, exc.rows
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - tic
    t0, h = plan.t0, plan.h
    if isinstance(stopped, Interrupted) and rows >= plan.n + 1:
        # the signal came after the last step had been computed: every row is there, the run is
        # complete (as the file, the sidecar and the message say); 128 + N below says it came
        stopped = None
    # the outcome is decided HERE, once: what the sidecar records is what the message and the exit
    # code say.  A signal arriving after this (while the output is written, e.g. Parquet's final
    # conversion) cuts nothing and changes none of the three (it is named in the message).
    signum = stop.signum
    t1 = system.stop_time if args.stop_time is None else args.stop_time  # as given
    meta = {
        "ssp": str(system.path), "system": system.name, "coupling": plan.coupling,
        "order": [c.name for c in plan.order], "start": t0, "stop": t1, "step": h,
        "parameter_set": system.parameter_set,
        "overrides": {k: v for k, v in system.overrides},
        "rows": int(rows),
        "stopped": stopped.reason if stopped else None,
        "stopped_at": stopped.time if stopped else None,
        "message": str(stopped) if stopped else None, "wall_time_s": round(wall, 4),
        "signal": _signal_name(signum),
    }
    wrote = ""
    try:
        if writer is not None:
            writer.finish(meta, complete=stopped is None)
            trunc = " (truncated)" if stopped else ""
            wrote = f"wrote {rows} rows{trunc} to {args.output}"
        if args.plot and memory is not None and rows and not stop.hit:
            result = memory.result()
            layout = args.plot_layout
            if layout is None and getattr(args, "default_layout", None) is not None:
                layout = args.default_layout(result)
            plot_result(result, args.plot, layout=layout, units=result_units(system, result),
                        title=f"{system.name} ({coupling}, h = {h} s)")
            wrote += (", " if wrote else "") + f"plot {args.plot}"
    except CosimError as exc:
        _say(f"error: {exc}")
        return EXIT_INPUT
    tail = f"; {wrote}" if wrote else ("; nothing written (no --output)" if not args.output else "")
    if isinstance(stopped, Interrupted):
        _say(f"{stopped}{tail}")
        return 128 + signum if signum is not None else EXIT_INTERRUPTED
    if isinstance(stopped, Diverged):
        _say(f"{stopped}{tail}")
        return EXIT_DIVERGED
    if isinstance(stopped, FMUError):
        _say(f"error: {stopped}{tail}")
        return EXIT_FMU
    n = rows - 1
    span = n * h
    rt = f", {span / wall:.0f}x real time" if wall > 0 else ""
    done = (f"simulated {system.name!r} {ft(t0)}..{ft(t0 + span)} s: {n} steps of {ft(h)} s ({coupling}, "
            f"{len(system.components)} FMUs) in {wall:.3f} s{rt}{tail}")
    if signum is not None:  # arrived after the last step: nothing was cut (the sidecar names it)
        _say(f"{done} (complete; {_signal_name(signum)} arrived after the last step)")
        return 128 + signum
    if stop.hit:  # arrived while the output was written: nothing cut, nothing recorded
        _say(f"{done} (complete; {stop.name} arrived after the output was written)")
    else:
        _say(done)
    return 0


def _signal_name(signum):
    import signal

    return signal.Signals(signum).name if signum is not None else None
