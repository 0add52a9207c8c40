"""Campaigns (bilateral.sweep): dask vs serial, reproducibility, failed samples, resume, CLI errors."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pytest

from bilateral.sweep import (CampaignError, load_campaign, read_journal, read_table, rows, run_campaign)
from bilateral.sweep.runner import journal_path

pytestmark = pytest.mark.slow  # campaigns on Dask clusters: every test here takes tens of seconds

ROOT = Path(__file__).resolve().parents[1]

SMALL = """
[campaign]
name = "small"
ssp = "{ssp}"
parameter_set = "noise-free"
samples = 4
seed = {seed}
stop_time = 0.5
metrics = ["sync_rms", "sync_max", "track_s_rms", "track_i_max", "u_s_rms", "diverged", "t_diverged"]

[set]
"scan_mirror.model" = 1
"detector.model" = 1

[vary."scan_mirror.K"]
distribution = "uniform"
relative = 0.2
[vary."detector.tau"]
distribution = "normal"
relative_std = 0.1
[vary."scan_mirror.meas_noise_seed"]
distribution = "sequence"
start = 1
step = 1000
[vary."scan_mirror.meas_noise_std"]
distribution = "grid"
values = [0.0, 0.01]
"""


def write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture()
def small(built_fmus, tmp_path):
    def make(seed=7, extra=""):
        return load_campaign(write(tmp_path, SMALL.format(ssp=built_fmus / "bilateral.ssp", seed=seed) + extra,
                                   f"small-{seed}.toml"))
    return make


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster

    c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                     dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    yield c
    c.close()


def table(campaign, report):
    return rows(campaign, report.records)


# ------------------------------------------------------------------- dask
def test_local_cluster_equals_serial(small, tmp_path):
    c = small()
    assert c.n_samples == 8
    par = run_campaign(c, tmp_path / "par.parquet", workers=2)
    ser = run_campaign(small(), tmp_path / "ser.parquet", workers=0)
    assert par.workers == 2 and par.computed == 8
    assert read_table(tmp_path / "par.parquet") == read_table(tmp_path / "ser.parquet")
    statuses = {r["status"] for r in ser.records}
    assert statuses == {"ok", "diverged"}  # noise 0.01 makes the paper controller diverge
    # the FMUs are unpacked once per worker process, not per sample
    assert all(r["loads"] == 1 for r in par.records)
    assert len({r["pid"] for r in par.records}) <= 2


def test_existing_scheduler_and_failed_samples_are_rows(built_fmus, tmp_path, cluster):
    text = f"""
[campaign]
ssp = "{built_fmus / 'bilateral.ssp'}"
parameter_set = "noise-free"
seed = 1
stop_time = 0.2
[set]
"scan_mirror.model" = 1
[vary."scan_mirror.K"]
distribution = "grid"
values = [700.0, -700.0]
[vary."detector.meas_noise_std"]
distribution = "grid"
values = [0.0, 0.05]
"""  # 0.05 rad on the detector alone: the paper controller diverges at 0.032 s (0.01: at 0.32 s)
    c = load_campaign(write(tmp_path, text))
    rep = run_campaign(c, tmp_path / "f.csv", scheduler=cluster.scheduler_address)
    t = read_table(tmp_path / "f.csv")
    assert [r["status"] for r in t] == ["ok", "diverged", "fmu-error", "fmu-error"]
    assert t[0]["message"] == "" and t[0]["diverged"] == "false" and float(t[0]["sync_rms"]) > 0
    assert "controller.status = 1" in t[1]["message"] and t[1]["diverged"] == "true"
    assert t[1]["sync_rms"] == "" and float(t[1]["t_diverged"]) > 0
    assert "K = -700.0 refused" in t[2]["message"] and t[2]["diverged"] == ""
    assert rep.workers == 2


# -------------------------------------------------------- reproducibility
def test_same_seed_identical_table(small, tmp_path):
    from bilateral.sweep import write_table
    from bilateral.sweep.runner import prepare

    a = run_campaign(small(), tmp_path / "a.csv", workers=0)
    b = run_campaign(small(), tmp_path / "b.csv", workers=0)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    write_table(tmp_path / "a.parquet", a.campaign, a.records)
    write_table(tmp_path / "b.parquet", b.campaign, b.records)
    assert read_table(tmp_path / "a.parquet") == read_table(tmp_path / "b.parquet")
    assert (tmp_path / "a.parquet").read_bytes() == (tmp_path / "b.parquet").read_bytes()
    assert a.campaign.digest == b.campaign.digest
    other, _, _ = prepare(small(seed=8))
    assert [r["scan_mirror.K"] for r in other.sample_values()] != [r["values"]["scan_mirror.K"] for r in a.records]
    assert other.digest != a.campaign.digest


def test_draws(small, built_fmus):
    from bilateral.cosim import load_system
    from bilateral.sweep.runner import prepare

    c, _, _ = prepare(small())
    v = c.sample_values()
    assert len(v) == 8
    # common random numbers: every grid point sees the same draws
    for k in range(4):
        assert {n: x for n, x in v[k].items() if n != "scan_mirror.meas_noise_std"} == \
               {n: x for n, x in v[4 + k].items() if n != "scan_mirror.meas_noise_std"}
    assert [r["scan_mirror.meas_noise_seed"] for r in v[:4]] == [1, 1001, 2001, 3001]
    assert all(560.0 <= r["scan_mirror.K"] <= 840.0 for r in v)  # 700 +- 20 %
    with load_system(built_fmus / "bilateral.ssp", "noise-free") as s:
        assert c.variables[0].nominal == s.start_values()["scan_mirror"]["K"][0]
    # more samples and another variable leave the existing draws alone
    more = small(extra='[vary."detector.K"]\ndistribution = "uniform"\nrelative = 0.1\n')
    more.samples = 6
    more, _, _ = prepare(more)
    w = more.sample_values()
    assert len(w) == 12
    assert [r["scan_mirror.K"] for r in w[:4]] == [r["scan_mirror.K"] for r in v[:4]]


# ------------------------------------------------------------------ resume
def test_resume_skips_finished_samples(small, tmp_path):
    out = tmp_path / "r.parquet"
    seen = []

    def stop_after_three(rec):
        seen.append(rec["index"])
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(small(), out, workers=0, on_result=stop_after_three)
    assert not out.exists()
    done = read_journal(journal_path(out), _digest(small))
    assert sorted(done) == [0, 1, 2]
    # a crash in the middle of writing the next record: that cut line is ignored and re-run
    with open(journal_path(out), "a") as fh:
        fh.write('{"index": 3, "status": "ok", "val')
    ran = []
    rep = run_campaign(small(), out, workers=0, on_result=lambda r: ran.append(r["index"]))
    assert rep.reused == 3 and rep.computed == 5 and sorted(ran) == [3, 4, 5, 6, 7]
    full = run_campaign(small(), tmp_path / "full.parquet", workers=0)
    assert read_table(out) == read_table(tmp_path / "full.parquet")
    again = run_campaign(small(), out, workers=0)  # everything journalled: nothing runs
    assert again.computed == 0 and again.reused == 8
    assert table(small(), again) == table(small(), full)


def _digest(make):
    from bilateral.sweep.runner import prepare

    c, _, _ = prepare(make())
    return c.digest


def test_journal_of_another_campaign_is_refused(small, tmp_path):
    out = tmp_path / "j.csv"
    run_campaign(small(), out, workers=0, indices=[0])
    with pytest.raises(CampaignError, match="belongs to another campaign"):
        run_campaign(small(seed=9), out, workers=0, indices=[0])
    rep = run_campaign(small(seed=9), out, workers=0, indices=[0], fresh=True)
    assert rep.computed == 1
    head = json.loads(journal_path(out).read_text().splitlines()[0])
    assert head["campaign_hash"] == rep.campaign.digest


# ------------------------------------------------- worker lifecycle safety
def test_cached_system_matches_a_fresh_load(small):
    """Samples on the per-worker cached System equal a fresh load_system with the same overrides,
    whatever ran before on it (start values are restored after every sample)."""
    from bilateral.cosim import Diverged, load_system, simulate_system
    from bilateral.sweep import worker
    from bilateral.sweep.runner import prepare

    c, spec, path = prepare(small())
    vals = c.sample_values()
    worker.release()
    try:
        recs = [worker.run_sample(spec, str(path), i, vals[i]) for i in (5, 0, 3, 0)]
    finally:
        worker.release()
    assert recs[1]["metrics"] == recs[3]["metrics"]
    for rec in recs[:3]:
        with load_system(path, "noise-free", {**c.fixed, **rec["values"]}) as s:
            try:
                m = worker.metrics_of(simulate_system(s, stop=c.stop_time), c.t_ss)
            except Diverged as exc:
                m = worker.metrics_of(exc.result, c.t_ss, float(f"{exc.time + s.step_size:.12g}"))
        assert rec["metrics"] == m


# --------------------------------------------------------------------- CLI
def cli(*argv):
    from bilateral.cli import main

    return main(list(argv))


def one_error(capsys, code, needle):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("bilateral: error:"), err
    assert needle in err[0], err[0]


def test_cli_errors(capsys, tmp_path, built_fmus):
    assert cli("sweep", str(tmp_path / "nope.toml")) == 2
    one_error(capsys, 2, "not found")
    bad = write(tmp_path, "[campaign\nseed = 1\n", "bad.toml")
    assert cli("sweep", str(bad)) == 2
    one_error(capsys, 2, "not valid TOML")
    noseed = write(tmp_path, "[campaign]\nsamples = 3\n", "noseed.toml")
    assert cli("sweep", str(noseed)) == 2
    one_error(capsys, 2, "seed is required")
    dist = write(tmp_path, '[campaign]\nseed = 1\n[vary."scan_mirror.K"]\ndistribution = "gauss"\n', "d.toml")
    assert cli("sweep", str(dist)) == 2
    one_error(capsys, 2, "distribution must be one of")
    typo = write(tmp_path, f'[campaign]\nseed = 1\nssp = "{built_fmus / "bilateral.ssp"}"\n'
                           '[vary."scan_mirror.KK"]\ndistribution = "grid"\nvalues = [1.0]\n', "t.toml")
    assert cli("sweep", str(typo), "--workers", "0") == 2
    one_error(capsys, 2, "has no variable 'KK'")
    assert cli("sweep", str(typo), "--out", str(tmp_path / "x.xlsx")) == 2
    one_error(capsys, 2, "must end in .parquet or .csv")


def test_cli_run_summary_and_resume(capsys, small, tmp_path):
    c = small()
    out = tmp_path / "res" / "cli.csv"
    assert cli("sweep", str(c.path), "--workers", "0", "--out", str(out), "--no-progress") == 0
    cap = capsys.readouterr()
    assert "fraction diverged" in cap.out and "sync_rms" in cap.out
    assert "8 run serially, 0 from the journal" in cap.err
    for f in (out, journal_path(out), tmp_path / "res" / "cli.summary.json", tmp_path / "res" / "cli.png"):
        assert f.exists(), f
    s = json.loads((tmp_path / "res" / "cli.summary.json").read_text())
    assert s["samples"] == 8 and s["status"]["ok"] + s["status"]["diverged"] == 8
    assert cli("sweep", str(c.path), "--workers", "0", "--out", str(out), "--no-progress") == 0
    assert "0 run" in capsys.readouterr().err


def test_shipped_campaigns_resolve(built_fmus):
    from bilateral.sweep.runner import prepare

    files = sorted((ROOT / "ssp" / "campaigns").glob("*.toml"))
    assert {f.stem for f in files} >= {"plant-uncertainty", "beta-sweep"}
    for f in files:
        c, _, _ = prepare(load_campaign(f), ssp=str(built_fmus / "bilateral.ssp"))
        assert c.n_samples >= 1 and len(c.sample_values()) == c.n_samples


# ----------------------------------------------------------- dead workers
def _kill_first_worker(seen):
    import os
    import signal

    def on_result(rec):
        if not seen and "pid" in rec:
            seen.append(rec["pid"])
            os.kill(rec["pid"], signal.SIGKILL)
    return on_result


def test_a_killed_worker_loses_no_sample(small, tmp_path):
    """SIGKILL of a worker mid-campaign: dask re-runs its samples elsewhere; the table is complete."""
    seen = []
    rep = run_campaign(small(), tmp_path / "k.parquet", workers=2, on_result=_kill_first_worker(seen))
    assert seen and len(rep.records) == 8
    ser = run_campaign(small(), tmp_path / "s.parquet", workers=0)
    assert read_table(tmp_path / "k.parquet") == read_table(tmp_path / "s.parquet")
    assert rep.records and ser.records


def test_crashed_samples_are_rows_and_rerun_on_resume(small, tmp_path):
    import dask

    out = tmp_path / "c.parquet"
    seen = []
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        rep = run_campaign(small(), out, workers=2, on_result=_kill_first_worker(seen))
    crashed = [r for r in rep.records if r["status"] == "crashed"]
    assert crashed and len(rep.records) == 8  # no lost campaign: every sample has a row
    assert "worker process died" in crashed[0]["message"]
    t = read_table(out)
    assert sorted(r["status"] for r in t if r["status"] == "crashed") == ["crashed"] * len(crashed)
    again = run_campaign(small(), out, workers=0)
    assert again.computed == len(crashed) and again.reused == 8 - len(crashed)
    assert all(r["status"] in ("ok", "diverged") for r in again.records)
    run_campaign(small(), tmp_path / "s.parquet", workers=0)
    assert read_table(out) == read_table(tmp_path / "s.parquet")
