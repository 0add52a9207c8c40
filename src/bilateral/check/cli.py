"""``bilateral check CHECKS.toml``: run the cases of a checks file, judge their requirements and
references, write what CI reads.

Exit status (:data:`EXIT_CODES`): 0 every check passes; 1 any fails (a violated requirement, a
reference outside its tube, a run that stopped early); 2 bad input (the checks file, a system, a
parameter set, a signal name, a missing reference: ``bilateral: error: FILE:LINE: reason``, and
nothing is written); 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from bilateral.cosim.cli import EXIT_INPUT, EXIT_INTERRUPTED

EXIT_PASS, EXIT_FAIL = 0, 1
#: the exit codes of ``bilateral check`` (one source: the docs table is tested against it)
EXIT_CODES = {
    EXIT_PASS: "every check passes",
    EXIT_FAIL: "a check fails: a requirement is violated, a reference leaves its tube, or a run stopped early "
               "(diverged, an FMU error)",
    EXIT_INPUT: "bad input: the checks file (`FILE:LINE: reason`), a system, a parameter set, a signal, "
                "a missing reference, an option; nothing is written",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C); nothing is written",
}


def add_parser(sub) -> None:
    p = sub.add_parser(
        "check",
        description="Run every case of CHECKS.toml, judge its requirements and references; exit 0 when "
        "every check passes, 1 when any fails, 2 on bad input. See docs/check.md.",
    )
    p.add_argument("checks", help="the checks file (TOML)")
    p.add_argument("--junit", metavar="FILE.xml", help="write JUnit XML (one testcase per check)")
    p.add_argument("--summary", metavar="FILE.md", help="write a Markdown table (e.g. $GITHUB_STEP_SUMMARY)")
    p.add_argument("--report", metavar="DIR", help="write DIR/index.html and one PNG per failed check")
    p.add_argument("--update-references", action="store_true",
                   help="write every reference from this run and print what moved by how much")
    p.add_argument("--jobs", "-j", type=int, default=1, metavar="N", help="run cases in N local processes")
    p.add_argument("--scheduler", metavar="ADDR",
                   help="run the cases on the Dask cluster at ADDR (tcp://host:8786), as bilateral sweep "
                   "--scheduler; its workers must see the checks file's paths")
    p.add_argument("--var", action="append", default=[], metavar="NAME=VALUE",
                   help="set ${NAME} in the checks file's paths (repeatable; overrides [vars])")
    p.add_argument("--case", action="append", default=[], metavar="GLOB",
                   help="run only the cases whose name matches (repeatable)")
    p.add_argument("--quiet", "-q", action="store_true", help="print only failures and the tally")
    p.set_defaults(func=run)


def _say(msg: str) -> None:
    print(f"bilateral: {msg}", file=sys.stderr)


def parse_vars(items) -> dict:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"--var {item!r}: give NAME=VALUE")
        out[name.strip()] = value
    return out


def select(cases, patterns) -> list:
    import fnmatch

    if not patterns:
        return cases
    return [c for c in cases if any(fnmatch.fnmatchcase(c.name, p) for p in patterns)]


def run_cases(cases, jobs: int = 1, references: bool = True, scheduler: str | None = None) -> list:
    """The :class:`~bilateral.check.run.CaseResult` of every case, in the cases' order whatever
    ``jobs`` or ``scheduler`` (a Dask cluster's address) (ChecksFileError: the first bad input in
    that order)."""
    from .checksfile import ChecksFileError
    from .run import run_case, run_case_in_worker, worker_init

    if scheduler:
        from bilateral.sweep.runner import dask_client

        with dask_client(1, scheduler) as (client, _):
            futures = client.map(run_case_in_worker, cases, [references] * len(cases), pure=False,
                                 key=[f"bilateral-check-{i}-{c.name}" for i, c in enumerate(cases)])
            out = client.gather(futures)
    elif jobs <= 1 or len(cases) <= 1:
        return [run_case(c, references) for c in cases]
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        ctx = multiprocessing.get_context("forkserver")
        with ProcessPoolExecutor(max_workers=min(jobs, len(cases)), mp_context=ctx, initializer=worker_init) as pool:
            out = list(pool.map(run_case_in_worker, cases, [references] * len(cases)))
    for r in out:
        if isinstance(r, tuple):
            raise ChecksFileError(r[1], r[2], r[3])
    return out


def _import_matplotlib() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.figure  # noqa: F401
    import matplotlib.backends.backend_agg  # noqa: F401


def run(args: argparse.Namespace) -> int:
    from .checksfile import ChecksFileError, load_checks

    tic = time.perf_counter()
    if args.report:  # matplotlib's import (about 1 s) overlaps the runs instead of following them
        import threading

        threading.Thread(target=_import_matplotlib, daemon=True).start()
    if args.jobs < 1:
        _say(f"error: --jobs {args.jobs}: at least 1")
        return EXIT_INPUT
    try:
        cases = select(load_checks(args.checks, parse_vars(args.var)), args.case)
        if not cases:
            raise ChecksFileError(args.checks, None, f"no case matches --case {' '.join(args.case)}")
        results = run_cases(cases, args.jobs, references=not args.update_references, scheduler=args.scheduler)
        updates = references_to_write(results) if args.update_references else []
    except (ChecksFileError, ValueError) as exc:
        _say(f"error: {exc}")
        return EXIT_INPUT
    except KeyboardInterrupt:
        _say("interrupted; nothing written")
        return EXIT_INTERRUPTED
    return finish(args, results, updates, time.perf_counter() - tic)


def references_to_write(results) -> list:
    """[(file, text, lines)] of every reference of every case (from their runs)."""
    from .reference import update_reference

    out = []
    for r in results:
        if r.result is None:
            continue
        for ref in r.case.references:
            out.extend(update_reference(r.case, ref, r.result))
    return out


def finish(args, results, updates, wall: float) -> int:
    from .outputs import junit_xml, summary_markdown, write_report, write_text
    from .reference import write_atomic

    for file, text, lines in updates:
        write_atomic(Path(file), text)
        for line in lines:
            print(line)
    if updates:  # the references now hold this run: judge them again against it
        from .run import CaseResult
        from .reference import compare_reference

        results = [CaseResult(r.case, [v for v in r.verdicts if v.kind != "reference"]
                              + [v for ref in r.case.references for v in compare_reference(r.case, ref, r.result)]
                              if r.result is not None else r.verdicts, r.rows, r.stopped, r.wall_s, r.result)
                   for r in results]
    verdicts = [v for r in results for v in r.verdicts]
    failed = [v for v in verdicts if not v.passed]
    for v in verdicts:
        if not v.passed or not args.quiet:
            print(f"{'FAIL' if not v.passed else 'pass'}  {v.case}  {v.kind}: {v.name}  {v.message}")
    try:
        if args.junit:
            write_text(args.junit, junit_xml(results))
        if args.summary:
            write_text(args.summary, summary_markdown(results))
        if args.report:
            write_report(results, args.report)
    except OSError as exc:
        _say(f"error: cannot write: {exc}")
        return EXIT_INPUT
    _say(f"check {args.checks}: {len(verdicts) - len(failed)} of {len(verdicts)} checks pass in "
         f"{len(results)} cases ({wall:.2f} s)")
    return EXIT_FAIL if failed else EXIT_PASS
