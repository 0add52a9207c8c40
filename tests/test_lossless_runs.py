"""Runs that lose nothing (issue 15): results streamed to disk in chunks (CSV, Parquet), every
stop signal handled alike, outputs shared safely (lock, unique temporary names, atomic replace,
inputs and read-only targets refused, symlinks followed), bad input as exit 2 with one line,
flat memory over a run and per FMU instance.

The races (signals, two runs on one output, SIGKILL) run in subprocesses, several times each.
"""

from __future__ import annotations

import json
import os
import re
import signal
import struct
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from benchmarks.bench_memory import _CYCLES
from bilateral.cli import main
from bilateral.cosim import CosimError, load_system, read_csv, simulate_system, write_csv
from bilateral.cosim import master as _master
from bilateral.cosim import rows as _rows
from bilateral.cosim.outputs import OutputLock
from bilateral.cosim.results import ResultWriter, read_result, sidecar_path
from bilateral.cosim.rows import Collect
from cosim_fixtures import SSDBuilder, build_test_fmus, one_line_error as one_line, ssv_xml
from cosim_fixtures import (catches, default_stop_signals, run_simulate as run, send_stop_signals,
                            wait_until_it_catches)

R = "Real"
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_test_fmus(tmp_path_factory.mktemp("fmus"), ["Source", "Gain", "Types"])


def builder(stop=1.0, step=0.01, k=2.0):
    b = SSDBuilder("lossless")
    b.component("src", "resources/Source.fmu", [("y", "output", R)])
    b.component("gain", "resources/Gain.fmu", [("u", "input", R), ("y", "output", R)])
    b.connect("src", "y", "gain", "u")
    b.binding("gain", [("k", R, k)])
    b.experiment(start=0.0, stop=stop, step=step)
    return b


def files(fmus):
    return {f"resources/{n}.fmu": p for n, p in fmus.items() if n in ("Source", "Gain")}


@pytest.fixture(scope="module")
def ssp_dir(fmus, tmp_path_factory):
    return builder().write_dir(tmp_path_factory.mktemp("ssp") / "d", files(fmus))


@pytest.fixture(scope="module")
def ssp_archive(fmus, tmp_path_factory):
    return builder().write_ssp(tmp_path_factory.mktemp("ssp") / "s.ssp", files(fmus))


def leftovers(folder: Path) -> list:
    """Temporary files and lock files a run must not leave."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".") or p.name.endswith(".tmp"))


# ------------------------------------------------------------------ streaming
def test_streamed_chunks_equal_the_in_memory_result(ssp_dir, tmp_path, monkeypatch):
    with load_system(ssp_dir) as s:
        whole = simulate_system(s, stop=10.0)
        monkeypatch.setattr(_master, "CHUNK_ROWS", 7)  # many chunks, odd size

        class Sink:
            def __init__(self):
                self.chunks = []

            def start(self, dtype):
                self.dtype = dtype

            def write(self, chunk):
                self.chunks.append(chunk.copy())

        sink = Sink()
        n = simulate_system(s, stop=10.0, sink=sink)
        assert n == len(whole) == 1001
        assert max(len(c) for c in sink.chunks) <= 7 and len(sink.chunks) > 100
        joined = np.concatenate(sink.chunks)
        assert joined.dtype == whole.dtype
        assert joined.tobytes() == whole.tobytes()  # bit-identical, time stamps included
        # the same rows in memory with tiny chunks
        assert simulate_system(s, stop=10.0).tobytes() == whole.tobytes()


def test_cli_csv_is_byte_identical_to_write_csv_and_parquet_holds_the_same(ssp_dir, tmp_path, capsys,
                                                                          monkeypatch):
    with load_system(ssp_dir) as s:
        whole = simulate_system(s, stop=5.0)
        write_csv(tmp_path / "ref.csv", whole, s)
    monkeypatch.setattr(_master, "CHUNK_ROWS", 33)
    code, _, err = run(capsys, ssp_dir, "--stop-time", 5, "-o", tmp_path / "o.csv")
    assert code == 0, err
    assert (tmp_path / "o.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
    code, _, err = run(capsys, ssp_dir, "--stop-time", 5, "-o", tmp_path / "o.parquet")
    assert code == 0, err
    got = read_result(tmp_path / "o.parquet")
    assert got.dtype == whole.dtype and got.tobytes() == whole.tobytes()
    side = json.loads(sidecar_path(tmp_path / "o.parquet").read_text())
    assert side["rows"] == 501 and side["complete"] is True and side["data"] == "o.parquet"
    import pyarrow.parquet as pq

    meta = pq.read_schema(tmp_path / "o.parquet").metadata[b"bilateral-cosim-result"]
    assert json.loads(meta)["columns"] == side["columns"]
    assert leftovers(tmp_path) == []


def test_every_csv_value_reads_back_as_the_same_double(tmp_path):
    """The CSV's Reals are formatted in native code (pyarrow's writer, shortest round trip): every
    value reads back bit for bit -- 200 000 doubles of random bit patterns over every exponent,
    subnormals, -0.0, the extremes, +-inf, and 1/3-like values -- and so do the Integers and
    Booleans beside them."""
    rng = np.random.default_rng(24)
    bits = rng.integers(0, 2**63, 200_000, dtype=np.int64) * rng.choice([-1, 1], 200_000)
    x = bits.view(np.float64)
    x = np.concatenate([x[np.isfinite(x)], [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308,
                                            1.7976931348623157e308, np.inf, -np.inf, 0.1, 1 / 3, 1e16, 1e-7,
                                            123456789012345678.0, 0.30000000000000004]])
    n = len(x)
    dt = np.dtype([("time", np.float64), ("a.x", np.float64), ("a.n", np.int32), ("a.b", np.bool_)])
    rows = np.zeros(n, dtype=dt)
    rows["time"] = np.arange(n) * 0.002
    rows["a.x"] = x
    rows["a.n"] = rng.integers(-2**31, 2**31, n, dtype=np.int64).astype(np.int32)
    rows["a.b"] = rng.random(n) < 0.5
    write_csv(tmp_path / "x.csv", rows)
    back = read_csv(tmp_path / "x.csv")
    assert back.dtype == rows.dtype and back.tobytes() == rows.tobytes()
    text = (tmp_path / "x.csv").read_text().splitlines()
    assert text[0] == "time,a.x,a.n,a.b" and len(text) == n + 1
    assert {line.rsplit(",", 1)[1] for line in text[1:]} == {"0", "1"}


def test_a_sidecar_that_describes_other_data_is_refused(ssp_dir, tmp_path, capsys):
    assert run(capsys, ssp_dir, "-o", tmp_path / "o.csv")[0] == 0
    path = tmp_path / "o.csv"
    path.write_bytes(path.read_bytes().replace(b"0.5,", b"0.6,", 1))
    with pytest.raises(CosimError, match="does not describe"):
        read_csv(path)


def test_types_stream_like_before(fmus, tmp_path, capsys, monkeypatch):
    """Integer, Boolean and String columns through the chunked writer (csv quoting for strings)."""
    b = SSDBuilder("types")
    b.component("t", "resources/Types.fmu", [])
    b.experiment(start=0.0, stop=0.5, step=0.1)
    d = b.write_dir(tmp_path / "d", {"resources/Types.fmu": fmus["Types"]})
    with load_system(d) as s:
        whole = simulate_system(s, record=["t.*"])
        write_csv(tmp_path / "ref.csv", whole, s)
    monkeypatch.setattr(_master, "CHUNK_ROWS", 2)
    code, _, err = run(capsys, d, "--record", "t.*", "-o", tmp_path / "o.csv")
    assert code == 0, err
    assert (tmp_path / "o.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
    assert run(capsys, d, "--record", "t.*", "-o", tmp_path / "o.parquet")[0] == 0
    got = read_result(tmp_path / "o.parquet")
    for n in whole.dtype.names:
        assert list(got[n]) == list(whole[n]), n


# --------------------------------------------------------------- bad input
def test_absurd_step_count_is_refused_before_allocating(ssp_dir, capsys):
    code, _, err = run(capsys, ssp_dir, "--step", "1e-12", "--stop-time", "1e6")
    assert code == 2
    assert "more than 1e+09 steps is refused" in one_line(err)


def test_an_in_memory_run_that_cannot_fit_is_refused(ssp_dir, monkeypatch):
    monkeypatch.setattr(_rows, "available_memory", lambda: 10_000)
    with load_system(ssp_dir) as s:
        with pytest.raises(CosimError, match="stream them to a file"):
            simulate_system(s, stop=100.0)
        assert simulate_system(s, stop=100.0, sink=Collect()) == 10001  # a sink: fine


def _damage(src: Path, dst: Path, member: str, how: str) -> None:
    """Copy an archive and damage one entry: its stored CRC ("crc") or its compressed bytes."""
    data = bytearray(src.read_bytes())
    with zipfile.ZipFile(src) as zf:
        info = zf.getinfo(member)
    off = info.header_offset
    n, m = struct.unpack("<HH", data[off + 26:off + 30])
    start = off + 30 + n + m
    if how == "crc":
        data[off + 14] ^= 0xFF
        i = 0
        while (i := data.find(b"PK\x01\x02", i)) >= 0:
            ln = struct.unpack("<H", data[i + 28:i + 30])[0]
            if data[i + 46:i + 46 + ln].decode() == member:
                data[i + 16] ^= 0xFF
            i += 4
    else:
        for k in range(start + 10, start + min(info.compress_size, 200), 3):
            data[k] ^= 0x5A
    dst.write_bytes(bytes(data))


@pytest.mark.parametrize("member", ["SystemStructure.ssd", "resources/Gain.fmu", "parameters/p.ssv"])
@pytest.mark.parametrize("how", ["crc", "data"])
def test_damaged_archive_entry_is_one_line_exit_2(fmus, tmp_path, capsys, member, how):
    b = builder()
    src = b.write_ssp(tmp_path / "ok.ssp", files(fmus),
                      files={"parameters/p.ssv": ssv_xml([("gain.k", R, 3.0)] * 20).encode()})
    _damage(src, tmp_path / "bad.ssp", member, how)
    code, _, err = run(capsys, tmp_path / "bad.ssp", "-p", "p", "-o", tmp_path / "o.csv")
    assert code == 2
    line = one_line(err)
    assert member in line and "damaged archive entry" in line, line
    assert not (tmp_path / "o.csv").exists() and leftovers(tmp_path) == []


SPELLINGS = ["nan", "NaN", "-nan", "inf", "-inf", "INF", "-INF", "Infinity", "-Infinity", "1e999"]


@pytest.mark.parametrize("raw", SPELLINGS)
def test_non_finite_set_is_exit_2_naming_the_variable(ssp_dir, capsys, raw):
    code, _, err = run(capsys, ssp_dir, "--set", f"gain.k={raw}")
    assert code == 2
    line = one_line(err)
    assert "--set" in line and "gain.k" in line and "not a finite number" in line, line


@pytest.mark.parametrize("raw", SPELLINGS)
def test_non_finite_ssv_is_exit_2_naming_file_and_variable(ssp_dir, tmp_path, capsys, raw):
    ssv = tmp_path / "bad.ssv"
    ssv.write_text(ssv_xml([("gain.k", R, 1.0)]).replace('value="1.0"', f'value="{raw}"'))
    assert f'value="{raw}"' in ssv.read_text()
    code, _, err = run(capsys, ssp_dir, "-p", ssv)
    assert code == 2
    line = one_line(err)
    assert str(ssv) in line and "gain.k" in line and "not a finite number" in line, line


@pytest.mark.parametrize("toml_value", ["nan", "inf", "-inf", '"NaN"', '"Infinity"'])
def test_non_finite_campaign_value_names_file_and_variable(tmp_path, capsys, toml_value):
    camp = tmp_path / "c.toml"
    camp.write_text(f'[campaign]\nname = "c"\nssp = "x.ssp"\nsamples = 1\nseed = 1\nstop_time = 1.0\n\n'
                    f'[vary."gain.k"]\ndistribution = "choice"\nvalues = [1.0, {toml_value}]\n')
    code = main(["sweep", str(camp), "--workers", "0", "--out", str(tmp_path / "t.csv")])
    _, err = capsys.readouterr()
    assert code == 2
    line = one_line(err)
    assert str(camp) in line and "gain.k" in line and "not a finite number" in line, line


# ------------------------------------------------------------ shared outputs
def test_an_input_of_the_run_is_never_replaced(ssp_archive, ssp_dir, tmp_path, capsys):
    ssv = tmp_path / "p.ssv"
    ssv.write_text(ssv_xml([("gain.k", R, 3.0)]))
    before = ssp_archive.read_bytes(), ssv.read_bytes()
    for target in (ssp_archive, ssv):
        code, _, err = run(capsys, ssp_archive, "-p", ssv, "-o", target)
        assert code == 2 and "is an input of this run" in one_line(err)
    code, _, err = run(capsys, ssp_dir, "-o", ssp_dir / "out.csv")
    assert code == 2 and "inside the run's input folder" in one_line(err)
    code, _, err = run(capsys, ssp_archive, "--plot", ssp_archive)
    assert code == 2 and "is an input of this run" in one_line(err)
    assert (ssp_archive.read_bytes(), ssv.read_bytes()) == before


def test_read_only_file_folder_and_device_are_refused(ssp_dir, tmp_path, capsys):
    ro = tmp_path / "ro.csv"
    ro.write_text("keep\n")
    ro.chmod(0o444)
    code, _, err = run(capsys, ssp_dir, "-o", ro)
    assert code == 2 and "read-only" in one_line(err)
    assert ro.read_text() == "keep\n"
    code, _, err = run(capsys, ssp_dir, "-o", tmp_path)
    assert code == 2 and "not a regular file" in one_line(err)
    code, _, err = run(capsys, ssp_dir, "-o", "/dev/null")
    assert code == 2 and "not a regular file" in one_line(err)
    code, _, err = run(capsys, ssp_dir, "-o", tmp_path / "missing" / "o.csv")
    assert code == 2 and "does not exist" in one_line(err)
    assert leftovers(tmp_path) == []


def test_a_symlink_output_replaces_its_target_and_stays_a_link(ssp_dir, tmp_path, capsys):
    (tmp_path / "runs").mkdir()
    target = tmp_path / "runs" / "real.csv"
    target.write_text("old\n")
    link = tmp_path / "latest.csv"
    link.symlink_to(target)
    code, _, err = run(capsys, ssp_dir, "-o", link)
    assert code == 0, err
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert len(read_csv(target)) == 101 and (tmp_path / "runs" / "real.csv.json").is_file()
    assert leftovers(tmp_path) == [] and leftovers(tmp_path / "runs") == []


def test_an_output_held_by_another_run_is_refused_with_one_line(ssp_dir, tmp_path, capsys):
    out = tmp_path / "o.csv"
    with OutputLock(out):
        code, _, err = run(capsys, ssp_dir, "-o", out)
        assert code == 2
        assert re.search(r"is being written by another run \(pid \d+\)", one_line(err))
        assert not out.exists()
    assert run(capsys, ssp_dir, "-o", out)[0] == 0  # released: fine again
    assert leftovers(tmp_path) == []


_HOLD_A_FOLDER = """
import time
from bilateral.cosim.outputs import OwnedFolder
f = OwnedFolder("bilateral-run")
print(f.path, flush=True)
time.sleep(600)
"""


def test_a_dead_run_s_folder_goes_and_a_live_one_stays_whatever_its_pid(tmp_path):
    """remove_dead_pid_folders asks the folder's owner lock, not the pid in its name: a folder
    whose pid is alive but whose lock is free (the pid was reused) goes; a live owner's stays
    until it is killed with SIGKILL; a folder without an owner file falls back to the pid."""
    from bilateral.cosim.outputs import OWNER_FILE, OwnedFolder, TemporariesIn, remove_dead_pid_folders

    env = dict(os.environ, TMPDIR=str(tmp_path), PYTHONPATH=str(ROOT / "src"))
    holder = subprocess.Popen([sys.executable, "-c", _HOLD_A_FOLDER], stdout=subprocess.PIPE, text=True, env=env)
    try:
        live = Path(holder.stdout.readline().strip())
        reused = tmp_path / f"bilateral-run-{os.getpid()}-abcd1234"  # a live pid, nobody's lock
        reused.mkdir()
        (reused / OWNER_FILE).write_text("")
        (reused / "x.fmu").write_text("left by a dead run")
        old_dead = tmp_path / "bilateral-run-999999999-abcd1234"  # no owner file, no such pid
        old_dead.mkdir()
        old_live = tmp_path / f"bilateral-run-{os.getpid()}-efgh5678"  # no owner file, a live pid
        old_live.mkdir()
        with TemporariesIn(tmp_path), OwnedFolder("bilateral-run") as mine:
            assert mine.path.parent == tmp_path
            gone = remove_dead_pid_folders("bilateral-run", tmp_path)
            assert sorted(gone) == sorted([reused, old_dead])
            assert live.is_dir() and old_live.is_dir() and mine.path.is_dir()
        assert not mine.path.exists()
        holder.kill()
        holder.wait(timeout=30)
        assert remove_dead_pid_folders("bilateral-run", tmp_path) == [live] and not live.exists()
    finally:
        holder.kill()
        holder.wait(timeout=30)


def test_a_second_sweep_on_the_same_out_is_refused(tmp_path, capsys):
    camp = tmp_path / "c.toml"
    camp.write_text('[campaign]\nname = "c"\nssp = "x.ssp"\nsamples = 1\nseed = 1\nstop_time = 1.0\n\n'
                    '[vary."gain.k"]\ndistribution = "choice"\nvalues = [1.0, 2.0]\n')
    out = tmp_path / "t.parquet"
    with OutputLock(out):
        code = main(["sweep", str(camp), "--workers", "0", "--out", str(out)])
        _, err = capsys.readouterr()
    assert code == 2 and "is being written by another run" in one_line(err)
    (tmp_path / "x.csv").write_text("an input\n")
    camp.write_text(camp.read_text().replace('"x.ssp"', f'"{tmp_path / "x.csv"}"'))
    code = main(["sweep", str(camp), "--workers", "0", "--out", str(tmp_path / "x.csv")])
    _, err = capsys.readouterr()
    assert code == 2 and "is an input of this run" in one_line(err)
    assert (tmp_path / "x.csv").read_text() == "an input\n"


def test_writer_abort_leaves_the_previous_output_and_nothing_else(ssp_dir, tmp_path):
    out = tmp_path / "o.parquet"
    out.write_bytes(b"previous")
    with load_system(ssp_dir) as s:
        w = ResultWriter(out, s)
        simulate_system(s, stop=0.5, sink=w)
        w.abort()
    assert out.read_bytes() == b"previous" and leftovers(tmp_path) == []


# --------------------------------------------------- races, in subprocesses
def _env(tmp: Path) -> dict:
    tmpdir = tmp / "tmpdir"
    tmpdir.mkdir(exist_ok=True)
    return dict(os.environ, PYTHONUNBUFFERED="1", TMPDIR=str(tmpdir),
                PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))


def _start(tmp: Path, ssp, *argv) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "bilateral", "simulate", str(ssp), *map(str, argv)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(tmp),
                            preexec_fn=default_stop_signals)


def _wait_for_rows(folder: Path, name: str, rows: int = 2, timeout: float = 60.0) -> Path:
    """The run's temporary file, once it holds ``rows`` lines (the run is under way)."""
    t_end = time.time() + timeout
    while time.time() < t_end:
        for p in folder.glob(f".{name}.*.part"):
            try:
                if p.read_bytes().count(b"\n") >= rows:
                    return p
            except OSError:
                pass
        time.sleep(0.05)
    raise AssertionError(f"no rows in {folder} after {timeout} s")


@pytest.fixture(scope="module")
def long_ssp(fmus, tmp_path_factory):
    return builder(stop=2000.0, step=0.001).write_dir(tmp_path_factory.mktemp("long") / "d", files(fmus))


CASES = [("SIGINT", 1), ("SIGTERM", 1), ("SIGHUP", 1), ("SIGINT", 2), ("SIGTERM", 2), ("SIGHUP", 2),
         ("SIGTERM", 2)]


@pytest.mark.parametrize("sig,count", CASES)
def test_every_stop_signal_gives_a_valid_truncated_output(long_ssp, tmp_path, sig, count):
    """The first signal stops the run at the next chunk of steps; a second one 10-20 ms later (the
    stop under way) changes nothing.  Exit status 128 + signum, one line, a valid CSV cut at a
    whole row, the sidecar says so, no temporary file, lock or bilateral-cosim-* folder left."""
    out = tmp_path / "o.csv"
    p = _start(tmp_path, long_ssp, "-o", out, "--no-progress")
    _wait_for_rows(tmp_path, "o.csv", rows=3)
    signum = send_stop_signals(p, sig, count)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 128 + signum, err
    line = one_line(err)
    assert f"interrupted at t = " in line and f"({sig})" in line and "(truncated)" in line, line
    r = read_csv(out)  # the checksum in the sidecar matches too
    side = json.loads(sidecar_path(out).read_text())
    assert side["complete"] is False and side["rows"] == len(r) > 2
    assert side["run"]["stopped"] == "interrupted" and side["run"]["signal"] == sig
    np.testing.assert_allclose(np.diff(r["time"]), 0.001, rtol=1e-6)
    np.testing.assert_allclose(r["gain.y"][1:], 2 * r["src.y"][1:])
    assert out.read_bytes().endswith(b"\n")
    assert leftovers(tmp_path) == [] and list((tmp_path / "tmpdir").iterdir()) == []


@pytest.mark.parametrize("fmt", ["csv", "parquet", "csv"])
def test_a_killed_run_leaves_every_chunk_but_the_last_readable(long_ssp, tmp_path, fmt, monkeypatch):
    """SIGKILL cannot be handled: the temporary file stays, and it is readable up to its last
    complete chunk (CSV: complete lines; Parquet: the Arrow IPC stream of the run)."""
    out = tmp_path / f"o.{fmt}"
    p = _start(tmp_path, long_ssp, "-o", out, "--no-progress")
    if fmt == "csv":
        part = _wait_for_rows(tmp_path, out.name, rows=2)
    else:
        t_end = time.time() + 60
        while time.time() < t_end and not [q for q in tmp_path.glob(".o.parquet.*.arrows")
                                           if q.stat().st_size > 2000]:
            time.sleep(0.05)
        [part] = tmp_path.glob(".o.parquet.*.arrows")
    p.kill()
    p.communicate(timeout=30)
    r = read_result(part)
    assert len(r) >= 1
    np.testing.assert_allclose(np.diff(r["time"]), 0.001, rtol=1e-6)
    np.testing.assert_allclose(r["gain.y"][1:], 2 * r["src.y"][1:])
    assert not out.exists()
    # the lock it left is not held: the next run takes it over
    assert subprocess.run([sys.executable, "-m", "bilateral", "simulate", str(long_ssp), "--stop-time", "0.1",
                           "-o", str(out)], env=_env(tmp_path), capture_output=True).returncode == 0
    assert len(read_result(out)) == 101


@pytest.mark.parametrize("attempt", range(3))
def test_two_runs_on_one_output_never_mix(fmus, tmp_path, attempt):
    """Two runs with different gains started together on the same output: the second is refused
    with one line while the first holds the output (or, if the first is done already, both
    succeed one after the other); the file left is one run's, and its sidecar describes it."""
    d = builder(stop=20.0, step=0.001).write_dir(tmp_path / "d", files(fmus))
    out = tmp_path / "o.csv"
    procs = [_start(tmp_path, d, "--set", f"gain.k={k}", "-o", out, "--no-progress") for k in (3.0, 5.0)]
    results = [(p.returncode, err) for p in procs for _, err in [p.communicate(timeout=120)]]
    codes = sorted(c for c, _ in results)
    assert codes in ([0, 0], [0, 2]), results
    for c, err in results:
        line = one_line(err)
        if c == 2:
            assert "is being written by another run" in line, line
    r = read_csv(out)  # checksum verified against the sidecar
    k = json.loads(sidecar_path(out).read_text())["run"]["overrides"]["gain.k"]
    assert len(r) == 20001
    np.testing.assert_allclose(r["gain.y"][1:], k * r["src.y"][1:])
    assert leftovers(tmp_path) == [] and list((tmp_path / "tmpdir").iterdir()) == []


# ----------------------------------------------------------------- memory
def _rss_mb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def test_plot_of_a_run_longer_than_the_budget(ssp_archive, tmp_path, capsys, monkeypatch):
    """A run of more rows than the plot keeps: the image is drawn, the CSV has every row."""
    import bilateral.cosim.results as results

    monkeypatch.setattr(results, "PLOT_ROWS", 64)
    out, png = tmp_path / "o.csv", tmp_path / "o.png"
    code = main(["simulate", str(ssp_archive), "--stop-time", "1", "-o", str(out), "--plot", str(png),
                 "--no-progress"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert png.stat().st_size > 1000 and f"plot {png}" in err
    assert out.read_text().count("\n") > 64 + 1


@pytest.mark.slow
def test_memory_is_flat_over_a_streamed_run(fmus, tmp_path):
    """RSS after a tenth of a 300 000-step run and at its end differ by little (the old master held
    every row in memory: about 1.3 kB per row of the project's SSP, 25 B per row here x 3)."""
    d = builder(stop=300.0, step=0.001).write_dir(tmp_path / "d", files(fmus))
    out = tmp_path / "o.csv"
    p = _start(tmp_path, d, "-o", out, "--no-progress")
    part = _wait_for_rows(tmp_path, "o.csv", rows=30000, timeout=300)
    early = _rss_mb(p.pid)
    late = early
    while p.poll() is None:
        late = max(late, _rss_mb(p.pid))
        time.sleep(0.2)
    assert p.returncode == 0, p.stderr.read()
    assert len(read_csv(out)) == 300001
    assert late - early < 8.0, (early, late)




@pytest.mark.slow
@pytest.mark.parametrize("name", ["BilateralController", "MotorPlant", "SignalSource", "TransportDelay"])
def test_300_instantiate_free_cycles_grow_rss_by_at_most_5_mb(built_fmus, tmp_path, name):
    # 50 warm-up cycles first: the first instances pay one-time costs (imports, caches, allocator
    # arenas); pythonfmu 0.7 itself still leaks a little per instance (see bilateral/fmi/class_reuse.py)
    r = subprocess.run([sys.executable, "-c", _CYCLES, str(built_fmus / f"{name}.fmu"), "300", "50"],
                       env=_env(tmp_path), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    grow, paths = r.stdout.split()[-2:]
    assert int(paths) == 0  # sys.path no longer gains an entry per instance
    assert float(grow) <= 5.0, (name, grow)


def test_a_re_executed_fmu_script_reuses_its_class():
    """pythonfmu re-runs the script with the module's globals and fresh locals at every instantiate:
    the class statement then gives back the module's class (nothing new to leak)."""
    import types

    from bilateral.fmi import class_reuse

    src = ("from bilateral.fmi.face import FmuFace\nfrom bilateral.fmi.variables import Var, declare\n"
           "class Probe(FmuFace):\n    variables = declare(Var('y', 'output'))\n")
    mod = types.ModuleType("probe_script")
    exec(compile(src, "probe_script", "exec"), mod.__dict__)
    first = mod.Probe
    pinned = len(class_reuse._PINNED)
    local: dict = {}
    exec(compile(src, "probe_script", "exec"), mod.__dict__, local)  # what pythonfmu does
    assert local["Probe"] is first and len(class_reuse._PINNED) == pinned + 1
    exec(compile(src, "probe_script", "exec"), mod.__dict__)  # an ordinary re-import: a new class
    assert mod.Probe is not first


def test_boot_drops_repeated_sys_path_entries(monkeypatch, tmp_path):
    from bilateral.fmi import boot

    res = str(tmp_path / "resources")
    monkeypatch.setattr(sys, "path", [res, "a", res, "b", res])
    boot.ensure_bilateral()
    assert sys.path == [res, "a", "b"]


# ----------------------------------------------------------------- MotorPlant
def test_motor_plant_refuses_a_non_finite_state(built_fmus):
    from fmu_host import Instance

    with Instance(str(built_fmus / "MotorPlant.fmu")) as m:
        m.set(model=1)
        m.initialize()
        assert m.step(0.002) == 0
        theta = m.get("theta")
        m.set(u=1e308)
        assert m.step(0.002) == 2  # fmi2Discard
        assert m.get("theta") == theta  # the outputs are not inf
        errors = [t for s, c, t in m.messages if s == 3]
        assert any("would not be finite" in t and "u = 1e+308" in t for t in errors), m.text()


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc/PID/status")
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_stop_signal_during_start_up_gives_the_one_line_of_a_run(long_ssp, tmp_path, sig):
    """Issue 28, item 8: a stop signal during the imports (the first ~0.6 s) gave a 41-83 line
    traceback (SIGINT) or killed silently (SIGTERM, SIGHUP).  Now the CLI's first act is to install
    minimal handlers: the signal is sent as soon as the process catches SIGTERM and SIGHUP (before the
    heavy imports; it installs SIGINT's first, and Python catches SIGINT from the start, so a wait for it
    would prove nothing) and it ends with one line and 128 + N, nothing written, nothing left."""
    out = tmp_path / "o.csv"
    p = _start(tmp_path, long_ssp, "-o", out, "--no-progress")
    for caught in (signal.SIGTERM, signal.SIGHUP):  # (SIGHUP alone raced: sent between the two handlers)
        wait_until_it_catches(p, caught)
    signum = send_stop_signals(p, sig, 1)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 128 + signum, err
    line = one_line(err)
    assert f"interrupted ({sig}) while starting" in line, line
    assert not out.exists() and leftovers(tmp_path) == []


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc/PID/status")
def test_nohup_keeps_the_run_going_when_the_terminal_closes(long_ssp, tmp_path):
    """Issue 28, item 4: under ``nohup`` (SIGHUP inherited as ignored) the SIGHUP of a closing ssh
    session, during start-up and during the run, changes nothing (it exited 129 with a truncated
    output); the run still stops on SIGTERM, with its one line."""
    out = tmp_path / "o.csv"
    p = subprocess.Popen([sys.executable, "-m", "bilateral", "simulate", str(long_ssp), "-o", str(out),
                          "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=_env(tmp_path), preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_IGN))
    wait_until_it_catches(p, signal.SIGTERM)
    p.send_signal(signal.SIGHUP)
    _wait_for_rows(tmp_path, "o.csv", rows=3)
    assert not catches(p.pid, signal.SIGHUP)
    p.send_signal(signal.SIGHUP)
    rows = _wait_for_rows(tmp_path, "o.csv", rows=3).read_bytes().count(b"\n")
    _wait_for_rows(tmp_path, "o.csv", rows=rows + 1)  # it outlived the SIGHUP and wrote on
    assert p.poll() is None
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 128 + signal.SIGTERM, err
    assert "(SIGTERM)" in one_line(err)
