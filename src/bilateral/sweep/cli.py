"""``bilateral sweep CAMPAIGN``: run a campaign file on dask.distributed (or serially).

Exit status: 0 the campaign finished (diverged or failed samples are rows of
the table, not errors); 2 bad input (campaign file, SSP, names, options),
one line ``bilateral: error: ...``; 128 + the signal's number when a stop signal
arrived (SIGINT 130, SIGTERM 143, SIGHUP 129; 130 for a KeyboardInterrupt raised by
a hook), as ``bilateral simulate``: the journal keeps every finished sample (run the
same command again to resume), the table, summary and plot of a previous run stay as
they were, and no temporary file or folder is left.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

EXIT_INPUT, EXIT_INTERRUPTED = 2, 130


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sweep",
        description="Run every sample of a campaign file (TOML: SSP, base parameter set, varied "
        "variables, samples, seed, metrics) as one co-simulation, on a local dask cluster (default) "
        "or an existing one; write the results table, a summary and a plot. Finished samples are "
        "journalled next to --out, so an interrupted campaign resumes where it stopped. "
        "See docs/sweep.md.",
    )
    p.add_argument("campaign", help="campaign file (.toml), e.g. ssp/campaigns/plant-uncertainty.toml")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", "-w", type=int, metavar="N",
                   help=f"local worker processes (default: the CPU count, {os.cpu_count() or 1}); "
                   "0 runs serially in this process")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing dask cluster, e.g. tcp://127.0.0.1:8786 (the workers need the "
                   "bilateral package; the SSP is sent to them)")
    p.add_argument("--out", "-o", metavar="OUT.parquet",
                   help="results table, .parquet or .csv (default: results/CAMPAIGN.parquet); the "
                   "journal (OUT.journal.jsonl), summary (.summary.json) and plot (.png) go next to it")
    p.add_argument("--ssp", metavar="PATH", help="use this SSP instead of the campaign's")
    p.add_argument("--stop-time", type=float, metavar="T1",
                   help="override the campaign's stop time (a different campaign hash)")
    p.add_argument("--fresh", action="store_true",
                   help="discard an existing journal at --out instead of resuming from it")
    p.add_argument("--no-plot", action="store_true", help="do not draw the summary plot")
    p.add_argument("--restart-every", type=int, metavar="N",
                   help="restart each dask worker process after N samples (default: 200 when the SSP "
                   "holds pythonfmu FMUs, whose memory grows with every instance; never for native "
                   "ones); 0: never")
    pg = p.add_mutually_exclusive_group()
    pg.add_argument("--progress", dest="progress", action="store_true", default=None,
                    help="always show the progress bar (default: on a terminal)")
    pg.add_argument("--no-progress", dest="progress", action="store_false")
    p.set_defaults(func=run)


def _say(msg: str) -> None:
    from bilateral.cosim.errors import one_line

    print(f"bilateral: {one_line(msg)}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from bilateral.cosim.signals import StopSignals

    # every stop signal, from the start, as ``bilateral simulate`` handles them: a signal only
    # sets a flag, checked between samples (dask) or between chunks of steps (serial: the master)
    with StopSignals() as stop:
        return _run(args, stop)


def _run(args: argparse.Namespace, stop) -> int:
    from .campaign import CampaignError, load_campaign
    from .runner import lock_out

    try:
        campaign = load_campaign(args.campaign)
        if args.stop_time is not None:
            if not args.stop_time > 0:
                raise CampaignError(f"--stop-time {args.stop_time!r} must be > 0")
            campaign.stop_time = float(args.stop_time)
            if campaign.steady_state is not None and campaign.steady_state >= campaign.stop_time:
                campaign.steady_state = None  # metrics over the second half of the shorter run
        workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
        if workers < 0:
            raise CampaignError(f"--workers {workers}: must be >= 0")
        out = Path(args.out) if args.out else Path("results") / f"{Path(args.campaign).stem}.parquet"
        if out.suffix.lower() not in (".parquet", ".csv"):
            raise CampaignError(f"--out {out}: the file name must end in .parquet or .csv")
        if args.ssp is not None:
            campaign.ssp = str(args.ssp)
        held = lock_out(out, campaign)  # the journal, table, summary and plot: one sweep at a time
    except CampaignError as exc:
        _say(f"error: {exc}")
        return EXIT_INPUT
    if held.dead_pid is not None or held.removed:
        who = f" (pid {held.dead_pid})" if held.dead_pid is not None else ""
        gone = f", {len(held.removed)} temporary file(s) of it removed" if held.removed else ""
        _say(f"note: the last sweep on {out} was killed{who}: its journal is kept{gone}")
    if stop.hit:
        held.release()
        return _interrupted(stop, campaign, out)
    try:
        return _sweep(args, campaign, out, workers, stop)
    finally:
        held.release()


def _interrupted(stop, campaign, out, report=None) -> int:
    from .runner import journal_path

    done = f" after {report} of {campaign.n_samples} samples" if report is not None else ""
    sig = f" ({stop.name})" if stop.hit else ""
    _say(f"interrupted{done}{sig}; finished samples are in {journal_path(out)}: run the same command "
         "again to resume")
    return 128 + stop.signum if stop.hit else EXIT_INTERRUPTED


def _sweep(args, campaign, out, workers, stop) -> int:
    from .campaign import CampaignError
    from .runner import SweepProgress, rows, run_campaign, status_counts
    from .summary import format_summary, plot_summary, summarize, summary_paths

    bar = SweepProgress(force=bool(args.progress)) if args.progress is not False else None
    try:
        report = run_campaign(campaign, out, workers=workers, scheduler=args.scheduler, ssp=args.ssp,
                              fresh=args.fresh, progress=bar, lock=False,
                              restart_every=args.restart_every)
    except CampaignError as exc:
        if bar is not None:
            bar.close()
        _say(f"error: {exc}")
        return EXIT_INPUT
    except KeyboardInterrupt as exc:
        if bar is not None:
            bar.close()
        return _interrupted(stop, campaign, out, getattr(exc, "finished", None))
    if bar is not None:
        bar.close()
    table = rows(campaign, report.records)
    s = summarize(campaign, table)
    js, png = summary_paths(out)
    import json

    from bilateral.cosim.outputs import remove, temporary

    tmp = temporary(js, ".tmp")
    try:
        tmp.write_text(json.dumps(s, indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, js)
    finally:
        remove(tmp)
    files = [str(out), str(js)]
    if not args.no_plot:
        plot_summary(campaign, table, png)
        files.append(str(png))
    print(format_summary(s, campaign))
    counts = status_counts(report.records)
    how = (f"on {report.workers} dask worker{'s' if report.workers != 1 else ''}" if report.workers
           else "serially" if report.computed else "nothing to run")
    rate = f", {report.computed / report.wall_s:.2f} samples/s" if report.computed and report.wall_s > 0 else ""
    _say(f"sweep {campaign.name!r}: {len(report.records)} samples ({report.computed} run {how}, "
         f"{report.reused} from the journal) in {report.wall_s:.1f} s{rate}; "
         + ", ".join(f"{k} {v}" for k, v in counts.items() if v) + f"; wrote {', '.join(files)}"
         + (f" (complete; {stop.name} arrived after the last sample)" if stop.hit else ""))
    return 128 + stop.signum if stop.hit else 0
