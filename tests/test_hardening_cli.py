"""Issue 28 (what a fuzzer found) on the CLI side: integers wider than an FMI 2.0 Integer, duplicate
component names, output names too long for the file system and plot formats nobody writes are
refused with one line and exit 2 before the run (the stop signals are in test_lossless_runs.py)."""

from __future__ import annotations

import pytest

from cosim_fixtures import one_line_error
from cosim_fixtures import run_simulate as run
from test_cosim_cli import builder, files, fmus  # noqa: F401  (the module fixture)

BIG = 4294967307  # 2**32 + 11: ran as 11


@pytest.mark.parametrize("setting,expected", [
    (f"scan_mirror.meas_noise_seed={BIG}", "out of the range of an FMI 2.0 Integer (-2147483648 .. 2147483647)"),
    (f"controller.delay={BIG}", "out of the range of an FMI 2.0 Integer"),
    ("scan_mirror.model=3", "outside model's declared range [1 .. 2]"),
    ("scan_mirror.meas_noise_seed=-1", "outside meas_noise_seed's declared range [0 .. ]"),
])
def test_an_integer_the_fmu_cannot_take_is_refused_in_one_line(built_fmus, tmp_path, capsys, setting, expected):
    """Issue 28, item 3: `--set x=4294967307` on an Integer ran as 11 while the sidecar recorded
    4294967307; now it is refused before anything runs (exit 2, one line, nothing written)."""
    out = tmp_path / "o.csv"
    code, _, err = run(capsys, built_fmus / "bilateral-native.ssp", "--set", setting, "--stop-time", "0.01",
                       "--output", out)
    assert code == 2 and expected in one_line_error(err), err
    assert not out.exists()


@pytest.mark.parametrize("vary", [f'distribution = "grid"\nvalues = [1, {BIG}]',
                                  'distribution = "sequence"\nstart = 2147483640\nstep = 1'])
def test_a_campaign_with_an_integer_beyond_int32_is_refused(built_fmus, tmp_path, capsys, vary):
    """The same in a campaign: a grid value, or the last draw of a sequence (2147483640 + 19), out of
    Int32 is refused when the campaign is resolved, before any sample runs (the table recorded seeds
    never used)."""
    from bilateral.cli import main

    camp = tmp_path / "c.toml"
    camp.write_text(f'[campaign]\nname = "c"\nssp = "{built_fmus / "bilateral-native.ssp"}"\nsamples = 20\n'
                    f'seed = 1\nstop_time = 0.01\n\n[vary."scan_mirror.meas_noise_seed"]\n{vary}\n')
    out = tmp_path / "t.parquet"
    code = main(["sweep", str(camp), "--workers", "0", "--out", str(out)])
    _, err = capsys.readouterr()
    assert code == 2 and "out of the range of an FMI 2.0 Integer" in one_line_error(err), err
    assert not out.exists()


def test_two_components_of_one_name_are_refused(tmp_path, fmus, capsys):  # noqa: F811
    """Issue 28, item 7: the second component of the same name replaced the first (7 ran of 8)."""
    b = builder(guard=False)
    b.component("gain", "resources/Gain.fmu", [("u", "input", "Real"), ("y", "output", "Real")])
    ssp = b.write_ssp(tmp_path / "s.ssp", files(fmus))
    code, _, err = run(capsys, ssp, "--stop-time", "0.2")
    assert code == 2 and "element name 'gain' is used twice" in one_line_error(err), err


def test_an_output_name_too_long_is_refused_before_the_run(tmp_path, fmus, capsys):  # noqa: F811
    """Issue 28, item 8: an --output name over the file system's limit gave `OSError: [Errno 36]` and
    exit 1 after the run; now one line, exit 2, before it (its temporary files' names counted)."""
    ssp = builder().write_ssp(tmp_path / "s.ssp", files(fmus))
    for name in ("x" * 250 + ".csv", "y" * 240 + ".csv"):
        code, _, err = run(capsys, ssp, "--output", tmp_path / name, "--stop-time", "0.2")
        assert code == 2 and "bytes; this file system takes" in one_line_error(err), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.ssp"]
    code, _, err = run(capsys, ssp, "--output", tmp_path / ("z" * 220 + ".csv"), "--stop-time", "0.2")
    assert code == 0, err


def test_a_plot_format_matplotlib_cannot_write_is_refused_before_the_run(tmp_path, fmus, capsys):  # noqa: F811
    """Issue 28, item 11: an unwritable --plot target was found only after the whole run."""
    ssp = builder().write_ssp(tmp_path / "s.ssp", files(fmus))
    out = tmp_path / "o.csv"
    code, _, err = run(capsys, ssp, "--output", out, "--plot", tmp_path / "p.xyz", "--stop-time", "0.2")
    assert code == 2 and ".xyz is not a file type matplotlib writes" in one_line_error(err), err
    assert not out.exists()


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_a_signal_while_the_output_is_written_changes_neither_exit_code_nor_sidecar(tmp_path, fmus, capsys,
                                                                                   monkeypatch, fmt):  # noqa: F811
    """Issue 28, item 10: a SIGTERM during the final conversion (Parquet) exited 143 while the sidecar
    said complete and the success line was printed.  The outcome is decided once, before the output
    is finished: a signal during the writing cuts nothing, and the exit code (0), the sidecar
    (complete, no signal) and the line (complete, the signal named) agree."""
    import json
    import os
    import signal

    from bilateral.cosim.results import ResultWriter, sidecar_path

    finish = ResultWriter.finish

    def finish_with_a_signal(self, *a, **k):
        os.kill(os.getpid(), signal.SIGTERM)  # the CLI's StopSignals takes it (a flag)
        return finish(self, *a, **k)

    monkeypatch.setattr(ResultWriter, "finish", finish_with_a_signal)
    ssp = builder().write_ssp(tmp_path / "s.ssp", files(fmus))
    out = tmp_path / f"o.{fmt}"
    code, _, err = run(capsys, ssp, "--output", out, "--stop-time", "0.5")
    line = one_line_error(err)
    side = json.loads(sidecar_path(out).read_text())
    assert code == 0 and "(complete; SIGTERM arrived after the output was written)" in line, err
    assert side["complete"] is True and side["run"]["signal"] is None and side["rows"] == 6


def test_a_tmpdir_with_odd_characters_runs_the_pythonfmu_archive(built_fmus, tmp_path):
    """Issue 28, item 2: with TMPDIR a folder named `x_ü%#` the default (pythonfmu) archive crashed in
    the FMU's fmi2Instantiate (its resource URI, percent-encoded, is a path pythonfmu cannot open).
    The FMUs are unpacked into a plain /tmp path instead; nothing is left in TMPDIR."""
    import os
    import subprocess
    import sys

    odd = tmp_path / "x_ü%#"
    odd.mkdir()
    p = subprocess.run([sys.executable, "-m", "bilateral", "simulate", str(built_fmus / "bilateral.ssp"),
                        "--parameter-set", "noise-free", "--stop-time", "0.02", "--no-progress"],
                       env={**os.environ, "TMPDIR": str(odd)}, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "simulated" in one_line_error(p.stderr)
    assert list(odd.iterdir()) == []


def test_sweep_outputs_have_the_mode_of_simulate_outputs(tmp_path, fmus, capsys):  # noqa: F811
    """Issue 28, item 11: the sweep's table and summary were written 0600 (mkstemp), simulate's
    outputs 0644: every output now has 0666 less the umask."""
    import os
    import stat

    from bilateral.cli import main

    ssp = builder().write_ssp(tmp_path / "s.ssp", files(fmus))
    camp = tmp_path / "c.toml"
    camp.write_text(f'[campaign]\nname = "c"\nssp = "{ssp}"\nsamples = 1\nseed = 1\nstop_time = 0.3\n\n'
                    '[vary."gain.k"]\ndistribution = "choice"\nvalues = [1.0, 2.0]\n')
    mask = os.umask(0o022)
    try:
        assert main(["sweep", str(camp), "--workers", "0", "--out", str(tmp_path / "t.csv")]) == 0
        assert run(capsys, ssp, "--output", tmp_path / "o.csv", "--stop-time", "0.2")[0] == 0
    finally:
        os.umask(mask)
    capsys.readouterr()
    made = [p for p in tmp_path.iterdir() if p.is_file() and p.name not in ("s.ssp", "c.toml")]
    assert {p.name for p in made} >= {"t.csv", "o.csv", "o.csv.json"}
    assert {p.name: stat.S_IMODE(p.stat().st_mode) for p in made} == {p.name: 0o644 for p in made}
