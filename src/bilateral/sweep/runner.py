"""Run a campaign: serially in this process, or on dask.distributed; journal; results table.

Execution.  ``workers=0`` runs every sample in this process (the reference
run).  Otherwise the samples go to a dask.distributed cluster, one task per
sample: an embedded ``LocalCluster`` of ``workers`` processes with one thread
each (pythonfmu FMUs run their Python code holding the GIL, so threads would
not run in parallel), or an existing cluster at ``scheduler``.  The SSP's
bytes go to every worker once, in a worker plugin (no shared file system needed;
a restarted worker gets them again);
each worker thread unpacks and loads the system once
(:func:`bilateral.sweep.worker.cached_system`) and runs sample after sample
on it.

Journal.  Every finished sample is appended as one JSON line to
``OUT.journal.jsonl`` (flushed and fsynced) as soon as it arrives; the first
line names the campaign hash.  A run with the same campaign (same hash)
skips the samples already in the journal -- except ``crashed`` ones (their
worker process died: they run again) -- so an interrupted campaign resumes
where it stopped; a journal of another campaign is refused unless
``fresh=True``.  The table (``OUT``: ``.parquet`` or ``.csv``) is written at
the end from the journal, sorted by sample index: it holds only
deterministic columns (sample, varied values, metrics, status, message), so
the same campaign gives an identical table.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

from bilateral.cosim.errors import CosimError
from bilateral.cosim.progress import ProgressBar
from bilateral.cosim.signals import StopSignals, stop_signals_kept_from_children
from bilateral.cosim.outputs import OutputLock, output_target, remove, temporary

from .campaign import FORMAT, Campaign, CampaignError, ssp_digest
from .worker import STATUSES, Shipped, ShipSSP, SystemSpec, run_sample

JOURNAL_SUFFIX = ".journal.jsonl"


@dataclass
class RunReport:
    """What :func:`run_campaign` did."""

    campaign: Campaign
    records: list  # every sample's record, by index
    computed: int  # samples run now
    reused: int  # samples taken from the journal
    wall_s: float
    workers: int  # 0 = serial
    out: Optional[Path] = None
    journal: Optional[Path] = None
    files: list = field(default_factory=list)


# ------------------------------------------------------------------ prepare
#: samples after which a dask worker restarts when the SSP holds pythonfmu FMUs (``restart_every=None``)
RESTART_EVERY_PYTHONFMU = 200

#: dask settings of an embedded cluster's workers, given to their nannies (so a worker restarted
#: later gets them too; ``dask.config.set`` around the start would reach only the first ones).
#: No statistical profiler: it keeps a call tree of every second of a worker's work for the last
#: ``low-level-log-length`` seconds, for a dashboard nobody is shown (a worker grew by 30 MB over
#: 3000 native samples with it); the internal logs (transitions, stimuli, transfers) 100 entries
#: long instead of 1000.  Dotted keys: the worker sets each leaf, not a whole subtree.
#: docs/sweep.md, "Memory of a worker".
EMBEDDED_WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                          "distributed.admin.low-level-log-length": 100}


def prepare(campaign: Campaign, ssp: Optional[str] = None) -> tuple:
    """Load the base system once here (checks every name, gives nominal values); return
    (campaign resolved, SystemSpec, ssp path)."""
    from .worker import has_pythonfmu

    from bilateral.cosim import load_system
    from bilateral.cosim.errors import CosimError

    if ssp is not None:
        campaign.ssp = str(ssp)
    path = campaign.ssp_path()
    if not path.exists():
        raise CampaignError(f"{campaign._where}: SSP {path} not found (build it: python build_fmu.py --out dist)")
    campaign.ssp_digest = ssp_digest(path)
    ps = campaign.parameter_set
    try:
        system = load_system(path, parameter_set=ps, overrides=dict(campaign.fixed))
    except CosimError as exc:
        raise CampaignError(f"{campaign._where}: {exc}")
    with system:
        campaign.resolve(system)
        pythonfmu = has_pythonfmu(system)
    ps_bytes = None
    if ps is not None and Path(ps).is_file():
        ps_bytes = Path(ps).read_bytes()
    spec = SystemSpec(ssp_name=path.name if path.is_file() else str(path), ssp_digest=campaign.ssp_digest,
                      parameter_set=ps, ps_bytes=ps_bytes, fixed=tuple(sorted(campaign.fixed.items())),
                      start=None, stop=campaign.stop_time, step=campaign.step, coupling=campaign.coupling,
                      t_ss=campaign.t_ss, pythonfmu=pythonfmu)
    return campaign, spec, path


# ------------------------------------------------------------------ journal
def journal_path(out: Path) -> Path:
    return Path(str(out) + JOURNAL_SUFFIX)


def read_journal(path: Path, digest: str, fresh: bool = False) -> dict:
    """{index: record} of a journal for campaign ``digest`` (CampaignError if another campaign's)."""
    if not path.exists() or fresh:
        return {}
    done: dict = {}
    with open(path, encoding="utf-8") as fh:
        lines = fh.read().splitlines()
    if not lines:
        return {}
    try:
        head = json.loads(lines[0])
    except json.JSONDecodeError:
        head = {}
    if head.get("journal") != FORMAT:
        raise CampaignError(f"{path} is not a sweep journal; remove it or run with --fresh")
    if head.get("campaign_hash") != digest:
        raise CampaignError(f"{path} belongs to another campaign (hash {head.get('campaign_hash')}, this one "
                            f"{digest}): the campaign, the SSP or a setting changed; run with --fresh to "
                            "discard it, or choose another --out")
    for line in lines[1:]:
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:  # a line cut by a crash: that sample is run again
            continue
        if isinstance(rec, dict) and isinstance(rec.get("index"), int):
            done[rec["index"]] = rec
    return done


class Journal:
    def __init__(self, path: Path, campaign: Campaign, fresh: bool):
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        new = fresh or not path.exists() or path.stat().st_size == 0
        if not new:  # a crash may have cut the last line: end it so the next record parses
            with open(path, "rb") as fh:
                fh.seek(-1, os.SEEK_END)
                cut = fh.read(1) != b"\n"
        self.fh = open(path, "w" if new else "a", encoding="utf-8")
        if new:
            self._write({"journal": FORMAT, "campaign_hash": campaign.digest, "campaign": campaign.name,
                         "samples": campaign.n_samples})
        elif cut:
            self.fh.write("\n")

    def _write(self, obj: dict) -> None:
        self.fh.write(json.dumps(obj, separators=(",", ":"), allow_nan=False) + "\n")
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def add(self, rec: dict) -> None:
        self._write(rec)

    def close(self) -> None:
        self.fh.close()


# -------------------------------------------------------------------- table
def table_columns(campaign: Campaign) -> list:
    """(name, kind) of the table's columns: sample, varied values, metrics, status, message."""
    cols = [("sample", "int")]
    for v in campaign.variables:
        cols.append((v.name, "int" if v.type == "Integer" else ("bool" if v.type == "Boolean" else (
            "str" if v.type == "String" else "float"))))
    for m in campaign.metrics:
        cols.append((m, "bool" if m == "diverged" else "float"))
    cols += [("status", "str"), ("message", "str")]
    return cols


def rows(campaign: Campaign, records: list) -> list:
    """One dict per sample (table columns only), by index."""
    out = []
    for rec in sorted(records, key=lambda r: r["index"]):
        row = {"sample": rec["index"]}
        row.update({v.name: rec["values"].get(v.name) for v in campaign.variables})
        m = rec.get("metrics") or {}
        for name in campaign.metrics:
            if name == "diverged":
                row[name] = (rec["status"] == "diverged") if rec["status"] in ("ok", "diverged") else None
            else:
                row[name] = m.get(name)
        row["status"] = rec["status"]
        row["message"] = rec.get("message") or ""
        out.append(row)
    return out


def write_table(path: Path, campaign: Campaign, records: list) -> Path:
    """Write the results table (``.parquet`` or ``.csv`` by suffix) atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = table_columns(campaign)
    data = rows(campaign, records)
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".csv"):
        raise CampaignError(f"--out {path}: the file name must end in .parquet or .csv")
    tmp = temporary(path, ".tmp")  # unique per run: two writers never share it
    try:
        _write_table_file(tmp, suffix, campaign, cols, data)
        os.replace(tmp, path)
    finally:
        remove(tmp)
    return path


def _write_table_file(tmp: Path, suffix: str, campaign: Campaign, cols: list, data: list) -> None:
    if suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        types = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "str": pa.string()}
        arrays = [pa.array([r[n] for r in data], type=types[k]) for n, k in cols]
        meta = {"bilateral.sweep": json.dumps({"format": FORMAT, "campaign": campaign.name,
                                               "campaign_hash": campaign.digest, "seed": campaign.seed,
                                               "samples": campaign.n_samples}, sort_keys=True)}
        table = pa.Table.from_arrays(arrays, names=[n for n, _ in cols]).replace_schema_metadata(meta)
        pq.write_table(table, tmp)
    elif suffix == ".csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([n for n, _ in cols])
        for r in data:
            w.writerow([_csv_cell(r[n]) for n, _ in cols])
        tmp.write_text(buf.getvalue(), encoding="utf-8")


def _csv_cell(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return v


def read_table(path) -> list:
    """The table back as a list of dicts (tests, summaries of an existing file)."""
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pylist()
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# ---------------------------------------------------------------- executors
def _error_record(index: int, values: dict, status: str, message: str) -> dict:
    return {"index": index, "values": values, "status": status, "message": message, "metrics": None}


class SweepInterrupted(KeyboardInterrupt):
    """A stop signal (or a KeyboardInterrupt from a hook) stopped the campaign; ``finished``:
    the samples in the journal then."""

    finished: Optional[int] = None


def _check_stop() -> None:
    """Raise KeyboardInterrupt when a stop signal arrived: the command's
    :class:`bilateral.cosim.signals.StopSignals` (installed by ``bilateral sweep``, as by
    ``bilateral simulate``) only sets a flag, so the campaign looks at it between samples."""
    stop = StopSignals.active
    if stop is not None and stop.hit:
        raise SweepInterrupted(f"interrupted ({stop.name})")


def _run_serial(spec, ssp_path, todo, on_result):
    from . import worker

    try:
        for index, values in todo:
            _check_stop()
            on_result(run_sample(spec, str(ssp_path), index, values))
    finally:
        worker.release()
    return 0


@contextmanager
def dask_client(workers: int, scheduler: Optional[str] = None):
    """``with dask_client(workers, scheduler) as (client, embedded):`` a client of the cluster at
    ``scheduler``, or (``embedded`` True) of a new ``LocalCluster`` of ``workers`` processes with one
    thread each, on this machine only, closed at the end.  The embedded cluster's workers (also
    the ones restarted later) leave every stop signal sent to the whole process group to this
    process
    (:func:`~bilateral.cosim.signals.stop_signals_kept_from_children`) and run with
    :data:`EMBEDDED_WORKER_CONFIG`."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise CampaignError(f"--scheduler {scheduler}: cannot connect ({exc})")
        try:
            yield client, False
        finally:
            client.close()
        return
    cluster = None
    try:
        # the workers' own logs only from CRITICAL: a sample's failure comes back as its row, and a stop
        # closing the cluster under load made a worker log a heartbeat to the closed scheduler at ERROR,
        # a traceback where the stop's one line should stand
        with stop_signals_kept_from_children():
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL,
                                   config=EMBEDDED_WORKER_CONFIG)
            client = Client(cluster)
        try:
            yield client, True
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


def _run_dask(spec, ssp_path, todo, on_result, workers, scheduler, campaign, restart_every=0):
    """Run ``todo`` on dask; return the number of workers.  ``restart_every`` > 0 (an embedded
    cluster only): the samples go in waves of ``restart_every`` per worker, and between two
    waves ``Client.restart`` gives every worker a fresh process (its nanny starts it; the SSP
    comes back with the :class:`ShipSSP` plugin): the memory pythonfmu FMUs leak per instance
    is freed with the process."""
    with dask_client(workers, scheduler) as (client, embedded):
        n_workers = len(client.scheduler_info(n_workers=-1)["workers"]) if not embedded else workers
        if Path(ssp_path).is_file():  # every worker gets the bytes, also one restarted later
            client.register_plugin(ShipSSP(spec.ssp_digest, Path(ssp_path).read_bytes()))
            blob = Shipped(spec.ssp_digest)
        else:  # an SSP folder: by path (the workers share this file system)
            blob = str(ssp_path)
        wave = restart_every * max(1, n_workers) if restart_every and embedded else len(todo)
        for start in range(0, len(todo), max(1, wave)):
            if start:
                _check_stop()
                client.restart()  # no task in flight: the previous wave is done
            _run_wave(client, spec, blob, todo[start:start + wave], on_result, campaign)
        return n_workers


def _run_wave(client, spec, blob, todo, on_result, campaign) -> None:
    from distributed import as_completed
    from distributed.client import FutureCancelledError

    try:
        from distributed.scheduler import KilledWorker
    except ImportError:  # pragma: no cover
        from distributed import KilledWorker

    futures, values_of = [], {}
    try:
        for index, values in todo:
            key = f"bilateral-sweep-{campaign.digest}-{index}"
            values_of[key] = (index, values)
            futures.append(client.submit(run_sample, spec, blob, index, values, key=key, pure=False))
        done = as_completed(futures)
        while not done.is_empty() or done.has_ready():
            _check_stop()
            if not done.has_ready():  # a signal only sets a flag: wait in short slices
                time.sleep(0.05)
                continue
            fut = next(done)
            index, values = values_of[fut.key]
            try:
                rec = fut.result()
            except KilledWorker as exc:
                rec = _error_record(index, values, "crashed",
                                    f"the worker process died running this sample ({exc})")
            except FutureCancelledError:
                continue
            except Exception as exc:
                rec = _error_record(index, values, "error", f"{type(exc).__name__}: {exc}")
            on_result(rec)
            fut.release()
    finally:
        for f in futures:
            if not f.done():
                f.cancel()


# ---------------------------------------------------------------------- run
def run_campaign(campaign: Campaign, out=None, *, workers: int = 2, scheduler: Optional[str] = None,
                 ssp: Optional[str] = None, fresh: bool = False, progress: Optional[Callable] = None,
                 on_result: Optional[Callable] = None, indices=None, lock: bool = True,
                 restart_every: Optional[int] = None) -> RunReport:
    """Run (or resume) a campaign.  ``out``: the table path (None: no files, nothing resumed).

    ``workers = 0``: serial, in this process.  ``scheduler``: an existing dask
    cluster's address (``workers`` is then ignored).  ``progress(done, total,
    failed, elapsed)`` after every sample; ``on_result(record)`` too (it may
    raise KeyboardInterrupt to stop: the journal keeps what finished).
    ``indices``: run only these sample indices (default all).
    ``lock``: hold ``out``'s lock (see :func:`lock_out`) while the journal and the table are written
    (False: the caller holds it).  ``restart_every``: see :func:`prepare` (dask only).
    """
    tic = time.perf_counter()
    from .worker import remove_dead_process_dirs

    remove_dead_process_dirs()  # what serial runs killed with SIGKILL left in the temporary directory
    campaign, spec, ssp_path = prepare(campaign, ssp)
    if restart_every is None:
        restart_every = RESTART_EVERY_PYTHONFMU if spec.pythonfmu else 0
    if restart_every < 0:
        raise CampaignError(f"--restart-every {restart_every}: must be >= 0 (0: never)")
    values = campaign.sample_values()
    wanted = range(len(values)) if indices is None else sorted(set(int(i) for i in indices))
    for i in wanted:
        if not 0 <= i < len(values):
            raise CampaignError(f"sample index {i} out of range 0..{len(values) - 1}")
    out = Path(out) if out is not None else None
    if out is not None and out.suffix.lower() not in (".parquet", ".csv"):
        raise CampaignError(f"--out {out}: the file name must end in .parquet or .csv")
    held = lock_out(out, campaign) if out is not None and lock else None
    try:
        return _run_campaign(campaign, out, spec, ssp_path, values, wanted, tic, workers, scheduler, fresh,
                             progress, on_result, restart_every)
    finally:
        if held is not None:
            held.release()


def lock_out(out: Path, campaign: Campaign) -> OutputLock:
    """The lock of a campaign's ``out`` (its journal, table, summary and plot): a second sweep on
    the same ``out`` is refused with one line (CampaignError).  Also refuses an ``out`` that is an
    input of the campaign (its file, SSP or parameter set), read-only, or not a regular file."""
    inputs = [getattr(campaign, "path", None), campaign.ssp_path()]
    if campaign.parameter_set and Path(str(campaign.parameter_set)).is_file():
        inputs.append(Path(str(campaign.parameter_set)))
    try:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CampaignError(f"--out {out}: cannot create its folder ({exc.strerror})")
    try:
        target = output_target(out, inputs, what="--out")
        for p in [journal_path(out)]:
            output_target(p, inputs, what="journal")
        from .summary import summary_paths

        # a dead sweep's temporary files next to out, its summary and plot go (docs/sweep.md)
        return OutputLock(target, what="--out", related=summary_paths(target))
    except CosimError as exc:
        raise CampaignError(str(exc))


def _run_campaign(campaign, out, spec, ssp_path, values, wanted, tic, workers, scheduler, fresh, progress,
                  on_result, restart_every=0) -> RunReport:
    jpath = journal_path(out) if out is not None else None
    done = read_journal(jpath, campaign.digest, fresh) if jpath is not None else {}
    # a sample whose worker died ("crashed") is run again: the crash may not be the sample's fault
    done = {i: r for i, r in done.items() if 0 <= i < len(values) and r.get("status") != "crashed"}
    journal = Journal(jpath, campaign, fresh) if jpath is not None else None
    records = {i: done[i] for i in wanted if i in done}
    reused = len(records)
    todo = [(i, values[i]) for i in wanted if i not in done]
    total = len(wanted)
    state = {"failed": sum(1 for r in records.values() if r["status"] not in ("ok",))}

    def got(rec: dict) -> None:
        records[rec["index"]] = rec
        if journal is not None:
            journal.add(rec)
        if rec["status"] != "ok":
            state["failed"] += 1
        if progress is not None:
            progress(len(records), total, state["failed"], time.perf_counter() - tic)
        if on_result is not None:
            on_result(rec)

    n_workers = 0
    try:
        if progress is not None:
            progress(len(records), total, state["failed"], time.perf_counter() - tic)
        if todo:
            if workers == 0 and not scheduler:
                _run_serial(spec, ssp_path, todo, got)
            else:
                if not scheduler and workers < 1:
                    raise CampaignError(f"--workers {workers}: give 0 (serial) or more")
                n_workers = _run_dask(spec, ssp_path, todo, got, workers, scheduler, campaign, restart_every)
    except KeyboardInterrupt as exc:
        if not isinstance(exc, SweepInterrupted):
            exc = SweepInterrupted(str(exc) or "interrupted")
        exc.finished = len(records)
        raise exc from None
    finally:
        if journal is not None:
            journal.close()
    recs = [records[i] for i in wanted]
    report = RunReport(campaign, recs, computed=len(todo), reused=reused, wall_s=time.perf_counter() - tic,
                       workers=n_workers, out=out, journal=jpath)
    if out is not None:
        report.files.append(write_table(out, campaign, recs))
    return report


def status_counts(records: list) -> dict:
    out = {s: 0 for s in STATUSES}
    for r in records:
        out[r["status"]] = out.get(r["status"], 0) + 1
    return out


class SweepProgress(ProgressBar):
    """A one-line progress bar on stderr: samples done, failed, samples/s, eta."""

    def __init__(self, stream=None, force: bool = False, width: int = 30):
        super().__init__(stream, delay=0.0, width=width, force=force)
        self._first: Optional[tuple] = None

    def __call__(self, done: int, total: int, failed: int, elapsed: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if self._first is None:
            self._first = (done, elapsed)
        if now - self._last < 0.1 and done < total:
            return
        self._last = now
        d0, e0 = self._first
        rate = (done - d0) / (elapsed - e0) if elapsed > e0 and done > d0 else 0.0
        eta = (total - done) / rate if rate > 0 else math.inf
        eta_s = f"{eta:.0f} s" if math.isfinite(eta) else "?"
        self.draw(done / total if total else 1.0, f"{done}/{total} samples, {failed} not ok, {rate:.2f}/s, "
                  f"elapsed {elapsed:.0f} s, eta {eta_s} ")
