"""Campaigns on the native archive and campaigns that lose nothing (issues 12 and 15).

- the native archive (dist/bilateral-native.ssp) gives the pythonfmu archive's table, and is the
  default of a campaign that names no SSP when it is built;
- every stop signal (SIGINT, SIGTERM, SIGHUP; a second one while stopping) ends ``bilateral
  sweep`` as it ends ``bilateral simulate``: exit 128 + signum, one line, a valid journal, no
  table of a part of the campaign, no temporary file, lock or folder left; resuming runs the rest;
  also when the signal goes to the whole process group (Ctrl-C on a terminal reaches the dask
  workers too);
- SIGKILL: the next sweep on the same --out takes the dead run's lock over, removes its temporary
  files and its folder, and resumes from the journal;
- periodic worker restarts (pythonfmu archives) lose and repeat no sample.

The races run in subprocesses, several times each.  Small campaigns, short stop times.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bilateral.sweep import load_campaign, read_table, rows, run_campaign
from bilateral.sweep.campaign import DEFAULT_SSPS
from cosim_fixtures import default_stop_signals, send_stop_signals

pytestmark = pytest.mark.slow  # campaigns in subprocesses and on dask: seconds each

ROOT = Path(__file__).resolve().parents[1]

CAMPAIGN = """
[campaign]
name = "lossless"
{ssp}parameter_set = "robust-bilateral"
samples = {samples}
seed = 5
stop_time = {stop}
metrics = ["sync_rms", "sync_max", "track_s_rms", "u_s_rms", "diverged", "t_diverged"]

[set]
"scan_mirror.model" = 1
"detector.model" = 1

[vary."scan_mirror.K"]
distribution = "uniform"
relative = 0.2
[vary."detector.meas_noise_seed"]
distribution = "sequence"
start = 3
[vary."detector.meas_noise_std"]
distribution = "grid"
values = [0.0, 0.005]
"""


def campaign_file(folder: Path, ssp, samples=3, stop=0.2, name="c.toml") -> Path:
    p = folder / name
    line = f'ssp = "{ssp}"\n' if ssp is not None else ""
    p.write_text(CAMPAIGN.format(ssp=line, samples=samples, stop=stop))
    return p


# ------------------------------------------------------------ native archive
def test_native_archive_gives_the_pythonfmu_archive_s_table(built_fmus, tmp_path):
    """Same campaign, both archives, serially: equal tables, bit for bit (noise included)."""
    tables = {}
    for ssp in ("bilateral.ssp", "bilateral-native.ssp"):
        c = load_campaign(campaign_file(tmp_path, built_fmus / ssp, name=f"{ssp}.toml"))
        rep = run_campaign(c, tmp_path / f"{ssp}.csv", workers=0)
        assert [r["status"] for r in rep.records] == ["ok"] * 6
        tables[ssp] = rows(c, rep.records)
    assert tables["bilateral.ssp"] == tables["bilateral-native.ssp"]
    assert len({r["sync_rms"] for r in tables["bilateral.ssp"]}) == 6  # the samples differ
    a, b = (read_table(tmp_path / f"{s}.csv") for s in tables)
    assert a == b


def test_native_archive_on_dask_equals_serial(built_fmus, tmp_path):
    c = load_campaign(campaign_file(tmp_path, built_fmus / "bilateral-native.ssp", samples=2))
    par = run_campaign(c, None, workers=2)
    ser = run_campaign(load_campaign(c.path), None, workers=0)
    assert rows(c, par.records) == rows(c, ser.records)
    assert {r["loads"] for r in par.records} == {1}


def test_a_campaign_without_ssp_runs_the_native_archive_when_built(built_fmus, tmp_path, monkeypatch):
    native, pythonfmu = DEFAULT_SSPS
    (tmp_path / "dist").mkdir()
    monkeypatch.chdir(tmp_path)
    f = campaign_file(tmp_path, None)
    assert load_campaign(f).ssp == pythonfmu  # nothing built: the error will say how to build it
    os.symlink(built_fmus / "bilateral.ssp", tmp_path / pythonfmu)
    assert load_campaign(f).ssp == pythonfmu
    os.symlink(built_fmus / "bilateral-native.ssp", tmp_path / native)
    assert load_campaign(f).ssp == native
    assert load_campaign(campaign_file(tmp_path, "dist/bilateral.ssp", name="named.toml")).ssp == pythonfmu


def test_worker_restarts_lose_and_repeat_no_sample(built_fmus, tmp_path):
    """restart_every = 2 on one worker: 3 worker processes for 6 samples, every sample once, the
    table equal to a run without restarts (the SSP comes back with the worker plugin)."""
    c = load_campaign(campaign_file(tmp_path, built_fmus / "bilateral.ssp", stop=0.05))
    rep = run_campaign(c, None, workers=1, restart_every=2)
    assert sorted(r["index"] for r in rep.records) == list(range(6))
    assert len({r["pid"] for r in rep.records}) == 3
    assert all(r["rss_mb"] > 0 for r in rep.records)
    ref = run_campaign(load_campaign(c.path), None, workers=0)
    assert rows(c, rep.records) == rows(c, ref.records)


# ------------------------------------------------------------------ signals
def _env(tmp: Path) -> dict:
    tmpdir = tmp / "tmpdir"
    tmpdir.mkdir(exist_ok=True)
    return dict(os.environ, PYTHONUNBUFFERED="1", TMPDIR=str(tmpdir),
                PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))


def _sweep(tmp: Path, campaign: Path, out: Path, *argv, session: bool = False) -> subprocess.Popen:
    """``session``: in a process group of its own (its pid the group's id), as a terminal's job."""
    return subprocess.Popen([sys.executable, "-m", "bilateral", "sweep", str(campaign), "--out", str(out),
                             "--no-progress", "--no-plot", *map(str, argv)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(tmp),
                            start_new_session=session, preexec_fn=default_stop_signals)


def _journal_lines(out: Path) -> list:
    j = Path(str(out) + ".journal.jsonl")
    return j.read_text().splitlines() if j.exists() else []


def _wait_for_samples(out: Path, n: int, p: subprocess.Popen, timeout: float = 120.0) -> None:
    t_end = time.time() + timeout
    while time.time() < t_end:
        if len(_journal_lines(out)) >= 1 + n:
            return
        if p.poll() is not None:
            raise AssertionError(f"the sweep ended early: {p.communicate()[1][-2000:]}")
        time.sleep(0.05)
    raise AssertionError(f"fewer than {n} samples in the journal after {timeout} s")


def _leftovers(folder: Path) -> list:
    """Hidden files next to the outputs (temporaries, locks) and folders in the run's TMPDIR."""
    hidden = [p.name for p in folder.iterdir() if p.name.startswith(".")]
    tmp = [p.name for p in (folder / "tmpdir").iterdir() if p.name != "dask-scratch-space"]
    scratch = folder / "tmpdir" / "dask-scratch-space"  # dask's own: its lock files stay, no worker folder
    workers = [p.name for p in scratch.glob("worker-*")] if scratch.is_dir() else []
    return hidden + tmp + workers


CASES = [("SIGINT", 1, 0), ("SIGTERM", 1, 0), ("SIGHUP", 1, 0), ("SIGTERM", 2, 0), ("SIGHUP", 2, 0),
         ("SIGINT", 2, 0), ("SIGTERM", 1, 2), ("SIGINT", 2, 2)]


@pytest.mark.parametrize("sig,count,workers", CASES)
def test_every_stop_signal_ends_a_sweep_like_simulate(built_fmus, tmp_path, sig, count, workers):
    """Exit 128 + signum with one line; the journal holds whole lines of finished samples; no
    table, temporary, lock or folder left; the same command then runs exactly the rest."""
    c = campaign_file(tmp_path, built_fmus / "bilateral-native.ssp", samples=40, stop=0.1)
    out = tmp_path / "o.parquet"
    p = _sweep(tmp_path, c, out, "--workers", workers)
    _wait_for_samples(out, 2, p)
    signum = send_stop_signals(p, sig, count)
    _, err = p.communicate(timeout=120)
    # the first signal's number, also when both were pending at once (StopSignals reads the order
    # of arrival from the wakeup pipe; CPython would run the handlers in signal-number order)
    assert p.returncode == 128 + signum, err
    first = signal.Signals(p.returncode - 128).name
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("bilateral: interrupted after ") and f"({first})" in lines[0], err
    journal = _journal_lines(out)
    done = [json.loads(ln) for ln in journal[1:]]  # every line whole
    assert json.loads(journal[0])["journal"] and 2 <= len(done) < 80
    assert f"after {len(done)} of 80 samples" in lines[0]
    assert not out.exists() and _leftovers(tmp_path) == []
    q = _sweep(tmp_path, c, out, "--workers", 0)
    _, err = q.communicate(timeout=300)
    assert q.returncode == 0, err
    assert f"({80 - len(done)} run serially, {len(done)} from the journal)" in err
    assert [r["sample"] for r in read_table(out)] == list(range(80)) and _leftovers(tmp_path) == []


def _group(pgid: int) -> list:
    """The processes still in process group ``pgid``."""
    out = []
    for d in Path("/proc").iterdir():
        try:
            if d.name.isdigit() and os.getpgid(int(d.name)) == pgid:
                out.append(int(d.name))
        except OSError:  # gone meanwhile
            pass
    return out


@pytest.mark.parametrize("sig,argv", [("SIGINT", ()), ("SIGHUP", ()), ("SIGTERM", ()),
                                      ("SIGINT", ("--restart-every", 1))])
def test_a_signal_to_the_whole_process_group_is_one_stop(built_fmus, tmp_path, sig, argv):
    """Ctrl-C and a closed terminal reach every process of the terminal's foreground group (a
    batch scheduler's SIGTERM too): the dask workers the sweep started leave every stop signal to
    it -- no worker traceback, no dask error, no sample reported crashed -- and it ends as for a
    signal to it alone; then no process of the group is left.  ``--restart-every 1``: the workers
    restarted between waves (started by the cluster, not by the sweep's thread) keep that too."""
    c = campaign_file(tmp_path, built_fmus / "bilateral-native.ssp", samples=40, stop=0.1)
    out = tmp_path / "o.parquet"
    p = _sweep(tmp_path, c, out, "--workers", 2, *argv, session=True)
    _wait_for_samples(out, 3, p)
    signum = getattr(signal, sig)
    os.killpg(p.pid, signum)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 128 + signum, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("bilateral: interrupted after ") and f"({sig})" in lines[0], err
    done = [json.loads(ln) for ln in _journal_lines(out)[1:]]
    assert len(done) >= 3 and {r["status"] for r in done} == {"ok"}
    t_end = time.time() + 30
    while _group(p.pid) and time.time() < t_end:
        time.sleep(0.1)
    assert _group(p.pid) == [] and not out.exists() and _leftovers(tmp_path) == []


def _worker_facts(dask_worker) -> dict:
    """In a dask worker: its profile history, the length of its transition log, and the signals
    its main thread blocks (a bit per signal, /proc)."""
    with open("/proc/thread-self/status") as fh:
        blocked = int(fh.read().split("SigBlk:")[1].split()[0], 16)
    return {"profiles": len(dask_worker.profile_history), "log": dask_worker.state.log.maxlen,
            "blocked": {s for s in (signal.SIGINT, signal.SIGHUP, signal.SIGTERM) if blocked >> (s - 1) & 1}}


def test_the_embedded_cluster_s_workers_keep_no_profile_and_leave_stop_signals(built_fmus):
    """The sweep's embedded cluster (docs/sweep.md, "Memory of a worker"): dask's statistical
    profiler off (with it, a call tree a second is kept: the profile history fills while the
    worker idles 2.5 s), 100-entry internal logs, the stop signals blocked (the sweep takes
    them) -- also in the worker process a restart starts."""
    from bilateral.sweep.runner import dask_client

    with dask_client(1) as (client, embedded):
        time.sleep(2.5)
        first = list(client.run(_worker_facts).values())
        client.restart()
        time.sleep(2.5)
        again = list(client.run(_worker_facts).values())
    assert embedded
    for facts in first + again:
        assert facts == {"profiles": 0, "log": 100, "blocked": {signal.SIGINT, signal.SIGHUP, signal.SIGTERM}}


@pytest.mark.parametrize("workers", [0, 0, 2])
def test_the_run_after_a_sigkill_cleans_up_and_resumes(built_fmus, tmp_path, workers):
    """SIGKILL cannot be handled: it leaves the lock file (unlocked, naming the dead pid), a
    temporary table file if it hit during the write, and (serial) its bilateral-sweep-PID-*
    folder with the extracted FMUs.  The next sweep on the same --out takes the lock over, says so
    in one line, removes them, and resumes from the journal."""
    c = campaign_file(tmp_path, built_fmus / "bilateral-native.ssp", samples=40, stop=0.1)
    out = tmp_path / "o.csv"
    p = _sweep(tmp_path, c, out, "--workers", workers)
    _wait_for_samples(out, 3, p)
    p.kill()
    p.communicate(timeout=60)
    (tmp_path / ".o.csv.abcd1234.tmp").write_text("sample,K\n1,")  # as if killed while writing
    left = _leftovers(tmp_path)
    assert ".o.csv.lock" in left
    if workers == 0:
        assert any(n.startswith(f"bilateral-sweep-{p.pid}-") for n in left), left
    done = len(_journal_lines(out)) - 1
    # (dask purges the dead workers' folders in its scratch space when the next workers start)
    q = _sweep(tmp_path, c, out, "--workers", min(workers, 1))
    _, err = q.communicate(timeout=300)
    assert q.returncode == 0, err
    assert f"note: the last sweep on {out} was killed (pid {p.pid}): its journal is kept, 1 temporary" in err
    assert f"{done} from the journal" in err
    assert len(read_table(out)) == 80 and _leftovers(tmp_path) == []
